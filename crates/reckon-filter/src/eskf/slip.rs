//! Slip flagging with hysteresis: a detection (wheel NIS above the gate, front/rear rim-speed
//! disagreement) raises the flag; it drops `hold_s` after the last detection. Each rising
//! edge is one slip event; the flagged intervals are kept for scoring against the truth.

use serde::Serialize;

use super::config::SlipConfig;

/// Slip events and flagged time, as reported in the summary.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct SlipReport {
    /// Number of slip events (rising edges of the flag).
    pub events: u32,
    /// Total flagged time (s).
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
    /// Flagged intervals `[start_s, end_s]` (recording time, seconds).
    pub intervals: Vec<[f64; 2]>,
}

/// The flag state machine.
#[derive(Debug, Clone)]
pub struct SlipDetector {
    hold_s: f64,
    flagged: bool,
    start_s: f64,
    last_detection_s: f64,
    report: SlipReport,
}

impl SlipDetector {
    pub fn new(cfg: &SlipConfig) -> Self {
        Self {
            hold_s: cfg.hold_s.max(0.0),
            flagged: false,
            start_s: 0.0,
            last_detection_s: f64::NEG_INFINITY,
            report: SlipReport::default(),
        }
    }

    /// Feeds one wheel epoch at time `t_s` with its detection result.
    pub fn observe(&mut self, t_s: f64, detected: bool) {
        if detected {
            self.last_detection_s = t_s;
            if !self.flagged {
                self.flagged = true;
                self.start_s = t_s;
                self.report.events += 1;
            }
        } else if self.flagged && t_s - self.last_detection_s > self.hold_s {
            self.close(t_s);
        }
    }

    fn close(&mut self, end_s: f64) {
        self.flagged = false;
        self.report.flagged_s += end_s - self.start_s;
        self.report.intervals.push([self.start_s, end_s]);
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
            r.flagged_s += now_s - self.start_s;
            r.intervals.push([self.start_s, now_s]);
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
            d.observe(t, det);
        }
        let r = d.report(5.0);
        assert_eq!(r.events, 2);
        // first interval: 1.0 → first epoch more than 0.3 s after 1.4 (1.72); second 3.0 → 3.32.
        assert_eq!(r.intervals.len(), 2);
        assert!((r.intervals[0][0] - 1.0).abs() < 1e-9);
        assert!((r.intervals[0][1] - 1.72).abs() < 1e-9, "{:?}", r.intervals);
        assert!((r.intervals[1][1] - 3.32).abs() < 1e-9, "{:?}", r.intervals);
        assert!((r.flagged_s - (0.72 + 0.32)).abs() < 1e-9);
    }
}
