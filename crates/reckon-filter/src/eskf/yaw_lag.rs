//! Is the wheel odometry's yaw rate simultaneous with the gyro? The check that decides,
//! while the vehicle drives, whether the ESKF may fuse it.
//!
//! A wheel yaw rate that reaches the filter later than the gyro's (a controller that
//! filters or publishes late: 0.4 s on robot_localization's Husky bag) is compared with the
//! gyro's rate of *now*; in every turn the difference looks like a gyro scale or bias error
//! and pulls the calibration off. So the wheel yaw rate is fused only once the check has
//! seen enough turning to measure the lag, and never if it is late.
//!
//! The lag `τ` is the one with `w_wheel(t) ≈ ω_gyro(t − τ)` that maximises the Pearson
//! correlation over `τ ∈ [−MAX_SEARCH_S, MAX_SEARCH_S]` in steps of `STEP_S`, the gyro linearly
//! interpolated at the wheel stamps shifted by `τ`. It is decided once the moving samples span
//! `MIN_SPAN_S` and the gyro's standard deviation over them is at least `MIN_TURN_RPS` (a
//! straight drive says nothing about the lag); until then the buffers keep at most
//! `MAX_BUFFER_S`. The wheel yaw rate is *late* when `|τ| >
//! max(MAX_SIMULTANEOUS_S, the wheel period)` (the rule inspect's emitted ESKF file follows), or when
//! the correlation at its best lag is below `MIN_CORRELATION` (it does not follow the gyro at
//! all).

use std::collections::VecDeque;

/// Largest lag searched (s).
pub const MAX_SEARCH_S: f64 = 1.0;
/// Lag step of the search (s).
pub const STEP_S: f64 = 0.01;
/// Span of moving wheel samples the decision needs (s).
pub const MIN_SPAN_S: f64 = 30.0;
/// The gyro's standard deviation over those samples the decision needs (rad/s).
pub const MIN_TURN_RPS: f64 = 0.05;
/// Longest span kept while undecided (s).
pub const MAX_BUFFER_S: f64 = 120.0;
/// A lag up to this (or up to the wheel period, if longer) counts as simultaneous (s).
pub const MAX_SIMULTANEOUS_S: f64 = 0.05;
/// Below this peak correlation the wheel yaw rate does not follow the gyro.
pub const MIN_CORRELATION: f64 = 0.5;

/// What the check found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// Not enough turning seen yet.
    Pending,
    /// Simultaneous within the tolerance: fuse it.
    Simultaneous { lag_s: f64, correlation: f64 },
    /// Late (or not following the gyro): do not fuse it.
    Late { lag_s: f64, correlation: f64 },
}

/// The samples of one check.
#[derive(Debug, Clone, Default)]
pub struct YawLagCheck {
    gyro: VecDeque<(f64, f64)>,
    wheel: VecDeque<(f64, f64)>,
    verdict: Option<Verdict>,
}

impl YawLagCheck {
    /// The verdict so far.
    pub fn verdict(&self) -> Verdict {
        self.verdict.unwrap_or(Verdict::Pending)
    }

    /// A gyro z rate (base frame, rad/s) at `t` (s).
    pub fn push_gyro(&mut self, t: f64, rate_z: f64) {
        if self.verdict.is_some() || !t.is_finite() || !rate_z.is_finite() {
            return;
        }
        self.gyro.push_back((t, rate_z));
        while self
            .gyro
            .front()
            .is_some_and(|(t0, _)| t - t0 > MAX_BUFFER_S)
        {
            self.gyro.pop_front();
        }
    }

    /// A wheel yaw rate (rad/s) at `t` (s) while the vehicle moves; decides when it can.
    pub fn push_wheel(&mut self, t: f64, rate_z: f64) -> Verdict {
        if self.verdict.is_some() || !t.is_finite() || !rate_z.is_finite() {
            return self.verdict();
        }
        self.wheel.push_back((t, rate_z));
        while self
            .wheel
            .front()
            .is_some_and(|(t0, _)| t - t0 > MAX_BUFFER_S)
        {
            self.wheel.pop_front();
        }
        if let Some(v) = self.decide() {
            self.verdict = Some(v);
            self.gyro = VecDeque::new();
            self.wheel = VecDeque::new();
        }
        self.verdict()
    }

    fn decide(&self) -> Option<Verdict> {
        let (first, last) = (self.wheel.front()?.0, self.wheel.back()?.0);
        if last - first < MIN_SPAN_S || self.wheel.len() < 10 {
            return None;
        }
        let (g_lo, g_hi) = (self.gyro.front()?.0, self.gyro.back()?.0);
        let inside: Vec<f64> = self
            .gyro
            .iter()
            .filter(|(t, _)| (first..=last).contains(t))
            .map(|g| g.1)
            .collect();
        if std_dev(&inside)? < MIN_TURN_RPS {
            return None;
        }
        let period = (last - first) / (self.wheel.len() - 1) as f64;
        let steps = (MAX_SEARCH_S / STEP_S).round() as i64;
        let mut best: Option<(f64, f64)> = None;
        for k in -steps..=steps {
            let lag = k as f64 * STEP_S;
            let pairs: Vec<(f64, f64)> = self
                .wheel
                .iter()
                .filter(|(t, _)| t - lag >= g_lo && t - lag <= g_hi)
                .filter_map(|&(t, w)| Some((w, interpolate(&self.gyro, t - lag)?)))
                .collect();
            if let Some(r) = pearson(&pairs)
                && best.is_none_or(|(_, b)| r > b)
            {
                best = Some((lag, r));
            }
        }
        let (lag_s, correlation) = best?;
        let late = lag_s.abs() > MAX_SIMULTANEOUS_S.max(period) || correlation < MIN_CORRELATION;
        Some(if late {
            Verdict::Late { lag_s, correlation }
        } else {
            Verdict::Simultaneous { lag_s, correlation }
        })
    }
}

fn std_dev(v: &[f64]) -> Option<f64> {
    if v.len() < 2 {
        return None;
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    Some((v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt())
}

/// Linear interpolation of a time-ordered series at `t` (inside its span).
fn interpolate(s: &VecDeque<(f64, f64)>, t: f64) -> Option<f64> {
    let i = s.partition_point(|(ts, _)| *ts < t);
    if i == 0 {
        return (s.front()?.0 == t).then(|| s[0].1);
    }
    let (t1, v1) = *s.get(i)?;
    let (t0, v0) = s[i - 1];
    if t1 - t0 <= 0.0 {
        return Some(v1);
    }
    Some(v0 + (v1 - v0) * (t - t0) / (t1 - t0))
}

/// Pearson correlation of the pairs; `None` for fewer than 10 or a constant side.
fn pearson(p: &[(f64, f64)]) -> Option<f64> {
    if p.len() < 10 {
        return None;
    }
    let n = p.len() as f64;
    let (ma, mb) = (
        p.iter().map(|x| x.0).sum::<f64>() / n,
        p.iter().map(|x| x.1).sum::<f64>() / n,
    );
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for &(a, b) in p {
        sab += (a - ma) * (b - mb);
        saa += (a - ma) * (a - ma);
        sbb += (b - mb) * (b - mb);
    }
    (saa > 0.0 && sbb > 0.0).then(|| sab / (saa * sbb).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Wheel = gyro delayed by `delay` s, sampled at `wheel_hz`; gyro at 100 Hz, a slalom
    /// `0.3 sin(2π t / 8)` rad/s.
    fn run(delay: f64, wheel_hz: f64, secs: f64) -> Verdict {
        let rate = |t: f64| 0.3 * (2.0 * std::f64::consts::PI * t / 8.0).sin();
        let mut c = YawLagCheck::default();
        let mut v = Verdict::Pending;
        let (mut tg, mut tw) = (0.0, 0.0);
        while tg <= secs {
            c.push_gyro(tg, rate(tg));
            if tg >= tw {
                v = c.push_wheel(tw, rate(tw - delay));
                tw += 1.0 / wheel_hz;
            }
            tg += 0.01;
        }
        v
    }

    #[test]
    fn a_late_wheel_yaw_rate_is_found_late_by_its_delay() {
        match run(0.4, 10.0, 40.0) {
            Verdict::Late { lag_s, correlation } => {
                assert!((lag_s - 0.4).abs() <= STEP_S, "{lag_s}");
                assert!(correlation > 0.99, "{correlation}");
            }
            v => panic!("{v:?}"),
        }
    }

    #[test]
    fn a_simultaneous_wheel_yaw_rate_passes() {
        match run(0.0, 10.0, 40.0) {
            Verdict::Simultaneous { lag_s, .. } => assert!(lag_s.abs() <= STEP_S, "{lag_s}"),
            v => panic!("{v:?}"),
        }
        // 80 ms late at a 5 Hz wheel rate: within one wheel period (0.2 s)
        assert!(matches!(run(0.08, 5.0, 40.0), Verdict::Simultaneous { .. }));
    }

    #[test]
    fn too_little_driving_or_turning_stays_pending() {
        assert_eq!(run(0.4, 10.0, 20.0), Verdict::Pending);
        let mut c = YawLagCheck::default();
        for i in 0..6000 {
            let t = i as f64 * 0.01;
            c.push_gyro(t, 0.01);
            if i % 10 == 0 {
                assert_eq!(c.push_wheel(t, 0.01), Verdict::Pending);
            }
        }
    }
}
