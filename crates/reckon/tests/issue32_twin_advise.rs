//! A twin written by `reckon twin` carries GNSS outages (every 300 s for 120 s after the
//! initial rest), so `study` and `advise` run on it as written; and advise, which simulates
//! each drive only as far as its first outage needs, answers exactly as with whole drives.

use reckon_core::msg::topics;
use std::path::PathBuf;
use std::process::{Command, Output};

fn reckon(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_reckon"))
        .args(args)
        .output()
        .expect("run reckon")
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "exit {:?}\nstdout: {}\nstderr: {}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("reckon-issue32-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// 100 s at rest, then 4 km at 6 m/s (about 670 s): a speed-only bus at 1 Hz, a 50 Hz gyro,
/// GNSS at 1 Hz without gaps.
const DRIVE: &str = r#"
name = "drive"
duration_s = 760.0
[route]
waypoints = [[0.0, 0.0, 6.0], [1000.0, 0.0, 6.0], [1000.0, 1000.0, 6.0], [0.0, 1000.0, 6.0], [0.0, 2000.0, 6.0]]
stops = [{ waypoint = 0, duration_s = 100.0 }]
max_lateral_accel_mps2 = 2.0
[vehicle]
max_accel_mps2 = 1.5
[imu]
profile = "industrial"
rate_hz = 50.0
[encoders]
enabled = false
[steering]
enabled = false
[vehicle_bus]
rate_hz = 1.0
speed_noise_mps = 0.05
[gnss]
rate_hz = 1.0
noise_m = 1.0
"#;

const SPACE: &str = r#"
sensor_sets = ["wheel", "wheel+gyro", "imu"]
filters = ["ekf", "eskf"]
imu_grades = ["cheap"]
imu_rates_hz = [100.0]
encoder_ticks = [1024]
gnss_rates_hz = [1.0]
"#;

#[test]
fn issue32_twin_outages_run_in_study_and_advise_answers_as_with_whole_drives() {
    let d = tmp("twin");
    let sc = d.join("drive.toml");
    std::fs::write(&sc, DRIVE).unwrap();
    let rec = d.join("drive.mcap");
    ok(&reckon(&[
        "simulate",
        "--scenario",
        sc.to_str().unwrap(),
        "--seed",
        "3",
        "-o",
        rec.to_str().unwrap(),
    ]));
    let twin = d.join("twin.toml");
    ok(&reckon(&[
        "twin",
        rec.to_str().unwrap(),
        "--truth-topic",
        topics::TRUTH,
        "--gnss-topic",
        topics::GPS,
        "-o",
        twin.to_str().unwrap(),
    ]));
    let text = std::fs::read_to_string(&twin).unwrap();
    // the rest ends at 100 s, the drive at 760 s: the windows from 300 s and from 600 s
    let s = reckon_sim::Scenario::from_toml_str(&text).expect("the twin parses");
    assert_eq!(
        s.gnss_outages(),
        vec![(300.0, 420.0), (600.0, 720.0)],
        "{text}"
    );
    assert!(
        text.contains("# 2 outages of 120 s every 300 s from 300 s"),
        "the key says where it comes from:\n{text}"
    );
    // study dead-reckons through the first outage as written
    let j: serde_json::Value = serde_json::from_str(&ok(&reckon(&[
        "study",
        "--scenario",
        twin.to_str().unwrap(),
        "--sensors",
        "wheel+gyro+gnss",
        "--filters",
        "ekf",
        "--seeds",
        "1",
        "--drift-times",
        "30",
        "--json",
    ])))
    .unwrap();
    let drift = j.to_string();
    assert!(drift.contains("\"30\""), "a drift at 30 s: {drift}");
    // advise: cut drives and whole drives give the same answer, byte for byte
    let space = d.join("space.toml");
    std::fs::write(&space, SPACE).unwrap();
    let advise = |extra: &[&str]| -> serde_json::Value {
        let mut args = vec![
            "advise",
            "--scenario",
            twin.to_str().unwrap(),
            "--space",
            space.to_str().unwrap(),
            "--require",
            "p95 drift at 30 s <= 5 m",
            "--seeds",
            "2",
            "--min-seeds",
            "2",
            "--json",
            "--timing",
        ];
        args.extend_from_slice(extra);
        serde_json::from_str(&ok(&reckon(&args))).unwrap()
    };
    let mut cut = advise(&[]);
    let mut whole = advise(&["--whole-drives"]);
    let (tc, tw) = (cut["timing"].take(), whole["timing"].take());
    assert_eq!(cut, whole);
    assert_eq!(cut["evaluated"], 6);
    // 2 seeds to 420 s + 10 s + 3 s (the 1 Hz GNSS is the slowest stream) = 433 s each; the
    // whole drives about 760 s (the recording's span)
    let sim = |t: &serde_json::Value| t["simulated_s"].as_f64().unwrap();
    assert!((sim(&tc) - 2.0 * 433.0).abs() < 1e-6, "{tc}");
    assert!((sim(&tw) - 2.0 * 760.0).abs() < 2.0, "{tw}");
    assert_eq!(tc["simulated_whole_s"], tw["simulated_s"]);
    // the twin's 100 s rest is no longer than the 120 s a search keeps of an initial rest:
    // nothing is cut, nothing is said, and `--full-rest` gives the same answer
    let o = reckon(&[
        "advise",
        "--scenario",
        twin.to_str().unwrap(),
        "--space",
        space.to_str().unwrap(),
        "--require",
        "p95 drift at 30 s <= 5 m",
        "--seeds",
        "2",
        "--min-seeds",
        "2",
        "--json",
        "--full-rest",
    ]);
    let mut full: serde_json::Value = serde_json::from_str(&ok(&o)).unwrap();
    full["timing"].take(); // as `cut`'s, taken above: a null
    assert_eq!(full, cut);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("initial rest:"), "{err}");
}
