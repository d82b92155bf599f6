//! The robot_localization node loop over recorded messages (rl `RosFilter`, docs/robot_localization.md §4, §6),
//! without any I/O: feed [`Record`]s in log-time order to [`Node::process`], collect the
//! [`Estimate`]s it publishes.
//!
//! - **Routing**: each record's topic goes to the configured sensors (`odomN`, `twistN`,
//!   `poseN`, `imuN`); `/tf_static` records add static transforms; the control topic
//!   (`cmd_vel`) feeds the control term.
//! - **Clock**: the node clock is the record log time. Every `1/frequency` s of that clock a
//!   cycle runs: queued measurements stamped at or before now are fused in stamp order; with
//!   none queued and `sensor_timeout` elapsed the filter predicts to now; the estimate is
//!   published (stamped with the filter time) only when the filter time advanced.
//! - **Per measurement**: the first one initialises the filter (measured entries copied into
//!   state and covariance); later ones predict by `Δ = t − t_filter` when `Δ > 0` and then
//!   correct; a measurement older than the filter time is fused without prediction and never
//!   moves time back — unless `smooth_lagged_data` is on: then the filter goes back to the
//!   state saved before that stamp and fuses the later measurements again (`lagged`).
//! - **Time jumps**: a message older than the previous one on its topic is dropped; with
//!   `reset_on_time_jump` the filter also starts over (a looped or restarted recording).
//! - **`set_pose`** (a `PoseWithCovarianceStamped` on the node's `set_pose` topic, reference
//!   §4.9): the queue, the smoothing history and the differential/relative bookkeeping are
//!   cleared; the state becomes that pose (in the world frame, velocities and accelerations 0),
//!   P its 6×6 covariance with 1e-6 elsewhere on the diagonal, the filter time the node clock;
//!   messages stamped at or before it are dropped from then on.
//! - **Bad samples** are skipped and counted per topic, never fused: non-finite values or
//!   variances on fused entries, a fused covariance block that is not positive definite once
//!   its diagonal is repaired as rl repairs it (|σ²|, at least 1e-9: zero and negative
//!   variances are accepted), stamps going backwards on a topic, missing transforms, wrong types.

mod cycle;
mod estimator;
pub mod preset_rules;
mod sensors;
mod validate;

use crate::config::{FilterConfig, SensorKind};
use crate::ekf::Ekf;
use crate::filter::{Filter, FilterKind};
use crate::frames::{FrameGraph, frame_key};
use crate::lagged::{Command, History};
use crate::measurement::{Correction, Measurement};
use crate::model::ProcessNoise;
use crate::prepare::*;
use crate::state::*;
use crate::ukf::{Ukf, UkfParams};
use nalgebra::{Isometry3, Matrix6, UnitQuaternion, Vector3};
use reckon_core::msg::{Message, Record, TransformStamped};
use reckon_core::time::s_to_ns;
use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};
use validate::validate_pose;

/// A twist variance at or above this is "not measured" (only with preset rules).
const NOT_MEASURED: f64 = preset_rules::NOT_MEASURED_VARIANCE;

/// Per-topic input accounting (messages, not parts).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct InputCounts {
    /// At least one part was fused (or initialised the filter).
    pub used: u64,
    /// Every fusable part was rejected by its Mahalanobis gate.
    pub rejected: u64,
    /// Not fused: bad sample, backwards stamp, missing transform, wrong type, never processed.
    pub skipped: u64,
    /// Why messages were skipped (reason → count).
    pub skip_reasons: BTreeMap<String, u64>,
}

impl InputCounts {
    /// The counts as `fuse --json` reports them (`skip_reasons` only when there are some).
    pub fn to_json(&self) -> serde_json::Value {
        let mut o = serde_json::json!({"used": self.used, "rejected": self.rejected, "skipped": self.skipped});
        if !self.skip_reasons.is_empty() {
            o["skip_reasons"] = serde_json::json!(self.skip_reasons);
        }
        o
    }

    /// The counts as a line of the text summary.
    pub fn report_line(&self, topic: &str) -> String {
        format!(
            "  {topic}: used {}, rejected {}, skipped {}",
            self.used, self.rejected, self.skipped
        )
    }
}

/// Errors building a node.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NodeError {
    #[error("static transform: {0}")]
    Transform(String),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum PartKind {
    Pose = 0,
    Twist = 1,
    Accel = 2,
}

struct Queued {
    stamp_ns: i64,
    seq: u64,
    msg_id: u64,
    meas: Measurement,
    /// Replayed after a revert: the control command it was first fused under.
    command: Option<Command>,
}
impl PartialEq for Queued {
    fn eq(&self, o: &Self) -> bool {
        (self.stamp_ns, self.seq) == (o.stamp_ns, o.seq)
    }
}
impl Eq for Queued {}
impl PartialOrd for Queued {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Queued {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        (self.stamp_ns, self.seq).cmp(&(o.stamp_ns, o.seq))
    }
}

struct PendingMsg {
    topic: std::sync::Arc<str>,
    parts_left: u32,
    used: bool,
    rejected: bool,
}

#[derive(Default)]
struct SensorState {
    /// Last header stamp per part (pose, twist, accel).
    last_stamp: [Option<i64>; 3],
    /// Relative mode: the first pose (in the message frame).
    relative_origin: Option<Isometry3<f64>>,
    /// Differential mode: the previous pose, its covariance and stamp.
    previous: Option<(Isometry3<f64>, Matrix6<f64>, i64)>,
    /// An IMU's mount RPY, for the mount it was computed from.
    mount: Option<crate::prepare::MountRpy>,
    /// The covariances last accepted: pose, twist; IMU orientation, rate, acceleration.
    pose_cov: validate::CheckedCov<6>,
    twist_cov: validate::CheckedCov<6>,
    imu_cov: [validate::CheckedCov<3>; 3],
}

/// The rl node over recorded messages.
pub struct Node {
    /// The filter's name (`ekf`, `ukf`; a filter given to [`Node::with_filter`]: `ekf`).
    name: &'static str,
    config: FilterConfig,
    filter: Box<dyn Filter>,
    frames: FrameGraph,
    /// Lookups answered since the frames last changed: (target, source, result).
    frame_cache: Vec<(String, String, Option<Isometry3<f64>>)>,
    /// Topic → the sensors reading it (a few topics: a scan beats hashing the name).
    routes: Vec<(String, std::sync::Arc<[usize]>)>,
    /// `config.sensors`, shared so a message's handler borrows its sensor without a copy.
    sensors: std::sync::Arc<[crate::config::SensorConfig]>,
    sensor_state: Vec<SensorState>,
    /// Boxed: a measurement with its covariance is ~2 KB, and the heap moves its entries.
    queue: BinaryHeap<Reverse<Box<Queued>>>,
    /// Boxes of fused parts, reused by the next enqueue (one allocation per queue slot, not
    /// per measurement). Boxed on purpose: the heap holds boxes, and these are its boxes.
    #[allow(clippy::vec_box)]
    spare: Vec<Box<Queued>>,
    /// Topic names handed to pending messages (one allocation per topic).
    topic_names: Vec<std::sync::Arc<str>>,
    pending: BTreeMap<u64, PendingMsg>,
    counts: BTreeMap<String, InputCounts>,
    next_msg_id: u64,
    seq: u64,
    initialized: bool,
    filter_time_ns: i64,
    last_published_ns: Option<i64>,
    next_cycle_ns: Option<i64>,
    period_ns: i64,
    clock_ns: i64,
    command: [f64; 6],
    command_time_ns: Option<i64>,
    prev_cycle: Option<(i64, Vector3<f64>)>,
    angular_accel: Vector3<f64>,
    latest: Option<Estimate>,
    warnings: Vec<String>,
    warned: std::collections::HashSet<String>,
    base_alias: Option<String>,
    predictions: u64,
    corrections: u64,
    /// `smooth_lagged_data`: saved states and measurements.
    history: History,
    /// The command of the measurement being replayed (else the live one is used).
    replay_command: Option<Command>,
    reverts: u64,
    late: u64,
    /// Stamp of the last `set_pose`: messages stamped at or before it are dropped.
    last_set_pose_ns: Option<i64>,
    resets: u64,
    /// The initial rest (only with `config.preset_rules`).
    rest: preset_rules::RestTracker,
    /// The bias removed from the IMU message being handled (zero without preset rules).
    gyro_bias: Vector3<f64>,
    /// Fields a preset left out because the recording does not measure them: (field, why).
    disabled: Vec<(String, String)>,
    /// The IMU frame whose rates the initial rest measured.
    rest_imu_frame: Option<String>,
    /// The heading turn taken back at the rest's end (rad).
    rest_turn_undone: f64,
    /// Per gated topic: messages rejected in a row.
    reject_runs: Vec<(std::sync::Arc<str>, u32)>,
    /// Messages fused ungated after a run of rejections.
    reacquired: u64,
}

/// The topic rl's node takes pose resets on (relative to its namespace).
pub(crate) const SET_POSE_TOPIC: &str = "set_pose";

impl Node {
    /// A node running the given rl filter kind.
    pub fn new(
        config: FilterConfig,
        kind: FilterKind,
        static_tfs: &[TransformStamped],
    ) -> Result<Node, NodeError> {
        let mut config = config;
        let measures_acceleration = config
            .sensors
            .iter()
            .any(|s| s.config[AX] || s.config[AY] || s.config[AZ]);
        if kind == FilterKind::Ukf
            && !measures_acceleration
            && config
                .preset_rules
                .as_ref()
                .is_some_and(|r| r.ukf_constant_velocity)
        {
            for i in [AX, AY, AZ] {
                config.process_noise_covariance[(i, i)] = 0.0;
            }
        }
        let noise = ProcessNoise::new(
            config.process_noise_covariance,
            config.dynamic_process_noise_covariance,
        );
        let x0 = config.initial_state;
        let p0 = config.initial_estimate_covariance;
        let filter: Box<dyn Filter> = match kind {
            FilterKind::Ekf => Box::new(Ekf::new(x0, p0, noise)),
            FilterKind::Ukf => Box::new(Ukf::new(
                x0,
                p0,
                noise,
                UkfParams {
                    alpha: config.alpha,
                    kappa: config.kappa,
                    beta: config.beta,
                },
            )),
        };
        let mut node = Self::with_filter(config, filter, static_tfs)?;
        node.name = kind.name();
        Ok(node)
    }

    /// A node around any [`Filter`] (for filter kinds defined elsewhere).
    pub fn with_filter(
        config: FilterConfig,
        filter: Box<dyn Filter>,
        static_tfs: &[TransformStamped],
    ) -> Result<Node, NodeError> {
        let mut frames = FrameGraph::new();
        for t in static_tfs {
            frames.insert(t).map_err(NodeError::Transform)?;
        }
        let mut routes: BTreeMap<String, Vec<usize>> = BTreeMap::new();
        for (i, s) in config.sensors.iter().enumerate() {
            if s.config.iter().any(|&b| b) {
                routes.entry(s.topic.clone()).or_default().push(i);
            }
        }
        let period_ns = s_to_ns(1.0 / config.frequency).max(1);
        let n = config.sensors.len();
        let sensors = config.sensors.clone().into();
        Ok(Node {
            name: FilterKind::Ekf.name(),
            sensors,
            config,
            filter,
            frames,
            routes: routes.into_iter().map(|(k, v)| (k, v.into())).collect(),
            frame_cache: Vec::new(),
            sensor_state: (0..n).map(|_| SensorState::default()).collect(),
            queue: BinaryHeap::new(),
            spare: Vec::new(),
            topic_names: Vec::new(),
            pending: BTreeMap::new(),
            counts: BTreeMap::new(),
            next_msg_id: 0,
            seq: 0,
            initialized: false,
            filter_time_ns: 0,
            last_published_ns: None,
            next_cycle_ns: None,
            period_ns,
            clock_ns: i64::MIN,
            command: [0.0; 6],
            command_time_ns: None,
            prev_cycle: None,
            angular_accel: Vector3::zeros(),
            latest: None,
            warnings: Vec::new(),
            warned: Default::default(),
            base_alias: None,
            predictions: 0,
            corrections: 0,
            history: History::default(),
            replay_command: None,
            reverts: 0,
            late: 0,
            last_set_pose_ns: None,
            resets: 0,
            rest: Default::default(),
            gyro_bias: Vector3::zeros(),
            disabled: Vec::new(),
            rest_imu_frame: None,
            rest_turn_undone: 0.0,
            reject_runs: Vec::new(),
            reacquired: 0,
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &FilterConfig {
        &self.config
    }

    /// The filter core.
    pub fn filter(&self) -> &dyn Filter {
        self.filter.as_ref()
    }

    /// Per-topic counts of configured inputs.
    pub fn inputs(&self) -> &BTreeMap<String, InputCounts> {
        &self.counts
    }

    /// Warnings raised while running (each distinct one once).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The last published estimate.
    pub fn latest(&self) -> Option<&Estimate> {
        self.latest.as_ref()
    }

    /// The filter's current state (even if not yet published), once initialised.
    pub fn current(&self) -> Option<Estimate> {
        self.initialized.then(|| Estimate {
            stamp_ns: self.filter_time_ns,
            state: *self.filter.state(),
            covariance: *self.filter.covariance(),
        })
    }

    /// Number of predictions and corrections run so far.
    pub fn step_counts(&self) -> (u64, u64) {
        (self.predictions, self.corrections)
    }

    fn warn_once(&mut self, key: &str, text: String) {
        if self.warned.insert(key.to_string()) {
            self.warnings.push(text);
        }
    }

    fn count(&mut self, topic: &str) -> &mut InputCounts {
        if !self.counts.contains_key(topic) {
            self.counts
                .insert(topic.to_string(), InputCounts::default());
        }
        self.counts.get_mut(topic).expect("inserted above")
    }

    fn skip(&mut self, topic: &str, reason: &str) {
        let c = self.count(topic);
        c.skipped += 1;
        *c.skip_reasons.entry(reason.to_string()).or_insert(0) += 1;
    }

    /// Feeds one record (in log-time order). Returns the estimates published meanwhile.
    pub fn process(&mut self, rec: &Record) -> Vec<Estimate> {
        let mut out = Vec::new();
        self.process_with(rec, &mut |e| out.push(e));
        out
    }

    /// As [`Node::process`], handing each published estimate to `sink` as it is made: memory
    /// stays constant however many cycles a gap in the recording spans.
    pub fn process_with(&mut self, rec: &Record, sink: &mut dyn FnMut(Estimate)) {
        self.advance_with(rec.log_time_ns, sink);
        self.ingest(rec);
    }

    /// Moves the node clock to `now_ns` (never back) without a message, running the cycles
    /// due meanwhile, as rl's timer does on a live graph. Returns the estimates published.
    pub fn advance(&mut self, now_ns: i64) -> Vec<Estimate> {
        let mut out = Vec::new();
        self.advance_with(now_ns, &mut |e| out.push(e));
        out
    }

    /// As [`Node::advance`], handing each published estimate to `out` as it is made.
    pub fn advance_with(&mut self, now_ns: i64, out: &mut dyn FnMut(Estimate)) {
        let t = now_ns.max(self.clock_ns);
        self.clock_ns = t;
        match self.next_cycle_ns {
            None => self.next_cycle_ns = Some(t + self.period_ns),
            Some(_) => {
                while let Some(c) = self.next_cycle_ns
                    && c <= t
                {
                    self.cycle(c, out);
                    self.next_cycle_ns = Some(c + self.period_ns);
                }
            }
        }
    }

    /// Ends the replay: one last cycle at the last clock time; unprocessed messages count as
    /// skipped. Returns the estimates published.
    pub fn finish(&mut self) -> Vec<Estimate> {
        let mut out = Vec::new();
        if self.clock_ns > i64::MIN {
            self.cycle(self.clock_ns, &mut |e| out.push(e));
        }
        while let Some(Reverse(q)) = self.queue.pop() {
            self.part_done(q.msg_id, None);
        }
        out
    }

    fn ingest(&mut self, rec: &Record) {
        if let Message::Tf(tfs) = &rec.msg {
            // only static transforms: a dynamic /tf (odom → base_link…) is not a mount
            if frame_key(&rec.topic) == frame_key(reckon_core::msg::topics::TF_STATIC) {
                for tf in tfs {
                    self.frame_cache.clear();
                    if let Err(e) = self.frames.insert(tf) {
                        self.warn_once(&format!("tf:{e}"), format!("{}: {e}", rec.topic));
                    }
                }
            }
            return;
        }
        if self.config.use_control && self.is_control_topic(&rec.topic) {
            let tw = match &rec.msg {
                Message::Twist(t) => Some(t.clone()),
                Message::TwistStamped(t) => Some(t.twist.clone()),
                _ => None,
            };
            if let Some(tw) = tw {
                let v = tw.to_array();
                if v.iter().all(|x| x.is_finite()) {
                    self.command = v;
                    self.command_time_ns = Some(rec.log_time_ns);
                }
            }
            return;
        }
        if let Message::PoseWithCovarianceStamped(p) = &rec.msg
            && is_topic(&rec.topic, SET_POSE_TOPIC)
        {
            self.set_pose(rec, p);
            return;
        }
        let route = self.routes.iter().find(|(t, _)| *t == rec.topic);
        let Some(sensors) = route.map(|(_, s)| std::sync::Arc::clone(s)) else {
            return;
        };
        if self.last_set_pose_ns.is_some_and(|t| rec.stamp_ns() <= t) {
            self.skip(&rec.topic, "stamped at or before the last set_pose");
            return;
        }
        if self.config.preset_rules.is_some() {
            self.apply_preset_rules(&sensors, rec);
        }
        for &si in sensors.iter() {
            self.handle_sensor(si, rec);
        }
    }

    /// [`preset_rules`]: the initial rest's gyro bias, unmeasured twist fields left out.
    fn apply_preset_rules(&mut self, sensors: &[usize], rec: &Record) {
        let Some(rules) = self.config.preset_rules.clone() else {
            return;
        };
        let t = reckon_core::time::ns_to_s(rec.stamp_ns());
        for &si in sensors {
            let (kind, mask) = (self.sensors[si].kind, self.sensors[si].config);
            let twist = match (&kind, &rec.msg) {
                (SensorKind::Odom, Message::Odometry(o)) => Some((&o.twist, &o.child_frame_id)),
                (SensorKind::Twist, Message::TwistWithCovarianceStamped(m)) => {
                    Some((&m.twist, &m.header.frame_id))
                }
                (SensorKind::Imu, Message::Imu(m)) => {
                    // the rest is told by a speed: without one no bias is measured
                    let has_speed = self.sensors.iter().any(|w| {
                        matches!(w.kind, SensorKind::Odom | SensorKind::Twist) && w.config[VX]
                    });
                    if has_speed && mask[VROLL..=VYAW].iter().any(|&b| b) {
                        self.gyro_bias = self.rest.on_gyro(t, &m.angular_velocity);
                        if self.rest_imu_frame.is_none() {
                            self.rest_imu_frame = Some(m.header.frame_id.clone());
                        }
                    }
                    None
                }
                _ => None,
            };
            let Some((tw, _)) = twist else { continue };
            if mask[VX] {
                self.rest.on_speed(t, tw.twist.linear.x, &rules);
                if let Some(turn) = self.rest.take_rest_turn() {
                    self.undo_rest_turn(&turn);
                }
            }
            if !rules.measured_only {
                continue;
            }
            let off: Vec<usize> = (VX..=VYAW)
                .filter(|&i| mask[i] && tw.covariance[(i - VX, i - VX)] >= NOT_MEASURED)
                .collect();
            if off.is_empty() {
                continue;
            }
            let mut all = self.sensors.to_vec();
            for &i in &off {
                all[si].config[i] = false;
                self.config.sensors[si].config[i] = false;
                self.disabled.push((
                    format!("{}.{}", all[si].name(), NAMES[i]),
                    format!(
                        "{}: twist variance {} ≥ {NOT_MEASURED} (not measured)",
                        rec.topic,
                        reckon_core::limits::show(tw.covariance[(i - VX, i - VX)])
                    ),
                ));
            }
            self.sensors = all.into();
        }
    }

    /// Takes back from the heading the turn the rates fused during the initial rest made
    /// ([`preset_rules`]): `turn` in the IMU's frame, its vertical component in `base_link`.
    fn undo_rest_turn(&mut self, turn: &Vector3<f64>) {
        let Some(frame) = self.rest_imu_frame.clone() else {
            return;
        };
        let Some(base_from_imu) = self.lookup_base_from(&frame) else {
            return;
        };
        let dz = (base_from_imu.rotation * turn).z;
        if !self.initialized || !dz.is_finite() || dz == 0.0 {
            return;
        }
        let mut x = *self.filter.state();
        x[YAW] -= dz;
        wrap_state_angles(&mut x);
        let p = *self.filter.covariance();
        self.filter.reset_to(x, p);
        self.rest_turn_undone = dz;
    }

    /// A message older than the previous one on its topic: dropped; with `reset_on_time_jump`
    /// (rl noetic under sim time, which a replay is; rl for ROS 2 ignores the parameter) the
    /// filter also starts over, as rl's `reset`: uninitialised, queue, history and per-sensor
    /// bookkeeping cleared, the node clock following the recording back.
    fn stamp_went_back(&mut self, rec: &Record) {
        if !self.config.reset_on_time_jump {
            self.skip(&rec.topic, "stamp older than the previous message");
            return;
        }
        self.drop_queue_and_history("cleared by a time-jump reset");
        for st in &mut self.sensor_state {
            *st = SensorState::default();
        }
        self.filter.reset_to(
            self.config.initial_state,
            self.config.initial_estimate_covariance,
        );
        self.initialized = false;
        self.last_set_pose_ns = None;
        self.last_published_ns = None;
        self.prev_cycle = None;
        self.clock_ns = rec.log_time_ns;
        self.next_cycle_ns = Some(rec.log_time_ns + self.period_ns);
        self.resets += 1;
        self.skip(
            &rec.topic,
            "stamp older than the previous message (filter reset)",
        );
    }

    /// Drops every queued part unprocessed (counted under `reason`) and the smoothing history,
    /// as rl's set_pose and reset clear their queue.
    fn drop_queue_and_history(&mut self, reason: &str) {
        while let Some(Reverse(q)) = self.queue.pop() {
            self.drop_part(q.msg_id, reason);
        }
        self.history = History::default();
    }

    /// How often `reset_on_time_jump` started the filter over.
    pub fn resets(&self) -> u64 {
        self.resets
    }

    /// rl's `set_pose` (docs/robot_localization.md §4.9).
    fn set_pose(&mut self, rec: &Record, p: &reckon_core::msg::PoseWithCovarianceStamped) {
        let all = [true; STATE_SIZE];
        let mut unmemoised = validate::CheckedCov::default();
        if let Err(why) = validate_pose(
            Some((&p.pose.pose, &p.pose.covariance)),
            &all,
            &mut unmemoised,
        ) {
            self.skip(&rec.topic, &why);
            return;
        }
        let world = self.config.world_frame.clone();
        let frame = if p.header.frame_id.is_empty() {
            world.clone()
        } else {
            p.header.frame_id.clone()
        };
        let Some(world_from_frame) = self.lookup(&world, &frame) else {
            self.skip(&rec.topic, "no transform to the world frame");
            return;
        };
        let m = pose_measurement(
            &p.pose.pose.position,
            &unit_or_identity(&p.pose.pose.orientation),
            &p.pose.covariance,
            &all,
            &world_from_frame,
            f64::INFINITY,
        );
        let mut x = StateVector::zeros();
        let mut cov = StateCovariance::identity() * 1e-6;
        for i in 0..6 {
            x[i] = m.z[i];
            for k in 0..6 {
                cov[(i, k)] = m.r[(i, k)];
            }
        }
        wrap_state_angles(&mut x);
        self.drop_queue_and_history("cleared by set_pose");
        for st in &mut self.sensor_state {
            st.previous = None;
            st.relative_origin = None;
        }
        self.filter.reset_to(x, cov);
        self.initialized = true;
        self.filter_time_ns = self.clock_ns;
        self.last_set_pose_ns = Some(rec.stamp_ns());
        self.count(&rec.topic).used += 1;
    }

    fn is_control_topic(&self, topic: &str) -> bool {
        is_topic(topic, &self.config.control_topic)
    }

    /// Which records can change what the node does: its sensor topics, `/tf_static`, any
    /// `set_pose` and (with `use_control`) the control topic. A replay may pass over the
    /// others undecoded, moving the node clock through their times ([`Node::advance`]): the
    /// node then publishes exactly what it publishes when it reads them.
    pub fn topic_filter(&self) -> impl Fn(&str) -> bool + Send + Sync + 'static {
        let routes: std::collections::HashSet<String> =
            self.routes.iter().map(|(t, _)| t.clone()).collect();
        let control = self
            .config
            .use_control
            .then(|| self.config.control_topic.clone());
        move |topic: &str| {
            frame_key(topic) == frame_key(reckon_core::msg::topics::TF_STATIC)
                || is_topic(topic, SET_POSE_TOPIC)
                || control.as_deref().is_some_and(|c| is_topic(topic, c))
                || routes.contains(topic)
        }
    }

    /// `target_from_source` with rl's "same frame → identity" rule and base_link aliasing.
    /// A transform already looked up (`Some(None)`: known to be missing).
    fn cached(&self, target: &str, source: &str) -> Option<Option<Isometry3<f64>>> {
        self.frame_cache
            .iter()
            .find(|(t, s, _)| t == target && s == source)
            .map(|(_, _, r)| *r)
    }

    /// `base_link ← source`, with the configured base frame (no copy of its name on a hit).
    fn lookup_base_from(&mut self, source: &str) -> Option<Isometry3<f64>> {
        if let Some(r) = self.cached(&self.config.base_link_frame, source) {
            return r;
        }
        let base = self.config.base_link_frame.clone();
        self.lookup(&base, source)
    }

    /// `target ← base_link`, as [`Self::lookup_base_from`].
    fn lookup_from_base(&mut self, target: &str) -> Option<Isometry3<f64>> {
        if let Some(r) = self.cached(target, &self.config.base_link_frame) {
            return r;
        }
        let base = self.config.base_link_frame.clone();
        self.lookup(target, &base)
    }

    fn lookup(&mut self, target: &str, source: &str) -> Option<Isometry3<f64>> {
        if let Some(r) = self.cached(target, source) {
            return r;
        }
        let r = self.lookup_uncached(target, source);
        self.frame_cache
            .push((target.to_string(), source.to_string(), r));
        r
    }

    fn lookup_uncached(&mut self, target: &str, source: &str) -> Option<Isometry3<f64>> {
        let source = if source.is_empty() { target } else { source };
        if let Some(t) = self.frames.lookup(target, source) {
            return Some(t);
        }
        // A recording whose robot frame is `base_link` run with a config naming another
        // base frame that no transform mentions (e.g. the thesis' simulation_base_footprint):
        // treat the two as the same frame, and say so.
        let base = self.config.base_link_frame.clone();
        if !self.frames.knows(&base) {
            let alias = |f: &str| {
                if frame_key(f) == "base_link" {
                    base.clone()
                } else {
                    frame_key(f).to_string()
                }
            };
            let (ta, sa) = (alias(target), alias(source));
            let r = if ta == sa {
                Some(Isometry3::identity())
            } else {
                let tt = if ta == base {
                    "base_link".to_string()
                } else {
                    ta.clone()
                };
                let ss = if sa == base {
                    "base_link".to_string()
                } else {
                    sa.clone()
                };
                self.frames.lookup(&tt, &ss)
            };
            if r.is_some() && self.base_alias.is_none() {
                self.base_alias = Some(base.clone());
                self.warn_once(
                    "alias",
                    format!(
                        "base_link_frame '{base}' has no transform; treating the recording's \
                         'base_link' as '{base}'"
                    ),
                );
            }
            return r;
        }
        None
    }

    fn new_message(&mut self, topic: &str) -> u64 {
        let id = self.next_msg_id;
        self.next_msg_id += 1;
        let topic = match self.topic_names.iter().find(|t| ***t == *topic) {
            Some(t) => std::sync::Arc::clone(t),
            None => {
                let t: std::sync::Arc<str> = topic.into();
                self.topic_names.push(std::sync::Arc::clone(&t));
                t
            }
        };
        self.pending.insert(
            id,
            PendingMsg {
                topic,
                parts_left: 0,
                used: false,
                rejected: false,
            },
        );
        id
    }

    fn enqueue(&mut self, msg_id: u64, stamp_ns: i64, mut meas: Measurement) {
        if self.config.two_d_mode {
            apply_two_d_mode(&mut meas);
        }
        if let Some(rules) = &self.config.preset_rules
            && rules.reacquire_after > 0
            && meas.threshold_squared().is_finite()
            && let Some(p) = self.pending.get(&msg_id)
            && self
                .reject_runs
                .iter()
                .any(|(t, n)| *t == p.topic && *n >= rules.reacquire_after)
        {
            // a run of rejections is a true jump: this one is taken
            meas.mahalanobis_threshold = f64::MAX;
            self.reacquired += 1;
        }
        if let Some(p) = self.pending.get_mut(&msg_id) {
            p.parts_left += 1;
        }
        self.seq += 1;
        let q = Queued {
            stamp_ns,
            seq: self.seq,
            msg_id,
            meas,
            command: None,
        };
        let boxed = match self.spare.pop() {
            Some(mut b) => {
                *b = q;
                b
            }
            None => Box::new(q),
        };
        self.queue.push(Reverse(boxed));
    }

    /// Finalises a message with no queued parts (nothing to fuse).
    fn close_if_empty(&mut self, msg_id: u64, reason: &str) {
        let empty = self.pending.get(&msg_id).is_some_and(|p| p.parts_left == 0);
        if empty && let Some(p) = self.pending.remove(&msg_id) {
            self.skip(&p.topic, reason);
        }
    }

    /// One part of a message is done (`reason` counts the message as skipped when it was its
    /// last part and nothing of it was fused or gated).
    fn drop_part(&mut self, msg_id: u64, reason: &str) {
        let Some(p) = self.pending.get_mut(&msg_id) else {
            return;
        };
        p.parts_left = p.parts_left.saturating_sub(1);
        if p.parts_left == 0 {
            let p = self.pending.remove(&msg_id).expect("present");
            if self.config.preset_rules.is_some() && (p.used || p.rejected) {
                self.note_gate(&p.topic, p.rejected && !p.used);
            }
            let c = self.count(&p.topic);
            if p.used {
                c.used += 1;
            } else if p.rejected {
                c.rejected += 1;
            } else {
                c.skipped += 1;
                *c.skip_reasons.entry(reason.to_string()).or_insert(0) += 1;
            }
        }
    }

    /// A gated topic's run of rejections (preset rules), for re-acquisition.
    fn note_gate(&mut self, topic: &std::sync::Arc<str>, rejected: bool) {
        let i = match self.reject_runs.iter().position(|(t, _)| t == topic) {
            Some(i) => i,
            None => {
                self.reject_runs.push((std::sync::Arc::clone(topic), 0));
                self.reject_runs.len() - 1
            }
        };
        let run = &mut self.reject_runs[i].1;
        *run = if rejected { *run + 1 } else { 0 };
    }

    /// Messages fused ungated after a run of rejections (preset rules).
    pub fn reacquired(&self) -> u64 {
        self.reacquired
    }

    /// The fields preset rules left out: (sensor.field, why).
    pub fn disabled(&self) -> &[(String, String)] {
        &self.disabled
    }

    /// The heading turn (rad) taken back at the end of the initial rest ([`preset_rules`]).
    pub fn rest_turn_undone(&self) -> f64 {
        self.rest_turn_undone
    }

    /// The initial rest whose mean rate preset rules remove: (start s, end s, samples) and
    /// the bias (rad/s, IMU frame).
    pub fn rest_bias(&self) -> Option<((f64, f64, u64), Vector3<f64>)> {
        self.rest.rest.map(|r| (r, self.rest.bias()))
    }

    fn part_done(&mut self, msg_id: u64, outcome: Option<Correction>) {
        if let Some(p) = self.pending.get_mut(&msg_id) {
            match outcome {
                Some(Correction::Accepted) => p.used = true,
                Some(Correction::Rejected { .. }) => p.rejected = true,
                _ => {}
            }
        }
        let reason = if outcome.is_none() {
            "never processed (stamped after the end)"
        } else {
            "nothing to fuse"
        };
        self.drop_part(msg_id, reason);
    }

    /// Stamp rule per sub-topic: older than the previous one → dropped.
    fn check_stamp(&mut self, si: usize, part: PartKind, stamp: i64) -> bool {
        let last = &mut self.sensor_state[si].last_stamp[part as usize];
        if let Some(l) = *last
            && stamp < l
        {
            return false;
        }
        *last = Some(stamp);
        true
    }
}

/// `topic` is `name` (or `name` in some namespace).
fn is_topic(topic: &str, name: &str) -> bool {
    let (want, got) = (frame_key(name), frame_key(topic));
    got == want || got.strip_suffix(want).is_some_and(|ns| ns.ends_with('/'))
}

fn unit_or_identity(q: &nalgebra::Quaternion<f64>) -> UnitQuaternion<f64> {
    let n = q.norm();
    if n < 1e-12 {
        return UnitQuaternion::identity();
    }
    UnitQuaternion::new_unchecked(q / n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::preset;
    use crate::config::{SensorConfig, SensorKind};
    use crate::ekf::Ekf;
    use crate::ukf::Ukf;
    use approx::assert_relative_eq;
    use nalgebra::Matrix3;
    use reckon_core::msg::{Header, Imu, Odometry};

    fn odom(t_s: f64, vx: f64, vyaw: f64, var: f64) -> Record {
        let mut o = Odometry {
            header: Header {
                stamp_ns: (t_s * 1e9).round() as i64,
                frame_id: "odom".into(),
            },
            child_frame_id: "base_link".into(),
            ..Default::default()
        };
        o.twist.twist.linear.x = vx;
        o.twist.twist.angular.z = vyaw;
        o.twist.covariance = Matrix6::identity() * var;
        o.pose.covariance = Matrix6::identity() * var;
        Record {
            topic: "/odometry/wheel".into(),
            log_time_ns: (t_s * 1e9).round() as i64,
            msg: Message::Odometry(Box::new(o)),
        }
    }

    /// An rl EKF file (30 Hz, 2-D) with `extra` parameter lines and one odometry sensor per
    /// topic, each fusing vx and vyaw.
    fn vx_odom_config(extra: &str, topics: &[&str]) -> FilterConfig {
        let mut yaml = format!(
            "ekf_filter_node:\n  ros__parameters:\n    frequency: 30.0\n    two_d_mode: true\n{extra}"
        );
        for (i, t) in topics.iter().enumerate() {
            yaml += &format!(
                "    odom{i}: {t}\n    odom{i}_config: [false, false, false, false, false, false, \
                 true, false, false, false, false, true, false, false, false]\n"
            );
        }
        FilterConfig::from_rl_yaml(&yaml).unwrap().config
    }

    fn run(node: &mut Node, recs: &[Record]) {
        for r in recs {
            node.process(r);
        }
        node.finish();
    }

    #[test]
    fn first_measurement_copies_the_state() {
        // rl test: the first measurement initialises by copying the measured entries exactly
        let mut cfg = preset("wheel").unwrap();
        cfg.two_d_mode = false;
        cfg.initial_state[X] = 5.0;
        let mut node = Node::new(cfg, FilterKind::Ekf, &[]).unwrap();
        node.process(&odom(1.0, 0.7, 0.1, 0.01));
        let out = node.process(&odom(1.5, 0.7, 0.1, 0.01)); // runs the cycles in between
        let e = out.first().expect("published");
        assert_eq!(e.stamp_ns, 1_000_000_000);
        assert_eq!(e.state[VX], 0.7);
        assert_eq!(e.state[VYAW], 0.1);
        assert_eq!(e.state[VY], 0.0);
        assert_eq!(e.state[X], 5.0); // unmeasured: initial_state kept
        assert_eq!(e.covariance[(VX, VX)], 0.01); // copied, not clamped
        assert_eq!(e.covariance[(X, X)], 1e-9);
    }

    fn full_state_snap(mut f: Box<dyn Filter>) {
        // rl test: P = 0.5·I, a full-state measurement 2z with R = 1e-9·I two seconds later
        // moves every entry within 0.001 of 2z
        let mut z = StateVector::zeros();
        for i in 0..STATE_SIZE {
            z[i] = 0.1 * (i as f64 + 1.0);
        }
        f.reset_to(z, StateCovariance::identity() * 0.5);
        f.predict(2.0, None);
        let mut m = Measurement::new();
        m.z = 2.0 * z;
        m.r = StateCovariance::identity() * 1e-9;
        m.mask = [true; STATE_SIZE];
        assert_eq!(f.correct(&m), Correction::Accepted);
        for i in 0..STATE_SIZE {
            assert!(
                (f.state()[i] - 2.0 * z[i]).abs() < 1e-3,
                "element {i}: {} vs {}",
                f.state()[i],
                2.0 * z[i]
            );
        }
    }

    #[test]
    fn tight_full_state_measurement_snaps_ekf_and_ukf() {
        let cfg = FilterConfig::default();
        let noise = ProcessNoise::new(cfg.process_noise_covariance, false);
        full_state_snap(Box::new(Ekf::new(
            StateVector::zeros(),
            StateCovariance::identity(),
            noise.clone(),
        )));
        full_state_snap(Box::new(Ukf::new(
            StateVector::zeros(),
            StateCovariance::identity(),
            noise,
            UkfParams::default(),
        )));
    }

    fn imu(t_s: f64, orientation_cov0: f64) -> Record {
        imu_yaw(t_s, orientation_cov0, 0.5)
    }

    fn imu_yaw(t_s: f64, orientation_cov0: f64, yaw: f64) -> Record {
        let mut m = Imu {
            header: Header {
                stamp_ns: (t_s * 1e9) as i64,
                frame_id: "imu_link".into(),
            },
            ..Default::default()
        };
        m.orientation = *reckon_core::rotation::quat_from_rpy(0.0, 0.0, yaw).quaternion();
        m.orientation_covariance = Matrix3::identity() * 1e-3;
        m.orientation_covariance[(0, 0)] = orientation_cov0;
        m.angular_velocity = Vector3::new(0.0, 0.0, 0.2);
        m.angular_velocity_covariance = Matrix3::identity() * 1e-4;
        m.linear_acceleration = Vector3::new(0.0, 0.0, 9.80665);
        m.linear_acceleration_covariance = Matrix3::identity() * 1e-2;
        Record {
            topic: "/imu".into(),
            log_time_ns: (t_s * 1e9) as i64,
            msg: Message::Imu(m),
        }
    }

    /// A car that stands 5 s and then drives straight at 1 m/s for 20 s; its gyro reads a
    /// constant bias b = 0.01 rad/s, its 1 Hz odometry a yaw rate of 0 with variance 1000
    /// (not measured). With the preset's rules the rest's mean (exactly b: 51 rates at
    /// 0 … 5 s) is removed, so only the first rate (fused before any speed reading) turns the
    /// car: yaw ≈ b·0.1 s, y ≈ yaw·20 m. The same configuration with rl's semantics fuses b
    /// for 25 s: yaw ≈ 0.25 rad, y ≈ b·20²/2 + 5·b·20 = 3 m.
    #[test]
    fn issue30_preset_removes_the_rest_bias_and_leaves_out_an_unmeasured_yaw_rate() {
        let b = 0.01;
        let mut recs = Vec::new();
        for k in 0..=250 {
            let t = k as f64 * 0.1;
            let mut r = imu(t, -1.0);
            if let Message::Imu(m) = &mut r.msg {
                m.angular_velocity = Vector3::new(0.0, 0.0, b);
            }
            recs.push(r);
            if k % 10 == 0 {
                let mut o = odom(t, if t <= 5.0 { 0.0 } else { 1.0 }, 0.0, 0.01);
                if let Message::Odometry(m) = &mut o.msg {
                    m.twist.covariance[(5, 5)] = 1000.0;
                }
                recs.push(o);
            }
        }
        let mount =
            crate::frames::transform_from_xyz_rpy("base_link", "imu_link", [0.0; 3], [0.0; 3]);
        let final_of = |rules: bool| {
            let mut cfg = preset("wheel+gyro").unwrap();
            if !rules {
                cfg.preset_rules = None;
            }
            let mut node = Node::new(cfg, FilterKind::Ekf, std::slice::from_ref(&mount)).unwrap();
            run(&mut node, &recs);
            let e = node.latest().expect("estimates").clone();
            (e.state[YAW], e.state[Y], node)
        };
        let (yaw, y, node) = final_of(true);
        assert!(yaw.abs() < 2e-3 && y.abs() < 0.05, "yaw {yaw}, y {y}");
        let ((start, end, n), bias) = node.rest_bias().expect("a rest");
        assert_eq!((start, n), (0.0, 51));
        assert!((end - 5.0).abs() < 1e-9, "{end}");
        assert!((bias.z - b).abs() < 1e-12, "{bias}");
        assert_eq!(node.disabled().len(), 1, "{:?}", node.disabled());
        assert_eq!(node.disabled()[0].0, "odom0.vyaw");
        let (yaw, y, node) = final_of(false);
        assert!(yaw > 0.2 && y > 2.0, "yaw {yaw}, y {y}");
        assert!(node.disabled().is_empty() && node.rest_bias().is_none());
    }

    /// A gyro reading its bias b = 0.01 rad/s at 100 Hz from 0.005 s, a 1 Hz speed reading 0
    /// at 1 … 10 s and 1 m/s from 11 s. The rates before the first zero reading (0.005 …
    /// 0.995 s) are fused with nothing removed (no rest measured yet): the heading turns by
    /// b·1 s = 0.01 rad while the car stands; from 1 s the mean so far is exactly b. The rest's
    /// bias is the mean of its rates, so the rates less it turn nothing: at the first motion
    /// the preset takes the turn back, and the car drives along x (0.01 rad over the 10 m
    /// driven would put it 0.1 m off the axis).
    #[test]
    fn issue30_preset_takes_back_the_turn_the_rest_s_running_bias_made() {
        let b = 0.01;
        let mut recs = Vec::new();
        for k in 0..2000 {
            let t = k as f64 * 0.01 + 0.005;
            let mut r = imu(t, -1.0);
            if let Message::Imu(m) = &mut r.msg {
                m.angular_velocity = Vector3::new(0.0, 0.0, b);
            }
            recs.push(r);
        }
        for k in 1..=20 {
            let t = k as f64;
            let mut o = odom(t, if t <= 10.0 { 0.0 } else { 1.0 }, 0.0, 0.01);
            if let Message::Odometry(m) = &mut o.msg {
                m.twist.covariance[(5, 5)] = 1000.0;
            }
            recs.push(o);
        }
        recs.sort_by_key(|r| r.log_time_ns);
        let mount =
            crate::frames::transform_from_xyz_rpy("base_link", "imu_link", [0.0; 3], [0.0; 3]);
        for kind in [FilterKind::Ekf, FilterKind::Ukf] {
            let cfg = preset("wheel+gyro").unwrap();
            let mut node = Node::new(cfg, kind, std::slice::from_ref(&mount)).unwrap();
            run(&mut node, &recs);
            let e = node.latest().expect("estimates").clone();
            let (yaw, y) = (e.state[YAW], e.state[Y]);
            assert!(
                yaw.abs() < 1e-3 && y.abs() < 0.01,
                "{kind:?}: yaw {yaw} rad, y {y} m (the rest's turn: 0.01 rad)"
            );
            assert!(
                (node.rest_turn_undone - b).abs() < 1e-3,
                "{}",
                node.rest_turn_undone
            );
        }
    }

    /// A car at 2 m/s brakes at 1 m/s² to a stop (1 Hz odometry reads 2, 2, 1, 0, 0 …) with a
    /// 10 Hz gyro reading 0. rl's model fits the braking deceleration to the speed readings
    /// and, predicting on with it, carries it past the reading of 0: the speed rings through
    /// zero (−1 m/s a second after the reading, less what the updates take back). With the
    /// preset's stop rule the zero reading also fuses ax = 0 (σ 0.01 m/s²), so a second
    /// later the speed is within 0.01 m/s² × 1 s (and the update's residual) of 0. The UKF
    /// preset is constant velocity: its speed moves towards each reading by a gain in [0, 1]
    /// and never crosses it.
    #[test]
    fn issue30_preset_speed_does_not_ring_through_zero_at_a_stop() {
        let speed = |t: f64| match t {
            t if t < 8.0 => 2.0,
            t if t < 10.0 => 2.0 - (t - 8.0),
            _ => 0.0,
        };
        let mut recs = Vec::new();
        for k in 0..=200 {
            let t = k as f64 * 0.1;
            let mut r = imu(t, -1.0);
            if let Message::Imu(m) = &mut r.msg {
                m.angular_velocity = Vector3::zeros();
            }
            recs.push(r);
            if k % 10 == 0 {
                recs.push(odom(t, speed(t), 0.0, 0.01));
            }
        }
        let mount =
            crate::frames::transform_from_xyz_rpy("base_link", "imu_link", [0.0; 3], [0.0; 3]);
        let lowest_speed_after_stop = |cfg: FilterConfig, kind: FilterKind| {
            let mut node = Node::new(cfg, kind, std::slice::from_ref(&mount)).unwrap();
            let mut lowest = f64::INFINITY;
            for r in &recs {
                node.process(r);
                if let Some(e) = node.current().filter(|e| e.stamp_ns >= 10_000_000_000) {
                    lowest = lowest.min(e.state[VX]);
                }
            }
            lowest
        };
        let preset = preset("wheel+gyro").unwrap();
        let ekf = lowest_speed_after_stop(preset.clone(), FilterKind::Ekf);
        assert!(ekf > -0.02, "EKF with the stop rule: {ekf} m/s");
        let ukf = lowest_speed_after_stop(preset.clone(), FilterKind::Ukf);
        assert!(ukf > -1e-6, "constant-velocity UKF: {ukf} m/s");
        let mut rl = preset;
        if let Some(r) = rl.preset_rules.as_mut() {
            r.stop_acceleration_variance = 0.0;
        }
        let ringing = lowest_speed_after_stop(rl, FilterKind::Ekf);
        assert!(ringing < -0.2, "rl's model: {ringing} m/s");
    }

    /// The IMU-only preset has no speed to tell a rest by: no rates are held, none removed.
    #[test]
    fn issue30_without_a_speed_no_rest_is_measured() {
        let mount =
            crate::frames::transform_from_xyz_rpy("base_link", "imu_link", [0.0; 3], [0.0; 3]);
        let mut node = Node::new(
            preset("imu").unwrap(),
            FilterKind::Ekf,
            std::slice::from_ref(&mount),
        )
        .unwrap();
        for k in 0..50 {
            node.process(&imu(k as f64 * 0.1, 1e-3));
        }
        assert_eq!(node.rest.waiting(), 0);
        assert!(node.rest_bias().is_none());
        assert_eq!(node.gyro_bias, Vector3::zeros());
    }

    /// rl parameter files never get the preset's rules.
    #[test]
    fn issue30_rl_files_keep_rl_semantics() {
        let c = vx_odom_config("", &["/odometry/wheel"]);
        assert_eq!(c.preset_rules, None);
        assert!(preset("wheel").unwrap().preset_rules.is_some());
    }

    #[test]
    fn covariance_minus_one_means_ignore() {
        let mut cfg = FilterConfig::default();
        let mut s = SensorConfig::new(
            SensorKind::Imu,
            0,
            "/imu",
            crate::state::mask_from_names(["yaw"]).unwrap(),
        );
        s.remove_gravitational_acceleration = true;
        cfg.sensors.push(s);
        let tf = crate::frames::transform_from_xyz_rpy("base_link", "imu_link", [0.0; 3], [0.0; 3]);
        let mut node = Node::new(cfg.clone(), FilterKind::Ekf, std::slice::from_ref(&tf)).unwrap();
        run(&mut node, &[imu(0.0, -1.0), imu(0.1, -1.0)]);
        assert!(node.latest().is_none(), "nothing may be fused");
        assert_eq!(node.inputs()["/imu"].skipped, 2);
        // the same messages with a real orientation covariance are fused
        let mut node = Node::new(cfg, FilterKind::Ekf, &[tf]).unwrap();
        run(&mut node, &[imu(0.0, 1e-3), imu(0.1, 1e-3)]);
        assert_relative_eq!(node.latest().unwrap().state[YAW], 0.5, epsilon = 1e-9);
        assert_eq!(node.inputs()["/imu"].used, 2);
    }

    #[test]
    fn tf_static_records_supply_the_imu_mount() {
        // an IMU yawed +90° on the base: its gyro z is the base's yaw rate, and its x
        // acceleration is the base's y acceleration
        let cfg = preset("imu").unwrap();
        let mut node = Node::new(cfg, FilterKind::Ekf, &[]).unwrap();
        let tf = crate::frames::transform_from_xyz_rpy(
            "base_link",
            "imu_link",
            [0.0; 3],
            [0.0, 0.0, std::f64::consts::FRAC_PI_2],
        );
        let mut recs = vec![Record {
            topic: "/tf_static".into(),
            log_time_ns: 0,
            msg: Message::Tf(vec![tf]),
        }];
        // 3 s at 100 Hz: long enough for the acceleration states to leave P₀ = 1e-9
        for k in 0..300 {
            let mut r = imu_yaw(0.01 * k as f64, 1e-3, 0.0);
            if let Message::Imu(m) = &mut r.msg {
                // level attitude of the sensor itself is yawed by the mount
                m.orientation = *reckon_core::rotation::quat_from_rpy(0.0, 0.0, 1.0).quaternion();
                m.linear_acceleration = Vector3::new(0.3, 0.0, 9.80665);
            }
            recs.push(r);
        }
        run(&mut node, &recs);
        assert_eq!(node.inputs()["/imu"].used, 300);
        let e = node.latest().unwrap();
        assert_relative_eq!(e.state[VYAW], 0.2, epsilon = 1e-3);
        assert_relative_eq!(e.state[AY], 0.3, epsilon = 0.02);
        assert_relative_eq!(e.state[AX], 0.0, epsilon = 0.02);
    }

    #[test]
    fn constant_velocity_closed_form_through_the_node() {
        // 1 m/s for 10 s, odometry at 10 Hz: x(10) = 10 (the model is exact for constant v)
        let cfg = preset("wheel").unwrap();
        let mut node = Node::new(cfg, FilterKind::Ekf, &[]).unwrap();
        let recs: Vec<Record> = (0..=100)
            .map(|k| odom(k as f64 * 0.1, 1.0, 0.0, 1e-4))
            .collect();
        run(&mut node, &recs);
        let e = node.latest().unwrap();
        assert_eq!(e.stamp_ns, 10_000_000_000);
        assert_relative_eq!(e.state[X], 10.0, epsilon = 1e-6);
        assert_relative_eq!(e.state[Y], 0.0, epsilon = 1e-9);
        assert_eq!(node.inputs()["/odometry/wheel"].used, 101);
    }

    /// The same pose and twist, once as the two parts of odometry messages, once as separate
    /// pose and twist messages with the same stamps (pose first, as the odometry's parts are
    /// queued): the filter sees the same measurements in the same order, so the same bits.
    #[test]
    fn pose_and_twist_messages_fuse_as_the_parts_of_odometry() {
        let head =
            "ekf_filter_node:\n  ros__parameters:\n    frequency: 30.0\n    two_d_mode: true\n";
        let pose_cfg = "[true, true, false, false, false, true, false, false, false, false, false, false, false, false, false]";
        let twist_cfg = "[false, false, false, false, false, false, true, false, false, false, false, true, false, false, false]";
        let both_cfg = "[true, true, false, false, false, true, true, false, false, false, false, true, false, false, false]";
        let odom_yaml = format!("{head}    odom0: /odometry/wheel\n    odom0_config: {both_cfg}\n");
        let split_yaml = format!(
            "{head}    pose0: /pose\n    pose0_config: {pose_cfg}\n    twist0: /twist\n    twist0_config: {twist_cfg}\n"
        );
        let cfg = |y: &str| FilterConfig::from_rl_yaml(y).unwrap().config;
        let mut whole = Node::new(cfg(&odom_yaml), FilterKind::Ekf, &[]).unwrap();
        let mut split = Node::new(cfg(&split_yaml), FilterKind::Ekf, &[]).unwrap();
        for k in 0..=50 {
            let t = k as f64 * 0.1;
            let mut rec = odom(t, 1.0, 0.1, 1e-3);
            let Message::Odometry(o) = &mut rec.msg else {
                unreachable!()
            };
            o.pose.pose.position.x = t + 0.01 * (k % 3) as f64;
            o.pose.pose.position.y = 0.02 * (k % 2) as f64;
            o.pose.pose.orientation =
                UnitQuaternion::from_euler_angles(0.0, 0.0, 0.1 * t).into_inner();
            let pose = reckon_core::msg::PoseWithCovarianceStamped {
                header: o.header.clone(),
                pose: o.pose.clone(),
            };
            let twist = reckon_core::msg::TwistWithCovarianceStamped {
                header: Header {
                    stamp_ns: o.header.stamp_ns,
                    frame_id: o.child_frame_id.clone(),
                },
                twist: o.twist.clone(),
            };
            whole.process(&rec);
            for (topic, msg) in [
                ("/pose", Message::PoseWithCovarianceStamped(pose)),
                ("/twist", Message::TwistWithCovarianceStamped(twist)),
            ] {
                split.process(&Record {
                    topic: topic.into(),
                    log_time_ns: rec.log_time_ns,
                    msg,
                });
            }
        }
        whole.finish();
        split.finish();
        let (a, b) = (whole.latest().unwrap(), split.latest().unwrap());
        assert_eq!(a.stamp_ns, 5_000_000_000);
        // the pose measurements hold x near t (5 m at the end), yaw near 0.1·t
        assert_relative_eq!(a.state[X], 5.0, epsilon = 0.05);
        assert_relative_eq!(a.state[YAW], 0.5, epsilon = 0.02);
        assert_eq!(a.state, b.state);
        assert_eq!(a.covariance, b.covariance);
        assert_eq!(split.inputs()["/pose"].used, 51);
        assert_eq!(split.inputs()["/twist"].used, 51);
    }

    #[test]
    fn constant_turn_closes_the_circle() {
        // v = 1 m/s, r = 0.5 rad/s: radius 2 m; a quarter period (π s) ends near (2, 2)
        let cfg = preset("wheel").unwrap();
        let mut node = Node::new(cfg, FilterKind::Ekf, &[]).unwrap();
        let n = 3000;
        let dt = std::f64::consts::PI / n as f64;
        let recs: Vec<Record> = (0..=n)
            .map(|k| odom(k as f64 * dt, 1.0, 0.5, 1e-6))
            .collect();
        run(&mut node, &recs);
        let e = node.latest().unwrap();
        assert!(
            (e.state[X] - 2.0).abs() < 5e-3 && (e.state[Y] - 2.0).abs() < 5e-3,
            "{}",
            e.state
        );
        assert_relative_eq!(e.state[YAW], std::f64::consts::FRAC_PI_2, epsilon = 1e-3);
    }

    #[test]
    fn bad_samples_are_skipped_and_counted_never_fused() {
        let cfg = preset("wheel").unwrap();
        let mut node = Node::new(cfg, FilterKind::Ekf, &[]).unwrap();
        let mut recs = vec![odom(0.0, 1.0, 0.0, 1e-3), odom(0.1, 1.0, 0.0, 1e-3)];
        recs.push(odom(0.2, f64::NAN, 0.0, 1e-3)); // NaN value
        recs.push(odom(0.3, f64::INFINITY, 0.0, 1e-3)); // inf value
        recs.push(odom(0.4, 1.0, 0.0, 0.0)); // zero variances: used, as rl uses them
        recs.push(odom(0.5, 1.0, 0.0, -1e-3)); // negative variances: |σ²|, used
        let mut non_psd = odom(0.6, 50.0, 0.0, 1e-3);
        if let Message::Odometry(o) = &mut non_psd.msg {
            o.twist.covariance[(0, 5)] = 1.0; // |ρ| ≫ 1 between vx and vyaw
            o.twist.covariance[(5, 0)] = 1.0;
        }
        recs.push(non_psd);
        let mut nan_cov = odom(0.7, 50.0, 0.0, 1e-3);
        if let Message::Odometry(o) = &mut nan_cov.msg {
            o.twist.covariance[(1, 1)] = f64::NAN;
        }
        recs.push(nan_cov);
        recs.push(odom(0.8, 1.0, 0.0, 1e-3));
        let mut back = odom(0.75, 50.0, 0.0, 1e-3); // stamp older than the previous one
        back.log_time_ns = 850_000_000;
        recs.push(back);
        recs.push(odom(0.9, 1.0, 0.0, 1e-3));
        run(&mut node, &recs);
        let c = &node.inputs()["/odometry/wheel"];
        assert_eq!((c.used, c.rejected, c.skipped), (6, 0, 5), "{c:?}");
        assert_eq!(c.skip_reasons["stamp older than the previous message"], 1);
        assert!(!c.skip_reasons.keys().any(|k| k.contains("zero variance")));
        let e = node.latest().unwrap();
        assert!(e.state.iter().all(|v| v.is_finite()));
        assert!(
            (e.state[VX] - 1.0).abs() < 1e-3,
            "a bad 50 m/s sample leaked: {}",
            e.state[VX]
        );
    }

    #[test]
    fn sensor_timeout_predicts_and_output_waits_for_time_to_advance() {
        // odometry stops after 1 s; the node keeps predicting every sensor_timeout on the
        // recording clock (other topics keep it running) and stamps outputs with filter time
        let cfg = preset("wheel").unwrap();
        let mut node = Node::new(cfg, FilterKind::Ekf, &[]).unwrap();
        let mut out = Vec::new();
        for k in 0..=10 {
            out.extend(node.process(&odom(k as f64 * 0.1, 1.0, 0.0, 1e-4)));
        }
        let other = |t: f64| Record {
            topic: "/other".into(),
            log_time_ns: (t * 1e9) as i64,
            msg: Message::Twist(Default::default()),
        };
        for k in 1..=30 {
            out.extend(node.process(&other(1.0 + k as f64 * 0.1)));
        }
        let last = out.last().unwrap();
        // filter time followed the clock up to the last cycle before t = 4 s
        assert!(last.stamp_ns > 3_900_000_000, "{}", last.stamp_ns);
        assert_relative_eq!(last.state[X], last.stamp_ns as f64 * 1e-9, epsilon = 1e-3);
        // strictly increasing stamps: no duplicate publication
        assert!(out.windows(2).all(|w| w[1].stamp_ns > w[0].stamp_ns));
    }

    #[test]
    fn thesis_config_runs_on_reckon_topics_with_base_link_alias() {
        let Some(dir) = std::env::var("RECKON_TEST_DATA")
            .map(std::path::PathBuf::from)
            .ok()
            .or_else(|| {
                let p =
                    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
                p.exists().then_some(p)
            })
        else {
            eprintln!("skipped: data not found");
            return;
        };
        let text = std::fs::read_to_string(dir.join("thesis/ekf.yaml")).unwrap();
        let mut cfg = FilterConfig::from_rl_yaml(&text).unwrap().config;
        cfg.initial_state = StateVector::zeros();
        let tf = crate::frames::transform_from_xyz_rpy("base_link", "imu_link", [0.0; 3], [0.0; 3]);
        let mut node = Node::new(cfg, FilterKind::Ekf, &[tf]).unwrap();
        let mut recs = Vec::new();
        for k in 0..=50 {
            recs.push(odom(k as f64 * 0.1, 1.0, 0.0, 1e-3));
            // heading 0: the relative odometry yaw (always 0) and the IMU yaw agree
            recs.push(imu_yaw(k as f64 * 0.1 + 0.05, 1e-3, 0.0));
        }
        // sort by log time
        recs.sort_by_key(|r| r.log_time_ns);
        run(&mut node, &recs);
        assert!(
            node.warnings()
                .iter()
                .any(|w| w.contains("simulation_base_footprint"))
        );
        let e = node.latest().unwrap();
        assert!(node.inputs()["/odometry/wheel"].used > 40);
        assert!(node.inputs()["/imu"].used > 40);
        // 1 m/s along x for 5 s; with the file's P₀ = 1e-9 the first odometry part (the
        // relative yaw) initialises and vx is learnt from 0 over the first ~0.2 s
        assert_relative_eq!(e.state[YAW], 0.0, epsilon = 1e-6);
        assert!(
            (e.state[X] - 5.0).abs() < 0.25 && e.state[Y].abs() < 1e-6,
            "{}",
            e.state
        );
    }

    /// Two odometry topics fusing vx; one message of the second arrives 90 ms late (after a
    /// newer one of the first was fused; any later and the next message of its own topic
    /// would come first and the stamp rule would drop it). With `smooth_lagged_data` the node goes back
    /// and ends exactly (to the bit) where the in-order replay ends; without it, the late message is fused
    /// at the current state and the end differs.
    #[test]
    fn smooth_lagged_data_equals_the_in_order_replay() {
        let config = |smooth: bool| {
            vx_odom_config(
                &format!(
                    "    sensor_timeout: 100.0\n    smooth_lagged_data: {smooth}\n    \
                     history_length: 2.0\n"
                ),
                &["/odom_a", "/odom_b"],
            )
        };
        let stream = |late: bool| {
            let mut recs = Vec::new();
            for k in 0..=30 {
                let t = k as f64 * 0.1;
                recs.push(odom(t, 1.0 + 0.3 * t.sin(), 0.2, 1e-2));
                let mut b = odom(t + 0.05, 1.2 + 0.3 * t.cos(), 0.1, 4e-2);
                b.topic = "/odom_b".into();
                if late && k == 10 {
                    b.log_time_ns += 90_000_000;
                }
                recs.push(b);
            }
            for r in &mut recs {
                if r.topic != "/odom_b" {
                    r.topic = "/odom_a".into();
                }
            }
            recs.sort_by_key(|r| r.log_time_ns);
            recs
        };
        let end = |smooth: bool, late: bool| {
            let mut node = Node::new(config(smooth), FilterKind::Ekf, &[]).unwrap();
            run(&mut node, &stream(late));
            (
                node.filter().state().clone_owned(),
                node.late_measurements(),
                node.reverts(),
            )
        };
        let (in_order, late0, _) = end(false, false);
        assert_eq!(late0, 0);
        let (smoothed, late1, reverts) = end(true, true);
        assert_eq!((late1, reverts), (0, 1));
        let (plain, late2, _) = end(false, true);
        assert_eq!(late2, 1);
        let d_smooth = (smoothed - in_order).abs().max();
        let d_plain = (plain - in_order).abs().max();
        // to the last bit: the same predicts and corrects from the same saved state (the long
        // sensor_timeout keeps prediction-only steps out; with them a revert would also drop
        // one, and two predicts are not bit-for-bit one of their sum)
        assert_eq!(d_smooth, 0.0, "smoothed differs by {d_smooth}");
        assert!(d_plain > 1e-4, "the late message should matter: {d_plain}");
    }

    /// rl's `set_pose` (docs/robot_localization.md §4.9): the state jumps to the given pose with zero
    /// velocities, P to its covariance (1e-6 elsewhere), a message stamped before it that
    /// arrives later is dropped, and the drive goes on from the new pose along its heading.
    #[test]
    fn set_pose_resets_the_state_and_drops_older_messages() {
        let cfg = vx_odom_config("", &["/odom_a"]);
        let mut node = Node::new(cfg, FilterKind::Ekf, &[]).unwrap();
        let drive = |t: f64| {
            let mut r = odom(t, 1.0, 0.0, 1e-4);
            r.topic = "/odom_a".into();
            r
        };
        for k in 0..=9 {
            node.process(&drive(k as f64 * 0.1));
        }
        let mut sp = reckon_core::msg::PoseWithCovarianceStamped {
            header: Header {
                stamp_ns: 1_000_000_000,
                frame_id: "odom".into(),
            },
            ..Default::default()
        };
        sp.pose.pose.position = Vector3::new(5.0, 2.0, 0.0);
        let q = UnitQuaternion::from_euler_angles(0.0, 0.0, 1.0);
        sp.pose.pose.orientation = *q.quaternion();
        sp.pose.covariance = Matrix6::identity() * 0.01;
        node.process(&Record {
            topic: "/set_pose".into(),
            log_time_ns: 1_000_000_000,
            msg: Message::PoseWithCovarianceStamped(sp),
        });
        let x = *node.filter().state();
        assert_relative_eq!(x[X], 5.0, epsilon = 1e-12);
        assert_relative_eq!(x[Y], 2.0, epsilon = 1e-12);
        assert_relative_eq!(x[YAW], 1.0, epsilon = 1e-12);
        assert_eq!(x[VX], 0.0);
        let p = node.filter().covariance();
        assert_relative_eq!(p[(X, X)], 0.01, epsilon = 1e-15);
        assert_relative_eq!(p[(YAW, YAW)], 0.01, epsilon = 1e-15);
        assert_relative_eq!(p[(VX, VX)], 1e-6, epsilon = 1e-18);
        // stamped before the reset, received after: dropped and counted
        let mut late = drive(0.95);
        late.log_time_ns = 1_020_000_000;
        node.process(&late);
        for k in 11..=20 {
            node.process(&drive(k as f64 * 0.1));
        }
        node.finish();
        let c = &node.inputs()["/odom_a"];
        assert_eq!(
            c.skip_reasons.get("stamped at or before the last set_pose"),
            Some(&1)
        );
        assert_eq!(node.inputs()["/set_pose"].used, 1);
        let x = *node.filter().state();
        let (dx, dy) = (x[X] - 5.0, x[Y] - 2.0);
        let d = dx.hypot(dy);
        // about a metre along the new heading (the speed is learnt from 0 over the first step)
        assert!(d > 0.7 && d < 1.0, "{d}");
        assert!((dy.atan2(dx) - 1.0).abs() < 1e-3, "{}", dy.atan2(dx));
    }

    /// A recording played twice (a looped bag: the stamps start over): without
    /// `reset_on_time_jump` the second pass is dropped as older than the first; with it the
    /// filter starts over at the jump and ends where a fresh node on the second pass ends.
    #[test]
    fn reset_on_time_jump_starts_over_on_a_looped_recording() {
        let config = |reset: bool| {
            vx_odom_config(
                &format!("    sensor_timeout: 100.0\n    reset_on_time_jump: {reset}\n"),
                &["/odom_a"],
            )
        };
        let pass = |offset_s: f64, speed: f64| -> Vec<Record> {
            (0..=20)
                .map(|k| {
                    let t = k as f64 * 0.1;
                    let mut r = odom(t, speed, 0.1 * speed, 1e-3);
                    r.topic = "/odom_a".into();
                    r.log_time_ns += (offset_s * 1e9) as i64;
                    r
                })
                .collect()
        };
        let mut looped = pass(0.0, 1.0);
        looped.extend(pass(2.5, 2.0));
        let end = |reset: bool, recs: &[Record]| {
            let mut node = Node::new(config(reset), FilterKind::Ekf, &[]).unwrap();
            run(&mut node, recs);
            node
        };
        let plain = end(false, &looped);
        assert_eq!(plain.inputs()["/odom_a"].skipped, 20);
        assert_relative_eq!(plain.filter().state()[X], 2.0, epsilon = 0.1);
        let reset = end(true, &looped);
        assert_eq!(reset.resets(), 1);
        let c = &reset.inputs()["/odom_a"];
        assert_eq!(
            c.skip_reasons["stamp older than the previous message (filter reset)"],
            1
        );
        // a fresh node on the second pass without the message that triggered the reset
        let fresh = end(false, &pass(2.5, 2.0)[1..]);
        assert_eq!(reset.filter().state(), fresh.filter().state());
        assert_relative_eq!(reset.filter().state()[VX], 2.0, epsilon = 1e-2);
    }
}
