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
//! densities, so `Q_d = σ²·Δt` (sensor-models.md §1.3).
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
//! the nine kinematic rows: only `P_aa` (9×9) and `P_ab` (9×13) change, computed as block
//! products (inertial) or sparse axpys (planar), O(9·N·nnz) instead of the dense O(N³); `Q_d` is
//! diagonal (planar: one 2×2 position block).
//!
//! **Update** of a constraint `r(x) = 0 + noise` (every measurement below is written so):
//! `ν = −r(x̂)`, `S = HPHᵀ + R`, `K = PHᵀS⁻¹`, `δx = Kν`, and the Joseph form
//! `P ← (I − KH)P(I − KH)ᵀ + KRKᵀ`, evaluated as `P − KUᵀ − UKᵀ + KSKᵀ` with `U = PHᵀ`
//! (algebraically identical, O(N²M)), then symmetrised.
//!
//! **Injection and reset** (Solà 2017 §7.2, eqs. 284–287): `x ← x ⊞ δx`, `δx ← 0`,
//! `P ← G P Gᵀ` with `G = diag(I, I, I − [½δθ]×, I, …)`.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use reckon_core::so3;

use super::state::{ErrCov, ErrVec, N, NominalState, idx};

/// Standard gravity (m/s²), ENU: `g = (0, 0, −G)`.
pub const GRAVITY: f64 = 9.80665;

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
    pub fn propagate_inertial(
        &mut self,
        gyro_in_base: &Vector3<f64>,
        accel_in_base: &Vector3<f64>,
        dt: f64,
    ) {
        if !(dt > 0.0) || !dt.is_finite() {
            return;
        }
        let t = self.inertial_transition(gyro_in_base, accel_in_base, dt);
        let r = self.x.rotation();
        let w = self.corrected_rate(gyro_in_base);
        let f = accel_in_base - self.x.accel_bias;
        let a = r * f + Vector3::new(0.0, 0.0, -GRAVITY);
        let v0 = self.x.v_in_world;
        self.x.p_in_world += v0 * dt + 0.5 * a * dt * dt;
        self.x.v_in_world += a * dt;
        let dq = so3::exp(&(w * dt));
        self.x.world_from_base =
            nalgebra::UnitQuaternion::new_normalize((self.x.world_from_base * dq).into_inner());

        if self.active[..9].iter().all(|&a| a) {
            self.apply_inertial_transition(&t);
        } else {
            self.apply_transition(&t.rows());
        }
        let q = self.inertial_process_noise(dt);
        for i in 0..N {
            self.p[(i, i)] += q[i];
        }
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
        let jr = so3::right_jacobian(&(w * dt));
        let mut d = Matrix3::identity();
        d[(2, 2)] = 1.0 + self.x.gyro_z_scale;
        InertialTransition {
            dt,
            dv_dth: -r * so3::hat(&f) * dt,
            dv_dba: -r * dt,
            dth_dth: so3::exp_matrix(&(w * dt)).transpose(),
            dth_dbg: -jr * d * dt,
            dth_ds: jr.column(2) * ((gyro_in_base.z - self.x.gyro_bias.z) * dt),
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

    /// `P ← Φ P Φᵀ` for the inertial transition, as 3×3 block products
    /// (`C = ∂δv/∂δθ`, `D = ∂δv/∂δb_a`; the δp rows of `E` are `(Δt I, ½Δt C, ½Δt D)`):
    /// ```text
    /// Wᵀ_v = P_v + P_θ Cᵀ + P_ba Dᵀ,   Wᵀ_p = P_p + Δt P_v + ½Δt (Wᵀ_v − P_v)
    /// Wᵀ_θ = P_θ Exp(ωΔt) + P_bg (∂δθ/∂δb_g)ᵀ + P_s (∂δθ/∂δs)ᵀ
    /// ```
    /// (`P_x` = the N×3 columns of block x), then `P'_aa = Φ_a Wᵀ` with the same blocks on
    /// `W`'s 9-long columns. Requires every state of `0..9` active; identical to
    /// [`Self::apply_transition`] with [`InertialTransition::rows`] in exact arithmetic.
    fn apply_inertial_transition(&mut self, t: &InertialTransition) {
        let dt = t.dt;
        let half_dt = 0.5 * dt;
        let p = &self.p;
        let c_t = t.dv_dth.transpose();
        let d_t = t.dv_dba.transpose();
        let g_t = t.dth_dbg.transpose();
        let th_t = t.dth_dth.transpose();
        let mut wt = SMatrix::<f64, N, 9>::zeros();
        {
            let p_p = p.fixed_columns::<3>(idx::P);
            let p_v = p.fixed_columns::<3>(idx::V);
            let p_th = p.fixed_columns::<3>(idx::TH);
            let p_bg = p.fixed_columns::<3>(idx::BG);
            let p_ba = p.fixed_columns::<3>(idx::BA);
            let p_s = p.column(idx::SGZ);
            let dv: SMatrix<f64, N, 3> = p_th * c_t + p_ba * d_t;
            wt.fixed_columns_mut::<3>(idx::V).copy_from(&(p_v + dv));
            wt.fixed_columns_mut::<3>(idx::P)
                .copy_from(&(p_p + p_v * dt + dv * half_dt));
            let th: SMatrix<f64, N, 3> = p_th * th_t + p_bg * g_t + p_s * t.dth_ds.transpose();
            wt.fixed_columns_mut::<3>(idx::TH).copy_from(&th);
        }
        let w: SMatrix<f64, 9, N> = wt.transpose();
        let mut paa = SMatrix::<f64, 9, 9>::zeros();
        {
            let w_p = w.fixed_view::<9, 3>(0, idx::P);
            let w_v = w.fixed_view::<9, 3>(0, idx::V);
            let w_th = w.fixed_view::<9, 3>(0, idx::TH);
            let w_bg = w.fixed_view::<9, 3>(0, idx::BG);
            let w_ba = w.fixed_view::<9, 3>(0, idx::BA);
            let w_s = w.column(idx::SGZ);
            let dv: SMatrix<f64, 9, 3> = w_th * c_t + w_ba * d_t;
            paa.fixed_columns_mut::<3>(idx::V).copy_from(&(w_v + dv));
            paa.fixed_columns_mut::<3>(idx::P)
                .copy_from(&(w_p + w_v * dt + dv * half_dt));
            let th: SMatrix<f64, 9, 3> = w_th * th_t + w_bg * g_t + w_s * t.dth_ds.transpose();
            paa.fixed_columns_mut::<3>(idx::TH).copy_from(&th);
        }
        self.write_kinematic_blocks(&paa, &w);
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
    pub fn correct<const M: usize>(&mut self, c: &Constraint<M>, gate: Gate) -> Outcome {
        if !c.r.iter().all(|v| v.is_finite())
            || !c.h.iter().all(|v| v.is_finite())
            || !c.noise_var.iter().all(|v| v.is_finite() && *v >= 0.0)
        {
            return Outcome::Invalid;
        }
        // U = P Hᵀ over the non-zeros of H (contiguous columns of P).
        let mut u = SMatrix::<f64, N, M>::zeros();
        for m in 0..M {
            for k in 0..N {
                let hk = c.h[(m, k)];
                if hk != 0.0 && self.active[k] {
                    u.column_mut(m).axpy(hk, &self.p.column(k), 1.0);
                }
            }
        }
        let hph: SMatrix<f64, M, M> = c.h * u;
        let mut s = hph + SMatrix::<f64, M, M>::from_diagonal(&c.noise_var);
        let nu = -c.r;
        let Some(chol) = s.cholesky() else {
            return Outcome::Invalid;
        };
        let nis = nu.dot(&chol.solve(&nu));
        if !nis.is_finite() {
            return Outcome::Invalid;
        }
        if nis > gate.reject_above {
            return Outcome::Rejected { nis };
        }
        let mut inflated = false;
        let s_inv = if nis > gate.inflate_above {
            inflated = true;
            let lambda = nis / gate.inflate_above;
            s *= lambda;
            chol.inverse() / lambda
        } else {
            chol.inverse()
        };
        let k: SMatrix<f64, N, M> = u * s_inv;
        let dx: ErrVec = k * nu;
        // Joseph form, expanded: P − K Uᵀ − U Kᵀ + K S Kᵀ = P + (KS − U) Kᵀ − K Uᵀ,
        // one pass over the upper triangle (column-major slices).
        let a: SMatrix<f64, N, M> = k * s - u;
        let (a, k_s, u_s) = (a.as_slice(), k.as_slice(), u.as_slice());
        // Column j of the upper triangle gets contiguous axpys over the M columns of A and K
        // (vectorisable); the lower triangle is then mirrored from it.
        let p = self.p.as_mut_slice();
        for j in 0..N {
            let col = &mut p[j * N..j * N + j + 1];
            for m in 0..M {
                let (kj, uj) = (k_s[m * N + j], u_s[m * N + j]);
                let am = &a[m * N..m * N + j + 1];
                let km = &k_s[m * N..m * N + j + 1];
                for ((pi, ai), ki) in col.iter_mut().zip(am).zip(km) {
                    *pi += ai * kj - ki * uj;
                }
            }
        }
        for j in 0..N {
            for i in 0..j {
                p[i * N + j] = p[j * N + i];
            }
        }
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
            // Only the attitude rows/columns change: `C = P[:, θ] Gᵀ` (N×3, contiguous), then
            // its θ block gets `G` from the left; rows θ are the mirror of the columns.
            let mut cols: SMatrix<f64, N, 3> = self.p.fixed_columns::<3>(idx::TH) * g.transpose();
            let blk: Matrix3<f64> = g * cols.fixed_rows::<3>(idx::TH);
            let blk = 0.5 * (blk + blk.transpose());
            cols.fixed_rows_mut::<3>(idx::TH).copy_from(&blk);
            self.p.fixed_columns_mut::<3>(idx::TH).copy_from(&cols);
            self.p
                .fixed_rows_mut::<3>(idx::TH)
                .copy_from(&cols.transpose());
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

/// Reset Jacobian block for the attitude error, `G_θ = I − [½δθ]×` (Solà 2017 eq. 287).
pub fn reset_jacobian(dth: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::identity() - so3::hat(&(0.5 * dth))
}
