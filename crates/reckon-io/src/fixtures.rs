//! Small fixtures for tests, benchmarks and fuzzing: one message of every type with awkward
//! values, and synthetic recordings of a given length. Not used by the readers or writers.

use nalgebra::{Matrix3, Matrix6, Quaternion, Vector3};
use reckon_core::msg::{
    Header, Imu, JointState, Message, NavSatFix, Odometry, Pose, PoseStamped, PoseWithCovariance,
    PoseWithCovarianceStamped, Record, TransformStamped, Twist, TwistStamped, TwistWithCovariance,
    TwistWithCovarianceStamped,
};

fn header(stamp_ns: i64, frame: &str) -> Header {
    Header {
        stamp_ns,
        frame_id: frame.into(),
    }
}

/// One message of every type, with awkward values: non-ASCII strings, empty arrays,
/// NaN and ±inf, negative stamps, asymmetric covariances (to catch row/column swaps).
pub fn sample_messages() -> Vec<Message> {
    let mut cov6 = Matrix6::zeros();
    for i in 0..6 {
        for j in 0..6 {
            cov6[(i, j)] = (i * 6 + j) as f64 + 0.5;
        }
    }
    let cov3 = Matrix3::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0);
    let pose = Pose {
        position: Vector3::new(1.0, -2.0, 3.5),
        orientation: Quaternion::new(0.9, 0.1, -0.2, 0.3),
    };
    let twist = Twist {
        linear: Vector3::new(0.5, 0.25, -0.125),
        angular: Vector3::new(0.01, -0.02, 0.03),
    };
    vec![
        Message::Imu(Imu {
            header: header(1_700_000_000_123_456_789, "imu_link"),
            orientation: Quaternion::new(1.0, 0.0, 0.0, 0.0),
            orientation_covariance: cov3,
            angular_velocity: Vector3::new(0.1, 0.2, f64::NAN),
            angular_velocity_covariance: cov3 * 2.0,
            linear_acceleration: Vector3::new(0.0, f64::INFINITY, 9.81),
            linear_acceleration_covariance: cov3 * -1.0,
        }),
        Message::Odometry(Box::new(Odometry {
            header: header(-1_500_000_000, "odom"),
            child_frame_id: "base_link".into(),
            pose: PoseWithCovariance {
                pose: pose.clone(),
                covariance: cov6,
            },
            twist: TwistWithCovariance {
                twist: twist.clone(),
                covariance: cov6.transpose(),
            },
        })),
        Message::JointState(JointState {
            header: header(5, ""),
            name: vec!["fl".into(), "front_right_wheel".into(), "é".into()],
            position: vec![1.0, 2.0, 3.0],
            velocity: vec![],
            effort: vec![-1.0],
        }),
        Message::Twist(twist.clone()),
        Message::TwistStamped(TwistStamped {
            header: header(7, "base_link"),
            twist: twist.clone(),
        }),
        Message::TwistWithCovarianceStamped(TwistWithCovarianceStamped {
            header: header(8, "b"),
            twist: TwistWithCovariance {
                twist: twist.clone(),
                covariance: cov6,
            },
        }),
        Message::PoseWithCovarianceStamped(PoseWithCovarianceStamped {
            header: header(9, "map"),
            pose: PoseWithCovariance {
                pose: pose.clone(),
                covariance: cov6,
            },
        }),
        Message::PoseStamped(PoseStamped {
            header: header(10, "abc"),
            pose,
        }),
        Message::NavSatFix(NavSatFix {
            header: header(11, "gps"),
            status: -1,
            service: 9,
            latitude: 53.5,
            longitude: 9.9,
            altitude: 12.0,
            position_covariance: cov3,
            position_covariance_type: 2,
        }),
        Message::Tf(vec![
            TransformStamped {
                header: header(12, "base_link"),
                child_frame_id: "imu_link".into(),
                translation: Vector3::new(0.0, -0.3, 0.52),
                rotation: Quaternion::new(0.5, 0.5, -0.5, 0.5),
            },
            TransformStamped {
                header: header(13, "odom"),
                child_frame_id: "base_link".into(),
                translation: Vector3::new(1.0, 2.0, 3.0),
                rotation: Quaternion::identity(),
            },
        ]),
    ]
}

/// [`sample_messages`] as records, one topic per type (`/sample/<Type>`), log times 1 ms apart
/// starting at 1 s.
pub fn sample_records() -> Vec<Record> {
    sample_messages()
        .into_iter()
        .enumerate()
        .map(|(i, msg)| {
            let ty = msg
                .ros2_type()
                .rsplit('/')
                .next()
                .unwrap_or("x")
                .to_string();
            Record {
                topic: format!("/sample/{ty}"),
                log_time_ns: 1_000_000_000 + i as i64 * 1_000_000,
                msg,
            }
        })
        .collect()
}

/// A synthetic drive in log-time order: `/imu` at `imu_hz` and `/odometry/wheel` at `odom_hz`
/// for `duration_s`, a vehicle on a circle of radius 20 m at 2 m/s. Generated lazily, so
/// recordings of any length can be written in constant memory.
pub fn synthetic_drive(duration_s: f64, imu_hz: f64, odom_hz: f64) -> impl Iterator<Item = Record> {
    let t0: i64 = 1_700_000_000_000_000_000;
    let n_imu = (duration_s * imu_hz).floor() as i64;
    let n_odom = (duration_s * odom_hz).floor() as i64;
    let dt_imu = reckon_core::time::s_to_ns(1.0 / imu_hz);
    let dt_odom = reckon_core::time::s_to_ns(1.0 / odom_hz);
    let (mut i, mut j) = (0i64, 0i64);
    let (v, r) = (2.0f64, 20.0f64);
    let w = v / r;
    let mut cov3 = Matrix3::zeros();
    cov3[(0, 0)] = 1e-4;
    cov3[(1, 1)] = 1e-4;
    cov3[(2, 2)] = 1e-4;
    let cov6 = Matrix6::from_diagonal_element(1e-3);
    std::iter::from_fn(move || {
        let ti = if i < n_imu { Some(i * dt_imu) } else { None };
        let tj = if j < n_odom { Some(j * dt_odom) } else { None };
        let use_imu = match (ti, tj) {
            (Some(a), Some(b)) => a <= b,
            (Some(_), None) => true,
            (None, Some(_)) => false,
            (None, None) => return None,
        };
        if use_imu {
            let t = ti.unwrap_or(0);
            i += 1;
            let yaw = w * reckon_core::time::ns_to_s(t);
            let (s, c) = (yaw / 2.0).sin_cos();
            Some(Record {
                topic: reckon_core::msg::topics::IMU.into(),
                log_time_ns: t0 + t,
                msg: Message::Imu(Imu {
                    header: Header {
                        stamp_ns: t0 + t,
                        frame_id: "imu_link".into(),
                    },
                    orientation: Quaternion::new(c, 0.0, 0.0, s),
                    orientation_covariance: cov3,
                    angular_velocity: Vector3::new(0.0, 0.0, w),
                    angular_velocity_covariance: cov3,
                    linear_acceleration: Vector3::new(0.0, v * w, 9.81),
                    linear_acceleration_covariance: cov3,
                }),
            })
        } else {
            let t = tj.unwrap_or(0);
            j += 1;
            let yaw = w * reckon_core::time::ns_to_s(t);
            let (s, c) = (yaw / 2.0).sin_cos();
            Some(Record {
                topic: reckon_core::msg::topics::WHEEL_ODOM.into(),
                log_time_ns: t0 + t,
                msg: Message::Odometry(Box::new(Odometry {
                    header: Header {
                        stamp_ns: t0 + t,
                        frame_id: "odom".into(),
                    },
                    child_frame_id: "base_link".into(),
                    pose: PoseWithCovariance {
                        pose: Pose {
                            position: Vector3::new(r * yaw.sin(), r * (1.0 - yaw.cos()), 0.0),
                            orientation: Quaternion::new(c, 0.0, 0.0, s),
                        },
                        covariance: cov6,
                    },
                    twist: TwistWithCovariance {
                        twist: Twist {
                            linear: Vector3::new(v, 0.0, 0.0),
                            angular: Vector3::new(0.0, 0.0, w),
                        },
                        covariance: cov6,
                    },
                })),
            })
        }
    })
}
