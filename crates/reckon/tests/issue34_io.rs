//! Issue 34, outputs: a command whose standard output fails replaces no output (D3); an
//! output that is a dangling symbolic link is written to the file it names (D4); a build
//! without the `ros2` feature says how to get the live commands.

mod issue17_common;
use issue17_common::*;
use std::path::Path;
use std::process::{Command, Output, Stdio};

/// Runs `reckon args` with standard output on `/dev/full` (every write fails: ENOSPC).
fn to_dev_full(args: &[&str]) -> Output {
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .expect("/dev/full");
    Command::new(env!("CARGO_BIN_EXE_reckon"))
        .args(args)
        .stdout(Stdio::from(full))
        .output()
        .unwrap()
}

/// A short scenario file (6 s straight).
fn scenario_file(dir: &Path) -> String {
    let p = dir.join("sc.toml");
    std::fs::write(
        &p,
        "name = \"short\"\nduration_s = 6.0\n[route]\ncommands = [{ t = 0.0, speed_mps = 1.0, \
         steer_rad = 0.0 }]\nend_s = 6.0\n",
    )
    .unwrap();
    s(&p).to_string()
}

/// A one-configuration `advise` search space.
fn tiny_space(dir: &Path) -> String {
    let p = dir.join("space.toml");
    std::fs::write(
        &p,
        "sensor_sets = [\"wheel\"]\nfilters = [\"ekf\"]\nencoder_ticks = [1024]\n\
         encoder_rates_hz = [50.0]\n",
    )
    .unwrap();
    s(&p).to_string()
}

fn advise(sc: &str, space: &str, extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = [
        "advise",
        "--scenario",
        sc,
        "--space",
        space,
        "--seeds",
        "1",
        "--min-seeds",
        "1",
        "--require",
        "p95 drift at 2 s <= 100 m",
    ]
    .map(String::from)
    .to_vec();
    v.extend(extra.iter().map(|x| x.to_string()));
    v
}

#[test]
fn issue34_a_command_whose_stdout_fails_replaces_no_output() {
    let d = scratch("34-stdout");
    let sc = scenario_file(&d);
    let space = tiny_space(&d);
    let part = d.join("part.json");
    let shard = advise(&sc, &space, &["--shard", "0/1", "-o", s(&part)]);
    let o = reckon(&shard.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", stderr(&o));
    let out = |name: &str| s(&d.join(name)).to_string();
    let cases: Vec<(String, Vec<String>)> = vec![
        (
            out("sim.mcap"),
            [
                "simulate",
                "--scenario",
                &sc,
                "--json",
                "-o",
                &out("sim.mcap"),
            ]
            .map(String::from)
            .to_vec(),
        ),
        (
            out("runs.csv"),
            [
                "study",
                "--scenario",
                &sc,
                "--seeds",
                "1",
                "--filters",
                "ekf",
                "--sensors",
                "wheel",
                "--drift-times",
                "1",
                "--csv",
                &out("runs.csv"),
            ]
            .map(String::from)
            .to_vec(),
        ),
        (
            out("study.html"),
            [
                "study",
                "--scenario",
                &sc,
                "--seeds",
                "1",
                "--filters",
                "ekf",
                "--sensors",
                "wheel",
                "--drift-times",
                "1",
                "--json",
                "--report",
                &out("study.html"),
            ]
            .map(String::from)
            .to_vec(),
        ),
        (
            out("advise.html"),
            advise(&sc, &space, &["--report", &out("advise.html")]),
        ),
        (
            out("advise.json"),
            advise(&sc, &space, &["--json", "-o", &out("advise.json")]),
        ),
        (
            out("merge.html"),
            ["merge", s(&part), "--report", &out("merge.html")]
                .map(String::from)
                .to_vec(),
        ),
        (
            out("tuned.yaml"),
            [
                "tune",
                "--scenario",
                &sc,
                "--sensors",
                "wheel",
                "--filter",
                "ekf",
                "--seeds",
                "1",
                "--validation-seeds",
                "1",
                "--max-iters",
                "1",
                "-o",
                &out("tuned.yaml"),
            ]
            .map(String::from)
            .to_vec(),
        ),
    ];
    for (path, args) in &cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        std::fs::write(path, b"keep me").unwrap();
        let o = to_dev_full(&args);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert!(e.contains("standard output"), "{args:?}: {e}");
        assert_eq!(
            std::fs::read(path).unwrap(),
            b"keep me",
            "{args:?} replaced its output though its standard output failed"
        );
        assert!(
            !listing(&d).iter().any(|n| n.contains(".tmp-")),
            "{args:?}: {:?}",
            listing(&d)
        );
        // the same command with a working standard output does replace it
        let o = Command::new(env!("CARGO_BIN_EXE_reckon"))
            .args(&args)
            .stdout(Stdio::null())
            .output()
            .unwrap();
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        assert_ne!(std::fs::read(path).unwrap(), b"keep me", "{args:?}");
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn issue34_a_dangling_symlink_output_is_written_to_the_file_it_names() {
    let d = scratch("34-dangling");
    std::fs::create_dir(d.join("data")).unwrap();
    let link = d.join("drive.mcap");
    std::os::unix::fs::symlink("data/real.mcap", &link).unwrap();
    let o = reckon(&[
        "simulate",
        "--scenario",
        "straight",
        "--duration",
        "2",
        "-o",
        s(&link),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let t = std::fs::symlink_metadata(&link).unwrap().file_type();
    assert!(t.is_symlink(), "the link was replaced by a regular file");
    let real = d.join("data/real.mcap");
    assert!(std::fs::metadata(&real).unwrap().len() > 1000);
    let o = reckon(&["info", s(&real)]);
    assert!(o.status.success(), "{}", stderr(&o));
    // a dangling link into a missing folder: refused before any work, naming the folder
    let bad = d.join("bad.mcap");
    std::os::unix::fs::symlink("nowhere/x.mcap", &bad).unwrap();
    let o = reckon(&["simulate", "--scenario", "straight", "-o", s(&bad)]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("nowhere") && e.contains("does not exist"), "{e}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[cfg(not(feature = "ros2"))]
#[test]
fn issue34_a_default_build_says_how_to_get_the_live_commands() {
    for cmd in ["node", "play", "record"] {
        let o = reckon(&[cmd, "--duration", "1"]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{cmd}: {e}");
        assert!(
            e.contains(&format!("`reckon {cmd}`")) && e.contains("--features ros2"),
            "{cmd}: {e}"
        );
        assert!(!e.contains("unrecognized subcommand"), "{cmd}: {e}");
    }
    // any other unknown name stays clap's usage error
    let o = reckon(&["nodes"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("unrecognized subcommand"));
}
