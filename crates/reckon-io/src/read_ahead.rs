//! Reading ahead: a [`Recording`] decoded on a second thread while the caller works on the
//! records before.
//!
//! A replay spends its time in two stages that do not depend on each other's results:
//! reading (decompressing chunks, checking CRCs, decoding CDR) and filtering. With two cores
//! they can overlap. [`for_each_event`] runs the recording's iterator on a thread named
//! `reckon-read`, which fills batches of [`BATCH`] records and sends them over a channel
//! holding at most [`IN_FLIGHT`] batches; the caller's thread hands each record to `f` by
//! reference, in the order the iterator made them, and sends the batch back, where its records
//! are dropped (on the thread that allocated their strings) and the batch is filled again.
//! Memory stays bounded (at most `IN_FLIGHT + 2` batches exist) whatever the recording's
//! length.
//!
//! The events, their order and the error (if any) are exactly those of the plain loop, so the
//! outputs do not depend on the mode; [`ReadMode::Inline`] runs that plain loop on the
//! caller's thread (`reckon fuse` reads ahead only with `--read-ahead`, and never on a machine
//! with one core).
//!
//! The trade is less wall time for more CPU: each record's bytes move from one core's cache to
//! the other's, which costs both. On the 2-core AMD EPYC (AVX2) of the README's numbers, the
//! EKF's `fuse` of a 1 h recording took 0.92–0.95 s wall and 1.60–1.64 s CPU read ahead,
//! against 1.26–1.28 s and 1.24–1.25 s inline (at other times the extra CPU was 0.05–0.1 s).

use crate::IoError;
use crate::recording::{Recording, Unwanted};
use reckon_core::msg::Record;
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, sync_channel};

/// Records per batch (a record is ~370 bytes). Longer runs of work per thread cost less: in
/// one period the 1 h `fuse` above took 1.08 s wall and 1.78 s CPU with 128, 0.94–1.00 s and
/// 1.66–1.70 s with 1024; 2048 gained nothing over 1024.
pub const BATCH: usize = 1024;

/// Filled batches waiting for the caller, at most.
pub const IN_FLIGHT: usize = 2;

/// One step of a replay, in log-time order.
#[derive(Debug, Clone, Copy)]
pub enum Event<'a> {
    /// Messages passed over undecoded since the last record
    /// ([`Recording::with_wanted`]); they all came before the next event.
    Passed(Unwanted),
    /// The next record delivered.
    Record(&'a Record),
}

/// Where the recording is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReadMode {
    /// On the caller's thread, one record at a time.
    Inline,
    /// On a second thread, in batches (see the module docs).
    Ahead,
}

impl ReadMode {
    /// [`ReadMode::Ahead`] when asked for (`ahead`) and the machine runs two threads at once,
    /// else [`ReadMode::Inline`].
    pub fn ahead_if(ahead: bool) -> Self {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        if ahead && cores >= 2 {
            ReadMode::Ahead
        } else {
            ReadMode::Inline
        }
    }
}

/// What the reading thread sends: a batch, in order (records inline: boxing them would cost
/// an allocation each).
#[allow(clippy::large_enum_variant)]
enum Item {
    Passed(Unwanted),
    Record(Record),
}

/// Hands every event of `recording` to `f` in log-time order (see the module docs); stops at
/// the first error, the recording's (after the events before it) or `f`'s.
pub fn for_each_event<E: From<IoError>>(
    recording: Recording,
    mode: ReadMode,
    f: &mut impl FnMut(Event<'_>) -> Result<(), E>,
) -> Result<(), E> {
    match mode {
        ReadMode::Inline => inline(recording, f),
        ReadMode::Ahead => ahead(recording, f),
    }
}

/// The plain loop: the iterator's next record, then the messages passed over before it.
fn inline<E: From<IoError>>(
    mut recording: Recording,
    f: &mut impl FnMut(Event<'_>) -> Result<(), E>,
) -> Result<(), E> {
    loop {
        let next = recording.next();
        if let Some(u) = recording.take_unwanted() {
            f(Event::Passed(u))?;
        }
        // matched in place: a record is large, moving it out costs a copy per message
        match &next {
            Some(Ok(r)) => f(Event::Record(r))?,
            Some(Err(_)) => return Err(next.and_then(Result::err).expect("an error").into()),
            None => return Ok(()),
        }
    }
}

fn ahead<E: From<IoError>>(
    recording: Recording,
    f: &mut impl FnMut(Event<'_>) -> Result<(), E>,
) -> Result<(), E> {
    let (filled_tx, filled) = sync_channel::<Vec<Item>>(IN_FLIGHT);
    let (emptied, emptied_rx) = sync_channel::<Vec<Item>>(IN_FLIGHT + 2);
    let reader = std::thread::Builder::new()
        .name("reckon-read".into())
        .spawn(move || read_batches(recording, &filled_tx, &emptied_rx))
        .map_err(|source| IoError::Io {
            path: "(read-ahead thread)".into(),
            source,
        })?;
    let delivered = deliver(&filled, &emptied, f);
    // On an error of `f`, the reader stops at its next send, which fails once `filled` is gone.
    drop(filled);
    let read = match reader.join() {
        Ok(r) => r,
        Err(panic) => std::panic::resume_unwind(panic),
    };
    delivered?;
    read.map_err(E::from)
}

/// The caller's side: each batch's events to `f`, the batch back to be refilled.
fn deliver<E>(
    filled: &Receiver<Vec<Item>>,
    emptied: &SyncSender<Vec<Item>>,
    f: &mut impl FnMut(Event<'_>) -> Result<(), E>,
) -> Result<(), E> {
    for batch in filled.iter() {
        for item in &batch {
            match item {
                Item::Passed(u) => f(Event::Passed(*u))?,
                Item::Record(r) => f(Event::Record(r))?,
            }
        }
        // back uncleared: the records are dropped on the thread that allocated their strings
        // (the allocator's free lists are per thread); a full return channel drops it here
        let _ = emptied.try_send(batch);
    }
    Ok(())
}

/// The reading thread: batches in order until the recording ends or fails (returned after
/// the batch holding everything before the failure is sent) or the caller hangs up.
fn read_batches(
    mut recording: Recording,
    filled: &SyncSender<Vec<Item>>,
    emptied: &Receiver<Vec<Item>>,
) -> Result<(), IoError> {
    loop {
        let mut batch = match emptied.try_recv() {
            Ok(mut b) => {
                b.clear();
                b
            }
            Err(TryRecvError::Empty | TryRecvError::Disconnected) => Vec::with_capacity(BATCH),
        };
        let mut end = None;
        while batch.len() < BATCH {
            let next = recording.next();
            if let Some(u) = recording.take_unwanted() {
                batch.push(Item::Passed(u));
            }
            match next {
                Some(Ok(r)) => batch.push(Item::Record(r)),
                Some(Err(e)) => {
                    end = Some(Err(e));
                    break;
                }
                None => {
                    end = Some(Ok(()));
                    break;
                }
            }
        }
        if filled.send(batch).is_err() {
            return Ok(()); // the caller stopped; its own error is the one reported
        }
        if let Some(end) = end {
            return end;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::synthetic_drive;
    use crate::mcap_io::{McapCompression, McapWriteOptions};
    use std::path::{Path, PathBuf};

    /// A 30 s drive (3000 IMU and 1500 odometry records: several batches) in 4 KB chunks.
    fn drive(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("reckon-io-ahead-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let path = d.join(name);
        let opts = McapWriteOptions {
            compression: McapCompression::Zstd,
            level: 1,
            chunk_size: 4096,
        };
        let mut w = crate::McapWriter::create_with(&path, opts).unwrap();
        for r in synthetic_drive(30.0, 100.0, 50.0) {
            w.write(&r).unwrap();
        }
        w.finish().unwrap();
        path
    }

    /// Every event as text, and the end: `Ok` or the error's message. `stop_after`: `f`
    /// fails on that record.
    fn events(
        path: &Path,
        mode: ReadMode,
        imu_only: bool,
        stop_after: usize,
    ) -> (Vec<String>, String) {
        let mut rec = crate::open_recording(path).unwrap();
        if imu_only {
            rec = rec.with_wanted(|t| t == "/imu");
        }
        let mut out = Vec::new();
        let mut records = 0;
        let end = for_each_event(rec, mode, &mut |e| -> Result<(), String> {
            out.push(match e {
                Event::Passed(u) => format!("passed {} {}..{}", u.count, u.first_ns, u.last_ns),
                Event::Record(r) => {
                    records += 1;
                    format!("{} {} {}", r.log_time_ns, r.topic, r.stamp_ns())
                }
            });
            if records == stop_after {
                return Err("stopped by f".into());
            }
            Ok(())
        });
        (out, end.err().unwrap_or_else(|| "Ok".into()))
    }

    impl From<IoError> for String {
        fn from(e: IoError) -> String {
            e.to_string()
        }
    }

    #[test]
    fn ahead_delivers_the_events_of_the_plain_loop() {
        let path = drive("all.mcap");
        let (plain, end) = events(&path, ReadMode::Inline, false, 0);
        assert_eq!(end, "Ok");
        // 30 s at 100 Hz and 50 Hz: 3000 + 1500 records
        assert_eq!(plain.len(), 4500);
        assert_eq!(events(&path, ReadMode::Ahead, false, 0), (plain, end));

        // only /imu decoded: the 1500 odometry messages come as passed-over spans
        let (plain, end) = events(&path, ReadMode::Inline, true, 0);
        let passed: u64 = plain
            .iter()
            .filter_map(|e| {
                e.strip_prefix("passed ")?
                    .split(' ')
                    .next()?
                    .parse::<u64>()
                    .ok()
            })
            .sum();
        assert_eq!(passed, 1500);
        assert_eq!(plain.iter().filter(|e| e.contains("/imu")).count(), 3000);
        assert_eq!(events(&path, ReadMode::Ahead, true, 0), (plain, end));
    }

    #[test]
    fn ahead_stops_where_the_plain_loop_stops() {
        let path = drive("stop.mcap");
        // the caller's error: no event after it, in either mode
        let (plain, end) = events(&path, ReadMode::Inline, false, 1500);
        assert_eq!((plain.len(), end.as_str()), (1500, "stopped by f"));
        assert_eq!(events(&path, ReadMode::Ahead, false, 1500), (plain, end));

        // the recording's error: a chunk in the middle corrupted; every record before it comes,
        // then its error
        let mut bytes = std::fs::read(&path).unwrap();
        let mid = bytes.len() * 2 / 3;
        bytes[mid] ^= 0xff;
        let bad = path.with_file_name("corrupt.mcap");
        std::fs::write(&bad, &bytes).unwrap();
        let (plain, end) = events(&bad, ReadMode::Inline, false, 0);
        assert!(plain.len() > BATCH && plain.len() < 4500, "{}", plain.len());
        assert!(end.contains("corrupt.mcap"), "{end}");
        assert_eq!(events(&bad, ReadMode::Ahead, false, 0), (plain, end));
    }
}
