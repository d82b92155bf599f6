//! The flat column layout per message type: column names, ROS defaults, and messages to and
//! from one row of numbers.

use crate::cdr::MsgKind;
use nalgebra::{Matrix3, Matrix6, Quaternion, Vector3};
use reckon_core::msg::{
    Header, Imu, JointState, Message, NavSatFix, Odometry, Pose, PoseStamped, PoseWithCovariance,
    PoseWithCovarianceStamped, TransformStamped, Twist, TwistStamped, TwistWithCovariance,
    TwistWithCovarianceStamped,
};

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
pub(super) fn flat_defaults(kind: MsgKind) -> Vec<f64> {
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
pub(super) fn to_flat(msg: &Message, tf_index: usize) -> Vec<f64> {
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

pub(super) fn from_flat(kind: MsgKind, header: Header, child: String, v: &[f64]) -> Message {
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
        MsgKind::Odometry => Message::Odometry(Box::new(Odometry {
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
        })),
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
