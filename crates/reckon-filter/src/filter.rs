//! The interface the node drives, shared by every filter kind (EKF, UKF; others can sit beside).

use crate::control::ControlAcceleration;
use crate::measurement::{Correction, Measurement};
use crate::state::*;

/// Which robot_localization filter to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FilterKind {
    Ekf,
    Ukf,
}

impl FilterKind {
    pub fn name(self) -> &'static str {
        match self {
            FilterKind::Ekf => "ekf",
            FilterKind::Ukf => "ukf",
        }
    }
}

impl std::str::FromStr for FilterKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "ekf" => Ok(FilterKind::Ekf),
            "ukf" => Ok(FilterKind::Ukf),
            other => Err(format!("unknown filter '{other}' (expected ekf or ukf)")),
        }
    }
}

/// A 15-state filter core: predict by Δt seconds, correct with one prepared measurement.
pub trait Filter: Send {
    fn state(&self) -> &StateVector;
    fn covariance(&self) -> &StateCovariance;
    /// Overwrites state and covariance (initialisation, set_pose).
    fn reset_to(&mut self, x: StateVector, p: StateCovariance);
    /// Advances by `dt` seconds (`dt > 0`); `control` is applied by filters that support it.
    fn predict(&mut self, dt: f64, control: Option<&ControlAcceleration>);
    /// Fuses one measurement.
    fn correct(&mut self, m: &Measurement) -> Correction;
    /// Times the covariance had to be repaired (non-finite or non-positive diagonal).
    fn repairs(&self) -> u64 {
        0
    }
}

/// Repairs a covariance after an update went numerically bad: non-finite entries are zeroed,
/// the matrix symmetrised and non-positive diagonals raised to `floor`. Returns true if
/// anything was changed.
pub fn repair_covariance(p: &mut StateCovariance, floor: f64) -> bool {
    let mut bad = false;
    for i in 0..STATE_SIZE {
        let d = p[(i, i)];
        if !(d > 0.0) || !d.is_finite() {
            bad = true;
        }
    }
    // Fast path: a sum of finite values multiplied by zero is 0, while any NaN or ±inf makes
    // it NaN (vectorises, no branch per entry).
    if !bad {
        let mut acc = [0.0f64; STATE_SIZE];
        for col in p.as_slice().chunks_exact(STATE_SIZE) {
            for (a, v) in acc.iter_mut().zip(col) {
                *a += v * 0.0;
            }
        }
        if acc.iter().sum::<f64>() == 0.0 {
            return false;
        }
    }
    if !bad && p.iter().all(|v| v.is_finite()) {
        return false;
    }
    for v in p.iter_mut() {
        if !v.is_finite() {
            *v = 0.0;
        }
    }
    crate::model::symmetrize(p);
    for i in 0..STATE_SIZE {
        if !(p[(i, i)] > floor) {
            // a lost variance: decouple it rather than invent correlations
            for k in 0..STATE_SIZE {
                p[(i, k)] = 0.0;
                p[(k, i)] = 0.0;
            }
            p[(i, i)] = floor;
        }
    }
    true
}
