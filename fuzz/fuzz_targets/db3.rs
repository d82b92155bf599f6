#![no_main]
//! The rosbag2 .db3 reader on arbitrary bytes after the SQLite magic (SQLite's own parser is
//! fuzzed upstream; this exercises reckon's handling of what it returns).
use libfuzzer_sys::fuzz_target;
#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let mut v = b"SQLite format 3\0".to_vec();
    v.extend_from_slice(data);
    common::read_through_file(&v, "db3");
});
