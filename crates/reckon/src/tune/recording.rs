//! Tuning on a recording without ground truth (`reckon tune REC --config FILE --objective
//! innovations`): the process noise of an rl filter (`--config rl.yaml`), or the ESKF's noise
//! densities and random walks (`--filter eskf --config robot.toml`).
//!
//! The recording is opened once ([`crate::replay::Source`]), read into memory (topics renamed
//! by `--remap`) and split in time: the first `--split` of its duration is tuned on, the rest
//! validates (a filter started afresh on it). The objective is the mean innovation NLL per
//! update ([`super::innovations`]; for the ESKF every applied update's innovation, summed by
//! the node: [`reckon_filter::eskf::InnovationTotals`]) plus a weak prior `10⁻³·|θ − θ₀|²`
//! that keeps the parameters the innovations do not see (e.g. the position noise of a filter
//! that measures no position) at their input values instead of wandering to a bound.
//!
//! When the tuned values score a higher innovation NLL than the input's on the held-out part,
//! they fit the tuning part's noise rather than the sensors': the input's values are then
//! written (the file's header and the notes say so; `allow_worse_validation` writes the tuned
//! ones).

use anyhow::{Result, anyhow, bail};
use reckon_core::Record;
use reckon_core::msg::TransformStamped;
use reckon_filter::FilterKind;
use reckon_filter::eskf::{EskfConfig, EskfNode};
use std::path::{Path, PathBuf};

use super::innovations::{InnovationTotals, innovation_stats};
use super::objective::FAILED;
use super::params::Space;
use super::{Event, Found, Observer, Search, tell, write};
use crate::fusion::{Core, FilterName};
use crate::replay::{Source, for_each_wanted_record};
use crate::setup::{parse_rl_config, read_config_text, topic_map};

/// Weight of the prior pulling θ to the input file's values.
const PRIOR_WEIGHT: f64 = 1e-3;

/// What to tune and how: `reckon tune REC`'s flags (the error messages name the flags).
#[derive(Debug, Clone)]
pub struct RecordingOptions {
    /// The recording, any format `fuse` reads.
    pub input: PathBuf,
    /// Filter: ekf, ukf (rl YAML) or eskf (ESKF TOML) (`--filter`).
    pub filter: FilterName,
    /// The configuration to start from (`--config`).
    pub config: PathBuf,
    /// The ROS 2 node whose parameters to use when the YAML file holds several (`--node`).
    pub node: Option<String>,
    /// Parameters to tune; empty: all of the configuration's (`--params`).
    pub params: Vec<String>,
    /// The fraction of the recording's duration tuned on, in (0, 1); the rest validates
    /// (`--split`).
    pub split: f64,
    /// Static transforms "PARENT CHILD X Y Z ROLL PITCH YAW" (`--tf`).
    pub tf: Vec<String>,
    /// Topic renames `FROM:=TO` (`--remap`).
    pub remap: Vec<String>,
    /// Nelder–Mead iteration budget (`--max-iters`).
    pub max_iters: u64,
    /// Early stop below this standard deviation of the simplex costs (`--tolerance`).
    pub tolerance: f64,
    /// Write the tuned values even when they score worse on the held-out part
    /// (`--allow-worse-validation`).
    pub allow_worse_validation: bool,
}

impl RecordingOptions {
    /// Checks that the recording exists, `--max-iters`, `--tolerance` and `--split`.
    /// [`tune_recording`] checks them too; a front end calls this first to refuse bad input
    /// before other work.
    pub fn check(&self) -> Result<()> {
        if !self.input.exists() {
            bail!("{}: no such file or folder", self.input.display());
        }
        super::check_search_numbers(self.max_iters, self.tolerance)?;
        if !(self.split > 0.0 && self.split < 1.0) {
            bail!(
                "--split {}: expected a fraction between 0 and 1",
                self.split
            );
        }
        Ok(())
    }
}

/// One row of the result table: which part, which values, their innovation statistics.
#[derive(Debug, Clone)]
pub struct RecordingRow {
    /// `training` (the first `split`) or `validation` (the rest).
    pub set: &'static str,
    /// `default` (the input's values) or `tuned`.
    pub config: &'static str,
    /// The filter's innovation statistics over that part.
    pub totals: InnovationTotals,
}

/// What a tune on a recording found and what it writes.
#[derive(Debug, Clone)]
pub struct RecordingTuned {
    /// The filter model tuned.
    pub model: Model,
    /// The search's result.
    pub found: Found,
    /// Training default, training tuned, validation default, validation tuned.
    pub rows: [RecordingRow; 4],
    /// The input's values are written: the tuned ones scored worse on the held-out part.
    pub kept_start: bool,
    /// The written parameters (name → value; for rl, scales of the input's process noise).
    pub values: Vec<(&'static str, f64)>,
    /// The tuned configuration file: the input rl YAML with only its process noise
    /// changed, or the whole ESKF TOML.
    pub text: String,
}

impl RecordingTuned {
    /// The `tune --json` object of a tune on `opts`, `output` being where the file is
    /// written.
    pub fn json(&self, opts: &RecordingOptions, output: &Path) -> serde_json::Value {
        let found = &self.found;
        let rows: Vec<serde_json::Value> = self
            .rows
            .iter()
            .map(|r| {
                let s = &r.totals;
                serde_json::json!({"set": r.set, "config": r.config,
                    "innovation_nll": s.mean_nll(), "nis_per_dof": s.nis_per_dof(),
                    "updates": s.updates})
            })
            .collect();
        serde_json::json!({
            "recording": opts.input.display().to_string(),
            "filter": opts.filter.to_string(),
            "objective": "innovations",
            "split": opts.split,
            "params": super::params_json(&self.values),
            "evaluations": found.evaluations,
            "iterations": found.iterations,
            "stopped": found.stopped,
            "search_wall_s": found.wall_s,
            "results": rows,
            "written": if self.kept_start { "start" } else { "tuned" },
            "output": output.display().to_string(),
        })
    }
}

/// Tunes `opts.config`'s noise on the recording's first `opts.split` and scores both parts at
/// the input's and the tuned values. Progress and notes go to `observer`.
pub fn tune_recording(
    opts: &RecordingOptions,
    observer: Option<Observer<'_>>,
) -> Result<RecordingTuned> {
    opts.check()?;
    let (input, config_path) = (opts.input.as_path(), opts.config.as_path());
    let tfs = crate::setup::parse_tfs(&opts.tf)?;
    let (train, valid) = split_recording(opts, &tfs)?;
    let (model, space, original) = Model::load(opts, observer)?;
    let theta0 = space.start();
    let stats = |theta: &[f64], recs: &[Record]| model.stats(&space, theta, &tfs, recs);
    let base = stats(&theta0, &train)?;
    if base.updates == 0 {
        bail!(
            "{}: the filter fused no measurement in the first {:.0} % of the recording (check \
             the topics of {} and --remap)",
            input.display(),
            opts.split * 100.0,
            config_path.display()
        );
    }
    let found = search(
        opts,
        &space,
        &theta0,
        &|theta| stats(theta, &train),
        observer,
    )?;
    let row = |set, config, totals| RecordingRow {
        set,
        config,
        totals,
    };
    let rows = [
        row("training", "default", base),
        row("training", "tuned", stats(&found.theta, &train)?),
        row("validation", "default", stats(&theta0, &valid)?),
        row("validation", "tuned", stats(&found.theta, &valid)?),
    ];
    // a part without updates scores +∞: nothing shows the tuned values to be no worse
    let nll = |i: usize| rows[i].totals.mean_nll().unwrap_or(f64::INFINITY);
    let kept = super::decide_kept(
        opts.allow_worse_validation,
        nll(2),
        nll(3),
        &format!(
            "the held-out last {:.0} % of the recording (innovation NLL)",
            (1.0 - opts.split) * 100.0
        ),
        observer,
    );
    let written = if kept {
        theta0.clone()
    } else {
        found.theta.clone()
    };
    let mut header = note(input, opts.filter, &rows);
    if kept {
        header.push_str(super::KEPT_NOTE);
    }
    let text = model.tuned_text(&space, &written, &original, opts.node.as_deref(), &header)?;
    let values = space.values(&written);
    Ok(RecordingTuned {
        model,
        found,
        rows,
        kept_start: kept,
        values,
        text,
    })
}

/// The recording read once and split at `--split` of its span: training, validation (both
/// with /tf*; the /tf_static transforms the `--tf` values `tfs` replace taken out).
fn split_recording(
    opts: &RecordingOptions,
    tfs: &[TransformStamped],
) -> Result<(Vec<Record>, Vec<Record>)> {
    let input = opts.input.as_path();
    let map = topic_map(&opts.remap)?;
    let source = Source::open(input, &map, reckon_io::read_ahead::ReadMode::Inline)?;
    let mut records: Vec<Record> = Vec::new();
    for_each_wanted_record(source, |_| true, &mut |_, r| {
        if let Some(r) = r {
            records.push(r.clone());
        }
        Ok(())
    })?;
    let (Some(first), Some(last)) = (
        records.iter().map(|r| r.log_time_ns).min(),
        records.iter().map(|r| r.log_time_ns).max(),
    ) else {
        bail!("{}: the recording has no messages", input.display());
    };
    crate::setup::TfPrecedence::new("reckon tune", tfs).screen_all(&mut records);
    let cut = first + ((last - first) as f64 * opts.split) as i64;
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
    opts: &RecordingOptions,
    space: &Space,
    theta0: &[f64],
    train_stats: &(dyn Fn(&[f64]) -> Result<InnovationTotals> + Sync),
    observer: Option<Observer<'_>>,
) -> Result<Found> {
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
    let search = Search {
        max_iters: opts.max_iters,
        tolerance: opts.tolerance,
        step: -1.0,
    };
    super::observed_search(space, &cost, &search, observer)
}

/// The tuned file's header note: the command and the innovation NLL before and after.
fn note(input: &Path, filter: FilterName, rows: &[RecordingRow; 4]) -> String {
    let nll = |i: usize| rows[i].totals.mean_nll().unwrap_or(f64::NAN);
    format!(
        "reckon tune {} --objective innovations --filter {filter}: innovation NLL {:.4} -> {:.4} \
         (training), {:.4} -> {:.4} (validation)",
        input.display(),
        nll(0),
        nll(1),
        nll(2),
        nll(3),
    )
}

/// The filter being tuned and how its innovations are scored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Model {
    /// A robot_localization filter: the parameters scale the input's process noise.
    Rl(FilterKind),
    /// The error-state filter: the parameters are its noise densities and random walks.
    Eskf,
}

impl Model {
    /// What a tuned value is, for the line that prints it (after the value).
    pub fn value_note(self) -> &'static str {
        match self {
            Model::Rl(_) => " (scale of the input's process noise)",
            Model::Eskf => "",
        }
    }

    /// The model, its parameter space (restricted to `--params`) and the text of `--config`
    /// (read once: the tuned file is made from it).
    fn load(
        opts: &RecordingOptions,
        observer: Option<Observer<'_>>,
    ) -> Result<(Model, Space, String)> {
        let (path, params) = (opts.config.as_path(), &opts.params);
        let kind = match opts.filter.core() {
            Core::Rl(kind) => kind,
            Core::Integration => return Err(reckon_filter::NotTunable(opts.filter).into()),
            Core::Eskf => {
                if reckon_filter::ConfigFormat::RlYaml.matches(path) {
                    bail!(
                        "--config {}: --filter eskf takes an ESKF TOML, not robot_localization YAML",
                        path.display()
                    );
                }
                let text = read_config_text(path)?;
                let cfg = EskfConfig::from_toml_str(&text)
                    .map_err(|e| anyhow!("config {}: {e}", path.display()))?;
                cfg.validate()
                    .map_err(|e| anyhow!("config {}: {e}", path.display()))?;
                return Ok((Model::Eskf, Space::eskf(cfg, params)?, text));
            }
        };
        let text = read_config_text(path)?;
        let (config, warnings) = parse_rl_config(path, &text, opts.node.as_deref(), kind)?;
        super::check_rl_yaml(path)?;
        for w in &warnings {
            tell(
                observer,
                Event::Note(&format!("warning: {}: {w}", path.display())),
            );
        }
        Ok((Model::Rl(kind), Space::rl(config, params)?, text))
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

    /// The tuned file: the input rl YAML (`original`) with only its process noise changed, or
    /// the whole ESKF TOML.
    fn tuned_text(
        self,
        space: &Space,
        theta: &[f64],
        original: &str,
        node: Option<&str>,
        note: &str,
    ) -> Result<String> {
        match self {
            Model::Rl(_) => {
                let tuned = space
                    .rl_config(theta)
                    .ok_or_else(|| anyhow!("internal: no rl configuration"))?;
                write::edit_rl_yaml(original, node, &tuned, note)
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
