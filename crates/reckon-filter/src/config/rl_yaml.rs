//! The layout of robot_localization YAML files: picking the parameter map of one node out of a
//! ROS 2 (`ros__parameters`) or ROS 1 (flat or namespaced) file.

use super::resolve::{is_known_global, parse_sensor_key};
use super::{ConfigError, Value};
use std::collections::BTreeMap;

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
                Some(Value::Map(p)) if !p.is_empty() => Some((k, p)),
                _ => None,
            },
            _ => None,
        })
        .collect();
    // a node whose ros__parameters are empty (`ros__parameters:` and nothing under it, or
    // `{}`) or not a mapping, when it is the node read: named as such, not read as a ROS 1
    // file with an unknown parameter `ros__parameters`
    let empty = top.iter().find_map(|(k, v)| match v {
        Value::Map(m) => match m.get("ros__parameters") {
            Some(Value::Map(p)) if !p.is_empty() => None,
            Some(p) if node.map_or(ros2.is_empty(), |n| n == k) => Some((k, p)),
            _ => None,
        },
        _ => None,
    });
    if let Some((k, p)) = empty {
        return Err(ConfigError::Layout(match p {
            Value::Map(_) | Value::Null(()) => format!(
                "node '{k}': its ros__parameters are empty (the node's parameters go indented \
                 under ros__parameters:)"
            ),
            other => format!(
                "node '{k}': ros__parameters is {other}, not a mapping of parameter names to \
                 values"
            ),
        }));
    }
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
