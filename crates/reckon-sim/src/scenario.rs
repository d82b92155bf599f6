//! Scenario files (DESIGN §4) and their validation.
//!
//! Every key has a default (the thesis vehicle); unknown keys are errors naming the key.
//! Extensions to DESIGN §4 (all optional): `description`; `[vehicle]` `cog_x_m`,
//! `cog_height_m`, `payload_x_m`, `payload_height_m`, `steer_rate_rps`,
//! `steer_time_constant_s`, `max_accel_mps2`, `max_decel_mps2`, `slip`; `[route]`
//! `end_s`, `closed`, `lookahead_m`, `max_lateral_accel_mps2`, commands with
//! `yaw_rate_rps` instead of `steer_rad`; `[imu]` `gyro_bias_correlation_s`,
//! `accel_bias_instability`, `accel_bias_correlation_s`, `gyro_quantization`,
//! `accel_quantization`, `orientation_noise_rad`; `[encoders]` `odometry` (mode of
//! `/odometry/wheel`); `[steering]` `gain_error`, `backlash_rad`; `[floor]`
//! `friction_patches = [{ x_min, x_max, y_min, y_max, friction }]` (odom frame, metres).
//!
//! For twins of real drives (all optional, absent = the behaviour above, byte for byte):
//! `[route]` waypoints `[x, y, speed_mps]` (a speed profile) or `[x, y, speed_mps, time_s]`
//! (a timetable: when the recorded vehicle passed the waypoint), `stops = [{ waypoint,
//! duration_s }]`, `lookahead_s`, `start_pose = [x, y, yaw]`; `[imu]` `gyro_bias_rps`,
//! `latency_s`, `gyro_sampling = "interval-mean"` (the mean rate over each sample interval);
//! `[gnss]` `correlation_s` (a Gauss–Markov fix error), `rest_correlation_s` (its correlation
//! time while the vehicle stands); `[encoders]` / `[steering]` `enabled`, `latency_s`; `[vehicle_bus]` (a
//! speed-only vehicle bus on `/odometry/wheel` instead of the encoders); `[gnss]`
//! `latency_s`, `[gnss.outliers]` (multipath bursts), `[gnss.reported_sigma]` (a σ reported
//! per fix that varies and that the fixes' error follows).

mod validate;

use reckon_vehicle::AckermannGeometry;
use reckon_vehicle::dynamics::{TyreKind, VehicleParams};
use reckon_vehicle::geometry::SteerAxle;
use reckon_vehicle::odometry::OdometryMode;
use serde::Deserialize;
use std::f64::consts::FRAC_PI_2;
use validate::{check_finite, check_pos};

/// Why a scenario was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// TOML syntax, unknown key or wrong type (the message names the key).
    #[error("{0}")]
    Parse(String),
    /// A value out of range.
    #[error("`{key}` = {value}: {reason}")]
    Invalid {
        key: String,
        value: String,
        reason: String,
    },
    /// An error in a scenario file.
    #[error("{path}: {inner}")]
    InFile {
        path: String,
        inner: Box<ScenarioError>,
    },
    /// Not a built-in name and not a readable file.
    #[error("scenario `{name}`: {reason}")]
    NotFound { name: String, reason: String },
}

fn invalid(key: &str, value: impl std::fmt::Display, reason: &str) -> ScenarioError {
    ScenarioError::Invalid {
        key: key.to_string(),
        value: value.to_string(),
        reason: reason.to_string(),
    }
}

/// A whole scenario.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    #[serde(default = "default_name")]
    pub name: String,
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub seed: u64,
    /// Explicit duration; `None` = the route's end (see [`Scenario::duration_s`]).
    #[serde(default)]
    pub duration_s: Option<f64>,
    #[serde(default)]
    pub vehicle: VehicleConfig,
    #[serde(default)]
    pub route: RouteConfig,
    #[serde(default)]
    pub imu: ImuConfig,
    #[serde(default)]
    pub encoders: EncoderConfig,
    #[serde(default)]
    pub steering: SteeringConfig,
    #[serde(default)]
    pub gnss: Option<GnssConfig>,
    #[serde(default)]
    pub truth: TruthConfig,
    #[serde(default)]
    pub floor: FloorConfig,
    /// A speed-only vehicle bus (no encoders): publishes `/odometry/wheel` instead of them.
    #[serde(default)]
    pub vehicle_bus: Option<VehicleBusConfig>,
}

fn default_name() -> String {
    "unnamed".into()
}

/// `[vehicle]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleConfig {
    pub wheel_radius_m: f64,
    pub track_m: f64,
    pub wheelbase_m: f64,
    pub mass_kg: f64,
    pub payload_kg: f64,
    pub max_steer_rad: f64,
    pub max_speed_mps: f64,
    #[serde(deserialize_with = "by_name")]
    pub steer_axle: SteerAxle,
    #[serde(deserialize_with = "by_name")]
    pub tyre: TyreKind,
    pub friction: f64,
    pub wheel_radius_error: [f64; 4],
    pub cog_x_m: Option<f64>,
    pub cog_height_m: f64,
    pub payload_x_m: Option<f64>,
    pub payload_height_m: f64,
    pub steer_rate_rps: f64,
    pub steer_time_constant_s: f64,
    pub max_accel_mps2: f64,
    pub max_decel_mps2: f64,
    pub slip: bool,
}

impl Default for VehicleConfig {
    fn default() -> Self {
        let p = VehicleParams::default();
        Self {
            wheel_radius_m: p.geometry.wheel_radius_m,
            track_m: p.geometry.track_m,
            wheelbase_m: p.geometry.wheelbase_m,
            mass_kg: p.mass_kg,
            payload_kg: 0.0,
            max_steer_rad: p.max_steer_rad,
            max_speed_mps: p.max_speed_mps,
            steer_axle: SteerAxle::Front,
            tyre: TyreKind::Pneumatic,
            friction: p.friction,
            wheel_radius_error: [0.0; 4],
            cog_x_m: None,
            cog_height_m: p.cog_height_m,
            payload_x_m: None,
            payload_height_m: p.payload_height_m,
            steer_rate_rps: p.steer_rate_rps,
            steer_time_constant_s: p.steer_time_constant_s,
            max_accel_mps2: p.max_accel_mps2,
            max_decel_mps2: p.max_decel_mps2,
            slip: true,
        }
    }
}

/// One timed command (held until the next).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Command {
    pub t: f64,
    pub speed_mps: f64,
    #[serde(default)]
    pub steer_rad: Option<f64>,
    #[serde(default)]
    pub yaw_rate_rps: Option<f64>,
}

/// One route waypoint: `[x, y]`, `[x, y, speed_mps]` or `[x, y, speed_mps, time_s]` (metres
/// in odom, the speed the driver aims for there, the time in seconds from the start at which
/// the driver is to pass it: the drive's timetable).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    pub x: f64,
    pub y: f64,
    pub speed_mps: Option<f64>,
    pub time_s: Option<f64>,
}

/// A stop of a waypoint route: the driver brakes to a halt at `route.waypoints[waypoint]` and
/// waits `duration_s` there.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stop {
    pub waypoint: usize,
    pub duration_s: f64,
}

/// `[route]`: timed commands or waypoints (pure pursuit).
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct RouteConfig {
    pub commands: Option<Vec<Command>>,
    #[serde(default, deserialize_with = "waypoints_xy")]
    pub waypoints: Option<Vec<Waypoint>>,
    /// Stops along a waypoint route.
    pub stops: Vec<Stop>,
    /// Look-ahead time (s): the look-ahead distance grows to `lookahead_s × speed`.
    pub lookahead_s: Option<f64>,
    /// Start pose `[x, y, yaw]` of base_link in odom (m, m, rad); default the origin facing +x.
    pub start_pose: Option<[f64; 3]>,
    pub speed_mps: Option<f64>,
    pub laps: Option<u32>,
    pub closed: Option<bool>,
    pub lookahead_m: Option<f64>,
    pub max_lateral_accel_mps2: Option<f64>,
    /// End of a timed route; default: last command + 10 s.
    pub end_s: Option<f64>,
}

/// `[imu]`: a profile plus single-key overrides (units: rad/s, m/s², per √Hz / √s).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuConfig {
    pub profile: String,
    pub rate_hz: f64,
    pub gyro_noise_density: Option<f64>,
    pub gyro_bias_instability: Option<f64>,
    pub gyro_bias_correlation_s: Option<f64>,
    pub gyro_random_walk: Option<f64>,
    pub gyro_turn_on_bias: Option<f64>,
    pub gyro_scale_factor: Option<f64>,
    pub gyro_quantization: Option<f64>,
    pub accel_noise_density: Option<f64>,
    pub accel_bias_instability: Option<f64>,
    pub accel_bias_correlation_s: Option<f64>,
    pub accel_random_walk: Option<f64>,
    pub accel_turn_on_bias: Option<f64>,
    pub accel_scale_factor: Option<f64>,
    pub accel_quantization: Option<f64>,
    pub misalignment_rad: Option<f64>,
    pub orientation_output: Option<bool>,
    pub orientation_noise_rad: Option<f64>,
    pub lever_arm_m: [f64; 3],
    pub mount_rpy_rad: [f64; 3],
    /// A fixed gyro bias in the IMU's axes (rad/s), added to the drawn errors.
    pub gyro_bias_rps: Option<[f64; 3]>,
    /// Recording latency (s): each `/imu` message is logged this long after its stamp.
    pub latency_s: f64,
    /// What a gyro sample measures of the true rate (default `instant`).
    pub gyro_sampling: GyroSampling,
}

/// What a gyro sample measures of the vehicle's true yaw rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GyroSampling {
    /// The rate at the sample's instant (the built-in scenarios'). At a low rate this
    /// aliases whatever the yaw rate does between samples.
    #[default]
    Instant,
    /// The mean rate over the interval since the previous sample, `Δψ / Δt`, as an IMU that
    /// integrates delta angles (or filters before it decimates) reports it: at any rate the
    /// samples' sum is the true heading change.
    IntervalMean,
}

impl Default for ImuConfig {
    fn default() -> Self {
        Self {
            profile: "industrial".into(),
            rate_hz: 100.0,
            gyro_noise_density: None,
            gyro_bias_instability: None,
            gyro_bias_correlation_s: None,
            gyro_random_walk: None,
            gyro_turn_on_bias: None,
            gyro_scale_factor: None,
            gyro_quantization: None,
            accel_noise_density: None,
            accel_bias_instability: None,
            accel_bias_correlation_s: None,
            accel_random_walk: None,
            accel_turn_on_bias: None,
            accel_scale_factor: None,
            accel_quantization: None,
            misalignment_rad: None,
            orientation_output: None,
            orientation_noise_rad: None,
            lever_arm_m: [0.0; 3],
            mount_rpy_rad: [0.0; 3],
            gyro_bias_rps: None,
            latency_s: 0.0,
            gyro_sampling: GyroSampling::Instant,
        }
    }
}

/// `[encoders]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EncoderConfig {
    pub rate_hz: f64,
    pub ticks_per_rev: u32,
    pub slip_noise_m: f64,
    /// Mode of the published `/odometry/wheel`.
    #[serde(deserialize_with = "by_name")]
    pub odometry: OdometryMode,
    /// `false`: the vehicle has no wheel encoders (no wheel `/joint_states`, no encoder
    /// `/odometry/wheel`).
    pub enabled: bool,
    /// Recording latency of `/joint_states` and `/odometry/wheel` (s).
    pub latency_s: f64,
}

impl Default for EncoderConfig {
    fn default() -> Self {
        Self {
            rate_hz: 50.0,
            ticks_per_rev: 4096,
            slip_noise_m: 5e-4,
            odometry: OdometryMode::Differential,
            enabled: true,
            latency_s: 0.0,
        }
    }
}

/// `[steering]` (the steering-angle sensor).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SteeringConfig {
    pub rate_hz: f64,
    pub noise_rad: f64,
    pub offset_rad: f64,
    pub gain_error: f64,
    pub backlash_rad: f64,
    /// `false`: no steering-angle sensor (no steering `/joint_states`).
    pub enabled: bool,
}

impl Default for SteeringConfig {
    fn default() -> Self {
        Self {
            rate_hz: 50.0,
            noise_rad: 0.0026,
            offset_rad: 0.005,
            gain_error: 0.03,
            backlash_rad: 0.005,
            enabled: true,
        }
    }
}

/// One GNSS outage interval, seconds from the start.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Outage {
    pub start_s: f64,
    pub end_s: f64,
}

/// `[gnss]` (optional: no table, no GNSS).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GnssConfig {
    pub rate_hz: f64,
    pub noise_m: f64,
    pub outages: Vec<Outage>,
    /// Recording latency of the fixes (s).
    pub latency_s: f64,
    /// Multipath bursts; none by default.
    pub outliers: Option<GnssOutliers>,
    /// Correlation time (s) of the fixes' error: a first-order Gauss–Markov process of
    /// stationary σ = `noise_m` per axis, as a receiver's errors (atmosphere, multipath) vary
    /// slowly; absent: independent errors at each fix.
    pub correlation_s: Option<f64>,
    /// Correlation time (s) of the fixes' error while the vehicle stands (true speed below
    /// [`STANDING_SPEED_MPS`]): a receiver's error all but freezes at a standstill (the
    /// satellites' multipath geometry does not change), so it moves far less from one fix to
    /// the next than while driving. Same σ (`noise_m`); absent: `correlation_s` at rest too.
    pub rest_correlation_s: Option<f64>,
    /// A σ reported per fix that varies as a receiver's does and that the fixes' error follows;
    /// absent: every fix reports `noise_m`.
    pub reported_sigma: Option<GnssReportedSigma>,
}

/// Below this true speed (m/s) the vehicle stands, for `gnss.rest_correlation_s` (the stop
/// speed of `reckon twin`'s routes).
pub const STANDING_SPEED_MPS: f64 = 0.2;

impl Default for GnssConfig {
    fn default() -> Self {
        Self {
            rate_hz: 5.0,
            noise_m: 0.02,
            outages: vec![],
            latency_s: 0.0,
            outliers: None,
            correlation_s: None,
            rest_correlation_s: None,
            reported_sigma: None,
        }
    }
}

/// `[gnss.reported_sigma]`: the σ a receiver reports with each fix (its position covariance)
/// varies with the sky and the multipath, and the fix's actual error varies with it. The
/// reported σ per horizontal axis is `median_m · e^(log_spread · u)`, `u` a first-order
/// Gauss–Markov process of unit variance and correlation time `correlation_s` (drawn at every
/// fix, outages included, from a random stream of its own); the fix's error per axis then has
/// σ `noise_m · (σ_reported / median_m)^error_exponent` (the error's own time correlation,
/// `correlation_s` and `rest_correlation_s` of `[gnss]`, unchanged), and its covariance reports
/// σ_reported² (horizontal) and (1.5 σ_reported)² (vertical).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GnssReportedSigma {
    /// The median reported σ per horizontal axis (m): e to the mean of ln σ.
    pub median_m: f64,
    /// The stationary standard deviation of ln σ (0: a constant `median_m`).
    pub log_spread: f64,
    /// The correlation time of ln σ (s).
    pub correlation_s: f64,
    /// How the error's σ scales with the reported σ (1: in proportion; 0: not at all).
    #[serde(default = "one")]
    pub error_exponent: f64,
    /// The receiver's solution changes only at some fixes (a satellite gained or lost): the
    /// probability of a change at a fix after one without a change. Between changes the
    /// reported σ and the fix's error stay as they were (its position follows the vehicle
    /// exactly); at a change ln σ and the error take their Gauss–Markov steps (`correlation_s`
    /// here and in `[gnss]` then count per change, one fix period each). Absent, with
    /// `change_repeat_probability` absent too: a change at every fix.
    pub change_probability: Option<f64>,
    /// The probability of a change at a fix after one with a change (changes come in spells);
    /// absent: `change_probability`.
    pub change_repeat_probability: Option<f64>,
    /// The receiver's two horizontal axes report different σ (its satellites' geometry): `a =
    /// ½ ln(σ₁/σ₂) = log_anisotropy_mean + log_anisotropy_spread · w`, `w` a unit
    /// Gauss–Markov process stepped with ln σ's (the same correlation, held between changes),
    /// so σ₁ = σ·e^a, σ₂ = σ·e^(−a) (σ their geometric mean); each axis's error has σ
    /// `noise_m · (σᵢ / median_m)^error_exponent`. Absent (both): one σ on both axes.
    pub log_anisotropy_mean: Option<f64>,
    pub log_anisotropy_spread: Option<f64>,
    /// The receiver's first axis (east for a NavSatFix) at this yaw in the scenario's frame
    /// (rad): the error is drawn on its axes and the covariance rotated so. Default 0.
    pub axes_yaw_rad: Option<f64>,
    /// The axes turn with the vehicle: the first along its heading (plus `axes_yaw_rad`), the
    /// second across (in a street the satellites across it are hidden). Default false.
    pub axes_along_track: Option<bool>,
}

impl GnssReportedSigma {
    /// Whether the two horizontal axes can report different σ or turn away from the
    /// scenario's axes (any of the anisotropy keys given).
    pub fn anisotropic(&self) -> bool {
        self.log_anisotropy_mean.is_some()
            || self.log_anisotropy_spread.is_some()
            || self.axes_yaw_rad.is_some()
            || self.axes_along_track == Some(true)
    }

    /// (probability of a change after a fix without one, after one with one); `None` when
    /// every fix changes.
    pub fn change_chain(&self) -> Option<(f64, f64)> {
        match (self.change_probability, self.change_repeat_probability) {
            (None, None) => None,
            (Some(b), None) => Some((b, b)),
            (None, Some(a)) => Some((1.0, a)),
            (Some(b), Some(a)) => Some((b, a)),
        }
    }
}

fn one() -> f64 {
    1.0
}

/// `[gnss.outliers]`: bursts of fixes with a large extra error (urban multipath). At each fix
/// outside a burst one starts with `burst_probability`; it lasts `burst_length_s` and adds
/// N(0, `sigma_m`²) per horizontal axis to every fix in it (drawn from a random stream of its
/// own, so the other fixes keep their noise). With `reported_sigma_scale` the fixes in a burst
/// report their σ times it (a receiver sees part of its multipath: its outliers report a
/// larger σ than the fixes around them); without it, the σ of the fixes around them.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GnssOutliers {
    pub burst_probability: f64,
    pub burst_length_s: f64,
    pub sigma_m: f64,
    #[serde(default)]
    pub reported_sigma_scale: Option<f64>,
}

/// `[vehicle_bus]`: a speed-only vehicle bus (OBD-II, CAN) published as `nav_msgs/Odometry`
/// on `/odometry/wheel` (twist only). The reported speed is `(1 + speed_scale_error)·v +
/// N(0, speed_noise_mps²)`, rounded to `speed_quantization_mps`, and exactly 0 while the true
/// |speed| is below `speed_deadband_mps` (a bus that reports no speed under a threshold, while
/// the vehicle still creeps); the yaw rate is measured only with `yaw_rate = true` (then
/// `r + N(0, yaw_rate_noise_rps²)` rounded to `yaw_rate_quantization_rps`), else 0 with
/// variance 1000 ("not measured").
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleBusConfig {
    pub rate_hz: f64,
    pub speed_scale_error: f64,
    pub speed_noise_mps: f64,
    pub speed_quantization_mps: f64,
    /// Below this true |speed| (m/s) the bus reads exactly 0 (0: only a standing vehicle).
    pub speed_deadband_mps: f64,
    pub yaw_rate: bool,
    pub yaw_rate_noise_rps: f64,
    /// Resolution of the measured yaw rate (rad/s; 0: not rounded).
    pub yaw_rate_quantization_rps: f64,
    /// Recording latency (s).
    pub latency_s: f64,
}

impl Default for VehicleBusConfig {
    fn default() -> Self {
        Self {
            rate_hz: 10.0,
            speed_scale_error: 0.0,
            speed_noise_mps: 0.05,
            speed_quantization_mps: 0.0,
            speed_deadband_mps: 0.0,
            yaw_rate: false,
            yaw_rate_noise_rps: 0.01,
            yaw_rate_quantization_rps: 0.0,
            latency_s: 0.0,
        }
    }
}

/// `[truth]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TruthConfig {
    pub rate_hz: f64,
}

impl Default for TruthConfig {
    fn default() -> Self {
        Self { rate_hz: 60.0 }
    }
}

/// A rectangle of different floor friction (odom frame).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionPatch {
    pub x_min: f64,
    pub x_max: f64,
    pub y_min: f64,
    pub y_max: f64,
    pub friction: f64,
}

/// `[floor]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct FloorConfig {
    pub friction_patches: Vec<FrictionPatch>,
}

impl FloorConfig {
    /// Friction at a point: the last patch containing it, else `default`.
    pub fn friction_at(&self, x: f64, y: f64, default: f64) -> f64 {
        self.friction_patches
            .iter()
            .rev()
            .find(|p| x >= p.x_min && x <= p.x_max && y >= p.y_min && y <= p.y_max)
            .map_or(default, |p| p.friction)
    }
}

/// The route after defaults are applied.
#[derive(Debug, Clone, PartialEq)]
pub enum Route {
    Commands {
        commands: Vec<Command>,
        end_s: f64,
    },
    Path {
        waypoints: Vec<[f64; 2]>,
        speed_mps: f64,
        laps: u32,
        closed: bool,
        lookahead_m: f64,
        max_lateral_accel_mps2: f64,
        /// The profile: a speed per waypoint (all or none).
        speeds: Option<Vec<f64>>,
        /// (waypoint index, duration s), by index.
        stops: Vec<(usize, f64)>,
        lookahead_s: Option<f64>,
        /// The timetable: when the driver is to pass each waypoint (s from the start; all or
        /// none, non-decreasing, one lap).
        times: Option<Vec<f64>>,
    },
}

/// Longest simulated duration (s): one day (simulated recordings are minutes long).
pub const MAX_DURATION_S: f64 = 86_400.0;
/// Highest sensor rate (Hz).
pub const MAX_RATE_HZ: f64 = 10_000.0;
/// Most records one simulation writes (duration × the sum of the sensor rates).
pub const MAX_RECORDS: f64 = 5e7;
/// Most timed route commands.
pub const MAX_COMMANDS: usize = 30_000;
/// Largest scenario file (bytes) read: parsing takes about 50 bytes of memory per byte of
/// TOML, so this keeps a scenario under 120 MB.
pub const MAX_FILE_BYTES: u64 = 2 << 20;
/// Heaviest vehicle (kg) and the largest payload relative to the vehicle's mass.
pub const MAX_MASS_KG: f64 = 100_000.0;
pub const MAX_PAYLOAD_RATIO: f64 = 5.0;

/// `route.waypoints` as `[x, y]`, `[x, y, speed_mps]` or `[x, y, speed_mps, time_s]`; any other
/// length is an error naming the waypoint (a fifth number is not silently dropped).
fn waypoints_xy<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<Vec<Waypoint>>, D::Error> {
    let raw: Option<Vec<Vec<f64>>> = Option::deserialize(d)?;
    raw.map(|points| {
        points
            .iter()
            .enumerate()
            .map(|(i, p)| match p.as_slice() {
                [x, y] => Ok(Waypoint {
                    x: *x,
                    y: *y,
                    speed_mps: None,
                    time_s: None,
                }),
                [x, y, v] => Ok(Waypoint {
                    x: *x,
                    y: *y,
                    speed_mps: Some(*v),
                    time_s: None,
                }),
                [x, y, v, t] => Ok(Waypoint {
                    x: *x,
                    y: *y,
                    speed_mps: Some(*v),
                    time_s: Some(*t),
                }),
                _ => Err(<D::Error as serde::de::Error>::custom(format!(
                    "route.waypoints[{i}] = {p:?}: a waypoint is [x, y], [x, y, speed_mps] or \
                     [x, y, speed_mps, time_s] in metres, m/s and s ({} numbers given)",
                    p.len()
                ))),
            })
            .collect()
    })
    .transpose()
}

fn limit_err(e: reckon_core::limits::LimitError) -> ScenarioError {
    ScenarioError::Invalid {
        key: e.what,
        value: e.value,
        reason: e.rule,
    }
}

/// A timed route from `route.commands` (checked in order) and `route.end_s`.
fn commands_route(r: &RouteConfig, c: &[Command]) -> Result<Route, ScenarioError> {
    if c.is_empty() {
        return Err(invalid("route.commands", "[]", "the route is empty"));
    }
    if c.len() > MAX_COMMANDS {
        return Err(invalid(
            "route.commands",
            format!("{} commands", c.len()),
            "at most 30000 commands",
        ));
    }
    let mut prev = f64::NEG_INFINITY;
    for (i, cmd) in c.iter().enumerate() {
        check_command(i, cmd, prev)?;
        prev = cmd.t;
    }
    let end_s = r.end_s.unwrap_or(prev + 10.0);
    if !(end_s.is_finite() && end_s > 0.0) {
        return Err(invalid("route.end_s", end_s, "must be > 0"));
    }
    Ok(Route::Commands {
        commands: c.to_vec(),
        end_s,
    })
}

/// Checks `route.commands[i]`: its time (not before `prev`, the previous command's), its
/// speed, and at most one of a finite steer angle in (−π/2, π/2) and a finite yaw rate.
fn check_command(i: usize, cmd: &Command, prev: f64) -> Result<(), ScenarioError> {
    if !(cmd.t.is_finite() && cmd.t >= 0.0 && cmd.t >= prev) {
        return Err(invalid(
            &format!("route.commands[{i}].t"),
            cmd.t,
            "times must be ≥ 0 and non-decreasing",
        ));
    }
    check_finite(&format!("route.commands[{i}].speed_mps"), cmd.speed_mps)?;
    if cmd.steer_rad.is_some() && cmd.yaw_rate_rps.is_some() {
        return Err(invalid(
            &format!("route.commands[{i}]"),
            "steer_rad and yaw_rate_rps",
            "give one of them",
        ));
    }
    if let Some(s) = cmd.steer_rad
        && !(s.is_finite() && s.abs() < FRAC_PI_2)
    {
        return Err(invalid(
            &format!("route.commands[{i}].steer_rad"),
            s,
            "must be in (−π/2, π/2)",
        ));
    }
    if let Some(w) = cmd.yaw_rate_rps {
        check_finite(&format!("route.commands[{i}].yaw_rate_rps"), w)?;
    }
    Ok(())
}

/// The speed profile of `route.waypoints` (every waypoint has a speed, or none has) and the
/// stops (each at an existing waypoint, a duration ≥ 0 as `reckon_core::limits` bounds it).
#[allow(clippy::type_complexity)]
fn profile_and_stops(
    r: &RouteConfig,
    w: &[Waypoint],
) -> Result<(Option<Vec<f64>>, Vec<(usize, f64)>), ScenarioError> {
    use reckon_core::limits::{MAX_WAYPOINTS, count, nonnegative, span_s};
    count("route.waypoints", w.len() as u64, MAX_WAYPOINTS).map_err(limit_err)?;
    count("route.stops", r.stops.len() as u64, MAX_WAYPOINTS).map_err(limit_err)?;
    let with_speed = w.iter().filter(|p| p.speed_mps.is_some()).count();
    let speeds = if with_speed == 0 {
        None
    } else if with_speed < w.len() {
        let i = w.iter().position(|p| p.speed_mps.is_none()).unwrap_or(0);
        return Err(invalid(
            &format!("route.waypoints[{i}]"),
            format!("[{}, {}]", w[i].x, w[i].y),
            "give a speed (third number) for every waypoint or for none",
        ));
    } else {
        let mut v = Vec::with_capacity(w.len());
        for (i, p) in w.iter().enumerate() {
            let s = p.speed_mps.unwrap_or(0.0);
            nonnegative(&format!("route.waypoints[{i}] speed"), s, 1_000.0).map_err(limit_err)?;
            v.push(s);
        }
        Some(v)
    };
    let mut stops = Vec::with_capacity(r.stops.len());
    for (i, st) in r.stops.iter().enumerate() {
        if st.waypoint >= w.len() {
            return Err(invalid(
                &format!("route.stops[{i}].waypoint"),
                st.waypoint,
                &format!("the route has waypoints 0 to {}", w.len() - 1),
            ));
        }
        span_s(&format!("route.stops[{i}].duration_s"), st.duration_s).map_err(limit_err)?;
        stops.push((st.waypoint, st.duration_s));
    }
    stops.sort_by_key(|s| s.0);
    Ok((speeds, stops))
}

/// The timetable of `route.waypoints` (a time for every waypoint or for none; finite, from 0
/// and never decreasing; one lap).
fn timetable(r: &RouteConfig, w: &[Waypoint]) -> Result<Option<Vec<f64>>, ScenarioError> {
    let with_time = w.iter().filter(|p| p.time_s.is_some()).count();
    if with_time == 0 {
        return Ok(None);
    }
    if with_time < w.len() {
        let i = w.iter().position(|p| p.time_s.is_none()).unwrap_or(0);
        return Err(invalid(
            &format!("route.waypoints[{i}]"),
            format!("[{}, {}]", w[i].x, w[i].y),
            "give a time (fourth number) for every waypoint or for none",
        ));
    }
    if r.laps.is_some_and(|l| l > 1) {
        return Err(invalid(
            "route.laps",
            r.laps.unwrap_or(1),
            "a route with a timetable (waypoint times) is driven once",
        ));
    }
    let mut times = Vec::with_capacity(w.len());
    for (i, p) in w.iter().enumerate() {
        let t = p.time_s.unwrap_or(0.0);
        reckon_core::limits::span_s(&format!("route.waypoints[{i}] time"), t).map_err(limit_err)?;
        if let Some(&before) = times.last()
            && t < before
        {
            return Err(invalid(
                &format!("route.waypoints[{i}] time"),
                t,
                &format!(
                    "the timetable goes backwards: waypoint {} is passed at {before} s",
                    i - 1
                ),
            ));
        }
        times.push(t);
    }
    Ok(Some(times))
}

/// A pure-pursuit route from `route.waypoints` and the path keys, with their defaults.
fn path_route(r: &RouteConfig, wp: &[Waypoint]) -> Result<Route, ScenarioError> {
    let (speeds, stops) = profile_and_stops(r, wp)?;
    let times = timetable(r, wp)?;
    let w: Vec<[f64; 2]> = wp.iter().map(|p| [p.x, p.y]).collect();
    let w = w.as_slice();
    if w.len() < 2 {
        return Err(invalid(
            "route.waypoints",
            format!("{w:?}"),
            "the route needs at least two waypoints",
        ));
    }
    for (i, p) in w.iter().enumerate() {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(invalid(
                &format!("route.waypoints[{i}]"),
                format!("{p:?}"),
                "must be finite",
            ));
        }
    }
    if w.windows(2).all(|p| p[0] == p[1]) {
        return Err(invalid(
            "route.waypoints",
            format!("{:?}", w[0]),
            "all waypoints are at one point: the route has no length",
        ));
    }
    let speed = r.speed_mps.unwrap_or(1.5);
    check_pos("route.speed_mps", speed)?;
    let laps = r.laps.unwrap_or(1);
    if laps == 0 {
        return Err(invalid("route.laps", 0, "must be ≥ 1"));
    }
    let first_is_last = w.first() == w.last();
    let closed = r.closed.unwrap_or(laps > 1 || first_is_last);
    if closed && times.is_some() {
        return Err(invalid(
            "route.closed",
            true,
            "a route with a timetable (waypoint times) runs from its first waypoint to its last: \
             give closed = false",
        ));
    }
    let lookahead = r.lookahead_m.unwrap_or(3.0);
    check_pos("route.lookahead_m", lookahead)?;
    let ay = r.max_lateral_accel_mps2.unwrap_or(0.8);
    check_pos("route.max_lateral_accel_mps2", ay)?;
    if let Some(ls) = r.lookahead_s {
        reckon_core::limits::positive_span_s("route.lookahead_s", ls).map_err(limit_err)?;
    }
    Ok(Route::Path {
        waypoints: w.to_vec(),
        speed_mps: speed,
        laps,
        closed,
        lookahead_m: lookahead,
        max_lateral_accel_mps2: ay,
        speeds,
        stops,
        lookahead_s: r.lookahead_s,
        times,
    })
}

impl Scenario {
    /// Parses and validates a scenario file's text.
    pub fn from_toml_str(text: &str) -> Result<Scenario, ScenarioError> {
        let s: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        s.validate()?;
        Ok(s)
    }

    /// A built-in scenario by name (see [`crate::builtin_scenarios`]).
    pub fn builtin(name: &str) -> Option<Scenario> {
        crate::builtin::builtin(name)
    }

    /// The route with defaults applied (the default route is `thesis-route`'s).
    pub fn route_resolved(&self) -> Result<Route, ScenarioError> {
        let r = &self.route;
        match (&r.commands, &r.waypoints) {
            (Some(_), Some(_)) => Err(invalid(
                "route",
                "commands and waypoints",
                "give either commands or waypoints, not both",
            )),
            (Some(_), None) | (None, None) if !r.stops.is_empty() => Err(invalid(
                "route.stops",
                format!("{} stops", r.stops.len()),
                "stops belong to a waypoint route (route.waypoints)",
            )),
            (Some(c), None) => commands_route(r, c),
            (None, Some(w)) => path_route(r, w),
            (None, None) => {
                if r.end_s.is_some() || r.speed_mps.is_some() || r.laps.is_some() {
                    return Err(invalid(
                        "route",
                        "(no commands or waypoints)",
                        "the route is empty",
                    ));
                }
                Ok(crate::builtin::thesis_route())
            }
        }
    }

    /// Scenario duration in seconds: `duration_s` if given, else the route's end (for a
    /// path: an estimate from the path length and speed plus 20 %, or with a timetable its
    /// last time, the stop there and 15 s; the simulation of a path also stops 5 s after the
    /// last lap is done).
    pub fn duration_s(&self) -> f64 {
        if let Some(d) = self.duration_s {
            return d;
        }
        match self.route_resolved() {
            Ok(Route::Commands { end_s, .. }) => end_s,
            Ok(Route::Path {
                times: Some(tt),
                stops,
                ..
            }) => {
                // the timetable's last time, a stop there, and the same 15 s as below
                let last = tt.len().saturating_sub(1);
                let at_end: f64 = stops.iter().filter(|s| s.0 == last).map(|s| s.1).sum();
                tt.last().copied().unwrap_or(0.0) + at_end + 15.0
            }
            Ok(Route::Path {
                waypoints,
                laps,
                closed,
                speeds: Some(v),
                stops,
                ..
            }) => {
                // the profile's own time (each segment at the mean of its ends' speeds, at
                // least 0.3 m/s) plus the stops
                let mut t = 0.0;
                let seg = |a: [f64; 2], b: [f64; 2]| {
                    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
                };
                for i in 1..waypoints.len() {
                    let vm = (0.5 * (v[i - 1] + v[i])).max(0.3);
                    t += seg(waypoints[i - 1], waypoints[i]) / vm;
                }
                if closed {
                    let n = waypoints.len();
                    t += seg(waypoints[n - 1], waypoints[0]) / (0.5 * (v[n - 1] + v[0])).max(0.3);
                }
                let stopped: f64 = stops.iter().map(|s| s.1).sum();
                1.3 * (t * laps as f64 + stopped) + 15.0
            }
            Ok(Route::Path {
                waypoints,
                speed_mps,
                laps,
                closed,
                stops,
                ..
            }) => {
                let stopped: f64 = stops.iter().map(|s| s.1).sum();
                let mut len: f64 = waypoints
                    .windows(2)
                    .map(|p| ((p[1][0] - p[0][0]).powi(2) + (p[1][1] - p[0][1]).powi(2)).sqrt())
                    .sum();
                if closed {
                    let (a, b) = (waypoints[waypoints.len() - 1], waypoints[0]);
                    len += ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
                }
                1.3 * len * laps as f64 / speed_mps + 15.0 + stopped
            }
            Err(_) => 0.0,
        }
    }

    /// GNSS outage intervals `(start_s, end_s)`, seconds from the start; empty without GNSS.
    pub fn gnss_outages(&self) -> Vec<(f64, f64)> {
        self.gnss
            .as_ref()
            .map(|g| g.outages.iter().map(|o| (o.start_s, o.end_s)).collect())
            .unwrap_or_default()
    }

    /// Vehicle parameters for [`reckon_vehicle::dynamics::VehicleModel`].
    pub fn vehicle_params(&self) -> VehicleParams {
        let v = &self.vehicle;
        let geometry = AckermannGeometry {
            wheelbase_m: v.wheelbase_m,
            track_m: v.track_m,
            wheel_radius_m: v.wheel_radius_m,
            steer_axle: v.steer_axle,
        };
        let xs = geometry.steered_axle_x();
        VehicleParams {
            geometry,
            mass_kg: v.mass_kg,
            payload_kg: v.payload_kg,
            // default CG 55 % of the way towards the steered axle (front-heavy for a
            // front-steered vehicle: mildly understeering)
            cog_x_m: v.cog_x_m.unwrap_or(0.55 * xs),
            cog_height_m: v.cog_height_m,
            payload_x_m: v.payload_x_m.unwrap_or(0.5 * xs),
            payload_height_m: v.payload_height_m,
            tyre: v.tyre,
            friction: v.friction,
            max_steer_rad: v.max_steer_rad,
            steer_rate_rps: v.steer_rate_rps,
            steer_time_constant_s: v.steer_time_constant_s,
            max_speed_mps: v.max_speed_mps,
            max_accel_mps2: v.max_accel_mps2,
            max_decel_mps2: v.max_decel_mps2,
            speed_gain: 2.0,
            wheel_radius_error: v.wheel_radius_error,
            slip: v.slip,
            blend_speeds: (0.5, 1.5),
        }
    }

    /// The nominal geometry (what odometry believes).
    pub fn geometry(&self) -> AckermannGeometry {
        self.vehicle_params().geometry
    }
}

/// A built-in name, or else a path to a scenario file.
pub fn load_scenario(name_or_path: &str) -> Result<Scenario, ScenarioError> {
    if let Some(s) = Scenario::builtin(name_or_path) {
        return Ok(s);
    }
    let path = std::path::Path::new(name_or_path);
    if !path.exists() {
        let names: Vec<&str> = crate::builtin_scenarios().iter().map(|(n, _)| *n).collect();
        return Err(ScenarioError::NotFound {
            name: name_or_path.to_string(),
            reason: format!(
                "not a built-in scenario ({}) and no such file",
                names.join(", ")
            ),
        });
    }
    // read up to one byte past the ceiling: a device or pipe has no size to check first
    // (`/dev/zero` never ends)
    let mut text = String::new();
    std::fs::File::open(path)
        .and_then(|f| {
            use std::io::Read;
            f.take(MAX_FILE_BYTES + 1).read_to_string(&mut text)
        })
        .map_err(|e| ScenarioError::NotFound {
            name: name_or_path.to_string(),
            reason: e.to_string(),
        })?;
    if text.len() as u64 > MAX_FILE_BYTES {
        let size = std::fs::metadata(path)
            .map(|m| m.len())
            .ok()
            .filter(|&n| n > MAX_FILE_BYTES)
            .map_or(format!("more than {MAX_FILE_BYTES} bytes"), |n| {
                format!("{n} bytes")
            });
        return Err(ScenarioError::InFile {
            path: name_or_path.to_string(),
            inner: Box::new(invalid(
                "(file size)",
                size,
                "scenario files are at most 2 MiB (30000 route commands fit in about 1.6 MiB)",
            )),
        });
    }
    Scenario::from_toml_str(&text).map_err(|e| ScenarioError::InFile {
        path: name_or_path.to_string(),
        inner: Box::new(e),
    })
}

/// Deserialises a choice by its name (`FromStr`), so the scenario holds the typed value and an
/// unknown name is refused while parsing, with the key, the value and the names that exist.
fn by_name<'de, D, T>(d: D) -> Result<T, D::Error>
where
    D: serde::Deserializer<'de>,
    T: std::str::FromStr<Err = String>,
{
    let s = String::deserialize(d)?;
    s.parse().map_err(serde::de::Error::custom)
}
