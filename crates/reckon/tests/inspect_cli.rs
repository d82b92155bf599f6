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
    let mut args: Vec<&std::ffi::OsStr> =
        vec!["inspect".as_ref(), rec.as_os_str(), "--json".as_ref()];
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
    // from the IMU's first sample, 1.09 s after the first record
    assert!(initial["start_s"].as_f64().unwrap() < 2.0, "{initial}");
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
    assert_eq!(
        cfg["eskf"]["sensors"]["wheel_yaw_rate"].as_bool(),
        Some(false)
    );
    assert_eq!(
        cfg["eskf"]["calibration"]["track_width"].as_bool(),
        Some(false)
    );
    let rl = std::fs::read_to_string(&yaml).unwrap();
    assert!(rl.contains("odom0: /odometry/wheel"), "{rl}");
    // nothing fused measures acceleration: constant velocity (ax ay az without process noise),
    // the other states with rl's defaults
    let q = reckon_filter::FilterConfig::from_rl_yaml_node(&rl, None)
        .unwrap()
        .config
        .process_noise_covariance;
    assert_eq!((q[(12, 12)], q[(13, 13)], q[(14, 14)]), (0.0, 0.0, 0.0));
    assert_eq!((q[(0, 0)], q[(6, 6)], q[(11, 11)]), (0.05, 0.025, 0.02));
    let est = tmp.join("est.tum");
    for args in [vec!["--filter", "eskf", "--config"], vec!["--config"]] {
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
    scenario.duration_s = Some(300.0);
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

/// The gyro 50 ms late against the wheel odometry: inspect measures 50 ± 10 ms more than on
/// the same drive without the delay, where it measures 0 ± 20 ms (the simulated odometry's
/// yaw rate is the mean over its last 20 ms interval, stamped at its end, so it is itself
/// about 10 ms late against the gyro).
#[test]
fn issue30_inspect_measures_a_50ms_gyro_delay() {
    let mut lags = Vec::new();
    for (delay, name) in [(0.05, "delayed"), (0.0, "aligned")] {
        let rec = simulated_drive(name, delay);
        let v = inspect_json(&rec, &[]);
        let o = offset(&v, "yaw rate: gyro against the wheels");
        let lag = o["lag_ms"].as_f64().unwrap_or_else(|| panic!("{o}"));
        assert_eq!(o["reliable"], true, "{o}");
        lags.push(lag);
        // a simulated Ackermann car with wheel yaw rate: not a speed-only bus
        assert_eq!(v["vehicle"]["speed_only_bus"], false);
        let _ = std::fs::remove_dir_all(rec.parent().unwrap());
    }
    assert!(lags[1].abs() <= 20.0, "{lags:?}");
    assert!((lags[0] - lags[1] - 50.0).abs() <= 10.0, "{lags:?}");
    assert!((lags[0] - 50.0).abs() <= 20.0, "{lags:?}");
}

/// On a simulated drive (wheel yaw rate measured, no GNSS, a start at rest) the emitted files
/// fuse the wheel yaw rate, calibrate the track against it, freeze the wheel scale (no GNSS)
/// and load in `fuse` as they are.
#[test]
fn issue30_inspect_emits_files_fuse_takes_on_a_simulated_drive() {
    let rec = simulated_drive("emit", 0.0);
    let dir = rec.parent().unwrap().to_path_buf();
    let (toml, yaml) = (dir.join("eskf.toml"), dir.join("ekf.yaml"));
    let v = inspect_json(
        &rec,
        &[
            "--emit-config".as_ref(),
            toml.as_os_str(),
            "--emit-rl".as_ref(),
            yaml.as_os_str(),
        ],
    );
    assert_eq!(
        field(topic(&v, "/odometry/wheel"), "twist.angular.z")["verdict"],
        "measured"
    );
    let cfg: toml::Table = toml::from_str(&std::fs::read_to_string(&toml).unwrap()).unwrap();
    let e = &cfg["eskf"];
    assert_eq!(e["sensors"]["wheel_yaw_rate"].as_bool(), Some(true));
    assert_eq!(e["calibration"]["track_width"].as_bool(), Some(true));
    let gnss = v["gnss"].is_object();
    assert_eq!(e["sensors"]["gnss"].as_bool(), Some(gnss));
    let rl = std::fs::read_to_string(&yaml).unwrap();
    assert!(
        rl.contains("odom0: /odometry/wheel") && rl.contains("imu0: /imu"),
        "{rl}"
    );
    let est = dir.join("est.tum");
    for a in [
        vec!["--filter", "eskf", "--config", toml.to_str().unwrap()],
        vec!["--config", yaml.to_str().unwrap()],
    ] {
        let mut args: Vec<&std::ffi::OsStr> = vec!["fuse".as_ref(), rec.as_os_str()];
        args.extend(a.iter().map(std::ffi::OsStr::new));
        args.extend(["-o".as_ref(), est.as_os_str()]);
        common::assert_success(&reckon(&args));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

const HUSKY_TF: &str = "base_link imu_link 0 -0.3 0.52 1.570796327 0 -1.570796327";

/// The Husky bag (robot_localization's test1.bag; its README): the IMU is recorded 26 ms
/// after its stamps, the fixes are SBAS (status 1), the IMU mount is roll +90° (gravity on
/// the IMU's y axis) and must be given with --tf, the wheel odometry measures the yaw rate.
#[test]
fn issue30_inspect_husky_bag() {
    let Some(dir) = data_dir("robot_localization") else {
        return;
    };
    let bag = dir.join("test1.bag");
    // without the mount: inspect says what gravity shows
    let v = inspect_json(&bag, &[]);
    let m = &v["imu_mount"];
    assert!(m["tf_rpy_deg"].is_null());
    assert!(
        (m["gravity_roll_deg"].as_f64().unwrap() - 90.0).abs() < 3.0,
        "{m}"
    );
    assert!(m["verdict"].as_str().unwrap().contains("--tf"), "{m}");
    let imu = topic(&v, "/imu/data");
    let delay = imu["delay_mean_s"].as_f64().unwrap();
    assert!((delay - 0.026).abs() < 0.005, "{delay}");
    assert_eq!(v["gnss"]["status"]["SBAS (1)"], 989);
    let odom = topic(&v, "/husky_velocity_controller/odom");
    assert_eq!(field(odom, "twist.angular.z")["verdict"], "measured");
    // with the mount: the yaw of the mount from the acceleration matches the transform's
    let v = inspect_json(&bag, &["--tf".as_ref(), HUSKY_TF.as_ref()]);
    let m = &v["imu_mount"];
    assert!((m["tf_rpy_deg"][0].as_f64().unwrap() - 90.0).abs() < 1e-6);
    assert!(m["yaw_mismatch_deg"].as_f64().unwrap() < 5.0, "{m}");
    // the vertical gyro is the IMU's y axis: the yaw rates correlate
    let o = offset(&v, "yaw rate: gyro against the wheels");
    assert_eq!(o["reliable"], true, "{o}");
}

/// CMU Plaza 1 as a speed + yaw-rate recording (its dead-reckoning increments over their
/// intervals: a vehicle never at rest, no accelerometer, no GNSS): inspect finds no rest, no
/// mount, no yaw rate in the odometry, and freezes what nothing observes.
#[test]
fn issue30_inspect_cmu_plaza_increments() {
    let Some(dir) = data_dir("plaza1") else {
        return;
    };
    let text = std::fs::read_to_string(dir.join("plaza1_dr_increments.csv")).unwrap();
    let tmp = tmpdir("plaza");
    let rec = tmp.join("rec");
    std::fs::create_dir_all(&rec).unwrap();
    let mut odom = String::from(
        "# topic: /odometry/wheel\n# type: nav_msgs/msg/Odometry\nt,frame_id,child_frame_id,twist.twist.linear.x,twist.covariance.0,twist.covariance.7,twist.covariance.35\n",
    );
    let mut imu = String::from(
        "# topic: /imu\n# type: sensor_msgs/msg/Imu\nt,frame_id,angular_velocity.z,angular_velocity_covariance.8\n",
    );
    let mut prev: Option<f64> = None;
    for line in text.lines().skip(1) {
        let f: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        if let Some(p) = prev {
            let dt = f[0] - p;
            odom.push_str(&format!(
                "{},odom,base_link,{},1e-4,1e-4,1000\n",
                f[0],
                f[1] / dt
            ));
            imu.push_str(&format!("{},imu_link,{},1e-6\n", f[0], f[2] / dt));
        }
        prev = Some(f[0]);
    }
    std::fs::write(rec.join("odometry__wheel.csv"), odom).unwrap();
    std::fs::write(rec.join("imu.csv"), imu).unwrap();
    let toml = tmp.join("eskf.toml");
    let v = inspect_json(&rec, &["--emit-config".as_ref(), toml.as_os_str()]);
    assert!(v["rests"]["initial"].is_null());
    assert!(v["imu_mount"].is_null(), "{}", v["imu_mount"]);
    assert!(v["gnss"].is_null());
    let imu = topic(&v, "/imu");
    assert_eq!(field(imu, "linear_acceleration.x")["informative"], false);
    assert_eq!(field(imu, "orientation.yaw")["verdict"], "absent");
    assert_eq!(
        field(topic(&v, "/odometry/wheel"), "twist.angular.z")["verdict"],
        "not_measured"
    );
    // 0.2 s increments: 5 Hz
    let rate = topic(&v, "/imu")["intervals"]["rate_hz"].as_f64().unwrap();
    assert!((rate - 5.0).abs() < 0.1, "{rate}");
    let cfg: toml::Table = toml::from_str(&std::fs::read_to_string(&toml).unwrap()).unwrap();
    let c = &cfg["eskf"]["calibration"];
    assert_eq!(c["gyro_z_scale"].as_bool(), Some(false));
    assert_eq!(c["wheel_scale"].as_str(), Some("off"));
    let est = tmp.join("est.tum");
    common::assert_success(&reckon(&[
        "fuse".as_ref(),
        rec.as_os_str(),
        "--filter".as_ref(),
        "eskf".as_ref(),
        "--config".as_ref(),
        toml.as_os_str(),
        "-o".as_ref(),
        est.as_os_str(),
    ]));
    let _ = std::fs::remove_dir_all(&tmp);
}

/// Bad input is an error naming the flag and the value (exit 1), and no file is written.
#[test]
fn issue30_inspect_bad_input_names_the_flag() {
    let tmp = tmpdir("bad");
    let rec = tmp.join("rec");
    std::fs::create_dir_all(&rec).unwrap();
    let mut odom = String::from("t,twist.twist.linear.x,twist.covariance.0\n");
    for k in 0..50 {
        odom.push_str(&format!("{},{},0.01\n", k as f64 * 0.1, k as f64 * 0.01));
    }
    std::fs::write(rec.join("odometry__wheel.csv"), odom).unwrap();
    let out_toml = tmp.join("eskf.toml");
    for (args, needle) in [
        (
            vec!["--gnss-topic", "/nope"],
            "--gnss-topic /nope: not in the recording",
        ),
        (
            vec!["--tf", "a b 1 2"],
            "--tf \"a b 1 2\": expected 8 fields",
        ),
        (
            vec!["--imu-topic", "/odometry/wheel"],
            "--imu-topic /odometry/wheel: its type",
        ),
    ] {
        let mut a: Vec<&std::ffi::OsStr> = vec!["inspect".as_ref(), rec.as_os_str()];
        a.extend(args.iter().map(std::ffi::OsStr::new));
        a.extend(["--emit-config".as_ref(), out_toml.as_os_str()]);
        let out = reckon(&a);
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out_toml.exists());
    }
    // a twist (its columns make it a TwistWithCovarianceStamped) and no IMU: the rl file
    // fuses the speed alone, as a twist sensor
    let yaml = tmp.join("ekf.yaml");
    let v = inspect_json(&rec, &["--emit-rl".as_ref(), yaml.as_os_str()]);
    assert!(v["imu_mount"].is_null() && v["rests"].is_null());
    let rl = std::fs::read_to_string(&yaml).unwrap();
    assert!(
        rl.contains("twist0: /odometry/wheel") && !rl.contains("imu0:"),
        "{rl}"
    );
    let _ = std::fs::remove_dir_all(&tmp);
}
