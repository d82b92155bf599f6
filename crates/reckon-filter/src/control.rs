//! The control term (rl `prepareControl`, docs/robot_localization.md §2.5): turns the latest velocity command
//! into per-axis accelerations with acceleration/deceleration limits and gains.
//!
//! For each controlled axis i with state velocity sᵢ and command uᵢ (0 once timed out):
//! `e = uᵢ − sᵢ`; "same sign" when `|e| ≤ |uᵢ| + 0.01`; the set-point is uᵢ if same sign,
//! else 0; decelerating when `|set-point| < |sᵢ|` (then the deceleration limit and gain);
//! `αᵢ = clamp(gain·e, −limit, +limit)`.

use crate::state::*;

/// Control parameters (resolved from `control_config`, limits and gains).
#[derive(Debug, Clone, PartialEq)]
pub struct ControlParams {
    /// Which of (vx, vy, vz, vroll, vpitch, vyaw) are controlled.
    pub axes: [bool; 6],
    pub acceleration_limits: [f64; 6],
    pub deceleration_limits: [f64; 6],
    pub acceleration_gains: [f64; 6],
    pub deceleration_gains: [f64; 6],
    /// Seconds after which a command counts as 0.
    pub timeout: f64,
}

/// Per-axis control accelerations to apply in one prediction.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlAcceleration {
    pub axes: [bool; 6],
    pub accel: [f64; 6],
}

/// α for every controlled axis. `command` is (vx, vy, vz, vroll, vpitch, vyaw);
/// `timed_out` replaces it by zeros.
pub fn control_acceleration(
    params: &ControlParams,
    x: &StateVector,
    command: &[f64; 6],
    timed_out: bool,
) -> ControlAcceleration {
    let mut out = ControlAcceleration {
        axes: params.axes,
        accel: [0.0; 6],
    };
    for i in 0..6 {
        if !params.axes[i] {
            continue;
        }
        let u = if timed_out { 0.0 } else { command[i] };
        let s = x[VX + i];
        let e = u - s;
        let same_sign = e.abs() <= u.abs() + 0.01;
        let set_point = if same_sign { u } else { 0.0 };
        let decelerating = set_point.abs() < s.abs();
        let (limit, gain) = if decelerating {
            (params.deceleration_limits[i], params.deceleration_gains[i])
        } else {
            (params.acceleration_limits[i], params.acceleration_gains[i])
        };
        out.accel[i] = (gain * e).clamp(-limit.abs(), limit.abs());
    }
    out
}

/// Applies control to the state before the transition (EKF only): angular rates get
/// `ω += α·Δ`, controlled linear axes have their acceleration state overwritten by α.
pub fn apply_control(x: &mut StateVector, c: &ControlAcceleration, dt: f64) {
    for i in 0..3 {
        if c.axes[i] {
            x[AX + i] = c.accel[i];
        }
        if c.axes[3 + i] {
            x[VROLL + i] += c.accel[3 + i] * dt;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> ControlParams {
        ControlParams {
            axes: [true, false, false, false, false, true],
            acceleration_limits: [1.3, 0.0, 0.0, 0.0, 0.0, 3.4],
            deceleration_limits: [1.3, 0.0, 0.0, 0.0, 0.0, 4.5],
            acceleration_gains: [0.8, 0.0, 0.0, 0.0, 0.0, 0.9],
            deceleration_gains: [1.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            timeout: 0.2,
        }
    }

    #[test]
    fn accelerates_with_gain_and_limit() {
        let mut x = StateVector::zeros();
        x[VX] = 1.0;
        // e = 0.5 → 0.8·0.5 = 0.4 (below the 1.3 limit)
        let c = control_acceleration(&params(), &x, &[1.5, 0.0, 0.0, 0.0, 0.0, 0.0], false);
        assert!((c.accel[0] - 0.4).abs() < 1e-12);
        // e = 4 → 3.2 clamped to 1.3
        let c = control_acceleration(&params(), &x, &[5.0, 0.0, 0.0, 0.0, 0.0, 0.0], false);
        assert!((c.accel[0] - 1.3).abs() < 1e-12);
    }

    #[test]
    fn timed_out_command_decelerates_to_zero() {
        let mut x = StateVector::zeros();
        x[VX] = 0.5;
        x[VYAW] = -2.0;
        let c = control_acceleration(&params(), &x, &[1.0, 0.0, 0.0, 0.0, 0.0, 1.0], true);
        // deceleration gain 1.0: α = −0.5; yaw: e = 2 → gain 1 → 2.0 (below 4.5)
        assert!((c.accel[0] + 0.5).abs() < 1e-12);
        assert!((c.accel[5] - 2.0).abs() < 1e-12);
        let mut y = x;
        apply_control(&mut y, &c, 0.1);
        assert_eq!(y[AX], -0.5);
        assert!((y[VYAW] - (-2.0 + 0.2)).abs() < 1e-12);
    }
}
