//! WGS-84 geodesy: geodetic ↔ ECEF ↔ local ENU, UTM/UPS, and GNSS fixes in a local frame.
//!
//! Ellipsoid: a = 6 378 137 m, f = 1/298.257223563, e² = f(2 − f).
//!
//! - **ECEF** (geocentric): with N(φ) = a / √(1 − e² sin²φ),
//!   X = (N + h) cos φ cos λ, Y = (N + h) cos φ sin λ, Z = (N(1 − e²) + h) sin φ.
//!   The inverse iterates φ ← atan2(Z + e² N sin φ, p), p = √(X² + Y²), and takes
//!   h = p cos φ + Z sin φ − a √(1 − e² sin²φ), which is well conditioned at the poles too.
//! - **Local ENU** about a datum (φ₀, λ₀, h₀): d = P − P₀ rotated by
//!   `enu_from_ecef(φ₀, λ₀)` (rows east, north, up of the ellipsoid normal at the datum).
//! - **UTM**: transverse Mercator by Krüger's series to sixth order in n = f/(2 − f)
//!   (accurate to well below a millimetre inside a zone), k₀ = 0.9996, false easting 500 km,
//!   false northing 0 (north) or 10 000 km (south), the standard zone with the Norway and
//!   Svalbard exceptions, and the meridian convergence γ (bearing of grid north clockwise from
//!   true north: a true ENU heading ψ is the grid heading ψ + γ). **UPS** (zone 0) above 84° N and
//!   below 80° S: polar stereographic, k₀ = 0.994, false origin 2 000 km.
//! - **NavSatFix → local ENU**: [`LocalEnu::fix_to_enu`] validates a `sensor_msgs/NavSatFix`,
//!   converts it and turns its `position_covariance` into a 3×3 ENU covariance by its type
//!   ([`FixCovarianceSource`]), or gives a typed [`FixRejection`].
//!
//! Angles in the public API are degrees where a NavSatFix carries degrees (latitude,
//! longitude) and radians elsewhere (convergence).

use crate::msg::NavSatFix;
use nalgebra::{Matrix3, Vector3};

/// WGS-84 semi-major axis (m).
pub const WGS84_A: f64 = 6_378_137.0;
/// WGS-84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// WGS-84 first eccentricity squared, f(2 − f).
pub const WGS84_E2: f64 = WGS84_F * (2.0 - WGS84_F);

/// UTM central scale factor.
const UTM_K0: f64 = 0.9996;
/// UPS central scale factor.
const UPS_K0: f64 = 0.994;

/// Errors of the projections (inputs outside their domain).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeodesyError {
    #[error("latitude {0}° is outside [-90, 90]")]
    Latitude(f64),
    #[error("longitude {0}° is outside [-180, 180]")]
    Longitude(f64),
    #[error("coordinate is not finite")]
    NotFinite,
    #[error("UTM zone {0} does not exist (1..=60, 0 = UPS)")]
    Zone(u8),
    #[error(
        "point is {0:.1}° of longitude from the central meridian of the forced zone (at most 60°)"
    )]
    TooFarFromMeridian(f64),
    #[error(
        "projected point (E {easting:.1} m, N {northing:.1} m) is outside the zone's allowed range"
    )]
    OutOfRange { easting: f64, northing: f64 },
}

/// A geodetic position: latitude and longitude in degrees, ellipsoidal height in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geodetic {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}

fn check_lat_lon(lat_deg: f64, lon_deg: f64) -> Result<(), GeodesyError> {
    if !lat_deg.is_finite() || !lon_deg.is_finite() {
        return Err(GeodesyError::NotFinite);
    }
    if lat_deg.abs() > 90.0 {
        return Err(GeodesyError::Latitude(lat_deg));
    }
    if lon_deg.abs() > 180.0 {
        return Err(GeodesyError::Longitude(lon_deg));
    }
    Ok(())
}

/// Prime-vertical radius of curvature N(φ).
fn prime_vertical_radius(sin_lat: f64) -> f64 {
    WGS84_A / (1.0 - WGS84_E2 * sin_lat * sin_lat).sqrt()
}

/// ECEF position (m) of a geodetic point.
pub fn ecef_from_wgs84(lat_deg: f64, lon_deg: f64, alt_m: f64) -> Vector3<f64> {
    let (sp, cp) = lat_deg.to_radians().sin_cos();
    let (sl, cl) = lon_deg.to_radians().sin_cos();
    let n = prime_vertical_radius(sp);
    Vector3::new(
        (n + alt_m) * cp * cl,
        (n + alt_m) * cp * sl,
        (n * (1.0 - WGS84_E2) + alt_m) * sp,
    )
}

/// Geodetic position of an ECEF point (fixed-point iteration on latitude, converged to
/// about 1e-14 rad within a few steps for any point outside the Earth's core).
pub fn wgs84_from_ecef(ecef: &Vector3<f64>) -> Geodetic {
    let p = ecef.x.hypot(ecef.y);
    let lon = ecef.y.atan2(ecef.x);
    let mut lat = ecef.z.atan2(p * (1.0 - WGS84_E2));
    for _ in 0..20 {
        let s = lat.sin();
        let n = prime_vertical_radius(s);
        let next = (ecef.z + WGS84_E2 * n * s).atan2(p);
        let done = (next - lat).abs() < 1e-15;
        lat = next;
        if done {
            break;
        }
    }
    let (s, c) = lat.sin_cos();
    let alt = p * c + ecef.z * s - WGS84_A * (1.0 - WGS84_E2 * s * s).sqrt();
    Geodetic {
        lat_deg: lat.to_degrees(),
        lon_deg: lon.to_degrees(),
        alt_m: alt,
    }
}

/// Rotation taking ECEF vectors into the ENU frame at (lat, lon): rows = east, north, up.
pub fn enu_from_ecef(lat_deg: f64, lon_deg: f64) -> Matrix3<f64> {
    let (sp, cp) = lat_deg.to_radians().sin_cos();
    let (sl, cl) = lon_deg.to_radians().sin_cos();
    Matrix3::new(-sl, cl, 0.0, -sp * cl, -sp * sl, cp, cp * cl, cp * sl, sp)
}

/// A local east-north-up frame about a datum (origin on the given height).
#[derive(Debug, Clone, PartialEq)]
pub struct LocalEnu {
    datum: Geodetic,
    origin_ecef: Vector3<f64>,
    enu_from_ecef: Matrix3<f64>,
}

impl LocalEnu {
    /// A frame about (lat, lon, alt); fails for non-finite or out-of-range coordinates.
    pub fn try_new(lat_deg: f64, lon_deg: f64, alt_m: f64) -> Result<Self, GeodesyError> {
        check_lat_lon(lat_deg, lon_deg)?;
        if !alt_m.is_finite() {
            return Err(GeodesyError::NotFinite);
        }
        Ok(Self {
            datum: Geodetic {
                lat_deg,
                lon_deg,
                alt_m,
            },
            origin_ecef: ecef_from_wgs84(lat_deg, lon_deg, alt_m),
            enu_from_ecef: enu_from_ecef(lat_deg, lon_deg),
        })
    }

    /// A frame about (lat, lon, alt).
    ///
    /// # Panics
    /// When the coordinates are not finite or out of range (use [`LocalEnu::try_new`] for
    /// untrusted input).
    pub fn new(lat_deg: f64, lon_deg: f64, alt_m: f64) -> Self {
        Self::try_new(lat_deg, lon_deg, alt_m).expect("valid datum")
    }

    /// The datum.
    pub fn datum(&self) -> Geodetic {
        self.datum
    }

    /// ENU position (m) of a geodetic point.
    pub fn enu_from_wgs84(&self, lat_deg: f64, lon_deg: f64, alt_m: f64) -> Vector3<f64> {
        self.enu_from_ecef * (ecef_from_wgs84(lat_deg, lon_deg, alt_m) - self.origin_ecef)
    }

    /// Geodetic position of an ENU point (the inverse of [`LocalEnu::enu_from_wgs84`]).
    pub fn wgs84_from_enu(&self, enu: &Vector3<f64>) -> Geodetic {
        wgs84_from_ecef(&(self.origin_ecef + self.enu_from_ecef.transpose() * enu))
    }

    /// Rotation taking vectors of the ENU frame at (lat, lon) into this frame's axes
    /// (identity at the datum; differs by the convergence of the normals elsewhere).
    pub fn rotation_from_enu_at(&self, lat_deg: f64, lon_deg: f64) -> Matrix3<f64> {
        self.enu_from_ecef * enu_from_ecef(lat_deg, lon_deg).transpose()
    }
}

/// A UTM (zone 1–60) or UPS (zone 0) position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Utm {
    /// 1..=60, or 0 for UPS.
    pub zone: u8,
    /// Northern hemisphere (−0.0 latitude counts as south, as GeographicLib does).
    pub north: bool,
    pub easting: f64,
    pub northing: f64,
    /// Meridian convergence (rad): bearing of grid north clockwise from true north.
    pub convergence_rad: f64,
}

/// The standard UTM zone of a point (0 = UPS), with the Norway and Svalbard exceptions.
pub fn standard_utm_zone(lat_deg: f64, lon_deg: f64) -> u8 {
    if !(-80.0..84.0).contains(&lat_deg) {
        return 0;
    }
    let mut lon = (lon_deg + 180.0).rem_euclid(360.0) - 180.0;
    if lon >= 180.0 {
        lon -= 360.0;
    }
    let ilon = lon.floor() as i32;
    let mut zone = (ilon + 186).div_euclid(6);
    let band = (((lat_deg.floor() as i32) + 80).div_euclid(8) - 10).clamp(-10, 9);
    if band == 7 && zone == 31 && ilon >= 3 {
        zone = 32;
    } else if band == 9 && (0..42).contains(&ilon) {
        zone = 2 * (ilon + 183).div_euclid(12) + 1;
    }
    zone as u8
}

/// The MGRS latitude band letter of a latitude in the UTM range (−80° ≤ lat < 84°).
pub fn utm_band_letter(lat_deg: f64) -> char {
    let band = (((lat_deg.floor() as i32) + 80).div_euclid(8) - 10).clamp(-10, 9);
    b"CDEFGHJKLMNPQRSTUVWX"[(band + 10) as usize] as char
}

struct Kruger {
    /// A·k₀: the rectifying radius times the scale factor.
    ak0: f64,
    alpha: [f64; 6],
    beta: [f64; 6],
}

fn kruger() -> Kruger {
    let n = WGS84_F / (2.0 - WGS84_F);
    let n2 = n * n;
    let n3 = n2 * n;
    let n4 = n3 * n;
    let n5 = n4 * n;
    let n6 = n5 * n;
    let a_rect = WGS84_A / (1.0 + n) * (1.0 + n2 / 4.0 + n4 / 64.0 + n6 / 256.0);
    let alpha = [
        n / 2.0 - 2.0 * n2 / 3.0 + 5.0 * n3 / 16.0 + 41.0 * n4 / 180.0 - 127.0 * n5 / 288.0
            + 7891.0 * n6 / 37800.0,
        13.0 * n2 / 48.0 - 3.0 * n3 / 5.0 + 557.0 * n4 / 1440.0 + 281.0 * n5 / 630.0
            - 1_983_433.0 * n6 / 1_935_360.0,
        61.0 * n3 / 240.0 - 103.0 * n4 / 140.0
            + 15061.0 * n5 / 26880.0
            + 167_603.0 * n6 / 181_440.0,
        49561.0 * n4 / 161_280.0 - 179.0 * n5 / 168.0 + 6_601_661.0 * n6 / 7_257_600.0,
        34729.0 * n5 / 80640.0 - 3_418_889.0 * n6 / 1_995_840.0,
        212_378_941.0 * n6 / 319_334_400.0,
    ];
    let beta = [
        n / 2.0 - 2.0 * n2 / 3.0 + 37.0 * n3 / 96.0 - n4 / 360.0 - 81.0 * n5 / 512.0
            + 96199.0 * n6 / 604_800.0,
        n2 / 48.0 + n3 / 15.0 - 437.0 * n4 / 1440.0 + 46.0 * n5 / 105.0
            - 1_118_711.0 * n6 / 3_870_720.0,
        17.0 * n3 / 480.0 - 37.0 * n4 / 840.0 - 209.0 * n5 / 4480.0 + 5569.0 * n6 / 90720.0,
        4397.0 * n4 / 161_280.0 - 11.0 * n5 / 504.0 - 830_251.0 * n6 / 7_257_600.0,
        4583.0 * n5 / 161_280.0 - 108_847.0 * n6 / 3_991_680.0,
        20_648_693.0 * n6 / 638_668_800.0,
    ];
    Kruger {
        ak0: a_rect * UTM_K0,
        alpha,
        beta,
    }
}

/// tan of the conformal latitude from tan of the geodetic latitude.
fn conformal_tan(tau: f64) -> f64 {
    let e = WGS84_E2.sqrt();
    let sigma = (e * (e * tau / (1.0 + tau * tau).sqrt()).atanh()).sinh();
    tau * (1.0 + sigma * sigma).sqrt() - sigma * (1.0 + tau * tau).sqrt()
}

/// tan of the geodetic latitude from tan of the conformal latitude (Newton's method).
fn geodetic_tan(tau_c: f64) -> f64 {
    let e2m = 1.0 - WGS84_E2;
    let mut tau = tau_c / e2m;
    let tol = 1.49e-9 * tau_c.abs().max(1.0);
    for _ in 0..8 {
        let tc = conformal_tan(tau);
        let dtau = (tau_c - tc) * (1.0 + e2m * tau * tau)
            / (e2m * (1.0 + tau * tau).sqrt() * (1.0 + tc * tc).sqrt());
        tau += dtau;
        if dtau.abs() < tol {
            break;
        }
    }
    tau
}

/// Projects a point to UTM/UPS: the standard zone when `zone` is `None`, else the given zone
/// (as a zone forced by navsat_transform's `setUTMZone` or the datum's zone).
pub fn utm_from_wgs84(lat_deg: f64, lon_deg: f64, zone: Option<u8>) -> Result<Utm, GeodesyError> {
    check_lat_lon(lat_deg, lon_deg)?;
    let zone = zone.unwrap_or_else(|| standard_utm_zone(lat_deg, lon_deg));
    if zone > 60 {
        return Err(GeodesyError::Zone(zone));
    }
    let north = !lat_deg.is_sign_negative();
    if zone == 0 {
        return ups_forward(lat_deg, lon_deg, north);
    }
    let lon0 = 6.0 * f64::from(zone) - 183.0;
    let dlon_deg = (lon_deg - lon0 + 180.0).rem_euclid(360.0) - 180.0;
    if dlon_deg.abs() > 60.0 {
        return Err(GeodesyError::TooFarFromMeridian(dlon_deg));
    }
    let lat_sign = if lat_deg < 0.0 { -1.0 } else { 1.0 };
    let lon_sign = if dlon_deg < 0.0 { -1.0 } else { 1.0 };
    let phi = lat_deg.abs().to_radians();
    let dlam = dlon_deg.abs().to_radians();
    let k = kruger();
    let (sl, cl) = dlam.sin_cos();
    let tau_c = if lat_deg.abs() == 90.0 {
        f64::INFINITY
    } else {
        conformal_tan(phi.tan())
    };
    let (xip, etap) = if tau_c.is_infinite() {
        (std::f64::consts::FRAC_PI_2, 0.0)
    } else {
        (tau_c.atan2(cl), (sl / tau_c.hypot(cl)).asinh())
    };
    let (mut xi, mut eta) = (xip, etap);
    let (mut pp, mut qp) = (1.0, 0.0);
    for (j, a) in k.alpha.iter().enumerate() {
        let m = 2.0 * (j as f64 + 1.0);
        let (s, c) = (m * xip).sin_cos();
        let (sh, ch) = ((m * etap).sinh(), (m * etap).cosh());
        xi += a * s * ch;
        eta += a * c * sh;
        pp += m * a * c * ch;
        qp += m * a * s * sh;
    }
    let gamma = if tau_c.is_infinite() {
        dlam
    } else {
        (tau_c * sl).atan2(cl * (1.0 + tau_c * tau_c).sqrt())
    } + qp.atan2(pp);
    let easting = 500_000.0 + k.ak0 * eta * lon_sign;
    let northing = if north { 0.0 } else { 10_000_000.0 } + k.ak0 * xi * lat_sign;
    let in_range = (0.0..=1_000_000.0).contains(&easting)
        && if north {
            (-9_100_000.0..=9_600_000.0).contains(&northing)
        } else {
            (900_000.0..=19_600_000.0).contains(&northing)
        };
    if !in_range {
        return Err(GeodesyError::OutOfRange { easting, northing });
    }
    Ok(Utm {
        zone,
        north,
        easting,
        northing,
        convergence_rad: gamma * lat_sign * lon_sign,
    })
}

/// Reverse UTM/UPS: (latitude, longitude) in degrees.
pub fn wgs84_from_utm(
    zone: u8,
    north: bool,
    easting: f64,
    northing: f64,
) -> Result<(f64, f64), GeodesyError> {
    if !easting.is_finite() || !northing.is_finite() {
        return Err(GeodesyError::NotFinite);
    }
    if zone > 60 {
        return Err(GeodesyError::Zone(zone));
    }
    if zone == 0 {
        return Ok(ups_reverse(north, easting, northing));
    }
    let k = kruger();
    let xi_s = (northing - if north { 0.0 } else { 10_000_000.0 }) / k.ak0;
    let eta_s = (easting - 500_000.0) / k.ak0;
    let (xi_sign, eta_sign) = (xi_s.signum(), eta_s.signum());
    let (xi, eta) = (xi_s.abs(), eta_s.abs());
    let (mut xip, mut etap) = (xi, eta);
    for (j, b) in k.beta.iter().enumerate() {
        let m = 2.0 * (j as f64 + 1.0);
        let (s, c) = (m * xi).sin_cos();
        xip -= b * s * (m * eta).cosh();
        etap -= b * c * (m * eta).sinh();
    }
    let (sx, cx) = xip.sin_cos();
    let sh = etap.sinh();
    let dlam = sh.atan2(cx);
    let tau_c = sx / sh.hypot(cx);
    let lat = geodetic_tan(tau_c).atan().to_degrees() * xi_sign;
    let lon0 = 6.0 * f64::from(zone) - 183.0;
    let mut lon = lon0 + dlam.to_degrees() * eta_sign;
    if lon > 180.0 {
        lon -= 360.0;
    } else if lon < -180.0 {
        lon += 360.0;
    }
    Ok((lat, lon))
}

/// (2 k₀ a / c) of the polar stereographic projection, c = (1 − f)·exp(e·atanh e).
fn ups_scale() -> f64 {
    let e = WGS84_E2.sqrt();
    let c = (1.0 - WGS84_F) * (e * e.atanh()).exp();
    2.0 * UPS_K0 * WGS84_A / c
}

fn ups_forward(lat_deg: f64, lon_deg: f64, north: bool) -> Result<Utm, GeodesyError> {
    let phi = if north { lat_deg } else { -lat_deg }.to_radians();
    let tau_c = if phi >= std::f64::consts::FRAC_PI_2 {
        f64::INFINITY
    } else {
        conformal_tan(phi.tan())
    };
    let rho = if tau_c.is_infinite() {
        0.0
    } else {
        ups_scale() * ((1.0 + tau_c * tau_c).sqrt() - tau_c)
    };
    let lam = lon_deg.to_radians();
    let easting = 2_000_000.0 + rho * lam.sin();
    let northing = if north {
        2_000_000.0 - rho * lam.cos()
    } else {
        2_000_000.0 + rho * lam.cos()
    };
    let (lo, hi) = if north {
        (1_200_000.0, 2_800_000.0)
    } else {
        (700_000.0, 3_300_000.0)
    };
    if !(lo..=hi).contains(&easting) || !(lo..=hi).contains(&northing) {
        return Err(GeodesyError::OutOfRange { easting, northing });
    }
    Ok(Utm {
        zone: 0,
        north,
        easting,
        northing,
        convergence_rad: if north { lam } else { -lam },
    })
}

fn ups_reverse(north: bool, easting: f64, northing: f64) -> (f64, f64) {
    let x = easting - 2_000_000.0;
    let y = northing - 2_000_000.0;
    let rho = x.hypot(y);
    let k = ups_scale();
    let tau_c = if rho == 0.0 {
        f64::INFINITY
    } else {
        (k / rho - rho / k) / 2.0
    };
    let lat = if tau_c.is_infinite() {
        90.0
    } else {
        geodetic_tan(tau_c).atan().to_degrees()
    };
    let lon = if north { x.atan2(-y) } else { x.atan2(y) }.to_degrees();
    (if north { lat } else { -lat }, lon)
}

/// `sensor_msgs/NavSatStatus` value meaning "no fix".
pub const STATUS_NO_FIX: i8 = -1;

/// The meaning of `position_covariance_type` (sensor_msgs/NavSatFix).
pub mod covariance_type {
    pub const UNKNOWN: u8 = 0;
    pub const APPROXIMATED: u8 = 1;
    pub const DIAGONAL_KNOWN: u8 = 2;
    pub const KNOWN: u8 = 3;
}

/// Where the covariance of an [`EnuFix`] came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FixCovarianceSource {
    /// Type KNOWN: the full matrix as given.
    Known,
    /// Type APPROXIMATED: the full matrix as given (an approximation by the receiver).
    Approximated,
    /// Type DIAGONAL_KNOWN: the diagonal only.
    DiagonalKnown,
    /// Type UNKNOWN (or a value outside 0..=3): [`FixOptions::unknown_covariance`] was used.
    /// Callers should warn: the receiver gave no accuracy.
    UnknownDefault,
}

/// Why a NavSatFix was not converted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FixRejection {
    #[error("status {0} < 0 (no fix)")]
    NoFix(i8),
    #[error("{field} is not finite ({value})")]
    NotFinite { field: &'static str, value: f64 },
    #[error("latitude {0}° is outside [-90, 90]")]
    Latitude(f64),
    #[error("longitude {0}° is outside [-180, 180]")]
    Longitude(f64),
    #[error(
        "fix is {distance_m:.0} m from the datum (limit {limit_m:.0} m): wrong datum or a bad fix"
    )]
    TooFarFromDatum { distance_m: f64, limit_m: f64 },
    #[error("position_covariance entry {index} is not finite")]
    Covariance { index: usize },
}

impl FixRejection {
    /// A short, stable name of the reason (for counting skips).
    pub fn kind(&self) -> &'static str {
        match self {
            FixRejection::NoFix(_) => "status < 0 (no fix)",
            FixRejection::NotFinite { .. } => "latitude/longitude/altitude not finite",
            FixRejection::Latitude(_) => "latitude beyond ±90°",
            FixRejection::Longitude(_) => "longitude beyond ±180°",
            FixRejection::TooFarFromDatum { .. } => "too far from the datum",
            FixRejection::Covariance { .. } => "covariance not finite",
        }
    }
}

/// Options of [`LocalEnu::fix_to_enu`].
#[derive(Debug, Clone, PartialEq)]
pub struct FixOptions {
    /// Fixes farther than this from the datum (m, 3-D) are rejected.
    pub max_datum_distance_m: f64,
    /// ENU covariance used for fixes of UNKNOWN covariance type.
    pub unknown_covariance: Matrix3<f64>,
}

/// Default σ (m) horizontally for fixes without a covariance: a plain single-frequency
/// receiver's typical error.
pub const UNKNOWN_FIX_SIGMA_HORIZONTAL_M: f64 = 5.0;
/// Default σ (m) vertically for fixes without a covariance.
pub const UNKNOWN_FIX_SIGMA_VERTICAL_M: f64 = 10.0;
/// Default [`FixOptions::max_datum_distance_m`] (m).
pub const DEFAULT_MAX_DATUM_DISTANCE_M: f64 = 100_000.0;
/// Smallest variance a fix covariance keeps on its diagonal (as robot_localization clamps).
pub const MIN_VARIANCE: f64 = 1e-9;

impl Default for FixOptions {
    fn default() -> Self {
        let h = UNKNOWN_FIX_SIGMA_HORIZONTAL_M.powi(2);
        let v = UNKNOWN_FIX_SIGMA_VERTICAL_M.powi(2);
        Self {
            max_datum_distance_m: DEFAULT_MAX_DATUM_DISTANCE_M,
            unknown_covariance: Matrix3::from_diagonal(&Vector3::new(h, h, v)),
        }
    }
}

/// A fix in a local ENU frame.
#[derive(Debug, Clone, PartialEq)]
pub struct EnuFix {
    pub stamp_ns: i64,
    /// Antenna position in the local ENU frame (m).
    pub position: Vector3<f64>,
    /// Position covariance in the local ENU frame (m²), diagonal at least [`MIN_VARIANCE`].
    pub covariance: Matrix3<f64>,
    pub covariance_source: FixCovarianceSource,
}

/// Checks the parts of a fix that do not depend on a datum: status, finiteness, ranges and a
/// finite covariance. A fix passing this can serve as a datum.
pub fn check_fix(fix: &NavSatFix) -> Result<(), FixRejection> {
    if fix.status < 0 {
        return Err(FixRejection::NoFix(fix.status));
    }
    for (field, value) in [
        ("latitude", fix.latitude),
        ("longitude", fix.longitude),
        ("altitude", fix.altitude),
    ] {
        if !value.is_finite() {
            return Err(FixRejection::NotFinite { field, value });
        }
    }
    if fix.latitude.abs() > 90.0 {
        return Err(FixRejection::Latitude(fix.latitude));
    }
    if fix.longitude.abs() > 180.0 {
        return Err(FixRejection::Longitude(fix.longitude));
    }
    if fix.position_covariance_type != covariance_type::UNKNOWN
        && let Some(index) = fix.position_covariance.iter().position(|v| !v.is_finite())
    {
        // nalgebra iterates column-major; report the row-major wire index.
        let (c, r) = (index / 3, index % 3);
        return Err(FixRejection::Covariance { index: r * 3 + c });
    }
    Ok(())
}

/// The covariance of a fix in its own ENU frame, by its type, with every diagonal entry made
/// non-negative and at least [`MIN_VARIANCE`] (|σ²|, then max(·, 1e-9), as robot_localization
/// treats variances).
pub fn fix_covariance(fix: &NavSatFix, opts: &FixOptions) -> (Matrix3<f64>, FixCovarianceSource) {
    let (mut cov, source) = match fix.position_covariance_type {
        covariance_type::KNOWN => (fix.position_covariance, FixCovarianceSource::Known),
        covariance_type::APPROXIMATED => {
            (fix.position_covariance, FixCovarianceSource::Approximated)
        }
        covariance_type::DIAGONAL_KNOWN => (
            Matrix3::from_diagonal(&fix.position_covariance.diagonal()),
            FixCovarianceSource::DiagonalKnown,
        ),
        _ => (opts.unknown_covariance, FixCovarianceSource::UnknownDefault),
    };
    for i in 0..3 {
        cov[(i, i)] = cov[(i, i)].abs().max(MIN_VARIANCE);
    }
    (cov, source)
}

impl LocalEnu {
    /// A frame about a fix that passes [`check_fix`] (the "first good fix" datum).
    pub fn from_fix(fix: &NavSatFix) -> Result<Self, FixRejection> {
        check_fix(fix)?;
        Ok(Self::new(fix.latitude, fix.longitude, fix.altitude))
    }

    /// Validates a fix and converts it into this frame: position of the antenna and its
    /// covariance rotated from the fix's own ENU axes into this frame's.
    pub fn fix_to_enu(&self, fix: &NavSatFix, opts: &FixOptions) -> Result<EnuFix, FixRejection> {
        check_fix(fix)?;
        let position = self.enu_from_wgs84(fix.latitude, fix.longitude, fix.altitude);
        let distance_m = position.norm();
        if distance_m > opts.max_datum_distance_m {
            return Err(FixRejection::TooFarFromDatum {
                distance_m,
                limit_m: opts.max_datum_distance_m,
            });
        }
        let (cov_local, covariance_source) = fix_covariance(fix, opts);
        let r = self.rotation_from_enu_at(fix.latitude, fix.longitude);
        let mut covariance = r * cov_local * r.transpose();
        covariance = (covariance + covariance.transpose()) * 0.5;
        Ok(EnuFix {
            stamp_ns: fix.header.stamp_ns,
            position,
            covariance,
            covariance_source,
        })
    }
}

/// Where the local frame of a [`FixStream`] is anchored.
#[derive(Debug, Clone, PartialEq)]
pub enum Datum {
    /// The first fix that passes [`check_fix`] (its latitude, longitude and altitude).
    FirstGoodFix,
    /// A given point.
    Fixed(Geodetic),
}

/// Converts a stream of fixes into one local ENU frame, counting what it skips.
#[derive(Debug, Clone)]
pub struct FixStream {
    datum: Datum,
    enu: Option<LocalEnu>,
    opts: FixOptions,
    /// Fixes seen.
    pub seen: u64,
    /// Skipped fixes by [`FixRejection::kind`].
    pub skipped: std::collections::BTreeMap<&'static str, u64>,
    /// Converted fixes whose covariance type was UNKNOWN (the default covariance was used).
    pub unknown_covariance: u64,
}

impl FixStream {
    /// A stream anchored at `datum`; fails when a fixed datum is invalid.
    pub fn new(datum: Datum, opts: FixOptions) -> Result<Self, GeodesyError> {
        let enu = match &datum {
            Datum::FirstGoodFix => None,
            Datum::Fixed(g) => Some(LocalEnu::try_new(g.lat_deg, g.lon_deg, g.alt_m)?),
        };
        Ok(Self {
            datum,
            enu,
            opts,
            seen: 0,
            skipped: Default::default(),
            unknown_covariance: 0,
        })
    }

    /// The local frame, once anchored.
    pub fn frame(&self) -> Option<&LocalEnu> {
        self.enu.as_ref()
    }

    /// How the stream is anchored.
    pub fn datum(&self) -> &Datum {
        &self.datum
    }

    /// Converts one fix; `None` (and a count under its reason) when it is rejected.
    pub fn push(&mut self, fix: &NavSatFix) -> Option<EnuFix> {
        self.seen += 1;
        let out = match &self.enu {
            Some(enu) => enu.fix_to_enu(fix, &self.opts),
            None => LocalEnu::from_fix(fix).and_then(|enu| {
                let out = enu.fix_to_enu(fix, &self.opts);
                self.enu = Some(enu);
                out
            }),
        };
        match out {
            Ok(f) => {
                if f.covariance_source == FixCovarianceSource::UnknownDefault {
                    self.unknown_covariance += 1;
                }
                Some(f)
            }
            Err(e) => {
                *self.skipped.entry(e.kind()).or_insert(0) += 1;
                None
            }
        }
    }

    /// Total skipped fixes.
    pub fn skipped_total(&self) -> u64 {
        self.skipped.values().sum()
    }
}

#[cfg(test)]
mod tests;
