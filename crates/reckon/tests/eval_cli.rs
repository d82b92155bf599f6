//! End-to-end: `reckon eval` on the TUM fr2/desk data (evo 1.38.1 numbers in expected.json)
//! and on the Plaza 1 increments, plus user errors (exit 1, file named on stderr).

use std::path::PathBuf;
use std::process::Command;

fn data(sub: &str) -> Option<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let base = match std::env::var_os("RECKON_TEST_DATA") {
        Some(p) if PathBuf::from(&p).is_relative() => root.join(p),
        Some(p) => PathBuf::from(p),
        None => root.join("../shared/data"),
    };
    let d = base.join(sub);
    if d.is_dir() {
        Some(d)
    } else {
        eprintln!("skipped: data not found at {}", d.display());
        None
    }
}

fn reckon(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_reckon"))
        .args(args)
        .output()
        .expect("run reckon")
}

fn rel_close(got: f64, want: f64) -> bool {
    (got - want).abs() <= 1e-9 * want.abs()
}

fn json_of(out: &std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is exactly one JSON object")
}

#[test]
fn tum_json_matches_evo() {
    let Some(dir) = data("tum-fr2-desk") else {
        return;
    };
    let exp: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("expected.json")).unwrap()).unwrap();
    let est = dir.join("fr2_desk_ORB.txt");
    let truth = dir.join("fr2_desk_groundtruth.txt");
    let (est, truth) = (est.to_str().unwrap(), truth.to_str().unwrap());

    let j = json_of(&reckon(&[
        "eval", est, "--truth", truth, "--align", "sim3", "--json",
    ]));
    assert_eq!(j["pairs"], 2174);
    let c = &exp["cases"]["c_ape_trans_sim3_align"]["stats"];
    for k in ["rmse", "mean", "median", "std", "min", "max"] {
        assert!(
            rel_close(j["ape"][k].as_f64().unwrap(), c[k].as_f64().unwrap()),
            "ape.{k}"
        );
    }
    assert_eq!(j["ape"]["align"], "sim3");
    assert_eq!(j["ape"]["relation"], "trans");
    assert_eq!(j["ape"]["n"], 2174);

    let j = json_of(&reckon(&[
        "eval",
        est,
        "--truth",
        truth,
        "--rpe-delta",
        "1",
        "--rpe-unit",
        "m",
        "--json",
    ]));
    let f = &exp["cases"]["f_rpe_trans_delta_1_m"];
    assert_eq!(j["rpe"]["n"], f["n_values"]);
    assert!(rel_close(
        j["rpe"]["rmse"].as_f64().unwrap(),
        f["stats"]["rmse"].as_f64().unwrap()
    ));
    assert_eq!(j["rpe"]["unit"], "m");
    let a = &exp["cases"]["a_ape_trans_no_align"]["stats"];
    assert!(rel_close(
        j["ape"]["rmse"].as_f64().unwrap(),
        a["rmse"].as_f64().unwrap()
    ));
    assert!(rel_close(
        j["distance_m"].as_f64().unwrap(),
        exp["association"]["matched_gt_path_length_m"]
            .as_f64()
            .unwrap()
    ));
    assert!(j["anees"].is_null());

    let j = json_of(&reckon(&[
        "eval",
        est,
        "--truth",
        truth,
        "--relation",
        "angle_deg",
        "--align",
        "se3",
        "--json",
    ]));
    let d = &exp["cases"]["d_ape_angle_deg_se3_align"]["stats"];
    assert!(rel_close(
        j["ape"]["median"].as_f64().unwrap(),
        d["median"].as_f64().unwrap()
    ));
    // RPE is invariant to the rigid alignment: case g.
    let g = &exp["cases"]["g_rpe_angle_deg_delta_1_frame"]["stats"];
    assert!(
        (j["rpe"]["max"].as_f64().unwrap() - g["max"].as_f64().unwrap()).abs()
            < 1e-9 * g["max"].as_f64().unwrap()
    );
}

#[test]
fn plaza_increments_csv_final_error_and_drift() {
    let Some(dir) = data("plaza1") else { return };
    let est = dir.join("plaza1_dr_increments.csv");
    let truth = dir.join("plaza1_gt.tum");
    let (est, truth) = (est.to_str().unwrap(), truth.to_str().unwrap());
    let j = json_of(&reckon(&[
        "eval",
        est,
        "--truth",
        truth,
        "--drift-times",
        "5,30,60,300",
        "--json",
    ]));
    assert!((j["final_error_m"].as_f64().unwrap() - 4.390).abs() < 5e-4);
    assert!((j["final_error_pct"].as_f64().unwrap() - 0.236).abs() < 5e-4);
    // expected.json drift_no_alignment, first pose at or after 60 s and 300 s.
    assert!((j["drift_m"]["60"].as_f64().unwrap() - 0.7853280883620172).abs() < 2e-9);
    assert!((j["drift_m"]["300"].as_f64().unwrap() - 1.5920714641188949).abs() < 2e-9);
    // Without --json: a readable summary on stdout.
    let out = reckon(&["eval", est, "--truth", truth]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("final error") && text.contains("4.3901 m"),
        "{text}"
    );
}

#[test]
fn missing_file_exits_1_naming_it() {
    let out = reckon(&[
        "eval",
        "no-such-estimate.tum",
        "--truth",
        "no-such-truth.tum",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no-such-truth.tum"), "stderr: {err}");
    assert!(out.stdout.is_empty());
}

#[test]
fn bad_line_exits_1_naming_file_and_line() {
    let dir = std::env::temp_dir().join(format!("reckon-eval-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let truth = dir.join("truth.tum");
    let est = dir.join("est.tum");
    std::fs::write(
        &truth,
        "0 0 0 0 0 0 0 1\n1 1 0 0 0 0 0 1\n2 2 0 0 0 0 0 1\n",
    )
    .unwrap();
    std::fs::write(
        &est,
        "# comment\n0 0 0 0 0 0 0 1\n1 1 0 0 0 0 0 1\n2 2 zero 0 0 0 0 1\n",
    )
    .unwrap();
    let (e, t) = (est.to_str().unwrap(), truth.to_str().unwrap());
    let out = reckon(&["eval", e, "--truth", t]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("est.tum") && err.contains("line 4") && err.contains("'zero'"),
        "{err}"
    );
    // A good pair of files: zero error, 2 m of truth path.
    std::fs::write(&est, "0 0 0 0 0 0 0 1\n1 1 0 0 0 0 0 1\n2 2 0 0 0 0 0 1\n").unwrap();
    let j = json_of(&reckon(&["eval", e, "--truth", t, "--json"]));
    assert_eq!(j["pairs"], 3);
    assert_eq!(j["ape"]["max"], 0.0);
    assert_eq!(j["distance_m"], 2.0);
    // A bad option value is a user error too.
    let out = reckon(&["eval", e, "--truth", t, "--max-diff=-1"]);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// An MCAP recording with truth (`/simulation/p3d`) and an estimate (`/odometry/filtered`)
/// carrying covariance: 10 s at 10 Hz along x, the estimate 0.1 m to the left with
/// σ² = 0.01 m² in x and y, so every NEES (x, y) is 0.1²/0.01 = 1.
#[test]
fn mcap_recording_topics_and_anees() {
    use nalgebra::{Matrix6, Vector3};
    use reckon_core::msg::{Header, Message, Odometry, Record};
    let dir = std::env::temp_dir().join(format!("reckon-eval-mcap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.mcap");
    let mut w = reckon_io::McapWriter::create(&path).unwrap();
    let odom = |t_ns: i64, y: f64, cov: Matrix6<f64>| {
        let mut o = Odometry {
            header: Header {
                stamp_ns: t_ns,
                frame_id: "odom".into(),
            },
            child_frame_id: "base_link".into(),
            ..Default::default()
        };
        o.pose.pose.position = Vector3::new(t_ns as f64 * 1e-9, y, 0.0);
        o.pose.covariance = cov;
        Message::Odometry(Box::new(o))
    };
    let mut cov = Matrix6::identity();
    cov[(0, 0)] = 0.01;
    cov[(1, 1)] = 0.01;
    for k in 0..=100i64 {
        let t = 1_000_000_000 + k * 100_000_000;
        w.write(&Record {
            topic: "/simulation/p3d".into(),
            log_time_ns: t,
            msg: odom(t, 0.0, Matrix6::zeros()),
        })
        .unwrap();
        w.write(&Record {
            topic: "/odometry/filtered".into(),
            log_time_ns: t,
            msg: odom(t, 0.1, cov),
        })
        .unwrap();
    }
    w.finish().unwrap();
    let p = path.to_str().unwrap();
    let j = json_of(&reckon(&[
        "eval",
        p,
        "--truth",
        p,
        "--drift-times",
        "5,30",
        "--json",
    ]));
    assert_eq!(j["pairs"], 101);
    assert!((j["distance_m"].as_f64().unwrap() - 10.0).abs() < 1e-9);
    assert!((j["drift_m"]["5"].as_f64().unwrap() - 0.1).abs() < 1e-12);
    assert!(j["drift_m"]["30"].is_null());
    assert!((j["final_error_m"].as_f64().unwrap() - 0.1).abs() < 1e-12);
    assert!((j["anees"].as_f64().unwrap() - 1.0).abs() < 1e-9);
    // A missing topic names the file and the topic.
    let out = reckon(&["eval", p, "--truth", p, "--topic", "/nope"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("run.mcap") && err.contains("/nope"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
