//! Bad-sample checks: finite values and a positive-definite (repaired) covariance on the
//! fused entries of a pose, twist or 3×3 block.

use crate::state::*;
use nalgebra::{Matrix3, Matrix6};

/// Checks the fused part of a covariance block as robot_localization uses it: every entry
/// finite; the diagonal taken as |σ²| and at least 1e-9 (so zero and negative variances are
/// accepted, as rl accepts them); the repaired block positive definite.
fn check_block<const N: usize>(
    c: &nalgebra::SMatrix<f64, N, N>,
    mask: &[bool],
) -> Result<(), String> {
    let idx: Vec<usize> = (0..N).filter(|&i| mask[i]).collect();
    if idx.iter().any(|&i| !c[(i, i)].is_finite()) {
        return Err("non-finite variance".into());
    }
    let n = idx.len();
    let mut sub = nalgebra::DMatrix::<f64>::zeros(n, n);
    for (a, &i) in idx.iter().enumerate() {
        for (b, &k) in idx.iter().enumerate() {
            let v = c[(i, k)];
            if !v.is_finite() {
                return Err("non-finite covariance".into());
            }
            sub[(a, b)] = if a == b {
                v.abs().max(crate::measurement::MIN_VARIANCE)
            } else {
                0.5 * (v + c[(k, i)])
            };
        }
    }
    if n > 1 && nalgebra::linalg::Cholesky::new(sub).is_none() {
        return Err("covariance not positive definite".into());
    }
    Ok(())
}

pub(super) fn check_cov3(c: &Matrix3<f64>, mask: [bool; 3]) -> Result<(), String> {
    check_block(c, &mask)
}

pub(super) fn validate_pose(
    p: Option<(&reckon_core::msg::Pose, &Matrix6<f64>)>,
    cfg: &Mask,
) -> Result<(), String> {
    let Some((pose, cov)) = p else {
        return Ok(());
    };
    let vals = [
        pose.position.x,
        pose.position.y,
        pose.position.z,
        pose.orientation.w,
        pose.orientation.i,
        pose.orientation.j,
        pose.orientation.k,
    ];
    if !vals.iter().all(|v| v.is_finite()) {
        return Err("non-finite pose".into());
    }
    check_block(cov, &cfg[0..6]).map_err(|e| format!("pose covariance: {e}"))
}

pub(super) fn validate_twist(
    t: Option<(&reckon_core::msg::Twist, &Matrix6<f64>)>,
    cfg: &Mask,
) -> Result<(), String> {
    let Some((tw, cov)) = t else {
        return Ok(());
    };
    let vals = tw.to_array();
    for (k, v) in vals.iter().enumerate() {
        if cfg[VX + k] && !v.is_finite() {
            return Err("non-finite twist".into());
        }
    }
    check_block(cov, &cfg[6..12]).map_err(|e| format!("twist covariance: {e}"))
}
