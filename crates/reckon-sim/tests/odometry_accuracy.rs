//! Issue 3 "done when": with ideal sensors and no slip, integrated wheel odometry stays within
//! the encoder quantisation bound (< 0.1 % of the distance driven) on straight, circle and
//! figure-eight.

mod common;
use common::*;
use reckon_core::msg::topics;
use reckon_sim::simulate;

fn check(name: &str) {
    let sc = ideal(name);
    let sim = simulate(&sc, 3);
    let truth = truth(&sim.records);
    let odo = odometry(&sim.records, topics::WHEEL_ODOM);
    let r = sc.vehicle.wheel_radius_m;
    let tick = 2.0 * std::f64::consts::PI * r / sc.encoders.ticks_per_rev as f64;
    // path length of the truth up to each stamp
    let mut travelled = 0.0;
    let mut prev: Option<&reckon_core::msg::Odometry> = None;
    let mut checked = 0;
    let mut worst: f64 = 0.0;
    let mut last_err = 0.0;
    for (t, tr) in &truth {
        if let Some(p) = prev {
            travelled += dist(tr, p);
        }
        prev = Some(tr);
        if let Some(o) = odo.get(t) {
            let e = dist(o, tr);
            // 0.1 % of distance, plus two ticks of absolute resolution
            assert!(
                e <= 1e-3 * travelled + 2.0 * tick,
                "{name}: error {e:.4} m after {travelled:.2} m at t = {:.2} s",
                *t as f64 * 1e-9
            );
            worst = worst.max(e / travelled.max(1.0));
            last_err = e;
            checked += 1;
        }
    }
    assert!(travelled > 50.0, "{name}: only {travelled} m driven");
    assert!(checked > 100, "{name}: {checked} matched samples");
    eprintln!(
        "{name}: {travelled:.1} m, final error {:.2} mm ({:.4} %), worst {:.4} % of distance",
        1e3 * last_err,
        100.0 * last_err / travelled,
        100.0 * worst
    );
}

#[test]
fn ideal_odometry_straight_within_quantisation_bound() {
    check("straight");
}

#[test]
fn ideal_odometry_circle_within_quantisation_bound() {
    check("circle");
}

#[test]
fn ideal_odometry_figure_eight_within_quantisation_bound() {
    check("figure-eight");
}
