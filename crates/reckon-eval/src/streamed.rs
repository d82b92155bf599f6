//! [`evaluate`](crate::evaluate())'s metrics of a replay of any length in constant memory:
//! [`StreamedEvaluation`].
//!
//! The estimates and the truth are pushed as they come (each in stamp order) into row stores
//! the caller supplies ([`RowStores`]: temporary files in the CLI). evo's association picks its
//! driver by the trajectories' lengths, known only at the end, so [`StreamedEvaluation::finish`]
//! then walks both stores once ([`match_streams`]), scores each pair as it comes (the same
//! per-pair functions the batch metrics use), and keeps of each pair only its APE and heading
//! error, in another store, for the statistics ([`column_stats`]: the median by radix selection
//! over stored values). Every number is [`evaluate`](crate::evaluate())'s, bit for bit.
//!
//! What streams: no alignment, RPE over consecutive pairs (any delta unit), no KITTI segments
//! (`fuse --json` uses evo's defaults). Alignment needs every pair before the first error and
//! all-pairs RPE looks ahead; they are refused here, naming the option.

use crate::associate::match_streams;
use crate::consistency::pair_nees;
use crate::drift::{DriftSample, heading_error, horizontal};
use crate::evaluate::{EvalOptions, Metrics, Summary, check_association};
use crate::metrics::{DeltaUnit, ape_error, check_rpe_delta, delta_step, rpe_error};
use crate::rows::{RowStores, Rows};
use crate::stats::{column_stats, finite_stats};
use crate::{Alignment, EvalError, PositionYawCovariance};
use nalgebra::{Isometry3, Matrix4, Quaternion, Translation3, UnitQuaternion, Vector4};

/// A pose row: stamp, translation, quaternion (i j k w).
const POSE: usize = 8;
/// An estimate row with its (x, y, z, yaw) covariance block, column-major.
const POSE_COV: usize = POSE + 16;

/// Estimates and truth gathered during a replay, evaluated at its end.
pub struct StreamedEvaluation {
    est: Side,
    truth: Side,
    with_covariance: bool,
}

/// One trajectory's rows, with what validation needs of it.
struct Side {
    rows: Box<dyn Rows>,
    first: f64,
    last: f64,
    /// The first invalid pose, as [`crate::Trajectory::validate`] words it.
    invalid: Option<String>,
    seen: usize,
}

impl Side {
    fn new(rows: Box<dyn Rows>) -> Self {
        Side {
            rows,
            first: f64::NAN,
            last: f64::NAN,
            invalid: None,
            seen: 0,
        }
    }

    /// Stores a valid row; remembers the first invalid one (and stores nothing after it).
    fn push(&mut self, row: &[f64]) -> Result<(), EvalError> {
        let (i, s) = (self.seen, row[0]);
        self.seen += 1;
        if self.invalid.is_some() {
            return Ok(());
        }
        self.invalid = if !s.is_finite() {
            Some(format!("pose {i}: stamp {s} is not finite"))
        } else if !row[1..POSE].iter().all(|x| x.is_finite()) {
            Some(format!("pose {i} at t = {s}: not finite"))
        } else if i > 0 && s < self.last {
            Some(format!(
                "pose {i}: stamp {s} is before the previous stamp {}",
                self.last
            ))
        } else {
            None
        };
        if self.invalid.is_some() {
            return Ok(());
        }
        if i == 0 {
            self.first = s;
        }
        self.last = s;
        self.rows.push(row)
    }
}

fn pose_row(t: f64, pose: &Isometry3<f64>) -> [f64; POSE] {
    let (v, q) = (pose.translation.vector, pose.rotation.coords);
    [t, v.x, v.y, v.z, q.x, q.y, q.z, q.w]
}

fn pose_of(row: &[f64]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(row[1], row[2], row[3]),
        UnitQuaternion::new_unchecked(Quaternion::from(Vector4::new(
            row[4], row[5], row[6], row[7],
        ))),
    )
}

impl StreamedEvaluation {
    /// An empty evaluation whose estimates carry a pose covariance or not.
    pub fn new(stores: &mut dyn RowStores, with_covariance: bool) -> Result<Self, EvalError> {
        let width = if with_covariance { POSE_COV } else { POSE };
        Ok(StreamedEvaluation {
            est: Side::new(stores.create(width)?),
            truth: Side::new(stores.create(POSE)?),
            with_covariance,
        })
    }

    /// Estimates pushed so far.
    pub fn estimates(&self) -> usize {
        self.est.seen
    }

    /// Truth poses pushed so far.
    pub fn truths(&self) -> usize {
        self.truth.seen
    }

    /// Adds an estimate (stamps in non-decreasing order). The covariance is used when the
    /// evaluation was made `with_covariance` (then a missing one is an error).
    pub fn push_estimate(
        &mut self,
        t: f64,
        pose: &Isometry3<f64>,
        covariance: Option<&PositionYawCovariance>,
    ) -> Result<(), EvalError> {
        if !self.with_covariance {
            return self.est.push(&pose_row(t, pose));
        }
        let c = covariance
            .ok_or_else(|| EvalError::Trajectory(format!("estimate at t = {t}: no covariance")))?;
        let mut row = [0.0; POSE_COV];
        row[..POSE].copy_from_slice(&pose_row(t, pose));
        row[POSE..].copy_from_slice(c.0.as_slice());
        self.est.push(&row)
    }

    /// Adds a truth pose (stamps in non-decreasing order).
    pub fn push_truth(&mut self, t: f64, pose: &Isometry3<f64>) -> Result<(), EvalError> {
        self.truth.push(&pose_row(t, pose))
    }

    /// The metrics, as [`crate::evaluate()`] gives them for the same trajectories and options.
    pub fn finish(
        mut self,
        stores: &mut dyn RowStores,
        opts: &EvalOptions,
    ) -> Result<Metrics, EvalError> {
        if let Some(e) = &self.est.invalid {
            return Err(EvalError::Trajectory(format!("estimate: {e}")));
        }
        if let Some(e) = &self.truth.invalid {
            return Err(EvalError::Trajectory(format!("truth: {e}")));
        }
        check_streamable(opts)?;
        let mut pairs = PairMetrics::new(stores, opts, self.with_covariance)?;
        let a = &opts.association;
        let (est_w, truth_w) = (self.est.rows.width(), POSE);
        if self.truth.rows.is_empty() || self.est.rows.is_empty() {
            return pairs.finish(opts);
        }
        if self.est.rows.len() > self.truth.rows.len() {
            let span = (self.est.first, self.est.last);
            let mut est = self.est.rows.cursor()?;
            let mut truth = self.truth.rows.cursor()?;
            match_streams(
                (&mut *truth, truth_w),
                (&mut *est, est_w),
                span,
                a.max_diff_s,
                a.offset_s,
                |t, e| pairs.add(opts, e, t),
            )?;
        } else {
            let span = (self.truth.first, self.truth.last);
            let mut est = self.est.rows.cursor()?;
            let mut truth = self.truth.rows.cursor()?;
            match_streams(
                (&mut *est, est_w),
                (&mut *truth, truth_w),
                span,
                a.max_diff_s,
                -a.offset_s,
                |e, t| pairs.add(opts, e, t),
            )?;
        }
        drop(self);
        pairs.finish(opts)
    }
}

/// Refuses the options whose metrics need every pair at once.
fn check_streamable(opts: &EvalOptions) -> Result<(), EvalError> {
    check_association(&opts.association)?;
    let refuse = |name: &'static str, value: String| EvalError::Option {
        name,
        value,
        why: "the streamed evaluation (fuse --json) needs every pair for it: use reckon eval"
            .into(),
    };
    if opts.align != Alignment::None {
        return Err(refuse("align", opts.align.name().into()));
    }
    if opts.rpe.all_pairs {
        return Err(refuse("rpe all_pairs", "true".into()));
    }
    if !opts.segment_lengths_m.is_empty() {
        return Err(refuse("segments", format!("{:?}", opts.segment_lengths_m)));
    }
    if let Some(plane) = opts.project_to_plane {
        return Err(EvalError::Option {
            name: "project_to_plane",
            value: plane.name().into(),
            why: "the streamed evaluation (fuse --json) does not project: use reckon eval".into(),
        });
    }
    Ok(())
}

/// One associated pair.
#[derive(Clone, Copy)]
struct Pair {
    t: f64,
    est: Isometry3<f64>,
    truth: Isometry3<f64>,
}

/// Scores pairs as the association yields them.
struct PairMetrics {
    /// Per pair: APE, |heading error| in degrees.
    values: Box<dyn Rows>,
    rpe: Box<dyn Rows>,
    n: usize,
    first: Option<Pair>,
    prev: Option<Pair>,
    start: f64,
    distance: f64,
    est_distance: f64,
    /// Per drift time: its target stamp and, once reached, its value.
    drift: Vec<(f64, Option<Option<f64>>)>,
    /// NEES sum, pairs with a positive-definite covariance, and those inside the 95 % region.
    nees: Option<(f64, usize, usize)>,
    last_heading: f64,
    /// The pair the next RPE starts from, and the delta accumulated since it (metric deltas).
    rpe_from: Option<Pair>,
    rpe_acc: f64,
    rpe_ok: bool,
}

impl PairMetrics {
    fn new(
        stores: &mut dyn RowStores,
        opts: &EvalOptions,
        with_covariance: bool,
    ) -> Result<Self, EvalError> {
        Ok(PairMetrics {
            values: stores.create(2)?,
            rpe: stores.create(1)?,
            n: 0,
            first: None,
            prev: None,
            start: f64::NAN,
            distance: -0.0,
            est_distance: -0.0,
            drift: opts
                .drift_times_s
                .iter()
                .map(|_| (f64::NAN, None))
                .collect(),
            nees: with_covariance.then_some((-0.0, 0, 0)),
            last_heading: 0.0,
            rpe_from: None,
            rpe_acc: 0.0,
            rpe_ok: check_rpe_delta(&opts.rpe).is_ok(),
        })
    }

    fn add(&mut self, opts: &EvalOptions, est: &[f64], truth: &[f64]) -> Result<(), EvalError> {
        let p = Pair {
            t: truth[0],
            est: pose_of(est),
            truth: pose_of(truth),
        };
        let k = self.n;
        self.n += 1;
        if let Some(q) = self.prev {
            self.distance += (p.truth.translation.vector - q.truth.translation.vector).norm();
            self.est_distance += (p.est.translation.vector - q.est.translation.vector).norm();
        } else {
            self.first = Some(p);
            self.start = opts.dr_start.stamp(p.t);
            for (d, &t) in self.drift.iter_mut().zip(&opts.drift_times_s) {
                d.0 = self.start + t;
            }
        }
        self.drift_at(&p, opts.drift_sample);
        if let Some((sum, count, inside)) = self.nees.as_mut() {
            let c = PositionYawCovariance(Matrix4::from_column_slice(&est[POSE..POSE_COV]));
            if let Some(v) = pair_nees(&p.est, &p.truth, &c, opts.nees_state) {
                *sum += v;
                *count += 1;
                if v <= crate::consistency::bound_95(opts.nees_state) {
                    *inside += 1;
                }
            }
        }
        let heading = heading_error(&p.est, &p.truth);
        self.last_heading = heading;
        self.values.push(&[
            ape_error(&p.est, &p.truth, opts.relation),
            heading.abs().to_degrees(),
        ])?;
        self.rpe_step(k, &p, opts)?;
        self.prev = Some(p);
        Ok(())
    }

    /// Resolves the drift times this pair reaches (the first pair at or after each).
    fn drift_at(&mut self, p: &Pair, sample: DriftSample) {
        let err = |q: &Pair| horizontal(&(q.est.translation.vector - q.truth.translation.vector));
        for (target, value) in &mut self.drift {
            if value.is_some() || !target.is_finite() || p.t < *target {
                continue;
            }
            *value = Some(Some(match (sample, self.prev) {
                (DriftSample::AtOrAfter, _) | (_, None) => err(p),
                (DriftSample::Nearest, Some(q)) => {
                    if (*target - q.t) <= (p.t - *target) {
                        err(&q)
                    } else {
                        err(p)
                    }
                }
                (DriftSample::Interpolated, Some(q)) => {
                    if p.t == *target {
                        err(p)
                    } else {
                        let f = (*target - q.t) / (p.t - q.t);
                        let d0 = q.est.translation.vector - q.truth.translation.vector;
                        let d1 = p.est.translation.vector - p.truth.translation.vector;
                        horizontal(&(d0 + (d1 - d0) * f))
                    }
                }
            }));
        }
    }

    /// RPE over consecutive index pairs: every δ-th pair (frames), or where the accumulated
    /// step of the estimate reaches δ (metres, degrees, radians).
    fn rpe_step(&mut self, k: usize, p: &Pair, opts: &EvalOptions) -> Result<(), EvalError> {
        if !self.rpe_ok {
            return Ok(());
        }
        let o = &opts.rpe;
        let reached = match o.unit {
            DeltaUnit::Frames => k.is_multiple_of(o.delta as usize),
            unit => {
                if let Some(q) = &self.prev {
                    self.rpe_acc += delta_step(unit, &q.est, &p.est).unwrap_or_default();
                }
                k == 0 || self.rpe_acc >= o.delta
            }
        };
        if !reached {
            return Ok(());
        }
        if let Some(q) = &self.rpe_from {
            self.rpe.push(&[rpe_error(
                (&q.est, &p.est),
                (&q.truth, &p.truth),
                opts.relation,
            )])?;
        }
        self.rpe_from = Some(*p);
        self.rpe_acc = 0.0;
        Ok(())
    }

    fn finish(mut self, opts: &EvalOptions) -> Result<Metrics, EvalError> {
        let a = &opts.association;
        let (Some(first), Some(last)) = (self.first, self.prev) else {
            return Err(too_few(0, a));
        };
        if self.n < 2 {
            return Err(too_few(self.n, a));
        }
        let heading_error_deg = column_stats(&mut *self.values, 1)?
            .ok_or_else(|| EvalError::Degenerate("heading error is not a number".into()))?;
        let heading_error_deg = finite_stats("the heading error", heading_error_deg)?;
        let ape = column_stats(&mut *self.values, 0)?
            .ok_or_else(|| EvalError::Degenerate("APE is not a number".into()))?;
        let ape = finite_stats("APE", ape)?;
        let rpe = column_stats(&mut *self.rpe, 0)?
            .map(|s| finite_stats("RPE", s))
            .transpose()?;
        check_rpe_delta(&opts.rpe)?;
        Ok(Summary {
            pairs: self.n,
            distance_m: self.distance,
            est_distance_m: self.est_distance,
            final_error: last.est.translation.vector - last.truth.translation.vector,
            final_heading_rad: self.last_heading,
            drift: self.drift.iter().map(|(_, v)| v.flatten()).collect(),
            heading_error_deg,
            ape,
            rpe,
            anees: self
                .nees
                .and_then(|(sum, count, _)| (count > 0).then(|| sum / count as f64)),
            coverage_95: self
                .nees
                .and_then(|(_, count, inside)| (count > 0).then(|| inside as f64 / count as f64)),
            t0: first.t,
            start: self.start,
            duration_s: last.t - first.t,
            alignment: None,
            segments: Vec::new(),
        }
        .into_metrics(opts))
    }
}

fn too_few(found: usize, a: &crate::AssociationOptions) -> EvalError {
    EvalError::TooFewPairs {
        found,
        needed: 2,
        max_diff_s: a.max_diff_s,
        offset_s: a.offset_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rows::InMemory;
    use crate::{DeltaUnit, DriftStart, NeesState, PoseRelation, RpeOptions, Trajectory};
    use nalgebra::Matrix6;
    use proptest::prelude::*;

    fn streamed(
        est: &Trajectory,
        truth: &Trajectory,
        opts: &EvalOptions,
    ) -> Result<Metrics, EvalError> {
        let cov = est.pose_covariance.as_ref();
        let mut s = StreamedEvaluation::new(&mut InMemory, cov.is_some())?;
        for (i, (&t, p)) in est.stamps.iter().zip(&est.poses).enumerate() {
            s.push_estimate(t, p, cov.map(|c| &c[i]))?;
        }
        for (&t, p) in truth.stamps.iter().zip(&truth.poses) {
            s.push_truth(t, p)?;
        }
        s.finish(&mut InMemory, opts)
    }

    fn json(m: Result<Metrics, EvalError>) -> String {
        match m {
            Ok(m) => serde_json::to_string(&m).unwrap(),
            Err(e) => format!("error: {e}"),
        }
    }

    /// A drive at `v` m/s along x that turns slowly and drifts sideways `lateral` m/s.
    fn drive(stamps: Vec<f64>, lateral: f64, cov: bool) -> Trajectory {
        let poses = stamps
            .iter()
            .map(|&t| {
                Isometry3::from_parts(
                    Translation3::new(t, lateral * t, 0.01 * t),
                    UnitQuaternion::from_euler_angles(0.0, 0.0, 0.05 * t + lateral * t * t),
                )
            })
            .collect();
        let mut tr = Trajectory::new(stamps, poses).unwrap();
        if cov {
            let c = |k: usize| {
                let mut c = Matrix6::identity() * (0.01 + 1e-4 * k as f64);
                c[(0, 1)] = 1e-3;
                c[(1, 0)] = 2e-3; // not symmetric: kept entry for entry
                c[(5, 0)] = 1e-4;
                c[(0, 5)] = 1e-4;
                PositionYawCovariance::from_pose6(&c)
            };
            tr.pose_covariance = Some((0..tr.len()).map(c).collect());
        }
        tr
    }

    fn every(n: usize, dt: f64) -> Vec<f64> {
        (0..n).map(|i| i as f64 * dt).collect()
    }

    fn variants() -> Vec<EvalOptions> {
        let d = EvalOptions::default;
        vec![
            d(),
            EvalOptions {
                nees_state: NeesState::XyYaw,
                drift_sample: DriftSample::Nearest,
                ..d()
            },
            EvalOptions {
                nees_state: NeesState::Xyz,
                drift_sample: DriftSample::Interpolated,
                drift_times_s: vec![0.0, 2.5, 7.0, 1e9, f64::NAN],
                dr_start: DriftStart::Stamp(1.0),
                ..d()
            },
            EvalOptions {
                relation: PoseRelation::AngleDeg,
                rpe: RpeOptions {
                    delta: 3.0,
                    ..RpeOptions::default()
                },
                dr_start: DriftStart::Elapsed(2.0),
                ..d()
            },
            EvalOptions {
                relation: PoseRelation::Full,
                rpe: RpeOptions {
                    delta: 0.5,
                    unit: DeltaUnit::Meters,
                    ..RpeOptions::default()
                },
                ..d()
            },
            EvalOptions {
                rpe: RpeOptions {
                    delta: 2.0,
                    unit: DeltaUnit::Degrees,
                    ..RpeOptions::default()
                },
                association: crate::AssociationOptions {
                    max_diff_s: 0.004,
                    offset_s: 0.003,
                },
                ..d()
            },
            EvalOptions {
                rpe: RpeOptions {
                    delta: 1e6,
                    ..RpeOptions::default()
                },
                ..d()
            },
            EvalOptions {
                rpe: RpeOptions {
                    delta: 1.5,
                    ..RpeOptions::default()
                },
                ..d()
            },
        ]
    }

    /// Issue 16: `fuse --json` evaluates a replay of any length through temporary storage; its
    /// metrics must be `evaluate`'s to the bit (the JSON compared as text): with and without a
    /// covariance, the estimate longer or shorter than the truth, an association that repeats
    /// an index, every drift sampling, metric RPE deltas, an offset, and the errors.
    #[test]
    fn issue16_streamed_evaluation_is_evaluate_bit_for_bit() {
        // 100 Hz estimate against a 60 Hz truth, and the other way round
        let long = drive(every(3001, 0.01), 0.01, true);
        let short = drive(every(1801, 1.0 / 60.0), 0.0, false);
        let short_est = drive(every(1801, 1.0 / 60.0), 0.02, true);
        let long_truth = drive(every(3001, 0.01), 0.0, false);
        let plain = drive(every(500, 0.02), 0.03, false);
        // a truth whose stamps come in pairs 1 ms apart: both of a pair pick the same estimate
        let coarse = drive(every(31, 0.1), 0.01, true);
        let pairs: Vec<f64> = (0..12)
            .map(|k| (k / 2) as f64 * 0.5 + (k % 2) as f64 * 1e-3)
            .collect();
        let fine = drive(pairs, 0.0, false);
        // repeated stamps, and a truth that starts after the estimate and ends before it
        let repeats = drive(vec![0.0, 0.0, 0.1, 0.1, 0.1, 0.2, 0.3, 0.3], 0.01, true);
        let inside = drive(
            every(9, 0.02).iter().map(|t| t + 0.05).collect(),
            0.0,
            false,
        );
        let one = drive(vec![0.2], 0.0, false);
        // every estimate stamp exactly halfway between two truth stamps (binary fractions): the
        // tie takes the earlier
        let halves = drive(every(200, 1.0 / 64.0), 0.01, true);
        let between = drive(
            (0..400).map(|k| (k as f64 + 0.5) / 128.0).collect(),
            0.0,
            false,
        );
        let cases = [
            (&long, &short),
            (&short_est, &long_truth),
            (&plain, &short),
            (&coarse, &fine),
            (&repeats, &inside),
            (&long, &one),
            (&halves, &between),
        ];
        for opts in variants() {
            for (e, t) in cases {
                let want = json(crate::evaluate(e, t, &opts));
                assert_eq!(json(streamed(e, t, &opts)), want, "{opts:?}");
            }
        }
        let idx = crate::associate::associate(&coarse.stamps, &fine.stamps, &Default::default());
        assert!(idx.est.windows(2).any(|w| w[0] == w[1]), "{:?}", idx.est);
    }

    #[test]
    fn options_that_need_every_pair_and_bad_poses_are_refused_by_name() {
        let t = drive(every(100, 0.01), 0.0, false);
        let aligned = EvalOptions {
            align: Alignment::Se3,
            ..EvalOptions::default()
        };
        let e = streamed(&t, &t, &aligned).unwrap_err().to_string();
        assert!(e.contains("align = se3"), "{e}");
        let mut s = StreamedEvaluation::new(&mut InMemory, false).unwrap();
        s.push_estimate(1.0, &Isometry3::identity(), None).unwrap();
        s.push_estimate(0.5, &Isometry3::identity(), None).unwrap();
        s.push_truth(0.5, &Isometry3::identity()).unwrap();
        let e = s
            .finish(&mut InMemory, &EvalOptions::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("estimate: pose 1: stamp 0.5 is before the previous stamp 1"),
            "{e}"
        );
    }

    proptest! {
        /// Jittered stamps at two rates, either one longer: the same bits as `evaluate`.
        #[test]
        fn streamed_metrics_equal_the_batch_metrics(
            n_est in 2usize..200,
            n_truth in 2usize..200,
            jitter in proptest::collection::vec(0.0..0.004f64, 400),
            lateral in -0.05..0.05f64,
        ) {
            let stamps = |n: usize, dt: f64, off: usize| -> Vec<f64> {
                (0..n).map(|i| i as f64 * dt + jitter[(i + off) % jitter.len()]).collect()
            };
            let est = drive(stamps(n_est, 0.01, 0), lateral, true);
            let truth = drive(stamps(n_truth, 0.0125, 7), 0.0, false);
            for opts in variants() {
                prop_assert_eq!(
                    json(streamed(&est, &truth, &opts)),
                    json(crate::evaluate(&est, &truth, &opts))
                );
            }
        }
    }
}
