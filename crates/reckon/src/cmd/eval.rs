//! `reckon eval`: metrics of an estimate against ground truth (DESIGN §3).
//!
//! The flags and the printout; reading both sides and scoring them is the engine
//! [`crate::evaluate`] (all math lives in `reckon-eval`). Prints a summary (stdout) or the
//! `--json` object (stdout, nothing else).

use crate::evaluate::{EvalSettings, Evaluated, RelationArg};
use reckon_eval::Metrics;
use reckon_eval::evaluate::{AlignmentResult, RpeResult};
use reckon_eval::kitti::SegmentError;
use std::path::PathBuf;

/// Metrics of an estimate against ground truth: evo-identical APE/RPE, drift after the start
/// of dead reckoning, final error, KITTI segment errors, ANEES.
///
/// Each side is a TUM file (`t x y z qx qy qz qw`), a KITTI file (12 numbers a line, matched by
/// index), or a recording (MCAP, ROS 1 bag, ROS 2 .db3 or bag folder, CSV recording; a topic of
/// nav_msgs/Odometry, PoseStamped or PoseWithCovarianceStamped, by header stamp). The estimate may also be an increments CSV
/// (`t,delta_distance_m,delta_heading_rad`), integrated from the truth's first pose. The format
/// is detected from the content.
#[derive(clap::Args, Debug)]
pub(crate) struct Args {
    /// Estimated trajectory (TUM, KITTI, increments CSV or recording).
    pub(crate) estimate: PathBuf,
    /// Ground truth (TUM, KITTI or recording).
    #[arg(long)]
    pub(crate) truth: PathBuf,
    #[command(flatten)]
    pub(crate) settings: EvalSettings,
    /// Print one JSON object on stdout (DESIGN §3 keys) and nothing else.
    #[arg(long)]
    pub(crate) json: bool,
}

pub(crate) fn run(args: Args) -> anyhow::Result<()> {
    let ev = crate::evaluate::evaluate_files(&args.estimate, &args.truth, &args.settings)?;
    let text = if args.json {
        serde_json::to_string_pretty(&ev.metrics)? + "\n"
    } else {
        summary(&args, &ev)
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
fn summary(args: &Args, ev: &Evaluated) -> String {
    let m = &ev.metrics;
    let mut o = overview(args, ev);
    let unit = match args.settings.relation {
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
fn overview(args: &Args, ev: &Evaluated) -> String {
    let m = &ev.metrics;
    let mut o = String::new();
    o.push_str(&format!(
        "estimate {} ({} poses) vs truth {} ({} poses)\n",
        args.estimate.display(),
        ev.est_poses,
        args.truth.display(),
        ev.truth_poses
    ));
    o.push_str(&format!(
        "{:<34} {} (max diff {} s, offset {} s), span {:.3} s\n",
        "matched pairs", m.pairs, args.settings.max_diff, args.settings.offset, m.duration_s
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
