//! Whole text files read with a ceiling on their size: a configuration, a parameter file, a
//! trajectory. A path to an endless device (`/dev/zero`) or a file far larger than any such
//! file is refused once the ceiling is passed, naming the file, instead of filling memory.

use crate::IoError;
use std::io::Read;
use std::path::Path;

/// The most a configuration or parameter file (rl YAML, navsat YAML, ESKF TOML) may hold.
pub const MAX_CONFIG_BYTES: u64 = 16 << 20;
/// The most a trajectory file (TUM, KITTI, increments CSV) may hold: about 8 million TUM
/// poses.
pub const MAX_TRAJECTORY_BYTES: u64 = 512 << 20;

/// The text of `path`, refused when it holds more than `max` bytes (`what` names the kind of
/// file in the error, e.g. "configuration") or is not UTF-8.
pub fn read_text(path: &Path, what: &str, max: u64) -> Result<String, IoError> {
    let io = |source| IoError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let mut text = String::new();
    file.take(max + 1).read_to_string(&mut text).map_err(io)?;
    if text.len() as u64 > max {
        return Err(IoError::Format {
            path: path.to_path_buf(),
            what: format!(
                "holds more than {} MiB, more than any {what} file (not a {what} file?)",
                max >> 20
            ),
        });
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn issue34_an_endless_device_is_refused_at_the_ceiling() {
        let e = read_text(Path::new("/dev/zero"), "configuration", 1 << 20)
            .expect_err("endless")
            .to_string();
        assert!(
            e.contains("/dev/zero") && e.contains("more than 1 MiB") && e.contains("configuration"),
            "{e}"
        );
        let d = std::env::temp_dir().join(format!("reckon-text-in-{}", std::process::id()));
        std::fs::write(&d, "x".repeat(1 << 20)).unwrap();
        assert_eq!(read_text(&d, "c", 1 << 20).unwrap().len(), 1 << 20);
        assert!(read_text(&d, "c", (1 << 20) - 1).is_err());
        std::fs::write(&d, [0xff, 0xfe]).unwrap();
        assert!(read_text(&d, "c", 1 << 20).is_err());
        std::fs::remove_file(&d).unwrap();
    }
}
