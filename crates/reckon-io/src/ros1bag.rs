//! ROS 1 `.bag` reader (format 2.0; chunks uncompressed, bz2 or lz4) decoding to
//! [`reckon_core::Record`]s.
//!
//! This module owns reading a bag: [`BagReader`] over a file ([`open`]), bytes in memory
//! ([`BagReader::from_bytes`]) or any `Read + Seek` ([`BagReader::from_reader`]). The
//! container's records are parsed in [`container`]; message payloads are decoded by the shared
//! decoders of [`crate::decode`] over the ROS 1 serialisation in [`wire`] (little-endian,
//! strings and variable arrays prefixed by a `u32` length, `time` = `u32` sec + `u32` nsec,
//! fixed arrays without prefix), with errors ([`Ros1Error`]) naming the byte and the field.
//!
//! Records come out in log-time (bag record time) order while streaming: only the chunks whose
//! time ranges overlap are held decoded at once, and chunks are read one at a time, so memory
//! does not grow with the bag's length. Message types reckon does not understand are skipped
//! (they still appear in [`BagReader::topics`]).

pub mod container;
pub mod header;
pub mod wire;

pub use wire::{Ros1Error, Ros1Reader, decode, ros1_kind};

use crate::error::IoError;
use container::{BagError, Record as BagRecord};
use reckon_core::msg::Record;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// One connection (topic + type) of a bag.
#[derive(Debug, Clone)]
struct Connection {
    topic: String,
    ros_type: String,
}

/// What a [`BagReader`] reads from.
trait Source: Read + Seek + Send {}
impl<T: Read + Seek + Send> Source for T {}

/// An open ROS 1 bag.
pub struct BagReader {
    path: PathBuf,
    source: Mutex<Box<dyn Source>>,
    /// The chunk section: `[chunks_start, index_pos)`.
    chunks_start: u64,
    index_pos: u64,
    connections: HashMap<u32, Connection>,
    /// Message count per connection id (from the chunk index).
    counts: HashMap<u32, u64>,
    /// Start times of the chunks in file order (ns).
    chunk_starts: Vec<u64>,
}

/// Opens a ROS 1 bag file and reads its index (connections, chunk time ranges, counts).
pub fn open(path: &Path) -> Result<BagReader, IoError> {
    let f = std::fs::File::open(path).map_err(|source| IoError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    BagReader::from_reader(path, std::io::BufReader::new(f))
}

impl BagReader {
    /// A bag held in memory; `path` only names it in errors.
    pub fn from_bytes(path: &Path, data: Vec<u8>) -> Result<BagReader, IoError> {
        Self::from_reader(path, std::io::Cursor::new(data))
    }

    /// A bag read from `reader` (positioned anywhere; the bag starts at its byte 0); `path`
    /// only names it in errors. Reads the header and the index section now, the chunks when
    /// [`records`](Self::records) reaches them.
    pub fn from_reader(
        path: &Path,
        mut reader: impl Read + Seek + Send + 'static,
    ) -> Result<BagReader, IoError> {
        let io_err = |source| IoError::Io {
            path: path.to_path_buf(),
            source,
        };
        let fmt_err = |what: String| IoError::Format {
            path: path.to_path_buf(),
            what,
        };
        let len = reader.seek(SeekFrom::End(0)).map_err(io_err)?;
        reader.seek(SeekFrom::Start(0)).map_err(io_err)?;
        let head = header::read_ros1_head(&mut reader).map_err(io_err)?;
        // A truncated or unindexed bag is refused with a message saying so.
        header::check_ros1_head(path, &head, len)?;
        let (chunks_start, index_pos) = container::bag_header(&head)
            .map_err(|e| fmt_err(format!("invalid or unsupported ROS 1 bag header: {e}")))?;
        if chunks_start > index_pos || index_pos > len {
            return Err(fmt_err(format!(
                "ROS 1 bag header: index at byte {index_pos} is outside {chunks_start}..={len}"
            )));
        }
        reader.seek(SeekFrom::Start(index_pos)).map_err(io_err)?;
        let mut index = Vec::new();
        Read::by_ref(&mut reader)
            .take(len - index_pos)
            .read_to_end(&mut index)
            .map_err(io_err)?;
        let mut connections = HashMap::new();
        let mut counts: HashMap<u32, u64> = HashMap::new();
        let mut chunks: Vec<(u64, u64)> = Vec::new();
        let mut pos = 0;
        while pos < index.len() {
            let rec = container::next_record(&index, &mut pos)
                .map_err(|e| fmt_err(format!("bad index record: {e}")))?;
            match rec {
                BagRecord::Connection { id, topic, tp } => {
                    connections.insert(
                        id,
                        Connection {
                            topic: topic.to_string(),
                            ros_type: tp.to_string(),
                        },
                    );
                }
                BagRecord::ChunkInfo {
                    chunk_pos,
                    start_time,
                    entries,
                } => {
                    chunks.push((chunk_pos, start_time));
                    for (conn, count) in container::chunk_info_entries(entries) {
                        *counts.entry(conn).or_insert(0) += u64::from(count);
                    }
                }
                BagRecord::IndexData => {}
                other => {
                    let e = BagError::Unexpected {
                        record: other.name(),
                        place: "index section",
                    };
                    return Err(fmt_err(format!("bad index record: {e}")));
                }
            }
        }
        chunks.sort_unstable();
        Ok(BagReader {
            path: path.to_path_buf(),
            source: Mutex::new(Box::new(reader)),
            chunks_start,
            index_pos,
            connections,
            counts,
            chunk_starts: chunks.into_iter().map(|(_, s)| s).collect(),
        })
    }

    /// `(topic, ROS type, message count)` for every connection, sorted by topic.
    pub fn topics(&self) -> Vec<(String, String, u64)> {
        let mut by_topic: HashMap<(String, String), u64> = HashMap::new();
        for (id, c) in &self.connections {
            *by_topic
                .entry((c.topic.clone(), c.ros_type.clone()))
                .or_insert(0) += self.counts.get(id).copied().unwrap_or(0);
        }
        let mut v: Vec<_> = by_topic
            .into_iter()
            .map(|((t, ty), n)| (t, ty, n))
            .collect();
        v.sort();
        v
    }

    /// The decoded messages of known types, in log-time order (ties: file order).
    pub fn records(&self) -> impl Iterator<Item = Result<Record, IoError>> + '_ {
        // safe_before[k]: every message in chunks k.. is at or after this time.
        let mut safe_before = vec![u64::MAX; self.chunk_starts.len() + 1];
        for k in (0..self.chunk_starts.len()).rev() {
            safe_before[k] = safe_before[k + 1].min(self.chunk_starts[k]);
        }
        Records {
            reader: self,
            pos: self.chunks_start,
            chunk_index: 0,
            safe_before,
            heap: BinaryHeap::new(),
            seq: 0,
            msg_index: HashMap::new(),
            done: false,
            failed: false,
        }
    }

    /// The record of the chunk section at `*pos` as (header, data) bytes; moves `*pos` past
    /// it. Lengths running past the section are refused before anything is allocated.
    fn read_section_record(&self, pos: &mut u64) -> Result<(Vec<u8>, Vec<u8>), IoError> {
        let mut guard = self.source.lock().unwrap_or_else(|e| e.into_inner());
        let src: &mut dyn Source = &mut **guard;
        let io_err = |source| IoError::Io {
            path: self.path.clone(),
            source,
        };
        src.seek(SeekFrom::Start(*pos)).map_err(io_err)?;
        let mut at = *pos;
        let mut block = |src: &mut dyn Source, what: &'static str| -> Result<Vec<u8>, IoError> {
            let left = self.index_pos.saturating_sub(at);
            let trunc = |need| {
                let e = BagError::Truncated { what, need, left };
                self.format_err(format!("bad chunk record: {e}"))
            };
            if left < 4 {
                return Err(trunc(4));
            }
            let mut n = [0u8; 4];
            src.read_exact(&mut n).map_err(io_err)?;
            let n = u64::from(u32::from_le_bytes(n));
            if 4 + n > left {
                return Err(trunc(4 + n));
            }
            let mut v = Vec::new();
            (&mut *src).take(n).read_to_end(&mut v).map_err(io_err)?;
            if v.len() as u64 != n {
                return Err(trunc(4 + n));
            }
            at += 4 + n;
            Ok(v)
        };
        let header = block(src, "record header")?;
        let data = block(src, "record data")?;
        *pos = at;
        Ok((header, data))
    }

    fn format_err(&self, what: String) -> IoError {
        IoError::Format {
            path: self.path.clone(),
            what,
        }
    }
}

struct Pending {
    time: u64,
    seq: u64,
    record: Record,
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        (self.time, self.seq) == (other.time, other.seq)
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Pending {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        (self.time, self.seq).cmp(&(other.time, other.seq))
    }
}

struct Records<'a> {
    reader: &'a BagReader,
    /// The next record of the chunk section.
    pos: u64,
    chunk_index: usize,
    safe_before: Vec<u64>,
    heap: BinaryHeap<Reverse<Pending>>,
    seq: u64,
    /// Per-connection message index (for error messages).
    msg_index: HashMap<u32, u64>,
    done: bool,
    failed: bool,
}

impl Records<'_> {
    /// Decodes the next chunk into the heap. Returns false when no chunk is left.
    fn load_chunk(&mut self) -> Result<bool, IoError> {
        let reader = self.reader;
        let bad = |what: String| reader.format_err(what);
        while self.pos < reader.index_pos {
            let (header, data) = reader.read_section_record(&mut self.pos)?;
            let rec = container::parse_record(&header, &data)
                .map_err(|e| bad(format!("bad chunk record: {e}")))?;
            let (compression, size, stored) = match rec {
                BagRecord::Chunk {
                    compression,
                    size,
                    data,
                } => (compression, size, data),
                BagRecord::IndexData => continue,
                other => {
                    let e = BagError::Unexpected {
                        record: other.name(),
                        place: "chunk section",
                    };
                    return Err(bad(format!("bad chunk record: {e}")));
                }
            };
            self.chunk_index += 1;
            let chunk = self.chunk_index;
            let content = container::decompress(compression, stored, size)
                .map_err(|e| bad(format!("bad chunk record: {e}")))?;
            let mut at = 0;
            while at < content.len() {
                let m = container::next_record(&content, &mut at)
                    .map_err(|e| bad(format!("chunk {chunk}: bad record: {e}")))?;
                let (conn_id, time, payload) = match m {
                    BagRecord::MessageData { conn, time, data } => (conn, time, data),
                    BagRecord::Connection { .. } => continue,
                    other => {
                        let e = BagError::Unexpected {
                            record: other.name(),
                            place: "chunk payload",
                        };
                        return Err(bad(format!("chunk {chunk}: bad record: {e}")));
                    }
                };
                let Some(conn) = reader.connections.get(&conn_id) else {
                    return Err(bad(format!(
                        "chunk {chunk}: message on unknown connection {conn_id}"
                    )));
                };
                let idx = self.msg_index.entry(conn_id).or_insert(0);
                let index = *idx;
                *idx += 1;
                let decoded = decode(&conn.ros_type, payload).map_err(|e| IoError::Decode {
                    path: reader.path.clone(),
                    topic: conn.topic.clone(),
                    index,
                    what: e.to_string(),
                })?;
                if let Some(msg) = decoded {
                    let record = Record {
                        topic: conn.topic.clone(),
                        log_time_ns: i64::try_from(time).unwrap_or(i64::MAX),
                        msg,
                    };
                    self.heap.push(Reverse(Pending {
                        time,
                        seq: self.seq,
                        record,
                    }));
                    self.seq += 1;
                }
            }
            return Ok(true);
        }
        Ok(false)
    }
}

impl Iterator for Records<'_> {
    type Item = Result<Record, IoError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        loop {
            let limit = if self.done {
                u64::MAX
            } else {
                self.safe_before
                    .get(self.chunk_index)
                    .copied()
                    .unwrap_or(u64::MAX)
            };
            if let Some(Reverse(top)) = self.heap.peek()
                && (top.time < limit || self.done)
            {
                let Reverse(p) = self.heap.pop()?;
                return Some(Ok(p.record));
            }
            if self.done {
                return None;
            }
            match self.load_chunk() {
                Ok(true) => {}
                Ok(false) => self.done = true,
                Err(e) => {
                    self.failed = true;
                    return Some(Err(e));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use reckon_core::msg::Message;

    fn push_u32(b: &mut Vec<u8>, v: u32) {
        b.extend_from_slice(&v.to_le_bytes());
    }
    fn push_f64(b: &mut Vec<u8>, v: f64) {
        b.extend_from_slice(&v.to_le_bytes());
    }
    fn push_str(b: &mut Vec<u8>, s: &str) {
        push_u32(b, s.len() as u32);
        b.extend_from_slice(s.as_bytes());
    }
    fn push_header(b: &mut Vec<u8>, sec: u32, nsec: u32, frame: &str) {
        push_u32(b, 7);
        push_u32(b, sec);
        push_u32(b, nsec);
        push_str(b, frame);
    }

    #[test]
    fn decodes_imu_field_by_field() {
        let mut b = Vec::new();
        push_header(&mut b, 12, 500, "imu_link");
        for v in [0.1, 0.2, 0.3, 0.9] {
            push_f64(&mut b, v); // x y z w
        }
        for i in 0..9 {
            push_f64(&mut b, i as f64);
        }
        for v in [1.0, 2.0, 3.0] {
            push_f64(&mut b, v);
        }
        for i in 0..9 {
            push_f64(&mut b, 10.0 + i as f64);
        }
        for v in [4.0, 5.0, 6.0] {
            push_f64(&mut b, v);
        }
        for i in 0..9 {
            push_f64(&mut b, 20.0 + i as f64);
        }
        let Some(Message::Imu(m)) = decode("sensor_msgs/Imu", &b).unwrap() else {
            panic!("not an imu");
        };
        assert_eq!(m.header.stamp_ns, 12_000_000_500);
        assert_eq!(m.header.frame_id, "imu_link");
        assert_eq!(m.orientation.w, 0.9);
        assert_eq!(m.orientation.i, 0.1);
        // row-major: element (0,1) is the second value
        assert_eq!(m.orientation_covariance[(0, 1)], 1.0);
        assert_eq!(m.orientation_covariance[(1, 0)], 3.0);
        assert_eq!(m.angular_velocity, Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(m.linear_acceleration_covariance[(2, 2)], 28.0);
    }

    #[test]
    fn truncated_payload_is_an_error_naming_the_offset() {
        let mut b = Vec::new();
        push_header(&mut b, 1, 0, "x");
        let err = decode("sensor_msgs/Imu", &b).unwrap_err();
        // a typed error now (was a String containing "truncated at byte")
        assert!(err.what.contains("truncated"), "{err}");
        assert_eq!((err.offset, err.field.as_str()), (b.len(), "orientation"));
    }

    #[test]
    fn unknown_types_are_skipped() {
        assert!(
            decode("std_msgs/String", &[1, 0, 0, 0, b'a'])
                .unwrap()
                .is_none()
        );
    }

    pub(super) fn data_dir() -> Option<PathBuf> {
        let p = match std::env::var("RECKON_TEST_DATA") {
            Ok(d) => PathBuf::from(d),
            Err(_) => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
        };
        p.exists().then_some(p)
    }

    #[test]
    fn husky_bag_topics_and_order() {
        let Some(dir) = data_dir() else {
            eprintln!("skipped: data not found");
            return;
        };
        let bag = open(&dir.join("robot_localization/test1.bag")).unwrap();
        let topics = bag.topics();
        let count = |t: &str| topics.iter().find(|x| x.0 == t).map(|x| x.2);
        // counts from the data README
        assert_eq!(count("/husky_velocity_controller/odom"), Some(3952));
        assert_eq!(count("/imu/data"), Some(11865));
        assert_eq!(count("/fix"), Some(989));
        let mut last = i64::MIN;
        let mut n_odom = 0;
        let mut n_imu = 0;
        for r in bag.records() {
            let r = r.unwrap();
            assert!(r.log_time_ns >= last);
            last = r.log_time_ns;
            match r.msg {
                Message::Odometry(_) => n_odom += 1,
                Message::Imu(ref m) => {
                    assert_eq!(m.header.frame_id, "imu_link");
                    n_imu += 1
                }
                _ => {}
            }
        }
        assert_eq!((n_odom, n_imu), (3952, 11865));
    }
}

/// The container parser against the `rosbag` crate (which reckon used before), on the Husky
/// bag and on small bags built here (every compression), and on corrupt bags.
#[cfg(test)]
mod container_tests {
    use super::*;
    use std::io::Write;

    fn field(name: &str, value: &[u8]) -> Vec<u8> {
        let mut f = ((name.len() + 1 + value.len()) as u32)
            .to_le_bytes()
            .to_vec();
        f.extend_from_slice(name.as_bytes());
        f.push(b'=');
        f.extend_from_slice(value);
        f
    }

    fn record(fields: &[(&str, &[u8])], data: &[u8]) -> Vec<u8> {
        let header: Vec<u8> = fields.iter().flat_map(|(n, v)| field(n, v)).collect();
        let mut r = (header.len() as u32).to_le_bytes().to_vec();
        r.extend(header);
        r.extend_from_slice(&(data.len() as u32).to_le_bytes());
        r.extend_from_slice(data);
        r
    }

    fn time(ns: u64) -> [u8; 8] {
        let mut t = [0u8; 8];
        t[..4].copy_from_slice(&((ns / 1_000_000_000) as u32).to_le_bytes());
        t[4..].copy_from_slice(&((ns % 1_000_000_000) as u32).to_le_bytes());
        t
    }

    fn connection(id: u32, topic: &str, tp: &str) -> Vec<u8> {
        let data: Vec<u8> = [
            field("topic", topic.as_bytes()),
            field("type", tp.as_bytes()),
            field("md5sum", b"0123456789abcdef0123456789abcdef"),
            field("message_definition", b"float64 x\n"),
        ]
        .concat();
        record(
            &[
                ("op", &[7]),
                ("conn", &id.to_le_bytes()),
                ("topic", topic.as_bytes()),
            ],
            &data,
        )
    }

    fn compress(compression: &str, data: &[u8]) -> Vec<u8> {
        match compression {
            "bz2" => {
                let mut e = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::default());
                e.write_all(data).unwrap();
                e.finish().unwrap()
            }
            "lz4" => {
                let mut e = lz4::EncoderBuilder::new().build(Vec::new()).unwrap();
                e.write_all(data).unwrap();
                let (v, r) = e.finish();
                r.unwrap();
                v
            }
            _ => data.to_vec(),
        }
    }

    /// A bag with connections 0 (`/twist`, Twist), 1 (`/other`, an unknown type), messages
    /// `(conn, time ns, payload)` two per chunk, in the given compression.
    fn bag(compression: &str, msgs: &[(u32, u64, Vec<u8>)]) -> Vec<u8> {
        let conns = [
            connection(0, "/twist", "geometry_msgs/Twist"),
            connection(1, "/other", "std_msgs/String"),
        ];
        let mut chunks = Vec::new();
        let mut infos = Vec::new();
        let bag_header = |index_pos: u64| {
            let mut h = record(
                &[
                    ("op", &[3]),
                    ("index_pos", &index_pos.to_le_bytes()),
                    ("conn_count", &2u32.to_le_bytes()),
                    (
                        "chunk_count",
                        &(msgs.len().div_ceil(2) as u32).to_le_bytes(),
                    ),
                ],
                &[b' '; 100],
            );
            let mut b = container::MAGIC.to_vec();
            b.append(&mut h);
            b
        };
        let start = bag_header(0).len();
        for group in msgs.chunks(2) {
            let mut content: Vec<u8> = conns.concat();
            for (conn, t, payload) in group {
                content.extend(record(
                    &[
                        ("op", &[2]),
                        ("conn", &conn.to_le_bytes()),
                        ("time", &time(*t)),
                    ],
                    payload,
                ));
            }
            let chunk_pos = (start + chunks.len()) as u64;
            chunks.extend(record(
                &[
                    ("op", &[5]),
                    ("compression", compression.as_bytes()),
                    ("size", &(content.len() as u32).to_le_bytes()),
                ],
                &compress(compression, &content),
            ));
            for conn in [0u32, 1] {
                let n = group.iter().filter(|m| m.0 == conn).count() as u32;
                chunks.extend(record(
                    &[
                        ("op", &[4]),
                        ("ver", &1u32.to_le_bytes()),
                        ("conn", &conn.to_le_bytes()),
                        ("count", &n.to_le_bytes()),
                    ],
                    &vec![0u8; 12 * n as usize],
                ));
            }
            let (t0, t1) = (group[0].1, group[group.len() - 1].1);
            let entries: Vec<u8> = [0u32, 1]
                .iter()
                .flat_map(|c| {
                    let n = group.iter().filter(|m| m.0 == *c).count() as u32;
                    [c.to_le_bytes(), n.to_le_bytes()].concat()
                })
                .collect();
            infos.extend(record(
                &[
                    ("op", &[6]),
                    ("ver", &1u32.to_le_bytes()),
                    ("chunk_pos", &chunk_pos.to_le_bytes()),
                    ("start_time", &time(t0.min(t1))),
                    ("end_time", &time(t0.max(t1))),
                    ("count", &2u32.to_le_bytes()),
                ],
                &entries,
            ));
        }
        let mut b = bag_header((start + chunks.len()) as u64);
        b.extend(chunks);
        b.extend(conns.concat());
        b.extend(infos);
        b
    }

    fn twist(v: f64) -> Vec<u8> {
        (0..6).flat_map(|i| (v + i as f64).to_le_bytes()).collect()
    }

    /// `(topic, log time, message)` of every known message as the `rosbag` crate reads the
    /// file, in log-time order (ties: file order).
    fn with_rosbag_crate(path: &Path) -> Vec<String> {
        let bag = rosbag::RosBag::new(path).unwrap();
        let mut conns = HashMap::new();
        for r in bag.index_records() {
            if let rosbag::IndexRecord::Connection(c) = r.unwrap() {
                conns.insert(c.id, (c.topic.to_string(), c.tp.to_string()));
            }
        }
        let mut out = Vec::new();
        for r in bag.chunk_records() {
            let rosbag::ChunkRecord::Chunk(chunk) = r.unwrap() else {
                continue;
            };
            for m in chunk.messages() {
                if let rosbag::MessageRecord::MessageData(d) = m.unwrap() {
                    let (topic, tp) = &conns[&d.conn_id];
                    if let Some(msg) = decode(tp, d.data).unwrap() {
                        out.push((d.time, format!("{topic} {} {msg:?}", d.time)));
                    }
                }
            }
        }
        out.sort_by_key(|(t, _)| *t);
        out.into_iter().map(|(_, s)| s).collect()
    }

    fn with_reckon(bag: &BagReader) -> Vec<String> {
        bag.records()
            .map(|r| {
                let r = r.unwrap();
                format!("{} {} {:?}", r.topic, r.log_time_ns, r.msg)
            })
            .collect()
    }

    fn tmp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("reckon-ros1-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    #[test]
    fn built_bags_read_as_the_rosbag_crate_reads_them() {
        let msgs = vec![
            (0, 3_000_000_001, twist(1.0)),
            (1, 3_000_000_002, b"\x01\0\0\0a".to_vec()),
            (0, 2_000_000_000, twist(2.0)),
            (0, 5_500_000_000, twist(3.0)),
            (0, 4_000_000_000, twist(4.0)),
        ];
        for compression in ["none", "bz2", "lz4"] {
            let bytes = bag(compression, &msgs);
            let p = tmp(&format!("built-{compression}.bag"));
            std::fs::write(&p, &bytes).unwrap();
            let want = with_rosbag_crate(&p);
            assert_eq!(want.len(), 4, "{compression}");
            let mem = BagReader::from_bytes(&p, bytes).unwrap();
            assert_eq!(with_reckon(&mem), want, "{compression}");
            assert_eq!(with_reckon(&open(&p).unwrap()), want, "{compression}");
            assert_eq!(
                mem.topics(),
                vec![
                    ("/other".into(), "std_msgs/String".into(), 1),
                    ("/twist".into(), "geometry_msgs/Twist".into(), 4)
                ]
            );
        }
    }

    #[test]
    fn husky_bag_reads_as_the_rosbag_crate_reads_it() {
        let Some(dir) = tests::data_dir() else {
            eprintln!("skipped: data not found");
            return;
        };
        let p = dir.join("robot_localization/test1.bag");
        let want = with_rosbag_crate(&p);
        let from_file = with_reckon(&open(&p).unwrap());
        assert_eq!(from_file.len(), want.len());
        assert!(from_file == want, "records differ from the rosbag crate's");
        let mem = BagReader::from_bytes(&p, std::fs::read(&p).unwrap()).unwrap();
        assert!(with_reckon(&mem) == want);
    }

    /// Every cut and many single-byte changes of a built bag: errors, never a panic.
    #[test]
    fn corrupt_bags_are_errors_not_panics() {
        let msgs = vec![(0, 1_000, twist(1.0)), (1, 2_000, b"\0\0\0\0".to_vec())];
        for compression in ["none", "bz2", "lz4"] {
            let bytes = bag(compression, &msgs);
            let read = |b: Vec<u8>| {
                if let Ok(r) = BagReader::from_bytes(Path::new("x.bag"), b) {
                    let _ = r.topics();
                    r.records().take_while(|r| r.is_ok()).count();
                }
            };
            for cut in 0..bytes.len() {
                read(bytes[..cut].to_vec());
            }
            for at in 0..bytes.len() {
                for v in [0u8, 0xff, bytes[at] ^ 1] {
                    let mut b = bytes.clone();
                    b[at] = v;
                    read(b);
                }
            }
        }
    }
}
