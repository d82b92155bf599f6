//! ROS 2 CDR encoding and decoding of the message types in [`reckon_core::msg`], and their
//! `ros2msg` schema texts.
//!
//! This module owns the wire format of ROS 2 messages as `rmw` (Fast-CDR, "classic" CDR / XCDR1)
//! writes them and as MCAP files with message encoding `cdr` store them:
//!
//! - a 4-byte encapsulation header: `00 01` (CDR, little-endian) followed by two option bytes
//!   `00 00`; big-endian payloads (`00 00`) are decoded too;
//! - then the body, where every primitive of size *n* (1, 2, 4, 8 bytes) starts at an offset that
//!   is a multiple of *n* counted from the **start of the body** (the byte after the header);
//! - `string`: `uint32` length including the terminating NUL, the bytes, the NUL;
//! - unbounded sequences `T[]`: `uint32` element count, then the elements;
//! - fixed arrays `T[N]`: the N elements with no count;
//! - nested messages: their fields in order, with no padding of their own beyond the above;
//! - `builtin_interfaces/Time`: `int32 sec`, `uint32 nanosec`.
//!
//! Covariances are row-major on the wire (`wire[i·n + j] = M[(i, j)]`), nalgebra matrices are
//! column-major in memory, so the codec indexes explicitly. Stamps convert between `i64`
//! nanoseconds and (`sec`, `nanosec`) with floor division, so negative stamps keep
//! `0 ≤ nanosec < 10⁹` as ROS requires.
//!
//! The field order of each message is decoded once, in [`crate::decode`], for every wire
//! format; this module owns the CDR side: [`CdrReader`] implements [`Wire`] (alignment,
//! byte order, length limits, the `nanosec < 10⁹` check, trailing bytes).
//!
//! Decoding never panics: a short or malformed buffer gives a [`CdrError`] with the byte offset
//! (counted from the start of the whole payload, header included). Non-finite floats are passed
//! through unchanged; consumers decide what to skip.
//!
//! Schema texts ([`schema_text`]) follow what rosbag2 stores in MCAP: the type's own `.msg`
//! definition, then each dependency once, each preceded by a line of 80 `=` and a line
//! `MSG: pkg/Type`. The definitions are written from the ROS 2 interface definitions (field
//! types, names, order, constants and defaults), without their comments.

use crate::decode::Wire;
use nalgebra::{Matrix3, Matrix6, Quaternion, Vector3};
use reckon_core::msg::{
    Header, Message, Pose, PoseWithCovariance, TransformStamped, Twist, TwistWithCovariance,
};

/// The encapsulation header of a little-endian CDR payload.
pub const ENCAPSULATION_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Why a payload could not be decoded, and where (byte offset in the payload).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("byte {offset}: {what}")]
pub struct CdrError {
    pub offset: usize,
    pub what: String,
}

// ---------------------------------------------------------------------------------------------
// Writer

/// Appends CDR-encoded primitives to a buffer that starts with the encapsulation header.
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// A new little-endian payload holding only the encapsulation header.
    pub fn new() -> Self {
        Self::with_buffer(Vec::with_capacity(512))
    }

    /// Reuses `buf` (cleared) as the payload storage.
    pub fn with_buffer(mut buf: Vec<u8>) -> Self {
        buf.clear();
        buf.extend_from_slice(&ENCAPSULATION_LE);
        Self { buf }
    }

    /// The finished payload (header + body).
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }

    /// The payload so far.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf
    }

    fn align(&mut self, n: usize) {
        let body_len = self.buf.len() - 4;
        let pad = (n - body_len % n) % n;
        self.buf.extend(std::iter::repeat_n(0u8, pad));
    }

    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    pub fn i8(&mut self, v: i8) {
        self.buf.push(v as u8);
    }
    pub fn u16(&mut self, v: u16) {
        self.align(2);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A `string`: length with NUL, bytes, NUL.
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    /// Fixed-size `float64[N]`, no count.
    pub fn f64_array(&mut self, v: &[f64]) {
        self.align(8);
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }
    /// Unbounded `float64[]`: count, then elements (aligned to 8 only when non-empty).
    pub fn f64_seq(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        if !v.is_empty() {
            self.f64_array(v);
        }
    }
    /// Unbounded `string[]`.
    pub fn string_seq(&mut self, v: &[String]) {
        self.u32(v.len() as u32);
        for s in v {
            self.string(s);
        }
    }

    fn header(&mut self, h: &Header) {
        let (sec, nanosec) = split_stamp(h.stamp_ns);
        self.i32(sec);
        self.u32(nanosec);
        self.string(&h.frame_id);
    }
    fn vec3(&mut self, v: &Vector3<f64>) {
        self.f64(v.x);
        self.f64(v.y);
        self.f64(v.z);
    }
    fn quat(&mut self, q: &Quaternion<f64>) {
        self.f64(q.i);
        self.f64(q.j);
        self.f64(q.k);
        self.f64(q.w);
    }
    fn mat3(&mut self, m: &Matrix3<f64>) {
        self.align(8);
        for i in 0..3 {
            for j in 0..3 {
                self.buf.extend_from_slice(&m[(i, j)].to_le_bytes());
            }
        }
    }
    fn mat6(&mut self, m: &Matrix6<f64>) {
        self.align(8);
        for i in 0..6 {
            for j in 0..6 {
                self.buf.extend_from_slice(&m[(i, j)].to_le_bytes());
            }
        }
    }
    fn pose(&mut self, p: &Pose) {
        self.vec3(&p.position);
        self.quat(&p.orientation);
    }
    fn twist(&mut self, t: &Twist) {
        self.vec3(&t.linear);
        self.vec3(&t.angular);
    }
    fn pose_cov(&mut self, p: &PoseWithCovariance) {
        self.pose(&p.pose);
        self.mat6(&p.covariance);
    }
    fn twist_cov(&mut self, t: &TwistWithCovariance) {
        self.twist(&t.twist);
        self.mat6(&t.covariance);
    }
    fn transform_stamped(&mut self, t: &TransformStamped) {
        self.header(&t.header);
        self.string(&t.child_frame_id);
        self.vec3(&t.translation);
        self.quat(&t.rotation);
    }

    /// Appends the body of `msg` (fields in ROS 2 order).
    pub fn message(&mut self, msg: &Message) {
        match msg {
            Message::Imu(m) => {
                self.header(&m.header);
                self.quat(&m.orientation);
                self.mat3(&m.orientation_covariance);
                self.vec3(&m.angular_velocity);
                self.mat3(&m.angular_velocity_covariance);
                self.vec3(&m.linear_acceleration);
                self.mat3(&m.linear_acceleration_covariance);
            }
            Message::Odometry(m) => {
                self.header(&m.header);
                self.string(&m.child_frame_id);
                self.pose_cov(&m.pose);
                self.twist_cov(&m.twist);
            }
            Message::JointState(m) => {
                self.header(&m.header);
                self.string_seq(&m.name);
                self.f64_seq(&m.position);
                self.f64_seq(&m.velocity);
                self.f64_seq(&m.effort);
            }
            Message::Twist(m) => self.twist(m),
            Message::TwistStamped(m) => {
                self.header(&m.header);
                self.twist(&m.twist);
            }
            Message::TwistWithCovarianceStamped(m) => {
                self.header(&m.header);
                self.twist_cov(&m.twist);
            }
            Message::PoseWithCovarianceStamped(m) => {
                self.header(&m.header);
                self.pose_cov(&m.pose);
            }
            Message::PoseStamped(m) => {
                self.header(&m.header);
                self.pose(&m.pose);
            }
            Message::NavSatFix(m) => {
                self.header(&m.header);
                self.i8(m.status);
                self.u16(m.service);
                self.f64(m.latitude);
                self.f64(m.longitude);
                self.f64(m.altitude);
                self.mat3(&m.position_covariance);
                self.u8(m.position_covariance_type);
            }
            Message::Tf(v) => {
                self.u32(v.len() as u32);
                for t in v {
                    self.transform_stamped(t);
                }
            }
        }
    }
}

/// Encodes `msg` as a complete little-endian CDR payload (header + body).
pub fn encode(msg: &Message) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.message(msg);
    w.into_bytes()
}

/// Encodes `msg` into `buf` (cleared first), reusing its allocation.
pub fn encode_into(msg: &Message, buf: &mut Vec<u8>) {
    let mut w = CdrWriter::with_buffer(std::mem::take(buf));
    w.message(msg);
    *buf = w.into_bytes();
}

/// Splits nanoseconds into ROS (`sec`, `nanosec`) with `0 ≤ nanosec < 10⁹`.
/// Seconds outside `i32` saturate (year 2038 problem of the ROS 2 `Time` type).
pub fn split_stamp(stamp_ns: i64) -> (i32, u32) {
    reckon_core::time::ns_to_sec_nsec(stamp_ns)
}

/// Joins ROS (`sec`, `nanosec`) into nanoseconds.
pub fn join_stamp(sec: i32, nanosec: u32) -> i64 {
    reckon_core::time::sec_nsec_to_ns(sec.into(), nanosec)
}

// ---------------------------------------------------------------------------------------------
// Reader

/// Reads CDR primitives from a payload (header included), checking every bound.
pub struct CdrReader<'a> {
    data: &'a [u8],
    pos: usize,
    little_endian: bool,
}

/// Longest sequence or string accepted, to refuse absurd lengths from corrupt data before
/// allocating (they are also checked against the remaining bytes).
const MAX_LEN: usize = 1 << 28;

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header and positions at the body.
    pub fn new(data: &'a [u8]) -> Result<Self, CdrError> {
        if data.len() < 4 {
            return Err(CdrError {
                offset: 0,
                what: format!(
                    "payload of {} bytes is shorter than the 4-byte CDR header",
                    data.len()
                ),
            });
        }
        let little_endian = match (data[0], data[1]) {
            (0x00, 0x01) => true,
            (0x00, 0x00) => false,
            (a, b) => {
                return Err(CdrError {
                    offset: 0,
                    what: format!(
                        "unsupported CDR encapsulation {a:02x} {b:02x} (expected 00 01 or 00 00)"
                    ),
                });
            }
        };
        Ok(Self {
            data,
            pos: 4,
            little_endian,
        })
    }

    /// Current offset in the payload.
    pub fn offset(&self) -> usize {
        self.pos
    }

    /// Bytes left after the current position.
    pub fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    fn err(&self, what: impl Into<String>) -> CdrError {
        CdrError {
            offset: self.pos,
            what: what.into(),
        }
    }

    fn align(&mut self, n: usize) -> Result<(), CdrError> {
        let body = self.pos - 4;
        let pad = (n - body % n) % n;
        if self.pos + pad > self.data.len() {
            return Err(self.err("payload ends inside alignment padding"));
        }
        self.pos += pad;
        Ok(())
    }

    fn take<const N: usize>(&mut self, what: &str) -> Result<[u8; N], CdrError> {
        self.align(N)?;
        let end = self.pos + N;
        let Some(bytes) = self.data.get(self.pos..end) else {
            return Err(self.err(format!(
                "payload ends while reading {what} ({N} bytes needed, {} left)",
                self.remaining()
            )));
        };
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        self.pos = end;
        Ok(out)
    }

    pub fn u8(&mut self) -> Result<u8, CdrError> {
        Ok(self.take::<1>("uint8")?[0])
    }
    pub fn i8(&mut self) -> Result<i8, CdrError> {
        Ok(self.take::<1>("int8")?[0] as i8)
    }
    pub fn u16(&mut self) -> Result<u16, CdrError> {
        let b = self.take::<2>("uint16")?;
        Ok(if self.little_endian {
            u16::from_le_bytes(b)
        } else {
            u16::from_be_bytes(b)
        })
    }
    pub fn u32(&mut self) -> Result<u32, CdrError> {
        let b = self.take::<4>("uint32")?;
        Ok(if self.little_endian {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }
    pub fn i32(&mut self) -> Result<i32, CdrError> {
        Ok(self.u32()? as i32)
    }
    pub fn f64(&mut self) -> Result<f64, CdrError> {
        let b = self.take::<8>("float64")?;
        Ok(if self.little_endian {
            f64::from_le_bytes(b)
        } else {
            f64::from_be_bytes(b)
        })
    }

    fn len(&mut self, what: &str, elem_size: usize) -> Result<usize, CdrError> {
        let at = self.pos;
        let n = self.u32()? as usize;
        if n > MAX_LEN || n.saturating_mul(elem_size) > self.remaining() {
            return Err(CdrError {
                offset: at,
                what: format!(
                    "{what} length {n} exceeds the {} bytes left in the payload",
                    self.remaining()
                ),
            });
        }
        Ok(n)
    }

    /// A `string` (length with NUL, bytes, NUL). Invalid UTF-8 is an error.
    pub fn string(&mut self) -> Result<String, CdrError> {
        let at = self.pos;
        let n = self.len("string", 1)?;
        if n == 0 {
            // Some writers encode an empty string as length 0 with no NUL.
            return Ok(String::new());
        }
        let bytes = &self.data[self.pos..self.pos + n];
        self.pos += n;
        // The last byte should be the NUL; accept a missing one as the string's last byte.
        let body = match bytes.split_last() {
            Some((0, body)) => body,
            _ => bytes,
        };
        match std::str::from_utf8(body) {
            Ok(s) => Ok(s.to_owned()),
            Err(e) => Err(CdrError {
                offset: at,
                what: format!("string is not UTF-8: {e}"),
            }),
        }
    }

    /// `float64[N]` into `out`.
    pub fn f64_array(&mut self, out: &mut [f64]) -> Result<(), CdrError> {
        for x in out.iter_mut() {
            *x = self.f64()?;
        }
        Ok(())
    }

    /// Unbounded `float64[]`.
    pub fn f64_seq(&mut self) -> Result<Vec<f64>, CdrError> {
        let n = self.len("float64[]", 8)?;
        let mut v = Vec::with_capacity(n);
        for _ in 0..n {
            v.push(self.f64()?);
        }
        Ok(v)
    }

    /// Unbounded `string[]`.
    pub fn string_seq(&mut self) -> Result<Vec<String>, CdrError> {
        let n = self.len("string[]", 4)?;
        let mut v = Vec::with_capacity(n);
        for _ in 0..n {
            v.push(self.string()?);
        }
        Ok(v)
    }
}

impl Wire for CdrReader<'_> {
    type Error = CdrError;

    fn u8(&mut self, _field: &'static str) -> Result<u8, CdrError> {
        CdrReader::u8(self)
    }
    fn i8(&mut self, _field: &'static str) -> Result<i8, CdrError> {
        CdrReader::i8(self)
    }
    fn u16(&mut self, _field: &'static str) -> Result<u16, CdrError> {
        CdrReader::u16(self)
    }
    fn f64(&mut self, _field: &'static str) -> Result<f64, CdrError> {
        CdrReader::f64(self)
    }
    fn f64s<const N: usize>(&mut self, _field: &'static str) -> Result<[f64; N], CdrError> {
        let start = self.pos;
        let pad = (8 - (start - 4) % 8) % 8;
        let Some(bytes) = self.data.get(start + pad..start + pad + 8 * N) else {
            // cut off somewhere inside: the element-wise reads name where
            let mut out = [0.0; N];
            for v in &mut out {
                *v = CdrReader::f64(self)?;
            }
            return Ok(out);
        };
        let mut out = [0.0; N];
        for (v, b) in out.iter_mut().zip(bytes.chunks_exact(8)) {
            let b: [u8; 8] = b.try_into().expect("8-byte chunk");
            *v = if self.little_endian {
                f64::from_le_bytes(b)
            } else {
                f64::from_be_bytes(b)
            };
        }
        self.pos = start + pad + 8 * N;
        Ok(out)
    }
    fn string(&mut self, _field: &'static str) -> Result<String, CdrError> {
        CdrReader::string(self)
    }
    fn seq_len(&mut self, field: &'static str, min_elem: usize) -> Result<usize, CdrError> {
        self.len(field, min_elem)
    }
    /// `builtin_interfaces/Time`: `int32 sec`, `uint32 nanosec` below 10⁹.
    fn stamp(&mut self, field: &'static str) -> Result<i64, CdrError> {
        let sec = self.i32()?;
        let nanosec = self.u32()?;
        if i64::from(nanosec) >= reckon_core::time::NS_PER_S {
            // ROS requires 0 ≤ nanosec < 10⁹; accepting more would give stamps (past
            // 2038 near i32::MAX) that no Time can hold when written back
            return Err(self.err(format!(
                "{field}.nanosec {nanosec}: must be below 10⁹ (builtin_interfaces/Time)"
            )));
        }
        Ok(join_stamp(sec, nanosec))
    }
    /// Trailing bytes after the last field are accepted (DDS may pad to a multiple of 4), but
    /// more than 8 mean the payload is not of this type.
    fn finish(&mut self, type_name: &str) -> Result<(), CdrError> {
        if self.remaining() > 8 {
            return Err(self.err(format!(
                "{} bytes left after the last field of {type_name}: the payload is not this type",
                self.remaining(),
            )));
        }
        Ok(())
    }
}

pub use reckon_core::msg::MsgKind;

/// Decodes a complete CDR payload (header + body) of type `kind`.
///
/// Trailing bytes after the last field are accepted (DDS may pad to a multiple of 4), but more
/// than 8 trailing bytes mean the payload is not of this type and are an error.
pub fn decode(kind: MsgKind, data: &[u8]) -> Result<Message, CdrError> {
    let mut r = CdrReader::new(data)?;
    crate::decode::message(&mut r, kind, kind.ros2_type())
}

// ---------------------------------------------------------------------------------------------
// Schemas

const TIME: &str = "int32 sec\nuint32 nanosec\n";
const HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const VECTOR3: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const POINT: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const POSE: &str = "Point position\nQuaternion orientation\n";
const TWIST: &str = "Vector3 linear\nVector3 angular\n";
const POSE_COV: &str = "Pose pose\nfloat64[36] covariance\n";
const TWIST_COV: &str = "Twist twist\nfloat64[36] covariance\n";
const TRANSFORM: &str = "Vector3 translation\nQuaternion rotation\n";
const TRANSFORM_STAMPED: &str =
    "std_msgs/Header header\nstring child_frame_id\nTransform transform\n";
const NAVSAT_STATUS: &str = "int8 STATUS_UNKNOWN = -2\n\
int8 STATUS_NO_FIX =  -1\n\
int8 STATUS_FIX =      0\n\
int8 STATUS_SBAS_FIX = 1\n\
int8 STATUS_GBAS_FIX = 2\n\
int8 status -2\n\
uint16 SERVICE_GPS =     1\n\
uint16 SERVICE_GLONASS = 2\n\
uint16 SERVICE_COMPASS = 4\n\
uint16 SERVICE_GALILEO = 8\n\
uint16 service\n";

const IMU: &str = "std_msgs/Header header\n\
geometry_msgs/Quaternion orientation\n\
float64[9] orientation_covariance\n\
geometry_msgs/Vector3 angular_velocity\n\
float64[9] angular_velocity_covariance\n\
geometry_msgs/Vector3 linear_acceleration\n\
float64[9] linear_acceleration_covariance\n";
const ODOMETRY: &str = "std_msgs/Header header\n\
string child_frame_id\n\
geometry_msgs/PoseWithCovariance pose\n\
geometry_msgs/TwistWithCovariance twist\n";
const JOINT_STATE: &str = "std_msgs/Header header\n\
string[] name\n\
float64[] position\n\
float64[] velocity\n\
float64[] effort\n";
const TWIST_STAMPED: &str = "std_msgs/Header header\nTwist twist\n";
const TWIST_COV_STAMPED: &str = "std_msgs/Header header\nTwistWithCovariance twist\n";
const POSE_COV_STAMPED: &str = "std_msgs/Header header\nPoseWithCovariance pose\n";
const POSE_STAMPED: &str = "std_msgs/Header header\nPose pose\n";
const NAVSAT_FIX: &str = "uint8 COVARIANCE_TYPE_UNKNOWN = 0\n\
uint8 COVARIANCE_TYPE_APPROXIMATED = 1\n\
uint8 COVARIANCE_TYPE_DIAGONAL_KNOWN = 2\n\
uint8 COVARIANCE_TYPE_KNOWN = 3\n\
std_msgs/Header header\n\
NavSatStatus status\n\
float64 latitude\n\
float64 longitude\n\
float64 altitude\n\
float64[9] position_covariance\n\
uint8 position_covariance_type\n";
const TF_MESSAGE: &str = "geometry_msgs/TransformStamped[] transforms\n";

/// The `.msg` text of one (dependency) type, by `pkg/Type`.
fn definition(name: &str) -> &'static str {
    match name {
        "builtin_interfaces/Time" => TIME,
        "std_msgs/Header" => HEADER,
        "geometry_msgs/Vector3" => VECTOR3,
        "geometry_msgs/Point" => POINT,
        "geometry_msgs/Quaternion" => QUATERNION,
        "geometry_msgs/Pose" => POSE,
        "geometry_msgs/Twist" => TWIST,
        "geometry_msgs/PoseWithCovariance" => POSE_COV,
        "geometry_msgs/TwistWithCovariance" => TWIST_COV,
        "geometry_msgs/Transform" => TRANSFORM,
        "geometry_msgs/TransformStamped" => TRANSFORM_STAMPED,
        "sensor_msgs/NavSatStatus" => NAVSAT_STATUS,
        _ => "",
    }
}

/// The full `ros2msg` schema text of `kind`: its definition, then each dependency (depth-first,
/// each once) after a line of 80 `=` and `MSG: pkg/Type`.
pub fn schema_text(kind: MsgKind) -> String {
    let (main, deps): (&str, &[&str]) = match kind {
        MsgKind::Imu => (
            IMU,
            &[
                "std_msgs/Header",
                "builtin_interfaces/Time",
                "geometry_msgs/Quaternion",
                "geometry_msgs/Vector3",
            ],
        ),
        MsgKind::Odometry => (
            ODOMETRY,
            &[
                "std_msgs/Header",
                "builtin_interfaces/Time",
                "geometry_msgs/PoseWithCovariance",
                "geometry_msgs/Pose",
                "geometry_msgs/Point",
                "geometry_msgs/Quaternion",
                "geometry_msgs/TwistWithCovariance",
                "geometry_msgs/Twist",
                "geometry_msgs/Vector3",
            ],
        ),
        MsgKind::JointState => (JOINT_STATE, &["std_msgs/Header", "builtin_interfaces/Time"]),
        MsgKind::Twist => (TWIST, &["geometry_msgs/Vector3"]),
        MsgKind::TwistStamped => (
            TWIST_STAMPED,
            &[
                "std_msgs/Header",
                "builtin_interfaces/Time",
                "geometry_msgs/Twist",
                "geometry_msgs/Vector3",
            ],
        ),
        MsgKind::TwistWithCovarianceStamped => (
            TWIST_COV_STAMPED,
            &[
                "std_msgs/Header",
                "builtin_interfaces/Time",
                "geometry_msgs/TwistWithCovariance",
                "geometry_msgs/Twist",
                "geometry_msgs/Vector3",
            ],
        ),
        MsgKind::PoseWithCovarianceStamped => (
            POSE_COV_STAMPED,
            &[
                "std_msgs/Header",
                "builtin_interfaces/Time",
                "geometry_msgs/PoseWithCovariance",
                "geometry_msgs/Pose",
                "geometry_msgs/Point",
                "geometry_msgs/Quaternion",
            ],
        ),
        MsgKind::PoseStamped => (
            POSE_STAMPED,
            &[
                "std_msgs/Header",
                "builtin_interfaces/Time",
                "geometry_msgs/Pose",
                "geometry_msgs/Point",
                "geometry_msgs/Quaternion",
            ],
        ),
        MsgKind::NavSatFix => (
            NAVSAT_FIX,
            &[
                "std_msgs/Header",
                "builtin_interfaces/Time",
                "sensor_msgs/NavSatStatus",
            ],
        ),
        MsgKind::Tf => (
            TF_MESSAGE,
            &[
                "geometry_msgs/TransformStamped",
                "std_msgs/Header",
                "builtin_interfaces/Time",
                "geometry_msgs/Transform",
                "geometry_msgs/Vector3",
                "geometry_msgs/Quaternion",
            ],
        ),
    };
    let mut s = String::from(main);
    for dep in deps {
        s.push_str(&"=".repeat(80));
        s.push('\n');
        s.push_str("MSG: ");
        s.push_str(dep);
        s.push('\n');
        s.push_str(definition(dep));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::sample_messages;

    /// Bit-exact equality, so NaN compares equal to itself.
    fn same_bits(a: &Message, b: &Message) -> bool {
        format!("{a:?}") == format!("{b:?}")
    }

    #[test]
    fn round_trip_every_type() {
        for m in sample_messages() {
            let bytes = encode(&m);
            let back = decode(MsgKind::of(&m), &bytes).unwrap();
            assert!(same_bits(&m, &back), "{m:?} != {back:?}");
        }
    }

    #[test]
    fn imu_layout_by_hand() {
        // Header: sec(4) nanosec(4) len(4) "imu_link\0"(9) → body offset 21; the quaternion's
        // first double is aligned to 24; 4 + 3·3 + 9·3 + ... doubles follow without padding.
        let m = &sample_messages()[0];
        let bytes = encode(m);
        assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
        let body = &bytes[4..];
        assert_eq!(
            i32::from_le_bytes(body[0..4].try_into().unwrap()),
            1_700_000_000
        );
        assert_eq!(
            u32::from_le_bytes(body[4..8].try_into().unwrap()),
            123_456_789
        );
        assert_eq!(u32::from_le_bytes(body[8..12].try_into().unwrap()), 9);
        assert_eq!(&body[12..21], b"imu_link\0");
        assert_eq!(&body[21..24], &[0, 0, 0]);
        // orientation x y z w = 0 0 0 1, then covariance row-major 1..9
        assert_eq!(f64::from_le_bytes(body[48..56].try_into().unwrap()), 1.0);
        assert_eq!(f64::from_le_bytes(body[56..64].try_into().unwrap()), 1.0);
        assert_eq!(f64::from_le_bytes(body[64..72].try_into().unwrap()), 2.0);
        // 24 (header + pad) + quaternion 4·8 + three covariances 9·8 + two vectors 3·8
        assert_eq!(body.len(), 24 + 32 + 3 * 72 + 2 * 24);
    }

    #[test]
    fn navsat_small_fields_alignment() {
        // header with frame "gps": 4+4+4+4 = 16; status int8 at 16, pad 1, service u16 at 18,
        // pad 4, latitude at 24.
        let m = &sample_messages()[8];
        let bytes = encode(m);
        let body = &bytes[4..];
        assert_eq!(body[16], 0xff);
        assert_eq!(u16::from_le_bytes([body[18], body[19]]), 9);
        assert_eq!(f64::from_le_bytes(body[24..32].try_into().unwrap()), 53.5);
        assert_eq!(body.len(), 24 + 3 * 8 + 9 * 8 + 1);
    }

    #[test]
    fn negative_stamp_splits_with_positive_nanosec() {
        assert_eq!(split_stamp(-1_500_000_000), (-2, 500_000_000));
        assert_eq!(join_stamp(-2, 500_000_000), -1_500_000_000);
        assert_eq!(split_stamp(1_000_000_001), (1, 1));
    }

    /// Issue 17's fuzz campaign: a stamp of `sec = i32::MAX` with `nanosec = 4 278 236 416`
    /// decoded to a time past what any `Time` can hold, so it did not survive encoding.
    #[test]
    fn issue17_fuzz_nanosec_of_a_second_or_more_is_refused() {
        let m = &sample_messages()[0];
        let mut bytes = encode(m);
        // after the 4-byte encapsulation header: int32 sec, uint32 nanosec
        bytes[4..8].copy_from_slice(&i32::MAX.to_le_bytes());
        bytes[8..12].copy_from_slice(&4_278_236_416u32.to_le_bytes());
        let kind = MsgKind::Imu;
        assert!(matches!(m, Message::Imu(_)));
        let e = decode(kind, &bytes).unwrap_err().to_string();
        assert!(e.contains("nanosec 4278236416"), "{e}");
        // the largest valid nanosec still decodes, at i32::MAX seconds
        bytes[8..12].copy_from_slice(&999_999_999u32.to_le_bytes());
        let d = decode(kind, &bytes).expect("valid stamp");
        assert_eq!(
            d.stamp_ns(),
            Some(i64::from(i32::MAX) * 1_000_000_000 + 999_999_999)
        );
    }

    #[test]
    fn truncated_payloads_error_never_panic() {
        for m in sample_messages() {
            let bytes = encode(&m);
            for cut in 0..bytes.len() {
                let r = decode(MsgKind::of(&m), &bytes[..cut]);
                // A cut inside trailing padding-free fields must fail; only the full payload decodes.
                assert!(r.is_err(), "{} cut at {cut} decoded", m.ros2_type());
            }
        }
    }

    #[test]
    fn wrong_type_is_detected() {
        // An Odometry payload is far longer than a Twist: decoding it as Twist leaves bytes over.
        let odo = encode(&sample_messages()[1]);
        let e = decode(MsgKind::Twist, &odo).unwrap_err();
        assert!(e.what.contains("not this type"), "{e}");
        // A Twist payload is too short to be an Imu.
        let tw = encode(&sample_messages()[3]);
        assert!(decode(MsgKind::Imu, &tw).is_err());
    }

    #[test]
    fn absurd_lengths_rejected_before_allocation() {
        let mut bytes = ENCAPSULATION_LE.to_vec();
        bytes.extend_from_slice(&0i32.to_le_bytes());
        bytes.extend_from_slice(&0u32.to_le_bytes());
        bytes.extend_from_slice(&u32::MAX.to_le_bytes()); // frame_id length
        let e = decode(MsgKind::Imu, &bytes).unwrap_err();
        assert_eq!(e.offset, 12);
    }

    #[test]
    fn big_endian_payload_decodes() {
        // Twist, big endian: six doubles.
        let mut bytes = vec![0u8, 0, 0, 0];
        for v in [1.0f64, 2.0, 3.0, 4.0, 5.0, 6.0] {
            bytes.extend_from_slice(&v.to_be_bytes());
        }
        let m = decode(MsgKind::Twist, &bytes).unwrap();
        let Message::Twist(t) = m else { panic!() };
        assert_eq!(t.linear, Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(t.angular, Vector3::new(4.0, 5.0, 6.0));
    }

    #[test]
    fn schema_text_has_dependencies() {
        let s = schema_text(MsgKind::Imu);
        assert!(s.starts_with("std_msgs/Header header\n"));
        let sep = format!("{}\nMSG: std_msgs/Header\n", "=".repeat(80));
        assert!(s.contains(&sep));
        assert_eq!(s.matches("\nMSG: ").count(), 4);
        for k in MsgKind::ALL {
            let s = schema_text(k);
            assert_eq!(MsgKind::from_type_name(k.ros2_type()), Some(k));
            // every dependency named exists
            for line in s.lines().filter(|l| l.starts_with("MSG: ")) {
                assert!(!definition(&line[5..]).is_empty(), "{line}");
            }
        }
    }
}

#[cfg(test)]
mod proptests {
    use super::*;
    use proptest::prelude::*;
    use reckon_core::msg::{JointState, Odometry};

    fn any_f64() -> impl Strategy<Value = f64> {
        prop_oneof![
            any::<f64>(),
            Just(f64::NAN),
            Just(f64::INFINITY),
            -1e6..1e6f64
        ]
    }

    proptest! {
        #[test]
        fn odometry_and_joint_state_round_trip(
            stamp in any::<i64>().prop_map(|s| s / 4), // keep seconds inside i32
            frame in "[a-z_/é]{0,12}",
            child in "[a-z_]{0,7}",
            vals in proptest::collection::vec(any_f64(), 85),
            names in proptest::collection::vec("[a-z]{0,9}", 0..6),
            pos in proptest::collection::vec(any_f64(), 0..6),
        ) {
            let stamp = stamp.clamp(-(1i64 << 31) * 1_000_000_000 + 1, ((1i64 << 31) - 1) * 1_000_000_000);
            let mut cov = Matrix6::zeros();
            for i in 0..36 {
                cov[(i / 6, i % 6)] = vals[i];
            }
            let odo = Message::Odometry(Box::new(Odometry {
                header: Header { stamp_ns: stamp, frame_id: frame.clone() },
                child_frame_id: child,
                pose: PoseWithCovariance {
                    pose: Pose {
                        position: Vector3::new(vals[36], vals[37], vals[38]),
                        orientation: Quaternion::new(vals[39], vals[40], vals[41], vals[42]),
                    },
                    covariance: cov,
                },
                twist: TwistWithCovariance {
                    twist: Twist {
                        linear: Vector3::new(vals[43], vals[44], vals[45]),
                        angular: Vector3::new(vals[46], vals[47], vals[48]),
                    },
                    covariance: cov.transpose(),
                },
            }));
            let back = decode(MsgKind::Odometry, &encode(&odo)).unwrap();
            prop_assert_eq!(format!("{odo:?}"), format!("{back:?}"));
            let js = Message::JointState(JointState {
                header: Header { stamp_ns: stamp, frame_id: frame },
                name: names,
                position: pos.clone(),
                velocity: pos.iter().map(|x| x * 2.0).collect(),
                effort: vec![],
            });
            let back = decode(MsgKind::JointState, &encode(&js)).unwrap();
            prop_assert_eq!(format!("{js:?}"), format!("{back:?}"));
        }
    }
}
