//! Interop with third-party Python readers (Foxglove `mcap-ros2-support`, `rosbags`).
//! Skipped (with a message) when the packages are absent; set `RECKON_PY` to make them required.

mod common;

use reckon_core::msg::Message;
use reckon_io::fixtures::{sample_records, synthetic_drive};
use reckon_io::mcap_io::{McapCompression, McapWriteOptions, McapWriter};

fn f(v: &serde_json::Value) -> f64 {
    match v {
        serde_json::Value::Number(n) => n.as_f64().unwrap(),
        serde_json::Value::String(s) if s == "nan" => f64::NAN,
        serde_json::Value::String(s) if s == "inf" => f64::INFINITY,
        serde_json::Value::String(s) if s == "-inf" => f64::NEG_INFINITY,
        v => panic!("not a number: {v}"),
    }
}

fn same_f(a: f64, b: f64) -> bool {
    a == b || (a.is_nan() && b.is_nan())
}

#[test]
fn every_written_message_decodes_in_foxglove_and_rosbags() {
    let Some(py) = common::python() else { return };
    let dir = common::tmpdir("py-all");
    for (name, compression) in [
        ("zstd.mcap", McapCompression::Zstd),
        ("lz4.mcap", McapCompression::Lz4),
        ("none.mcap", McapCompression::None),
    ] {
        let path = dir.join(name);
        let mut w = McapWriter::create_with(
            &path,
            McapWriteOptions {
                compression,
                chunk_size: 2048,
                ..Default::default()
            },
        )
        .unwrap();
        let recs = sample_records();
        w.write_all(&recs).unwrap();
        // plus a short drive, so several chunks and topics exist
        let drive: Vec<_> = synthetic_drive(2.0, 100.0, 50.0).collect();
        w.write_all(&drive).unwrap();
        w.finish().unwrap();

        let dump = dir.join(format!("{name}.jsonl"));
        let out = common::run_script(
            &py,
            "check_mcap.py",
            &[path.to_str().unwrap(), "--dump", dump.to_str().unwrap()],
        );
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["ok"], true);
        assert_eq!(v["messages"], (recs.len() + drive.len()) as u64);
        assert_eq!(v["topics"]["/imu"]["count"], 200);
        assert_eq!(v["topics"]["/imu"]["type"], "sensor_msgs/msg/Imu");
        assert_eq!(v["topics"]["/odometry/wheel"]["count"], 100);

        // Field by field for the sample of every type, as Foxglove's decoder sees it.
        let lines: Vec<serde_json::Value> = std::fs::read_to_string(&dump)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        for rec in &recs {
            let d = lines
                .iter()
                .find(|l| l["topic"] == rec.topic.as_str())
                .unwrap_or_else(|| panic!("{} not decoded", rec.topic));
            assert_eq!(d["log_time"], rec.log_time_ns as u64);
            let m = &d["msg"];
            check_fields(&rec.msg, m);
        }
    }
}

fn check_header(h: &reckon_core::msg::Header, m: &serde_json::Value) {
    let ns = m["stamp"]["sec"].as_i64().unwrap() * 1_000_000_000
        + m["stamp"]["nanosec"].as_i64().unwrap();
    assert_eq!(ns, h.stamp_ns);
    assert_eq!(m["frame_id"], h.frame_id.as_str());
}

fn check_cov<const N: usize>(c: &nalgebra::SMatrix<f64, N, N>, m: &serde_json::Value) {
    let a = m.as_array().unwrap();
    assert_eq!(a.len(), N * N);
    for i in 0..N {
        for j in 0..N {
            assert!(same_f(f(&a[i * N + j]), c[(i, j)]), "cov[{i},{j}]");
        }
    }
}

fn check_v3(v: &nalgebra::Vector3<f64>, m: &serde_json::Value) {
    assert!(same_f(f(&m["x"]), v.x));
    assert!(same_f(f(&m["y"]), v.y));
    assert!(same_f(f(&m["z"]), v.z));
}

fn check_q(q: &nalgebra::Quaternion<f64>, m: &serde_json::Value) {
    assert_eq!(
        [f(&m["x"]), f(&m["y"]), f(&m["z"]), f(&m["w"])],
        [q.i, q.j, q.k, q.w]
    );
}

fn check_fields(msg: &Message, m: &serde_json::Value) {
    match msg {
        Message::Imu(x) => {
            check_header(&x.header, &m["header"]);
            check_q(&x.orientation, &m["orientation"]);
            check_cov(&x.orientation_covariance, &m["orientation_covariance"]);
            check_v3(&x.angular_velocity, &m["angular_velocity"]);
            check_cov(
                &x.angular_velocity_covariance,
                &m["angular_velocity_covariance"],
            );
            check_v3(&x.linear_acceleration, &m["linear_acceleration"]);
            check_cov(
                &x.linear_acceleration_covariance,
                &m["linear_acceleration_covariance"],
            );
        }
        Message::Odometry(x) => {
            check_header(&x.header, &m["header"]);
            assert_eq!(m["child_frame_id"], x.child_frame_id.as_str());
            check_v3(&x.pose.pose.position, &m["pose"]["pose"]["position"]);
            check_q(&x.pose.pose.orientation, &m["pose"]["pose"]["orientation"]);
            check_cov(&x.pose.covariance, &m["pose"]["covariance"]);
            check_v3(&x.twist.twist.linear, &m["twist"]["twist"]["linear"]);
            check_v3(&x.twist.twist.angular, &m["twist"]["twist"]["angular"]);
            check_cov(&x.twist.covariance, &m["twist"]["covariance"]);
        }
        Message::JointState(x) => {
            check_header(&x.header, &m["header"]);
            let names: Vec<&str> = m["name"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap())
                .collect();
            assert_eq!(names, x.name);
            for (k, v) in [
                ("position", &x.position),
                ("velocity", &x.velocity),
                ("effort", &x.effort),
            ] {
                let a: Vec<f64> = m[k].as_array().unwrap().iter().map(f).collect();
                assert_eq!(&a, v, "{k}");
            }
        }
        Message::Twist(x) => {
            check_v3(&x.linear, &m["linear"]);
            check_v3(&x.angular, &m["angular"]);
        }
        Message::TwistStamped(x) => {
            check_header(&x.header, &m["header"]);
            check_v3(&x.twist.linear, &m["twist"]["linear"]);
            check_v3(&x.twist.angular, &m["twist"]["angular"]);
        }
        Message::TwistWithCovarianceStamped(x) => {
            check_header(&x.header, &m["header"]);
            check_v3(&x.twist.twist.linear, &m["twist"]["twist"]["linear"]);
            check_cov(&x.twist.covariance, &m["twist"]["covariance"]);
        }
        Message::PoseWithCovarianceStamped(x) => {
            check_header(&x.header, &m["header"]);
            check_v3(&x.pose.pose.position, &m["pose"]["pose"]["position"]);
            check_q(&x.pose.pose.orientation, &m["pose"]["pose"]["orientation"]);
            check_cov(&x.pose.covariance, &m["pose"]["covariance"]);
        }
        Message::PoseStamped(x) => {
            check_header(&x.header, &m["header"]);
            check_v3(&x.pose.position, &m["pose"]["position"]);
            check_q(&x.pose.orientation, &m["pose"]["orientation"]);
        }
        Message::NavSatFix(x) => {
            check_header(&x.header, &m["header"]);
            assert_eq!(m["status"]["status"].as_i64().unwrap(), x.status as i64);
            assert_eq!(m["status"]["service"].as_u64().unwrap(), x.service as u64);
            assert_eq!(f(&m["latitude"]), x.latitude);
            assert_eq!(f(&m["longitude"]), x.longitude);
            assert_eq!(f(&m["altitude"]), x.altitude);
            check_cov(&x.position_covariance, &m["position_covariance"]);
            assert_eq!(
                m["position_covariance_type"].as_u64().unwrap(),
                x.position_covariance_type as u64
            );
        }
        Message::Tf(v) => {
            let a = m["transforms"].as_array().unwrap();
            assert_eq!(a.len(), v.len());
            for (t, mt) in v.iter().zip(a) {
                check_header(&t.header, &mt["header"]);
                assert_eq!(mt["child_frame_id"], t.child_frame_id.as_str());
                check_v3(&t.translation, &mt["transform"]["translation"]);
                check_q(&t.rotation, &mt["transform"]["rotation"]);
            }
        }
    }
}
