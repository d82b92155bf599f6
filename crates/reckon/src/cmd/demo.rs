//! `reckon demo`: the main job on the embedded default scenario.

use crate::cmd::study::{seed_progress, write_report};
use crate::fusion::{FilterName, THESIS_SENSOR_SETS};
use crate::study::{self, StudySpec};
use anyhow::Result;
use std::path::PathBuf;

/// Simulate the default scenario (thesis-route), run the four thesis sensor sets through every
/// filter over N seeds, print the drift table (thesis table 4.1 form) and write DIR/report.html.
#[derive(clap::Args)]
pub struct Args {
    /// Output folder for report.html.
    #[arg(long, default_value = "reckon-out")]
    pub out: PathBuf,
    /// Number of simulated recordings (seeds).
    #[arg(long, default_value_t = 10)]
    pub seeds: usize,
}

/// The default scenario.
pub const DEFAULT_SCENARIO: &str = "thesis-route";

pub fn run(args: Args) -> Result<()> {
    let scenario = reckon_sim::load_scenario(DEFAULT_SCENARIO)?;
    let spec = StudySpec {
        base_seed: scenario.seed,
        scenario,
        seeds: args.seeds,
        filters: FilterName::ALL.to_vec(),
        sensors: THESIS_SENSOR_SETS.map(String::from).to_vec(),
        drift_times_s: vec![5.0, 30.0, 60.0],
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
    println!(
        "Drift after the start of dead reckoning, mean (p95) in metres over {} seeds:\n",
        args.seeds
    );
    print!("{}", study::drift_table_markdown(&result));
    let path = args.out.join("report.html");
    write_report(&result, &path, "reckon demo: thesis-route")?;
    eprintln!(
        "\n{} runs in {:.1} s; report: {}",
        result.runs.len(),
        result.wall_s,
        path.display()
    );
    Ok(())
}
