//! `study --shard K/N|auto -o part.json` + `reckon merge`: the parts of a study, run as the
//! tasks of a Slurm job array or a Kubernetes Indexed Job, merge into the single run's JSON,
//! table and (but for the wall times) CSV; a retried task changes nothing; missing,
//! duplicated, foreign and edited parts are refused, naming them.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const STUDY: [&str; 10] = [
    "study",
    "--scenario",
    "straight",
    "--seeds",
    "6",
    "--filters",
    "ekf,eskf",
    "--sensors",
    "wheel,wheel+gyro",
    "--drift-times=5,20",
];

/// A command with no scheduler variables of the machine the test runs on.
fn reckon() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_reckon"));
    for (k, _) in std::env::vars() {
        if k.starts_with("SLURM_") || k.starts_with("AWS_BATCH_") || k == "JOB_COMPLETION_INDEX" {
            c.env_remove(k);
        }
    }
    c
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "reckon-issue33-study-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("tmp dir");
    d
}

fn run(c: &mut Command) -> Output {
    let out = c.output().expect("runs");
    common::assert_success(&out);
    out
}

fn merge(d: &Path, parts: &[&str], extra: &[&str]) -> Output {
    reckon()
        .current_dir(d)
        .arg("merge")
        .args(parts)
        .args(extra)
        .output()
        .expect("runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The CSV without its last column (each run's own filter wall time).
fn without_wall(csv: &[u8]) -> Vec<String> {
    String::from_utf8_lossy(csv)
        .lines()
        .map(|l| l.rsplit_once(',').expect("a column").0.to_string())
        .collect()
}

#[test]
fn issue33_study_shards_under_slurm_and_kubernetes_merge_to_the_single_run() {
    let d = tmpdir("merge");
    let single_json = run(reckon().current_dir(&d).args(STUDY).arg("--json")).stdout;
    let single_table = run(reckon()
        .current_dir(&d)
        .args(STUDY)
        .args(["--csv", "single.csv"]))
    .stdout;
    let summary: serde_json::Value = serde_json::from_slice(&single_json).expect("json");
    let rows = summary["rows"].as_array().expect("rows").len();
    assert_eq!(rows, 4, "2 sensor sets × 2 filters");

    // Slurm: sbatch --array=0-3 gives tasks 0…3 of 4; each writes its own part
    for id in 0..4 {
        let out = run(reckon()
            .current_dir(&d)
            .args(STUDY)
            .args(["--shard", "auto", "-o", "slurm-{index}-of-{count}.json"])
            .env("SLURM_ARRAY_TASK_ID", id.to_string())
            .env("SLURM_ARRAY_TASK_MIN", "0")
            .env("SLURM_ARRAY_TASK_STEP", "1")
            .env("SLURM_ARRAY_TASK_COUNT", "4"));
        assert!(
            stderr(&out).contains(&format!("shard {id}/4")),
            "{}",
            stderr(&out)
        );
    }
    let parts = [
        "slurm-0-of-4.json",
        "slurm-1-of-4.json",
        "slurm-2-of-4.json",
        "slurm-3-of-4.json",
    ];
    let merged = merge(&d, &parts, &["--json"]);
    common::assert_success(&merged);
    assert_eq!(
        merged.stdout, single_json,
        "merged JSON is the single run's, byte for byte"
    );
    let table = merge(&d, &parts, &["--csv", "merged.csv"]);
    common::assert_success(&table);
    assert_eq!(
        table.stdout, single_table,
        "merged table is the single run's"
    );
    let single_csv = std::fs::read(d.join("single.csv")).expect("csv");
    let merged_csv = std::fs::read(d.join("merged.csv")).expect("csv");
    // 6 seeds × 2 sensor sets × 2 filters runs and a header, the same but for the wall times
    assert_eq!(without_wall(&merged_csv).len(), 1 + 6 * 2 * 2);
    assert_eq!(without_wall(&merged_csv), without_wall(&single_csv));

    // Kubernetes Indexed Job: the index from JOB_COMPLETION_INDEX, the count from --shards
    for id in 0..3 {
        run(reckon()
            .current_dir(&d)
            .args(STUDY)
            .args(["--shard", "auto", "--shards", "3", "-o", "k8s-{index}.json"])
            .env("JOB_COMPLETION_INDEX", id.to_string()));
    }
    let k8s = ["k8s-0.json", "k8s-1.json", "k8s-2.json"];
    let merged = merge(&d, &k8s, &["--json"]);
    common::assert_success(&merged);
    assert_eq!(
        merged.stdout, single_json,
        "3 shards give the same answer as 4 and as 1"
    );

    // a retried task overwrites its part with the same runs: the answer does not change
    let runs_of = |name: &str| {
        let text = std::fs::read_to_string(d.join(name)).expect("part");
        let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
        for r in v["runs"].as_array_mut().expect("runs") {
            r.as_object_mut().expect("run").remove("filter_wall_s");
        }
        v
    };
    let before = runs_of("slurm-2-of-4.json");
    run(reckon().current_dir(&d).args(STUDY).args([
        "--shard",
        "2/4",
        "-o",
        "slurm-{index}-of-{count}.json",
    ]));
    assert_eq!(
        runs_of("slurm-2-of-4.json"),
        before,
        "the same runs but for the wall times"
    );
    assert_eq!(merge(&d, &parts, &["--json"]).stdout, single_json);

    // a missing part is named; a duplicated one names both files; a foreign one too
    let missing = merge(&d, &parts[..3], &["--json"]);
    assert_eq!(missing.status.code(), Some(1));
    assert!(
        stderr(&missing).contains("shard(s) 3/4 missing"),
        "{}",
        stderr(&missing)
    );
    let dup = merge(&d, &[parts[0], parts[1], parts[1], parts[2]], &["--json"]);
    assert_eq!(dup.status.code(), Some(1));
    assert!(stderr(&dup).contains("both shard 1/4"), "{}", stderr(&dup));
    let mixed = merge(&d, &[parts[0], parts[1], parts[2], k8s[0]], &["--json"]);
    assert_eq!(mixed.status.code(), Some(1));
    assert!(stderr(&mixed).contains("k8s-0.json"), "{}", stderr(&mixed));
    let other = reckon()
        .current_dir(&d)
        .args(STUDY)
        .args(["--seed", "99", "--shard", "3/4", "-o", "other-3.json"])
        .output()
        .expect("runs");
    common::assert_success(&other);
    let foreign = merge(
        &d,
        &[parts[0], parts[1], parts[2], "other-3.json"],
        &["--json"],
    );
    assert_eq!(foreign.status.code(), Some(1));
    assert!(
        stderr(&foreign).contains("other-3.json is a part of another study"),
        "{}",
        stderr(&foreign)
    );

    // an edited part: a negative drift is refused, naming the file and the run
    let text = std::fs::read_to_string(d.join(parts[1])).expect("part");
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    v["runs"][0]["drift_m"][0] = serde_json::json!(-1.0);
    std::fs::write(d.join("edited-1.json"), v.to_string()).expect("write");
    let edited = merge(
        &d,
        &[parts[0], "edited-1.json", parts[2], parts[3]],
        &["--json"],
    );
    assert_eq!(edited.status.code(), Some(1));
    assert!(
        stderr(&edited).contains("edited-1.json: seed 1") && stderr(&edited).contains("≥ 0"),
        "{}",
        stderr(&edited)
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn issue33_study_shard_flags_are_checked_before_any_work() {
    let d = tmpdir("flags");
    let no_o = reckon()
        .current_dir(&d)
        .args(STUDY)
        .args(["--shard", "0/2"])
        .output()
        .expect("runs");
    assert_eq!(no_o.status.code(), Some(1));
    assert!(
        stderr(&no_o).contains("give -o part.json"),
        "{}",
        stderr(&no_o)
    );
    let json = reckon()
        .current_dir(&d)
        .args(STUDY)
        .args(["--shard", "0/2", "-o", "p.json", "--json"])
        .output()
        .expect("runs");
    assert_eq!(json.status.code(), Some(1));
    assert!(
        stderr(&json).contains("to `reckon merge`"),
        "{}",
        stderr(&json)
    );
    let bad = reckon()
        .current_dir(&d)
        .args(STUDY)
        .args(["--shard", "2/2", "-o", "p.json"])
        .output()
        .expect("runs");
    assert_eq!(bad.status.code(), Some(1));
    assert!(stderr(&bad).contains("0 ≤ K < N"), "{}", stderr(&bad));
    let auto = reckon()
        .current_dir(&d)
        .args(STUDY)
        .args(["--shard", "auto", "-o", "p.json"])
        .output()
        .expect("runs");
    assert_eq!(auto.status.code(), Some(1), "{}", stderr(&auto));
    assert!(
        !d.join("p.json").exists(),
        "no part written by a refused run"
    );
    let _ = std::fs::remove_dir_all(&d);
}
