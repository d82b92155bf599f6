//! `reckon twin REC -o twin.toml`: a simulated twin of a real drive (the estimation is
//! `reckon_twin`), and `reckon twin --check REC twin.toml`: the same GNSS-outage experiment on
//! the real drive and on N seeds of the twin, side by side. This module parses the flags,
//! reads the reference and writes the outputs; the experiment calls the study engines.

use crate::fusion::{FilterName, time_key};
use crate::study_recording::{RecordingSpec, periodic_outages, run_records};
use anyhow::{Context, Result, anyhow, bail};
use reckon_core::msg::{Record, topics};
use reckon_eval::Trajectory;
use std::path::{Path, PathBuf};

/// Build a simulated twin of a real drive (route, stops, speed profile, the speed bus, IMU and
/// GNSS as recorded), or check one against its drive.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The recording: .mcap, ROS 1 .bag, ROS 2 .db3 or bag folder, CSV folder.
    pub(crate) input: PathBuf,
    /// With --check: the twin scenario TOML to check.
    pub(crate) twin: Option<PathBuf>,
    /// Write the twin scenario here.
    #[arg(short = 'o', long = "output", value_name = "twin.toml")]
    pub(crate) output: Option<PathBuf>,
    /// A reference trajectory file (TUM, stamps in the recording's time).
    #[arg(long, conflicts_with = "truth_topic")]
    pub(crate) truth: Option<PathBuf>,
    /// A reference topic of the recording (nav_msgs/Odometry or sensor_msgs/NavSatFix).
    #[arg(long)]
    pub(crate) truth_topic: Option<String>,
    /// The GNSS topic (default as for inspect: /gps/fix, else the NavSatFix topic with the
    /// most messages, else /odometry/gps).
    #[arg(long)]
    pub(crate) gnss_topic: Option<String>,
    /// Static transform "PARENT CHILD X Y Z ROLL PITCH YAW" (as for fuse). Repeatable.
    #[arg(long = "tf")]
    pub(crate) tf: Vec<String>,
    /// Rename a recorded topic, `FROM:=TO` (as for fuse). Repeatable.
    #[arg(long = "remap")]
    pub(crate) remap: Vec<String>,
    /// Print one JSON object on stdout instead of the text.
    #[arg(long)]
    pub(crate) json: bool,
    /// Check the twin: the GNSS-outage experiment on the drive and on the twin's seeds.
    #[arg(long, requires = "twin")]
    pub(crate) check: bool,
    /// With --check: periodic outages "every=P,length=L" (as for study --recording).
    #[arg(long, default_value = "every=300,length=120")]
    pub(crate) outages: String,
    /// With --check: comma-separated filters (ekf, ukf, eskf).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "ekf,eskf")]
    pub(crate) filters: Vec<FilterName>,
    /// With --check: comma-separated sensor sets (each with +gnss).
    #[arg(long, value_delimiter = ',', default_value = "wheel+gyro+gnss")]
    pub(crate) sensors: Vec<reckon_filter::SensorSet>,
    /// With --check: drift times (s into each outage).
    #[arg(long, value_delimiter = ',', default_value = "30,60")]
    pub(crate) drift_times: Vec<f64>,
    /// With --check: number of twin seeds.
    #[arg(long, default_value_t = 20)]
    pub(crate) seeds: usize,
    /// With --check: base seed (run k uses splitmix64(base + k)).
    #[arg(long, default_value_t = 1)]
    pub(crate) seed: u64,
    /// IMU grade the ESKF's noise model assumes (ideal, cheap, industrial, tactical).
    #[arg(long, default_value = "industrial")]
    pub(crate) imu_profile: String,
}

/// A TUM reference as a trajectory (stamps as written).
fn tum(path: &Path) -> Result<Trajectory> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("--truth {}", path.display()))?;
    reckon_eval::parse::parse_tum(&text).map_err(|e| anyhow!("--truth {}: {e}", path.display()))
}

fn track_of(traj: &Trajectory, t0: f64) -> reckon_twin::route::Track {
    reckon_twin::route::Track {
        t: traj.stamps.iter().map(|t| t - t0).collect(),
        xy: traj
            .poses
            .iter()
            .map(|p| [p.translation.x, p.translation.y])
            .collect(),
        yaw: traj
            .poses
            .iter()
            .map(|p| p.rotation.euler_angles().2)
            .collect(),
    }
}

pub(crate) fn run(args: Args) -> Result<()> {
    if !args.input.exists() {
        bail!("{}: no such file or folder", args.input.display());
    }
    if args.check {
        return check(&args);
    }
    if args.twin.is_some() {
        bail!(
            "{}: a second recording argument is the twin to check: give --check",
            args.twin
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default()
        );
    }
    let Some(out) = &args.output else {
        bail!("-o/--output: give the twin scenario's file (reckon twin REC -o twin.toml)");
    };
    let clock = std::time::Instant::now();
    let mut outputs = crate::outputs::Outputs::new();
    outputs.input(&args.input);
    if let Some(t) = &args.truth {
        outputs.input(t);
    }
    outputs.claim("-o", out)?;
    let tfs = crate::setup::parse_tfs(&args.tf)?;
    let map = crate::setup::topic_map(&args.remap)?;
    let options = reckon_inspect::Options {
        tfs: tfs.clone(),
        tf_strings: args.tf.clone(),
        gnss_topic: args.gnss_topic.clone(),
        ..Default::default()
    };
    let mut g = reckon_inspect::gather::gather(&args.input, map)?;
    crate::setup::TfPrecedence::new("reckon twin", &tfs).screen_gathered(&mut g);
    if g.records == 0 {
        bail!("{}: the recording holds no messages", args.input.display());
    }
    let report = reckon_inspect::analyze(&g, &options)
        .map_err(|e| anyhow!("{}: {e}", args.input.display()))?;
    let t0 = g.t0_ns as f64 * 1e-9;
    let (reference, reference_name) = match (&args.truth, &args.truth_topic) {
        (Some(p), _) => {
            let tr = track_of(&tum(p)?, t0);
            let inside =
                tr.t.iter()
                    .filter(|t| (0.0..=g.span_s).contains(*t))
                    .count();
            if inside < 3 {
                bail!(
                    "--truth {}: {} poses, none within the recording's time ({:.3}–{:.3} s): the \
                     stamps must be in the recording's clock",
                    p.display(),
                    tr.t.len(),
                    t0,
                    t0 + g.span_s
                );
            }
            (Some(tr), p.display().to_string())
        }
        (None, Some(topic)) => {
            let tr = reckon_twin::topic_track(&g, topic).ok_or_else(|| {
                anyhow!("--truth-topic {topic}: not a topic with poses or fixes in the recording")
            })?;
            (Some(tr), topic.clone())
        }
        (None, None) => (None, String::new()),
    };
    let input = reckon_twin::TwinInput {
        reference,
        reference_name,
        recording_name: args.input.display().to_string(),
        tfs,
    };
    let twin = reckon_twin::build(&g, &report, &input)
        .map_err(|e| anyhow!("{}: {e}", args.input.display()))?;
    outputs.write(out, twin.toml.as_bytes())?;
    let text = if args.json {
        let mut j = twin.to_json();
        j["output"] = serde_json::json!(out.display().to_string());
        j["wall_s"] = serde_json::json!(clock.elapsed().as_secs_f64());
        j.to_string() + "\n"
    } else {
        twin_text(&twin, out)
    };
    outputs.finish(&text)
}

fn twin_text(t: &reckon_twin::Twin, out: &Path) -> String {
    let mut s = format!(
        "twin written to {}: {:.0} m route from {} ({} waypoints, {} stops), {:.0} s\n\nestimated:\n",
        out.display(),
        t.route_length_m,
        t.route_source,
        t.waypoints,
        t.stops,
        t.duration_s
    );
    for e in &t.estimates {
        let unc = e
            .uncertainty
            .map(|u| format!(" ± {u:.3e}"))
            .unwrap_or_default();
        s.push_str(&format!(
            "  {} = {:.6e}{unc}  ({})\n",
            e.key, e.value, e.source
        ));
    }
    s.push_str("defaults (not estimated from this recording):\n");
    for d in &t.defaults {
        s.push_str(&format!("  {} = {}  ({})\n", d.key, d.value, d.why));
    }
    s
}

fn check(args: &Args) -> Result<()> {
    let clock = std::time::Instant::now();
    let twin_path = args
        .twin
        .as_ref()
        .ok_or_else(|| anyhow!("--check needs the twin TOML"))?;
    let scenario = reckon_sim::load_scenario(&twin_path.display().to_string())?;
    let seeds = crate::limits::seeds(args.seeds)?;
    let drift_times = crate::limits::drift_times("--drift-times", &args.drift_times)?;
    let sensors: Vec<String> = args.sensors.iter().map(|s| s.to_string()).collect();
    for s in &sensors {
        if !s.contains("+gnss") {
            bail!("--sensors {s}: the outage experiment needs a GNSS sensor set (add +gnss)");
        }
    }
    let tfs = crate::setup::parse_tfs(&args.tf)?;
    let map = crate::setup::topic_map(&args.remap)?;
    let duration = crate::study_recording::recording_duration_s(&args.input)?;
    let outages = periodic_outages(&args.outages, duration)?;
    // the real drive
    let recording = reckon_io::open_recording(&args.input)?.with_topic_map(map);
    let mut records: Vec<Record> = recording.collect::<Result<_, _>>()?;
    crate::setup::TfPrecedence::new("reckon twin", &tfs).screen_all(&mut records);
    let gnss_topic = match &args.gnss_topic {
        Some(t) => t.clone(),
        None => ["/gps/fix", topics::GPS]
            .into_iter()
            .find(|t| records.iter().any(|r| r.topic == *t))
            .map(String::from)
            .ok_or_else(|| {
                anyhow!(
                    "{}: no /gps/fix or {}: give --gnss-topic",
                    args.input.display(),
                    topics::GPS
                )
            })?,
    };
    let reference = match &args.truth {
        Some(p) => Some(crate::study_recording::reference_from_tum(p, "--truth")?),
        None => None,
    };
    let spec = |gnss: &str, truth: Option<String>, tfs: Vec<_>| RecordingSpec {
        gnss_topic: gnss.to_string(),
        truth_topic: truth,
        outages: outages.clone(),
        filters: args.filters.clone(),
        sensors: sensors.clone(),
        drift_times_s: drift_times.clone(),
        tfs,
        imu_profile: args.imu_profile.clone(),
        eskf: None,
    };
    let real = run_records(
        &records,
        &args.input.display().to_string(),
        spec(&gnss_topic, args.truth_topic.clone(), tfs),
        reference,
    )
    .with_context(|| format!("the real drive {}", args.input.display()))?;
    drop(records);
    // the twin's seeds, in parallel; each the same experiment against its own truth
    let twins = crate::twin_check::twin_runs(
        &scenario,
        seeds,
        args.seed,
        &|| spec(topics::GPS, Some(topics::TRUTH.to_string()), Vec::new()),
        &twin_path.display().to_string(),
    )?;
    let rows = crate::twin_check::compare(&real, &twins, &sensors, &args.filters, &drift_times);
    let wall = clock.elapsed().as_secs_f64();
    let text = if args.json {
        serde_json::json!({
            "recording": args.input.display().to_string(),
            "twin": twin_path.display().to_string(),
            "outages": outages.len(),
            "seeds": seeds,
            "rows": rows,
            "wall_s": wall,
        })
        .to_string()
            + "\n"
    } else {
        let mut t = format!(
            "twin check: {} outages ({}) on {} and {seeds} twin seeds\n\n| filter | sensors | drift at | real mean | twin mean | twin 10–90 % | inside |\n|---|---|---|---|---|---|---|\n",
            outages.len(),
            args.outages,
            args.input.display()
        );
        let m = |v: Option<f64>| v.map_or("—".to_string(), |x| format!("{x:.2} m"));
        for r in &rows {
            t.push_str(&format!(
                "| {} | {} | {} s | {} | {} | {} – {} | {} |\n",
                r.filter,
                r.sensors,
                time_key(r.drift_s),
                m(r.real_mean),
                m(r.twin_mean),
                m(r.twin_p10),
                m(r.twin_p90),
                match r.inside {
                    Some(true) => "yes",
                    Some(false) => "no",
                    None => "—",
                }
            ));
        }
        t
    };
    crate::stdout::print(&text)?;
    eprintln!("twin check in {wall:.1} s");
    Ok(())
}
