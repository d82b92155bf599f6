//! The scenario keys a twin of a real drive uses: a waypoint route with a speed profile and
//! stops, a start pose, a speed-only vehicle bus, recording latencies, a fixed gyro bias and
//! GNSS multipath bursts. Each test checks a number the key sets against what the simulated
//! recording shows.

mod common;

use common::odometry;
use reckon_core::msg::{Message, topics};
use reckon_sim::{Scenario, simulate};

/// 200 m east then 100 m north at 8 m/s, a 20 s stop half way east, the run starting with a
/// 30 s rest; a 2 Hz speed-only bus reading 2 % low, GNSS with 20 % bursts of 10 m.
const DRIVE: &str = r#"
name = "twin-like"
duration_s = 120.0
[vehicle]
max_speed_mps = 20.0
max_accel_mps2 = 2.0
max_decel_mps2 = 3.0
[route]
waypoints = [[10.0, 5.0, 8.0], [110.0, 5.0, 8.0], [200.0, 5.0, 5.0], [207.1, 7.9, 5.0], [210.0, 15.0, 5.0], [210.0, 55.0, 8.0], [210.0, 105.0, 8.0]]
stops = [{ waypoint = 0, duration_s = 30.0 }, { waypoint = 1, duration_s = 20.0 }]
start_pose = [10.0, 5.0, 0.0]
lookahead_s = 0.8
max_lateral_accel_mps2 = 3.0
[imu]
profile = "tactical"
rate_hz = 10.0
gyro_bias_rps = [0.0, 0.0, 2e-4]
latency_s = 0.03
[encoders]
enabled = false
[steering]
enabled = false
[vehicle_bus]
rate_hz = 2.0
speed_scale_error = -0.02
speed_noise_mps = 0.0
[gnss]
rate_hz = 1.0
noise_m = 1.0
latency_s = 0.2
[gnss.outliers]
burst_probability = 0.05
burst_length_s = 5.0
sigma_m = 10.0
"#;

#[test]
fn issue32_waypoint_profile_stops_and_start_pose_are_driven() {
    let sc = Scenario::from_toml_str(DRIVE).unwrap();
    let sim = simulate(&sc, 3);
    let truth = odometry(&sim.records, topics::TRUTH);
    let first = truth.values().next().unwrap();
    // the start pose is the truth's first pose
    assert!((first.pose.pose.position.x - 10.0).abs() < 1e-9);
    assert!((first.pose.pose.position.y - 5.0).abs() < 1e-9);
    // standing still for the first 30 s
    let moved_at = truth
        .iter()
        .find(|(_, o)| o.twist.twist.linear.x > 0.05)
        .map(|(t, _)| *t as f64 * 1e-9)
        .unwrap();
    assert!(
        (30.0..30.5).contains(&moved_at),
        "first moved at {moved_at} s"
    );
    // the profile speed is reached and not exceeded by more than the controller's overshoot
    let vmax = truth
        .values()
        .map(|o| o.twist.twist.linear.x)
        .fold(0.0, f64::max);
    assert!((7.5..8.3).contains(&vmax), "top speed {vmax}");
    // a stop at (110, 5) of about 20 s (speed below 0.05 m/s, after the start)
    let mut still = 0.0;
    let mut at = None;
    let stamps: Vec<(f64, &reckon_core::msg::Odometry)> =
        truth.iter().map(|(t, o)| (*t as f64 * 1e-9, o)).collect();
    for w in stamps.windows(2) {
        let p = w[0].1.pose.pose.position;
        let near_corner = (p.x - 110.0).abs() < 5.0 && (p.y - 5.0).abs() < 5.0;
        if w[0].0 > moved_at + 1.0 && near_corner && w[0].1.twist.twist.linear.x.abs() < 0.05 {
            still += w[1].0 - w[0].0;
            at.get_or_insert(w[0].1.pose.pose.position);
        }
    }
    let at = at.unwrap();
    assert!(
        (at.x - 110.0).abs() < 1.0 && (at.y - 5.0).abs() < 0.1,
        "stopped at {at:?}"
    );
    assert!((19.5..21.0).contains(&still), "stopped {still} s");
    // the route is followed: every truth point within 1 m of the polyline
    let route = [
        [10.0, 5.0],
        [110.0, 5.0],
        [200.0, 5.0],
        [207.1, 7.9],
        [210.0, 15.0],
        [210.0, 55.0],
        [210.0, 105.0],
    ];
    for (_, o) in &stamps {
        let p = o.pose.pose.position;
        let d = route
            .windows(2)
            .map(|w| {
                let (a, b) = (w[0], w[1]);
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let u =
                    (((p.x - a[0]) * dx + (p.y - a[1]) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
                ((p.x - a[0] - u * dx).powi(2) + (p.y - a[1] - u * dy).powi(2)).sqrt()
            })
            .fold(f64::INFINITY, f64::min);
        assert!(d < 1.0, "{d} m off the route at {p:?}");
    }
}

#[test]
fn issue32_vehicle_bus_latency_gyro_bias_and_outliers() {
    let sc = Scenario::from_toml_str(DRIVE).unwrap();
    let sim = simulate(&sc, 5);
    // log times never go back
    assert!(
        sim.records
            .windows(2)
            .all(|w| w[0].log_time_ns <= w[1].log_time_ns)
    );
    // no encoders or steering sensor
    assert!(sim.records.iter().all(|r| r.topic != topics::JOINT_STATES));
    // the bus: exactly 2 Hz, reading 2 % low against the truth at the same stamp
    let bus = odometry(&sim.records, topics::WHEEL_ODOM);
    let stamps: Vec<i64> = bus.keys().copied().collect();
    assert!(stamps.windows(2).all(|w| w[1] - w[0] == 500_000_000));
    let truth = odometry(&sim.records, topics::TRUTH);
    let (mut num, mut den) = (0.0, 0.0);
    for (t, o) in &bus {
        assert_eq!(o.twist.covariance[(5, 5)], 1e3, "yaw rate not measured");
        if let Some(tr) = truth.get(t) {
            num += o.twist.twist.linear.x * tr.twist.twist.linear.x;
            den += tr.twist.twist.linear.x.powi(2);
        }
    }
    let scale = num / den;
    assert!((scale - 0.98).abs() < 1e-6, "bus scale {scale}");
    // IMU logged 30 ms after its stamp, GNSS 200 ms
    let mut gyro_z = Vec::new();
    for r in &sim.records {
        match &r.msg {
            Message::Imu(m) if r.topic == topics::IMU => {
                assert_eq!(r.log_time_ns - m.header.stamp_ns, 30_000_000);
                if m.header.stamp_ns < 29_000_000_000 {
                    gyro_z.push(m.angular_velocity.z);
                }
            }
            Message::Odometry(o) if r.topic == topics::GPS => {
                assert_eq!(r.log_time_ns - o.header.stamp_ns, 200_000_000)
            }
            _ => {}
        }
    }
    // at rest the gyro reads the fixed bias (tactical turn-on bias σ 4.85e-6 rad/s)
    let mean = gyro_z.iter().sum::<f64>() / gyro_z.len() as f64;
    assert!((mean - 2e-4).abs() < 3e-5, "rest gyro mean {mean}");
    // GNSS errors: bursts of σ 10 m in about 5·0.05/(1 + 5·0.05) = 20 % of the fixes
    let gps = odometry(&sim.records, topics::GPS);
    let big = gps
        .iter()
        .filter(|(t, o)| {
            truth.get(t).is_some_and(|tr| {
                let d = o.pose.pose.position - tr.pose.pose.position;
                d.xy().norm() > 5.0
            })
        })
        .count();
    let frac = big as f64 / gps.len() as f64;
    assert!((0.05..0.4).contains(&frac), "outlier fraction {frac}");
}

#[test]
fn issue32_twin_keys_are_checked() {
    let err = |t: &str| Scenario::from_toml_str(t).unwrap_err().to_string();
    let e = err("[vehicle_bus]\nrate_hz = 1.0\nspeed = 3\n[encoders]\nenabled = false\n");
    assert!(e.contains("speed"), "{e}");
    let e = err("[vehicle_bus]\nrate_hz = 1.0\n");
    assert!(e.contains("encoders.enabled"), "{e}");
    let e = err("[vehicle_bus]\nrate_hz = 1e9\n[encoders]\nenabled = false\n");
    assert!(e.contains("vehicle_bus.rate_hz"), "{e}");
    let e = err("[imu]\nlatency_s = -1.0\n");
    assert!(e.contains("imu.latency_s"), "{e}");
    let e = err("[route]\nwaypoints = [[0, 0, 1], [10, 0]]\n");
    assert!(
        e.contains("route.waypoints[1]") && e.contains("every waypoint"),
        "{e}"
    );
    let e =
        err("[route]\nwaypoints = [[0, 0], [10, 0]]\nstops = [{ waypoint = 2, duration_s = 1 }]\n");
    assert!(e.contains("route.stops[0].waypoint"), "{e}");
    let e =
        err("[gnss]\n[gnss.outliers]\nburst_probability = 2.0\nburst_length_s = 1\nsigma_m = 1\n");
    assert!(e.contains("gnss.outliers.burst_probability"), "{e}");
}

/// The drive above with an ideal 2 Hz gyro (interval means or point samples) and GNSS errors
/// of σ 1 m, correlated over 10 s or independent.
fn variant(gyro_sampling: &str, gnss_extra: &str) -> Scenario {
    let text = DRIVE
        .replace(
            "profile = \"tactical\"\nrate_hz = 10.0",
            &format!("profile = \"ideal\"\nrate_hz = 2.0\ngyro_sampling = \"{gyro_sampling}\""),
        )
        .replace(
            "[gnss.outliers]\nburst_probability = 0.05",
            &format!("{gnss_extra}\n[gnss.outliers]\nburst_probability = 0.0"),
        )
        .replace("duration_s = 120.0", "duration_s = 600.0");
    Scenario::from_toml_str(&text).unwrap()
}

#[test]
fn issue32_interval_mean_gyro_samples_sum_to_the_true_heading_change() {
    // ideal gyro: what a sample sums to over the drive is the truth's heading change (the
    // route turns 90° left), exactly for interval means; point samples at 2 Hz miss the turn's
    // shape between them
    let heading_change = |sc: &Scenario| {
        let sim = simulate(sc, 3);
        let mut sum = 0.0;
        let mut first = None;
        for r in &sim.records {
            if let Message::Imu(m) = &r.msg
                && r.topic == topics::IMU
            {
                if first.is_some() {
                    // less the drive's fixed gyro bias of 2e-4 rad/s
                    sum += (m.angular_velocity.z - 2e-4) * 0.5;
                }
                first.get_or_insert(m.header.stamp_ns);
            }
        }
        let truth = odometry(&sim.records, topics::TRUTH);
        let yaw = |o: &reckon_core::msg::Odometry| {
            let q = o.pose.pose.orientation;
            let (x, y, z, w) = (q.i, q.j, q.k, q.w);
            (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
        };
        let t0 = first.unwrap();
        let (a, b) = (
            truth.range(t0..).next().unwrap().1,
            truth.iter().next_back().unwrap().1,
        );
        (sum, yaw(b) - yaw(a))
    };
    let (sum, truth) = heading_change(&variant("interval-mean", ""));
    assert!(
        (truth - std::f64::consts::FRAC_PI_2).abs() < 0.05,
        "the route turns left: {truth}"
    );
    assert!(
        (sum - truth).abs() < 0.01,
        "interval means sum to {sum}, truth {truth}"
    );
    let (point, _) = heading_change(&variant("instant", ""));
    assert!(
        (point - truth).abs() > (sum - truth).abs(),
        "point samples {point}"
    );
}

#[test]
fn issue32_gnss_correlation_gives_gauss_markov_errors() {
    // 1 Hz fixes with σ 1 m: consecutive errors correlate e^{−1/10} = 0.905 with a 10 s
    // correlation time, and about 0 without one; σ stays 1 m either way
    let stats = |sc: &Scenario| {
        let sim = simulate(sc, 11);
        let truth = odometry(&sim.records, topics::TRUTH);
        let gps = odometry(&sim.records, topics::GPS);
        let e: Vec<f64> = gps
            .iter()
            .filter_map(|(t, o)| {
                let tr = truth.get(&(t - 200_000_000)).or_else(|| truth.get(t))?;
                Some(o.pose.pose.position.x - tr.pose.pose.position.x)
            })
            .collect();
        let n = e.len() as f64;
        let var = e.iter().map(|x| x * x).sum::<f64>() / n;
        let lag1 = e.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / (n - 1.0) / var;
        (var.sqrt(), lag1, e.len())
    };
    let (sigma, rho, n) = stats(&variant("instant", "correlation_s = 10.0"));
    assert!(n > 500, "{n} fixes");
    assert!(
        (rho - (-0.1f64).exp()).abs() < 0.06,
        "lag-1 correlation {rho}"
    );
    assert!((sigma - 1.0).abs() < 0.35, "σ {sigma}");
    let (_, rho0, _) = stats(&variant("instant", ""));
    assert!(rho0.abs() < 0.15, "independent fixes correlate {rho0}");
    // a correlation time of 0 is refused, naming the key
    let bad = DRIVE.replace("latency_s = 0.2", "latency_s = 0.2\ncorrelation_s = 0.0");
    let e = Scenario::from_toml_str(&bad).unwrap_err().to_string();
    assert!(e.contains("gnss.correlation_s"), "{e}");
}

#[test]
fn issue32_gnss_error_at_rest_has_its_own_correlation_time() {
    // the drive's route ends after ~100 s; the vehicle then stands until 600 s. Independent
    // fixes while moving (no correlation_s), a 20 s correlation time while standing: the
    // error's change from one fix to the next has variance 2σ²(1 − e^{−Δt/T}), i.e. RMS
    // √(2(1 − e^{−1/20})) = 0.3122 m per axis at rest (σ 1 m, 1 Hz), and √2 m while moving
    let sc = variant("instant", "rest_correlation_s = 20.0");
    let sim = simulate(&sc, 5);
    let truth = odometry(&sim.records, topics::TRUTH);
    let gps = odometry(&sim.records, topics::GPS);
    // (error x, error y, standing) per fix, against the truth at the fix's stamp
    let e: Vec<(f64, f64, bool)> = gps
        .iter()
        .filter_map(|(t, o)| {
            let tr = truth.get(t)?;
            let v = tr.twist.twist.linear.x.hypot(tr.twist.twist.linear.y);
            Some((
                o.pose.pose.position.x - tr.pose.pose.position.x,
                o.pose.pose.position.y - tr.pose.pose.position.y,
                v < reckon_sim::scenario::STANDING_SPEED_MPS,
            ))
        })
        .collect();
    let step = |rest: bool| {
        let d: Vec<f64> = e
            .windows(2)
            .filter(|w| w[0].2 == rest && w[1].2 == rest)
            .flat_map(|w| [w[1].0 - w[0].0, w[1].1 - w[0].1])
            .collect();
        (
            (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt(),
            d.len() / 2,
        )
    };
    let (at_rest, n_rest) = step(true);
    let (moving, n_moving) = step(false);
    assert!(
        n_rest > 400 && n_moving > 40,
        "{n_rest} pairs at rest, {n_moving} moving"
    );
    let expected = (2.0 * (1.0 - (-1.0f64 / 20.0).exp())).sqrt();
    assert!(
        (at_rest / expected - 1.0).abs() < 0.1,
        "at rest {at_rest} m per fix, expected {expected}"
    );
    assert!(
        (moving / 2f64.sqrt() - 1.0).abs() < 0.2,
        "moving {moving} m per fix, expected √2"
    );
    // a correlation time of 0 is refused, naming the key
    let bad = DRIVE.replace(
        "latency_s = 0.2",
        "latency_s = 0.2\nrest_correlation_s = 0.0",
    );
    let e = Scenario::from_toml_str(&bad).unwrap_err().to_string();
    assert!(e.contains("gnss.rest_correlation_s"), "{e}");
}

/// (ln of the reported σ per horizontal axis, error x, error y) of every fix of a 4000 s run
/// of the drive above with `gnss_extra` in `[gnss]` (against the truth at the fix's stamp less
/// its 0.2 s latency), and the vertical variance over the horizontal one of each fix.
fn reported(gnss_extra: &str, seed: u64) -> (Vec<(f64, f64, f64)>, Vec<f64>) {
    let mut sc = variant("instant", gnss_extra);
    sc.duration_s = Some(4000.0);
    let sim = simulate(&sc, seed);
    let truth = odometry(&sim.records, topics::TRUTH);
    let gps = odometry(&sim.records, topics::GPS);
    let mut out = Vec::new();
    let mut vertical = Vec::new();
    for (t, o) in &gps {
        let Some(tr) = truth.get(&(t - 200_000_000)) else {
            continue;
        };
        let c = &o.pose.covariance;
        assert_eq!(c[(0, 0)], c[(1, 1)], "one σ per horizontal axis");
        out.push((
            c[(0, 0)].sqrt().ln(),
            o.pose.pose.position.x - tr.pose.pose.position.x,
            o.pose.pose.position.y - tr.pose.pose.position.y,
        ));
        vertical.push(c[(2, 2)] / c[(0, 0)]);
    }
    (out, vertical)
}

fn mean_sd_lag1(x: &[f64]) -> (f64, f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n;
    let lag1 = x.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum::<f64>() / (n - 1.0) / var;
    (m, var.sqrt(), lag1)
}

#[test]
fn issue32_reported_sigma_is_a_gauss_markov_log_process_the_error_follows() {
    // ln σ = ln 2 + 0.5·u, u a unit Gauss–Markov process of 20 s at 1 Hz: stationary mean
    // ln 2 = 0.6931, spread 0.5, lag-1 correlation e^{−1/20} = 0.9512. The error per axis is
    // noise_m·(σ / 2)^1 = σ / 2 times a unit Gauss–Markov process of 5 s (`correlation_s`):
    // error / (σ / 2) has RMS 1 and lag-1 correlation e^{−1/5} = 0.8187, in the lower and in
    // the upper half of σ alike
    let (fixes, vertical) = reported(
        "correlation_s = 5.0\n[gnss.reported_sigma]\nmedian_m = 2.0\nlog_spread = 0.5\n\
         correlation_s = 20.0",
        17,
    );
    assert!(fixes.len() > 3900, "{} fixes", fixes.len());
    let ls: Vec<f64> = fixes.iter().map(|f| f.0).collect();
    let (m, sd, rho) = mean_sd_lag1(&ls);
    // n_eff = n(1 − ρ)/(1 + ρ) ≈ 100: the mean's standard error 0.5/√100 = 0.05, the
    // spread's 0.5/√200 = 0.035, the lag-1 correlation's √((1 − ρ²)/n) ≈ 0.005
    assert!((m - 2f64.ln()).abs() < 0.15, "mean ln σ {m}");
    assert!((sd / 0.5 - 1.0).abs() < 0.15, "spread of ln σ {sd}");
    assert!((rho - (-0.05f64).exp()).abs() < 0.02, "lag-1 of ln σ {rho}");
    // the vertical reports 1.5 σ
    assert!(vertical.iter().all(|v| (v - 2.25).abs() < 1e-9));
    let z: Vec<(f64, f64, f64)> = fixes
        .iter()
        .map(|(l, x, y)| (*l, x / (0.5 * l.exp()), y / (0.5 * l.exp())))
        .collect();
    let rms = |part: &[&(f64, f64, f64)]| {
        (part.iter().map(|z| z.1 * z.1 + z.2 * z.2).sum::<f64>() / (2 * part.len()) as f64).sqrt()
    };
    let all: Vec<&(f64, f64, f64)> = z.iter().collect();
    let low: Vec<&(f64, f64, f64)> = z.iter().filter(|z| z.0 < 2f64.ln()).collect();
    let high: Vec<&(f64, f64, f64)> = z.iter().filter(|z| z.0 >= 2f64.ln()).collect();
    for (name, part) in [("all", &all), ("low σ", &low), ("high σ", &high)] {
        let r = rms(part);
        assert!((r - 1.0).abs() < 0.1, "{name}: error / σ_err RMS {r}");
    }
    let zx: Vec<f64> = z.iter().map(|z| z.1).collect();
    let (_, _, rz) = mean_sd_lag1(&zx);
    assert!(
        (rz - (-0.2f64).exp()).abs() < 0.04,
        "lag-1 of the error {rz}"
    );
    // an exponent of 0: every fix's error has σ noise_m = 1 m whatever σ it reports
    let (fixes0, _) = reported(
        "[gnss.reported_sigma]\nmedian_m = 2.0\nlog_spread = 0.5\ncorrelation_s = 20.0\n\
         error_exponent = 0.0",
        17,
    );
    let e2 = fixes0.iter().map(|f| f.1 * f.1 + f.2 * f.2).sum::<f64>();
    let r0 = (e2 / (2 * fixes0.len()) as f64).sqrt();
    assert!((r0 - 1.0).abs() < 0.05, "error σ {r0} with exponent 0");
    // the keys are checked, naming them
    for (extra, key) in [
        (
            "[gnss.reported_sigma]\nmedian_m = 0.0\nlog_spread = 0.5\ncorrelation_s = 20.0",
            "gnss.reported_sigma.median_m",
        ),
        (
            "[gnss.reported_sigma]\nmedian_m = 2.0\nlog_spread = 4.0\ncorrelation_s = 20.0",
            "gnss.reported_sigma.log_spread",
        ),
        (
            "[gnss.reported_sigma]\nmedian_m = 2.0\nlog_spread = 0.5\ncorrelation_s = 0.0",
            "gnss.reported_sigma.correlation_s",
        ),
        (
            "[gnss.reported_sigma]\nmedian_m = 2.0\nlog_spread = 0.5\ncorrelation_s = 1.0\n\
             error_exponent = -1.0",
            "gnss.reported_sigma.error_exponent",
        ),
        (
            "[gnss.reported_sigma]\nmedian_m = 2.0\nlog_spread = 0.5\ncorrelation_s = 1.0\n\
             spread = 1.0",
            "spread",
        ),
    ] {
        let text = DRIVE.replace(
            "[gnss.outliers]\nburst_probability = 0.05",
            &format!("{extra}\n[gnss.outliers]\nburst_probability = 0.05"),
        );
        let e = Scenario::from_toml_str(&text).unwrap_err().to_string();
        assert!(e.contains(key), "{key}: {e}");
    }
}

/// Per fix of a 4000 s run of the drive above with `gnss_extra` in `[gnss]`: (the fix's σ,
/// `det(C)^(1/4)` of its horizontal covariance C; the error x, y against the truth at its
/// header stamp, the instant it was taken (it is logged 0.2 s later); C along the truth's
/// heading, `hᵀCh`, and across it).
fn fixes_2d(gnss_extra: &str, seed: u64) -> Vec<(f64, [f64; 2], f64, f64)> {
    let mut sc = variant("instant", gnss_extra);
    sc.duration_s = Some(4000.0);
    let sim = simulate(&sc, seed);
    let truth = odometry(&sim.records, topics::TRUTH);
    let gps = odometry(&sim.records, topics::GPS);
    let mut out = Vec::new();
    for (t, o) in &gps {
        let Some(tr) = truth.get(t) else {
            continue;
        };
        let c = &o.pose.covariance;
        let q = &tr.pose.pose.orientation;
        let yaw = 2.0 * q.k.atan2(q.w);
        let (s, co) = yaw.sin_cos();
        let along = co * co * c[(0, 0)] + 2.0 * co * s * c[(0, 1)] + s * s * c[(1, 1)];
        let across = s * s * c[(0, 0)] - 2.0 * co * s * c[(0, 1)] + co * co * c[(1, 1)];
        let det = c[(0, 0)] * c[(1, 1)] - c[(0, 1)] * c[(1, 0)];
        out.push((
            det.sqrt().sqrt(),
            [
                o.pose.pose.position.x - tr.pose.pose.position.x,
                o.pose.pose.position.y - tr.pose.pose.position.y,
            ],
            along,
            across,
        ));
    }
    out
}

#[test]
fn issue32_reported_sigma_changes_in_spells_and_the_error_holds_between() {
    // a change after a fix without one with probability b = 0.2, after a change a = 0.6: a
    // two-state chain whose share of changes is b / (1 − a + b) = 1/3, P(change | change) =
    // 0.6, P(change | none) = 0.2. Between changes σ and the error stay exactly; ln σ is still
    // ln 2 + 0.5·u with u of unit variance (its steps only at the changes)
    let f = fixes_2d(
        "correlation_s = 5.0\n[gnss.reported_sigma]\nmedian_m = 2.0\nlog_spread = 0.5\n\
         correlation_s = 2.0\nchange_probability = 0.2\nchange_repeat_probability = 0.6",
        23,
    );
    assert!(f.len() > 3900, "{} fixes", f.len());
    let changed: Vec<bool> = f
        .windows(2)
        .map(|w| (w[1].0.ln() - w[0].0.ln()).abs() > 1e-12)
        .collect();
    let n = changed.len() as f64;
    let share = changed.iter().filter(|c| **c).count() as f64 / n;
    // n_eff of the chain's indicator: n(1 − λ)/(1 + λ), λ = a − b = 0.4: ≈ 1700, the share's
    // standard error √(⅓·⅔/1700) = 0.011
    assert!((share - 1.0 / 3.0).abs() < 0.04, "share of changes {share}");
    let after = |prev: bool| {
        let p: Vec<bool> = changed
            .windows(2)
            .filter(|w| w[0] == prev)
            .map(|w| w[1])
            .collect();
        p.iter().filter(|c| **c).count() as f64 / p.len() as f64
    };
    assert!(
        (after(true) - 0.6).abs() < 0.05,
        "after a change {}",
        after(true)
    );
    assert!(
        (after(false) - 0.2).abs() < 0.03,
        "after none {}",
        after(false)
    );
    // the error stays between changes (the truth's own rounding apart)
    for (k, c) in changed.iter().enumerate() {
        if !c {
            let (a, b) = (f[k].1, f[k + 1].1);
            assert!(
                (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9,
                "fix {k}: the error moved without a change"
            );
        }
    }
    let ls: Vec<f64> = f.iter().map(|x| x.0.ln()).collect();
    let (m, sd, _) = mean_sd_lag1(&ls);
    assert!((m - 2f64.ln()).abs() < 0.15, "mean ln σ {m}");
    assert!((sd / 0.5 - 1.0).abs() < 0.2, "spread of ln σ {sd}");
}

#[test]
fn issue32_reported_sigma_axes_turn_with_the_heading() {
    // ½ ln(σ_along / σ_across) = −0.3 on axes along the heading: the covariance along the
    // truth's heading is σ²·e^(−0.6), across it σ²·e^(0.6), σ their geometric mean; with a
    // spread of 0.2 the mean of ½ ln(along/across) stays −0.3
    let f = fixes_2d(
        "[gnss.reported_sigma]\nmedian_m = 2.0\nlog_spread = 0.5\ncorrelation_s = 20.0\n\
         log_anisotropy_mean = -0.3\naxes_along_track = true",
        29,
    );
    for (s, _, along, across) in &f {
        let s2 = s * s;
        assert!(
            (along / (s2 * (-0.6f64).exp()) - 1.0).abs() < 1e-6,
            "{along} {s}"
        );
        assert!(
            (across / (s2 * 0.6f64.exp()) - 1.0).abs() < 1e-6,
            "{across} {s}"
        );
    }
    let g = fixes_2d(
        "[gnss.reported_sigma]\nmedian_m = 2.0\nlog_spread = 0.5\ncorrelation_s = 20.0\n\
         log_anisotropy_mean = -0.3\nlog_anisotropy_spread = 0.2\naxes_along_track = true",
        29,
    );
    let a: Vec<f64> = g.iter().map(|x| 0.25 * (x.2 / x.3).ln()).collect();
    let (m, sd, _) = mean_sd_lag1(&a);
    // 20 s correlation at 1 Hz over 4000 fixes: n_eff ≈ 100, the mean's standard error 0.02
    assert!((m + 0.3).abs() < 0.07, "mean anisotropy {m}");
    assert!((sd / 0.2 - 1.0).abs() < 0.2, "its spread {sd}");
}
