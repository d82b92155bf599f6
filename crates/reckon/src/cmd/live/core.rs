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
    Eskf {
        node: Box<EskfNode>,
        latest: Option<Estimate>,
        published_ns: Option<i64>,
        next_tick_ns: Option<i64>,
        period_ns: i64,
    },
}

impl Core {
    pub fn eskf(node: EskfNode, frequency: f64) -> Core {
        Core::Eskf {
            node: Box::new(node),
            latest: None,
            published_ns: None,
            next_tick_ns: None,
            period_ns: (1e9 / frequency).round().max(1.0) as i64,
        }
    }

    /// Feeds one record; returns what is published meanwhile.
    pub fn process(&mut self, rec: &Record) -> Vec<Estimate> {
        match self {
            Core::Rl(n) => n.process(rec),
            Core::Eskf { node, latest, .. } => {
                if let Some(e) = node.process(rec) {
                    *latest = Some(e.to_rl_estimate());
                }
                Vec::new()
            }
        }
    }

    /// Moves the node clock to `now_ns`; returns what its timer publishes meanwhile.
    pub fn advance(&mut self, now_ns: i64) -> Vec<Estimate> {
        match self {
            Core::Rl(n) => n.advance(now_ns),
            Core::Eskf {
                latest,
                published_ns,
                next_tick_ns,
                period_ns,
                ..
            } => {
                let due = match next_tick_ns {
                    None => {
                        *next_tick_ns = Some(now_ns + *period_ns);
                        false
                    }
                    Some(t) if now_ns >= *t => {
                        // one publication per tick, skipping ticks missed while idle
                        let behind = (now_ns - *t) / *period_ns + 1;
                        *next_tick_ns = Some(*t + behind * *period_ns);
                        true
                    }
                    Some(_) => false,
                };
                match latest {
                    Some(e) if due && *published_ns != Some(e.stamp_ns) => {
                        *published_ns = Some(e.stamp_ns);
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
            Core::Eskf { node, .. } => node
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
            Core::Eskf { .. } => None,
        }
    }

    /// The rl node's warnings (the ESKF has none of its own).
    pub fn warnings(&self) -> Vec<String> {
        match self {
            Core::Rl(n) => n.warnings().to_vec(),
            Core::Eskf { .. } => Vec::new(),
        }
    }
}
