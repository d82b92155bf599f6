//! The one error type of reckon-eval.
//!
//! Parse errors carry the 1-based line number and the offending text; the caller (the CLI)
//! prefixes the file name. Every other variant says which input or option was wrong.

/// Everything that can go wrong while reading or evaluating trajectories.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvalError {
    /// A line of a trajectory or increments file could not be read.
    #[error("line {line}: {what}")]
    Parse {
        /// 1-based line number in the text.
        line: usize,
        /// What was wrong, quoting the offending value.
        what: String,
    },
    /// The text is not in any supported format.
    #[error("unrecognised trajectory format: {0}")]
    Format(String),
    /// The trajectory itself is unusable (empty, unsorted stamps, non-finite values…).
    #[error("invalid trajectory: {0}")]
    Trajectory(String),
    /// Association found too few stamp pairs.
    #[error(
        "found {found} matching stamp pairs (need {needed}) with max_diff {max_diff_s} s and \
         offset {offset_s} s: are the stamps of both trajectories on the same clock?"
    )]
    TooFewPairs {
        found: usize,
        needed: usize,
        max_diff_s: f64,
        offset_s: f64,
    },
    /// An option value is out of its domain.
    #[error("invalid option {name} = {value}: {why}")]
    Option {
        name: &'static str,
        value: String,
        why: String,
    },
    /// A metric could not be computed from the data (degenerate geometry and the like).
    #[error("{0}")]
    Degenerate(String),
    /// A row store (the streamed evaluation's temporary storage) failed.
    #[error("temporary storage: {0}")]
    Store(String),
}
