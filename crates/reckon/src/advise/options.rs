//! The inputs of `reckon advise` as flags, and their resolution into a [`Plan`] run over one
//! shard. The command and the Python package parse the same flags into [`AdviseOptions`] and
//! call [`plan`] and [`Plan::run`], so every default, check and error message is the same.

use super::costs::{Costs, DEFAULT_COSTS};
use super::shard::Part;
use super::{MAX_INPUT_BYTES, Plan, read_text, scenario_source};
use anyhow::{Context, Result};
use std::path::PathBuf;

/// What an advise search runs: the scenario, the requirements, prices, the space and seeds.
/// Outputs and sharding (`--json`, `--report`, `--emit`, `--shard`, `-o`) are the caller's.
#[derive(clap::Args, Debug, Clone)]
pub struct AdviseOptions {
    /// Built-in scenario name (see `reckon scenarios`) or a scenario TOML file.
    #[arg(long, default_value = "thesis-route")]
    pub scenario: String,
    /// A requirement: `p95|mean drift at T s <= X m` or `[p95|mean] final error <= X %`
    /// (repeat for several; all must hold).
    #[arg(long = "require", required = true)]
    pub require: Vec<String>,
    /// Component prices (TOML; default: the built-in table of assumed prices).
    #[arg(long)]
    pub costs: Option<PathBuf>,
    /// Search space (TOML; default: every sensor set, grade, resolution, rate and filter).
    #[arg(long)]
    pub space: Option<PathBuf>,
    /// Seeds (simulated drives) per configuration.
    #[arg(long, default_value_t = 20)]
    pub seeds: usize,
    /// Base seed; run k uses splitmix64(base + k). Default: the scenario's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Seeds every configuration runs before it may be stopped early.
    #[arg(long, default_value_t = 3)]
    pub min_seeds: usize,
    /// Simulate a rest at the route's start longer than 120 s, before the first GNSS outage,
    /// as it is written (slower) instead of as 120 s with the outages moved earlier with it
    /// (the default: the drift after the rest is the same within the seeds' noise; see
    /// docs/guide/studies.md).
    #[arg(long)]
    pub full_rest: bool,
    /// The default (a long initial rest simulated as 120 s); kept for scripts that name it.
    #[arg(long, conflicts_with = "full_rest")]
    pub short_rest: bool,
}

impl AdviseOptions {
    /// The files the search reads (scenario, space, costs): outputs must not replace them.
    pub fn inputs(&self) -> Vec<PathBuf> {
        let mut v = vec![PathBuf::from(&self.scenario)];
        v.extend(self.space.iter().chain(&self.costs).cloned());
        v
    }

    /// The seed counts checked alone, before any input is read.
    pub fn check_seeds(&self) -> Result<()> {
        reckon_core::limits::seeds("--seeds", self.seeds as u64)?;
        reckon_core::limits::seeds("--min-seeds", self.min_seeds as u64)?;
        Ok(())
    }
}

/// Reads the scenario, space and costs and validates them into a [`Plan`]; an error names
/// the files it read.
pub fn plan(opts: &AdviseOptions) -> Result<Plan> {
    opts.check_seeds()?;
    let scenario_toml = scenario_source(&opts.scenario)?;
    let space_toml = match &opts.space {
        Some(p) => read_text(p, "space", MAX_INPUT_BYTES)?,
        None => String::new(),
    };
    let costs_toml = match &opts.costs {
        Some(p) => read_text(p, "costs", MAX_INPUT_BYTES)?,
        None => DEFAULT_COSTS.to_string(),
    };
    let mut plan = Plan::new(
        &scenario_toml,
        &space_toml,
        &costs_toml,
        &opts.require,
        opts.seeds,
        opts.seed,
        opts.min_seeds,
    )
    .with_context(|| {
        let mut files = vec![format!("scenario {}", opts.scenario)];
        if let Some(p) = &opts.space {
            files.push(format!("space {}", p.display()));
        }
        if let Some(p) = &opts.costs {
            files.push(format!("costs {}", p.display()));
        }
        files.join(", ")
    })?;
    plan.short_rest = !opts.full_rest;
    Ok(plan)
}

/// The answer of a whole run (or of merged parts) as the `advise --json` object: the
/// choice, the frontier and the longest outages.
pub fn answer_json(part: &Part) -> Result<serde_json::Value> {
    let costs = Costs::from_toml_str(&part.run.costs_toml)?;
    let answer = super::answer::Answer::of(part, &costs.currency)?;
    Ok(answer.to_json(part))
}
