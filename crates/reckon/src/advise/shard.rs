//! Sharding and merging: `--shard K/N` races the hardware groups `g` with `g mod N = K`
//! (groups in hardware order) and writes a part file; `reckon merge` checks that the parts
//! come from the same run (same scenario, space, costs, requirements, seeds) and together
//! cover shards 0…N−1 exactly once, then joins their outcomes. Each configuration's result
//! depends only on its own seeds, so the joined outcomes — and the answer computed from them
//! — are the single run's, byte for byte.

use super::racing::{Effort, Outcome};
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The part-file format tag.
pub const FORMAT: &str = "reckon-advise-part/1";

/// A slice `index` of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parses `K/N` (0 ≤ K < N).
    pub fn parse(text: &str) -> Result<Shard> {
        let (k, n) = text
            .split_once('/')
            .with_context(|| format!("--shard `{text}`: expected K/N, e.g. 0/4"))?;
        let parse = |s: &str, what: &str| -> Result<usize> {
            s.trim()
                .parse()
                .with_context(|| format!("--shard `{text}`: {what} `{s}` is not a whole number"))
        };
        let (index, count) = (parse(k, "K")?, parse(n, "N")?);
        if count == 0 || index >= count {
            bail!("--shard `{text}`: needs 0 ≤ K < N");
        }
        Ok(Shard { index, count })
    }

    pub fn takes(&self, group_index: usize) -> bool {
        group_index % self.count == self.index
    }
}

/// Everything that identifies a run (equal in every part of it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunHeader {
    pub scenario: String,
    /// The scenario file's text (built-in scenarios: their TOML).
    pub scenario_toml: String,
    pub requirements: Vec<String>,
    pub seeds: usize,
    pub base_seed: u64,
    pub min_seeds: usize,
    pub space_toml: String,
    pub costs_toml: String,
    /// Configurations in the whole space.
    pub configurations: usize,
    /// Hardware groups in the whole space.
    pub groups: usize,
}

/// One shard's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Part {
    pub format: String,
    pub run: RunHeader,
    pub shard: Shard,
    pub effort: Effort,
    pub outcomes: Vec<Outcome>,
}

impl Part {
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a part serializes")
    }

    pub fn read(path: &Path) -> Result<Part> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let part: Part = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a reckon advise part file", path.display()))?;
        if part.format != FORMAT {
            bail!(
                "{}: format `{}`, expected `{FORMAT}`",
                path.display(),
                part.format
            );
        }
        Ok(part)
    }
}

/// Joins parts into the whole run (a part 0/1 is returned as it is).
pub fn merge(parts: Vec<(String, Part)>) -> Result<Part> {
    let Some((first_name, first)) = parts.first().cloned() else {
        bail!("merge: no part files given");
    };
    let n = first.shard.count;
    let mut seen = vec![None::<String>; n];
    let mut outcomes = Vec::new();
    let mut effort = Effort::default();
    for (name, p) in parts {
        if p.run != first.run {
            bail!(
                "{name} is from a different run than {first_name} (scenario, space, costs, requirements or seeds differ)"
            );
        }
        if p.shard.count != n {
            bail!(
                "{name} is shard {}/{}, {first_name} is of {n} shards",
                p.shard.index,
                p.shard.count
            );
        }
        if let Some(other) = &seen[p.shard.index] {
            bail!("{name} and {other} are both shard {}/{n}", p.shard.index);
        }
        seen[p.shard.index] = Some(name);
        effort.filter_runs += p.effort.filter_runs;
        effort.simulations += p.effort.simulations;
        outcomes.extend(p.outcomes);
    }
    let missing: Vec<String> = seen
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(i, _)| format!("{i}/{n}"))
        .collect();
    if !missing.is_empty() {
        bail!("merge: shard(s) {} missing", missing.join(", "));
    }
    outcomes.sort_by_key(|o| o.id);
    if outcomes.len() != first.run.configurations
        || outcomes.iter().enumerate().any(|(i, o)| o.id != i)
    {
        bail!(
            "merge: the parts hold {} results for {} configurations",
            outcomes.len(),
            first.run.configurations
        );
    }
    Ok(Part {
        format: FORMAT.into(),
        run: first.run,
        shard: Shard::WHOLE,
        effort,
        outcomes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_shards() {
        assert_eq!(Shard::parse("1/4").unwrap(), Shard { index: 1, count: 4 });
        assert!(
            Shard::parse("4/4")
                .unwrap_err()
                .to_string()
                .contains("0 ≤ K < N")
        );
        assert!(Shard::parse("1-4").unwrap_err().to_string().contains("K/N"));
        assert!(Shard::parse("a/4").unwrap_err().to_string().contains("`a`"));
        let s = Shard::parse("2/3").unwrap();
        assert_eq!(
            (0..7).filter(|g| s.takes(*g)).collect::<Vec<_>>(),
            vec![2, 5]
        );
    }
}
