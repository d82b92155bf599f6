//! Issue 14: the ESKF with wheels + IMU on `thesis-route` is consistent (2-dof position
//! ANEES between 1 and 4) and does not drift more than before. Two causes had made it
//! over-confident (ANEES 67–83 on 20 seeds): the simulator's accelerometer did not read the
//! blended kinematic/dynamic lateral motion between 0.5 and 1.5 m/s (the
//! `reckon-vehicle` test `issue14_accelerometer_follows_the_blended_turn`), and a
//! zero-velocity update while the vehicle was already accelerating but the encoders had not
//! counted their first tick yet, which biased the accelerometer bias at every departure.

mod common;

use std::process::Command;

use reckon_core::time::ns_to_s;
use reckon_filter::eskf::{self, EskfConfig, ImuProfile};
use reckon_sim::Scenario;

fn reckon() -> Command {
    Command::new(env!("CARGO_BIN_EXE_reckon"))
}

#[test]
fn issue14_eskf_wheel_imu_anees_in_band() {
    // 6 of the 20 seeds of the issue's study (the 20-seed numbers are in the README).
    let out = reckon()
        .args([
            "study",
            "--scenario",
            "thesis-route",
            "--seeds",
            "6",
            "--seed",
            "1000",
            "--filters",
            "eskf",
            "--sensors",
            "wheel+imu",
            "--json",
        ])
        .output()
        .expect("runs");
    let v: serde_json::Value = common::success_json(&out);
    let row = &v["rows"][0];
    let anees = row["anees"].as_f64().expect("anees");
    assert!((1.0..=4.0).contains(&anees), "ANEES {anees}: {row}");
    let mean = |t: &str| row["drift_m"][t]["mean"].as_f64().expect("drift");
    // before: 0.27 / 2.11 m mean at 30 / 60 s (20 seeds)
    assert!(mean("30") < 0.4 && mean("60") < 1.0, "{row}");
}

#[test]
fn issue14_departure_leaves_the_accelerometer_bias_alone() {
    // Seed 9 of the study (splitmix64(1009)), ideal IMU: the accelerometer has no bias, so
    // after the start (rest 0–3 s, then 0.8 m/s² to 1.5 m/s) the estimate must stay near
    // zero. A zero-velocity update during the first ~50 ms of motion, before the first
    // encoder tick, had put 0.03 m/s² into it and the velocity 10 % low.
    let mut sc = Scenario::builtin("thesis-route").expect("built-in");
    sc.imu.profile = "ideal".into();
    let sim = reckon_sim::simulate(&sc, 10_556_195_989_753_963_914);
    let cfg = EskfConfig::for_sensor_set("wheel+imu", ImuProfile::Industrial).expect("set");
    let run = eskf::run(&cfg, &sim.records).expect("valid config");
    let at = run
        .estimates
        .iter()
        .find(|e| ns_to_s(e.stamp_ns) >= 10.0)
        .expect("an estimate at 10 s");
    let b = at.calibration.accel_bias;
    assert!(b[0].abs() < 0.005, "accelerometer bias x {b:?} m/s²");
    let scale = at.calibration.wheel_radius_scale;
    assert!((scale - 1.0).abs() < 0.01, "wheel-radius scale {scale}");
}
