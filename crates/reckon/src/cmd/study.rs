//! `reckon study`: the Monte-Carlo sensor-set × filter matrix on one scenario.

use crate::fusion::{FilterName, thesis_sensor_sets};
use crate::outputs::Outputs;
use crate::setup::FileConfig;
use crate::study::{self, StudySpec};
use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

/// Run every sensor set × filter combination over N seeds of a scenario and report the drift
/// at 5, 30 and 60 s (mean and 95th percentile over seeds), as thesis table 4.1.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// Built-in scenario name (see `reckon scenarios`) or a scenario TOML file.
    #[arg(long, default_value = "thesis-route")]
    pub(crate) scenario: String,
    /// Number of simulated recordings (seeds).
    #[arg(long, default_value_t = 20)]
    pub(crate) seeds: usize,
    /// Base seed; run k uses splitmix64(base + k). Default: the scenario's seed.
    #[arg(long)]
    pub(crate) seed: Option<u64>,
    /// Comma-separated filters (ekf, ukf, eskf). Default: all.
    #[arg(long, value_delimiter = ',')]
    pub(crate) filters: Vec<FilterName>,
    /// Comma-separated sensor sets: wheel, wheel+gyro, wheel+imu, imu, each optionally +gnss
    /// (parts in any order; rows are labelled in the canonical order).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "wheel,wheel+gyro,wheel+imu,imu"
    )]
    pub(crate) sensors: Vec<reckon_filter::SensorSet>,
    /// Comma-separated drift times in seconds after dead reckoning starts.
    #[arg(long, value_delimiter = ',', default_value = "5,30,60")]
    pub(crate) drift_times: Vec<f64>,
    /// Print one JSON object on stdout (DESIGN §3) instead of the table.
    #[arg(long)]
    pub(crate) json: bool,
    /// Also write the per-run results as CSV.
    #[arg(long)]
    pub(crate) csv: Option<PathBuf>,
    /// Filter configuration replacing the preset of the filters it applies to: rl YAML (or
    /// reckon's rl TOML) for ekf and ukf, an ESKF TOML for eskf (e.g. the output of
    /// `reckon tune`). It is used for every sensor set listed; the other filters keep their
    /// presets. With `--recording`: an ESKF TOML (the robot's topics, frames, vehicle and
    /// noise; `sensors.gnss` must match the sets' `+gnss`).
    #[arg(long)]
    pub(crate) config: Option<PathBuf>,
    /// Write the self-contained HTML report here.
    #[arg(long)]
    pub(crate) report: Option<PathBuf>,
    /// Instead of simulating: one real recording, with GNSS withheld in outage windows
    /// (needs --gnss-topic and --outage or --outages).
    #[arg(long, requires = "gnss_topic")]
    pub(crate) recording: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) real: RecordingArgs,
}

/// `study --recording` options.
#[derive(clap::Args)]
pub(crate) struct RecordingArgs {
    /// GNSS topic of the recording (sensor_msgs/NavSatFix or nav_msgs/Odometry).
    #[arg(long)]
    pub(crate) gnss_topic: Option<String>,
    /// An outage window START:END (seconds from the first record). Repeatable.
    #[arg(long = "outage", value_name = "START:END", conflicts_with = "outages")]
    pub(crate) outage: Vec<String>,
    /// Periodic outages "every=P,length=L": windows [kP, kP+L) for k = 1, 2, …
    #[arg(long)]
    pub(crate) outages: Option<String>,
    /// Reference topic (default: the GNSS topic itself, withheld fixes included).
    #[arg(long)]
    pub(crate) truth_topic: Option<String>,
    /// Static transform "PARENT CHILD X Y Z ROLL PITCH YAW" (as for fuse). Repeatable.
    #[arg(long = "tf")]
    pub(crate) tf: Vec<String>,
    /// Rename a recorded topic, `FROM:=TO` (as for fuse). Repeatable.
    #[arg(long = "remap")]
    pub(crate) remap: Vec<String>,
    /// IMU grade the ESKF's noise model assumes (ideal, cheap, industrial, tactical).
    #[arg(long, default_value = "industrial")]
    pub(crate) imu_profile: String,
}

/// Parses filter names; empty means all.
/// The filters asked for, or every filter when none was named.
pub(crate) fn filters_or_all(names: &[FilterName]) -> Vec<FilterName> {
    if names.is_empty() {
        FilterName::FUSION.to_vec()
    } else {
        names.to_vec()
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

fn recording_study(
    path: &Path,
    args: &Args,
    drift_times_s: Vec<f64>,
    eskf: Option<reckon_filter::eskf::EskfConfig>,
) -> Result<study::StudyResult> {
    let r = &args.real;
    let map = crate::setup::topic_map(&r.remap)?;
    let gnss_topic = r.gnss_topic.clone().unwrap_or_default();
    let outages = match &r.outages {
        Some(spec) => {
            let duration = crate::study_recording::recording_duration_s(path)?;
            crate::study_recording::periodic_outages(spec, duration)?
        }
        None => {
            let w = crate::gnss_feed::Outages::parse_flag("--outage", &r.outage)?.windows;
            let duration = crate::study_recording::recording_duration_s(path)?;
            crate::study_recording::check_outage_windows(&w, duration)?;
            w
        }
    };
    if outages.is_empty() {
        anyhow::bail!("--recording: give --outage START:END or --outages every=P,length=L");
    }
    let spec = crate::study_recording::RecordingSpec {
        gnss_topic,
        truth_topic: r.truth_topic.clone(),
        outages,
        filters: filters_or_all(&args.filters),
        sensors: args.sensors.iter().map(|s| s.to_string()).collect(),
        drift_times_s,
        tfs: crate::setup::parse_tfs(&r.tf)?,
        imu_profile: r.imu_profile.clone(),
        eskf,
    };
    crate::study_recording::run(path, &map, spec)
}

fn claim_outputs(args: &Args, input: &Path) -> Result<Outputs> {
    let mut outputs = Outputs::new();
    outputs.input(input);
    for (flag, path) in [("--report", &args.report), ("--csv", &args.csv)] {
        if let Some(p) = path {
            outputs.claim(flag, p)?;
        }
    }
    Ok(outputs)
}

pub(crate) fn run(args: Args) -> Result<()> {
    let drift_times = crate::limits::drift_times("--drift-times", &args.drift_times)?;
    if let Some(path) = &args.recording {
        let eskf = match &args.config {
            None => None,
            Some(p) => match crate::setup::load_config(p)?.config {
                FileConfig::Eskf(c) => Some(*c),
                FileConfig::Rl(_) => anyhow::bail!(
                    "--config {}: with --recording, --config takes an ESKF TOML (the robot's \
                     topics, frames and noise); the ekf and ukf rows run the presets",
                    p.display()
                ),
            },
        };
        let mut outputs = claim_outputs(&args, path)?;
        if let Some(c) = &args.config {
            outputs.input(c);
        }
        let result = recording_study(path, &args, drift_times, eskf)?;
        return output(&args, &result, outputs);
    }
    let outputs = claim_outputs(&args, Path::new(&args.scenario))?;
    let scenario = reckon_sim::load_scenario(&args.scenario)?;
    let filters = filters_or_all(&args.filters);
    let config = match &args.config {
        Some(path) => {
            let c = crate::setup::load_config(path)?;
            crate::setup::check_applies(&c, &filters)?;
            for w in &c.warnings {
                eprintln!("reckon study: warning: {}: {w}", path.display());
            }
            Some(c)
        }
        None => None,
    };
    let spec = StudySpec {
        base_seed: args.seed.unwrap_or(scenario.seed),
        scenario,
        seeds: crate::limits::seeds(args.seeds)?,
        filters,
        sensors: if args.sensors.is_empty() {
            thesis_sensor_sets()
        } else {
            args.sensors.iter().map(|s| s.to_string()).collect()
        },
        drift_times_s: drift_times,
        config,
    };
    let pb = seed_progress(spec.seeds);
    let result = study::run(spec, &|| pb.inc(1))?;
    pb.finish_and_clear();
    output(&args, &result, outputs)
}

fn output(args: &Args, result: &study::StudyResult, mut outputs: Outputs) -> Result<()> {
    if let Some(path) = &args.report {
        write_report(
            result,
            path,
            &format!("reckon study: {}", result.spec.scenario.name),
            &mut outputs,
        )?;
    }
    if let Some(path) = &args.csv {
        write_csv(result, path, &mut outputs)?;
    }
    let text = if args.json {
        study::to_json(result).to_string() + "\n"
    } else {
        study::drift_table_markdown(result)
    };
    // the files are renamed into place only once the answer was printed
    outputs.finish(&text)?;
    if let Some(path) = &args.report {
        eprintln!("report written to {}", path.display());
    }
    if !args.json {
        eprintln!("{} runs in {:.2} s", result.runs.len(), result.wall_s);
    }
    Ok(())
}
