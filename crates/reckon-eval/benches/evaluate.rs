//! Throughput of the per-run metrics the study calls: `evaluate`, `drift_at`, `anees` on a
//! 120 s run at 100 Hz (12 001 poses, with covariance). Target: ~100 runs in well under 1 s.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion};
use reckon_eval::{EvalOptions, NeesState, Trajectory, anees, associated, drift_at, evaluate};
use std::hint::black_box;

fn run_pair() -> (Trajectory, Trajectory) {
    let n = 12_001;
    let stamps: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
    let pose = |t: f64, err: f64| {
        let yaw = 0.05 * t;
        Isometry3::from_parts(
            Translation3::new(20.0 * yaw.sin() + err, 20.0 * (1.0 - yaw.cos()), 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw + 0.1 * err),
        )
    };
    let truth = Trajectory::new(
        stamps.clone(),
        stamps.iter().map(|&t| pose(t, 0.0)).collect(),
    )
    .unwrap();
    let mut est = Trajectory::new(
        stamps.iter().map(|t| t + 0.001).collect(),
        stamps.iter().map(|&t| pose(t, 0.002 * t)).collect(),
    )
    .unwrap();
    est.pose_covariance = Some(vec![
        reckon_eval::PositionYawCovariance::from_pose6(
            &(Matrix6::identity() * 0.04)
        );
        n
    ]);
    (est, truth)
}

fn bench(c: &mut Criterion) {
    let (est, truth) = run_pair();
    let opts = EvalOptions {
        segment_lengths_m: vec![10.0, 50.0],
        ..Default::default()
    };
    c.bench_function("evaluate 120 s @ 100 Hz", |b| {
        b.iter(|| evaluate(black_box(&est), black_box(&truth), &opts).unwrap())
    });
    c.bench_function("drift_at 5/30/60 s, 120 s @ 100 Hz", |b| {
        b.iter(|| drift_at(black_box(&est), black_box(&truth), 0.0, &[5.0, 30.0, 60.0]))
    });
    let (e, t) = associated(&est, &truth, &Default::default());
    c.bench_function("anees 120 s @ 100 Hz (associated)", |b| {
        b.iter(|| anees(black_box(&e), black_box(&t), NeesState::Xy))
    });
    c.bench_function("parts: associated", |b| {
        b.iter(|| associated(black_box(&est), &truth, &Default::default()))
    });
    c.bench_function("parts: ape", |b| {
        b.iter(|| reckon_eval::metrics::ape_errors(&e, &t, Default::default()))
    });
    let v = reckon_eval::metrics::ape_errors(&e, &t, Default::default()).unwrap();
    c.bench_function("parts: stats", |b| {
        b.iter(|| reckon_eval::stats(black_box(&v)))
    });
    c.bench_function("parts: rpe", |b| {
        b.iter(|| reckon_eval::metrics::rpe_errors(&e, &t, Default::default(), &Default::default()))
    });
    c.bench_function("parts: segments", |b| {
        b.iter(|| {
            reckon_eval::kitti::segment_errors(
                &e,
                &t,
                &reckon_eval::kitti::SegmentOptions {
                    lengths_m: vec![10.0, 50.0],
                    step: 10,
                },
            )
        })
    });
    c.bench_function("parts: heading", |b| {
        b.iter(|| reckon_eval::drift::heading_errors(&e, &t))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
