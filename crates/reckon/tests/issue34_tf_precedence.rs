//! Issue 34: a `--tf` edge that a recording's `/tf_static` also gives (the same parent and
//! child) is the one applied, by `fuse`, `study --recording`, `tune` on a recording,
//! `inspect` and `twin`, and each says once on stderr which value it used over which; a
//! `--tf` that agrees with the recording says nothing and changes nothing.
//!
//! The simulated drive's `/tf_static` puts the IMU at the origin of base_link, unrotated. The
//! `--tf` turns it 3 rad about x (the gyro's z axis then points almost down: every turn is
//! integrated backwards) and moves it 0.1 m forward, 0.2 m up. What that `--tf` must give is
//! measured independently: the same drive with that transform written into its own
//! `/tf_static` instead, fused (and studied) without `--tf`.

mod issue17_common;
use issue17_common::*;
use reckon_core::msg::{Message, Record};
use std::path::{Path, PathBuf};

const GIVEN: &str = "base_link imu_link 0.1 0 0.2 3 0 0";
const SAID: &str = "base_link → imu_link: --tf gives 0.1 0 0.2 3 0 0, the recording's \
                    /tf_static is 0 0 0 0 0 0 (x y z in m, roll pitch yaw in rad); the --tf \
                    value is used";

/// A 30 s drive of `scenario` (`thesis-route`: turns; `quay-outage`: GNSS on /odometry/gps).
fn drive(d: &Path, scenario: &str) -> PathBuf {
    let p = d.join(format!("{scenario}.mcap"));
    let o = reckon(&[
        "simulate",
        "--scenario",
        scenario,
        "--duration",
        "30",
        "--seed",
        "3",
        "-o",
        s(&p),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    p
}

/// `drive` with its `/tf_static` replaced by the transform `GIVEN` describes.
fn with_recorded_mount(drive: &Path, d: &Path) -> PathBuf {
    let mount = reckon_filter::frames::parse_transform(GIVEN).unwrap();
    let mut replaced = 0;
    let records: Vec<Record> = reckon_io::open_recording(drive)
        .unwrap()
        .map(|r| {
            let mut r = r.unwrap();
            if r.topic == "/tf_static" {
                r.msg = Message::Tf(vec![mount.clone()]);
                replaced += 1;
            }
            r
        })
        .collect();
    assert_eq!(replaced, 1);
    let p = d.join(format!(
        "mounted-{}",
        drive.file_name().unwrap().to_string_lossy()
    ));
    let mut w = reckon_io::McapWriter::create(&p).unwrap();
    w.write_all(&records).unwrap();
    w.finish().unwrap();
    p
}

/// Runs `args`, expects success; returns stdout as JSON and the stderr lines that say a `--tf`
/// was used over a recorded transform.
fn run_json(args: &[&str]) -> (serde_json::Value, Vec<String>) {
    let o = reckon(args);
    let e = stderr(&o);
    assert!(o.status.success(), "{args:?}: {e}");
    let told = e
        .lines()
        .filter(|l| l.contains("the --tf value is used"))
        .map(String::from)
        .collect();
    (serde_json::from_slice(&o.stdout).expect("JSON"), told)
}

fn final_xy(j: &serde_json::Value) -> (f64, f64) {
    (
        j["final"]["x"].as_f64().unwrap(),
        j["final"]["y"].as_f64().unwrap(),
    )
}

#[test]
fn issue34_a_tf_over_the_recordings_tf_static_is_applied_and_said_once() {
    let d = scratch("34-tf-precedence");
    let rec = drive(&d, "thesis-route");
    let mounted = with_recorded_mount(&rec, &d);
    let fuse = |input: &Path, tf: &[&str]| {
        let mut a = vec!["fuse", s(input), "--sensors", "wheel+gyro", "--json"];
        for t in tf {
            a.extend(["--tf", t]);
        }
        run_json(&a)
    };
    // the recording's own mount, and the drive recorded with the --tf mount
    let (plain, told) = fuse(&rec, &[]);
    assert!(told.is_empty(), "{told:?}");
    let (reference, told) = fuse(&mounted, &[]);
    assert!(told.is_empty(), "{told:?}");
    let (x0, y0) = final_xy(&plain);
    let (xr, yr) = final_xy(&reference);
    assert!(
        ((x0 - xr).powi(2) + (y0 - yr).powi(2)).sqrt() > 1.0,
        "the mount must matter: ({x0}, {y0}) vs ({xr}, {yr})"
    );
    // --tf wins: the numbers of the drive recorded with that mount, said once
    let (given, told) = fuse(&rec, &[GIVEN]);
    let (x1, y1) = final_xy(&given);
    assert!(
        (x1 - xr).abs() < 1e-9 && (y1 - yr).abs() < 1e-9,
        "--tf applied: ({x1}, {y1}), expected ({xr}, {yr}); the recording's: ({x0}, {y0})"
    );
    assert_eq!(told, [format!("reckon fuse: {SAID}")]);
    // a --tf that agrees with the recording: nothing said, nothing changed
    let (same, told) = fuse(&rec, &["base_link imu_link 0 0 0 0 0 0"]);
    assert!(told.is_empty(), "{told:?}");
    assert_eq!(final_xy(&same), (x0, y0));
    // over the drive that carries the --tf mount: nothing said either
    let (_, told) = fuse(&mounted, &[GIVEN]);
    assert!(told.is_empty(), "{told:?}");

    // study --recording: its numbers are those of the drive carrying the mount
    let quay = drive(&d, "quay-outage");
    let quay_mounted = with_recorded_mount(&quay, &d);
    let study = |input: &Path, tf: &[&str]| {
        let mut a = vec![
            "study",
            "--recording",
            s(input),
            "--gnss-topic",
            "/odometry/gps",
            "--outage",
            "10:20",
            "--sensors",
            "wheel+gyro+gnss",
            "--filters",
            "ekf",
            "--json",
        ];
        for t in tf {
            a.extend(["--tf", t]);
        }
        run_json(&a)
    };
    let drift = |j: &serde_json::Value| j["rows"][0].to_string();
    let (st_given, told) = study(&quay, &[GIVEN]);
    assert_eq!(told, [format!("reckon study: {SAID}")]);
    let (st_ref, _) = study(&quay_mounted, &[]);
    let (st_plain, _) = study(&quay, &[]);
    assert_eq!(drift(&st_given), drift(&st_ref));
    assert_ne!(drift(&st_given), drift(&st_plain));

    // inspect: the mount it reports is the --tf one (3 rad = 171.887° of roll)
    let (report, told) = run_json(&["inspect", s(&rec), "--json", "--tf", GIVEN]);
    assert_eq!(told, [format!("reckon inspect: {SAID}")]);
    let roll = report["imu_mount"]["tf_rpy_deg"][0].as_f64().unwrap();
    assert!((roll - 3f64.to_degrees()).abs() < 1e-9, "{report}");

    // twin and tune on a recording: said once
    let twin = d.join("twin.toml");
    let (_, told) = run_json(&[
        "twin",
        s(&rec),
        "-o",
        s(&twin),
        "--truth-topic",
        "/simulation/p3d",
        "--json",
        "--tf",
        GIVEN,
    ]);
    assert_eq!(told, [format!("reckon twin: {SAID}")]);
    let config = d.join("rl.yaml");
    std::fs::write(
        &config,
        "frequency: 30\ntwo_d_mode: true\nodom0: /odometry/wheel\nodom0_config: [false, false, \
         false, false, false, false, true, true, false, false, false, true, false, false, \
         false]\nimu0: /imu\nimu0_config: [false, false, false, false, false, false, false, \
         false, false, false, false, true, false, false, false]\n",
    )
    .unwrap();
    let tuned = d.join("tuned.yaml");
    let o = reckon(&[
        "tune",
        s(&rec),
        "--config",
        s(&config),
        "--objective",
        "innovations",
        "--max-iters",
        "2",
        "-o",
        s(&tuned),
        "--tf",
        GIVEN,
    ]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    let told: Vec<&str> = e
        .lines()
        .filter(|l| l.contains("the --tf value is used"))
        .collect();
    assert_eq!(told, [format!("reckon tune: {SAID}")]);
    std::fs::remove_dir_all(&d).unwrap();
}
