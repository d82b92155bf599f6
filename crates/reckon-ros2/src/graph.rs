//! One process's presence on a ROS 2 graph: a DDS participant announced as a ROS 2 node, and
//! readers/writers of raw CDR [`Payload`]s on ROS topics.
//!
//! ROS 2 maps a topic `/a/b` of type `pkg/msg/T` to the DDS topic `rt/a/b` of type
//! `pkg::msg::dds_::T_` (no key). Relative topic names resolve against the node's namespace.
//! The domain is `ROS_DOMAIN_ID` (0 when unset), as for every ROS 2 node.

use crate::qos::Qos;
use crate::raw::{Payload, RawAdapter};
use ros2_client::{Context, ContextOptions, NodeName, NodeOptions};
use rustdds::no_key::{DataWriter, SimpleDataReader};
use rustdds::{Timestamp, TopicKind};
use std::collections::HashMap;
use std::sync::Mutex;

/// Why the graph, a reader or a writer could not be set up or used.
#[derive(Debug, thiserror::Error)]
pub enum GraphError {
    #[error("ROS_DOMAIN_ID='{0}' is not a domain id (0..=232)")]
    Domain(String),
    #[error("node name '{0}': {1}")]
    NodeName(String, String),
    #[error("type '{0}' is not a ROS 2 message type name (pkg/msg/Type)")]
    TypeName(String),
    #[error("topic '{0}': {1}")]
    Topic(String, String),
    #[error("DDS: {0}")]
    Dds(String),
}

/// A ROS 2 node's DDS participant with one publisher and one subscriber.
pub struct Graph {
    context: Context,
    _node: ros2_client::Node,
    namespace: String,
    publisher: rustdds::Publisher,
    subscriber: rustdds::Subscriber,
    topics: Mutex<HashMap<String, rustdds::Topic>>,
}

/// `/a/b` → `rt/a/b`, a relative name resolved against `namespace`.
pub fn resolve_topic(namespace: &str, topic: &str) -> String {
    let t = topic.trim();
    if t.starts_with('/') {
        t.to_string()
    } else {
        format!("{}/{t}", namespace.trim_end_matches('/'))
    }
}

/// Checks a topic name (absolute, or relative to the namespace) against the ROS 2 rules: not
/// empty; letters, digits, `_` and `/` only; no empty token (`//`) and no `/` at the end; no
/// token starting with a digit. A `~` (the node's private namespace) or a `{substitution}` is
/// refused too: reckon does not expand them. The error says which rule `name` breaks.
pub fn check_topic_name(name: &str) -> Result<(), String> {
    let t = name.trim();
    let why = if t.is_empty() {
        "a topic name is not empty".to_string()
    } else if t.starts_with('~') || t.contains(['{', '}']) {
        "~ and {substitutions} are not expanded: give the full name (/ns/topic)".to_string()
    } else if let Some(c) = t
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '/'))
    {
        format!("{c:?} is not allowed (letters, digits, _ and / only)")
    } else if t.ends_with('/') {
        "a topic name does not end with /".to_string()
    } else if t.contains("//") {
        "a topic name has no empty part (//)".to_string()
    } else if t
        .split('/')
        .any(|p| p.starts_with(|c: char| c.is_ascii_digit()))
    {
        "no part of a topic name starts with a digit".to_string()
    } else {
        return Ok(());
    };
    Err(format!("'{name}' is not a ROS 2 topic name: {why}"))
}

/// Checks a node name (`--name`) against the ROS 2 rules: letters, digits and `_`, not
/// empty, not starting with a digit.
pub fn check_node_name(name: &str) -> Result<(), String> {
    let ok = name.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if ok {
        Ok(())
    } else {
        Err(format!(
            "'{name}' is not a ROS 2 node name: letters, digits and _ only, not empty, not \
             starting with a digit"
        ))
    }
}

/// Checks a namespace (`--namespace`): `/`, or an absolute name as [`check_topic_name`] takes.
pub fn check_namespace(ns: &str) -> Result<(), String> {
    if ns == "/" {
        return Ok(());
    }
    let why = if !ns.starts_with('/') {
        "a namespace starts with /".to_string()
    } else {
        match check_topic_name(ns) {
            Ok(()) => return Ok(()),
            Err(e) => e
                .split_once(": ")
                .map_or(e.clone(), |(_, why)| why.to_string()),
        }
    };
    Err(format!("'{ns}' is not a ROS 2 namespace: {why}"))
}

/// `pkg/msg/T` → `pkg::msg::dds_::T_`.
pub fn dds_type_name(ros2_type: &str) -> Result<String, GraphError> {
    match ros2_type.split('/').collect::<Vec<_>>().as_slice() {
        [pkg, "msg", ty] if !pkg.is_empty() && !ty.is_empty() => {
            Ok(format!("{pkg}::msg::dds_::{ty}_"))
        }
        _ => Err(GraphError::TypeName(ros2_type.to_string())),
    }
}

/// `pkg::msg::dds_::T_` → `pkg/msg/T` (None for other DDS types).
pub fn ros2_type_name(dds_type: &str) -> Option<String> {
    let (pkg, rest) = dds_type.split_once("::msg::dds_::")?;
    let ty = rest.strip_suffix('_')?;
    Some(format!("{pkg}/msg/{ty}"))
}

/// A publisher seen on the graph.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SeenWriter {
    /// ROS topic name (`/a/b`).
    pub topic: String,
    /// ROS 2 type (`pkg/msg/T`).
    pub ros2_type: String,
    pub reliable: bool,
    pub transient_local: bool,
}

impl Graph {
    /// Joins the graph as node `name` in namespace `namespace` (e.g. `/`).
    pub fn new(namespace: &str, name: &str) -> Result<Graph, GraphError> {
        let domain = match std::env::var("ROS_DOMAIN_ID") {
            Ok(s) if !s.trim().is_empty() => s
                .trim()
                .parse::<u16>()
                .ok()
                .filter(|d| *d <= 232)
                .ok_or(GraphError::Domain(s))?,
            _ => 0,
        };
        let context = Context::with_options(ContextOptions::new().domain_id(domain))
            .map_err(|e| GraphError::Dds(format!("{e:?}")))?;
        let node_name = NodeName::new(namespace, name)
            .map_err(|e| GraphError::NodeName(name.to_string(), format!("{e:?}")))?;
        let node = context
            .new_node(node_name, NodeOptions::new().enable_rosout(false))
            .map_err(|e| GraphError::Dds(format!("{e:?}")))?;
        let dp = context.domain_participant();
        let default = rustdds::QosPolicyBuilder::new().build();
        let publisher = dp
            .create_publisher(&default)
            .map_err(|e| GraphError::Dds(format!("{e:?}")))?;
        let subscriber = dp
            .create_subscriber(&default)
            .map_err(|e| GraphError::Dds(format!("{e:?}")))?;
        Ok(Graph {
            context,
            _node: node,
            namespace: namespace.to_string(),
            publisher,
            subscriber,
            topics: Mutex::new(HashMap::new()),
        })
    }

    fn topic(&self, abs: &str, ros2_type: &str, qos: Qos) -> Result<rustdds::Topic, GraphError> {
        let dds_name = format!("rt{abs}");
        let mut topics = self.topics.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(t) = topics.get(&dds_name) {
            return Ok(t.clone());
        }
        let t = self
            .context
            .domain_participant()
            .create_topic(
                dds_name.clone(),
                dds_type_name(ros2_type)?,
                &qos.policies(),
                TopicKind::NoKey,
            )
            .map_err(|e| GraphError::Topic(abs.to_string(), format!("{e:?}")))?;
        topics.insert(dds_name, t.clone());
        Ok(t)
    }

    /// A reader of `topic` (type `pkg/msg/T`) with the given QoS.
    pub fn reader(&self, topic: &str, ros2_type: &str, qos: Qos) -> Result<Reader, GraphError> {
        let abs = resolve_topic(&self.namespace, topic);
        let t = self.topic(&abs, ros2_type, qos)?;
        let inner = self
            .subscriber
            .create_simple_datareader_no_key::<Payload, RawAdapter>(&t, Some(qos.policies()))
            .map_err(|e| GraphError::Topic(abs.clone(), format!("{e:?}")))?;
        Ok(Reader { topic: abs, inner })
    }

    /// A writer of `topic` (type `pkg/msg/T`) with the given QoS.
    pub fn writer(&self, topic: &str, ros2_type: &str, qos: Qos) -> Result<Writer, GraphError> {
        let abs = resolve_topic(&self.namespace, topic);
        let t = self.topic(&abs, ros2_type, qos)?;
        let inner = self
            .publisher
            .create_datawriter_no_key::<Payload, RawAdapter>(&t, Some(qos.policies()))
            .map_err(|e| GraphError::Topic(abs.clone(), format!("{e:?}")))?;
        Ok(Writer { topic: abs, inner })
    }

    /// The ROS 2 publishers discovered so far (this process's own included).
    pub fn seen_writers(&self) -> Vec<SeenWriter> {
        self.context
            .domain_participant()
            .discovered_writers()
            .into_iter()
            .filter_map(|w| {
                let p = w.publication_topic_data;
                let topic = p.topic_name.strip_prefix("rt")?.to_string();
                Some(SeenWriter {
                    topic,
                    ros2_type: ros2_type_name(&p.type_name)?,
                    reliable: matches!(
                        p.reliability,
                        Some(rustdds::policy::Reliability::Reliable { .. })
                    ),
                    transient_local: matches!(
                        p.durability,
                        Some(
                            rustdds::policy::Durability::TransientLocal
                                | rustdds::policy::Durability::Transient
                                | rustdds::policy::Durability::Persistent
                        )
                    ),
                })
            })
            .collect()
    }
}

/// Reads raw samples of one topic.
pub struct Reader {
    topic: String,
    inner: SimpleDataReader<Payload, RawAdapter>,
}

impl Reader {
    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// The next received sample, if any (never blocks).
    pub fn take(&self) -> Result<Option<Payload>, GraphError> {
        self.inner.drain_read_notifications();
        self.inner
            .try_take_one()
            .map(|o| o.map(|c| c.into_value()))
            .map_err(|e| GraphError::Topic(self.topic.clone(), format!("{e:?}")))
    }
}

/// Blocks until one of the registered readers has data or a timeout passes (mio, no busy
/// polling), so an idle node costs no CPU.
pub struct Waiter {
    poll: rustdds::mio1::Poll,
    events: rustdds::mio1::Events,
}

impl Waiter {
    pub fn new() -> Result<Waiter, GraphError> {
        Ok(Waiter {
            poll: rustdds::mio1::Poll::new().map_err(|e| GraphError::Dds(e.to_string()))?,
            events: rustdds::mio1::Events::with_capacity(64),
        })
    }

    /// Wakes [`Waiter::wait`] when `reader` receives data.
    pub fn add(&mut self, reader: &mut Reader, token: usize) -> Result<(), GraphError> {
        self.poll
            .registry()
            .register(
                &mut reader.inner,
                rustdds::mio1::Token(token),
                rustdds::mio1::Interest::READABLE,
            )
            .map_err(|e| GraphError::Topic(reader.topic.clone(), e.to_string()))
    }

    /// Waits at most `timeout`; returns whether any registered reader signalled.
    pub fn wait(&mut self, timeout: std::time::Duration) -> bool {
        match self.poll.poll(&mut self.events, Some(timeout)) {
            Ok(()) => !self.events.is_empty(),
            // EINTR (Ctrl-C) and friends: the caller's loop checks its stop flag
            Err(_) => false,
        }
    }
}

/// Writes raw samples to one topic.
pub struct Writer {
    topic: String,
    inner: DataWriter<Payload, RawAdapter>,
}

impl Writer {
    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// Sends one payload (header + body, little-endian CDR).
    pub fn write(&self, payload: Payload) -> Result<(), GraphError> {
        self.inner
            .write(payload, Some(Timestamp::now()))
            .map_err(|e| GraphError::Topic(self.topic.clone(), format!("{e:?}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_map_as_ros2_maps_them_onto_dds() {
        assert_eq!(
            resolve_topic("/", "odometry/filtered"),
            "/odometry/filtered"
        );
        assert_eq!(resolve_topic("/robot1", "imu"), "/robot1/imu");
        assert_eq!(resolve_topic("/robot1", "/tf"), "/tf");
        assert_eq!(
            dds_type_name("nav_msgs/msg/Odometry").unwrap(),
            "nav_msgs::msg::dds_::Odometry_"
        );
        assert!(dds_type_name("nav_msgs/Odometry").is_err());
        assert_eq!(
            ros2_type_name("tf2_msgs::msg::dds_::TFMessage_").as_deref(),
            Some("tf2_msgs/msg/TFMessage")
        );
        assert_eq!(ros2_type_name("DCPSParticipant"), None);
    }

    #[test]
    fn issue34_topic_node_and_namespace_names_follow_the_ros2_rules() {
        for ok in ["/imu", "imu", "odometry/filtered", "/a_1/b2", "/_x"] {
            assert_eq!(check_topic_name(ok), Ok(()), "{ok}");
        }
        for (bad, why) in [
            ("", "not empty"),
            ("  ", "not empty"),
            ("a b", "' ' is not allowed"),
            ("/imu-raw", "'-' is not allowed"),
            ("//x", "no empty part"),
            ("/x/", "does not end with /"),
            ("/", "does not end with /"),
            ("/9lives", "starts with a digit"),
            ("/a/1", "starts with a digit"),
            ("~/x", "not expanded"),
            ("/{node}/x", "not expanded"),
        ] {
            let e = check_topic_name(bad).expect_err(bad);
            assert!(
                e.starts_with(&format!("'{bad}' is not a ROS 2 topic name: ")) && e.contains(why),
                "{bad}: {e}"
            );
        }
        assert_eq!(check_node_name("ekf_filter_node"), Ok(()));
        for bad in ["", "a b", "9x", "a/b"] {
            assert!(check_node_name(bad).is_err(), "{bad}");
        }
        assert_eq!(check_namespace("/"), Ok(()));
        assert_eq!(check_namespace("/robot1"), Ok(()));
        let e = check_namespace("robot1").unwrap_err();
        assert!(e.contains("starts with /"), "{e}");
        let e = check_namespace("/a b").unwrap_err();
        assert_eq!(
            e,
            "'/a b' is not a ROS 2 namespace: ' ' is not allowed (letters, digits, _ and / only)"
        );
    }
}
