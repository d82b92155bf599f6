//! `reckon study`: the Monte-Carlo sensor-set × filter matrix on one scenario.

use crate::outputs::Outputs;
use crate::study;
use crate::study_options::StudyOptions;
use crate::study_shard::StudyPart;
use anyhow::{Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

/// Run every sensor set × filter combination over N seeds of a scenario and report the drift
/// at 5, 30 and 60 s (mean and 95th percentile over seeds), as thesis table 4.1.
#[derive(clap::Args)]
pub(crate) struct Args {
    #[command(flatten)]
    pub(crate) study: StudyOptions,
    /// Print one JSON object on stdout (DESIGN §3) instead of the table.
    #[arg(long)]
    pub(crate) json: bool,
    /// Also write the per-run results as CSV.
    #[arg(long)]
    pub(crate) csv: Option<PathBuf>,
    /// Write the self-contained HTML report here.
    #[arg(long)]
    pub(crate) report: Option<PathBuf>,
    /// Run only slice K of N (the seeds k with k mod N = K); needs -o. `auto`: K and N of
    /// this task of a job array (Slurm, Kubernetes Indexed Job with --shards, AWS Batch).
    #[arg(long)]
    pub(crate) shard: Option<String>,
    /// With `--shard auto`: the number of shards, where the scheduler does not say it
    /// (Kubernetes: the Job's completions); checked against it where it does.
    #[arg(long)]
    pub(crate) shards: Option<usize>,
    /// Write the part results here, for `reckon merge`; `{index}` and `{count}` in the name
    /// become the shard's.
    #[arg(short = 'o', long = "output")]
    pub(crate) output: Option<PathBuf>,
}

/// What to do with a whole study's results (study and merge).
pub(crate) struct Deliver<'a> {
    pub(crate) json: bool,
    pub(crate) csv: Option<&'a Path>,
    pub(crate) report: Option<&'a Path>,
}

impl Deliver<'_> {
    /// Claims the report and the CSV before any work.
    pub(crate) fn claim(&self, outputs: &mut Outputs) -> Result<()> {
        for (flag, path) in [("--report", self.report), ("--csv", self.csv)] {
            if let Some(p) = path {
                outputs.claim(flag, p)?;
            }
        }
        Ok(())
    }
}

/// A progress bar on stderr counting seeds (hidden when stderr is not a terminal).
pub(crate) fn seed_progress(seeds: usize) -> ProgressBar {
    let pb = ProgressBar::new(seeds as u64);
    pb.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} seeds ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb.set_prefix("simulating and fusing");
    pb
}

/// Writes the HTML report to a claimed output (committed with the command's other outputs).
pub(crate) fn write_report(
    result: &study::StudyResult,
    path: &Path,
    title: &str,
    outputs: &mut Outputs,
) -> Result<()> {
    let html = reckon_report::html::render_html(&crate::report::build(result, title));
    outputs.write(path, html.as_bytes())
}

pub(crate) fn run(args: Args) -> Result<()> {
    let shard = super::shard_from_flags("study", args.shard.as_deref(), args.shards)?;
    let deliver_to = Deliver {
        json: args.json,
        csv: args.csv.as_deref(),
        report: args.report.as_deref(),
    };
    let part_path = args
        .output
        .as_deref()
        .map(|p| crate::advise::scheduler::output_for(p, shard));
    match (&args.shard, &part_path) {
        (Some(_), None) => {
            bail!("--shard writes a part file: give -o part.json (then `reckon merge part*.json`)")
        }
        (Some(_), Some(_)) if args.json || args.csv.is_some() || args.report.is_some() => bail!(
            "--shard computes a slice only: give --json, --csv and --report to `reckon merge`"
        ),
        (None, Some(p)) => bail!(
            "-o {} is the part file of --shard K/N (the whole study's outputs are --json, --csv \
             and --report)",
            p.display()
        ),
        _ => {}
    }
    let mut outputs = Outputs::new();
    for p in args.study.inputs() {
        outputs.input(&p);
    }
    if let Some(p) = &part_path {
        outputs.claim("-o", p)?;
    }
    deliver_to.claim(&mut outputs)?;
    // (held to the seed limit before counting: 2^64 − 1 seeds would be counted for hours)
    let seeds = (0..crate::limits::seeds(args.study.seeds)?)
        .filter(|&k| shard.takes(k))
        .count();
    let pb = seed_progress(seeds);
    let run = crate::study_options::run_shard(&args.study, shard, &|| pb.inc(1));
    pb.finish_and_clear();
    let run = run?;
    for w in &run.warnings {
        eprintln!("reckon study: warning: {w}");
    }
    if let Some(path) = &part_path {
        let scenario_toml = crate::advise::scenario_source(&args.study.scenario)?;
        let part = StudyPart::of(&run.result, scenario_toml, shard)?;
        outputs.write(path, part.to_json().as_bytes())?;
        outputs.commit()?;
        eprintln!(
            "{} runs of {} seeds in {:.2} s; results written to {}",
            run.result.runs.len(),
            seeds,
            run.result.wall_s,
            path.display()
        );
        return Ok(());
    }
    deliver(&run.result, &deliver_to, outputs)
}

/// Writes the report and the CSV, prints the table or the JSON, and only then commits them
/// with everything else in `outputs`.
pub(crate) fn deliver(
    result: &study::StudyResult,
    out: &Deliver,
    mut outputs: Outputs,
) -> Result<()> {
    if let Some(path) = out.report {
        let title = format!("reckon study: {}", result.spec.scenario.name);
        if result.showcase.is_some() {
            write_report(result, path, &title, &mut outputs)?;
        } else {
            // merged parts keep no trajectories: the first seed is simulated again for the plots
            let mut whole = result.clone();
            whole.showcase = study::showcase(&result.spec)?;
            write_report(&whole, path, &title, &mut outputs)?;
        }
    }
    if let Some(path) = out.csv {
        outputs.write(path, study::to_csv(result).as_bytes())?;
    }
    let text = if out.json {
        study::to_json(result).to_string() + "\n"
    } else {
        study::drift_table_markdown(result)
    };
    // the files are renamed into place only once the answer was printed
    outputs.finish(&text)?;
    if let Some(path) = out.report {
        eprintln!("report written to {}", path.display());
    }
    // (merged parts have no wall time of their own)
    if !out.json && result.wall_s > 0.0 {
        eprintln!("{} runs in {:.2} s", result.runs.len(), result.wall_s);
    }
    Ok(())
}
