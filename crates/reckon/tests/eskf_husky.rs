//! Issue 12: the ESKF on robot_localization's Husky bag (no /tf_static inside: the IMU mount
//! comes from `--tf`; topics from `--remap` or the example TOML), judged against the bag's own
//! `/fix` GPS. Skipped without the data (RECKON_TEST_DATA).
//!
//! Independent reference: `/fix` latitude/longitude in local metres about the first fix
//! (equirectangular, R = 6378137 m: over 150 m the error is millimetres), associated by
//! nearest stamp within 0.05 s, SE(2) Umeyama alignment, RMSE of the xy distance.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use reckon_core::msg::Message;
use reckon_eval::{EvalOptions, Trajectory, evaluate};
use std::path::{Path, PathBuf};
use std::process::Command;

const MOUNT: &str = "base_link imu_link 0 -0.3 0.52 1.570796327 0 -1.570796327";

fn bag() -> Option<PathBuf> {
    let d = match std::env::var("RECKON_TEST_DATA") {
        Ok(d) => PathBuf::from(d),
        Err(_) => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    let p = d.join("robot_localization/test1.bag");
    p.exists().then_some(p)
}

fn example(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../docs/examples")
        .join(name)
}

/// `/fix` as a planar trajectory in metres east/north of the first good fix.
fn gps_track(bag: &Path) -> Trajectory {
    const R: f64 = 6_378_137.0;
    let mut origin: Option<(f64, f64)> = None;
    let (mut t, mut poses) = (vec![], vec![]);
    for rec in reckon_io::open_recording(bag).expect("opens") {
        let rec = rec.expect("reads");
        if rec.topic != "/fix" {
            continue;
        }
        let Message::NavSatFix(f) = &rec.msg else {
            continue;
        };
        if f.status < 0 || !f.latitude.is_finite() || !f.longitude.is_finite() {
            continue;
        }
        let (lat, lon) = (f.latitude.to_radians(), f.longitude.to_radians());
        let (lat0, lon0) = *origin.get_or_insert((lat, lon));
        let e = R * (lon - lon0) * lat0.cos();
        let n = R * (lat - lat0);
        t.push(f.header.stamp_ns as f64 * 1e-9);
        poses.push(Isometry3::from_parts(
            Translation3::new(e, n, 0.0),
            UnitQuaternion::identity(),
        ));
    }
    Trajectory::new(t, poses).expect("a GPS track")
}

/// Runs `reckon fuse BAG --filter eskf ARGS -o est.tum --json`; the JSON and the estimate.
fn fuse(bag: &Path, args: &[&str], tag: &str) -> (serde_json::Value, Trajectory) {
    let est = std::env::temp_dir().join(format!(
        "reckon-eskf-husky-{tag}-{}.tum",
        std::process::id()
    ));
    let out = Command::new(env!("CARGO_BIN_EXE_reckon"))
        .arg("fuse")
        .arg(bag)
        .args(["--filter", "eskf", "--json", "-o"])
        .arg(&est)
        .args(args)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let text = std::fs::read_to_string(&est).expect("estimate written");
    let _ = std::fs::remove_file(&est);
    (json, reckon_eval::parse::parse_tum(&text).expect("TUM"))
}

/// APE RMSE (SE(2)-aligned, 0.05 s association) against the GPS track.
fn ape_vs_fix(est: &Trajectory, gps: &Trajectory) -> (f64, usize) {
    let mut o = EvalOptions {
        align: reckon_eval::Alignment::Se2,
        ..Default::default()
    };
    o.association.max_diff_s = 0.05;
    let m = evaluate(est, gps, &o).expect("evaluates");
    (m.ape.stats.rmse, m.pairs)
}

#[test]
fn husky_eskf_wheel_gyro_with_tf_and_remap_beats_the_rl_style_ekf() {
    let Some(bag) = bag() else {
        eprintln!("skipped: no RECKON_TEST_DATA");
        return;
    };
    let gps = gps_track(&bag);
    let (json, est) = fuse(
        &bag,
        &[
            "--sensors",
            "wheel+gyro",
            "--tf",
            MOUNT,
            "--remap",
            "/husky_velocity_controller/odom:=/odometry/wheel",
            "--remap",
            "/imu/data:=/imu",
        ],
        "preset",
    );
    assert_eq!(json["inputs"]["/odometry/wheel"]["used"], 3952, "{json}");
    let (ape, pairs) = ape_vs_fix(&est, &gps);
    eprintln!("ESKF wheel+gyro (--sensors, --tf, --remap): APE {ape:.3} m over {pairs} pairs");
    assert!(pairs > 900, "{pairs} pairs");
    // The generic preset (Ackermann defaults: the skidding wheel yaw rate is compared with
    // the gyro) is no worse than the 4.6 m the ESKF had before issue 12 with a hand-made copy
    // of the bag; the robot's own TOML does better (next test).
    assert!(ape <= 4.6, "APE(SE(2)) vs /fix {ape} m");
    // the odometry moves from its second message on: no rest to calibrate from, and the
    // JSON says so
    assert!(json["rest"].is_null(), "{}", json["rest"]);
    assert!(
        json["disabled"].to_string().contains("rest_calibration"),
        "{json}"
    );
}

#[test]
fn husky_example_toml_runs_the_whole_drive_and_lists_what_is_off() {
    let Some(bag) = bag() else {
        eprintln!("skipped: no RECKON_TEST_DATA");
        return;
    };
    let gps = gps_track(&bag);
    let cfg = example("husky-eskf.toml");
    let (json, est) = fuse(
        &bag,
        &["--config", cfg.to_str().expect("utf-8 path")],
        "toml",
    );
    assert_eq!(
        json["inputs"]["/husky_velocity_controller/odom"]["used"], 3952,
        "{json}"
    );
    assert!(json["inputs"]["/imu/data"]["used"].as_u64().unwrap() > 11000);
    let (ape, _) = ape_vs_fix(&est, &gps);
    eprintln!("ESKF with docs/examples/husky-eskf.toml: APE {ape:.3} m");
    // the rl-style 2-D EKF with wheel vx, vy + gyro yaw rate reaches 3.0 m (data README)
    assert!(ape < 3.0, "APE(SE(2)) vs /fix {ape} m");
    let off: Vec<&str> = json["disabled"]
        .as_array()
        .expect("disabled list")
        .iter()
        .map(|d| d["feature"].as_str().unwrap())
        .collect();
    for f in ["front_rear_slip", "steering_calibration", "sideslip"] {
        assert!(off.contains(&f), "{f} not in {off:?}");
    }
}
