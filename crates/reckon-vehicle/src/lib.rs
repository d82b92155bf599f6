//! reckon-vehicle: the physics of an Ackermann-steered ground vehicle, free of I/O.
//!
//! - [`geometry`]: Ackermann geometry (front- or rear-steered), wheel positions in `base_link`,
//!   inner/outer steer angles (`cot δo − cot δi = track/wheelbase`), per-wheel rolling speeds.
//! - [`dynamics`]: kinematic bicycle blended into a dynamic bicycle with load-dependent,
//!   saturating tyre forces (friction circle), longitudinal slip, payload and centre of gravity,
//!   pneumatic vs solid tyres, steering actuator lag and rate limit.
//! - [`odometry`]: wheel odometry (encoder angles → body twist and integrated pose) with exact
//!   arc integration, four modes and covariance from tick quantisation and slip noise, plus
//!   [`odometry::odometry_from_joint_states`] to recompute odometry from a recording.
//!
//! Frames: `base_link` is the midpoint of the non-steered axle (the rear axle of a
//! front-steered vehicle), x forward, y left, z up (REP-103). Angles in radians, SI units.

pub mod dynamics;
pub mod geometry;
pub mod odometry;

pub use geometry::{
    AckermannGeometry, STEERING_JOINT, SteerAxle, WHEEL_JOINTS, WHEEL_STEER_JOINTS,
};
