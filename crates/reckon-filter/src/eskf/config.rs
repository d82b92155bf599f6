//! Typed ESKF configuration (reckon TOML). Every key has a default; unknown keys are an error.
//!
//! ```toml
//! [eskf]                        # the table may also be the whole document
//! propagation = "planar"        # or "inertial"; default: inertial when sensors.accel
//! output_rate_hz = 0.0          # 0 = one estimate per propagation step
//! vehicle = "ackermann"         # | "skid-steer" | "differential"
//! [eskf.sensors]
//! wheel = "odometry"            # "odometry" (/odometry/wheel twist) | "joint-states" | "off"
//! wheel_yaw_rate = true         # the odometry twist's angular z is a measurement
//! gyro = true
//! accel = false
//! orientation = false           # IMU roll/pitch (never yaw)
//! gnss = true
//! gnss_until_s = 60.0           # optional: ignore fixes after this time (from the first record)
//! speed_sign = "auto"           # "auto": a speed never negative may be |v|, tested after stops; "signed"
//! [eskf.imu]
//! profile = "industrial"        # ideal | cheap | industrial | tactical (docs/sensor-models.md §6)
//! # gyro_noise_density, gyro_random_walk, gyro_bias_instability, gyro_turn_on_bias,
//! # accel_noise_density, accel_random_walk, accel_turn_on_bias, gyro_scale_factor,
//! # noise_inflation
//! [eskf.wheel]                  # geometry, noise, joint names
//! [eskf.calibration]            # which states, their prior σ and random walks
//! [eskf.slip]                   # detector thresholds
//! [eskf.init]                   # initial pose and σ
//! [eskf.topics]                 # wheel_odom, joint_states, imu, gnss (Odometry or NavSatFix)
//! [eskf.frames]                 # base_link, transforms = ["PARENT CHILD X Y Z ROLL PITCH YAW"]
//! [eskf.rest]                   # gyro bias and noise from a start at rest
//! ```
//! A complete, commented file for a real robot: `docs/examples/husky-eskf.toml`.

use serde::{Deserialize, Serialize};

use super::filter::{CalibrationMask, Geometry, ProcessNoise, Propagation, WheelScaleMode};
use crate::sensor_set::SensorSet;

mod validate;

/// Configuration errors (messages name the key and the value).
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("ESKF config: {0}")]
    Toml(String),
    #[error("ESKF config: key `{key}` = {value}: {why}")]
    Invalid {
        key: &'static str,
        value: String,
        why: String,
    },
    #[error("ESKF config: {0}")]
    SensorSet(#[from] crate::sensor_set::SensorSetError),
    #[error("ESKF config: key `frames.transforms`: {0}")]
    Transform(String),
}

/// Where the wheel data come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WheelSource {
    /// Body twist on the wheel-odometry topic (nominal geometry, common scale).
    Odometry,
    /// Raw wheel rates and steering angles on `/joint_states`.
    JointStates,
    /// No wheels.
    Off,
}

impl WheelSource {
    /// Every source, with the name the TOML and the command line use.
    pub const NAMED: [(WheelSource, &'static str); 3] = [
        (WheelSource::Odometry, "odometry"),
        (WheelSource::JointStates, "joint-states"),
        (WheelSource::Off, "off"),
    ];
}

impl std::str::FromStr for WheelSource {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        from_name(&Self::NAMED, s, "wheel source")
    }
}

impl std::fmt::Display for WheelSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(name_of(&Self::NAMED, *self))
    }
}

/// The value named `s` (trimmed, any case) in `named`, or an error listing the names.
fn from_name<T: Copy>(named: &[(T, &'static str)], s: &str, what: &str) -> Result<T, String> {
    let t = s.trim();
    named
        .iter()
        .find(|(_, n)| n.eq_ignore_ascii_case(t))
        .map(|(v, _)| *v)
        .ok_or_else(|| {
            let names: Vec<&str> = named.iter().map(|(_, n)| *n).collect();
            format!("unknown {what} '{t}' (expected {})", names.join(", "))
        })
}

fn name_of<T: Copy + PartialEq>(named: &[(T, &'static str)], v: T) -> &'static str {
    named.iter().find(|(x, _)| *x == v).map_or("?", |(_, n)| *n)
}

/// Drive kinematics of the vehicle: what the wheels can tell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum VehicleKind {
    /// Front-steered, rear-driven car-like vehicle: steering angle, free-rolling front axle,
    /// tyre sideslip in turns.
    #[default]
    Ackermann,
    /// Every wheel driven, turning by skidding (e.g. a Clearpath Husky): no steering, no
    /// free-rolling axle; the wheel yaw rate is poor (the effective track is far from the
    /// nominal one and changes with the ground).
    SkidSteer,
    /// Two driven wheels on one axle plus casters: no steering, no free-rolling axle.
    Differential,
}

impl VehicleKind {
    /// The TOML name.
    pub fn name(self) -> &'static str {
        match self {
            VehicleKind::Ackermann => "ackermann",
            VehicleKind::SkidSteer => "skid-steer",
            VehicleKind::Differential => "differential",
        }
    }
}

/// IMU grade presets (the simulator's profiles, docs/sensor-models.md §6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ImuProfile {
    Ideal,
    Cheap,
    Industrial,
    Tactical,
}

impl ImuProfile {
    /// Every profile, with the name the TOML and the command line use.
    pub const NAMED: [(ImuProfile, &'static str); 4] = [
        (ImuProfile::Ideal, "ideal"),
        (ImuProfile::Cheap, "cheap"),
        (ImuProfile::Industrial, "industrial"),
        (ImuProfile::Tactical, "tactical"),
    ];
}

impl std::str::FromStr for ImuProfile {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        from_name(&Self::NAMED, s, "IMU profile")
    }
}

impl std::fmt::Display for ImuProfile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(name_of(&Self::NAMED, *self))
    }
}

/// Resolved IMU noise numbers (Kalibr units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuNoise {
    pub gyro_noise_density: f64,
    pub gyro_random_walk: f64,
    /// The gyro bias's correlated wander about its slow part (rad/s, the Allan floor): what
    /// averaging a rest's samples does not remove. Added to the variance of every rest's and
    /// stop's bias measurement.
    pub gyro_bias_instability: f64,
    pub gyro_turn_on_bias: f64,
    pub accel_noise_density: f64,
    pub accel_random_walk: f64,
    pub accel_turn_on_bias: f64,
    pub gyro_scale_factor: f64,
}

impl ImuProfile {
    /// The preset numbers.
    pub fn noise(self) -> ImuNoise {
        match self {
            ImuProfile::Ideal => ImuNoise {
                gyro_noise_density: 1e-6,
                gyro_random_walk: 1e-8,
                gyro_bias_instability: 1e-7,
                gyro_turn_on_bias: 1e-6,
                accel_noise_density: 1e-5,
                accel_random_walk: 1e-7,
                accel_turn_on_bias: 1e-5,
                gyro_scale_factor: 1e-6,
            },
            ImuProfile::Cheap => ImuNoise {
                gyro_noise_density: 2.0e-4,
                gyro_random_walk: 1.2e-5,
                gyro_bias_instability: 1.45e-4, // 30 °/h
                gyro_turn_on_bias: 8.7e-3,
                accel_noise_density: 2.5e-3,
                accel_random_walk: 4e-4,
                accel_turn_on_bias: 0.2,
                gyro_scale_factor: 0.01,
            },
            ImuProfile::Industrial => ImuNoise {
                gyro_noise_density: 1.2e-4,
                gyro_random_walk: 3.9e-6,
                gyro_bias_instability: 3.9e-5, // 8 °/h
                gyro_turn_on_bias: 1e-3,
                accel_noise_density: 6e-4,
                accel_random_walk: 2e-5,
                accel_turn_on_bias: 1e-2,
                gyro_scale_factor: 1e-3,
            },
            ImuProfile::Tactical => ImuNoise {
                gyro_noise_density: 1.2e-5,
                gyro_random_walk: 1e-7,
                gyro_bias_instability: 1.2e-6, // 0.25 °/h
                gyro_turn_on_bias: 1e-5,
                accel_noise_density: 5e-4,
                accel_random_walk: 1e-5,
                accel_turn_on_bias: 2.5e-4,
                gyro_scale_factor: 2e-4,
            },
        }
    }
}

/// `[eskf.sensors]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorsConfig {
    pub wheel: WheelSource,
    /// The wheel-odometry twist's angular z is a measurement (false: a bus that sends only
    /// the speed, the twist's yaw rate is not measured whatever its covariance says).
    pub wheel_yaw_rate: bool,
    pub gyro: bool,
    pub accel: bool,
    pub orientation: bool,
    pub gnss: bool,
    /// Use the steering angle (joint-states mode) as a second yaw-rate source.
    pub steering: bool,
    pub gnss_until_s: Option<f64>,
    /// GNSS σ per axis (m) when the fix carries no covariance.
    pub gnss_sigma_m: f64,
    /// GNSS fixes with NIS above this are rejected (χ² on the fix's covariance plus the
    /// state's; 13.8 is 99.9 % with the 2 degrees of freedom of a planar fix), times the
    /// scale the receiver's recent fixes show ([`super::gnss::GateScale`]).
    pub gnss_reject_nis: f64,
    /// After this many rejected fixes in a row the next one is taken ungated (a true jump is
    /// taken, a multipath burst shorter than this is not; 0: never).
    pub gnss_reacquire_after: u32,
    /// Whether the odometry speed's sign can be trusted ([`SpeedSign`]).
    pub speed_sign: SpeedSign,
}

/// `sensors.speed_sign`: whether the odometry's forward speed carries its sign.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SpeedSign {
    /// A speed that has not read negative may be a magnitude (OBD-II's is): with GNSS, the
    /// direction after each stop is tested against the fixes ([`super::direction`]); the
    /// first negative reading makes it signed.
    #[default]
    Auto,
    /// The sign is trusted.
    Signed,
}

impl Default for SensorsConfig {
    fn default() -> Self {
        Self {
            wheel: WheelSource::Odometry,
            wheel_yaw_rate: true,
            gyro: true,
            accel: false,
            orientation: false,
            gnss: true,
            steering: false,
            gnss_until_s: None,
            gnss_sigma_m: 0.05,
            gnss_reject_nis: 13.8,
            gnss_reacquire_after: 10,
            speed_sign: SpeedSign::Auto,
        }
    }
}

/// `[eskf.imu]`: a profile plus single-key overrides.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuConfig {
    pub profile: ImuProfile,
    pub gyro_noise_density: Option<f64>,
    pub gyro_random_walk: Option<f64>,
    pub gyro_bias_instability: Option<f64>,
    pub gyro_turn_on_bias: Option<f64>,
    pub accel_noise_density: Option<f64>,
    pub accel_random_walk: Option<f64>,
    pub accel_turn_on_bias: Option<f64>,
    pub gyro_scale_factor: Option<f64>,
    /// Multiplies the white-noise densities (vehicle vibration; docs/sensor-models.md §6).
    pub noise_inflation: f64,
    /// `base_link → imu_link` rotation (roll, pitch, yaw) used when the recording has no
    /// `/tf_static`.
    pub base_from_imu_rpy: [f64; 3],
    /// Roll/pitch σ of the IMU orientation output (rad) when the message gives none.
    pub orientation_sigma_rad: f64,
    /// Correlation time T of the orientation output's roll/pitch error (s; an AHRS error is
    /// slow, the simulator's is Gauss–Markov with T = 5 s). Fused every sample Δt as if white,
    /// it would be trusted 2T/Δt times too much: the variance is scaled by `max(1, 2T/Δt)`,
    /// which matches the error's low-frequency PSD `2σ²T`. 0 treats it as white.
    pub orientation_correlation_s: f64,
    /// Shortest interval between two roll/pitch updates from the orientation output (s; 0:
    /// every sample). With the variance scaled by `2T/Δt` for the interval `Δt` actually
    /// between two updates, an update every 0.1 s carries the information of one per sample
    /// while `Δt ≪ T`, at a tenth of the cost.
    pub orientation_interval_s: f64,
    /// The blocks (s; 0: every sample) in which a standstill's gyro rates are gathered: a
    /// block is kept once the standstill has lasted the hold-off beyond it (the last
    /// blocks of a stop, where the vehicle may already creep, are dropped), and the kept
    /// ones are fused as one zero-rate update when the standstill ends, with the per-sample
    /// variance over their number plus `gyro_bias_instability`².
    pub zero_rate_interval_s: f64,
    /// Shortest interval between two zero-velocity updates at standstill (s; 0: every
    /// sample). The first standing sample always gets one; each later one asserts the zero
    /// velocity with the per-sample variance over the number of samples since the last (the
    /// information of one update per sample while the velocity error moves less than that
    /// σ in between, as [`Self::zero_rate_interval_s`]). The position is held at rest
    /// (the propagation does not integrate the velocity into it), so the velocity's drift
    /// between two updates does not reach the position.
    pub zero_velocity_interval_s: f64,
}

impl Default for ImuConfig {
    fn default() -> Self {
        Self {
            profile: ImuProfile::Industrial,
            gyro_noise_density: None,
            gyro_random_walk: None,
            gyro_bias_instability: None,
            gyro_turn_on_bias: None,
            accel_noise_density: None,
            accel_random_walk: None,
            accel_turn_on_bias: None,
            gyro_scale_factor: None,
            noise_inflation: 1.0,
            base_from_imu_rpy: [0.0; 3],
            orientation_sigma_rad: 0.0026,
            orientation_correlation_s: 5.0,
            orientation_interval_s: 0.1,
            zero_rate_interval_s: 0.1,
            zero_velocity_interval_s: 0.1,
        }
    }
}

impl ImuConfig {
    /// Profile numbers with the overrides applied (white noise × `noise_inflation`).
    pub fn resolve(&self) -> ImuNoise {
        let p = self.profile.noise();
        ImuNoise {
            gyro_noise_density: self.gyro_noise_density.unwrap_or(p.gyro_noise_density)
                * self.noise_inflation,
            gyro_random_walk: self.gyro_random_walk.unwrap_or(p.gyro_random_walk),
            gyro_bias_instability: self
                .gyro_bias_instability
                .unwrap_or(p.gyro_bias_instability),
            gyro_turn_on_bias: self.gyro_turn_on_bias.unwrap_or(p.gyro_turn_on_bias),
            accel_noise_density: self.accel_noise_density.unwrap_or(p.accel_noise_density)
                * self.noise_inflation,
            accel_random_walk: self.accel_random_walk.unwrap_or(p.accel_random_walk),
            accel_turn_on_bias: self.accel_turn_on_bias.unwrap_or(p.accel_turn_on_bias),
            gyro_scale_factor: self.gyro_scale_factor.unwrap_or(p.gyro_scale_factor),
        }
    }
}

/// `[eskf.wheel]`: nominal geometry, noise and joint names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WheelConfig {
    pub wheel_radius_m: f64,
    pub track_m: f64,
    pub wheelbase_m: f64,
    /// Encoder counts per wheel revolution (speed quantisation `2πr/N/Δt`).
    pub ticks_per_rev: f64,
    /// Wheel slip noise k (m): each wheel's distance error has variance `k·|Δs|`, so the
    /// forward-speed PSD of the base is `k|u|/2` (the simulator's `encoders.slip_noise_m`).
    pub slip_noise_m: f64,
    /// Extra white forward-speed noise density while moving (m/s/√Hz).
    pub speed_noise_density: f64,
    /// Lateral (non-holonomic) velocity noise density while moving (m/s/√Hz), plus a part
    /// proportional to the lateral acceleration `|u·ω|` (tyre slip angles), (m/s/√Hz per m/s²).
    pub lateral_noise_density: f64,
    pub lateral_accel_density: f64,
    /// Vertical body-velocity noise (m/s, per sample) of the NHC in inertial mode.
    pub vertical_noise_mps: f64,
    /// Extra per-sample σ floor of a wheel-derived yaw rate (rad/s).
    pub yaw_rate_noise: f64,
    /// Per-sample σ of the steering-derived yaw rate, per m/s of speed (rad/s / (m/s)).
    pub steer_yaw_rate_noise: f64,
    /// Below this speed (and |yaw rate| below `standstill_rate`) the vehicle is at rest.
    pub standstill_speed_mps: f64,
    pub standstill_rate: f64,
    /// A vehicle that can turn on the spot (skid-steer, differential) whose wheel yaw rate is
    /// not measured is at rest only while the bias-corrected gyro reads below this (rad/s).
    pub standstill_gyro_rate: f64,
    /// Inertial mode: above this horizontal acceleration (m/s², bias-corrected accelerometer
    /// with gravity removed; at least five per-sample σ of its noise) the vehicle is moving
    /// even while the wheels read zero (the encoders see a departure only at their first
    /// tick).
    pub standstill_accel_mps2: f64,
    /// Joint names in `/joint_states` (raw-encoder mode).
    pub rear_left_joint: String,
    pub rear_right_joint: String,
    pub front_left_joint: String,
    pub front_right_joint: String,
    /// Virtual centre steering angle joint (may come in its own message).
    pub steer_joint: String,
    /// Let the wheel-vs-gyro yaw-rate constraint update the wheel-radius scale. The yaw rate
    /// only sees the ratio scale/track, and tyre effects the model lacks (understeer, an
    /// effective track off the nominal, left/right radius mismatch) bias that ratio by
    /// percents: attributed to the scale it turns into distance error. Off (the default)
    /// the effective track absorbs the ratio and the scale is learned from speed
    /// information only (GNSS, the accelerometer).
    pub yaw_rate_informs_scale: bool,
}

impl Default for WheelConfig {
    fn default() -> Self {
        let g = Geometry::default();
        Self {
            wheel_radius_m: g.wheel_radius_m,
            track_m: g.track_m,
            wheelbase_m: g.wheelbase_m,
            ticks_per_rev: 4096.0,
            slip_noise_m: 5e-4,
            speed_noise_density: 1e-3,
            lateral_noise_density: 2e-3,
            lateral_accel_density: 0.02,
            vertical_noise_mps: 0.02,
            yaw_rate_noise: 1e-3,
            steer_yaw_rate_noise: 0.01,
            standstill_speed_mps: 1e-3,
            standstill_rate: 1e-3,
            standstill_gyro_rate: 0.02,
            standstill_accel_mps2: 0.05,
            rear_left_joint: "rear_left_wheel_joint".into(),
            rear_right_joint: "rear_right_wheel_joint".into(),
            front_left_joint: "front_left_wheel_joint".into(),
            front_right_joint: "front_right_wheel_joint".into(),
            steer_joint: "steering_joint".into(),
            yaw_rate_informs_scale: false,
        }
    }
}

impl WheelConfig {
    /// Forward-speed and lateral PSDs ((m/s)²/Hz) at speed `u` and yaw rate `w`; zero at rest.
    pub fn speed_psd(&self, u: f64, w: f64) -> (f64, f64) {
        if u.abs() < self.standstill_speed_mps {
            return (0.0, 0.0);
        }
        let q_u = self.speed_noise_density.powi(2) + 0.5 * self.slip_noise_m * u.abs();
        let q_l = (self.lateral_noise_density + self.lateral_accel_density * (u * w).abs()).powi(2);
        (q_u, q_l)
    }

    /// Per-sample variance of one wheel's rim speed over an interval `dt` (slip noise plus
    /// tick quantisation of the difference of two floored counts: `ℓ²/6/Δt²`).
    pub fn rim_speed_var(&self, u: f64, dt: f64) -> f64 {
        let dt = dt.max(1e-3);
        let tick = 2.0 * std::f64::consts::PI * self.wheel_radius_m / self.ticks_per_rev;
        self.slip_noise_m * u.abs() / dt + tick * tick / 6.0 / (dt * dt)
    }

    /// Per-sample variance of the base forward speed (mean of two wheels).
    pub fn speed_var(&self, u: f64, dt: f64) -> f64 {
        0.5 * self.rim_speed_var(u, dt) + self.speed_noise_density.powi(2) / dt.max(1e-3)
    }

    /// Per-sample variance of the differential yaw rate `(u_R − u_L)/W`.
    pub fn diff_yaw_rate_var(&self, u: f64, dt: f64) -> f64 {
        2.0 * self.rim_speed_var(u, dt) / (self.track_m * self.track_m)
            + self.yaw_rate_noise.powi(2)
    }

    /// The nominal geometry.
    pub fn geometry(&self) -> Geometry {
        Geometry {
            wheel_radius_m: self.wheel_radius_m,
            track_m: self.track_m,
            wheelbase_m: self.wheelbase_m,
        }
    }
}

/// `[eskf.calibration]`: switches, prior σ (around the nominal value) and random walks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CalibrationConfig {
    pub gyro_bias: bool,
    pub accel_bias: bool,
    pub gyro_z_scale: bool,
    pub wheel_scale: WheelScaleMode,
    pub track_width: bool,
    pub steering: bool,
    /// Sideslip coefficient `c_β` (lateral base velocity `c_β·u²·ω`).
    pub sideslip: bool,
    /// Prior mean of the wheel-radius scale (1 = the nominal radius, or the odometry as
    /// reported): a scale calibrated once, e.g. from a GNSS-aided run's
    /// `wheel_radius_scale`, carried into drives without GNSS.
    pub wheel_scale_prior: f64,
    /// Prior σ of the wheel-radius scale (relative).
    pub wheel_scale_sigma: f64,
    pub wheel_scale_random_walk: f64,
    pub track_sigma_m: f64,
    pub track_random_walk: f64,
    pub steer_offset_sigma_rad: f64,
    pub steer_offset_random_walk: f64,
    pub steer_gain_sigma: f64,
    pub steer_gain_random_walk: f64,
    pub gyro_scale_random_walk: f64,
    /// Prior mean and σ of `c_β` (s²/m) and its random walk.
    pub sideslip_coeff: f64,
    pub sideslip_sigma: f64,
    pub sideslip_random_walk: f64,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        Self {
            gyro_bias: true,
            accel_bias: true,
            gyro_z_scale: true,
            wheel_scale: WheelScaleMode::Common,
            track_width: true,
            steering: false,
            sideslip: true,
            wheel_scale_prior: 1.0,
            wheel_scale_sigma: 0.03,
            wheel_scale_random_walk: 1e-6,
            track_sigma_m: 0.05,
            track_random_walk: 1e-6,
            steer_offset_sigma_rad: 0.01,
            steer_offset_random_walk: 1e-7,
            steer_gain_sigma: 0.05,
            steer_gain_random_walk: 1e-7,
            gyro_scale_random_walk: 1e-7,
            sideslip_coeff: 0.0,
            sideslip_sigma: 0.02,
            sideslip_random_walk: 1e-6,
        }
    }
}

impl CalibrationConfig {
    /// The state switches.
    pub fn mask(&self) -> CalibrationMask {
        CalibrationMask {
            gyro_bias: self.gyro_bias,
            accel_bias: self.accel_bias,
            gyro_z_scale: self.gyro_z_scale,
            wheel_scale: self.wheel_scale,
            track_width: self.track_width,
            steering: self.steering,
            sideslip: self.sideslip,
        }
    }
}

/// `[eskf.slip]`.
///
/// Detection (any of): the moving sum of the last `nis_window` wheel yaw-rate NIS values
/// above `nis_window_gate` (χ²₁₀ at 99.99 % = 35.56); a single wheel NIS above `reject_gate`;
/// front/rear disagreement (raw encoders with front wheels): a two-sided CUSUM of the
/// drive-axle against the free-rolling-axle distance, designed for a slip ratio of
/// `front_rear_slip_ratio` and alarming at `front_rear_cusum_h` ([`super::slip`]).
/// Reaction: each wheel measurement with NIS above `nis_gate` is inflated to the gate;
/// while the flag is up all wheel noise is multiplied by `inflation`, and with
/// `front_axle_speed` (raw encoders with front wheels and steering) the planar propagation
/// takes the base velocity from the free-rolling steered axle instead of the drive axle
/// ([`super::front_axle`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlipConfig {
    pub enabled: bool,
    pub nis_gate: f64,
    pub reject_gate: f64,
    pub nis_window: usize,
    pub nis_window_gate: f64,
    pub front_rear_slip_ratio: f64,
    pub front_rear_cusum_h: f64,
    /// Front/rear alarms count above this free-axle speed (m/s).
    pub front_rear_min_speed_mps: f64,
    /// Keep the flag this long after the last detection (s).
    pub hold_s: f64,
    pub inflation: f64,
    /// The NIS-window detectors only run above this wheel speed (m/s).
    pub min_speed_mps: f64,
    /// While slip is flagged, propagate with the front (steered, undriven) axle's velocity.
    pub front_axle_speed: bool,
}

impl Default for SlipConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            nis_gate: 10.83,
            reject_gate: 400.0,
            nis_window: 10,
            nis_window_gate: 35.56,
            front_rear_slip_ratio: 0.1,
            front_rear_cusum_h: 12.0,
            front_rear_min_speed_mps: 0.1,
            hold_s: 0.5,
            inflation: 100.0,
            min_speed_mps: 0.3,
            front_axle_speed: true,
        }
    }
}

/// `[eskf.init]`: initial pose in `odom` and its σ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitConfig {
    pub position: [f64; 3],
    pub rpy: [f64; 3],
    pub position_sigma_m: f64,
    pub yaw_sigma_rad: f64,
    pub roll_pitch_sigma_rad: f64,
    pub velocity_sigma_mps: f64,
}

impl Default for InitConfig {
    fn default() -> Self {
        Self {
            position: [0.0; 3],
            rpy: [0.0; 3],
            position_sigma_m: 0.01,
            yaw_sigma_rad: 0.005,
            roll_pitch_sigma_rad: 0.02,
            velocity_sigma_mps: 0.05,
        }
    }
}

/// `[eskf.topics]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TopicsConfig {
    pub wheel_odom: String,
    pub joint_states: String,
    pub imu: String,
    /// GNSS fixes: `nav_msgs/Odometry` in `odom`, or `sensor_msgs/NavSatFix`.
    pub gnss: String,
    pub tf_static: String,
}

impl Default for TopicsConfig {
    fn default() -> Self {
        use reckon_core::msg::topics;
        Self {
            wheel_odom: topics::WHEEL_ODOM.into(),
            joint_states: topics::JOINT_STATES.into(),
            imu: topics::IMU.into(),
            gnss: topics::GPS.into(),
            tf_static: topics::TF_STATIC.into(),
        }
    }
}

/// `[eskf.frames]`: the base frame and static transforms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FramesConfig {
    /// The vehicle frame the wheel twist is given in.
    pub base_link: String,
    /// Static transforms `"PARENT CHILD X Y Z ROLL PITCH YAW"` (as `--tf`), added to the
    /// recording's `/tf_static`: the IMU mount (rotation and lever arm), the GNSS antenna.
    pub transforms: Vec<String>,
}

impl Default for FramesConfig {
    fn default() -> Self {
        Self {
            base_link: "base_link".into(),
            transforms: Vec::new(),
        }
    }
}

/// Which frame the GNSS fixes are in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum GnssFrame {
    /// `nav_msgs/Odometry` fixes: `odom`; `sensor_msgs/NavSatFix`: ENU.
    #[default]
    Auto,
    /// Already in `odom` (a simulator's `/odometry/gps`, rl's navsat_transform output).
    Odom,
    /// A local ENU frame: the heading between `odom` and ENU is aligned while driving.
    Enu,
}

/// `[eskf.gnss]`: frame, antenna and in-motion alignment ([`super::gnss`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GnssConfig {
    pub frame: GnssFrame,
    /// Antenna position in base (m) when no transform reaches the fix's `frame_id`.
    pub lever_arm_m: [f64; 3],
    /// The alignment is solved once the fixes span this distance (m) …
    pub align_min_distance_m: f64,
    /// … and accepted when its RMS residual is below this (m).
    pub align_max_rms_m: f64,
    /// NavSatFix with covariance type UNKNOWN: this σ per axis (m).
    pub unknown_sigma_m: f64,
}

impl Default for GnssConfig {
    fn default() -> Self {
        Self {
            frame: GnssFrame::Auto,
            lever_arm_m: [0.0; 3],
            align_min_distance_m: 20.0,
            align_max_rms_m: 3.0,
            unknown_sigma_m: 5.0,
        }
    }
}

/// `[eskf.rest]`: gyro bias and noise from the rest a recording starts with
/// ([`super::rest`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RestConfig {
    pub enabled: bool,
    /// The rest must last this long (s) …
    pub min_duration_s: f64,
    /// … with this many gyro samples.
    pub min_samples: u64,
}

impl Default for RestConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            min_duration_s: 1.0,
            min_samples: 10,
        }
    }
}

/// The whole ESKF configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct EskfConfig {
    /// `None`: inertial when `sensors.accel`, else planar.
    pub propagation: Option<Propagation>,
    pub output_rate_hz: f64,
    pub vehicle: VehicleKind,
    pub sensors: SensorsConfig,
    pub imu: ImuConfig,
    pub wheel: WheelConfig,
    pub calibration: CalibrationConfig,
    pub slip: SlipConfig,
    pub init: InitConfig,
    pub topics: TopicsConfig,
    pub frames: FramesConfig,
    pub rest: RestConfig,
    pub gnss: GnssConfig,
}

impl EskfConfig {
    /// Parses reckon TOML: either an `[eskf]` table or the whole document.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let table: toml::Table =
            toml::from_str(text).map_err(|e| ConfigError::Toml(e.to_string()))?;
        let cfg: EskfConfig = match table.get("eskf") {
            Some(v) => v
                .clone()
                .try_into()
                .map_err(|e: toml::de::Error| ConfigError::Toml(format!("[eskf]: {e}")))?,
            None => toml::from_str(text).map_err(|e| ConfigError::Toml(e.to_string()))?,
        };
        cfg.validate()?;
        Ok(cfg)
    }

    /// Defaults for a sensor-set name of the study ([`SensorSet`]'s syntax) and an IMU
    /// profile.
    pub fn for_sensor_set(set: &str, profile: ImuProfile) -> Result<Self, ConfigError> {
        Ok(Self::for_set(set.parse()?, profile))
    }

    /// Defaults for a sensor set and an IMU profile.
    pub fn for_set(set: SensorSet, profile: ImuProfile) -> Self {
        let mut cfg = EskfConfig::default();
        cfg.imu.profile = profile;
        let full = set.has_full_imu();
        cfg.sensors = SensorsConfig {
            wheel: if set.has_wheel() {
                WheelSource::Odometry
            } else {
                WheelSource::Off
            },
            wheel_yaw_rate: true,
            gyro: set.has_gyro(),
            accel: full,
            orientation: full,
            gnss: set.gnss,
            steering: false,
            gnss_until_s: None,
            gnss_sigma_m: 0.05,
            // χ²₂ at 99.9 %, widened by the receiver's own NIS scale (`gnss::GateScale`)
            gnss_reject_nis: 13.8,
            gnss_reacquire_after: 10,
            speed_sign: SpeedSign::Auto,
        };
        cfg
    }

    /// The propagation mode actually used.
    pub fn propagation(&self) -> Propagation {
        self.propagation.unwrap_or(if self.sensors.accel {
            Propagation::Inertial
        } else {
            Propagation::Planar
        })
    }

    /// The process-noise densities.
    pub fn process_noise(&self) -> ProcessNoise {
        let n = self.imu.resolve();
        ProcessNoise {
            gyro_noise_density: n.gyro_noise_density,
            accel_noise_density: n.accel_noise_density,
            gyro_random_walk: n.gyro_random_walk,
            accel_random_walk: n.accel_random_walk,
            gyro_scale_random_walk: self.calibration.gyro_scale_random_walk,
            wheel_scale_random_walk: self.calibration.wheel_scale_random_walk,
            track_random_walk: self.calibration.track_random_walk,
            steer_offset_random_walk: self.calibration.steer_offset_random_walk,
            steer_gain_random_walk: self.calibration.steer_gain_random_walk,
            sideslip_random_walk: self.calibration.sideslip_random_walk,
        }
    }
}
