//! Output files: the one rule every file reckon writes follows.
//!
//! - **Regular files** (or a name that does not exist yet) are written atomically: the data goes
//!   to a hidden `.NAME.tmp-PID-N` file in the target's folder (same filesystem, so the rename
//!   is atomic on POSIX) and is renamed over the target by [`AtomicFile::commit`] or
//!   [`commit_all`]. Dropping an uncommitted [`AtomicFile`] removes the temporary, so a failed
//!   run leaves the old target (or nothing) in place, never a partial file under the final name.
//!   A symbolic link is followed: the file it points to is replaced, the link stays; a
//!   dangling link is followed too (its target is created in the target's folder, which must
//!   exist), so writing through a link never depends on whether its file exists yet.
//! - **Character devices and FIFOs** (`/dev/null`, a named pipe) are written through: opened
//!   for writing, never replaced or removed. Such an output is not atomic (bytes already
//!   written to a pipe cannot be taken back).
//! - **Anything else** (a directory, a block device, a socket) is refused.
//! - **The folder** of an output must exist; it is never created here.
//!
//! Every temporary file is listed in a process-wide registry while it exists, so that a signal
//! handler can call [`abandon_outputs`]: it removes them all and makes every later create or
//! commit fail, so an interrupted command ends with no temporary and no new output.
//!
//! A process killed outright (SIGKILL, a power cut) cannot remove its temporary. The next
//! [`AtomicFile::create`] of the same target removes every `.NAME.tmp-PID-N` of that target
//! whose process `PID` no longer runs (Linux, where `/proc` tells), so such leftovers do not
//! pile up beside an output that is written again.

use crate::IoError;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// Temporaries that exist now, and whether the process gave up its outputs (a signal).
struct Registry {
    temps: Vec<PathBuf>,
    abandoned: bool,
}

static REGISTRY: Mutex<Registry> = Mutex::new(Registry {
    temps: Vec::new(),
    abandoned: false,
});

fn registry() -> MutexGuard<'static, Registry> {
    REGISTRY.lock().unwrap_or_else(|e| e.into_inner())
}

fn abandoned_err(path: &Path) -> IoError {
    IoError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::new(
            std::io::ErrorKind::Interrupted,
            "interrupted: outputs abandoned",
        ),
    }
}

/// Lists a temporary file made outside this module (e.g. a decompressed copy of an input) so
/// that [`abandon_outputs`] removes it too. Fails once outputs were abandoned.
pub fn register_temp(path: &Path) -> Result<(), IoError> {
    let mut r = registry();
    if r.abandoned {
        return Err(abandoned_err(path));
    }
    r.temps.push(path.to_path_buf());
    Ok(())
}

/// Removes `path` from the registry (after the caller removed or renamed it).
pub fn unregister_temp(path: &Path) {
    registry().temps.retain(|p| p != path);
}

/// Removes every registered temporary file and refuses every later create and commit.
/// Returns how many files were removed. Meant for a SIGINT/SIGTERM handler, which then exits.
pub fn abandon_outputs() -> usize {
    let mut r = registry();
    r.abandoned = true;
    let mut n = 0;
    for p in r.temps.drain(..) {
        if std::fs::remove_file(&p).is_ok() {
            n += 1;
        }
    }
    n
}

/// What an output path names now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TargetKind {
    /// Nothing yet: a new file is created.
    Missing,
    /// A regular file: replaced atomically.
    Regular,
    /// A character device or FIFO: written through, never replaced.
    WriteThrough,
}

fn refuse(path: &Path, kind: std::io::ErrorKind, why: &str) -> IoError {
    IoError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::new(kind, why.to_string()),
    }
}

/// Classifies an output path by the rule in the module docs (following symbolic links);
/// refused kinds are an error naming the path. Also checks that the folder exists.
pub fn target_kind(target: &Path) -> Result<TargetKind, IoError> {
    use std::os::unix::fs::FileTypeExt;
    if target.file_name().is_none() {
        return Err(refuse(
            target,
            std::io::ErrorKind::InvalidInput,
            "output path has no file name",
        ));
    }
    match std::fs::metadata(target) {
        Ok(m) => {
            let t = m.file_type();
            if t.is_file() {
                Ok(TargetKind::Regular)
            } else if t.is_char_device() || t.is_fifo() {
                Ok(TargetKind::WriteThrough)
            } else if t.is_dir() {
                Err(refuse(
                    target,
                    std::io::ErrorKind::IsADirectory,
                    "output path is a directory",
                ))
            } else {
                Err(refuse(
                    target,
                    std::io::ErrorKind::InvalidInput,
                    "output path is a block device or socket: refused (only regular files, \
                     character devices and FIFOs are written)",
                ))
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            // a dangling link names the file to create: its folder must exist
            let dir = folder_of(&resolve_link(target)?);
            match std::fs::metadata(&dir) {
                Ok(m) if m.is_dir() => Ok(TargetKind::Missing),
                Ok(_) => Err(refuse(
                    &dir,
                    std::io::ErrorKind::NotADirectory,
                    "the output's folder is not a folder",
                )),
                Err(_) => Err(refuse(
                    &dir,
                    std::io::ErrorKind::NotFound,
                    "the output's folder does not exist (reckon does not create folders for \
                     output files: create it first)",
                )),
            }
        }
        Err(source) => Err(IoError::Io {
            path: target.to_path_buf(),
            source,
        }),
    }
}

/// Most symbolic links followed from one output path (Linux's own limit, `ELOOP`).
const MAX_LINKS: usize = 40;

/// Where data written to `target` ends up: every symbolic link on the last component followed,
/// a dangling one included (the file it names is then created); `target` itself when it is
/// not a link.
pub fn resolve_link(target: &Path) -> Result<PathBuf, IoError> {
    let mut p = target.to_path_buf();
    for _ in 0..MAX_LINKS {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let to = std::fs::read_link(&p).map_err(|source| IoError::Io {
                    path: p.clone(),
                    source,
                })?;
                p = if to.is_absolute() {
                    to
                } else {
                    folder_of(&p).join(to)
                };
            }
            _ => return Ok(p),
        }
    }
    Err(refuse(
        target,
        std::io::ErrorKind::InvalidInput,
        "too many levels of symbolic links",
    ))
}

fn folder_of(target: &Path) -> PathBuf {
    match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// The process id in a temporary's name `.NAME.tmp-PID-N` of the output `name`.
fn temp_pid(file_name: &str, name: &str) -> Option<u32> {
    let rest = file_name.strip_prefix('.')?.strip_prefix(name)?;
    let (pid, n) = rest.strip_prefix(".tmp-")?.split_once('-')?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    (digits(pid) && digits(n)).then(|| pid.parse().ok())?
}

/// Removes the temporaries of `dest` (file name `name`) left by processes that no longer run
/// (see the module docs); best effort, and nothing where `/proc` does not tell.
fn remove_stale_temps(dest: &Path, name: &str) {
    let proc = Path::new("/proc");
    if !proc.join("self").exists() {
        return;
    }
    let me = std::process::id();
    let Ok(entries) = std::fs::read_dir(folder_of(dest)) else {
        return;
    };
    for e in entries.flatten() {
        let file_name = e.file_name();
        let Some(pid) = temp_pid(&file_name.to_string_lossy(), name) else {
            continue;
        };
        let is_file = e.file_type().is_ok_and(|t| t.is_file());
        if pid != me && is_file && !proc.join(pid.to_string()).exists() {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// A buffered output file that appears under its final name only when committed (or, for a
/// device or FIFO, is written through).
pub struct AtomicFile {
    file: Option<BufWriter<File>>,
    /// The temporary; empty when writing through or once committed.
    tmp: PathBuf,
    /// Where the data ends up (a symbolic link resolved to its target).
    dest: PathBuf,
    /// The path as given (for messages).
    target: PathBuf,
    /// Bytes written, for `stream_position` on a target that cannot seek (a FIFO).
    written: u64,
    seekable: bool,
}

impl AtomicFile {
    /// Opens an output by the rule in the module docs.
    pub fn create(target: &Path) -> Result<Self, IoError> {
        let kind = target_kind(target)?;
        let io_err = |path: &Path, source| IoError::Io {
            path: path.to_path_buf(),
            source,
        };
        if kind == TargetKind::WriteThrough {
            if registry().abandoned {
                return Err(abandoned_err(target));
            }
            let file = std::fs::OpenOptions::new()
                .write(true)
                .open(target)
                .map_err(|e| io_err(target, e))?;
            // a device or pipe is a stream: positions are counted, never sought (/dev/null
            // "seeks" but always reports 0)
            return Ok(Self {
                file: Some(BufWriter::with_capacity(1 << 16, file)),
                tmp: PathBuf::new(),
                dest: target.to_path_buf(),
                target: target.to_path_buf(),
                written: 0,
                seekable: false,
            });
        }
        let dest = if kind == TargetKind::Regular {
            std::fs::canonicalize(target).map_err(|e| io_err(target, e))?
        } else {
            resolve_link(target)?
        };
        let name = dest
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        remove_stale_temps(&dest, &name);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp = folder_of(&dest).join(format!(".{name}.tmp-{}-{n}", std::process::id()));
        // registered before it exists, under the lock, so a signal never misses it
        let file = {
            let mut r = registry();
            if r.abandoned {
                return Err(abandoned_err(target));
            }
            r.temps.push(tmp.clone());
            match File::create(&tmp) {
                Ok(f) => f,
                Err(e) => {
                    r.temps.retain(|p| p != &tmp);
                    return Err(io_err(&tmp, e));
                }
            }
        };
        Ok(Self {
            file: Some(BufWriter::with_capacity(1 << 20, file)),
            tmp,
            dest,
            target: target.to_path_buf(),
            written: 0,
            seekable: true,
        })
    }

    /// The final path, as given.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// The temporary path the data is written to until commit (empty when writing through).
    pub fn temp_path(&self) -> &Path {
        &self.tmp
    }

    /// Whether the output is a device or FIFO written through (not atomic).
    pub fn is_write_through(&self) -> bool {
        self.tmp.as_os_str().is_empty() && self.file.is_some()
    }

    /// Whether the output supports seeking (false for a device or FIFO written through).
    pub fn is_seekable(&self) -> bool {
        self.seekable
    }

    /// Flushes and closes the file, keeping the temporary (for [`commit_all`]).
    fn close(&mut self) -> Result<(), IoError> {
        let Some(buf) = self.file.take() else {
            return Ok(());
        };
        let path = if self.tmp.as_os_str().is_empty() {
            &self.target
        } else {
            &self.tmp
        };
        let file = buf.into_inner().map_err(|e| IoError::Io {
            path: path.clone(),
            source: e.into_error(),
        })?;
        drop(file);
        Ok(())
    }

    /// Flushes, closes and renames the temporary file over the target.
    pub fn commit(self) -> Result<(), IoError> {
        commit_all(vec![self])
    }
}

/// Commits several outputs together: all are flushed and closed first (any failure: none is
/// renamed, every temporary is removed), then renamed while holding the registry, so a signal
/// handler sees either none or all of them committed.
pub fn commit_all(mut files: Vec<AtomicFile>) -> Result<(), IoError> {
    for f in &mut files {
        f.close()?;
    }
    let mut r = registry();
    if r.abandoned {
        return Err(abandoned_err(
            files.first().map_or(Path::new("."), |f| f.target()),
        ));
    }
    for f in &mut files {
        if f.tmp.as_os_str().is_empty() {
            continue;
        }
        std::fs::rename(&f.tmp, &f.dest).map_err(|source| IoError::Io {
            path: f.target.clone(),
            source,
        })?;
        let tmp = std::mem::take(&mut f.tmp);
        r.temps.retain(|p| p != &tmp);
    }
    Ok(())
}

impl AtomicFile {
    fn inner(&mut self) -> std::io::Result<&mut BufWriter<File>> {
        self.file
            .as_mut()
            .ok_or_else(|| std::io::Error::other("output file already committed"))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner()?.write(buf)?;
        self.written += n as u64;
        Ok(n)
    }
    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        self.inner()?.write_all(buf)?;
        self.written += buf.len() as u64;
        Ok(())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner()?.flush()
    }
}

impl Seek for AtomicFile {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        if !self.seekable {
            return match pos {
                SeekFrom::Current(0) => Ok(self.written),
                _ => Err(std::io::Error::new(
                    std::io::ErrorKind::Unsupported,
                    "output cannot seek (a pipe)",
                )),
            };
        }
        self.inner()?.seek(pos)
    }
    fn stream_position(&mut self) -> std::io::Result<u64> {
        if !self.seekable {
            return Ok(self.written);
        }
        self.inner()?.stream_position()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        // An empty `tmp` means committed or written through. Otherwise close the file and
        // remove the temporary (best effort).
        drop(self.file.take());
        if !self.tmp.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.tmp);
            unregister_temp(&self.tmp);
        }
    }
}

/// Writes `bytes` to `path` by the output rule (atomically for regular files).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes).map_err(|source| IoError::Io {
        path: path.to_path_buf(),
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
        assert!(!Path::new("/nonexistent-reckon-dir").exists());
    }

    #[test]
    fn a_character_device_is_written_through_and_survives() {
        use std::os::unix::fs::FileTypeExt;
        let mut f = AtomicFile::create(Path::new("/dev/null")).unwrap();
        assert!(f.is_write_through());
        f.write_all(b"discarded").unwrap();
        f.commit().unwrap();
        let t = std::fs::metadata("/dev/null").unwrap().file_type();
        assert!(t.is_char_device());
    }

    #[test]
    fn a_symlink_is_followed_and_kept() {
        let d = tmpdir("link");
        let real = d.join("real.txt");
        std::fs::write(&real, b"old").unwrap();
        let link = d.join("link.txt");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        write_atomic(&link, b"new").unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read(&real).unwrap(), b"new");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_directory_is_refused() {
        let d = tmpdir("dir");
        let e = AtomicFile::create(&d).err().unwrap();
        assert!(e.to_string().contains("directory"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn issue34_a_dangling_symlink_is_written_through_to_its_target() {
        let d = tmpdir("dangling");
        std::fs::create_dir(d.join("sub")).unwrap();
        // relative, two hops, the last one dangling
        let link = d.join("out.tum");
        std::os::unix::fs::symlink("mid.tum", &link).unwrap();
        std::os::unix::fs::symlink("sub/real.tum", d.join("mid.tum")).unwrap();
        assert_eq!(target_kind(&link).unwrap(), TargetKind::Missing);
        write_atomic(&link, b"new").unwrap();
        let t = std::fs::symlink_metadata(&link).unwrap().file_type();
        assert!(t.is_symlink(), "the link was replaced");
        assert_eq!(std::fs::read(d.join("sub/real.tum")).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(d.join("sub")).unwrap().count(), 1);
        // a dangling link into a folder that does not exist: refused, naming that folder
        let bad = d.join("bad.tum");
        std::os::unix::fs::symlink("nowhere/x.tum", &bad).unwrap();
        let e = AtomicFile::create(&bad).err().unwrap().to_string();
        assert!(e.contains("nowhere") && e.contains("does not exist"), "{e}");
        // a loop is an error, not a hang
        std::os::unix::fs::symlink("loop2", d.join("loop1")).unwrap();
        std::os::unix::fs::symlink("loop1", d.join("loop2")).unwrap();
        assert!(AtomicFile::create(&d.join("loop1")).is_err());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn issue34_temporaries_of_dead_processes_are_removed_by_the_next_write() {
        let d = tmpdir("stale");
        let target = d.join("rec.mcap");
        // pid 0 never names a user process and is no entry of /proc: a dead writer's leftover
        let dead = d.join(".rec.mcap.tmp-0-3");
        std::fs::write(&dead, b"97 bytes of a killed recording").unwrap();
        // ours (alive), another output's, and a name that only looks alike: kept
        let mine = d.join(format!(".rec.mcap.tmp-{}-999", std::process::id()));
        std::fs::write(&mine, b"x").unwrap();
        let other = d.join(".other.mcap.tmp-0-1");
        std::fs::write(&other, b"x").unwrap();
        let alike = d.join(".rec.mcap.tmp-0-x");
        std::fs::write(&alike, b"x").unwrap();
        write_atomic(&target, b"data").unwrap();
        assert!(!dead.exists());
        assert!(mine.exists() && other.exists() && alike.exists());
        assert_eq!(std::fs::read(&target).unwrap(), b"data");
        assert_eq!(temp_pid(".rec.mcap.tmp-12-0", "rec.mcap"), Some(12));
        assert_eq!(temp_pid(".rec.mcap.tmp-12-", "rec.mcap"), None);
        assert_eq!(temp_pid("rec.mcap.tmp-12-0", "rec.mcap"), None);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
