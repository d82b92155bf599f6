//! The filter behind `reckon node`: robot_localization's loop (`reckon_filter::Node`, EKF or
//! UKF) or the ESKF node — the very types `reckon fuse` drives from a recording, here fed
//! records built from subscriptions. rl's node publishes on its own timer
//! (`Node::advance`); the ESKF estimates after each input, so live its latest estimate is
//! published on a timer of the same `frequency`.

use reckon_core::msg::Record;
use reckon_filter::eskf::EskfNode;
use reckon_filter::{Estimate, InputCounts, Node};
use std::collections::BTreeMap;

pub enum Core {
    Rl(Box<Node>),
    Eskf(Box<EskfLive>),
}

/// The ESKF node with the timer that publishes its latest estimate.
pub struct EskfLive {
    pub node: EskfNode,
    latest: Option<Estimate>,
    published_ns: Option<i64>,
    next_tick_ns: Option<i64>,
    period_ns: i64,
}

impl Core {
    pub fn eskf(node: EskfNode, frequency: f64) -> Core {
        Core::Eskf(Box::new(EskfLive {
            node,
            latest: None,
            published_ns: None,
            next_tick_ns: None,
            period_ns: (1e9 / frequency).round().max(1.0) as i64,
        }))
    }

    /// Feeds one record; returns what is published meanwhile.
    pub fn process(&mut self, rec: &Record) -> Vec<Estimate> {
        match self {
            Core::Rl(n) => n.process(rec),
            Core::Eskf(l) => {
                if let Some(e) = l.node.process(rec) {
                    l.latest = Some(e.to_rl_estimate());
                }
                Vec::new()
            }
        }
    }

    /// Moves the node clock to `now_ns`; returns what its timer publishes meanwhile.
    pub fn advance(&mut self, now_ns: i64) -> Vec<Estimate> {
        match self {
            Core::Rl(n) => n.advance(now_ns),
            Core::Eskf(l) => {
                let due = match l.next_tick_ns {
                    None => {
                        l.next_tick_ns = Some(now_ns + l.period_ns);
                        false
                    }
                    Some(t) if now_ns >= t => {
                        // one publication per tick, skipping ticks missed while idle
                        let behind = (now_ns - t) / l.period_ns + 1;
                        l.next_tick_ns = Some(t + behind * l.period_ns);
                        true
                    }
                    Some(_) => false,
                };
                match &l.latest {
                    Some(e) if due && l.published_ns != Some(e.stamp_ns) => {
                        l.published_ns = Some(e.stamp_ns);
                        vec![e.clone()]
                    }
                    _ => Vec::new(),
                }
            }
        }
    }

    /// Per-topic input counts (used, rejected, skipped), as `fuse --json` reports them.
    pub fn inputs(&self) -> BTreeMap<String, [u64; 3]> {
        match self {
            Core::Rl(n) => n
                .inputs()
                .iter()
                .map(|(t, c)| (t.clone(), [c.used, c.rejected, c.skipped]))
                .collect(),
            Core::Eskf(l) => l
                .node
                .summary()
                .inputs
                .iter()
                .map(|(t, c)| (t.clone(), [c.used, c.rejected, c.skipped]))
                .collect(),
        }
    }

    /// The rl node's per-topic counts with skip reasons (None for the ESKF).
    pub fn rl_inputs(&self) -> Option<&BTreeMap<String, InputCounts>> {
        match self {
            Core::Rl(n) => Some(n.inputs()),
            Core::Eskf(_) => None,
        }
    }

    /// The rl node's warnings (the ESKF has none of its own).
    pub fn warnings(&self) -> Vec<String> {
        match self {
            Core::Rl(n) => n.warnings().to_vec(),
            Core::Eskf(_) => Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use reckon_filter::eskf::EskfConfig;

    #[test]
    fn eskf_timer_publishes_each_new_estimate_once_per_period() {
        let cfg = EskfConfig::default();
        let mut core = Core::eskf(EskfNode::new(cfg), 10.0);
        assert!(core.advance(0).is_empty(), "first call starts the timer");
        let Core::Eskf(l) = &mut core else { panic!() };
        let mut e = Estimate {
            stamp_ns: 50_000_000,
            state: reckon_filter::StateVector::zeros(),
            covariance: reckon_filter::StateCovariance::identity(),
        };
        l.latest = Some(e.clone());
        assert!(
            core.advance(99_000_000).is_empty(),
            "tick at 100 ms not yet due"
        );
        assert_eq!(core.advance(100_000_000).len(), 1);
        assert!(
            core.advance(250_000_000).is_empty(),
            "same estimate again: nothing"
        );
        e.stamp_ns = 260_000_000;
        let Core::Eskf(l) = &mut core else { panic!() };
        l.latest = Some(e);
        // ticks at 200 ms (passed at 250) and 300 ms
        assert!(core.advance(299_000_000).is_empty());
        assert_eq!(core.advance(300_000_000).len(), 1);
    }
}
