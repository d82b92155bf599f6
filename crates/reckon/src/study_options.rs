//! The inputs of `reckon study` as flags, and their resolution into a run: a scenario
//! ([`crate::study::StudySpec`], simulated per seed) or one real recording with GNSS withheld
//! in outage windows ([`crate::study_recording::RecordingSpec`]). The command and the Python
//! package parse the same flags into [`StudyOptions`] and call [`run`], so every default,
//! check and error message is the same in both.

use crate::advise::shard::Shard;
use crate::fusion::{FilterName, thesis_sensor_sets};
use crate::setup::FileConfig;
use crate::study::{self, StudyResult, StudySpec};
use anyhow::{Result, bail};
use std::path::{Path, PathBuf};

/// What a study runs: the scenario (or recording), the seeds, the filters, the sensor sets and
/// the drift times. Outputs (`--json`, `--csv`, `--report`) are the caller's.
#[derive(clap::Args, Debug, Clone)]
pub struct StudyOptions {
    /// Built-in scenario name (see `reckon scenarios`) or a scenario TOML file.
    #[arg(long, default_value = "thesis-route")]
    pub scenario: String,
    /// Number of simulated recordings (seeds).
    #[arg(long, default_value_t = 20)]
    pub seeds: usize,
    /// Base seed; run k uses splitmix64(base + k). Default: the scenario's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Comma-separated filters (ekf, ukf, eskf, plain). Default: ekf, ukf and eskf (plain
    /// integration, the baseline, runs when named).
    #[arg(long, value_delimiter = ',')]
    pub filters: Vec<FilterName>,
    /// Comma-separated sensor sets: wheel, wheel+gyro, wheel+imu, imu, each optionally +gnss
    /// (parts in any order; rows are labelled in the canonical order).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "wheel,wheel+gyro,wheel+imu,imu"
    )]
    pub sensors: Vec<reckon_filter::SensorSet>,
    /// Comma-separated drift times in seconds after dead reckoning starts.
    #[arg(long, value_delimiter = ',', default_value = "5,30,60")]
    pub drift_times: Vec<f64>,
    /// Filter configuration replacing the preset of the filters it applies to: rl YAML (or
    /// reckon's rl TOML) for ekf and ukf, an ESKF TOML for eskf (e.g. the output of
    /// `reckon tune`). It is used for every sensor set listed; the other filters keep their
    /// presets. With `--recording`: an ESKF TOML (the robot's topics, frames, vehicle and
    /// noise; `sensors.gnss` must match the sets' `+gnss`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Instead of simulating: one real recording, with GNSS withheld in outage windows
    /// (needs --gnss-topic and --outage or --outages).
    #[arg(long, requires = "gnss_topic")]
    pub recording: Option<PathBuf>,
    /// The `--recording` options.
    #[command(flatten)]
    pub real: RecordingOptions,
}

/// `study --recording` options.
#[derive(clap::Args, Debug, Clone)]
pub struct RecordingOptions {
    /// GNSS topic of the recording (sensor_msgs/NavSatFix or nav_msgs/Odometry).
    #[arg(long)]
    pub gnss_topic: Option<String>,
    /// An outage window START:END (seconds from the first record). Repeatable.
    #[arg(long = "outage", value_name = "START:END", conflicts_with = "outages")]
    pub outage: Vec<String>,
    /// Periodic outages "every=P,length=L": windows [kP, kP+L) for k = 1, 2, …
    #[arg(long)]
    pub outages: Option<String>,
    /// Reference topic (default: the GNSS topic itself, withheld fixes included).
    #[arg(long)]
    pub truth_topic: Option<String>,
    /// Reference file instead of a topic: a TUM trajectory with stamps in the recording's
    /// clock (e.g. a SPAN or motion-capture export).
    #[arg(long, conflicts_with = "truth_topic")]
    pub truth: Option<PathBuf>,
    /// Static transform "PARENT CHILD X Y Z ROLL PITCH YAW" (as for fuse). Repeatable.
    #[arg(long = "tf")]
    pub tf: Vec<String>,
    /// Rename a recorded topic, `FROM:=TO` (as for fuse). Repeatable.
    #[arg(long = "remap")]
    pub remap: Vec<String>,
    /// IMU grade the ESKF's noise model assumes (ideal, cheap, industrial, tactical).
    #[arg(long, default_value = "industrial")]
    pub imu_profile: String,
}

/// A finished study and what the caller should know about its inputs.
#[derive(Debug)]
pub struct StudyRun {
    /// The result: per-run drifts and the summary rows.
    pub result: StudyResult,
    /// The files the study read (scenario or recording, configuration): outputs must not
    /// replace them.
    pub inputs: Vec<PathBuf>,
    /// Warnings about the configuration file (each once, for stderr).
    pub warnings: Vec<String>,
}

impl StudyOptions {
    /// The files this study reads, known before any is read.
    pub fn inputs(&self) -> Vec<PathBuf> {
        let mut v = vec![match &self.recording {
            Some(p) => p.clone(),
            None => PathBuf::from(&self.scenario),
        }];
        v.extend(self.config.clone());
        v.extend(self.real.truth.clone());
        v
    }
}

/// The filters asked for, or every filter when none was named.
pub fn filters_or_all(names: &[FilterName]) -> Vec<FilterName> {
    if names.is_empty() {
        FilterName::FUSION.to_vec()
    } else {
        names.to_vec()
    }
}

/// Resolves the options and runs the study; `on_seed_done` is called once per finished seed
/// of a scenario study (from the worker threads).
pub fn run(opts: &StudyOptions, on_seed_done: &(dyn Fn() + Sync)) -> Result<StudyRun> {
    run_shard(opts, Shard::WHOLE, on_seed_done)
}

/// [`run`] for the seeds of one shard (`study --shard K/N`; see [`crate::study_shard`]). A
/// recording study is one replay per filter and does not split.
pub fn run_shard(
    opts: &StudyOptions,
    shard: Shard,
    on_seed_done: &(dyn Fn() + Sync),
) -> Result<StudyRun> {
    let drift_times = crate::limits::drift_times("--drift-times", &opts.drift_times)?;
    if let Some(path) = &opts.recording {
        if shard != Shard::WHOLE {
            bail!(
                "--shard with --recording: a recording study replays the one recording once per \
                 filter and does not split; run it whole"
            );
        }
        let eskf = match &opts.config {
            None => None,
            Some(p) => match crate::setup::load_config(p)?.config {
                FileConfig::Eskf(c) => Some(*c),
                FileConfig::Rl(_) => bail!(
                    "--config {}: with --recording, --config takes an ESKF TOML (the robot's \
                     topics, frames and noise); the ekf and ukf rows run the presets",
                    p.display()
                ),
            },
        };
        let result = recording_study(path, opts, drift_times, eskf)?;
        return Ok(StudyRun {
            result,
            inputs: opts.inputs(),
            warnings: Vec::new(),
        });
    }
    let scenario = reckon_sim::load_scenario(&opts.scenario)?;
    let filters = filters_or_all(&opts.filters);
    let mut warnings = Vec::new();
    let config = match &opts.config {
        Some(path) => {
            let c = crate::setup::load_config(path)?;
            crate::setup::check_applies(&c, &filters)?;
            warnings.extend(
                c.warnings
                    .iter()
                    .map(|w| format!("{}: {w}", path.display())),
            );
            Some(c)
        }
        None => None,
    };
    let spec = StudySpec {
        base_seed: opts.seed.unwrap_or(scenario.seed),
        scenario,
        seeds: crate::limits::seeds(opts.seeds)?,
        filters,
        sensors: if opts.sensors.is_empty() {
            thesis_sensor_sets()
        } else {
            opts.sensors.iter().map(|s| s.to_string()).collect()
        },
        drift_times_s: drift_times,
        config,
    };
    Ok(StudyRun {
        result: study::run_shard(spec, shard, on_seed_done)?,
        inputs: opts.inputs(),
        warnings,
    })
}

fn recording_study(
    path: &Path,
    opts: &StudyOptions,
    drift_times_s: Vec<f64>,
    eskf: Option<reckon_filter::eskf::EskfConfig>,
) -> Result<StudyResult> {
    let r = &opts.real;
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
        bail!("--recording: give --outage START:END or --outages every=P,length=L");
    }
    let spec = crate::study_recording::RecordingSpec {
        gnss_topic,
        truth_topic: r.truth_topic.clone(),
        outages,
        filters: filters_or_all(&opts.filters),
        sensors: opts.sensors.iter().map(|s| s.to_string()).collect(),
        drift_times_s,
        tfs: crate::setup::parse_tfs(&r.tf)?,
        imu_profile: r.imu_profile.clone(),
        eskf,
    };
    let reference = match &r.truth {
        Some(p) => Some(crate::study_recording::reference_from_tum(p, "--truth")?),
        None => None,
    };
    crate::study_recording::run(path, &map, spec, reference)
}
