//! Wheel inputs (odometry twist or joint states): speed and yaw-rate updates, slip
//! detection, standstill.

use nalgebra::Vector3;
use reckon_core::msg::{JointState, Odometry};

use super::{EskfNode, WheelEpoch};
use crate::eskf::features;
use crate::eskf::filter::{Gate, Outcome, PlanarInput, Propagation};
use crate::eskf::measure::{self, WheelReading};
use crate::eskf::slip::FrontRearCusum;
use crate::eskf::state::{ErrVec, idx};

impl EskfNode {
    pub(super) fn on_wheel_odometry(&mut self, topic: &str, t: f64, m: &Odometry) -> bool {
        // a yaw rate with a variance of 1e3 or more is robot_localization's "not measured"
        // (a speed-only vehicle bus): it is not fused, and what only it observes is frozen
        if self.cfg.sensors.wheel_yaw_rate
            && self.yaw_rate_unmeasured.is_none()
            && m.twist.covariance[(5, 5)] >= features::NOT_MEASURED_VARIANCE
        {
            self.yaw_rate_unmeasured(topic);
        }
        // a speed that may be a magnitude takes the direction found after the last stop
        let p = self
            .filter
            .as_ref()
            .map(|f| f.x.p_in_world.xy())
            .unwrap_or_default();
        let vx = self.direction.signed_speed(t, m.twist.twist.linear.x, p);
        // The speed a twist odometry reports holds until the next message: its own variance
        // and the hold error drive the forward-speed process noise (`speed_psd`).
        if let Some(q) = self
            .wheel
            .and_then(|w| odometry_speed_psd(&w.reading, t - w.t, m, vx))
        {
            self.speed_psd_of_odometry = q;
        }
        let var = m.twist.covariance[(5, 5)];
        self.wheel_rate_sigma =
            if var.is_finite() && var > 0.0 && var < features::NOT_MEASURED_VARIANCE {
                var.sqrt()
            } else {
                0.0
            };
        let reading = WheelReading::Twist {
            vx,
            wz: m.twist.twist.angular.z,
        };
        self.on_wheel(topic, t, reading)
    }

    pub(super) fn on_joint_states(&mut self, topic: &str, t: f64, m: &JointState) -> bool {
        let w = &self.cfg.wheel;
        let find = |name: &str| -> Option<usize> { m.name.iter().position(|n| n == name) };
        let rate = |name: &str| find(name).and_then(|i| m.velocity.get(i).copied());
        let angle = |name: &str| find(name).and_then(|i| m.position.get(i).copied());
        if let Some(d) = angle(&w.steer_joint)
            && d.is_finite()
        {
            self.last_steer = Some(d);
        }
        let (Some(rl), Some(rr)) = (rate(&w.rear_left_joint), rate(&w.rear_right_joint)) else {
            if find(&w.steer_joint).is_some() {
                self.count(topic).used += 1;
                return false;
            }
            return self.skip(topic);
        };
        let steer = self.last_steer;
        let reading = WheelReading::Encoders {
            rear_left: rl,
            rear_right: rr,
            front_left: rate(&w.front_left_joint),
            front_right: rate(&w.front_right_joint),
            steer,
        };
        self.on_wheel(topic, t, reading)
    }

    /// The odometry on `topic` does not measure the yaw rate: its yaw-rate updates stop, the
    /// gyro z scale (without GNSS, which would observe it) and the track width are frozen.
    fn yaw_rate_unmeasured(&mut self, topic: &str) {
        if self.yaw_rate_unmeasured.is_some() {
            return;
        }
        self.yaw_rate_unmeasured = Some(topic.to_string());
        if let Some(f) = self.filter.as_mut() {
            freeze_unobserved(f, self.cfg.sensors.gnss);
        }
    }

    fn on_wheel(&mut self, topic: &str, t: f64, reading: WheelReading) -> bool {
        if !reading_is_finite(&reading) {
            return self.skip(topic);
        }
        let wheel_only = self.mode == Propagation::Planar && !self.cfg.sensors.gyro;
        if self.filter.is_none() {
            if !wheel_only && self.cfg.sensors.gyro {
                // Wait for the IMU to start the filter, but remember the wheels.
                self.wheel = Some(WheelEpoch {
                    t,
                    reading,
                    standstill: self.is_standstill(&reading),
                    quiet: self.wheels_quiet(&reading),
                });
                return self.skip(topic);
            }
            self.init(t);
        }
        if t < self.t_prop - 1e-9 && wheel_only {
            return self.skip(topic);
        }
        let step = self.wheel_step(t, reading);
        if wheel_only {
            self.propagate_on_wheels(&step);
        } else if self.mode == Propagation::Planar {
            self.trapezoid_correction(&step);
        }
        let mut found = Findings::default();
        let (z_u, z_w) = measure::wheel_observables(&self.geometry, &reading);
        if self.yaw_lag_pending() && !step.standstill {
            let v = self.yaw_lag.push_wheel(t, z_w);
            if matches!(v, crate::eskf::yaw_lag::Verdict::Late { .. })
                && let Some(f) = self.filter.as_mut()
            {
                freeze_unobserved(f, self.cfg.sensors.gnss);
            }
        }
        // At a standstill the IMU's zero-velocity update (σ 1 mm/s on each axis) already says
        // what the wheels' zero speed says, more tightly than their noise: it is left to that.
        if self.mode == Propagation::Inertial
            && !(step.standstill && self.zero_velocity_at.is_some())
        {
            self.update_body_velocity(&step, z_u, &mut found);
        }
        // Gyro against the wheel yaw rates (differential, and steering when configured).
        if self.wheel_yaw_rate_fused() && self.gyro_n > 0 && !step.standstill {
            self.update_yaw_rates(&step, z_w, &mut found);
        }
        self.check_front_rear(&step, &mut found);
        self.close_wheel_step(topic, &step, &found);
        wheel_only
    }

    /// Planar mode with a gyro: the IMU steps since the previous wheel message moved the
    /// position with that message's speed `u₀` (the latest known); now that this one's `u₁`
    /// is known the interval's distance is the trapezoid's, so the position moves on by
    /// `(u₁ − u₀)·Δt/2` along the interval's mid heading. Without this a speed signal of
    /// period Δt lags by Δt/2: 4 m at 8 m/s from a 1 Hz vehicle bus, where plain integration,
    /// which interpolates the speed, has none.
    fn trapezoid_correction(&mut self, step: &WheelStep) {
        let Some(prev) = self.wheel else { return };
        let dt = step.t - prev.t;
        if !(dt > 0.0 && dt < 10.0) {
            return;
        }
        let geometry = self.geometry;
        let mean_rate = if self.gyro_n > 0 {
            self.gyro_sum.z / f64::from(self.gyro_n)
        } else {
            0.0
        };
        let f = self.filter.as_mut().expect("initialised");
        let u0 = measure::wheel_speed(&f.x, &geometry, &prev.reading).0;
        let ds = 0.5 * (step.u - u0) * dt;
        if ds == 0.0 || !ds.is_finite() {
            return;
        }
        let back = nalgebra::UnitQuaternion::from_axis_angle(
            &Vector3::z_axis(),
            -0.5 * (mean_rate - f.x.gyro_bias.z) * dt,
        );
        let heading = f.x.rotation() * (back * Vector3::x());
        f.x.p_in_world += heading * ds;
    }

    /// What every update of one wheel message uses.
    fn wheel_step(&self, t: f64, reading: WheelReading) -> WheelStep {
        let slip = &self.cfg.slip;
        let flagged = self.slip.is_flagged();
        let f = self.filter.as_ref().expect("initialised");
        let w_wheel = measure::wheel_yaw_rates(&f.x, &self.geometry, &reading)[0]
            .map(|v| v.0)
            .unwrap_or(0.0);
        let u = measure::wheel_speed(&f.x, &self.geometry, &reading).0;
        let (q_u, q_l) = self.speed_psd(u, w_wheel);
        WheelStep {
            t,
            reading,
            standstill: self.is_standstill(&reading),
            dt_w: self
                .wheel
                .map(|w| t - w.t)
                .filter(|d| *d > 0.0 && *d < 1.0)
                .unwrap_or(0.02),
            flagged,
            infl: if flagged { slip.inflation } else { 1.0 },
            gate: if slip.enabled {
                Gate {
                    inflate_above: slip.nis_gate,
                    reject_above: slip.reject_gate,
                }
            } else {
                Gate::OPEN
            },
            u,
            q_u,
            q_l,
        }
    }

    /// Wheels without a gyro: the planar propagation from the wheel speed, yaw rate and
    /// tyre sideslip up to the message.
    fn propagate_on_wheels(&mut self, step: &WheelStep) {
        let cfg = std::sync::Arc::clone(&self.cfg);
        let geometry = self.geometry;
        let f = self.filter.as_mut().expect("initialised");
        let (u, mut ju) = measure::wheel_speed(&f.x, &geometry, &step.reading);
        f.fold_scale_jac(&mut ju);
        let (w, mut jw) = measure::wheel_yaw_rates(&f.x, &geometry, &step.reading)[0]
            .unwrap_or((0.0, ErrVec::zeros()));
        f.fold_scale_jac(&mut jw);
        let var_w = cfg.wheel.diff_yaw_rate_var(u, step.dt_w);
        let (v_lat, j_lat) = measure::sideslip(&f.x, u, &ju, w, &jw);
        let input = PlanarInput {
            speed: u,
            speed_jac: ju,
            lateral_speed: v_lat,
            lateral_jac: j_lat,
            speed_psd: step.q_u,
            lateral_psd: step.q_l,
            yaw_rate: w,
            yaw_rate_jac: jw,
            yaw_rate_psd: if step.standstill {
                0.0
            } else {
                var_w * step.dt_w * step.infl
            },
        };
        let dt = step.t - self.t_prop;
        f.propagate_planar(&input, dt);
        self.t_prop = self.t_prop.max(step.t);
    }

    /// Inertial mode: the body velocity the wheels measure (speed `z_u`, no lateral or
    /// vertical motion).
    fn update_body_velocity(&mut self, step: &WheelStep, z_u: f64, found: &mut Findings) {
        let cfg = std::sync::Arc::clone(&self.cfg);
        let (wcfg, slip_cfg) = (&cfg.wheel, &cfg.slip);
        let f = self.filter.as_mut().expect("initialised");
        let var_u = wcfg.speed_var(step.u, step.dt_w);
        let var_l = step.q_l.max(wcfg.lateral_noise_density.powi(2)) / step.dt_w;
        let var = Vector3::new(var_u, var_l, wcfg.vertical_noise_mps.powi(2)) * step.infl;
        let c = measure::body_velocity(&f.x, &self.geometry, z_u, self.last_rate.z, &var);
        let o = f.correct(&c, step.gate);
        // χ²₃ at 99.99 % = 21.1
        found.nis |= o
            .nis()
            .map(|n| n > 21.1 || n > slip_cfg.reject_gate)
            .unwrap_or(false);
        found.outcome(&o);
        self.record_nis("wheel_velocity", 3, &o);
    }

    /// The gyro's mean rate since the last wheel message against the wheels' yaw rate
    /// (`z_w`, differential) and, with a steering angle, the steering's; their NIS windows
    /// feed the slip detector.
    fn update_yaw_rates(&mut self, step: &WheelStep, z_w: f64, found: &mut Findings) {
        let cfg = std::sync::Arc::clone(&self.cfg);
        let (wcfg, slip_cfg) = (&cfg.wheel, &cfg.slip);
        let geometry = self.geometry;
        let mean = self.gyro_sum / self.gyro_n as f64;
        let span = (step.t - self.gyro_since).max(self.imu_dt);
        let gyro_var = self.gyro_psd / span;
        {
            let f = self.filter.as_mut().expect("initialised");
            let (v, mut jv) = if self.mode == Propagation::Inertial {
                let rt = f.x.rotation().transpose();
                let mut j = ErrVec::zeros();
                let vb = f.x.v_in_base();
                let hv = reckon_core::so3::hat(&vb);
                for k in 0..3 {
                    j[idx::V + k] = rt[(0, k)];
                    j[idx::TH + k] = hv[(0, k)];
                }
                (vb.x, j)
            } else {
                measure::wheel_speed(&f.x, &geometry, &step.reading)
            };
            f.fold_scale_jac(&mut jv);
            // an odometry twist states its yaw rate's variance: no less is assumed (a bus's
            // yaw-rate sensor, quantised, is noisier than the encoder model)
            let stated = match step.reading {
                WheelReading::Twist { .. } => self.wheel_rate_sigma.powi(2),
                WheelReading::Encoders { .. } => 0.0,
            };
            let var_w = wcfg.diff_yaw_rate_var(step.u, step.dt_w).max(stated) + gyro_var;
            let mut c = measure::wheel_yaw_constraint(
                &f.x,
                &geometry,
                z_w,
                v,
                &jv,
                mean.z,
                var_w * step.infl,
            );
            let mut hj: ErrVec = c.h.row(0).transpose();
            if !wcfg.yaw_rate_informs_scale {
                hj[idx::KL] = 0.0;
                hj[idx::KR] = 0.0;
            }
            f.fold_scale_jac(&mut hj);
            c.h.set_row(0, &hj.transpose());
            let o = f.correct(&c, step.gate);
            if let Some(nis) = o.nis() {
                self.nis_window.push_back(nis);
                while self.nis_window.len() > slip_cfg.nis_window.max(1) {
                    self.nis_window.pop_front();
                }
                let sum: f64 = self.nis_window.iter().sum();
                found.yaw =
                    self.nis_window.len() >= slip_cfg.nis_window && sum > slip_cfg.nis_window_gate;
                found.nis |= nis > slip_cfg.reject_gate;
            }
            found.outcome(&o);
            self.record_nis("yaw_rate", 1, &o);
        }
        let steer = {
            let f = self.filter.as_ref().expect("initialised");
            measure::wheel_yaw_rates(&f.x, &geometry, &step.reading)[1]
        };
        let Some((w, mut jw)) = steer else {
            return;
        };
        let f = self.filter.as_mut().expect("initialised");
        f.fold_scale_jac(&mut jw);
        let var_w = (wcfg.steer_yaw_rate_noise * step.u.abs().max(0.1)).powi(2);
        let c = measure::yaw_rate_consistency(&f.x, mean.z, w, &jw, (gyro_var + var_w) * step.infl);
        let o = if cfg.sensors.steering || cfg.calibration.steering {
            let o = f.correct(&c, step.gate);
            found.outcome(&o);
            self.record_nis("steer_yaw_rate", 1, &o);
            o
        } else {
            // Detector only: NIS of the residual with the current covariance.
            let s_var = (c.h * f.p * c.h.transpose())[(0, 0)] + c.noise_var[0];
            Outcome::Applied {
                nis: c.r[0] * c.r[0] / s_var.max(1e-300),
                ln_det: s_var.max(1e-300).ln(),
            }
        };
        if let Some(nis) = o.nis() {
            self.steer_window
                .push_back(if step.flagged { 0.0 } else { nis });
            while self.steer_window.len() > slip_cfg.nis_window.max(1) {
                self.steer_window.pop_front();
            }
            let sum: f64 = self.steer_window.iter().sum();
            found.steer =
                self.steer_window.len() >= slip_cfg.nis_window && sum > slip_cfg.nis_window_gate;
        }
    }

    /// Raw encoders with front wheels: the front/rear rim-speed CUSUM.
    fn check_front_rear(&mut self, step: &WheelStep, found: &mut Findings) {
        let WheelReading::Encoders {
            front_left: Some(fl),
            front_right: Some(fr),
            ..
        } = step.reading
        else {
            return;
        };
        let (wcfg, slip_cfg) = (&self.cfg.wheel, &self.cfg.slip);
        let geometry = &self.geometry;
        let f = self.filter.as_ref().expect("initialised");
        let w = if self.cfg.sensors.gyro {
            f.corrected_rate(&self.last_rate).z
        } else {
            measure::wheel_yaw_rates(&f.x, geometry, &step.reading)[0]
                .map(|v| v.0)
                .unwrap_or(0.0)
        };
        // Base speed implied by the free-rolling front wheels (mean rim speed ≈ √(u² + (ωL)²)).
        let k = 0.5 * (f.x.wheel_scale_left + f.x.wheel_scale_right);
        let v_front = 0.5 * k * geometry.wheel_radius_m * (fl + fr);
        let lat = w * geometry.wheelbase_m;
        let u_front = (v_front * v_front - lat * lat).max(0.0).sqrt() * v_front.signum();
        found.u_front_abs = u_front.abs();
        // Near standstill the sums would gather evidence too slowly to place an alarm or an
        // end in time: below the floor they restart (as at standstill).
        let u = step.u;
        if u.abs().max(found.u_front_abs) < slip_cfg.front_rear_min_speed_mps {
            self.fr_cusum = FrontRearCusum::default();
        } else if self.wheel.is_some() {
            found.onset = self.fr_cusum.update(
                step.t,
                u.abs() * step.dt_w,
                found.u_front_abs * step.dt_w,
                wcfg.slip_noise_m,
                slip_cfg.front_rear_slip_ratio,
                slip_cfg.front_rear_cusum_h,
            );
            found.front_rear = found.onset.is_some();
        }
    }

    /// The slip detector's verdict on what the message's updates found, then the epoch's
    /// bookkeeping: the gyro sums restart, the message becomes the last wheel epoch and is
    /// counted.
    fn close_wheel_step(&mut self, topic: &str, step: &WheelStep, found: &Findings) {
        let slip_cfg = &self.cfg.slip;
        // Below `min_speed_mps` tick quantisation dominates the NIS-window detectors (a locked
        // drive axle reads zero: the free axle's speed counts too). The front/rear CUSUM has a
        // lower floor of its own: quantisation telescopes in its sums.
        let moving = step.u.abs().max(found.u_front_abs) >= slip_cfg.min_speed_mps;
        let (det_yaw, det_steer) = (found.yaw && moving, found.steer && moving);
        let (det_fr, det_nis) = (found.front_rear, found.nis);
        let detected = det_yaw || det_steer || det_fr || det_nis;
        if slip_cfg.enabled {
            self.slip
                .count_detectors(det_yaw, det_steer, det_fr, det_nis);
            self.slip.observe(
                step.t,
                detected,
                if det_fr { found.onset } else { None },
                self.fr_cusum.evidence_until_s(),
            );
            if step.flagged || detected {
                self.slip
                    .count(found.any_inflated || step.flagged, found.any_rejected);
            }
        }
        self.gyro_sum = Vector3::zeros();
        self.gyro_n = 0;
        self.gyro_since = step.t;
        if let Some(d) = self
            .wheel
            .map(|w| step.t - w.t)
            .filter(|d| *d > 0.0 && *d < 10.0)
        {
            self.wheel_period = if self.wheel_period > 0.0 {
                0.9 * self.wheel_period + 0.1 * d
            } else {
                d
            };
        }
        if step.standstill {
            // the vehicle stands at this reading: the heading held up to it was right
            self.held_turn = Default::default();
        }
        self.wheel = Some(WheelEpoch {
            t: step.t,
            reading: step.reading,
            standstill: step.standstill,
            quiet: self.wheels_quiet(&step.reading),
        });
        if found.any_rejected {
            self.count(topic).rejected += 1;
        } else {
            self.count(topic).used += 1;
        }
    }

    /// The wheels show no motion within their own noise: [`Self::is_standstill`], with the
    /// yaw rate of an odometry twist allowed 3σ of the message's own variance (a bus's yaw-rate
    /// sensor reads noise at rest, the wheels of a standing robot read 0). Only the standstill
    /// hold-off uses it: a reading within the noise does not restart it.
    fn wheels_quiet(&self, r: &WheelReading) -> bool {
        let w = &self.cfg.wheel;
        match *r {
            WheelReading::Twist { vx, wz } => {
                vx.abs() < w.standstill_speed_mps
                    && (!self.cfg.sensors.wheel_yaw_rate
                        || wz.abs() < w.standstill_rate.max(3.0 * self.wheel_rate_sigma))
            }
            WheelReading::Encoders { .. } => self.is_standstill(r),
        }
    }

    /// A twist reads standstill at a speed of 0 and, on a vehicle that can turn in place, a
    /// yaw rate of 0. An Ackermann car at speed 0 does not turn, whatever its yaw rate reads:
    /// a vehicle bus's yaw-rate sensor reads its noise and quantisation steps while the car
    /// stands, and taking those for motion would lose the rest and its bias.
    fn is_standstill(&self, r: &WheelReading) -> bool {
        let w = &self.cfg.wheel;
        match *r {
            WheelReading::Twist { vx, wz } => {
                vx.abs() < w.standstill_speed_mps
                    && (self.cfg.vehicle == crate::eskf::config::VehicleKind::Ackermann
                        || !self.cfg.sensors.wheel_yaw_rate
                        || wz.abs() < w.standstill_rate)
            }
            WheelReading::Encoders {
                rear_left,
                rear_right,
                front_left,
                front_right,
                ..
            } => {
                let lim = w.standstill_speed_mps / w.wheel_radius_m;
                [Some(rear_left), Some(rear_right), front_left, front_right]
                    .iter()
                    .flatten()
                    .all(|v| v.abs() < lim)
            }
        }
    }
}

/// Every number in the reading is finite (a missing steering angle is).
fn reading_is_finite(reading: &WheelReading) -> bool {
    match *reading {
        WheelReading::Twist { vx, wz } => vx.is_finite() && wz.is_finite(),
        WheelReading::Encoders {
            rear_left,
            rear_right,
            steer,
            ..
        } => {
            rear_left.is_finite()
                && rear_right.is_finite()
                && steer.map(|s| s.is_finite()).unwrap_or(true)
        }
    }
}

/// The quantities of one wheel message that its updates share.
struct WheelStep {
    t: f64,
    reading: WheelReading,
    standstill: bool,
    /// Time since the last wheel message (0.02 s when unknown or implausible), s.
    dt_w: f64,
    /// The slip detector had flagged slip before this message.
    flagged: bool,
    /// The noise inflation while slip is flagged (1 otherwise).
    infl: f64,
    gate: Gate,
    /// The wheel speed at the prior state, m/s.
    u: f64,
    /// Speed and lateral process noise densities ([`EskfNode::speed_psd`]).
    q_u: f64,
    q_l: f64,
}

/// What one wheel message's updates found, for the slip detector and the input counts.
#[derive(Default)]
struct Findings {
    /// The wheel-vs-gyro yaw-rate NIS window over its gate.
    yaw: bool,
    /// The steering-vs-gyro yaw-rate NIS window over its gate.
    steer: bool,
    /// The front/rear CUSUM alarmed (at `onset`).
    front_rear: bool,
    onset: Option<f64>,
    /// A single NIS over its gate.
    nis: bool,
    any_rejected: bool,
    any_inflated: bool,
    /// The speed the front wheels imply, m/s (0 without them).
    u_front_abs: f64,
}

impl Findings {
    /// Notes an update's outcome (rejected or inflated).
    fn outcome(&mut self, o: &Outcome) {
        self.any_rejected |= matches!(o, Outcome::Rejected { .. });
        self.any_inflated |= matches!(o, Outcome::Inflated { .. });
    }
}

/// What a wheel yaw rate that is not measured leaves unobserved: the track width, and without
/// GNSS (whose course observes it) the gyro z scale — frozen at their current values.
pub(super) fn freeze_unobserved(f: &mut crate::eskf::filter::Eskf, gnss: bool) {
    if gnss {
        f.mask.track_width = false;
    }
    f.freeze_yaw_rate_calibration(!gnss);
}

/// Forward-speed PSD (m²/s) of a twist odometry held over the interval `dt` to its next
/// message: the message's own speed variance `σ²` as white noise sampled every `dt` (`σ²·dt`),
/// plus the sample-and-hold error. The speed ramps by about `Δu` (the last change) over an
/// interval while the held value does not, so each interval's distance is off by `Δu·dt/2`,
/// a variance `Δu²dt²/4` per interval, i.e. a PSD of `Δu²·dt/4`; `vx` is the message's speed
/// with the direction found since the last stop, as `prev`'s. `None` where the message carries
/// no usable variance (0, ≥ 1e3 "not measured", non-finite) or `dt` is not in (0, 5] s.
fn odometry_speed_psd(prev: &WheelReading, dt: f64, m: &Odometry, vx: f64) -> Option<f64> {
    let var_u = m.twist.covariance[(0, 0)];
    let usable = var_u.is_finite() && var_u > 0.0 && var_u < features::NOT_MEASURED_VARIANCE;
    if !(usable && dt > 0.0 && dt <= 5.0) {
        return None;
    }
    let du = match *prev {
        WheelReading::Twist { vx: prev_vx, .. } => vx - prev_vx,
        WheelReading::Encoders { .. } => 0.0,
    };
    Some(var_u * dt + 0.25 * du * du * dt)
}
