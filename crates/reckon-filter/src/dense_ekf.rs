//! The speed baseline of the EKF benchmarks: the same 15-state model and update rules as
//! [`crate::ekf::Ekf`], written as the textbook dense `nalgebra` EKF, with no use of the
//! Jacobian's sparsity, the selection structure of H or SIMD kernels.
//!
//! Predict: `x⁺ = f(x)` (control first, as the EKF), `P⁺ = F·P·Fᵀ + Δ·Q̃` with the full 15×15
//! Jacobian F ([`crate::model::jacobian_dense`]) and two full 15×15×15 products.
//!
//! Correct (the m indices I of the measurement, H the m×15 0/1 selection as a full matrix):
//! `ν = z − H·x` (angles wrapped), `S = H·P·Hᵀ + R`, `S⁻¹` explicitly, `d² = νᵀS⁻¹ν` (gated like
//! the EKF), `K = P·Hᵀ·S⁻¹`, `x += K·ν`, `P ← (I − KH)·P·(I − KH)ᵀ + K·R·Kᵀ` (Joseph form),
//! then `(P + Pᵀ)/2`. The sizes are compile-time (one instance per m), so the baseline pays for
//! the dense arithmetic, not for allocation.
//!
//! `reckon bench --filter ekf` and the `rl_filters` criterion bench run it beside the EKF on the
//! same stream and report the EKF's speed as a multiple of it; a unit test checks that the two
//! filters agree.

use crate::control::{ControlAcceleration, apply_control};
use crate::filter::Filter;
use crate::measurement::{Correction, Measurement, dispatch_size, gather};
use crate::model::{ProcessNoise, jacobian_blocks, jacobian_dense, symmetrize, transition};
use crate::state::*;
use nalgebra::SMatrix;

/// The dense EKF (see the module docs).
#[derive(Debug, Clone)]
pub struct DenseEkf {
    x: StateVector,
    p: StateCovariance,
    noise: ProcessNoise,
}

impl DenseEkf {
    pub fn new(x0: StateVector, p0: StateCovariance, noise: ProcessNoise) -> Self {
        Self {
            x: x0,
            p: p0,
            noise,
        }
    }
}

impl Filter for DenseEkf {
    fn state(&self) -> &StateVector {
        &self.x
    }
    fn covariance(&self) -> &StateCovariance {
        &self.p
    }
    fn reset_to(&mut self, x: StateVector, p: StateCovariance) {
        self.x = x;
        self.p = p;
    }

    fn predict(&mut self, dt: f64, control: Option<&ControlAcceleration>) {
        // F and the dynamic Q are taken at the prior state, before control (as the EKF)
        let prior = self.x;
        let f = jacobian_dense(&jacobian_blocks(&prior, dt));
        if let Some(c) = control {
            apply_control(&mut self.x, c, dt);
        }
        self.x = transition(&self.x, dt);
        self.p = f * self.p * f.transpose();
        self.noise.add_to(&mut self.p, &prior, dt);
    }

    fn correct(&mut self, m: &Measurement) -> Correction {
        let mut idx = [0usize; STATE_SIZE];
        let n = m.update_indices(&mut idx);
        if n == 0 {
            return Correction::Empty;
        }
        dispatch_size!(n, correct_dense, &mut self.x, &mut self.p, &idx[..n], m)
    }
}

/// The dense update of the module docs for `M` indices.
fn correct_dense<const M: usize>(
    x: &mut StateVector,
    p: &mut StateCovariance,
    idx: &[usize],
    m: &Measurement,
) -> Correction {
    let (z, r) = gather::<M>(m, idx);
    let mut h = SMatrix::<f64, M, STATE_SIZE>::zeros();
    for (k, &i) in idx.iter().enumerate() {
        h[(k, i)] = 1.0;
    }
    let mut nu = z - h * *x;
    for (k, &i) in idx.iter().enumerate() {
        if is_angle(i) {
            nu[k] = reckon_core::rotation::wrap_angle(nu[k]);
        }
    }
    let pht = *p * h.transpose();
    let s = h * pht + r;
    let Some(s_inv) = s.try_inverse() else {
        return Correction::Singular;
    };
    let d2 = (nu.transpose() * s_inv * nu)[(0, 0)];
    if !(d2 < m.threshold_squared()) {
        return Correction::Rejected { mahalanobis2: d2 };
    }
    let k = pht * s_inv;
    *x += k * nu;
    let a = StateCovariance::identity() - k * h;
    *p = a * *p * a.transpose() + k * r * k.transpose();
    symmetrize(p);
    wrap_state_angles(x);
    Correction::Accepted
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ekf::Ekf;
    use crate::synthetic::{SyntheticStream, initialize_from};
    use crate::{FilterConfig, filter::Filter};

    /// The baseline and the EKF are two computations of the same filter: over 20 s of the
    /// standard stream (4000 predicts and corrections) their states and covariances agree to
    /// rounding, and both gate the same way.
    #[test]
    fn dense_baseline_equals_ekf_on_the_standard_stream() {
        let cfg = FilterConfig::default();
        let noise = ProcessNoise::new(cfg.process_noise_covariance, false);
        let p0 = cfg.initial_estimate_covariance;
        let mut ekf = Ekf::new(StateVector::zeros(), p0, noise.clone());
        let mut dense = DenseEkf::new(StateVector::zeros(), p0, noise);
        let mut s = SyntheticStream::default();
        let (_, first) = s.next_measurement();
        let (x, p) = initialize_from(first, ekf.state(), ekf.covariance());
        ekf.reset_to(x, p);
        dense.reset_to(x, p);
        let dt = s.step_s();
        for _ in 0..4000 {
            let (_, m) = s.next_measurement();
            ekf.predict(dt, None);
            dense.predict(dt, None);
            assert_eq!(ekf.correct(m), dense.correct(m));
        }
        let dx = (ekf.state() - dense.state()).abs().max();
        let p = ekf.covariance();
        let dp = (p - dense.covariance()).abs().max() / p.abs().max();
        assert!(dx < 1e-9, "state differs by {dx:e}");
        assert!(dp < 1e-9, "covariance differs by {dp:e} relative");
    }

    /// One scalar update by hand: P = 4, R = 1, ν = 2 → K = 0.8, x = 1.6, P = 0.8, d² = 0.8.
    #[test]
    fn scalar_update_matches_kalman_formula() {
        let mut p0 = StateCovariance::identity();
        p0[(VX, VX)] = 4.0;
        let mut f = DenseEkf::new(StateVector::zeros(), p0, ekf_noise());
        let mut m = Measurement::new();
        m.mask[VX] = true;
        m.z[VX] = 2.0;
        m.r[(VX, VX)] = 1.0;
        m.mahalanobis_threshold = 0.8f64.sqrt() * 0.999;
        assert!(
            matches!(f.correct(&m), Correction::Rejected { mahalanobis2 } if (mahalanobis2 - 0.8).abs() < 1e-15)
        );
        m.mahalanobis_threshold = f64::MAX;
        assert_eq!(f.correct(&m), Correction::Accepted);
        assert!((f.state()[VX] - 1.6).abs() < 1e-15);
        assert!((f.covariance()[(VX, VX)] - 0.8).abs() < 1e-15);
    }

    fn ekf_noise() -> ProcessNoise {
        ProcessNoise::new(FilterConfig::default().process_noise_covariance, false)
    }
}
