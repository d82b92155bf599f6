//! Row stores in temporary files: what `fuse --json` spills its estimates, truth and per-pair
//! errors to, so the metrics of a recording of any length take constant memory
//! (`reckon_eval::StreamedEvaluation`).
//!
//! Each store is a file in the system's temporary directory (`TMPDIR`), unlinked as soon as it
//! is open on Unix (nothing is left behind, even when the process is killed; elsewhere it is
//! removed on drop). Rows go out as little-endian `f64`s through a 64 KiB buffer and come back
//! as the same bits. The disk it takes: 192 bytes per estimate with covariance, 64 per truth
//! pose, 16 per associated pair. Where no file can be made, [`TempFilesOrMemory`] keeps the
//! rows in memory and warns once.

use reckon_eval::EvalError;
use reckon_eval::rows::{MemoryRows, RowCursor, RowStores, Rows, check_push};
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

const BUFFER: usize = 64 * 1024;

/// Makes [`FileRows`] in a directory (default: the system's temporary directory).
pub struct TempFiles {
    dir: PathBuf,
    made: usize,
}

impl TempFiles {
    pub fn new() -> Self {
        TempFiles {
            dir: std::env::temp_dir(),
            made: 0,
        }
    }
}

impl RowStores for TempFiles {
    fn create(&mut self, width: usize) -> Result<Box<dyn Rows>, EvalError> {
        self.made += 1;
        let path = self.dir.join(format!(
            ".reckon-rows-{}-{}-{}",
            std::process::id(),
            self.made,
            // two processes with one pid (containers sharing a TMPDIR) do not collide either
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.subsec_nanos())
                .unwrap_or(0)
        ));
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(|e| {
                EvalError::Store(format!(
                    "cannot create {}: {e} (set TMPDIR to a writable directory)",
                    path.display()
                ))
            })?;
        let keep = if cfg!(unix) && std::fs::remove_file(&path).is_ok() {
            None
        } else {
            Some(path.clone())
        };
        Ok(Box::new(FileRows {
            writer: BufWriter::with_capacity(BUFFER, file),
            path,
            remove_on_drop: keep,
            width,
            len: 0,
            reading: false,
        }))
    }
}

/// [`TempFiles`], or rows in memory when no temporary file can be made (a read-only or full
/// `TMPDIR`): the metrics are the same, only their memory grows with the length again, which
/// one warning on stderr says.
pub struct TempFilesOrMemory {
    files: TempFiles,
    warned: bool,
}

impl TempFilesOrMemory {
    pub fn new() -> Self {
        TempFilesOrMemory {
            files: TempFiles::new(),
            warned: false,
        }
    }
}

impl RowStores for TempFilesOrMemory {
    fn create(&mut self, width: usize) -> Result<Box<dyn Rows>, EvalError> {
        match self.files.create(width) {
            Ok(rows) => Ok(rows),
            Err(e) => {
                if !self.warned {
                    self.warned = true;
                    eprintln!(
                        "reckon: warning: {e}; the metrics keep their inputs in memory instead"
                    );
                }
                Ok(Box::new(MemoryRows::new(width)))
            }
        }
    }
}

/// Fixed-width `f64` rows in a temporary file.
pub struct FileRows {
    writer: BufWriter<File>,
    path: PathBuf,
    remove_on_drop: Option<PathBuf>,
    width: usize,
    len: usize,
    reading: bool,
}

fn store_error(what: &str, path: &Path, e: std::io::Error) -> EvalError {
    EvalError::Store(format!("cannot {what} {} (TMPDIR): {e}", path.display()))
}

impl Drop for FileRows {
    fn drop(&mut self) {
        if let Some(p) = &self.remove_on_drop {
            let _ = std::fs::remove_file(p);
        }
    }
}

impl Rows for FileRows {
    fn width(&self) -> usize {
        self.width
    }

    fn len(&self) -> usize {
        self.len
    }

    fn push(&mut self, row: &[f64]) -> Result<(), EvalError> {
        check_push(self.width, self.reading, row)?;
        for v in row {
            self.writer
                .write_all(&v.to_le_bytes())
                .map_err(|e| store_error("write to", &self.path, e))?;
        }
        self.len += 1;
        Ok(())
    }

    fn cursor(&mut self) -> Result<Box<dyn RowCursor + '_>, EvalError> {
        self.reading = true;
        self.writer
            .flush()
            .map_err(|e| store_error("write to", &self.path, e))?;
        self.writer
            .get_mut()
            .seek(SeekFrom::Start(0))
            .map_err(|e| store_error("read back", &self.path, e))?;
        let rows = self.len;
        let path = self.path.clone();
        Ok(Box::new(FileCursor {
            reader: BufReader::with_capacity(BUFFER, self.writer.get_ref()),
            bytes: vec![0; 8 * self.width],
            left: rows,
            path,
        }))
    }
}

struct FileCursor<'a> {
    reader: BufReader<&'a File>,
    bytes: Vec<u8>,
    left: usize,
    path: PathBuf,
}

impl RowCursor for FileCursor<'_> {
    fn next_row(&mut self, row: &mut [f64]) -> Result<bool, EvalError> {
        if self.left == 0 {
            return Ok(false);
        }
        self.reader
            .read_exact(&mut self.bytes)
            .map_err(|e| store_error("read back", &self.path, e))?;
        for (v, b) in row.iter_mut().zip(self.bytes.chunks_exact(8)) {
            *v = f64::from_le_bytes(b.try_into().expect("8 bytes"));
        }
        self.left -= 1;
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_come_back_as_the_same_bits_twice_and_leave_no_file() {
        let mut stores = TempFiles::new();
        let mut r = stores.create(3).unwrap();
        let rows: Vec<[f64; 3]> = (0..30_000)
            .map(|i| {
                [
                    i as f64 * 0.1,
                    -0.0,
                    f64::from_bits(0x0123_4567_89ab_cdef ^ i),
                ]
            })
            .collect();
        for row in &rows {
            r.push(row).unwrap();
        }
        assert!(r.push(&[1.0]).is_err());
        for _ in 0..2 {
            let mut got = [0.0; 3];
            let mut c = r.cursor().unwrap();
            for want in &rows {
                assert!(c.next_row(&mut got).unwrap());
                assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits));
            }
            assert!(!c.next_row(&mut got).unwrap());
        }
        assert!(r.push(&[1.0, 2.0, 3.0]).is_err(), "pushing after reading");
        let prefix = format!(".reckon-rows-{}-", std::process::id());
        let left = std::fs::read_dir(std::env::temp_dir())
            .unwrap()
            .filter_map(|e| e.ok())
            .any(|e| e.file_name().to_string_lossy().starts_with(&prefix));
        assert!(!left, "the store's file is unlinked while open");
    }

    #[test]
    fn an_unwritable_directory_is_named() {
        let mut stores = TempFiles {
            dir: PathBuf::from("/nonexistent-reckon-dir"),
            made: 0,
        };
        let e = stores.create(2).err().expect("refused").to_string();
        assert!(
            e.contains("/nonexistent-reckon-dir") && e.contains("TMPDIR"),
            "{e}"
        );
    }
}
