//! `reckon fuse --filter eskf` and `--sensors` presets on a simulated recording with truth.

use std::path::PathBuf;
use std::process::Command;

fn reckon() -> Command {
    Command::new(env!("CARGO_BIN_EXE_reckon"))
}

fn simulated_quay() -> PathBuf {
    let path = std::env::temp_dir().join(format!("reckon-fuse-eskf-{}.mcap", std::process::id()));
    let out = reckon()
        .args(["simulate", "--scenario", "quay-outage", "--seed", "5", "-o"])
        .arg(&path)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    path
}

fn fuse_json(path: &PathBuf, extra: &[&str]) -> serde_json::Value {
    let out = reckon()
        .arg("fuse")
        .arg(path)
        .args(extra)
        .arg("--json")
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

#[test]
fn eskf_and_ekf_presets_report_calibration_and_metrics_against_truth() {
    let path = simulated_quay();
    let eskf = fuse_json(&path, &["--filter", "eskf", "--sensors", "wheel+gyro+gnss"]);
    // The drive ends 73 s after GNSS returns (5 Hz fixes, σ = 2 cm): the end error is a few σ
    // of the fix noise at most.
    let final_err = eskf["metrics"]["final_error_m"].as_f64().expect("metrics");
    assert!(final_err < 0.1, "final error {final_err} m");
    // Tyres 1 % under nominal radius, loaded by 2 t: odometry over-counts, the learned scale
    // must come out below 1 by at least the 1 % radius error.
    let scale = eskf["calibration"]["wheel_radius_scale"]
        .as_f64()
        .expect("scale");
    assert!(scale < 0.99 && scale > 0.95, "wheel radius scale {scale}");
    assert!(eskf["inputs"]["/odometry/gps"]["used"].as_u64().unwrap() > 100);
    let ekf = fuse_json(&path, &["--sensors", "wheel+gyro+gnss"]);
    assert_eq!(ekf["filter"], "ekf");
    assert!(ekf["metrics"]["pairs"].as_u64().unwrap() > 1000);
    let _ = std::fs::remove_file(&path);
}

#[test]
fn unknown_filter_and_missing_config_exit_1() {
    let path = simulated_quay();
    let out = reckon()
        .arg("fuse")
        .arg(&path)
        .args(["--filter", "pf", "--sensors", "wheel"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("pf"));
    let out = reckon().arg("fuse").arg(&path).output().expect("runs");
    assert_eq!(out.status.code(), Some(1), "neither --config nor --sensors");
    let _ = std::fs::remove_file(&path);
}

#[test]
fn remap_feeds_a_renamed_topic_to_the_configured_input() {
    // The wheel preset listens on /odometry/wheel; remapping that topic away leaves the filter
    // without input (exit 1 naming the topic), remapping it back restores the same result.
    let path = simulated_quay();
    let direct = fuse_json(&path, &["--sensors", "wheel"]);
    let out = reckon()
        .arg("fuse")
        .arg(&path)
        .args([
            "--sensors",
            "wheel",
            "--remap",
            "/odometry/wheel:=/elsewhere",
        ])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/odometry/wheel"));
    let back = fuse_json(
        &path,
        &[
            "--sensors",
            "wheel",
            "--remap",
            "/odometry/wheel:=/odometry/wheel",
        ],
    );
    assert_eq!(direct["final"], back["final"]);
    let _ = std::fs::remove_file(&path);
}
