//! End-to-end runs of `reckon tune` and `reckon study --config` on the built-in `straight`
//! scenario (short, so the tests stay quick).

mod common;

use std::path::PathBuf;
use std::process::Command;

fn reckon() -> Command {
    Command::new(env!("CARGO_BIN_EXE_reckon"))
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("reckon-tune-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp dir");
    dir.join(name)
}

/// `reckon tune --filter ekf` on 2 training seeds and 1 validation seed of `scenario`, with
/// `--json`.
fn tune_ekf_cmd(scenario: &str, sensors: &str, max_iters: &str) -> Command {
    let mut c = reckon();
    c.args([
        "tune",
        "--scenario",
        scenario,
        "--sensors",
        sensors,
        "--filter",
        "ekf",
        "--seeds",
        "2",
        "--validation-seeds",
        "1",
        "--max-iters",
        max_iters,
        "--json",
    ]);
    c
}

fn tune_ekf(out: &PathBuf) -> std::process::Output {
    tune_ekf_cmd("straight", "wheel+gyro", "6")
        .args(["--params", "q_position,q_orientation", "-o"])
        .arg(out)
        .output()
        .expect("runs")
}

#[test]
fn tuned_ekf_file_is_deterministic_and_study_reproduces_its_anees() {
    let a_path = tmp("a.yaml");
    let b_path = tmp("b.yaml");
    let a = common::success_json(&tune_ekf(&a_path));
    let b = common::success_json(&tune_ekf(&b_path));
    let (ta, tb) = (
        std::fs::read(&a_path).expect("a"),
        std::fs::read(&b_path).expect("b"),
    );
    assert_eq!(ta, tb, "same seeds and options, same file");
    assert_eq!(a["results"], b["results"]);
    let rows = a["results"].as_array().expect("results");
    let get = |set: &str, which: &str| {
        rows.iter()
            .find(|r| r["set"] == set && r["config"] == which)
            .unwrap_or_else(|| panic!("{set} {which} in {a}"))
            .clone()
    };
    let (def, tuned) = (get("training", "default"), get("training", "tuned"));
    // the simplex starts at the default point, so the best point is never worse there
    assert!(
        tuned["objective"].as_f64().expect("obj") <= def["objective"].as_f64().expect("obj"),
        "{a}"
    );
    let p = a["params"].as_object().expect("params");
    assert_eq!(p.len(), 2, "--params restricts the set: {a}");

    // study --config on the training seeds computes the same ANEES through its own pipeline
    let s = common::success_json(
        &reckon()
            .args([
                "study",
                "--scenario",
                "straight",
                "--seeds",
                "2",
                "--filters",
                "ekf",
                "--sensors",
                "wheel+gyro",
                "--json",
                "--config",
            ])
            .arg(&a_path)
            .output()
            .expect("runs"),
    );
    let row = &s["rows"][0];
    assert_eq!(row["config"], a_path.display().to_string());
    let (x, y) = (
        row["anees"].as_f64().expect("study anees"),
        tuned["anees"].as_f64().expect("tune anees"),
    );
    assert!((x - y).abs() <= 1e-9 * y.abs(), "study {x} vs tune {y}");
    // and the file is a valid rl parameter file for `fuse --config` as well: the default preset
    // gives a different ANEES (the tuned Q changed something)
    let d = common::success_json(
        &reckon()
            .args([
                "study",
                "--scenario",
                "straight",
                "--seeds",
                "2",
                "--filters",
                "ekf",
                "--sensors",
                "wheel+gyro",
                "--json",
            ])
            .output()
            .expect("runs"),
    );
    let x0 = d["rows"][0]["anees"].as_f64().expect("default anees");
    let y0 = def["anees"].as_f64().expect("tune default anees");
    // tune's default is the preset without reckon's preset rules (rl parameters cannot carry
    // them, so what tune scores is what its file does); study's preset removes the initial
    // rest's gyro bias, so the two differ
    assert!(
        x0.is_finite() && y0.is_finite() && x0 != y0,
        "study {x0} vs tune {y0}"
    );
    assert!((y0 - y).abs() > 1e-9 * y.abs(), "tuned {y} vs default {y0}");
}

#[test]
fn eskf_tune_writes_toml_that_fuse_loads() {
    let out = tmp("eskf.toml");
    let t = common::success_json(
        &reckon()
            .args([
                "tune",
                "--scenario",
                "straight",
                "--sensors",
                "wheel+gyro",
                "--filter",
                "eskf",
                "--seeds",
                "1",
                "--validation-seeds",
                "1",
                "--max-iters",
                "2",
                "--params",
                "imu.gyro_noise_density,wheel.slip_noise_m",
                "--json",
                "-o",
            ])
            .arg(&out)
            .output()
            .expect("runs"),
    );
    assert_eq!(t["filter"], "eskf");
    let text = std::fs::read_to_string(&out).expect("toml written");
    assert!(text.starts_with("# reckon tune"), "{text}");
    let rec = tmp("straight.mcap");
    let sim = reckon()
        .args([
            "simulate",
            "--scenario",
            "straight",
            "--duration",
            "20",
            "-o",
        ])
        .arg(&rec)
        .output()
        .expect("simulate");
    common::assert_success(&sim);
    let f = common::success_json(
        &reckon()
            .arg("fuse")
            .arg(&rec)
            .args(["--filter", "eskf", "--json", "--config"])
            .arg(&out)
            .output()
            .expect("fuse"),
    );
    assert_eq!(f["filter"], "eskf");
}

#[test]
fn wrong_output_format_and_config_kind_are_user_errors() {
    let out = reckon()
        .args([
            "tune",
            "--sensors",
            "wheel",
            "--filter",
            "eskf",
            "-o",
            "x.yaml",
        ])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains(".toml"));
    let cfg = tmp("eskf-only.toml");
    std::fs::write(&cfg, "[eskf.imu]\nprofile = \"cheap\"\n").expect("write");
    let out = reckon()
        .args([
            "study",
            "--scenario",
            "straight",
            "--seeds",
            "1",
            "--filters",
            "ekf",
            "--config",
        ])
        .arg(&cfg)
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("needs eskf"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `reckon tune` of the EKF on the IMU alone, thesis-route, 2 training seeds, 1 validation seed.
fn tune_imu_ekf(path: &PathBuf, extra: &[&str]) -> serde_json::Value {
    let out = tune_ekf_cmd("thesis-route", "imu", "20")
        .args(extra)
        .arg("-o")
        .arg(path)
        .output()
        .expect("runs");
    common::success_json(&out)
}

/// Issue 14: on the IMU alone the full search drifts more than the base on its training seeds,
/// so tune searches again over the groups that cannot move the estimate, and the tuned drift is
/// then the default's to the last bit (the EKF) on the training and the validation seeds.
#[test]
fn issue14_imu_only_tune_falls_back_to_the_estimate_neutral_groups() {
    let path = tmp("imu.yaml");
    let v = tune_imu_ekf(&path, &[]);
    assert_eq!(v["drift_guard"]["fell_back"], true, "{v}");
    assert_eq!(
        v["drift_guard"]["tuned_params"],
        serde_json::json!(["q_position", "q_linear_velocity"]),
        "{v}"
    );
    let keys: Vec<&String> = v["params"].as_object().expect("params").keys().collect();
    assert_eq!(keys, ["q_linear_velocity", "q_position"], "{v}");
    let rows = v["results"].as_array().expect("results");
    let get = |set: &str, which: &str| {
        rows.iter()
            .find(|r| r["set"] == set && r["config"] == which)
            .unwrap_or_else(|| panic!("{set} {which} in {v}"))
            .clone()
    };
    for set in ["training", "validation"] {
        let (d, t) = (get(set, "default"), get(set, "tuned"));
        assert_eq!(d["drift_m"], t["drift_m"], "{set}: {v}");
        // and the covariance did change: the ANEES moved
        assert_ne!(d["anees"], t["anees"], "{set}: {v}");
    }
    // --allow-more-drift keeps the full search
    let v = tune_imu_ekf(&path, &["--allow-more-drift"]);
    assert!(v["drift_guard"].is_null(), "{v}");
    assert_eq!(v["params"].as_object().expect("params").len(), 5, "{v}");
}

/// Issue 14: with `two_d_mode` every process-noise group is measured, so when the full search
/// drifts more than the base on its training seeds (the EKF on the wheels alone), tune searches
/// again for the best objective among the points that drift no more than the base, at every
/// drift time, mean and p95.
#[test]
fn issue14_two_d_tune_that_drifts_more_searches_again_within_the_base_drift() {
    let path = tmp("wheel.yaml");
    let out = tune_ekf_cmd("thesis-route", "wheel", "20")
        .arg("-o")
        .arg(&path)
        .output()
        .expect("runs");
    let v = common::success_json(&out);
    assert_eq!(v["drift_guard"]["constrained"], true, "{v}");
    assert_eq!(v["drift_guard"]["fell_back"], true, "{v}");
    let rows = v["results"].as_array().expect("results");
    let get = |which: &str| {
        rows.iter()
            .find(|r| r["set"] == "training" && r["config"] == which)
            .unwrap_or_else(|| panic!("training {which} in {v}"))
            .clone()
    };
    let (d, t) = (get("default"), get("tuned"));
    for time in ["5", "30", "60"] {
        for stat in ["mean", "p95"] {
            let (dv, tv) = (
                d["drift_m"][time][stat].as_f64().expect("default drift"),
                t["drift_m"][time][stat].as_f64().expect("tuned drift"),
            );
            assert!(tv <= dv, "{time} s {stat}: tuned {tv} > default {dv}: {v}");
        }
    }
    let (dobj, tobj) = (
        d["objective"].as_f64().expect("objective"),
        t["objective"].as_f64().expect("objective"),
    );
    assert!(
        tobj < dobj,
        "the constrained search still improves the objective: {v}"
    );
}
