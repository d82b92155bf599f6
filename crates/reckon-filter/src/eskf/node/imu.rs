//! IMU messages: mount rotation, rest calibration, propagation, gravity and yaw-rate updates.

use nalgebra::{UnitQuaternion, Vector2, Vector3};
use reckon_core::msg::Imu;
use reckon_core::rotation::{normalize_quat, rpy_from_quat};

use super::EskfNode;
use crate::eskf::consider::{self, correct_partial};
use crate::eskf::filter::{Gate, Outcome, PlanarInput, Propagation};
use crate::eskf::front_axle::front_axle_velocity;
use crate::eskf::measure;
use crate::eskf::state::ErrVec;

/// The longest span of a standstill's rates fused as one zero-rate update (s): a long rest is
/// fused in parts this long, as it goes (a standing vehicle's bias is known before it moves;
/// a bias instability's correlation time is seconds, so the parts' wander is nearly
/// independent and each carries its own floor).
const STOP_UPDATE_SPAN_S: f64 = 30.0;

impl EskfNode {
    /// Adds a standstill rate to the pending zero-rate update; the mean rate and the number
    /// of samples when the update is due (every sample when `interval` is 0). The interval
    /// counts from the sample before the first pending one, and is reached within half a
    /// sample.
    fn zero_rate_due(
        &mut self,
        t: f64,
        rate: &Vector3<f64>,
        interval: f64,
    ) -> Option<(Vector3<f64>, u32)> {
        if interval <= 0.0 {
            return Some((*rate, 1));
        }
        let z = &mut self.zero_rate;
        if z.n == 0 {
            z.sum = Vector3::zeros();
            z.from = t - self.imu_dt;
        }
        z.sum += rate;
        z.n += 1;
        if t - z.from < interval - 0.5 * self.imu_dt {
            return None;
        }
        let due = (z.sum / f64::from(z.n), z.n);
        z.n = 0;
        Some(due)
    }

    pub(super) fn on_imu(&mut self, topic: &str, t: f64, m: &Imu) -> bool {
        let cfg = std::sync::Arc::clone(&self.cfg);
        let s = &cfg.sensors;
        if !(s.gyro || s.accel) {
            return self.skip(topic);
        }
        let base_from_imu = self.mounts.imu(&m.header.frame_id);
        let q_bi = base_from_imu.rotation;
        let rate = q_bi * m.angular_velocity;
        // Lever arm r of the IMU from the base origin: the IMU also feels the centripetal
        // acceleration ω×(ω×r) of its offset (the angular-acceleration term is left out).
        let r = base_from_imu.translation.vector;
        let accel = q_bi * m.linear_acceleration - rate.cross(&rate.cross(&r));
        if !rate.iter().chain(accel.iter()).all(|v| v.is_finite()) {
            return self.skip(topic);
        }
        if self.mode == Propagation::Planar && !s.gyro {
            return self.skip(topic);
        }
        if self.filter.is_none() {
            self.init(t);
        }
        if t < self.t_prop - 1e-9 {
            return self.skip(topic);
        }
        let dt = t - self.t_prop;
        if dt > 0.0 && dt < 1.0 {
            self.imu_dt = 0.9 * self.imu_dt + 0.1 * dt;
        }
        let wheels_at_rest = self.at_rest(rate.z);
        // The start-up rest calibration keeps the wheels' view (a false veto would end it).
        self.rest_step(t, &rate, wheels_at_rest);
        let vetoed = self.accel_says_moving(&accel) || self.gyro_says_turning(&rate);
        // after motion, a standstill begins once nothing has said "moving" for the hold-off
        // (before the first wheel message the rest is unknown, not ended)
        if let Some(w) = self.wheel {
            if vetoed || !w.quiet {
                self.quiet_since = None;
                self.zero_rate_held.clear();
            } else {
                self.quiet_since.get_or_insert(t);
            }
        }
        let standstill = wheels_at_rest
            && !vetoed
            && self
                .quiet_since
                .is_some_and(|since| t - since >= self.standstill_holdoff());
        if self.yaw_lag_pending() {
            self.yaw_lag.push_gyro(t, rate.z);
        }
        self.propagate_on_imu(dt, &rate, &accel, standstill);
        self.t_prop = self.t_prop.max(t);
        self.last_rate = rate;
        self.last_accel = accel;
        self.gyro_sum += rate;
        self.gyro_n += 1;
        // Standstill never moves the position: the zero-rate update corrects the calibration
        // states only, the zero-velocity update everything but the position
        // ([`crate::eskf::consider`]).
        if !standstill {
            self.zero_rate.n = 0;
            self.zero_velocity_at = None;
            self.fuse_stop_rates();
        }
        if standstill && s.gyro {
            self.update_at_rest(t, &rate);
        }
        let rejected = self.update_roll_pitch(t, m, &q_bi, standstill);
        if rejected {
            self.count(topic).rejected += 1;
        } else {
            self.count(topic).used += 1;
        }
        true
    }

    /// Propagates the filter over `dt` with the IMU's rate and specific force (base frame):
    /// planar from the gyro's yaw rate and the wheels' speed (the front axle's while the rear
    /// slips), or inertial; at a standstill the heading (planar) or position (inertial) holds.
    fn propagate_on_imu(
        &mut self,
        dt: f64,
        rate: &Vector3<f64>,
        accel: &Vector3<f64>,
        standstill: bool,
    ) {
        let geometry = self.geometry;
        let mode = self.mode;
        let wheel = self.wheel;
        let (q_u, q_l) = {
            let f = self.filter.as_ref().expect("initialised");
            let u = wheel
                .map(|w| measure::wheel_speed(&f.x, &geometry, &w.reading).0)
                .unwrap_or(0.0);
            self.speed_psd(u, f.corrected_rate(rate).z)
        };
        let gyro_psd = self.gyro_psd;
        let front_axle_in_slip = self.slip.is_flagged() && self.cfg.slip.front_axle_speed;
        let f = self.filter.as_mut().expect("initialised");
        let held = &mut self.held_turn;
        if !standstill && held.var > 0.0 {
            f.turn_heading(held.yaw, &held.jac, held.var);
            *held = Default::default();
        }
        match mode {
            Propagation::Planar => {
                // At rest the heading holds (the gyro's reading is its bias and noise); what
                // the gyro turned is kept until the next wheel reading at rest.
                let (w, jw) = if standstill {
                    let (w_held, jw_held) = measure::gyro_yaw_rate(&f.x, rate.z);
                    held.yaw += w_held * dt;
                    held.jac += jw_held * dt;
                    held.var += gyro_psd * dt;
                    (0.0, ErrVec::zeros())
                } else {
                    measure::gyro_yaw_rate(&f.x, rate.z)
                };
                let front = wheel
                    .filter(|_| front_axle_in_slip)
                    .and_then(|e| front_axle_velocity(&f.x, &geometry, &e.reading, w, &jw));
                let (u, ju, v_lat, j_lat) = if let Some(fa) = front {
                    (fa.u, fa.ju, fa.v_lat, fa.j_lat)
                } else {
                    let (u, ju) = wheel
                        .map(|w| measure::wheel_speed(&f.x, &geometry, &w.reading))
                        .unwrap_or((0.0, ErrVec::zeros()));
                    let (v_lat, j_lat) = measure::sideslip(&f.x, u, &ju, w, &jw);
                    (u, ju, v_lat, j_lat)
                };
                let (mut ju, mut j_lat) = (ju, j_lat);
                f.fold_scale_jac(&mut ju);
                f.fold_scale_jac(&mut j_lat);
                let input = PlanarInput {
                    speed: u,
                    speed_jac: ju,
                    lateral_speed: v_lat,
                    lateral_jac: j_lat,
                    speed_psd: q_u,
                    lateral_psd: q_l,
                    yaw_rate: w,
                    yaw_rate_jac: jw,
                    yaw_rate_psd: if standstill { 0.0 } else { gyro_psd },
                };
                f.propagate_planar(&input, dt);
            }
            Propagation::Inertial if standstill => f.propagate_inertial_at_rest(rate, accel, dt),
            Propagation::Inertial => f.propagate_inertial(rate, accel, dt),
        }
    }

    /// At a standstill with a gyro: the rates gathered for the standstill's zero-rate update
    /// ([`Self::fuse_stop_rates`], once it ends) and, in inertial mode, the zero-velocity
    /// update (everything but the position), when due.
    fn update_at_rest(&mut self, t: f64, rate: &Vector3<f64>) {
        let cfg = std::sync::Arc::clone(&self.cfg);
        let mode = self.mode;
        if let Some((mean, n)) = self.zero_rate_due(t, rate, cfg.imu.zero_rate_interval_s) {
            self.zero_rate_held.push_back((t, mean, n));
        }
        let holdoff = self.standstill_holdoff();
        while let Some(&(end, mean, n)) = self.zero_rate_held.front() {
            if end > t - holdoff {
                break;
            }
            self.zero_rate_held.pop_front();
            let stop = &mut self.stop_rates;
            if stop.n == 0 {
                stop.from = end;
            }
            stop.sum += mean * f64::from(n);
            stop.n += n;
            if end - stop.from >= STOP_UPDATE_SPAN_S {
                self.fuse_stop_rates();
            }
        }
        let f = self.filter.as_mut().expect("initialised");
        let interval = cfg.imu.zero_velocity_interval_s;
        let due = self
            .zero_velocity_at
            .is_none_or(|at| t - at >= interval - 0.5 * self.imu_dt);
        if mode == Propagation::Inertial && due {
            // the samples this update stands for (1 at the first of a standstill)
            let n = self
                .zero_velocity_at
                .map(|at| ((t - at) / self.imu_dt).round().max(1.0))
                .unwrap_or(1.0);
            self.zero_velocity_at = Some(t);
            let c = measure::zero_velocity(&f.x, 1e-6 / n);
            let o = correct_partial(f, &c, Gate::OPEN, &consider::all_but_position());
            self.record_nis("zero_velocity", 3, &o);
        }
    }

    /// The zero-rate update of a standstill that has ended or gathered
    /// [`STOP_UPDATE_SPAN_S`] of rates (calibration states only): the
    /// mean of its rates that were followed by at least the hold-off of standstill, with the
    /// white noise's variance over their number plus `imu.gyro_bias_instability`² — the
    /// rates' correlated part, which averaging over one stop does not remove. Fused as one
    /// update per stop: the same white-noise information as one per sample, while a floor
    /// added to each of many updates would vanish in their sum. (With the floor left out, a
    /// 15 s stop of an 8 °/h gyro was trusted to 3.4e-5 rad/s while its mean wandered
    /// 4.8e-5 about the bias of the drive around it.)
    fn fuse_stop_rates(&mut self) {
        let n = self.stop_rates.n;
        if n == 0 {
            return;
        }
        let mean = self.stop_rates.sum / f64::from(n);
        self.stop_rates = Default::default();
        let per_sample_var = self.gyro_psd / self.imu_dt.max(1e-4);
        let mode = self.mode;
        let Some(f) = self.filter.as_mut() else {
            return;
        };
        let var = per_sample_var / f64::from(n) + self.bias_floor_var;
        let cal = consider::calibration_only();
        let o = match mode {
            Propagation::Planar => {
                let c = measure::zero_yaw_rate(&f.x, mean.z, var);
                correct_partial(f, &c, Gate::OPEN, &cal)
            }
            Propagation::Inertial => {
                let c = measure::zero_rate(&f.x, &mean, var);
                correct_partial(f, &c, Gate::OPEN, &cal)
            }
        };
        self.record_nis(
            "zero_rate",
            if mode == Propagation::Planar { 1 } else { 3 },
            &o,
        );
    }

    /// The IMU's roll and pitch (inertial mode, when its orientation is given and due);
    /// true when the update was rejected.
    fn update_roll_pitch(
        &mut self,
        t: f64,
        m: &Imu,
        q_bi: &UnitQuaternion<f64>,
        standstill: bool,
    ) -> bool {
        let cfg = std::sync::Arc::clone(&self.cfg);
        let mode = self.mode;
        let mut rejected = false;
        let f = self.filter.as_mut().expect("initialised");
        let interval = cfg.imu.orientation_interval_s;
        let since = self.orientation_at.map(|at| t - at);
        if mode == Propagation::Inertial
            && cfg.sensors.orientation
            && m.orientation_covariance[(0, 0)] >= 0.0
            && since.is_none_or(|d| d >= interval - 1e-9)
            && let Some(q_wi) = normalize_quat(&m.orientation)
        {
            // the spacing of the updates: the sample's when every sample is fused
            let spacing = if interval > 0.0 {
                since.unwrap_or(interval).max(self.imu_dt)
            } else {
                self.imu_dt
            };
            self.orientation_at = Some(t);
            let q_wb = q_wi * q_bi.inverse();
            let rpy = rpy_from_quat(&q_wb);
            let sig = cfg.imu.orientation_sigma_rad;
            let v = |x: f64| {
                if x > 0.0 && x.is_finite() {
                    x
                } else {
                    sig * sig
                }
            };
            let corr = (2.0 * cfg.imu.orientation_correlation_s / spacing.max(1e-4)).max(1.0);
            let var = Vector2::new(
                v(m.orientation_covariance[(0, 0)]),
                v(m.orientation_covariance[(1, 1)]),
            ) * corr;
            let c = measure::roll_pitch(&f.x, &Vector2::new(rpy.x, rpy.y), &var);
            let gate = Gate {
                inflate_above: f64::INFINITY,
                reject_above: 1e4,
            };
            let o = if standstill {
                correct_partial(f, &c, gate, &consider::all_but_position())
            } else {
                f.correct(&c, gate)
            };
            rejected |= matches!(o, Outcome::Rejected { .. });
            self.record_nis("roll_pitch", 2, &o);
        }
        rejected
    }
}
