//! One call that computes every metric of `reckon eval` / the study: [`evaluate`].
//!
//! Steps: associate (evo nearest-stamp) → matched trajectories → distance (truth path length
//! over the matched span), drift at the requested times after the dead-reckoning start, final
//! error (no alignment: dead reckoning is anchored at its start) → align the estimate if asked
//! → APE, RPE (evo applies the alignment to RPE too), heading error, KITTI segments, ANEES.
//! The result serialises to the DESIGN §3 `eval --json` object.

use crate::align::{Alignment, Similarity, alignment_for};
use crate::associate::{AssociationOptions, associate};
use crate::consistency::{NeesState, anees, coverage_95};
use crate::drift::{DriftSample, DriftStart, drift_matched, heading_errors, horizontal};
use crate::kitti::{SegmentError, SegmentOptions, segment_errors};
use crate::metrics::{PoseRelation, RpeOptions, ape_errors, rpe_errors};
use crate::stats::{Stats, finite_stats, stats};
use crate::trajectory::Plane;
use crate::{EvalError, Trajectory};
use nalgebra::Vector3;
use serde::Serialize;
use serde::ser::{SerializeMap, Serializer};

/// Every option of [`evaluate`]. `Default` is evo's defaults plus drift at 5/30/60 s.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalOptions {
    pub association: AssociationOptions,
    pub align: Alignment,
    /// Relation for APE and RPE.
    pub relation: PoseRelation,
    pub rpe: RpeOptions,
    /// Drift times (s after the dead-reckoning start).
    pub drift_times_s: Vec<f64>,
    pub dr_start: DriftStart,
    pub drift_sample: DriftSample,
    /// KITTI segment lengths (m); empty: no segment errors.
    pub segment_lengths_m: Vec<f64>,
    /// Every n-th pose starts KITTI segments.
    pub segment_step: usize,
    pub nees_state: NeesState,
    /// Project both trajectories onto this plane before APE and RPE, after the alignment
    /// (evo `--project_to_plane`; [`Trajectory::projected`]). Drift, final and heading errors,
    /// segments and ANEES are computed unprojected.
    pub project_to_plane: Option<Plane>,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            association: AssociationOptions::default(),
            align: Alignment::None,
            relation: PoseRelation::Trans,
            rpe: RpeOptions::default(),
            drift_times_s: vec![5.0, 30.0, 60.0],
            dr_start: DriftStart::default(),
            drift_sample: DriftSample::AtOrAfter,
            segment_lengths_m: Vec::new(),
            segment_step: 10,
            nees_state: NeesState::Xy,
            project_to_plane: None,
        }
    }
}

/// The key of a drift time: shortest decimal form (`5`, `30`, `2.5`).
pub fn time_key(t: f64) -> String {
    if t.fract() == 0.0 && t.abs() < 1e15 {
        format!("{}", t as i64)
    } else {
        format!("{t}")
    }
}

/// Drift per time, serialised as a JSON object in the requested order (`{"5": m, …}`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DriftMap(pub Vec<(String, Option<f64>)>);

impl DriftMap {
    /// The value for a time in seconds, if it was requested.
    pub fn get(&self, t: f64) -> Option<Option<f64>> {
        let k = time_key(t);
        self.0.iter().find(|(key, _)| *key == k).map(|(_, v)| *v)
    }
}

impl Serialize for DriftMap {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

/// APE summary (`ape` key).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ApeResult {
    pub align: &'static str,
    pub relation: &'static str,
    /// The plane APE and RPE were projected onto (absent: none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub projected_to_plane: Option<&'static str>,
    #[serde(flatten)]
    pub stats: Stats,
}

/// RPE summary (`rpe` key).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RpeResult {
    pub delta: f64,
    pub unit: &'static str,
    pub relation: &'static str,
    pub all_pairs: bool,
    #[serde(flatten)]
    pub stats: Stats,
}

/// The alignment that was applied (`alignment` key).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AlignmentResult {
    /// Row-major 3×3 rotation.
    pub rotation: [[f64; 3]; 3],
    pub translation: [f64; 3],
    pub scale: f64,
}

impl From<&Similarity> for AlignmentResult {
    fn from(s: &Similarity) -> Self {
        let r = s.rotation;
        AlignmentResult {
            rotation: [
                [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
                [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
                [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
            ],
            translation: [s.translation.x, s.translation.y, s.translation.z],
            scale: s.scale,
        }
    }
}

/// Every metric of one estimate against its truth (DESIGN §3 `eval --json`, plus extras).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// Associated pose pairs.
    pub pairs: usize,
    /// Truth path length over the matched span (m).
    pub distance_m: f64,
    /// Horizontal error of the last pair (m), no alignment.
    pub final_error_m: f64,
    /// `final_error_m` in % of `distance_m` (`null` when the truth did not move).
    pub final_error_pct: Option<f64>,
    /// Horizontal error at each drift time after the start (`null` past the end).
    pub drift_m: DriftMap,
    pub ape: ApeResult,
    /// `null` when the trajectory is too short for the RPE delta.
    pub rpe: Option<RpeResult>,
    /// Time-averaged NEES; `null` when the estimate has no covariance.
    pub anees: Option<f64>,
    /// Share of the pairs whose error lies inside the estimate's 95 % region (NEES of
    /// `anees_state` at most the χ² 95 % quantile; for `xy` the horizontal 95 % ellipse);
    /// `null` when the estimate has no covariance. An honest covariance covers about 0.95.
    pub coverage_95: Option<f64>,
    // ---- extras
    /// Degrees of freedom of each NEES value (and the state it covers).
    pub anees_dof: usize,
    pub anees_state: &'static str,
    /// 3-D error of the last pair (m).
    pub final_error_3d_m: f64,
    /// Heading error |wrap(ψ_est − ψ_truth)| statistics (deg), no alignment.
    pub heading_error_deg: Stats,
    /// Signed heading error of the last pair (deg).
    pub final_heading_error_deg: f64,
    /// Dead-reckoning start (s after the first pair).
    pub dr_start_s: f64,
    /// Span of the matched pairs (s).
    pub duration_s: f64,
    /// Estimate path length over the matched span (m).
    pub est_distance_m: f64,
    /// Alignment applied before APE/RPE (`null` for `none`).
    pub alignment: Option<AlignmentResult>,
    /// KITTI segment errors, one entry per requested length.
    pub segments: Vec<SegmentError>,
}

/// Associated (matched) copies of both trajectories, pair k ↔ pair k.
pub fn associated(
    est: &Trajectory,
    truth: &Trajectory,
    opts: &AssociationOptions,
) -> (Trajectory, Trajectory) {
    let a = associate(&est.stamps, &truth.stamps, opts);
    (est.select(&a.est), truth.select(&a.truth))
}

/// Evaluates `est` against `truth`.
pub fn evaluate(
    est: &Trajectory,
    truth: &Trajectory,
    opts: &EvalOptions,
) -> Result<Metrics, EvalError> {
    check_inputs(est, truth, opts)?;
    let (est_m, truth_m) = associated(est, truth, &opts.association);
    metrics_of_pairs(&est_m, &truth_m, opts)
}

/// Validates both trajectories and the association options.
fn check_inputs(est: &Trajectory, truth: &Trajectory, opts: &EvalOptions) -> Result<(), EvalError> {
    est.validate()
        .map_err(|e| EvalError::Trajectory(format!("estimate: {e}")))?;
    truth
        .validate()
        .map_err(|e| EvalError::Trajectory(format!("truth: {e}")))?;
    check_association(&opts.association)
}

/// Refuses a negative or non-finite `max_diff`.
pub(crate) fn check_association(a: &AssociationOptions) -> Result<(), EvalError> {
    if !(a.max_diff_s.is_finite() && a.max_diff_s >= 0.0) {
        return Err(EvalError::Option {
            name: "max_diff",
            value: a.max_diff_s.to_string(),
            why: "must be a non-negative number of seconds".into(),
        });
    }
    Ok(())
}

/// The metrics of associated trajectories (pair `k` ↔ pair `k`).
fn metrics_of_pairs(
    est_m: &Trajectory,
    truth_m: &Trajectory,
    opts: &EvalOptions,
) -> Result<Metrics, EvalError> {
    let a = &opts.association;
    let needed = match opts.align {
        Alignment::Se3 | Alignment::Sim3 => 3,
        _ => 2,
    };
    if est_m.len() < needed {
        return Err(EvalError::TooFewPairs {
            found: est_m.len(),
            needed,
            max_diff_s: a.max_diff_s,
            offset_s: a.offset_s,
        });
    }
    let last = est_m.len() - 1;
    let t0 = truth_m.stamps[0];
    let start = opts.dr_start.stamp(t0);
    let drift = drift_matched(
        est_m,
        truth_m,
        start,
        &opts.drift_times_s,
        opts.drift_sample,
    );
    let heading: Vec<f64> = heading_errors(est_m, truth_m);
    let heading_abs_deg: Vec<f64> = heading.iter().map(|e| e.abs().to_degrees()).collect();
    let heading_error_deg = stats(&heading_abs_deg)
        .ok_or_else(|| EvalError::Degenerate("heading error is not a number".into()))?;
    let heading_error_deg = finite_stats("the heading error", heading_error_deg)?;
    let anees_value = anees(est_m, truth_m, opts.nees_state);
    let coverage = coverage_95(est_m, truth_m, opts.nees_state);

    let (sim, aligned) = if opts.align == Alignment::None {
        (Similarity::identity(), None)
    } else {
        let sim = alignment_for(est_m, truth_m, opts.align)?;
        let aligned = sim.apply_to(est_m);
        (sim, Some(aligned))
    };
    let est_a = aligned.as_ref().unwrap_or(est_m);
    // evo projects after the alignment, before the metrics
    let projected = opts
        .project_to_plane
        .map(|plane| (est_a.projected(plane), truth_m.projected(plane)));
    let (est_a, truth_p) = match &projected {
        Some((e, t)) => (e, t),
        None => (est_a, truth_m),
    };
    let ape_values = ape_errors(est_a, truth_p, opts.relation)?;
    let ape_stats =
        stats(&ape_values).ok_or_else(|| EvalError::Degenerate("APE is not a number".into()))?;
    let ape_stats = finite_stats("APE", ape_stats)?;
    let rpe = match rpe_errors(est_a, truth_p, opts.relation, &opts.rpe) {
        Ok(v) => stats(&v).map(|s| finite_stats("RPE", s)).transpose()?,
        Err(EvalError::Degenerate(_)) => None,
        Err(e) => return Err(e),
    };
    let segments = if opts.segment_lengths_m.is_empty() {
        Vec::new()
    } else {
        segment_errors(
            est_m,
            truth_m,
            &SegmentOptions {
                lengths_m: opts.segment_lengths_m.clone(),
                step: opts.segment_step,
            },
        )?
    };
    Ok(Summary {
        pairs: est_m.len(),
        distance_m: truth_m.path_length(),
        est_distance_m: est_m.path_length(),
        final_error: est_m.position(last) - truth_m.position(last),
        final_heading_rad: heading[last],
        drift,
        heading_error_deg,
        ape: ape_stats,
        rpe,
        anees: anees_value,
        coverage_95: coverage,
        t0,
        start,
        duration_s: truth_m.duration(),
        alignment: (opts.align != Alignment::None).then(|| AlignmentResult::from(&sim)),
        segments,
    }
    .into_metrics(opts))
}

/// What every metric reduces to, however the pairs were walked ([`metrics_of_pairs`] in
/// memory, [`crate::streamed`] from storage); [`Summary::into_metrics`] lays it out.
pub(crate) struct Summary {
    pub pairs: usize,
    /// Truth and estimate path lengths over the pairs (m).
    pub distance_m: f64,
    pub est_distance_m: f64,
    /// `p_est − p_truth` of the last pair, and its signed heading error (rad).
    pub final_error: Vector3<f64>,
    pub final_heading_rad: f64,
    /// Per requested drift time.
    pub drift: Vec<Option<f64>>,
    pub heading_error_deg: Stats,
    pub ape: Stats,
    pub rpe: Option<Stats>,
    pub anees: Option<f64>,
    pub coverage_95: Option<f64>,
    /// First pair's truth stamp and the dead-reckoning start (s).
    pub t0: f64,
    pub start: f64,
    pub duration_s: f64,
    pub alignment: Option<AlignmentResult>,
    pub segments: Vec<SegmentError>,
}

impl Summary {
    pub(crate) fn into_metrics(self, opts: &EvalOptions) -> Metrics {
        let final_h = horizontal(&self.final_error);
        let distance_m = self.distance_m;
        Metrics {
            pairs: self.pairs,
            distance_m,
            final_error_m: final_h,
            final_error_pct: (distance_m > 0.0).then(|| 100.0 * final_h / distance_m),
            drift_m: DriftMap(
                opts.drift_times_s
                    .iter()
                    .zip(self.drift)
                    .map(|(&t, v)| (time_key(t), v))
                    .collect(),
            ),
            ape: ApeResult {
                align: opts.align.name(),
                relation: opts.relation.name(),
                projected_to_plane: opts.project_to_plane.map(Plane::name),
                stats: self.ape,
            },
            rpe: self.rpe.map(|s| RpeResult {
                delta: opts.rpe.delta,
                unit: opts.rpe.unit.letter(),
                relation: opts.relation.name(),
                all_pairs: opts.rpe.all_pairs,
                stats: s,
            }),
            anees: self.anees,
            coverage_95: self.coverage_95,
            anees_dof: opts.nees_state.dof(),
            anees_state: opts.nees_state.name(),
            final_error_3d_m: self.final_error.norm(),
            heading_error_deg: self.heading_error_deg,
            final_heading_error_deg: self.final_heading_rad.to_degrees(),
            dr_start_s: self.start - self.t0,
            duration_s: self.duration_s,
            est_distance_m: self.est_distance_m,
            alignment: self.alignment,
            segments: self.segments,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion};

    fn walk(n: usize, dt: f64, v: f64, y_err_per_s: f64) -> Trajectory {
        let stamps: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
        let poses = stamps
            .iter()
            .map(|&t| {
                Isometry3::from_parts(
                    Translation3::new(v * t, y_err_per_s * t, 0.0),
                    UnitQuaternion::identity(),
                )
            })
            .collect();
        Trajectory::new(stamps, poses).unwrap()
    }

    #[test]
    fn evaluates_a_linearly_drifting_estimate() {
        // 100 s at 10 Hz, 1 m/s along x; the estimate drifts sideways 0.01 m/s.
        let truth = walk(1001, 0.1, 1.0, 0.0);
        let mut est = walk(1001, 0.1, 1.0, 0.01);
        est.pose_covariance = Some(vec![
            crate::PositionYawCovariance::from_pose6(
                &(Matrix6::identity() * 0.01)
            );
            1001
        ]);
        let m = evaluate(&est, &truth, &EvalOptions::default()).unwrap();
        assert_eq!(m.pairs, 1001);
        assert_relative_eq!(m.distance_m, 100.0, epsilon = 1e-9);
        assert_relative_eq!(m.final_error_m, 1.0, epsilon = 1e-9);
        assert_relative_eq!(m.final_error_pct.unwrap(), 1.0, epsilon = 1e-9);
        assert_relative_eq!(m.drift_m.get(5.0).unwrap().unwrap(), 0.05, epsilon = 1e-9);
        assert_relative_eq!(m.drift_m.get(60.0).unwrap().unwrap(), 0.6, epsilon = 1e-9);
        // APE of e_k = 0.001·k, k = 0..1000: mean 0.5, rmse² = 1e-6·Σk²/1001.
        let rmse = (1e-6 * (1000.0 * 1001.0 * 2001.0 / 6.0) / 1001.0f64).sqrt();
        assert_relative_eq!(m.ape.stats.rmse, rmse, epsilon = 1e-9);
        assert_relative_eq!(m.ape.stats.mean, 0.5, epsilon = 1e-9);
        // NEES per pair = e²/0.01; ANEES = mean(e²)/0.01 = rmse²/0.01.
        assert_relative_eq!(m.anees.unwrap(), rmse * rmse / 0.01, epsilon = 1e-9);
        // NEES_k = (0.001 k)² / 0.01 ≤ χ²₂(0.95) = −2 ln 0.05 for k ≤ 244: 245 of 1001 pairs
        assert_relative_eq!(m.coverage_95.unwrap(), 245.0 / 1001.0, epsilon = 1e-12);
        // RPE over one frame: relative lateral error 0.001 m each.
        let rpe = m.rpe.as_ref().unwrap();
        assert_eq!(rpe.stats.n, 1000);
        assert_relative_eq!(rpe.stats.mean, 0.001, epsilon = 1e-12);
        let json = serde_json::to_value(&m).unwrap();
        for key in [
            "pairs",
            "distance_m",
            "final_error_m",
            "final_error_pct",
            "drift_m",
            "ape",
            "rpe",
            "anees",
        ] {
            assert!(json.get(key).is_some(), "missing {key}");
        }
        for key in [
            "align", "relation", "n", "rmse", "mean", "median", "std", "min", "max",
        ] {
            assert!(json["ape"].get(key).is_some(), "missing ape.{key}");
        }
        for key in ["delta", "unit", "relation", "n", "rmse"] {
            assert!(json["rpe"].get(key).is_some(), "missing rpe.{key}");
        }
        let keys: Vec<&String> = json["drift_m"].as_object().unwrap().keys().collect();
        assert_eq!(keys.len(), 3);
        // SE(2) alignment removes the linear sideways drift's mean but not the rotation of
        // the drift line: the aligned APE is smaller.
        let o = EvalOptions {
            align: Alignment::Se2,
            ..Default::default()
        };
        let aligned = evaluate(&est, &truth, &o).unwrap();
        assert!(aligned.ape.stats.rmse < 0.01 * m.ape.stats.rmse);
        assert!(json["anees"].is_number());
    }

    #[test]
    fn no_covariance_gives_null_anees_and_no_pairs_is_an_error() {
        let truth = walk(50, 0.1, 1.0, 0.0);
        let est = walk(50, 0.1, 1.0, 0.0);
        let m = evaluate(&est, &truth, &EvalOptions::default()).unwrap();
        assert_eq!(m.anees, None);
        assert_eq!(m.coverage_95, None);
        assert!(serde_json::to_value(&m).unwrap()["anees"].is_null());
        // Past the end: drift at 30 and 60 s is null for a 4.9 s run.
        assert_eq!(m.drift_m.get(30.0), Some(None));
        let mut late = est.clone();
        for s in &mut late.stamps {
            *s += 1000.0;
        }
        let e = evaluate(&late, &truth, &EvalOptions::default()).unwrap_err();
        assert!(matches!(e, EvalError::TooFewPairs { found: 0, .. }), "{e}");
    }

    #[test]
    fn kitti_files_pair_by_index() {
        // Truth: 1 m steps along x; estimate: the same with 1.05 m steps (5 % scale error).
        let line = |k: usize, s: f64| format!("1 0 0 {} 0 1 0 0 0 0 1 0\n", s * k as f64);
        let truth: String = (0..20).map(|k| line(k, 1.0)).collect();
        let est: String = (0..20).map(|k| line(k, 1.05)).collect();
        let (crate::Parsed::Trajectory(t), crate::Parsed::Trajectory(e)) = (
            crate::parse_auto(&truth).unwrap(),
            crate::parse_auto(&est).unwrap(),
        ) else {
            panic!("KITTI text parses as poses");
        };
        let o = EvalOptions {
            align: Alignment::Sim3,
            ..Default::default()
        };
        let m = evaluate(&e, &t, &o).unwrap();
        assert_eq!(m.pairs, 20);
        assert_relative_eq!(m.final_error_m, 0.05 * 19.0, epsilon = 1e-12);
        // Sim(3) removes a pure scale error exactly.
        assert!(m.ape.stats.max < 1e-12);
        assert_relative_eq!(m.alignment.unwrap().scale, 1.0 / 1.05, epsilon = 1e-12);
    }

    #[test]
    fn issue30_an_altitude_error_alone_vanishes_projected_onto_xy() {
        // Truth drives 1 m/s along x at z = 0; the estimate is the same path 2.5 m higher with
        // a pitch of 0.1 rad: unprojected APE is 2.5 m everywhere, projected onto xy 0 (and the
        // angle APE, the pitch, 0 too); onto xz the altitude stays: 2.5 m.
        let truth = walk(101, 0.1, 1.0, 0.0);
        let mut est = truth.clone();
        for p in &mut est.poses {
            p.translation.vector.z = 2.5;
            p.rotation = UnitQuaternion::from_euler_angles(0.0, 0.1, 0.0);
        }
        let plain = evaluate(&est, &truth, &EvalOptions::default()).unwrap();
        assert_relative_eq!(plain.ape.stats.rmse, 2.5, epsilon = 1e-12);
        let xy = EvalOptions {
            project_to_plane: Some(Plane::Xy),
            ..Default::default()
        };
        let m = evaluate(&est, &truth, &xy).unwrap();
        assert_eq!(m.ape.stats.max, 0.0);
        assert_eq!(m.rpe.as_ref().unwrap().stats.max, 0.0);
        let angle = EvalOptions {
            relation: PoseRelation::AngleRad,
            ..xy.clone()
        };
        assert!(evaluate(&est, &truth, &angle).unwrap().ape.stats.max < 1e-15);
        let xz = EvalOptions {
            project_to_plane: Some(Plane::Xz),
            ..Default::default()
        };
        assert_relative_eq!(
            evaluate(&est, &truth, &xz).unwrap().ape.stats.rmse,
            2.5,
            epsilon = 1e-12
        );
        // the final error is unprojected (3-D 2.5 m), the JSON names the plane
        assert_relative_eq!(m.final_error_3d_m, 2.5, epsilon = 1e-12);
        let json = serde_json::to_value(&m).unwrap();
        assert_eq!(json["ape"]["projected_to_plane"], "xy");
        assert!(
            serde_json::to_value(&plain).unwrap()["ape"]
                .get("projected_to_plane")
                .is_none()
        );
    }

    #[test]
    fn issue34_an_error_that_overflows_is_refused_not_printed_as_inf() {
        let truth = walk(20, 0.1, 1.0, 0.0);
        let mut est = truth.clone();
        est.poses[7].translation.vector.y = 1e300;
        let e = evaluate(&est, &truth, &EvalOptions::default()).unwrap_err();
        assert!(e.to_string().contains("APE cannot be computed"), "{e}");
        // 1e150 m squares to 1e300: the value is finite, so is every statistic
        est.poses[7].translation.vector.y = 1e150;
        let m = evaluate(&est, &truth, &EvalOptions::default()).unwrap();
        assert_eq!(m.ape.stats.max, 1e150);
    }

    #[test]
    fn time_keys() {
        assert_eq!(time_key(5.0), "5");
        assert_eq!(time_key(300.0), "300");
        assert_eq!(time_key(2.5), "2.5");
    }
}
