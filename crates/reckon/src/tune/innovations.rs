//! The innovation likelihood of an rl filter on a recording: a tuning objective that needs no
//! ground truth.
//!
//! Every measurement the filter fuses is, before its update, a prediction `ẑ = x_I` with
//! covariance `S = P_II + R_II` (the rl measurement models select state entries, so `H`
//! picks rows). For a filter whose noise model is right the innovations `ν = z_I − x_I`
//! (angles wrapped) are zero-mean with covariance `S`, and the log-likelihood of the data is
//! the sum over updates of `−½(νᵀS⁻¹ν + ln det S + m ln 2π)` (the prediction-error
//! decomposition; Schweppe 1965). [`InnovationRecorder`] wraps the EKF or UKF, scores each
//! update that the filter accepts, and hands the update on unchanged; the objective is the
//! mean NLL per update.
//!
//! `R_II` is repaired as the filters repair it (negative variances by absolute value, at
//! least 1e-9 on the diagonal).

use anyhow::{Result, anyhow};
use nalgebra::{DMatrix, DVector};
use reckon_core::Record;
use reckon_filter::control::ControlAcceleration;
use reckon_filter::ekf::Ekf;
use reckon_filter::measurement::{Correction, MIN_VARIANCE, Measurement};
use reckon_filter::model::ProcessNoise;
use reckon_filter::state::{STATE_SIZE, StateCovariance, StateVector, is_angle};
use reckon_filter::ukf::{Ukf, UkfParams};
use reckon_filter::{Filter, FilterConfig, FilterKind, Node};
use std::sync::{Arc, Mutex};

pub use reckon_filter::innovation::InnovationTotals;

/// NLL `½(νᵀS⁻¹ν + ln det S + m ln 2π)` of innovation `nu` under `s`, and the NIS `νᵀS⁻¹ν`;
/// `None` when `s` is not positive definite.
pub fn innovation_nll(nu: &DVector<f64>, s: &DMatrix<f64>) -> Option<(f64, f64)> {
    let m = nu.len() as f64;
    let chol = s.clone().cholesky()?;
    let l = chol.l();
    let ln_det: f64 = (0..nu.len()).map(|i| 2.0 * l[(i, i)].ln()).sum();
    let y = l.solve_lower_triangular(nu)?;
    let nis = y.norm_squared();
    let v = 0.5 * (nis + ln_det + m * (2.0 * std::f64::consts::PI).ln());
    (v.is_finite() && nis.is_finite()).then_some((v, nis))
}

/// A filter that scores its inner filter's innovations (see the module docs).
pub struct InnovationRecorder {
    inner: Box<dyn Filter>,
    stats: Arc<Mutex<InnovationTotals>>,
}

impl InnovationRecorder {
    /// Wraps `inner`; each update it accepts is scored into `stats`.
    pub fn new(inner: Box<dyn Filter>, stats: Arc<Mutex<InnovationTotals>>) -> Self {
        Self { inner, stats }
    }

    fn score(&self, m: &Measurement) -> Option<(f64, f64, usize)> {
        let idx: Vec<usize> = (0..STATE_SIZE)
            .filter(|&i| m.mask[i] && m.z[i].is_finite())
            .collect();
        if idx.is_empty() {
            return None;
        }
        let x = self.inner.state();
        let p = self.inner.covariance();
        let n = idx.len();
        let nu = DVector::from_fn(n, |a, _| {
            let d = m.z[idx[a]] - x[idx[a]];
            if is_angle(idx[a]) {
                reckon_core::rotation::wrap_angle(d)
            } else {
                d
            }
        });
        let s = DMatrix::from_fn(n, n, |a, b| {
            let r = if a == b {
                m.r[(idx[a], idx[a])].abs().max(MIN_VARIANCE)
            } else {
                m.r[(idx[a], idx[b])]
            };
            p[(idx[a], idx[b])] + r
        });
        innovation_nll(&nu, &s).map(|(v, nis)| (v, nis, n))
    }
}

impl Filter for InnovationRecorder {
    fn state(&self) -> &StateVector {
        self.inner.state()
    }
    fn covariance(&self) -> &StateCovariance {
        self.inner.covariance()
    }
    fn reset_to(&mut self, x: StateVector, p: StateCovariance) {
        self.inner.reset_to(x, p)
    }
    fn predict(&mut self, dt: f64, control: Option<&ControlAcceleration>) {
        self.inner.predict(dt, control)
    }
    fn correct(&mut self, m: &Measurement) -> Correction {
        let nll = self.score(m);
        let out = self.inner.correct(m);
        if out == Correction::Accepted {
            let mut st = self.stats.lock().unwrap_or_else(|e| e.into_inner());
            match nll {
                Some((v, nis, m)) => st.add(v, nis, m),
                None => st.singular += 1,
            }
        }
        out
    }
    fn repairs(&self) -> u64 {
        self.inner.repairs()
    }
}

/// The rl filter `kind` for `config` (as `Node::new` builds it).
fn inner_filter(config: &FilterConfig, kind: FilterKind) -> Box<dyn Filter> {
    let noise = ProcessNoise::new(
        config.process_noise_covariance,
        config.dynamic_process_noise_covariance,
    );
    let (x0, p0) = (config.initial_state, config.initial_estimate_covariance);
    match kind {
        FilterKind::Ekf => Box::new(Ekf::new(x0, p0, noise)),
        FilterKind::Ukf => Box::new(Ukf::new(
            x0,
            p0,
            noise,
            UkfParams {
                alpha: config.alpha,
                kappa: config.kappa,
                beta: config.beta,
            },
        )),
    }
}

/// Replays `records` through an rl node with `config` and returns its innovation statistics.
pub fn innovation_stats(
    config: FilterConfig,
    kind: FilterKind,
    tfs: &[reckon_core::msg::TransformStamped],
    records: &[Record],
) -> Result<InnovationTotals> {
    let stats = Arc::new(Mutex::new(InnovationTotals::default()));
    let filter = Box::new(InnovationRecorder::new(
        inner_filter(&config, kind),
        stats.clone(),
    ));
    let mut node = Node::with_filter(config, filter, tfs).map_err(|e| anyhow!("{e}"))?;
    for r in records {
        node.process(r);
    }
    node.finish();
    let s = *stats.lock().unwrap_or_else(|e| e.into_inner());
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nll_of_a_scalar_innovation() {
        // ν = 2, S = 4: ½(1 + ln 4 + ln 2π)
        let (v, nis) = innovation_nll(
            &DVector::from_element(1, 2.0),
            &DMatrix::from_element(1, 1, 4.0),
        )
        .expect("pd");
        let want = 0.5 * (1.0 + 4f64.ln() + (2.0 * std::f64::consts::PI).ln());
        assert!((v - want).abs() < 1e-12);
        assert!((nis - 1.0).abs() < 1e-12);
        assert!(
            innovation_nll(
                &DVector::from_element(1, 2.0),
                &DMatrix::from_element(1, 1, -1.0)
            )
            .is_none()
        );
    }

    #[test]
    fn recorder_scores_the_prior_and_passes_the_update_on() {
        // P = 0.5·I, x = 0; measure x = 1 with R = 0.5: ν = 1, S = 1, NLL = ½(1 + 0 + ln 2π);
        // the wrapped EKF must end where a bare one does.
        let stats = Arc::new(Mutex::new(InnovationTotals::default()));
        let noise = ProcessNoise::new(StateCovariance::identity() * 1e-3, false);
        let p0 = StateCovariance::identity() * 0.5;
        let mut bare = Ekf::new(StateVector::zeros(), p0, noise.clone());
        let mut wrapped = InnovationRecorder::new(
            Box::new(Ekf::new(StateVector::zeros(), p0, noise)),
            stats.clone(),
        );
        let mut m = Measurement::new();
        m.z[0] = 1.0;
        m.r[(0, 0)] = 0.5;
        m.mask[0] = true;
        assert_eq!(bare.correct(&m), wrapped.correct(&m));
        assert_eq!(bare.state(), wrapped.state());
        let s = *stats.lock().expect("lock");
        assert_eq!(s.updates, 1);
        let want = 0.5 * (1.0 + (2.0 * std::f64::consts::PI).ln());
        assert!((s.mean_nll().expect("nll") - want).abs() < 1e-12, "{s:?}");
        assert!((s.nis_per_dof().expect("nis") - 1.0).abs() < 1e-12);
    }
}
