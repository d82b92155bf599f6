//! Gyro bias and noise from the rest a recording starts with.
//!
//! While the wheels report standstill from the first record on, every gyro sample (base
//! frame) goes into running sums (Welford): mean `b̄` and sample variance `s²` per axis. At the
//! first motion, if the rest lasted at least `min_duration_s` with at least `min_samples`
//! samples, the estimate is
//! ```text
//! b_g = b̄,   σ²(b_g) = s²/n,   σ_g (density, rad/s/√Hz) = s_z · √Δt̄
//! ```
//! with `Δt̄` the mean sample interval (a white rate noise of density σ_g has per-sample
//! variance `σ_g²/Δt`). The node takes the bias and its variance as the state, and the density
//! when it exceeds the configured one (the configured density is a floor: vibration while
//! driving adds noise a rest does not show; a quantised rest reads σ = 0).

use nalgebra::Vector3;
use serde::Serialize;

/// What a start at rest gave.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RestEstimate {
    pub duration_s: f64,
    pub samples: u64,
    /// Mean gyro reading in base (rad/s) = the bias.
    pub gyro_bias: [f64; 3],
    /// Per-sample standard deviation of the gyro in base (rad/s).
    pub gyro_sample_sigma: [f64; 3],
    /// z noise density implied by the spread, `s_z·√Δt̄` (rad/s/√Hz).
    pub gyro_noise_density_z: f64,
    /// Mean sample interval (s).
    pub sample_interval_s: f64,
}

/// Running state of the initial-rest estimate.
#[derive(Debug, Clone, Default)]
pub struct RestCalibrator {
    n: u64,
    mean: Vector3<f64>,
    m2: Vector3<f64>,
    t_first: Option<f64>,
    t_last: f64,
    finished: bool,
    min_duration_s: f64,
    min_samples: u64,
}

/// What [`RestCalibrator::finish`] decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RestOutcome {
    /// The recording started at rest long enough.
    Estimated(RestEstimate),
    /// It did not (`duration_s` of rest, `samples`).
    TooShort { duration_s: f64, samples: u64 },
}

impl RestCalibrator {
    pub fn new(min_duration_s: f64, min_samples: u64) -> Self {
        Self {
            min_duration_s,
            min_samples,
            ..Default::default()
        }
    }

    /// Whether the first motion has been seen.
    pub fn is_finished(&self) -> bool {
        self.finished
    }

    /// One gyro sample at rest (ignored after the first motion).
    pub fn add(&mut self, t: f64, rate_in_base: &Vector3<f64>) {
        if self.finished || !rate_in_base.iter().all(|v| v.is_finite()) {
            return;
        }
        self.t_first.get_or_insert(t);
        self.t_last = t;
        self.n += 1;
        let d = rate_in_base - self.mean;
        self.mean += d / self.n as f64;
        let d2 = rate_in_base - self.mean;
        self.m2 += d.component_mul(&d2);
    }

    /// The first motion: the estimate, once (later calls return `None`).
    pub fn finish(&mut self) -> Option<RestOutcome> {
        if self.finished {
            return None;
        }
        self.finished = true;
        let duration_s = self.t_first.map(|t0| self.t_last - t0).unwrap_or(0.0);
        if self.n < self.min_samples.max(2) || duration_s < self.min_duration_s {
            return Some(RestOutcome::TooShort {
                duration_s,
                samples: self.n,
            });
        }
        let var = self.m2 / (self.n - 1) as f64;
        let sigma = var.map(|v| v.max(0.0).sqrt());
        let dt = duration_s / (self.n - 1) as f64;
        Some(RestOutcome::Estimated(RestEstimate {
            duration_s,
            samples: self.n,
            gyro_bias: [self.mean.x, self.mean.y, self.mean.z],
            gyro_sample_sigma: [sigma.x, sigma.y, sigma.z],
            gyro_noise_density_z: sigma.z * dt.sqrt(),
            sample_interval_s: dt,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_spread_and_density_of_a_known_sequence() {
        // z alternates b ± a at 10 Hz: mean b, sample σ = a·√(n/(n−1)), density σ·√0.1.
        let mut r = RestCalibrator::new(1.0, 10);
        let (b, a) = (0.002, 0.001);
        let n = 40;
        for k in 0..n {
            let s = if k % 2 == 0 { a } else { -a };
            r.add(k as f64 * 0.1, &Vector3::new(0.0, 0.0, b + s));
        }
        let Some(RestOutcome::Estimated(e)) = r.finish() else {
            panic!("rest long enough")
        };
        assert_eq!(e.samples, 40);
        assert!((e.gyro_bias[2] - b).abs() < 1e-15);
        let sigma = a * (n as f64 / (n as f64 - 1.0)).sqrt();
        assert!((e.gyro_sample_sigma[2] - sigma).abs() < 1e-15);
        assert!((e.sample_interval_s - 0.1).abs() < 1e-12);
        assert!((e.gyro_noise_density_z - sigma * 0.1f64.sqrt()).abs() < 1e-15);
        assert_eq!(r.finish(), None, "only once");
    }

    #[test]
    fn a_short_rest_is_reported_not_used() {
        let mut r = RestCalibrator::new(1.0, 10);
        for k in 0..5 {
            r.add(k as f64 * 0.1, &Vector3::new(0.0, 0.0, 0.01));
        }
        assert!(matches!(
            r.finish(),
            Some(RestOutcome::TooShort { samples: 5, .. })
        ));
    }
}
