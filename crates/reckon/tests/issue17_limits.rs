//! Issue 17, classes 3, 4 (magnitudes) and 8: spans, rates and sizes that would run or
//! allocate without bound are refused with the key (or record) and the value, and so are
//! nonsense values. Peak memory is measured by `scripts/issue17-peak-memory.sh`, not here.

mod issue17_common;
use issue17_common::*;

fn refused(args: &[&str], wants: &[&str]) {
    let o = reckon(args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
    for w in wants {
        assert!(e.contains(w), "{args:?}: missing {w:?} in: {e}");
    }
    assert!(!e.contains("panicked"), "{e}");
}

#[test]
fn issue17_spans_and_rates_that_would_run_without_bound_are_refused() {
    let d = scratch("span");
    // one valid, in-order IMU row 28 years after the others (28 × 365.25 days)
    let gap = csv_recording(&d, "gap", 2, &["883612802.00"]);
    let cfg = imu_config(&d, "");
    let out = d.join("o.tum");
    refused(
        &["fuse", s(&gap), "--config", s(&cfg), "-o", s(&out)],
        &["/imu", "28.0 years", "publish cycles", s(&gap)],
    );
    assert!(!out.exists());
    assert_eq!(listing(&d), vec!["gap", "imu.yaml"]);
    // a publish rate of 1 GHz
    let fast = d.join("fast.yaml");
    std::fs::write(&fast, "frequency: 1e9\nimu0: /imu\nimu0_config: [false, false, false, false, false, false, false, false, false, false, false, true, false, false, false]\n").unwrap();
    refused(
        &["fuse", s(&gap), "--config", s(&fast)],
        &["frequency", "1000000000", "10000 Hz"],
    );
    // simulated durations, rates, laps
    refused(
        &[
            "simulate",
            "--scenario",
            "straight",
            "--duration",
            "1e9",
            "-o",
            s(&out),
        ],
        &["duration_s", "1e9", "86400"],
    );
    for (toml, key, value) in [
        ("duration_s = 1e300\n", "duration_s", "1e300"),
        ("[imu]\nrate_hz = 1e9\n", "imu.rate_hz", "1000000000"),
        (
            "[route]\nwaypoints = [[0.0, 0.0], [40.0, 0.0]]\nlaps = 4294967295\n",
            "route.laps",
            "4294967295",
        ),
    ] {
        let sc = d.join("sc.toml");
        std::fs::write(&sc, toml).unwrap();
        refused(
            &["simulate", "--scenario", s(&sc), "-o", s(&out)],
            &[key, value],
        );
    }
    refused(
        &["bench", "--measurements", "18446744073709551615"],
        &["--measurements", "18446744073709551615"],
    );
    refused(&["study", "--seeds", "18446744073709551615"], &["--seeds"]);
    // a scenario file far larger than any route: refused before it is parsed
    let big = d.join("big.toml");
    let mut text = String::from("[route]\ncommands = [\n");
    for k in 0..200_000 {
        text.push_str(&format!(
            "  {{ t = {k}.0, speed_mps = 1.0, steer_rad = 0.0 }},\n"
        ));
    }
    text.push_str("]\n");
    std::fs::write(&big, text).unwrap();
    refused(
        &["simulate", "--scenario", s(&big), "-o", s(&out)],
        &["2 MiB"],
    );
    assert!(!out.exists());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn issue17_nonsense_values_are_refused_naming_key_and_value() {
    let d = scratch("nonsense");
    refused(
        &["study", "--drift-times", "nan,inf", "--seeds", "1"],
        &["--drift-times", "NaN"],
    );
    refused(
        &["study", "--drift-times", "5,inf", "--seeds", "1"],
        &["--drift-times", "inf"],
    );
    let rec = simulated(&d, "in.mcap", "2");
    for (toml, key, value) in [
        ("[slip]\nhold_s = -1.0\n", "slip.hold_s", "-1"),
        (
            "[sensors]\ngnss_sigma_m = -1.0\n",
            "sensors.gnss_sigma_m",
            "-1",
        ),
        ("[slip]\nnis_window = 0\n", "slip.nis_window", "0"),
    ] {
        let cfg = d.join("eskf.toml");
        std::fs::write(&cfg, toml).unwrap();
        refused(
            &["fuse", s(&rec), "--filter", "eskf", "--config", s(&cfg)],
            &[key, value],
        );
    }
    let out = d.join("o.mcap");
    for (toml, key, value) in [
        (
            "[vehicle]\npayload_kg = 1e12\n",
            "vehicle.payload_kg",
            "1000000000000",
        ),
        (
            "[route]\nwaypoints = [[2.0, 1.0], [2.0, 1.0], [2.0, 1.0]]\n",
            "route.waypoints",
            "one point",
        ),
        (
            "[route]\nwaypoints = [[0, 0, 0, 0, 0], [10, 0, 0, 0, 0]]\n",
            "route.waypoints[0]",
            "5 numbers",
        ),
    ] {
        let sc = d.join("sc.toml");
        std::fs::write(&sc, toml).unwrap();
        refused(
            &["simulate", "--scenario", s(&sc), "-o", s(&out)],
            &[key, value],
        );
    }
    // two poses at one stamp, 5 m apart
    let est = d.join("est.tum");
    std::fs::write(
        &est,
        "0 0 0 0 0 0 0 1\n1 1 0 0 0 0 0 1\n1 6 0 0 0 0 0 1\n2 2 0 0 0 0 0 1\n",
    )
    .unwrap();
    let truth = d.join("truth.tum");
    std::fs::write(
        &truth,
        "0 0 0 0 0 0 0 1\n1 1 0 0 0 0 0 1\n2 2 0 0 0 0 0 1\n",
    )
    .unwrap();
    refused(
        &["eval", s(&est), "--truth", s(&truth)],
        &[s(&est), "share the stamp 1 s", "5.000 m apart"],
    );
    refused(
        &["eval", s(&truth), "--truth", s(&est)],
        &[s(&est), "share the stamp"],
    );
    std::fs::remove_dir_all(&d).unwrap();
}
