//! The periodic cycle: fusing queued measurements in stamp order, predicting to now,
//! publishing, and going back in time for `smooth_lagged_data`.

use super::{Node, Queued};
use crate::control::control_acceleration;
use crate::lagged::{FusedMeasurement, SavedState};
use crate::measurement::{Correction, Measurement};
use crate::state::*;
use reckon_core::time::{ns_to_s, s_to_ns};
use std::cmp::Reverse;

impl Node {
    /// One periodic update at node time `now`.
    pub(super) fn cycle(&mut self, now: i64, out: &mut dyn FnMut(Estimate)) {
        let mut predict_now = self.config.predict_to_current_time;
        let smoothing = self.config.smooth_lagged_data;
        if smoothing
            && self.initialized
            && let Some(Reverse(top)) = self.queue.peek()
            && top.stamp_ns < self.filter_time_ns
        {
            self.revert(top.stamp_ns);
        }
        if !self.queue.is_empty() {
            while let Some(Reverse(top)) = self.queue.peek() {
                if top.stamp_ns > now {
                    break;
                }
                let Some(Reverse(q)) = self.queue.pop() else {
                    break;
                };
                self.replay_command = q.command;
                let outcome = self.process_measurement(q.stamp_ns, &q.meas);
                self.replay_command = None;
                self.part_done(q.msg_id, Some(outcome));
                if smoothing && self.initialized {
                    self.remember(*q);
                } else {
                    self.spare.push(q);
                }
            }
        } else if self.initialized {
            let since = ns_to_s(now - self.filter_time_ns);
            if since >= self.config.sensor_timeout {
                predict_now = true;
            }
        }
        if self.initialized && predict_now && now > self.filter_time_ns {
            let dt = ns_to_s(now - self.filter_time_ns);
            self.predict(now, dt);
            self.filter_time_ns = now;
        }
        if smoothing {
            let keep_ns = s_to_ns(self.config.history_length);
            self.history
                .prune(self.filter_time_ns.saturating_sub(keep_ns));
        }
        // angular acceleration by finite difference over cycles (§6.6)
        if self.initialized {
            let w = self.state_omega();
            if let Some((t0, w0)) = self.prev_cycle {
                let dt = ns_to_s(now - t0);
                if dt > 0.0 {
                    self.angular_accel = (w - w0) / dt;
                }
            }
            self.prev_cycle = Some((now, w));
            let advanced = self
                .last_published_ns
                .is_none_or(|l| self.filter_time_ns > l);
            if advanced || self.config.permit_corrected_publication {
                let e = Estimate {
                    stamp_ns: self.filter_time_ns,
                    state: *self.filter.state(),
                    covariance: *self.filter.covariance(),
                };
                self.last_published_ns = Some(self.filter_time_ns);
                self.latest = Some(e.clone());
                out(e);
            }
        }
    }

    /// Saves the measurement just fused and the filter after it (`smooth_lagged_data`).
    fn remember(&mut self, q: Queued) {
        let command = q.command.unwrap_or((self.command, self.command_time_ns));
        self.history.record(FusedMeasurement {
            stamp_ns: q.stamp_ns,
            seq: q.seq,
            msg_id: q.msg_id,
            meas: q.meas,
            command,
        });
        self.history.save(SavedState {
            t_ns: self.filter_time_ns,
            x: *self.filter.state(),
            p: *self.filter.covariance(),
        });
    }

    /// Goes back to the state saved before `t_old` and queues the later measurements again.
    fn revert(&mut self, t_old: i64) {
        let Some(r) = self.history.revert(t_old - 1) else {
            return;
        };
        if r.too_short {
            self.warn_once(
                "history_length",
                format!(
                    "smooth_lagged_data: a measurement {:.3} s older than the filter time lies \
                     beyond the saved history (history_length {} s); replaying from the oldest \
                     saved state",
                    ns_to_s(self.filter_time_ns - t_old),
                    self.config.history_length
                ),
            );
        }
        self.filter.reset_to(r.state.x, r.state.p);
        self.filter_time_ns = r.state.t_ns;
        for m in r.replay {
            self.queue.push(Reverse(Box::new(Queued {
                stamp_ns: m.stamp_ns,
                seq: m.seq,
                msg_id: m.msg_id,
                meas: m.meas,
                command: Some(m.command),
            })));
        }
        self.reverts += 1;
    }

    /// How often `smooth_lagged_data` went back in time.
    pub fn reverts(&self) -> u64 {
        self.reverts
    }

    /// Measurements fused at a filter time later than their stamp (without prediction).
    pub fn late_measurements(&self) -> u64 {
        self.late
    }

    fn predict(&mut self, t_ref: i64, dt: f64) {
        let (command, command_time) = self
            .replay_command
            .unwrap_or((self.command, self.command_time_ns));
        let control = self.config.control.as_ref().map(|c| {
            let timed_out = command_time.is_none_or(|tc| ns_to_s(t_ref - tc) >= c.timeout);
            control_acceleration(c, self.filter.state(), &command, timed_out)
        });
        self.filter.predict(dt, control.as_ref());
        self.predictions += 1;
    }

    fn process_measurement(&mut self, stamp: i64, m: &Measurement) -> Correction {
        if !self.initialized {
            let mut x = self.config.initial_state;
            let mut p = self.config.initial_estimate_covariance;
            let mut idx = [0usize; STATE_SIZE];
            let n = m.update_indices(&mut idx);
            if n == 0 {
                return Correction::Empty;
            }
            for &i in &idx[..n] {
                x[i] = m.z[i];
                for &k in &idx[..n] {
                    p[(i, k)] = m.r[(i, k)];
                }
            }
            wrap_state_angles(&mut x);
            self.filter.reset_to(x, p);
            self.initialized = true;
            self.filter_time_ns = stamp;
            return Correction::Accepted;
        }
        let dt_ns = stamp - self.filter_time_ns;
        if dt_ns > 0 {
            self.predict(stamp, ns_to_s(dt_ns));
        }
        if dt_ns < 0 {
            self.late += 1;
        }
        let out = self.filter.correct(m);
        self.corrections += 1;
        if dt_ns >= 0 {
            self.filter_time_ns = stamp;
        }
        out
    }
}
