//! ESKF core throughput (issue 7: ≥ 1 M measurements/s on one core, all calibration states on).
//!
//! Stream ([`BenchStream`], shared with `reckon bench --filter eskf`): 100 Hz IMU (one inertial propagation each) and 100 Hz wheel encoders (wheel speed +
//! non-holonomic constraints, 3 rows, and the wheel yaw rate against the gyro, 1 row), on a
//! 20 m circle. One iteration = 2 measurements (one IMU message, one wheel message).
//!
//! `imu_plus_wheel_all_calibration` is the issue-7 target. It simplifies what
//! `eskf::node` does per message: the node's wheel-yaw row uses the inertial body speed
//! `(Rᵀv)_x` (Jacobian on δv, δθ) rather than the wheel speed, and with steering calibration
//! on it also applies the steering yaw rate against the gyro (a third, 1-row update); it may
//! add a roll/pitch update per IMU message when orientation is configured, and does NIS
//! bookkeeping. `node_like_imu_plus_wheel_all_calibration` runs the node's three wheel
//! updates (still 2 messages per iteration) for comparison.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use reckon_filter::eskf::bench_stream::BenchStream;
use reckon_filter::eskf::{ErrVec, Gate, idx, measure};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let s = BenchStream::default();
    let (geometry, gyro, accel, reading, z_w) = (s.geometry, s.gyro, s.accel, s.reading, s.z_w);
    let filter = || s.filter();
    let mut g = c.benchmark_group("eskf");
    g.throughput(Throughput::Elements(2));
    let mut f = filter();
    let mut k = 0u64;
    g.bench_function("imu_plus_wheel_all_calibration", |b| {
        b.iter(|| {
            k += 1;
            if k.is_multiple_of(100_000) {
                f = filter();
            }
            s.imu(black_box(&mut f));
            s.wheel(black_box(&mut f));
        })
    });
    let mut f = filter();
    let mut k = 0u64;
    g.bench_function("node_like_imu_plus_wheel_all_calibration", |b| {
        b.iter(|| {
            k += 1;
            if k.is_multiple_of(100_000) {
                f = filter();
            }
            s.imu(black_box(&mut f));
            s.wheel_velocity(&mut f);
            // As eskf::node (inertial): body speed (Rᵀv)_x with its δv, δθ Jacobian.
            let rt = f.x.rotation().transpose();
            let vb = f.x.v_in_base();
            let hv = reckon_core::so3::hat(&vb);
            let mut jv = ErrVec::zeros();
            for i in 0..3 {
                jv[idx::V + i] = rt[(0, i)];
                jv[idx::TH + i] = hv[(0, i)];
            }
            let cy = measure::wheel_yaw_constraint(&f.x, &geometry, z_w, vb.x, &jv, gyro.z, 1e-3);
            f.correct(&cy, Gate::OPEN);
            if let Some((w, jw)) = measure::wheel_yaw_rates(&f.x, &geometry, &reading)[1] {
                let cs = measure::yaw_rate_consistency(&f.x, gyro.z, w, &jw, 1e-3);
                black_box(f.correct(&cs, Gate::OPEN));
            }
        })
    });
    let mut f = filter();
    g.throughput(Throughput::Elements(1));
    g.bench_function("predict_inertial", |b| {
        b.iter(|| f.propagate_inertial(black_box(&gyro), black_box(&accel), 0.01))
    });
    let f0 = filter();
    g.bench_function("correct_wheel_velocity_3", |b| {
        b.iter_batched_ref(
            || f0.clone(),
            |f| s.wheel_velocity(f),
            criterion::BatchSize::SmallInput,
        )
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
