//! Physical effects visible in the recordings, checked against closed forms.

mod common;
use common::*;
use reckon_core::msg::topics;
use reckon_sim::{Scenario, simulate};
use reckon_vehicle::dynamics::{VehicleModel, VehicleParams};

fn final_distances(sc: &Scenario) -> (f64, f64) {
    let sim = simulate(sc, 2);
    let tr = truth(&sim.records);
    let odo = odometry(&sim.records, topics::WHEEL_ODOM);
    let (t, o) = odo.iter().next_back().unwrap();
    let truth_at = tr.range(..=t).next_back().unwrap().1;
    (o.pose.pose.position.x, truth_at.pose.pose.position.x)
}

#[test]
fn payload_shrinks_rolling_radius_and_odometry_overreads_by_r_nom_over_r_e() {
    let mut sc = ideal("straight");
    sc.vehicle.payload_kg = 6000.0;
    let (odo, truth) = final_distances(&sc);
    let p: VehicleParams = sc.vehicle_params();
    let radii = VehicleModel::new(p.clone()).effective_radii(p.axle_loads(0.0));
    let expect =
        0.5 * (p.geometry.wheel_radius_m / radii[2] + p.geometry.wheel_radius_m / radii[3]);
    eprintln!(
        "payload 6 t: odometry/truth = {:.5}, r_nom/r_e = {expect:.5}",
        odo / truth
    );
    assert!(
        expect > 1.015,
        "pneumatic tyres under 6 t should lose > 1.5 % radius: {expect}"
    );
    assert!(
        (odo / truth - expect).abs() < 2e-4,
        "odometry/truth {} vs r_nom/r_e {expect}",
        odo / truth
    );
    // solid tyres lose much less
    sc.vehicle.tyre = reckon_vehicle::dynamics::TyreKind::Solid;
    let (odo_s, truth_s) = final_distances(&sc);
    assert!(odo_s / truth_s - 1.0 < 0.4 * (expect - 1.0));
}

#[test]
fn rear_steered_vehicle_odometry_is_exact_without_slip() {
    let mut sc = ideal("circle");
    sc.vehicle.steer_axle = reckon_vehicle::geometry::SteerAxle::Rear;
    sc.vehicle.cog_x_m = Some(-1.2);
    sc.route
        .commands
        .as_mut()
        .unwrap()
        .iter_mut()
        .for_each(|c| c.steer_rad = c.steer_rad.map(|s| -s));
    sc.validate().unwrap();
    let sim = simulate(&sc, 1);
    let tr = truth(&sim.records);
    let odo = odometry(&sim.records, topics::WHEEL_ODOM);
    let t = 40_000_000_000i64;
    // negative rear steer turns left
    assert!(tr[&t].twist.twist.angular.z > 0.1);
    assert!(
        dist(&odo[&t], &tr[&t]) < 1e-3 * 60.0,
        "{}",
        dist(&odo[&t], &tr[&t])
    );
    // base_link (front axle) of a rear-steered vehicle has no lateral velocity
    assert!(tr[&t].twist.twist.linear.y.abs() < 1e-9);
}

#[test]
fn low_friction_patch_makes_the_drive_wheels_slip() {
    // accelerating and braking on μ = 0.2: the rear-axle distance error is far larger than
    // on the dry floor (μ = 0.7) in the same manoeuvre
    let mut wet = Scenario::builtin("slippery-patch").unwrap();
    wet.encoders.slip_noise_m = 0.0;
    wet.vehicle.wheel_radius_error = [0.0; 4];
    let mut dry = wet.clone();
    dry.floor.friction_patches.clear();
    let err = |sc: &Scenario| {
        let sim = simulate(sc, 1);
        let tr = truth(&sim.records);
        let odo = odometry(&sim.records, topics::WHEEL_ODOM);
        odo.iter()
            .filter_map(|(t, o)| tr.get(t).map(|x| dist(o, x)))
            .fold(0.0, f64::max)
    };
    let (e_wet, e_dry) = (err(&wet), err(&dry));
    eprintln!("max odometry error: wet patch {e_wet:.3} m, dry {e_dry:.3} m");
    assert!(
        e_wet > 5.0 * e_dry && e_wet > 0.3,
        "wet {e_wet} m, dry {e_dry} m"
    );
}
