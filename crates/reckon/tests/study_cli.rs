//! End-to-end runs of `reckon study` and `reckon demo` on built-in scenarios.

mod common;

use std::process::Command;

fn reckon() -> Command {
    Command::new(env!("CARGO_BIN_EXE_reckon"))
}

#[test]
fn study_json_has_the_design_keys_and_is_deterministic() {
    let args = [
        "study",
        "--scenario",
        "straight",
        "--seeds",
        "2",
        "--filters",
        "ekf",
        "--sensors",
        "wheel,wheel+gyro",
        "--json",
    ];
    let a = reckon().args(args).output().expect("runs");
    common::assert_success(&a);
    let b = reckon().args(args).output().expect("runs");
    assert_eq!(a.stdout, b.stdout, "same seed, same bytes");
    let v: serde_json::Value = serde_json::from_slice(&a.stdout).expect("one JSON object");
    let rows = v["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 2);
    for r in rows {
        assert_eq!(r["filter"], "ekf");
        assert_eq!(r["seeds"], 2);
        for t in ["5", "30", "60"] {
            let cell = &r["drift_m"][t];
            assert!(cell["mean"].as_f64().expect("mean") >= 0.0, "{r}");
            assert!(cell["p95"].as_f64().expect("p95") >= cell["mean"].as_f64().unwrap() - 1e-12);
        }
    }
}

#[test]
fn standstill_wheel_odometry_does_not_drift() {
    // At rest the encoders count no ticks: wheel-only dead reckoning must stay put (drift 0,
    // allowing 1 mm for the filter's start-up).
    let out = reckon()
        .args([
            "study",
            "--scenario",
            "standstill",
            "--seeds",
            "2",
            "--filters",
            "ekf",
            "--sensors",
            "wheel",
            "--json",
        ])
        .output()
        .expect("runs");
    let v: serde_json::Value = common::success_json(&out);
    for t in ["5", "30", "60"] {
        let d = v["rows"][0]["drift_m"][t]["p95"].as_f64().expect("p95");
        assert!(d < 1e-3, "drift at {t} s is {d} m");
    }
}

#[test]
fn unknown_scenario_and_sensor_set_exit_1_naming_them() {
    let out = reckon()
        .args(["study", "--scenario", "no-such-place", "--seeds", "1"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no-such-place"));
    let out = reckon()
        .args([
            "study",
            "--scenario",
            "straight",
            "--seeds",
            "1",
            "--sensors",
            "sonar",
        ])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("sonar"));
    let out = reckon()
        .args(["study", "--seeds", "x"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(1), "usage errors are user errors");
}

#[test]
fn demo_writes_a_self_contained_report_and_four_rows() {
    let dir = std::env::temp_dir().join(format!("reckon-demo-test-{}", std::process::id()));
    let out = reckon()
        .args(["demo", "--seeds", "1", "--out"])
        .arg(&dir)
        .output()
        .expect("runs");
    common::assert_success(&out);
    let table = String::from_utf8_lossy(&out.stdout);
    for set in ["wheel", "wheel+gyro", "wheel+imu", "imu"] {
        assert!(table.contains(&format!("| {set} |")), "{table}");
    }
    let html = std::fs::read_to_string(dir.join("report.html")).expect("report written");
    assert!(html.contains("<svg"));
    assert!(!html.contains("<script"));
    assert!(!html.contains("src=\"http"));
    let _ = std::fs::remove_dir_all(&dir);
}
