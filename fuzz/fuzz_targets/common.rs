// Shared by the targets. MCAP and CSV inputs are read in memory (reckon-io's readers take
// bytes); the ROS 1 bag and SQLite readers need a path (the `rosbag` crate maps a file,
// SQLite opens one), so their input is written to a per-process file on /dev/shm — a tmpfs,
// so memory again, not disk — and removed after (the temp folder where /dev/shm is missing).
// Any panic is a bug; errors are the expected outcome for most inputs.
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

/// For readers that need a path: writes the bytes to tmpfs, reads them through the public
/// dispatcher, removes the file.
pub fn read_through_file(data: &[u8], ext: &str) {
    let shm = std::path::Path::new("/dev/shm");
    let dir = if shm.is_dir() {
        shm.to_path_buf()
    } else {
        std::env::temp_dir()
    };
    let p = dir.join(format!("reckon-fuzz-{}.{ext}", std::process::id()));
    if std::fs::write(&p, data).is_err() {
        return;
    }
    if let Ok(rec) = reckon_io::open_recording(&p) {
        let _ = rec.topics();
        drain(rec);
    }
    let _ = std::fs::remove_file(&p);
}
