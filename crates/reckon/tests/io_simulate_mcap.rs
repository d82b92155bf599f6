//! `reckon simulate` output decoded message by message by third-party readers (Foxglove's
//! `mcap-ros2-support` and `rosbags`, via `scripts/check_mcap.py`), and read back by reckon.
//! Skipped (printing why) without the Python packages; `RECKON_PY` makes them required.

use std::path::{Path, PathBuf};
use std::process::Command;

fn python() -> Option<PathBuf> {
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
                "RECKON_PY={} lacks mcap/mcap-ros2-support/rosbags",
                p.display()
            );
            Some(p)
        }
        None if probe(Path::new("python3")) => Some(PathBuf::from("python3")),
        None => {
            eprintln!(
                "skipped: set RECKON_PY to a python with `pip install mcap mcap-ros2-support rosbags`"
            );
            None
        }
    }
}

#[test]
fn simulated_recording_decodes_in_foxglove_and_rosbags() {
    let dir = std::env::temp_dir().join(format!("reckon-io-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("sim.mcap");
    let st = Command::new(env!("CARGO_BIN_EXE_reckon"))
        .args([
            "simulate",
            "--scenario",
            "figure-eight",
            "--duration",
            "5",
            "-o",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    // reckon reads back what it wrote, every topic of DESIGN §5
    let rec = reckon_io::open_recording(&out).unwrap();
    for t in [
        "/imu",
        "/joint_states",
        "/odometry/wheel",
        "/simulation/p3d",
        "/tf_static",
    ] {
        assert!(rec.has_topic(t), "missing {t}");
    }
    let mut n = 0usize;
    for r in rec {
        r.unwrap();
        n += 1;
    }
    let Some(py) = python() else { return };
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/check_mcap.py");
    let o = Command::new(&py).arg(&script).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["ok"], true);
    assert_eq!(v["messages"].as_u64().unwrap(), n as u64);
    assert_eq!(v["topics"]["/imu"]["type"], "sensor_msgs/msg/Imu");
}
