//! reckon-filter: robot_localization-compatible state estimation, free of I/O.
//!
//! - [`state`]: the 15-element state (x y z roll pitch yaw vx vy vz vroll vpitch vyaw ax ay az),
//!   masks, [`Estimate`].
//! - [`model`]: rl's motion model, its sparse Jacobian and structured covariance propagation.
//! - [`measurement`]: prepared measurements, index selection, variance repair, gating.
//! - [`control`]: the `use_control` term (limits and gains).
//! - [`filter`]: the [`Filter`] trait every kind implements, [`FilterKind`].
//! - [`ekf`], [`ukf`]: the two rl filters; `ekf_kernels` (on explicit vectors, `simd`) and
//!   [`fast`] (auto-vectorised): their kernels; [`dense_ekf`]: the textbook dense EKF of the
//!   same model, the benchmarks' speed baseline.
//! - [`config`]: typed [`FilterConfig`] from rl YAML (ROS 1 / ROS 2) or reckon TOML, presets.
//! - [`sensor_set`]: the sensor sets (`wheel+gyro+gnss` …), one parser for every filter.
//! - [`frames`]: static transforms and lookups.
//! - [`innovation`]: the innovation likelihood (a tuning objective without ground truth).
//! - [`prepare`]: turning messages into measurements (frames, masks, IMU pipeline, gravity).
//! - [`synthetic`]: the standard synthetic stream (benchmarks, numerics tests).
//! - [`bench`](mod@bench): the throughput of each filter's kernel on a standard stream (`reckon bench`).
//! - `lagged`: the saved states and measurements of `smooth_lagged_data`.
//! - [`navsat`]: robot_localization's navsat_transform over recorded fixes (odometry/gps).
//! - [`estimator`]: the [`Estimator`] interface every filter implements, and [`FilterSpec`],
//!   which builds any of them.
//! - [`plain`]: plain integration (speed × heading from the gyro), the baseline of every result.
//! - [`node`]: the rl node loop over [`reckon_core::Record`]s (routing, queue, timing, output).
//! - [`eskf`]: the error-state filter (its own state, model, node and configuration).

// `!(a < b)` is deliberate throughout: it is also true when a value is NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops mirror the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

/// `unrolled!(k < M => { … })`: the body once for each k = 0, 1, … below the compile-time
/// bound M (at most 16), written out. Nested loops whose inner bound is k then have constant
/// bounds and unroll; as a loop, the compiler keeps the nested loops and their counters (on
/// the EKF update's chain of pivots, that cost 7 % of the bench).
macro_rules! unrolled {
    ($k:ident < $m:ident => $body:block) => {
        const { assert!($m <= 16, "unrolled!: the bound is at most 16") };
        unrolled!(@ $k $m $body; 0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15)
    };
    (@ $k:ident $m:ident $body:block; $($i:literal)*) => {
        $(if $i < $m {
            let $k: usize = $i;
            $body
        })*
    };
}

/// `[body(i₀), body(i₁), …]` written out: an array built in place without first filling it
/// with zeros, and without a closure (which would be compiled without the backend's
/// instructions, so every intrinsic in it would become a call).
macro_rules! each_column {
    ($c:ident in $($i:literal)* => $body:expr) => {
        [$({
            let $c: usize = $i;
            $body
        }),*]
    };
}

pub mod bench;
pub mod config;
pub mod control;
pub mod dense_ekf;
pub mod ekf;
mod ekf_kernels;
pub mod eskf;
pub mod estimator;
pub mod fast;
pub mod filter;
pub mod frames;
pub mod innovation;
mod lagged;
pub mod measurement;
pub mod model;
pub mod name;
pub mod navsat;
pub mod node;
pub mod plain;
pub mod prepare;
pub mod sensor_set;
mod simd;
pub mod state;
pub mod synthetic;
#[cfg(test)]
mod test_support;
pub mod ukf;

pub use config::{ConfigError, FilterConfig, SensorConfig, SensorKind, preset, preset_for};
pub use estimator::{Estimator, FilterSpec};
pub use filter::{Filter, FilterKind};
pub use name::{ConfigFormat, Core, FilterName, NotTunable, UnknownFilter, WrongExtension};
pub use node::{InputCounts, Node};
pub use sensor_set::{DeadReckoning, SensorSet, SensorSetError};
pub use simd::backend_name as simd_backend;
pub use state::{Estimate, StateCovariance, StateVector};
