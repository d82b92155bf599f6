//! `reckon advise`: the cheapest sensor configuration that meets accuracy requirements.
//!
//! - [`requirement`]: `p95|mean drift at T s <= X m`, `[p95|mean] final error <= X %`;
//! - [`space`]: sensor sets, grades, resolutions, rates and filters to search;
//! - [`costs`]: component prices (assumed defaults, replaceable);
//! - [`wheels`]: one simulation, every wheel-odometry variant;
//! - [`rest`]: a long initial rest simulated as two minutes (the default; `--full-rest` turns it
//!   off);
//! - [`measure`]: what a run measures; [`summary`]: statistics, confidence intervals, the
//!   stopping rule; [`racing`]: the search over seeds;
//! - [`answer`]: choice, Pareto frontier, longest outage, the sentence and the JSON;
//! - [`options`]: the flags and their resolution into a [`Plan`];
//! - [`shard`]: shard and merge; [`emit`]: the chosen configuration as a scenario file;
//!   [`report`]: the HTML report.

pub mod answer;
pub mod costs;
pub mod emit;
pub mod measure;
pub mod options;
pub mod racing;
pub mod report;
pub mod requirement;
pub mod rest;
pub mod scheduler;
pub mod shard;
pub mod space;
pub mod summary;
pub mod wheels;

use anyhow::{Context, Result, bail};
use costs::Costs;
use reckon_core::limits;
use reckon_sim::Scenario;
use requirement::{Metric, Requirement, metrics_of};
use shard::{FORMAT, Part, RunHeader, Shard};
use space::Space;
use std::path::Path;

/// Everything a search needs, validated.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The scenario every configuration is simulated in.
    pub scenario: Scenario,
    /// The scenario's TOML text (recorded in part files).
    pub scenario_toml: String,
    /// The search space.
    pub space: Space,
    /// The search space's TOML text (recorded in part files).
    pub space_toml: String,
    /// The price table.
    pub costs: Costs,
    /// The accuracy requirements, all of which a configuration must meet.
    pub requirements: Vec<Requirement>,
    /// The distinct metrics of the requirements, in first-mention order.
    pub metrics: Vec<Metric>,
    /// Seeds per configuration (at most; fewer when one stops early).
    pub seeds: usize,
    /// Seed `k` of a configuration is `splitmix64(base_seed + k)`; the scenario's seed
    /// unless given.
    pub base_seed: u64,
    /// Seeds a configuration runs before the stopping rule may stop it.
    pub min_seeds: usize,
    /// Simulate a long initial rest as [`rest::SHORT_REST_S`] (`advise`'s default, off with
    /// `--full-rest`; false from [`Plan::new`]: the scenario as written).
    pub short_rest: bool,
}

/// Most memory the per-seed results of one search may hold (see [`Plan::held_bytes`]).
pub const MAX_HELD_BYTES: u64 = 2_000_000_000;

/// The bytes one run's measurements take: one value per metric and per second of the
/// outage grid (the longer of the two dead-reckoning horizons), and the vectors themselves.
fn run_bytes(plan: &Plan) -> u64 {
    let horizon = measure::horizon_s(&plan.scenario, false).max(measure::horizon_s(
        &plan.scenario,
        plan.scenario.gnss.is_some(),
    ));
    let values = plan.metrics.len() as u64 + horizon.max(0.0).floor() as u64;
    values * std::mem::size_of::<Option<f64>>() as u64
        + std::mem::size_of::<measure::RunValues>() as u64
}

/// Most bytes of a space or costs file.
pub const MAX_INPUT_BYTES: u64 = 16 << 20;

/// The text of `path` (the `what` file), refused when it holds more than `max` bytes, so that
/// a device or a wrong file cannot exhaust the memory.
pub fn read_text(path: &Path, what: &str, max: u64) -> Result<String> {
    use std::io::Read;
    let file = std::fs::File::open(path)
        .with_context(|| format!("reading the {what} file {}", path.display()))?;
    let mut text = String::new();
    file.take(max + 1)
        .read_to_string(&mut text)
        .with_context(|| format!("reading the {what} file {}", path.display()))?;
    if text.len() as u64 > max {
        bail!(
            "the {what} file {} holds more than {} MB: not a {what} file",
            path.display(),
            max >> 20
        );
    }
    Ok(text)
}

/// The text of a built-in scenario or of a scenario file.
pub fn scenario_source(name_or_path: &str) -> Result<String> {
    if let Some(t) = reckon_sim::builtin::builtin_toml(name_or_path) {
        return Ok(t.to_string());
    }
    // load_scenario gives the helpful error (the built-in names) for a missing file
    reckon_sim::load_scenario(name_or_path)?;
    std::fs::read_to_string(name_or_path).with_context(|| format!("reading {name_or_path}"))
}

impl Plan {
    /// Checks the inputs against each other (requirement times within dead reckoning, a
    /// price for every configuration, …).
    pub fn new(
        scenario_toml: &str,
        space_toml: &str,
        costs_toml: &str,
        requirements: &[String],
        seeds: usize,
        base_seed: Option<u64>,
        min_seeds: usize,
    ) -> Result<Plan> {
        let scenario = Scenario::from_toml_str(scenario_toml)?;
        let has_gnss = scenario.gnss.is_some();
        if has_gnss && scenario.gnss_outages().is_empty() {
            bail!(
                "scenario `{}` has GNSS but no outage: give `gnss.outages` to dead-reckon through, or remove [gnss]",
                scenario.name
            );
        }
        let space = Space::from_toml_str(space_toml, has_gnss).context("search space")?;
        let costs = Costs::from_toml_str(costs_toml).context("costs")?;
        if requirements.is_empty() {
            bail!("give at least one --require, e.g. --require \"p95 drift at 30 s <= 0.5 m\"");
        }
        let requirements = requirements
            .iter()
            .map(|r| Requirement::parse(r))
            .collect::<Result<Vec<_>>>()?;
        let seeds = limits::seeds("--seeds", seeds as u64)? as usize;
        let min_seeds = limits::seeds("--min-seeds", min_seeds as u64)? as usize;
        let horizon = measure::horizon_s(&scenario, has_gnss);
        for r in &requirements {
            if let Metric::DriftAt { t_s } = r.metric
                && t_s > horizon
            {
                bail!(
                    "requirement `{r}`: dead reckoning in scenario `{}` lasts only {horizon} s{}",
                    scenario.name,
                    if has_gnss { " (its GNSS outage)" } else { "" }
                );
            }
        }
        let plan = Plan {
            metrics: metrics_of(&requirements),
            base_seed: base_seed.unwrap_or(scenario.seed),
            scenario,
            scenario_toml: scenario_toml.to_string(),
            space,
            space_toml: space_toml.to_string(),
            costs,
            requirements,
            seeds,
            min_seeds,
            short_rest: false,
        };
        for c in plan.space.configurations() {
            plan.costs.cost(&plan.space, &c)?;
        }
        Ok(plan)
    }

    /// The most memory the per-seed results of the shard's search may take: every
    /// configuration's runs of every seed (a bound: groups finish and free theirs as the
    /// search goes).
    pub fn held_bytes(&self, shard: Shard) -> u64 {
        let configs = self.space.configurations();
        let raced: usize = racing::groups(&self.space, &configs)
            .iter()
            .enumerate()
            .filter(|(g, _)| shard.takes(*g))
            .map(|(_, (_, c))| c.len())
            .sum();
        (raced as u64)
            .saturating_mul(self.seeds as u64)
            .saturating_mul(run_bytes(self))
    }

    /// Refuses a shard whose results could exceed [`MAX_HELD_BYTES`], or a shard count above
    /// the number of hardware groups (its extra parts would be empty), before any work.
    pub fn check_shard(&self, shard: Shard) -> Result<()> {
        let groups = self.header().groups;
        if shard.count > groups {
            bail!(
                "--shard {}/{}: the space has {groups} hardware groups, so at most {groups} shards",
                shard.index,
                shard.count
            );
        }
        let held = self.held_bytes(shard);
        if held > MAX_HELD_BYTES {
            bail!(
                "--seeds {}: the search would hold up to {:.1} GB of per-seed results ({} bytes \
                 of drift samples per configuration and seed; at most {:.1} GB): give fewer \
                 seeds, a smaller space or more shards (--shard)",
                self.seeds,
                held as f64 / 1e9,
                run_bytes(self),
                MAX_HELD_BYTES as f64 / 1e9
            );
        }
        Ok(())
    }

    /// The plan of a part file's run.
    pub fn from_header(h: &RunHeader) -> Result<Plan> {
        let mut plan = Plan::new(
            &h.scenario_toml,
            &h.space_toml,
            &h.costs_toml,
            &h.requirements,
            h.seeds,
            Some(h.base_seed),
            h.min_seeds,
        )?;
        plan.short_rest = h.short_rest;
        Ok(plan)
    }

    /// The initial rest the search cuts ([`rest::shorten_initial_rest`]) with
    /// [`Plan::short_rest`], or `None` when it simulates the scenario as written (`--full-rest`,
    /// [`Plan::new`], or no long initial rest to cut).
    pub fn measured_rest(&self) -> Option<rest::ShortenedRest> {
        if !self.short_rest {
            return None;
        }
        rest::shorten_initial_rest(&self.scenario, rest::SHORT_REST_S)
    }

    /// What identifies this run in every part file: the inputs' texts, the seeds, and the
    /// numbers of configurations and hardware groups in the whole space.
    pub fn header(&self) -> RunHeader {
        let configs = self.space.configurations();
        RunHeader {
            scenario: self.scenario.name.clone(),
            scenario_toml: self.scenario_toml.clone(),
            requirements: self.requirements.iter().map(|r| r.to_string()).collect(),
            seeds: self.seeds,
            base_seed: self.base_seed,
            min_seeds: self.min_seeds,
            space_toml: self.space_toml.clone(),
            costs_toml: self.costs.text.clone(),
            configurations: configs.len(),
            groups: racing::groups(&self.space, &configs).len(),
            short_rest: self.short_rest,
        }
    }

    /// Filter runs the shard would make without early stopping (for a progress bar).
    pub fn max_runs(&self, shard: Shard) -> u64 {
        let configs = self.space.configurations();
        racing::groups(&self.space, &configs)
            .iter()
            .enumerate()
            .filter(|(g, _)| shard.takes(*g))
            .map(|(_, (_, c))| (c.len() * self.seeds) as u64)
            .sum()
    }

    /// Races the shard's groups.
    pub fn run(&self, shard: Shard, on_runs: &(dyn Fn(u64) + Sync)) -> Result<Part> {
        Ok(self.run_timed(shard, on_runs, true)?.0)
    }

    /// Races the shard's groups, and says where the time went; `truncate`: simulate each
    /// drive only as far as its measured window needs ([`racing::Search::truncate`]).
    pub fn run_timed(
        &self,
        shard: Shard,
        on_runs: &(dyn Fn(u64) + Sync),
        truncate: bool,
    ) -> Result<(Part, racing::Timing)> {
        self.check_shard(shard)?;
        let configs = self.space.configurations();
        let groups: Vec<_> = racing::groups(&self.space, &configs)
            .into_iter()
            .enumerate()
            .filter(|(g, _)| shard.takes(*g))
            .map(|(_, g)| g)
            .collect();
        let rest = self.measured_rest();
        let search = racing::Search {
            scenario: rest.as_ref().map_or(&self.scenario, |r| &r.scenario),
            space: &self.space,
            costs: &self.costs,
            requirements: &self.requirements,
            metrics: &self.metrics,
            seeds: self.seeds,
            base_seed: self.base_seed,
            min_seeds: self.min_seeds,
            truncate,
        };
        let (outcomes, effort, timing) = racing::race(&search, &groups, on_runs)?;
        let part = Part {
            format: FORMAT.into(),
            run: self.header(),
            shard,
            effort,
            outcomes,
        };
        Ok((part, timing))
    }
}

#[cfg(test)]
mod tests;
