//! ESKF core throughput (issue 7: ≥ 1 M measurements/s on one core, all calibration states on).
//!
//! Stream: 100 Hz IMU (one inertial propagation each) and 100 Hz wheel encoders (wheel speed +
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
use nalgebra::Vector3;
use reckon_filter::eskf::{
    CalibrationMask, ErrCov, ErrVec, Eskf, Gate, Geometry, NominalState, ProcessNoise, Propagation,
    WheelReading, idx, measure,
};
use std::hint::black_box;

fn filter() -> Eskf {
    let geometry = Geometry::default();
    let mut p0 = ErrCov::identity() * 1e-4;
    p0[(idx::KL, idx::KL)] = 1e-3;
    let noise = ProcessNoise {
        gyro_noise_density: 1.2e-4,
        accel_noise_density: 6e-4,
        gyro_random_walk: 3.9e-6,
        accel_random_walk: 2e-5,
        gyro_scale_random_walk: 1e-7,
        wheel_scale_random_walk: 1e-6,
        track_random_walk: 1e-6,
        steer_offset_random_walk: 1e-7,
        steer_gain_random_walk: 1e-7,
        sideslip_random_walk: 1e-6,
    };
    let mut x = NominalState::new(geometry.track_m);
    x.v_in_world = Vector3::new(2.0, 0.0, 0.0);
    Eskf::new(
        x,
        p0,
        noise,
        geometry,
        Propagation::Inertial,
        CalibrationMask::all(),
    )
}

fn bench(c: &mut Criterion) {
    let geometry = Geometry::default();
    let (u, w) = (2.0, 0.1);
    let gyro = Vector3::new(0.0, 0.0, w);
    let accel = Vector3::new(0.0, u * w, 9.80665);
    let r = geometry.wheel_radius_m;
    let half = 0.5 * w * geometry.track_m;
    let reading = WheelReading::Encoders {
        rear_left: (u - half) / r,
        rear_right: (u + half) / r,
        front_left: None,
        front_right: None,
        steer: Some((w * geometry.wheelbase_m / u).atan()),
    };
    let (z_u, z_w) = measure::wheel_observables(&geometry, &reading);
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
            f.propagate_inertial(black_box(&gyro), black_box(&accel), 0.01);
            let var = Vector3::new(1e-4, 1e-4, 4e-4);
            let cv = measure::body_velocity(&f.x, &geometry, z_u, gyro.z, &var);
            f.correct(&cv, Gate::OPEN);
            let (v, jv) = measure::wheel_speed(&f.x, &geometry, &reading);
            let cy = measure::wheel_yaw_constraint(&f.x, &geometry, z_w, v, &jv, gyro.z, 1e-3);
            black_box(f.correct(&cy, Gate::OPEN));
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
            f.propagate_inertial(black_box(&gyro), black_box(&accel), 0.01);
            let var = Vector3::new(1e-4, 1e-4, 4e-4);
            let cv = measure::body_velocity(&f.x, &geometry, z_u, gyro.z, &var);
            f.correct(&cv, Gate::OPEN);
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
            |f| {
                let var = Vector3::new(1e-4, 1e-4, 4e-4);
                let cv = measure::body_velocity(&f.x, &geometry, z_u, gyro.z, &var);
                f.correct(&cv, Gate::OPEN)
            },
            criterion::BatchSize::SmallInput,
        )
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
