//! The tuning engine: noise parameters of a filter from simulated runs with ground truth
//! ([`scenario`]) or from a recording's innovations ([`recording`]).
//!
//! Each training and validation seed is simulated once ([`Dataset::simulate`]); every
//! evaluation of a parameter point replays all training recordings through the filter in
//! parallel (rayon, one job per recording), scores each run against its truth
//! ([`objective`]) and averages in seed order, so the result does not depend on the
//! scheduling. The optimiser is argmin's Nelder–Mead over the log-scale parameters of
//! [`params`]: the simplex starts at the base configuration with one vertex per parameter one
//! step (in decades) away; it stops when the standard deviation of the simplex costs falls
//! below the tolerance (early stopping) or after the iteration budget. A second search, when
//! the first drifts more than the base (`reckon tune`'s drift guard), minimises
//! [`constrained_cost`]: the objective among the points that drift no more than the base.
//! Everything is deterministic: same scenario, seeds and options, same tuned file.
//!
//! The two tunes a front end calls are [`scenario::tune_scenario`] (simulated runs, scored
//! against their truth) and [`recording::tune_recording`] (a recording, scored by the
//! filter's own innovations). They take plain typed options, report progress and notes
//! through an optional [`Observer`], print nothing, and return what was found and the tuned
//! configuration file's text (their `json()` is the `tune --json` object); writing the file
//! is the caller's.

pub mod innovations;
pub mod objective;
pub mod params;
pub mod recording;
pub mod scenario;
pub mod write;

use anyhow::{Context, Result, bail};
use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use rayon::prelude::*;
use reckon_core::Record;
use reckon_core::msg::topics;
use reckon_eval::Trajectory;
use reckon_filter::FilterKind;
use reckon_sim::Scenario;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::fusion::{self, FilterName};
use crate::study::{Spread, run_seed, truth_of};
use objective::{FAILED, Objective, RunScore, score_run};
use params::Space;

/// One simulated recording with its truth.
pub struct Recording {
    /// The inputs the filter reads (truth and driver commands removed).
    pub records: Vec<Record>,
    /// The ground truth (the simulator's truth odometry).
    pub truth: Trajectory,
    /// Start of dead reckoning (s, recording clock).
    pub start_s: f64,
}

/// Recordings simulated once and replayed for every evaluation.
pub struct Dataset {
    /// One per seed index, in seed order.
    pub runs: Vec<Recording>,
}

impl Dataset {
    /// Simulates seed indices `indices` of `base_seed` (seed `k`: `splitmix64(base + k)`, as
    /// `reckon study`); `on_done` is called once per recording.
    pub fn simulate(
        scenario: &Scenario,
        sensors: &str,
        base_seed: u64,
        indices: std::ops::Range<usize>,
        on_done: &(dyn Fn() + Sync),
    ) -> Result<Dataset> {
        let seed_indices: Vec<usize> = indices.collect();
        let runs = seed_indices
            .par_iter()
            .map(|&k| {
                let sim = reckon_sim::simulate(scenario, run_seed(base_seed, k));
                let (truth, _) = truth_of(&sim.records)?;
                let t0 = truth.stamps[0];
                let start_s = match scenario.gnss_outages().first() {
                    Some((s, _)) if crate::fusion::fuses_gnss(sensors) => t0 + s,
                    _ => t0,
                };
                let records = sim
                    .records
                    .into_iter()
                    .filter(|r| r.topic != topics::TRUTH && r.topic != topics::CMD_VEL)
                    .collect();
                on_done();
                Ok(Recording {
                    records,
                    truth,
                    start_s,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Dataset { runs })
    }
}

/// How runs are scored.
#[derive(Debug, Clone)]
pub struct Scoring {
    /// What a run's cost is.
    pub objective: Objective,
    /// The drift times, s after dead reckoning starts.
    pub drift_times_s: Vec<f64>,
    /// NLL sample interval (s).
    pub sample_s: f64,
}

/// Runs the filter of `space` at `theta` over one recording.
fn run_one(
    space: &Space,
    filter: FilterName,
    theta: &[f64],
    rec: &Recording,
    s: &Scoring,
) -> RunScore {
    let est = match (space, filter) {
        (Space::Rl { .. }, FilterName::Ekf | FilterName::Ukf) => {
            let kind = if filter == FilterName::Ekf {
                FilterKind::Ekf
            } else {
                FilterKind::Ukf
            };
            space
                .rl_config(theta)
                .map(|c| fusion::fuse_rl(kind, c, &rec.records))
        }
        (Space::Eskf { .. }, FilterName::Eskf) => space
            .eskf_config(theta)
            .map(|c| fusion::fuse_eskf(&c, &rec.records)),
        _ => None,
    };
    match est {
        Some(Ok(f)) => score_run(
            &f.trajectory,
            &rec.truth,
            rec.start_s,
            &s.drift_times_s,
            s.sample_s,
        ),
        _ => RunScore {
            nll: None,
            drift_m: vec![None; s.drift_times_s.len()],
            anees: None,
            ape_rmse_m: None,
        },
    }
}

/// Scores of every recording of `data` at `theta`, in seed order.
pub fn evaluate(
    space: &Space,
    filter: FilterName,
    theta: &[f64],
    data: &Dataset,
    scoring: &Scoring,
) -> Vec<RunScore> {
    data.runs
        .par_iter()
        .map(|r| run_one(space, filter, theta, r, scoring))
        .collect()
}

/// Objective, drift and ANEES over a set of runs.
#[derive(Debug, Clone)]
pub struct Summary {
    /// The mean over runs of the objective's cost (a failed run counts
    /// [`objective::FAILED`]).
    pub cost: f64,
    /// The drift at each drift time over runs; `None` when a run has no value there.
    pub drift: Vec<Option<Spread>>,
    /// Mean over runs of the per-run ANEES (2-dof), as `reckon study`.
    pub anees: Option<f64>,
    /// Runs that failed (no estimate or no positive-definite covariance).
    pub failed: usize,
}

/// Mean cost (seed order) and the drift/ANEES summary of `scores`.
pub fn summarize(scores: &[RunScore], scoring: &Scoring) -> Summary {
    let costs: Vec<f64> = scores.iter().map(|s| s.cost(scoring.objective)).collect();
    let failed = costs.iter().filter(|&&c| c >= FAILED).count();
    let cost = costs.iter().sum::<f64>() / costs.len().max(1) as f64;
    let drift = (0..scoring.drift_times_s.len())
        .map(|i| {
            let v: Vec<f64> = scores.iter().filter_map(|s| s.drift_m[i]).collect();
            if v.len() < scores.len() {
                return None;
            }
            Spread::of(&v)
        })
        .collect();
    let a: Vec<f64> = scores.iter().filter_map(|s| s.anees).collect();
    let anees =
        (!a.is_empty() && a.len() == scores.len()).then(|| a.iter().sum::<f64>() / a.len() as f64);
    Summary {
        cost,
        drift,
        anees,
        failed,
    }
}

/// How much `tuned` drifts beyond `base`: the sum over drift times of the relative excess of
/// the mean and of the p95 (`max(0, t − b)/b`), infinite where `tuned` has no drift and `base`
/// has one. Zero when `tuned` drifts no more anywhere.
pub fn drift_excess(tuned: &Summary, base: &Summary) -> f64 {
    let rel = |t: f64, b: f64| if t > b { (t - b) / b.max(1e-12) } else { 0.0 };
    tuned
        .drift
        .iter()
        .zip(&base.drift)
        .map(|(t, b)| match (t, b) {
            (Some(t), Some(b)) => rel(t.mean, b.mean) + rel(t.p95, b.p95),
            (None, Some(_)) => f64::INFINITY,
            _ => 0.0,
        })
        .sum()
}

/// The cost of the constrained search (minimise the objective subject to drifting no more
/// than `base` on the training runs): the objective where [`drift_excess`] is zero, else
/// `base`'s cost + 1 + the excess, so every point that drifts more scores worse than `base`
/// (which the simplex starts at, and so the best point found never drifts more) and the
/// search is led back by how much it drifts more.
pub fn constrained_cost(s: &Summary, base: &Summary) -> f64 {
    let excess = drift_excess(s, base);
    if excess == 0.0 {
        s.cost
    } else {
        base.cost + 1.0 + excess.min(FAILED)
    }
}

/// What a tune reports while it runs, for a front end to show (a progress bar, messages).
#[derive(Debug, Clone, Copy)]
pub enum Event<'a> {
    /// A stage begins: its name (`simulating`, `tuning`) and its number of steps (for a
    /// search, the most cost evaluations its iteration budget allows).
    Start {
        /// The stage's name.
        stage: &'static str,
        /// Steps the stage has at most.
        len: u64,
    },
    /// Steps done in the current stage; for a search, the best cost so far too.
    Step {
        /// Steps done so far (recordings simulated, cost evaluations).
        done: u64,
        /// The lowest cost found so far (searches only).
        best: Option<f64>,
    },
    /// The current stage ended.
    Finish,
    /// A message for the user: a warning about the input, the drift guard's second search,
    /// the starting values kept.
    Note(&'a str),
}

/// Receives a tune's [`Event`]s (from the worker threads too, hence `Sync`).
pub type Observer<'a> = &'a (dyn Fn(Event<'_>) + Sync);

/// Sends `event` to `observer`, if any.
fn tell(observer: Option<Observer<'_>>, event: Event<'_>) {
    if let Some(o) = observer {
        o(event);
    }
}

/// Nelder–Mead (see [`search`]) with the stage's progress sent to `observer`: a `tuning`
/// stage of at most `2·max_iters + n + 1` evaluations (`n` parameters).
fn observed_search(
    space: &Space,
    cost: CostFn<'_>,
    opts: &Search,
    observer: Option<Observer<'_>>,
) -> Result<Found> {
    let len = opts.max_iters * 2 + space.params().len() as u64 + 1;
    tell(
        observer,
        Event::Start {
            stage: "tuning",
            len,
        },
    );
    let found = search(space, cost, opts, &|n, best| {
        tell(
            observer,
            Event::Step {
                done: n as u64,
                best: Some(best),
            },
        )
    })?;
    tell(observer, Event::Finish);
    Ok(found)
}

/// Checks the optimiser's numbers (both kinds of tune): `--max-iters`, `--tolerance`.
pub fn check_search_numbers(max_iters: u64, tolerance: f64) -> Result<()> {
    reckon_core::limits::count(
        "--max-iters",
        max_iters,
        reckon_core::limits::MAX_ITERATIONS,
    )?;
    reckon_core::limits::nonnegative("--tolerance", tolerance, 1e9)?;
    Ok(())
}

/// The note the written file's header ends with when it holds the starting values.
pub const KEPT_NOTE: &str =
    "; the tuned values scored worse on the held-out data, so these are the starting values";

/// Whether the tuned values score worse than the starting ones on the held-out data (a
/// score that is not a number, or infinite, counts as worse).
fn scores_worse(start: f64, tuned: f64) -> bool {
    !matches!(
        tuned.partial_cmp(&start),
        Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
    )
}

/// Whether to write the starting values instead of the tuned ones: when the tuned values
/// score worse than the starting ones on the held-out data, unless `allow_worse`. A search
/// fits the data it is tuned on; values that are worse on data it has not seen fit that
/// data's noise, not the sensors', and a user who asked for a tuned configuration is better
/// served by the one known not to be worse. `held_out` names that data as for
/// [`held_out_note`], which gives the message saying what happened.
pub fn keep_start(allow_worse: bool, start: f64, tuned: f64, held_out: &str) -> bool {
    let _ = held_out;
    scores_worse(start, tuned) && !allow_worse
}

/// The message for the user when the tuned values score worse held out (`held_out`: which
/// data and score, "the validation seeds (nll)"): written anyway (`allow_worse`), or the
/// starting values written instead. `None` when they score no worse.
pub fn held_out_note(allow_worse: bool, start: f64, tuned: f64, held_out: &str) -> Option<String> {
    if !scores_worse(start, tuned) {
        return None;
    }
    Some(if allow_worse {
        format!(
            "warning: the tuned values score worse than the starting ones on {held_out}: \
             {start:.4} -> {tuned:.4}; written anyway (--allow-worse-validation)"
        )
    } else {
        format!(
            "the tuned values score worse than the starting ones on {held_out}: {start:.4} -> \
             {tuned:.4}. They fit the tuning data only, so the starting values are written \
             instead (--allow-worse-validation writes the tuned ones)"
        )
    })
}

/// [`keep_start`], its [`held_out_note`] sent to `observer`.
fn decide_kept(
    allow_worse: bool,
    start: f64,
    tuned: f64,
    held_out: &str,
    observer: Option<Observer<'_>>,
) -> bool {
    if let Some(note) = held_out_note(allow_worse, start, tuned, held_out) {
        tell(observer, Event::Note(&note));
    }
    keep_start(allow_worse, start, tuned, held_out)
}

/// Refuses an rl `--config` in reckon's TOML form: the tuned file is the input's
/// robot_localization YAML with only its process noise changed, which a TOML file cannot
/// give (the search would run and the writing fail at the end).
fn check_rl_yaml(path: &std::path::Path) -> Result<()> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
    {
        bail!(
            "--config {}: tune writes the tuned rl parameters into the input's \
             robot_localization YAML (changing only process_noise_covariance), and this file \
             holds them in reckon's TOML form: give the rl YAML file",
            path.display()
        );
    }
    Ok(())
}

/// The tuned parameters as a JSON object (name → value).
pub fn params_json(values: &[(&str, f64)]) -> serde_json::Map<String, serde_json::Value> {
    values
        .iter()
        .map(|(k, v)| (k.to_string(), serde_json::json!(v)))
        .collect()
}

/// Optimiser settings.
#[derive(Debug, Clone)]
pub struct Search {
    /// Nelder–Mead iteration budget.
    pub max_iters: u64,
    /// Stop when the standard deviation of the simplex costs is below this.
    pub tolerance: f64,
    /// Offset of the initial simplex vertices from the start (decades).
    pub step: f64,
}

/// Progress callback: evaluations so far and the best cost.
pub type Progress<'a> = &'a (dyn Fn(usize, f64) + Sync);

/// A cost over θ (already clamped into the bounds).
pub type CostFn<'a> = &'a (dyn Fn(&[f64]) -> f64 + Sync);

struct Problem<'a> {
    space: &'a Space,
    cost: CostFn<'a>,
    evals: AtomicUsize,
    best: Mutex<f64>,
    progress: Progress<'a>,
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, theta: &Self::Param) -> std::result::Result<f64, argmin::core::Error> {
        let (clamped, over) = self.space.clamp(theta);
        let cost = (self.cost)(&clamped) + 10.0 * over;
        let n = self.evals.fetch_add(1, Ordering::Relaxed) + 1;
        let best = {
            let mut b = self.best.lock().unwrap_or_else(|e| e.into_inner());
            if cost < *b {
                *b = cost;
            }
            *b
        };
        (self.progress)(n, best);
        Ok(cost)
    }
}

/// What the search found.
#[derive(Debug, Clone)]
pub struct Found {
    /// Best θ, clamped into the bounds.
    pub theta: Vec<f64>,
    /// The cost at the best θ.
    pub cost: f64,
    /// Cost evaluations made.
    pub evaluations: usize,
    /// Nelder–Mead iterations made.
    pub iterations: u64,
    /// Why it stopped (argmin's termination status).
    pub stopped: String,
    /// Wall time of the search, s.
    pub wall_s: f64,
}

impl Found {
    /// This second search's result, reporting the work of both (`earlier` ran first).
    pub fn after(mut self, earlier: &Found) -> Found {
        self.evaluations += earlier.evaluations;
        self.iterations += earlier.iterations;
        self.wall_s += earlier.wall_s;
        self
    }
}

/// Minimises `cost` over `space` (Nelder–Mead from the base point, see the module docs).
pub fn search(
    space: &Space,
    cost: CostFn<'_>,
    opts: &Search,
    progress: Progress<'_>,
) -> Result<Found> {
    let start = space.start();
    if start.is_empty() {
        bail!("no parameter to tune");
    }
    let mut simplex = vec![start.clone()];
    for i in 0..start.len() {
        let mut v = start.clone();
        v[i] += opts.step;
        simplex.push(space.clamp(&v).0);
    }
    let problem = Problem {
        space,
        cost,
        evals: AtomicUsize::new(0),
        best: Mutex::new(f64::INFINITY),
        progress,
    };
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(opts.tolerance)
        .context("Nelder–Mead set-up")?;
    let clock = std::time::Instant::now();
    let res = Executor::new(problem, solver)
        .configure(|s| s.max_iters(opts.max_iters))
        .run()
        .map_err(|e| anyhow::anyhow!("optimiser: {e}"))?;
    let state = res.state();
    let theta = state
        .get_best_param()
        .cloned()
        .unwrap_or_else(|| start.clone());
    let cost = state.get_best_cost();
    let iterations = state.get_iter();
    let stopped = format!("{}", state.get_termination_status());
    let evaluations = res
        .problem
        .problem
        .as_ref()
        .map(|p| p.evals.load(Ordering::Relaxed));
    Ok(Found {
        theta: space.clamp(&theta).0,
        cost,
        evaluations: evaluations.unwrap_or(0),
        iterations,
        stopped,
        wall_s: clock.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use params::rl_estimate_neutral;

    fn summary(cost: f64, drift: &[(f64, f64)]) -> Summary {
        Summary {
            cost,
            drift: drift
                .iter()
                .map(|&(mean, p95)| Some(Spread { mean, p95 }))
                .collect(),
            anees: None,
            failed: 0,
        }
    }

    /// Issue 34 (S5): tuned values worse on the held-out data were written without a word.
    /// The starting values are kept when the tuned ones score higher there (or cannot be
    /// scored), unless the user allows it.
    #[test]
    fn issue34_the_starting_values_are_kept_when_the_tuned_ones_are_worse_held_out() {
        assert!(keep_start(false, 3.53, 88.8, "test"));
        assert!(keep_start(false, 3.53, f64::INFINITY, "test"));
        assert!(keep_start(false, 3.53, f64::NAN, "test"));
        assert!(!keep_start(false, 3.53, 3.53, "test"));
        assert!(!keep_start(false, 3.53, 2.0, "test"));
        assert!(!keep_start(true, 3.53, 88.8, "test"));
    }

    /// The message says which values are written, with both scores to 4 decimals; none when
    /// the tuned values score no worse.
    #[test]
    fn held_out_note_says_which_values_are_written() {
        assert_eq!(held_out_note(false, 3.53, 3.53, "x"), None);
        assert_eq!(held_out_note(true, 3.53, 2.0, "x"), None);
        let kept = held_out_note(false, 3.53, 88.8, "the part").expect("worse");
        assert!(
            kept.starts_with(
                "the tuned values score worse than the starting ones on the part: \
                 3.5300 -> 88.8000. They fit the tuning data only, so the starting values are \
                 written instead"
            ),
            "{kept}"
        );
        let anyway = held_out_note(true, 3.53, f64::INFINITY, "the part").expect("worse");
        assert!(anyway.starts_with("warning: "), "{anyway}");
        assert!(anyway.ends_with("3.5300 -> inf; written anyway (--allow-worse-validation)"));
    }

    /// Relative excess by hand: 30 s mean 1.1 against 1.0 (+0.1), p95 1.9 against 2.0 (none),
    /// 60 s p95 6.0 against 4.0 (+0.5).
    #[test]
    fn drift_excess_sums_the_relative_excess_of_mean_and_p95() {
        let base = summary(8.0, &[(1.0, 2.0), (3.0, 4.0)]);
        let tuned = summary(2.0, &[(1.1, 1.9), (2.0, 6.0)]);
        assert!((drift_excess(&tuned, &base) - 0.6).abs() < 1e-12);
        assert_eq!(drift_excess(&base, &base), 0.0);
        // a violating point scores worse than the base, graded by the excess
        assert!((constrained_cost(&tuned, &base) - (8.0 + 1.0 + 0.6)).abs() < 1e-12);
        let better = summary(2.0, &[(0.9, 1.9), (2.0, 4.0)]);
        assert_eq!(constrained_cost(&better, &base), 2.0);
        // no drift where the base has one: never chosen
        let failed = Summary {
            drift: vec![None, None],
            ..summary(1.0, &[])
        };
        assert_eq!(drift_excess(&failed, &base), f64::INFINITY);
        assert_eq!(constrained_cost(&failed, &base), 8.0 + 1.0 + FAILED);
    }

    /// Issue 14: the IMU-only rows' tuned noise drifted 0.01–0.03 m more than the default,
    /// and the groups `rl_estimate_neutral` names must tune the covariance alone.
    #[test]
    fn issue14_estimate_neutral_noise_moves_the_covariance_only() {
        let mut scenario = reckon_sim::load_scenario("thesis-route").expect("scenario");
        scenario.duration_s = Some(40.0);
        let data = Dataset::simulate(&scenario, "imu", 7, 0..1, &|| {}).expect("simulate");
        let base = reckon_filter::preset("imu").expect("preset");
        let fuse = |names: &[&str], theta: f64| {
            let names: Vec<String> = names.iter().map(|n| n.to_string()).collect();
            let space = Space::rl(base.clone(), &names).expect("space");
            let cfg = space.rl_config(&vec![theta; names.len()]).expect("rl");
            fusion::fuse_rl(FilterKind::Ekf, cfg, &data.runs[0].records)
                .expect("fuse")
                .trajectory
        };
        let neutral = rl_estimate_neutral(&base);
        let default = fuse(&neutral, 0.0);
        let scaled = fuse(&neutral, -2.0);
        let other = fuse(&["q_linear_acceleration"], -2.0);
        assert_eq!(default.len(), scaled.len());
        let cov = |t: &Trajectory, k: usize| t.pose_covariance.as_ref().expect("cov")[k].0[(0, 0)];
        let last = default.len() - 1;
        // the covariance shrinks by far more than rounding (Q_pos, Q_vel / 100: 1600 → 1193 m²
        // after 40 s; the rest is the integrated acceleration's) …
        let (c_scaled, c_default) = (cov(&scaled, last), cov(&default, last));
        assert!(c_scaled < 0.9 * c_default, "{c_scaled} {c_default}");
        // … while every position is bit for bit the default's
        for k in 0..default.len() {
            assert_eq!(default.position(k), scaled.position(k), "pose {k}");
        }
        // a measured group's noise does move the estimate
        assert!((0..default.len()).any(|k| default.position(k) != other.position(k)));
    }
}
