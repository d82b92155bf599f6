//! ESKF scenario tests on simulated recordings (issue 7): drift through a GNSS outage against
//! the robot_localization-compatible EKF, consistency (NEES), calibration convergence,
//! standstill, slip detection. Few seeds here (debug build); `quay_outage_20_seeds` (ignored,
//! run with `--release -- --ignored --nocapture`) prints the 20-seed numbers.
//!
//! Independent truths: positions from `/simulation/p3d`; the wheel-radius scale as truth path
//! length over nominal rear-encoder distance; the gyro z bias by least squares of
//! `ω_m,z = (1+e)·r_true + b` against the truth yaw rate; slip by replaying the simulator's own
//! vehicle model and driver (`reckon_vehicle::dynamics`) for the per-wheel slip ratio and the
//! axle slip angles.

use nalgebra::{Matrix2, Vector2};
use reckon_core::msg::{Message, Record, topics};
use reckon_core::time::ns_to_s;
use reckon_filter::eskf::{self, EskfConfig, EskfEstimate, ImuProfile, WheelSource};
use reckon_sim::Scenario;

struct Truth {
    t: Vec<f64>,
    xy: Vec<Vector2<f64>>,
    r: Vec<f64>,
}

fn truth(recs: &[Record]) -> Truth {
    let mut tr = Truth {
        t: vec![],
        xy: vec![],
        r: vec![],
    };
    for rec in recs {
        if rec.topic == topics::TRUTH
            && let Message::Odometry(o) = &rec.msg
        {
            tr.t.push(ns_to_s(rec.stamp_ns()));
            tr.xy
                .push(Vector2::new(o.pose.pose.position.x, o.pose.pose.position.y));
            tr.r.push(o.twist.twist.angular.z);
        }
    }
    tr
}

fn truth_at(tr: &Truth, t: f64) -> Vector2<f64> {
    let i = tr.t.partition_point(|&s| s < t).clamp(1, tr.t.len() - 1);
    let a = (t - tr.t[i - 1]) / (tr.t[i] - tr.t[i - 1]);
    tr.xy[i - 1] + (tr.xy[i] - tr.xy[i - 1]) * a
}

fn nearest(est: &[EskfEstimate], t: f64) -> &EskfEstimate {
    let i = est
        .partition_point(|e| ns_to_s(e.stamp_ns) < t)
        .min(est.len() - 1);
    &est[i]
}

fn quay(gnss_until_s: f64) -> Scenario {
    let mut sc = Scenario::builtin("quay-outage").expect("built-in scenario");
    sc.imu.profile = "industrial".into();
    sc.vehicle.wheel_radius_error = [0.01; 4];
    sc.vehicle.payload_kg = 2000.0;
    if let Some(g) = sc.gnss.as_mut() {
        g.outages = vec![reckon_sim::scenario::Outage {
            start_s: gnss_until_s,
            end_s: gnss_until_s + 60.0,
        }];
    }
    sc
}

fn eskf_cfg() -> EskfConfig {
    EskfConfig::for_sensor_set("wheel+gyro+gnss", ImuProfile::Industrial).expect("sensor set")
}

/// Horizontal drift and 2-dof NEES at outage start + 5/30/60 s.
fn eskf_drift(recs: &[Record], tr: &Truth, outage: f64) -> ([f64; 3], [f64; 3]) {
    let run = eskf::run(&eskf_cfg(), recs).expect("valid config");
    let mut d = [0.0; 3];
    let mut nees = [0.0; 3];
    for (j, dt) in [5.0, 30.0, 60.0].iter().enumerate() {
        let e = nearest(&run.estimates, outage + dt);
        let err = e.xy() - truth_at(tr, ns_to_s(e.stamp_ns));
        let p: Matrix2<f64> = e
            .position_covariance()
            .fixed_view::<2, 2>(0, 0)
            .into_owned();
        d[j] = err.norm();
        nees[j] = (err.transpose() * p.try_inverse().expect("P_xy invertible") * err)[(0, 0)];
    }
    (d, nees)
}

/// RMS horizontal error over the outage `[outage, outage + 60]` of a trajectory.
fn rms_over_outage(traj: &[(f64, Vector2<f64>)], tr: &Truth, outage: f64) -> f64 {
    let errs: Vec<f64> = traj
        .iter()
        .filter(|(t, _)| *t > outage && *t < outage + 60.0)
        .map(|(t, p)| (p - truth_at(tr, *t)).norm_squared())
        .collect();
    (errs.iter().sum::<f64>() / errs.len().max(1) as f64).sqrt()
}

fn ekf_trajectory(recs: &[Record]) -> Vec<(f64, Vector2<f64>)> {
    let cfg = reckon_filter::preset("wheel+gyro+gnss").expect("preset");
    let tfs: Vec<_> = recs
        .iter()
        .filter_map(|r| match &r.msg {
            Message::Tf(v) => Some(v.clone()),
            _ => None,
        })
        .flatten()
        .collect();
    let mut node =
        reckon_filter::Node::new(cfg, reckon_filter::FilterKind::Ekf, &tfs).expect("node");
    let mut est = vec![];
    for r in recs {
        est.extend(node.process(r));
    }
    est.extend(node.finish());
    est.iter()
        .map(|e| (ns_to_s(e.stamp_ns), Vector2::new(e.state[0], e.state[1])))
        .collect()
}

fn ekf_drift(recs: &[Record], tr: &Truth, outage: f64) -> [f64; 3] {
    let traj = ekf_trajectory(recs);
    let mut d = [0.0; 3];
    for (j, dt) in [5.0, 30.0, 60.0].iter().enumerate() {
        let i = traj
            .partition_point(|e| e.0 < outage + dt)
            .min(traj.len() - 1);
        let (t, p) = traj[i];
        d[j] = (p - truth_at(tr, t)).norm();
    }
    d
}

#[test]
fn quay_outage_eskf_beats_ekf_and_is_consistent() {
    let sc = quay(40.0);
    for seed in [3u64, 11] {
        let sim = reckon_sim::simulate(&sc, seed);
        let tr = truth(&sim.records);
        let run = eskf::run(&eskf_cfg(), &sim.records).expect("valid config");
        let traj: Vec<_> = run
            .estimates
            .iter()
            .map(|e| (ns_to_s(e.stamp_ns), e.xy()))
            .collect();
        let rms = rms_over_outage(&traj, &tr, 40.0);
        let rms_ekf = rms_over_outage(&ekf_trajectory(&sim.records), &tr, 40.0);
        let (d, nees) = eskf_drift(&sim.records, &tr, 40.0);
        eprintln!(
            "seed {seed}: rms eskf {rms:.3} ekf {rms_ekf:.3}; eskf drift {d:?} nees {nees:?}"
        );
        // RMS error through the 60 s outage at least 3× lower than the rl EKF's.
        assert!(3.0 * rms < rms_ekf, "rms eskf {rms} ekf {rms_ekf}");
        // single-run NEES (2 dof) below the 99.9 % χ²₂ bound (13.8) at 5/30/60 s.
        for n in nees {
            assert!(n < 13.8, "NEES {n}");
        }
    }
}

#[test]
fn calibration_converges_with_sixty_seconds_of_gnss() {
    let sc = quay(60.0);
    let sim = reckon_sim::simulate(&sc, 6);
    let tr = truth(&sim.records);
    let run = eskf::run(&eskf_cfg(), &sim.records).expect("valid config");
    let cal = nearest(&run.estimates, 60.0).calibration;
    // Truth scale: truth path length / nominal rear-encoder distance over [0, 60] s.
    let mut dist = 0.0;
    for i in 1..tr.t.len() {
        if tr.t[i] > 60.0 {
            break;
        }
        dist += (tr.xy[i] - tr.xy[i - 1]).norm();
    }
    let (mut e0, mut e1) = (None, None);
    for r in &sim.records {
        if let Message::JointState(j) = &r.msg
            && j.name.len() == 4
            && ns_to_s(r.stamp_ns()) <= 60.0
        {
            let v = 0.5 * (j.position[2] + j.position[3]) * sc.vehicle.wheel_radius_m;
            e0.get_or_insert(v);
            e1 = Some(v);
        }
    }
    let k_truth = dist / (e1.expect("encoders") - e0.expect("encoders"));
    let k_err = (cal.wheel_radius_scale / k_truth - 1.0).abs();
    assert!(
        k_err < 1e-3,
        "wheel scale {} vs truth {k_truth}",
        cal.wheel_radius_scale
    );
    // Truth bias: least squares ω_m,z = (1+e) r + b over [0, 60] s.
    let (mut sxx, mut sx, mut sy, mut sxy, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for r in &sim.records {
        if let (true, Message::Imu(m)) = (r.topic == topics::IMU, &r.msg) {
            let t = ns_to_s(r.stamp_ns());
            if t > 60.0 {
                break;
            }
            let i = tr.t.partition_point(|&s| s < t).min(tr.t.len() - 1);
            let (x, y) = (tr.r[i], m.angular_velocity.z);
            sxx += x * x;
            sx += x;
            sy += y;
            sxy += x * y;
            n += 1.0;
        }
    }
    let e = (n * sxy - sx * sy) / (n * sxx - sx * sx);
    let b = (sy - e * sx) / n;
    // Seed 6 has a turn-on bias of about −1e-3 rad/s: within 10 % of it.
    assert!(b.abs() > 5e-4, "seed choice: bias {b}");
    assert!(
        (cal.gyro_bias_z - b).abs() < 0.1 * b.abs(),
        "bias {} vs {b}",
        cal.gyro_bias_z
    );
}

#[test]
fn standstill_does_not_grow_position_covariance() {
    let sc = Scenario::builtin("standstill").expect("built-in scenario");
    let sim = reckon_sim::simulate(&sc, 2);
    let mut cfg = EskfConfig::for_sensor_set("wheel+gyro", ImuProfile::Industrial).expect("set");
    cfg.sensors.wheel = WheelSource::Odometry;
    let run = eskf::run(&cfg, &sim.records).expect("valid config");
    let first = &run.estimates[1];
    let last = run.estimates.last().expect("estimates");
    let p0 = first.covariance[(0, 0)] + first.covariance[(1, 1)];
    let p1 = last.covariance[(0, 0)] + last.covariance[(1, 1)];
    // Zero-velocity: no process noise on position while the wheels report rest.
    assert!((p1 - p0).abs() <= 1e-12 * p0, "{p0} → {p1}");
    // Zero-rate updates learn the gyro bias: σ_bz falls below 1/10 of the turn-on σ.
    assert!(run.summary.calibration_sigma.gyro_bias_z < 1.05e-4);
}

/// True slip: replay the simulator's vehicle model and driver on a 2 ms grid; every 20 ms
/// the largest drive-wheel slip ratio |κ| and the largest axle slip angle |α|.
fn slip_replay(sc: &Scenario) -> Vec<(f64, f64, f64)> {
    use reckon_vehicle::dynamics::{AxleFriction, Controls, VehicleModel, VehicleState};
    let params = sc.vehicle_params();
    let model = VehicleModel::new(params.clone());
    let route = sc.route_resolved().expect("route");
    let mut driver =
        reckon_sim::driver::Driver::new(&route, params.geometry, params.max_decel_mps2);
    let mut s = VehicleState::default();
    let mut c = Controls::default();
    let xs = params.geometry.steered_axle_x();
    let mut out = vec![];
    let n = (sc.duration_s() / 0.002).round() as usize;
    for k in 0..n {
        let t = k as f64 * 0.002;
        if k % 25 == 0 {
            c = driver.control(t, s.x, s.y, s.yaw);
        }
        let (sy, cy) = s.yaw.sin_cos();
        let mu = AxleFriction {
            fixed: sc.floor.friction_at(s.x, s.y, params.friction),
            steered: sc
                .floor
                .friction_at(s.x + cy * xs, s.y + sy * xs, params.friction),
        };
        model.step(&mut s, c, mu, 0.002);
        if k % 10 == 0 {
            let kappa = s.slip_ratio.iter().fold(0.0f64, |a, b| a.max(b.abs()));
            let alpha = s.slip_angle[0].abs().max(s.slip_angle[1].abs());
            out.push((t + 0.002, kappa, alpha));
        }
    }
    out
}

#[test]
fn slippery_patch_skids_are_flagged() {
    // Issue 7: recall ≥ 90 % of the time the drive wheels slip by more than 5 % (slip ratio),
    // false alarms < 1 % of the calm time (|κ| and |α| below 1 %), and drift through the
    // patch lower with detection than without. Raw encoders with the free-rolling front
    // wheels, wheel+gyro, four seeds.
    let sc = Scenario::builtin("slippery-patch").expect("built-in scenario");
    let truth_slip = slip_replay(&sc);
    for seed in 1..=4u64 {
        let sim = reckon_sim::simulate(&sc, seed);
        let mut cfg =
            EskfConfig::for_sensor_set("wheel+gyro", ImuProfile::Industrial).expect("set");
        cfg.sensors.wheel = WheelSource::JointStates;
        let run = eskf::run(&cfg, &sim.records).expect("valid config");
        let slip = &run.summary.slip;
        let flagged = |t: f64| slip.intervals.iter().any(|iv| t >= iv[0] && t <= iv[1]);
        let (mut n_slip, mut hit, mut n_calm, mut fa) = (0, 0, 0, 0);
        for &(t, kappa, alpha) in &truth_slip {
            if kappa > 0.05 {
                n_slip += 1;
                hit += flagged(t) as usize;
            } else if kappa < 0.01 && alpha < 0.01 {
                n_calm += 1;
                fa += flagged(t) as usize;
            }
        }
        let recall = hit as f64 / n_slip.max(1) as f64;
        let false_alarm = fa as f64 / n_calm.max(1) as f64;
        cfg.slip.enabled = false;
        let blind = eskf::run(&cfg, &sim.records).expect("valid config");
        let tr = truth(&sim.records);
        let final_error = |r: &eskf::EskfRun| {
            let e = r.estimates.last().expect("estimates");
            (e.xy() - truth_at(&tr, ns_to_s(e.stamp_ns))).norm()
        };
        let (with, without) = (final_error(&run), final_error(&blind));
        eprintln!(
            "seed {seed}: slip events {} recall {recall:.3} false alarms {false_alarm:.4}; \
             final error with detection {with:.2} m, without {without:.2} m",
            slip.events
        );
        assert!(
            n_slip > 300,
            "the scenario must spin and lock the drive wheels"
        );
        assert!(recall >= 0.9, "seed {seed}: recall {recall}");
        assert!(
            false_alarm < 0.01,
            "seed {seed}: false alarms {false_alarm}"
        );
        assert!(with < 0.75 * without, "seed {seed}: {with} vs {without}");
    }
}

#[test]
#[ignore = "20 seeds: run with --release -- --ignored --nocapture"]
fn quay_outage_20_seeds() {
    let sc = quay(40.0);
    let mut sum = [[0.0; 3]; 3];
    for seed in 0..20u64 {
        let sim = reckon_sim::simulate(&sc, seed);
        let tr = truth(&sim.records);
        let (d, nees) = eskf_drift(&sim.records, &tr, 40.0);
        let de = ekf_drift(&sim.records, &tr, 40.0);
        for j in 0..3 {
            sum[0][j] += d[j] / 20.0;
            sum[1][j] += de[j] / 20.0;
            sum[2][j] += nees[j] / 20.0;
        }
    }
    eprintln!(
        "mean drift 5/30/60 s: eskf {:?} ekf {:?}; ANEES(2 dof) {:?}",
        sum[0], sum[1], sum[2]
    );
    for (eskf, ekf) in sum[0].iter().zip(sum[1].iter()) {
        assert!(3.0 * eskf < *ekf, "eskf {eskf} ekf {ekf}");
    }
}

/// Final horizontal error of an ESKF run against the truth.
fn eskf_final_error(cfg: &EskfConfig, recs: &[Record]) -> (f64, eskf::EskfRun) {
    let tr = truth(recs);
    let run = eskf::run(cfg, recs).expect("valid config");
    let e = run.estimates.last().expect("estimates");
    let err = (e.xy() - truth_at(&tr, ns_to_s(e.stamp_ns))).norm();
    (err, run)
}

fn thesis_route_60s(seed: u64) -> Vec<Record> {
    let mut sc = Scenario::builtin("thesis-route").expect("built-in scenario");
    sc.duration_s = Some(60.0);
    reckon_sim::simulate(&sc, seed).records
}

#[test]
fn issue7_wheel_yaw_rate_leaves_the_wheel_scale_alone() {
    // The wheel-vs-gyro yaw rate sees only scale/track; on the thesis route (0.3 % L/R radius
    // mismatch, understeer) that ratio is off by percents, and letting it move the scale cost
    // 2.2 m of drift in 60 s on seed 1 (0.4 m without). Without GNSS or an accelerometer
    // nothing else observes the scale: it must stay at its prior, exactly.
    let recs = thesis_route_60s(1);
    let mut cfg = EskfConfig::for_sensor_set("wheel+gyro", ImuProfile::Industrial).expect("set");
    let (err, run) = eskf_final_error(&cfg, &recs);
    assert_eq!(run.summary.calibration.wheel_radius_scale, 1.0);
    cfg.wheel.yaw_rate_informs_scale = true;
    let (err_coupled, run_coupled) = eskf_final_error(&cfg, &recs);
    eprintln!(
        "60 s error {err:.2} m; with the yaw rate moving the scale ({:.4}) {err_coupled:.2} m",
        run_coupled.summary.calibration.wheel_radius_scale
    );
    assert!(err < 0.5 * err_coupled, "{err} vs {err_coupled}");
}

#[test]
fn issue7_ahrs_roll_pitch_is_not_fused_as_white_noise() {
    // The AHRS roll/pitch error is a Gauss–Markov process (T = 5 s); fused at 100 Hz as white
    // it is trusted 1000× too much, the accelerometer bias is then learned against a wrong
    // tilt, and wheel+imu drifted 6.6 m in 60 s on seed 1 (2.0 m with the correlation).
    let recs = thesis_route_60s(1);
    let mut cfg = EskfConfig::for_sensor_set("wheel+imu", ImuProfile::Industrial).expect("set");
    let (err, _) = eskf_final_error(&cfg, &recs);
    cfg.imu.orientation_correlation_s = 0.0;
    let (err_white, _) = eskf_final_error(&cfg, &recs);
    eprintln!("60 s error {err:.2} m; roll/pitch as white noise {err_white:.2} m");
    assert!(err < 0.6 * err_white, "{err} vs {err_white}");
}

#[test]
fn issue14_orientation_every_tenth_of_a_second_carries_the_per_sample_information() {
    // The AHRS roll/pitch error is correlated over T = 5 s, so an update every Δt is weighted
    // by Δt/2T: fused at 10 Hz with the variance 2T/0.1 s = 100× instead of at 100 Hz with
    // 1000×, the information per second is the same (10/100 = 100/1000), the updates a
    // tenth. The tilt's σ and the drift must then be those of the per-sample updates.
    let recs = thesis_route_60s(1);
    let mut cfg = EskfConfig::for_sensor_set("wheel+imu", ImuProfile::Industrial).expect("set");
    assert_eq!(cfg.imu.orientation_interval_s, 0.1);
    let (err, run) = eskf_final_error(&cfg, &recs);
    cfg.imu.orientation_interval_s = 0.0;
    let (err_every, run_every) = eskf_final_error(&cfg, &recs);
    let n = |r: &eskf::EskfRun| r.summary.nis["roll_pitch"].n as f64;
    let roll_sigma = |r: &eskf::EskfRun| {
        let e = r.estimates.last().expect("estimates");
        e.covariance[(3, 3)].sqrt()
    };
    eprintln!(
        "updates {} vs {}; roll σ {:.3e} vs {:.3e} rad; 60 s error {err:.3} vs {err_every:.3} m",
        n(&run),
        n(&run_every),
        roll_sigma(&run),
        roll_sigma(&run_every)
    );
    let ratio = n(&run_every) / n(&run);
    assert!((9.5..=10.5).contains(&ratio), "{ratio}");
    let s = roll_sigma(&run) / roll_sigma(&run_every);
    assert!((0.98..=1.02).contains(&s), "roll σ ratio {s}");
    assert!(
        (err - err_every).abs() < 0.05 * err_every.max(0.1),
        "{err} vs {err_every}"
    );
}

#[test]
fn issue16_zero_rate_every_tenth_of_a_second_learns_the_bias_as_every_sample() {
    // At standstill the gyro reads its bias plus white noise. The rates are gathered in
    // blocks of 0.1 s (or one sample) and fused as one zero-rate update per 30 s of the
    // standstill: the 120 s rest gives the same updates either way, the bias must be learnt
    // as well (same σ, same estimate within a fraction of σ) and the standing vehicle must
    // stay where it stood.
    let sc = Scenario::builtin("standstill").expect("built-in scenario");
    let sim = reckon_sim::simulate(&sc, 2);
    for set in ["wheel+gyro", "wheel+imu"] {
        let mut cfg = EskfConfig::for_sensor_set(set, ImuProfile::Industrial).expect("set");
        cfg.sensors.wheel = WheelSource::Odometry;
        assert_eq!(cfg.imu.zero_rate_interval_s, 0.1);
        let run = eskf::run(&cfg, &sim.records).expect("valid config");
        cfg.imu.zero_rate_interval_s = 0.0;
        let every = eskf::run(&cfg, &sim.records).expect("valid config");
        let n = |r: &eskf::EskfRun| r.summary.nis["zero_rate"].n as f64;
        let (s, s_every) = (
            run.summary.calibration_sigma.gyro_bias_z,
            every.summary.calibration_sigma.gyro_bias_z,
        );
        let (b, b_every) = (
            run.summary.calibration.gyro_bias_z,
            every.summary.calibration.gyro_bias_z,
        );
        let moved = |r: &eskf::EskfRun| {
            let (a, z) = (&r.estimates[1], r.estimates.last().expect("estimates"));
            (z.xy() - a.xy()).norm()
        };
        eprintln!(
            "{set}: updates {} vs {}; σ_bz {s:.4e} vs {s_every:.4e}; b_z {b:.4e} vs \
             {b_every:.4e}; moved {:.2e} vs {:.2e} m",
            n(&run),
            n(&every),
            moved(&run),
            moved(&every)
        );
        // 120 s less the start-up hold-off, in spans of 30 s: three updates and the rest
        // still gathering at the end
        assert_eq!(n(&run), 3.0, "{set}");
        assert_eq!(n(&every), n(&run), "{set}");
        assert!(
            (0.98..=1.02).contains(&(s / s_every)),
            "{set}: σ {s} vs {s_every}"
        );
        assert!(
            (b - b_every).abs() < 0.1 * s_every,
            "{set}: {b} vs {b_every}"
        );
        // (the inertial filter settles by 1.7 mm before the rest is detected, both ways)
        assert!(moved(&run) < 2e-3, "{set}: {}", moved(&run));
        assert!((moved(&run) - moved(&every)).abs() < 1e-4, "{set}");
    }
}

#[test]
fn issue16_a_standing_vehicle_keeps_its_inertial_position_bit_for_bit() {
    // The thesis route stops on the way. While the truth stands still, the inertial ESKF's
    // position must not move at all (held in the propagation, left alone by every standstill
    // update), whether the zero-velocity update runs every 0.1 s or at every sample; before,
    // it crept by the velocity residual (0.14 m in the 57 standing minutes of a 1 h run).
    let sc = Scenario::builtin("thesis-route").expect("built-in scenario");
    let sim = reckon_sim::simulate(&sc, 3);
    let tr = truth(&sim.records);
    // truth rests: runs of bit-identical truth positions lasting over 2 s
    let mut rests = vec![];
    let mut start = 0;
    for i in 1..=tr.t.len() {
        if i == tr.t.len() || tr.xy[i] != tr.xy[start] {
            if tr.t[i - 1] - tr.t[start] > 2.0 {
                rests.push((tr.t[start], tr.t[i - 1]));
            }
            start = i;
        }
    }
    assert!(!rests.is_empty(), "the route stops on the way");
    let mut cfg = EskfConfig::for_sensor_set("wheel+imu", ImuProfile::Industrial).expect("set");
    cfg.sensors.wheel = WheelSource::Odometry;
    assert_eq!(cfg.imu.zero_velocity_interval_s, 0.1);
    let run = eskf::run(&cfg, &sim.records).expect("valid config");
    cfg.imu.zero_velocity_interval_s = 0.0;
    let every = eskf::run(&cfg, &sim.records).expect("valid config");
    for r in [&run, &every] {
        let mut checked = 0;
        for &(a, b) in &rests {
            // the standstill is detected from the wheels within a few of their samples, and
            // the truth's last resting sample may already see the departure's first push
            let held: Vec<&EskfEstimate> = r
                .estimates
                .iter()
                .filter(|e| (a + 0.5..=b - 0.1).contains(&ns_to_s(e.stamp_ns)))
                .collect();
            for e in &held {
                assert_eq!(
                    e.xy(),
                    held[0].xy(),
                    "rest {a:.2}–{b:.2} s, at {}",
                    e.stamp_ns
                );
            }
            checked += held.len();
        }
        assert!(checked > 100, "{checked} estimates at rest");
    }
    let n = |r: &eskf::EskfRun| r.summary.nis["zero_velocity"].n as f64;
    let ratio = n(&every) / n(&run);
    assert!((8.0..=10.5).contains(&ratio), "{ratio}");
}

/// A 1 Hz speed-only bus reads 0 at 60 s; the car pulls away at 60.2 s turning at 5 mrad/s
/// (below the gyro's "turning" test: the rest's ±1 mrad/s noise gives 8σ = 8 mrad/s) and the
/// bus reads 1 m/s only at 61 s. The heading held through the standstill must take the gyro's
/// turn since the 60 s reading when the standstill ends: at 65 s the heading is
/// 5e-3 × (65 − 60.2) = 0.024 rad, as plain integration has it (0.020 rad when the 0.8 s
/// between the pull-away and the reading are lost).
#[test]
fn issue30_a_pull_away_before_the_next_speed_reading_keeps_the_gyros_turn() {
    use reckon_core::msg::{Header, Imu, Odometry};
    let stamp = |t: f64| reckon_core::time::s_to_ns(t);
    let mut recs = Vec::new();
    for k in 0..=6500 {
        let t = k as f64 * 0.01;
        let turn = if t > 60.2 { 5e-3 } else { 0.0 };
        let noise = if k % 2 == 0 { 1e-3 } else { -1e-3 };
        let m = Imu {
            header: Header {
                stamp_ns: stamp(t),
                frame_id: "base_link".into(),
            },
            angular_velocity: nalgebra::Vector3::new(0.0, 0.0, turn + noise),
            ..Imu::default()
        };
        recs.push(Record {
            topic: topics::IMU.into(),
            log_time_ns: m.header.stamp_ns,
            msg: Message::Imu(m),
        });
    }
    // at rest to 20 s, 1 m/s straight on to 40 s, standing from 41 s, away at 61 s
    for s in 0..=65 {
        let t = s as f64;
        let v = if (21..=40).contains(&s) || s >= 61 {
            1.0
        } else {
            0.0
        };
        let mut o = Odometry::default();
        o.header.stamp_ns = stamp(t);
        o.twist.twist.linear.x = v;
        o.twist.covariance[0] = 1e-4;
        o.twist.covariance[35] = 1e3;
        recs.push(Record {
            topic: topics::WHEEL_ODOM.into(),
            log_time_ns: o.header.stamp_ns,
            msg: Message::Odometry(Box::new(o)),
        });
    }
    let mut cfg = EskfConfig::for_sensor_set("wheel+gyro", ImuProfile::Industrial).expect("set");
    cfg.sensors.wheel = WheelSource::Odometry;
    cfg.sensors.wheel_yaw_rate = false;
    let run = eskf::run(&cfg, &recs).expect("valid config");
    let yaw_at = |t: f64| {
        let e = run
            .estimates
            .iter()
            .rfind(|e| ns_to_s(e.stamp_ns) <= t + 1e-9)
            .expect("estimates");
        e.state[5]
    };
    // the straight drive and the stop leave the heading where it was
    assert!(yaw_at(60.0).abs() < 1e-4, "{}", yaw_at(60.0));
    let yaw = yaw_at(65.0);
    assert!((yaw - 0.024).abs() < 2e-4, "heading {yaw} rad at 65 s");
}

/// A standstill's zero-rate update carries the gyro's bias instability as a floor: averaging a
/// stop's samples removes their white noise, not the bias's wander. On the 120 s standstill
/// (three updates of 30 s: `issue16_…`) with the random walk off and an instability of 1e-4
/// rad/s, each update's variance is the white part 1.44e-6/~3000 = 4.8e-10 plus 1e-8, so the
/// bias's σ is √(1.048e-8 / 3) = 5.91e-5 rad/s (the 1e-3 turn-on prior adds 0.4 %); with no
/// floor the same samples would give 1.1e-5.
#[test]
fn issue30_a_stops_bias_is_trusted_to_the_gyros_instability() {
    let sc = Scenario::builtin("standstill").expect("built-in scenario");
    let sim = reckon_sim::simulate(&sc, 2);
    let mut cfg = EskfConfig::for_sensor_set("wheel+gyro", ImuProfile::Industrial).expect("set");
    cfg.sensors.wheel = WheelSource::Odometry;
    cfg.imu.gyro_random_walk = Some(0.0);
    let sigma = |cfg: &EskfConfig| {
        let run = eskf::run(cfg, &sim.records).expect("valid config");
        assert_eq!(run.summary.nis["zero_rate"].n, 3);
        run.summary.calibration_sigma.gyro_bias_z
    };
    cfg.imu.gyro_bias_instability = Some(1e-4);
    let s = sigma(&cfg);
    assert!((s / 5.91e-5 - 1.0).abs() < 0.02, "σ_bz {s}");
    cfg.imu.gyro_bias_instability = Some(0.0);
    let s0 = sigma(&cfg);
    assert!(s0 < 1.3e-5, "σ_bz without the floor {s0}");
}
