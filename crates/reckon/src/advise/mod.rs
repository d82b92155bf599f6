//! `reckon advise`: the cheapest sensor configuration that meets accuracy requirements.
//!
//! - [`requirement`]: `p95|mean drift at T s <= X m`, `[p95|mean] final error <= X %`;
//! - [`space`]: sensor sets, grades, resolutions, rates and filters to search;
//! - [`costs`]: component prices (assumed defaults, replaceable);
//! - [`wheels`]: one simulation, every wheel-odometry variant;
//! - [`measure`]: what a run measures; [`summary`]: statistics, confidence intervals, the
//!   stopping rule; [`racing`]: the search over seeds;
//! - [`answer`]: choice, Pareto frontier, longest outage, the sentence and the JSON;
//! - [`shard`]: shard and merge; [`emit`]: the chosen configuration as a scenario file;
//!   [`report`]: the HTML report.

pub mod answer;
pub mod costs;
pub mod emit;
pub mod measure;
pub mod racing;
pub mod report;
pub mod requirement;
pub mod shard;
pub mod space;
pub mod summary;
pub mod wheels;

use anyhow::{Context, Result, bail};
use costs::Costs;
use reckon_sim::Scenario;
use requirement::{Metric, Requirement, metrics_of};
use shard::{FORMAT, Part, RunHeader, Shard};
use space::Space;

/// Everything a search needs, validated.
#[derive(Debug, Clone)]
pub struct Plan {
    pub scenario: Scenario,
    pub scenario_toml: String,
    pub space: Space,
    pub space_toml: String,
    pub costs: Costs,
    pub requirements: Vec<Requirement>,
    pub metrics: Vec<Metric>,
    pub seeds: usize,
    pub base_seed: u64,
    pub min_seeds: usize,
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
        if seeds == 0 {
            bail!("--seeds must be at least 1");
        }
        if min_seeds == 0 {
            bail!("--min-seeds must be at least 1");
        }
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
        };
        for c in plan.space.configurations() {
            plan.costs.cost(&plan.space, &c)?;
        }
        Ok(plan)
    }

    /// The plan of a part file's run.
    pub fn from_header(h: &RunHeader) -> Result<Plan> {
        Plan::new(
            &h.scenario_toml,
            &h.space_toml,
            &h.costs_toml,
            &h.requirements,
            h.seeds,
            Some(h.base_seed),
            h.min_seeds,
        )
    }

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
        let configs = self.space.configurations();
        let groups: Vec<_> = racing::groups(&self.space, &configs)
            .into_iter()
            .enumerate()
            .filter(|(g, _)| shard.takes(*g))
            .map(|(_, g)| g)
            .collect();
        let search = racing::Search {
            scenario: &self.scenario,
            space: &self.space,
            costs: &self.costs,
            requirements: &self.requirements,
            metrics: &self.metrics,
            seeds: self.seeds,
            base_seed: self.base_seed,
            min_seeds: self.min_seeds,
        };
        let (outcomes, effort) = racing::race(&search, &groups, on_runs)?;
        Ok(Part {
            format: FORMAT.into(),
            run: self.header(),
            shard,
            effort,
            outcomes,
        })
    }
}

#[cfg(test)]
mod tests;
