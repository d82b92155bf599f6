//! Issue 17, class 7: configured topics the recording lacks are named on stderr; when the
//! recording has none of them, `fuse` fails (exit 1) naming them — for the rl filters and the
//! ESKF alike.

mod issue17_common;
use issue17_common::*;

#[test]
fn issue17_configured_topics_absent_from_the_recording_are_named() {
    let d = scratch("topics");
    let rec = csv_recording(&d, "rec", 2, &[]);
    let odom = "odom0: /does/not/exist\nodom0_config: [false, false, false, false, false, false, \
                true, false, false, false, false, false, false, false, false]\n";
    // one present, one absent: a warning naming the absent one, and the run goes on
    let cfg = imu_config(&d, odom);
    let o = reckon(&["fuse", s(&rec), "--config", s(&cfg), "--json"]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("warning") && e.contains("/does/not/exist") && !e.contains("topic /imu "),
        "{e}"
    );
    // only absent ones: an error naming each
    let only = d.join("only.yaml");
    std::fs::write(
        &only,
        format!("frequency: 30\n{odom}twist0: /nor/this\ntwist0_config: [false, false, false, false, false, false, true, false, false, false, false, false, false, false, false]\n"),
    )
    .unwrap();
    let o = reckon(&["fuse", s(&rec), "--config", s(&only)]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("/does/not/exist") && e.contains("/nor/this") && e.contains("none of"),
        "{e}"
    );
    // a --remap that brings the topic in counts as present
    let o = reckon(&[
        "fuse",
        s(&rec),
        "--config",
        s(&only),
        "--remap",
        "/imu:=/nor/this",
    ]);
    let e = stderr(&o);
    assert!(!e.contains("none of the configured input topics"), "{e}");
    assert!(!e.contains("/nor/this is not in the recording"), "{e}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn issue17_the_eskf_names_its_absent_topics_too() {
    let d = scratch("topics-eskf");
    let rec = csv_recording(&d, "rec", 2, &[]);
    // wheel+gyro reads /odometry/wheel and /imu: the recording has only /imu
    let o = reckon(&[
        "fuse",
        s(&rec),
        "--filter",
        "eskf",
        "--sensors",
        "wheel+gyro",
    ]);
    let e = stderr(&o);
    assert!(
        e.contains("warning") && e.contains("/odometry/wheel is not in the recording"),
        "{e}"
    );
    assert!(!e.contains("topic /imu is not"), "{e}");
    // wheel alone: nothing it reads is there, an error before any filtering
    let o = reckon(&["fuse", s(&rec), "--filter", "eskf", "--sensors", "wheel"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("none of") && e.contains("/odometry/wheel"),
        "{e}"
    );
    std::fs::remove_dir_all(&d).unwrap();
}
