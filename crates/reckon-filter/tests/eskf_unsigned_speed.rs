//! The ESKF preset on a speed without a sign (a vehicle bus's |v|) with GNSS: after a stop the
//! direction is tested against the fixes, so a reversal that the bus reads as forward is
//! driven backwards ([`reckon_filter::eskf::direction`]).

use nalgebra::Vector3;
use reckon_core::msg::{Header, Imu, Message, Odometry, Record};
use reckon_filter::eskf::{EskfConfig, ImuProfile, node};

fn imu(t: f64) -> Record {
    let m = Imu {
        header: Header {
            stamp_ns: reckon_core::time::s_to_ns(t),
            frame_id: "base_link".into(),
        },
        linear_acceleration: Vector3::new(0.0, 0.0, 9.80665),
        ..Imu::default()
    };
    Record {
        topic: "/imu".into(),
        log_time_ns: m.header.stamp_ns,
        msg: Message::Imu(m),
    }
}

fn odometry(t: f64) -> Odometry {
    let mut o = Odometry::default();
    o.header.stamp_ns = reckon_core::time::s_to_ns(t);
    o.header.frame_id = "odom".into();
    o.child_frame_id = "base_link".into();
    o
}

fn record(topic: &str, o: Odometry) -> Record {
    Record {
        topic: topic.into(),
        log_time_ns: o.header.stamp_ns,
        msg: Message::Odometry(Box::new(o)),
    }
}

/// The bus reading |v| = `speed` (variance 0.01), yaw rate not measured.
fn bus(t: f64, speed: f64) -> Record {
    let mut o = odometry(t);
    o.twist.twist.linear.x = speed;
    o.twist.covariance[(0, 0)] = 0.01;
    o.twist.covariance[(5, 5)] = 1000.0;
    record("/odometry/wheel", o)
}

/// A GNSS position (east = x of the drive) with σ 1 m.
fn fix(t: f64, x: f64) -> Record {
    let mut o = odometry(t);
    o.header.frame_id = "map".into();
    o.pose.pose.position = Vector3::new(x, 0.0, 0.0);
    for i in 0..3 {
        o.pose.covariance[(i, i)] = 1.0;
    }
    record("/odometry/gps", o)
}

/// At rest until 2 s, forward along x with the bus reading 2 m/s at 3…22 s, stopped (0) at
/// 23…25 s, then reversing with the bus reading +1 m/s at 26…35 s, stopped from 36 s. The
/// signed speed is linear between readings, so the car is at 1 + 38 + 1 = 40 m at 23 s and
/// 40 − (0.5 + 9 + 0.5) = 30 m from 36 s. Taken as forward the reversal would end at 50 m.
/// Noise-free fixes at whole seconds, stated σ 1 m: at 27 s (1.5 m reversed, the mirror 3 m
/// away: NIS 9/(1 + P) > 6) the mirrored direction becomes the likelier and the motion since
/// 25 s is mirrored; at 28 s it is decisive (NIS of the mirror 25/(1 + P) > 13.8).
#[test]
fn issue30_a_reversal_on_an_unsigned_speed_is_found_against_the_fixes() {
    let signed = |k: i64| match k {
        3..=22 => 2.0,
        26..=35 => -1.0,
        _ => 0.0,
    };
    let mut x = vec![0.0f64];
    for k in 1..=40 {
        let last = *x.last().unwrap();
        x.push(last + 0.5 * (signed(k - 1) + signed(k)));
    }
    assert_eq!((x[23], x[36], x[40]), (40.0, 30.0, 30.0));
    let mut recs: Vec<Record> = (0..=4000).map(|k| imu(k as f64 * 0.01 + 0.005)).collect();
    for k in 0..=40 {
        let t = k as f64;
        recs.push(bus(t, signed(k).abs()));
        recs.push(fix(
            t + 0.5,
            0.5 * (x[k as usize] + x[(k as usize + 1).min(40)]),
        ));
    }
    recs.sort_by_key(|r| r.log_time_ns);
    let cfg = EskfConfig::for_sensor_set("wheel+gyro+gnss", ImuProfile::Industrial).expect("set");
    let out = node::run(&cfg, &recs).expect("runs");
    let d = out.summary.gnss.direction;
    assert!(d.unsigned, "{d:?}");
    assert_eq!(d.reverse, 1, "{d:?}");
    let last = out.estimates.last().expect("estimates");
    let at = |e: &node::EskfEstimate| e.state.fixed_rows::<2>(0).into_owned();
    let end = at(last);
    // the odom frame is the drive's own (the alignment's heading is solved from the fixes)
    let along = end.norm();
    assert!(
        (along - 30.0).abs() < 0.5,
        "ended {along} m from the start (forward: 50)"
    );
    // and the same run on a bus known to be signed drives the reversal forward
    let mut signed_cfg = cfg.clone();
    signed_cfg.sensors.speed_sign = reckon_filter::eskf::config::SpeedSign::Signed;
    let out = node::run(&signed_cfg, &recs).expect("runs");
    assert_eq!(out.summary.gnss.direction.reverse, 0);
    let along_signed = at(out.estimates.last().unwrap()).norm();
    assert!(along_signed > 35.0, "ended {along_signed} m from the start");
}
