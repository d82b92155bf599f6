//! `reckon.study` and `reckon.advise`: the Monte-Carlo engines ([`reckon::study_options`],
//! [`reckon::advise::options`]) with the options parsed from the commands' own flags, and
//! their results as the commands write them (`study --csv` and `--json`, `advise --json`).

use crate::Progress;
use crate::engines::{aerr, clap_err};
use clap::Parser;
use pyo3::prelude::*;
use reckon::advise::options::AdviseOptions;
use reckon::advise::shard::{Part, Shard};
use reckon::study_options::StudyOptions;
use std::sync::Mutex;

#[derive(Parser)]
#[command(name = "study", no_binary_name = true)]
struct StudyCli {
    #[command(flatten)]
    opts: StudyOptions,
}

#[derive(Parser)]
#[command(name = "advise", no_binary_name = true)]
struct AdviseCli {
    #[command(flatten)]
    opts: AdviseOptions,
}

/// Counts finished units of work from the engine's worker threads and reports them.
struct Shared {
    done: u64,
    progress: Progress,
}

fn shared(progress: Option<Py<PyAny>>) -> Mutex<Shared> {
    Mutex::new(Shared {
        done: 0,
        progress: Progress::new(progress),
    })
}

fn add(s: &Mutex<Shared>, n: u64, total: Option<u64>) {
    if let Ok(mut g) = s.lock() {
        g.done += n;
        let done = g.done;
        g.progress.tick(done, total, false);
    }
}

/// Reports the final count (always, however soon the work ended), then gives the callback's
/// exception, if it raised one.
fn failed(s: Mutex<Shared>, total: Option<u64>) -> Option<PyErr> {
    let mut g = s.into_inner().ok()?;
    let done = g.done;
    g.progress.tick(done, total, true);
    g.progress.failed
}

/// `reckon study FLAGS`: `(csv, json, warnings)`, the text `--csv` writes, the object `--json`
/// prints and the configuration warnings the command prints on stderr.
#[pyfunction]
#[pyo3(signature = (flags, progress=None))]
pub fn study(
    py: Python<'_>,
    flags: Vec<String>,
    progress: Option<Py<PyAny>>,
) -> PyResult<(String, String, Vec<String>)> {
    let cli = StudyCli::try_parse_from(&flags).map_err(clap_err)?;
    py.detach(move || {
        let total = cli
            .opts
            .recording
            .is_none()
            .then_some(cli.opts.seeds as u64);
        let counter = shared(progress);
        let run = reckon::study_options::run(&cli.opts, &|| add(&counter, 1, total));
        if let Some(e) = failed(counter, total) {
            return Err(e);
        }
        let run = run.map_err(aerr)?;
        let json = reckon::study::to_json(&run.result).to_string();
        Ok((reckon::study::to_csv(&run.result), json, run.warnings))
    })
}

/// `reckon advise FLAGS --json`: the answer object as JSON text.
#[pyfunction]
#[pyo3(signature = (flags, progress=None))]
pub fn advise(py: Python<'_>, flags: Vec<String>, progress: Option<Py<PyAny>>) -> PyResult<String> {
    let cli = AdviseCli::try_parse_from(&flags).map_err(clap_err)?;
    py.detach(move || {
        let plan = reckon::advise::options::plan(&cli.opts).map_err(aerr)?;
        let total = plan.max_runs(Shard::WHOLE);
        let counter = shared(progress);
        let part = plan.run(Shard::WHOLE, &|n| add(&counter, n, Some(total)));
        if let Some(e) = failed(counter, Some(total)) {
            return Err(e);
        }
        let part = part.map_err(aerr)?;
        reckon::advise::shard::check_part(&plan, &part, "the search's results").map_err(aerr)?;
        // the answer from the part file's text, as `reckon advise` and `reckon merge` give it
        let part: Part = serde_json::from_str(&part.to_json()).map_err(crate::err)?;
        let answer = reckon::advise::options::answer_json(&part).map_err(aerr)?;
        Ok(answer.to_string())
    })
}
