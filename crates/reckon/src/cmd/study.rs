//! `reckon study`: the Monte-Carlo sensor-set × filter matrix on one scenario.

use crate::fusion::{FilterName, THESIS_SENSOR_SETS};
use crate::outputs::Outputs;
use crate::study::{self, StudySpec};
use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

/// Run every sensor set × filter combination over N seeds of a scenario and report the drift
/// at 5, 30 and 60 s (mean and 95th percentile over seeds), as thesis table 4.1.
#[derive(clap::Args)]
pub struct Args {
    /// Built-in scenario name (see `reckon scenarios`) or a scenario TOML file.
    #[arg(long, default_value = "thesis-route")]
    pub scenario: String,
    /// Number of simulated recordings (seeds).
    #[arg(long, default_value_t = 20)]
    pub seeds: usize,
    /// Base seed; run k uses splitmix64(base + k). Default: the scenario's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Comma-separated filters (ekf, ukf, eskf). Default: all.
    #[arg(long, value_delimiter = ',')]
    pub filters: Vec<String>,
    /// Comma-separated sensor sets: wheel, wheel+gyro, wheel+imu, imu, each optionally +gnss.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "wheel,wheel+gyro,wheel+imu,imu"
    )]
    pub sensors: Vec<String>,
    /// Comma-separated drift times in seconds after dead reckoning starts.
    #[arg(long, value_delimiter = ',', default_value = "5,30,60")]
    pub drift_times: Vec<f64>,
    /// Print one JSON object on stdout (DESIGN §3) instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also write the per-run results as CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write the self-contained HTML report here.
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// Parses filter names; empty means all.
pub fn parse_filters(names: &[String]) -> Result<Vec<FilterName>> {
    if names.is_empty() {
        return Ok(FilterName::ALL.to_vec());
    }
    names.iter().map(|n| FilterName::parse(n)).collect()
}

/// A progress bar on stderr counting seeds (hidden when stderr is not a terminal).
pub fn seed_progress(seeds: usize) -> ProgressBar {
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
pub fn write_report(
    result: &study::StudyResult,
    path: &Path,
    title: &str,
    outputs: &mut Outputs,
) -> Result<()> {
    let html = reckon_report::html::render_html(&crate::report::build(result, title));
    outputs.write(path, html.as_bytes())
}

fn write_csv(result: &study::StudyResult, path: &Path, outputs: &mut Outputs) -> Result<()> {
    let mut s = String::from("seed_index,sensors,filter");
    for t in &result.spec.drift_times_s {
        s.push_str(&format!(",drift_{}_m", crate::fusion::time_key(*t)));
    }
    s.push_str(",anees,filter_wall_s\n");
    for r in &result.runs {
        s.push_str(&format!("{},{},{}", r.seed_index, r.sensors, r.filter));
        for d in &r.drift_m {
            s.push_str(&format!(
                ",{}",
                d.map(|v| v.to_string()).unwrap_or_default()
            ));
        }
        s.push_str(&format!(
            ",{},{}\n",
            r.anees.map(|v| v.to_string()).unwrap_or_default(),
            r.filter_wall_s
        ));
    }
    outputs.write(path, s.as_bytes())
}

pub fn run(args: Args) -> Result<()> {
    let mut outputs = Outputs::new();
    outputs.input(Path::new(&args.scenario));
    for (flag, path) in [("--report", &args.report), ("--csv", &args.csv)] {
        if let Some(p) = path {
            outputs.claim(flag, p)?;
        }
    }
    let drift_times = crate::limits::drift_times("--drift-times", &args.drift_times)?;
    let scenario = reckon_sim::load_scenario(&args.scenario)?;
    let spec = StudySpec {
        base_seed: args.seed.unwrap_or(scenario.seed),
        scenario,
        seeds: crate::limits::seeds(args.seeds)?,
        filters: parse_filters(&args.filters)?,
        sensors: if args.sensors.is_empty() {
            THESIS_SENSOR_SETS.map(String::from).to_vec()
        } else {
            args.sensors.iter().map(|s| s.trim().to_string()).collect()
        },
        drift_times_s: drift_times,
    };
    let pb = seed_progress(spec.seeds);
    let result = study::run(spec, &|| pb.inc(1))?;
    pb.finish_and_clear();
    if let Some(path) = &args.report {
        write_report(
            &result,
            path,
            &format!("reckon study: {}", result.spec.scenario.name),
            &mut outputs,
        )?;
    }
    if let Some(path) = &args.csv {
        write_csv(&result, path, &mut outputs)?;
    }
    outputs.commit()?;
    if let Some(path) = &args.report {
        eprintln!("report written to {}", path.display());
    }
    if args.json {
        crate::stdout::println(&study::to_json(&result).to_string())?;
    } else {
        crate::stdout::print(&study::drift_table_markdown(&result))?;
        eprintln!("{} runs in {:.2} s", result.runs.len(), result.wall_s);
    }
    Ok(())
}
