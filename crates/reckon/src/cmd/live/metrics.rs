//! What `reckon node` measures about itself: the latency from an input's arrival to the
//! first published estimate that includes it (an estimate stamped at or after the input's
//! stamp), and the process's CPU time.

use std::time::Instant;

/// Inputs waiting for an output, and the latencies measured.
#[derive(Default)]
pub(crate) struct Latency {
    waiting: Vec<(i64, Instant)>,
    samples_ms: Vec<f64>,
}

/// At most this many inputs wait (an input stamped in the future would otherwise pile up).
const MAX_WAITING: usize = 10_000;
/// At most this many latencies are kept (about 3 h at 100 Hz).
const MAX_SAMPLES: usize = 1_000_000;

impl Latency {
    /// An input stamped `stamp_ns` arrived at `at`.
    pub(crate) fn arrived(&mut self, stamp_ns: i64, at: Instant) {
        if self.waiting.len() < MAX_WAITING {
            self.waiting.push((stamp_ns, at));
        }
    }

    /// An estimate stamped `stamp_ns` went out at `at`: every input stamped at or before it
    /// is now included.
    pub(crate) fn published(&mut self, stamp_ns: i64, at: Instant) {
        let samples = &mut self.samples_ms;
        self.waiting.retain(|(s, t)| {
            if *s <= stamp_ns {
                if samples.len() < MAX_SAMPLES {
                    samples.push(at.duration_since(*t).as_secs_f64() * 1e3);
                }
                false
            } else {
                true
            }
        });
    }

    /// (count, p50, p99, max) in milliseconds; None without samples.
    pub(crate) fn summary(&self) -> Option<(usize, f64, f64, f64)> {
        if self.samples_ms.is_empty() {
            return None;
        }
        let mut v = self.samples_ms.clone();
        v.sort_by(f64::total_cmp);
        let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        Some((v.len(), q(0.5), q(0.99), v[v.len() - 1]))
    }
}

/// CPU time (user + system, all threads) this process used so far, in seconds, from
/// `/proc/self/stat` (Linux; None elsewhere). Clock ticks are 100 per second on Linux.
pub(crate) fn process_cpu_s() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    // fields after the parenthesised command name; utime and stime are fields 14 and 15
    let rest = s.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    Some((utime + stime) / 100.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn latency_counts_each_input_once_at_the_first_estimate_covering_it() {
        let t0 = Instant::now();
        let mut l = Latency::default();
        l.arrived(10, t0);
        l.arrived(30, t0 + Duration::from_millis(5));
        l.published(20, t0 + Duration::from_millis(8)); // covers stamp 10 only: 8 ms
        l.published(40, t0 + Duration::from_millis(25)); // covers 30: 20 ms
        l.published(50, t0 + Duration::from_millis(40)); // nothing left
        let (n, p50, _p99, max) = l.summary().unwrap();
        assert_eq!(n, 2);
        assert!((max - 20.0).abs() < 1e-9);
        assert!((p50 - 20.0).abs() < 1e-9 || (p50 - 8.0).abs() < 1e-9);
        assert!(process_cpu_s().is_some());
    }
}
