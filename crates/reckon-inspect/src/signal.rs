//! Sampled signals: stamp-interval statistics (rate, jitter, gaps), linear interpolation, and
//! the time offset between two signals by normalised cross-correlation with sub-sample
//! (parabolic) interpolation of the peak. Plain functions over arrays, no I/O.

use serde::Serialize;

/// A scalar signal: stamps (s, increasing) and values.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    pub t: Vec<f64>,
    pub v: Vec<f64>,
}

impl Series {
    pub fn new(t: Vec<f64>, v: Vec<f64>) -> Self {
        debug_assert_eq!(t.len(), v.len());
        Series { t, v }
    }

    pub fn len(&self) -> usize {
        self.t.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The median stamp interval (s), `None` with fewer than two samples.
    pub fn median_dt(&self) -> Option<f64> {
        median_interval(&self.t)
    }

    /// The value at `t` linearly interpolated between the two samples around it; `None`
    /// outside the samples or where those two lie more than `max_gap` apart.
    pub fn at(&self, t: f64, max_gap: f64) -> Option<f64> {
        let n = self.t.len();
        if n == 0 || !(t >= self.t[0] && t <= self.t[n - 1]) {
            return None;
        }
        let k = self.t.partition_point(|&s| s <= t);
        if k == 0 {
            return Some(self.v[0]);
        }
        if k == n {
            return Some(self.v[n - 1]);
        }
        let (t0, t1) = (self.t[k - 1], self.t[k]);
        if t1 - t0 > max_gap {
            return None;
        }
        let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        Some(self.v[k - 1] + w * (self.v[k] - self.v[k - 1]))
    }
}

/// One interval between two stamps longer than [`GAP_FACTOR`] × the median interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Gap {
    /// Stamp before the gap (s from the recording's start).
    pub start_s: f64,
    pub length_s: f64,
}

/// An interval longer than this many median intervals is a gap.
pub const GAP_FACTOR: f64 = 5.0;

/// Most gaps listed one by one (all are counted).
pub const MAX_GAPS_LISTED: usize = 20;

/// Stamp statistics of one topic.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IntervalStats {
    pub count: usize,
    /// 1 / median interval (Hz).
    pub rate_hz: f64,
    pub median_interval_s: f64,
    /// Standard deviation of the intervals (s).
    pub jitter_s: f64,
    /// Intervals ≤ 0 (stamps repeated or going back).
    pub non_increasing: usize,
    /// Intervals longer than 5 × the median, how many and the first few.
    pub gap_count: usize,
    pub gaps: Vec<Gap>,
    pub span_s: f64,
}

/// The median of the successive differences of `t` (stamps in any order are taken as given).
pub fn median_interval(t: &[f64]) -> Option<f64> {
    if t.len() < 2 {
        return None;
    }
    let d: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    median(&d)
}

/// The median of finite values (`None` when there are none).
pub fn median(v: &[f64]) -> Option<f64> {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return None;
    }
    s.sort_by(f64::total_cmp);
    let n = s.len();
    Some(if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    })
}

/// Mean and sample standard deviation (0 for one value); `None` for none.
pub fn mean_std(v: &[f64]) -> Option<(f64, f64)> {
    if v.is_empty() {
        return None;
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    if v.len() < 2 {
        return Some((m, 0.0));
    }
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    Some((m, var.max(0.0).sqrt()))
}

/// Rate, jitter and gaps of a topic's stamps (s); `None` with fewer than two stamps.
pub fn interval_stats(t: &[f64]) -> Option<IntervalStats> {
    let med = median_interval(t)?;
    let d: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let (_, jitter) = mean_std(&d)?;
    let mut gaps = Vec::new();
    let mut gap_count = 0;
    if med > 0.0 {
        for (k, dt) in d.iter().enumerate() {
            if *dt > GAP_FACTOR * med {
                gap_count += 1;
                if gaps.len() < MAX_GAPS_LISTED {
                    gaps.push(Gap {
                        start_s: t[k],
                        length_s: *dt,
                    });
                }
            }
        }
    }
    Some(IntervalStats {
        count: t.len(),
        rate_hz: if med > 0.0 { 1.0 / med } else { f64::INFINITY },
        median_interval_s: med,
        jitter_s: jitter,
        non_increasing: d.iter().filter(|x| **x <= 0.0).count(),
        gap_count,
        gaps,
        span_s: t[t.len() - 1] - t[0],
    })
}

/// The time offset found between two signals.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Offset {
    /// `b(t) ≈ a(t − lag_s)`: b's stamps are late by this much against a's (s).
    pub lag_s: f64,
    /// Normalised correlation at the peak (−1 … 1).
    pub correlation: f64,
    /// The grid step of the correlation (s) and the lags searched (± s).
    pub step_s: f64,
    pub max_lag_s: f64,
    /// Grid points that entered the peak's correlation.
    pub samples: usize,
}

/// The lag τ with `b(t) ≈ a(t − τ)` in `[-max_lag, max_lag]`: both signals linearly
/// interpolated onto a grid of `step` over their common span (never across a gap of more
/// than 3 of the signal's median intervals), the Pearson correlation at each whole-step lag,
/// the peak refined by the parabola through it and its two neighbours
/// ([`time_offset_fit`]: a least-squares parabola over more of them). `None` when the
/// signals do not overlap by more than 2 × `max_lag`, when either is constant there, or when
/// the peak lies at the edge of the searched lags (the true lag is outside).
pub fn time_offset(a: &Series, b: &Series, max_lag: f64, step: f64) -> Option<Offset> {
    time_offset_fit(a, b, max_lag, step, 1)
}

/// The vertex `x` of the least-squares parabola through `pts` (x, y); `None` when it opens
/// upwards or the points do not fix it.
pub fn parabola_vertex(pts: &[(f64, f64)]) -> Option<f64> {
    if pts.len() < 3 {
        return None;
    }
    // normal equations of y = a x² + b x + c
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut r = nalgebra::Vector3::<f64>::zeros();
    for &(x, y) in pts {
        let v = nalgebra::Vector3::new(x * x, x, 1.0);
        m += v * v.transpose();
        r += v * y;
    }
    let p = m.lu().solve(&r)?;
    (p[0] < 0.0).then(|| -p[1] / (2.0 * p[0]))
}

/// [`time_offset`] with the peak refined by a parabola fitted to `fit` lags either side.
pub fn time_offset_fit(
    a: &Series,
    b: &Series,
    max_lag: f64,
    step: f64,
    fit: usize,
) -> Option<Offset> {
    if !(step > 0.0 && max_lag >= step) || a.len() < 3 || b.len() < 3 {
        return None;
    }
    let gap_a = 3.0 * a.median_dt()?.max(1e-9);
    let gap_b = 3.0 * b.median_dt()?.max(1e-9);
    let t0 = a.t[0].max(b.t[0]) + max_lag;
    let t1 = a.t[a.len() - 1].min(b.t[b.len() - 1]) - max_lag;
    if t1 - t0 <= 2.0 * max_lag {
        return None;
    }
    let j_max = (max_lag / step).floor() as i64;
    let n = ((t1 - t0) / step).floor() as usize + 1;
    // a on the extended grid t0 − j_max·step + i·step, b on t0 + k·step
    let na = n + 2 * j_max as usize;
    let ga: Vec<Option<f64>> = (0..na)
        .map(|i| a.at(t0 + (i as f64 - j_max as f64) * step, gap_a))
        .collect();
    let gb: Vec<Option<f64>> = (0..n).map(|k| b.at(t0 + k as f64 * step, gap_b)).collect();
    let corr_at = |j: i64| -> Option<(f64, usize)> {
        // a(t − τ) with τ = j·step: index k + j_max − j
        let (mut sa, mut sb, mut saa, mut sbb, mut sab, mut m) = (0.0, 0.0, 0.0, 0.0, 0.0, 0usize);
        for (k, bv) in gb.iter().enumerate() {
            let (Some(bv), Some(av)) = (bv, ga[(k as i64 + j_max - j) as usize]) else {
                continue;
            };
            sa += av;
            sb += bv;
            saa += av * av;
            sbb += bv * bv;
            sab += av * bv;
            m += 1;
        }
        if m < 3 {
            return None;
        }
        let mf = m as f64;
        let va = saa - sa * sa / mf;
        let vb = sbb - sb * sb / mf;
        if va <= 1e-300 || vb <= 1e-300 {
            return None;
        }
        Some(((sab - sa * sb / mf) / (va * vb).sqrt(), m))
    };
    let corrs: Vec<Option<(f64, usize)>> = (-j_max..=j_max).map(corr_at).collect();
    let (best, (c0, m)) = corrs
        .iter()
        .enumerate()
        .filter_map(|(i, c)| c.map(|c| (i, c)))
        .max_by(|x, y| x.1.0.total_cmp(&y.1.0))?;
    if best == 0 || best + 1 == corrs.len() {
        return None;
    }
    // the vertex of the least-squares parabola through the peak and `fit` lags either side
    // (3 points: the classic sub-sample interpolation; more: a rough peak averaged)
    let k = fit.max(1).min(best).min(corrs.len() - 1 - best);
    let pts: Vec<(f64, f64)> = (best - k..=best + k)
        .filter_map(|i| corrs[i].map(|c| (i as f64 - best as f64, c.0)))
        .collect();
    let delta = parabola_vertex(&pts).map_or(0.0, |d| d.clamp(-(k as f64), k as f64));
    let j = best as f64 - j_max as f64 + delta;
    Some(Offset {
        lag_s: j * step,
        correlation: c0,
        step_s: step,
        max_lag_s: j_max as f64 * step,
        samples: m,
    })
}

/// The central difference `(v[k+1] − v[k−1])/(t[k+1] − t[k−1])` at the inner samples (no
/// phase shift).
pub fn derivative(s: &Series) -> Series {
    let mut out = Series::default();
    for k in 1..s.len().saturating_sub(1) {
        let dt = s.t[k + 1] - s.t[k - 1];
        if dt > 0.0 {
            out.t.push(s.t[k]);
            out.v.push((s.v[k + 1] - s.v[k - 1]) / dt);
        }
    }
    out
}

/// The least-squares gain `k` of `b(t + lag) ≈ k·a(t)` over the samples of `a` with
/// `|a| > min_abs` (`b` interpolated, never across a gap of more than `max_gap`); `None`
/// with fewer than 10 such samples.
pub fn gain(a: &Series, b: &Series, lag: f64, min_abs: f64, max_gap: f64) -> Option<f64> {
    let (mut ab, mut aa, mut n) = (0.0, 0.0, 0);
    for (t, av) in a.t.iter().zip(&a.v) {
        if av.abs() <= min_abs {
            continue;
        }
        if let Some(bv) = b.at(t + lag, max_gap) {
            ab += av * bv;
            aa += av * av;
            n += 1;
        }
    }
    (n >= 10 && aa > 0.0).then(|| ab / aa)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interval_stats_of_a_known_stamp_list() {
        // 10 Hz with one 1.0 s hole and one interval of 0.12 s: median 0.1 s, one gap.
        let mut t: Vec<f64> = (0..20).map(|k| k as f64 * 0.1).collect();
        t.push(2.9); // 1.0 s after 1.9
        t.push(3.02);
        let s = interval_stats(&t).unwrap();
        assert_eq!(s.count, 22);
        assert!((s.median_interval_s - 0.1).abs() < 1e-12);
        assert!((s.rate_hz - 10.0).abs() < 1e-9);
        assert_eq!(s.gap_count, 1);
        assert!((s.gaps[0].start_s - 1.9).abs() < 1e-12);
        assert!((s.gaps[0].length_s - 1.0).abs() < 1e-12);
        // jitter: std of 19 × 0.1, 1.0, 0.12 (sample std, by hand)
        let d: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        let m = d.iter().sum::<f64>() / 21.0;
        let sd = (d.iter().map(|x| (x - m).powi(2)).sum::<f64>() / 20.0).sqrt();
        assert!((s.jitter_s - sd).abs() < 1e-12);
        assert_eq!(s.non_increasing, 0);
    }

    #[test]
    fn interpolation_refuses_gaps() {
        let s = Series::new(vec![0.0, 1.0, 5.0], vec![0.0, 2.0, 10.0]);
        assert_eq!(s.at(0.25, 2.0), Some(0.5));
        assert_eq!(s.at(3.0, 2.0), None);
        assert_eq!(s.at(3.0, 5.0), Some(6.0));
        assert_eq!(s.at(-0.1, 2.0), None);
    }

    /// A sum of two sines sampled at 50 Hz (a) and 100 Hz (b), b delayed by 47 ms: the lag
    /// found is 47 ms within a millisecond (grid step 5 ms, parabolic refinement).
    #[test]
    fn offset_of_a_delayed_signal_is_found_below_the_grid_step() {
        let f = |t: f64| (0.7 * t).sin() + 0.5 * (2.3 * t + 0.4).sin();
        let ta: Vec<f64> = (0..3000).map(|k| k as f64 * 0.02).collect();
        let a = Series::new(ta.clone(), ta.iter().map(|&t| f(t)).collect());
        let tb: Vec<f64> = (0..6000).map(|k| k as f64 * 0.01).collect();
        let b = Series::new(
            tb.clone(),
            tb.iter().map(|&t| 3.0 * f(t - 0.047) + 1.0).collect(),
        );
        let o = time_offset(&a, &b, 0.5, 0.005).unwrap();
        assert!((o.lag_s - 0.047).abs() < 1e-3, "{o:?}");
        assert!(o.correlation > 0.999);
        // and the other way round
        let o = time_offset(&b, &a, 0.5, 0.005).unwrap();
        assert!((o.lag_s + 0.047).abs() < 1e-3, "{o:?}");
    }

    #[test]
    fn gain_of_a_scaled_delayed_copy() {
        let t: Vec<f64> = (0..500).map(|k| k as f64 * 0.1).collect();
        let a = Series::new(t.clone(), t.iter().map(|t| (0.3 * t).sin()).collect());
        let b = Series::new(
            t.clone(),
            t.iter().map(|t| 1.4 * (0.3 * (t - 0.2)).sin()).collect(),
        );
        let k = gain(&a, &b, 0.2, 0.05, 1.0).unwrap();
        assert!((k - 1.4).abs() < 1e-3, "{k}");
    }

    #[test]
    fn offset_outside_the_searched_lags_is_not_reported() {
        let f = |t: f64| (1.3 * t).sin() + (0.31 * t).cos();
        let t: Vec<f64> = (0..2000).map(|k| k as f64 * 0.05).collect();
        let a = Series::new(t.clone(), t.iter().map(|&t| f(t)).collect());
        let b = Series::new(t.clone(), t.iter().map(|&t| f(t - 0.8)).collect());
        assert!(time_offset(&a, &b, 0.3, 0.05).is_none());
        let c = Series::new(t.clone(), vec![1.0; t.len()]);
        assert!(time_offset(&a, &c, 0.3, 0.05).is_none());
    }
}
