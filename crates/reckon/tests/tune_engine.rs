//! The tuning engine called as a library (`reckon::tune::scenario`, `reckon::tune::recording`),
//! as another front end would: what it returns is what `reckon tune` writes and prints, and
//! its progress arrives as events.

mod common;

use reckon::tune::Event;
use reckon::tune::objective::Objective;
use reckon::tune::recording::{RecordingOptions, tune_recording};
use reckon::tune::scenario::{ScenarioOptions, tune_scenario};
use std::path::PathBuf;
use std::process::Command;
use std::sync::Mutex;

fn reckon() -> Command {
    Command::new(env!("CARGO_BIN_EXE_reckon"))
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("reckon-tune-engine-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp dir");
    dir.join(name)
}

/// An event as the test keeps it.
#[derive(Debug, Clone, PartialEq)]
enum Seen {
    Start(&'static str, u64),
    Step(u64, Option<f64>),
    Finish,
    Note(String),
}

fn seen(e: Event<'_>) -> Seen {
    match e {
        Event::Start { stage, len } => Seen::Start(stage, len),
        Event::Step { done, best } => Seen::Step(done, best),
        Event::Finish => Seen::Finish,
        Event::Note(n) => Seen::Note(n.to_string()),
    }
}

/// `search_wall_s` and `evaluations_per_s` are wall-clock numbers: everything else must match.
fn without_wall(mut v: serde_json::Value) -> serde_json::Value {
    let o = v.as_object_mut().expect("object");
    o.remove("search_wall_s");
    o.remove("evaluations_per_s");
    v
}

fn straight_options() -> ScenarioOptions {
    ScenarioOptions {
        scenario: "straight".into(),
        sensors: "wheel+gyro".parse().expect("set"),
        filter: reckon::fusion::FilterName::Ekf,
        seeds: 2,
        seed: None,
        validation_seeds: Some(1),
        objective: Objective::Nll,
        params: vec!["q_position".into(), "q_orientation".into()],
        config: None,
        drift_times: vec![5.0, 30.0, 60.0],
        sample_s: 1.0,
        max_iters: 6,
        tolerance: 2e-3,
        allow_more_drift: false,
        allow_worse_validation: false,
    }
}

/// `straight`, EKF on wheel+gyro, 2 training seeds and 1 validation seed, 6 iterations over
/// two groups: the engine's file and JSON are the CLI's, byte for byte (wall times aside),
/// with or without an observer, and the observer sees the simulation of 3 runs and one search
/// of as many evaluations as the result counts.
#[test]
fn tune_engine_on_a_scenario_returns_what_the_cli_writes() {
    let opts = straight_options();
    let events = Mutex::new(Vec::new());
    let observe = |e: Event<'_>| events.lock().expect("events").push(seen(e));
    let tuned = tune_scenario(&opts, Some(&observe)).expect("tunes");
    let quiet = tune_scenario(&opts, None).expect("tunes without an observer");
    assert_eq!(tuned.text, quiet.text);

    let out = tmp("cli.yaml");
    let cli = reckon()
        .args([
            "tune",
            "--scenario",
            "straight",
            "--sensors",
            "wheel+gyro",
            "--seeds",
            "2",
            "--validation-seeds",
            "1",
            "--max-iters",
            "6",
            "--params",
            "q_position,q_orientation",
            "--json",
            "-o",
        ])
        .arg(&out)
        .output()
        .expect("runs");
    let json = common::success_json(&cli);
    assert_eq!(
        std::fs::read_to_string(&out).expect("written"),
        tuned.text,
        "the engine's text is the file the CLI writes"
    );
    assert_eq!(without_wall(json), without_wall(tuned.json(&out)));

    let events = events.into_inner().expect("events");
    // 3 runs simulated (in parallel: the steps arrive in any order, each count once)
    assert_eq!(events[0], Seen::Start("simulating", 3));
    let mut sims: Vec<u64> = events[1..4]
        .iter()
        .map(|e| match e {
            Seen::Step(d, None) => *d,
            other => panic!("a simulation step, got {other:?}"),
        })
        .collect();
    sims.sort_unstable();
    assert_eq!(sims, [1, 2, 3]);
    assert_eq!(events[4], Seen::Finish);
    // one search (the first drifts no more than the base here: no guard), its bar sized
    // 2·6 iterations + 2 parameters + 1
    assert_eq!(events[5], Seen::Start("tuning", 15));
    assert_eq!(tuned.guard, serde_json::Value::Null);
    let steps: Vec<(u64, f64)> = events[6..events.len() - 1]
        .iter()
        .map(|e| match e {
            Seen::Step(d, Some(b)) => (*d, *b),
            other => panic!("a search step, got {other:?}"),
        })
        .collect();
    assert_eq!(events.last(), Some(&Seen::Finish));
    let counts: Vec<u64> = steps.iter().map(|s| s.0).collect();
    assert_eq!(
        counts,
        (1..=tuned.found.evaluations as u64).collect::<Vec<_>>()
    );
    // the best cost never rises and ends at the search's result
    assert!(steps.windows(2).all(|w| w[1].1 <= w[0].1), "{steps:?}");
    assert_eq!(steps.last().expect("steps").1, tuned.found.cost);
}

fn husky_dir() -> Option<PathBuf> {
    let p = match std::env::var("RECKON_TEST_DATA") {
        Ok(d) => PathBuf::from(d),
        Err(_) => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    let dir = p.join("robot_localization");
    dir.join("test1.bag").exists().then_some(dir)
}

fn recording_options(input: PathBuf, config: PathBuf) -> RecordingOptions {
    RecordingOptions {
        input,
        filter: reckon::fusion::FilterName::Ekf,
        config,
        node: None,
        params: Vec::new(),
        split: 0.5,
        tf: Vec::new(),
        remap: Vec::new(),
        max_iters: 10,
        tolerance: 2e-3,
        allow_worse_validation: false,
    }
}

/// The options' checks name the flag and the value, before anything is read.
#[test]
fn tune_engine_recording_options_name_the_bad_value() {
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml");
    let mut opts = recording_options(here.clone(), here);
    opts.split = 1.5;
    let e = tune_recording(&opts, None)
        .expect_err("split 1.5")
        .to_string();
    assert_eq!(e, "--split 1.5: expected a fraction between 0 and 1");
    opts.input = PathBuf::from("/nonexistent/drive.bag");
    let e = opts.check().expect_err("missing input").to_string();
    assert_eq!(e, "/nonexistent/drive.bag: no such file or folder");
}

/// The Husky bag with its robot_localization EKF file: the engine's file and JSON are the
/// CLI's (wall time aside), and the search's steps count its evaluations.
#[test]
fn tune_engine_on_the_husky_bag_returns_what_the_cli_writes() {
    let Some(dir) = husky_dir() else {
        eprintln!("skipped: shared Husky data not found");
        return;
    };
    let opts = recording_options(dir.join("test1.bag"), dir.join("ekf_bag1.yaml"));
    let events = Mutex::new(Vec::new());
    let observe = |e: Event<'_>| events.lock().expect("events").push(seen(e));
    let tuned = tune_recording(&opts, Some(&observe)).expect("tunes");
    let out = tmp("husky.yaml");
    let cli = reckon()
        .arg("tune")
        .arg(&opts.input)
        .args(["--objective", "innovations", "--max-iters", "10", "--json"])
        .arg("--config")
        .arg(&opts.config)
        .arg("-o")
        .arg(&out)
        .output()
        .expect("runs");
    let json = common::success_json(&cli);
    assert_eq!(std::fs::read_to_string(&out).expect("written"), tuned.text);
    assert_eq!(without_wall(json), without_wall(tuned.json(&opts, &out)));
    let events = events.into_inner().expect("events");
    let steps = events
        .iter()
        .filter(|e| matches!(e, Seen::Step(_, Some(_))))
        .count();
    assert_eq!(steps, tuned.found.evaluations);
    // 5 process-noise groups: 2·10 + 5 + 1
    assert!(events.contains(&Seen::Start("tuning", 26)), "{events:?}");
}

/// An rl configuration in reckon's TOML form loads, but the tuned file is the input YAML
/// edited: tune refused it only after the whole search, with a message naming neither the
/// flag nor the file. Now it is refused before any run, naming both.
#[test]
fn tune_refuses_an_rl_toml_config_before_searching() {
    let cfg = tmp("rl.toml");
    std::fs::write(&cfg, "frequency = 30.0\ntwo_d_mode = true\n").expect("write");
    let want = format!(
        "--config {}: tune writes the tuned rl parameters into the input's robot_localization \
         YAML (changing only process_noise_covariance), and this file holds them in reckon's \
         TOML form: give the rl YAML file",
        cfg.display()
    );
    let mut opts = straight_options();
    opts.config = Some(cfg.clone());
    let events = Mutex::new(Vec::new());
    let observe = |e: Event<'_>| events.lock().expect("events").push(seen(e));
    let e = tune_scenario(&opts, Some(&observe)).expect_err("refused");
    assert_eq!(e.to_string(), want);
    assert!(
        events.into_inner().expect("events").is_empty(),
        "nothing ran"
    );
    let Some(dir) = husky_dir() else {
        eprintln!("skipped the recording half: shared Husky data not found");
        return;
    };
    let opts = recording_options(dir.join("test1.bag"), cfg);
    let events = Mutex::new(Vec::new());
    let observe = |e: Event<'_>| events.lock().expect("events").push(seen(e));
    let e = tune_recording(&opts, Some(&observe)).expect_err("refused");
    assert_eq!(e.to_string(), want);
    assert!(
        events.into_inner().expect("events").is_empty(),
        "no search ran"
    );
}

#[test]
fn tune_refuses_plain_integration_naming_it_whatever_the_output() {
    // plain integration has no noise parameters; the -o extension is not the problem
    let d = tmp("plain");
    std::fs::create_dir_all(&d).expect("tmp dir");
    for out in ["p.yaml", "p.toml"] {
        let o = reckon()
            .args(["tune", "--scenario", "straight", "--filter", "plain"])
            .args(["--sensors", "wheel+gyro", "--seeds", "1", "-o"])
            .arg(d.join(out))
            .output()
            .expect("runs");
        assert_eq!(o.status.code(), Some(1));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("--filter plain: plain integration has no noise parameters to tune"),
            "{err}"
        );
        assert!(!d.join(out).exists());
    }
}
