//! Reading MCAP ([`McapReader`]): the summary and chunk indexes when present (log-time
//! order), else a linear scan; record decoding. Chunks are loaded by [`super::chunks`].
//!
//! The linear scan is the `mcap` crate's sans-IO `LinearReader`. The indexed path reads chunks
//! itself rather than through the crate's sans-IO `IndexedReader` (0.26), which sizes a chunk's
//! decompression from the summary's chunk index (bounded only by a record-length limit) and
//! takes channels and schemas from the summary alone. Here every length is checked against the
//! file first ([`crate::mcap_lengths`]), a zstd chunk's header size against the frame's own
//! content size before anything is allocated for it (a bit flip found by fuzzing), channels
//! and schemas recorded inside chunks are honoured, errors name the chunk's byte offset, and
//! messages are decoded when delivered — only those on wanted topics
//! ([`McapReader::set_wanted`]).

use super::MAGIC;
use super::chunks::{ChunkLoader, chunk_at};
use crate::IoError;
use crate::cdr::{self, MsgKind};
use crate::recording::{SkipCounts, TopicInfo};
use mcap::records::{ChunkIndex, Record as McapRecord, op};
use reckon_core::msg::Record;
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

struct ChannelIn {
    topic: String,
    type_name: String,
    /// `None`: skipped (unknown type or unsupported encoding), with the reason.
    kind: Result<MsgKind, String>,
    /// Messages seen on this channel so far (the index in error messages).
    seen: u64,
    /// Whether [`McapReader::set_wanted`]'s predicate accepts the topic (asked once).
    wanted: Option<bool>,
}

/// One message of a loaded chunk: where its payload lies in the chunk's records. It is
/// decoded when it is delivered, so a chunk's messages are never held decoded all at once
/// (nor moved about as whole `Record`s while they wait).
struct Pending {
    log_time: u64,
    channel_id: u16,
    start: usize,
    end: usize,
}

/// A loaded chunk: its decompressed records and its messages in log-time order. A message
/// that does not decode ends the reader when it is delivered, at its log time.
struct ChunkQueue {
    records: Vec<u8>,
    at: String,
    pending: VecDeque<Pending>,
}

/// What an [`McapReader`] reads: a file, or bytes in memory ([`McapReader::from_bytes`]).
pub trait Source: Read + Seek + Send {}
impl<T: Read + Seek + Send> Source for T {}

struct IndexedState {
    chunks: Vec<ChunkIndex>,
    next: usize,
    /// The loaded chunks' messages, each chunk sorted by log time, in load order (which
    /// breaks ties between chunks: file order for equal start times).
    queues: Vec<ChunkQueue>,
    /// An emptied buffer of decompressed records, for the next chunk.
    records: Vec<u8>,
    loader: ChunkLoader,
}

enum Mode {
    Indexed(Box<IndexedState>),
    Linear {
        file: BufReader<Box<dyn Source>>,
        reader: Box<mcap::sans_io::LinearReader>,
        fed: u64,
        file_len: u64,
    },
    Done,
}

/// Streaming MCAP reader; see the module docs.
pub struct McapReader {
    path: PathBuf,
    /// Topics to decode ([`McapReader::set_wanted`]); `None`: all.
    wanted: Option<crate::recording::Wanted>,
    unwanted: Option<crate::recording::Unwanted>,
    channels: BTreeMap<u16, ChannelIn>,
    schemas: HashMap<u16, (String, String, Vec<u8>)>,
    topics: Vec<TopicInfo>,
    skipped: SkipCounts,
    mode: Mode,
    profile: String,
}

/// Opens an MCAP file for streaming (see [`McapReader`]).
pub fn open(path: &Path) -> Result<McapReader, IoError> {
    McapReader::open(path)
}

fn read_magic(path: &Path, file: &mut dyn Source) -> Result<u64, IoError> {
    let io = |source| IoError::Io {
        path: path.to_path_buf(),
        source,
    };
    let len = file.seek(SeekFrom::End(0)).map_err(io)?;
    file.seek(SeekFrom::Start(0)).map_err(io)?;
    let mut head = [0u8; 8];
    let n = read_up_to(file, &mut head).map_err(io)?;
    if n == 0 {
        return Err(IoError::Format {
            path: path.to_path_buf(),
            what: "empty file (0 bytes), not an MCAP recording".into(),
        });
    }
    if n < 8 || &head != MAGIC {
        return Err(IoError::Format {
            path: path.to_path_buf(),
            what: format!(
                "not an MCAP file: byte 0 starts with {:02x?}, expected the MCAP magic {:02x?}",
                &head[..n],
                MAGIC
            ),
        });
    }
    file.seek(SeekFrom::Start(0)).map_err(io)?;
    Ok(len)
}

fn read_up_to(f: &mut (impl Read + ?Sized), buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match f.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// Whether every length prefix in the summary section fits its record
/// ([`crate::mcap_lengths`]); `true` when the file has no summary to check.
fn summary_lengths_fit(file: &mut dyn Source, file_len: u64) -> std::io::Result<bool> {
    use crate::mcap_lengths::{FOOTER_RECORD, MAGIC, check_summary, summary_start};
    let tail_len = (FOOTER_RECORD + MAGIC) as u64;
    if file_len < tail_len {
        return Ok(true);
    }
    let footer_at = file_len - tail_len;
    file.seek(SeekFrom::Start(footer_at))?;
    let mut tail = [0u8; FOOTER_RECORD + MAGIC];
    file.read_exact(&mut tail)?;
    let Some(start) = summary_start(&tail) else {
        return Ok(true);
    };
    if start == 0 || start > footer_at {
        return Ok(true);
    }
    // bounded by the file's own length
    let mut summary = vec![0u8; (footer_at - start) as usize];
    file.seek(SeekFrom::Start(start))?;
    file.read_exact(&mut summary)?;
    Ok(check_summary(&summary).is_ok())
}

fn read_summary(
    file: &mut dyn Source,
    file_len: u64,
) -> Result<Option<mcap::Summary>, mcap::McapError> {
    use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
    if !summary_lengths_fit(file, file_len)? {
        // read linearly instead: every record is checked there before it is parsed
        return Ok(None);
    }
    file.seek(SeekFrom::Start(0))?;
    let mut r = SummaryReader::new_with_options(
        SummaryReaderOptions::default()
            .with_file_size(file_len)
            .with_record_length_limit(1 << 30),
    );
    while let Some(ev) = r.next_event() {
        match ev? {
            SummaryReadEvent::ReadRequest(n) => {
                // a corrupt length never allocates more than the file holds
                let got = file.read(r.insert(n.min(file_len.max(1) as usize)))?;
                r.notify_read(got);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file.seek(to)?;
                r.notify_seeked(pos);
            }
        }
    }
    Ok(r.finish())
}

fn classify(
    schema_name: &str,
    schema_encoding: &str,
    message_encoding: &str,
) -> Result<MsgKind, String> {
    if message_encoding != "cdr" {
        return Err(format!(
            "message encoding {message_encoding:?} (only cdr is read)"
        ));
    }
    if !schema_encoding.is_empty() && schema_encoding != "ros2msg" && schema_encoding != "ros2idl" {
        return Err(format!("schema encoding {schema_encoding:?}"));
    }
    MsgKind::from_type_name(schema_name)
        .ok_or_else(|| format!("unknown message type {schema_name:?}"))
}

impl McapReader {
    /// Opens `path`: checks the magic, reads the summary if there is one.
    pub fn open(path: &Path) -> Result<Self, IoError> {
        let file = File::open(path).map_err(|source| IoError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_reader(path, file)
    }

    /// Reads MCAP bytes held in memory (`name` is used in messages only).
    pub fn from_bytes(name: &Path, bytes: Vec<u8>) -> Result<Self, IoError> {
        Self::from_reader(name, std::io::Cursor::new(bytes))
    }

    /// Reads MCAP from any seekable source (`name` is used in messages only).
    pub fn from_reader(path: &Path, source: impl Source + 'static) -> Result<Self, IoError> {
        let io = |source| IoError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut file: Box<dyn Source> = Box::new(source);
        let file_len = read_magic(path, file.as_mut())?;
        let mut me = Self {
            path: path.to_path_buf(),
            wanted: None,
            unwanted: None,
            channels: BTreeMap::new(),
            schemas: HashMap::new(),
            topics: Vec::new(),
            skipped: SkipCounts::default(),
            mode: Mode::Done,
            profile: String::new(),
        };
        // The header record follows the magic: read the profile.
        me.profile = read_profile(file.as_mut()).unwrap_or_default();
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        let summary = read_summary(file.as_mut(), file_len).ok().flatten();
        match summary {
            Some(s)
                if !s.chunk_indexes.is_empty()
                    || s.stats.as_ref().is_some_and(|st| st.message_count == 0) =>
            {
                for (id, ch) in &s.channels {
                    let (sname, senc) = ch
                        .schema
                        .as_ref()
                        .map(|s| (s.name.clone(), s.encoding.clone()))
                        .unwrap_or_default();
                    me.add_channel(*id, &ch.topic, &sname, &senc, &ch.message_encoding);
                }
                let counts = s.stats.as_ref().map(|st| &st.channel_message_counts);
                let mut by_topic: BTreeMap<String, TopicInfo> = BTreeMap::new();
                for (id, ch) in &me.channels {
                    let e = by_topic
                        .entry(ch.topic.clone())
                        .or_insert_with(|| TopicInfo {
                            topic: ch.topic.clone(),
                            type_name: ch.type_name.clone(),
                            message_count: Some(0),
                        });
                    match (e.message_count, counts.and_then(|c| c.get(id))) {
                        (Some(n), Some(k)) => e.message_count = Some(n + k),
                        _ => e.message_count = None,
                    }
                }
                me.topics = by_topic.into_values().collect();
                let mut chunks = s.chunk_indexes.clone();
                chunks.sort_by_key(|c| (c.message_start_time, c.chunk_start_offset));
                me.mode = Mode::Indexed(Box::new(IndexedState {
                    chunks,
                    next: 0,
                    queues: Vec::new(),
                    records: Vec::new(),
                    loader: ChunkLoader::new(path.to_path_buf(), file, file_len),
                }));
            }
            _ => {
                file.seek(SeekFrom::Start(0)).map_err(io)?;
                let reader = mcap::sans_io::LinearReader::new_with_options(
                    mcap::sans_io::LinearReaderOptions::default()
                        .with_prevalidate_chunk_crcs(true)
                        .with_validate_chunk_crcs(true)
                        .with_record_length_limit(1 << 30),
                );
                me.mode = Mode::Linear {
                    file: BufReader::with_capacity(1 << 16, file),
                    reader: Box::new(reader),
                    fed: 0,
                    file_len,
                };
            }
        }
        Ok(me)
    }

    /// The MCAP profile from the header record (`ros2` for ROS 2 recordings).
    pub fn profile(&self) -> &str {
        &self.profile
    }

    /// Topics, types and counts from the summary (empty for a file without a summary).
    pub fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    /// Decodes only messages on topics `wanted` accepts; the others are passed over undecoded
    /// and their log times kept for [`McapReader::take_unwanted`].
    pub fn set_wanted(&mut self, wanted: crate::recording::Wanted) {
        self.wanted = Some(wanted);
        for ch in self.channels.values_mut() {
            ch.wanted = None;
        }
    }

    /// The messages passed over since the last call.
    pub fn take_unwanted(&mut self) -> Option<crate::recording::Unwanted> {
        self.unwanted.take()
    }

    /// Messages skipped so far, by topic (unknown type, unsupported encoding).
    pub fn skipped(&self) -> &SkipCounts {
        &self.skipped
    }

    fn add_channel(&mut self, id: u16, topic: &str, sname: &str, senc: &str, menc: &str) {
        self.channels.entry(id).or_insert_with(|| ChannelIn {
            topic: topic.to_string(),
            type_name: sname.to_string(),
            kind: classify(sname, senc, menc),
            seen: 0,
            wanted: None,
        });
    }

    fn format_err(&self, what: String) -> IoError {
        IoError::Format {
            path: self.path.clone(),
            what,
        }
    }

    /// Decodes one message; `Ok(None)` when its channel is skipped.
    fn decode(
        &mut self,
        channel_id: u16,
        log_time: u64,
        data: &[u8],
        at: &str,
    ) -> Result<Option<Record>, IoError> {
        let Some(ch) = self.channels.get_mut(&channel_id) else {
            return Err(IoError::Format {
                path: self.path.clone(),
                what: format!("{at}: message on channel {channel_id}, which was never defined"),
            });
        };
        let index = ch.seen;
        ch.seen += 1;
        let wanted = *ch
            .wanted
            .get_or_insert_with(|| self.wanted.as_ref().is_none_or(|w| w(&ch.topic)));
        if !wanted {
            let t = i64::try_from(log_time).unwrap_or(i64::MAX);
            crate::recording::Unwanted::add(&mut self.unwanted, t);
            return Ok(None);
        }
        let kind = match &ch.kind {
            Ok(k) => *k,
            Err(why) => {
                self.skipped.add(&ch.topic, &ch.type_name, why);
                return Ok(None);
            }
        };
        match cdr::decode(kind, data) {
            Ok(msg) => Ok(Some(Record {
                topic: ch.topic.clone(),
                log_time_ns: i64::try_from(log_time).unwrap_or(i64::MAX),
                msg,
            })),
            Err(e) => Err(IoError::Decode {
                path: self.path.clone(),
                topic: ch.topic.clone(),
                index,
                what: format!(
                    "{at}: {} payload of {} bytes does not decode: {e}",
                    kind.ros2_type(),
                    data.len()
                ),
            }),
        }
    }

    fn handle_record(
        &mut self,
        rec: McapRecord<'_>,
        at: &str,
        out: &mut Vec<(u64, Record)>,
    ) -> Result<(), IoError> {
        match rec {
            McapRecord::Schema { header, data } => {
                self.schemas.insert(
                    header.id,
                    (
                        header.name.clone(),
                        header.encoding.clone(),
                        data.into_owned(),
                    ),
                );
            }
            McapRecord::Channel(c) => {
                let (sname, senc) = self
                    .schemas
                    .get(&c.schema_id)
                    .map(|(n, e, _)| (n.clone(), e.clone()))
                    .unwrap_or_default();
                self.add_channel(c.id, &c.topic, &sname, &senc, &c.message_encoding);
            }
            McapRecord::Message { header, data } => {
                if let Some(r) = self.decode(header.channel_id, header.log_time, &data, at)? {
                    out.push((header.log_time, r));
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// Loads one chunk ([`ChunkLoader::load`]: read, decompressed, CRC-checked), then lists its
    /// messages (sorted by log time). Nothing of a chunk is returned unless all of it is sound.
    fn load_chunk(
        &mut self,
        idx: &ChunkIndex,
        st: &mut IndexedState,
    ) -> Result<ChunkQueue, IoError> {
        let at = chunk_at(idx);
        let mut records = std::mem::take(&mut st.records);
        st.loader.load(idx, &at, &mut records)?;
        let mut pending = self.index_records(&records, &at)?;
        if !pending
            .iter()
            .zip(pending.iter().skip(1))
            .all(|(a, b)| a.log_time <= b.log_time)
        {
            pending.make_contiguous().sort_by_key(|p| p.log_time);
        }
        Ok(ChunkQueue {
            records,
            at,
            pending,
        })
    }

    /// Walks the records of a decompressed chunk: schemas and channels are taken in at once,
    /// messages are listed (in record order) for decoding on delivery.
    fn index_records(&mut self, records: &[u8], at: &str) -> Result<VecDeque<Pending>, IoError> {
        let mut out = VecDeque::with_capacity(records.len() / 256 + 1);
        let mut c = Bytes { b: records, pos: 0 };
        while c.pos < records.len() {
            let rec_at = c.pos;
            let (Some(opcode), Some(len)) = (c.u8(), c.u64()) else {
                return Err(
                    self.format_err(format!("{at}: record at chunk offset {rec_at} is cut off"))
                );
            };
            let body_start = c.pos;
            let Some(body) = usize::try_from(len).ok().and_then(|n| c.take(n)) else {
                return Err(self.format_err(format!(
                    "{at}: record at chunk offset {rec_at} claims {len} bytes, more than the chunk holds"
                )));
            };
            if opcode == op::MESSAGE {
                let mut m = Bytes { b: body, pos: 0 };
                let (Some(channel_id), Some(_seq), Some(log_time), Some(_publish)) =
                    (m.u16(), m.u32(), m.u64(), m.u64())
                else {
                    return Err(self.format_err(format!(
                        "{at}: message at chunk offset {rec_at} is shorter than its header"
                    )));
                };
                out.push_back(Pending {
                    log_time,
                    channel_id,
                    start: body_start + m.pos,
                    end: body_start + body.len(),
                });
            } else if opcode == op::SCHEMA || opcode == op::CHANNEL {
                crate::mcap_lengths::check_record(opcode, body).map_err(|e| {
                    self.format_err(format!("{at}: record at chunk offset {rec_at}: {e}"))
                })?;
                let r = mcap::parse_record(opcode, body).map_err(|e| {
                    self.format_err(format!("{at}: record at chunk offset {rec_at}: {e}"))
                })?;
                let mut none = Vec::new();
                self.handle_record(r, at, &mut none)?;
            }
        }
        Ok(out)
    }

    fn next_indexed(&mut self) -> Option<Result<Record, IoError>> {
        let Mode::Indexed(mut st) = std::mem::replace(&mut self.mode, Mode::Done) else {
            return None;
        };
        loop {
            // The loaded chunk whose next record is earliest (ties: the earlier loaded chunk).
            let mut best: Option<(usize, u64)> = None;
            for (i, q) in st.queues.iter().enumerate() {
                if let Some(p) = q.pending.front()
                    && best.is_none_or(|(_, bt)| p.log_time < bt)
                {
                    best = Some((i, p.log_time));
                }
            }
            let need_chunk = st.next < st.chunks.len()
                && best.is_none_or(|(_, t)| st.chunks[st.next].message_start_time <= t);
            if !need_chunk {
                let (i, _) = best?;
                let q = &mut st.queues[i];
                let Some(p) = q.pending.pop_front() else {
                    continue;
                };
                let decoded =
                    self.decode(p.channel_id, p.log_time, &q.records[p.start..p.end], &q.at);
                if q.pending.is_empty() {
                    // keep the buffer for the next chunk
                    st.records = st.queues.remove(i).records;
                }
                match decoded {
                    Ok(Some(r)) => {
                        self.mode = Mode::Indexed(st);
                        return Some(Ok(r));
                    }
                    Ok(None) => continue,
                    // the reader is fused after an error (the mode stays Done)
                    Err(e) => return Some(Err(e)),
                }
            }
            let idx = st.chunks[st.next].clone();
            st.next += 1;
            match self.load_chunk(&idx, &mut st) {
                Ok(q) => {
                    if q.pending.is_empty() {
                        st.records = q.records;
                    } else {
                        st.queues.push(q);
                    }
                }
                // The mode stays Done: the reader is fused after an error.
                Err(e) => return Some(Err(e)),
            }
        }
    }

    /// [`cut_inside`] of the file read linearly (`None` in the other modes).
    fn cut_inside(&mut self) -> std::io::Result<Option<String>> {
        match &mut self.mode {
            Mode::Linear { file, file_len, .. } => cut_inside(file, *file_len),
            _ => Ok(Some("file ends inside a record: truncated".into())),
        }
    }

    fn next_linear(&mut self) -> Option<Result<Record, IoError>> {
        use mcap::sans_io::LinearReadEvent;
        loop {
            let Mode::Linear {
                file,
                reader,
                fed,
                file_len,
            } = &mut self.mode
            else {
                return None;
            };
            let ev = reader.next_event()?;
            // an error of a record's own parse, not of the reader running out of file
            let mut parse_failed = false;
            let rec = match ev {
                Ok(LinearReadEvent::ReadRequest(n)) => {
                    // A corrupt record length asks for more than the file holds: read what
                    // is there (the reader then reports the truncation), never allocate more.
                    let n = n.min((*file_len).saturating_sub(*fed).max(1) as usize);
                    match file.read(reader.insert(n)) {
                        Ok(got) => {
                            reader.notify_read(got);
                            *fed += got as u64;
                        }
                        Err(source) => {
                            let path = self.path.clone();
                            self.mode = Mode::Done;
                            return Some(Err(IoError::Io { path, source }));
                        }
                    }
                    continue;
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    if let Err(e) = crate::mcap_lengths::check_record(opcode, data) {
                        let what = format!("record before byte {fed}: {e}");
                        self.mode = Mode::Done;
                        return Some(Err(IoError::Format {
                            path: self.path.clone(),
                            what,
                        }));
                    }
                    let r = mcap::parse_record(opcode, data).map(|r| r.into_owned());
                    parse_failed = r.is_err();
                    r
                }
                Err(e) => Err(e),
            };
            let at = format!("record before byte {fed}");
            let rec = match rec {
                Ok(r) => r,
                Err(e) => {
                    let what = match e {
                        mcap::McapError::UnexpectedEof if !parse_failed => {
                            match self.cut_inside() {
                                // cut between two records (a writer that stopped before its
                                // DataEnd record): everything in the file has been read
                                Ok(None) => {
                                    self.mode = Mode::Done;
                                    return None;
                                }
                                Ok(Some(cut)) => cut,
                                Err(source) => {
                                    let path = self.path.clone();
                                    self.mode = Mode::Done;
                                    return Some(Err(IoError::Io { path, source }));
                                }
                            }
                        }
                        mcap::McapError::BadMagic => {
                            "bad MCAP magic at the start or end of the file".to_string()
                        }
                        e => format!("{at}: {e}"),
                    };
                    self.mode = Mode::Done;
                    return Some(Err(self.format_err(what)));
                }
            };
            let mut out = Vec::with_capacity(1);
            if let Err(e) = self.handle_record(rec, &at, &mut out) {
                self.mode = Mode::Done;
                return Some(Err(e));
            }
            if let Some((_, r)) = out.pop() {
                return Some(Ok(r));
            }
        }
    }
}

/// Where a file without its end (no footer and magic) stops: `None` when it ends exactly after
/// a complete record, the header record at least (a writer stopped before its DataEnd record);
/// else the message naming the record it ends inside. Walks the top-level records by their
/// lengths only (chunks are not opened).
fn cut_inside(
    file: &mut BufReader<Box<dyn Source>>,
    file_len: u64,
) -> std::io::Result<Option<String>> {
    let mut pos = MAGIC.len() as u64;
    file.seek(SeekFrom::Start(pos))?;
    loop {
        if pos == file_len && pos > MAGIC.len() as u64 {
            return Ok(None);
        }
        let mut head = [0u8; 9];
        let got = read_up_to(file, &mut head)?;
        if got < head.len() {
            return Ok(Some(format!(
                "file ends inside a record at byte {pos} ({got} of its 9 header bytes present): \
                 truncated (an unfinished recording?)"
            )));
        }
        if pos == MAGIC.len() as u64 && head[0] != op::HEADER {
            // not what a writer leaves: the reader's own error stands
            return Ok(Some(format!(
                "file ends inside a record at byte {file_len}: truncated (an unfinished recording?)"
            )));
        }
        let len = u64::from_le_bytes(head[1..].try_into().unwrap_or_default());
        let end = (pos + 9).checked_add(len).filter(|e| *e <= file_len);
        let Some(end) = end else {
            return Ok(Some(format!(
                "file ends inside a record at byte {pos} (opcode 0x{:02x}, {len} bytes long, \
                 {} present): truncated (an unfinished recording?)",
                head[0],
                file_len - pos - 9
            )));
        };
        // within the file, so the i64 cannot overflow
        file.seek_relative((end - pos - 9) as i64)?;
        pos = end;
    }
}

/// A bounds-checked little-endian cursor.
pub(super) struct Bytes<'a> {
    pub(super) b: &'a [u8],
    pub(super) pos: usize,
}

impl<'a> Bytes<'a> {
    pub(super) fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.pos.checked_add(n)?;
        let s = self.b.get(self.pos..end)?;
        self.pos = end;
        Some(s)
    }
    pub(super) fn u8(&mut self) -> Option<u8> {
        self.take(1).map(|s| s[0])
    }
    pub(super) fn u16(&mut self) -> Option<u16> {
        self.take(2).map(|s| u16::from_le_bytes([s[0], s[1]]))
    }
    pub(super) fn u32(&mut self) -> Option<u32> {
        self.take(4)
            .and_then(|s| s.try_into().ok())
            .map(u32::from_le_bytes)
    }
    pub(super) fn u64(&mut self) -> Option<u64> {
        self.take(8)
            .and_then(|s| s.try_into().ok())
            .map(u64::from_le_bytes)
    }
}

fn read_profile(file: &mut dyn Source) -> Option<String> {
    let mut head = [0u8; 8 + 9 + 4];
    file.read_exact(&mut head).ok()?;
    if head[8] != op::HEADER {
        return None;
    }
    let n = u32::from_le_bytes(head[17..21].try_into().ok()?) as usize;
    if n > 4096 {
        return None;
    }
    let mut s = vec![0u8; n];
    file.read_exact(&mut s).ok()?;
    String::from_utf8(s).ok()
}

impl Iterator for McapReader {
    type Item = Result<Record, IoError>;

    fn next(&mut self) -> Option<Self::Item> {
        match self.mode {
            Mode::Indexed(_) => self.next_indexed(),
            Mode::Linear { .. } => self.next_linear(),
            Mode::Done => None,
        }
    }
}
