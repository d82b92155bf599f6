//! The node clock, as ROS 2 defines it: system time, or with `use_sim_time` the latest
//! `rosgraph_msgs/Clock` received on `/clock` (zero until the first one arrives).

use std::time::{SystemTime, UNIX_EPOCH};

/// System time or simulated time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeClock {
    System,
    /// Latest `/clock` value (ns), `None` before the first message.
    Sim(Option<i64>),
}

impl NodeClock {
    /// Nanoseconds since the epoch (system) or the last `/clock` value; `None` while sim
    /// time has not started.
    pub fn now_ns(&self) -> Option<i64> {
        match self {
            NodeClock::System => Some(system_now_ns()),
            NodeClock::Sim(t) => *t,
        }
    }

    /// A `/clock` message: sim time follows it (forward or back, as ROS does); ignored on
    /// the system clock.
    pub fn on_clock(&mut self, t_ns: i64) {
        if let NodeClock::Sim(t) = self {
            *t = Some(t_ns);
        }
    }
}

/// System time in nanoseconds since the Unix epoch.
pub fn system_now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_time_starts_at_the_first_clock_and_follows_it() {
        let mut c = NodeClock::Sim(None);
        assert_eq!(c.now_ns(), None);
        c.on_clock(5_000_000_000);
        assert_eq!(c.now_ns(), Some(5_000_000_000));
        c.on_clock(4_000_000_000);
        assert_eq!(c.now_ns(), Some(4_000_000_000));
        let mut s = NodeClock::System;
        s.on_clock(1);
        assert!(s.now_ns().unwrap() > 1_600_000_000_000_000_000);
    }
}
