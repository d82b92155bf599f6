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

use crate::control::ControlParams;
use crate::model::DEFAULT_Q_DIAGONAL;
use crate::state::*;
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
            Value::Float(x) => write!(f, "{x}"),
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
    #[error(
        "unknown sensor set '{0}' (expected wheel, wheel+gyro, wheel+imu or imu, optionally +gnss)"
    )]
    UnknownPreset(String),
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

/// Highest accepted `frequency` (Hz).
pub const MAX_FREQUENCY_HZ: f64 = 10_000.0;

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

fn is_known_global(k: &str) -> bool {
    GLOBAL_KEYS.contains(&k)
}

const GLOBAL_KEYS: &[&str] = &[
    "frequency",
    "sensor_timeout",
    "two_d_mode",
    "transform_time_offset",
    "transform_timeout",
    "print_diagnostics",
    "debug",
    "debug_out_file",
    "permit_corrected_publication",
    "publish_acceleration",
    "publish_tf",
    "map_frame",
    "odom_frame",
    "base_link_frame",
    "base_link_frame_output",
    "world_frame",
    "tf_prefix",
    "predict_to_current_time",
    "smooth_lagged_data",
    "history_length",
    "reset_on_time_jump",
    "disabled_at_startup",
    "dynamic_process_noise_covariance",
    "process_noise_covariance",
    "initial_estimate_covariance",
    "initial_state",
    "gravitational_acceleration",
    "use_control",
    "stamped_control",
    "control_timeout",
    "control_config",
    "acceleration_limits",
    "deceleration_limits",
    "acceleration_gains",
    "deceleration_gains",
    "control_topic",
    "alpha",
    "kappa",
    "beta",
    "invert_tf",
    "silent_tf_failure",
    "use_sim_time",
];

pub(crate) fn select_params(
    v: Value,
    node: Option<&str>,
) -> Result<BTreeMap<String, Value>, ConfigError> {
    let Value::Map(top) = v else {
        return Err(ConfigError::Layout(
            "the parameter file is not a mapping of parameter names to values".into(),
        ));
    };
    // ROS 2: node → ros__parameters
    let ros2: Vec<(&String, &BTreeMap<String, Value>)> = top
        .iter()
        .filter_map(|(k, v)| match v {
            Value::Map(m) => match m.get("ros__parameters") {
                Some(Value::Map(p)) => Some((k, p)),
                _ => None,
            },
            _ => None,
        })
        .collect();
    if !ros2.is_empty() {
        let names: Vec<&str> = ros2.iter().map(|(k, _)| k.as_str()).collect();
        return match node {
            Some(n) => ros2
                .iter()
                .find(|(k, _)| k.as_str() == n)
                .map(|(_, p)| (*p).clone())
                .ok_or_else(|| {
                    ConfigError::Layout(format!(
                        "node '{n}' not in the parameter file (nodes: {})",
                        names.join(", ")
                    ))
                }),
            None if ros2.len() == 1 => Ok(ros2[0].1.clone()),
            None => Err(ConfigError::Layout(format!(
                "the parameter file has several nodes ({}); choose one",
                names.join(", ")
            ))),
        };
    }
    // ROS 1 flat, possibly under one namespace key
    let any_known = top
        .keys()
        .any(|k| is_known_global(k) || parse_sensor_key(k).is_some());
    if !any_known
        && top.len() == 1
        && let Some((_, Value::Map(inner))) = top.iter().next()
    {
        return Ok(inner.clone());
    }
    Ok(top)
}

/// `odom0_config` → (Odom, 0, "_config").
fn parse_sensor_key(k: &str) -> Option<(SensorKind, usize, &str)> {
    for kind in [
        SensorKind::Odom,
        SensorKind::Twist,
        SensorKind::Pose,
        SensorKind::Imu,
    ] {
        if let Some(rest) = k.strip_prefix(kind.prefix()) {
            let digits = rest.bytes().take_while(|b| b.is_ascii_digit()).count();
            if digits == 0 {
                continue;
            }
            let index: usize = rest[..digits].parse().ok()?;
            let suffix = &rest[digits..];
            if suffix.is_empty() || suffix.starts_with('_') {
                return Some((kind, index, suffix));
            }
        }
    }
    None
}

fn as_f64(key: &str, v: &Value) -> Result<f64, ConfigError> {
    match v {
        Value::Float(x) => Ok(*x),
        Value::Int(i) => Ok(*i as f64),
        _ => Err(bad(key, v, "expected a number")),
    }
}

fn as_finite(key: &str, v: &Value) -> Result<f64, ConfigError> {
    let x = as_f64(key, v)?;
    if x.is_finite() {
        Ok(x)
    } else {
        Err(bad(key, v, "expected a finite number"))
    }
}

fn as_bool(key: &str, v: &Value) -> Result<bool, ConfigError> {
    match v {
        Value::Bool(b) => Ok(*b),
        _ => Err(bad(key, v, "expected true or false")),
    }
}

fn as_string(key: &str, v: &Value) -> Result<String, ConfigError> {
    match v {
        Value::Str(s) => Ok(s.clone()),
        _ => Err(bad(key, v, "expected a string")),
    }
}

fn as_f64_list(key: &str, v: &Value) -> Result<Vec<f64>, ConfigError> {
    match v {
        Value::Seq(items) => items.iter().map(|x| as_f64(key, x)).collect(),
        _ => Err(bad(key, v, "expected a list of numbers")),
    }
}

fn as_6(key: &str, v: &Value) -> Result<[f64; 6], ConfigError> {
    let l = as_f64_list(key, v)?;
    l.as_slice()
        .try_into()
        .map_err(|_| bad(key, v, format!("expected 6 values, got {}", l.len())))
}

fn as_mask(key: &str, v: &Value, n: usize) -> Result<Vec<bool>, ConfigError> {
    let Value::Seq(items) = v else {
        return Err(bad(key, v, format!("expected a list of {n} booleans")));
    };
    if n == STATE_SIZE && !items.is_empty() && items.iter().all(|x| matches!(x, Value::Str(_))) {
        let names: Vec<&str> = items
            .iter()
            .filter_map(|x| match x {
                Value::Str(s) => Some(s.as_str()),
                _ => None,
            })
            .collect();
        return mask_from_names(names)
            .map(|m| m.to_vec())
            .map_err(|name| bad(key, v, format!("unknown state name '{name}'")));
    }
    if items.len() != n {
        return Err(bad(
            key,
            v,
            format!("expected {n} booleans, got {}", items.len()),
        ));
    }
    items.iter().map(|x| as_bool(key, x)).collect()
}

fn as_matrix(key: &str, v: &Value) -> Result<StateCovariance, ConfigError> {
    let l = as_f64_list(key, v)?;
    if l.iter().any(|x| !x.is_finite()) {
        return Err(bad(key, v, "all entries must be finite"));
    }
    match l.len() {
        15 => Ok(StateCovariance::from_diagonal(
            &StateVector::from_column_slice(&l),
        )),
        225 => Ok(StateCovariance::from_row_slice(&l)),
        n => Err(bad(
            key,
            v,
            format!("expected 15 diagonal values or 225 (15×15 row-major), got {n}"),
        )),
    }
}

fn check_covariance(key: &str, v: &Value, m: &StateCovariance) -> Result<(), ConfigError> {
    if (0..STATE_SIZE).any(|i| m[(i, i)] < 0.0) {
        return Err(bad(key, v, "diagonal entries must not be negative"));
    }
    if (m - m.transpose()).abs().max() > 1e-12 * (1.0 + m.abs().max()) {
        return Err(bad(key, v, "the matrix must be symmetric"));
    }
    Ok(())
}

fn threshold(key: &str, v: &Value) -> Result<f64, ConfigError> {
    let x = as_f64(key, v)?;
    if x.is_nan() || x < 0.0 {
        return Err(bad(
            key,
            v,
            "a rejection threshold must be ≥ 0 (standard deviations)",
        ));
    }
    Ok(if x.is_infinite() { f64::MAX } else { x })
}

fn resolve(params: &BTreeMap<String, Value>) -> Result<Loaded, ConfigError> {
    let mut c = FilterConfig::default();
    let mut warnings = Vec::new();
    let get = |k: &str| params.get(k);
    macro_rules! f {
        ($k:literal, $field:ident) => {
            if let Some(v) = get($k) {
                c.$field = as_finite($k, v)?;
            }
        };
    }
    macro_rules! b {
        ($k:literal, $field:ident) => {
            if let Some(v) = get($k) {
                c.$field = as_bool($k, v)?;
            }
        };
    }
    macro_rules! s {
        ($k:literal, $field:ident) => {
            if let Some(v) = get($k) {
                c.$field = as_string($k, v)?;
            }
        };
    }
    f!("frequency", frequency);
    if let Some(v) = get("frequency")
        && !(c.frequency > 0.0 && c.frequency <= MAX_FREQUENCY_HZ)
    {
        return Err(bad(
            "frequency",
            v,
            "must be > 0 Hz and at most 10000 Hz (rl nodes publish at 10 to a few hundred Hz; \
             every cycle costs a prediction and an output line)",
        ));
    }
    c.sensor_timeout = 1.0 / c.frequency;
    f!("sensor_timeout", sensor_timeout);
    if let Some(v) = get("sensor_timeout")
        && c.sensor_timeout < 0.0
    {
        return Err(bad("sensor_timeout", v, "must be ≥ 0 s"));
    }
    b!("two_d_mode", two_d_mode);
    f!("transform_time_offset", transform_time_offset);
    f!("transform_timeout", transform_timeout);
    b!("print_diagnostics", print_diagnostics);
    b!("debug", debug);
    b!("permit_corrected_publication", permit_corrected_publication);
    b!("publish_acceleration", publish_acceleration);
    b!("publish_tf", publish_tf);
    s!("map_frame", map_frame);
    s!("odom_frame", odom_frame);
    s!("base_link_frame", base_link_frame);
    c.world_frame = c.odom_frame.clone();
    s!("world_frame", world_frame);
    c.base_link_frame_output = c.base_link_frame.clone();
    s!("base_link_frame_output", base_link_frame_output);
    if c.world_frame != c.odom_frame && c.world_frame != c.map_frame {
        return Err(bad(
            "world_frame",
            &Value::Str(c.world_frame.clone()),
            format!(
                "must equal odom_frame ('{}') or map_frame ('{}')",
                c.odom_frame, c.map_frame
            ),
        ));
    }
    b!("predict_to_current_time", predict_to_current_time);
    b!("smooth_lagged_data", smooth_lagged_data);
    f!("history_length", history_length);
    c.history_length = c.history_length.abs();
    if c.history_length > 0.0 && !c.smooth_lagged_data {
        warnings.push(
            "history_length: has no effect without smooth_lagged_data: true (late measurements \
             are fused at the current state)"
                .into(),
        );
    }
    b!("reset_on_time_jump", reset_on_time_jump);
    b!("disabled_at_startup", disabled_at_startup);
    if c.disabled_at_startup {
        warnings.push(
            "disabled_at_startup: a replay has no 'enable' service call to wait for; the filter \
             runs from the start"
                .into(),
        );
    }
    if c.publish_acceleration {
        warnings.push(
            "publish_acceleration: accel/filtered is not written; the outputs carry \
             odometry/filtered (the acceleration states are in it)"
                .into(),
        );
    }
    b!(
        "dynamic_process_noise_covariance",
        dynamic_process_noise_covariance
    );
    if let Some(v) = get("process_noise_covariance") {
        let m = as_matrix("process_noise_covariance", v)?;
        check_covariance("process_noise_covariance", v, &m)?;
        c.process_noise_covariance = m;
    }
    if let Some(v) = get("initial_estimate_covariance") {
        let m = as_matrix("initial_estimate_covariance", v)?;
        check_covariance("initial_estimate_covariance", v, &m)?;
        c.initial_estimate_covariance = m;
    }
    if let Some(v) = get("initial_state") {
        let l = as_f64_list("initial_state", v)?;
        if l.len() != STATE_SIZE || l.iter().any(|x| !x.is_finite()) {
            return Err(bad("initial_state", v, "expected 15 finite values"));
        }
        c.initial_state = StateVector::from_column_slice(&l);
    }
    f!("gravitational_acceleration", gravitational_acceleration);
    b!("use_control", use_control);
    b!("stamped_control", stamped_control);
    s!("control_topic", control_topic);
    f!("alpha", alpha);
    f!("kappa", kappa);
    f!("beta", beta);
    if let Some(v) = get("alpha")
        && !(c.alpha > 0.0)
    {
        return Err(bad("alpha", v, "must be > 0"));
    }
    if c.alpha * c.alpha * (STATE_SIZE as f64 + c.kappa) <= 0.0 {
        return Err(bad(
            "kappa",
            &Value::Float(c.kappa),
            "alpha²·(15 + kappa) must be > 0",
        ));
    }

    // --- sensors ---
    let mut sensors: BTreeMap<(u8, usize), SensorConfig> = BTreeMap::new();
    let kind_order = |k: SensorKind| match k {
        SensorKind::Odom => 0u8,
        SensorKind::Twist => 1,
        SensorKind::Pose => 2,
        SensorKind::Imu => 3,
    };
    for (key, v) in params {
        if is_known_global(key) {
            continue;
        }
        let Some((kind, index, suffix)) = parse_sensor_key(key) else {
            warnings.push(format!("unknown parameter '{key}' (ignored)"));
            continue;
        };
        let s = sensors
            .entry((kind_order(kind), index))
            .or_insert_with(|| SensorConfig::new(kind, index, "", [false; STATE_SIZE]));
        let k = key.as_str();
        use SensorKind::*;
        match (kind, suffix) {
            (_, "") => s.topic = as_string(k, v)?,
            (_, "_config") => {
                let m = as_mask(k, v, STATE_SIZE)?;
                s.config.copy_from_slice(&m);
            }
            (_, "_differential") => s.differential = as_bool(k, v)?,
            (_, "_relative") => s.relative = as_bool(k, v)?,
            (_, "_nodelay") => s.nodelay = as_bool(k, v)?,
            (_, "_queue_size") => {
                let q = as_f64(k, v)?;
                if !(q >= 0.0) || q.fract() != 0.0 {
                    return Err(bad(k, v, "expected a non-negative integer"));
                }
                s.queue_size = q as usize;
            }
            (Odom | Pose, "_pose_use_child_frame") => s.pose_use_child_frame = as_bool(k, v)?,
            (Odom | Imu, "_pose_rejection_threshold") => {
                s.pose_rejection_threshold = threshold(k, v)?
            }
            (Odom | Imu, "_twist_rejection_threshold") => {
                s.twist_rejection_threshold = threshold(k, v)?
            }
            (Pose, "_rejection_threshold") => s.pose_rejection_threshold = threshold(k, v)?,
            (Twist, "_rejection_threshold") => s.twist_rejection_threshold = threshold(k, v)?,
            (Imu, "_linear_acceleration_rejection_threshold") => {
                s.linear_acceleration_rejection_threshold = threshold(k, v)?
            }
            (Imu, "_remove_gravitational_acceleration") => {
                s.remove_gravitational_acceleration = as_bool(k, v)?
            }
            _ => warnings.push(format!("unknown parameter '{key}' (ignored)")),
        }
    }
    let mut list: Vec<SensorConfig> = Vec::new();
    for ((_, _), mut s) in sensors {
        let name = s.name();
        if s.topic.is_empty() {
            warnings.push(format!(
                "{name}_* parameters given but no topic '{name}': sensor ignored"
            ));
            continue;
        }
        if s.differential && s.relative {
            warnings.push(format!(
                "{name}: both differential and relative set; differential wins (as rl)"
            ));
            s.relative = false;
        }
        let clear = |s: &mut SensorConfig,
                     range: std::ops::RangeInclusive<usize>,
                     what: &str,
                     warnings: &mut Vec<String>| {
            let set: Vec<&str> = range
                .clone()
                .filter(|&i| s.config[i])
                .map(|i| NAMES[i])
                .collect();
            if !set.is_empty() {
                warnings.push(format!(
                    "{}_config: {} cannot be measured by this sensor ({what}); ignored",
                    s.name(),
                    set.join(", ")
                ));
                for i in range {
                    s.config[i] = false;
                }
            }
        };
        match s.kind {
            SensorKind::Odom | SensorKind::Twist => clear(
                &mut s,
                AX..=AZ,
                "rl would fuse hidden zero accelerations",
                &mut warnings,
            ),
            SensorKind::Pose => clear(&mut s, VX..=AZ, "a pose carries no velocity", &mut warnings),
            SensorKind::Imu => {
                clear(&mut s, X..=Z, "an IMU measures no position", &mut warnings);
                clear(
                    &mut s,
                    VX..=VZ,
                    "an IMU measures no linear velocity",
                    &mut warnings,
                );
            }
        }
        if s.kind == SensorKind::Twist {
            clear(&mut s, X..=YAW, "a twist carries no pose", &mut warnings);
        }
        if !s.config.iter().any(|&b| b) {
            warnings.push(format!(
                "{name}: all of {name}_config is false; not subscribed"
            ));
        }
        list.push(s);
    }
    // rl stops at the first gap in the numbering; reckon keeps them but says so
    for kind in [
        SensorKind::Odom,
        SensorKind::Twist,
        SensorKind::Pose,
        SensorKind::Imu,
    ] {
        let mut idx: Vec<usize> = list
            .iter()
            .filter(|s| s.kind == kind)
            .map(|s| s.index)
            .collect();
        idx.sort_unstable();
        for (expect, &got) in idx.iter().enumerate() {
            if got != expect {
                warnings.push(format!(
                    "{p}{got} is used but {p}{expect} is missing (robot_localization would ignore \
                     {p}{got} and later)",
                    p = kind.prefix()
                ));
                break;
            }
        }
    }
    c.sensors = list;

    // --- control ---
    c.control = None;
    if c.use_control {
        let key = "control_config";
        let v = get(key).ok_or_else(|| {
            bad(
                key,
                &Value::Null(()),
                "required when use_control is true (6 booleans)",
            )
        })?;
        let m = as_mask(key, v, 6)?;
        let mut axes = [false; 6];
        axes.copy_from_slice(&m);
        if !axes.iter().any(|&b| b) {
            return Err(bad(
                key,
                v,
                "at least one axis must be true when use_control is true",
            ));
        }
        let acceleration_limits = match get("acceleration_limits") {
            Some(v) => as_6("acceleration_limits", v)?,
            None => [1.0; 6],
        };
        let deceleration_limits = match get("deceleration_limits") {
            Some(v) => as_6("deceleration_limits", v)?,
            None => acceleration_limits,
        };
        let acceleration_gains = match get("acceleration_gains") {
            Some(v) => as_6("acceleration_gains", v)?,
            None => {
                return Err(bad(
                    "acceleration_gains",
                    &Value::Null(()),
                    "required when use_control is true (robot_localization has no default)",
                ));
            }
        };
        let deceleration_gains = match get("deceleration_gains") {
            Some(v) => as_6("deceleration_gains", v)?,
            None => acceleration_gains,
        };
        let timeout = match get("control_timeout") {
            Some(v) => as_finite("control_timeout", v)?,
            None => 0.0,
        };
        // an IMU fusing an acceleration switches the matching linear control axis off
        for s in c.sensors.iter().filter(|s| s.kind == SensorKind::Imu) {
            for i in 0..3 {
                if s.config[AX + i] && axes[i] {
                    axes[i] = false;
                    warnings.push(format!(
                        "control_config: {} control switched off because {} fuses {}",
                        NAMES[VX + i],
                        s.name(),
                        NAMES[AX + i]
                    ));
                }
            }
        }
        c.control = Some(ControlParams {
            axes,
            acceleration_limits,
            deceleration_limits,
            acceleration_gains,
            deceleration_gains,
            timeout,
        });
    }
    let ukf_keys = ["alpha", "kappa", "beta"]
        .into_iter()
        .filter(|k| params.contains_key(*k))
        .map(String::from)
        .collect();
    Ok(Loaded {
        config: c,
        warnings,
        ukf_keys,
    })
}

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
/// `base_link → imu_link`). Everything else is rl's defaults (30 Hz, default Q, P₀ = 1e-9·I).
pub fn preset(sensors: &str) -> Result<FilterConfig, ConfigError> {
    let name = sensors.trim().to_ascii_lowercase();
    let (base, gnss) = match name.strip_suffix("+gnss") {
        Some(b) => (b, true),
        None => (name.as_str(), false),
    };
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
    match base {
        "wheel" => {
            c.two_d_mode = true;
            c.sensors.push(wheel());
        }
        "wheel+gyro" => {
            c.two_d_mode = true;
            c.sensors.push(wheel());
            let m = mask_from_names(["vyaw"]).unwrap_or([false; STATE_SIZE]);
            c.sensors.push(SensorConfig::new(
                SensorKind::Imu,
                0,
                reckon_core::msg::topics::IMU,
                m,
            ));
        }
        "wheel+imu" => {
            c.sensors.push(wheel());
            c.sensors.push(full_imu());
        }
        "imu" => c.sensors.push(full_imu()),
        _ => return Err(ConfigError::UnknownPreset(sensors.to_string())),
    }
    if gnss {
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
        c.sensors.push(SensorConfig::new(
            SensorKind::Odom,
            index,
            reckon_core::msg::topics::GPS,
            m,
        ));
    }
    Ok(c)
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
