//! The presets on a real car drive reckon was not tuned on (Kingston 2008: 1 Hz OBD speed
//! without yaw rate, a 10 Hz tactical IMU, 528 s of initial rest, GPS with multipath),
//! judged against the SPAN reference by APE after SE(2) alignment, and against plain
//! integration (speed × heading from the gyro, bias from the initial rest), which every
//! result must not be worse than. Skipped, saying so, when `RECKON_TEST_DATA` is unset and
//! `../../../shared/data` is absent.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn kingston() -> Option<PathBuf> {
    let base = match std::env::var("RECKON_TEST_DATA") {
        Ok(d) => PathBuf::from(d),
        Err(_) => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    let d = base.join("kingston2008");
    if d.join("recording").exists() {
        Some(d)
    } else {
        eprintln!("skipped: {} not found (set RECKON_TEST_DATA)", d.display());
        None
    }
}

fn reckon(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_reckon"))
        .args(args)
        .output()
        .expect("run reckon")
}

fn json_of(o: &Output) -> serde_json::Value {
    assert!(
        o.status.success(),
        "reckon failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("one JSON object")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("reckon-acc-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

/// `fuse` over the Kingston recording with `args`: its JSON and (APE RMSE, APE max) after
/// SE(2) alignment against `reference.tum`.
fn fuse(k: &Path, dir: &Path, tag: &str, args: &[&str]) -> (serde_json::Value, f64, f64) {
    let est = dir.join(format!("{tag}.tum"));
    let rec = k.join("recording");
    let mut a = vec!["fuse", s(&rec), "--json", "-o", s(&est)];
    a.extend_from_slice(args);
    let j = json_of(&reckon(&a));
    let truth = k.join("reference.tum");
    let m = json_of(&reckon(&[
        "eval",
        s(&est),
        "--truth",
        s(&truth),
        "--align",
        "se2",
        "--json",
    ]));
    let ape = m["ape"]["rmse"].as_f64().expect("rmse");
    let max = m["ape"]["max"].as_f64().expect("max");
    eprintln!("{tag}: APE {ape:.3} m, max {max:.3} m");
    (j, ape, max)
}

/// The rl presets without GNSS: the 528 s initial rest's mean rate is removed (the plain
/// integration test measures 4.0e-5 rad/s on z: the vertical earth rate 5.1e-5 at 44.2° N
/// less the HG1700's own bias), the odometry's yaw rate (`twist.covariance[35] = 1000`) is
/// left out, and the EKF and UKF end within 5 % of plain integration (80.7 m before: the
/// bias integrated for an hour).
#[test]
fn issue30_rl_presets_on_kingston_are_within_5_percent_of_plain_integration() {
    let Some(k) = kingston() else { return };
    let dir = tmp("rl");
    let (_, plain, _) = fuse(
        &k,
        &dir,
        "plain",
        &["--filter", "plain", "--sensors", "wheel+gyro"],
    );
    for filter in ["ekf", "ukf"] {
        let (j, ape, _) = fuse(
            &k,
            &dir,
            filter,
            &["--filter", filter, "--sensors", "wheel+gyro"],
        );
        assert!(ape <= 1.05 * plain, "{filter}: APE {ape} vs plain {plain}");
        let bias = j["gyro_bias"][2].as_f64().expect("a bias");
        assert!((bias - 4.0e-5).abs() < 0.2e-5, "{filter}: bias {bias}");
        let rest = &j["rest"];
        let d = rest["end_s"].as_f64().unwrap() - rest["start_s"].as_f64().unwrap();
        // from the IMU's first rate (1.09 s after the first record) to the last one at or
        // before the last zero speed reading: 526.9 s of 10 Hz rates, 5270 of them (plain
        // integration's clock starts at the first, so it averages one fewer)
        assert!((d - 526.9).abs() < 0.05, "{filter}: rest {rest}");
        assert_eq!(rest["samples"], 5270, "{filter}: rest {rest}");
        let off = j["disabled"].to_string();
        assert!(off.contains("odom0.vyaw"), "{filter}: {off}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The EKF preset with the GPS fixes: the χ² gate on the receiver's covariance keeps out the
/// multipath outliers (inspect counts more than 24 fixes over 15 m off) and re-acquires
/// after runs of rejections; the rejections are in the JSON. 3.23 m (max 45.7) before.
#[test]
fn issue30_ekf_preset_with_gps_gates_multipath() {
    let Some(k) = kingston() else { return };
    let dir = tmp("ekf-gnss");
    let (j, ape, _) = fuse(
        &k,
        &dir,
        "ekf_gnss",
        &["--sensors", "wheel+gyro+gnss", "--gnss-topic", "/gps/fix"],
    );
    assert!(ape <= 3.0, "APE {ape}");
    let gate = &j["gnss_gate"];
    let rejected = gate["rejected"].as_u64().expect("rejections counted");
    assert!(rejected >= 24, "{gate}");
    assert_eq!(
        j["inputs"]["/odometry/gps"]["rejected"].as_u64(),
        Some(rejected),
        "{j}"
    );
    assert!(
        (gate["chi2"].as_f64().unwrap() - 13.816).abs() < 1e-9,
        "{gate}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The ESKF's GNSS gate (`sensors.gnss_reject_nis`, 13.8 = χ²₂ at 99.9 %) in `inspect`'s
/// file for Kingston: fixes over the gate are rejected and counted, and after
/// `gnss_reacquire_after` rejections in a row the next fix is taken; the JSON's topic counts
/// and the gate's agree.
#[test]
fn issue30_eskf_gnss_gate_counts_rejections_and_reacquires() {
    let Some(k) = kingston() else { return };
    let dir = tmp("eskf-gate");
    let toml = dir.join("eskf.toml");
    let rec = k.join("recording");
    json_of(&reckon(&[
        "inspect",
        s(&rec),
        "--json",
        "--emit-config",
        s(&toml),
    ]));
    let text = std::fs::read_to_string(&toml).unwrap();
    assert!(text.contains("gnss_reacquire_after = 10"), "{text}");
    assert!(text.contains("gnss_reject_nis = 13.8"), "{text}");
    let (j, ape, _) = fuse(
        &k,
        &dir,
        "eskf_gated",
        &["--filter", "eskf", "--config", s(&toml)],
    );
    let g = &j["gnss"];
    let rejected = g["rejected"].as_u64().expect("counted");
    let reacquired = g["reacquired"].as_u64().expect("counted");
    assert!(rejected >= 24, "{g}");
    // each re-acquisition follows at least 10 rejections
    assert!(rejected >= 10 * reacquired, "{g}");
    assert_eq!(j["inputs"]["/gps/fix"]["rejected"].as_u64(), Some(rejected));
    eprintln!("ESKF, inspect's file with the gate: APE {ape:.2} m");
    std::fs::remove_dir_all(&dir).ok();
}

/// The ESKF on Kingston against plain integration and with its GPS:
/// - without GNSS the preset ends no further from the reference than plain integration, and
///   with `inspect --without-gnss`'s file (its wheel scale started at the recording's GNSS
///   speed ratio: the OBD speed reads about 1.2 % low) at most 0.95× as far;
/// - with `/gps/fix` the preset is within 1.5 m RMS and 10 m at worst: the multipath bursts
///   (up to 80 m off for 6 s with a stated σ of 2 m) are gated, and the car's one reversal at
///   the end (22 m at 0.8 m/s, which the unsigned OBD speed reads as forward) is found against
///   the fixes and driven backwards.
#[test]
fn issue30_the_eskf_on_kingston_beats_plain_and_follows_its_gps() {
    let Some(k) = kingston() else { return };
    let dir = tmp("eskf-kingston");
    let (_, plain, _) = fuse(
        &k,
        &dir,
        "plain",
        &["--filter", "plain", "--sensors", "wheel+gyro"],
    );
    let (_, preset, _) = fuse(
        &k,
        &dir,
        "eskf",
        &["--filter", "eskf", "--sensors", "wheel+gyro"],
    );
    assert!(preset <= plain, "ESKF {preset} vs plain {plain}");
    let toml = dir.join("dead-reckoning.toml");
    let rec = k.join("recording");
    json_of(&reckon(&[
        "inspect",
        s(&rec),
        "--json",
        "--without-gnss",
        "--emit-config",
        s(&toml),
    ]));
    let (_, file, _) = fuse(
        &k,
        &dir,
        "eskf_file",
        &["--filter", "eskf", "--config", s(&toml)],
    );
    assert!(
        file <= 0.95 * plain,
        "inspect's file {file} vs plain {plain}"
    );
    let (j, ape, max) = fuse(
        &k,
        &dir,
        "eskf_gps",
        &[
            "--filter",
            "eskf",
            "--sensors",
            "wheel+gyro+gnss",
            "--gnss-topic",
            "/gps/fix",
        ],
    );
    assert!(ape <= 1.5 && max <= 10.0, "APE {ape} m, max {max} m");
    let d = &j["gnss"]["direction"];
    assert_eq!(d["unsigned"], true, "{d}");
    assert_eq!(d["reverse"], 1, "{d}");
    assert!(
        j["gnss"]["rejected"].as_u64().unwrap() >= 6,
        "{}",
        j["gnss"]
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn issue30_study_recording_takes_a_truth_file_and_lists_each_outage_window() {
    let Some(k) = kingston() else { return };
    let rec = k.join("recording");
    let truth = k.join("reference.tum");
    let j = json_of(&reckon(&[
        "study",
        "--recording",
        s(&rec),
        "--gnss-topic",
        "/gps/fix",
        "--truth",
        s(&truth),
        "--outages",
        "every=300,length=120",
        "--sensors",
        "wheel+gyro+gnss",
        "--filters",
        "ekf,eskf,plain",
        "--drift-times",
        "5,60",
        "--json",
    ]));
    // the 1 h drive (3,5xx s) has windows starting at 300, 600, …, 3300 s
    let windows = j["outages"].as_array().expect("the outage windows");
    assert_eq!(windows.len(), 11, "{windows:?}");
    assert_eq!(windows[0]["start_s"], 300.0);
    assert_eq!(windows[0]["end_s"], 420.0);
    // the car stands for its first 528 s: the first window drives (almost) nothing, and is
    // listed but not scored
    assert!(
        windows[0]["distance_m"].as_f64().unwrap() < 1.0,
        "{:?}",
        windows[0]
    );
    assert_eq!(windows[0]["scored"], false);
    assert!(windows[1..].iter().all(|w| w["scored"] == true));
    for w in windows {
        let whole = w["distance_m"].as_f64().unwrap();
        let at60 = w["distance_at_m"]["60"].as_f64().unwrap();
        let at5 = w["distance_at_m"]["5"].as_f64().unwrap();
        assert!(at5 <= at60 && at60 <= whole + 1e-9, "{w:?}");
        // a car in a city: at most 30 m/s for 120 s
        assert!(whole < 30.0 * 120.0, "{w:?}");
    }
    let row = |filter: &str| {
        j["rows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["filter"] == filter)
            .unwrap_or_else(|| panic!("a {filter} row"))
            .clone()
    };
    let drift60 = |filter: &str| {
        let row = row(filter);
        assert_eq!(row["seeds"], 10, "{row}");
        row["drift_m"]["60"]["mean"].as_f64().unwrap()
    };
    // each row says how much of the outage epochs lie inside the filter's 95 % ellipse
    for row in j["rows"].as_array().unwrap() {
        let c = row["coverage_95"]
            .as_f64()
            .unwrap_or_else(|| panic!("coverage in {row}"));
        assert!((0.0..=1.0).contains(&c), "{row}");
    }
    let (ekf, eskf) = (drift60("ekf"), drift60("eskf"));
    // plain integration has its row on the recording too (every window, a drift)
    assert!(drift60("plain") > 0.0);
    // the ESKF, which learned scale and bias while GNSS was there, drifts at most half the EKF
    assert!(
        eskf <= 0.5 * ekf,
        "ESKF {eskf:.2} m vs EKF {ekf:.2} m 60 s into the outages"
    );
    // … at most 1 % of the distance driven in those 60 s, and its 95 % bound covers at least
    // 90 % of the outage epochs
    let scored: Vec<f64> = windows[1..]
        .iter()
        .map(|w| w["distance_at_m"]["60"].as_f64().unwrap())
        .collect();
    let driven = scored.iter().sum::<f64>() / scored.len() as f64;
    assert!(eskf <= 0.01 * driven, "ESKF {eskf:.2} m of {driven:.0} m");
    let cover = row("eskf")["coverage_95"].as_f64().unwrap();
    assert!(cover >= 0.9, "ESKF coverage {cover}");

    // a reference in another clock is refused, naming the flag and the recording's time
    let dir = tmp("truth-clock");
    let shifted = dir.join("shifted.tum");
    let text = std::fs::read_to_string(&truth).unwrap();
    let moved: String = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .take(100)
        .map(|l| {
            let (t, rest) = l.split_once(' ').unwrap();
            format!("{} {rest}\n", t.parse::<f64>().unwrap() - 1e6)
        })
        .collect();
    std::fs::write(&shifted, moved).unwrap();
    let o = reckon(&[
        "study",
        "--recording",
        s(&rec),
        "--gnss-topic",
        "/gps/fix",
        "--truth",
        s(&shifted),
        "--outage",
        "600:700",
        "--sensors",
        "wheel+gyro+gnss",
        "--filters",
        "plain",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--truth: 100 poses, 0 of them within"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
