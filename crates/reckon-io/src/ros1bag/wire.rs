//! The ROS 1 serialisation of one message payload: [`Ros1Reader`] implements the
//! [`Wire`] primitives (packed little-endian, no alignment; strings and variable arrays prefixed
//! by a `uint32` length, strings without a NUL; `time` = `uint32 sec` + `uint32 nsec`;
//! `Header` starts with `uint32 seq`), and [`decode`] maps ROS 1 type names to the shared
//! decoders of [`crate::decode`].

use crate::cdr::MsgKind;
use crate::decode::Wire;
use reckon_core::msg::Message;

/// Why a ROS 1 payload could not be decoded: the byte offset in the payload, the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("byte {offset}, {field}: {what}")]
pub struct Ros1Error {
    /// Offset in the payload where the bad value starts (or where the payload ended).
    pub offset: usize,
    /// The message field being read (`header.frame_id`, `pose.covariance`…), or the type
    /// name for trailing bytes.
    pub field: String,
    /// What is wrong.
    pub what: String,
}

/// Little-endian ROS 1 deserialiser over one message payload, checking every bound.
pub struct Ros1Reader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Ros1Reader<'a> {
    /// A reader at the start of `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Self { data, pos: 0 }
    }

    /// Current offset in the payload.
    pub fn offset(&self) -> usize {
        self.pos
    }

    /// Bytes left after the current position.
    pub fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    fn err(&self, at: usize, field: &str, what: impl Into<String>) -> Ros1Error {
        Ros1Error {
            offset: at,
            field: field.to_owned(),
            what: what.into(),
        }
    }

    fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], Ros1Error> {
        let Some(end) = self.pos.checked_add(n).filter(|&e| e <= self.data.len()) else {
            return Err(self.err(
                self.pos,
                field,
                format!("truncated (needed {n} more, {} left)", self.remaining()),
            ));
        };
        let s = &self.data[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], Ros1Error> {
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N, field)?);
        Ok(out)
    }

    /// `uint32`.
    pub fn u32(&mut self, field: &'static str) -> Result<u32, Ros1Error> {
        Ok(u32::from_le_bytes(self.array(field)?))
    }
}

impl Wire for Ros1Reader<'_> {
    type Error = Ros1Error;

    fn u8(&mut self, field: &'static str) -> Result<u8, Ros1Error> {
        Ok(self.array::<1>(field)?[0])
    }
    fn i8(&mut self, field: &'static str) -> Result<i8, Ros1Error> {
        Ok(self.array::<1>(field)?[0] as i8)
    }
    fn u16(&mut self, field: &'static str) -> Result<u16, Ros1Error> {
        Ok(u16::from_le_bytes(self.array(field)?))
    }
    fn f64(&mut self, field: &'static str) -> Result<f64, Ros1Error> {
        Ok(f64::from_le_bytes(self.array(field)?))
    }
    fn string(&mut self, field: &'static str) -> Result<String, Ros1Error> {
        let n = self.u32(field)? as usize;
        let at = self.pos;
        let b = self.take(n, field)?;
        match std::str::from_utf8(b) {
            Ok(s) => Ok(s.to_owned()),
            Err(e) => Err(self.err(at, field, format!("string is not UTF-8: {e}"))),
        }
    }
    fn seq_len(&mut self, field: &'static str, min_elem: usize) -> Result<usize, Ros1Error> {
        let at = self.pos;
        let n = self.u32(field)? as usize;
        if n.saturating_mul(min_elem.max(1)) > self.remaining() {
            return Err(self.err(
                at,
                field,
                format!(
                    "array length {n} exceeds the {} bytes left in the message",
                    self.remaining()
                ),
            ));
        }
        Ok(n)
    }
    fn header_seq(&mut self) -> Result<(), Ros1Error> {
        self.u32("header.seq").map(drop)
    }
    /// ROS 1 `time`: `uint32 sec`, `uint32 nsec` (taken as they are, as ROS 1 does).
    fn stamp(&mut self, field: &'static str) -> Result<i64, Ros1Error> {
        let sec = i64::from(self.u32(field)?);
        let nsec = self.u32(field)?;
        Ok(reckon_core::time::sec_nsec_to_ns(sec, nsec))
    }
    /// A ROS 1 payload is exactly its fields: any byte left over is an error.
    fn finish(&mut self, type_name: &str) -> Result<(), Ros1Error> {
        if self.pos != self.data.len() {
            return Err(self.err(
                self.pos,
                type_name,
                format!(
                    "{} trailing bytes after decoding {} of {}",
                    self.remaining(),
                    self.pos,
                    self.data.len()
                ),
            ));
        }
        Ok(())
    }
}

/// The kind of a ROS 1 type name (`pkg/Type`, and the old `tf/tfMessage`); `None` for types
/// reckon does not read.
pub fn ros1_kind(ros_type: &str) -> Option<MsgKind> {
    Some(match ros_type {
        "nav_msgs/Odometry" => MsgKind::Odometry,
        "sensor_msgs/Imu" => MsgKind::Imu,
        "sensor_msgs/NavSatFix" => MsgKind::NavSatFix,
        "geometry_msgs/TwistWithCovarianceStamped" => MsgKind::TwistWithCovarianceStamped,
        "geometry_msgs/PoseWithCovarianceStamped" => MsgKind::PoseWithCovarianceStamped,
        "geometry_msgs/PoseStamped" => MsgKind::PoseStamped,
        "geometry_msgs/TwistStamped" => MsgKind::TwistStamped,
        "geometry_msgs/Twist" => MsgKind::Twist,
        "sensor_msgs/JointState" => MsgKind::JointState,
        "tf2_msgs/TFMessage" | "tf/tfMessage" => MsgKind::Tf,
        _ => return None,
    })
}

/// Decodes one payload of ROS 1 type `ros_type`; `Ok(None)` for types reckon does not read.
pub fn decode(ros_type: &str, data: &[u8]) -> Result<Option<Message>, Ros1Error> {
    let Some(kind) = ros1_kind(ros_type) else {
        return Ok(None);
    };
    let mut r = Ros1Reader::new(data);
    crate::decode::message(&mut r, kind, ros_type).map(Some)
}
