// Shared by the configuration targets: each input is run through the parser, and what parses
// is put to work the way reckon does right after loading it (a node built and fed a few
// synthetic messages one simulated second apart), so a number that parses but makes the
// node loop, allocate without bound or panic is found too. Any panic, hang (libFuzzer's
// -timeout) or out-of-memory is a bug; errors are the expected outcome for most inputs.
use reckon_core::msg::{Header, Imu, Message, NavSatFix, Odometry, Record};

/// A header stamped `t_ns` in `frame`.
fn header(t_ns: i64, frame: &str) -> Header {
    Header {
        stamp_ns: t_ns,
        frame_id: frame.into(),
    }
}

/// Odometry, IMU and a fix on `topics`, at 0 … 2 s (a slow drive: 1 m/s, identity
/// orientation), in time order.
pub fn drive(odom: &str, imu: &str, fix: &str) -> Vec<Record> {
    let mut out = Vec::new();
    for k in 0..3i64 {
        let t = k * 1_000_000_000;
        let mut o = Odometry {
            header: header(t, "odom"),
            child_frame_id: "base_link".into(),
            ..Odometry::default()
        };
        o.pose.pose.position.x = k as f64;
        o.twist.twist.linear.x = 1.0;
        for i in 0..6 {
            o.pose.covariance[i * 7] = 0.01;
            o.twist.covariance[i * 7] = 0.01;
        }
        out.push(Record {
            topic: odom.into(),
            log_time_ns: t,
            msg: Message::Odometry(Box::new(o)),
        });
        let mut m = Imu {
            header: header(t, "imu_link"),
            ..Imu::default()
        };
        m.linear_acceleration.z = 9.80665;
        m.orientation_covariance[0] = 0.01;
        m.orientation_covariance[4] = 0.01;
        m.orientation_covariance[8] = 0.01;
        out.push(Record {
            topic: imu.into(),
            log_time_ns: t,
            msg: Message::Imu(m),
        });
        let mut f = NavSatFix {
            header: header(t, "gps"),
            ..NavSatFix::default()
        };
        f.latitude = 49.9;
        f.longitude = 8.9 + 1e-5 * k as f64;
        for i in [0, 4, 8] {
            f.position_covariance[i] = 1.0;
        }
        out.push(Record {
            topic: fix.into(),
            log_time_ns: t,
            msg: Message::NavSatFix(f),
        });
    }
    out
}
