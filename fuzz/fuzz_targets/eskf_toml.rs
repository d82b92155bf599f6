#![no_main]
//! ESKF TOML files: parsed (and validated), and what parses built into an ESKF node fed a
//! short drive on its configured topics.
use libfuzzer_sys::fuzz_target;
use reckon_filter::eskf::{EskfConfig, EskfNode};
#[path = "config_common.rs"]
mod config_common;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(cfg) = EskfConfig::from_toml_str(text) else {
        return;
    };
    let topics = cfg.topics.clone();
    let mut node = EskfNode::new(cfg);
    for r in config_common::drive(&topics.wheel_odom, &topics.imu, &topics.gnss) {
        node.process(&r);
    }
    let _ = node.innovations();
});
