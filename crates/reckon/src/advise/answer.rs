//! The answer: the cheapest configuration meeting every requirement, the cost/accuracy
//! Pareto frontier, the longest outage per sensor set, one sentence, and the JSON.
//!
//! A configuration's *score* is `max over requirements of statistic / bound` (≤ 1: it meets
//! them all; a missing statistic scores +∞). It *meets* the requirements when it ran every
//! seed and its score is ≤ 1. The choice is the meeting configuration of lowest cost (ties:
//! lower score, then lower id). The frontier holds every configuration that no other beats
//! on both cost and score: in order of (cost, score, id), each one whose score is below all
//! before it. So the choice is on the frontier and every cheaper frontier entry fails.
//! Stopped configurations enter with the statistics of the seeds they ran (always over the
//! bound, see the stopping rule).

use super::racing::Outcome;
use super::requirement::{Metric, Requirement, metrics_of};
use super::shard::Part;
use crate::study::fmt_m;
use serde_json::{Value, json};
use std::collections::BTreeMap;

/// The answer over a whole run.
#[derive(Debug, Clone)]
pub struct Answer {
    /// The run's requirements, parsed from its header.
    pub requirements: Vec<Requirement>,
    /// The distinct metrics of the requirements, in the order of each outcome's `metrics`.
    pub metrics: Vec<Metric>,
    /// Seeds asked per configuration (a configuration that ran fewer stopped early).
    pub seeds: usize,
    /// Currency of the costs (the price table's `currency`, e.g. "USD").
    pub currency: String,
    /// Indices into `outcomes`.
    pub choice: Option<usize>,
    /// The Pareto frontier: indices into `outcomes`, in order of (cost, score, id).
    pub frontier: Vec<usize>,
    /// Per sensor set (full name), the longest outage (s) any of its configurations kept
    /// within every drift requirement's bound.
    pub max_outage_s: BTreeMap<String, f64>,
    /// The answer in one sentence: the choice, or the closest configuration when none meets.
    pub sentence: String,
}

fn stat_of(req: &Requirement, metrics: &[Metric], o: &Outcome) -> Option<f64> {
    let m = metrics.iter().position(|m| *m == req.metric)?;
    o.metrics.get(m)?.get(req.statistic)
}

/// `max statistic / bound` over the requirements (+∞ when one is missing).
pub fn score(reqs: &[Requirement], metrics: &[Metric], o: &Outcome) -> f64 {
    reqs.iter()
        .map(|r| stat_of(r, metrics, o).map_or(f64::INFINITY, |v| v / r.bound))
        .fold(0.0, f64::max)
}

/// Whether `o` ran all `seeds` and each requirement holds for its statistics.
pub fn meets(reqs: &[Requirement], metrics: &[Metric], seeds: usize, o: &Outcome) -> bool {
    o.seeds == seeds && reqs.iter().all(|r| r.holds(stat_of(r, metrics, o)))
}

fn order(a: (f64, f64, usize), b: (f64, f64, usize)) -> std::cmp::Ordering {
    a.0.total_cmp(&b.0)
        .then(a.1.total_cmp(&b.1))
        .then(a.2.cmp(&b.2))
}

fn fmt_num(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}

/// Hardware in words: "2 encoders of 1024 ticks/rev at 50 Hz, a steering-angle sensor, …".
pub fn describe_hardware(o: &Outcome) -> String {
    let d = &o.config;
    let mut parts = Vec::new();
    if let (Some(t), Some(r)) = (d.encoder_ticks_per_rev, d.encoder_rate_hz) {
        parts.push(format!(
            "{} encoders of {t} ticks/rev at {} Hz",
            d.encoders,
            fmt_num(r)
        ));
    }
    if d.steering_sensor {
        parts.push("a steering-angle sensor".to_string());
    }
    if let (Some(g), Some(r)) = (&d.imu_grade, d.imu_rate_hz) {
        let what = if d.sensors.contains("gyro") {
            "gyro"
        } else {
            "IMU"
        };
        parts.push(format!("{g} {what} at {} Hz", fmt_num(r)));
    }
    if let Some(r) = d.gnss_rate_hz {
        parts.push(format!("GNSS at {} Hz", fmt_num(r)));
    }
    parts.join(", ")
}

impl Answer {
    /// The answer over a (merged) run's outcomes; `currency` names the costs' currency. Fails
    /// when a requirement of the run's header does not parse.
    pub fn of(part: &Part, currency: &str) -> anyhow::Result<Answer> {
        let requirements = part
            .run
            .requirements
            .iter()
            .map(|r| Requirement::parse(r))
            .collect::<anyhow::Result<Vec<_>>>()?;
        let metrics = metrics_of(&requirements);
        let seeds = part.run.seeds;
        let os = &part.outcomes;
        let key = |i: usize| {
            (
                os[i].config.cost,
                score(&requirements, &metrics, &os[i]),
                os[i].id,
            )
        };
        let mut idx: Vec<usize> = (0..os.len()).collect();
        idx.sort_by(|&a, &b| order(key(a), key(b)));
        let mut frontier = Vec::new();
        let mut best = f64::INFINITY;
        for &i in &idx {
            let s = key(i).1;
            if s < best {
                frontier.push(i);
                best = s;
            }
        }
        let choice = idx
            .iter()
            .copied()
            .find(|&i| meets(&requirements, &metrics, seeds, &os[i]));
        let mut max_outage_s: BTreeMap<String, f64> = BTreeMap::new();
        for o in os {
            if let Some(l) = o.max_outage_s {
                let e = max_outage_s.entry(o.config.sensors.clone()).or_insert(l);
                *e = e.max(l);
            }
        }
        let mut a = Answer {
            requirements,
            metrics,
            seeds,
            currency: currency.to_string(),
            choice,
            frontier,
            max_outage_s,
            sentence: String::new(),
        };
        a.sentence = a.sentence_for(os);
        Ok(a)
    }

    fn stat_words(&self, o: &Outcome) -> String {
        self.requirements
            .iter()
            .map(|r| {
                let m = self
                    .metrics
                    .iter()
                    .position(|m| *m == r.metric)
                    .unwrap_or(0);
                let s = &o.metrics[m];
                let what = r.metric_label();
                let unit = r.metric.unit();
                let value = s.get(r.statistic).map_or("–".into(), fmt_m);
                match s.ci(r.statistic) {
                    Some([lo, hi]) => format!(
                        "{what} is {value} {unit} (95 % CI {}–{} {unit})",
                        fmt_m(lo),
                        fmt_m(hi)
                    ),
                    None => format!("{what} is {value} {unit}"),
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
    }

    fn sentence_for(&self, os: &[Outcome]) -> String {
        let reqs: Vec<String> = self.requirements.iter().map(|r| r.to_string()).collect();
        let reqs = reqs.join(" and ");
        match self.choice {
            Some(i) => {
                let o = &os[i];
                format!(
                    "The cheapest configuration meeting {reqs} is {} ({}) with the {} for {} {}: over {} seeds its {}.",
                    o.config.sensors,
                    describe_hardware(o),
                    o.config.filter.to_uppercase(),
                    fmt_num(o.config.cost),
                    self.currency,
                    o.seeds,
                    self.stat_words(o)
                )
            }
            None => {
                let closest = self.frontier.last().map(|&i| &os[i]);
                match closest {
                    Some(o) => format!(
                        "No configuration of the {} searched meets {reqs}; the closest is {} ({}) with the {} for {} {}: over {} seeds its {}.",
                        os.len(),
                        o.config.sensors,
                        describe_hardware(o),
                        o.config.filter.to_uppercase(),
                        fmt_num(o.config.cost),
                        self.currency,
                        o.seeds,
                        self.stat_words(o)
                    ),
                    None => format!(
                        "No configuration of the {} searched meets {reqs}.",
                        os.len()
                    ),
                }
            }
        }
    }

    /// One configuration as a JSON object.
    pub fn config_json(&self, o: &Outcome) -> Value {
        let mut v = serde_json::to_value(&o.config).expect("serializable");
        let obj = v.as_object_mut().expect("an object");
        let mut mean = serde_json::Map::new();
        let mut p95 = serde_json::Map::new();
        let mut ci = serde_json::Map::new();
        for (m, s) in self.metrics.iter().zip(&o.metrics) {
            match m {
                Metric::DriftAt { .. } => {
                    mean.insert(m.key(), json!(s.mean));
                    p95.insert(m.key(), json!(s.p95));
                    ci.insert(m.key(), json!({"mean": s.mean_ci95, "p95": s.p95_ci95}));
                }
                Metric::FinalErrorPercent => {
                    obj.insert(
                        "final_error_pct".into(),
                        json!({"mean": s.mean, "p95": s.p95, "ci95": {"mean": s.mean_ci95, "p95": s.p95_ci95}}),
                    );
                }
            }
        }
        obj.insert("mean_m".into(), Value::Object(mean));
        obj.insert("p95_m".into(), Value::Object(p95));
        obj.insert("ci95_m".into(), Value::Object(ci));
        obj.insert("seeds".into(), json!(o.seeds));
        obj.insert("stopped_early".into(), json!(o.stopped_early));
        obj.insert(
            "meets".into(),
            json!(meets(&self.requirements, &self.metrics, self.seeds, o)),
        );
        obj.insert("max_outage_s".into(), json!(o.max_outage_s));
        v
    }

    /// The whole answer as JSON (deterministic: no timings).
    pub fn to_json(&self, part: &Part) -> Value {
        let os = &part.outcomes;
        let reqs: Vec<Value> = self
            .requirements
            .iter()
            .map(|r| {
                let (metric, t) = match r.metric {
                    Metric::DriftAt { t_s } => ("drift", Some(t_s)),
                    Metric::FinalErrorPercent => ("final_error", None),
                };
                json!({"text": r.to_string(), "statistic": r.statistic.name(), "metric": metric,
                       "t_s": t, "bound": r.bound, "unit": r.metric.unit()})
            })
            .collect();
        let full_runs = part.run.configurations * part.run.seeds;
        json!({
            "answer": self.sentence,
            "scenario": part.run.scenario,
            "seeds": part.run.seeds,
            "base_seed": part.run.base_seed,
            "requirements": reqs,
            "currency": self.currency,
            "choice": self.choice.map(|i| self.config_json(&os[i])),
            "frontier": self.frontier.iter().map(|&i| self.config_json(&os[i])).collect::<Vec<_>>(),
            "max_outage_s": self.max_outage_s,
            "evaluated": os.len(),
            "effort": {
                "filter_runs": part.effort.filter_runs,
                "filter_runs_without_stopping": full_runs,
                "simulations": part.effort.simulations,
                "simulations_without_sharing": full_runs,
                "simulations_without_stopping": part.run.groups * part.run.seeds,
            },
        })
    }
}
