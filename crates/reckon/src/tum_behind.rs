//! TUM poses written on a second thread ([`TumBehind`]), for `fuse -o est.tum`.
//!
//! The replay's thread hands each estimate's pose over a channel, in batches of [`BATCH`]
//! (stamp, position and roll/pitch/yaw: 56 bytes each, so little crosses between the cores),
//! and a thread named `reckon-tum` turns them into lines with
//! [`reckon_io::csv_io::TumWriter::write_pose`] and writes them. The lines are those the
//! replay's thread would have written, in the same order, from the same numbers, so the file is
//! byte for byte the same. A write error ends the thread; the next batch handed over, or
//! [`TumBehind::finish`], returns it (the file is never committed then). On a machine with
//! one core the thread costs a switch per batch.

use reckon_io::IoError;
use reckon_io::csv_io::TumWriter;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

/// Poses per batch.
pub const BATCH: usize = 1024;

/// One pose: stamp (ns), then x, y, z, roll, pitch, yaw.
type Pose = (i64, [f64; 6]);

/// A [`TumWriter`] run on its own thread (see the module docs).
pub struct TumBehind {
    batch: Vec<Pose>,
    to_writer: Option<SyncSender<Vec<Pose>>>,
    /// Batches written, for reuse.
    emptied: Receiver<Vec<Pose>>,
    writer: Option<JoinHandle<Result<TumWriter, IoError>>>,
}

impl TumBehind {
    /// Moves `w` to a new thread.
    pub fn new(w: TumWriter) -> std::io::Result<Self> {
        let (to_writer, from_replay) = sync_channel::<Vec<Pose>>(2);
        let (emptied_tx, emptied) = sync_channel::<Vec<Pose>>(4);
        let writer = std::thread::Builder::new()
            .name("reckon-tum".into())
            .spawn(move || write_batches(w, &from_replay, &emptied_tx))?;
        Ok(Self {
            batch: Vec::with_capacity(BATCH),
            to_writer: Some(to_writer),
            emptied,
            writer: Some(writer),
        })
    }

    /// One pose at `t_ns`: position and roll, pitch, yaw (`[x, y, z, roll, pitch, yaw]`).
    pub fn write(&mut self, t_ns: i64, xyz_rpy: [f64; 6]) -> Result<(), IoError> {
        self.batch.push((t_ns, xyz_rpy));
        if self.batch.len() >= BATCH {
            self.hand_over()?;
        }
        Ok(())
    }

    /// Writes what is left and returns the writer (its file not yet committed).
    pub fn finish(mut self) -> Result<TumWriter, IoError> {
        if !self.batch.is_empty() {
            self.hand_over()?;
        }
        self.to_writer = None; // the thread's loop ends when the channel closes
        self.join()
    }

    fn hand_over(&mut self) -> Result<(), IoError> {
        let fresh = self
            .emptied
            .try_recv()
            .unwrap_or_else(|_| Vec::with_capacity(BATCH));
        let full = std::mem::replace(&mut self.batch, fresh);
        let sent = self
            .to_writer
            .as_ref()
            .is_some_and(|tx| tx.send(full).is_ok());
        if sent {
            return Ok(());
        }
        // the thread stopped: on a write error, which is returned here
        self.to_writer = None;
        self.join().map(|_| ())
    }

    fn join(&mut self) -> Result<TumWriter, IoError> {
        match self.writer.take().map(JoinHandle::join) {
            Some(Ok(r)) => r,
            Some(Err(panic)) => std::panic::resume_unwind(panic),
            None => Err(IoError::Io {
                path: "(TUM writer thread)".into(),
                source: std::io::Error::other("the writer already stopped"),
            }),
        }
    }
}

impl Drop for TumBehind {
    /// A writer dropped unfinished (a refused replay): the channel closes, and the thread is
    /// joined so that its writer — which removes the unfinished temporary file when dropped —
    /// is gone before the process can exit.
    fn drop(&mut self) {
        self.to_writer = None;
        if let Some(h) = self.writer.take() {
            // the thread's result is an abandoned file: nothing to report
            let _ = h.join();
        }
    }
}

/// The writing thread: every batch in order until the replay closes the channel.
fn write_batches(
    mut w: TumWriter,
    batches: &Receiver<Vec<Pose>>,
    emptied: &SyncSender<Vec<Pose>>,
) -> Result<TumWriter, IoError> {
    for mut batch in batches.iter() {
        for (t_ns, p) in &batch {
            let q = reckon_core::rotation::quat_from_rpy(p[3], p[4], p[5]);
            w.write_pose(
                *t_ns,
                &nalgebra::Vector3::new(p[0], p[1], p[2]),
                q.quaternion(),
            )?;
        }
        batch.clear();
        let _ = emptied.try_send(batch);
    }
    Ok(w)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("reckon-tum-behind-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d.join(name)
    }

    /// 2500 poses (two full batches and a part) on a helix.
    fn poses() -> Vec<Pose> {
        (0..2500)
            .map(|i| {
                let t = i as f64 * 0.01;
                let p = [t.cos(), t.sin(), 0.1 * t, 0.01 * t, -0.02 * t, t];
                (1_700_000_000_000_000_000 + i * 10_000_000, p)
            })
            .collect()
    }

    #[test]
    fn issue16_poses_written_behind_are_the_lines_written_in_place() {
        let (a, b) = (tmp("inline.tum"), tmp("behind.tum"));
        let mut inline = TumWriter::create(&a).unwrap();
        let mut behind = TumBehind::new(TumWriter::create(&b).unwrap()).unwrap();
        for (t, p) in poses() {
            let q = reckon_core::rotation::quat_from_rpy(p[3], p[4], p[5]);
            let xyz = nalgebra::Vector3::new(p[0], p[1], p[2]);
            inline.write_pose(t, &xyz, q.quaternion()).unwrap();
            behind.write(t, p).unwrap();
        }
        inline.into_uncommitted().commit().unwrap();
        behind
            .finish()
            .unwrap()
            .into_uncommitted()
            .commit()
            .unwrap();
        let (a, b) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        assert_eq!(a.iter().filter(|&&c| c == b'\n').count(), 2500);
        assert!(a == b, "the two files differ");
    }

    #[test]
    fn a_write_error_on_the_thread_is_returned() {
        // /dev/full takes the bytes' write and fails it: the thread stops, and the error comes
        // back with a later batch or at the finish
        let Ok(w) = TumWriter::create(std::path::Path::new("/dev/full")) else {
            return; // no /dev/full here
        };
        let mut behind = TumBehind::new(w).unwrap();
        let mut failed = None;
        for (t, p) in poses() {
            if let Err(e) = behind.write(t, p) {
                failed = Some(e);
                break;
            }
        }
        let e = match failed {
            Some(e) => e,
            None => behind.finish().err().expect("a write error"),
        };
        assert!(e.to_string().contains("/dev/full"), "{e}");
    }
}
