//! Helpers shared by the end-to-end tests of the `reckon` binary.
#![allow(dead_code)]

use std::process::Output;

/// Panics with the command's stderr unless it exited 0.
pub fn assert_success(out: &Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The one JSON object a successful `--json` command printed on stdout.
pub fn success_json(out: &Output) -> serde_json::Value {
    assert_success(out);
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}
