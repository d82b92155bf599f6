//! The simulation loop: driver → vehicle dynamics → sensors → time-ordered records.
//!
//! Time advances from event to event (every sensor sample and driver update lands exactly
//! on its own stamp `round(k·10⁹/rate)` ns), with physics steps of at most 2 ms in between.
//! All randomness comes from Pcg64Mcg generators seeded from the run's seed only, one
//! stream per sensor (so that, e.g., enabling GNSS does not change the IMU noise).
//! Stamps are nanoseconds from 0 (the scenario start). At equal stamps records come in a
//! fixed order: tf_static, cmd_vel, truth, joint_states (wheels, steering), wheel odometry,
//! IMU, GNSS, vehicle bus. A stream with a recording latency keeps its header stamp and is
//! logged that much later (records stay in log-time order; ties in the order they were made).

use crate::imu::ImuSpec;
use crate::scenario::Scenario;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;
use rand_pcg::Pcg64Mcg;
use reckon_core::Record;
use reckon_core::msg::{Header, Message};

mod run;
use run::Run;

/// Frame names used in recordings.
pub const ODOM_FRAME: &str = "odom";
pub const BASE_FRAME: &str = "base_link";
pub const IMU_FRAME: &str = "imu_link";

/// Driver (and `/simulation/cmd_vel`) update rate, Hz.
pub const CONTROL_RATE_HZ: f64 = 20.0;
/// Largest physics step, s.
pub const MAX_STEP_S: f64 = 0.005;

/// Summary of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSummary {
    pub scenario: String,
    pub seed: u64,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Path length of `base_link`, m.
    pub distance_m: f64,
    pub records: usize,
    /// GNSS outages (s from start); empty without GNSS.
    pub gnss_outages: Vec<(f64, f64)>,
    /// The resolved IMU specification.
    pub imu: ImuSpec,
}

/// A finished run held in memory.
#[derive(Debug, Clone)]
pub struct Simulation {
    /// Every record, time-ordered.
    pub records: Vec<Record>,
    pub summary: SimSummary,
}

/// Simulates `scenario` with `seed` into memory.
pub fn simulate(scenario: &Scenario, seed: u64) -> Simulation {
    let mut records = Vec::new();
    let summary = simulate_into(scenario, seed, &mut |r| records.push(r));
    Simulation { records, summary }
}

/// The first `until_s` seconds of [`simulate`]`(scenario, seed)`: the run stops after its
/// last event at or before `until_s` (or where the whole run ends, if sooner). Every sensor
/// draws from its own stream in time order and nothing looks ahead, so each record stamped
/// at or before `until_s` is the whole run's; records a recording latency holds back past
/// `until_s` follow them, as at the end of a whole run. The summary is the prefix's.
pub fn simulate_until(scenario: &Scenario, seed: u64, until_s: f64) -> Simulation {
    let mut records = Vec::new();
    let summary = simulate_into_until(scenario, seed, Some(until_s), &mut |r| records.push(r));
    Simulation { records, summary }
}

fn stream(seed: u64, id: u64) -> Pcg64Mcg {
    Pcg64Mcg::seed_from_u64(seed ^ id.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

fn normal(rng: &mut Pcg64Mcg) -> f64 {
    rng.sample(StandardNormal)
}

struct Clock {
    rate: f64,
    k: u64,
}

impl Clock {
    fn new(rate: f64) -> Self {
        Clock { rate, k: 0 }
    }
    fn next_ns(&self) -> i64 {
        (self.k as f64 * 1e9 / self.rate).round() as i64
    }
}

fn header(stamp_ns: i64, frame: &str) -> Header {
    Header {
        stamp_ns,
        frame_id: frame.to_string(),
    }
}

fn rec(topic: &str, t: i64, msg: Message) -> Record {
    Record {
        topic: topic.to_string(),
        log_time_ns: t,
        msg,
    }
}

/// Steering-angle sensor: backlash (dead band of the linkage), gain error, offset, noise.
struct SteeringSensor {
    side: f64,
    half_play: f64,
    gain: f64,
    offset: f64,
    noise: f64,
}

impl SteeringSensor {
    fn read(&mut self, delta: f64, rng: &mut Pcg64Mcg) -> f64 {
        if delta - self.side > self.half_play {
            self.side = delta - self.half_play;
        } else if delta - self.side < -self.half_play {
            self.side = delta + self.half_play;
        }
        (1.0 + self.gain) * self.side + self.offset + self.noise * normal(rng)
    }
}

/// Simulates `scenario` with `seed`, handing each record to `sink` in time order.
pub fn simulate_into(scenario: &Scenario, seed: u64, sink: &mut impl FnMut(Record)) -> SimSummary {
    simulate_into_until(scenario, seed, None, sink)
}

fn simulate_into_until(
    scenario: &Scenario,
    seed: u64,
    until_s: Option<f64>,
    sink: &mut impl FnMut(Record),
) -> SimSummary {
    let mut run = Run::new(scenario, seed);
    if let Some(t) = until_s {
        run.stop_at(reckon_core::time::s_to_ns(t));
    }
    let mut n_records = 0usize;
    let mut delayed = Delayed::default();
    let lat = |s: f64| reckon_core::time::s_to_ns(s);
    let enc_lat = lat(scenario.encoders.latency_s);
    let imu_lat = lat(scenario.imu.latency_s);
    let gnss_lat = scenario.gnss.as_ref().map_or(0, |g| lat(g.latency_s));
    let bus_lat = scenario
        .vehicle_bus
        .as_ref()
        .map_or(0, |b| lat(b.latency_s));
    let mut emit = |mut r: Record, latency_ns: i64, now_ns: i64| {
        if latency_ns == 0 && delayed.heap.is_empty() {
            n_records += 1;
            sink(r);
            return;
        }
        r.log_time_ns += latency_ns;
        delayed.push(r);
        while let Some(r) = delayed.pop_until(now_ns) {
            n_records += 1;
            sink(r);
        }
    };
    emit(run.tf_static(), 0, 0);
    // at equal stamps in the order of the module docs
    while let Some(t_ns) = run.next_event() {
        run.physics_to(t_ns);
        if run.clk_ctrl.next_ns() == t_ns {
            emit(run.control(), 0, t_ns);
        }
        if run.clk_truth.next_ns() == t_ns {
            emit(run.truth(), 0, t_ns);
        }
        if run.clk_steer.next_ns() == t_ns {
            let r = run.steering();
            if scenario.steering.enabled && scenario.encoders.enabled {
                emit(r, enc_lat, t_ns);
            } else if scenario.steering.enabled {
                emit(r, 0, t_ns);
            }
        }
        if run.clk_enc.next_ns() == t_ns {
            let (joints, odometry) = run.encoders();
            if scenario.encoders.enabled {
                emit(joints, enc_lat, t_ns);
                if let Some(o) = odometry {
                    emit(o, enc_lat, t_ns);
                }
            }
        }
        if run.clk_imu.next_ns() == t_ns {
            emit(run.imu(), imu_lat, t_ns);
        }
        if run.clk_gnss.as_ref().is_some_and(|c| c.next_ns() == t_ns)
            && let Some(fix) = run.gnss()
        {
            emit(fix, gnss_lat, t_ns);
        }
        if run.clk_bus.as_ref().is_some_and(|c| c.next_ns() == t_ns)
            && let Some(b) = run.vehicle_bus()
        {
            emit(b, bus_lat, t_ns);
        }
    }
    while let Some(r) = delayed.pop_until(i64::MAX) {
        n_records += 1;
        sink(r);
    }
    run.summary(n_records)
}

/// Records held back by a recording latency, released in (log time, creation) order.
#[derive(Default)]
struct Delayed {
    heap: std::collections::BinaryHeap<std::cmp::Reverse<(i64, u64)>>,
    held: std::collections::HashMap<u64, Record>,
    next: u64,
}

impl Delayed {
    fn push(&mut self, r: Record) {
        let k = self.next;
        self.next += 1;
        self.heap.push(std::cmp::Reverse((r.log_time_ns, k)));
        self.held.insert(k, r);
    }

    /// The next record logged at or before `now_ns`.
    fn pop_until(&mut self, now_ns: i64) -> Option<Record> {
        let std::cmp::Reverse((t, _)) = *self.heap.peek()?;
        if t > now_ns {
            return None;
        }
        let std::cmp::Reverse((_, k)) = self.heap.pop()?;
        self.held.remove(&k)
    }
}
