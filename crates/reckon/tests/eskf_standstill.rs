//! Issue 12: the ESKF on what a real car recording has — forward speed from the vehicle bus
//! and a z gyro at 5 Hz, no joint states, twist covariances all zero. Standstill must never
//! move the position (the issue's real drive jumped 20–70 m within single 0.2 s steps at its
//! standstills).
//!
//! Independent truth: the simulator's `/simulation/p3d` (its path length and the times it is
//! at rest).

use nalgebra::{Matrix3, Vector2, Vector3};
use reckon_core::msg::{Imu, Message, Odometry, Record, topics};
use reckon_core::time::ns_to_s;
use reckon_filter::eskf::{self, EskfConfig};
use reckon_sim::Scenario;

/// A 5 Hz city-like drive: rest, 8–12 m/s with turns, two 20 s standstills, rest at the end.
/// A cheap gyro (turn-on bias 0.5°/s), while the ESKF's noise model assumes the industrial
/// profile, as a user who knows nothing about the bus's gyro would.
fn city_drive() -> Scenario {
    let text = r#"
name = "city-standstills"
seed = 7
[imu]
profile = "cheap"
[route]
commands = [
  { t = 0.0,   speed_mps = 0.0,  steer_rad = 0.0 },
  { t = 8.0,   speed_mps = 10.0, steer_rad = 0.0 },
  { t = 30.0,  speed_mps = 8.0,  steer_rad = 0.12 },
  { t = 42.0,  speed_mps = 12.0, steer_rad = 0.0 },
  { t = 60.0,  speed_mps = 8.0,  steer_rad = -0.1 },
  { t = 75.0,  speed_mps = 0.0,  steer_rad = 0.0 },
  { t = 100.0, speed_mps = 10.0, steer_rad = 0.0 },
  { t = 120.0, speed_mps = 8.0,  steer_rad = 0.15 },
  { t = 132.0, speed_mps = 10.0, steer_rad = 0.0 },
  { t = 150.0, speed_mps = 0.0,  steer_rad = 0.0 },
  { t = 175.0, speed_mps = 9.0,  steer_rad = -0.12 },
  { t = 190.0, speed_mps = 11.0, steer_rad = 0.0 },
  { t = 210.0, speed_mps = 0.0,  steer_rad = 0.0 },
]
end_s = 225.0
"#;
    Scenario::from_toml_str(text).expect("valid scenario")
}

/// What the bus gives: every 20th IMU sample (100 → 5 Hz) with only `angular_velocity.z`,
/// every 10th wheel odometry (50 → 5 Hz) with only the twist `vx`; every covariance zero.
fn bus_records(recs: &[Record]) -> Vec<Record> {
    let (mut n_imu, mut n_odom) = (0usize, 0usize);
    let mut out = Vec::new();
    for r in recs {
        match (&r.msg, r.topic.as_str()) {
            (Message::Imu(m), topics::IMU) => {
                n_imu += 1;
                if n_imu % 20 == 1 {
                    let mut imu = Imu {
                        header: m.header.clone(),
                        ..Default::default()
                    };
                    imu.angular_velocity = Vector3::new(0.0, 0.0, m.angular_velocity.z);
                    imu.orientation_covariance = Matrix3::zeros();
                    imu.orientation_covariance[(0, 0)] = -1.0;
                    imu.angular_velocity_covariance = Matrix3::zeros();
                    imu.linear_acceleration_covariance = Matrix3::zeros();
                    out.push(Record {
                        topic: "/imu".into(),
                        log_time_ns: r.log_time_ns,
                        msg: Message::Imu(imu),
                    });
                }
            }
            (Message::Odometry(o), topics::WHEEL_ODOM) => {
                n_odom += 1;
                if n_odom % 10 == 1 {
                    let mut od = Odometry {
                        header: o.header.clone(),
                        child_frame_id: o.child_frame_id.clone(),
                        ..Default::default()
                    };
                    od.twist.twist.linear.x = o.twist.twist.linear.x;
                    out.push(Record {
                        topic: "/odometry/wheel".into(),
                        log_time_ns: r.log_time_ns,
                        msg: Message::Odometry(Box::new(od)),
                    });
                }
            }
            (Message::Odometry(_), topics::TRUTH) => out.push(r.clone()),
            _ => {}
        }
    }
    out
}

fn path_length(xy: &[Vector2<f64>]) -> f64 {
    xy.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

const CONFIG: &str = r#"
[eskf]
vehicle = "ackermann"
[eskf.sensors]
wheel = "odometry"
wheel_yaw_rate = false   # the bus gives no wheel yaw rate (the twist's angular z is 0)
gyro = true
gnss = false
"#;

#[test]
fn issue12_standstill_jump() {
    let sim = reckon_sim::simulate(&city_drive(), 7);
    let recs = bus_records(&sim.records);
    let truth: Vec<(f64, Vector2<f64>, f64)> = recs
        .iter()
        .filter_map(|r| match (&r.msg, r.topic.as_str()) {
            (Message::Odometry(o), topics::TRUTH) => Some((
                ns_to_s(r.stamp_ns()),
                Vector2::new(o.pose.pose.position.x, o.pose.pose.position.y),
                o.twist.twist.linear.x,
            )),
            _ => None,
        })
        .collect();
    let truth_len = path_length(&truth.iter().map(|t| t.1).collect::<Vec<_>>());
    assert!(truth_len > 500.0, "truth path {truth_len} m");
    let at_rest = |t: f64| {
        // at rest in the truth for ±0.5 s around t
        truth
            .iter()
            .filter(|s| (s.0 - t).abs() <= 0.5)
            .all(|s| s.2.abs() < 1e-3)
    };

    let cfg = EskfConfig::from_toml_str(CONFIG).expect("valid config");
    let run = eskf::run(&cfg, &recs).expect("runs");
    let est: Vec<(f64, Vector2<f64>)> = run
        .estimates
        .iter()
        .map(|e| (ns_to_s(e.stamp_ns), e.xy()))
        .collect();
    assert!(est.len() > 1000, "{} estimates", est.len());
    let mut worst = 0.0f64;
    let mut rest_steps = 0;
    for w in est.windows(2) {
        if at_rest(w[0].0) && at_rest(w[1].0) {
            rest_steps += 1;
            worst = worst.max((w[1].1 - w[0].1).norm());
        }
    }
    assert!(rest_steps > 200, "{rest_steps} steps at rest");
    assert!(
        worst <= 0.5,
        "a step of {worst} m between estimates at rest"
    );
    let est_len = path_length(&est.iter().map(|e| e.1).collect::<Vec<_>>());
    let rel = (est_len - truth_len).abs() / truth_len;
    eprintln!(
        "truth {truth_len:.1} m, ESKF {est_len:.1} m ({:.2} %), largest step at rest {worst:.4} m, slip events {}",
        100.0 * rel,
        run.summary.slip.events
    );
    assert!(rel <= 0.02, "path {est_len} m vs truth {truth_len} m");
}
