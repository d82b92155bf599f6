//! Issue 3 benchmark: one hour of driving (100 Hz IMU, 50 Hz encoders and steering, 60 Hz
//! truth, 20 Hz cmd_vel) simulated, and simulated + written to MCAP (zstd) — target ≤ 2 s
//! release on one core. `cargo bench -p reckon-sim --bench hour`.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn hour_scenario() -> reckon_sim::Scenario {
    let mut sc = reckon_sim::Scenario::builtin("warehouse-loops").expect("built-in");
    sc.route.laps = Some(100);
    sc.duration_s = Some(3600.0);
    sc
}

fn bench(c: &mut Criterion) {
    let sc = hour_scenario();
    let mut g = c.benchmark_group("one_hour");
    g.sample_size(10);
    g.bench_function("simulate", |b| {
        b.iter(|| {
            let mut n = 0usize;
            reckon_sim::simulate_into(black_box(&sc), 1, &mut |r| {
                n += black_box(&r).log_time_ns as usize & 1;
            });
            n
        })
    });
    let path = std::env::temp_dir().join(format!("reckon-sim-bench-{}.mcap", std::process::id()));
    g.bench_function("simulate_and_write_mcap", |b| {
        b.iter(|| {
            let mut w = reckon_io::McapWriter::create(&path).expect("create");
            reckon_sim::simulate_into(black_box(&sc), 1, &mut |r| {
                w.write(&r).expect("write");
            });
            w.finish().expect("finish");
        })
    });
    g.finish();
    let _ = std::fs::remove_file(&path);
}

criterion_group!(benches, bench);
criterion_main!(benches);
