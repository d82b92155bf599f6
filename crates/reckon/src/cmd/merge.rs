//! `reckon merge`: joins the part files of a sharded `reckon advise` run into its answer,
//! byte for byte the single run's.

use crate::advise::shard::{Part, merge};
use crate::cmd::advise::{Deliver, deliver};
use anyhow::Result;
use std::path::PathBuf;

/// Join `reckon advise --shard K/N -o part.json` files into the whole run's answer.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The part files (every shard 0…N−1 once).
    #[arg(required = true)]
    pub(crate) parts: Vec<PathBuf>,
    /// Print one JSON object on stdout instead of the text answer.
    #[arg(long)]
    pub(crate) json: bool,
    /// Write the HTML report here.
    #[arg(long)]
    pub(crate) report: Option<PathBuf>,
    /// Write the chosen configuration as DIR/scenario.toml.
    #[arg(long)]
    pub(crate) emit: Option<PathBuf>,
}

pub(crate) fn run(args: Args) -> Result<()> {
    let to = Deliver {
        json: args.json,
        report: args.report.as_deref(),
        emit: args.emit.as_deref(),
    };
    let mut outputs = crate::outputs::Outputs::new();
    for p in &args.parts {
        outputs.input(p);
    }
    to.claim(&mut outputs)?;
    let parts = args
        .parts
        .iter()
        .map(|p| Ok((p.display().to_string(), Part::read(p)?)))
        .collect::<Result<Vec<_>>>()?;
    let whole = merge(parts)?;
    deliver(&whole, &to, outputs)
}
