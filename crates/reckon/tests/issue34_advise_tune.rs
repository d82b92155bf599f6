//! Issue 34 on `advise`, `merge` and `tune`: bad numbers are refused before any work with an
//! error naming the flag or key and the value (exit 1, no output written); `merge` re-checks
//! the parts it is given; `tune` on a recording writes the starting values when the tuned ones
//! are worse on the held-out part.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn reckon() -> Command {
    Command::new(env!("CARGO_BIN_EXE_reckon"))
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("reckon-issue34-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("tmp dir");
    d
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Exit 1 with an error containing every one of `want`.
fn refused(out: &Output, want: &[&str]) {
    let e = stderr(out);
    assert_eq!(out.status.code(), Some(1), "{e}");
    for w in want {
        assert!(e.contains(w), "`{w}` not in: {e}");
    }
    assert!(!e.contains("internal error"), "{e}");
}

const REQUIRE: &str = "p95 drift at 20 s <= 5 m";

fn advise(d: &Path, extra: &[&str]) -> Output {
    reckon()
        .current_dir(d)
        .args(["advise", "--scenario", "straight", "--require", REQUIRE])
        .args(extra)
        .output()
        .expect("runs")
}

/// C4, C5, C6, S2, P4: the space's rates, list lengths and datasheets, the seed counts and
/// the `--emit` folder are refused before anything is simulated or written.
#[test]
fn issue34_advise_refuses_runaway_spaces_seeds_and_datasheets_before_work() {
    let d = tmpdir("advise-space");
    let space = |name: &str, text: &str| {
        std::fs::write(d.join(name), text).expect("write");
        name.to_string()
    };
    let s = space("imu.toml", "imu_rates_hz = [1e5]\n");
    refused(
        &advise(&d, &["--space", &s, "-o", "out.json"]),
        &["imu.toml", "`imu_rates_hz[0]` = 100000", "at most 10000"],
    );
    let s = space("enc.toml", "encoder_rates_hz = [1e7]\n");
    refused(
        &advise(&d, &["--space", &s]),
        &["`encoder_rates_hz[0]` = 10000000"],
    );
    let long: Vec<String> = (1..=3000).map(|i| format!("{i}.0")).collect();
    let s = space(
        "long.toml",
        &format!("imu_rates_hz = [{}]\n", long.join(", ")),
    );
    refused(
        &advise(&d, &["--space", &s]),
        &["imu_rates_hz = 3000 entries", "at most 1000 entries"],
    );
    let s = space(
        "wide.toml",
        &format!(
            "imu_rates_hz = [{}]\nencoder_ticks = [{}]\n",
            long[..500].join(", "),
            (1..=500)
                .map(|i| i.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    );
    refused(
        &advise(&d, &["--space", &s]),
        &["configurations", "more than the 100000"],
    );
    for bad in ["nan", "-1.0", "1e300"] {
        let s = space(
            "sheet.toml",
            &format!("[imu_datasheet.mine]\nprofile = \"cheap\"\ngyro_noise_density = {bad}\n"),
        );
        refused(
            &advise(&d, &["--space", &s]),
            &["`imu_datasheet.mine.gyro_noise_density` = "],
        );
    }
    refused(
        &advise(&d, &["--seeds", "4294967295"]),
        &["--seeds = 4294967295", "between 1 and 100000"],
    );
    refused(&advise(&d, &["--min-seeds", "0"]), &["--min-seeds = 0"]);
    std::fs::write(d.join("a-file"), "x").expect("write");
    refused(
        &advise(&d, &["--emit", "a-file"]),
        &["--emit a-file: not a folder"],
    );
    assert!(!d.join("out.json").exists());
    std::fs::remove_dir_all(&d).expect("clean up");
}

/// C8: prices of 1e308 summed to infinity, which JSON wrote as null: the run ended in an
/// internal error, and with `--shard` both parts were written (exit 0) for `merge` to refuse.
#[test]
fn issue34_advise_prices_that_overflow_are_refused_and_no_part_is_written() {
    let d = tmpdir("advise-costs");
    std::fs::write(
        d.join("costs.toml"),
        "[encoder]\n256 = 1e308\n1024 = 1e308\n4096 = 1e308\n16384 = 1e308\n",
    )
    .expect("write");
    for k in ["0/2", "1/2"] {
        let out = advise(
            &d,
            &[
                "--costs",
                "costs.toml",
                "--shard",
                k,
                "-o",
                &format!("part{}.json", &k[..1]),
            ],
        );
        refused(
            &out,
            &["costs.toml", "costs `encoder.1024` = 1e308", "1e12"],
        );
    }
    assert!(!d.join("part0.json").exists() && !d.join("part1.json").exists());
    std::fs::remove_dir_all(&d).expect("clean up");
}

/// S6, P4: a part edited by hand (a cost of −5, a p95 of −1, a configuration listed twice) is
/// refused by `merge`, naming the file and what is wrong; the parts as written merge.
#[test]
fn issue34_merge_refuses_hand_edited_parts() {
    let d = tmpdir("merge");
    std::fs::write(
        d.join("space.toml"),
        "sensor_sets = [\"wheel\", \"wheel+gyro\"]\nfilters = [\"ekf\"]\nimu_grades = [\"cheap\"]\n\
         imu_rates_hz = [100.0]\nencoder_ticks = [256, 1024]\n",
    )
    .expect("write");
    for k in 0..2 {
        let out = advise(
            &d,
            &[
                "--space",
                "space.toml",
                "--seeds",
                "2",
                "--min-seeds",
                "2",
                "--shard",
                &format!("{k}/2"),
                "-o",
                &format!("part{k}.json"),
            ],
        );
        common::assert_success(&out);
    }
    let merge = |files: &[&str]| {
        reckon()
            .current_dir(&d)
            .arg("merge")
            .args(files)
            .arg("--json")
            .output()
            .expect("runs")
    };
    common::success_json(&merge(&["part0.json", "part1.json"]));
    let part: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("part1.json")).expect("part")).expect("json");
    let edit = |name: &str, f: &dyn Fn(&mut serde_json::Value)| {
        let mut p = part.clone();
        f(&mut p);
        std::fs::write(d.join(name), p.to_string()).expect("write");
    };
    edit("cost.json", &|p| {
        p["outcomes"][0]["config"]["cost"] = (-5.0).into()
    });
    refused(
        &merge(&["part0.json", "cost.json"]),
        &["cost.json: configuration ", "`cost` is -5"],
    );
    edit("p95.json", &|p| {
        p["outcomes"][0]["metrics"][0]["p95"] = (-1.0).into()
    });
    refused(
        &merge(&["part0.json", "p95.json"]),
        &[
            "p95.json: configuration ",
            "p95 of `20`: -1 is not a finite number ≥ 0",
        ],
    );
    edit("twice.json", &|p| {
        let o = p["outcomes"][0].clone();
        p["outcomes"].as_array_mut().expect("outcomes").push(o);
    });
    let out = merge(&["part0.json", "twice.json"]);
    refused(&out, &["twice.json: configuration ", "is listed twice"]);
    assert!(!stderr(&out).contains("results for"), "{}", stderr(&out));
    refused(
        &merge(&["part0.json", "part0.json"]),
        &["part0.json and part0.json are both shard 0/2"],
    );
    refused(&merge(&["part0.json"]), &["shard(s) 1/2 missing"]);
    std::fs::remove_dir_all(&d).expect("clean up");
}

fn tune(d: &Path, extra: &[&str]) -> Output {
    reckon()
        .current_dir(d)
        .args(["tune", "--scenario", "straight", "--sensors", "wheel+gyro"])
        .args([
            "--seeds",
            "1",
            "--validation-seeds",
            "1",
            "--max-iters",
            "2",
        ])
        .args(extra)
        .args(["-o", "tuned.yaml"])
        .output()
        .expect("runs")
}

/// S4, S11, C6: drift times, the sample interval, the tolerance, the iteration budget and the
/// seed counts are checked before anything is simulated; a drift time past the scenario's
/// dead reckoning (every run would score the failure penalty) is refused for `--objective
/// drift`.
#[test]
fn issue34_tune_refuses_bad_numbers_before_work() {
    let d = tmpdir("tune-numbers");
    for (args, want) in [
        (
            vec!["--objective", "drift", "--drift-times", "nan"],
            "--drift-times = NaN",
        ),
        (
            vec!["--objective", "drift", "--drift-times=-5,1e300"],
            "--drift-times = -5",
        ),
        (
            vec!["--objective", "drift", "--drift-times", "5,1e300"],
            "--drift-times = 1e300",
        ),
        (vec!["--sample-s", "1e300"], "--sample-s = 1e300"),
        (vec!["--sample-s", "0"], "--sample-s = 0"),
        (vec!["--tolerance", "nan"], "--tolerance = NaN"),
        (vec!["--tolerance=-1"], "--tolerance = -1"),
        (vec!["--max-iters", "18446744073709551615"], "--max-iters"),
    ] {
        let out = tune(&d, &args);
        refused(&out, &[want]);
    }
    for (flag, want) in [
        ("--seeds", "--seeds = 100000000"),
        ("--validation-seeds", "--validation-seeds = 100000000"),
    ] {
        let out = reckon()
            .current_dir(&d)
            .args([
                "tune",
                "--sensors",
                "wheel",
                flag,
                "100000000",
                "-o",
                "tuned.yaml",
            ])
            .output()
            .expect("runs");
        refused(&out, &[want, "between 1 and 100000"]);
    }
    refused(
        &tune(&d, &["--objective", "drift", "--drift-times", "5,500"]),
        &["--drift-times 500", "lasts only"],
    );
    assert!(!d.join("tuned.yaml").exists());
    std::fs::remove_dir_all(&d).expect("clean up");
}

fn husky_dir() -> Option<PathBuf> {
    let p = match std::env::var("RECKON_TEST_DATA") {
        Ok(d) => PathBuf::from(d),
        Err(_) => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    let dir = p.join("robot_localization");
    dir.join("test1.bag").exists().then_some(dir)
}

/// S5: `tune test1.bag --filter eskf --config <Husky file with GNSS> --objective innovations`
/// lowered the first half's innovation NLL and made the held-out second half's 25× worse
/// (3.53 → 88.8) without a word, writing the tuned values. Now tune writes the starting values
/// whenever the held-out half scores worse, saying so, and the tuned ones otherwise. (Since
/// the ESKF no longer takes a turn at a reading of zero speed for a standstill, the Husky's
/// held-out half improves too — 2.63 → 2.00 — so here the tuned values are written; the rule
/// itself is unit-tested in `cmd::tune`.)
#[test]
fn issue34_tune_writes_the_starting_values_when_the_held_out_half_gets_worse() {
    let Some(dir) = husky_dir() else {
        eprintln!("skipped: shared Husky data not found");
        return;
    };
    let d = tmpdir("tune-held-out");
    let text = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../docs/examples/husky-eskf.toml"),
    )
    .expect("example")
    .replace("\ngnss = false", "\ngnss = true");
    let input = d.join("husky-gnss.toml");
    std::fs::write(&input, &text).expect("write");
    let out = reckon()
        .arg("tune")
        .arg(dir.join("test1.bag"))
        .args(["--filter", "eskf", "--objective", "innovations", "--json"])
        .arg("--config")
        .arg(&input)
        .arg("-o")
        .arg(d.join("tuned.toml"))
        .output()
        .expect("runs");
    let v = common::success_json(&out);
    let nll = |set: &str, config: &str| {
        v["results"]
            .as_array()
            .expect("results")
            .iter()
            .find(|r| r["set"] == set && r["config"] == config)
            .expect("row")["innovation_nll"]
            .as_f64()
            .expect("nll")
    };
    // tuning lowers the NLL of the half it was tuned on
    assert!(nll("training", "tuned") < nll("training", "default"), "{v}");
    let e = stderr(&out);
    let written = std::fs::read_to_string(d.join("tuned.toml")).expect("written");
    let parse = |t: &str| reckon_filter::eskf::EskfConfig::from_toml_str(t).expect("parses");
    if nll("validation", "tuned") > nll("validation", "default") {
        assert_eq!(v["written"], "start", "{v}");
        assert!(
            e.contains(
                "score worse than the starting ones on the held-out last 50 % of the recording"
            ) && e.contains("the starting values are written"),
            "{e}"
        );
        assert!(
            written.contains("these are the starting values"),
            "{written}"
        );
        assert_eq!(parse(&written), parse(&text));
    } else {
        assert_eq!(v["written"], "tuned", "{v}");
        assert!(!e.contains("the starting values are written"), "{e}");
        assert!(
            !written.contains("these are the starting values"),
            "{written}"
        );
        assert_ne!(parse(&written), parse(&text));
    }
    std::fs::remove_dir_all(&d).expect("clean up");
}
