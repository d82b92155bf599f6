//! `fuse --filter plain` and the rules every filter shares for what a recording measures, end
//! to end: on the Kingston car drive (skipped, saying so, when `RECKON_TEST_DATA` is unset and
//! `../../../shared/data` is absent) and on a simulated drive.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn kingston() -> Option<PathBuf> {
    let base = match std::env::var("RECKON_TEST_DATA") {
        Ok(d) => PathBuf::from(d),
        Err(_) => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    let d = base.join("kingston2008");
    if d.join("recording").exists() {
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

fn os(s: &str) -> &std::ffi::OsStr {
    s.as_ref()
}

fn json_of(o: &Output) -> serde_json::Value {
    assert!(
        o.status.success(),
        "reckon failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("one JSON object")
}

/// APE RMSE (m) of `est` after SE(2) alignment against `truth`.
fn ape_se2(est: &Path, truth: &Path) -> (f64, u64) {
    let j = json_of(&reckon(&[
        os("eval"),
        est.as_os_str(),
        os("--truth"),
        truth.as_os_str(),
        os("--align"),
        os("se2"),
        os("--json"),
    ]));
    (
        j["ape"]["rmse"].as_f64().expect("rmse"),
        j["pairs"].as_u64().expect("pairs"),
    )
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("reckon-plain-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Plain integration on the Kingston car: the bias is the mean z rate of the 528 s the car
/// stands at the start (up to the last zero speed reading: 526.8 s of 10 Hz samples after the
/// first, which only starts the clock), a pose at every gyro stamp (3529 of them match the
/// 1 Hz reference), and the APE after SE(2) alignment is the 20.1 m an independent numpy
/// integration of the same scheme gives (speed interpolated between the 1 Hz samples, the
/// heading from the bias-free z rate; 20.04 m there, with a slightly different pose sampling).
#[test]
fn issue30_plain_integration_of_the_kingston_car() {
    let Some(k) = kingston() else { return };
    let dir = tmp("kingston");
    let est = dir.join("plain.tum");
    let j = json_of(&reckon(&[
        os("fuse"),
        k.join("recording").as_os_str(),
        os("--filter"),
        os("plain"),
        os("--sensors"),
        os("wheel+gyro"),
        os("--json"),
        os("-o"),
        est.as_os_str(),
    ]));
    let rest = &j["rest"];
    let dur = rest["end_s"].as_f64().unwrap() - rest["start_s"].as_f64().unwrap();
    assert!((dur - 526.8).abs() < 0.05, "rest {rest}");
    assert_eq!(rest["samples"], 5269, "{rest}");
    let bias = j["gyro_bias"].as_f64().unwrap();
    // the vertical earth rate at 44.2° N is 5.1e-5 rad/s; the HG1700's own bias is smaller
    assert!((bias - 4.0e-5).abs() < 0.2e-5, "bias {bias}");
    let (ape, pairs) = ape_se2(&est, &k.join("reference.tum"));
    assert_eq!(pairs, 3529);
    assert!((ape - 20.07).abs() < 0.1, "APE {ape}");
    // one pose per stamp: eval refuses a file with two poses at one stamp
    let text = std::fs::read_to_string(&est).unwrap();
    let mut stamps: Vec<&str> = text.lines().filter_map(|l| l.split(' ').next()).collect();
    let n = stamps.len();
    stamps.dedup();
    assert_eq!(stamps.len(), n);
    std::fs::remove_dir_all(&dir).ok();
}

/// The Kingston OBD odometry carries no yaw rate (`twist.covariance[35] = 1000`): the ESKF
/// preset fuses none of it, and neither the gyro z scale nor the track width (which only it
/// would observe without GNSS) moves from its prior.
#[test]
fn issue30_an_unmeasured_yaw_rate_is_not_fused_and_what_only_it_observes_is_frozen() {
    let Some(k) = kingston() else { return };
    let j = json_of(&reckon(&[
        os("fuse"),
        k.join("recording").as_os_str(),
        os("--filter"),
        os("eskf"),
        os("--sensors"),
        os("wheel+gyro"),
        os("--json"),
    ]));
    let off: Vec<&str> = j["disabled"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["feature"].as_str().unwrap())
        .collect();
    for f in ["wheel_yaw_rate", "track_width", "gyro_z_scale"] {
        assert!(off.contains(&f), "{f} not in {off:?}");
    }
    let cal = &j["calibration"];
    assert_eq!(cal["gyro_z_scale_correction"].as_f64(), Some(0.0), "{cal}");
    assert!(
        !j["nis"].as_object().unwrap().contains_key("yaw_rate"),
        "{}",
        j["nis"]
    );
}

/// On a simulated drive whose odometry measures its yaw rate nothing is switched off, plain
/// integration runs through `study` beside the filters, and a set it cannot run on is refused
/// by name.
#[test]
fn issue30_plain_runs_in_study_and_refuses_sets_without_a_speed_and_a_gyro() {
    let o = reckon(&[
        os("study"),
        os("--scenario"),
        os("straight"),
        os("--seeds"),
        os("2"),
        os("--sensors"),
        os("wheel+gyro"),
        os("--filters"),
        os("ekf,plain"),
        os("--json"),
    ]);
    let j = json_of(&o);
    let text = j.to_string();
    assert!(text.contains("\"plain\""), "{text}");
    let o = reckon(&[
        os("study"),
        os("--scenario"),
        os("straight"),
        os("--seeds"),
        os("1"),
        os("--sensors"),
        os("imu"),
        os("--filters"),
        os("plain"),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("plain") && err.contains("wheel+gyro"), "{err}");
}

/// Issue 34 S3: `--navsat` without `--gnss-topic` listened on navsat's default `gps/fix`,
/// which the Husky bag does not have (its fixes are on `/fix`): 0 fixes, no word, exit 0.
/// Now the missing topic is an error naming it and the bag's fix topic.
#[test]
fn issue34_navsat_on_a_fix_topic_the_recording_lacks_is_refused() {
    let Some(k) = kingston() else { return };
    let rl = k.join("../robot_localization");
    let dir = tmp("navsat");
    let cfg = dir.join("rlgps.yaml");
    std::fs::write(
        &cfg,
        "frequency: 30\ntwo_d_mode: true\nodom0: /husky_velocity_controller/odom\n\
         odom0_config: [false, false, false, false, false, false, true, true, false, false, \
         false, true, false, false, false]\nodom1: odometry/gps\n\
         odom1_config: [true, true, false, false, false, false, false, false, false, false, \
         false, false, false, false, false]\n",
    )
    .unwrap();
    let navsat = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/husky_navsat.yaml");
    let o = reckon(&[
        os("fuse"),
        rl.join("test1.bag").as_os_str(),
        os("--config"),
        cfg.as_os_str(),
        os("--navsat"),
        navsat.as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("gps/fix") && err.contains("/fix") && err.contains("--gnss-topic"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
