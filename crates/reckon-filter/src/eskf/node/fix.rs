//! GNSS inputs (odometry or NavSatFix): datum, heading alignment, position updates.

use nalgebra::{Matrix2, Vector2, Vector3};
use reckon_core::msg::{NavSatFix, Odometry};

use super::{EskfNode, WheelEpoch};
use crate::eskf::config::GnssFrame;
use crate::eskf::direction::FixVerdict;
use crate::eskf::filter::{Gate, Propagation};
use crate::eskf::gnss;
use crate::eskf::measure::WheelReading;
use crate::eskf::state::idx;

impl EskfNode {
    pub(super) fn on_gnss_odometry(&mut self, topic: &str, t: f64, m: &Odometry) {
        let z = m.pose.pose.position;
        if !z.iter().all(|v| v.is_finite()) {
            self.count(topic).skipped += 1;
            return;
        }
        let sig = self.cfg.sensors.gnss_sigma_m;
        let cov = m.pose.covariance;
        let v = |i: usize| {
            let c = cov[(i, i)];
            if c > 0.0 && c.is_finite() {
                c
            } else {
                sig * sig
            }
        };
        let enu = self.cfg.gnss.frame == GnssFrame::Enu;
        let var = Vector3::new(v(0), v(1), v(2));
        self.on_fix(topic, t, z, var, &m.header.frame_id.clone(), enu);
    }

    pub(super) fn on_gnss_navsat(&mut self, topic: &str, t: f64, m: &NavSatFix) {
        let Some(fix) = self.fixes.push(m) else {
            self.count(topic).skipped += 1;
            return;
        };
        let var = fix.covariance.diagonal();
        let enu = self.cfg.gnss.frame != GnssFrame::Odom;
        self.on_fix(topic, t, fix.position, var, &m.header.frame_id.clone(), enu);
    }

    /// A fix `z` (odom) of the antenna at `lever` while the direction after a stop is tested
    /// ([`crate::eskf::direction`]): whether to fuse it. Where the mirrored direction became
    /// the likelier, the motion since the stop is mirrored.
    fn direction_test(
        &mut self,
        z: &Vector3<f64>,
        var: &Vector3<f64>,
        lever: &Vector3<f64>,
    ) -> bool {
        let f = self.filter.as_mut().expect("initialised");
        let antenna = f.x.rotation() * lever;
        let z_base = Vector2::new(z.x - antenna.x, z.y - antenna.y);
        let s = Matrix2::from_diagonal(&Vector2::new(var.x, var.y))
            + f.p.fixed_view::<2, 2>(idx::P, idx::P);
        match self.direction.on_fix(z_base, &s, f.x.p_in_world.xy()) {
            FixVerdict::Withhold => false,
            FixVerdict::Fuse => true,
            FixVerdict::Mirror { p0 } => {
                let mirrored = 2.0 * p0 - f.x.p_in_world.xy();
                f.x.p_in_world.x = mirrored.x;
                f.x.p_in_world.y = mirrored.y;
                f.x.v_in_world.x = -f.x.v_in_world.x;
                f.x.v_in_world.y = -f.x.v_in_world.y;
                if let Some(WheelEpoch {
                    reading: WheelReading::Twist { vx, .. },
                    ..
                }) = self.wheel.as_mut()
                {
                    *vx = -*vx;
                }
                false
            }
        }
    }

    /// One fix `z` (odom, or ENU to be aligned) of the antenna on `frame`.
    fn on_fix(
        &mut self,
        topic: &str,
        t: f64,
        z: Vector3<f64>,
        var: Vector3<f64>,
        frame: &str,
        in_enu: bool,
    ) {
        if let (Some(until), Some(t0)) = (self.cfg.sensors.gnss_until_s, self.t0)
            && t - t0 > until
        {
            self.count(topic).skipped += 1;
            return;
        }
        if self.filter.is_none() || !var.iter().all(|v| v.is_finite() && *v >= 0.0) {
            self.count(topic).skipped += 1;
            return;
        }
        let lever = self
            .mounts
            .lookup(frame)
            .map(|t| t.translation.vector)
            .unwrap_or_else(|| Vector3::from(self.cfg.gnss.lever_arm_m));
        let t_rel = t - self.t0.unwrap_or(t);
        let f = self.filter.as_mut().expect("initialised");
        // Shift the fix to the filter time with the current velocity.
        let lag = (t - self.t_prop).clamp(-0.5, 0.5);
        let shift = f.x.v_in_world * lag;
        let (z, var, planar_only) = if in_enu {
            let Some(a) = self.aligner.alignment() else {
                let antenna = f.x.p_in_world + f.x.rotation() * lever;
                if let Some(a) = self.aligner.add(
                    t_rel,
                    Vector2::new(antenna.x, antenna.y),
                    Vector2::new(z.x, z.y),
                    0.5 * (var.x + var.y),
                ) {
                    self.alignment = Some(a);
                    // the state in the mapped frame carries the alignment's own error
                    let add = gnss::alignment_covariance(&f.x, &a);
                    f.add_covariance(&add);
                }
                self.count(topic).skipped += 1;
                *self.gnss_waiting.get_or_insert(0) += 1;
                return;
            };
            let cov = a.rotate_cov(&nalgebra::Matrix3::from_diagonal(&var));
            (a.odom_from_enu(&z), cov.diagonal(), true)
        } else {
            (z, var, false)
        };
        let z = z - shift;
        if self.direction.testing() && !self.direction_test(&z, &var, &lever) {
            self.count(topic).skipped += 1;
            return;
        }
        let f = self.filter.as_mut().expect("initialised");
        // χ² on the fix's own covariance plus the state's, widened by the scale this
        // receiver's fixes show; after a run of rejections the next fix is taken ungated (a
        // true jump, or a filter that drifted off)
        let after = self.cfg.sensors.gnss_reacquire_after;
        let reacquire = after > 0 && self.gnss_reject_run >= after;
        let gate = Gate {
            inflate_above: f64::INFINITY,
            reject_above: if reacquire {
                f64::INFINITY
            } else {
                self.cfg.sensors.gnss_reject_nis * self.gnss_gate_scale.scale()
            },
        };
        let o = if self.mode == Propagation::Planar || planar_only {
            let c = gnss::antenna_fix_2d(
                &f.x,
                &lever,
                &Vector2::new(z.x, z.y),
                &Vector2::new(var.x, var.y),
            );
            let o = f.correct(&c, gate);
            self.record_nis("gnss", 2, &o);
            self.gnss_gate_scale.push(o.nis().unwrap_or(f64::NAN), 2);
            o
        } else {
            let c = gnss::antenna_fix(&f.x, &lever, &z, &var);
            let o = f.correct(&c, gate);
            self.record_nis("gnss", 3, &o);
            self.gnss_gate_scale.push(o.nis().unwrap_or(f64::NAN), 3);
            o
        };
        if o.used() {
            self.count(topic).used += 1;
            self.gnss_reject_run = 0;
            self.gnss_reacquired += u64::from(reacquire);
        } else {
            self.count(topic).rejected += 1;
            self.gnss_reject_run += 1;
            self.gnss_rejected += 1;
        }
    }
}
