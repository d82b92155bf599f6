//! The likelihood of a filter's own innovations: the prediction-error decomposition of the
//! data's log-likelihood (Schweppe 1965), a tuning objective that needs no ground truth.
//!
//! For an update with innovation `ν` of dimension `m` and predicted covariance `S`, the
//! negative log-likelihood is `½(νᵀS⁻¹ν + ln det S + m ln 2π)`; a filter whose noise model is
//! right has `E[νᵀS⁻¹ν] = m`. The ESKF node sums it over every applied update
//! (`EskfNode::innovations`); `reckon tune` does the same around the rl filters.

/// Running sums over scored updates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InnovationTotals {
    /// Σ ½(NIS + ln det S + m ln 2π).
    pub nll_sum: f64,
    /// Σ NIS (`νᵀS⁻¹ν`) and Σ m.
    pub nis_sum: f64,
    pub dims: u64,
    pub updates: u64,
    /// Updates that could not be scored (`S` not positive definite).
    pub singular: u64,
}

impl InnovationTotals {
    /// One scored update of dimension `m`.
    pub fn add(&mut self, nll: f64, nis: f64, m: usize) {
        self.nll_sum += nll;
        self.nis_sum += nis;
        self.dims += m as u64;
        self.updates += 1;
    }

    /// Mean NLL per scored update.
    pub fn mean_nll(&self) -> Option<f64> {
        (self.updates > 0).then(|| self.nll_sum / self.updates as f64)
    }

    /// NIS per measured dimension, `Σ NIS / Σ m`: 1 for a consistent filter.
    pub fn nis_per_dof(&self) -> Option<f64> {
        (self.dims > 0).then(|| self.nis_sum / self.dims as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn means_over_updates_and_dimensions() {
        let mut t = InnovationTotals::default();
        assert_eq!(t.mean_nll(), None);
        t.add(1.0, 2.0, 1);
        t.add(3.0, 4.0, 3);
        assert_eq!(t.mean_nll(), Some(2.0));
        assert_eq!(t.nis_per_dof(), Some(1.5));
    }
}
