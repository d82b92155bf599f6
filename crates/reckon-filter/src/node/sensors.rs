//! Turning one routed sensor message (odometry, twist, pose, IMU) into queued measurement
//! parts: validation, differential/relative bookkeeping, frame transforms.

use super::validate::{validate_pose, validate_twist};
use super::{Node, PartKind, unit_or_identity};
use crate::config::{SensorConfig, SensorKind};
use crate::prepare::*;
use crate::state::*;
use nalgebra::{Isometry3, Matrix3, Matrix6, Translation3, UnitQuaternion, Vector3};
use reckon_core::msg::{Message, Record};
use reckon_core::time::ns_to_s;

impl Node {
    pub(super) fn handle_sensor(&mut self, si: usize, rec: &Record) {
        let sensors = std::sync::Arc::clone(&self.sensors);
        let sensor = &sensors[si];
        match (&sensor.kind, &rec.msg) {
            (SensorKind::Odom, Message::Odometry(o)) => self.handle_odometry(si, sensor, rec, o),
            (SensorKind::Twist, Message::TwistWithCovarianceStamped(t)) => {
                self.handle_twist(si, sensor, rec, t)
            }
            (SensorKind::Pose, Message::PoseWithCovarianceStamped(p)) => {
                self.handle_pose(si, sensor, rec, p)
            }
            (SensorKind::Imu, Message::Imu(m)) => self.handle_imu(si, sensor, rec, m),
            _ => self.skip(
                &rec.topic,
                &format!(
                    "message type {} does not fit {}",
                    rec.msg.ros2_type(),
                    sensor.name()
                ),
            ),
        }
    }

    /// The front of an odometry, twist or pose message: a failed validation skips it; a stamp
    /// older than the last one of any of its configured parts drops it (every configured
    /// part's stamp is recorded either way); otherwise it gets a new message id.
    fn admit(
        &mut self,
        si: usize,
        rec: &Record,
        valid: Result<(), String>,
        parts: &[(bool, PartKind)],
    ) -> Option<u64> {
        if let Err(why) = valid {
            self.skip(&rec.topic, &why);
            return None;
        }
        let mut in_order = true;
        for &(on, part) in parts {
            in_order &= !on || self.check_stamp(si, part, rec.stamp_ns());
        }
        if !in_order {
            self.stamp_went_back(rec);
            return None;
        }
        Some(self.new_message(&rec.topic))
    }

    /// An odometry message: its pose and twist parts (each if configured), validated together.
    fn handle_odometry(
        &mut self,
        si: usize,
        sensor: &SensorConfig,
        rec: &Record,
        o: &reckon_core::msg::Odometry,
    ) {
        let stamp = rec.stamp_ns();
        let pose_on = sensor.config[..6].iter().any(|&b| b);
        let twist_on = sensor.config[6..12].iter().any(|&b| b);
        // validate everything used first: a bad part skips the whole message
        let st = &mut self.sensor_state[si];
        let valid = validate_pose(
            pose_on.then_some((&o.pose.pose, &o.pose.covariance)),
            &sensor.config,
            &mut st.pose_cov,
        )
        .and_then(|_| {
            validate_twist(
                twist_on.then_some((&o.twist.twist, &o.twist.covariance)),
                &sensor.config,
                &mut st.twist_cov,
            )
        });
        let parts = [(pose_on, PartKind::Pose), (twist_on, PartKind::Twist)];
        let Some(id) = self.admit(si, rec, valid, &parts) else {
            return;
        };
        if pose_on {
            self.pose_part(
                si,
                sensor,
                id,
                stamp,
                &o.header.frame_id,
                &o.child_frame_id,
                &o.pose.pose.position,
                &o.pose.pose.orientation,
                &o.pose.covariance,
            );
        }
        if twist_on {
            let frame = o.child_frame_id.clone();
            self.twist_part(
                sensor,
                id,
                stamp,
                &frame,
                &o.twist.twist.linear,
                &o.twist.twist.angular,
                &o.twist.covariance,
            );
        }
        self.close_if_empty(id, "no transform to the target frame");
    }

    /// A twist-with-covariance message.
    fn handle_twist(
        &mut self,
        si: usize,
        sensor: &SensorConfig,
        rec: &Record,
        t: &reckon_core::msg::TwistWithCovarianceStamped,
    ) {
        let stamp = rec.stamp_ns();
        let valid = validate_twist(
            Some((&t.twist.twist, &t.twist.covariance)),
            &sensor.config,
            &mut self.sensor_state[si].twist_cov,
        );
        let Some(id) = self.admit(si, rec, valid, &[(true, PartKind::Twist)]) else {
            return;
        };
        self.twist_part(
            sensor,
            id,
            stamp,
            &t.header.frame_id,
            &t.twist.twist.linear,
            &t.twist.twist.angular,
            &t.twist.covariance,
        );
        self.close_if_empty(id, "no transform to the target frame");
    }

    /// A pose-with-covariance message.
    fn handle_pose(
        &mut self,
        si: usize,
        sensor: &SensorConfig,
        rec: &Record,
        p: &reckon_core::msg::PoseWithCovarianceStamped,
    ) {
        let stamp = rec.stamp_ns();
        let valid = validate_pose(
            Some((&p.pose.pose, &p.pose.covariance)),
            &sensor.config,
            &mut self.sensor_state[si].pose_cov,
        );
        let Some(id) = self.admit(si, rec, valid, &[(true, PartKind::Pose)]) else {
            return;
        };
        self.pose_part(
            si,
            sensor,
            id,
            stamp,
            &p.header.frame_id,
            "",
            &p.pose.pose.position,
            &p.pose.pose.orientation,
            &p.pose.covariance,
        );
        self.close_if_empty(id, "no transform to the target frame");
    }

    #[allow(clippy::too_many_arguments)]
    fn pose_part(
        &mut self,
        si: usize,
        sensor: &SensorConfig,
        id: u64,
        stamp: i64,
        frame_id: &str,
        child_frame: &str,
        position: &Vector3<f64>,
        orientation: &nalgebra::Quaternion<f64>,
        cov: &Matrix6<f64>,
    ) {
        let q = unit_or_identity(orientation);
        let mut pose = Isometry3::from_parts(Translation3::from(*position), q);
        let mut cov = *cov;
        if sensor.pose_use_child_frame && !child_frame.is_empty() {
            let Some(child_from_base) = self.lookup_from_base(child_frame) else {
                return;
            };
            pose *= child_from_base;
            let rc = child_from_base.rotation.to_rotation_matrix().into_inner();
            let mut c6 = Matrix6::zeros();
            c6.fixed_view_mut::<3, 3>(0, 0).copy_from(&rc);
            c6.fixed_view_mut::<3, 3>(3, 3).copy_from(&rc);
            cov = c6.transpose() * cov * c6;
        }
        if sensor.differential {
            let prev = self.sensor_state[si].previous.replace((pose, cov, stamp));
            let Some((p0, c0, t0)) = prev else {
                return; // the first message only primes differential mode
            };
            let dt = ns_to_s(stamp - t0);
            if !(dt > 0.0) {
                return;
            }
            let mask = pose_mask_to_twist(&sensor.config);
            let m = self.differential_measurement(
                differential_twist(&p0, &pose, &c0, &cov, dt),
                &mask,
                sensor.pose_rejection_threshold,
            );
            self.enqueue(id, stamp, m);
            return;
        }
        if sensor.relative {
            let origin = *self.sensor_state[si].relative_origin.get_or_insert(pose);
            pose = origin.inverse() * pose;
        }
        let world = self.config.world_frame.clone();
        let Some(world_from_frame) = self.lookup(&world, frame_id) else {
            return;
        };
        let m = pose_measurement(
            &pose.translation.vector,
            &pose.rotation,
            &cov,
            &sensor.config,
            &world_from_frame,
            sensor.pose_rejection_threshold,
        );
        self.enqueue(id, stamp, m);
    }

    #[allow(clippy::too_many_arguments)]
    fn twist_part(
        &mut self,
        sensor: &SensorConfig,
        id: u64,
        stamp: i64,
        frame: &str,
        linear: &Vector3<f64>,
        angular: &Vector3<f64>,
        cov: &Matrix6<f64>,
    ) {
        let Some(base_from_sensor) = self.lookup_base_from(frame) else {
            return;
        };
        let mut m = twist_measurement(
            linear,
            angular,
            cov,
            &sensor.config,
            &base_from_sensor,
            &self.state_omega(),
            sensor.twist_rejection_threshold,
        );
        // the preset's stop rule: a wheel reading of speed 0 says the acceleration is 0
        let stop_var = self
            .config
            .preset_rules
            .as_ref()
            .map_or(0.0, |r| r.stop_acceleration_variance);
        if stop_var > 0.0 && sensor.config[VX] && *linear == Vector3::zeros() {
            for i in [AX, AY] {
                m.mask[i] = true;
                m.z[i] = 0.0;
                m.r[(i, i)] = stop_var;
            }
        }
        self.enqueue(id, stamp, m);
    }

    pub(super) fn state_omega(&self) -> Vector3<f64> {
        let x = self.filter.state();
        Vector3::new(x[VROLL], x[VPITCH], x[VYAW])
    }

    fn handle_imu(
        &mut self,
        si: usize,
        sensor: &SensorConfig,
        rec: &Record,
        m: &reckon_core::msg::Imu,
    ) {
        let topic = rec.topic.as_str();
        let stamp = rec.stamp_ns();
        let Some(parts) = self.imu_parts(si, sensor, topic, m) else {
            return;
        };
        let ImuParts {
            orient_on,
            rate_on,
            acc_on,
            q_imu,
        } = parts;
        let ok = (!orient_on || self.check_stamp(si, PartKind::Pose, stamp))
            && (!rate_on || self.check_stamp(si, PartKind::Twist, stamp))
            && (!acc_on || self.check_stamp(si, PartKind::Accel, stamp));
        if !ok {
            self.stamp_went_back(rec);
            return;
        }
        let Some(base_from_imu) = self.lookup_base_from(&m.header.frame_id) else {
            let why = format!(
                "no transform {} ← {}",
                self.config.base_link_frame, m.header.frame_id
            );
            self.skip(topic, &why);
            return;
        };
        let id = self.new_message(topic);
        if orient_on && let Some(q) = q_imu {
            self.enqueue_imu_orientation(si, id, stamp, &q, &base_from_imu, m);
        }
        let cfg = &sensor.config;
        if rate_on {
            // the initial rest's bias (preset rules; zero otherwise, and then not touched)
            let rate = if self.config.preset_rules.is_some() {
                m.angular_velocity - self.gyro_bias
            } else {
                m.angular_velocity
            };
            let meas = imu_angular_measurement(
                &rate,
                &m.angular_velocity_covariance,
                cfg,
                &base_from_imu,
                sensor.twist_rejection_threshold,
            );
            self.enqueue(id, stamp, meas);
        }
        if acc_on {
            let g_s = if sensor.remove_gravitational_acceleration {
                let world_from_base = crate::model::rotation(self.filter.state());
                gravity_in_sensor(
                    q_imu.as_ref(),
                    sensor.relative,
                    &base_from_imu,
                    &world_from_base,
                    self.config.gravitational_acceleration,
                )
            } else {
                Vector3::zeros()
            };
            let meas = imu_acceleration_measurement(
                &m.linear_acceleration,
                &m.linear_acceleration_covariance,
                cfg,
                &base_from_imu,
                &g_s,
                &self.state_omega(),
                &self.angular_accel,
                sensor.linear_acceleration_rejection_threshold,
            );
            self.enqueue(id, stamp, meas);
        }
        self.close_if_empty(id, "nothing to fuse");
    }

    /// Which of an IMU message's parts are fused (configured, with a covariance, finite and
    /// with a valid covariance) and its orientation when one is needed; `None` (the message
    /// skipped, with the reason) when a used part is bad or no part is left.
    fn imu_parts(
        &mut self,
        si: usize,
        sensor: &SensorConfig,
        topic: &str,
        m: &reckon_core::msg::Imu,
    ) -> Option<ImuParts> {
        let cfg = &sensor.config;
        let has = |c: &Matrix3<f64>| (c[(0, 0)] + 1.0).abs() > 1e-9;
        let orient_on = cfg[ROLL..=YAW].iter().any(|&b| b) && has(&m.orientation_covariance);
        let rate_on = cfg[VROLL..=VYAW].iter().any(|&b| b) && has(&m.angular_velocity_covariance);
        let acc_on = cfg[AX..=AZ].iter().any(|&b| b) && has(&m.linear_acceleration_covariance);
        // orientation is also needed for gravity removal when the IMU gives one
        let orientation_given = has(&m.orientation_covariance);
        let mut q_imu = None;
        if orientation_given && (orient_on || (acc_on && sensor.remove_gravitational_acceleration))
        {
            let q = &m.orientation;
            let parts = [q.w, q.i, q.j, q.k];
            if !parts.iter().all(|v| v.is_finite()) {
                self.skip(topic, "non-finite orientation");
                return None;
            }
            q_imu = Some(unit_or_identity(q));
        }
        type Check<'a> = (bool, &'a Matrix3<f64>, &'a [f64; 3], usize, &'a str);
        let checks: [Check; 3] = [
            (
                orient_on,
                &m.orientation_covariance,
                &[0.0; 3],
                ROLL,
                "orientation",
            ),
            (
                rate_on,
                &m.angular_velocity_covariance,
                &[
                    m.angular_velocity.x,
                    m.angular_velocity.y,
                    m.angular_velocity.z,
                ],
                VROLL,
                "angular velocity",
            ),
            (
                acc_on,
                &m.linear_acceleration_covariance,
                &[
                    m.linear_acceleration.x,
                    m.linear_acceleration.y,
                    m.linear_acceleration.z,
                ],
                AX,
                "linear acceleration",
            ),
        ];
        for (part, (on, cov, vals, off, what)) in checks.into_iter().enumerate() {
            if !on {
                continue;
            }
            if !vals.iter().all(|v| v.is_finite()) {
                self.skip(topic, &format!("non-finite {what}"));
                return None;
            }
            let memo = &mut self.sensor_state[si].imu_cov[part];
            if let Err(why) = memo.check(cov, &cfg[off..off + 3]) {
                self.skip(topic, &format!("{what} covariance: {why}"));
                return None;
            }
        }
        if !(orient_on || rate_on || acc_on) {
            self.skip(topic, "no fusable field (covariance −1 or not configured)");
            return None;
        }
        Some(ImuParts {
            orient_on,
            rate_on,
            acc_on,
            q_imu,
        })
    }

    /// Queues the IMU's orientation `q` (in base_link through the mount; relative to the first
    /// when the sensor is relative), or with `differential` the twist between it and the
    /// previous one.
    fn enqueue_imu_orientation(
        &mut self,
        si: usize,
        id: u64,
        stamp: i64,
        q: &UnitQuaternion<f64>,
        base_from_imu: &Isometry3<f64>,
        m: &reckon_core::msg::Imu,
    ) {
        let sensors = std::sync::Arc::clone(&self.sensors);
        let sensor = &sensors[si];
        let cfg = &sensor.config;
        let q = *q;
        let q_used = if sensor.relative {
            let origin = self.sensor_state[si]
                .relative_origin
                .get_or_insert(Isometry3::from_parts(Translation3::identity(), q))
                .rotation;
            origin.inverse() * q
        } else {
            q
        };
        let cached = self.sensor_state[si]
            .mount
            .filter(|m| m.rotation == base_from_imu.rotation);
        let mount = cached.unwrap_or_else(|| MountRpy::of(base_from_imu));
        self.sensor_state[si].mount = Some(mount);
        let (rpy, rz) = imu_orientation_rpy_with(&q_used, &mount);
        if sensor.differential {
            let pose = Isometry3::from_parts(
                Translation3::identity(),
                reckon_core::rotation::quat_from_rpy(rpy[0], rpy[1], rpy[2]),
            );
            let mut c6 = Matrix6::zeros();
            c6.fixed_view_mut::<3, 3>(3, 3)
                .copy_from(&(rz * m.orientation_covariance * rz.transpose()));
            let prev = self.sensor_state[si].previous.replace((pose, c6, stamp));
            if let Some((p0, c0, t0)) = prev {
                let dt = ns_to_s(stamp - t0);
                if dt > 0.0 {
                    let mut mask = pose_mask_to_twist(&[
                        false, false, false, cfg[ROLL], cfg[PITCH], cfg[YAW], false, false, false,
                        false, false, false, false, false, false,
                    ]);
                    mask[VX] = false;
                    let meas = self.differential_measurement(
                        differential_twist(&p0, &pose, &c0, &c6, dt),
                        &mask,
                        sensor.pose_rejection_threshold,
                    );
                    self.enqueue(id, stamp, meas);
                }
            }
        } else {
            let meas = imu_orientation_measurement(
                &rpy,
                &rz,
                &m.orientation_covariance,
                cfg,
                sensor.pose_rejection_threshold,
            );
            self.enqueue(id, stamp, meas);
        }
    }

    /// The twist `(v, ω, Σ)` found between two poses of a `differential` sensor as a
    /// measurement: already in base_link, gated at the pose threshold.
    fn differential_measurement(
        &self,
        (v, w, c): (Vector3<f64>, Vector3<f64>, Matrix6<f64>),
        mask: &Mask,
        threshold: f64,
    ) -> crate::measurement::Measurement {
        twist_measurement(
            &v,
            &w,
            &c,
            mask,
            &Isometry3::identity(),
            &self.state_omega(),
            threshold,
        )
    }
}

/// The parts of an IMU message that are fused, and its orientation (unit) when one is used.
struct ImuParts {
    orient_on: bool,
    rate_on: bool,
    acc_on: bool,
    q_imu: Option<UnitQuaternion<f64>>,
}
