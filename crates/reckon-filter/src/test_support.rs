//! Helpers shared by the unit tests of the kernels: random test matrices, errors, and running
//! a [`Kernel`] on a chosen vector backend.

use crate::simd::{Kernel, Lanes};
use crate::state::StateCovariance;

/// `M·Mᵀ + ridge·I` for M from 225 numbers, made exactly symmetric (as the filters keep P).
pub(crate) fn random_psd(a: &[f64], ridge: f64) -> StateCovariance {
    let m = StateCovariance::from_column_slice(a);
    let p = m * m.transpose() + StateCovariance::identity() * ridge;
    (p + p.transpose()) * 0.5
}

/// Largest entry difference relative to the largest entry of `b`.
pub(crate) fn rel_err(a: &StateCovariance, b: &StateCovariance) -> f64 {
    (a - b).abs().max() / b.abs().max().max(1e-300)
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Backend {
    Scalar,
    Avx2,
    Avx512,
}

/// The backends this CPU has.
pub(crate) fn backends() -> Vec<Backend> {
    let mut out = vec![Backend::Scalar];
    #[cfg(target_arch = "x86_64")]
    {
        if crate::simd::Avx2::new().is_some() {
            out.push(Backend::Avx2);
        }
        if crate::simd::Avx512::new().is_some() {
            out.push(Backend::Avx512);
        }
    }
    out
}

/// Runs `k` on backend `be` (one of [`backends`]).
pub(crate) fn run_on<K: Kernel>(be: Backend, k: K) -> K::Output {
    match be {
        Backend::Scalar => crate::simd::Scalar.run(k),
        #[cfg(target_arch = "x86_64")]
        Backend::Avx2 => crate::simd::Avx2::new()
            .expect("listed by backends()")
            .run(k),
        #[cfg(target_arch = "x86_64")]
        Backend::Avx512 => crate::simd::Avx512::new()
            .expect("listed by backends()")
            .run(k),
        #[cfg(not(target_arch = "x86_64"))]
        _ => unreachable!("not listed by backends()"),
    }
}
