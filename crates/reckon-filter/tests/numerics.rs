//! Numerics over a 24-hour synthetic replay (z and vz never observed): P stays exactly
//! symmetric and positive definite (Cholesky succeeds), nothing goes NaN, for both filters.
//!
//! The full-rate stream (100 Hz per sensor) is 17.3 M measurements; to keep this test fast in
//! the debug test profile it runs the same 24 simulated hours at a coarser measurement spacing
//! (EKF 0.4 s, UKF 1.6 s between measurements). Q is a rate (scaled by Δt), so the
//! unobserved-state covariance growth is the same as at full rate. `reckon bench` runs the
//! full-rate stream.

use reckon_filter::FilterConfig;
use reckon_filter::ekf::Ekf;
use reckon_filter::filter::Filter;
use reckon_filter::model::ProcessNoise;
use reckon_filter::state::*;
use reckon_filter::synthetic::{SyntheticStream, initialize_from};
use reckon_filter::ukf::{Ukf, UkfParams};

fn check_pd(p: &StateCovariance, when: f64, what: &str) {
    assert!(
        p.iter().all(|v| v.is_finite()),
        "{what}: non-finite P at t = {when} s"
    );
    assert_eq!(*p, p.transpose(), "{what}: P not symmetric at t = {when} s");
    assert!(
        p.cholesky().is_some(),
        "{what}: P not positive definite at t = {when} s"
    );
}

fn replay<F: Filter>(mut f: F, step_s: f64, what: &str) -> F {
    let mut s = SyntheticStream::new(step_s);
    let (_, m) = s.next_measurement();
    let (x, p) = initialize_from(m, f.state(), f.covariance());
    f.reset_to(x, p);
    let duration = 24.0 * 3600.0;
    let n = (duration / step_s) as u64;
    let per_hour = (3600.0 / step_s) as u64;
    for k in 1..=n {
        let (_, m) = s.next_measurement();
        f.predict(step_s, None);
        f.correct(m);
        if k % per_hour == 0 {
            check_pd(f.covariance(), k as f64 * step_s, what);
            assert!(f.state().iter().all(|v| v.is_finite()), "{what}: state NaN");
        }
    }
    // the observed states stay near the truth of the stream (vy = 0, roll/pitch small)
    let x = f.state();
    assert!(
        x[VY].abs() < 0.2 && x[ROLL].abs() < 0.2 && x[PITCH].abs() < 0.2,
        "{what}: {x}"
    );
    // z's variance grows as ∫∫ q_vz: at least q_vz·t³/3 ≈ 8.6e12 after 24 h
    let pz = f.covariance()[(Z, Z)];
    assert!(
        pz > 0.04 * 86400f64.powi(3) / 3.0 * 0.5,
        "{what}: P_zz = {pz}"
    );
    f
}

fn setup() -> (StateVector, StateCovariance, ProcessNoise) {
    let c = FilterConfig::default();
    (
        StateVector::zeros(),
        c.initial_estimate_covariance,
        ProcessNoise::new(c.process_noise_covariance, false),
    )
}

#[test]
fn ekf_24h_keeps_covariance_positive_definite() {
    let (x, p, q) = setup();
    let f = replay(Ekf::new(x, p, q), 0.4, "EKF");
    assert_eq!(f.repairs(), 0, "EKF needed covariance repairs");
}

#[test]
fn ukf_24h_keeps_covariance_positive_definite() {
    let (x, p, q) = setup();
    let f = replay(Ukf::new(x, p, q, UkfParams::default()), 1.6, "UKF");
    eprintln!("UKF covariance repairs over 24 h: {}", f.repairs());
}
