//! The history behind rl's `smooth_lagged_data` (docs/robot_localization.md §6.4): the filter states saved
//! after each measurement (one per distinct filter time) and the measurements fused, so that
//! a measurement arriving with a stamp older than the filter time can be fused in its place:
//! the filter goes back to the newest saved state at or before `t_old − 1 ns`, and every saved
//! measurement newer than that state is queued again and replayed in stamp order, with the
//! control command it was first fused under. When no saved state is that old (the history is
//! shorter than the lag), the oldest saved state is used. Each cycle drops what is older than
//! `t_filter − history_length`.

use crate::measurement::Measurement;
use crate::state::{StateCovariance, StateVector};
use std::collections::VecDeque;

/// A control command and the time it was received (the node's `cmd_vel` state).
pub(crate) type Command = ([f64; 6], Option<i64>);

/// The filter after the measurements up to `t_ns`.
#[derive(Debug, Clone)]
pub(crate) struct SavedState {
    pub t_ns: i64,
    pub x: StateVector,
    pub p: StateCovariance,
}

/// A measurement as it was fused.
#[derive(Debug, Clone)]
pub(crate) struct FusedMeasurement {
    pub stamp_ns: i64,
    pub seq: u64,
    pub msg_id: u64,
    pub meas: Measurement,
    pub command: Command,
}

/// What [`History::revert`] hands back.
#[derive(Debug)]
pub(crate) struct Revert {
    pub state: SavedState,
    /// The measurements to fuse again (oldest first).
    pub replay: Vec<FusedMeasurement>,
    /// No saved state was old enough; `state` is the oldest one.
    pub too_short: bool,
}

/// Saved states and measurements, oldest first.
#[derive(Debug, Default)]
pub(crate) struct History {
    states: VecDeque<SavedState>,
    measurements: VecDeque<FusedMeasurement>,
}

impl History {
    /// Saves the filter after a measurement; a state at the same time replaces the last one
    /// (so a saved state includes every measurement at its time).
    pub fn save(&mut self, s: SavedState) {
        if self.states.back().is_some_and(|b| b.t_ns == s.t_ns) {
            self.states.pop_back();
        }
        self.states.push_back(s);
    }

    pub fn record(&mut self, m: FusedMeasurement) {
        self.measurements.push_back(m);
    }

    /// Goes back to the newest state at or before `t_ns` (or the oldest one), dropping the
    /// newer states and handing back the measurements newer than that state. `None` when
    /// nothing is saved.
    pub fn revert(&mut self, t_ns: i64) -> Option<Revert> {
        let oldest = self.states.front()?.t_ns;
        let too_short = oldest > t_ns;
        while self.states.len() > 1 && self.states.back().is_some_and(|s| s.t_ns > t_ns) {
            self.states.pop_back();
        }
        let state = self.states.back()?.clone();
        let mut replay = Vec::new();
        while self
            .measurements
            .back()
            .is_some_and(|m| m.stamp_ns > state.t_ns)
        {
            replay.extend(self.measurements.pop_back());
        }
        replay.reverse();
        Some(Revert {
            state,
            replay,
            too_short,
        })
    }

    /// Drops states and measurements older than `t_ns`, keeping the newest state.
    pub fn prune(&mut self, t_ns: i64) {
        while self.states.len() > 1 && self.states.front().is_some_and(|s| s.t_ns < t_ns) {
            self.states.pop_front();
        }
        while self.measurements.front().is_some_and(|m| m.stamp_ns < t_ns) {
            self.measurements.pop_front();
        }
    }

    /// (saved states, saved measurements).
    #[cfg(test)]
    pub fn len(&self) -> (usize, usize) {
        (self.states.len(), self.measurements.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(t: i64) -> SavedState {
        let mut x = StateVector::zeros();
        x[0] = t as f64;
        SavedState {
            t_ns: t,
            x,
            p: StateCovariance::identity(),
        }
    }

    fn meas(t: i64, seq: u64) -> FusedMeasurement {
        FusedMeasurement {
            stamp_ns: t,
            seq,
            msg_id: seq,
            meas: Measurement::new(),
            command: ([0.0; 6], None),
        }
    }

    fn history(ts: &[i64]) -> History {
        let mut h = History::default();
        for (k, &t) in ts.iter().enumerate() {
            h.record(meas(t, k as u64));
            h.save(state(t));
        }
        h
    }

    #[test]
    fn revert_picks_the_newest_state_before_the_lag_and_replays_the_rest() {
        let mut h = history(&[10, 20, 30, 40]);
        let r = h.revert(24).unwrap();
        assert_eq!(r.state.t_ns, 20);
        assert!(!r.too_short);
        let stamps: Vec<i64> = r.replay.iter().map(|m| m.stamp_ns).collect();
        assert_eq!(stamps, [30, 40]);
        assert_eq!(h.len(), (2, 2));
        // a state exactly at the target is kept
        let r = h.revert(20).unwrap();
        assert_eq!((r.state.t_ns, r.replay.len()), (20, 0));
    }

    #[test]
    fn equal_stamps_keep_one_state_that_includes_both() {
        let mut h = history(&[10, 20, 20, 30]);
        assert_eq!(h.len(), (3, 4));
        let r = h.revert(25).unwrap();
        assert_eq!(r.state.t_ns, 20);
        assert_eq!(r.replay.iter().map(|m| m.seq).collect::<Vec<_>>(), [3]);
    }

    #[test]
    fn a_lag_beyond_the_history_falls_back_to_the_oldest_state() {
        let mut h = history(&[10, 20]);
        let r = h.revert(5).unwrap();
        assert!(r.too_short);
        assert_eq!(r.state.t_ns, 10);
        assert_eq!(
            r.replay.iter().map(|m| m.stamp_ns).collect::<Vec<_>>(),
            [20]
        );
        assert!(History::default().revert(5).is_none());
    }

    #[test]
    fn prune_drops_the_old_part_but_keeps_a_state() {
        let mut h = history(&[10, 20, 30]);
        h.prune(25);
        assert_eq!(h.len(), (1, 1));
        h.prune(100);
        assert_eq!(h.len(), (1, 0));
    }
}
