//! Issue 34 (evaluation side) and issue 30's `--project-to-plane`, end to end through the
//! binary: the CSV `fuse -o` writes is read back by `eval` and `info`, an impossible or
//! repeated increment row, navsat and filter files with numbers outside their ranges.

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

fn json(args: &[&str]) -> serde_json::Value {
    let o = reckon(args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    serde_json::from_slice(&o.stdout).expect("one JSON object")
}

#[test]
fn issue34_the_csv_of_fuse_is_read_back_by_eval_and_info() {
    let d = scratch("p1-csv");
    let rec = simulated(&d, "drive.mcap", "20");
    let (csv, tum) = (d.join("est.csv"), d.join("est.tum"));
    for out in [&csv, &tum] {
        let o = reckon(&["fuse", s(&rec), "--sensors", "wheel+gyro", "-o", s(out)]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let info = reckon(&["info", s(&csv)]);
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(info.status.success(), "{}", stderr(&info));
    assert!(
        text.contains("/odometry/filtered") && text.contains("nav_msgs/msg/Odometry"),
        "{text}"
    );
    // the same estimate from both files: every metric equal; the CSV also carries the
    // variances, so it has an ANEES where the TUM file has none
    let from_csv = json(&["eval", s(&csv), "--truth", s(&rec), "--json"]);
    let from_tum = json(&["eval", s(&tum), "--truth", s(&rec), "--json"]);
    assert!(from_csv["pairs"].as_u64().unwrap() > 100);
    for k in [
        "pairs",
        "final_error_m",
        "drift_m",
        "ape",
        "rpe",
        "heading_error_deg",
    ] {
        assert_eq!(from_csv[k], from_tum[k], "{k}");
    }
    assert!(from_csv["anees"].is_number() && from_tum["anees"].is_null());
}

#[test]
fn issue34_impossible_and_repeated_increment_rows() {
    let d = scratch("s10-increments");
    let truth = d.join("truth.tum");
    std::fs::write(
        &truth,
        "0 0 0 0 0 0 0 1\n1 1 0 0 0 0 0 1\n2 2 0 0 0 0 0 1\n3 3 0 0 0 0 0 1\n",
    )
    .unwrap();
    let inc = d.join("inc.csv");
    std::fs::write(
        &inc,
        "t,delta_distance_m,delta_heading_rad\n1,1,0\n2,1e300,0\n3,1,0\n",
    )
    .unwrap();
    refused(
        &["eval", s(&inc), "--truth", s(&truth)],
        &[s(&inc), "line 3", "delta_distance_m = 1e300"],
    );
    // a row written twice is integrated once, with a counted warning: the estimate is exact
    std::fs::write(
        &inc,
        "t,delta_distance_m,delta_heading_rad\n1,1,0\n1,1,0\n2,1,0\n3,1,0\n3,1,0\n",
    )
    .unwrap();
    let o = reckon(&["eval", s(&inc), "--truth", s(&truth), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("2 rows repeat") && e.contains("line 3"), "{e}");
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["pairs"], 4);
    assert_eq!(j["ape"]["max"], 0.0);
}

#[test]
fn issue30_project_to_plane_drops_an_altitude_error() {
    let d = scratch("issue30-plane");
    let (truth, est) = (d.join("truth.tum"), d.join("est.tum"));
    // the estimate flies 4 m above the truth, pitched 0.2 rad; the path is the same in xy
    let mut t = String::new();
    let mut e = String::new();
    let (sp, cp) = (0.1f64.sin(), 0.1f64.cos());
    for k in 0..50 {
        t.push_str(&format!("{k} {k} 0 0 0 0 0 1\n"));
        e.push_str(&format!("{k} {k} 0 4 0 {sp} 0 {cp}\n"));
    }
    std::fs::write(&truth, t).unwrap();
    std::fs::write(&est, e).unwrap();
    let plain = json(&["eval", s(&est), "--truth", s(&truth), "--json"]);
    assert!((plain["ape"]["rmse"].as_f64().unwrap() - 4.0).abs() < 1e-12);
    let xy = json(&[
        "eval",
        s(&est),
        "--truth",
        s(&truth),
        "--project-to-plane",
        "xy",
        "--json",
    ]);
    assert_eq!(xy["ape"]["max"], 0.0);
    assert_eq!(xy["ape"]["projected_to_plane"], "xy");
    let o = reckon(&[
        "eval",
        s(&est),
        "--truth",
        s(&truth),
        "--project-to-plane",
        "xy",
    ]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("xy plane"));
    refused(
        &[
            "eval",
            s(&est),
            "--truth",
            s(&truth),
            "--project-to-plane",
            "xw",
        ],
        &["xw"],
    );
}

#[test]
fn issue34_out_of_range_navsat_and_filter_numbers_are_refused_by_key() {
    let d = scratch("config-ranges");
    let rec = simulated(&d, "drive.mcap", "2");
    let rl = d.join("ekf.yaml");
    std::fs::write(
        &rl,
        format!(
            "initial_estimate_covariance: [{}]\nodom0: /odometry/wheel\nodom0_config: [\"vx\"]\n",
            vec!["1e308"; 15].join(", ")
        ),
    )
    .unwrap();
    refused(
        &["fuse", s(&rec), "--config", s(&rl)],
        &["initial_estimate_covariance", "1e308"],
    );
    let eskf = d.join("eskf.toml");
    std::fs::write(&eskf, "[init]\nposition = [nan, 0, 0]\n").unwrap();
    refused(
        &["fuse", s(&rec), "--filter", "eskf", "--config", s(&eskf)],
        &["init.position", "NaN"],
    );
}
