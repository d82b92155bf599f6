//! Measurement models, each written as a constraint `r(x, z) = 0 + noise` with its Jacobian
//! `H = ∂r/∂δx` on the local error state (see [`super::state`]). Plain functions of the
//! nominal state, so they can be checked against finite differences of `x ⊞ δx`.
//!
//! | model | r(x, z) | H (non-zero blocks) |
//! |---|---|---|
//! | GNSS position | `p − z` | `I` on δp |
//! | roll/pitch | `rp(Rᵀe_z) − z` (wrapped) | `∂rp/∂g · [g]×` on δθ, `g = Rᵀ e_z` |
//! | wheel speed + NHC (inertial) | `(ẑ_u(x) − z_u, (Rᵀv)_y − c_β u²ω, (Rᵀv)_z)` | via `∂(Rᵀv)/∂δθ = [Rᵀv]×` |
//! | wheel yaw rate vs gyro | `ẑ_w(x) − z_w` | see [`predicted_observables`] |
//! | zero velocity | `v` | `I` on δv |
//! | zero rate | `D(s)(ω̄_m − b_g)` | `−D` on δb_g, `ω̄_m,z − b_g,z` on δs |
//! | yaw-rate consistency | `(1+s)(ω̄_m,z − b_g,z) − w(x)` | as zero rate, `−∂w/∂δx` |
//!
//! The local-error identities used: `Exp(δθ)ᵀ a ≈ a + [a]× δθ`, so `∂(Rᵀa)/∂δθ = [Rᵀa]×`.
//!
//! Wheel models (see [`WheelReading`]): with rim speeds `u_i = k_i r ω_i`, the base speed is
//! `u = (u_L + u_R)/2`, the differential yaw rate `(u_R − u_L)/W`, and the steering yaw rate
//! `u tan(g_s δ_m + δ₀)/L` (front-steered, base at the rear-axle midpoint). A wheel-odometry
//! twist computed with the nominal geometry is corrected with `k̄ = (k_L + k_R)/2` and `W_nom/W`.

use nalgebra::{SMatrix, SVector, Vector2, Vector3};
use reckon_core::{rotation::wrap_angle, so3};

use super::filter::{Constraint, Geometry};
use super::state::{ErrVec, N, NominalState, idx};

/// GNSS position fix `z` (odom frame) with per-axis variances.
pub fn gnss_position(x: &NominalState, z: &Vector3<f64>, var: &Vector3<f64>) -> Constraint<3> {
    let mut h = SMatrix::<f64, 3, N>::zeros();
    h.fixed_view_mut::<3, 3>(0, idx::P)
        .copy_from(&nalgebra::Matrix3::identity());
    Constraint {
        r: x.p_in_world - z,
        h,
        noise_var: *var,
    }
}

/// Horizontal GNSS fix (planar mode).
pub fn gnss_position_2d(x: &NominalState, z: &Vector2<f64>, var: &Vector2<f64>) -> Constraint<2> {
    let mut h = SMatrix::<f64, 2, N>::zeros();
    h[(0, idx::P)] = 1.0;
    h[(1, idx::P + 1)] = 1.0;
    Constraint {
        r: Vector2::new(x.p_in_world.x - z.x, x.p_in_world.y - z.y),
        h,
        noise_var: *var,
    }
}

/// Roll and pitch of `x` (tf2 convention) from the gravity direction in base.
pub fn roll_pitch_of(x: &NominalState) -> Vector2<f64> {
    let g = x.world_from_base.inverse_transform_vector(&Vector3::z());
    let rho = (g.y * g.y + g.z * g.z).sqrt();
    Vector2::new(g.y.atan2(g.z), (-g.x).atan2(rho))
}

/// IMU orientation, roll and pitch only (AHRS yaw is not trusted).
pub fn roll_pitch(x: &NominalState, z: &Vector2<f64>, var: &Vector2<f64>) -> Constraint<2> {
    let g = x.world_from_base.inverse_transform_vector(&Vector3::z());
    let rp = roll_pitch_of(x);
    let r2 = g.y * g.y + g.z * g.z;
    let rho = r2.sqrt().max(1e-12);
    let d_roll = SMatrix::<f64, 1, 3>::new(0.0, g.z / r2.max(1e-24), -g.y / r2.max(1e-24));
    let den = g.x * g.x + r2;
    let d_pitch = SMatrix::<f64, 1, 3>::new(-rho, g.x * g.y / rho, g.x * g.z / rho) / den;
    let gx = so3::hat(&g);
    let mut h = SMatrix::<f64, 2, N>::zeros();
    h.fixed_view_mut::<1, 3>(0, idx::TH)
        .copy_from(&(d_roll * gx));
    h.fixed_view_mut::<1, 3>(1, idx::TH)
        .copy_from(&(d_pitch * gx));
    Constraint {
        r: Vector2::new(wrap_angle(rp.x - z.x), wrap_angle(rp.y - z.y)),
        h,
        noise_var: *var,
    }
}

/// Inertial mode: the measured wheel speed `z_u` against the state velocity (through
/// [`predicted_observables`] with the gyro rate `gyro_z`), plus the non-holonomic
/// constraints: lateral body velocity = the sideslip `c_β u² ω`, vertical = 0.
/// `var` = (forward, lateral, vertical) variances.
pub fn body_velocity(
    x: &NominalState,
    geo: &Geometry,
    z_u: f64,
    gyro_z: f64,
    var: &Vector3<f64>,
) -> Constraint<3> {
    let v_b = x.v_in_base();
    let rt = x.rotation().transpose();
    let mut jvb = SMatrix::<f64, 3, N>::zeros();
    jvb.fixed_view_mut::<3, 3>(0, idx::V).copy_from(&rt);
    jvb.fixed_view_mut::<3, 3>(0, idx::TH)
        .copy_from(&so3::hat(&v_b));
    let jv: ErrVec = jvb.row(0).transpose();
    let (w, jw) = gyro_yaw_rate(x, gyro_z);
    let ((zu, du), _) = predicted_observables(x, geo, v_b.x, &jv, w, &jw);
    let (lat, jlat) = sideslip(x, v_b.x, &jv, w, &jw);
    let mut h = jvb;
    for k in 0..N {
        h[(0, k)] = du[k];
        h[(1, k)] -= jlat[k];
    }
    Constraint {
        r: Vector3::new(zu - z_u, v_b.y - lat, v_b.z),
        h,
        noise_var: *var,
    }
}

/// Zero-velocity update (standstill).
pub fn zero_velocity(x: &NominalState, var: f64) -> Constraint<3> {
    let mut h = SMatrix::<f64, 3, N>::zeros();
    h.fixed_view_mut::<3, 3>(0, idx::V)
        .copy_from(&nalgebra::Matrix3::identity());
    Constraint {
        r: x.v_in_world,
        h,
        noise_var: Vector3::repeat(var),
    }
}

/// Zero-rate update (standstill): the mean raw gyro reading equals the bias.
///
/// The rate the scale multiplies is the true one, zero at rest, so the scale is no part of
/// the prediction: `r = ω̄ − b_g`, `H = −I` on the bias. (Written as `(1 + s)(ω̄ − b_g)`, its
/// Jacobian on `s` is `ω̄ − b_g`, the noise of the mean: every update then shrinks `1 + s`
/// towards the reading's zero by `P_s (ω̄ − b_g)²/S`, a pull of about `P_s` per update that
/// a long rest adds up to per mille of scale with nothing measured.)
pub fn zero_rate(x: &NominalState, gyro_mean_in_base: &Vector3<f64>, var: f64) -> Constraint<3> {
    let mut h = SMatrix::<f64, 3, N>::zeros();
    h.fixed_view_mut::<3, 3>(0, idx::BG)
        .copy_from(&(-nalgebra::Matrix3::identity()));
    Constraint {
        r: gyro_mean_in_base - x.gyro_bias,
        h,
        noise_var: Vector3::repeat(var),
    }
}

/// Zero yaw-rate update (planar standstill): `r = ω̄_z − b_gz`, the scale left out as in
/// [`zero_rate`].
pub fn zero_yaw_rate(x: &NominalState, gyro_z_mean: f64, var: f64) -> Constraint<1> {
    let mut h = SMatrix::<f64, 1, N>::zeros();
    h[(0, idx::BG + 2)] = -1.0;
    Constraint {
        r: SVector::<f64, 1>::new(gyro_z_mean - x.gyro_bias.z),
        h,
        noise_var: SVector::<f64, 1>::new(var),
    }
}

/// Gyro yaw rate against a wheel-derived yaw rate `w(x)` with Jacobian `w_jac`.
pub fn yaw_rate_consistency(
    x: &NominalState,
    gyro_z_mean: f64,
    wheel_rate: f64,
    wheel_rate_jac: &ErrVec,
    var: f64,
) -> Constraint<1> {
    let raw = gyro_z_mean - x.gyro_bias.z;
    let mut h = SMatrix::<f64, 1, N>::zeros();
    h[(0, idx::BG + 2)] = -(1.0 + x.gyro_z_scale);
    h[(0, idx::SGZ)] = raw;
    for k in 0..N {
        h[(0, k)] -= wheel_rate_jac[k];
    }
    Constraint {
        r: SVector::<f64, 1>::new((1.0 + x.gyro_z_scale) * raw - wheel_rate),
        h,
        noise_var: SVector::<f64, 1>::new(var),
    }
}

/// One wheel message, before calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WheelReading {
    /// Body twist from a wheel-odometry node that used the nominal geometry
    /// (`/odometry/wheel`): forward speed (m/s) and yaw rate (rad/s).
    Twist { vx: f64, wz: f64 },
    /// Raw joint rates (rad/s) of the unsteered rear wheels, optionally the front wheels and
    /// the virtual centre steering angle (rad).
    Encoders {
        rear_left: f64,
        rear_right: f64,
        front_left: Option<f64>,
        front_right: Option<f64>,
        steer: Option<f64>,
    },
}

/// Base forward speed `u(x)` and `∂u/∂δx` (on `k_L`, `k_R`; fold for common mode).
pub fn wheel_speed(x: &NominalState, geo: &Geometry, w: &WheelReading) -> (f64, ErrVec) {
    let mut j = ErrVec::zeros();
    match *w {
        WheelReading::Twist { vx, .. } => {
            let k = 0.5 * (x.wheel_scale_left + x.wheel_scale_right);
            j[idx::KL] = 0.5 * vx;
            j[idx::KR] = 0.5 * vx;
            (k * vx, j)
        }
        WheelReading::Encoders {
            rear_left,
            rear_right,
            ..
        } => {
            let r = geo.wheel_radius_m;
            j[idx::KL] = 0.5 * r * rear_left;
            j[idx::KR] = 0.5 * r * rear_right;
            (
                0.5 * r * (x.wheel_scale_left * rear_left + x.wheel_scale_right * rear_right),
                j,
            )
        }
    }
}

/// Wheel-derived yaw rates: `[differential (or twist), steering]`, each with `∂w/∂δx`.
pub fn wheel_yaw_rates(
    x: &NominalState,
    geo: &Geometry,
    w: &WheelReading,
) -> [Option<(f64, ErrVec)>; 2] {
    match *w {
        WheelReading::Twist { wz, .. } => {
            let k = 0.5 * (x.wheel_scale_left + x.wheel_scale_right);
            let ratio = geo.track_m / x.track_m;
            let mut j = ErrVec::zeros();
            j[idx::KL] = 0.5 * ratio * wz;
            j[idx::KR] = 0.5 * ratio * wz;
            j[idx::TRACK] = -k * ratio * wz / x.track_m;
            [Some((k * ratio * wz, j)), None]
        }
        WheelReading::Encoders {
            rear_left,
            rear_right,
            steer,
            ..
        } => {
            let r = geo.wheel_radius_m;
            let wd =
                r * (x.wheel_scale_right * rear_right - x.wheel_scale_left * rear_left) / x.track_m;
            let mut jd = ErrVec::zeros();
            jd[idx::KR] = r * rear_right / x.track_m;
            jd[idx::KL] = -r * rear_left / x.track_m;
            jd[idx::TRACK] = -wd / x.track_m;
            let steer_rate = steer.map(|d| {
                let (u, ju) = wheel_speed(x, geo, w);
                let delta = x.steer_gain * d + x.steer_offset_rad;
                let t = delta.tan();
                let l = geo.wheelbase_m;
                let sec2 = 1.0 + t * t;
                let mut js = ju * (t / l);
                js[idx::STEER_GAIN] = u * sec2 / l * d;
                js[idx::STEER_OFFSET] = u * sec2 / l;
                (u * t / l, js)
            });
            [Some((wd, jd)), steer_rate]
        }
    }
}

/// Raw wheel observables as measured with the nominal geometry: forward speed `z_u` (m/s) and
/// differential yaw rate `z_w` (rad/s). Twist: `(vx, wz)`; encoders:
/// `(r(ω_L + ω_R)/2, r(ω_R − ω_L)/W_nom)`.
pub fn wheel_observables(geo: &Geometry, w: &WheelReading) -> (f64, f64) {
    match *w {
        WheelReading::Twist { vx, wz } => (vx, wz),
        WheelReading::Encoders {
            rear_left,
            rear_right,
            ..
        } => {
            let r = geo.wheel_radius_m;
            (
                0.5 * r * (rear_left + rear_right),
                r * (rear_right - rear_left) / geo.track_m,
            )
        }
    }
}

/// Predicted raw observables from the base speed `v` and yaw rate `ω` (with Jacobians):
/// the rim speeds are `v ± Wω/2`, read through the scales, so
/// `z_u = ½[(v + Wω/2)/k_R + (v − Wω/2)/k_L]`, `z_w = [(v + Wω/2)/k_R − (v − Wω/2)/k_L]/W_nom`.
///
/// Written this way round the noisy wheel readings are the measurement and the accurate
/// gyro rate the regressor; the other way (`ω_gyro = k·z_w`) the wheel noise sits in the
/// regressor and biases `k` and `W` toward zero (errors in variables).
pub fn predicted_observables(
    x: &NominalState,
    geo: &Geometry,
    v: f64,
    jv: &ErrVec,
    w: f64,
    jw: &ErrVec,
) -> ((f64, ErrVec), (f64, ErrVec)) {
    let (kl, kr, tw) = (x.wheel_scale_left, x.wheel_scale_right, x.track_m);
    let a = v + 0.5 * tw * w;
    let b = v - 0.5 * tw * w;
    let (du, dz) = observable_jacobians(x, geo, a, b, w, jv, jw);
    (
        (0.5 * (a / kr + b / kl), du),
        ((a / kr - b / kl) / geo.track_m, dz),
    )
}

/// The Jacobians of [`predicted_observables`] in one pass over the error state (the same
/// operations element by element as the vector form `da = jv + jw·W/2`, `db = jv − jw·W/2`,
/// `du = (da/k_R + db/k_L)/2`, `dz = (da/k_R − db/k_L)/W_nom`, plus the `W`, `k_L`, `k_R`
/// terms).
fn observable_jacobians(
    x: &NominalState,
    geo: &Geometry,
    a: f64,
    b: f64,
    w: f64,
    jv: &ErrVec,
    jw: &ErrVec,
) -> (ErrVec, ErrVec) {
    let (kl, kr, tw) = (x.wheel_scale_left, x.wheel_scale_right, x.track_m);
    let half_tw = 0.5 * tw;
    let mut du = ErrVec::zeros();
    let mut dz = ErrVec::zeros();
    for k in 0..N {
        // Entries where both Jacobians vanish stay zero (the Jacobians are sparse).
        if jv[k] == 0.0 && jw[k] == 0.0 && k != idx::TRACK {
            continue;
        }
        let mut da = jv[k] + jw[k] * half_tw;
        let mut db = jv[k] - jw[k] * half_tw;
        if k == idx::TRACK {
            da += 0.5 * w;
            db -= 0.5 * w;
        }
        let (ar, bl) = (da / kr, db / kl);
        du[k] = (ar + bl) * 0.5;
        dz[k] = (ar - bl) / geo.track_m;
    }
    du[idx::KR] -= 0.5 * a / (kr * kr);
    du[idx::KL] -= 0.5 * b / (kl * kl);
    dz[idx::KR] -= a / (kr * kr) / geo.track_m;
    dz[idx::KL] += b / (kl * kl) / geo.track_m;
    (du, dz)
}

/// Differential wheel yaw rate against the gyro: `r = ẑ_w(x) − z_w` with `v`, `jv` the base
/// speed (planar: from the wheels; inertial: `(Rᵀv)_x`) and the mean gyro rate.
pub fn wheel_yaw_constraint(
    x: &NominalState,
    geo: &Geometry,
    z_w: f64,
    v: f64,
    jv: &ErrVec,
    gyro_z_mean: f64,
    var: f64,
) -> Constraint<1> {
    let (w, jw) = gyro_yaw_rate(x, gyro_z_mean);
    let (_, (zw, dz)) = predicted_observables(x, geo, v, jv, w, &jw);
    Constraint {
        r: SVector::<f64, 1>::new(zw - z_w),
        h: SMatrix::<f64, 1, N>::from(dz.transpose()),
        noise_var: SVector::<f64, 1>::new(var),
    }
}

/// Sideslip `v_lat = c_β·u²·w` of the base and its Jacobian, from the speed `u` and yaw rate
/// `w` with their Jacobians.
pub fn sideslip(x: &NominalState, u: f64, ju: &ErrVec, w: f64, jw: &ErrVec) -> (f64, ErrVec) {
    let c = x.sideslip_coeff;
    let mut j = ju * (2.0 * c * u * w) + jw * (c * u * u);
    j[idx::SIDESLIP] += u * u * w;
    (c * u * u * w, j)
}

/// Gyro yaw rate `(1+s)(ω_m,z − b_z)` and its Jacobian.
pub fn gyro_yaw_rate(x: &NominalState, gyro_z: f64) -> (f64, ErrVec) {
    let mut j = ErrVec::zeros();
    j[idx::BG + 2] = -(1.0 + x.gyro_z_scale);
    j[idx::SGZ] = gyro_z - x.gyro_bias.z;
    ((1.0 + x.gyro_z_scale) * (gyro_z - x.gyro_bias.z), j)
}

/// Predicted front-wheel rim speeds `(left, right)` from base speed `u` and yaw rate `w`
/// (Ackermann, front track = `track_m`): `√((u ∓ wW/2)² + (wL)²)`.
pub fn front_rim_speeds(u: f64, w: f64, track_m: f64, wheelbase_m: f64) -> (f64, f64) {
    let lat = w * wheelbase_m;
    let l = ((u - 0.5 * w * track_m).powi(2) + lat * lat).sqrt();
    let r = ((u + 0.5 * w * track_m).powi(2) + lat * lat).sqrt();
    (l * u.signum(), r * u.signum())
}
