//! Filter consistency: NEES, ANEES, NIS and their χ² bounds (Bar-Shalom, Li & Kirubarajan,
//! *Estimation with Applications to Tracking and Navigation*, 2001, §5.4).
//!
//! - NEES `ε_k = e_kᵀ P_k⁻¹ e_k` with `e = x_true − x_est`; for a consistent filter
//!   `ε_k ~ χ²(n)`. NIS `ν_kᵀ S_k⁻¹ ν_k ~ χ²(m)` is the same quadratic form on innovations.
//! - ANEES: the average of N independent NEES values (N Monte-Carlo runs at one time, or one
//!   run over time as a looser check); `N·ε̄ ~ χ²(N·n)`, so its two-sided band at confidence
//!   `c` is `[χ²_{(1−c)/2}(N n)/N, χ²_{(1+c)/2}(N n)/N]` ([`average_nees_bounds`]).
//! - Trajectory NEES uses the position (and optionally heading) block of the estimate's ROS
//!   pose covariance (x y z roll pitch yaw order); heading error is wrapped.
//!
//! χ² quantiles are computed here: Wilson–Hilferty's cube-root normal approximation
//! (`x ≈ k(1 − 2/(9k) + z√(2/(9k)))³`, z from Acklam's rational inverse normal) as the start,
//! then a bracketed Newton iteration on the regularised incomplete gamma function
//! `P(k/2, x/2)` (series for `x < a + 1`, Lentz continued fraction otherwise; Numerical
//! Recipes §6.2), with ln Γ from the Lanczos approximation (g = 7, 9 terms).

use crate::Trajectory;
use crate::trajectory::PositionYawCovariance;
use crate::trajectory::yaw_of;
use nalgebra::{Isometry3, SMatrix, SVector};
use reckon_core::rotation::wrap_angle;

// ---------------------------------------------------------------------------------------------
// Special functions

/// ln Γ(x) for x > 0 (Lanczos, g = 7; relative error ~1e-15).
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x)Γ(1−x) = π / sin(πx).
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).abs().ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Regularised lower incomplete gamma P(a, x) and upper Q(a, x) = 1 − P, computed so that the
/// smaller of the two keeps full relative precision.
fn gamma_pq(a: f64, x: f64) -> (f64, f64) {
    if x <= 0.0 {
        return (0.0, 1.0);
    }
    let log_prefix = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        let mut term = 1.0 / a;
        let mut sum = term;
        for n in 1..10_000 {
            term *= x / (a + n as f64);
            sum += term;
            if term.abs() < sum.abs() * 1e-17 {
                break;
            }
        }
        let p = (sum.ln() + log_prefix).exp();
        (p, 1.0 - p)
    } else {
        const TINY: f64 = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < TINY {
                d = TINY;
            }
            c = b + an / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-16 {
                break;
            }
        }
        let q = (h.ln() + log_prefix).exp();
        (1.0 - q, q)
    }
}

/// Regularised lower incomplete gamma function P(a, x).
pub fn regularized_gamma_p(a: f64, x: f64) -> f64 {
    gamma_pq(a, x).0
}

/// χ² cumulative distribution function with `dof` degrees of freedom.
pub fn chi2_cdf(x: f64, dof: f64) -> f64 {
    gamma_pq(0.5 * dof, 0.5 * x).0
}

/// χ² density.
pub fn chi2_pdf(x: f64, dof: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let k = 0.5 * dof;
    ((k - 1.0) * x.ln() - 0.5 * x - k * std::f64::consts::LN_2 - ln_gamma(k)).exp()
}

/// Standard normal quantile, Acklam's rational approximation (relative error < 1.2e-9);
/// used as a starting value only.
fn normal_quantile_approx(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    const P_LOW: f64 = 0.02425;
    if p < P_LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - P_LOW {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// The `p`-quantile of χ²(`dof`): x with `P(X ≤ x) = p`. NaN when `p ∉ [0, 1]` or
/// `dof ≤ 0`; 0 at p = 0 and ∞ at p = 1.
pub fn chi2_quantile(p: f64, dof: f64) -> f64 {
    if !(0.0..=1.0).contains(&p) || dof.is_nan() || dof <= 0.0 || !dof.is_finite() {
        return f64::NAN;
    }
    if p == 0.0 {
        return 0.0;
    }
    if p == 1.0 {
        return f64::INFINITY;
    }
    let a = 0.5 * dof;
    // Wilson–Hilferty start; near zero use F(x) ≈ (x/2)^a / Γ(a + 1).
    let z = normal_quantile_approx(p);
    let h = 2.0 / (9.0 * dof);
    let wh = dof * (1.0 - h + z * h.sqrt()).powi(3);
    let small = 2.0 * ((p.ln() + ln_gamma(a + 1.0)) / a).exp();
    let mut x = if wh > 0.0 && wh > 0.5 * small {
        wh
    } else {
        small
    };
    // Residual in the better-conditioned tail: F(x) − p below the median, (1−p) − Q(x) above.
    let upper = p > 0.5;
    let resid = |x: f64| {
        let (pl, qu) = gamma_pq(a, 0.5 * x);
        if upper { (1.0 - p) - qu } else { pl - p }
    };
    // Bracket [lo, hi] with resid(lo) < 0 < resid(hi).
    let mut lo = 0.0;
    let mut hi = x.max(1e-300);
    let mut guard = 0;
    while resid(hi) < 0.0 && guard < 2000 {
        lo = hi;
        hi *= 2.0;
        guard += 1;
    }
    x = x.clamp(lo, hi);
    for _ in 0..200 {
        let r = resid(x);
        if r == 0.0 {
            return x;
        }
        if r < 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        let f = chi2_pdf(x, dof);
        let mut next = if f > 0.0 { x - r / f } else { f64::NAN };
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        if (next - x).abs() <= 1e-15 * x.abs() || hi - lo <= 1e-15 * hi {
            return next;
        }
        x = next;
    }
    x
}

/// Two-sided interval of χ²(`dof`) holding probability `confidence` (e.g. 0.95).
pub fn chi2_interval(confidence: f64, dof: f64) -> (f64, f64) {
    let alpha = 1.0 - confidence;
    (
        chi2_quantile(0.5 * alpha, dof),
        chi2_quantile(1.0 - 0.5 * alpha, dof),
    )
}

/// Band for the average of `n_samples` independent NEES (or NIS) values of `dof` each:
/// `[χ²_{α/2}(N·dof)/N, χ²_{1−α/2}(N·dof)/N]`.
pub fn average_nees_bounds(confidence: f64, dof: usize, n_samples: usize) -> (f64, f64) {
    let n = n_samples as f64;
    let (lo, hi) = chi2_interval(confidence, n * dof as f64);
    (lo / n, hi / n)
}

// ---------------------------------------------------------------------------------------------
// NEES / NIS

/// `eᵀ P⁻¹ e` via Cholesky; `None` when `P` is not symmetric positive definite.
pub fn nees<const D: usize>(
    error: &SVector<f64, D>,
    covariance: &SMatrix<f64, D, D>,
) -> Option<f64> {
    let sym = (covariance + covariance.transpose()) * 0.5;
    let chol = sym.cholesky()?;
    let v = chol.l().solve_lower_triangular(error)?;
    let q = v.norm_squared();
    q.is_finite().then_some(q)
}

/// NIS `νᵀ S⁻¹ ν` of an innovation ν with innovation covariance S (same form as [`nees`]).
pub fn nis<const M: usize>(
    innovation: &SVector<f64, M>,
    innovation_covariance: &SMatrix<f64, M, M>,
) -> Option<f64> {
    nees(innovation, innovation_covariance)
}

/// Which part of the pose enters trajectory NEES.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum NeesState {
    /// Horizontal position (x, y): 2 degrees of freedom. Default for ground vehicles.
    #[default]
    Xy,
    /// x, y and heading: 3 degrees of freedom.
    XyYaw,
    /// x, y, z: 3 degrees of freedom.
    Xyz,
}

impl NeesState {
    /// Degrees of freedom.
    pub fn dof(self) -> usize {
        match self {
            NeesState::Xy => 2,
            NeesState::XyYaw | NeesState::Xyz => 3,
        }
    }
    /// Name used in JSON and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            NeesState::Xy => "xy",
            NeesState::XyYaw => "xy-yaw",
            NeesState::Xyz => "xyz",
        }
    }
}

/// NEES values of associated trajectories, with their truth stamps.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NeesSeries {
    pub stamps: Vec<f64>,
    pub values: Vec<f64>,
    /// Pairs whose covariance block was not positive definite (left out).
    pub skipped: usize,
}

/// NEES of each **associated** pair from the estimate's pose covariance; `None` without
/// covariance.
pub fn nees_series(est: &Trajectory, truth: &Trajectory, state: NeesState) -> Option<NeesSeries> {
    let cov = est.pose_covariance.as_ref()?;
    let n = est.len().min(truth.len()).min(cov.len());
    let mut out = NeesSeries::default();
    for (k, c) in cov.iter().enumerate().take(n) {
        match pair_nees(&est.poses[k], &truth.poses[k], c, state) {
            Some(v) => {
                out.stamps.push(truth.stamps[k]);
                out.values.push(v);
            }
            None => out.skipped += 1,
        }
    }
    Some(out)
}

/// The NEES of one associated pair from the estimate's pose covariance block; `None` when the
/// block is not positive definite.
pub fn pair_nees(
    est: &Isometry3<f64>,
    truth: &Isometry3<f64>,
    c: &PositionYawCovariance,
    state: NeesState,
) -> Option<f64> {
    let d = truth.translation.vector - est.translation.vector;
    match state {
        NeesState::Xy => nees(&SVector::<f64, 2>::new(d.x, d.y), &c.xy()),
        NeesState::Xyz => nees(&d, &c.xyz()),
        NeesState::XyYaw => {
            let dyaw = wrap_angle(yaw_of(&truth.rotation) - yaw_of(&est.rotation));
            nees(&SVector::<f64, 3>::new(d.x, d.y, dyaw), &c.xy_yaw())
        }
    }
}

/// Time-averaged NEES of one run (associated trajectories); `None` without covariance or
/// without any positive-definite covariance.
pub fn anees(est: &Trajectory, truth: &Trajectory, state: NeesState) -> Option<f64> {
    let s = nees_series(est, truth, state)?;
    if s.values.is_empty() {
        return None;
    }
    Some(s.values.iter().sum::<f64>() / s.values.len() as f64)
}

/// The NEES at or under which an error lies inside the covariance's 95 % region (the ellipse
/// of the horizontal position for [`NeesState::Xy`]): the χ² quantile of `state`'s dof.
pub fn bound_95(state: NeesState) -> f64 {
    chi2_quantile(0.95, state.dof() as f64)
}

/// Share of the associated pairs whose error lies inside the estimate's 95 % region (NEES ≤
/// [`bound_95`]), of those with a positive-definite covariance; `None` without covariance or
/// without any such pair. An honest covariance covers about 95 %.
pub fn coverage_95(est: &Trajectory, truth: &Trajectory, state: NeesState) -> Option<f64> {
    let s = nees_series(est, truth, state)?;
    if s.values.is_empty() {
        return None;
    }
    let bound = bound_95(state);
    Some(s.values.iter().filter(|&&v| v <= bound).count() as f64 / s.values.len() as f64)
}

/// Monte-Carlo average NEES per time step: `ε̄_k = (1/N) Σ_runs ε_k`, over the common length.
pub fn ensemble_average(runs: &[Vec<f64>]) -> Vec<f64> {
    let Some(n) = runs.iter().map(Vec::len).min() else {
        return Vec::new();
    };
    let m = runs.len() as f64;
    (0..n)
        .map(|k| runs.iter().map(|r| r[k]).sum::<f64>() / m)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Matrix2, Vector2};

    #[test]
    fn ln_gamma_known_values() {
        assert_relative_eq!(ln_gamma(1.0), 0.0, epsilon = 1e-14);
        assert_relative_eq!(ln_gamma(5.0), 24.0f64.ln(), max_relative = 1e-14);
        assert_relative_eq!(
            ln_gamma(0.5),
            std::f64::consts::PI.sqrt().ln(),
            max_relative = 1e-14
        );
        assert_relative_eq!(
            ln_gamma(101.0),
            (1..=100).map(|k| (k as f64).ln()).sum::<f64>(),
            max_relative = 1e-14
        );
    }

    #[test]
    fn chi2_quantiles_match_closed_forms() {
        // dof 2: F(x) = 1 − e^{−x/2} ⇒ x_p = −2 ln(1 − p).
        for p in [1e-6, 0.025, 0.05, 0.5, 0.95, 0.975, 0.999_999] {
            assert_relative_eq!(
                chi2_quantile(p, 2.0),
                -2.0 * (1.0 - p).ln(),
                max_relative = 1e-12
            );
        }
        // dof 1: x_p = z_{(1+p)/2}²; z_0.975 = 1.959963984540054.
        assert_relative_eq!(
            chi2_quantile(0.95, 1.0),
            1.959963984540054f64.powi(2),
            max_relative = 1e-12
        );
        // CDF round trip at fractional and large dof.
        for dof in [0.7, 3.0, 15.0, 150.0, 1000.0] {
            for p in [0.001, 0.025, 0.3, 0.975, 0.9999] {
                let x = chi2_quantile(p, dof);
                assert_relative_eq!(chi2_cdf(x, dof), p, max_relative = 1e-11);
            }
        }
    }

    #[test]
    fn chi2_quantiles_match_tables() {
        // Standard χ² table values (6 significant digits).
        let table = [
            (0.025, 1.0, 0.000982069),
            (0.975, 1.0, 5.02389),
            (0.95, 1.0, 3.84146),
            (0.99, 1.0, 6.63490),
            (0.95, 3.0, 7.81473),
            (0.025, 3.0, 0.215795),
            (0.975, 3.0, 9.34840),
            (0.95, 6.0, 12.5916),
            (0.95, 10.0, 18.3070),
            (0.05, 10.0, 3.94030),
            (0.025, 15.0, 6.26214),
            (0.975, 15.0, 27.4884),
            (0.95, 30.0, 43.7730),
            (0.05, 100.0, 77.9295),
            (0.95, 100.0, 124.342),
        ];
        for (p, dof, x) in table {
            assert_relative_eq!(chi2_quantile(p, dof), x, max_relative = 5e-6);
        }
        // The ANEES bands of docs/sensor-models.md §4.5 (scipy, 3 digits).
        let (lo, hi) = average_nees_bounds(0.95, 3, 50);
        assert_relative_eq!(lo, 2.36, epsilon = 0.005);
        assert_relative_eq!(hi, 3.72, epsilon = 0.005);
        let (lo, hi) = average_nees_bounds(0.95, 2, 50);
        assert_relative_eq!(lo, 1.48, epsilon = 0.005);
        assert_relative_eq!(hi, 2.59, epsilon = 0.005);
        let (lo, hi) = average_nees_bounds(0.95, 1, 100);
        assert_relative_eq!(lo, 0.742, epsilon = 0.0005);
        assert_relative_eq!(hi, 1.296, epsilon = 0.0005);
        assert!(chi2_quantile(1.5, 2.0).is_nan());
        assert!(chi2_quantile(0.5, 0.0).is_nan());
    }

    #[test]
    fn nees_of_a_known_quadratic_form() {
        // P = diag(4, 1), e = (2, 3): eᵀP⁻¹e = 1 + 9 = 10.
        let v = nees(&Vector2::new(2.0, 3.0), &Matrix2::new(4.0, 0.0, 0.0, 1.0)).unwrap();
        assert_relative_eq!(v, 10.0, epsilon = 1e-14);
        // Correlated: P = [[2,1],[1,2]], P⁻¹ = [[2,−1],[−1,2]]/3; e = (1, 1): 2/3.
        let v = nis(&Vector2::new(1.0, 1.0), &Matrix2::new(2.0, 1.0, 1.0, 2.0)).unwrap();
        assert_relative_eq!(v, 2.0 / 3.0, epsilon = 1e-14);
        assert!(nees(&Vector2::new(1.0, 1.0), &Matrix2::new(1.0, 0.0, 0.0, -1.0)).is_none());
    }

    #[test]
    fn ensemble_average_per_step() {
        let runs = vec![vec![1.0, 2.0, 3.0], vec![3.0, 4.0]];
        assert_eq!(ensemble_average(&runs), vec![2.0, 3.0]);
    }
}
