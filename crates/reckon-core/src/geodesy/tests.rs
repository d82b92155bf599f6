//! Numbers from published references: the WGS-84 defining constants, GeographicLib's UTM
//! values for robot_localization's conversion tests, and hand-derived closed forms.

use super::*;
use crate::msg::{Header, NavSatFix};
use approx::assert_relative_eq;

fn fix(lat: f64, lon: f64, alt: f64) -> NavSatFix {
    NavSatFix {
        header: Header {
            stamp_ns: 7,
            frame_id: "gps".into(),
        },
        status: 0,
        service: 1,
        latitude: lat,
        longitude: lon,
        altitude: alt,
        position_covariance: Matrix3::from_diagonal(&Vector3::new(4.0, 1.0, 9.0)),
        position_covariance_type: covariance_type::DIAGONAL_KNOWN,
    }
}

#[test]
fn ecef_of_equator_and_pole_are_the_semi_axes() {
    let e = ecef_from_wgs84(0.0, 0.0, 0.0);
    assert_relative_eq!(e, Vector3::new(6_378_137.0, 0.0, 0.0), epsilon = 1e-6);
    // WGS-84 semi-minor axis b = 6 356 752.314 245 m (published derived constant).
    let p = ecef_from_wgs84(90.0, 0.0, 100.0);
    assert_relative_eq!(p.z, 6_356_752.314_245 + 100.0, epsilon = 1e-3);
    assert!(p.x.abs() < 1e-6 && p.y.abs() < 1e-6);
    let w = ecef_from_wgs84(0.0, 90.0, 0.0);
    assert_relative_eq!(w.y, 6_378_137.0, epsilon = 1e-6);
}

#[test]
fn ecef_at_45_45_matches_closed_form() {
    // (45°, 45°, 0): closed form X = Y = N/2, Z = N(1 − e²)/√2 with N = a/√(1 − e²/2).
    let e = ecef_from_wgs84(45.0, 45.0, 0.0);
    assert_relative_eq!(e.x, 3_194_419.145_061, epsilon = 1e-3);
    assert_relative_eq!(e.y, 3_194_419.145_061, epsilon = 1e-3);
    assert_relative_eq!(e.z, 4_487_348.408_866, epsilon = 1e-3);
    let g = wgs84_from_ecef(&Vector3::new(
        3_194_419.145_061,
        3_194_419.145_061,
        4_487_348.408_866,
    ));
    assert_relative_eq!(g.lat_deg, 45.0, epsilon = 1e-9);
    assert_relative_eq!(g.lon_deg, 45.0, epsilon = 1e-9);
    assert!(g.alt_m.abs() < 1e-3);
}

#[test]
fn ecef_round_trip_everywhere_including_poles() {
    for &(lat, lon, alt) in &[
        (0.0, 0.0, 0.0),
        (89.999_999, 12.0, 500.0),
        (-90.0, 0.0, -20.0),
        (-33.9, 151.2, 58.0),
        (51.4, -179.99, 8_000.0),
    ] {
        let g = wgs84_from_ecef(&ecef_from_wgs84(lat, lon, alt));
        assert_relative_eq!(g.lat_deg, lat, epsilon = 1e-11);
        assert!(
            (g.alt_m - alt).abs() < 1e-6,
            "{lat} {lon} {alt}: {}",
            g.alt_m
        );
        if lat.abs() < 90.0 {
            assert_relative_eq!(g.lon_deg, lon, epsilon = 1e-11);
        }
    }
}

#[test]
fn local_enu_matches_geographiclib_local_cartesian() {
    // Origin (51.423964, 5.494271, height 0); point (51.424964, 5.495271, 101):
    // GeographicLib LocalCartesian gives x 69.555586, y 111.258630.
    let enu = LocalEnu::new(51.423_964, 5.494_271, 0.0);
    let p = enu.enu_from_wgs84(51.424_964, 5.495_271, 101.0);
    assert_relative_eq!(p.x, 69.555_586, epsilon = 1e-5);
    assert_relative_eq!(p.y, 111.258_630, epsilon = 1e-5);
    let g = enu.wgs84_from_enu(&p);
    assert_relative_eq!(g.lat_deg, 51.424_964, epsilon = 1e-11);
    assert_relative_eq!(g.lon_deg, 5.495_271, epsilon = 1e-11);
    assert_relative_eq!(g.alt_m, 101.0, epsilon = 1e-6);
}

#[test]
fn local_enu_axes_are_east_north_up() {
    // Closed form on the equator at lon 0: east = +Y, north = +Z, up = +X of ECEF.
    let enu = LocalEnu::new(0.0, 0.0, 0.0);
    // 1e-5 rad of longitude = a·1e-5 m east (to second order).
    let p = enu.enu_from_wgs84(0.0, (1e-5f64).to_degrees(), 0.0);
    assert_relative_eq!(p.x, 6_378_137.0 * (1e-5f64).sin(), epsilon = 1e-6);
    assert!(p.y.abs() < 1e-9);
    let up = enu.enu_from_wgs84(0.0, 0.0, 12.5);
    assert_relative_eq!(up, Vector3::new(0.0, 0.0, 12.5), epsilon = 1e-9);
}

#[test]
fn utm_matches_robot_localization_conversion_tests() {
    let u = utm_from_wgs84(51.423_964, 5.494_271, None).unwrap();
    assert_eq!((u.zone, u.north), (31, true));
    assert_eq!(utm_band_letter(51.423_964), 'U');
    assert_relative_eq!(u.easting, 673_409.989_25, epsilon = 1e-4);
    assert_relative_eq!(u.northing, 5_699_924.709_42, epsilon = 1e-4);
    assert_relative_eq!(u.convergence_rad.to_degrees(), 1.950_457_3, epsilon = 1e-6);
    let (lat, lon) = wgs84_from_utm(31, true, u.easting, u.northing).unwrap();
    assert_relative_eq!(lat, 51.423_964, epsilon = 1e-10);
    assert_relative_eq!(lon, 5.494_271, epsilon = 1e-10);

    let s = utm_from_wgs84(-43.530_955, 172.636_645, None).unwrap();
    assert_eq!((s.zone, s.north), (59, false));
    assert_eq!(utm_band_letter(-43.530_955), 'G');
    assert_relative_eq!(s.easting, 632_246.801_86, epsilon = 1e-4);
    assert_relative_eq!(s.northing, 5_178_919.717_87, epsilon = 1e-4);
    assert_relative_eq!(s.convergence_rad.to_degrees(), -1.127_396_2, epsilon = 1e-6);
    let (lat, lon) = wgs84_from_utm(59, false, s.easting, s.northing).unwrap();
    assert_relative_eq!(lat, -43.530_955, epsilon = 1e-10);
    assert_relative_eq!(lon, 172.636_645, epsilon = 1e-10);
}

#[test]
fn utm_forced_zone_and_convergence_sign() {
    // (36°, 0°): forced into zone 30 at E 770421.3700, N 3988111.9623, γ 1.76442503°; in its
    // standard zone 31 it mirrors to E 229578.6300 with γ −1.76442503°.
    let z30 = utm_from_wgs84(36.0, 0.0, Some(30)).unwrap();
    assert_eq!(z30.zone, 30);
    assert_relative_eq!(z30.easting, 770_421.370_0, epsilon = 1e-3);
    assert_relative_eq!(z30.northing, 3_988_111.962_3, epsilon = 1e-3);
    assert_relative_eq!(
        z30.convergence_rad.to_degrees(),
        1.764_425_03,
        epsilon = 1e-7
    );
    let z31 = utm_from_wgs84(36.0, 0.0, None).unwrap();
    assert_eq!(z31.zone, 31);
    assert_relative_eq!(z31.easting, 229_578.630_0, epsilon = 1e-3);
    assert_relative_eq!(z31.northing, z30.northing, epsilon = 1e-6);
    assert_relative_eq!(z31.convergence_rad, -z30.convergence_rad, epsilon = 1e-12);
    // (1°, 4°): 31N at E 611263.812279, N 110547.105700, γ 0.0174542142°.
    let d = utm_from_wgs84(1.0, 4.0, None).unwrap();
    assert_relative_eq!(d.easting, 611_263.812_279, epsilon = 1e-5);
    assert_relative_eq!(d.northing, 110_547.105_700, epsilon = 1e-5);
    assert_relative_eq!(
        d.convergence_rad.to_degrees(),
        0.017_454_214_2,
        epsilon = 1e-9
    );
    assert!(matches!(
        utm_from_wgs84(10.0, 100.0, Some(31)),
        Err(GeodesyError::TooFarFromMeridian(_))
    ));
}

#[test]
fn utm_central_meridian_closed_form() {
    // On the central meridian, easting is 500 km and γ = 0; at the equator northing is 0.
    let u = utm_from_wgs84(0.0, 3.0, None).unwrap();
    assert_relative_eq!(u.easting, 500_000.0, epsilon = 1e-6);
    assert!(u.northing.abs() < 1e-6);
    assert!(u.convergence_rad.abs() < 1e-15);
    let e = utm_from_wgs84(0.0, 4.0, None).unwrap();
    let (lat, lon) = wgs84_from_utm(31, true, e.easting, e.northing).unwrap();
    assert!(lat.abs() < 1e-12);
    assert_relative_eq!(lon, 4.0, epsilon = 1e-12);
}

#[test]
fn standard_zone_exceptions() {
    assert_eq!(standard_utm_zone(60.0, 4.0), 32); // Norway
    assert_eq!(standard_utm_zone(60.0, 2.0), 31);
    assert_eq!(standard_utm_zone(78.0, 10.0), 33); // Svalbard
    assert_eq!(standard_utm_zone(78.0, 25.0), 35);
    assert_eq!(standard_utm_zone(0.0, 180.0), 1);
    assert_eq!(standard_utm_zone(0.0, -180.0), 1);
    assert_eq!(standard_utm_zone(0.0, 179.9), 60);
    assert_eq!(standard_utm_zone(85.0, 0.0), 0);
    assert_eq!(standard_utm_zone(-80.5, 0.0), 0);
}

#[test]
fn ups_pole_and_round_trip() {
    let p = utm_from_wgs84(90.0, 0.0, None).unwrap();
    assert_eq!(p.zone, 0);
    assert_relative_eq!(p.easting, 2_000_000.0, epsilon = 1e-6);
    assert_relative_eq!(p.northing, 2_000_000.0, epsilon = 1e-6);
    for &(lat, lon) in &[(85.0, 30.0), (88.0, -120.0), (-82.0, 10.0), (-89.0, 170.0)] {
        let u = utm_from_wgs84(lat, lon, None).unwrap();
        assert_eq!(u.zone, 0);
        let (la, lo) = wgs84_from_utm(0, u.north, u.easting, u.northing).unwrap();
        assert_relative_eq!(la, lat, epsilon = 1e-9);
        assert_relative_eq!(lo, lon, epsilon = 1e-9);
    }
    // Distance from the pole along a meridian ≈ arc length times k₀ near the pole:
    // 1° of latitude at the pole is about 111.694 km, times 0.994.
    let u = utm_from_wgs84(89.0, 0.0, None).unwrap();
    assert_relative_eq!(2_000_000.0 - u.northing, 111_694.0 * 0.994, epsilon = 150.0);
}

#[test]
fn utm_rejects_bad_input() {
    assert_eq!(
        utm_from_wgs84(91.0, 0.0, None),
        Err(GeodesyError::Latitude(91.0))
    );
    assert_eq!(
        utm_from_wgs84(0.0, 181.0, None),
        Err(GeodesyError::Longitude(181.0))
    );
    assert_eq!(
        utm_from_wgs84(f64::NAN, 0.0, None),
        Err(GeodesyError::NotFinite)
    );
    assert_eq!(
        utm_from_wgs84(0.0, 0.0, Some(61)),
        Err(GeodesyError::Zone(61))
    );
}

#[test]
fn fix_conversion_by_covariance_type() {
    let enu = LocalEnu::new(51.423_964, 5.494_271, 0.0);
    let opts = FixOptions::default();
    let mut f = fix(51.424_964, 5.495_271, 101.0);
    f.position_covariance[(0, 1)] = 0.5;
    f.position_covariance[(1, 0)] = 0.5;
    let diag = enu.fix_to_enu(&f, &opts).unwrap();
    assert_eq!(diag.covariance_source, FixCovarianceSource::DiagonalKnown);
    assert_relative_eq!(diag.position.x, 69.555_586, epsilon = 1e-5);
    // 111 m from the datum the ENU axes turn by ~1e-5 rad: the matrix stays diag(4, 1, 9).
    assert_relative_eq!(diag.covariance[(0, 0)], 4.0, epsilon = 1e-6);
    assert!(diag.covariance[(0, 1)].abs() < 1e-4);
    assert_relative_eq!(diag.covariance[(2, 2)], 9.0, epsilon = 1e-6);

    f.position_covariance_type = covariance_type::KNOWN;
    let known = enu.fix_to_enu(&f, &opts).unwrap();
    assert_eq!(known.covariance_source, FixCovarianceSource::Known);
    assert_relative_eq!(known.covariance[(0, 1)], 0.5, epsilon = 1e-4);

    f.position_covariance_type = covariance_type::UNKNOWN;
    f.position_covariance = Matrix3::zeros();
    let unknown = enu.fix_to_enu(&f, &opts).unwrap();
    assert_eq!(
        unknown.covariance_source,
        FixCovarianceSource::UnknownDefault
    );
    assert_relative_eq!(unknown.covariance[(0, 0)], 25.0, epsilon = 1e-6);
    assert_relative_eq!(unknown.covariance[(2, 2)], 100.0, epsilon = 1e-6);

    // Negative and zero variances: |σ²|, then at least 1e-9.
    f.position_covariance_type = covariance_type::DIAGONAL_KNOWN;
    f.position_covariance = Matrix3::from_diagonal(&Vector3::new(-2.0, 0.0, 3.0));
    let c = fix_covariance(&f, &opts).0;
    assert_eq!(c.diagonal(), Vector3::new(2.0, 1e-9, 3.0));
}

#[test]
fn bad_fixes_are_rejected_with_reasons() {
    let enu = LocalEnu::new(51.423_964, 5.494_271, 0.0);
    let opts = FixOptions::default();
    let mut f = fix(f64::NAN, 5.0, 0.0);
    assert!(matches!(
        enu.fix_to_enu(&f, &opts),
        Err(FixRejection::NotFinite {
            field: "latitude",
            ..
        })
    ));
    f = fix(51.4, 5.4, f64::INFINITY);
    assert!(matches!(
        enu.fix_to_enu(&f, &opts),
        Err(FixRejection::NotFinite {
            field: "altitude",
            ..
        })
    ));
    f = fix(51.4, 5.4, 0.0);
    f.status = STATUS_NO_FIX;
    assert_eq!(enu.fix_to_enu(&f, &opts), Err(FixRejection::NoFix(-1)));
    assert_eq!(
        enu.fix_to_enu(&fix(90.5, 5.4, 0.0), &opts),
        Err(FixRejection::Latitude(90.5))
    );
    assert_eq!(
        enu.fix_to_enu(&fix(51.4, -180.5, 0.0), &opts),
        Err(FixRejection::Longitude(-180.5))
    );
    // 1° of latitude north is about 111 km away: beyond the 100 km default.
    match enu.fix_to_enu(&fix(52.423_964, 5.494_271, 0.0), &opts) {
        Err(FixRejection::TooFarFromDatum {
            distance_m,
            limit_m,
        }) => {
            assert!((111_000.0..111_500.0).contains(&distance_m), "{distance_m}");
            assert_eq!(limit_m, DEFAULT_MAX_DATUM_DISTANCE_M);
        }
        other => panic!("{other:?}"),
    }
    f = fix(51.4, 5.4, 0.0);
    f.position_covariance[(1, 2)] = f64::NAN;
    f.position_covariance_type = covariance_type::KNOWN;
    assert_eq!(check_fix(&f), Err(FixRejection::Covariance { index: 5 }));
    assert!(LocalEnu::from_fix(&fix(95.0, 0.0, 0.0)).is_err());
    assert!(LocalEnu::try_new(0.0, 0.0, f64::NAN).is_err());
}

#[test]
fn fix_stream_anchors_at_the_first_good_fix_and_counts_skips() {
    let mut s = FixStream::new(Datum::FirstGoodFix, FixOptions::default()).unwrap();
    let mut bad = fix(51.0, 5.0, 10.0);
    bad.status = STATUS_NO_FIX;
    assert!(s.push(&bad).is_none());
    assert!(s.push(&fix(f64::NAN, 5.0, 10.0)).is_none());
    assert!(s.frame().is_none());
    let first = s.push(&fix(51.0, 5.0, 10.0)).unwrap();
    assert!(first.position.norm() < 1e-9);
    let g = s.frame().unwrap().datum();
    assert_eq!((g.lat_deg, g.lon_deg, g.alt_m), (51.0, 5.0, 10.0));
    let mut unknown = fix(51.0, 5.0001, 10.0);
    unknown.position_covariance_type = covariance_type::UNKNOWN;
    let u = s.push(&unknown).unwrap();
    // 1e-4° of longitude at 51° ≈ 7.0198 m east (N·cos φ·Δλ).
    assert_relative_eq!(u.position.x, 7.0198, epsilon = 2e-3);
    assert!(s.push(&fix(53.0, 5.0, 10.0)).is_none()); // ~222 km away
    assert_eq!(s.seen, 5);
    assert_eq!(s.skipped_total(), 3);
    assert_eq!(s.skipped["status < 0 (no fix)"], 1);
    assert_eq!(s.skipped["too far from the datum"], 1);
    assert_eq!(s.unknown_covariance, 1);
}
