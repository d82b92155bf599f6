//! Hot kernels over column-major 15×15 covariances, written as plain loops over 16-lane padded
//! columns so the compiler vectorises them, and run as `Kernel`s by `crate::simd::dispatch`
//! (compiled for the baseline target, with AVX2+FMA and with AVX-512F+FMA, the best picked at
//! run time; the scalar arithmetic is the backend's `Lanes::A`). Same arithmetic as the nalgebra
//! reference code in [`crate::model`], [`crate::ekf`] and [`crate::ukf`] (tests compare them),
//! up to rounding: the SIMD builds contract `a·b + c` into one FMA. The covariance propagation
//! `J·P·Jᵀ` (EKF and UKF) and the EKF update run on explicit vectors instead (`ekf_kernels`).
//!
//! Layout: a covariance is loaded as 15 columns of 16 lanes; lane 15 of column c holds the
//! neighbouring entry `P[0, c+1]` (a plain over-read of the contiguous storage, 0 for the last
//! column). It is carried along, never read as a result, and overwritten again on store
//! (`store_all` writes the columns in order, so each column's lane 15 is replaced by the
//! next column's lane 0).
//!
//! - `ldl_lower`: the `L·D·Lᵀ` factorisation of the innovation covariance S, shared with the
//!   EKF update.
//! - `correct_ukf`: rl's UKF update for a selection H (see the function), compiled for each
//!   size of the measured set.
//! - `ukf_factor`: the Cholesky factor and Schur complement of the UKF predict (see
//!   [`crate::ukf`]).

use core::mem::MaybeUninit;

use crate::simd::{Arith, Kernel, Lanes, dispatch};
use crate::state::{STATE_SIZE, StateCovariance, StateVector, is_angle};

const N: usize = STATE_SIZE;
/// Column length padded to 16 (two AVX-512 or four AVX2 vectors, no scalar tail).
const PAD: usize = 16;
pub(crate) type Col = [f64; PAD];
pub(crate) type Cols = [Col; N];

#[inline(always)]
fn axpy<A: Arith>(dst: &mut Col, src: &Col, a: f64) {
    for r in 0..PAD {
        dst[r] = A::fma(a, src[r], dst[r]);
    }
}

#[inline(always)]
fn scale(dst: &mut Col, a: f64) {
    for v in dst.iter_mut() {
        *v *= a;
    }
}

/// The 15 columns of a column-major 15×15 slice as padded columns (lane 15: see module docs).
/// (Built in place: a `core::array::from_fn` closure is compiled without the backend's
/// instructions, and each column became a call.)
#[inline(always)]
fn load_all(s: &[f64]) -> Cols {
    let mut out = [MaybeUninit::<Col>::uninit(); N];
    for (j, slot) in out.iter_mut().enumerate() {
        let n = if j < N - 1 { PAD } else { N };
        let mut c = [0.0; PAD];
        c[..n].copy_from_slice(&s[j * N..j * N + n]);
        slot.write(c);
    }
    // SAFETY: `MaybeUninit<T>` has the layout of `T`, and the loop above wrote all N columns.
    unsafe { out.as_ptr().cast::<Cols>().read() }
}

/// Column `j` of a column-major 15×15 slice as a padded column (lane 15 as [`load_all`]).
#[inline(always)]
fn load_col(s: &[f64], j: usize) -> Col {
    let mut c = [0.0; PAD];
    if j < N - 1 {
        c.copy_from_slice(&s[j * N..j * N + PAD]);
    } else {
        c[..N].copy_from_slice(&s[j * N..]);
    }
    c
}

/// Writes the columns back, in order (each lane 15 is overwritten by the next column).
#[inline(always)]
fn store_all(c: &Cols, s: &mut [f64]) {
    for j in 0..N - 1 {
        s[j * N..j * N + PAD].copy_from_slice(&c[j]);
    }
    s[(N - 1) * N..].copy_from_slice(&c[N - 1][..N]);
}

/// [`store_all`], then the strict upper triangle replaced by the lower one (exact symmetry).
#[inline(always)]
fn store_sym(c: &Cols, s: &mut [f64]) {
    store_all(c, s);
    for j in 1..N {
        for r in 0..j {
            s[j * N + r] = c[r][j];
        }
    }
}

/// Replaces the columns by `(P + Pᵀ)/2` (as [`crate::model::symmetrize`]).
#[inline(always)]
fn average_cols(c: &mut Cols) {
    for j in 1..N {
        for r in 0..j {
            let m = 0.5 * (c[j][r] + c[r][j]);
            c[j][r] = m;
            c[r][j] = m;
        }
    }
}

/// P is exactly symmetric.
pub(crate) fn is_symmetric(p: &StateCovariance) -> bool {
    (1..N).all(|j| (0..j).all(|r| p[(r, j)] == p[(j, r)]))
}

/// Result of [`correct_ukf`] and [`crate::ekf_kernels::correct`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum FastOutcome {
    /// Fused; `clean` when every entry of the new P is finite and every variance positive
    /// (then [`crate::filter::repair_covariance`] would change nothing).
    Accepted {
        clean: bool,
    },
    Rejected(f64),
    /// S was not positive definite: the caller falls back to the explicit-inverse path.
    NotPd,
}

/// `S = L·D·Lᵀ` (L unit lower triangular) of the m×m `S` in place: `l` holds S's lower
/// triangle on entry, L's strict lower triangle and D on its diagonal on return,
/// `inv[a] = 1/D[a]`; false when
/// S is not positive definite. (Against `L·Lᵀ`, the only division per step is the pivot's
/// reciprocal, and no square root sits on the sequential chain.)
#[inline(always)]
pub(crate) fn ldl_lower<A: Arith, const M: usize>(
    l: &mut [[f64; M]; M],
    inv: &mut [f64; M],
) -> bool {
    unrolled!(a < M => {
        if !ldl_row::<A, M>(l, inv, a) {
            return false;
        }
    });
    true
}

/// Row `a` of [`ldl_lower`] (rows before it done); false when its pivot is not positive.
#[inline(always)]
fn ldl_row<A: Arith, const M: usize>(l: &mut [[f64; M]; M], inv: &mut [f64; M], a: usize) -> bool {
    // u[k] = L[a][k]·D[k]
    let mut u = [0.0; M];
    for b in 0..a {
        let mut t = l[a][b];
        for k in 0..b {
            t = A::fma(-u[k], l[b][k], t);
        }
        u[b] = t;
        l[a][b] = t * inv[b];
    }
    let mut d = l[a][a];
    for k in 0..a {
        d = A::fma(-u[k], l[a][k], d);
    }
    if !(d > 0.0) {
        return false;
    }
    l[a][a] = d;
    inv[a] = 1.0 / d;
    true
}

/// `t = L⁻¹·ν` (L unit lower; ν = z − x on `idx`, angles wrapped, also returned in `nu`) and
/// `d² = νᵀS⁻¹ν = Σ tₐ²/Dₐ`.
#[inline(always)]
fn whiten<A: Arith, const M: usize>(
    l: &[[f64; M]; M],
    idx: &[usize],
    z: impl Fn(usize) -> f64,
    x: &StateVector,
    nu: &mut [f64; M],
    t: &mut [f64; M],
) -> f64 {
    let mut d2 = 0.0;
    for a in 0..idx.len() {
        let i = idx[a];
        let mut d = z(a) - x[i];
        if is_angle(i) {
            d = reckon_core::rotation::wrap_angle(d);
        }
        nu[a] = d;
        for k in 0..a {
            d = A::fma(-l[a][k], t[k], d);
        }
        t[a] = d;
        d2 += d * d / l[a][a];
    }
    d2
}

/// Overwrites the first `m` columns `w_k` with `W·L⁻ᵀ`, L unit lower triangular (forward
/// substitution over columns: `w_k ← w_k − Σ_{j<k} L_kj·w_j`).
#[inline(always)]
fn solve_right_lower_t<A: Arith, const M: usize>(w: &mut [Col; M], l: &[[f64; M]; M], m: usize) {
    for k in 1..m {
        let (done, rest) = w.split_at_mut(k);
        let wk = &mut rest[0];
        for (jj, wj) in done.iter().enumerate() {
            axpy::<A>(wk, wj, -l[k][jj]);
        }
    }
}

/// Accumulates the finiteness probe of a column (`v·0` is 0 for finite v, NaN otherwise).
#[inline(always)]
fn probe(chk: &mut Col, col: &Col) {
    for r in 0..PAD {
        chk[r] += col[r] * 0.0;
    }
}

/// The UKF update of [`crate::ukf`] with rl's covariance rule, for a selection H on `idx`
/// (`M = idx.len()`, so every array below is sized for the measured set):
/// `P_xz = P_σ[:, I]`, `P_zz = P_σ[I, I]`, `S = P_zz + R = L·D·Lᵀ`, `K = P_xz·S⁻¹`
/// (forward substitution, scaling, backward substitution on columns), `x += K·ν`,
/// `P −= K·P_zz·Kᵀ`, then made exactly symmetric: the lower triangle mirrored when P was
/// symmetric (`symmetric`; the triangles then differ by rounding only), else `(P + Pᵀ)/2` as
/// rl's reckon port does. `d² = νᵀS⁻¹ν`. `z` and `r` (m×m lower, row-major) are already
/// gathered and repaired. `p_sigma` `None`: the points represent P itself.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn correct_ukf_impl<A: Arith, const M: usize>(
    x: &mut StateVector,
    p: &mut StateCovariance,
    p_sigma: Option<&StateCovariance>,
    idx: &[usize; M],
    z: &[f64; N],
    r: &[[f64; N]; N],
    thr2: f64,
    symmetric: bool,
) -> FastOutcome {
    let sg = p_sigma.unwrap_or(&*p).as_slice();
    let mut w_slots = [MaybeUninit::<Col>::uninit(); M];
    for (slot, &i) in w_slots.iter_mut().zip(idx) {
        slot.write(load_col(sg, i));
    }
    // SAFETY: `MaybeUninit<T>` has the layout of `T`, and the loop above wrote all M columns.
    let mut w = unsafe { w_slots.as_ptr().cast::<[Col; M]>().read() };
    // P_zz (full) and S's lower triangle
    let mut pzz = [[0.0; M]; M];
    let mut l = [[0.0; M]; M];
    for a in 0..M {
        for b in 0..M {
            pzz[a][b] = w[b][idx[a]];
        }
        for b in 0..=a {
            l[a][b] = pzz[a][b] + r[a][b];
        }
    }
    let mut inv = [0.0; M];
    if !ldl_lower::<A, M>(&mut l, &mut inv) {
        return FastOutcome::NotPd;
    }
    let mut nu = [0.0; M];
    let mut t = [0.0; M];
    let d2 = whiten::<A, M>(&l, idx, |a| z[a], x, &mut nu, &mut t);
    if !(d2 < thr2) {
        return FastOutcome::Rejected(d2);
    }
    // forward: V = P_xz·L⁻ᵀ·D⁻¹
    solve_right_lower_t::<A, M>(&mut w, &l, M);
    for k in 0..M {
        scale(&mut w[k], inv[k]);
    }
    // backward: K·L = V → K_k = V_k − Σ_{j>k} L_jk·K_j
    for k in (0..M.saturating_sub(1)).rev() {
        let (head, done) = w.split_at_mut(k + 1);
        let kk = &mut head[k];
        for (off, kj) in done[..M - k - 1].iter().enumerate() {
            axpy::<A>(kk, kj, -l[k + 1 + off][k]);
        }
    }
    let mut xv = [0.0; PAD];
    xv[..N].copy_from_slice(x.as_slice());
    for k in 0..M {
        axpy::<A>(&mut xv, &w[k], nu[k]);
    }
    x.as_mut_slice().copy_from_slice(&xv[..N]);
    // H = K·P_zz (15×m), then P −= H·Kᵀ column by column
    let mut h = [[0.0; PAD]; M];
    for c in 0..M {
        for b in 0..M {
            axpy::<A>(&mut h[c], &w[b], pzz[b][c]);
        }
    }
    let mut cols = load_all(p.as_slice());
    let mut chk = [0.0; PAD];
    let mut diag_ok = true;
    for c in 0..N {
        let mut acc = cols[c];
        for k in 0..M {
            axpy::<A>(&mut acc, &h[k], -w[k][c]);
        }
        probe(&mut chk, &acc);
        diag_ok &= acc[c] > 0.0;
        cols[c] = acc;
    }
    if symmetric {
        // P was symmetric: the two triangles differ by rounding only
        store_sym(&cols, p.as_mut_slice());
    } else {
        average_cols(&mut cols);
        store_all(&cols, p.as_mut_slice());
    }
    FastOutcome::Accepted {
        clean: diag_ok && chk.iter().sum::<f64>() == 0.0,
    }
}

/// [`correct_ukf_impl`] on the best backend for this CPU, compiled for the size of `idx`
/// (1 ≤ m ≤ 15, validated and sorted).
#[allow(clippy::too_many_arguments)]
pub(crate) fn correct_ukf(
    x: &mut StateVector,
    p: &mut StateCovariance,
    p_sigma: Option<&StateCovariance>,
    idx: &[usize],
    z: &[f64; N],
    r: &[[f64; N]; N],
    thr2: f64,
    symmetric: bool,
) -> FastOutcome {
    dispatch(CorrectUkf {
        x,
        p,
        p_sigma,
        idx,
        z,
        r,
        thr2,
        symmetric,
    })
}

/// [`correct_ukf`] as a [`Kernel`].
struct CorrectUkf<'a> {
    x: &'a mut StateVector,
    p: &'a mut StateCovariance,
    p_sigma: Option<&'a StateCovariance>,
    idx: &'a [usize],
    z: &'a [f64; N],
    r: &'a [[f64; N]; N],
    thr2: f64,
    symmetric: bool,
}

impl Kernel for CorrectUkf<'_> {
    type Output = FastOutcome;
    #[inline(always)]
    fn apply<B: Lanes>(self, _: B) -> FastOutcome {
        macro_rules! sized {
            ($($m:literal)*) => {
                match self.idx.len() {
                    $($m => correct_ukf_impl::<B::A, $m>(
                        self.x, self.p, self.p_sigma, self.idx.try_into().unwrap(), self.z,
                        self.r, self.thr2, self.symmetric,
                    ),)*
                    m => panic!("fast::correct_ukf: {m} indices (1 to 15 expected)"),
                }
            };
        }
        sized!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15)
    }
}

/// Number of leading Cholesky columns the UKF propagates point by point (they move the angles).
pub(crate) const UKF_NONLINEAR: usize = 6;

/// Lower Cholesky factor `L` of P (right-looking over padded columns, as `L·D·Lᵀ`). Returns `L`'s first
/// [`UKF_NONLINEAR`] columns (zero above the diagonal) and writes to `schur` the Schur
/// complement `P₂₂ − L₂₁·L₂₁ᵀ` of the leading 6×6 block (`Σ_{i≥6} Lᵢ·Lᵢᵀ`, zero outside
/// rows and columns 6..15, exactly symmetric). `None` when P is not positive definite.
#[inline(always)]
fn ukf_factor_impl<A: Arith>(
    p: &StateCovariance,
    schur: &mut Cols,
) -> Option<[Col; UKF_NONLINEAR]> {
    let mut a = load_all(p.as_slice());
    let mut lc = [[0.0; PAD]; UKF_NONLINEAR];
    for k in 0..N {
        if k == UKF_NONLINEAR {
            *schur = [[0.0; PAD]; N];
            for c in k..N {
                schur[c][k..N].copy_from_slice(&a[c][k..N]);
            }
        }
        // right-looking L·D·Lᵀ on the unscaled columns: one division per step on the
        // sequential chain, the square roots of the 6 kept columns off it
        let d = a[k][k];
        if !(d > 0.0) || d == f64::INFINITY {
            return None;
        }
        let inv = 1.0 / d;
        let (done, rest) = a.split_at_mut(k + 1);
        let ak = &done[k];
        if k < UKF_NONLINEAR {
            let sk = inv.sqrt();
            for r in k..N {
                lc[k][r] = ak[r] * sk;
            }
        }
        for (off, aj) in rest.iter_mut().enumerate() {
            axpy::<A>(aj, ak, -(ak[k + 1 + off] * inv));
        }
    }
    Some(lc)
}

/// [`ukf_factor_impl`] on the best backend for this CPU.
pub(crate) fn ukf_factor(p: &StateCovariance, schur: &mut Cols) -> Option<[Col; UKF_NONLINEAR]> {
    dispatch(UkfFactor(p, schur))
}

/// [`ukf_factor`] as a [`Kernel`].
struct UkfFactor<'a>(&'a StateCovariance, &'a mut Cols);

impl Kernel for UkfFactor<'_> {
    type Output = Option<[Col; UKF_NONLINEAR]>;
    #[inline(always)]
    fn apply<B: Lanes>(self, _: B) -> Self::Output {
        ukf_factor_impl::<B::A>(self.0, self.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::Plain;
    use crate::test_support::{random_psd, rel_err};
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn ukf_factor_equals_cholesky(
            a in proptest::collection::vec(-1.0f64..1.0, 225),
        ) {
            let p = random_psd(&a, 0.05);
            let l = p.cholesky().unwrap().unpack();
            let mut rest = StateCovariance::zeros();
            for i in UKF_NONLINEAR..N {
                rest += l.column(i) * l.column(i).transpose();
            }
            let mut sc = [[7.0; PAD]; N];
            let lc = ukf_factor(&p, &mut sc).unwrap();
            let mut lp = [[0.0; PAD]; N];
            let lcp = ukf_factor_impl::<Plain>(&p, &mut lp).unwrap();
            for cols in [sc, lp] {
                let mut schur = StateCovariance::zeros();
                store_all(&cols, schur.as_mut_slice());
                prop_assert!(rel_err(&schur, &rest) < 1e-10);
            }
            for c in [lc, lcp] {
                for (i, ci) in c.iter().enumerate() {
                    for r in 0..N {
                        prop_assert!((ci[r] - l[(r, i)]).abs() < 1e-10 * l.abs().max());
                    }
                    prop_assert_eq!(ci[N], 0.0);
                }
            }
            // only the lower triangle is read
            let mut up = p;
            up[(0, 14)] = 5.0;
            let mut su = [[0.0; PAD]; N];
            prop_assert_eq!(ukf_factor(&up, &mut su), Some(lc));
            prop_assert_eq!(su, sc);
            // not positive definite
            let mut bad = p;
            bad[(14, 14)] = -1.0;
            prop_assert!(ukf_factor(&bad, &mut su).is_none());
        }
    }
}
