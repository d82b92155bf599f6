//! Component prices and the cost of a configuration.
//!
//! cost = (encoders × price per encoder at the resolution) + steering-angle sensor
//!      + (single-axis yaw gyro or full IMU at the grade) + GNSS receiver at the rate
//!      + optional surcharges for IMU and encoder rates.
//! Filters cost nothing (software). The default table ([`DEFAULT_COSTS`]) holds
//! order-of-magnitude unit prices in US dollars that are **assumptions** of this project,
//! not quotes: replace them with your own (`--costs costs.toml`, same keys, unknown keys
//! rejected; a price the space needs but the table lacks is an error naming it). Every price
//! is a finite number from 0 to 10¹² (`reckon_core::limits::MAX_PRICE`).

use super::space::{Config, ImuUse, Space};
use anyhow::{Result, bail};
use serde::Deserialize;
use std::collections::BTreeMap;

/// The default price table (assumed prices, USD; see the module docs).
pub const DEFAULT_COSTS: &str = r#"# Unit prices in US dollars. ASSUMPTIONS (order-of-magnitude list prices), not quotes.
currency = "USD"

# One wheel encoder, by ticks per revolution.
[encoder]
256 = 12.0
1024 = 25.0
4096 = 60.0
16384 = 180.0

# A steering-angle sensor (contactless magnetic angle sensor on the steering linkage).
[steering_sensor]
price = 40.0

# A six-axis IMU, by grade (consumer MEMS, industrial MEMS, tactical fibre-optic/HRG).
[imu]
ideal = 0.0
cheap = 10.0
industrial = 1500.0
tactical = 20000.0

# A single-axis yaw-rate gyro of the same grade (what `+gyro` sets need).
[gyro]
ideal = 0.0
cheap = 8.0
industrial = 400.0
tactical = 6000.0

# A GNSS receiver, by update rate in Hz (between-fix scenarios only).
[gnss]
1 = 30.0
5 = 80.0
10 = 200.0
20 = 400.0

# Surcharges for faster sampling (electronics, bus bandwidth), by rate in Hz; none assumed.
[imu_rate_surcharge]
[encoder_rate_surcharge]
"#;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSteering {
    price: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCosts {
    #[serde(default = "usd")]
    currency: String,
    #[serde(default)]
    encoder: BTreeMap<String, f64>,
    steering_sensor: Option<RawSteering>,
    #[serde(default)]
    imu: BTreeMap<String, f64>,
    #[serde(default)]
    gyro: BTreeMap<String, f64>,
    #[serde(default)]
    gnss: BTreeMap<String, f64>,
    #[serde(default)]
    imu_rate_surcharge: BTreeMap<String, f64>,
    #[serde(default)]
    encoder_rate_surcharge: BTreeMap<String, f64>,
}

fn usd() -> String {
    "USD".into()
}

/// A price table keyed by a number (ticks, Hz) written as a TOML key.
#[derive(Debug, Clone, PartialEq, Default)]
struct NumberTable(Vec<(f64, f64)>);

impl NumberTable {
    fn parse(table: &str, raw: &BTreeMap<String, f64>) -> Result<NumberTable> {
        let mut v = Vec::new();
        for (k, price) in raw {
            let key: f64 = k
                .parse()
                .map_err(|_| anyhow::anyhow!("costs `[{table}]`: key `{k}` is not a number"))?;
            check_price(&format!("{table}.{k}"), *price)?;
            v.push((key, *price));
        }
        Ok(NumberTable(v))
    }

    fn get(&self, key: f64) -> Option<f64> {
        self.0.iter().find(|(k, _)| *k == key).map(|(_, p)| *p)
    }
}

/// A price within [`reckon_core::limits::MAX_PRICE`], so a configuration's sum of a few
/// prices stays finite.
fn check_price(key: &str, p: f64) -> Result<()> {
    reckon_core::limits::price(&format!("costs `{key}`"), p)?;
    Ok(())
}

/// The resolved price table.
#[derive(Debug, Clone, PartialEq)]
pub struct Costs {
    /// The currency the prices are in (`currency`, default "USD").
    pub currency: String,
    encoder: NumberTable,
    steering_sensor: Option<f64>,
    imu: BTreeMap<String, f64>,
    gyro: BTreeMap<String, f64>,
    gnss: NumberTable,
    imu_rate_surcharge: NumberTable,
    encoder_rate_surcharge: NumberTable,
    /// The table's text (recorded in shard files).
    pub text: String,
}

impl Costs {
    /// The default (assumed) prices.
    #[cfg(test)]
    pub fn default_table() -> Costs {
        Costs::from_toml_str(DEFAULT_COSTS).expect("the default cost table is valid")
    }

    /// Parses a price table (TOML, unknown keys rejected); every price is checked against
    /// [`reckon_core::limits::MAX_PRICE`].
    pub fn from_toml_str(text: &str) -> Result<Costs> {
        let raw: RawCosts = toml::from_str(text).map_err(|e| anyhow::anyhow!("{e}"))?;
        for (table, m) in [("imu", &raw.imu), ("gyro", &raw.gyro)] {
            for (k, p) in m {
                check_price(&format!("{table}.{k}"), *p)?;
            }
        }
        if let Some(s) = &raw.steering_sensor {
            check_price("steering_sensor.price", s.price)?;
        }
        Ok(Costs {
            currency: raw.currency,
            encoder: NumberTable::parse("encoder", &raw.encoder)?,
            steering_sensor: raw.steering_sensor.map(|s| s.price),
            imu: raw.imu,
            gyro: raw.gyro,
            gnss: NumberTable::parse("gnss", &raw.gnss)?,
            imu_rate_surcharge: NumberTable::parse("imu_rate_surcharge", &raw.imu_rate_surcharge)?,
            encoder_rate_surcharge: NumberTable::parse(
                "encoder_rate_surcharge",
                &raw.encoder_rate_surcharge,
            )?,
            text: text.to_string(),
        })
    }

    /// The price of a configuration; an error names the first price the table lacks.
    pub fn cost(&self, space: &Space, c: &Config) -> Result<f64> {
        let mut total = 0.0;
        if let (Some(w), Some(t)) = (c.sensors.wheels, c.ticks) {
            let ticks = space.encoder_ticks[t];
            let p = self.encoder.get(ticks as f64).ok_or_else(|| {
                anyhow::anyhow!("costs: no `[encoder]` price for {ticks} ticks/rev")
            })?;
            total += w.encoders() as f64 * p;
            if w.steering_sensor() {
                total += self
                    .steering_sensor
                    .ok_or_else(|| anyhow::anyhow!("costs: no `[steering_sensor]` price"))?;
            }
            if let Some(r) = c.encoder_rate {
                let rate = space.encoder_rates_hz[r];
                total += w.encoders() as f64 * self.encoder_rate_surcharge.get(rate).unwrap_or(0.0);
            }
        }
        if let Some(g) = c.imu_grade {
            let name = &space.imu_grades[g].name;
            let (table, prices) = match c.sensors.imu {
                ImuUse::Gyro => ("gyro", &self.gyro),
                _ => ("imu", &self.imu),
            };
            total += prices
                .get(name)
                .ok_or_else(|| anyhow::anyhow!("costs: no `[{table}]` price for grade `{name}`"))?;
            if let Some(r) = c.imu_rate {
                total += self
                    .imu_rate_surcharge
                    .get(space.imu_rates_hz[r])
                    .unwrap_or(0.0);
            }
        }
        if let Some(r) = c.gnss_rate {
            let rate = space.gnss_rates_hz[r];
            total += self
                .gnss
                .get(rate)
                .ok_or_else(|| anyhow::anyhow!("costs: no `[gnss]` price for {rate} Hz"))?;
        }
        // at most a dozen prices of at most MAX_PRICE each
        if !total.is_finite() {
            bail!("costs: the configuration's prices add up to {total}");
        }
        Ok(total)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::advise::space::SensorSet;
    use crate::fusion::FilterName;

    fn config(sensors: &str, grade: Option<usize>, ticks: Option<usize>) -> Config {
        Config {
            id: 0,
            sensors: SensorSet::parse(sensors).expect("known"),
            filter: FilterName::Ekf,
            imu_grade: grade,
            imu_rate: grade.map(|_| 0),
            ticks,
            encoder_rate: ticks.map(|_| 0),
            gnss_rate: None,
        }
    }

    #[test]
    fn costs_add_up_by_hand() {
        let space = Space::default_for(false);
        let c = Costs::default_table();
        // two 1024-tick encoders: 2 × 25
        assert_eq!(
            c.cost(&space, &config("wheel", None, Some(1))).unwrap(),
            50.0
        );
        // four 4096-tick encoders, steering sensor, industrial gyro: 4 × 60 + 40 + 400
        assert_eq!(
            c.cost(&space, &config("wheel4+steer+gyro", Some(1), Some(2)))
                .unwrap(),
            680.0
        );
        // tactical IMU alone
        assert_eq!(
            c.cost(&space, &config("imu", Some(2), None)).unwrap(),
            20000.0
        );
    }

    #[test]
    fn custom_tables_are_checked() {
        let space = Space::default_for(false);
        let c = Costs::from_toml_str(
            "[encoder]\n1024 = 5.0\n[imu_rate_surcharge]\n100 = 1.5\n[gyro]\ncheap = 2.0\n",
        )
        .expect("valid");
        assert_eq!(
            c.cost(&space, &config("wheel+gyro", Some(0), Some(1)))
                .unwrap(),
            13.5
        );
        let e = c
            .cost(&space, &config("wheel", None, Some(0)))
            .unwrap_err()
            .to_string();
        assert!(e.contains("256 ticks/rev"), "{e}");
        let e = c
            .cost(&space, &config("wheel+steer", None, Some(1)))
            .unwrap_err()
            .to_string();
        assert!(e.contains("steering_sensor"), "{e}");
        let bad = |t: &str| Costs::from_toml_str(t).unwrap_err().to_string();
        assert!(bad("[lidar]\nx = 1.0").contains("unknown field"));
        assert!(bad("[encoder]\nmany = 1.0").contains("not a number"));
        assert!(bad("[imu]\ncheap = -1.0").contains("imu.cheap"));
    }
}
