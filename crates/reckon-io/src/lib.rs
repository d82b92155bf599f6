//! reckon-io: recordings in and out.
//!
//! - [`error`]: the one error type, naming file, topic, offset or field.
//! - [`recording`]: [`open_recording`], one reader for every format, yielding
//!   [`reckon_core::Record`]s in log-time order, topic selection and remapping.
//! - [`mcap_io`]: MCAP reader and writer (profile `ros2`, `ros2msg` schemas, CDR payloads).
//! - [`cdr`]: ROS 2 CDR encoding and decoding of the message types in [`reckon_core::msg`].
//! - [`decode`]: the message decoders, written once over the [`decode::Wire`] primitives that
//!   CDR and the ROS 1 serialisation implement.
//! - [`ros2bag`]: ROS 2 `.db3` files and bag folders (`metadata.yaml`).
//! - [`csv_io`]: CSV folders (layout documented there), CSV and TUM writers.
//! - [`ros1bag`]: ROS 1 `.bag` reader (chunked, compressed; from a file, bytes or any
//!   `Read + Seek`) decoding to [`reckon_core::Record`].
//! - [`read_ahead`]: a recording decoded on a second thread while the caller filters.
//! - [`info`]: topics, counts, rates and span of a recording (`reckon info`).
//! - [`fixtures`]: message and recording fixtures for tests, benches and fuzzing.
//! - [`atomic`]: output files that appear only when complete (temp file + rename).

pub mod atomic;
pub mod cdr;
pub mod csv_io;
pub mod decode;
pub mod error;
pub mod fixtures;
pub mod float_text;
pub mod info;
pub mod mcap_io;
pub mod mcap_lengths;
pub mod read_ahead;
pub mod recording;
pub mod ros1bag;
pub mod ros2bag;
pub mod text_in;

/// Writers for estimates and exports (TUM, CSV), all atomic.
pub mod text_out {
    pub use crate::csv_io::{CsvFileWriter, CsvFolderWriter, TumWriter, format_seconds};
}

pub use atomic::AtomicFile;
pub use error::IoError;
pub use mcap_io::McapWriter;
pub use recording::{
    Format, Recording, SkipCounts, TopicInfo, TopicMap, Unwanted, Wanted, open_recording,
};
