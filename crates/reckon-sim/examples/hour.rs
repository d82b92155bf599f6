//! Times one hour of driving (warehouse loops) simulated into a counting sink:
//! `cargo run --release -p reckon-sim --example hour`.
fn main() {
    let mut sc = reckon_sim::Scenario::builtin("warehouse-loops").expect("builtin");
    sc.route.laps = Some(100);
    sc.duration_s = Some(3600.0);
    let t0 = std::time::Instant::now();
    let mut n = 0usize;
    let s = reckon_sim::simulate_into(&sc, 1, &mut |_r| n += 1);
    println!(
        "{} records, {:.0} s, {:.0} m simulated in {:.3} s",
        n,
        s.duration_s,
        s.distance_m,
        t0.elapsed().as_secs_f64()
    );
}
