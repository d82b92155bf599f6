//! [`EskfConfig::validate`]: every key's range, checked once after parsing, each error naming
//! the key and its value.

use super::*;

impl EskfConfig {
    /// Checks ranges; errors name the key and value.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let pos = |key: &'static str, v: f64| -> Result<(), ConfigError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ConfigError::Invalid {
                    key,
                    value: v.to_string(),
                    why: "must be a finite number > 0",
                })
            }
        };
        let nonneg = |key: &'static str, v: f64| -> Result<(), ConfigError> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(ConfigError::Invalid {
                    key,
                    value: v.to_string(),
                    why: "must be a finite number ≥ 0",
                })
            }
        };
        pos("wheel.wheel_radius_m", self.wheel.wheel_radius_m)?;
        pos("wheel.track_m", self.wheel.track_m)?;
        pos("wheel.wheelbase_m", self.wheel.wheelbase_m)?;
        pos(
            "calibration.wheel_scale_prior",
            self.calibration.wheel_scale_prior,
        )?;
        nonneg("output_rate_hz", self.output_rate_hz)?;
        nonneg("imu.noise_inflation", self.imu.noise_inflation)?;
        let n = self.imu.resolve();
        for (k, v) in [
            ("imu.gyro_noise_density", n.gyro_noise_density),
            ("imu.accel_noise_density", n.accel_noise_density),
        ] {
            pos(k, v)?;
        }
        for (k, v) in [
            ("imu.gyro_random_walk", n.gyro_random_walk),
            ("imu.accel_random_walk", n.accel_random_walk),
            ("imu.gyro_turn_on_bias", n.gyro_turn_on_bias),
            ("imu.accel_turn_on_bias", n.accel_turn_on_bias),
            ("imu.gyro_scale_factor", n.gyro_scale_factor),
            ("wheel.speed_noise_density", self.wheel.speed_noise_density),
            ("wheel.slip_noise_m", self.wheel.slip_noise_m),
            (
                "wheel.lateral_noise_density",
                self.wheel.lateral_noise_density,
            ),
            (
                "wheel.lateral_accel_density",
                self.wheel.lateral_accel_density,
            ),
            (
                "wheel.standstill_accel_mps2",
                self.wheel.standstill_accel_mps2,
            ),
            (
                "calibration.wheel_scale_sigma",
                self.calibration.wheel_scale_sigma,
            ),
            ("calibration.track_sigma_m", self.calibration.track_sigma_m),
            ("init.position_sigma_m", self.init.position_sigma_m),
            ("init.yaw_sigma_rad", self.init.yaw_sigma_rad),
            (
                "imu.orientation_correlation_s",
                self.imu.orientation_correlation_s,
            ),
            (
                "imu.orientation_interval_s",
                self.imu.orientation_interval_s,
            ),
            ("imu.zero_rate_interval_s", self.imu.zero_rate_interval_s),
            (
                "imu.zero_velocity_interval_s",
                self.imu.zero_velocity_interval_s,
            ),
            (
                "slip.front_rear_min_speed_mps",
                self.slip.front_rear_min_speed_mps,
            ),
            ("slip.hold_s", self.slip.hold_s),
        ] {
            nonneg(k, v)?;
        }
        pos("sensors.gnss_sigma_m", self.sensors.gnss_sigma_m)?;
        if self.slip.nis_window == 0 {
            return Err(ConfigError::Invalid {
                key: "slip.nis_window",
                value: "0".into(),
                why: "must be at least 1 (the number of wheel NIS values summed)",
            });
        }
        for (k, v) in [
            ("wheel.ticks_per_rev", self.wheel.ticks_per_rev),
            ("wheel.yaw_rate_noise", self.wheel.yaw_rate_noise),
            ("wheel.vertical_noise_mps", self.wheel.vertical_noise_mps),
            ("imu.orientation_sigma_rad", self.imu.orientation_sigma_rad),
            ("slip.nis_gate", self.slip.nis_gate),
            ("slip.reject_gate", self.slip.reject_gate),
            ("slip.inflation", self.slip.inflation),
            (
                "slip.front_rear_slip_ratio",
                self.slip.front_rear_slip_ratio,
            ),
            ("slip.front_rear_cusum_h", self.slip.front_rear_cusum_h),
        ] {
            pos(k, v)?;
        }
        nonneg("rest.min_duration_s", self.rest.min_duration_s)?;
        pos("gnss.align_min_distance_m", self.gnss.align_min_distance_m)?;
        pos("gnss.align_max_rms_m", self.gnss.align_max_rms_m)?;
        pos("gnss.unknown_sigma_m", self.gnss.unknown_sigma_m)?;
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
