//! Helpers shared by the reckon-sim integration tests.
#![allow(dead_code)]

use reckon_core::Record;
use reckon_core::msg::{Message, Odometry, topics};
use reckon_sim::Scenario;
use std::collections::BTreeMap;

/// A built-in scenario with ideal sensors and a vehicle that does not slip.
pub fn ideal(name: &str) -> Scenario {
    let mut s = Scenario::builtin(name).expect("built-in scenario");
    s.imu.profile = "ideal".into();
    s.encoders.slip_noise_m = 0.0;
    s.vehicle.slip = false;
    s.vehicle.wheel_radius_error = [0.0; 4];
    s.steering.noise_rad = 0.0;
    s.steering.offset_rad = 0.0;
    s.steering.gain_error = 0.0;
    s.steering.backlash_rad = 0.0;
    s
}

/// Odometry messages of one topic by stamp.
pub fn odometry(records: &[Record], topic: &str) -> BTreeMap<i64, Odometry> {
    records
        .iter()
        .filter(|r| r.topic == topic)
        .filter_map(|r| match &r.msg {
            Message::Odometry(o) => Some((o.header.stamp_ns, (**o).clone())),
            _ => None,
        })
        .collect()
}

pub fn truth(records: &[Record]) -> BTreeMap<i64, Odometry> {
    odometry(records, topics::TRUTH)
}

pub fn yaw(o: &Odometry) -> f64 {
    let q = o.pose.pose.orientation;
    2.0 * q.k.atan2(q.w)
}

pub fn dist(a: &Odometry, b: &Odometry) -> f64 {
    let d = a.pose.pose.position - b.pose.pose.position;
    (d.x * d.x + d.y * d.y).sqrt()
}
