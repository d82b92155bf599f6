//! A command's outputs, in one place: checked before any work, committed together at the end.
//!
//! Every command that writes files builds one [`Outputs`]: it names its inputs
//! ([`Outputs::input`]) and claims each output path ([`Outputs::claim`]) before it starts, so
//! a conflict is an error before anything is computed. An output is refused when it
//!
//! - is an input (same canonical path, or same device and inode: a hard link), or lies inside
//!   an input folder (a CSV recording, a ROS 2 bag folder);
//! - is claimed twice by one command (`--csv x --report x`);
//! - breaks the file rule of [`reckon_io::atomic`] (a directory, a block device or socket, a
//!   folder that does not exist), or lies in a folder that takes no new file (a read-only
//!   mount, `/proc`: a temporary is created and removed while claiming).
//!
//! The files are written to temporaries (devices and FIFOs are written through) and handed
//! back with [`Outputs::keep`]; [`Outputs::finish`] prints what the command prints on standard
//! output, checks that it was written, and only then renames them all at once
//! ([`Outputs::commit`] for a command that prints nothing), after the command's last step that
//! can fail. A command that returns an error before that (standard output failing included:
//! `--json -o x > /dev/full`) drops its `Outputs`, and with it every temporary: it fails with
//! no output, and a file that was there stays as it was.

use anyhow::{Context, Result, bail};
use reckon_io::AtomicFile;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

/// An input as compared against outputs.
struct Input {
    given: PathBuf,
    canonical: PathBuf,
    inode: (u64, u64),
    is_dir: bool,
}

/// The inputs and outputs of one command (see the module docs).
#[derive(Default)]
pub struct Outputs {
    inputs: Vec<Input>,
    claimed: Vec<(String, PathBuf)>,
    pending: Vec<AtomicFile>,
}

/// `path` with its folder resolved (symbolic links, `..`), for a path that may not exist yet
/// (a dangling link: the file it names).
fn canonical_target(path: &Path) -> Option<PathBuf> {
    if let Ok(c) = std::fs::canonicalize(path) {
        return Some(c);
    }
    let path = &reckon_io::atomic::resolve_link(path).ok()?;
    let name = path.file_name()?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    Some(std::fs::canonicalize(dir).ok()?.join(name))
}

impl Outputs {
    /// Nothing read, nothing claimed yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Names an input file or folder (one that does not exist is ignored: it is not a file
    /// an output could destroy, e.g. a built-in scenario name).
    pub fn input(&mut self, path: &Path) -> &mut Self {
        if let (Ok(meta), Ok(canonical)) = (std::fs::metadata(path), std::fs::canonicalize(path)) {
            self.inputs.push(Input {
                given: path.to_path_buf(),
                canonical,
                inode: (meta.dev(), meta.ino()),
                is_dir: meta.is_dir(),
            });
        }
        self
    }

    /// Checks an output path (`flag` names the option in messages) against the rules in the
    /// module docs, before any work is done.
    pub fn claim(&mut self, flag: &str, path: &Path) -> Result<()> {
        let kind = reckon_io::atomic::target_kind(path)
            .with_context(|| format!("{flag} {}", path.display()))?;
        let canonical = canonical_target(path)
            .with_context(|| format!("{flag} {}: cannot resolve the path", path.display()))?;
        let inode = std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()));
        for i in &self.inputs {
            if canonical == i.canonical || inode == Some(i.inode) {
                bail!(
                    "{flag} {}: the output is the input {}; refusing to overwrite an input \
                     (write to another file)",
                    path.display(),
                    i.given.display()
                );
            }
            if i.is_dir && canonical.starts_with(&i.canonical) {
                bail!(
                    "{flag} {}: the output lies inside the input folder {}; refusing to write \
                     into an input (write outside it)",
                    path.display(),
                    i.given.display()
                );
            }
        }
        if let Some((other, _)) = self.claimed.iter().find(|(_, c)| *c == canonical) {
            bail!(
                "{flag} {}: the same file is already the output of {other}",
                path.display()
            );
        }
        if kind != reckon_io::atomic::TargetKind::WriteThrough {
            // the folder must take the file now, not once the work is done (a read-only
            // mount, /sys, /proc): the temporary is made and removed again
            drop(AtomicFile::create(path).with_context(|| {
                format!("{flag} {}: cannot write a file there", path.display())
            })?);
        }
        self.claimed.push((flag.to_string(), canonical));
        Ok(())
    }

    /// Opens a claimed output for writing (a temporary until [`Outputs::commit`]).
    pub fn create(&self, path: &Path) -> Result<AtomicFile> {
        self.ensure_claimed(path)?;
        Ok(AtomicFile::create(path)?)
    }

    /// Writes a whole claimed output (committed with the others).
    pub fn write(&mut self, path: &Path, bytes: &[u8]) -> Result<()> {
        use std::io::Write;
        let mut f = self.create(path)?;
        f.write_all(bytes)
            .with_context(|| format!("writing {}", path.display()))?;
        self.pending.push(f);
        Ok(())
    }

    /// Hands back a finished output to be committed with the others.
    pub fn keep(&mut self, file: AtomicFile) {
        self.pending.push(file);
    }

    /// Renames every kept output into place. Call after the command's last fallible step; a
    /// command that prints on standard output calls [`Outputs::finish`] instead.
    pub fn commit(self) -> Result<()> {
        reckon_io::atomic::commit_all(self.pending)?;
        Ok(())
    }

    /// Ends a command: writes `stdout` (the command's whole standard output; may be empty) to
    /// standard output, flushed and checked ([`crate::stdout::print`]), then commits every
    /// kept output. When standard output fails (a full disk, `> /dev/full`) nothing is
    /// committed: the error is returned and the temporaries are removed. A reader that closed
    /// the pipe (`| head`) chose to read no further: the outputs are committed and the
    /// [`crate::stdout::Closed`] is returned, which ends the command as a success.
    pub fn finish(self, stdout: &str) -> Result<()> {
        self.finish_with(stdout, crate::stdout::print)
    }

    /// [`Outputs::finish`] printing with `print`.
    fn finish_with(self, stdout: &str, print: impl FnOnce(&str) -> Result<()>) -> Result<()> {
        match print(stdout) {
            Ok(()) => self.commit(),
            Err(e) if e.is::<crate::stdout::Closed>() => {
                self.commit()?;
                Err(e)
            }
            Err(e) => Err(e),
        }
    }

    fn ensure_claimed(&self, path: &Path) -> Result<()> {
        let c = canonical_target(path);
        if c.is_some_and(|c| self.claimed.iter().any(|(_, p)| *p == c)) {
            Ok(())
        } else {
            Err(crate::cmd::Internal(format!(
                "output {} was not claimed before it was written",
                path.display()
            ))
            .into())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("reckon-outputs-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn an_input_a_file_inside_an_input_folder_and_a_hard_link_are_refused() {
        let d = dir("refuse");
        let input = d.join("in.mcap");
        std::fs::write(&input, b"x").unwrap();
        let folder = d.join("csv");
        std::fs::create_dir(&folder).unwrap();
        let link = d.join("hard.mcap");
        std::fs::hard_link(&input, &link).unwrap();
        let mut o = Outputs::new();
        o.input(&input).input(&folder);
        let e = o.claim("-o", &input).unwrap_err().to_string();
        assert!(e.contains("is the input"), "{e}");
        // the same file by another spelling
        let e = o
            .claim("-o", &d.join("csv/../in.mcap"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("is the input"), "{e}");
        let e = o.claim("-o", &link).unwrap_err().to_string();
        assert!(e.contains("is the input"), "{e}");
        let e = o.claim("-o", &folder.join("imu.csv")).unwrap_err();
        assert!(e.to_string().contains("inside the input folder"), "{e}");
        o.claim("--csv", &d.join("a.csv")).unwrap();
        let e = o.claim("--report", &d.join("a.csv")).unwrap_err();
        assert!(e.to_string().contains("--csv"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn nothing_appears_before_commit_and_all_appear_after() {
        let d = dir("commit");
        let (a, b) = (d.join("a.txt"), d.join("b.txt"));
        let mut o = Outputs::new();
        o.claim("--a", &a).unwrap();
        o.claim("--b", &b).unwrap();
        o.write(&a, b"1").unwrap();
        o.write(&b, b"2").unwrap();
        assert!(!a.exists() && !b.exists());
        o.commit().unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"1");
        assert_eq!(std::fs::read(&b).unwrap(), b"2");
        // dropped: nothing new, nothing hidden left
        let c = d.join("c.txt");
        let mut o = Outputs::new();
        o.claim("--c", &c).unwrap();
        o.write(&c, b"3").unwrap();
        drop(o);
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 2);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn issue34_outputs_are_committed_only_once_standard_output_was_written() {
        let d = dir("finish");
        let a = d.join("keep.tum");
        std::fs::write(&a, b"old").unwrap();
        let staged = |text: &[u8]| {
            let mut o = Outputs::new();
            o.claim("-o", &a).unwrap();
            o.write(&a, text).unwrap();
            o
        };
        // standard output fails (a full disk): the error, the old file, no temporary
        let full = |_: &str| -> Result<()> {
            Err(crate::stdout::error(std::io::Error::from_raw_os_error(28)))
        };
        let e = staged(b"new").finish_with("{}\n", full).unwrap_err();
        assert!(e.to_string().contains("standard output"), "{e}");
        assert_eq!(std::fs::read(&a).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        // the reader closed the pipe: committed, and the command ends as a success
        let closed = |_: &str| -> Result<()> {
            Err(crate::stdout::error(std::io::ErrorKind::BrokenPipe.into()))
        };
        let e = staged(b"new").finish_with("{}\n", closed).unwrap_err();
        assert!(e.is::<crate::stdout::Closed>());
        assert_eq!(std::fs::read(&a).unwrap(), b"new");
        // printed: committed
        let mut printed = String::new();
        staged(b"newer")
            .finish_with("{}\n", |t| {
                printed.push_str(t);
                Ok(())
            })
            .unwrap();
        assert_eq!(printed, "{}\n");
        assert_eq!(std::fs::read(&a).unwrap(), b"newer");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn issue34_a_folder_that_takes_no_file_is_refused_when_claimed() {
        // /proc/self is a folder nobody, root included, creates files in: refused while
        // claiming, before any work, with the flag and the path
        let mut o = Outputs::new();
        let e = format!(
            "{:#}",
            o.claim("--emit", Path::new("/proc/self/scenario.toml"))
                .expect_err("refused")
        );
        assert!(
            e.contains("--emit /proc/self/scenario.toml: cannot write a file there"),
            "{e}"
        );
        // a writable folder keeps no trace of the check
        let d = dir("probe");
        o.claim("-o", &d.join("out.csv")).expect("claimed");
        assert!(std::fs::read_dir(&d).unwrap().next().is_none());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn issue34_a_dangling_link_is_claimed_as_the_file_it_names() {
        let d = dir("dangling");
        let input = d.join("in.mcap");
        std::fs::write(&input, b"x").unwrap();
        let link = d.join("out.tum");
        std::os::unix::fs::symlink("real.tum", &link).unwrap();
        let mut o = Outputs::new();
        o.input(&input);
        o.claim("-o", &link).unwrap();
        // the same file by its own name is the same output
        let e = o.claim("--csv", &d.join("real.tum")).unwrap_err();
        assert!(e.to_string().contains("already the output of -o"), "{e}");
        o.write(&link, b"poses").unwrap();
        o.commit().unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read(d.join("real.tum")).unwrap(), b"poses");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
