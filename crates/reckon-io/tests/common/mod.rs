//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// A fresh temporary folder for one test.
pub fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("reckon-io-it-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The repository root (two levels above this crate).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// The Python interpreter with `mcap`, `mcap-ros2-support` and `rosbags`.
///
/// `RECKON_PY` set: that interpreter, and it must have the packages (a misconfigured CI fails).
/// Unset: `python3` if it has them, else `None` and the caller skips, printing why.
pub fn python() -> Option<PathBuf> {
    let probe = |py: &Path| {
        Command::new(py)
            .args(["-c", "import mcap, mcap_ros2, rosbags"])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false)
    };
    match std::env::var_os("RECKON_PY") {
        Some(p) => {
            let p = PathBuf::from(p);
            assert!(
                probe(&p),
                "RECKON_PY={} lacks the packages: pip install mcap mcap-ros2-support rosbags",
                p.display()
            );
            Some(p)
        }
        None => {
            let p = PathBuf::from("python3");
            if probe(&p) {
                Some(p)
            } else {
                eprintln!(
                    "skipped: set RECKON_PY to a python with `pip install mcap mcap-ros2-support rosbags`"
                );
                None
            }
        }
    }
}

/// Runs a script from `scripts/` and returns stdout; panics with stderr on failure.
pub fn run_script(py: &Path, script: &str, args: &[&str]) -> String {
    let out = Command::new(py)
        .arg(repo_root().join("scripts").join(script))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{script} {args:?} failed: {}\n{}",
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// A topic with raw payloads: (name, type, [(log time, payload)]).
pub type RawTopic<'a> = (&'a str, &'a str, Vec<(i64, Vec<u8>)>);

/// Writes `recs` as a rosbag2 sqlite3 `.db3` (the rosbag2 schema, CDR payloads), for tests.
/// `extra_topics` adds topics with raw payloads: (name, type, payloads with log times).
pub fn write_db3(path: &Path, recs: &[reckon_core::Record], extra: &[RawTopic<'_>]) {
    let _ = std::fs::remove_file(path);
    let c = rusqlite::Connection::open(path).unwrap();
    c.execute_batch(
        "CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);
         INSERT INTO schema VALUES (3, 'jazzy');
         CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
           serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
         CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
           timestamp INTEGER NOT NULL, data BLOB NOT NULL);
         CREATE INDEX timestamp_idx ON messages (timestamp ASC);",
    )
    .unwrap();
    let mut ids: std::collections::BTreeMap<String, i64> = Default::default();
    let mut topic_id = |c: &rusqlite::Connection, name: &str, ty: &str| -> i64 {
        if let Some(id) = ids.get(name) {
            return *id;
        }
        let id = ids.len() as i64 + 1;
        c.execute(
            "INSERT INTO topics VALUES (?1, ?2, ?3, 'cdr', '')",
            rusqlite::params![id, name, ty],
        )
        .unwrap();
        ids.insert(name.to_string(), id);
        id
    };
    for r in recs {
        let id = topic_id(&c, &r.topic, r.msg.ros2_type());
        c.execute(
            "INSERT INTO messages (topic_id, timestamp, data) VALUES (?1, ?2, ?3)",
            rusqlite::params![id, r.log_time_ns, reckon_io::cdr::encode(&r.msg)],
        )
        .unwrap();
    }
    for (name, ty, msgs) in extra {
        let id = topic_id(&c, name, ty);
        for (t, data) in msgs {
            c.execute(
                "INSERT INTO messages (topic_id, timestamp, data) VALUES (?1, ?2, ?3)",
                rusqlite::params![id, t, data],
            )
            .unwrap();
        }
    }
}

/// Debug-format equality (NaN equals NaN, bit for bit in the printed form).
pub fn same(a: &[reckon_core::Record], b: &[reckon_core::Record]) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

/// The shared test data folder (`RECKON_TEST_DATA`, else `../../../shared/data` from this
/// crate); `None` with a printed "skipped" when absent.
pub fn test_data() -> Option<PathBuf> {
    let p = match std::env::var_os("RECKON_TEST_DATA") {
        Some(p) => PathBuf::from(p),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    if p.join("robot_localization/test1.bag").exists() {
        Some(p)
    } else {
        eprintln!("skipped: data not found at {}", p.display());
        None
    }
}
