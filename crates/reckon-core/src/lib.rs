//! reckon-core: the vocabulary every reckon crate shares.
//!
//! - [`time`]: nanosecond stamps as recorded, seconds (f64) inside filters.
//! - [`rotation`]: roll/pitch/yaw ↔ quaternion (ROS `tf2` conventions: intrinsic Z-Y-X,
//!   i.e. `R = Rz(yaw)·Ry(pitch)·Rx(roll)`), angle wrapping.
//! - [`so3`]: hat/vee, Exp/Log and the right Jacobian of SO(3).
//! - [`geodesy`]: WGS-84 ↔ ECEF ↔ local ENU, UTM/UPS, GNSS fixes in a local frame.
//! - [`msg`]: the ROS message types reckon reads and writes (REP-103 axes, REP-105 frames).
//! - [`limits`]: the one table of magnitudes a user may give (times, rates, counts, seeds).
//!
//! Nothing here touches files, clocks or the command line.

pub mod geodesy;
pub mod limits;
pub mod msg;
pub mod rotation;
pub mod so3;
pub mod time;

pub use msg::{Message, Record};

/// Standard gravity, m/s² (the one value of g every reckon crate uses; in ENU the gravity
/// vector is `(0, 0, −GRAVITY)`).
pub const GRAVITY: f64 = 9.80665;
