//! `reckon fuse`: runs any filter over a recording.
//!
//! The flags resolve into a [`reckon_filter::FilterSpec`] ([`crate::setup::resolve_filter`]);
//! the replay engine ([`crate::replay`]) reads the recording once and drives the estimator it
//! builds; the published estimates are written as `/odometry/filtered` (MCAP), CSV or a TUM
//! trajectory while streaming, one pose per stamp.

use crate::estimate_file::EstimateFile as Output;
use crate::fuse::{FuseNeeds, FuseOptions, fuse};
use anyhow::bail;
use reckon_filter::Estimator;
use reckon_filter::state::Estimate;
use std::path::{Path, PathBuf};

/// Run a filter over a recording: ekf or ukf (robot_localization compatible), eskf (error-state
/// filter with online calibration), or plain (speed × heading from the gyro, the baseline).
///
/// The final estimate and per-topic input counts are printed (`--json`: one JSON object on
/// stdout).
#[derive(clap::Args)]
pub(crate) struct Args {
    #[command(flatten)]
    pub(crate) opts: FuseOptions,
    /// Write the estimates: .mcap (/odometry/filtered), .csv or .tum.
    #[arg(short = 'o', long = "output")]
    pub(crate) output: Option<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub(crate) json: bool,
}

/// The command's outputs: the input and config are inputs, `-o` is claimed (refused when it
/// is one of them).
pub(crate) fn claim_outputs(args: &Args) -> anyhow::Result<crate::outputs::Outputs> {
    let o = &args.opts;
    let mut outputs = crate::outputs::Outputs::new();
    outputs.input(&o.input);
    if let Some(c) = &o.setup.config {
        outputs.input(c);
    }
    if let Some(n) = &o.navsat {
        outputs.input(n);
    }
    if let Some(out) = &args.output {
        outputs.claim("-o", out)?;
    }
    Ok(outputs)
}

pub(crate) fn run(args: Args) -> anyhow::Result<()> {
    if !args.opts.input.exists() {
        bail!("{}: no such file or folder", args.opts.input.display());
    }
    let mut outputs = claim_outputs(&args)?;
    let mut out = match &args.output {
        Some(p) => Some(Output::create(p)?),
        None => None,
    };
    // a TUM file holds poses only, and without metrics nothing else reads a covariance
    let needs = FuseNeeds {
        metrics: args.json,
        covariance: out.as_ref().is_some_and(|o| !o.poses_only()),
    };
    let fused = fuse(&args.opts, needs, |e, frames| match out.as_mut() {
        Some(o) => o.write(e, frames),
        None => Ok(()),
    })?;
    if let Some(o) = out {
        outputs.keep(o.finish()?);
    }
    // the outputs appear together, once standard output was written
    let text = if args.json {
        serde_json::to_string(&fused.summary)? + "\n"
    } else {
        String::new()
    };
    outputs.finish(&text)?;
    if !args.json {
        print_result(
            fused.estimator.as_ref(),
            &args.opts.input,
            &fused.replayed,
            &fused.last,
        );
    }
    Ok(())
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
