//! The throughput of each filter's kernel on a standard in-memory stream: what `reckon bench`
//! times. [`Kernel::of`] names the kernel a filter runs (plain integration has none), and
//! [`Kernel::time`] runs it over N measurements, returning a [`BenchReport`].
//!
//! - ekf, ukf: the standard synthetic stream ([`crate::synthetic`]): 100 Hz wheel twist (vx,
//!   vy, vyaw) and 100 Hz IMU (roll, pitch, yaw, rates, accelerations) 5 ms apart, diagonal R;
//!   each measurement is one predict (Δt = 5 ms) and one masked correct. Measurements are
//!   generated in blocks outside the timed region. `ns_per_predict` comes from a second,
//!   predict-only pass over the same stream; `ns_per_correct` is the rest of the full pass
//!   divided by the measurement count. The EKF is also compared with the speed baseline,
//!   [`crate::dense_ekf`] (the textbook dense `nalgebra` EKF of the same model: full
//!   `F·P·Fᵀ`, full-matrix Joseph update), on the same stream in the same process.
//! - eskf: the stream of its criterion bench ([`crate::eskf::bench_stream`]): messages
//!   alternate between a 100 Hz IMU sample (one inertial propagation) and a 100 Hz
//!   wheel-encoder message (wheel speed + non-holonomic constraints, 3 rows, then the wheel yaw
//!   rate against the gyro, 1 row), every calibration state on, on a 20 m circle (2 m/s,
//!   0.1 rad/s). `ns_per_predict` is per IMU message (from a propagate-only pass),
//!   `ns_per_correct` per `correct` call (two per wheel message).
//!
//! `best_block_*` report the fastest 1024-measurement block, which is what the core does when
//! no other process shares its CPU (the totals include any such interference).

use std::time::Instant;

use crate::dense_ekf::DenseEkf;
use crate::ekf::Ekf;
use crate::filter::Filter;
use crate::model::ProcessNoise;
use crate::state::{ROLL, StateCovariance, StateVector};
use crate::synthetic::{SyntheticStream, initialize_from};
use crate::ukf::{Ukf, UkfParams};
use crate::{FilterConfig, FilterKind, FilterName};

/// Measurements per timed block.
pub const BLOCK: usize = 1024;

/// The kernel a filter runs, as the benchmark times it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// A robot_localization kernel (EKF or UKF) on the synthetic stream.
    Rl(FilterKind),
    /// The error-state filter on its bench stream.
    Eskf,
}

/// A benchmark that could not run or whose result is unusable.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BenchError {
    /// The filter has no kernel to time (plain integration).
    #[error(
        "--filter {0}: plain integration has no filter kernel to time (bench times ekf, ukf \
         and eskf; `reckon fuse --filter {0}` runs it)"
    )]
    NoKernel(FilterName),
    /// No measurement to time.
    #[error("--measurements 0: need at least one measurement")]
    NoMeasurements,
    /// The covariance left the finite numbers: a defect of the kernel, not of the input.
    #[error("{0} covariance went non-finite in the benchmark")]
    NonFinite(&'static str),
}

/// The speed baseline's throughput on the same stream (EKF only).
#[derive(Debug, Clone, PartialEq)]
pub struct Baseline {
    /// Its name in the JSON (`dense_nalgebra_ekf`).
    pub name: &'static str,
    /// Wall time of its pass, s.
    pub wall_s: f64,
    /// Its fastest block, measurements/s.
    pub best_block_measurements_per_s: f64,
}

/// One benchmark's result.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchReport {
    /// The filter's name (`ekf`, `ukf`, `eskf`).
    pub filter: &'static str,
    /// Measurements processed.
    pub measurements: u64,
    /// Wall time of the full pass (predict + correct), s.
    pub wall_s: f64,
    /// ns per predict (ESKF: per inertial propagation).
    pub ns_per_predict: f64,
    /// ns per correct.
    pub ns_per_correct: f64,
    /// The fastest block of the full pass, measurements/s.
    pub best_block_measurements_per_s: f64,
    /// ns per predict in the fastest block of the predict-only pass (rl kernels).
    pub best_block_ns_per_predict: Option<f64>,
    /// The dense EKF's throughput on the same stream (EKF only).
    pub baseline: Option<Baseline>,
    /// What one predict is, for the text (`predict`, `propagation`).
    pub predict_is: &'static str,
}

impl Kernel {
    /// The kernel `filter` runs; plain integration has none.
    pub fn of(filter: FilterName) -> Result<Kernel, BenchError> {
        match filter.core() {
            crate::Core::Rl(kind) => Ok(Kernel::Rl(kind)),
            crate::Core::Eskf => Ok(Kernel::Eskf),
            crate::Core::Integration => Err(BenchError::NoKernel(filter)),
        }
    }

    /// Times `measurements` measurements of the kernel.
    pub fn time(self, measurements: u64) -> Result<BenchReport, BenchError> {
        if measurements == 0 {
            return Err(BenchError::NoMeasurements);
        }
        match self {
            Kernel::Rl(kind) => time_rl(kind, measurements),
            Kernel::Eskf => time_eskf(measurements),
        }
    }
}

impl BenchReport {
    /// Measurements per second over the full pass.
    pub fn measurements_per_s(&self) -> f64 {
        self.measurements as f64 / self.wall_s
    }

    /// Throughput as a multiple of the baseline's (total, best blocks).
    pub fn speedup(&self) -> Option<(f64, f64)> {
        self.baseline.as_ref().map(|b| {
            (
                b.wall_s / self.wall_s,
                self.best_block_measurements_per_s / b.best_block_measurements_per_s,
            )
        })
    }

    /// The `reckon bench --json` object.
    pub fn to_json(&self) -> serde_json::Value {
        let mut out = serde_json::json!({
            "filter": self.filter,
            "simd": crate::simd_backend(),
            "measurements": self.measurements,
            "wall_s": self.wall_s,
            "measurements_per_s": self.measurements_per_s(),
            "ns_per_predict": self.ns_per_predict,
            "ns_per_correct": self.ns_per_correct,
            "best_block_measurements_per_s": self.best_block_measurements_per_s,
        });
        if let Some(v) = self.best_block_ns_per_predict {
            out["best_block_ns_per_predict"] = v.into();
        }
        if let (Some(b), Some((total, best))) = (&self.baseline, self.speedup()) {
            out["baseline"] = b.name.into();
            out["baseline_measurements_per_s"] = (self.measurements as f64 / b.wall_s).into();
            out["baseline_best_block_measurements_per_s"] = b.best_block_measurements_per_s.into();
            out["speedup_vs_dense_ekf"] = total.into();
            out["best_block_speedup_vs_dense_ekf"] = best.into();
        }
        out
    }
}

/// The text summary: one line, and one for the baseline when there is one.
impl std::fmt::Display for BenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} measurements in {:.3} s = {:.3} M measurements/s ({:.0} ns per {}, {:.0} ns per correct)",
            self.filter,
            self.measurements,
            self.wall_s,
            self.measurements_per_s() / 1e6,
            self.ns_per_predict,
            self.predict_is,
            self.ns_per_correct
        )?;
        if let (Some(b), Some((total, best))) = (&self.baseline, self.speedup()) {
            write!(
                f,
                "\ndense nalgebra EKF baseline: {:.3} M measurements/s; {} is {total:.2}× it (best blocks: {best:.2}×)",
                self.measurements as f64 / b.wall_s / 1e6,
                self.filter,
            )?;
        }
        Ok(())
    }
}

/// Wall times of one pass pair over the synthetic stream.
struct Timing {
    /// Full pass (predict + correct), seconds.
    wall: f64,
    /// Predict-only pass, seconds.
    predict_wall: f64,
    /// Fastest block of the full / predict-only pass, seconds per measurement (robust to
    /// other processes sharing the core).
    best_full: f64,
    best_predict: f64,
    p_end: StateCovariance,
}

impl Timing {
    /// Measurements/s of the fastest full block (of the whole pass when no block was full).
    fn best_full_per_s(&self, n: f64) -> f64 {
        if self.best_full < f64::MAX {
            1.0 / self.best_full
        } else {
            n / self.wall
        }
    }
}

/// Runs the stream through `f` twice: predict + correct, then (`predict_pass`) predict only.
fn time_filter<F: Filter>(mut make: impl FnMut() -> F, n: u64, predict_pass: bool) -> Timing {
    let mut passes = [0.0f64; 2];
    let mut best = [f64::MAX; 2];
    let mut p_end = StateCovariance::zeros();
    let n_passes = if predict_pass { 2 } else { 1 };
    for (pass, wall) in passes.iter_mut().enumerate().take(n_passes) {
        let mut stream = SyntheticStream::default();
        let dt = stream.step_s();
        let mut f = make();
        let (_, first) = stream.next_measurement();
        let (x, p) = initialize_from(first, f.state(), f.covariance());
        f.reset_to(x, p);
        // templates (masks and R) of the two measurement kinds; only z changes per message
        let a = stream.next_measurement().1.clone();
        let b = stream.next_measurement().1.clone();
        let (mut imu, mut odom) = if a.mask[ROLL] { (a, b) } else { (b, a) };
        let mut zs: Vec<(bool, StateVector)> = Vec::with_capacity(BLOCK);
        let mut done = 0u64;
        let mut elapsed = 0.0;
        while done < n {
            zs.clear();
            let k = (n - done).min(BLOCK as u64) as usize;
            for _ in 0..k {
                let (_, m) = stream.next_measurement();
                zs.push((m.mask[ROLL], m.z));
            }
            let start = Instant::now();
            for (is_imu, z) in &zs {
                f.predict(dt, None);
                if pass == 0 {
                    let m = if *is_imu { &mut imu } else { &mut odom };
                    m.z = *z;
                    std::hint::black_box(f.correct(m));
                }
            }
            let e = start.elapsed().as_secs_f64();
            elapsed += e;
            if k == BLOCK {
                best[pass] = best[pass].min(e / k as f64);
            }
            done += k as u64;
        }
        std::hint::black_box(f.state());
        if pass == 0 {
            p_end = *f.covariance();
        }
        *wall = elapsed;
    }
    Timing {
        wall: passes[0],
        predict_wall: passes[1],
        best_full: best[0],
        best_predict: best[1],
        p_end,
    }
}

/// The EKF or the UKF on the synthetic stream (the EKF then the dense baseline).
fn time_rl(kind: FilterKind, n: u64) -> Result<BenchReport, BenchError> {
    let cfg = FilterConfig::default();
    let noise = ProcessNoise::new(cfg.process_noise_covariance, false);
    let x0 = StateVector::zeros();
    let p0 = cfg.initial_estimate_covariance;
    let t = match kind {
        FilterKind::Ekf => time_filter(|| Ekf::new(x0, p0, noise.clone()), n, true),
        FilterKind::Ukf => time_filter(
            || Ukf::new(x0, p0, noise.clone(), UkfParams::default()),
            n,
            true,
        ),
    };
    // the speed baseline, on the same stream, after the filter (EKF only)
    let baseline = (kind == FilterKind::Ekf)
        .then(|| time_filter(|| DenseEkf::new(x0, p0, noise.clone()), n, false));
    if t.p_end.iter().any(|v| !v.is_finite()) {
        return Err(BenchError::NonFinite(kind.name()));
    }
    let nf = n as f64;
    let ns_predict = t.predict_wall / nf * 1e9;
    Ok(BenchReport {
        filter: kind.name(),
        measurements: n,
        wall_s: t.wall,
        ns_per_predict: ns_predict,
        ns_per_correct: (t.wall - t.predict_wall).max(0.0) / nf * 1e9,
        best_block_measurements_per_s: t.best_full_per_s(nf),
        best_block_ns_per_predict: Some(if t.best_predict < f64::MAX {
            t.best_predict * 1e9
        } else {
            ns_predict
        }),
        baseline: baseline.map(|b| Baseline {
            name: "dense_nalgebra_ekf",
            wall_s: b.wall,
            best_block_measurements_per_s: b.best_full_per_s(nf),
        }),
        predict_is: "predict",
    })
}

/// The ESKF on its bench stream: pass 0 the full stream, pass 1 the propagations only.
fn time_eskf(n: u64) -> Result<BenchReport, BenchError> {
    use crate::eskf::ErrCov;
    let stream = crate::eskf::bench_stream::BenchStream::default();
    let mut wall = [0.0f64; 2];
    let mut best = [f64::MAX; 2];
    let mut p_end = ErrCov::zeros();
    for pass in 0..2 {
        let mut f = stream.filter();
        let mut done = 0u64;
        while done < n {
            let k = (n - done).min(BLOCK as u64);
            let start = Instant::now();
            for i in done..done + k {
                if i % 2 == 0 {
                    stream.imu(std::hint::black_box(&mut f));
                } else if pass == 0 {
                    stream.wheel(std::hint::black_box(&mut f));
                }
            }
            let e = start.elapsed().as_secs_f64();
            wall[pass] += e;
            if k == BLOCK as u64 {
                best[pass] = best[pass].min(e / k as f64);
            }
            done += k;
        }
        std::hint::black_box(&f.x);
        if pass == 0 {
            p_end = f.p;
        }
    }
    if p_end.iter().any(|v| !v.is_finite()) {
        return Err(BenchError::NonFinite("eskf"));
    }
    let (n_imu, n_correct) = eskf_counts(n);
    Ok(BenchReport {
        filter: "eskf",
        measurements: n,
        wall_s: wall[0],
        ns_per_predict: wall[1] / n_imu as f64 * 1e9,
        ns_per_correct: if n_correct > 0 {
            (wall[0] - wall[1]).max(0.0) / n_correct as f64 * 1e9
        } else {
            0.0
        },
        best_block_measurements_per_s: if best[0] < f64::MAX {
            1.0 / best[0]
        } else {
            n as f64 / wall[0]
        },
        best_block_ns_per_predict: None,
        baseline: None,
        predict_is: "propagation",
    })
}

/// Of `n` ESKF bench messages (IMU first, then alternating): the IMU samples, and the
/// `correct` calls (two per wheel message).
fn eskf_counts(n: u64) -> (u64, u64) {
    (n.div_ceil(2), 2 * (n / 2))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keys(r: &BenchReport) -> Vec<String> {
        let mut k: Vec<String> = r.to_json().as_object().unwrap().keys().cloned().collect();
        k.sort();
        k
    }

    #[test]
    fn issue31_plain_has_no_kernel_and_says_what_runs_it() {
        let e = Kernel::of(FilterName::Plain).unwrap_err();
        assert_eq!(
            e.to_string(),
            "--filter plain: plain integration has no filter kernel to time (bench times ekf, \
             ukf and eskf; `reckon fuse --filter plain` runs it)"
        );
        assert_eq!(Kernel::of(FilterName::Ukf), Ok(Kernel::Rl(FilterKind::Ukf)));
        assert_eq!(Kernel::of(FilterName::Eskf), Ok(Kernel::Eskf));
        assert_eq!(
            Kernel::Eskf.time(0).unwrap_err().to_string(),
            "--measurements 0: need at least one measurement"
        );
    }

    /// The keys of `reckon bench --json` per filter, as the command printed them before the
    /// timing moved here.
    #[test]
    fn issue31_bench_json_keys_per_filter() {
        let ekf = Kernel::of(FilterName::Ekf).unwrap().time(2500).unwrap();
        assert_eq!(
            keys(&ekf),
            [
                "baseline",
                "baseline_best_block_measurements_per_s",
                "baseline_measurements_per_s",
                "best_block_measurements_per_s",
                "best_block_ns_per_predict",
                "best_block_speedup_vs_dense_ekf",
                "filter",
                "measurements",
                "measurements_per_s",
                "ns_per_correct",
                "ns_per_predict",
                "simd",
                "speedup_vs_dense_ekf",
                "wall_s",
            ]
        );
        let j = ekf.to_json();
        assert_eq!(j["filter"], "ekf");
        assert_eq!(j["baseline"], "dense_nalgebra_ekf");
        assert_eq!(j["measurements"], 2500);
        // throughput is the count over the wall time, the speedup the ratio of the walls
        let b = ekf.baseline.as_ref().unwrap();
        assert_eq!(j["measurements_per_s"], 2500.0 / ekf.wall_s);
        assert_eq!(j["speedup_vs_dense_ekf"], b.wall_s / ekf.wall_s);
        let ukf = Kernel::Rl(FilterKind::Ukf).time(3).unwrap();
        assert_eq!(
            keys(&ukf),
            [
                "best_block_measurements_per_s",
                "best_block_ns_per_predict",
                "filter",
                "measurements",
                "measurements_per_s",
                "ns_per_correct",
                "ns_per_predict",
                "simd",
                "wall_s",
            ]
        );
        // fewer measurements than a block: the best block is the whole pass
        assert_eq!(ukf.best_block_measurements_per_s, 3.0 / ukf.wall_s);
        let eskf = Kernel::Eskf.time(5).unwrap();
        assert_eq!(
            keys(&eskf),
            [
                "best_block_measurements_per_s",
                "filter",
                "measurements",
                "measurements_per_s",
                "ns_per_correct",
                "ns_per_predict",
                "simd",
                "wall_s",
            ]
        );
        assert_eq!(eskf.to_json()["filter"], "eskf");
        assert!(eskf.to_string().contains("ns per propagation"), "{eskf}");
    }

    #[test]
    fn eskf_counts_imu_messages_and_two_corrects_per_wheel_message() {
        // messages 0, 2, 4 are IMU samples; 1 and 3 wheel messages of two corrects each
        assert_eq!(eskf_counts(5), (3, 4));
        assert_eq!(eskf_counts(1), (1, 0));
        assert_eq!(eskf_counts(4), (2, 4));
    }
}
