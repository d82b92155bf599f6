#![no_main]
//! robot_localization parameter files (YAML, and reckon's flat TOML form): parsed, and what
//! parses built into an EKF and a UKF node and fed a short drive on every configured topic.
use libfuzzer_sys::fuzz_target;
use reckon_filter::{FilterConfig, FilterKind, Node};
#[path = "config_common.rs"]
mod config_common;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for loaded in [
        FilterConfig::from_rl_yaml(text),
        FilterConfig::from_toml(text),
    ]
    .into_iter()
    .flatten()
    {
        let cfg = loaded.config;
        let topics: Vec<String> = cfg.sensors.iter().map(|s| s.topic.clone()).collect();
        for kind in [FilterKind::Ekf, FilterKind::Ukf] {
            let Ok(mut node) = Node::new(cfg.clone(), kind, &[]) else {
                continue;
            };
            let t = |i: usize| topics.get(i).map_or("none", String::as_str);
            for r in config_common::drive(t(0), t(1), t(2)) {
                node.process_with(&r, &mut |_| {});
            }
            let _ = node.finish();
        }
    }
});
