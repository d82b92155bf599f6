//! Which ESKF capabilities a configuration (and, at the end of a run, the recording) leaves
//! off, and why: a feature that needs an absent sensor is switched off instead of fed zeros,
//! and `fuse --json` lists it under `disabled`.

use serde::Serialize;

use super::config::{EskfConfig, VehicleKind, WheelSource};
use super::filter::WheelScaleMode;

/// One capability that does not run, with the reason.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Disabled {
    pub feature: &'static str,
    pub reason: String,
}

fn off(feature: &'static str, reason: impl Into<String>) -> Disabled {
    Disabled {
        feature,
        reason: reason.into(),
    }
}

/// What `cfg` switches off before any data are seen.
pub fn disabled_by_config(cfg: &EskfConfig) -> Vec<Disabled> {
    let s = &cfg.sensors;
    let kind = cfg.vehicle;
    let mut v = Vec::new();
    let wheel_yaw = wheel_yaw_rate_measured(cfg);
    if s.wheel == WheelSource::Off {
        v.push(off("wheels", "sensors.wheel = \"off\""));
    }
    if s.wheel != WheelSource::Off && !wheel_yaw {
        let why = if !s.gyro {
            "needs a gyro to compare with (sensors.gyro = false)".to_string()
        } else if s.wheel == WheelSource::Odometry && !s.wheel_yaw_rate {
            "sensors.wheel_yaw_rate = false: the odometry's angular z is not measured".to_string()
        } else {
            "no wheel yaw rate".to_string()
        };
        v.push(off(
            "wheel_yaw_rate",
            format!("{why} (no yaw-rate slip test, no track-width calibration)"),
        ));
    }
    let front_rear_why = match (kind, s.wheel) {
        (VehicleKind::Ackermann, WheelSource::JointStates) => None,
        (VehicleKind::Ackermann, _) => Some(
            "needs front and rear wheel rates on /joint_states (sensors.wheel = \"joint-states\")"
                .to_string(),
        ),
        (k, _) => Some(format!(
            "vehicle = \"{}\" has no free-rolling axle",
            k.name()
        )),
    };
    if let Some(why) = front_rear_why {
        v.push(off("front_rear_slip", why.clone()));
        v.push(off("front_axle_speed", why));
    }
    let steer_why = match (kind, s.wheel) {
        (VehicleKind::Ackermann, WheelSource::JointStates) => None,
        (VehicleKind::Ackermann, _) => Some(
            "needs a steering angle on /joint_states (sensors.wheel = \"joint-states\")"
                .to_string(),
        ),
        (k, _) => Some(format!("vehicle = \"{}\" does not steer", k.name())),
    };
    if let Some(why) = steer_why {
        v.push(off("steering_calibration", why.clone()));
        v.push(off("steering_yaw_rate", why));
    }
    if kind != VehicleKind::Ackermann && s.wheel != WheelSource::Off {
        v.push(off(
            "sideslip",
            format!(
                "vehicle = \"{}\": the tyre sideslip model is for steered axles",
                kind.name()
            ),
        ));
    }
    if !s.accel {
        v.push(off(
            "accel_bias",
            "no accelerometer (sensors.accel = false)",
        ));
    }
    if !s.gyro {
        v.push(off("gyro_bias", "no gyro (sensors.gyro = false)"));
    }
    if !s.gnss {
        v.push(off("gnss", "sensors.gnss = false"));
        v.push(off("heading_alignment", "no GNSS (sensors.gnss = false)"));
    }
    if !cfg.rest.enabled {
        v.push(off("rest_calibration", "rest.enabled = false"));
    }
    v
}

/// Whether the wheel yaw rate is compared with the gyro.
pub fn wheel_yaw_rate_measured(cfg: &EskfConfig) -> bool {
    let s = &cfg.sensors;
    s.gyro
        && match s.wheel {
            WheelSource::Off => false,
            WheelSource::Odometry => s.wheel_yaw_rate,
            WheelSource::JointStates => true,
        }
}

/// A variance at or above this marks a field as not measured (robot_localization's convention:
/// e.g. a vehicle bus without yaw rate publishes `twist.covariance[35] = 1000`).
pub const NOT_MEASURED_VARIANCE: f64 = 1e3;

/// The calibration switches `cfg` asks for, less what its sensors and vehicle cannot observe.
pub fn effective_mask(cfg: &EskfConfig) -> super::filter::CalibrationMask {
    let c = cfg;
    let mut mask = c.calibration.mask();
    if !c.sensors.gyro {
        mask.gyro_bias = false;
        mask.gyro_z_scale = false;
    }
    if !c.sensors.accel {
        mask.accel_bias = false;
    }
    if c.sensors.wheel == WheelSource::Off {
        mask.wheel_scale = WheelScaleMode::Off;
        mask.track_width = false;
        mask.steering = false;
        mask.sideslip = false;
    }
    if c.sensors.wheel == WheelSource::Odometry {
        mask.steering = false;
        if mask.wheel_scale == WheelScaleMode::LeftRight {
            mask.wheel_scale = WheelScaleMode::Common;
        }
    }
    if !wheel_yaw_rate_measured(c) {
        mask.track_width = false;
    }
    if c.vehicle != VehicleKind::Ackermann {
        mask.steering = false;
        mask.sideslip = false;
    }
    mask
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(v: &[Disabled]) -> Vec<&'static str> {
        v.iter().map(|d| d.feature).collect()
    }

    #[test]
    fn twist_only_skid_steer_lists_what_it_cannot_do() {
        let cfg = EskfConfig::from_toml_str(
            "vehicle = \"skid-steer\"\n[sensors]\nwheel_yaw_rate = false\ngnss = false\n",
        )
        .unwrap();
        let d = disabled_by_config(&cfg);
        let n = names(&d);
        for f in [
            "wheel_yaw_rate",
            "front_rear_slip",
            "steering_calibration",
            "sideslip",
            "accel_bias",
            "gnss",
        ] {
            assert!(n.contains(&f), "{f} missing from {n:?}");
        }
        assert!(d.iter().any(|x| x.reason.contains("skid-steer")));
        let m = effective_mask(&cfg);
        assert!(!m.track_width && !m.steering && !m.sideslip && !m.accel_bias);
        assert!(m.gyro_bias);
    }

    #[test]
    fn ackermann_with_joint_states_keeps_slip_and_steering() {
        let cfg = EskfConfig::from_toml_str("[sensors]\nwheel = \"joint-states\"\n").unwrap();
        let n = names(&disabled_by_config(&cfg));
        assert!(!n.contains(&"front_rear_slip") && !n.contains(&"steering_calibration"));
        assert!(!n.contains(&"wheel_yaw_rate"));
    }
}
