//! `reckon node`: robot_localization's node on a live ROS 2 graph.
//!
//! The filter is built exactly as `reckon fuse` builds it (same `--config`/`--sensors`,
//! `--filter`, `--tf`, `--remap`) and driven by the same `process` calls, with records made
//! from subscriptions: topic = the configured name, log time = the node clock at arrival
//! (system time, or the latest `/clock` with `--use-sim-time` / `use_sim_time: true`). rl's
//! timer becomes `advance(now)` each time the loop wakes (on data or at the next cycle).
//!
//! Subscriptions: every configured input with a best-effort, keep-last-`queue_size` reader
//! (it matches best-effort and reliable publishers), `set_pose`, the control topic when
//! `use_control`, `/tf_static` (transient local, so a late start still gets the mounts) and
//! `/tf`. Publications: `odometry/filtered` (reliable, depth 10), `/tf` when `publish_tf`
//! (world_frame → base_link, or map → odom when world_frame is the map frame, using the
//! odom → base_link received on `/tf`), stamped `+ transform_time_offset`; `diagnostics`
//! (1 Hz) when `print_diagnostics`; for the ESKF, `eskf/status` (1 Hz, calibration and slip).
//!
//! A payload that does not decode is counted per topic and skipped; a decoded but bad message
//! is counted and skipped by the filter, as in `fuse`. SIGINT (Ctrl-C), SIGTERM or SIGHUP (or
//! `--duration`) ends the loop; the summary (`--json`) has the counts, CPU share and
//! input→output latency.

use super::metrics::{Latency, process_cpu_s};
use super::{Input, clock_reader, drain_clock, join, to_record};
use crate::fuse::estimate_to_odometry;
use crate::setup::{FilterSetup, topic_map};
use anyhow::{Context, anyhow, bail};
use nalgebra::{Isometry3, Translation3};
use reckon_core::msg::{Message, Record, TransformStamped};
use reckon_core::rotation::{normalize_quat, quat_from_rpy};
use reckon_filter::{Estimate, Estimator, FilterConfig};
use reckon_io::cdr::{self, MsgKind};
use reckon_ros2::msgs::{self, DiagnosticStatus, Level};
use reckon_ros2::{Graph, Payload, Qos, Reader, Writer, graph::Waiter};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Run a filter live on ROS 2 topics (robot_localization's ekf_node/ukf_node, or the ESKF).
#[derive(clap::Args)]
pub(crate) struct Args {
    #[command(flatten)]
    pub(crate) setup: FilterSetup,
    /// Follow /clock instead of the system clock (also `use_sim_time: true` in the YAML).
    #[arg(long)]
    pub(crate) use_sim_time: bool,
    /// Node name on the graph.
    #[arg(long, default_value = "ekf_filter_node")]
    pub(crate) name: String,
    /// Node namespace; relative topics (odometry/filtered, diagnostics, set_pose) live in it.
    #[arg(long, default_value = "/")]
    pub(crate) namespace: String,
    /// Stop after this many seconds of wall time (0: run until Ctrl-C; at most a year).
    #[arg(long, default_value_t = 0.0, value_parser = super::arg::seconds)]
    pub(crate) duration: f64,
    /// Print one JSON summary on stdout when stopping.
    #[arg(long)]
    pub(crate) json: bool,
}

/// The filter and the names and frames it publishes under.
struct Built {
    core: Box<dyn Estimator>,
    frames: FilterConfig,
    inputs: Vec<(String, MsgKind, usize)>,
    sim_in_file: bool,
    /// The estimator has a status of its own to publish.
    has_status: bool,
    /// The `--tf` transforms, over the graph's /tf_static.
    tf: crate::setup::TfPrecedence,
}

/// `use_sim_time: true` anywhere in the parameter file (of `node` when given).
fn yaml_use_sim_time(text: &str, node: Option<&str>) -> bool {
    fn find(v: &serde_json::Value) -> bool {
        match v {
            serde_json::Value::Object(m) => m
                .iter()
                .any(|(k, v)| (k == "use_sim_time" && v.as_bool() == Some(true)) || find(v)),
            _ => false,
        }
    }
    let Ok(v) = serde_saphyr::from_str::<serde_json::Value>(text) else {
        return false;
    };
    // ROS 2 form: one `NODE: {ros__parameters: …}` section per node
    let sectioned = v
        .as_object()
        .is_some_and(|m| m.values().any(|s| s.get("ros__parameters").is_some()));
    match node.map(|n| v.get(n.trim_start_matches('/'))) {
        Some(Some(sub)) => find(sub),
        // a node the sectioned file does not configure: not its parameters
        Some(None) if sectioned => false,
        _ => find(&v),
    }
}

fn build(a: &Args) -> anyhow::Result<Built> {
    let tfs = crate::setup::parse_tfs(&a.setup.tf)?;
    // live GNSS goes through the configured topics (no navsat_transform node, no outages)
    let (spec, _warnings) = crate::setup::resolve_filter(&a.setup, None, &tfs)?;
    let frames = spec.node_settings();
    let mut core = spec.build()?;
    core.publish_on_timer(frames.frequency);
    let mut inputs = Vec::new();
    for s in core.subscriptions() {
        let kind = MsgKind::from_type_name(s.ros2_type)
            .ok_or_else(|| anyhow!("internal: no CDR decoder for {}", s.ros2_type))?;
        inputs.push((s.topic, kind, s.queue));
    }
    let sim_in_file = match &a.setup.config {
        Some(path) => {
            let text = reckon_io::text_in::read_text(
                path,
                "configuration",
                reckon_io::text_in::MAX_CONFIG_BYTES,
            )
            .with_context(|| format!("cannot read config {}", path.display()))?;
            yaml_use_sim_time(&text, a.setup.node.as_deref())
        }
        None => false,
    };
    Ok(Built {
        tf: crate::setup::TfPrecedence::on_graph("reckon node", &tfs),
        has_status: core.status().is_some(),
        core,
        frames,
        inputs,
        sim_in_file,
    })
}

/// Each `--remap FROM:=TO` names a graph topic FROM (a ROS 2 topic name) and an input TO of
/// the filter: a remap that feeds no input would be ignored.
fn check_remaps(
    map: &reckon_io::TopicMap,
    inputs: &[(String, MsgKind, usize)],
) -> anyhow::Result<()> {
    for (from, to) in &map.remap {
        let r = format!("{from}:={to}");
        super::check_topic("--remap", &r, from)?;
        if !inputs.iter().any(|(name, _, _)| name == to) {
            bail!(
                "--remap {r}: the filter has no input {to}, so nothing would read {from} (its \
                 inputs: {})",
                inputs
                    .iter()
                    .map(|(n, _, _)| n.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    Ok(())
}

/// The graph topic that feeds the configured input `name` (inverse of `--remap`).
fn graph_topic(map: &reckon_io::TopicMap, name: &str) -> String {
    map.remap
        .iter()
        .find(|(_, to)| to.as_str() == name)
        .map(|(from, _)| from.clone())
        .unwrap_or_else(|| name.to_string())
}

struct Outputs {
    odom: Writer,
    tf: Option<Writer>,
    diagnostics: Option<Writer>,
    eskf_status: Option<Writer>,
    estimates: u64,
    send_failures: u64,
}

impl Outputs {
    /// The publishers: odometry/filtered, and /tf, diagnostics and eskf/status as configured.
    fn advertise(graph: &Graph, frames: &FilterConfig, eskf: bool) -> anyhow::Result<Self> {
        let writer = |topic: &str, ros2_type: &str, qos: Qos| {
            graph.writer(topic, ros2_type, qos).map_err(graph_err)
        };
        // a publisher only when `on`
        let optional = |on: bool, topic: &str, ros2_type: &str, qos: Qos| {
            on.then(|| writer(topic, ros2_type, qos)).transpose()
        };
        let status = msgs::DIAGNOSTIC_ARRAY_TYPE;
        Ok(Outputs {
            odom: writer(
                "odometry/filtered",
                MsgKind::Odometry.ros2_type(),
                Qos::reliable(10),
            )?,
            tf: optional(frames.publish_tf, "/tf", MsgKind::Tf.ros2_type(), Qos::tf())?,
            diagnostics: optional(
                frames.print_diagnostics,
                "diagnostics",
                status,
                Qos::reliable(10),
            )?,
            eskf_status: optional(eskf, "eskf/status", status, Qos::reliable(10))?,
            estimates: 0,
            send_failures: 0,
        })
    }

    /// Publishes one estimate on odometry/filtered and /tf.
    fn estimate(
        &mut self,
        e: &Estimate,
        frames: &FilterConfig,
        latency: &mut Latency,
        odom_from_base: Option<&Isometry3<f64>>,
    ) {
        self.estimates += 1;
        let odom = Message::Odometry(Box::new(estimate_to_odometry(e, frames)));
        send(&self.odom, &odom, &mut self.send_failures);
        if let Some(w) = &self.tf
            && let Some(m) = tf_message(e, frames, odom_from_base)
        {
            send(w, &m, &mut self.send_failures);
        }
        latency.published(e.stamp_ns, Instant::now());
    }

    /// Publishes a DiagnosticArray on `w` (when configured).
    fn diagnostics(w: Option<&Writer>, now: i64, st: DiagnosticStatus, failures: &mut u64) {
        if let Some(w) = w
            && w.write(Payload(msgs::encode_diagnostics(now, "", &[st])))
                .is_err()
        {
            *failures += 1;
        }
    }
}

fn tf_message(
    e: &Estimate,
    cfg: &FilterConfig,
    odom_from_base: Option<&Isometry3<f64>>,
) -> Option<Message> {
    let s = &e.state;
    let world_from_base = Isometry3::from_parts(
        Translation3::new(s[0], s[1], s[2]),
        quat_from_rpy(s[3], s[4], s[5]),
    );
    let offset_ns = reckon_core::time::s_to_ns(cfg.transform_time_offset);
    let header = reckon_core::msg::Header {
        stamp_ns: e.stamp_ns + offset_ns,
        frame_id: cfg.world_frame.clone(),
    };
    let (child, t) = if cfg.world_frame == cfg.map_frame && cfg.map_frame != cfg.odom_frame {
        // map → odom = map → base · (odom → base)⁻¹
        (
            cfg.odom_frame.clone(),
            world_from_base * odom_from_base?.inverse(),
        )
    } else {
        (cfg.base_link_frame_output.clone(), world_from_base)
    };
    Some(Message::Tf(vec![TransformStamped {
        header,
        child_frame_id: child,
        translation: t.translation.vector,
        rotation: *t.rotation.quaternion(),
    }]))
}

fn send(w: &Writer, msg: &Message, failures: &mut u64) {
    if w.write(Payload(cdr::encode(msg))).is_err() {
        *failures += 1;
    }
}

fn status(
    core: &dyn Estimator,
    malformed: &BTreeMap<String, u64>,
    estimates: u64,
    name: &str,
) -> DiagnosticStatus {
    let mut values = vec![("estimates".to_string(), estimates.to_string())];
    for (t, c) in core.inputs() {
        values.push((
            t.clone(),
            format!(
                "used {}, rejected {}, skipped {}",
                c.used, c.rejected, c.skipped
            ),
        ));
    }
    for (t, n) in malformed {
        values.push((format!("{t} malformed"), n.to_string()));
    }
    let (level, message) = if estimates == 0 {
        (Level::Warn, "no estimate published yet".to_string())
    } else {
        (Level::Ok, "filter running".to_string())
    };
    DiagnosticStatus {
        level,
        name: format!("{name}: filter"),
        message,
        hardware_id: "none".into(),
        values,
    }
}

/// The estimator's own status (the ESKF's calibration and slip), when it has one.
fn own_status(core: &dyn Estimator, name: &str) -> Option<DiagnosticStatus> {
    let st = core.status()?;
    Some(DiagnosticStatus {
        level: if st.warn { Level::Warn } else { Level::Ok },
        name: format!("{name}: {}", st.name),
        message: st.message,
        hardware_id: "none".into(),
        values: st.values,
    })
}

pub(crate) fn run(a: Args) -> anyhow::Result<()> {
    let Built {
        mut core,
        frames,
        inputs: wanted,
        sim_in_file,
        has_status,
        tf,
    } = build(&a)?;
    let sim = a.use_sim_time || sim_in_file;
    let map = topic_map(&a.setup.remap)?;
    check_remaps(&map, &wanted)?;
    let stop = super::stop_flag();
    let graph: Graph = join(&a.namespace, &a.name)?;

    let mut inputs = subscribe(&graph, &map, &wanted)?;
    let (mut clock, mut clock_in) = clock_reader(&graph, sim)?;

    let mut out = Outputs::advertise(&graph, &frames, has_status)?;
    let mut waiter = waiter_for(&mut inputs, clock_in.as_mut())?;

    let started = Instant::now();
    let cpu0 = process_cpu_s();
    let limit =
        Some(reckon_core::limits::duration("--duration", a.duration)?).filter(|d| !d.is_zero());
    let period = Duration::from_secs_f64(1.0 / frames.frequency.max(1e-3));
    let mut st = LoopState::new(tf);
    eprintln!(
        "reckon node: {} on {} input topics{}; publishing {}odometry/filtered at {} Hz (Ctrl-C stops)",
        a.setup.filter,
        wanted.len(),
        if sim { ", following /clock" } else { "" },
        a.namespace.trim_end_matches('/').to_string() + "/",
        frames.frequency
    );

    while !stop.load(std::sync::atomic::Ordering::SeqCst)
        && limit.is_none_or(|l| started.elapsed() < l)
    {
        waiter.wait(period.min(Duration::from_millis(50)));
        drain_clock(clock_in.as_ref(), &mut clock, &mut st.bad_clock);
        st.take(&inputs);
        let Some(now) = clock.now_ns() else {
            // sim time not started: hold the inputs (bounded) until the first /clock
            if st.pending.len() > 10_000 {
                st.pending.drain(..st.pending.len() - 10_000);
            }
            continue;
        };
        st.feed(&inputs, now, core.as_mut(), &mut out, &frames);
        let mut published = Vec::new();
        core.advance(now, &mut |e| published.push(e));
        st.publish(published, &mut out, &frames);
        st.diagnose(core.as_ref(), &mut out, now, &a.name);
    }
    report(&a, core.as_ref(), &st, &out, started, cpu0)
}

/// A waiter woken by every input's reader (its index the token) and by `/clock`'s.
fn waiter_for(inputs: &mut [Input], clock_in: Option<&mut Reader>) -> anyhow::Result<Waiter> {
    let mut waiter = Waiter::new().map_err(graph_err)?;
    for (i, inp) in inputs.iter_mut().enumerate() {
        waiter.add(&mut inp.reader, i).map_err(graph_err)?;
    }
    if let Some(r) = clock_in {
        waiter.add(r, usize::MAX - 1).map_err(graph_err)?;
    }
    Ok(waiter)
}

/// What the loop keeps between wake-ups: the samples waiting to be fed, odom → base_link from
/// `/tf`, when diagnostics are next due, and the counts and latencies the summary reports.
struct LoopState {
    latency: Latency,
    malformed: BTreeMap<String, u64>,
    bad_clock: u64,
    received: u64,
    odom_from_base: Option<Isometry3<f64>>,
    pending: Vec<(usize, Payload, Instant)>,
    next_diag: Instant,
    last_estimate: Option<Estimate>,
    /// `--tf` over the graph's /tf_static.
    tf: crate::setup::TfPrecedence,
}

impl LoopState {
    /// Nothing received yet; the first diagnostics are due at once.
    fn new(tf: crate::setup::TfPrecedence) -> Self {
        LoopState {
            latency: Latency::default(),
            malformed: BTreeMap::new(),
            bad_clock: 0,
            received: 0,
            odom_from_base: None,
            pending: Vec::new(),
            next_diag: Instant::now(),
            last_estimate: None,
            tf,
        }
    }

    /// Queues every sample the input readers hold, with its arrival time.
    fn take(&mut self, inputs: &[Input]) {
        for (i, inp) in inputs.iter().enumerate() {
            while let Ok(Some(p)) = inp.reader.take() {
                self.received += 1;
                self.pending.push((i, p, Instant::now()));
            }
        }
    }

    /// Feeds the queued samples, logged at `now`, to the filter and publishes its estimates.
    fn feed(
        &mut self,
        inputs: &[Input],
        now: i64,
        core: &mut dyn Estimator,
        out: &mut Outputs,
        frames: &FilterConfig,
    ) {
        let mut pending = std::mem::take(&mut self.pending);
        for (i, p, at) in pending.drain(..) {
            let inp = &inputs[i];
            let rec: Record = match to_record(inp, &p, now) {
                Ok(r) => r,
                Err(_) => {
                    *self.malformed.entry(inp.name.clone()).or_insert(0) += 1;
                    continue;
                }
            };
            let rec = self.tf.screen(&rec).unwrap_or(rec);
            if let Message::Tf(tfs) = &rec.msg
                && inp.name == "/tf"
                && let Some(t) = odom_from_base_in(tfs, frames)
            {
                self.odom_from_base = Some(t);
            }
            if inp.name != "/tf"
                && inp.name != reckon_core::msg::topics::TF_STATIC
                && inp.name != "set_pose"
            {
                self.latency.arrived(rec.stamp_ns(), at);
            }
            let mut estimates = Vec::new();
            core.process(&rec, &mut |e| estimates.push(e));
            self.publish(estimates, out, frames);
        }
        // the emptied queue, kept with its allocation
        self.pending = pending;
    }

    /// Publishes `estimates` in order; the last is the summary's final one.
    fn publish(&mut self, estimates: Vec<Estimate>, out: &mut Outputs, frames: &FilterConfig) {
        for e in estimates {
            out.estimate(&e, frames, &mut self.latency, self.odom_from_base.as_ref());
            self.last_estimate = Some(e);
        }
    }

    /// Once a second: diagnostics (when configured) and the ESKF's status, stamped `now`.
    fn diagnose(&mut self, core: &dyn Estimator, out: &mut Outputs, now: i64, name: &str) {
        if Instant::now() >= self.next_diag {
            self.next_diag += Duration::from_secs(1);
            if out.diagnostics.is_some() {
                let st = status(core, &self.malformed, out.estimates, name);
                Outputs::diagnostics(out.diagnostics.as_ref(), now, st, &mut out.send_failures);
            }
            if let Some(st) = own_status(core, name) {
                Outputs::diagnostics(out.eskf_status.as_ref(), now, st, &mut out.send_failures);
            }
        }
    }
}

/// The filter's warnings, then the summary: one JSON line on stdout with `--json`, else a few
/// lines on stderr.
fn report(
    a: &Args,
    core: &dyn Estimator,
    st: &LoopState,
    out: &Outputs,
    started: Instant,
    cpu0: Option<f64>,
) -> anyhow::Result<()> {
    let (estimates, send_failures) = (out.estimates, out.send_failures);
    let (received, malformed) = (st.received, &st.malformed);

    let wall_s = started.elapsed().as_secs_f64();
    let cpu_s = match (cpu0, process_cpu_s()) {
        (Some(a), Some(b)) => Some(b - a),
        _ => None,
    };
    for w in core.warnings() {
        eprintln!("reckon node: warning: {w}");
    }
    let lat = st.latency.summary();
    let summary = serde_json::json!({
        "filter": a.setup.filter.to_string(),
        "received": received,
        "estimates": estimates,
        "inputs": input_counts(core),
        "malformed": malformed,
        "malformed_clock": st.bad_clock,
        "send_failures": send_failures,
        "wall_s": wall_s,
        "cpu_s": cpu_s,
        "cpu_share": cpu_s.map(|c| c / wall_s.max(1e-9)),
        "latency_ms": lat.map(|(n, p50, p99, max)| serde_json::json!({
            "count": n, "p50": p50, "p99": p99, "max": max})),
        "final": st.last_estimate.as_ref().map(|e| serde_json::json!({
            "t": reckon_core::time::ns_to_s(e.stamp_ns), "x": e.state[0], "y": e.state[1], "yaw": e.state[5]})),
        "warnings": core.warnings(),
    });
    if a.json {
        crate::stdout::println(&serde_json::to_string(&summary)?)?;
    } else {
        eprintln!(
            "reckon node: stopped after {wall_s:.1} s: {received} messages in, {estimates} estimates out"
        );
        if let Some((n, p50, p99, _)) = lat {
            eprintln!("  latency input → output: p50 {p50:.2} ms, p99 {p99:.2} ms ({n} inputs)");
        }
        for (t, n) in malformed {
            eprintln!("  {t}: {n} malformed messages skipped");
        }
    }
    Ok(())
}

/// A graph error as the command's error (its message).
fn graph_err(e: reckon_ros2::GraphError) -> anyhow::Error {
    anyhow!("{e}")
}

/// A reader for each input topic (QoS sensor data at its depth), then /tf_static and /tf.
fn subscribe(
    graph: &Graph,
    map: &reckon_io::TopicMap,
    wanted: &[(String, MsgKind, usize)],
) -> anyhow::Result<Vec<Input>> {
    let mut inputs: Vec<Input> = Vec::new();
    for (name, kind, depth) in wanted {
        let reader = graph
            .reader(
                &graph_topic(map, name),
                kind.ros2_type(),
                Qos::sensor_data(*depth),
            )
            .map_err(graph_err)?;
        inputs.push(Input {
            reader,
            name: name.clone(),
            kind: *kind,
        });
    }
    let tf_static = reckon_core::msg::topics::TF_STATIC;
    inputs.push(Input {
        reader: graph
            .reader(tf_static, MsgKind::Tf.ros2_type(), Qos::tf_static())
            .map_err(graph_err)?,
        name: tf_static.into(),
        kind: MsgKind::Tf,
    });
    inputs.push(Input {
        reader: graph
            .reader("/tf", MsgKind::Tf.ros2_type(), Qos::tf())
            .map_err(graph_err)?,
        name: "/tf".into(),
        kind: MsgKind::Tf,
    });
    Ok(inputs)
}

/// The odom → base_link transform among `tfs`, if one is there (the last one wins).
fn odom_from_base_in(tfs: &[TransformStamped], frames: &FilterConfig) -> Option<Isometry3<f64>> {
    let mut found = None;
    for t in tfs {
        if t.header.frame_id.trim_start_matches('/') == frames.odom_frame
            && t.child_frame_id.trim_start_matches('/') == frames.base_link_frame
            && let Some(q) = normalize_quat(&t.rotation)
        {
            found = Some(Isometry3::from_parts(Translation3::from(t.translation), q));
        }
    }
    found
}

/// Each input topic's used, rejected and skipped counts (with the rl node's skip reasons).
fn input_counts(core: &dyn Estimator) -> serde_json::Map<String, serde_json::Value> {
    core.inputs()
        .into_iter()
        .map(|(t, c)| (t, c.to_json()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn use_sim_time_is_read_from_the_parameter_file() {
        let ros2 =
            "ekf_filter_node:\n  ros__parameters:\n    use_sim_time: true\n    frequency: 30.0\n";
        assert!(yaml_use_sim_time(ros2, None));
        assert!(yaml_use_sim_time(ros2, Some("ekf_filter_node")));
        assert!(!yaml_use_sim_time(ros2, Some("other")));
        assert!(!yaml_use_sim_time(
            "frequency: 30\nuse_sim_time: false\n",
            None
        ));
    }

    #[test]
    fn remap_feeds_the_configured_name_from_the_graph_topic() {
        let map = topic_map(&["/wheel/odom:=/odometry/wheel".to_string()]).unwrap();
        assert_eq!(graph_topic(&map, "/odometry/wheel"), "/wheel/odom");
        assert_eq!(graph_topic(&map, "/imu"), "/imu");
    }

    #[test]
    fn map_to_odom_is_map_to_base_times_base_to_odom() {
        let mut cfg = FilterConfig::default();
        cfg.world_frame = cfg.map_frame.clone();
        let mut state = reckon_filter::StateVector::zeros();
        state[0] = 10.0;
        state[5] = std::f64::consts::FRAC_PI_2;
        let e = Estimate {
            stamp_ns: 5,
            state,
            covariance: reckon_filter::StateCovariance::identity(),
        };
        assert!(
            tf_message(&e, &cfg, None).is_none(),
            "needs odom → base_link"
        );
        // odom → base: base 1 m along odom's x, turned as much as in map, so odom's axes are
        // map's and its origin is the base minus (1, 0): (9, 0), no rotation
        let odom_from_base = Isometry3::from_parts(
            Translation3::new(1.0, 0.0, 0.0),
            quat_from_rpy(0.0, 0.0, std::f64::consts::FRAC_PI_2),
        );
        let Some(Message::Tf(t)) = tf_message(&e, &cfg, Some(&odom_from_base)) else {
            panic!("tf");
        };
        assert_eq!(t[0].child_frame_id, cfg.odom_frame);
        assert!((t[0].translation.x - 9.0).abs() < 1e-12);
        assert!(t[0].translation.y.abs() < 1e-12);
        assert!(t[0].rotation.i.abs() < 1e-12 && (t[0].rotation.w.abs() - 1.0).abs() < 1e-12);
    }
}
