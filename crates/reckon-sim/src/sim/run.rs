//! One simulation run's state and its events: the physics between events, and one method per
//! sensor that takes its sample and builds its record (each sensor draws from its own random
//! stream, so the order of the calls at one stamp only orders the records).

use super::{
    BASE_FRAME, CONTROL_RATE_HZ, Clock, IMU_FRAME, MAX_STEP_S, ODOM_FRAME, SimSummary,
    SteeringSensor, header, normal, rec, stream,
};
use crate::driver::Driver;
use crate::imu::{ImuModel, ImuSpec};
use crate::scenario::{EncoderConfig, Route, Scenario};
use nalgebra::{Matrix3, Matrix6, Quaternion, UnitQuaternion, Vector3};
use rand::RngExt;
use rand_pcg::Pcg64Mcg;
use reckon_core::Record;
use reckon_core::msg::{
    Imu, JointState, Message, Odometry, Pose, PoseWithCovariance, TransformStamped, Twist,
    TwistWithCovariance, topics,
};
use reckon_core::rotation::quat_from_yaw;
use reckon_core::time::{ns_to_s, s_to_ns};
use reckon_vehicle::dynamics::{AxleFriction, Controls, VehicleModel, VehicleParams, VehicleState};
use reckon_vehicle::odometry::{WheelOdometry, WheelOdometryConfig, WheelSample};
use reckon_vehicle::{AckermannGeometry, STEERING_JOINT, WHEEL_JOINTS, WHEEL_STEER_JOINTS};
use std::f64::consts::PI;

/// The encoders' counting state between samples.
struct EncoderState {
    /// Measured (slipping) wheel angles, rad.
    meas_angle: [f64; 4],
    /// True wheel angles at the last sample, rad.
    last_true_angle: [f64; 4],
    last_ticks: Option<[i64; 4]>,
    last_ns: i64,
}

/// A run in progress.
pub(super) struct Run<'s> {
    scenario: &'s Scenario,
    seed: u64,
    params: VehicleParams,
    geometry: AckermannGeometry,
    model: VehicleModel,
    driver: Driver,
    /// The scenario's own duration, if it sets one.
    explicit_end: Option<f64>,
    t_cap_ns: i64,
    rng_imu: Pcg64Mcg,
    rng_enc: Pcg64Mcg,
    rng_steer: Pcg64Mcg,
    rng_gnss: Pcg64Mcg,
    imu_spec: ImuSpec,
    imu_model: ImuModel,
    base_from_imu: UnitQuaternion<f64>,
    odo: WheelOdometry,
    steer_sensor: SteeringSensor,
    pub(super) clk_ctrl: Clock,
    pub(super) clk_truth: Clock,
    pub(super) clk_enc: Clock,
    pub(super) clk_steer: Clock,
    pub(super) clk_imu: Clock,
    pub(super) clk_gnss: Option<Clock>,
    pub(super) clk_bus: Option<Clock>,
    rng_bus: Pcg64Mcg,
    rng_outlier: Pcg64Mcg,
    /// The GNSS multipath burst in progress: when it ends (s).
    burst_until: Option<f64>,
    /// The fixes' correlated error (`gnss.correlation_s`), per axis, at the last fix.
    gnss_error: Option<[f64; 3]>,
    /// The reported σ's log process (`gnss.reported_sigma`, unit variance) at the last fix,
    /// and its random stream.
    log_sigma: Option<f64>,
    rng_sigma: Pcg64Mcg,
    /// With `gnss.reported_sigma`'s change chain: whether the receiver's solution changed at
    /// the last fix, and the unit error (per axis) that fix carried, held until the next change.
    sigma_changed: bool,
    held_error: Option<[f64; 3]>,
    /// The anisotropy's unit process (`gnss.reported_sigma.log_anisotropy_spread`), and the
    /// last fix's horizontal error in the scenario's frame (held between changes: the axes may
    /// turn with the vehicle, the error stays where it is).
    log_aniso: Option<f64>,
    held_world: Option<[f64; 2]>,
    outages: Vec<(f64, f64)>,
    state: VehicleState,
    controls: Controls,
    encoder: EncoderState,
    latest_steer: Option<f64>,
    /// The gyro's heading change since the last wheel odometry step (trapezoid rule), rad.
    gyro_heading_acc: f64,
    last_gyro_z: Option<f64>,
    /// The true yaw at the previous IMU sample (for `gyro_sampling = "interval-mean"`).
    last_imu_yaw: Option<f64>,
    t_ns: i64,
    finished_at: Option<i64>,
}

impl<'s> Run<'s> {
    pub(super) fn new(scenario: &'s Scenario, seed: u64) -> Self {
        let params = scenario.vehicle_params();
        let geometry = params.geometry;
        let model = VehicleModel::new(params.clone());
        let route = scenario.route_resolved().unwrap_or(Route::Commands {
            commands: vec![],
            end_s: 0.0,
        });
        let path_route = matches!(route, Route::Path { .. });
        let driver = Driver::new(&route, geometry, params.max_decel_mps2);
        let explicit_end = scenario.duration_s;
        let t_end_s = scenario.duration_s();
        // a path without an explicit duration ends 5 s after the last lap (hard cap 3× estimate)
        let t_cap_ns = s_to_ns(if path_route && explicit_end.is_none() {
            3.0 * t_end_s
        } else {
            t_end_s
        });
        let mut rng_imu = stream(seed, 1);
        let imu_spec = ImuSpec::from_config(&scenario.imu);
        let imu_model = ImuModel::new(imu_spec.clone(), &mut rng_imu);
        let enc = &scenario.encoders;
        let odo = wheel_odometry(geometry, enc, scenario.steering.noise_rad, &imu_spec);
        Self {
            scenario,
            seed,
            geometry,
            model,
            driver,
            explicit_end,
            t_cap_ns,
            rng_imu,
            rng_enc: stream(seed, 2),
            rng_steer: stream(seed, 3),
            rng_gnss: stream(seed, 4),
            base_from_imu: imu_spec.base_from_imu(),
            imu_model,
            odo,
            steer_sensor: SteeringSensor {
                side: 0.0,
                half_play: 0.5 * scenario.steering.backlash_rad,
                gain: scenario.steering.gain_error,
                offset: scenario.steering.offset_rad,
                noise: scenario.steering.noise_rad,
            },
            clk_ctrl: Clock::new(CONTROL_RATE_HZ),
            clk_truth: Clock::new(scenario.truth.rate_hz),
            clk_enc: Clock::new(enc.rate_hz),
            clk_steer: Clock::new(scenario.steering.rate_hz),
            clk_imu: Clock::new(imu_spec.rate_hz),
            clk_gnss: scenario.gnss.as_ref().map(|g| Clock::new(g.rate_hz)),
            clk_bus: scenario.vehicle_bus.as_ref().map(|b| Clock::new(b.rate_hz)),
            rng_bus: stream(seed, 5),
            rng_outlier: stream(seed, 6),
            burst_until: None,
            gnss_error: None,
            log_sigma: None,
            rng_sigma: stream(seed, 7),
            sigma_changed: true,
            held_error: None,
            log_aniso: None,
            held_world: None,
            outages: scenario.gnss_outages(),
            imu_spec,
            params,
            state: match scenario.route.start_pose {
                Some([x, y, yaw]) => VehicleState {
                    x,
                    y,
                    yaw,
                    ..VehicleState::default()
                },
                None => VehicleState::default(),
            },
            controls: Controls::default(),
            encoder: EncoderState {
                meas_angle: [0.0; 4],
                last_true_angle: [0.0; 4],
                last_ticks: None,
                last_ns: 0,
            },
            latest_steer: None,
            gyro_heading_acc: 0.0,
            last_gyro_z: None,
            last_imu_yaw: None,
            t_ns: 0,
            finished_at: None,
        }
    }

    /// Ends the run after its last event at or before `t_ns` (if it does not end sooner).
    pub(super) fn stop_at(&mut self, t_ns: i64) {
        self.t_cap_ns = self.t_cap_ns.min(t_ns);
    }

    /// `/tf_static`: base_link → imu_link.
    pub(super) fn tf_static(&self) -> Record {
        rec(
            topics::TF_STATIC,
            0,
            Message::Tf(vec![TransformStamped {
                header: header(0, BASE_FRAME),
                child_frame_id: IMU_FRAME.into(),
                translation: self.imu_spec.lever_arm_m,
                rotation: self.base_from_imu.into_inner(),
            }]),
        )
    }

    /// The next stamp any clock fires at, or `None` when the run is over (past its duration,
    /// or 5 s after the driver finished a route without a duration).
    pub(super) fn next_event(&self) -> Option<i64> {
        let mut next = self
            .clk_ctrl
            .next_ns()
            .min(self.clk_truth.next_ns())
            .min(self.clk_enc.next_ns())
            .min(self.clk_steer.next_ns())
            .min(self.clk_imu.next_ns());
        if let Some(c) = &self.clk_gnss {
            next = next.min(c.next_ns());
        }
        if let Some(c) = &self.clk_bus {
            next = next.min(c.next_ns());
        }
        if next > self.t_cap_ns {
            return None;
        }
        if let Some(f) = self.finished_at
            && next > f + 5_000_000_000
        {
            return None;
        }
        Some(next)
    }

    /// The vehicle's physics up to `next`, in steps of at most [`MAX_STEP_S`].
    pub(super) fn physics_to(&mut self, next: i64) {
        let h_max_ns = s_to_ns(MAX_STEP_S);
        while self.t_ns < next {
            let h = (next - self.t_ns).min(h_max_ns);
            let mu = self.friction_under_axles();
            self.model
                .step(&mut self.state, self.controls, mu, ns_to_s(h));
            self.t_ns += h;
        }
    }

    /// The floor's friction under the fixed axle and under the steered one.
    fn friction_under_axles(&self) -> AxleFriction {
        let mu_default = self.params.friction;
        let floor = &self.scenario.floor;
        if floor.friction_patches.is_empty() {
            return AxleFriction {
                fixed: mu_default,
                steered: mu_default,
            };
        }
        let (sy, cy) = self.state.yaw.sin_cos();
        let xs = self.geometry.steered_axle_x();
        AxleFriction {
            fixed: floor.friction_at(self.state.x, self.state.y, mu_default),
            steered: floor.friction_at(self.state.x + cy * xs, self.state.y + sy * xs, mu_default),
        }
    }

    /// The driver's update, as `/simulation/cmd_vel`.
    pub(super) fn control(&mut self) -> Record {
        self.clk_ctrl.k += 1;
        let t_s = ns_to_s(self.t_ns);
        let s = &self.state;
        self.controls = self.driver.control(t_s, s.x, s.y, s.yaw);
        if self.driver.finished() && self.finished_at.is_none() && self.explicit_end.is_none() {
            self.finished_at = Some(self.t_ns);
        }
        let c = self.controls;
        rec(
            topics::CMD_VEL,
            self.t_ns,
            Message::Twist(Twist {
                linear: Vector3::new(c.speed_mps, 0.0, 0.0),
                // a real Twist: yaw rate, not the steering angle (DESIGN §7.8)
                angular: Vector3::new(0.0, 0.0, self.geometry.yaw_rate(c.speed_mps, c.steer_rad)),
            }),
        )
    }

    /// The ground truth (planar pose and body twist of base_link).
    pub(super) fn truth(&mut self) -> Record {
        self.clk_truth.k += 1;
        let s = &self.state;
        let vb = self.model.base_velocity(s);
        let pose = PoseWithCovariance {
            pose: Pose {
                position: Vector3::new(s.x, s.y, 0.0),
                orientation: quat_from_yaw(s.yaw),
            },
            covariance: Matrix6::zeros(),
        };
        let twist = TwistWithCovariance {
            twist: Twist {
                linear: Vector3::new(vb.x, vb.y, 0.0),
                angular: Vector3::new(0.0, 0.0, s.r),
            },
            covariance: Matrix6::zeros(),
        };
        odometry_record(topics::TRUTH, self.t_ns, pose, twist)
    }

    /// The steering sensor's reading and the steered wheels' angles, as joint states.
    pub(super) fn steering(&mut self) -> Record {
        self.clk_steer.k += 1;
        let d = self
            .steer_sensor
            .read(self.state.delta, &mut self.rng_steer);
        let wheel_steer = self.geometry.wheel_steer_angles(d);
        let steered = self.geometry.steered_wheels();
        self.latest_steer = Some(d);
        rec(
            topics::JOINT_STATES,
            self.t_ns,
            Message::JointState(JointState {
                header: header(self.t_ns, BASE_FRAME),
                name: std::iter::once(STEERING_JOINT)
                    .chain(steered.iter().map(|i| WHEEL_STEER_JOINTS[*i]))
                    .map(String::from)
                    .collect(),
                position: std::iter::once(d)
                    .chain(steered.iter().map(|i| wheel_steer[*i]))
                    .collect(),
                velocity: vec![],
                effort: vec![],
            }),
        )
    }

    /// The four encoders' counts as joint states, and the wheel odometry step they make
    /// (from the second sample on).
    pub(super) fn encoders(&mut self) -> (Record, Option<Record>) {
        self.clk_enc.k += 1;
        let t_ns = self.t_ns;
        let tk = self.count_ticks();
        let two_pi = 2.0 * PI;
        let ticks = self.scenario.encoders.ticks_per_rev as f64;
        let pos: Vec<f64> = tk.iter().map(|n| *n as f64 * two_pi / ticks).collect();
        let dt_enc = ns_to_s(t_ns - self.encoder.last_ns);
        let vel: Vec<f64> = match self.encoder.last_ticks {
            Some(prev) if dt_enc > 0.0 => (0..4)
                .map(|i| (tk[i] - prev[i]) as f64 * two_pi / ticks / dt_enc)
                .collect(),
            _ => vec![0.0; 4],
        };
        let joints = rec(
            topics::JOINT_STATES,
            t_ns,
            Message::JointState(JointState {
                header: header(t_ns, BASE_FRAME),
                name: WHEEL_JOINTS.iter().map(|s| s.to_string()).collect(),
                position: pos,
                velocity: vel,
                effort: vec![],
            }),
        );
        let mut odometry = None;
        if let Some(prev) = self.encoder.last_ticks
            && dt_enc > 0.0
        {
            let sample = WheelSample {
                dt_s: dt_enc,
                wheel_delta_rad: std::array::from_fn(|i| (tk[i] - prev[i]) as f64 * two_pi / ticks),
                steer_rad: Some(self.latest_steer.unwrap_or(0.0)),
                heading_delta_rad: Some(self.gyro_heading_acc),
            };
            self.gyro_heading_acc = 0.0;
            if let Ok(step) = self.odo.step(&sample) {
                odometry = Some(rec(
                    topics::WHEEL_ODOM,
                    t_ns,
                    Message::Odometry(Box::new(self.odo.to_message(t_ns, &step))),
                ));
            }
        }
        self.encoder.last_ticks = Some(tk);
        self.encoder.last_ns = t_ns;
        (joints, odometry)
    }

    /// Each wheel's tick count now: its true rotation since the last sample, with the slip
    /// noise (variance ∝ distance rolled), added to the measured angle and floored to ticks.
    fn count_ticks(&mut self) -> [i64; 4] {
        let enc = &self.scenario.encoders;
        let r_wheel = self.geometry.wheel_radius_m;
        let ticks = enc.ticks_per_rev as f64;
        let e = &mut self.encoder;
        let wheel_angle = self.state.wheel_angle;
        let rng = &mut self.rng_enc;
        // (from_fn fills the wheels in index order, so the noise draws keep their order)
        std::array::from_fn(|i| {
            let d_true = wheel_angle[i] - e.last_true_angle[i];
            e.last_true_angle[i] = wheel_angle[i];
            let ds = (d_true * r_wheel).abs();
            let mut d_meas = d_true;
            if enc.slip_noise_m > 0.0 && ds > 0.0 {
                d_meas += (enc.slip_noise_m * ds).sqrt() * normal(rng) / r_wheel;
            }
            e.meas_angle[i] += d_meas;
            (e.meas_angle[i] * ticks / (2.0 * PI)).floor() as i64
        })
    }

    /// The IMU's sample of the vehicle's rates and specific force; its z rate also feeds
    /// the wheel odometry's heading increment.
    pub(super) fn imu(&mut self) -> Record {
        self.clk_imu.k += 1;
        let s = &self.state;
        let floor = &self.scenario.floor;
        let mu = floor.friction_at(s.x, s.y, self.params.friction);
        let acc = self.model.accelerations(
            s,
            self.controls,
            AxleFriction {
                fixed: mu,
                steered: mu,
            },
        );
        let (mut w_true, f_true) = self.imu_model.true_inputs(
            [acc.a_cg_in_body.x, acc.a_cg_in_body.y],
            self.params.cg_x(),
            s.r,
            acc.yaw_accel,
        );
        if self.scenario.imu.gyro_sampling == crate::scenario::GyroSampling::IntervalMean {
            // the mean yaw rate since the previous sample: the heading change over the interval
            let dt = 1.0 / self.imu_spec.rate_hz;
            if let Some(y0) = self.last_imu_yaw {
                let mean_r = reckon_core::rotation::wrap_angle(s.yaw - y0) / dt;
                w_true = self.base_from_imu.inverse() * Vector3::new(0.0, 0.0, mean_r);
            }
            self.last_imu_yaw = Some(s.yaw);
        }
        let mut sample = self
            .imu_model
            .sample(&w_true, &f_true, s.yaw, &mut self.rng_imu);
        if let Some(b) = self.scenario.imu.gyro_bias_rps {
            sample.angular_velocity += Vector3::from(b);
        }
        let wz_base = (self.base_from_imu * sample.angular_velocity).z;
        if let Some(w0) = self.last_gyro_z {
            self.gyro_heading_acc += 0.5 * (w0 + wz_base) * (1.0 / self.imu_spec.rate_hz);
        }
        self.last_gyro_z = Some(wz_base);
        let (orientation, ocov) = match sample.orientation {
            Some(q) => (
                q.into_inner(),
                Matrix3::from_diagonal(&Vector3::new(
                    sample.roll_pitch_var,
                    sample.roll_pitch_var,
                    sample.yaw_var,
                )),
            ),
            None => {
                let mut c = Matrix3::zeros();
                c[(0, 0)] = -1.0;
                (Quaternion::identity(), c)
            }
        };
        rec(
            topics::IMU,
            self.t_ns,
            Message::Imu(Imu {
                header: header(self.t_ns, IMU_FRAME),
                orientation,
                orientation_covariance: ocov,
                angular_velocity: sample.angular_velocity,
                angular_velocity_covariance: Matrix3::identity() * sample.gyro_var,
                linear_acceleration: sample.linear_acceleration,
                linear_acceleration_covariance: Matrix3::identity() * sample.accel_var,
            }),
        )
    }

    /// The GNSS position fix, `None` inside an outage (its noise is drawn all the same, so an
    /// outage does not shift the later fixes' noise).
    pub(super) fn gnss(&mut self) -> Option<Record> {
        let c = self.clk_gnss.as_mut()?;
        c.k += 1;
        let t_s = ns_to_s(self.t_ns);
        let in_outage = self.outages.iter().any(|(a, b)| t_s >= *a && t_s <= *b);
        let fs = self.gnss_sigma();
        let (sigma, reported, changed) = (fs.error, fs.reported, fs.changed);
        let rng = &mut self.rng_gnss;
        let mut n = [normal(rng), normal(rng), normal(rng)];
        // while the vehicle stands, `rest_correlation_s` (when given) replaces `correlation_s`
        // (`None` inside: independent fixes while moving)
        let standing =
            self.model.base_velocity(&self.state).norm() < crate::scenario::STANDING_SPEED_MPS;
        let tc = self
            .scenario
            .gnss
            .as_ref()
            .and_then(|g| match g.rest_correlation_s {
                Some(r) if standing => Some(Some(r)),
                Some(_) => Some(g.correlation_s),
                None => g.correlation_s.map(Some),
            });
        if let Some(tc) = tc {
            // first-order Gauss–Markov, stationary from its first draw: e_k = φ e_{k−1} +
            // √(1 − φ²) n_k (in units of σ), φ = e^{−Δt/T} (0: independent), so each fix
            // keeps σ
            let dt = 1.0 / self.scenario.gnss.as_ref().map_or(1.0, |g| g.rate_hz);
            let phi = tc.map_or(0.0, |tc| (-dt / tc).exp());
            let drive = (1.0 - phi * phi).sqrt();
            let e = match self.gnss_error {
                Some(prev) => [0, 1, 2].map(|k| phi * prev[k] + drive * n[k]),
                None => n,
            };
            self.gnss_error = Some(e);
            n = e;
        }
        // the receiver's solution did not change (`gnss.reported_sigma`'s change chain): the
        // error stays the last fix's (the draws above are made all the same)
        if let Some(c) = changed {
            if let (false, Some(h)) = (c, self.held_error) {
                n = h;
                if self.gnss_error.is_some() {
                    self.gnss_error = Some(h);
                }
            }
            self.held_error = Some(n);
        }
        // multipath bursts: their own stream, drawn at every fix (outages included)
        let mut extra = [0.0; 2];
        let mut burst_sigma_scale = 1.0;
        if let Some(o) = self
            .scenario
            .gnss
            .as_ref()
            .and_then(|g| g.outliers.as_ref())
        {
            let r = &mut self.rng_outlier;
            let u: f64 = r.random();
            let e = [normal(r), normal(r)];
            if self.burst_until.is_some_and(|end| t_s >= end) {
                self.burst_until = None;
            }
            if self.burst_until.is_none() && u < o.burst_probability {
                self.burst_until = Some(t_s + o.burst_length_s);
            }
            if self.burst_until.is_some() {
                extra = [o.sigma_m * e[0], o.sigma_m * e[1]];
                burst_sigma_scale = o.reported_sigma_scale.unwrap_or(1.0);
            }
        }
        // on the receiver's axes, turned into the scenario's frame (before an outage's return,
        // so a held error is the last one drawn)
        let mut err = [sigma * n[0], sigma * n[1]];
        let mut turned = None;
        if let Some(ax) = &fs.axes {
            let (s, c) = ax.yaw.sin_cos();
            let e = [ax.error[0] * n[0], ax.error[1] * n[1]];
            err = match (changed, self.held_world) {
                (Some(false), Some(h)) => h,
                _ => [c * e[0] - s * e[1], s * e[0] + c * e[1]],
            };
            self.held_world = Some(err);
            let v = ax.reported.map(|x| {
                let xs = burst_sigma_scale * x;
                xs * xs
            });
            turned = Some([
                (c * c * v[0] + s * s * v[1]).max(1e-8),
                (s * s * v[0] + c * c * v[1]).max(1e-8),
                c * s * (v[0] - v[1]),
            ]);
        }
        if in_outage {
            return None;
        }
        let mut pc = Matrix6::zeros();
        let rs = burst_sigma_scale * reported;
        let var = (rs * rs).max(1e-8);
        pc[(0, 0)] = var;
        pc[(1, 1)] = var;
        pc[(2, 2)] = var * 2.25;
        for k in 3..6 {
            pc[(k, k)] = 1e6;
        }
        if let Some([xx, yy, xy]) = turned {
            pc[(0, 0)] = xx;
            pc[(1, 1)] = yy;
            pc[(0, 1)] = xy;
            pc[(1, 0)] = xy;
        }
        let pose = PoseWithCovariance {
            pose: Pose {
                position: Vector3::new(
                    self.state.x + err[0] + extra[0],
                    self.state.y + err[1] + extra[1],
                    1.5 * sigma * n[2],
                ),
                orientation: Quaternion::identity(),
            },
            covariance: pc,
        };
        let twist = TwistWithCovariance {
            twist: Twist::default(),
            covariance: Matrix6::identity() * 1e6,
        };
        Some(odometry_record(topics::GPS, self.t_ns, pose, twist))
    }

    /// This fix's error σ per horizontal axis and the σ it reports (m): both `noise_m`
    /// without `gnss.reported_sigma`; with it, the next value of the reported σ's log process
    /// (drawn at every fix, outages included) and the error σ that follows it. The third value
    /// is `Some(whether the solution changed at this fix)` with the change chain, else `None`.
    fn gnss_sigma(&mut self) -> FixSigma {
        let plain = |s: f64| FixSigma {
            error: s,
            reported: s,
            changed: None,
            axes: None,
        };
        let Some(g) = self.scenario.gnss.as_ref() else {
            return plain(0.0);
        };
        let Some(r) = &g.reported_sigma else {
            return plain(g.noise_m);
        };
        // the change chain: a uniform draw per fix before the normal one, only with its keys
        // (a table without them keeps its draws)
        let chain = r.change_chain();
        let changed = chain.map(|(after_steady, after_change)| {
            let p = if self.sigma_changed {
                after_change
            } else {
                after_steady
            };
            let x: f64 = self.rng_sigma.random();
            // the first fix draws its σ: a change
            self.log_sigma.is_none() || x < p
        });
        if let Some(c) = changed {
            self.sigma_changed = c;
        }
        // first-order Gauss–Markov of unit variance, stationary from its first draw (with the
        // chain, a step at each change only)
        let n = normal(&mut self.rng_sigma);
        let phi = (-1.0 / (g.rate_hz * r.correlation_s)).exp();
        let u = match (self.log_sigma, changed) {
            (Some(prev), Some(false)) => prev,
            (Some(prev), _) => phi * prev + (1.0 - phi * phi).sqrt() * n,
            (None, _) => n,
        };
        self.log_sigma = Some(u);
        let reported = r.median_m * (r.log_spread * u).exp();
        let error = g.noise_m * (reported / r.median_m).powf(r.error_exponent);
        let axes = r.anisotropic().then(|| {
            // the anisotropy's own draw (only with its spread), stepped as ln σ is
            let w = r.log_anisotropy_spread.map(|_| {
                let n = normal(&mut self.rng_sigma);
                let w = match (self.log_aniso, changed) {
                    (Some(prev), Some(false)) => prev,
                    (Some(prev), _) => phi * prev + (1.0 - phi * phi).sqrt() * n,
                    (None, _) => n,
                };
                self.log_aniso = Some(w);
                w
            });
            let a = r.log_anisotropy_mean.unwrap_or(0.0)
                + r.log_anisotropy_spread.unwrap_or(0.0) * w.unwrap_or(0.0);
            let rep = [reported * a.exp(), reported * (-a).exp()];
            FixAxes {
                error: rep.map(|x| g.noise_m * (x / r.median_m).powf(r.error_exponent)),
                reported: rep,
                yaw: r.axes_yaw_rad.unwrap_or(0.0)
                    + if r.axes_along_track == Some(true) {
                        self.state.yaw
                    } else {
                        0.0
                    },
            }
        });
        FixSigma {
            error,
            reported,
            changed,
            axes,
        }
    }

    /// The vehicle bus's speed (and yaw rate when it has one) as wheel odometry: twist only.
    pub(super) fn vehicle_bus(&mut self) -> Option<Record> {
        let c = self.clk_bus.as_mut()?;
        c.k += 1;
        let b = self.scenario.vehicle_bus.as_ref()?;
        let rng = &mut self.rng_bus;
        let (nv, nw) = (normal(rng), normal(rng));
        let v_true = self.model.base_velocity(&self.state).x;
        // a bus reports exactly 0 while the wheels stand (the noise is that of turning wheels)
        // and, with a deadband, while the vehicle creeps below it
        let mut v = if v_true.abs() < 1e-3 || v_true.abs() < b.speed_deadband_mps {
            0.0
        } else {
            (1.0 + b.speed_scale_error) * v_true + b.speed_noise_mps * nv
        };
        if b.speed_quantization_mps > 0.0 {
            v = (v / b.speed_quantization_mps).round() * b.speed_quantization_mps;
        }
        let mut tc = Matrix6::zeros();
        tc[(0, 0)] =
            (b.speed_noise_mps.powi(2) + b.speed_quantization_mps.powi(2) / 12.0).max(1e-4);
        tc[(1, 1)] = 0.01;
        tc[(2, 2)] = 0.01;
        tc[(3, 3)] = 1e3;
        tc[(4, 4)] = 1e3;
        let wz = if b.yaw_rate {
            let q = b.yaw_rate_quantization_rps;
            tc[(5, 5)] = (b.yaw_rate_noise_rps.powi(2) + q.powi(2) / 12.0).max(1e-8);
            let w = self.state.r + b.yaw_rate_noise_rps * nw;
            if q > 0.0 { (w / q).round() * q } else { w }
        } else {
            tc[(5, 5)] = 1e3;
            0.0
        };
        let pose = PoseWithCovariance {
            pose: Pose::default(),
            covariance: Matrix6::identity() * 1e6,
        };
        let twist = TwistWithCovariance {
            twist: Twist {
                linear: Vector3::new(v, 0.0, 0.0),
                angular: Vector3::new(0.0, 0.0, wz),
            },
            covariance: tc,
        };
        Some(odometry_record(topics::WHEEL_ODOM, self.t_ns, pose, twist))
    }

    /// The run's summary, with the number of records it emitted.
    pub(super) fn summary(self, records: usize) -> SimSummary {
        SimSummary {
            scenario: self.scenario.name.clone(),
            seed: self.seed,
            duration_s: ns_to_s(self.t_ns),
            distance_m: self.state.distance_m,
            records,
            gnss_outages: self.outages,
            imu: self.imu_spec,
        }
    }
}

/// An `Odometry` record of base_link in odom.
fn odometry_record(
    topic: &str,
    t_ns: i64,
    pose: PoseWithCovariance,
    twist: TwistWithCovariance,
) -> Record {
    rec(
        topic,
        t_ns,
        Message::Odometry(Box::new(Odometry {
            header: header(t_ns, ODOM_FRAME),
            child_frame_id: BASE_FRAME.into(),
            pose,
            twist,
        })),
    )
}

/// The vehicle's own wheel odometry, fed by the simulated encoders, steering sensor and gyro.
fn wheel_odometry(
    geometry: AckermannGeometry,
    enc: &EncoderConfig,
    steer_noise_rad: f64,
    imu_spec: &ImuSpec,
) -> WheelOdometry {
    WheelOdometry::new(WheelOdometryConfig {
        geometry,
        mode: enc.odometry,
        ticks_per_rev: Some(enc.ticks_per_rev),
        slip_noise_m: enc.slip_noise_m,
        steer_noise_rad,
        heading_increment_var: imu_spec.gyro.noise_density.powi(2) / enc.rate_hz,
        odom_frame: ODOM_FRAME.into(),
        base_frame: BASE_FRAME.into(),
    })
    .expect("validated geometry")
}

/// One fix's σ ([`Run::gnss_sigma`]).
struct FixSigma {
    /// The error's σ per horizontal axis and the σ reported (m; the geometric mean of the
    /// axes' with anisotropy); the vertical has 1.5 times each.
    error: f64,
    reported: f64,
    /// With `gnss.reported_sigma`'s change chain: whether the solution changed at this fix.
    changed: Option<bool>,
    /// With its anisotropy keys: per receiver axis.
    axes: Option<FixAxes>,
}

/// The receiver's axes of one fix: the error's σ and the reported σ on each, and their yaw
/// in the scenario's frame.
struct FixAxes {
    error: [f64; 2],
    reported: [f64; 2],
    yaw: f64,
}
