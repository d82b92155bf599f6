//! One regression test per DESIGN §7 pitfall, run on simulated recordings.

mod common;
use common::*;
use reckon_core::msg::{Message, topics};
use reckon_sim::{Scenario, simulate};
use reckon_vehicle::WHEEL_JOINTS;
use reckon_vehicle::odometry::{WheelOdometryConfig, odometry_from_joint_states};

fn wheel_angles(records: &[reckon_core::Record]) -> std::collections::BTreeMap<i64, [f64; 4]> {
    records
        .iter()
        .filter_map(|r| match &r.msg {
            Message::JointState(j) if j.name.len() == 4 => {
                assert_eq!(j.name, WHEEL_JOINTS.map(String::from).to_vec());
                Some((
                    j.header.stamp_ns,
                    [j.position[0], j.position[1], j.position[2], j.position[3]],
                ))
            }
            _ => None,
        })
        .collect()
}

#[test]
fn pitfall_1_heading_not_halved_and_arc_length_is_r_times_angle() {
    let sc = ideal("circle");
    let sim = simulate(&sc, 1);
    let truth = truth(&sim.records);
    let odo = odometry(&sim.records, topics::WHEEL_ODOM);
    // a quarter of the way: heading and distance agree with the truth
    let t = 20_000_000_000i64;
    let (o, tr) = (&odo[&t], &truth[&t]);
    let (yo, yt) = (yaw(o), yaw(tr));
    assert!(yt > 1.0, "truth turned {yt} rad");
    assert!((yo - yt).abs() < 2e-3, "odometry yaw {yo}, truth {yt}");
    // speed from the wheel angle increments equals the truth (not 2×)
    assert!((o.twist.twist.linear.x / tr.twist.twist.linear.x - 1.0).abs() < 0.01);
    // the IMU (AHRS) heading is the full heading too
    let imu_yaw = sim
        .records
        .iter()
        .find_map(|r| match &r.msg {
            Message::Imu(m) if m.header.stamp_ns == t => {
                Some(2.0 * m.orientation.k.atan2(m.orientation.w))
            }
            _ => None,
        })
        .expect("imu sample at t");
    assert!((imu_yaw - yt).abs() < 1e-6, "AHRS yaw {imu_yaw} vs {yt}");
}

#[test]
fn pitfall_2_straight_driving_has_no_infinite_turning_radius() {
    let sc = Scenario::builtin("straight").unwrap();
    let sim = simulate(&sc, 1);
    let odo = odometry(&sim.records, topics::WHEEL_ODOM);
    assert!(odo.len() > 3000);
    for o in odo.values() {
        let p = o.pose.pose.position;
        assert!(p.x.is_finite() && p.y.is_finite() && o.twist.twist.angular.z.is_finite());
        assert!(o.pose.covariance.iter().all(|c| c.is_finite()));
    }
    // ideal sensors: exactly straight, no lateral motion at all
    let sim = simulate(&ideal("straight"), 1);
    let last = odometry(&sim.records, topics::WHEEL_ODOM)
        .values()
        .last()
        .cloned()
        .unwrap();
    assert!(last.pose.pose.position.x > 85.0);
    assert_eq!(last.pose.pose.position.y, 0.0);
}

#[test]
fn pitfall_3_left_turn_increments_y_positively() {
    // steer +0.3 rad (left): after ~1/8 lap both truth and odometry have y > 0 and agree
    let sim = simulate(&ideal("circle"), 1);
    let truth = truth(&sim.records);
    let odo = odometry(&sim.records, topics::WHEEL_ODOM);
    let t = 8_000_000_000i64;
    let (yo, yt) = (odo[&t].pose.pose.position.y, truth[&t].pose.pose.position.y);
    assert!(yt > 1.0 && yo > 1.0, "truth y {yt}, odometry y {yo}");
    assert!((yo - yt).abs() < 0.01 * yt);
}

#[test]
fn pitfall_4_track_width_has_one_source() {
    // change the track in the scenario: physics and odometry both follow, and the ideal
    // odometry still matches the truth heading
    let mut sc = ideal("circle");
    sc.vehicle.track_m = 1.4;
    let sim = simulate(&sc, 1);
    let t = 20_000_000_000i64;
    let (o, tr) = (
        &odometry(&sim.records, topics::WHEEL_ODOM)[&t],
        &truth(&sim.records)[&t],
    );
    assert!((yaw(o) - yaw(tr)).abs() < 2e-3);
    // recomputing with a different configured track scales the yaw rate by W_true/W_conf
    let cfg = WheelOdometryConfig {
        geometry: reckon_vehicle::AckermannGeometry {
            track_m: 2.8,
            ..sc.geometry()
        },
        ..Default::default()
    };
    let re = odometry_from_joint_states(&sim.records, &cfg).unwrap();
    let r = re.iter().find(|r| r.log_time_ns == t).unwrap();
    let Message::Odometry(ro) = &r.msg else {
        panic!()
    };
    let ratio = ro.twist.twist.angular.z / o.twist.twist.angular.z;
    assert!((ratio - 1.4 / 2.8).abs() < 1e-9, "{ratio}");
}

#[test]
fn pitfall_5_left_and_right_wheels_of_the_same_axle() {
    // in a turn the rear pair gives the yaw rate; a front-left/rear-right pair does not
    let sc = ideal("circle");
    let sim = simulate(&sc, 1);
    let truth = truth(&sim.records);
    let r = sc.vehicle.wheel_radius_m;
    let w = sc.vehicle.track_m;
    let angles = wheel_angles(&sim.records);
    let (t1, t2) = (10_000_000_000i64, 20_000_000_000i64);
    let dpsi = yaw(&truth[&t2]) - yaw(&truth[&t1]);
    let d = |i: usize| angles[&t2][i] - angles[&t1][i];
    let rear = r * (d(3) - d(2)) / w;
    let mixed = r * (d(3) - d(0)) / w;
    assert!(
        (rear / dpsi - 1.0).abs() < 2e-3,
        "rear pair {rear} vs {dpsi}"
    );
    assert!(
        (mixed / dpsi - 1.0).abs() > 0.2,
        "mixed pair {mixed} vs {dpsi}"
    );
}

#[test]
fn pitfall_6_twist_is_in_the_child_frame() {
    let sim = simulate(&ideal("circle"), 1);
    let truth = truth(&sim.records);
    let odo = odometry(&sim.records, topics::WHEEL_ODOM);
    let t = 20_000_000_000i64; // heading past 150°: world-frame v_x < 0
    for o in [&odo[&t], &truth[&t]] {
        assert_eq!(o.header.frame_id, "odom");
        assert_eq!(o.child_frame_id, "base_link");
        assert!(
            (o.twist.twist.linear.x - 1.5).abs() < 0.02,
            "{}",
            o.twist.twist.linear.x
        );
        assert!(o.twist.twist.linear.y.abs() < 1e-6);
    }
    assert!(yaw(&truth[&t]).cos() < -0.5);
}

#[test]
fn pitfall_7_covariances_follow_the_noise_model() {
    // straight, slip noise on: the reported v_x variance matches the empirical one
    let mut sc = ideal("straight");
    sc.encoders.slip_noise_m = 5e-4;
    let sim = simulate(&sc, 5);
    let truth = truth(&sim.records);
    let odo = odometry(&sim.records, topics::WHEEL_ODOM);
    let (mut sum2, mut rep, mut n) = (0.0, 0.0, 0.0);
    for (t, o) in odo.range(10_000_000_000..60_000_000_000) {
        let v_true = truth
            .range(t..)
            .next()
            .map(|(_, tr)| tr.twist.twist.linear.x)
            .unwrap();
        sum2 += (o.twist.twist.linear.x - v_true).powi(2);
        rep += o.twist.covariance[(0, 0)];
        n += 1.0;
    }
    let ratio = (sum2 / n) / (rep / n);
    assert!(
        (0.75..1.33).contains(&ratio),
        "empirical/reported variance = {ratio}"
    );
    // and the covariance is not a constant: at rest it is the quantisation term only
    let rest = odo
        .range(..2_000_000_000)
        .next_back()
        .unwrap()
        .1
        .twist
        .covariance[(0, 0)];
    assert!(rest < 0.01 * rep / n, "rest {rest} vs moving {}", rep / n);
}

#[test]
fn pitfall_8_cmd_vel_angular_z_is_a_yaw_rate() {
    let sc = ideal("circle");
    let sim = simulate(&sc, 1);
    let cmd = sim
        .records
        .iter()
        .filter_map(|r| match &r.msg {
            Message::Twist(t) if r.topic == topics::CMD_VEL && t.linear.x > 1.0 => Some(t.clone()),
            _ => None,
        })
        .nth(10)
        .unwrap();
    let expect = 1.5 * 0.3f64.tan() / sc.vehicle.wheelbase_m;
    assert!((cmd.angular.z - expect).abs() < 1e-12 && (cmd.angular.z - 0.3).abs() > 0.1);
    // a yaw-rate command is converted with δ = atan(L·ω/v): the truth turns at ω
    let sc = Scenario::from_toml_str(
        "[route]\ncommands = [{ t = 0.0, speed_mps = 1.5, yaw_rate_rps = 0.1 }]\nend_s = 20.0\n[vehicle]\nslip = false\n",
    )
    .unwrap();
    let sim = simulate(&sc, 1);
    let tr = truth(&sim.records);
    let wz = tr.values().last().unwrap().twist.twist.angular.z;
    assert!((wz - 0.1).abs() < 1e-6, "yaw rate {wz}");
}
