#![no_main]
//! The CSV reader (comments, header inference, cells, time parsing) on arbitrary text.
use libfuzzer_sys::fuzz_target;
#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    common::csv_in_memory(data);
    if let Ok(s) = std::str::from_utf8(data) {
        let _ = reckon_io::csv_io::parse_seconds_ns(s);
    }
});
