//! One module per subcommand. Each exposes `Args` (clap) and `run(Args) -> anyhow::Result<()>`.
//! Errors returned from `run` are user errors (exit 1) unless wrapped in [`Internal`].

pub mod advise;
pub mod bench;
pub mod demo;
pub mod eval;
pub mod fuse;
pub mod info;
pub mod inspect;
#[cfg(feature = "ros2")]
pub mod live;
pub mod merge;
pub mod scenarios;
pub mod simulate;
pub mod study;
pub mod tune;
pub mod tune_recording;
pub mod twin;

/// Marks an error as an internal failure (exit code 2) rather than a user error.
#[derive(Debug)]
pub struct Internal(pub String);

impl std::fmt::Display for Internal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "internal error: {}", self.0)
    }
}

impl std::error::Error for Internal {}
