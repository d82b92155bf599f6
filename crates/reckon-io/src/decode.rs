//! One decoder per message type of [`reckon_core::msg`], written once over the [`Wire`]
//! primitives and shared by every wire format that carries these messages.
//!
//! This module owns the *field order* of each message (what follows what, row-major
//! covariances, `x y z w` quaternions); the wire formats own how a primitive is laid out:
//!
//! - [`crate::cdr::CdrReader`]: ROS 2 CDR (alignment counted from the byte after the 4-byte
//!   encapsulation header, little or big endian, `Time` = `int32 sec` + `uint32 nanosec`);
//! - [`crate::ros1bag::Ros1Reader`]: ROS 1 serialisation (packed little-endian, `Header` starts
//!   with a `uint32 seq`, `time` = `uint32 sec` + `uint32 nsec`).
//!
//! The ROS 1 and ROS 2 definitions of the types decoded here have the same fields in the same
//! order; only `Header` differs (ROS 1's `seq`), and [`Wire::header_seq`] covers that.
//! Every primitive names the message field it reads, for the wire's error. Bounds, length
//! limits and stamp checks belong to the wire implementations, so a decoder never panics on
//! bad input: it only propagates the wire's errors.

use nalgebra::{Matrix3, Matrix6, Quaternion, Vector3};
use reckon_core::msg::MsgKind;
use reckon_core::msg::{
    Header, Imu, JointState, Message, NavSatFix, Odometry, Pose, PoseStamped, PoseWithCovariance,
    PoseWithCovarianceStamped, TransformStamped, Twist, TwistStamped, TwistWithCovariance,
    TwistWithCovarianceStamped,
};

/// The primitives of a wire format, read in order from one message payload.
///
/// `field` is the name of the message field being read (for errors only).
pub trait Wire {
    /// Why a payload could not be decoded (names the byte offset).
    type Error;

    /// `uint8`.
    fn u8(&mut self, field: &'static str) -> Result<u8, Self::Error>;
    /// `int8`.
    fn i8(&mut self, field: &'static str) -> Result<i8, Self::Error>;
    /// `uint16`.
    fn u16(&mut self, field: &'static str) -> Result<u16, Self::Error>;
    /// `float64` (non-finite values pass through unchanged).
    fn f64(&mut self, field: &'static str) -> Result<f64, Self::Error>;
    /// `N` consecutive `float64`s (a fixed array, or the fields of a vector); a wire may read
    /// them at once, failing exactly where the element-wise reads would.
    fn f64s<const N: usize>(&mut self, field: &'static str) -> Result<[f64; N], Self::Error> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64(field)?;
        }
        Ok(out)
    }
    /// `string` (invalid UTF-8 is an error).
    fn string(&mut self, field: &'static str) -> Result<String, Self::Error>;
    /// The element count of an unbounded sequence whose elements take at least `min_elem`
    /// bytes each; counts that cannot fit in what is left of the payload are refused here,
    /// before anything is allocated.
    fn seq_len(&mut self, field: &'static str, min_elem: usize) -> Result<usize, Self::Error>;
    /// What a `std_msgs/Header` holds before its stamp (ROS 1: `uint32 seq`, ignored).
    fn header_seq(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
    /// A stamp (`builtin_interfaces/Time` or ROS 1 `time`) in nanoseconds.
    fn stamp(&mut self, field: &'static str) -> Result<i64, Self::Error>;
    /// Called after the last field of a message of type `type_name`: refuses what is left
    /// over when the payload cannot be of this type.
    fn finish(&mut self, type_name: &str) -> Result<(), Self::Error>;
}

/// Decodes one whole message of `kind` from `w`, then lets the wire check what is left.
pub fn message<W: Wire>(w: &mut W, kind: MsgKind, type_name: &str) -> Result<Message, W::Error> {
    let msg = match kind {
        MsgKind::Imu => Message::Imu(imu(w)?),
        MsgKind::Odometry => Message::Odometry(Box::new(Odometry {
            header: header(w)?,
            child_frame_id: w.string("child_frame_id")?,
            pose: pose_cov(w, "pose.pose", "pose.covariance")?,
            twist: twist_cov(w, "twist.twist", "twist.covariance")?,
        })),
        MsgKind::JointState => Message::JointState(JointState {
            header: header(w)?,
            name: string_seq(w, "name")?,
            position: f64_seq(w, "position")?,
            velocity: f64_seq(w, "velocity")?,
            effort: f64_seq(w, "effort")?,
        }),
        MsgKind::Twist => Message::Twist(twist(w, "twist")?),
        MsgKind::TwistStamped => Message::TwistStamped(TwistStamped {
            header: header(w)?,
            twist: twist(w, "twist")?,
        }),
        MsgKind::TwistWithCovarianceStamped => {
            Message::TwistWithCovarianceStamped(TwistWithCovarianceStamped {
                header: header(w)?,
                twist: twist_cov(w, "twist.twist", "twist.covariance")?,
            })
        }
        MsgKind::PoseWithCovarianceStamped => {
            Message::PoseWithCovarianceStamped(PoseWithCovarianceStamped {
                header: header(w)?,
                pose: pose_cov(w, "pose.pose", "pose.covariance")?,
            })
        }
        MsgKind::PoseStamped => Message::PoseStamped(PoseStamped {
            header: header(w)?,
            pose: pose(w, "pose")?,
        }),
        MsgKind::NavSatFix => Message::NavSatFix(NavSatFix {
            header: header(w)?,
            status: w.i8("status.status")?,
            service: w.u16("status.service")?,
            latitude: w.f64("latitude")?,
            longitude: w.f64("longitude")?,
            altitude: w.f64("altitude")?,
            position_covariance: mat3(w, "position_covariance")?,
            position_covariance_type: w.u8("position_covariance_type")?,
        }),
        MsgKind::Tf => Message::Tf(transforms(w)?),
    };
    w.finish(type_name)?;
    Ok(msg)
}

fn imu<W: Wire>(w: &mut W) -> Result<Imu, W::Error> {
    Ok(Imu {
        header: header(w)?,
        orientation: quat(w, "orientation")?,
        orientation_covariance: mat3(w, "orientation_covariance")?,
        angular_velocity: vec3(w, "angular_velocity")?,
        angular_velocity_covariance: mat3(w, "angular_velocity_covariance")?,
        linear_acceleration: vec3(w, "linear_acceleration")?,
        linear_acceleration_covariance: mat3(w, "linear_acceleration_covariance")?,
    })
}

/// `tf2_msgs/TFMessage`: `TransformStamped[] transforms`.
fn transforms<W: Wire>(w: &mut W) -> Result<Vec<TransformStamped>, W::Error> {
    // Each TransformStamped takes at least 4 + 4 + 4 + 4 + 7·8 bytes on either wire.
    let n = w.seq_len("transforms", 72)?;
    let mut v = Vec::with_capacity(n);
    for _ in 0..n {
        v.push(TransformStamped {
            header: header(w)?,
            child_frame_id: w.string("transforms.child_frame_id")?,
            translation: vec3(w, "transforms.transform.translation")?,
            rotation: quat(w, "transforms.transform.rotation")?,
        });
    }
    Ok(v)
}

/// `std_msgs/Header`: (ROS 1 `seq`), `stamp`, `frame_id`.
fn header<W: Wire>(w: &mut W) -> Result<Header, W::Error> {
    w.header_seq()?;
    let stamp_ns = w.stamp("header.stamp")?;
    let frame_id = w.string("header.frame_id")?;
    Ok(Header { stamp_ns, frame_id })
}

fn vec3<W: Wire>(w: &mut W, field: &'static str) -> Result<Vector3<f64>, W::Error> {
    Ok(Vector3::from(w.f64s::<3>(field)?))
}

/// `geometry_msgs/Quaternion`: `x y z w` on the wire.
fn quat<W: Wire>(w: &mut W, field: &'static str) -> Result<Quaternion<f64>, W::Error> {
    let [x, y, z, s] = w.f64s::<4>(field)?;
    Ok(Quaternion::new(s, x, y, z))
}

/// `float64[9]`, row-major on the wire.
fn mat3<W: Wire>(w: &mut W, field: &'static str) -> Result<Matrix3<f64>, W::Error> {
    Ok(Matrix3::from_row_slice(&w.f64s::<9>(field)?))
}

/// `float64[36]`, row-major on the wire.
fn mat6<W: Wire>(w: &mut W, field: &'static str) -> Result<Matrix6<f64>, W::Error> {
    Ok(Matrix6::from_row_slice(&w.f64s::<36>(field)?))
}

fn pose<W: Wire>(w: &mut W, field: &'static str) -> Result<Pose, W::Error> {
    Ok(Pose {
        position: vec3(w, field)?,
        orientation: quat(w, field)?,
    })
}

fn twist<W: Wire>(w: &mut W, field: &'static str) -> Result<Twist, W::Error> {
    Ok(Twist {
        linear: vec3(w, field)?,
        angular: vec3(w, field)?,
    })
}

fn pose_cov<W: Wire>(
    w: &mut W,
    pose_field: &'static str,
    cov_field: &'static str,
) -> Result<PoseWithCovariance, W::Error> {
    Ok(PoseWithCovariance {
        pose: pose(w, pose_field)?,
        covariance: mat6(w, cov_field)?,
    })
}

fn twist_cov<W: Wire>(
    w: &mut W,
    twist_field: &'static str,
    cov_field: &'static str,
) -> Result<TwistWithCovariance, W::Error> {
    Ok(TwistWithCovariance {
        twist: twist(w, twist_field)?,
        covariance: mat6(w, cov_field)?,
    })
}

/// Unbounded `float64[]`.
fn f64_seq<W: Wire>(w: &mut W, field: &'static str) -> Result<Vec<f64>, W::Error> {
    let n = w.seq_len(field, 8)?;
    let mut v = Vec::with_capacity(n);
    for _ in 0..n {
        v.push(w.f64(field)?);
    }
    Ok(v)
}

/// Unbounded `string[]` (each element at least its 4-byte length).
fn string_seq<W: Wire>(w: &mut W, field: &'static str) -> Result<Vec<String>, W::Error> {
    let n = w.seq_len(field, 4)?;
    let mut v = Vec::with_capacity(n);
    for _ in 0..n {
        v.push(w.string(field)?);
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cdr;
    use crate::fixtures::sample_messages;
    use crate::ros1bag;

    /// ROS 1 serialisation by hand (packed little-endian, `seq` in every header, strings
    /// without NUL), for the cross-format test.
    #[derive(Default)]
    struct Ros1Bytes(Vec<u8>);

    impl Ros1Bytes {
        fn u32(&mut self, v: u32) {
            self.0.extend_from_slice(&v.to_le_bytes());
        }
        fn f64s(&mut self, v: &[f64]) {
            for x in v {
                self.0.extend_from_slice(&x.to_le_bytes());
            }
        }
        fn string(&mut self, s: &str) {
            self.u32(s.len() as u32);
            self.0.extend_from_slice(s.as_bytes());
        }
        fn header(&mut self, h: &Header, seq: u32) {
            self.u32(seq);
            let (sec, nsec) = cdr::split_stamp(h.stamp_ns);
            self.u32(sec as u32);
            self.u32(nsec);
            self.string(&h.frame_id);
        }
        fn quat(&mut self, q: &Quaternion<f64>) {
            self.f64s(&[q.i, q.j, q.k, q.w]);
        }
        /// Row-major, as on the wire.
        fn mat<const N: usize>(&mut self, m: &nalgebra::SMatrix<f64, N, N>) {
            for i in 0..N {
                for j in 0..N {
                    self.f64s(&[m[(i, j)]]);
                }
            }
        }
        fn pose(&mut self, p: &Pose) {
            self.f64s(p.position.as_slice());
            self.quat(&p.orientation);
        }
        fn twist(&mut self, t: &Twist) {
            self.f64s(t.linear.as_slice());
            self.f64s(t.angular.as_slice());
        }
        fn f64_seq(&mut self, v: &[f64]) {
            self.u32(v.len() as u32);
            self.f64s(v);
        }
        fn message(&mut self, msg: &Message) {
            match msg {
                Message::Imu(m) => {
                    self.header(&m.header, 1);
                    self.quat(&m.orientation);
                    self.mat(&m.orientation_covariance);
                    self.f64s(m.angular_velocity.as_slice());
                    self.mat(&m.angular_velocity_covariance);
                    self.f64s(m.linear_acceleration.as_slice());
                    self.mat(&m.linear_acceleration_covariance);
                }
                Message::Odometry(m) => {
                    self.header(&m.header, 2);
                    self.string(&m.child_frame_id);
                    self.pose(&m.pose.pose);
                    self.mat(&m.pose.covariance);
                    self.twist(&m.twist.twist);
                    self.mat(&m.twist.covariance);
                }
                Message::JointState(m) => {
                    self.header(&m.header, 3);
                    self.u32(m.name.len() as u32);
                    for n in &m.name {
                        self.string(n);
                    }
                    self.f64_seq(&m.position);
                    self.f64_seq(&m.velocity);
                    self.f64_seq(&m.effort);
                }
                Message::Twist(m) => self.twist(m),
                Message::TwistStamped(m) => {
                    self.header(&m.header, 4);
                    self.twist(&m.twist);
                }
                Message::TwistWithCovarianceStamped(m) => {
                    self.header(&m.header, 5);
                    self.twist(&m.twist.twist);
                    self.mat(&m.twist.covariance);
                }
                Message::PoseWithCovarianceStamped(m) => {
                    self.header(&m.header, 6);
                    self.pose(&m.pose.pose);
                    self.mat(&m.pose.covariance);
                }
                Message::PoseStamped(m) => {
                    self.header(&m.header, 7);
                    self.pose(&m.pose);
                }
                Message::NavSatFix(m) => {
                    self.header(&m.header, 8);
                    self.0.push(m.status as u8);
                    self.0.extend_from_slice(&m.service.to_le_bytes());
                    self.f64s(&[m.latitude, m.longitude, m.altitude]);
                    self.mat(&m.position_covariance);
                    self.0.push(m.position_covariance_type);
                }
                Message::Tf(v) => {
                    self.u32(v.len() as u32);
                    for t in v {
                        self.header(&t.header, 9);
                        self.string(&t.child_frame_id);
                        self.f64s(t.translation.as_slice());
                        self.quat(&t.rotation);
                    }
                }
            }
        }
    }

    /// The ROS 1 name of a kind (`pkg/Type`).
    fn ros1_type(kind: MsgKind) -> String {
        kind.ros2_type().replace("/msg/", "/")
    }

    #[test]
    fn same_message_on_both_wires_decodes_the_same() {
        for mut m in sample_messages() {
            // ROS 1 `time` has unsigned seconds: no stamps before 1970.
            if let Message::Odometry(o) = &mut m {
                o.header.stamp_ns = 1_500_000_000;
            }
            let kind = MsgKind::of(&m);
            let from_cdr = cdr::decode(kind, &cdr::encode(&m)).unwrap();
            let mut ros1 = Ros1Bytes::default();
            ros1.message(&m);
            let ty = ros1_type(kind);
            assert_eq!(ros1bag::ros1_kind(&ty), Some(kind), "{ty}");
            let from_ros1 = ros1bag::decode(&ty, &ros1.0).unwrap().unwrap();
            // Debug text: bit-exact, and NaN equal to itself
            assert_eq!(format!("{from_cdr:?}"), format!("{from_ros1:?}"), "{ty}");
            assert_eq!(format!("{m:?}"), format!("{from_ros1:?}"), "{ty}");
            // every field is required on the ROS 1 wire: any cut is an error, never a panic
            for cut in 0..ros1.0.len() {
                assert!(
                    ros1bag::decode(&ty, &ros1.0[..cut]).is_err(),
                    "{ty} cut {cut}"
                );
            }
            let mut longer = ros1.0.clone();
            longer.push(0);
            let e = ros1bag::decode(&ty, &longer).unwrap_err();
            assert!(e.what.contains("1 trailing bytes"), "{e}");
        }
    }
}
