//! CSV recordings: a folder with one `.csv` file per topic, read and written.
//!
//! # Layout (also in `docs/formats.md`)
//!
//! - One file per topic. The first lines may be comments `# topic: /odometry/wheel` and
//!   `# type: nav_msgs/msg/Odometry`. Without `# topic:`, the topic is `/` + the file stem with
//!   `__` turned into `/` (`odometry__wheel.csv` → `/odometry/wheel`). Without `# type:`, the
//!   type is the one whose columns (below) include every column of the file, with the fewest
//!   columns (so `linear.x,angular.z` is a `geometry_msgs/msg/Twist`).
//! - Then a header row of column names, then one message per row. Separator `,`, no quoting
//!   (frame names must not contain commas), surrounding spaces ignored, blank lines and further
//!   `#` lines skipped.
//! - Time: `t_ns` (integer nanoseconds) or `t` (decimal seconds, parsed exactly to the
//!   nanosecond) is the log time and is required; `stamp_ns` / `stamp` is the header stamp
//!   (default: the log time); `frame_id` and `child_frame_id` are strings (default empty).
//! - Every other column is a ROS field path with dots, arrays indexed by position, covariances
//!   row-major (`pose.covariance.7` is row 1, column 1). Missing columns take the ROS defaults:
//!   0, quaternion w = 1; an Imu file without `orientation.*` columns gets
//!   `orientation_covariance.0 = -1` ("no orientation", the ROS convention).
//!
//! | type | columns besides time and frames |
//! |---|---|
//! | `sensor_msgs/msg/Imu` | `orientation.{x,y,z,w}`, `orientation_covariance.{0..8}`, `angular_velocity.{x,y,z}`, `angular_velocity_covariance.{0..8}`, `linear_acceleration.{x,y,z}`, `linear_acceleration_covariance.{0..8}` |
//! | `nav_msgs/msg/Odometry` | `pose.pose.position.{x,y,z}`, `pose.pose.orientation.{x,y,z,w}`, `pose.covariance.{0..35}`, `twist.twist.linear.{x,y,z}`, `twist.twist.angular.{x,y,z}`, `twist.covariance.{0..35}` |
//! | `sensor_msgs/msg/JointState` | `position.NAME`, `velocity.NAME`, `effort.NAME` per joint (joint order = first appearance) |
//! | `geometry_msgs/msg/Twist` | `linear.{x,y,z}`, `angular.{x,y,z}` |
//! | `geometry_msgs/msg/TwistStamped` | `twist.linear.{x,y,z}`, `twist.angular.{x,y,z}` |
//! | `geometry_msgs/msg/TwistWithCovarianceStamped` | `twist.twist.linear.*`, `twist.twist.angular.*`, `twist.covariance.{0..35}` |
//! | `geometry_msgs/msg/PoseWithCovarianceStamped` | `pose.pose.position.*`, `pose.pose.orientation.*`, `pose.covariance.{0..35}` |
//! | `geometry_msgs/msg/PoseStamped` | `pose.position.{x,y,z}`, `pose.orientation.{x,y,z,w}` |
//! | `sensor_msgs/msg/NavSatFix` | `status.status`, `status.service`, `latitude`, `longitude`, `altitude`, `position_covariance.{0..8}`, `position_covariance_type` |
//! | `tf2_msgs/msg/TFMessage` | one transform per row: `transform.translation.{x,y,z}`, `transform.rotation.{x,y,z,w}` (with `frame_id` = parent, `child_frame_id` = child) |
//!
//! **Estimate tables.** A file whose header is `t,x,y,z,qx,qy,qz,qw` plus any of `roll,pitch,
//! yaw,vx,vy,vz,vroll,vpitch,vyaw,ax,ay,az,var_x,var_y,var_z,var_roll,var_pitch,var_yaw,
//! var_vx,var_vy,var_vz,cov_xy,h95_m` (what `reckon fuse -o est.csv` writes) is a
//! `nav_msgs/msg/Odometry` topic, `/odometry/filtered` unless a `# topic:` line names another:
//! `t` is the log time and the stamp, `x..qw` the pose, `v*` the twist, `var_*` the diagonals of
//! the pose and twist covariances. roll, pitch and yaw (the quaternion again), the accelerations
//! (no field of the message), `cov_xy` (the pose's x–y covariance) and `h95_m` (the horizontal
//! 95 % bound, the major semi-axis of the 95 % ellipse) must be numbers and are not kept.
//!
//! Files are streamed line by line and merged by log time, so memory does not grow with the
//! recording. A value that does not parse is an error naming the file, line and column.
//! [`CsvFolderWriter`] writes this layout (all columns), atomically per file.

mod columns;
mod reader;
mod writer;

pub use columns::flat_columns;
pub use reader::CsvReader;
pub use writer::{CsvFileWriter, CsvFolderWriter, TumWriter, file_name_for_topic};

// ---------------------------------------------------------------------------------------------
// Time parsing and formatting

/// Parses decimal seconds (`-12.5`, `1700000000.123456789`, `3e-3`) to nanoseconds, exactly
/// for plain decimals (digits past the 9th decimal are rounded half away from zero).
pub fn parse_seconds_ns(s: &str) -> Option<i64> {
    let s = s.trim();
    if s.contains(['e', 'E']) {
        let v: f64 = s.parse().ok()?;
        if !v.is_finite() || v.abs() > 9.2e9 {
            return None;
        }
        return Some(reckon_core::time::s_to_ns(v));
    }
    let (neg, body) = match s.strip_prefix('-') {
        Some(b) => (true, b),
        None => (false, s.strip_prefix('+').unwrap_or(s)),
    };
    let (int, frac) = body.split_once('.').unwrap_or((body, ""));
    if (int.is_empty() && frac.is_empty())
        || !int.bytes().all(|b| b.is_ascii_digit())
        || !frac.bytes().all(|b| b.is_ascii_digit())
    {
        return None;
    }
    let sec: i64 = if int.is_empty() { 0 } else { int.parse().ok()? };
    let mut ns: i64 = 0;
    for (k, b) in frac.bytes().take(9).enumerate() {
        ns += i64::from(b - b'0') * 10i64.pow(8 - k as u32);
    }
    if frac.len() > 9 && frac.as_bytes()[9] >= b'5' {
        ns += 1;
    }
    let total = sec
        .checked_mul(reckon_core::time::NS_PER_S)?
        .checked_add(ns)?;
    Some(if neg { -total } else { total })
}

/// Formats nanoseconds as exact decimal seconds with 9 decimals.
pub fn format_seconds(ns: i64) -> String {
    reckon_core::time::Seconds(ns).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::sample_records;
    use nalgebra::{Quaternion, Vector3};
    use reckon_core::msg::{Message, Record};
    use std::path::PathBuf;

    fn tmpdir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("reckon-io-csv-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// Issue 17: a CSV recording read from bytes in memory, as a fuzz target reads it.
    #[test]
    fn issue17_reads_from_bytes() {
        let files = vec![(
            PathBuf::from("imu.csv"),
            b"t,angular_velocity.z\n0.5,0.1\n0.75,0.2\n".to_vec(),
        )];
        let r = CsvReader::from_bytes(files).unwrap();
        let t: Vec<i64> = r.map(|r| r.unwrap().log_time_ns).collect();
        assert_eq!(t, vec![500_000_000, 750_000_000]);
        let bad = vec![(
            PathBuf::from("x.csv"),
            b"t,angular_velocity.z\n0.5,zero\n".to_vec(),
        )];
        let e = match CsvReader::from_bytes(bad) {
            Err(e) => e,
            Ok(mut r) => r.find_map(|r| r.err()).unwrap(),
        };
        assert!(e.to_string().contains("x.csv"), "{e}");
    }

    #[test]
    fn seconds_parse_exactly() {
        assert_eq!(
            parse_seconds_ns("1700000000.123456789"),
            Some(1_700_000_000_123_456_789)
        );
        assert_eq!(parse_seconds_ns("-1.5"), Some(-1_500_000_000));
        assert_eq!(parse_seconds_ns(".25"), Some(250_000_000));
        assert_eq!(parse_seconds_ns("2"), Some(2_000_000_000));
        assert_eq!(parse_seconds_ns("0.0000000015"), Some(2));
        assert_eq!(parse_seconds_ns("3e-3"), Some(3_000_000));
        assert_eq!(parse_seconds_ns("1.2.3"), None);
        assert_eq!(parse_seconds_ns("abc"), None);
        assert_eq!(parse_seconds_ns(""), None);
        assert_eq!(format_seconds(-1_500_000_000), "-1.500000000");
        assert_eq!(
            format_seconds(1_700_000_000_000_000_001),
            "1700000000.000000001"
        );
    }

    #[test]
    fn folder_round_trip_every_type() {
        let d = tmpdir("rt");
        let mut recs = sample_records();
        // CSV holds one value per joint (or none) per array: the sample's 1 effort for 3 joints
        // cannot be written.
        {
            let mut w = CsvFolderWriter::create(&d).unwrap();
            let js = recs
                .iter()
                .find(|r| matches!(r.msg, Message::JointState(_)))
                .unwrap();
            let e = w.write(js).unwrap_err().to_string();
            assert!(e.contains("1 values for 3 joints"), "{e}");
        }
        assert_eq!(
            std::fs::read_dir(&d).unwrap().count(),
            0,
            "dropped writer left files"
        );
        for r in &mut recs {
            if let Message::JointState(m) = &mut r.msg {
                m.effort.clear();
            }
        }
        let mut w = CsvFolderWriter::create(&d).unwrap();
        for r in &recs {
            w.write(r).unwrap();
        }
        w.finish().unwrap();
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), recs.len());
        let back: Vec<Record> = CsvReader::open(&d)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(back.len(), recs.len());
        for (a, b) in recs.iter().zip(&back) {
            // Twist has no header; everything else must come back bit-exact (NaN as NaN).
            assert_eq!(format!("{a:?}"), format!("{b:?}"), "{}", a.topic);
        }
    }

    #[test]
    fn hand_written_imu_file_with_defaults() {
        let d = tmpdir("hand");
        std::fs::write(
            d.join("imu.csv"),
            "t,angular_velocity.z,linear_acceleration.x\n0.5,0.1,9.8\n\n# comment\n1.0,0.2,9.7\n",
        )
        .unwrap();
        std::fs::write(
            d.join("odometry__wheel.csv"),
            "t_ns,frame_id,child_frame_id,twist.twist.linear.x\n750000000,odom,base_link,1.5\n",
        )
        .unwrap();
        let r = CsvReader::open(&d).unwrap();
        let topics: Vec<_> = r
            .topics()
            .iter()
            .map(|t| (t.topic.clone(), t.type_name.clone()))
            .collect();
        assert_eq!(
            topics,
            vec![
                ("/imu".to_string(), "sensor_msgs/msg/Imu".to_string()),
                (
                    "/odometry/wheel".to_string(),
                    "geometry_msgs/msg/TwistWithCovarianceStamped".to_string()
                ),
            ]
        );
        let recs: Vec<Record> = r.collect::<Result<_, _>>().unwrap();
        let times: Vec<i64> = recs.iter().map(|r| r.log_time_ns).collect();
        assert_eq!(times, vec![500_000_000, 750_000_000, 1_000_000_000]);
        let Message::Imu(m) = &recs[0].msg else {
            panic!()
        };
        assert_eq!(m.angular_velocity.z, 0.1);
        assert_eq!(m.orientation, Quaternion::identity());
        assert_eq!(m.orientation_covariance[(0, 0)], -1.0);
        assert_eq!(m.header.stamp_ns, 500_000_000);
    }

    #[test]
    fn bad_cells_name_line_and_column() {
        let d = tmpdir("bad");
        let p = d.join("imu.csv");
        std::fs::write(&p, "t,angular_velocity.z\n0.5,0.1\n0.6,zero\n").unwrap();
        let r: Vec<_> = CsvReader::open(&p).unwrap().collect();
        assert!(r[0].is_ok(), "{:?}", r[0]);
        let e = r[1].as_ref().unwrap_err().to_string();
        assert!(
            e.contains("line 3, column 2") && e.contains("zero") && e.contains("imu.csv"),
            "{e}"
        );
        std::fs::write(&p, "t,bogus.x\n0.5,0.1\n").unwrap();
        let e = CsvReader::open(&p).err().unwrap().to_string();
        assert!(e.contains("cannot tell the message type"), "{e}");
        std::fs::write(&p, "# type: sensor_msgs/msg/Imu\nangular_velocity.z\n0.1\n").unwrap();
        let e = CsvReader::open(&p).err().unwrap().to_string();
        assert!(e.contains("no time column"), "{e}");
        std::fs::write(&p, "").unwrap();
        let e = CsvReader::open(&p).err().unwrap().to_string();
        assert!(e.contains("empty CSV"), "{e}");
    }

    #[test]
    fn single_file_estimate_round_trip() {
        let d = tmpdir("single");
        let p = d.join("estimate.csv");
        let recs: Vec<Record> = crate::fixtures::synthetic_drive(0.2, 1.0, 50.0)
            .filter(|r| matches!(r.msg, Message::Odometry(_)))
            .map(|mut r| {
                r.topic = "/odometry/filtered".into();
                r
            })
            .collect();
        assert_eq!(recs.len(), 10);
        let mut w = CsvFileWriter::create(&p).unwrap();
        for r in &recs {
            w.write(r).unwrap();
        }
        let mut other = recs[0].clone();
        other.topic = "/x".into();
        assert!(w.write(&other).is_err());
        assert!(!p.exists());
        w.finish().unwrap();
        let back: Vec<Record> = crate::open_recording(&p)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(format!("{recs:?}"), format!("{back:?}"));
    }

    #[test]
    fn issue34_the_estimate_table_of_fuse_reads_as_odometry() {
        // P1: `fuse -o est.csv` wrote this header, and nothing could read the file back.
        let header = "t,x,y,z,qx,qy,qz,qw,roll,pitch,yaw,vx,vy,vz,vroll,vpitch,vyaw,ax,ay,az,\
                      var_x,var_y,var_z,var_roll,var_pitch,var_yaw,var_vx,var_vy,var_vz";
        let row = |t: &str, x: f64| {
            format!(
                "{t},{x},2,0,0,0,0.6,0.8,0,0,1.2870022175865687,1.5,0,0,0,0,0.25,0.1,0,0,\
                 0.04,0.09,1e-9,1e-6,1e-6,0.0025,0.01,0.02,0.03\n"
            )
        };
        let text = format!(
            "{header}\n{}{}",
            row("0.500000000", 1.0),
            row("0.600000000", 1.15)
        );
        let d = tmpdir("estimate-table");
        let p = d.join("est.csv");
        std::fs::write(&p, &text).unwrap();
        let r = CsvReader::open(&p).unwrap();
        let topics: Vec<_> = r
            .topics()
            .iter()
            .map(|t| (t.topic.clone(), t.type_name.clone()))
            .collect();
        assert_eq!(
            topics,
            vec![(
                "/odometry/filtered".to_string(),
                "nav_msgs/msg/Odometry".to_string()
            )]
        );
        let recs: Vec<Record> = r.collect::<Result<_, _>>().unwrap();
        assert_eq!(recs.len(), 2);
        assert_eq!(recs[1].log_time_ns, 600_000_000);
        let Message::Odometry(m) = &recs[1].msg else {
            panic!("{:?}", recs[1].msg)
        };
        assert_eq!(m.header.stamp_ns, 600_000_000);
        assert_eq!(m.pose.pose.position, Vector3::new(1.15, 2.0, 0.0));
        assert_eq!(m.pose.pose.orientation, Quaternion::new(0.8, 0.0, 0.0, 0.6));
        assert_eq!(m.twist.twist.linear.x, 1.5);
        assert_eq!(m.twist.twist.angular.z, 0.25);
        assert_eq!(m.pose.covariance[(0, 0)], 0.04);
        assert_eq!(m.pose.covariance[(1, 1)], 0.09);
        assert_eq!(m.pose.covariance[(5, 5)], 0.0025);
        assert_eq!(m.pose.covariance[(0, 1)], 0.0);
        assert_eq!(m.twist.covariance[(2, 2)], 0.03);
        // a bad cell in a column that is not kept is still an error naming it
        std::fs::write(
            &p,
            format!("{header}\n{}", row("0.5", 1.0).replace(",0.1,", ",fast,")),
        )
        .unwrap();
        let e = CsvReader::open(&p).err().unwrap().to_string();
        assert!(e.contains("column 18") && e.contains("fast"), "{e}");
        // a `# topic:` line names the topic; a column outside the table is no estimate table
        std::fs::write(
            &p,
            format!("# topic: /ekf/out\n{header}\n{}", row("0.5", 1.0)),
        )
        .unwrap();
        assert_eq!(CsvReader::open(&p).unwrap().topics()[0].topic, "/ekf/out");
        std::fs::write(&p, "t,x,y,z,qx,qy,qz,qw,speed\n0.5,0,0,0,0,0,0,1,3\n").unwrap();
        assert!(CsvReader::open(&p).is_err());
    }

    #[test]
    fn tum_writer_exact_time() {
        let d = tmpdir("tum");
        let p = d.join("est.tum");
        let mut w = TumWriter::create(&p).unwrap();
        w.write_pose(
            1_700_000_000_000_000_001,
            &Vector3::new(1.0, -2.5, 0.0),
            &Quaternion::new(1.0, 0.0, 0.0, 0.0),
        )
        .unwrap();
        assert!(!p.exists());
        w.finish().unwrap();
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            "1700000000.000000001 1 -2.5 0 0 0 0 1\n"
        );
    }
}
