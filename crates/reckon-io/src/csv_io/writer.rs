//! Writing CSV: one file per topic ([`CsvFolderWriter`], [`CsvFileWriter`]) and TUM
//! trajectories ([`TumWriter`]).

use super::columns::{flat_columns, to_flat};
use crate::IoError;
use crate::atomic::AtomicFile;
use crate::cdr::MsgKind;
use nalgebra::{Quaternion, Vector3};
use reckon_core::msg::{Message, Odometry, Record};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// File name of a topic's CSV (the inverse of the reader's stem rule).
pub fn file_name_for_topic(topic: &str) -> String {
    let stem = topic.trim_start_matches('/').replace('/', "__");
    format!("{}.csv", if stem.is_empty() { "root" } else { &stem })
}

struct TopicOut {
    file: AtomicFile,
    kind: MsgKind,
    joints: Vec<String>,
    /// JointState: which of position, velocity, effort have columns.
    arrays: [bool; 3],
    topic: String,
}

/// Writes records to a CSV folder in the layout above (one atomic file per topic, committed by
/// [`CsvFolderWriter::finish`]; nothing is renamed into place if it is dropped before).
pub struct CsvFolderWriter {
    dir: PathBuf,
    topics: BTreeMap<String, TopicOut>,
}

fn write_err(path: &Path) -> impl Fn(std::io::Error) -> IoError + '_ {
    move |source| IoError::Io {
        path: path.to_path_buf(),
        source,
    }
}

impl TopicOut {
    /// Creates the (temporary) file and writes the comments and header row for `rec`'s type.
    fn open(path: &Path, rec: &Record) -> Result<Self, IoError> {
        let kind = MsgKind::of(&rec.msg);
        let mut file = AtomicFile::create(path)?;
        let mut joints = Vec::new();
        let mut arrays = [false; 3];
        let mut head = format!("# topic: {}\n# type: {}\nt_ns", rec.topic, kind.ros2_type());
        if kind != MsgKind::Twist {
            head.push_str(",stamp_ns,frame_id");
        }
        if matches!(kind, MsgKind::Odometry | MsgKind::Tf) {
            head.push_str(",child_frame_id");
        }
        if let Message::JointState(m) = &rec.msg {
            joints = m.name.clone();
            for (k, (field, v)) in [
                ("position", &m.position),
                ("velocity", &m.velocity),
                ("effort", &m.effort),
            ]
            .into_iter()
            .enumerate()
            {
                arrays[k] = !v.is_empty();
                if !v.is_empty() {
                    for j in &joints {
                        head.push_str(&format!(",{field}.{j}"));
                    }
                }
            }
        }
        for c in flat_columns(kind) {
            head.push(',');
            head.push_str(&c);
        }
        head.push('\n');
        file.write_all(head.as_bytes()).map_err(write_err(path))?;
        Ok(TopicOut {
            file,
            kind,
            joints,
            arrays,
            topic: rec.topic.clone(),
        })
    }

    /// Appends `rec` as one row (TF: one row per transform).
    fn write(&mut self, rec: &Record) -> Result<(), IoError> {
        let kind = MsgKind::of(&rec.msg);
        let out = self;
        if out.kind != kind {
            return Err(IoError::Format {
                path: out.file.target().to_path_buf(),
                what: format!(
                    "topic {} was written as {} and now gets a {}",
                    rec.topic,
                    out.kind.ros2_type(),
                    kind.ros2_type()
                ),
            });
        }
        let rows: usize = match &rec.msg {
            Message::Tf(v) => v.len(),
            _ => 1,
        };
        for k in 0..rows {
            let mut line = rec.log_time_ns.to_string();
            let (stamp, frame, child) = match &rec.msg {
                Message::Tf(v) => (
                    v[k].header.stamp_ns,
                    v[k].header.frame_id.as_str(),
                    v[k].child_frame_id.as_str(),
                ),
                Message::Odometry(m) => (
                    m.header.stamp_ns,
                    m.header.frame_id.as_str(),
                    m.child_frame_id.as_str(),
                ),
                m => (m.stamp_ns().unwrap_or(rec.log_time_ns), header_frame(m), ""),
            };
            if kind != MsgKind::Twist {
                line.push_str(&format!(",{stamp},{frame}"));
            }
            if matches!(kind, MsgKind::Odometry | MsgKind::Tf) {
                line.push_str(&format!(",{child}"));
            }
            if let Message::JointState(m) = &rec.msg {
                if m.name != out.joints {
                    return Err(IoError::Format {
                        path: out.file.target().to_path_buf(),
                        what: format!(
                            "topic {}: joint names changed from {:?} to {:?}; CSV needs fixed columns",
                            rec.topic, out.joints, m.name
                        ),
                    });
                }
                for (k, v) in [&m.position, &m.velocity, &m.effort]
                    .into_iter()
                    .enumerate()
                {
                    let want = if out.arrays[k] { out.joints.len() } else { 0 };
                    if v.len() != want {
                        return Err(IoError::Format {
                            path: out.file.target().to_path_buf(),
                            what: format!(
                                "topic {}: a JointState array has {} values for {} joints; CSV needs one per joint (or none, fixed by the first message)",
                                rec.topic,
                                v.len(),
                                out.joints.len()
                            ),
                        });
                    }
                    for x in v {
                        line.push_str(&format!(",{x}"));
                    }
                }
            }
            for x in to_flat(&rec.msg, k) {
                line.push_str(&format!(",{x}"));
            }
            line.push('\n');
            let target = out.file.target().to_path_buf();
            out.file
                .write_all(line.as_bytes())
                .map_err(write_err(&target))?;
        }
        Ok(())
    }
}

/// Writes one topic to one CSV file in the layout above (e.g. an estimate,
/// `/odometry/filtered`), atomically: the file appears on [`CsvFileWriter::finish`].
pub struct CsvFileWriter {
    path: PathBuf,
    out: Option<TopicOut>,
}

impl CsvFileWriter {
    /// Prepares `path`; the file is created at the first record (its type fixes the columns).
    pub fn create(path: &Path) -> Result<Self, IoError> {
        Ok(Self {
            path: path.to_path_buf(),
            out: None,
        })
    }

    /// Appends one record; all records must be on the first record's topic.
    pub fn write(&mut self, rec: &Record) -> Result<(), IoError> {
        match &mut self.out {
            None => {
                let mut out = TopicOut::open(&self.path, rec)?;
                out.write(rec)?;
                self.out = Some(out);
                Ok(())
            }
            Some(out) if out.topic != rec.topic => Err(IoError::Format {
                path: self.path.clone(),
                what: format!(
                    "one CSV file holds one topic: {} after {}",
                    rec.topic, out.topic
                ),
            }),
            Some(out) => out.write(rec),
        }
    }

    /// Moves the file to its name. Without any record, writes an empty file.
    pub fn finish(self) -> Result<(), IoError> {
        match self.out {
            Some(out) => out.file.commit(),
            None => crate::atomic::write_atomic(&self.path, b""),
        }
    }
}

impl CsvFolderWriter {
    /// Creates the folder if needed.
    pub fn create(dir: &Path) -> Result<Self, IoError> {
        std::fs::create_dir_all(dir).map_err(write_err(dir))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            topics: BTreeMap::new(),
        })
    }

    /// Appends one record to its topic's file.
    pub fn write(&mut self, rec: &Record) -> Result<(), IoError> {
        if !self.topics.contains_key(&rec.topic) {
            let path = self.dir.join(file_name_for_topic(&rec.topic));
            let out = TopicOut::open(&path, rec)?;
            self.topics.insert(rec.topic.clone(), out);
        }
        self.topics
            .get_mut(&rec.topic)
            .expect("inserted above")
            .write(rec)
    }

    /// Commits every topic file.
    pub fn finish(self) -> Result<(), IoError> {
        for (_, t) in self.topics {
            t.file.commit()?;
        }
        Ok(())
    }
}

fn header_frame(m: &Message) -> &str {
    match m {
        Message::Imu(x) => &x.header.frame_id,
        Message::Odometry(x) => &x.header.frame_id,
        Message::JointState(x) => &x.header.frame_id,
        Message::Twist(_) => "",
        Message::TwistStamped(x) => &x.header.frame_id,
        Message::TwistWithCovarianceStamped(x) => &x.header.frame_id,
        Message::PoseWithCovarianceStamped(x) => &x.header.frame_id,
        Message::PoseStamped(x) => &x.header.frame_id,
        Message::NavSatFix(x) => &x.header.frame_id,
        Message::Tf(v) => v.first().map(|t| t.header.frame_id.as_str()).unwrap_or(""),
    }
}

// ---------------------------------------------------------------------------------------------
// TUM trajectories

/// Writes a TUM trajectory (`t x y z qx qy qz qw`, t in seconds), atomically.
pub struct TumWriter {
    file: AtomicFile,
    /// The line being made (kept to reuse its allocation).
    line: Vec<u8>,
}

impl TumWriter {
    /// Creates `path` (visible after [`TumWriter::finish`]).
    pub fn create(path: &Path) -> Result<Self, IoError> {
        Ok(Self {
            file: AtomicFile::create(path)?,
            line: Vec::with_capacity(256),
        })
    }

    /// One pose at `t_ns`: the seconds with nine decimals (as [`reckon_core::time::Seconds`]),
    /// the values in Rust's shortest round-trip form ([`crate::float_text`]).
    pub fn write_pose(
        &mut self,
        t_ns: i64,
        p: &Vector3<f64>,
        q: &Quaternion<f64>,
    ) -> Result<(), IoError> {
        let line = &mut self.line;
        line.clear();
        push_seconds(line, t_ns);
        for v in [p.x, p.y, p.z, q.i, q.j, q.k, q.w] {
            line.push(b' ');
            crate::float_text::push_f64(line, v);
        }
        line.push(b'\n');
        self.file
            .write_all(line)
            .map_err(write_err(self.file.target()))
    }

    /// The pose of an odometry message at its header stamp.
    pub fn write_odometry(&mut self, m: &Odometry) -> Result<(), IoError> {
        self.write_pose(
            m.header.stamp_ns,
            &m.pose.pose.position,
            &m.pose.pose.orientation,
        )
    }

    /// Moves the file to its final name.
    pub fn finish(self) -> Result<(), IoError> {
        self.file.commit()
    }

    /// The written file, not yet moved into place (for a command that commits all its
    /// outputs together).
    pub fn into_uncommitted(self) -> AtomicFile {
        self.file
    }
}

/// Appends `t_ns` as [`reckon_core::time::Seconds`] writes it (`-1.000000001`).
fn push_seconds(out: &mut Vec<u8>, t_ns: i64) {
    if t_ns < 0 {
        out.push(b'-');
    }
    let a = t_ns.unsigned_abs();
    let (s, ns) = (a / 1_000_000_000, a % 1_000_000_000);
    let mut digits = [0u8; 20];
    let mut n = 0;
    let mut rest = s;
    loop {
        digits[n] = b'0' + (rest % 10) as u8;
        n += 1;
        rest /= 10;
        if rest == 0 {
            break;
        }
    }
    out.extend(digits[..n].iter().rev());
    out.push(b'.');
    let mut frac = [b'0'; 9];
    let mut rest = ns;
    for d in frac.iter_mut().rev() {
        *d = b'0' + (rest % 10) as u8;
        rest /= 10;
    }
    out.extend_from_slice(&frac);
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn seconds_text_is_the_display_of_seconds(t in any::<i64>()) {
            let mut out = Vec::new();
            push_seconds(&mut out, t);
            prop_assert_eq!(
                String::from_utf8(out).unwrap(),
                reckon_core::time::Seconds(t).to_string()
            );
        }
    }
}
