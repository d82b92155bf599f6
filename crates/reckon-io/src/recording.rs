//! One entry point for every recording format: [`open_recording`].
//!
//! The format is picked by content first (magic bytes), then by name:
//!
//! | input | detected by | reader |
//! |---|---|---|
//! | MCAP file | magic `\x89MCAP0\r\n` | [`crate::mcap_io`] (log-time order across chunks) |
//! | ROS 1 bag | magic `#ROSBAG V2.0` | [`crate::ros1bag`] (log-time order) |
//! | ROS 2 `.db3` | magic `SQLite format 3` | [`crate::ros2bag::Db3Reader`] (`ORDER BY timestamp`) |
//! | ROS 2 bag folder | a folder with `metadata.yaml`, or with `.db3`/`.mcap` files | its files in order |
//! | CSV folder or file | `.csv` files | [`crate::csv_io`] (merged by log time) |
//!
//! A [`Recording`] is an iterator of `Result<Record, IoError>`: log-time order (for a bag
//! folder, file after file; for an MCAP without summary, file order), streaming, constant
//! memory. After an error it ends. Messages of types reckon does not know are not errors: they
//! are skipped and counted ([`Recording::skipped`], reported in `fuse --json`).
//! [`TopicMap`] selects topics (by their recorded names) and renames them.

use crate::IoError;
use crate::csv_io::CsvReader;
use crate::mcap_io::McapReader;
use crate::ros2bag::{self, BagFolder, Db3Reader, TempCopy};
use reckon_core::msg::Record;
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::io::{Read, Seek};
use std::path::{Path, PathBuf};

/// One topic of a recording.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct TopicInfo {
    pub topic: String,
    /// The type name as the recording names it (`sensor_msgs/msg/Imu`, or ROS 1 `sensor_msgs/Imu`).
    pub type_name: String,
    /// Message count when the container says it without reading everything.
    pub message_count: Option<u64>,
}

/// Messages a reader skipped, by topic.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Skipped {
    pub type_name: String,
    pub reason: String,
    pub count: u64,
}

/// Counted skips (unknown message types, unsupported encodings), by topic.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct SkipCounts {
    pub by_topic: BTreeMap<String, Skipped>,
}

impl SkipCounts {
    /// Counts one skipped message.
    pub fn add(&mut self, topic: &str, type_name: &str, reason: &str) {
        match self.by_topic.get_mut(topic) {
            Some(s) => s.count += 1,
            None => {
                self.by_topic.insert(
                    topic.to_string(),
                    Skipped {
                        type_name: type_name.to_string(),
                        reason: reason.to_string(),
                        count: 1,
                    },
                );
            }
        }
    }

    /// All skipped messages.
    pub fn total(&self) -> u64 {
        self.by_topic.values().map(|s| s.count).sum()
    }
}

impl SkipCounts {
    /// Adds another set of counts.
    pub fn merge(&mut self, other: &SkipCounts) {
        for (topic, s) in &other.by_topic {
            match self.by_topic.get_mut(topic) {
                Some(t) => t.count += s.count,
                None => {
                    self.by_topic.insert(topic.clone(), s.clone());
                }
            }
        }
    }
}

/// A stream of records from one container, with its skip counts.
pub trait RecordSource: Iterator<Item = Result<Record, IoError>> + Send {
    /// Messages skipped so far.
    fn skipped(&self) -> SkipCounts;
    /// Decode only messages whose recorded topic `wanted` accepts; the others are passed over
    /// (their log times reported by [`RecordSource::take_unwanted`]). Returns false when the
    /// source cannot pass over messages undecoded (the [`Recording`] then drops them after
    /// decoding).
    fn set_wanted(&mut self, _wanted: Wanted) -> bool {
        false
    }
    /// The log times of the messages passed over since the last call.
    fn take_unwanted(&mut self) -> Option<Unwanted> {
        None
    }
}

/// A predicate on recorded topic names ([`Recording::with_wanted`]).
pub type Wanted = Box<dyn Fn(&str) -> bool + Send>;

/// [`Recording::with_wanted`]'s predicate on delivered names, shared.
type SharedWanted = std::sync::Arc<dyn Fn(&str) -> bool + Send + Sync>;

/// The messages passed over by a [`Recording::with_wanted`] filter since the last delivered
/// record: how many, and the first and last of their log times (ns). A replay moves its clock
/// through these times as if it had read the messages, so skipping them changes nothing else.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Unwanted {
    pub count: u64,
    pub first_ns: i64,
    pub last_ns: i64,
}

impl Unwanted {
    /// One more message at `t_ns` (log order).
    pub fn add(span: &mut Option<Unwanted>, t_ns: i64) {
        match span {
            Some(u) => {
                u.count += 1;
                u.last_ns = u.last_ns.max(t_ns);
            }
            None => {
                *span = Some(Unwanted {
                    count: 1,
                    first_ns: t_ns,
                    last_ns: t_ns,
                })
            }
        }
    }

    /// Both spans together (`self` before `later`).
    fn then(self, later: Option<Unwanted>) -> Unwanted {
        match later {
            None => self,
            Some(l) => Unwanted {
                count: self.count + l.count,
                first_ns: self.first_ns,
                last_ns: self.last_ns.max(l.last_ns),
            },
        }
    }
}

impl RecordSource for McapReader {
    fn skipped(&self) -> SkipCounts {
        McapReader::skipped(self).clone()
    }
    fn set_wanted(&mut self, wanted: Wanted) -> bool {
        McapReader::set_wanted(self, wanted);
        true
    }
    fn take_unwanted(&mut self) -> Option<Unwanted> {
        McapReader::take_unwanted(self)
    }
}
impl RecordSource for Db3Reader {
    fn skipped(&self) -> SkipCounts {
        Db3Reader::skipped(self).clone()
    }
}
impl RecordSource for CsvReader {
    fn skipped(&self) -> SkipCounts {
        CsvReader::skipped(self).clone()
    }
}

/// The container formats [`open_recording`] reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    Mcap,
    Ros1Bag,
    Ros2Db3,
    Ros2Folder,
    Csv,
}

impl Format {
    /// A short name for messages (`mcap`, `ros1 bag`, …).
    pub fn name(self) -> &'static str {
        match self {
            Format::Mcap => "mcap",
            Format::Ros1Bag => "ros1 bag",
            Format::Ros2Db3 => "ros2 db3",
            Format::Ros2Folder => "ros2 bag folder",
            Format::Csv => "csv",
        }
    }
}

/// The magic of ROS 1 bags (format 2.0).
pub const ROS1_MAGIC: &[u8; 13] = b"#ROSBAG V2.0\n";

/// Detects the format of `path` (see the module docs).
pub fn detect_format(path: &Path) -> Result<Format, IoError> {
    sniff(path).map(|s| s.format())
}

/// A detected format with what detecting it opened, handed on to the reader so that a
/// recording is opened once: the file (rewound to its start), or the folder's entries.
enum Sniffed {
    Mcap(std::fs::File),
    Ros1Bag(std::fs::File),
    /// SQLite opens the file itself.
    Ros2Db3,
    Ros2Folder,
    CsvFile(std::fs::File),
    CsvFolder(Vec<PathBuf>),
}

impl Sniffed {
    fn format(&self) -> Format {
        match self {
            Sniffed::Mcap(_) => Format::Mcap,
            Sniffed::Ros1Bag(_) => Format::Ros1Bag,
            Sniffed::Ros2Db3 => Format::Ros2Db3,
            Sniffed::Ros2Folder => Format::Ros2Folder,
            Sniffed::CsvFile(_) | Sniffed::CsvFolder(_) => Format::Csv,
        }
    }
}

/// Detects the format of `path`, keeping what it opened (see [`Sniffed`]).
fn sniff(path: &Path) -> Result<Sniffed, IoError> {
    let io = |source| IoError::Io {
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if meta.is_dir() {
        if path.join("metadata.yaml").exists() {
            return Ok(Sniffed::Ros2Folder);
        }
        let mut exts = BTreeSet::new();
        let mut entries = Vec::new();
        for e in std::fs::read_dir(path).map_err(io)? {
            let e = e.map_err(io)?;
            let p = e.path();
            if let Some(x) = p.extension().and_then(|x| x.to_str()) {
                exts.insert(x.to_string());
            }
            entries.push(p);
        }
        if exts.contains("db3") || exts.contains("mcap") {
            return Ok(Sniffed::Ros2Folder);
        }
        if exts.contains("csv") {
            return Ok(Sniffed::CsvFolder(entries));
        }
        return Err(IoError::Format {
            path: path.to_path_buf(),
            what: "folder holds no recording (no metadata.yaml, .db3, .mcap or .csv files)".into(),
        });
    }
    if meta.len() == 0 {
        return Err(IoError::Format {
            path: path.to_path_buf(),
            what: "empty file (0 bytes), not a recording".into(),
        });
    }
    let mut head = [0u8; 16];
    let mut f = std::fs::File::open(path).map_err(io)?;
    let mut n = 0;
    while n < head.len() {
        match f.read(&mut head[n..]).map_err(io)? {
            0 => break,
            k => n += k,
        }
    }
    let head = &head[..n];
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    let known = head.starts_with(crate::mcap_io::MAGIC)
        || head.starts_with(ROS1_MAGIC)
        || head.starts_with(ros2bag::SQLITE_MAGIC)
        || ext == "csv";
    if known {
        f.seek(std::io::SeekFrom::Start(0)).map_err(io)?;
        return Ok(if head.starts_with(crate::mcap_io::MAGIC) {
            Sniffed::Mcap(f)
        } else if head.starts_with(ROS1_MAGIC) {
            Sniffed::Ros1Bag(f)
        } else if head.starts_with(ros2bag::SQLITE_MAGIC) {
            Sniffed::Ros2Db3
        } else {
            Sniffed::CsvFile(f)
        });
    }
    let expected: Option<&[u8]> = match ext {
        "mcap" => Some(crate::mcap_io::MAGIC),
        "bag" => Some(ROS1_MAGIC),
        "db3" => Some(ros2bag::SQLITE_MAGIC),
        _ => None,
    };
    Err(IoError::Format {
        path: path.to_path_buf(),
        what: match expected {
            Some(m) => format!(
                "wrong magic: a .{ext} file should start with {:?}, this one starts with {:?}",
                String::from_utf8_lossy(m),
                String::from_utf8_lossy(head)
            ),
            None => format!(
                "unrecognised recording format (starts with {:?}; expected MCAP, ROS 1 bag, ROS 2 .db3, a bag folder or CSV)",
                String::from_utf8_lossy(head)
            ),
        },
    })
}

/// Topic selection and renaming, applied while reading.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TopicMap {
    /// Keep only these topics (recorded names); `None` keeps all.
    pub include: Option<BTreeSet<String>>,
    /// Recorded name → new name.
    pub remap: BTreeMap<String, String>,
}

impl TopicMap {
    /// Keeps only `topics`.
    pub fn only<I: IntoIterator<Item = S>, S: Into<String>>(topics: I) -> Self {
        Self {
            include: Some(topics.into_iter().map(Into::into).collect()),
            remap: BTreeMap::new(),
        }
    }

    /// Parses `FROM:=TO` (the ROS remapping syntax) or `FROM=TO`: one separator, two topic
    /// names (a ROS name holds no `=`, so `/a:=/b:=/c` is refused, not read as `/a` → `/b:=/c`).
    pub fn parse_remap(s: &str) -> Result<(String, String), String> {
        let (a, b) = s
            .split_once(":=")
            .or_else(|| s.split_once('='))
            .ok_or_else(|| format!("remap {s:?} is not FROM:=TO"))?;
        let (a, b) = (a.trim(), b.trim());
        if a.is_empty() || b.is_empty() {
            return Err(format!("remap {s:?} has an empty topic name"));
        }
        if a.contains('=') || b.contains('=') {
            return Err(format!(
                "remap {s:?} has more than one ':=' (one renaming per --remap: FROM:=TO)"
            ));
        }
        Ok((a.to_string(), b.to_string()))
    }

    /// Adds a renaming.
    pub fn rename(mut self, from: &str, to: &str) -> Self {
        self.remap.insert(from.to_string(), to.to_string());
        self
    }

    /// Whether a record on `topic` (recorded name) is kept.
    pub fn keeps(&self, topic: &str) -> bool {
        self.include.as_ref().is_none_or(|s| s.contains(topic))
    }

    /// The name `topic` is delivered under.
    pub fn name<'a>(&'a self, topic: &'a str) -> &'a str {
        self.remap.get(topic).map(String::as_str).unwrap_or(topic)
    }

    /// Applies selection and renaming to one record.
    pub fn apply(&self, mut rec: Record) -> Option<Record> {
        if !self.keeps(&rec.topic) {
            return None;
        }
        if let Some(n) = self.remap.get(&rec.topic) {
            rec.topic = n.clone();
        }
        Some(rec)
    }
}

/// A ROS 1 bag read by a thread (the bag reader borrows itself while iterating).
struct Ros1Source {
    rx: Option<std::sync::mpsc::Receiver<Result<Record, IoError>>>,
    skipped: SkipCounts,
}

impl Iterator for Ros1Source {
    type Item = Result<Record, IoError>;
    fn next(&mut self) -> Option<Self::Item> {
        let r = self.rx.as_ref()?.recv().ok();
        match &r {
            None | Some(Err(_)) => self.rx = None,
            _ => {}
        }
        r
    }
}

impl RecordSource for Ros1Source {
    fn skipped(&self) -> SkipCounts {
        self.skipped.clone()
    }
}

fn open_ros1(path: &Path, file: std::fs::File) -> Result<(Ros1Source, Vec<TopicInfo>), IoError> {
    // the reader checks the bag's header record first (`ros1bag::header`)
    let bag = crate::ros1bag::BagReader::from_reader(path, std::io::BufReader::new(file))?;
    let mut topics: Vec<TopicInfo> = bag
        .topics()
        .into_iter()
        .map(|(topic, type_name, count)| TopicInfo {
            topic,
            type_name,
            message_count: Some(count),
        })
        .collect();
    topics.sort_by(|a, b| a.topic.cmp(&b.topic));
    // The bag reader skips types it does not know; count them from the index.
    let mut skipped = SkipCounts::default();
    for t in &topics {
        if crate::cdr::MsgKind::from_type_name(&t.type_name).is_none() {
            let n = t.message_count.unwrap_or(0);
            if n > 0 {
                skipped.by_topic.insert(
                    t.topic.clone(),
                    Skipped {
                        type_name: t.type_name.clone(),
                        reason: format!("unknown message type {:?}", t.type_name),
                        count: n,
                    },
                );
            }
        }
    }
    let (tx, rx) = std::sync::mpsc::sync_channel(1024);
    std::thread::Builder::new()
        .name("reckon-bag".into())
        .spawn(move || {
            for r in bag.records() {
                let stop = r.is_err();
                if tx.send(r).is_err() || stop {
                    break;
                }
            }
        })
        .map_err(|source| IoError::Io {
            path: path.to_path_buf(),
            source,
        })?;
    Ok((
        Ros1Source {
            rx: Some(rx),
            skipped,
        },
        topics,
    ))
}

/// The files of a bag folder, one after the other.
struct FolderSource {
    folder: BagFolder,
    next_file: usize,
    current: Option<(Box<dyn RecordSource>, Option<TempCopy>)>,
    done_skipped: SkipCounts,
    failed: bool,
}

impl Iterator for FolderSource {
    type Item = Result<Record, IoError>;
    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if self.failed {
                return None;
            }
            if let Some((src, _)) = &mut self.current {
                match src.next() {
                    Some(Err(e)) => {
                        self.failed = true;
                        return Some(Err(e));
                    }
                    Some(ok) => return Some(ok),
                    None => {
                        self.done_skipped.merge(&src.skipped());
                        self.current = None;
                    }
                }
            }
            let file = self.folder.files.get(self.next_file)?.clone();
            self.next_file += 1;
            match ros2bag::open_storage_file(&self.folder, &file) {
                Ok(s) => self.current = Some(s),
                Err(e) => {
                    self.failed = true;
                    return Some(Err(e));
                }
            }
        }
    }
}

impl RecordSource for FolderSource {
    fn skipped(&self) -> SkipCounts {
        let mut s = self.done_skipped.clone();
        if let Some((src, _)) = &self.current {
            s.merge(&src.skipped());
        }
        s
    }
}

/// An open recording of any supported format; iterate it for records.
pub struct Recording {
    path: PathBuf,
    format: Format,
    topics: Vec<TopicInfo>,
    source: Box<dyn RecordSource>,
    map: TopicMap,
    /// [`Recording::with_wanted`]'s predicate (delivered names), for sources that decode all.
    wanted: Option<SharedWanted>,
    unwanted: Option<Unwanted>,
}

/// Opens a recording of any supported format (see the module docs).
pub fn open_recording(path: &Path) -> Result<Recording, IoError> {
    Recording::open(path)
}

impl Recording {
    /// See [`open_recording`]. A file is opened once (the file the format was detected on is
    /// the one read; SQLite opens a `.db3` itself), a CSV folder listed once.
    pub fn open(path: &Path) -> Result<Self, IoError> {
        let sniffed = sniff(path)?;
        let format = sniffed.format();
        let (source, topics): (Box<dyn RecordSource>, Vec<TopicInfo>) = match sniffed {
            Sniffed::Mcap(file) => {
                let r = McapReader::from_reader(path, file)?;
                let t = r.topics().to_vec();
                (Box::new(r), t)
            }
            Sniffed::Ros2Db3 => {
                let r = Db3Reader::open(path)?;
                let t = r.topics().to_vec();
                (Box::new(r), t)
            }
            Sniffed::CsvFile(file) => {
                let r = CsvReader::from_file(path, file)?;
                let t = r.topics().to_vec();
                (Box::new(r), t)
            }
            Sniffed::CsvFolder(entries) => {
                let r = CsvReader::from_entries(path, entries)?;
                let t = r.topics().to_vec();
                (Box::new(r), t)
            }
            Sniffed::Ros1Bag(file) => {
                let (r, t) = open_ros1(path, file)?;
                (Box::new(r), t)
            }
            Sniffed::Ros2Folder => {
                let folder = ros2bag::read_folder(path)?;
                let mut src = FolderSource {
                    folder,
                    next_file: 0,
                    current: None,
                    done_skipped: SkipCounts::default(),
                    failed: false,
                };
                // Open the first file now, so a broken bag fails here, and use its topic list
                // when metadata.yaml gave none.
                let mut topics = src.folder.topics.clone();
                if let Some(first) = src.folder.files.first().cloned() {
                    let s = ros2bag::open_storage_file(&src.folder, &first)?;
                    src.next_file = 1;
                    src.current = Some(s);
                }
                if topics.is_empty() {
                    // Only the first file's listing is known before reading.
                    if let Some(first) = src.folder.files.first()
                        && let Ok(r) = Recording::open(first)
                    {
                        topics = r.topics;
                    }
                }
                (Box::new(src), topics)
            }
        };
        Ok(Self {
            path: path.to_path_buf(),
            format,
            topics,
            source,
            map: TopicMap::default(),
            wanted: None,
            unwanted: None,
        })
    }

    /// The path opened.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The detected format.
    pub fn format(&self) -> Format {
        self.format
    }

    /// Topics as the container lists them (after selection and renaming). Empty for an MCAP
    /// without a summary section (the topics are only known by reading it).
    pub fn topics(&self) -> Vec<TopicInfo> {
        self.topics
            .iter()
            .filter(|t| self.map.keeps(&t.topic))
            .map(|t| TopicInfo {
                topic: self.map.name(&t.topic).to_string(),
                ..t.clone()
            })
            .collect()
    }

    /// Applies a topic selection / renaming to the records still to come.
    pub fn with_topic_map(mut self, map: TopicMap) -> Self {
        self.map = map;
        self
    }

    /// Delivers only records whose topic (delivered name, after the topic map: set the map
    /// first) `wanted` accepts. The others are not decoded where the format allows it (MCAP);
    /// [`Recording::take_unwanted`] reports their log times, so a replay can move its clock
    /// through them exactly as if it had read them.
    pub fn with_wanted(mut self, wanted: impl Fn(&str) -> bool + Send + Sync + 'static) -> Self {
        let wanted: std::sync::Arc<dyn Fn(&str) -> bool + Send + Sync> =
            std::sync::Arc::new(wanted);
        let (map, w) = (self.map.clone(), wanted.clone());
        let by_source = self.source.set_wanted(Box::new(move |recorded| {
            map.keeps(recorded) && w(map.name(recorded))
        }));
        if !by_source {
            self.wanted = Some(wanted);
        }
        self
    }

    /// The messages passed over (see [`Recording::with_wanted`]) since the last call; call it
    /// after each delivered record (they all came before it) and at the end.
    pub fn take_unwanted(&mut self) -> Option<Unwanted> {
        let from_source = self.source.take_unwanted();
        match (from_source, self.unwanted.take()) {
            (Some(a), b) => Some(a.then(b)),
            (None, b) => b,
        }
    }

    /// Whether the recording lists `topic` (its delivered name).
    pub fn has_topic(&self, topic: &str) -> bool {
        self.topics().iter().any(|t| t.topic == topic)
    }

    /// An error naming the file and every listed topic when one of `wanted` is missing.
    /// Passes when the container lists no topics up front (an MCAP without summary).
    pub fn require_topics(&self, wanted: &[&str]) -> Result<(), IoError> {
        let have = self.topics();
        if have.is_empty() {
            return Ok(());
        }
        let missing: Vec<&str> = wanted
            .iter()
            .copied()
            .filter(|w| !have.iter().any(|t| t.topic == *w))
            .collect();
        if missing.is_empty() {
            return Ok(());
        }
        Err(IoError::Format {
            path: self.path.clone(),
            what: format!(
                "no topic {} in this recording (it has: {})",
                missing.join(", "),
                have.iter()
                    .map(|t| format!("{} [{}]", t.topic, t.type_name))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        })
    }

    /// Messages skipped so far (unknown types, unsupported encodings), by recorded topic.
    pub fn skipped(&self) -> SkipCounts {
        self.source.skipped()
    }
}

impl Iterator for Recording {
    type Item = Result<Record, IoError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            match self.source.next()? {
                Ok(r) => {
                    if let Some(r) = self.map.apply(r) {
                        if let Some(w) = &self.wanted
                            && !w(&r.topic)
                        {
                            Unwanted::add(&mut self.unwanted, r.log_time_ns);
                            continue;
                        }
                        return Some(Ok(r));
                    }
                }
                Err(e) => return Some(Err(e)),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::TopicMap;

    #[test]
    fn issue34_a_remap_with_two_separators_is_refused_naming_it() {
        for bad in ["/a:=/b:=/c", "/a=/b=/c", "/a:=/b=/c", "/a=:=/b"] {
            let e = TopicMap::parse_remap(bad).unwrap_err();
            assert!(e.contains(bad) && e.contains("more than one"), "{bad}: {e}");
        }
        assert_eq!(
            TopicMap::parse_remap(" /wheel/odom := /odometry/wheel "),
            Ok(("/wheel/odom".into(), "/odometry/wheel".into()))
        );
        assert_eq!(
            TopicMap::parse_remap("/a=/b"),
            Ok(("/a".into(), "/b".into()))
        );
        assert!(TopicMap::parse_remap("/a:=").unwrap_err().contains("empty"));
        assert!(
            TopicMap::parse_remap("/a")
                .unwrap_err()
                .contains("not FROM:=TO")
        );
    }
}
