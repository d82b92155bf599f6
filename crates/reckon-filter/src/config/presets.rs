//! The programmatic presets for recordings made by `reckon simulate`.

use super::{ConfigError, FilterConfig, SensorConfig, SensorKind};
use crate::node::preset_rules::PresetRules;
use crate::sensor_set::{DeadReckoning, SensorSet};
use crate::state::*;

/// The presets' GNSS gate: χ² with 2 degrees of freedom at 99.9 % (x, y) …
pub const GNSS_GATE_CHI2_2D: f64 = 13.816;
/// … and with 3 (x, y, z).
pub const GNSS_GATE_CHI2_3D: f64 = 16.266;

/// Filter settings for recordings made by `reckon simulate` (DESIGN §5), by sensor-set name.
///
/// | set | inputs and masks | two_d_mode |
/// |---|---|---|
/// | `wheel` | odom0 `/odometry/wheel`: vx vy vz vyaw | true |
/// | `wheel+gyro` | odom0 as above; imu0 `/imu`: vyaw | true |
/// | `wheel+imu` | odom0 as above; imu0: roll pitch, vroll vpitch vyaw, ax ay az, gravity removed | false |
/// | `imu` | imu0: roll pitch, vroll vpitch vyaw, ax ay az, gravity removed | false |
/// | `…+gnss` | adds odom1 `/odometry/gps`: x y (and z when not two_d_mode) | as base |
///
/// Masks are in the sensor frame (the IMU's `imu_link`; the recording's `/tf_static` gives
/// `base_link → imu_link`). Everything else is rl's defaults (30 Hz, default Q, P₀ = 1e-9·I),
/// plus reckon's [`PresetRules`]: the gyro bias measured over an initial rest is removed, a
/// twist field the recording marks not measured (variance ≥ 1e3) is not fused, and the GNSS
/// input passes a χ² gate at 99.9 % ([`GNSS_GATE_CHI2_2D`]) that re-acquires after a run of
/// rejections; a wheel reading of speed 0 also fuses a zero acceleration, and the UKF is
/// constant velocity where no input measures acceleration.
pub fn preset(sensors: &str) -> Result<FilterConfig, ConfigError> {
    Ok(preset_for(sensors.parse()?))
}

/// [`preset`] for a parsed set.
pub fn preset_for(set: SensorSet) -> FilterConfig {
    let mut c = FilterConfig::default();
    let wheel = || {
        let m = mask_from_names(["vx", "vy", "vz", "vyaw"]).unwrap_or([false; STATE_SIZE]);
        SensorConfig::new(SensorKind::Odom, 0, reckon_core::msg::topics::WHEEL_ODOM, m)
    };
    let full_imu = || {
        let m = mask_from_names(["roll", "pitch", "vroll", "vpitch", "vyaw", "ax", "ay", "az"])
            .unwrap_or([false; STATE_SIZE]);
        let mut s = SensorConfig::new(SensorKind::Imu, 0, reckon_core::msg::topics::IMU, m);
        s.remove_gravitational_acceleration = true;
        s
    };
    match set.dead_reckoning {
        DeadReckoning::Wheel => {
            c.two_d_mode = true;
            c.sensors.push(wheel());
        }
        DeadReckoning::WheelGyro => {
            c.two_d_mode = true;
            c.sensors.push(wheel());
            // the mask is in the IMU's frame and rotated with its rates: all three, so that the
            // axis the mount turns into the base's vertical is the yaw rate fused (2-D mode
            // then holds roll and pitch rates at 0)
            let m = mask_from_names(["vroll", "vpitch", "vyaw"]).unwrap_or([false; STATE_SIZE]);
            c.sensors.push(SensorConfig::new(
                SensorKind::Imu,
                0,
                reckon_core::msg::topics::IMU,
                m,
            ));
        }
        DeadReckoning::WheelImu => {
            c.sensors.push(wheel());
            c.sensors.push(full_imu());
        }
        DeadReckoning::Imu => c.sensors.push(full_imu()),
    }
    if set.gnss {
        let names: &[&str] = if c.two_d_mode {
            &["x", "y"]
        } else {
            &["x", "y", "z"]
        };
        let m = mask_from_names(names.iter().copied()).unwrap_or([false; STATE_SIZE]);
        let index = c
            .sensors
            .iter()
            .filter(|s| s.kind == SensorKind::Odom)
            .count();
        let mut gnss = SensorConfig::new(SensorKind::Odom, index, reckon_core::msg::topics::GPS, m);
        // the innovation gate: χ² at 99.9 % on the fix's own covariance plus the state's
        gnss.pose_rejection_threshold = if c.two_d_mode {
            GNSS_GATE_CHI2_2D
        } else {
            GNSS_GATE_CHI2_3D
        }
        .sqrt();
        c.sensors.push(gnss);
    }
    c.preset_rules = Some(PresetRules::default());
    c
}
