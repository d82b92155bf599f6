//! Reads a recording once and keeps what the analysis needs, per topic: the stamps, the
//! log-minus-stamp delay, and the numeric fields of the message types reckon knows (IMU
//! rates, accelerations, orientation and their variances; odometry / twist velocities, pose
//! and variances; GNSS fixes; joint states; static transforms). The only I/O of the crate.

use reckon_core::msg::{Message, NavSatFix, TransformStamped};
use std::collections::BTreeMap;
use std::path::Path;

/// Three parallel value arrays (x, y, z).
pub type Xyz = [Vec<f64>; 3];
/// Six parallel value arrays (a pose or a twist, in the rl order).
pub type Six = [Vec<f64>; 6];

/// IMU samples.
#[derive(Debug, Clone, Default)]
pub struct ImuData {
    pub gyro: Xyz,
    pub gyro_var: Xyz,
    pub gyro_absent: usize,
    pub accel: Xyz,
    pub accel_var: Xyz,
    pub accel_absent: usize,
    /// Roll, pitch, yaw of the orientation (rad) and its variances.
    pub rpy: Xyz,
    pub rpy_var: Xyz,
    pub orientation_absent: usize,
}

/// Velocities (and, for odometry, the pose) of a twist-carrying topic.
#[derive(Debug, Clone, Default)]
pub struct TwistData {
    /// vx, vy, vz, ωx, ωy, ωz.
    pub twist: [Vec<f64>; 6],
    /// Their variances (the covariance diagonal), when the type has a covariance.
    pub twist_var: Option<[Vec<f64>; 6]>,
    /// x, y, z, roll, pitch, yaw of an odometry pose, and variances.
    pub pose: Option<(Six, Six)>,
    pub child_frame_id: String,
}

/// One joint's samples: (stamp index, value) for positions and velocities.
#[derive(Debug, Clone, Default)]
pub struct JointData {
    pub position: Vec<(f64, f64)>,
    pub velocity: Vec<(f64, f64)>,
}

/// What a topic carried.
#[derive(Debug, Clone)]
pub enum Samples {
    Imu(Box<ImuData>),
    Twist(Box<TwistData>),
    Fix(Vec<NavSatFix>),
    Joints(BTreeMap<String, JointData>),
    Tf,
    Other,
}

/// One topic as read.
#[derive(Debug, Clone)]
pub struct TopicData {
    pub topic: String,
    pub type_name: String,
    pub frame_id: String,
    /// Header stamps (s from the recording's first log time).
    pub stamps: Vec<f64>,
    /// Sum and sum of squares of `log time − stamp` (s), for their mean and σ.
    pub delay_sum: f64,
    pub delay_sq: f64,
    pub samples: Samples,
}

impl TopicData {
    /// Mean and σ of `log time − header stamp` (s).
    pub fn delay(&self) -> Option<(f64, f64)> {
        let n = self.stamps.len() as f64;
        if n < 1.0 {
            return None;
        }
        let m = self.delay_sum / n;
        let var = (self.delay_sq / n - m * m).max(0.0);
        Some((m, var.sqrt()))
    }
}

/// A recording, read.
#[derive(Debug, Clone)]
pub struct Gathered {
    pub path: std::path::PathBuf,
    pub format: &'static str,
    /// The first record's log time (ns); every time in the report counts from it.
    pub t0_ns: i64,
    pub records: u64,
    pub span_s: f64,
    pub topics: BTreeMap<String, TopicData>,
    /// Every transform of `/tf_static` and `/tf` (latest per parent/child pair last).
    pub transforms: Vec<TransformStamped>,
    /// The topic each of `transforms` came on (as long as `transforms`).
    pub transform_topics: Vec<String>,
    /// Messages of types reckon does not know, by topic: (type, count).
    pub skipped: BTreeMap<String, (String, u64)>,
}

fn push3(dst: &mut Xyz, v: &nalgebra::Vector3<f64>) {
    for i in 0..3 {
        dst[i].push(v[i]);
    }
}

fn diag3(dst: &mut Xyz, m: &nalgebra::Matrix3<f64>) {
    for i in 0..3 {
        dst[i].push(m[(i, i)]);
    }
}

fn push6(dst: &mut [Vec<f64>; 6], v: [f64; 6]) {
    for i in 0..6 {
        dst[i].push(v[i]);
    }
}

fn diag6(m: &nalgebra::Matrix6<f64>) -> [f64; 6] {
    std::array::from_fn(|i| m[(i, i)])
}

fn pose6(p: &reckon_core::msg::Pose) -> [f64; 6] {
    let rpy = reckon_core::rotation::normalize_quat(&p.orientation)
        .map(|q| reckon_core::rotation::rpy_from_quat(&q))
        .unwrap_or_else(|| nalgebra::Vector3::repeat(f64::NAN));
    [
        p.position.x,
        p.position.y,
        p.position.z,
        rpy.x,
        rpy.y,
        rpy.z,
    ]
}

fn twist_of(d: &mut TwistData, t: &reckon_core::msg::Twist, cov: Option<&nalgebra::Matrix6<f64>>) {
    push6(&mut d.twist, t.to_array());
    if let Some(c) = cov {
        push6(d.twist_var.get_or_insert_with(Default::default), diag6(c));
    }
}

/// Reads every record of `path` (topics selected and renamed by `map`) once.
pub fn gather(path: &Path, map: reckon_io::TopicMap) -> Result<Gathered, reckon_io::IoError> {
    let mut rec = reckon_io::open_recording(path)?.with_topic_map(map);
    let format = rec.format().name();
    let mut topics: BTreeMap<String, TopicData> = BTreeMap::new();
    let mut transforms = Vec::new();
    let mut transform_topics = Vec::new();
    let mut t0_ns: Option<i64> = None;
    let (mut records, mut last_ns) = (0u64, 0i64);
    for r in rec.by_ref() {
        let r = r?;
        records += 1;
        let t0 = *t0_ns.get_or_insert(r.log_time_ns);
        last_ns = last_ns.max(r.log_time_ns);
        let stamp_ns = r.stamp_ns();
        let t = (stamp_ns - t0) as f64 * 1e-9;
        let delay = (r.log_time_ns - stamp_ns) as f64 * 1e-9;
        let td = topics.entry(r.topic.clone()).or_insert_with(|| TopicData {
            topic: r.topic.clone(),
            type_name: r.msg.ros2_type().to_string(),
            frame_id: r.msg.frame_id().unwrap_or("").to_string(),
            stamps: Vec::new(),
            delay_sum: 0.0,
            delay_sq: 0.0,
            samples: match &r.msg {
                Message::Imu(_) => Samples::Imu(Box::default()),
                Message::Odometry(_)
                | Message::Twist(_)
                | Message::TwistStamped(_)
                | Message::TwistWithCovarianceStamped(_) => Samples::Twist(Box::default()),
                Message::NavSatFix(_) => Samples::Fix(Vec::new()),
                Message::JointState(_) => Samples::Joints(BTreeMap::new()),
                Message::Tf(_) => Samples::Tf,
                _ => Samples::Other,
            },
        });
        td.stamps.push(t);
        td.delay_sum += delay;
        td.delay_sq += delay * delay;
        match (&mut td.samples, &r.msg) {
            (Samples::Imu(d), Message::Imu(m)) => {
                push3(&mut d.gyro, &m.angular_velocity);
                diag3(&mut d.gyro_var, &m.angular_velocity_covariance);
                d.gyro_absent += usize::from(m.angular_velocity_covariance[(0, 0)] == -1.0);
                push3(&mut d.accel, &m.linear_acceleration);
                diag3(&mut d.accel_var, &m.linear_acceleration_covariance);
                d.accel_absent += usize::from(m.linear_acceleration_covariance[(0, 0)] == -1.0);
                let rpy = reckon_core::rotation::normalize_quat(&m.orientation)
                    .map(|q| reckon_core::rotation::rpy_from_quat(&q))
                    .unwrap_or_else(|| nalgebra::Vector3::repeat(f64::NAN));
                push3(&mut d.rpy, &rpy);
                diag3(&mut d.rpy_var, &m.orientation_covariance);
                d.orientation_absent += usize::from(m.orientation_covariance[(0, 0)] == -1.0);
            }
            (Samples::Twist(d), Message::Odometry(o)) => {
                twist_of(d, &o.twist.twist, Some(&o.twist.covariance));
                let (p, v) = d.pose.get_or_insert_with(Default::default);
                push6(p, pose6(&o.pose.pose));
                push6(v, diag6(&o.pose.covariance));
                if d.child_frame_id.is_empty() {
                    d.child_frame_id = o.child_frame_id.clone();
                }
            }
            (Samples::Twist(d), Message::Twist(m)) => twist_of(d, m, None),
            (Samples::Twist(d), Message::TwistStamped(m)) => twist_of(d, &m.twist, None),
            (Samples::Twist(d), Message::TwistWithCovarianceStamped(m)) => {
                twist_of(d, &m.twist.twist, Some(&m.twist.covariance))
            }
            (Samples::Fix(d), Message::NavSatFix(m)) => d.push(m.clone()),
            (Samples::Joints(d), Message::JointState(m)) => {
                for (i, name) in m.name.iter().enumerate() {
                    let j = d.entry(name.clone()).or_default();
                    if let Some(p) = m.position.get(i) {
                        j.position.push((t, *p));
                    }
                    if let Some(v) = m.velocity.get(i) {
                        j.velocity.push((t, *v));
                    }
                }
            }
            (Samples::Tf, Message::Tf(v)) => {
                transforms.extend(v.iter().cloned());
                transform_topics.extend(v.iter().map(|_| r.topic.clone()));
            }
            _ => {}
        }
    }
    let skipped = rec
        .skipped()
        .by_topic
        .into_iter()
        .map(|(k, s)| (k, (s.type_name, s.count)))
        .collect();
    let t0_ns = t0_ns.unwrap_or(0);
    Ok(Gathered {
        path: path.to_path_buf(),
        format,
        t0_ns,
        records,
        span_s: (last_ns - t0_ns) as f64 * 1e-9,
        topics,
        transforms,
        transform_topics,
        skipped,
    })
}
