//! Wheel odometry: encoder angles → body twist in `base_link` and an integrated pose.
//!
//! Per sample the wheel rolling distances are `Δs_i = r·Δθ_i` (θ from `/joint_states`, one
//! radian of wheel rotation is `r` metres — *not* `2·r·ω·dt`, DESIGN §7.1). Modes:
//! - [`OdometryMode::Differential`]: the non-steered axle (the rear axle of a front-steered
//!   vehicle; never one front and one rear wheel, §7.5): `Δs = (Δs_L + Δs_R)/2`,
//!   `Δψ = (Δs_R − Δs_L)/W` with `W` the configured track (one value everywhere, §7.4).
//! - [`OdometryMode::Steering`]: fixed-axle distance and the measured steer angle,
//!   `Δψ = Δs·tan δ / x_s`.
//! - [`OdometryMode::LeastSquares`]: all four wheels, `Δs_i = a_i·Δs + b_i·Δψ` with the
//!   Ackermann wheel headings ([`AckermannGeometry::rolling_coefficients`]), solved by
//!   weighted least squares; the per-wheel residuals flag slip.
//! - [`OdometryMode::ExternalHeading`]: fixed-axle distance and a heading increment from an
//!   external source (integrated gyro / AHRS yaw; thesis fig. 3.7). The heading is used as-is
//!   (no `0.5·atan2` halving, §7.1).
//!
//! Pose integration is the exact SE(2) arc for a constant twist over the sample:
//! `Δp_body = V(Δψ)·(Δs_x, Δs_y)` with `V = [[sin Δψ/Δψ, −(1−cos Δψ)/Δψ], [(1−cos Δψ)/Δψ,
//! sin Δψ/Δψ]]`, evaluated by series near Δψ = 0 — so there is no turning radius, and no
//! 0·∞ when driving straight (§7.2); the lateral term carries `+(1 − cos Δψ)` (§7.3).
//! The twist is expressed in `base_link` (child frame, §7.6).
//!
//! Covariance (not hand-guessed, §7.7): each wheel distance has variance
//! `σ_i² = q²/6 + k·|Δs_i|` with the tick size `q = 2πr/N` (difference of two rounded
//! readings) and the slip-noise coefficient `k` (m; Δs_meas = Δs + N(0, k|Δs|)); it is
//! propagated linearly into (Δs, Δψ), divided by Δt² for the twist, and into the pose with
//! the first-order Jacobians of the arc step.

use crate::geometry::{AckermannGeometry, STEERING_JOINT, WHEEL_JOINTS};
use nalgebra::{Matrix2, Matrix3, Matrix6, Vector2};
use reckon_core::msg::{
    Header, Message, Odometry, Pose, PoseWithCovariance, Twist, TwistWithCovariance,
};
use reckon_core::rotation::{quat_from_yaw, wrap_angle};
use reckon_core::{Record, msg::topics};

/// How the body twist is computed from the wheels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OdometryMode {
    #[default]
    Differential,
    Steering,
    LeastSquares,
    ExternalHeading,
}

impl OdometryMode {
    /// Parses `differential | steering | least-squares | external-heading`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "differential" | "rear-differential" => Some(Self::Differential),
            "steering" => Some(Self::Steering),
            "least-squares" | "four-wheel" => Some(Self::LeastSquares),
            "external-heading" | "gyro-heading" => Some(Self::ExternalHeading),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Differential => "differential",
            Self::Steering => "steering",
            Self::LeastSquares => "least-squares",
            Self::ExternalHeading => "external-heading",
        }
    }
}

impl std::str::FromStr for OdometryMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::parse(s).ok_or_else(|| {
            format!("\"{s}\": must be differential, steering, least-squares or external-heading")
        })
    }
}

/// Errors of the odometry estimator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OdometryError {
    #[error("odometry mode `{0}` needs a steering angle, none seen yet")]
    MissingSteering(&'static str),
    #[error("odometry mode `external-heading` needs a heading increment")]
    MissingHeading,
    #[error("non-finite or non-positive sample interval {0} s")]
    BadInterval(f64),
    #[error("bad odometry configuration: {0}")]
    BadConfig(String),
}

/// Configuration of the estimator (the geometry the odometry *believes*).
#[derive(Debug, Clone, PartialEq)]
pub struct WheelOdometryConfig {
    pub geometry: AckermannGeometry,
    pub mode: OdometryMode,
    /// Encoder counts per wheel revolution (for the quantisation variance); `None` = ideal.
    pub ticks_per_rev: Option<u32>,
    /// Slip-noise coefficient k, m (variance k·|Δs| per wheel).
    pub slip_noise_m: f64,
    /// Steering-angle sensor noise σ, rad.
    pub steer_noise_rad: f64,
    /// Variance of an external heading increment, rad² per sample.
    pub heading_increment_var: f64,
    /// `odom` and `base_link` frame names of the output.
    pub odom_frame: String,
    pub base_frame: String,
}

impl Default for WheelOdometryConfig {
    fn default() -> Self {
        Self {
            geometry: AckermannGeometry::default(),
            mode: OdometryMode::Differential,
            ticks_per_rev: Some(4096),
            slip_noise_m: 5e-4,
            steer_noise_rad: 0.0026,
            heading_increment_var: 1e-8,
            odom_frame: "odom".into(),
            base_frame: "base_link".into(),
        }
    }
}

/// One odometry input sample: wheel rotation increments since the previous sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelSample {
    pub dt_s: f64,
    /// Wheel rotation increments (FL FR RL RR), rad.
    pub wheel_delta_rad: [f64; 4],
    /// Measured virtual steer angle, rad (modes `steering` and `least-squares`).
    pub steer_rad: Option<f64>,
    /// External heading increment, rad (mode `external-heading`).
    pub heading_delta_rad: Option<f64>,
}

/// One odometry output step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryStep {
    /// Distance along x of `base_link` and heading increment.
    pub ds: f64,
    pub dpsi: f64,
    /// Twist in `base_link`: v_x, v_y (= 0, the fixed-axle constraint), yaw rate.
    pub v_x: f64,
    pub v_y: f64,
    pub yaw_rate: f64,
    /// Covariance of (v_x, v_y, yaw rate).
    pub twist_covariance: Matrix3<f64>,
    /// Per-wheel residual of the fit, m (least-squares; for other modes, the residual of
    /// each wheel against the estimated motion).
    pub residuals_m: [f64; 4],
}

/// Planar pose (`odom` ← `base_link`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
}

/// Exact body-frame displacement over a constant-twist step with body increments
/// (`ds_x`, `ds_y`) and heading change `dpsi`; returns (Δx, Δy) in the start frame.
pub fn arc_increment(ds_x: f64, ds_y: f64, dpsi: f64) -> (f64, f64) {
    let (a, b) = if dpsi.abs() < 1e-4 {
        let t2 = dpsi * dpsi;
        // sin t / t and (1 − cos t)/t by their Taylor series
        (
            1.0 - t2 / 6.0 + t2 * t2 / 120.0,
            dpsi / 2.0 - dpsi * t2 / 24.0,
        )
    } else {
        (dpsi.sin() / dpsi, (1.0 - dpsi.cos()) / dpsi)
    };
    (a * ds_x - b * ds_y, b * ds_x + a * ds_y)
}

/// Applies the exact arc step to a pose.
pub fn integrate_arc(pose: Pose2, ds_x: f64, ds_y: f64, dpsi: f64) -> Pose2 {
    let (dx, dy) = arc_increment(ds_x, ds_y, dpsi);
    let (s, c) = pose.yaw.sin_cos();
    Pose2 {
        x: pose.x + c * dx - s * dy,
        y: pose.y + s * dx + c * dy,
        yaw: wrap_angle(pose.yaw + dpsi),
    }
}

/// Jacobians of [`integrate_arc`]`(pose, ds, 0, dpsi)` with respect to the pose
/// (x, y, ψ) and to the increments (ds, dψ).
pub fn arc_jacobians(pose: Pose2, ds: f64, dpsi: f64) -> (Matrix3<f64>, nalgebra::Matrix3x2<f64>) {
    let t = dpsi;
    // a = sin t / t, b = (1 − cos t)/t and their derivatives
    let (a, b, da, db) = if t.abs() < 1e-4 {
        let t2 = t * t;
        (
            1.0 - t2 / 6.0,
            t / 2.0 - t * t2 / 24.0,
            -t / 3.0 + t * t2 / 30.0,
            0.5 - t2 / 8.0,
        )
    } else {
        let (st, ct) = t.sin_cos();
        (
            st / t,
            (1.0 - ct) / t,
            (t * ct - st) / (t * t),
            (t * st - (1.0 - ct)) / (t * t),
        )
    };
    let (s, c) = pose.yaw.sin_cos();
    // world increment: (c·a − s·b, s·a + c·b)·ds
    let dxw = (c * a - s * b) * ds;
    let dyw = (s * a + c * b) * ds;
    let f = Matrix3::new(1.0, 0.0, -dyw, 0.0, 1.0, dxw, 0.0, 0.0, 1.0);
    let g = nalgebra::Matrix3x2::new(
        c * a - s * b,
        (c * da - s * db) * ds,
        s * a + c * b,
        (s * da + c * db) * ds,
        0.0,
        1.0,
    );
    (f, g)
}

/// One sample's motion: (Δs, Δψ), their covariance, and the steer angle at which the
/// wheel residuals are taken.
type Motion = (f64, f64, Matrix2<f64>, f64);

/// One sample's wheel rolling distances `Δs_i = r·Δθ_i` (m) and their variances (m²), and
/// the fixed axle's wheels (left, right) with the mean distance and its variance.
struct Rolling {
    ds_w: [f64; 4],
    var_w: [f64; 4],
    fixed: [usize; 2],
    ds_fixed: f64,
    var_fixed: f64,
}

/// [`OdometryMode::Differential`]: the fixed axle's wheels over the track `w`; without a
/// measured steer angle, the residuals take the one consistent with the curvature.
#[inline]
fn differential_motion(rl: &Rolling, w: f64, xs: f64, steer_rad: Option<f64>) -> Motion {
    let (ds_w, var_w, ds_fixed) = (&rl.ds_w, &rl.var_w, rl.ds_fixed);
    let [il, ir] = rl.fixed;
    let dpsi = (ds_w[ir] - ds_w[il]) / w;
    let cov = Matrix2::new(
        rl.var_fixed,
        (var_w[ir] - var_w[il]) / (2.0 * w),
        (var_w[ir] - var_w[il]) / (2.0 * w),
        (var_w[il] + var_w[ir]) / (w * w),
    );
    (
        ds_fixed,
        dpsi,
        cov,
        steer_rad.unwrap_or_else(|| {
            // steer consistent with the measured curvature
            if ds_fixed.abs() > 1e-9 {
                (dpsi * xs / ds_fixed).atan()
            } else {
                0.0
            }
        }),
    )
}

/// [`OdometryMode::Steering`]: the fixed axle's distance and the measured steer angle `d`
/// (sensor noise σ `steer_noise_rad`), with the steered axle at `xs`.
#[inline]
fn steering_motion(rl: &Rolling, xs: f64, steer_noise_rad: f64, d: f64) -> Motion {
    let (ds_fixed, var_fixed) = (rl.ds_fixed, rl.var_fixed);
    let t = d.tan();
    let dpsi = ds_fixed * t / xs;
    let j_s = t / xs;
    let j_d = ds_fixed * (1.0 + t * t) / xs;
    let sd2 = steer_noise_rad.powi(2);
    let cov = Matrix2::new(
        var_fixed,
        var_fixed * j_s,
        var_fixed * j_s,
        var_fixed * j_s * j_s + j_d * j_d * sd2,
    );
    (ds_fixed, dpsi, cov, d)
}

/// [`OdometryMode::LeastSquares`]: all four wheels at the measured steer angle `d`, weighted
/// by their variances.
#[inline]
fn least_squares_motion(
    g: &AckermannGeometry,
    rl: &Rolling,
    d: f64,
) -> Result<Motion, OdometryError> {
    let (ds_w, var_w) = (&rl.ds_w, &rl.var_w);
    let coef = g.rolling_coefficients(&g.wheel_steer_angles(d));
    let mut ata = Matrix2::zeros();
    let mut atb = Vector2::zeros();
    for i in 0..4 {
        let a = Vector2::new(coef[i].0, coef[i].1);
        ata += a * a.transpose() / var_w[i];
        atb += a * ds_w[i] / var_w[i];
    }
    let cov = ata
        .try_inverse()
        .ok_or_else(|| OdometryError::BadConfig("singular wheel geometry".into()))?;
    let x = cov * atb;
    Ok((x[0], x[1], cov, d))
}

/// Residuals of every wheel against the estimated motion (`ds`, `dpsi`) at steer angle
/// `steer`, m.
#[inline]
fn wheel_residuals(
    g: &AckermannGeometry,
    ds_w: &[f64; 4],
    ds: f64,
    dpsi: f64,
    steer: f64,
) -> [f64; 4] {
    let coef = g.rolling_coefficients(&g.wheel_steer_angles(steer));
    std::array::from_fn(|i| ds_w[i] - (coef[i].0 * ds + coef[i].1 * dpsi))
}

/// Covariance of the twist (v_x, v_y, yaw rate) from that of (Δs, Δψ) over `dt` seconds.
#[inline]
fn twist_covariance(cov: &Matrix2<f64>, dt: f64) -> Matrix3<f64> {
    let inv_dt2 = 1.0 / (dt * dt);
    let mut tc = Matrix3::zeros();
    tc[(0, 0)] = cov[(0, 0)] * inv_dt2;
    tc[(0, 2)] = cov[(0, 1)] * inv_dt2;
    tc[(2, 0)] = cov[(1, 0)] * inv_dt2;
    tc[(2, 2)] = cov[(1, 1)] * inv_dt2;
    // lateral velocity: the non-holonomic constraint holds up to lateral slip; use the
    // same variance as v_x so that a filter does not over-trust it.
    tc[(1, 1)] = tc[(0, 0)];
    tc
}

/// The wheel-odometry estimator (state: integrated pose and its covariance).
#[derive(Debug, Clone)]
pub struct WheelOdometry {
    pub config: WheelOdometryConfig,
    pose: Pose2,
    pose_cov: Matrix3<f64>,
}

impl WheelOdometry {
    pub fn new(config: WheelOdometryConfig) -> Result<Self, OdometryError> {
        let g = &config.geometry;
        if !(g.track_m > 0.0 && g.wheelbase_m > 0.0 && g.wheel_radius_m > 0.0) {
            return Err(OdometryError::BadConfig(format!(
                "track {} m, wheelbase {} m, wheel radius {} m must be > 0",
                g.track_m, g.wheelbase_m, g.wheel_radius_m
            )));
        }
        Ok(Self {
            config,
            pose: Pose2::default(),
            pose_cov: Matrix3::zeros(),
        })
    }

    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    pub fn pose_covariance(&self) -> Matrix3<f64> {
        self.pose_cov
    }

    /// Resets the integrated pose (e.g. to the truth's start).
    pub fn reset(&mut self, pose: Pose2) {
        self.pose = pose;
        self.pose_cov = Matrix3::zeros();
    }

    fn wheel_variance(&self, ds: f64) -> f64 {
        let r = self.config.geometry.wheel_radius_m;
        let q2 = match self.config.ticks_per_rev {
            Some(n) if n > 0 => {
                let q = 2.0 * std::f64::consts::PI * r / n as f64;
                q * q / 6.0
            }
            _ => 0.0,
        };
        q2 + self.config.slip_noise_m * ds.abs() + 1e-12
    }

    /// One sample's rolling distances and their variances (see [`Rolling`]).
    #[inline]
    fn rolling(&self, sample: &WheelSample) -> Rolling {
        let g = &self.config.geometry;
        let r = g.wheel_radius_m;
        let ds_w: [f64; 4] = std::array::from_fn(|i| r * sample.wheel_delta_rad[i]);
        let var_w: [f64; 4] = std::array::from_fn(|i| self.wheel_variance(ds_w[i]));
        let fixed @ [il, ir] = g.fixed_wheels();
        Rolling {
            ds_w,
            var_w,
            fixed,
            ds_fixed: 0.5 * (ds_w[il] + ds_w[ir]),
            var_fixed: 0.25 * (var_w[il] + var_w[ir]),
        }
    }

    /// Processes one sample: returns the step and advances the pose.
    pub fn step(&mut self, sample: &WheelSample) -> Result<OdometryStep, OdometryError> {
        let dt = sample.dt_s;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(OdometryError::BadInterval(dt));
        }
        let g = self.config.geometry;
        let rl = self.rolling(sample);
        let xs = g.steered_axle_x();
        // (Δs, Δψ), their covariance, and the steer angle for the residuals
        let (ds, dpsi, cov, steer_for_residuals) = match self.config.mode {
            OdometryMode::Differential => differential_motion(&rl, g.track_m, xs, sample.steer_rad),
            OdometryMode::Steering => {
                let d = sample
                    .steer_rad
                    .ok_or(OdometryError::MissingSteering("steering"))?;
                steering_motion(&rl, xs, self.config.steer_noise_rad, d)
            }
            OdometryMode::LeastSquares => {
                let d = sample
                    .steer_rad
                    .ok_or(OdometryError::MissingSteering("least-squares"))?;
                least_squares_motion(&g, &rl, d)?
            }
            OdometryMode::ExternalHeading => {
                let dpsi = sample
                    .heading_delta_rad
                    .ok_or(OdometryError::MissingHeading)?;
                let cov = Matrix2::new(rl.var_fixed, 0.0, 0.0, self.config.heading_increment_var);
                (rl.ds_fixed, dpsi, cov, sample.steer_rad.unwrap_or(0.0))
            }
        };
        let residuals_m = wheel_residuals(&g, &rl.ds_w, ds, dpsi, steer_for_residuals);

        // pose propagation (first-order covariance with the exact arc Jacobians)
        let (f, gj) = arc_jacobians(self.pose, ds, dpsi);
        self.pose_cov = f * self.pose_cov * f.transpose() + gj * cov * gj.transpose();
        self.pose = integrate_arc(self.pose, ds, 0.0, dpsi);

        Ok(OdometryStep {
            ds,
            dpsi,
            v_x: ds / dt,
            v_y: 0.0,
            yaw_rate: dpsi / dt,
            twist_covariance: twist_covariance(&cov, dt),
            residuals_m,
        })
    }

    /// The `nav_msgs/Odometry` for the current pose and the given step (pose in `odom`,
    /// twist in `base_link`; planar: z, roll, pitch are zero with small variances).
    pub fn to_message(&self, stamp_ns: i64, step: &OdometryStep) -> Odometry {
        let mut pc = Matrix6::zeros();
        for i in 0..2 {
            for j in 0..2 {
                pc[(i, j)] = self.pose_cov[(i, j)];
            }
            pc[(i, 5)] = self.pose_cov[(i, 2)];
            pc[(5, i)] = self.pose_cov[(2, i)];
        }
        pc[(5, 5)] = self.pose_cov[(2, 2)];
        for k in 2..5 {
            pc[(k, k)] = 1e-6;
        }
        let mut tc = Matrix6::zeros();
        let idx = [0usize, 1, 5];
        for (a, &i) in idx.iter().enumerate() {
            for (b, &j) in idx.iter().enumerate() {
                tc[(i, j)] = step.twist_covariance[(a, b)];
            }
        }
        for k in 2..5 {
            tc[(k, k)] = 1e-6;
        }
        Odometry {
            header: Header {
                stamp_ns,
                frame_id: self.config.odom_frame.clone(),
            },
            child_frame_id: self.config.base_frame.clone(),
            pose: PoseWithCovariance {
                pose: Pose {
                    position: nalgebra::Vector3::new(self.pose.x, self.pose.y, 0.0),
                    orientation: quat_from_yaw(self.pose.yaw),
                },
                covariance: pc,
            },
            twist: TwistWithCovariance {
                twist: Twist {
                    linear: nalgebra::Vector3::new(step.v_x, step.v_y, 0.0),
                    angular: nalgebra::Vector3::new(0.0, 0.0, step.yaw_rate),
                },
                covariance: tc,
            },
        }
    }
}

/// Recomputes wheel odometry from the `/joint_states` records of a recording with the given
/// geometry and mode (so that physical parameters can change without re-recording).
///
/// Wheel joints are found by name ([`WHEEL_JOINTS`]); a message carrying all four produces
/// one output. The steering angle is the latest [`STEERING_JOINT`] position seen. For
/// `external-heading` the heading increments come from the z angular rate of `/imu`
/// records in the same slice (integrated between wheel samples; the IMU is assumed mounted
/// with z up). Outputs are `nav_msgs/Odometry` records on `/odometry/wheel`, stamped like
/// the joint states, in the order of the input. Records of other topics are ignored.
pub fn odometry_from_joint_states(
    records: &[Record],
    config: &WheelOdometryConfig,
) -> Result<Vec<Record>, OdometryError> {
    let mut odo = WheelOdometry::new(config.clone())?;
    let mut out = Vec::new();
    let mut last: Option<(i64, [f64; 4])> = None;
    let mut steer: Option<f64> = None;
    let mut heading_acc = 0.0;
    let mut last_imu: Option<(i64, f64)> = None;
    for rec in records {
        match &rec.msg {
            Message::Imu(imu) if rec.topic == topics::IMU => {
                let t = imu.header.stamp_ns;
                let wz = imu.angular_velocity.z;
                if let Some((t0, w0)) = last_imu
                    && t > t0
                {
                    heading_acc += 0.5 * (w0 + wz) * reckon_core::time::ns_to_s(t - t0);
                }
                last_imu = Some((t, wz));
            }
            Message::JointState(js) => {
                let mut wheels = [f64::NAN; 4];
                for (k, name) in js.name.iter().enumerate() {
                    if let Some(p) = js.position.get(k) {
                        if name == STEERING_JOINT {
                            steer = Some(*p);
                        } else if let Some(i) = WHEEL_JOINTS.iter().position(|w| w == name) {
                            wheels[i] = *p;
                        }
                    }
                }
                if wheels.iter().any(|w| !w.is_finite()) {
                    continue;
                }
                let t = js.header.stamp_ns;
                if let Some((t0, w0)) = last {
                    if t <= t0 {
                        continue;
                    }
                    let sample = WheelSample {
                        dt_s: reckon_core::time::ns_to_s(t - t0),
                        wheel_delta_rad: std::array::from_fn(|i| wheels[i] - w0[i]),
                        steer_rad: steer,
                        heading_delta_rad: Some(heading_acc),
                    };
                    heading_acc = 0.0;
                    let step = odo.step(&sample)?;
                    out.push(Record {
                        topic: topics::WHEEL_ODOM.to_string(),
                        log_time_ns: rec.log_time_ns,
                        msg: Message::Odometry(Box::new(odo.to_message(t, &step))),
                    });
                } else {
                    heading_acc = 0.0;
                }
                last = Some((t, wheels));
            }
            _ => {}
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    #[test]
    fn straight_line_is_finite_and_exact() {
        // Pitfall §7.2: R = W/2·(dR+dL)/(dR−dL) is infinite when straight; ours is not.
        let mut o = WheelOdometry::new(WheelOdometryConfig::default()).unwrap();
        let r = o.config.geometry.wheel_radius_m;
        let s = o
            .step(&WheelSample {
                dt_s: 0.02,
                wheel_delta_rad: [1.0; 4],
                ..Default::default()
            })
            .unwrap();
        assert!(s.ds.is_finite() && s.dpsi == 0.0);
        // one radian of wheel rotation is r metres (pitfall §7.1: not 2·r)
        assert_relative_eq!(o.pose().x, r, epsilon = 1e-15);
        assert_eq!(o.pose().y, 0.0);
    }

    #[test]
    fn left_turn_moves_to_positive_y() {
        // Pitfall §7.3: a left (CCW) arc ends at y = R(1 − cos Δψ) > 0.
        let (dx, dy) = arc_increment(1.0, 0.0, 0.5);
        let radius = 1.0 / 0.5;
        assert_relative_eq!(dx, radius * 0.5f64.sin(), epsilon = 1e-12);
        assert_relative_eq!(dy, radius * (1.0 - 0.5f64.cos()), epsilon = 1e-12);
    }

    proptest! {
        #[test]
        fn arc_series_is_continuous(t in -1e-3f64..1e-3, sx in -2.0f64..2.0, sy in -0.5f64..0.5) {
            // series branch vs closed form around the switch point
            let (a, b) = arc_increment(sx, sy, t);
            // reference in cancellation-free form: (1 − cos t)/t = 2·sin²(t/2)/t
            let tt = if t.abs() < 1e-9 { 1e-9 } else { t };
            let c = (tt.sin() / tt, 2.0 * (0.5 * tt).sin().powi(2) / tt);
            prop_assert!((a - (c.0 * sx - c.1 * sy)).abs() < 1e-9);
            prop_assert!((b - (c.1 * sx + c.0 * sy)).abs() < 1e-9);
        }

        #[test]
        fn arc_jacobians_match_finite_differences(
            x in -5.0f64..5.0, y in -5.0f64..5.0, yaw in -3.0f64..3.0,
            ds in -0.5f64..0.5, dpsi in -0.3f64..0.3,
        ) {
            let p = Pose2 { x, y, yaw };
            let (f, g) = arc_jacobians(p, ds, dpsi);
            let h = 1e-6;
            let v = |q: Pose2| nalgebra::Vector3::new(q.x, q.y, q.yaw);
            let fd = |dp: Pose2, dds: f64, ddpsi: f64| {
                let plus = integrate_arc(Pose2 { x: p.x + dp.x, y: p.y + dp.y, yaw: p.yaw + dp.yaw }, ds + dds, 0.0, dpsi + ddpsi);
                let minus = integrate_arc(Pose2 { x: p.x - dp.x, y: p.y - dp.y, yaw: p.yaw - dp.yaw }, ds - dds, 0.0, dpsi - ddpsi);
                let mut d = (v(plus) - v(minus)) / (2.0 * h);
                d[2] = wrap_angle(plus.yaw - minus.yaw) / (2.0 * h);
                d
            };
            let cols_f = [fd(Pose2 { x: h, y: 0.0, yaw: 0.0 }, 0.0, 0.0), fd(Pose2 { x: 0.0, y: h, yaw: 0.0 }, 0.0, 0.0), fd(Pose2 { x: 0.0, y: 0.0, yaw: h }, 0.0, 0.0)];
            for (j, col) in cols_f.iter().enumerate() {
                for i in 0..3 { prop_assert!((f[(i, j)] - col[i]).abs() < 1e-6, "F[{i},{j}] {} vs {}", f[(i, j)], col[i]); }
            }
            let cols_g = [fd(Pose2::default(), h, 0.0), fd(Pose2::default(), 0.0, h)];
            for (j, col) in cols_g.iter().enumerate() {
                for i in 0..3 { prop_assert!((g[(i, j)] - col[i]).abs() < 1e-6, "G[{i},{j}] {} vs {}", g[(i, j)], col[i]); }
            }
        }

        #[test]
        fn least_squares_recovers_kinematic_motion(v in 0.2f64..3.0, delta in -0.6f64..0.6) {
            let g = AckermannGeometry::default();
            let cfg = WheelOdometryConfig { mode: OdometryMode::LeastSquares, ..Default::default() };
            let mut o = WheelOdometry::new(cfg).unwrap();
            let dt = 0.02;
            let w = g.yaw_rate(v, delta);
            let u = g.rolling_speeds(Vector2::new(v, 0.0), w, &g.wheel_steer_angles(delta));
            let s = o.step(&WheelSample {
                dt_s: dt,
                wheel_delta_rad: std::array::from_fn(|i| u[i] * dt / g.wheel_radius_m),
                steer_rad: Some(delta),
                heading_delta_rad: None,
            }).unwrap();
            prop_assert!((s.v_x - v).abs() < 1e-9);
            prop_assert!((s.yaw_rate - w).abs() < 1e-9);
            for r in s.residuals_m { prop_assert!(r.abs() < 1e-9); }
            // covariance symmetric positive semi-definite
            let c = s.twist_covariance;
            prop_assert!((c - c.transpose()).norm() < 1e-12);
            prop_assert!(c.symmetric_eigenvalues().iter().all(|e| *e >= -1e-15));
        }
    }

    #[test]
    fn differential_uses_the_fixed_axle_only() {
        // Pitfall §7.5: spin only the front wheels → no motion seen by the differential mode.
        let mut o = WheelOdometry::new(WheelOdometryConfig::default()).unwrap();
        let s = o
            .step(&WheelSample {
                dt_s: 0.02,
                wheel_delta_rad: [1.0, 2.0, 0.0, 0.0],
                ..Default::default()
            })
            .unwrap();
        assert_eq!(s.ds, 0.0);
        assert_eq!(s.dpsi, 0.0);
        // rear: right turns 0.1 rad more than left → Δψ = r·0.1/W
        let mut o = WheelOdometry::new(WheelOdometryConfig::default()).unwrap();
        let s = o
            .step(&WheelSample {
                dt_s: 0.02,
                wheel_delta_rad: [0.0, 0.0, 1.0, 1.1],
                ..Default::default()
            })
            .unwrap();
        let g = AckermannGeometry::default();
        assert_relative_eq!(s.dpsi, g.wheel_radius_m * 0.1 / g.track_m, epsilon = 1e-12);
    }

    #[test]
    fn track_width_comes_from_config_everywhere() {
        // Pitfall §7.4: the track is read once from the configuration; doubling it halves
        // both the heading increment and its standard deviation.
        let mk = |w: f64| {
            let cfg = WheelOdometryConfig {
                geometry: AckermannGeometry {
                    track_m: w,
                    ..Default::default()
                },
                ..Default::default()
            };
            let mut o = WheelOdometry::new(cfg).unwrap();
            o.step(&WheelSample {
                dt_s: 0.02,
                wheel_delta_rad: [0.0, 0.0, 1.0, 1.2],
                ..Default::default()
            })
            .unwrap()
        };
        let (a, b) = (mk(1.0), mk(2.0));
        assert_relative_eq!(a.dpsi, 2.0 * b.dpsi, epsilon = 1e-12);
        assert_relative_eq!(
            a.twist_covariance[(2, 2)],
            4.0 * b.twist_covariance[(2, 2)],
            epsilon = 1e-9
        );
    }

    #[test]
    fn twist_is_in_base_link_not_world() {
        // Pitfall §7.6: after turning 90° the forward velocity stays in twist.linear.x.
        let mut o = WheelOdometry::new(WheelOdometryConfig::default()).unwrap();
        o.reset(Pose2 {
            x: 0.0,
            y: 0.0,
            yaw: std::f64::consts::FRAC_PI_2,
        });
        let s = o
            .step(&WheelSample {
                dt_s: 0.1,
                wheel_delta_rad: [1.0; 4],
                ..Default::default()
            })
            .unwrap();
        let m = o.to_message(0, &s);
        let r = AckermannGeometry::default().wheel_radius_m;
        assert_relative_eq!(m.twist.twist.linear.x, r / 0.1, epsilon = 1e-12);
        assert_eq!(m.twist.twist.linear.y, 0.0);
        assert_relative_eq!(m.pose.pose.position.y, r, epsilon = 1e-12);
        assert_eq!(m.child_frame_id, "base_link");
    }

    #[test]
    fn covariance_follows_quantisation_and_slip() {
        // σ² per wheel = q²/6 + k|Δs|; v_x averages two wheels → var = σ²/2/dt².
        let cfg = WheelOdometryConfig::default();
        let r = cfg.geometry.wheel_radius_m;
        let q = 2.0 * std::f64::consts::PI * r / 4096.0;
        let mut o = WheelOdometry::new(cfg).unwrap();
        let s = o
            .step(&WheelSample {
                dt_s: 0.02,
                wheel_delta_rad: [0.2; 4],
                ..Default::default()
            })
            .unwrap();
        let var_w = q * q / 6.0 + 5e-4 * 0.2 * r + 1e-12;
        assert_relative_eq!(
            s.twist_covariance[(0, 0)],
            0.5 * var_w / 4e-4,
            max_relative = 1e-9
        );
    }

    #[test]
    fn external_heading_is_used_unhalved() {
        // Pitfall §7.1: the gyro heading increment enters as-is (no 0.5 factor).
        let cfg = WheelOdometryConfig {
            mode: OdometryMode::ExternalHeading,
            ..Default::default()
        };
        let mut o = WheelOdometry::new(cfg).unwrap();
        let s = o
            .step(&WheelSample {
                dt_s: 0.02,
                wheel_delta_rad: [0.1; 4],
                heading_delta_rad: Some(0.01),
                ..Default::default()
            })
            .unwrap();
        assert_eq!(s.dpsi, 0.01);
        assert_relative_eq!(o.pose().yaw, 0.01, epsilon = 1e-15);
    }
}
