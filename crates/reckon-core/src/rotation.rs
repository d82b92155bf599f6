//! Roll/pitch/yaw and quaternions as ROS `tf2` uses them.
//!
//! `R(roll, pitch, yaw) = Rz(yaw) · Ry(pitch) · Rx(roll)` (fixed-axis X-Y-Z = intrinsic Z-Y'-X'').
//! Angles are radians; [`wrap_angle`] maps to (−π, π].

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use std::f64::consts::PI;

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    if a > -PI && a <= PI {
        return a;
    }
    let mut w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI {
        w += 2.0 * PI;
    }
    w
}

/// Quaternion from roll, pitch, yaw.
pub fn quat_from_rpy(roll: f64, pitch: f64, yaw: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(roll, pitch, yaw)
}

/// Roll, pitch, yaw of a rotation (tf2 `getRPY` convention, pitch in [−π/2, π/2]).
pub fn rpy_from_quat(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let (r, p, y) = q.euler_angles();
    Vector3::new(r, p, y)
}

/// Rotation matrix from roll, pitch, yaw.
pub fn matrix_from_rpy(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    *quat_from_rpy(roll, pitch, yaw)
        .to_rotation_matrix()
        .matrix()
}

/// Normalises a raw message quaternion; `None` when it is not finite or has zero norm.
pub fn normalize_quat(q: &Quaternion<f64>) -> Option<UnitQuaternion<f64>> {
    let n = q.norm();
    if !n.is_finite() || n < 1e-12 {
        return None;
    }
    Some(UnitQuaternion::new_unchecked(q / n))
}

/// Quaternion for a planar heading (rotation about z).
pub fn quat_from_yaw(yaw: f64) -> Quaternion<f64> {
    let h = 0.5 * yaw;
    Quaternion::new(h.cos(), 0.0, 0.0, h.sin())
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    #[test]
    fn wraps_to_half_open_interval() {
        assert_relative_eq!(wrap_angle(3.0 * PI), PI, epsilon = 1e-12);
        assert_relative_eq!(wrap_angle(-PI), PI, epsilon = 1e-12);
        assert_relative_eq!(wrap_angle(2.0 * PI + 0.1), 0.1, epsilon = 1e-12);
        assert_relative_eq!(wrap_angle(-0.5), -0.5);
    }

    #[test]
    fn yaw_rotates_x_to_y() {
        let r = matrix_from_rpy(0.0, 0.0, PI / 2.0);
        let v = r * Vector3::x();
        assert_relative_eq!(v, Vector3::y(), epsilon = 1e-12);
    }

    proptest! {
        #[test]
        fn rpy_round_trip(r in -3.1f64..3.1, p in -1.5f64..1.5, y in -3.1f64..3.1) {
            let q = quat_from_rpy(r, p, y);
            let rpy = rpy_from_quat(&q);
            prop_assert!((rpy - Vector3::new(r, p, y)).norm() < 1e-9);
        }

        #[test]
        fn wrap_is_idempotent_and_equivalent(a in -100.0f64..100.0) {
            let w = wrap_angle(a);
            prop_assert!(w > -PI - 1e-12 && w <= PI + 1e-12);
            prop_assert!(((a - w) / (2.0 * PI)).fract().abs() < 1e-9
                || (1.0 - ((a - w) / (2.0 * PI)).fract().abs()) < 1e-9);
        }
    }
}
