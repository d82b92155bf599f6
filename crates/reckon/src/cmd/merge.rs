//! `reckon merge`: joins the part files of a sharded `reckon advise` or `reckon study` run
//! into its answer, byte for byte the single run's.

use crate::advise::shard::{Part, merge};
use crate::cmd::advise::{Deliver, deliver};
use anyhow::{Result, bail};
use std::path::PathBuf;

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

/// Whether a part file's text holds a study's runs (its format tag).
fn is_study_part(text: &str) -> bool {
    #[derive(serde::Deserialize)]
    struct Tag {
        format: Option<String>,
    }
    let tag = serde_json::from_str::<Tag>(text)
        .ok()
        .and_then(|t| t.format);
    tag.as_deref() == Some(crate::study_shard::FORMAT)
}

pub(crate) fn run(args: Args) -> Result<()> {
    let mut outputs = crate::outputs::Outputs::new();
    for p in &args.parts {
        outputs.input(p);
    }
    // each part read once; the first one's format tag says whose parts they are
    let max = crate::advise::shard::MAX_PART_BYTES;
    let texts = args
        .parts
        .iter()
        .map(|p| {
            let text = crate::advise::read_text(p, "part", max)?;
            Ok((p.display().to_string(), text))
        })
        .collect::<Result<Vec<_>>>()?;
    if is_study_part(&texts[0].1) {
        return merge_study(&args, &texts, outputs);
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
        timing: None,
    };
    to.claim(&mut outputs)?;
    let parts = texts
        .iter()
        .map(|(name, text)| Ok((name.clone(), Part::from_json(text, name)?)))
        .collect::<Result<Vec<_>>>()?;
    let whole = merge(parts)?;
    deliver(&whole, &to, outputs)
}

fn merge_study(
    args: &Args,
    texts: &[(String, String)],
    mut outputs: crate::outputs::Outputs,
) -> Result<()> {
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
    let parts = texts
        .iter()
        .map(|(name, text)| {
            Ok((
                name.clone(),
                crate::study_shard::StudyPart::from_json(text, name)?,
            ))
        })
        .collect::<Result<Vec<_>>>()?;
    let whole = crate::study_shard::merge(parts)?;
    crate::cmd::study::deliver(&whole, &to, outputs)
}
