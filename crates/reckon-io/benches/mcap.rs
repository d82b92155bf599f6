//! MCAP throughput on a 1-hour recording of 100 Hz IMU + 50 Hz wheel odometry (540 000
//! messages): read + decode (target ≤ 1 s) and encode + write (zstd level 1, one thread).

use criterion::{Criterion, criterion_group, criterion_main};
use reckon_io::fixtures::synthetic_drive;
use reckon_io::mcap_io::{self, McapWriter};
use std::path::PathBuf;

fn one_hour_file() -> PathBuf {
    let p = std::env::temp_dir().join(format!("reckon-io-bench-{}.mcap", std::process::id()));
    let mut w = McapWriter::create(&p).expect("create");
    for r in synthetic_drive(3600.0, 100.0, 50.0) {
        w.write(&r).expect("write");
    }
    w.finish().expect("finish");
    p
}

fn bench(c: &mut Criterion) {
    let path = one_hour_file();
    let mut g = c.benchmark_group("mcap_1h_imu100_odom50");
    g.sample_size(10);
    g.bench_function("read_decode", |b| {
        b.iter(|| {
            let mut n = 0u64;
            for r in mcap_io::open(&path).expect("open") {
                std::hint::black_box(r.expect("record"));
                n += 1;
            }
            assert_eq!(n, 540_000);
        })
    });
    let recs: Vec<_> = synthetic_drive(3600.0, 100.0, 50.0).collect();
    let out = std::env::temp_dir().join(format!("reckon-io-bench-w-{}.mcap", std::process::id()));
    g.bench_function("encode_write", |b| {
        b.iter(|| {
            let mut w = McapWriter::create(&out).expect("create");
            for r in &recs {
                w.write(r).expect("write");
            }
            w.finish().expect("finish");
        })
    });
    g.finish();
    let _ = std::fs::remove_file(&path);
    let _ = std::fs::remove_file(&out);
}

criterion_group!(benches, bench);
criterion_main!(benches);
