//! APE and RPE exactly as evo 1.38 defines them (`evo/core/metrics.py`, `filters.py`).
//!
//! Both take **associated** trajectories (same length, pair k ↔ pair k).
//!
//! **APE** (absolute pose error), after the optional alignment of the estimate:
//! `E_k = P_est,k⁻¹ · P_ref,k`; `trans`: `‖p_est,k − p_ref,k‖`; `angle`: `|log R(E_k)|`;
//! `full`: `‖E_k − I₄‖_F`.
//!
//! **RPE** (relative pose error, Sturm et al. 2012 eq. 1) over index pairs (i, j) chosen on the
//! estimate: `E_ij = (Q_i⁻¹Q_j)⁻¹ · (P_i⁻¹P_j)`, Q = reference, P = estimate; scored with the
//! same relations. Pairs:
//! - frames (`f`): consecutive `(0, δ), (δ, 2δ), …`; all pairs `(i, i+δ)`.
//! - metres (`m`) / degrees (`d`) / radians (`r`): walk the estimate accumulating the step
//!   length (or step rotation angle); starting from index 0, emit index k when the sum reaches
//!   δ and reset; pairs are consecutive emitted indices. All pairs: for each i, the j > i whose accumulated distance
//!   from i is nearest δ, kept when within `rel_tol·δ` (angles: every j with
//!   `|angle(R_i⁻¹R_j) − δ| ≤ rel_tol·δ`, found by `angle_pairs` in time proportional
//!   to the pairs found rather than to n²).
//!
//! Angles are computed as `2·atan2(‖v‖, |w|)` of the error quaternion, which agrees with evo's
//! (scipy rotation-vector) value to machine precision also for tiny angles.

use crate::trajectory::rotation_angle;
use crate::{EvalError, Trajectory};
use nalgebra::{Isometry3, Matrix4};

/// How a pose error is scored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PoseRelation {
    /// Translation norm (m). evo `trans_part`, the default.
    #[default]
    Trans,
    /// Rotation angle (degrees).
    AngleDeg,
    /// Rotation angle (radians).
    AngleRad,
    /// `‖E − I₄‖_F` (unitless).
    Full,
}

impl PoseRelation {
    /// CLI / JSON name.
    pub fn name(self) -> &'static str {
        match self {
            PoseRelation::Trans => "trans",
            PoseRelation::AngleDeg => "angle_deg",
            PoseRelation::AngleRad => "angle_rad",
            PoseRelation::Full => "full",
        }
    }
    /// Unit of the scored value.
    pub fn unit(self) -> &'static str {
        match self {
            PoseRelation::Trans => "m",
            PoseRelation::AngleDeg => "deg",
            PoseRelation::AngleRad => "rad",
            PoseRelation::Full => "1",
        }
    }
}

/// RPE delta unit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum DeltaUnit {
    /// Poses (of the associated trajectory).
    #[default]
    Frames,
    /// Metres of estimate path.
    Meters,
    /// Degrees of estimate rotation.
    Degrees,
    /// Radians of estimate rotation.
    Radians,
}

impl DeltaUnit {
    /// The CLI letter: `f`, `m`, `d`, `r`.
    pub fn letter(self) -> &'static str {
        match self {
            DeltaUnit::Frames => "f",
            DeltaUnit::Meters => "m",
            DeltaUnit::Degrees => "d",
            DeltaUnit::Radians => "r",
        }
    }
}

/// RPE pair selection (evo defaults: δ = 1 frame, consecutive, rel_tol 0.1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RpeOptions {
    pub delta: f64,
    pub unit: DeltaUnit,
    pub all_pairs: bool,
    /// Relative tolerance for all-pairs search in metres/angles (evo `rel_delta_tol`).
    pub rel_tol: f64,
}

impl Default for RpeOptions {
    fn default() -> Self {
        RpeOptions {
            delta: 1.0,
            unit: DeltaUnit::Frames,
            all_pairs: false,
            rel_tol: 0.1,
        }
    }
}

/// Scores one error pose `e` with `relation`.
fn score(e: &Isometry3<f64>, relation: PoseRelation) -> f64 {
    match relation {
        PoseRelation::Trans => e.translation.vector.norm(),
        PoseRelation::AngleRad => rotation_angle(&e.rotation),
        PoseRelation::AngleDeg => rotation_angle(&e.rotation).to_degrees(),
        PoseRelation::Full => (e.to_homogeneous() - Matrix4::identity()).norm(),
    }
}

fn check_matched(est: &Trajectory, truth: &Trajectory) -> Result<(), EvalError> {
    if est.len() != truth.len() {
        return Err(EvalError::Degenerate(format!(
            "APE/RPE need associated trajectories of equal length, got {} and {}",
            est.len(),
            truth.len()
        )));
    }
    Ok(())
}

/// APE values, one per associated pair (the estimate already aligned if wanted).
pub fn ape_errors(
    est: &Trajectory,
    truth: &Trajectory,
    relation: PoseRelation,
) -> Result<Vec<f64>, EvalError> {
    check_matched(est, truth)?;
    Ok(est
        .poses
        .iter()
        .zip(&truth.poses)
        .map(|(p, q)| ape_error(p, q, relation))
        .collect())
}

/// The APE of one associated pair: `E = P_est⁻¹ · P_ref` scored with `relation`.
pub fn ape_error(est: &Isometry3<f64>, truth: &Isometry3<f64>, relation: PoseRelation) -> f64 {
    match relation {
        PoseRelation::Trans => (est.translation.vector - truth.translation.vector).norm(),
        _ => score(&(est.inverse() * truth), relation),
    }
}

/// The RPE of the index pair (i, j): `E_ij = (Q_i⁻¹Q_j)⁻¹ · (P_i⁻¹P_j)` scored with `relation`.
pub fn rpe_error(
    (est_i, est_j): (&Isometry3<f64>, &Isometry3<f64>),
    (truth_i, truth_j): (&Isometry3<f64>, &Isometry3<f64>),
    relation: PoseRelation,
) -> f64 {
    let q_rel = truth_i.inverse() * truth_j;
    let p_rel = est_i.inverse() * est_j;
    score(&(q_rel.inverse() * p_rel), relation)
}

/// The increment a metric RPE delta accumulates from pose `a` to pose `b`: the distance
/// (metres) or the rotation angle (degrees, radians). `None` for frames.
pub fn delta_step(unit: DeltaUnit, a: &Isometry3<f64>, b: &Isometry3<f64>) -> Option<f64> {
    match unit {
        DeltaUnit::Frames => None,
        DeltaUnit::Meters => Some((b.translation.vector - a.translation.vector).norm()),
        DeltaUnit::Degrees | DeltaUnit::Radians => {
            let ang = rotation_angle(&(a.rotation.inverse() * b.rotation));
            Some(if unit == DeltaUnit::Degrees {
                ang.to_degrees()
            } else {
                ang
            })
        }
    }
}

/// Checks an RPE delta: positive and finite, a whole number of frames.
pub fn check_rpe_delta(opts: &RpeOptions) -> Result<(), EvalError> {
    if !(opts.delta.is_finite() && opts.delta > 0.0) {
        return Err(EvalError::Option {
            name: "rpe delta",
            value: opts.delta.to_string(),
            why: "must be a positive number".into(),
        });
    }
    if opts.unit == DeltaUnit::Frames && opts.delta.fract() != 0.0 {
        return Err(EvalError::Option {
            name: "rpe delta",
            value: opts.delta.to_string(),
            why: "must be a whole number of frames".into(),
        });
    }
    Ok(())
}

/// The index pairs evo's RPE uses on `poses` (the estimate unless pairs from reference).
pub fn rpe_pairs(
    poses: &[Isometry3<f64>],
    opts: &RpeOptions,
) -> Result<Vec<(usize, usize)>, EvalError> {
    check_rpe_delta(opts)?;
    let n = poses.len();
    let pairs = match opts.unit {
        DeltaUnit::Frames => {
            let d = opts.delta as usize;
            if opts.all_pairs {
                (0..n.saturating_sub(d)).map(|i| (i, i + d)).collect()
            } else {
                let ids: Vec<usize> = (0..n).step_by(d).collect();
                ids.windows(2).map(|w| (w[0], w[1])).collect()
            }
        }
        DeltaUnit::Meters => {
            let step = |a: usize, b: usize| {
                delta_step(opts.unit, &poses[a], &poses[b]).unwrap_or_default()
            };
            pairs_by_accumulation(n, opts, step)
        }
        DeltaUnit::Degrees | DeltaUnit::Radians => {
            let step = |a: usize, b: usize| {
                delta_step(opts.unit, &poses[a], &poses[b]).unwrap_or_default()
            };
            if opts.all_pairs {
                let (lo, hi) = (
                    opts.delta * (1.0 - opts.rel_tol),
                    opts.delta * (1.0 + opts.rel_tol),
                );
                let rad = |a: f64| {
                    if opts.unit == DeltaUnit::Degrees {
                        a.to_radians()
                    } else {
                        a
                    }
                };
                crate::angle_pairs::pairs_within_angle(poses, (lo, hi), (rad(lo), rad(hi)), step)
            } else {
                pairs_by_accumulation(n, opts, step)
            }
        }
    };
    if pairs.is_empty() {
        return Err(EvalError::Degenerate(format!(
            "RPE delta = {} ({}) gives no pose pairs: try a smaller delta",
            opts.delta,
            opts.unit.letter()
        )));
    }
    Ok(pairs)
}

/// Consecutive (accumulate-and-reset) or all-pairs (nearest accumulated distance) selection
/// for metric deltas. `step(a, b)` is the increment between poses a and b.
fn pairs_by_accumulation(
    n: usize,
    opts: &RpeOptions,
    step: impl Fn(usize, usize) -> f64,
) -> Vec<(usize, usize)> {
    if n == 0 {
        return Vec::new();
    }
    if opts.all_pairs {
        // Accumulated distance along the path; for each i the j > i nearest δ further on.
        let mut acc = vec![0.0; n];
        for k in 1..n {
            acc[k] = acc[k - 1] + step(k - 1, k);
        }
        let tol = opts.delta * opts.rel_tol;
        let mut out = Vec::new();
        for i in 0..n.saturating_sub(1) {
            let target = acc[i] + opts.delta;
            // First j > i with acc[j] >= target (acc is non-decreasing), then its predecessor.
            let j_hi = i + 1 + acc[i + 1..].partition_point(|&a| a < target);
            // The lower candidate is the first pose of its plateau (numpy argmin keeps the
            // first of equal values).
            let j_lo = if j_hi > i + 1 {
                let v = acc[j_hi - 1];
                i + 1 + acc[i + 1..].partition_point(|&a| a < v)
            } else {
                j_hi
            };
            let mut best: Option<(usize, f64)> = None;
            for j in [j_lo, j_hi] {
                if j <= i || j >= n {
                    continue;
                }
                let dev = ((acc[j] - acc[i]) - opts.delta).abs();
                if best.is_none_or(|(_, b)| dev < b) {
                    best = Some((j, dev));
                }
            }
            if let Some((j, dev)) = best
                && dev <= tol
            {
                out.push((i, j));
            }
        }
        out
    } else {
        let mut ids = vec![0];
        let mut current = 0.0;
        for k in 0..n {
            if k > 0 {
                current += step(k - 1, k);
            }
            if current >= opts.delta {
                ids.push(k);
                current = 0.0;
            }
        }
        ids.windows(2).map(|w| (w[0], w[1])).collect()
    }
}

/// RPE values over the pairs of [`rpe_pairs`] on the estimate.
pub fn rpe_errors(
    est: &Trajectory,
    truth: &Trajectory,
    relation: PoseRelation,
    opts: &RpeOptions,
) -> Result<Vec<f64>, EvalError> {
    check_matched(est, truth)?;
    let pairs = rpe_pairs(&est.poses, opts)?;
    Ok(pairs
        .iter()
        .map(|&(i, j)| {
            rpe_error(
                (&est.poses[i], &est.poses[j]),
                (&truth.poses[i], &truth.poses[j]),
                relation,
            )
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Translation3, UnitQuaternion};

    fn pose(x: f64, y: f64, yaw: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, y, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        )
    }

    fn traj(poses: Vec<Isometry3<f64>>) -> Trajectory {
        Trajectory::new((0..poses.len()).map(|i| i as f64).collect(), poses).unwrap()
    }

    #[test]
    fn ape_of_a_shift_and_a_turn() {
        let truth = traj(vec![pose(0.0, 0.0, 0.0), pose(1.0, 0.0, 0.0)]);
        let est = traj(vec![pose(0.0, 0.3, 0.0), pose(1.0, 0.0, 0.25)]);
        assert_eq!(
            ape_errors(&est, &truth, PoseRelation::Trans).unwrap(),
            vec![0.3, 0.0]
        );
        let a = ape_errors(&est, &truth, PoseRelation::AngleRad).unwrap();
        assert_relative_eq!(a[0], 0.0);
        assert_relative_eq!(a[1], 0.25, epsilon = 1e-15);
        let d = ape_errors(&est, &truth, PoseRelation::AngleDeg).unwrap();
        assert_relative_eq!(d[1], 0.25f64.to_degrees(), epsilon = 1e-13);
        // Full: E = [R(-ψ) 0; 0 1] → ‖R − I‖_F = √(2(1−cosψ)² + 2 sin²ψ) = √(4(1−cos ψ)).
        let f = ape_errors(&est, &truth, PoseRelation::Full).unwrap();
        assert_relative_eq!(f[0], 0.3, epsilon = 1e-15);
        assert_relative_eq!(f[1], (4.0 * (1.0 - 0.25f64.cos())).sqrt(), epsilon = 1e-14);
    }

    #[test]
    fn frame_pairs_consecutive_and_all() {
        let p: Vec<_> = (0..7).map(|i| pose(i as f64, 0.0, 0.0)).collect();
        let o = RpeOptions {
            delta: 3.0,
            ..Default::default()
        };
        assert_eq!(rpe_pairs(&p, &o).unwrap(), vec![(0, 3), (3, 6)]);
        let o = RpeOptions {
            delta: 3.0,
            all_pairs: true,
            ..Default::default()
        };
        assert_eq!(
            rpe_pairs(&p, &o).unwrap(),
            vec![(0, 3), (1, 4), (2, 5), (3, 6)]
        );
        let o = RpeOptions {
            delta: 10.0,
            ..Default::default()
        };
        assert!(rpe_pairs(&p, &o).is_err());
    }

    #[test]
    fn metre_pairs_accumulate_and_reset() {
        // Steps of 0.4 m from index 0: accumulated 0.4, 0.8, 1.2 → emit 3; reset; → emit 6.
        let p: Vec<_> = (0..8).map(|i| pose(0.4 * i as f64, 0.0, 0.0)).collect();
        let o = RpeOptions {
            delta: 1.0,
            unit: DeltaUnit::Meters,
            ..Default::default()
        };
        assert_eq!(rpe_pairs(&p, &o).unwrap(), vec![(0, 3), (3, 6)]);
        // All pairs: from i, the pose nearest 1 m further is i+2 (0.8, dev 0.2) or i+3 (1.2,
        // dev 0.2); ties keep the first. With tol 0.25 (rel 0.25) they are kept.
        let o = RpeOptions {
            delta: 1.0,
            unit: DeltaUnit::Meters,
            all_pairs: true,
            rel_tol: 0.25,
        };
        let pairs = rpe_pairs(&p, &o).unwrap();
        assert_eq!(pairs[0].0, 0);
        assert!(pairs[0].1 == 2 || pairs[0].1 == 3);
        assert_eq!(pairs.len(), 6); // i = 0..=5 reach 0.8 m further
        let o = RpeOptions {
            delta: 1.0,
            unit: DeltaUnit::Meters,
            all_pairs: true,
            rel_tol: 0.1,
        };
        assert!(rpe_pairs(&p, &o).is_err()); // nothing within ±0.1 m of 1 m
    }

    #[test]
    fn degree_pairs_accumulate_heading() {
        // 10° per pose: consecutive δ = 25° → from 0 the sum reaches 30° at poses 3, 6, 9.
        let p: Vec<_> = (0..10)
            .map(|i| pose(0.0, 0.0, (10.0 * i as f64).to_radians()))
            .collect();
        let o = RpeOptions {
            delta: 25.0,
            unit: DeltaUnit::Degrees,
            ..Default::default()
        };
        assert_eq!(rpe_pairs(&p, &o).unwrap(), vec![(0, 3), (3, 6), (6, 9)]);
        let o = RpeOptions {
            delta: 25.0f64.to_radians(),
            unit: DeltaUnit::Radians,
            ..Default::default()
        };
        assert_eq!(rpe_pairs(&p, &o).unwrap(), vec![(0, 3), (3, 6), (6, 9)]);
        let o = RpeOptions {
            delta: 30.0,
            unit: DeltaUnit::Degrees,
            all_pairs: true,
            rel_tol: 0.1,
        };
        let pairs = rpe_pairs(&p, &o).unwrap();
        assert_eq!(pairs, (0..7).map(|i| (i, i + 3)).collect::<Vec<_>>());
    }

    /// The exhaustive search the all-pairs angle selection replaced: every j > i tested.
    fn exhaustive_angle_pairs(p: &[Isometry3<f64>], o: &RpeOptions) -> Vec<(usize, usize)> {
        let (lo, hi) = (o.delta * (1.0 - o.rel_tol), o.delta * (1.0 + o.rel_tol));
        let mut out = Vec::new();
        for i in 0..p.len().saturating_sub(1) {
            for j in i + 1..p.len() {
                let a = delta_step(o.unit, &p[i], &p[j]).unwrap();
                if lo <= a && a <= hi {
                    out.push((i, j));
                }
            }
        }
        out
    }

    #[test]
    fn issue34_all_pairs_angle_search_gives_the_exhaustive_pairs() {
        use rand::{RngExt, SeedableRng};
        // A planar drive in loops (heading revisits every angle) and a 3-D tumble: random
        // walks of the rotation, seeded.
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(34);
        let mut planar = Vec::new();
        let mut yaw = 0.0f64;
        for k in 0..1500 {
            yaw += rng.random_range(-0.02..0.06);
            planar.push(pose(k as f64 * 0.1, 0.0, yaw));
        }
        let mut tumble = Vec::new();
        let mut q = UnitQuaternion::identity();
        for k in 0..1500 {
            let step = UnitQuaternion::from_euler_angles(
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
            );
            q *= step;
            tumble.push(Isometry3::from_parts(
                Translation3::new(k as f64, 0.0, 0.0),
                q,
            ));
        }
        // Constant heading: nothing at 1° but every pair a candidate for a naive band.
        let straight: Vec<_> = (0..500).map(|k| pose(k as f64, 0.0, 0.3)).collect();
        let mut found = 0;
        for poses in [&planar, &tumble, &straight] {
            for (delta, unit) in [
                (1.0, DeltaUnit::Degrees),
                (10.0, DeltaUnit::Degrees),
                (90.0, DeltaUnit::Degrees),
                (179.0, DeltaUnit::Degrees),
                (0.5, DeltaUnit::Radians),
                (1e-9, DeltaUnit::Radians),
            ] {
                let o = RpeOptions {
                    delta,
                    unit,
                    all_pairs: true,
                    rel_tol: 0.1,
                };
                let want = exhaustive_angle_pairs(poses, &o);
                let got = rpe_pairs(poses, &o).unwrap_or_default();
                assert_eq!(got, want, "delta {delta} {unit:?}");
                found += want.len();
            }
        }
        assert!(found > 100_000, "the cases hold pairs: {found}");
    }

    #[test]
    fn rpe_of_a_scaled_path() {
        // Truth moves 1 m per pose along x; the estimate 1.1 m: each consecutive RPE is 0.1 m,
        // and invariant to a rigid transform of the estimate.
        let truth = traj((0..5).map(|i| pose(i as f64, 0.0, 0.0)).collect());
        let shift = pose(3.0, -2.0, 1.0);
        let est = traj(
            (0..5)
                .map(|i| shift * pose(1.1 * i as f64, 0.0, 0.0))
                .collect(),
        );
        let e = rpe_errors(&est, &truth, PoseRelation::Trans, &RpeOptions::default()).unwrap();
        assert_eq!(e.len(), 4);
        for v in e {
            assert_relative_eq!(v, 0.1, epsilon = 1e-12);
        }
    }
}
