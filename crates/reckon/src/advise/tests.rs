//! End-to-end tests of the search on a small space (short drives, few seeds).

use super::answer::Answer;
use super::shard::{Shard, merge};
use super::*;

/// thesis-route cut to 40 s.
fn scenario_toml() -> String {
    format!(
        "duration_s = 40.0\n{}",
        reckon_sim::builtin::builtin_toml("thesis-route").expect("built-in")
    )
}

const SPACE: &str = r#"
sensor_sets = ["wheel", "wheel+steer", "wheel+gyro", "imu"]
filters = ["ekf"]
imu_grades = ["cheap", "tactical"]
imu_rates_hz = [100.0]
encoder_ticks = [256, 4096]
encoder_rates_hz = [50.0]
"#;

fn plan(require: &str, seeds: usize, min_seeds: usize) -> Plan {
    Plan::new(
        &scenario_toml(),
        SPACE,
        costs::DEFAULT_COSTS,
        &[require.to_string()],
        seeds,
        Some(11),
        min_seeds,
    )
    .expect("a valid plan")
}

/// On this space (6 seeds, seed 11) the p95 drift at 20 s is about 1.1 m with the wheels
/// alone, 0.77 m with the steering sensor, 2.0–2.3 m with a cheap gyro and 0.40–0.42 m with a
/// tactical one, 7–54 m with the IMU alone: the cheapest configuration (the cheap IMU alone)
/// fails, and the answer (wheels + steering sensor, 256 ticks) is not the cheapest.
const BOUND_M: f64 = 0.9;
const REQUIRE: &str = "p95 drift at 20 s <= 0.9 m";

#[test]
fn racing_finds_the_exhaustive_cheapest() {
    let seeds = 6;
    let raced = plan(REQUIRE, seeds, 1)
        .run(Shard::WHOLE, &|_| {})
        .expect("runs");
    // min_seeds = seeds: nothing may stop, every configuration runs every seed
    let full = plan(REQUIRE, seeds, seeds)
        .run(Shard::WHOLE, &|_| {})
        .expect("runs");
    let n = full.outcomes.len();
    // wheel, wheel+steer: 2 resolutions each; wheel+gyro: 2 grades × 2; imu: 2 grades
    assert_eq!(n, 2 + 2 + 4 + 2);
    assert_eq!(full.effort.filter_runs, n * seeds);
    assert!(
        full.outcomes
            .iter()
            .all(|o| !o.stopped_early && o.seeds == seeds)
    );
    let a_raced = Answer::of(&raced, "USD").expect("answer");
    let a_full = Answer::of(&full, "USD").expect("answer");
    // The true cheapest, by exhaustive evaluation: the lowest cost among configurations
    // whose p95 over all seeds is within the bound.
    let truth = full
        .outcomes
        .iter()
        .filter(|o| o.metrics[0].p95.is_some_and(|p| p <= BOUND_M))
        .min_by(|a, b| {
            a.config
                .cost
                .total_cmp(&b.config.cost)
                .then(a.id.cmp(&b.id))
        })
        .map(|o| o.id);
    assert!(
        truth.is_some(),
        "the space should hold a configuration meeting {REQUIRE}"
    );
    assert_eq!(a_full.choice.map(|i| full.outcomes[i].id), truth);
    assert_eq!(a_raced.choice.map(|i| raced.outcomes[i].id), truth);
    // the cheapest configuration overall fails: the search had to look further
    let cheapest = full
        .outcomes
        .iter()
        .min_by(|a, b| a.config.cost.total_cmp(&b.config.cost))
        .expect("configurations");
    assert_ne!(Some(cheapest.id), truth);
    // Early stopping saved runs, and only ever stopped configurations that fail in full.
    assert!(raced.effort.filter_runs < full.effort.filter_runs);
    assert!(raced.effort.simulations <= full.effort.simulations);
    let mut stopped = 0;
    for (r, f) in raced.outcomes.iter().zip(&full.outcomes) {
        assert_eq!(r.id, f.id);
        if r.stopped_early {
            stopped += 1;
            assert!(r.seeds < seeds);
            assert!(
                !f.metrics[0].p95.is_some_and(|p| p <= BOUND_M),
                "{}",
                f.config.sensors
            );
        } else {
            assert_eq!(
                r, f,
                "a configuration that ran every seed has the same result"
            );
        }
    }
    assert!(stopped > 0);
    // every cheaper frontier entry fails the requirement
    let choice = a_raced.choice.expect("a choice");
    for &i in &a_raced.frontier {
        if raced.outcomes[i].config.cost < raced.outcomes[choice].config.cost {
            assert!(!super::answer::meets(
                &a_raced.requirements,
                &a_raced.metrics,
                seeds,
                &raced.outcomes[i]
            ));
        }
    }
}

#[test]
fn sharded_and_merged_equals_the_single_run() {
    let p = plan(REQUIRE, 4, 2);
    let whole = p.run(Shard::WHOLE, &|_| {}).expect("runs");
    let parts: Vec<(String, shard::Part)> = (0..2)
        .map(|k| {
            let part = p.run(Shard { index: k, count: 2 }, &|_| {}).expect("runs");
            // through the file format
            let back: shard::Part = serde_json::from_str(&part.to_json()).expect("parses");
            (format!("part{k}.json"), back)
        })
        .collect();
    assert!(parts.iter().all(|(_, p)| !p.outcomes.is_empty()));
    let merged = merge(parts.clone()).expect("merges");
    let json = |part: &shard::Part| {
        Answer::of(part, "USD")
            .expect("answer")
            .to_json(part)
            .to_string()
    };
    assert_eq!(json(&merged), json(&whole));
    assert_eq!(merged.to_json(), whole.to_json());
    // a missing, repeated or foreign part is refused
    let e = merge(vec![parts[0].clone()]).unwrap_err().to_string();
    assert!(e.contains("1/2 missing"), "{e}");
    let e = merge(vec![parts[0].clone(), parts[0].clone()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("both shard 0/2"), "{e}");
    let mut other = parts[1].clone();
    other.1.run.seeds = 5;
    let e = merge(vec![parts[0].clone(), other])
        .unwrap_err()
        .to_string();
    assert!(e.contains("different run"), "{e}");
}

#[test]
fn the_emitted_scenario_is_the_simulated_one() {
    let p = plan(REQUIRE, 2, 2);
    for c in p.space.configurations() {
        let text = emit::scenario_toml(&p, &c).expect("emits");
        let s = reckon_sim::Scenario::from_toml_str(&text).expect("parses");
        assert_eq!(s.duration_s, Some(40.0));
        if let Some(t) = c.ticks {
            assert_eq!(s.encoders.ticks_per_rev, p.space.encoder_ticks[t]);
        }
        if let Some(w) = c.sensors.wheels {
            assert_eq!(s.encoders.odometry, w.odometry());
        }
    }
}

#[test]
fn plans_reject_inconsistent_inputs() {
    let e = |toml: &str, space: &str, costs: &str, req: &str| {
        Plan::new(toml, space, costs, &[req.to_string()], 5, None, 1)
            .unwrap_err()
            .to_string()
    };
    let t = scenario_toml();
    assert!(
        e(&t, SPACE, costs::DEFAULT_COSTS, "p95 drift at 41 s <= 1 m").contains("lasts only 40 s")
    );
    assert!(e(&t, SPACE, "[encoder]\n256 = 1.0\n", REQUIRE).contains("4096 ticks/rev"));
    let quay = reckon_sim::builtin::builtin_toml("quay-outage").expect("built-in");
    assert!(
        e(
            quay,
            SPACE,
            costs::DEFAULT_COSTS,
            "p95 drift at 61 s <= 1 m"
        )
        .contains("its GNSS outage")
    );
    let no_outage = format!("{t}\n[gnss]\nrate_hz = 5.0\n");
    assert!(e(&no_outage, SPACE, costs::DEFAULT_COSTS, REQUIRE).contains("no outage"));
}

#[test]
fn the_text_answer_tables_are_well_formed_markdown() {
    let part = plan(REQUIRE, 2, 2)
        .run(Shard::WHOLE, &|_| {})
        .expect("runs");
    let answer = Answer::of(&part, "USD").expect("answer");
    let text = crate::cmd::advise::text(&answer, &part);
    let lines: Vec<&str> = text.lines().collect();
    let mut tables = 0;
    for (k, l) in lines.iter().enumerate() {
        if l.starts_with("|---") {
            tables += 1;
            let cells = |s: &str| s.matches('|').count();
            // the separator has as many cells as the header above it and every row below it
            assert_eq!(cells(l), cells(lines[k - 1]), "{text}");
            for row in lines[k + 1..].iter().take_while(|r| r.starts_with('|')) {
                assert_eq!(cells(row), cells(l), "{text}");
            }
        }
    }
    assert_eq!(tables, 2, "{text}");
}

/// Issue 34 (C6): `--seeds 4294967295` aborted on an allocation; seeds are capped at 100,000
/// as in `reckon study`.
#[test]
fn issue34_seed_counts_are_capped() {
    let e = |seeds: usize, min: usize| {
        Plan::new(
            &scenario_toml(),
            SPACE,
            costs::DEFAULT_COSTS,
            &[REQUIRE.to_string()],
            seeds,
            None,
            min,
        )
        .unwrap_err()
        .to_string()
    };
    let s = e(4_294_967_295, 3);
    assert!(
        s.contains("--seeds = 4294967295") && s.contains("100000"),
        "{s}"
    );
    assert!(e(0, 3).contains("--seeds = 0"));
    assert!(e(20, 200_000).contains("--min-seeds = 200000"));
}

/// Issue 34 (C6): within the seed cap, a search whose per-seed results could not fit is
/// refused before any work: 486 configurations (the default space) × 100,000 seeds × (1
/// metric + 40 one-second drift samples) × 16 bytes + the 48-byte vectors = 34.2 GB.
#[test]
fn issue34_a_search_too_large_to_hold_is_refused_before_running() {
    let p = Plan::new(
        &scenario_toml(),
        "",
        costs::DEFAULT_COSTS,
        &[REQUIRE.to_string()],
        100_000,
        None,
        3,
    )
    .expect("a valid plan");
    let per_run = (1 + 40) * 16 + std::mem::size_of::<measure::RunValues>() as u64;
    assert_eq!(std::mem::size_of::<measure::RunValues>(), 48);
    assert_eq!(p.held_bytes(Shard::WHOLE), 486 * 100_000 * per_run);
    let e = p.run(Shard::WHOLE, &|_| {}).unwrap_err().to_string();
    assert!(e.contains("--seeds 100000") && e.contains("34.2 GB"), "{e}");
    // a shard races only its groups
    let half = p.held_bytes(Shard { index: 0, count: 2 });
    assert!(half < p.held_bytes(Shard::WHOLE) && half > 0);
    // more shards than hardware groups: the extra parts would be empty
    let e = plan(REQUIRE, 2, 2)
        .check_shard(Shard {
            index: 0,
            count: 1000,
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("hardware groups"), "{e}");
}

/// Issue 34 (P4): with no configuration meeting the requirement the sentence read "…, has p95
/// final error is 11.1 % over 2 seeds".
#[test]
fn issue34_the_closest_configuration_sentence_is_grammatical() {
    let part = plan("p95 final error <= 0.001 %", 2, 2)
        .run(Shard::WHOLE, &|_| {})
        .expect("runs");
    let a = Answer::of(&part, "USD").expect("answer");
    assert!(a.choice.is_none());
    assert!(
        a.sentence.contains("; the closest is ")
            && a.sentence
                .contains(": over 2 seeds its p95 final error is "),
        "{}",
        a.sentence
    );
    assert!(!a.sentence.contains("has p95"), "{}", a.sentence);
}

/// Issue 34 (S6, P4): `merge` printed hand-edited parts (cost −5, p95 −1.0) as the answer and
/// said "20 results for 20 configurations" of a duplicated id. Every part is re-checked
/// against the run it records; each edit below is refused naming the file and what is wrong.
#[test]
fn issue34_merge_rechecks_every_part_against_its_run() {
    let p = plan(REQUIRE, 3, 2);
    let parts: Vec<(String, shard::Part)> = (0..2)
        .map(|k| {
            let part = p.run(Shard { index: k, count: 2 }, &|_| {}).expect("runs");
            (format!("part{k}.json"), part)
        })
        .collect();
    merge(parts.clone()).expect("the parts as written merge");
    let refused = |edit: &dyn Fn(&mut shard::Part)| {
        let mut ps = parts.clone();
        edit(&mut ps[1].1);
        format!("{:#}", merge(ps).unwrap_err())
    };
    let e = refused(&|p| p.outcomes[0].config.cost = -5.0);
    assert!(
        e.starts_with("part1.json: configuration ") && e.contains("`cost` is -5"),
        "{e}"
    );
    let e = refused(&|p| p.outcomes[0].metrics[0].p95 = Some(-1.0));
    assert!(
        e.contains("p95 of `20`: -1 is not a finite number ≥ 0"),
        "{e}"
    );
    let e = refused(&|p| p.outcomes[0].metrics[0].p95 = None);
    assert!(e.contains("some statistics missing"), "{e}");
    let e = refused(&|p| {
        let o = p.outcomes[0].clone();
        p.outcomes.push(o);
    });
    assert!(e.contains("is listed twice"), "{e}");
    let e = refused(&|p| {
        p.outcomes.pop();
    });
    assert!(e.contains("of shard 1/2 is missing"), "{e}");
    let e = refused(&|p| {
        let other = parts[0].1.outcomes[0].clone();
        p.outcomes.push(other);
    });
    assert!(e.contains("belongs to shard 0/2"), "{e}");
    let e = refused(&|p| p.outcomes[0].id = 999);
    assert!(
        e.contains("configuration 999 is not in the run's space"),
        "{e}"
    );
    let e = refused(&|p| p.outcomes[0].seeds = 1);
    assert!(
        e.contains("ran 1 seeds") || e.contains("after 1 seeds"),
        "{e}"
    );
    let e = refused(&|p| p.effort.filter_runs += 1);
    assert!(e.contains("effort"), "{e}");
    let e = refused(&|p| p.outcomes[0].max_outage_s = Some(1e9));
    assert!(e.contains("`max_outage_s` = 1000000000"), "{e}");
    let e = refused(&|p| p.shard.count = usize::MAX);
    assert!(e.contains("part1.json: shard 1/"), "{e}");
    // a header edited in both parts alike is still not the run its texts describe
    let mut ps = parts.clone();
    for (_, part) in ps.iter_mut() {
        part.run.configurations = 9;
    }
    let e = format!("{:#}", merge(ps).unwrap_err());
    assert!(
        e.contains("part0.json: its run header does not match"),
        "{e}"
    );
    let mut ps = parts.clone();
    for (_, part) in ps.iter_mut() {
        part.run.space_toml = "sensor_sets = [\"wheel\"]".into();
    }
    let e = format!("{:#}", merge(ps).unwrap_err());
    assert!(
        e.contains("part0.json: its run header does not match"),
        "{e}"
    );
}

/// quay-outage (GNSS at 5 Hz, outage 40–100 s of a 160 s drive) on every filter and five
/// sensor sets: drives simulated only to the outage's end and a margin measure exactly
/// what whole drives do.
#[test]
fn issue32_drives_cut_after_the_outage_measure_what_whole_drives_do() {
    let space = r#"
sensor_sets = ["wheel", "wheel+steer", "wheel+gyro", "wheel+imu", "imu"]
filters = ["ekf", "ukf", "eskf"]
imu_grades = ["cheap"]
imu_rates_hz = [100.0]
encoder_ticks = [1024]
encoder_rates_hz = [50.0]
gnss_rates_hz = [5.0]
"#;
    let sc = reckon_sim::builtin::builtin_toml("quay-outage").expect("built-in");
    let plan = Plan::new(
        sc,
        space,
        costs::DEFAULT_COSTS,
        &[
            "p95 drift at 30 s <= 0.5 m".to_string(),
            "final error <= 1 %".to_string(),
        ],
        2,
        Some(5),
        2,
    )
    .expect("a valid plan");
    let (cut, t_cut) = plan.run_timed(Shard::WHOLE, &|_| {}, true).expect("runs");
    let (whole, t_whole) = plan.run_timed(Shard::WHOLE, &|_| {}, false).expect("runs");
    assert_eq!(cut.outcomes.len(), 15);
    assert!(
        cut == whole,
        "the cut drives' results differ from the whole drives'"
    );
    // 2 seeds of one hardware group: to 100 s + 10 s + 3 × 0.2 s (the 5 Hz GNSS) = 110.6 s
    // (the last event at or before it: 110.6 s itself, a 5 Hz fix)
    assert_eq!(cut.effort.simulations, 2);
    assert!((t_cut.simulated_s - 2.0 * 110.6).abs() < 1e-6, "{t_cut:?}");
    // the whole drives: two laps of 200 m at 2.5 m/s, more than 160 s each
    assert!(t_whole.simulated_s > 2.0 * 160.0, "{t_whole:?}");
    // a scenario without GNSS is measured to the end: nothing is cut
    let plan = Plan::new(
        &scenario_toml(),
        SPACE,
        costs::DEFAULT_COSTS,
        &[REQUIRE.to_string()],
        1,
        Some(11),
        1,
    )
    .expect("a valid plan");
    let (_, t) = plan.run_timed(Shard::WHOLE, &|_| {}, true).expect("runs");
    assert!((t.simulated_s - t.simulated_whole_s).abs() < 1e-6, "{t:?}");
}

/// A 200 m quay loop at 2.5 m/s after a 400 s rest, GNSS at 5 Hz, an outage 20 s after the
/// vehicle moves off (420–480 s).
const RESTING_QUAY: &str = r#"
name = "resting-quay"
description = "400 s at rest, then one lap of an 80 m × 20 m quay loop; outage 420–480 s"
duration_s = 520.0
[route]
waypoints = [[0.0, 0.0], [80.0, 0.0], [80.0, 20.0], [0.0, 20.0]]
speed_mps = 2.5
laps = 1
closed = true
lookahead_m = 4.0
stops = [{ waypoint = 0, duration_s = 400.0 }]
[gnss]
rate_hz = 5.0
noise_m = 0.02
outages = [{ start_s = 420.0, end_s = 480.0 }]
"#;

/// `--short-rest` cuts the initial rest to two minutes: every drive is simulated 280 s
/// shorter, the outage moved with the rest so that the measured window is the same part of
/// the route, and the drift is the full rest's within the seeds' noise (8 seeds, each filter:
/// the difference of the means within three standard errors of it, the standard errors from
/// the seeds' 95 % intervals). It was not so while the ESKF's zero-rate updates at rest moved
/// its gyro scale (0.30 m after the 400 s rest against 0.15 m after 120 s on wheel + IMU).
#[test]
fn issue32_a_short_initial_rest_is_faster_and_drifts_as_the_full_rest() {
    let space = r#"
sensor_sets = ["wheel+imu"]
filters = ["ekf", "eskf"]
imu_grades = ["industrial"]
imu_rates_hz = [100.0]
encoder_ticks = [1024]
encoder_rates_hz = [50.0]
gnss_rates_hz = [5.0]
"#;
    let seeds = 8;
    let mut plan = Plan::new(
        RESTING_QUAY,
        space,
        costs::DEFAULT_COSTS,
        &["mean drift at 30 s <= 1000 m".to_string()],
        seeds,
        Some(3),
        seeds,
    )
    .expect("a valid plan");
    assert_eq!(
        plan.measured_rest(),
        None,
        "the default: the scenario as written"
    );
    let (full, t_full) = plan.run_timed(Shard::WHOLE, &|_| {}, true).expect("runs");
    plan.short_rest = true;
    let r = plan.measured_rest().expect("a rest to cut");
    assert_eq!((r.rest_s, r.kept_s), (400.0, rest::SHORT_REST_S));
    assert_eq!(r.scenario.gnss_outages(), vec![(140.0, 200.0)]);
    let (cut, t_cut) = plan.run_timed(Shard::WHOLE, &|_| {}, true).expect("runs");
    // one hardware group: 8 drives, each simulated to the outage's end + 10 s + 3 × 0.2 s
    // (5 Hz GNSS): 490.6 s with the full rest, 210.6 s with the short one
    assert_eq!(cut.effort.simulations, seeds);
    assert!(
        (t_full.simulated_s - 8.0 * 490.6).abs() < 1e-6,
        "{t_full:?}"
    );
    assert!((t_cut.simulated_s - 8.0 * 210.6).abs() < 1e-6, "{t_cut:?}");
    assert!(cut.run.short_rest && !full.run.short_rest);
    assert_eq!(cut.outcomes.len(), 2);
    let se = |m: &summary::MetricSummary| {
        let [lo, hi] = m.mean_ci95.expect("an interval");
        (hi - lo) / (2.0 * 1.96)
    };
    for (c, f) in cut.outcomes.iter().zip(&full.outcomes) {
        assert_eq!(c.config, f.config);
        let (mc, mf) = (&c.metrics[0], &f.metrics[0]);
        let (a, b) = (mc.mean.expect("a mean"), mf.mean.expect("a mean"));
        assert!(
            a > 0.05 && b > 0.05,
            "{} {}: dead reckoning drifts ({a} / {b} m)",
            c.config.sensors,
            c.config.filter
        );
        let tol = 3.0 * se(mc).hypot(se(mf));
        assert!(
            (b - a).abs() <= tol,
            "{}: mean drift at 30 s {a:.3} m after the short rest, {b:.3} m after the full \
             rest (three standard errors {tol:.3} m)",
            c.config.filter
        );
    }
}
