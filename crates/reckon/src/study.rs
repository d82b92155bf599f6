//! The Monte-Carlo study: every sensor set × filter on the same simulated recordings per seed.
//!
//! Seed `k` of a study with base seed `b` simulates with `splitmix64(b + k)`, so each run's
//! result depends only on (scenario, b, k), never on thread scheduling. Runs go in parallel
//! (rayon, one job per seed); per seed the recording is simulated once and replayed into each
//! filter, so every filter sees exactly the same data (the thesis' rosbag replay, §3.5).
//!
//! Drift at t (DESIGN §3) is the horizontal error t seconds after dead reckoning starts: the
//! recording start, or for `+gnss` sensor sets the start of the scenario's first GNSS outage.
//! Rows report the mean and the 95th percentile (linear interpolation, as numpy) over seeds.

use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use reckon_core::msg::{Message, topics};
use reckon_eval::associate::AssociationOptions;
use reckon_eval::drift::drift_matched;
use reckon_eval::{DriftSample, NeesState, Trajectory, anees, associated, percentile};
use reckon_sim::Scenario;

use crate::advise::shard::Shard;
use crate::fusion::{self, FilterName};

/// What to run.
#[derive(Debug, Clone)]
pub struct StudySpec {
    /// The scenario simulated for every seed.
    pub scenario: Scenario,
    /// Seeds to run (at least 1).
    pub seeds: usize,
    /// Seed `k` simulates with `splitmix64(base_seed + k)` ([`run_seed`]).
    pub base_seed: u64,
    /// The filters run on every sensor set.
    pub filters: Vec<FilterName>,
    /// The sensor-set presets (`wheel`, `wheel+gyro`, …, optionally `+gnss`).
    pub sensors: Vec<String>,
    /// The drift times, s after dead reckoning starts.
    pub drift_times_s: Vec<f64>,
    /// A configuration file replacing the preset of the filters it applies to
    /// (`study --config`).
    pub config: Option<crate::setup::LoadedConfig>,
}

/// One (seed, sensor set, filter) run.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The seed's index `k` (0-based).
    pub seed_index: usize,
    /// The sensor-set preset.
    pub sensors: String,
    /// The filter.
    pub filter: FilterName,
    /// Drift at each of `drift_times_s` (None: the run ended before).
    pub drift_m: Vec<Option<f64>>,
    /// Time-averaged NEES of the horizontal position (x, y) against the truth (2 for a
    /// consistent filter); `None` without a positive-definite covariance.
    pub anees: Option<f64>,
    /// Of a recording study's outage window: the epochs whose horizontal error lies inside
    /// the estimate's 95 % ellipse (`None` for a scenario study's runs).
    pub coverage: Option<Coverage>,
    /// Seconds of wall time spent in the filter.
    pub filter_wall_s: f64,
}

/// Epochs inside the estimate's 95 % region, of the epochs with a positive-definite
/// covariance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Coverage {
    /// Epochs whose error lies inside the 95 % ellipse.
    pub inside: usize,
    /// Epochs with a positive-definite covariance.
    pub epochs: usize,
}

/// The pooled share of the runs' epochs inside their 95 % ellipse; `None` when no run has a
/// coverage or none has an epoch.
pub fn pooled_coverage<'a>(runs: impl IntoIterator<Item = &'a RunResult>) -> Option<f64> {
    let (inside, epochs) = runs
        .into_iter()
        .filter_map(|r| r.coverage)
        .fold((0, 0), |(i, e), c| (i + c.inside, e + c.epochs));
    (epochs > 0).then(|| inside as f64 / epochs as f64)
}

/// Mean and 95th percentile of a drift over seeds.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Spread {
    /// The mean, m.
    pub mean: f64,
    /// The 95th percentile (numpy's linear interpolation), m.
    pub p95: f64,
}

impl Spread {
    /// Mean and numpy-style 95th percentile of `v`; `None` when it is empty.
    pub fn of(v: &[f64]) -> Option<Spread> {
        Some(Spread {
            p95: percentile(v, 95.0)?,
            mean: v.iter().sum::<f64>() / v.len() as f64,
        })
    }
}

/// One row of the study table.
#[derive(Debug, Clone)]
pub struct Row {
    /// The sensor-set preset.
    pub sensors: String,
    /// The filter.
    pub filter: FilterName,
    /// Seeds run.
    pub seeds: usize,
    /// The drift at each of the spec's `drift_times_s` over seeds; `None` when a run ended
    /// before that time.
    pub drift: Vec<Option<Spread>>,
    /// The mean over seeds of the runs' ANEES; `None` unless every run has one.
    pub anees: Option<f64>,
    /// A recording study's pooled share of outage epochs inside the 95 % ellipse
    /// ([`pooled_coverage`]); `None` for a scenario study.
    pub coverage_95: Option<f64>,
}

/// Trajectories of the first seed, kept for the report's plots.
#[derive(Debug, Clone)]
pub struct Showcase {
    /// The first seed's ground truth (the simulator's truth odometry).
    pub truth: Trajectory,
    /// Body-frame forward speed of the truth at each truth stamp.
    pub truth_speed: Vec<f64>,
    /// (sensor set, filter, estimate with covariance, forward speed per estimate).
    pub runs: Vec<(String, FilterName, Trajectory, Vec<f64>)>,
}

/// Everything a study produced.
#[derive(Debug, Clone)]
pub struct StudyResult {
    /// What was run.
    pub spec: StudySpec,
    /// One per sensor set × filter, in the spec's order.
    pub rows: Vec<Row>,
    /// Every (seed, sensor set, filter) run.
    pub runs: Vec<RunResult>,
    /// The first seed's trajectories (for the report's plots).
    pub showcase: Option<Showcase>,
    /// A recording study's outage windows and the distance driven in them (empty for a
    /// scenario study).
    pub outages: Vec<OutageWindow>,
    /// Wall time of the whole study, s.
    pub wall_s: f64,
}

/// One outage window of a recording study and the distance the reference drove in it.
#[derive(Debug, Clone, PartialEq)]
pub struct OutageWindow {
    /// Start, s from the first record.
    pub start_s: f64,
    /// End, s from the first record.
    pub end_s: f64,
    /// Horizontal distance along the reference over the whole window, m.
    pub distance_m: f64,
    /// Horizontal distance along the reference from the start to each drift time, m (`None`
    /// where the drift time lies beyond the window or the reference).
    pub distance_at_m: Vec<Option<f64>>,
    /// Whether its drifts and coverage count: not when the vehicle stood still through it
    /// (less than [`crate::study_recording::MIN_SCORED_DISTANCE_M`] driven), where the error
    /// is the evaluation's alignment, not a drift.
    pub scored: bool,
}

/// SplitMix64: decorrelates consecutive seeds (Steele, Lea, Flood 2014).
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of run `k`.
pub fn run_seed(base: u64, k: usize) -> u64 {
    splitmix64(base.wrapping_add(k as u64))
}

/// Ground truth of a recording: `/simulation/p3d` odometry as a trajectory, and forward speed.
pub fn truth_of(records: &[reckon_core::Record]) -> Result<(Trajectory, Vec<f64>)> {
    let mut stamps = Vec::new();
    let mut poses = Vec::new();
    let mut speed = Vec::new();
    for r in records {
        if r.topic != topics::TRUTH {
            continue;
        }
        if let Message::Odometry(o) = &r.msg {
            let q = reckon_core::rotation::normalize_quat(&o.pose.pose.orientation)
                .context("truth has an invalid quaternion")?;
            stamps.push(reckon_core::time::ns_to_s(o.header.stamp_ns));
            poses.push(nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::from(o.pose.pose.position),
                q,
            ));
            speed.push(o.twist.twist.linear.x);
        }
    }
    if stamps.is_empty() {
        bail!("the recording has no ground truth on {}", topics::TRUTH);
    }
    Ok((Trajectory::new(stamps, poses)?, speed))
}

fn dr_start(spec: &StudySpec, sensors: &str, t0: f64) -> f64 {
    if crate::fusion::fuses_gnss(sensors)
        && let Some((start, _)) = spec.scenario.gnss_outages().first()
    {
        return t0 + start;
    }
    t0
}

struct SeedOutput {
    runs: Vec<RunResult>,
    showcase: Option<Showcase>,
}

fn run_seed_index(spec: &StudySpec, k: usize, keep: bool) -> Result<SeedOutput> {
    let sim = reckon_sim::simulate(&spec.scenario, run_seed(spec.base_seed, k));
    let (truth, truth_speed) = truth_of(&sim.records)?;
    let t0 = truth.stamps[0];
    let mut runs = Vec::new();
    let mut show = Vec::new();
    for sensors in &spec.sensors {
        let start = dr_start(spec, sensors, t0);
        for &filter in &spec.filters {
            let clock = std::time::Instant::now();
            let est = fusion::fuse_simulated_with(
                filter,
                sensors,
                &spec.scenario.imu.profile,
                &sim.records,
                spec.config.as_ref().map(|c| &c.config),
            )
            .with_context(|| format!("{filter} on {sensors}, seed {k}"))?;
            let filter_wall_s = clock.elapsed().as_secs_f64();
            let (e, t) = associated(&est.trajectory, &truth, &AssociationOptions::default());
            let drift_m = drift_matched(&e, &t, start, &spec.drift_times_s, DriftSample::AtOrAfter);
            let anees = anees(&e, &t, NeesState::Xy);
            runs.push(RunResult {
                seed_index: k,
                sensors: sensors.clone(),
                filter,
                drift_m,
                anees,
                coverage: None,
                filter_wall_s,
            });
            if keep {
                show.push((sensors.clone(), filter, est.trajectory, est.forward_speed));
            }
        }
    }
    let showcase = keep.then_some(Showcase {
        truth,
        truth_speed,
        runs: show,
    });
    Ok(SeedOutput { runs, showcase })
}

/// The first seed's trajectories, simulated and fused again (what [`run`] keeps for the
/// report when its runs come from part files).
pub fn showcase(spec: &StudySpec) -> Result<Option<Showcase>> {
    Ok(run_seed_index(spec, 0, true)?.showcase)
}

/// One row per sensor set × filter: mean and p95 over the runs given (the seeds that ran).
pub fn summarize(spec: &StudySpec, runs: &[RunResult]) -> Vec<Row> {
    let mut rows = Vec::new();
    for sensors in &spec.sensors {
        for &filter in &spec.filters {
            let mine: Vec<&RunResult> = runs
                .iter()
                .filter(|r| &r.sensors == sensors && r.filter == filter)
                .collect();
            let drift = (0..spec.drift_times_s.len())
                .map(|i| {
                    let v: Vec<f64> = mine.iter().filter_map(|r| r.drift_m[i]).collect();
                    if v.len() < mine.len() {
                        return None;
                    }
                    Spread::of(&v)
                })
                .collect();
            let a: Vec<f64> = mine.iter().filter_map(|r| r.anees).collect();
            let anees = (!a.is_empty() && a.len() == mine.len())
                .then(|| a.iter().sum::<f64>() / a.len() as f64);
            rows.push(Row {
                sensors: sensors.clone(),
                filter,
                seeds: mine.len(),
                drift,
                anees,
                coverage_95: pooled_coverage(mine.iter().copied()),
            });
        }
    }
    rows
}

/// Runs the study. `on_seed_done` is called once per finished seed (progress reporting).
pub fn run(spec: StudySpec, on_seed_done: &(dyn Fn() + Sync)) -> Result<StudyResult> {
    run_shard(spec, Shard::WHOLE, on_seed_done)
}

/// Runs the seeds `k` of the study that `shard` takes (`k mod N = K`); the runs of each seed
/// depend only on the spec and `k`, so the shards' runs together are the whole study's. The
/// first seed's trajectories (the report's plots) are kept when the shard has seed 0.
pub fn run_shard(
    spec: StudySpec,
    shard: Shard,
    on_seed_done: &(dyn Fn() + Sync),
) -> Result<StudyResult> {
    if spec.seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    for s in &spec.sensors {
        fusion::check_sensor_set(s)?;
    }
    let clock = std::time::Instant::now();
    let mine: Vec<usize> = (0..spec.seeds).filter(|&k| shard.takes(k)).collect();
    let outputs: Vec<SeedOutput> = mine
        .into_par_iter()
        .map(|k| {
            let out = run_seed_index(&spec, k, k == 0);
            on_seed_done();
            out
        })
        .collect::<Result<_>>()?;
    let mut runs = Vec::new();
    let mut showcase = None;
    for o in outputs {
        runs.extend(o.runs);
        if o.showcase.is_some() {
            showcase = o.showcase;
        }
    }
    let rows = summarize(&spec, &runs);
    Ok(StudyResult {
        spec,
        rows,
        runs,
        showcase,
        outages: Vec::new(),
        wall_s: clock.elapsed().as_secs_f64(),
    })
}

/// The per-run results as CSV (`study --csv`): `seed_index,sensors,filter`, one
/// `drift_T_m` column per drift time (empty where the run has no drift at T), `anees`
/// (empty when not computed) and `filter_wall_s`; numbers in Rust's shortest round-trip form.
pub fn to_csv(result: &StudyResult) -> String {
    let mut s = String::from("seed_index,sensors,filter");
    for t in &result.spec.drift_times_s {
        s.push_str(&format!(",drift_{}_m", crate::fusion::time_key(*t)));
    }
    s.push_str(",anees,filter_wall_s\n");
    for r in &result.runs {
        s.push_str(&format!("{},{},{}", r.seed_index, r.sensors, r.filter));
        for d in &r.drift_m {
            s.push_str(&format!(
                ",{}",
                d.map(|v| v.to_string()).unwrap_or_default()
            ));
        }
        s.push_str(&format!(
            ",{},{}\n",
            r.anees.map(|v| v.to_string()).unwrap_or_default(),
            r.filter_wall_s
        ));
    }
    s
}

/// Formats a number of metres for the table (3 significant digits, like the thesis).
pub fn fmt_m(v: f64) -> String {
    if v >= 100.0 {
        format!("{v:.0}")
    } else if v >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// The drift table in the form of thesis table 4.1: one row per sensor set, for each filter
/// and time a "mean (p95)" cell, as Markdown.
pub fn drift_table_markdown(result: &StudyResult) -> String {
    let spec = &result.spec;
    let mut out = String::new();
    let mut header = String::from("| sensors |");
    let mut rule = String::from("|---|");
    for f in &spec.filters {
        for t in &spec.drift_times_s {
            header.push_str(&format!(" {f} {t} s |"));
            rule.push_str("---|");
        }
    }
    out.push_str(&header);
    out.push('\n');
    out.push_str(&rule);
    out.push('\n');
    for sensors in &spec.sensors {
        out.push_str(&format!("| {sensors} |"));
        for &f in &spec.filters {
            let row = result
                .rows
                .iter()
                .find(|r| &r.sensors == sensors && r.filter == f);
            for i in 0..spec.drift_times_s.len() {
                match row.and_then(|r| r.drift[i]) {
                    Some(s) => out.push_str(&format!(" {} ({}) |", fmt_m(s.mean), fmt_m(s.p95))),
                    None => out.push_str(" – |"),
                }
            }
        }
        out.push('\n');
    }
    out
}

/// `study --json` (DESIGN §3).
pub fn to_json(result: &StudyResult) -> serde_json::Value {
    let rows: Vec<serde_json::Value> = result
        .rows
        .iter()
        .map(|r| {
            let mut drift = serde_json::Map::new();
            for (t, s) in result.spec.drift_times_s.iter().zip(&r.drift) {
                drift.insert(
                    crate::fusion::time_key(*t),
                    match s {
                        Some(s) => serde_json::json!({"mean": s.mean, "p95": s.p95}),
                        None => serde_json::Value::Null,
                    },
                );
            }
            let mut row = serde_json::json!({
                "sensors": r.sensors,
                "filter": r.filter.to_string(),
                "seeds": r.seeds,
                "drift_m": drift,
                "anees": r.anees,
                "config": result.spec.config.as_ref()
                    .filter(|c| c.applies_to(r.filter))
                    .map(|c| c.path.display().to_string()),
            });
            // a recording study's outage epochs inside the 95 % ellipse
            if let Some(c) = r.coverage_95 {
                row["coverage_95"] = serde_json::json!(c);
            }
            row
        })
        .collect();
    let mut out = serde_json::json!({
        "scenario": result.spec.scenario.name,
        "base_seed": result.spec.base_seed,
        "seeds": result.spec.seeds,
        "rows": rows,
    });
    if !result.outages.is_empty() {
        let windows: Vec<serde_json::Value> = result
            .outages
            .iter()
            .map(|w| {
                let mut at = serde_json::Map::new();
                for (t, d) in result.spec.drift_times_s.iter().zip(&w.distance_at_m) {
                    at.insert(crate::fusion::time_key(*t), serde_json::json!(d));
                }
                serde_json::json!({
                    "start_s": w.start_s,
                    "end_s": w.end_s,
                    "distance_m": w.distance_m,
                    "distance_at_m": at,
                    "scored": w.scored,
                })
            })
            .collect();
        out["outages"] = serde_json::Value::Array(windows);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix_matches_reference_values() {
        // First outputs of SplitMix64 seeded with 0 (Vigna's reference implementation):
        // state += golden gamma before mixing, so splitmix64(0) is the first output.
        assert_eq!(splitmix64(0), 0xE220_A839_7B1D_CDAF);
        assert_ne!(run_seed(7, 0), run_seed(7, 1));
    }

    fn run(k: usize, d5: f64) -> RunResult {
        RunResult {
            seed_index: k,
            sensors: "wheel".into(),
            filter: FilterName::Ekf,
            drift_m: vec![Some(d5), None],
            anees: Some(2.0 + k as f64),
            coverage: None,
            filter_wall_s: 0.0,
        }
    }

    #[test]
    fn summarizes_mean_and_numpy_p95_over_seeds() {
        let spec = StudySpec {
            scenario: Scenario::builtin("straight").expect("built-in"),
            seeds: 20,
            base_seed: 1,
            filters: vec![FilterName::Ekf],
            sensors: vec!["wheel".into()],
            drift_times_s: vec![5.0, 60.0],
            config: None,
        };
        // drifts 1..=20 m: mean 10.5; numpy percentile(95) = 1 + 0.95·19 = 19.05.
        let runs: Vec<RunResult> = (0..20).map(|k| run(k, (k + 1) as f64)).collect();
        let rows = summarize(&spec, &runs);
        assert_eq!(rows.len(), 1);
        let d5 = rows[0].drift[0].expect("all seeds reached 5 s");
        assert!((d5.mean - 10.5).abs() < 1e-12);
        assert!((d5.p95 - 19.05).abs() < 1e-12);
        // A time no run reached has no cell, never a partial mean.
        assert!(rows[0].drift[1].is_none());
        // ANEES: mean of 2..=21 = 11.5.
        assert!((rows[0].anees.expect("anees") - 11.5).abs() < 1e-12);
        let result = StudyResult {
            spec,
            rows,
            runs,
            showcase: None,
            outages: Vec::new(),
            wall_s: 0.0,
        };
        let table = drift_table_markdown(&result);
        assert!(table.contains("| wheel | 10.5 (19.1) | – |"), "{table}");
        let json = to_json(&result);
        assert_eq!(json["rows"][0]["drift_m"]["5"]["p95"], 19.05);
        assert!(json["rows"][0]["drift_m"]["60"].is_null());
    }

    #[test]
    fn formats_like_the_thesis_table() {
        assert_eq!(fmt_m(0.1349), "0.13");
        assert_eq!(fmt_m(13.71), "13.7");
        assert_eq!(fmt_m(189.1), "189");
    }
}
