//! ROS 1 `.bag` reader (format 2.0; chunks uncompressed, bz2 or lz4) decoding to
//! [`reckon_core::Record`]s.
//!
//! The container is parsed by the `rosbag` crate (memory-mapped); message payloads are decoded
//! here by hand from the ROS 1 serialisation (little-endian, strings and variable arrays prefixed
//! by a `u32` length, `time` = `u32` sec + `u32` nsec, fixed arrays without prefix).
//!
//! Records come out in log-time (bag record time) order while streaming: only the chunks whose
//! time ranges overlap are held decoded at once, so memory does not grow with the bag's length.
//! Message types reckon does not understand are skipped (they still appear in
//! [`BagReader::topics`]).

use crate::error::IoError;
use nalgebra::{Matrix3, Matrix6, Quaternion, Vector3};
use reckon_core::msg::{
    Header, Imu, JointState, Message, NavSatFix, Odometry, Pose, PoseStamped, PoseWithCovariance,
    PoseWithCovarianceStamped, Record, TransformStamped, Twist, TwistStamped, TwistWithCovariance,
    TwistWithCovarianceStamped,
};
use rosbag::{ChunkRecord, IndexRecord, MessageRecord, RosBag};
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::path::{Path, PathBuf};

/// One connection (topic + type) of a bag.
#[derive(Debug, Clone)]
struct Connection {
    topic: String,
    ros_type: String,
}

/// An open ROS 1 bag.
pub struct BagReader {
    path: PathBuf,
    bag: RosBag,
    connections: HashMap<u32, Connection>,
    /// Message count per connection id (from the chunk index).
    counts: HashMap<u32, u64>,
    /// Start times of the chunks in file order (ns).
    chunk_starts: Vec<u64>,
}

/// Opens a ROS 1 bag and reads its index (connections, chunk time ranges, counts).
pub fn open(path: &Path) -> Result<BagReader, IoError> {
    // The `rosbag` crate indexes into the header without bounds checks: a truncated or
    // unindexed file must be refused before it gets there.
    crate::recording::check_ros1_header(path)?;
    let bag = RosBag::new(path).map_err(|source| IoError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let fmt_err = |what: String| IoError::Format {
        path: path.to_path_buf(),
        what,
    };
    let mut connections = HashMap::new();
    let mut counts: HashMap<u32, u64> = HashMap::new();
    let mut chunks: Vec<(u64, u64)> = Vec::new();
    for rec in bag.index_records() {
        match rec.map_err(|e| fmt_err(format!("bad index record: {e}")))? {
            IndexRecord::Connection(c) => {
                connections.insert(
                    c.id,
                    Connection {
                        topic: c.topic.to_string(),
                        ros_type: c.tp.to_string(),
                    },
                );
            }
            IndexRecord::ChunkInfo(ci) => {
                chunks.push((ci.chunk_pos, ci.start_time));
                for e in ci.entries() {
                    *counts.entry(e.conn_id).or_insert(0) += u64::from(e.count);
                }
            }
            IndexRecord::IndexData(_) => {}
        }
    }
    chunks.sort_unstable();
    Ok(BagReader {
        path: path.to_path_buf(),
        bag,
        connections,
        counts,
        chunk_starts: chunks.into_iter().map(|(_, s)| s).collect(),
    })
}

impl BagReader {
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
            chunks: self.bag.chunk_records(),
            chunk_index: 0,
            safe_before,
            heap: BinaryHeap::new(),
            seq: 0,
            msg_index: HashMap::new(),
            done: false,
            failed: false,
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
    chunks: rosbag::ChunkRecordsIterator<'a>,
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
    fn format_err(&self, what: String) -> IoError {
        IoError::Format {
            path: self.reader.path.clone(),
            what,
        }
    }

    /// Decodes the next chunk into the heap. Returns false when no chunk is left.
    fn load_chunk(&mut self) -> Result<bool, IoError> {
        loop {
            let Some(rec) = self.chunks.next() else {
                return Ok(false);
            };
            let rec = rec.map_err(|e| self.format_err(format!("bad chunk record: {e}")))?;
            let ChunkRecord::Chunk(chunk) = rec else {
                continue;
            };
            self.chunk_index += 1;
            for m in chunk.messages() {
                let m = m.map_err(|e| {
                    self.format_err(format!("chunk {}: bad record: {e}", self.chunk_index))
                })?;
                let MessageRecord::MessageData(d) = m else {
                    continue;
                };
                let Some(conn) = self.reader.connections.get(&d.conn_id) else {
                    return Err(self.format_err(format!(
                        "chunk {}: message on unknown connection {}",
                        self.chunk_index, d.conn_id
                    )));
                };
                let idx = self.msg_index.entry(d.conn_id).or_insert(0);
                let index = *idx;
                *idx += 1;
                let decoded = decode(&conn.ros_type, d.data).map_err(|what| IoError::Decode {
                    path: self.reader.path.clone(),
                    topic: conn.topic.clone(),
                    index,
                    what,
                })?;
                if let Some(msg) = decoded {
                    let record = Record {
                        topic: conn.topic.clone(),
                        log_time_ns: i64::try_from(d.time).unwrap_or(i64::MAX),
                        msg,
                    };
                    self.heap.push(Reverse(Pending {
                        time: d.time,
                        seq: self.seq,
                        record,
                    }));
                    self.seq += 1;
                }
            }
            return Ok(true);
        }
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

/// Little-endian ROS 1 deserialiser over one message payload.
struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.data.len())
            .ok_or_else(|| {
                format!(
                    "truncated at byte {} (needed {n} more, {} left)",
                    self.pos,
                    self.data.len() - self.pos
                )
            })?;
        let s = &self.data[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take(1)?[0])
    }
    fn u16(&mut self) -> Result<u16, String> {
        let b = self.take(2)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    fn u32(&mut self) -> Result<u32, String> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn f64(&mut self) -> Result<f64, String> {
        let b = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(f64::from_le_bytes(a))
    }
    fn string(&mut self) -> Result<String, String> {
        let n = self.u32()? as usize;
        let at = self.pos;
        let b = self.take(n)?;
        String::from_utf8(b.to_vec()).map_err(|_| format!("string at byte {at} is not UTF-8"))
    }
    fn time_ns(&mut self) -> Result<i64, String> {
        let s = i64::from(self.u32()?);
        let ns = self.u32()?;
        Ok(reckon_core::time::sec_nsec_to_ns(s, ns))
    }
    fn header(&mut self) -> Result<Header, String> {
        let _seq = self.u32()?;
        let stamp_ns = self.time_ns()?;
        let frame_id = self.string()?;
        Ok(Header { stamp_ns, frame_id })
    }
    fn vec3(&mut self) -> Result<Vector3<f64>, String> {
        Ok(Vector3::new(self.f64()?, self.f64()?, self.f64()?))
    }
    fn quat(&mut self) -> Result<Quaternion<f64>, String> {
        let (x, y, z, w) = (self.f64()?, self.f64()?, self.f64()?, self.f64()?);
        Ok(Quaternion::new(w, x, y, z))
    }
    fn mat3(&mut self) -> Result<Matrix3<f64>, String> {
        let mut a = [0.0; 9];
        for v in &mut a {
            *v = self.f64()?;
        }
        Ok(Matrix3::from_row_slice(&a))
    }
    fn mat6(&mut self) -> Result<Matrix6<f64>, String> {
        let mut a = [0.0; 36];
        for v in &mut a {
            *v = self.f64()?;
        }
        Ok(Matrix6::from_row_slice(&a))
    }
    fn f64_seq(&mut self) -> Result<Vec<f64>, String> {
        let n = self.u32()? as usize;
        if n.saturating_mul(8) > self.data.len() - self.pos {
            return Err(format!(
                "array length {n} at byte {} exceeds message",
                self.pos
            ));
        }
        (0..n).map(|_| self.f64()).collect()
    }
    fn pose(&mut self) -> Result<Pose, String> {
        Ok(Pose {
            position: self.vec3()?,
            orientation: self.quat()?,
        })
    }
    fn twist(&mut self) -> Result<Twist, String> {
        Ok(Twist {
            linear: self.vec3()?,
            angular: self.vec3()?,
        })
    }
    fn pose_cov(&mut self) -> Result<PoseWithCovariance, String> {
        Ok(PoseWithCovariance {
            pose: self.pose()?,
            covariance: self.mat6()?,
        })
    }
    fn twist_cov(&mut self) -> Result<TwistWithCovariance, String> {
        Ok(TwistWithCovariance {
            twist: self.twist()?,
            covariance: self.mat6()?,
        })
    }
}

/// Decodes one payload of ROS 1 type `ros_type`; `Ok(None)` for types reckon does not read.
fn decode(ros_type: &str, data: &[u8]) -> Result<Option<Message>, String> {
    let mut r = Reader { data, pos: 0 };
    let msg = match ros_type {
        "nav_msgs/Odometry" => Message::Odometry(Odometry {
            header: r.header()?,
            child_frame_id: r.string()?,
            pose: r.pose_cov()?,
            twist: r.twist_cov()?,
        }),
        "sensor_msgs/Imu" => Message::Imu(Imu {
            header: r.header()?,
            orientation: r.quat()?,
            orientation_covariance: r.mat3()?,
            angular_velocity: r.vec3()?,
            angular_velocity_covariance: r.mat3()?,
            linear_acceleration: r.vec3()?,
            linear_acceleration_covariance: r.mat3()?,
        }),
        "sensor_msgs/NavSatFix" => {
            let header = r.header()?;
            let status = r.u8()? as i8;
            let service = r.u16()?;
            Message::NavSatFix(NavSatFix {
                header,
                status,
                service,
                latitude: r.f64()?,
                longitude: r.f64()?,
                altitude: r.f64()?,
                position_covariance: r.mat3()?,
                position_covariance_type: r.u8()?,
            })
        }
        "geometry_msgs/TwistWithCovarianceStamped" => {
            Message::TwistWithCovarianceStamped(TwistWithCovarianceStamped {
                header: r.header()?,
                twist: r.twist_cov()?,
            })
        }
        "geometry_msgs/PoseWithCovarianceStamped" => {
            Message::PoseWithCovarianceStamped(PoseWithCovarianceStamped {
                header: r.header()?,
                pose: r.pose_cov()?,
            })
        }
        "geometry_msgs/PoseStamped" => Message::PoseStamped(PoseStamped {
            header: r.header()?,
            pose: r.pose()?,
        }),
        "geometry_msgs/TwistStamped" => Message::TwistStamped(TwistStamped {
            header: r.header()?,
            twist: r.twist()?,
        }),
        "geometry_msgs/Twist" => Message::Twist(r.twist()?),
        "sensor_msgs/JointState" => {
            let header = r.header()?;
            let n = r.u32()? as usize;
            if n > data.len() {
                return Err(format!("name array length {n} exceeds message"));
            }
            let name = (0..n).map(|_| r.string()).collect::<Result<Vec<_>, _>>()?;
            Message::JointState(JointState {
                header,
                name,
                position: r.f64_seq()?,
                velocity: r.f64_seq()?,
                effort: r.f64_seq()?,
            })
        }
        "tf2_msgs/TFMessage" | "tf/tfMessage" => {
            let n = r.u32()? as usize;
            if n > data.len() {
                return Err(format!("transform array length {n} exceeds message"));
            }
            let mut v = Vec::with_capacity(n);
            for _ in 0..n {
                v.push(TransformStamped {
                    header: r.header()?,
                    child_frame_id: r.string()?,
                    translation: r.vec3()?,
                    rotation: r.quat()?,
                });
            }
            Message::Tf(v)
        }
        _ => return Ok(None),
    };
    if r.pos != data.len() {
        return Err(format!(
            "{ros_type}: {} trailing bytes after decoding {} of {}",
            data.len() - r.pos,
            r.pos,
            data.len()
        ));
    }
    Ok(Some(msg))
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert!(err.contains("truncated at byte"), "{err}");
    }

    #[test]
    fn unknown_types_are_skipped() {
        assert!(
            decode("std_msgs/String", &[1, 0, 0, 0, b'a'])
                .unwrap()
                .is_none()
        );
    }

    fn data_dir() -> Option<PathBuf> {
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
