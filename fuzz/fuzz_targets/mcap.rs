#![no_main]
//! The MCAP reader (summary, chunk index, chunks, CRCs, decompression) on arbitrary files.
use libfuzzer_sys::fuzz_target;
#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    common::mcap_in_memory(data);
});
