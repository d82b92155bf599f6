// Shared by the targets. MCAP, ROS 1 bag and CSV inputs are read in memory (reckon-io's
// readers take bytes). The rosbag2 .db3 reader cannot: SQLite opens a file by name (reckon-io
// reads .db3 through rusqlite with a path, and an in-memory database would need SQLite's
// deserialize API, which the reader does not use), so that input is written to a per-process
// file on /dev/shm — a tmpfs, so memory again, not disk — and removed after (the temp folder
// where /dev/shm is missing). Any panic is a bug; errors are the expected outcome for most
// inputs.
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

/// ROS 1 bag bytes, read in memory.
pub fn ros1bag_in_memory(data: &[u8]) {
    if let Ok(r) = reckon_io::ros1bag::BagReader::from_bytes("fuzz.bag".as_ref(), data.to_vec()) {
        let _ = r.topics().len();
        drain(r.records());
    }
}

/// One CSV file's bytes, read in memory as a one-file recording.
pub fn csv_in_memory(data: &[u8]) {
    let files = vec![(PathBuf::from("fuzz.csv"), data.to_vec())];
    if let Ok(r) = reckon_io::csv_io::CsvReader::from_bytes(files) {
        drain(r);
    }
}

/// For the reader that needs a path (SQLite, see above): writes the bytes to tmpfs, reads them through the public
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
