//! Sharding and merging: `--shard K/N` races the hardware groups `g` with `g mod N = K`
//! (groups in hardware order) and writes a part file; `reckon merge` re-checks each part
//! against the run it records ([`check_part`]: the header against its own scenario, space,
//! costs and requirements, every configuration of the shard once with the description, cost,
//! seeds and statistics the run allows, the effort), checks that the parts come from the same
//! run and together cover shards 0…N−1 exactly once, then joins their outcomes. Each configuration's result
//! depends only on its own seeds, so the joined outcomes — and the answer computed from them
//! — are the single run's, byte for byte.

use super::Plan;
use super::racing::{self, ConfigDesc, Effort, Outcome};
use super::requirement::Metric;
use super::space::Config;
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

/// The part-file format tag.
pub const FORMAT: &str = "reckon-advise-part/1";

/// A slice `index` of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard's index `K`, 0 ≤ K < `count`.
    pub index: usize,
    /// The number of shards `N` the run is split into.
    pub count: usize,
}

impl Shard {
    /// The whole run as one shard (`0/1`).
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

    /// Whether this shard races the hardware group `group_index` (`group_index mod N = K`).
    pub fn takes(&self, group_index: usize) -> bool {
        group_index % self.count == self.index
    }
}

/// Everything that identifies a run (equal in every part of it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunHeader {
    /// The scenario's name.
    pub scenario: String,
    /// The scenario file's text (built-in scenarios: their TOML).
    pub scenario_toml: String,
    /// The requirements as text, each as [`super::requirement::Requirement`] displays it.
    pub requirements: Vec<String>,
    /// Seeds per configuration (see [`Plan::seeds`]).
    pub seeds: usize,
    /// The base of the per-seed seeds (see [`Plan::base_seed`]).
    pub base_seed: u64,
    /// Seeds before a configuration may stop early (see [`Plan::min_seeds`]).
    pub min_seeds: usize,
    /// The search space's TOML text.
    pub space_toml: String,
    /// The price table's TOML text.
    pub costs_toml: String,
    /// Configurations in the whole space.
    pub configurations: usize,
    /// Hardware groups in the whole space.
    pub groups: usize,
    /// Whether a long initial rest was simulated short (`advise`'s default, see
    /// [`super::rest`]); absent: the scenario as written (`--full-rest`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub short_rest: bool,
}

/// One shard's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Part {
    /// The part-file format tag, [`FORMAT`].
    pub format: String,
    /// The run this part belongs to.
    pub run: RunHeader,
    /// Which shard of the run this is ([`Shard::WHOLE`] for an unsharded or merged run).
    pub shard: Shard,
    /// Filter runs and simulations this shard made.
    pub effort: Effort,
    /// One per configuration of the shard's groups, by id.
    pub outcomes: Vec<Outcome>,
}

/// Largest part file `merge` reads, of advise or study (a part of the largest advise space is
/// about 60 MB).
pub const MAX_PART_BYTES: u64 = 256 << 20;

impl Part {
    /// The part file's JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a part serializes")
    }

    /// Parses a part file's text (`name` for the errors; read with at most
    /// [`MAX_PART_BYTES`]), refusing one whose format tag is not [`FORMAT`]; its numbers are
    /// checked against the run by `merge`, not here.
    pub fn from_json(text: &str, name: &str) -> Result<Part> {
        let part: Part = serde_json::from_str(text)
            .with_context(|| format!("{name}: not a reckon advise part file"))?;
        if part.format != FORMAT {
            bail!("{name}: format `{}`, expected `{FORMAT}`", part.format);
        }
        Ok(part)
    }
}

/// `Some` of a finite number ≥ 0, or `None`: what a run's statistic may be.
fn check_stat(v: Option<f64>) -> Result<(), String> {
    match v {
        Some(x) if !(x.is_finite() && x >= 0.0) => Err(format!("{x} is not a finite number ≥ 0")),
        _ => Ok(()),
    }
}

fn check_ci(v: Option<[f64; 2]>) -> Result<(), String> {
    match v {
        Some([lo, hi]) if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi) => Err(
            format!("[{lo}, {hi}] is not an interval of finite numbers ≥ 0"),
        ),
        _ => Ok(()),
    }
}

/// The numbers of one outcome against the run: the configuration's description (sensors,
/// filter, hardware, cost) as the run's space and prices give it, the seeds run as the
/// stopping rule allows, the statistics finite and ≥ 0 (all four missing together), the
/// longest outage on the run's grid.
fn check_outcome(plan: &Plan, c: &Config, o: &Outcome) -> Result<(), String> {
    let want = ConfigDesc::of(&plan.space, &plan.costs, c).map_err(|e| e.to_string())?;
    if o.config != want {
        let field = |name: &str, got: String, want: String| {
            (got != want).then(|| format!("`{name}` is {got}, the run's configuration has {want}"))
        };
        let d = &o.config;
        let why = [
            field("sensors", d.sensors.clone(), want.sensors.clone()),
            field("filter", d.filter.clone(), want.filter.clone()),
            field(
                "cost",
                d.cost.to_string(),
                format!("{} (its price under the run's costs)", want.cost),
            ),
        ]
        .into_iter()
        .flatten()
        .next()
        .unwrap_or_else(|| "its hardware is not the run's configuration of that id".into());
        return Err(why);
    }
    let (seeds, min_seeds) = (plan.seeds, plan.min_seeds);
    if o.stopped_early {
        if !(o.seeds >= min_seeds && o.seeds < seeds) {
            return Err(format!(
                "stopped early after {} seeds: the run stops only after --min-seeds {min_seeds} \
                 and before --seeds {seeds}",
                o.seeds
            ));
        }
    } else if o.seeds != seeds {
        return Err(format!(
            "ran {} seeds without being stopped early; the run has {seeds}",
            o.seeds
        ));
    }
    if o.metrics.len() != plan.metrics.len() {
        return Err(format!(
            "{} metric summaries, the run's requirements have {}",
            o.metrics.len(),
            plan.metrics.len()
        ));
    }
    for (m, s) in plan.metrics.iter().zip(&o.metrics) {
        let what = m.key();
        check_stat(s.mean).map_err(|e| format!("mean of `{what}`: {e}"))?;
        check_stat(s.p95).map_err(|e| format!("p95 of `{what}`: {e}"))?;
        check_ci(s.mean_ci95).map_err(|e| format!("mean CI of `{what}`: {e}"))?;
        check_ci(s.p95_ci95).map_err(|e| format!("p95 CI of `{what}`: {e}"))?;
        let some = [
            s.mean.is_some(),
            s.p95.is_some(),
            s.mean_ci95.is_some(),
            s.p95_ci95.is_some(),
        ];
        if some.iter().any(|&x| x != some[0]) {
            return Err(format!(
                "`{what}` has some statistics missing and others not (a missing run value \
                 makes all four missing)"
            ));
        }
    }
    let drift = plan
        .requirements
        .iter()
        .any(|r| matches!(r.metric, Metric::DriftAt { .. }));
    let horizon = super::measure::horizon_s(&plan.scenario, c.sensors.gnss).floor();
    match (o.max_outage_s, drift) {
        (None, false) => {}
        (Some(v), true) if v.is_finite() && v >= 0.0 && v <= horizon && v.fract() == 0.0 => {}
        (v, _) => {
            return Err(format!(
                "`max_outage_s` = {}: {}",
                v.map_or("null".into(), |v| v.to_string()),
                if drift {
                    format!("must be a whole number of seconds from 0 to {horizon}")
                } else {
                    "must be null: the run has no drift requirement".into()
                }
            ));
        }
    }
    Ok(())
}

/// Re-checks a part against the run its header claims: the header against the run's own
/// texts, the shard, every configuration of the shard present once and no other, each outcome
/// (its description and cost as the run's space and prices give them, its seeds as the
/// stopping rule allows, its statistics finite and ≥ 0) and the effort. `name` (the file)
/// starts every error.
pub fn check_part(plan: &Plan, part: &Part, name: &str) -> Result<()> {
    if part.format != FORMAT {
        bail!("{name}: format `{}`, expected `{FORMAT}`", part.format);
    }
    if part.run != plan.header() {
        bail!(
            "{name}: its run header does not match the scenario, space, costs, requirements and \
             seeds it records (configurations {}, hardware groups {} recorded; those give {}, \
             {}): not a part file as `reckon advise --shard` writes it",
            part.run.configurations,
            part.run.groups,
            plan.header().configurations,
            plan.header().groups
        );
    }
    let groups = plan.header().groups;
    let shard = part.shard;
    if shard.count == 0 || shard.index >= shard.count || shard.count > groups.max(1) {
        bail!(
            "{name}: shard {}/{}: needs 0 ≤ K < N ≤ {} (the run's hardware groups)",
            shard.index,
            shard.count,
            groups.max(1)
        );
    }
    let configs = plan.space.configurations();
    let grouped = racing::groups(&plan.space, &configs);
    let mut group_of = vec![0usize; configs.len()];
    for (g, (_, cs)) in grouped.iter().enumerate() {
        for c in cs {
            group_of[c.id] = g;
        }
    }
    let mut seen = vec![false; configs.len()];
    for o in &part.outcomes {
        let Some(c) = configs.get(o.id) else {
            bail!(
                "{name}: configuration {} is not in the run's space (ids 0 to {})",
                o.id,
                configs.len().saturating_sub(1)
            );
        };
        let label = format!(
            "{name}: configuration {} ({}, {})",
            o.id,
            c.sensors.full_name(),
            c.filter
        );
        if !shard.takes(group_of[o.id]) {
            bail!(
                "{label} belongs to shard {}/{}, not to this part's {}/{}",
                group_of[o.id] % shard.count,
                shard.count,
                shard.index,
                shard.count
            );
        }
        if std::mem::replace(&mut seen[o.id], true) {
            bail!("{label} is listed twice");
        }
        check_outcome(plan, c, o).map_err(|e| anyhow::anyhow!("{label}: {e}"))?;
    }
    if let Some(c) = configs
        .iter()
        .find(|c| shard.takes(group_of[c.id]) && !seen[c.id])
    {
        bail!(
            "{name}: configuration {} ({}, {}) of shard {}/{} is missing",
            c.id,
            c.sensors.full_name(),
            c.filter,
            shard.index,
            shard.count
        );
    }
    let runs: usize = part.outcomes.iter().map(|o| o.seeds).sum();
    let mut most_seeds = vec![0usize; grouped.len()];
    for o in &part.outcomes {
        let g = &mut most_seeds[group_of[o.id]];
        *g = (*g).max(o.seeds);
    }
    // a group simulates one seed after another until none of its configurations runs on
    let sims: usize = most_seeds.iter().sum();
    if part.effort.filter_runs != runs || part.effort.simulations != sims {
        bail!(
            "{name}: effort {} filter runs and {} simulations, but its outcomes ran {runs} and \
             {sims}",
            part.effort.filter_runs,
            part.effort.simulations
        );
    }
    Ok(())
}

/// Joins parts into the whole run (a part 0/1 is returned as it is), after re-checking each
/// against the run they claim ([`check_part`]).
pub fn merge(parts: Vec<(String, Part)>) -> Result<Part> {
    let Some((first_name, first)) = parts.first().cloned() else {
        bail!("merge: no part files given");
    };
    let plan = Plan::from_header(&first.run)
        .with_context(|| format!("{first_name}: the run it records"))?;
    let n = first.shard.count;
    let mut seen: Vec<Option<String>> = Vec::new();
    let mut outcomes = Vec::new();
    let mut effort = Effort::default();
    for (name, p) in parts {
        if p.run != first.run {
            bail!(
                "{name} is from a different run than {first_name} (scenario, space, costs, requirements or seeds differ)"
            );
        }
        check_part(&plan, &p, &name)?;
        if p.shard.count != n {
            bail!(
                "{name} is shard {}/{}, {first_name} is of {n} shards",
                p.shard.index,
                p.shard.count
            );
        }
        seen.resize(n, None);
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
    // each part holds exactly its shard's configurations (check_part), so together they hold
    // every configuration once
    if outcomes.len() != first.run.configurations
        || outcomes.iter().enumerate().any(|(i, o)| o.id != i)
    {
        return Err(crate::cmd::Internal(format!(
            "merge: checked parts hold {} results for {} configurations",
            outcomes.len(),
            first.run.configurations
        ))
        .into());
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
