//! KITTI-style segment errors (Geiger et al., CVPR 2012, odometry devkit), with configurable
//! segment lengths (short ones for slow vehicles).
//!
//! For every `step`-th first pose f and every length ℓ: the last pose l is the first whose
//! accumulated **truth** path length exceeds `d_f + ℓ`. With `ΔQ = Q_f⁻¹Q_l` (truth) and
//! `ΔP = P_f⁻¹P_l` (estimate), the error `E = ΔP⁻¹·ΔQ` gives
//! `t_err = ‖t(E)‖/ℓ` and `r_err = angle(R(E))/ℓ`. Reported per length as the mean over its
//! segments: translation in % and rotation in deg/m. The devkit uses `acos((tr R − 1)/2)` for
//! the angle; here it is the numerically robust quaternion form (same value).

use crate::trajectory::rotation_angle;
use crate::{EvalError, Trajectory};
use serde::Serialize;

/// Segment-error options.
#[derive(Clone, Debug, PartialEq)]
pub struct SegmentOptions {
    /// Segment lengths (m of truth path).
    pub lengths_m: Vec<f64>,
    /// Every `step`-th pose starts segments (devkit: 10).
    pub step: usize,
}

impl Default for SegmentOptions {
    /// The KITTI lengths 100, 200, …, 800 m, every 10th pose.
    fn default() -> Self {
        SegmentOptions {
            lengths_m: (1..=8).map(|k| 100.0 * k as f64).collect(),
            step: 10,
        }
    }
}

/// Mean errors over the segments of one length.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SegmentError {
    pub length_m: f64,
    /// Number of segments evaluated (0 when the path is shorter than the length).
    pub n: usize,
    /// Mean translation error, % of the segment length (`null` when n = 0).
    pub t_err_pct: Option<f64>,
    /// Mean rotation error, degrees per metre (`null` when n = 0).
    pub r_err_deg_per_m: Option<f64>,
}

/// Segment errors on **associated** trajectories.
pub fn segment_errors(
    est: &Trajectory,
    truth: &Trajectory,
    opts: &SegmentOptions,
) -> Result<Vec<SegmentError>, EvalError> {
    if opts.step == 0 {
        return Err(EvalError::Option {
            name: "segment step",
            value: "0".into(),
            why: "must be at least 1".into(),
        });
    }
    if let Some(bad) = opts
        .lengths_m
        .iter()
        .find(|l| !(l.is_finite() && **l > 0.0))
    {
        return Err(EvalError::Option {
            name: "segment length",
            value: bad.to_string(),
            why: "must be a positive number of metres".into(),
        });
    }
    let n = est.len().min(truth.len());
    let dist = truth.accumulated_distances();
    Ok(opts
        .lengths_m
        .iter()
        .map(|&len| {
            let (mut t_sum, mut r_sum, mut count) = (0.0, 0.0, 0usize);
            for first in (0..n).step_by(opts.step) {
                let target = dist[first] + len;
                let last = first + dist[first..n].partition_point(|&d| d <= target);
                if last >= n {
                    continue;
                }
                let dq = truth.poses[first].inverse() * truth.poses[last];
                let dp = est.poses[first].inverse() * est.poses[last];
                let e = dp.inverse() * dq;
                t_sum += e.translation.vector.norm() / len;
                r_sum += rotation_angle(&e.rotation) / len;
                count += 1;
            }
            let c = count as f64;
            SegmentError {
                length_m: len,
                n: count,
                t_err_pct: (count > 0).then(|| 100.0 * t_sum / c),
                r_err_deg_per_m: (count > 0).then(|| (r_sum / c).to_degrees()),
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    fn straight(scale: f64, yaw_rate: f64, n: usize) -> Trajectory {
        // Poses 1 m apart along the (possibly turning) path; scale stretches the steps.
        let mut poses = Vec::with_capacity(n);
        let mut pose = Isometry3::identity();
        for _ in 0..n {
            poses.push(pose);
            let step = Isometry3::from_parts(
                Translation3::new(scale, 0.0, 0.0),
                UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_rate),
            );
            pose *= step;
        }
        Trajectory::new((0..n).map(|i| i as f64).collect(), poses).unwrap()
    }

    #[test]
    fn scale_error_gives_its_percentage() {
        let truth = straight(1.0, 0.0, 200);
        let est = straight(1.02, 0.0, 200);
        let opts = SegmentOptions {
            lengths_m: vec![10.0, 50.0, 500.0],
            step: 10,
        };
        let r = segment_errors(&est, &truth, &opts).unwrap();
        // ℓ = 10: the last pose is the first with distance > d_f + 10, i.e. 11 m on: the error
        // is 2 % of 11 m, per 10 m → 2.2 %.
        assert_relative_eq!(r[0].t_err_pct.unwrap(), 2.2, epsilon = 1e-9);
        assert_relative_eq!(r[0].r_err_deg_per_m.unwrap(), 0.0, epsilon = 1e-12);
        // first = 0, 10, …, 140 have a pose 11 m on within 200 poses: 199 − 11 ≥ first.
        assert_eq!(r[0].n, 19);
        assert_relative_eq!(r[1].t_err_pct.unwrap(), 2.0 * 51.0 / 50.0, epsilon = 1e-9);
        assert_eq!(r[2].n, 0);
        assert_eq!(r[2].t_err_pct, None);
    }

    #[test]
    fn heading_rate_error_gives_deg_per_metre() {
        // The estimate turns 0.001 rad per metre more: over a segment of k steps the relative
        // rotation error is 0.001·k rad.
        let truth = straight(1.0, 0.0, 100);
        let est = straight(1.0, 0.001, 100);
        let opts = SegmentOptions {
            lengths_m: vec![20.0],
            step: 10,
        };
        let r = segment_errors(&est, &truth, &opts).unwrap();
        assert_relative_eq!(
            r[0].r_err_deg_per_m.unwrap(),
            (0.001f64 * 21.0 / 20.0).to_degrees(),
            epsilon = 1e-9
        );
    }

    #[test]
    fn rigid_offset_does_not_count() {
        let truth = straight(1.0, 0.01, 120);
        let shift = Isometry3::from_parts(
            Translation3::new(5.0, -3.0, 1.0),
            UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
        );
        let mut est = truth.clone();
        for p in &mut est.poses {
            *p = shift * *p;
        }
        let r = segment_errors(
            &est,
            &truth,
            &SegmentOptions {
                lengths_m: vec![30.0],
                step: 5,
            },
        )
        .unwrap();
        assert!(r[0].t_err_pct.unwrap() < 1e-10);
        assert!(r[0].n > 0);
    }
}
