//! `reckon fuse`: runs any filter over a recording.
//!
//! The flags resolve into a [`reckon_filter::FilterSpec`] ([`crate::setup::resolve_filter`]);
//! the replay engine ([`crate::replay`]) reads the recording once and drives the estimator it
//! builds; the published estimates are written as `/odometry/filtered` (MCAP), CSV or a TUM
//! trajectory while streaming, one pose per stamp.

use crate::fusion::FilterName;
use crate::replay::{ReplayInput, check_topics, replay};
use crate::truth::TruthCollector;
use anyhow::{Context, bail};
use reckon_core::msg::{
    Header, Message, Odometry, Pose, PoseWithCovariance, Record, TransformStamped, Twist,
    TwistWithCovariance,
};
use reckon_filter::config::FilterConfig;
use reckon_filter::state::Estimate;
use reckon_filter::{Estimator, FilterKind};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Run a filter over a recording: ekf or ukf (robot_localization compatible), eskf (error-state
/// filter with online calibration), or plain (speed × heading from the gyro, the baseline).
///
/// The final estimate and per-topic input counts are printed (`--json`: one JSON object on
/// stdout).
#[derive(clap::Args)]
pub struct Args {
    /// Recording: .mcap, ROS 1 .bag, ROS 2 .db3 or bag folder, CSV folder.
    pub input: PathBuf,
    #[command(flatten)]
    pub setup: FilterSetup,
    /// Ground-truth topic; when the recording has it, `--json` adds `metrics` (as `eval`).
    #[arg(long, default_value = reckon_core::msg::topics::TRUTH)]
    pub truth_topic: String,
    /// GNSS input topic: nav_msgs/Odometry, or sensor_msgs/NavSatFix (converted as
    /// navsat_transform does; with `--sensors …+gnss` the heading between the earth frame and
    /// the filter's comes from the course over ground). For `--filter eskf`, its GNSS topic.
    #[arg(long)]
    pub gnss_topic: Option<String>,
    /// Withhold GNSS messages in START:END (seconds from the recording's first record).
    /// Repeatable.
    #[arg(long = "gnss-outage", value_name = "START:END")]
    pub gnss_outage: Vec<String>,
    /// robot_localization navsat_transform parameters (YAML): fixes on `gps/fix` (or
    /// `--gnss-topic`) become the odometry/gps input of the rl filter configured by --config.
    #[arg(long)]
    pub navsat: Option<PathBuf>,
    /// Write the estimates: .mcap (/odometry/filtered), .csv or .tum.
    #[arg(short = 'o', long = "output")]
    pub output: Option<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Decode the recording on a second core while the filter runs: about a third less wall
    /// time, more CPU in all (each record moves between the cores' caches). Same output.
    #[arg(long)]
    pub read_ahead: bool,
}

/// `fuse`'s input: `--read-ahead` decodes on a second core where there is one.
pub fn replay_input<'a>(args: &'a Args, map: &'a reckon_io::TopicMap) -> ReplayInput<'a> {
    ReplayInput {
        path: &args.input,
        map,
        mode: reckon_io::read_ahead::ReadMode::ahead_if(args.read_ahead),
    }
}

/// How the filter is chosen and fed, shared by `fuse` and the live `node`: the filter, its
/// configuration (a file or a preset), the transforms and the topic renames.
#[derive(clap::Args, Clone)]
pub struct FilterSetup {
    /// Filter parameters: robot_localization YAML (ROS 1 flat or ROS 2 `ros__parameters`
    /// form) or reckon TOML (`.toml`); for `--filter eskf` an ESKF TOML. Either this or
    /// `--sensors`.
    #[arg(long, required_unless_present = "sensors")]
    pub config: Option<PathBuf>,
    /// Instead of a config file: a sensor-set preset for reckon-simulated recordings
    /// (wheel, wheel+gyro, wheel+imu, imu, each optionally +gnss).
    /// Parts in any order and case (`gyro+wheel` is `wheel+gyro`).
    #[arg(long, conflicts_with = "config")]
    pub sensors: Option<reckon_filter::SensorSet>,
    /// IMU grade the ESKF's noise model assumes with `--sensors` (ideal, cheap, industrial,
    /// tactical).
    #[arg(long, default_value = "industrial")]
    pub imu_profile: reckon_filter::eskf::ImuProfile,
    /// ESKF with `--sensors`: wheel data from the wheel-odometry twist (`odometry`) or the raw
    /// joint rates and steering angle on /joint_states (`joint-states`, which also lets the
    /// slip detector compare the drive axle with the free-rolling one).
    #[arg(long, default_value = "odometry")]
    pub wheels: reckon_filter::eskf::WheelSource,
    /// ROS 2 node whose parameters to use when the YAML file holds several.
    #[arg(long)]
    pub node: Option<String>,
    /// Filter: ekf, ukf (robot_localization compatible), eskf (error-state filter with
    /// online calibration and slip detection) or plain (speed × heading from the gyro, the
    /// gyro bias from an initial rest: the baseline every result is compared with).
    #[arg(long, value_enum, default_value_t = FilterName::Ekf)]
    pub filter: FilterName,
    /// Static transform "PARENT CHILD X Y Z ROLL PITCH YAW" (metres, radians), added to any
    /// /tf_static of the recording or graph. Repeatable.
    #[arg(long = "tf", value_name = "\"PARENT CHILD X Y Z ROLL PITCH YAW\"")]
    pub tf: Vec<String>,
    /// Rename a topic before fusing, ROS style: `--remap /wheel/odom:=/odometry/wheel` (the
    /// recorded or graph topic FROM feeds the input the configuration calls TO). Repeatable.
    #[arg(long = "remap", value_name = "FROM:=TO")]
    pub remap: Vec<String>,
}

/// Parses one `--tf` value.
pub fn parse_tf(s: &str) -> anyhow::Result<TransformStamped> {
    let parts: Vec<&str> = s.split_whitespace().collect();
    if parts.len() != 8 {
        bail!(
            "--tf \"{s}\": expected 8 fields \"PARENT CHILD X Y Z ROLL PITCH YAW\", got {}",
            parts.len()
        );
    }
    let mut v = [0.0; 6];
    for (k, p) in parts[2..].iter().enumerate() {
        v[k] = p
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .with_context(|| format!("--tf \"{s}\": '{p}' is not a finite number"))?;
    }
    Ok(reckon_filter::frames::transform_from_xyz_rpy(
        parts[0],
        parts[1],
        [v[0], v[1], v[2]],
        [v[3], v[4], v[5]],
    ))
}

/// Loads a filter configuration file (YAML or TOML by extension), returning it and warnings.
pub fn load_config(
    path: &Path,
    node: Option<&str>,
    filter: FilterKind,
) -> anyhow::Result<(FilterConfig, Vec<String>)> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read config {}", path.display()))?;
    let is_toml = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    let loaded = if is_toml {
        FilterConfig::from_toml(&text)
    } else {
        FilterConfig::from_rl_yaml_node(&text, node)
    }
    .with_context(|| format!("config {}", path.display()))?;
    let mut warnings = loaded.warnings;
    if !loaded.ukf_keys.is_empty() && filter == FilterKind::Ekf {
        warnings.push(format!(
            "sets {} (UKF parameters, as for rl's ukf_node), but the EKF runs: pass --filter ukf \
             to run the UKF",
            loaded.ukf_keys.join(", ")
        ));
    }
    Ok((loaded.config, warnings))
}

pub(crate) enum Output {
    Mcap(Box<reckon_io::McapWriter>),
    Csv(reckon_io::AtomicFile, PathBuf),
    /// Written on a second thread ([`crate::tum_behind`]).
    Tum(Box<crate::tum_behind::TumBehind>),
}

/// The estimate as the nav_msgs/Odometry rl publishes.
#[cfg_attr(not(feature = "ros2"), allow(dead_code))]
pub fn estimate_to_odometry(e: &Estimate, cfg: &FilterConfig) -> Odometry {
    estimate_to_odometry_in(e, &cfg.world_frame, &cfg.base_link_frame_output)
}

/// The estimate as nav_msgs/Odometry in `world` with child frame `child`.
pub fn estimate_to_odometry_in(e: &Estimate, world: &str, child: &str) -> Odometry {
    Odometry {
        header: Header {
            stamp_ns: e.stamp_ns,
            frame_id: world.to_string(),
        },
        child_frame_id: child.to_string(),
        pose: PoseWithCovariance {
            pose: Pose {
                position: e.position(),
                orientation: *e.orientation().quaternion(),
            },
            covariance: e.pose_covariance(),
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: e.v_in_base(),
                angular: e.w_in_base(),
            },
            covariance: e.twist_covariance(),
        },
    }
}

const CSV_HEADER: &str = "t,x,y,z,qx,qy,qz,qw,roll,pitch,yaw,vx,vy,vz,vroll,vpitch,vyaw,ax,ay,az,\
var_x,var_y,var_z,var_roll,var_pitch,var_yaw,var_vx,var_vy,var_vz\n";

/// One CSV row: the TUM pose, the rest of the state, the state variances (`CSV_HEADER`).
fn write_csv_row(f: &mut impl Write, e: &Estimate) -> std::io::Result<()> {
    let s = &e.state;
    let q = *reckon_core::rotation::quat_from_rpy(s[3], s[4], s[5]).quaternion();
    write!(
        f,
        "{},{},{},{},{},{},{},{}",
        reckon_core::time::Seconds(e.stamp_ns),
        s[0],
        s[1],
        s[2],
        q.i,
        q.j,
        q.k,
        q.w
    )?;
    for i in 3..15 {
        write!(f, ",{}", s[i])?;
    }
    for i in 0..9 {
        write!(f, ",{}", e.covariance[(i, i)])?;
    }
    f.write_all(b"\n")
}

impl Output {
    /// Whether the file holds poses only (no covariance, no twist).
    pub fn poses_only(&self) -> bool {
        matches!(self, Output::Tum(_))
    }

    pub(crate) fn create(path: &Path) -> anyhow::Result<Output> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        Ok(match ext.as_str() {
            "mcap" => Output::Mcap(Box::new(reckon_io::McapWriter::create(path)?)),
            "csv" => {
                let mut f = reckon_io::AtomicFile::create(path)?;
                f.write_all(CSV_HEADER.as_bytes())
                    .with_context(|| format!("writing {}", path.display()))?;
                Output::Csv(f, path.to_path_buf())
            }
            "tum" | "txt" => {
                let w = reckon_io::csv_io::TumWriter::create(path)?;
                let behind = crate::tum_behind::TumBehind::new(w)
                    .with_context(|| format!("-o {}: starting its writer", path.display()))?;
                Output::Tum(Box::new(behind))
            }
            _ => bail!(
                "-o {}: unknown output format '{ext}' (expected .mcap, .csv or .tum)",
                path.display()
            ),
        })
    }

    pub(crate) fn write(&mut self, e: &Estimate, frames: &(String, String)) -> anyhow::Result<()> {
        match self {
            Output::Mcap(w) => {
                let rec = Record {
                    topic: reckon_core::msg::topics::FILTERED.to_string(),
                    log_time_ns: e.stamp_ns,
                    msg: Message::Odometry(Box::new(estimate_to_odometry_in(
                        e, &frames.0, &frames.1,
                    ))),
                };
                w.write(&rec)?;
            }
            Output::Csv(f, path) => {
                write_csv_row(f, e).with_context(|| format!("writing {}", path.display()))?;
            }
            Output::Tum(w) => {
                let s = &e.state;
                w.write(e.stamp_ns, [s[0], s[1], s[2], s[3], s[4], s[5]])?;
            }
        }
        Ok(())
    }

    /// Completes the file; it is renamed into place with the command's other outputs
    /// ([`crate::outputs::Outputs::commit`]).
    pub(crate) fn finish(self) -> anyhow::Result<reckon_io::AtomicFile> {
        Ok(match self {
            Output::Mcap(w) => w.finish_uncommitted()?,
            Output::Csv(f, _) => f,
            Output::Tum(w) => w.finish()?.into_uncommitted(),
        })
    }
}

/// The `--remap` flags as a topic map.
pub fn topic_map(remaps: &[String]) -> anyhow::Result<reckon_io::TopicMap> {
    let mut map = reckon_io::TopicMap::default();
    for r in remaps {
        let (from, to) =
            reckon_io::TopicMap::parse_remap(r).map_err(|e| anyhow::anyhow!("--remap {r}: {e}"))?;
        map = map.rename(&from, &to);
    }
    Ok(map)
}

pub use crate::replay::for_each_record;

/// The command's outputs: the input and config are inputs, `-o` is claimed (refused when it
/// is one of them).
pub(crate) fn claim_outputs(args: &Args) -> anyhow::Result<crate::outputs::Outputs> {
    let mut outputs = crate::outputs::Outputs::new();
    outputs.input(&args.input);
    if let Some(c) = &args.setup.config {
        outputs.input(c);
    }
    if let Some(n) = &args.navsat {
        outputs.input(n);
    }
    if let Some(o) = &args.output {
        outputs.claim("-o", o)?;
    }
    Ok(outputs)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if !args.input.exists() {
        bail!("{}: no such file or folder", args.input.display());
    }
    let mut outputs = claim_outputs(&args)?;
    let tfs = args
        .setup
        .tf
        .iter()
        .map(|s| parse_tf(s))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let map = topic_map(&args.setup.remap)?;
    let (mut spec, mut warnings) =
        crate::setup::resolve_filter(&args.setup, args.gnss_topic.as_deref(), &tfs)?;
    let (mut feed, feed_warnings) = crate::gnss_feed::build_feed(&args, &mut spec, &tfs, &map)?;
    for w in &feed_warnings {
        eprintln!("reckon fuse: warning: {w}");
    }
    warnings.extend(feed_warnings);
    let mut est = spec.build()?;
    // navsat's output topic is made here, not read from the recording
    let made = feed.navsat.as_ref().map(|n| n.out_topic.clone());
    let topics: Vec<String> = est
        .input_topics()
        .into_iter()
        .filter(|t| Some(t) != made.as_ref())
        .collect();
    check_topics(&args.input, &map, &topics)?;
    let truth = std::cell::RefCell::new(TruthCollector::new(
        &args.input,
        &args.truth_topic,
        args.json,
    )?);
    let truth_topic = truth.borrow().topic().map(str::to_string);
    let mut out = match &args.output {
        Some(p) => Some(Output::create(p)?),
        None => None,
    };
    // a TUM file holds poses only, and without metrics nothing else reads a covariance
    if out.as_ref().is_none_or(Output::poses_only) && truth_topic.is_none() {
        est.skip_covariance();
    }
    let frames = est.output_frames();
    // one pose per stamp: an estimate published at the stamp of the one before replaces it
    // (the later one has seen more measurements), so each is written once the next is known
    let mut pending: Option<Estimate> = None;
    let res = replay(
        &replay_input(&args, &map),
        est.as_mut(),
        &mut feed,
        truth_topic.as_deref(),
        |e| {
            truth.borrow_mut().add_estimate(e);
            let Some(o) = out.as_mut() else {
                return Ok(());
            };
            match pending.replace(e.clone()) {
                Some(p) if p.stamp_ns != e.stamp_ns => o.write(&p, &frames),
                _ => Ok(()),
            }
        },
        |rec| truth.borrow_mut().add_record(rec),
    )?;
    if let Some(mut o) = out {
        if let Some(p) = pending {
            o.write(&p, &frames)?;
        }
        outputs.keep(o.finish()?);
    }
    warn_after_replay(est.as_ref(), &feed);
    let Some(last) = est.latest() else {
        bail!(
            "{}: the {} never produced an estimate: none of its inputs [{}] gave a usable message \
             (inputs: {})",
            args.input.display(),
            est.name(),
            topics.join(", "),
            serde_json::to_string(&est.summary().get("inputs"))?
        );
    };
    let mut summary = summary_json(&res, &last, est.as_ref(), &warnings, &feed);
    if let Some(m) = truth.into_inner().metrics()? {
        summary["metrics"] = m;
    }
    // the outputs appear together, once standard output was written
    let text = if args.json {
        serde_json::to_string(&summary)? + "\n"
    } else {
        String::new()
    };
    outputs.finish(&text)?;
    if !args.json {
        print_result(est.as_ref(), &args.input, &res, &last);
    }
    Ok(())
}

/// The estimator's and the GNSS feed's warnings, and each input topic's skipped messages.
fn warn_after_replay(est: &dyn Estimator, feed: &crate::gnss_feed::GnssFeed) {
    for w in est.warnings() {
        eprintln!("reckon fuse: warning: {w}");
    }
    for w in feed.report() {
        eprintln!("reckon fuse: warning: {w}");
    }
    for (topic, c) in est.inputs() {
        crate::gnss::SkipReport {
            total: c.used + c.rejected + c.skipped,
            skipped: c.skipped,
            reasons: c.skip_reasons.clone(),
        }
        .warn(
            "reckon fuse",
            &topic,
            "skipped messages are never fused; fix the covariances or frames named, or give \
             the missing --tf",
        );
    }
}

/// `fuse --json`'s summary of the run (without the metrics): the final state, the counts, the
/// estimator's own keys, the command's warnings and the GNSS feed's outages and navsat.
fn summary_json(
    res: &crate::replay::Replayed,
    last: &Estimate,
    est: &dyn Estimator,
    warnings: &[String],
    feed: &crate::gnss_feed::GnssFeed,
) -> serde_json::Value {
    let p = last.position();
    let rpy = last.rpy();
    let v = last.v_in_base();
    let mut summary = serde_json::json!({
        "final": {
            "t": reckon_core::time::ns_to_s(last.stamp_ns),
            "x": p.x, "y": p.y, "z": p.z,
            "roll": rpy.x, "pitch": rpy.y, "yaw": rpy.z,
            "vx": v.x, "vy": v.y, "vz": v.z,
        },
        "filter": est.name(),
        "estimates": res.estimates,
        "records": res.records,
    });
    let own = est.summary();
    let obj = summary.as_object_mut().expect("an object");
    for (k, v) in own {
        obj.insert(k, v);
    }
    // the command's warnings come before the estimator's
    match obj.get_mut("warnings").and_then(|w| w.as_array_mut()) {
        Some(list) => {
            let mut all: Vec<serde_json::Value> =
                warnings.iter().map(|w| serde_json::json!(w)).collect();
            all.append(list);
            *list = all;
        }
        None if !warnings.is_empty() => {
            obj.insert("warnings".into(), serde_json::json!(warnings));
        }
        None => {}
    }
    let gnss = feed.json();
    if let Some(g) = gnss.as_object().filter(|o| !o.is_empty()) {
        match obj.get_mut("gnss").and_then(|v| v.as_object_mut()) {
            // the estimator's own GNSS summary gets the feed's outages beside it
            Some(own) => own.extend(g.clone()),
            None => {
                obj.insert("gnss".into(), gnss);
            }
        }
    }
    summary
}

/// The text summary of a run on stderr: the final pose and the estimator's lines.
fn print_result(est: &dyn Estimator, input: &Path, res: &crate::replay::Replayed, last: &Estimate) {
    let p = last.position();
    eprintln!(
        "{} over {}: {} estimates; final t = {:.3} s: x = {:.4}, y = {:.4}, z = {:.4} m, yaw = {:.4} rad",
        est.name(),
        input.display(),
        res.estimates,
        reckon_core::time::ns_to_s(last.stamp_ns),
        p.x,
        p.y,
        p.z,
        last.yaw()
    );
    for line in est.report() {
        eprintln!("{line}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use reckon_filter::Node;

    /// Issue 16: `replay` passes the topics its node cannot use over undecoded; what it
    /// publishes must be what the node publishes when it reads every record. The recording's
    /// first and last records are on a topic the filter does not read (truth, joint states),
    /// so the publish grid and the final cycle depend on those passed-over times.
    #[test]
    fn issue16_passing_over_unread_topics_changes_no_estimate() {
        let mut scenario = reckon_sim::Scenario::builtin("thesis-route").expect("built-in");
        scenario.duration_s = Some(20.0);
        let sim = reckon_sim::simulate(&scenario, 3);
        let first = sim.records.first().expect("records").log_time_ns;
        // the filter's inputs start 37 ms after the first (unread) truth and joint states …
        let read = |t: &str| {
            t == reckon_core::msg::topics::IMU || t == reckon_core::msg::topics::WHEEL_ODOM
        };
        let mut records: Vec<Record> = sim
            .records
            .iter()
            .filter(|r| !(read(&r.topic) && r.log_time_ns < first + 37_000_000))
            .cloned()
            .collect();
        assert!(!read(&records[0].topic));
        // … and an unread record comes 45 ms after the last
        let mut late = records[records.len() - 1].clone();
        late.topic = "/unread/late".into();
        late.log_time_ns += 45_000_000;
        records.push(late);
        let dir = std::env::temp_dir().join(format!("reckon-fuse-wanted-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("drive.mcap");
        let mut w = reckon_io::McapWriter::create(&path).unwrap();
        w.write_all(&records).unwrap();
        w.finish().unwrap();
        let config = reckon_filter::preset("wheel+imu").unwrap();
        let map = reckon_io::TopicMap::default();
        // every record read
        let mut node = Node::new(config.clone(), FilterKind::Ekf, &[]).unwrap();
        let mut all = Vec::new();
        for r in reckon_io::open_recording(&path).unwrap() {
            node.process_with(&r.unwrap(), &mut |e| all.push(e));
        }
        all.extend(node.finish());
        // the replay, which reads only /imu, /odometry/wheel and /tf_static
        let mut node = Node::new(config, FilterKind::Ekf, &[]).unwrap();
        let mut feed = crate::gnss_feed::GnssFeed {
            outages: crate::gnss_feed::Outages::parse(&[]).unwrap(),
            gnss_topic: None,
            navsat: None,
        };
        let mut got = Vec::new();
        let input = ReplayInput {
            path: &path,
            map: &map,
            mode: reckon_io::read_ahead::ReadMode::Inline,
        };
        let res = replay(
            &input,
            &mut node,
            &mut feed,
            None,
            |e| {
                got.push(e.clone());
                Ok(())
            },
            |_| {},
        )
        .unwrap();
        assert_eq!(res.records as usize, records.len());
        assert!(got.len() > 500, "{}", got.len());
        assert_eq!(got.len(), all.len());
        for (a, b) in got.iter().zip(&all) {
            assert_eq!(a.stamp_ns, b.stamp_ns);
            assert_eq!(a.state, b.state);
            assert_eq!(a.covariance, b.covariance);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
