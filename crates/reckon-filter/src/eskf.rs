//! Error-state Kalman filter (ESKF) with online calibration, slip handling and dead reckoning
//! through GNSS outages (issue 7, `--filter eskf`).
//!
//! # Using it
//! ```no_run
//! use reckon_filter::eskf::{self, EskfConfig, ImuProfile};
//! # let records: Vec<reckon_core::Record> = vec![];
//! // a study sensor set (wheel, wheel+gyro, wheel+imu, imu, each optionally +gnss) …
//! let cfg = EskfConfig::for_sensor_set("wheel+gyro+gnss", ImuProfile::Industrial)?;
//! // … or reckon TOML (`[eskf]` table or whole document): EskfConfig::from_toml_str(text)?
//! let out = eskf::run(&cfg, &records)?;          // sorts by stamp, routes by topic
//! for e in &out.estimates {
//!     // e.state / e.covariance: robot_localization layout x y z roll pitch yaw vx vy vz
//!     // vroll vpitch vyaw ax ay az (see `EskfEstimate::to_rl_estimate`)
//!     let _p_xy = e.position_covariance();
//! }
//! let _json = &out.summary; // serde::Serialize: calibration, calibration_sigma, slip, inputs, nis
//! # Ok::<(), eskf::ConfigError>(())
//! ```
//! Streaming: [`EskfNode::new`], [`EskfNode::process`] per record (time order) returns an
//! estimate when one is due, [`EskfNode::summary`] at the end.
//!
//! # What is estimated
//! Nominal state (see [`state`]): position and velocity in `odom`, attitude `world_from_base`,
//! and calibration states, each switchable ([`CalibrationMask`], `[eskf.calibration]`): gyro
//! bias, accelerometer bias, gyro z scale, wheel-radius scale (common or left/right),
//! effective track width, steering offset and gain, and a tyre sideslip coefficient.
//! The error state (22) uses the **local** attitude error `q = q̂ ⊗ Exp(δθ)` (Solà 2017,
//! "Quaternion kinematics for the error-state Kalman filter", §5.3 and §7).
//!
//! # Models
//! - [`filter`]: inertial propagation (gyro + accelerometer) or planar propagation (wheel
//!   speed + gyro yaw rate, or wheels alone) with `Q_d = σ²Δt` from continuous densities;
//!   generic constraint update with NIS gating and the Joseph form; injection and reset
//!   (`G = I − [½δθ]×`).
//! - [`measure`]: GNSS position (loosely coupled), IMU roll/pitch (never yaw), wheel speed with
//!   non-holonomic constraints, wheel yaw rate against the gyro (raw wheel readings predicted
//!   from the gyro rate, so wheel noise does not bias the scales), steering yaw rate,
//!   zero-velocity and zero-rate updates at standstill.
//! - [`slip`] + the node: slip flags from windowed NIS (wheel and steering yaw rates), a
//!   two-sided CUSUM on the drive-axle against the free-rolling front-axle distance (with onset
//!   and end estimates), single-measurement NIS; flagged epochs inflate the wheel noise, and
//!   with raw encoders the planar propagation then takes the velocity, sideways slide
//!   included, from the front wheels and the steering angle ([`front_axle`]); events, flagged
//!   time and estimated slip intervals are reported.
//! - The wheel yaw rate against the gyro constrains gyro bias/scale and the effective track,
//!   not the wheel-radius scale (it sees only their ratio); the scale is learned from speed
//!   information (GNSS, the accelerometer). AHRS roll/pitch errors are slow: they are fused
//!   at most every `imu.orientation_interval_s` (0.1 s) with the variance scaled by `2T/Δt`
//!   (correlation time T, Δt the spacing of the updates), so the information per second does
//!   not depend on the sample rate while `Δt ≪ T`.
//! - [`config`]: the typed TOML config; noise defaults follow the simulator's IMU profiles and
//!   encoder model (slip noise k: wheel distance variance `k·|Δs|`).
//!
//! Standstill (wheels at rest, and in inertial mode the accelerometer agreeing): the position
//! holds. No process noise enters it (planar mode); the inertial propagation keeps it and its
//! rows of `Φ` as they are (`Eskf::propagate_inertial_at_rest`: a vehicle at rest does not
//! move, as exactly as its zero velocity), and every update at rest leaves it alone
//! ([`consider`]: zero rate, zero velocity, AHRS roll/pitch). The zero-rate update takes the
//! mean gyro rate of a standstill (gathered in blocks of `imu.zero_rate_interval_s`, 0.1 s,
//! less the last hold-off) when it ends, or every 30 s of it, with the per-sample variance
//! over the number of samples plus `imu.gyro_bias_instability`²: the white noise averages
//! out, the bias's wander over a stop does not. In planar mode the heading holds at rest; the
//! gyro's turn since the latest wheel reading at rest is applied when the standstill ends
//! (a slow speed signal still reads 0 after the vehicle pulls away). The zero-velocity update
//! (σ 1 mm/s per sample) runs every `imu.zero_velocity_interval_s` (0.1 s) from the first
//! standing sample on, with the variance over the number of samples since the last one; with
//! the position held, the velocity between two of them no longer reaches it.
//! The wheels' velocity update is left to it while it runs (their zero speed says the same,
//! at several times its σ).

pub mod bench_stream;
pub mod config;
pub mod consider;
pub mod direction;
mod estimator;
pub mod features;
pub mod filter;
pub mod front_axle;
pub mod gnss;
pub mod measure;
pub mod mount;
pub mod node;
pub mod rest;
pub mod slip;
pub mod state;
pub mod yaw_lag;

pub use config::{ConfigError, EskfConfig, ImuProfile, VehicleKind, WheelSource};
pub use estimator::EskfEstimator;
pub use filter::{
    CalibrationMask, Constraint, Eskf, Gate, Geometry, InertialTransition, Outcome, PlanarInput,
    ProcessNoise, Propagation, WheelScaleMode,
};
pub use measure::WheelReading;
pub use node::{
    CalibrationValues, EskfEstimate, EskfNode, EskfRun, EskfSummary, InnovationTotals, InputCounts,
    NisStats, Published, run, run_publishing, run_with,
};
pub use slip::{SlipDetector, SlipReport};
pub use state::{ErrCov, ErrVec, N, NominalState, idx};

#[cfg(test)]
mod tests;
