//! Statistics over seeds, the racing stopping rule and the per-configuration outcome.
//!
//! Statistics: the mean, and the 95th percentile with numpy's linear interpolation (as
//! `reckon study`); a missing or non-finite run value makes the statistic missing (and a
//! requirement on it unmet). Confidence intervals: 95 % percentile bootstrap (1000
//! resamples of the seeds, with replacement) from a generator seeded by the base seed and
//! the configuration's id, so they do not depend on sharding or threads.
//!
//! Stopping rule (exact, not statistical): a configuration stops as soon as its seeds so far
//! prove that the statistic over all `N` seeds must exceed the bound, whatever the seeds
//! still to come:
//! - p95: with `h = 0.95·(N − 1)` the p95 lies between order statistics `⌊h⌋` and `⌈h⌉`
//!   (0-based), so once `N − ⌊h⌋` values exceed the bound both do, and so does the p95
//!   (N = 20: two runs over the bound);
//! - mean: run values are ≥ 0, so once their sum exceeds `N·X` the mean must exceed `X`.
//!
//! Because a stopped configuration could never have met the requirement, racing finds
//! exactly the configuration an exhaustive evaluation finds.

use super::requirement::{Metric, Requirement, Statistic};
use crate::study::splitmix64;
use reckon_eval::percentile;
use serde::{Deserialize, Serialize};

/// Bootstrap resamples.
pub const BOOTSTRAP_RESAMPLES: usize = 1000;

/// The mean of the values; `None` when there are none or one is missing.
pub fn mean(v: &[Option<f64>]) -> Option<f64> {
    let x: Option<Vec<f64>> = v.iter().copied().collect();
    let x = x?;
    (!x.is_empty()).then(|| x.iter().sum::<f64>() / x.len() as f64)
}

/// The 95th percentile of the values (numpy's linear interpolation); `None` when there are
/// none or one is missing.
pub fn p95(v: &[Option<f64>]) -> Option<f64> {
    let x: Option<Vec<f64>> = v.iter().copied().collect();
    percentile(&x?, 95.0)
}

/// The statistic `s` ([`mean`] or [`p95`]) of the values.
pub fn statistic(s: Statistic, v: &[Option<f64>]) -> Option<f64> {
    match s {
        Statistic::Mean => mean(v),
        Statistic::P95 => p95(v),
    }
}

/// Can the statistic over `n_total` seeds still meet the requirement, given `seen`?
pub fn cannot_meet(r: &Requirement, seen: &[Option<f64>], n_total: usize) -> bool {
    if seen.iter().any(Option::is_none) {
        return true;
    }
    let values = seen.iter().flatten();
    match r.statistic {
        Statistic::P95 => {
            let h = (n_total.saturating_sub(1)) as f64 * 95.0 / 100.0;
            let need = n_total - h.floor() as usize;
            values.filter(|v| **v > r.bound).count() >= need
        }
        Statistic::Mean => values.sum::<f64>() > n_total as f64 * r.bound,
    }
}

/// 95 % percentile-bootstrap interval of a statistic.
pub fn bootstrap_ci(s: Statistic, v: &[Option<f64>], seed: u64) -> Option<[f64; 2]> {
    if v.is_empty() || v.iter().any(Option::is_none) {
        return None;
    }
    let mut state = seed;
    let mut stats = Vec::with_capacity(BOOTSTRAP_RESAMPLES);
    let mut sample = vec![None; v.len()];
    for _ in 0..BOOTSTRAP_RESAMPLES {
        for x in sample.iter_mut() {
            state = splitmix64(state);
            *x = v[(state % v.len() as u64) as usize];
        }
        stats.push(statistic(s, &sample)?);
    }
    Some([percentile(&stats, 2.5)?, percentile(&stats, 97.5)?])
}

/// Mean and p95 of one metric over a configuration's seeds, with bootstrap intervals.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricSummary {
    /// The mean over the seeds run, in the metric's unit (m or %); `None` when a run is
    /// missing the value.
    pub mean: Option<f64>,
    /// The 95th percentile over the seeds run, in the metric's unit.
    pub p95: Option<f64>,
    /// The 95 % bootstrap interval `[low, high]` of the mean.
    pub mean_ci95: Option<[f64; 2]>,
    /// The 95 % bootstrap interval `[low, high]` of the p95.
    pub p95_ci95: Option<[f64; 2]>,
}

impl MetricSummary {
    /// The summary of one metric's per-seed values; `seed` seeds the bootstrap.
    pub fn of(values: &[Option<f64>], seed: u64) -> MetricSummary {
        MetricSummary {
            mean: mean(values),
            p95: p95(values),
            mean_ci95: bootstrap_ci(Statistic::Mean, values, seed),
            p95_ci95: bootstrap_ci(Statistic::P95, values, splitmix64(seed ^ 0x5EED)),
        }
    }

    /// The statistic `s` (mean or p95).
    pub fn get(&self, s: Statistic) -> Option<f64> {
        match s {
            Statistic::Mean => self.mean,
            Statistic::P95 => self.p95,
        }
    }

    /// The 95 % bootstrap interval of the statistic `s`.
    pub fn ci(&self, s: Statistic) -> Option<[f64; 2]> {
        match s {
            Statistic::Mean => self.mean_ci95,
            Statistic::P95 => self.p95_ci95,
        }
    }
}

/// The longest outage (grid time) up to which every drift requirement's statistic stays
/// within its bound; `None` without drift requirements.
pub fn max_outage(
    requirements: &[Requirement],
    grid: &[f64],
    runs: &[Vec<Option<f64>>],
) -> Option<f64> {
    let drift: Vec<&Requirement> = requirements
        .iter()
        .filter(|r| matches!(r.metric, Metric::DriftAt { .. }))
        .collect();
    if drift.is_empty() {
        return None;
    }
    let mut best = 0.0;
    for (i, &t) in grid.iter().enumerate() {
        let column: Vec<Option<f64>> = runs.iter().map(|r| r.get(i).copied().flatten()).collect();
        if !drift
            .iter()
            .all(|r| r.holds(statistic(r.statistic, &column)))
        {
            break;
        }
        best = t;
    }
    Some(best)
}

/// The seed of a configuration's bootstrap for one metric.
pub fn bootstrap_seed(base_seed: u64, config_id: usize, metric_index: usize) -> u64 {
    splitmix64(
        base_seed
            ^ splitmix64(config_id as u64)
            ^ (metric_index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn req(s: &str) -> Requirement {
        Requirement::parse(s).expect("valid")
    }

    fn some(v: &[f64]) -> Vec<Option<f64>> {
        v.iter().copied().map(Some).collect()
    }

    #[test]
    fn p95_rule_stops_at_the_second_exceedance_of_twenty() {
        let r = req("p95 drift at 30 s <= 1 m");
        assert!(!cannot_meet(&r, &some(&[5.0, 0.1, 0.2]), 20));
        assert!(cannot_meet(&r, &some(&[5.0, 0.1, 2.0]), 20));
        // 21 seeds: h = 19, ⌊h⌋ = 19, still two; 22 seeds: h = 19.95 → three needed
        assert!(cannot_meet(&r, &some(&[5.0, 2.0]), 21));
        assert!(!cannot_meet(&r, &some(&[5.0, 2.0]), 22));
        assert!(cannot_meet(&r, &some(&[5.0, 2.0, 3.0]), 22));
        // a missing value fails at once
        assert!(cannot_meet(&r, &[Some(0.1), None], 20));
    }

    #[test]
    fn the_rule_is_sound_whatever_follows() {
        // Once stopped, even perfect (zero) later runs leave the full statistic over the bound.
        let r = req("p95 drift at 30 s <= 1 m");
        for n in 2..60 {
            let h = (n - 1) as f64 * 0.95;
            let need = n - h.floor() as usize;
            let mut v = vec![Some(1.0 + 1e-9); need];
            v.resize(n, Some(0.0));
            assert!(cannot_meet(&r, &v[..need], n));
            assert!(!r.holds(p95(&v)), "n = {n}");
            // one exceedance fewer can still meet
            let mut w = vec![Some(1.0 + 1e-9); need - 1];
            w.resize(n, Some(0.0));
            assert!(!cannot_meet(&r, &w[..need - 1], n));
            assert!(r.holds(p95(&w)), "n = {n}");
        }
        let m = req("mean drift at 30 s <= 1 m");
        // sum 20.5 > 20·1: the mean over 20 is at least 1.025
        assert!(cannot_meet(&m, &some(&[10.0, 10.5]), 20));
        assert!(!cannot_meet(&m, &some(&[10.0, 10.0]), 20));
    }

    #[test]
    fn bootstrap_brackets_and_is_deterministic() {
        let v = some(&(1..=20).map(f64::from).collect::<Vec<_>>());
        let ci = bootstrap_ci(Statistic::Mean, &v, 42).expect("values");
        // the mean 10.5 has standard error 5.77/√20 = 1.29: the interval is about ±2.5
        assert!(ci[0] < 10.5 && ci[1] > 10.5);
        assert!(ci[0] > 7.0 && ci[1] < 14.0, "{ci:?}");
        assert_eq!(bootstrap_ci(Statistic::Mean, &v, 42), Some(ci));
        let p = bootstrap_ci(Statistic::P95, &v, 43).expect("values");
        assert!(p[0] <= 19.05 && p[1] <= 20.0 && p[1] >= 19.05, "{p:?}");
        assert_eq!(bootstrap_ci(Statistic::P95, &[Some(1.0), None], 1), None);
    }

    #[test]
    fn max_outage_is_the_last_grid_time_before_the_first_violation() {
        let r = vec![req("p95 drift at 30 s <= 1 m")];
        let grid = [1.0, 2.0, 3.0, 4.0];
        // drift grows 0.4 m/s in both runs; p95 at 3 s = 1.2 > 1; at 4 s it would
        // come back down but the outage has already been lost
        let runs = vec![some(&[0.4, 0.8, 1.2, 0.1]), some(&[0.4, 0.8, 1.2, 0.1])];
        assert_eq!(max_outage(&r, &grid, &runs), Some(2.0));
        assert_eq!(max_outage(&[req("final error <= 1 %")], &grid, &runs), None);
        assert_eq!(
            max_outage(&r, &grid, &[some(&[2.0, 0.0, 0.0, 0.0])]),
            Some(0.0)
        );
    }
}
