//! Issue 33: `advise --shard auto` under simulated job arrays. The cluster recipes in
//! docs/cluster run as they are — the Slurm batch script with the variables of a 4-task array
//! (`--array=1-13:4`), the Kubernetes manifest's command with JOB_COMPLETION_INDEX 0…3, and
//! AWS Batch's variables — as 4 local processes each; every set of parts merges to the
//! single run's `--json` answer byte for byte; a retried task rewrites its part identically; a
//! missing part is named.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const REQUIRE: &str = "p95 drift at 20 s <= 5 m";
const ADVISE_ARGS: &str = "--scenario straight --space space.toml --seeds 2 --min-seeds 2";

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A command with no scheduler variables of the machine the test runs on.
fn clean(mut c: Command) -> Command {
    for (k, _) in std::env::vars() {
        if k.starts_with("SLURM_") || k.starts_with("AWS_BATCH_") || k == "JOB_COMPLETION_INDEX" {
            c.env_remove(k);
        }
    }
    c
}

fn reckon() -> Command {
    clean(Command::new(env!("CARGO_BIN_EXE_reckon")))
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("reckon-issue33-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("tmp dir");
    std::fs::write(
        d.join("space.toml"),
        "sensor_sets = [\"wheel\", \"wheel+gyro\"]\nfilters = [\"ekf\"]\nimu_grades = [\"cheap\"]\n\
         imu_rates_hz = [100.0]\nencoder_ticks = [256, 1024, 4096, 16384]\n",
    )
    .expect("write");
    d
}

/// Runs the commands at once (4 local "tasks") and checks each succeeded.
fn all(cmds: Vec<Command>) -> Vec<Output> {
    let children: Vec<_> = cmds
        .into_iter()
        .map(|mut c| {
            c.stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .expect("spawn")
        })
        .collect();
    children
        .into_iter()
        .map(|c| {
            let out = c.wait_with_output().expect("wait");
            common::assert_success(&out);
            out
        })
        .collect()
}

fn merge(d: &Path, parts: &str) -> Output {
    let dir = d.join(parts);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("parts")
        .map(|e| e.expect("entry").path())
        .collect();
    files.sort();
    reckon()
        .current_dir(d)
        .arg("merge")
        .args(&files)
        .arg("--json")
        .output()
        .expect("runs")
}

/// The script of the Kubernetes manifest's container (the block under `args: - |`).
fn k8s_script() -> String {
    let yaml = std::fs::read_to_string(repo().join("docs/cluster/k8s-indexed-job.yaml"))
        .expect("manifest");
    let mut lines = yaml.lines().skip_while(|l| l.trim() != "- |").skip(1);
    let first = lines.next().expect("a script line");
    let indent = first.len() - first.trim_start().len();
    let mut script = vec![first.trim_start().to_string()];
    for l in lines {
        if !l.trim().is_empty() && l.len() - l.trim_start().len() < indent {
            break;
        }
        script.push(l.get(indent..).unwrap_or("").to_string());
    }
    script.join("\n")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn issue33_shard_auto_under_slurm_kubernetes_and_aws_merges_to_the_single_run() {
    let d = tmpdir("auto");
    let single = reckon()
        .current_dir(&d)
        .args(["advise", "--require", REQUIRE])
        .args(ADVISE_ARGS.split(' '))
        .arg("--json")
        .output()
        .expect("runs");
    common::assert_success(&single);
    let bin = env!("CARGO_BIN_EXE_reckon");
    let task_env = |c: &mut Command, parts: &str| {
        c.current_dir(&d)
            .env("RECKON", bin)
            .env("PARTS", parts)
            .env("REQUIRE", REQUIRE)
            .env("ADVISE_ARGS", ADVISE_ARGS);
    };

    // Slurm: sbatch --array=1-13:4 gives tasks 1, 5, 9, 13
    let slurm_task = |id: usize| {
        let mut c = clean(Command::new("bash"));
        c.arg(repo().join("docs/cluster/slurm.sbatch"));
        task_env(&mut c, "slurm");
        c.env("SLURM_ARRAY_TASK_ID", id.to_string())
            .env("SLURM_ARRAY_TASK_MIN", "1")
            .env("SLURM_ARRAY_TASK_STEP", "4")
            .env("SLURM_ARRAY_TASK_COUNT", "4");
        c
    };
    let outs = all([1, 5, 9, 13].into_iter().map(slurm_task).collect());
    assert!(
        stderr(&outs[1]).contains("Slurm job array: task 5 of 4")
            && stderr(&outs[1]).contains("shard 1/4"),
        "{}",
        stderr(&outs[1])
    );
    let m = merge(&d, "slurm");
    common::assert_success(&m);
    assert_eq!(
        m.stdout, single.stdout,
        "Slurm parts merge to the single run"
    );

    // a retried task rewrites its part with the same bytes
    let before = std::fs::read(d.join("slurm/part-2.json")).expect("part");
    all(vec![slurm_task(9)]);
    assert_eq!(
        std::fs::read(d.join("slurm/part-2.json")).expect("part"),
        before
    );
    assert_eq!(merge(&d, "slurm").stdout, single.stdout);

    // Kubernetes: the manifest's script with JOB_COMPLETION_INDEX 0..3
    let script = k8s_script();
    assert!(
        script.contains("--shard auto --shards \"$SHARDS\""),
        "{script}"
    );
    let outs = all((0..4)
        .map(|i| {
            let mut c = clean(Command::new("sh"));
            c.args(["-c", &script]);
            task_env(&mut c, "k8s");
            c.env("SHARDS", "4")
                .env("JOB_COMPLETION_INDEX", i.to_string());
            c
        })
        .collect());
    assert!(stderr(&outs[3]).contains("Kubernetes Indexed Job: JOB_COMPLETION_INDEX=3"));
    assert_eq!(merge(&d, "k8s").stdout, single.stdout, "Kubernetes parts");

    // AWS Batch array job of size 4
    std::fs::create_dir_all(d.join("aws")).expect("dir");
    let outs = all((0..4)
        .map(|i| {
            let mut c = reckon();
            c.current_dir(&d)
                .args(["advise", "--require", REQUIRE])
                .args(ADVISE_ARGS.split(' '))
                .args(["--shard", "auto", "-o", "aws/part-{index}.json"])
                .env("AWS_BATCH_JOB_ARRAY_INDEX", i.to_string())
                .env("AWS_BATCH_JOB_ARRAY_SIZE", "4");
            c
        })
        .collect());
    assert!(stderr(&outs[0]).contains("AWS Batch array job"));
    assert_eq!(merge(&d, "aws").stdout, single.stdout, "AWS Batch parts");

    // a missing part is named
    std::fs::remove_file(d.join("aws/part-3.json")).expect("rm");
    let m = merge(&d, "aws");
    assert_eq!(m.status.code(), Some(1));
    assert!(stderr(&m).contains("3/4 missing"), "{}", stderr(&m));
    std::fs::remove_dir_all(&d).expect("clean up");
}

#[test]
fn issue33_shard_auto_without_or_with_contradicting_variables_names_them() {
    let d = tmpdir("bad");
    let run = |env: &[(&str, &str)], extra: &[&str]| {
        let mut c = reckon();
        c.current_dir(&d)
            .args(["advise", "--require", REQUIRE])
            .args(ADVISE_ARGS.split(' '))
            .args(["--shard", "auto", "-o", "p-{index}.json"])
            .args(extra);
        for (k, v) in env {
            c.env(k, v);
        }
        c.output().expect("runs")
    };
    let refused = |o: &Output, want: &str| {
        assert_eq!(o.status.code(), Some(1), "{}", stderr(o));
        assert!(stderr(o).contains(want), "`{want}` not in {}", stderr(o));
    };
    refused(&run(&[], &[]), "no job-array variables are set");
    refused(
        &run(&[("JOB_COMPLETION_INDEX", "1")], &[]),
        "give --shards N",
    );
    refused(
        &run(
            &[
                ("JOB_COMPLETION_INDEX", "1"),
                ("AWS_BATCH_JOB_ARRAY_INDEX", "1"),
            ],
            &["--shards", "4"],
        ),
        "JOB_COMPLETION_INDEX=1, AWS_BATCH_JOB_ARRAY_INDEX=1",
    );
    refused(
        &run(
            &[
                ("AWS_BATCH_JOB_ARRAY_INDEX", "1"),
                ("AWS_BATCH_JOB_ARRAY_SIZE", "4"),
            ],
            &["--shards", "2"],
        ),
        "--shards 2 contradicts AWS_BATCH_JOB_ARRAY_SIZE=4",
    );
    // more shards than the space has hardware groups: the existing check names it
    refused(
        &run(&[("JOB_COMPLETION_INDEX", "0")], &["--shards", "64"]),
        "hardware groups",
    );
    assert!(std::fs::read_dir(&d).expect("dir").all(|e| {
        !e.expect("e")
            .file_name()
            .to_string_lossy()
            .starts_with("p-")
    }));
    std::fs::remove_dir_all(&d).expect("clean up");
}
