//! reckon-inspect: what a recording can support.
//!
//! One read of a recording ([`gather`], the only I/O), then plain functions over the sample
//! arrays:
//! - [`signal`]: rates, jitter, gaps; the time offset between two signals by cross-correlation;
//! - [`fields`]: whether a field carries information (zero while moving, a covariance of 0 or
//!   ≥ 1e3, absent) — the rules the emitted filter files follow;
//! - [`rest`]: rest intervals (speed 0 and a quiet gyro, trimmed by a hold-off sized to the
//!   speed signal's rate) with the gyro bias and σ on each;
//! - [`mount`]: the IMU mount from gravity at rest and from the acceleration while driving;
//! - [`gnss`]: fixes against the dead-reckoned odometry (χ² gate on the fix's own covariance);
//! - [`analyze`](mod@analyze): which topic is which, and the whole [`Report`] ([`report`](mod@report));
//! - [`emit`]: the ESKF TOML and robot_localization YAML that use only what was measured.

pub mod analyze;
pub mod emit;
pub mod fields;
pub mod gather;
pub mod gnss;
pub mod mount;
pub mod report;
pub mod rest;
pub mod signal;

pub use analyze::{AnalyzeError, Options, analyze};
pub use report::Report;

/// Why `inspect` failed.
#[derive(Debug, thiserror::Error)]
pub enum InspectError {
    #[error(transparent)]
    Io(#[from] reckon_io::IoError),
    #[error("{path}: {source}")]
    Analyze {
        path: String,
        #[source]
        source: AnalyzeError,
    },
    #[error("{0}: the recording holds no messages")]
    Empty(String),
}

/// Reads `path` once (topics selected and renamed by `map`) and analyses it.
pub fn inspect(
    path: &std::path::Path,
    map: reckon_io::TopicMap,
    options: &Options,
) -> Result<Report, InspectError> {
    inspect_screened(path, map, options, |_| {})
}

/// [`inspect`], with `screen` applied to what was read before the analysis (the command line
/// takes out the recorded transforms its `--tf` values replace).
pub fn inspect_screened(
    path: &std::path::Path,
    map: reckon_io::TopicMap,
    options: &Options,
    screen: impl FnOnce(&mut gather::Gathered),
) -> Result<Report, InspectError> {
    let mut g = gather::gather(path, map)?;
    if g.records == 0 {
        return Err(InspectError::Empty(path.display().to_string()));
    }
    screen(&mut g);
    analyze(&g, options).map_err(|source| InspectError::Analyze {
        path: path.display().to_string(),
        source,
    })
}
