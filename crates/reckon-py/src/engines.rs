//! `reckon.fuse`, `reckon.eval`, `reckon.inspect` and the `reckon` script: the library's
//! engines ([`reckon::fuse`], [`reckon::evaluate`], `reckon_inspect`, [`reckon::run`]) with
//! the options parsed from the same flags the CLI takes, so every default, check and error
//! message is the command's.

use crate::{Progress, err};
use clap::Parser;
use nalgebra::{Isometry3, Matrix6};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use reckon::estimate_file::EstimateFile;
use reckon::evaluate::{EvalSettings, Frame, Input};
use reckon::fuse::{FuseNeeds, FuseOptions};
use reckon_filter::state::Estimate;
use std::path::PathBuf;

/// The error chain as `reckon` prints it (each cause once).
pub(crate) fn chain(e: &anyhow::Error) -> String {
    let mut msg = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !msg.contains(&c) {
            msg.push_str(": ");
            msg.push_str(&c);
        }
    }
    msg
}

pub(crate) fn aerr(e: anyhow::Error) -> PyErr {
    err(chain(&e))
}

/// A clap error as one line (`invalid value 'x' for '--filter <FILTER>' …`), without usage.
pub(crate) fn clap_err(e: clap::Error) -> PyErr {
    let text = e.render().to_string();
    let first = text
        .lines()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("invalid arguments")
        .trim_start_matches("error: ")
        .to_string();
    let tip: Vec<&str> = text
        .lines()
        .filter(|l| l.trim_start().starts_with("[possible values") || l.contains("tip:"))
        .map(str::trim)
        .collect();
    if tip.is_empty() {
        err(first)
    } else {
        err(format!("{first} {}", tip.join(" ")))
    }
}

#[derive(Parser)]
#[command(name = "fuse", no_binary_name = true)]
struct FuseCli {
    #[command(flatten)]
    opts: FuseOptions,
}

#[derive(Parser)]
#[command(name = "eval", no_binary_name = true)]
struct EvalCli {
    #[command(flatten)]
    settings: EvalSettings,
}

/// The estimates of one fuse run, one per stamp, and their frames.
#[pyclass(module = "reckon._native", frozen)]
pub struct Estimates {
    estimates: Vec<Estimate>,
    world: String,
    child: String,
    summary: String,
}

impl Estimates {
    fn rows<const K: usize>(&self, f: impl Fn(&Estimate) -> [f64; K]) -> Vec<f64> {
        let mut v = Vec::with_capacity(self.estimates.len() * K);
        for e in &self.estimates {
            v.extend_from_slice(&f(e));
        }
        v
    }

    fn array<'py, const K: usize>(
        &self,
        py: Python<'py>,
        shape: &[usize],
        f: impl Fn(&Estimate) -> [f64; K],
    ) -> PyResult<Bound<'py, PyAny>> {
        let mut dims = vec![self.estimates.len()];
        dims.extend_from_slice(shape);
        Ok(PyArray1::from_vec(py, self.rows(f))
            .reshape(dims)?
            .into_any())
    }
}

fn mat6(m: &Matrix6<f64>) -> [f64; 36] {
    let mut a = [0.0; 36];
    for r in 0..6 {
        for c in 0..6 {
            a[r * 6 + c] = m[(r, c)];
        }
    }
    a
}

#[pymethods]
impl Estimates {
    fn __len__(&self) -> usize {
        self.estimates.len()
    }

    /// Header stamps, int64 ns.
    #[getter]
    fn stamps<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_vec(py, self.estimates.iter().map(|e| e.stamp_ns).collect())
    }

    /// (n, 3) positions in the world frame, m.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, &[3], |e| {
            let p = e.position();
            [p.x, p.y, p.z]
        })
    }

    /// (n, 4) orientations `world_from_base` as quaternions x, y, z, w.
    #[getter]
    fn orientations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, &[4], |e| {
            let q = *e.orientation().quaternion();
            [q.i, q.j, q.k, q.w]
        })
    }

    /// (n, 3) roll, pitch, yaw, rad.
    #[getter]
    fn rpy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, &[3], |e| {
            let r = e.rpy();
            [r.x, r.y, r.z]
        })
    }

    /// (n, 6, 6) pose covariances (x y z roll pitch yaw), as `/odometry/filtered` carries them.
    #[getter]
    fn covariances<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, &[6, 6], |e| mat6(&e.pose_covariance()))
    }

    /// (n, 3) linear velocities in the base frame, m/s.
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, &[3], |e| {
            let v = e.v_in_base();
            [v.x, v.y, v.z]
        })
    }

    /// (n, 3) angular velocities in the base frame, rad/s.
    #[getter]
    fn angular_velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, &[3], |e| {
            let w = e.w_in_base();
            [w.x, w.y, w.z]
        })
    }

    /// (n, 6, 6) twist covariances.
    #[getter]
    fn twist_covariances<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, &[6, 6], |e| mat6(&e.twist_covariance()))
    }

    /// The world and child frame of the estimates.
    #[getter]
    fn frames(&self) -> (String, String) {
        (self.world.clone(), self.child.clone())
    }

    /// The `reckon fuse --json` object (text).
    #[getter]
    fn summary_json(&self) -> String {
        self.summary.clone()
    }

    /// Writes the estimates as `reckon fuse -o PATH` does (.mcap, .csv, .tum/.txt by the
    /// extension), the same bytes; the file appears only when complete.
    fn write(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| -> anyhow::Result<()> {
            let mut out = EstimateFile::create(&path)?;
            let frames = (self.world.clone(), self.child.clone());
            for e in &self.estimates {
                out.write(e, &frames)?;
            }
            out.finish()?.commit()?;
            Ok(())
        })
        .map_err(aerr)
    }
}

/// Runs `reckon fuse` with `flags` (the command's flags, without `-o`/`--json`).
#[pyfunction]
#[pyo3(signature = (flags, progress=None))]
pub fn fuse(
    py: Python<'_>,
    flags: Vec<String>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Estimates> {
    let cli = FuseCli::try_parse_from(&flags).map_err(clap_err)?;
    py.detach(move || {
        let mut estimates = Vec::new();
        let mut frames = None;
        let mut prog = Progress::new(progress);
        let needs = FuseNeeds {
            metrics: true,
            covariance: true,
        };
        let fused = reckon::fuse::fuse(&cli.opts, needs, |e, f| {
            if frames.is_none() {
                frames = Some(f.clone());
            }
            estimates.push(e.clone());
            if !prog.tick(estimates.len() as u64, None, false) {
                anyhow::bail!("stopped by the progress callback");
            }
            Ok(())
        });
        if let Some(e) = prog.failed.take() {
            return Err(e);
        }
        let fused = fused.map_err(aerr)?;
        let (world, child) = frames.unwrap_or_default();
        Ok(Estimates {
            estimates,
            world,
            child,
            summary: fused.summary.to_string(),
        })
    })
}

/// One side of `eval`: a file (read as `reckon eval` reads it) or fused estimates.
fn side(
    obj: &Bound<'_, PyAny>,
    topic: &str,
    role: &str,
    datum: &reckon_core::geodesy::Datum,
) -> PyResult<(Input, String)> {
    if let Ok(est) = obj.cast::<Estimates>() {
        let est = est.get();
        let rows: Vec<(i64, Isometry3<f64>, Option<Matrix6<f64>>)> = est
            .estimates
            .iter()
            .map(|e| {
                // as `reckon eval` reads the `fuse -o` MCAP: the quaternion normalised again
                let pose = reckon_core::msg::Pose {
                    position: e.position(),
                    orientation: *e.orientation().quaternion(),
                };
                let iso = reckon::evaluate::pose_of(&pose).ok_or_else(|| {
                    err(format!(
                        "the {role} trajectory: orientation at {} ns is not a quaternion",
                        e.stamp_ns
                    ))
                })?;
                Ok((e.stamp_ns, iso, Some(e.pose_covariance())))
            })
            .collect::<PyResult<_>>()?;
        let frame = (!est.world.is_empty()).then(|| Frame::Named(est.world.clone()));
        let name = format!("the {role} trajectory");
        return Ok((
            Input::Poses(reckon::evaluate::trajectory_from_rows(rows), frame),
            name,
        ));
    }
    let path: PathBuf = obj.extract()?;
    let input = reckon::evaluate::load(&path, topic, role, datum).map_err(aerr)?;
    Ok((input, path.display().to_string()))
}

/// `reckon eval EST --truth TRUTH FLAGS --json`: the metrics object as JSON text.
#[pyfunction]
pub fn evaluate(
    py: Python<'_>,
    est: &Bound<'_, PyAny>,
    truth: &Bound<'_, PyAny>,
    flags: Vec<String>,
) -> PyResult<String> {
    let cli = EvalCli::try_parse_from(&flags).map_err(clap_err)?;
    let s = cli.settings;
    let datum = reckon::evaluate::parse_datum(s.datum.as_deref()).map_err(aerr)?;
    let (truth_in, truth_name) = side(truth, &s.truth_topic, "truth", &datum)?;
    let (est_in, est_name) = side(est, &s.topic, "estimate", &datum)?;
    py.detach(move || {
        let ev = reckon::evaluate::evaluate_inputs(est_in, &est_name, truth_in, &truth_name, &s)
            .map_err(aerr)?;
        serde_json::to_string(&ev.metrics).map_err(err)
    })
}

/// `reckon inspect REC --json` (with `--tf`, `--remap` and the topic choices): the report as
/// JSON text.
#[pyfunction]
#[pyo3(signature = (path, tf, remap, gnss_topic=None, wheel_topic=None, imu_topic=None))]
pub fn inspect(
    py: Python<'_>,
    path: PathBuf,
    tf: Vec<String>,
    remap: Vec<String>,
    gnss_topic: Option<String>,
    wheel_topic: Option<String>,
    imu_topic: Option<String>,
) -> PyResult<String> {
    py.detach(move || -> anyhow::Result<String> {
        if !path.exists() {
            anyhow::bail!("{}: no such file or folder", path.display());
        }
        // as `reckon inspect`: contradicting values refused, a --tf over the recording's
        // /tf_static said once
        let tfs = reckon::setup::parse_tfs(&tf)?;
        let map = reckon::setup::topic_map(&remap)?;
        let options = reckon_inspect::Options {
            tfs,
            tf_strings: tf.clone(),
            gnss_topic,
            wheel_topic,
            imu_topic,
            ..Default::default()
        };
        let mut precedence = reckon::setup::TfPrecedence::new("reckon inspect", &options.tfs);
        let report = reckon_inspect::inspect_screened(&path, map, &options, |g| {
            precedence.screen_gathered(g)
        })
        .map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(serde_json::to_string(&report)?)
    })
    .map_err(aerr)
}

/// The `reckon` command line (`argv[0]` is the program name); ends the process with the
/// command's exit status. Only for the wheel's `reckon` script: it installs reckon's panic
/// hook and signal handlers.
#[pyfunction]
pub fn run_cli(py: Python<'_>, argv: Vec<String>) {
    let code = py.detach(move || reckon::run(argv));
    // `ExitCode` does not say its number on stable Rust; it compares equal to the one made
    // from it
    let status = (0..=255u8)
        .find(|k| std::process::ExitCode::from(*k) == code)
        .unwrap_or(2);
    std::process::exit(i32::from(status))
}
