//! `--emit DIR`: the chosen configuration as `DIR/scenario.toml`, which `reckon simulate`
//! and `reckon study` take. It is the run's scenario file with `[imu]` (grade and rate),
//! `[encoders]` (resolution, rate, odometry mode) and `[gnss]` (rate) set; every
//! configuration runs a filter preset, so no filter file is needed. The file is checked to
//! parse back into exactly the scenario the search simulated.

use super::Plan;
use super::racing::Outcome;
use super::space::Config;
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

fn table<'a>(root: &'a mut toml::Table, key: &str) -> Result<&'a mut toml::Table> {
    root.entry(key.to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        .as_table_mut()
        .with_context(|| format!("the scenario's `{key}` is not a table"))
}

/// The scenario TOML of a configuration.
pub fn scenario_toml(plan: &Plan, c: &Config) -> Result<String> {
    let hw = plan.space.hardware_of(c);
    let mode = c
        .sensors
        .wheels
        .map_or(reckon_vehicle::odometry::OdometryMode::Differential, |w| {
            w.odometry()
        });
    let mut root: toml::Table = toml::from_str(&plan.scenario_toml)
        .map_err(|e| anyhow::anyhow!("the scenario file: {e}"))?;
    let grade = &plan.space.imu_grades[hw.imu_grade];
    let imu = table(&mut root, "imu")?;
    let keep: Vec<(String, toml::Value)> = ["lever_arm_m", "mount_rpy_rad"]
        .iter()
        .filter_map(|k| imu.get(*k).map(|v| (k.to_string(), v.clone())))
        .collect();
    imu.clear();
    imu.extend(keep);
    imu.extend(grade.table.clone());
    imu.insert(
        "rate_hz".into(),
        toml::Value::Float(plan.space.imu_rates_hz[hw.imu_rate]),
    );
    let enc = table(&mut root, "encoders")?;
    enc.insert(
        "ticks_per_rev".into(),
        toml::Value::Integer(plan.space.encoder_ticks[hw.ticks] as i64),
    );
    enc.insert(
        "rate_hz".into(),
        toml::Value::Float(plan.space.encoder_rates_hz[hw.encoder_rate]),
    );
    enc.insert("odometry".into(), toml::Value::String(mode.name().into()));
    if let Some(g) = hw.gnss_rate {
        table(&mut root, "gnss")?.insert(
            "rate_hz".into(),
            toml::Value::Float(plan.space.gnss_rates_hz[g]),
        );
    }
    let text = toml::to_string(&root).context("writing the scenario TOML")?;
    let back = reckon_sim::Scenario::from_toml_str(&text)
        .map_err(|e| anyhow::anyhow!("the emitted scenario does not parse: {e}"))?;
    if back != plan.space.apply(&plan.scenario, &hw, mode) {
        return Err(crate::cmd::Internal(
            "the emitted scenario differs from the simulated one".into(),
        )
        .into());
    }
    Ok(text)
}

/// The `reckon study` command that re-checks a configuration on `n` fresh seeds.
pub fn recheck_command(plan: &Plan, c: &Config, scenario_path: &Path, n: usize) -> String {
    format!(
        "reckon study --scenario {} --sensors {} --filters {} --seeds {n} --seed {}",
        scenario_path.display(),
        c.sensors.preset(),
        c.filter,
        plan.base_seed.wrapping_add(plan.seeds as u64)
    )
}

/// Where `--emit DIR` writes the scenario.
pub fn scenario_path(dir: &Path) -> PathBuf {
    dir.join("scenario.toml")
}

/// `DIR/scenario.toml` for the outcome: its path, its text and the re-check command.
pub fn emit(plan: &Plan, o: &Outcome, dir: &Path) -> Result<(PathBuf, String, String)> {
    let configs = plan.space.configurations();
    let Some(c) = configs.get(o.id) else {
        bail!("configuration {} is not in the search space", o.id);
    };
    let path = scenario_path(dir);
    let recheck = recheck_command(plan, c, &path, 50);
    let text = format!(
        "# reckon advise: {} with the {} ({} {}), for: {}\n# re-check on 50 fresh seeds: {recheck}\n{}",
        o.config.sensors,
        o.config.filter,
        o.config.cost,
        plan.costs.currency,
        plan.requirements
            .iter()
            .map(|r| r.to_string())
            .collect::<Vec<_>>()
            .join("; "),
        scenario_toml(plan, c)?
    );
    Ok((path, text, recheck))
}
