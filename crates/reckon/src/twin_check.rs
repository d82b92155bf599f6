//! `reckon twin --check`'s comparison: the same GNSS-outage experiment on the real drive and on
//! N seeds of its twin, and per (filter, sensor set, drift time) the real drive's mean drift
//! over its outages against the twin seeds' means: their mean and 10–90 % band (numpy's linear
//! percentiles) and whether the real mean lies inside. Seed `k` of the twin simulates with
//! `splitmix64(base + k)` ([`crate::study::run_seed`]), so the rows do not depend on threads.

use crate::fusion::FilterName;
use crate::study::{StudyResult, run_seed};
use crate::study_recording::{RecordingSpec, run_records};
use anyhow::{Context, Result};
use rayon::prelude::*;
use reckon_eval::percentile;

/// One row of the check.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CheckRow {
    /// The filter.
    pub filter: String,
    /// The sensor set.
    pub sensors: String,
    /// The drift time, s into each outage.
    pub drift_s: f64,
    /// The real drive's mean drift over its outages, m.
    pub real_mean: Option<f64>,
    /// The mean of the twin seeds' mean drifts, m.
    pub twin_mean: Option<f64>,
    /// The 10th percentile of the twin seeds' mean drifts, m.
    pub twin_p10: Option<f64>,
    /// The 90th percentile of the twin seeds' mean drifts, m.
    pub twin_p90: Option<f64>,
    /// Whether the real mean lies inside the twin's 10–90 % band.
    pub inside: Option<bool>,
    /// Twin mean / real mean.
    pub ratio: Option<f64>,
    /// Outages with a value on the drive.
    pub real_outages: usize,
    /// Twin seeds with a value.
    pub twin_seeds: usize,
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// The experiment on `seeds` simulated drives of `scenario` (in parallel), each against its
/// own truth; `spec` gives the study of one drive, `label` names the twin in errors.
pub fn twin_runs(
    scenario: &reckon_sim::Scenario,
    seeds: usize,
    base_seed: u64,
    spec: &(dyn Fn() -> RecordingSpec + Sync),
    label: &str,
) -> Result<Vec<StudyResult>> {
    (0..seeds)
        .into_par_iter()
        .map(|k| {
            let sim = reckon_sim::simulate(scenario, run_seed(base_seed, k));
            run_records(&sim.records, &format!("twin seed {k}"), spec(), None)
                .with_context(|| format!("twin {label} seed {k}"))
        })
        .collect()
}

/// The rows: per sensor set, filter and drift time (the `i`-th of the studies' drift times).
pub fn compare(
    real: &StudyResult,
    twins: &[StudyResult],
    sensors: &[String],
    filters: &[FilterName],
    drift_times_s: &[f64],
) -> Vec<CheckRow> {
    let mut rows = Vec::new();
    for s in sensors {
        for &f in filters {
            for (i, &dt) in drift_times_s.iter().enumerate() {
                let of = |r: &StudyResult| -> Vec<f64> {
                    r.runs
                        .iter()
                        .filter(|x| &x.sensors == s && x.filter == f)
                        .filter_map(|x| x.drift_m[i])
                        .collect()
                };
                let rv = of(real);
                let seed_means: Vec<f64> = twins.iter().filter_map(|r| mean(&of(r))).collect();
                let real_mean = mean(&rv);
                let (p10, p90) = (percentile(&seed_means, 10.0), percentile(&seed_means, 90.0));
                let twin_mean = mean(&seed_means);
                rows.push(CheckRow {
                    filter: f.to_string(),
                    sensors: s.clone(),
                    drift_s: dt,
                    real_mean,
                    twin_mean,
                    twin_p10: p10,
                    twin_p90: p90,
                    inside: match (real_mean, p10, p90) {
                        (Some(m), Some(a), Some(b)) => Some(m >= a && m <= b),
                        _ => None,
                    },
                    ratio: match (real_mean, twin_mean) {
                        (Some(r), Some(t)) if r > 0.0 => Some(t / r),
                        _ => None,
                    },
                    real_outages: rv.len(),
                    twin_seeds: seed_means.len(),
                });
            }
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::{RunResult, StudySpec};

    fn result(drifts: &[f64]) -> StudyResult {
        StudyResult {
            spec: StudySpec {
                scenario: reckon_sim::Scenario::builtin("straight").expect("built-in"),
                seeds: drifts.len(),
                base_seed: 0,
                filters: vec![FilterName::Ekf],
                sensors: vec!["wheel+gyro+gnss".into()],
                drift_times_s: vec![30.0],
                config: None,
            },
            rows: Vec::new(),
            runs: drifts
                .iter()
                .enumerate()
                .map(|(k, d)| RunResult {
                    seed_index: k,
                    sensors: "wheel+gyro+gnss".into(),
                    filter: FilterName::Ekf,
                    drift_m: vec![Some(*d)],
                    anees: None,
                    coverage: None,
                    filter_wall_s: 0.0,
                })
                .collect(),
            showcase: None,
            outages: Vec::new(),
            wall_s: 0.0,
        }
    }

    #[test]
    fn issue32_the_real_mean_is_compared_with_the_twin_seeds_band() {
        // the drive's outages drift 1 and 3 m: mean 2; five twin seeds with means 1…5 m:
        // mean 3, numpy's 10th percentile 1 + 0.4·1 = 1.4 and 90th 4 + 0.6·1 = 4.6
        let real = result(&[1.0, 3.0]);
        let twins: Vec<StudyResult> = (1..=5).map(|m| result(&[m as f64])).collect();
        let rows = compare(
            &real,
            &twins,
            &["wheel+gyro+gnss".to_string()],
            &[FilterName::Ekf],
            &[30.0],
        );
        assert_eq!(rows.len(), 1);
        let r = &rows[0];
        assert_eq!((r.real_mean, r.twin_mean), (Some(2.0), Some(3.0)));
        assert!((r.twin_p10.unwrap() - 1.4).abs() < 1e-12, "{r:?}");
        assert!((r.twin_p90.unwrap() - 4.6).abs() < 1e-12, "{r:?}");
        assert_eq!(r.inside, Some(true));
        assert_eq!(r.ratio, Some(1.5));
        assert_eq!((r.real_outages, r.twin_seeds), (2, 5));
        // a real mean outside the band
        let far = compare(
            &result(&[9.0]),
            &twins,
            &["wheel+gyro+gnss".to_string()],
            &[FilterName::Ekf],
            &[30.0],
        );
        assert_eq!(far[0].inside, Some(false));
    }
}
