//! `reckon scenarios` and `reckon simulate` end to end: listing, determinism of the bytes,
//! exit codes and messages for bad input, and (when `RECKON_PY` names a Python with the PyPI
//! packages `mcap` and `mcap-ros2-support`, as `.ci/run` sets up) decoding every message
//! with Foxglove's own ROS 2 decoder.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn reckon(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_reckon"))
        .args(args)
        .output()
        .expect("run reckon")
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("reckon-sim-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn simulate(args: &[&str], out: &Path) -> Output {
    let mut a = vec!["simulate"];
    a.extend_from_slice(args);
    a.extend_from_slice(&["-o", out.to_str().unwrap()]);
    reckon(&a)
}

#[test]
fn scenarios_lists_every_builtin_one_line_each() {
    let o = reckon(&["scenarios"]);
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    let names: Vec<&str> = text
        .lines()
        .map(|l| l.split_whitespace().next().unwrap())
        .collect();
    for n in [
        "thesis-route",
        "straight",
        "circle",
        "figure-eight",
        "square-cw",
        "square-ccw",
        "standstill",
        "quay-outage",
        "warehouse-loops",
        "slippery-patch",
    ] {
        assert!(names.contains(&n), "{n} missing from:\n{text}");
    }
    assert_eq!(names[0], "thesis-route");
}

#[test]
fn same_seed_gives_identical_bytes_and_another_seed_differs() {
    let (a, b, c) = (tmp("a.mcap"), tmp("b.mcap"), tmp("c.mcap"));
    for (p, seed) in [(&a, "3"), (&b, "3"), (&c, "4")] {
        let o = simulate(
            &[
                "--scenario",
                "thesis-route",
                "--seed",
                seed,
                "--duration",
                "10",
            ],
            p,
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let (ba, bb, bc) = (
        std::fs::read(&a).unwrap(),
        std::fs::read(&b).unwrap(),
        std::fs::read(&c).unwrap(),
    );
    assert!(ba.len() > 10_000);
    assert_eq!(ba, bb, "same seed, different bytes");
    assert_ne!(ba, bc, "different seed, same bytes");
}

fn assert_user_error(o: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "stderr: {err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in: {err}");
    }
}

#[test]
fn unknown_scenario_name_or_missing_file_exits_1_naming_it() {
    let out = tmp("never.mcap");
    assert_user_error(
        &simulate(&["--scenario", "no-such-scenario"], &out),
        &["no-such-scenario"],
    );
    assert_user_error(
        &simulate(&["--scenario", "/nonexistent/dir/x.toml"], &out),
        &["/nonexistent/dir/x.toml"],
    );
    assert!(!out.exists());
}

#[test]
fn bad_scenario_files_exit_1_naming_key_and_value() {
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "unknown.toml",
            "[vehicle]\nwheel_radius = 0.3\n",
            &["wheel_radius"],
        ),
        (
            "negative.toml",
            "[encoders]\nrate_hz = -50.0\n",
            &["encoders.rate_hz", "-50"],
        ),
        (
            "steer.toml",
            "[vehicle]\nmax_steer_rad = 1.5708\n",
            &["vehicle.max_steer_rad", "1.5708"],
        ),
        (
            "empty.toml",
            "[route]\ncommands = []\n",
            &["route.commands", "empty"],
        ),
    ];
    for (name, text, needles) in cases {
        let p = tmp(name);
        std::fs::write(&p, text).unwrap();
        let o = simulate(&["--scenario", p.to_str().unwrap()], &tmp("bad.mcap"));
        let mut all: Vec<&str> = needles.to_vec();
        all.push(name);
        assert_user_error(&o, &all);
    }
}

const DECODE: &str = r#"
import sys, collections
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
counts = collections.Counter()
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    for schema, channel, message, ros_msg in reader.iter_decoded_messages():
        assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
        counts[(channel.topic, schema.name)] += 1
        if channel.topic == "/imu":
            assert ros_msg.header.frame_id == "imu_link"
            assert abs(ros_msg.linear_acceleration.z - 9.80665) < 1.0
        if channel.topic == "/simulation/p3d":
            assert ros_msg.child_frame_id == "base_link"
for (t, s), n in sorted(counts.items()):
    print(t, s, n)
"#;

#[test]
fn every_message_decodes_with_foxglove_ros2_decoder() {
    let Ok(py) = std::env::var("RECKON_PY") else {
        eprintln!("skipped: RECKON_PY not set (python with mcap, mcap-ros2-support)");
        return;
    };
    let out = tmp("decode.mcap");
    let o = simulate(&["--scenario", "quay-outage", "--duration", "45"], &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = Command::new(py)
        .args(["-c", DECODE, out.to_str().unwrap()])
        .output()
        .expect("python");
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        o.status.success(),
        "decode failed: {}\n{text}",
        String::from_utf8_lossy(&o.stderr)
    );
    let count = |topic: &str| -> usize {
        text.lines()
            .find(|l| l.starts_with(&format!("{topic} ")))
            .and_then(|l| l.split_whitespace().last())
            .and_then(|n| n.parse().ok())
            .unwrap_or(0)
    };
    // 45 s: IMU 100 Hz and truth 60 Hz with both ends, GNSS 5 Hz until the outage at 40 s
    assert_eq!(count("/imu"), 4501, "{text}");
    assert_eq!(count("/simulation/p3d"), 2701, "{text}");
    assert_eq!(count("/odometry/gps"), 200, "{text}");
    assert_eq!(count("/odometry/wheel"), 2250, "{text}");
    assert_eq!(count("/tf_static"), 1, "{text}");
    assert!(
        count("/joint_states") > 4000 && count("/simulation/cmd_vel") > 800,
        "{text}"
    );
    for ty in [
        "sensor_msgs/msg/Imu",
        "nav_msgs/msg/Odometry",
        "sensor_msgs/msg/JointState",
        "geometry_msgs/msg/Twist",
        "tf2_msgs/msg/TFMessage",
    ] {
        assert!(text.contains(ty), "{ty} missing: {text}");
    }
}
