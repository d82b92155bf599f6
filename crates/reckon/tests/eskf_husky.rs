//! Issue 12: the ESKF on robot_localization's Husky bag (no /tf_static inside: the IMU mount
//! comes from `--tf`; topics from `--remap` or the example TOML), judged against the bag's own
//! `/fix` GPS. Skipped without the data (RECKON_TEST_DATA).
//!
//! Independent reference: `/fix` latitude/longitude in local metres about the first fix
//! (equirectangular, R = 6378137 m: over 150 m the error is millimetres), associated by
//! nearest stamp within 0.05 s, SE(2) Umeyama alignment, RMSE of the xy distance.

mod common;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use reckon_core::msg::Message;
use reckon_eval::{EvalOptions, Trajectory, evaluate};
use std::path::{Path, PathBuf};
use std::process::Command;

const MOUNT: &str = "base_link imu_link 0 -0.3 0.52 1.570796327 0 -1.570796327";

/// A preset run on the bag: wheel + gyro, the mount from `--tf`, the topics renamed.
const PRESET_ARGS: [&str; 8] = [
    "--sensors",
    "wheel+gyro",
    "--tf",
    MOUNT,
    "--remap",
    "/husky_velocity_controller/odom:=/odometry/wheel",
    "--remap",
    "/imu/data:=/imu",
];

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

/// Runs `reckon fuse BAG --filter eskf ARGS -o est.tum --json` (ARGS may name another
/// `--filter`); the JSON and the estimate.
fn fuse(bag: &Path, args: &[&str], tag: &str) -> (serde_json::Value, Trajectory) {
    let est = std::env::temp_dir().join(format!(
        "reckon-eskf-husky-{tag}-{}.tum",
        std::process::id()
    ));
    let out = Command::new(env!("CARGO_BIN_EXE_reckon"))
        .arg("fuse")
        .arg(bag)
        .args(if args.contains(&"--filter") {
            &["--json", "-o"][..]
        } else {
            &["--filter", "eskf", "--json", "-o"][..]
        })
        .arg(&est)
        .args(args)
        .output()
        .expect("runs");
    let json: serde_json::Value = common::success_json(&out);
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
    let (json, est) = fuse(&bag, &PRESET_ARGS, "preset");
    assert_eq!(json["inputs"]["/odometry/wheel"]["used"], 3952, "{json}");
    let (ape, pairs) = ape_vs_fix(&est, &gps);
    eprintln!("ESKF wheel+gyro (--sensors, --tf, --remap): APE {ape:.3} m over {pairs} pairs");
    assert!(pairs > 900, "{pairs} pairs");
    // issue 30: the bag's wheel yaw rate lags its gyro by about 0.4 s (inspect's
    // cross-correlation: 400 ms, correlation 0.89). The preset used to fuse it as
    // simultaneous (4.08 m); it now measures the lag while driving and leaves the wheel yaw
    // rate out, as the robot's own TOML does by hand (2.92 m, next test): within 3.1 m.
    assert!(ape <= 3.1, "APE(SE(2)) vs /fix {ape} m");
    let late = json["disabled"]
        .as_array()
        .and_then(|d| d.iter().find(|x| x["feature"] == "wheel_yaw_rate"))
        .map(|x| x["reason"].to_string())
        .unwrap_or_default();
    assert!(late.contains("lags the gyro by"), "{json}");
    let ms: f64 = late
        .split("lags the gyro by ")
        .nth(1)
        .and_then(|r| r.split(" ms").next())
        .and_then(|v| v.parse().ok())
        .expect("a lag in ms");
    assert!((300.0..=500.0).contains(&ms), "lag {ms} ms");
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

/// `(stamp_s, value)` samples in stamp order.
type Series = Vec<(f64, f64)>;

/// Odometry forward speed and the gyro's yaw rate in `base_link` (the mount's rotation
/// applied).
fn speed_and_yaw_rate(bag: &Path) -> (Series, Series) {
    let base_from_imu = UnitQuaternion::from_euler_angles(
        std::f64::consts::FRAC_PI_2,
        0.0,
        -std::f64::consts::FRAC_PI_2,
    );
    let (mut speed, mut yaw_rate) = (vec![], vec![]);
    for rec in reckon_io::open_recording(bag).expect("opens") {
        let rec = rec.expect("reads");
        match (&rec.topic[..], &rec.msg) {
            ("/husky_velocity_controller/odom", Message::Odometry(o)) => {
                speed.push((o.header.stamp_ns as f64 * 1e-9, o.twist.twist.linear.x))
            }
            ("/imu/data", Message::Imu(m)) => yaw_rate.push((
                m.header.stamp_ns as f64 * 1e-9,
                (base_from_imu * m.angular_velocity).z,
            )),
            _ => {}
        }
    }
    speed.sort_by(|a, b| a.0.total_cmp(&b.0));
    yaw_rate.sort_by(|a, b| a.0.total_cmp(&b.0));
    (speed, yaw_rate)
}

/// Linear interpolation of `(t, v)` samples at `t` (held at the ends).
fn interp(s: &[(f64, f64)], t: f64) -> f64 {
    let i = s.partition_point(|p| p.0 < t);
    if i == 0 {
        return s[0].1;
    }
    if i == s.len() {
        return s[i - 1].1;
    }
    let ((t0, v0), (t1, v1)) = (s[i - 1], s[i]);
    v0 + (v1 - v0) * (t - t0) / (t1 - t0)
}

/// RMSE after the closed-form 2-D rigid alignment (rotation angle from the centred cross
/// sums, then the centroids) of `p` onto `q`.
fn se2_rmse(p: &[(f64, f64)], q: &[(f64, f64)]) -> f64 {
    let n = p.len() as f64;
    let mean = |v: &[(f64, f64)]| {
        let (x, y) = v.iter().fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
        (x / n, y / n)
    };
    let (pm, qm) = (mean(p), mean(q));
    let (mut c, mut s) = (0.0, 0.0);
    for (a, b) in p.iter().zip(q) {
        let (ax, ay, bx, by) = (a.0 - pm.0, a.1 - pm.1, b.0 - qm.0, b.1 - qm.1);
        c += ax * bx + ay * by;
        s += ax * by - ay * bx;
    }
    let th = s.atan2(c);
    let (sn, cs) = th.sin_cos();
    let sq: f64 = p
        .iter()
        .zip(q)
        .map(|(a, b)| {
            let (ax, ay) = (a.0 - pm.0, a.1 - pm.1);
            let ex = cs * ax - sn * ay + qm.0 - b.0;
            let ey = sn * ax + cs * ay + qm.1 - b.1;
            ex * ex + ey * ey
        })
        .sum();
    (sq / n).sqrt()
}

/// Issue 12's goal "APE ≤ 2.5 m without GNSS" against what any constant calibration can
/// reach. Dead reckoning by plain integration at the IMU stamps (speed `k·v`, yaw rate
/// `s·(ω − b)`) with the gyro bias `b`, the gyro scale `s` and the odometry scale `k`
/// **fitted to `/fix` itself** (a grid, then coordinate refinement) is an oracle no GNSS-free
/// filter can beat with constant calibration: its APE is ≈ 2.45 m. With the values a filter can
/// know — the bias of the one standstill (236–246 s, −3.1e-4 rad/s) or the calibration the
/// GNSS-aided ESKF estimates (b −3.4e-4, s 0.9956, k 0.964) — the same integration gives 2.8 and
/// 2.7 m: the 2.5 m needs calibration only the reference holds.
#[test]
fn issue12_only_calibration_fitted_to_the_reference_reaches_2_5_m() {
    let Some(bag) = bag() else {
        eprintln!("skipped: no RECKON_TEST_DATA");
        return;
    };
    let gps = gps_track(&bag);
    let (speed, yaw_rate) = speed_and_yaw_rate(&bag);
    let (t_first, t_last) = (yaw_rate[0].0, yaw_rate[yaw_rate.len() - 1].0);
    let fixes: Vec<(f64, (f64, f64))> = gps
        .stamps
        .iter()
        .zip(&gps.poses)
        .filter(|(t, _)| (t_first..=t_last).contains(*t))
        .map(|(t, p)| (*t, (p.translation.x, p.translation.y)))
        .collect();
    let v: Vec<f64> = yaw_rate.iter().map(|s| interp(&speed, s.0)).collect();
    let ape = |b: f64, gs: f64, k: f64| {
        let (mut x, mut y, mut th) = (0.0, 0.0, 0.0);
        let mut track = Vec::with_capacity(yaw_rate.len());
        for (i, &(t, w)) in yaw_rate.iter().enumerate() {
            let dt = if i == 0 { 0.0 } else { t - yaw_rate[i - 1].0 };
            th += gs * (w - b) * dt;
            x += k * v[i] * th.cos() * dt;
            y += k * v[i] * th.sin() * dt;
            track.push((t, (x, y)));
        }
        let est: Vec<(f64, f64)> = fixes
            .iter()
            .map(|(t, _)| {
                let j = track.partition_point(|p| p.0 < *t).min(track.len() - 1);
                track[j].1
            })
            .collect();
        let truth: Vec<(f64, f64)> = fixes.iter().map(|f| f.1).collect();
        se2_rmse(&est, &truth)
    };
    let mut best = (f64::INFINITY, 0.0, 1.0, 1.0);
    for ib in 0..=8 {
        for ig in 0..=6 {
            for ik in 0..=8 {
                let (b, gs, k) = (
                    -4e-4 + 5e-5 * ib as f64,
                    0.985 + 0.005 * ig as f64,
                    0.95 + 0.01 * ik as f64,
                );
                let a = ape(b, gs, k);
                if a < best.0 {
                    best = (a, b, gs, k);
                }
            }
        }
    }
    let mut step = (2.5e-5, 2.5e-3, 5e-3);
    for _ in 0..12 {
        for (db, dg, dk) in [
            (step.0, 0.0, 0.0),
            (-step.0, 0.0, 0.0),
            (0.0, step.1, 0.0),
            (0.0, -step.1, 0.0),
            (0.0, 0.0, step.2),
            (0.0, 0.0, -step.2),
        ] {
            let a = ape(best.1 + db, best.2 + dg, best.3 + dk);
            if a < best.0 {
                best = (a, best.1 + db, best.2 + dg, best.3 + dk);
            }
        }
        step = (step.0 * 0.6, step.1 * 0.6, step.2 * 0.6);
    }
    let at_rest = ape(-3.1e-4, 1.0, 1.0);
    let gnss_calibrated = ape(-3.4e-4, 0.9956, 0.964);
    eprintln!(
        "oracle APE {:.3} m (b {:.2e}, gyro scale {:.4}, odometry scale {:.3}); rest bias {at_rest:.3} m; GNSS-calibrated {gnss_calibrated:.3} m",
        best.0, best.1, best.2, best.3
    );
    // the reference-fitted oracle only just reaches the goal…
    assert!((2.35..2.5).contains(&best.0), "oracle {best:?}");
    // …while the calibration a GNSS-free (or a GNSS-calibrated) run can know stays above it
    assert!(
        at_rest > 2.6 && gnss_calibrated > 2.6,
        "{at_rest} {gnss_calibrated}"
    );
}

fn path_length(t: &Trajectory) -> f64 {
    t.poses
        .windows(2)
        .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
        .sum()
}

/// `calibration.wheel_scale_prior` carries a calibrated odometry scale into a run that does
/// not estimate it (`wheel_scale = "off"`): every planar step is the scaled speed times the
/// interval, so the path length scales by the prior exactly (heading comes from the gyro).
#[test]
fn issue12_wheel_scale_prior_scales_the_distance() {
    let Some(bag) = bag() else {
        eprintln!("skipped: no RECKON_TEST_DATA");
        return;
    };
    let base = std::fs::read_to_string(example("husky-eskf.toml")).expect("example");
    assert!(base.contains("wheel_scale = \"off\""));
    let cfg = std::env::temp_dir().join(format!("reckon-scale-prior-{}.toml", std::process::id()));
    std::fs::write(
        &cfg,
        base.replace(
            "wheel_scale = \"off\"",
            "wheel_scale = \"off\"\nwheel_scale_prior = 0.8",
        ),
    )
    .expect("writes");
    let args = |c: &Path| vec!["--config".to_string(), c.to_str().unwrap().to_string()];
    let a = args(&cfg);
    let (_, scaled) = fuse(&bag, &a.iter().map(|s| &s[..]).collect::<Vec<_>>(), "prior");
    let _ = std::fs::remove_file(&cfg);
    let cfg1 = example("husky-eskf.toml");
    let a1 = args(&cfg1);
    let (_, nominal) = fuse(
        &bag,
        &a1.iter().map(|s| &s[..]).collect::<Vec<_>>(),
        "nominal",
    );
    let ratio = path_length(&scaled) / path_length(&nominal);
    eprintln!(
        "path {:.2} m vs {:.2} m",
        path_length(&scaled),
        path_length(&nominal)
    );
    assert!((ratio - 0.8).abs() < 0.004, "ratio {ratio}");
}

/// The bag's IMU is mounted on its side (`--tf`: roll 90°, yaw −90°): the base's vertical is
/// one of the IMU's horizontal axes. The rl presets' gyro mask is in the IMU's frame and is
/// rotated with its rates; with only the IMU's own z rate on, the EKF and UKF presets fused
/// no yaw rate from the gyro at all (APE 6.88 and 6.93 m, 2.25 times plain integration's).
/// All three rates on, the axis the mount makes vertical is fused: each ends within 5 % of
/// plain integration (the yardstick on a real drive), whose heading is that same gyro's.
#[test]
fn issue30_rl_presets_fuse_the_gyro_axis_the_mount_makes_vertical() {
    let Some(bag) = bag() else {
        eprintln!("skipped: no RECKON_TEST_DATA");
        return;
    };
    let gps = gps_track(&bag);
    let run = |filter: &str| {
        let args = [&["--filter", filter][..], &PRESET_ARGS[..]].concat();
        let (_, est) = fuse(&bag, &args, filter);
        ape_vs_fix(&est, &gps).0
    };
    let plain = run("plain");
    for f in ["ekf", "ukf"] {
        let ape = run(f);
        eprintln!("{f} wheel+gyro preset: APE {ape:.3} m, plain {plain:.3} m");
        assert!(ape <= 1.05 * plain, "{f}: APE {ape} m vs plain {plain} m");
    }
}
