//! `reckon fuse` on robot_localization's own Husky recording, with the exact command of
//! issue 4; the final position must be within rl's own bag-test tolerance of rl's result.

use std::path::PathBuf;
use std::process::Command;

fn data_dir() -> Option<PathBuf> {
    let p = match std::env::var("RECKON_TEST_DATA") {
        Ok(d) => PathBuf::from(d),
        Err(_) => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    p.join("robot_localization/test1.bag").exists().then_some(p)
}

fn fuse(config: &str, extra: &[&str]) -> Option<serde_json::Value> {
    let dir = data_dir()?.join("robot_localization");
    let out = Command::new(env!("CARGO_BIN_EXE_reckon"))
        .arg("fuse")
        .arg(dir.join("test1.bag"))
        .arg("--config")
        .arg(dir.join(config))
        .args([
            "--tf",
            "base_link imu_link 0 -0.3 0.52 1.570796327 0 -1.570796327",
            "--json",
        ])
        .args(extra)
        .output()
        .expect("run reckon");
    assert!(
        out.status.success(),
        "reckon fuse failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(serde_json::from_slice(&out.stdout).expect("one JSON object on stdout"))
}

fn check(v: &serde_json::Value, expected: [f64; 3], tol: f64, what: &str) {
    let f = &v["final"];
    let p = [
        f["x"].as_f64().unwrap(),
        f["y"].as_f64().unwrap(),
        f["z"].as_f64().unwrap(),
    ];
    let d = ((p[0] - expected[0]).powi(2)
        + (p[1] - expected[1]).powi(2)
        + (p[2] - expected[2]).powi(2))
    .sqrt();
    eprintln!("{what}: final {p:?}, {d:.4} m from robot_localization's {expected:?}");
    assert!(
        d < tol,
        "{what}: final {p:?} is {d:.4} m from {expected:?} (tolerance {tol})"
    );
    // every message of both inputs was used
    let odom = &v["inputs"]["/husky_velocity_controller/odom"];
    let imu = &v["inputs"]["/imu/data"];
    assert_eq!(odom["used"].as_u64(), Some(3952), "{odom}");
    assert_eq!(imu["used"].as_u64(), Some(11865), "{imu}");
}

#[test]
fn husky_bag_ekf() {
    let Some(v) = fuse("ekf_bag1.yaml", &[]) else {
        eprintln!("skipped: data not found");
        return;
    };
    assert_eq!(v["filter"], "ekf");
    check(&v, [-40.0454, -76.9988, -2.6974], 1.0452, "EKF");
}

#[test]
fn husky_bag_ukf() {
    let Some(v) = fuse("ukf_bag1.yaml", &["--filter", "ukf"]) else {
        eprintln!("skipped: data not found");
        return;
    };
    assert_eq!(v["filter"], "ukf");
    check(&v, [-39.7333, -76.9820, -2.4427], 1.2910, "UKF");
    assert!(
        v["warnings"].as_array().unwrap().is_empty(),
        "{}",
        v["warnings"]
    );
}

/// rl's UKF file without `--filter ukf`: the EKF runs, and the summary says why the user may
/// not have got what they meant.
#[test]
fn ukf_config_with_the_default_filter_warns() {
    let Some(v) = fuse("ukf_bag1.yaml", &[]) else {
        eprintln!("skipped: data not found");
        return;
    };
    assert_eq!(v["filter"], "ekf");
    let w = v["warnings"].to_string();
    assert!(
        w.contains("alpha, kappa, beta") && w.contains("--filter ukf"),
        "{w}"
    );
}

#[test]
fn fuse_writes_tum_and_reports_bad_tf() {
    let Some(dir) = data_dir() else {
        eprintln!("skipped: data not found");
        return;
    };
    let rl = dir.join("robot_localization");
    let out_path =
        std::env::temp_dir().join(format!("reckon-fuse-test-{}.tum", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_reckon"))
        .arg("fuse")
        .arg(rl.join("test1.bag"))
        .arg("--config")
        .arg(rl.join("ekf_bag1.yaml"))
        .args([
            "--tf",
            "base_link imu_link 0 -0.3 0.52 1.570796327 0 -1.570796327",
            "-o",
        ])
        .arg(&out_path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&out_path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    // ≈ 30 Hz over 395 s of recording
    assert!(
        lines.len() > 11000 && lines.len() < 12000,
        "{} lines",
        lines.len()
    );
    assert_eq!(lines[0].split_whitespace().count(), 8);
    let _ = std::fs::remove_file(&out_path);
    // a malformed --tf is a user error (exit 1) naming the value
    let out = Command::new(env!("CARGO_BIN_EXE_reckon"))
        .arg("fuse")
        .arg(rl.join("test1.bag"))
        .arg("--config")
        .arg(rl.join("ekf_bag1.yaml"))
        .args(["--tf", "base_link imu_link 0 x 0.52 0 0 0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("'x'"));
}
