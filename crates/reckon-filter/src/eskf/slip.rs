//! Slip flagging with hysteresis: a detection (wheel NIS above the gate, front/rear rim-speed
//! disagreement) raises the flag; it drops `hold_s` after the last detection. The flag is what
//! the filter reacts to. Each rising edge is one slip event, and its estimated slip interval
//! runs from the detector's onset estimate (or the first detection) to the last detection;
//! those intervals are kept for scoring against the truth.
//!
//! Front/rear disagreement is a two-sided CUSUM (Page 1954) on the per-epoch difference
//! `x = d_r − d_f` between the drive-axle and the free-rolling-axle distances. With the
//! simulator's (and docs/sensor-models.md §2.3's) slip noise, each axle's distance error has
//! variance `k·d/2`, so `x ~ N(κ·d, k·d)` for a drive slip ratio κ. The log-likelihood ratio of
//! slip `±κ₀` against none is `(κ₀/k)(±x − κ₀·d/2)`; `S± = max(0, S± + LLR±)` raises an alarm
//! at `S± > h` and restarts. The last epoch at which `S±` was zero estimates the onset, and
//! an event's interval starts there (the flag itself rises at the alarm); symmetrically, the
//! time the sum peaks after the last alarm estimates where the slip ended. Under no slip `S`
//! drifts down at `κ₀²/(2k)` per metre with variance `κ₀²/k` per metre: the mean distance
//! between false alarms is ≈ `(e^h − 1 − h)·2k/κ₀²` (Brownian-motion CUSUM).

use serde::Serialize;

use super::config::SlipConfig;

/// Slip events and flagged time, as reported in the summary.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct SlipReport {
    /// Number of slip events (rising edges of the flag).
    pub events: u32,
    /// Total time the reaction flag was up, hold time included (s).
    pub flagged_s: f64,
    /// Wheel messages whose measurements were inflated or rejected because of slip.
    pub inflated: u64,
    pub rejected: u64,
    /// Wheel epochs on which each detector fired: wheel-yaw-rate NIS window, steering yaw
    /// rate NIS window, front/rear distance test, single-measurement NIS.
    pub by_yaw_rate: u64,
    pub by_steering: u64,
    pub by_front_rear: u64,
    pub by_nis: u64,
    /// Estimated slip intervals `[onset_s, last_detection_s]` per event (recording time, s).
    pub intervals: Vec<[f64; 2]>,
}

/// The flag state machine.
#[derive(Debug, Clone)]
pub struct SlipDetector {
    hold_s: f64,
    flagged: bool,
    flag_since_s: f64,
    start_s: f64,
    last_detection_s: f64,
    /// Latest time the evidence supports slip (≥ the last detection).
    evidence_s: f64,
    report: SlipReport,
}

impl SlipDetector {
    pub fn new(cfg: &SlipConfig) -> Self {
        Self {
            hold_s: cfg.hold_s.max(0.0),
            flagged: false,
            flag_since_s: 0.0,
            start_s: 0.0,
            last_detection_s: f64::NEG_INFINITY,
            evidence_s: f64::NEG_INFINITY,
            report: SlipReport::default(),
        }
    }

    /// Feeds one wheel epoch at time `t_s` with its detection result and, if the detector
    /// estimates them, the onset time of the slip it detected and the latest time its
    /// evidence supports slip (which extends the current interval's end, never the flag).
    pub fn observe(
        &mut self,
        t_s: f64,
        detected: bool,
        onset_s: Option<f64>,
        evidence_until_s: Option<f64>,
    ) {
        if let Some(e) = evidence_until_s.filter(|e| self.flagged && *e <= t_s) {
            self.evidence_s = self.evidence_s.max(e);
        }
        if detected {
            self.last_detection_s = t_s;
            self.evidence_s = self.evidence_s.max(t_s);
            if !self.flagged {
                self.flagged = true;
                self.flag_since_s = t_s;
                self.evidence_s = t_s;
                // an onset never reaches back into the previous interval
                let prev_end = self.report.intervals.last().map(|iv| iv[1]);
                let onset = onset_s.unwrap_or(t_s).min(t_s);
                self.start_s = prev_end.map(|e| onset.max(e)).unwrap_or(onset);
                self.report.events += 1;
            }
        } else if self.flagged && t_s - self.last_detection_s > self.hold_s {
            self.close(t_s);
        }
    }

    fn close(&mut self, end_s: f64) {
        self.flagged = false;
        self.report.flagged_s += end_s - self.flag_since_s;
        self.report.intervals.push([self.start_s, self.evidence_s]);
    }

    /// Whether slip is flagged now.
    pub fn is_flagged(&self) -> bool {
        self.flagged
    }

    /// Counts detector firings.
    pub fn count_detectors(&mut self, yaw: bool, steer: bool, front_rear: bool, nis: bool) {
        self.report.by_yaw_rate += yaw as u64;
        self.report.by_steering += steer as u64;
        self.report.by_front_rear += front_rear as u64;
        self.report.by_nis += nis as u64;
    }

    /// Counts a wheel message handled under slip.
    pub fn count(&mut self, inflated: bool, rejected: bool) {
        self.report.inflated += inflated as u64;
        self.report.rejected += rejected as u64;
    }

    /// The report; an open interval is closed at `now_s`.
    pub fn report(&self, now_s: f64) -> SlipReport {
        let mut r = self.report.clone();
        if self.flagged {
            r.flagged_s += now_s - self.flag_since_s;
            r.intervals.push([self.start_s, self.evidence_s]);
        }
        r
    }
}

/// Two-sided CUSUM on the drive-axle minus free-axle distance per epoch (module docs).
#[derive(Debug, Clone, Default)]
pub struct FrontRearCusum {
    up: f64,
    down: f64,
    up_since_s: f64,
    down_since_s: f64,
    /// Since the last alarm, on the side that raised it, while its sum has not returned to
    /// zero: the largest sum and its time.
    peak: f64,
    peak_s: Option<f64>,
    continuing: bool,
    /// The side of the last alarm: +1 spin, −1 lock, 0 none yet.
    side: i8,
    /// The previous epoch (where this epoch's distances began).
    last_t_s: Option<f64>,
}

impl FrontRearCusum {
    /// One epoch at `t_s`: rear and front distances `d_r`, `d_f` (m, ≥ 0) since the previous
    /// epoch, slip noise `k` (m), design slip ratio `kappa0` and threshold `h`. Returns the
    /// estimated onset time when an alarm is raised. Both distances zero (standstill)
    /// restarts both sums.
    pub fn update(
        &mut self,
        t_s: f64,
        d_r: f64,
        d_f: f64,
        k: f64,
        kappa0: f64,
        h: f64,
    ) -> Option<f64> {
        let d = 0.5 * (d_r + d_f);
        if d == 0.0 {
            // standing still: nothing can slip, and an onset must not reach back past it
            *self = Self::default();
            return None;
        }
        let x = d_r - d_f;
        let gain = kappa0 / k.max(1e-12);
        let half = 0.5 * kappa0 * d;
        // a run that starts now started at the beginning of this epoch's distances
        let epoch_start = self.last_t_s.unwrap_or(t_s);
        self.last_t_s = Some(t_s);
        if self.up == 0.0 {
            self.up_since_s = epoch_start;
        }
        if self.down == 0.0 {
            self.down_since_s = epoch_start;
        }
        self.up = (self.up + gain * (x - half)).max(0.0);
        self.down = (self.down + gain * (-x - half)).max(0.0);
        let mut onset = None;
        if self.up > h {
            onset = Some(self.up_since_s);
            self.up = 0.0;
            self.side = 1;
        }
        if self.down > h {
            onset = Some(onset.map_or(self.down_since_s, |o: f64| o.min(self.down_since_s)));
            self.down = 0.0;
            self.side = -1;
        }
        if onset.is_some() {
            self.peak = 0.0;
            self.peak_s = Some(t_s);
            self.continuing = true;
        } else if self.continuing {
            let sum = match self.side {
                1 => self.up,
                -1 => self.down,
                _ => 0.0,
            };
            if sum == 0.0 {
                self.continuing = false; // the run after the alarm ended: the slip is over
            } else if sum > self.peak {
                self.peak = sum;
                self.peak_s = Some(t_s);
            }
        }
        onset
    }

    /// End estimate of the slip last alarmed: the time the sum of its side peaked after the
    /// alarm, before it next returned to zero (still rising evidence means the slip went on);
    /// `None` before any alarm.
    pub fn evidence_until_s(&self) -> Option<f64> {
        self.peak_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cusum_onset_and_delay_match_the_drift() {
        // Noise-free increments: 1 m/s at 50 Hz (d = 0.02 m per epoch), k = 5e-4, κ₀ = 0.05,
        // h = 8. Before t = 1 s no slip: S stays 0. From t = 1 s the rear runs 20 % ahead:
        // x = 0.004, d = (0.024 + 0.02)/2 = 0.022, LLR = (0.05/5e-4)(0.004 − 0.025·0.022)
        // = 0.345 per epoch, so the alarm comes on the ⌈8/0.345⌉ = 24th slipping epoch
        // (t = 1.48 s), with the onset where the run began (t = 1.0 s).
        let mut c = FrontRearCusum::default();
        let mut alarm = None;
        for i in 1..=200 {
            let t = i as f64 * 0.02;
            let slip = if t > 1.0 + 1e-9 { 0.2 } else { 0.0 };
            let d_f = 0.02;
            if let Some(onset) = c.update(t, d_f * (1.0 + slip), d_f, 5e-4, 0.05, 8.0) {
                alarm.get_or_insert((t, onset));
            }
        }
        let (t_alarm, onset) = alarm.expect("alarm");
        assert!((onset - 1.0).abs() < 1e-9, "onset {onset}");
        assert!(
            (t_alarm - (1.0 + 24.0 * 0.02)).abs() < 1e-9,
            "alarm at {t_alarm}"
        );
        // a locked rear (d_r = 0) alarms on the down side within a few epochs
        let mut c = FrontRearCusum::default();
        let n = (1..=50)
            .position(|i| {
                c.update(i as f64 * 0.02, 0.0, 0.02, 5e-4, 0.05, 8.0)
                    .is_some()
            })
            .expect("lock alarm");
        // x = −0.02, d = 0.01: LLR per epoch = 100·(0.02 − 0.00025) = 1.975, alarm on the 5th
        assert_eq!(n + 1, 5);
    }

    #[test]
    fn hysteresis_counts_one_event_per_burst() {
        let cfg = SlipConfig {
            hold_s: 0.31,
            ..SlipConfig::default()
        };
        let mut d = SlipDetector::new(&cfg);
        // 50 Hz epochs; detections at 1.00–1.20 s and again at 1.40 s (inside the hold),
        // then a separate burst at 3.0 s.
        for i in 0..250 {
            let t = i as f64 * 0.02;
            let det =
                (1.0..=1.2001).contains(&t) || (t - 1.4).abs() < 1e-9 || (t - 3.0).abs() < 1e-9;
            d.observe(t, det, None, None);
        }
        let r = d.report(5.0);
        assert_eq!(r.events, 2);
        // the flag: 1.0 → first epoch more than 0.31 s after 1.4 (1.72); 3.0 → 3.32
        assert!(
            (r.flagged_s - (0.72 + 0.32)).abs() < 1e-9,
            "{}",
            r.flagged_s
        );
        // the slip intervals: first to last detection of each burst
        assert_eq!(r.intervals.len(), 2);
        assert!((r.intervals[0][0] - 1.0).abs() < 1e-9);
        assert!((r.intervals[0][1] - 1.4).abs() < 1e-9, "{:?}", r.intervals);
        assert!((r.intervals[1][0] - 3.0).abs() < 1e-9 && (r.intervals[1][1] - 3.0).abs() < 1e-9);
        // an onset estimate moves the start back, but not into the previous interval
        let mut d = SlipDetector::new(&cfg);
        d.observe(1.0, true, Some(0.5), None);
        d.observe(1.2, false, None, Some(1.1)); // evidence went on to 1.1 s
        d.observe(2.0, false, None, Some(1.1));
        d.observe(2.1, true, Some(0.2), None);
        let r = d.report(2.2);
        assert_eq!(r.intervals, vec![[0.5, 1.1], [1.1, 2.1]]);
    }
}
