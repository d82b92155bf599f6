//! Writing a tuned configuration: rl YAML for the EKF/UKF, ESKF TOML for the ESKF.
//!
//! - With an input rl YAML file only `process_noise_covariance` is rewritten (replaced where
//!   the file has it, inserted beside the first parameter where it does not); every other
//!   line, comment and key of the file is kept as it was.
//! - Without one, the complete configuration is written as a ROS 2 parameter file
//!   (`<filter>_filter_node: ros__parameters: …`).
//! - ESKF: the whole configuration as TOML under `[eskf]`.
//!
//! Every output is read back before it is returned and must give exactly the intended
//! configuration; anything else is an error, never a file that would load differently.

use anyhow::{Result, anyhow, bail};
use reckon_filter::config::SensorKind;
use reckon_filter::eskf::EskfConfig;
use reckon_filter::state::{STATE_SIZE, StateCovariance};
use reckon_filter::{FilterConfig, SensorConfig};
use std::fmt::Write as _;

/// A 15×15 matrix as an rl YAML list: 15 diagonal values when it is diagonal, else 225
/// row-major values, one row per line (continuation lines indented by `indent` + 2).
fn matrix_yaml(m: &StateCovariance, indent: usize) -> String {
    let diagonal = (0..STATE_SIZE).all(|i| (0..STATE_SIZE).all(|j| i == j || m[(i, j)] == 0.0));
    if diagonal {
        let v: Vec<String> = (0..STATE_SIZE).map(|i| m[(i, i)].to_string()).collect();
        return format!("[{}]", v.join(", "));
    }
    let pad = " ".repeat(indent + 2);
    let rows: Vec<String> = (0..STATE_SIZE)
        .map(|i| {
            let v: Vec<String> = (0..STATE_SIZE).map(|j| m[(i, j)].to_string()).collect();
            format!("{pad}{}", v.join(", "))
        })
        .collect();
    format!("[\n{}\n{}]", rows.join(",\n"), " ".repeat(indent))
}

fn indent_of(line: &str) -> usize {
    line.len() - line.trim_start().len()
}

/// `key: value` on a line: (indent, key, text after the colon).
fn key_of(line: &str) -> Option<(usize, &str, &str)> {
    let t = line.trim_start();
    if t.starts_with('#') || t.starts_with('-') {
        return None;
    }
    let colon = t.find(':')?;
    let key = t[..colon].trim().trim_matches(|c| c == '"' || c == '\'');
    if key.is_empty() || !key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return None;
    }
    Some((indent_of(line), key, &t[colon + 1..]))
}

/// Lines `start..end` that hold the value of the key on line `start`.
fn value_extent(lines: &[&str], start: usize) -> usize {
    let Some((ind, _, rest)) = key_of(lines[start]) else {
        return start + 1;
    };
    let rest = rest.split('#').next().unwrap_or("").trim();
    if rest.starts_with('[') {
        let mut depth = 0i64;
        for (k, line) in lines.iter().enumerate().skip(start) {
            let text = if k == start { rest } else { line };
            let text = text.split('#').next().unwrap_or("");
            depth += text.matches('[').count() as i64 - text.matches(']').count() as i64;
            if depth <= 0 {
                return k + 1;
            }
        }
        return lines.len();
    }
    if !rest.is_empty() {
        return start + 1;
    }
    // block sequence: deeper lines, or "- " items at the key's own indent
    let mut end = start + 1;
    while end < lines.len() {
        let l = lines[end];
        let t = l.trim_start();
        if t.is_empty() || indent_of(l) > ind || (indent_of(l) == ind && t.starts_with('-')) {
            end += 1;
        } else {
            break;
        }
    }
    end
}

/// Rewrites `process_noise_covariance` in an rl YAML text (see the module docs); `note` is a
/// comment line put above the key.
pub fn edit_rl_yaml(
    text: &str,
    node: Option<&str>,
    expected: &FilterConfig,
    note: &str,
) -> Result<String> {
    let lines: Vec<&str> = text.lines().collect();
    let key = "process_noise_covariance";
    let found = lines
        .iter()
        .position(|l| key_of(l).is_some_and(|(_, k, _)| k == key));
    let (at, end, indent) = match found {
        Some(i) => (i, value_extent(&lines, i), indent_of(lines[i])),
        None => {
            // beside the first key that has a value (a parameter, not a node or namespace)
            let i = lines
                .iter()
                .position(|l| {
                    key_of(l).is_some_and(|(_, k, rest)| {
                        k != "ros__parameters"
                            && !rest.split('#').next().unwrap_or("").trim().is_empty()
                    })
                })
                .ok_or_else(|| anyhow!("the input file has no parameter to place {key} beside"))?;
            (i, i, indent_of(lines[i]))
        }
    };
    let mut out = String::new();
    for l in &lines[..at] {
        out.push_str(l);
        out.push('\n');
    }
    let pad = " ".repeat(indent);
    let _ = writeln!(out, "{pad}# {note}");
    let _ = writeln!(
        out,
        "{pad}{key}: {}",
        matrix_yaml(&expected.process_noise_covariance, indent)
    );
    for l in &lines[end..] {
        out.push_str(l);
        out.push('\n');
    }
    let back = FilterConfig::from_rl_yaml_node(&out, node)
        .map_err(|e| anyhow!("internal: the edited file does not parse: {e}"))?;
    if &back.config != expected {
        bail!("internal: the edited file does not read back as the tuned configuration");
    }
    Ok(out)
}

fn bools(m: &[bool]) -> String {
    let v: Vec<&str> = m
        .iter()
        .map(|&b| if b { "true" } else { "false" })
        .collect();
    format!("[{}]", v.join(", "))
}

fn sensor_yaml(out: &mut String, pad: &str, s: &SensorConfig) {
    let n = s.name();
    let _ = writeln!(out, "{pad}{n}: \"{}\"", s.topic);
    let _ = writeln!(out, "{pad}{n}_config: {}", bools(&s.config));
    let _ = writeln!(out, "{pad}{n}_differential: {}", s.differential);
    let _ = writeln!(out, "{pad}{n}_relative: {}", s.relative);
    let _ = writeln!(out, "{pad}{n}_queue_size: {}", s.queue_size);
    let _ = writeln!(out, "{pad}{n}_nodelay: {}", s.nodelay);
    let thr = |out: &mut String, k: &str, v: f64| {
        if v < f64::MAX {
            let _ = writeln!(out, "{pad}{n}{k}: {v}");
        }
    };
    match s.kind {
        SensorKind::Odom => {
            let _ = writeln!(
                out,
                "{pad}{n}_pose_use_child_frame: {}",
                s.pose_use_child_frame
            );
            thr(out, "_pose_rejection_threshold", s.pose_rejection_threshold);
            thr(
                out,
                "_twist_rejection_threshold",
                s.twist_rejection_threshold,
            );
        }
        SensorKind::Pose => {
            let _ = writeln!(
                out,
                "{pad}{n}_pose_use_child_frame: {}",
                s.pose_use_child_frame
            );
            thr(out, "_rejection_threshold", s.pose_rejection_threshold);
        }
        SensorKind::Twist => thr(out, "_rejection_threshold", s.twist_rejection_threshold),
        SensorKind::Imu => {
            thr(out, "_pose_rejection_threshold", s.pose_rejection_threshold);
            thr(
                out,
                "_twist_rejection_threshold",
                s.twist_rejection_threshold,
            );
            thr(
                out,
                "_linear_acceleration_rejection_threshold",
                s.linear_acceleration_rejection_threshold,
            );
            let _ = writeln!(
                out,
                "{pad}{n}_remove_gravitational_acceleration: {}",
                s.remove_gravitational_acceleration
            );
        }
    }
}

/// `c` with its sensors in the order the rl YAML reader gives them (odomN, twistN, poseN,
/// imuN, each by index): the file cannot keep another order, and the filter does not depend
/// on it (measurements are queued by stamp).
pub fn canonical(c: &FilterConfig) -> FilterConfig {
    let rank = |k: SensorKind| match k {
        SensorKind::Odom => 0,
        SensorKind::Twist => 1,
        SensorKind::Pose => 2,
        SensorKind::Imu => 3,
    };
    let mut c = c.clone();
    c.sensors.sort_by_key(|s| (rank(s.kind), s.index));
    c
}

/// The complete configuration as a ROS 2 rl parameter file for node `node`
/// (`ekf_filter_node` / `ukf_filter_node`); `ukf` adds alpha, kappa and beta.
pub fn rl_yaml_of(c: &FilterConfig, node: &str, ukf: bool, header: &str) -> Result<String> {
    if c.use_control {
        bail!("internal: writing a configuration with use_control is not supported");
    }
    let mut out = String::new();
    for l in header.lines() {
        let _ = writeln!(out, "# {l}");
    }
    let _ = writeln!(out, "{node}:\n  ros__parameters:");
    let p = "    ";
    let _ = writeln!(out, "{p}frequency: {}", c.frequency);
    let _ = writeln!(out, "{p}sensor_timeout: {}", c.sensor_timeout);
    let _ = writeln!(out, "{p}two_d_mode: {}", c.two_d_mode);
    let _ = writeln!(out, "{p}transform_time_offset: {}", c.transform_time_offset);
    let _ = writeln!(out, "{p}transform_timeout: {}", c.transform_timeout);
    let _ = writeln!(out, "{p}print_diagnostics: {}", c.print_diagnostics);
    let _ = writeln!(out, "{p}debug: {}", c.debug);
    let _ = writeln!(
        out,
        "{p}permit_corrected_publication: {}",
        c.permit_corrected_publication
    );
    let _ = writeln!(out, "{p}publish_acceleration: {}", c.publish_acceleration);
    let _ = writeln!(out, "{p}publish_tf: {}", c.publish_tf);
    for (k, v) in [
        ("map_frame", &c.map_frame),
        ("odom_frame", &c.odom_frame),
        ("base_link_frame", &c.base_link_frame),
        ("base_link_frame_output", &c.base_link_frame_output),
        ("world_frame", &c.world_frame),
    ] {
        let _ = writeln!(out, "{p}{k}: \"{v}\"");
    }
    let _ = writeln!(
        out,
        "{p}predict_to_current_time: {}",
        c.predict_to_current_time
    );
    let _ = writeln!(out, "{p}smooth_lagged_data: {}", c.smooth_lagged_data);
    let _ = writeln!(out, "{p}history_length: {}", c.history_length);
    let _ = writeln!(out, "{p}reset_on_time_jump: {}", c.reset_on_time_jump);
    let _ = writeln!(
        out,
        "{p}dynamic_process_noise_covariance: {}",
        c.dynamic_process_noise_covariance
    );
    let _ = writeln!(
        out,
        "{p}gravitational_acceleration: {}",
        c.gravitational_acceleration
    );
    let init: Vec<String> = c.initial_state.iter().map(|v| v.to_string()).collect();
    let _ = writeln!(out, "{p}initial_state: [{}]", init.join(", "));
    if ukf {
        let _ = writeln!(
            out,
            "{p}alpha: {}\n{p}kappa: {}\n{p}beta: {}",
            c.alpha, c.kappa, c.beta
        );
    }
    for s in &canonical(c).sensors {
        sensor_yaml(&mut out, p, s);
    }
    let _ = writeln!(
        out,
        "{p}initial_estimate_covariance: {}",
        matrix_yaml(&c.initial_estimate_covariance, 4)
    );
    let _ = writeln!(
        out,
        "{p}process_noise_covariance: {}",
        matrix_yaml(&c.process_noise_covariance, 4)
    );
    let back = FilterConfig::from_rl_yaml(&out)
        .map_err(|e| anyhow!("internal: the written file does not parse: {e}"))?;
    if canonical(&back.config) != canonical(c) {
        bail!("internal: the written file does not read back as the tuned configuration");
    }
    Ok(out)
}

/// The ESKF configuration as TOML (`[eskf]` tables), with `header` as comment lines.
pub fn eskf_toml_of(c: &EskfConfig, header: &str) -> Result<String> {
    #[derive(serde::Serialize)]
    struct Doc<'a> {
        eskf: &'a EskfConfig,
    }
    let body = toml::to_string(&Doc { eskf: c }).map_err(|e| anyhow!("internal: TOML: {e}"))?;
    let mut out = String::new();
    for l in header.lines() {
        let _ = writeln!(out, "# {l}");
    }
    out.push_str(&body);
    let back = EskfConfig::from_toml_str(&out)
        .map_err(|e| anyhow!("internal: the written TOML does not parse: {e}"))?;
    if &back != c {
        bail!("internal: the written TOML does not read back as the tuned configuration");
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use reckon_filter::eskf::ImuProfile;

    fn tuned(base: &FilterConfig, s: f64) -> FilterConfig {
        let mut c = base.clone();
        c.process_noise_covariance *= s;
        c
    }

    #[test]
    fn preset_round_trips_as_a_complete_file() {
        for set in ["wheel", "wheel+gyro", "wheel+imu+gnss"] {
            let mut p = reckon_filter::preset(set).expect("preset");
            // the preset rules are reckon's, not rl parameters: tune runs without them
            p.preset_rules = None;
            let c = tuned(&p, 0.01);
            let text = rl_yaml_of(&c, "ekf_filter_node", false, "tuned").expect("write");
            assert!(text.starts_with("# tuned\nekf_filter_node:\n  ros__parameters:\n"));
            let back = FilterConfig::from_rl_yaml(&text).expect("parse").config;
            assert_eq!(back, canonical(&c), "{set}");
        }
    }

    #[test]
    fn edit_replaces_only_the_process_noise() {
        let input = "# my robot\nekf_se:\n  ros__parameters:\n    frequency: 50.0  # Hz\n    \
                     process_noise_covariance: [1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,\n      \
                     0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]\n    odom0: /wheel\n    \
                     odom0_config: [vx]\n";
        let base = FilterConfig::from_rl_yaml(input);
        // 30 values is neither 15 nor 225: the input is rejected as rl would
        assert!(base.is_err());
        let input = input.replace(",\n      0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]", "]");
        let base = FilterConfig::from_rl_yaml(&input).expect("input").config;
        let want = tuned(&base, 0.5);
        let out = edit_rl_yaml(&input, None, &want, "tuned").expect("edit");
        assert!(out.contains("# my robot\n") && out.contains("frequency: 50.0  # Hz\n"));
        assert!(
            out.contains("    # tuned\n    process_noise_covariance: [0.5, 0, 0"),
            "{out}"
        );
        assert!(
            out.ends_with("    odom0: /wheel\n    odom0_config: [vx]\n"),
            "{out}"
        );
        // a file without the key gets it beside its first parameter
        let bare = "frequency: 30\nodom0: /wheel\nodom0_config: [vx]\n";
        let base = FilterConfig::from_rl_yaml(bare).expect("bare").config;
        let want = tuned(&base, 0.1);
        let out = edit_rl_yaml(bare, None, &want, "tuned").expect("insert");
        assert!(
            out.starts_with("# tuned\nprocess_noise_covariance: ["),
            "{out}"
        );
        assert!(out.ends_with("frequency: 30\nodom0: /wheel\nodom0_config: [vx]\n"));
    }

    #[test]
    fn full_matrix_and_block_sequences_are_replaced_whole() {
        let mut q = StateCovariance::identity() * 0.1;
        q[(0, 1)] = 0.01;
        q[(1, 0)] = 0.01;
        let diag: String = (0..15).map(|_| "  - 0.2\n").collect();
        let input = format!("process_noise_covariance:\n{diag}odom0: /wheel\nodom0_config: [vx]\n");
        let mut want = FilterConfig::from_rl_yaml(&input).expect("block").config;
        want.process_noise_covariance = q;
        let out = edit_rl_yaml(&input, None, &want, "tuned").expect("edit");
        assert!(!out.contains("- 0.2"), "{out}");
        // the comment, the key with `[`, 15 rows, the closing `]`, the two untouched lines
        assert_eq!(out.matches('\n').count(), 1 + 1 + 15 + 1 + 2, "{out}");
    }

    #[test]
    fn eskf_toml_round_trips() {
        let mut c = EskfConfig::for_sensor_set("wheel+imu", ImuProfile::Industrial).expect("set");
        c.imu.accel_noise_density = Some(1.5e-3);
        c.wheel.slip_noise_m = 2e-3;
        let text = eskf_toml_of(&c, "tuned").expect("toml");
        assert!(text.starts_with("# tuned\n"));
        assert_eq!(EskfConfig::from_toml_str(&text).expect("parse"), c);
    }
}
