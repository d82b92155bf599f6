//! ROS 2 bags: `.db3` files (rosbag2's sqlite3 storage) and bag folders (`metadata.yaml` plus
//! one or more `.db3` or `.mcap` files).
//!
//! `.db3` layout read here (rosbag2 schema, all versions since Foxy): table `topics(id, name,
//! type, serialization_format, …)` and table `messages(id, topic_id, timestamp, data)`, with
//! `timestamp` the receive time in nanoseconds (reckon's log time) and `data` the CDR payload.
//! Messages are streamed by a reader thread in `ORDER BY timestamp, id` order through a bounded
//! channel, so memory does not depend on the bag's length. Topics whose type reckon does not know,
//! or whose serialization format is not `cdr`, are skipped and counted.
//!
//! Bag folders: `metadata.yaml` (`rosbag2_bagfile_information`) gives the storage
//! (`sqlite3` or `mcap`), the files in order (`relative_file_paths`) and the per-topic counts;
//! the files are read one after the other. Compressed bags (`compression_format: zstd`) are
//! supported in `MESSAGE` mode (each payload zstd-compressed) and `FILE` mode (each file
//! compressed as a whole, decompressed to a temporary file first).

use crate::IoError;
use crate::cdr::{self, MsgKind};
use crate::recording::{SkipCounts, TopicInfo};
use reckon_core::msg::Record;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};

/// The 16 bytes every SQLite database file starts with.
pub const SQLITE_MAGIC: &[u8; 16] = b"SQLite format 3\0";

struct DbTopic {
    name: String,
    type_name: String,
    kind: Result<MsgKind, String>,
    seen: u64,
}

type RawRow = (i64, i64, Vec<u8>);

/// Streaming reader of one `.db3` file.
pub struct Db3Reader {
    path: PathBuf,
    topics: HashMap<i64, DbTopic>,
    listing: Vec<TopicInfo>,
    rx: Option<Receiver<Result<RawRow, IoError>>>,
    skipped: SkipCounts,
    message_zstd: bool,
}

fn sql_err(path: &Path, e: rusqlite::Error) -> IoError {
    IoError::Format {
        path: path.to_path_buf(),
        what: format!("not a readable rosbag2 sqlite3 file: {e}"),
    }
}

impl Db3Reader {
    /// Opens `path`, reads its topics table and starts streaming messages.
    pub fn open(path: &Path) -> Result<Self, IoError> {
        Self::open_with(path, false)
    }

    fn open_with(path: &Path, message_zstd: bool) -> Result<Self, IoError> {
        let meta = std::fs::metadata(path).map_err(|source| IoError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        if meta.len() == 0 {
            return Err(IoError::Format {
                path: path.to_path_buf(),
                what: "empty file (0 bytes), not a rosbag2 .db3".into(),
            });
        }
        let conn = open_db(path)?;
        let mut topics = HashMap::new();
        {
            let mut stmt = conn
                .prepare("SELECT id, name, type, serialization_format FROM topics")
                .map_err(|e| sql_err(path, e))?;
            let rows = stmt
                .query_map([], |r| {
                    Ok((
                        r.get::<_, i64>(0)?,
                        r.get::<_, String>(1)?,
                        r.get::<_, String>(2)?,
                        r.get::<_, String>(3)?,
                    ))
                })
                .map_err(|e| sql_err(path, e))?;
            for row in rows {
                let (id, name, type_name, ser) = row.map_err(|e| sql_err(path, e))?;
                let kind = if ser != "cdr" {
                    Err(format!("serialization format {ser:?} (only cdr is read)"))
                } else {
                    MsgKind::from_type_name(&type_name)
                        .ok_or_else(|| format!("unknown message type {type_name:?}"))
                };
                topics.insert(
                    id,
                    DbTopic {
                        name,
                        type_name,
                        kind,
                        seen: 0,
                    },
                );
            }
        }
        let mut listing: Vec<TopicInfo> = topics
            .values()
            .map(|t| TopicInfo {
                topic: t.name.clone(),
                type_name: t.type_name.clone(),
                message_count: None,
            })
            .collect();
        listing.sort_by(|a, b| a.topic.cmp(&b.topic));
        drop(conn);
        let (tx, rx) = sync_channel(512);
        let p = path.to_path_buf();
        std::thread::Builder::new()
            .name("reckon-db3".into())
            .spawn(move || stream_rows(&p, tx))
            .map_err(|source| IoError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(Self {
            path: path.to_path_buf(),
            topics,
            listing,
            rx: Some(rx),
            skipped: SkipCounts::default(),
            message_zstd,
        })
    }

    /// Topics from the `topics` table (counts unknown without a scan: `None`).
    pub fn topics(&self) -> &[TopicInfo] {
        &self.listing
    }

    /// Messages skipped so far, by topic.
    pub fn skipped(&self) -> &SkipCounts {
        &self.skipped
    }
}

fn open_db(path: &Path) -> Result<rusqlite::Connection, IoError> {
    rusqlite::Connection::open_with_flags(
        path,
        rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY | rusqlite::OpenFlags::SQLITE_OPEN_NO_MUTEX,
    )
    .map_err(|e| sql_err(path, e))
}

fn stream_rows(path: &Path, tx: SyncSender<Result<RawRow, IoError>>) {
    let run = || -> Result<(), IoError> {
        let conn = open_db(path)?;
        let mut stmt = conn
            .prepare("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id")
            .map_err(|e| sql_err(path, e))?;
        let mut rows = stmt.query([]).map_err(|e| sql_err(path, e))?;
        loop {
            match rows.next() {
                Ok(Some(r)) => {
                    let row =
                        (|| -> rusqlite::Result<RawRow> { Ok((r.get(0)?, r.get(1)?, r.get(2)?)) })(
                        )
                        .map_err(|e| sql_err(path, e))?;
                    if tx.send(Ok(row)).is_err() {
                        return Ok(()); // the reader was dropped
                    }
                }
                Ok(None) => return Ok(()),
                Err(e) => return Err(sql_err(path, e)),
            }
        }
    };
    if let Err(e) = run() {
        let _ = tx.send(Err(e));
    }
}

impl Iterator for Db3Reader {
    type Item = Result<Record, IoError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let rx = self.rx.as_ref()?;
            let (topic_id, ts, data) = match rx.recv() {
                Ok(Ok(row)) => row,
                Ok(Err(e)) => {
                    self.rx = None;
                    return Some(Err(e));
                }
                Err(_) => {
                    self.rx = None;
                    return None;
                }
            };
            let Some(t) = self.topics.get_mut(&topic_id) else {
                self.rx = None;
                return Some(Err(IoError::Format {
                    path: self.path.clone(),
                    what: format!(
                        "message at timestamp {ts} has topic_id {topic_id}, which is not in the topics table"
                    ),
                }));
            };
            let index = t.seen;
            t.seen += 1;
            let kind = match &t.kind {
                Ok(k) => *k,
                Err(why) => {
                    self.skipped.add(&t.name, &t.type_name, why);
                    continue;
                }
            };
            let payload = if self.message_zstd {
                match zstd::decode_all(&data[..]) {
                    Ok(d) => d,
                    Err(e) => {
                        return Some(Err(IoError::Decode {
                            path: self.path.clone(),
                            topic: t.name.clone(),
                            index,
                            what: format!("zstd-compressed payload does not decompress: {e}"),
                        }));
                    }
                }
            } else {
                data
            };
            return Some(match cdr::decode(kind, &payload) {
                Ok(msg) => Ok(Record {
                    topic: t.name.clone(),
                    log_time_ns: ts,
                    msg,
                }),
                Err(e) => Err(IoError::Decode {
                    path: self.path.clone(),
                    topic: t.name.clone(),
                    index,
                    what: format!(
                        "{} payload of {} bytes (timestamp {ts}) does not decode: {e}",
                        kind.ros2_type(),
                        payload.len()
                    ),
                }),
            });
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Bag folders

#[derive(Debug, Default, serde::Deserialize)]
struct MetadataFile {
    rosbag2_bagfile_information: BagInfo,
}

#[derive(Debug, Default, serde::Deserialize)]
#[serde(default)]
struct BagInfo {
    storage_identifier: String,
    relative_file_paths: Vec<String>,
    topics_with_message_count: Vec<TopicWithCount>,
    compression_format: String,
    compression_mode: String,
}

#[derive(Debug, Default, serde::Deserialize)]
#[serde(default)]
struct TopicWithCount {
    topic_metadata: TopicMetadata,
    message_count: u64,
}

#[derive(Debug, Default, serde::Deserialize)]
#[serde(default)]
struct TopicMetadata {
    name: String,
    #[serde(rename = "type")]
    type_name: String,
}

/// What a bag folder's `metadata.yaml` says.
#[derive(Debug, Clone)]
pub struct BagFolder {
    pub storage: String,
    pub files: Vec<PathBuf>,
    pub topics: Vec<TopicInfo>,
    /// `""`, `"FILE"` or `"MESSAGE"`.
    pub compression_mode: String,
}

/// Reads `dir/metadata.yaml`; without one, lists the folder's `.db3`/`.mcap` files by name.
pub fn read_folder(dir: &Path) -> Result<BagFolder, IoError> {
    let meta_path = dir.join("metadata.yaml");
    if meta_path.exists() {
        let text = std::fs::read_to_string(&meta_path).map_err(|source| IoError::Io {
            path: meta_path.clone(),
            source,
        })?;
        let m: MetadataFile = serde_saphyr::from_str(&text).map_err(|e| IoError::Format {
            path: meta_path.clone(),
            what: format!("not a rosbag2 metadata.yaml: {e}"),
        })?;
        let info = m.rosbag2_bagfile_information;
        let mode = if info.compression_format.is_empty() {
            String::new()
        } else if info.compression_format != "zstd" {
            return Err(IoError::Format {
                path: meta_path,
                what: format!(
                    "compression_format {:?} is not supported (only zstd)",
                    info.compression_format
                ),
            });
        } else {
            info.compression_mode.to_ascii_uppercase()
        };
        let mut topics: Vec<TopicInfo> = info
            .topics_with_message_count
            .iter()
            .map(|t| TopicInfo {
                topic: t.topic_metadata.name.clone(),
                type_name: t.topic_metadata.type_name.clone(),
                message_count: Some(t.message_count),
            })
            .collect();
        topics.sort_by(|a, b| a.topic.cmp(&b.topic));
        let files = info
            .relative_file_paths
            .iter()
            .map(|f| dir.join(f))
            .collect::<Vec<_>>();
        for f in &files {
            if !f.exists() {
                return Err(IoError::Format {
                    path: meta_path.clone(),
                    what: format!("lists {} which does not exist", f.display()),
                });
            }
        }
        return Ok(BagFolder {
            storage: info.storage_identifier,
            files,
            topics,
            compression_mode: mode,
        });
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|source| IoError::Io {
            path: dir.to_path_buf(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            matches!(
                p.extension().and_then(|e| e.to_str()),
                Some("db3") | Some("mcap")
            )
        })
        .collect();
    files.sort();
    let storage = match files
        .first()
        .and_then(|p| p.extension())
        .and_then(|e| e.to_str())
    {
        Some("db3") => "sqlite3",
        Some("mcap") => "mcap",
        _ => {
            return Err(IoError::Format {
                path: dir.to_path_buf(),
                what: "folder has no metadata.yaml and no .db3 or .mcap files".into(),
            });
        }
    };
    Ok(BagFolder {
        storage: storage.into(),
        files,
        topics: Vec::new(),
        compression_mode: String::new(),
    })
}

/// Opens one storage file of a bag folder. `FILE`-compressed files (`.zstd`) are decompressed to
/// a temporary file first (removed when the returned guard drops).
pub(crate) fn open_storage_file(
    folder: &BagFolder,
    file: &Path,
) -> Result<(Box<dyn crate::recording::RecordSource>, Option<TempCopy>), IoError> {
    let (path, guard) = if folder.compression_mode == "FILE" {
        let t = TempCopy::decompress(file)?;
        (t.path.clone(), Some(t))
    } else {
        (file.to_path_buf(), None)
    };
    let src: Box<dyn crate::recording::RecordSource> = match folder.storage.as_str() {
        "sqlite3" => Box::new(Db3Reader::open_with(
            &path,
            folder.compression_mode == "MESSAGE",
        )?),
        "mcap" => Box::new(crate::mcap_io::open(&path)?),
        other => {
            return Err(IoError::Format {
                path: file.to_path_buf(),
                what: format!("storage_identifier {other:?} is not supported (sqlite3, mcap)"),
            });
        }
    };
    Ok((src, guard))
}

/// A decompressed temporary copy of a `FILE`-mode compressed bag file.
pub(crate) struct TempCopy {
    path: PathBuf,
}

impl TempCopy {
    fn decompress(src: &Path) -> Result<Self, IoError> {
        let io = |source| IoError::Io {
            path: src.to_path_buf(),
            source,
        };
        let stem = src
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "bag".into());
        let path = std::env::temp_dir().join(format!(
            "reckon-{}-{}-{stem}",
            std::process::id(),
            TEMP_N.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
        ));
        // listed so that an interrupted run (SIGINT/SIGTERM) removes it too
        crate::atomic::register_temp(&path)?;
        let guard = Self { path };
        let input = std::fs::File::open(src).map_err(io)?;
        let mut output = std::fs::File::create(&guard.path).map_err(io)?;
        zstd::stream::copy_decode(input, &mut output).map_err(|e| IoError::Format {
            path: src.to_path_buf(),
            what: format!("zstd-compressed bag file does not decompress: {e}"),
        })?;
        Ok(guard)
    }
}

static TEMP_N: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

impl Drop for TempCopy {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
        crate::atomic::unregister_temp(&self.path);
    }
}
