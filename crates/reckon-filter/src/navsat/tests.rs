//! Golden numbers: robot_localization's navsat_transform behaviour evaluated with GeographicLib
//! (UTM and LocalCartesian) for one scenario, in UTM and ENU form.

use super::*;
use approx::assert_relative_eq;
use reckon_core::geodesy::covariance_type;
use reckon_core::msg::Header;

fn odom(x: f64, y: f64, yaw: f64) -> Odometry {
    let mut o = Odometry {
        header: Header {
            stamp_ns: 0,
            frame_id: "odom".into(),
        },
        child_frame_id: "base_link".into(),
        ..Default::default()
    };
    o.pose.pose.position = Vector3::new(x, y, 0.0);
    o.pose.pose.orientation = *quat_from_rpy(0.0, 0.0, yaw).quaternion();
    o
}

fn imu(yaw: f64) -> Imu {
    Imu {
        header: Header {
            stamp_ns: 0,
            frame_id: "base_link".into(),
        },
        orientation: *quat_from_rpy(0.0, 0.0, yaw).quaternion(),
        ..Default::default()
    }
}

fn fix(lat: f64, lon: f64, alt: f64) -> NavSatFix {
    NavSatFix {
        header: Header {
            stamp_ns: 5,
            frame_id: "gps".into(),
        },
        latitude: lat,
        longitude: lon,
        altitude: alt,
        position_covariance: Matrix3::from_diagonal(&Vector3::new(4.0, 1.0, 9.0)),
        position_covariance_type: covariance_type::DIAGONAL_KNOWN,
        ..Default::default()
    }
}

fn scenario(projection: Projection) -> (Navsat, Vec<Odometry>) {
    let mut frames = FrameGraph::new();
    frames
        .insert(&crate::frames::transform_from_xyz_rpy(
            "base_link",
            "gps",
            [0.5, 0.2, 1.0],
            [0.0, 0.0, 0.0],
        ))
        .unwrap();
    let cfg = NavsatConfig {
        magnetic_declination_rad: 0.05,
        yaw_offset_rad: 0.1,
        projection,
        ..Default::default()
    };
    let mut n = Navsat::new(cfg, frames);
    assert!(n.advance(0).is_empty()); // starts the clock: ticks every 0.1 s
    n.on_odometry(&odom(2.0, -1.0, 0.5));
    n.on_imu(&imu(0.3));
    n.on_fix(&fix(51.423_964, 5.494_271, 100.0));
    assert!(
        n.advance(100_000_000).is_empty(),
        "no output on the tick that computes T"
    );
    assert!(n.transform().is_some());
    n.on_odometry(&odom(60.0, 110.0, 0.7));
    n.on_fix(&fix(51.424_964, 5.495_271, 101.0));
    let out = n.advance(200_000_000);
    (n, out)
}

#[test]
fn utm_golden_scenario() {
    let (n, out) = scenario(Projection::Utm);
    let t = n.transform().unwrap();
    assert_relative_eq!(t.yaw, 0.015_958_098_426, epsilon = 1e-9);
    assert_relative_eq!(t.translation.x, -582_365.803_635, epsilon = 1e-5);
    assert_relative_eq!(t.translation.y, -5_709_945.422_381, epsilon = 1e-5);
    assert_relative_eq!(t.translation.z, -99.0, epsilon = 1e-9);
    assert_eq!(out.len(), 1);
    let p = out[0].pose.pose.position;
    assert_relative_eq!(p.x, 65.994_379, epsilon = 1e-5);
    assert_relative_eq!(p.y, 113.530_756, epsilon = 1e-5);
    assert_relative_eq!(p.z, 1.0, epsilon = 1e-6);
    let c = out[0].pose.covariance;
    assert_relative_eq!(c[(0, 0)], 3.999_236_082, epsilon = 1e-8);
    assert_relative_eq!(c[(0, 1)], 0.047_866_168, epsilon = 1e-8);
    assert_relative_eq!(c[(1, 1)], 1.000_763_918, epsilon = 1e-8);
    assert_relative_eq!(c[(2, 2)], 9.0, epsilon = 1e-12);
    assert_eq!(c[(3, 3)], 0.0);
    assert_eq!(out[0].header.frame_id, "odom");
    assert_eq!(out[0].header.stamp_ns, 5);
    assert_eq!(n.counts().published, 1);
}

#[test]
fn enu_golden_scenario() {
    let (n, out) = scenario(Projection::LocalEnu);
    assert_relative_eq!(n.transform().unwrap().yaw, 0.5 - 0.45, epsilon = 1e-12);
    let p = out[0].pose.pose.position;
    assert_relative_eq!(p.x, 65.997_375, epsilon = 1e-5);
    assert_relative_eq!(p.y, 113.536_068, epsilon = 1e-5);
    assert_relative_eq!(p.z, 1.0, epsilon = 1e-6);
}

#[test]
fn zero_altitude_and_bad_fixes() {
    let mut frames = FrameGraph::new();
    frames
        .insert(&crate::frames::transform_from_xyz_rpy(
            "base_link",
            "gps",
            [0.0; 3],
            [0.0; 3],
        ))
        .unwrap();
    let cfg = NavsatConfig {
        zero_altitude: true,
        heading: Heading::OdometryYaw,
        ..Default::default()
    };
    let mut n = Navsat::new(cfg, frames);
    n.advance(0);
    n.on_odometry(&odom(0.0, 0.0, 0.0));
    let mut nan = fix(f64::NAN, 5.0, 0.0);
    n.on_fix(&nan);
    nan = fix(51.0, 5.0, 0.0);
    nan.status = -1;
    n.on_fix(&nan);
    n.on_fix(&fix(91.0, 5.0, 0.0));
    n.advance(100_000_000);
    assert!(n.transform().is_none(), "bad fixes must not set the datum");
    n.on_fix(&fix(51.0, 5.0, 30.0));
    n.advance(200_000_000);
    assert!(n.transform().is_some());
    n.on_fix(&fix(52.5, 5.0, 30.0)); // 167 km from the datum
    assert!(n.advance(300_000_000).is_empty());
    let mut unknown = fix(51.000_01, 5.0, 31.0);
    unknown.position_covariance_type = covariance_type::UNKNOWN;
    n.on_fix(&unknown);
    let out = n.advance(400_000_000);
    assert_eq!(out.len(), 1);
    let p = out[0].pose.pose.position;
    assert_eq!(p.z, 0.0);
    // heading 0 = east in both frames; 1e-5° north ≈ 1.1124 m (meridian arc at 51°),
    // scaled by the UTM grid scale (≈0.99977 near the zone edge) and turned by γ ≈ 1.6°.
    assert_relative_eq!(p.norm(), 1.112, epsilon = 2e-3);
    assert_relative_eq!(
        out[0].pose.covariance[(0, 0)] + out[0].pose.covariance[(1, 1)],
        50.0,
        epsilon = 1e-9
    );
    let c = n.counts();
    assert_eq!(c.fixes, 6);
    assert_eq!(c.skipped["latitude/longitude/altitude not finite"], 1);
    assert_eq!(c.skipped["status < 0 (no fix)"], 1);
    assert_eq!(c.skipped["latitude beyond ±90°"], 1);
    assert_eq!(c.skipped["too far from the datum"], 1);
    assert_eq!(c.unknown_covariance, 1);
}

#[test]
fn manual_datum_maps_the_datum_to_the_origin() {
    // datum yaw 0 with δ = ω = 0: T's yaw is −γ of the datum, the datum point maps to 0.
    let cfg = NavsatConfig {
        heading: Heading::ManualDatum {
            lat_deg: 1.0,
            lon_deg: 4.0,
            yaw_rad: 0.0,
        },
        ..Default::default()
    };
    let mut n = Navsat::new(cfg, FrameGraph::new());
    n.advance(0);
    n.advance(100_000_000);
    let t = *n.transform().unwrap();
    assert_relative_eq!(t.yaw, -3.046_335e-4, epsilon = 1e-9);
    let u = utm_from_wgs84(1.0, 4.0, None).unwrap();
    let o = t.apply(&Vector3::new(u.easting, u.northing, 0.0));
    assert!(o.norm() < 1e-6, "{o:?}");
    // robot_localization's fromLL of (10°, 4.5°) with this datum: (53450.3991, 995222.9271).
    let f = utm_from_wgs84(10.0, 4.5, Some(31)).unwrap();
    let p = t.apply(&Vector3::new(f.easting, f.northing, 0.0));
    assert_relative_eq!(p.x, 53_450.399_1, epsilon = 1e-3);
    assert_relative_eq!(p.y, 995_222.927_1, epsilon = 1e-3);
}

#[test]
fn course_over_ground_fit_recovers_rotation_and_translation() {
    let yaw: f64 = 0.8;
    let (s, c) = yaw.sin_cos();
    let t = Vector2::new(3.0, -4.0);
    let pairs: Vec<(Vector2<f64>, Vector2<f64>)> = (0..30)
        .map(|k| {
            let cart = Vector2::new(100.0 + k as f64, 50.0 + 0.3 * k as f64 * k as f64 * 0.1);
            let world = nalgebra::Matrix2::new(c, -s, s, c) * cart + t;
            (world, cart)
        })
        .collect();
    assert!(fit_planar(&pairs[..3], 10.0).is_none(), "span too short");
    let (y, tr) = fit_planar(&pairs, 10.0).unwrap();
    assert_relative_eq!(y, yaw, epsilon = 1e-12);
    assert_relative_eq!(tr, t, epsilon = 1e-9);
}

#[test]
fn yaml_parameters_with_rl_semantics() {
    let text = "navsat_transform:\n  ros__parameters:\n    frequency: 30.0\n    delay: 3.0\n    magnetic_declination_radians: 0.0429351\n    yaw_offset: 1.570796327\n    zero_altitude: true\n    broadcast_utm_transform: true\n    publish_filtered_gps: true\n    use_odometry_yaw: false\n    wait_for_datum: false\n    bogus: 1\n";
    let (c, w) = NavsatConfig::from_rl_yaml(text, None).unwrap();
    assert_eq!(c.frequency_hz, 30.0);
    assert_eq!(c.delay_s, 3.0);
    assert_eq!(c.heading, Heading::Imu);
    assert!(c.zero_altitude && c.publish_filtered_gps);
    assert_eq!(w.len(), 2, "{w:?}");
    assert!(w.iter().any(|m| m.contains("bogus")));
    let flat = "wait_for_datum: true\ndatum: [55.944904, -3.186693, 0.0]\n";
    let (c, _) = NavsatConfig::from_rl_yaml(flat, None).unwrap();
    assert!(matches!(c.heading, Heading::ManualDatum { lat_deg, .. } if lat_deg == 55.944904));
    assert!(NavsatConfig::from_rl_yaml("wait_for_datum: true\n", None).is_err());
    assert!(NavsatConfig::from_rl_yaml("frequency: -1\n", None).is_err());
    assert!(NavsatConfig::from_rl_yaml("datum: [95.0, 0.0, 0.0]\n", None).is_err());
}

/// The error a navsat YAML gets, as text.
fn yaml_error(text: &str) -> String {
    NavsatConfig::from_rl_yaml(text, None)
        .expect_err("refused")
        .to_string()
}

#[test]
fn issue34_navsat_numbers_are_held_to_the_limit_table() {
    // C1: rl caps its timers at 10 kHz; 1e9 Hz would tick once a nanosecond.
    let e = yaml_error("frequency: 1e9\n");
    assert!(
        e.contains("'frequency' = 1000000000") && e.contains("10000"),
        "{e}"
    );
    for bad in ["0", "-5", "1e300", "10000.5"] {
        let e = yaml_error(&format!("frequency: {bad}\n"));
        assert!(e.contains("'frequency'"), "{bad}: {e}");
    }
    // C2: 1e10 s is 1e19 ns, past i64; the limit is a year.
    let e = yaml_error("delay: 1e10\n");
    assert!(
        e.contains("'delay' = 10000000000") && e.contains("31557600"),
        "{e}"
    );
    assert!(yaml_error("delay: -1\n").contains("'delay'"));
    // S11: a declination of 1e300 rad (or degrees written for radians) is refused.
    let e = yaml_error("magnetic_declination_radians: 1e300\n");
    assert!(
        e.contains("'magnetic_declination_radians' = 1e300") && e.contains("radians"),
        "{e}"
    );
    assert!(yaml_error("yaw_offset: 90\n").contains("'yaw_offset' = 90"));
    assert!(yaml_error("transform_timeout: -2\n").contains("'transform_timeout'"));
    let e = yaml_error("wait_for_datum: true\ndatum: [10.0, 20.0, 1e300]\n");
    assert!(e.contains("'datum'") && e.contains("datum yaw"), "{e}");
    // The limits themselves and rl's example values still load.
    let (c, _) = NavsatConfig::from_rl_yaml(
        "frequency: 10000\ndelay: 31557600\nmagnetic_declination_radians: 0.0429351\n\
         yaw_offset: -3.0\n",
        None,
    )
    .unwrap();
    assert_eq!(c.frequency_hz, 10_000.0);
    assert_eq!(c.delay_s, 31_557_600.0);
    assert_eq!(c.yaw_offset_rad, -3.0);
}

/// The scenario's node with `cfg`, its clock started at 0 and T computed at 0.1 s.
fn started(cfg: NavsatConfig) -> Navsat {
    let mut frames = FrameGraph::new();
    frames
        .insert(&crate::frames::transform_from_xyz_rpy(
            "base_link",
            "gps",
            [0.5, 0.2, 1.0],
            [0.0, 0.0, 0.0],
        ))
        .unwrap();
    let mut n = Navsat::new(cfg, frames);
    assert!(n.advance(0).is_empty());
    n.on_odometry(&odom(2.0, -1.0, 0.5));
    n.on_imu(&imu(0.3));
    n.on_fix(&fix(51.423_964, 5.494_271, 100.0));
    n
}

#[test]
fn issue34_a_long_gap_between_records_is_stepped_over_not_ticked_through() {
    // A year between two records at 10 kHz is 3.2e11 ticks: ticked one by one that is hours.
    // Every tick after the third without an input changes nothing, so the same messages come
    // out at once.
    for publish_filtered_gps in [false, true] {
        let cfg = NavsatConfig {
            frequency_hz: 10_000.0,
            publish_filtered_gps,
            ..Default::default()
        };
        let year_ns = 365 * 86_400 * 1_000_000_000i64;
        let mut fast = started(cfg.clone());
        let t0 = std::time::Instant::now();
        assert!(
            fast.advance(year_ns).is_empty(),
            "T is computed, nothing published"
        );
        fast.on_odometry(&odom(60.0, 110.0, 0.7));
        fast.on_fix(&fix(51.424_964, 5.495_271, 101.0));
        let out = fast.advance(2 * year_ns);
        assert!(t0.elapsed().as_secs_f64() < 1.0, "{:?}", t0.elapsed());
        assert_eq!(out.len(), 1);
        // The same inputs ticked through a gap short enough to walk tick by tick.
        let mut slow = started(cfg);
        let mut walked = Vec::new();
        for k in 1..=2_000 {
            walked.extend(slow.advance(k * 100_000));
            if k == 1_000 {
                slow.on_odometry(&odom(60.0, 110.0, 0.7));
                slow.on_fix(&fix(51.424_964, 5.495_271, 101.0));
            }
        }
        assert_eq!(walked.len(), 1);
        assert_eq!(out[0].pose, walked[0].pose);
        assert_eq!(fast.counts(), slow.counts());
    }
}

#[test]
fn issue34_the_clock_saturates_instead_of_overflowing() {
    // A delay of a year on a stamp near the end of the i64 range: the first tick would lie
    // past i64::MAX; it saturates there and no tick runs (rather than wrapping to a negative
    // time and ticking forever).
    let cfg = NavsatConfig {
        delay_s: limits::MAX_SPAN_S,
        ..Default::default()
    };
    let mut n = Navsat::new(cfg, FrameGraph::new());
    assert!(n.advance(i64::MAX - 10).is_empty());
    assert!(n.advance(i64::MAX).is_empty());
}
