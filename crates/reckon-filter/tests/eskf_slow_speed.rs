//! The ESKF preset on a slow vehicle-bus speed (1 Hz, twist only), on closed-form drives:
//! each interval between speed messages is driven with the trapezoid of its two speeds, and
//! the zero-rate updates of a stop wait a hold-off sized to the speed's period (the bus reads
//! 0 while the car still creeps).

use nalgebra::Vector3;
use reckon_core::msg::{Header, Imu, Message, Odometry, Record};
use reckon_filter::eskf::{EskfConfig, ImuProfile, node};

fn imu(t: f64, wz: f64) -> Record {
    let m = Imu {
        header: Header {
            stamp_ns: reckon_core::time::s_to_ns(t),
            frame_id: "base_link".into(),
        },
        angular_velocity: Vector3::new(0.0, 0.0, wz),
        linear_acceleration: Vector3::new(0.0, 0.0, 9.80665),
        ..Imu::default()
    };
    Record {
        topic: "/imu".into(),
        log_time_ns: m.header.stamp_ns,
        msg: Message::Imu(m),
    }
}

/// A speed-only bus message: `twist.linear.x = v` (variance 0.04), yaw rate not measured.
fn speed(t: f64, v: f64) -> Record {
    let mut o = Odometry::default();
    o.header.stamp_ns = reckon_core::time::s_to_ns(t);
    o.header.frame_id = "odom".into();
    o.child_frame_id = "base_link".into();
    o.twist.twist.linear.x = v;
    o.twist.covariance[(0, 0)] = 0.04;
    o.twist.covariance[(5, 5)] = 1000.0;
    Record {
        topic: "/odometry/wheel".into(),
        log_time_ns: o.header.stamp_ns,
        msg: Message::Odometry(Box::new(o)),
    }
}

fn run(mut recs: Vec<Record>) -> node::EskfRun {
    recs.sort_by_key(|r| r.log_time_ns);
    let cfg = EskfConfig::for_sensor_set("wheel+gyro", ImuProfile::Industrial).expect("set");
    node::run(&cfg, &recs).expect("runs")
}

/// At rest until 1 s, then a constant acceleration of 1 m/s² along x, the bus reading
/// `v(t) = t − 1` at whole seconds, the IMU (no rotation) at 100 Hz half a sample off them.
/// By t = 11.005 s the car has driven ½·10.005² = 50.05 m. The trapezoid of each interval's
/// two readings is exact for a speed linear between messages; the IMU step that straddles a
/// message (5 ms of it before the message) is driven at the new speed, 1 m/s × 0.005 s = 5 mm
/// too far at each of the 10 messages: 50.10 m. Held until the next message it would be
/// Σ_{k=1}^{9} k + 10·0.005 = 45.05 m (half a second behind).
#[test]
fn issue30_a_1hz_speed_is_driven_with_the_trapezoid_of_its_readings() {
    let mut recs: Vec<Record> = (0..=1100)
        .map(|k| imu(k as f64 * 0.01 + 0.005, 0.0))
        .collect();
    recs.extend((0..=11).map(|k| speed(k as f64, (k as f64 - 1.0).max(0.0))));
    let out = run(recs);
    let last = out
        .estimates
        .iter()
        .rfind(|e| e.stamp_ns <= reckon_core::time::s_to_ns(11.0051))
        .expect("an estimate");
    let x = last.state[0];
    assert!((x - 50.10).abs() < 0.002, "x = {x} m (held: 45.05)");
    assert!(last.state[1].abs() < 1e-6, "y = {}", last.state[1]);
}

/// Moving at 5 m/s until 20 s (the bus reads 5 at 0…20 s), then the bus reads 0 from 21 s to
/// 40 s and 5 again from 41 s: the filter stands from 21 s until the reading at 41 s. The
/// gyro reads its bias b = 1e-3 rad/s plus a creep turn of 5e-3 rad/s (below the standstill
/// veto, 8 per-sample σ = 9.6e-3 rad/s) in the first and the last 1.4 s of that standstill:
/// the car creeps in and out while the bus already (still) reads 0. The hold-off (1.5
/// periods = 1.5 s at each end) keeps both creeps out of the zero-rate updates, so the bias
/// learnt is b; taking every sample of the stop it would be b + 5e-3·2.8/20 = b + 7e-4.
#[test]
fn issue30_zero_rate_updates_wait_a_hold_off_where_a_slow_speed_reads_zero() {
    let b = 1e-3;
    let creep = |t: f64| (21.0..22.4).contains(&t) || (39.6..41.0).contains(&t);
    let mut recs: Vec<Record> = (0..=4500)
        .map(|k| {
            let t = k as f64 * 0.01 + 0.005;
            imu(t, b + if creep(t) { 5e-3 } else { 0.0 })
        })
        .collect();
    recs.extend((0..=45).map(|k| {
        let t = k as f64;
        speed(t, if (21.0..=40.0).contains(&t) { 0.0 } else { 5.0 })
    }));
    let out = run(recs);
    let after = out
        .estimates
        .iter()
        .rfind(|e| e.stamp_ns <= reckon_core::time::s_to_ns(41.5))
        .expect("an estimate");
    let bias = after.calibration.gyro_bias_z;
    assert!((bias - b).abs() < 5e-5, "bias {bias} rad/s, true {b}");
}

/// 30 s at rest, then 10 s straight at 5 m/s (the bus at 5 Hz): the gyro reads a bias of
/// 2e-3 rad/s throughout and nothing else. Told the IMU is tactical (noise 1.2e-5 rad/s/√Hz:
/// 8 per-sample σ at 100 Hz = 9.6e-4 rad/s, below the bias), the standstill test takes the
/// bias for a turn at every sample and the heading integrates 2e-3 × 30 = 60 mrad over the
/// rest. The rest calibration then measures the bias as the rest's mean (2e-3), so the rate
/// less the bias turned nothing: the heading goes back to 0 and the drive stays on the x axis
/// (60 mrad over 50 m would be 3 m off it).
#[test]
fn issue30_a_bias_the_noise_model_takes_for_a_turn_turns_nothing_over_the_initial_rest() {
    let b = 2e-3;
    let mut recs: Vec<Record> = (0..=4000).map(|k| imu(k as f64 * 0.01, b)).collect();
    recs.extend((0..=200).map(|k| {
        let t = k as f64 * 0.2;
        speed(t, if t < 30.0 { 0.0 } else { 5.0 })
    }));
    recs.sort_by_key(|r| r.log_time_ns);
    let cfg = EskfConfig::for_sensor_set("wheel+gyro", ImuProfile::Tactical).expect("set");
    let out = node::run(&cfg, &recs).expect("runs");
    let last = out.estimates.last().expect("an estimate");
    let (x, y, yaw) = (last.state[0], last.state[1], last.state[5]);
    assert!(
        yaw.abs() < 1e-3,
        "yaw = {yaw} rad (integrated over the rest: 0.06)"
    );
    assert!(y.abs() < 0.05, "y = {y} m at x = {x} m");
    assert!((x - 50.0).abs() < 1.5, "x = {x} m");
}

/// A vehicle bus with a measured yaw rate (variance 1e-4) that reads ±0.01 rad/s, its
/// quantisation step, in turn while the car stands 20 s, then 5 s at 5 m/s; the gyro reads
/// its bias 2e-3 rad/s. An Ackermann car at speed 0 does not turn, so the rest is a rest
/// whatever the yaw rate reads: the rest calibration takes its 2000 samples (the yaw rate
/// had to read below 1e-3 rad/s before, and no rest was found).
#[test]
fn issue30_a_bus_yaw_rate_s_steps_at_a_stop_do_not_end_the_rest() {
    let b = 2e-3;
    let mut recs: Vec<Record> = (0..2500).map(|k| imu(k as f64 * 0.01, b)).collect();
    recs.extend((0..=125).map(|k| {
        let t = k as f64 * 0.2;
        let mut r = speed(t, if t < 20.0 { 0.0 } else { 5.0 });
        if let Message::Odometry(o) = &mut r.msg {
            o.twist.twist.angular.z = if k % 2 == 0 { 0.01 } else { -0.01 };
            o.twist.covariance[(5, 5)] = 1e-4;
        }
        r
    }));
    recs.sort_by_key(|r| r.log_time_ns);
    let cfg = EskfConfig::for_sensor_set("wheel+gyro", ImuProfile::Industrial).expect("set");
    let out = node::run(&cfg, &recs).expect("runs");
    let rest = out.summary.rest.expect("a rest");
    assert!(rest.duration_s > 19.0, "{rest:?}");
    assert!((rest.gyro_bias[2] - b).abs() < 1e-9, "{rest:?}");
}
