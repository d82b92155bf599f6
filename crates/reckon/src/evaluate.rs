//! The eval engine: both sides of `reckon eval` read (TUM, KITTI, increments CSV, a recording
//! topic or a NavSatFix track), checked, and scored by [`reckon_eval::evaluate()`] — what
//! `reckon eval` and the Python package's `eval` run. [`EvalSettings`] are the command's
//! choices other than its inputs and output; [`evaluate_inputs`] the whole evaluation.

use anyhow::{Context, anyhow, bail};
use clap::ValueEnum;
use nalgebra::{Isometry3, Matrix6, Translation3};
use reckon_core::geodesy::Datum;
use reckon_core::msg::{Message, Pose};
use reckon_core::rotation::normalize_quat;
use reckon_eval::{
    Alignment, AssociationOptions, DeltaUnit, DriftSample, DriftStart, EvalOptions, Metrics,
    NeesState, Parsed, Plane, PoseRelation, PositionYawCovariance, RpeOptions, Trajectory,
    evaluate, integrate_increments, parse_auto,
};
use std::path::Path;

/// Parses `--datum` "LAT,LON\[,ALT\]" (`None`: each NavSatFix side's first good fix).
pub use crate::gnss::parse_datum;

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
    /// The ground plane (normal z).
    Xy,
    /// Normal y.
    Xz,
    /// Normal x.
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

/// The choices of `reckon eval` other than its two inputs and `--json`: alignment, pose
/// relation, RPE, association, drift, KITTI segments, NEES, the topics and the datum.
#[derive(clap::Args, Debug, Clone)]
pub struct EvalSettings {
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
}

/// What one input held.
pub enum Input {
    /// Poses, and the frame they are in when the file says (a recording's header frame, or the
    /// local ENU frame of NavSatFix fixes).
    Poses(Trajectory, Option<Frame>),
    /// An increments CSV (integrated from the truth's first pose).
    Increments(reckon_eval::Increments),
}

/// The frame one side's poses are expressed in.
#[derive(Debug, Clone, PartialEq)]
pub enum Frame {
    /// A header frame id.
    Named(String),
    /// Fixes converted to local ENU (description of the datum).
    LocalEnu(String),
}

impl Frame {
    /// The frame for a message (`frame 'odom'`, or the datum of local ENU).
    pub fn describe(&self) -> String {
        match self {
            Frame::Named(n) => format!("frame '{n}'"),
            Frame::LocalEnu(d) => d.clone(),
        }
    }

    /// Whether two frames are known to differ (a fix track differs from any named frame).
    pub fn differs(&self, other: &Frame) -> bool {
        match (self, other) {
            (Frame::Named(a), Frame::Named(b)) => {
                reckon_filter::frames::frame_key(a) != reckon_filter::frames::frame_key(b)
            }
            (Frame::LocalEnu(a), Frame::LocalEnu(b)) => a != b,
            _ => true,
        }
    }
}

/// Reads one side (`role`: "estimate" or "truth", for the messages). Recordings are recognised by reckon-io (folders, MCAP / ROS 1 bag / ROS 2
/// .db3 magic); everything else is text for reckon-eval's parsers, except a `.csv` that is not
/// an increments or pose table, which reckon-io reads as a CSV recording.
pub fn load(path: &Path, topic: &str, role: &str, datum: &Datum) -> anyhow::Result<Input> {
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

/// A pose as an isometry; `None` for an orientation that is not a quaternion.
pub fn pose_of(p: &Pose) -> Option<Isometry3<f64>> {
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
    Ok((trajectory_from_rows(rows), frame))
}

/// The trajectory of poses (stamp ns, pose, pose covariance where the message type has one) as
/// a recording topic gives them: sorted by stamp, with a covariance when every row has a
/// non-zero one (reduced to position and yaw).
pub fn trajectory_from_rows(
    mut rows: Vec<(i64, Isometry3<f64>, Option<Matrix6<f64>>)>,
) -> Trajectory {
    rows.sort_by_key(|r| r.0);
    let has_cov = rows
        .iter()
        .all(|r| r.2.is_some_and(|c| c.iter().any(|v| *v != 0.0)));
    Trajectory {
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
    }
}

impl EvalSettings {
    /// The validated options (the errors name the flag and the value).
    pub fn options(&self) -> anyhow::Result<EvalOptions> {
        let args = self;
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
}

/// Evaluates `est` against `truth` (`est_name`, `truth_name`: how the messages name them, the
/// files' paths for the CLI) as `reckon eval` does: the truth must be poses with one pose per
/// stamp, an increments estimate is integrated from the truth's first pose, and a warning goes
/// to stderr when the two sides are known to be in different frames.
pub fn evaluate_inputs(
    est: Input,
    est_name: &str,
    truth: Input,
    truth_name: &str,
    settings: &EvalSettings,
) -> anyhow::Result<Evaluated> {
    let opts = settings.options()?;
    let (truth, truth_frame) = match truth {
        Input::Poses(t, f) => (t, f),
        Input::Increments(_) => bail!(
            "{truth_name}: an increments CSV cannot be the ground truth (it has no absolute poses)"
        ),
    };
    truth
        .check_one_pose_per_stamp()
        .map_err(|e| anyhow!("{truth_name}: {e}"))?;
    let (est, est_frame) = match est {
        Input::Poses(t, f) => {
            t.check_one_pose_per_stamp()
                .map_err(|e| anyhow!("{est_name}: {e}"))?;
            (t, f)
        }
        // Dead reckoning starts at the truth's first pose.
        Input::Increments(incs) => {
            if let Some(first) = incs.repeated_lines.first() {
                eprintln!(
                    "reckon eval: warning: {est_name}: {} rows repeat the row before them exactly and \
                     were integrated once (first at line {first})",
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
    let metrics =
        evaluate(&est, &truth, &opts).map_err(|e| anyhow!("{est_name} vs {truth_name}: {e}"))?;
    if let Some(why) = &frames_differ {
        let ape = if matches!(settings.align, AlignArg::None) {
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
    Ok(Evaluated {
        metrics,
        est_poses: est.len(),
        truth_poses: truth.len(),
    })
}

/// What [`evaluate_inputs`] gives: the metrics (the `eval --json` object) and the pose counts of
/// both sides (an increments estimate counted once integrated).
#[derive(Debug, Clone)]
pub struct Evaluated {
    /// The `eval --json` object.
    pub metrics: Metrics,
    /// Poses of the estimate.
    pub est_poses: usize,
    /// Poses of the truth.
    pub truth_poses: usize,
}

/// Reads both files and evaluates them ([`load`], [`evaluate_inputs`]).
pub fn evaluate_files(
    est: &Path,
    truth: &Path,
    settings: &EvalSettings,
) -> anyhow::Result<Evaluated> {
    let datum = crate::gnss::parse_datum(settings.datum.as_deref())?;
    let truth_in = load(truth, &settings.truth_topic, "truth", &datum)?;
    let est_in = load(est, &settings.topic, "estimate", &datum)?;
    evaluate_inputs(
        est_in,
        &est.display().to_string(),
        truth_in,
        &truth.display().to_string(),
        settings,
    )
}
