//! Fixtures shared by the issue 17 tests: a scratch folder, the binary, a small simulated
//! MCAP, a CSV recording folder and its filter config.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn reckon(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_reckon"))
        .args(args)
        .output()
        .expect("run reckon")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A fresh scratch folder for one test.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("reckon-issue17-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Every entry of `dir` (names), sorted: hidden temporaries included.
pub fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// `reckon simulate --scenario straight --duration SECONDS -o DIR/NAME`.
pub fn simulated(dir: &Path, name: &str, seconds: &str) -> PathBuf {
    let p = dir.join(name);
    let o = reckon(&[
        "simulate",
        "--scenario",
        "straight",
        "--duration",
        seconds,
        "-o",
        s(&p),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    p
}

/// A CSV recording folder with one IMU topic (`/imu`, yaw rate 0.1 rad/s) at 100 Hz for
/// `seconds`, then the rows of `extra` (`t` in seconds, as text).
pub fn csv_recording(dir: &Path, name: &str, seconds: u32, extra: &[&str]) -> PathBuf {
    let d = dir.join(name);
    std::fs::create_dir_all(&d).unwrap();
    let mut text = String::from(
        "# topic: /imu\n# type: sensor_msgs/msg/Imu\nt,angular_velocity.z,\
         angular_velocity_covariance.0,angular_velocity_covariance.4,angular_velocity_covariance.8\n",
    );
    for k in 0..=(seconds * 100) {
        text.push_str(&format!("{}.{:02},0.1,1e-4,1e-4,1e-4\n", k / 100, k % 100));
    }
    for t in extra {
        text.push_str(&format!("{t},0.1,1e-4,1e-4,1e-4\n"));
    }
    std::fs::write(d.join("imu.csv"), text).unwrap();
    d
}

/// An rl YAML fusing the yaw rate of `/imu` (plus `extra` lines).
pub fn imu_config(dir: &Path, extra: &str) -> PathBuf {
    let p = dir.join("imu.yaml");
    std::fs::write(
        &p,
        format!(
            "frequency: 30\ntwo_d_mode: true\nimu0: /imu\nimu0_config: [false, false, false, \
             false, false, false, false, false, false, false, false, true, false, false, false]\n\
             {extra}"
        ),
    )
    .unwrap();
    p
}
