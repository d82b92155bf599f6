//! Issue 3 "done when": a 1-hour static `cheap` and `industrial` IMU has an Allan deviation
//! at τ = 1 s that matches the configured noise density, and a flat minimum that matches the
//! bias instability (min ADEV = 0.664·B, IEEE 952), both within 15 %.
//!
//! The IMU error model is driven directly with the static truth (the same code the
//! simulator runs for every IMU sample); the Allan variance is averaged over the three axes.

use nalgebra::Vector3;
use rand::SeedableRng;
use reckon_sim::allan::{allan_deviation, log_cluster_sizes};
use reckon_sim::imu::{ImuModel, ImuSpec};

fn check(profile: &str, seed: u64) {
    let spec = ImuSpec::profile(profile).expect("profile");
    let rate = spec.rate_hz;
    let n = (3600.0 * rate) as usize;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let mut imu = ImuModel::new(spec.clone(), &mut rng);
    let w_true = Vector3::zeros();
    let f_true = Vector3::new(0.0, 0.0, spec.gravity_mps2);
    let mut gyro = (0..3)
        .map(|_| Vec::with_capacity(n))
        .collect::<Vec<Vec<f64>>>();
    let mut accel = (0..3)
        .map(|_| Vec::with_capacity(n))
        .collect::<Vec<Vec<f64>>>();
    for _ in 0..n {
        let s = imu.sample(&w_true, &f_true, 0.0, &mut rng);
        for a in 0..3 {
            gyro[a].push(s.angular_velocity[a]);
            accel[a].push(s.linear_acceleration[a]);
        }
    }
    // τ from 1 s to 360 s (T/10), 10 per decade
    let ms: Vec<usize> = log_cluster_sizes(n / 10, 10)
        .into_iter()
        .filter(|m| *m >= rate as usize)
        .collect();
    for (name, data, e) in [("gyro", &gyro, spec.gyro), ("accel", &accel, spec.accel)] {
        let per_axis: Vec<Vec<(f64, f64)>> =
            data.iter().map(|x| allan_deviation(x, rate, &ms)).collect();
        let adev: Vec<(f64, f64)> = (0..per_axis[0].len())
            .map(|i| {
                let avar: f64 = per_axis.iter().map(|a| a[i].1 * a[i].1).sum::<f64>() / 3.0;
                (per_axis[0][i].0, avar.sqrt())
            })
            .collect();
        let at1 = adev
            .iter()
            .find(|(t, _)| (*t - 1.0).abs() < 1e-9)
            .expect("τ = 1 s")
            .1;
        let nd = e.noise_density;
        assert!(
            (at1 / nd - 1.0).abs() < 0.15,
            "{profile} {name}: ADEV(1 s) = {at1:.4e}, noise density {nd:.4e}"
        );
        let (tau_min, min) = adev
            .iter()
            .copied()
            .fold((0.0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
        let expect = 0.664 * e.bias_instability;
        assert!(
            (min / expect - 1.0).abs() < 0.15,
            "{profile} {name}: min ADEV {min:.4e} at τ = {tau_min:.0} s, 0.664·B = {expect:.4e}"
        );
        eprintln!(
            "{profile} {name}: ADEV(1 s)/N = {:.3}, min ADEV/(0.664 B) = {:.3} at τ = {tau_min:.0} s",
            at1 / nd,
            min / expect
        );
    }
}

#[test]
fn allan_deviation_of_static_cheap_imu_matches_datasheet() {
    check("cheap", 11);
}

#[test]
fn allan_deviation_of_static_industrial_imu_matches_datasheet() {
    check("industrial", 12);
}
