//! Typed filter configuration: robot_localization parameter files read as-is, a reckon TOML
//! equivalent, and the programmatic presets for reckon's simulated recordings.
//!
//! Parsing goes raw text → a generic value tree ([`Value`]) → [`FilterConfig`] (resolved,
//! validated, defaults = rl's defaults table, docs/robot_localization.md §7). Accepted forms:
//! - ROS 2 parameter files `node_name: {ros__parameters: {...}}` (one node, or pick one with
//!   [`FilterConfig::from_rl_yaml_node`]);
//! - ROS 1 flat files (keys at the top level, optionally under one namespace key);
//! - reckon TOML ([`FilterConfig::from_toml`]): the same keys as the rl parameters, flat.
//!
//! In both, a `*_config` mask may be 15 booleans (rl) or a list of state names
//! (`["vx", "vyaw"]`); a 15×15 matrix may be 15 diagonal values or 225 row-major values.
//! An unknown key is a warning naming it; a wrongly sized or invalid value is a
//! [`ConfigError`] naming key and value.

pub mod presets;
mod resolve;
mod rl_yaml;

pub use presets::{preset, preset_for};
pub(crate) use rl_yaml::select_params;

use crate::control::ControlParams;
use crate::model::DEFAULT_Q_DIAGONAL;
use crate::state::*;
use resolve::resolve;
use serde::Deserialize;
use std::collections::BTreeMap;

/// A parsed parameter value (YAML or TOML), before typing.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum Value {
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Seq(Vec<Value>),
    Map(BTreeMap<String, Value>),
    Null(()),
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Bool(b) => write!(f, "{b}"),
            Value::Int(i) => write!(f, "{i}"),
            Value::Float(x) => f.write_str(&reckon_core::limits::show(*x)),
            Value::Str(s) => write!(f, "\"{s}\""),
            Value::Seq(v) => {
                let shown: Vec<String> = v.iter().take(6).map(|x| x.to_string()).collect();
                write!(
                    f,
                    "[{}{}] ({} values)",
                    shown.join(", "),
                    if v.len() > 6 { ", …" } else { "" },
                    v.len()
                )
            }
            Value::Map(_) => write!(f, "{{…}}"),
            Value::Null(()) => write!(f, "null"),
        }
    }
}

/// A configuration that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The text is not valid YAML/TOML.
    #[error("cannot parse {format}: {what}")]
    Parse { format: &'static str, what: String },
    /// The document does not have the expected layout.
    #[error("{0}")]
    Layout(String),
    /// One parameter has a wrong type, size or value.
    #[error("parameter '{key}' = {value}: {why}")]
    Value {
        key: String,
        value: String,
        why: String,
    },
    /// A preset name that does not exist.
    #[error("{0}")]
    UnknownPreset(#[from] crate::sensor_set::SensorSetError),
}

fn bad(key: &str, value: &Value, why: impl Into<String>) -> ConfigError {
    ConfigError::Value {
        key: key.to_string(),
        value: value.to_string(),
        why: why.into(),
    }
}

/// Message kind a sensor slot reads (rl's four handler families).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SensorKind {
    /// `odomN`: nav_msgs/Odometry (pose and twist parts).
    Odom,
    /// `twistN`: geometry_msgs/TwistWithCovarianceStamped.
    Twist,
    /// `poseN`: geometry_msgs/PoseWithCovarianceStamped.
    Pose,
    /// `imuN`: sensor_msgs/Imu (orientation, angular velocity, linear acceleration parts).
    Imu,
}

impl SensorKind {
    pub fn prefix(self) -> &'static str {
        match self {
            SensorKind::Odom => "odom",
            SensorKind::Twist => "twist",
            SensorKind::Pose => "pose",
            SensorKind::Imu => "imu",
        }
    }
}

/// One configured input (`odom0`, `imu1`, …).
#[derive(Debug, Clone, PartialEq)]
pub struct SensorConfig {
    pub kind: SensorKind,
    pub index: usize,
    pub topic: String,
    /// Update mask in the sensor's frame (`*_config`).
    pub config: Mask,
    pub differential: bool,
    pub relative: bool,
    pub pose_use_child_frame: bool,
    pub queue_size: usize,
    pub nodelay: bool,
    /// Gate of the pose part (odom, imu orientation, pose sensors), standard deviations.
    pub pose_rejection_threshold: f64,
    /// Gate of the twist part (odom twist, imu angular velocity, twist sensors).
    pub twist_rejection_threshold: f64,
    /// Gate of the IMU acceleration part.
    pub linear_acceleration_rejection_threshold: f64,
    pub remove_gravitational_acceleration: bool,
}

impl SensorConfig {
    /// A sensor with rl's defaults and the given mask.
    pub fn new(kind: SensorKind, index: usize, topic: &str, config: Mask) -> Self {
        Self {
            kind,
            index,
            topic: topic.to_string(),
            config,
            differential: false,
            relative: false,
            pose_use_child_frame: false,
            queue_size: 10,
            nodelay: false,
            pose_rejection_threshold: f64::MAX,
            twist_rejection_threshold: f64::MAX,
            linear_acceleration_rejection_threshold: f64::MAX,
            remove_gravitational_acceleration: false,
        }
    }

    /// `odom0`, `imu1`, …
    pub fn name(&self) -> String {
        format!("{}{}", self.kind.prefix(), self.index)
    }
}

/// Highest accepted `frequency` (Hz): the shared rate limit (robot_localization's own cap).
pub const MAX_FREQUENCY_HZ: f64 = reckon_core::limits::MAX_RATE_HZ;

/// A resolved, validated robot_localization filter configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct FilterConfig {
    pub frequency: f64,
    pub sensor_timeout: f64,
    pub two_d_mode: bool,
    pub transform_time_offset: f64,
    pub transform_timeout: f64,
    pub print_diagnostics: bool,
    pub debug: bool,
    pub permit_corrected_publication: bool,
    pub publish_acceleration: bool,
    pub publish_tf: bool,
    pub map_frame: String,
    pub odom_frame: String,
    pub base_link_frame: String,
    pub base_link_frame_output: String,
    pub world_frame: String,
    pub predict_to_current_time: bool,
    pub smooth_lagged_data: bool,
    pub history_length: f64,
    pub reset_on_time_jump: bool,
    pub disabled_at_startup: bool,
    pub dynamic_process_noise_covariance: bool,
    pub process_noise_covariance: StateCovariance,
    pub initial_estimate_covariance: StateCovariance,
    pub initial_state: StateVector,
    pub gravitational_acceleration: f64,
    pub use_control: bool,
    pub stamped_control: bool,
    /// Resolved control parameters when `use_control` is on.
    pub control: Option<ControlParams>,
    /// Topic of the velocity command (rl: `cmd_vel`; matched on its last path segment too).
    pub control_topic: String,
    pub alpha: f64,
    pub kappa: f64,
    pub beta: f64,
    pub sensors: Vec<SensorConfig>,
    /// reckon's preset rules over rl's node (initial-rest gyro bias, unmeasured fields left
    /// out, GNSS re-acquisition): set by the sensor-set presets only, never by a parameter
    /// file, whose runs keep rl's semantics.
    pub preset_rules: Option<crate::node::preset_rules::PresetRules>,
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self {
            frequency: 30.0,
            sensor_timeout: 1.0 / 30.0,
            two_d_mode: false,
            transform_time_offset: 0.0,
            transform_timeout: 0.0,
            print_diagnostics: false,
            debug: false,
            permit_corrected_publication: false,
            publish_acceleration: false,
            publish_tf: true,
            map_frame: "map".into(),
            odom_frame: "odom".into(),
            base_link_frame: "base_link".into(),
            base_link_frame_output: "base_link".into(),
            world_frame: "odom".into(),
            predict_to_current_time: false,
            smooth_lagged_data: false,
            history_length: 0.0,
            reset_on_time_jump: false,
            disabled_at_startup: false,
            dynamic_process_noise_covariance: false,
            process_noise_covariance: StateCovariance::from_diagonal(
                &StateVector::from_column_slice(&DEFAULT_Q_DIAGONAL),
            ),
            initial_estimate_covariance: StateCovariance::identity() * 1e-9,
            initial_state: StateVector::zeros(),
            gravitational_acceleration: reckon_core::GRAVITY,
            use_control: false,
            stamped_control: false,
            control: None,
            control_topic: "cmd_vel".into(),
            alpha: 0.001,
            kappa: 0.0,
            beta: 2.0,
            sensors: Vec::new(),
            preset_rules: None,
        }
    }
}

/// A configuration and the warnings raised while reading it (unknown keys, ignored entries).
#[derive(Debug, Clone, PartialEq)]
pub struct Loaded {
    pub config: FilterConfig,
    pub warnings: Vec<String>,
    /// The UKF-only keys the file sets (`alpha`, `kappa`, `beta`): a hint that it was written
    /// for rl's `ukf_node`.
    pub ukf_keys: Vec<String>,
}

impl FilterConfig {
    /// Reads a robot_localization YAML parameter file (ROS 2 or ROS 1 form).
    pub fn from_rl_yaml(text: &str) -> Result<Loaded, ConfigError> {
        Self::from_rl_yaml_node(text, None)
    }

    /// As [`Self::from_rl_yaml`], choosing the ROS 2 node by name when the file has several.
    pub fn from_rl_yaml_node(text: &str, node: Option<&str>) -> Result<Loaded, ConfigError> {
        let v: Value = serde_saphyr::from_str(text).map_err(|e| ConfigError::Parse {
            format: "YAML",
            what: e.to_string(),
        })?;
        let params = select_params(v, node)?;
        resolve(&params)
    }

    /// Reads reckon's TOML form (the rl keys, flat).
    pub fn from_toml(text: &str) -> Result<Loaded, ConfigError> {
        let v: BTreeMap<String, Value> = toml::from_str(text).map_err(|e| ConfigError::Parse {
            format: "TOML",
            what: e.to_string(),
        })?;
        resolve(&v)
    }

    /// Reads either form: TOML when `is_toml`, else rl YAML.
    pub fn from_text(text: &str, is_toml: bool) -> Result<Loaded, ConfigError> {
        if is_toml {
            Self::from_toml(text)
        } else {
            Self::from_rl_yaml(text)
        }
    }

    /// The sensor configured on `topic`, if any.
    pub fn sensors_on<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a SensorConfig> {
        self.sensors.iter().filter(move |s| s.topic == topic)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data_dir() -> Option<std::path::PathBuf> {
        let p = match std::env::var("RECKON_TEST_DATA") {
            Ok(d) => std::path::PathBuf::from(d),
            Err(_) => std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
        };
        p.exists().then_some(p)
    }

    #[test]
    fn thesis_yaml_loads_unchanged() {
        let Some(dir) = data_dir() else {
            eprintln!("skipped: data not found");
            return;
        };
        let text = std::fs::read_to_string(dir.join("thesis/ekf.yaml")).unwrap();
        let l = FilterConfig::from_rl_yaml(&text).unwrap();
        let c = &l.config;
        assert_eq!(c.base_link_frame, "simulation_base_footprint");
        assert!(c.dynamic_process_noise_covariance);
        assert!(!c.use_control && c.control.is_none());
        assert_eq!(c.sensors.len(), 2);
        let odom = &c.sensors[0];
        assert_eq!(odom.topic, "/odometry/wheel");
        assert!(odom.relative);
        assert_eq!(mask_names(&odom.config), vec!["yaw", "vx", "vy", "vz"]);
        let imu = &c.sensors[1];
        assert_eq!(mask_names(&imu.config), vec!["roll", "pitch", "yaw"]);
        assert_eq!(c.process_noise_covariance[(VX, VX)], 0.005);
        assert_eq!(c.initial_state[X], 138.76);
        // all keys are known rl keys: no warnings
        assert!(l.warnings.is_empty(), "{:?}", l.warnings);
    }

    #[test]
    fn husky_yaml_loads() {
        let Some(dir) = data_dir() else {
            eprintln!("skipped: data not found");
            return;
        };
        for f in ["ekf_bag1.yaml", "ukf_bag1.yaml"] {
            let text = std::fs::read_to_string(dir.join("robot_localization").join(f)).unwrap();
            let l = FilterConfig::from_rl_yaml(&text).unwrap();
            assert!(l.warnings.is_empty(), "{f}: {:?}", l.warnings);
            assert_eq!(l.config.sensor_timeout, 0.1);
            assert_eq!(l.config.sensors.len(), 2);
            assert!(l.config.sensors[1].remove_gravitational_acceleration);
        }
    }

    #[test]
    fn issue34_empty_ros_parameters_are_named_as_empty_not_an_unknown_parameter() {
        for text in [
            "ekf_filter_node:\n  ros__parameters:\n",
            "ekf_filter_node:\n  ros__parameters: {}\n",
        ] {
            let e = FilterConfig::from_rl_yaml(text).unwrap_err().to_string();
            assert!(
                e.contains("node 'ekf_filter_node': its ros__parameters are empty")
                    && !e.contains("unknown parameter"),
                "{text:?}: {e}"
            );
        }
        let e = FilterConfig::from_rl_yaml("ekf_filter_node:\n  ros__parameters: 3\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("ros__parameters is 3, not a mapping"), "{e}");
        // another node's empty parameters do not matter when this one is read
        let two = "other:\n  ros__parameters:\nekf_filter_node:\n  ros__parameters:\n    frequency: 25.0\n";
        let l = FilterConfig::from_rl_yaml(two).unwrap();
        assert_eq!(l.config.frequency, 25.0);
        assert!(l.warnings.is_empty(), "{:?}", l.warnings);
        let e = FilterConfig::from_rl_yaml_node(two, Some("other"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("node 'other': its ros__parameters are empty"),
            "{e}"
        );
    }

    #[test]
    fn ros1_flat_form_and_defaults() {
        let l = FilterConfig::from_rl_yaml(
            "frequency: 50\nodom0: /wheel\nodom0_config: [false,false,false, false,false,false, true,false,false, false,false,true, false,false,false]\nfoo_bar: 3\n",
        )
        .unwrap();
        assert_eq!(l.config.frequency, 50.0);
        assert_eq!(l.config.sensor_timeout, 1.0 / 50.0);
        assert_eq!(l.config.world_frame, "odom");
        assert_eq!(l.config.sensors[0].twist_rejection_threshold, f64::MAX);
        assert_eq!(
            l.warnings,
            vec!["unknown parameter 'foo_bar' (ignored)".to_string()]
        );
    }

    #[test]
    fn wrong_sized_matrix_names_key_and_size() {
        let e =
            FilterConfig::from_rl_yaml("process_noise_covariance: [1.0, 2.0, 3.0]\n").unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("process_noise_covariance") && msg.contains("got 3"),
            "{msg}"
        );
        let e = FilterConfig::from_rl_yaml("odom0: /o\nodom0_config: [true, false]\n").unwrap_err();
        assert!(e.to_string().contains("odom0_config"), "{e}");
        let e = FilterConfig::from_rl_yaml("frequency: 1e9\n").unwrap_err();
        assert!(
            e.to_string().contains("frequency") && e.to_string().contains("10000 Hz"),
            "{e}"
        );
        assert!(FilterConfig::from_rl_yaml("frequency: 10000\n").is_ok());
        let e = FilterConfig::from_rl_yaml("frequency: -3\n").unwrap_err();
        assert!(
            e.to_string().contains("frequency") && e.to_string().contains("-3"),
            "{e}"
        );
    }

    #[test]
    fn issue34_every_number_of_an_rl_file_is_range_checked() {
        let diag = |v: &str| format!("[{}]", vec![v; 15].join(", "));
        // S1: 1e308 on the diagonal gave a file of NaN poses.
        for key in ["initial_estimate_covariance", "process_noise_covariance"] {
            let e = FilterConfig::from_rl_yaml(&format!("{key}: {}\n", diag("1e308")))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(&format!("'{key}' = [1e308")) && e.contains("entry 0 (1e308)"),
                "{e}"
            );
            let e = FilterConfig::from_rl_yaml(&format!("{key}: {}\n", diag("-1e20")))
                .unwrap_err()
                .to_string();
            assert!(e.contains(key) && e.contains("entry 0 (-1e20)"), "{e}");
            // the YAML reader itself refuses .nan and .inf, naming line and column
            let e = FilterConfig::from_rl_yaml(&format!("{key}: {}\n", diag(".nan")))
                .unwrap_err()
                .to_string();
            assert!(e.contains("line 1"), "{e}");
            // the ceiling itself loads
            let l = FilterConfig::from_rl_yaml(&format!("{key}: {}\n", diag("1e12"))).unwrap();
            assert_eq!(
                l.config.initial_estimate_covariance[(0, 0)]
                    .max(l.config.process_noise_covariance[(0, 0)]),
                1e12
            );
        }
        let mut state = vec!["0"; 15];
        state[0] = "1e300";
        let e = FilterConfig::from_rl_yaml(&format!("initial_state: [{}]\n", state.join(",")))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("'initial_state'") && e.contains("x = 1e300"),
            "{e}"
        );
        state[0] = "0";
        state[5] = "1e300";
        let e = FilterConfig::from_rl_yaml(&format!("initial_state: [{}]\n", state.join(",")))
            .unwrap_err()
            .to_string();
        assert!(e.contains("yaw = 1e300"), "{e}");
        for (text, key) in [
            ("sensor_timeout: 1e300\n", "'sensor_timeout' = 1e300"),
            ("sensor_timeout: -1\n", "'sensor_timeout' = -1"),
            ("transform_timeout: 1e300\n", "'transform_timeout' = 1e300"),
            (
                "transform_time_offset: 1e300\n",
                "'transform_time_offset' = 1e300",
            ),
            ("history_length: -1e300\n", "'history_length' = -1e300"),
            (
                "gravitational_acceleration: -9.81\n",
                "'gravitational_acceleration' = -9.81",
            ),
            ("alpha: 1e300\n", "'alpha' = 1e300"),
            ("kappa: -1e300\n", "'kappa' = -1e300"),
            ("beta: 1e300\n", "'beta' = 1e300"),
            (
                "odom0: /o\nodom0_queue_size: 1e18\n",
                "'odom0_queue_size' = 1e18",
            ),
            (
                "use_control: true\ncontrol_config: [true, false, false, false, false, true]\n\
                 acceleration_gains: [0.8, 0, 0, 0, 0, 0.9]\n\
                 acceleration_limits: [1e300, 0, 0, 0, 0, 3.4]\n",
                "'acceleration_limits' = [1e300",
            ),
            (
                "use_control: true\ncontrol_config: [true, false, false, false, false, true]\n\
                 acceleration_gains: [0.8, 0, 0, 0, 0, 1e300]\n",
                "entry 5 (1e300)",
            ),
            (
                "use_control: true\ncontrol_config: [true, false, false, false, false, true]\n\
                 acceleration_gains: [0.8, 0, 0, 0, 0, 0.9]\ncontrol_timeout: 1e300\n",
                "'control_timeout' = 1e300",
            ),
        ] {
            let e = FilterConfig::from_rl_yaml(text).unwrap_err().to_string();
            assert!(e.contains(key), "{text}: {e}");
        }
        // rl's negative history length is still its magnitude
        let l =
            FilterConfig::from_rl_yaml("history_length: -2.5\nsmooth_lagged_data: true\n").unwrap();
        assert_eq!(l.config.history_length, 2.5);
    }

    #[test]
    fn toml_equivalent_with_named_masks() {
        let l = FilterConfig::from_toml(
            "two_d_mode = true\nodom0 = \"/odometry/wheel\"\nodom0_config = [\"vx\", \"vyaw\"]\nodom0_twist_rejection_threshold = 3.0\n",
        )
        .unwrap();
        let s = &l.config.sensors[0];
        assert_eq!(mask_names(&s.config), vec!["vx", "vyaw"]);
        assert_eq!(s.twist_rejection_threshold, 3.0);
        assert!(l.config.two_d_mode);
    }

    #[test]
    fn control_defaults_follow_rl() {
        let l = FilterConfig::from_rl_yaml(
            "use_control: true\ncontrol_config: [true, false, false, false, false, true]\nacceleration_gains: [0.8, 0, 0, 0, 0, 0.9]\nacceleration_limits: [1.3, 0, 0, 0, 0, 3.4]\n",
        )
        .unwrap();
        let ctl = l.config.control.unwrap();
        assert_eq!(ctl.deceleration_limits, ctl.acceleration_limits);
        assert_eq!(ctl.deceleration_gains, [0.8, 0.0, 0.0, 0.0, 0.0, 0.9]);
        assert_eq!(ctl.timeout, 0.0);
        let e = FilterConfig::from_rl_yaml(
            "use_control: true\ncontrol_config: [true, false, false, false, false, true]\n",
        )
        .unwrap_err();
        assert!(e.to_string().contains("acceleration_gains"));
    }

    #[test]
    fn odom_acceleration_flags_warn_and_clear() {
        let l = FilterConfig::from_rl_yaml("odom0: /o\nodom0_config: [\"vx\", \"ax\"]\n").unwrap();
        assert_eq!(mask_names(&l.config.sensors[0].config), vec!["vx"]);
        assert!(l.warnings.iter().any(|w| w.contains("ax")));
    }

    #[test]
    fn presets() {
        let w = preset("wheel").unwrap();
        assert!(w.two_d_mode);
        assert_eq!(
            mask_names(&w.sensors[0].config),
            vec!["vx", "vy", "vz", "vyaw"]
        );
        let g = preset("wheel+gyro+gnss").unwrap();
        assert_eq!(g.sensors.len(), 3);
        assert_eq!(mask_names(&g.sensors[2].config), vec!["x", "y"]);
        assert_eq!(g.sensors[2].name(), "odom1");
        let i = preset("imu+gnss").unwrap();
        assert_eq!(i.sensors[0].kind, SensorKind::Imu);
        assert_eq!(i.sensors[1].name(), "odom0");
        assert_eq!(mask_names(&i.sensors[1].config), vec!["x", "y", "z"]);
        assert!(matches!(
            preset("lidar"),
            Err(ConfigError::UnknownPreset(_))
        ));
    }
}
