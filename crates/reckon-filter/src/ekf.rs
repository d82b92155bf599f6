//! Extended Kalman filter over the rl 15-state model (rl `Ekf`, docs/robot_localization.md §2–§3).
//!
//! Predict: `x⁺ = f(x)` (control applied first, see [`crate::control`]),
//! `P⁺ = J·P·Jᵀ + Δ·Q̃` with the structured product (`ekf_kernels::predict`; a P that is not
//! exactly symmetric is replaced by its symmetric part first, which the product keeps anyway).
//!
//! Correct (set I of m indices, H selects I):
//! `S = P_II + R_II = L·D·Lᵀ` (L unit lower triangular), `y = D^(−1/2)·L⁻¹·ν`, `d² = yᵀy` (the
//! Mahalanobis distance, gated as rl: reject when `d² ≥ thr²`), `W = P·Hᵀ·L⁻ᵀ·D^(−1/2)`
//! (15×m), `x ← x + W·y`, `P ← P − W·Wᵀ` (`ekf_kernels::correct`). This equals rl's
//! `K = P·Hᵀ·S⁻¹`, `x + K·ν` and the Joseph form `(I−KH)·P·(I−KH)ᵀ + K·R·Kᵀ` (identical for the
//! optimal gain), at ~225·m multiply-adds instead of the dense 15×15 products, and is exactly
//! symmetric. When S is not positive definite the
//! update falls back to rl's explicit inverse and dense Joseph form.

use crate::control::{ControlAcceleration, apply_control};
use crate::ekf_kernels::{NoiseStep, PaddedCov};
use crate::fast::FastOutcome;
use crate::filter::{Filter, repair_covariance};
use crate::measurement::{Correction, Measurement, dispatch_size, gather};
use crate::model::{ProcessNoise, TrigCache, jacobian_blocks_with, transition_from_blocks};
use crate::state::*;
use nalgebra::{SMatrix, SVector};
use std::cell::OnceCell;

/// The EKF.
#[derive(Debug, Clone)]
pub struct Ekf {
    x: StateVector,
    /// P as the filter reports it: made from `pad` on the first read after a step.
    p: OnceCell<StateCovariance>,
    /// P as the kernels read and write it.
    pad: PaddedCov,
    noise: ProcessNoise,
    /// Q, padded like `pad`.
    q_pad: PaddedCov,
    /// P is exactly symmetric (lets the predict skip its symmetrisation of P).
    p_symmetric: bool,
    /// The prior angles' sines and cosines, re-based only when an angle moves far.
    trig: TrigCache,
    repairs: u64,
}

impl Ekf {
    pub fn new(x0: StateVector, p0: StateCovariance, noise: ProcessNoise) -> Self {
        Self {
            x: x0,
            p: OnceCell::from(p0),
            pad: PaddedCov::from_matrix(&p0),
            q_pad: PaddedCov::from_matrix(&noise.q),
            noise,
            p_symmetric: crate::fast::is_symmetric(&p0),
            trig: TrigCache::default(),
            repairs: 0,
        }
    }
}

impl Ekf {
    /// Replaces P.
    fn set_covariance(&mut self, p: StateCovariance) {
        self.pad = PaddedCov::from_matrix(&p);
        self.p_symmetric = crate::fast::is_symmetric(&p);
        self.p = OnceCell::from(p);
    }
}

impl Filter for Ekf {
    fn state(&self) -> &StateVector {
        &self.x
    }
    fn covariance(&self) -> &StateCovariance {
        self.p.get_or_init(|| self.pad.to_matrix())
    }
    fn reset_to(&mut self, x: StateVector, p: StateCovariance) {
        self.x = x;
        self.set_covariance(p);
    }

    fn predict(&mut self, dt: f64, control: Option<&ControlAcceleration>) {
        let trig = self.trig.of(&self.x);
        let blocks = jacobian_blocks_with(&self.x, &trig, dt);
        // dynamic Q uses the prior state, before control (rl)
        let prior = self.x;
        if let Some(c) = control {
            apply_control(&mut self.x, c, dt);
        }
        self.x = transition_from_blocks(&self.x, &blocks);
        if !self.p_symmetric {
            // J·((P + Pᵀ)/2)·Jᵀ: the product keeps the symmetric part
            let mut p = self.pad.to_matrix();
            crate::model::symmetrize(&mut p);
            self.pad = PaddedCov::from_matrix(&p);
        }
        let step = NoiseStep {
            q: &self.q_pad,
            pose_dt: self.noise.pose_scale(&prior) * dt,
            dt,
        };
        crate::ekf_kernels::predict(&mut self.pad, &blocks, &step);
        self.p.take();
        self.p_symmetric = self.noise.is_symmetric();
    }

    fn correct(&mut self, m: &Measurement) -> Correction {
        let mut idx = [0usize; STATE_SIZE];
        let n = m.update_indices(&mut idx);
        if n == 0 {
            return Correction::Empty;
        }
        let idx = &idx[..n];
        let (out, check) = match crate::ekf_kernels::correct(
            &mut self.x,
            &mut self.pad,
            idx,
            &m.z,
            &m.r,
            m.threshold_squared(),
        ) {
            // (W·Wᵀ keeps an exactly symmetric P so)
            FastOutcome::Accepted { clean } => {
                self.p.take();
                wrap_state_angles(&mut self.x);
                (Correction::Accepted, !clean)
            }
            FastOutcome::Rejected(d2) => (Correction::Rejected { mahalanobis2: d2 }, false),
            FastOutcome::NotPd => {
                let mut p = self.pad.to_matrix();
                let out = dispatch_size!(n, correct_fixed, &mut self.x, &mut p, idx, m);
                self.set_covariance(p);
                (out, out == Correction::Accepted)
            }
        };
        // the fast kernel already checked what repair_covariance checks
        if check {
            let mut p = self.pad.to_matrix();
            if repair_covariance(&mut p, 1e-12) {
                self.repairs += 1;
                self.set_covariance(p);
            }
        }
        out
    }

    fn repairs(&self) -> u64 {
        self.repairs
    }
}

fn correct_fixed<const M: usize>(
    x: &mut StateVector,
    p: &mut StateCovariance,
    idx: &[usize],
    m: &Measurement,
) -> Correction {
    let (z, r) = gather::<M>(m, idx);
    let mut pht = SMatrix::<f64, STATE_SIZE, M>::zeros();
    let mut nu = SVector::<f64, M>::zeros();
    for k in 0..M {
        pht.set_column(k, &p.column(idx[k]));
        let d = z[k] - x[idx[k]];
        nu[k] = if is_angle(idx[k]) {
            reckon_core::rotation::wrap_angle(d)
        } else {
            d
        };
    }
    let mut s = r;
    for a in 0..M {
        for b in 0..M {
            s[(a, b)] += pht[(idx[a], b)];
        }
    }
    let thr2 = m.threshold_squared();
    let Some(chol) = s.cholesky() else {
        return correct_joseph::<M>(x, p, idx, &nu, &s, &r, thr2);
    };
    let l = chol.l_dirty();
    let mut y = nu;
    if !l.solve_lower_triangular_mut(&mut y) {
        return Correction::Singular;
    }
    let d2 = y.norm_squared();
    if !(d2 < thr2) {
        return Correction::Rejected { mahalanobis2: d2 };
    }
    let mut wt = pht.transpose();
    if !l.solve_lower_triangular_mut(&mut wt) {
        return Correction::Singular;
    }
    x.gemv_tr(1.0, &wt, &y, 1.0);
    p.gemm_tr(-1.0, &wt, &wt, 1.0);
    wrap_state_angles(x);
    Correction::Accepted
}

/// rl's own update: explicit inverse of S and the dense Joseph form.
fn correct_joseph<const M: usize>(
    x: &mut StateVector,
    p: &mut StateCovariance,
    idx: &[usize],
    nu: &SVector<f64, M>,
    s: &SMatrix<f64, M, M>,
    r: &SMatrix<f64, M, M>,
    thr2: f64,
) -> Correction {
    let Some(s_inv) = s.try_inverse() else {
        return Correction::Singular;
    };
    let d2 = (nu.transpose() * s_inv * nu)[(0, 0)];
    if !(d2 < thr2) {
        return Correction::Rejected { mahalanobis2: d2 };
    }
    let mut h = SMatrix::<f64, M, STATE_SIZE>::zeros();
    for (k, &i) in idx.iter().enumerate() {
        h[(k, i)] = 1.0;
    }
    let k = *p * h.transpose() * s_inv;
    *x += k * nu;
    let a = StateCovariance::identity() - k * h;
    *p = a * *p * a.transpose() + k * r * k.transpose();
    crate::model::symmetrize(p);
    wrap_state_angles(x);
    Correction::Accepted
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::DEFAULT_Q_DIAGONAL;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    pub(crate) fn default_noise() -> ProcessNoise {
        ProcessNoise::new(
            StateCovariance::from_diagonal(&StateVector::from_column_slice(&DEFAULT_Q_DIAGONAL)),
            false,
        )
    }

    #[test]
    fn scalar_update_matches_kalman_formula() {
        // 1-D: prior x = 1, P = 4; z = 3, R = 1 → K = 0.8, x = 2.6, P = 0.8
        let mut p0 = StateCovariance::identity();
        p0[(VX, VX)] = 4.0;
        let mut x0 = StateVector::zeros();
        x0[VX] = 1.0;
        let mut f = Ekf::new(x0, p0, default_noise());
        let mut m = Measurement::new();
        m.mask[VX] = true;
        m.z[VX] = 3.0;
        m.r[(VX, VX)] = 1.0;
        assert_eq!(f.correct(&m), Correction::Accepted);
        assert_relative_eq!(f.state()[VX], 2.6, epsilon = 1e-12);
        assert_relative_eq!(f.covariance()[(VX, VX)], 0.8, epsilon = 1e-12);
        // other entries untouched (no correlation)
        assert_relative_eq!(f.covariance()[(VY, VY)], 1.0);
    }

    #[test]
    fn mahalanobis_gate() {
        // S = 4 + 1 = 5, ν = 3 → d² = 1.8; threshold 1σ rejects, 2σ accepts
        let mut p0 = StateCovariance::identity();
        p0[(X, X)] = 4.0;
        let mut m = Measurement::new();
        m.mask[X] = true;
        m.z[X] = 3.0;
        m.r[(X, X)] = 1.0;
        m.mahalanobis_threshold = 1.0;
        let mut f = Ekf::new(StateVector::zeros(), p0, default_noise());
        assert_eq!(f.correct(&m), Correction::Rejected { mahalanobis2: 1.8 });
        m.mahalanobis_threshold = 2.0;
        assert_eq!(f.correct(&m), Correction::Accepted);
    }

    #[test]
    fn yaw_innovation_is_wrapped() {
        let mut x0 = StateVector::zeros();
        x0[YAW] = 3.1;
        let mut f = Ekf::new(x0, StateCovariance::identity(), default_noise());
        let mut m = Measurement::new();
        m.mask[YAW] = true;
        m.z[YAW] = -3.1;
        m.r[(YAW, YAW)] = 1.0;
        f.correct(&m);
        // ν = wrap(−6.2) = 2π − 6.2 ≈ 0.0832; x = 3.1 + ν/2 = 3.1416 → wraps near ±π
        let expect =
            reckon_core::rotation::wrap_angle(3.1 + 0.5 * (2.0 * std::f64::consts::PI - 6.2));
        assert_relative_eq!(f.state()[YAW], expect, epsilon = 1e-12);
    }

    #[test]
    fn predict_constant_velocity_covariance_closed_form() {
        // 1-D x, vx block with P0 = diag(0, σv²), no Q beyond the diagonal default:
        // P_xx(t) = σv²·t² + q_x·t + q_v·t³/3 (continuous limit); here one step of Δ:
        // P_xx = σv²Δ² + q_xΔ, P_xv = σv²Δ, P_vv = σv² + q_vΔ
        let mut p0 = StateCovariance::zeros();
        p0[(VX, VX)] = 0.5;
        let mut f = Ekf::new(StateVector::zeros(), p0, default_noise());
        f.predict(0.2, None);
        let p = f.covariance();
        assert_relative_eq!(p[(X, X)], 0.5 * 0.04 + 0.05 * 0.2, epsilon = 1e-12);
        assert_relative_eq!(p[(X, VX)], 0.5 * 0.2, epsilon = 1e-12);
        assert_relative_eq!(p[(VX, VX)], 0.5 + 0.025 * 0.2, epsilon = 1e-12);
    }

    #[test]
    fn asymmetric_covariance_is_propagated_by_its_symmetric_part() {
        // P₀ off by 0.01 between (2, 9) and (9, 2): the predict is J·((P₀ + P₀ᵀ)/2)·Jᵀ + Δ·Q
        let mut p0 = StateCovariance::identity();
        p0[(2, 9)] = 0.3;
        p0[(9, 2)] = 0.29;
        let mut x0 = StateVector::zeros();
        x0[VX] = 1.0;
        x0[YAW] = 0.4;
        x0[VYAW] = 0.2;
        let mut f = Ekf::new(x0, p0, default_noise());
        f.predict(0.05, None);
        let j = crate::model::jacobian_dense(&crate::model::jacobian_blocks(&x0, 0.05));
        let sym = (p0 + p0.transpose()) * 0.5;
        let expect = j * sym * j.transpose() + default_noise().q * 0.05;
        let p = f.covariance();
        assert_eq!(*p, p.transpose());
        assert!(
            (p - expect).abs().max() < 1e-15,
            "{}",
            (p - expect).abs().max()
        );
        assert_relative_eq!(p[(2, 9)], 0.295, epsilon = 1e-15);
    }

    proptest! {
        #[test]
        fn filter_correct_equals_reference(
            a in proptest::collection::vec(-1.0f64..1.0, 225),
            zs in proptest::collection::vec(-2.0f64..2.0, 15),
            mask_bits in 1u32..(1 << 15),
        ) {
            let mm = StateCovariance::from_column_slice(&a);
            let p0 = mm * mm.transpose() + StateCovariance::identity() * 0.05;
            let mut m = Measurement::new();
            for i in 0..STATE_SIZE {
                m.mask[i] = mask_bits & (1 << i) != 0;
                m.z[i] = zs[i];
                m.r[(i, i)] = 0.1 + 0.01 * i as f64;
            }
            m.r[(0, 1)] = 0.01;
            m.r[(1, 0)] = 0.01;
            let mut f = Ekf::new(StateVector::zeros(), p0, default_noise());
            let c1 = f.correct(&m);
            let mut idx = [0usize; 15];
            let n = m.update_indices(&mut idx);
            let mut x2 = StateVector::zeros();
            let mut p2 = p0;
            let c2 = dispatch_size!(n, correct_fixed, &mut x2, &mut p2, &idx[..n], &m);
            prop_assert_eq!(c1, c2);
            prop_assert!((f.state() - x2).abs().max() < 1e-9);
            prop_assert!((f.covariance() - p2).abs().max() < 1e-9);
        }

        /// The whole fast predict + correct against the textbook dense formulas:
        /// `P⁻ = F·P·Fᵀ + Δ·Q`, `K = P⁻Hᵀ(HP⁻Hᵀ + R)⁻¹`, `x⁺ = x⁻ + K·ν`,
        /// `P⁺ = (I−KH)P⁻(I−KH)ᵀ + KRKᵀ` with a dense 0/1 H, to 1e-9 relative.
        #[test]
        fn fast_predict_correct_equals_dense_formulas(
            v in proptest::collection::vec(-1.0f64..1.0, 15),
            a in proptest::collection::vec(-1.0f64..1.0, 225),
            zs in proptest::collection::vec(-2.0f64..2.0, 15),
            mask_bits in 1u32..(1 << 15),
            dt in 0.001f64..0.1,
        ) {
            let x0 = StateVector::from_column_slice(&v);
            let mm = StateCovariance::from_column_slice(&a);
            let p0 = mm * mm.transpose() + StateCovariance::identity() * 0.05;
            let mut m = Measurement::new();
            for i in 0..STATE_SIZE {
                m.mask[i] = mask_bits & (1 << i) != 0;
                m.z[i] = x0[i] + 0.1 * zs[i];
                m.r[(i, i)] = 0.1 + 0.01 * i as f64;
            }
            m.r[(6, 7)] = 0.02;
            m.r[(7, 6)] = 0.02;
            let noise = default_noise();
            let mut f = Ekf::new(x0, p0, noise.clone());
            f.predict(dt, None);
            prop_assert_eq!(f.correct(&m), Correction::Accepted);
            // dense reference
            let jd = crate::model::jacobian_dense(&crate::model::jacobian_blocks(&x0, dt));
            let xp = crate::model::transition(&x0, dt);
            let pp = jd * p0 * jd.transpose() + noise.q * dt;
            let mut idx = [0usize; 15];
            let n = m.update_indices(&mut idx);
            let hd = nalgebra::DMatrix::<f64>::from_fn(n, STATE_SIZE, |r, c| if idx[r] == c { 1.0 } else { 0.0 });
            let rd = nalgebra::DMatrix::<f64>::from_fn(n, n, |a, b| m.r[(idx[a], idx[b])]);
            let ppd = nalgebra::DMatrix::<f64>::from_column_slice(15, 15, pp.as_slice());
            let nu = nalgebra::DVector::<f64>::from_fn(n, |a, _| {
                let d = m.z[idx[a]] - xp[idx[a]];
                if is_angle(idx[a]) { reckon_core::rotation::wrap_angle(d) } else { d }
            });
            let s = &hd * &ppd * hd.transpose() + &rd;
            let k = &ppd * hd.transpose() * s.try_inverse().unwrap();
            let mut x1 = xp + StateVector::from_column_slice((&k * &nu).as_slice());
            wrap_state_angles(&mut x1);
            let ikh = nalgebra::DMatrix::<f64>::identity(15, 15) - &k * &hd;
            let p1 = &ikh * &ppd * ikh.transpose() + &k * &rd * k.transpose();
            let scale_p = p1.abs().max().max(1e-12);
            for r in 0..STATE_SIZE {
                let dx = (f.state()[r] - x1[r]).abs();
                let dx = if is_angle(r) { reckon_core::rotation::wrap_angle(f.state()[r] - x1[r]).abs() } else { dx };
                prop_assert!(dx <= 1e-9 * x1.abs().max().max(1.0), "x[{}]: {} vs {}", r, f.state()[r], x1[r]);
                for c in 0..STATE_SIZE {
                    let d = (f.covariance()[(r, c)] - p1[(r, c)]).abs();
                    prop_assert!(d <= 1e-9 * scale_p, "P[{},{}]: {} vs {}", r, c, f.covariance()[(r, c)], p1[(r, c)]);
                }
            }
        }

        #[test]
        fn fast_update_equals_joseph(
            a in proptest::collection::vec(-1.0f64..1.0, 225),
            zs in proptest::collection::vec(-2.0f64..2.0, 15),
            mask_bits in 1u32..(1 << 15),
        ) {
            let mm = StateCovariance::from_column_slice(&a);
            let p0 = mm * mm.transpose() + StateCovariance::identity() * 0.05;
            let mut m = Measurement::new();
            for i in 0..STATE_SIZE {
                m.mask[i] = mask_bits & (1 << i) != 0;
                m.z[i] = zs[i];
                m.r[(i, i)] = 0.1 + 0.01 * i as f64;
            }
            let mut idx = [0usize; 15];
            let n = m.update_indices(&mut idx);
            let mut x1 = StateVector::zeros();
            let mut p1 = p0;
            let c1 = dispatch_size!(n, correct_fixed, &mut x1, &mut p1, &idx[..n], &m);
            let mut x2 = StateVector::zeros();
            let mut p2 = p0;
            fn joseph<const M: usize>(x: &mut StateVector, p: &mut StateCovariance, idx: &[usize], m: &Measurement) -> Correction {
                let (z, r) = gather::<M>(m, idx);
                let mut nu = SVector::<f64, M>::zeros();
                let mut s = r;
                for k in 0..M { nu[k] = z[k] - x[idx[k]]; if is_angle(idx[k]) { nu[k] = reckon_core::rotation::wrap_angle(nu[k]); } }
                for a in 0..M { for b in 0..M { s[(a, b)] += p[(idx[a], idx[b])]; } }
                correct_joseph::<M>(x, p, idx, &nu, &s, &r, f64::INFINITY)
            }
            let c2 = dispatch_size!(n, joseph, &mut x2, &mut p2, &idx[..n], &m);
            prop_assert_eq!(c1, c2);
            prop_assert!((x1 - x2).abs().max() < 1e-9);
            prop_assert!((p1 - p2).abs().max() < 1e-9);
            prop_assert_eq!(p1, p1.transpose());
        }
    }
}
