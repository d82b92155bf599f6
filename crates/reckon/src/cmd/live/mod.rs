//! The live ROS 2 commands (cargo feature `ros2`): `reckon node` runs the same filter loop as
//! `fuse` on subscriptions, `reckon play` publishes a recording, `reckon record` writes what
//! the graph publishes to MCAP. The transport (DDS, QoS, raw CDR payloads) is `reckon_ros2`;
//! every payload is encoded and decoded by `reckon_io::cdr`, the codec of reckon's MCAP files.

pub(crate) mod metrics;
pub(crate) mod node;
pub(crate) mod play;
pub(crate) mod record;

use reckon_core::msg::{Message, Record};
use reckon_io::cdr::{self, MsgKind};
use reckon_ros2::{Graph, Payload, Qos, Reader, clock::NodeClock, msgs};
use std::sync::atomic::AtomicBool;

/// The ROS 2 subcommands.
#[derive(clap::Subcommand)]
pub(crate) enum Command {
    /// Run a filter live on a ROS 2 graph (a drop-in for robot_localization's node).
    Node(node::Args),
    /// Publish a recording onto a ROS 2 graph, with /clock (as `ros2 bag play`).
    Play(play::Args),
    /// Subscribe to topics of a ROS 2 graph and write them to MCAP (as `ros2 bag record`).
    Record(record::Args),
}

pub(crate) fn run(c: Command) -> anyhow::Result<()> {
    match c {
        Command::Node(a) => node::run(a),
        Command::Play(a) => play::run(a),
        Command::Record(a) => record::run(a),
    }
}

/// The flag checked every iteration of a live loop: set by the first SIGINT, SIGTERM or
/// SIGHUP, after which the command finishes its output as on any other end
/// ([`crate::signals::stop_flag`]).
pub(crate) fn stop_flag() -> &'static AtomicBool {
    crate::signals::stop_flag()
}

/// clap parsers of the live commands' times and rates, held to [`reckon_core::limits`] where
/// they are parsed (clap names the flag and the value, the rule follows).
pub(crate) mod arg {
    use reckon_core::limits;

    fn number(s: &str) -> Result<f64, String> {
        s.trim()
            .parse::<f64>()
            .map_err(|_| "not a number".to_string())
    }

    /// A time span in seconds (0 allowed): `--duration`, `--idle`, `--wait`.
    pub(crate) fn seconds(s: &str) -> Result<f64, String> {
        limits::span_s("", number(s)?).map_err(|e| e.rule)
    }

    /// A rate in Hz whose period is a time span: `--clock-hz`.
    pub(crate) fn hz(s: &str) -> Result<f64, String> {
        let v = number(s)?;
        limits::period("", v).map(|_| v).map_err(|e| e.rule)
    }

    /// A speed-up factor: `play --rate`.
    pub(crate) fn speed(s: &str) -> Result<f64, String> {
        limits::speed_factor("", number(s)?).map_err(|e| e.rule)
    }
}

/// Joins the graph as `--name` in `--namespace`, with the error naming what failed (a name
/// that breaks the ROS 2 rules is refused naming the flag first).
pub(crate) fn join(namespace: &str, name: &str) -> anyhow::Result<Graph> {
    reckon_ros2::graph::check_namespace(namespace)
        .map_err(|e| anyhow::anyhow!("--namespace {namespace}: {e}"))?;
    reckon_ros2::graph::check_node_name(name).map_err(|e| anyhow::anyhow!("--name {name}: {e}"))?;
    Graph::new(namespace, name).map_err(|e| anyhow::anyhow!("joining the ROS 2 graph: {e}"))
}

/// Checks a topic name the command was given (`flag` names the option in the error).
pub(crate) fn check_topic(flag: &str, value: &str, topic: &str) -> anyhow::Result<()> {
    reckon_ros2::graph::check_topic_name(topic).map_err(|e| anyhow::anyhow!("{flag} {value}: {e}"))
}

/// One subscription: the graph topic it reads, the name the filter knows it by, its type.
pub(crate) struct Input {
    pub(crate) reader: Reader,
    pub(crate) name: String,
    pub(crate) kind: MsgKind,
}

/// Decodes one payload into a record stamped with the node clock.
pub(crate) fn to_record(
    input: &Input,
    payload: &Payload,
    now_ns: i64,
) -> Result<Record, cdr::CdrError> {
    let msg: Message = cdr::decode(input.kind, &payload.0)?;
    Ok(Record {
        topic: input.name.clone(),
        log_time_ns: now_ns,
        msg,
    })
}

/// A `/clock` reader when sim time is on.
pub(crate) fn clock_reader(
    graph: &Graph,
    sim: bool,
) -> anyhow::Result<(NodeClock, Option<Reader>)> {
    if !sim {
        return Ok((NodeClock::System, None));
    }
    let r = graph
        .reader("/clock", msgs::CLOCK_TYPE, Qos::clock())
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok((NodeClock::Sim(None), Some(r)))
}

/// Applies every `/clock` sample received to `clock`; counts malformed ones.
pub(crate) fn drain_clock(reader: Option<&Reader>, clock: &mut NodeClock, bad: &mut u64) {
    let Some(r) = reader else { return };
    while let Ok(Some(p)) = r.take() {
        match msgs::decode_clock(&p.0) {
            Ok(t) => clock.on_clock(t),
            Err(_) => *bad += 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::arg;

    #[test]
    fn issue34_live_times_and_rates_are_refused_where_they_are_parsed() {
        assert_eq!(arg::seconds("0"), Ok(0.0));
        assert_eq!(arg::seconds("2.5"), Ok(2.5));
        for bad in ["1e300", "inf", "nan", "-1", "x", ""] {
            assert!(arg::seconds(bad).is_err(), "{bad}");
        }
        assert!(
            arg::seconds("nan")
                .unwrap_err()
                .contains("finite number of seconds")
        );
        assert_eq!(arg::hz("100"), Ok(100.0));
        for bad in ["1e-300", "0", "-5", "nan", "inf", "20000"] {
            assert!(arg::hz(bad).is_err(), "{bad}");
        }
        assert_eq!(arg::speed("4"), Ok(4.0));
        for bad in ["1e-300", "0", "nan", "1e300"] {
            assert!(arg::speed(bad).is_err(), "{bad}");
        }
    }
}
