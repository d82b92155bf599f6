//! Hot kernels over raw column-major 15×15 arrays, written as plain loops over 15-element
//! columns so the compiler vectorises them, and compiled twice: for the baseline target and
//! with AVX2+FMA (picked at run time). Same arithmetic as the nalgebra reference code in
//! [`crate::model`] and [`crate::ekf`] (tests compare them), up to FMA rounding.
//!
//! - [`propagate`]: `P ← J·P·Jᵀ` as two passes of "new column i = Σₖ Jᵢₖ·column k" with a
//!   transpose between them (`Z = P·Jᵀ`, then `J·Z = (Zᵀ·Jᵀ)` by symmetry); only the non-zero
//!   blocks of `J − I` are visited.
//! - [`correct`]: the masked update of [`crate::ekf`]: gather the m columns `P·Hᵀ`, Cholesky
//!   of the m×m `S`, forward substitution on 15-element columns (`W = P·Hᵀ·L⁻ᵀ`), `x += W·y`,
//!   `P −= W·Wᵀ` as m·15 column updates.

use crate::model::JacobianBlocks;
use crate::state::{STATE_SIZE, StateCovariance, StateVector, is_angle};

const N: usize = STATE_SIZE;
/// Column length padded to 16 (four AVX2 vectors, no scalar tail); the pad stays 0.
const PAD: usize = 16;
type Col = [f64; PAD];
type Cols = [Col; N];

#[inline(always)]
fn load(p: &StateCovariance) -> Cols {
    let s = p.as_slice();
    let mut c = [[0.0; PAD]; N];
    for j in 0..N {
        c[j][..N].copy_from_slice(&s[j * N..(j + 1) * N]);
    }
    c
}

#[inline(always)]
fn store(c: &Cols, p: &mut StateCovariance) {
    let s = p.as_mut_slice();
    for j in 0..N {
        s[j * N..(j + 1) * N].copy_from_slice(&c[j][..N]);
    }
}

#[inline(always)]
fn add_scaled(dst: &mut Col, src: &Col, a: f64) {
    for r in 0..PAD {
        dst[r] += a * src[r];
    }
}

/// `dst[:, i] = Σₖ J[i, k]·src[:, k]` for the rl Jacobian `J = I + N`.
#[inline(always)]
fn apply_rows(src: &Cols, dst: &mut Cols, j: &JacobianBlocks) {
    *dst = *src;
    for r in 0..3 {
        let d = &mut dst[r];
        for k in 0..3 {
            add_scaled(d, &src[3 + k], j.pos_ang[(r, k)]);
            add_scaled(d, &src[6 + k], j.pos_vel[(r, k)]);
            add_scaled(d, &src[12 + k], j.pos_acc[(r, k)]);
        }
    }
    for a in 0..3 {
        let d = &mut dst[3 + a];
        for k in 0..2 {
            // column ψ of ∂ang/∂ang is zero
            add_scaled(d, &src[3 + k], j.ang_ang[(a, k)]);
        }
        for k in 0..3 {
            let e = j.ang_rate[(a, k)];
            if e != 0.0 {
                add_scaled(d, &src[9 + k], e);
            }
        }
    }
    for v in 0..3 {
        add_scaled(&mut dst[6 + v], &src[12 + v], j.dt);
    }
}

#[inline(always)]
fn transpose(c: &Cols) -> Cols {
    let mut t = [[0.0; PAD]; N];
    for i in 0..N {
        for k in 0..N {
            t[k][i] = c[i][k];
        }
    }
    t
}

#[inline(always)]
fn propagate_impl(p: &mut StateCovariance, j: &JacobianBlocks) {
    let src = load(p);
    let mut z = [[0.0; PAD]; N];
    apply_rows(&src, &mut z, j); // z[:, i] = (P·Jᵀ)[:, i]
    let zt = transpose(&z);
    let mut out = [[0.0; PAD]; N];
    apply_rows(&zt, &mut out, j); // (Zᵀ·Jᵀ) = (J·Z)ᵀ = J·P·Jᵀ
    for i in 0..N {
        for k in (i + 1)..N {
            let m = 0.5 * (out[i][k] + out[k][i]);
            out[i][k] = m;
            out[k][i] = m;
        }
    }
    store(&out, p);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn propagate_avx2(p: &mut StateCovariance, j: &JacobianBlocks) {
    propagate_impl(p, j)
}

#[cfg(target_arch = "x86_64")]
fn has_avx2_fma() -> bool {
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
}

/// `P ← J·P·Jᵀ` (exactly symmetric result).
pub fn propagate(p: &mut StateCovariance, j: &JacobianBlocks) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        // SAFETY: the CPU supports the features the function was compiled for.
        unsafe { propagate_avx2(p, j) };
        return;
    }
    propagate_impl(p, j)
}

/// Result of [`correct`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum FastOutcome {
    Accepted,
    Rejected(f64),
    /// S was not positive definite: the caller falls back to the explicit-inverse path.
    NotPd,
}

/// The EKF update on the index set `idx` (m = idx.len() ≤ 15). `z` and `r` (m×m, row-major)
/// are already gathered and repaired.
#[inline(always)]
fn correct_impl(
    x: &mut StateVector,
    p: &mut StateCovariance,
    idx: &[usize],
    z: &[f64; N],
    r: &[[f64; N]; N],
    thr2: f64,
) -> FastOutcome {
    let m = idx.len();
    // w[k] = P[:, idx[k]] (padded copies; P itself is updated in place at the end)
    let ps = p.as_mut_slice();
    let mut w = [[0.0; PAD]; N];
    for k in 0..m {
        w[k][..N].copy_from_slice(&ps[idx[k] * N..(idx[k] + 1) * N]);
    }
    // S = P_II + R (lower triangle), Cholesky in place
    let mut l = [[0.0; N]; N];
    for a in 0..m {
        for b in 0..=a {
            l[a][b] = w[b][idx[a]] + r[a][b];
        }
    }
    if !cholesky_lower(&mut l, m) {
        return FastOutcome::NotPd;
    }
    // y = L⁻¹·ν
    let mut y = [0.0; N];
    for a in 0..m {
        let i = idx[a];
        let mut d = z[a] - x[i];
        if is_angle(i) {
            d = reckon_core::rotation::wrap_angle(d);
        }
        for k in 0..a {
            d -= l[a][k] * y[k];
        }
        y[a] = d / l[a][a];
    }
    let d2: f64 = y[..m].iter().map(|v| v * v).sum();
    if !(d2 < thr2) {
        return FastOutcome::Rejected(d2);
    }
    // W = P·Hᵀ·L⁻ᵀ: column k = (w_k − Σ_{j<k} L_kj·W_j) / L_kk
    solve_right_lower_t(&mut w, &l, m);
    // x += W·y
    let xs = x.as_mut_slice();
    for k in 0..m {
        for r in 0..N {
            xs[r] += w[k][r] * y[k];
        }
    }
    // P −= W·Wᵀ, column by column, in place
    for c in 0..N {
        let col = &mut ps[c * N..(c + 1) * N];
        for k in 0..m {
            let a = -w[k][c];
            for (d, s) in col.iter_mut().zip(&w[k][..N]) {
                *d += a * s;
            }
        }
    }
    FastOutcome::Accepted
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn correct_avx2(
    x: &mut StateVector,
    p: &mut StateCovariance,
    idx: &[usize],
    z: &[f64; N],
    r: &[[f64; N]; N],
    thr2: f64,
) -> FastOutcome {
    correct_impl(x, p, idx, z, r, thr2)
}

pub(crate) fn correct(
    x: &mut StateVector,
    p: &mut StateCovariance,
    idx: &[usize],
    z: &[f64; N],
    r: &[[f64; N]; N],
    thr2: f64,
) -> FastOutcome {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        // SAFETY: the CPU supports the features the function was compiled for.
        return unsafe { correct_avx2(x, p, idx, z, r, thr2) };
    }
    correct_impl(x, p, idx, z, r, thr2)
}

/// Overwrites the first `m` columns `w_k` with `W·L⁻ᵀ` (forward substitution over columns:
/// `w_k ← (w_k − Σ_{j<k} L_kj·w_j) / L_kk`), `L` lower triangular.
#[inline(always)]
fn solve_right_lower_t(w: &mut [[f64; PAD]; N], l: &[[f64; N]; N], m: usize) {
    for k in 0..m {
        let (done, rest) = w.split_at_mut(k);
        let wk = &mut rest[0];
        for (jj, wj) in done.iter().enumerate() {
            add_scaled(wk, wj, -l[k][jj]);
        }
        let inv = 1.0 / l[k][k];
        for v in wk.iter_mut() {
            *v *= inv;
        }
    }
}

/// Lower Cholesky factor of `S = P_II + R` in place (`l` holds S's lower triangle on entry);
/// false when S is not positive definite.
#[inline(always)]
fn cholesky_lower(l: &mut [[f64; N]; N], m: usize) -> bool {
    for a in 0..m {
        for b in 0..=a {
            let mut s = l[a][b];
            for k in 0..b {
                s -= l[a][k] * l[b][k];
            }
            if a == b {
                if !(s > 0.0) {
                    return false;
                }
                l[a][a] = s.sqrt();
            } else {
                l[a][b] = s / l[b][b];
            }
        }
    }
    true
}

/// The UKF update of [`crate::ukf`] with rl's covariance rule, for a selection H on `idx`:
/// `P_xz = P_σ[:, I]`, `P_zz = P_σ[I, I]`, `S = P_zz + R = L·Lᵀ`, `K = P_xz·S⁻¹` (forward
/// then backward substitution on 15-element columns), `x += K·ν`, `P −= K·P_zz·Kᵀ`
/// (the caller symmetrises). `d² = |L⁻¹ν|²`.
#[inline(always)]
fn correct_ukf_impl(
    x: &mut StateVector,
    p: &mut StateCovariance,
    p_sigma: &StateCovariance,
    idx: &[usize],
    z: &[f64; N],
    r: &[[f64; N]; N],
    thr2: f64,
) -> FastOutcome {
    let m = idx.len();
    let sg = p_sigma.as_slice();
    let mut w = [[0.0; PAD]; N];
    for k in 0..m {
        w[k][..N].copy_from_slice(&sg[idx[k] * N..(idx[k] + 1) * N]);
    }
    // P_zz (full) and S's lower triangle
    let mut pzz = [[0.0; N]; N];
    let mut l = [[0.0; N]; N];
    for a in 0..m {
        for b in 0..m {
            pzz[a][b] = w[b][idx[a]];
        }
        for b in 0..=a {
            l[a][b] = pzz[a][b] + r[a][b];
        }
    }
    if !cholesky_lower(&mut l, m) {
        return FastOutcome::NotPd;
    }
    let mut nu = [0.0; N];
    let mut y = [0.0; N];
    for a in 0..m {
        let i = idx[a];
        let mut d = z[a] - x[i];
        if is_angle(i) {
            d = reckon_core::rotation::wrap_angle(d);
        }
        nu[a] = d;
        for k in 0..a {
            d -= l[a][k] * y[k];
        }
        y[a] = d / l[a][a];
    }
    let d2: f64 = y[..m].iter().map(|v| v * v).sum();
    if !(d2 < thr2) {
        return FastOutcome::Rejected(d2);
    }
    // forward: W = P_xz·L⁻ᵀ
    solve_right_lower_t(&mut w, &l, m);
    // backward: K·L = W → K_k = (W_k − Σ_{j>k} L_jk·K_j) / L_kk
    for k in (0..m).rev() {
        let (head, done) = w.split_at_mut(k + 1);
        let kk = &mut head[k];
        for (off, kj) in done[..m - k - 1].iter().enumerate() {
            add_scaled(kk, kj, -l[k + 1 + off][k]);
        }
        let inv = 1.0 / l[k][k];
        for v in kk.iter_mut() {
            *v *= inv;
        }
    }
    let xs = x.as_mut_slice();
    for k in 0..m {
        for r in 0..N {
            xs[r] += w[k][r] * nu[k];
        }
    }
    // H = K·P_zz (15×m), then P −= H·Kᵀ column by column
    let mut h = [[0.0; PAD]; N];
    for c in 0..m {
        for b in 0..m {
            add_scaled(&mut h[c], &w[b], pzz[b][c]);
        }
    }
    let ps = p.as_mut_slice();
    for c in 0..N {
        let col = &mut ps[c * N..(c + 1) * N];
        for k in 0..m {
            let a = -w[k][c];
            for (d, s) in col.iter_mut().zip(&h[k][..N]) {
                *d += a * s;
            }
        }
    }
    FastOutcome::Accepted
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn correct_ukf_avx2(
    x: &mut StateVector,
    p: &mut StateCovariance,
    p_sigma: &StateCovariance,
    idx: &[usize],
    z: &[f64; N],
    r: &[[f64; N]; N],
    thr2: f64,
) -> FastOutcome {
    correct_ukf_impl(x, p, p_sigma, idx, z, r, thr2)
}

/// [`correct_ukf_impl`], dispatched to the AVX2+FMA build where the CPU has it.
pub(crate) fn correct_ukf(
    x: &mut StateVector,
    p: &mut StateCovariance,
    p_sigma: &StateCovariance,
    idx: &[usize],
    z: &[f64; N],
    r: &[[f64; N]; N],
    thr2: f64,
) -> FastOutcome {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        // SAFETY: the CPU supports the features the function was compiled for.
        return unsafe { correct_ukf_avx2(x, p, p_sigma, idx, z, r, thr2) };
    }
    correct_ukf_impl(x, p, p_sigma, idx, z, r, thr2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{jacobian_blocks, jacobian_dense};
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn fast_propagation_equals_dense(
            v in proptest::collection::vec(-1.2f64..1.2, 15),
            a in proptest::collection::vec(-1.0f64..1.0, 225),
            dt in 0.001f64..0.2
        ) {
            let x = StateVector::from_column_slice(&v);
            let blocks = jacobian_blocks(&x, dt);
            let j = jacobian_dense(&blocks);
            let m = StateCovariance::from_column_slice(&a);
            let p0 = m * m.transpose() + StateCovariance::identity() * 0.1;
            let dense = j * p0 * j.transpose();
            let mut p = p0;
            propagate(&mut p, &blocks);
            prop_assert!((p - dense).abs().max() < 1e-10);
            prop_assert_eq!(p, p.transpose());
            let mut q = p0;
            propagate_impl(&mut q, &blocks);
            prop_assert!((q - dense).abs().max() < 1e-10);
        }
    }
}
