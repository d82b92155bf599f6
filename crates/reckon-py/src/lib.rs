//! reckon-py: the Python module `reckon._native` (the `reckon` package in `python/reckon`
//! wraps it).
//!
//! Owns the conversion between reckon's engines and Python: recordings into numpy columns
//! (`read`, the `columns` module), the simulator, the fuse/eval/inspect engines and the CLI
//! (the `engines` module), the study and advise engines (the `studies` module), and the errors as `reckon.ReckonError` carrying the message the
//! CLI prints. Every engine runs with the GIL released; an optional progress callback is called
//! with the GIL taken about twice a second.

use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::collections::HashMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

mod columns;
mod engines;
mod studies;

pyo3::create_exception!(
    _native,
    ReckonError,
    PyException,
    "An error of reckon's engines; the message is the one the CLI prints."
);

/// The error as the CLI prints it (cause chain joined by `: `).
pub(crate) fn err(e: impl std::fmt::Display) -> PyErr {
    ReckonError::new_err(e.to_string())
}

/// Calls a progress callback at most every half second (with the GIL), and remembers the first
/// exception it raised (which then stops the work).
pub(crate) struct Progress {
    callback: Option<Py<PyAny>>,
    last: Instant,
    pub(crate) failed: Option<PyErr>,
}

impl Progress {
    pub(crate) fn new(callback: Option<Py<PyAny>>) -> Self {
        Self {
            callback,
            last: Instant::now(),
            failed: None,
        }
    }

    /// Reports `done` of `total`; false once the callback raised.
    pub(crate) fn tick(&mut self, done: u64, total: Option<u64>, force: bool) -> bool {
        if self.failed.is_some() {
            return false;
        }
        let Some(cb) = &self.callback else {
            return true;
        };
        if !force && self.last.elapsed() < Duration::from_millis(500) {
            return true;
        }
        self.last = Instant::now();
        let r = Python::attach(|py| cb.call1(py, (done, total)).map(drop));
        if let Err(e) = r {
            self.failed = Some(e);
            return false;
        }
        true
    }
}

/// Records the reading thread hands the column filler at a time.
const READ_BATCH: usize = 4096;

/// Reads a recording into numpy arrays: `{topic: {field: array}}`.
#[pyfunction]
#[pyo3(signature = (path, topics=None, progress=None))]
fn read<'py>(
    py: Python<'py>,
    path: PathBuf,
    topics: Option<Vec<String>>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let tables = py.detach(move || -> PyResult<std::collections::BTreeMap<String, columns::Table>> {
        let mut rec = reckon_io::open_recording(&path).map_err(err)?;
        if let Some(t) = &topics {
            let want: Vec<&str> = t.iter().map(String::as_str).collect();
            rec.require_topics(&want).map_err(err)?;
            let set: std::collections::BTreeSet<String> = t.iter().cloned().collect();
            rec = rec.with_wanted(move |topic| set.contains(topic));
        }
        let listed = rec.topics();
        let counts: HashMap<String, usize> = listed
            .iter()
            .filter_map(|t| Some((t.topic.clone(), usize::try_from(t.message_count?).ok()?)))
            .collect();
        let total =
            (!listed.is_empty() && listed.iter().all(|t| t.message_count.is_some())).then(|| {
                listed
                    .iter()
                    .filter(|t| topics.as_ref().is_none_or(|w| w.contains(&t.topic)))
                    .filter_map(|t| t.message_count)
                    .sum::<u64>()
            });
        // Two stages: this thread reads, decodes and flattens the records; a second one fills
        // the columns (and takes the page faults of their fresh memory), batch by batch. Each
        // record is freed where it was made.
        let (to_filler, batches) = std::sync::mpsc::sync_channel::<columns::Batch>(4);
        let filler = std::thread::spawn(move || {
            let mut f = columns::Filler::new(counts);
            for b in batches {
                f.fill(b);
            }
            f.finish()
        });
        let mut flat = columns::Flattener::default();
        let mut prog = Progress::new(progress);
        let mut done = 0u64;
        let mut batch = columns::Batch::default();
        let mut failed = None;
        for r in rec {
            let r = match r {
                Ok(r) => r,
                Err(e) => {
                    failed = Some(err(e));
                    break;
                }
            };
            if let Err(m) = flat.add(r, &mut batch) {
                failed = Some(err(format!(
                    "{}: topic {} carries {} and then {}; read it by itself or remap one of them",
                    path.display(),
                    m.topic,
                    m.first,
                    m.then
                )));
                break;
            }
            done += 1;
            if batch.len() == READ_BATCH {
                if to_filler.send(std::mem::take(&mut batch)).is_err() {
                    break;
                }
                if !prog.tick(done, total, false) {
                    break;
                }
            }
        }
        if failed.is_none() && prog.failed.is_none() && batch.len() > 0 {
            let _ = to_filler.send(batch);
        }
        drop(to_filler);
        let tables = filler
            .join()
            .map_err(|_| err("reading: the column filler stopped unexpectedly"))?;
        if let Some(e) = failed {
            return Err(e);
        }
        prog.tick(done, total, true);
        if let Some(e) = prog.failed {
            return Err(e);
        }
        Ok(tables)
    })?;
    let out = PyDict::new(py);
    for (topic, table) in tables {
        let d = PyDict::new(py);
        for c in table.ints {
            d.set_item(c.name, PyArray1::from_vec(py, c.data))?;
        }
        let rows = table.rows;
        for c in table.floats {
            let a = PyArray1::from_vec(py, c.data);
            if c.shape.is_empty() {
                d.set_item(c.name, a)?;
            } else {
                let mut dims = vec![rows];
                dims.extend(&c.shape);
                d.set_item(c.name, a.reshape(dims)?)?;
            }
        }
        for (name, v) in table.strings {
            d.set_item(name, PyList::new(py, v)?)?;
        }
        out.set_item(topic, d)?;
    }
    Ok(out)
}

/// Runs a scenario and writes an MCAP recording (as `reckon simulate -o PATH --json`); returns
/// the summary `reckon simulate --json` prints.
#[pyfunction]
#[pyo3(signature = (scenario="thesis-route", path=None, seed=None, duration=None))]
fn simulate(
    py: Python<'_>,
    scenario: &str,
    path: Option<PathBuf>,
    seed: Option<u64>,
    duration: Option<f64>,
) -> PyResult<String> {
    let scenario = scenario.to_string();
    py.detach(move || {
        let path = path.ok_or_else(|| err("simulate: path= (the output MCAP file) is required"))?;
        let mut sc = reckon_sim::load_scenario(&scenario).map_err(err)?;
        if let Some(d) = duration {
            if !(d.is_finite() && d > 0.0) {
                return Err(err(format!(
                    "duration {d}: must be a number of seconds > 0"
                )));
            }
            sc.duration_s = Some(d);
            sc.validate().map_err(|e| err(format!("duration: {e}")))?;
        }
        let seed = seed.unwrap_or(sc.seed);
        let mut writer = reckon_io::mcap_io::McapWriter::create(&path)
            .map_err(|e| err(format!("cannot create {}: {e}", path.display())))?;
        let mut failed: Option<reckon_io::IoError> = None;
        let summary = reckon_sim::simulate_into(&sc, seed, &mut |rec| {
            if failed.is_none()
                && let Err(e) = writer.write(&rec)
            {
                failed = Some(e);
            }
        });
        if let Some(e) = failed {
            return Err(err(format!("writing {}: {e}", path.display())));
        }
        writer
            .finish()
            .map_err(|e| err(format!("finishing {}: {e}", path.display())))?;
        Ok(serde_json::json!({
            "scenario": summary.scenario,
            "seed": summary.seed,
            "duration_s": summary.duration_s,
            "distance_m": summary.distance_m,
            "records": summary.records,
            "gnss_outages": summary.gnss_outages,
            "output": path.display().to_string(),
        })
        .to_string())
    })
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ReckonError", m.py().get_type::<ReckonError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_class::<engines::Estimates>()?;
    m.add_function(wrap_pyfunction!(engines::fuse, m)?)?;
    m.add_function(wrap_pyfunction!(engines::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(engines::inspect, m)?)?;
    m.add_function(wrap_pyfunction!(studies::study, m)?)?;
    m.add_function(wrap_pyfunction!(studies::advise, m)?)?;
    m.add_function(wrap_pyfunction!(engines::run_cli, m)?)?;
    Ok(())
}
