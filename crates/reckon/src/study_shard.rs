//! Sharding and merging a scenario study: `study --shard K/N -o part.json` runs the seeds `k`
//! with `k mod N = K` and writes a part file; `reckon merge` checks each part (its header
//! against the first part's, its runs exactly the seeds × sensor sets × filters its shard
//! owns, each once, with finite numbers ≥ 0), checks that the parts cover shards 0…N−1 once,
//! then joins the runs in seed order into the whole study. Each seed's runs depend only on the
//! study and the seed index (`splitmix64(base + k)`), so the merged rows — the `--json` object
//! and the table — are the single run's, byte for byte; the CSV's `filter_wall_s` is each
//! run's own timing.

use crate::advise::shard::Shard;
use crate::study::{RunResult, StudyResult, StudySpec};
use anyhow::{Context, Result, bail};
use reckon_filter::FilterName;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The part-file format tag.
pub const FORMAT: &str = "reckon-study-part/1";

/// The configuration file a study used, by path and content digest.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ConfigRef {
    /// The path as given to `--config`.
    pub path: String,
    /// FNV-1a (64 bit) of the file's bytes, hexadecimal.
    pub fnv1a64: String,
}

/// Everything that identifies a study (equal in every part of it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyHeader {
    /// The scenario file's text (built-in scenarios: their TOML).
    pub scenario_toml: String,
    /// The base of the per-seed seeds ([`StudySpec::base_seed`]).
    pub base_seed: u64,
    /// Seeds of the whole study.
    pub seeds: usize,
    /// The filters, in the study's order.
    pub filters: Vec<String>,
    /// The sensor sets, in the study's order.
    pub sensors: Vec<String>,
    /// The drift times, s after dead reckoning starts.
    pub drift_times_s: Vec<f64>,
    /// The `--config` file, if one replaced a preset.
    pub config: Option<ConfigRef>,
}

/// One (seed, sensor set, filter) run of a part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartRun {
    /// The seed's index `k`.
    pub seed_index: usize,
    /// The sensor set.
    pub sensors: String,
    /// The filter.
    pub filter: String,
    /// Horizontal drift at each drift time, m (`null`: the run has none there).
    pub drift_m: Vec<Option<f64>>,
    /// ANEES of the planar position, if computed.
    pub anees: Option<f64>,
    /// Seconds of wall time spent in the filter.
    pub filter_wall_s: f64,
}

/// One shard's runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyPart {
    /// The part-file format tag, [`FORMAT`].
    pub format: String,
    /// The study this part belongs to.
    pub run: StudyHeader,
    /// Which shard of the study this is.
    pub shard: Shard,
    /// The shard's runs, in seed order.
    pub runs: Vec<PartRun>,
}

/// FNV-1a, 64 bit (a digest to notice an edited file, not a cryptographic hash).
fn fnv1a64(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

fn config_ref(path: &Path) -> Result<ConfigRef> {
    let text = reckon_io::text_in::read_text(path, "config", reckon_io::text_in::MAX_CONFIG_BYTES)
        .with_context(|| format!("--config {}", path.display()))?;
    Ok(ConfigRef {
        path: path.display().to_string(),
        fnv1a64: fnv1a64(text.as_bytes()),
    })
}

impl StudyPart {
    /// The part of `result` (a [`crate::study::run_shard`] of `shard`); `scenario_toml` is
    /// the scenario's text.
    pub fn of(result: &StudyResult, scenario_toml: String, shard: Shard) -> Result<StudyPart> {
        let spec = &result.spec;
        let config = match &spec.config {
            Some(c) => Some(config_ref(&c.path)?),
            None => None,
        };
        Ok(StudyPart {
            format: FORMAT.into(),
            run: StudyHeader {
                scenario_toml,
                base_seed: spec.base_seed,
                seeds: spec.seeds,
                filters: spec.filters.iter().map(|f| f.to_string()).collect(),
                sensors: spec.sensors.clone(),
                drift_times_s: spec.drift_times_s.clone(),
                config,
            },
            shard,
            runs: result
                .runs
                .iter()
                .map(|r| PartRun {
                    seed_index: r.seed_index,
                    sensors: r.sensors.clone(),
                    filter: r.filter.to_string(),
                    drift_m: r.drift_m.clone(),
                    anees: r.anees,
                    filter_wall_s: r.filter_wall_s,
                })
                .collect(),
        })
    }

    /// The part file's JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a study part serializes")
    }

    /// Parses a part file's text (`name` for the errors), refusing another format.
    pub fn from_json(text: &str, name: &str) -> Result<StudyPart> {
        let part: StudyPart = serde_json::from_str(text)
            .with_context(|| format!("{name}: not a reckon study part file"))?;
        if part.format != FORMAT {
            bail!("{name}: format `{}`, expected `{FORMAT}`", part.format);
        }
        Ok(part)
    }

    /// The study spec the header describes: the scenario parsed from its text, the filters by
    /// name, the configuration read again from its path (refused when its bytes changed).
    pub fn spec(&self, name: &str) -> Result<StudySpec> {
        let h = &self.run;
        let scenario = reckon_sim::Scenario::from_toml_str(&h.scenario_toml)
            .with_context(|| format!("{name}: the scenario it records"))?;
        let filters = h
            .filters
            .iter()
            .map(|f| f.parse::<FilterName>())
            .collect::<Result<Vec<_>, _>>()
            .with_context(|| format!("{name}: its filters"))?;
        for s in &h.sensors {
            crate::fusion::check_sensor_set(s)
                .with_context(|| format!("{name}: its sensor sets"))?;
        }
        crate::limits::drift_times("drift_times_s", &h.drift_times_s)
            .with_context(|| format!("{name}: its drift times"))?;
        reckon_core::limits::seeds("seeds", h.seeds as u64)
            .with_context(|| format!("{name}: its seeds"))?;
        let config = match &h.config {
            None => None,
            Some(c) => {
                let path = PathBuf::from(&c.path);
                let now = config_ref(&path).with_context(|| {
                    format!(
                        "{name}: the study used --config {}; merge reads it again",
                        c.path
                    )
                })?;
                if now.fnv1a64 != c.fnv1a64 {
                    bail!(
                        "{name}: --config {} changed since the study ran (digest {} then, {} now)",
                        c.path,
                        c.fnv1a64,
                        now.fnv1a64
                    );
                }
                Some(crate::setup::load_config(&path)?)
            }
        };
        Ok(StudySpec {
            scenario,
            seeds: h.seeds,
            base_seed: h.base_seed,
            filters,
            sensors: h.sensors.clone(),
            drift_times_s: h.drift_times_s.clone(),
            config,
        })
    }
}

/// Whether `v` is a finite number ≥ 0 (or absent).
fn plausible(v: Option<f64>) -> bool {
    v.is_none_or(|x| x.is_finite() && x >= 0.0)
}

/// Checks one part's runs against its shard: the seeds it owns × sensor sets × filters, each
/// once, with a drift per drift time and finite numbers ≥ 0.
fn check_runs(name: &str, part: &StudyPart) -> Result<Vec<RunResult>> {
    let h = &part.run;
    let mut want = BTreeSet::new();
    for k in (0..h.seeds).filter(|&k| part.shard.takes(k)) {
        for s in &h.sensors {
            for f in &h.filters {
                want.insert((k, s.clone(), f.clone()));
            }
        }
    }
    let mut runs = Vec::with_capacity(part.runs.len());
    for r in &part.runs {
        let key = (r.seed_index, r.sensors.clone(), r.filter.clone());
        let label = format!("{name}: seed {} {} {}", r.seed_index, r.sensors, r.filter);
        if !want.remove(&key) {
            bail!(
                "{label}: not a run of shard {}/{} (or listed twice)",
                part.shard.index,
                part.shard.count
            );
        }
        if r.drift_m.len() != h.drift_times_s.len() {
            bail!(
                "{label}: {} drift values for {} drift times",
                r.drift_m.len(),
                h.drift_times_s.len()
            );
        }
        if !r.drift_m.iter().all(|d| plausible(*d))
            || !plausible(r.anees)
            || !plausible(Some(r.filter_wall_s))
        {
            bail!("{label}: a drift, ANEES or time that is not a finite number ≥ 0");
        }
        runs.push(RunResult {
            seed_index: r.seed_index,
            sensors: r.sensors.clone(),
            filter: r.filter.parse().with_context(|| label.clone())?,
            drift_m: r.drift_m.clone(),
            anees: r.anees,
            coverage: None,
            filter_wall_s: r.filter_wall_s,
        });
    }
    if let Some((k, s, f)) = want.into_iter().next() {
        bail!("{name}: the run seed {k} {s} {f} of its shard is missing");
    }
    Ok(runs)
}

/// Joins the parts (file name, part) of one study into its result; the showcase (the report's
/// plots) is left out: [`crate::study::showcase`] simulates it again.
pub fn merge(parts: Vec<(String, StudyPart)>) -> Result<StudyResult> {
    let Some((first_name, first)) = parts.first() else {
        bail!("merge: no part files given");
    };
    let n = first.shard.count;
    let spec = first.spec(first_name)?;
    let mut seen: BTreeMap<usize, &str> = BTreeMap::new();
    let mut runs = Vec::new();
    for (name, p) in &parts {
        if p.run != first.run {
            bail!("{name} is a part of another study than {first_name}");
        }
        if p.shard.count != n {
            bail!(
                "{name} is shard {}/{} but {first_name} is of {n} shards",
                p.shard.index,
                p.shard.count
            );
        }
        if p.shard.index >= n {
            bail!("{name}: shard {}/{n} does not exist", p.shard.index);
        }
        if let Some(other) = seen.insert(p.shard.index, name) {
            bail!("{name} and {other} are both shard {}/{n}", p.shard.index);
        }
        runs.extend(check_runs(name, p)?);
    }
    let missing: Vec<String> = (0..n)
        .filter(|k| !seen.contains_key(k))
        .map(|k| format!("{k}/{n}"))
        .collect();
    if !missing.is_empty() {
        bail!("merge: shard(s) {} missing", missing.join(", "));
    }
    // the single run's order: by seed, and within a seed as the study runs them
    runs.sort_by_key(|r| r.seed_index);
    let rows = crate::study::summarize(&spec, &runs);
    Ok(StudyResult {
        spec,
        rows,
        runs,
        showcase: None,
        outages: Vec::new(),
        wall_s: 0.0,
    })
}
