// Shared by the targets. MCAP and CSV inputs are read in memory (reckon-io's readers take
// bytes); the ROS 1 bag and SQLite readers need a file (the `rosbag` crate maps one, SQLite
// opens one), written to a per-process file in the temp folder and removed after. Any panic
// is a bug; errors are the expected outcome for most inputs.
use reckon_core::msg::Record;
use reckon_io::IoError;
use std::path::PathBuf;

/// Consumes up to 100 000 records, stopping at the first error.
pub fn drain(records: impl Iterator<Item = Result<Record, IoError>>) {
    for r in records.take(100_000) {
        if r.is_err() {
            break;
        }
    }
}

/// MCAP bytes, read in memory.
pub fn mcap_in_memory(data: &[u8]) {
    if let Ok(r) = reckon_io::mcap_io::McapReader::from_bytes("fuzz.mcap".as_ref(), data.to_vec())
    {
        let _ = r.topics().len();
        drain(r);
    }
}

/// One CSV file's bytes, read in memory as a one-file recording.
pub fn csv_in_memory(data: &[u8]) {
    let files = vec![(PathBuf::from("fuzz.csv"), data.to_vec())];
    if let Ok(r) = reckon_io::csv_io::CsvReader::from_bytes(files) {
        drain(r);
    }
}

/// For readers that need a file: writes it to the temp folder, reads it through the public
/// dispatcher, removes it.
pub fn read_through_file(data: &[u8], ext: &str) {
    let p = std::env::temp_dir().join(format!("reckon-fuzz-{}.{ext}", std::process::id()));
    if std::fs::write(&p, data).is_err() {
        return;
    }
    if let Ok(rec) = reckon_io::open_recording(&p) {
        let _ = rec.topics();
        drain(rec);
    }
    let _ = std::fs::remove_file(&p);
}
