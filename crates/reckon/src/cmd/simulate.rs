//! `reckon simulate`: runs a scenario and writes a ROS 2 MCAP recording (DESIGN §5 topics).

use anyhow::Context;
use std::path::PathBuf;

/// Simulate a scenario (built-in name or TOML file) and write an MCAP recording.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// Built-in scenario name (see `reckon scenarios`) or path to a scenario TOML file.
    #[arg(long, default_value = "thesis-route")]
    pub(crate) scenario: String,
    /// Random seed (default: the scenario's `seed`). Same seed, same bytes.
    #[arg(long)]
    pub(crate) seed: Option<u64>,
    /// Override the duration in seconds.
    #[arg(long)]
    pub(crate) duration: Option<f64>,
    /// Output MCAP file.
    #[arg(short = 'o', long = "output")]
    pub(crate) output: PathBuf,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub(crate) json: bool,
}

pub(crate) fn run(args: Args) -> anyhow::Result<()> {
    let mut outputs = crate::outputs::Outputs::new();
    outputs.input(std::path::Path::new(&args.scenario));
    outputs.claim("-o", &args.output)?;
    let mut scenario = reckon_sim::load_scenario(&args.scenario)?;
    if let Some(d) = args.duration {
        anyhow::ensure!(
            d.is_finite() && d > 0.0,
            "--duration {d}: must be a number of seconds > 0"
        );
        scenario.duration_s = Some(d);
        scenario
            .validate()
            .map_err(|e| anyhow::anyhow!("--duration: {e}"))?;
    }
    let seed = args.seed.unwrap_or(scenario.seed);
    let mut writer = reckon_io::mcap_io::McapWriter::create(&args.output)
        .with_context(|| format!("cannot create {}", args.output.display()))?;
    let mut err: Option<reckon_io::IoError> = None;
    let summary = reckon_sim::simulate_into(&scenario, seed, &mut |rec| {
        if err.is_none()
            && let Err(e) = writer.write(&rec)
        {
            err = Some(e);
        }
    });
    if let Some(e) = err {
        return Err(e).with_context(|| format!("writing {}", args.output.display()));
    }
    outputs.keep(
        writer
            .finish_uncommitted()
            .with_context(|| format!("finishing {}", args.output.display()))?,
    );
    let json = if args.json {
        serde_json::json!({
            "scenario": summary.scenario,
            "seed": summary.seed,
            "duration_s": summary.duration_s,
            "distance_m": summary.distance_m,
            "records": summary.records,
            "gnss_outages": summary.gnss_outages,
            "output": args.output.display().to_string(),
        })
        .to_string()
            + "\n"
    } else {
        String::new()
    };
    // the file is renamed into place only once the summary was printed
    outputs.finish(&json)?;
    if !args.json {
        eprintln!(
            "{}: {} records, {:.1} s, {:.1} m driven (seed {}) → {}",
            summary.scenario,
            summary.records,
            summary.duration_s,
            summary.distance_m,
            summary.seed,
            args.output.display()
        );
    }
    Ok(())
}
