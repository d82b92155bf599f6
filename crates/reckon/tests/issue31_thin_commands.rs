//! Issue 31, the restructuring's checks end to end: plain integration runs wherever a filter
//! runs (the study's HTML report, the live node), and one `fuse` opens its recording once.
//!
//! The Husky bag part runs with `RECKON_TEST_DATA` (or `../../../shared/data`); the open
//! counts need `strace` (skipped, saying so, without it); the live node test needs the
//! feature `ros2` and runs on its own ROS domain.

mod issue17_common;
use issue17_common::*;
use std::path::{Path, PathBuf};
use std::process::Command;

fn json_of(o: &std::process::Output) -> serde_json::Value {
    assert!(o.status.success(), "reckon failed: {}", stderr(o));
    serde_json::from_slice(&o.stdout).expect("one JSON object on stdout")
}

/// `study --report` writes plain's row beside the EKF's, with the numbers of `study --json`
/// (the same run: seeds and scenario fixed), and its own trajectory section.
#[test]
fn issue31_plain_in_the_study_report() {
    let d = scratch("31-report");
    let html = d.join("report.html");
    let args = [
        "study",
        "--scenario",
        "straight",
        "--seeds",
        "2",
        "--sensors",
        "wheel+gyro",
        "--filters",
        "ekf,plain",
    ];
    let j = json_of(&reckon(&[&args[..], &["--json"]].concat()));
    let o = reckon(&[&args[..], &["--report", s(&html)]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&html).expect("the report");
    let row = j["rows"]
        .as_array()
        .expect("rows")
        .iter()
        .find(|r| r["filter"] == "plain")
        .expect("a plain row");
    let cell = |t: &str| {
        let m = &row["drift_m"][t];
        format!(
            "<td>{:.2} ({:.2})</td>",
            m["mean"].as_f64().unwrap(),
            m["p95"].as_f64().unwrap()
        )
    };
    let want = format!(
        "<tr><td>wheel+gyro</td><td>plain</td>{}{}{}",
        cell("5"),
        cell("30"),
        cell("60")
    );
    assert!(
        text.contains(&want),
        "no {want} in the report's drift table"
    );
    assert!(
        text.contains("<h2>Trajectories and error, plain"),
        "no plain section"
    );
    std::fs::remove_dir_all(&d).ok();
}

/// The paths `fuse` opened (openat, successful), as `strace -f` saw them.
fn opened_by_fuse(args: &[&str]) -> Option<Vec<String>> {
    let Ok(st) = Command::new("strace").arg("-V").output() else {
        eprintln!("skipped: no strace");
        return None;
    };
    assert!(st.status.success());
    let log = std::env::temp_dir().join(format!("reckon-31-strace-{}.log", std::process::id()));
    let o = Command::new("strace")
        .args(["-f", "-qq", "-e", "trace=openat", "-o"])
        .arg(&log)
        .arg(env!("CARGO_BIN_EXE_reckon"))
        .arg("fuse")
        .args(args)
        .output()
        .expect("strace runs");
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&log).expect("the strace log");
    std::fs::remove_file(&log).ok();
    Some(
        text.lines()
            .filter(|l| l.contains("openat(") && !l.contains("= -1"))
            .filter_map(|l| l.split('"').nth(1).map(String::from))
            .collect(),
    )
}

fn times_opened(opened: &[String], path: &Path) -> usize {
    opened.iter().filter(|p| Path::new(p) == path).count()
}

/// One `fuse` opens its recording once: the file the format is detected on is the one read
/// (it was opened twice, once to read the magic), a CSV folder is listed once and each of
/// its files opened once.
#[test]
fn issue31_one_fuse_opens_its_recording_once() {
    let d = scratch("31-open-once");
    let mcap = simulated(&d, "drive.mcap", "3");
    for filter in ["ekf", "ukf", "eskf", "plain"] {
        let Some(opened) = opened_by_fuse(&[
            s(&mcap),
            "--filter",
            filter,
            "--sensors",
            "wheel+gyro",
            "--json",
        ]) else {
            return;
        };
        assert_eq!(times_opened(&opened, &mcap), 1, "{filter}: {opened:?}");
    }
    let csv = csv_recording(&d, "csv", 2, &[]);
    let cfg = imu_config(&d, "");
    let opened = opened_by_fuse(&[s(&csv), "--config", s(&cfg), "--json"]).expect("strace");
    assert_eq!(times_opened(&opened, &csv), 1, "{opened:?}");
    assert_eq!(times_opened(&opened, &csv.join("imu.csv")), 1, "{opened:?}");
    let base = match std::env::var("RECKON_TEST_DATA") {
        Ok(p) => PathBuf::from(p),
        Err(_) => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    let rl = base.join("robot_localization");
    let bag = rl.join("test1.bag");
    if bag.exists() {
        let opened = opened_by_fuse(&[
            s(&bag),
            "--config",
            s(&rl.join("ekf_bag1.yaml")),
            "--tf",
            "base_link imu_link 0 -0.3 0.52 1.570796327 0 -1.570796327",
        ])
        .expect("strace");
        assert_eq!(times_opened(&opened, &bag), 1, "{opened:?}");
    } else {
        eprintln!("skipped the Husky bag: no RECKON_TEST_DATA");
    }
    std::fs::remove_dir_all(&d).ok();
}

/// `reckon node --filter plain` on a live graph fed by `reckon play`: it reads both inputs,
/// ends on the pose `fuse --filter plain` gives offline, and publishes on the node's 30 Hz
/// timer (rl's default `frequency`): at most one estimate per tick while `play` runs (about
/// 7 s: 1 s of wait, 6 s of drive; it published one per gyro sample, 100 Hz, before).
#[cfg(feature = "ros2")]
#[test]
fn issue31_plain_in_the_live_node() {
    use std::process::Stdio;
    let d = scratch("31-live-plain");
    let rec = simulated(&d, "drive.mcap", "6");
    let offline = json_of(&reckon(&[
        "fuse",
        s(&rec),
        "--filter",
        "plain",
        "--sensors",
        "wheel+gyro",
        "--json",
    ]));
    let domain = (100 + (std::process::id() * 7 + 31) % 130).to_string();
    let node = Command::new(env!("CARGO_BIN_EXE_reckon"))
        .args(["node", "--filter", "plain", "--sensors", "wheel+gyro"])
        .args(["--duration", "12", "--json"])
        .env("ROS_DOMAIN_ID", &domain)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the node");
    std::thread::sleep(std::time::Duration::from_secs(2));
    let t0 = std::time::Instant::now();
    let play = Command::new(env!("CARGO_BIN_EXE_reckon"))
        .args(["play", s(&rec)])
        .env("ROS_DOMAIN_ID", &domain)
        .output()
        .expect("play");
    assert!(play.status.success(), "{}", stderr(&play));
    let played_s = t0.elapsed().as_secs_f64();
    let live = json_of(&node.wait_with_output().expect("the node ends"));
    assert_eq!(live["filter"], "plain");
    for topic in ["/imu", "/odometry/wheel"] {
        let recorded = offline["inputs"][topic]["used"]
            .as_u64()
            .expect("offline count");
        let used = live["inputs"][topic]["used"].as_u64().expect("live count");
        // best-effort delivery on one machine: all but a few
        assert!(
            used <= recorded && used + 5 >= recorded,
            "{topic}: {used} of {recorded}"
        );
    }
    let estimates = live["estimates"].as_u64().expect("estimates");
    let most = (30.0 * played_s).ceil() as u64 + 1;
    assert!(
        estimates > 0 && estimates <= most,
        "{estimates} estimates in {played_s:.1} s of playback (at most {most})"
    );
    for k in ["x", "y", "yaw"] {
        let (a, b) = (
            live["final"][k].as_f64().unwrap(),
            offline["final"][k].as_f64().unwrap(),
        );
        assert!((a - b).abs() < 1e-3, "{k}: live {a}, offline {b}");
    }
    std::fs::remove_dir_all(&d).ok();
}
