//! Writes a synthetic drive (100 Hz IMU + 50 Hz wheel odometry) of HOURS hours to an MCAP, then
//! reads and decodes it back, printing the times. Used for the peak-RSS measurement:
//! `/usr/bin/time -v target/release/examples/io_bench HOURS [read-only FILE]`.

use reckon_io::fixtures::synthetic_drive;
use reckon_io::mcap_io::{self, McapCompression, McapWriteOptions, McapWriter};
use std::time::Instant;

/// CPU seconds (user + system) of this process so far, from /proc/self/stat (Linux; 0 elsewhere).
fn cpu_s() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let Some(rest) = stat.rsplit(')').next() else {
        return 0.0;
    };
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11).and_then(|v| v.parse().ok()).unwrap_or(0.0)
        + f.get(12).and_then(|v| v.parse().ok()).unwrap_or(0.0);
    ticks / 100.0
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let hours: f64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(1.0);
    let dir = std::env::temp_dir();
    let path = match args.get(2).map(String::as_str) {
        Some("read-only") => std::path::PathBuf::from(&args[3]),
        _ => {
            let path = dir.join(format!("reckon-io-bench-{hours}h.mcap"));
            let t = Instant::now();
            let compression = match std::env::var("RECKON_MCAP_COMPRESSION").as_deref() {
                Ok("none") => McapCompression::None,
                Ok("lz4") => McapCompression::Lz4,
                _ => McapCompression::Zstd,
            };
            let mut w = McapWriter::create_with(
                &path,
                McapWriteOptions {
                    compression,
                    ..Default::default()
                },
            )?;
            let mut n = 0u64;
            let recs: Vec<_> = if std::env::var_os("RECKON_BENCH_PREGEN").is_some() {
                synthetic_drive(hours * 3600.0, 100.0, 50.0).collect()
            } else {
                Vec::new()
            };
            let t = if recs.is_empty() { t } else { Instant::now() };
            let c0 = cpu_s();
            if recs.is_empty() {
                for r in synthetic_drive(hours * 3600.0, 100.0, 50.0) {
                    w.write(&r)?;
                    n += 1;
                }
            } else {
                for r in &recs {
                    w.write(r)?;
                    n += 1;
                }
            }
            w.finish()?;
            let size = std::fs::metadata(&path)?.len();
            eprintln!(
                "write: {n} messages, {:.1} MB, {:.3} s wall, {:.2} s CPU",
                size as f64 / 1e6,
                t.elapsed().as_secs_f64(),
                cpu_s() - c0
            );
            if std::env::var_os("RECKON_BENCH_WRITE_ONLY").is_some() {
                return Ok(());
            }
            path
        }
    };
    let t = Instant::now();
    let c0 = cpu_s();
    let mut n = 0u64;
    let mut sum = 0.0;
    for r in mcap_io::open(&path)? {
        let r = r?;
        if let reckon_core::msg::Message::Imu(m) = &r.msg {
            sum += m.angular_velocity.z;
        }
        n += 1;
    }
    eprintln!(
        "read+decode: {n} messages, {:.3} s wall, {:.2} s CPU (checksum {sum:.3})",
        t.elapsed().as_secs_f64(),
        cpu_s() - c0
    );
    Ok(())
}
