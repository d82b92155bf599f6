//! `reckon tune`: noise parameters from simulated runs, written as a configuration that
//! `fuse --config` and `study --config` load.

use anyhow::{Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

use crate::fusion::{Core, FilterName, eskf_profile, time_key};
use crate::setup::{FileConfig, load_config};
use crate::study::fmt_m;
use crate::tune::objective::Objective;
use crate::tune::params::{self, Space};
use crate::tune::{self, Dataset, Scoring, Search, Summary, write};
use reckon_core::limits;
use reckon_filter::FilterKind;

/// Tune a filter's noise parameters on simulated runs of a scenario (ground truth known) and
/// write the tuned configuration: rl YAML for ekf/ukf, ESKF TOML for eskf.
///
/// The default objective is the mean negative log-likelihood of the true position under the
/// filter's estimate and covariance, sampled along each run: it rewards accuracy and honest
/// covariance together. Objective, drift and ANEES are printed for the training seeds and
/// for as many disjoint validation seeds, before and after tuning. When the tuned values score
/// worse than the starting ones on the validation seeds (on a recording: its held-out part),
/// the starting values are written and tune says so (--allow-worse-validation writes the tuned
/// ones).
#[derive(clap::Args)]
pub(crate) struct Args {
    /// A recording (any format `fuse` reads) to tune on instead of simulated runs: needs
    /// `--config` (rl YAML) and `--objective innovations` (no ground truth).
    pub(crate) input: Option<PathBuf>,
    /// Built-in scenario name (see `reckon scenarios`) or a scenario TOML file.
    #[arg(long, default_value = "thesis-route")]
    pub(crate) scenario: String,
    /// Sensor set: wheel, wheel+gyro, wheel+imu, imu, each optionally +gnss (simulated runs).
    #[arg(long, required_unless_present = "input")]
    pub(crate) sensors: Option<reckon_filter::SensorSet>,
    /// Filter: ekf, ukf or eskf.
    #[arg(long, default_value_t = FilterName::Ekf)]
    pub(crate) filter: FilterName,
    /// Training seeds (seed indices 0..N of the base seed, as `reckon study`).
    #[arg(long, default_value_t = 10)]
    pub(crate) seeds: usize,
    /// Base seed. Default: the scenario's seed.
    #[arg(long)]
    pub(crate) seed: Option<u64>,
    /// Validation seeds (indices N..N+V, disjoint from the training seeds). Default: N.
    #[arg(long)]
    pub(crate) validation_seeds: Option<usize>,
    /// What to minimise: nll (default), drift (mean drift at --drift-times) or ape (RMS error)
    /// on simulated runs; innovations (mean NLL of the filter's own innovations) on a
    /// recording.
    #[arg(long)]
    pub(crate) objective: Option<String>,
    /// Recording: the fraction of its duration tuned on; the rest validates.
    #[arg(long, default_value_t = 0.5)]
    pub(crate) split: f64,
    /// Recording: static transform "PARENT CHILD X Y Z ROLL PITCH YAW", as `fuse --tf`.
    #[arg(long = "tf")]
    pub(crate) tf: Vec<String>,
    /// Recording: rename a topic, as `fuse --remap FROM:=TO`.
    #[arg(long = "remap", value_name = "FROM:=TO")]
    pub(crate) remap: Vec<String>,
    /// ROS 2 node whose parameters to use when the YAML file holds several.
    #[arg(long)]
    pub(crate) node: Option<String>,
    /// Comma-separated parameters to tune. ekf/ukf: q_position, q_orientation,
    /// q_linear_velocity, q_angular_velocity, q_linear_acceleration (process-noise scale per
    /// state group). eskf: imu.gyro_noise_density, imu.gyro_random_walk,
    /// imu.accel_noise_density, imu.accel_random_walk, wheel.slip_noise_m,
    /// wheel.speed_noise_density, wheel.lateral_noise_density, wheel.yaw_rate_noise,
    /// calibration.wheel_scale_random_walk, calibration.wheel_scale_sigma (the prior σ of the
    /// wheel-radius scale). Default: all that the sensor set uses.
    #[arg(long, value_delimiter = ',')]
    pub(crate) params: Vec<String>,
    /// Start from this configuration instead of the preset (rl YAML for ekf/ukf: the output
    /// keeps the file and changes only process_noise_covariance; ESKF TOML for eskf).
    #[arg(long)]
    pub(crate) config: Option<PathBuf>,
    /// Drift times (s after dead reckoning starts) for the report and `--objective drift`.
    #[arg(long, value_delimiter = ',', default_value = "5,30,60")]
    pub(crate) drift_times: Vec<f64>,
    /// NLL sample interval (s).
    #[arg(long, default_value_t = 1.0)]
    pub(crate) sample_s: f64,
    /// Nelder–Mead iteration budget.
    #[arg(long, default_value_t = 120)]
    pub(crate) max_iters: u64,
    /// Early stop: standard deviation of the simplex costs below this.
    #[arg(long, default_value_t = 2e-3)]
    pub(crate) tolerance: f64,
    /// Write the tuned configuration here (.yaml for ekf/ukf, .toml for eskf).
    #[arg(short = 'o', long = "output")]
    pub(crate) output: PathBuf,
    /// Print one JSON object on stdout instead of the table.
    #[arg(long)]
    pub(crate) json: bool,
    /// ekf/ukf: keep the search's result even when it drifts more than the base configuration
    /// on the training seeds (at any drift time, mean or p95). By default tune then searches
    /// again over only the process-noise groups that cannot move the estimate (no sensor
    /// measures them and no measured state's model reads them), so the covariance is tuned
    /// and the estimate stays the base's; where there is no such group (two_d_mode), over
    /// every group for the best objective among the points that drift no more than the base.
    #[arg(long)]
    pub(crate) allow_more_drift: bool,
    /// Write the tuned values even when they score worse than the starting ones on the
    /// validation seeds (or a recording's held-out part). By default the starting values are
    /// written then, and tune says so.
    #[arg(long)]
    pub(crate) allow_worse_validation: bool,
}

fn bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {msg} ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    pb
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

/// Nelder–Mead over `space` on the training runs, with a progress bar. With `within`, the
/// cost is [`tune::constrained_cost`]: no point that drifts more than that summary wins.
fn run_search(
    space: &Space,
    filter: FilterName,
    train: &Dataset,
    scoring: &Scoring,
    args: &Args,
    within: Option<&Summary>,
) -> Result<tune::Found> {
    let pb = bar(
        args.max_iters * 2 + space.params().len() as u64 + 1,
        "tuning",
    );
    let cost = |theta: &[f64]| {
        let s = summary_at(space, filter, theta, train, scoring);
        match within {
            Some(base) => tune::constrained_cost(&s, base),
            None => s.cost,
        }
    };
    let objective = scoring.objective;
    let found = tune::search(
        space,
        &cost,
        &Search {
            max_iters: args.max_iters,
            tolerance: args.tolerance,
            step: if matches!(space, Space::Rl { .. }) {
                RL_STEP_DECADES
            } else {
                0.5
            },
        },
        &|n, best| {
            pb.set_position(n as u64);
            pb.set_message(format!("evaluations, best {} {best:.4}", objective.name()));
        },
    )?;
    pb.finish_and_clear();
    Ok(found)
}

/// The rl simplex's first vertices lie two decades below the base scale of one group each: the
/// default process noise is one to three orders of magnitude off (ANEES 0.01–0.7 untuned), and
/// a one-decade simplex took 1.7× the evaluations to travel there (ukf wheel+gyro, 10 seeds:
/// 102 against 60).
const RL_STEP_DECADES: f64 = -2.0;

/// Objective, drift and ANEES of the runs of `data` at `theta`.
fn summary_at(
    space: &Space,
    filter: FilterName,
    theta: &[f64],
    data: &Dataset,
    scoring: &Scoring,
) -> Summary {
    tune::summarize(
        &tune::evaluate(space, filter, theta, data, scoring),
        scoring,
    )
}

fn summary_row(label: &str, s: &Summary) -> String {
    let mut row = format!("| {label} | {:.4} |", s.cost);
    for d in &s.drift {
        match d {
            Some(d) => row.push_str(&format!(" {} ({}) |", fmt_m(d.mean), fmt_m(d.p95))),
            None => row.push_str(" – |"),
        }
    }
    match s.anees {
        Some(a) => row.push_str(&format!(" {a:.3} |")),
        None => row.push_str(" – |"),
    }
    row
}

/// Checks that `-o` has the extension of `filter`'s configuration format and claims it
/// against the command's inputs (the recording, `--config`, the scenario file): the returned
/// [`Outputs`](crate::outputs::Outputs) writes it at the end.
pub(crate) fn check_output(filter: FilterName, args: &Args) -> Result<crate::outputs::Outputs> {
    let output = &args.output;
    let ext = output
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match (filter.core(), ext.as_str()) {
        (Core::Eskf, "toml") | (Core::Rl(_), "yaml" | "yml") => {}
        (Core::Eskf, _) => bail!(
            "-o {}: the ESKF's configuration is TOML (.toml)",
            output.display()
        ),
        _ => bail!(
            "-o {}: the {filter}'s configuration is robot_localization YAML (.yaml)",
            output.display()
        ),
    }
    let mut outputs = crate::outputs::Outputs::new();
    outputs.input(std::path::Path::new(&args.scenario));
    for p in [&args.input, &args.config].into_iter().flatten() {
        outputs.input(p);
    }
    outputs.claim("-o", output)?;
    Ok(outputs)
}

/// Writes `text` to the claimed `path` (a temporary, committed with every other output by
/// [`crate::outputs::Outputs::finish`] once the results are printed).
pub(crate) fn write_output(
    mut outputs: crate::outputs::Outputs,
    path: &std::path::Path,
    text: &str,
) -> Result<crate::outputs::Outputs> {
    outputs.write(path, text.as_bytes())?;
    Ok(outputs)
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub(crate) fn progress_bar(len: u64, what: &str) -> ProgressBar {
    bar(len, what)
}

pub(crate) fn run(args: Args) -> Result<()> {
    if let Some(input) = args.input.clone() {
        return super::tune_recording::run(&args, &input);
    }
    let (sensors, objective) = check_args(&args)?;
    let filter = args.filter;
    let outputs = check_output(filter, &args)?;
    let scenario = reckon_sim::load_scenario(&args.scenario)?;
    let n_val = args.validation_seeds.unwrap_or(args.seeds);
    check_dataset_size(&scenario, args.seeds + n_val)?;
    if objective == Objective::Drift {
        check_drift_times(&args.drift_times, &scenario, &sensors)?;
    }
    let base_seed = args.seed.unwrap_or(scenario.seed);
    let space = search_space(&args, filter, &sensors, &scenario)?;
    let scoring = Scoring {
        objective,
        drift_times_s: args.drift_times.clone(),
        sample_s: args.sample_s,
    };
    let (train, valid) = simulate_seeds(&args, &scenario, &sensors, base_seed, n_val)?;
    let training = Training {
        filter,
        data: &train,
        scoring: &scoring,
        args: &args,
    };
    let tuned = search_and_score(&training, space, &valid)?;
    let (space, found, summaries) = (&tuned.space, &tuned.found, &tuned.summaries);
    let kept = keep_start(
        args.allow_worse_validation,
        summaries[2].2.cost,
        summaries[3].2.cost,
        &format!("the validation seeds ({})", objective.name()),
    );
    let written = if kept {
        space.start()
    } else {
        found.theta.clone()
    };
    let values = space.values(&written);
    let evals_per_s = found.evaluations as f64 / found.wall_s.max(1e-9);
    let header = format!(
        "reckon tune --scenario {} --sensors {} --filter {filter} --seeds {} --seed {base_seed} \
         --objective {}\n{}{}",
        scenario.name,
        sensors,
        args.seeds,
        objective.name(),
        cost_line(objective, summaries),
        if kept { KEPT_NOTE } else { "" },
    );
    let text = tuned_config_text(space, &written, filter, &args, &header)?;
    let outputs = write_output(outputs, &args.output, &text)?;
    // the tuned file is renamed into place only once the results were printed
    if args.json {
        let run = RunInfo {
            scenario: &scenario.name,
            sensors: &sensors,
            objective,
            base_seed,
            n_val,
            kept_start: kept,
        };
        return outputs.finish(&json_text(&args, &run, &tuned, &values, evals_per_s));
    }
    outputs.finish(&table_text(&args, objective, summaries))?;
    print_notes(&args, objective, &values, found, evals_per_s);
    Ok(())
}

/// The note the written file's header ends with when it holds the starting values.
pub(crate) const KEPT_NOTE: &str =
    "; the tuned values scored worse on the held-out data, so these are the starting values";

/// Whether to write the starting values instead of the tuned ones: when the tuned values
/// score worse than the starting ones on the held-out data (`held_out`: which data and score,
/// for the message, "the validation seeds (nll)"), unless `allow_worse`. A search fits the data it is tuned on; values that
/// are worse on data it has not seen fit that data's noise, not the sensors', and a user who
/// asked for a tuned configuration is better served by the one known not to be worse. Says
/// so on stderr either way.
pub(crate) fn keep_start(allow_worse: bool, start: f64, tuned: f64, held_out: &str) -> bool {
    let worse = !matches!(
        tuned.partial_cmp(&start),
        Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
    );
    if !worse {
        return false;
    }
    if allow_worse {
        eprintln!(
            "reckon tune: warning: the tuned values score worse than the starting ones on \
             {held_out}: {start:.4} -> {tuned:.4}; written anyway (--allow-worse-validation)"
        );
        return false;
    }
    eprintln!(
        "reckon tune: the tuned values score worse than the starting ones on {held_out}: \
         {start:.4} -> {tuned:.4}. They fit the tuning data only, so the starting values are \
         written instead (--allow-worse-validation writes the tuned ones)"
    );
    true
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

/// Checks `--sensors`, `--objective` and the numbers of a simulated tune: the set's name, the
/// objective.
fn check_args(args: &Args) -> Result<(String, Objective)> {
    let Some(set) = args.sensors else {
        bail!("simulated tuning needs --sensors SET");
    };
    let sensors = set.to_string();
    let objective = Objective::parse(args.objective.as_deref().unwrap_or("nll"))?;
    check_search_numbers(args)?;
    limits::seeds("--seeds", args.seeds as u64)?;
    if let Some(v) = args.validation_seeds {
        limits::seeds("--validation-seeds", v as u64)?;
    }
    let all = args.seeds as u64 + args.validation_seeds.unwrap_or(args.seeds) as u64;
    limits::seeds("--seeds with --validation-seeds", all)?;
    crate::limits::drift_times("--drift-times", &args.drift_times)?;
    if args.drift_times.is_empty() && objective == Objective::Drift {
        bail!("--objective drift needs --drift-times");
    }
    limits::positive_span_s("--sample-s", args.sample_s)?;
    Ok((sensors, objective))
}

/// Checks the optimiser's numbers (both kinds of tune): `--max-iters`, `--tolerance`.
pub(crate) fn check_search_numbers(args: &Args) -> Result<()> {
    limits::count("--max-iters", args.max_iters, limits::MAX_ITERATIONS)?;
    limits::nonnegative("--tolerance", args.tolerance, 1e9)?;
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

/// What a simulated tune ran on, for its `--json` object.
struct RunInfo<'a> {
    scenario: &'a str,
    sensors: &'a str,
    objective: Objective,
    base_seed: u64,
    n_val: usize,
    /// The starting values were written (the tuned ones scored worse on validation).
    kept_start: bool,
}

/// What the searches found: the (maybe narrowed) space, result, summaries and drift guard.
struct Tuned {
    space: Space,
    found: tune::Found,
    summaries: [(&'static str, &'static str, Summary); 4],
    guard: serde_json::Value,
}

/// The search, the drift guard and the summaries of training and validation, default and tuned.
fn search_and_score(t: &Training<'_>, mut space: Space, valid: &Dataset) -> Result<Tuned> {
    let (filter, train, scoring, args) = (t.filter, t.data, t.scoring, t.args);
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
    let mut found = run_search(&space, filter, train, scoring, args, None)?;
    let mut train_tuned = summary_at(&space, filter, &found.theta, train, scoring);
    let guard = if args.allow_more_drift {
        serde_json::Value::Null
    } else {
        guard_drift(t, &mut space, &mut found, &mut train_tuned, &train_default)?
    };
    let summaries = [
        ("training", "default", train_default),
        ("training", "tuned", train_tuned),
        (
            "validation",
            "default",
            summary_at(&space, filter, &space.start(), valid, scoring),
        ),
        (
            "validation",
            "tuned",
            summary_at(&space, filter, &found.theta, valid, scoring),
        ),
    ];
    Ok(Tuned {
        space,
        found,
        summaries,
        guard,
    })
}

/// The `--json` object for stdout (one line).
fn json_text(
    args: &Args,
    run: &RunInfo<'_>,
    tuned: &Tuned,
    values: &[(&str, f64)],
    evals_per_s: f64,
) -> String {
    let found = &tuned.found;
    let rows: Vec<serde_json::Value> = tuned
        .summaries
        .iter()
        .map(|(set, which, s)| {
            let mut v = summary_json(s, &args.drift_times);
            v["set"] = serde_json::json!(set);
            v["config"] = serde_json::json!(which);
            v
        })
        .collect();
    let params = params_json(values);
    serde_json::json!({
            "scenario": run.scenario,
            "sensors": run.sensors,
            "filter": args.filter.to_string(),
            "objective": run.objective.name(),
            "base_seed": run.base_seed,
            "training_seeds": args.seeds,
            "validation_seeds": run.n_val,
            "params": params,
            "evaluations": found.evaluations,
            "iterations": found.iterations,
            "stopped": found.stopped,
            "search_wall_s": found.wall_s,
            "evaluations_per_s": evals_per_s,
            "results": rows,
            "drift_guard": tuned.guard,
            "written": if run.kept_start { "start" } else { "tuned" },
            "output": args.output.display().to_string(),
    })
    .to_string()
        + "\n"
}

/// The training (seeds 0..n) and validation (the next `n_val`) runs of the scenario.
fn simulate_seeds(
    args: &Args,
    scenario: &reckon_sim::Scenario,
    sensors: &str,
    base_seed: u64,
    n_val: usize,
) -> Result<(Dataset, Dataset)> {
    let pb = bar((args.seeds + n_val) as u64, "simulating");
    let train = Dataset::simulate(scenario, sensors, base_seed, 0..args.seeds, &|| pb.inc(1))?;
    let valid = Dataset::simulate(
        scenario,
        sensors,
        base_seed,
        args.seeds..args.seeds + n_val,
        &|| pb.inc(1),
    )?;
    pb.finish_and_clear();
    Ok((train, valid))
}

/// The written file's second header line: the objective before and after, training and
/// validation.
fn cost_line(objective: Objective, summaries: &[(&str, &str, Summary); 4]) -> String {
    format!(
        "training {}: {:.4} -> {:.4}; validation {}: {:.4} -> {:.4}",
        objective.name(),
        summaries[0].2.cost,
        summaries[1].2.cost,
        objective.name(),
        summaries[2].2.cost,
        summaries[3].2.cost,
    )
}

/// The search space: over the `--config` file's configuration, or the sensor set's preset
/// (rl) or default (ESKF), and the `--params` groups.
fn search_space(
    args: &Args,
    filter: FilterName,
    sensors: &str,
    scenario: &reckon_sim::Scenario,
) -> Result<Space> {
    let input = match &args.config {
        Some(p) => {
            let c = load_config(p)?;
            crate::setup::check_applies(&c, &[filter])?;
            for w in &c.warnings {
                eprintln!("reckon tune: warning: {}: {w}", p.display());
            }
            Some(c)
        }
        None => None,
    };
    let space = match (filter.core(), input.as_ref().map(|c| &c.config)) {
        (Core::Eskf, Some(FileConfig::Eskf(c))) => Space::eskf((**c).clone(), &args.params)?,
        (Core::Eskf, _) => {
            let c = reckon_filter::eskf::EskfConfig::for_sensor_set(
                sensors,
                eskf_profile(&scenario.imu.profile)?,
            )
            .map_err(|e| anyhow::anyhow!("--sensors {}: {e}", sensors))?;
            Space::eskf(c, &args.params)?
        }
        (_, Some(FileConfig::Rl(c))) => Space::rl((**c).clone(), &args.params)?,
        (_, _) => {
            let mut c = reckon_filter::preset(sensors)
                .map_err(|e| anyhow::anyhow!("--sensors {}: {e}", sensors))?;
            // tune writes rl parameters, which rl runs without reckon's preset rules: what
            // it scores must be what its file does
            c.preset_rules = None;
            Space::rl(c, &args.params)?
        }
    };
    Ok(space)
}

/// What every search and evaluation of one tune shares.
struct Training<'a> {
    filter: FilterName,
    data: &'a Dataset,
    scoring: &'a Scoring,
    args: &'a Args,
}

/// The drift guard (rl): when the tuned noise drifts more than the base on the training
/// seeds, search again, over the groups that cannot move the estimate where there are some,
/// else within the base's drift; `found`, `space` and `train_tuned` become the new search's.
/// Returns the guard's report (`null` when the first search stands).
fn guard_drift(
    t: &Training<'_>,
    space: &mut Space,
    found: &mut tune::Found,
    train_tuned: &mut Summary,
    train_default: &Summary,
) -> Result<serde_json::Value> {
    let (filter, train, scoring, args) = (t.filter, t.data, t.scoring, t.args);
    let Space::Rl { base, params } = &*space else {
        return Ok(serde_json::Value::Null);
    };
    let drifts_more = tune::drift_excess(train_tuned, train_default) > 0.0;
    if !drifts_more {
        return Ok(serde_json::Value::Null);
    }
    let neutral: Vec<String> = params::rl_estimate_neutral(base)
        .into_iter()
        .filter(|n| params.iter().any(|p| p.name == *n))
        .map(String::from)
        .collect();
    let full: serde_json::Map<String, serde_json::Value> = space
        .values(&found.theta)
        .iter()
        .map(|(k, v)| (k.to_string(), serde_json::json!(v)))
        .collect();
    if neutral.is_empty() || neutral.len() == params.len() {
        eprintln!(
            "reckon tune: the tuned noise drifts more than the base on the training seeds, \
             and no process-noise group of this configuration leaves the estimate as it \
             is; searching again for the best {} that drifts no more than the base \
             (--allow-more-drift keeps the first search)",
            scoring.objective.name()
        );
        let tuned_params: Vec<&str> = params.iter().map(|p| p.name).collect();
        *found = run_search(space, filter, train, scoring, args, Some(train_default))?.after(found);
        *train_tuned = summary_at(space, filter, &found.theta, train, scoring);
        return Ok(serde_json::json!({
            "drifted_more": true,
            "fell_back": true,
            "constrained": true,
            "full_search_params": full,
            "tuned_params": tuned_params,
        }));
    }
    eprintln!(
        "reckon tune: the search over every group drifts more than the base on the \
         training seeds; tuning only {}, whose noise cannot move the estimate \
         (--allow-more-drift keeps the full search)",
        neutral.join(", ")
    );
    let narrow = Space::rl((**base).clone(), &neutral)?;
    *found = run_search(&narrow, filter, train, scoring, args, None)?.after(found);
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
/// file edited in place, or a new node file).
fn tuned_config_text(
    space: &Space,
    theta: &[f64],
    filter: FilterName,
    args: &Args,
    header: &str,
) -> Result<String> {
    Ok(match (space, filter) {
        (Space::Eskf { .. }, _) => {
            let c = space
                .eskf_config(theta)
                .ok_or_else(|| anyhow::anyhow!("internal: no ESKF configuration"))?;
            write::eskf_toml_of(&c, header)?
        }
        (Space::Rl { .. }, _) => {
            let c = space
                .rl_config(theta)
                .ok_or_else(|| anyhow::anyhow!("internal: no rl configuration"))?;
            match &args.config {
                Some(path) => {
                    let original = std::fs::read_to_string(path)?;
                    write::edit_rl_yaml(&original, None, &c, &header.replace('\n', "; "))?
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

/// The result table for stdout.
fn table_text(args: &Args, objective: Objective, summaries: &[(&str, &str, Summary); 4]) -> String {
    let mut head = format!("| seeds, config | {} |", objective.name());
    let mut rule = String::from("|---|---|");
    for t in &args.drift_times {
        head.push_str(&format!(" drift {t} s |"));
        rule.push_str("---|");
    }
    head.push_str(" ANEES |");
    rule.push_str("---|");
    let mut text = format!("{head}\n{rule}\n");
    for (set, which, s) in summaries {
        text.push_str(&summary_row(&format!("{set}, {which}"), s));
        text.push('\n');
    }
    text
}

/// The tuned values and the search's work, on stderr.
fn print_notes(
    args: &Args,
    objective: Objective,
    values: &[(&str, f64)],
    found: &tune::Found,
    evals_per_s: f64,
) {
    for (k, v) in values {
        eprintln!("  {k} = {v:.4e}");
    }
    eprintln!(
        "best training {}: {:.4}; {} evaluations ({} iterations, {}) in {:.1} s: \
         {evals_per_s:.2} evaluations/s ({:.1} runs/s); written to {}",
        objective.name(),
        found.cost,
        found.evaluations,
        found.iterations,
        found.stopped,
        found.wall_s,
        evals_per_s * args.seeds as f64,
        args.output.display()
    );
}

/// The tuned parameters as a JSON object (name → value).
pub(crate) fn params_json(values: &[(&str, f64)]) -> serde_json::Map<String, serde_json::Value> {
    values
        .iter()
        .map(|(k, v)| (k.to_string(), serde_json::json!(v)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::keep_start;

    /// Issue 34 (S5): tuned values worse on the held-out data were written without a word.
    /// The starting values are kept when the tuned ones score higher there (or cannot be
    /// scored), unless the user allows it.
    #[test]
    fn issue34_the_starting_values_are_kept_when_the_tuned_ones_are_worse_held_out() {
        assert!(keep_start(false, 3.53, 88.8, "test"));
        assert!(keep_start(false, 3.53, f64::INFINITY, "test"));
        assert!(keep_start(false, 3.53, f64::NAN, "test"));
        assert!(!keep_start(false, 3.53, 3.53, "test"));
        assert!(!keep_start(false, 3.53, 2.0, "test"));
        assert!(!keep_start(true, 3.53, 88.8, "test"));
    }
}
