//! Overlapping Allan deviation (IEEE Std 952 / 1554 conventions) and the model curves.
//!
//! For rate samples `y_k` at interval `Δt`, with `θ_k = Σ_{j<k} y_j·Δt` and cluster size
//! `m` (`τ = m·Δt`): `σ²(τ) = Σ_k (θ_{k+2m} − 2θ_{k+m} + θ_k)² / (2τ²(K − 2m))`.
//! Model terms: white noise `N²/τ`; first-order Gauss–Markov with stationary σ and
//! correlation time T: `(σT/τ)²·(2x − 3 + 4e^{−x} − e^{−2x})`, `x = τ/T` (its maximum is
//! 0.617σ at τ ≈ 1.89T); rate random walk `K²τ/3`; rounding to LSB q acts as white noise of
//! density `q/√(12·f)`.

/// Overlapping Allan deviation of `samples` (rate `rate_hz`) at cluster sizes `ms`.
/// Returns `(τ, σ(τ))` for every `m` with `2m < len`.
pub fn allan_deviation(samples: &[f64], rate_hz: f64, ms: &[usize]) -> Vec<(f64, f64)> {
    let dt = 1.0 / rate_hz;
    let mut theta = Vec::with_capacity(samples.len() + 1);
    let mut acc = 0.0;
    theta.push(0.0);
    for y in samples {
        acc += y * dt;
        theta.push(acc);
    }
    let n = theta.len();
    let mut out = Vec::new();
    for &m in ms {
        if m == 0 || 2 * m >= n {
            continue;
        }
        let tau = m as f64 * dt;
        let mut sum = 0.0;
        let count = n - 2 * m;
        for k in 0..count {
            let d = theta[k + 2 * m] - 2.0 * theta[k + m] + theta[k];
            sum += d * d;
        }
        out.push((tau, (sum / (2.0 * tau * tau * count as f64)).sqrt()));
    }
    out
}

/// Cluster sizes spaced `per_decade` per decade from 1 to `max_m`.
pub fn log_cluster_sizes(max_m: usize, per_decade: usize) -> Vec<usize> {
    let mut out: Vec<usize> = Vec::new();
    let steps = ((max_m as f64).log10() * per_decade as f64).ceil() as usize;
    for i in 0..=steps {
        let m = 10f64.powf(i as f64 / per_decade as f64).round() as usize;
        if m <= max_m && out.last() != Some(&m) {
            out.push(m);
        }
    }
    out
}

/// Allan variance of a first-order Gauss–Markov process (stationary std `sigma`,
/// correlation time `t_c`).
pub fn gauss_markov_avar(tau: f64, sigma: f64, t_c: f64) -> f64 {
    if sigma == 0.0 || t_c <= 0.0 {
        return 0.0;
    }
    let x = tau / t_c;
    let bracket = if x < 1e-3 {
        // series: 2x − 3 + 4e^{−x} − e^{−2x} = (2/3)x³ − (1/2)x⁴ + …
        2.0 / 3.0 * x.powi(3) - 0.5 * x.powi(4)
    } else {
        2.0 * x - 3.0 + 4.0 * (-x).exp() - (-2.0 * x).exp()
    };
    (sigma * t_c / tau).powi(2) * bracket
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_distr::StandardNormal;

    #[test]
    fn gauss_markov_peak_is_0617_sigma_at_189_tc() {
        // published: max ADEV 0.617σ at τ ≈ 1.89 T_c (docs/sensor-models.md §1.4)
        let (mut best_t, mut best) = (0.0, 0.0);
        for i in 1..4000 {
            let tau = i as f64 * 0.01;
            let a = gauss_markov_avar(tau, 1.0, 1.0).sqrt();
            if a > best {
                best = a;
                best_t = tau;
            }
        }
        assert!((best - 0.617).abs() < 0.002, "{best}");
        assert!((best_t - 1.89).abs() < 0.03, "{best_t}");
    }

    #[test]
    fn white_noise_allan_deviation_is_sigma_over_sqrt_m() {
        // per-sample σ, cluster m: ADEV = σ/√m (σ·√Δt/√τ)
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
        let x: Vec<f64> = (0..200_000)
            .map(|_| rng.sample::<f64, _>(StandardNormal))
            .collect();
        for (tau, a) in allan_deviation(&x, 1.0, &[1, 10, 100]) {
            let expect = 1.0 / tau.sqrt();
            assert!((a / expect - 1.0).abs() < 0.05, "τ {tau}: {a} vs {expect}");
        }
    }
}
