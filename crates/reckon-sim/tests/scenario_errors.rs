//! Bad scenario files are rejected with messages naming the key and the value.

use reckon_sim::{Scenario, ScenarioError};

fn err(text: &str) -> String {
    match Scenario::from_toml_str(text) {
        Ok(_) => panic!("accepted: {text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn unknown_keys_are_named() {
    let e = err("colour = \"red\"\n");
    assert!(e.contains("colour"), "{e}");
    let e = err("[imu]\ngyro_noise = 1e-3\n");
    assert!(e.contains("gyro_noise"), "{e}");
    let e = err("[route]\ncommands = [{ t = 0.0, speed_mps = 1.0, steer = 0.1 }]\n");
    assert!(e.contains("steer"), "{e}");
}

#[test]
fn negative_rate_is_named_with_its_value() {
    let e = err("[imu]\nrate_hz = -100.0\n");
    assert!(e.contains("imu.rate_hz") && e.contains("-100"), "{e}");
    let e = err("[gnss]\nrate_hz = 0.0\n");
    assert!(e.contains("gnss.rate_hz") && e.contains('0'), "{e}");
}

#[test]
fn steer_limit_at_or_above_half_pi_is_rejected() {
    let e = err("[vehicle]\nmax_steer_rad = 1.6\n");
    assert!(
        e.contains("vehicle.max_steer_rad") && e.contains("1.6"),
        "{e}"
    );
    let e = err("[vehicle]\nmax_steer_rad = 1.5707963267948966\n");
    assert!(e.contains("vehicle.max_steer_rad"), "{e}");
}

#[test]
fn empty_routes_are_rejected() {
    let e = err("[route]\ncommands = []\n");
    assert!(e.contains("route.commands") && e.contains("empty"), "{e}");
    let e = err("[route]\nwaypoints = [[0.0, 0.0]]\n");
    assert!(e.contains("route.waypoints"), "{e}");
    let e = err("[route]\nspeed_mps = 2.0\n");
    assert!(e.contains("route") && e.contains("empty"), "{e}");
}

#[test]
fn wrong_types_name_the_key() {
    let e = err("[encoders]\nticks_per_rev = \"many\"\n");
    assert!(e.contains("ticks_per_rev"), "{e}");
    assert!(matches!(
        Scenario::from_toml_str("seed = -1\n"),
        Err(ScenarioError::Parse(_))
    ));
}

#[test]
#[allow(clippy::approx_constant)] // the thesis value 0.785398, not π/4
fn empty_file_gives_the_thesis_vehicle_and_route() {
    let s = Scenario::from_toml_str("").unwrap();
    assert_eq!(s.vehicle.wheel_radius_m, 0.2615475);
    assert_eq!(s.vehicle.track_m, 1.9904);
    assert_eq!(s.vehicle.max_steer_rad, 0.785398);
    assert_eq!(s.imu.profile, "industrial");
    assert_eq!(s.imu.rate_hz, 100.0);
    assert_eq!(s.encoders.ticks_per_rev, 4096);
    assert_eq!(s.truth.rate_hz, 60.0);
    assert!(s.gnss.is_none() && s.gnss_outages().is_empty());
    let thesis = Scenario::builtin("thesis-route").unwrap();
    assert_eq!(
        s.route_resolved().unwrap(),
        thesis.route_resolved().unwrap()
    );
}

#[test]
fn design_example_parses_with_overrides() {
    let s = Scenario::from_toml_str(
        r#"
name = "quay-loop"
seed = 7
duration_s = 120.0
[vehicle]
steer_axle = "rear"
tyre = "solid"
cog_x_m = -1.4
[route]
waypoints = [[0,0],[40,0],[40,20]]
speed_mps = 2.0
laps = 3
[imu]
profile = "cheap"
gyro_noise_density = 1e-3
lever_arm_m = [0.5, 0.0, 1.0]
[gnss]
outages = [ { start_s = 30.0, end_s = 90.0 } ]
"#,
    )
    .unwrap();
    assert_eq!(s.duration_s(), 120.0);
    assert_eq!(s.gnss_outages(), vec![(30.0, 90.0)]);
    let spec = reckon_sim::imu::ImuSpec::from_config(&s.imu);
    assert_eq!(spec.gyro.noise_density, 1e-3);
    assert_eq!(
        spec.accel,
        reckon_sim::imu::ImuSpec::profile("cheap").unwrap().accel
    );
    // a rear-steered vehicle's CG must lie between x = −L and 0
    let e = err("[vehicle]\nsteer_axle = \"rear\"\ncog_x_m = 1.0\n");
    assert!(e.contains("vehicle.cog_x_m"), "{e}");
}

/// Issue 17: magnitudes that would run without bound, and nonsense that was accepted.
#[test]
fn issue17_runaway_magnitudes_and_nonsense_are_named() {
    let e = err("duration_s = 1e300\n");
    assert!(e.contains("duration_s") && e.contains("86400"), "{e}");
    let e = err("[imu]\nrate_hz = 1e9\n");
    assert!(e.contains("imu.rate_hz") && e.contains("1000000000"), "{e}");
    let e = err("[route]\nwaypoints = [[0.0, 0.0], [40.0, 0.0]]\nlaps = 4294967295\n");
    assert!(e.contains("route.laps") && e.contains("4294967295"), "{e}");
    let e = err("[vehicle]\npayload_kg = 1e12\n");
    assert!(
        e.contains("vehicle.payload_kg") && e.contains("1000000000000"),
        "{e}"
    );
    let e = err("[route]\nwaypoints = [[3.0, 4.0], [3.0, 4.0], [3.0, 4.0]]\n");
    assert!(
        e.contains("route.waypoints") && e.contains("one point"),
        "{e}"
    );
    let e = err("[route]\nwaypoints = [[0, 0, 0, 0, 0], [10, 0, 0, 0, 0]]\n");
    assert!(
        e.contains("route.waypoints[0]") && e.contains("5 numbers"),
        "{e}"
    );
    // 60 s at 10 kHz on every sensor is 3·10⁶ records: fine; a day of it is not
    let ok = "duration_s = 60.0\n[imu]\nrate_hz = 10000.0\n";
    assert!(Scenario::from_toml_str(ok).is_ok());
    let e = err("duration_s = 86400.0\n[imu]\nrate_hz = 10000.0\n");
    assert!(e.contains("records"), "{e}");
}

/// Issue 16: the steered axle, tyre and odometry mode are typed choices, refused while the
/// file is parsed with the key, the value and the names that exist.
#[test]
fn issue16_unknown_choice_names_key_value_and_choices() {
    for (text, key, value, choices) in [
        (
            "[vehicle]\nsteer_axle = \"middle\"\n",
            "steer_axle",
            "middle",
            "rear",
        ),
        ("[vehicle]\ntyre = \"wooden\"\n", "tyre", "wooden", "solid"),
        (
            "[encoders]\nodometry = \"magic\"\n",
            "odometry",
            "magic",
            "least-squares",
        ),
    ] {
        let e = err(text);
        assert!(
            e.contains(key) && e.contains(value) && e.contains(choices),
            "{text}: {e}"
        );
    }
    // the aliases the odometry mode always accepted still parse
    let s = Scenario::from_toml_str("[encoders]\nodometry = \"four-wheel\"\n").expect("alias");
    assert_eq!(
        s.encoders.odometry,
        reckon_vehicle::odometry::OdometryMode::LeastSquares
    );
}

/// A timetable (the fourth number of a waypoint) is for every waypoint or none, never goes
/// backwards, and is driven once from the first waypoint to the last.
#[test]
fn a_timetable_is_complete_forwards_and_driven_once() {
    let ok = "[route]\nwaypoints = [[0, 0, 2, 0], [10, 0, 2, 5], [20, 0, 2, 5]]\n";
    let s = Scenario::from_toml_str(ok).expect("a timetable");
    // the duration follows the timetable: its last time and 15 s
    assert_eq!(s.duration_s(), 20.0);
    let e = err("[route]\nwaypoints = [[0, 0, 2, 0], [10, 0, 2, 5], [20, 0, 2, 4]]\n");
    assert!(
        e.contains("route.waypoints[2] time") && e.contains("backwards"),
        "{e}"
    );
    let e = err("[route]\nwaypoints = [[0, 0, 2, 0], [10, 0, 2], [20, 0, 2, 4]]\n");
    assert!(
        e.contains("route.waypoints[1]") && e.contains("fourth"),
        "{e}"
    );
    let e = err("[route]\nwaypoints = [[0, 0, 2, 0], [10, 0, 2, -1]]\n");
    assert!(e.contains("route.waypoints[1] time"), "{e}");
    let e = err("[route]\nwaypoints = [[0, 0, 2, 0], [10, 0, 2, 5]]\nlaps = 2\n");
    assert!(e.contains("route.laps") && e.contains("once"), "{e}");
    let e = err("[route]\nwaypoints = [[0, 0, 2, 0], [10, 0, 2, 5], [0, 0, 2, 9]]\n");
    assert!(
        e.contains("route.closed") && e.contains("closed = false"),
        "{e}"
    );
}

/// The σ a burst's fixes report is scaled by a positive, bounded factor.
#[test]
fn an_outlier_sigma_scale_is_bounded() {
    let base = "[gnss]\nrate_hz = 1.0\n[gnss.outliers]\nburst_probability = 0.01\n\
                burst_length_s = 2.0\nsigma_m = 20.0\n";
    assert!(Scenario::from_toml_str(&format!("{base}reported_sigma_scale = 3.0\n")).is_ok());
    for bad in ["0.0", "-2.0", "1e9", "nan"] {
        let e = err(&format!("{base}reported_sigma_scale = {bad}\n"));
        assert!(
            e.contains("gnss.outliers.reported_sigma_scale"),
            "{bad}: {e}"
        );
    }
}
