//! Unscented Kalman filter over the rl 15-state model (rl `Ukf`, docs/robot_localization.md §5).
//!
//! L = 15, 2L+1 = 31 sigma points, `λ = α²(L+κ) − L`, `W₀ᵐ = λ/(L+λ)`,
//! `W₀ᶜ = W₀ᵐ + 1 − α² + β`, `Wᵢ = 1/(2(L+λ))`; points `x ± columns of chol((L+λ)·P)`.
//!
//! Predict: every point through [`crate::model::transition`] at its own angles. The predicted
//! mean is the propagated centre point `x̄ = f(χ₀)` and the covariance the sigma-point
//! covariance about it, `P = Σᵢ₌₁ Wᵢ·δᵢδᵢᵀ` with `δᵢ = χᵢ − χ₀` (angles wrapped; the
//! `W₀ᶜ` term vanishes as `δ₀ = 0`), then `P += Δ·Q̃` (rl adds Q after the spread); no
//! control term (rl computes it but never applies it).
//!
//! **Departure from rl (reckon's fix).** rl's mean is `Σ Wᵐχ = f(x̄) + m̄` with
//! `m̄ = Σᵢ₌₁ Wᵢδᵢ ≈ ½·Σ ∂²f·P`, the second-order term (independent of α). For the position
//! rows `f = p + R(ψ)·v·Δ`, so `m̄ ≈ −½·σψ²·R(ψ̄)·v·Δ` (plus the roll/pitch terms of the
//! Euler-rate map): every step's travel is scaled by `1 − σψ²/2`. Dead reckoning never
//! observes yaw, so with rl's default Q (yaw 0.06 rad²/s) `σψ² ≈ 0.06·t`: the UKF's
//! path shrinks from the first seconds and runs *backwards* once `σψ² > 2` (t ≳ 33 s), and
//! with two_d_mode off the `1/cos θ` term speeds up the yaw rate. The centre-point mean
//! equals the EKF's `f(x̄)`, so both filters integrate the same twist; the covariance (and
//! with it every gain) is still the unscented one. Where yaw is observed (rl's Husky test:
//! IMU yaw) σψ² stays small and the two means differ by millimetres.
//!
//! Correct: the predicted points are reused for the first correction after a predict and
//! regenerated otherwise; `P_zz`, `P_xz`, `S = P_zz + R`, `K = P_xz·S⁻¹`, rl's gate, and rl's
//! covariance update `P −= K·P_zz·Kᵀ` (not `K·S·Kᵀ`). rl's measurement function is a row
//! selection, so these sums equal sub-blocks of the covariance the points represent
//! (`P − Δ·Q̃` for predicted points, P for regenerated ones) and `ẑ = x̄[I]`; they are taken
//! from it directly instead of re-summing 31 points.
//!
//! Numerics: with rl's default α = 0.001 the weights are ±10⁶, so sums like `Σ Wᵢχᵢ` would
//! lose six digits; the centred sums above never form them. A Cholesky failure is repaired
//! (symmetrise, then growing diagonal jitter) instead of producing NaN.

use crate::control::ControlAcceleration;
use crate::fast::FastOutcome;
use crate::filter::{Filter, repair_covariance};
use crate::measurement::{Correction, Measurement, dispatch_size, gather, gather_lower};
use crate::model::{
    ProcessNoise, Trig, jacobian_blocks_with, sin_cos_small, symmetrize, transition,
    transition_with,
};
use crate::state::*;
use nalgebra::{SMatrix, SVector};
use reckon_core::rotation::wrap_angle;

const L: usize = STATE_SIZE;
const NSIG: usize = 2 * L + 1;

/// Sigma-point parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UkfParams {
    pub alpha: f64,
    pub kappa: f64,
    pub beta: f64,
}

impl Default for UkfParams {
    fn default() -> Self {
        Self {
            alpha: 0.001,
            kappa: 0.0,
            beta: 2.0,
        }
    }
}

/// The UKF.
#[derive(Debug, Clone)]
pub struct Ukf {
    x: StateVector,
    p: StateCovariance,
    noise: ProcessNoise,
    params: UkfParams,
    /// L + λ
    spread: f64,
    /// Wᵢ (i ≥ 1)
    wi: f64,
    sigma: SMatrix<f64, L, NSIG>,
    /// The sigma points match (x, P) as left by the last predict.
    sigma_fresh: bool,
    /// The covariance the predicted sigma points represent (P before `+ Δ·Q̃`).
    p_sigma: StateCovariance,
    /// rl quirk: before the first predict the sigma points are all zero and the first
    /// correction does nothing.
    sigma_zero: bool,
    /// P is exactly symmetric (the correction then mirrors a triangle instead of averaging).
    p_symmetric: bool,
    repairs: u64,
    /// `z_I` and the lower triangle of `R_II` of the correction in progress, gathered in
    /// place (the entries past the measured set are left from earlier ones and never read).
    gathered_z: [f64; STATE_SIZE],
    gathered_r: [[f64; STATE_SIZE]; STATE_SIZE],
}

impl Ukf {
    pub fn new(
        x0: StateVector,
        p0: StateCovariance,
        noise: ProcessNoise,
        params: UkfParams,
    ) -> Self {
        let lf = L as f64;
        let a2 = params.alpha * params.alpha;
        let lambda = a2 * (lf + params.kappa) - lf;
        let spread = lf + lambda;
        Self {
            x: x0,
            p: p0,
            noise,
            params,
            spread,
            wi: 1.0 / (2.0 * spread),
            sigma: SMatrix::zeros(),
            sigma_fresh: false,
            p_sigma: StateCovariance::zeros(),
            sigma_zero: true,
            p_symmetric: crate::fast::is_symmetric(&p0),
            repairs: 0,
            gathered_z: [0.0; STATE_SIZE],
            gathered_r: [[0.0; STATE_SIZE]; STATE_SIZE],
        }
    }

    /// The sigma-point parameters.
    pub fn params(&self) -> UkfParams {
        self.params
    }

    /// Lower Cholesky factor of `(L+λ)·P`, repairing P when it is not positive definite.
    fn sqrt_spread_p(&mut self) -> SMatrix<f64, L, L> {
        let scaled = self.p * self.spread;
        if let Some(c) = scaled.cholesky() {
            return c.unpack();
        }
        self.repairs += 1;
        symmetrize(&mut self.p);
        repair_covariance(&mut self.p, 1e-12);
        let scale = (0..L)
            .map(|i| self.p[(i, i)].abs())
            .fold(0.0, f64::max)
            .max(1e-12);
        let mut jitter = 1e-12 * scale;
        for _ in 0..40 {
            let mut q = self.p;
            for i in 0..L {
                q[(i, i)] += jitter;
            }
            if let Some(c) = (q * self.spread).cholesky() {
                self.p = q;
                return c.unpack();
            }
            jitter *= 10.0;
        }
        // last resort: the diagonal
        let mut d = SMatrix::<f64, L, L>::zeros();
        for i in 0..L {
            d[(i, i)] = (self.p[(i, i)].abs() * self.spread).sqrt();
        }
        d
    }

    /// The predict of the module docs without forming the 2L+1 points: with the lower factor
    /// `P = L·Lᵀ`, the points `x ± cᵢ`, `cᵢ = √(L+λ)·Lᵢ`, for i ≥ 6 keep the centre's angles,
    /// so `f(x ± cᵢ) − f(x) = ±J·cᵢ` exactly (the transition is linear in the other states at
    /// fixed angles) and their share of the sigma-point covariance is
    /// `2Wᵢ·J·(Σ_{i≥6} cᵢcᵢᵀ)·Jᵀ = J·S·Jᵀ`, S the Schur complement of P's leading 6×6 block
    /// ([`crate::fast::ukf_factor`]). Only the 12 points that move the angles are propagated,
    /// side by side ([`SigmaDeltas`]), their angle trigonometry from the centre's by the
    /// addition formulas. Same result as
    /// [`Self::predict_points`] up to rounding (the differences `f(χ) − f(x)` are formed
    /// without the cancellation against the absolute position). False (nothing changed) when
    /// P is not positive definite.
    fn predict_fast(&mut self, dt: f64) -> bool {
        let mut schur = crate::ekf_kernels::PaddedCov::zeros();
        let Some(lc) = crate::fast::ukf_factor(&self.p, schur.columns_mut()) else {
            return false;
        };
        let x0 = self.x;
        let t0 = Trig::of(&x0);
        let f0 = transition_with(&x0, &t0, dt);
        let blocks = jacobian_blocks_with(&x0, &t0, dt);
        let h2 = 0.5 * dt * dt;
        let v0 = x0.fixed_rows::<3>(LINEAR_VELOCITY).into_owned();
        let w0 = x0.fixed_rows::<3>(ANGULAR_VELOCITY).into_owned();
        let a0 = x0.fixed_rows::<3>(LINEAR_ACCELERATION).into_owned();
        let pos0 = t0.rotation() * (v0 * dt + a0 * h2);
        let ang0 = t0.euler_rate() * w0 * dt;
        let g = crate::simd::dispatch(SigmaDeltas {
            lc: &lc,
            x0: &x0,
            t0: &t0,
            sq: self.spread.sqrt(),
            gs: self.wi.sqrt(),
            dt,
            pos0: [pos0[0], pos0[1], pos0[2]],
            ang0: [ang0[0], ang0[1], ang0[2]],
        });
        crate::ekf_kernels::ukf_covariance(&schur, &blocks, &g, &mut self.p_sigma);
        self.p = self.p_sigma;
        // dynamic Q from the predicted mean (rl UKF)
        self.noise.add_to(&mut self.p, &f0, dt);
        self.x = f0;
        self.sigma_fresh = true;
        true
    }

    /// The predict over all 2L+1 sigma points (the reference path; also taken when P is not
    /// positive definite, as it repairs P).
    fn predict_points(&mut self, dt: f64) {
        self.generate_sigma();
        // Points x ± cᵢ for i ≥ 6 have exactly the centre's angles (the factor is lower
        // triangular), and f is linear in the non-angle states for fixed angles:
        // f(x ± cᵢ) = f(x) ± F·cᵢ. Only the 12 points that move the angles go through f.
        let centre: StateVector = self.sigma.column(0).into_owned();
        let trig0 = Trig::of(&centre);
        let r0 = trig0.rotation();
        let e0 = trig0.euler_rate();
        let f0 = transition_with(&centre, &trig0, dt);
        self.sigma.set_column(0, &f0);
        for i in 0..L {
            if i < 6 {
                for k in [1 + i, 1 + L + i] {
                    let c: StateVector = self.sigma.column(k).into_owned();
                    self.sigma.set_column(k, &transition(&c, dt));
                }
            } else {
                let c: StateVector = self.sigma.column(1 + i).into_owned() - centre;
                let v = c.fixed_rows::<3>(LINEAR_VELOCITY).into_owned();
                let w = c.fixed_rows::<3>(ANGULAR_VELOCITY).into_owned();
                let a = c.fixed_rows::<3>(LINEAR_ACCELERATION).into_owned();
                let mut d = c;
                let dpos = r0 * (v * dt + a * (0.5 * dt * dt));
                let dang = e0 * w * dt;
                for k in 0..3 {
                    d[POSITION + k] += dpos[k];
                    d[ORIENTATION + k] += dang[k];
                    d[LINEAR_VELOCITY + k] += a[k] * dt;
                }
                let mut plus = f0 + d;
                let mut minus = f0 - d;
                wrap_state_angles(&mut plus);
                wrap_state_angles(&mut minus);
                self.sigma.set_column(1 + i, &plus);
                self.sigma.set_column(1 + L + i, &minus);
            }
        }
        // The predicted mean is the propagated centre point (see the module docs: the
        // weighted mean Σ Wᵐχ adds the second-order term ½·Σ f''·P, which with an
        // unobserved, growing yaw variance shrinks and then reverses the travelled distance).
        // The covariance is the sigma-point covariance about that mean.
        let x: StateVector = self.sigma.column(0).into_owned();
        let mut deltas = SMatrix::<f64, L, { NSIG - 1 }>::zeros();
        for k in 1..NSIG {
            deltas.set_column(k - 1, &state_diff(&self.sigma.column(k).into_owned(), &x));
        }
        let mut p = StateCovariance::zeros();
        p.gemm(self.wi, &deltas, &deltas.transpose(), 0.0);
        symmetrize(&mut p);
        self.p_sigma = p;
        // dynamic Q from the predicted mean (rl UKF)
        self.noise.add_to(&mut p, &x, dt);
        self.x = x;
        self.p = p;
        self.sigma_fresh = true;
    }

    fn generate_sigma(&mut self) {
        let s = self.sqrt_spread_p();
        self.sigma.set_column(0, &self.x);
        for i in 0..L {
            let c = s.column(i);
            self.sigma.set_column(1 + i, &(self.x + c));
            self.sigma.set_column(1 + L + i, &(self.x - c));
        }
    }
}

/// Points propagated one by one in [`Ukf::predict_fast`]: `2·UKF_NONLINEAR`.
const MOVING: usize = 2 * crate::fast::UKF_NONLINEAR;

/// The scaled deltas `gⱼ = √Wᵢ·(f(x ± cᵢ) − f(x))` of the points that move the angles (angles
/// wrapped), point j = 2i (+) and 2i + 1 (−) of the factor's column i, computed with the 12
/// points side by side in lanes (so the SIMD builds vectorise across points). Each point's
/// arithmetic is the per-point loop's ([`Trig::shifted`], then the motion `R·(v·Δ + a·Δ²/2)`,
/// `E·ω·Δ` as in [`transition_with`]), operation for operation, and no
/// product is fused with a sum, so every backend gives the scalar result bit for bit.
#[derive(Clone, Copy)]
struct SigmaDeltas<'a> {
    lc: &'a [crate::fast::Col; crate::fast::UKF_NONLINEAR],
    x0: &'a StateVector,
    t0: &'a Trig,
    /// √(L+λ)
    sq: f64,
    /// √Wᵢ
    gs: f64,
    dt: f64,
    pos0: [f64; 3],
    ang0: [f64; 3],
}

impl crate::simd::Kernel for SigmaDeltas<'_> {
    type Output = [[f64; 16]; MOVING];
    #[inline(always)]
    fn apply<B: crate::simd::Lanes>(self, _: B) -> Self::Output {
        sigma_deltas(&self)
    }
}

#[inline(always)]
fn sigma_deltas(k: &SigmaDeltas<'_>) -> [[f64; 16]; MOVING] {
    let (dt, h2) = (k.dt, 0.5 * k.dt * k.dt);
    // h = ±cᵢ by state row, across the points; cᵢ is zero above row i
    let mut h = [[0.0; MOVING]; L];
    let mut sin_off = [[0.0; MOVING]; 3];
    let mut cos_off = [[0.0; MOVING]; 3];
    for (i, li) in k.lc.iter().enumerate() {
        let mut c = [0.0; L];
        for r in i..L {
            c[r] = k.sq * li[r];
        }
        let sc = [
            sin_cos_small(c[ROLL]),
            sin_cos_small(c[PITCH]),
            sin_cos_small(c[YAW]),
        ];
        for (kk, sg) in [1.0f64, -1.0].into_iter().enumerate() {
            let j = 2 * i + kk;
            for r in 0..L {
                h[r][j] = c[r] * sg;
            }
            for a in 0..3 {
                sin_off[a][j] = sg * sc[a].0;
                cos_off[a][j] = sc[a].1;
            }
        }
    }
    let x0 = k.x0;
    let t0 = k.t0;
    // the shifted trigonometry (Trig::shifted) and the motion (motion) of every point
    let base = [(t0.sr, t0.cr), (t0.sp, t0.cp), (t0.sy, t0.cy)];
    let mut sn = [[0.0; MOVING]; 3];
    let mut cs = [[0.0; MOVING]; 3];
    for a in 0..3 {
        let (s0, c0) = base[a];
        for j in 0..MOVING {
            let (sh, ch) = (sin_off[a][j], cos_off[a][j]);
            sn[a][j] = s0 * ch + c0 * sh;
            cs[a][j] = c0 * ch - s0 * sh;
        }
    }
    let mut g = [[0.0; 16]; MOVING];
    let mut ang_raw = [[0.0; MOVING]; 3];
    for j in 0..MOVING {
        let (sr, cr, sp, cp, sy, cy) = (sn[0][j], cs[0][j], sn[1][j], cs[1][j], sn[2][j], cs[2][j]);
        let chi = |r: usize| x0[r] + h[r][j];
        let u = [
            chi(VX) * dt + chi(AX) * h2,
            chi(VY) * dt + chi(AY) * h2,
            chi(VZ) * dt + chi(AZ) * h2,
        ];
        let rot = [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ];
        let ic = 1.0 / cp;
        let tp = sp * ic;
        let (p, q, w) = (chi(VROLL), chi(VPITCH), chi(VYAW));
        let ang = [
            (p + sr * tp * q + cr * tp * w) * dt,
            (cr * q - sr * w) * dt,
            (sr * ic * q + cr * ic * w) * dt,
        ];
        for e in 0..3 {
            let pos = rot[e][0] * u[0] + rot[e][1] * u[1] + rot[e][2] * u[2];
            g[j][POSITION + e] = k.gs * (h[POSITION + e][j] + (pos - k.pos0[e]));
            ang_raw[e][j] = h[ORIENTATION + e][j] + (ang[e] - k.ang0[e]);
            g[j][LINEAR_VELOCITY + e] =
                k.gs * (h[LINEAR_VELOCITY + e][j] + h[LINEAR_ACCELERATION + e][j] * dt);
            g[j][ANGULAR_VELOCITY + e] = k.gs * h[ANGULAR_VELOCITY + e][j];
            g[j][LINEAR_ACCELERATION + e] = k.gs * h[LINEAR_ACCELERATION + e][j];
        }
    }
    for e in 0..3 {
        for j in 0..MOVING {
            g[j][ORIENTATION + e] = k.gs * wrap_angle(ang_raw[e][j]);
        }
    }
    g
}

/// `a − b` with the angle components wrapped.
fn state_diff(a: &StateVector, b: &StateVector) -> StateVector {
    let mut d = a - b;
    for i in ROLL..=YAW {
        d[i] = wrap_angle(d[i]);
    }
    d
}

impl Filter for Ukf {
    fn state(&self) -> &StateVector {
        &self.x
    }
    fn covariance(&self) -> &StateCovariance {
        &self.p
    }
    fn reset_to(&mut self, x: StateVector, p: StateCovariance) {
        self.x = x;
        self.p = p;
        self.p_symmetric = crate::fast::is_symmetric(&p);
        self.sigma_fresh = false;
    }

    fn predict(&mut self, dt: f64, _control: Option<&ControlAcceleration>) {
        self.sigma_zero = false;
        if !self.predict_fast(dt) {
            self.predict_points(dt);
        }
        // both leave P = (symmetric P_σ) + Δ·Q̃
        self.p_symmetric = self.noise.is_symmetric();
    }

    fn correct(&mut self, m: &Measurement) -> Correction {
        let mut idx = [0usize; STATE_SIZE];
        let n = m.update_indices(&mut idx);
        if n == 0 {
            return Correction::Empty;
        }
        if self.sigma_zero {
            // rl: the constructor's all-zero sigma points give K = 0
            self.sigma_zero = false;
            self.sigma_fresh = false;
            return Correction::Accepted;
        }
        // With a selection H the sigma-point sums reduce exactly to the covariance the points
        // represent: P_zz = P_σ[I,I], P_xz = P_σ[:,I], ẑ = x[I]. Predicted points represent
        // P_σ = P − Δ·Q̃; points regenerated after a correction represent P itself.
        let p_sigma = self.sigma_fresh.then_some(&self.p_sigma);
        let idx = &idx[..n];
        gather_lower(m, idx, &mut self.gathered_z, &mut self.gathered_r);
        let (out, check) = match crate::fast::correct_ukf(
            &mut self.x,
            &mut self.p,
            p_sigma,
            idx,
            &self.gathered_z,
            &self.gathered_r,
            m.threshold_squared(),
            self.p_symmetric,
        ) {
            FastOutcome::Accepted { clean } => {
                wrap_state_angles(&mut self.x);
                (Correction::Accepted, !clean)
            }
            FastOutcome::Rejected(d2) => (Correction::Rejected { mahalanobis2: d2 }, false),
            FastOutcome::NotPd => {
                // (x and P are untouched when S is not positive definite)
                let p_sigma = if self.sigma_fresh {
                    self.p_sigma
                } else {
                    self.p
                };
                let out = dispatch_size!(n, correct_fixed, self, &p_sigma, idx, m);
                (out, out == Correction::Accepted)
            }
        };
        self.sigma_fresh = false;
        // the fast kernel already checked what repair_covariance checks
        if check && repair_covariance(&mut self.p, 1e-12) {
            self.repairs += 1;
        }
        // an accepted update symmetrises P; a rejected one leaves it as it was
        if out == Correction::Accepted {
            self.p_symmetric = true;
        }
        out
    }

    fn repairs(&self) -> u64 {
        self.repairs
    }
}

fn correct_fixed<const M: usize>(
    f: &mut Ukf,
    p_sigma: &StateCovariance,
    idx: &[usize],
    m: &Measurement,
) -> Correction {
    let (z, r) = gather::<M>(m, idx);
    let mut pxz = SMatrix::<f64, L, M>::zeros();
    let mut nu = SVector::<f64, M>::zeros();
    for a in 0..M {
        pxz.set_column(a, &p_sigma.column(idx[a]));
        let d = z[a] - f.x[idx[a]];
        nu[a] = if is_angle(idx[a]) { wrap_angle(d) } else { d };
    }
    let mut pzz = SMatrix::<f64, M, M>::zeros();
    for a in 0..M {
        for b in 0..M {
            pzz[(a, b)] = pxz[(idx[a], b)];
        }
    }
    let s = pzz + r;
    let thr2 = m.threshold_squared();
    // G = S⁻¹·P_xzᵀ = Kᵀ
    let (g, d2) = match s.cholesky() {
        Some(ch) => (ch.solve(&pxz.transpose()), nu.dot(&ch.solve(&nu))),
        None => {
            let Some(si) = s.try_inverse() else {
                return Correction::Singular;
            };
            (si * pxz.transpose(), (nu.transpose() * si * nu)[(0, 0)])
        }
    };
    if !(d2 < thr2) {
        return Correction::Rejected { mahalanobis2: d2 };
    }
    f.x.gemv_tr(1.0, &g, &nu, 1.0);
    wrap_state_angles(&mut f.x);
    // rl: P −= K·P_zz·Kᵀ
    let pg = pzz * g;
    f.p.gemm_tr(-1.0, &g, &pg, 1.0);
    symmetrize(&mut f.p);
    Correction::Accepted
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ekf::Ekf;
    use crate::model::DEFAULT_Q_DIAGONAL;
    use approx::assert_relative_eq;

    fn noise() -> ProcessNoise {
        ProcessNoise::new(
            StateCovariance::from_diagonal(&StateVector::from_column_slice(&DEFAULT_Q_DIAGONAL)),
            false,
        )
    }

    #[test]
    fn weights_match_reference_values() {
        let f = Ukf::new(
            StateVector::zeros(),
            StateCovariance::identity(),
            noise(),
            UkfParams::default(),
        );
        // docs/robot_localization.md §5: L+λ = 1.5e-5, Wᵢ = 33 333.33
        assert_relative_eq!(f.spread, 1.5e-5, epsilon = 1e-15);
        assert_relative_eq!(f.wi, 33_333.333_333, epsilon = 1e-3);
    }

    #[test]
    fn predict_matches_ekf_for_near_linear_motion() {
        // the UT mean differs from f(x) by ½·tr(f''·P): with P ~ 1e-6 both agree to ~1e-7
        let mut x0 = StateVector::zeros();
        x0[VX] = 1.0;
        x0[VYAW] = 0.3;
        x0[YAW] = 0.5;
        let mut p0 = StateCovariance::identity() * 1e-6;
        p0[(VX, VYAW)] = 2e-7;
        p0[(VYAW, VX)] = 2e-7;
        let mut u = Ukf::new(x0, p0, noise(), UkfParams::default());
        let mut e = Ekf::new(x0, p0, noise());
        u.predict(0.1, None);
        e.predict(0.1, None);
        assert!((u.state() - e.state()).abs().max() < 1e-7);
        assert!((u.covariance() - e.covariance()).abs().max() < 1e-9);
    }

    #[test]
    fn scalar_update_against_kalman_with_rl_covariance_rule() {
        // linear measurement: P_zz = P_ii = 4, S = 5, K = 0.8: x = 0.8·3; rl's P −= K·P_zz·K = 4 − 2.56
        let mut p0 = StateCovariance::identity();
        p0[(VX, VX)] = 4.0;
        let mut u = Ukf::new(StateVector::zeros(), p0, noise(), UkfParams::default());
        u.sigma_zero = false;
        let mut m = Measurement::new();
        m.mask[VX] = true;
        m.z[VX] = 3.0;
        m.r[(VX, VX)] = 1.0;
        assert_eq!(u.correct(&m), Correction::Accepted);
        assert_relative_eq!(u.state()[VX], 2.4, epsilon = 1e-6);
        assert_relative_eq!(u.covariance()[(VX, VX)], 4.0 - 0.64 * 4.0, epsilon = 1e-6);
    }
    /// The per-point reference of [`SigmaDeltas`]: each of the 12 points through
    /// [`Trig::shifted`] and `motion`, one at a time (the loop the kernel replaced).
    fn sigma_deltas_per_point(k: &SigmaDeltas<'_>) -> [[f64; 16]; MOVING] {
        let (dt, h2) = (k.dt, 0.5 * k.dt * k.dt);
        let mut g = [[0.0; 16]; MOVING];
        for (i, li) in k.lc.iter().enumerate() {
            let mut c = StateVector::zeros();
            for r in i..L {
                c[r] = k.sq * li[r];
            }
            let sc = [
                sin_cos_small(c[ROLL]),
                sin_cos_small(c[PITCH]),
                sin_cos_small(c[YAW]),
            ];
            for (kk, sign) in [1.0f64, -1.0].into_iter().enumerate() {
                let h = c * sign;
                let chi = k.x0 + h;
                let t = k.t0.shifted(&sc, sign);
                let (pos, ang) = motion(&t, &chi, dt, h2);
                let gk = &mut g[2 * i + kk];
                for e in 0..3 {
                    gk[POSITION + e] = k.gs * (h[POSITION + e] + (pos[e] - k.pos0[e]));
                    gk[ORIENTATION + e] =
                        k.gs * wrap_angle(h[ORIENTATION + e] + (ang[e] - k.ang0[e]));
                    gk[LINEAR_VELOCITY + e] =
                        k.gs * (h[LINEAR_VELOCITY + e] + h[LINEAR_ACCELERATION + e] * dt);
                    gk[ANGULAR_VELOCITY + e] = k.gs * h[ANGULAR_VELOCITY + e];
                    gk[LINEAR_ACCELERATION + e] = k.gs * h[LINEAR_ACCELERATION + e];
                }
            }
        }
        g
    }

    /// `(R·(v·Δ + a·Δ²/2), E·ω·Δ)` at the angles of `t` (as in [`transition_with`], written out,
    /// with one division by cos θ instead of three).
    fn motion(t: &Trig, x: &StateVector, dt: f64, h2: f64) -> ([f64; 3], [f64; 3]) {
        let Trig {
            sr,
            cr,
            sp,
            cp,
            sy,
            cy,
        } = *t;
        let u = [
            x[VX] * dt + x[AX] * h2,
            x[VY] * dt + x[AY] * h2,
            x[VZ] * dt + x[AZ] * h2,
        ];
        let r = [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ];
        let ic = 1.0 / cp;
        let tp = sp * ic;
        let (p, q, w) = (x[VROLL], x[VPITCH], x[VYAW]);
        let pos = [
            r[0][0] * u[0] + r[0][1] * u[1] + r[0][2] * u[2],
            r[1][0] * u[0] + r[1][1] * u[1] + r[1][2] * u[2],
            r[2][0] * u[0] + r[2][1] * u[1] + r[2][2] * u[2],
        ];
        let ang = [
            (p + sr * tp * q + cr * tp * w) * dt,
            (cr * q - sr * w) * dt,
            (sr * ic * q + cr * ic * w) * dt,
        ];
        (pos, ang)
    }

    proptest::proptest! {
        /// The 12 moving points computed side by side equal the per-point loop bit for bit,
        /// on every backend this CPU has (large angle offsets included, which take the
        /// library sine and wrap).
        #[test]
        fn sigma_deltas_equal_the_per_point_loop_bit_for_bit(
            a in proptest::collection::vec(-1.0f64..1.0, 225),
            xs in proptest::collection::vec(-3.0f64..3.0, 15),
            spread in 1e-6f64..40.0,
            dt in 1e-3f64..0.5,
        ) {
            let p = crate::test_support::random_psd(&a, 0.05);
            let mut schur = crate::ekf_kernels::PaddedCov::zeros();
            let lc = crate::fast::ukf_factor(&p, schur.columns_mut()).expect("PD");
            let x0 = StateVector::from_column_slice(&xs);
            let t0 = Trig::of(&x0);
            let k = SigmaDeltas {
                lc: &lc,
                x0: &x0,
                t0: &t0,
                sq: spread.sqrt(),
                gs: (1.0 / (2.0 * spread)).sqrt(),
                dt,
                pos0: [0.1, -0.2, 0.3],
                ang0: [0.01, 0.02, -0.03],
            };
            let want = sigma_deltas_per_point(&k);
            for be in crate::test_support::backends() {
                let got = crate::test_support::run_on(be, k);
                for j in 0..MOVING {
                    for r in 0..16 {
                        proptest::prop_assert_eq!(
                            got[j][r].to_bits(), want[j][r].to_bits(),
                            "{:?} point {} row {}", be, j, r
                        );
                    }
                }
            }
        }
    }

    proptest::proptest! {
        /// The fast masked update equals rl's dense UKF formulas with a 0/1 H:
        /// `S = H·P_σ·Hᵀ + R`, `K = P_σHᵀ·S⁻¹`, `x += K·ν`, `P −= K·(H·P_σ·Hᵀ)·Kᵀ`, to 1e-9
        /// relative, for random PSD P, P_σ and random masks.
        #[test]
        fn fast_update_equals_dense_rl_formulas(
            a in proptest::collection::vec(-1.0f64..1.0, 225),
            qd in proptest::collection::vec(0.0f64..0.2, 15),
            zs in proptest::collection::vec(-1.0f64..1.0, 15),
            mask_bits in 1u32..(1 << 15),
        ) {
            let mm = StateCovariance::from_column_slice(&a);
            let p_sigma = mm * mm.transpose() + StateCovariance::identity() * 0.05;
            let p0 = p_sigma + StateCovariance::from_diagonal(&StateVector::from_column_slice(&qd));
            let mut m = Measurement::new();
            for i in 0..STATE_SIZE {
                m.mask[i] = mask_bits & (1 << i) != 0;
                m.z[i] = 0.2 * zs[i];
                m.r[(i, i)] = 0.1 + 0.01 * i as f64;
            }
            m.r[(9, 10)] = 0.01;
            m.r[(10, 9)] = 0.01;
            let mut u = Ukf::new(StateVector::zeros(), p0, noise(), UkfParams::default());
            u.sigma_zero = false;
            u.sigma_fresh = true;
            u.p_sigma = p_sigma;
            proptest::prop_assert_eq!(u.correct(&m), Correction::Accepted);
            let mut idx = [0usize; 15];
            let n = m.update_indices(&mut idx);
            let hd = nalgebra::DMatrix::<f64>::from_fn(n, L, |r, c| if idx[r] == c { 1.0 } else { 0.0 });
            let rd = nalgebra::DMatrix::<f64>::from_fn(n, n, |a, b| m.r[(idx[a], idx[b])]);
            let psd = nalgebra::DMatrix::<f64>::from_column_slice(L, L, p_sigma.as_slice());
            let p0d = nalgebra::DMatrix::<f64>::from_column_slice(L, L, p0.as_slice());
            let nu = nalgebra::DVector::<f64>::from_fn(n, |a, _| m.z[idx[a]]);
            let pzz = &hd * &psd * hd.transpose();
            let k = &psd * hd.transpose() * (&pzz + &rd).try_inverse().unwrap();
            let x1 = &k * &nu;
            let p1 = &p0d - &k * &pzz * k.transpose();
            let scale = p1.abs().max();
            for r in 0..L {
                proptest::prop_assert!((u.state()[r] - x1[r]).abs() <= 1e-9 * x1.abs().max().max(1e-3));
                for c in 0..L {
                    let d = (u.covariance()[(r, c)] - p1[(r, c)]).abs();
                    proptest::prop_assert!(d <= 1e-9 * scale, "P[{},{}] {} vs {}", r, c, u.covariance()[(r, c)], p1[(r, c)]);
                }
            }
        }
    }

    /// A noise-free constant-turn wheel-odometry stream (body twist vx, vyaw) at 50 Hz.
    fn constant_turn(seconds: f64, vx: f64, vyaw: f64) -> Vec<reckon_core::Record> {
        use reckon_core::msg::{Header, Message, Odometry};
        let n = (seconds * 50.0).round() as i64;
        (0..=n)
            .map(|k| {
                let stamp_ns = k * 20_000_000;
                let mut o = Odometry {
                    header: Header {
                        stamp_ns,
                        frame_id: "odom".into(),
                    },
                    child_frame_id: "base_link".into(),
                    ..Default::default()
                };
                o.twist.twist.linear.x = vx;
                o.twist.twist.angular.z = vyaw;
                o.twist.covariance = nalgebra::Matrix6::identity() * 1e-3;
                reckon_core::Record {
                    topic: reckon_core::msg::topics::WHEEL_ODOM.into(),
                    log_time_ns: stamp_ns,
                    msg: Message::Odometry(Box::new(o)),
                }
            })
            .collect()
    }

    fn final_estimate(
        kind: crate::FilterKind,
        two_d: bool,
        recs: &[reckon_core::Record],
    ) -> crate::Estimate {
        let mut cfg = crate::preset("wheel").unwrap();
        cfg.two_d_mode = two_d;
        let mut node = crate::Node::new(cfg, kind, &[]).unwrap();
        let mut last = None;
        for r in recs {
            last = node.process(r).into_iter().last().or(last);
        }
        last.expect("the node published estimates")
    }

    #[test]
    fn ukf_follows_ekf_on_simulated_wheel_preset() {
        // Wheel odometry never observes yaw, so with rl's default Q (yaw 0.06 rad²/s) the yaw
        // variance grows to σ² ≈ 0.06·t. Both filters integrate the same measured twist, so
        // their positions must agree: the only differences are the first updates' transients
        // (a few mm). The chord of a circle of radius R = v/ω after angle θ = ω·t is
        // 2R·sin(θ/2); both filters must match it within one 20 ms output step of travel
        // (v·0.02 = 0.02 m) plus the same initialisation lag (< 0.03 m).
        // (The bug: the unscented mean of R(ψ)·v·Δ is (1 − σ²/2)·R(ψ̄)·v·Δ, which shrinks
        // the travelled distance and turns it backwards once σ² > 2.)
        let (t, v, w) = (20.0, 1.0, 0.2);
        let recs = constant_turn(t, v, w);
        let chord = 2.0 * (v / w) * (0.5 * w * t).sin();
        for two_d in [true, false] {
            let e = final_estimate(crate::FilterKind::Ekf, two_d, &recs);
            let u = final_estimate(crate::FilterKind::Ukf, two_d, &recs);
            let pe = e.state.fixed_rows::<3>(X).into_owned();
            let pu = u.state.fixed_rows::<3>(X).into_owned();
            let gap = (pu - pe).norm();
            eprintln!(
                "two_d_mode {two_d}: EKF {:.4} m, UKF {:.4} m from the start (chord {chord:.4}), gap {gap:.4} m",
                pe.norm(),
                pu.norm()
            );
            assert!(
                gap < 0.02,
                "two_d_mode {two_d}: UKF {pu:?} is {gap:.3} m from EKF {pe:?}"
            );
            assert!(
                wrap_angle(u.state[YAW] - e.state[YAW]).abs() < 1e-3,
                "two_d_mode {two_d}: yaw UKF {} EKF {}",
                u.state[YAW],
                e.state[YAW]
            );
            for (name, p) in [("EKF", pe), ("UKF", pu)] {
                let d = p.norm();
                assert!(
                    (d - chord).abs() < 0.05,
                    "two_d_mode {two_d}: {name} is {d:.3} m from the start, chord {chord:.3} m"
                );
            }
        }
    }
}
