//! Messages the live tools use that are not sensor data, encoded with reckon-io's CDR
//! primitives (so one codec writes every byte reckon sends):
//!
//! - `rosgraph_msgs/msg/Clock`: `builtin_interfaces/Time clock` (`int32 sec`, `uint32 nanosec`);
//! - `diagnostic_msgs/msg/DiagnosticArray`: `std_msgs/Header header`, then
//!   `DiagnosticStatus[] status`, each `byte level` (0 OK, 1 WARN, 2 ERROR, 3 STALE),
//!   `string name`, `string message`, `string hardware_id`, `KeyValue[] values`
//!   (`string key`, `string value`).

use reckon_io::cdr::{CdrError, CdrReader, CdrWriter, join_stamp, split_stamp};

pub const CLOCK_TYPE: &str = "rosgraph_msgs/msg/Clock";
pub const DIAGNOSTIC_ARRAY_TYPE: &str = "diagnostic_msgs/msg/DiagnosticArray";

/// `rosgraph_msgs/Clock` payload for `t_ns`.
pub fn encode_clock(t_ns: i64) -> Vec<u8> {
    let mut w = CdrWriter::new();
    let (sec, nanosec) = split_stamp(t_ns);
    w.i32(sec);
    w.u32(nanosec);
    w.into_bytes()
}

/// The time in a `rosgraph_msgs/Clock` payload.
pub fn decode_clock(payload: &[u8]) -> Result<i64, CdrError> {
    let mut r = CdrReader::new(payload)?;
    let sec = r.i32()?;
    let nanosec = r.u32()?;
    if i64::from(nanosec) >= reckon_core::time::NS_PER_S {
        return Err(CdrError {
            offset: 8,
            what: format!("Clock nanosec {nanosec} is not below 10^9"),
        });
    }
    Ok(join_stamp(sec, nanosec))
}

/// `diagnostic_msgs/DiagnosticStatus` levels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Level {
    Ok = 0,
    Warn = 1,
    Error = 2,
    Stale = 3,
}

/// One `diagnostic_msgs/DiagnosticStatus`.
#[derive(Debug, Clone, PartialEq)]
pub struct DiagnosticStatus {
    pub level: Level,
    pub name: String,
    pub message: String,
    pub hardware_id: String,
    pub values: Vec<(String, String)>,
}

/// A `diagnostic_msgs/DiagnosticArray` payload.
pub fn encode_diagnostics(stamp_ns: i64, frame_id: &str, status: &[DiagnosticStatus]) -> Vec<u8> {
    let mut w = CdrWriter::new();
    let (sec, nanosec) = split_stamp(stamp_ns);
    w.i32(sec);
    w.u32(nanosec);
    w.string(frame_id);
    w.u32(status.len() as u32);
    for s in status {
        w.u8(s.level as u8);
        w.string(&s.name);
        w.string(&s.message);
        w.string(&s.hardware_id);
        w.u32(s.values.len() as u32);
        for (k, v) in &s.values {
            w.string(k);
            w.string(v);
        }
    }
    w.into_bytes()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_layout_is_sec_then_nanosec() {
        let p = encode_clock(-1);
        // -1 ns = sec -1, nanosec 999999999
        assert_eq!(
            p,
            [0, 1, 0, 0, 0xff, 0xff, 0xff, 0xff, 0xff, 0xc9, 0x9a, 0x3b]
        );
        assert_eq!(decode_clock(&p).unwrap(), -1);
        let mut bad = p.clone();
        bad[8..12].copy_from_slice(&1_000_000_000u32.to_le_bytes());
        assert!(decode_clock(&bad).is_err());
        assert!(decode_clock(&p[..6]).is_err());
    }
}
