//! A prepared measurement in state space (rl `Measurement`, docs/robot_localization.md §3) and the selection
//! and repair rules every filter applies before its update.
//!
//! - The update set I is every index with `mask[i]` set and a finite `z[i]`.
//! - `R_II` keeps the off-diagonals between selected indices; on its diagonal a negative
//!   variance becomes its absolute value and anything below 1e-9 becomes 1e-9.
//! - The gate rejects when `d² = νᵀS⁻¹ν ≥ thr²` (`thr` in standard deviations; `f64::MAX`
//!   disables it). A non-finite d² is rejected too (rl would accept it).

use crate::state::*;
use nalgebra::{SMatrix, SVector};

/// Smallest variance on the diagonal of R (rl).
pub const MIN_VARIANCE: f64 = 1e-9;

/// A measurement expressed in the 15-state space.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    pub z: StateVector,
    pub r: StateCovariance,
    pub mask: Mask,
    /// Mahalanobis threshold in standard deviations (`f64::MAX`: never reject).
    pub mahalanobis_threshold: f64,
}

impl Measurement {
    /// An empty measurement (nothing masked, no gating).
    pub fn new() -> Self {
        Self {
            z: StateVector::zeros(),
            r: StateCovariance::zeros(),
            mask: [false; STATE_SIZE],
            mahalanobis_threshold: f64::MAX,
        }
    }

    /// Indices that take part in an update: masked and finite. Returns the count.
    pub fn update_indices(&self, out: &mut [usize; STATE_SIZE]) -> usize {
        let mut n = 0;
        for i in 0..STATE_SIZE {
            if self.mask[i] && self.z[i].is_finite() {
                out[n] = i;
                n += 1;
            }
        }
        n
    }

    /// `thr²` (the threshold squared, +inf when disabled).
    pub fn threshold_squared(&self) -> f64 {
        let t = self.mahalanobis_threshold;
        if t >= f64::MAX || !t.is_finite() {
            f64::INFINITY
        } else {
            t * t
        }
    }
}

impl Default for Measurement {
    fn default() -> Self {
        Self::new()
    }
}

/// Outcome of one correction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Correction {
    /// Fused.
    Accepted,
    /// Rejected by the Mahalanobis gate (`d²` given).
    Rejected { mahalanobis2: f64 },
    /// Nothing to fuse (no masked finite values).
    Empty,
    /// The innovation covariance could not be factored or inverted.
    Singular,
}

/// Gathers z_I, R_II (diagonal repaired) for a fixed subset size.
pub(crate) fn gather<const M: usize>(
    m: &Measurement,
    idx: &[usize],
) -> (SVector<f64, M>, SMatrix<f64, M, M>) {
    let mut z = SVector::<f64, M>::zeros();
    let mut r = SMatrix::<f64, M, M>::zeros();
    for a in 0..M {
        z[a] = m.z[idx[a]];
        for b in 0..M {
            r[(a, b)] = m.r[(idx[a], idx[b])];
        }
        let d = r[(a, a)].abs();
        r[(a, a)] = if d >= MIN_VARIANCE { d } else { MIN_VARIANCE };
    }
    (z, r)
}

/// Gathers `z_I` and the lower triangle of `R_II` (diagonal repaired) into the first
/// `idx.len()` entries of fixed 15-sized arrays for the fast kernels of [`crate::fast`], which
/// read no other entry (the rest keep what they held: no 2 KB clearing per correction).
pub(crate) fn gather_lower(
    m: &Measurement,
    idx: &[usize],
    z: &mut [f64; STATE_SIZE],
    r: &mut [[f64; STATE_SIZE]; STATE_SIZE],
) {
    for (a, &i) in idx.iter().enumerate() {
        z[a] = m.z[i];
        for (b, &k) in idx.iter().enumerate().take(a + 1) {
            r[a][b] = m.r[(i, k)];
        }
        let d = r[a][a].abs();
        r[a][a] = if d >= MIN_VARIANCE { d } else { MIN_VARIANCE };
    }
}

/// Calls `$f::<N>(args)` for the runtime subset size `n` (1..=15).
macro_rules! dispatch_size {
    ($n:expr, $f:ident, $($arg:expr),*) => {
        match $n {
            1 => $f::<1>($($arg),*),
            2 => $f::<2>($($arg),*),
            3 => $f::<3>($($arg),*),
            4 => $f::<4>($($arg),*),
            5 => $f::<5>($($arg),*),
            6 => $f::<6>($($arg),*),
            7 => $f::<7>($($arg),*),
            8 => $f::<8>($($arg),*),
            9 => $f::<9>($($arg),*),
            10 => $f::<10>($($arg),*),
            11 => $f::<11>($($arg),*),
            12 => $f::<12>($($arg),*),
            13 => $f::<13>($($arg),*),
            14 => $f::<14>($($arg),*),
            _ => $f::<15>($($arg),*),
        }
    };
}
pub(crate) use dispatch_size;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn selection_skips_unmasked_and_nan() {
        let mut m = Measurement::new();
        m.mask[VX] = true;
        m.mask[VY] = true;
        m.mask[YAW] = true;
        m.z[VY] = f64::NAN;
        let mut idx = [0; STATE_SIZE];
        let n = m.update_indices(&mut idx);
        assert_eq!(&idx[..n], &[YAW, VX]);
    }

    #[test]
    fn variance_repair() {
        let mut m = Measurement::new();
        m.r[(0, 0)] = -0.25;
        m.r[(1, 1)] = 0.0;
        m.r[(0, 1)] = 0.01;
        let (_, r) = gather::<2>(&m, &[0, 1]);
        assert_eq!(r[(0, 0)], 0.25);
        assert_eq!(r[(1, 1)], 1e-9);
        assert_eq!(r[(0, 1)], 0.01);
    }
}
