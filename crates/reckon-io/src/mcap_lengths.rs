//! Length checks of MCAP record bodies before the `mcap` crate parses them.
//!
//! The crate reads a length-prefixed string by reserving the length it claims first, so one
//! flipped bit in a `uint32` string length makes it allocate up to 4 GiB for a record of a
//! few bytes (found by the fuzz campaign of issue 17). [`check_record`] walks a record body
//! by the layout of the MCAP specification (<https://mcap.dev/spec>) and refuses every
//! `uint32`/`uint64` length prefix — of a string, a byte array, a map or an array — that runs
//! past the end of the body; [`check_summary`] does the same for every record of a file's
//! summary section, which the crate's summary reader parses on its own. Records of unknown
//! opcode are not looked into (the crate keeps them as bytes).

use mcap::records::op;

/// A cursor over one record body that checks every field fits.
struct Body<'a> {
    data: &'a [u8],
    pos: usize,
    opcode: u8,
}

impl<'a> Body<'a> {
    fn err(&self, what: &str) -> String {
        format!(
            "record opcode 0x{:02x}: {what} at body offset {} runs past the record's {} bytes",
            self.opcode,
            self.pos,
            self.data.len()
        )
    }

    fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    fn skip(&mut self, n: u64, what: &str) -> Result<&'a [u8], String> {
        if n > self.remaining() as u64 {
            return Err(self.err(what));
        }
        let s = &self.data[self.pos..self.pos + n as usize];
        self.pos += n as usize;
        Ok(s)
    }

    fn u32(&mut self, what: &str) -> Result<u32, String> {
        let b = self.skip(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn u64(&mut self, what: &str) -> Result<u64, String> {
        let b = self.skip(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }

    /// Fixed-size fields (integers, timestamps) of `n` bytes in all.
    fn fixed(&mut self, n: u64) -> Result<(), String> {
        self.skip(n, "a fixed-size field").map(|_| ())
    }

    /// `uint32` length + bytes: strings, schema data.
    fn prefixed32(&mut self, what: &str) -> Result<&'a [u8], String> {
        let n = self.u32(what)?;
        self.skip(u64::from(n), what)
    }

    /// `Map<string, string>`: a `uint32` byte length, then key/value strings filling it.
    fn string_map(&mut self) -> Result<(), String> {
        let inner = self.prefixed32("a map's byte length")?;
        let mut map = Body {
            data: inner,
            pos: 0,
            opcode: self.opcode,
        };
        while map.remaining() > 0 {
            map.prefixed32("a map key's length")?;
            map.prefixed32("a map value's length")?;
        }
        Ok(())
    }
}

/// Checks the length prefixes of one record body (`opcode` as in the MCAP spec).
pub fn check_record(opcode: u8, body: &[u8]) -> Result<(), String> {
    let mut b = Body {
        data: body,
        pos: 0,
        opcode,
    };
    match opcode {
        op::HEADER => {
            b.prefixed32("the profile string")?;
            b.prefixed32("the library string")?;
        }
        op::SCHEMA => {
            b.fixed(2)?;
            b.prefixed32("the schema name")?;
            b.prefixed32("the schema encoding")?;
            b.prefixed32("the schema data")?;
        }
        op::CHANNEL => {
            b.fixed(4)?;
            b.prefixed32("the topic")?;
            b.prefixed32("the message encoding")?;
            b.string_map()?;
        }
        op::CHUNK => {
            b.fixed(8 + 8 + 8 + 4)?;
            b.prefixed32("the compression name")?;
            let n = b.u64("the chunk's records length")?;
            b.skip(n, "the chunk's records")?;
        }
        op::MESSAGE_INDEX => {
            b.fixed(2)?;
            b.prefixed32("the message index entries")?;
        }
        op::CHUNK_INDEX => {
            b.fixed(8 * 4)?;
            b.prefixed32("the message index offsets")?;
            b.fixed(8)?;
            b.prefixed32("the compression name")?;
            b.fixed(8 + 8)?;
        }
        op::ATTACHMENT => {
            b.fixed(8 + 8)?;
            b.prefixed32("the attachment name")?;
            b.prefixed32("the media type")?;
            let n = b.u64("the attachment's data length")?;
            b.skip(n, "the attachment's data")?;
            b.fixed(4)?;
        }
        op::ATTACHMENT_INDEX => {
            b.fixed(8 * 5)?;
            b.prefixed32("the attachment name")?;
            b.prefixed32("the media type")?;
        }
        op::STATISTICS => {
            b.fixed(8 + 2 + 4 * 4 + 8 + 8)?;
            b.prefixed32("the channel message counts")?;
        }
        op::METADATA => {
            b.prefixed32("the metadata name")?;
            b.string_map()?;
        }
        op::METADATA_INDEX => {
            b.fixed(8 + 8)?;
            b.prefixed32("the metadata name")?;
        }
        op::FOOTER => b.fixed(8 + 8 + 4)?,
        op::MESSAGE => b.fixed(2 + 4 + 8 + 8)?,
        op::SUMMARY_OFFSET => b.fixed(1 + 8 + 8)?,
        op::DATA_END => b.fixed(4)?,
        _ => {}
    }
    Ok(())
}

/// Length of the footer record with its opcode and length, and of the closing magic.
pub const FOOTER_RECORD: usize = 1 + 8 + 20;
pub const MAGIC: usize = 8;

/// The summary start named by the footer at the end of `tail` (the last bytes of a file,
/// at least the footer record and the closing magic); `None` without a footer there.
pub fn summary_start(tail: &[u8]) -> Option<u64> {
    if tail.len() < FOOTER_RECORD + MAGIC {
        return None;
    }
    let footer = &tail[tail.len() - MAGIC - FOOTER_RECORD..tail.len() - MAGIC];
    if footer[0] != op::FOOTER {
        return None;
    }
    let mut a = [0u8; 8];
    a.copy_from_slice(&footer[9..17]);
    Some(u64::from_le_bytes(a))
}

/// Checks the records of a summary section (`summary`: the bytes from the summary start to
/// the footer record).
pub fn check_summary(summary: &[u8]) -> Result<(), String> {
    let mut pos = 0usize;
    while pos < summary.len() {
        let head = summary
            .get(pos..pos + 9)
            .ok_or_else(|| format!("summary record at {pos}: truncated record header"))?;
        let opcode = head[0];
        let mut a = [0u8; 8];
        a.copy_from_slice(&head[1..9]);
        let len = u64::from_le_bytes(a);
        let start = pos + 9;
        if len > (summary.len() - start) as u64 {
            return Err(format!(
                "summary record at {pos} (opcode 0x{opcode:02x}): length {len} runs past the summary"
            ));
        }
        let end = start + len as usize;
        check_record(opcode, &summary[start..end])?;
        pos = end;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string(s: &str) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(s.as_bytes());
        v
    }

    #[test]
    fn issue17_a_string_length_past_the_body_is_refused() {
        let mut header = string("ros2");
        header.extend(string("reckon"));
        assert_eq!(check_record(op::HEADER, &header), Ok(()));
        // the fuzz campaign's case: a uint32 length of ~4 GB in a record of a few bytes
        header[0..4].copy_from_slice(&4_177_526_531u32.to_le_bytes());
        let e = check_record(op::HEADER, &header).unwrap_err();
        assert!(
            e.contains("the profile string") && e.contains("opcode 0x01"),
            "{e}"
        );
    }

    /// The fuzz campaign's file: a Header record whose profile claims 4 177 526 531 bytes.
    /// The reader reports it (the mcap crate would have reserved the 4 GB first).
    #[test]
    fn issue17_the_fuzzed_mcap_is_an_error_naming_the_field() {
        let bytes =
            include_bytes!("../../../fuzz/seeds/mcap/issue17-fuzz-header-string-length-4gb.mcap");
        let errors: Vec<String> =
            match crate::mcap_io::McapReader::from_bytes("fuzz.mcap".as_ref(), bytes.to_vec()) {
                Err(e) => vec![e.to_string()],
                Ok(r) => r.filter_map(|x| x.err()).map(|e| e.to_string()).collect(),
            };
        assert!(
            errors.iter().any(|e| e.contains("the profile string")),
            "{errors:?}"
        );
    }

    #[test]
    fn channel_metadata_maps_are_walked() {
        let mut ch = vec![1, 0, 2, 0];
        ch.extend(string("/imu"));
        ch.extend(string("cdr"));
        let mut map = string("k");
        map.extend(string("v"));
        ch.extend((map.len() as u32).to_le_bytes());
        ch.extend(&map);
        assert_eq!(check_record(op::CHANNEL, &ch), Ok(()));
        // a value length inside the map that runs past the map (but not past the body)
        let n = ch.len();
        ch[n - 5..n - 1].copy_from_slice(&3u32.to_le_bytes());
        ch.extend([0u8; 8]);
        let e = check_record(op::CHANNEL, &ch).unwrap_err();
        assert!(e.contains("map value"), "{e}");
        // fixed-size records must hold their fields
        assert!(check_record(op::MESSAGE, &[0u8; 21]).is_err());
        assert_eq!(check_record(op::MESSAGE, &[0u8; 22]), Ok(()));
        assert_eq!(check_record(0x80, &[]), Ok(()));
    }

    #[test]
    fn summary_records_are_checked_in_turn() {
        let mut body = string("ros2");
        body.extend(string("x"));
        let mut summary = vec![op::HEADER];
        summary.extend((body.len() as u64).to_le_bytes());
        summary.extend(&body);
        assert_eq!(check_summary(&summary), Ok(()));
        let mut long = summary.clone();
        long[1..9].copy_from_slice(&1000u64.to_le_bytes());
        assert!(
            check_summary(&long)
                .unwrap_err()
                .contains("runs past the summary")
        );
        summary[9..13].copy_from_slice(&99u32.to_le_bytes());
        assert!(
            check_summary(&summary)
                .unwrap_err()
                .contains("profile string")
        );
    }
}
