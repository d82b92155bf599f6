//! Time stamps: recordings carry nanoseconds since an epoch (`i64`), filters work in seconds.

/// Nanoseconds per second.
pub const NS_PER_S: i64 = 1_000_000_000;

/// Converts a nanosecond stamp to seconds.
pub fn ns_to_s(ns: i64) -> f64 {
    (ns / NS_PER_S) as f64 + (ns % NS_PER_S) as f64 * 1e-9
}

/// Converts seconds to the nearest nanosecond stamp.
pub fn s_to_ns(s: f64) -> i64 {
    (s * 1e9).round() as i64
}

/// Splits a nanosecond stamp into ROS `builtin_interfaces/Time` (sec, nanosec) with
/// `0 ≤ nanosec < 10⁹`; seconds outside `i32` saturate (the ROS 2 `Time` type's year-2038
/// limit).
pub fn ns_to_sec_nsec(ns: i64) -> (i32, u32) {
    let sec = ns.div_euclid(NS_PER_S);
    let nsec = ns.rem_euclid(NS_PER_S);
    (
        sec.clamp(i32::MIN.into(), i32::MAX.into()) as i32,
        nsec as u32,
    )
}

/// Joins ROS (sec, nanosec) into a nanosecond stamp.
pub fn sec_nsec_to_ns(sec: i64, nsec: u32) -> i64 {
    sec * NS_PER_S + nsec as i64
}

/// A nanosecond stamp displayed as seconds with nine decimals (`-1.500000000`), exactly,
/// without going through `f64`: how reckon writes stamps to text (CSV, TUM).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Seconds(pub i64);

impl std::fmt::Display for Seconds {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let sign = if self.0 < 0 { "-" } else { "" };
        let a = self.0.unsigned_abs();
        let per_s = NS_PER_S.unsigned_abs();
        write!(f, "{sign}{}.{:09}", a / per_s, a % per_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_display_exact_nine_decimals() {
        assert_eq!(Seconds(0).to_string(), "0.000000000");
        assert_eq!(Seconds(1_500_000_001).to_string(), "1.500000001");
        assert_eq!(Seconds(-1).to_string(), "-0.000000001");
        assert_eq!(Seconds(i64::MIN).to_string(), "-9223372036.854775808");
    }

    #[test]
    fn round_trips_sec_nsec() {
        for ns in [0, 1, 999_999_999, 1_000_000_000, 1_234_567_890_123, -1] {
            let (s, n) = ns_to_sec_nsec(ns);
            assert_eq!(sec_nsec_to_ns(s as i64, n), ns);
        }
        assert_eq!(ns_to_s(1_500_000_000), 1.5);
        assert_eq!(s_to_ns(2.25), 2_250_000_000);
    }
}
