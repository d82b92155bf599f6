#![no_main]
//! rl navsat_transform parameter files: parsed, and what parses built into a navsat node fed
//! odometry, IMU and fixes over two seconds, then advanced to the end.
use libfuzzer_sys::fuzz_target;
use reckon_core::msg::Message;
use reckon_filter::frames::FrameGraph;
use reckon_filter::navsat::{Navsat, NavsatConfig};
#[path = "config_common.rs"]
mod config_common;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok((cfg, _warnings)) = NavsatConfig::from_rl_yaml(text, None) else {
        return;
    };
    let mut node = Navsat::new(cfg, FrameGraph::new());
    for r in config_common::drive("odom", "imu", "fix") {
        match &r.msg {
            Message::Odometry(o) => node.on_odometry(o),
            Message::Imu(m) => node.on_imu(m),
            Message::NavSatFix(f) => node.on_fix(f),
            _ => {}
        }
        let _ = node.advance(r.log_time_ns);
    }
    let _ = node.advance(3_000_000_000);
});
