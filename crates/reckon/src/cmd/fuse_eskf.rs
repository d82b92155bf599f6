//! `reckon fuse --filter eskf`, and the ground-truth metrics `fuse --json` adds when the
//! recording carries truth (both rl filters and the ESKF use [`TruthCollector`]).

use super::fuse::{Args, Output, recording_has_topic, topic_map};
use crate::gnss_feed::Outages;
use crate::spill::TempFilesOrMemory;
use anyhow::{Context, anyhow, bail};
use nalgebra::{Isometry3, Translation3};
use reckon_core::msg::{Message, Record};
use reckon_core::rotation::{normalize_quat, quat_from_rpy};
use reckon_eval::{EvalError, EvalOptions, PositionYawCovariance, StreamedEvaluation};
use reckon_filter::eskf::{EskfConfig, EskfNode, EskfSummary, WheelSource};
use reckon_filter::{Estimate, FilterConfig};
use std::path::Path;

/// Collects estimates and ground truth during a replay — only when the metrics are shown
/// (`--json`) and the recording has the truth topic, so any other replay passes over the truth
/// records undecoded. Both go to temporary files as they come and are evaluated at the end
/// ([`StreamedEvaluation`]), so the metrics of a recording of any length take constant memory.
pub struct TruthCollector {
    input: std::path::PathBuf,
    topic: String,
    eval: Option<StreamedEvaluation>,
    stores: TempFilesOrMemory,
    /// The first failure to store a row (reported by [`TruthCollector::metrics`]).
    failed: Option<EvalError>,
}

impl TruthCollector {
    pub fn new(input: &Path, topic: &str, shown: bool) -> anyhow::Result<Self> {
        let mut stores = TempFilesOrMemory::new();
        let eval = if shown && recording_has_topic(input, topic)? {
            Some(StreamedEvaluation::new(&mut stores, true)?)
        } else {
            None
        };
        Ok(TruthCollector {
            input: input.to_path_buf(),
            topic: topic.to_string(),
            eval,
            stores,
            failed: None,
        })
    }

    /// The truth topic while collecting: the replay must read it.
    pub fn topic(&self) -> Option<&str> {
        self.eval.is_some().then_some(self.topic.as_str())
    }

    fn keep(&mut self, r: Result<(), EvalError>) {
        if let Err(e) = r
            && self.failed.is_none()
        {
            self.failed = Some(e);
        }
    }

    pub fn add_record(&mut self, rec: &Record) {
        let Some(eval) = self.eval.as_mut() else {
            return;
        };
        if rec.topic != self.topic {
            return;
        }
        if let Message::Odometry(o) = &rec.msg
            && let Some(q) = normalize_quat(&o.pose.pose.orientation)
        {
            let pose = Isometry3::from_parts(Translation3::from(o.pose.pose.position), q);
            let r = eval.push_truth(reckon_core::time::ns_to_s(o.header.stamp_ns), &pose);
            self.keep(r);
        }
    }

    pub fn add_estimate(&mut self, e: &Estimate) {
        let Some(eval) = self.eval.as_mut() else {
            return;
        };
        let s = &e.state;
        let pose = Isometry3::from_parts(
            Translation3::new(s[0], s[1], s[2]),
            quat_from_rpy(s[3], s[4], s[5]),
        );
        let cov = PositionYawCovariance::from_fn6(|i, j| e.covariance[(i, j)]);
        let r = eval.push_estimate(reckon_core::time::ns_to_s(e.stamp_ns), &pose, Some(&cov));
        self.keep(r);
    }

    /// `eval --json`-style metrics (evo defaults, drift at 5/30/60 s), or `None` without truth.
    pub fn metrics(mut self) -> anyhow::Result<Option<serde_json::Value>> {
        let Some(eval) = self.eval else {
            return Ok(None);
        };
        let whose = format!("{}: truth topic {}", self.input.display(), self.topic);
        if let Some(e) = self.failed {
            return Err(anyhow!("metrics against {whose}: {e}"));
        }
        if eval.truths() == 0 || eval.estimates() == 0 {
            return Ok(None);
        }
        let m = eval
            .finish(&mut self.stores, &EvalOptions::default())
            .with_context(|| format!("metrics against {whose}"))?;
        Ok(Some(serde_json::to_value(m)?))
    }
}

pub(crate) fn eskf_config(args: &Args) -> anyhow::Result<EskfConfig> {
    match (&args.setup.config, &args.setup.sensors) {
        (Some(path), _) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read config {}", path.display()))?;
            EskfConfig::from_toml_str(&text).map_err(|e| anyhow!("config {}: {e}", path.display()))
        }
        (None, Some(set)) => {
            let mut cfg = EskfConfig::for_set(*set, args.setup.imu_profile);
            if cfg.sensors.wheel != WheelSource::Off {
                cfg.sensors.wheel = match args.setup.wheels {
                    WheelSource::Off => bail!("--wheels off: the set {set} has wheels"),
                    w => w,
                };
            }
            Ok(cfg)
        }
        (None, None) => bail!("give --config FILE or --sensors SET"),
    }
}

/// The input topics the configuration reads (what `check_topics` looks for).
fn input_topics(cfg: &EskfConfig) -> Vec<String> {
    let sensors = &cfg.sensors;
    let mut topics = Vec::new();
    match sensors.wheel {
        WheelSource::Odometry => topics.push(cfg.topics.wheel_odom.clone()),
        WheelSource::JointStates => topics.push(cfg.topics.joint_states.clone()),
        WheelSource::Off => {}
    }
    if sensors.gyro || sensors.accel || sensors.orientation {
        topics.push(cfg.topics.imu.clone());
    }
    if sensors.gnss {
        topics.push(cfg.topics.gnss.clone());
    }
    topics
}

/// Runs the ESKF over a recording (streaming, in log-time order).
pub fn run(args: &Args, mut outputs: crate::outputs::Outputs) -> anyhow::Result<()> {
    let (mut node, mut outages, gnss_topic) = node_of(args)?;
    let mut out = match &args.output {
        Some(p) => Some(Output::create(p)?),
        None => None,
    };
    let mut truth = TruthCollector::new(&args.input, &args.truth_topic, args.json)?;
    // a TUM file holds poses only, and without metrics nothing else reads a covariance
    let poses_only = out.as_ref().is_none_or(Output::poses_only);
    if poses_only && truth.topic().is_none() {
        node.skip_covariance();
    }
    let replayed = replay(
        args,
        &mut node,
        &mut outages,
        &gnss_topic,
        &mut truth,
        out.as_mut(),
    )?;
    if let Some(o) = out {
        outputs.keep(o.finish()?);
    }
    let summary = node.summary();
    let Some(last) = replayed.last else {
        bail!(
            "{}: the ESKF never produced an estimate (inputs: {})",
            args.input.display(),
            serde_json::to_string(&summary.inputs)?
        );
    };
    let mut json = result_json(&last, &summary, replayed.estimates, replayed.records);
    if let Some(m) = truth.metrics()? {
        json["metrics"] = m;
    }
    outputs.commit()?;
    if args.json {
        crate::stdout::println(&serde_json::to_string(&json)?)?;
    } else {
        print_result(args, &last, &summary, replayed.estimates)?;
    }
    Ok(())
}

/// The ESKF node (`--gnss-topic`, `--tf` applied; topics checked), the outages, the GNSS topic.
fn node_of(args: &Args) -> anyhow::Result<(EskfNode, Outages, String)> {
    let mut cfg = eskf_config(args)?;
    if let Some(t) = &args.gnss_topic {
        cfg.topics.gnss = t.clone();
    }
    let outages = Outages::parse(&args.gnss_outage)?;
    cfg.validate().map_err(|e| anyhow!("{e}"))?;
    let gnss_topic = cfg.topics.gnss.clone();
    super::fuse::check_topics(
        &args.input,
        &topic_map(&args.setup.remap)?,
        &input_topics(&cfg),
    )?;
    let mut node = EskfNode::new(cfg);
    // --tf: full transforms (mount rotation and lever arm), resolved along the frame graph
    // together with the config's transforms and the recording's /tf_static.
    for s in &args.setup.tf {
        let t = super::fuse::parse_tf(s)?;
        node.add_transform(&t)
            .map_err(|e| anyhow!("--tf \"{s}\": {e}"))?;
    }
    Ok((node, outages, gnss_topic))
}

/// A replay's counts and its last estimate.
struct Replayed {
    records: u64,
    estimates: u64,
    last: Option<Estimate>,
}

/// Replays the recording through `node` (GNSS outages withheld); each estimate to `truth`, `out`.
fn replay(
    args: &Args,
    node: &mut EskfNode,
    outages: &mut Outages,
    gnss_topic: &str,
    truth: &mut TruthCollector,
    mut out: Option<&mut Output>,
) -> anyhow::Result<Replayed> {
    let frames = FilterConfig::default();
    let mut last = None;
    let (mut records, mut estimates) = (0u64, 0u64);
    let by_node = node.topic_filter();
    let truth_topic = truth.topic().map(str::to_string);
    let wanted = move |t: &str| by_node(t) || Some(t) == truth_topic.as_deref();
    let map = topic_map(&args.setup.remap)?;
    let input = super::fuse::ReplayInput::of(args, &map);
    let passed = super::fuse::for_each_wanted_record(&input, wanted, &mut |t, rec| {
        let Some(rec) = rec else {
            // a message not read: only the outage clock moves
            outages.observe(t);
            return Ok(());
        };
        records += 1;
        truth.add_record(rec);
        if outages.withhold(rec, gnss_topic) {
            return Ok(());
        }
        if let Some(e) = node.process(rec) {
            let rl = e.to_rl_estimate();
            estimates += 1;
            truth.add_estimate(&rl);
            if let Some(o) = out.as_mut() {
                o.write(&rl, &frames)?;
            }
            last = Some(rl);
        }
        Ok(())
    })?;
    records += passed;
    Ok(Replayed {
        records,
        estimates,
        last,
    })
}

/// The `fuse --json` object without the metrics: final state, node summary and counts.
fn result_json(
    last: &Estimate,
    summary: &EskfSummary,
    estimates: u64,
    records: u64,
) -> serde_json::Value {
    let s = &last.state;
    serde_json::json!({
        "final": {
            "t": reckon_core::time::ns_to_s(last.stamp_ns),
            "x": s[0], "y": s[1], "z": s[2],
            "roll": s[3], "pitch": s[4], "yaw": s[5],
            "vx": s[6], "vy": s[7], "vz": s[8],
        },
        "inputs": summary.inputs,
        "filter": "eskf",
        "estimates": estimates,
        "records": records,
        "calibration": summary.calibration,
        "calibration_sigma": summary.calibration_sigma,
        "slip": summary.slip,
        "nis": summary.nis,
        "disabled": summary.disabled,
        "rest": summary.rest,
        "gnss": summary.gnss,
    })
}

/// The result on stderr: the final pose, the calibration, the slip events and what was off.
fn print_result(
    args: &Args,
    last: &Estimate,
    summary: &EskfSummary,
    estimates: u64,
) -> anyhow::Result<()> {
    let s = &last.state;
    eprintln!(
        "eskf over {}: {estimates} estimates; final t = {:.3} s: x = {:.4}, y = {:.4}, z = {:.4} m, yaw = {:.4} rad",
        args.input.display(),
        reckon_core::time::ns_to_s(last.stamp_ns),
        s[0],
        s[1],
        s[2],
        s[5]
    );
    eprintln!(
        "  calibration: {}",
        serde_json::to_string(&summary.calibration)?
    );
    eprintln!("  slip: {} events", summary.slip.events);
    for d in &summary.disabled {
        eprintln!("  off: {}: {}", d.feature, d.reason);
    }
    Ok(())
}
