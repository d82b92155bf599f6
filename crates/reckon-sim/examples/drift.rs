//! Dead-reckoning drift of the simple estimators on a scenario (sanity check of realism):
//! `cargo run --release -p reckon-sim --example drift -- [SCENARIO] [SEED]`.
use reckon_core::msg::{Message, topics};
use reckon_core::rotation::normalize_quat;
use reckon_sim::{load_scenario, simulate};
use reckon_vehicle::odometry::{OdometryMode, WheelOdometryConfig, odometry_from_joint_states};
use std::collections::BTreeMap;

fn yaw_of(q: &nalgebra::Quaternion<f64>) -> f64 {
    normalize_quat(q).map(|u| u.euler_angles().2).unwrap_or(0.0)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map(String::as_str).unwrap_or("thesis-route");
    let seed: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let sc = load_scenario(name).expect("scenario");
    let t0 = std::time::Instant::now();
    let sim = simulate(&sc, seed);
    eprintln!(
        "simulated {} records, {:.1} s, {:.1} m in {:?}",
        sim.records.len(),
        sim.summary.duration_s,
        sim.summary.distance_m,
        t0.elapsed()
    );
    let mut truth = BTreeMap::new();
    for r in &sim.records {
        if let Message::Odometry(o) = &r.msg
            && r.topic == topics::TRUTH
        {
            truth.insert(
                o.header.stamp_ns,
                (o.pose.pose.position.x, o.pose.pose.position.y),
            );
        }
    }
    let err_at = |est: &BTreeMap<i64, (f64, f64)>, t: f64| -> f64 {
        let tn = (t * 1e9) as i64;
        let (te, pe) = est
            .range(tn..)
            .next()
            .map(|(a, b)| (*a, *b))
            .unwrap_or((0, (0.0, 0.0)));
        let pt = truth
            .range(te..)
            .next()
            .map(|(_, b)| *b)
            .unwrap_or((0.0, 0.0));
        ((pe.0 - pt.0).powi(2) + (pe.1 - pt.1).powi(2)).sqrt()
    };
    let collect = |recs: &[reckon_core::Record]| -> BTreeMap<i64, (f64, f64)> {
        recs.iter()
            .filter_map(|r| match &r.msg {
                Message::Odometry(o) if r.topic == topics::WHEEL_ODOM => Some((
                    o.header.stamp_ns,
                    (o.pose.pose.position.x, o.pose.pose.position.y),
                )),
                _ => None,
            })
            .collect()
    };
    let wheel = collect(&sim.records);
    let mut cfg = WheelOdometryConfig {
        geometry: sc.geometry(),
        ..Default::default()
    };
    cfg.mode = OdometryMode::ExternalHeading;
    let wg = collect(&odometry_from_joint_states(&sim.records, &cfg).expect("odo"));
    cfg.mode = OdometryMode::Steering;
    let ws = collect(&odometry_from_joint_states(&sim.records, &cfg).expect("odo"));
    cfg.mode = OdometryMode::LeastSquares;
    let wl = collect(&odometry_from_joint_states(&sim.records, &cfg).expect("odo"));
    // IMU only: planar strapdown from the true initial state
    let mut imu_only = BTreeMap::new();
    let (mut x, mut y, mut vx, mut vy, mut psi) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut last: Option<i64> = None;
    let mut yaw_err_end = 0.0;
    for r in &sim.records {
        if let Message::Imu(m) = &r.msg {
            let t = m.header.stamp_ns;
            if let Some(l) = last {
                let dt = (t - l) as f64 * 1e-9;
                psi += m.angular_velocity.z * dt;
                let (s, c) = f64::sin_cos(psi);
                let (ax, ay) = (m.linear_acceleration.x, m.linear_acceleration.y);
                vx += (c * ax - s * ay) * dt;
                vy += (s * ax + c * ay) * dt;
                x += vx * dt;
                y += vy * dt;
            }
            last = Some(t);
            imu_only.insert(t, (x, y));
            yaw_err_end = yaw_of(&m.orientation);
        }
    }
    let _ = yaw_err_end;
    println!("{name} seed {seed}: drift (m) at 5 / 30 / 60 / end s");
    let end = sim.summary.duration_s - 0.1;
    for (label, est) in [
        ("wheel (differential)", &wheel),
        ("wheel steering", &ws),
        ("wheel least-squares", &wl),
        ("wheel + gyro heading", &wg),
        ("imu only", &imu_only),
    ] {
        println!(
            "{label:22} {:8.3} {:8.3} {:8.3} {:8.3}",
            err_at(est, 5.0),
            err_at(est, 30.0),
            err_at(est, 60.0),
            err_at(est, end)
        );
    }
}
