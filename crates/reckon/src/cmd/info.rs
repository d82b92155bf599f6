//! `reckon info FILE`: topics, types, counts, rates and time span of a recording (like
//! `ros2 bag info`). Reads every message once; any format `reckon fuse` accepts.

use std::path::PathBuf;

/// Show what a recording holds: topics, message types, counts, rates, time span.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The recording: .mcap, ROS 1 .bag, ROS 2 .db3 or bag folder, CSV folder.
    pub(crate) file: PathBuf,
    /// Print one JSON object on stdout instead of the table.
    #[arg(long)]
    pub(crate) json: bool,
}

pub(crate) fn run(args: Args) -> anyhow::Result<()> {
    // The error already names the file and the cause; keep anyhow from repeating the cause.
    let info = reckon_io::info::summarize(&args.file).map_err(|e| anyhow::anyhow!("{e}"))?;
    if args.json {
        crate::stdout::println(&serde_json::to_string(&info)?)?;
    } else {
        crate::stdout::print(&info.to_text())?;
    }
    Ok(())
}
