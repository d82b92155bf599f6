//! Issue 17, classes 1, 2, 6 and 9: every command that writes follows one output rule.
//! A device node survives as a device, an output that is (or lies inside) an input is
//! refused, a failing `fuse` leaves no output, and an output's folder must exist.

mod issue17_common;
use issue17_common::*;
use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};

/// A short scenario file (an input for simulate and study).
fn scenario_file(dir: &Path) -> PathBuf {
    let p = dir.join("sc.toml");
    std::fs::write(
        &p,
        "name = \"short\"\nduration_s = 6.0\n[route]\ncommands = [{ t = 0.0, speed_mps = 1.0, \
         steer_rad = 0.0 }]\nend_s = 6.0\n",
    )
    .unwrap();
    p
}

/// A one-configuration `advise` search space (beside the scenario file).
fn tiny_space(dir: &Path) -> PathBuf {
    let p = dir.join("space.toml");
    std::fs::write(
        &p,
        "sensor_sets = [\"wheel\"]\nfilters = [\"ekf\"]\nencoder_ticks = [1024]\n\
         encoder_rates_hz = [50.0]\n",
    )
    .unwrap();
    p
}

/// `reckon advise` of the tiny space on `sc`, one seed, then `extra`.
fn advise<'a>(sc: &'a str, space: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec![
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
    ];
    v.extend_from_slice(extra);
    v
}

/// Every writing command, its output flag pointed at `out` (whose name gives the format).
fn writers<'a>(sc: &'a str, space: &'a str, rec: &'a str, out: &'a str) -> Vec<Vec<&'a str>> {
    vec![
        advise(sc, space, &["--report", out]),
        advise(sc, space, &["-o", out]),
        vec!["simulate", "--scenario", sc, "-o", out],
        vec!["fuse", rec, "--sensors", "wheel+gyro", "-o", out],
        vec![
            "fuse",
            rec,
            "--sensors",
            "wheel+gyro",
            "--filter",
            "eskf",
            "-o",
            out,
        ],
        vec![
            "study",
            "--scenario",
            sc,
            "--seeds",
            "1",
            "--filters",
            "ekf",
            "--sensors",
            "wheel",
            "--drift-times",
            "1",
            "--csv",
            out,
        ],
        vec![
            "study",
            "--scenario",
            sc,
            "--seeds",
            "1",
            "--filters",
            "ekf",
            "--sensors",
            "wheel",
            "--drift-times",
            "1",
            "--report",
            out,
        ],
    ]
}

fn mknod_null(path: &Path) -> bool {
    std::process::Command::new("mknod")
        .args([s(path), "c", "1", "3"])
        .status()
        .is_ok_and(|st| st.success())
}

#[test]
fn issue17_a_device_node_output_is_written_through_never_replaced() {
    let d = scratch("device");
    let sc = scenario_file(&d);
    let rec = simulated(&d, "in.mcap", "3");
    let null = d.join("null.mcap");
    if !mknod_null(&null) {
        eprintln!("mknod is not permitted here: /dev/null itself is the device");
    }
    let target: PathBuf = if null.exists() {
        null
    } else {
        PathBuf::from("/dev/null")
    };
    let space = tiny_space(&d);
    for args in writers(s(&sc), s(&space), s(&rec), s(&target)) {
        let o = reckon(&args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        let t = std::fs::metadata(&target).unwrap().file_type();
        assert!(t.is_char_device(), "{args:?} replaced the device node");
    }
    // a .tum output onto a device too (the format comes from the name)
    let tum = d.join("null.tum");
    if mknod_null(&tum) {
        let o = reckon(&["fuse", s(&rec), "--sensors", "wheel+gyro", "-o", s(&tum)]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(
            std::fs::metadata(&tum)
                .unwrap()
                .file_type()
                .is_char_device()
        );
    }
    // no temporary left beside it
    assert!(
        listing(&d).iter().all(|n| !n.contains(".tmp-")),
        "{:?}",
        listing(&d)
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn issue17_an_output_that_is_or_lies_inside_an_input_is_refused() {
    let d = scratch("same");
    let sc = scenario_file(&d);
    let rec = simulated(&d, "in.mcap", "3");
    let csv = csv_recording(&d, "csvdir", 2, &[]);
    let cfg = imu_config(&d, "");
    let space = tiny_space(&d);
    let inputs = [&sc, &rec, &csv.join("imu.csv"), &cfg, &space];
    let before: Vec<Vec<u8>> = inputs.iter().map(|p| std::fs::read(p).unwrap()).collect();
    let hard = d.join("hard.mcap");
    std::fs::hard_link(&rec, &hard).unwrap();
    let cases: Vec<Vec<&str>> = vec![
        vec!["fuse", s(&rec), "--sensors", "wheel+gyro", "-o", s(&rec)],
        vec!["fuse", s(&rec), "--sensors", "wheel+gyro", "-o", s(&hard)],
        vec![
            "fuse",
            s(&rec),
            "--sensors",
            "wheel+gyro",
            "--filter",
            "eskf",
            "-o",
            s(&rec),
        ],
        vec!["fuse", s(&csv), "--config", s(&cfg), "-o", "CSV/imu.csv"],
        vec!["fuse", s(&csv), "--config", s(&cfg), "-o", "CSV/new.tum"],
        vec![
            "fuse",
            s(&csv),
            "--config",
            s(&cfg),
            "-o",
            "CSV/../imu.yaml.csv",
        ],
        vec!["simulate", "--scenario", s(&sc), "-o", s(&sc)],
        advise(s(&sc), s(&space), &["-o", s(&sc)]),
        advise(s(&sc), s(&space), &["--report", s(&space)]),
        vec![
            "tune",
            "--scenario",
            s(&sc),
            "--sensors",
            "wheel",
            "--seeds",
            "1",
            "--config",
            s(&cfg),
            "-o",
            s(&cfg),
        ],
        vec![
            "study",
            "--scenario",
            s(&sc),
            "--seeds",
            "1",
            "--csv",
            s(&sc),
        ],
        vec![
            "study",
            "--scenario",
            s(&sc),
            "--seeds",
            "1",
            "--report",
            s(&sc),
        ],
    ];
    let csv_s = s(&csv).to_string();
    for case in cases {
        let args: Vec<String> = case.iter().map(|a| a.replace("CSV", &csv_s)).collect();
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = reckon(&args);
        let e = stderr(&o);
        if args.last().unwrap().ends_with("imu.yaml.csv") {
            // not an input: allowed (a neighbour of the config, not the config)
            assert!(o.status.success(), "{args:?}: {e}");
            continue;
        }
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert!(
            e.contains("is the input") || e.contains("inside the input folder"),
            "{args:?}: {e}"
        );
    }
    let o = reckon(&["fuse", s(&csv), "--config", s(&cfg), "-o", s(&cfg)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    for (p, b) in inputs.iter().zip(&before) {
        assert_eq!(&std::fs::read(p).unwrap(), b, "{} changed", p.display());
    }
    assert_eq!(listing(&csv), vec!["imu.csv"]);
    std::fs::remove_dir_all(&d).unwrap();
}

/// A CSV recording with `/imu` and a truth odometry topic whose rows are `truth`
/// (`t,stamp,x`).
fn with_truth(dir: &Path, name: &str, truth: &[(&str, &str, &str)]) -> PathBuf {
    let d = csv_recording(dir, name, 2, &[]);
    let mut text = String::from(
        "# topic: /simulation/p3d\n# type: nav_msgs/msg/Odometry\nt,stamp,pose.pose.position.x\n",
    );
    for (t, stamp, x) in truth {
        text.push_str(&format!("{t},{stamp},{x}\n"));
    }
    std::fs::write(d.join("truth.csv"), text).unwrap();
    d
}

#[test]
fn issue17_a_failing_fuse_leaves_no_output() {
    let d = scratch("fail");
    let out = d.join("out.tum");
    // no estimate: the configured topic is there but no entry of it is fused
    let csv = csv_recording(&d, "csv", 2, &[]);
    let none = d.join("none.yaml");
    std::fs::write(&none, "frequency: 30\nimu0: /imu\nimu0_config: [false, false, false, false, false, false, false, false, false, false, false, false, false, false, false]\n").unwrap();
    let o = reckon(&["fuse", s(&csv), "--config", s(&none), "-o", s(&out)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("never produced an estimate"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
    let cfg = imu_config(&d, "");
    // the metrics (`--json`) fail after the estimates were written: a truth with inf, a
    // truth stamp going back; the message names the file and the topic
    let inf = with_truth(
        &d,
        "inf",
        &[
            ("0.5", "0.5", "0"),
            ("1.0", "1.0", "inf"),
            ("1.5", "1.5", "1"),
        ],
    );
    let back = with_truth(
        &d,
        "back",
        &[
            ("0.5", "0.5", "0"),
            ("1.0", "1.0", "0.5"),
            ("1.5", "0.7", "1"),
        ],
    );
    for (rec, what) in [(&inf, "not finite"), (&back, "before the previous stamp")] {
        for fmt in ["out.tum", "out.mcap", "out.csv"] {
            let out = d.join(fmt);
            let o = reckon(&["fuse", s(rec), "--config", s(&cfg), "--json", "-o", s(&out)]);
            let e = stderr(&o);
            assert_eq!(o.status.code(), Some(1), "{e}");
            assert!(
                e.contains(s(rec)) && e.contains("/simulation/p3d") && e.contains(what),
                "{e}"
            );
            assert!(!out.exists(), "{} left behind", out.display());
        }
        // without --json no metrics are made and the truth is not read: the run succeeds
        let out = d.join("plain.tum");
        let o = reckon(&["fuse", s(rec), "--config", s(&cfg), "-o", s(&out)]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        std::fs::remove_file(&out).unwrap();
    }
    assert!(
        listing(&d).iter().all(|n| !n.starts_with('.')),
        "{:?}",
        listing(&d)
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn issue17_one_folder_rule_for_every_output() {
    let d = scratch("folder");
    let sc = scenario_file(&d);
    let rec = simulated(&d, "in.mcap", "3");
    let space = tiny_space(&d);
    let nope = d.join("nope");
    for out in ["nope/x.mcap", "nope/x.csv", "nope/x.html", "nope/x.tum"] {
        let out = d.join(out);
        for args in writers(s(&sc), s(&space), s(&rec), s(&out)) {
            let o = reckon(&args);
            let e = stderr(&o);
            assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
            assert!(e.contains("does not exist"), "{args:?}: {e}");
            assert!(!nope.exists(), "{args:?} created {}", nope.display());
        }
    }
    // demo: --out is the output folder itself (created at the end); its parent must exist
    let o = reckon(&["demo", "--seeds", "1", "--out", s(&d.join("nope/deeper"))]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(!nope.exists());
    // advise --emit DIR: the same folder rule as demo --out
    let deeper = d.join("nope/deeper");
    let o = reckon(&advise(s(&sc), s(&space), &["--emit", s(&deeper)]));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(!nope.exists());
    let emit = d.join("emitted");
    let o = reckon(&advise(s(&sc), s(&space), &["--emit", s(&emit)]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(emit.join("scenario.toml").is_file());
    std::fs::remove_dir_all(&d).unwrap();
}
