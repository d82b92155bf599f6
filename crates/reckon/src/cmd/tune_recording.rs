//! `reckon tune REC --config FILE --objective innovations`: noise parameters from a recording
//! without ground truth — the process noise of an rl filter (`--config rl.yaml`), or the
//! ESKF's noise densities and random walks (`--filter eskf --config robot.toml`).
//!
//! The recording is read once into memory (topics renamed by `--remap`) and split in time:
//! the first `--split` of its duration is tuned on, the rest validates (a filter started
//! afresh on it). The objective is the mean innovation NLL per update
//! ([`crate::tune::innovations`]; for the ESKF every applied update's innovation, summed by
//! the node: [`reckon_filter::eskf::InnovationTotals`]) plus a weak prior `10⁻³·|θ − θ₀|²` that keeps the
//! parameters the innovations do not see (e.g. the position noise of a filter that measures
//! no position) at their input values instead of wandering to a bound.
//!
//! When the tuned values score a higher innovation NLL than the input's on the held-out part,
//! they fit the tuning part's noise rather than the sensors': the input's values are then
//! written (the file's header and stderr say so; `--allow-worse-validation` writes the tuned
//! ones).

use anyhow::{Context, Result, anyhow, bail};
use reckon_core::Record;
use reckon_core::msg::TransformStamped;
use reckon_filter::FilterKind;
use reckon_filter::eskf::{EskfConfig, EskfNode};
use std::path::Path;

use super::tune::{
    Args, KEPT_NOTE, check_output, check_search_numbers, keep_start, params_json, progress_bar,
    write_output,
};
use crate::fusion::{Core, FilterName};
use crate::replay::for_each_record;
use crate::setup::{load_rl_config as load_config, topic_map};
use crate::tune::innovations::{InnovationTotals, innovation_stats};
use crate::tune::objective::FAILED;
use crate::tune::params::Space;
use crate::tune::{self, Search, write};

/// Weight of the prior pulling θ to the input file's values.
const PRIOR_WEIGHT: f64 = 1e-3;

fn row(label: &str, s: &InnovationTotals) -> String {
    let f = |v: Option<f64>| v.map(|v| format!("{v:.4}")).unwrap_or_else(|| "–".into());
    format!(
        "| {label} | {} | {} | {} |",
        f(s.mean_nll()),
        f(s.nis_per_dof()),
        s.updates
    )
}

/// Tunes `--config`'s noise on the recording's first `--split` and writes the tuned file.
pub(crate) fn run(args: &Args, input: &Path) -> Result<()> {
    let (config_path, outputs) = check_args(args, input)?;
    let filter = args.filter;
    let tfs = crate::setup::parse_tfs(&args.tf)?;
    let (train, valid) = split_recording(args, input)?;

    let (model, space) = Model::load(filter, config_path, args.node.as_deref(), &args.params)?;
    let theta0 = space.start();
    let stats = |theta: &[f64], recs: &[Record]| model.stats(&space, theta, &tfs, recs);
    let base = stats(&theta0, &train)?;
    if base.updates == 0 {
        bail!(
            "{}: the filter fused no measurement in the first {:.0} % of the recording (check \
             the topics of {} and --remap)",
            input.display(),
            args.split * 100.0,
            config_path.display()
        );
    }
    let found = search(args, &space, &theta0, &|theta| stats(theta, &train))?;
    let results = [
        ("training", "default", base),
        ("training", "tuned", stats(&found.theta, &train)?),
        ("validation", "default", stats(&theta0, &valid)?),
        ("validation", "tuned", stats(&found.theta, &valid)?),
    ];
    // a part without updates scores +∞: nothing shows the tuned values to be no worse
    let nll = |i: usize| results[i].2.mean_nll().unwrap_or(f64::INFINITY);
    let kept = keep_start(
        args.allow_worse_validation,
        nll(2),
        nll(3),
        &format!(
            "the held-out last {:.0} % of the recording (innovation NLL)",
            (1.0 - args.split) * 100.0
        ),
    );
    let written = if kept {
        theta0.clone()
    } else {
        found.theta.clone()
    };
    let mut header = note(input, filter, &results);
    if kept {
        header.push_str(KEPT_NOTE);
    }
    let text = model.tuned_text(&space, &written, config_path, args.node.as_deref(), &header)?;
    let outputs = write_output(outputs, &args.output, &text)?;
    let values = space.values(&written);
    // the tuned file is renamed into place only once the results were printed
    if args.json {
        return outputs.finish(&json_text(args, input, &results, &values, &found, kept));
    }
    outputs.finish(&table_text(&results))?;
    print_notes(model, args, &values, &found);
    Ok(())
}

/// The result rows: training and validation, each at the input's and at the tuned values.
type Results = [(&'static str, &'static str, InnovationTotals); 4];

/// Checks the recording, `--objective`, `--config`, `-o` and `--split`: the config and outputs.
fn check_args<'a>(args: &'a Args, input: &Path) -> Result<(&'a Path, crate::outputs::Outputs)> {
    if !input.exists() {
        bail!("{}: no such file or folder", input.display());
    }
    match args.objective.as_deref() {
        Some("innovations") => {}
        other => bail!(
            "on a recording --objective must be innovations (got {}): the truth-based objectives \
             (nll, drift, ape) need ground truth, which a recording does not have",
            other.unwrap_or("none")
        ),
    }
    let Some(config_path) = &args.config else {
        bail!(
            "tuning on a recording needs --config FILE (the rl YAML, or for --filter eskf the \
             ESKF TOML, to start from)"
        );
    };
    let outputs = check_output(args.filter, args)?;
    check_search_numbers(args)?;
    if !(args.split > 0.0 && args.split < 1.0) {
        bail!(
            "--split {}: expected a fraction between 0 and 1",
            args.split
        );
    }
    Ok((config_path, outputs))
}

/// The recording read and split at `--split` of its span: training, validation (both with /tf*).
fn split_recording(args: &Args, input: &Path) -> Result<(Vec<Record>, Vec<Record>)> {
    let mut records: Vec<Record> = Vec::new();
    for_each_record(input, &topic_map(&args.remap)?, |r| {
        records.push(r.clone());
        Ok(())
    })?;
    let (Some(first), Some(last)) = (
        records.iter().map(|r| r.log_time_ns).min(),
        records.iter().map(|r| r.log_time_ns).max(),
    ) else {
        bail!("{}: the recording has no messages", input.display());
    };
    let cut = first + ((last - first) as f64 * args.split) as i64;
    let is_tf = |r: &Record| r.topic == "/tf_static" || r.topic == "/tf";
    let train: Vec<Record> = records
        .iter()
        .filter(|r| r.log_time_ns < cut || is_tf(r))
        .cloned()
        .collect();
    let valid: Vec<Record> = records
        .into_iter()
        .filter(|r| r.log_time_ns >= cut || is_tf(r))
        .collect();
    Ok((train, valid))
}

/// Nelder–Mead from `theta0` on the mean innovation NLL of `train_stats` plus the prior.
fn search(
    args: &Args,
    space: &Space,
    theta0: &[f64],
    train_stats: &(dyn Fn(&[f64]) -> Result<InnovationTotals> + Sync),
) -> Result<tune::Found> {
    let cost = |theta: &[f64]| -> f64 {
        let prior: f64 = theta
            .iter()
            .zip(theta0)
            .map(|(a, b)| PRIOR_WEIGHT * (a - b).powi(2))
            .sum();
        match train_stats(theta).ok().and_then(|s| s.mean_nll()) {
            Some(v) if v.is_finite() => v + prior,
            _ => FAILED,
        }
    };
    let pb = progress_bar(args.max_iters * 2 + theta0.len() as u64 + 1, "tuning");
    let found = tune::search(
        space,
        &cost,
        &Search {
            max_iters: args.max_iters,
            tolerance: args.tolerance,
            step: -1.0,
        },
        &|n, best| {
            pb.set_position(n as u64);
            pb.set_message(format!("evaluations, best innovations {best:.4}"));
        },
    )?;
    pb.finish_and_clear();
    Ok(found)
}

/// The tuned file's header note: the command and the innovation NLL before and after.
fn note(input: &Path, filter: FilterName, results: &Results) -> String {
    format!(
        "reckon tune {} --objective innovations --filter {filter}: innovation NLL {:.4} -> {:.4} \
         (training), {:.4} -> {:.4} (validation)",
        input.display(),
        results[0].2.mean_nll().unwrap_or(f64::NAN),
        results[1].2.mean_nll().unwrap_or(f64::NAN),
        results[2].2.mean_nll().unwrap_or(f64::NAN),
        results[3].2.mean_nll().unwrap_or(f64::NAN),
    )
}

/// The `--json` object for stdout (one line).
fn json_text(
    args: &Args,
    input: &Path,
    results: &Results,
    values: &[(&str, f64)],
    found: &tune::Found,
    kept_start: bool,
) -> String {
    let rows: Vec<serde_json::Value> = results
        .iter()
        .map(|(set, which, s)| {
            serde_json::json!({"set": set, "config": which, "innovation_nll": s.mean_nll(),
                "nis_per_dof": s.nis_per_dof(), "updates": s.updates})
        })
        .collect();
    let params = params_json(values);
    serde_json::json!({
        "recording": input.display().to_string(),
        "filter": args.filter.to_string(),
        "objective": "innovations",
        "split": args.split,
        "params": params,
        "evaluations": found.evaluations,
        "iterations": found.iterations,
        "stopped": found.stopped,
        "search_wall_s": found.wall_s,
        "results": rows,
        "written": if kept_start { "start" } else { "tuned" },
        "output": args.output.display().to_string(),
    })
    .to_string()
        + "\n"
}

/// The result table for stdout.
fn table_text(results: &Results) -> String {
    let mut text = String::from(
        "| part, config | innovation NLL | NIS per dof | updates |\n|---|---|---|---|\n",
    );
    for (set, which, s) in results {
        text.push_str(&row(&format!("{set}, {which}"), s));
        text.push('\n');
    }
    text
}

/// The tuned values and the search's work, on stderr.
fn print_notes(model: Model, args: &Args, values: &[(&str, f64)], found: &tune::Found) {
    for (k, v) in values {
        match model {
            Model::Rl(_) => eprintln!("  {k} = {v:.4e} (scale of the input's process noise)"),
            Model::Eskf => eprintln!("  {k} = {v:.4e}"),
        }
    }
    eprintln!(
        "{} evaluations ({} iterations, {}) in {:.1} s; written to {}",
        found.evaluations,
        found.iterations,
        found.stopped,
        found.wall_s,
        args.output.display()
    );
}

/// The filter being tuned and how its innovations are scored.
#[derive(Clone, Copy)]
enum Model {
    Rl(FilterKind),
    Eskf,
}

impl Model {
    /// The model and its parameter space (restricted to `params`) from the file at `path`.
    fn load(
        filter: FilterName,
        path: &Path,
        node: Option<&str>,
        params: &[String],
    ) -> Result<(Model, Space)> {
        let kind = match filter.core() {
            Core::Rl(kind) => kind,
            Core::Integration => {
                bail!("--filter plain: plain integration has no noise parameters to tune")
            }
            Core::Eskf => {
                if path.extension().is_some_and(|e| {
                    e.eq_ignore_ascii_case("yaml") || e.eq_ignore_ascii_case("yml")
                }) {
                    bail!(
                        "--config {}: --filter eskf takes an ESKF TOML, not robot_localization YAML",
                        path.display()
                    );
                }
                let text = reckon_io::text_in::read_text(
                    path,
                    "configuration",
                    reckon_io::text_in::MAX_CONFIG_BYTES,
                )
                .with_context(|| format!("cannot read config {}", path.display()))?;
                let cfg = EskfConfig::from_toml_str(&text)
                    .map_err(|e| anyhow!("config {}: {e}", path.display()))?;
                cfg.validate()
                    .map_err(|e| anyhow!("config {}: {e}", path.display()))?;
                return Ok((Model::Eskf, Space::eskf(cfg, params)?));
            }
        };
        let (config, warnings) = load_config(path, node, kind)?;
        for w in &warnings {
            eprintln!("reckon tune: warning: {}: {w}", path.display());
        }
        Ok((Model::Rl(kind), Space::rl(config, params)?))
    }

    /// Innovation statistics of the filter at `theta` replayed over `records`.
    fn stats(
        self,
        space: &Space,
        theta: &[f64],
        tfs: &[TransformStamped],
        records: &[Record],
    ) -> Result<InnovationTotals> {
        match self {
            Model::Rl(kind) => {
                let c = space
                    .rl_config(theta)
                    .ok_or_else(|| anyhow!("internal: no rl configuration"))?;
                innovation_stats(c, kind, tfs, records)
            }
            Model::Eskf => {
                let c = space
                    .eskf_config(theta)
                    .ok_or_else(|| anyhow!("internal: no ESKF configuration"))?;
                let mut node = EskfNode::new(c);
                for t in tfs {
                    node.add_transform(t).map_err(|e| anyhow!("--tf: {e}"))?;
                }
                for r in records {
                    node.process(r);
                }
                Ok(node.innovations())
            }
        }
    }

    /// The tuned file: the input rl YAML with only its process noise changed, or the whole
    /// ESKF TOML.
    fn tuned_text(
        self,
        space: &Space,
        theta: &[f64],
        path: &Path,
        node: Option<&str>,
        note: &str,
    ) -> Result<String> {
        match self {
            Model::Rl(_) => {
                let tuned = space
                    .rl_config(theta)
                    .ok_or_else(|| anyhow!("internal: no rl configuration"))?;
                let original = std::fs::read_to_string(path)?;
                write::edit_rl_yaml(&original, node, &tuned, note)
            }
            Model::Eskf => {
                let tuned = space
                    .eskf_config(theta)
                    .ok_or_else(|| anyhow!("internal: no ESKF configuration"))?;
                write::eskf_toml_of(&tuned, note)
            }
        }
    }
}
