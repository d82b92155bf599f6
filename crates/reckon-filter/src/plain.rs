//! Plain integration: the dead reckoning anyone writes first, and the baseline every reckon
//! result is compared with.
//!
//! At each gyro stamp `t_k` (Δt = t_k − t_{k−1}), with the gyro rate rotated into `base_link`
//! by the static mount, `ω = (R_base_imu · ω_imu)_z − b`, and the wheel speed `v` interpolated
//! linearly between the speed samples around `t_k` (a gyro sample waits for the next speed
//! sample; after the last one the last speed is held):
//!
//! ```text
//! ψ_k = ψ_{k−1} + ω Δt
//! x_k = x_{k−1} + v̄ Δt cos(ψ_{k−1} + ω Δt / 2)
//! y_k = y_{k−1} + v̄ Δt sin(ψ_{k−1} + ω Δt / 2),   v̄ = (v(t_{k−1}) + v(t_k)) / 2
//! ```
//!
//! The gyro bias `b` is the mean z rate over the rest the recording starts with: every gyro
//! sample stamped at or before the last speed sample that reads 0 before the first motion.
//! The samples between that reading and the first non-zero one (one period of the speed
//! signal: a slow speed signal still reads 0 while the vehicle already creeps) are integrated,
//! not averaged. Until then the vehicle is at rest and nothing is integrated. A recording that
//! does not start at rest keeps `b = 0` (or the configured bias).
//!
//! With GNSS (`gnss_topic`: NavSatFix fixes, in a local ENU frame about the first good fix,
//! or the positions of nav_msgs/Odometry in a world frame) the positions first align the dead-reckoned frame onto ENU (the planar rigid fit of the pairs once they
//! span `align_min_distance_m`, as the ESKF aligns), then each fix whose innovation passes a
//! χ² gate on the fix's own covariance plus the position's, `dᵀ (P_xy + R_xy)⁻¹ d ≤
//! gate_chi2`, resets the position to the fix (`P_xy = R_xy`). A run of `reacquire_after`
//! rejections in a row is taken as a true jump: that fix is accepted. The heading is never
//! corrected: this is integration with position resets, not a filter.
//!
//! The covariance is the first-order propagation of `[x, y, ψ, b]` with `F = ∂f/∂state` and
//! white noise: speed `σ_v = speed_noise_fraction·|v| + speed_noise_floor` (m/s), gyro
//! `gyro_noise_density` ((rad/s)/√Hz) and a bias random walk; `P_b` starts at the rest's
//! standard error (or `bias_sigma` without a rest). It is reported in the rl layout (x, y, yaw
//! entries; every other entry 0).

use crate::Estimate;
use crate::eskf::gnss::{Alignment, HeadingAligner};
use crate::estimator::{Estimator, Publish, PublishTimer, Subscription, TopicFilter};
use crate::frames::FrameGraph;
use crate::node::InputCounts;
use crate::state::{StateCovariance, StateVector, VX, VYAW, X, Y, YAW};
use nalgebra::{Matrix4, UnitQuaternion, Vector3};
use reckon_core::geodesy::{Datum, FixOptions, FixStream};
use reckon_core::msg::{Message, Record, TransformStamped, topics};
use reckon_core::time::ns_to_s;
use serde_json::{Map, Value, json};
use std::collections::{BTreeMap, VecDeque};

/// What plain integration reads and assumes.
#[derive(Debug, Clone, PartialEq)]
pub struct PlainConfig {
    /// nav_msgs/Odometry (or twist) with the forward speed in `twist.linear.x`.
    pub speed_topic: String,
    /// sensor_msgs/Imu with the gyro rates.
    pub imu_topic: String,
    /// The static transforms (`base_link → imu`).
    pub tf_static_topic: String,
    /// The vehicle's body frame.
    pub base_frame: String,
    /// Below this |speed| (m/s) the vehicle is at rest.
    pub rest_speed_mps: f64,
    /// Shortest initial rest whose mean is taken as the gyro bias, s.
    pub rest_min_s: f64,
    /// Gyro z bias when the recording does not start at rest, rad/s.
    pub bias_rad_s: f64,
    /// 1σ of that bias, rad/s.
    pub bias_sigma: f64,
    /// Gyro white noise, (rad/s)/√Hz.
    pub gyro_noise_density: f64,
    /// Gyro bias random walk, (rad/s)/√s.
    pub bias_random_walk: f64,
    /// Speed noise as a fraction of the speed.
    pub speed_noise_fraction: f64,
    /// Speed noise floor, m/s.
    pub speed_noise_floor: f64,
    /// NavSatFix topic whose fixes reset the position (None: dead reckoning only).
    pub gnss_topic: Option<String>,
    /// Distance the fixes must span before the frame alignment is solved, m.
    pub align_min_distance_m: f64,
    /// Largest RMS residual of an accepted alignment, m.
    pub align_max_rms_m: f64,
    /// χ² gate of a fix's innovation (2 degrees of freedom; 13.8 = 99.9 %).
    pub gate_chi2: f64,
    /// Rejections in a row after which a fix is accepted anyway (a true jump).
    pub reacquire_after: u32,
}

impl Default for PlainConfig {
    fn default() -> Self {
        PlainConfig {
            speed_topic: topics::WHEEL_ODOM.to_string(),
            imu_topic: topics::IMU.to_string(),
            tf_static_topic: topics::TF_STATIC.to_string(),
            base_frame: "base_link".to_string(),
            rest_speed_mps: 1e-3,
            rest_min_s: 1.0,
            bias_rad_s: 0.0,
            bias_sigma: 1e-3,
            gyro_noise_density: 1e-3,
            bias_random_walk: 1e-5,
            speed_noise_fraction: 0.01,
            speed_noise_floor: 0.01,
            gnss_topic: None,
            align_min_distance_m: 20.0,
            align_max_rms_m: 3.0,
            gate_chi2: 13.8,
            reacquire_after: 5,
        }
    }
}

impl PlainConfig {
    /// The configuration for a sensor set: it needs the wheels (a speed) and a gyro; `+gnss`
    /// resets the position to the GNSS positions on `/odometry/gps` (reckon's simulated
    /// recordings; NavSatFix or Odometry on any topic with `--gnss-topic`).
    pub fn for_set(set: crate::SensorSet) -> Result<PlainConfig, PlainError> {
        if !set.has_wheel() || !set.has_gyro() {
            return Err(PlainError(format!(
                "it runs on wheel+gyro (a speed and a yaw rate), not on {set}"
            )));
        }
        Ok(PlainConfig {
            gnss_topic: set.gnss.then(|| topics::GPS.to_string()),
            ..PlainConfig::default()
        })
    }
}

/// A configuration plain integration cannot run with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("plain integration: {0}")]
pub struct PlainError(pub String);

/// The initial rest, while it lasts: gyro z rates up to the last zero speed reading.
#[derive(Debug, Clone, Default)]
struct Rest {
    n: u64,
    sum: f64,
    sum_sq: f64,
    first_s: Option<f64>,
    last_s: f64,
}

impl Rest {
    fn push(&mut self, t: f64, w: f64) {
        self.first_s.get_or_insert(t);
        self.last_s = t;
        self.n += 1;
        self.sum += w;
        self.sum_sq += w * w;
    }
}

/// What the initial rest gave.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RestBias {
    pub start_s: f64,
    pub end_s: f64,
    pub samples: u64,
    /// Mean z rate, rad/s (the bias removed).
    pub bias: f64,
    /// Standard deviation of the samples, rad/s.
    pub std: f64,
}

/// Speed × heading from the gyro (see the module docs).
pub struct PlainIntegrator {
    cfg: PlainConfig,
    frames: FrameGraph,
    /// Mounts looked up so far: IMU frame → rotation into `base_link` (None: unknown frame).
    mounts: Vec<(String, Option<UnitQuaternion<f64>>)>,
    /// The last two speed samples (t, v), older first.
    speeds: [Option<(f64, f64)>; 2],
    /// Gyro samples (t, Δt, ω_z in base_link, bias not removed) waiting for a speed sample at
    /// or after their stamp.
    pending: VecDeque<(f64, f64, f64)>,
    moved: bool,
    rest: Option<Rest>,
    rest_bias: Option<RestBias>,
    bias: f64,
    last_gyro_s: Option<f64>,
    /// x, y, ψ.
    pose: Vector3<f64>,
    /// Covariance of [x, y, ψ, b].
    p: Matrix4<f64>,
    latest: Option<Estimate>,
    counts: BTreeMap<String, InputCounts>,
    fixes: Option<FixStream>,
    aligner: HeadingAligner,
    alignment: Option<Alignment>,
    /// Fix innovations rejected in a row, and in all.
    rejected_run: u32,
    gnss: GnssCounts,
    /// Live ([`Estimator::publish_on_timer`]): the latest estimate is published on this timer
    /// instead of every estimate as it is made.
    timer: Option<PublishTimer>,
}

/// What became of the fixes.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct GnssCounts {
    /// Fixes that reset the position.
    pub accepted: u64,
    /// Fixes refused by the χ² gate.
    pub rejected: u64,
    /// Fixes taken after a run of rejections (a true jump).
    pub reacquired: u64,
    /// Fixes used to solve the frame alignment (before it was accepted).
    pub aligning: u64,
}

impl PlainIntegrator {
    /// An integrator for `cfg` with extra static transforms (`--tf`).
    pub fn new(cfg: PlainConfig, transforms: &[TransformStamped]) -> Result<Self, PlainError> {
        let checks = [
            ("rest_speed_mps", cfg.rest_speed_mps),
            ("rest_min_s", cfg.rest_min_s),
            ("bias_sigma", cfg.bias_sigma),
            ("gyro_noise_density", cfg.gyro_noise_density),
            ("bias_random_walk", cfg.bias_random_walk),
            ("speed_noise_fraction", cfg.speed_noise_fraction),
            ("speed_noise_floor", cfg.speed_noise_floor),
            ("align_min_distance_m", cfg.align_min_distance_m),
            ("align_max_rms_m", cfg.align_max_rms_m),
            ("gate_chi2", cfg.gate_chi2),
        ];
        for (key, v) in checks {
            if !(v.is_finite() && v >= 0.0) {
                return Err(PlainError(format!(
                    "{key} = {v}: must be a finite number ≥ 0"
                )));
            }
        }
        if !cfg.bias_rad_s.is_finite() {
            return Err(PlainError(format!(
                "bias_rad_s = {}: must be finite",
                cfg.bias_rad_s
            )));
        }
        let mut frames = FrameGraph::new();
        for t in transforms {
            frames.insert(t).map_err(PlainError)?;
        }
        let mut p = Matrix4::zeros();
        p[(3, 3)] = cfg.bias_sigma * cfg.bias_sigma;
        let fixes = match &cfg.gnss_topic {
            Some(_) => Some(
                FixStream::new(Datum::FirstGoodFix, FixOptions::default())
                    .map_err(|e| PlainError(e.to_string()))?,
            ),
            None => None,
        };
        Ok(PlainIntegrator {
            aligner: HeadingAligner::new(cfg.align_min_distance_m, cfg.align_max_rms_m),
            fixes,
            alignment: None,
            rejected_run: 0,
            gnss: GnssCounts::default(),
            bias: cfg.bias_rad_s,
            cfg,
            frames,
            mounts: Vec::new(),
            speeds: [None, None],
            pending: VecDeque::new(),
            moved: false,
            rest: Some(Rest::default()),
            rest_bias: None,
            last_gyro_s: None,
            pose: Vector3::zeros(),
            p,
            latest: None,
            counts: BTreeMap::new(),
            timer: None,
        })
    }

    /// The initial rest's bias, once the vehicle has moved.
    pub fn rest_bias(&self) -> Option<RestBias> {
        self.rest_bias
    }

    fn count(&mut self, topic: &str) -> &mut InputCounts {
        if !self.counts.contains_key(topic) {
            self.counts
                .insert(topic.to_string(), InputCounts::default());
        }
        self.counts.get_mut(topic).expect("inserted")
    }

    fn skip(&mut self, topic: &str, reason: &str) {
        let c = self.count(topic);
        c.skipped += 1;
        *c.skip_reasons.entry(reason.to_string()).or_default() += 1;
    }

    /// The mount of `frame` in `base_link`, looked up once per frame.
    fn mount(&mut self, frame: &str) -> Option<UnitQuaternion<f64>> {
        if let Some((_, m)) = self.mounts.iter().find(|(f, _)| f == frame) {
            return *m;
        }
        let m = if frame.is_empty() || crate::frames::frame_key(frame) == self.cfg.base_frame {
            Some(UnitQuaternion::identity())
        } else {
            self.frames
                .lookup(&self.cfg.base_frame, frame)
                .map(|iso| iso.rotation)
        };
        self.mounts.push((frame.to_string(), m));
        m
    }

    /// Most gyro samples waiting for a speed sample (beyond, the oldest is integrated with
    /// the last speed held): 10 minutes at 1 kHz.
    const MAX_PENDING: usize = 600_000;

    /// The mean speed over (t − dt, t]: the mean of its ends (exact for a speed linear in
    /// time, as the interpolation makes it between samples).
    fn mean_speed(&self, t: f64, dt: f64) -> Option<f64> {
        Some(0.5 * (self.speed_at(t - dt)? + self.speed_at(t)?))
    }

    /// The speed at `t`: interpolated between the last two samples, held outside them.
    fn speed_at(&self, t: f64) -> Option<f64> {
        match self.speeds {
            [Some((t0, v0)), Some((t1, v1))] if t > t0 && t < t1 => {
                Some(v0 + (v1 - v0) * (t - t0) / (t1 - t0))
            }
            [Some((t0, v0)), Some(_)] if t <= t0 => Some(v0),
            [_, Some((_, v1))] => Some(v1),
            _ => None,
        }
    }

    fn on_speed(&mut self, topic: &str, t: f64, v: f64, out: Publish<'_>) {
        if !v.is_finite() {
            self.skip(topic, "non-finite speed");
            return;
        }
        if self.speeds[1].is_some_and(|(t1, _)| t <= t1) {
            self.skip(topic, "stamp not after the previous speed sample");
            return;
        }
        self.count(topic).used += 1;
        self.speeds = [self.speeds[1], Some((t, v))];
        if !self.moved {
            if v.abs() <= self.cfg.rest_speed_mps {
                // still at rest: the gyro samples up to this reading measure the bias
                while let Some(&(tg, _, w)) = self.pending.front() {
                    if tg > t {
                        break;
                    }
                    self.pending.pop_front();
                    if let Some(rest) = self.rest.as_mut() {
                        rest.push(tg, w);
                    }
                    // at rest the pose stands still
                    let e = self.estimate(tg, 0.0, 0.0);
                    self.latest = Some(e.clone());
                    out(e);
                }
                return;
            }
            self.moved = true;
            self.end_rest();
        }
        while let Some(&(tg, dt, w)) = self.pending.front() {
            if tg > t {
                break;
            }
            self.pending.pop_front();
            let v = self.mean_speed(tg, dt).unwrap_or(v);
            self.integrate(tg, dt, v, w - self.bias, out);
        }
    }

    /// The first motion: the rest's mean becomes the bias when the rest was long enough.
    fn end_rest(&mut self) {
        let Some(rest) = self.rest.take() else {
            return;
        };
        let Some(start) = rest.first_s else {
            return;
        };
        if rest.n < 2 || rest.last_s - start < self.cfg.rest_min_s {
            return;
        }
        let n = rest.n as f64;
        let mean = rest.sum / n;
        let var = ((rest.sum_sq - n * mean * mean) / (n - 1.0)).max(0.0);
        self.bias = mean;
        // the bias is known to the rest's standard error
        self.p[(3, 3)] = var / n;
        self.rest_bias = Some(RestBias {
            start_s: start,
            end_s: rest.last_s,
            samples: rest.n,
            bias: mean,
            std: var.sqrt(),
        });
    }

    fn on_gyro(
        &mut self,
        topic: &str,
        t: f64,
        w_in_imu: &Vector3<f64>,
        frame: &str,
        out: Publish<'_>,
    ) {
        if !w_in_imu.iter().all(|x| x.is_finite()) {
            self.skip(topic, "non-finite angular velocity");
            return;
        }
        let Some(base_from_imu) = self.mount(frame) else {
            self.skip(topic, "no transform from the IMU frame to base_link");
            return;
        };
        let w = (base_from_imu * w_in_imu).z;
        let Some(last) = self.last_gyro_s else {
            self.count(topic).used += 1;
            self.last_gyro_s = Some(t);
            return;
        };
        if t <= last {
            self.skip(topic, "stamp not after the previous gyro sample");
            return;
        }
        self.count(topic).used += 1;
        self.last_gyro_s = Some(t);
        let dt = t - last;
        let covered = self.speeds[1].is_some_and(|(ts, _)| t <= ts);
        if self.moved && covered && self.pending.is_empty() {
            let v = self.mean_speed(t, dt).expect("a speed sample");
            self.integrate(t, dt, v, w - self.bias, out);
            return;
        }
        self.pending.push_back((t, dt, w));
        if self.pending.len() > Self::MAX_PENDING {
            self.flush_one(out);
        }
    }

    /// Integrates the oldest waiting gyro sample with the speed held (or, before any motion,
    /// counts it to the rest).
    fn flush_one(&mut self, out: Publish<'_>) {
        let Some((t, dt, w)) = self.pending.pop_front() else {
            return;
        };
        match (self.moved, self.mean_speed(t, dt)) {
            (true, Some(v)) => self.integrate(t, dt, v, w - self.bias, out),
            _ => {
                if let Some(rest) = self.rest.as_mut() {
                    rest.push(t, w);
                }
            }
        }
    }

    fn on_fix(&mut self, topic: &str, fix: &reckon_core::msg::NavSatFix) {
        let Some(stream) = self.fixes.as_mut() else {
            return;
        };
        let Some(enu) = stream.push(fix) else {
            self.skip(topic, "fix without a position (status or values)");
            return;
        };
        self.on_position(topic, enu.stamp_ns, &enu.position, &enu.covariance);
    }

    /// A GNSS position (ENU, or any world frame the alignment maps onto the dead-reckoned one).
    fn on_position(
        &mut self,
        topic: &str,
        stamp_ns: i64,
        position: &Vector3<f64>,
        covariance: &nalgebra::Matrix3<f64>,
    ) {
        let finite = position
            .iter()
            .chain(covariance.iter())
            .all(|v| v.is_finite());
        let positive = covariance[(0, 0)] > 0.0 && covariance[(1, 1)] > 0.0;
        if !(finite && positive) {
            self.skip(topic, "non-finite position or covariance not positive");
            return;
        }
        if !self.moved {
            // at rest the alignment has nothing to fit; the position stays at the origin
            self.count(topic).used += 1;
            return;
        }
        let t = ns_to_s(stamp_ns);
        let xy = nalgebra::Vector2::new(self.pose.x, self.pose.y);
        let Some(a) = self.alignment else {
            self.gnss.aligning += 1;
            self.count(topic).used += 1;
            let var = 0.5 * (covariance[(0, 0)] + covariance[(1, 1)]);
            self.alignment = self.aligner.add(t, xy, position.xy(), var);
            return;
        };
        let z = a.odom_from_enu(position);
        let r = a.rotate_cov(covariance);
        let r2 = r.fixed_view::<2, 2>(0, 0).into_owned();
        let d = nalgebra::Vector2::new(z.x - self.pose.x, z.y - self.pose.y);
        let s = self.p.fixed_view::<2, 2>(0, 0).into_owned() + r2;
        let chi2 = s.try_inverse().map(|si| (d.transpose() * si * d)[(0, 0)]);
        let pass = chi2.is_some_and(|c| c <= self.cfg.gate_chi2);
        if !pass && self.rejected_run + 1 < self.cfg.reacquire_after.max(1) {
            self.rejected_run += 1;
            self.gnss.rejected += 1;
            self.count(topic).rejected += 1;
            return;
        }
        if !pass {
            self.gnss.reacquired += 1;
        }
        self.rejected_run = 0;
        self.gnss.accepted += 1;
        self.count(topic).used += 1;
        self.pose.x = z.x;
        self.pose.y = z.y;
        // the position is now the fix's: its covariance, uncorrelated with heading and bias
        for i in 0..2 {
            for j in 0..4 {
                self.p[(i, j)] = 0.0;
                self.p[(j, i)] = 0.0;
            }
        }
        self.p.fixed_view_mut::<2, 2>(0, 0).copy_from(&r2);
    }

    fn integrate(&mut self, t: f64, dt: f64, v: f64, w: f64, out: Publish<'_>) {
        let heading = self.pose.z + 0.5 * w * dt;
        let (s, c) = heading.sin_cos();
        self.pose.x += v * dt * c;
        self.pose.y += v * dt * s;
        self.pose.z = reckon_core::rotation::wrap_angle(self.pose.z + w * dt);
        let mut f = Matrix4::identity();
        f[(0, 2)] = -v * dt * s;
        f[(1, 2)] = v * dt * c;
        f[(0, 3)] = 0.5 * v * dt * dt * s;
        f[(1, 3)] = -0.5 * v * dt * dt * c;
        f[(2, 3)] = -dt;
        let sv = self.cfg.speed_noise_fraction * v.abs() + self.cfg.speed_noise_floor;
        let mut q = Matrix4::zeros();
        q[(0, 0)] = (sv * dt * c).powi(2);
        q[(1, 1)] = (sv * dt * s).powi(2);
        q[(0, 1)] = (sv * dt).powi(2) * c * s;
        q[(1, 0)] = q[(0, 1)];
        q[(2, 2)] = self.cfg.gyro_noise_density.powi(2) * dt;
        q[(3, 3)] = self.cfg.bias_random_walk.powi(2) * dt;
        self.p = f * self.p * f.transpose() + q;
        self.p = 0.5 * (self.p + self.p.transpose());
        let e = self.estimate(t, v, w);
        self.latest = Some(e.clone());
        out(e);
    }

    fn estimate(&self, t: f64, v: f64, w: f64) -> Estimate {
        let mut state = StateVector::zeros();
        state[X] = self.pose.x;
        state[Y] = self.pose.y;
        state[YAW] = self.pose.z;
        state[VX] = v;
        state[VYAW] = w;
        let mut cov = StateCovariance::zeros();
        let idx = [X, Y, YAW];
        for (a, &i) in idx.iter().enumerate() {
            for (b, &j) in idx.iter().enumerate() {
                cov[(i, j)] = self.p[(a, b)];
            }
        }
        Estimate {
            stamp_ns: reckon_core::time::s_to_ns(t),
            state,
            covariance: cov,
        }
    }
}

impl PlainIntegrator {
    /// Reads one record, handing the estimates it makes to `out`.
    fn read(&mut self, rec: &Record, out: Publish<'_>) {
        let t = ns_to_s(rec.stamp_ns());
        match &rec.msg {
            Message::Tf(v) if rec.topic == self.cfg.tf_static_topic => {
                for tf in v {
                    // a transform the graph refuses (a cycle, a second parent) is not used
                    if self.frames.insert(tf).is_ok() {
                        self.mounts.clear();
                    }
                }
            }
            Message::Imu(m) if rec.topic == self.cfg.imu_topic => {
                let frame = m.header.frame_id.clone();
                self.on_gyro(&rec.topic, t, &m.angular_velocity, &frame, out);
            }
            Message::NavSatFix(f) if self.cfg.gnss_topic.as_deref() == Some(&rec.topic) => {
                let topic = rec.topic.clone();
                self.on_fix(&topic, f);
            }
            Message::Odometry(o) if self.cfg.gnss_topic.as_deref() == Some(&rec.topic) => {
                let topic = rec.topic.clone();
                let cov = o.pose.covariance.fixed_view::<3, 3>(0, 0).into_owned();
                self.on_position(&topic, o.header.stamp_ns, &o.pose.pose.position, &cov);
            }
            Message::Odometry(o) if rec.topic == self.cfg.speed_topic => {
                self.on_speed(&rec.topic, t, o.twist.twist.linear.x, out)
            }
            Message::TwistStamped(m) if rec.topic == self.cfg.speed_topic => {
                self.on_speed(&rec.topic, t, m.twist.linear.x, out)
            }
            Message::TwistWithCovarianceStamped(m) if rec.topic == self.cfg.speed_topic => {
                self.on_speed(&rec.topic, t, m.twist.twist.linear.x, out)
            }
            _ if rec.topic == self.cfg.speed_topic || rec.topic == self.cfg.imu_topic => {
                let topic = rec.topic.clone();
                self.skip(&topic, "unexpected message type");
            }
            _ => {}
        }
    }
}

impl Estimator for PlainIntegrator {
    fn name(&self) -> &'static str {
        "plain"
    }

    fn wants(&self) -> TopicFilter {
        let mut topics = vec![
            self.cfg.speed_topic.clone(),
            self.cfg.imu_topic.clone(),
            self.cfg.tf_static_topic.clone(),
        ];
        topics.extend(self.cfg.gnss_topic.clone());
        Box::new(move |t: &str| topics.iter().any(|x| x == t))
    }

    fn input_topics(&self) -> Vec<String> {
        let mut t = vec![self.cfg.speed_topic.clone(), self.cfg.imu_topic.clone()];
        t.extend(self.cfg.gnss_topic.clone());
        t
    }

    fn subscriptions(&self) -> Vec<Subscription> {
        vec![
            Subscription {
                topic: self.cfg.speed_topic.clone(),
                ros2_type: "nav_msgs/msg/Odometry",
                queue: 50,
            },
            Subscription {
                topic: self.cfg.imu_topic.clone(),
                ros2_type: "sensor_msgs/msg/Imu",
                queue: 100,
            },
        ]
    }

    fn process(&mut self, rec: &Record, out: Publish<'_>) {
        match self.timer {
            // on a timer the estimates only update `latest`
            Some(_) => self.read(rec, &mut |_| {}),
            None => self.read(rec, out),
        }
    }

    fn advance(&mut self, now_ns: i64, out: Publish<'_>) {
        if let Some(e) = self
            .timer
            .as_mut()
            .and_then(|t| t.tick(now_ns, self.latest.as_ref()))
        {
            out(e);
        }
    }

    fn finish(&mut self, out: Publish<'_>) {
        // after the last speed sample its speed is held
        while !self.pending.is_empty() {
            match self.timer {
                Some(_) => self.flush_one(&mut |_| {}),
                None => self.flush_one(out),
            }
        }
    }

    fn publish_on_timer(&mut self, frequency_hz: f64) {
        self.timer = Some(PublishTimer::new(frequency_hz));
    }

    fn latest(&self) -> Option<Estimate> {
        self.latest.clone()
    }

    fn publish_hz(&self) -> Option<f64> {
        None
    }

    fn output_frames(&self) -> (String, String) {
        ("odom".to_string(), self.cfg.base_frame.clone())
    }

    fn inputs(&self) -> BTreeMap<String, InputCounts> {
        self.counts.clone()
    }

    fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if self.rest_bias.is_none() && self.moved {
            w.push(format!(
                "the recording does not start with {} s at rest: the gyro bias is {} rad/s, \
                 not measured",
                self.cfg.rest_min_s, self.bias
            ));
        }
        w
    }

    fn summary(&self) -> Map<String, Value> {
        let inputs: Map<String, Value> = self
            .counts
            .iter()
            .map(|(t, c)| (t.clone(), c.to_json()))
            .collect();
        let mut m = Map::new();
        m.insert("inputs".into(), Value::Object(inputs));
        m.insert("gyro_bias".into(), json!(self.bias));
        m.insert("rest".into(), json!(self.rest_bias));
        if self.cfg.gnss_topic.is_some() {
            m.insert(
                "gnss".into(),
                json!({"alignment": self.alignment, "fixes": self.gnss}),
            );
        }
        m
    }

    fn report(&self) -> Vec<String> {
        let mut lines = vec![match &self.rest_bias {
            Some(r) => format!(
                "  gyro bias {:.3e} rad/s from the rest {:.1}–{:.1} s ({} samples, σ {:.2e})",
                r.bias, r.start_s, r.end_s, r.samples, r.std
            ),
            None => format!("  gyro bias {:.3e} rad/s (no initial rest)", self.bias),
        }];
        lines.extend(self.counts.iter().map(|(t, c)| c.report_line(t)));
        lines
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use reckon_core::msg::{Header, Imu, Odometry};

    fn imu(t: f64, wz: f64) -> Record {
        let m = Imu {
            header: Header {
                stamp_ns: reckon_core::time::s_to_ns(t),
                frame_id: "base_link".into(),
            },
            angular_velocity: Vector3::new(0.0, 0.0, wz),
            ..Imu::default()
        };
        Record {
            topic: topics::IMU.into(),
            log_time_ns: m.header.stamp_ns,
            msg: Message::Imu(m),
        }
    }

    fn speed(t: f64, v: f64) -> Record {
        let mut o = Odometry::default();
        o.header.stamp_ns = reckon_core::time::s_to_ns(t);
        o.twist.twist.linear.x = v;
        Record {
            topic: topics::WHEEL_ODOM.into(),
            log_time_ns: o.header.stamp_ns,
            msg: Message::Odometry(Box::new(o)),
        }
    }

    /// Runs `records` (sorted by stamp) and returns every estimate.
    fn run(p: &mut PlainIntegrator, mut records: Vec<Record>) -> Vec<Estimate> {
        records.sort_by_key(|r| r.log_time_ns);
        let mut out = Vec::new();
        for r in &records {
            p.process(r, &mut |e| out.push(e));
        }
        p.finish(&mut |e| out.push(e));
        out
    }

    /// A rest with a gyro bias of 0.01 rad/s while the 1 Hz speed reads 0 (up to 9 s), a
    /// speed of 2 m/s read at 10 s (interpolated: 1 m straight ahead from 9 to 10 s, the gyro
    /// reading the bias), then a turn at ω = 0.1 rad/s (measured 0.11) at 2 m/s for 10 s: a
    /// circle of radius 20 m. At 20 s the heading is 1 rad and the position
    /// (1 + R sin ψ, R (1 − cos ψ)) = (17.829, 9.194) m; the scheme is exact for a constant
    /// rate up to the chord 2R sin(ωΔt/2) ≈ vΔt (4e-7 relative at ωΔt = 0.01).
    #[test]
    fn a_circle_after_a_rest_is_integrated_with_the_rest_bias_removed() {
        let mut recs = Vec::new();
        for k in 0..=2000 {
            let t = k as f64 * 0.01;
            let w = if t <= 10.0 { 0.01 } else { 0.11 };
            recs.push(imu(t, w));
        }
        for k in 0..=20 {
            let t = k as f64;
            recs.push(speed(t, if t < 10.0 { 0.0 } else { 2.0 }));
        }
        let mut p = PlainIntegrator::new(PlainConfig::default(), &[]).unwrap();
        let est = run(&mut p, recs);
        let rest = p.rest_bias().expect("rest");
        assert!((rest.bias - 0.01).abs() < 1e-12, "{rest:?}");
        // the rest ends at the last zero reading, 9 s (one speed period before the motion)
        assert!((rest.end_s - 9.0).abs() < 1e-9, "{rest:?}");
        let last = est.last().expect("estimates");
        assert!((ns_to_s(last.stamp_ns) - 20.0).abs() < 1e-9);
        let (r, psi) = (20.0, 1.0);
        assert!((last.yaw() - psi).abs() < 1e-9, "{}", last.yaw());
        let want = (1.0 + r * psi.sin(), r * (1.0 - psi.cos()));
        let got = last.position();
        assert!(
            (got.x - want.0).abs() < 1e-4 && (got.y - want.1).abs() < 1e-4,
            "{got:?}"
        );
        // one estimate per gyro stamp (the first only starts the clock), never two with one
        // stamp; those of the rest stand still at the origin
        assert_eq!(est.len(), 2000);
        assert!(est[..900].iter().all(|e| e.position() == Vector3::zeros()));
        assert!(est.windows(2).all(|w| w[0].stamp_ns < w[1].stamp_ns));
    }

    /// Live, on a 10 Hz timer (the node's `frequency`), plain integration publishes its latest
    /// estimate once per 100 ms tick instead of one per gyro sample. Gyro and speed at 100 Hz
    /// on the same stamps over 0..20 s (the gyro first), the clock advanced to each stamp once
    /// its records are read: the estimate of each stamp is made at that stamp, the timer starts at 0 s and
    /// ticks at 0.1, 0.2, … 20.0 s: 200 publications, each the estimate of its tick's stamp,
    /// the last the final pose of the run without a timer.
    #[test]
    fn issue31_plain_in_the_live_node_publishes_on_its_timer() {
        let mut recs = Vec::new();
        for k in 0..=2000 {
            let t = k as f64 * 0.01;
            // the gyro sample first: the speed read at its stamp integrates it
            recs.push(imu(t, if t <= 10.0 { 0.01 } else { 0.11 }));
            recs.push(speed(t, if t < 10.0 { 0.0 } else { 2.0 }));
        }
        let mut all = PlainIntegrator::new(PlainConfig::default(), &[]).unwrap();
        let every = run(&mut all, recs.clone());
        assert_eq!(
            every.len(),
            2000,
            "one estimate per gyro stamp after the first"
        );
        let mut live = PlainIntegrator::new(PlainConfig::default(), &[]).unwrap();
        live.publish_on_timer(10.0);
        let mut got = Vec::new();
        for pair in recs.chunks(2) {
            for r in pair {
                live.process(r, &mut |e| got.push(e));
            }
            live.advance(pair[0].log_time_ns, &mut |e| got.push(e));
        }
        live.finish(&mut |e| got.push(e));
        assert_eq!(got.len(), 200);
        for (i, e) in got.iter().enumerate() {
            let tick = reckon_core::time::s_to_ns((i + 1) as f64 * 0.1);
            assert!((e.stamp_ns - tick).abs() < 1000, "{i}: {}", e.stamp_ns);
        }
        let (a, b) = (got.last().unwrap(), every.last().unwrap());
        assert_eq!(
            (a.stamp_ns, a.position(), a.yaw()),
            (b.stamp_ns, b.position(), b.yaw())
        );
    }

    /// The covariance stays symmetric positive semi-definite, and the heading variance grows
    /// by σ_g²·Δt per step plus the bias term (P_b Δt² accumulated).
    #[test]
    fn covariance_is_symmetric_psd_and_heading_variance_grows_as_derived() {
        let cfg = PlainConfig {
            bias_sigma: 0.0,
            bias_random_walk: 0.0,
            ..PlainConfig::default()
        };
        let sg = cfg.gyro_noise_density;
        let mut p = PlainIntegrator::new(cfg, &[]).unwrap();
        let mut recs = vec![speed(0.0, 1.0)];
        for k in 0..=100 {
            recs.push(imu(k as f64 * 0.1, 0.0));
        }
        let est = run(&mut p, recs);
        let last = est.last().unwrap();
        let var_yaw = last.covariance[(YAW, YAW)];
        assert!((var_yaw - sg * sg * 10.0).abs() < 1e-15, "{var_yaw}");
        let c3 = p.p;
        assert!((c3 - c3.transpose()).norm() < 1e-18);
        assert!(c3.symmetric_eigenvalues().iter().all(|&l| l > -1e-15));
    }

    /// A mount rotated by yaw −π/2 (IMU y forward, as on the Kingston car) leaves the z rate
    /// alone; a mount upside down (roll π) flips its sign.
    #[test]
    fn the_gyro_is_rotated_into_base_link_by_the_static_mount() {
        for (roll, sign) in [(0.0, 1.0), (std::f64::consts::PI, -1.0)] {
            let tf = crate::frames::transform_from_xyz_rpy(
                "base_link",
                "imu_link",
                [0.0; 3],
                [roll, 0.0, -std::f64::consts::FRAC_PI_2],
            );
            let mut p = PlainIntegrator::new(PlainConfig::default(), &[tf]).unwrap();
            let mut recs = vec![speed(0.0, 1.0)];
            for k in 0..=10 {
                let mut r = imu(k as f64 * 0.1, 0.2);
                if let Message::Imu(m) = &mut r.msg {
                    m.header.frame_id = "imu_link".into();
                }
                recs.push(r);
            }
            let est = run(&mut p, recs);
            let yaw = est.last().unwrap().yaw();
            assert!((yaw - sign * 0.2).abs() < 1e-9, "roll {roll}: yaw {yaw}");
        }
    }
}
