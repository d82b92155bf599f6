//! `reckon inspect` end to end: on the real recordings of the shared data (skipped, saying so,
//! when `RECKON_TEST_DATA` is unset and `../../../shared/data` is absent) and on simulated
//! drives whose truth is known (a gyro delayed by 50 ms).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn data_dir(sub: &str) -> Option<PathBuf> {
    let base = match std::env::var("RECKON_TEST_DATA") {
        Ok(d) => PathBuf::from(d),
        Err(_) => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    let d = base.join(sub);
    if d.exists() {
        Some(d)
    } else {
        eprintln!("skipped: {} not found (set RECKON_TEST_DATA)", d.display());
        None
    }
}

fn reckon(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_reckon"))
        .args(args)
        .output()
        .expect("run reckon")
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("reckon-inspect-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn topic<'a>(v: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    v["topics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["topic"] == name)
        .unwrap_or_else(|| panic!("no topic {name}"))
}

fn field<'a>(t: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    t["fields"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["field"] == name)
        .unwrap_or_else(|| panic!("no field {name}"))
}

fn offset<'a>(v: &'a serde_json::Value, what: &str) -> &'a serde_json::Value {
    v["offsets"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["what"] == what)
        .unwrap_or_else(|| panic!("no offset {what}: {}", v["offsets"]))
}

fn inspect_json(rec: &Path, extra: &[&std::ffi::OsStr]) -> serde_json::Value {
    let mut args: Vec<&std::ffi::OsStr> = vec!["inspect".as_ref(), rec.as_os_str(), "--json".as_ref()];
    args.extend_from_slice(extra);
    common::success_json(&reckon(&args))
}

/// Kingston 2008 (a car: 1 Hz OBD speed without yaw rate, 10 Hz tactical IMU turned −90° in
/// yaw, GPS with multipath). Its README: ~528 s of initial rest, `twist.covariance[35] =
/// 1000`, `base_link → imu_link` yaw −π/2, dozens of fixes more than 15 m off.
#[test]
fn issue30_inspect_kingston_rest_yaw_rate_mount_and_gnss_outliers() {
    let Some(dir) = data_dir("kingston2008") else {
        return;
    };
    let rec = dir.join("recording");
    let tmp = tmpdir("kingston");
    let (toml, yaml) = (tmp.join("eskf.toml"), tmp.join("ekf.yaml"));
    let v = inspect_json(
        &rec,
        &[
            "--emit-config".as_ref(),
            toml.as_os_str(),
            "--emit-rl".as_ref(),
            yaml.as_os_str(),
        ],
    );
    // the initial rest
    let initial = &v["rests"]["initial"];
    let d = initial["duration_s"].as_f64().expect("an initial rest");
    assert!((d - 528.0).abs() <= 5.0, "initial rest {d} s");
    assert!(initial["start_s"].as_f64().unwrap() < 1.0);
    // the odometry has no yaw rate (and says so by its covariance), but a speed
    let odom = topic(&v, "/odometry/wheel");
    let wz = field(odom, "twist.angular.z");
    assert_eq!(wz["verdict"], "not_measured", "{wz}");
    assert_eq!(wz["informative"], false);
    assert_eq!(field(odom, "twist.linear.x")["verdict"], "measured");
    assert_eq!(v["vehicle"]["speed_only_bus"], true);
    // the IMU mount agrees with /tf_static within 2°
    let m = &v["imu_mount"];
    assert!(m["mismatch_deg"].as_f64().unwrap() < 2.0, "{m}");
    assert_eq!(m["agrees"], true);
    assert!((m["tf_rpy_deg"][2].as_f64().unwrap() + 90.0).abs() < 1e-6);
    // the GNSS outliers are counted: more than 15 m off happens dozens of times
    let gate = &v["gnss"]["gate"];
    let outliers = gate["outliers"].as_u64().unwrap();
    let checked = gate["checked"].as_u64().unwrap();
    assert!(outliers >= 24, "{gate}");
    assert!(outliers * 5 < checked, "{gate}");
    // what the filters can estimate: no gyro scale from the wheels, wheel scale from GNSS
    let caps = v["capabilities"].as_array().unwrap();
    let cap = |w: &str| caps.iter().find(|c| c["what"] == w).unwrap().clone();
    assert_eq!(cap("track width")["possible"], false);
    assert_eq!(cap("gyro bias from the initial rest")["possible"], true);
    // the emitted files: the yaw rate is not fused, and fuse takes them as they are
    let cfg: toml::Table = toml::from_str(&std::fs::read_to_string(&toml).unwrap()).unwrap();
    assert_eq!(cfg["eskf"]["sensors"]["wheel_yaw_rate"].as_bool(), Some(false));
    assert_eq!(cfg["eskf"]["calibration"]["track_width"].as_bool(), Some(false));
    let rl = std::fs::read_to_string(&yaml).unwrap();
    assert!(rl.contains("odom0: /odometry/wheel"), "{rl}");
    let est = tmp.join("est.tum");
    for args in [
        vec!["--filter", "eskf", "--config"],
        vec!["--config"],
    ] {
        let file = if args.len() > 1 { &toml } else { &yaml };
        let mut a: Vec<&std::ffi::OsStr> = vec!["fuse".as_ref(), rec.as_os_str()];
        a.extend(args.iter().map(|s| std::ffi::OsStr::new(*s)));
        a.extend([file.as_os_str(), "-o".as_ref(), est.as_os_str()]);
        common::assert_success(&reckon(&a));
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

/// A simulated drive written as MCAP, the IMU's stamps (header and log time) moved by
/// `imu_delay_s`.
fn simulated_drive(name: &str, imu_delay_s: f64) -> PathBuf {
    let mut scenario = reckon_sim::Scenario::builtin("thesis-route").expect("built-in");
    scenario.duration_s = Some(120.0);
    let sim = reckon_sim::simulate(&scenario, 11);
    let shift = (imu_delay_s * 1e9).round() as i64;
    let mut records: Vec<reckon_core::msg::Record> = sim
        .records
        .into_iter()
        .map(|mut r| {
            if let reckon_core::msg::Message::Imu(m) = &mut r.msg {
                m.header.stamp_ns += shift;
                r.log_time_ns += shift;
            }
            r
        })
        .collect();
    records.sort_by_key(|r| r.log_time_ns);
    let path = tmpdir(name).join("drive.mcap");
    let mut w = reckon_io::McapWriter::create(&path).unwrap();
    w.write_all(&records).unwrap();
    w.finish().unwrap();
    path
}

/// The gyro 50 ms late against the wheel odometry: inspect measures 50 ± 10 ms from the yaw
/// rates; the same drive without the delay measures 0 ± 10 ms.
#[test]
fn issue30_inspect_measures_a_50ms_gyro_delay() {
    for (delay, name) in [(0.05, "delayed"), (0.0, "aligned")] {
        let rec = simulated_drive(name, delay);
        let v = inspect_json(&rec, &[]);
        let o = offset(&v, "yaw rate: gyro against the wheels");
        let lag = o["lag_ms"].as_f64().unwrap_or_else(|| panic!("{o}"));
        assert!((lag - delay * 1e3).abs() <= 10.0, "{name}: {o}");
        assert_eq!(o["reliable"], true, "{o}");
        // a simulated Ackermann car with wheel yaw rate: not a speed-only bus
        assert_eq!(v["vehicle"]["speed_only_bus"], false);
        let _ = std::fs::remove_dir_all(rec.parent().unwrap());
    }
}
