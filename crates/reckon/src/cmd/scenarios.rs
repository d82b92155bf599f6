//! `reckon scenarios`: lists the built-in scenarios, one line each.

/// List the built-in scenarios (name and a one-line description; the first is the default).
#[derive(clap::Args)]
pub struct Args {
    /// Print one JSON object `{"scenarios": [{"name", "description", "duration_s"}]}` instead.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let list = reckon_sim::builtin_scenarios();
    if args.json {
        let items: Vec<serde_json::Value> = list
            .iter()
            .map(|(n, d)| {
                let dur = reckon_sim::Scenario::builtin(n).map(|s| s.duration_s());
                serde_json::json!({"name": n, "description": d, "duration_s": dur})
            })
            .collect();
        println!("{}", serde_json::json!({ "scenarios": items }));
        return Ok(());
    }
    let width = list.iter().map(|(n, _)| n.len()).max().unwrap_or(0);
    for (name, desc) in list {
        println!("{name:width$}  {desc}");
    }
    Ok(())
}
