//! Reads the same messages written by the independent Python `rosbags` package as a ROS 1 bag,
//! ROS 2 bag folders (sqlite3, mcap, zstd per message, zstd per file) and bare .db3/.mcap files,
//! and expects identical records from all of them (issue 6, "done when").
//! Skipped (with a message) without the Python packages; `RECKON_PY` makes them required.

mod common;

use reckon_core::msg::{Message, Record};
use reckon_io::open_recording;

#[test]
fn rosbags_written_bags_give_equal_records_in_every_format() {
    let Some(py) = common::python() else { return };
    let dir = common::tmpdir("refbags");
    let out = dir.join("ref");
    let summary = common::run_script(&py, "make_reference_bags.py", &[out.to_str().unwrap()]);
    let summary: serde_json::Value = serde_json::from_str(&summary).unwrap();

    let read = |p: &std::path::Path| -> Vec<Record> {
        open_recording(p)
            .unwrap_or_else(|e| panic!("{e}"))
            .collect::<Result<_, _>>()
            .unwrap_or_else(|e| panic!("{e}"))
    };
    let reference = read(&out.join("ref.bag"));
    assert_eq!(
        reference.len() as u64,
        summary["messages"].as_u64().unwrap()
    );
    for (topic, t) in summary["topics"].as_object().unwrap() {
        let n = reference.iter().filter(|r| &r.topic == topic).count() as u64;
        assert_eq!(n, t["count"].as_u64().unwrap(), "{topic}");
    }
    for other in [
        "db3",
        "mcap",
        "db3_zstd_msg",
        "db3_zstd_file",
        "db3/db3.db3",
        "mcap/mcap.mcap",
    ] {
        let got = read(&out.join(other));
        assert_eq!(got.len(), reference.len(), "{other}");
        for (a, b) in reference.iter().zip(&got) {
            assert_eq!(format!("{a:?}"), format!("{b:?}"), "{other}");
        }
    }

    // Spot checks against the values the script wrote (independent of any reader).
    let imu: Vec<&Record> = reference
        .iter()
        .filter(|r| r.topic == "/imu/data")
        .collect();
    let Message::Imu(m) = &imu[5].msg else {
        panic!()
    };
    assert_eq!(imu[5].log_time_ns, 1_700_000_000_050_000_000);
    assert_eq!(m.header.stamp_ns, 1_700_000_000_050_000_000 - 26_000_000);
    assert_eq!(m.header.frame_id, "imu_link");
    assert!((m.angular_velocity.x - 0.005).abs() < 1e-15);
    assert!((m.linear_acceleration.y - -0.5).abs() < 1e-15);
    assert!((m.orientation.k - (0.025f64).sin()).abs() < 1e-15);
    assert_eq!(m.orientation_covariance[(0, 1)], 0.02); // row-major element 1
    assert_eq!(m.orientation_covariance[(1, 0)], 0.04); // row-major element 3
    let odo = reference.iter().find(|r| r.topic == "/odom").unwrap();
    let Message::Odometry(o) = &odo.msg else {
        panic!()
    };
    assert_eq!(o.child_frame_id, "base_link");
    assert_eq!(o.pose.covariance[(0, 1)], 1e-5);
    assert_eq!(o.pose.covariance[(5, 5)], 0.006);
    let Message::Tf(tf) = &reference
        .iter()
        .find(|r| r.topic == "/tf_static")
        .unwrap()
        .msg
    else {
        panic!()
    };
    assert_eq!(tf.len(), 2);
    assert_eq!(tf[0].child_frame_id, "imu_link");
    assert_eq!(tf[0].translation.y, -0.3);
    let js = reference
        .iter()
        .find(|r| r.topic == "/joint_states")
        .unwrap();
    let Message::JointState(j) = &js.msg else {
        panic!()
    };
    assert_eq!(j.name.len(), 5);
    assert!(j.effort.is_empty());
}
