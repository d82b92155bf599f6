//! Dead-reckoning drift: horizontal position error at given times after the start of dead
//! reckoning, final error, heading error.
//!
//! Drift at `t` is `‖(p_est − p_truth)_xy‖` of the associated pair sampled at `start + t` (no
//! alignment: dead reckoning is anchored at its start, so the error in the truth frame *is* the
//! drift). The pair's time is the truth stamp. Sampling ([`DriftSample`]):
//! - `AtOrAfter` (default): the first pair with stamp ≥ start + t (the convention of the Plaza
//!   `expected.json`, "first_pose_at_or_after");
//! - `Nearest`: the pair with the nearest stamp (a tie takes the earlier);
//! - `Interpolated`: both positions linearly interpolated between the two bracketing pairs.
//!
//! A time past the last pair gives `None`.

use crate::associate::{AssociationOptions, associate};
use crate::{Trajectory, trajectory::yaw_of};
use nalgebra::{Isometry3, Vector3};
use reckon_core::rotation::wrap_angle;

/// How a drift time picks its pose pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum DriftSample {
    /// First pair at or after the time.
    #[default]
    AtOrAfter,
    /// Nearest pair.
    Nearest,
    /// Linear interpolation between the bracketing pairs.
    Interpolated,
}

/// When dead reckoning starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DriftStart {
    /// Seconds after the first associated pair (truth stamp).
    Elapsed(f64),
    /// An absolute stamp on the trajectories' clock (s).
    Stamp(f64),
}

impl Default for DriftStart {
    fn default() -> Self {
        DriftStart::Elapsed(0.0)
    }
}

impl DriftStart {
    /// The absolute start stamp for associated trajectories whose first truth stamp is `t0`.
    pub fn stamp(self, t0: f64) -> f64 {
        match self {
            DriftStart::Elapsed(s) => t0 + s,
            DriftStart::Stamp(s) => s,
        }
    }
}

fn horizontal_error(est: &Trajectory, truth: &Trajectory, k: usize) -> f64 {
    horizontal(&(est.position(k) - truth.position(k)))
}

/// The horizontal length `hypot(d_x, d_y)` of a position error.
pub fn horizontal(d: &Vector3<f64>) -> f64 {
    d.x.hypot(d.y)
}

/// Drift on **associated** trajectories (pair k ↔ pair k) at `start_stamp + t` for each `t`.
pub fn drift_matched(
    est: &Trajectory,
    truth: &Trajectory,
    start_stamp: f64,
    times_s: &[f64],
    sample: DriftSample,
) -> Vec<Option<f64>> {
    let s = &truth.stamps;
    let n = s.len().min(est.len());
    times_s
        .iter()
        .map(|&t| {
            let target = start_stamp + t;
            if n == 0 || !target.is_finite() || target > s[n - 1] {
                return None;
            }
            let j = s[..n].partition_point(|&x| x < target); // first stamp >= target
            match sample {
                DriftSample::AtOrAfter => Some(horizontal_error(est, truth, j)),
                DriftSample::Nearest => {
                    let k = if j > 0 && (target - s[j - 1]) <= (s[j] - target) {
                        j - 1
                    } else {
                        j
                    };
                    Some(horizontal_error(est, truth, k))
                }
                DriftSample::Interpolated => {
                    if j == 0 || s[j] == target {
                        return Some(horizontal_error(est, truth, j));
                    }
                    let f = (target - s[j - 1]) / (s[j] - s[j - 1]);
                    let d0 = est.position(j - 1) - truth.position(j - 1);
                    let d1 = est.position(j) - truth.position(j);
                    let d = d0 + (d1 - d0) * f;
                    Some(d.x.hypot(d.y))
                }
            }
        })
        .collect()
}

/// Drift at `start_s + t` (absolute stamp `start_s`) for each `t`, with evo's default
/// association (max_diff 0.01 s) and the first pair at or after each time. Cheap: one
/// association pass and a binary search per time.
pub fn drift_at(
    est: &Trajectory,
    truth: &Trajectory,
    start_s: f64,
    times_s: &[f64],
) -> Vec<Option<f64>> {
    let a = associate(&est.stamps, &truth.stamps, &AssociationOptions::default());
    // Positions and stamps only (no covariance copies).
    let pick = |t: &Trajectory, idx: &[usize]| Trajectory {
        stamps: idx.iter().map(|&i| t.stamps[i]).collect(),
        poses: idx.iter().map(|&i| t.poses[i]).collect(),
        pose_covariance: None,
    };
    let (e, t) = (pick(est, &a.est), pick(truth, &a.truth));
    drift_matched(&e, &t, start_s, times_s, DriftSample::AtOrAfter)
}

/// Horizontal and 3-D error of the last associated pair; `None` when empty.
pub fn final_error(est: &Trajectory, truth: &Trajectory) -> Option<(f64, f64)> {
    let n = est.len().min(truth.len());
    if n == 0 {
        return None;
    }
    let d = est.position(n - 1) - truth.position(n - 1);
    Some((d.x.hypot(d.y), d.norm()))
}

/// Signed heading errors `wrap(ψ_est − ψ_truth)` (rad) of associated pairs.
pub fn heading_errors(est: &Trajectory, truth: &Trajectory) -> Vec<f64> {
    est.poses
        .iter()
        .zip(&truth.poses)
        .map(|(p, q)| heading_error(p, q))
        .collect()
}

/// The signed heading error `wrap(ψ_est − ψ_truth)` (rad) of one pair.
pub fn heading_error(est: &Isometry3<f64>, truth: &Isometry3<f64>) -> f64 {
    wrap_angle(yaw_of(&est.rotation) - yaw_of(&truth.rotation))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    fn line(stamps: &[f64], x_per_s: f64, y: f64, yaw: f64) -> Trajectory {
        let poses = stamps
            .iter()
            .map(|&t| {
                Isometry3::from_parts(
                    Translation3::new(x_per_s * t, y, 7.0),
                    UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
                )
            })
            .collect();
        Trajectory::new(stamps.to_vec(), poses).unwrap()
    }

    #[test]
    fn sampling_modes_on_a_linear_error_growth() {
        // Error along x grows 0.1 m/s: est x = 1.1 t, truth x = t; truth stamps every 0.4 s.
        let stamps: Vec<f64> = (0..11).map(|i| 0.4 * i as f64).collect();
        let est = line(&stamps, 1.1, 0.0, 0.0);
        let truth = line(&stamps, 1.0, 0.0, 0.0);
        // t = 1.0: at-or-after picks 1.2 s (0.12 m); interpolated between 0.8 s and 1.2 s
        // gives 0.1 m; t = 1.1: nearest is 1.2 s (0.12 m).
        let at = drift_matched(&est, &truth, 0.0, &[1.0, 9.0], DriftSample::AtOrAfter);
        assert_relative_eq!(at[0].unwrap(), 0.12, epsilon = 1e-12);
        assert_eq!(at[1], None);
        let interp = drift_matched(&est, &truth, 0.0, &[1.0], DriftSample::Interpolated);
        assert_relative_eq!(interp[0].unwrap(), 0.1, epsilon = 1e-12);
        let near = drift_matched(&est, &truth, 0.0, &[1.1], DriftSample::Nearest);
        assert_relative_eq!(near[0].unwrap(), 0.12, epsilon = 1e-12);
        // Start at 2.0 s: 1.0 s later is 3.0 s → at-or-after 3.2 s → 0.32 m.
        let late = drift_matched(&est, &truth, 2.0, &[1.0], DriftSample::AtOrAfter);
        assert_relative_eq!(late[0].unwrap(), 0.32, epsilon = 1e-12);
    }

    #[test]
    fn drift_is_horizontal_and_drift_at_associates() {
        // A 100 m vertical offset: horizontal drift ignores it, the 3-D final error does not.
        let ts: Vec<f64> = (0..5).map(|i| i as f64).collect();
        let truth = line(&ts, 1.0, 0.0, 0.0);
        let mut est = line(&ts, 1.0, 0.3, 0.0);
        for p in &mut est.poses {
            p.translation.vector.z += 100.0;
        }
        // Estimate stamps 5 ms later: still associated (max_diff 10 ms).
        for s in &mut est.stamps {
            *s += 0.005;
        }
        let d = drift_at(&est, &truth, 1.0, &[0.0, 2.0, 3.5]);
        assert_relative_eq!(d[0].unwrap(), 0.3, epsilon = 1e-12);
        assert_relative_eq!(d[1].unwrap(), 0.3, epsilon = 1e-12);
        assert_eq!(d[2], None);
        let (h, full) = final_error(&est, &truth).unwrap();
        assert_relative_eq!(h, 0.3, epsilon = 1e-12);
        assert_relative_eq!(full, (0.09f64 + 1e4).sqrt(), epsilon = 1e-9);
    }

    #[test]
    fn heading_error_wraps() {
        let ts = [0.0, 1.0];
        let est = line(&ts, 1.0, 0.0, 3.1);
        let truth = line(&ts, 1.0, 0.0, -3.1);
        let e = heading_errors(&est, &truth);
        assert_relative_eq!(e[0], 6.2 - 2.0 * std::f64::consts::PI, epsilon = 1e-12);
    }
}
