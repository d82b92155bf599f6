//! The search: every configuration raced over seeds, simulations shared by hardware.
//!
//! Configurations are grouped by the hardware they are simulated with
//! ([`Space::hardware_of`]). A group runs seed after seed: one simulation per seed (seed `k`
//! uses `splitmix64(base + k)`, as `reckon study`), the wheel odometry re-derived once per
//! odometry mode its configurations need ([`super::wheels`]), one truth, then every
//! configuration still racing runs its filter on that recording. A configuration stops when
//! the stopping rule ([`super::summary::cannot_meet`]) proves it cannot meet a requirement
//! (never before `min_seeds`); a group stops simulating when none of its configurations is
//! left. Every configuration's result depends only on its own seeds, so groups run in
//! parallel, and any split of the groups into shards gives the same per-configuration
//! results.
//!
//! A run measures dead reckoning inside one window ([`dead_reckoning_window`]); in a scenario
//! with GNSS the window ends with the first outage, and nothing after it is measured. The
//! simulator and the filters are causal (nothing they produce at t depends on what comes
//! after t), so each drive is simulated only up to the window's end and a margin
//! ([`simulated_until`]), and the filters run on that: every value measured is that of the
//! whole drive (tested against whole drives in `super::tests`).

use super::costs::Costs;
use super::measure::{RunValues, dead_reckoning_window, measure, outage_grid};
use super::requirement::{Metric, Requirement};
use super::space::{Config, Hardware, Space};
use super::summary::{MetricSummary, bootstrap_seed, cannot_meet, max_outage};
use super::wheels::{odometry_in, recording_with};
use crate::fusion;
use crate::study::{run_seed, truth_of};
use anyhow::{Context, Result};
use rayon::prelude::*;
use reckon_sim::Scenario;
use reckon_vehicle::odometry::OdometryMode;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The fields that describe a configuration (JSON `choice` / `frontier` objects).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConfigDesc {
    /// The sensor set's full name (`+gnss` included), e.g. `wheel+steer+imu`.
    pub sensors: String,
    /// The filter's name (`ekf`, `ukf`, `eskf`, `plain`).
    pub filter: String,
    /// The price of the configuration's sensors, in the price table's currency.
    pub cost: f64,
    /// The IMU grade's name; `None` when the set uses no IMU.
    pub imu_grade: Option<String>,
    /// The IMU sample rate, Hz; `None` when the set uses no IMU.
    pub imu_rate_hz: Option<f64>,
    /// How many wheel encoders (0, 2 or 4).
    pub encoders: u32,
    /// The encoder resolution, ticks per wheel revolution; `None` without wheel odometry.
    pub encoder_ticks_per_rev: Option<u32>,
    /// The encoder sample rate, Hz; `None` without wheel odometry.
    pub encoder_rate_hz: Option<f64>,
    /// Whether the configuration has a steering-angle sensor.
    pub steering_sensor: bool,
    /// The GNSS fix rate, Hz; `None` without GNSS.
    pub gnss_rate_hz: Option<f64>,
}

impl ConfigDesc {
    /// The description of `c`, its indices resolved in `space` and priced with `costs`
    /// (an error when the table lacks a price it needs).
    pub fn of(space: &Space, costs: &Costs, c: &Config) -> Result<ConfigDesc> {
        Ok(ConfigDesc {
            sensors: c.sensors.full_name(),
            filter: c.filter.to_string(),
            cost: costs.cost(space, c)?,
            imu_grade: c.imu_grade.map(|g| space.imu_grades[g].name.clone()),
            imu_rate_hz: c.imu_rate.map(|r| space.imu_rates_hz[r]),
            encoders: c.sensors.wheels.map_or(0, |w| w.encoders()),
            encoder_ticks_per_rev: c.ticks.map(|t| space.encoder_ticks[t]),
            encoder_rate_hz: c.encoder_rate.map(|r| space.encoder_rates_hz[r]),
            steering_sensor: c.sensors.wheels.is_some_and(|w| w.steering_sensor()),
            gnss_rate_hz: c.gnss_rate.map(|r| space.gnss_rates_hz[r]),
        })
    }
}

/// What the search found for one configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// The configuration's id (its index in [`Space::configurations`]).
    pub id: usize,
    /// The configuration.
    pub config: ConfigDesc,
    /// Seeds run (fewer than asked when stopped early).
    pub seeds: usize,
    /// Whether the stopping rule stopped it before all seeds (it cannot meet a requirement).
    pub stopped_early: bool,
    /// One per distinct metric of the requirements.
    pub metrics: Vec<MetricSummary>,
    /// Longest outage (s) within every drift requirement's bound, from the seeds run.
    pub max_outage_s: Option<f64>,
}

/// The fixed inputs of a search.
#[derive(Debug, Clone)]
pub struct Search<'a> {
    /// The scenario each hardware group is fitted into.
    pub scenario: &'a Scenario,
    /// The search space.
    pub space: &'a Space,
    /// The price table.
    pub costs: &'a Costs,
    /// The requirements the stopping rule tests.
    pub requirements: &'a [Requirement],
    /// The distinct metrics of the requirements (each run measures these, in this order).
    pub metrics: &'a [Metric],
    /// Seeds per configuration.
    pub seeds: usize,
    /// Seed `k` is `splitmix64(base_seed + k)`.
    pub base_seed: u64,
    /// Seeds a configuration runs before it may be stopped.
    pub min_seeds: usize,
    /// Simulate each drive only up to the end of its measured window ([`simulated_until`]);
    /// `false` simulates whole drives (the same results, slower: for comparison).
    pub truncate: bool,
}

/// Where the search's time went (summed over threads: CPU seconds, roughly), for
/// `advise --json`'s `timing` and the summary line. Not part of the results.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Timing {
    /// Time spent simulating drives, s.
    pub simulate_s: f64,
    /// Time spent re-deriving wheel odometry for other odometry modes (wall time of that
    /// step, its modes in parallel), s.
    pub odometry_s: f64,
    /// Time spent in the filters (and measuring their estimates), s.
    pub filter_s: f64,
    /// Simulated drive time, s (the sum over simulations).
    pub simulated_s: f64,
    /// The drive time whole simulations would have taken, s.
    pub simulated_whole_s: f64,
}

impl Timing {
    fn add(&mut self, o: &Timing) {
        self.simulate_s += o.simulate_s;
        self.odometry_s += o.odometry_s;
        self.filter_s += o.filter_s;
        self.simulated_s += o.simulated_s;
        self.simulated_whole_s += o.simulated_whole_s;
    }
}

/// How far past the end of the measured window a drive is simulated, s: the window's
/// values come from the pairs of estimate and truth at or before its end and the first pair
/// after each grid time, which the margin holds several times over (10 s, plus three
/// periods of the slowest stream and the longest recording latency, for the filters that
/// wait for a slow stream's next message).
fn margin_s(scenario: &Scenario) -> f64 {
    let mut periods = vec![
        1.0 / scenario.truth.rate_hz,
        1.0 / scenario.imu.rate_hz,
        1.0 / scenario.encoders.rate_hz,
        1.0 / scenario.steering.rate_hz,
    ];
    let mut latency = scenario
        .imu
        .latency_s
        .max(scenario.encoders.latency_s)
        .max(0.0);
    if let Some(g) = &scenario.gnss {
        periods.push(1.0 / g.rate_hz);
        latency = latency.max(g.latency_s);
    }
    if let Some(b) = &scenario.vehicle_bus {
        periods.push(1.0 / b.rate_hz);
        latency = latency.max(b.latency_s);
    }
    let slowest = periods
        .into_iter()
        .filter(|p| p.is_finite())
        .fold(0.0, f64::max);
    10.0 + 3.0 * slowest + latency
}

/// Where a drive of `scenario` (the hardware fitted) needs to be simulated to for sets with
/// (`gnss`) or without GNSS: the end of the measured window and a margin (10 s, three periods
/// of the slowest stream and the longest latency); `None` (the whole drive) when the window
/// lasts to the end of the drive.
pub fn simulated_until(scenario: &Scenario, gnss: bool) -> Option<f64> {
    match dead_reckoning_window(scenario, gnss) {
        (_, Some(end)) => {
            let until = end + margin_s(scenario);
            (until < scenario.duration_s()).then_some(until)
        }
        (_, None) => None,
    }
}

/// Work done, for the effort report.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Effort {
    /// Filter runs made (one per configuration and seed raced).
    pub filter_runs: usize,
    /// Simulations made (one per hardware group and seed).
    pub simulations: usize,
}

/// Configurations grouped by hardware, groups in hardware order, configurations by id.
pub fn groups(space: &Space, configs: &[Config]) -> Vec<(Hardware, Vec<Config>)> {
    let mut m: BTreeMap<Hardware, Vec<Config>> = BTreeMap::new();
    for c in configs {
        m.entry(space.hardware_of(c)).or_default().push(*c);
    }
    m.into_iter().collect()
}

struct Racer {
    config: Config,
    runs: Vec<RunValues>,
    stopped: bool,
}

fn run_one(
    s: &Search,
    c: &Config,
    scenario: &Scenario,
    records: &[&reckon_core::Record],
    truth: &reckon_eval::Trajectory,
    seed_index: usize,
) -> Result<RunValues> {
    let preset = c.sensors.preset();
    let est = fusion::fuse_simulated_refs(c.filter, &preset, &scenario.imu.profile, records)
        .with_context(|| {
            format!(
                "{} on {}, seed {seed_index}",
                c.filter,
                c.sensors.full_name()
            )
        })?;
    let window = dead_reckoning_window(s.scenario, c.sensors.gnss);
    let grid = outage_grid(super::measure::horizon_s(s.scenario, c.sensors.gnss));
    Ok(measure(&est.trajectory, truth, window, s.metrics, &grid))
}

/// Races one hardware group; `on_runs(n)` reports filter runs done or skipped.
pub fn race_group(
    s: &Search,
    hw: &Hardware,
    configs: &[Config],
    on_runs: &(dyn Fn(u64) + Sync),
) -> Result<(Vec<Outcome>, Effort, Timing)> {
    let scenario = s.space.apply(s.scenario, hw, OdometryMode::Differential);
    // every set of a space fuses GNSS when the scenario has it, so one window for the group
    let gnss = configs.first().is_some_and(|c| c.sensors.gnss);
    let until = if s.truncate {
        simulated_until(&scenario, gnss)
    } else {
        None
    };
    let mut timing = Timing::default();
    let clock = std::time::Instant::now;
    let mut racers: Vec<Racer> = configs
        .iter()
        .map(|c| Racer {
            config: *c,
            runs: Vec::new(),
            stopped: false,
        })
        .collect();
    let mut effort = Effort::default();
    for k in 0..s.seeds {
        let alive: Vec<usize> = (0..racers.len()).filter(|&i| !racers[i].stopped).collect();
        if alive.is_empty() {
            break;
        }
        let t = clock();
        let sim = match until {
            Some(u) => reckon_sim::simulate_until(&scenario, run_seed(s.base_seed, k), u),
            None => reckon_sim::simulate(&scenario, run_seed(s.base_seed, k)),
        };
        timing.simulate_s += t.elapsed().as_secs_f64();
        timing.simulated_s += sim.summary.duration_s;
        timing.simulated_whole_s += scenario.duration_s();
        effort.simulations += 1;
        let (truth, _) = truth_of(&sim.records)?;
        let mut modes: Vec<OdometryMode> = Vec::new();
        for &i in &alive {
            let m = mode_of(&racers[i].config);
            if !modes.contains(&m) {
                modes.push(m);
            }
        }
        // the simulated recording as it is for differential odometry (no copy), re-derived
        // for the other modes
        let t = clock();
        let odometry: Vec<(OdometryMode, Vec<(usize, reckon_core::Record)>)> = modes
            .par_iter()
            .filter(|&&m| m != OdometryMode::Differential)
            .map(|&m| (m, odometry_in(&scenario, &sim.records, m)))
            .collect();
        // the simulated recording as it is for differential odometry, its odometry replaced
        // for the other modes (references: no record is copied)
        let recordings: Vec<(OdometryMode, Vec<&reckon_core::Record>)> = modes
            .iter()
            .map(|&m| match odometry.iter().find(|(mm, _)| *mm == m) {
                Some((_, o)) => (m, recording_with(&sim.records, o)),
                None => (m, sim.records.iter().collect()),
            })
            .collect();
        timing.odometry_s += t.elapsed().as_secs_f64();
        let results: Vec<(Result<RunValues>, f64)> = alive
            .par_iter()
            .map(|&i| {
                let t = clock();
                let c = &racers[i].config;
                let m = mode_of(c);
                let records = &recordings
                    .iter()
                    .find(|(mm, _)| *mm == m)
                    .expect("every needed mode was derived")
                    .1;
                let r = run_one(s, c, &scenario, records, &truth, k);
                (r, t.elapsed().as_secs_f64())
            })
            .collect();
        effort.filter_runs += alive.len();
        for (&i, (r, secs)) in alive.iter().zip(results) {
            timing.filter_s += secs;
            let racer = &mut racers[i];
            racer.runs.push(r?);
            let n = racer.runs.len();
            if n >= s.min_seeds && n < s.seeds {
                let stop = s.requirements.iter().any(|req| {
                    let m = s.metrics.iter().position(|m| *m == req.metric).unwrap_or(0);
                    let seen: Vec<Option<f64>> = racer.runs.iter().map(|v| v.metrics[m]).collect();
                    cannot_meet(req, &seen, s.seeds)
                });
                if stop {
                    racer.stopped = true;
                    on_runs((s.seeds - n) as u64);
                }
            }
        }
        on_runs(alive.len() as u64);
    }
    let outcomes = racers
        .into_iter()
        .map(|r| outcome(s, r))
        .collect::<Result<Vec<_>>>()?;
    Ok((outcomes, effort, timing))
}

fn mode_of(c: &Config) -> OdometryMode {
    c.sensors
        .wheels
        .map_or(OdometryMode::Differential, |w| w.odometry())
}

fn outcome(s: &Search, r: Racer) -> Result<Outcome> {
    let metrics = (0..s.metrics.len())
        .map(|m| {
            let v: Vec<Option<f64>> = r.runs.iter().map(|x| x.metrics[m]).collect();
            MetricSummary::of(&v, bootstrap_seed(s.base_seed, r.config.id, m))
        })
        .collect();
    let grid = outage_grid(super::measure::horizon_s(s.scenario, r.config.sensors.gnss));
    let grids: Vec<Vec<Option<f64>>> = r.runs.iter().map(|x| x.grid.clone()).collect();
    Ok(Outcome {
        id: r.config.id,
        config: ConfigDesc::of(s.space, s.costs, &r.config)?,
        seeds: r.runs.len(),
        stopped_early: r.stopped,
        metrics,
        max_outage_s: max_outage(s.requirements, &grid, &grids),
    })
}

/// Races the given groups in parallel; outcomes by id.
pub fn race(
    s: &Search,
    groups: &[(Hardware, Vec<Config>)],
    on_runs: &(dyn Fn(u64) + Sync),
) -> Result<(Vec<Outcome>, Effort, Timing)> {
    let parts: Vec<(Vec<Outcome>, Effort, Timing)> = groups
        .par_iter()
        .map(|(hw, configs)| race_group(s, hw, configs, on_runs))
        .collect::<Result<_>>()?;
    let mut outcomes = Vec::new();
    let mut effort = Effort::default();
    let mut timing = Timing::default();
    for (o, e, t) in parts {
        outcomes.extend(o);
        effort.filter_runs += e.filter_runs;
        effort.simulations += e.simulations;
        timing.add(&t);
    }
    outcomes.sort_by_key(|o| o.id);
    Ok((outcomes, effort, timing))
}
