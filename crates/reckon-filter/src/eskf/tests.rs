//! Property tests (Jacobians vs central finite differences of `x ⊞ δx`, P symmetric PSD) and
//! closed-form cases of the ESKF core.

use nalgebra::{SMatrix, SVector, Vector2, Vector3};
use proptest::prelude::*;
use reckon_core::rotation::quat_from_rpy;

use super::filter::*;
use super::measure::{self, WheelReading};
use super::state::*;

const EPS: f64 = 1e-6;

fn noise(zero: bool) -> ProcessNoise {
    let z = if zero { 0.0 } else { 1.0 };
    ProcessNoise {
        gyro_noise_density: 1.2e-4 * z,
        accel_noise_density: 6e-4 * z,
        gyro_random_walk: 3.9e-6 * z,
        accel_random_walk: 2e-5 * z,
        gyro_scale_random_walk: 1e-7 * z,
        wheel_scale_random_walk: 1e-6 * z,
        track_random_walk: 1e-6 * z,
        steer_offset_random_walk: 1e-7 * z,
        steer_gain_random_walk: 1e-7 * z,
        sideslip_random_walk: 1e-6 * z,
    }
}

#[derive(Debug, Clone)]
struct Case {
    x: NominalState,
    gyro: Vector3<f64>,
    accel: Vector3<f64>,
    reading: WheelReading,
}

/// An inertial filter at `c`'s state with every calibration state on and the random PSD
/// covariance `P = A Aᵀ` (`a`: A's entries, column-major), and that P.
fn inertial_with_random_p(c: &Case, a: Vec<f64>) -> (Eskf, ErrCov) {
    let a = ErrCov::from_iterator(a);
    let p0 = a * a.transpose();
    let f = Eskf::new(
        c.x.clone(),
        p0,
        noise(false),
        geo(),
        Propagation::Inertial,
        CalibrationMask::all(),
    );
    (f, p0)
}

fn arb_case() -> impl Strategy<Value = Case> {
    (
        proptest::collection::vec(-1.0f64..1.0, 22),
        proptest::collection::vec(-1.0f64..1.0, 6),
        proptest::collection::vec(-1.0f64..1.0, 6),
    )
        .prop_map(|(a, b, c)| {
            let mut x = NominalState::new(2.0);
            x.p_in_world = Vector3::new(a[0], a[1], a[2]) * 10.0;
            x.v_in_world = Vector3::new(a[3], a[4], a[5]) * 2.0;
            x.world_from_base = quat_from_rpy(a[6] * 0.5, a[7] * 0.5, a[8] * 3.0);
            x.gyro_bias = Vector3::new(a[9], a[10], a[11]) * 1e-2;
            x.accel_bias = Vector3::new(a[12], a[13], a[14]) * 0.1;
            x.gyro_z_scale = a[15] * 0.02;
            x.wheel_scale_left = 1.0 + a[16] * 0.03;
            x.wheel_scale_right = 1.0 + a[17] * 0.03;
            x.track_m = 2.0 + a[18] * 0.1;
            x.steer_offset_rad = a[19] * 0.01;
            x.steer_gain = 1.0 + a[20] * 0.05;
            x.sideslip_coeff = a[21] * 0.02;
            Case {
                x,
                gyro: Vector3::new(b[0], b[1], b[2]) * 0.5,
                accel: Vector3::new(b[3], b[4], 9.8 + b[5]),
                reading: WheelReading::Encoders {
                    rear_left: 5.0 + 3.0 * c[0],
                    rear_right: 5.0 + 3.0 * c[1],
                    front_left: Some(5.0 + c[2]),
                    front_right: Some(5.0 + c[3]),
                    steer: Some(0.4 * c[4]),
                },
            }
        })
}

fn geo() -> Geometry {
    Geometry {
        wheel_radius_m: 0.26,
        track_m: 1.99,
        wheelbase_m: 2.8,
    }
}

fn unit(i: usize, s: f64) -> ErrVec {
    let mut e = ErrVec::zeros();
    e[i] = s;
    e
}

/// Central-difference Jacobian of `f` at `x` on the error state.
fn fd_jacobian<const M: usize>(
    x: &NominalState,
    f: impl Fn(&NominalState) -> SVector<f64, M>,
) -> SMatrix<f64, M, N> {
    let mut j = SMatrix::<f64, M, N>::zeros();
    for i in 0..N {
        let d = (f(&x.plus(&unit(i, EPS))) - f(&x.plus(&unit(i, -EPS)))) / (2.0 * EPS);
        j.set_column(i, &d);
    }
    j
}

fn assert_close<const M: usize>(a: &SMatrix<f64, M, N>, b: &SMatrix<f64, M, N>, tol: f64) {
    let err = (a - b).abs().max();
    assert!(
        err < tol,
        "max |analytic − fd| = {err:e}\nanalytic {a}\nfd {b}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn gnss_and_zero_velocity_jacobians(c in arb_case()) {
        let z = Vector3::new(1.0, 2.0, 3.0);
        let m = measure::gnss_position(&c.x, &z, &Vector3::repeat(1.0));
        assert_close(&m.h, &fd_jacobian(&c.x, |x| measure::gnss_position(x, &z, &Vector3::repeat(1.0)).r), 1e-7);
        let m = measure::zero_velocity(&c.x, 1.0);
        assert_close(&m.h, &fd_jacobian(&c.x, |x| measure::zero_velocity(x, 1.0).r), 1e-7);
    }

    #[test]
    fn roll_pitch_jacobian(c in arb_case()) {
        let z = Vector2::new(0.05, -0.02);
        let m = measure::roll_pitch(&c.x, &z, &Vector2::repeat(1.0));
        assert_close(&m.h, &fd_jacobian(&c.x, |x| measure::roll_pitch(x, &z, &Vector2::repeat(1.0)).r), 1e-6);
    }

    #[test]
    fn body_velocity_and_wheel_jacobians(c in arb_case()) {
        let g = geo();
        for reading in [c.reading, WheelReading::Twist { vx: 1.7, wz: 0.3 }] {
            let (_, ju) = measure::wheel_speed(&c.x, &g, &reading);
            let fd = fd_jacobian(&c.x, |x| SVector::<f64, 1>::new(measure::wheel_speed(x, &g, &reading).0));
            assert_close(&SMatrix::<f64, 1, N>::from(ju.transpose()), &fd, 1e-7);
            for k in 0..2 {
                if let Some((_, jw)) = measure::wheel_yaw_rates(&c.x, &g, &reading)[k] {
                    let fd = fd_jacobian(&c.x, |x| SVector::<f64, 1>::new(measure::wheel_yaw_rates(x, &g, &reading)[k].unwrap().0));
                    assert_close(&SMatrix::<f64, 1, N>::from(jw.transpose()), &fd, 1e-6);
                }
            }
            let f = |x: &NominalState| measure::body_velocity(x, &g, 1.3, c.gyro.z, &Vector3::repeat(1.0));
            assert_close(&f(&c.x).h, &fd_jacobian(&c.x, |x| f(x).r), 1e-6);
            let yc = |x: &NominalState| {
                let (u, ju) = measure::wheel_speed(x, &g, &reading);
                measure::wheel_yaw_constraint(x, &g, 0.2, u, &ju, c.gyro.z, 1.0)
            };
            assert_close(&yc(&c.x).h, &fd_jacobian(&c.x, |x| yc(x).r), 1e-6);
            let y = |x: &NominalState| {
                let (w, jw) = measure::wheel_yaw_rates(x, &g, &reading)[0].unwrap();
                measure::yaw_rate_consistency(x, c.gyro.z, w, &jw, 1.0)
            };
            assert_close(&y(&c.x).h, &fd_jacobian(&c.x, |x| y(x).r), 1e-6);
        }
        let m = measure::zero_rate(&c.x, &c.gyro, 1.0);
        assert_close(&m.h, &fd_jacobian(&c.x, |x| measure::zero_rate(x, &c.gyro, 1.0).r), 1e-7);
    }

    /// F of the inertial propagation against finite differences: with `P = δx δxᵀ` and no
    /// process noise, one step gives `P' = (Fδx)(Fδx)ᵀ`; compare with the propagated
    /// difference `prop(x ⊞ δx) ⊟ prop(x)`.
    #[test]
    fn inertial_transition_matches_finite_differences(c in arb_case(), dir in proptest::collection::vec(-1.0f64..1.0, 22)) {
        let dt = 0.01;
        let dx = ErrVec::from_iterator(dir) * 1e-6;
        let mk = |x: NominalState, p: ErrCov| Eskf::new(x, p, noise(true), geo(), Propagation::Inertial, CalibrationMask::all());
        let mut a = mk(c.x.clone(), dx * dx.transpose());
        let mut b = mk(c.x.plus(&dx), ErrCov::zeros());
        a.propagate_inertial(&c.gyro, &c.accel, dt);
        b.propagate_inertial(&c.gyro, &c.accel, dt);
        let d = b.x.minus(&a.x);
        let expected = d * d.transpose();
        let err = (a.p - expected).abs().max() / d.norm_squared();
        prop_assert!(err < 1e-4, "relative error {err:e}");
    }

    #[test]
    fn planar_transition_matches_finite_differences(c in arb_case(), dir in proptest::collection::vec(-1.0f64..1.0, 22)) {
        let dt = 0.01;
        let g = geo();
        let mut x0 = c.x.clone();
        x0.world_from_base = quat_from_rpy(0.0, 0.0, 1.1);
        x0.p_in_world.z = 0.0;
        let mk = |x: NominalState, p: ErrCov| Eskf::new(x, p, noise(true), g, Propagation::Planar, CalibrationMask::all());
        // Restrict the direction to the planar active states.
        let probe = mk(x0.clone(), ErrCov::identity());
        let mut dx = ErrVec::from_iterator(dir) * 1e-6;
        for i in 0..N { if !probe.is_active(i) { dx[i] = 0.0; } }
        let step = |f: &mut Eskf| {
            let (u, ju) = measure::wheel_speed(&f.x, &g, &c.reading);
            let (w, jw) = measure::gyro_yaw_rate(&f.x, c.gyro.z);
            let (vl, jl) = measure::sideslip(&f.x, u, &ju, w, &jw);
            let input = PlanarInput { speed: u, speed_jac: ju, lateral_speed: vl, lateral_jac: jl,
                speed_psd: 0.0, lateral_psd: 0.0, yaw_rate: w, yaw_rate_jac: jw, yaw_rate_psd: 0.0 };
            f.propagate_planar(&input, dt);
        };
        let mut a = mk(x0.clone(), dx * dx.transpose());
        let mut b = mk(x0.plus(&dx), ErrCov::zeros());
        step(&mut a);
        step(&mut b);
        let d = b.x.minus(&a.x);
        let mut d_active = d;
        for i in 0..N { if !probe.is_active(i) { d_active[i] = 0.0; } }
        let expected = d_active * d_active.transpose();
        let err = (a.p - expected).abs().max() / d_active.norm_squared();
        prop_assert!(err < 1e-4, "relative error {err:e}");
    }

    /// The block-structured inertial propagation equals the dense `Φ P Φᵀ + Q_d` (Φ from
    /// [`InertialTransition::matrix`], a plain 22×22 triple product) to 1e-9 relative, on a
    /// random PSD `P = A Aᵀ`; the generic sparse path agrees with it too.
    #[test]
    fn fast_propagation_equals_dense_triple_product(
        c in arb_case(),
        a in proptest::collection::vec(-1.0f64..1.0, N * N),
        dt in 1e-3f64..0.1,
    ) {
        let (mut f, p_before) = inertial_with_random_p(&c, a);
        let t = f.inertial_transition(&c.gyro, &c.accel, dt);
        let phi = t.matrix();
        let q = ErrCov::from_diagonal(&f.inertial_process_noise(dt));
        let expected = phi * p_before * phi.transpose() + q;
        let scale = expected.abs().max();
        let mut g = f.clone();
        f.propagate_inertial(&c.gyro, &c.accel, dt);
        let err = (f.p - expected).abs().max() / scale;
        prop_assert!(err < 1e-9, "block path: relative error {err:e}");
        prop_assert!(f.p == f.p.transpose());
        g.apply_transition(&t.rows());
        let err = (g.p + q - expected).abs().max() / scale;
        prop_assert!(err < 1e-9, "sparse path: relative error {err:e}");
        prop_assert!(g.p == g.p.transpose());
        prop_assert!(f.min_eigenvalue() > -1e-12 * f.p.trace());
    }

    /// At a standstill the position is held: `p` bit for bit, `δp' = δp` (the position rows
    /// of Φ are the identity), so `P_pp` keeps its bits; the rest is the dense
    /// `Φ P Φᵀ + Q_d` with that Φ (the moving transition with its position rows reset), and
    /// velocity and attitude propagate exactly as when moving.
    #[test]
    fn issue16_propagation_at_rest_holds_the_position(
        c in arb_case(),
        a in proptest::collection::vec(-1.0f64..1.0, N * N),
        dt in 1e-3f64..0.1,
    ) {
        let (mut f, p0) = inertial_with_random_p(&c, a);
        let mut moving = f.clone();
        let t = f.inertial_transition(&c.gyro, &c.accel, dt);
        let mut phi = t.matrix();
        for i in 0..3 {
            for j in 0..N {
                phi[(idx::P + i, j)] = if j == idx::P + i { 1.0 } else { 0.0 };
            }
        }
        let q = ErrCov::from_diagonal(&f.inertial_process_noise(dt));
        let expected = phi * p0 * phi.transpose() + q;
        f.propagate_inertial_at_rest(&c.gyro, &c.accel, dt);
        moving.propagate_inertial(&c.gyro, &c.accel, dt);
        prop_assert_eq!(f.x.p_in_world, c.x.p_in_world);
        prop_assert_eq!(f.x.v_in_world, moving.x.v_in_world);
        prop_assert_eq!(f.x.world_from_base, moving.x.world_from_base);
        let pp = |m: &ErrCov| m.fixed_view::<3, 3>(idx::P, idx::P).into_owned();
        prop_assert_eq!(pp(&f.p), pp(&p0));
        let err = (f.p - expected).abs().max() / expected.abs().max();
        prop_assert!(err < 1e-9, "relative error {err:e}");
        prop_assert!(f.p == f.p.transpose());
    }

    /// P stays exactly symmetric and PSD through random propagations and updates.
    #[test]
    fn covariance_stays_symmetric_psd(c in arb_case(), steps in proptest::collection::vec((0u8..5, -1.0f64..1.0), 1..40)) {
        let gate = Gate { inflate_above: 10.83, reject_above: 400.0 };
        let mut p0 = ErrCov::identity() * 1e-2;
        p0[(0, 0)] = 4.0;
        let mut f = Eskf::new(c.x.clone(), p0, noise(false), geo(), Propagation::Inertial, CalibrationMask::all());
        for (kind, v) in steps {
            match kind {
                0 => f.propagate_inertial(&(c.gyro * v), &c.accel, 0.01),
                1 => { f.correct(&measure::gnss_position(&f.x.clone(), &Vector3::new(v, 2.0 * v, 0.0), &Vector3::repeat(1e-4)), gate); }
                2 => {
                    let (u, ju) = measure::wheel_speed(&f.x, &geo(), &c.reading);
                    let _ = (u, ju);
                    f.correct(&measure::body_velocity(&f.x.clone(), &geo(), 1.5 * v, 0.1, &Vector3::new(1e-4, 1e-4, 1e-4)), gate);
                }
                3 => { f.correct(&measure::roll_pitch(&f.x.clone(), &Vector2::new(0.1 * v, 0.0), &Vector2::repeat(1e-6)), gate); }
                _ => {
                    let (w, jw) = measure::wheel_yaw_rates(&f.x, &geo(), &c.reading)[1].unwrap();
                    f.correct(&measure::yaw_rate_consistency(&f.x.clone(), v, w, &jw, 1e-6), gate);
                }
            }
            prop_assert!(f.p == f.p.transpose());
            // Round-off bound relative to the trace. (The updates are gated as the node gates
            // them: an open gate with innovations of 10³σ makes the injected attitude error
            // radians, far outside the linearisation, and round-off then reaches 1e-7.)
            let scale = f.p.trace();
            prop_assert!(f.min_eigenvalue() > -1e-12 * scale, "min eig {} trace {}", f.min_eigenvalue(), scale);
        }
    }

    /// The reset Jacobian G = I − [½δθ̂]× is the derivative of the post-injection error
    /// w.r.t. the pre-injection error, to first order in δθ̂ (Solà 2017 §7.2).
    #[test]
    fn reset_jacobian_matches_finite_differences(a in -1.0f64..1.0, b in -1.0f64..1.0, cc in -1.0f64..1.0) {
        let x = NominalState::new(2.0);
        let dth_hat = Vector3::new(a, b, cc) * 1e-2;
        let mut inj = ErrVec::zeros();
        inj.fixed_rows_mut::<3>(idx::TH).copy_from(&dth_hat);
        let x_plus = x.plus(&inj);
        let g = reset_jacobian(&dth_hat);
        let mut fd = nalgebra::Matrix3::zeros();
        for i in 0..3 {
            let mut e = inj;
            e[idx::TH + i] += EPS;
            let mut em = inj;
            em[idx::TH + i] -= EPS;
            let d = (x.plus(&e).minus(&x_plus) - x.plus(&em).minus(&x_plus)) / (2.0 * EPS);
            fd.set_column(i, &d.fixed_rows::<3>(idx::TH));
        }
        // Exact derivative is J_r⁻¹-like; G matches it up to O(|δθ̂|²) = 1e-4.
        prop_assert!((fd - g).abs().max() < 1e-4, "{fd} vs {g}");
    }
}

#[test]
fn gnss_update_matches_scalar_kalman_closed_form() {
    let mut p0 = ErrCov::identity() * 1e-4;
    p0[(0, 0)] = 0.25;
    p0[(1, 1)] = 0.25;
    let x = NominalState::new(2.0);
    let mut f = Eskf::new(
        x,
        p0,
        noise(false),
        geo(),
        Propagation::Planar,
        CalibrationMask::default(),
    );
    let r = 0.04;
    let z = Vector2::new(1.0, -0.5);
    let o = f.correct(
        &measure::gnss_position_2d(&f.x.clone(), &z, &Vector2::repeat(r)),
        Gate::OPEN,
    );
    // Independent axes: gain σ²/(σ²+r), posterior σ²r/(σ²+r), NIS Σ z²/(σ²+r).
    let k = 0.25 / (0.25 + r);
    assert!((f.x.p_in_world.x - k * 1.0).abs() < 1e-12);
    assert!((f.x.p_in_world.y + k * 0.5).abs() < 1e-12);
    assert!((f.p[(0, 0)] - 0.25 * r / (0.25 + r)).abs() < 1e-12);
    let nis = (1.0 + 0.25) / (0.25 + r);
    assert!((o.nis().unwrap() - nis).abs() < 1e-12);
}

/// Straight planar drive at speed u for T seconds: p_x = k·u·T and
/// σ²_x = σ²_x0 + q_u·T + (u·T)²·σ²_k (scale uncertainty, no random walk), σ²_y grows with
/// the lateral PSD and the heading variance.
#[test]
fn planar_straight_drive_covariance_closed_form() {
    let g = geo();
    let mut p0 = ErrCov::zeros();
    p0[(0, 0)] = 1e-4;
    p0[(1, 1)] = 1e-4;
    p0[(idx::KL, idx::KL)] = 1e-4;
    let mut f = Eskf::new(
        NominalState::new(g.track_m),
        p0,
        noise(true),
        g,
        Propagation::Planar,
        CalibrationMask {
            gyro_bias: false,
            gyro_z_scale: false,
            sideslip: false,
            ..CalibrationMask::default()
        },
    );
    let vx = 2.0;
    let reading = WheelReading::Twist { vx, wz: 0.0 };
    let (q_u, q_l) = (1e-4, 4e-4);
    let dt = 0.01;
    for _ in 0..1000 {
        let (u, mut ju) = measure::wheel_speed(&f.x, &g, &reading);
        f.fold_scale_jac(&mut ju);
        let input = PlanarInput {
            speed: u,
            speed_jac: ju,
            lateral_speed: 0.0,
            lateral_jac: ErrVec::zeros(),
            speed_psd: q_u,
            lateral_psd: q_l,
            yaw_rate: 0.0,
            yaw_rate_jac: ErrVec::zeros(),
            yaw_rate_psd: 0.0,
        };
        f.propagate_planar(&input, dt);
    }
    let t = 10.0;
    assert!((f.x.p_in_world.x - vx * t).abs() < 1e-9);
    let expected = 1e-4 + q_u * t + (vx * t).powi(2) * 1e-4;
    assert!(
        (f.p[(0, 0)] - expected).abs() < 1e-9 * expected.max(1.0),
        "{} vs {expected}",
        f.p[(0, 0)]
    );
    assert!((f.p[(1, 1)] - (1e-4 + q_l * t)).abs() < 1e-9);
    assert!((f.p[(0, idx::KL)] - vx * t * 1e-4).abs() < 1e-9);
}

/// At rest with gravity only: v stays 0 and σ²_vz = σ²_v0 + σ_a²T + σ²_ba0 T² + σ_ba,rw² T³/3.
#[test]
fn inertial_rest_vertical_velocity_variance_closed_form() {
    let mut p0 = ErrCov::identity() * 1e-6;
    p0[(idx::BA + 2, idx::BA + 2)] = 1e-4;
    let n = noise(false);
    let mut f = Eskf::new(
        NominalState::new(2.0),
        p0,
        n,
        geo(),
        Propagation::Inertial,
        CalibrationMask::all(),
    );
    let dt = 0.005;
    let steps = 2000;
    for _ in 0..steps {
        f.propagate_inertial(&Vector3::zeros(), &Vector3::new(0.0, 0.0, GRAVITY), dt);
    }
    let t = dt * steps as f64;
    assert!(f.x.v_in_world.norm() < 1e-12);
    let qa = n.accel_noise_density.powi(2);
    let qb = n.accel_random_walk.powi(2);
    // Discrete sums of the same integrals (Σ k² dt³ ≈ T³/3 with O(dt) error).
    let expected = 1e-6 + qa * t + 1e-4 * t * t + qb * t.powi(3) / 3.0;
    let got = f.p[(idx::V + 2, idx::V + 2)];
    assert!(
        (got - expected).abs() / expected < 2e-3,
        "{got} vs {expected}"
    );
}

/// Zero-rate updates at standstill estimate a constant gyro bias and do not move the pose.
#[test]
fn zero_rate_updates_learn_constant_bias() {
    let p0 = ErrCov::identity() * 1e-6;
    let mut p = p0;
    for i in 0..3 {
        p[(idx::BG + i, idx::BG + i)] = 1e-6;
    }
    let mut f = Eskf::new(
        NominalState::new(2.0),
        p,
        noise(false),
        geo(),
        Propagation::Inertial,
        CalibrationMask::all(),
    );
    let bias = Vector3::new(4e-4, -7e-4, 1e-3);
    let var = 1.2e-4f64.powi(2) / 0.01;
    for _ in 0..500 {
        f.propagate_inertial(&bias, &Vector3::new(0.0, 0.0, GRAVITY), 0.01);
        let c = measure::zero_rate(&f.x, &bias, var);
        f.correct(&c, Gate::OPEN);
        let c = measure::zero_velocity(&f.x, 1e-6);
        f.correct(&c, Gate::OPEN);
    }
    assert!((f.x.gyro_bias - bias).norm() < 5e-5, "{:?}", f.x.gyro_bias);
}

/// A rest measures the bias and nothing of the gyro scale (the scale multiplies the true rate,
/// zero at rest). Written with the scale in the prediction, `(1 + s)(ω̄ − b)`, each update's
/// Jacobian on `s` was the noise of the mean, and each pulled `1 + s` towards zero by about
/// `P_s`: a 600 s rest at 10 updates per second moved the scale by −6e-3 (σ 1e-3) on the
/// quay, and the ESKF drifted 0.41 m 30 s into the outage after it against 0.14 m after a
/// 120 s rest. Here 6000 updates of both kinds, readings `b ± a` with `a²` their variance:
/// the scale and its variance stay as they were, and the bias is `b` (the mean of the
/// readings) to the prior's weight.
#[test]
fn issue32_a_long_rest_leaves_the_gyro_scale_where_it_was() {
    let mut p = ErrCov::identity() * 1e-6;
    p[(idx::BG + 2, idx::BG + 2)] = 1e-6;
    p[(idx::SGZ, idx::SGZ)] = 1e-6;
    for planar in [true, false] {
        let mut f = Eskf::new(
            NominalState::new(2.0),
            p,
            noise(false),
            geo(),
            if planar {
                Propagation::Planar
            } else {
                Propagation::Inertial
            },
            CalibrationMask::all(),
        );
        let (b, a) = (-7e-4, 1.2e-4 / 0.1f64.sqrt());
        for k in 0..6000 {
            let z = b + if k % 2 == 0 { a } else { -a };
            if planar {
                let c = measure::zero_yaw_rate(&f.x, z, a * a);
                f.correct(&c, Gate::OPEN);
            } else {
                let c = measure::zero_rate(&f.x, &Vector3::new(0.0, 0.0, z), a * a);
                f.correct(&c, Gate::OPEN);
            }
        }
        assert_eq!(f.x.gyro_z_scale, 0.0, "planar {planar}");
        assert_eq!(f.p[(idx::SGZ, idx::SGZ)], 1e-6, "planar {planar}");
        // information 1/1e-6 + 6000/a² on the bias, the readings' mean b (the last reading
        // b − a pulls by a/(1 + 6000·1e-6/a²)·… at most 2e-8)
        assert!((f.x.gyro_bias.z - b).abs() < 1e-7, "{}", f.x.gyro_bias.z);
    }
}

/// Joseph update with an inflated gate: NIS above the gate is scaled to the gate.
#[test]
fn gate_inflates_and_rejects() {
    let mut p0 = ErrCov::identity() * 1e-4;
    p0[(0, 0)] = 1.0;
    let mk = || {
        Eskf::new(
            NominalState::new(2.0),
            p0,
            noise(false),
            geo(),
            Propagation::Planar,
            CalibrationMask::default(),
        )
    };
    let z = Vector2::new(3.0, 0.0);
    let mut f = mk();
    let c = measure::gnss_position_2d(&f.x.clone(), &z, &Vector2::repeat(1e-4));
    // S_xx = 1 + 1e-4, NIS ≈ 9 / 1.0001 ≈ 9.0: inflate to gate 4 → λ = NIS/4, move = 3/λ·(1/1.0001).
    let o = f.correct(
        &c,
        Gate {
            inflate_above: 4.0,
            reject_above: 100.0,
        },
    );
    assert!(matches!(o, Outcome::Inflated { .. }));
    let nis = 9.0 / (1.0 + 1e-4);
    let lambda = nis / 4.0;
    assert!((f.x.p_in_world.x - 3.0 / (1.0 + 1e-4) / lambda).abs() < 1e-9);
    let mut f = mk();
    let o = f.correct(
        &c,
        Gate {
            inflate_above: 4.0,
            reject_above: 5.0,
        },
    );
    assert!(matches!(o, Outcome::Rejected { .. }));
    assert_eq!(f.x.p_in_world.x, 0.0);
}

/// The command-line names of the IMU profiles and wheel sources are the TOML's (serde's
/// kebab-case) names, and parse back in any case.
#[test]
fn issue16_profile_and_wheel_source_names_match_the_toml() {
    use super::config::{ImuProfile, WheelSource};
    #[derive(serde::Deserialize)]
    struct P {
        p: ImuProfile,
    }
    #[derive(serde::Deserialize)]
    struct W {
        w: WheelSource,
    }
    for (v, n) in ImuProfile::NAMED {
        let back: P = toml::from_str(&format!("p = \"{n}\"")).expect(n);
        assert_eq!(back.p, v);
        assert_eq!(v.to_string(), n);
        assert_eq!(n.to_ascii_uppercase().parse::<ImuProfile>(), Ok(v));
    }
    for (v, n) in WheelSource::NAMED {
        let back: W = toml::from_str(&format!("w = \"{n}\"")).expect(n);
        assert_eq!(back.w, v);
        assert_eq!(v.to_string(), n);
        assert_eq!(format!(" {n} ").parse::<WheelSource>(), Ok(v));
    }
    let e = "gold".parse::<ImuProfile>().unwrap_err();
    assert!(e.contains("'gold'") && e.contains("industrial"), "{e}");
}
