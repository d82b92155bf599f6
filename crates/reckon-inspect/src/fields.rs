//! Whether a field carries information: the rules every filter file `inspect` writes follows.
//!
//! In order: a field the message marks absent (an IMU part whose `covariance[0]` is −1, the
//! ROS convention) is **absent**; a median variance ≥ [`NOT_MEASURED_VARIANCE`] is the
//! "not measured" convention (a vehicle bus sending only the speed sets
//! `twist.covariance[35] = 1000` on the yaw rate it does not have); a value that is exactly 0
//! on every sample while the vehicle moves carries nothing — except where it is the
//! vehicle's kinematic constraint (the lateral and vertical body velocity of a wheeled base,
//! given with a non-zero variance: a real measurement of zero); a value that never changes is
//! **constant**; a measured value with variance 0 is **measured** but over-trusted (rl
//! clamps the variance to 1e-9). Plain functions, no I/O.

use serde::Serialize;

/// A variance at or above this is the convention for "not measured".
pub const NOT_MEASURED_VARIANCE: f64 = 1e3;

/// What a field carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Varies with the motion, with a usable variance.
    Measured,
    /// Varies, but its variance is 0 (rl would trust it at 1e-9).
    MeasuredZeroCovariance,
    /// Exactly 0 while moving, with a non-zero variance, where 0 is the vehicle's kinematic
    /// constraint (wheeled base: no lateral or vertical velocity).
    ZeroConstraint,
    /// Exactly 0 on every sample while the vehicle moves.
    ZeroWhileMoving,
    /// The same non-zero value on every sample.
    Constant,
    /// Median variance ≥ 1e3: the sender's way of saying "not measured".
    NotMeasured,
    /// The message marks it absent (`covariance[0] = −1`).
    Absent,
}

impl Verdict {
    /// Whether a filter should fuse it.
    pub fn informative(self) -> bool {
        matches!(
            self,
            Verdict::Measured | Verdict::MeasuredZeroCovariance | Verdict::ZeroConstraint
        )
    }
}

/// One field's verdict with the numbers behind it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldInfo {
    pub field: String,
    pub verdict: Verdict,
    pub informative: bool,
    /// In words, with the numbers.
    pub detail: String,
    /// Samples judged (while moving, when the motion is known).
    pub samples: usize,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub median_variance: Option<f64>,
}

/// Judges one field: `values` with `moving[k]` telling whether the vehicle moved at sample k
/// (`None`: not known, every sample counts), `variance` per sample when the message has one,
/// `absent` samples the message marked absent, `constraint` when 0 is a kinematic
/// constraint of the field.
pub fn judge(
    field: &str,
    values: &[f64],
    moving: Option<&[bool]>,
    variance: Option<&[f64]>,
    absent: usize,
    constraint: bool,
) -> FieldInfo {
    let var_med = variance.and_then(crate::signal::median);
    let picked: Vec<f64> = match moving {
        Some(m) if m.iter().any(|x| *x) => values
            .iter()
            .zip(m)
            .filter(|(_, m)| **m)
            .map(|(v, _)| *v)
            .collect(),
        _ => values.to_vec(),
    };
    let while_moving = moving.is_some_and(|m| m.iter().any(|x| *x));
    let finite: Vec<f64> = picked.iter().copied().filter(|v| v.is_finite()).collect();
    let min = finite.iter().copied().reduce(f64::min);
    let max = finite.iter().copied().reduce(f64::max);
    let when = if while_moving {
        "while the vehicle moves"
    } else {
        "on every sample"
    };
    let (verdict, detail) = if absent > 0 && absent * 2 >= values.len().max(1) {
        (
            Verdict::Absent,
            format!(
                "marked absent (covariance[0] = -1) on {absent} of {} messages",
                values.len()
            ),
        )
    } else if var_med.is_some_and(|v| v >= NOT_MEASURED_VARIANCE) {
        (
            Verdict::NotMeasured,
            format!(
                "variance {} ≥ 1e3: the sender's \"not measured\"",
                fmt_num(var_med.unwrap_or(0.0))
            ),
        )
    } else if finite.is_empty() {
        (Verdict::Absent, "no finite value".to_string())
    } else if min == Some(0.0) && max == Some(0.0) {
        if constraint && var_med.is_some_and(|v| v > 0.0) {
            (
                Verdict::ZeroConstraint,
                format!(
                    "0 {when} with variance {}: the wheeled base's constraint, a real measurement",
                    fmt_num(var_med.unwrap_or(0.0))
                ),
            )
        } else {
            (
                Verdict::ZeroWhileMoving,
                format!("exactly 0 {when}: not measured"),
            )
        }
    } else if min == max {
        (
            Verdict::Constant,
            format!(
                "always {} {when}: carries no information",
                fmt_num(min.unwrap_or(0.0))
            ),
        )
    } else if var_med == Some(0.0) {
        (
            Verdict::MeasuredZeroCovariance,
            format!(
                "measured ({} … {}), but its variance is 0 (rl would trust it at 1e-9)",
                fmt_num(min.unwrap_or(0.0)),
                fmt_num(max.unwrap_or(0.0))
            ),
        )
    } else {
        (
            Verdict::Measured,
            format!(
                "measured ({} … {}{})",
                fmt_num(min.unwrap_or(0.0)),
                fmt_num(max.unwrap_or(0.0)),
                var_med.map_or(String::new(), |v| format!(", variance {}", fmt_num(v)))
            ),
        )
    };
    FieldInfo {
        field: field.to_string(),
        verdict,
        informative: verdict.informative(),
        detail,
        samples: picked.len(),
        min,
        max,
        median_variance: var_med,
    }
}

/// A number in 4 significant digits (scientific below 1e-3 and above 1e5).
pub fn fmt_num(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        format!("{v:.3e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_verdicts_of_a_speed_only_bus() {
        // 1 Hz OBD speed: vx varies, ωz is 0 with variance 1000, vy is 0 with variance 0.01
        let moving = [false, true, true, true, false];
        let vx = [0.0, 3.0, 5.0, 4.0, 0.0];
        let zeros = [0.0; 5];
        let v = judge(
            "twist.linear.x",
            &vx,
            Some(&moving),
            Some(&[0.01; 5]),
            0,
            false,
        );
        assert_eq!(v.verdict, Verdict::Measured);
        assert_eq!((v.min, v.max, v.samples), (Some(3.0), Some(5.0), 3));
        let w = judge(
            "twist.angular.z",
            &zeros,
            Some(&moving),
            Some(&[1000.0; 5]),
            0,
            false,
        );
        assert_eq!(w.verdict, Verdict::NotMeasured);
        assert!(!w.informative);
        let vy = judge(
            "twist.linear.y",
            &zeros,
            Some(&moving),
            Some(&[0.01; 5]),
            0,
            true,
        );
        assert_eq!(vy.verdict, Verdict::ZeroConstraint);
        assert!(vy.informative);
        // the same zero yaw rate with a small variance: zero while moving, not informative
        let w = judge(
            "twist.angular.z",
            &zeros,
            Some(&moving),
            Some(&[1e-3; 5]),
            0,
            false,
        );
        assert_eq!(w.verdict, Verdict::ZeroWhileMoving);
        assert!(!w.informative);
    }

    #[test]
    fn absent_constant_and_zero_covariance() {
        let a = judge("orientation", &[0.0, 0.0], None, None, 2, false);
        assert_eq!(a.verdict, Verdict::Absent);
        let c = judge(
            "linear_acceleration.z",
            &[9.8, 9.8, 9.8],
            None,
            Some(&[0.1; 3]),
            0,
            false,
        );
        assert_eq!(c.verdict, Verdict::Constant);
        let z = judge(
            "angular_velocity.z",
            &[0.1, -0.2],
            None,
            Some(&[0.0, 0.0]),
            0,
            false,
        );
        assert_eq!(z.verdict, Verdict::MeasuredZeroCovariance);
        assert!(z.informative);
        // zero values while moving, even if non-zero at rest
        let m = judge(
            "x",
            &[1.0, 0.0, 0.0],
            Some(&[false, true, true]),
            None,
            0,
            false,
        );
        assert_eq!(m.verdict, Verdict::ZeroWhileMoving);
    }
}
