//! Errors of reckon-io. Every variant names the file; decode errors also name the topic and
//! the message index or byte offset, so a user can find the bad data.
//! (Shared by all readers and writers: add variants, do not change existing ones.)

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The container is malformed (bad magic, truncated, corrupt chunk…).
    #[error("{path}: {what}")]
    Format { path: PathBuf, what: String },
    /// One message could not be decoded.
    #[error("{path}: topic {topic}, message {index}: {what}")]
    Decode {
        path: PathBuf,
        topic: String,
        index: u64,
        what: String,
    },
}
