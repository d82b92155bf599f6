//! `reckon info` (not yet built).

/// (not yet built)
#[derive(clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`reckon info` is not built yet")
}
