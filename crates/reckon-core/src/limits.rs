//! The one table of magnitudes reckon accepts from a user — on the command line, in scenario
//! files, in advise spaces and in navsat / robot_localization / ESKF files — and the checks
//! that hold a value to it.
//!
//! Every time, rate, count and seed a user gives passes one of these checks where it is
//! parsed, so a value is finite and in range before any work is sized by it. The error names
//! the flag or key (`what`), the value and the allowed range.

use thiserror::Error;

/// Most samples per second of any rate: a sensor, a filter's publish frequency, a navsat
/// frequency, a clock (robot_localization caps its frequencies at the same value).
pub const MAX_RATE_HZ: f64 = 10_000.0;
/// Longest time span a user may give: a duration, a wait, an idle time, a delay, a window
/// (one year).
pub const MAX_SPAN_S: f64 = 365.25 * 86_400.0;
/// Most seeds of a study, demo, advise or tune run.
pub const MAX_SEEDS: u64 = 100_000;
/// Most entries of one list a user writes (drift times, a space's list of rates or grades).
pub const MAX_LIST: usize = 1_000;
/// Most waypoints (and stops) of one scenario route: a twin of an hour's drive simplified to
/// a waypoint every few metres holds a few thousand.
pub const MAX_WAYPOINTS: u64 = 100_000;
/// Largest distance a user may give, m (a transform's translation, an initial position).
pub const MAX_DISTANCE_M: f64 = 1.0e7;
/// Largest angle a user may give, rad (a heading offset, a declination, a mount angle): one
/// full turn either way. Any orientation is reached within it; a larger value is a unit
/// mistake (degrees written for radians) or garbage.
pub const MAX_ANGLE_RAD: f64 = std::f64::consts::TAU;
/// Largest factor a replay may be sped up or slowed down by (`play --rate`), either way.
pub const MAX_SPEED_FACTOR: f64 = 1_000.0;
/// Highest price of one component in a cost table (a trillion in the table's currency): a sum
/// of a configuration's few components then stays finite.
pub const MAX_PRICE: f64 = 1.0e12;
/// Most configurations one `advise` search space may hold (the product of its lists, summed
/// over the sensor sets), checked before any configuration is listed.
pub const MAX_CONFIGURATIONS: usize = 100_000;
/// Most iterations of an optimiser run (`tune --max-iters`).
pub const MAX_ITERATIONS: u64 = 100_000;

/// A value outside the table.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{what} = {value}: {rule}")]
pub struct LimitError {
    /// The flag or key, as the user wrote it (`--duration`, `navsat frequency`).
    pub what: String,
    /// The value, as given.
    pub value: String,
    /// What it must be.
    pub rule: String,
}

impl LimitError {
    pub fn new(what: &str, value: impl std::fmt::Display, rule: impl Into<String>) -> Self {
        LimitError {
            what: what.to_string(),
            value: value.to_string(),
            rule: rule.into(),
        }
    }
}

/// A number as an error message shows it: plain decimals (`0.25`, `1000000000`, `-1`), and
/// the exponent form where the plain one would run to dozens of digits (`1e300`, `2.5e-9`);
/// `NaN`, `inf`.
pub fn show(v: f64) -> String {
    if v.is_finite() && v != 0.0 && !(1e-5..1e16).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// A finite number.
pub fn finite(what: &str, v: f64) -> Result<f64, LimitError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(LimitError::new(what, show(v), "must be a finite number"))
    }
}

/// A finite number in `lo..=hi`.
pub fn in_range(what: &str, v: f64, lo: f64, hi: f64) -> Result<f64, LimitError> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(LimitError::new(
            what,
            show(v),
            format!(
                "must be a finite number between {} and {}",
                show(lo),
                show(hi)
            ),
        ))
    }
}

/// A rate in Hz: finite, > 0, at most [`MAX_RATE_HZ`].
pub fn rate_hz(what: &str, v: f64) -> Result<f64, LimitError> {
    if v.is_finite() && v > 0.0 && v <= MAX_RATE_HZ {
        Ok(v)
    } else {
        Err(LimitError::new(
            what,
            show(v),
            format!("a rate must be a finite number of Hz above 0 and at most {MAX_RATE_HZ}"),
        ))
    }
}

/// A time span in seconds: finite, ≥ 0, at most [`MAX_SPAN_S`].
pub fn span_s(what: &str, v: f64) -> Result<f64, LimitError> {
    if v.is_finite() && (0.0..=MAX_SPAN_S).contains(&v) {
        Ok(v)
    } else {
        Err(LimitError::new(
            what,
            show(v),
            format!("a time must be a finite number of seconds from 0 to {MAX_SPAN_S} (a year)"),
        ))
    }
}

/// A time span in seconds that must be above 0 (a period, a window length).
pub fn positive_span_s(what: &str, v: f64) -> Result<f64, LimitError> {
    if v.is_finite() && v > 0.0 && v <= MAX_SPAN_S {
        Ok(v)
    } else {
        Err(LimitError::new(
            what,
            show(v),
            format!(
                "a time must be a finite number of seconds above 0 and at most {MAX_SPAN_S} \
                 (a year)"
            ),
        ))
    }
}

/// The period of a rate checked by [`rate_hz`] as a [`std::time::Duration`]; the rate must
/// also be at least one per [`MAX_SPAN_S`], so that the period is a time span (and the
/// conversion cannot panic).
pub fn period(what: &str, hz: f64) -> Result<std::time::Duration, LimitError> {
    let hz = rate_hz(what, hz)?;
    if 1.0 / hz > MAX_SPAN_S {
        return Err(LimitError::new(
            what,
            hz,
            format!(
                "a rate must be at least once a year ({:.3e} Hz) and at most {MAX_RATE_HZ} Hz",
                1.0 / MAX_SPAN_S
            ),
        ));
    }
    Ok(std::time::Duration::from_secs_f64(1.0 / hz))
}

/// A speed-up factor (2 = twice as fast): finite, from 1 / [`MAX_SPEED_FACTOR`] to
/// [`MAX_SPEED_FACTOR`].
pub fn speed_factor(what: &str, v: f64) -> Result<f64, LimitError> {
    if v.is_finite() && (1.0 / MAX_SPEED_FACTOR..=MAX_SPEED_FACTOR).contains(&v) {
        Ok(v)
    } else {
        Err(LimitError::new(
            what,
            v,
            format!(
                "a speed factor must be a finite number from {} to {MAX_SPEED_FACTOR}",
                1.0 / MAX_SPEED_FACTOR
            ),
        ))
    }
}

/// A time span as a [`std::time::Duration`] (checked by [`span_s`], so the conversion cannot
/// panic).
pub fn duration(what: &str, v: f64) -> Result<std::time::Duration, LimitError> {
    span_s(what, v).map(std::time::Duration::from_secs_f64)
}

/// A seed count: 1 to [`MAX_SEEDS`].
pub fn seeds(what: &str, n: u64) -> Result<u64, LimitError> {
    if (1..=MAX_SEEDS).contains(&n) {
        Ok(n)
    } else {
        Err(LimitError::new(
            what,
            n,
            format!("must be between 1 and {MAX_SEEDS}"),
        ))
    }
}

/// A list length: at most [`MAX_LIST`] entries.
pub fn list_len(what: &str, n: usize) -> Result<usize, LimitError> {
    if n <= MAX_LIST {
        Ok(n)
    } else {
        Err(LimitError::new(
            what,
            format!("{n} entries"),
            format!("a list may hold at most {MAX_LIST} entries"),
        ))
    }
}

/// A distance in metres: finite, |v| ≤ [`MAX_DISTANCE_M`].
pub fn distance_m(what: &str, v: f64) -> Result<f64, LimitError> {
    if v.is_finite() && v.abs() <= MAX_DISTANCE_M {
        Ok(v)
    } else {
        Err(LimitError::new(
            what,
            show(v),
            format!("a distance must be a finite number of metres within ±{MAX_DISTANCE_M}"),
        ))
    }
}

/// An angle in radians: finite, |v| ≤ [`MAX_ANGLE_RAD`] (one turn).
pub fn angle_rad(what: &str, v: f64) -> Result<f64, LimitError> {
    if v.is_finite() && v.abs() <= MAX_ANGLE_RAD {
        Ok(v)
    } else {
        Err(LimitError::new(
            what,
            show(v),
            format!(
                "an angle must be a finite number of radians within ±{MAX_ANGLE_RAD:.6} (one turn)"
            ),
        ))
    }
}

/// A price: finite, ≥ 0, at most [`MAX_PRICE`].
pub fn price(what: &str, v: f64) -> Result<f64, LimitError> {
    if v.is_finite() && (0.0..=MAX_PRICE).contains(&v) {
        Ok(v)
    } else {
        Err(LimitError::new(
            what,
            show(v),
            format!("a price must be a finite number from 0 to {MAX_PRICE:e}"),
        ))
    }
}

/// A count of at most `max` (`max` one of this table's constants).
pub fn count(what: &str, n: u64, max: u64) -> Result<u64, LimitError> {
    if n <= max {
        Ok(n)
    } else {
        Err(LimitError::new(what, n, format!("must be at most {max}")))
    }
}

/// A noise or variance parameter: finite and ≥ 0, below `hi` (a sane physical ceiling).
pub fn nonnegative(what: &str, v: f64, hi: f64) -> Result<f64, LimitError> {
    in_range(what, v, 0.0, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_check_refuses_non_finite_and_out_of_range_values() {
        for bad in [f64::NAN, f64::INFINITY, -1.0, 1e300] {
            assert!(rate_hz("--rate", bad).is_err(), "{bad}");
            assert!(span_s("--duration", bad).is_err(), "{bad}");
            assert!(duration("--wait", bad).is_err(), "{bad}");
        }
        assert!(rate_hz("--rate", 0.0).is_err());
        assert_eq!(rate_hz("--rate", 10_000.0), Ok(10_000.0));
        assert!(rate_hz("--rate", 10_000.1).is_err());
        assert_eq!(span_s("--duration", 0.0), Ok(0.0));
        assert!(positive_span_s("every", 0.0).is_err());
        assert_eq!(seeds("--seeds", 100_000), Ok(100_000));
        assert!(seeds("--seeds", 0).is_err() && seeds("--seeds", 4_294_967_295).is_err());
        assert!(list_len("imu_rates_hz", 3_000).is_err());
        assert!(distance_m("--tf x", 1e308).is_err());
        assert_eq!(
            angle_rad("yaw_offset", -std::f64::consts::TAU),
            Ok(-std::f64::consts::TAU)
        );
        assert!(angle_rad("yaw_offset", 1e300).is_err() && angle_rad("yaw", f64::NAN).is_err());
        assert!(angle_rad("yaw_offset", 90.0).is_err());
        assert_eq!(price("imu.cheap", 1e12), Ok(1e12));
        assert!(price("imu.cheap", 1e308).is_err() && price("imu.cheap", -1.0).is_err());
        assert_eq!(count("--max-iters", 100_000, MAX_ITERATIONS), Ok(100_000));
        assert!(count("--max-iters", 100_001, MAX_ITERATIONS).is_err());
    }

    #[test]
    fn issue34_a_period_and_a_speed_factor_are_bounded_so_durations_cannot_panic() {
        assert_eq!(
            period("--clock-hz", 100.0),
            Ok(std::time::Duration::from_millis(10))
        );
        // twice a year: a period of half a year
        let half_year = period("--clock-hz", 2.0 / MAX_SPAN_S)
            .unwrap()
            .as_secs_f64();
        assert!((half_year - MAX_SPAN_S / 2.0).abs() < 1e-6, "{half_year}");
        for bad in [1e-300, 1e-9, 0.0, -1.0, f64::NAN, f64::INFINITY, 1e5] {
            let e = period("--clock-hz", bad).unwrap_err();
            assert_eq!(e.what, "--clock-hz", "{bad}");
        }
        assert_eq!(speed_factor("--rate", 0.001), Ok(0.001));
        assert_eq!(speed_factor("--rate", 1000.0), Ok(1000.0));
        for bad in [1e-300, 1e-4, 1000.5, 0.0, -2.0, f64::NAN, f64::INFINITY] {
            assert!(speed_factor("--rate", bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_error_names_the_flag_the_value_and_the_rule() {
        let e = rate_hz("navsat frequency", 1e9).unwrap_err().to_string();
        assert!(e.starts_with("navsat frequency = 1000000000: "), "{e}");
        assert!(e.contains("10000"), "{e}");
        let e = distance_m("x", 1e300).unwrap_err().to_string();
        assert!(e.starts_with("x = 1e300: "), "{e}");
        assert_eq!(show(2.5e-9), "2.5e-9");
        assert_eq!(show(-1.0), "-1");
        assert_eq!(show(f64::NAN), "NaN");
        let e = span_s("--sample-s", 1e300).unwrap_err().to_string();
        assert!(e.starts_with("--sample-s = 1e300: "), "{e}");
        assert_eq!(show(0.5), "0.5");
    }
}
