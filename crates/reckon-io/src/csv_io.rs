//! CSV recordings: a folder with one `.csv` file per topic, read and written.
//!
//! # Layout (also in `docs/formats.md`)
//!
//! - One file per topic. The first lines may be comments `# topic: /odometry/wheel` and
//!   `# type: nav_msgs/msg/Odometry`. Without `# topic:`, the topic is `/` + the file stem with
//!   `__` turned into `/` (`odometry__wheel.csv` → `/odometry/wheel`). Without `# type:`, the
//!   type is the one whose columns (below) include every column of the file, with the fewest
//!   columns (so `linear.x,angular.z` is a `geometry_msgs/msg/Twist`).
//! - Then a header row of column names, then one message per row. Separator `,`, no quoting
//!   (frame names must not contain commas), surrounding spaces ignored, blank lines and further
//!   `#` lines skipped.
//! - Time: `t_ns` (integer nanoseconds) or `t` (decimal seconds, parsed exactly to the
//!   nanosecond) is the log time and is required; `stamp_ns` / `stamp` is the header stamp
//!   (default: the log time); `frame_id` and `child_frame_id` are strings (default empty).
//! - Every other column is a ROS field path with dots, arrays indexed by position, covariances
//!   row-major (`pose.covariance.7` is row 1, column 1). Missing columns take the ROS defaults:
//!   0, quaternion w = 1; an Imu file without `orientation.*` columns gets
//!   `orientation_covariance.0 = -1` ("no orientation", the ROS convention).
//!
//! | type | columns besides time and frames |
//! |---|---|
//! | `sensor_msgs/msg/Imu` | `orientation.{x,y,z,w}`, `orientation_covariance.{0..8}`, `angular_velocity.{x,y,z}`, `angular_velocity_covariance.{0..8}`, `linear_acceleration.{x,y,z}`, `linear_acceleration_covariance.{0..8}` |
//! | `nav_msgs/msg/Odometry` | `pose.pose.position.{x,y,z}`, `pose.pose.orientation.{x,y,z,w}`, `pose.covariance.{0..35}`, `twist.twist.linear.{x,y,z}`, `twist.twist.angular.{x,y,z}`, `twist.covariance.{0..35}` |
//! | `sensor_msgs/msg/JointState` | `position.NAME`, `velocity.NAME`, `effort.NAME` per joint (joint order = first appearance) |
//! | `geometry_msgs/msg/Twist` | `linear.{x,y,z}`, `angular.{x,y,z}` |
//! | `geometry_msgs/msg/TwistStamped` | `twist.linear.{x,y,z}`, `twist.angular.{x,y,z}` |
//! | `geometry_msgs/msg/TwistWithCovarianceStamped` | `twist.twist.linear.*`, `twist.twist.angular.*`, `twist.covariance.{0..35}` |
//! | `geometry_msgs/msg/PoseWithCovarianceStamped` | `pose.pose.position.*`, `pose.pose.orientation.*`, `pose.covariance.{0..35}` |
//! | `geometry_msgs/msg/PoseStamped` | `pose.position.{x,y,z}`, `pose.orientation.{x,y,z,w}` |
//! | `sensor_msgs/msg/NavSatFix` | `status.status`, `status.service`, `latitude`, `longitude`, `altitude`, `position_covariance.{0..8}`, `position_covariance_type` |
//! | `tf2_msgs/msg/TFMessage` | one transform per row: `transform.translation.{x,y,z}`, `transform.rotation.{x,y,z,w}` (with `frame_id` = parent, `child_frame_id` = child) |
//!
//! Files are streamed line by line and merged by log time, so memory does not grow with the
//! recording. A value that does not parse is an error naming the file, line and column.
//! [`CsvFolderWriter`] writes this layout (all columns), atomically per file.

use crate::IoError;
use crate::atomic::AtomicFile;
use crate::cdr::MsgKind;
use crate::recording::{SkipCounts, TopicInfo};
use nalgebra::{Matrix3, Matrix6, Quaternion, Vector3};
use reckon_core::msg::{
    Header, Imu, JointState, Message, NavSatFix, Odometry, Pose, PoseStamped, PoseWithCovariance,
    PoseWithCovarianceStamped, Record, TransformStamped, Twist, TwistStamped, TwistWithCovariance,
    TwistWithCovarianceStamped,
};
use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};
use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------------------------------------
// Flat column layout per type

fn xyz(prefix: &str, out: &mut Vec<String>) {
    for c in ["x", "y", "z"] {
        out.push(format!("{prefix}.{c}"));
    }
}
fn xyzw(prefix: &str, out: &mut Vec<String>) {
    for c in ["x", "y", "z", "w"] {
        out.push(format!("{prefix}.{c}"));
    }
}
fn idx(prefix: &str, n: usize, out: &mut Vec<String>) {
    for i in 0..n {
        out.push(format!("{prefix}.{i}"));
    }
}

/// The numeric columns of a fixed-layout type, in write order (JointState: none, it is dynamic).
pub fn flat_columns(kind: MsgKind) -> Vec<String> {
    let mut c = Vec::new();
    match kind {
        MsgKind::Imu => {
            xyzw("orientation", &mut c);
            idx("orientation_covariance", 9, &mut c);
            xyz("angular_velocity", &mut c);
            idx("angular_velocity_covariance", 9, &mut c);
            xyz("linear_acceleration", &mut c);
            idx("linear_acceleration_covariance", 9, &mut c);
        }
        MsgKind::Odometry => {
            xyz("pose.pose.position", &mut c);
            xyzw("pose.pose.orientation", &mut c);
            idx("pose.covariance", 36, &mut c);
            xyz("twist.twist.linear", &mut c);
            xyz("twist.twist.angular", &mut c);
            idx("twist.covariance", 36, &mut c);
        }
        MsgKind::JointState => {}
        MsgKind::Twist => {
            xyz("linear", &mut c);
            xyz("angular", &mut c);
        }
        MsgKind::TwistStamped => {
            xyz("twist.linear", &mut c);
            xyz("twist.angular", &mut c);
        }
        MsgKind::TwistWithCovarianceStamped => {
            xyz("twist.twist.linear", &mut c);
            xyz("twist.twist.angular", &mut c);
            idx("twist.covariance", 36, &mut c);
        }
        MsgKind::PoseWithCovarianceStamped => {
            xyz("pose.pose.position", &mut c);
            xyzw("pose.pose.orientation", &mut c);
            idx("pose.covariance", 36, &mut c);
        }
        MsgKind::PoseStamped => {
            xyz("pose.position", &mut c);
            xyzw("pose.orientation", &mut c);
        }
        MsgKind::NavSatFix => {
            c.push("status.status".into());
            c.push("status.service".into());
            c.push("latitude".into());
            c.push("longitude".into());
            c.push("altitude".into());
            idx("position_covariance", 9, &mut c);
            c.push("position_covariance_type".into());
        }
        MsgKind::Tf => {
            xyz("transform.translation", &mut c);
            xyzw("transform.rotation", &mut c);
        }
    }
    c
}

/// Defaults of the flat columns (0, quaternion w = 1).
fn flat_defaults(kind: MsgKind) -> Vec<f64> {
    flat_columns(kind)
        .iter()
        .map(|n| {
            if n.ends_with("orientation.w") || n.ends_with("rotation.w") {
                1.0
            } else {
                0.0
            }
        })
        .collect()
}

fn push_v3(v: &Vector3<f64>, o: &mut Vec<f64>) {
    o.extend_from_slice(&[v.x, v.y, v.z]);
}
fn push_q(q: &Quaternion<f64>, o: &mut Vec<f64>) {
    o.extend_from_slice(&[q.i, q.j, q.k, q.w]);
}
fn push_m3(m: &Matrix3<f64>, o: &mut Vec<f64>) {
    for i in 0..3 {
        for j in 0..3 {
            o.push(m[(i, j)]);
        }
    }
}
fn push_m6(m: &Matrix6<f64>, o: &mut Vec<f64>) {
    for i in 0..6 {
        for j in 0..6 {
            o.push(m[(i, j)]);
        }
    }
}

/// Flat values of a fixed-layout message in [`flat_columns`] order; for TF, of one transform.
fn to_flat(msg: &Message, tf_index: usize) -> Vec<f64> {
    let mut o = Vec::with_capacity(96);
    match msg {
        Message::Imu(m) => {
            push_q(&m.orientation, &mut o);
            push_m3(&m.orientation_covariance, &mut o);
            push_v3(&m.angular_velocity, &mut o);
            push_m3(&m.angular_velocity_covariance, &mut o);
            push_v3(&m.linear_acceleration, &mut o);
            push_m3(&m.linear_acceleration_covariance, &mut o);
        }
        Message::Odometry(m) => {
            push_v3(&m.pose.pose.position, &mut o);
            push_q(&m.pose.pose.orientation, &mut o);
            push_m6(&m.pose.covariance, &mut o);
            push_v3(&m.twist.twist.linear, &mut o);
            push_v3(&m.twist.twist.angular, &mut o);
            push_m6(&m.twist.covariance, &mut o);
        }
        Message::JointState(_) => {}
        Message::Twist(t) => {
            push_v3(&t.linear, &mut o);
            push_v3(&t.angular, &mut o);
        }
        Message::TwistStamped(m) => {
            push_v3(&m.twist.linear, &mut o);
            push_v3(&m.twist.angular, &mut o);
        }
        Message::TwistWithCovarianceStamped(m) => {
            push_v3(&m.twist.twist.linear, &mut o);
            push_v3(&m.twist.twist.angular, &mut o);
            push_m6(&m.twist.covariance, &mut o);
        }
        Message::PoseWithCovarianceStamped(m) => {
            push_v3(&m.pose.pose.position, &mut o);
            push_q(&m.pose.pose.orientation, &mut o);
            push_m6(&m.pose.covariance, &mut o);
        }
        Message::PoseStamped(m) => {
            push_v3(&m.pose.position, &mut o);
            push_q(&m.pose.orientation, &mut o);
        }
        Message::NavSatFix(m) => {
            o.push(m.status as f64);
            o.push(m.service as f64);
            o.extend_from_slice(&[m.latitude, m.longitude, m.altitude]);
            push_m3(&m.position_covariance, &mut o);
            o.push(m.position_covariance_type as f64);
        }
        Message::Tf(v) => {
            if let Some(t) = v.get(tf_index) {
                push_v3(&t.translation, &mut o);
                push_q(&t.rotation, &mut o);
            }
        }
    }
    o
}

struct Flat<'a>(&'a [f64], usize);
impl Flat<'_> {
    fn f(&mut self) -> f64 {
        let v = self.0[self.1];
        self.1 += 1;
        v
    }
    fn v3(&mut self) -> Vector3<f64> {
        Vector3::new(self.f(), self.f(), self.f())
    }
    fn q(&mut self) -> Quaternion<f64> {
        let (x, y, z, w) = (self.f(), self.f(), self.f(), self.f());
        Quaternion::new(w, x, y, z)
    }
    fn m3(&mut self) -> Matrix3<f64> {
        let mut m = Matrix3::zeros();
        for i in 0..3 {
            for j in 0..3 {
                m[(i, j)] = self.f();
            }
        }
        m
    }
    fn m6(&mut self) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        for i in 0..6 {
            for j in 0..6 {
                m[(i, j)] = self.f();
            }
        }
        m
    }
}

fn from_flat(kind: MsgKind, header: Header, child: String, v: &[f64]) -> Message {
    let mut f = Flat(v, 0);
    match kind {
        MsgKind::Imu => Message::Imu(Imu {
            header,
            orientation: f.q(),
            orientation_covariance: f.m3(),
            angular_velocity: f.v3(),
            angular_velocity_covariance: f.m3(),
            linear_acceleration: f.v3(),
            linear_acceleration_covariance: f.m3(),
        }),
        MsgKind::Odometry => Message::Odometry(Odometry {
            header,
            child_frame_id: child,
            pose: PoseWithCovariance {
                pose: Pose {
                    position: f.v3(),
                    orientation: f.q(),
                },
                covariance: f.m6(),
            },
            twist: TwistWithCovariance {
                twist: Twist {
                    linear: f.v3(),
                    angular: f.v3(),
                },
                covariance: f.m6(),
            },
        }),
        MsgKind::JointState => Message::JointState(JointState {
            header,
            ..Default::default()
        }),
        MsgKind::Twist => Message::Twist(Twist {
            linear: f.v3(),
            angular: f.v3(),
        }),
        MsgKind::TwistStamped => Message::TwistStamped(TwistStamped {
            header,
            twist: Twist {
                linear: f.v3(),
                angular: f.v3(),
            },
        }),
        MsgKind::TwistWithCovarianceStamped => {
            Message::TwistWithCovarianceStamped(TwistWithCovarianceStamped {
                header,
                twist: TwistWithCovariance {
                    twist: Twist {
                        linear: f.v3(),
                        angular: f.v3(),
                    },
                    covariance: f.m6(),
                },
            })
        }
        MsgKind::PoseWithCovarianceStamped => {
            Message::PoseWithCovarianceStamped(PoseWithCovarianceStamped {
                header,
                pose: PoseWithCovariance {
                    pose: Pose {
                        position: f.v3(),
                        orientation: f.q(),
                    },
                    covariance: f.m6(),
                },
            })
        }
        MsgKind::PoseStamped => Message::PoseStamped(PoseStamped {
            header,
            pose: Pose {
                position: f.v3(),
                orientation: f.q(),
            },
        }),
        MsgKind::NavSatFix => Message::NavSatFix(NavSatFix {
            header,
            status: f.f() as i8,
            service: f.f() as u16,
            latitude: f.f(),
            longitude: f.f(),
            altitude: f.f(),
            position_covariance: f.m3(),
            position_covariance_type: f.f() as u8,
        }),
        MsgKind::Tf => Message::Tf(vec![TransformStamped {
            header,
            child_frame_id: child,
            translation: f.v3(),
            rotation: f.q(),
        }]),
    }
}

// ---------------------------------------------------------------------------------------------
// Time parsing and formatting

/// Parses decimal seconds (`-12.5`, `1700000000.123456789`, `3e-3`) to nanoseconds, exactly
/// for plain decimals (digits past the 9th decimal are rounded half away from zero).
pub fn parse_seconds_ns(s: &str) -> Option<i64> {
    let s = s.trim();
    if s.contains(['e', 'E']) {
        let v: f64 = s.parse().ok()?;
        if !v.is_finite() || v.abs() > 9.2e9 {
            return None;
        }
        return Some(reckon_core::time::s_to_ns(v));
    }
    let (neg, body) = match s.strip_prefix('-') {
        Some(b) => (true, b),
        None => (false, s.strip_prefix('+').unwrap_or(s)),
    };
    let (int, frac) = body.split_once('.').unwrap_or((body, ""));
    if (int.is_empty() && frac.is_empty())
        || !int.bytes().all(|b| b.is_ascii_digit())
        || !frac.bytes().all(|b| b.is_ascii_digit())
    {
        return None;
    }
    let sec: i64 = if int.is_empty() { 0 } else { int.parse().ok()? };
    let mut ns: i64 = 0;
    for (k, b) in frac.bytes().take(9).enumerate() {
        ns += i64::from(b - b'0') * 10i64.pow(8 - k as u32);
    }
    if frac.len() > 9 && frac.as_bytes()[9] >= b'5' {
        ns += 1;
    }
    let total = sec
        .checked_mul(reckon_core::time::NS_PER_S)?
        .checked_add(ns)?;
    Some(if neg { -total } else { total })
}

/// Formats nanoseconds as exact decimal seconds with 9 decimals.
pub fn format_seconds(ns: i64) -> String {
    let sign = if ns < 0 { "-" } else { "" };
    let a = ns.unsigned_abs();
    let per_s = reckon_core::time::NS_PER_S.unsigned_abs();
    format!("{sign}{}.{:09}", a / per_s, a % per_s)
}

// ---------------------------------------------------------------------------------------------
// Reader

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
        let io = |source| IoError::Io {
            path: path.to_path_buf(),
            source,
        };
        let fmt = |what: String| IoError::Format {
            path: path.to_path_buf(),
            what,
        };
        let mut lines = input.lines();
        let mut topic = None;
        let mut type_name = None;
        let mut line_no = 0u64;
        let header = loop {
            let Some(line) = lines.next() else {
                return Err(fmt("empty CSV file: no header row".into()));
            };
            line_no += 1;
            let line = line.map_err(io)?;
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
        let cols: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
        let kind = match &type_name {
            Some(t) => MsgKind::from_type_name(t).ok_or_else(|| {
                fmt(format!(
                    "line {line_no}: unknown message type {t:?} in '# type:'"
                ))
            })?,
            None => infer_kind(&cols).ok_or_else(|| {
                fmt(format!(
                    "line {line_no}: cannot tell the message type from the columns; add a line \
                     '# type: sensor_msgs/msg/Imu' (or the type it holds)"
                ))
            })?,
        };
        let topic = topic.unwrap_or_else(|| {
            topic_from_stem(
                &path
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default(),
            )
        });
        let flat = flat_columns(kind);
        let mut roles = Vec::with_capacity(cols.len());
        let mut joints: Vec<String> = Vec::new();
        let mut has_time = false;
        for c in &cols {
            let role = match c.as_str() {
                "t_ns" => {
                    has_time = true;
                    Role::TimeNs
                }
                "t" => {
                    has_time = true;
                    Role::TimeS
                }
                "stamp_ns" => Role::StampNs,
                "stamp" => Role::StampS,
                "frame_id" => Role::Frame,
                "child_frame_id" => Role::Child,
                other => {
                    if kind == MsgKind::JointState {
                        let (field, name) = if let Some(n) = other.strip_prefix("position.") {
                            (JointField::Position, n)
                        } else if let Some(n) = other.strip_prefix("velocity.") {
                            (JointField::Velocity, n)
                        } else if let Some(n) = other.strip_prefix("effort.") {
                            (JointField::Effort, n)
                        } else {
                            return Err(fmt(format!(
                                "line {line_no}: column {other:?} is not a JointState column \
                                 (position.NAME, velocity.NAME, effort.NAME)"
                            )));
                        };
                        let j = match joints.iter().position(|x| x == name) {
                            Some(j) => j,
                            None => {
                                joints.push(name.to_string());
                                joints.len() - 1
                            }
                        };
                        Role::Joint(field, j)
                    } else {
                        match flat.iter().position(|f| f == other) {
                            Some(i) => Role::Flat(i),
                            None => {
                                return Err(fmt(format!(
                                    "line {line_no}: column {other:?} is not a field of {}",
                                    kind.ros2_type()
                                )));
                            }
                        }
                    }
                }
            };
            roles.push(role);
        }
        if !has_time {
            return Err(fmt(format!(
                "line {line_no}: no time column (t_ns or t) in the header {header:?}"
            )));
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
        let paths: Vec<PathBuf> = if path.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(path)
                .map_err(|source| IoError::Io {
                    path: path.to_path_buf(),
                    source,
                })?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|e| e == "csv"))
                .collect();
            v.sort();
            v
        } else {
            vec![path.to_path_buf()]
        };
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

// ---------------------------------------------------------------------------------------------
// Writer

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
}

impl TumWriter {
    /// Creates `path` (visible after [`TumWriter::finish`]).
    pub fn create(path: &Path) -> Result<Self, IoError> {
        Ok(Self {
            file: AtomicFile::create(path)?,
        })
    }

    /// One pose at `t_ns`.
    pub fn write_pose(
        &mut self,
        t_ns: i64,
        p: &Vector3<f64>,
        q: &Quaternion<f64>,
    ) -> Result<(), IoError> {
        let line = format!(
            "{} {} {} {} {} {} {} {}\n",
            format_seconds(t_ns),
            p.x,
            p.y,
            p.z,
            q.i,
            q.j,
            q.k,
            q.w
        );
        let target = self.file.target().to_path_buf();
        self.file
            .write_all(line.as_bytes())
            .map_err(write_err(&target))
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::sample_records;

    fn tmpdir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("reckon-io-csv-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// Issue 17: a CSV recording read from bytes in memory, as a fuzz target reads it.
    #[test]
    fn issue17_reads_from_bytes() {
        let files = vec![(
            PathBuf::from("imu.csv"),
            b"t,angular_velocity.z\n0.5,0.1\n0.75,0.2\n".to_vec(),
        )];
        let r = CsvReader::from_bytes(files).unwrap();
        let t: Vec<i64> = r.map(|r| r.unwrap().log_time_ns).collect();
        assert_eq!(t, vec![500_000_000, 750_000_000]);
        let bad = vec![(
            PathBuf::from("x.csv"),
            b"t,angular_velocity.z\n0.5,zero\n".to_vec(),
        )];
        let e = match CsvReader::from_bytes(bad) {
            Err(e) => e,
            Ok(mut r) => r.find_map(|r| r.err()).unwrap(),
        };
        assert!(e.to_string().contains("x.csv"), "{e}");
    }

    #[test]
    fn seconds_parse_exactly() {
        assert_eq!(
            parse_seconds_ns("1700000000.123456789"),
            Some(1_700_000_000_123_456_789)
        );
        assert_eq!(parse_seconds_ns("-1.5"), Some(-1_500_000_000));
        assert_eq!(parse_seconds_ns(".25"), Some(250_000_000));
        assert_eq!(parse_seconds_ns("2"), Some(2_000_000_000));
        assert_eq!(parse_seconds_ns("0.0000000015"), Some(2));
        assert_eq!(parse_seconds_ns("3e-3"), Some(3_000_000));
        assert_eq!(parse_seconds_ns("1.2.3"), None);
        assert_eq!(parse_seconds_ns("abc"), None);
        assert_eq!(parse_seconds_ns(""), None);
        assert_eq!(format_seconds(-1_500_000_000), "-1.500000000");
        assert_eq!(
            format_seconds(1_700_000_000_000_000_001),
            "1700000000.000000001"
        );
    }

    #[test]
    fn folder_round_trip_every_type() {
        let d = tmpdir("rt");
        let mut recs = sample_records();
        // CSV holds one value per joint (or none) per array: the sample's 1 effort for 3 joints
        // cannot be written.
        {
            let mut w = CsvFolderWriter::create(&d).unwrap();
            let js = recs
                .iter()
                .find(|r| matches!(r.msg, Message::JointState(_)))
                .unwrap();
            let e = w.write(js).unwrap_err().to_string();
            assert!(e.contains("1 values for 3 joints"), "{e}");
        }
        assert_eq!(
            std::fs::read_dir(&d).unwrap().count(),
            0,
            "dropped writer left files"
        );
        for r in &mut recs {
            if let Message::JointState(m) = &mut r.msg {
                m.effort.clear();
            }
        }
        let mut w = CsvFolderWriter::create(&d).unwrap();
        for r in &recs {
            w.write(r).unwrap();
        }
        w.finish().unwrap();
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), recs.len());
        let back: Vec<Record> = CsvReader::open(&d)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(back.len(), recs.len());
        for (a, b) in recs.iter().zip(&back) {
            // Twist has no header; everything else must come back bit-exact (NaN as NaN).
            assert_eq!(format!("{a:?}"), format!("{b:?}"), "{}", a.topic);
        }
    }

    #[test]
    fn hand_written_imu_file_with_defaults() {
        let d = tmpdir("hand");
        std::fs::write(
            d.join("imu.csv"),
            "t,angular_velocity.z,linear_acceleration.x\n0.5,0.1,9.8\n\n# comment\n1.0,0.2,9.7\n",
        )
        .unwrap();
        std::fs::write(
            d.join("odometry__wheel.csv"),
            "t_ns,frame_id,child_frame_id,twist.twist.linear.x\n750000000,odom,base_link,1.5\n",
        )
        .unwrap();
        let r = CsvReader::open(&d).unwrap();
        let topics: Vec<_> = r
            .topics()
            .iter()
            .map(|t| (t.topic.clone(), t.type_name.clone()))
            .collect();
        assert_eq!(
            topics,
            vec![
                ("/imu".to_string(), "sensor_msgs/msg/Imu".to_string()),
                (
                    "/odometry/wheel".to_string(),
                    "geometry_msgs/msg/TwistWithCovarianceStamped".to_string()
                ),
            ]
        );
        let recs: Vec<Record> = r.collect::<Result<_, _>>().unwrap();
        let times: Vec<i64> = recs.iter().map(|r| r.log_time_ns).collect();
        assert_eq!(times, vec![500_000_000, 750_000_000, 1_000_000_000]);
        let Message::Imu(m) = &recs[0].msg else {
            panic!()
        };
        assert_eq!(m.angular_velocity.z, 0.1);
        assert_eq!(m.orientation, Quaternion::identity());
        assert_eq!(m.orientation_covariance[(0, 0)], -1.0);
        assert_eq!(m.header.stamp_ns, 500_000_000);
    }

    #[test]
    fn bad_cells_name_line_and_column() {
        let d = tmpdir("bad");
        let p = d.join("imu.csv");
        std::fs::write(&p, "t,angular_velocity.z\n0.5,0.1\n0.6,zero\n").unwrap();
        let r: Vec<_> = CsvReader::open(&p).unwrap().collect();
        assert!(r[0].is_ok(), "{:?}", r[0]);
        let e = r[1].as_ref().unwrap_err().to_string();
        assert!(
            e.contains("line 3, column 2") && e.contains("zero") && e.contains("imu.csv"),
            "{e}"
        );
        std::fs::write(&p, "t,bogus.x\n0.5,0.1\n").unwrap();
        let e = CsvReader::open(&p).err().unwrap().to_string();
        assert!(e.contains("cannot tell the message type"), "{e}");
        std::fs::write(&p, "# type: sensor_msgs/msg/Imu\nangular_velocity.z\n0.1\n").unwrap();
        let e = CsvReader::open(&p).err().unwrap().to_string();
        assert!(e.contains("no time column"), "{e}");
        std::fs::write(&p, "").unwrap();
        let e = CsvReader::open(&p).err().unwrap().to_string();
        assert!(e.contains("empty CSV"), "{e}");
    }

    #[test]
    fn single_file_estimate_round_trip() {
        let d = tmpdir("single");
        let p = d.join("estimate.csv");
        let recs: Vec<Record> = crate::fixtures::synthetic_drive(0.2, 1.0, 50.0)
            .filter(|r| matches!(r.msg, Message::Odometry(_)))
            .map(|mut r| {
                r.topic = "/odometry/filtered".into();
                r
            })
            .collect();
        assert_eq!(recs.len(), 10);
        let mut w = CsvFileWriter::create(&p).unwrap();
        for r in &recs {
            w.write(r).unwrap();
        }
        let mut other = recs[0].clone();
        other.topic = "/x".into();
        assert!(w.write(&other).is_err());
        assert!(!p.exists());
        w.finish().unwrap();
        let back: Vec<Record> = crate::open_recording(&p)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(format!("{recs:?}"), format!("{back:?}"));
    }

    #[test]
    fn tum_writer_exact_time() {
        let d = tmpdir("tum");
        let p = d.join("est.tum");
        let mut w = TumWriter::create(&p).unwrap();
        w.write_pose(
            1_700_000_000_000_000_001,
            &Vector3::new(1.0, -2.5, 0.0),
            &Quaternion::new(1.0, 0.0, 0.0, 0.0),
        )
        .unwrap();
        assert!(!p.exists());
        w.finish().unwrap();
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            "1700000000.000000001 1 -2.5 0 0 0 0 1\n"
        );
    }
}
