//! What a sensor-set preset adds to rl's node so that it uses only what a recording measures
//! ([`PresetRules`]); an rl parameter file never turns these on, so its runs keep rl's exact
//! semantics.
//!
//! - **Gyro bias from the initial rest** (the rule plain integration uses): while no speed
//!   sample has yet read more than `rest_speed_mps`, the IMU angular rates are collected; every
//!   rate stamped at or before the last zero speed reading joins the rest's mean (the samples
//!   after it may already be motion: a slow speed signal still reads 0 while the vehicle
//!   creeps). Each rate is fused less the mean so far; at the first motion the mean is
//!   frozen as the bias when the rest lasted `rest_min_s` (else no bias is removed from then
//!   on). All three axes: at rest the gyro measures its bias plus the earth rate, and both are
//!   what integration must not see. The rates fused during the rest had the mean *so far*
//!   removed (none before the first zero reading), so the heading turned by
//!   `Σ (ω_k − b_k)·Δt_k` over the rest's samples, where the vehicle stood; the frozen bias
//!   `b` is their mean, so `Σ (ω_k − b)·Δt` is 0 (uniform sampling): at the first motion that
//!   turn (the mount's vertical component) is taken back from the heading.
//! - **Unmeasured fields are not fused**: a twist field in a wheel input's mask whose variance
//!   is [`NOT_MEASURED_VARIANCE`] or more (robot_localization's "not measured": a vehicle bus
//!   without yaw rate sends `twist.covariance[35] = 1000`) leaves the mask for good, said in
//!   `disabled`.
//! - **GNSS re-acquisition**: a sensor with a finite rejection threshold (the preset's GNSS
//!   input, gated by χ² on the fix's own covariance) whose messages were rejected
//!   `reacquire_after` times in a row takes the next one ungated: a run of rejections is a
//!   true jump, a multipath burst is shorter.
//! - **A stop has no acceleration**: where no input measures acceleration, rl's model still
//!   carries `ax ay` as states fitted to the changes of the speed readings, and after braking
//!   it extrapolates the deceleration past the reading that says 0 (a 1 Hz bus: −1.7 m/s a
//!   second into a stop). A wheel input's reading whose linear velocity is exactly 0 also
//!   fuses `ax = ay = 0` with variance `stop_acceleration_variance`. While the vehicle moves
//!   the fitted acceleration stays: between slow speed readings it carries the speed on, as
//!   the vehicle does.
//! - **The UKF is constant velocity** where no input measures acceleration (process noise of
//!   `ax ay az` 0, `ukf_constant_velocity`): the unscented filter fits those states worse
//!   than the EKF (measured on reckon's simulated failure classes and the Kingston car, in
//!   `docs/DESIGN.md`).

use nalgebra::Vector3;
use std::collections::VecDeque;

/// A variance at or above this marks a field as not measured.
pub use crate::eskf::features::NOT_MEASURED_VARIANCE;

/// The preset's rules (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct PresetRules {
    /// Below this |speed| (m/s) the vehicle is at rest (plain integration's threshold).
    pub rest_speed_mps: f64,
    /// Shortest initial rest whose mean rate is removed as the gyro bias, s.
    pub rest_min_s: f64,
    /// Leave out twist fields with a variance of [`NOT_MEASURED_VARIANCE`] or more.
    pub measured_only: bool,
    /// Rejections in a row after which a gated input's next message is fused ungated (0: never).
    pub reacquire_after: u32,
    /// Variance ((m/s²)²) of the zero acceleration fused with a wheel reading of speed 0
    /// (0: not fused).
    pub stop_acceleration_variance: f64,
    /// The UKF's process noise of `ax ay az` is 0 where no input measures acceleration.
    pub ukf_constant_velocity: bool,
}

impl Default for PresetRules {
    fn default() -> Self {
        let plain = crate::plain::PlainConfig::default();
        PresetRules {
            rest_speed_mps: plain.rest_speed_mps,
            rest_min_s: plain.rest_min_s,
            measured_only: true,
            reacquire_after: plain.reacquire_after,
            stop_acceleration_variance: 1e-4,
            ukf_constant_velocity: true,
        }
    }
}

/// Most gyro rates held while they wait for the next speed reading (100 s at 2 kHz).
const MAX_QUEUED: usize = 200_000;

/// The initial rest as it is measured (rates in the IMU's frame, stamps in s).
#[derive(Debug, Clone, Default)]
pub(crate) struct RestTracker {
    moved: bool,
    /// Rates after the last zero speed reading (not yet known to be at rest), each with the
    /// rotation `(ω − b)·Δt` it was fused with.
    queued: VecDeque<(f64, Vector3<f64>, Vector3<f64>)>,
    /// Stamp of the previous rate.
    last_gyro_s: Option<f64>,
    /// `Σ (ω_k − b_k)·Δt_k` over the rest's samples (IMU frame, rad).
    turned: Vector3<f64>,
    /// The rest's turn to take back, once the rest ended long enough (taken once).
    turn_to_undo: Option<Vector3<f64>>,
    sum: Vector3<f64>,
    n: u64,
    first_s: Option<f64>,
    last_s: f64,
    /// The bias removed (the mean so far until the rest ends, then frozen).
    bias: Vector3<f64>,
    /// The rest, once it ended: (start, end, samples), kept only when it was long enough.
    pub(crate) rest: Option<(f64, f64, u64)>,
}

impl RestTracker {
    /// A speed sample at `t` (s).
    pub(crate) fn on_speed(&mut self, t: f64, speed: f64, rules: &PresetRules) {
        if self.moved || !speed.is_finite() {
            return;
        }
        if speed.abs() <= rules.rest_speed_mps {
            while let Some(&(ts, w, turn)) = self.queued.front() {
                if ts > t {
                    break;
                }
                self.queued.pop_front();
                self.first_s.get_or_insert(ts);
                self.last_s = ts;
                self.sum += w;
                self.n += 1;
                self.turned += turn;
            }
            if self.n > 0 {
                self.bias = self.sum / self.n as f64;
            }
            return;
        }
        self.moved = true;
        self.queued = VecDeque::new();
        match self.first_s {
            Some(first) if self.n > 0 && self.last_s - first >= rules.rest_min_s => {
                self.bias = self.sum / self.n as f64;
                self.rest = Some((first, self.last_s, self.n));
                self.turn_to_undo = Some(self.turned);
            }
            _ => self.bias = Vector3::zeros(),
        }
    }

    /// A gyro sample at `t` (s) in the IMU's frame; returns the bias to remove from it.
    pub(crate) fn on_gyro(&mut self, t: f64, w: &Vector3<f64>) -> Vector3<f64> {
        if !self.moved && w.iter().all(|v| v.is_finite()) {
            // a speed topic that stays silent must not grow the queue without bound: the
            // oldest rates then go unaveraged
            if self.queued.len() >= MAX_QUEUED {
                self.queued.pop_front();
            }
            let dt = self.last_gyro_s.map_or(0.0, |t0| (t - t0).clamp(0.0, 1.0));
            self.queued.push_back((t, *w, (w - self.bias) * dt));
        }
        self.last_gyro_s = Some(t);
        self.bias
    }

    /// The rotation (IMU frame, rad) the rates fused during the rest turned by, once the rest
    /// has ended long enough; returned once.
    pub(crate) fn take_rest_turn(&mut self) -> Option<Vector3<f64>> {
        self.turn_to_undo.take()
    }

    /// The bias removed now.
    pub(crate) fn bias(&self) -> Vector3<f64> {
        self.bias
    }

    /// Rates waiting for the next speed reading.
    #[cfg(test)]
    pub(crate) fn waiting(&self) -> usize {
        self.queued.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hand-made: 0.01 rad/s z bias at 10 Hz, a 1 Hz speed reading 0 at t = 0, 1, 2, 3 and
    /// 0.5 m/s from t = 4. The rest's mean takes the 31 rates stamped 0.0 … 3.0 (not those
    /// after the last zero reading); a rate stamped 3.5 gets the 31-sample mean, exactly the
    /// bias; the rest is 0 … 3 s.
    #[test]
    fn issue30_rest_bias_is_the_mean_up_to_the_last_zero_speed_reading() {
        let rules = PresetRules::default();
        let mut r = RestTracker::default();
        let bias = Vector3::new(1e-3, -2e-3, 0.01);
        let mut got = Vec::new();
        for k in 0..=45 {
            let t = k as f64 * 0.1;
            // samples after t = 3 s creep at +0.05 rad/s: they must not join the mean
            let w = if t > 3.0 + 1e-9 {
                bias + Vector3::new(0.0, 0.0, 0.05)
            } else {
                bias
            };
            got.push((t, r.on_gyro(t, &w)));
            if k % 10 == 0 {
                let v = if t < 3.5 { 0.0 } else { 0.5 };
                r.on_speed(t, v, &rules);
            }
        }
        let (start, end, n) = r.rest.expect("a rest");
        assert_eq!((start, n), (0.0, 31));
        assert!((end - 3.0).abs() < 1e-12, "{end}");
        assert!((r.bias() - bias).norm() < 1e-15, "{}", r.bias());
        // the first rate, before any zero speed reading: nothing removed yet
        assert_eq!(got[0].1, Vector3::zeros());
        // t = 4.5, after the motion: the frozen bias
        assert!((got[45].1 - bias).norm() < 1e-15);
    }

    /// A recording that starts moving removes nothing; a rest shorter than `rest_min_s`
    /// neither.
    #[test]
    fn issue30_no_rest_or_a_short_one_removes_no_bias() {
        let rules = PresetRules::default();
        let mut r = RestTracker::default();
        r.on_gyro(0.0, &Vector3::new(0.0, 0.0, 0.3));
        r.on_speed(0.0, 2.0, &rules);
        assert_eq!(
            r.on_gyro(0.1, &Vector3::new(0.0, 0.0, 0.3)),
            Vector3::zeros()
        );
        let mut r = RestTracker::default();
        for k in 0..5 {
            r.on_gyro(k as f64 * 0.1, &Vector3::new(0.0, 0.0, 0.2));
        }
        r.on_speed(0.4, 0.0, &rules);
        assert!((r.bias().z - 0.2).abs() < 1e-15);
        r.on_speed(1.4, 1.0, &rules);
        assert_eq!(r.bias(), Vector3::zeros());
        assert!(r.rest.is_none());
    }
}
