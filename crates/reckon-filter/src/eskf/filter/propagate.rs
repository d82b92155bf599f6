//! Propagation: the inertial and planar steps, their transitions `Φ`, process noise, and the
//! inertial covariance kernel.

use nalgebra::{Matrix3, SMatrix, Vector3};
use reckon_core::so3;

use super::{Eskf, GRAVITY, InertialTransition, PlanarInput};
use crate::eskf::state::{ErrVec, N, idx};
use crate::simd::{Kernel, Lanes, dispatch};

impl Eskf {
    /// Inertial propagation over `dt` with raw gyro and accelerometer readings (base frame).
    ///
    /// One half-angle `sin_cos` gives the quaternion increment `Exp(ωΔt)`, its rotation
    /// matrix and `J_r(ωΔt)` (`StepRotation`); the rotation matrix of the nominal attitude
    /// is computed once and shared by the nominal step and the transition.
    pub fn propagate_inertial(
        &mut self,
        gyro_in_base: &Vector3<f64>,
        accel_in_base: &Vector3<f64>,
        dt: f64,
    ) {
        self.propagate_inertial_step(gyro_in_base, accel_in_base, dt, false)
    }

    /// [`Self::propagate_inertial`] at a standstill: the position is held (`p' = p`, and its
    /// rows of `Φ` are the identity: `δp' = δp`). A vehicle at rest does not move, which is
    /// as exact as the zero velocity its update asserts; integrating the velocity estimate
    /// instead would let its small steady residual (the update pulls it towards zero, never
    /// to it) creep into the position over a long stop. Velocity, attitude and biases
    /// propagate as when moving.
    pub fn propagate_inertial_at_rest(
        &mut self,
        gyro_in_base: &Vector3<f64>,
        accel_in_base: &Vector3<f64>,
        dt: f64,
    ) {
        self.propagate_inertial_step(gyro_in_base, accel_in_base, dt, true)
    }

    fn propagate_inertial_step(
        &mut self,
        gyro_in_base: &Vector3<f64>,
        accel_in_base: &Vector3<f64>,
        dt: f64,
        hold_position: bool,
    ) {
        if !(dt > 0.0) || !dt.is_finite() {
            return;
        }
        let r = self.x.rotation();
        let w = self.corrected_rate(gyro_in_base);
        let f = accel_in_base - self.x.accel_bias;
        let step = StepRotation::new(&(w * dt));
        let mut t = self.transition_at(&r, &f, &step, gyro_in_base, dt);
        let a = r * f + Vector3::new(0.0, 0.0, -GRAVITY);
        let v0 = self.x.v_in_world;
        if hold_position {
            t.dt = 0.0;
        } else {
            self.x.p_in_world += v0 * dt + 0.5 * a * dt * dt;
        }
        self.x.v_in_world += a * dt;
        self.x.world_from_base =
            nalgebra::UnitQuaternion::new_normalize(self.x.world_from_base.into_inner() * step.dq);

        if self.active[..9].iter().all(|&a| a) {
            self.apply_inertial_transition(&t);
        } else {
            self.apply_transition(&t.rows());
        }
        self.add_inertial_process_noise(dt);
    }

    /// The blocks of the inertial error-state transition `Φ = I + E` at the current nominal
    /// state (the exact Jacobian of the discrete step of [`Eskf::propagate_inertial`], the
    /// ½Δt² terms and `J_r(ωΔt)` included).
    pub fn inertial_transition(
        &self,
        gyro_in_base: &Vector3<f64>,
        accel_in_base: &Vector3<f64>,
        dt: f64,
    ) -> InertialTransition {
        let r = self.x.rotation();
        let w = self.corrected_rate(gyro_in_base);
        let f = accel_in_base - self.x.accel_bias;
        let step = StepRotation::new(&(w * dt));
        self.transition_at(&r, &f, &step, gyro_in_base, dt)
    }

    /// [`Self::inertial_transition`] from the shared pieces: `r = R(q)`, `f = f_m − b_a`.
    fn transition_at(
        &self,
        r: &Matrix3<f64>,
        f: &Vector3<f64>,
        step: &StepRotation,
        gyro_in_base: &Vector3<f64>,
        dt: f64,
    ) -> InertialTransition {
        let jr = &step.jr;
        let dv_dba = -r * dt;
        let mut dth_dbg = -jr * dt;
        let sz = 1.0 + self.x.gyro_z_scale;
        for i in 0..3 {
            dth_dbg[(i, 2)] *= sz;
        }
        InertialTransition {
            dt,
            dv_dth: dv_dba * so3::hat(f),
            dv_dba,
            dth_dth: step.exp.transpose(),
            dth_dbg,
            dth_ds: jr.column(2) * ((gyro_in_base.z - self.x.gyro_bias.z) * dt),
        }
    }

    /// Adds the diagonal of [`Self::inertial_process_noise`] to `P`.
    fn add_inertial_process_noise(&mut self, dt: f64) {
        let qa = self.noise.accel_noise_density.powi(2) * dt;
        let qg = self.noise.gyro_noise_density.powi(2) * dt;
        let p = self.p.as_mut_slice();
        for i in 0..N {
            if !self.active[i] {
                continue;
            }
            let q = match i {
                0..3 => continue,
                3..6 => qa,
                6..9 => qg,
                _ => self.q_diag[i] * dt,
            };
            p[i * N + i] += q;
        }
    }

    /// Diagonal of the discrete process noise `Q_d` of one inertial step (zero on inactive
    /// states): `σ_a²Δt` on δv, `σ_g²Δt` on δθ, `σ_b²Δt` on the calibration states.
    pub fn inertial_process_noise(&self, dt: f64) -> ErrVec {
        let qa = self.noise.accel_noise_density.powi(2) * dt;
        let qg = self.noise.gyro_noise_density.powi(2) * dt;
        let mut q = ErrVec::zeros();
        for i in 0..3 {
            q[idx::V + i] = qa;
            q[idx::TH + i] = qg;
        }
        for i in idx::BG..N {
            q[i] = self.q_diag[i] * dt;
        }
        for (qi, &on) in q.iter_mut().zip(&self.active) {
            if !on {
                *qi = 0.0;
            }
        }
        q
    }

    /// Planar propagation over `dt` (see the module docs).
    pub fn propagate_planar(&mut self, input: &PlanarInput, dt: f64) {
        if !(dt > 0.0) || !dt.is_finite() || !input.speed.is_finite() || !input.yaw_rate.is_finite()
        {
            return;
        }
        let r0 = self.x.rotation();
        let half = so3::exp_matrix(&Vector3::new(0.0, 0.0, 0.5 * input.yaw_rate * dt));
        let r_mid = r0 * half;
        let u = input.speed;
        let v_b = Vector3::new(u, input.lateral_speed, 0.0);
        self.x.p_in_world += r_mid * v_b * dt;
        let dq = so3::exp(&Vector3::new(0.0, 0.0, input.yaw_rate * dt));
        self.x.world_from_base =
            nalgebra::UnitQuaternion::new_normalize((self.x.world_from_base * dq).into_inner());
        self.x.v_in_world = self.x.rotation() * v_b;

        let mut e = SMatrix::<f64, 9, N>::zeros();
        // δp: −R[v_b]× δθ Δt + R(e_x ∂u/∂δx + e_y ∂v_lat/∂δx) δx Δt.
        let dp_dth = -r_mid * so3::hat(&v_b) * dt;
        let heading = r_mid * Vector3::x();
        let left = r_mid * Vector3::y();
        for i in 0..3 {
            for j in 0..3 {
                e[(idx::P + i, idx::TH + j)] = dp_dth[(i, j)];
            }
            for k in 0..N {
                let c = heading[i] * input.speed_jac[k] + left[i] * input.lateral_jac[k];
                if c != 0.0 {
                    e[(idx::P + i, k)] += c * dt;
                }
            }
        }
        for k in 0..N {
            let jw = input.yaw_rate_jac[k];
            if jw != 0.0 {
                e[(idx::TH + 2, k)] += jw * dt;
            }
        }
        self.apply_transition(&e);

        let qp = Matrix3::from_diagonal(&Vector3::new(input.speed_psd, input.lateral_psd, 0.0));
        let qp_world = r_mid * qp * r_mid.transpose() * dt;
        for i in 0..2 {
            for j in 0..2 {
                self.p[(idx::P + i, idx::P + j)] += qp_world[(i, j)];
            }
        }
        self.p[(idx::TH + 2, idx::TH + 2)] += input.yaw_rate_psd * dt;
        self.add_random_walks(dt);
    }

    /// Turns the heading about z by `yaw` (rad) after the fact: the gyro's integral over a
    /// span the planar steps held (a standstill that turned out to have ended inside it),
    /// with `yaw_jac` its Jacobian `Σ ∂w/∂δx Δt` and `yaw_var` its noise `Σ q_w Δt`. The
    /// velocity and position do not move (the span was propagated at speed 0 or the speed
    /// its steps had), the process noise of the calibration states was added step by step.
    pub fn turn_heading(&mut self, yaw: f64, yaw_jac: &ErrVec, yaw_var: f64) {
        if !yaw.is_finite() || !(yaw_var >= 0.0) || !yaw_jac.iter().all(|v| v.is_finite()) {
            return;
        }
        let dq = so3::exp(&Vector3::new(0.0, 0.0, yaw));
        let v_b = self.x.rotation().transpose() * self.x.v_in_world;
        self.x.world_from_base =
            nalgebra::UnitQuaternion::new_normalize((self.x.world_from_base * dq).into_inner());
        self.x.v_in_world = self.x.rotation() * v_b;
        let mut e = SMatrix::<f64, 9, N>::zeros();
        for k in 0..N {
            e[(idx::TH + 2, k)] = yaw_jac[k];
        }
        self.apply_transition(&e);
        self.p[(idx::TH + 2, idx::TH + 2)] += yaw_var;
    }

    fn add_random_walks(&mut self, dt: f64) {
        for i in idx::BG..N {
            self.p[(i, i)] += self.q_diag[i] * dt;
        }
    }

    /// `P ← Φ P Φᵀ` with `Φ = I + E`, `E` non-zero only in the first nine rows (the kinematic
    /// block `a = 0..9`; the calibration block `b = 9..N` has `Φ_bb = I`, `Φ_ba = 0`).
    ///
    /// With `Wᵀ = P Φ_aᵀ` (N×9: `Wᵀ[:, r] = P[:, r] + Σ_j E[r, j] P[:, j]`, contiguous column
    /// axpys over the non-zeros of `E`):
    /// `P'_ba = Wᵀ[b, :]`, `P'_aa = Φ_a Wᵀ` (9×9: the same axpys on the 9-long columns of `W`),
    /// `P'_bb = P_bb`. Inactive rows/columns of `E` are skipped (their `P` rows are zero).
    pub(crate) fn apply_transition(&mut self, e: &SMatrix<f64, 9, N>) {
        let mut nz: [(u8, u8, f64); 9 * N] = [(0, 0, 0.0); 9 * N];
        let mut n = 0;
        for r in 0..9 {
            if !self.active[r] {
                continue;
            }
            for j in 0..N {
                let c = e[(r, j)];
                if c != 0.0 && self.active[j] {
                    nz[n] = (r as u8, j as u8, c);
                    n += 1;
                }
            }
        }
        let nz = &nz[..n];
        // Wᵀ = P Φ_aᵀ.
        let mut wt: SMatrix<f64, N, 9> = self.p.fixed_columns::<9>(0).into_owned();
        for &(r, j, c) in nz {
            wt.column_mut(r as usize)
                .axpy(c, &self.p.column(j as usize), 1.0);
        }
        // P'_aa = Φ_a Wᵀ, column-wise on W = (Wᵀ)ᵀ (9×N).
        let w: SMatrix<f64, 9, N> = wt.transpose();
        let mut paa: SMatrix<f64, 9, 9> = w.fixed_columns::<9>(0).into_owned();
        for &(r, j, c) in nz {
            paa.column_mut(r as usize)
                .axpy(c, &w.column(j as usize), 1.0);
        }
        self.write_kinematic_blocks(&paa, &w);
    }

    /// `P ← Φ P Φᵀ` for the inertial transition. `Φ_a` (the nine kinematic rows) only reads
    /// the first 16 states (`C = ∂δv/∂δθ`, `D = ∂δv/∂δb_a`; the δp rows of `E` are
    /// `(Δt I, ½Δt C, ½Δt D)`), so with `x` a 16-vector ([`KinematicRows::apply`]):
    /// ```text
    /// δv_i' = x_v,i + (C x_θ + D x_ba)_i,   δp_i' = x_p,i + Δt x_v,i + ½Δt (C x_θ + D x_ba)_i
    /// δθ_i' = (Exp(ωΔt)ᵀ x_θ + (∂δθ/∂δb_g) x_bg)_i + (∂δθ/∂δs)_i x_s
    /// ```
    /// `Wᵀ = P Φ_aᵀ` (N×9) is that map on each of the N rows of `P[:, 0..16]` (one fused pass,
    /// vectorised over the rows), `P'_aa = Φ_a Wᵀ` the same map on the nine columns of
    /// `Wᵀ[0..16, :]`. Requires every state of `0..9` active; identical to
    /// [`Self::apply_transition`] with [`InertialTransition::rows`] in exact arithmetic.
    fn apply_inertial_transition(&mut self, t: &InertialTransition) {
        let k = KinematicRows::new(t);
        dispatch(InertialKernel(self.p.as_mut_slice(), &k));
    }

    /// Writes `P'_aa` (symmetrised) and `P'_ba = Wᵀ[b, :]`, `P'_ab = W[:, b]` into `P`.
    fn write_kinematic_blocks(&mut self, paa: &SMatrix<f64, 9, 9>, w: &SMatrix<f64, 9, N>) {
        let p = self.p.as_mut_slice();
        for j in 0..9 {
            for i in 0..9 {
                p[j * N + i] = 0.5 * (paa[(i, j)] + paa[(j, i)]);
            }
        }
        let ws = w.as_slice();
        for j in 9..N {
            for i in 0..9 {
                let v = ws[j * 9 + i];
                p[j * N + i] = v;
                p[i * N + j] = v;
            }
        }
    }
}

/// `Exp(φ)` of one propagation step as quaternion and matrix, and `J_r(φ)`, from one
/// half-angle `sin_cos` (`sin θ = 2 sin(θ/2) cos(θ/2)`, `1 − cos θ = 2 sin²(θ/2)`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepRotation {
    pub dq: nalgebra::Quaternion<f64>,
    pub exp: Matrix3<f64>,
    pub jr: Matrix3<f64>,
}

impl StepRotation {
    pub fn new(phi: &Vector3<f64>) -> Self {
        let theta2 = phi.norm_squared();
        let k = so3::hat(phi);
        let k2 = k * k;
        if theta2 < 1e-16 {
            // Series to O(θ³): exact in double precision at |φ| < 1e-8.
            let exp = Matrix3::identity() + k + 0.5 * k2;
            let jr = Matrix3::identity() - 0.5 * k + k2 / 6.0;
            let dq = nalgebra::Quaternion::new(
                1.0 - theta2 / 8.0,
                0.5 * phi.x,
                0.5 * phi.y,
                0.5 * phi.z,
            );
            return Self { dq, exp, jr };
        }
        let theta = theta2.sqrt();
        let (sh, ch) = (0.5 * theta).sin_cos();
        let sin = 2.0 * sh * ch;
        let one_minus_cos = 2.0 * sh * sh;
        let a = sin / theta;
        let b = one_minus_cos / theta2;
        let c = (theta - sin) / (theta2 * theta);
        let exp = Matrix3::identity() + a * k + b * k2;
        let jr = Matrix3::identity() - b * k + c * k2;
        let v = phi * (sh / theta);
        let dq = nalgebra::Quaternion::new(ch, v.x, v.y, v.z);
        Self { dq, exp, jr }
    }
}

/// The nine kinematic rows of the inertial `Φ` on the first 16 states (see
/// [`Eskf::apply_inertial_transition`]).
pub(super) struct KinematicRows {
    dt: f64,
    half_dt: f64,
    c: [[f64; 3]; 3],
    d: [[f64; 3]; 3],
    th: [[f64; 3]; 3],
    bg: [[f64; 3]; 3],
    s: [f64; 3],
}

impl KinematicRows {
    pub(super) fn new(t: &InertialTransition) -> Self {
        let m = |a: &Matrix3<f64>| -> [[f64; 3]; 3] {
            std::array::from_fn(|i| std::array::from_fn(|j| a[(i, j)]))
        };
        Self {
            dt: t.dt,
            half_dt: 0.5 * t.dt,
            c: m(&t.dv_dth),
            d: m(&t.dv_dba),
            th: m(&t.dth_dth),
            bg: m(&t.dth_dbg),
            s: [t.dth_ds.x, t.dth_ds.y, t.dth_ds.z],
        }
    }

    /// `Φ_a[:, 0..16] x` on `B` lanes at once (`x[j][l]`: state `j` of lane `l`), the
    /// same operations per lane as [`Self::apply`], written lane-wise so they vectorise.
    #[inline(always)]
    fn apply_lanes<const B: usize>(&self, x: [&[f64; B]; 16], y: [&mut [f64; B]; 9]) {
        let [y0, y1, y2, y3, y4, y5, y6, y7, y8] = y;
        let yp = [y0, y1, y2];
        let yv = [y3, y4, y5];
        let yth = [y6, y7, y8];
        let (xth, xba, xbg, xs) = (
            &x[idx::TH..idx::TH + 3],
            &x[idx::BA..idx::BA + 3],
            &x[idx::BG..idx::BG + 3],
            x[idx::SGZ],
        );
        for i in 0..3 {
            let (c, d, th, bg, si) = (&self.c[i], &self.d[i], &self.th[i], &self.bg[i], self.s[i]);
            let (xp, xv) = (x[idx::P + i], x[idx::V + i]);
            for l in 0..B {
                let dv = c[0] * xth[0][l]
                    + c[1] * xth[1][l]
                    + c[2] * xth[2][l]
                    + (d[0] * xba[0][l] + d[1] * xba[1][l] + d[2] * xba[2][l]);
                yv[i][l] = xv[l] + dv;
                yp[i][l] = xp[l] + self.dt * xv[l] + self.half_dt * dv;
                yth[i][l] = th[0] * xth[0][l]
                    + th[1] * xth[1][l]
                    + th[2] * xth[2][l]
                    + (bg[0] * xbg[0][l] + bg[1] * xbg[1][l] + bg[2] * xbg[2][l])
                    + si * xs[l];
            }
        }
    }

    /// `Φ_a[:, 0..16] x`.
    #[inline(always)]
    fn apply(&self, x: &[f64; 16]) -> [f64; 9] {
        let (xp, xv, xth) = (
            &x[idx::P..idx::P + 3],
            &x[idx::V..idx::V + 3],
            &x[idx::TH..idx::TH + 3],
        );
        let (xbg, xba, xs) = (
            &x[idx::BG..idx::BG + 3],
            &x[idx::BA..idx::BA + 3],
            x[idx::SGZ],
        );
        let mut y = [0.0f64; 9];
        for i in 0..3 {
            let (c, d, th, bg) = (&self.c[i], &self.d[i], &self.th[i], &self.bg[i]);
            let dv = c[0] * xth[0]
                + c[1] * xth[1]
                + c[2] * xth[2]
                + (d[0] * xba[0] + d[1] * xba[1] + d[2] * xba[2]);
            y[idx::V + i] = xv[i] + dv;
            y[idx::P + i] = xp[i] + self.dt * xv[i] + self.half_dt * dv;
            y[idx::TH + i] = th[0] * xth[0]
                + th[1] * xth[1]
                + th[2] * xth[2]
                + (bg[0] * xbg[0] + bg[1] * xbg[1] + bg[2] * xbg[2])
                + self.s[i] * xs;
        }
        y
    }
}

/// [`inertial_kernel`] as a [`Kernel`]: the same IEEE operations on every backend (no FMA
/// contraction), so the wider builds give the portable build's bits.
pub(super) struct InertialKernel<'a>(pub(super) &'a mut [f64], pub(super) &'a KinematicRows);

impl Kernel for InertialKernel<'_> {
    type Output = ();
    #[inline(always)]
    fn apply<B: Lanes>(self, _: B) {
        inertial_kernel(self.0, self.1)
    }
}

/// The rows of `Wᵀ` computed at once: N rounded up to whole 8-lane vectors.
const LANES: usize = N.div_ceil(8) * 8;

/// `P ← Φ P Φᵀ` (before `Q_d`) for the nine kinematic rows `k` on the column-major N×N `p`;
/// see [`Eskf::apply_inertial_transition`].
#[inline(always)]
pub(super) fn inertial_kernel(p: &mut [f64], k: &KinematicRows) {
    // Wᵀ, column-major N×9, computed on `LANES` rows: the rows past N read the head of the
    // next column (columns 0..16 have one) and are dropped, so every vector is whole.
    let mut wt = [[0.0f64; LANES]; 9];
    {
        let c: [&[f64; LANES]; 16] = each_column!(j in 0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 => {
            p[j * N..j * N + LANES]
                .try_into()
                .expect("LANES rows from column j < 16")
        });
        let [w0, w1, w2, w3, w4, w5, w6, w7, w8] = &mut wt;
        k.apply_lanes::<LANES>(c, [w0, w1, w2, w3, w4, w5, w6, w7, w8]);
    }
    // P'_aa (transposed, symmetrised on write).
    let mut paa = [[0.0f64; 9]; 9];
    for (pc, wc) in paa.iter_mut().zip(&wt) {
        let x: [f64; 16] = wc[..16].try_into().expect("LANES ≥ 16");
        *pc = k.apply(&x);
    }
    for j in 0..9 {
        for i in 0..9 {
            p[j * N + i] = 0.5 * (paa[i][j] + paa[j][i]);
        }
        p[j * N + 9..(j + 1) * N].copy_from_slice(&wt[j][9..N]);
        for i in 9..N {
            p[i * N + j] = wt[j][i];
        }
    }
}
