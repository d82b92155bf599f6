//! The ESKF node: routes time-ordered [`Record`]s by topic into the filter, keeps per-topic
//! input counts, detects slip and emits estimates in robot_localization's 15-state layout.

mod fix;
mod imu;
mod publish;
mod wheel;

use std::collections::BTreeMap;

use nalgebra::{Matrix3, SMatrix, SVector, Vector2, Vector3};
use reckon_core::geodesy::{Datum, FixOptions, FixStream};
use reckon_core::msg::{Message, Record};
use reckon_core::rotation::quat_from_rpy;
use reckon_core::time::ns_to_s;
use serde::Serialize;

use super::config::{EskfConfig, VehicleKind, WheelSource};
use super::features::{self, Disabled};
use super::filter::{Eskf, Geometry, Outcome, Propagation};
use super::gnss::{Alignment, HeadingAligner};
use super::measure::WheelReading;
use super::mount::Mounts;
use super::rest::{RestCalibrator, RestEstimate, RestOutcome};
use super::slip::{FrontRearCusum, SlipDetector, SlipReport};
use super::state::{ErrCov, ErrVec, NominalState, idx};

/// Per-topic input counts (`fuse --json` `inputs`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct InputCounts {
    pub used: u64,
    pub rejected: u64,
    pub skipped: u64,
}

/// Calibration values (or their 1σ).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct CalibrationValues {
    /// Effective / nominal wheel radius, mean of left and right.
    pub wheel_radius_scale: f64,
    pub wheel_radius_scale_left: f64,
    pub wheel_radius_scale_right: f64,
    /// Gyro bias in base (rad/s); `gyro_bias_z` repeats the z component.
    pub gyro_bias: [f64; 3],
    pub gyro_bias_z: f64,
    /// Accelerometer bias in base (m/s²).
    pub accel_bias: [f64; 3],
    /// Correction `s` in `ω_z = (1+s)(ω_m,z − b_z)`.
    pub gyro_z_scale_correction: f64,
    /// The sensor's scale-factor error `e` in `ω_m,z = (1+e) ω_z + b_z`, `e = 1/(1+s) − 1`.
    pub gyro_z_scale_factor: f64,
    pub track_m: f64,
    pub steer_offset_rad: f64,
    pub steer_gain: f64,
    /// Sideslip coefficient `c_β` (s²/m).
    pub sideslip_coeff: f64,
}

impl CalibrationValues {
    fn of(x: &NominalState) -> Self {
        Self {
            wheel_radius_scale: 0.5 * (x.wheel_scale_left + x.wheel_scale_right),
            wheel_radius_scale_left: x.wheel_scale_left,
            wheel_radius_scale_right: x.wheel_scale_right,
            gyro_bias: [x.gyro_bias.x, x.gyro_bias.y, x.gyro_bias.z],
            gyro_bias_z: x.gyro_bias.z,
            accel_bias: [x.accel_bias.x, x.accel_bias.y, x.accel_bias.z],
            gyro_z_scale_correction: x.gyro_z_scale,
            gyro_z_scale_factor: 1.0 / (1.0 + x.gyro_z_scale) - 1.0,
            track_m: x.track_m,
            steer_offset_rad: x.steer_offset_rad,
            steer_gain: x.steer_gain,
            sideslip_coeff: x.sideslip_coeff,
        }
    }

    fn sigma(p: &ErrCov) -> Self {
        let s = |i: usize| p[(i, i)].max(0.0).sqrt();
        Self {
            wheel_radius_scale: 0.5
                * (p[(idx::KL, idx::KL)] + p[(idx::KR, idx::KR)] + 2.0 * p[(idx::KL, idx::KR)])
                    .max(0.0)
                    .sqrt(),
            wheel_radius_scale_left: s(idx::KL),
            wheel_radius_scale_right: s(idx::KR),
            gyro_bias: [s(idx::BG), s(idx::BG + 1), s(idx::BG + 2)],
            gyro_bias_z: s(idx::BG + 2),
            accel_bias: [s(idx::BA), s(idx::BA + 1), s(idx::BA + 2)],
            gyro_z_scale_correction: s(idx::SGZ),
            gyro_z_scale_factor: s(idx::SGZ),
            track_m: s(idx::TRACK),
            steer_offset_rad: s(idx::STEER_OFFSET),
            steer_gain: s(idx::STEER_GAIN),
            sideslip_coeff: s(idx::SIDESLIP),
        }
    }
}

/// One output of the node.
///
/// `state`/`covariance` use robot_localization's layout
/// `x y z roll pitch yaw vx vy vz vroll vpitch vyaw ax ay az` (position in `odom`, velocities
/// and accelerations in `base_link`), the same as the EKF/UKF `Estimate`, so studies can treat
/// every filter alike. The covariance is `J P Jᵀ` with `J = ∂(rl state)/∂δx`.
#[derive(Debug, Clone, PartialEq)]
pub struct EskfEstimate {
    pub stamp_ns: i64,
    pub state: SVector<f64, 15>,
    pub covariance: SMatrix<f64, 15, 15>,
    pub calibration: CalibrationValues,
}

impl EskfEstimate {
    /// The same numbers as the EKF/UKF [`crate::Estimate`].
    pub fn to_rl_estimate(&self) -> crate::Estimate {
        crate::Estimate {
            stamp_ns: self.stamp_ns,
            state: self.state,
            covariance: self.covariance,
        }
    }

    /// Horizontal position.
    pub fn xy(&self) -> Vector2<f64> {
        Vector2::new(self.state[0], self.state[1])
    }

    /// Position covariance (odom frame) for NEES.
    pub fn position_covariance(&self) -> Matrix3<f64> {
        self.covariance.fixed_view::<3, 3>(0, 0).into_owned()
    }
}

/// Mean NIS of one measurement kind.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct NisStats {
    pub n: u64,
    pub mean: f64,
    pub dof: usize,
}

pub use crate::innovation::InnovationTotals;

/// The summary for `fuse --json`: calibration, slip and inputs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EskfSummary {
    pub calibration: CalibrationValues,
    pub calibration_sigma: CalibrationValues,
    pub slip: SlipReport,
    pub inputs: BTreeMap<String, InputCounts>,
    pub nis: BTreeMap<String, NisStats>,
    /// Capabilities that did not run, with the reason ([`features`]).
    pub disabled: Vec<Disabled>,
    /// Gyro bias and noise from the rest the recording started with.
    pub rest: Option<RestEstimate>,
    /// GNSS: the in-motion alignment, fixes used while waiting for it, NavSatFix skips.
    pub gnss: GnssSummary,
}

/// GNSS part of [`EskfSummary`].
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct GnssSummary {
    /// `odom_from_enu`, once solved.
    pub alignment: Option<Alignment>,
    /// ENU fixes that went into the alignment before it was accepted (not fused).
    pub aligning_fixes: u64,
    /// NavSatFix messages skipped, by reason.
    pub skipped: BTreeMap<String, u64>,
    /// NavSatFix messages with covariance type UNKNOWN (`gnss.unknown_sigma_m` used).
    pub unknown_covariance: u64,
    /// Fixes the innovation gate (`sensors.gnss_reject_nis`) rejected.
    pub rejected: u64,
    /// Fixes taken ungated after `sensors.gnss_reacquire_after` rejections in a row.
    pub reacquired: u64,
    /// The direction tests after stops on a speed without a sign.
    pub direction: super::direction::DirectionReport,
}

#[derive(Debug, Clone, Copy)]
struct WheelEpoch {
    t: f64,
    reading: WheelReading,
    standstill: bool,
    /// No motion within the reading's noise (the standstill hold-off's test).
    quiet: bool,
}

/// The standstill hold-off in periods of the wheel signal (as inspect's rest test trims
/// its zero-speed runs) …
const STANDSTILL_HOLDOFF_PERIODS: f64 = 1.5;
/// … and at least this (s): the window over which inspect's rest test averages the gyro (a
/// creeping turn lasts, noise does not), twice the time constant of a car's speed settling.
const STANDSTILL_SETTLE_S: f64 = 1.0;

/// The gyro's yaw over the IMU samples whose heading a standstill held since the latest
/// wheel reading at rest. A slow speed signal (a 1 Hz bus) still reads 0 for up to one period
/// after the vehicle pulls away, often turning; the standstill ends only at the next reading
/// (or when the gyro says "turning"), and the heading held meanwhile misses the turn. When the
/// standstill ends, the heading turns by the gyro's integral over the samples since the
/// latest reading at rest — what plain integration has there; up to that reading the vehicle
/// stood, and the hold was right.
#[derive(Clone, Debug, Default)]
struct HeldTurn {
    /// `Σ w Δt` (rad): the bias- and scale-corrected z rate the held steps left out.
    yaw: f64,
    /// `Σ ∂w/∂δx Δt`.
    jac: ErrVec,
    /// `Σ q_w Δt` (rad²).
    var: f64,
}

/// Gyro rates gathered for one zero-rate update: their sum, their number, and the stamp the
/// interval started at.
#[derive(Clone, Debug, Default)]
struct PendingRates {
    sum: Vector3<f64>,
    n: u32,
    from: f64,
}

/// Routes records into an [`Eskf`].
#[derive(Debug, Clone)]
pub struct EskfNode {
    /// Shared so that a handler can hold it while it changes the node (no copy per record).
    cfg: std::sync::Arc<EskfConfig>,
    /// Which covariance published estimates carry ([`Self::skip_covariance`],
    /// [`run_publishing`]).
    published: Published,
    geometry: Geometry,
    mode: Propagation,
    filter: Option<Eskf>,
    mounts: Mounts,
    rest: RestCalibrator,
    rest_estimate: Option<RestEstimate>,
    rest_outcome: Option<RestOutcome>,
    /// The heading at the initial rest's first sample.
    rest_start_yaw: Option<f64>,
    /// Gyro white-noise PSD in use ((rad/s)²/Hz): the configured one, or the rest's.
    gyro_psd: f64,
    /// `imu.gyro_bias_instability`² (rad²/s²): the floor of a rest's bias variance.
    bias_floor_var: f64,
    fixes: FixStream,
    aligner: HeadingAligner,
    alignment: Option<Alignment>,
    gnss_waiting: Option<u64>,
    /// Fixes rejected in a row, in all, and taken ungated after such a run.
    gnss_reject_run: u32,
    /// The receiver covariance's scale its fixes show (widens the gate).
    gnss_gate_scale: super::gnss::GateScale,
    gnss_rejected: u64,
    gnss_reacquired: u64,
    /// The direction of travel on an unsigned speed ([`super::direction`]).
    direction: super::direction::DirectionTest,
    t0: Option<f64>,
    t_prop: f64,
    wheel: Option<WheelEpoch>,
    gyro_sum: Vector3<f64>,
    gyro_n: u32,
    gyro_since: f64,
    last_rate: Vector3<f64>,
    last_accel: Vector3<f64>,
    imu_dt: f64,
    /// Stamp of the last roll/pitch update from the IMU's orientation.
    orientation_at: Option<f64>,
    /// Standstill gyro rates not yet fused (`imu.zero_rate_interval_s`).
    zero_rate: PendingRates,
    /// Stamp of the last zero-velocity update of the current standstill
    /// (`imu.zero_velocity_interval_s`).
    zero_velocity_at: Option<f64>,
    /// Mean interval of the wheel messages (s; 0 until two have come): sizes the hold-off.
    wheel_period: f64,
    /// σ of the latest odometry yaw rate (its own variance; 0 when not given).
    wheel_rate_sigma: f64,
    /// Since when neither the wheels (within their noise), the gyro nor the accelerometer
    /// says "moving" (−∞ while the recording has not moved yet); `None` while one does.
    quiet_since: Option<f64>,
    /// Blocks of standstill rates (end stamp, mean rate, samples) held back until the
    /// standstill has lasted [`Self::standstill_holdoff`] beyond them.
    zero_rate_held: std::collections::VecDeque<(f64, Vector3<f64>, u32)>,
    /// The standstill's rates old enough to fuse (their sum, number and first block's end),
    /// fused as one zero-rate update when the standstill ends or has gathered 30 s.
    stop_rates: PendingRates,
    /// The gyro's turn over the held heading since the latest wheel reading at rest (planar
    /// mode): applied when the standstill ends ([`HeldTurn`]).
    held_turn: HeldTurn,
    counts: BTreeMap<String, InputCounts>,
    /// The odometry topic whose yaw rate has a "not measured" variance, once seen.
    yaw_rate_unmeasured: Option<String>,
    /// Forward-speed PSD the odometry's own twist variance implies (m²/s: the sample variance
    /// times the sample interval), 0 until a message carries one.
    speed_psd_of_odometry: f64,
    /// Whether the wheel yaw rate is simultaneous with the gyro (fused only once it is).
    yaw_lag: super::yaw_lag::YawLagCheck,
    /// Mean NIS per update kind, in first-update order (a handful of kinds, looked up at
    /// every update).
    nis: Vec<(&'static str, NisStats)>,
    innovations: InnovationTotals,
    slip: SlipDetector,
    next_output_s: f64,
    last_t: f64,
    last_steer: Option<f64>,
    nis_window: std::collections::VecDeque<f64>,
    steer_window: std::collections::VecDeque<f64>,
    fr_cusum: FrontRearCusum,
}

impl EskfNode {
    /// A node for `cfg` (validate it first with [`EskfConfig::validate`]).
    pub fn new(cfg: EskfConfig) -> Self {
        let transforms: Vec<_> = cfg
            .frames
            .transforms
            .iter()
            .filter_map(|t| super::mount::parse_transform(t).ok())
            .collect();
        let mut node = Self::bare(cfg);
        for t in &transforms {
            // validated with the config; a degenerate one is refused by `add_transform`
            let _ = node.add_transform(t);
        }
        node
    }

    /// Publishes estimates without their covariance (every entry NaN), for a consumer that
    /// writes poses only (a TUM file): the 15×15 propagation of the error covariance is the
    /// costliest part of an estimate. The filter itself is unchanged.
    pub fn skip_covariance(&mut self) {
        self.published = Published::None;
    }

    /// Which covariance published estimates carry.
    pub fn set_published(&mut self, published: Published) {
        self.published = published;
    }

    /// Adds a static transform (`--tf`), as if it came on `/tf_static`.
    pub fn add_transform(&mut self, t: &reckon_core::msg::TransformStamped) -> Result<(), String> {
        self.mounts.insert(t)
    }

    fn bare(cfg: EskfConfig) -> Self {
        let geometry = cfg.wheel.geometry();
        let mode = cfg.propagation();
        let slip = SlipDetector::new(&cfg.slip);
        let imu = cfg.imu.resolve();
        let direction = super::direction::DirectionTest::new(
            cfg.sensors.gnss
                && cfg.sensors.wheel == WheelSource::Odometry
                && cfg.sensors.speed_sign == super::config::SpeedSign::Auto,
        );
        Self {
            published: Published::Full,
            geometry,
            mode,
            filter: None,
            mounts: Mounts::new(&cfg.frames.base_link, cfg.imu.base_from_imu_rpy),
            rest: RestCalibrator::new(cfg.rest.min_duration_s, cfg.rest.min_samples),
            rest_estimate: None,
            rest_outcome: None,
            rest_start_yaw: None,
            gyro_psd: imu.gyro_noise_density.powi(2),
            bias_floor_var: imu.gyro_bias_instability.powi(2),
            fixes: FixStream::new(
                Datum::FirstGoodFix,
                FixOptions {
                    unknown_covariance: nalgebra::Matrix3::identity()
                        * cfg.gnss.unknown_sigma_m.powi(2),
                    ..FixOptions::default()
                },
            )
            .expect("first-fix datum"),
            aligner: HeadingAligner::new(cfg.gnss.align_min_distance_m, cfg.gnss.align_max_rms_m),
            cfg: std::sync::Arc::new(cfg),
            alignment: None,
            gnss_waiting: None,
            gnss_reject_run: 0,
            gnss_gate_scale: Default::default(),
            gnss_rejected: 0,
            gnss_reacquired: 0,
            direction,
            t0: None,
            t_prop: 0.0,
            wheel: None,
            gyro_sum: Vector3::zeros(),
            gyro_n: 0,
            gyro_since: 0.0,
            last_rate: Vector3::zeros(),
            last_accel: Vector3::zeros(),
            imu_dt: 0.01,
            orientation_at: None,
            zero_rate: PendingRates::default(),
            zero_velocity_at: None,
            wheel_period: 0.0,
            wheel_rate_sigma: 0.0,
            quiet_since: Some(f64::NEG_INFINITY),
            zero_rate_held: std::collections::VecDeque::new(),
            stop_rates: PendingRates::default(),
            held_turn: HeldTurn::default(),
            counts: BTreeMap::new(),
            yaw_rate_unmeasured: None,
            speed_psd_of_odometry: 0.0,
            yaw_lag: Default::default(),
            nis: Vec::new(),
            innovations: InnovationTotals::default(),
            slip,
            next_output_s: f64::NEG_INFINITY,
            last_t: 0.0,
            last_steer: None,
            nis_window: std::collections::VecDeque::new(),
            steer_window: std::collections::VecDeque::new(),
            fr_cusum: FrontRearCusum::default(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &EskfConfig {
        &self.cfg
    }

    /// The filter, once initialised.
    pub fn filter(&self) -> Option<&Eskf> {
        self.filter.as_ref()
    }

    /// Whether slip is flagged now.
    pub fn slip_flagged(&self) -> bool {
        self.slip.is_flagged()
    }

    fn count(&mut self, topic: &str) -> &mut InputCounts {
        entry(&mut self.counts, topic)
    }

    /// Innovation likelihood of every update applied so far ([`InnovationTotals`]).
    pub fn innovations(&self) -> InnovationTotals {
        self.innovations
    }

    fn record_nis(&mut self, kind: &'static str, dof: usize, o: &Outcome) {
        if let (Some(nll), Some(nis)) = (o.nll(dof), o.nis())
            && nll.is_finite()
        {
            self.innovations.add(nll, nis, dof);
        }
        if let Some(nis) = o.nis() {
            let at = match self.nis.iter().position(|(k, _)| *k == kind) {
                Some(at) => at,
                None => {
                    self.nis.push((kind, NisStats::default()));
                    self.nis.len() - 1
                }
            };
            let s = &mut self.nis[at].1;
            s.n += 1;
            s.dof = dof;
            s.mean += (nis - s.mean) / s.n as f64;
        }
    }

    fn init(&mut self, t: f64) {
        let c = &self.cfg;
        let mut x = NominalState::new(c.wheel.track_m);
        x.p_in_world = Vector3::from(c.init.position);
        let [r, p, y] = c.init.rpy;
        x.world_from_base = if self.mode == Propagation::Planar {
            quat_from_rpy(0.0, 0.0, y)
        } else {
            quat_from_rpy(r, p, y)
        };
        let imu = c.imu.resolve();
        let mut p0 = ErrCov::zeros();
        let set = |p0: &mut ErrCov, i: usize, s: f64| p0[(i, i)] = s * s;
        for i in 0..3 {
            set(&mut p0, idx::P + i, c.init.position_sigma_m);
            set(&mut p0, idx::V + i, c.init.velocity_sigma_mps);
            set(&mut p0, idx::BG + i, imu.gyro_turn_on_bias);
            set(&mut p0, idx::BA + i, imu.accel_turn_on_bias);
        }
        set(&mut p0, idx::TH, c.init.roll_pitch_sigma_rad);
        set(&mut p0, idx::TH + 1, c.init.roll_pitch_sigma_rad);
        set(&mut p0, idx::TH + 2, c.init.yaw_sigma_rad);
        set(&mut p0, idx::SGZ, imu.gyro_scale_factor);
        set(&mut p0, idx::KL, c.calibration.wheel_scale_sigma);
        set(&mut p0, idx::KR, c.calibration.wheel_scale_sigma);
        set(&mut p0, idx::TRACK, c.calibration.track_sigma_m);
        set(
            &mut p0,
            idx::STEER_OFFSET,
            c.calibration.steer_offset_sigma_rad,
        );
        set(&mut p0, idx::STEER_GAIN, c.calibration.steer_gain_sigma);
        set(&mut p0, idx::SIDESLIP, c.calibration.sideslip_sigma);
        x.sideslip_coeff = c.calibration.sideslip_coeff;
        x.wheel_scale_left = c.calibration.wheel_scale_prior;
        x.wheel_scale_right = c.calibration.wheel_scale_prior;
        let mask = features::effective_mask(c);
        let mut f = Eskf::new(x, p0, c.process_noise(), self.geometry, self.mode, mask);
        if self.yaw_rate_unmeasured.is_some() {
            wheel::freeze_unobserved(&mut f, c.sensors.gnss);
        }
        self.filter = Some(f);
        self.t_prop = t;
        self.gyro_since = t;
    }

    /// Processes one record (records must come in time order). Returns an estimate when the
    /// record advanced the filter and an output is due.
    /// Which records [`EskfNode::process`] reads (`/tf_static` and the configured inputs); a
    /// replay may pass over the others undecoded. (The first record read sets the clock
    /// origin that `sensors.gnss_until_s` counts from.)
    pub fn topic_filter(&self) -> impl Fn(&str) -> bool + Send + Sync + 'static {
        let (t, s) = (&self.cfg.topics, &self.cfg.sensors);
        let mut topics = vec![t.tf_static.clone(), t.imu.clone()];
        match s.wheel {
            WheelSource::Odometry => topics.push(t.wheel_odom.clone()),
            WheelSource::JointStates => topics.push(t.joint_states.clone()),
            WheelSource::Off => {}
        }
        if s.gnss {
            topics.push(t.gnss.clone());
        }
        move |topic: &str| topics.iter().any(|t| t == topic)
    }

    pub fn process(&mut self, rec: &Record) -> Option<EskfEstimate> {
        let t = ns_to_s(rec.stamp_ns());
        if self.t0.is_none() {
            self.t0 = Some(t);
        }
        self.last_t = self.last_t.max(t);
        let topics = &self.cfg.topics;
        let advanced = if rec.topic == topics.tf_static {
            if let Message::Tf(v) = &rec.msg {
                for tf in v {
                    if self.mounts.insert(tf).is_err() {
                        self.count(&rec.topic).skipped += 1;
                    }
                }
            }
            false
        } else if rec.topic == topics.imu {
            match &rec.msg {
                Message::Imu(m) => self.on_imu(&rec.topic, t, m),
                _ => self.skip(&rec.topic),
            }
        } else if rec.topic == topics.wheel_odom && self.cfg.sensors.wheel == WheelSource::Odometry
        {
            match &rec.msg {
                Message::Odometry(m) => self.on_wheel_odometry(&rec.topic, t, m),
                _ => self.skip(&rec.topic),
            }
        } else if rec.topic == topics.joint_states
            && self.cfg.sensors.wheel == WheelSource::JointStates
        {
            match &rec.msg {
                Message::JointState(m) => self.on_joint_states(&rec.topic, t, m),
                _ => self.skip(&rec.topic),
            }
        } else if rec.topic == topics.gnss && self.cfg.sensors.gnss {
            match &rec.msg {
                Message::Odometry(m) => self.on_gnss_odometry(&rec.topic, t, m),
                Message::NavSatFix(m) => self.on_gnss_navsat(&rec.topic, t, m),
                _ => {
                    self.skip(&rec.topic);
                }
            }
            false
        } else {
            false
        };
        if advanced && t >= self.next_output_s {
            if self.cfg.output_rate_hz > 0.0 {
                let step = 1.0 / self.cfg.output_rate_hz;
                self.next_output_s = if self.next_output_s.is_finite() {
                    (self.next_output_s + step).max(t)
                } else {
                    t + step
                };
            }
            return self.estimate(rec.stamp_ns());
        }
        None
    }

    fn skip(&mut self, topic: &str) -> bool {
        self.count(topic).skipped += 1;
        false
    }

    /// Whether the vehicle is at rest now: the wheels say so and — where a turn on the spot
    /// would leave the measured wheel data at zero (no wheel yaw rate on a vehicle that can
    /// turn in place) — the gyro agrees.
    fn at_rest(&self, rate_z: f64) -> bool {
        let wheels = self.wheel.map(|w| w.standstill).unwrap_or(false);
        if !wheels {
            return false;
        }
        if self.cfg.vehicle == VehicleKind::Ackermann || self.wheel_yaw_rate_fused() {
            return true;
        }
        let w = self
            .filter
            .as_ref()
            .map(|f| f.corrected_rate(&Vector3::new(0.0, 0.0, rate_z)).z)
            .unwrap_or(rate_z);
        w.abs() < self.cfg.wheel.standstill_gyro_rate
    }

    /// How long the wheels, the gyro and the accelerometer must all have said "at rest"
    /// before a standstill begins, and how long after a zero-rate sample the standstill must
    /// still last for the sample to be fused: [`STANDSTILL_HOLDOFF_PERIODS`] periods of the
    /// wheel signal, at least [`STANDSTILL_SETTLE_S`]. A slow or dead-banded speed reads 0
    /// while the vehicle still creeps and turns into a stop and already creeps out of it,
    /// with yaw rates the gyro test cannot tell from noise at first; a zero-rate update
    /// there takes the turn for gyro bias, and the heading held at rest misses it.
    fn standstill_holdoff(&self) -> f64 {
        (STANDSTILL_HOLDOFF_PERIODS * self.wheel_period).max(STANDSTILL_SETTLE_S)
    }

    /// The gyro says the vehicle turns, whatever the wheels read: the bias-corrected z rate
    /// beyond eight per-sample σ of the gyro noise in use (the rest's own where it measured
    /// one). A slow speed signal (a 1 Hz vehicle bus) still reads 0 while the vehicle creeps
    /// and turns after a stop; a zero-rate update there would take the turn for gyro bias.
    fn gyro_says_turning(&self, rate: &Vector3<f64>) -> bool {
        let Some(f) = self.filter.as_ref() else {
            return false;
        };
        if !self.cfg.sensors.gyro {
            return false;
        }
        let w = f.corrected_rate(rate).z;
        let sigma = (self.gyro_psd / self.imu_dt.max(1e-4)).sqrt();
        w.abs() > 8.0 * sigma
    }

    /// Inertial mode: the IMU sample says the vehicle accelerates, whatever the wheels read.
    /// The horizontal part of the inertial acceleration `f − b_a + Rᵀg` (base frame) above
    /// `wheel.standstill_accel_mps2`, or five per-sample σ of the accelerometer noise,
    /// vetoes the wheels' standstill: a wheel reading of zero ticks only bounds the speed by
    /// one tick per encoder period (0.02 m/s at 4096 ticks, 50 Hz), and the first ticks of a
    /// departure come tens of milliseconds after the motion began. A zero-velocity update
    /// there (σ 1 mm/s at the IMU rate) while the accelerometer reads the launch pulls the
    /// accelerometer bias by milli-g and leaves it over-confident for the whole run (issue 14:
    /// ESKF wheel + IMU ANEES 77 on one seed of thesis-route, 0.03 m/s² of bias error).
    fn accel_says_moving(&self, accel: &Vector3<f64>) -> bool {
        if self.mode != Propagation::Inertial || !self.cfg.sensors.accel {
            return false;
        }
        let Some(f) = self.filter.as_ref() else {
            return false;
        };
        let a = accel - f.x.accel_bias
            + f.x.world_from_base.inverse_transform_vector(&Vector3::new(
                0.0,
                0.0,
                -super::filter::GRAVITY,
            ));
        let sigma = self.cfg.imu.resolve().accel_noise_density / self.imu_dt.max(1e-4).sqrt();
        a.x.hypot(a.y) > self.cfg.wheel.standstill_accel_mps2.max(5.0 * sigma)
    }

    /// The rest the recording starts with: collect, and at the first motion take the bias
    /// and noise ([`super::rest`]).
    fn rest_step(&mut self, t: f64, rate: &Vector3<f64>, standstill: bool) {
        if !self.cfg.rest.enabled || !self.cfg.sensors.gyro || self.rest.is_finished() {
            return;
        }
        if self.wheel.is_none() {
            return; // no wheel data yet: rest unknown
        }
        if standstill {
            if self.rest_start_yaw.is_none() {
                self.rest_start_yaw = self
                    .filter
                    .as_ref()
                    .map(|f| f.x.world_from_base.euler_angles().2);
            }
            self.rest.add(t, rate);
            return;
        }
        let Some(outcome) = self.rest.finish() else {
            return;
        };
        self.rest_outcome = Some(outcome);
        let RestOutcome::Estimated(e) = outcome else {
            return;
        };
        self.rest_estimate = Some(e);
        // the rest's own estimate stands for its samples
        self.stop_rates = PendingRates::default();
        let Some(f) = self.filter.as_mut() else {
            return;
        };
        // The bias is the rest's mean rate, so the rate less the bias integrates to no turn
        // over the rest: where the standstill test took the unknown bias for a turn (a noise
        // model far below the gyro's), the heading it integrated is taken back.
        if let Some(yaw0) = self.rest_start_yaw {
            let turned =
                reckon_core::rotation::wrap_angle(f.x.world_from_base.euler_angles().2 - yaw0);
            f.x.world_from_base =
                nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -turned)
                    * f.x.world_from_base;
        }
        let n = e.samples as f64;
        for k in 0..3 {
            let i = idx::BG + k;
            if !f.is_active(i) {
                continue;
            }
            f.x.gyro_bias[k] = e.gyro_bias[k];
            let var = (e.gyro_sample_sigma[k].powi(2) / n)
                .max(f.noise.gyro_random_walk.powi(2) * e.duration_s)
                + self.bias_floor_var;
            f.p.row_mut(i).fill(0.0);
            f.p.column_mut(i).fill(0.0);
            f.p[(i, i)] = var;
        }
        let psd = e.gyro_noise_density_z.powi(2);
        if psd > self.gyro_psd {
            self.gyro_psd = psd;
            f.noise.gyro_noise_density = e.gyro_noise_density_z;
        }
    }

    fn speed_psd(&self, u: f64, w: f64) -> (f64, f64) {
        let infl = if self.slip.is_flagged() {
            self.cfg.slip.inflation
        } else {
            1.0
        };
        let (q_u, q_l) = self.cfg.wheel.speed_psd(u, w);
        let q_u = if u == 0.0 {
            q_u
        } else {
            q_u.max(self.speed_psd_of_odometry)
        };
        (q_u * infl, q_l * infl)
    }

    /// Calibration, slip and input summary.
    pub fn summary(&self) -> EskfSummary {
        let (cal, sig) = match &self.filter {
            Some(f) => (CalibrationValues::of(&f.x), CalibrationValues::sigma(&f.p)),
            None => Default::default(),
        };
        EskfSummary {
            calibration: cal,
            calibration_sigma: sig,
            slip: self.slip.report(self.last_t),
            inputs: self.counts.clone(),
            nis: self.nis.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
            disabled: self.disabled(),
            rest: self.rest_estimate,
            gnss: GnssSummary {
                alignment: self.alignment,
                aligning_fixes: self.gnss_waiting.unwrap_or(0),
                skipped: self
                    .fixes
                    .skipped
                    .iter()
                    .map(|(k, v)| (k.to_string(), *v))
                    .collect(),
                unknown_covariance: self.fixes.unknown_covariance,
                rejected: self.gnss_rejected,
                reacquired: self.gnss_reacquired,
                direction: self.direction.report(),
            },
        }
    }

    /// Whether wheel yaw rates are fused: configured and measured by the recording.
    fn wheel_yaw_rate_fused(&self) -> bool {
        self.wheel_yaw_rate_usable()
            && matches!(
                self.yaw_lag.verdict(),
                super::yaw_lag::Verdict::Simultaneous { .. }
            )
    }

    /// The configuration and the messages let the wheel yaw rate be fused (its timing against
    /// the gyro aside).
    fn wheel_yaw_rate_usable(&self) -> bool {
        features::wheel_yaw_rate_measured(&self.cfg) && self.yaw_rate_unmeasured.is_none()
    }

    /// The wheel yaw rate waits for the timing check ([`super::yaw_lag`]).
    fn yaw_lag_pending(&self) -> bool {
        self.cfg.sensors.gyro
            && self.wheel_yaw_rate_usable()
            && self.yaw_lag.verdict() == super::yaw_lag::Verdict::Pending
    }

    /// [`features::disabled_by_config`] plus what the recording left off.
    fn disabled(&self) -> Vec<Disabled> {
        let mut v = features::disabled_by_config(&self.cfg);
        if let super::yaw_lag::Verdict::Late { lag_s, correlation } = self.yaw_lag.verdict()
            && self.wheel_yaw_rate_usable()
        {
            v.push(Disabled {
                feature: "wheel_yaw_rate",
                reason: format!(
                    "{}: twist.angular.z {} the gyro by {:.0} ms (correlation {:.2}): fused as \
                     simultaneous it would pull the gyro calibration",
                    self.cfg.topics.wheel_odom,
                    if lag_s >= 0.0 { "lags" } else { "leads" },
                    lag_s.abs() * 1e3,
                    correlation
                ),
            });
        }
        if let Some(topic) = &self.yaw_rate_unmeasured {
            v.push(Disabled {
                feature: "wheel_yaw_rate",
                reason: format!(
                    "{topic}: twist.angular.z has a variance of {} or more (not measured)",
                    features::NOT_MEASURED_VARIANCE
                ),
            });
            v.push(Disabled {
                feature: "track_width",
                reason: "only a measured wheel yaw rate observes it".into(),
            });
            if !self.cfg.sensors.gnss {
                v.push(Disabled {
                    feature: "gyro_z_scale",
                    reason: "no yaw reference: the wheel yaw rate is not measured and there is \
                             no GNSS"
                        .into(),
                });
            }
        }
        if self.cfg.rest.enabled && self.cfg.sensors.gyro {
            let why = match self.rest_outcome {
                Some(RestOutcome::Estimated(_)) => None,
                Some(RestOutcome::TooShort {
                    duration_s,
                    samples,
                }) => Some(format!(
                    "the recording starts with {duration_s:.2} s ({samples} gyro samples) at rest; \
                     rest.min_duration_s = {} and rest.min_samples = {} are needed",
                    self.cfg.rest.min_duration_s, self.cfg.rest.min_samples
                )),
                None if self.rest.is_finished() => None,
                None => Some("the vehicle never moved".to_string()),
            };
            if let Some(reason) = why {
                v.push(Disabled {
                    feature: "rest_calibration",
                    reason,
                });
            }
        }
        if self.cfg.sensors.gnss {
            let topic = &self.cfg.topics.gnss;
            let used = self.counts.get(topic).map(|c| c.used).unwrap_or(0);
            if used == 0 {
                v.push(Disabled {
                    feature: "gnss",
                    reason: format!("no fix on {topic} was fused"),
                });
            }
            if self.gnss_waiting.is_some() && self.alignment.is_none() {
                v.push(Disabled {
                    feature: "heading_alignment",
                    reason: format!(
                        "the ENU fixes never spanned gnss.align_min_distance_m = {} m with an \
                         RMS residual below gnss.align_max_rms_m = {} m",
                        self.cfg.gnss.align_min_distance_m, self.cfg.gnss.align_max_rms_m
                    ),
                });
            }
        }
        v
    }
}

/// Result of [`run`].
#[derive(Debug, Clone)]
pub struct EskfRun {
    pub estimates: Vec<EskfEstimate>,
    pub summary: EskfSummary,
}

/// Validates `cfg`, then runs a node over `records` (sorted by stamp, stable).
pub fn run(cfg: &EskfConfig, records: &[Record]) -> Result<EskfRun, super::config::ConfigError> {
    let mut estimates = Vec::new();
    let summary = run_with(cfg, records, &mut |e| estimates.push(e))?;
    Ok(EskfRun { estimates, summary })
}

/// [`run`] handing each estimate to `sink` as it is produced (nothing collected), returning
/// the node's summary.
pub fn run_with(
    cfg: &EskfConfig,
    records: &[Record],
    sink: &mut dyn FnMut(EskfEstimate),
) -> Result<EskfSummary, super::config::ConfigError> {
    run_publishing(cfg, records, Published::Full, sink)
}

/// Which covariance [`EskfNode`]'s estimates carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Published {
    /// The whole 15×15 covariance of the rl-layout state.
    Full,
    /// Its 6×6 pose block only, the other entries NaN: for a consumer that reads the position
    /// and yaw covariance alone (NEES, the tune NLL). The entries are the full covariance's,
    /// bit for bit, without the velocity, rate and acceleration blocks and the wheel-speed
    /// variance.
    Pose,
    /// None (every entry NaN).
    None,
}

/// [`run_with`] with estimates carrying the covariance `published` names.
pub fn run_publishing(
    cfg: &EskfConfig,
    records: &[Record],
    published: Published,
    sink: &mut dyn FnMut(EskfEstimate),
) -> Result<EskfSummary, super::config::ConfigError> {
    cfg.validate()?;
    let mut node = EskfNode::new(cfg.clone());
    node.published = published;
    let mut step = |r: &Record| {
        if let Some(e) = node.process(r) {
            sink(e);
        }
    };
    // a recording in stamp order (every simulated one) is replayed as it is, without the
    // stable sort's index (the same order either way)
    if records.is_sorted_by_key(Record::stamp_ns) {
        records.iter().for_each(&mut step);
    } else {
        let mut order: Vec<usize> = (0..records.len()).collect();
        order.sort_by_key(|&i| records[i].stamp_ns());
        order.iter().for_each(|&i| step(&records[i]));
    }
    Ok(node.summary())
}

/// `map[key]`, inserted as the default the first time: the key is copied into a `String`
/// only then (a node looks the topic up for every record it reads).
fn entry<'a, V: Default>(map: &'a mut BTreeMap<String, V>, key: &str) -> &'a mut V {
    if !map.contains_key(key) {
        map.insert(key.to_string(), V::default());
    }
    map.get_mut(key).expect("inserted above")
}
