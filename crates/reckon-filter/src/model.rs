//! The robot_localization motion model (rl `Ekf::predict`, docs/robot_localization.md §2): a constant-acceleration,
//! omnidirectional 3-D model with body-frame velocities.
//!
//! ```text
//! pos⁺ = pos + R(φ,θ,ψ)·(v·Δ + ½·a·Δ²)       R = Rz(ψ)·Ry(θ)·Rx(φ)  (world_from_base)
//! ang⁺ = ang + E(φ,θ)·ω·Δ                      E = [[1, sφtθ, cφtθ], [0, cφ, −sφ], [0, sφ/cθ, cφ/cθ]]
//! v⁺ = v + a·Δ,  ω⁺ = ω,  a⁺ = a
//! ```
//! All trigonometric terms are evaluated at the prior angles; the angles are wrapped afterwards.
//!
//! The Jacobian `J = ∂f/∂x = I + N` is sparse: with 3-blocks (0 pos, 1 ang, 2 vel, 3 rate, 4 acc)
//! the only non-zero blocks of N are `N01 = ∂(R·u)/∂ang` (u = vΔ + ½aΔ²), `N02 = R·Δ`,
//! `N04 = ½R·Δ²`, `N11 = ∂(E·ω·Δ)/∂ang`, `N13 = E·Δ` and `N24 = Δ·I`.
//! [`propagate_covariance`] forms `J·P·Jᵀ` from these blocks (≈1.4 k multiply-adds instead of
//! the 6.75 k of two dense 15×15 products).

use crate::state::*;
use nalgebra::{Matrix3, Vector3};

/// The non-identity blocks of the Jacobian at one prior state and step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JacobianBlocks {
    /// ∂pos⁺/∂(φ,θ,ψ)
    pub pos_ang: Matrix3<f64>,
    /// ∂pos⁺/∂v = R·Δ
    pub pos_vel: Matrix3<f64>,
    /// ∂pos⁺/∂a = ½·R·Δ²
    pub pos_acc: Matrix3<f64>,
    /// ∂ang⁺/∂ang − I
    pub ang_ang: Matrix3<f64>,
    /// ∂ang⁺/∂ω = E·Δ
    pub ang_rate: Matrix3<f64>,
    /// ∂v⁺/∂a = Δ (times I)
    pub dt: f64,
}

/// Sines and cosines of a state's roll, pitch, yaw (computed once per step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trig {
    pub sr: f64,
    pub cr: f64,
    pub sp: f64,
    pub cp: f64,
    pub sy: f64,
    pub cy: f64,
}

impl Trig {
    pub fn of(x: &StateVector) -> Self {
        Self::from_pairs([x[ROLL].sin_cos(), x[PITCH].sin_cos(), x[YAW].sin_cos()])
    }

    /// From the `(sin, cos)` pairs of roll, pitch and yaw.
    #[inline(always)]
    pub fn from_pairs([(sr, cr), (sp, cp), (sy, cy)]: [(f64, f64); 3]) -> Self {
        Self {
            sr,
            cr,
            sp,
            cp,
            sy,
            cy,
        }
    }

    /// The trigonometry of the angles shifted by `sign·h` (sign ±1), from `(sin hₖ, cos hₖ)` of
    /// the three offsets by the addition formulas (equal to [`Trig::of`] of the shifted angles
    /// up to rounding; exact where an offset is 0).
    pub fn shifted(&self, sc: &[(f64, f64); 3], sign: f64) -> Self {
        let off = |k: usize| (sign * sc[k].0, sc[k].1);
        Self::from_pairs([
            sin_cos_sum((self.sr, self.cr), off(0)),
            sin_cos_sum((self.sp, self.cp), off(1)),
            sin_cos_sum((self.sy, self.cy), off(2)),
        ])
    }

    /// R = Rz(ψ)·Ry(θ)·Rx(φ), written out.
    pub fn rotation(&self) -> Matrix3<f64> {
        let Trig {
            sr,
            cr,
            sp,
            cp,
            sy,
            cy,
        } = *self;
        Matrix3::new(
            cy * cp,
            cy * sp * sr - sy * cr,
            cy * sp * cr + sy * sr,
            sy * cp,
            sy * sp * sr + cy * cr,
            sy * sp * cr - cy * sr,
            -sp,
            cp * sr,
            cp * cr,
        )
    }

    /// The Euler-rate matrix E(φ,θ).
    pub fn euler_rate(&self) -> Matrix3<f64> {
        let Trig { sr, cr, sp, cp, .. } = *self;
        let tp = sp / cp;
        Matrix3::new(1.0, sr * tp, cr * tp, 0.0, cr, -sr, 0.0, sr / cp, cr / cp)
    }
}

/// `(sin h, cos h)`: Taylor polynomials for |h| < 1/4 (truncation below 1e-20 relative, the
/// sigma-point offsets of the UKF are far smaller), the library functions otherwise.
#[inline]
pub fn sin_cos_small(h: f64) -> (f64, f64) {
    if !(h.abs() < 0.25) {
        return h.sin_cos();
    }
    let h2 = h * h;
    let s = h
        * (1.0
            - h2 / 6.0
                * (1.0
                    - h2 / 20.0
                        * (1.0
                            - h2 / 42.0
                                * (1.0 - h2 / 72.0 * (1.0 - h2 / 110.0 * (1.0 - h2 / 156.0))))));
    let c = 1.0
        - h2 / 2.0
            * (1.0
                - h2 / 12.0
                    * (1.0
                        - h2 / 30.0
                            * (1.0
                                - h2 / 56.0
                                    * (1.0
                                        - h2 / 90.0 * (1.0 - h2 / 132.0 * (1.0 - h2 / 182.0))))));
    (s, c)
}

/// `(sin(a + h), cos(a + h))` from `(sin a, cos a)` and `(sin h, cos h)`.
#[inline(always)]
fn sin_cos_sum((s, c): (f64, f64), (sh, ch): (f64, f64)) -> (f64, f64) {
    (s * ch + c * sh, c * ch - s * sh)
}

/// Largest angle change [`TrigCache`] takes from its base by the addition formulas.
const TRIG_CACHE_REACH: f64 = 1.0 / 32.0;

/// [`Trig::of`] across filter steps, where the angles move by a few milliradians per step:
/// each angle keeps a base `θ₀` with its library `(sin θ₀, cos θ₀)`, and an angle within
/// 1/32 rad of its base is evaluated as `sin(θ₀ + h) = sin θ₀·cos h + cos θ₀·sin h` (and the
/// cosine likewise) with Taylor polynomials for `h` (degree 7 and 8: the first omitted terms,
/// `h⁹/9!` and `h¹⁰/10!`, are below 1e-19). Farther angles (and NaN) re-base on the library
/// functions. The result is within a few units in the last place of [`Trig::of`], and a given
/// sequence of angles always gives the same bits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrigCache {
    base: [f64; 3],
    sin_cos: [(f64, f64); 3],
}

impl Default for TrigCache {
    fn default() -> Self {
        Self {
            base: [f64::NAN; 3],
            sin_cos: [(f64::NAN, f64::NAN); 3],
        }
    }
}

impl TrigCache {
    /// The trigonometry of `x`'s roll, pitch, yaw.
    #[inline]
    pub fn of(&mut self, x: &StateVector) -> Trig {
        let mut sc = [(0.0, 0.0); 3];
        for (k, out) in sc.iter_mut().enumerate() {
            let a = x[ROLL + k];
            let h = a - self.base[k];
            if h.abs() < TRIG_CACHE_REACH {
                *out = sin_cos_sum(self.sin_cos[k], sin_cos_near_zero(h));
            } else {
                self.base[k] = a;
                self.sin_cos[k] = a.sin_cos();
                *out = self.sin_cos[k];
            }
        }
        Trig::from_pairs(sc)
    }
}

/// `(sin h, cos h)` for `|h| < 1/32` (see [`TrigCache`]).
#[inline(always)]
fn sin_cos_near_zero(h: f64) -> (f64, f64) {
    const S3: f64 = -1.0 / 6.0;
    const S5: f64 = 1.0 / 120.0;
    const S7: f64 = -1.0 / 5040.0;
    const C2: f64 = -1.0 / 2.0;
    const C4: f64 = 1.0 / 24.0;
    const C6: f64 = -1.0 / 720.0;
    const C8: f64 = 1.0 / 40320.0;
    let h2 = h * h;
    // (plain multiply-adds: this code is not built with the FMA instruction, and a software
    // fused multiply-add is slow)
    let s = h * (1.0 + h2 * (S3 + h2 * (S5 + h2 * S7)));
    let c = 1.0 + h2 * (C2 + h2 * (C4 + h2 * (C6 + h2 * C8)));
    (s, c)
}

/// `world_from_base` rotation of the state's roll, pitch, yaw.
pub fn rotation(x: &StateVector) -> Matrix3<f64> {
    Trig::of(x).rotation()
}

/// The Euler-rate matrix E(φ,θ) mapping body rates to (φ̇, θ̇, ψ̇).
pub fn euler_rate_matrix(roll: f64, pitch: f64) -> Matrix3<f64> {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let tp = sp / cp;
    Matrix3::new(1.0, sr * tp, cr * tp, 0.0, cr, -sr, 0.0, sr / cp, cr / cp)
}

/// `f(x)`: the state after `dt` seconds (angles wrapped).
pub fn transition(x: &StateVector, dt: f64) -> StateVector {
    transition_with(x, &Trig::of(x), dt)
}

/// [`transition`] with the prior angles' trigonometry supplied.
pub fn transition_with(x: &StateVector, t: &Trig, dt: f64) -> StateVector {
    let r = t.rotation();
    let e = t.euler_rate();
    let v = x.fixed_rows::<3>(LINEAR_VELOCITY).into_owned();
    let w = x.fixed_rows::<3>(ANGULAR_VELOCITY).into_owned();
    let a = x.fixed_rows::<3>(LINEAR_ACCELERATION).into_owned();
    let mut out = *x;
    let dpos = r * (v * dt + a * (0.5 * dt * dt));
    let dang = e * w * dt;
    for k in 0..3 {
        out[POSITION + k] += dpos[k];
        out[ORIENTATION + k] += dang[k];
        out[LINEAR_VELOCITY + k] += a[k] * dt;
    }
    wrap_state_angles(&mut out);
    out
}

/// The Jacobian blocks of [`transition`] at prior `x`.
pub fn jacobian_blocks(x: &StateVector, dt: f64) -> JacobianBlocks {
    jacobian_blocks_with(x, &Trig::of(x), dt)
}

/// [`jacobian_blocks`] with the prior angles' trigonometry supplied.
pub fn jacobian_blocks_with(x: &StateVector, t: &Trig, dt: f64) -> JacobianBlocks {
    let Trig {
        sr,
        cr,
        sp,
        cp,
        sy,
        cy,
    } = *t;
    let r = t.rotation();
    let v = Vector3::new(x[VX], x[VY], x[VZ]);
    let a = Vector3::new(x[AX], x[AY], x[AZ]);
    let u = v * dt + a * (0.5 * dt * dt);
    let (ux, uy, uz) = (u[0], u[1], u[2]);
    // ∂(R·u)/∂(φ, θ, ψ), written out
    let pos_ang = Matrix3::new(
        (cy * sp * cr + sy * sr) * uy + (-cy * sp * sr + sy * cr) * uz,
        -cy * sp * ux + cy * cp * sr * uy + cy * cp * cr * uz,
        -sy * cp * ux + (-sy * sp * sr - cy * cr) * uy + (-sy * sp * cr + cy * sr) * uz,
        (sy * sp * cr - cy * sr) * uy + (-sy * sp * sr - cy * cr) * uz,
        -sy * sp * ux + sy * cp * sr * uy + sy * cp * cr * uz,
        cy * cp * ux + (cy * sp * sr - sy * cr) * uy + (cy * sp * cr + sy * sr) * uz,
        cp * cr * uy - cp * sr * uz,
        -cp * ux - sp * sr * uy - sp * cr * uz,
        0.0,
    );
    let (q, rr) = (x[VPITCH], x[VYAW]);
    // one division: 1/cos θ
    let ic = 1.0 / cp;
    let tp = sp * ic;
    let ic2 = ic * ic;
    let mut ang_ang = Matrix3::zeros();
    ang_ang[(0, 0)] = (cr * tp * q - sr * tp * rr) * dt;
    ang_ang[(0, 1)] = (sr * q + cr * rr) * ic2 * dt;
    ang_ang[(1, 0)] = (-sr * q - cr * rr) * dt;
    ang_ang[(2, 0)] = (cr * q - sr * rr) * ic * dt;
    ang_ang[(2, 1)] = (sr * q + cr * rr) * sp * ic2 * dt;
    let e = Matrix3::new(1.0, sr * tp, cr * tp, 0.0, cr, -sr, 0.0, sr * ic, cr * ic);
    JacobianBlocks {
        pos_ang,
        pos_vel: r * dt,
        pos_acc: r * (0.5 * dt * dt),
        ang_ang,
        ang_rate: e * dt,
        dt,
    }
}

/// [`transition`] from the blocks of the Jacobian at the same angles and step (they hold
/// `R·Δ`, `½R·Δ²` and `E·Δ`, which depend on the angles and Δ only, so `x` may carry other
/// velocities than the state the blocks were taken at): `pos += (R·Δ)·v + (½R·Δ²)·a`,
/// `ang += (E·Δ)·ω`, `v += Δ·a`, angles wrapped. Equal to [`transition`] up to rounding.
pub fn transition_from_blocks(x: &StateVector, j: &JacobianBlocks) -> StateVector {
    let v = x.fixed_rows::<3>(LINEAR_VELOCITY).into_owned();
    let w = x.fixed_rows::<3>(ANGULAR_VELOCITY).into_owned();
    let a = x.fixed_rows::<3>(LINEAR_ACCELERATION).into_owned();
    let dpos = j.pos_vel * v + j.pos_acc * a;
    let dang = j.ang_rate * w;
    let mut out = *x;
    for k in 0..3 {
        out[POSITION + k] += dpos[k];
        out[ORIENTATION + k] += dang[k];
        out[LINEAR_VELOCITY + k] += a[k] * j.dt;
    }
    wrap_state_angles(&mut out);
    out
}

/// The dense Jacobian (for tests and reference implementations).
pub fn jacobian_dense(j: &JacobianBlocks) -> StateCovariance {
    let mut m = StateCovariance::identity();
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&j.pos_ang);
    m.fixed_view_mut::<3, 3>(0, 6).copy_from(&j.pos_vel);
    m.fixed_view_mut::<3, 3>(0, 12).copy_from(&j.pos_acc);
    m.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(j.ang_ang + Matrix3::identity()));
    m.fixed_view_mut::<3, 3>(3, 9).copy_from(&j.ang_rate);
    m.fixed_view_mut::<3, 3>(6, 12)
        .copy_from(&(Matrix3::identity() * j.dt));
    m
}

/// `P ← J·P·Jᵀ` using the block structure of J (in place; the result is made exactly
/// symmetric).
pub fn propagate_covariance(p: &mut StateCovariance, j: &JacobianBlocks) {
    // Rows: M = J·P = P + N·P. Row block 0 reads rows 1, 2, 4; row block 1 reads 1, 3;
    // row block 2 reads 4 — updating in the order 0, 1, 2 only ever reads unmodified rows.
    let d0 = j.pos_ang * p.fixed_rows::<3>(3)
        + j.pos_vel * p.fixed_rows::<3>(6)
        + j.pos_acc * p.fixed_rows::<3>(12);
    let d1 = j.ang_ang * p.fixed_rows::<3>(3) + j.ang_rate * p.fixed_rows::<3>(9);
    let d2 = p.fixed_rows::<3>(12) * j.dt;
    {
        let mut r0 = p.fixed_rows_mut::<3>(0);
        r0 += d0;
    }
    {
        let mut r1 = p.fixed_rows_mut::<3>(3);
        r1 += d1;
    }
    {
        let mut r2 = p.fixed_rows_mut::<3>(6);
        r2 += d2;
    }
    // Columns: M·Jᵀ = M + M·Nᵀ, same ordering argument.
    let c0 = p.fixed_columns::<3>(3) * j.pos_ang.transpose()
        + p.fixed_columns::<3>(6) * j.pos_vel.transpose()
        + p.fixed_columns::<3>(12) * j.pos_acc.transpose();
    let c1 = p.fixed_columns::<3>(3) * j.ang_ang.transpose()
        + p.fixed_columns::<3>(9) * j.ang_rate.transpose();
    let c2 = p.fixed_columns::<3>(12) * j.dt;
    {
        let mut k0 = p.fixed_columns_mut::<3>(0);
        k0 += c0;
    }
    {
        let mut k1 = p.fixed_columns_mut::<3>(3);
        k1 += c1;
    }
    {
        let mut k2 = p.fixed_columns_mut::<3>(6);
        k2 += c2;
    }
    symmetrize(p);
}

/// Replaces P by (P + Pᵀ)/2.
pub fn symmetrize(p: &mut StateCovariance) {
    for i in 0..STATE_SIZE {
        for k in (i + 1)..STATE_SIZE {
            let m = 0.5 * (p[(i, k)] + p[(k, i)]);
            p[(i, k)] = m;
            p[(k, i)] = m;
        }
    }
}

/// Process noise: a static Q (a noise *rate*, variance per second) or rl's dynamic variant.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessNoise {
    pub q: StateCovariance,
    /// `dynamic_process_noise_covariance`: scale the pose block by ‖(v, ω)‖².
    pub dynamic: bool,
    diagonal: bool,
    symmetric: bool,
}

impl ProcessNoise {
    pub fn new(q: StateCovariance, dynamic: bool) -> Self {
        let diagonal = (0..STATE_SIZE).all(|i| (0..STATE_SIZE).all(|k| i == k || q[(i, k)] == 0.0));
        let symmetric = q == q.transpose();
        Self {
            q,
            dynamic,
            diagonal,
            symmetric,
        }
    }

    /// Q is exactly symmetric (then adding it keeps an exactly symmetric P so).
    pub fn is_symmetric(&self) -> bool {
        self.symmetric
    }

    /// The factor on the pose block (rows and columns 0–5) of Q at state `x`: `‖(v, ω)‖²`
    /// for the dynamic variant, else 1.
    pub fn pose_scale(&self, x: &StateVector) -> f64 {
        if self.dynamic {
            (VX..=VYAW).map(|i| x[i] * x[i]).sum::<f64>()
        } else {
            1.0
        }
    }

    /// Adds `Δ·Q̃` to P; `x` is the state whose velocities scale the dynamic variant.
    pub fn add_to(&self, p: &mut StateCovariance, x: &StateVector, dt: f64) {
        let s2 = self.pose_scale(x);
        if self.diagonal {
            for i in 0..STATE_SIZE {
                let f = if i < 6 { s2 * dt } else { dt };
                p[(i, i)] += f * self.q[(i, i)];
            }
        } else {
            for i in 0..STATE_SIZE {
                for k in 0..STATE_SIZE {
                    let f = if i < 6 && k < 6 { s2 * dt } else { dt };
                    p[(i, k)] += f * self.q[(i, k)];
                }
            }
        }
    }
}

/// rl's default Q diagonal (`FilterBase`, docs/robot_localization.md §7).
pub const DEFAULT_Q_DIAGONAL: [f64; STATE_SIZE] = [
    0.05, 0.05, 0.06, 0.03, 0.03, 0.06, 0.025, 0.025, 0.04, 0.01, 0.01, 0.02, 0.01, 0.01, 0.015,
];

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn state(v: &[f64]) -> StateVector {
        StateVector::from_column_slice(v)
    }

    #[test]
    fn constant_velocity_straight_line() {
        // yaw 90°: body vx = 2 m/s moves +y in the world: 2·0.5 = 1 m.
        let mut x = StateVector::zeros();
        x[YAW] = std::f64::consts::FRAC_PI_2;
        x[VX] = 2.0;
        let y = transition(&x, 0.5);
        assert_relative_eq!(y[X], 0.0, epsilon = 1e-12);
        assert_relative_eq!(y[Y], 1.0, epsilon = 1e-12);
        assert_relative_eq!(y[VX], 2.0);
    }

    #[test]
    fn constant_acceleration_closed_form() {
        let mut x = StateVector::zeros();
        x[VX] = 1.0;
        x[AX] = 0.4;
        let y = transition(&x, 2.0);
        // s = v t + a t²/2 = 2 + 0.8
        assert_relative_eq!(y[X], 2.8, epsilon = 1e-12);
        assert_relative_eq!(y[VX], 1.8, epsilon = 1e-12);
    }

    #[test]
    fn constant_turn_closes_a_circle() {
        // v = 1 m/s, r = 0.5 rad/s → circle of radius 2 m; after one period back at the origin
        // (first-order integration error shrinks with the step).
        let mut x = StateVector::zeros();
        x[VX] = 1.0;
        x[VYAW] = 0.5;
        let period = 2.0 * std::f64::consts::PI / 0.5;
        let n = 100_000;
        let dt = period / n as f64;
        for _ in 0..n {
            x = transition(&x, dt);
        }
        assert!((x[X].powi(2) + x[Y].powi(2)).sqrt() < 1e-3, "{x}");
        // a quarter turn: position (r, r)
        let mut x2 = StateVector::zeros();
        x2[VX] = 1.0;
        x2[VYAW] = 0.5;
        for _ in 0..n / 4 {
            x2 = transition(&x2, dt);
        }
        assert_relative_eq!(x2[X], 2.0, epsilon = 1e-3);
        assert_relative_eq!(x2[Y], 2.0, epsilon = 1e-3);
    }

    proptest! {
        #[test]
        fn jacobian_matches_finite_differences(
            v in proptest::collection::vec(-1.2f64..1.2, 15), dt in 0.001f64..0.2
        ) {
            let x = state(&v);
            let j = jacobian_dense(&jacobian_blocks(&x, dt));
            let h = 1e-6;
            for c in 0..STATE_SIZE {
                let mut xp = x; xp[c] += h;
                let mut xm = x; xm[c] -= h;
                let fp = transition(&xp, dt);
                let fm = transition(&xm, dt);
                for r in 0..STATE_SIZE {
                    let mut d = fp[r] - fm[r];
                    if is_angle(r) { d = reckon_core::rotation::wrap_angle(d); }
                    let fd = d / (2.0 * h);
                    // rl's Jacobian has no ∂(angle)/∂ψ and ∂θ/∂θ terms beyond identity: exact here
                    prop_assert!((fd - j[(r, c)]).abs() < 1e-5, "J[{},{}] = {} vs fd {}", r, c, j[(r, c)], fd);
                }
            }
        }

        #[test]
        fn structured_propagation_equals_dense(
            v in proptest::collection::vec(-1.2f64..1.2, 15),
            a in proptest::collection::vec(-1.0f64..1.0, 225),
            dt in 0.001f64..0.2
        ) {
            let x = state(&v);
            let blocks = jacobian_blocks(&x, dt);
            let j = jacobian_dense(&blocks);
            let m = StateCovariance::from_column_slice(&a);
            let p0 = m * m.transpose() + StateCovariance::identity() * 0.1;
            let dense = j * p0 * j.transpose();
            let mut p = p0;
            propagate_covariance(&mut p, &blocks);
            prop_assert!((p - dense).abs().max() < 1e-10);
            prop_assert_eq!(p, p.transpose());
        }
    }

    #[test]
    fn small_sin_cos_matches_library() {
        for k in -2000..=2000 {
            let h = k as f64 * 1.3e-4 + 1e-9;
            let (s, c) = sin_cos_small(h);
            assert!((s - h.sin()).abs() <= 2.0 * f64::EPSILON * h.abs(), "{h}");
            assert!((c - h.cos()).abs() <= 2.0 * f64::EPSILON, "{h}");
        }
        assert_eq!(sin_cos_small(0.0), (0.0, 1.0));
        assert_eq!(sin_cos_small(1.0), 1.0f64.sin_cos());
    }

    proptest! {
        #[test]
        fn shifted_trig_equals_trig_of_shifted_angles(
            v in proptest::collection::vec(-3.0f64..3.0, 3),
            h in proptest::collection::vec(-0.2f64..0.2, 3),
            sign in prop_oneof![Just(1.0f64), Just(-1.0)],
        ) {
            let mut x = StateVector::zeros();
            let mut y = StateVector::zeros();
            for k in 0..3 {
                x[ROLL + k] = v[k];
                y[ROLL + k] = v[k] + sign * h[k];
            }
            let sc = [sin_cos_small(h[0]), sin_cos_small(h[1]), sin_cos_small(h[2])];
            let a = Trig::of(&x).shifted(&sc, sign);
            let b = Trig::of(&y);
            for (p, q) in [(a.sr, b.sr), (a.cr, b.cr), (a.sp, b.sp), (a.cp, b.cp), (a.sy, b.sy), (a.cy, b.cy)] {
                prop_assert!((p - q).abs() < 1e-15, "{} vs {}", p, q);
            }
        }
    }

    proptest! {
        #[test]
        fn trig_cache_equals_trig_of(
            start in proptest::collection::vec(-3.1f64..3.1, 3),
            steps in proptest::collection::vec(-0.02f64..0.02, 3 * 40),
        ) {
            let mut cache = TrigCache::default();
            let mut x = StateVector::zeros();
            for k in 0..3 {
                x[ROLL + k] = start[k];
            }
            for step in steps.chunks(3) {
                for k in 0..3 {
                    x[ROLL + k] += step[k];
                }
                let a = cache.of(&x);
                let b = Trig::of(&x);
                for (p, q) in [(a.sr, b.sr), (a.cr, b.cr), (a.sp, b.sp), (a.cp, b.cp), (a.sy, b.sy), (a.cy, b.cy)] {
                    prop_assert!((p - q).abs() <= 4.0 * f64::EPSILON, "{} vs {}", p, q);
                }
            }
        }
    }

    proptest! {
        #[test]
        fn transition_from_blocks_equals_transition(
            v in proptest::collection::vec(-1.2f64..1.2, 15),
            w in proptest::collection::vec(-2.0f64..2.0, 9),
            dt in 0.001f64..0.2,
        ) {
            let x = state(&v);
            let blocks = jacobian_blocks(&x, dt);
            // other velocities, rates and accelerations at the same angles (as after control)
            let mut y = x;
            for k in 0..9 {
                y[LINEAR_VELOCITY + k] = w[k];
            }
            let a = transition_from_blocks(&y, &blocks);
            let b = transition(&y, dt);
            for i in 0..STATE_SIZE {
                let d = if is_angle(i) { reckon_core::rotation::wrap_angle(a[i] - b[i]) } else { a[i] - b[i] };
                prop_assert!(d.abs() < 1e-14, "{}: {} vs {}", i, a[i], b[i]);
            }
        }
    }

    #[test]
    fn trig_cache_rebases_far_and_nan_angles() {
        let mut cache = TrigCache::default();
        let mut x = StateVector::zeros();
        x[YAW] = 1.0;
        assert_eq!(cache.of(&x), Trig::of(&x));
        // a jump beyond the reach (and a wrap through ±π) re-bases on the library values
        x[YAW] = -3.1;
        assert_eq!(cache.of(&x), Trig::of(&x));
        x[YAW] = f64::NAN;
        assert!(cache.of(&x).sy.is_nan());
        x[YAW] = 0.5;
        assert_eq!(cache.of(&x), Trig::of(&x));
        // near the base: sin(0.5 + 0.01) by the addition formula, to rounding
        x[YAW] = 0.51;
        assert!((cache.of(&x).sy - 0.51f64.sin()).abs() <= 2.0 * f64::EPSILON);
    }

    #[test]
    fn dynamic_noise_scales_pose_block_only() {
        let q =
            StateCovariance::from_diagonal(&StateVector::from_column_slice(&DEFAULT_Q_DIAGONAL));
        let pn = ProcessNoise::new(q, true);
        let mut x = StateVector::zeros();
        x[VX] = 3.0;
        x[VYAW] = 4.0; // ‖·‖ = 5
        let mut p = StateCovariance::zeros();
        pn.add_to(&mut p, &x, 0.1);
        assert_relative_eq!(p[(X, X)], 25.0 * 0.05 * 0.1, epsilon = 1e-12);
        assert_relative_eq!(p[(VX, VX)], 0.025 * 0.1, epsilon = 1e-12);
        // stationary: the pose block stops growing
        let mut p2 = StateCovariance::zeros();
        pn.add_to(&mut p2, &StateVector::zeros(), 0.1);
        assert_eq!(p2[(YAW, YAW)], 0.0);
        assert_relative_eq!(p2[(AZ, AZ)], 0.0015, epsilon = 1e-15);
    }
}
