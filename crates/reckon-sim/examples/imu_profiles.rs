//! Prints the model Allan-deviation figures of each IMU profile:
//! `cargo run -p reckon-sim --example imu_profiles`.
use reckon_sim::imu::ImuSpec;

fn main() {
    for p in ["cheap", "industrial", "tactical"] {
        let s = ImuSpec::profile(p).expect("profile");
        for (name, e) in [("gyro", s.gyro), ("accel", s.accel)] {
            let sigma = e.gauss_markov_sigma(s.rate_hz);
            let (min, tau) = e.model_adev_min(sigma, s.rate_hz);
            let (min0, tau0) = e.model_adev_min(0.0, s.rate_hz);
            println!(
                "{p:10} {name:5} N={:.3e} B={:.3e} σ_GM={:.3e} ({:.2}·B) min ADEV={:.3e} (0.664B={:.3e}) at τ={:.0} s; without GM {:.3e} at {:.0} s; ADEV(1 s)={:.3e}",
                e.noise_density,
                e.bias_instability,
                sigma,
                sigma / e.bias_instability,
                min,
                0.664 * e.bias_instability,
                tau,
                min0,
                tau0,
                e.model_avar(1.0, sigma, s.rate_hz).sqrt()
            );
        }
    }
}
