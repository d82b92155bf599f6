//! Loading one chunk of an indexed MCAP ([`ChunkLoader`]): reading the chunk record the
//! summary's chunk index points to, parsing its header field by field (each bounded by the
//! record), decompressing its records (none, zstd, lz4) and checking their size and CRC.
//! Nothing of a chunk reaches the reader unless all of it is sound; errors name the chunk's
//! byte offset.

use super::Source;
use super::reader::Bytes;
use crate::IoError;
use mcap::records::{ChunkIndex, op};
use std::io::{Read, SeekFrom};
use std::path::PathBuf;

/// Largest chunk or record accepted (guards allocations against corrupt lengths).
const MAX_RECORD: usize = 1 << 31;
/// Largest claimed size decompressed in one call when the zstd frame does not state its own
/// (the `mcap` crate's writer leaves it out): reserving this much is harmless even when a
/// corrupt header claims it, and real chunks are far smaller.
const BULK_UNFRAMED_MAX: usize = 256 << 20;

/// How a chunk is named in errors.
pub(super) fn chunk_at(idx: &ChunkIndex) -> String {
    format!("chunk at byte {}", idx.chunk_start_offset)
}

/// Reads chunks from the file: owns the file, the raw record buffer and the zstd decompressor.
pub(super) struct ChunkLoader {
    path: PathBuf,
    file: Box<dyn Source>,
    file_len: u64,
    /// The raw chunk record.
    buf: Vec<u8>,
    zstd: Option<zstd::bulk::Decompressor<'static>>,
}

impl ChunkLoader {
    pub(super) fn new(path: PathBuf, file: Box<dyn Source>, file_len: u64) -> Self {
        Self {
            path,
            file,
            file_len,
            buf: Vec::new(),
            zstd: None,
        }
    }

    fn err(&self, what: String) -> IoError {
        IoError::Format {
            path: self.path.clone(),
            what,
        }
    }

    /// The error for a chunk (`at` names it) that is corrupt in the way `what` says.
    fn corrupt(&self, at: &str, what: &str) -> IoError {
        self.err(format!("{at}: corrupt chunk: {what}"))
    }

    /// Reads, decompresses and CRC-checks the chunk `idx` (named `at` in errors, as
    /// [`chunk_at`] names it) into `records` (cleared first).
    pub(super) fn load(
        &mut self,
        idx: &ChunkIndex,
        at: &str,
        records: &mut Vec<u8>,
    ) -> Result<(), IoError> {
        self.read_chunk_record(idx, at)?;
        let buf = std::mem::take(&mut self.buf);
        let done = self.decompress_checked(&buf, records, at);
        self.buf = buf;
        done
    }

    /// The records of the raw chunk record `buf`, decompressed into `records` and checked.
    fn decompress_checked(
        &mut self,
        buf: &[u8],
        records: &mut Vec<u8>,
        at: &str,
    ) -> Result<(), IoError> {
        let h = self.parse_chunk_header(buf, at)?;
        records.clear();
        let mut zstd = self.zstd.take();
        let done = self.decompress_chunk(&h, records, &mut zstd, at);
        self.zstd = zstd;
        done?;
        self.check_chunk_records(&h, records, at)
    }

    /// Reads the chunk record `idx` points to into `self.buf`, after checking that its length
    /// fits the file and [`MAX_RECORD`]; it must start with the chunk opcode.
    fn read_chunk_record(&mut self, idx: &ChunkIndex, at: &str) -> Result<(), IoError> {
        let start = idx.chunk_start_offset;
        let end = start.checked_add(idx.chunk_length);
        if end.is_none_or(|e| e > self.file_len) || idx.chunk_length < 9 {
            return Err(self.err(format!(
                "{at}: its {} bytes run past the end of the {}-byte file (truncated?)",
                idx.chunk_length, self.file_len
            )));
        }
        let len = usize::try_from(idx.chunk_length)
            .ok()
            .filter(|l| *l <= MAX_RECORD)
            .ok_or_else(|| {
                self.err(format!(
                    "{at}: chunk of {} bytes is too large",
                    idx.chunk_length
                ))
            })?;
        self.buf.resize(len, 0);
        self.file
            .seek(SeekFrom::Start(start))
            .and_then(|_| self.file.read_exact(&mut self.buf))
            .map_err(|source| IoError::Io {
                path: self.path.clone(),
                source,
            })?;
        if self.buf[0] != op::CHUNK {
            return Err(self.err(format!(
                "{at}: index points to a record with opcode {:#04x}, not a chunk (corrupt index)",
                self.buf[0]
            )));
        }
        Ok(())
    }

    /// Parses the header of the chunk record in `buf` (opcode already checked), field by
    /// field, each bounded by the record.
    fn parse_chunk_header<'b>(&self, buf: &'b [u8], at: &str) -> Result<ChunkHeader<'b>, IoError> {
        let corrupt = |what: &str| self.corrupt(at, what);
        let short = || corrupt("header cut off");
        let mut c = Bytes { b: buf, pos: 1 };
        let body_len = c.u64().ok_or_else(short)?;
        if body_len > (buf.len() - 9) as u64 {
            return Err(corrupt("record length exceeds the indexed chunk length"));
        }
        let _start_time = c.u64().ok_or_else(short)?;
        let _end_time = c.u64().ok_or_else(short)?;
        let uncompressed_size = c.u64().ok_or_else(short)?;
        let crc = c.u32().ok_or_else(short)?;
        let clen = c.u32().ok_or_else(short)? as usize;
        let compression = c.take(clen).ok_or_else(short)?;
        let compression = std::str::from_utf8(compression)
            .map_err(|_| corrupt("compression name is not UTF-8"))?
            .to_string();
        let rlen = c.u64().ok_or_else(short)?;
        let data = usize::try_from(rlen)
            .ok()
            .and_then(|n| c.take(n))
            .ok_or_else(|| corrupt("records run past the chunk"))?;
        let size = usize::try_from(uncompressed_size)
            .ok()
            .filter(|n| *n <= MAX_RECORD)
            .ok_or_else(|| corrupt("absurd uncompressed size"))?;
        Ok(ChunkHeader {
            uncompressed_size,
            size,
            crc,
            compression,
            data,
        })
    }

    /// Decompresses the chunk's records into `records` (empty), by its compression: none,
    /// zstd (with `bulk`, the reused bulk decompressor, made on first use) or lz4.
    fn decompress_chunk(
        &self,
        h: &ChunkHeader<'_>,
        records: &mut Vec<u8>,
        bulk: &mut Option<zstd::bulk::Decompressor<'static>>,
        at: &str,
    ) -> Result<(), IoError> {
        let corrupt = |what: &str| self.corrupt(at, what);
        let (data, size, uncompressed_size) = (h.data, h.size, h.uncompressed_size);
        match h.compression.as_str() {
            "" => records.extend_from_slice(data),
            "zstd" => {
                // a corrupt (bit-flipped) size in the chunk header is caught here, before
                // anything is allocated for it: the zstd frame states its own content size
                let framed = zstd::zstd_safe::get_frame_content_size(data).ok().flatten();
                if let Some(n) = framed
                    && n != uncompressed_size
                {
                    return Err(corrupt(&format!(
                        "the header says {uncompressed_size} bytes uncompressed, the zstd frame \
                         {n} (a corrupt header)"
                    )));
                }
                if framed.is_none() && size > BULK_UNFRAMED_MAX {
                    // no size in the frame and a large claim: stream it, never past the
                    // claimed size, allocating only as the data really expands
                    let d = zstd::stream::read::Decoder::new(data)
                        .map_err(|e| corrupt(&format!("zstd: {e}")))?;
                    d.take(uncompressed_size.saturating_add(1))
                        .read_to_end(records)
                        .map_err(|e| corrupt(&format!("zstd data does not decompress: {e}")))?;
                } else {
                    // one call into a buffer of the claimed size (zstd stops with an error
                    // rather than write past it): no zero-filling, no regrowth
                    let z = match bulk {
                        Some(z) => z,
                        None => bulk.insert(
                            zstd::bulk::Decompressor::new()
                                .map_err(|e| corrupt(&format!("zstd: {e}")))?,
                        ),
                    };
                    records.reserve(size);
                    z.decompress_to_buffer(data, records)
                        .map_err(|e| corrupt(&format!("zstd data does not decompress: {e}")))?;
                }
            }
            "lz4" => {
                let mut d = lz4::Decoder::new(data).map_err(|e| corrupt(&format!("lz4: {e}")))?;
                // never more up front than lz4 could expand the data to (255:1)
                records.reserve(size.min(data.len().saturating_mul(255) + 4096));
                d.read_to_end(records)
                    .map_err(|e| corrupt(&format!("lz4 data does not decompress: {e}")))?;
            }
            other => {
                return Err(self.err(format!("{at}: unsupported chunk compression {other:?}")));
            }
        }
        Ok(())
    }

    /// The decompressed `records` have the size the chunk header states, and its CRC unless
    /// that is 0.
    fn check_chunk_records(
        &self,
        h: &ChunkHeader<'_>,
        records: &[u8],
        at: &str,
    ) -> Result<(), IoError> {
        let corrupt = |what: &str| self.corrupt(at, what);
        if records.len() != h.size {
            return Err(corrupt(&format!(
                "{} bytes after decompression, the header says {}",
                records.len(),
                h.uncompressed_size
            )));
        }
        if h.crc != 0 {
            let have = crc32fast::hash(records);
            if have != h.crc {
                return Err(corrupt(&format!(
                    "CRC {have:08x} does not match the stored {:08x}",
                    h.crc
                )));
            }
        }
        Ok(())
    }
}

/// The fields of a chunk record's header that reading it needs; `data` is its (compressed)
/// records, within the raw chunk record.
struct ChunkHeader<'b> {
    /// The uncompressed size as stated, and as a checked `usize`.
    uncompressed_size: u64,
    size: usize,
    crc: u32,
    compression: String,
    data: &'b [u8],
}
