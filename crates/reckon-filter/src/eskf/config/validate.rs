//! [`EskfConfig::validate`]: every number of the file held to a finite range, checked once
//! after parsing, each error naming the key and its value.
//!
//! Times and rates use the shared table of `reckon_core::limits` (a time at most a year, a
//! rate at most 10 kHz, an angle within one turn, a position within ±1e7 m). The physical
//! ceilings of this file's own quantities are generous on purpose — a real vehicle sits
//! decades below each — and finite, so that no value can overflow the covariance arithmetic
//! or turn the filter's numbers into NaN:
//!
//! | keys | range | why that ceiling |
//! |---|---|---|
//! | `wheel.wheel_radius_m`, `wheel.track_m`, `wheel.wheelbase_m` | > 0, ≤ 100 m | a mining truck's wheel radius is 2 m, its wheelbase 7 m |
//! | `wheel.ticks_per_rev` | > 0, ≤ 1e9 | the finest encoders count 2²⁴ ≈ 1.7e7 a turn |
//! | noise densities, per-sample σ, random walks, turn-on biases, scale factors (`imu.*`, `wheel.*_noise*`, `wheel.*_density`, `wheel.slip_noise_m`, `calibration.*_random_walk`) | ≥ 0 (densities > 0), ≤ [`MAX_NOISE`] = 1e3 (SI units) | the cheap IMU profile's largest is 0.2; a σ of 1e3 already says the sensor tells nothing |
//! | `imu.noise_inflation` | ≥ 0, ≤ 1e3 | vibration inflates white noise by a few times |
//! | prior σ: `calibration.wheel_scale_sigma`, `steer_gain_sigma`, `sideslip_sigma` | ≥ 0, ≤ 10 (relative, s²/m) | 1000 % of the nominal value |
//! | `calibration.track_sigma_m` | ≥ 0, ≤ 100 m | the track itself is below 100 m |
//! | angles and angle σ (`init.rpy`, `imu.base_from_imu_rpy`, `*_sigma_rad`, `frames.transforms` roll/pitch/yaw) | within ±2π (σ ≥ 0) | one turn reaches every orientation |
//! | `calibration.wheel_scale_prior` | > 0, ≤ 10 | the wheel radius scale is 1 for the nominal radius |
//! | `calibration.sideslip_coeff` | within ±1 s²/m | c_β = 1 would slide 50 m/s sideways at 10 m/s in a 0.5 rad/s turn; real tyres give ~0.005 |
//! | `init.position`, `frames.transforms` x/y/z | within ±1e7 m | the shared distance limit |
//! | `gnss.lever_arm_m` | within ±100 m | an antenna on the vehicle |
//! | `init.position_sigma_m` | ≥ 0, ≤ 1e4 m | an initial position unknown within 10 km; a variance of 1e8 m² still leaves the GNSS update (σ 0.05 m) 9 decimal digits |
//! | `init.velocity_sigma_mps`, speeds (`wheel.standstill_speed_mps`, `slip.*speed_mps`) | ≥ 0, ≤ 100 m/s | 360 km/h |
//! | rates and accelerations of the standstill tests (`wheel.standstill_rate`, `wheel.standstill_gyro_rate`, `wheel.standstill_accel_mps2`) | ≥ 0, ≤ 100 (rad/s, m/s²) | far above any vehicle at rest |
//! | χ² gates (`slip.nis_gate`, `slip.reject_gate`, `slip.nis_window_gate`, `slip.front_rear_cusum_h`, `sensors.gnss_reject_nis`) | > 0, ≤ 1e12 | a gate of 1e12 rejects nothing a filter produces |
//! | `slip.inflation` | > 0, ≤ 1e6 | multiplies the wheel noise while slip is flagged |
//! | `slip.front_rear_slip_ratio` | > 0, ≤ 10 | a slip ratio of 1 is a wheel spinning at twice the ground speed |
//! | `slip.nis_window` | 1 to 1,000 values | the shared list limit |
//! | GNSS σ and residuals (`sensors.gnss_sigma_m`, `gnss.unknown_sigma_m`, `gnss.align_max_rms_m`) | > 0, ≤ 1e4 m | a fix off by 10 km is not a fix |
//! | `gnss.align_min_distance_m` | > 0, ≤ 1e7 m | the shared distance limit |
//! | `rest.min_samples` | ≤ 3.2e11 | the samples of a year at 10 kHz |

use super::*;
use crate::frames::GivenTransforms;
use reckon_core::limits::{self, LimitError, MAX_ANGLE_RAD, MAX_DISTANCE_M};

/// Ceiling of any noise density, σ, random walk, turn-on bias or scale factor (SI units).
pub const MAX_NOISE: f64 = 1e3;
/// Ceiling of a χ² gate.
const MAX_GATE: f64 = 1e12;
/// Ceiling of a speed (m/s) and of a standstill rate (rad/s) or acceleration (m/s²).
const MAX_SPEED: f64 = 100.0;

impl EskfConfig {
    /// Checks ranges; errors name the key and value.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_all(&self.sensor_and_noise_ranges())?;
        check_all(&self.gate_and_gnss_ranges())?;
        check_all(&self.calibration_and_init_ranges())?;
        let window = self.slip.nis_window;
        if window == 0 || window > limits::MAX_LIST {
            return Err(ConfigError::Invalid {
                key: "slip.nis_window",
                value: window.to_string(),
                why: format!(
                    "must be from 1 to {} (the number of wheel NIS values summed)",
                    limits::MAX_LIST
                ),
            });
        }
        let most_samples = (limits::MAX_RATE_HZ * limits::MAX_SPAN_S) as u64;
        if self.rest.min_samples > most_samples {
            return Err(ConfigError::Invalid {
                key: "rest.min_samples",
                value: self.rest.min_samples.to_string(),
                why: format!("must be at most {most_samples} (the samples of a year at 10 kHz)"),
            });
        }
        if let Some(t) = self.sensors.gnss_until_s {
            check("sensors.gnss_until_s", t, Range::Span)?;
        }
        check_each("init.position", &self.init.position, Range::Distance)?;
        check_each("init.rpy", &self.init.rpy, Range::SignedAngle)?;
        check_each(
            "imu.base_from_imu_rpy",
            &self.imu.base_from_imu_rpy,
            Range::SignedAngle,
        )?;
        check_each(
            "gnss.lever_arm_m",
            &self.gnss.lever_arm_m,
            Range::Within(100.0),
        )?;
        self.given_transforms()?;
        self.check_sensor_combination()
    }

    /// The geometry, rate and noise keys with their ranges, in the order they are checked.
    fn sensor_and_noise_ranges(&self) -> Vec<(&'static str, f64, Range)> {
        use Range::{Angle as A, NonNegative as Z, Positive as P, Span as S};
        let n = self.imu.resolve();
        let (w, i) = (&self.wheel, &self.imu);
        vec![
            ("wheel.wheel_radius_m", w.wheel_radius_m, P(100.0)),
            ("wheel.track_m", w.track_m, P(100.0)),
            ("wheel.wheelbase_m", w.wheelbase_m, P(100.0)),
            ("output_rate_hz", self.output_rate_hz, Range::RateOrZero),
            ("imu.noise_inflation", i.noise_inflation, Z(MAX_NOISE)),
            ("imu.gyro_noise_density", n.gyro_noise_density, P(MAX_NOISE)),
            (
                "imu.accel_noise_density",
                n.accel_noise_density,
                P(MAX_NOISE),
            ),
            ("imu.gyro_random_walk", n.gyro_random_walk, Z(MAX_NOISE)),
            (
                "imu.gyro_bias_instability",
                n.gyro_bias_instability,
                Z(MAX_NOISE),
            ),
            ("imu.accel_random_walk", n.accel_random_walk, Z(MAX_NOISE)),
            ("imu.gyro_turn_on_bias", n.gyro_turn_on_bias, Z(MAX_NOISE)),
            ("imu.accel_turn_on_bias", n.accel_turn_on_bias, Z(MAX_NOISE)),
            ("imu.gyro_scale_factor", n.gyro_scale_factor, Z(MAX_NOISE)),
            ("imu.orientation_sigma_rad", i.orientation_sigma_rad, A),
            (
                "imu.orientation_correlation_s",
                i.orientation_correlation_s,
                S,
            ),
            ("imu.orientation_interval_s", i.orientation_interval_s, S),
            ("imu.zero_rate_interval_s", i.zero_rate_interval_s, S),
            (
                "imu.zero_velocity_interval_s",
                i.zero_velocity_interval_s,
                S,
            ),
            ("wheel.ticks_per_rev", w.ticks_per_rev, P(1e9)),
            ("wheel.slip_noise_m", w.slip_noise_m, Z(MAX_NOISE)),
            (
                "wheel.speed_noise_density",
                w.speed_noise_density,
                Z(MAX_NOISE),
            ),
            (
                "wheel.lateral_noise_density",
                w.lateral_noise_density,
                Z(MAX_NOISE),
            ),
            (
                "wheel.lateral_accel_density",
                w.lateral_accel_density,
                Z(MAX_NOISE),
            ),
            (
                "wheel.vertical_noise_mps",
                w.vertical_noise_mps,
                P(MAX_NOISE),
            ),
            ("wheel.yaw_rate_noise", w.yaw_rate_noise, P(MAX_NOISE)),
            (
                "wheel.steer_yaw_rate_noise",
                w.steer_yaw_rate_noise,
                Z(MAX_NOISE),
            ),
            (
                "wheel.standstill_speed_mps",
                w.standstill_speed_mps,
                Z(MAX_SPEED),
            ),
            ("wheel.standstill_rate", w.standstill_rate, Z(MAX_SPEED)),
            (
                "wheel.standstill_gyro_rate",
                w.standstill_gyro_rate,
                Z(MAX_SPEED),
            ),
            (
                "wheel.standstill_accel_mps2",
                w.standstill_accel_mps2,
                Z(MAX_SPEED),
            ),
        ]
    }

    /// The slip gates, rest and GNSS keys with their ranges, in the order they are checked.
    fn gate_and_gnss_ranges(&self) -> Vec<(&'static str, f64, Range)> {
        use Range::{NonNegative as Z, Positive as P, Span as S};
        let (s, g) = (&self.slip, &self.gnss);
        vec![
            ("slip.nis_gate", s.nis_gate, P(MAX_GATE)),
            ("slip.reject_gate", s.reject_gate, P(MAX_GATE)),
            ("slip.nis_window_gate", s.nis_window_gate, P(MAX_GATE)),
            ("slip.inflation", s.inflation, P(1e6)),
            (
                "slip.front_rear_slip_ratio",
                s.front_rear_slip_ratio,
                P(10.0),
            ),
            ("slip.front_rear_cusum_h", s.front_rear_cusum_h, P(MAX_GATE)),
            (
                "slip.front_rear_min_speed_mps",
                s.front_rear_min_speed_mps,
                Z(MAX_SPEED),
            ),
            ("slip.hold_s", s.hold_s, S),
            ("slip.min_speed_mps", s.min_speed_mps, Z(MAX_SPEED)),
            ("rest.min_duration_s", self.rest.min_duration_s, S),
            ("sensors.gnss_sigma_m", self.sensors.gnss_sigma_m, P(1e4)),
            (
                "sensors.gnss_reject_nis",
                self.sensors.gnss_reject_nis,
                P(MAX_GATE),
            ),
            (
                "gnss.align_min_distance_m",
                g.align_min_distance_m,
                P(MAX_DISTANCE_M),
            ),
            ("gnss.align_max_rms_m", g.align_max_rms_m, P(1e4)),
            ("gnss.unknown_sigma_m", g.unknown_sigma_m, P(1e4)),
        ]
    }

    /// The calibration priors and random walks and the initial uncertainty, with their ranges.
    fn calibration_and_init_ranges(&self) -> Vec<(&'static str, f64, Range)> {
        use Range::{Angle as A, NonNegative as Z, Positive as P};
        let (c, i) = (&self.calibration, &self.init);
        vec![
            (
                "calibration.wheel_scale_prior",
                c.wheel_scale_prior,
                P(10.0),
            ),
            (
                "calibration.wheel_scale_sigma",
                c.wheel_scale_sigma,
                Z(10.0),
            ),
            (
                "calibration.wheel_scale_random_walk",
                c.wheel_scale_random_walk,
                Z(MAX_NOISE),
            ),
            ("calibration.track_sigma_m", c.track_sigma_m, Z(100.0)),
            (
                "calibration.track_random_walk",
                c.track_random_walk,
                Z(MAX_NOISE),
            ),
            (
                "calibration.steer_offset_sigma_rad",
                c.steer_offset_sigma_rad,
                A,
            ),
            (
                "calibration.steer_offset_random_walk",
                c.steer_offset_random_walk,
                Z(MAX_NOISE),
            ),
            ("calibration.steer_gain_sigma", c.steer_gain_sigma, Z(10.0)),
            (
                "calibration.steer_gain_random_walk",
                c.steer_gain_random_walk,
                Z(MAX_NOISE),
            ),
            (
                "calibration.gyro_scale_random_walk",
                c.gyro_scale_random_walk,
                Z(MAX_NOISE),
            ),
            (
                "calibration.sideslip_coeff",
                c.sideslip_coeff,
                Range::Within(1.0),
            ),
            ("calibration.sideslip_sigma", c.sideslip_sigma, Z(10.0)),
            (
                "calibration.sideslip_random_walk",
                c.sideslip_random_walk,
                Z(MAX_NOISE),
            ),
            ("init.position_sigma_m", i.position_sigma_m, Z(1e4)),
            ("init.yaw_sigma_rad", i.yaw_sigma_rad, A),
            ("init.roll_pitch_sigma_rad", i.roll_pitch_sigma_rad, A),
            (
                "init.velocity_sigma_mps",
                i.velocity_sigma_mps,
                Z(MAX_SPEED),
            ),
        ]
    }

    /// The sensor choices a filter can run with: wheels or an accelerometer; inertial
    /// propagation only with an accelerometer.
    fn check_sensor_combination(&self) -> Result<(), ConfigError> {
        if self.sensors.wheel == WheelSource::Off && !self.sensors.accel {
            return Err(ConfigError::Invalid {
                key: "sensors.wheel",
                value: "\"off\"".into(),
                why: "without an accelerometer the planar filter needs wheels".into(),
            });
        }
        if self.propagation == Some(Propagation::Inertial) && !self.sensors.accel {
            return Err(ConfigError::Invalid {
                key: "propagation",
                value: "\"inertial\"".into(),
                why: "inertial propagation needs sensors.accel = true".into(),
            });
        }
        // every topic a sensor in use is read from must be named
        let (s, t) = (&self.sensors, &self.topics);
        for (used, key, topic, by) in [
            (
                s.wheel == WheelSource::Odometry,
                "topics.wheel_odom",
                &t.wheel_odom,
                "sensors.wheel = \"odometry\"",
            ),
            (
                s.wheel == WheelSource::JointStates,
                "topics.joint_states",
                &t.joint_states,
                "sensors.wheel = \"joint-states\"",
            ),
            (
                s.gyro || s.accel || s.orientation,
                "topics.imu",
                &t.imu,
                "sensors.gyro, accel or orientation",
            ),
            (s.gnss, "topics.gnss", &t.gnss, "sensors.gnss = true"),
        ] {
            if used && t_is_empty(topic) {
                return Err(ConfigError::Invalid {
                    key,
                    value: format!("{topic:?}"),
                    why: format!("{by} reads this topic: give its name"),
                });
            }
        }
        Ok(())
    }
}

/// A topic name that names nothing (empty, or only `/` and blanks).
fn t_is_empty(topic: &str) -> bool {
    topic.trim().trim_start_matches('/').is_empty()
}

/// The range a numeric key must lie in (every one finite).
#[derive(Clone, Copy)]
enum Range {
    /// > 0 and ≤ the ceiling.
    Positive(f64),
    /// ≥ 0 and ≤ the ceiling.
    NonNegative(f64),
    /// |v| ≤ the bound.
    Within(f64),
    /// An angle σ: ≥ 0 and at most one turn.
    Angle,
    /// An angle of the shared table (within one turn).
    SignedAngle,
    /// A position of the shared table (within ±1e7 m).
    Distance,
    /// A time of the shared table (0 to a year).
    Span,
    /// 0 (off) or a rate of the shared table.
    RateOrZero,
}

/// `v` held to `range`, as an error naming `key` and the value.
fn check(key: &'static str, v: f64, range: Range) -> Result<(), ConfigError> {
    let shared = |r: Result<f64, LimitError>| r.map(|_| ()).map_err(|e| e.rule);
    let held = |ok: bool, rule: String| {
        if ok && v.is_finite() {
            Ok(())
        } else {
            Err(format!("must be a finite number {rule}"))
        }
    };
    let verdict = match range {
        Range::Positive(hi) => held(v > 0.0 && v <= hi, format!("above 0 and at most {hi}")),
        Range::NonNegative(hi) => held(v >= 0.0 && v <= hi, format!("from 0 to {hi}")),
        Range::Within(b) => held(v.abs() <= b, format!("within ±{b}")),
        Range::Angle => held(
            (0.0..=MAX_ANGLE_RAD).contains(&v),
            format!("of radians from 0 to {MAX_ANGLE_RAD:.6} (one turn)"),
        ),
        Range::SignedAngle => shared(limits::angle_rad(key, v)),
        Range::Distance => shared(limits::distance_m(key, v)),
        Range::Span => shared(limits::span_s(key, v)),
        Range::RateOrZero if v == 0.0 => Ok(()),
        Range::RateOrZero => shared(limits::rate_hz(key, v))
            .map_err(|r| format!("{r} (or 0: one estimate per propagation step)")),
    };
    verdict.map_err(|why| ConfigError::Invalid {
        key,
        value: limits::show(v),
        why,
    })
}

/// Every key in order; the first outside its range is the error.
fn check_all(keys: &[(&'static str, f64, Range)]) -> Result<(), ConfigError> {
    keys.iter()
        .try_for_each(|&(key, v, range)| check(key, v, range))
}

/// Each entry of a vector key (`init.position`, an angle triple) held to `range`; the error
/// shows the whole vector and names the entry.
fn check_each(key: &'static str, v: &[f64; 3], range: Range) -> Result<(), ConfigError> {
    for (k, &x) in v.iter().enumerate() {
        if let Err(ConfigError::Invalid { why, .. }) = check(key, x, range) {
            return Err(ConfigError::Invalid {
                key,
                value: format!("{v:?}"),
                why: format!("entry {k} ({}): {why}", limits::show(x)),
            });
        }
    }
    Ok(())
}

impl EskfConfig {
    /// The file's `frames.transforms`, each parsed and range-checked
    /// ([`crate::frames::parse_transform`]) and held together ([`GivenTransforms`]: an edge
    /// given twice with different values, or contradicting a chain of the others, is refused
    /// naming both entries).
    pub fn given_transforms(&self) -> Result<GivenTransforms, ConfigError> {
        let mut given = GivenTransforms::new();
        for (i, t) in self.frames.transforms.iter().enumerate() {
            let tf = crate::frames::parse_transform(t).map_err(ConfigError::Transform)?;
            given
                .add(format!("frames.transforms entry {i} \"{t}\""), &tf)
                .map_err(ConfigError::Transform)?;
        }
        Ok(given)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn issue14_orientation_interval_must_be_a_finite_non_negative_time() {
        let mut cfg = EskfConfig::for_sensor_set("wheel+imu", ImuProfile::Industrial).expect("set");
        assert!(cfg.validate().is_ok());
        for bad in [-0.1, f64::NAN, f64::INFINITY] {
            cfg.imu.orientation_interval_s = bad;
            let e = cfg.validate().expect_err("refused").to_string();
            assert!(
                e.contains("imu.orientation_interval_s") && e.contains(&bad.to_string()),
                "{e}"
            );
        }
        // 0 fuses every sample
        cfg.imu.orientation_interval_s = 0.0;
        assert!(cfg.validate().is_ok());
        // and the key is read from TOML, unknown neighbours still refused
        let c = EskfConfig::from_toml_str("[imu]\norientation_interval_s = 0.25\n").expect("toml");
        assert_eq!(c.imu.orientation_interval_s, 0.25);
        assert!(EskfConfig::from_toml_str("[imu]\norientation_interval = 0.25\n").is_err());
    }

    #[test]
    fn issue30_the_gyro_bias_instability_is_a_finite_non_negative_rate() {
        let mut cfg =
            EskfConfig::for_sensor_set("wheel+gyro", ImuProfile::Industrial).expect("set");
        // the profile's 8 °/h unless given
        assert_eq!(cfg.imu.resolve().gyro_bias_instability, 3.9e-5);
        for bad in [-0.5, f64::NAN, f64::INFINITY] {
            cfg.imu.gyro_bias_instability = Some(bad);
            let e = cfg.validate().expect_err("refused").to_string();
            assert!(
                e.contains("imu.gyro_bias_instability") && e.contains(&bad.to_string()),
                "{e}"
            );
        }
        cfg.imu.gyro_bias_instability = Some(0.0);
        assert!(cfg.validate().is_ok());
        let c = EskfConfig::from_toml_str(
            "[imu]\nprofile = \"tactical\"\ngyro_bias_instability = 2e-6\n",
        )
        .expect("toml");
        assert_eq!(c.imu.resolve().gyro_bias_instability, 2e-6);
        let t = EskfConfig::from_toml_str("[imu]\nprofile = \"tactical\"\n").expect("toml");
        assert_eq!(t.imu.resolve().gyro_bias_instability, 1.2e-6);
    }

    #[test]
    fn issue16_zero_rate_interval_must_be_a_finite_non_negative_time() {
        let mut cfg =
            EskfConfig::for_sensor_set("wheel+gyro", ImuProfile::Industrial).expect("set");
        for bad in [-1e-3, f64::NAN, f64::NEG_INFINITY] {
            cfg.imu.zero_rate_interval_s = bad;
            let e = cfg.validate().expect_err("refused").to_string();
            assert!(
                e.contains("imu.zero_rate_interval_s") && e.contains(&bad.to_string()),
                "{e}"
            );
        }
        cfg.imu.zero_rate_interval_s = 0.0;
        assert!(cfg.validate().is_ok());
        let c = EskfConfig::from_toml_str("[imu]\nzero_rate_interval_s = 0.5\n").expect("toml");
        assert_eq!(c.imu.zero_rate_interval_s, 0.5);
    }

    /// The error of a TOML file, as text.
    fn toml_error(text: &str) -> String {
        EskfConfig::from_toml_str(text)
            .expect_err("refused")
            .to_string()
    }

    #[test]
    fn issue34_every_number_of_the_file_is_range_checked() {
        // S1: the values that gave a file of NaN poses.
        let e = toml_error("[init]\nposition = [nan, 0, 0]\n");
        assert!(
            e.contains("`init.position`") && e.contains("entry 0 (NaN)"),
            "{e}"
        );
        let e = toml_error("[calibration]\nwheel_scale_prior = 1e300\n");
        assert!(
            e.contains("`calibration.wheel_scale_prior` = 1e300") && e.contains("at most 10"),
            "{e}"
        );
        let e = toml_error("[calibration]\nsideslip_coeff = nan\n");
        assert!(e.contains("`calibration.sideslip_coeff` = NaN"), "{e}");
        // S1b: never checked before.
        for (text, key) in [
            (
                "[calibration]\nwheel_scale_random_walk = nan\n",
                "`calibration.wheel_scale_random_walk` = NaN",
            ),
            (
                "[calibration]\nwheel_scale_random_walk = -1\n",
                "`calibration.wheel_scale_random_walk` = -1",
            ),
            (
                "[calibration]\ngyro_scale_random_walk = inf\n",
                "`calibration.gyro_scale_random_walk` = inf",
            ),
            (
                "[imu]\nnoise_inflation = 1e300\n",
                "`imu.noise_inflation` = 1e300",
            ),
            ("[init]\nrpy = [0, 0, 1e300]\n", "`init.rpy`"),
            ("[init]\nposition = [1e8, 0, 0]\n", "`init.position`"),
            (
                "[init]\nvelocity_sigma_mps = inf\n",
                "`init.velocity_sigma_mps` = inf",
            ),
            (
                "[imu]\nbase_from_imu_rpy = [0, nan, 0]\n",
                "`imu.base_from_imu_rpy`",
            ),
            (
                "[slip]\nnis_window_gate = nan\n",
                "`slip.nis_window_gate` = NaN",
            ),
            ("[slip]\nmin_speed_mps = -1\n", "`slip.min_speed_mps` = -1"),
            (
                "[slip]\nnis_window = 100000000\n",
                "`slip.nis_window` = 100000000",
            ),
            (
                "[sensors]\ngnss_until_s = 1e300\n",
                "`sensors.gnss_until_s` = 1e300",
            ),
            (
                "[sensors]\ngnss_reject_nis = inf\n",
                "`sensors.gnss_reject_nis` = inf",
            ),
            ("output_rate_hz = 1e9\n", "`output_rate_hz` = 1000000000"),
            (
                "[wheel]\nsteer_yaw_rate_noise = nan\n",
                "`wheel.steer_yaw_rate_noise`",
            ),
            (
                "[wheel]\nstandstill_rate = 1e300\n",
                "`wheel.standstill_rate`",
            ),
            ("[gnss]\nlever_arm_m = [0, 0, 1e5]\n", "`gnss.lever_arm_m`"),
            (
                "[rest]\nmin_samples = 9000000000000000000\n",
                "`rest.min_samples` = 9000000000000000000",
            ),
        ] {
            let e = toml_error(text);
            assert!(e.contains(key), "{text}: {e}");
        }
        let e = toml_error("[frames]\ntransforms = [\"base_link imu_link 1e308 0 0 0 0 0\"]\n");
        assert!(
            e.contains("x = 1e308") && e.contains("frames.transforms"),
            "{e}"
        );
        let e = toml_error("[frames]\ntransforms = [\"base_link imu_link 0 0 0 0 0 7\"]\n");
        assert!(e.contains("yaw = 7"), "{e}");
    }

    #[test]
    fn issue34_an_empty_topic_of_a_sensor_in_use_is_named() {
        let e = toml_error("[sensors]\nwheel = \"odometry\"\ngyro = true\n[topics]\nimu = \"\"\n");
        assert!(
            e.contains("`topics.imu` = \"\"") && e.contains("sensors.gyro, accel or orientation"),
            "{e}"
        );
        let e = toml_error("[sensors]\ngnss = true\n[topics]\ngnss = \" / \"\n");
        assert!(e.contains("`topics.gnss`"), "{e}");
        // a topic of a sensor not in use may stay empty
        EskfConfig::from_toml_str(
            "[sensors]\nwheel = \"odometry\"\ngyro = true\ngnss = false\n[topics]\ngnss = \"\"\n",
        )
        .expect("gnss off");
    }

    #[test]
    fn issue34_the_ceilings_are_inclusive_and_the_shipped_file_loads() {
        let cfg = EskfConfig::from_toml_str(
            "[calibration]\nwheel_scale_prior = 10\nsideslip_coeff = -1\n\
             [init]\nposition = [1e7, -1e7, 0]\nrpy = [0, 0, 6.283185307179586]\n\
             position_sigma_m = 1e4\n[imu]\nnoise_inflation = 1e3\n",
        )
        .expect("at the ceilings");
        assert_eq!(cfg.init.position[0], 1e7);
        let husky = include_str!("../../../../../docs/examples/husky-eskf.toml");
        let c = EskfConfig::from_toml_str(husky).expect("the example loads");
        assert_eq!(c.wheel.track_m, 0.555);
        // every profile's defaults are inside the table
        for p in ["wheel", "wheel+gyro", "wheel+imu", "imu", "wheel+imu+gnss"] {
            for profile in [
                ImuProfile::Ideal,
                ImuProfile::Cheap,
                ImuProfile::Industrial,
                ImuProfile::Tactical,
            ] {
                let c = EskfConfig::for_sensor_set(p, profile).expect("set");
                c.validate()
                    .unwrap_or_else(|e| panic!("{p} {profile}: {e}"));
            }
        }
    }
}
