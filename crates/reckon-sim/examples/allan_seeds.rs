//! Spread of the 1-hour Allan figures over seeds: `cargo run --release -p reckon-sim --example allan_seeds -- PROFILE N`.
use nalgebra::Vector3;
use rand::SeedableRng;
use reckon_sim::allan::{allan_deviation, log_cluster_sizes};
use reckon_sim::imu::{ImuModel, ImuSpec};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let profile = args.get(1).map(String::as_str).unwrap_or("industrial");
    let seeds: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(20);
    let spec = ImuSpec::profile(profile).expect("profile");
    let rate = spec.rate_hz;
    let n = (3600.0 * rate) as usize;
    let ms: Vec<usize> = log_cluster_sizes(n / 10, 10)
        .into_iter()
        .filter(|m| *m >= rate as usize)
        .collect();
    for seed in 0..seeds {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        let mut imu = ImuModel::new(spec.clone(), &mut rng);
        let f = Vector3::new(0.0, 0.0, spec.gravity_mps2);
        let mut g = (0..3)
            .map(|_| Vec::with_capacity(n))
            .collect::<Vec<Vec<f64>>>();
        let mut a = (0..3)
            .map(|_| Vec::with_capacity(n))
            .collect::<Vec<Vec<f64>>>();
        for _ in 0..n {
            let s = imu.sample(&Vector3::zeros(), &f, 0.0, &mut rng);
            for k in 0..3 {
                g[k].push(s.angular_velocity[k]);
                a[k].push(s.linear_acceleration[k]);
            }
        }
        let mut line = format!("seed {seed:2}");
        for (data, e) in [(&g, spec.gyro), (&a, spec.accel)] {
            let per: Vec<Vec<(f64, f64)>> =
                data.iter().map(|x| allan_deviation(x, rate, &ms)).collect();
            let adev: Vec<(f64, f64)> = (0..per[0].len())
                .map(|i| {
                    (
                        per[0][i].0,
                        (per.iter().map(|p| p[i].1 * p[i].1).sum::<f64>() / 3.0).sqrt(),
                    )
                })
                .collect();
            let min = adev.iter().map(|x| x.1).fold(f64::INFINITY, f64::min);
            line += &format!(
                "  adev1/N {:.3} min/(0.664B) {:.3}",
                adev[0].1 / e.noise_density,
                min / (0.664 * e.bias_instability)
            );
        }
        println!("{line}");
    }
}
