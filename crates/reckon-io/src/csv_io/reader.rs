//! Reading a CSV folder: per-file headers and type inference, rows to messages, the
//! log-time merge across files ([`CsvReader`]); also the estimate table `reckon fuse -o
//! est.csv` writes, read as the `nav_msgs/msg/Odometry` topic `/odometry/filtered`.

use super::columns::{flat_columns, flat_defaults, from_flat};
use super::parse_seconds_ns;
use crate::IoError;
use crate::cdr::MsgKind;
use crate::recording::{SkipCounts, TopicInfo};
use reckon_core::msg::{Header, Message, Record};
use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};
use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

struct CsvFile {
    path: PathBuf,
    topic: String,
    kind: MsgKind,
    lines: std::io::Lines<Box<dyn BufRead + Send>>,
    line_no: u64,
    /// Column index → role.
    roles: Vec<Role>,
    /// JointState joint names in order.
    joints: Vec<String>,
    /// TF: a row read ahead (rows with equal log time form one TFMessage).
    ahead: Option<Result<Record, IoError>>,
}

#[derive(Clone)]
enum Role {
    TimeNs,
    TimeS,
    StampNs,
    StampS,
    Frame,
    Child,
    Flat(usize),
    Joint(JointField, usize),
    /// A column of an estimate table that no field of the message holds.
    Ignored,
}

#[derive(Clone, Copy)]
enum JointField {
    Position,
    Velocity,
    Effort,
}

fn topic_from_stem(stem: &str) -> String {
    format!("/{}", stem.replace("__", "/"))
}

fn infer_kind(cols: &[String]) -> Option<MsgKind> {
    let data: Vec<&String> = cols
        .iter()
        .filter(|c| {
            !matches!(
                c.as_str(),
                "t" | "t_ns" | "stamp" | "stamp_ns" | "frame_id" | "child_frame_id"
            )
        })
        .collect();
    if !data.is_empty()
        && data.iter().all(|c| {
            c.starts_with("position.") || c.starts_with("velocity.") || c.starts_with("effort.")
        })
    {
        return Some(MsgKind::JointState);
    }
    MsgKind::ALL
        .iter()
        .filter(|k| **k != MsgKind::JointState)
        .map(|k| (*k, flat_columns(*k)))
        .filter(|(_, fc)| data.iter().all(|c| fc.contains(c)))
        .min_by_key(|(_, fc)| fc.len())
        .map(|(k, _)| k)
}

/// The columns of the estimate table `reckon fuse -o est.csv` writes (`t,x,y,z,qx,qy,qz,qw,`
/// then the rest of the state and its variances) and the `nav_msgs/msg/Odometry` field each
/// one is read into; `None`: a state the message has no field for (roll, pitch and yaw are the
/// quaternion again; the accelerations), read and left out.
const ESTIMATE_COLUMNS: [(&str, Option<&str>); 31] = [
    ("t", None),
    ("x", Some("pose.pose.position.x")),
    ("y", Some("pose.pose.position.y")),
    ("z", Some("pose.pose.position.z")),
    ("qx", Some("pose.pose.orientation.x")),
    ("qy", Some("pose.pose.orientation.y")),
    ("qz", Some("pose.pose.orientation.z")),
    ("qw", Some("pose.pose.orientation.w")),
    ("roll", None),
    ("pitch", None),
    ("yaw", None),
    ("vx", Some("twist.twist.linear.x")),
    ("vy", Some("twist.twist.linear.y")),
    ("vz", Some("twist.twist.linear.z")),
    ("vroll", Some("twist.twist.angular.x")),
    ("vpitch", Some("twist.twist.angular.y")),
    ("vyaw", Some("twist.twist.angular.z")),
    ("ax", None),
    ("ay", None),
    ("az", None),
    ("var_x", Some("pose.covariance.0")),
    ("var_y", Some("pose.covariance.7")),
    ("var_z", Some("pose.covariance.14")),
    ("var_roll", Some("pose.covariance.21")),
    ("var_pitch", Some("pose.covariance.28")),
    ("var_yaw", Some("pose.covariance.35")),
    ("var_vx", Some("twist.covariance.0")),
    ("var_vy", Some("twist.covariance.7")),
    ("var_vz", Some("twist.covariance.14")),
    ("cov_xy", None),
    ("h95_m", None),
];

/// Whether a header is an estimate table: the pose columns `t,x,y,z,qx,qy,qz,qw`, each once,
/// and only columns of [`ESTIMATE_COLUMNS`].
fn is_estimate_table(cols: &[String]) -> bool {
    let known = |c: &str| ESTIMATE_COLUMNS.iter().any(|(n, _)| *n == c);
    let once = |c: &str| cols.iter().filter(|x| x.as_str() == c).count() == 1;
    ["t", "x", "y", "z", "qx", "qy", "qz", "qw"]
        .iter()
        .all(|c| once(c))
        && cols.iter().all(|c| known(c) && once(c))
}

/// The roles of an estimate table's columns ([`ESTIMATE_COLUMNS`]).
fn estimate_roles(cols: &[String]) -> Vec<Role> {
    let flat = flat_columns(MsgKind::Odometry);
    cols.iter()
        .map(
            |c| match ESTIMATE_COLUMNS.iter().find(|(n, _)| *n == c.as_str()) {
                Some(("t", _)) => Role::TimeS,
                Some((_, Some(field))) => flat
                    .iter()
                    .position(|f| f == field)
                    .map_or(Role::Ignored, Role::Flat),
                _ => Role::Ignored,
            },
        )
        .collect()
}

/// An [`IoError::Format`] for the file at `path`.
fn format_error(path: &Path, what: String) -> IoError {
    IoError::Format {
        path: path.to_path_buf(),
        what,
    }
}

/// A CSV file's header row and the `# topic:` and `# type:` comment lines before it.
struct CsvHeader {
    /// The header row, trimmed, and its line number.
    header: String,
    line_no: u64,
    topic: Option<String>,
    type_name: Option<String>,
}

/// Reads up to the header row: the first line that is neither blank nor a `#` comment.
fn read_header(
    path: &Path,
    lines: &mut std::io::Lines<Box<dyn BufRead + Send>>,
) -> Result<CsvHeader, IoError> {
    let mut topic = None;
    let mut type_name = None;
    let mut line_no = 0u64;
    let header = loop {
        let Some(line) = lines.next() else {
            return Err(format_error(path, "empty CSV file: no header row".into()));
        };
        line_no += 1;
        let line = line.map_err(|source| IoError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let l = line.trim();
        if l.is_empty() {
            continue;
        }
        if let Some(c) = l.strip_prefix('#') {
            if let Some((k, v)) = c.split_once(':') {
                match k.trim() {
                    "topic" => topic = Some(v.trim().to_string()),
                    "type" => type_name = Some(v.trim().to_string()),
                    _ => {}
                }
            }
            continue;
        }
        break l.to_string();
    };
    Ok(CsvHeader {
        header,
        line_no,
        topic,
        type_name,
    })
}

/// The message type: from `# type:` if given, else inferred from the columns.
fn message_kind(
    path: &Path,
    type_name: Option<&str>,
    cols: &[String],
    line_no: u64,
) -> Result<MsgKind, IoError> {
    match type_name {
        Some(t) => MsgKind::from_type_name(t).ok_or_else(|| {
            format_error(
                path,
                format!("line {line_no}: unknown message type {t:?} in '# type:'"),
            )
        }),
        None => infer_kind(cols).ok_or_else(|| {
            format_error(
                path,
                format!(
                    "line {line_no}: cannot tell the message type from the columns; add a line \
                     '# type: sensor_msgs/msg/Imu' (or the type it holds)"
                ),
            )
        }),
    }
}

/// Each column's role, and for a JointState the joint names in order of first appearance;
/// a column that is not a field of `kind` is an error naming it.
fn column_roles(
    path: &Path,
    kind: MsgKind,
    cols: &[String],
    line_no: u64,
) -> Result<(Vec<Role>, Vec<String>), IoError> {
    let flat = flat_columns(kind);
    let mut roles = Vec::with_capacity(cols.len());
    let mut joints: Vec<String> = Vec::new();
    for c in cols {
        let role = match c.as_str() {
            "t_ns" => Role::TimeNs,
            "t" => Role::TimeS,
            "stamp_ns" => Role::StampNs,
            "stamp" => Role::StampS,
            "frame_id" => Role::Frame,
            "child_frame_id" => Role::Child,
            other if kind == MsgKind::JointState => {
                joint_role(other, &mut joints).ok_or_else(|| {
                    format_error(
                        path,
                        format!(
                            "line {line_no}: column {other:?} is not a JointState column \
                             (position.NAME, velocity.NAME, effort.NAME)"
                        ),
                    )
                })?
            }
            other => match flat.iter().position(|f| f == other) {
                Some(i) => Role::Flat(i),
                None => {
                    return Err(format_error(
                        path,
                        format!(
                            "line {line_no}: column {other:?} is not a field of {}",
                            kind.ros2_type()
                        ),
                    ));
                }
            },
        };
        roles.push(role);
    }
    Ok((roles, joints))
}

/// The role of JointState column `col` (`position.NAME`, `velocity.NAME` or `effort.NAME`),
/// adding NAME to `joints` when new; `None` for any other column.
fn joint_role(col: &str, joints: &mut Vec<String>) -> Option<Role> {
    let (field, name) = if let Some(n) = col.strip_prefix("position.") {
        (JointField::Position, n)
    } else if let Some(n) = col.strip_prefix("velocity.") {
        (JointField::Velocity, n)
    } else if let Some(n) = col.strip_prefix("effort.") {
        (JointField::Effort, n)
    } else {
        return None;
    };
    let j = match joints.iter().position(|x| x == name) {
        Some(j) => j,
        None => {
            joints.push(name.to_string());
            joints.len() - 1
        }
    };
    Some(Role::Joint(field, j))
}

impl CsvFile {
    fn open(path: &Path) -> Result<Self, IoError> {
        let f = File::open(path).map_err(|source| IoError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_reader(path, Box::new(BufReader::new(f)))
    }

    /// One topic's CSV text from any reader (`path` names it in messages and, without a
    /// `# topic:` line, gives the topic).
    fn from_reader(path: &Path, input: Box<dyn BufRead + Send>) -> Result<Self, IoError> {
        let mut lines = input.lines();
        let head = read_header(path, &mut lines)?;
        let line_no = head.line_no;
        let cols: Vec<String> = head
            .header
            .split(',')
            .map(|c| c.trim().to_string())
            .collect();
        let estimate = is_estimate_table(&cols)
            && head
                .type_name
                .as_deref()
                .is_none_or(|t| MsgKind::from_type_name(t) == Some(MsgKind::Odometry));
        let kind = if estimate {
            MsgKind::Odometry
        } else {
            message_kind(path, head.type_name.as_deref(), &cols, line_no)?
        };
        let topic = head.topic.unwrap_or_else(|| {
            if estimate {
                // what the table holds: the filter's output, whatever the file is called
                reckon_core::msg::topics::FILTERED.to_string()
            } else {
                topic_from_stem(
                    &path
                        .file_stem()
                        .map(|s| s.to_string_lossy().into_owned())
                        .unwrap_or_default(),
                )
            }
        });
        let (roles, joints) = if estimate {
            (estimate_roles(&cols), Vec::new())
        } else {
            column_roles(path, kind, &cols, line_no)?
        };
        if !roles
            .iter()
            .any(|r| matches!(r, Role::TimeNs | Role::TimeS))
        {
            return Err(format_error(
                path,
                format!(
                    "line {line_no}: no time column (t_ns or t) in the header {:?}",
                    head.header
                ),
            ));
        }
        Ok(Self {
            path: path.to_path_buf(),
            topic,
            kind,
            lines,
            line_no,
            roles,
            joints,
            ahead: None,
        })
    }

    fn parse_row(&self, line: &str) -> Result<Record, IoError> {
        let err = |col: usize, what: String| IoError::Format {
            path: self.path.clone(),
            what: format!("line {}, column {}: {what}", self.line_no, col + 1),
        };
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != self.roles.len() {
            return Err(err(
                cells.len().min(self.roles.len()),
                format!(
                    "{} values, the header has {}",
                    cells.len(),
                    self.roles.len()
                ),
            ));
        }
        let mut flat = flat_defaults(self.kind);
        let has_orientation = self
            .roles
            .iter()
            .any(|r| matches!(r, Role::Flat(i) if *i < 4));
        if self.kind == MsgKind::Imu && !has_orientation {
            flat[4] = -1.0; // orientation_covariance[0]: orientation not provided
        }
        let n = self.joints.len();
        let mut js = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        let mut js_seen = [false; 3];
        let (mut t, mut stamp) = (None, None);
        let (mut frame, mut child) = (String::new(), String::new());
        let num = |c: usize, s: &str| -> Result<f64, IoError> {
            s.parse::<f64>()
                .map_err(|_| err(c, format!("{s:?} is not a number")))
        };
        for (c, (role, cell)) in self.roles.iter().zip(&cells).enumerate() {
            match role {
                Role::TimeNs => {
                    t = Some(
                        cell.parse::<i64>()
                            .map_err(|_| err(c, format!("t_ns {cell:?} is not an integer")))?,
                    )
                }
                Role::TimeS => {
                    t =
                        Some(parse_seconds_ns(cell).ok_or_else(|| {
                            err(c, format!("t {cell:?} is not a time in seconds"))
                        })?)
                }
                Role::StampNs => {
                    stamp = Some(
                        cell.parse::<i64>()
                            .map_err(|_| err(c, format!("stamp_ns {cell:?} is not an integer")))?,
                    )
                }
                Role::StampS => {
                    stamp = Some(parse_seconds_ns(cell).ok_or_else(|| {
                        err(c, format!("stamp {cell:?} is not a time in seconds"))
                    })?)
                }
                Role::Frame => frame = cell.to_string(),
                Role::Child => child = cell.to_string(),
                Role::Flat(i) => flat[*i] = num(c, cell)?,
                Role::Joint(field, j) => {
                    let k = *field as usize;
                    js[k][*j] = num(c, cell)?;
                    js_seen[k] = true;
                }
                Role::Ignored => {
                    num(c, cell)?;
                }
            }
        }
        let t = t.expect("time column checked at open");
        let header = Header {
            stamp_ns: stamp.unwrap_or(t),
            frame_id: frame,
        };
        let mut msg = from_flat(self.kind, header, child, &flat);
        if let Message::JointState(m) = &mut msg {
            m.name = self.joints.clone();
            let [p, v, e] = js;
            m.position = if js_seen[0] { p } else { Vec::new() };
            m.velocity = if js_seen[1] { v } else { Vec::new() };
            m.effort = if js_seen[2] { e } else { Vec::new() };
        }
        Ok(Record {
            topic: self.topic.clone(),
            log_time_ns: t,
            msg,
        })
    }

    fn next_record(&mut self) -> Option<Result<Record, IoError>> {
        let first = match self.ahead.take() {
            Some(r) => r,
            None => self.next_row()?,
        };
        if self.kind != MsgKind::Tf {
            return Some(first);
        }
        let Ok(mut rec) = first else {
            return Some(first);
        };
        // Merge following rows with the same log time into one TFMessage.
        while let Some(next) = self.next_row() {
            match next {
                Ok(n) if n.log_time_ns == rec.log_time_ns => {
                    if let (Message::Tf(a), Message::Tf(b)) = (&mut rec.msg, n.msg) {
                        a.extend(b);
                    }
                }
                other => {
                    self.ahead = Some(other);
                    break;
                }
            }
        }
        Some(Ok(rec))
    }

    fn next_row(&mut self) -> Option<Result<Record, IoError>> {
        loop {
            let line = match self.lines.next()? {
                Ok(l) => l,
                Err(source) => {
                    return Some(Err(IoError::Io {
                        path: self.path.clone(),
                        source,
                    }));
                }
            };
            self.line_no += 1;
            let l = line.trim();
            if l.is_empty() || l.starts_with('#') {
                continue;
            }
            return Some(self.parse_row(l));
        }
    }
}

/// Streaming reader of a CSV folder (or a single CSV file), merged by log time.
pub struct CsvReader {
    files: Vec<CsvFile>,
    heap: BinaryHeap<Reverse<(i64, usize)>>,
    next: Vec<Option<Result<Record, IoError>>>,
    topics: Vec<TopicInfo>,
    skipped: SkipCounts,
    failed: bool,
}

impl CsvReader {
    /// Opens every `*.csv` in `path` (a folder), or the single file `path`.
    pub fn open(path: &Path) -> Result<Self, IoError> {
        if !path.is_dir() {
            let f = File::open(path).map_err(|source| IoError::Io {
                path: path.to_path_buf(),
                source,
            })?;
            return Self::from_file(path, f);
        }
        let entries = std::fs::read_dir(path)
            .map_err(|source| IoError::Io {
                path: path.to_path_buf(),
                source,
            })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        Self::from_entries(path, entries)
    }

    /// The single CSV file `path`, already open as `file`.
    pub fn from_file(path: &Path, file: File) -> Result<Self, IoError> {
        Self::from_files(vec![CsvFile::from_reader(
            path,
            Box::new(BufReader::new(file)),
        )?])
    }

    /// The `*.csv` files among `entries`, the listing of the folder `path`, in name order.
    pub fn from_entries(path: &Path, entries: Vec<PathBuf>) -> Result<Self, IoError> {
        let mut paths: Vec<PathBuf> = entries
            .into_iter()
            .filter(|p| p.extension().is_some_and(|e| e == "csv"))
            .collect();
        paths.sort();
        if paths.is_empty() {
            return Err(IoError::Format {
                path: path.to_path_buf(),
                what: "folder has no .csv files".into(),
            });
        }
        let files = paths
            .iter()
            .map(|p| CsvFile::open(p))
            .collect::<Result<Vec<_>, _>>()?;
        Self::from_files(files)
    }

    /// A CSV recording held in memory: `(file name, contents)` per topic, as the files of a
    /// folder would be (for tests and fuzzing without a filesystem).
    pub fn from_bytes(files: Vec<(PathBuf, Vec<u8>)>) -> Result<Self, IoError> {
        let files = files
            .into_iter()
            .map(|(p, b)| {
                CsvFile::from_reader(
                    &p,
                    Box::new(std::io::Cursor::new(b)) as Box<dyn BufRead + Send>,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        Self::from_files(files)
    }

    fn from_files(list: Vec<CsvFile>) -> Result<Self, IoError> {
        let mut files = Vec::new();
        let mut topics: BTreeMap<String, TopicInfo> = BTreeMap::new();
        for f in list {
            let p = &f.path;
            if let Some(prev) = topics.get(&f.topic) {
                return Err(IoError::Format {
                    path: p.clone(),
                    what: format!(
                        "topic {} is also in another file (as {}): one file per topic",
                        f.topic, prev.type_name
                    ),
                });
            }
            topics.insert(
                f.topic.clone(),
                TopicInfo {
                    topic: f.topic.clone(),
                    type_name: f.kind.ros2_type().to_string(),
                    message_count: None,
                },
            );
            files.push(f);
        }
        let mut me = Self {
            next: (0..files.len()).map(|_| None).collect(),
            files,
            heap: BinaryHeap::new(),
            topics: topics.into_values().collect(),
            skipped: SkipCounts::default(),
            failed: false,
        };
        for i in 0..me.files.len() {
            me.fill(i, i64::MIN);
            if let Some(Err(_)) = &me.next[i]
                && let Some(Err(e)) = me.next[i].take()
            {
                return Err(e);
            }
        }
        Ok(me)
    }

    /// Reads file `i`'s next record; an error is queued right after `prev` (the log time of the
    /// record just delivered from that file), so every good row before it is delivered first.
    fn fill(&mut self, i: usize, prev: i64) {
        match self.files[i].next_record() {
            Some(Ok(r)) => {
                self.heap.push(Reverse((r.log_time_ns, i)));
                self.next[i] = Some(Ok(r));
            }
            Some(Err(e)) => {
                self.heap.push(Reverse((prev, i)));
                self.next[i] = Some(Err(e));
            }
            None => {}
        }
    }

    /// Topics (one per file).
    pub fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    /// Always empty: every row of a known type is used.
    pub fn skipped(&self) -> &SkipCounts {
        &self.skipped
    }
}

impl Iterator for CsvReader {
    type Item = Result<Record, IoError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let Reverse((_, i)) = self.heap.pop()?;
        match self.next[i].take()? {
            Ok(rec) => {
                self.fill(i, rec.log_time_ns);
                Some(Ok(rec))
            }
            Err(e) => {
                self.failed = true;
                Some(Err(e))
            }
        }
    }
}
