//! `reckon info` end to end: the table, `--json`, and exit code 1 with the file named on bad
//! input.

use reckon_io::fixtures::synthetic_drive;
use reckon_io::mcap_io::McapWriter;
use std::process::Command;

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("reckon-io-info-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn info_lists_topics_counts_and_rates() {
    let p = tmp("drive.mcap");
    let mut w = McapWriter::create(&p).unwrap();
    for r in synthetic_drive(4.0, 100.0, 50.0) {
        w.write(&r).unwrap();
    }
    w.finish().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_reckon"))
        .args(["info", "--json"])
        .arg(&p)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["messages"], 600);
    assert_eq!(v["format"], "mcap");
    assert_eq!(v["topics"]["/imu"]["count"], 400);
    assert_eq!(v["topics"]["/imu"]["type"], "sensor_msgs/msg/Imu");
    // 200 messages 20 ms apart: (200 − 1) / 3.98 s = 50 Hz
    let rate = v["topics"]["/odometry/wheel"]["rate_hz"].as_f64().unwrap();
    assert!((rate - 50.0).abs() < 1e-9, "{rate}");
    assert!((v["duration_s"].as_f64().unwrap() - 3.99).abs() < 1e-9);

    let out = Command::new(env!("CARGO_BIN_EXE_reckon"))
        .arg("info")
        .arg(&p)
        .output()
        .unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("/odometry/wheel") && text.contains("nav_msgs/msg/Odometry"),
        "{text}"
    );
}

#[test]
fn info_on_bad_input_exits_1_naming_the_file() {
    let p = tmp("broken.mcap");
    std::fs::write(&p, b"not an mcap").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_reckon"))
        .arg("info")
        .arg(&p)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("broken.mcap") && err.contains("wrong magic"),
        "{err}"
    );
}
