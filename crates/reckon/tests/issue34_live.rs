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

/// Names the live commands are given (topics, renames, the node's name and namespace) and
/// the output `record` writes are checked before anything waits on the graph: a topic that
/// cannot exist (`a b`), a rename that feeds no input, an output folder that takes no file
/// each end the command at once with an error naming the flag and the value, instead of a
/// run that waits `--duration` for nothing (or plays nothing and succeeds).
#[test]
fn issue34_live_names_and_outputs_are_refused_before_any_wait() {
    let d = scratch("34-live-names");
    let rec = simulated(&d, "drive.mcap", "2");
    let out = d.join("out.mcap");
    let dir = d.join("adir.mcap");
    std::fs::create_dir(&dir).unwrap();
    let dom = domain(4);
    let rec_args = |extra: &[&'static str], o: &Path| {
        let mut v: Vec<String> = vec!["record".into(), "-o".into(), s(o).into()];
        v.extend(["--duration", "30"].map(String::from));
        v.extend(extra.iter().map(|x| x.to_string()));
        v
    };
    let mut cases: Vec<(Vec<String>, String)> =
        vec![
        (
            rec_args(&["--topics", "a b"], &out),
            "--topics a b: 'a b' is not a ROS 2 topic name: ' ' is not allowed".into(),
        ),
        (
            rec_args(&["--topics", "/imu/"], &out),
            "--topics /imu/: '/imu/' is not a ROS 2 topic name: a topic name does not end with /"
                .into(),
        ),
        (
            rec_args(&["--topics", "~/imu"], &out),
            "--topics ~/imu: '~/imu' is not a ROS 2 topic name".into(),
        ),
        (
            rec_args(&["--topics", "/imu", "--name", "a b"], &out),
            "--name a b: 'a b' is not a ROS 2 node name".into(),
        ),
        (
            rec_args(&["--topics", "/imu"], Path::new("/proc/reckon-issue34.mcap")),
            "-o /proc/reckon-issue34.mcap: cannot write a file there".into(),
        ),
        (
            rec_args(&["--topics", "/imu"], &dir),
            format!("-o {}", dir.display()),
        ),
    ];
    let play = |extra: &[&str]| {
        let mut v: Vec<String> = ["play", s(&rec), "--wait", "0", "--rate", "1000"]
            .map(String::from)
            .to_vec();
        v.extend(extra.iter().map(|x| x.to_string()));
        v
    };
    cases.push((
        play(&["--topics", "/nope"]),
        format!(
            "--topics /nope: {} has no topic /nope (it has: ",
            rec.display()
        ),
    ));
    cases.push((
        play(&["--remap", "/imu:=a b"]),
        "--remap /imu:=a b: 'a b' is not a ROS 2 topic name".into(),
    ));
    let node = |extra: &[&str]| {
        let mut v: Vec<String> = ["node", "--sensors", "wheel+gyro", "--duration", "30"]
            .map(String::from)
            .to_vec();
        v.extend(extra.iter().map(|x| x.to_string()));
        v
    };
    cases.push((
        node(&["--remap", "/imu/data:=/imu_typo"]),
        "--remap /imu/data:=/imu_typo: the filter has no input /imu_typo, so nothing would read \
         /imu/data (its inputs: "
            .into(),
    ));
    cases.push((
        node(&["--namespace", "a b"]),
        "--namespace a b: 'a b' is not a ROS 2 namespace: a namespace starts with /".into(),
    ));
    for (args, want) in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let t0 = Instant::now();
        let o = run(&args, &dom);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert!(
            e.contains(&want) && !e.contains("panicked"),
            "{args:?}: {e}"
        );
        assert!(t0.elapsed() < Duration::from_secs(20), "{args:?} waited");
        assert!(!out.exists());
        no_temporaries(&d);
    }
    // the renames that do feed an input, and a namespace, still run
    let o = run(
        &[
            "node",
            "--sensors",
            "wheel+gyro",
            "--duration",
            "1",
            "--remap",
            "/imu/data:=/imu",
            "--namespace",
            "/robot1",
        ],
        &dom,
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    std::fs::remove_dir_all(&d).unwrap();
}
