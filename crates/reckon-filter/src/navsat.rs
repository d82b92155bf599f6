//! robot_localization's `navsat_transform_node` over recorded messages, free of I/O: GNSS fixes
//! (`sensor_msgs/NavSatFix`) in, the `odometry/gps` messages rl's EKF would fuse out.
//!
//! **The transform T** (cartesian earth frame → the filter's world frame) is computed once, on
//! a timer tick after a good fix, a heading and a world pose are known:
//! - cartesian frame: UTM (zone of the datum fix, later fixes forced into it, as ROS 1 does) or
//!   local ENU about the datum on the ellipsoid (`use_local_cartesian`); the cartesian z of a
//!   fix is its raw altitude;
//! - heading θ = yaw(q_i) + δ + ω + γ, with q_i the IMU orientation (mount corrected rl's way:
//!   Euler angles minus the mount's, rotated by the mount yaw) or the odometry orientation
//!   (`use_odometry_yaw`), δ = `magnetic_declination_radians`, ω = `yaw_offset`, γ the UTM
//!   meridian convergence (0 in ENU);
//! - lever arm a = translation of base ← fix frame: P_r = P_g − R(roll_i, pitch_i, θ)·a;
//! - with the odometry yaw ψ_w and position p_w: p_world = p_w + Rz(ψ_w − θ)·(p_cart − P_r).
//!
//! A manual datum (`wait_for_datum` with `datum: [lat, lon, yaw]`) stands for a fix at
//! (lat, lon, 0) seen at the world origin with heading `yaw` (δ, ω and γ are added, no lever
//! arm). reckon also offers a heading from the course over ground ([`Heading::CourseOverGround`]):
//! T is the planar least-squares rigid fit of the fixes onto the filter's positions once the fixes
//! span a given distance, for recordings without a world-referenced heading.
//!
//! **Each later fix** becomes p = T·P_c − R(q_b)·a (q_b the latest world ← base orientation),
//! z = 0 with `zero_altitude`, covariance Rz(ψ_w − θ)·C·Rz(ψ_w − θ)ᵀ in the position block,
//! orientation identity, published on the next tick. With `publish_filtered_gps` a fix is
//! published only on a tick where odometry also arrived since the last one (rl's coupling).
//!
//! Where rl has bugs, reckon keeps the meaning instead: fixes are checked fully
//! (`reckon_core::geodesy::check_fix`: status < 0, non-finite or out-of-range values), the
//! covariance follows its type (UNKNOWN: a documented default, counted), a missing lever-arm
//! transform means no lever arm (rl publishes zeros), and fixes far from the datum are dropped.

use crate::config::{ConfigError, Value};
use crate::frames::FrameGraph;
use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector2, Vector3};
use reckon_core::geodesy::{self, FixOptions, LocalEnu, check_fix, fix_covariance, utm_from_wgs84};
use reckon_core::limits::{self, LimitError};
use reckon_core::msg::{Header, Imu, NavSatFix, Odometry, Pose, PoseWithCovariance};
use reckon_core::rotation::{normalize_quat, quat_from_rpy, rpy_from_quat, wrap_angle};
use std::collections::BTreeMap;

/// Where the heading that fixes T comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum Heading {
    /// The IMU's absolute orientation (rl default; yaw 0 = east).
    Imu,
    /// The orientation of the odometry (`use_odometry_yaw`).
    OdometryYaw,
    /// `wait_for_datum` with `datum: [lat_deg, lon_deg, yaw_rad]`.
    ManualDatum {
        lat_deg: f64,
        lon_deg: f64,
        yaw_rad: f64,
    },
    /// reckon: fit T to the fixes and the filter's positions once the fixes span this distance.
    CourseOverGround { min_distance_m: f64 },
}

/// The cartesian earth frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Projection {
    Utm,
    LocalEnu,
}

/// navsat_transform parameters, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct NavsatConfig {
    pub frequency_hz: f64,
    pub delay_s: f64,
    pub magnetic_declination_rad: f64,
    pub yaw_offset_rad: f64,
    pub zero_altitude: bool,
    pub publish_filtered_gps: bool,
    pub heading: Heading,
    pub projection: Projection,
    pub fix_options: FixOptions,
}

impl Default for NavsatConfig {
    /// rl's ROS 1 defaults.
    fn default() -> Self {
        Self {
            frequency_hz: 10.0,
            delay_s: 0.0,
            magnetic_declination_rad: 0.0,
            yaw_offset_rad: 0.0,
            zero_altitude: false,
            publish_filtered_gps: false,
            heading: Heading::Imu,
            projection: Projection::Utm,
            fix_options: FixOptions::default(),
        }
    }
}

/// Keys rl's navsat_transform reads that change nothing offline (TF broadcasting, TF waits).
const NO_EFFECT_KEYS: &[&str] = &[
    "broadcast_cartesian_transform",
    "broadcast_utm_transform",
    "broadcast_cartesian_transform_as_parent_frame",
    "broadcast_utm_transform_as_parent_frame",
    "transform_timeout",
    "cartesian_frame_id",
    "silent_tf_failure",
    "tf_prefix",
    "use_sim_time",
];

fn num(key: &str, v: &Value) -> Result<f64, ConfigError> {
    let x = match v {
        Value::Float(x) => *x,
        Value::Int(i) => *i as f64,
        _ => return Err(bad(key, v, "expected a number")),
    };
    if x.is_finite() {
        Ok(x)
    } else {
        Err(bad(key, v, "expected a finite number"))
    }
}

/// A number held to the shared limit table (`reckon_core::limits`) by `check`; the error
/// names the key, the value and the rule.
fn limited(
    key: &str,
    v: &Value,
    check: fn(&str, f64) -> Result<f64, LimitError>,
) -> Result<f64, ConfigError> {
    let x = num(key, v)?;
    check(key, x).map_err(|e| bad(key, v, &e.rule))
}

fn flag(key: &str, v: &Value) -> Result<bool, ConfigError> {
    match v {
        Value::Bool(b) => Ok(*b),
        _ => Err(bad(key, v, "expected true or false")),
    }
}

fn bad(key: &str, v: &Value, why: &str) -> ConfigError {
    ConfigError::Value {
        key: key.into(),
        value: v.to_string(),
        why: why.into(),
    }
}

impl NavsatConfig {
    /// Reads rl's navsat_transform parameter YAML (ROS 1 flat, under one namespace key, or
    /// ROS 2 `node: {ros__parameters: …}`); returns the config and warnings (unknown keys,
    /// keys without effect offline).
    pub fn from_rl_yaml(
        text: &str,
        node: Option<&str>,
    ) -> Result<(NavsatConfig, Vec<String>), ConfigError> {
        let v: Value = serde_saphyr::from_str(text).map_err(|e| ConfigError::Parse {
            format: "YAML",
            what: e.to_string(),
        })?;
        let params = crate::config::select_params(v, node)?;
        Self::resolve(&params)
    }

    fn resolve(p: &BTreeMap<String, Value>) -> Result<(NavsatConfig, Vec<String>), ConfigError> {
        let mut c = NavsatConfig::default();
        let mut warnings = Vec::new();
        let (mut use_odometry_yaw, mut wait_for_datum, mut datum) = (false, false, None);
        for (k, v) in p {
            match k.as_str() {
                // robot_localization caps its timer rates at 10 kHz, as the limit table does
                "frequency" => c.frequency_hz = limited(k, v, limits::rate_hz)?,
                "delay" => c.delay_s = limited(k, v, limits::span_s)?,
                "magnetic_declination_radians" => {
                    c.magnetic_declination_rad = limited(k, v, limits::angle_rad)?
                }
                "yaw_offset" => c.yaw_offset_rad = limited(k, v, limits::angle_rad)?,
                "zero_altitude" => c.zero_altitude = flag(k, v)?,
                "publish_filtered_gps" => c.publish_filtered_gps = flag(k, v)?,
                "use_odometry_yaw" => use_odometry_yaw = flag(k, v)?,
                "wait_for_datum" => wait_for_datum = flag(k, v)?,
                "use_local_cartesian" => {
                    if flag(k, v)? {
                        c.projection = Projection::LocalEnu;
                    }
                }
                "datum" => {
                    let Value::Seq(items) = v else {
                        return Err(bad(k, v, "expected [latitude_deg, longitude_deg, yaw_rad]"));
                    };
                    let vals = items
                        .iter()
                        .map(|x| num(k, x))
                        .collect::<Result<Vec<f64>, _>>()?;
                    if vals.len() < 3 {
                        return Err(bad(k, v, "expected [latitude_deg, longitude_deg, yaw_rad]"));
                    }
                    if vals.len() > 3 {
                        warnings.push(format!(
                            "datum: {} values, only latitude, longitude and yaw are used \
                             (altitude is 0, as in robot_localization)",
                            vals.len()
                        ));
                    }
                    if vals[0].abs() > 90.0 || vals[1].abs() > 180.0 {
                        return Err(bad(
                            k,
                            v,
                            "latitude must be in [-90, 90], longitude in [-180, 180]",
                        ));
                    }
                    if let Err(e) = limits::angle_rad("datum yaw", vals[2]) {
                        return Err(bad(k, v, &e.to_string()));
                    }
                    datum = Some((vals[0], vals[1], vals[2]));
                }
                "transform_timeout" => {
                    limited(k, v, limits::span_s)?;
                    warnings.push(format!(
                        "{k}: accepted, no effect offline (reckon publishes no TF)"
                    ));
                }
                key if NO_EFFECT_KEYS.contains(&key) => warnings.push(format!(
                    "{key}: accepted, no effect offline (reckon publishes no TF)"
                )),
                key => warnings.push(format!(
                    "unknown navsat_transform parameter '{key}' ignored (known: frequency, delay, \
                     magnetic_declination_radians, yaw_offset, zero_altitude, \
                     publish_filtered_gps, use_odometry_yaw, wait_for_datum, datum, \
                     use_local_cartesian)"
                )),
            }
        }
        c.heading = match (wait_for_datum, datum, use_odometry_yaw) {
            (true, Some((lat_deg, lon_deg, yaw_rad)), _) => Heading::ManualDatum {
                lat_deg,
                lon_deg,
                yaw_rad,
            },
            (true, None, _) => {
                return Err(ConfigError::Layout(
                    "wait_for_datum: true needs datum: [latitude_deg, longitude_deg, yaw_rad] \
                     (offline there is no datum service to wait for)"
                        .into(),
                ));
            }
            (false, d, true) => {
                if d.is_some() {
                    warnings.push("datum is used only with wait_for_datum: true".into());
                }
                Heading::OdometryYaw
            }
            (false, d, false) => {
                if d.is_some() {
                    warnings.push("datum is used only with wait_for_datum: true".into());
                }
                Heading::Imu
            }
        };
        Ok((c, warnings))
    }
}

/// The transform T, planar rotation about z plus a translation: p_world = Rz(yaw)·p + t.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianToWorld {
    pub yaw: f64,
    pub translation: Vector3<f64>,
}

impl CartesianToWorld {
    pub fn apply(&self, p: &Vector3<f64>) -> Vector3<f64> {
        rz(self.yaw) * p + self.translation
    }
}

fn rz(yaw: f64) -> Matrix3<f64> {
    let (s, c) = yaw.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

#[derive(Debug, Clone)]
struct CartesianDatum {
    /// P_g: the datum fix in cartesian coordinates (z = raw altitude).
    point: Vector3<f64>,
    zone: u8,
    convergence: f64,
    enu: Option<LocalEnu>,
}

#[derive(Debug, Clone)]
struct PendingFix {
    stamp_ns: i64,
    frame_id: String,
    cartesian: Vector3<f64>,
    covariance: Matrix3<f64>,
}

/// What happened to the inputs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NavsatCounts {
    pub fixes: u64,
    /// Fixes not used, by reason.
    pub skipped: BTreeMap<String, u64>,
    /// Fixes of UNKNOWN covariance type (the default covariance was used).
    pub unknown_covariance: u64,
    /// odometry/gps messages published.
    pub published: u64,
    /// Good fixes that arrived after T but were overwritten before a tick published them.
    pub superseded: u64,
}

/// The navsat_transform state machine.
pub struct Navsat {
    cfg: NavsatConfig,
    frames: FrameGraph,
    world_frame: String,
    base_frame: String,
    /// Odometry pose kept for T: position, orientation.
    odom_for_t: Option<(Vector3<f64>, UnitQuaternion<f64>)>,
    /// Latest world ← base orientation and position.
    odom_latest: Option<(Vector3<f64>, UnitQuaternion<f64>)>,
    odom_updated: bool,
    heading: Option<UnitQuaternion<f64>>,
    datum: Option<CartesianDatum>,
    fix: Option<PendingFix>,
    gps_updated: bool,
    transform: Option<CartesianToWorld>,
    next_tick_ns: Option<i64>,
    /// Course-over-ground pairs (world xy, cartesian xy).
    cog_pairs: Vec<(Vector2<f64>, Vector2<f64>)>,
    counts: NavsatCounts,
    warnings: Vec<String>,
}

impl Navsat {
    /// A node with `frames` for the IMU mount and the antenna lever arm.
    pub fn new(cfg: NavsatConfig, frames: FrameGraph) -> Self {
        let mut n = Navsat {
            cfg,
            frames,
            world_frame: "odom".into(),
            base_frame: "base_link".into(),
            odom_for_t: None,
            odom_latest: None,
            odom_updated: false,
            heading: None,
            datum: None,
            fix: None,
            gps_updated: false,
            transform: None,
            next_tick_ns: None,
            cog_pairs: Vec::new(),
            counts: NavsatCounts::default(),
            warnings: Vec::new(),
        };
        if let Heading::ManualDatum {
            lat_deg,
            lon_deg,
            yaw_rad,
        } = n.cfg.heading
        {
            if let Some(d) = n.cartesian_datum(lat_deg, lon_deg, 0.0) {
                n.datum = Some(d);
            }
            n.odom_for_t = Some((Vector3::zeros(), UnitQuaternion::identity()));
            n.heading = Some(quat_from_rpy(0.0, 0.0, yaw_rad));
        }
        n
    }

    /// Adds a static transform (mount, lever arm).
    pub fn add_transform(&mut self, t: &reckon_core::msg::TransformStamped) -> Result<(), String> {
        self.frames.insert(t)
    }

    pub fn config(&self) -> &NavsatConfig {
        &self.cfg
    }

    pub fn counts(&self) -> &NavsatCounts {
        &self.counts
    }

    /// Warnings collected (each once).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// T, once computed.
    pub fn transform(&self) -> Option<&CartesianToWorld> {
        self.transform.as_ref()
    }

    fn warn_once(&mut self, w: String) {
        if !self.warnings.contains(&w) {
            self.warnings.push(w);
        }
    }

    fn skip(&mut self, why: &str) {
        *self.counts.skipped.entry(why.to_string()).or_insert(0) += 1;
    }

    fn manual(&self) -> bool {
        matches!(self.cfg.heading, Heading::ManualDatum { .. })
    }

    fn cartesian_datum(&mut self, lat: f64, lon: f64, alt: f64) -> Option<CartesianDatum> {
        match self.cfg.projection {
            Projection::Utm => match utm_from_wgs84(lat, lon, None) {
                Ok(u) => Some(CartesianDatum {
                    point: Vector3::new(u.easting, u.northing, alt),
                    zone: u.zone,
                    convergence: u.convergence_rad,
                    enu: None,
                }),
                Err(e) => {
                    self.warn_once(format!("datum ({lat}, {lon}) cannot be projected: {e}"));
                    None
                }
            },
            Projection::LocalEnu => {
                let enu = LocalEnu::try_new(lat, lon, 0.0).ok()?;
                let p = enu.enu_from_wgs84(lat, lon, alt);
                Some(CartesianDatum {
                    point: Vector3::new(p.x, p.y, alt),
                    zone: 0,
                    convergence: 0.0,
                    enu: Some(enu),
                })
            }
        }
    }

    fn cartesian_of(&self, d: &CartesianDatum, f: &NavSatFix) -> Result<Vector3<f64>, String> {
        match &d.enu {
            Some(enu) => {
                let p = enu.enu_from_wgs84(f.latitude, f.longitude, f.altitude);
                Ok(Vector3::new(p.x, p.y, f.altitude))
            }
            None => utm_from_wgs84(f.latitude, f.longitude, Some(d.zone))
                .map(|u| Vector3::new(u.easting, u.northing, f.altitude))
                .map_err(|e| e.to_string()),
        }
    }

    /// The filter's output (rl's `odometry/filtered` input).
    pub fn on_odometry(&mut self, o: &Odometry) {
        if !o.header.frame_id.is_empty() {
            self.world_frame = o.header.frame_id.clone();
        }
        if !o.child_frame_id.is_empty() {
            self.base_frame = o.child_frame_id.clone();
        }
        let Some(q) = normalize_quat(&o.pose.pose.orientation) else {
            self.skip("odometry orientation not a valid quaternion");
            return;
        };
        let p = o.pose.pose.position;
        if !p.iter().all(|v| v.is_finite()) {
            self.skip("odometry position not finite");
            return;
        }
        if self.transform.is_none() && !self.manual() {
            self.odom_for_t = Some((p, q));
            if self.cfg.heading == Heading::OdometryYaw {
                self.heading = Some(q);
            }
        }
        self.odom_latest = Some((p, q));
        self.odom_updated = true;
    }

    /// An IMU message (read only while T is pending and the heading comes from the IMU).
    pub fn on_imu(&mut self, imu: &Imu) {
        if self.transform.is_some() || self.cfg.heading != Heading::Imu || self.odom_for_t.is_none()
        {
            return;
        }
        let Some(q) = normalize_quat(&imu.orientation) else {
            self.warn_once("IMU orientation is not a valid quaternion: ignored".into());
            return;
        };
        if imu.orientation_covariance[(0, 0)] == -1.0 {
            self.warn_once(
                "the IMU reports no orientation (orientation_covariance[0] = -1): navsat needs \
                 a world-referenced heading (use_odometry_yaw, or a datum)"
                    .into(),
            );
            return;
        }
        let Some(mount) = self.frames.lookup(&self.base_frame, &imu.header.frame_id) else {
            self.warn_once(format!(
                "no transform {} ← {}: IMU ignored (give --tf)",
                self.base_frame, imu.header.frame_id
            ));
            return;
        };
        let r = rpy_from_quat(&q);
        let m = rpy_from_quat(&mount.rotation);
        let a = [
            wrap_angle(r[0] - m[0]),
            wrap_angle(r[1] - m[1]),
            wrap_angle(r[2] - m[2]),
        ];
        let (s, c) = m[2].sin_cos();
        self.heading = Some(quat_from_rpy(
            c * a[0] - s * a[1],
            s * a[0] + c * a[1],
            a[2],
        ));
    }

    /// A GNSS fix.
    pub fn on_fix(&mut self, f: &NavSatFix) {
        self.counts.fixes += 1;
        if let Err(e) = check_fix(f) {
            self.skip(e.kind());
            return;
        }
        // rl: the latest good fix before T is the datum; the course-over-ground fit needs one
        // frame for all its pairs, so there the first good fix stays the datum.
        let cog = matches!(self.cfg.heading, Heading::CourseOverGround { .. });
        let reset = if cog {
            self.datum.is_none()
        } else {
            self.transform.is_none() && !self.manual()
        };
        if reset {
            match self.cartesian_datum(f.latitude, f.longitude, f.altitude) {
                Some(d) => self.datum = Some(d),
                None => {
                    self.skip("cannot be projected");
                    return;
                }
            }
        }
        let Some(d) = self.datum.clone() else {
            self.skip("no datum");
            return;
        };
        let cartesian = match self.cartesian_of(&d, f) {
            Ok(c) => c,
            Err(_) => {
                self.skip("cannot be projected into the datum's zone");
                return;
            }
        };
        let distance_m = (cartesian.xy() - d.point.xy()).norm();
        if distance_m > self.cfg.fix_options.max_datum_distance_m {
            self.skip(
                geodesy::FixRejection::TooFarFromDatum {
                    distance_m,
                    limit_m: 0.0,
                }
                .kind(),
            );
            return;
        }
        let (covariance, source) = fix_covariance(f, &self.cfg.fix_options);
        if source == geodesy::FixCovarianceSource::UnknownDefault {
            self.counts.unknown_covariance += 1;
        }
        if self.transform.is_none()
            && let Heading::CourseOverGround { .. } = self.cfg.heading
            && let Some((p, _)) = self.odom_latest
        {
            self.cog_pairs.push((p.xy(), cartesian.xy()));
        }
        if self.transform.is_some() && self.gps_updated {
            self.counts.superseded += 1;
        }
        self.fix = Some(PendingFix {
            stamp_ns: f.header.stamp_ns,
            frame_id: f.header.frame_id.clone(),
            cartesian,
            covariance,
        });
        self.gps_updated = true;
    }

    /// Lever arm: translation of base ← `frame` (none when the frame is the base or unknown).
    fn lever_arm(&mut self, frame: &str) -> Vector3<f64> {
        if frame.is_empty() {
            return Vector3::zeros();
        }
        match self.frames.lookup(&self.base_frame, frame) {
            Some(t) => t.translation.vector,
            None => {
                self.warn_once(format!(
                    "no transform {} ← {frame} (the GNSS antenna): fixes used without a lever \
                     arm (give --tf to correct it)",
                    self.base_frame
                ));
                Vector3::zeros()
            }
        }
    }

    fn try_compute_transform(&mut self) {
        if let Heading::CourseOverGround { min_distance_m } = self.cfg.heading {
            self.transform = fit_planar(&self.cog_pairs, min_distance_m).map(|(yaw, t)| {
                let z = self.odom_latest.map(|(p, _)| p.z).unwrap_or(0.0)
                    - self.datum.as_ref().map(|d| d.point.z).unwrap_or(0.0);
                CartesianToWorld {
                    yaw,
                    translation: Vector3::new(t.x, t.y, z),
                }
            });
            return;
        }
        let (Some((p_w, q_w)), Some(q_i), Some(d)) =
            (self.odom_for_t, self.heading, self.datum.clone())
        else {
            return;
        };
        if !self.manual() && self.fix.is_none() {
            return;
        }
        let r = rpy_from_quat(&q_i);
        let theta =
            r[2] + self.cfg.magnetic_declination_rad + self.cfg.yaw_offset_rad + d.convergence;
        let mut p_r = d.point;
        if !self.manual() {
            let frame = self
                .fix
                .as_ref()
                .map(|f| f.frame_id.clone())
                .unwrap_or_default();
            let a = self.lever_arm(&frame);
            let rot = quat_from_rpy(r[0], r[1], theta);
            p_r -= rot * a;
        }
        let psi_w = rpy_from_quat(&q_w)[2];
        let yaw = psi_w - theta;
        self.transform = Some(CartesianToWorld {
            yaw,
            translation: p_w - rz(yaw) * p_r,
        });
        // rl: the fix that was pending when T was computed is not published on this tick
        self.gps_updated = false;
    }

    fn publish(&mut self, t: &CartesianToWorld) -> Option<Odometry> {
        let fix = self.fix.clone()?;
        let mut g = t.apply(&fix.cartesian);
        if self.cfg.zero_altitude {
            g.z = 0.0;
        }
        let a = self.lever_arm(&fix.frame_id);
        let q_b = self
            .odom_latest
            .map(|(_, q)| q)
            .unwrap_or_else(UnitQuaternion::identity);
        let mut p = g - q_b * a;
        if self.cfg.zero_altitude {
            p.z = 0.0;
        }
        let r = rz(t.yaw);
        let c3 = r * fix.covariance * r.transpose();
        let mut cov = Matrix6::zeros();
        cov.fixed_view_mut::<3, 3>(0, 0).copy_from(&c3);
        self.counts.published += 1;
        Some(Odometry {
            header: Header {
                stamp_ns: fix.stamp_ns,
                frame_id: self.world_frame.clone(),
            },
            child_frame_id: String::new(),
            pose: PoseWithCovariance {
                pose: Pose {
                    position: p,
                    orientation: nalgebra::Quaternion::identity(),
                },
                covariance: cov,
            },
            twist: Default::default(),
        })
    }

    fn tick(&mut self) -> Option<Odometry> {
        let Some(t) = self.transform else {
            self.try_compute_transform();
            return None;
        };
        let mut out = None;
        if self.gps_updated && self.odom_updated {
            out = self.publish(&t);
            self.gps_updated = false;
        }
        if self.cfg.publish_filtered_gps && self.odom_updated {
            self.odom_updated = false;
        }
        out
    }

    /// Runs every timer tick up to `now_ns` (the record clock); returns the odometry/gps
    /// messages published. The first call starts the clock: ticks at start + delay + k/f.
    ///
    /// Inputs arrive only between two calls, and after `QUIET_AFTER_TICKS` ticks without an
    /// input a tick changes nothing (T is computed or still cannot be, the pending fix is
    /// published, the odometry flag is cleared), so the rest of a long gap between two records
    /// is stepped over in one step: the work is bounded by the inputs, not by the gap times the
    /// frequency. The clock saturates at the end of the `i64` nanosecond range.
    pub fn advance(&mut self, now_ns: i64) -> Vec<Odometry> {
        let period = (1e9 / self.cfg.frequency_hz).round().max(1.0) as i64;
        let next = *self.next_tick_ns.get_or_insert_with(|| {
            now_ns
                .saturating_add(reckon_core::time::s_to_ns(self.cfg.delay_s))
                .saturating_add(period)
        });
        let mut out = Vec::new();
        let mut t = next;
        let mut ticks = 0;
        while t <= now_ns {
            if ticks == QUIET_AFTER_TICKS {
                // every later tick up to now_ns is a no-op: step to the first one after it
                let skipped = (now_ns - t) / period + 1;
                t = t.saturating_add(skipped.saturating_mul(period));
                break;
            }
            out.extend(self.tick());
            ticks += 1;
            match t.checked_add(period) {
                Some(n) => t = n,
                None => {
                    t = i64::MAX;
                    break;
                }
            }
        }
        self.next_tick_ns = Some(t);
        out
    }
}

/// Ticks after which, without a new input, a tick changes nothing: the first computes T (or
/// publishes the pending fix), the second clears the odometry flag of `publish_filtered_gps`
/// after T was computed, the third finds nothing to do.
const QUIET_AFTER_TICKS: u32 = 3;

/// Planar rigid least-squares fit (rotation yaw, translation t) of cartesian points onto world
/// points, `world ≈ R(yaw)·cart + t`, once the cartesian points span `min_distance_m` from the
/// first one.
pub fn fit_planar(
    pairs: &[(Vector2<f64>, Vector2<f64>)],
    min_distance_m: f64,
) -> Option<(f64, Vector2<f64>)> {
    let first = pairs.first()?.1;
    if !pairs
        .iter()
        .any(|(_, c)| (c - first).norm() >= min_distance_m)
    {
        return None;
    }
    let n = pairs.len() as f64;
    let mw = pairs.iter().map(|p| p.0).sum::<Vector2<f64>>() / n;
    let mc = pairs.iter().map(|p| p.1).sum::<Vector2<f64>>() / n;
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for (w, c) in pairs {
        let (dw, dc) = (w - mw, c - mc);
        sxx += dc.dot(&dw);
        sxy += dc.x * dw.y - dc.y * dw.x;
    }
    let yaw = sxy.atan2(sxx);
    let (s, co) = yaw.sin_cos();
    let rot = nalgebra::Matrix2::new(co, -s, s, co);
    Some((yaw, mw - rot * mc))
}

#[cfg(test)]
mod tests;
