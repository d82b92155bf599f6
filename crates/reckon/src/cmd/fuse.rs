//! `reckon fuse`: runs any filter over a recording.
//!
//! The flags resolve into a [`reckon_filter::FilterSpec`] ([`crate::setup::resolve_filter`]);
//! the replay engine ([`crate::replay`]) reads the recording once and drives the estimator it
//! builds; the published estimates are written as `/odometry/filtered` (MCAP), CSV or a TUM
//! trajectory while streaming, one pose per stamp.

use crate::fuse::{FuseNeeds, FuseOptions, estimate_to_odometry_in, fuse};
use anyhow::{Context, bail};
use reckon_core::msg::{Message, Record};
use reckon_filter::Estimator;
use reckon_filter::state::Estimate;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Run a filter over a recording: ekf or ukf (robot_localization compatible), eskf (error-state
/// filter with online calibration), or plain (speed × heading from the gyro, the baseline).
///
/// The final estimate and per-topic input counts are printed (`--json`: one JSON object on
/// stdout).
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub opts: FuseOptions,
    /// Write the estimates: .mcap (/odometry/filtered), .csv or .tum.
    #[arg(short = 'o', long = "output")]
    pub output: Option<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// A file the estimates are written to while streaming.
pub(crate) enum Output {
    Mcap(Box<reckon_io::McapWriter>),
    Csv(reckon_io::AtomicFile, PathBuf),
    /// Written on a second thread ([`crate::tum_behind`]).
    Tum(Box<crate::tum_behind::TumBehind>),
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

pub fn run(args: Args) -> anyhow::Result<()> {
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
