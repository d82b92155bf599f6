//! Criterion benchmarks of the rl EKF and UKF cores on the standard synthetic stream
//! (`reckon_filter::synthetic`): one predict (Δt = 5 ms) plus one masked correct per
//! measurement, alternating 3-value wheel twist and 9-value IMU corrections; and the speed
//! baseline the EKF is measured against, `dense_ekf` (the textbook dense nalgebra EKF of the
//! same model, `reckon_filter::dense_ekf`), on the same stream.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use reckon_filter::FilterConfig;
use reckon_filter::dense_ekf::DenseEkf;
use reckon_filter::ekf::Ekf;
use reckon_filter::filter::Filter;
use reckon_filter::measurement::Measurement;
use reckon_filter::model::ProcessNoise;
use reckon_filter::state::*;
use reckon_filter::synthetic::{SyntheticStream, initialize_from};
use reckon_filter::ukf::{Ukf, UkfParams};
use std::hint::black_box;

const BATCH: usize = 2000;

fn primed<F: Filter>(mut f: F) -> (F, Vec<Measurement>) {
    let mut s = SyntheticStream::default();
    let (_, m) = s.next_measurement();
    let (x, p) = initialize_from(m, f.state(), f.covariance());
    f.reset_to(x, p);
    // run 10 s so the covariance is in its steady state
    for _ in 0..2000 {
        let (_, m) = s.next_measurement();
        f.predict(0.005, None);
        f.correct(m);
    }
    let ms = (0..BATCH).map(|_| s.next_measurement().1.clone()).collect();
    (f, ms)
}

fn bench_filter<F: Filter + Clone>(c: &mut Criterion, name: &str, f: F) {
    let (f, ms) = primed(f);
    let mut g = c.benchmark_group(name);
    g.throughput(Throughput::Elements(BATCH as u64));
    g.bench_function("predict", |b| {
        b.iter_batched_ref(
            || f.clone(),
            |f| {
                for _ in 0..BATCH {
                    f.predict(black_box(0.005), None);
                }
            },
            criterion::BatchSize::SmallInput,
        )
    });
    g.bench_function("predict+correct", |b| {
        b.iter_batched_ref(
            || f.clone(),
            |f| {
                for m in &ms {
                    f.predict(0.005, None);
                    black_box(f.correct(m));
                }
            },
            criterion::BatchSize::SmallInput,
        )
    });
    g.finish();
}

fn benches(c: &mut Criterion) {
    let cfg = FilterConfig::default();
    let q = ProcessNoise::new(cfg.process_noise_covariance, false);
    let p0 = cfg.initial_estimate_covariance;
    bench_filter(c, "ekf", Ekf::new(StateVector::zeros(), p0, q.clone()));
    bench_filter(
        c,
        "dense_ekf",
        DenseEkf::new(StateVector::zeros(), p0, q.clone()),
    );
    bench_filter(
        c,
        "ukf",
        Ukf::new(StateVector::zeros(), p0, q, UkfParams::default()),
    );
}

criterion_group!(rl, benches);
criterion_main!(rl);
