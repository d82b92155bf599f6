//! `reckon bench`: filter-core throughput on the standard synthetic stream (in memory).
//!
//! Stream (`reckon_filter::synthetic`): 100 Hz wheel twist (vx, vy, vyaw) and 100 Hz IMU
//! (roll, pitch, yaw, rates, accelerations) 5 ms apart, diagonal R; each measurement is one
//! predict (Δt = 5 ms) and one masked correct. Measurements are generated in blocks outside
//! the timed region. `ns_per_predict` comes from a second, predict-only pass over the same
//! stream; `ns_per_correct` is the rest of the full pass divided by the measurement count.
//! `best_block_*` report the fastest 1024-measurement block, which is what the core does when
//! no other process shares its CPU (the totals include any such interference).
//!
//! `--filter ekf` also runs the speed baseline, `reckon_filter::dense_ekf` (the textbook dense
//! `nalgebra` EKF of the same model: full `F·P·Fᵀ`, full-matrix Joseph update), on the same
//! stream in the same process, and reports the EKF's throughput as a multiple of it
//! (`speedup_vs_dense_ekf`, and `best_block_speedup_vs_dense_ekf` from the best blocks).

use anyhow::bail;
use reckon_filter::dense_ekf::DenseEkf;
use reckon_filter::ekf::Ekf;
use reckon_filter::filter::Filter;
use reckon_filter::model::ProcessNoise;
use reckon_filter::state::*;
use reckon_filter::synthetic::{SyntheticStream, initialize_from};
use reckon_filter::ukf::{Ukf, UkfParams};
use reckon_filter::{FilterConfig, FilterKind};
use std::time::Instant;

use crate::fusion::{Core, FilterName};

/// Measure filter-core throughput (measurements/s, ns per predict and correct).
#[derive(clap::Args)]
pub(crate) struct Args {
    /// Filter: ekf, ukf or eskf.
    #[arg(long, default_value_t = FilterName::Ekf)]
    pub(crate) filter: FilterName,
    /// Number of measurements to process.
    #[arg(long, default_value_t = 1_000_000)]
    pub(crate) measurements: u64,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub(crate) json: bool,
}

const BLOCK: usize = 1024;

/// Wall times of one benchmark run.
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

pub(crate) fn run(args: Args) -> anyhow::Result<()> {
    if args.measurements == 0 {
        bail!("--measurements 0: need at least one measurement");
    }
    if args.measurements > crate::limits::MAX_BENCH_MEASUREMENTS {
        bail!(
            "--measurements {}: at most {} (the default 1000000 takes about a second)",
            args.measurements,
            crate::limits::MAX_BENCH_MEASUREMENTS
        );
    }
    let kind = match args.filter.core() {
        Core::Eskf => return run_eskf(&args),
        Core::Rl(kind) => kind,
        Core::Integration => bail!(
            "--filter plain: plain integration has no filter kernel to time (bench times ekf, ukf \
             and eskf; `reckon fuse --filter plain` runs it)"
        ),
    };
    if cfg!(debug_assertions) {
        eprintln!("reckon bench: warning: this is a debug build; build with --release to measure");
    }
    let cfg = FilterConfig::default();
    let noise = ProcessNoise::new(cfg.process_noise_covariance, false);
    let x0 = StateVector::zeros();
    let p0 = cfg.initial_estimate_covariance;
    let n = args.measurements;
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
    let (wall, predict_wall) = (t.wall, t.predict_wall);
    if t.p_end.iter().any(|v| !v.is_finite()) {
        return Err(crate::cmd::Internal(format!(
            "{} covariance went non-finite in the benchmark",
            kind.name()
        ))
        .into());
    }
    let nf = n as f64;
    let ns_predict = predict_wall / nf * 1e9;
    let ns_correct = ((wall - predict_wall).max(0.0)) / nf * 1e9;
    let best_full = |t: &Timing| {
        if t.best_full < f64::MAX {
            1.0 / t.best_full
        } else {
            nf / t.wall
        }
    };
    let mut out = serde_json::json!({
        "filter": kind.name(),
        "simd": reckon_filter::simd_backend(),
        "measurements": n,
        "wall_s": wall,
        "measurements_per_s": nf / wall,
        "ns_per_predict": ns_predict,
        "ns_per_correct": ns_correct,
        "best_block_measurements_per_s": best_full(&t),
        "best_block_ns_per_predict": if t.best_predict < f64::MAX { t.best_predict * 1e9 } else { ns_predict },
    });
    if let Some(b) = &baseline {
        out["baseline"] = "dense_nalgebra_ekf".into();
        out["baseline_measurements_per_s"] = (nf / b.wall).into();
        out["baseline_best_block_measurements_per_s"] = best_full(b).into();
        out["speedup_vs_dense_ekf"] = (b.wall / wall).into();
        out["best_block_speedup_vs_dense_ekf"] = (best_full(&t) / best_full(b)).into();
    }
    if args.json {
        crate::stdout::println(&serde_json::to_string(&out)?)?;
    } else {
        eprintln!(
            "{}: {} measurements in {:.3} s = {:.3} M measurements/s ({:.0} ns per predict, {:.0} ns per correct)",
            kind.name(),
            n,
            wall,
            nf / wall / 1e6,
            ns_predict,
            ns_correct
        );
        if let Some(b) = &baseline {
            eprintln!(
                "dense nalgebra EKF baseline: {:.3} M measurements/s; {} is {:.2}× it (best blocks: {:.2}×)",
                nf / b.wall / 1e6,
                kind.name(),
                b.wall / wall,
                best_full(&t) / best_full(b)
            );
        }
    }
    Ok(())
}

/// `--filter eskf`: the ESKF core on the stream of its criterion bench
/// (`reckon-filter/benches/eskf.rs`, issue 7): messages alternate between a 100 Hz IMU sample
/// (one inertial propagation) and a 100 Hz wheel-encoder message (wheel speed + non-holonomic
/// constraints, 3 rows, then the wheel yaw rate against the gyro, 1 row), every calibration
/// state on, on a 20 m circle (2 m/s, 0.1 rad/s). `ns_per_predict` is per IMU message (from a
/// propagate-only pass), `ns_per_correct` per `correct` call (two per wheel message).
fn run_eskf(args: &Args) -> anyhow::Result<()> {
    use reckon_filter::eskf::ErrCov;
    let stream = reckon_filter::eskf::bench_stream::BenchStream::default();
    let n = args.measurements;
    // pass 0: full stream; pass 1: propagations only.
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
        return Err(crate::cmd::Internal(
            "eskf covariance went non-finite in the benchmark".into(),
        )
        .into());
    }
    let nf = n as f64;
    let n_imu = n.div_ceil(2) as f64;
    let n_correct = (2 * (n / 2)) as f64;
    let ns_predict = wall[1] / n_imu * 1e9;
    let ns_correct = if n_correct > 0.0 {
        (wall[0] - wall[1]).max(0.0) / n_correct * 1e9
    } else {
        0.0
    };
    let out = serde_json::json!({
        "filter": "eskf",
        "simd": reckon_filter::simd_backend(),
        "measurements": n,
        "wall_s": wall[0],
        "measurements_per_s": nf / wall[0],
        "ns_per_predict": ns_predict,
        "ns_per_correct": ns_correct,
        "best_block_measurements_per_s": if best[0] < f64::MAX { 1.0 / best[0] } else { nf / wall[0] },
    });
    if args.json {
        crate::stdout::println(&serde_json::to_string(&out)?)?;
    } else {
        eprintln!(
            "eskf: {} measurements in {:.3} s = {:.3} M measurements/s ({:.0} ns per propagation, {:.0} ns per correct)",
            n,
            wall[0],
            nf / wall[0] / 1e6,
            ns_predict,
            ns_correct
        );
    }
    Ok(())
}
