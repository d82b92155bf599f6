//! reckon-io: recordings in and out.
//!
//! - [`error`]: the one error type, naming file, topic, offset or field.
//! - [`ros1bag`]: ROS 1 `.bag` reader (chunked, compressed) decoding to [`reckon_core::Record`].
//! - [`mcap_io`]: MCAP reader and writer (profile `ros2`, `ros2msg` schemas, CDR payloads).
//! - [`cdr`]: ROS 2 CDR encoding and decoding of the message types in [`reckon_core::msg`].

pub mod cdr;
pub mod error;
pub mod mcap_io;
pub mod ros1bag;

pub use error::IoError;
