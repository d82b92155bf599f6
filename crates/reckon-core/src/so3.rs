//! SO(3) helpers on nalgebra types: hat/vee, Exp/Log and the right Jacobian.
//!
//! Exp(φ) = I + sin θ/θ \[φ\]× + (1 − cos θ)/θ² \[φ\]×², θ = |φ| (Rodrigues), with Taylor branches
//! below 1e-8. The right Jacobian J_r(φ) = I − (1 − cos θ)/θ² \[φ\]× + (θ − sin θ)/θ³ \[φ\]×²
//! satisfies Exp(φ + δ) ≈ Exp(φ) Exp(J_r(φ) δ) (Solà, "A micro Lie theory", eq. 143).

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Skew-symmetric matrix `[v]×` with `[v]× w = v × w`.
pub fn hat(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Inverse of [`hat`].
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(m[(2, 1)], m[(0, 2)], m[(1, 0)])
}

/// Exponential map: rotation vector → unit quaternion.
pub fn exp(phi: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(*phi)
}

/// Logarithm: unit quaternion → rotation vector with |φ| ≤ π.
pub fn log(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    q.scaled_axis()
}

/// Rotation matrix of a rotation vector.
pub fn exp_matrix(phi: &Vector3<f64>) -> Matrix3<f64> {
    *Rotation3::from_scaled_axis(*phi).matrix()
}

/// Right Jacobian of SO(3) at φ.
pub fn right_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = phi.norm_squared();
    let k = hat(phi);
    if theta2 < 1e-16 {
        return Matrix3::identity() - 0.5 * k + k * k / 6.0;
    }
    let theta = theta2.sqrt();
    Matrix3::identity() - (1.0 - theta.cos()) / theta2 * k
        + (theta - theta.sin()) / (theta2 * theta) * k * k
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn vec3() -> impl Strategy<Value = Vector3<f64>> {
        (-3.0f64..3.0, -3.0f64..3.0, -3.0f64..3.0).prop_map(|(a, b, c)| Vector3::new(a, b, c))
    }

    proptest! {
        #[test]
        fn log_exp_round_trip(phi in vec3()) {
            prop_assume!(phi.norm() < std::f64::consts::PI - 1e-6);
            prop_assert!((log(&exp(&phi)) - phi).norm() < 1e-9);
        }

        #[test]
        fn hat_vee_round_trip(v in vec3(), w in vec3()) {
            prop_assert!((vee(&hat(&v)) - v).norm() < 1e-15);
            prop_assert!((hat(&v) * w - v.cross(&w)).norm() < 1e-12);
        }

        #[test]
        fn right_jacobian_matches_finite_differences(phi in vec3(), d in vec3()) {
            prop_assume!(phi.norm() < 3.0);
            let eps = 1e-6;
            let delta = d * eps;
            let lhs = exp(&(phi + delta));
            let rhs = exp(&phi) * exp(&(right_jacobian(&phi) * delta));
            prop_assert!(lhs.angle_to(&rhs) < 1e-9);
        }
    }
}
