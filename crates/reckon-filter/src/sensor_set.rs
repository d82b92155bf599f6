//! The sensor sets of the thesis' table 4.1 (and `+gnss`), parsed once for every filter.
//!
//! A set is written as its parts joined by `+`, in any order and case, with spaces allowed
//! around them: `wheel`, `gyro`, `imu` (gyro, accelerometer and attitude), `gnss`. The sets
//! that exist are `wheel`, `wheel+gyro`, `wheel+imu` and `imu`, each optionally with `gnss`;
//! [`SensorSet`]'s `Display` writes that canonical form. The rl presets
//! ([`crate::config::preset`]) and the ESKF defaults
//! ([`crate::eskf::EskfConfig::for_sensor_set`]) both read a set through this one parser.

use std::fmt;
use std::str::FromStr;

/// The dead-reckoning sensors of a set (without GNSS).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum DeadReckoning {
    /// Wheel odometry alone.
    Wheel,
    /// Wheel odometry and a z gyro.
    WheelGyro,
    /// Wheel odometry and a full IMU.
    WheelImu,
    /// A full IMU alone.
    Imu,
}

/// A sensor set: its dead-reckoning sensors and whether GNSS is fused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SensorSet {
    pub dead_reckoning: DeadReckoning,
    pub gnss: bool,
}

impl SensorSet {
    /// The thesis' four sets (table 4.1 rows), without GNSS.
    pub const THESIS: [SensorSet; 4] = [
        SensorSet::new(DeadReckoning::Wheel),
        SensorSet::new(DeadReckoning::WheelGyro),
        SensorSet::new(DeadReckoning::WheelImu),
        SensorSet::new(DeadReckoning::Imu),
    ];

    /// `dead_reckoning` without GNSS.
    pub const fn new(dead_reckoning: DeadReckoning) -> Self {
        SensorSet {
            dead_reckoning,
            gnss: false,
        }
    }

    /// Whether the set has wheel odometry.
    pub fn has_wheel(self) -> bool {
        !matches!(self.dead_reckoning, DeadReckoning::Imu)
    }

    /// Whether the set has a gyro (alone or in a full IMU).
    pub fn has_gyro(self) -> bool {
        !matches!(self.dead_reckoning, DeadReckoning::Wheel)
    }

    /// Whether the set has a full IMU (accelerometer and attitude too).
    pub fn has_full_imu(self) -> bool {
        matches!(
            self.dead_reckoning,
            DeadReckoning::WheelImu | DeadReckoning::Imu
        )
    }
}

impl fmt::Display for SensorSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self.dead_reckoning {
            DeadReckoning::Wheel => "wheel",
            DeadReckoning::WheelGyro => "wheel+gyro",
            DeadReckoning::WheelImu => "wheel+imu",
            DeadReckoning::Imu => "imu",
        })?;
        if self.gnss {
            f.write_str("+gnss")?;
        }
        Ok(())
    }
}

/// Why a name is not a sensor set (the message names the name and what exists).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "'{name}' is not a sensor set: {why} (sets: wheel, wheel+gyro, wheel+imu, imu, each \
     optionally +gnss; parts in any order)"
)]
pub struct SensorSetError {
    pub name: String,
    pub why: String,
}

impl FromStr for SensorSet {
    type Err = SensorSetError;

    fn from_str(name: &str) -> Result<Self, Self::Err> {
        let err = |why: String| SensorSetError {
            name: name.to_string(),
            why,
        };
        let (mut wheel, mut gyro, mut imu, mut gnss) = (false, false, false, false);
        for part in name.split('+') {
            let p = part.trim().to_ascii_lowercase();
            let flag = match p.as_str() {
                "wheel" => &mut wheel,
                "gyro" => &mut gyro,
                "imu" => &mut imu,
                "gnss" => &mut gnss,
                "" => return Err(err("an empty part".into())),
                other => return Err(err(format!("unknown part '{other}'"))),
            };
            if *flag {
                return Err(err(format!("'{p}' given twice")));
            }
            *flag = true;
        }
        let dead_reckoning = match (wheel, gyro, imu) {
            (_, true, true) => return Err(err("a full imu includes the gyro".into())),
            (true, false, false) => DeadReckoning::Wheel,
            (true, true, false) => DeadReckoning::WheelGyro,
            (true, false, true) => DeadReckoning::WheelImu,
            (false, false, true) => DeadReckoning::Imu,
            (false, true, false) => {
                return Err(err("a gyro alone cannot dead-reckon a position".into()));
            }
            (false, false, false) => return Err(err("no dead-reckoning sensor".into())),
        };
        Ok(SensorSet {
            dead_reckoning,
            gnss,
        })
    }
}

impl serde::Serialize for SensorSet {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for SensorSet {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn issue16_any_order_and_case_parse_to_the_same_set() {
        let want = SensorSet {
            dead_reckoning: DeadReckoning::WheelGyro,
            gnss: true,
        };
        for s in [
            "wheel+gyro+gnss",
            "gyro+wheel+gnss",
            "GNSS+Gyro+Wheel",
            " wheel + gyro + gnss ",
        ] {
            assert_eq!(s.parse::<SensorSet>(), Ok(want), "{s}");
        }
        assert_eq!(want.to_string(), "wheel+gyro+gnss");
        for set in SensorSet::THESIS {
            assert_eq!(set.to_string().parse::<SensorSet>(), Ok(set));
        }
    }

    #[test]
    fn sets_that_do_not_exist_are_refused_with_the_reason() {
        for (s, why) in [
            ("gyro", "gyro alone"),
            ("gnss", "no dead-reckoning"),
            ("wheel+gyro+imu", "includes the gyro"),
            ("wheel+wheel", "twice"),
            ("wheel+lidar", "unknown part 'lidar'"),
            ("wheel++gnss", "empty part"),
            ("", "empty part"),
        ] {
            let e = s.parse::<SensorSet>().expect_err(s).to_string();
            assert!(e.contains(why) && e.contains(&format!("'{s}'")), "{s}: {e}");
        }
    }

    #[test]
    fn parts_of_each_set() {
        let [w, wg, wi, i] = SensorSet::THESIS;
        assert!(w.has_wheel() && !w.has_gyro() && !w.has_full_imu());
        assert!(wg.has_wheel() && wg.has_gyro() && !wg.has_full_imu());
        assert!(wi.has_wheel() && wi.has_gyro() && wi.has_full_imu());
        assert!(!i.has_wheel() && i.has_gyro() && i.has_full_imu());
    }
}
