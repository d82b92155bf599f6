//! reckon-eval: trajectory metrics identical to evo's, dead-reckoning drift, and filter
//! consistency (NEES/NIS with χ² bounds). Pure math on in-memory data: parsers take `&str`, the
//! CLI reads the files (and supplies the storage a streamed evaluation spills to).
//!
//! - [`trajectory`]: [`Trajectory`] (stamps, `world_from_base` poses, optional covariance).
//! - [`parse`]: TUM, KITTI and increments-CSV readers, format detection, increment integration.
//! - [`associate`]: evo's nearest-stamp association.
//! - [`align`]: Umeyama SE(3)/Sim(3) and planar SE(2) alignment.
//! - [`metrics`]: APE and RPE (evo definitions); `angle_pairs`, the all-pairs search of an
//!   angular RPE delta.
//! - [`mod@stats`]: rmse/mean/median/std/min/max/sse (numpy conventions), percentiles.
//! - [`drift`]: drift at times after the dead-reckoning start, final and heading error.
//! - [`kitti`]: KITTI segment errors with configurable lengths.
//! - [`consistency`]: NEES, ANEES, NIS, χ² quantiles and bands.
//! - [`evaluate`](mod@evaluate): everything in one call, serialising to `eval --json`.
//! - [`streamed`]: the same metrics of a replay of any length in constant memory, over
//!   [`rows`] stores the caller supplies (temporary files in the CLI).

pub mod align;
mod angle_pairs;
pub mod associate;
pub mod consistency;
pub mod drift;
mod error;
pub mod evaluate;
pub mod kitti;
pub mod metrics;
pub mod parse;
pub mod rows;
pub mod stats;
pub mod streamed;
pub mod trajectory;

pub use align::{Alignment, Similarity};
pub use associate::{Association, AssociationOptions};
pub use consistency::{NeesState, anees, average_nees_bounds, chi2_interval, chi2_quantile};
pub use drift::{DriftSample, DriftStart, drift_at};
pub use error::EvalError;
pub use evaluate::{EvalOptions, Metrics, associated, evaluate};
pub use metrics::{DeltaUnit, PoseRelation, RpeOptions};
pub use parse::{
    Increment, Increments, Parsed, TrajectoryFormat, integrate_increments, parse_auto,
};
pub use stats::{Stats, column_stats, finite_stats, percentile, stats};
pub use streamed::StreamedEvaluation;
pub use trajectory::{Plane, PositionYawCovariance, Trajectory};
