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
//! plain fixed-size array code, run as [`crate::simd::Kernel`]s: compiled for each SIMD
//! backend and the best chosen at run time, the same IEEE operations on wider vectors (no FMA
//! contraction), so the results are bit for bit those of the portable build (property test
//! `avx_kernels_equal_portable_bit_for_bit`).
//!
//! **Injection and reset** (Solà 2017 §7.2, eqs. 284–287): `x ← x ⊞ δx`, `δx ← 0`,
//! `P ← G P Gᵀ` with `G = diag(I, I, I − [½δθ]×, I, …)`.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use reckon_core::so3;

use super::state::{ErrCov, ErrVec, N, NominalState, idx};
use crate::simd::{Kernel, Lanes, dispatch};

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
    /// Applied with the nominal noise.
    Applied { nis: f64 },
    /// Applied with inflated noise.
    Inflated { nis: f64 },
    /// Dropped by the gate.
    Rejected { nis: f64 },
    /// `S` not positive definite or a non-finite number: dropped.
    Invalid,
}

impl Outcome {
    /// The NIS (against the nominal noise), when computed.
    pub fn nis(&self) -> Option<f64> {
        match self {
            Outcome::Applied { nis } | Outcome::Inflated { nis } | Outcome::Rejected { nis } => {
                Some(*nis)
            }
            Outcome::Invalid => None,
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
    /// Step (s); `∂δp/∂δv = Δt I`, `∂δp/∂(δθ, δb_a) = ½Δt ∂δv/∂(δθ, δb_a)`.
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
        if !(dt > 0.0) || !dt.is_finite() {
            return;
        }
        let r = self.x.rotation();
        let w = self.corrected_rate(gyro_in_base);
        let f = accel_in_base - self.x.accel_bias;
        let step = StepRotation::new(&(w * dt));
        let t = self.transition_at(&r, &f, &step, gyro_in_base, dt);
        let a = r * f + Vector3::new(0.0, 0.0, -GRAVITY);
        let v0 = self.x.v_in_world;
        self.x.p_in_world += v0 * dt + 0.5 * a * dt * dt;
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
        if !all_finite(c.r.as_slice())
            || !all_finite(c.h.as_slice())
            || !c.noise_var.iter().all(|v| v.is_finite() && *v >= 0.0)
        {
            return Outcome::Invalid;
        }
        // Active columns of H with a non-zero entry.
        let mut cols = [0usize; N];
        let mut nc = 0;
        for k in 0..N {
            if self.active[k] && (0..M).any(|m| c.h[(m, k)] != 0.0) {
                cols[nc] = k;
                nc += 1;
            }
        }
        let cols = &cols[..nc];
        let p = self.p.as_slice();
        // U = P Hᵀ over the gathered columns, two rows at a time with the M accumulators in
        // registers (the sum over `k` runs in ascending order for every entry).
        let mut hc = [[0.0f64; N]; M];
        for (m, hm) in hc.iter_mut().enumerate() {
            for (hmi, &k) in hm.iter_mut().zip(cols) {
                *hmi = c.h[(m, k)];
            }
        }
        let mut u = [[0.0f64; N]; M];
        gather(p, cols, &hc, &mut u);
        // S = H U + R (lower triangle), then its Cholesky factor.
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
        let Some((l, l_inv)) = cholesky_lower(&s) else {
            return Outcome::Invalid;
        };
        // y = L⁻¹ ν, ν = −r.
        let mut y = [0.0f64; M];
        for a in 0..M {
            let mut v = -c.r[a];
            for b in 0..a {
                v -= l[a][b] * y[b];
            }
            y[a] = v * l_inv[a];
        }
        let nis: f64 = y.iter().map(|v| v * v).sum();
        if !nis.is_finite() {
            return Outcome::Invalid;
        }
        if nis > gate.reject_above {
            return Outcome::Rejected { nis };
        }
        let inflated = nis > gate.inflate_above;
        // W = U L⁻ᵀ (column solve), scaled by 1/√λ when inflated.
        let scale = if inflated {
            (gate.inflate_above / nis).sqrt()
        } else {
            1.0
        };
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
        if inflated {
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
        // P ← P − W Wᵀ, column by column.
        subtract_outer(self.p.as_mut_slice(), &w);
        self.inject_and_reset(&dx);
        if inflated {
            Outcome::Inflated { nis }
        } else {
            Outcome::Applied { nis }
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

    /// Smallest eigenvalue of `P` (for checks; O(N³)).
    pub fn min_eigenvalue(&self) -> f64 {
        self.p
            .symmetric_eigenvalues()
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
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
struct KinematicRows {
    dt: f64,
    half_dt: f64,
    c: [[f64; 3]; 3],
    d: [[f64; 3]; 3],
    th: [[f64; 3]; 3],
    bg: [[f64; 3]; 3],
    s: [f64; 3],
}

impl KinematicRows {
    fn new(t: &InertialTransition) -> Self {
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

/// True when every entry is finite (exponent bits not all set), as a branch-free OR reduction
/// that vectorises, unlike the short-circuiting `iter().all(is_finite)`.
fn all_finite(v: &[f64]) -> bool {
    const EXP: u64 = 0x7ff0_0000_0000_0000;
    !v.iter()
        .fold(false, |acc, x| acc | (x.to_bits() & EXP == EXP))
}

/// [`inertial_kernel`] as a [`Kernel`]: the same IEEE operations on every backend (no FMA
/// contraction), so the wider builds give the portable build's bits.
struct InertialKernel<'a>(&'a mut [f64], &'a KinematicRows);

impl Kernel for InertialKernel<'_> {
    type Output = ();
    #[inline(always)]
    fn apply<B: Lanes>(self, _: B) {
        inertial_kernel(self.0, self.1)
    }
}

/// `P ← Φ P Φᵀ` (before `Q_d`) for the nine kinematic rows `k` on the column-major N×N `p`;
/// see [`Eskf::apply_inertial_transition`].
#[inline(always)]
fn inertial_kernel(p: &mut [f64], k: &KinematicRows) {
    // Wᵀ, column-major N×9.
    let mut wt = [[0.0f64; N]; 9];
    {
        let c: [&[f64; N]; 16] = std::array::from_fn(|j| column(p, j));
        let [w0, w1, w2, w3, w4, w5, w6, w7, w8] = &mut wt;
        k.apply_lanes::<N>(c, [w0, w1, w2, w3, w4, w5, w6, w7, w8]);
    }
    // P'_aa (transposed, symmetrised on write).
    let mut paa = [[0.0f64; 9]; 9];
    for (pc, wc) in paa.iter_mut().zip(&wt) {
        let x: [f64; 16] = std::array::from_fn(|j| wc[j]);
        *pc = k.apply(&x);
    }
    for j in 0..9 {
        for i in 0..9 {
            p[j * N + i] = 0.5 * (paa[i][j] + paa[j][i]);
        }
        p[j * N + 9..(j + 1) * N].copy_from_slice(&wt[j][9..]);
        for i in 9..N {
            p[i * N + j] = wt[j][i];
        }
    }
}

/// Column `k` of the column-major N×N slice `p`.
#[inline(always)]
fn column(p: &[f64], k: usize) -> &[f64; N] {
    p[k * N..(k + 1) * N]
        .try_into()
        .expect("column of an N×N matrix")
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
struct Gather<'a, const M: usize>(
    &'a [f64],
    &'a [usize],
    &'a [[f64; N]; M],
    &'a mut [[f64; N]; M],
);

impl<const M: usize> Kernel for Gather<'_, M> {
    type Output = ();
    #[inline(always)]
    fn apply<B: Lanes>(self, _: B) {
        gather_impl(self.0, self.1, self.2, self.3)
    }
}

#[inline(always)]
fn gather_impl<const M: usize>(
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
struct SubtractOuter<'a, const M: usize>(&'a mut [f64], &'a [[f64; N]; M]);

impl<const M: usize> Kernel for SubtractOuter<'_, M> {
    type Output = ();
    #[inline(always)]
    fn apply<B: Lanes>(self, _: B) {
        subtract_outer_impl(self.0, self.1)
    }
}

#[inline(always)]
fn subtract_outer_impl<const M: usize>(p: &mut [f64], w: &[[f64; N]; M]) {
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

/// Reset Jacobian block for the attitude error, `G_θ = I − [½δθ]×` (Solà 2017 eq. 287).
pub fn reset_jacobian(dth: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::identity() - so3::hat(&(0.5 * dth))
}

#[cfg(test)]
mod tests {
    //! The fast kernels against the plain nalgebra formulas.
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
        let o = if lambda > 1.0 {
            Outcome::Inflated { nis }
        } else {
            Outcome::Applied { nis }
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
