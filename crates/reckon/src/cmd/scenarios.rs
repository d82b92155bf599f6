//! `reckon scenarios`: lists the built-in scenarios, one line each.

/// List the built-in scenarios (name and a one-line description; the first is the default).
#[derive(clap::Args)]
pub(crate) struct Args {
    /// Print one JSON object `{"scenarios": [{"name", "description", "duration_s"}]}` instead.
    #[arg(long)]
    pub(crate) json: bool,
}

pub(crate) fn run(args: Args) -> anyhow::Result<()> {
    let list = reckon_sim::builtin_scenarios();
    if args.json {
        let items: Vec<serde_json::Value> = list
            .iter()
            .map(|(n, d)| {
                let dur = reckon_sim::Scenario::builtin(n).map(|s| s.duration_s());
                serde_json::json!({"name": n, "description": d, "duration_s": dur})
            })
            .collect();
        return crate::stdout::println(&serde_json::json!({ "scenarios": items }).to_string());
    }
    let width = list.iter().map(|(n, _)| n.len()).max().unwrap_or(0);
    let mut text = String::new();
    for (name, desc) in list {
        text.push_str(&format!("{name:width$}  {desc}\n"));
    }
    crate::stdout::print(&text)
}
