//! `reckon fuse --filter eskf` and `--sensors` presets on a simulated recording with truth.

mod common;

use std::path::PathBuf;
use std::process::Command;

fn reckon() -> Command {
    Command::new(env!("CARGO_BIN_EXE_reckon"))
}

/// One file per test (`tag`): tests run in parallel and each removes its file at the end.
fn simulated_quay(tag: &str) -> PathBuf {
    let path = std::env::temp_dir().join(format!(
        "reckon-fuse-eskf-{tag}-{}.mcap",
        std::process::id()
    ));
    let out = reckon()
        .args(["simulate", "--scenario", "quay-outage", "--seed", "5", "-o"])
        .arg(&path)
        .output()
        .expect("runs");
    common::assert_success(&out);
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
    common::success_json(&out)
}

#[test]
fn eskf_and_ekf_presets_report_calibration_and_metrics_against_truth() {
    let path = simulated_quay("t1");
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
    let path = simulated_quay("t2");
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
    let path = simulated_quay("t3");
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

#[test]
fn wheels_joint_states_lets_the_eskf_see_wheel_spin() {
    // Through the binary, as a user would: the slippery patch recorded to MCAP, the ESKF on
    // raw joint states reports the spin and lock events with their intervals (the braking
    // skid 17–21 s among them) and ends closer to the truth than on the odometry twist.
    let path = std::env::temp_dir().join(format!("reckon-fuse-slip-{}.mcap", std::process::id()));
    let out = reckon()
        .args([
            "simulate",
            "--scenario",
            "slippery-patch",
            "--seed",
            "2",
            "-o",
        ])
        .arg(&path)
        .output()
        .expect("runs");
    common::assert_success(&out);
    let base = ["--filter", "eskf", "--sensors", "wheel+gyro"];
    let raw = fuse_json(&path, &[&base[..], &["--wheels", "joint-states"]].concat());
    let twist = fuse_json(&path, &base);
    let slip = &raw["slip"];
    assert!(slip["events"].as_u64().unwrap() >= 3, "{slip}");
    let skid = slip["intervals"]
        .as_array()
        .unwrap()
        .iter()
        .any(|iv| iv[0].as_f64().unwrap() < 17.5 && iv[1].as_f64().unwrap() > 20.0);
    assert!(skid, "the braking skid is one interval: {slip}");
    assert_eq!(
        twist["slip"]["events"], 0,
        "no front wheels, no front/rear test"
    );
    let err = |j: &serde_json::Value| j["metrics"]["final_error_m"].as_f64().unwrap();
    assert!(err(&raw) < err(&twist), "{} vs {}", err(&raw), err(&twist));
    // the rl filters fuse the twist only: asking them for joint states is a usage error
    let out = reckon()
        .arg("fuse")
        .arg(&path)
        .args(["--sensors", "wheel+gyro", "--wheels", "joint-states"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--wheels"));
    let _ = std::fs::remove_file(&path);
}

/// Issue 16: a sensor set is parsed once, the same way for every filter — "Gyro + Wheel"
/// (any order, any case) is `wheel+gyro` for the EKF and the ESKF alike; a set that does not
/// exist is refused by both with the same message.
#[test]
fn issue16_sensor_set_spelling_is_the_same_for_every_filter() {
    let path = simulated_quay("t16");
    for filter in ["ekf", "eskf"] {
        let canonical = fuse_json(&path, &["--filter", filter, "--sensors", "wheel+gyro"]);
        let spelled = fuse_json(&path, &["--filter", filter, "--sensors", "Gyro + Wheel"]);
        assert_eq!(canonical["final"], spelled["final"], "{filter}");
        let out = reckon()
            .arg("fuse")
            .arg(&path)
            .args(["--filter", filter, "--sensors", "wheel+lidar"])
            .output()
            .expect("runs");
        assert_eq!(out.status.code(), Some(1), "{filter}: a user error");
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains("unknown part 'lidar'"), "{filter}: {e}");
    }
    std::fs::remove_file(&path).unwrap();
}

/// Issue 16: `fuse --json` spills the metrics' inputs to `TMPDIR`; without a writable one it
/// keeps them in memory, says so once, and gives the same metrics to the bit.
#[test]
fn issue16_metrics_without_a_writable_tmpdir_are_the_same_and_warned() {
    let path = simulated_quay("tmpdir");
    for filter in ["ekf", "eskf"] {
        let args = ["--filter", filter, "--sensors", "wheel+gyro"];
        let spilled = fuse_json(&path, &args);
        let out = reckon()
            .arg("fuse")
            .arg(&path)
            .args(args)
            .arg("--json")
            .env("TMPDIR", "/nonexistent-reckon-tmpdir")
            .output()
            .expect("runs");
        let stderr = String::from_utf8_lossy(&out.stderr).to_string();
        let in_memory = common::success_json(&out);
        assert_eq!(
            serde_json::to_string(&spilled["metrics"]).unwrap(),
            serde_json::to_string(&in_memory["metrics"]).unwrap()
        );
        assert!(spilled["metrics"]["pairs"].as_u64().unwrap() > 1000);
        assert_eq!(
            stderr.matches("warning").count(),
            1,
            "{filter}: one warning naming the directory: {stderr}"
        );
        assert!(stderr.contains("/nonexistent-reckon-tmpdir"), "{stderr}");
    }
    let _ = std::fs::remove_file(&path);
}
