//! [`EskfConfig::validate`]: every key's range, checked once after parsing, each error naming
//! the key and its value.

use super::*;

impl EskfConfig {
    /// Checks ranges; errors name the key and value.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_all(&self.sensor_and_noise_ranges())?;
        if self.slip.nis_window == 0 {
            return Err(ConfigError::Invalid {
                key: "slip.nis_window",
                value: "0".into(),
                why: "must be at least 1 (the number of wheel NIS values summed)",
            });
        }
        check_all(&self.gate_and_gnss_ranges())?;
        if !self.gnss.lever_arm_m.iter().all(|v| v.is_finite()) {
            return Err(ConfigError::Invalid {
                key: "gnss.lever_arm_m",
                value: format!("{:?}", self.gnss.lever_arm_m),
                why: "must be finite",
            });
        }
        for t in &self.frames.transforms {
            if let Err(e) = crate::eskf::mount::parse_transform(t) {
                return Err(ConfigError::Transform(e));
            }
        }
        self.check_sensor_combination()
    }

    /// The geometry, rates and noise keys with their bounds, in the order they are checked.
    fn sensor_and_noise_ranges(&self) -> Vec<(&'static str, f64, Bound)> {
        use Bound::{NonNegative as Z, Positive as P};
        let n = self.imu.resolve();
        let (w, c) = (&self.wheel, &self.calibration);
        vec![
            ("wheel.wheel_radius_m", w.wheel_radius_m, P),
            ("wheel.track_m", w.track_m, P),
            ("wheel.wheelbase_m", w.wheelbase_m, P),
            ("calibration.wheel_scale_prior", c.wheel_scale_prior, P),
            ("output_rate_hz", self.output_rate_hz, Z),
            ("imu.noise_inflation", self.imu.noise_inflation, Z),
            ("imu.gyro_noise_density", n.gyro_noise_density, P),
            ("imu.accel_noise_density", n.accel_noise_density, P),
            ("imu.gyro_random_walk", n.gyro_random_walk, Z),
            ("imu.accel_random_walk", n.accel_random_walk, Z),
            ("imu.gyro_turn_on_bias", n.gyro_turn_on_bias, Z),
            ("imu.accel_turn_on_bias", n.accel_turn_on_bias, Z),
            ("imu.gyro_scale_factor", n.gyro_scale_factor, Z),
            ("wheel.speed_noise_density", w.speed_noise_density, Z),
            ("wheel.slip_noise_m", w.slip_noise_m, Z),
            ("wheel.lateral_noise_density", w.lateral_noise_density, Z),
            ("wheel.lateral_accel_density", w.lateral_accel_density, Z),
            ("wheel.standstill_accel_mps2", w.standstill_accel_mps2, Z),
            ("calibration.wheel_scale_sigma", c.wheel_scale_sigma, Z),
            ("calibration.track_sigma_m", c.track_sigma_m, Z),
            ("init.position_sigma_m", self.init.position_sigma_m, Z),
            ("init.yaw_sigma_rad", self.init.yaw_sigma_rad, Z),
            (
                "imu.orientation_correlation_s",
                self.imu.orientation_correlation_s,
                Z,
            ),
            (
                "imu.orientation_interval_s",
                self.imu.orientation_interval_s,
                Z,
            ),
            ("imu.zero_rate_interval_s", self.imu.zero_rate_interval_s, Z),
            (
                "imu.zero_velocity_interval_s",
                self.imu.zero_velocity_interval_s,
                Z,
            ),
            (
                "slip.front_rear_min_speed_mps",
                self.slip.front_rear_min_speed_mps,
                Z,
            ),
            ("slip.hold_s", self.slip.hold_s, Z),
            ("sensors.gnss_sigma_m", self.sensors.gnss_sigma_m, P),
        ]
    }

    /// The slip gates, rest and GNSS keys with their bounds, in the order they are checked.
    fn gate_and_gnss_ranges(&self) -> Vec<(&'static str, f64, Bound)> {
        use Bound::{NonNegative as Z, Positive as P};
        let (w, s, g) = (&self.wheel, &self.slip, &self.gnss);
        vec![
            ("wheel.ticks_per_rev", w.ticks_per_rev, P),
            ("wheel.yaw_rate_noise", w.yaw_rate_noise, P),
            ("wheel.vertical_noise_mps", w.vertical_noise_mps, P),
            (
                "imu.orientation_sigma_rad",
                self.imu.orientation_sigma_rad,
                P,
            ),
            ("slip.nis_gate", s.nis_gate, P),
            ("slip.reject_gate", s.reject_gate, P),
            ("slip.inflation", s.inflation, P),
            ("slip.front_rear_slip_ratio", s.front_rear_slip_ratio, P),
            ("slip.front_rear_cusum_h", s.front_rear_cusum_h, P),
            ("rest.min_duration_s", self.rest.min_duration_s, Z),
            ("gnss.align_min_distance_m", g.align_min_distance_m, P),
            ("gnss.align_max_rms_m", g.align_max_rms_m, P),
            ("gnss.unknown_sigma_m", g.unknown_sigma_m, P),
        ]
    }

    /// The sensor choices a filter can run with: wheels or an accelerometer; inertial
    /// propagation only with an accelerometer.
    fn check_sensor_combination(&self) -> Result<(), ConfigError> {
        if self.sensors.wheel == WheelSource::Off && !self.sensors.accel {
            return Err(ConfigError::Invalid {
                key: "sensors.wheel",
                value: "\"off\"".into(),
                why: "without an accelerometer the planar filter needs wheels",
            });
        }
        if self.propagation == Some(Propagation::Inertial) && !self.sensors.accel {
            return Err(ConfigError::Invalid {
                key: "propagation",
                value: "\"inertial\"".into(),
                why: "inertial propagation needs sensors.accel = true",
            });
        }
        Ok(())
    }
}

/// The range a numeric key must lie in.
#[derive(Clone, Copy)]
enum Bound {
    /// Finite and > 0.
    Positive,
    /// Finite and ≥ 0.
    NonNegative,
}

/// The first key outside its bound, as an error naming it and its value.
fn check_all(keys: &[(&'static str, f64, Bound)]) -> Result<(), ConfigError> {
    for &(key, v, bound) in keys {
        let (ok, why) = match bound {
            Bound::Positive => (v > 0.0, "must be a finite number > 0"),
            Bound::NonNegative => (v >= 0.0, "must be a finite number ≥ 0"),
        };
        if !(v.is_finite() && ok) {
            return Err(ConfigError::Invalid {
                key,
                value: v.to_string(),
                why,
            });
        }
    }
    Ok(())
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
}
