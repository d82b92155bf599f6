//! `reckon fuse`: runs a robot_localization-compatible filter over a recording.
//!
//! Reads the recording as a stream (ROS 1 `.bag` via `reckon_io::ros1bag`, everything else via
//! `reckon_io::open_recording`), feeds every record to a `reckon_filter::Node`, and writes the
//! published estimates as `/odometry/filtered` (MCAP), CSV or a TUM trajectory while streaming.

use crate::fusion::FilterName;
use anyhow::{Context, bail};
use nalgebra::Matrix6;
use reckon_core::msg::{
    Header, Message, Odometry, Pose, PoseWithCovariance, Record, TransformStamped, Twist,
    TwistWithCovariance,
};
use reckon_filter::config::FilterConfig;
use reckon_filter::state::Estimate;
use reckon_filter::{FilterKind, Node};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Run an EKF or UKF (robot_localization compatible) over a recording.
///
/// The filter publishes at the configured `frequency` on the recording's clock; the final
/// estimate and per-topic input counts are printed (`--json`: one JSON object on stdout).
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

/// The recording a replay reads: its path, the topic renames, and where it is decoded.
pub struct ReplayInput<'a> {
    pub path: &'a Path,
    pub map: &'a reckon_io::TopicMap,
    pub mode: reckon_io::read_ahead::ReadMode,
}

impl<'a> ReplayInput<'a> {
    /// `fuse`'s input: `--read-ahead` decodes on a second core where there is one.
    pub fn of(args: &'a Args, map: &'a reckon_io::TopicMap) -> Self {
        ReplayInput {
            path: &args.input,
            map,
            mode: reckon_io::read_ahead::ReadMode::ahead_if(args.read_ahead),
        }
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
    /// Filter: ekf, ukf (robot_localization compatible) or eskf (error-state filter with
    /// online calibration and slip detection).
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
pub fn estimate_to_odometry(e: &Estimate, cfg: &FilterConfig) -> Odometry {
    let s = &e.state;
    let q = reckon_core::rotation::quat_from_rpy(s[3], s[4], s[5]);
    let pose_cov: Matrix6<f64> = e.covariance.fixed_view::<6, 6>(0, 0).into_owned();
    let twist_cov: Matrix6<f64> = e.covariance.fixed_view::<6, 6>(6, 6).into_owned();
    Odometry {
        header: Header {
            stamp_ns: e.stamp_ns,
            frame_id: cfg.world_frame.clone(),
        },
        child_frame_id: cfg.base_link_frame_output.clone(),
        pose: PoseWithCovariance {
            pose: Pose {
                position: nalgebra::Vector3::new(s[0], s[1], s[2]),
                orientation: *q.quaternion(),
            },
            covariance: pose_cov,
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: nalgebra::Vector3::new(s[6], s[7], s[8]),
                angular: nalgebra::Vector3::new(s[9], s[10], s[11]),
            },
            covariance: twist_cov,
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

    pub(crate) fn write(&mut self, e: &Estimate, cfg: &FilterConfig) -> anyhow::Result<()> {
        match self {
            Output::Mcap(w) => {
                let rec = Record {
                    topic: reckon_core::msg::topics::FILTERED.to_string(),
                    log_time_ns: e.stamp_ns,
                    msg: Message::Odometry(Box::new(estimate_to_odometry(e, cfg))),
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

/// What a replay produced.
pub struct FuseResult {
    pub node: Node,
    pub estimates: u64,
    pub records: u64,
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

/// Streams every record of `input` (any format), topics renamed by `map`, in log-time order.
pub fn for_each_record(
    input: &Path,
    map: &reckon_io::TopicMap,
    mut f: impl FnMut(&Record) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    for rec in reckon_io::open_recording(input)?.with_topic_map(map.clone()) {
        f(&rec?)?;
    }
    Ok(())
}

/// Whether the recording has `topic` (read from its index, not its messages).
pub fn recording_has_topic(input: &Path, topic: &str) -> anyhow::Result<bool> {
    Ok(reckon_io::open_recording(input)?.has_topic(topic))
}

/// Replays `input` through a node (GNSS passing through `feed`: outages, navsat), handing
/// every published estimate to `sink` as it is made and every record to `on_record`. A gap in
/// the recording worth too many publish cycles is an error naming the record
/// ([`crate::limits::SpanGuard`]).
pub fn replay(
    input: &ReplayInput<'_>,
    mut node: Node,
    feed: &mut crate::gnss_feed::GnssFeed,
    also_wanted: Option<&str>,
    mut sink: impl FnMut(&Estimate) -> anyhow::Result<()>,
    mut on_record: impl FnMut(&Record),
) -> anyhow::Result<FuseResult> {
    let mut estimates = 0u64;
    let mut records = 0u64;
    let mut guard = crate::limits::SpanGuard::new(input.path, node.config().frequency);
    let mut fed = Vec::new();
    let cfg = node.config().clone();
    let (by_node, by_feed) = (node.topic_filter(), feed.wants());
    let also = also_wanted.map(str::to_string);
    // navsat publishes on the record clock, stamped with the record that moved it: it must
    // see every record's time, so with navsat nothing is passed over
    let every = feed.navsat.is_some();
    let wanted = move |t: &str| every || by_node(t) || by_feed(t) || also.as_deref() == Some(t);
    // one step of the replay: the node reads `rec`, or (None) only moves its clock to `t`
    let mut step = |t: i64, rec: Option<&Record>| -> anyhow::Result<()> {
        let pass = match rec {
            Some(r) => {
                guard.check(r)?;
                records += 1;
                on_record(r);
                feed.route(r, &mut fed)
            }
            None => {
                guard.check_at(t, "(a topic not read)")?;
                feed.tick(t, &mut fed);
                false
            }
        };
        let mut failed = None;
        let mut publish = |e: Estimate, feed: &mut crate::gnss_feed::GnssFeed| {
            estimates += 1;
            feed.estimate(&e, &cfg);
            if failed.is_none()
                && let Err(err) = sink(&e)
            {
                failed = Some(err);
            }
        };
        for r in fed.iter().chain(rec.filter(|_| pass)) {
            node.process_with(r, &mut |e| publish(e, feed));
        }
        if rec.is_none() {
            node.advance_with(t, &mut |e| publish(e, feed));
        }
        failed.map_or(Ok(()), Err)
    };
    let passed = for_each_wanted_record(input, wanted, &mut step)?;
    records += passed;
    for e in node.finish() {
        estimates += 1;
        sink(&e)?;
    }
    Ok(FuseResult {
        node,
        estimates,
        records,
    })
}

/// Streams the records of `input` (topics renamed by its map) whose delivered topic `wanted`
/// accepts, in log-time order, as `f(log_time, Some(record))`; the others are not decoded
/// where the format allows it, and `f(t, None)` gets the log times a replay's clock must pass
/// through for them (the first and the last of each run between two delivered records,
/// before the next record). Returns how many messages were passed over. The recording is
/// decoded where `input.mode` says ([`reckon_io::read_ahead`]).
pub fn for_each_wanted_record(
    input: &ReplayInput<'_>,
    wanted: impl Fn(&str) -> bool + Send + Sync + 'static,
    f: &mut impl FnMut(i64, Option<&Record>) -> anyhow::Result<()>,
) -> anyhow::Result<u64> {
    let recording = reckon_io::open_recording(input.path)?
        .with_topic_map(input.map.clone())
        .with_wanted(wanted);
    let mut passed = 0;
    reckon_io::read_ahead::for_each_event(recording, input.mode, &mut |e| match e {
        reckon_io::read_ahead::Event::Passed(u) => {
            passed += u.count;
            f(u.first_ns, None)?;
            if u.last_ns != u.first_ns {
                f(u.last_ns, None)?;
            }
            Ok(())
        }
        reckon_io::read_ahead::Event::Record(r) => f(r.log_time_ns, Some(r)),
    })?;
    Ok(passed)
}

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

/// Warns on stderr about each configured topic the recording lacks; an error when it has
/// none of them (`topics`: the configured input topics, after `--remap`).
pub(crate) fn check_topics(
    input: &Path,
    map: &reckon_io::TopicMap,
    topics: &[String],
) -> anyhow::Result<()> {
    let recording = reckon_io::open_recording(input)?;
    let delivered: std::collections::BTreeSet<String> = recording
        .topics()
        .iter()
        .filter(|t| map.keeps(&t.topic))
        .map(|t| map.name(&t.topic).to_string())
        .collect();
    if delivered.is_empty() {
        return Ok(()); // the container lists no topics up front (an MCAP without summary)
    }
    let has = |t: &str| delivered.contains(t);
    let missing: Vec<&String> = topics.iter().filter(|t| !has(t.as_str())).collect();
    if !topics.is_empty() && missing.len() == topics.len() {
        bail!(
            "{}: none of the configured input topics is in the recording: {} (see `reckon info \
             {}` for its topics, or use --remap FROM:=TO)",
            input.display(),
            topics.join(", "),
            input.display()
        );
    }
    for t in missing {
        eprintln!(
            "reckon fuse: warning: {}: configured topic {t} is not in the recording",
            input.display()
        );
    }
    Ok(())
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if !args.input.exists() {
        bail!("{}: no such file or folder", args.input.display());
    }
    let mut outputs = claim_outputs(&args)?;
    let kind = match args.setup.filter {
        FilterName::Eskf => return super::fuse_eskf::run(&args, outputs),
        FilterName::Ekf => FilterKind::Ekf,
        FilterName::Ukf => FilterKind::Ukf,
    };
    if args.setup.wheels != reckon_filter::eskf::WheelSource::Odometry {
        bail!(
            "--wheels {}: only the ESKF reads raw joint states; the {} fuses the wheel-odometry twist",
            args.setup.wheels,
            args.setup.filter
        );
    }
    let (mut config, mut warnings) = filter_config(&args, kind)?;
    let tfs = args
        .setup
        .tf
        .iter()
        .map(|s| parse_tf(s))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let map = topic_map(&args.setup.remap)?;
    let (mut feed, feed_warnings) = crate::gnss_feed::build_feed(&args, &mut config, &tfs, &map)?;
    for w in &feed_warnings {
        eprintln!("reckon fuse: warning: {w}");
    }
    warnings.extend(feed_warnings);
    let node = Node::new(config.clone(), kind, &tfs)?;
    // navsat's output topic is made here, not read from the recording
    let made = feed.navsat.as_ref().map(|n| n.out_topic.clone());
    let mut topics: Vec<String> = config
        .sensors
        .iter()
        .map(|s| s.topic.clone())
        .filter(|t| Some(t) != made.as_ref())
        .collect();
    topics.dedup();
    check_topics(&args.input, &map, &topics)?;
    let truth = std::cell::RefCell::new(super::fuse_eskf::TruthCollector::new(
        &args.input,
        &args.truth_topic,
        args.json,
    )?);
    let truth_topic = truth.borrow().topic().map(str::to_string);
    let mut out = match &args.output {
        Some(p) => Some(Output::create(p)?),
        None => None,
    };
    let res = replay(
        &ReplayInput::of(&args, &map),
        node,
        &mut feed,
        truth_topic.as_deref(),
        |e| {
            truth.borrow_mut().add_estimate(e);
            match out.as_mut() {
                Some(o) => o.write(e, &config),
                None => Ok(()),
            }
        },
        |rec| truth.borrow_mut().add_record(rec),
    )?;
    if let Some(o) = out {
        outputs.keep(o.finish()?);
    }
    let node = &res.node;
    warn_after_replay(node, &feed);
    let Some(last) = node.latest() else {
        let topics: Vec<String> = config
            .sensors
            .iter()
            .map(|s| format!("{} ({})", s.topic, s.name()))
            .collect();
        bail!(
            "{}: the filter never produced an estimate: none of the configured inputs [{}] gave \
             a usable message",
            args.input.display(),
            topics.join(", ")
        );
    };
    let mut summary = summary_json(&res, last, &config, kind, &warnings, &feed);
    if let Some(m) = truth.into_inner().metrics()? {
        summary["metrics"] = m;
    }
    // the last step that can fail is done: the outputs appear together
    outputs.commit()?;
    if args.json {
        crate::stdout::println(&serde_json::to_string(&summary)?)?;
    } else {
        print_result(kind, &args.input, &res, last);
    }
    Ok(())
}

/// The rl configuration: the file's (its warnings printed) or the sensor set's preset.
fn filter_config(args: &Args, kind: FilterKind) -> anyhow::Result<(FilterConfig, Vec<String>)> {
    match (&args.setup.config, &args.setup.sensors) {
        (Some(path), _) => {
            let (c, w) = load_config(path, args.setup.node.as_deref(), kind)?;
            for w in &w {
                eprintln!("reckon fuse: warning: {}: {w}", path.display());
            }
            Ok((c, w))
        }
        (None, Some(set)) => Ok((reckon_filter::preset_for(*set), Vec::new())),
        (None, None) => bail!("give --config FILE or --sensors SET"),
    }
}

/// The node's and the GNSS feed's warnings, and each input topic's skipped messages.
fn warn_after_replay(node: &Node, feed: &crate::gnss_feed::GnssFeed) {
    for w in node.warnings() {
        eprintln!("reckon fuse: warning: {w}");
    }
    for w in feed.report() {
        eprintln!("reckon fuse: warning: {w}");
    }
    for (topic, c) in node.inputs() {
        crate::gnss::SkipReport {
            total: c.used + c.rejected + c.skipped,
            skipped: c.skipped,
            reasons: c.skip_reasons.clone(),
        }
        .warn(
            "reckon fuse",
            topic,
            "skipped messages are never fused; fix the covariances or frames named, or give \
             the missing --tf",
        );
    }
}

/// `fuse --json`'s summary of the run (without the metrics): the final state, per-input
/// counts, the filter's step counts and warnings, GNSS, resets and reverts.
fn summary_json(
    res: &FuseResult,
    last: &Estimate,
    config: &FilterConfig,
    kind: FilterKind,
    warnings: &[String],
    feed: &crate::gnss_feed::GnssFeed,
) -> serde_json::Value {
    let node = &res.node;
    let s = &last.state;
    let mut inputs = serde_json::Map::new();
    for sensor in &config.sensors {
        let c = node
            .inputs()
            .get(&sensor.topic)
            .cloned()
            .unwrap_or_default();
        let mut o =
            serde_json::json!({"used": c.used, "rejected": c.rejected, "skipped": c.skipped});
        if !c.skip_reasons.is_empty() {
            o["skip_reasons"] = serde_json::json!(c.skip_reasons);
        }
        inputs.insert(sensor.topic.clone(), o);
    }
    let (predictions, corrections) = node.step_counts();
    let mut summary = serde_json::json!({
        "final": {
            "t": reckon_core::time::ns_to_s(last.stamp_ns),
            "x": s[0], "y": s[1], "z": s[2],
            "roll": s[3], "pitch": s[4], "yaw": s[5],
            "vx": s[6], "vy": s[7], "vz": s[8],
        },
        "inputs": inputs,
        "filter": kind.name(),
        "estimates": res.estimates,
        "records": res.records,
        "predictions": predictions,
        "corrections": corrections,
        "late_measurements": node.late_measurements(),
        "covariance_repairs": node.filter().repairs(),
        "warnings": warnings.iter().chain(node.warnings()).collect::<Vec<_>>(),
    });
    let gnss = feed.json();
    if gnss.as_object().is_some_and(|o| !o.is_empty()) {
        summary["gnss"] = gnss;
    }
    if config.reset_on_time_jump {
        summary["resets"] = serde_json::json!(node.resets());
    }
    if config.smooth_lagged_data {
        // how often a lagged measurement sent the filter back to a saved state
        summary["reverts"] = serde_json::json!(node.reverts());
    }
    summary
}

/// The text summary of a run on stderr: the final pose and each input's counts.
fn print_result(kind: FilterKind, input: &Path, res: &FuseResult, last: &Estimate) {
    let s = &last.state;
    eprintln!(
        "{} over {}: {} estimates; final t = {:.3} s: x = {:.4}, y = {:.4}, z = {:.4} m, yaw = {:.4} rad",
        kind.name(),
        input.display(),
        res.estimates,
        reckon_core::time::ns_to_s(last.stamp_ns),
        s[0],
        s[1],
        s[2],
        s[5]
    );
    for (t, c) in res.node.inputs() {
        eprintln!(
            "  {t}: used {}, rejected {}, skipped {}",
            c.used, c.rejected, c.skipped
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let node = Node::new(config, FilterKind::Ekf, &[]).unwrap();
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
            node,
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
