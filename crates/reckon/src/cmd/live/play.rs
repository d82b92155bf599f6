//! `reckon play`: publishes a recording (any format `fuse` reads) onto the graph in log-time
//! order, paced by `--rate`, with `/clock` carrying the recording's time (before each message,
//! and every `1/--clock-hz` s of wall time in between), as `ros2 bag play --clock` does.
//!
//! Writers are created for every topic the recording lists before playing, then the player
//! waits `--wait` seconds so subscribers can match (volatile samples sent before a reader has
//! matched are lost). Data topics are reliable, keep last 100 (they match reliable and
//! best-effort readers), `/tf_static` transient local, `/tf` as tf2 publishes it.

use super::{arg, join, stop_flag};
use crate::setup::topic_map;
use anyhow::{anyhow, bail};
use reckon_core::limits;
use reckon_core::msg::Record;
use reckon_core::time::{ns_to_s, s_to_ns};
use reckon_io::cdr::{self, MsgKind};
use reckon_io::{TopicInfo, TopicMap};
use reckon_ros2::{Graph, Payload, Qos, Writer, msgs};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Publish a recording onto a ROS 2 graph.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// Recording: .mcap, ROS 1 .bag, ROS 2 .db3 or bag folder, CSV folder.
    pub(crate) input: PathBuf,
    /// Playback speed (2 = twice real time; 0.001 to 1000).
    #[arg(long, default_value_t = 1.0, value_parser = arg::speed)]
    pub(crate) rate: f64,
    /// Publish only these topics (recorded names). Default: all.
    #[arg(long, num_args = 1..)]
    pub(crate) topics: Vec<String>,
    /// Rename topics: `--remap /wheel/odom:=/odometry/wheel`. Repeatable.
    #[arg(long = "remap", value_name = "FROM:=TO")]
    pub(crate) remap: Vec<String>,
    /// Start over at the end, until Ctrl-C (stamps repeat, as `ros2 bag play --loop`).
    #[arg(long = "loop")]
    pub(crate) repeat: bool,
    /// Do not publish /clock.
    #[arg(long)]
    pub(crate) no_clock: bool,
    /// /clock rate in wall-clock Hz between messages (at most 10000).
    #[arg(long, default_value_t = 100.0, value_parser = arg::hz)]
    pub(crate) clock_hz: f64,
    /// Seconds to wait after creating the writers, before the first message.
    #[arg(long, default_value_t = 1.0, value_parser = arg::seconds)]
    pub(crate) wait: f64,
    /// Node name on the graph.
    #[arg(long, default_value = "reckon_player")]
    pub(crate) name: String,
}

struct Player {
    graph: Graph,
    writers: BTreeMap<String, (MsgKind, Writer)>,
    clock: Option<Writer>,
    sent: BTreeMap<String, u64>,
    failures: u64,
}

fn qos_for(topic: &str) -> Qos {
    match topic {
        "/tf_static" => Qos::tf_static(),
        "/tf" => Qos::tf(),
        _ => Qos::reliable(100),
    }
}

impl Player {
    /// A player on `graph`, with a /clock writer unless `no_clock`.
    fn new(graph: Graph, no_clock: bool) -> anyhow::Result<Player> {
        let clock = if no_clock {
            None
        } else {
            Some(
                graph
                    .writer("/clock", msgs::CLOCK_TYPE, Qos::clock())
                    .map_err(|e| anyhow!("{e}"))?,
            )
        };
        Ok(Player {
            graph,
            writers: BTreeMap::new(),
            clock,
            sent: BTreeMap::new(),
            failures: 0,
        })
    }

    fn writer(&mut self, topic: &str, kind: MsgKind) -> anyhow::Result<&Writer> {
        let fresh = match self.writers.get(topic) {
            Some((k, _)) if *k == kind => false,
            Some((k, _)) => bail!(
                "topic {topic} carries both {} and {}: one type per topic",
                k.ros2_type(),
                kind.ros2_type()
            ),
            None => true,
        };
        if fresh {
            reckon_ros2::graph::check_topic_name(topic).map_err(|e| {
                anyhow!("{e} (publish it under another name with --remap {topic}:=/NEW, or leave it out with --topics)")
            })?;
            let w = self
                .graph
                .writer(topic, kind.ros2_type(), qos_for(topic))
                .map_err(|e| anyhow!("{e}"))?;
            self.writers.insert(topic.to_string(), (kind, w));
        }
        Ok(&self.writers[topic].1)
    }

    fn clock(&mut self, t_ns: i64) {
        if let Some(w) = &self.clock
            && w.write(Payload(msgs::encode_clock(t_ns))).is_err()
        {
            self.failures += 1;
        }
    }

    fn publish(&mut self, rec: &Record) -> anyhow::Result<()> {
        let kind = MsgKind::of(&rec.msg);
        let payload = Payload(cdr::encode(&rec.msg));
        let failed = self.writer(&rec.topic, kind)?.write(payload).is_err();
        self.failures += u64::from(failed);
        *self.sent.entry(rec.topic.clone()).or_insert(0) += 1;
        Ok(())
    }
}

/// The renames (each new name a ROS 2 topic name) and, with `--topics`, the selection.
fn selection(a: &Args) -> anyhow::Result<TopicMap> {
    let mut map = topic_map(&a.remap)?;
    for (from, to) in &map.remap {
        super::check_topic("--remap", &format!("{from}:={to}"), to)?;
    }
    if !a.topics.is_empty() {
        map.include = Some(a.topics.iter().cloned().collect());
    }
    Ok(map)
}

/// The arguments checked before the recording is opened: it exists, and the times and rates
/// (checked by clap already; again here for an `Args` built in code).
fn check_args(a: &Args) -> anyhow::Result<Timing> {
    if !a.input.exists() {
        bail!("{}: no such file or folder", a.input.display());
    }
    Ok(Timing {
        rate: limits::speed_factor("--rate", a.rate)?,
        clock_period: limits::period("--clock-hz", a.clock_hz)?,
        wait: limits::duration("--wait", a.wait)?,
    })
}

/// The playback's times, checked.
struct Timing {
    rate: f64,
    clock_period: Duration,
    wait: Duration,
}

/// Every `--topics` entry is among the topics the recording lists (`listed`: every topic,
/// under its recorded name; when it lists any).
fn check_topics(a: &Args, listed: &[TopicInfo]) -> anyhow::Result<()> {
    for t in &a.topics {
        if !listed.is_empty() && !listed.iter().any(|l| l.topic == *t) {
            bail!(
                "--topics {t}: {} has no topic {t} (it has: {})",
                a.input.display(),
                listed
                    .iter()
                    .map(|l| l.topic.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    Ok(())
}

/// One pass's pacing: where its time started (recording and wall clock), the last /clock sent.
struct Pace {
    rate: f64,
    clock_period: Duration,
    origin: Option<(i64, Instant)>,
    last_clock: i64,
}

impl Pace {
    /// Pacing for a fresh pass at `rate`, with /clock every `clock_period` while waiting.
    fn new(rate: f64, clock_period: Duration) -> Pace {
        Pace {
            rate,
            clock_period,
            origin: None,
            last_clock: i64::MIN,
        }
    }

    /// Waits until the message logged at `t_ns` is due, then sends /clock at `t_ns` (if it
    /// moves on); false when stopped while waiting.
    fn wait_for(&mut self, t_ns: i64, p: &mut Player, stopped: impl Fn() -> bool) -> bool {
        let (t0, w0) = *self.origin.get_or_insert((t_ns, Instant::now()));
        // (a wait of more than a year, e.g. a stamp far past the others, is cut to a year)
        let wait = (ns_to_s(t_ns.saturating_sub(t0).max(0)) / self.rate).min(limits::MAX_SPAN_S);
        let due = w0 + Duration::from_secs_f64(wait);
        // wait for the message's time, keeping /clock going
        loop {
            if stopped() {
                return false;
            }
            let now = Instant::now();
            if now >= due {
                break;
            }
            std::thread::sleep((due - now).min(self.clock_period));
            let sim = t0 + s_to_ns(w0.elapsed().as_secs_f64() * self.rate);
            let sim = sim.min(t_ns);
            if sim > self.last_clock && Instant::now() < due {
                p.clock(sim);
                self.last_clock = sim;
            }
        }
        if t_ns > self.last_clock {
            p.clock(t_ns);
            self.last_clock = t_ns;
        }
        true
    }
}

pub(crate) fn run(a: Args) -> anyhow::Result<()> {
    let timing = check_args(&a)?;
    let map = selection(&a)?;
    // the selection is checked against every topic, under its recorded name
    check_topics(&a, &reckon_io::open_recording(&a.input)?.topics())?;
    let rec = reckon_io::open_recording(&a.input)?.with_topic_map(map.clone());
    let listed = rec.topics();
    let stop = stop_flag();
    let graph = join("/", &a.name)?;
    let mut p = Player::new(graph, a.no_clock)?;
    for t in &listed {
        if let Some(k) = MsgKind::from_type_name(&t.type_name) {
            p.writer(&t.topic, k)
                .map_err(|e| anyhow!("{}: {e}", a.input.display()))?;
        }
    }
    drop(rec);
    let stopped = || stop.load(std::sync::atomic::Ordering::SeqCst);
    sleep_unless(timing.wait, stopped);
    let mut passes = 0u64;
    'outer: loop {
        passes += 1;
        let mut pace = Pace::new(timing.rate, timing.clock_period);
        for r in reckon_io::open_recording(&a.input)?.with_topic_map(map.clone()) {
            let r = r?;
            if !pace.wait_for(r.log_time_ns, &mut p, stopped) {
                break 'outer;
            }
            p.publish(&r)?;
        }
        if !a.repeat || stopped() {
            break;
        }
    }
    // let reliable writers deliver what they still hold before leaving the graph
    std::thread::sleep(Duration::from_millis(300));
    report(&p, &a.input, passes);
    // (a container that lists no topics up front is checked only now)
    let silent: Vec<&String> = a
        .topics
        .iter()
        .filter(|t| !p.sent.contains_key(map.name(t)))
        .collect();
    if !silent.is_empty() && !stopped() {
        bail!(
            "--topics: {} has no message on {}",
            a.input.display(),
            silent
                .iter()
                .map(|t| t.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    Ok(())
}

/// Sleeps `d`, waking every 50 ms to end early once `stopped`.
fn sleep_unless(d: Duration, stopped: impl Fn() -> bool) {
    let end = Instant::now() + d;
    while !stopped() {
        let now = Instant::now();
        if now >= end {
            break;
        }
        std::thread::sleep((end - now).min(Duration::from_millis(50)));
    }
}

/// Prints the messages sent in all, over how many passes, then per topic.
fn report(p: &Player, input: &Path, passes: u64) {
    let total: u64 = p.sent.values().sum();
    eprintln!(
        "reckon play: {total} messages on {} topics from {} ({passes} pass{}){}",
        p.sent.len(),
        input.display(),
        if passes == 1 { "" } else { "es" },
        if p.failures > 0 {
            format!("; {} sends failed", p.failures)
        } else {
            String::new()
        }
    );
    for (t, n) in &p.sent {
        eprintln!("  {t}: {n}");
    }
}
