//! From a flat parameter map to a [`FilterConfig`]: the known keys, value conversion
//! (numbers, masks, matrices), validation and rl's defaults.

use super::{
    ConfigError, FilterConfig, Loaded, MAX_FREQUENCY_HZ, SensorConfig, SensorKind, Value, bad,
};
use crate::control::ControlParams;
use crate::state::*;
use reckon_core::limits::{self, LimitError};
use std::collections::BTreeMap;

/// Largest magnitude of a covariance entry (`process_noise_covariance`,
/// `initial_estimate_covariance`). rl files use 1e-9 to about 1e3; a variance of 1e12 is a
/// standard deviation of 1000 km (or 1e6 rad), and still leaves the Joseph-form update of a
/// 1e-3 variance measurement nine decimal digits. 1e308 overflows the first product.
pub const MAX_COVARIANCE: f64 = 1e12;
/// Largest magnitude of a control limit or gain and of an initial velocity or acceleration
/// (m/s, rad/s, m/s², rad/s²; per axis): Mach 3, far above any ground vehicle.
pub const MAX_CONTROL: f64 = 1e3;
/// Largest magnitude of the UKF's `alpha`, `kappa` and `beta` (rl: 0 < alpha ≤ 1, kappa
/// usually 0 or 3 − n, beta 2).
pub const MAX_SIGMA_POINT: f64 = 1e3;
/// Most messages a sensor's `_queue_size` may hold.
pub const MAX_QUEUE: u64 = 1_000_000;

pub(super) fn is_known_global(k: &str) -> bool {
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

/// `odom0_config` → (Odom, 0, "_config").
pub(super) fn parse_sensor_key(k: &str) -> Option<(SensorKind, usize, &str)> {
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

/// A number held to `check` (a check of the shared table, `reckon_core::limits`, or one of
/// this file's ceilings); the error names the key, the value and the rule.
fn ranged(
    key: &str,
    v: &Value,
    check: impl Fn(&str, f64) -> Result<f64, LimitError>,
) -> Result<f64, ConfigError> {
    let x = as_f64(key, v)?;
    check(key, x).map_err(|e| bad(key, v, e.rule))
}

/// A signed quantity within ±`bound`.
fn within(bound: f64) -> impl Fn(&str, f64) -> Result<f64, LimitError> {
    move |what, x| limits::in_range(what, x, -bound, bound)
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

/// Six numbers (a control key: one per axis vx vy vz vroll vpitch vyaw), each within
/// ±[`MAX_CONTROL`].
fn as_6(key: &str, v: &Value) -> Result<[f64; 6], ConfigError> {
    let l = as_f64_list(key, v)?;
    let six: [f64; 6] = l
        .as_slice()
        .try_into()
        .map_err(|_| bad(key, v, format!("expected 6 values, got {}", l.len())))?;
    if let Some((i, x)) = six
        .iter()
        .enumerate()
        .find(|(_, x)| !(x.abs() <= MAX_CONTROL))
    {
        return Err(bad(
            key,
            v,
            format!(
                "entry {i} ({}) must be a finite number within ±{MAX_CONTROL}",
                limits::show(*x)
            ),
        ));
    }
    Ok(six)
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
    if let Some((i, x)) = l
        .iter()
        .enumerate()
        .find(|(_, x)| !(x.abs() <= MAX_COVARIANCE))
    {
        return Err(bad(
            key,
            v,
            format!(
                "entry {i} ({}): every entry must be a finite number within \
                 ±{MAX_COVARIANCE:e} (a variance of 1e12 is a standard deviation of 1000 km or \
                 1e6 rad)",
                limits::show(*x)
            ),
        ));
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

pub(super) fn resolve(params: &BTreeMap<String, Value>) -> Result<Loaded, ConfigError> {
    let p = Params(params);
    let mut c = FilterConfig::default();
    let mut warnings = Vec::new();
    resolve_timing_and_frames(&p, &mut c, &mut warnings)?;
    resolve_model(&p, &mut c)?;
    c.sensors = checked_sensors(sensor_keys(params, &mut warnings)?, &mut warnings);
    warn_numbering_gaps(&c.sensors, &mut warnings);
    c.control = if c.use_control {
        Some(resolve_control(&p, &c.sensors, &mut warnings)?)
    } else {
        None
    };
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

/// The parameter map, with setters that convert a key's value into a field when the key is
/// given (and return the value, for the checks that follow).
struct Params<'a>(&'a BTreeMap<String, Value>);

impl<'a> Params<'a> {
    fn get(&self, k: &str) -> Option<&'a Value> {
        self.0.get(k)
    }

    /// Sets `field` from key `k` held to `check` (see [`ranged`]).
    fn ranged(
        &self,
        k: &str,
        field: &mut f64,
        check: impl Fn(&str, f64) -> Result<f64, LimitError>,
    ) -> Result<Option<&'a Value>, ConfigError> {
        let v = self.get(k);
        if let Some(v) = v {
            *field = ranged(k, v, check)?;
        }
        Ok(v)
    }

    fn bool(&self, k: &str, field: &mut bool) -> Result<Option<&'a Value>, ConfigError> {
        self.set(k, field, as_bool)
    }

    fn string(&self, k: &str, field: &mut String) -> Result<Option<&'a Value>, ConfigError> {
        self.set(k, field, as_string)
    }

    fn set<T>(
        &self,
        k: &str,
        field: &mut T,
        convert: fn(&str, &Value) -> Result<T, ConfigError>,
    ) -> Result<Option<&'a Value>, ConfigError> {
        let v = self.get(k);
        if let Some(v) = v {
            *field = convert(k, v)?;
        }
        Ok(v)
    }
}

/// The node's rate and timing, frames, lagged-data and start-up keys.
fn resolve_timing_and_frames(
    p: &Params<'_>,
    c: &mut FilterConfig,
    warnings: &mut Vec<String>,
) -> Result<(), ConfigError> {
    if let Some(v) = p.ranged("frequency", &mut c.frequency, limits::finite)?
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
    p.ranged("sensor_timeout", &mut c.sensor_timeout, limits::span_s)?;
    p.bool("two_d_mode", &mut c.two_d_mode)?;
    p.ranged(
        "transform_time_offset",
        &mut c.transform_time_offset,
        within(limits::MAX_SPAN_S),
    )?;
    p.ranged(
        "transform_timeout",
        &mut c.transform_timeout,
        limits::span_s,
    )?;
    p.bool("print_diagnostics", &mut c.print_diagnostics)?;
    p.bool("debug", &mut c.debug)?;
    p.bool(
        "permit_corrected_publication",
        &mut c.permit_corrected_publication,
    )?;
    p.bool("publish_acceleration", &mut c.publish_acceleration)?;
    p.bool("publish_tf", &mut c.publish_tf)?;
    p.string("map_frame", &mut c.map_frame)?;
    p.string("odom_frame", &mut c.odom_frame)?;
    p.string("base_link_frame", &mut c.base_link_frame)?;
    c.world_frame = c.odom_frame.clone();
    p.string("world_frame", &mut c.world_frame)?;
    c.base_link_frame_output = c.base_link_frame.clone();
    p.string("base_link_frame_output", &mut c.base_link_frame_output)?;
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
    p.bool("predict_to_current_time", &mut c.predict_to_current_time)?;
    p.bool("smooth_lagged_data", &mut c.smooth_lagged_data)?;
    // rl takes the magnitude of a negative history length
    p.ranged("history_length", &mut c.history_length, |w, x| {
        limits::span_s(w, x.abs()).map(|_| x)
    })?;
    c.history_length = c.history_length.abs();
    if c.history_length > 0.0 && !c.smooth_lagged_data {
        warnings.push(
            "history_length: has no effect without smooth_lagged_data: true (late measurements \
             are fused at the current state)"
                .into(),
        );
    }
    p.bool("reset_on_time_jump", &mut c.reset_on_time_jump)?;
    p.bool("disabled_at_startup", &mut c.disabled_at_startup)?;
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
    Ok(())
}

/// The model's keys: process noise, the initial state and covariance, gravity, control
/// switches and the UKF's sigma-point parameters.
fn resolve_model(p: &Params<'_>, c: &mut FilterConfig) -> Result<(), ConfigError> {
    p.bool(
        "dynamic_process_noise_covariance",
        &mut c.dynamic_process_noise_covariance,
    )?;
    if let Some(v) = p.get("process_noise_covariance") {
        let m = as_matrix("process_noise_covariance", v)?;
        check_covariance("process_noise_covariance", v, &m)?;
        c.process_noise_covariance = m;
    }
    if let Some(v) = p.get("initial_estimate_covariance") {
        let m = as_matrix("initial_estimate_covariance", v)?;
        check_covariance("initial_estimate_covariance", v, &m)?;
        c.initial_estimate_covariance = m;
    }
    if let Some(v) = p.get("initial_state") {
        let l = as_f64_list("initial_state", v)?;
        if l.len() != STATE_SIZE || l.iter().any(|x| !x.is_finite()) {
            return Err(bad("initial_state", v, "expected 15 finite values"));
        }
        for (i, &x) in l.iter().enumerate() {
            let held = match i {
                X..=Z => limits::distance_m(NAMES[i], x),
                ROLL..=YAW => limits::angle_rad(NAMES[i], x),
                _ => within(MAX_CONTROL)(NAMES[i], x),
            };
            if let Err(e) = held {
                return Err(bad("initial_state", v, format!("{}: {}", NAMES[i], e)));
            }
        }
        c.initial_state = StateVector::from_column_slice(&l);
    }
    p.ranged(
        "gravitational_acceleration",
        &mut c.gravitational_acceleration,
        |w, x| limits::in_range(w, x, 0.0, 100.0),
    )?;
    p.bool("use_control", &mut c.use_control)?;
    p.bool("stamped_control", &mut c.stamped_control)?;
    p.string("control_topic", &mut c.control_topic)?;
    let alpha = p.ranged("alpha", &mut c.alpha, within(MAX_SIGMA_POINT))?;
    p.ranged("kappa", &mut c.kappa, within(MAX_SIGMA_POINT))?;
    p.ranged("beta", &mut c.beta, within(MAX_SIGMA_POINT))?;
    if let Some(v) = alpha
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
    Ok(())
}

/// The sensors' keys (`odom0`, `odom0_config`, …) gathered per sensor, in rl's order of
/// kinds (odom, twist, pose, imu) and then by index; a key no sensor knows is a warning.
fn sensor_keys(
    params: &BTreeMap<String, Value>,
    warnings: &mut Vec<String>,
) -> Result<BTreeMap<(u8, usize), SensorConfig>, ConfigError> {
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
        if !sensor_key(s, key, suffix, v)? {
            warnings.push(format!("unknown parameter '{key}' (ignored)"));
        }
    }
    Ok(sensors)
}

/// Sets the field of sensor `s` that `key` (with the part after the sensor's name,
/// `suffix`) names; false when this kind of sensor has no such key.
fn sensor_key(
    s: &mut SensorConfig,
    key: &str,
    suffix: &str,
    v: &Value,
) -> Result<bool, ConfigError> {
    use SensorKind::*;
    let k = key;
    match (s.kind, suffix) {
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
            if !(q >= 0.0 && q <= MAX_QUEUE as f64) || q.fract() != 0.0 {
                return Err(bad(
                    k,
                    v,
                    format!("expected a whole number of messages from 0 to {MAX_QUEUE}"),
                ));
            }
            s.queue_size = q as usize;
        }
        (Odom | Pose, "_pose_use_child_frame") => s.pose_use_child_frame = as_bool(k, v)?,
        (Odom | Imu, "_pose_rejection_threshold") => s.pose_rejection_threshold = threshold(k, v)?,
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
        _ => return Ok(false),
    }
    Ok(true)
}

/// The sensors that take part, in order: without a topic a sensor is left out, differential
/// wins over relative, and the states a sensor kind cannot measure are cleared from its
/// `_config` (each with a warning).
fn checked_sensors(
    sensors: BTreeMap<(u8, usize), SensorConfig>,
    warnings: &mut Vec<String>,
) -> Vec<SensorConfig> {
    let mut list: Vec<SensorConfig> = Vec::new();
    for (_, mut s) in sensors {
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
        match s.kind {
            SensorKind::Odom | SensorKind::Twist => clear_unmeasurable(
                &mut s,
                AX..=AZ,
                "rl would fuse hidden zero accelerations",
                warnings,
            ),
            SensorKind::Pose => {
                clear_unmeasurable(&mut s, VX..=AZ, "a pose carries no velocity", warnings)
            }
            SensorKind::Imu => {
                clear_unmeasurable(&mut s, X..=Z, "an IMU measures no position", warnings);
                clear_unmeasurable(
                    &mut s,
                    VX..=VZ,
                    "an IMU measures no linear velocity",
                    warnings,
                );
            }
        }
        if s.kind == SensorKind::Twist {
            clear_unmeasurable(&mut s, X..=YAW, "a twist carries no pose", warnings);
        }
        if !s.config.iter().any(|&b| b) {
            warnings.push(format!(
                "{name}: all of {name}_config is false; not subscribed"
            ));
        }
        list.push(s);
    }
    list
}

/// Clears the states in `range` from `s`'s `_config`, with a warning naming those that were
/// set and why the sensor cannot measure them.
fn clear_unmeasurable(
    s: &mut SensorConfig,
    range: std::ops::RangeInclusive<usize>,
    what: &str,
    warnings: &mut Vec<String>,
) {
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
}

/// rl stops at the first gap in a kind's numbering; reckon keeps the later sensors but says so.
fn warn_numbering_gaps(list: &[SensorConfig], warnings: &mut Vec<String>) {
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
}

/// The control keys (`use_control` is true): the axes (an IMU that fuses an acceleration
/// switches its linear axis off), the limits and gains, the timeout.
fn resolve_control(
    p: &Params<'_>,
    sensors: &[SensorConfig],
    warnings: &mut Vec<String>,
) -> Result<ControlParams, ConfigError> {
    let key = "control_config";
    let v = p.get(key).ok_or_else(|| {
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
    let six = |k: &str| p.get(k).map(|v| as_6(k, v)).transpose();
    let acceleration_limits = six("acceleration_limits")?.unwrap_or([1.0; 6]);
    let deceleration_limits = six("deceleration_limits")?.unwrap_or(acceleration_limits);
    let acceleration_gains = six("acceleration_gains")?.ok_or_else(|| {
        bad(
            "acceleration_gains",
            &Value::Null(()),
            "required when use_control is true (robot_localization has no default)",
        )
    })?;
    let deceleration_gains = six("deceleration_gains")?.unwrap_or(acceleration_gains);
    let timeout = match p.get("control_timeout") {
        Some(v) => ranged("control_timeout", v, within(limits::MAX_SPAN_S))?,
        None => 0.0,
    };
    for s in sensors.iter().filter(|s| s.kind == SensorKind::Imu) {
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
    Ok(ControlParams {
        axes,
        acceleration_limits,
        deceleration_limits,
        acceleration_gains,
        deceleration_gains,
        timeout,
    })
}
