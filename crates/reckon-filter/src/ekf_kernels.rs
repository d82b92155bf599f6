//! The EKF's covariance kernels (and the UKF's propagation) on explicit vectors
//! ([`crate::simd`]), over a padded copy of P that the EKF keeps as its working matrix ([`PaddedCov`]: 15 columns of 16 entries, the
//! 16th always 0, 64-byte aligned). Each column is two 8-lane vectors; every load and store
//! is a whole aligned vector, so a load always finds the value it needs in a single earlier
//! store (a load that spans several stores, or a masked one, waits until they reach the
//! cache). The filter's `nalgebra` P is made from it when someone asks for it.
//!
//! - [`predict`]: `P ← J·P·Jᵀ + Q̃·Δ` for an exactly symmetric P and the rl Jacobian
//!   `J = I + N` (only N's rows 0–8 are non-zero): `Z = P·Jᵀ` on the 9 changed columns (column
//!   updates), `F = J·Z` on them (rows 0–7 as one vector: broadcasts of Z's entries times the
//!   8-row columns of N; row 8 is `z₈ + Δ·z₁₄`). The lower triangle of F is kept and mirrored
//!   into the upper one by two 8×8 register transposes, so the result is exactly symmetric;
//!   then `Q̃·Δ` is added (the pose block of Q scaled by rl's dynamic factor). The two FMA
//!   backends give the same bits (the operations are in the order of the auto-vectorised
//!   product this replaced, which they also matched to the bit).
//! - [`ukf_covariance`]: the UKF's `J·S·Jᵀ + Σₖ gₖ·gₖᵀ` with the same product.
//! - [`correct`]: the masked update (as [`crate::fast`] documents it): `S = P_II + R_II`
//!   factored as `L·D·Lᵀ` (scalar, unrolled at the compile-time size M of the index set),
//!   `W = P·Hᵀ·L⁻ᵀ·D^(−1/2)` by forward substitution on columns, `x += W·y`, `P −= W·Wᵀ`
//!   column by column (entry (r, c) and (c, r) subtract the same products in the same order,
//!   so a symmetric P stays exactly symmetric), with the finiteness and positive-diagonal
//!   check of [`crate::filter::repair_covariance`] folded in.

use core::mem::MaybeUninit;

use crate::fast::{FastOutcome, ldl_lower};
use crate::measurement::MIN_VARIANCE;
use crate::model::JacobianBlocks;
use crate::simd::{Arith, Kernel, Lanes, dispatch};
use crate::state::{STATE_SIZE, StateCovariance, StateVector, is_angle};

const N: usize = STATE_SIZE;

/// A 15×15 matrix as 15 aligned columns of 16 entries (entry 15 of each column is 0).
#[derive(Debug, Clone, PartialEq)]
#[repr(C, align(64))]
pub(crate) struct PaddedCov([[f64; 16]; N]);

impl PaddedCov {
    pub(crate) fn from_matrix(p: &StateCovariance) -> Self {
        let mut out = [[0.0; 16]; N];
        for (c, col) in out.iter_mut().enumerate() {
            col[..N].copy_from_slice(&p.as_slice()[c * N..(c + 1) * N]);
        }
        Self(out)
    }

    pub(crate) fn zeros() -> Self {
        Self([[0.0; 16]; N])
    }

    /// The columns (entry 15 of each must stay 0).
    pub(crate) fn columns_mut(&mut self) -> &mut [[f64; 16]; N] {
        &mut self.0
    }

    pub(crate) fn to_matrix(&self) -> StateCovariance {
        StateCovariance::from_fn(|r, c| self.0[c][r])
    }

    /// The entry at row r, column c.
    #[inline(always)]
    fn at(&self, r: usize, c: usize) -> f64 {
        self.0[c][r]
    }
}

/// A column as two vectors: rows 0–7 and rows 8–15.
type ColV<B> = [<B as Lanes>::V; 2];

#[inline(always)]
fn load<B: Lanes>(b: B, m: &PaddedCov, c: usize) -> ColV<B> {
    [b.load(&m.0[c][..8]), b.load(&m.0[c][8..])]
}

#[inline(always)]
fn store<B: Lanes>(b: B, v: &ColV<B>, m: &mut PaddedCov, c: usize) {
    b.store(v[0], &mut m.0[c][..8]);
    b.store(v[1], &mut m.0[c][8..]);
}

/// `acc + a·v` on a column.
#[inline(always)]
fn mul_add<B: Lanes>(b: B, a: f64, v: &ColV<B>, acc: ColV<B>) -> ColV<B> {
    let a = b.splat(a);
    [b.mul_add(a, v[0], acc[0]), b.mul_add(a, v[1], acc[1])]
}

/// The process noise of one predict: `Q̃·Δ` = `q` scaled by `pose_dt` in the pose block (rows
/// and columns 0–5) and by `dt` elsewhere.
pub(crate) struct NoiseStep<'a> {
    pub q: &'a PaddedCov,
    pub pose_dt: f64,
    pub dt: f64,
}

/// `pad ← J·pad·Jᵀ + Q̃·Δ` (pad exactly symmetric on entry, not checked).
pub(crate) fn predict(pad: &mut PaddedCov, j: &JacobianBlocks, noise: &NoiseStep<'_>) {
    dispatch(Predict(pad, j, noise))
}

/// [`predict`] as a [`Kernel`] (on any backend).
struct Predict<'a>(&'a mut PaddedCov, &'a JacobianBlocks, &'a NoiseStep<'a>);

impl Kernel for Predict<'_> {
    type Output = ();
    #[inline(always)]
    fn apply<B: Lanes>(self, b: B) {
        predict_lanes(b, self.0, self.1, self.2);
    }
}

/// `Z = P·Jᵀ` on the columns 0–8 (the others equal P's).
#[inline(always)]
fn times_jacobian_t<B: Lanes>(b: B, m: &PaddedCov, j: &JacobianBlocks) -> [ColV<B>; 9] {
    each_column!(c in 0 1 2 3 4 5 6 7 8 => match c {
        // a position: column r
        0..3 => {
            let r = c;
            let mut acc = load(b, m, r);
            for k in 0..3 {
                acc = mul_add(b, j.pos_ang[(r, k)], &load(b, m, 3 + k), acc);
            }
            for k in 0..3 {
                acc = mul_add(b, j.pos_vel[(r, k)], &load(b, m, 6 + k), acc);
            }
            for k in 0..3 {
                acc = mul_add(b, j.pos_acc[(r, k)], &load(b, m, 12 + k), acc);
            }
            acc
        }
        // an angle: column 3 + a
        3..6 => {
            let a = c - 3;
            let mut acc = load(b, m, c);
            for k in 0..2 {
                // column ψ of ∂ang/∂ang is zero
                acc = mul_add(b, j.ang_ang[(a, k)], &load(b, m, 3 + k), acc);
            }
            for k in 0..3 {
                acc = mul_add(b, j.ang_rate[(a, k)], &load(b, m, 9 + k), acc);
            }
            acc
        }
        // a velocity: column 6 + v, v += Δ·a
        _ => mul_add(b, j.dt, &load(b, m, 6 + c), load(b, m, c)),
    })
}

/// N's rows 0–7 in its non-zero columns 3–14, as vectors.
#[inline(always)]
fn n_columns<B: Lanes>(b: B, j: &JacobianBlocks) -> [B::V; 12] {
    let mut nc = [[0.0f64; 8]; 12];
    for k in 0..3 {
        for r in 0..3 {
            nc[k][r] = j.pos_ang[(r, k)];
            nc[3 + k][r] = j.pos_vel[(r, k)];
            nc[9 + k][r] = j.pos_acc[(r, k)];
            nc[6 + k][3 + r] = j.ang_rate[(r, k)];
        }
    }
    for k in 0..2 {
        for a in 0..3 {
            nc[k][3 + a] = j.ang_ang[(a, k)];
        }
    }
    nc[9][6] = j.dt;
    nc[10][7] = j.dt;
    let zero = b.splat(0.0);
    let mut out = [zero; 12];
    for k in 0..12 {
        out[k] = b.load(&nc[k]);
    }
    out
}

/// Lane mask of the lanes below `c`.
#[inline(always)]
fn below(c: usize) -> u8 {
    ((1u16 << c) - 1) as u8
}

/// `J·P·Jᵀ` as columns (exactly symmetric, see the module docs).
#[inline(always)]
fn jpjt<B: Lanes>(b: B, m: &PaddedCov, j: &JacobianBlocks) -> [ColV<B>; N] {
    let z = times_jacobian_t(b, m, j);
    let ncol = n_columns(b, j);
    let mut e0 = [0.0; 8];
    e0[0] = j.dt;
    let row8 = b.load(&e0);
    // F = J·Z on the changed columns, written out (a zero-filled array assigned in a loop is
    // a call to memset)
    let f: [ColV<B>; 9] = each_column!(c in 0 1 2 3 4 5 6 7 8 => {
        let mut zs = [0.0; 16];
        b.store(z[c][0], &mut zs[..8]);
        b.store(z[c][1], &mut zs[8..]);
        let mut lo = z[c][0];
        for k in 0..12 {
            lo = b.mul_add(b.splat(zs[3 + k]), ncol[k], lo);
        }
        [lo, b.mul_add(row8, b.splat(zs[14]), z[c][1])]
    });
    // the lower triangle mirrored: t[c][r] = F[c][r] (row c of columns 0–7, rows 0–7),
    // u[l][r] = F[8 + l][r] (rows 8–15 of columns 0–7)
    let t = b.transpose8(each_column!(c in 0 1 2 3 4 5 6 7 => f[c][0]));
    let u = b.transpose8(each_column!(c in 0 1 2 3 4 5 6 7 => f[c][1]));
    let mut row8_of = [0.0; 8];
    b.store(f[8][1], &mut row8_of);
    each_column!(c in 0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 => match c {
        0..8 => [b.select(below(c), t[c], f[c][0]), f[c][1]],
        8 => [u[0], f[8][1]],
        _ => {
            let own = load(b, m, c);
            [u[c - 8], b.select(1, b.splat(row8_of[c - 8]), own[1])]
        }
    })
}

#[inline(always)]
fn predict_lanes<B: Lanes>(b: B, m: &mut PaddedCov, j: &JacobianBlocks, noise: &NoiseStep<'_>) {
    let g = jpjt(b, m, j);
    // + Q̃·Δ
    let mut pose = [noise.dt; 8];
    pose[..6].fill(noise.pose_dt);
    let (pose, dt) = (b.load(&pose), b.splat(noise.dt));
    for c in 0..N {
        let q = load(b, noise.q, c);
        let s_lo = if c < 6 { pose } else { dt };
        let v = [b.mul_add(q[0], s_lo, g[c][0]), b.mul_add(q[1], dt, g[c][1])];
        store(b, &v, m, c);
    }
}

/// The UKF's predicted covariance `out = J·S·Jᵀ + Σₖ gₖ·gₖᵀ` ([`crate::ukf`]: S the Schur
/// complement of P's leading 6×6 block, exactly symmetric; `g` the scaled deviations of the
/// 12 points that move the angles, entry 15 zero), exactly symmetric: entries (r, c) and
/// (c, r) add the same products in the same order.
pub(crate) fn ukf_covariance(
    schur: &PaddedCov,
    j: &JacobianBlocks,
    g: &[[f64; 16]; 12],
    out: &mut StateCovariance,
) {
    dispatch(UkfCovariance(schur, j, g, out))
}

/// [`ukf_covariance`] as a [`Kernel`].
struct UkfCovariance<'a>(
    &'a PaddedCov,
    &'a JacobianBlocks,
    &'a [[f64; 16]; 12],
    &'a mut StateCovariance,
);

impl Kernel for UkfCovariance<'_> {
    type Output = ();
    #[inline(always)]
    fn apply<B: Lanes>(self, b: B) {
        ukf_covariance_lanes(b, self.0, self.1, self.2, self.3)
    }
}

#[inline(always)]
fn ukf_covariance_lanes<B: Lanes>(
    b: B,
    schur: &PaddedCov,
    j: &JacobianBlocks,
    g: &[[f64; 16]; 12],
    out: &mut StateCovariance,
) {
    let mut cols = jpjt(b, schur, j);
    let zero = b.splat(0.0);
    let mut gv = [[zero, zero]; 12];
    for (k, gk) in g.iter().enumerate() {
        gv[k] = [b.load(&gk[..8]), b.load(&gk[8..])];
    }
    for (c, col) in cols.iter_mut().enumerate() {
        for (k, gk) in g.iter().enumerate() {
            *col = mul_add(b, gk[c], &gv[k], *col);
        }
    }
    store_matrix(b, &cols, out);
}

/// Writes columns into a `nalgebra` matrix (in increasing order: each column's 16th entry
/// lands on the next column's first, which that column then writes).
#[inline(always)]
fn store_matrix<B: Lanes>(b: B, cols: &[ColV<B>; N], out: &mut StateCovariance) {
    let s = out.as_mut_slice();
    for c in 0..N - 1 {
        b.store(cols[c][0], &mut s[c * N..]);
        b.store(cols[c][1], &mut s[c * N + 8..]);
    }
    let o = (N - 1) * N;
    b.store(cols[N - 1][0], &mut s[o..]);
    let mut last = [0.0; 8];
    b.store(cols[N - 1][1], &mut last);
    s[o + 8..].copy_from_slice(&last[..7]);
}

/// The masked EKF update of the module docs on the index set `idx` (1 ≤ m ≤ 15, validated
/// and sorted).
pub(crate) fn correct(
    x: &mut StateVector,
    pad: &mut PaddedCov,
    idx: &[usize],
    z: &StateVector,
    r: &StateCovariance,
    thr2: f64,
) -> FastOutcome {
    dispatch(Correct {
        x,
        pad,
        idx,
        z,
        r,
        thr2,
    })
}

/// [`correct`] as a [`Kernel`]: [`correct_lanes`] at the size of `idx`.
struct Correct<'a> {
    x: &'a mut StateVector,
    pad: &'a mut PaddedCov,
    idx: &'a [usize],
    z: &'a StateVector,
    r: &'a StateCovariance,
    thr2: f64,
}

impl Kernel for Correct<'_> {
    type Output = FastOutcome;
    #[inline(always)]
    fn apply<B: Lanes>(self, b: B) -> FastOutcome {
        macro_rules! sized {
            ($($m:literal)*) => {
                match self.idx.len() {
                    $($m => correct_lanes::<B, $m>(
                        b, self.x, self.pad, self.idx.try_into().unwrap(), self.z, self.r,
                        self.thr2,
                    ),)*
                    m => panic!("ekf_kernels::correct: {m} indices (1 to 15 expected)"),
                }
            };
        }
        sized!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15)
    }
}

#[inline(always)]
fn correct_lanes<B: Lanes, const M: usize>(
    b: B,
    x: &mut StateVector,
    m: &mut PaddedCov,
    idx: &[usize; M],
    zm: &StateVector,
    rm: &StateCovariance,
    thr2: f64,
) -> FastOutcome {
    let Some((l, inv)) = factor_innovation::<B, M>(m, idx, rm) else {
        return FastOutcome::NotPd;
    };
    let wh = whiten::<B, M>(b, &l, &inv, idx, zm, x);
    if !(wh.d2 < thr2) {
        return FastOutcome::Rejected(wh.d2);
    }
    // W = P·Hᵀ·L⁻ᵀ (forward substitution over columns), then scaled by D^(−1/2), as y
    // (w and ws are written before they are read: filled with zeros first, they were calls to
    // memset on the chain from one step to the next)
    let zero = b.splat(0.0);
    let mut w_slots = [MaybeUninit::<ColV<B>>::uninit(); M];
    for k in 0..M {
        w_slots[k].write(load(b, m, idx[k]));
    }
    // SAFETY: `MaybeUninit<T>` has the layout of `T`, and the loop above wrote all M entries.
    let w = unsafe { &mut *w_slots.as_mut_ptr().cast::<[ColV<B>; M]>() };
    unrolled!(k < M => {
        for jj in 0..k {
            let a = b.splat(l[k][jj]);
            w[k] = [
                b.neg_mul_add(a, w[jj][0], w[k][0]),
                b.neg_mul_add(a, w[jj][1], w[k][1]),
            ];
        }
    });
    let mut dx = [zero, zero];
    let mut ws_slots = [MaybeUninit::<[f64; 16]>::uninit(); M];
    for k in 0..M {
        let sk = wh.roots[k];
        let s = b.splat(sk);
        w[k] = [b.mul(w[k][0], s), b.mul(w[k][1], s)];
        dx = mul_add(b, wh.y[k] * sk, &w[k], dx);
        let mut col = [0.0; 16];
        b.store(w[k][0], &mut col[..8]);
        b.store(w[k][1], &mut col[8..]);
        ws_slots[k].write(col);
    }
    // SAFETY: `MaybeUninit<T>` has the layout of `T`, and the loop above wrote all M entries.
    let ws = unsafe { &*ws_slots.as_ptr().cast::<[[f64; 16]; M]>() };
    // x += W·y (x is written by scalar code elsewhere: added entry by entry, never loaded
    // as a vector)
    let mut dxs = [0.0; 16];
    b.store(dx[0], &mut dxs[..8]);
    b.store(dx[1], &mut dxs[8..]);
    for r in 0..N {
        x[r] += dxs[r];
    }
    FastOutcome::Accepted {
        clean: subtract_outer::<B, M>(b, m, w, ws),
    }
}

/// `S = P_II + R_II` (lower triangle, R's diagonal repaired) factored as `L·D·Lᵀ`: L and D in
/// the returned array, `1/D` beside it; `None` when S is not positive definite.
#[inline(always)]
fn factor_innovation<B: Lanes, const M: usize>(
    m: &PaddedCov,
    idx: &[usize; M],
    rm: &StateCovariance,
) -> Option<([[f64; M]; M], [f64; M])> {
    let mut l = [[0.0; M]; M];
    unrolled!(a < M => {
        let i = idx[a];
        for c in 0..a {
            l[a][c] = m.at(i, idx[c]) + rm[(i, idx[c])];
        }
        let d = rm[(i, i)].abs();
        l[a][a] = m.at(i, i) + if d >= MIN_VARIANCE { d } else { MIN_VARIANCE };
    });
    let mut inv = [0.0; M];
    ldl_lower::<B::A, M>(&mut l, &mut inv).then_some((l, inv))
}

/// The whitened innovation of [`correct_lanes`] (entries M… of the arrays unused).
struct Whitened {
    /// `y = L⁻¹·ν`.
    y: [f64; 16],
    /// `D^(−1/2)`.
    roots: [f64; 16],
    /// `d² = Σ yₐ²/Dₐ`.
    d2: f64,
}

/// `y = L⁻¹·ν` (ν = z − x on the index set, wrapped on angles), `d²` and `D^(−1/2)`.
#[inline(always)]
fn whiten<B: Lanes, const M: usize>(
    b: B,
    l: &[[f64; M]; M],
    inv: &[f64; M],
    idx: &[usize; M],
    zm: &StateVector,
    x: &StateVector,
) -> Whitened {
    let mut y = [0.0; 16];
    let mut diag = [1.0; 16];
    unrolled!(a < M => {
        let i = idx[a];
        let mut d = zm[i] - x[i];
        if is_angle(i) {
            d = reckon_core::rotation::wrap_angle(d);
        }
        for k in 0..a {
            d = B::A::fma(-l[a][k], y[k], d);
        }
        y[a] = d;
        diag[a] = l[a][a];
    });
    // (the quotients and the square roots as vectors: the CPU's one division unit also serves
    // the factorisation's chain of pivots; each lane is rounded as the scalar operation)
    let mut quotient = [0.0; 16];
    let mut inv16 = [0.0; 16];
    inv16[..M].copy_from_slice(inv);
    let mut roots = [0.0; 16];
    for h in (0..16).step_by(8).take(M.div_ceil(8)) {
        let yh = b.load(&y[h..]);
        b.store(b.div(b.mul(yh, yh), b.load(&diag[h..])), &mut quotient[h..]);
        b.store(b.sqrt(b.load(&inv16[h..])), &mut roots[h..]);
    }
    let mut d2 = 0.0;
    for q in &quotient[..M] {
        d2 += q;
    }
    Whitened { y, roots, d2 }
}

/// `P −= W·Wᵀ` column by column (`ws` holds W's columns as arrays), with the finiteness probe
/// (v·0 is 0 for finite v): true when every entry is finite and every variance positive.
#[inline(always)]
fn subtract_outer<B: Lanes, const M: usize>(
    b: B,
    m: &mut PaddedCov,
    w: &[ColV<B>; M],
    ws: &[[f64; 16]; M],
) -> bool {
    let zero = b.splat(0.0);
    let mut chk = [zero, zero];
    for c in 0..N {
        let mut acc = load(b, m, c);
        for k in 0..M {
            let a = b.splat(ws[k][c]);
            acc = [
                b.neg_mul_add(a, w[k][0], acc[0]),
                b.neg_mul_add(a, w[k][1], acc[1]),
            ];
        }
        chk = [
            b.mul_add(acc[0], zero, chk[0]),
            b.mul_add(acc[1], zero, chk[1]),
        ];
        store(b, &acc, m, c);
    }
    let mut probe = [0.0; 16];
    b.store(chk[0], &mut probe[..8]);
    b.store(chk[1], &mut probe[8..]);
    let mut sum = 0.0;
    let mut diag_ok = true;
    for c in 0..N {
        sum += probe[c];
        diag_ok &= m.at(c, c) > 0.0;
    }
    diag_ok && sum == 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{jacobian_blocks, jacobian_dense};
    use crate::test_support::{Backend, backends, random_psd, rel_err, run_on};
    use proptest::prelude::*;

    /// [`Predict`] on the chosen backend, P read back.
    fn predict_on(
        be: Backend,
        pad: &mut PaddedCov,
        p: &mut StateCovariance,
        j: &JacobianBlocks,
        n: &NoiseStep<'_>,
    ) {
        run_on(be, Predict(pad, j, n));
        *p = pad.to_matrix();
    }

    /// [`Correct`] (no gate) on the chosen backend, P read back.
    fn correct_on(
        be: Backend,
        x: &mut StateVector,
        pad: &mut PaddedCov,
        p: &mut StateCovariance,
        idx: &[usize],
        z: &StateVector,
        r: &StateCovariance,
    ) -> FastOutcome {
        let out = run_on(
            be,
            Correct {
                x,
                pad,
                idx,
                z,
                r,
                thr2: f64::INFINITY,
            },
        );
        *p = pad.to_matrix();
        out
    }

    proptest! {
        /// `J·P·Jᵀ + Q̃·Δ` against the dense product on every backend; exactly symmetric, the
        /// padding lane stays 0; the two FMA backends give the same bits.
        #[test]
        fn predict_equals_dense_on_every_backend(
            v in proptest::collection::vec(-1.2f64..1.2, 15),
            a in proptest::collection::vec(-1.0f64..1.0, 225),
            qa in proptest::collection::vec(-0.3f64..0.3, 225),
            dt in 0.001f64..0.2,
            s2 in 0.0f64..4.0,
        ) {
            let x = StateVector::from_column_slice(&v);
            let blocks = jacobian_blocks(&x, dt);
            let j = jacobian_dense(&blocks);
            let p0 = random_psd(&a, 0.1);
            let q = random_psd(&qa, 0.01);
            let mut qt = q;
            for r in 0..N {
                for c in 0..N {
                    qt[(r, c)] *= if r < 6 && c < 6 { s2 * dt } else { dt };
                }
            }
            let dense = j * p0 * j.transpose() + qt;
            let q_pad = PaddedCov::from_matrix(&q);
            let mut fused = Vec::new();
            for be in backends() {
                let mut pad = PaddedCov::from_matrix(&p0);
                let mut p = StateCovariance::zeros();
                let step = NoiseStep { q: &q_pad, pose_dt: s2 * dt, dt };
                predict_on(be, &mut pad, &mut p, &blocks, &step);
                assert!(rel_err(&p, &dense) < 1e-12, "{be:?}");
                assert_eq!(p, p.transpose(), "{be:?}");
                assert!(pad.0.iter().all(|c| c[15] == 0.0), "{be:?}");
                if be != Backend::Scalar {
                    fused.push(p);
                }
            }
            assert!(fused.windows(2).all(|w| w[0] == w[1]));
        }

        /// The UKF's `J·S·Jᵀ + Σ gₖgₖᵀ` against the dense sums on every backend, exactly
        /// symmetric.
        #[test]
        fn ukf_covariance_equals_dense_on_every_backend(
            v in proptest::collection::vec(-1.2f64..1.2, 15),
            a in proptest::collection::vec(-1.0f64..1.0, 225),
            gs in proptest::collection::vec(-1.0f64..1.0, 180),
            dt in 0.001f64..0.2,
        ) {
            let x = StateVector::from_column_slice(&v);
            let blocks = jacobian_blocks(&x, dt);
            let j = jacobian_dense(&blocks);
            let s0 = random_psd(&a, 0.05);
            let mut g = [[0.0; 16]; 12];
            let mut dense = j * s0 * j.transpose();
            for (k, gk) in g.iter_mut().enumerate() {
                gk[..N].copy_from_slice(&gs[k * N..(k + 1) * N]);
                let v = StateVector::from_column_slice(&gk[..N]);
                dense += v * v.transpose();
            }
            let schur = PaddedCov::from_matrix(&s0);
            for be in backends() {
                let mut out = StateCovariance::zeros();
                run_on(be, UkfCovariance(&schur, &blocks, &g, &mut out));
                assert!(rel_err(&out, &dense) < 1e-12, "{be:?}");
                assert_eq!(out, out.transpose(), "{be:?}");
            }
            let mut out = StateCovariance::zeros();
            ukf_covariance(&schur, &blocks, &g, &mut out);
            assert!(rel_err(&out, &dense) < 1e-12);
        }

        /// The update agrees across backends (to rounding), keeps P exactly symmetric and
        /// the padding lane 0, and matches the textbook `K = P·Hᵀ·S⁻¹` update.
        #[test]
        fn correct_agrees_across_backends(
            a in proptest::collection::vec(-1.0f64..1.0, 225),
            zs in proptest::collection::vec(-2.0f64..2.0, 15),
            imu in any::<bool>(),
        ) {
            let p0 = random_psd(&a, 0.05);
            let idx: &[usize] = if imu { &[3, 4, 5, 9, 10, 11, 12, 13, 14] } else { &[6, 7, 11] };
            let z = StateVector::from_column_slice(&zs);
            let mut r = StateCovariance::zeros();
            for &i in idx {
                r[(i, i)] = 0.1 + 0.01 * i as f64;
            }
            // textbook reference
            let m = idx.len();
            let h = nalgebra::DMatrix::<f64>::from_fn(m, N, |a, c| if idx[a] == c { 1.0 } else { 0.0 });
            let pd = nalgebra::DMatrix::<f64>::from_column_slice(N, N, p0.as_slice());
            let rd = nalgebra::DMatrix::<f64>::from_fn(m, m, |a, c| r[(idx[a], idx[c])]);
            let nu = nalgebra::DVector::<f64>::from_fn(m, |a, _| {
                let d = z[idx[a]];
                if is_angle(idx[a]) { reckon_core::rotation::wrap_angle(d) } else { d }
            });
            let k = &pd * h.transpose() * (&h * &pd * h.transpose() + &rd).try_inverse().unwrap();
            let x_ref = &k * &nu;
            let p_ref = &pd - &k * &h * &pd;
            let scale = p_ref.abs().max();
            for be in backends() {
                let mut x = StateVector::zeros();
                let mut pad = PaddedCov::from_matrix(&p0);
                let mut p = StateCovariance::zeros();
                let out = correct_on(be, &mut x, &mut pad, &mut p, idx, &z, &r);
                assert_eq!(out, FastOutcome::Accepted { clean: true }, "{be:?}");
                assert_eq!(p, p.transpose(), "{be:?}");
                assert!(pad.0.iter().all(|c| c[15] == 0.0), "{be:?}");
                for i in 0..N {
                    assert!((x[i] - x_ref[i]).abs() < 1e-9 * x_ref.abs().max().max(1.0), "{be:?} x[{i}]");
                    for c in 0..N {
                        assert!((p[(i, c)] - p_ref[(i, c)]).abs() < 1e-9 * scale, "{be:?} P[{i},{c}]");
                    }
                }
            }
        }
    }
}
