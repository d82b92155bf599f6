//! ANEES of a linear-Gaussian Kalman filter over 50 seeds (Bar-Shalom et al. 2001, §5.4):
//! with the exact model the ANEES lies inside its 95 % χ² band; with the noise deliberately
//! under-stated (the filter believes Q/10, R/10) it lies above.
//!
//! ANEES here is what the study reports: each run's time-averaged NEES, averaged over the 50
//! runs, checked against the band of the mean of 50 independent χ²(n) values (conservative: the
//! time average of one run is less spread than a single NEES). Also per step, the 50-run
//! average must lie inside the band at ≥ 90 % of the steps (95 % expected).
//!
//! Two scenarios: a 1-D constant-velocity target (state p, v; position measurements; NEES of
//! the full state, n = 2) and a 2-D constant-velocity vehicle (state x, y, vx, vy; NEES of the
//! position through reckon-eval's trajectory NEES, n = 2).

use nalgebra::{Isometry3, Matrix6, SMatrix, SVector, Translation3, UnitQuaternion};
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;
use rand_pcg::Pcg64;
use reckon_eval::consistency::{average_nees_bounds, ensemble_average, nees, nees_series};
use reckon_eval::{NeesState, Trajectory, anees};

const RUNS: u64 = 50;
const STEPS: usize = 100;
const DT: f64 = 0.1;

/// A linear-Gaussian model: x' = F x + w, w ~ N(0, Q); z = H x + v, v ~ N(0, R).
struct Model<const N: usize, const M: usize> {
    f: SMatrix<f64, N, N>,
    q: SMatrix<f64, N, N>,
    h: SMatrix<f64, M, N>,
    r: SMatrix<f64, M, M>,
    p0: SMatrix<f64, N, N>,
}

fn gaussian<const D: usize>(rng: &mut Pcg64, cov: &SMatrix<f64, D, D>) -> SVector<f64, D> {
    let l = cov.cholesky().expect("covariance is positive definite").l();
    let z = SVector::<f64, D>::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
    l * z
}

/// One run: truth states, filter estimates and covariances after each update.
#[allow(clippy::type_complexity)]
fn run<const N: usize, const M: usize>(
    truth_model: &Model<N, M>,
    filter_model: &Model<N, M>,
    seed: u64,
) -> (
    Vec<SVector<f64, N>>,
    Vec<SVector<f64, N>>,
    Vec<SMatrix<f64, N, N>>,
) {
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut x_est = SVector::<f64, N>::zeros();
    let mut p = filter_model.p0;
    // The truth starts at a draw from the filter's prior (consistent initialisation).
    let mut x = x_est + gaussian(&mut rng, &truth_model.p0);
    let (mut xs, mut es, mut ps) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..STEPS {
        x = truth_model.f * x + gaussian(&mut rng, &truth_model.q);
        let z = truth_model.h * x + gaussian(&mut rng, &truth_model.r);
        // Predict.
        x_est = filter_model.f * x_est;
        p = filter_model.f * p * filter_model.f.transpose() + filter_model.q;
        // Update (Joseph form).
        let h = &filter_model.h;
        let s = h * p * h.transpose() + filter_model.r;
        let k = p * h.transpose() * s.try_inverse().expect("S invertible");
        x_est += k * (z - h * x_est);
        let i_kh = SMatrix::<f64, N, N>::identity() - k * h;
        p = i_kh * p * i_kh.transpose() + k * filter_model.r * k.transpose();
        xs.push(x);
        es.push(x_est);
        ps.push(p);
    }
    (xs, es, ps)
}

fn cv_1d(q: f64, r: f64) -> Model<2, 1> {
    Model {
        f: SMatrix::<f64, 2, 2>::new(1.0, DT, 0.0, 1.0),
        q: SMatrix::<f64, 2, 2>::new(DT.powi(3) / 3.0, DT.powi(2) / 2.0, DT.powi(2) / 2.0, DT) * q,
        h: SMatrix::<f64, 1, 2>::new(1.0, 0.0),
        r: SMatrix::<f64, 1, 1>::new(r),
        p0: SMatrix::<f64, 2, 2>::new(1.0, 0.0, 0.0, 0.25),
    }
}

fn cv_2d(q: f64, r: f64) -> Model<4, 2> {
    let mut f = SMatrix::<f64, 4, 4>::identity();
    f[(0, 2)] = DT;
    f[(1, 3)] = DT;
    let mut qm = SMatrix::<f64, 4, 4>::zeros();
    for a in 0..2 {
        qm[(a, a)] = DT.powi(3) / 3.0 * q;
        qm[(a, a + 2)] = DT.powi(2) / 2.0 * q;
        qm[(a + 2, a)] = DT.powi(2) / 2.0 * q;
        qm[(a + 2, a + 2)] = DT * q;
    }
    let mut h = SMatrix::<f64, 2, 4>::zeros();
    h[(0, 0)] = 1.0;
    h[(1, 1)] = 1.0;
    Model {
        f,
        q: qm,
        h,
        r: SMatrix::<f64, 2, 2>::identity() * r,
        p0: SMatrix::<f64, 4, 4>::from_diagonal(&SVector::<f64, 4>::new(1.0, 1.0, 0.25, 0.25)),
    }
}

/// Per-step Monte-Carlo ANEES of the 1-D filter (full state, n = 2).
fn anees_1d(filter: &Model<2, 1>) -> Vec<f64> {
    let truth = cv_1d(0.5, 0.04);
    let runs: Vec<Vec<f64>> = (0..RUNS)
        .map(|seed| {
            let (xs, es, ps) = run(&truth, filter, 1000 + seed);
            xs.iter()
                .zip(&es)
                .zip(&ps)
                .map(|((x, e), p)| nees(&(x - e), p).expect("P positive definite"))
                .collect()
        })
        .collect();
    ensemble_average(&runs)
}

/// Per-step Monte-Carlo average NEES of the 2-D filter's position, and each run's
/// time-averaged ANEES, through reckon-eval trajectories.
fn anees_2d(filter: &Model<4, 2>) -> (Vec<f64>, Vec<f64>) {
    let truth_model = cv_2d(0.5, 0.04);
    let mut per_run = Vec::new();
    let runs: Vec<Vec<f64>> = (0..RUNS)
        .map(|seed| {
            let (xs, es, ps) = run(&truth_model, filter, 5000 + seed);
            let stamps: Vec<f64> = (1..=STEPS).map(|k| k as f64 * DT).collect();
            let pose = |v: &SVector<f64, 4>| {
                Isometry3::from_parts(
                    Translation3::new(v[0], v[1], 0.0),
                    UnitQuaternion::identity(),
                )
            };
            let truth = Trajectory::new(stamps.clone(), xs.iter().map(pose).collect()).unwrap();
            let mut est = Trajectory::new(stamps, es.iter().map(pose).collect()).unwrap();
            est.pose_covariance = Some(
                ps.iter()
                    .map(|p| {
                        let mut c = Matrix6::identity();
                        c.fixed_view_mut::<2, 2>(0, 0)
                            .copy_from(&p.fixed_view::<2, 2>(0, 0));
                        reckon_eval::PositionYawCovariance::from_pose6(&c)
                    })
                    .collect(),
            );
            let s = nees_series(&est, &truth, NeesState::Xy).unwrap();
            assert_eq!(s.skipped, 0);
            per_run.push(anees(&est, &truth, NeesState::Xy).unwrap());
            s.values
        })
        .collect();
    (ensemble_average(&runs), per_run)
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn fraction(v: &[f64], pred: impl Fn(f64) -> bool) -> f64 {
    v.iter().filter(|&&x| pred(x)).count() as f64 / v.len() as f64
}

#[test]
fn exact_model_1d_anees_inside_the_band() {
    let (lo, hi) = average_nees_bounds(0.95, 2, RUNS as usize);
    let a = anees_1d(&cv_1d(0.5, 0.04));
    // The mean over steps of the run averages = the mean over runs of the time averages.
    let anees = mean(&a);
    assert!(
        lo <= anees && anees <= hi,
        "ANEES {anees} outside [{lo}, {hi}]"
    );
    let inside = fraction(&a, |x| lo <= x && x <= hi);
    assert!(inside >= 0.9, "only {inside} of steps inside [{lo}, {hi}]");
}

#[test]
fn understated_noise_1d_anees_above_the_band() {
    let (_, hi) = average_nees_bounds(0.95, 2, RUNS as usize);
    let a = anees_1d(&cv_1d(0.05, 0.004));
    let anees = mean(&a);
    assert!(anees > hi, "ANEES {anees} not above {hi}");
    let above = fraction(&a, |x| x > hi);
    assert!(above >= 0.9, "only {above} of steps above {hi}");
}

#[test]
fn exact_model_2d_position_anees_inside_the_band() {
    let (lo, hi) = average_nees_bounds(0.95, NeesState::Xy.dof(), RUNS as usize);
    let (a, per_run) = anees_2d(&cv_2d(0.5, 0.04));
    let anees = mean(&per_run);
    assert!(
        lo <= anees && anees <= hi,
        "ANEES {anees} outside [{lo}, {hi}]"
    );
    let inside = fraction(&a, |x| lo <= x && x <= hi);
    assert!(inside >= 0.9, "only {inside} of steps inside [{lo}, {hi}]");
}

#[test]
fn understated_noise_2d_position_anees_above_the_band() {
    let (_, hi) = average_nees_bounds(0.95, NeesState::Xy.dof(), RUNS as usize);
    let (a, per_run) = anees_2d(&cv_2d(0.05, 0.004));
    let anees = mean(&per_run);
    assert!(anees > hi, "ANEES {anees} not above {hi}");
    assert!(fraction(&a, |x| x > hi) >= 0.9);
}
