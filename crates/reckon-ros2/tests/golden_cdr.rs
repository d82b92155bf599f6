//! Golden bytes: every message type `reckon node`, `play` and `record` read or write encodes
//! to exactly the payload PyPI `rosbags` (official ROS 2 Jazzy definitions) produces for the
//! same values, and decodes back to those values. The fixture is generated once by
//! `scripts/golden_cdr.py` (values from the counter `v(k) = k/4 − 7.5` in field order); this
//! test needs no Python.

use nalgebra::{Matrix3, Matrix6, Quaternion, Vector3};
use reckon_core::msg::*;
use reckon_io::cdr::{self, MsgKind};
use reckon_ros2::msgs::{self, DiagnosticStatus, Level};

struct Counter(u32);

impl Counter {
    fn new() -> Self {
        Counter(0)
    }
    fn f(&mut self) -> f64 {
        let v = self.0 as f64 * 0.25 - 7.5;
        self.0 += 1;
        v
    }
    fn vec3(&mut self) -> Vector3<f64> {
        Vector3::new(self.f(), self.f(), self.f())
    }
    fn quat(&mut self) -> Quaternion<f64> {
        let (x, y, z, w) = (self.f(), self.f(), self.f(), self.f());
        Quaternion::new(w, x, y, z)
    }
    fn vec(&mut self, n: usize) -> Vec<f64> {
        (0..n).map(|_| self.f()).collect()
    }
    fn mat3(&mut self) -> Matrix3<f64> {
        Matrix3::from_row_slice(&self.vec(9))
    }
    fn mat6(&mut self) -> Matrix6<f64> {
        Matrix6::from_row_slice(&self.vec(36))
    }
    fn pose(&mut self) -> Pose {
        Pose {
            position: self.vec3(),
            orientation: self.quat(),
        }
    }
    fn twist(&mut self) -> Twist {
        Twist {
            linear: self.vec3(),
            angular: self.vec3(),
        }
    }
}

fn header(sec: i64, nanosec: i64, frame: &str) -> Header {
    Header {
        stamp_ns: sec * 1_000_000_000 + nanosec,
        frame_id: frame.to_string(),
    }
}

/// The messages of `scripts/golden_cdr.py`, in its order.
fn messages() -> Vec<Message> {
    let mut v = Vec::new();
    let mut c = Counter::new();
    v.push(Message::Imu(Imu {
        header: header(1_700_000_000, 123_456_789, "imu_link"),
        orientation: c.quat(),
        orientation_covariance: c.mat3(),
        angular_velocity: c.vec3(),
        angular_velocity_covariance: c.mat3(),
        linear_acceleration: c.vec3(),
        linear_acceleration_covariance: c.mat3(),
    }));
    let mut c = Counter::new();
    v.push(Message::Odometry(Box::new(Odometry {
        header: header(42, 500_000_000, "odom"),
        child_frame_id: "base_link".into(),
        pose: PoseWithCovariance {
            pose: c.pose(),
            covariance: c.mat6(),
        },
        twist: TwistWithCovariance {
            twist: c.twist(),
            covariance: c.mat6(),
        },
    })));
    let mut c = Counter::new();
    v.push(Message::JointState(JointState {
        header: header(7, 1, "a"),
        name: vec![
            "front_left_wheel_joint".into(),
            "rear".into(),
            "steer".into(),
        ],
        position: c.vec(3),
        velocity: c.vec(2),
        effort: c.vec(0),
    }));
    let mut c = Counter::new();
    v.push(Message::TwistWithCovarianceStamped(
        TwistWithCovarianceStamped {
            header: header(3, 999_999_999, "base_footprint"),
            twist: TwistWithCovariance {
                twist: c.twist(),
                covariance: c.mat6(),
            },
        },
    ));
    let mut c = Counter::new();
    v.push(Message::PoseWithCovarianceStamped(
        PoseWithCovarianceStamped {
            header: header(0, 0, "map"),
            pose: PoseWithCovariance {
                pose: c.pose(),
                covariance: c.mat6(),
            },
        },
    ));
    let mut c = Counter::new();
    v.push(Message::TwistStamped(TwistStamped {
        header: header(11, 22, "cmd"),
        twist: c.twist(),
    }));
    let mut c = Counter::new();
    v.push(Message::PoseStamped(PoseStamped {
        header: header(12, 34, "world"),
        pose: c.pose(),
    }));
    let mut c = Counter::new();
    v.push(Message::Twist(c.twist()));
    let mut c = Counter::new();
    v.push(Message::NavSatFix(NavSatFix {
        header: header(1_700_000_001, 5, "gps"),
        status: -1,
        service: 2,
        latitude: c.f(),
        longitude: c.f(),
        altitude: c.f(),
        position_covariance: c.mat3(),
        position_covariance_type: 2,
    }));
    let mut c = Counter::new();
    let mut tfs = Vec::new();
    for (parent, child) in [("odom", "base_link"), ("base_link", "imu_link")] {
        tfs.push(TransformStamped {
            header: header(100, 200, parent),
            child_frame_id: child.into(),
            translation: c.vec3(),
            rotation: c.quat(),
        });
    }
    v.push(Message::Tf(tfs));
    v
}

fn golden() -> Vec<(String, Vec<u8>)> {
    let text = include_str!("../fixtures/golden_cdr.txt");
    text.lines()
        .map(|l| {
            let (ty, hex) = l.split_once(' ').expect("TYPE HEX");
            let bytes = (0..hex.len())
                .step_by(2)
                .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).expect("hex"))
                .collect();
            (ty.to_string(), bytes)
        })
        .collect()
}

fn first_difference(a: &[u8], b: &[u8]) -> String {
    let i = a.iter().zip(b).take_while(|(x, y)| x == y).count();
    format!(
        "lengths {} vs {}, first difference at byte {i}",
        a.len(),
        b.len()
    )
}

#[test]
fn sensor_message_payloads_equal_rosbags_bytes() {
    let golden = golden();
    let msgs = messages();
    assert_eq!(golden.len(), msgs.len() + 2, "fixture has the types listed");
    for (msg, (ty, want)) in msgs.iter().zip(&golden) {
        assert_eq!(msg.ros2_type(), ty, "fixture order");
        let got = cdr::encode(msg);
        assert!(got == *want, "{ty}: {}", first_difference(&got, want));
        let kind = MsgKind::from_type_name(ty).expect("known type");
        let back = cdr::decode(kind, want).unwrap_or_else(|e| panic!("{ty}: {e}"));
        assert_eq!(&back, msg, "{ty}: decoding rosbags' bytes");
    }
    // the sizes ROS 2 peers were seen to send for these types
    assert_eq!(golden[0].1.len(), 324, "Imu");
    assert_eq!(golden[1].1.len(), 724, "Odometry");
}

#[test]
fn clock_and_diagnostics_payloads_equal_rosbags_bytes() {
    let golden = golden();
    let (ty, clock) = &golden[golden.len() - 2];
    assert_eq!(ty, msgs::CLOCK_TYPE);
    assert_eq!(msgs::encode_clock(-1), *clock);
    assert_eq!(msgs::decode_clock(clock).unwrap(), -1);
    let (ty, diag) = &golden[golden.len() - 1];
    assert_eq!(ty, msgs::DIAGNOSTIC_ARRAY_TYPE);
    let status = [
        DiagnosticStatus {
            level: Level::Warn,
            name: "reckon_node: filter".into(),
            message: "sensor timeout".into(),
            hardware_id: "none".into(),
            values: vec![
                ("/imu".into(), "used 3".into()),
                ("k".into(), String::new()),
            ],
        },
        DiagnosticStatus {
            level: Level::Ok,
            name: "b".into(),
            message: String::new(),
            hardware_id: String::new(),
            values: vec![],
        },
    ];
    let got = msgs::encode_diagnostics(5_000_000_006, "", &status);
    assert!(got == *diag, "{}", first_difference(&got, diag));
}
