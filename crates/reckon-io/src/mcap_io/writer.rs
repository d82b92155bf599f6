//! Writing MCAP ([`McapWriter`]): schemas and channels per topic, compressed chunks,
//! indexes and statistics, atomically.

use crate::IoError;
use crate::atomic::AtomicFile;
use crate::cdr::{self, MsgKind};
use mcap::records::MessageHeader;
use reckon_core::msg::Record;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// Chunk compression of written files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum McapCompression {
    None,
    Zstd,
    Lz4,
}

/// Options of [`McapWriter::create_with`].
#[derive(Debug, Clone)]
pub struct McapWriteOptions {
    pub compression: McapCompression,
    /// zstd level (1 fastest … 19); lz4 ignores it.
    pub level: u32,
    /// Target uncompressed chunk size in bytes.
    pub chunk_size: u64,
}

impl Default for McapWriteOptions {
    fn default() -> Self {
        Self {
            compression: McapCompression::Zstd,
            level: 1,
            chunk_size: 1 << 20,
        }
    }
}

struct ChannelOut {
    id: u16,
    kind: MsgKind,
    sequence: u32,
}

/// Writes [`Record`]s to a ROS 2 MCAP file, atomically.
pub struct McapWriter {
    inner: mcap::Writer<AtomicFile>,
    path: PathBuf,
    channels: HashMap<String, ChannelOut>,
    schemas: HashMap<MsgKind, u16>,
    buf: Vec<u8>,
}

/// The `offered_qos_profiles` YAML of a channel (rosbag2's format, numeric enums as in Humble:
/// history 1 = keep last, reliability 1 = reliable, durability 1 = transient local / 2 = volatile,
/// liveliness 1 = automatic; zero durations = default). `/tf_static` is transient local.
pub fn qos_profile_yaml(topic: &str) -> String {
    let (depth, durability) = if topic == reckon_core::msg::topics::TF_STATIC {
        (1, 1)
    } else {
        (10, 2)
    };
    format!(
        "- history: 1\n  depth: {depth}\n  reliability: 1\n  durability: {durability}\n  \
         deadline:\n    sec: 0\n    nsec: 0\n  lifespan:\n    sec: 0\n    nsec: 0\n  \
         liveliness: 1\n  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n  \
         avoid_ros_namespace_conventions: false"
    )
}

impl McapWriter {
    /// Creates `path` (atomically, see the module docs) with default options (zstd level 1).
    pub fn create(path: &Path) -> Result<Self, IoError> {
        Self::create_with(path, McapWriteOptions::default())
    }

    /// Creates `path` with the given options.
    pub fn create_with(path: &Path, opts: McapWriteOptions) -> Result<Self, IoError> {
        let file = AtomicFile::create(path)?;
        // a FIFO cannot seek: the writer then keeps each chunk in memory until it is complete
        let seekable = file.is_seekable();
        let compression = match opts.compression {
            McapCompression::None => None,
            McapCompression::Zstd => Some(mcap::Compression::Zstd),
            McapCompression::Lz4 => Some(mcap::Compression::Lz4),
        };
        let inner = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("reckon-io ", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            .compression_level(opts.level)
            .compression_threads(0)
            .chunk_size(Some(opts.chunk_size))
            .disable_seeking(!seekable)
            .create(file)
            .map_err(|e| mcap_err(path, "creating", e))?;
        Ok(Self {
            inner,
            path: path.to_path_buf(),
            channels: HashMap::new(),
            schemas: HashMap::new(),
            buf: Vec::with_capacity(1024),
        })
    }

    fn channel_for(&mut self, topic: &str, kind: MsgKind) -> Result<u16, IoError> {
        if let Some(c) = self.channels.get(topic) {
            if c.kind != kind {
                return Err(IoError::Format {
                    path: self.path.clone(),
                    what: format!(
                        "topic {topic} was written as {} and now gets a {}",
                        c.kind.ros2_type(),
                        kind.ros2_type()
                    ),
                });
            }
            return Ok(c.id);
        }
        let schema_id = match self.schemas.get(&kind) {
            Some(&id) => id,
            None => {
                let id = self
                    .inner
                    .add_schema(
                        kind.ros2_type(),
                        "ros2msg",
                        cdr::schema_text(kind).as_bytes(),
                    )
                    .map_err(|e| mcap_err(&self.path, "adding a schema to", e))?;
                self.schemas.insert(kind, id);
                id
            }
        };
        let mut meta = BTreeMap::new();
        meta.insert("offered_qos_profiles".to_string(), qos_profile_yaml(topic));
        let id = self
            .inner
            .add_channel(schema_id, topic, "cdr", &meta)
            .map_err(|e| mcap_err(&self.path, "adding a channel to", e))?;
        self.channels.insert(
            topic.to_string(),
            ChannelOut {
                id,
                kind,
                sequence: 0,
            },
        );
        Ok(id)
    }

    /// Appends one record. A negative log time is an error (MCAP times are unsigned).
    pub fn write(&mut self, rec: &Record) -> Result<(), IoError> {
        if rec.log_time_ns < 0 {
            return Err(IoError::Format {
                path: self.path.clone(),
                what: format!(
                    "topic {}: negative log time {} ns cannot be written to MCAP",
                    rec.topic, rec.log_time_ns
                ),
            });
        }
        let kind = MsgKind::of(&rec.msg);
        let id = self.channel_for(&rec.topic, kind)?;
        let chan = self
            .channels
            .get_mut(&rec.topic)
            .expect("channel_for inserted the topic");
        let sequence = chan.sequence;
        chan.sequence = chan.sequence.wrapping_add(1);
        cdr::encode_into(&rec.msg, &mut self.buf);
        let log_time = rec.log_time_ns as u64;
        let publish_time = rec
            .msg
            .stamp_ns()
            .filter(|s| *s >= 0)
            .map(|s| s as u64)
            .unwrap_or(log_time);
        self.inner
            .write_to_known_channel(
                &MessageHeader {
                    channel_id: id,
                    sequence,
                    log_time,
                    publish_time,
                },
                &self.buf,
            )
            .map_err(|e| mcap_err(&self.path, "writing", e))
    }

    /// Writes every record of an iterator.
    pub fn write_all<'a>(
        &mut self,
        recs: impl IntoIterator<Item = &'a Record>,
    ) -> Result<(), IoError> {
        for r in recs {
            self.write(r)?;
        }
        Ok(())
    }

    /// Writes the summary (statistics, indexes) and moves the file to its final name.
    pub fn finish(self) -> Result<(), IoError> {
        self.finish_uncommitted()?.commit()
    }

    /// Writes the summary and footer and returns the file, not yet under its name: for a
    /// command that commits all its outputs together ([`crate::atomic::commit_all`]).
    pub fn finish_uncommitted(mut self) -> Result<AtomicFile, IoError> {
        self.inner
            .finish()
            .map_err(|e| mcap_err(&self.path, "finishing", e))?;
        Ok(self.inner.into_inner())
    }
}

fn mcap_err(path: &Path, doing: &str, e: mcap::McapError) -> IoError {
    match e {
        mcap::McapError::Io(source) => IoError::Io {
            path: path.to_path_buf(),
            source,
        },
        e => IoError::Format {
            path: path.to_path_buf(),
            what: format!("{doing} MCAP: {e}"),
        },
    }
}
