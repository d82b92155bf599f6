//! Nominal state, error-state layout and the ⊞/⊟ operations of the ESKF.
//!
//! The error state δx ∈ ℝ²² lives on the tangent space of the nominal state x:
//!
//! | block | indices | meaning | injection x ⊞ δx |
//! |---|---|---|---|
//! | δp | 0..3 | position error in `odom` (world) | p + δp |
//! | δv | 3..6 | velocity error in `odom` | v + δv |
//! | δθ | 6..9 | **local** attitude error, body frame | q ⊗ Exp(δθ) |
//! | δb_g | 9..12 | gyro bias (base frame, rad/s) | b_g + δb_g |
//! | δb_a | 12..15 | accelerometer bias (base frame, m/s²) | b_a + δb_a |
//! | δs_gz | 15 | gyro z scale correction (unitless) | s + δs |
//! | δk_L | 16 | wheel-radius scale, left (or common) | k_L + δk_L |
//! | δk_R | 17 | wheel-radius scale, right | k_R + δk_R |
//! | δW | 18 | effective track width (m) | W + δW |
//! | δδ₀ | 19 | steering-angle offset (rad) | δ₀ + δδ₀ |
//! | δg_s | 20 | steering-angle gain (unitless) | g + δg |
//! | δc_β | 21 | sideslip coefficient (s²/m): lateral base velocity `c_β·u²·ω` | c + δc |
//!
//! The attitude error is the *local* (right) perturbation `q_true = q̂ ⊗ Exp(δθ)` of
//! Solà, "Quaternion kinematics for the error-state Kalman filter" (2017), §5.3 / §7.2 with
//! `Exp(φ) = [cos(|φ|/2), sin(|φ|/2) φ/|φ|]`. Its ⊟ is `Log(q̂⁻¹ ⊗ q)`.

use nalgebra::{SMatrix, SVector, UnitQuaternion, Vector3};
use reckon_core::so3;

/// Dimension of the error state.
pub const N: usize = 22;
/// Error-state vector.
pub type ErrVec = SVector<f64, N>;
/// Error-state covariance.
pub type ErrCov = SMatrix<f64, N, N>;

/// Indices of the error-state blocks (first index of each block).
pub mod idx {
    /// Position δp (3).
    pub const P: usize = 0;
    /// Velocity δv (3).
    pub const V: usize = 3;
    /// Local attitude error δθ (3).
    pub const TH: usize = 6;
    /// Gyro bias (3).
    pub const BG: usize = 9;
    /// Accelerometer bias (3).
    pub const BA: usize = 12;
    /// Gyro z scale correction (1).
    pub const SGZ: usize = 15;
    /// Wheel-radius scale, left or common (1).
    pub const KL: usize = 16;
    /// Wheel-radius scale, right (1).
    pub const KR: usize = 17;
    /// Effective track width (1).
    pub const TRACK: usize = 18;
    /// Steering-angle offset (1).
    pub const STEER_OFFSET: usize = 19;
    /// Steering-angle gain (1).
    pub const STEER_GAIN: usize = 20;
    /// Sideslip coefficient (1).
    pub const SIDESLIP: usize = 21;
}

/// Nominal (large-signal) state.
///
/// Calibration conventions (what the sensors are corrected with):
/// - corrected angular rate in base: `ω = D(s)·(ω_m − b_g)`, `D(s) = diag(1, 1, 1 + s)`;
/// - corrected specific force in base: `f = f_m − b_a`;
/// - wheel rim speed: `u = k·r_nom·ω_wheel` (`k_L`, `k_R`; equal in common mode);
/// - yaw rate from the rear differential: `(u_R − u_L)/W`;
/// - steering: effective angle `δ = g_s·δ_m + δ₀`;
/// - sideslip of the base (rear-axle midpoint) in a turn: `v_lat = c_β·u²·ω`. Linear tyres
///   give `α_r ≈ a_y/(g·C_α/F_z)` and `v_lat = −u·α_r`, so `c_β ≈ −1/(g·C_α/F_z)`
///   (docs/sensor-models.md §2.4); it changes with load, hence a calibration state.
#[derive(Debug, Clone, PartialEq)]
pub struct NominalState {
    pub p_in_world: Vector3<f64>,
    pub v_in_world: Vector3<f64>,
    pub world_from_base: UnitQuaternion<f64>,
    pub gyro_bias: Vector3<f64>,
    pub accel_bias: Vector3<f64>,
    pub gyro_z_scale: f64,
    pub wheel_scale_left: f64,
    pub wheel_scale_right: f64,
    pub track_m: f64,
    pub steer_offset_rad: f64,
    pub steer_gain: f64,
    pub sideslip_coeff: f64,
}

impl NominalState {
    /// Identity pose, zero velocity and biases, nominal calibration with track `track_m`.
    pub fn new(track_m: f64) -> Self {
        Self {
            p_in_world: Vector3::zeros(),
            v_in_world: Vector3::zeros(),
            world_from_base: UnitQuaternion::identity(),
            gyro_bias: Vector3::zeros(),
            accel_bias: Vector3::zeros(),
            gyro_z_scale: 0.0,
            wheel_scale_left: 1.0,
            wheel_scale_right: 1.0,
            track_m,
            steer_offset_rad: 0.0,
            steer_gain: 1.0,
            sideslip_coeff: 0.0,
        }
    }

    /// Injection `x ⊞ δx` (Solà 2017 eq. 282–283 with local attitude error).
    pub fn plus(&self, dx: &ErrVec) -> Self {
        let mut x = self.clone();
        x.inject(dx);
        x
    }

    /// In-place injection `x ← x ⊞ δx`.
    pub fn inject(&mut self, dx: &ErrVec) {
        self.p_in_world += dx.fixed_rows::<3>(idx::P);
        self.v_in_world += dx.fixed_rows::<3>(idx::V);
        let dth: Vector3<f64> = dx.fixed_rows::<3>(idx::TH).into_owned();
        self.world_from_base =
            UnitQuaternion::new_normalize((self.world_from_base * so3::exp(&dth)).into_inner());
        self.gyro_bias += dx.fixed_rows::<3>(idx::BG);
        self.accel_bias += dx.fixed_rows::<3>(idx::BA);
        self.gyro_z_scale += dx[idx::SGZ];
        self.wheel_scale_left += dx[idx::KL];
        self.wheel_scale_right += dx[idx::KR];
        self.track_m += dx[idx::TRACK];
        self.steer_offset_rad += dx[idx::STEER_OFFSET];
        self.steer_gain += dx[idx::STEER_GAIN];
        self.sideslip_coeff += dx[idx::SIDESLIP];
    }

    /// Difference `self ⊟ other` such that `other ⊞ (self ⊟ other) = self`.
    pub fn minus(&self, other: &Self) -> ErrVec {
        let mut dx = ErrVec::zeros();
        dx.fixed_rows_mut::<3>(idx::P)
            .copy_from(&(self.p_in_world - other.p_in_world));
        dx.fixed_rows_mut::<3>(idx::V)
            .copy_from(&(self.v_in_world - other.v_in_world));
        let dq = other.world_from_base.inverse() * self.world_from_base;
        dx.fixed_rows_mut::<3>(idx::TH).copy_from(&so3::log(&dq));
        dx.fixed_rows_mut::<3>(idx::BG)
            .copy_from(&(self.gyro_bias - other.gyro_bias));
        dx.fixed_rows_mut::<3>(idx::BA)
            .copy_from(&(self.accel_bias - other.accel_bias));
        dx[idx::SGZ] = self.gyro_z_scale - other.gyro_z_scale;
        dx[idx::KL] = self.wheel_scale_left - other.wheel_scale_left;
        dx[idx::KR] = self.wheel_scale_right - other.wheel_scale_right;
        dx[idx::TRACK] = self.track_m - other.track_m;
        dx[idx::STEER_OFFSET] = self.steer_offset_rad - other.steer_offset_rad;
        dx[idx::STEER_GAIN] = self.steer_gain - other.steer_gain;
        dx[idx::SIDESLIP] = self.sideslip_coeff - other.sideslip_coeff;
        dx
    }

    /// Rotation matrix `world_from_base`.
    pub fn rotation(&self) -> nalgebra::Matrix3<f64> {
        *self.world_from_base.to_rotation_matrix().matrix()
    }

    /// Velocity in the base frame, `Rᵀ v`.
    pub fn v_in_base(&self) -> Vector3<f64> {
        self.world_from_base
            .inverse_transform_vector(&self.v_in_world)
    }

    /// True when every number is finite.
    pub fn is_finite(&self) -> bool {
        self.p_in_world.iter().all(|v| v.is_finite())
            && self.v_in_world.iter().all(|v| v.is_finite())
            && self.world_from_base.coords.iter().all(|v| v.is_finite())
            && self.gyro_bias.iter().all(|v| v.is_finite())
            && self.accel_bias.iter().all(|v| v.is_finite())
            && [
                self.gyro_z_scale,
                self.wheel_scale_left,
                self.wheel_scale_right,
                self.track_m,
                self.steer_offset_rad,
                self.steer_gain,
                self.sideslip_coeff,
            ]
            .iter()
            .all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn err_vec() -> impl Strategy<Value = ErrVec> {
        proptest::collection::vec(-1.0f64..1.0, N).prop_map(ErrVec::from_iterator)
    }

    proptest! {
        /// Exp/Log consistency of the injection: (x ⊞ δx) ⊟ x = δx for |δθ| < π.
        #[test]
        fn plus_minus_round_trip(dx in err_vec(), r in -3.0f64..3.0, p in -1.4f64..1.4, y in -3.0f64..3.0) {
            let mut x = NominalState::new(2.0);
            x.world_from_base = reckon_core::rotation::quat_from_rpy(r, p, y);
            x.p_in_world = Vector3::new(r, p, y);
            let back = x.plus(&dx).minus(&x);
            prop_assert!((back - dx).norm() < 1e-9, "{}", (back - dx).norm());
        }

        /// Injection of a pure attitude error rotates body vectors by Exp(δθ) (local error).
        #[test]
        fn attitude_error_is_local(a in -1.0f64..1.0, b in -1.0f64..1.0, c in -1.0f64..1.0, y in -3.0f64..3.0) {
            let mut x = NominalState::new(2.0);
            x.world_from_base = reckon_core::rotation::quat_from_rpy(0.1, -0.2, y);
            let mut dx = ErrVec::zeros();
            dx[idx::TH] = a; dx[idx::TH + 1] = b; dx[idx::TH + 2] = c;
            let xp = x.plus(&dx);
            let v_body = Vector3::new(0.3, -0.7, 1.1);
            let expected = x.rotation() * so3::exp_matrix(&Vector3::new(a, b, c)) * v_body;
            prop_assert!((xp.rotation() * v_body - expected).norm() < 1e-12);
        }
    }
}
