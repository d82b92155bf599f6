//! Rest intervals: the speed reads 0 **and** the gyro is quiet.
//!
//! A slow speed signal reads 0 before the vehicle has stopped and still reads 0 after it has
//! started (a 1 Hz vehicle-bus speed, up to a period on each side), so each run of zero-speed
//! samples is trimmed by a hold-off of [`HOLDOFF_PERIODS`] speed periods at each end that
//! borders motion (a recording that starts or ends at rest keeps that end). Within what is
//! left, the vertical gyro must stay within a quiet band around the run's median: a vehicle
//! that creeps and turns while the speed reads 0 breaks the rest there. The quiet band is
//! `max(QUIET_SIGMAS · σ, QUIET_FLOOR)`, σ the gyro's white-noise σ per sample estimated from
//! successive differences at zero speed (robust: MAD), applied to the gyro's moving mean
//! over [`SMOOTH_S`] (a door slammed shakes the gyro for a moment; a creeping turn lasts).
//! Plain functions over arrays, no I/O.

use crate::signal::{Series, mean_std, median};
use serde::Serialize;

/// Trim of each end of a zero-speed run that borders motion, in speed sample periods.
pub const HOLDOFF_PERIODS: f64 = 1.5;
/// The quiet band in gyro noise σ …
pub const QUIET_SIGMAS: f64 = 6.0;
/// … and at least this (rad/s): a creeping turn of a car is above it.
pub const QUIET_FLOOR: f64 = 2e-3;
/// The window of the gyro's moving mean for the quiet test (s).
pub const SMOOTH_S: f64 = 1.0;
/// A speed at or below this (m/s) reads zero.
pub const ZERO_SPEED_MPS: f64 = 1e-3;
/// Shortest rest reported (s) and its fewest gyro samples.
pub const MIN_REST_S: f64 = 1.0;
pub const MIN_REST_SAMPLES: usize = 5;

/// The thresholds of [`rest_intervals`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RestParams {
    pub zero_speed_mps: f64,
    pub holdoff_s: f64,
    pub quiet_rate: f64,
    /// The gyro is averaged over this window (s) before the quiet test: a door slammed or a
    /// passenger moving shakes it for a moment, a creeping turn lasts.
    pub smooth_s: f64,
    pub min_duration_s: f64,
    pub min_samples: usize,
}

/// One rest.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Rest {
    pub start_s: f64,
    pub end_s: f64,
    pub duration_s: f64,
    pub samples: usize,
    /// Index range of the gyro samples in the rest (`first..last+1`).
    #[serde(skip)]
    pub gyro_range: (usize, usize),
    /// Mean and per-sample σ of the vertical gyro over the rest (rad/s): the yaw-rate bias.
    pub yaw_rate_bias: f64,
    pub yaw_rate_sigma: f64,
}

/// Runs of zero speed `[first zero stamp, last zero stamp]` trimmed by `holdoff` where they
/// border motion (stamps in s).
pub fn zero_speed_runs(speed: &Series, zero: f64, holdoff: f64) -> Vec<(f64, f64)> {
    let n = speed.len();
    let mut out = Vec::new();
    let mut k = 0;
    while k < n {
        if speed.v[k].abs() > zero || !speed.v[k].is_finite() {
            k += 1;
            continue;
        }
        let i = k;
        while k < n && speed.v[k].abs() <= zero {
            k += 1;
        }
        let j = k - 1;
        let start = if i > 0 {
            speed.t[i] + holdoff
        } else {
            speed.t[i]
        };
        let end = if j + 1 < n {
            speed.t[j] - holdoff
        } else {
            speed.t[j]
        };
        if end > start {
            out.push((start, end));
        }
    }
    out
}

/// The gyro's white-noise σ per sample from successive differences inside `runs`:
/// `MAD(Δω)·1.4826/√2` (robust to the few samples where the vehicle moves).
pub fn noise_sigma(gyro: &Series, runs: &[(f64, f64)]) -> Option<f64> {
    let mut d = Vec::new();
    for &(a, b) in runs {
        let i = gyro.t.partition_point(|&t| t < a);
        let j = gyro.t.partition_point(|&t| t <= b);
        for k in i + 1..j {
            d.push(gyro.v[k] - gyro.v[k - 1]);
        }
    }
    let m = median(&d)?;
    let dev: Vec<f64> = d.iter().map(|x| (x - m).abs()).collect();
    Some(median(&dev)? * 1.4826 / std::f64::consts::SQRT_2)
}

/// The rests: zero-speed runs (trimmed) in which the vertical gyro `gyro` stays within
/// `quiet_rate` of the run's median, split where it does not; each at least
/// `min_duration_s` long with `min_samples` gyro samples.
pub fn rest_intervals(speed: &Series, gyro: &Series, p: &RestParams) -> Vec<Rest> {
    let mut out = Vec::new();
    for (a, b) in zero_speed_runs(speed, p.zero_speed_mps, p.holdoff_s) {
        let i = gyro.t.partition_point(|&t| t < a);
        let j = gyro.t.partition_point(|&t| t <= b);
        if j <= i {
            continue;
        }
        let Some(m) = median(&gyro.v[i..j]) else {
            continue;
        };
        let smooth = moving_mean(&gyro.t[i..j], &gyro.v[i..j], p.smooth_s);
        let quiet = |k: usize| (smooth[k - i] - m).abs() <= p.quiet_rate;
        let mut k = i;
        while k < j {
            if !quiet(k) {
                k += 1;
                continue;
            }
            let s = k;
            while k < j && quiet(k) {
                k += 1;
            }
            let (t0, t1) = (gyro.t[s], gyro.t[k - 1]);
            if t1 - t0 >= p.min_duration_s && k - s >= p.min_samples {
                let (mean, sigma) = mean_std(&gyro.v[s..k]).unwrap_or((0.0, 0.0));
                out.push(Rest {
                    start_s: t0,
                    end_s: t1,
                    duration_s: t1 - t0,
                    samples: k - s,
                    gyro_range: (s, k),
                    yaw_rate_bias: mean,
                    yaw_rate_sigma: sigma,
                });
            }
        }
    }
    out
}

/// The mean of the samples within `±window/2` of each sample (centred, by stamps).
pub fn moving_mean(t: &[f64], v: &[f64], window: f64) -> Vec<f64> {
    let n = t.len();
    let (mut lo, mut hi, mut sum) = (0usize, 0usize, 0.0);
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        while hi < n && t[hi] <= t[k] + 0.5 * window {
            sum += v[hi];
            hi += 1;
        }
        while t[lo] < t[k] - 0.5 * window {
            sum -= v[lo];
            lo += 1;
        }
        out.push(sum / (hi - lo) as f64);
    }
    out
}

/// [`RestParams`] for a speed signal of median period `speed_period` and a gyro of noise σ
/// `gyro_sigma` per sample.
pub fn params_for(speed_period: f64, gyro_sigma: f64) -> RestParams {
    RestParams {
        zero_speed_mps: ZERO_SPEED_MPS,
        holdoff_s: HOLDOFF_PERIODS * speed_period,
        quiet_rate: (QUIET_SIGMAS * gyro_sigma).max(QUIET_FLOOR),
        smooth_s: SMOOTH_S,
        min_duration_s: MIN_REST_S,
        min_samples: MIN_REST_SAMPLES,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn speed_1hz(profile: &[f64]) -> Series {
        Series::new(
            (0..profile.len()).map(|k| k as f64).collect(),
            profile.to_vec(),
        )
    }

    #[test]
    fn a_start_at_rest_keeps_its_start_and_loses_a_holdoff_at_its_end() {
        // 1 Hz speed: 0 for t = 0..=10, then moving; gyro at 10 Hz, constant bias 0.01
        let mut v = vec![0.0; 11];
        v.extend([1.0, 2.0, 3.0]);
        let speed = speed_1hz(&v);
        let t: Vec<f64> = (0..140).map(|k| k as f64 / 10.0).collect();
        let gyro = Series::new(t.clone(), vec![0.01; t.len()]);
        let p = params_for(1.0, 0.0);
        let rests = rest_intervals(&speed, &gyro, &p);
        assert_eq!(rests.len(), 1);
        let r = &rests[0];
        assert_eq!(r.start_s, 0.0);
        // last zero at 10 s, hold-off 1.5 s: the last gyro sample at or before 8.5 s
        assert!((r.end_s - 8.5).abs() < 1e-9, "{r:?}");
        assert_eq!(r.samples, 86);
        assert!((r.yaw_rate_bias - 0.01).abs() < 1e-15);
        assert!(r.yaw_rate_sigma.abs() < 1e-12);
    }

    #[test]
    fn a_creeping_turn_at_zero_speed_splits_the_rest() {
        // speed 0 from 2 s to 30 s (moving before and after); the gyro turns at 0.05 rad/s
        // from 10 s to 12 s: two rests, [3.5, 9.4] and [12.6, 28.5] (the 1 s moving mean
        // is above the band from the first window holding a turning sample to the last).
        let mut v = vec![1.0, 1.0];
        v.extend(vec![0.0; 29]);
        v.extend([1.0, 1.0]);
        let speed = speed_1hz(&v);
        let t: Vec<f64> = (0..330).map(|k| k as f64 / 10.0).collect();
        let w: Vec<f64> = t
            .iter()
            .map(|&t| {
                if (10.0..=12.0).contains(&t) {
                    0.05
                } else {
                    0.0
                }
            })
            .collect();
        let gyro = Series::new(t, w);
        let rests = rest_intervals(&speed, &gyro, &params_for(1.0, 1e-4));
        assert_eq!(rests.len(), 2, "{rests:?}");
        assert!((rests[0].start_s - 3.5).abs() < 1e-9);
        assert!((rests[0].end_s - 9.4).abs() < 1e-9);
        assert!((rests[1].start_s - 12.6).abs() < 1e-9);
        assert!((rests[1].end_s - 28.5).abs() < 1e-9);
    }

    #[test]
    fn a_one_sample_spike_does_not_split_a_rest_but_a_lasting_turn_does() {
        // 0 speed throughout; at 10 Hz a 0.01 rad/s spike for one sample at 5 s (mean over
        // the 1 s window: 0.01/11 < 2e-3) and 0.01 rad/s for 3 s from 10 s
        let speed = speed_1hz(&[0.0; 21]);
        let t: Vec<f64> = (0..201).map(|k| k as f64 / 10.0).collect();
        let w: Vec<f64> = t
            .iter()
            .map(|&t| {
                if t == 5.0 || (10.0..13.0).contains(&t) {
                    0.01
                } else {
                    0.0
                }
            })
            .collect();
        let rests = rest_intervals(&speed, &Series::new(t, w), &params_for(1.0, 1e-4));
        assert_eq!(rests.len(), 2, "{rests:?}");
        // the lasting turn's smoothed rate exceeds 2e-3 once 3 of the 11 window samples turn
        assert!((rests[0].start_s - 0.0).abs() < 1e-9 && rests[0].end_s < 10.0);
        assert!(rests[0].end_s > 9.0, "{rests:?}");
        assert!(
            rests[1].start_s > 13.0 && rests[1].start_s < 14.0,
            "{rests:?}"
        );
        assert!((rests[1].end_s - 20.0).abs() < 1e-9);
    }

    #[test]
    fn moving_mean_by_hand() {
        let t = [0.0, 1.0, 2.0, 3.0];
        let v = [1.0, 2.0, 3.0, 10.0];
        assert_eq!(moving_mean(&t, &v, 2.0), vec![1.5, 2.0, 5.0, 6.5]);
    }

    #[test]
    fn noise_sigma_of_alternating_samples() {
        // ω alternates ±a over 101 samples: 50 differences of −2a and 50 of +2a, median 0,
        // every absolute deviation 2a, so σ = 2a·1.4826/√2.
        let a = 1e-3;
        let t: Vec<f64> = (0..101).map(|k| k as f64 / 100.0).collect();
        let w: Vec<f64> = (0..101).map(|k| if k % 2 == 0 { a } else { -a }).collect();
        let s = noise_sigma(&Series::new(t, w), &[(0.0, 1.0)]).unwrap();
        assert!(
            (s - 2.0 * a * 1.4826 / std::f64::consts::SQRT_2).abs() < 1e-12,
            "{s}"
        );
    }
}
