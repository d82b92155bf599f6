//! What one run (one seed, one configuration) measures: the value of each requirement's
//! metric and the drift on a one-second grid for the longest-outage answer.
//!
//! As in `reckon study`: the estimate is associated with the truth (evo's default
//! association), drift at t is the horizontal error of the first pair at or after
//! `start + t`, and dead reckoning starts at the recording's start, or for `+gnss` sets at
//! the start of the scenario's first GNSS outage. Final error (%) is the horizontal error at
//! the end of dead reckoning (the last pair, or the last pair inside the outage) over the
//! distance the truth drove since the start, × 100.

use super::requirement::Metric;
use reckon_eval::associate::AssociationOptions;
use reckon_eval::drift::drift_matched;
use reckon_eval::{DriftSample, Trajectory, associated};
use reckon_sim::Scenario;

/// When dead reckoning runs for a set: (start, end), seconds from the recording's start
/// (`end`: `None` = the end of the recording).
pub fn dead_reckoning_window(scenario: &Scenario, gnss: bool) -> (f64, Option<f64>) {
    match scenario.gnss_outages().first() {
        Some(&(start, end)) if gnss => (start, Some(end)),
        _ => (0.0, None),
    }
}

/// How long dead reckoning lasts, s (the outage, or the scenario's duration).
pub fn horizon_s(scenario: &Scenario, gnss: bool) -> f64 {
    match dead_reckoning_window(scenario, gnss) {
        (start, Some(end)) => end - start,
        (start, None) => scenario.duration_s() - start,
    }
}

/// The outage grid: 1, 2, … ⌊horizon⌋ seconds.
pub fn outage_grid(horizon_s: f64) -> Vec<f64> {
    (1..=(horizon_s.floor().max(0.0) as usize))
        .map(|t| t as f64)
        .collect()
}

/// One run's measurements; `None` where a value is missing or not finite.
#[derive(Debug, Clone, PartialEq)]
pub struct RunValues {
    /// One per metric.
    pub metrics: Vec<Option<f64>>,
    /// Drift at each grid time.
    pub grid: Vec<Option<f64>>,
}

fn finite(v: Option<f64>) -> Option<f64> {
    v.filter(|x| x.is_finite())
}

fn final_error_percent(
    e: &Trajectory,
    t: &Trajectory,
    start: f64,
    end: Option<f64>,
) -> Option<f64> {
    let s = &t.stamps;
    let n = s.len().min(e.len());
    let i0 = s[..n].partition_point(|&x| x < start);
    let i1 = match end {
        Some(end) => s[..n].partition_point(|&x| x <= end).checked_sub(1)?,
        None => n.checked_sub(1)?,
    };
    if i1 <= i0 {
        return None;
    }
    let distance: f64 = (i0..i1)
        .map(|k| {
            let d = t.position(k + 1) - t.position(k);
            d.x.hypot(d.y)
        })
        .sum();
    if distance < 1e-6 {
        return None;
    }
    let d = e.position(i1) - t.position(i1);
    Some(100.0 * d.x.hypot(d.y) / distance)
}

/// Measures one estimate against the truth.
pub fn measure(
    estimate: &Trajectory,
    truth: &Trajectory,
    window: (f64, Option<f64>),
    metrics: &[Metric],
    grid: &[f64],
) -> RunValues {
    let (e, t) = associated(estimate, truth, &AssociationOptions::default());
    let t0 = truth.stamps.first().copied().unwrap_or(0.0);
    let start = t0 + window.0;
    let end = window.1.map(|x| t0 + x);
    let times: Vec<f64> = metrics
        .iter()
        .filter_map(|m| match m {
            Metric::DriftAt { t_s } => Some(*t_s),
            Metric::FinalErrorPercent => None,
        })
        .collect();
    let drift = drift_matched(&e, &t, start, &times, DriftSample::AtOrAfter);
    let mut next_drift = drift.into_iter();
    let values = metrics
        .iter()
        .map(|m| match m {
            Metric::DriftAt { .. } => finite(next_drift.next().flatten()),
            Metric::FinalErrorPercent => finite(final_error_percent(&e, &t, start, end)),
        })
        .collect();
    let grid = drift_matched(&e, &t, start, grid, DriftSample::AtOrAfter)
        .into_iter()
        .map(finite)
        .collect();
    RunValues {
        metrics: values,
        grid,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    fn line(offset_y: impl Fn(f64) -> f64) -> Trajectory {
        let stamps: Vec<f64> = (0..=100).map(|k| k as f64).collect();
        let poses = stamps
            .iter()
            .map(|&t| {
                Isometry3::from_parts(
                    Translation3::new(2.0 * t, offset_y(t), 0.0),
                    UnitQuaternion::identity(),
                )
            })
            .collect();
        Trajectory::new(stamps, poses).expect("valid")
    }

    #[test]
    fn drift_and_final_error_by_hand() {
        // truth drives 2 m/s along x; the estimate is off sideways by 0.01·t m
        let truth = line(|_| 0.0);
        let est = line(|t| 0.01 * t);
        let metrics = [Metric::DriftAt { t_s: 30.0 }, Metric::FinalErrorPercent];
        let v = measure(&est, &truth, (10.0, None), &metrics, &[1.0, 5.0, 95.0]);
        // drift 30 s after a start at 10 s is the error of the pair at 40 s: 0.01·40 = 0.4 m
        assert!((v.metrics[0].unwrap() - 0.4).abs() < 1e-12);
        // final error at 100 s: 1 m over 180 m driven since 10 s = 0.5556 %
        assert!((v.metrics[1].unwrap() - 100.0 / 180.0).abs() < 1e-9);
        assert!((v.grid[0].unwrap() - 0.11).abs() < 1e-12);
        assert!((v.grid[1].unwrap() - 0.15).abs() < 1e-12);
        // 10 + 95 = 105 s is past the end
        assert_eq!(v.grid[2], None);
        // inside an outage ending at 50 s: 0.5 m over 80 m
        let w = measure(&est, &truth, (10.0, Some(50.0)), &metrics, &[]);
        assert!((w.metrics[1].unwrap() - 0.5 / 80.0 * 100.0).abs() < 1e-9);
    }

    #[test]
    fn windows_and_grids() {
        let quay = Scenario::builtin("quay-outage").expect("built-in");
        assert_eq!(dead_reckoning_window(&quay, true), (40.0, Some(100.0)));
        assert_eq!(horizon_s(&quay, true), 60.0);
        assert_eq!(dead_reckoning_window(&quay, false), (0.0, None));
        let route = Scenario::builtin("thesis-route").expect("built-in");
        assert_eq!(horizon_s(&route, false), 120.0);
        assert_eq!(outage_grid(3.7), vec![1.0, 2.0, 3.0]);
    }
}
