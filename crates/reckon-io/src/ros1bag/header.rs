//! The ROS 1 bag header record, checked before any record is read: a truncated or unindexed
//! bag (what a crashed `rosbag record` leaves) is refused with an error naming the file and
//! the byte position, instead of failing somewhere inside its chunks.

use crate::error::IoError;
use crate::recording::ROS1_MAGIC;
use std::io::Read;
use std::path::Path;

/// Checks a ROS 1 bag's header record before its records are read: that the header's
/// `index_pos` points past the header and inside the file (a truncated or unindexed bag is
/// refused here, with an error naming the file and the position).
pub fn check_ros1_header(path: &Path) -> Result<(), IoError> {
    let io_err = |source| IoError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut f = std::fs::File::open(path).map_err(io_err)?;
    let file_len = f.metadata().map_err(io_err)?.len();
    let head = read_ros1_head(&mut f).map_err(io_err)?;
    check_ros1_head(path, &head, file_len)
}

/// The first bytes of a ROS 1 bag that [`check_ros1_head`] needs (fewer if the file is
/// shorter).
pub(crate) fn read_ros1_head(f: &mut impl Read) -> std::io::Result<Vec<u8>> {
    let mut head = vec![0u8; 4096 + 64];
    let mut n = 0;
    while n < head.len() {
        match f.read(&mut head[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    head.truncate(n);
    Ok(head)
}

/// [`check_ros1_header`] on the bag's first bytes `head` (from [`read_ros1_head`]) and its
/// length `file_len`; `path` names the bag in errors.
pub(crate) fn check_ros1_head(path: &Path, head: &[u8], file_len: u64) -> Result<(), IoError> {
    let err = |what: String| IoError::Format {
        path: path.to_path_buf(),
        what,
    };
    let u32_at = |at: usize| -> Option<u32> {
        head.get(at..at + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    let m = ROS1_MAGIC.len();
    let bad_header =
        || err("corrupt ROS 1 bag: the bag header record is cut off or malformed".into());
    let hlen = u32_at(m).ok_or_else(bad_header)? as usize;
    let fields = head.get(m + 4..m + 4 + hlen).ok_or_else(bad_header)?;
    let mut index_pos: Option<u64> = None;
    let mut pos = 0;
    while pos + 4 <= fields.len() {
        let flen = u32::from_le_bytes([
            fields[pos],
            fields[pos + 1],
            fields[pos + 2],
            fields[pos + 3],
        ]) as usize;
        let Some(field) = fields.get(pos + 4..pos + 4 + flen) else {
            return Err(bad_header());
        };
        if let Some(v) = field.strip_prefix(b"index_pos=") {
            let v: [u8; 8] = v.try_into().map_err(|_| bad_header())?;
            index_pos = Some(u64::from_le_bytes(v));
        }
        pos += 4 + flen;
    }
    let index_pos = index_pos.ok_or_else(bad_header)?;
    let dlen = u32_at(m + 4 + hlen).ok_or_else(bad_header)? as u64;
    let start_pos = (m + 8 + hlen) as u64 + dlen;
    if index_pos == 0 || index_pos < start_pos {
        return Err(err(format!(
            "ROS 1 bag is not indexed (index_pos {index_pos}): an unfinished recording? \
             Run `rosbag reindex` on it"
        )));
    }
    if index_pos > file_len {
        return Err(err(format!(
            "ROS 1 bag is truncated: its index should start at byte {index_pos}, the file has {file_len} bytes"
        )));
    }
    Ok(())
}
