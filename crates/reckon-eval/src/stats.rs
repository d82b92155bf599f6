//! Summary statistics exactly as evo reports them (numpy conventions):
//! `rmse = √(Σe²/n)`, `mean`, `median` (mean of the two middle values for even n), population
//! `std` (ddof = 0: `√(mean((e − mean)²))`), `min`, `max`, `sse = Σe²`.
//! Also [`percentile`] with numpy's default linear interpolation (for Monte-Carlo p95).

use serde::Serialize;

/// evo-style statistics of an error vector.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Stats {
    /// Number of values.
    pub n: usize,
    pub rmse: f64,
    pub mean: f64,
    pub median: f64,
    /// Population standard deviation (ddof = 0).
    pub std: f64,
    pub min: f64,
    pub max: f64,
    /// Sum of squares.
    pub sse: f64,
}

/// Statistics of `values`; `None` when empty or when a value is NaN.
pub fn stats(values: &[f64]) -> Option<Stats> {
    if values.is_empty() || values.iter().any(|v| v.is_nan()) {
        return None;
    }
    let n = values.len();
    let nf = n as f64;
    let sse: f64 = values.iter().map(|e| e * e).sum();
    let mean = values.iter().sum::<f64>() / nf;
    let var = values.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / nf;
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let median = if n % 2 == 1 {
        sorted[n / 2]
    } else {
        (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0
    };
    Some(Stats {
        n,
        rmse: (sse / nf).sqrt(),
        mean,
        median,
        std: var.sqrt(),
        min: sorted[0],
        max: sorted[n - 1],
        sse,
    })
}

/// The `q`-th percentile (0–100) with linear interpolation between order statistics
/// (numpy's default `method='linear'`): position `(n − 1)·q/100`.
pub fn percentile(values: &[f64], q: f64) -> Option<f64> {
    if values.is_empty() || !(0.0..=100.0).contains(&q) || values.iter().any(|v| v.is_nan()) {
        return None;
    }
    let mut s = values.to_vec();
    s.sort_by(f64::total_cmp);
    let pos = (s.len() - 1) as f64 * q / 100.0;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    let frac = pos - lo as f64;
    Some(s[lo] + (s[hi] - s[lo]) * frac)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn hand_computed_vector() {
        // e = [3, 1, 4, 1, 5, 9]: Σ = 23, mean = 23/6, Σe² = 133, sorted 1 1 3 4 5 9.
        let s = stats(&[3.0, 1.0, 4.0, 1.0, 5.0, 9.0]).unwrap();
        assert_eq!(s.n, 6);
        assert_relative_eq!(s.mean, 23.0 / 6.0, epsilon = 1e-15);
        assert_relative_eq!(s.sse, 133.0);
        assert_relative_eq!(s.rmse, (133.0f64 / 6.0).sqrt(), epsilon = 1e-15);
        assert_relative_eq!(s.median, 3.5);
        // Population variance = Σe²/n − mean² = 133/6 − 529/36 = 269/36.
        assert_relative_eq!(s.std, (269.0f64 / 36.0).sqrt(), epsilon = 1e-14);
        assert_eq!((s.min, s.max), (1.0, 9.0));
        let odd = stats(&[2.0, 7.0, 1.0]).unwrap();
        assert_eq!(odd.median, 2.0);
        assert_eq!(
            odd.std,
            (((2.0f64 - 10.0 / 3.0).powi(2)
                + (7.0f64 - 10.0 / 3.0).powi(2)
                + (1.0f64 - 10.0 / 3.0).powi(2))
                / 3.0)
                .sqrt()
        );
        assert!(stats(&[]).is_none());
        assert!(stats(&[1.0, f64::NAN]).is_none());
    }

    #[test]
    fn percentile_like_numpy() {
        let v = [10.0, 20.0, 30.0, 40.0, 50.0];
        assert_eq!(percentile(&v, 50.0), Some(30.0));
        // (n−1)·0.95 = 3.8 → 40 + 0.8·10.
        assert_relative_eq!(percentile(&v, 95.0).unwrap(), 48.0, epsilon = 1e-12);
        assert_eq!(percentile(&v, 0.0), Some(10.0));
        assert_eq!(percentile(&v, 100.0), Some(50.0));
        assert!(percentile(&v, 101.0).is_none());
    }
}
