//! Atomic output files: write to a temporary file in the target's folder, rename on commit.
//!
//! An interrupted or failed run therefore never leaves a file under the final name that looks
//! complete: until [`AtomicFile::commit`] the data lives in a hidden `.NAME.tmp-PID-N` file in
//! the same folder (same filesystem, so the rename is atomic on POSIX), and dropping an
//! uncommitted [`AtomicFile`] removes that temporary file. A process killed by a signal can
//! leave the hidden temporary behind, never a truncated file under the final name.

use crate::IoError;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A buffered file that appears under its final name only when committed.
pub struct AtomicFile {
    file: Option<BufWriter<File>>,
    tmp: PathBuf,
    target: PathBuf,
}

impl AtomicFile {
    /// Creates the temporary file beside `target`. The folder must exist.
    pub fn create(target: &Path) -> Result<Self, IoError> {
        let io_err = |source| IoError::Io {
            path: target.to_path_buf(),
            source,
        };
        let name = target
            .file_name()
            .ok_or_else(|| {
                io_err(std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    "output path has no file name",
                ))
            })?
            .to_string_lossy()
            .into_owned();
        let dir = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if target.is_dir() {
            return Err(io_err(std::io::Error::new(
                std::io::ErrorKind::IsADirectory,
                "output path is a directory",
            )));
        }
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp = dir.join(format!(".{name}.tmp-{}-{n}", std::process::id()));
        let file = File::create(&tmp).map_err(|source| IoError::Io {
            path: tmp.clone(),
            source,
        })?;
        Ok(Self {
            file: Some(BufWriter::with_capacity(1 << 20, file)),
            tmp,
            target: target.to_path_buf(),
        })
    }

    /// The final path.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// The temporary path the data is written to until commit.
    pub fn temp_path(&self) -> &Path {
        &self.tmp
    }

    /// Flushes, closes and renames the temporary file to the target (replacing it).
    pub fn commit(mut self) -> Result<(), IoError> {
        let Some(buf) = self.file.take() else {
            return Ok(());
        };
        let file = buf.into_inner().map_err(|e| IoError::Io {
            path: self.tmp.clone(),
            source: e.into_error(),
        })?;
        drop(file);
        std::fs::rename(&self.tmp, &self.target).map_err(|source| IoError::Io {
            path: self.target.clone(),
            source,
        })?;
        // Nothing left to clean up: mark as committed so Drop does nothing.
        self.tmp = PathBuf::new();
        Ok(())
    }

    fn inner(&mut self) -> std::io::Result<&mut BufWriter<File>> {
        self.file
            .as_mut()
            .ok_or_else(|| std::io::Error::other("atomic file already committed"))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.inner()?.write(buf)
    }
    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        self.inner()?.write_all(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner()?.flush()
    }
}

impl Seek for AtomicFile {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.inner()?.seek(pos)
    }
    fn stream_position(&mut self) -> std::io::Result<u64> {
        self.inner()?.stream_position()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        // An empty `tmp` means committed. Otherwise close the file and remove the temporary
        // (best effort).
        drop(self.file.take());
        if !self.tmp.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Writes `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes).map_err(|source| IoError::Io {
        path: f.temp_path().to_path_buf(),
        source,
    })?;
    f.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmpdir(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("reckon-io-atomic-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn commit_renames_and_drop_removes() {
        let d = tmpdir("a");
        let target = d.join("out.txt");
        let mut f = AtomicFile::create(&target).unwrap();
        f.write_all(b"hello").unwrap();
        let tmp = f.temp_path().to_path_buf();
        assert!(tmp.exists());
        assert!(!target.exists());
        f.commit().unwrap();
        assert!(!tmp.exists());
        assert_eq!(std::fs::read(&target).unwrap(), b"hello");

        // dropped without commit: temp gone, old target untouched
        let mut g = AtomicFile::create(&target).unwrap();
        g.write_all(b"partial").unwrap();
        let tmp2 = g.temp_path().to_path_buf();
        drop(g);
        assert!(!tmp2.exists());
        assert_eq!(std::fs::read(&target).unwrap(), b"hello");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn missing_folder_is_an_error_naming_it() {
        let e = AtomicFile::create(Path::new("/nonexistent-reckon-dir/x.mcap"))
            .err()
            .unwrap();
        assert!(e.to_string().contains("nonexistent-reckon-dir"), "{e}");
    }
}
