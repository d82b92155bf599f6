//! `reckon merge`: joins the part files of a sharded `reckon advise` or `reckon study` run
//! into its answer, byte for byte the single run's.

use crate::advise::shard::{Part, merge};
use crate::cmd::advise::{Deliver, deliver};
use anyhow::{Result, bail};
use std::path::{Path, PathBuf};

/// Join `reckon advise|study --shard K/N -o part.json` files into the whole run's answer.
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
    /// Advise parts: write the chosen configuration as DIR/scenario.toml.
    #[arg(long)]
    pub(crate) emit: Option<PathBuf>,
    /// Study parts: also write the per-run results as CSV.
    #[arg(long)]
    pub(crate) csv: Option<PathBuf>,
}

/// Whether the part file holds a study's runs (its format tag), read from its text.
fn is_study_part(path: &Path) -> Result<bool> {
    let text = crate::advise::read_text(
        path,
        "part",
        crate::advise::shard::MAX_PART_BYTES.max(crate::study_shard::MAX_PART_BYTES),
    )?;
    #[derive(serde::Deserialize)]
    struct Tag {
        format: Option<String>,
    }
    let tag: Option<String> = serde_json::from_str::<Tag>(&text)
        .ok()
        .and_then(|t| t.format);
    Ok(tag.as_deref() == Some(crate::study_shard::FORMAT))
}

pub(crate) fn run(args: Args) -> Result<()> {
    let mut outputs = crate::outputs::Outputs::new();
    for p in &args.parts {
        outputs.input(p);
    }
    if is_study_part(&args.parts[0])? {
        return merge_study(&args, outputs);
    }
    if let Some(p) = &args.csv {
        bail!(
            "--csv {}: the parts are of `reckon advise`, which has no CSV (give --json, \
             --report or --emit)",
            p.display()
        );
    }
    let to = Deliver {
        json: args.json,
        report: args.report.as_deref(),
        emit: args.emit.as_deref(),
    };
    to.claim(&mut outputs)?;
    let parts = args
        .parts
        .iter()
        .map(|p| Ok((p.display().to_string(), Part::read(p)?)))
        .collect::<Result<Vec<_>>>()?;
    let whole = merge(parts)?;
    deliver(&whole, &to, outputs)
}

fn merge_study(args: &Args, mut outputs: crate::outputs::Outputs) -> Result<()> {
    if let Some(p) = &args.emit {
        bail!(
            "--emit {}: the parts are of `reckon study`, which emits no scenario (give --json, \
             --csv or --report)",
            p.display()
        );
    }
    let to = crate::cmd::study::Deliver {
        json: args.json,
        csv: args.csv.as_deref(),
        report: args.report.as_deref(),
    };
    to.claim(&mut outputs)?;
    let parts = args
        .parts
        .iter()
        .map(|p| Ok((p.display().to_string(), crate::study_shard::read(p)?)))
        .collect::<Result<Vec<_>>>()?;
    let whole = crate::study_shard::merge(parts)?;
    crate::cmd::study::deliver(&whole, &to, outputs)
}
