//! The search space: which sensor sets, grades, resolutions, rates and filters `advise` tries.
//!
//! A configuration is one sensor set, one filter and, for the sensors the set uses, one IMU
//! grade and rate, one encoder resolution and rate, and (between-fix scenarios) one GNSS rate.
//! Sensor sets combine a wheel-odometry variant with the filter presets:
//! - `wheel`: the two encoders of the non-steered axle (differential odometry);
//! - `wheel+steer`: those two encoders and a steering-angle sensor (steering odometry);
//! - `wheel4+steer`: four encoders and a steering-angle sensor (least-squares odometry);
//!
//! each alone, `+gyro` (the IMU's yaw rate only) or `+imu` (the whole IMU), and `imu` alone;
//! in a scenario with a `[gnss]` table every set also fuses GNSS (`+gnss`) until its outage.
//!
//! Defaults (overridable in `space.toml`, unknown keys rejected): all ten sets, filters
//! ekf/ukf/eskf, IMU grades cheap/industrial/tactical at 100 and 200 Hz, encoders of 256,
//! 1024, 4096 and 16384 ticks/rev at 50 Hz, and GNSS at 1, 5 and 10 Hz (only with `[gnss]`).
//! `[imu_datasheet.NAME]` tables add IMU grades from datasheet numbers: the keys of a
//! scenario's `[imu]` table (a `profile` for what is not given, and which ESKF noise preset
//! applies) except `rate_hz`, which comes from `imu_rates_hz`, checked as a scenario's
//! `[imu]` is.
//!
//! Limits (`reckon_core::limits`, checked before any configuration is listed): at most 1,000
//! entries per list, every rate above 0 and at most 10,000 Hz (as in a scenario), and at most
//! 100,000 configurations in the whole space.

use crate::fusion::FilterName;
use anyhow::{Context, Result, bail};
use reckon_core::limits;
use reckon_sim::scenario::ImuConfig;
use reckon_vehicle::odometry::OdometryMode;
use serde::Deserialize;
use std::collections::BTreeMap;

/// How the wheels are measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum WheelKind {
    /// Two encoders on the non-steered axle.
    TwoWheel,
    /// Two encoders and a steering-angle sensor.
    TwoWheelSteer,
    /// Four encoders and a steering-angle sensor.
    FourWheelSteer,
}

impl WheelKind {
    /// The three kinds, in table order.
    pub const ALL: [WheelKind; 3] = [
        WheelKind::TwoWheel,
        WheelKind::TwoWheelSteer,
        WheelKind::FourWheelSteer,
    ];

    /// The name in a sensor set: `wheel`, `wheel+steer` or `wheel4+steer`.
    pub fn name(self) -> &'static str {
        match self {
            WheelKind::TwoWheel => "wheel",
            WheelKind::TwoWheelSteer => "wheel+steer",
            WheelKind::FourWheelSteer => "wheel4+steer",
        }
    }

    /// How many wheel encoders the kind has (2 or 4).
    pub fn encoders(self) -> u32 {
        match self {
            WheelKind::FourWheelSteer => 4,
            _ => 2,
        }
    }

    /// Whether the kind has a steering-angle sensor.
    pub fn steering_sensor(self) -> bool {
        self != WheelKind::TwoWheel
    }

    /// The wheel-odometry mode these sensors allow.
    pub fn odometry(self) -> OdometryMode {
        match self {
            WheelKind::TwoWheel => OdometryMode::Differential,
            WheelKind::TwoWheelSteer => OdometryMode::Steering,
            WheelKind::FourWheelSteer => OdometryMode::LeastSquares,
        }
    }
}

/// What the IMU contributes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ImuUse {
    /// No IMU.
    None,
    /// Yaw rate only (a single-axis gyro would do).
    Gyro,
    /// Angular rates, accelerations and orientation.
    Full,
}

/// One sensor set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SensorSet {
    /// The wheel sensors, or `None` for a set without wheel odometry (`imu`).
    pub wheels: Option<WheelKind>,
    /// What the IMU contributes.
    pub imu: ImuUse,
    /// Whether GNSS is fused until the outage (set when the scenario has a `[gnss]` table).
    pub gnss: bool,
}

impl SensorSet {
    /// The ten sets without GNSS, in table order.
    pub fn all_without_gnss() -> Vec<SensorSet> {
        let mut out = Vec::new();
        for imu in [ImuUse::None, ImuUse::Gyro, ImuUse::Full] {
            for w in WheelKind::ALL {
                out.push(SensorSet {
                    wheels: Some(w),
                    imu,
                    gnss: false,
                });
            }
        }
        out.push(SensorSet {
            wheels: None,
            imu: ImuUse::Full,
            gnss: false,
        });
        out
    }

    /// Parses a name such as `wheel4+steer+gyro` (`+gnss` is implied by the scenario).
    pub fn parse(name: &str) -> Result<SensorSet> {
        let n = name.trim().to_ascii_lowercase();
        SensorSet::all_without_gnss()
            .into_iter()
            .find(|s| s.name() == n)
            .with_context(|| {
                let known: Vec<String> = SensorSet::all_without_gnss()
                    .iter()
                    .map(SensorSet::name)
                    .collect();
                format!("unknown sensor set `{name}` (known: {})", known.join(", "))
            })
    }

    /// Name without `+gnss`.
    pub fn name(&self) -> String {
        let mut parts: Vec<&str> = Vec::new();
        if let Some(w) = self.wheels {
            parts.push(w.name());
        }
        match (self.imu, self.wheels.is_some()) {
            (ImuUse::None, _) => {}
            (ImuUse::Gyro, _) => parts.push("gyro"),
            (ImuUse::Full, _) => parts.push("imu"),
        }
        parts.join("+")
    }

    /// Full name, `+gnss` included.
    pub fn full_name(&self) -> String {
        if self.gnss {
            format!("{}+gnss", self.name())
        } else {
            self.name()
        }
    }

    /// The filter preset (`reckon_filter::preset`, `reckon study --sensors`) this set runs.
    pub fn preset(&self) -> String {
        let base = match (self.wheels.is_some(), self.imu) {
            (true, ImuUse::None) => "wheel",
            (true, ImuUse::Gyro) => "wheel+gyro",
            (true, ImuUse::Full) => "wheel+imu",
            (false, _) => "imu",
        };
        if self.gnss {
            format!("{base}+gnss")
        } else {
            base.to_string()
        }
    }
}

/// An IMU grade: a simulator profile, or datasheet numbers over one.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuGrade {
    /// The grade's name: a built-in profile (`cheap`, …) or an `[imu_datasheet.NAME]`.
    pub name: String,
    /// The `[imu]` table (its `rate_hz` is replaced by the configuration's rate).
    pub imu: ImuConfig,
    /// The same as TOML keys (what `--emit` writes).
    pub table: toml::Table,
}

/// The resolved search space.
#[derive(Debug, Clone, PartialEq)]
pub struct Space {
    /// The sensor sets searched (`gnss` set on each when the scenario has GNSS).
    pub sensor_sets: Vec<SensorSet>,
    /// The filters searched.
    pub filters: Vec<FilterName>,
    /// The IMU grades searched.
    pub imu_grades: Vec<ImuGrade>,
    /// The IMU sample rates searched, Hz.
    pub imu_rates_hz: Vec<f64>,
    /// The encoder resolutions searched, ticks per wheel revolution.
    pub encoder_ticks: Vec<u32>,
    /// The encoder sample rates searched, Hz.
    pub encoder_rates_hz: Vec<f64>,
    /// The GNSS fix rates searched, Hz.
    /// Empty unless the scenario has GNSS.
    pub gnss_rates_hz: Vec<f64>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawSpace {
    sensor_sets: Option<Vec<String>>,
    filters: Option<Vec<String>>,
    imu_grades: Option<Vec<String>>,
    imu_rates_hz: Option<Vec<f64>>,
    encoder_ticks: Option<Vec<u32>>,
    encoder_rates_hz: Option<Vec<f64>>,
    gnss_rates_hz: Option<Vec<f64>>,
    #[serde(default)]
    imu_datasheet: BTreeMap<String, toml::Table>,
}

const PROFILES: [&str; 4] = ["ideal", "cheap", "industrial", "tactical"];

/// A list's length within [`limits::MAX_LIST`], checked before the list is used.
fn list_len<T>(key: &str, v: &Option<Vec<T>>) -> Result<()> {
    if let Some(v) = v {
        limits::list_len(key, v.len())?;
    }
    Ok(())
}

/// Rates in Hz, each within the limits a scenario's rates have (above 0, at most 10 kHz).
fn rates(key: &str, v: &[f64]) -> Result<()> {
    if v.is_empty() {
        bail!("`{key}` is empty");
    }
    for (i, r) in v.iter().enumerate() {
        limits::rate_hz(&format!("`{key}[{i}]`"), *r)?;
    }
    Ok(())
}

/// No entry twice; `name` writes an entry as the user wrote it.
fn distinct<T: PartialEq>(key: &str, v: &[T], name: impl Fn(&T) -> String) -> Result<()> {
    for (i, a) in v.iter().enumerate() {
        if v[..i].contains(a) {
            bail!("`{key}` lists {} twice", name(a));
        }
    }
    Ok(())
}

fn datasheet_grade(name: &str, table: &toml::Table) -> Result<ImuGrade> {
    if table.contains_key("rate_hz") {
        bail!("`imu_datasheet.{name}.rate_hz`: the IMU rate comes from `imu_rates_hz`");
    }
    let imu: ImuConfig = toml::Value::Table(table.clone())
        .try_into()
        .map_err(|e| anyhow::anyhow!("`imu_datasheet.{name}`: {e}"))?;
    // the same checks as a scenario's [imu] table, naming this table's keys
    imu.check(&format!("imu_datasheet.{name}"))?;
    Ok(ImuGrade {
        name: name.to_string(),
        imu,
        table: table.clone(),
    })
}

/// The IMU grade names (default: three built-ins, then the datasheets) and their grades.
fn imu_grades(
    names: Option<Vec<String>>,
    datasheet: &BTreeMap<String, toml::Table>,
) -> Result<(Vec<String>, Vec<ImuGrade>)> {
    let mut datasheets = BTreeMap::new();
    for (name, table) in datasheet {
        if PROFILES.contains(&name.as_str()) {
            bail!("`imu_datasheet.{name}`: `{name}` is a built-in grade; choose another name");
        }
        datasheets.insert(name.clone(), datasheet_grade(name, table)?);
    }
    let grade_names = names.unwrap_or_else(|| {
        let mut v: Vec<String> = ["cheap", "industrial", "tactical"]
            .map(String::from)
            .to_vec();
        v.extend(datasheets.keys().cloned());
        v
    });
    let mut imu_grades = Vec::new();
    for g in &grade_names {
        if let Some(d) = datasheets.get(g) {
            imu_grades.push(d.clone());
        } else if PROFILES.contains(&g.as_str()) {
            let mut table = toml::Table::new();
            table.insert("profile".into(), toml::Value::String(g.clone()));
            imu_grades.push(ImuGrade {
                name: g.clone(),
                imu: ImuConfig {
                    profile: g.clone(),
                    ..ImuConfig::default()
                },
                table,
            });
        } else {
            bail!(
                "`imu_grades`: unknown grade `{g}` (built-in: {}; or define [imu_datasheet.{g}])",
                PROFILES.join(", ")
            );
        }
    }
    Ok((grade_names, imu_grades))
}

impl Space {
    /// The documented default space; GNSS rates only when the scenario has GNSS.
    #[cfg(test)]
    pub fn default_for(has_gnss: bool) -> Space {
        Space::from_toml_str("", has_gnss).expect("the default space is valid")
    }

    /// Parses `space.toml` text over the defaults.
    pub fn from_toml_str(text: &str, has_gnss: bool) -> Result<Space> {
        let raw: RawSpace = toml::from_str(text).map_err(|e| anyhow::anyhow!("{e}"))?;
        list_len("sensor_sets", &raw.sensor_sets)?;
        list_len("filters", &raw.filters)?;
        list_len("imu_grades", &raw.imu_grades)?;
        list_len("imu_rates_hz", &raw.imu_rates_hz)?;
        list_len("encoder_ticks", &raw.encoder_ticks)?;
        list_len("encoder_rates_hz", &raw.encoder_rates_hz)?;
        list_len("gnss_rates_hz", &raw.gnss_rates_hz)?;
        limits::list_len("imu_datasheet", raw.imu_datasheet.len())?;
        let sensor_sets = match raw.sensor_sets {
            Some(v) => v
                .iter()
                .map(|s| SensorSet::parse(s))
                .collect::<Result<Vec<_>>>()?,
            None => SensorSet::all_without_gnss(),
        };
        let sensor_sets: Vec<SensorSet> = sensor_sets
            .into_iter()
            .map(|s| SensorSet {
                gnss: has_gnss,
                ..s
            })
            .collect();
        let filters = match raw.filters {
            Some(v) => v
                .iter()
                .map(|f| FilterName::parse(f).map_err(anyhow::Error::from))
                .collect::<Result<Vec<_>>>()?,
            None => FilterName::FUSION.to_vec(),
        };
        let (grade_names, imu_grades) = imu_grades(raw.imu_grades, &raw.imu_datasheet)?;
        let gnss_rates_hz = match (raw.gnss_rates_hz, has_gnss) {
            (Some(_), false) => {
                bail!(
                    "`gnss_rates_hz`: the scenario has no [gnss] table, so there is no GNSS to rate"
                )
            }
            (Some(v), true) => v,
            (None, true) => vec![1.0, 5.0, 10.0],
            (None, false) => vec![],
        };
        let space = Space {
            sensor_sets,
            filters,
            imu_grades,
            imu_rates_hz: raw.imu_rates_hz.unwrap_or_else(|| vec![100.0, 200.0]),
            encoder_ticks: raw
                .encoder_ticks
                .unwrap_or_else(|| vec![256, 1024, 4096, 16384]),
            encoder_rates_hz: raw.encoder_rates_hz.unwrap_or_else(|| vec![50.0]),
            gnss_rates_hz,
        };
        space.check(&grade_names, has_gnss)?;
        Ok(space)
    }

    /// Checks the lists: none empty, resolutions and rates positive, no entry listed twice,
    /// and the whole space within [`limits::MAX_CONFIGURATIONS`].
    fn check(&self, grade_names: &[String], has_gnss: bool) -> Result<()> {
        if self.sensor_sets.is_empty() || self.filters.is_empty() || self.imu_grades.is_empty() {
            bail!("`sensor_sets`, `filters` and `imu_grades` must not be empty");
        }
        if self.encoder_ticks.is_empty() || self.encoder_ticks.contains(&0) {
            bail!("`encoder_ticks` must list resolutions of at least 1 tick per revolution");
        }
        rates("imu_rates_hz", &self.imu_rates_hz)?;
        rates("encoder_rates_hz", &self.encoder_rates_hz)?;
        if has_gnss {
            rates("gnss_rates_hz", &self.gnss_rates_hz)?;
        }
        distinct("sensor_sets", &self.sensor_sets, |s| {
            format!("`{}`", s.name())
        })?;
        distinct("filters", &self.filters, |f| format!("`{f}`"))?;
        distinct("imu_grades", grade_names, |g| format!("`{g}`"))?;
        distinct("imu_rates_hz", &self.imu_rates_hz, |r| format!("{r} Hz"))?;
        distinct("encoder_ticks", &self.encoder_ticks, |t| {
            format!("{t} ticks/rev")
        })?;
        distinct("encoder_rates_hz", &self.encoder_rates_hz, |r| {
            format!("{r} Hz")
        })?;
        distinct("gnss_rates_hz", &self.gnss_rates_hz, |r| format!("{r} Hz"))?;
        let n = self.count();
        if n > limits::MAX_CONFIGURATIONS as u128 {
            bail!(
                "the space holds {n} configurations (sensor sets × filters × the IMU grades, \
                 IMU rates, encoder resolutions, encoder rates and GNSS rates each set uses), \
                 more than the {} one search may hold: shorten its lists",
                limits::MAX_CONFIGURATIONS
            );
        }
        Ok(())
    }

    /// How many configurations [`Self::configurations`] lists, counted without listing them
    /// (exact, and without overflow for any list lengths).
    pub fn count(&self) -> u128 {
        let n = |used: bool, len: usize| if used { len as u128 } else { 1 };
        self.sensor_sets
            .iter()
            .map(|s| {
                let imu = s.imu != ImuUse::None;
                let wheels = s.wheels.is_some();
                n(imu, self.imu_grades.len())
                    * n(imu, self.imu_rates_hz.len())
                    * n(wheels, self.encoder_ticks.len())
                    * n(wheels, self.encoder_rates_hz.len())
                    * n(s.gnss, self.gnss_rates_hz.len())
                    * self.filters.len() as u128
            })
            .sum()
    }

    /// Every configuration, in canonical order (its index is its id).
    pub fn configurations(&self) -> Vec<Config> {
        let opt = |used: bool, n: usize| -> Vec<Option<usize>> {
            if used {
                (0..n).map(Some).collect()
            } else {
                vec![None]
            }
        };
        let mut out = Vec::new();
        for &sensors in &self.sensor_sets {
            let imu = sensors.imu != ImuUse::None;
            let wheels = sensors.wheels.is_some();
            for grade in opt(imu, self.imu_grades.len()) {
                for imu_rate in opt(imu, self.imu_rates_hz.len()) {
                    for ticks in opt(wheels, self.encoder_ticks.len()) {
                        for enc_rate in opt(wheels, self.encoder_rates_hz.len()) {
                            for gnss in opt(sensors.gnss, self.gnss_rates_hz.len()) {
                                for &filter in &self.filters {
                                    out.push(Config {
                                        id: out.len(),
                                        sensors,
                                        filter,
                                        imu_grade: grade,
                                        imu_rate,
                                        ticks,
                                        encoder_rate: enc_rate,
                                        gnss_rate: gnss,
                                    });
                                }
                            }
                        }
                    }
                }
            }
        }
        out
    }

    /// The hardware a configuration is simulated with: what it does not use takes the first
    /// entry of its list (it changes nothing the configuration reads, so simulations are
    /// shared with the configurations that do use it).
    pub fn hardware_of(&self, c: &Config) -> Hardware {
        Hardware {
            imu_grade: c.imu_grade.unwrap_or(0),
            imu_rate: c.imu_rate.unwrap_or(0),
            ticks: c.ticks.unwrap_or(0),
            encoder_rate: c.encoder_rate.unwrap_or(0),
            gnss_rate: c.gnss_rate.or(if self.gnss_rates_hz.is_empty() {
                None
            } else {
                Some(0)
            }),
        }
    }

    /// A scenario with this hardware fitted (IMU grade and rate, encoders, GNSS rate; a
    /// twin's speed-only vehicle bus is replaced by the encoders).
    pub fn apply(
        &self,
        base: &reckon_sim::Scenario,
        hw: &Hardware,
        odometry: OdometryMode,
    ) -> reckon_sim::Scenario {
        let mut s = base.clone();
        let grade = &self.imu_grades[hw.imu_grade];
        s.imu = ImuConfig {
            rate_hz: self.imu_rates_hz[hw.imu_rate],
            lever_arm_m: base.imu.lever_arm_m,
            mount_rpy_rad: base.imu.mount_rpy_rad,
            ..grade.imu.clone()
        };
        // a twin's speed-only vehicle bus gives way to the encoders the space varies
        if s.vehicle_bus.take().is_some() {
            s.encoders.enabled = true;
            s.steering.enabled = true;
        }
        s.encoders.ticks_per_rev = self.encoder_ticks[hw.ticks];
        s.encoders.rate_hz = self.encoder_rates_hz[hw.encoder_rate];
        s.encoders.odometry = odometry;
        if let (Some(g), Some(i)) = (s.gnss.as_mut(), hw.gnss_rate) {
            g.rate_hz = self.gnss_rates_hz[i];
        }
        s
    }
}

/// The simulated hardware (indices into the space's lists).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Hardware {
    /// Index into [`Space::imu_grades`].
    pub imu_grade: usize,
    /// Index into [`Space::imu_rates_hz`].
    pub imu_rate: usize,
    /// Index into [`Space::encoder_ticks`].
    pub ticks: usize,
    /// Index into [`Space::encoder_rates_hz`].
    pub encoder_rate: usize,
    /// Index into [`Space::gnss_rates_hz`]; `None` when the space has no GNSS rates.
    pub gnss_rate: Option<usize>,
}

/// One configuration (indices into the space's lists; `None`: the set does not use it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Config {
    /// The configuration's index in [`Space::configurations`].
    pub id: usize,
    /// The sensor set.
    pub sensors: SensorSet,
    /// The filter.
    pub filter: FilterName,
    /// Index into [`Space::imu_grades`].
    pub imu_grade: Option<usize>,
    /// Index into [`Space::imu_rates_hz`].
    pub imu_rate: Option<usize>,
    /// Index into [`Space::encoder_ticks`].
    pub ticks: Option<usize>,
    /// Index into [`Space::encoder_rates_hz`].
    pub encoder_rate: Option<usize>,
    /// Index into [`Space::gnss_rates_hz`].
    pub gnss_rate: Option<usize>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensor_set_names_round_trip_and_map_to_presets() {
        let all = SensorSet::all_without_gnss();
        assert_eq!(all.len(), 10);
        for s in &all {
            assert_eq!(SensorSet::parse(&s.name()).expect("known"), *s);
            crate::fusion::check_sensor_set(&s.preset()).expect("a preset");
        }
        let s = SensorSet::parse("wheel4+steer+gyro").expect("known");
        assert_eq!(s.preset(), "wheel+gyro");
        assert_eq!(s.wheels.map(WheelKind::encoders), Some(4));
        let g = SensorSet { gnss: true, ..s };
        assert_eq!(g.full_name(), "wheel4+steer+gyro+gnss");
        assert_eq!(g.preset(), "wheel+gyro+gnss");
        assert!(SensorSet::parse("wheel+lidar").is_err());
    }

    #[test]
    fn default_space_counts_by_hand() {
        let s = Space::default_for(false);
        // wheel-only sets: 3 kinds × 4 resolutions × 1 rate × 3 filters = 36;
        // wheel+gyro / wheel+imu: 6 × 3 grades × 2 IMU rates × 4 × 1 × 3 = 432;
        // imu: 3 grades × 2 rates × 3 filters = 18.
        assert_eq!(s.configurations().len(), 36 + 432 + 18);
        let g = Space::default_for(true);
        // every configuration × 3 GNSS rates
        assert_eq!(g.configurations().len(), 3 * (36 + 432 + 18));
        for (i, c) in s.configurations().iter().enumerate() {
            assert_eq!(c.id, i);
        }
    }

    #[test]
    fn space_toml_overrides_and_rejects_unknown_keys() {
        let s = Space::from_toml_str(
            "sensor_sets = [\"wheel\", \"wheel+gyro\"]\nfilters = [\"ekf\"]\nimu_grades = [\"cheap\", \"my\"]\nencoder_ticks = [1024]\n[imu_datasheet.my]\nprofile = \"cheap\"\ngyro_noise_density = 1e-4\n",
            false,
        )
        .expect("valid");
        assert_eq!(s.imu_grades[1].imu.gyro_noise_density, Some(1e-4));
        // wheel: 1 × 1 × 1; wheel+gyro: 2 grades × 2 rates
        assert_eq!(s.configurations().len(), 1 + 4);
        let e = |t: &str, g: bool| Space::from_toml_str(t, g).unwrap_err().to_string();
        assert!(e("sensorsets = []", false).contains("unknown field"));
        assert!(e("imu_grades = [\"consumer\"]", false).contains("unknown grade `consumer`"));
        assert!(e("gnss_rates_hz = [5.0]", false).contains("no [gnss]"));
        assert!(e("imu_rates_hz = [0.0]", false).contains("imu_rates_hz[0]"));
        assert!(e("encoder_ticks = [1024, 1024]", false).contains("twice"));
        assert!(e("[imu_datasheet.x]\nrate_hz = 50.0", false).contains("imu_rates_hz"));
        assert!(e("[imu_datasheet.x]\ngyro_noise = 1.0", false).contains("unknown field"));
    }

    fn err(text: &str) -> String {
        format!("{:#}", Space::from_toml_str(text, false).unwrap_err())
    }

    /// Issue 34 (C4): rates above the 10 kHz a scenario allows were accepted and a simulation
    /// at 10⁵ or 10⁷ Hz aborted on a 3.4 GB allocation.
    #[test]
    fn issue34_space_rates_above_10_khz_are_refused_naming_the_entry() {
        let e = err("imu_rates_hz = [100.0, 1e5]");
        assert!(
            e.contains("`imu_rates_hz[1]` = 100000") && e.contains("10000"),
            "{e}"
        );
        let e = err("encoder_rates_hz = [1e7]");
        assert!(e.contains("`encoder_rates_hz[0]` = 10000000"), "{e}");
        let e = Space::from_toml_str("gnss_rates_hz = [nan]", true)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`gnss_rates_hz[0]` = NaN"), "{e}");
        Space::from_toml_str("imu_rates_hz = [10000.0]", false).expect("the limit itself");
    }

    /// Issue 34 (C5): 3,000-entry lists made a space whose configuration list aborted on
    /// 6.4 GB; the lists and the product are bounded before anything is listed.
    #[test]
    fn issue34_space_lists_and_the_space_size_are_bounded() {
        let list = |n: usize| {
            (1..=n)
                .map(|i| format!("{i}.0"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let e = err(&format!("imu_rates_hz = [{}]", list(3000)));
        assert!(
            e.contains("imu_rates_hz = 3000 entries") && e.contains("1000"),
            "{e}"
        );
        let ticks = (1..=200)
            .map(|i| i.to_string())
            .collect::<Vec<_>>()
            .join(", ");
        // wheel+gyro and wheel+imu sets alone: 6 × 3 grades × 200 IMU rates × 200 resolutions
        // × 1 encoder rate × 3 filters = 2,160,000
        let e = err(&format!(
            "imu_rates_hz = [{}]\nencoder_ticks = [{ticks}]",
            list(200)
        ));
        assert!(e.contains("configurations") && e.contains("100000"), "{e}");
        // the count without listing, by hand: 9 × 1 × 3 filters (wheel-only sets: 3 × 2
        // resolutions × 3 filters = 18; gyro/imu sets: 6 × 3 grades × 5 rates × 2 × 3 = 540;
        // imu alone: 3 × 5 × 3 = 45)
        let s = Space::from_toml_str(
            "imu_rates_hz = [1.0, 2.0, 3.0, 4.0, 5.0]\nencoder_ticks = [10, 20]",
            false,
        )
        .expect("valid");
        assert_eq!(s.count(), 18 + 540 + 45);
        assert_eq!(s.configurations().len() as u128, s.count());
        let g = Space::default_for(true);
        assert_eq!(g.count(), g.configurations().len() as u128);
    }

    /// Issue 34 (S2): a datasheet's NaN gyro noise behaved as a perfect gyro and was
    /// recommended; its numbers are checked where the space is parsed.
    #[test]
    fn issue34_datasheet_numbers_are_checked_where_parsed() {
        for bad in ["nan", "-1.0", "1e300", "inf"] {
            let e = err(&format!(
                "[imu_datasheet.mine]\nprofile = \"cheap\"\ngyro_noise_density = {bad}"
            ));
            assert!(
                e.contains("`imu_datasheet.mine.gyro_noise_density` = ")
                    && e.contains("from 0 to 1 rad/s/√Hz"),
                "{bad}: {e}"
            );
        }
        let e = err("[imu_datasheet.mine]\naccel_bias_correlation_s = 0.0");
        assert!(
            e.contains("imu_datasheet.mine.accel_bias_correlation_s"),
            "{e}"
        );
        let e = err("[imu_datasheet.mine]\nprofile = \"consumer\"");
        assert!(e.contains("imu_datasheet.mine.profile"), "{e}");
        Space::from_toml_str(
            "[imu_datasheet.mine]\nprofile = \"cheap\"\ngyro_noise_density = 0.9",
            false,
        )
        .expect("a poor gyro is still a gyro");
    }

    /// Issue 34 (P4): a sensor set listed twice was shown as a Rust `Debug` struct.
    #[test]
    fn issue34_an_entry_listed_twice_is_named_as_written() {
        let e = err("sensor_sets = [\"wheel+gyro\", \"Wheel+Gyro\"]");
        assert!(e.contains("`sensor_sets` lists `wheel+gyro` twice"), "{e}");
        assert!(!e.contains("SensorSet") && !e.contains('{'), "{e}");
        let e = err("filters = [\"ekf\", \"ekf\"]");
        assert!(e.contains("`filters` lists `ekf` twice"), "{e}");
        let e = err("imu_rates_hz = [100.0, 100.0]");
        assert!(e.contains("lists 100 Hz twice"), "{e}");
    }

    #[test]
    fn unused_hardware_takes_the_first_entry() {
        let s = Space::default_for(false);
        let configs = s.configurations();
        let wheel = configs
            .iter()
            .find(|c| c.sensors.imu == ImuUse::None)
            .expect("a wheel-only configuration");
        let hw = s.hardware_of(wheel);
        assert_eq!((hw.imu_grade, hw.imu_rate, hw.gnss_rate), (0, 0, None));
        let base = reckon_sim::Scenario::builtin("straight").expect("built-in");
        let fitted = s.apply(&base, &hw, OdometryMode::Differential);
        assert_eq!(fitted.imu.profile, "cheap");
        assert_eq!(fitted.encoders.ticks_per_rev, 256);
        fitted.validate().expect("a valid scenario");
    }
}
