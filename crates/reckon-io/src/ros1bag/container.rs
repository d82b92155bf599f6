//! The ROS 1 bag container, format 2.0: records, their header fields, chunk decompression.
//!
//! A bag is the magic line `#ROSBAG V2.0\n`, then records. Every record is a header (`u32`
//! length, then fields, each a `u32` length and `name=value`, one of them `op`) and a data block
//! (`u32` length, bytes). The bag header record (op 3) gives the position of the index section;
//! the records before it (the chunk section) are chunks (op 5, holding message data (op 2) and
//! connection (op 7) records, uncompressed, bz2 or lz4) and per-chunk index data (op 4); the
//! index section holds connections and chunk infos (op 6: time range and message count per
//! connection of each chunk).
//!
//! The checks follow those of the `rosbag` crate that reckon used before (required fields,
//! duplicate fields, versions, lengths), so the same files are accepted; nothing here panics
//! or allocates more than the input (or a chunk's declared size) on bad input.

use std::borrow::Cow;
use std::io::Read;

/// The first bytes of every ROS 1 bag (format 2.0).
pub const MAGIC: &[u8] = b"#ROSBAG V2.0\n";

const OP_MESSAGE_DATA: u8 = 0x02;
const OP_BAG_HEADER: u8 = 0x03;
const OP_INDEX_DATA: u8 = 0x04;
const OP_CHUNK: u8 = 0x05;
const OP_CHUNK_INFO: u8 = 0x06;
const OP_CONNECTION: u8 = 0x07;

/// Why a record of the container is malformed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BagError {
    /// The file does not start with `#ROSBAG V2.0\n`.
    #[error("not a ROS 1 bag of format 2.0 (wrong magic)")]
    Magic,
    /// A length runs past the end of its section or record.
    #[error("{what} runs past the end of its section ({need} bytes needed, {left} left)")]
    Truncated {
        what: &'static str,
        need: u64,
        left: u64,
    },
    /// A header field is not `name=value` with a printable name.
    #[error("malformed header field")]
    BadField,
    /// A record header without an `op` field, or with one reckon does not know.
    #[error("record with unknown op {0:?}")]
    UnknownOp(Option<Vec<u8>>),
    /// A required header field is missing.
    #[error("{record} record without `{field}`")]
    Missing {
        record: &'static str,
        field: &'static str,
    },
    /// A header field appears twice.
    #[error("{record} record has `{field}` twice")]
    Duplicate {
        record: &'static str,
        field: &'static str,
    },
    /// A header field's value has the wrong size or content.
    #[error("{record} record: bad `{field}` value")]
    BadValue {
        record: &'static str,
        field: &'static str,
    },
    /// A record version other than 1.
    #[error("{record} record version {ver} is not supported")]
    Version { record: &'static str, ver: u32 },
    /// The data block does not hold the declared number of entries.
    #[error("{record} record: {len} data bytes do not hold {count} entries")]
    Entries {
        record: &'static str,
        len: usize,
        count: u32,
    },
    /// A record type that does not belong where it was found.
    #[error("unexpected {record} in the {place}")]
    Unexpected {
        record: &'static str,
        place: &'static str,
    },
    /// A chunk's data could not be decompressed.
    #[error("{compression} decompression error: {what}")]
    Decompress {
        compression: &'static str,
        what: String,
    },
    /// A chunk's decompressed data is not its declared `size`.
    #[error("chunk declares {declared} bytes, holds {actual}")]
    Size { declared: u32, actual: usize },
}

/// How a chunk's data is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    None,
    Bz2,
    Lz4,
}

/// One record, its header fields read (and checked) for its op.
#[derive(Debug, Clone, PartialEq)]
pub enum Record<'a> {
    /// A message: connection id, record time (ns), serialised payload.
    MessageData {
        conn: u32,
        time: u64,
        data: &'a [u8],
    },
    /// A connection: id, topic (the data's `topic`, else the header's) and message type.
    Connection {
        id: u32,
        topic: &'a str,
        tp: &'a str,
    },
    /// A chunk's summary: its position, start time (ns) and `(conn, count)` entries.
    ChunkInfo {
        chunk_pos: u64,
        start_time: u64,
        entries: &'a [u8],
    },
    /// Index data (message offsets), not used by reckon.
    IndexData,
    /// A chunk: compression, declared uncompressed size, stored data.
    Chunk {
        compression: Compression,
        size: u32,
        data: &'a [u8],
    },
}

impl Record<'_> {
    /// The record type's name, for errors.
    pub fn name(&self) -> &'static str {
        match self {
            Record::MessageData { .. } => "MessageData",
            Record::Connection { .. } => "Connection",
            Record::ChunkInfo { .. } => "ChunkInfo",
            Record::IndexData => "IndexData",
            Record::Chunk { .. } => "Chunk",
        }
    }
}

/// The `(conn, count)` pairs of a chunk info's entries (checked to be whole pairs).
pub fn chunk_info_entries(entries: &[u8]) -> impl Iterator<Item = (u32, u32)> + '_ {
    entries.chunks_exact(8).map(|e| {
        let (a, b) = e.split_at(4);
        (le_u32(a), le_u32(b))
    })
}

/// A little-endian `u32` from exactly 4 bytes (0 otherwise; callers pass 4).
fn le_u32(b: &[u8]) -> u32 {
    b.try_into().map(u32::from_le_bytes).unwrap_or(0)
}

/// `u32` at `pos` in `data`, if there.
pub fn u32_at(data: &[u8], pos: usize) -> Option<u32> {
    data.get(pos..pos.checked_add(4)?).map(le_u32)
}

/// The header fields of a record, in order.
struct Fields<'a> {
    list: Vec<(&'a [u8], &'a [u8])>,
    record: &'static str,
}

impl<'a> Fields<'a> {
    fn parse(mut header: &'a [u8]) -> Result<Self, BagError> {
        let mut list = Vec::new();
        while !header.is_empty() {
            let n = u32_at(header, 0).ok_or(BagError::BadField)? as usize;
            let rest = &header[4..];
            let field = rest.get(..n).ok_or(BagError::BadField)?;
            header = &rest[n..];
            let Some(eq) = field.iter().position(|&b| b == b'=') else {
                return Err(BagError::BadField);
            };
            let (name, value) = (&field[..eq], &field[eq + 1..]);
            if name.is_empty() || !name.iter().all(|b| (0x20..=0x7e).contains(b)) {
                return Err(BagError::BadField);
            }
            list.push((name, value));
        }
        Ok(Self { list, record: "" })
    }

    /// The first `op` field's value (one byte), without checking the others.
    fn op(&self) -> Result<u8, BagError> {
        match self.list.iter().find(|(n, _)| *n == b"op") {
            Some((_, [op])) => Ok(*op),
            Some((_, v)) => Err(BagError::UnknownOp(Some(v.to_vec()))),
            None => Err(BagError::UnknownOp(None)),
        }
    }

    /// Names the record type for errors, and checks every `op` field is `op`.
    fn expect(mut self, record: &'static str, op: u8) -> Result<Self, BagError> {
        self.record = record;
        if self.list.iter().any(|(n, v)| *n == b"op" && *v != [op]) {
            return Err(BagError::BadValue {
                record,
                field: "op",
            });
        }
        Ok(self)
    }

    fn get(&self, field: &'static str) -> Result<Option<&'a [u8]>, BagError> {
        let mut found = self.list.iter().filter(|(n, _)| *n == field.as_bytes());
        let first = found.next().map(|(_, v)| *v);
        if found.next().is_some() {
            return Err(BagError::Duplicate {
                record: self.record,
                field,
            });
        }
        Ok(first)
    }

    fn need(&self, field: &'static str) -> Result<&'a [u8], BagError> {
        self.get(field)?.ok_or(BagError::Missing {
            record: self.record,
            field,
        })
    }

    fn bad(&self, field: &'static str) -> BagError {
        BagError::BadValue {
            record: self.record,
            field,
        }
    }

    fn u32(&self, field: &'static str) -> Result<u32, BagError> {
        let v = self.need(field)?;
        v.try_into()
            .map(u32::from_le_bytes)
            .map_err(|_| self.bad(field))
    }

    fn u64(&self, field: &'static str) -> Result<u64, BagError> {
        let v = self.need(field)?;
        v.try_into()
            .map(u64::from_le_bytes)
            .map_err(|_| self.bad(field))
    }

    /// A `time` field (`u32 sec`, `u32 nsec`) in nanoseconds.
    fn time(&self, field: &'static str) -> Result<u64, BagError> {
        let v = self.need(field)?;
        if v.len() != 8 {
            return Err(self.bad(field));
        }
        let (s, ns) = v.split_at(4);
        Ok(
            reckon_core::time::NS_PER_S.unsigned_abs() * u64::from(le_u32(s))
                + u64::from(le_u32(ns)),
        )
    }

    fn str(&self, field: &'static str) -> Result<Option<&'a str>, BagError> {
        match self.get(field)? {
            Some(v) => std::str::from_utf8(v)
                .map(Some)
                .map_err(|_| self.bad(field)),
            None => Ok(None),
        }
    }

    fn version(&self) -> Result<(), BagError> {
        match self.u32("ver")? {
            1 => Ok(()),
            ver => Err(BagError::Version {
                record: self.record,
                ver,
            }),
        }
    }
}

/// The positions the bag header record (right after the magic) gives: `(start of the chunk
/// section, start of the index section)`.
pub fn bag_header(head: &[u8]) -> Result<(u64, u64), BagError> {
    let Some(rest) = head.strip_prefix(MAGIC) else {
        return Err(BagError::Magic);
    };
    let (header, _data, len) = split_record(rest, "bag header record")?;
    let f = Fields::parse(header)?.expect("bag header", OP_BAG_HEADER)?;
    f.need("op")?;
    let index_pos = f.u64("index_pos")?;
    f.u32("conn_count")?;
    f.u32("chunk_count")?;
    Ok((MAGIC.len() as u64 + len as u64, index_pos))
}

/// Splits the record at the start of `bytes` into header and data; the third value is the
/// record's whole length.
fn split_record<'a>(
    bytes: &'a [u8],
    what: &'static str,
) -> Result<(&'a [u8], &'a [u8], usize), BagError> {
    let block = |at: usize| -> Result<(&'a [u8], usize), BagError> {
        let left = bytes.len().saturating_sub(at) as u64;
        let n = u32_at(bytes, at).ok_or(BagError::Truncated {
            what,
            need: 4,
            left,
        })? as usize;
        let body = bytes
            .get(at + 4..)
            .and_then(|b| b.get(..n))
            .ok_or(BagError::Truncated {
                what,
                need: 4 + n as u64,
                left,
            })?;
        Ok((body, at + 4 + n))
    };
    let (header, at) = block(0)?;
    let (data, end) = block(at)?;
    Ok((header, data, end))
}

/// The record at `*pos` in `section` (the index section, or a chunk's data); moves `*pos`
/// past it.
pub fn next_record<'a>(section: &'a [u8], pos: &mut usize) -> Result<Record<'a>, BagError> {
    let (header, data, len) = split_record(section.get(*pos..).unwrap_or(&[]), "record")?;
    *pos += len;
    parse_record(header, data)
}

/// One record from its header fields and data block.
pub fn parse_record<'a>(header: &'a [u8], data: &'a [u8]) -> Result<Record<'a>, BagError> {
    let f = Fields::parse(header)?;
    Ok(match f.op()? {
        OP_MESSAGE_DATA => {
            let f = f.expect("MessageData", OP_MESSAGE_DATA)?;
            Record::MessageData {
                conn: f.u32("conn")?,
                time: f.time("time")?,
                data,
            }
        }
        OP_CONNECTION => connection(f.expect("Connection", OP_CONNECTION)?, data)?,
        OP_CHUNK_INFO => {
            let f = f.expect("ChunkInfo", OP_CHUNK_INFO)?;
            let chunk_pos = f.u64("chunk_pos")?;
            let start_time = f.time("start_time")?;
            f.time("end_time")?;
            let count = f.u32("count")?;
            f.version()?;
            entries(data, 8, count, "ChunkInfo")?;
            Record::ChunkInfo {
                chunk_pos,
                start_time,
                entries: data,
            }
        }
        OP_INDEX_DATA => {
            let f = f.expect("IndexData", OP_INDEX_DATA)?;
            f.u32("conn")?;
            let count = f.u32("count")?;
            f.version()?;
            entries(data, 12, count, "IndexData")?;
            Record::IndexData
        }
        OP_CHUNK => {
            let f = f.expect("Chunk", OP_CHUNK)?;
            let compression = match f.need("compression")? {
                b"none" => Compression::None,
                b"bz2" => Compression::Bz2,
                b"lz4" => Compression::Lz4,
                _ => return Err(f.bad("compression")),
            };
            Record::Chunk {
                compression,
                size: f.u32("size")?,
                data,
            }
        }
        op => return Err(BagError::UnknownOp(Some(vec![op]))),
    })
}

fn entries(data: &[u8], size: usize, count: u32, record: &'static str) -> Result<(), BagError> {
    if !data.len().is_multiple_of(size) || (data.len() / size) as u64 != u64::from(count) {
        return Err(BagError::Entries {
            record,
            len: data.len(),
            count,
        });
    }
    Ok(())
}

/// A connection record: the header names id and topic; the data block (fields again) the
/// type, MD5 sum and definition (all required), maybe a topic, caller id and latching.
fn connection<'a>(f: Fields<'a>, data: &'a [u8]) -> Result<Record<'a>, BagError> {
    let id = f.u32("conn")?;
    let header_topic = f.str("topic")?.ok_or(BagError::Missing {
        record: "Connection",
        field: "topic",
    })?;
    let d = Fields {
        record: "Connection data",
        ..Fields::parse(data)?
    };
    let topic = d.str("topic")?.unwrap_or(header_topic);
    let tp = d.str("type")?.ok_or(BagError::Missing {
        record: d.record,
        field: "type",
    })?;
    let md5 = d.need("md5sum")?;
    if md5.len() != 32 || !md5.iter().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f')) {
        return Err(d.bad("md5sum"));
    }
    d.str("message_definition")?.ok_or(BagError::Missing {
        record: d.record,
        field: "message_definition",
    })?;
    d.str("callerid")?;
    let latching = d.list.iter().filter(|(n, _)| *n == b"latching");
    if latching
        .into_iter()
        .any(|(_, v)| !matches!(*v, b"1" | b"0" | b""))
    {
        return Err(d.bad("latching"));
    }
    Ok(Record::Connection { id, topic, tp })
}

/// A chunk's data, decompressed; exactly `size` bytes or an error (reads at most `size + 1`
/// bytes of output, whatever the compressed data claims).
pub fn decompress(
    compression: Compression,
    data: &[u8],
    size: u32,
) -> Result<Cow<'_, [u8]>, BagError> {
    let limit = u64::from(size) + 1;
    let read = |r: &mut dyn Read, name: &'static str| -> Result<Vec<u8>, BagError> {
        let mut out = Vec::with_capacity((size as usize).min(64 << 20));
        r.take(limit)
            .read_to_end(&mut out)
            .map_err(|e| BagError::Decompress {
                compression: name,
                what: e.to_string(),
            })?;
        Ok(out)
    };
    let out: Cow<'_, [u8]> = match compression {
        Compression::None => Cow::Borrowed(data),
        Compression::Bz2 => Cow::Owned(read(&mut bzip2::read::BzDecoder::new(data), "bzip2")?),
        Compression::Lz4 => {
            let mut d = lz4::Decoder::new(data).map_err(|e| BagError::Decompress {
                compression: "LZ4",
                what: e.to_string(),
            })?;
            Cow::Owned(read(&mut d, "LZ4")?)
        }
    };
    if out.len() != size as usize {
        return Err(BagError::Size {
            declared: size,
            actual: out.len(),
        });
    }
    Ok(out)
}
