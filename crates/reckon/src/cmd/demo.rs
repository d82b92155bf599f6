//! `reckon demo`: the main job on the embedded default scenario.

use crate::cmd::study::{seed_progress, write_report};
use crate::fusion::{FilterName, thesis_sensor_sets};
use crate::outputs::Outputs;
use crate::study::{self, StudySpec};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// Simulate the default scenario (thesis-route), run the four thesis sensor sets through every
/// filter over N seeds, print the drift table (thesis table 4.1 form) and write DIR/report.html.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// Output folder for report.html.
    #[arg(long, default_value = "reckon-out")]
    pub(crate) out: PathBuf,
    /// Number of simulated recordings (seeds).
    #[arg(long, default_value_t = 10)]
    pub(crate) seeds: usize,
}

/// The default scenario.
pub(crate) const DEFAULT_SCENARIO: &str = "thesis-route";

/// Checks `--out` before the work: a folder, or a name whose parent folder exists (the folder
/// itself is created at the end, when the report is written).
fn check_out(out: &Path) -> Result<()> {
    match std::fs::metadata(out) {
        Ok(m) if m.is_dir() => Ok(()),
        Ok(_) => bail!("--out {}: not a folder", out.display()),
        Err(_) => {
            let parent = match out.parent() {
                Some(p) if !p.as_os_str().is_empty() => p,
                _ => Path::new("."),
            };
            if parent.is_dir() {
                Ok(())
            } else {
                bail!(
                    "--out {}: the folder {} does not exist (reckon creates the output folder \
                     itself, not its parents)",
                    out.display(),
                    parent.display()
                )
            }
        }
    }
}

pub(crate) fn run(args: Args) -> Result<()> {
    check_out(&args.out)?;
    let path = args.out.join("report.html");
    if args.out.is_dir() {
        Outputs::new().claim("--out", &path)?;
    }
    let scenario = reckon_sim::load_scenario(DEFAULT_SCENARIO)?;
    let spec = StudySpec {
        base_seed: scenario.seed,
        scenario,
        seeds: crate::limits::seeds(args.seeds)?,
        filters: FilterName::FUSION.to_vec(),
        sensors: thesis_sensor_sets(),
        drift_times_s: vec![5.0, 30.0, 60.0],
        config: None,
    };
    eprintln!(
        "reckon demo: '{}', {} seeds, filters {}, sensor sets {}",
        spec.scenario.name,
        spec.seeds,
        spec.filters
            .iter()
            .map(|f| f.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        spec.sensors.join(", ")
    );
    let pb = seed_progress(spec.seeds);
    let result = study::run(spec, &|| pb.inc(1))?;
    pb.finish_and_clear();
    crate::stdout::print(&format!(
        "Drift after the start of dead reckoning, mean (p95) in metres over {} seeds:\n\n{}",
        args.seeds,
        study::drift_table_markdown(&result)
    ))?;
    let created = !args.out.exists();
    if created {
        std::fs::create_dir(&args.out)
            .with_context(|| format!("--out {}: cannot create the folder", args.out.display()))?;
    }
    let mut outputs = Outputs::new();
    let written = outputs
        .claim("--out", &path)
        .and_then(|()| write_report(&result, &path, "reckon demo: thesis-route", &mut outputs))
        .and_then(|()| outputs.commit());
    if let Err(e) = written {
        if created {
            let _ = std::fs::remove_dir(&args.out);
        }
        return Err(e);
    }
    eprintln!(
        "\n{} runs in {:.1} s; report: {}",
        result.runs.len(),
        result.wall_s,
        path.display()
    );
    Ok(())
}
