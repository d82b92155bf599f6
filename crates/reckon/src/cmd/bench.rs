//! `reckon bench`: the flags, handed to [`reckon_filter::bench`] (which times the filter's
//! kernel on its standard in-memory stream and says what it measured), the result printed:
//! one JSON object on stdout with `--json`, else a line on stderr (and one for the dense-EKF
//! baseline, which `--filter ekf` also runs).

use anyhow::bail;
use reckon_filter::bench::{BenchError, Kernel};

use crate::fusion::FilterName;

/// Measure filter-core throughput (measurements/s, ns per predict and correct).
#[derive(clap::Args)]
pub(crate) struct Args {
    /// Filter: ekf, ukf or eskf.
    #[arg(long, default_value_t = FilterName::Ekf)]
    pub(crate) filter: FilterName,
    /// Number of measurements to process.
    #[arg(long, default_value_t = 1_000_000)]
    pub(crate) measurements: u64,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub(crate) json: bool,
}

pub(crate) fn run(args: Args) -> anyhow::Result<()> {
    if args.measurements == 0 {
        bail!("--measurements 0: need at least one measurement");
    }
    if args.measurements > crate::limits::MAX_BENCH_MEASUREMENTS {
        bail!(
            "--measurements {}: at most {} (the default 1000000 takes about a second)",
            args.measurements,
            crate::limits::MAX_BENCH_MEASUREMENTS
        );
    }
    let kernel = Kernel::of(args.filter)?;
    if cfg!(debug_assertions) {
        eprintln!("reckon bench: warning: this is a debug build; build with --release to measure");
    }
    let report = kernel.time(args.measurements).map_err(|e| match e {
        BenchError::NonFinite(_) => anyhow::Error::new(crate::cmd::Internal(e.to_string())),
        e => e.into(),
    })?;
    if args.json {
        crate::stdout::println(&serde_json::to_string(&report.to_json())?)?;
    } else {
        eprintln!("{report}");
    }
    Ok(())
}
