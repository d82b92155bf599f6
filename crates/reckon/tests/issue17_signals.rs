//! Issue 17, class 4 (interrupted runs): SIGINT or SIGTERM in the middle of `simulate`,
//! `fuse -o`, `study --csv --report` and `demo` leaves no temporary file and no output, and
//! the exit status is 128 + the signal (130, 143).

mod issue17_common;
use issue17_common::*;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Starts `reckon args`, waits until `ready` holds (or `wait_ms` passed), sends `signal`, and
/// returns the exit code.
fn interrupt(args: &[&str], signal: &str, wait_ms: u64, ready: impl Fn() -> bool) -> Option<i32> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_reckon"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    // the watcher thread starts first thing in main; give the process a moment to get there
    std::thread::sleep(Duration::from_millis(200));
    while !ready() && start.elapsed() < Duration::from_millis(wait_ms) {
        assert!(
            child.try_wait().unwrap().is_none(),
            "{args:?} ended before the signal"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(
        child.try_wait().unwrap().is_none(),
        "{args:?} ended before the signal"
    );
    let st = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let out = child.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("interrupted"), "{args:?}: {e}");
    out.status.code()
}

fn has_temp(dir: &Path) -> bool {
    listing(dir).iter().any(|n| n.contains(".tmp-"))
}

#[test]
fn issue17_an_interrupted_command_leaves_no_temporary_and_no_output() {
    let d = scratch("signals");
    let out = d.join("out.mcap");
    // simulate: interrupted while its temporary is being written
    let code = interrupt(
        &[
            "simulate",
            "--scenario",
            "thesis-route",
            "--duration",
            "3000",
            "-o",
            s(&out),
        ],
        "INT",
        20_000,
        || has_temp(&d),
    );
    assert_eq!(code, Some(130));
    assert_eq!(listing(&d), Vec::<String>::new());
    // fuse -o: a long recording at a high publish rate, interrupted by SIGTERM mid-replay
    let rec = csv_recording(&d, "rec", 600, &[]);
    let cfg = d.join("fast.yaml");
    std::fs::write(&cfg, "frequency: 10000\nimu0: /imu\nimu0_config: [false, false, false, false, false, false, false, false, false, false, false, true, false, false, false]\n").unwrap();
    let tum = d.join("out.tum");
    let code = interrupt(
        &["fuse", s(&rec), "--config", s(&cfg), "-o", s(&tum)],
        "TERM",
        20_000,
        || {
            // wait until the temporary holds data: the replay is under way
            std::fs::read_dir(&d).unwrap().any(|e| {
                let e = e.unwrap();
                e.file_name().to_string_lossy().contains(".tmp-")
                    && e.metadata().is_ok_and(|m| m.len() > 0)
            })
        },
    );
    assert_eq!(code, Some(143));
    assert_eq!(listing(&d), vec!["fast.yaml", "rec"]);
    // study --csv --report and demo: interrupted while computing
    let (csv, html) = (d.join("runs.csv"), d.join("r.html"));
    let code = interrupt(
        &[
            "study",
            "--seeds",
            "50",
            "--csv",
            s(&csv),
            "--report",
            s(&html),
        ],
        "INT",
        1_000,
        || false,
    );
    assert_eq!(code, Some(130));
    let demo_out = d.join("demo-out");
    let code = interrupt(&["demo", "--out", s(&demo_out)], "INT", 1_000, || false);
    assert_eq!(code, Some(130));
    assert_eq!(listing(&d), vec!["fast.yaml", "rec"]);
    std::fs::remove_dir_all(&d).unwrap();
}
