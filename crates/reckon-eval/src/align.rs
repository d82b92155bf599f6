//! Trajectory alignment: Umeyama (1991) least squares in SE(3), Sim(3) and planar SE(2).
//!
//! Given matched positions `x_i` (estimate) and `y_i` (truth), Umeyama finds `R, t, c`
//! minimising `Σ‖y_i − (c·R·x_i + t)‖²`:
//!
//! ```text
//! μx, μy = means;  σx² = (1/n)Σ‖x_i − μx‖²;  Σxy = (1/n)Σ(y_i − μy)(x_i − μx)ᵀ = U·D·Vᵀ
//! S = I, except S_33 = −1 when det(U)·det(V) < 0
//! R = U·S·Vᵀ;  c = tr(D·S)/σx² (Sim(3); 1 otherwise);  t = μy − c·R·μx
//! ```
//!
//! (S. Umeyama, "Least-squares estimation of transformation parameters between two point
//! patterns", IEEE TPAMI 13(4), 1991; evo's `umeyama_alignment` is the same.)
//! The whole estimate is then mapped onto the truth: `T' = [R t; 0 1]·[R_k c·p_k; 0 1]`.
//!
//! SE(2) is the planar case for ground vehicles: only a yaw `ψ` and `(t_x, t_y)`, from the
//! xy positions: `ψ = atan2(Σ(y2·x1 − y1·x2), Σ(y1·x1 + y2·x2))` over centred points (the 2-D
//! Umeyama/Kabsch solution, never a reflection); z is left untouched.

use crate::{EvalError, Trajectory};
use nalgebra::{Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Which alignment to apply before APE.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Alignment {
    /// No alignment (evo default).
    #[default]
    None,
    /// Planar: yaw and xy translation.
    Se2,
    /// Rotation and translation (evo `-a`).
    Se3,
    /// Rotation, translation and scale (evo `-as`).
    Sim3,
}

impl Alignment {
    /// The CLI / JSON name: `none`, `se2`, `se3`, `sim3`.
    pub fn name(self) -> &'static str {
        match self {
            Alignment::None => "none",
            Alignment::Se2 => "se2",
            Alignment::Se3 => "se3",
            Alignment::Sim3 => "sim3",
        }
    }
}

/// A similarity transform `p ↦ c·R·p + t` (`truth_from_estimate`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Similarity {
    /// Rotation matrix R.
    pub rotation: Matrix3<f64>,
    /// Translation t (m).
    pub translation: Vector3<f64>,
    /// Scale c (1 for rigid alignments).
    pub scale: f64,
}

impl Similarity {
    /// The identity.
    pub fn identity() -> Self {
        Similarity {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
            scale: 1.0,
        }
    }

    /// The 4×4 matrix `[c·R t; 0 1]` (evo's `alignment_transformation_sim3`).
    pub fn matrix(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(self.rotation * self.scale));
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.translation);
        m
    }

    /// Maps one pose: rotation `R·R_k`, position `R·(c·p_k) + t`.
    pub fn apply(&self, pose: &Isometry3<f64>) -> Isometry3<f64> {
        let q =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.rotation));
        let p = self.rotation * (pose.translation.vector * self.scale) + self.translation;
        Isometry3::from_parts(Translation3::from(p), q * pose.rotation)
    }

    /// Maps every pose of a trajectory. The position block of the covariance and its cross
    /// terms are transformed with `c·R`; the orientation block is kept (roll/pitch/yaw angles
    /// do not rotate as a vector).
    pub fn apply_to(&self, traj: &Trajectory) -> Trajectory {
        let q =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.rotation));
        let poses = traj
            .poses
            .iter()
            .map(|pose| {
                let p = self.rotation * (pose.translation.vector * self.scale) + self.translation;
                Isometry3::from_parts(Translation3::from(p), q * pose.rotation)
            })
            .collect();
        let pose_covariance = traj.pose_covariance.as_ref().map(|c| {
            let a = self.rotation * self.scale;
            c.iter().map(|p| p.transformed(&a)).collect()
        });
        Trajectory {
            stamps: traj.stamps.clone(),
            poses,
            pose_covariance,
        }
    }
}

/// Umeyama alignment of `src` (estimate) onto `dst` (truth); `with_scale` for Sim(3).
pub fn umeyama(
    src: &[Vector3<f64>],
    dst: &[Vector3<f64>],
    with_scale: bool,
) -> Result<Similarity, EvalError> {
    let n = src.len();
    if n != dst.len() {
        return Err(EvalError::Degenerate(format!(
            "alignment needs equally many points, got {n} and {}",
            dst.len()
        )));
    }
    if n < 3 {
        return Err(EvalError::Degenerate(format!(
            "SE(3)/Sim(3) alignment needs at least 3 matched poses, got {n}"
        )));
    }
    let nf = n as f64;
    let mean_x = src.iter().sum::<Vector3<f64>>() / nf;
    let mean_y = dst.iter().sum::<Vector3<f64>>() / nf;
    let sigma_x = src.iter().map(|x| (x - mean_x).norm_squared()).sum::<f64>() / nf;
    let mut outer = Matrix3::zeros();
    for (x, y) in src.iter().zip(dst) {
        outer += (y - mean_y) * (x - mean_x).transpose();
    }
    let cov = outer / nf;
    let svd = cov.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(EvalError::Degenerate("SVD failed in the alignment".into()));
    };
    let d = svd.singular_values;
    // Flip the direction of the smallest singular value when the product is a reflection.
    let mut s = Vector3::new(1.0, 1.0, 1.0);
    if u.determinant() * v_t.determinant() < 0.0 {
        let imin = d.imin();
        s[imin] = -1.0;
    }
    let rotation = u * Matrix3::from_diagonal(&s) * v_t;
    let scale = if with_scale {
        if sigma_x <= 0.0 {
            return Err(EvalError::Degenerate(
                "Sim(3) alignment: the estimate does not move (zero spread)".into(),
            ));
        }
        d.component_mul(&s).sum() / sigma_x
    } else {
        1.0
    };
    let translation = mean_y - rotation * mean_x * scale;
    Ok(Similarity {
        rotation,
        translation,
        scale,
    })
}

/// Planar (SE(2)) alignment of `src` onto `dst` from their x and y.
pub fn umeyama_se2(src: &[Vector3<f64>], dst: &[Vector3<f64>]) -> Result<Similarity, EvalError> {
    let n = src.len();
    if n != dst.len() || n < 2 {
        return Err(EvalError::Degenerate(format!(
            "SE(2) alignment needs at least 2 matched poses, got {n}"
        )));
    }
    let nf = n as f64;
    let (mut mx, mut my) = ([0.0; 2], [0.0; 2]);
    for (x, y) in src.iter().zip(dst) {
        mx[0] += x.x;
        mx[1] += x.y;
        my[0] += y.x;
        my[1] += y.y;
    }
    for k in 0..2 {
        mx[k] /= nf;
        my[k] /= nf;
    }
    let (mut dot, mut cross) = (0.0, 0.0);
    for (x, y) in src.iter().zip(dst) {
        let (x1, x2) = (x.x - mx[0], x.y - mx[1]);
        let (y1, y2) = (y.x - my[0], y.y - my[1]);
        dot += y1 * x1 + y2 * x2;
        cross += y2 * x1 - y1 * x2;
    }
    let yaw = cross.atan2(dot);
    let (s, c) = yaw.sin_cos();
    let rotation = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    let translation = Vector3::new(
        my[0] - (c * mx[0] - s * mx[1]),
        my[1] - (s * mx[0] + c * mx[1]),
        0.0,
    );
    Ok(Similarity {
        rotation,
        translation,
        scale: 1.0,
    })
}

/// Computes the alignment of the matched estimate onto the matched truth.
pub fn alignment_for(
    est: &Trajectory,
    truth: &Trajectory,
    kind: Alignment,
) -> Result<Similarity, EvalError> {
    let (x, y) = (est.positions(), truth.positions());
    match kind {
        Alignment::None => Ok(Similarity::identity()),
        Alignment::Se2 => umeyama_se2(&x, &y),
        Alignment::Se3 => umeyama(&x, &y, false),
        Alignment::Sim3 => umeyama(&x, &y, true),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn cloud(seed: u64) -> Vec<Vector3<f64>> {
        // A deterministic, non-degenerate 3-D point cloud.
        (0..40)
            .map(|i| {
                let k = (i as f64) + seed as f64 * 0.37;
                Vector3::new(
                    (0.7 * k).sin() * 3.0,
                    (1.3 * k).cos() * 2.0 + 0.1 * k,
                    (0.4 * k).sin(),
                )
            })
            .collect()
    }

    proptest! {
        #[test]
        fn umeyama_recovers_a_known_sim3(
            seed in 0u64..1000,
            rx in -3.0f64..3.0, ry in -1.5f64..1.5, rz in -3.0f64..3.0,
            tx in -50.0f64..50.0, ty in -50.0f64..50.0, tz in -5.0f64..5.0,
            scale in 0.2f64..5.0,
        ) {
            let r = *UnitQuaternion::from_euler_angles(rx, ry, rz).to_rotation_matrix().matrix();
            let t = Vector3::new(tx, ty, tz);
            let x = cloud(seed);
            let y: Vec<_> = x.iter().map(|p| r * p * scale + t).collect();
            let sim = umeyama(&x, &y, true).unwrap();
            prop_assert!((sim.rotation - r).abs().max() < 1e-10);
            prop_assert!((sim.translation - t).abs().max() < 1e-9);
            prop_assert!((sim.scale - scale).abs() < 1e-11 * scale);
            // Rigid case: scale 1 data is recovered exactly by SE(3).
            let y1: Vec<_> = x.iter().map(|p| r * p + t).collect();
            let se3 = umeyama(&x, &y1, false).unwrap();
            prop_assert!((se3.rotation - r).abs().max() < 1e-10);
            prop_assert!((se3.translation - t).abs().max() < 1e-9);
            prop_assert_eq!(se3.scale, 1.0);
        }

        #[test]
        fn se2_recovers_a_known_planar_motion(yaw in -3.1f64..3.1, tx in -9.0f64..9.0, ty in -9.0f64..9.0) {
            let (s, c) = yaw.sin_cos();
            let x = cloud(3);
            let y: Vec<_> = x
                .iter()
                .map(|p| Vector3::new(c * p.x - s * p.y + tx, s * p.x + c * p.y + ty, p.z))
                .collect();
            let a = umeyama_se2(&x, &y).unwrap();
            prop_assert!((a.rotation[(1, 0)] - s).abs() < 1e-12);
            prop_assert!((a.rotation[(0, 0)] - c).abs() < 1e-12);
            prop_assert!((a.translation - Vector3::new(tx, ty, 0.0)).abs().max() < 1e-11);
        }
    }

    #[test]
    fn reflection_is_never_returned() {
        // Mirror image data: the best proper rotation, det = +1.
        let x = cloud(1);
        let y: Vec<_> = x.iter().map(|p| Vector3::new(p.x, p.y, -p.z)).collect();
        let a = umeyama(&x, &y, false).unwrap();
        assert_relative_eq!(a.rotation.determinant(), 1.0, epsilon = 1e-12);
    }

    #[test]
    fn apply_maps_poses_like_the_4x4_matrix() {
        let r = *UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3)
            .to_rotation_matrix()
            .matrix();
        let sim = Similarity {
            rotation: r,
            translation: Vector3::new(1.0, 2.0, 3.0),
            scale: 2.0,
        };
        let pose = Isometry3::from_parts(
            Translation3::new(0.5, -1.0, 2.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 1.0),
        );
        let out = sim.apply(&pose);
        let h = sim.matrix() * pose.to_homogeneous();
        for i in 0..3 {
            assert_relative_eq!(out.translation.vector[i], h[(i, 3)], epsilon = 1e-14);
        }
        let rot = out.rotation.to_rotation_matrix();
        assert_relative_eq!(
            *rot.matrix() * 2.0,
            h.fixed_view::<3, 3>(0, 0).into_owned(),
            epsilon = 1e-14
        );
    }
}
