//! The fuse engine: one filter over one recording, read once — what `reckon fuse` and the
//! Python package's `fuse` run.
//!
//! [`FuseOptions`] are the choices (the recording, the filter and its setup, GNSS, truth);
//! [`fuse`] resolves them into a [`reckon_filter::FilterSpec`] and a [`GnssFeed`], opens the
//! recording once ([`Source`]), replays it through the estimator ([`crate::replay`]) and
//! hands every published estimate to a sink, one per stamp: an estimate published at the
//! stamp of the one before replaces it (the later one has seen more measurements). The
//! result carries the estimator, the feed, the last estimate and the `fuse --json` summary.

use crate::gnss_feed::GnssFeed;
use crate::replay::{Replayed, Source, replay};
use crate::setup::FilterSetup;
use crate::truth::TruthCollector;
use anyhow::bail;
use reckon_core::msg::{Header, Odometry, Pose, PoseWithCovariance, Twist, TwistWithCovariance};
use reckon_filter::Estimator;
use reckon_filter::config::FilterConfig;
use reckon_filter::state::Estimate;
use std::path::PathBuf;

/// What to fuse and how: the flags of `reckon fuse` other than its outputs.
#[derive(clap::Args, Clone, Debug)]
pub struct FuseOptions {
    /// Recording: .mcap, ROS 1 .bag, ROS 2 .db3 or bag folder, CSV folder.
    pub input: PathBuf,
    /// The filter, its configuration, the transforms and the topic renames.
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
    /// Decode the recording on a second core while the filter runs: about a third less wall
    /// time, more CPU in all (each record moves between the cores' caches). Same output.
    #[arg(long)]
    pub read_ahead: bool,
}

/// What a fuse run leaves: the estimator and GNSS feed it ran (for their reports), what the
/// replay read, the last estimate and the `fuse --json` summary.
pub struct Fused {
    /// The estimator after the replay.
    pub estimator: Box<dyn Estimator>,
    /// The GNSS feed after the replay (outages, navsat).
    pub feed: GnssFeed,
    /// Records read and estimates published.
    pub replayed: Replayed,
    /// The last estimate.
    pub last: Estimate,
    /// The `fuse --json` object: final state, counts, the estimator's keys, warnings, GNSS and
    /// (when asked for and the recording has the truth topic) `metrics`.
    pub summary: serde_json::Value,
}

/// What [`fuse`] does besides publishing.
#[derive(Clone, Copy, Debug, Default)]
pub struct FuseNeeds {
    /// Evaluate the estimates against the recording's truth topic (`summary["metrics"]`).
    pub metrics: bool,
    /// The sink reads covariances (else the estimator may skip computing them).
    pub covariance: bool,
}

/// Runs `opts` and hands each estimate to `sink` with the output frames (world, child), one
/// per stamp, in time order. Warnings go to stderr as `reckon fuse: warning: …` as they
/// arise (the configuration's at once, the replay's per-topic skips at the end).
pub fn fuse(
    opts: &FuseOptions,
    needs: FuseNeeds,
    mut sink: impl FnMut(&Estimate, &(String, String)) -> anyhow::Result<()>,
) -> anyhow::Result<Fused> {
    if !opts.input.exists() {
        bail!("{}: no such file or folder", opts.input.display());
    }
    let tfs = crate::setup::parse_tfs(&opts.setup.tf)?;
    let map = crate::setup::topic_map(&opts.setup.remap)?;
    let source = Source::open(
        &opts.input,
        &map,
        reckon_io::read_ahead::ReadMode::ahead_if(opts.read_ahead),
    )?;
    let (mut spec, mut warnings) =
        crate::setup::resolve_filter(&opts.setup, opts.gnss_topic.as_deref(), &tfs)?;
    let (mut feed, feed_warnings) = crate::gnss_feed::build_feed(opts, &mut spec, &tfs, &source)?;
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
    source.check_topics(&topics)?;
    let truth = std::cell::RefCell::new(TruthCollector::new(
        &source,
        &opts.truth_topic,
        needs.metrics,
    )?);
    let truth_topic = truth.borrow().topic().map(str::to_string);
    if !needs.covariance && truth_topic.is_none() {
        est.skip_covariance();
    }
    let frames = est.output_frames();
    let mut pending: Option<Estimate> = None;
    let replayed = replay(
        source,
        est.as_mut(),
        &mut feed,
        &mut crate::setup::TfPrecedence::new("reckon fuse", &tfs),
        truth_topic.as_deref(),
        |e| {
            truth.borrow_mut().add_estimate(e);
            match pending.replace(e.clone()) {
                Some(p) if p.stamp_ns != e.stamp_ns => sink(&p, &frames),
                _ => Ok(()),
            }
        },
        |rec| truth.borrow_mut().add_record(rec),
    )?;
    if let Some(p) = pending {
        sink(&p, &frames)?;
    }
    warn_after_replay(est.as_ref(), &feed);
    let Some(last) = est.latest() else {
        bail!(
            "{}: the {} never produced an estimate: none of its inputs [{}] gave a usable message \
             (inputs: {})",
            opts.input.display(),
            est.name(),
            topics.join(", "),
            serde_json::to_string(&est.summary().get("inputs"))?
        );
    };
    let mut summary = summary_json(&replayed, &last, est.as_ref(), &warnings, &feed);
    if let Some(m) = truth.into_inner().metrics()? {
        summary["metrics"] = m;
    }
    Ok(Fused {
        estimator: est,
        feed,
        replayed,
        last,
        summary,
    })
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
    res: &Replayed,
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
