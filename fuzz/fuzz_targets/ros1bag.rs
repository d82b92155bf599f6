#![no_main]
//! The ROS 1 bag reader (header, index, chunks, decompression, payloads) on arbitrary bytes
//! after the bag magic, in memory.
use libfuzzer_sys::fuzz_target;
#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let mut v = b"#ROSBAG V2.0\n".to_vec();
    v.extend_from_slice(data);
    common::ros1bag_in_memory(&v);
});
