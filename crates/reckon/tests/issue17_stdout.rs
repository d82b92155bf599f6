//! Issue 17, class 5: a failing standard output (`> /dev/full`) is an error with a message and
//! exit 1, never a panic and never a silent exit 0; a reader closing the pipe early
//! (`| head`) stays exit 0.

mod issue17_common;
use issue17_common::*;
use std::process::{Command, Stdio};

fn to_dev_full(args: &[&str]) -> std::process::Output {
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .expect("/dev/full");
    Command::new(env!("CARGO_BIN_EXE_reckon"))
        .args(args)
        .stdout(Stdio::from(full))
        .output()
        .unwrap()
}

#[test]
fn issue17_stdout_errors_are_reported_not_panicked() {
    let d = scratch("stdout");
    let rec = simulated(&d, "in.mcap", "2");
    let cases: Vec<Vec<&str>> = vec![
        vec!["scenarios"],
        vec!["scenarios", "--json"],
        vec!["info", s(&rec)],
        vec!["info", s(&rec), "--json"],
        vec!["fuse", s(&rec), "--sensors", "wheel+gyro", "--json"],
        vec![
            "study",
            "--scenario",
            "straight",
            "--seeds",
            "1",
            "--filters",
            "ekf",
            "--sensors",
            "wheel",
        ],
        vec![
            "eval",
            s(&rec),
            "--truth",
            s(&rec),
            "--topic",
            "/simulation/p3d",
            "--json",
        ],
        vec!["--help"],
        vec!["fuse", "--help"],
        vec!["--version"],
    ];
    for args in cases {
        let o = to_dev_full(&args);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert!(
            e.contains("standard output") && !e.contains("panicked"),
            "{args:?}: {e}"
        );
    }
    // a closed pipe is the reader's choice
    let o = Command::new("bash")
        .args([
            "-c",
            &format!(
                "set -o pipefail; '{}' info '{}' | head -c 1 >/dev/null",
                env!("CARGO_BIN_EXE_reckon"),
                s(&rec)
            ),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::remove_dir_all(&d).unwrap();
}
