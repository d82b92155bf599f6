//! Issue 34, the live commands (feature `ros2`): `record` never replaces a file with an empty
//! recording (D1) and closes its file on SIGINT, SIGTERM and SIGHUP alike (D2); every time
//! and rate flag of `record`, `play` and `node` is refused out of range, never a panic or a
//! run without end (C7, S11); `--remap /a:=/b:=/c` is refused (P4).
//!
//! Each test runs its nodes on its own ROS domain (`ROS_DOMAIN_ID`), so that parallel runs on
//! one machine do not meet.
#![cfg(feature = "ros2")]

mod issue17_common;
use issue17_common::*;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A domain of this test process (`salt` tells the tests of one process apart).
fn domain(salt: u32) -> String {
    (100 + (std::process::id() * 7 + salt) % 130).to_string()
}

fn live(args: &[&str], domain: &str) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_reckon"));
    c.args(args).env("ROS_DOMAIN_ID", domain);
    c
}

fn run(args: &[&str], domain: &str) -> Output {
    live(args, domain).output().expect("run reckon")
}

fn spawn(args: &[&str], domain: &str) -> Child {
    live(args, domain)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start reckon")
}

fn signal(child: &Child, sig: &str) {
    let st = Command::new("kill")
        .args([&format!("-{sig}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
}

fn no_temporaries(dir: &Path) {
    let l = listing(dir);
    assert!(!l.iter().any(|n| n.contains(".tmp-")), "{l:?}");
}

#[test]
fn issue34_record_with_nothing_received_keeps_the_file_that_was_there() {
    let d = scratch("34-record-empty");
    let keep = simulated(&d, "keep.mcap", "2");
    let before = std::fs::read(&keep).unwrap();
    let link = d.join("link.mcap");
    std::os::unix::fs::symlink("keep.mcap", &link).unwrap();
    let dom = domain(1);
    for out in [&keep, &link] {
        let t0 = Instant::now();
        let o = run(
            &[
                "record",
                "-o",
                s(out),
                "--topics",
                "/typo",
                "--duration",
                "1",
            ],
            &dom,
        );
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(
            e.contains("nothing recorded") && e.contains("/typo: no publisher seen"),
            "{e}"
        );
        assert!(t0.elapsed() < Duration::from_secs(30));
        assert_eq!(
            std::fs::read(&keep).unwrap(),
            before,
            "-o {}",
            out.display()
        );
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        no_temporaries(&d);
    }
    std::fs::remove_dir_all(&d).unwrap();
}

/// `play` of `rec` on a loop and `record` of its /imu, until `sig` stops the recorder: it
/// exits 0 with a complete recording `reckon info` reads, of at least one message.
fn record_stopped_by(d: &Path, rec: &Path, sig: &str, dom: &str) {
    let out = d.join(format!("rec-{sig}.mcap"));
    let mut player = spawn(
        &[
            "play",
            s(rec),
            "--loop",
            "--wait",
            "0.5",
            "--topics",
            "/imu",
        ],
        dom,
    );
    let mut recorder = spawn(&["record", "-o", s(&out), "--topics", "/imu"], dom);
    // discovery, then a few seconds of 100 Hz IMU
    std::thread::sleep(Duration::from_secs(5));
    assert!(recorder.try_wait().unwrap().is_none(), "record ended early");
    signal(&recorder, sig);
    let deadline = Instant::now() + Duration::from_secs(20);
    while recorder.try_wait().unwrap().is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    let o = recorder.wait_with_output().unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(0), "{sig}: {e}");
    assert!(
        e.contains(sig) && e.contains("finishing the output"),
        "{sig}: {e}"
    );
    signal(&player, "TERM");
    let p = player.wait().unwrap();
    assert_eq!(p.code(), Some(0), "play stopped by SIGTERM");
    let info = run(&["info", s(&out), "--json"], dom);
    assert!(info.status.success(), "{sig}: {}", stderr(&info));
    let j: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    let n = j["topics"]["/imu"]["count"].as_u64().unwrap_or(0);
    assert!(n > 0, "{sig}: {j}");
    no_temporaries(d);
}

#[test]
fn issue34_record_closes_its_file_on_sigint_sigterm_and_sighup() {
    let d = scratch("34-record-signals");
    let rec = simulated(&d, "drive.mcap", "3");
    let dom = domain(2);
    for sig in ["TERM", "HUP", "INT"] {
        record_stopped_by(&d, &rec, sig, &dom);
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn issue34_live_times_and_rates_out_of_range_are_refused_naming_the_flag() {
    let d = scratch("34-live-flags");
    let rec = simulated(&d, "drive.mcap", "2");
    let out = d.join("out.mcap");
    let dom = domain(3);
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["play", s(&rec), "--wait", "inf"], "--wait"),
        (vec!["play", s(&rec), "--wait", "nan"], "--wait"),
        (vec!["play", s(&rec), "--wait=-1"], "--wait"),
        (vec!["play", s(&rec), "--clock-hz", "1e-300"], "--clock-hz"),
        (vec!["play", s(&rec), "--rate", "1e-300"], "--rate"),
        (vec!["play", s(&rec), "--remap", "/a:=/b:=/c"], "/a:=/b:=/c"),
        (
            vec![
                "record",
                "-o",
                s(&out),
                "--topics",
                "/imu",
                "--duration",
                "1e300",
            ],
            "--duration",
        ),
        (
            vec![
                "record",
                "-o",
                s(&out),
                "--topics",
                "/imu",
                "--duration",
                "nan",
            ],
            "--duration",
        ),
        (
            vec!["record", "-o", s(&out), "--topics", "/imu", "--duration=-1"],
            "--duration",
        ),
        (
            vec![
                "record",
                "-o",
                s(&out),
                "--topics",
                "/imu",
                "--idle",
                "1e300",
            ],
            "--idle",
        ),
        (
            vec!["node", "--sensors", "wheel", "--duration", "1e300"],
            "--duration",
        ),
        (
            vec!["node", "--sensors", "wheel", "--duration", "nan"],
            "--duration",
        ),
        (
            vec!["node", "--sensors", "wheel", "--duration=-1"],
            "--duration",
        ),
        (
            vec![
                "node",
                "--sensors",
                "wheel",
                "--remap",
                "/a:=/b:=/c",
                "--duration",
                "1",
            ],
            "/a:=/b:=/c",
        ),
    ];
    for (args, flag) in cases {
        let t0 = Instant::now();
        let o = run(&args, &dom);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert!(e.contains(flag) && !e.contains("panicked"), "{args:?}: {e}");
        assert!(t0.elapsed() < Duration::from_secs(20), "{args:?}");
        assert!(!out.exists());
        no_temporaries(&d);
    }
    std::fs::remove_dir_all(&d).unwrap();
}
