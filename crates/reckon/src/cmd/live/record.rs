//! `reckon record`: subscribes to topics of a running graph and writes them to MCAP with the
//! writer `simulate` uses (profile `ros2`, `ros2msg` schemas, CDR), the file appearing only
//! when complete.
//!
//! Each requested topic is subscribed once a publisher of it is discovered, with its type and
//! a QoS that matches every publisher seen (reliable only if all are reliable, transient local
//! only if all are: as `ros2 bag record` adapts). Log time is the receive time on the node
//! clock (system, or `/clock` with `--use-sim-time`). Types outside reckon's message set are
//! reported and not recorded; a payload that does not decode is counted and skipped.
//! Stops on SIGINT (Ctrl-C), SIGTERM or SIGHUP ([`super::stop_flag`]), after `--duration` s, or
//! `--idle` s after the last message, and then writes its file the same way every time. Killed
//! outright (SIGKILL), it leaves only its hidden temporary `.OUT.mcap.tmp-PID-N`, which the next
//! write of the same output removes ([`reckon_io::atomic`]).
//!
//! A recording that got no message at all is not written: the command fails naming each topic
//! and why it gave nothing (no publisher seen, a type reckon does not record, no message), and
//! a file already at `-o` stays as it was.

use super::{Input, arg, check_topic, clock_reader, drain_clock, join, stop_flag, to_record};
use anyhow::{anyhow, bail};
use reckon_core::limits;
use reckon_io::McapWriter;
use reckon_io::cdr::MsgKind;
use reckon_ros2::{Graph, Qos, graph::Waiter};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Record topics of a ROS 2 graph to MCAP.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// Output file (.mcap).
    #[arg(short = 'o', long = "output")]
    pub(crate) output: PathBuf,
    /// Topics to record.
    #[arg(long, num_args = 1.., required = true)]
    pub(crate) topics: Vec<String>,
    /// Log time from /clock instead of the system clock.
    #[arg(long)]
    pub(crate) use_sim_time: bool,
    /// Stop after this many seconds of wall time (0: until Ctrl-C; at most a year).
    #[arg(long, default_value_t = 0.0, value_parser = arg::seconds)]
    pub(crate) duration: f64,
    /// Stop this many seconds after the last message, once one arrived (0: never).
    #[arg(long, default_value_t = 0.0, value_parser = arg::seconds)]
    pub(crate) idle: f64,
    /// Node name on the graph.
    #[arg(long, default_value = "reckon_recorder")]
    pub(crate) name: String,
}

pub(crate) fn run(a: Args) -> anyhow::Result<()> {
    let ext_ok = a
        .output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
    if !ext_ok {
        bail!("-o {}: reckon record writes .mcap", a.output.display());
    }
    for t in &a.topics {
        check_topic("--topics", t, t)?;
    }
    let wanted: BTreeSet<String> = a
        .topics
        .iter()
        .map(|t| reckon_ros2::graph::resolve_topic("/", t))
        .collect();
    // the output is checked before any waiting (a folder that takes no file, a directory)
    crate::outputs::Outputs::new().claim("-o", &a.output)?;
    let stop = stop_flag();
    let graph = join("/", &a.name)?;
    let (mut clock, mut clock_in) = clock_reader(&graph, a.use_sim_time)?;
    let mut writer = McapWriter::create(&a.output)?;
    let mut waiter = Waiter::new().map_err(|e| anyhow!("{e}"))?;
    if let Some(r) = clock_in.as_mut() {
        waiter.add(r, usize::MAX - 1).map_err(|e| anyhow!("{e}"))?;
    }
    let mut topics = Topics::default();
    let mut bad_clock = 0u64;
    let started = Instant::now();
    let mut last_msg: Option<Instant> = None;
    let mut next_scan = Instant::now();
    // (checked by clap already; again for an `Args` built in code)
    let limit = Some(limits::duration("--duration", a.duration)?).filter(|d| !d.is_zero());
    let idle = Some(limits::duration("--idle", a.idle)?).filter(|d| !d.is_zero());
    eprintln!(
        "reckon record: waiting for {} (Ctrl-C stops)",
        a.topics.join(", ")
    );
    loop {
        if stop.load(std::sync::atomic::Ordering::SeqCst)
            || limit.is_some_and(|l| started.elapsed() >= l)
            || matches!((idle, last_msg), (Some(i), Some(t)) if t.elapsed() >= i)
        {
            break;
        }
        if Instant::now() >= next_scan
            && topics.inputs.len() + topics.unsupported.len() < wanted.len()
        {
            next_scan = Instant::now() + Duration::from_millis(200);
            topics.subscribe_new(&graph, &wanted, &mut waiter)?;
        }
        waiter.wait(Duration::from_millis(50));
        drain_clock(clock_in.as_ref(), &mut clock, &mut bad_clock);
        let now = clock.now_ns().unwrap_or(0);
        topics.write_received(now, &mut writer, &mut last_msg)?;
    }
    if topics.counts.values().all(|n| *n == 0) {
        // dropping the writer removes its temporary: an existing file stays as it was
        drop(writer);
        bail!(
            "-o {}: nothing recorded, so nothing written (a file already there is left as it \
             was): {}",
            a.output.display(),
            topics.missing(&wanted).join("; ")
        );
    }
    writer.finish()?;
    topics.report(&wanted, &a.output);
    if bad_clock > 0 {
        eprintln!("  /clock: {bad_clock} malformed messages ignored");
    }
    Ok(())
}

/// The subscriptions made so far, the topics skipped for their type, and per-topic counts.
#[derive(Default)]
struct Topics {
    inputs: Vec<Input>,
    unsupported: BTreeMap<String, String>,
    counts: BTreeMap<String, u64>,
    malformed: BTreeMap<String, u64>,
}

impl Topics {
    /// Subscribes to each wanted topic that now has a publisher, with a QoS matching them all.
    fn subscribe_new(
        &mut self,
        graph: &Graph,
        wanted: &BTreeSet<String>,
        waiter: &mut Waiter,
    ) -> anyhow::Result<()> {
        let seen = graph.seen_writers();
        for topic in wanted {
            if self
                .inputs
                .iter()
                .any(|i| i.reader.topic() == topic.as_str())
                || self.unsupported.contains_key(topic)
            {
                continue;
            }
            let pubs: Vec<_> = seen.iter().filter(|w| &w.topic == topic).collect();
            let Some(first) = pubs.first() else { continue };
            let Some(kind) = MsgKind::from_type_name(&first.ros2_type) else {
                eprintln!(
                    "reckon record: {topic}: type {} is not one reckon records; skipped",
                    first.ros2_type
                );
                self.unsupported
                    .insert(topic.clone(), first.ros2_type.clone());
                continue;
            };
            let qos = Qos {
                reliable: pubs.iter().all(|w| w.reliable),
                transient_local: pubs.iter().all(|w| w.transient_local),
                depth: 1000,
            };
            let mut reader = graph
                .reader(topic, kind.ros2_type(), qos)
                .map_err(|e| anyhow!("{e}"))?;
            waiter
                .add(&mut reader, self.inputs.len())
                .map_err(|e| anyhow!("{e}"))?;
            self.inputs.push(Input {
                reader,
                name: topic.clone(),
                kind,
            });
        }
        Ok(())
    }

    /// Writes every sample received, logged at `now`; counts the ones that do not decode.
    fn write_received(
        &mut self,
        now: i64,
        writer: &mut McapWriter,
        last_msg: &mut Option<Instant>,
    ) -> anyhow::Result<()> {
        for inp in &self.inputs {
            while let Ok(Some(p)) = inp.reader.take() {
                *last_msg = Some(Instant::now());
                match to_record(inp, &p, now) {
                    Ok(rec) => {
                        writer.write(&rec)?;
                        *self.counts.entry(inp.name.clone()).or_insert(0) += 1;
                    }
                    Err(_) => *self.malformed.entry(inp.name.clone()).or_insert(0) += 1,
                }
            }
        }
        Ok(())
    }

    /// Each wanted topic that gave no message, with why: no publisher was seen, its type is
    /// not recorded, or its publishers sent nothing (or nothing that decodes).
    fn missing(&self, wanted: &BTreeSet<String>) -> Vec<String> {
        wanted
            .iter()
            .filter(|t| self.counts.get(*t).copied().unwrap_or(0) == 0)
            .map(|t| {
                let subscribed = self.inputs.iter().any(|i| &i.name == t);
                match (self.unsupported.get(t), self.malformed.get(t)) {
                    (Some(ty), _) => format!("{t}: type {ty} is not one reckon records"),
                    (None, Some(bad)) => format!("{t}: {bad} messages, none decodes"),
                    (None, None) if subscribed => format!("{t}: publisher seen, no message"),
                    (None, None) => format!("{t}: no publisher seen"),
                }
            })
            .collect()
    }

    /// Prints the total written to `output`, then each wanted topic's count.
    fn report(&self, wanted: &BTreeSet<String>, output: &Path) {
        let total: u64 = self.counts.values().sum();
        eprintln!(
            "reckon record: {total} messages on {} topics to {}",
            self.counts.len(),
            output.display()
        );
        for t in wanted {
            let n = self.counts.get(t).copied().unwrap_or(0);
            let bad = self.malformed.get(t).copied().unwrap_or(0);
            match self.unsupported.get(t) {
                Some(ty) => eprintln!("  {t}: not recorded (type {ty})"),
                None if bad > 0 => eprintln!("  {t}: {n} (+{bad} malformed, skipped)"),
                None if n == 0 => eprintln!("  {t}: 0 (never published)"),
                None => eprintln!("  {t}: {n}"),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn issue34_topics_that_gave_nothing_are_named_with_why() {
        let mut t = Topics::default();
        t.unsupported
            .insert("/cam".into(), "sensor_msgs/msg/Image".into());
        t.malformed.insert("/bad".into(), 3);
        t.counts.insert("/imu".into(), 7);
        let wanted: BTreeSet<String> = ["/typo", "/cam", "/bad", "/imu"]
            .into_iter()
            .map(String::from)
            .collect();
        assert_eq!(
            t.missing(&wanted),
            [
                "/bad: 3 messages, none decodes",
                "/cam: type sensor_msgs/msg/Image is not one reckon records",
                "/typo: no publisher seen",
            ]
        );
    }
}
