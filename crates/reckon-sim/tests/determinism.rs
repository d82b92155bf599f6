//! Same seed → identical records; different seed → different noise.

use reckon_core::msg::Message;
use reckon_sim::{Scenario, simulate};

#[test]
fn same_seed_same_records_different_seed_different_noise() {
    let mut sc = Scenario::builtin("thesis-route").unwrap();
    sc.duration_s = Some(20.0);
    let a = simulate(&sc, 7);
    let b = simulate(&sc, 7);
    assert_eq!(a.records, b.records);
    let c = simulate(&sc, 8);
    assert_eq!(a.records.len(), c.records.len());
    let imu = |s: &reckon_sim::Simulation| -> Vec<f64> {
        s.records
            .iter()
            .filter_map(|r| match &r.msg {
                Message::Imu(m) => Some(m.angular_velocity.z),
                _ => None,
            })
            .collect()
    };
    let (ia, ic) = (imu(&a), imu(&c));
    let differing = ia.iter().zip(&ic).filter(|(x, y)| x != y).count();
    assert!(
        differing > ia.len() * 9 / 10,
        "{differing} of {} differ",
        ia.len()
    );
    // time-ordered, stamps from 0
    assert_eq!(a.records[0].log_time_ns, 0);
    assert!(
        a.records
            .windows(2)
            .all(|w| w[0].log_time_ns <= w[1].log_time_ns)
    );
}

#[test]
fn every_topic_of_design_section_5_is_present() {
    let mut sc = Scenario::builtin("quay-outage").unwrap();
    sc.duration_s = Some(50.0);
    let s = simulate(&sc, 1);
    for t in [
        "/simulation/cmd_vel",
        "/joint_states",
        "/odometry/wheel",
        "/imu",
        "/odometry/gps",
        "/simulation/p3d",
        "/tf_static",
    ] {
        assert!(s.records.iter().any(|r| r.topic == t), "{t} missing");
    }
    // rates: 60 Hz truth and 100 Hz IMU over 50 s (both ends inclusive)
    let count = |t: &str| s.records.iter().filter(|r| r.topic == t).count();
    assert_eq!(count("/simulation/p3d"), 3001);
    assert_eq!(count("/imu"), 5001);
    // GNSS at 5 Hz until the outage at 40 s (0, 0.2, …, 39.8 s), none inside it
    assert_eq!(count("/odometry/gps"), 200);
    assert_eq!(count("/tf_static"), 1);
}
