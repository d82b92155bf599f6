//! Issue 34, the cases the hostile pass re-checked through the binary: transforms given twice
//! or against the ESKF file (S7), GNSS flags the filter would not use (S8), drift times held to
//! the shared limit table.

mod issue17_common;
use issue17_common::*;

fn refused(args: &[&str], wants: &[&str]) -> String {
    let o = reckon(args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
    for w in wants {
        assert!(e.contains(w), "{args:?}: missing {w:?} in: {e}");
    }
    assert!(!e.contains("panicked"), "{e}");
    e
}

fn json(args: &[&str]) -> serde_json::Value {
    let o = reckon(args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    serde_json::from_slice(&o.stdout).expect("one JSON object")
}

/// The final (x, y, z) of `fuse --json`.
fn final_xyz(v: &serde_json::Value) -> [f64; 3] {
    ["x", "y", "z"].map(|k| v["final"][k].as_f64().expect("a number"))
}

/// S7: two different `--tf` for one edge, a reverse edge that is not its inverse, a `--tf`
/// against the ESKF file's transform: refused naming both. The same edge given twice, or with
/// its exact inverse, is the one edge: the estimate is the one of the single `--tf`.
#[test]
fn issue34_a_transform_given_twice_differently_is_refused_naming_both() {
    let d = scratch("s7-tf");
    let rec = simulated(&d, "drive.mcap", "20");
    let fuse = |tfs: &[&str]| {
        let mut a = vec![
            "fuse",
            s(&rec),
            "--filter",
            "eskf",
            "--sensors",
            "wheel+imu",
        ];
        for t in tfs {
            a.extend(["--tf", t]);
        }
        a.push("--json");
        a.iter().map(|x| x.to_string()).collect::<Vec<_>>()
    };
    let run = |tfs: &[&str]| {
        let a = fuse(tfs);
        json(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let (one, other) = (
        "base_link imu_link 0 0 0.5 0 0 0",
        "base_link imu_link 0 0 1 0 0 0",
    );
    let a = fuse(&[one, other]);
    let e = refused(
        &a.iter().map(String::as_str).collect::<Vec<_>>(),
        &[
            &format!("--tf \"{other}\" contradicts the same edge, --tf \"{one}\""),
            "differs by 0.5 m and 0 rad",
        ],
    );
    assert!(!e.contains("estimates"), "{e}");
    let a = fuse(&[one, "imu_link base_link 0 0 0.5 0 0 0"]);
    refused(
        &a.iter().map(String::as_str).collect::<Vec<_>>(),
        &["contradicts the reverse edge", "differs by 1 m"],
    );
    let single = final_xyz(&run(&[one]));
    assert_eq!(final_xyz(&run(&[one, one])), single);
    // the inverse of a pure translation: the same numbers, negated
    let inverse = final_xyz(&run(&[one, "/imu_link base_link 0 0 -0.5 0 0 0"]));
    for k in 0..3 {
        assert!(
            (inverse[k] - single[k]).abs() < 1e-9,
            "{inverse:?} {single:?}"
        );
    }
    // a --tf against the ESKF file's transform of the same edge
    let cfg = d.join("eskf.toml");
    std::fs::write(
        &cfg,
        format!(
            "[sensors]\nwheel = \"odometry\"\ngyro = true\naccel = true\ngnss = false\n\
             [frames]\ntransforms = [\"{one}\"]\n"
        ),
    )
    .expect("write");
    refused(
        &[
            "fuse",
            s(&rec),
            "--filter",
            "eskf",
            "--config",
            s(&cfg),
            "--tf",
            other,
        ],
        &[
            &format!(
                "--tf \"{other}\" contradicts the same edge, frames.transforms entry 0 \"{one}\""
            ),
            "0.5 m",
        ],
    );
    // two entries of the file itself
    std::fs::write(
        &cfg,
        format!(
            "[sensors]\nwheel = \"odometry\"\ngyro = true\ngnss = false\n\
             [frames]\ntransforms = [\"{one}\", \"{other}\"]\n"
        ),
    )
    .expect("write");
    refused(
        &["fuse", s(&rec), "--filter", "eskf", "--config", s(&cfg)],
        &[
            "frames.transforms",
            &format!("entry 1 \"{other}\" contradicts the same edge, frames.transforms entry 0"),
        ],
    );
    // an rl filter and the other commands that take --tf hold them together the same way
    for cmd in [
        vec!["fuse", s(&rec), "--sensors", "wheel+imu"],
        vec!["inspect", s(&rec)],
    ] {
        let mut a = cmd.clone();
        a.extend(["--tf", one, "--tf", other]);
        refused(&a, &["contradicts the same edge"]);
    }
    // a number outside the shared table
    refused(
        &[
            "fuse",
            s(&rec),
            "--sensors",
            "wheel+gyro",
            "--tf",
            "base_link imu_link 1e308 0 0 0 0 0",
        ],
        &["--tf", "x = 1e308", "within ±10000000"],
    );
    std::fs::remove_dir_all(&d).expect("clean up");
}

/// S8: an rl file without a GNSS input refuses outages and a `--gnss-topic` it does not read
/// (they used to be counted as "withheld" messages nobody fused); with a GNSS input the outage
/// withholds exactly that input's messages in the window.
#[test]
fn issue34_gnss_flags_an_rl_file_does_not_use_are_refused() {
    let d = scratch("s8-gnss");
    let rec = d.join("quay.mcap");
    let o = reckon(&[
        "simulate",
        "--scenario",
        "quay-outage",
        "--duration",
        "30",
        "-o",
        s(&rec),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let wheel = "frequency: 30\ntwo_d_mode: true\nodom0: /odometry/wheel\nodom0_config: [false, \
                 false, false, false, false, false, true, true, false, false, false, true, false, \
                 false, false]\n";
    let rl = d.join("rl.yaml");
    std::fs::write(&rl, wheel).expect("write");
    let e = refused(
        &[
            "fuse",
            s(&rec),
            "--config",
            s(&rl),
            "--gnss-topic",
            "/simulation/p3d",
            "--gnss-outage",
            "10:20",
        ],
        &[
            "--gnss-topic /simulation/p3d",
            "has no input on /simulation/p3d",
            "odom0 /odometry/wheel",
        ],
    );
    assert!(!e.contains("withheld"), "{e}");
    refused(
        &[
            "fuse",
            s(&rec),
            "--config",
            s(&rl),
            "--gnss-outage",
            "10:20",
        ],
        &[
            "--gnss-outage",
            "no GNSS input to withhold",
            "odom0 /odometry/wheel",
        ],
    );
    // with the GNSS input: 5 Hz fixes from t = 0, the window [10, 20) s holds fixes 50..99
    let gps = d.join("rlgps.yaml");
    std::fs::write(
        &gps,
        format!(
            "{wheel}odom1: /odometry/gps\nodom1_config: [true, true, false, false, false, false, \
             false, false, false, false, false, false, false, false, false]\n"
        ),
    )
    .expect("write");
    let v = json(&[
        "fuse",
        s(&rec),
        "--config",
        s(&gps),
        "--gnss-outage",
        "10:20",
        "--json",
    ]);
    assert_eq!(v["gnss"]["withheld"], 50, "{v}");
    std::fs::remove_dir_all(&d).expect("clean up");
}

/// Drift times are times as the shared table bounds them, for every command that takes them.
#[test]
fn issue34_drift_times_are_held_to_the_limit_table() {
    let d = scratch("drift-times");
    let tum = d.join("t.tum");
    std::fs::write(
        &tum,
        (0..50)
            .map(|k| format!("{} {} 0 0 0 0 0 1\n", k as f64 * 0.1, k as f64 * 0.1))
            .collect::<String>(),
    )
    .expect("write");
    for (bad, shown) in [("1e300", "1e300"), ("nan", "NaN"), ("-5", "-5")] {
        let flag = format!("--drift-times={bad}");
        let named = format!("--drift-times = {shown}");
        refused(
            &["study", "--scenario", "straight", "--seeds", "1", &flag],
            &[&named, "a year"],
        );
        refused(
            &["eval", s(&tum), "--truth", s(&tum), &flag],
            &[&named, "a year"],
        );
    }
    let many = vec!["5"; 1001].join(",");
    refused(
        &["eval", s(&tum), "--truth", s(&tum), "--drift-times", &many],
        &["--drift-times", "1001 entries"],
    );
    std::fs::remove_dir_all(&d).expect("clean up");
}

/// The hostile pass: `study --seeds 18446744073709551615` (with or without `--shard`) is
/// refused naming the flag at once, not after counting the shard's seeds one by one.
#[test]
fn issue34_study_seeds_beyond_the_limit_are_refused_before_the_shard_is_counted() {
    let d = scratch("34-study-seeds");
    let part = d.join("part.json");
    for extra in [vec![], vec!["--shard", "0/2", "-o", s(&part)]] {
        let mut a = vec![
            "study",
            "--scenario",
            "straight",
            "--filters",
            "ekf",
            "--seeds",
            "18446744073709551615",
        ];
        a.extend(extra);
        let t0 = std::time::Instant::now();
        let e = refused(
            &a,
            &["--seeds = 18446744073709551615: must be between 1 and 100000"],
        );
        assert!(t0.elapsed() < std::time::Duration::from_secs(10), "{e}");
        assert!(!part.exists());
    }
    std::fs::remove_dir_all(&d).expect("clean up");
}
