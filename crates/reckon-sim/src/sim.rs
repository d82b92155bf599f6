//! The simulation loop: driver → vehicle dynamics → sensors → time-ordered records.
//!
//! Time advances from event to event (every sensor sample and driver update lands exactly
//! on its own stamp `round(k·10⁹/rate)` ns), with physics steps of at most 2 ms in between.
//! All randomness comes from Pcg64Mcg generators seeded from the run's seed only, one
//! stream per sensor (so that, e.g., enabling GNSS does not change the IMU noise).
//! Stamps are nanoseconds from 0 (the scenario start). At equal stamps records come in a
//! fixed order: tf_static, cmd_vel, truth, joint_states (wheels, steering), wheel odometry,
//! IMU, GNSS.

use crate::driver::Driver;
use crate::imu::{ImuModel, ImuSpec};
use crate::scenario::{Route, Scenario};
use nalgebra::{Matrix3, Matrix6, Quaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;
use rand_pcg::Pcg64Mcg;
use reckon_core::Record;
use reckon_core::msg::{
    Header, Imu, JointState, Message, Odometry, Pose, PoseWithCovariance, TransformStamped, Twist,
    TwistWithCovariance, topics,
};
use reckon_core::rotation::quat_from_yaw;
use reckon_vehicle::dynamics::{AxleFriction, Controls, VehicleModel, VehicleState};
use reckon_vehicle::odometry::{WheelOdometry, WheelOdometryConfig, WheelSample};
use reckon_vehicle::{STEERING_JOINT, WHEEL_JOINTS, WHEEL_STEER_JOINTS};
use std::f64::consts::PI;

/// Frame names used in recordings.
pub const ODOM_FRAME: &str = "odom";
pub const BASE_FRAME: &str = "base_link";
pub const IMU_FRAME: &str = "imu_link";

/// Driver (and `/simulation/cmd_vel`) update rate, Hz.
pub const CONTROL_RATE_HZ: f64 = 20.0;
/// Largest physics step, s.
pub const MAX_STEP_S: f64 = 0.005;

/// Summary of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSummary {
    pub scenario: String,
    pub seed: u64,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Path length of `base_link`, m.
    pub distance_m: f64,
    pub records: usize,
    /// GNSS outages (s from start); empty without GNSS.
    pub gnss_outages: Vec<(f64, f64)>,
    /// The resolved IMU specification.
    pub imu: ImuSpec,
}

/// A finished run held in memory.
#[derive(Debug, Clone)]
pub struct Simulation {
    /// Every record, time-ordered.
    pub records: Vec<Record>,
    pub summary: SimSummary,
}

/// Simulates `scenario` with `seed` into memory.
pub fn simulate(scenario: &Scenario, seed: u64) -> Simulation {
    let mut records = Vec::new();
    let summary = simulate_into(scenario, seed, &mut |r| records.push(r));
    Simulation { records, summary }
}

fn stream(seed: u64, id: u64) -> Pcg64Mcg {
    Pcg64Mcg::seed_from_u64(seed ^ id.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

fn normal(rng: &mut Pcg64Mcg) -> f64 {
    rng.sample(StandardNormal)
}

struct Clock {
    rate: f64,
    k: u64,
}

impl Clock {
    fn new(rate: f64) -> Self {
        Clock { rate, k: 0 }
    }
    fn next_ns(&self) -> i64 {
        (self.k as f64 * 1e9 / self.rate).round() as i64
    }
}

fn header(stamp_ns: i64, frame: &str) -> Header {
    Header {
        stamp_ns,
        frame_id: frame.to_string(),
    }
}

fn rec(topic: &str, t: i64, msg: Message) -> Record {
    Record {
        topic: topic.to_string(),
        log_time_ns: t,
        msg,
    }
}

/// Steering-angle sensor: backlash (dead band of the linkage), gain error, offset, noise.
struct SteeringSensor {
    side: f64,
    half_play: f64,
    gain: f64,
    offset: f64,
    noise: f64,
}

impl SteeringSensor {
    fn read(&mut self, delta: f64, rng: &mut Pcg64Mcg) -> f64 {
        if delta - self.side > self.half_play {
            self.side = delta - self.half_play;
        } else if delta - self.side < -self.half_play {
            self.side = delta + self.half_play;
        }
        (1.0 + self.gain) * self.side + self.offset + self.noise * normal(rng)
    }
}

/// Simulates `scenario` with `seed`, handing each record to `sink` in time order.
pub fn simulate_into(scenario: &Scenario, seed: u64, sink: &mut impl FnMut(Record)) -> SimSummary {
    let params = scenario.vehicle_params();
    let geometry = params.geometry;
    let model = VehicleModel::new(params.clone());
    let route = scenario.route_resolved().unwrap_or(Route::Commands {
        commands: vec![],
        end_s: 0.0,
    });
    let path_route = matches!(route, Route::Path { .. });
    let mut driver = Driver::new(&route, geometry, params.max_decel_mps2);
    let explicit_end = scenario.duration_s;
    let t_end_s = scenario.duration_s();
    // a path without an explicit duration ends 5 s after the last lap (hard cap 3× estimate)
    let t_cap_ns = reckon_core::time::s_to_ns(if path_route && explicit_end.is_none() {
        3.0 * t_end_s
    } else {
        t_end_s
    });

    let mut rng_imu = stream(seed, 1);
    let mut rng_enc = stream(seed, 2);
    let mut rng_steer = stream(seed, 3);
    let mut rng_gnss = stream(seed, 4);

    let imu_spec = ImuSpec::from_config(&scenario.imu);
    let mut imu = ImuModel::new(imu_spec.clone(), &mut rng_imu);
    let base_from_imu = imu_spec.base_from_imu();

    let enc = &scenario.encoders;
    let ticks = enc.ticks_per_rev as f64;
    let mode = enc.odometry;
    let mut odo = WheelOdometry::new(WheelOdometryConfig {
        geometry,
        mode,
        ticks_per_rev: Some(enc.ticks_per_rev),
        slip_noise_m: enc.slip_noise_m,
        steer_noise_rad: scenario.steering.noise_rad,
        heading_increment_var: imu_spec.gyro.noise_density.powi(2) / enc.rate_hz,
        odom_frame: ODOM_FRAME.into(),
        base_frame: BASE_FRAME.into(),
    })
    .expect("validated geometry");
    let mut steer_sensor = SteeringSensor {
        side: 0.0,
        half_play: 0.5 * scenario.steering.backlash_rad,
        gain: scenario.steering.gain_error,
        offset: scenario.steering.offset_rad,
        noise: scenario.steering.noise_rad,
    };

    let mut clk_ctrl = Clock::new(CONTROL_RATE_HZ);
    let mut clk_truth = Clock::new(scenario.truth.rate_hz);
    let mut clk_enc = Clock::new(enc.rate_hz);
    let mut clk_steer = Clock::new(scenario.steering.rate_hz);
    let mut clk_imu = Clock::new(imu_spec.rate_hz);
    let mut clk_gnss = scenario.gnss.as_ref().map(|g| Clock::new(g.rate_hz));
    let outages = scenario.gnss_outages();

    let mut state = VehicleState::default();
    let mut controls = Controls::default();
    let mut n_records = 0usize;
    let mut emit = |r: Record, sink: &mut dyn FnMut(Record)| {
        n_records += 1;
        sink(r);
    };

    // /tf_static: base_link → imu_link
    let q = base_from_imu.into_inner();
    emit(
        rec(
            topics::TF_STATIC,
            0,
            Message::Tf(vec![TransformStamped {
                header: header(0, BASE_FRAME),
                child_frame_id: IMU_FRAME.into(),
                translation: imu_spec.lever_arm_m,
                rotation: q,
            }]),
        ),
        sink,
    );

    // encoder state
    let mut meas_angle = [0.0f64; 4];
    let mut last_true_angle = [0.0f64; 4];
    let mut last_ticks: Option<[i64; 4]> = None;
    let mut last_enc_ns = 0i64;
    let mut latest_steer: Option<f64> = None;
    let mut gyro_heading_acc = 0.0;
    let mut last_gyro_z: Option<f64> = None;
    let imu_dt = 1.0 / imu_spec.rate_hz;
    let cg_x = params.cg_x();
    let two_pi = 2.0 * PI;
    let xs = geometry.steered_axle_x();
    let steered = geometry.steered_wheels();
    let mut t_ns: i64 = 0;
    let mut finished_at: Option<i64> = None;
    let h_max_ns = reckon_core::time::s_to_ns(MAX_STEP_S);
    let has_patches = !scenario.floor.friction_patches.is_empty();

    loop {
        let mut next = clk_ctrl
            .next_ns()
            .min(clk_truth.next_ns())
            .min(clk_enc.next_ns())
            .min(clk_steer.next_ns())
            .min(clk_imu.next_ns());
        if let Some(c) = &clk_gnss {
            next = next.min(c.next_ns());
        }
        if next > t_cap_ns {
            break;
        }
        if let Some(f) = finished_at
            && next > f + 5_000_000_000
        {
            break;
        }
        // physics up to `next`
        while t_ns < next {
            let h = (next - t_ns).min(h_max_ns);
            let mu_default = params.friction;
            let mu = if has_patches {
                let (sy, cy) = state.yaw.sin_cos();
                AxleFriction {
                    fixed: scenario.floor.friction_at(state.x, state.y, mu_default),
                    steered: scenario.floor.friction_at(
                        state.x + cy * xs,
                        state.y + sy * xs,
                        mu_default,
                    ),
                }
            } else {
                AxleFriction {
                    fixed: mu_default,
                    steered: mu_default,
                }
            };
            model.step(&mut state, controls, mu, reckon_core::time::ns_to_s(h));
            t_ns += h;
        }
        let t_s = reckon_core::time::ns_to_s(t_ns);

        if clk_ctrl.next_ns() == t_ns {
            clk_ctrl.k += 1;
            controls = driver.control(t_s, state.x, state.y, state.yaw);
            if driver.finished() && finished_at.is_none() && explicit_end.is_none() {
                finished_at = Some(t_ns);
            }
            emit(
                rec(
                    topics::CMD_VEL,
                    t_ns,
                    Message::Twist(Twist {
                        linear: Vector3::new(controls.speed_mps, 0.0, 0.0),
                        // a real Twist: yaw rate, not the steering angle (DESIGN §7.8)
                        angular: Vector3::new(
                            0.0,
                            0.0,
                            geometry.yaw_rate(controls.speed_mps, controls.steer_rad),
                        ),
                    }),
                ),
                sink,
            );
        }
        if clk_truth.next_ns() == t_ns {
            clk_truth.k += 1;
            let vb = model.base_velocity(&state);
            emit(
                rec(
                    topics::TRUTH,
                    t_ns,
                    Message::Odometry(Odometry {
                        header: header(t_ns, ODOM_FRAME),
                        child_frame_id: BASE_FRAME.into(),
                        pose: PoseWithCovariance {
                            pose: Pose {
                                position: Vector3::new(state.x, state.y, 0.0),
                                orientation: quat_from_yaw(state.yaw),
                            },
                            covariance: Matrix6::zeros(),
                        },
                        twist: TwistWithCovariance {
                            twist: Twist {
                                linear: Vector3::new(vb.x, vb.y, 0.0),
                                angular: Vector3::new(0.0, 0.0, state.r),
                            },
                            covariance: Matrix6::zeros(),
                        },
                    }),
                ),
                sink,
            );
        }
        if clk_steer.next_ns() == t_ns {
            clk_steer.k += 1;
            let d = steer_sensor.read(state.delta, &mut rng_steer);
            let wheel_steer = geometry.wheel_steer_angles(d);
            latest_steer = Some(d);
            emit(
                rec(
                    topics::JOINT_STATES,
                    t_ns,
                    Message::JointState(JointState {
                        header: header(t_ns, BASE_FRAME),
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
                ),
                sink,
            );
        }
        if clk_enc.next_ns() == t_ns {
            clk_enc.k += 1;
            let mut tk = [0i64; 4];
            for i in 0..4 {
                let d_true = state.wheel_angle[i] - last_true_angle[i];
                last_true_angle[i] = state.wheel_angle[i];
                let ds = (d_true * geometry.wheel_radius_m).abs();
                let mut d_meas = d_true;
                if enc.slip_noise_m > 0.0 && ds > 0.0 {
                    d_meas += (enc.slip_noise_m * ds).sqrt() * normal(&mut rng_enc)
                        / geometry.wheel_radius_m;
                }
                meas_angle[i] += d_meas;
                tk[i] = (meas_angle[i] * ticks / two_pi).floor() as i64;
            }
            let pos: Vec<f64> = tk.iter().map(|n| *n as f64 * two_pi / ticks).collect();
            let dt_enc = reckon_core::time::ns_to_s(t_ns - last_enc_ns);
            let vel: Vec<f64> = match last_ticks {
                Some(prev) if dt_enc > 0.0 => (0..4)
                    .map(|i| (tk[i] - prev[i]) as f64 * two_pi / ticks / dt_enc)
                    .collect(),
                _ => vec![0.0; 4],
            };
            emit(
                rec(
                    topics::JOINT_STATES,
                    t_ns,
                    Message::JointState(JointState {
                        header: header(t_ns, BASE_FRAME),
                        name: WHEEL_JOINTS.iter().map(|s| s.to_string()).collect(),
                        position: pos,
                        velocity: vel,
                        effort: vec![],
                    }),
                ),
                sink,
            );
            if let Some(prev) = last_ticks
                && dt_enc > 0.0
            {
                let sample = WheelSample {
                    dt_s: dt_enc,
                    wheel_delta_rad: std::array::from_fn(|i| {
                        (tk[i] - prev[i]) as f64 * two_pi / ticks
                    }),
                    steer_rad: Some(latest_steer.unwrap_or(0.0)),
                    heading_delta_rad: Some(gyro_heading_acc),
                };
                gyro_heading_acc = 0.0;
                if let Ok(step) = odo.step(&sample) {
                    emit(
                        rec(
                            topics::WHEEL_ODOM,
                            t_ns,
                            Message::Odometry(odo.to_message(t_ns, &step)),
                        ),
                        sink,
                    );
                }
            }
            last_ticks = Some(tk);
            last_enc_ns = t_ns;
        }
        if clk_imu.next_ns() == t_ns {
            clk_imu.k += 1;
            let acc = model.accelerations(
                &state,
                controls,
                AxleFriction {
                    fixed: scenario
                        .floor
                        .friction_at(state.x, state.y, params.friction),
                    steered: scenario
                        .floor
                        .friction_at(state.x, state.y, params.friction),
                },
            );
            let (w_true, f_true) = imu.true_inputs(
                [acc.a_cg_in_body.x, acc.a_cg_in_body.y],
                cg_x,
                state.r,
                acc.yaw_accel,
            );
            let s = imu.sample(&w_true, &f_true, state.yaw, &mut rng_imu);
            let wz_base = (base_from_imu * s.angular_velocity).z;
            if let Some(w0) = last_gyro_z {
                gyro_heading_acc += 0.5 * (w0 + wz_base) * imu_dt;
            }
            last_gyro_z = Some(wz_base);
            let (orientation, ocov) = match s.orientation {
                Some(q) => (
                    q.into_inner(),
                    Matrix3::from_diagonal(&Vector3::new(
                        s.roll_pitch_var,
                        s.roll_pitch_var,
                        s.yaw_var,
                    )),
                ),
                None => {
                    let mut c = Matrix3::zeros();
                    c[(0, 0)] = -1.0;
                    (Quaternion::identity(), c)
                }
            };
            emit(
                rec(
                    topics::IMU,
                    t_ns,
                    Message::Imu(Imu {
                        header: header(t_ns, IMU_FRAME),
                        orientation,
                        orientation_covariance: ocov,
                        angular_velocity: s.angular_velocity,
                        angular_velocity_covariance: Matrix3::identity() * s.gyro_var,
                        linear_acceleration: s.linear_acceleration,
                        linear_acceleration_covariance: Matrix3::identity() * s.accel_var,
                    }),
                ),
                sink,
            );
        }
        if let Some(c) = clk_gnss.as_mut()
            && c.next_ns() == t_ns
        {
            c.k += 1;
            let in_outage = outages.iter().any(|(a, b)| t_s >= *a && t_s <= *b);
            // draw the noise even during outages so outages do not shift later noise
            let sigma = scenario.gnss.as_ref().map_or(0.0, |g| g.noise_m);
            let n = [
                normal(&mut rng_gnss),
                normal(&mut rng_gnss),
                normal(&mut rng_gnss),
            ];
            if !in_outage {
                let mut pc = Matrix6::zeros();
                let var = (sigma * sigma).max(1e-8);
                pc[(0, 0)] = var;
                pc[(1, 1)] = var;
                pc[(2, 2)] = var * 2.25;
                for k in 3..6 {
                    pc[(k, k)] = 1e6;
                }
                emit(
                    rec(
                        topics::GPS,
                        t_ns,
                        Message::Odometry(Odometry {
                            header: header(t_ns, ODOM_FRAME),
                            child_frame_id: BASE_FRAME.into(),
                            pose: PoseWithCovariance {
                                pose: Pose {
                                    position: Vector3::new(
                                        state.x + sigma * n[0],
                                        state.y + sigma * n[1],
                                        1.5 * sigma * n[2],
                                    ),
                                    orientation: Quaternion::identity(),
                                },
                                covariance: pc,
                            },
                            twist: TwistWithCovariance {
                                twist: Twist::default(),
                                covariance: Matrix6::identity() * 1e6,
                            },
                        }),
                    ),
                    sink,
                );
            }
        }
    }
    SimSummary {
        scenario: scenario.name.clone(),
        seed,
        duration_s: reckon_core::time::ns_to_s(t_ns),
        distance_m: state.distance_m,
        records: n_records,
        gnss_outages: outages,
        imu: imu_spec,
    }
}
