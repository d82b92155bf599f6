// Shared by the targets: write the input to a per-process file in /dev/shm (or the temp
// folder) and read it through the public dispatcher, consuming every record. Any panic is a
// bug; errors are the expected outcome for most inputs.
use std::path::PathBuf;

pub fn scratch(ext: &str) -> PathBuf {
    let base = if std::path::Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    base.join(format!("reckon-fuzz-{}.{ext}", std::process::id()))
}

pub fn read_through(data: &[u8], ext: &str) {
    let p = scratch(ext);
    if std::fs::write(&p, data).is_err() {
        return;
    }
    if let Ok(rec) = reckon_io::open_recording(&p) {
        let _ = rec.topics();
        for r in rec.take(100_000) {
            if r.is_err() {
                break;
            }
        }
    }
}
