//! Bad-sample checks: finite values and a positive-definite (repaired) covariance on the
//! fused entries of a pose, twist or 3×3 block.

use crate::state::*;
use nalgebra::Matrix6;

/// Checks the fused part of a covariance block as robot_localization uses it: every entry
/// finite; the diagonal taken as |σ²| and at least 1e-9 (so zero and negative variances are
/// accepted, as rl accepts them); the repaired block positive definite.
fn check_block<const N: usize>(
    c: &nalgebra::SMatrix<f64, N, N>,
    mask: &[bool],
) -> Result<(), String> {
    let mut idx = [0usize; N];
    let mut n = 0;
    for i in (0..N).filter(|&i| mask[i]) {
        idx[n] = i;
        n += 1;
    }
    let idx = &idx[..n];
    if idx.iter().any(|&i| !c[(i, i)].is_finite()) {
        return Err("non-finite variance".into());
    }
    let mut sub = [[0.0; N]; N];
    for (a, &i) in idx.iter().enumerate() {
        for (b, &k) in idx.iter().enumerate() {
            let v = c[(i, k)];
            if !v.is_finite() {
                return Err("non-finite covariance".into());
            }
            sub[a][b] = if a == b {
                v.abs().max(crate::measurement::MIN_VARIANCE)
            } else {
                0.5 * (v + c[(k, i)])
            };
        }
    }
    if n > 1 && !cholesky_succeeds(&mut sub, n) {
        return Err("covariance not positive definite".into());
    }
    Ok(())
}

/// Cholesky–Banachiewicz on the leading `n × n` block of a symmetric `a`, in place (lower
/// triangle): true when every pivot is positive, i.e. the block is positive definite. No
/// allocation: this runs on every measurement.
fn cholesky_succeeds<const N: usize>(a: &mut [[f64; N]; N], n: usize) -> bool {
    for j in 0..n {
        let d = a[j][j] - (0..j).map(|k| a[j][k] * a[j][k]).sum::<f64>();
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let l = d.sqrt();
        a[j][j] = l;
        for i in j + 1..n {
            let s = a[i][j] - (0..j).map(|k| a[i][k] * a[j][k]).sum::<f64>();
            a[i][j] = s / l;
        }
    }
    true
}

/// The last covariance one part of a sensor passed [`check_block`] with: drivers mostly send
/// the same covariance every time, and the same block (bit for bit, under the sensor's fixed
/// mask) needs no second factorisation. NaN never compares equal, so it is always checked.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct CheckedCov<const N: usize>(Option<nalgebra::SMatrix<f64, N, N>>);

impl<const N: usize> CheckedCov<N> {
    pub(super) fn check(
        &mut self,
        c: &nalgebra::SMatrix<f64, N, N>,
        mask: &[bool],
    ) -> Result<(), String> {
        if self.0.as_ref() == Some(c) {
            return Ok(());
        }
        check_block(c, mask)?;
        self.0 = Some(*c);
        Ok(())
    }
}

pub(super) fn validate_pose(
    p: Option<(&reckon_core::msg::Pose, &Matrix6<f64>)>,
    cfg: &Mask,
    memo: &mut CheckedCov<6>,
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
    memo.check(cov, &cfg[0..6])
        .map_err(|e| format!("pose covariance: {e}"))
}

pub(super) fn validate_twist(
    t: Option<(&reckon_core::msg::Twist, &Matrix6<f64>)>,
    cfg: &Mask,
    memo: &mut CheckedCov<6>,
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
    memo.check(cov, &cfg[6..12])
        .map_err(|e| format!("twist covariance: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;
    use proptest::prelude::*;

    fn check_cov3(c: &Matrix3<f64>, mask: [bool; 3]) -> Result<(), String> {
        check_block(c, &mask)
    }

    proptest! {
        /// The allocation-free test decides as nalgebra's Cholesky does, on random symmetric
        /// matrices of every size up to 6 (definite, semi-definite and indefinite alike).
        #[test]
        fn cholesky_test_agrees_with_nalgebra(
            n in 1usize..=6,
            v in proptest::collection::vec(-1.0f64..1.0, 36),
            shift in -0.5f64..2.0,
        ) {
            let g = nalgebra::DMatrix::from_fn(n, n, |i, k| v[i * 6 + k]);
            let m = &g * g.transpose() - nalgebra::DMatrix::identity(n, n) * shift;
            let mut a = [[0.0; 6]; 6];
            for i in 0..n {
                for k in 0..n {
                    a[i][k] = m[(i, k)];
                }
            }
            let expected = nalgebra::linalg::Cholesky::new(m).is_some();
            prop_assert_eq!(cholesky_succeeds(&mut a, n), expected);
        }
    }

    #[test]
    fn zero_variances_are_floored_and_a_singular_block_is_refused() {
        // rl floors |σ²| at 1e-9: an all-zero block passes
        assert!(check_cov3(&Matrix3::zeros(), [true; 3]).is_ok());
        // perfectly correlated x and y with unit variances: singular
        let c = Matrix3::new(1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert!(check_cov3(&c, [true; 3]).is_err());
        // …unless y is not fused
        assert!(check_cov3(&c, [true, false, true]).is_ok());
        // the memo answers as the check does, and a NaN is never taken from it
        let mut memo = CheckedCov::<3>::default();
        assert!(memo.check(&Matrix3::identity(), &[true; 3]).is_ok());
        assert!(memo.check(&Matrix3::identity(), &[true; 3]).is_ok());
        assert!(memo.check(&c, &[true; 3]).is_err());
        let mut nan = Matrix3::identity();
        nan[(0, 0)] = f64::NAN;
        assert!(memo.check(&nan, &[true; 3]).is_err());
        assert!(memo.check(&nan, &[true; 3]).is_err());
    }
}
