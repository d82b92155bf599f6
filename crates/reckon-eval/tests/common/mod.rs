//! Shared helpers of the conformance tests: locating the shared data, reading expected.json.

#![allow(dead_code)]

use std::path::PathBuf;

/// `RECKON_TEST_DATA`, else `../../../shared/data` from this crate; `None` (and a message)
/// when absent.
pub fn data_dir(sub: &str) -> Option<PathBuf> {
    let base = match std::env::var_os("RECKON_TEST_DATA") {
        Some(p) => {
            let p = PathBuf::from(p);
            if p.is_relative() {
                // CI sets it relative to the repository root.
                PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                    .join("../..")
                    .join(p)
            } else {
                p
            }
        }
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    let dir = base.join(sub);
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("skipped: data not found at {}", dir.display());
        None
    }
}

pub fn read(dir: &std::path::Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

pub fn json(dir: &std::path::Path, name: &str) -> serde_json::Value {
    serde_json::from_str(&read(dir, name)).expect("expected.json parses")
}

/// |a − b| ≤ rel·|b|, or ≤ abs_floor when b is 0.
pub fn assert_close(what: &str, got: f64, want: f64, rel: f64) {
    let tol = if want == 0.0 { 1e-15 } else { rel * want.abs() };
    if std::env::var_os("RECKON_EVAL_VERBOSE").is_some() {
        eprintln!("{what}: rel diff {:.2e}", ((got - want) / want).abs());
    }
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got:.17e}, want {want:.17e} (rel diff {:.3e})",
        ((got - want) / want).abs()
    );
}
