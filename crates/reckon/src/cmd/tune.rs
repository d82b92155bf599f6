//! `reckon tune`: the flags, handed to [`crate::tune::scenario`] (simulated runs) or, with a
//! recording (`reckon tune REC --config FILE --objective innovations`), to
//! [`crate::tune::recording`]; the progress bars, the table (or `--json`) on stdout, the notes
//! on stderr, and the tuned configuration that `fuse --config` and `study --config` load
//! written to `-o`.

use anyhow::{Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::fusion::FilterName;
use crate::study::fmt_m;
use crate::tune::innovations::InnovationTotals;
use crate::tune::objective::Objective;
use crate::tune::recording::{RecordingOptions, RecordingTuned, tune_recording};
use crate::tune::scenario::{ScenarioOptions, ScenarioTuned, tune_scenario};
use crate::tune::{Event, Summary};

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

/// A tune's events drawn on stderr: a progress bar per stage (hidden when stderr is not a
/// terminal), notes as `reckon tune: …` lines.
struct Bars {
    /// The objective's name, for the search bar's message.
    objective: &'static str,
    bar: Mutex<Option<ProgressBar>>,
}

impl Bars {
    fn new(objective: &'static str) -> Self {
        Bars {
            objective,
            bar: Mutex::new(None),
        }
    }

    fn event(&self, e: Event<'_>) {
        let mut bar = self.bar.lock().unwrap_or_else(|e| e.into_inner());
        match e {
            Event::Start { stage, len } => {
                let pb = ProgressBar::new(len);
                pb.set_style(
                    ProgressStyle::with_template(
                        "{prefix} [{bar:30}] {pos}/{len} {msg} ({elapsed})",
                    )
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .progress_chars("=> "),
                );
                pb.set_prefix(stage);
                *bar = Some(pb);
            }
            Event::Step { done, best } => {
                if let Some(pb) = bar.as_ref() {
                    // steps end on several threads: never move back
                    pb.set_position(done.max(pb.position()));
                    if let Some(best) = best {
                        pb.set_message(format!("evaluations, best {} {best:.4}", self.objective));
                    }
                }
            }
            Event::Finish => {
                if let Some(pb) = bar.take() {
                    pb.finish_and_clear();
                }
            }
            Event::Note(note) => eprintln!("reckon tune: {note}"),
        }
    }
}

/// Checks that `-o` has the extension of `filter`'s configuration format and claims it
/// against the command's inputs (the recording, `--config`, the scenario file): the returned
/// [`Outputs`](crate::outputs::Outputs) writes it at the end.
fn check_output(filter: FilterName, args: &Args) -> Result<crate::outputs::Outputs> {
    let output = &args.output;
    filter
        .tuned_format()?
        .check_extension(filter, output)
        .map_err(|e| anyhow::anyhow!("-o {}: {e}", output.display()))?;
    let mut outputs = crate::outputs::Outputs::new();
    outputs.input(std::path::Path::new(&args.scenario));
    for p in [&args.input, &args.config].into_iter().flatten() {
        outputs.input(p);
    }
    outputs.claim("-o", output)?;
    Ok(outputs)
}

/// Writes the tuned file and then stdout: `-o` is renamed into place only once `stdout` was
/// printed ([`crate::outputs::Outputs::finish`]).
fn finish(
    mut outputs: crate::outputs::Outputs,
    args: &Args,
    text: &str,
    stdout: &str,
) -> Result<()> {
    outputs.write(&args.output, text.as_bytes())?;
    outputs.finish(stdout)
}

pub(crate) fn run(args: Args) -> Result<()> {
    if let Some(input) = args.input.clone() {
        return run_recording(&args, &input);
    }
    let Some(sensors) = args.sensors else {
        bail!("simulated tuning needs --sensors SET");
    };
    let objective = Objective::parse(args.objective.as_deref().unwrap_or("nll"))?;
    let opts = ScenarioOptions {
        scenario: args.scenario.clone(),
        sensors,
        filter: args.filter,
        seeds: args.seeds,
        seed: args.seed,
        validation_seeds: args.validation_seeds,
        objective,
        params: args.params.clone(),
        config: args.config.clone(),
        drift_times: args.drift_times.clone(),
        sample_s: args.sample_s,
        max_iters: args.max_iters,
        tolerance: args.tolerance,
        allow_more_drift: args.allow_more_drift,
        allow_worse_validation: args.allow_worse_validation,
    };
    opts.check()?;
    let outputs = check_output(args.filter, &args)?;
    let bars = Bars::new(objective.name());
    let tuned = tune_scenario(&opts, Some(&|e| bars.event(e)))?;
    if args.json {
        let json = tuned.json(&args.output).to_string() + "\n";
        return finish(outputs, &args, &tuned.text, &json);
    }
    finish(outputs, &args, &tuned.text, &table_text(&tuned))?;
    for (k, v) in &tuned.values {
        eprintln!("  {k} = {v:.4e}");
    }
    let (found, evals_per_s) = (&tuned.found, tuned.evaluations_per_s());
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
    Ok(())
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

/// The result table for stdout.
fn table_text(tuned: &ScenarioTuned) -> String {
    let mut head = format!("| seeds, config | {} |", tuned.objective.name());
    let mut rule = String::from("|---|---|");
    for t in &tuned.drift_times {
        head.push_str(&format!(" drift {t} s |"));
        rule.push_str("---|");
    }
    head.push_str(" ANEES |");
    rule.push_str("---|");
    let mut text = format!("{head}\n{rule}\n");
    for r in &tuned.rows {
        text.push_str(&summary_row(
            &format!("{}, {}", r.set, r.config),
            &r.summary,
        ));
        text.push('\n');
    }
    text
}

/// Tunes `--config`'s noise on the recording's first `--split` and writes the tuned file.
fn run_recording(args: &Args, input: &Path) -> Result<()> {
    match args.objective.as_deref() {
        Some("innovations") => {}
        other => bail!(
            "on a recording --objective must be innovations (got {}): the truth-based objectives \
             (nll, drift, ape) need ground truth, which a recording does not have",
            other.unwrap_or("none")
        ),
    }
    let Some(config) = &args.config else {
        bail!(
            "tuning on a recording needs --config FILE (the rl YAML, or for --filter eskf the \
             ESKF TOML, to start from)"
        );
    };
    let opts = RecordingOptions {
        input: input.to_path_buf(),
        filter: args.filter,
        config: config.clone(),
        node: args.node.clone(),
        params: args.params.clone(),
        split: args.split,
        tf: args.tf.clone(),
        remap: args.remap.clone(),
        max_iters: args.max_iters,
        tolerance: args.tolerance,
        allow_worse_validation: args.allow_worse_validation,
    };
    opts.check()?;
    let outputs = check_output(args.filter, args)?;
    let bars = Bars::new("innovations");
    let tuned = tune_recording(&opts, Some(&|e| bars.event(e)))?;
    if args.json {
        let json = tuned.json(&opts, &args.output).to_string() + "\n";
        return finish(outputs, args, &tuned.text, &json);
    }
    finish(outputs, args, &tuned.text, &recording_table_text(&tuned))?;
    for (k, v) in &tuned.values {
        eprintln!("  {k} = {v:.4e}{}", tuned.model.value_note());
    }
    let found = &tuned.found;
    eprintln!(
        "{} evaluations ({} iterations, {}) in {:.1} s; written to {}",
        found.evaluations,
        found.iterations,
        found.stopped,
        found.wall_s,
        args.output.display()
    );
    Ok(())
}

fn innovations_row(label: &str, s: &InnovationTotals) -> String {
    let f = |v: Option<f64>| v.map(|v| format!("{v:.4}")).unwrap_or_else(|| "–".into());
    format!(
        "| {label} | {} | {} | {} |",
        f(s.mean_nll()),
        f(s.nis_per_dof()),
        s.updates
    )
}

/// The result table of a tune on a recording, for stdout.
fn recording_table_text(tuned: &RecordingTuned) -> String {
    let mut text = String::from(
        "| part, config | innovation NLL | NIS per dof | updates |\n|---|---|---|---|\n",
    );
    for r in &tuned.rows {
        text.push_str(&innovations_row(
            &format!("{}, {}", r.set, r.config),
            &r.totals,
        ));
        text.push('\n');
    }
    text
}
