//! One module per subcommand. Each exposes `Args` (clap) and `run(Args) -> anyhow::Result<()>`.
//! Errors returned from `run` are user errors (exit 1) unless wrapped in [`Internal`].

pub(crate) mod advise;
pub(crate) mod bench;
pub(crate) mod demo;
pub(crate) mod eval;
pub(crate) mod fuse;
pub(crate) mod info;
pub(crate) mod inspect;
#[cfg(feature = "ros2")]
pub(crate) mod live;
pub(crate) mod merge;
pub(crate) mod scenarios;
pub(crate) mod simulate;
pub(crate) mod study;
pub(crate) mod tune;
pub(crate) mod twin;

/// Marks an error as an internal failure (exit code 2) rather than a user error.
#[derive(Debug)]
pub(crate) struct Internal(pub String);

impl std::fmt::Display for Internal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "internal error: {}", self.0)
    }
}

impl std::error::Error for Internal {}

/// The slice `--shard` and `--shards` ask `command` to run: `K/N`, `auto` (the job array's
/// task, named on stderr), or the whole run.
pub(crate) fn shard_from_flags(
    command: &str,
    shard: Option<&str>,
    shards: Option<usize>,
) -> anyhow::Result<crate::advise::shard::Shard> {
    use crate::advise::shard::Shard;
    match (shard, shards) {
        (Some("auto"), _) => {
            let auto = crate::advise::scheduler::detect(&|k| std::env::var(k).ok(), shards)?;
            eprintln!("reckon {command}: --shard auto: {}", auto.source);
            Ok(auto.shard)
        }
        (Some(s), Some(n)) => {
            anyhow::bail!("--shards {n} is for --shard auto (--shard {s} gives the count)")
        }
        (Some(s), None) => Shard::parse(s),
        (None, Some(n)) => anyhow::bail!("--shards {n} is for --shard auto"),
        (None, None) => Ok(Shard::WHOLE),
    }
}
