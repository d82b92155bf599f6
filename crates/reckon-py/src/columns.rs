//! `reckon.read`: a recording into numpy, one table of columns per topic.
//!
//! The recording is read by `reckon-io` (every format `reckon info` reads) with the GIL
//! released; each topic's messages are flattened into one column per field (ROS field paths,
//! `pose.pose.` folded to `pose.`), preallocated from the container's message counts where it
//! lists them, and handed to numpy without a copy. Every topic gets `log_time` and `stamp`
//! (int64 ns; `stamp` is the header stamp, or the log time for a type without header).

use nalgebra::{Matrix3, Matrix6, Quaternion, Vector3};
use reckon_core::msg::{Message, Record};
use std::collections::{BTreeMap, HashMap};

/// One column of float values; `shape` is the shape of one row's value (`[]`, `[3, 3]`, …).
pub struct FloatCol {
    pub name: String,
    pub shape: Vec<usize>,
    pub data: Vec<f64>,
}

/// One column of integers (stamps, NavSatFix status fields).
pub struct IntCol {
    pub name: String,
    pub data: Vec<i64>,
}

/// The columns of one topic.
pub struct Table {
    pub rows: usize,
    pub ints: Vec<IntCol>,
    pub floats: Vec<FloatCol>,
    /// String columns (TF frame names only).
    pub strings: Vec<(String, Vec<String>)>,
    /// JointState: joint name → column index in `floats` of its position (velocity and effort
    /// follow in the next two columns).
    joints: HashMap<String, usize>,
}

const S: &[usize] = &[];
const M3: &[usize] = &[3, 3];
const M6: &[usize] = &[6, 6];

fn xyz(prefix: &str) -> Vec<(String, &'static [usize])> {
    ["x", "y", "z"]
        .iter()
        .map(|c| (format!("{prefix}.{c}"), S))
        .collect()
}

fn xyzw(prefix: &str) -> Vec<(String, &'static [usize])> {
    ["x", "y", "z", "w"]
        .iter()
        .map(|c| (format!("{prefix}.{c}"), S))
        .collect()
}

fn one(name: &str, shape: &'static [usize]) -> Vec<(String, &'static [usize])> {
    vec![(name.to_string(), shape)]
}

/// The float columns of a message type, in the order [`flatten`] writes them.
fn schema(m: &Message) -> (Vec<&'static str>, Vec<(String, &'static [usize])>) {
    let mut ints = vec!["log_time", "stamp"];
    let f = match m {
        Message::Imu(_) => [
            xyzw("orientation"),
            one("orientation_covariance", M3),
            xyz("angular_velocity"),
            one("angular_velocity_covariance", M3),
            xyz("linear_acceleration"),
            one("linear_acceleration_covariance", M3),
        ]
        .concat(),
        Message::Odometry(_) => [
            xyz("pose.position"),
            xyzw("pose.orientation"),
            one("pose.covariance", M6),
            xyz("twist.linear"),
            xyz("twist.angular"),
            one("twist.covariance", M6),
        ]
        .concat(),
        Message::Twist(_) => [xyz("linear"), xyz("angular")].concat(),
        Message::TwistStamped(_) => [xyz("twist.linear"), xyz("twist.angular")].concat(),
        Message::TwistWithCovarianceStamped(_) => [
            xyz("twist.linear"),
            xyz("twist.angular"),
            one("twist.covariance", M6),
        ]
        .concat(),
        Message::PoseWithCovarianceStamped(_) => [
            xyz("pose.position"),
            xyzw("pose.orientation"),
            one("pose.covariance", M6),
        ]
        .concat(),
        Message::PoseStamped(_) => [xyz("pose.position"), xyzw("pose.orientation")].concat(),
        Message::NavSatFix(_) => {
            ints.extend(["status", "service", "position_covariance_type"]);
            [
                one("latitude", S),
                one("longitude", S),
                one("altitude", S),
                one("position_covariance", M3),
            ]
            .concat()
        }
        Message::Tf(_) => [xyz("transform.translation"), xyzw("transform.rotation")].concat(),
        // columns are added per joint name as they appear
        Message::JointState(_) => Vec::new(),
    };
    (ints, f)
}

fn v3(out: &mut Vec<f64>, v: &Vector3<f64>) {
    out.extend_from_slice(&[v.x, v.y, v.z]);
}
fn q(out: &mut Vec<f64>, q: &Quaternion<f64>) {
    out.extend_from_slice(&[q.i, q.j, q.k, q.w]);
}
/// Row-major, as ROS lays covariances out.
fn m3(out: &mut Vec<f64>, m: &Matrix3<f64>) {
    for r in 0..3 {
        for c in 0..3 {
            out.push(m[(r, c)]);
        }
    }
}
fn m6(out: &mut Vec<f64>, m: &Matrix6<f64>) {
    for r in 0..6 {
        for c in 0..6 {
            out.push(m[(r, c)]);
        }
    }
}

/// The float values of one message (not JointState, not TF) in [`schema`] order, and the extra
/// integer columns.
fn flatten(m: &Message, out: &mut Vec<f64>, ints: &mut Vec<i64>) {
    match m {
        Message::Imu(x) => {
            q(out, &x.orientation);
            m3(out, &x.orientation_covariance);
            v3(out, &x.angular_velocity);
            m3(out, &x.angular_velocity_covariance);
            v3(out, &x.linear_acceleration);
            m3(out, &x.linear_acceleration_covariance);
        }
        Message::Odometry(x) => {
            v3(out, &x.pose.pose.position);
            q(out, &x.pose.pose.orientation);
            m6(out, &x.pose.covariance);
            v3(out, &x.twist.twist.linear);
            v3(out, &x.twist.twist.angular);
            m6(out, &x.twist.covariance);
        }
        Message::Twist(t) => {
            v3(out, &t.linear);
            v3(out, &t.angular);
        }
        Message::TwistStamped(x) => {
            v3(out, &x.twist.linear);
            v3(out, &x.twist.angular);
        }
        Message::TwistWithCovarianceStamped(x) => {
            v3(out, &x.twist.twist.linear);
            v3(out, &x.twist.twist.angular);
            m6(out, &x.twist.covariance);
        }
        Message::PoseWithCovarianceStamped(x) => {
            v3(out, &x.pose.pose.position);
            q(out, &x.pose.pose.orientation);
            m6(out, &x.pose.covariance);
        }
        Message::PoseStamped(x) => {
            v3(out, &x.pose.position);
            q(out, &x.pose.orientation);
        }
        Message::NavSatFix(x) => {
            out.extend_from_slice(&[x.latitude, x.longitude, x.altitude]);
            m3(out, &x.position_covariance);
            ints.extend([
                i64::from(x.status),
                i64::from(x.service),
                i64::from(x.position_covariance_type),
            ]);
        }
        Message::JointState(_) | Message::Tf(_) => {}
    }
}

impl Table {
    fn new(m: &Message, capacity: usize) -> Self {
        let (ints, floats) = schema(m);
        let mut strings = Vec::new();
        if matches!(m, Message::Tf(_)) {
            strings.push(("header.frame_id".to_string(), Vec::new()));
            strings.push(("child_frame_id".to_string(), Vec::new()));
        }
        Self {
            rows: 0,
            ints: ints
                .into_iter()
                .map(|n| IntCol {
                    name: n.to_string(),
                    data: Vec::with_capacity(capacity),
                })
                .collect(),
            floats: floats
                .into_iter()
                .map(|(name, shape)| {
                    let width: usize = shape.iter().product();
                    FloatCol {
                        name,
                        shape: shape.to_vec(),
                        data: Vec::with_capacity(capacity * width),
                    }
                })
                .collect(),
            strings,
            joints: HashMap::new(),
        }
    }

    fn push_fixed(&mut self, log_ns: i64, stamp_ns: i64, vals: &[f64], extra: &[i64]) {
        self.ints[0].data.push(log_ns);
        self.ints[1].data.push(stamp_ns);
        for (c, v) in self.ints[2..].iter_mut().zip(extra) {
            c.data.push(*v);
        }
        let mut at = 0;
        for c in &mut self.floats {
            let w: usize = c.shape.iter().product();
            c.data.extend_from_slice(&vals[at..at + w]);
            at += w;
        }
        self.rows += 1;
    }

    fn push_joints(&mut self, log_ns: i64, js: &reckon_core::msg::JointState) {
        self.ints[0].data.push(log_ns);
        self.ints[1].data.push(js.header.stamp_ns);
        let row = self.rows;
        for (i, name) in js.name.iter().enumerate() {
            let base = match self.joints.get(name) {
                Some(b) => *b,
                None => {
                    let b = self.floats.len();
                    for field in ["position", "velocity", "effort"] {
                        let mut data = Vec::with_capacity(self.ints[0].data.capacity());
                        // the rows before this joint appeared
                        data.resize(row, f64::NAN);
                        self.floats.push(FloatCol {
                            name: format!("{field}.{name}"),
                            shape: Vec::new(),
                            data,
                        });
                    }
                    self.joints.insert(name.clone(), b);
                    b
                }
            };
            let get = |v: &Vec<f64>| v.get(i).copied().unwrap_or(f64::NAN);
            for (k, v) in [&js.position, &js.velocity, &js.effort]
                .into_iter()
                .enumerate()
            {
                let col = &mut self.floats[base + k].data;
                // a name given twice in one message: the first value counts
                if col.len() == row {
                    col.push(get(v));
                }
            }
        }
        self.rows += 1;
        // joints this message did not name
        for c in &mut self.floats {
            if c.data.len() < self.rows {
                c.data.push(f64::NAN);
            }
        }
    }

    fn push_tf(&mut self, log_ns: i64, tfs: &[reckon_core::msg::TransformStamped]) {
        for t in tfs {
            let mut vals = Vec::with_capacity(7);
            v3(&mut vals, &t.translation);
            q(&mut vals, &t.rotation);
            self.push_fixed(log_ns, t.header.stamp_ns, &vals, &[]);
            self.strings[0].1.push(t.header.frame_id.clone());
            self.strings[1].1.push(t.child_frame_id.clone());
        }
    }
}

/// Why a topic could not be tabulated.
#[derive(Debug)]
pub struct MixedTypes {
    pub topic: String,
    pub first: &'static str,
    pub then: &'static str,
}

/// One fixed-shape record, flattened on the reading thread: its topic's id, times and how many
/// values and integers of the batch's buffers are its.
struct Row {
    topic: u32,
    log_ns: i64,
    stamp_ns: i64,
    values: u32,
    ints: u32,
}

/// Records read and flattened, handed to the filler at once: the topics first seen in them
/// (with their first message, for the schema), the fixed-shape rows and their values, and the
/// JointState and TF records whole (their shape varies).
#[derive(Default)]
pub struct Batch {
    new_topics: Vec<(String, Message)>,
    rows: Vec<Row>,
    vals: Vec<f64>,
    ints: Vec<i64>,
    whole: Vec<(u32, Record)>,
    len: usize,
}

impl Batch {
    /// Records in the batch.
    pub fn len(&self) -> usize {
        self.len
    }
}

/// The reading side: topic ids and types, and the flattening of each record into a batch.
#[derive(Default)]
pub struct Flattener {
    ids: HashMap<String, (u32, &'static str)>,
}

impl Flattener {
    /// Adds `r` to `batch` (a topic's first record also announces the topic); refuses a topic
    /// whose type changes.
    pub fn add(&mut self, r: Record, batch: &mut Batch) -> Result<(), MixedTypes> {
        let type_name = r.msg.ros2_type();
        let id = match self.ids.get(r.topic.as_str()) {
            Some(&(id, first)) => {
                if first != type_name {
                    return Err(MixedTypes {
                        topic: r.topic,
                        first,
                        then: type_name,
                    });
                }
                id
            }
            None => {
                let id = self.ids.len() as u32;
                self.ids.insert(r.topic.clone(), (id, type_name));
                batch.new_topics.push((r.topic.clone(), r.msg.clone()));
                id
            }
        };
        batch.len += 1;
        match &r.msg {
            Message::JointState(_) | Message::Tf(_) => batch.whole.push((id, r)),
            m => {
                let (v0, i0) = (batch.vals.len(), batch.ints.len());
                flatten(m, &mut batch.vals, &mut batch.ints);
                batch.rows.push(Row {
                    topic: id,
                    log_ns: r.log_time_ns,
                    stamp_ns: m.stamp_ns().unwrap_or(r.log_time_ns),
                    values: (batch.vals.len() - v0) as u32,
                    ints: (batch.ints.len() - i0) as u32,
                });
            }
        }
        Ok(())
    }
}

/// The filling side: one table per topic id.
pub struct Filler {
    tables: Vec<(String, Table)>,
    capacity: HashMap<String, usize>,
}

impl Filler {
    /// Empty; `counts` are the per-topic message counts the container lists (they size the
    /// columns exactly).
    pub fn new(counts: HashMap<String, usize>) -> Self {
        Self {
            tables: Vec::new(),
            capacity: counts,
        }
    }

    /// Appends a batch's records to their tables, in the order they were read.
    pub fn fill(&mut self, batch: Batch) {
        for (topic, first) in &batch.new_topics {
            let cap = self.capacity.get(topic).copied().unwrap_or(0);
            self.tables.push((topic.clone(), Table::new(first, cap)));
        }
        let (mut v, mut i) = (0usize, 0usize);
        for row in &batch.rows {
            let (nv, ni) = (row.values as usize, row.ints as usize);
            self.tables[row.topic as usize].1.push_fixed(
                row.log_ns,
                row.stamp_ns,
                &batch.vals[v..v + nv],
                &batch.ints[i..i + ni],
            );
            v += nv;
            i += ni;
        }
        for (id, r) in &batch.whole {
            let table = &mut self.tables[*id as usize].1;
            match &r.msg {
                Message::JointState(js) => table.push_joints(r.log_time_ns, js),
                Message::Tf(tfs) => table.push_tf(r.log_time_ns, tfs),
                _ => {}
            }
        }
    }

    /// The tables by topic name.
    pub fn finish(self) -> BTreeMap<String, Table> {
        self.tables.into_iter().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use reckon_core::msg::{Header, Imu, JointState};

    /// The records through both stages, in batches of two (so a topic's rows span batches).
    fn tabulate(records: Vec<Record>) -> Result<BTreeMap<String, Table>, MixedTypes> {
        let (mut flat, mut fill) = (Flattener::default(), Filler::new(HashMap::new()));
        for chunk in records.chunks(2) {
            let mut b = Batch::default();
            for r in chunk {
                flat.add(r.clone(), &mut b)?;
            }
            fill.fill(b);
        }
        Ok(fill.finish())
    }

    #[test]
    fn a_topic_whose_type_changes_is_refused_naming_both() {
        let imu = Record {
            topic: "/x".into(),
            log_time_ns: 1,
            msg: Message::Imu(Imu::default()),
        };
        let tw = Record {
            topic: "/x".into(),
            log_time_ns: 2,
            msg: Message::Twist(Default::default()),
        };
        let e = tabulate(vec![imu, tw]).err().expect("refused");
        assert_eq!((e.topic.as_str(), e.first), ("/x", "sensor_msgs/msg/Imu"));
        assert_eq!(e.then, "geometry_msgs/msg/Twist");
    }

    #[test]
    fn joint_columns_fill_nan_where_a_joint_is_absent() {
        let js = |names: &[&str], pos: &[f64]| Record {
            topic: "/j".into(),
            log_time_ns: 1,
            msg: Message::JointState(JointState {
                header: Header::default(),
                name: names.iter().map(|s| s.to_string()).collect(),
                position: pos.to_vec(),
                velocity: vec![],
                effort: vec![],
            }),
        };
        let t = tabulate(vec![
            js(&["a"], &[1.0]),
            js(&["b", "a"], &[2.0, 3.0]),
            js(&["b"], &[4.0]),
        ])
        .unwrap();
        let tab = &t["/j"];
        let col = |n: &str| &tab.floats.iter().find(|c| c.name == n).unwrap().data;
        assert_eq!(col("position.a")[..2], [1.0, 3.0]);
        assert!(col("position.a")[2].is_nan());
        assert!(col("position.b")[0].is_nan());
        assert_eq!(col("position.b")[1..], [2.0, 4.0]);
        assert!(col("velocity.a").iter().all(|v| v.is_nan()));
    }

    #[test]
    fn imu_row_is_flattened_in_schema_order_row_major() {
        let mut imu = Imu::default();
        imu.header.stamp_ns = 7;
        imu.angular_velocity = Vector3::new(1.0, 2.0, 3.0);
        imu.orientation_covariance[(0, 1)] = 5.0;
        let t = tabulate(vec![Record {
            topic: "/imu".into(),
            log_time_ns: 9,
            msg: Message::Imu(imu),
        }])
        .unwrap();
        let tab = &t["/imu"];
        assert_eq!(tab.ints[0].data, [9]);
        assert_eq!(tab.ints[1].data, [7]);
        let col = |n: &str| &tab.floats.iter().find(|c| c.name == n).unwrap().data;
        assert_eq!(col("angular_velocity.y"), &[2.0]);
        assert_eq!(col("orientation.w"), &[1.0]);
        // row 0, column 1 of a row-major 3×3
        assert_eq!(col("orientation_covariance")[1], 5.0);
        assert_eq!(col("orientation_covariance")[3], 0.0);
    }
}
