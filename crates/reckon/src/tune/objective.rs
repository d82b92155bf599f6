//! What a tuning run minimises, per simulated run against its ground truth.
//!
//! - `nll` (default): the mean negative log-likelihood of the true horizontal position under
//!   the filter's Gaussian `N(p̂, P_xy)`, sampled every `sample_s` seconds from the start of
//!   dead reckoning:
//!   `NLL = ½ (eᵀ P⁻¹ e + ln det P) + ln 2π`, `e = p_true − p̂` (2-dof).
//!   A proper score: for a fixed error it is smallest when `P` matches the error's spread
//!   (`∂/∂P = 0` at `P = e eᵀ`), so it rewards accuracy and honest covariance together.
//! - `drift`: the mean horizontal error at the drift times.
//! - `ape`: the RMS of the horizontal error over the run.
//!
//! A run that produced no usable sample (no estimate, a covariance that is not positive
//! definite at a sample) scores [`FAILED`], so the optimiser leaves such settings.

use nalgebra::{Matrix2, Vector2};
use reckon_eval::associate::AssociationOptions;
use reckon_eval::drift::drift_matched;
use reckon_eval::{DriftSample, NeesState, Trajectory, anees, associated};

/// Cost of a failed run.
pub const FAILED: f64 = 1e9;

/// The objective.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    /// Mean negative log-likelihood of the true horizontal position (nats).
    Nll,
    /// Mean horizontal error at the drift times (m).
    Drift,
    /// RMS horizontal error from the start of dead reckoning (m).
    Ape,
}

impl Objective {
    /// Parses `nll`, `drift` or `ape` (the `--objective` value).
    pub fn parse(s: &str) -> anyhow::Result<Objective> {
        match s {
            "nll" => Ok(Objective::Nll),
            "drift" => Ok(Objective::Drift),
            "ape" => Ok(Objective::Ape),
            other => anyhow::bail!("--objective '{other}': expected nll, drift or ape"),
        }
    }

    /// The objective's name: `nll`, `drift` or `ape`.
    pub fn name(self) -> &'static str {
        match self {
            Objective::Nll => "nll",
            Objective::Drift => "drift",
            Objective::Ape => "ape",
        }
    }
}

/// The metrics of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunScore {
    /// Mean NLL of the samples (nats), `None` when no sample had a positive-definite `P`.
    pub nll: Option<f64>,
    /// Drift at each drift time.
    pub drift_m: Vec<Option<f64>>,
    /// ANEES over every matched pair (2-dof position), as `reckon study`.
    pub anees: Option<f64>,
    /// RMS horizontal error over the matched pairs from the start of dead reckoning.
    pub ape_rmse_m: Option<f64>,
}

impl RunScore {
    /// The run's cost under `objective` (lower is better).
    pub fn cost(&self, objective: Objective) -> f64 {
        let v = match objective {
            Objective::Nll => self.nll,
            Objective::Drift => {
                let d: Option<Vec<f64>> = self.drift_m.iter().copied().collect();
                d.filter(|d| !d.is_empty())
                    .map(|d| d.iter().sum::<f64>() / d.len() as f64)
            }
            Objective::Ape => self.ape_rmse_m,
        };
        v.filter(|v| v.is_finite()).unwrap_or(FAILED)
    }
}

/// NLL of a 2-D error under covariance `p` (nats); `None` when `p` is not positive definite.
pub fn gaussian_nll_2d(e: &Vector2<f64>, p: &Matrix2<f64>) -> Option<f64> {
    let sym = (p + p.transpose()) * 0.5;
    let chol = sym.cholesky()?;
    let l = chol.l();
    let ln_det = 2.0 * (l[(0, 0)].ln() + l[(1, 1)].ln());
    let v = l.solve_lower_triangular(e)?;
    let q = v.norm_squared();
    let nll = 0.5 * (q + ln_det) + (2.0 * std::f64::consts::PI).ln();
    nll.is_finite().then_some(nll)
}

/// Scores one run: `est` (with pose covariance) against `truth`, dead reckoning from
/// `start_s`, NLL samples every `sample_s` seconds.
pub fn score_run(
    est: &Trajectory,
    truth: &Trajectory,
    start_s: f64,
    drift_times_s: &[f64],
    sample_s: f64,
) -> RunScore {
    let (e, t) = associated(est, truth, &AssociationOptions::default());
    let drift_m = drift_matched(&e, &t, start_s, drift_times_s, DriftSample::AtOrAfter);
    let anees = anees(&e, &t, NeesState::Xy);
    let mut nll_sum = 0.0;
    let mut nll_n = 0usize;
    let mut failed = false;
    let mut sq_sum = 0.0;
    let mut sq_n = 0usize;
    let mut next = start_s;
    for k in 0..e.len().min(t.len()) {
        let stamp = t.stamps[k];
        if stamp < start_s {
            continue;
        }
        let d = t.position(k) - e.position(k);
        let err = Vector2::new(d.x, d.y);
        sq_sum += err.norm_squared();
        sq_n += 1;
        if stamp + 1e-9 < next {
            continue;
        }
        next = stamp + sample_s;
        let cov = e.pose_covariance.as_ref().and_then(|c| c.get(k));
        match cov.and_then(|c| gaussian_nll_2d(&err, &c.xy())) {
            Some(v) => {
                nll_sum += v;
                nll_n += 1;
            }
            None => failed = true,
        }
    }
    RunScore {
        nll: (!failed && nll_n > 0).then(|| nll_sum / nll_n as f64),
        drift_m,
        anees,
        ape_rmse_m: (sq_n > 0).then(|| (sq_sum / sq_n as f64).sqrt()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion};

    #[test]
    fn nll_matches_the_closed_form() {
        // e = (1, 0), P = diag(4, 1): q = 1/4, ln det = ln 4, NLL = ½(0.25 + ln 4) + ln 2π.
        let v = gaussian_nll_2d(&Vector2::new(1.0, 0.0), &Matrix2::new(4.0, 0.0, 0.0, 1.0))
            .expect("pd");
        let want = 0.5 * (0.25 + 4f64.ln()) + (2.0 * std::f64::consts::PI).ln();
        assert!((v - want).abs() < 1e-12);
        assert!(gaussian_nll_2d(&Vector2::new(1.0, 0.0), &Matrix2::zeros()).is_none());
        // proper: for |e|² = 2 (1 per axis) the best isotropic σ² is 1
        let at = |s2: f64| {
            gaussian_nll_2d(&Vector2::new(1.0, 1.0), &(Matrix2::identity() * s2)).expect("pd")
        };
        assert!(at(1.0) < at(0.8) && at(1.0) < at(1.25));
    }

    fn traj(stamps: &[f64], x: impl Fn(f64) -> f64, var: Option<f64>) -> Trajectory {
        let poses = stamps
            .iter()
            .map(|&t| {
                Isometry3::from_parts(
                    Translation3::new(x(t), 0.0, 0.0),
                    UnitQuaternion::identity(),
                )
            })
            .collect();
        let mut tr = Trajectory::new(stamps.to_vec(), poses).expect("traj");
        if let Some(v) = var {
            tr.pose_covariance = Some(vec![
                reckon_eval::PositionYawCovariance::from_pose6(
                    &(Matrix6::identity() * v)
                );
                stamps.len()
            ]);
        }
        tr
    }

    #[test]
    fn run_score_samples_from_the_start() {
        let stamps: Vec<f64> = (0..=40).map(|k| k as f64 * 0.25).collect();
        let truth = traj(&stamps, |t| t, None);
        // estimate 0.1 m behind for t ≥ 2, exact before; unit variance
        let est = traj(&stamps, |t| if t >= 2.0 { t - 0.1 } else { t }, Some(1.0));
        let s = score_run(&est, &truth, 2.0, &[5.0], 1.0);
        // samples at 2, 3, …, 10: each NLL = ½·0.01 + ln 2π
        let want = 0.005 + (2.0 * std::f64::consts::PI).ln();
        assert!((s.nll.expect("nll") - want).abs() < 1e-9, "{s:?}");
        assert!((s.drift_m[0].expect("drift") - 0.1).abs() < 1e-9);
        assert!((s.ape_rmse_m.expect("ape") - 0.1).abs() < 1e-9);
        assert!((s.cost(Objective::Drift) - 0.1).abs() < 1e-9);
        // no covariance: NLL fails, cost is FAILED
        let bare = traj(&stamps, |t| t, None);
        assert_eq!(
            score_run(&bare, &truth, 0.0, &[], 1.0).cost(Objective::Nll),
            FAILED
        );
    }
}
