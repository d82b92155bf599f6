//! Standard output without panics: every command prints through [`print()`].
//!
//! `println!` panics when stdout fails. Here a write error is an ordinary error (exit 1 with a
//! message naming standard output, e.g. `> /dev/full`), except a closed pipe (`reckon info x |
//! head`), which is the reader's choice: [`Closed`], which `main` turns into exit 0.
//!
//! A command that also writes files prints its standard output through
//! [`crate::outputs::Outputs::finish`], which commits the files only once the text was written
//! and flushed: a failing standard output leaves every output as it was.

use std::io::Write;

/// Standard output was closed by the reader (broken pipe).
#[derive(Debug)]
pub struct Closed;

impl std::fmt::Display for Closed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("standard output closed")
    }
}

impl std::error::Error for Closed {}

/// Maps a stdout write error: a broken pipe to [`Closed`], anything else to an error naming
/// standard output.
pub fn error(e: std::io::Error) -> anyhow::Error {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        anyhow::Error::new(Closed)
    } else {
        anyhow::anyhow!("writing to standard output: {e}")
    }
}

/// Writes `text` to stdout and flushes it.
pub fn print(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes()).map_err(error)?;
    out.flush().map_err(error)
}

/// Writes `text` and a newline to stdout and flushes it.
pub fn println(text: &str) -> anyhow::Result<()> {
    print(&format!("{text}\n"))
}
