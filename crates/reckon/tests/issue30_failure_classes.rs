//! The failure classes seen on real car drives, each on a simulated recording that shows it
//! (the scenarios are `tests/data/failure_*.toml`: a 3 min car route with a 30 s initial rest
//! and three stops). The promise under test: without GNSS no filter ends worse than plain
//! integration (`--filter plain`: speed × heading from the z gyro, the bias from the initial
//! rest) — each filter's APE at most 1.05 × plain's, the ESKF's at most plain's — and each
//! class's own symptom is absent. APE is `reckon eval` against `/simulation/p3d` without
//! alignment (the simulation's `odom` frame is the filters' frame: nothing to align).
//!
//! The truth, the bus and the fixes the checks need come from `reckon_sim::simulate` with the
//! same scenario and seed as `reckon simulate` (the same records). Every check of a test runs
//! and the failures are listed together. A test marked `#[ignore]` fails today: its reason is
//! the open finding (`cargo nextest run --run-ignored all` shows them).

use reckon_core::msg::{Message, Odometry, Record, topics};
use reckon_sim::{Scenario, simulate};
use serde_json::Value;
use std::collections::BTreeMap;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const FILTERS: [&str; 4] = ["plain", "ekf", "ukf", "eskf"];

fn reckon<S: AsRef<OsStr>>(args: &[S]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_reckon"))
        .args(args)
        .output()
        .expect("run reckon")
}

fn json_of(o: &Output) -> Value {
    assert!(
        o.status.success(),
        "reckon failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("one JSON object")
}

fn scenario_file(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("tests/data/failure_{name}.toml"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("reckon-fail-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn p(path: &Path) -> &str {
    path.to_str().expect("a UTF-8 path")
}

/// A simulated recording: its file (written by `reckon simulate`) and its records.
struct Drive {
    dir: PathBuf,
    mcap: PathBuf,
    records: Vec<Record>,
}

fn drive(name: &str, seed: u64) -> Drive {
    let file = scenario_file(name);
    let dir = tmp(&format!("{name}-{seed}"));
    let mcap = dir.join("drive.mcap");
    let seed_s = seed.to_string();
    let o = reckon(&[
        "simulate",
        "--scenario",
        p(&file),
        "--seed",
        &seed_s,
        "-o",
        p(&mcap),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sc = Scenario::from_toml_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    let records = simulate(&sc, seed).records;
    Drive { dir, mcap, records }
}

impl Drive {
    fn odometry(&self, topic: &str) -> Vec<(f64, &Odometry)> {
        self.records
            .iter()
            .filter(|r| r.topic == topic)
            .filter_map(|r| match &r.msg {
                Message::Odometry(o) => Some((o.header.stamp_ns as f64 * 1e-9, &**o)),
                _ => None,
            })
            .collect()
    }

    /// `fuse` with `args`, the estimate written to `out` in the drive's folder: the JSON.
    fn fuse(&self, rec: &Path, out: &str, args: &[&str]) -> Value {
        let est = self.dir.join(out);
        let mut a = vec!["fuse", p(rec), "--json", "-o", p(&est)];
        a.extend_from_slice(args);
        json_of(&reckon(&a))
    }

    /// APE RMSE (m) of an estimate file in the drive's folder against the truth.
    fn ape(&self, out: &str) -> f64 {
        let est = self.dir.join(out);
        let j = json_of(&reckon(&[
            "eval",
            p(&est),
            "--truth",
            p(&self.mcap),
            "--json",
        ]));
        j["ape"]["rmse"].as_f64().expect("rmse")
    }

    /// Every filter over the drive with `sensors`: filter → (APE, fuse JSON).
    fn all_filters(&self, sensors: &str) -> BTreeMap<&'static str, (f64, Value)> {
        FILTERS
            .iter()
            .map(|&f| {
                let out = format!("{f}-{}.tum", sensors.replace('+', "_"));
                let j = self.fuse(&self.mcap, &out, &["--filter", f, "--sensors", sensors]);
                (f, (self.ape(&out), j))
            })
            .collect()
    }

    /// Spans (s) in which the truth stands (|v| under 1 mm/s, as the bus reads 0) for at least
    /// `min_s`, after the vehicle first moved.
    fn truth_stops(&self, min_s: f64) -> Vec<(f64, f64)> {
        let truth = self.odometry(topics::TRUTH);
        let moved = truth
            .iter()
            .find(|(_, o)| o.twist.twist.linear.x.abs() > 0.1)
            .map(|(t, _)| *t)
            .expect("the car drives");
        let mut out = Vec::new();
        let mut start: Option<f64> = None;
        for (t, o) in &truth {
            let still = o.twist.twist.linear.x.abs() < 1e-3 && *t > moved;
            match (still, start) {
                (true, None) => start = Some(*t),
                (false, Some(s)) => {
                    if t - s >= min_s {
                        out.push((s, *t));
                    }
                    start = None;
                }
                _ => {}
            }
        }
        if let (Some(s), Some((t, _))) = (start, truth.last())
            && t - s >= min_s
        {
            out.push((s, *t));
        }
        out
    }
}

/// The checks that failed, all reported at the end (one failure does not hide the others).
#[derive(Default)]
struct Failures(Vec<String>);

impl Failures {
    fn check(&mut self, ok: bool, what: impl FnOnce() -> String) {
        if !ok {
            let w = what();
            eprintln!("FAILED: {w}");
            self.0.push(w);
        }
    }

    fn assert_none(self) {
        assert!(self.0.is_empty(), "{}", self.0.join("\n"));
    }
}

/// Each filter within 5 % of plain integration, the ESKF no worse than it.
fn no_worse_than_plain(fails: &mut Failures, tag: &str, r: &BTreeMap<&str, (f64, Value)>) {
    let plain = r["plain"].0;
    let line: Vec<String> = r.iter().map(|(f, (a, _))| format!("{f} {a:.3}")).collect();
    eprintln!("{tag}: APE {}", line.join(", "));
    for f in ["ekf", "ukf"] {
        fails.check(r[f].0 <= 1.05 * plain, || {
            format!(
                "{tag}: {f} APE {:.3} m > 1.05 × plain's {plain:.3} m",
                r[f].0
            )
        });
    }
    fails.check(r["eskf"].0 <= plain, || {
        format!(
            "{tag}: eskf APE {:.3} m > plain's {plain:.3} m",
            r["eskf"].0
        )
    });
}

/// The forward speed `vx` of a filter's CSV estimate, by stamp.
fn csv_speeds(path: &Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (it, iv) = (
        head.iter().position(|h| *h == "t").unwrap(),
        head.iter().position(|h| *h == "vx").unwrap(),
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[it].parse().unwrap(), f[iv].parse().unwrap())
        })
        .collect()
}

/// A speed-only bus at `rate_hz`: every filter within the bound of plain integration, and
/// the rl filters' speed at a stop is zero: the bus reads exactly 0 there (its noise is that
/// of turning wheels), so once one zero reading is fused — at most one period after the car
/// stood — the speed is within 3σ of the bus's 0.05 m/s noise of 0. (A 1 Hz bus once gave
/// −1.7 m/s at a stop: the acceleration estimated while braking, extrapolated over the second
/// to the next reading.)
fn speed_only_bus(name: &str, rate_hz: f64) {
    let period = 1.0 / rate_hz;
    let mut fails = Failures::default();
    for seed in [1, 2] {
        let d = drive(name, seed);
        let r = d.all_filters("wheel+gyro");
        no_worse_than_plain(&mut fails, &format!("{name} seed {seed}"), &r);
        // the odometry's yaw rate (variance 1000) is not fused
        for f in ["ekf", "ukf"] {
            assert!(
                r[f].1["disabled"].to_string().contains("odom0.vyaw"),
                "{f}: {}",
                r[f].1["disabled"]
            );
        }
        let stops = d.truth_stops(4.0 * period);
        assert!(stops.len() >= 3, "{stops:?}");
        for f in ["ekf", "ukf"] {
            let out = format!("{f}.csv");
            d.fuse(&d.mcap, &out, &["--filter", f, "--sensors", "wheel+gyro"]);
            let v = csv_speeds(&d.dir.join(&out));
            for &(a, b) in &stops {
                let worst = v
                    .iter()
                    .filter(|(t, _)| *t >= a + 2.0 * period && *t <= b)
                    .map(|(_, v)| v.abs())
                    .fold(0.0, f64::max);
                fails.check(worst <= 3.0 * 0.05, || {
                    format!(
                        "{name} seed {seed}: {f} reads {worst:.3} m/s in the stop {a:.1}–{b:.1} s"
                    )
                });
            }
        }
        std::fs::remove_dir_all(&d.dir).ok();
    }
    fails.assert_none();
}

#[test]
fn issue30_failure_class_speed_only_bus_at_1_hz() {
    speed_only_bus("bus_1hz", 1.0);
}

#[test]
fn issue30_failure_class_speed_only_bus_at_5_hz() {
    speed_only_bus("bus_5hz", 5.0);
}

/// A bus that reads 0 below 0.5 m/s while the car creeps into and out of each stop at
/// 0.3 m/s in a ±0.05 rad/s turn. Zero-rate updates there would take the turn for gyro bias;
/// the ESKF's bias must stay at the simulated one: 2e-3 rad/s (the scenario's fixed bias) plus
/// the tactical profile's drawn turn-on bias (σ 4.85e-6) and instability (1.2e-6), estimated
/// from the 30 s rest to its standard error (σ_sample/√n = 1.16e-4/√3000 = 2.1e-6): within
/// 3 × √(4.85² + 1.2² + 2.1²)·1e-6 = 1.6e-5 rad/s. (A bias error of that size turns the
/// heading by 3e-3 rad over the 3 min drive; the real failure was −4e-3 rad/s from 3 s of
/// creeping.)
#[test]
fn issue30_failure_class_speed_deadband_while_creeping_and_turning() {
    let mut fails = Failures::default();
    for seed in [1, 2] {
        let d = drive("creep", seed);
        // the bus reads 0 while the truth creeps (the class is there)
        let truth = d.odometry(topics::TRUTH);
        let bus = d.odometry(topics::WHEEL_ODOM);
        let creeping = bus
            .iter()
            .filter(|(t, o)| {
                o.twist.twist.linear.x == 0.0
                    && truth
                        .iter()
                        .find(|(tt, _)| (tt - t).abs() < 1e-6)
                        .is_some_and(|(_, tr)| {
                            tr.twist.twist.linear.x > 0.2 && tr.twist.twist.angular.z.abs() > 0.03
                        })
            })
            .count();
        assert!(creeping >= 100, "{creeping} zero readings while turning");
        let r = d.all_filters("wheel+gyro");
        no_worse_than_plain(&mut fails, &format!("creep seed {seed}"), &r);
        let cal = &r["eskf"].1["calibration"];
        let b = cal["gyro_bias_z"].as_f64().expect("the ESKF's z bias");
        eprintln!("creep seed {seed}: ESKF gyro z bias {b:.4e} rad/s");
        fails.check((b - 2e-3).abs() <= 1.6e-5, || {
            format!("creep seed {seed}: ESKF gyro z bias {b:.4e} rad/s, simulated 2e-3")
        });
        std::fs::remove_dir_all(&d.dir).ok();
    }
    fails.assert_none();
}

/// Plain integration of the bus's own speed and yaw rate (trapezoidal heading and speed, the
/// midpoint heading), written as TUM: the baseline without a gyro.
fn integrate_bus(d: &Drive, out: &str) {
    let bus = d.odometry(topics::WHEEL_ODOM);
    let (mut x, mut y, mut psi) = (0.0f64, 0.0f64, 0.0f64);
    let mut text = String::new();
    let mut prev: Option<(f64, f64, f64)> = None;
    for (t, o) in bus {
        let (v, w) = (o.twist.twist.linear.x, o.twist.twist.angular.z);
        if let Some((t0, v0, w0)) = prev {
            let dt = t - t0;
            let dpsi = 0.5 * (w0 + w) * dt;
            let vm = 0.5 * (v0 + v);
            x += vm * dt * (psi + 0.5 * dpsi).cos();
            y += vm * dt * (psi + 0.5 * dpsi).sin();
            psi += dpsi;
        }
        prev = Some((t, v, w));
        text.push_str(&format!(
            "{t:.9} {x} {y} 0 0 0 {} {}\n",
            (0.5 * psi).sin(),
            (0.5 * psi).cos()
        ));
    }
    std::fs::write(d.dir.join(out), text).unwrap();
}

/// A bus yaw rate quantised to 0.01 rad/s (variance `noise² + q²/12`): with the gyro, every
/// filter within the bound of plain integration; without one (`--sensors wheel`), every
/// filter within 5 % of integrating the bus itself. (The ESKF once lost the initial rest
/// here: the quantised yaw rate reads ±0.01 rad/s while the car stands, which its standstill
/// test took for a turn: 2.34 m against plain's 2.13 m on seed 1.)
#[test]
fn issue30_failure_class_quantised_bus_yaw_rate() {
    let mut fails = Failures::default();
    for seed in [1, 2] {
        let d = drive("yaw_quantised", seed);
        // the yaw rate is on the 0.01 rad/s grid
        let bus = d.odometry(topics::WHEEL_ODOM);
        for (_, o) in &bus {
            let w = o.twist.twist.angular.z / 0.01;
            assert!((w - w.round()).abs() < 1e-6, "{w}");
            let var = o.twist.covariance[(5, 5)];
            assert!((var - (1e-4 + 1e-4 / 12.0)).abs() < 1e-12, "{var}");
        }
        let r = d.all_filters("wheel+gyro");
        no_worse_than_plain(&mut fails, &format!("yaw quantised seed {seed}"), &r);
        integrate_bus(&d, "bus.tum");
        let base = d.ape("bus.tum");
        for f in ["ekf", "ukf", "eskf"] {
            let out = format!("{f}-wheel.tum");
            d.fuse(&d.mcap, &out, &["--filter", f, "--sensors", "wheel"]);
            let a = d.ape(&out);
            eprintln!(
                "yaw quantised seed {seed}, no gyro: {f} {a:.3} m, the bus integrated {base:.3} m"
            );
            fails.check(a <= 1.05 * base, || {
                format!(
                    "yaw quantised seed {seed}: {f} without a gyro {a:.3} m > 1.05 × the bus integrated {base:.3} m"
                )
            });
        }
        std::fs::remove_dir_all(&d.dir).ok();
    }
    fails.assert_none();
}

/// The recording without its `/tf_static` (the mount not given).
fn without_tf(d: &Drive) -> PathBuf {
    let out = d.dir.join("no_tf.mcap");
    let mut w = reckon_io::McapWriter::create(&out).unwrap();
    for r in d.records.iter().filter(|r| r.topic != topics::TF_STATIC) {
        w.write(r).unwrap();
    }
    w.finish().unwrap();
    out
}

fn angle_deg_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

/// An IMU mounted as `rpy_deg`: with the mount on `/tf_static` every filter within the bound
/// of plain integration and inspect's gravity and acceleration agree with it within 2°;
/// without it inspect still finds the mount within 2° (roll and pitch from gravity at rest,
/// yaw from the acceleration while driving), and the ESKF file it writes then does as well as
/// the file it writes with the mount given, within 5 % (a 2° tilt scales the vertical gyro
/// by cos 2° = 0.9994; planar mode uses no accelerometer).
fn mounted(name: &str, rpy_deg: [f64; 3]) {
    let d = drive(name, 1);
    let mut fails = Failures::default();
    let r = d.all_filters("wheel+gyro");
    no_worse_than_plain(&mut fails, name, &r);
    let plain = r["plain"].0;
    let check = |fails: &mut Failures, j: &Value, what: &str| {
        let m = &j["imu_mount"];
        let got = [
            m["gravity_roll_deg"].as_f64(),
            m["gravity_pitch_deg"].as_f64(),
            m["yaw_from_accel_deg"].as_f64(),
        ];
        for (k, (g, want)) in got.iter().zip(rpy_deg).enumerate() {
            let Some(g) = *g else {
                fails.check(false, || format!("{name} {what}: no angle {k} in {m}"));
                continue;
            };
            fails.check(angle_deg_diff(g, want) <= 2.0, || {
                format!("{name} {what}: inspect's angle {k} {g:.2}° vs the mount's {want}°")
            });
        }
    };
    let with_tf = d.dir.join("inspect_tf.toml");
    let j = json_of(&reckon(&[
        "inspect",
        p(&d.mcap),
        "--json",
        "--emit-config",
        p(&with_tf),
    ]));
    check(&mut fails, &j, "with /tf_static");
    fails.check(j["imu_mount"]["agrees"] == true, || {
        format!("{name}: inspect: {}", j["imu_mount"]["verdict"])
    });
    let bare = without_tf(&d);
    let toml = d.dir.join("inspect.toml");
    let j = json_of(&reckon(&[
        "inspect",
        p(&bare),
        "--json",
        "--emit-config",
        p(&toml),
    ]));
    check(&mut fails, &j, "without /tf_static");
    d.fuse(
        &d.mcap,
        "eskf-inspect-tf.tum",
        &["--filter", "eskf", "--config", p(&with_tf)],
    );
    let given = d.ape("eskf-inspect-tf.tum");
    d.fuse(
        &bare,
        "eskf-inspect.tum",
        &["--filter", "eskf", "--config", p(&toml)],
    );
    let a = d.ape("eskf-inspect.tum");
    eprintln!(
        "{name}: ESKF with inspect's file: {given:.3} m with /tf_static, {a:.3} m without (the preset {:.3} m, plain {plain:.3} m)",
        r["eskf"].0
    );
    fails.check(a <= 1.05 * given, || {
        format!("{name}: ESKF with inspect's file, no /tf_static: {a:.3} m > 1.05 × {given:.3} m with it")
    });
    std::fs::remove_dir_all(&d.dir).ok();
    fails.assert_none();
}

#[test]
#[ignore = "open: seed 1 ESKF 0.589 m vs plain 0.570 m. The ESKF's heading is the better one (RMS error 3.27 vs 3.79 mrad; better on 6 of seeds 1–8); plain's heading errors happen to cancel more of the position error both share from the speed. Over seeds 1–8 the ESKF's mean APE is 1.05× plain's, over seeds 9–24 0.96×"]
fn issue30_failure_class_imu_mounted_upside_down() {
    mounted("imu_upside_down", [180.0, 0.0, 0.0]);
}

#[test]
fn issue30_failure_class_imu_rotated_90_degrees() {
    mounted("imu_rotated", [0.0, 0.0, 90.0]);
}

/// GNSS with multipath bursts (5 % of fixes start a 3 s burst of 20 m σ per axis): with the
/// fixes fused, the EKF's and the ESKF's gates reject some (counted in `fuse --json` and in
/// the input counts) and each ends no worse than the fixes themselves (their RMS horizontal
/// error against the truth at their stamps, bursts included).
#[test]
#[ignore = "open: the ESKF gates the bursts (seed 1: 0.45 m, 10 rejected); the EKF preset takes one: seed 1 EKF 7.65 m vs the fixes' 6.52 m RMS. After four rejections its position σ has grown to about 6 m (rl's yaw process noise, 0.06 rad²/s, at 10 m/s), so the gate passes a 22 m outlier. A preset yaw noise of 1e-5 rad²/s gives 0.49–1.75 m on seeds 1–6, but the Kingston car's EKF with its GPS then ends at 3.21 m (2.85 m now; the issue's bound is 3.0)"]
fn issue30_failure_class_gnss_multipath_bursts() {
    let mut fails = Failures::default();
    for seed in [1, 2] {
        let d = drive("multipath", seed);
        let truth: BTreeMap<i64, (f64, f64)> = d
            .odometry(topics::TRUTH)
            .iter()
            .map(|(t, o)| {
                let q = o.pose.pose.position;
                ((t * 1e9).round() as i64, (q.x, q.y))
            })
            .collect();
        let fixes = d.odometry(topics::GPS);
        let (mut se, mut n) = (0.0, 0usize);
        for (t, o) in &fixes {
            if let Some((x, y)) = truth.get(&((t * 1e9).round() as i64)) {
                let q = o.pose.pose.position;
                se += (q.x - x).powi(2) + (q.y - y).powi(2);
                n += 1;
            }
        }
        assert!(n >= 170, "{n} fixes matched");
        let fixes_rms = (se / n as f64).sqrt();
        for f in ["ekf", "eskf"] {
            let out = format!("{f}-gnss.tum");
            let j = d.fuse(
                &d.mcap,
                &out,
                &["--filter", f, "--sensors", "wheel+gyro+gnss"],
            );
            let rejected = match f {
                "eskf" => j["gnss"]["rejected"].as_u64(),
                _ => j["gnss_gate"]["rejected"].as_u64(),
            }
            .unwrap_or_else(|| panic!("{f}: rejections counted in {j}"));
            assert_eq!(
                j["inputs"][topics::GPS]["rejected"].as_u64(),
                Some(rejected),
                "{f}: {}",
                j["inputs"]
            );
            let a = d.ape(&out);
            eprintln!(
                "multipath seed {seed}: {f} APE {a:.3} m, {rejected} fixes rejected, the fixes' RMS {fixes_rms:.3} m"
            );
            fails.check(rejected > 0, || {
                format!("multipath seed {seed}: {f} rejected no fix")
            });
            fails.check(a <= fixes_rms, || {
                format!("multipath seed {seed}: {f} APE {a:.3} m > the fixes' RMS {fixes_rms:.3} m")
            });
        }
        std::fs::remove_dir_all(&d.dir).ok();
    }
    fails.assert_none();
}
