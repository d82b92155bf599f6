//! The measurement update (square-root Joseph form, gating) and error injection/reset,
//! with their `PHᵀ` gather, Cholesky and `P − WWᵀ` kernels.

use nalgebra::Vector3;

use super::{Constraint, Eskf, Gate, Outcome, column, reset_jacobian};
use crate::eskf::state::{ErrVec, N, idx};
use crate::simd::{Kernel, Lanes, dispatch};

impl Eskf {
    /// Applies the constraint `c` with gating `gate` (see the module docs).
    ///
    /// Square-root form of the optimal-gain update (no heap, fixed-size arrays):
    /// `U = P Hᵀ` gathered over the non-zero active columns of `H` only, `S = H U + R = L Lᵀ`,
    /// `y = L⁻¹ ν` (NIS = `|y|²`), `W = U L⁻ᵀ`, then `δx = W y` and `P ← P − W Wᵀ`. With the
    /// optimal `K = U S⁻¹ = W L⁻¹` this equals the Joseph form in exact arithmetic (`K S Kᵀ =
    /// K Uᵀ = U Kᵀ = W Wᵀ`), at one rank-M pass instead of two. `P − W Wᵀ` is symmetric bit for
    /// bit (`P_ij` and `P_ji` subtract the same products in the same order); unlike the
    /// expanded Joseph sum it does not cancel gain errors to first order (see the module docs).
    /// An inflated gate (`S ← λS`) scales `W` and `y` by `1/√λ`.
    pub fn correct<const M: usize>(&mut self, c: &Constraint<M>, gate: Gate) -> Outcome {
        self.correct_some(c, gate, None)
    }

    /// [`Eskf::correct`] correcting only the states `i` with `update[i]` (a Schmidt "consider"
    /// update, [`crate::eskf::consider`]): with `W_s` the rows of `W` of the corrected states,
    /// the optimal-gain Joseph form with those gain rows is `P − W_s Wᵀ − W W_sᵀ + W_s W_sᵀ`,
    /// which is `P − W Wᵀ` everywhere but the block of the considered states, which keeps its
    /// value; `δx = W_s y`.
    pub(crate) fn correct_some<const M: usize>(
        &mut self,
        c: &Constraint<M>,
        gate: Gate,
        update: Option<&[bool; N]>,
    ) -> Outcome {
        if !is_finite_constraint(c) {
            return Outcome::Invalid;
        }
        let (cols, nc) = self.active_columns(c);
        let cols = &cols[..nc];
        // U = P Hᵀ over the gathered columns, two rows at a time with the M accumulators in
        // registers (the sum over `k` runs in ascending order for every entry).
        let mut hc = [[0.0f64; N]; M];
        for (m, hm) in hc.iter_mut().enumerate() {
            for (hmi, &k) in hm.iter_mut().zip(cols) {
                *hmi = c.h[(m, k)];
            }
        }
        let mut u = [[0.0f64; N]; M];
        gather(self.p.as_slice(), cols, &hc, &mut u);
        let Some((l, l_inv)) = innovation_cholesky(c, cols, &u) else {
            return Outcome::Invalid;
        };
        let mut y = whiten_residual(c, &l, &l_inv);
        let nis: f64 = y.iter().map(|v| v * v).sum();
        if !nis.is_finite() {
            return Outcome::Invalid;
        }
        if nis > gate.reject_above {
            return Outcome::Rejected { nis };
        }
        let inflated = nis > gate.inflate_above;
        let mut w = gain_columns(&u, &l, &l_inv);
        if inflated {
            // W and y scaled by 1/√λ
            let scale = (gate.inflate_above / nis).sqrt();
            for (wa, ya) in w.iter_mut().zip(y.iter_mut()) {
                for wi in wa.iter_mut() {
                    *wi *= scale;
                }
                *ya *= scale;
            }
        }
        // δx = W y.
        let mut dx = ErrVec::zeros();
        for (wa, ya) in w.iter().zip(&y) {
            for (di, wi) in dx.iter_mut().zip(wa) {
                *di += wi * ya;
            }
        }
        // P ← P − W Wᵀ, column by column (the considered block kept, their δx zero).
        match update {
            None => subtract_outer(self.p.as_mut_slice(), &w),
            Some(update) => self.subtract_outer_considering(&w, update, &mut dx),
        }
        self.inject_and_reset(&dx);
        // ln det S = 2 Σ ln L_aa = −2 Σ ln (1/L_aa)
        let ln_det = -2.0 * l_inv.iter().map(|v| v.ln()).sum::<f64>();
        if inflated {
            Outcome::Inflated { nis, ln_det }
        } else {
            Outcome::Applied { nis, ln_det }
        }
    }

    /// The active columns of H with a non-zero entry (the first of the returned count).
    fn active_columns<const M: usize>(&self, c: &Constraint<M>) -> ([usize; N], usize) {
        let mut cols = [0usize; N];
        let mut nc = 0;
        for k in 0..N {
            if self.active[k] && (0..M).any(|m| c.h[(m, k)] != 0.0) {
                cols[nc] = k;
                nc += 1;
            }
        }
        (cols, nc)
    }

    /// `P ← P − W Wᵀ` but for the block of the states not in `update`, which keeps its value
    /// (and their δx is zeroed).
    fn subtract_outer_considering<const M: usize>(
        &mut self,
        w: &[[f64; N]; M],
        update: &[bool; N],
        dx: &mut ErrVec,
    ) {
        let kept: [bool; N] = std::array::from_fn(|i| !update[i]);
        // The masks of `consider` keep a leading block 0..k (k ≤ 9): only that block is saved
        // and put back; any other mask saves all of P.
        let k = kept.iter().take_while(|&&c| c).count();
        if k <= SMALL_BLOCK && !kept[k..].contains(&true) {
            let p = self.p.as_mut_slice();
            let mut block = [[0.0f64; SMALL_BLOCK]; SMALL_BLOCK];
            for (j, bj) in block.iter_mut().enumerate().take(k) {
                bj[..k].copy_from_slice(&p[j * N..j * N + k]);
            }
            subtract_outer(p, w);
            for (j, bj) in block.iter().enumerate().take(k) {
                p[j * N..j * N + k].copy_from_slice(&bj[..k]);
            }
            dx.as_mut_slice()[..k].fill(0.0);
        } else {
            let before = self.p;
            subtract_outer(self.p.as_mut_slice(), w);
            for i in (0..N).filter(|&i| kept[i]) {
                dx[i] = 0.0;
                for j in (0..N).filter(|&j| kept[j]) {
                    self.p[(i, j)] = before[(i, j)];
                }
            }
        }
    }

    /// `x ← x ⊞ δx`, `P ← G P Gᵀ` (reset Jacobian of the local attitude error).
    pub fn inject_and_reset(&mut self, dx: &ErrVec) {
        let mut dx = *dx;
        for i in 0..N {
            if !self.active[i] {
                dx[i] = 0.0;
            }
        }
        self.x.inject(&dx);
        self.tie_common_scale();
        let dth = Vector3::new(dx[idx::TH], dx[idx::TH + 1], dx[idx::TH + 2]);
        if dth.norm_squared() > 0.0 {
            let g = reset_jacobian(&dth);
            let g: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| g[(i, j)]));
            // Only the attitude rows/columns change: `C = P[:, θ] Gᵀ` (N×3, one pass over
            // the three contiguous columns), then its θ block gets `G` from the left; rows θ
            // are the mirror of the columns.
            let p = self.p.as_mut_slice();
            let mut cols = [[0.0f64; N]; 3];
            {
                let (p0, p1, p2) = (
                    column(p, idx::TH),
                    column(p, idx::TH + 1),
                    column(p, idx::TH + 2),
                );
                for r in 0..N {
                    let x = [p0[r], p1[r], p2[r]];
                    for (cj, gj) in cols.iter_mut().zip(&g) {
                        cj[r] = gj[0] * x[0] + gj[1] * x[1] + gj[2] * x[2];
                    }
                }
            }
            let mut blk = [[0.0f64; 3]; 3];
            for (a, ga) in g.iter().enumerate() {
                for (b, cb) in cols.iter().enumerate() {
                    let t = &cb[idx::TH..idx::TH + 3];
                    blk[a][b] = ga[0] * t[0] + ga[1] * t[1] + ga[2] * t[2];
                }
            }
            for a in 0..3 {
                for b in 0..3 {
                    cols[b][idx::TH + a] = 0.5 * (blk[a][b] + blk[b][a]);
                }
            }
            for (j, cj) in cols.iter().enumerate() {
                p[(idx::TH + j) * N..(idx::TH + j + 1) * N].copy_from_slice(cj);
                for (r, v) in cj.iter().enumerate() {
                    p[r * N + idx::TH + j] = *v;
                }
            }
        }
    }
}

/// The largest leading considered block a partial update saves on the stack.
const SMALL_BLOCK: usize = 9;

/// True when every entry is finite (exponent bits not all set), as a branch-free OR reduction
/// that vectorises, unlike the short-circuiting `iter().all(is_finite)`.
fn all_finite(v: &[f64]) -> bool {
    const EXP: u64 = 0x7ff0_0000_0000_0000;
    !v.iter()
        .fold(false, |acc, x| acc | (x.to_bits() & EXP == EXP))
}

/// Every entry of the constraint's residual and Jacobian finite, every noise variance finite
/// and not negative.
fn is_finite_constraint<const M: usize>(c: &Constraint<M>) -> bool {
    all_finite(c.r.as_slice())
        && all_finite(c.h.as_slice())
        && c.noise_var.iter().all(|v| v.is_finite() && *v >= 0.0)
}

/// `S = H U + R` (lower triangle) over the gathered columns, and its Cholesky factor with the
/// reciprocals of its diagonal (`None` when S is not positive definite).
#[allow(clippy::type_complexity)]
fn innovation_cholesky<const M: usize>(
    c: &Constraint<M>,
    cols: &[usize],
    u: &[[f64; N]; M],
) -> Option<([[f64; M]; M], [f64; M])> {
    let mut s = [[0.0f64; M]; M];
    for a in 0..M {
        for b in 0..=a {
            let mut v = 0.0;
            for &k in cols {
                v += c.h[(a, k)] * u[b][k];
            }
            s[a][b] = v;
        }
        s[a][a] += c.noise_var[a];
    }
    cholesky_lower(&s)
}

/// `y = L⁻¹ ν` with `ν = −r`.
fn whiten_residual<const M: usize>(
    c: &Constraint<M>,
    l: &[[f64; M]; M],
    l_inv: &[f64; M],
) -> [f64; M] {
    let mut y = [0.0f64; M];
    for a in 0..M {
        let mut v = -c.r[a];
        for b in 0..a {
            v -= l[a][b] * y[b];
        }
        y[a] = v * l_inv[a];
    }
    y
}

/// `W = U L⁻ᵀ` (column solve).
fn gain_columns<const M: usize>(
    u: &[[f64; N]; M],
    l: &[[f64; M]; M],
    l_inv: &[f64; M],
) -> [[f64; N]; M] {
    let mut w = [[0.0f64; N]; M];
    for a in 0..M {
        let inv = l_inv[a];
        let mut wa = u[a];
        for b in 0..a {
            let lab = l[a][b];
            for (wi, wbi) in wa.iter_mut().zip(&w[b]) {
                *wi -= lab * wbi;
            }
        }
        for wi in wa.iter_mut() {
            *wi *= inv;
        }
        w[a] = wa;
    }
    w
}

/// Lower Cholesky factor `L` of the symmetric `s` (lower triangle read) and the reciprocals
/// of its diagonal; `None` unless positive definite (a non-positive or NaN pivot). The
/// reciprocal pivot is `√d · (1/d)`, the square root and the division running side by side
/// instead of one after the other (the factor is on the latency-bound path of an update).
fn cholesky_lower<const M: usize>(s: &[[f64; M]; M]) -> Option<([[f64; M]; M], [f64; M])> {
    let mut l = [[0.0f64; M]; M];
    let mut inv = [0.0f64; M];
    for j in 0..M {
        let mut d = s[j][j];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if !(d > 0.0) {
            return None;
        }
        let ljj = d.sqrt();
        let inv_j = ljj * (1.0 / d);
        l[j][j] = ljj;
        inv[j] = inv_j;
        for i in (j + 1)..M {
            let mut v = s[i][j];
            for k in 0..j {
                v -= l[i][k] * l[j][k];
            }
            l[i][j] = v * inv_j;
        }
    }
    Some((l, inv))
}

/// `U = P Hᵀ` over the gathered columns (see [`gather_rows`]).
fn gather<const M: usize>(p: &[f64], cols: &[usize], hc: &[[f64; N]; M], u: &mut [[f64; N]; M]) {
    dispatch(Gather(p, cols, hc, u))
}

/// [`gather`] as a [`Kernel`] (same operations on every backend: identical results).
pub(super) struct Gather<'a, const M: usize>(
    pub(super) &'a [f64],
    pub(super) &'a [usize],
    pub(super) &'a [[f64; N]; M],
    pub(super) &'a mut [[f64; N]; M],
);

impl<const M: usize> Kernel for Gather<'_, M> {
    type Output = ();
    #[inline(always)]
    fn apply<B: Lanes>(self, _: B) {
        gather_impl(self.0, self.1, self.2, self.3)
    }
}

#[inline(always)]
pub(super) fn gather_impl<const M: usize>(
    p: &[f64],
    cols: &[usize],
    hc: &[[f64; N]; M],
    u: &mut [[f64; N]; M],
) {
    gather_rows::<M, 8>(p, cols, hc, 0, u);
    gather_rows::<M, 8>(p, cols, hc, 8, u);
    gather_rows::<M, { N - 16 }>(p, cols, hc, 16, u);
}

/// Rows `r0..r0 + B` of `U = P Hᵀ` over the gathered columns `cols` (`hc[m][ci]` =
/// `H[m, cols[ci]]`): `M·B` independent accumulators, so the additions over `k` (in
/// ascending order for every entry) do not wait on each other.
#[inline(always)]
fn gather_rows<const M: usize, const B: usize>(
    p: &[f64],
    cols: &[usize],
    hc: &[[f64; N]; M],
    r0: usize,
    u: &mut [[f64; N]; M],
) {
    let mut acc = [[0.0f64; B]; M];
    for (ci, &k) in cols.iter().enumerate() {
        let pk: &[f64; B] = p[k * N + r0..k * N + r0 + B]
            .try_into()
            .expect("B rows of a column");
        for (am, hm) in acc.iter_mut().zip(hc) {
            let h = hm[ci];
            for (a, pv) in am.iter_mut().zip(pk) {
                *a += h * pv;
            }
        }
    }
    for (um, am) in u.iter_mut().zip(&acc) {
        um[r0..r0 + B].copy_from_slice(am);
    }
}

/// `P ← P − Σ_m w_m w_mᵀ` on the column-major N×N slice `p`. Entry `(i, j)` subtracts
/// `Σ_m w_m[i]·w_m[j]` summed in the order of `m`, the same bits as entry `(j, i)`: a
/// symmetric `P` stays exactly symmetric.
fn subtract_outer<const M: usize>(p: &mut [f64], w: &[[f64; N]; M]) {
    dispatch(SubtractOuter(p, w))
}

/// [`subtract_outer`] as a [`Kernel`] (same operations on every backend: identical results).
pub(super) struct SubtractOuter<'a, const M: usize>(
    pub(super) &'a mut [f64],
    pub(super) &'a [[f64; N]; M],
);

impl<const M: usize> Kernel for SubtractOuter<'_, M> {
    type Output = ();
    #[inline(always)]
    fn apply<B: Lanes>(self, _: B) {
        subtract_outer_impl(self.0, self.1)
    }
}

#[inline(always)]
pub(super) fn subtract_outer_impl<const M: usize>(p: &mut [f64], w: &[[f64; N]; M]) {
    // Full columns: cheaper than a triangle plus a strided mirror at N = 22.
    for (j, col) in p.chunks_exact_mut(N).enumerate() {
        let mut a = [0.0f64; M];
        for (am, wm) in a.iter_mut().zip(w) {
            *am = wm[j];
        }
        for (i, pi) in col.iter_mut().enumerate() {
            let mut t = 0.0;
            for (wm, am) in w.iter().zip(&a) {
                t += wm[i] * am;
            }
            *pi -= t;
        }
    }
}
