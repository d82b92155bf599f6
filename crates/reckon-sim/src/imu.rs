//! IMU error model and grade profiles (numbers and sources in `docs/simulator.md`).
//!
//! Per axis, with the true value `x` (angular rate in rad/s, or specific force in m/s²,
//! both in `imu_link`):
//! `y = (1 + s)·(M·x) + b_on + b_GM + b_RW + n`, then rounded to the LSB `q` when q > 0.
//! - `n`: white noise, per-sample σ = `noise_density·√rate` (Kalibr / IEEE 952 convention);
//! - `b_on`: turn-on bias, drawn once per run, N(0, turn_on_bias²);
//! - `b_GM`: the bias-instability (flicker) floor, approximated by the sum of three
//!   first-order Gauss–Markov processes with correlation times `T/√10, T, T·√10`
//!   (T = `*_bias_correlation_s`; one GM alone gives a hump, three give a flat floor over
//!   about 1.5 decades of τ), each discretised exactly,
//!   `b_{k+1} = e^{−Δt/T}·b_k + σ_GM·√(1 − e^{−2Δt/T})·w`, started stationary. The common
//!   σ_GM is derived from the datasheet bias instability B so that the *total* model Allan
//!   deviation (white + GM + random walk + quantisation) has its flat minimum at `0.664·B`
//!   (IEEE 952: min ADEV = 0.664 B);
//! - `b_RW`: bias random walk `b_{k+1} = b_k + K·√Δt·w` (K = `*_random_walk`);
//! - `s`: scale-factor error per axis, N(0, scale_factor²), drawn once;
//! - `M = I + E`: non-orthogonality/misalignment, each off-diagonal of E ~ N(0, misalignment²);
//! - mount rotation (`mount_rpy_rad`, the rotation `base_link → imu_link`) and lever arm:
//!   `f = R_imuᵀ·(a_cg + ṙ ẑ×d + ω×(ω×d) − g)` with `d` the IMU position relative to the CG,
//!   `g = (0, 0, −9.80665)` (so a level IMU at rest reads +9.80665 m/s² on z).
//!
//! AHRS orientation (when `orientation_output`): roll and pitch = truth + a Gauss–Markov
//! error (σ = `orientation_noise_rad`, T = 5 s); yaw = truth + the integral of the vertical
//! component of the gyro error (no magnetometer, so yaw drifts like an integrated gyro).
//! No Earth rate is simulated (negligible below tactical grade at these durations).

use crate::allan::gauss_markov_avar;
use crate::scenario::ImuConfig;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand::RngExt;
use rand_distr::StandardNormal;
use std::f64::consts::PI;

const DEG: f64 = PI / 180.0;
const DEG_PER_H: f64 = PI / 180.0 / 3600.0;
const MICRO_G: f64 = reckon_core::GRAVITY * 1e-6;

/// Correlation times of the three Gauss–Markov bias components, relative to
/// `bias_correlation_s`.
pub const GM_SPREAD: [f64; 3] = [0.316_227_766_016_837_94, 1.0, 3.162_277_660_168_379_5];

/// Error parameters of one sensor triad (gyroscope or accelerometer).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisErrors {
    /// White-noise density, unit/√Hz (rad/s/√Hz or m/s²/√Hz).
    pub noise_density: f64,
    /// Datasheet bias instability B (the Allan minimum / 0.664), unit.
    pub bias_instability: f64,
    /// Correlation time of the Gauss–Markov bias, s.
    pub bias_correlation_s: f64,
    /// Bias random-walk density K, unit/√s.
    pub random_walk: f64,
    /// Turn-on bias σ, unit.
    pub turn_on_bias: f64,
    /// Scale-factor error σ, relative.
    pub scale_factor: f64,
    /// Output LSB, unit (0 = none).
    pub quantization: f64,
}

impl AxisErrors {
    /// Model Allan variance at τ for GM stationary std `sigma_gm` (rate `rate_hz`).
    pub fn model_avar(&self, tau: f64, sigma_gm: f64, rate_hz: f64) -> f64 {
        let white = self.noise_density.powi(2) + self.quantization.powi(2) / (12.0 * rate_hz);
        let gm: f64 = GM_SPREAD
            .iter()
            .map(|k| gauss_markov_avar(tau, sigma_gm, k * self.bias_correlation_s))
            .sum();
        white / tau + gm + self.random_walk.powi(2) * tau / 3.0
    }

    /// Minimum over τ of the model Allan deviation, with its τ (log grid 0.1 s … 10⁶ s).
    pub fn model_adev_min(&self, sigma_gm: f64, rate_hz: f64) -> (f64, f64) {
        let mut best = (f64::INFINITY, 0.0);
        for i in 0..=700 {
            let tau = 10f64.powf(-1.0 + i as f64 * 0.01);
            let a = self.model_avar(tau, sigma_gm, rate_hz).sqrt();
            if a < best.0 {
                best = (a, tau);
            }
        }
        best
    }

    /// Stationary σ of the Gauss–Markov bias that reproduces the datasheet bias instability
    /// (see the module docs). 0 when B = 0 or when white noise and random walk alone already
    /// exceed 0.664·B everywhere.
    pub fn gauss_markov_sigma(&self, rate_hz: f64) -> f64 {
        let target = 0.664 * self.bias_instability;
        if target <= 0.0 || self.bias_correlation_s <= 0.0 {
            return 0.0;
        }
        if self.model_adev_min(0.0, rate_hz).0 >= target {
            return 0.0;
        }
        let (mut lo, mut hi) = (0.0, 4.0 * target);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if self.model_adev_min(mid, rate_hz).0 < target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }
}

/// A resolved IMU specification.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuSpec {
    pub rate_hz: f64,
    pub gyro: AxisErrors,
    pub accel: AxisErrors,
    pub misalignment_rad: f64,
    pub orientation_output: bool,
    /// Roll/pitch error σ of the AHRS output, rad.
    pub orientation_noise_rad: f64,
    /// IMU position in `base_link`, m.
    pub lever_arm_m: Vector3<f64>,
    /// Rotation `base_link → imu_link` as roll, pitch, yaw.
    pub mount_rpy_rad: Vector3<f64>,
    pub gravity_mps2: f64,
}

impl ImuSpec {
    /// The named profile (`ideal | cheap | industrial | tactical`) at 100 Hz.
    pub fn profile(name: &str) -> Option<ImuSpec> {
        let base = ImuSpec {
            rate_hz: 100.0,
            gyro: AxisErrors::default(),
            accel: AxisErrors::default(),
            misalignment_rad: 0.0,
            orientation_output: true,
            orientation_noise_rad: 0.0,
            lever_arm_m: Vector3::zeros(),
            mount_rpy_rad: Vector3::zeros(),
            gravity_mps2: reckon_core::GRAVITY,
        };
        Some(match name {
            "ideal" => base,
            // MPU-9250 / ICM-20948 class (consumer MEMS), datasheet values.
            "cheap" => ImuSpec {
                gyro: AxisErrors {
                    noise_density: 0.01 * DEG,          // 0.01 °/s/√Hz (MPU-9250)
                    bias_instability: 30.0 * DEG_PER_H, // not specified; 10–50 °/h measured
                    bias_correlation_s: 10.0,
                    random_walk: 9.7e-6,
                    turn_on_bias: 0.5 * DEG, // ZRO tolerance ±5 °/s; σ 0.5 °/s
                    scale_factor: 0.01,      // ±3 % tolerance
                    quantization: DEG / 131.0, // ±250 °/s, 16 bit
                },
                accel: AxisErrors {
                    noise_density: 300.0 * MICRO_G,    // 300 µg/√Hz (MPU-9250)
                    bias_instability: 100.0 * MICRO_G, // not specified; ~0.1 mg measured
                    bias_correlation_s: 10.0,
                    random_walk: 6.5e-5,
                    turn_on_bias: 0.2, // 20 mg (zero-g ±60–80 mg)
                    scale_factor: 0.01,
                    quantization: 9.80665 / 16384.0, // ±2 g, 16 bit
                },
                misalignment_rad: 0.01, // cross-axis ±2 %
                orientation_noise_rad: 0.5 * DEG,
                ..base
            },
            // ADIS16470 / Xsens MTi-630 / 3DM-GX5 class (industrial MEMS).
            "industrial" => ImuSpec {
                gyro: AxisErrors {
                    noise_density: 0.007 * DEG,        // 0.007 °/s/√Hz (MTi-630)
                    bias_instability: 8.0 * DEG_PER_H, // 8 °/h (ADIS16470, MTi-630)
                    bias_correlation_s: 10.0,
                    random_walk: 2.6e-6,
                    turn_on_bias: 0.06 * DEG, // 0.06 °/s after factory calibration
                    scale_factor: 0.001,      // 0.1 %
                    quantization: 0.0,        // 32-bit output
                },
                accel: AxisErrors {
                    noise_density: 60.0 * MICRO_G,    // 60 µg/√Hz (MTi-630)
                    bias_instability: 15.0 * MICRO_G, // 10–15 µg (MTi-630), 13 µg ADIS16470
                    bias_correlation_s: 10.0,
                    random_walk: 9.8e-6,
                    turn_on_bias: 1000.0 * MICRO_G, // 1 mg
                    scale_factor: 0.001,
                    quantization: 0.0,
                },
                misalignment_rad: 0.05 * DEG,
                orientation_noise_rad: 0.15 * DEG,
                ..base
            },
            // Honeywell HG4930 class (tactical MEMS).
            "tactical" => ImuSpec {
                gyro: AxisErrors {
                    noise_density: 0.04 / 60.0 * DEG,   // ARW 0.04 °/√h
                    bias_instability: 0.25 * DEG_PER_H, // 0.25 °/h
                    bias_correlation_s: 100.0,
                    random_walk: 2.5e-8,
                    turn_on_bias: 1.0 * DEG_PER_H,
                    scale_factor: 150e-6, // 150 ppm
                    quantization: 0.0,
                },
                accel: AxisErrors {
                    noise_density: 0.03 / 60.0,       // VRW 0.03 m/s/√h
                    bias_instability: 25.0 * MICRO_G, // 0.025 mg
                    bias_correlation_s: 100.0,
                    random_walk: 5.0e-6,
                    turn_on_bias: 250.0 * MICRO_G,
                    scale_factor: 150e-6,
                    quantization: 0.0,
                },
                misalignment_rad: 1e-4,
                orientation_noise_rad: 0.05 * DEG,
                ..base
            },
            _ => return None,
        })
    }

    /// Profile plus the per-key overrides of `[imu]` (unknown profile → `industrial`;
    /// [`crate::Scenario::validate`] rejects unknown profiles before this).
    pub fn from_config(c: &ImuConfig) -> ImuSpec {
        let mut s = ImuSpec::profile(&c.profile)
            .unwrap_or_else(|| ImuSpec::profile("industrial").expect("built-in profile"));
        s.rate_hz = c.rate_hz;
        let set = |dst: &mut f64, v: Option<f64>| {
            if let Some(v) = v {
                *dst = v;
            }
        };
        set(&mut s.gyro.noise_density, c.gyro_noise_density);
        set(&mut s.gyro.bias_instability, c.gyro_bias_instability);
        set(&mut s.gyro.bias_correlation_s, c.gyro_bias_correlation_s);
        set(&mut s.gyro.random_walk, c.gyro_random_walk);
        set(&mut s.gyro.turn_on_bias, c.gyro_turn_on_bias);
        set(&mut s.gyro.scale_factor, c.gyro_scale_factor);
        set(&mut s.gyro.quantization, c.gyro_quantization);
        set(&mut s.accel.noise_density, c.accel_noise_density);
        set(&mut s.accel.bias_instability, c.accel_bias_instability);
        set(&mut s.accel.bias_correlation_s, c.accel_bias_correlation_s);
        set(&mut s.accel.random_walk, c.accel_random_walk);
        set(&mut s.accel.turn_on_bias, c.accel_turn_on_bias);
        set(&mut s.accel.scale_factor, c.accel_scale_factor);
        set(&mut s.accel.quantization, c.accel_quantization);
        set(&mut s.misalignment_rad, c.misalignment_rad);
        set(&mut s.orientation_noise_rad, c.orientation_noise_rad);
        if let Some(o) = c.orientation_output {
            s.orientation_output = o;
        }
        s.lever_arm_m = Vector3::from(c.lever_arm_m);
        s.mount_rpy_rad = Vector3::from(c.mount_rpy_rad);
        s
    }

    /// Rotation `base_link ← imu_link` (`base_from_imu`).
    pub fn base_from_imu(&self) -> UnitQuaternion<f64> {
        reckon_core::rotation::quat_from_rpy(
            self.mount_rpy_rad.x,
            self.mount_rpy_rad.y,
            self.mount_rpy_rad.z,
        )
    }
}

fn normal<R: rand::Rng + ?Sized>(rng: &mut R) -> f64 {
    rng.sample(StandardNormal)
}

/// Run-time state of one triad's errors.
#[derive(Debug, Clone)]
struct Triad {
    e: AxisErrors,
    white_sigma: f64,
    gm_phi: [f64; 3],
    gm_drive: [f64; 3],
    rw_step: f64,
    turn_on: Vector3<f64>,
    scale: Vector3<f64>,
    mis: Matrix3<f64>,
    gm: [Vector3<f64>; 3],
    rw: Vector3<f64>,
    sigma_gm: f64,
}

impl Triad {
    fn new<R: rand::Rng + ?Sized>(e: AxisErrors, mis_sigma: f64, rate: f64, rng: &mut R) -> Self {
        let dt = 1.0 / rate;
        let sigma_gm = e.gauss_markov_sigma(rate);
        let phi: [f64; 3] = std::array::from_fn(|k| {
            if e.bias_correlation_s > 0.0 {
                (-dt / (GM_SPREAD[k] * e.bias_correlation_s)).exp()
            } else {
                0.0
            }
        });
        let turn_on = Vector3::from_fn(|_, _| e.turn_on_bias * normal(rng));
        let scale = Vector3::from_fn(|_, _| e.scale_factor * normal(rng));
        let mut mis = Matrix3::identity();
        for i in 0..3 {
            for j in 0..3 {
                if i != j {
                    mis[(i, j)] = mis_sigma * normal(rng);
                }
            }
        }
        let gm: [Vector3<f64>; 3] =
            std::array::from_fn(|_| Vector3::from_fn(|_, _| sigma_gm * normal(rng)));
        Triad {
            e,
            white_sigma: e.noise_density * rate.sqrt(),
            gm_phi: phi,
            gm_drive: std::array::from_fn(|k| sigma_gm * (1.0 - phi[k] * phi[k]).max(0.0).sqrt()),
            rw_step: e.random_walk * dt.sqrt(),
            turn_on,
            scale,
            mis,
            gm,
            rw: Vector3::zeros(),
            sigma_gm,
        }
    }

    fn measure<R: rand::Rng + ?Sized>(
        &mut self,
        truth: &Vector3<f64>,
        rng: &mut R,
    ) -> Vector3<f64> {
        let mx = self.mis * truth;
        let mut y = Vector3::zeros();
        for i in 0..3 {
            let gm = self.gm[0][i] + self.gm[1][i] + self.gm[2][i];
            let mut v = (1.0 + self.scale[i]) * mx[i] + self.turn_on[i] + gm + self.rw[i];
            if self.white_sigma > 0.0 {
                v += self.white_sigma * normal(rng);
            }
            if self.e.quantization > 0.0 {
                v = (v / self.e.quantization).round() * self.e.quantization;
            }
            y[i] = v;
            for k in 0..3 {
                if self.gm_drive[k] > 0.0 {
                    self.gm[k][i] = self.gm_phi[k] * self.gm[k][i] + self.gm_drive[k] * normal(rng);
                }
            }
            if self.rw_step > 0.0 {
                self.rw[i] += self.rw_step * normal(rng);
            }
        }
        y
    }

    /// Per-sample variance a filter should assume without bias states.
    fn variance(&self) -> f64 {
        self.white_sigma.powi(2)
            + self.e.quantization.powi(2) / 12.0
            + self.e.turn_on_bias.powi(2)
            + 3.0 * self.sigma_gm.powi(2)
    }
}

/// One IMU output sample (vectors in `imu_link`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    pub angular_velocity: Vector3<f64>,
    pub linear_acceleration: Vector3<f64>,
    /// `world ← imu_link` AHRS orientation (when the profile outputs one).
    pub orientation: Option<UnitQuaternion<f64>>,
    /// Variances: gyro, accel per axis; roll/pitch and yaw of the orientation.
    pub gyro_var: f64,
    pub accel_var: f64,
    pub roll_pitch_var: f64,
    pub yaw_var: f64,
}

/// The IMU simulator.
#[derive(Debug, Clone)]
pub struct ImuModel {
    pub spec: ImuSpec,
    gyro: Triad,
    accel: Triad,
    base_from_imu: UnitQuaternion<f64>,
    yaw_err: f64,
    rp_err: [f64; 2],
    t: f64,
}

impl ImuModel {
    /// Draws the per-run errors (turn-on bias, scale factor, misalignment) from `rng`.
    pub fn new<R: rand::Rng + ?Sized>(spec: ImuSpec, rng: &mut R) -> Self {
        let gyro = Triad::new(spec.gyro, spec.misalignment_rad, spec.rate_hz, rng);
        let accel = Triad::new(spec.accel, spec.misalignment_rad, spec.rate_hz, rng);
        let rp_err = [
            spec.orientation_noise_rad * normal(rng),
            spec.orientation_noise_rad * normal(rng),
        ];
        ImuModel {
            base_from_imu: spec.base_from_imu(),
            spec,
            gyro,
            accel,
            yaw_err: 0.0,
            rp_err,
            t: 0.0,
        }
    }

    /// True specific force and angular rate in `imu_link` for a planar vehicle.
    /// `a_cg` is the CG's inertial acceleration in body axes, `cg_x` the CG's x in
    /// `base_link`, `r` the yaw rate and `r_dot` the yaw acceleration.
    pub fn true_inputs(
        &self,
        a_cg: [f64; 2],
        cg_x: f64,
        r: f64,
        r_dot: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let d = self.spec.lever_arm_m - Vector3::new(cg_x, 0.0, 0.0);
        // a_p = a_cg + ṙ ẑ×d + ω×(ω×d), ω = r ẑ
        let a = Vector3::new(
            a_cg[0] - r_dot * d.y - r * r * d.x,
            a_cg[1] + r_dot * d.x - r * r * d.y,
            0.0,
        );
        let f_base = a + Vector3::new(0.0, 0.0, self.spec.gravity_mps2);
        let w_base = Vector3::new(0.0, 0.0, r);
        let imu_from_base = self.base_from_imu.inverse();
        (imu_from_base * w_base, imu_from_base * f_base)
    }

    /// One sample for the true rate/specific force (in `imu_link`) and true base yaw;
    /// advances the error processes by one sample interval.
    pub fn sample<R: rand::Rng + ?Sized>(
        &mut self,
        w_true: &Vector3<f64>,
        f_true: &Vector3<f64>,
        yaw_true: f64,
        rng: &mut R,
    ) -> ImuSample {
        let dt = 1.0 / self.spec.rate_hz;
        let w = self.gyro.measure(w_true, rng);
        let f = self.accel.measure(f_true, rng);
        // AHRS yaw: integrate the vertical gyro error (body z, flat floor)
        let err_base = self.base_from_imu * (w - w_true);
        self.yaw_err += err_base.z * dt;
        self.t += dt;
        let sigma_rp = self.spec.orientation_noise_rad;
        if sigma_rp > 0.0 {
            let phi = (-dt / 5.0f64).exp();
            let drive = sigma_rp * (1.0 - phi * phi).sqrt();
            for e in &mut self.rp_err {
                *e = phi * *e + drive * normal(rng);
            }
        }
        let orientation = self.spec.orientation_output.then(|| {
            let world_from_base = reckon_core::rotation::quat_from_rpy(
                self.rp_err[0],
                self.rp_err[1],
                yaw_true + self.yaw_err,
            );
            world_from_base * self.base_from_imu
        });
        let g = &self.spec.gyro;
        let bias_var = g.turn_on_bias.powi(2) + 3.0 * self.gyro.sigma_gm.powi(2);
        ImuSample {
            angular_velocity: w,
            linear_acceleration: f,
            orientation,
            gyro_var: self.gyro.variance(),
            accel_var: self.accel.variance(),
            roll_pitch_var: sigma_rp * sigma_rp,
            yaw_var: g.noise_density.powi(2) * self.t
                + bias_var * self.t * self.t
                + g.random_walk.powi(2) * self.t.powi(3) / 3.0,
        }
    }

    /// Current AHRS yaw error, rad.
    pub fn yaw_error(&self) -> f64 {
        self.yaw_err
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use rand::SeedableRng;

    #[test]
    fn ideal_imu_reads_gravity_and_rate_exactly() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let mut m = ImuModel::new(ImuSpec::profile("ideal").unwrap(), &mut rng);
        let (w, f) = m.true_inputs([0.0, 0.0], 1.0, 0.3, 0.0);
        let s = m.sample(&w, &f, 0.0, &mut rng);
        assert_relative_eq!(s.angular_velocity.z, 0.3, epsilon = 1e-15);
        // IMU at base_link origin, CG 1 m ahead: centripetal d = (−1, 0): a_x = +r²·1
        assert_relative_eq!(s.linear_acceleration.x, 0.09, epsilon = 1e-15);
        assert_relative_eq!(s.linear_acceleration.z, 9.80665, epsilon = 1e-15);
    }

    #[test]
    fn lever_arm_tangential_term() {
        // IMU 1 m left of the CG, yaw acceleration 2 rad/s²: a_x = −ṙ·d_y = −2.
        let mut spec = ImuSpec::profile("ideal").unwrap();
        spec.lever_arm_m = Vector3::new(0.0, 1.0, 0.0);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let m = ImuModel::new(spec, &mut rng);
        let (_w, f) = m.true_inputs([0.0, 0.0], 0.0, 0.0, 2.0);
        assert_relative_eq!(f.x, -2.0, epsilon = 1e-15);
    }

    #[test]
    fn mount_rotation_maps_gravity() {
        // IMU rolled by 90°: gravity's reaction appears on +y of imu_link... R_x(π/2)ᵀ·(0,0,g) = (0, g, 0)
        let mut spec = ImuSpec::profile("ideal").unwrap();
        spec.mount_rpy_rad = Vector3::new(PI / 2.0, 0.0, 0.0);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let m = ImuModel::new(spec, &mut rng);
        let (_w, f) = m.true_inputs([0.0, 0.0], 0.0, 0.0, 0.0);
        assert_relative_eq!(f.y, 9.80665, epsilon = 1e-12);
        assert!(f.z.abs() < 1e-12);
    }

    #[test]
    fn gauss_markov_sigma_reproduces_the_allan_minimum() {
        for p in ["cheap", "industrial", "tactical"] {
            let s = ImuSpec::profile(p).unwrap();
            for e in [s.gyro, s.accel] {
                let sigma = e.gauss_markov_sigma(s.rate_hz);
                let (min, _tau) = e.model_adev_min(sigma, s.rate_hz);
                assert!(sigma > 0.0, "{p}");
                assert_relative_eq!(min, 0.664 * e.bias_instability, max_relative = 1e-6);
            }
        }
    }
}
