//! The robot_localization 15-element state, its index constants, masks and common types.
//!
//! Order (rl `filter_common`): `x y z roll pitch yaw vx vy vz vroll vpitch vyaw ax ay az`.
//! Position and orientation are in the world frame (`odom`/`map`, orientation as ZYX Euler
//! angles of `world_from_base`); velocities, angular rates and accelerations are in the body
//! frame (`base_link`). Units: m, rad, m/s, rad/s, m/s².

use nalgebra::{SMatrix, SVector};

/// Number of state elements.
pub const STATE_SIZE: usize = 15;
/// The state vector.
pub type StateVector = SVector<f64, STATE_SIZE>;
/// The 15×15 state covariance.
pub type StateCovariance = SMatrix<f64, STATE_SIZE, STATE_SIZE>;
/// A per-element update mask (`*_config` in rl parameters).
pub type Mask = [bool; STATE_SIZE];

pub const X: usize = 0;
pub const Y: usize = 1;
pub const Z: usize = 2;
pub const ROLL: usize = 3;
pub const PITCH: usize = 4;
pub const YAW: usize = 5;
pub const VX: usize = 6;
pub const VY: usize = 7;
pub const VZ: usize = 8;
pub const VROLL: usize = 9;
pub const VPITCH: usize = 10;
pub const VYAW: usize = 11;
pub const AX: usize = 12;
pub const AY: usize = 13;
pub const AZ: usize = 14;

/// Offsets of the 3-blocks.
pub const POSITION: usize = 0;
pub const ORIENTATION: usize = 3;
pub const LINEAR_VELOCITY: usize = 6;
pub const ANGULAR_VELOCITY: usize = 9;
pub const LINEAR_ACCELERATION: usize = 12;

/// Element names in state order (also the names accepted in reckon's named mask lists).
pub const NAMES: [&str; STATE_SIZE] = [
    "x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz", "vroll", "vpitch", "vyaw", "ax", "ay",
    "az",
];

/// True for the three angle elements (wrapped to (−π, π]).
pub const fn is_angle(i: usize) -> bool {
    i >= ROLL && i <= YAW
}

/// A mask with the named elements set; unknown names are returned as `Err(name)`.
pub fn mask_from_names<'a>(names: impl IntoIterator<Item = &'a str>) -> Result<Mask, String> {
    let mut m = [false; STATE_SIZE];
    for n in names {
        let n = n.trim().to_ascii_lowercase();
        match NAMES.iter().position(|&k| k == n) {
            Some(i) => m[i] = true,
            None => return Err(n),
        }
    }
    Ok(m)
}

/// The names of the set elements of a mask.
pub fn mask_names(mask: &Mask) -> Vec<&'static str> {
    (0..STATE_SIZE)
        .filter(|&i| mask[i])
        .map(|i| NAMES[i])
        .collect()
}

/// Wraps the three angle elements of a state-sized vector to (−π, π].
pub fn wrap_state_angles(x: &mut StateVector) {
    for i in ROLL..=YAW {
        x[i] = reckon_core::rotation::wrap_angle(x[i]);
    }
}

/// One filter output: the state and covariance at `stamp_ns` (the filter time).
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    pub stamp_ns: i64,
    pub state: StateVector,
    pub covariance: StateCovariance,
}

impl Estimate {
    /// Position in the world frame, m.
    pub fn position(&self) -> nalgebra::Vector3<f64> {
        self.state.fixed_rows::<3>(POSITION).into_owned()
    }

    /// Roll, pitch, yaw of `world_from_base`, rad.
    pub fn rpy(&self) -> nalgebra::Vector3<f64> {
        self.state.fixed_rows::<3>(ORIENTATION).into_owned()
    }

    /// Yaw of `world_from_base`, rad.
    pub fn yaw(&self) -> f64 {
        self.state[YAW]
    }

    /// `world_from_base` as a rotation.
    pub fn orientation(&self) -> nalgebra::UnitQuaternion<f64> {
        reckon_core::rotation::quat_from_rpy(self.state[ROLL], self.state[PITCH], self.state[YAW])
    }

    /// Linear velocity in `base_link`, m/s.
    pub fn v_in_base(&self) -> nalgebra::Vector3<f64> {
        self.state.fixed_rows::<3>(LINEAR_VELOCITY).into_owned()
    }

    /// Angular velocity in `base_link`, rad/s.
    pub fn w_in_base(&self) -> nalgebra::Vector3<f64> {
        self.state.fixed_rows::<3>(ANGULAR_VELOCITY).into_owned()
    }

    /// Covariance of (x, y, z, roll, pitch, yaw).
    pub fn pose_covariance(&self) -> nalgebra::Matrix6<f64> {
        self.covariance
            .fixed_view::<6, 6>(POSITION, POSITION)
            .into_owned()
    }

    /// Covariance of (vx, vy, vz, vroll, vpitch, vyaw).
    pub fn twist_covariance(&self) -> nalgebra::Matrix6<f64> {
        self.covariance
            .fixed_view::<6, 6>(LINEAR_VELOCITY, LINEAR_VELOCITY)
            .into_owned()
    }

    /// Whether the state (not the covariance, which a poses-only consumer may skip) is finite.
    pub fn is_finite(&self) -> bool {
        self.state.iter().all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        let m = mask_from_names(["vx", "VYAW", "az"]).unwrap();
        assert!(m[VX] && m[VYAW] && m[AZ]);
        assert_eq!(m.iter().filter(|&&b| b).count(), 3);
        assert_eq!(mask_names(&m), vec!["vx", "vyaw", "az"]);
        assert_eq!(mask_from_names(["speed"]), Err("speed".to_string()));
    }
}
