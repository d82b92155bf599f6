//! Magnitudes the command line accepts, and the guard that keeps a replay's work proportional
//! to its recording.
//!
//! A replay's filter publishes every `1/frequency` s of recording time, also across a gap in
//! the recording, so its work follows the time span, not the data: one record 28 years after
//! the others (a corrupt stamp) would mean 2.6·10¹⁰ cycles at 30 Hz. [`SpanGuard`] refuses a
//! gap between consecutive records worth more than [`MAX_GAP_CYCLES`] cycles, naming the
//! record, and a whole replay worth more than [`MAX_TOTAL_CYCLES`].

use anyhow::{Result, bail};
use reckon_core::msg::Record;
use reckon_core::time::ns_to_s;
use std::path::{Path, PathBuf};

/// Most publish cycles across one gap between consecutive records (9.3 h at 30 Hz).
pub const MAX_GAP_CYCLES: i64 = 1_000_000;
/// Most publish cycles over a whole replay (38.6 days of recording at 30 Hz).
pub const MAX_TOTAL_CYCLES: i64 = 100_000_000;
/// Most measurements `reckon bench` runs (about a quarter of an hour for the UKF).
pub const MAX_BENCH_MEASUREMENTS: u64 = 1_000_000_000;
/// Checks comma-separated drift times given with `flag`: at most `reckon_core::limits`'s list
/// length, each a time as the shared table bounds it (finite, 0 to a year).
pub fn drift_times(flag: &str, times: &[f64]) -> Result<Vec<f64>> {
    reckon_core::limits::list_len(flag, times.len())?;
    for t in times {
        reckon_core::limits::span_s(flag, *t)?;
    }
    Ok(times.to_vec())
}

/// Checks a seed count: 1 to `reckon_core::limits::MAX_SEEDS`.
pub fn seeds(n: usize) -> Result<usize> {
    reckon_core::limits::seeds("--seeds", n as u64)?;
    Ok(n)
}

/// Human-readable length of a time span.
fn span_text(s: f64) -> String {
    const YEAR: f64 = 365.25 * 86400.0;
    if s >= YEAR {
        format!("{:.1} years", s / YEAR)
    } else if s >= 86400.0 {
        format!("{:.1} days", s / 86400.0)
    } else if s >= 3600.0 {
        format!("{:.1} h", s / 3600.0)
    } else {
        format!("{s:.3} s")
    }
}

/// Watches the log times of a replay (see the module docs).
pub struct SpanGuard {
    input: PathBuf,
    period_ns: i64,
    frequency_hz: f64,
    prev: Option<(i64, String)>,
    total: i64,
}

impl SpanGuard {
    /// A guard for a node publishing at `frequency_hz`.
    pub fn new(input: &Path, frequency_hz: f64) -> Self {
        SpanGuard {
            input: input.to_path_buf(),
            period_ns: ((1e9 / frequency_hz).round() as i64).max(1),
            frequency_hz,
            prev: None,
            total: 0,
        }
    }

    /// Checks the next record before the node sees it.
    pub fn check(&mut self, rec: &Record) -> Result<()> {
        self.check_at(rec.log_time_ns, &rec.topic)
    }

    /// Checks the next log time `t` (a record on `topic`, or a message passed over unread)
    /// before the node's clock moves to it.
    pub fn check_at(&mut self, t: i64, topic: &str) -> Result<()> {
        if let Some((prev, prev_topic)) = &self.prev {
            if t <= *prev {
                return Ok(()); // older records do not move the node's clock
            }
            let cycles = (t - prev) / self.period_ns;
            if cycles > MAX_GAP_CYCLES {
                bail!(
                    "{}: the record on {} at log time {:.3} s comes {} after the previous one \
                     ({} at {:.3} s): at frequency {} Hz the filter would run {cycles} publish \
                     cycles across the gap, more than the {MAX_GAP_CYCLES} allowed (a corrupt \
                     stamp or a clock jump: fix or cut the recording)",
                    self.input.display(),
                    topic,
                    ns_to_s(t),
                    span_text(ns_to_s(t - prev)),
                    prev_topic,
                    ns_to_s(*prev),
                    self.frequency_hz
                );
            }
            self.total += cycles;
            if self.total > MAX_TOTAL_CYCLES {
                bail!(
                    "{}: at the record on {} at log time {:.3} s the replay reaches {} publish \
                     cycles at frequency {} Hz, more than the {MAX_TOTAL_CYCLES} allowed (split \
                     the recording)",
                    self.input.display(),
                    topic,
                    ns_to_s(t),
                    self.total,
                    self.frequency_hz
                );
            }
        }
        // the previous topic's name is kept in place (no new string per record)
        match &mut self.prev {
            Some((prev, prev_topic)) => {
                *prev = t;
                if prev_topic != topic {
                    prev_topic.clear();
                    prev_topic.push_str(topic);
                }
            }
            None => self.prev = Some((t, topic.to_string())),
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use reckon_core::msg::{Message, Twist};

    fn rec(topic: &str, t_ns: i64) -> Record {
        Record {
            topic: topic.into(),
            log_time_ns: t_ns,
            msg: Message::Twist(Twist::default()),
        }
    }

    #[test]
    fn a_gap_worth_more_cycles_than_allowed_is_refused_naming_the_record() {
        let mut g = SpanGuard::new(Path::new("r.mcap"), 30.0);
        g.check(&rec("/a", 0)).unwrap();
        // 1e6 cycles at 30 Hz = 33 333.33 s: just allowed
        g.check(&rec("/a", 33_333_000_000_000)).unwrap();
        let year = 365.25 * 86400.0;
        let t = 33_333_000_000_000 + (28.0 * year * 1e9) as i64;
        let e = g.check(&rec("/imu", t)).unwrap_err().to_string();
        assert!(
            e.contains("/imu") && e.contains("28.0 years") && e.contains("r.mcap"),
            "{e}"
        );
    }

    #[test]
    fn issue16_the_gap_error_names_the_record_before_it_after_topics_changed() {
        // the previous topic is kept in one reused string: it must follow every record
        let mut g = SpanGuard::new(Path::new("r.mcap"), 1.0);
        g.check(&rec("/imu", 0)).unwrap();
        g.check(&rec("/odometry/wheel", 1_000_000_000)).unwrap();
        g.check(&rec("/gps", 2_000_000_000)).unwrap();
        // 2e6 s at 1 Hz: 2e6 cycles, over the 1e6 allowed
        let e = g
            .check(&rec("/imu", 2_000_002_000_000_000))
            .unwrap_err()
            .to_string();
        assert!(e.contains("(/gps at 2.000 s)"), "{e}");
    }

    #[test]
    fn records_going_back_cost_nothing() {
        let mut g = SpanGuard::new(Path::new("r"), 1e3);
        g.check(&rec("/a", 10_000_000_000)).unwrap();
        g.check(&rec("/a", 0)).unwrap();
        assert_eq!(g.total, 0);
    }

    #[test]
    fn drift_times_must_be_finite_and_not_negative() {
        assert!(drift_times("--drift-times", &[5.0, 0.0]).is_ok());
        let e = drift_times("--drift-times", &[5.0, f64::NAN])
            .unwrap_err()
            .to_string();
        assert!(e.contains("NaN"), "{e}");
        assert!(drift_times("--drift-times", &[f64::INFINITY]).is_err());
        assert!(drift_times("--drift-times", &[-1.0]).is_err());
    }
}
