//! The ESKF core: propagation, the generic measurement update (Joseph form), injection and
//! reset. Plain math over fixed-size nalgebra types; no I/O.
//!
//! **Propagation, inertial mode** (Solà 2017 §5.4, local attitude error, first-order
//! discretisation with step Δt):
//! ```text
//! ω = D(s)(ω_m − b_g),  f = f_m − b_a,  a = R f + g
//! p ← p + v Δt + ½ a Δt²,   v ← v + a Δt,   q ← q ⊗ Exp(ω Δt)
//! δp ← δp + δv Δt − ½R[f]× δθ Δt² − ½R δb_a Δt²
//! δv ← δv − R[f]× δθ Δt − R δb_a Δt                       + v_i,  V_i = σ_a² Δt I
//! δθ ← Exp(ωΔt)ᵀ δθ − J_r(ωΔt)(D δb_g − e_z (ω_m,z − b_g,z) δs) Δt + θ_i,  Θ_i = σ_g² Δt I
//! δb ← δb + w_i,  W_i = σ_b² Δt I   (random walks of every calibration state)
//! ```
//! σ_a, σ_g are the continuous noise densities (m/s²/√Hz, rad/s/√Hz) and σ_b the random-walk
//! densities, so `Q_d = σ²·Δt` (docs/sensor-models.md §1.3).
//!
//! **Propagation, planar mode** (no accelerometer): the wheels give the forward speed `u` and
//! the gyro (or, without a gyro, the wheels) the yaw rate `w`; the body velocity is
//! `v_b = (u, c_β u² w, 0)` (non-holonomic up to the tyre sideslip), so
//! ```text
//! p ← p + R(ψ + wΔt/2) v_b Δt,   q ← q ⊗ Exp(e_z w Δt),   v ← R v_b
//! δp ← δp − R[v_b]× δθ Δt + R (∂v_b/∂δx) δx Δt + n_p,     N_p = R diag(q_u, q_lat, 0) Rᵀ Δt
//! δθ ← Exp(e_z wΔt)ᵀ δθ + e_z (∂w/∂δx) δx Δt + n_θ,       N_θ = q_w Δt (z only)
//! ```
//! At standstill `u = 0` and `q_u = q_lat = 0`: the position covariance does not grow.
//!
//! **Covariance propagation** `P ← Φ P Φᵀ + Q_d` exploits `Φ = I + E` with `E` non-zero only in
//! the nine kinematic rows: only `P_aa` (9×9) and `P_ab` (9×13) change, computed with one fused
//! pass of the nine rows of `Φ` over the rows of `P` (inertial: `Φ_a` reads only the first 16
//! states) or sparse axpys (planar), O(9·N·nnz) instead of the dense O(N³); `Q_d` is diagonal
//! (planar: one 2×2 position block). One half-angle `sin_cos` per step gives `Exp(ωΔt)` (as
//! quaternion and matrix) and `J_r(ωΔt)`.
//!
//! **Update** of a constraint `r(x) = 0 + noise` (every measurement below is written so):
//! `ν = −r(x̂)`, `S = HPHᵀ + R`, `K = PHᵀS⁻¹`, `δx = Kν`. The covariance is updated in the
//! square-root form of the optimal-gain update: with `U = PHᵀ` (gathered over the non-zero
//! columns of `H` only: the measurement Jacobians touch a handful of states), `S = LLᵀ`
//! (Cholesky) and `W = UL⁻ᵀ`,
//! ```text
//! K = W L⁻¹,   δx = W (L⁻¹ν),   NIS = |L⁻¹ν|²,   P ← P − W Wᵀ
//! ```
//! For the optimal `K` this equals the Joseph form `(I − KH)P(I − KH)ᵀ + KRKᵀ` in exact
//! arithmetic: expanded it reads `P − KUᵀ − UKᵀ + KSKᵀ` and `KSKᵀ = KUᵀ = UKᵀ = WWᵀ`. It costs
//! one rank-M pass over `P` instead of two, keeps `P` symmetric bit for bit (entries `ij` and
//! `ji` subtract the same products in the same order) and matches the dense Joseph product to
//! rounding (property test). The trade-off: the expanded Joseph sum cancels an error in the
//! computed gain to first order, `P − WWᵀ` does not, so with an ill-conditioned `S` (nearly
//! dependent rows, tiny noise) it can lose positive definiteness a little sooner. An inflated
//! gate (`S ← λS`) scales `W` and `L⁻¹ν` by `1/√λ`.
//!
//! **Kernels.** The hot loops (the inertial covariance pass, the `PHᵀ` gather, `P − WWᵀ`) are
//! plain fixed-size array code, run as `crate::simd::Kernel`s: compiled for each SIMD
//! backend and the best chosen at run time, the same IEEE operations on wider vectors (no FMA
//! contraction), so the results are bit for bit those of the portable build (property test
//! `avx_kernels_equal_portable_bit_for_bit`).
//!
//! **Injection and reset** (Solà 2017 §7.2, eqs. 284–287): `x ← x ⊞ δx`, `δx ← 0`,
//! `P ← G P Gᵀ` with `G = diag(I, I, I − [½δθ]×, I, …)`.

mod propagate;
mod update;

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use reckon_core::so3;

use super::state::{ErrCov, ErrVec, N, NominalState, idx};

pub use reckon_core::GRAVITY;

/// How the nominal state is propagated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Propagation {
    /// Gyro + accelerometer strapdown; wheels are measurements.
    Inertial,
    /// Planar: forward speed from the wheels, yaw rate from the gyro (or the wheels).
    Planar,
}

/// Wheel-radius-scale states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WheelScaleMode {
    /// Not estimated.
    Off,
    /// One scale for both wheels (state `k_L`; `k_R ≡ k_L`).
    Common,
    /// Left and right scales.
    LeftRight,
}

/// Which calibration states are estimated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CalibrationMask {
    pub gyro_bias: bool,
    pub accel_bias: bool,
    pub gyro_z_scale: bool,
    pub wheel_scale: WheelScaleMode,
    pub track_width: bool,
    pub steering: bool,
    pub sideslip: bool,
}

impl Default for CalibrationMask {
    fn default() -> Self {
        Self {
            gyro_bias: true,
            accel_bias: true,
            gyro_z_scale: true,
            wheel_scale: WheelScaleMode::Common,
            track_width: false,
            steering: false,
            sideslip: true,
        }
    }
}

impl CalibrationMask {
    /// Every calibration state on (left/right wheel scales).
    pub fn all() -> Self {
        Self {
            gyro_bias: true,
            accel_bias: true,
            gyro_z_scale: true,
            wheel_scale: WheelScaleMode::LeftRight,
            track_width: true,
            steering: true,
            sideslip: true,
        }
    }
}

/// Continuous-time noise densities (per √Hz) of the propagation and the random walks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProcessNoise {
    /// Gyro white noise density σ_g (rad/s/√Hz).
    pub gyro_noise_density: f64,
    /// Accelerometer white noise density σ_a (m/s²/√Hz).
    pub accel_noise_density: f64,
    /// Gyro bias random walk σ_bg (rad/s²/√Hz).
    pub gyro_random_walk: f64,
    /// Accelerometer bias random walk σ_ba (m/s³/√Hz).
    pub accel_random_walk: f64,
    /// Random walk of the gyro z scale correction (1/√s).
    pub gyro_scale_random_walk: f64,
    /// Random walk of the wheel-radius scales (1/√s).
    pub wheel_scale_random_walk: f64,
    /// Random walk of the effective track width (m/√s).
    pub track_random_walk: f64,
    /// Random walk of the steering offset (rad/√s).
    pub steer_offset_random_walk: f64,
    /// Random walk of the steering gain (1/√s).
    pub steer_gain_random_walk: f64,
    /// Random walk of the sideslip coefficient (s²/m/√s).
    pub sideslip_random_walk: f64,
}

/// Nominal vehicle geometry (what the raw wheel data are converted with).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Geometry {
    pub wheel_radius_m: f64,
    pub track_m: f64,
    pub wheelbase_m: f64,
}

impl Default for Geometry {
    /// The thesis vehicle (DESIGN §4).
    fn default() -> Self {
        Self {
            wheel_radius_m: 0.2615475,
            track_m: 1.9904,
            wheelbase_m: 2.8,
        }
    }
}

/// A linearised constraint `r(x) = 0` with `M` rows: value, Jacobian `∂r/∂δx`, noise variances.
#[derive(Debug, Clone, PartialEq)]
pub struct Constraint<const M: usize> {
    pub r: SVector<f64, M>,
    pub h: SMatrix<f64, M, N>,
    pub noise_var: SVector<f64, M>,
}

/// NIS gating: above `inflate_above` the noise is inflated so that the NIS equals the gate
/// (`S ← λS`, `λ = NIS/gate`); above `reject_above` the measurement is dropped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gate {
    pub inflate_above: f64,
    pub reject_above: f64,
}

impl Gate {
    /// No gating.
    pub const OPEN: Gate = Gate {
        inflate_above: f64::INFINITY,
        reject_above: f64::INFINITY,
    };
}

/// What an update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// Applied with the nominal noise; `ln_det` = ln det S of the nominal innovation
    /// covariance (with the NIS, the innovation's log-likelihood).
    Applied { nis: f64, ln_det: f64 },
    /// Applied with inflated noise (`nis`, `ln_det` against the nominal S).
    Inflated { nis: f64, ln_det: f64 },
    /// Dropped by the gate.
    Rejected { nis: f64 },
    /// `S` not positive definite or a non-finite number: dropped.
    Invalid,
}

impl Outcome {
    /// The NIS (against the nominal noise), when computed.
    pub fn nis(&self) -> Option<f64> {
        match self {
            Outcome::Applied { nis, .. }
            | Outcome::Inflated { nis, .. }
            | Outcome::Rejected { nis } => Some(*nis),
            Outcome::Invalid => None,
        }
    }

    /// Negative log-likelihood `½(NIS + ln det S + m ln 2π)` of an applied update's
    /// innovation (`m` its dimension); `None` when nothing was applied.
    pub fn nll(&self, m: usize) -> Option<f64> {
        match self {
            Outcome::Applied { nis, ln_det } | Outcome::Inflated { nis, ln_det } => {
                Some(0.5 * (nis + ln_det + m as f64 * (2.0 * std::f64::consts::PI).ln()))
            }
            _ => None,
        }
    }

    /// True when the state was changed.
    pub fn used(&self) -> bool {
        matches!(self, Outcome::Applied { .. } | Outcome::Inflated { .. })
    }
}

/// Inputs of one planar propagation step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarInput {
    /// Forward speed of the base (m/s) and its Jacobian on the error state.
    pub speed: f64,
    pub speed_jac: ErrVec,
    /// Lateral base speed (sideslip, m/s) and its Jacobian.
    pub lateral_speed: f64,
    pub lateral_jac: ErrVec,
    /// PSD of the forward-speed noise ((m/s)²/Hz) and of the lateral (non-holonomic) noise.
    pub speed_psd: f64,
    pub lateral_psd: f64,
    /// Yaw rate (rad/s), its Jacobian and noise PSD ((rad/s)²/Hz).
    pub yaw_rate: f64,
    pub yaw_rate_jac: ErrVec,
    pub yaw_rate_psd: f64,
}

/// The non-trivial blocks of the inertial error-state transition `Φ = I + E` (see the module
/// docs): `E` is non-zero only in the δp, δv and δθ rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InertialTransition {
    /// Step of the position rows (s): `∂δp/∂δv = Δt I`, `∂δp/∂(δθ, δb_a) = ½Δt ∂δv/∂(δθ,
    /// δb_a)`; 0 when the position is held at a standstill
    /// ([`Eskf::propagate_inertial_at_rest`]).
    pub dt: f64,
    /// `∂δv/∂δθ = −R[f]× Δt`.
    pub dv_dth: Matrix3<f64>,
    /// `∂δv/∂δb_a = −R Δt`.
    pub dv_dba: Matrix3<f64>,
    /// `∂δθ'/∂δθ = Exp(ωΔt)ᵀ` (the diagonal block of Φ itself, not of E).
    pub dth_dth: Matrix3<f64>,
    /// `∂δθ/∂δb_g = −J_r(ωΔt) D Δt`.
    pub dth_dbg: Matrix3<f64>,
    /// `∂δθ/∂δs = J_r(ωΔt) e_z (ω_m,z − b_g,z) Δt`.
    pub dth_ds: Vector3<f64>,
}

impl InertialTransition {
    /// The first nine rows of `E = Φ − I`.
    pub fn rows(&self) -> SMatrix<f64, 9, N> {
        let mut e = SMatrix::<f64, 9, N>::zeros();
        let gamma = self.dth_dth - Matrix3::identity();
        for i in 0..3 {
            e[(idx::P + i, idx::V + i)] = self.dt;
            for j in 0..3 {
                e[(idx::P + i, idx::TH + j)] = 0.5 * self.dv_dth[(i, j)] * self.dt;
                e[(idx::P + i, idx::BA + j)] = 0.5 * self.dv_dba[(i, j)] * self.dt;
                e[(idx::V + i, idx::TH + j)] = self.dv_dth[(i, j)];
                e[(idx::V + i, idx::BA + j)] = self.dv_dba[(i, j)];
                e[(idx::TH + i, idx::TH + j)] = gamma[(i, j)];
                e[(idx::TH + i, idx::BG + j)] = self.dth_dbg[(i, j)];
            }
            e[(idx::TH + i, idx::SGZ)] = self.dth_ds[i];
        }
        e
    }

    /// The dense transition `Φ` (N×N), for checks.
    pub fn matrix(&self) -> SMatrix<f64, N, N> {
        let mut phi = SMatrix::<f64, N, N>::identity();
        let e = self.rows();
        for i in 0..9 {
            for j in 0..N {
                phi[(i, j)] += e[(i, j)];
            }
        }
        phi
    }
}

/// The error-state Kalman filter: nominal state, error covariance and the fixed models.
#[derive(Debug, Clone)]
pub struct Eskf {
    pub x: NominalState,
    pub p: ErrCov,
    pub noise: ProcessNoise,
    pub geometry: Geometry,
    pub mode: Propagation,
    pub mask: CalibrationMask,
    active: [bool; N],
    q_diag: ErrVec,
}

impl Eskf {
    /// Freezes the track width (and the gyro z scale with `gyro_z_scale`) at their current
    /// values (zero covariance, no process noise from now on): what an input found not to be
    /// measured cannot observe.
    pub fn freeze_yaw_rate_calibration(&mut self, gyro_z_scale: bool) {
        self.mask.track_width = false;
        let mut frozen = vec![idx::TRACK];
        if gyro_z_scale {
            self.mask.gyro_z_scale = false;
            frozen.push(idx::SGZ);
        }
        for i in frozen {
            self.active[i] = false;
            self.q_diag[i] = 0.0;
            self.p.row_mut(i).fill(0.0);
            self.p.column_mut(i).fill(0.0);
        }
    }

    /// A filter at `x` with covariance `p0`. States switched off by `mask` or `mode` get zero
    /// covariance and no process noise, so they stay at their value in `x`.
    pub fn new(
        x: NominalState,
        p0: ErrCov,
        noise: ProcessNoise,
        geometry: Geometry,
        mode: Propagation,
        mask: CalibrationMask,
    ) -> Self {
        let mut active = [true; N];
        let planar = mode == Propagation::Planar;
        if planar {
            active[idx::P + 2] = false;
            for i in 0..3 {
                active[idx::V + i] = false;
            }
            active[idx::TH] = false;
            active[idx::TH + 1] = false;
            active[idx::BG] = false;
            active[idx::BG + 1] = false;
        }
        if !mask.gyro_bias {
            for i in 0..3 {
                active[idx::BG + i] = false;
            }
        }
        if !mask.accel_bias || planar {
            for i in 0..3 {
                active[idx::BA + i] = false;
            }
        }
        active[idx::SGZ] = mask.gyro_z_scale;
        active[idx::KL] = mask.wheel_scale != WheelScaleMode::Off;
        active[idx::KR] = mask.wheel_scale == WheelScaleMode::LeftRight;
        active[idx::TRACK] = mask.track_width;
        active[idx::STEER_OFFSET] = mask.steering;
        active[idx::STEER_GAIN] = mask.steering;
        active[idx::SIDESLIP] = mask.sideslip;
        let mut q_diag = ErrVec::zeros();
        for i in 0..3 {
            q_diag[idx::BG + i] = noise.gyro_random_walk.powi(2);
            q_diag[idx::BA + i] = noise.accel_random_walk.powi(2);
        }
        q_diag[idx::SGZ] = noise.gyro_scale_random_walk.powi(2);
        q_diag[idx::KL] = noise.wheel_scale_random_walk.powi(2);
        q_diag[idx::KR] = noise.wheel_scale_random_walk.powi(2);
        q_diag[idx::TRACK] = noise.track_random_walk.powi(2);
        q_diag[idx::STEER_OFFSET] = noise.steer_offset_random_walk.powi(2);
        q_diag[idx::STEER_GAIN] = noise.steer_gain_random_walk.powi(2);
        q_diag[idx::SIDESLIP] = noise.sideslip_random_walk.powi(2);
        let mut p = p0;
        for i in 0..N {
            if !active[i] {
                q_diag[i] = 0.0;
                p.row_mut(i).fill(0.0);
                p.column_mut(i).fill(0.0);
            }
        }
        let mut f = Self {
            x,
            p,
            noise,
            geometry,
            mode,
            mask,
            active,
            q_diag,
        };
        f.tie_common_scale();
        f.symmetrize();
        f
    }

    /// Whether error-state component `i` is estimated.
    pub fn is_active(&self, i: usize) -> bool {
        self.active.get(i).copied().unwrap_or(false)
    }

    /// In common wheel-scale mode, `k_R` follows `k_L`.
    fn tie_common_scale(&mut self) {
        if self.mask.wheel_scale == WheelScaleMode::Common {
            self.x.wheel_scale_right = self.x.wheel_scale_left;
        }
    }

    /// Folds a Jacobian written on `(k_L, k_R)` onto the active wheel-scale states.
    pub fn fold_scale_jac(&self, j: &mut ErrVec) {
        if self.mask.wheel_scale == WheelScaleMode::Common {
            j[idx::KL] += j[idx::KR];
            j[idx::KR] = 0.0;
        }
    }

    /// Corrected angular rate in base, `D(s)(ω_m − b_g)`.
    pub fn corrected_rate(&self, gyro_in_base: &Vector3<f64>) -> Vector3<f64> {
        let mut w = gyro_in_base - self.x.gyro_bias;
        w.z *= 1.0 + self.x.gyro_z_scale;
        w
    }

    /// `P ← P + A` on the estimated components (`A` symmetric PSD: an uncertainty the state
    /// takes on, as a frame solved with an error of its own).
    pub fn add_covariance(&mut self, a: &SMatrix<f64, N, N>) {
        for j in 0..N {
            for i in 0..N {
                if self.is_active(i) && self.is_active(j) && a[(i, j)].is_finite() {
                    self.p[(i, j)] += a[(i, j)];
                }
            }
        }
        self.symmetrize();
    }

    /// Makes `P` exactly symmetric.
    pub fn symmetrize(&mut self) {
        let p = self.p.as_mut_slice();
        for j in 0..N {
            for i in (j + 1)..N {
                let m = 0.5 * (p[j * N + i] + p[i * N + j]);
                p[j * N + i] = m;
                p[i * N + j] = m;
            }
        }
    }

    /// Smallest eigenvalue of `P` (for checks; O(N³)).
    pub fn min_eigenvalue(&self) -> f64 {
        self.p
            .symmetric_eigenvalues()
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
    }
}

/// Column `k` of the column-major N×N slice `p`.
#[inline(always)]
fn column(p: &[f64], k: usize) -> &[f64; N] {
    p[k * N..(k + 1) * N]
        .try_into()
        .expect("column of an N×N matrix")
}

/// Reset Jacobian block for the attitude error, `G_θ = I − [½δθ]×` (Solà 2017 eq. 287).
pub fn reset_jacobian(dth: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::identity() - so3::hat(&(0.5 * dth))
}

#[cfg(test)]
mod tests {
    //! The fast kernels against the plain nalgebra formulas.
    use super::propagate::{InertialKernel, KinematicRows, StepRotation, inertial_kernel};
    use super::update::{Gather, SubtractOuter, gather_impl, subtract_outer_impl};
    use super::*;
    use crate::test_support::{backends, run_on};
    use proptest::prelude::*;

    fn noise() -> ProcessNoise {
        ProcessNoise {
            gyro_noise_density: 1.2e-4,
            accel_noise_density: 6e-4,
            gyro_random_walk: 3.9e-6,
            accel_random_walk: 2e-5,
            gyro_scale_random_walk: 1e-7,
            wheel_scale_random_walk: 1e-6,
            track_random_walk: 1e-6,
            steer_offset_random_walk: 1e-7,
            steer_gain_random_walk: 1e-7,
            sideslip_random_walk: 1e-6,
        }
    }

    /// A filter with random PSD `P = A Aᵀ` (then masked by `mode`/`mask` in `Eskf::new`).
    fn filter_with(a: &[f64], mode: Propagation, mask: CalibrationMask) -> Eskf {
        let a = ErrCov::from_iterator(a.iter().copied());
        let mut x = NominalState::new(2.0);
        x.world_from_base = reckon_core::rotation::quat_from_rpy(0.1, -0.2, 1.3);
        x.v_in_world = Vector3::new(2.0, 0.3, -0.1);
        Eskf::new(
            x,
            a * a.transpose(),
            noise(),
            Geometry::default(),
            mode,
            mask,
        )
    }

    /// Random constraint: each entry of `H` non-zero with probability ~½.
    fn constraint<const M: usize>(
        h: &[f64],
        keep: &[bool],
        r: &[f64],
        var: &[f64],
    ) -> Constraint<M> {
        let mut hm = SMatrix::<f64, M, N>::zeros();
        for m in 0..M {
            for k in 0..N {
                if keep[m * N + k] {
                    hm[(m, k)] = h[m * N + k];
                }
            }
        }
        Constraint {
            r: SVector::from_iterator(r.iter().copied()),
            h: hm,
            noise_var: SVector::from_iterator(var.iter().copied()),
        }
    }

    /// The textbook update: `K = PHᵀS⁻¹` with dense inverses, the Joseph product
    /// `(I − KH)P(I − KH)ᵀ + K R Kᵀ` (`R = λS − HPHᵀ` when inflated), `δx = Kν`, then the reset
    /// `G P Gᵀ` with the dense `G`.
    fn dense_update<const M: usize>(
        f: &Eskf,
        c: &Constraint<M>,
        gate: Gate,
    ) -> (Outcome, ErrVec, ErrCov) {
        let p = f.p;
        let hph = c.h * p * c.h.transpose();
        let s0 = hph + SMatrix::<f64, M, M>::from_diagonal(&c.noise_var);
        let nu = -c.r;
        let s0_inv = s0.try_inverse().unwrap();
        let nis = (nu.transpose() * s0_inv * nu)[(0, 0)];
        if nis > gate.reject_above {
            return (Outcome::Rejected { nis }, ErrVec::zeros(), p);
        }
        let lambda = if nis > gate.inflate_above {
            nis / gate.inflate_above
        } else {
            1.0
        };
        let s = s0 * lambda;
        let k = p * c.h.transpose() * s.try_inverse().unwrap();
        let r_eff = s - hph;
        let ikh = ErrCov::identity() - k * c.h;
        let pp = ikh * p * ikh.transpose() + k * r_eff * k.transpose();
        let dx = k * nu;
        let mut g = ErrCov::identity();
        let dth = Vector3::new(dx[idx::TH], dx[idx::TH + 1], dx[idx::TH + 2]);
        g.fixed_view_mut::<3, 3>(idx::TH, idx::TH)
            .copy_from(&reset_jacobian(&dth));
        // ln det S from nalgebra's Cholesky factor (the update under test has its own)
        let ln_det = s0.cholesky().map_or(f64::NAN, |ch| {
            (0..M).map(|i| 2.0 * ch.l_dirty()[(i, i)].ln()).sum()
        });
        let o = if lambda > 1.0 {
            Outcome::Inflated { nis, ln_det }
        } else {
            Outcome::Applied { nis, ln_det }
        };
        (o, dx, g * pp * g.transpose())
    }

    fn check_update<const M: usize>(
        mut f: Eskf,
        c: Constraint<M>,
        gate: Gate,
    ) -> Result<(), TestCaseError> {
        let (o_ref, dx, p_ref) = dense_update(&f, &c, gate);
        let mut x_ref = f.x.plus(&dx);
        if f.mask.wheel_scale == WheelScaleMode::Common {
            x_ref.wheel_scale_right = x_ref.wheel_scale_left;
        }
        let o = f.correct(&c, gate);
        let (Some(nis), Some(nis_ref)) = (o.nis(), o_ref.nis()) else {
            return Err(TestCaseError::fail(format!("{o:?} vs {o_ref:?}")));
        };
        prop_assert!(
            (nis - nis_ref).abs() <= 1e-9 * nis_ref.max(1.0),
            "{nis} vs {nis_ref}"
        );
        prop_assert_eq!(std::mem::discriminant(&o), std::mem::discriminant(&o_ref));
        // the innovation likelihood: the sparse update's ln det S (from its Cholesky factor)
        // against the dense determinant
        if let (Some(l), Some(l_ref)) = (o.nll(M), o_ref.nll(M)) {
            prop_assert!(
                (l - l_ref).abs() <= 1e-9 * l_ref.abs().max(1.0),
                "{l} vs {l_ref}"
            );
        }
        let scale = p_ref.abs().max();
        let err = (f.p - p_ref).abs().max() / scale;
        prop_assert!(err < 1e-9, "P: relative error {err:e}");
        prop_assert!(f.p == f.p.transpose());
        let dxe = f.x.minus(&x_ref).abs().max() / dx.abs().max().max(1e-300);
        prop_assert!(
            dxe < 1e-9 || f.x.minus(&x_ref).abs().max() < 1e-15,
            "δx: relative error {dxe:e}"
        );
        Ok(())
    }

    fn arb_gate() -> impl Strategy<Value = Gate> {
        prop_oneof![
            Just(Gate::OPEN),
            (0.05f64..2.0).prop_map(|g| Gate {
                inflate_above: g,
                reject_above: f64::INFINITY
            }),
        ]
    }

    proptest! {
        /// `correct` (sparse gather, Cholesky, `P − WWᵀ`) equals the dense Joseph update and
        /// reset, for 1 to 3 rows, random sparsity, open and inflating gates.
        #[test]
        fn update_equals_dense_joseph(
            a in proptest::collection::vec(-1.0f64..1.0, N * N),
            h in proptest::collection::vec(-2.0f64..2.0, 3 * N),
            keep in proptest::collection::vec(proptest::bool::ANY, 3 * N),
            r in proptest::collection::vec(-3.0f64..3.0, 3),
            var in proptest::collection::vec(1e-6f64..1.0, 3),
            planar in proptest::bool::ANY,
            gate in arb_gate(),
        ) {
            let (mode, mask) = if planar {
                (Propagation::Planar, CalibrationMask::default())
            } else {
                (Propagation::Inertial, CalibrationMask::all())
            };
            let f = filter_with(&a, mode, mask);
            check_update(f.clone(), constraint::<1>(&h, &keep, &r[..1], &var[..1]), gate)?;
            check_update(f.clone(), constraint::<2>(&h, &keep, &r[..2], &var[..2]), gate)?;
            check_update(f, constraint::<3>(&h, &keep, &r, &var), gate)?;
        }

        /// The SIMD builds of the kernels (every backend of [`crate::simd`]) give the portable
        /// build's results bit for bit.
        #[test]
        fn avx_kernels_equal_portable_bit_for_bit(
            a in proptest::collection::vec(-1.0f64..1.0, N * N),
            w in proptest::collection::vec(-1.0f64..1.0, 3 * N),
            h in proptest::collection::vec(-2.0f64..2.0, 3 * N),
            gyro in proptest::collection::vec(-1.0f64..1.0, 3),
        ) {
            let f = filter_with(&a, Propagation::Inertial, CalibrationMask::all());
            let w: [[f64; N]; 3] = std::array::from_fn(|m| std::array::from_fn(|i| w[m * N + i]));
            let cols: Vec<usize> = (0..N).filter(|k| k % 3 != 1).collect();
            let hc: [[f64; N]; 3] = std::array::from_fn(|m| std::array::from_fn(|i| h[m * N + i]));
            let t = f.inertial_transition(&Vector3::new(gyro[0], gyro[1], gyro[2]), &Vector3::new(0.1, 0.2, 9.8), 0.01);
            let k = KinematicRows::new(&t);
            for be in backends() {
                let (mut p0, mut p1) = (f.p, f.p);
                subtract_outer_impl(p0.as_mut_slice(), &w);
                run_on(be, SubtractOuter(p1.as_mut_slice(), &w));
                prop_assert!(p0 == p1, "{be:?}");
                let (mut u0, mut u1) = ([[0.0; N]; 3], [[0.0; N]; 3]);
                gather_impl(f.p.as_slice(), &cols, &hc, &mut u0);
                run_on(be, Gather(f.p.as_slice(), &cols, &hc, &mut u1));
                prop_assert!(u0 == u1, "{be:?}");
                let (mut p0, mut p1) = (f.p, f.p);
                inertial_kernel(p0.as_mut_slice(), &k);
                run_on(be, InertialKernel(p1.as_mut_slice(), &k));
                prop_assert!(p0 == p1, "{be:?}");
            }
        }

        /// The shared step rotation equals `so3::exp`, `so3::exp_matrix`, `so3::right_jacobian`,
        /// small angles included.
        #[test]
        fn step_rotation_matches_so3(
            v in proptest::collection::vec(-1.0f64..1.0, 3),
            log_scale in -12.0f64..0.5,
        ) {
            let phi = Vector3::new(v[0], v[1], v[2]) * 10f64.powf(log_scale);
            let st = StepRotation::new(&phi);
            let q = so3::exp(&phi).into_inner();
            prop_assert!((st.dq.coords - q.coords).abs().max() < 1e-14, "{:?} vs {:?}", st.dq, q);
            prop_assert!((st.exp - so3::exp_matrix(&phi)).abs().max() < 1e-14);
            // `so3::right_jacobian` cancels catastrophically in `1 − cos θ` for tiny θ: below
            // θ = 1e-3 the reference is the Taylor series (truncation O(θ⁶)).
            let theta = phi.norm();
            let jr_ref = if theta < 1e-3 {
                let (k, t2) = (so3::hat(&phi), theta * theta);
                Matrix3::identity() - (0.5 - t2 / 24.0 + t2 * t2 / 720.0) * k
                    + (1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0) * k * k
            } else {
                so3::right_jacobian(&phi)
            };
            prop_assert!((st.jr - jr_ref).abs().max() < 1e-12);
        }
    }
}
