//! `fuse --read-ahead` decodes the recording on a second thread while the filter runs: the
//! outputs must be byte for byte those of the plain replay (issue 16's eleventh stop).

use std::path::{Path, PathBuf};
use std::process::Command;

fn reckon(args: &[&str]) -> Vec<u8> {
    let out = Command::new(env!("CARGO_BIN_EXE_reckon"))
        .args(args)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "reckon {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("reckon-read-ahead-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// `fuse ARGS -o FILE --json` with and without `--read-ahead`: (stdout, file) of each.
fn both(input: &Path, args: &[&str], ext: &str) -> [(Vec<u8>, Vec<u8>); 2] {
    [false, true].map(|ahead| {
        let out = tmp(&format!(
            "est-{ahead}-{}.{ext}",
            args.join("_").replace('/', "-")
        ));
        let mut a = vec!["fuse", input.to_str().unwrap()];
        a.extend_from_slice(args);
        a.extend_from_slice(&["--json", "-o", out.to_str().unwrap()]);
        if ahead {
            a.push("--read-ahead");
        }
        let stdout = reckon(&a);
        (stdout, std::fs::read(&out).unwrap())
    })
}

#[test]
fn issue16_read_ahead_changes_no_byte_of_fuse() {
    // 120 s of the default drive: 12 000 IMU and 6 000 odometry records, many batches of 1024
    let rec = tmp("drive.mcap");
    reckon(&["simulate", "--duration", "120", "-o", rec.to_str().unwrap()]);
    for (args, ext) in [
        (&["--sensors", "wheel+imu"][..], "tum"),
        (&["--sensors", "wheel+imu", "--filter", "ukf"][..], "csv"),
        (&["--sensors", "wheel+imu", "--filter", "eskf"][..], "tum"),
    ] {
        let [plain, ahead] = both(&rec, args, ext);
        assert!(plain.1.len() > 100_000, "{args:?}: {} bytes", plain.1.len());
        assert!(plain == ahead, "{args:?}: outputs differ");
    }
}

#[test]
fn issue16_read_ahead_changes_no_byte_on_the_husky_bag() {
    let Ok(data) = std::env::var("RECKON_TEST_DATA") else {
        eprintln!("RECKON_TEST_DATA unset: skipped");
        return;
    };
    let d = Path::new(&data).join("robot_localization");
    let bag = d.join("test1.bag");
    if !bag.exists() {
        eprintln!("{} absent: skipped", bag.display());
        return;
    }
    let cfg = d.join("ekf_bag1.yaml");
    let [plain, ahead] = both(&bag, &["--config", cfg.to_str().unwrap()], "tum");
    assert!(plain == ahead, "Husky EKF outputs differ");
}
