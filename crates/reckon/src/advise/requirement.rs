//! Accuracy requirements: the text a user writes after `--require`, parsed into a typed form.
//!
//! Grammar (case-insensitive, `≤` accepted for `<=`):
//! - `p95|mean drift at T s <= X m`: the 95th percentile (numpy's linear interpolation) or
//!   the mean over seeds of the horizontal error `T` seconds after dead reckoning starts;
//! - `[p95|mean] final error <= X %`: the horizontal error at the end of dead reckoning as a
//!   percentage of the distance driven since it started; without a statistic, the mean.

use anyhow::{Result, bail};
use std::fmt;

/// Which statistic over seeds a requirement bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Statistic {
    /// The mean over seeds.
    Mean,
    /// The 95th percentile over seeds (numpy's linear interpolation).
    P95,
}

impl Statistic {
    /// The statistic as a requirement writes it: `mean` or `p95`.
    pub fn name(self) -> &'static str {
        match self {
            Statistic::Mean => "mean",
            Statistic::P95 => "p95",
        }
    }
}

/// What one run measures for a requirement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Metric {
    /// Horizontal error `t_s` seconds after dead reckoning starts, m.
    DriftAt {
        /// Seconds after dead reckoning starts.
        t_s: f64,
    },
    /// Horizontal error at the end of dead reckoning, % of the distance driven.
    FinalErrorPercent,
}

impl Metric {
    /// JSON key of the metric: the drift time ("30") or "final_error_pct".
    pub fn key(&self) -> String {
        match self {
            Metric::DriftAt { t_s } => crate::fusion::time_key(*t_s),
            Metric::FinalErrorPercent => "final_error_pct".into(),
        }
    }

    /// The metric's unit: `m` (drift) or `%` (final error).
    pub fn unit(&self) -> &'static str {
        match self {
            Metric::DriftAt { .. } => "m",
            Metric::FinalErrorPercent => "%",
        }
    }
}

/// One parsed requirement: `statistic(metric) <= bound`.
#[derive(Debug, Clone, PartialEq)]
pub struct Requirement {
    /// The statistic over seeds that is bounded.
    pub statistic: Statistic,
    /// What each run measures.
    pub metric: Metric,
    /// The largest allowed value, in the metric's unit (m or %); finite and > 0.
    pub bound: f64,
}

impl fmt::Display for Requirement {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.metric {
            Metric::DriftAt { t_s } => write!(
                f,
                "{} drift at {} s <= {} m",
                self.statistic.name(),
                crate::fusion::time_key(t_s),
                self.bound
            ),
            Metric::FinalErrorPercent => write!(
                f,
                "{} final error <= {} %",
                self.statistic.name(),
                self.bound
            ),
        }
    }
}

const GRAMMAR: &str = "expected `p95|mean drift at T s <= X m` or `[p95|mean] final error <= X %`";

fn number(text: &str, what: &str, word: &str) -> Result<f64> {
    let v: f64 = word
        .parse()
        .map_err(|_| anyhow::anyhow!("requirement `{text}`: {what} `{word}` is not a number"))?;
    if !(v.is_finite() && v > 0.0) {
        bail!("requirement `{text}`: {what} {word} must be a finite number > 0");
    }
    Ok(v)
}

/// Splits a number glued to its unit ("30s", "0.5m", "2%").
fn tokens(text: &str) -> Vec<String> {
    let spaced = text
        .to_ascii_lowercase()
        .replace('≤', " <= ")
        .replace("<=", " <= ")
        .replace('%', " % ");
    let mut out = Vec::new();
    for w in spaced.split_whitespace() {
        let split = w
            .char_indices()
            .find(|(_, c)| c.is_ascii_alphabetic())
            .map(|(i, _)| i)
            .filter(|&i| i > 0 && w[..i].parse::<f64>().is_ok());
        match split {
            Some(i) => {
                out.push(w[..i].to_string());
                out.push(w[i..].to_string());
            }
            None => out.push(w.to_string()),
        }
    }
    out
}

impl Requirement {
    /// Parses one `--require` text.
    pub fn parse(text: &str) -> Result<Requirement> {
        let t = tokens(text);
        let w: Vec<&str> = t.iter().map(String::as_str).collect();
        let (statistic, rest) = match w.first() {
            Some(&"p95") => (Some(Statistic::P95), &w[1..]),
            Some(&"mean") => (Some(Statistic::Mean), &w[1..]),
            _ => (None, &w[..]),
        };
        match rest {
            ["drift", "at", t_s, "s", "<=", x, "m"] => {
                let Some(statistic) = statistic else {
                    bail!(
                        "requirement `{text}`: say which statistic, `p95 drift …` or `mean drift …`"
                    );
                };
                Ok(Requirement {
                    statistic,
                    metric: Metric::DriftAt {
                        t_s: number(text, "time", t_s)?,
                    },
                    bound: number(text, "bound", x)?,
                })
            }
            ["final", "error", "<=", x, "%"] => Ok(Requirement {
                statistic: statistic.unwrap_or(Statistic::Mean),
                metric: Metric::FinalErrorPercent,
                bound: number(text, "bound", x)?,
            }),
            _ => bail!("requirement `{text}`: {GRAMMAR}"),
        }
    }

    /// What is bounded, in words: "p95 drift at 30 s", "mean final error".
    pub fn metric_label(&self) -> String {
        match self.metric {
            Metric::DriftAt { t_s } => format!(
                "{} drift at {} s",
                self.statistic.name(),
                crate::fusion::time_key(t_s)
            ),
            Metric::FinalErrorPercent => format!("{} final error", self.statistic.name()),
        }
    }

    /// Does a value of the statistic meet the requirement? (`None`: not measured: no.)
    pub fn holds(&self, value: Option<f64>) -> bool {
        value.is_some_and(|v| v <= self.bound)
    }
}

/// The distinct metrics of a list of requirements, in first-mention order.
pub fn metrics_of(requirements: &[Requirement]) -> Vec<Metric> {
    let mut out: Vec<Metric> = Vec::new();
    for r in requirements {
        if !out.contains(&r.metric) {
            out.push(r.metric);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_issue_examples() {
        let r = Requirement::parse("p95 drift at 30 s <= 0.5 m").expect("valid");
        assert_eq!(r.statistic, Statistic::P95);
        assert_eq!(r.metric, Metric::DriftAt { t_s: 30.0 });
        assert_eq!(r.bound, 0.5);
        assert_eq!(r.to_string(), "p95 drift at 30 s <= 0.5 m");
        let r = Requirement::parse("Mean drift at 2.5s ≤ 1m").expect("valid");
        assert_eq!(
            (r.statistic, r.metric, r.bound),
            (Statistic::Mean, Metric::DriftAt { t_s: 2.5 }, 1.0)
        );
        let r = Requirement::parse("final error <= 2 %").expect("valid");
        assert_eq!(
            (r.statistic, r.metric, r.bound),
            (Statistic::Mean, Metric::FinalErrorPercent, 2.0)
        );
        assert_eq!(r.to_string(), "mean final error <= 2 %");
        let r = Requirement::parse("p95 final error <= 1.5%").expect("valid");
        assert_eq!(r.statistic, Statistic::P95);
    }

    #[test]
    fn rejects_bad_text_with_a_reason() {
        let e = |s: &str| Requirement::parse(s).unwrap_err().to_string();
        assert!(e("drift at 30 s <= 0.5 m").contains("which statistic"));
        assert!(e("p95 drift at x s <= 0.5 m").contains("time `x` is not a number"));
        assert!(e("p95 drift at 30 s <= -1 m").contains("must be a finite number > 0"));
        assert!(e("p95 drift at 30 s <= inf m").contains("> 0"));
        assert!(e("p95 drift at 30 s >= 0.5 m").contains("expected"));
        assert!(e("p95 drift at 30 min <= 0.5 m").contains("expected"));
    }

    #[test]
    fn holds_is_inclusive_and_none_fails() {
        let r = Requirement::parse("p95 drift at 30 s <= 0.5 m").expect("valid");
        assert!(r.holds(Some(0.5)));
        assert!(!r.holds(Some(0.500001)));
        assert!(!r.holds(None));
    }

    #[test]
    fn metrics_are_distinct_in_order() {
        let rs: Vec<Requirement> = [
            "p95 drift at 30 s <= 0.5 m",
            "mean drift at 30 s <= 0.2 m",
            "final error <= 1 %",
        ]
        .iter()
        .map(|s| Requirement::parse(s).expect("valid"))
        .collect();
        assert_eq!(
            metrics_of(&rs),
            vec![Metric::DriftAt { t_s: 30.0 }, Metric::FinalErrorPercent]
        );
    }
}
