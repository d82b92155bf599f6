//! `reckon eval`: metrics of an estimate against ground truth (DESIGN §3).
//!
//! Reads both sides (TUM, KITTI, increments CSV, or a recording topic), hands them to
//! [`reckon_eval::evaluate()`] and prints a summary (stdout) or the `--json` object (stdout,
//! nothing else). All math lives in `reckon-eval`; this module only reads files and formats.

use anyhow::{Context, anyhow, bail};
use clap::ValueEnum;
use nalgebra::{Isometry3, Matrix6, Translation3};
use reckon_core::geodesy::Datum;
use reckon_core::msg::{Message, Pose};
use reckon_core::rotation::normalize_quat;
use reckon_eval::evaluate::{AlignmentResult, RpeResult};
use reckon_eval::kitti::SegmentError;
use reckon_eval::{
    Alignment, AssociationOptions, DeltaUnit, DriftSample, DriftStart, EvalOptions, Metrics,
    NeesState, Parsed, Plane, PoseRelation, PositionYawCovariance, RpeOptions, Trajectory,
    evaluate, integrate_increments, parse_auto,
};
use std::path::{Path, PathBuf};

/// Alignment before APE/RPE.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum AlignArg {
    /// No alignment (evo default).
    None,
    /// Planar: yaw and x/y translation (ground vehicles).
    Se2,
    /// Rotation and translation (evo -a).
    Se3,
    /// Rotation, translation and scale (evo -as).
    Sim3,
}

/// How a pose error is scored.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum RelationArg {
    /// Translation error (m).
    #[value(name = "trans", alias = "trans_part")]
    Trans,
    /// Rotation angle (degrees).
    #[value(name = "angle_deg")]
    AngleDeg,
    /// Rotation angle (radians).
    #[value(name = "angle_rad")]
    AngleRad,
    /// ‖E − I₄‖ (unitless).
    Full,
}

/// RPE delta unit.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum UnitArg {
    /// Frames (associated poses).
    F,
    /// Metres of estimate path.
    M,
    /// Degrees of estimate rotation.
    D,
    /// Radians of estimate rotation.
    R,
}

/// Plane of `--project-to-plane`.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum PlaneArg {
    Xy,
    Xz,
    Yz,
}

/// Which pose pair a drift time uses.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SampleArg {
    /// First pair at or after the time.
    AtOrAfter,
    /// Nearest pair.
    Nearest,
    /// Linear interpolation between the two bracketing pairs.
    Interpolated,
}

/// State entering NEES.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum NeesArg {
    /// x, y (2 dof).
    Xy,
    /// x, y, yaw (3 dof).
    XyYaw,
    /// x, y, z (3 dof).
    Xyz,
}

/// Metrics of an estimate against ground truth: evo-identical APE/RPE, drift after the start
/// of dead reckoning, final error, KITTI segment errors, ANEES.
///
/// Each side is a TUM file (`t x y z qx qy qz qw`), a KITTI file (12 numbers a line, matched by
/// index), or a recording (MCAP, ROS 1 bag, ROS 2 .db3 or bag folder, CSV recording; a topic of
/// nav_msgs/Odometry, PoseStamped or PoseWithCovarianceStamped, by header stamp). The estimate may also be an increments CSV
/// (`t,delta_distance_m,delta_heading_rad`), integrated from the truth's first pose. The format
/// is detected from the content.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Estimated trajectory (TUM, KITTI, increments CSV or recording).
    pub estimate: PathBuf,
    /// Ground truth (TUM, KITTI or recording).
    #[arg(long)]
    pub truth: PathBuf,
    /// Alignment of the estimate onto the truth before APE and RPE.
    #[arg(long, value_enum, default_value = "none")]
    pub align: AlignArg,
    /// Project both trajectories onto this plane after the alignment, before APE and RPE (as
    /// evo's --project_to_plane): the coordinate along the plane's normal becomes 0 and each
    /// rotation the turn about that normal (xy: yaw).
    #[arg(long, value_enum)]
    pub project_to_plane: Option<PlaneArg>,
    /// Pose relation scored by APE and RPE.
    #[arg(long, value_enum, default_value = "trans")]
    pub relation: RelationArg,
    /// RPE delta, in --rpe-unit.
    #[arg(long, default_value_t = 1.0)]
    pub rpe_delta: f64,
    /// RPE delta unit: f frames, m metres, d degrees, r radians.
    #[arg(long, value_enum, default_value = "f")]
    pub rpe_unit: UnitArg,
    /// RPE over all pairs at the delta, not only consecutive ones.
    #[arg(long)]
    pub all_pairs: bool,
    /// Largest stamp difference (s) for associating poses.
    #[arg(long, default_value_t = 0.01)]
    pub max_diff: f64,
    /// Time offset (s) added to the estimate's stamps.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub offset: f64,
    /// Drift times (s after the dead-reckoning start), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "5,30,60")]
    pub drift_times: Vec<f64>,
    /// Start of dead reckoning (s after the first matched pose), e.g. a GNSS outage start.
    #[arg(long, default_value_t = 0.0)]
    pub dr_start: f64,
    /// Which pose a drift time uses.
    #[arg(long, value_enum, default_value = "at-or-after")]
    pub drift_sample: SampleArg,
    /// KITTI segment lengths (m of truth path), comma-separated; none by default.
    #[arg(long, value_delimiter = ',')]
    pub segments: Vec<f64>,
    /// Every n-th pose starts KITTI segments.
    #[arg(long, default_value_t = 10)]
    pub segment_step: usize,
    /// State entering NEES (from the estimate's pose covariance).
    #[arg(long, value_enum, default_value = "xy")]
    pub nees: NeesArg,
    /// Estimate topic when ESTIMATE is a recording.
    #[arg(long, default_value = reckon_core::msg::topics::FILTERED)]
    pub topic: String,
    /// Truth topic when TRUTH is a recording.
    #[arg(long, default_value = reckon_core::msg::topics::TRUTH)]
    pub truth_topic: String,
    /// Datum "LAT,LON\[,ALT\]" (degrees, metres) of the local ENU frame a NavSatFix side is
    /// converted into; default: its first good fix.
    #[arg(long)]
    pub datum: Option<String>,
    /// Print one JSON object on stdout (DESIGN §3 keys) and nothing else.
    #[arg(long)]
    pub json: bool,
}

/// What one input file held.
enum Input {
    /// Poses, and the frame they are in when the file says (a recording's header frame, or the
    /// local ENU frame of NavSatFix fixes).
    Poses(Trajectory, Option<Frame>),
    Increments(reckon_eval::Increments),
}

/// The frame one side's poses are expressed in.
#[derive(Debug, Clone, PartialEq)]
enum Frame {
    Named(String),
    /// Fixes converted to local ENU (description of the datum).
    LocalEnu(String),
}

impl Frame {
    fn describe(&self) -> String {
        match self {
            Frame::Named(n) => format!("frame '{n}'"),
            Frame::LocalEnu(d) => d.clone(),
        }
    }

    /// Whether two frames are known to differ (a fix track differs from any named frame).
    fn differs(&self, other: &Frame) -> bool {
        match (self, other) {
            (Frame::Named(a), Frame::Named(b)) => {
                reckon_filter::frames::frame_key(a) != reckon_filter::frames::frame_key(b)
            }
            (Frame::LocalEnu(a), Frame::LocalEnu(b)) => a != b,
            _ => true,
        }
    }
}

/// Reads one side. Recordings are recognised by reckon-io (folders, MCAP / ROS 1 bag / ROS 2
/// .db3 magic); everything else is text for reckon-eval's parsers, except a `.csv` that is not
/// an increments or pose table, which reckon-io reads as a CSV recording.
fn load(path: &Path, topic: &str, role: &str, datum: &Datum) -> anyhow::Result<Input> {
    use reckon_io::Format;
    let io_format = if path.exists() {
        reckon_io::recording::detect_format(path).ok()
    } else {
        None
    };
    if matches!(
        io_format,
        Some(Format::Mcap | Format::Ros1Bag | Format::Ros2Db3 | Format::Ros2Folder)
    ) || (io_format == Some(Format::Csv) && path.is_dir())
    {
        if let Some(track) = crate::gnss::read_fix_track(path, topic, datum.clone())? {
            let frame = Frame::LocalEnu(track.frame_name());
            return Ok(Input::Poses(track.trajectory, Some(frame)));
        }
        let (t, frame) = read_recording_topic(path, topic)?;
        return Ok(Input::Poses(t, frame));
    }
    let text =
        reckon_io::text_in::read_text(path, "trajectory", reckon_io::text_in::MAX_TRAJECTORY_BYTES)
            .with_context(|| format!("cannot read {role} file {}", path.display()))?;
    match parse_auto(&text) {
        Ok(Parsed::Trajectory(t)) => Ok(Input::Poses(t, None)),
        Ok(Parsed::Increments(i)) => Ok(Input::Increments(i)),
        Err(reckon_eval::EvalError::Format(_)) if io_format == Some(Format::Csv) => {
            let (t, frame) = read_recording_topic(path, topic)?;
            Ok(Input::Poses(t, frame))
        }
        Err(e) => Err(anyhow!("{}: {e}", path.display())),
    }
}

fn pose_of(p: &Pose) -> Option<Isometry3<f64>> {
    let q = normalize_quat(&p.orientation)?;
    Some(Isometry3::from_parts(Translation3::from(p.position), q))
}

/// Poses (and covariance, where the type has one) of one topic of a recording, by header stamp,
/// and the header frame of its first message.
fn read_recording_topic(path: &Path, topic: &str) -> anyhow::Result<(Trajectory, Option<Frame>)> {
    let recording = reckon_io::open_recording(path)?;
    recording.require_topics(&[topic])?;
    let records = recording.with_topic_map(reckon_io::TopicMap::only([topic]));
    let mut rows: Vec<(i64, Isometry3<f64>, Option<Matrix6<f64>>)> = Vec::new();
    let mut frame = None;
    for (index, rec) in records.enumerate() {
        let rec = rec?;
        if rec.topic != topic {
            continue;
        }
        let (stamp, pose, cov) = match &rec.msg {
            Message::Odometry(m) => (m.header.stamp_ns, &m.pose.pose, Some(m.pose.covariance)),
            Message::PoseWithCovarianceStamped(m) => {
                (m.header.stamp_ns, &m.pose.pose, Some(m.pose.covariance))
            }
            Message::PoseStamped(m) => (m.header.stamp_ns, &m.pose, None),
            other => bail!(
                "{}: topic {topic} carries {}, not a pose (nav_msgs/Odometry, PoseStamped, \
                 PoseWithCovarianceStamped or sensor_msgs/NavSatFix)",
                path.display(),
                other.ros2_type()
            ),
        };
        let iso = pose_of(pose).ok_or_else(|| {
            anyhow!(
                "{}: topic {topic}, message {index}: orientation {:?} is not a valid quaternion",
                path.display(),
                pose.orientation.coords.as_slice()
            )
        })?;
        if frame.is_none() {
            frame = rec
                .msg
                .frame_id()
                .filter(|f| !f.is_empty())
                .map(|f| Frame::Named(f.to_string()));
        }
        rows.push((stamp, iso, cov));
    }
    if rows.is_empty() {
        bail!("{}: no messages on topic {topic}", path.display());
    }
    rows.sort_by_key(|r| r.0);
    let has_cov = rows
        .iter()
        .all(|r| r.2.is_some_and(|c| c.iter().any(|v| *v != 0.0)));
    let t = Trajectory {
        stamps: rows
            .iter()
            .map(|r| reckon_core::time::ns_to_s(r.0))
            .collect(),
        poses: rows.iter().map(|r| r.1).collect(),
        pose_covariance: has_cov.then(|| {
            rows.iter()
                .map(|r| PositionYawCovariance::from_pose6(&r.2.unwrap_or_else(Matrix6::zeros)))
                .collect()
        }),
    };
    Ok((t, frame))
}

fn options(args: &Args) -> anyhow::Result<EvalOptions> {
    use reckon_core::limits::{self, MAX_DISTANCE_M, MAX_SPAN_S};
    limits::span_s("--max-diff", args.max_diff)?;
    limits::in_range("--offset", args.offset, -MAX_SPAN_S, MAX_SPAN_S)?;
    crate::limits::drift_times("--drift-times", &args.drift_times)?;
    limits::in_range("--dr-start", args.dr_start, -MAX_SPAN_S, MAX_SPAN_S)?;
    // a step of frames, metres or degrees/radians of rotation along the path: positive, at
    // most the shared distance limit in any of those units
    limits::in_range("--rpe-delta", args.rpe_delta, 0.0, MAX_DISTANCE_M)?;
    if args.rpe_delta <= 0.0 {
        bail!("--rpe-delta {}: must be positive", args.rpe_delta);
    }
    if matches!(args.rpe_unit, UnitArg::F) && args.rpe_delta.fract() != 0.0 {
        bail!(
            "--rpe-delta {}: must be a whole number of frames with --rpe-unit f",
            args.rpe_delta
        );
    }
    limits::list_len("--segments", args.segments.len())?;
    for l in &args.segments {
        limits::distance_m("--segments", *l)?;
        if *l <= 0.0 {
            bail!("--segments: {l} is not a positive length in metres");
        }
    }
    if args.segment_step == 0 {
        bail!("--segment-step 0: must be at least 1");
    }
    Ok(EvalOptions {
        association: AssociationOptions {
            max_diff_s: args.max_diff,
            offset_s: args.offset,
        },
        align: match args.align {
            AlignArg::None => Alignment::None,
            AlignArg::Se2 => Alignment::Se2,
            AlignArg::Se3 => Alignment::Se3,
            AlignArg::Sim3 => Alignment::Sim3,
        },
        relation: match args.relation {
            RelationArg::Trans => PoseRelation::Trans,
            RelationArg::AngleDeg => PoseRelation::AngleDeg,
            RelationArg::AngleRad => PoseRelation::AngleRad,
            RelationArg::Full => PoseRelation::Full,
        },
        rpe: RpeOptions {
            delta: args.rpe_delta,
            unit: match args.rpe_unit {
                UnitArg::F => DeltaUnit::Frames,
                UnitArg::M => DeltaUnit::Meters,
                UnitArg::D => DeltaUnit::Degrees,
                UnitArg::R => DeltaUnit::Radians,
            },
            all_pairs: args.all_pairs,
            ..RpeOptions::default()
        },
        drift_times_s: args.drift_times.clone(),
        dr_start: DriftStart::Elapsed(args.dr_start),
        drift_sample: match args.drift_sample {
            SampleArg::AtOrAfter => DriftSample::AtOrAfter,
            SampleArg::Nearest => DriftSample::Nearest,
            SampleArg::Interpolated => DriftSample::Interpolated,
        },
        segment_lengths_m: args.segments.clone(),
        segment_step: args.segment_step,
        nees_state: match args.nees {
            NeesArg::Xy => NeesState::Xy,
            NeesArg::XyYaw => NeesState::XyYaw,
            NeesArg::Xyz => NeesState::Xyz,
        },
        project_to_plane: args.project_to_plane.map(|p| match p {
            PlaneArg::Xy => Plane::Xy,
            PlaneArg::Xz => Plane::Xz,
            PlaneArg::Yz => Plane::Yz,
        }),
    })
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let opts = options(&args)?;
    let datum = crate::gnss::parse_datum(args.datum.as_deref())?;
    let (truth, truth_frame) = match load(&args.truth, &args.truth_topic, "truth", &datum)? {
        Input::Poses(t, f) => (t, f),
        Input::Increments(_) => bail!(
            "{}: an increments CSV cannot be the ground truth (it has no absolute poses)",
            args.truth.display()
        ),
    };
    truth
        .check_one_pose_per_stamp()
        .map_err(|e| anyhow!("{}: {e}", args.truth.display()))?;
    let (est, est_frame) = match load(&args.estimate, &args.topic, "estimate", &datum)? {
        Input::Poses(t, f) => {
            t.check_one_pose_per_stamp()
                .map_err(|e| anyhow!("{}: {e}", args.estimate.display()))?;
            (t, f)
        }
        // Dead reckoning starts at the truth's first pose.
        Input::Increments(incs) => {
            if let Some(first) = incs.repeated_lines.first() {
                eprintln!(
                    "reckon eval: warning: {}: {} rows repeat the row before them exactly and \
                     were integrated once (first at line {first})",
                    args.estimate.display(),
                    incs.repeated_lines.len()
                );
            }
            (
                integrate_increments(truth.stamps[0], &truth.poses[0], &incs.steps),
                None,
            )
        }
    };
    let frames_differ = match (&est_frame, &truth_frame) {
        (Some(e), Some(t)) if e.differs(t) => Some(format!(
            "the estimate is in {} and the truth in {}",
            e.describe(),
            t.describe()
        )),
        _ => None,
    };
    let metrics = evaluate(&est, &truth, &opts).map_err(|e| {
        anyhow!(
            "{} vs {}: {e}",
            args.estimate.display(),
            args.truth.display()
        )
    })?;
    if let Some(why) = &frames_differ {
        let ape = if matches!(args.align, AlignArg::None) {
            "APE, RPE, "
        } else {
            ""
        };
        eprintln!(
            "reckon eval: warning: {why}: {ape}final error, drift and heading error are computed \
             unaligned between different frames and mean nothing here; use --align se2 and read \
             the APE"
        );
    }
    let text = if args.json {
        serde_json::to_string_pretty(&metrics)? + "\n"
    } else {
        summary(&args, &est, &truth, &metrics)
    };
    crate::stdout::print(&text)
}

/// A value with its unit (four decimals), or — when there is none.
fn fmt_opt(v: Option<f64>, unit: &str) -> String {
    v.map_or_else(|| "—".to_string(), |x| format!("{x:.4} {unit}"))
}

fn stats_line(label: &str, unit: &str, s: &reckon_eval::Stats) -> String {
    format!(
        "{label:<34} rmse {:.6}  mean {:.6}  median {:.6}  std {:.6}  min {:.6}  max {:.6} {unit}  (n = {})\n",
        s.rmse, s.mean, s.median, s.std, s.min, s.max, s.n
    )
}

/// The human-readable summary.
fn summary(args: &Args, est: &Trajectory, truth: &Trajectory, m: &Metrics) -> String {
    let mut o = overview(args, est, truth, m);
    let unit = match args.relation {
        RelationArg::Trans => "m",
        RelationArg::AngleDeg => "deg",
        RelationArg::AngleRad => "rad",
        RelationArg::Full => "",
    };
    let plane = m
        .ape
        .projected_to_plane
        .map_or_else(String::new, |p| format!(", {p} plane"));
    o.push_str(&stats_line(
        &format!("APE ({}, align {}{plane})", m.ape.relation, m.ape.align),
        unit,
        &m.ape.stats,
    ));
    if let Some(a) = &m.alignment {
        o.push_str(&alignment_line(m, a));
    }
    o.push_str(&rpe_line(m.rpe.as_ref(), unit));
    o.push_str(&stats_line(
        "heading error |Δψ|",
        "deg",
        &m.heading_error_deg,
    ));
    for s in &m.segments {
        o.push_str(&segment_line(s));
    }
    o.push_str(&anees_line(m));
    o
}

/// The summary's first lines: inputs, matched pairs, distance, final error and drift.
fn overview(args: &Args, est: &Trajectory, truth: &Trajectory, m: &Metrics) -> String {
    let mut o = String::new();
    o.push_str(&format!(
        "estimate {} ({} poses) vs truth {} ({} poses)\n",
        args.estimate.display(),
        est.len(),
        args.truth.display(),
        truth.len()
    ));
    o.push_str(&format!(
        "{:<34} {} (max diff {} s, offset {} s), span {:.3} s\n",
        "matched pairs", m.pairs, args.max_diff, args.offset, m.duration_s
    ));
    o.push_str(&format!(
        "{:<34} {:.4} m (truth), {:.4} m (estimate)\n",
        "distance over the matched span", m.distance_m, m.est_distance_m
    ));
    o.push_str(&format!(
        "{:<34} {:.4} m horizontal ({}), {:.4} m 3-D\n",
        "final error",
        m.final_error_m,
        m.final_error_pct.map_or_else(
            || "truth did not move".into(),
            |p| format!("{p:.4} % of distance")
        ),
        m.final_error_3d_m
    ));
    let drift: Vec<String> = m
        .drift_m
        .0
        .iter()
        .map(|(t, v)| format!("{t} s: {}", fmt_opt(*v, "m")))
        .collect();
    o.push_str(&format!(
        "{:<34} {}\n",
        format!("drift after {} s", m.dr_start_s),
        drift.join("   ")
    ));
    o
}

/// The line of the alignment `a` that APE and RPE used.
fn alignment_line(m: &Metrics, a: &AlignmentResult) -> String {
    let r = a.rotation;
    format!(
        "{:<34} {} onto the truth for APE and RPE: yaw {:.3}°, translation ({:.3}, {:.3}, {:.3}) m{}; final error, drift and heading error are unaligned\n",
        "alignment",
        m.ape.align,
        r[1][0].atan2(r[0][0]).to_degrees(),
        a.translation[0],
        a.translation[1],
        a.translation[2],
        if (a.scale - 1.0).abs() > 0.0 {
            format!(", scale {:.6}", a.scale)
        } else {
            String::new()
        }
    )
}

/// The RPE line (`unit`: the pose relation's), or a dash without pose pairs.
fn rpe_line(rpe: Option<&RpeResult>, unit: &str) -> String {
    match rpe {
        Some(r) => stats_line(
            &format!(
                "RPE ({}, delta {} {}{})",
                r.relation,
                r.delta,
                r.unit,
                if r.all_pairs { ", all pairs" } else { "" }
            ),
            unit,
            &r.stats,
        ),
        None => format!("{:<34} — (no pose pairs at this delta)\n", "RPE"),
    }
}

/// The line of the segments of one length (KITTI errors).
fn segment_line(s: &SegmentError) -> String {
    format!(
        "{:<34} {} segments: t_err {}  r_err {}\n",
        format!("segments of {} m", s.length_m),
        s.n,
        fmt_opt(s.t_err_pct, "%"),
        fmt_opt(s.r_err_deg_per_m, "deg/m")
    )
}

/// The ANEES line with its 95 % band, or a dash without a pose covariance.
fn anees_line(m: &Metrics) -> String {
    let (lo, hi) = reckon_eval::average_nees_bounds(0.95, m.anees_dof, m.pairs.max(1));
    match m.anees {
        Some(a) => format!(
            "{:<34} {a:.3} ({} dof; 95 % band of a mean of {} independent values: [{lo:.3}, {hi:.3}])\n",
            format!("ANEES ({})", m.anees_state),
            m.anees_dof,
            m.pairs
        ),
        None => format!("{:<34} — (the estimate has no pose covariance)\n", "ANEES"),
    }
}
