//! What a filter runs with on a simulated recording: its sensor-set preset, or a configuration
//! file that replaces the preset (`study --config`, the output of `reckon tune`).
//!
//! A file is either robot_localization parameters (rl YAML, or reckon's flat TOML of the same
//! keys) for the EKF and UKF, or an ESKF TOML for the ESKF. A `.toml` file is read as an ESKF
//! configuration when it is one (an `[eskf]` table or the ESKF keys at the top level), else as
//! rl parameters; when neither reading works both errors are shown.

use anyhow::{Context, Result, anyhow, bail};
use reckon_core::msg::TransformStamped;
use reckon_filter::eskf::{EskfConfig, WheelSource};
use reckon_filter::plain::PlainConfig;
use reckon_filter::{FilterConfig, FilterKind, FilterSpec};
use std::path::{Path, PathBuf};

use crate::fusion::FilterName;

/// A configuration loaded from a file: rl parameters (EKF, UKF) or an ESKF configuration.
pub use reckon_filter::estimator::ConfigFile as FileConfig;

/// A configuration file and what it holds.
#[derive(Debug, Clone)]
pub struct LoadedConfig {
    /// The file it was read from.
    pub path: PathBuf,
    /// What the file holds.
    pub config: FileConfig,
    /// Warnings from reading it (for stderr).
    pub warnings: Vec<String>,
}

impl LoadedConfig {
    /// Whether this file replaces the preset of `filter`.
    pub fn applies_to(&self, filter: FilterName) -> bool {
        matches!(
            (&self.config, filter),
            (FileConfig::Rl(_), FilterName::Ekf | FilterName::Ukf)
                | (FileConfig::Eskf(_), FilterName::Eskf)
        )
    }

    /// The rl configuration, when the file holds one.
    #[cfg(test)]
    pub fn rl(&self) -> Option<&FilterConfig> {
        match &self.config {
            FileConfig::Rl(c) => Some(c),
            FileConfig::Eskf(_) => None,
        }
    }

    /// The ESKF configuration, when the file holds one.
    #[cfg(test)]
    pub fn eskf(&self) -> Option<&EskfConfig> {
        match &self.config {
            FileConfig::Eskf(c) => Some(c),
            FileConfig::Rl(_) => None,
        }
    }
}

fn is_toml(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
}

/// Parses configuration text; `path` names the file in errors and decides the format.
pub fn parse_config(path: &Path, text: &str) -> Result<LoadedConfig> {
    if !is_toml(path) {
        let loaded = FilterConfig::from_rl_yaml(text)
            .with_context(|| format!("config {}", path.display()))?;
        return Ok(LoadedConfig {
            path: path.to_path_buf(),
            config: FileConfig::Rl(Box::new(loaded.config)),
            warnings: loaded.warnings,
        });
    }
    let eskf_err = match EskfConfig::from_toml_str(text) {
        Ok(c) => {
            return Ok(LoadedConfig {
                path: path.to_path_buf(),
                config: FileConfig::Eskf(Box::new(c)),
                warnings: Vec::new(),
            });
        }
        Err(e) => e,
    };
    let looks_eskf = text
        .lines()
        .any(|l| l.trim_start().starts_with("[eskf") || l.trim_start().starts_with("[sensors"));
    match FilterConfig::from_toml(text) {
        Ok(loaded) if !looks_eskf => Ok(LoadedConfig {
            path: path.to_path_buf(),
            config: FileConfig::Rl(Box::new(loaded.config)),
            warnings: loaded.warnings,
        }),
        Ok(_) => bail!("config {}: {eskf_err}", path.display()),
        Err(rl_err) => bail!(
            "config {}: neither an ESKF configuration ({eskf_err}) nor robot_localization \
             parameters in TOML ({rl_err})",
            path.display()
        ),
    }
}

/// Reads and parses a configuration file.
pub fn load_config(path: &Path) -> Result<LoadedConfig> {
    parse_config(path, &read_config_text(path)?)
}

/// Checks that a configuration applies to at least one of `filters`.
pub fn check_applies(cfg: &LoadedConfig, filters: &[FilterName]) -> Result<()> {
    if filters.iter().any(|f| cfg.applies_to(*f)) {
        return Ok(());
    }
    let (kind, wants) = match cfg.config {
        FileConfig::Rl(_) => ("robot_localization parameters", "ekf or ukf"),
        FileConfig::Eskf(_) => ("an ESKF configuration", "eskf"),
    };
    Err(anyhow!(
        "--config {} holds {kind}, which none of the filters [{}] uses (it needs {wants})",
        cfg.path.display(),
        filters
            .iter()
            .map(|f| f.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    ))
}

/// The filter `--filter`, `--config`/`--sensors`, `--tf` and `--gnss-topic` describe,
/// resolved once into a [`FilterSpec`] (with the configuration file's warnings, each already
/// printed on stderr). Only here is the filter kind matched; everything after builds and runs
/// the spec through [`reckon_filter::Estimator`].
pub fn resolve_filter(
    setup: &FilterSetup,
    gnss_topic: Option<&str>,
    tfs: &[TransformStamped],
) -> Result<(FilterSpec, Vec<String>)> {
    let rl = |kind: FilterKind| -> Result<(FilterSpec, Vec<String>)> {
        if setup.wheels != WheelSource::Odometry {
            bail!(
                "--wheels {}: only the ESKF reads raw joint states; the {} fuses the \
                 wheel-odometry twist",
                setup.wheels,
                setup.filter
            );
        }
        let (config, warnings) = match (&setup.config, &setup.sensors) {
            (Some(path), _) => {
                let (c, w) = load_rl_config(path, setup.node.as_deref(), kind)?;
                for w in &w {
                    eprintln!("reckon fuse: warning: {}: {w}", path.display());
                }
                (c, w)
            }
            (None, Some(set)) => (reckon_filter::preset_for(*set), Vec::new()),
            (None, None) => bail!("give --config FILE or --sensors SET"),
        };
        let spec = FilterSpec::Rl {
            kind,
            config: Box::new(config),
            transforms: tfs.to_vec(),
        };
        Ok((spec, warnings))
    };
    match setup.filter {
        FilterName::Ekf => rl(FilterKind::Ekf),
        FilterName::Ukf => rl(FilterKind::Ukf),
        FilterName::Eskf => {
            let mut config = eskf_config(setup)?;
            if let Some(t) = gnss_topic {
                config.topics.gnss = t.to_string();
            }
            config.validate().map_err(|e| anyhow!("{e}"))?;
            let spec = FilterSpec::Eskf {
                config: Box::new(config),
                transforms: tfs.to_vec(),
            };
            Ok((spec, Vec::new()))
        }
        FilterName::Plain => {
            let spec = FilterSpec::Plain {
                config: Box::new(plain_config(setup, gnss_topic)?),
                transforms: tfs.to_vec(),
            };
            Ok((spec, Vec::new()))
        }
    }
}

/// The ESKF configuration: the `--config` TOML, or the preset of `--sensors` with
/// `--imu-profile` and `--wheels`.
pub fn eskf_config(setup: &FilterSetup) -> Result<EskfConfig> {
    match (&setup.config, &setup.sensors) {
        (Some(path), _) => {
            let text = reckon_io::text_in::read_text(
                path,
                "configuration",
                reckon_io::text_in::MAX_CONFIG_BYTES,
            )
            .with_context(|| format!("cannot read config {}", path.display()))?;
            EskfConfig::from_toml_str(&text).map_err(|e| anyhow!("config {}: {e}", path.display()))
        }
        (None, Some(set)) => {
            let mut cfg = EskfConfig::for_set(*set, setup.imu_profile);
            if cfg.sensors.wheel != WheelSource::Off {
                cfg.sensors.wheel = match setup.wheels {
                    WheelSource::Off => bail!("--wheels off: the set {set} has wheels"),
                    w => w,
                };
            }
            Ok(cfg)
        }
        (None, None) => bail!("give --config FILE or --sensors SET"),
    }
}

/// Plain integration's inputs: the wheel speed and the gyro of `--sensors` (with `+gnss`,
/// the GNSS positions on `--gnss-topic`, default `/odometry/gps`).
fn plain_config(setup: &FilterSetup, gnss_topic: Option<&str>) -> Result<PlainConfig> {
    if let Some(path) = &setup.config {
        bail!(
            "--config {}: plain integration takes no configuration file (it reads the speed on \
             {} and the gyro on {}; rename other topics with --remap FROM:=TO)",
            path.display(),
            reckon_core::msg::topics::WHEEL_ODOM,
            reckon_core::msg::topics::IMU
        );
    }
    let Some(set) = setup.sensors else {
        bail!("give --sensors SET (plain integration needs wheel+gyro)");
    };
    if setup.wheels != WheelSource::Odometry {
        bail!(
            "--wheels {}: plain integration reads the wheel-odometry speed",
            setup.wheels
        );
    }
    let mut cfg = PlainConfig::for_set(set).map_err(|e| anyhow!("--sensors {set}: {e}"))?;
    if let (Some(t), Some(g)) = (gnss_topic, cfg.gnss_topic.as_mut()) {
        *g = t.to_string();
    }
    Ok(cfg)
}

/// How the filter is chosen and fed, shared by `fuse` and the live `node`: the filter, its
/// configuration (a file or a preset), the transforms and the topic renames.
#[derive(clap::Args, Clone, Debug)]
pub struct FilterSetup {
    /// Filter parameters: robot_localization YAML (ROS 1 flat or ROS 2 `ros__parameters`
    /// form) or reckon TOML (`.toml`); for `--filter eskf` an ESKF TOML. Either this or
    /// `--sensors`.
    #[arg(long, required_unless_present = "sensors")]
    pub config: Option<PathBuf>,
    /// Instead of a config file: a sensor-set preset for reckon-simulated recordings
    /// (wheel, wheel+gyro, wheel+imu, imu, each optionally +gnss).
    /// Parts in any order and case (`gyro+wheel` is `wheel+gyro`).
    #[arg(long, conflicts_with = "config")]
    pub sensors: Option<reckon_filter::SensorSet>,
    /// IMU grade the ESKF's noise model assumes with `--sensors` (ideal, cheap, industrial,
    /// tactical).
    #[arg(long, default_value = "industrial")]
    pub imu_profile: reckon_filter::eskf::ImuProfile,
    /// ESKF with `--sensors`: wheel data from the wheel-odometry twist (`odometry`) or the raw
    /// joint rates and steering angle on /joint_states (`joint-states`, which also lets the
    /// slip detector compare the drive axle with the free-rolling one).
    #[arg(long, default_value = "odometry")]
    pub wheels: reckon_filter::eskf::WheelSource,
    /// ROS 2 node whose parameters to use when the YAML file holds several.
    #[arg(long)]
    pub node: Option<String>,
    /// Filter: ekf, ukf (robot_localization compatible), eskf (error-state filter with
    /// online calibration and slip detection) or plain (speed × heading from the gyro, the
    /// gyro bias from an initial rest: the baseline every result is compared with).
    #[arg(long, default_value_t = FilterName::Ekf)]
    pub filter: FilterName,
    /// Static transform "PARENT CHILD X Y Z ROLL PITCH YAW" (metres, radians), added to any
    /// /tf_static of the recording or graph; for the same pair of frames it is used instead of
    /// the recorded one (said on stderr when the two differ). Repeatable.
    #[arg(long = "tf", value_name = "\"PARENT CHILD X Y Z ROLL PITCH YAW\"")]
    pub tf: Vec<String>,
    /// Rename a topic before fusing, ROS style: `--remap /wheel/odom:=/odometry/wheel` (the
    /// recorded or graph topic FROM feeds the input the configuration calls TO). Repeatable.
    #[arg(long = "remap", value_name = "FROM:=TO")]
    pub remap: Vec<String>,
}

/// Parses one `--tf` value (numbers range-checked as `reckon_core::limits` bounds them).
pub fn parse_tf(s: &str) -> anyhow::Result<TransformStamped> {
    reckon_filter::frames::parse_transform(s).map_err(|e| anyhow!("--tf {e}"))
}

/// Parses every `--tf` value and holds them together: the same edge given twice with
/// different values, a reverse edge that is not its inverse, or an edge contradicting a chain
/// of the others is refused naming both ([`reckon_filter::frames::GivenTransforms`]).
pub fn parse_tfs(values: &[String]) -> anyhow::Result<Vec<TransformStamped>> {
    let mut given = reckon_filter::frames::GivenTransforms::new();
    let mut tfs = Vec::with_capacity(values.len());
    for s in values {
        let t = parse_tf(s)?;
        given
            .add(format!("--tf \"{s}\""), &t)
            .map_err(|e| anyhow!("{e}"))?;
        tfs.push(t);
    }
    Ok(tfs)
}

/// `--tf` over a recording's (or a graph's) static transforms: each recorded transform of an
/// edge a `--tf` gives (the same parent and child, or the reverse edge) is taken out, so the
/// `--tf` value is the one applied; the first recorded value of each edge that differs from
/// the `--tf` one (beyond [`reckon_filter::frames::SAME_AS_GIVEN`]) is said once on stderr,
/// as `COMMAND: PARENT → CHILD: --tf gives …, the recording's /tf_static is …`
/// ([`reckon_filter::frames::GivenWins`]). Without `--tf` nothing changes.
pub struct TfPrecedence {
    wins: reckon_filter::frames::GivenWins,
    command: &'static str,
}

impl TfPrecedence {
    /// The `--tf` transforms `tfs` (from [`parse_tfs`]) of `command` (`reckon fuse`, …) over
    /// a recording's.
    pub fn new(command: &'static str, tfs: &[TransformStamped]) -> Self {
        Self {
            wins: reckon_filter::frames::GivenWins::new(tfs),
            command,
        }
    }

    /// The same over a live graph's `/tf_static`.
    pub fn on_graph(command: &'static str, tfs: &[TransformStamped]) -> Self {
        Self {
            wins: reckon_filter::frames::GivenWins::new(tfs).from_source("the graph's"),
            command,
        }
    }

    /// Whether `topic` carries static transforms (`/tf_static`, also with a namespace).
    pub fn is_static_topic(topic: &str) -> bool {
        topic.ends_with("tf_static")
    }

    /// `rec` without the transforms a `--tf` replaces, when it is a `/tf_static` record that
    /// has one; `None`: use `rec` as it is.
    pub fn screen(&mut self, rec: &reckon_core::msg::Record) -> Option<reckon_core::msg::Record> {
        if self.wins.is_empty() || !Self::is_static_topic(&rec.topic) {
            return None;
        }
        let reckon_core::msg::Message::Tf(v) = &rec.msg else {
            return None;
        };
        let mut kept = v.clone();
        self.transforms(&rec.topic, &mut kept);
        (kept.len() != v.len()).then(|| reckon_core::msg::Record {
            topic: rec.topic.clone(),
            log_time_ns: rec.log_time_ns,
            msg: reckon_core::msg::Message::Tf(kept),
        })
    }

    /// [`TfPrecedence::screen`] over records in memory.
    pub fn screen_all(&mut self, records: &mut [reckon_core::msg::Record]) {
        if self.wins.is_empty() {
            return;
        }
        for r in records.iter_mut() {
            if let Some(s) = self.screen(r) {
                *r = s;
            }
        }
    }

    /// Takes the transforms a `--tf` replaces out of a gathered recording's (those of `/tf`
    /// too: `inspect` and `twin` read both).
    pub fn screen_gathered(&mut self, g: &mut reckon_inspect::gather::Gathered) {
        if self.wins.is_empty() {
            return;
        }
        let all = std::mem::take(&mut g.transforms);
        let topics = std::mem::take(&mut g.transform_topics);
        for (t, topic) in all.into_iter().zip(topics) {
            let mut one = vec![t];
            self.transforms(&topic, &mut one);
            if let Some(t) = one.pop() {
                g.transforms.push(t);
                g.transform_topics.push(topic);
            }
        }
    }

    /// Takes the transforms a `--tf` replaces out of `tfs` (recorded on `topic`).
    pub fn transforms(&mut self, topic: &str, tfs: &mut Vec<TransformStamped>) {
        for o in self.wins.screen(topic, tfs) {
            eprintln!("{}: {o}", self.command);
        }
    }
}

/// Loads a filter configuration file (YAML or TOML by extension), returning it and warnings.
pub fn load_rl_config(
    path: &Path,
    node: Option<&str>,
    filter: FilterKind,
) -> anyhow::Result<(FilterConfig, Vec<String>)> {
    let text = read_config_text(path)?;
    parse_rl_config(path, &text, node, filter)
}

/// Reads a configuration file's text (bounded: [`reckon_io::text_in::MAX_CONFIG_BYTES`]).
pub fn read_config_text(path: &Path) -> anyhow::Result<String> {
    reckon_io::text_in::read_text(path, "configuration", reckon_io::text_in::MAX_CONFIG_BYTES)
        .with_context(|| format!("cannot read config {}", path.display()))
}

/// [`load_rl_config`] of the file's `text` already read (`path` names it in messages and
/// gives the format by its extension).
pub fn parse_rl_config(
    path: &Path,
    text: &str,
    node: Option<&str>,
    filter: FilterKind,
) -> anyhow::Result<(FilterConfig, Vec<String>)> {
    let is_toml = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    let loaded = if is_toml {
        FilterConfig::from_toml(text)
    } else {
        FilterConfig::from_rl_yaml_node(text, node)
    }
    .with_context(|| format!("config {}", path.display()))?;
    let mut warnings = loaded.warnings;
    if !loaded.ukf_keys.is_empty() && filter == FilterKind::Ekf {
        warnings.push(format!(
            "sets {} (UKF parameters, as for rl's ukf_node), but the EKF runs: pass --filter ukf \
             to run the UKF",
            loaded.ukf_keys.join(", ")
        ));
    }
    Ok((loaded.config, warnings))
}

/// The `--remap` flags as a topic map.
pub fn topic_map(remaps: &[String]) -> anyhow::Result<reckon_io::TopicMap> {
    let mut map = reckon_io::TopicMap::default();
    for r in remaps {
        let (from, to) =
            reckon_io::TopicMap::parse_remap(r).map_err(|e| anyhow::anyhow!("--remap {r}: {e}"))?;
        map = map.rename(&from, &to);
    }
    Ok(map)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn issue34_tf_precedence_takes_out_only_static_transforms_of_given_edges() {
        use reckon_core::msg::{Message, Record};
        let tf = |s: &str| reckon_filter::frames::parse_transform(s).unwrap();
        let rec = |topic: &str, v: Vec<TransformStamped>| Record {
            topic: topic.into(),
            log_time_ns: 5,
            msg: Message::Tf(v),
        };
        let given = parse_tfs(&["base_link imu_link 0 0 1 0 0 0".into()]).unwrap();
        let mut p = TfPrecedence::new("reckon fuse", &given);
        let recorded = rec(
            "/tf_static",
            vec![
                tf("base_link imu_link 0 0 0 0 0 0"),
                tf("base_link gps 0 0 1 0 0 0"),
            ],
        );
        let kept = p.screen(&recorded).expect("the mount is taken out");
        assert_eq!(kept.log_time_ns, 5);
        let Message::Tf(v) = &kept.msg else {
            panic!("a Tf record")
        };
        assert_eq!(v.len(), 1);
        assert_eq!(v[0].child_frame_id, "gps");
        // /tf is not static: left as it is; a record without a given edge too
        assert!(
            p.screen(&rec("/tf", vec![tf("base_link imu_link 0 0 0 0 0 0")]))
                .is_none()
        );
        assert!(
            p.screen(&rec("/tf_static", vec![tf("odom gps 0 0 0 0 0 0")]))
                .is_none()
        );
        // in memory: every record screened; without --tf nothing changes
        let mut records = vec![recorded.clone(), recorded.clone()];
        TfPrecedence::new("reckon study", &given).screen_all(&mut records);
        assert!(
            records
                .iter()
                .all(|r| matches!(&r.msg, Message::Tf(v) if v.len() == 1))
        );
        let mut records = vec![recorded.clone()];
        TfPrecedence::new("reckon study", &[]).screen_all(&mut records);
        assert!(matches!(&records[0].msg, Message::Tf(v) if v.len() == 2));
    }

    #[test]
    fn yaml_is_rl_and_eskf_toml_is_eskf() {
        let rl = parse_config(
            Path::new("a.yaml"),
            "frequency: 50\ntwo_d_mode: true\nodom0: /odometry/wheel\n\
             odom0_config: [vx, vyaw]\n",
        )
        .expect("rl yaml");
        assert_eq!(rl.rl().expect("rl").frequency, 50.0);
        assert!(rl.applies_to(FilterName::Ekf) && rl.applies_to(FilterName::Ukf));
        assert!(!rl.applies_to(FilterName::Eskf));
        let e = parse_config(
            Path::new("a.toml"),
            "[eskf.imu]\nprofile = \"cheap\"\ngyro_noise_density = 3e-4\n",
        )
        .expect("eskf toml");
        let n = e.eskf().expect("eskf").imu.resolve();
        assert_eq!(n.gyro_noise_density, 3e-4);
        assert!(e.applies_to(FilterName::Eskf) && !e.applies_to(FilterName::Ekf));
        let flat = parse_config(Path::new("b.toml"), "frequency = 20.0\n").expect("rl toml");
        assert_eq!(flat.rl().expect("rl").frequency, 20.0);
        assert!(check_applies(&flat, &[FilterName::Eskf]).is_err());
        assert!(check_applies(&flat, &[FilterName::Eskf, FilterName::Ukf]).is_ok());
    }

    #[test]
    fn bad_eskf_key_is_named() {
        let err = parse_config(Path::new("c.toml"), "[eskf.imu]\ngyro_noise = 1.0\n")
            .expect_err("unknown key");
        assert!(err.to_string().contains("gyro_noise"), "{err}");
    }
}
