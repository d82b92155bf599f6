//! ROS message types reckon reads and writes, as plain Rust values.
//!
//! Field names and meanings follow the ROS 2 definitions (`sensor_msgs/msg/Imu`, …).
//! Covariances are kept as fixed-size matrices (row-major in the wire format).
//! A covariance whose `[0]` entry is −1 means "this field is not provided" (ROS convention).
//! Quaternions are raw [`Quaternion`]s as recorded: readers do not normalise; consumers call
//! [`crate::rotation::normalize_quat`] and treat `None` as a bad sample.

use nalgebra::{Matrix3, Matrix6, Quaternion, Vector3};

/// `std_msgs/Header`: stamp in nanoseconds and the frame the data is expressed in.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Header {
    pub stamp_ns: i64,
    pub frame_id: String,
}

/// `geometry_msgs/Pose`.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    pub position: Vector3<f64>,
    pub orientation: Quaternion<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Self {
            position: Vector3::zeros(),
            orientation: Quaternion::identity(),
        }
    }
}

/// `geometry_msgs/Twist`: linear (m/s) and angular (rad/s) velocity.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Twist {
    pub linear: Vector3<f64>,
    pub angular: Vector3<f64>,
}

impl Twist {
    /// `[vx, vy, vz, vroll, vpitch, vyaw]` (the rl state's velocity order).
    pub fn to_array(&self) -> [f64; 6] {
        let (l, a) = (&self.linear, &self.angular);
        [l.x, l.y, l.z, a.x, a.y, a.z]
    }
}

/// `geometry_msgs/PoseWithCovariance` (covariance order x y z roll pitch yaw).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    pub covariance: Matrix6<f64>,
}

/// `geometry_msgs/TwistWithCovariance` (covariance order vx vy vz vroll vpitch vyaw).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TwistWithCovariance {
    pub twist: Twist,
    pub covariance: Matrix6<f64>,
}

/// `nav_msgs/Odometry`: pose in `header.frame_id`, twist in `child_frame_id` (REP-105).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}

/// `sensor_msgs/Imu`, all vectors in `header.frame_id`.
#[derive(Debug, Clone, PartialEq)]
pub struct Imu {
    pub header: Header,
    pub orientation: Quaternion<f64>,
    pub orientation_covariance: Matrix3<f64>,
    pub angular_velocity: Vector3<f64>,
    pub angular_velocity_covariance: Matrix3<f64>,
    pub linear_acceleration: Vector3<f64>,
    pub linear_acceleration_covariance: Matrix3<f64>,
}

impl Default for Imu {
    fn default() -> Self {
        Self {
            header: Header::default(),
            orientation: Quaternion::identity(),
            orientation_covariance: Matrix3::zeros(),
            angular_velocity: Vector3::zeros(),
            angular_velocity_covariance: Matrix3::zeros(),
            linear_acceleration: Vector3::zeros(),
            linear_acceleration_covariance: Matrix3::zeros(),
        }
    }
}

/// `sensor_msgs/JointState`: wheel angles (rad) and rates (rad/s), steering angles (rad).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

/// `geometry_msgs/TwistStamped`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TwistStamped {
    pub header: Header,
    pub twist: Twist,
}

/// `geometry_msgs/TwistWithCovarianceStamped`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TwistWithCovarianceStamped {
    pub header: Header,
    pub twist: TwistWithCovariance,
}

/// `geometry_msgs/PoseWithCovarianceStamped`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PoseWithCovarianceStamped {
    pub header: Header,
    pub pose: PoseWithCovariance,
}

/// `geometry_msgs/PoseStamped`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

/// `sensor_msgs/NavSatFix` (status and service folded to two integers).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NavSatFix {
    pub header: Header,
    pub status: i8,
    pub service: u16,
    pub latitude: f64,
    pub longitude: f64,
    pub altitude: f64,
    pub position_covariance: Matrix3<f64>,
    pub position_covariance_type: u8,
}

/// `geometry_msgs/TransformStamped`: `header.frame_id` = parent, `child_frame_id` = child;
/// the transform maps child coordinates into the parent (`parent_from_child`).
#[derive(Debug, Clone, PartialEq)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub translation: Vector3<f64>,
    pub rotation: Quaternion<f64>,
}

/// Every message type reckon understands.
///
/// Odometry (about 740 bytes, two 6×6 covariances) is boxed, so a message is the size of an
/// IMU message (about 330 bytes): a record is moved several times between decoding and the
/// filter, and the 2 of 3 records that are IMU messages would otherwise each move 740 bytes.
/// The other variants are stored inline.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    Imu(Imu),
    Odometry(Box<Odometry>),
    JointState(JointState),
    Twist(Twist),
    TwistStamped(TwistStamped),
    TwistWithCovarianceStamped(TwistWithCovarianceStamped),
    PoseWithCovarianceStamped(PoseWithCovarianceStamped),
    PoseStamped(PoseStamped),
    NavSatFix(NavSatFix),
    Tf(Vec<TransformStamped>),
}

impl Message {
    /// The ROS 2 type name (`pkg/msg/Type`).
    pub fn ros2_type(&self) -> &'static str {
        match self {
            Message::Imu(_) => "sensor_msgs/msg/Imu",
            Message::Odometry(_) => "nav_msgs/msg/Odometry",
            Message::JointState(_) => "sensor_msgs/msg/JointState",
            Message::Twist(_) => "geometry_msgs/msg/Twist",
            Message::TwistStamped(_) => "geometry_msgs/msg/TwistStamped",
            Message::TwistWithCovarianceStamped(_) => {
                "geometry_msgs/msg/TwistWithCovarianceStamped"
            }
            Message::PoseWithCovarianceStamped(_) => "geometry_msgs/msg/PoseWithCovarianceStamped",
            Message::PoseStamped(_) => "geometry_msgs/msg/PoseStamped",
            Message::NavSatFix(_) => "sensor_msgs/msg/NavSatFix",
            Message::Tf(_) => "tf2_msgs/msg/TFMessage",
        }
    }

    /// The header frame, when the type has a header (for TF: the first transform's parent).
    pub fn frame_id(&self) -> Option<&str> {
        match self {
            Message::Imu(m) => Some(&m.header.frame_id),
            Message::Odometry(m) => Some(&m.header.frame_id),
            Message::JointState(m) => Some(&m.header.frame_id),
            Message::Twist(_) => None,
            Message::TwistStamped(m) => Some(&m.header.frame_id),
            Message::TwistWithCovarianceStamped(m) => Some(&m.header.frame_id),
            Message::PoseWithCovarianceStamped(m) => Some(&m.header.frame_id),
            Message::PoseStamped(m) => Some(&m.header.frame_id),
            Message::NavSatFix(m) => Some(&m.header.frame_id),
            Message::Tf(v) => v.first().map(|t| t.header.frame_id.as_str()),
        }
    }

    /// The header stamp, when the type has a header (for TF: the first transform's).
    pub fn stamp_ns(&self) -> Option<i64> {
        match self {
            Message::Imu(m) => Some(m.header.stamp_ns),
            Message::Odometry(m) => Some(m.header.stamp_ns),
            Message::JointState(m) => Some(m.header.stamp_ns),
            Message::Twist(_) => None,
            Message::TwistStamped(m) => Some(m.header.stamp_ns),
            Message::TwistWithCovarianceStamped(m) => Some(m.header.stamp_ns),
            Message::PoseWithCovarianceStamped(m) => Some(m.header.stamp_ns),
            Message::PoseStamped(m) => Some(m.header.stamp_ns),
            Message::NavSatFix(m) => Some(m.header.stamp_ns),
            Message::Tf(v) => v.first().map(|t| t.header.stamp_ns),
        }
    }
}

/// One message on one topic, with the time it was logged (nanoseconds).
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    pub topic: String,
    pub log_time_ns: i64,
    pub msg: Message,
}

impl Record {
    /// The header stamp if the message has one, else the log time.
    pub fn stamp_ns(&self) -> i64 {
        self.msg.stamp_ns().unwrap_or(self.log_time_ns)
    }
}

/// Standard topic names of reckon recordings (DESIGN §5).
pub mod topics {
    pub const CMD_VEL: &str = "/simulation/cmd_vel";
    pub const JOINT_STATES: &str = "/joint_states";
    pub const WHEEL_ODOM: &str = "/odometry/wheel";
    pub const IMU: &str = "/imu";
    pub const GPS: &str = "/odometry/gps";
    pub const TRUTH: &str = "/simulation/p3d";
    pub const TF_STATIC: &str = "/tf_static";
    pub const FILTERED: &str = "/odometry/filtered";
}

/// The message types reckon reads and writes, by ROS 2 name (`pkg/msg/Type`): the kind of
/// each [`Message`] variant, which every codec (CDR, ROS 1, CSV) decodes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MsgKind {
    /// `sensor_msgs/Imu`.
    Imu,
    /// `nav_msgs/Odometry`.
    Odometry,
    /// `sensor_msgs/JointState`.
    JointState,
    /// `geometry_msgs/Twist`.
    Twist,
    /// `geometry_msgs/TwistStamped`.
    TwistStamped,
    /// `geometry_msgs/TwistWithCovarianceStamped`.
    TwistWithCovarianceStamped,
    /// `geometry_msgs/PoseWithCovarianceStamped`.
    PoseWithCovarianceStamped,
    /// `geometry_msgs/PoseStamped`.
    PoseStamped,
    /// `sensor_msgs/NavSatFix`.
    NavSatFix,
    /// `tf2_msgs/TFMessage`.
    Tf,
}

impl MsgKind {
    /// All known kinds.
    pub const ALL: [MsgKind; 10] = [
        MsgKind::Imu,
        MsgKind::Odometry,
        MsgKind::JointState,
        MsgKind::Twist,
        MsgKind::TwistStamped,
        MsgKind::TwistWithCovarianceStamped,
        MsgKind::PoseWithCovarianceStamped,
        MsgKind::PoseStamped,
        MsgKind::NavSatFix,
        MsgKind::Tf,
    ];

    /// Accepts `pkg/msg/Type` (ROS 2) and `pkg/Type` (ROS 1 style, as in `MSG:` lines).
    pub fn from_type_name(name: &str) -> Option<MsgKind> {
        let name = name.trim();
        let (pkg, ty) = match name.split('/').collect::<Vec<_>>().as_slice() {
            [pkg, "msg", ty] => (*pkg, *ty),
            [pkg, ty] => (*pkg, *ty),
            _ => return None,
        };
        Some(match (pkg, ty) {
            ("sensor_msgs", "Imu") => MsgKind::Imu,
            ("nav_msgs", "Odometry") => MsgKind::Odometry,
            ("sensor_msgs", "JointState") => MsgKind::JointState,
            ("geometry_msgs", "Twist") => MsgKind::Twist,
            ("geometry_msgs", "TwistStamped") => MsgKind::TwistStamped,
            ("geometry_msgs", "TwistWithCovarianceStamped") => MsgKind::TwistWithCovarianceStamped,
            ("geometry_msgs", "PoseWithCovarianceStamped") => MsgKind::PoseWithCovarianceStamped,
            ("geometry_msgs", "PoseStamped") => MsgKind::PoseStamped,
            ("sensor_msgs", "NavSatFix") => MsgKind::NavSatFix,
            ("tf2_msgs", "TFMessage") => MsgKind::Tf,
            _ => return None,
        })
    }

    /// The ROS 2 type name (`pkg/msg/Type`).
    #[inline]
    pub fn ros2_type(self) -> &'static str {
        match self {
            MsgKind::Imu => "sensor_msgs/msg/Imu",
            MsgKind::Odometry => "nav_msgs/msg/Odometry",
            MsgKind::JointState => "sensor_msgs/msg/JointState",
            MsgKind::Twist => "geometry_msgs/msg/Twist",
            MsgKind::TwistStamped => "geometry_msgs/msg/TwistStamped",
            MsgKind::TwistWithCovarianceStamped => "geometry_msgs/msg/TwistWithCovarianceStamped",
            MsgKind::PoseWithCovarianceStamped => "geometry_msgs/msg/PoseWithCovarianceStamped",
            MsgKind::PoseStamped => "geometry_msgs/msg/PoseStamped",
            MsgKind::NavSatFix => "sensor_msgs/msg/NavSatFix",
            MsgKind::Tf => "tf2_msgs/msg/TFMessage",
        }
    }

    /// The kind of a message value.
    #[inline]
    pub fn of(msg: &Message) -> MsgKind {
        match msg {
            Message::Imu(_) => MsgKind::Imu,
            Message::Odometry(_) => MsgKind::Odometry,
            Message::JointState(_) => MsgKind::JointState,
            Message::Twist(_) => MsgKind::Twist,
            Message::TwistStamped(_) => MsgKind::TwistStamped,
            Message::TwistWithCovarianceStamped(_) => MsgKind::TwistWithCovarianceStamped,
            Message::PoseWithCovarianceStamped(_) => MsgKind::PoseWithCovarianceStamped,
            Message::PoseStamped(_) => MsgKind::PoseStamped,
            Message::NavSatFix(_) => MsgKind::NavSatFix,
            Message::Tf(_) => MsgKind::Tf,
        }
    }
}
