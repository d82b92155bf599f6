//! reckon's ROS 2 transport: what `reckon node`, `reckon play` and `reckon record` need to talk
//! to a running ROS 2 graph without a ROS installation.
//!
//! - [`graph`]: a DDS participant (RustDDS, announced as a ROS 2 node through `ros2-client`)
//!   with readers and writers of raw CDR payloads on ROS topic names;
//! - [`raw`]: the adapter that lets RustDDS carry payloads encoded by `reckon_io::cdr`, so
//!   the messages on the wire are byte for byte the ones reckon records in MCAP;
//! - [`qos`]: the ROS 2 QoS profiles (sensor data, reliable, tf, tf_static, clock);
//! - [`msgs`]: the message types the live tools need beyond `reckon_core::msg`
//!   (`rosgraph_msgs/Clock`, `diagnostic_msgs/DiagnosticArray`);
//! - [`clock`]: the node clock (system time, or the latest `/clock` under sim time);
//! - [`stop`]: Ctrl-C (SIGINT/SIGTERM) as a flag the loops poll.

pub mod clock;
pub mod graph;
pub mod msgs;
pub mod qos;
pub mod raw;
pub mod stop;

pub use clock::NodeClock;
pub use graph::{Graph, GraphError, Reader, SeenWriter, Writer};
pub use qos::Qos;
pub use raw::Payload;
