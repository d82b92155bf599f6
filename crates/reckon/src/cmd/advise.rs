//! `reckon advise`: the cheapest sensor configuration meeting accuracy requirements, the
//! cost/accuracy frontier and the longest GNSS outage per sensor set (see `crate::advise`).

use crate::advise::answer::Answer;
use crate::advise::costs::Costs;
use crate::advise::options::AdviseOptions;
use crate::advise::shard::Part;
use crate::advise::{Plan, emit, report};
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

/// Search sensor sets, IMU grades, encoder resolutions, rates and filters for the cheapest
/// configuration whose drift over seeds meets every requirement.
#[derive(clap::Args)]
pub(crate) struct Args {
    #[command(flatten)]
    pub(crate) search: AdviseOptions,
    /// Print one JSON object on stdout instead of the text answer.
    #[arg(long)]
    pub(crate) json: bool,
    /// Write the HTML report (frontier plot) here.
    #[arg(long)]
    pub(crate) report: Option<PathBuf>,
    /// Write the chosen configuration as DIR/scenario.toml.
    #[arg(long)]
    pub(crate) emit: Option<PathBuf>,
    /// Run only slice K of N (hardware groups g with g mod N = K); needs -o. `auto`: K and N
    /// of this task of a job array (Slurm, Kubernetes Indexed Job with --shards, AWS Batch).
    #[arg(long)]
    pub(crate) shard: Option<String>,
    /// With `--shard auto`: the number of shards, where the scheduler does not say it
    /// (Kubernetes: the Job's completions); checked against it where it does.
    #[arg(long)]
    pub(crate) shards: Option<usize>,
    /// Write the (part) results here, for `reckon merge`; `{index}` and `{count}` in the
    /// name become the shard's.
    #[arg(short = 'o', long = "output")]
    pub(crate) output: Option<PathBuf>,
    /// Simulate every drive to its end, not only as far as its measured window needs (the
    /// same answer, slower: to check that it is).
    #[arg(long, hide = true)]
    pub(crate) whole_drives: bool,
    /// With --json: add a `timing` object (wall time, thread time simulating, re-deriving
    /// odometry and filtering, the drive time simulated); the output then differs from what
    /// `reckon merge` prints.
    #[arg(long)]
    pub(crate) timing: bool,
}

/// What to do with a whole run's results (advise and merge).
pub(crate) struct Deliver<'a> {
    pub(crate) json: bool,
    pub(crate) report: Option<&'a Path>,
    pub(crate) emit: Option<&'a Path>,
    /// Where the search's time went (`--json`'s `timing`; a run, not a merge).
    pub(crate) timing: Option<serde_json::Value>,
}

impl Deliver<'_> {
    /// Claims the report and `DIR/scenario.toml` (creating DIR in an existing folder, as
    /// `demo --out` does) before
    /// any work, so a bad output path fails first and an input is never overwritten.
    pub(crate) fn claim(&self, outputs: &mut crate::outputs::Outputs) -> Result<()> {
        if let Some(path) = self.report {
            outputs.claim("--report", path)?;
        }
        if let Some(dir) = self.emit {
            if dir.exists() && !dir.is_dir() {
                bail!(
                    "--emit {}: not a folder; --emit takes a folder and writes FOLDER/scenario.toml \
                     in it",
                    dir.display()
                );
            }
            if !dir.is_dir() {
                std::fs::create_dir(dir).with_context(|| {
                    format!(
                        "--emit {}: cannot create the folder (its parent folder must exist)",
                        dir.display()
                    )
                })?;
            }
            outputs.claim("--emit", &emit::scenario_path(dir))?;
        }
        Ok(())
    }
}

/// Writes the report and emitted scenario, prints the answer, and only then commits them
/// together with everything else in `outputs`.
pub(crate) fn deliver(
    part: &Part,
    out: &Deliver,
    mut outputs: crate::outputs::Outputs,
) -> Result<()> {
    let costs = Costs::from_toml_str(&part.run.costs_toml)?;
    let answer = Answer::of(part, &costs.currency)?;
    let mut notes = Vec::new();
    if let Some(path) = out.report {
        let html = reckon_report::html::render_html(&report::build(&answer, part, &costs.text));
        outputs.write(path, html.as_bytes())?;
        notes.push(format!("report written to {}", path.display()));
    }
    if let Some(dir) = out.emit {
        match answer.choice {
            Some(i) => {
                let plan = Plan::from_header(&part.run)?;
                let (path, text, recheck) = emit::emit(&plan, &part.outcomes[i], dir)?;
                outputs.write(&path, text.as_bytes())?;
                notes.push(format!(
                    "wrote {}; re-check with: {recheck}",
                    path.display()
                ));
            }
            None => notes
                .push("--emit: nothing written, no configuration meets the requirements".into()),
        }
    }
    let printed = if out.json {
        let mut j = answer.to_json(part);
        if let Some(t) = &out.timing {
            j["timing"] = t.clone();
        }
        j.to_string() + "\n"
    } else {
        text(&answer, part)
    };
    // the files are renamed into place only once the answer was printed
    outputs.finish(&printed)?;
    for n in notes {
        eprintln!("{n}");
    }
    Ok(())
}

/// The text answer: the sentence, then the frontier and the longest outages as Markdown.
pub(crate) fn text(answer: &Answer, part: &Part) -> String {
    let mut s = format!("{}\n\n", answer.sentence);
    let reqs: Vec<String> = answer
        .requirements
        .iter()
        .map(|r| r.metric_label())
        .collect();
    s.push_str(&format!(
        "Pareto frontier (cost {}, {}):\n\n| sensors | filter | cost | {} | seeds | meets |\n|---|---|---|{}---|---|\n",
        answer.currency,
        reqs.join(", "),
        reqs.join(" | "),
        "---|".repeat(reqs.len())
    ));
    for &i in &answer.frontier {
        let o = &part.outcomes[i];
        let vals: Vec<String> = answer
            .requirements
            .iter()
            .map(|r| {
                let m = answer
                    .metrics
                    .iter()
                    .position(|m| *m == r.metric)
                    .unwrap_or(0);
                o.metrics[m]
                    .get(r.statistic)
                    .map_or("–".into(), crate::study::fmt_m)
            })
            .collect();
        let meets =
            crate::advise::answer::meets(&answer.requirements, &answer.metrics, answer.seeds, o);
        s.push_str(&format!(
            "| {} | {} | {:.0} | {} | {} | {} |\n",
            o.config.sensors,
            o.config.filter,
            o.config.cost,
            vals.join(" | "),
            o.seeds,
            if meets { "yes" } else { "no" }
        ));
    }
    if !answer.max_outage_s.is_empty() {
        s.push_str("\nLongest outage meeting the drift requirements (s):\n\n| sensors | outage |\n|---|---|\n");
        for (k, v) in &answer.max_outage_s {
            s.push_str(&format!("| {k} | {v:.0} |\n"));
        }
    }
    s
}

fn progress(total: u64) -> ProgressBar {
    let pb = ProgressBar::new(total);
    pb.set_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:30}] {pos}/{len} filter runs ({elapsed}, eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    pb.set_prefix("racing configurations");
    pb
}

pub(crate) fn run(args: Args) -> Result<()> {
    let shard = super::shard_from_flags("advise", args.shard.as_deref(), args.shards)?;
    let output = args
        .output
        .as_deref()
        .map(|p| crate::advise::scheduler::output_for(p, shard));
    if args.shard.is_some() {
        if output.is_none() {
            bail!("--shard writes a part file: give -o part.json (then `reckon merge part*.json`)");
        }
        if args.json || args.report.is_some() || args.emit.is_some() {
            bail!(
                "--shard computes a slice only: give --json, --report and --emit to `reckon merge`"
            );
        }
    }
    // before the inputs are read, so the error is about the flag alone
    args.search.check_seeds()?;
    let mut deliver_to = Deliver {
        json: args.json,
        report: args.report.as_deref(),
        emit: args.emit.as_deref(),
        timing: None,
    };
    let mut outputs = crate::outputs::Outputs::new();
    for p in args.search.inputs() {
        outputs.input(&p);
    }
    if let Some(path) = &output {
        outputs.claim("-o", path)?;
    }
    deliver_to.claim(&mut outputs)?;
    let plan = crate::advise::options::plan(&args.search)?;
    plan.check_shard(shard)?;
    let rest = plan.measured_rest();
    if let Some(r) = &rest {
        eprintln!(
            "initial rest: {:.0} s simulated as {:.0} s, the GNSS outages {:.0} s earlier with \
             it (the drift after it is the same within the seeds' noise; --full-rest \
             simulates it as written)",
            r.rest_s,
            r.kept_s,
            r.rest_s - r.kept_s
        );
    }
    let total = plan.max_runs(shard);
    let pb = progress(total);
    let clock = std::time::Instant::now();
    let (part, timing) = plan.run_timed(shard, &|n| pb.inc(n), !args.whole_drives)?;
    pb.finish_and_clear();
    let wall = clock.elapsed().as_secs_f64();
    let n = part.outcomes.len();
    let full = (n * plan.seeds) as f64;
    eprintln!(
        "{n} configurations in {wall:.1} s ({:.1} configurations/s): {} filter runs of {} ({:.0} % saved by early stopping), {} simulations of {} without sharing; {:.0} s simulated of {:.0} s in whole drives; thread time {:.1} s simulating, {:.1} s re-deriving odometry, {:.1} s filtering",
        n as f64 / wall.max(1e-9),
        part.effort.filter_runs,
        full,
        100.0 * (1.0 - part.effort.filter_runs as f64 / full.max(1.0)),
        part.effort.simulations,
        full,
        timing.simulated_s,
        timing.simulated_whole_s,
        timing.simulate_s,
        timing.odometry_s,
        timing.filter_s,
    );
    let mut t =
        serde_json::to_value(timing).map_err(|e| crate::cmd::Internal(format!("timing: {e}")))?;
    t["wall_s"] = serde_json::json!(wall);
    t["threads"] = serde_json::json!(rayon::current_num_threads());
    if let Some(r) = &rest {
        t["initial_rest_s"] = serde_json::json!(r.rest_s);
        t["simulated_rest_s"] = serde_json::json!(r.kept_s);
    }
    if args.timing {
        deliver_to.timing = Some(t);
    }
    // what `reckon merge` will check, so no part is written that merge would refuse
    crate::advise::shard::check_part(&plan, &part, "the search's results")
        .map_err(|e| crate::cmd::Internal(format!("{e:#}")))?;
    if let Some(path) = &output {
        outputs.write(path, part.to_json().as_bytes())?;
        if args.shard.is_some() {
            outputs.commit()?;
            eprintln!("results written to {}", path.display());
            return Ok(());
        }
    }
    // Exactly what `reckon merge` would do with this run's part file.
    let part: Part = serde_json::from_str(&part.to_json())
        .map_err(|e| crate::cmd::Internal(format!("part file round trip: {e}")))?;
    deliver(&part, &deliver_to, outputs)
}
