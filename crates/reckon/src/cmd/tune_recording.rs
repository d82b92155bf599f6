//! `reckon tune REC --config FILE --objective innovations`: the flags of a tune on a recording
//! handed to [`crate::tune::recording`], its table (or `--json`) on stdout and the tuned file
//! written.

use anyhow::{Result, bail};
use std::path::Path;

use super::tune::{Args, Bars, check_output, finish};
use crate::tune::innovations::InnovationTotals;
use crate::tune::recording::{RecordingOptions, RecordingTuned, tune_recording};

/// Tunes `--config`'s noise on the recording's first `--split` and writes the tuned file.
pub(crate) fn run(args: &Args, input: &Path) -> Result<()> {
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
    finish(outputs, args, &tuned.text, &table_text(&tuned))?;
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

fn row(label: &str, s: &InnovationTotals) -> String {
    let f = |v: Option<f64>| v.map(|v| format!("{v:.4}")).unwrap_or_else(|| "–".into());
    format!(
        "| {label} | {} | {} | {} |",
        f(s.mean_nll()),
        f(s.nis_per_dof()),
        s.updates
    )
}

/// The result table for stdout.
fn table_text(tuned: &RecordingTuned) -> String {
    let mut text = String::from(
        "| part, config | innovation NLL | NIS per dof | updates |\n|---|---|---|---|\n",
    );
    for r in &tuned.rows {
        text.push_str(&row(&format!("{}, {}", r.set, r.config), &r.totals));
        text.push('\n');
    }
    text
}
