//! Tuning on simulated runs of a scenario (`reckon tune --sensors SET`): the options and their
//! checks, the training and validation seeds simulated once, the Nelder–Mead search and the
//! drift guard's second search, the summaries of both seed sets at the starting and the tuned
//! values, the held-out rule, and the tuned configuration file's text and `--json` object.

use anyhow::{Result, bail};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

use super::objective::Objective;
use super::params::{self, Space};
use super::{Dataset, Event, Found, Observer, Scoring, Search, Summary, tell, write};
use crate::fusion::{Core, FilterName, eskf_profile, time_key};
use crate::setup::{FileConfig, parse_config, read_config_text};
use reckon_core::limits;
use reckon_filter::FilterKind;

/// What to tune and how: `reckon tune`'s flags for simulated runs (the error messages name
/// the flags).
#[derive(Debug, Clone)]
pub struct ScenarioOptions {
    /// Built-in scenario name or a scenario TOML file (`--scenario`).
    pub scenario: String,
    /// Sensor set (`--sensors`).
    pub sensors: reckon_filter::SensorSet,
    /// Filter: ekf, ukf or eskf (`--filter`).
    pub filter: FilterName,
    /// Training seeds: seed indices `0..seeds` of the base seed (`--seeds`).
    pub seeds: usize,
    /// Base seed; `None`: the scenario's (`--seed`).
    pub seed: Option<u64>,
    /// Validation seeds, indices `seeds..seeds + V`; `None`: as many as `seeds`
    /// (`--validation-seeds`).
    pub validation_seeds: Option<usize>,
    /// What to minimise (`--objective`).
    pub objective: Objective,
    /// Parameters to tune; empty: all that the sensor set uses (`--params`).
    pub params: Vec<String>,
    /// Start from this configuration instead of the preset (`--config`).
    pub config: Option<PathBuf>,
    /// Drift times, s after dead reckoning starts (`--drift-times`).
    pub drift_times: Vec<f64>,
    /// NLL sample interval, s (`--sample-s`).
    pub sample_s: f64,
    /// Nelder–Mead iteration budget (`--max-iters`).
    pub max_iters: u64,
    /// Early stop below this standard deviation of the simplex costs (`--tolerance`).
    pub tolerance: f64,
    /// Keep the first search even when it drifts more than the base (`--allow-more-drift`).
    pub allow_more_drift: bool,
    /// Write the tuned values even when they score worse on the validation seeds
    /// (`--allow-worse-validation`).
    pub allow_worse_validation: bool,
}

impl ScenarioOptions {
    /// Checks the numbers: `--max-iters`, `--tolerance`, the seed counts, `--drift-times`
    /// (and that `--objective drift` has some) and `--sample-s`. [`tune_scenario`] checks
    /// them too; a front end calls this first to refuse bad numbers before other work.
    pub fn check(&self) -> Result<()> {
        super::check_search_numbers(self.max_iters, self.tolerance)?;
        limits::seeds("--seeds", self.seeds as u64)?;
        if let Some(v) = self.validation_seeds {
            limits::seeds("--validation-seeds", v as u64)?;
        }
        limits::seeds(
            "--seeds with --validation-seeds",
            self.seeds as u64 + self.n_val() as u64,
        )?;
        crate::limits::drift_times("--drift-times", &self.drift_times)?;
        if self.drift_times.is_empty() && self.objective == Objective::Drift {
            bail!("--objective drift needs --drift-times");
        }
        limits::positive_span_s("--sample-s", self.sample_s)?;
        Ok(())
    }

    fn n_val(&self) -> usize {
        self.validation_seeds.unwrap_or(self.seeds)
    }
}

/// One row of the result table: which seeds, which values, their summary.
#[derive(Debug, Clone)]
pub struct ScenarioRow {
    /// `training` or `validation`.
    pub set: &'static str,
    /// `default` (the starting values) or `tuned`.
    pub config: &'static str,
    /// Objective, drift and ANEES of those runs.
    pub summary: Summary,
}

/// What a simulated tune found and what it writes.
#[derive(Debug, Clone)]
pub struct ScenarioTuned {
    /// The scenario's name.
    pub scenario: String,
    /// The sensor set's name.
    pub sensors: String,
    /// The filter tuned.
    pub filter: FilterName,
    /// What was minimised.
    pub objective: Objective,
    /// The base seed.
    pub base_seed: u64,
    /// Training seeds.
    pub training_seeds: usize,
    /// Validation seeds.
    pub validation_seeds: usize,
    /// The drift times of the summaries, s.
    pub drift_times: Vec<f64>,
    /// The space searched last (the drift guard may narrow it).
    pub space: Space,
    /// The search's result (both searches' work when the drift guard searched again).
    pub found: Found,
    /// Training default, training tuned, validation default, validation tuned.
    pub rows: [ScenarioRow; 4],
    /// The drift guard's report (`null` when the first search stands).
    pub guard: serde_json::Value,
    /// The starting values are written: the tuned ones scored worse on the validation seeds.
    pub kept_start: bool,
    /// The written parameters (name → value).
    pub values: Vec<(&'static str, f64)>,
    /// The tuned configuration file: rl YAML for ekf/ukf, ESKF TOML for eskf.
    pub text: String,
}

impl ScenarioTuned {
    /// Cost evaluations per second of wall time over the searches.
    pub fn evaluations_per_s(&self) -> f64 {
        self.found.evaluations as f64 / self.found.wall_s.max(1e-9)
    }

    /// The `tune --json` object, `output` being where the file is written.
    pub fn json(&self, output: &std::path::Path) -> serde_json::Value {
        let found = &self.found;
        let rows: Vec<serde_json::Value> = self
            .rows
            .iter()
            .map(|r| {
                let mut v = summary_json(&r.summary, &self.drift_times);
                v["set"] = serde_json::json!(r.set);
                v["config"] = serde_json::json!(r.config);
                v
            })
            .collect();
        serde_json::json!({
            "scenario": self.scenario,
            "sensors": self.sensors,
            "filter": self.filter.to_string(),
            "objective": self.objective.name(),
            "base_seed": self.base_seed,
            "training_seeds": self.training_seeds,
            "validation_seeds": self.validation_seeds,
            "params": super::params_json(&self.values),
            "evaluations": found.evaluations,
            "iterations": found.iterations,
            "stopped": found.stopped,
            "search_wall_s": found.wall_s,
            "evaluations_per_s": self.evaluations_per_s(),
            "results": rows,
            "drift_guard": self.guard,
            "written": if self.kept_start { "start" } else { "tuned" },
            "output": output.display().to_string(),
        })
    }
}

fn summary_json(s: &Summary, times: &[f64]) -> serde_json::Value {
    let mut drift = serde_json::Map::new();
    for (t, d) in times.iter().zip(&s.drift) {
        drift.insert(
            time_key(*t),
            d.map(|d| serde_json::json!({"mean": d.mean, "p95": d.p95}))
                .unwrap_or(serde_json::Value::Null),
        );
    }
    serde_json::json!({"objective": s.cost, "drift_m": drift, "anees": s.anees, "failed": s.failed})
}

/// Tunes `opts.filter` on simulated runs of `opts.scenario`: simulates the training and
/// validation seeds, searches, guards the drift (ekf/ukf, unless `allow_more_drift`), scores
/// both seed sets at the starting and the tuned values and applies the held-out rule.
/// Progress and notes go to `observer`.
pub fn tune_scenario(
    opts: &ScenarioOptions,
    observer: Option<Observer<'_>>,
) -> Result<ScenarioTuned> {
    opts.check()?;
    let (filter, objective) = (opts.filter, opts.objective);
    let sensors = opts.sensors.to_string();
    let scenario = reckon_sim::load_scenario(&opts.scenario)?;
    let n_val = opts.n_val();
    check_dataset_size(&scenario, opts.seeds + n_val)?;
    if objective == Objective::Drift {
        check_drift_times(&opts.drift_times, &scenario, &sensors)?;
    }
    let base_seed = opts.seed.unwrap_or(scenario.seed);
    let (space, original) = search_space(opts, &sensors, &scenario, observer)?;
    let scoring = Scoring {
        objective,
        drift_times_s: opts.drift_times.clone(),
        sample_s: opts.sample_s,
    };
    let (train, valid) = simulate_seeds(opts, &scenario, &sensors, base_seed, n_val, observer)?;
    let training = Training {
        filter,
        data: &train,
        scoring: &scoring,
        opts,
        observer,
    };
    let (space, found, rows, guard) = search_and_score(&training, space, &valid)?;
    let kept = super::decide_kept(
        opts.allow_worse_validation,
        rows[2].summary.cost,
        rows[3].summary.cost,
        &format!("the validation seeds ({})", objective.name()),
        observer,
    );
    let written = if kept {
        space.start()
    } else {
        found.theta.clone()
    };
    let header = format!(
        "reckon tune --scenario {} --sensors {} --filter {filter} --seeds {} --seed {base_seed} \
         --objective {}\n{}{}",
        scenario.name,
        sensors,
        opts.seeds,
        objective.name(),
        cost_line(objective, &rows),
        if kept { super::KEPT_NOTE } else { "" },
    );
    let text = tuned_config_text(&space, &written, opts, original.as_deref(), &header)?;
    let values = space.values(&written);
    Ok(ScenarioTuned {
        scenario: scenario.name.clone(),
        sensors,
        filter,
        objective,
        base_seed,
        training_seeds: opts.seeds,
        validation_seeds: n_val,
        drift_times: opts.drift_times.clone(),
        space,
        found,
        rows,
        guard,
        kept_start: kept,
        values,
        text,
    })
}

/// What every search and evaluation of one tune shares.
struct Training<'a> {
    filter: FilterName,
    data: &'a Dataset,
    scoring: &'a Scoring,
    opts: &'a ScenarioOptions,
    observer: Option<Observer<'a>>,
}

/// The rl simplex's first vertices lie two decades below the base scale of one group each: the
/// default process noise is one to three orders of magnitude off (ANEES 0.01–0.7 untuned), and
/// a one-decade simplex took 1.7× the evaluations to travel there (ukf wheel+gyro, 10 seeds:
/// 102 against 60).
const RL_STEP_DECADES: f64 = -2.0;

/// Nelder–Mead over `space` on the training runs. With `within`, the cost is
/// [`super::constrained_cost`]: no point that drifts more than that summary wins.
fn run_search(t: &Training<'_>, space: &Space, within: Option<&Summary>) -> Result<Found> {
    let cost = |theta: &[f64]| {
        let s = summary_at(space, t.filter, theta, t.data, t.scoring);
        match within {
            Some(base) => super::constrained_cost(&s, base),
            None => s.cost,
        }
    };
    let search = Search {
        max_iters: t.opts.max_iters,
        tolerance: t.opts.tolerance,
        step: if matches!(space, Space::Rl { .. }) {
            RL_STEP_DECADES
        } else {
            0.5
        },
    };
    super::observed_search(space, &cost, &search, t.observer)
}

/// Objective, drift and ANEES of the runs of `data` at `theta`.
fn summary_at(
    space: &Space,
    filter: FilterName,
    theta: &[f64],
    data: &Dataset,
    scoring: &Scoring,
) -> Summary {
    super::summarize(
        &super::evaluate(space, filter, theta, data, scoring),
        scoring,
    )
}

/// `--objective drift`: every drift time within the dead reckoning of the scenario's runs
/// (else every run would score the failure penalty and the search could not move).
fn check_drift_times(times: &[f64], scenario: &reckon_sim::Scenario, sensors: &str) -> Result<()> {
    let start = match scenario.gnss_outages().first() {
        Some((s, _)) if crate::fusion::fuses_gnss(sensors) => *s,
        _ => 0.0,
    };
    let horizon = scenario.duration_s() - start;
    for t in times {
        if *t > horizon {
            bail!(
                "--drift-times {t}: dead reckoning in scenario `{}` lasts only {horizon} s{}",
                scenario.name,
                if start > 0.0 {
                    " (from the start of its first GNSS outage)"
                } else {
                    ""
                }
            );
        }
    }
    Ok(())
}

/// The training and validation recordings in memory must fit (they are replayed at every
/// evaluation): refused above [`MAX_DATASET_BYTES`], estimated from the scenario's duration and
/// sensor rates.
fn check_dataset_size(scenario: &reckon_sim::Scenario, seeds: usize) -> Result<()> {
    let rates = scenario.imu.rate_hz
        + scenario.encoders.rate_hz
        + scenario.steering.rate_hz
        + scenario.gnss.as_ref().map_or(0.0, |g| g.rate_hz);
    // a record in memory: the struct (its message inline) and its topic's text on the heap
    let record_bytes = std::mem::size_of::<reckon_core::Record>() as f64 + 64.0;
    let per_seed = scenario.duration_s() * rates * record_bytes;
    let bytes = per_seed * seeds as f64;
    if bytes > MAX_DATASET_BYTES {
        bail!(
            "--seeds and --validation-seeds: {seeds} simulated runs of scenario `{}` would hold \
             about {:.1} GB in memory ({:.0} MB each; at most {:.0} GB): give fewer seeds",
            scenario.name,
            bytes / 1e9,
            per_seed / 1e6,
            MAX_DATASET_BYTES / 1e9
        );
    }
    Ok(())
}

/// Most bytes of simulated recordings one tune holds.
const MAX_DATASET_BYTES: f64 = 4e9;

/// The rows of one search and its drift guard.
type Scored = (Space, Found, [ScenarioRow; 4], serde_json::Value);

/// The search, the drift guard and the summaries of training and validation, default and
/// tuned: the (maybe narrowed) space, the result, the rows and the guard's report.
fn search_and_score(t: &Training<'_>, mut space: Space, valid: &Dataset) -> Result<Scored> {
    let (filter, train, scoring) = (t.filter, t.data, t.scoring);
    // the base point is θ = start in every space over the same base configuration, so its
    // summaries hold for a narrowed space too
    let train_default = summary_at(&space, filter, &space.start(), train, scoring);
    if train_default.failed == train.runs.len() {
        bail!(
            "every training run fails the {} objective at the starting configuration (no \
             estimate, no positive-definite covariance, or no drift at --drift-times): there is \
             nothing for the search to improve",
            scoring.objective.name()
        );
    }
    let mut found = run_search(t, &space, None)?;
    let mut train_tuned = summary_at(&space, filter, &found.theta, train, scoring);
    let guard = if t.opts.allow_more_drift {
        serde_json::Value::Null
    } else {
        guard_drift(t, &mut space, &mut found, &mut train_tuned, &train_default)?
    };
    let row = |set, config, summary| ScenarioRow {
        set,
        config,
        summary,
    };
    let rows = [
        row("training", "default", train_default),
        row("training", "tuned", train_tuned),
        row(
            "validation",
            "default",
            summary_at(&space, filter, &space.start(), valid, scoring),
        ),
        row(
            "validation",
            "tuned",
            summary_at(&space, filter, &found.theta, valid, scoring),
        ),
    ];
    Ok((space, found, rows, guard))
}

/// The training (seeds 0..n) and validation (the next `n_val`) runs of the scenario.
fn simulate_seeds(
    opts: &ScenarioOptions,
    scenario: &reckon_sim::Scenario,
    sensors: &str,
    base_seed: u64,
    n_val: usize,
    observer: Option<Observer<'_>>,
) -> Result<(Dataset, Dataset)> {
    let n = opts.seeds;
    tell(
        observer,
        Event::Start {
            stage: "simulating",
            len: (n + n_val) as u64,
        },
    );
    let done = AtomicU64::new(0);
    let on_done = || {
        let d = done.fetch_add(1, Ordering::Relaxed) + 1;
        tell(
            observer,
            Event::Step {
                done: d,
                best: None,
            },
        );
    };
    let train = Dataset::simulate(scenario, sensors, base_seed, 0..n, &on_done)?;
    let valid = Dataset::simulate(scenario, sensors, base_seed, n..n + n_val, &on_done)?;
    tell(observer, Event::Finish);
    Ok((train, valid))
}

/// The written file's second header line: the objective before and after, training and
/// validation.
fn cost_line(objective: Objective, rows: &[ScenarioRow; 4]) -> String {
    format!(
        "training {}: {:.4} -> {:.4}; validation {}: {:.4} -> {:.4}",
        objective.name(),
        rows[0].summary.cost,
        rows[1].summary.cost,
        objective.name(),
        rows[2].summary.cost,
        rows[3].summary.cost,
    )
}

/// The search space: over the `--config` file's configuration, or the sensor set's preset
/// (rl) or default (ESKF), and the `--params` groups; and the `--config` file's text (read
/// once: an rl file is edited into the tuned one).
fn search_space(
    opts: &ScenarioOptions,
    sensors: &str,
    scenario: &reckon_sim::Scenario,
    observer: Option<Observer<'_>>,
) -> Result<(Space, Option<String>)> {
    let filter = opts.filter;
    let mut original = None;
    let input = match &opts.config {
        Some(p) => {
            let text = read_config_text(p)?;
            let c = parse_config(p, &text)?;
            original = Some(text);
            crate::setup::check_applies(&c, &[filter])?;
            for w in &c.warnings {
                tell(
                    observer,
                    Event::Note(&format!("warning: {}: {w}", p.display())),
                );
            }
            Some(c)
        }
        None => None,
    };
    let space = match (filter.core(), input.as_ref().map(|c| &c.config)) {
        (Core::Eskf, Some(FileConfig::Eskf(c))) => Space::eskf((**c).clone(), &opts.params)?,
        (Core::Eskf, _) => {
            let c = reckon_filter::eskf::EskfConfig::for_sensor_set(
                sensors,
                eskf_profile(&scenario.imu.profile)?,
            )
            .map_err(|e| anyhow::anyhow!("--sensors {}: {e}", sensors))?;
            Space::eskf(c, &opts.params)?
        }
        (_, Some(FileConfig::Rl(c))) => {
            if let Some(p) = &opts.config {
                super::check_rl_yaml(p)?;
            }
            Space::rl((**c).clone(), &opts.params)?
        }
        (_, _) => {
            let mut c = reckon_filter::preset(sensors)
                .map_err(|e| anyhow::anyhow!("--sensors {}: {e}", sensors))?;
            // tune writes rl parameters, which rl runs without reckon's preset rules: what
            // it scores must be what its file does
            c.preset_rules = None;
            Space::rl(c, &opts.params)?
        }
    };
    Ok((space, original))
}

/// The drift guard (rl): when the tuned noise drifts more than the base on the training
/// seeds, search again, over the groups that cannot move the estimate where there are some,
/// else within the base's drift; `found`, `space` and `train_tuned` become the new search's.
/// Returns the guard's report (`null` when the first search stands).
fn guard_drift(
    t: &Training<'_>,
    space: &mut Space,
    found: &mut Found,
    train_tuned: &mut Summary,
    train_default: &Summary,
) -> Result<serde_json::Value> {
    let (filter, train, scoring) = (t.filter, t.data, t.scoring);
    let Space::Rl { base, params } = &*space else {
        return Ok(serde_json::Value::Null);
    };
    let drifts_more = super::drift_excess(train_tuned, train_default) > 0.0;
    if !drifts_more {
        return Ok(serde_json::Value::Null);
    }
    let neutral: Vec<String> = params::rl_estimate_neutral(base)
        .into_iter()
        .filter(|n| params.iter().any(|p| p.name == *n))
        .map(String::from)
        .collect();
    let full = super::params_json(&space.values(&found.theta));
    if neutral.is_empty() || neutral.len() == params.len() {
        tell(
            t.observer,
            Event::Note(&format!(
                "the tuned noise drifts more than the base on the training seeds, and no \
                 process-noise group of this configuration leaves the estimate as it is; \
                 searching again for the best {} that drifts no more than the base \
                 (--allow-more-drift keeps the first search)",
                scoring.objective.name()
            )),
        );
        let tuned_params: Vec<&str> = params.iter().map(|p| p.name).collect();
        *found = run_search(t, space, Some(train_default))?.after(found);
        *train_tuned = summary_at(space, filter, &found.theta, train, scoring);
        return Ok(serde_json::json!({
            "drifted_more": true,
            "fell_back": true,
            "constrained": true,
            "full_search_params": full,
            "tuned_params": tuned_params,
        }));
    }
    tell(
        t.observer,
        Event::Note(&format!(
            "the search over every group drifts more than the base on the training seeds; \
             tuning only {}, whose noise cannot move the estimate (--allow-more-drift keeps \
             the full search)",
            neutral.join(", ")
        )),
    );
    let narrow = Space::rl((**base).clone(), &neutral)?;
    *found = run_search(t, &narrow, None)?.after(found);
    *space = narrow;
    *train_tuned = summary_at(space, filter, &found.theta, train, scoring);
    Ok(serde_json::json!({
        "drifted_more": true,
        "fell_back": true,
        "constrained": false,
        "full_search_params": full,
        "tuned_params": neutral,
    }))
}

/// The tuned configuration as the file `tune` writes: ESKF TOML, or rl YAML (the `--config`
/// file's text `original` edited in place, or a new node file).
fn tuned_config_text(
    space: &Space,
    theta: &[f64],
    opts: &ScenarioOptions,
    original: Option<&str>,
    header: &str,
) -> Result<String> {
    let filter = opts.filter;
    Ok(match space {
        Space::Eskf { .. } => {
            let c = space
                .eskf_config(theta)
                .ok_or_else(|| anyhow::anyhow!("internal: no ESKF configuration"))?;
            write::eskf_toml_of(&c, header)?
        }
        Space::Rl { .. } => {
            let c = space
                .rl_config(theta)
                .ok_or_else(|| anyhow::anyhow!("internal: no rl configuration"))?;
            match original {
                Some(original) => {
                    write::edit_rl_yaml(original, None, &c, &header.replace('\n', "; "))?
                }
                None => {
                    let node = format!("{filter}_filter_node");
                    write::rl_yaml_of(
                        &c,
                        &node,
                        filter.core() == Core::Rl(FilterKind::Ukf),
                        header,
                    )?
                }
            }
        }
    })
}
