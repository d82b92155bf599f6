//! The IMU mount from the data: roll and pitch from the accelerometer's gravity vector at
//! rest, the tilt between that vector and the one a given `base_link → imu` rotation
//! predicts, and the yaw of the mount from the forward acceleration while accelerating and
//! braking. Plain functions, no I/O.
//!
//! Conventions: `R_bi = Rz(ψ)·Ry(θ)·Rx(φ)` maps IMU coordinates into `base_link` (REP-103,
//! the `--tf` / `/tf_static` rotation). At rest on level ground the accelerometer reads the
//! specific force `f_imu = R_biᵀ·(0, 0, g)`, so
//! `φ = atan2(f_y, f_z)`, `θ = atan2(−f_x, √(f_y² + f_z²))` recover the mount's roll and pitch
//! (its yaw does not enter). The yaw follows from the horizontal specific force in the IMU
//! frame levelled by (φ, θ): `a_lev = Ry(θ)·Rx(φ)·f_imu − g·ẑ = Rz(−ψ)·(a_fwd, a_lat)` with
//! the base's forward acceleration `a_fwd = dv/dt` and lateral `a_lat = v·ω`; the ψ that fits
//! a set of such pairs best (least squares, closed form) is
//! `ψ = atan2(Σ (u_y·a_x − u_x·a_y), Σ (u_x·a_x + u_y·a_y))` with `u = (a_fwd, a_lat)`.

use nalgebra::{Matrix3, Vector3};

/// Roll and pitch (rad) of an IMU whose accelerometer reads the specific force `f` at rest.
pub fn roll_pitch_from_gravity(f: &Vector3<f64>) -> (f64, f64) {
    let roll = f.y.atan2(f.z);
    let pitch = (-f.x).atan2((f.y * f.y + f.z * f.z).sqrt());
    (roll, pitch)
}

/// The angle (rad) between the measured specific force `f_imu` at rest and the one the
/// mount `base_from_imu` predicts on level ground, `R_biᵀ·ẑ`.
pub fn tilt_mismatch(f_imu: &Vector3<f64>, base_from_imu: &Matrix3<f64>) -> Option<f64> {
    let n = f_imu.norm();
    if n.is_nan() || n <= 0.0 {
        return None;
    }
    let expected = base_from_imu.transpose() * Vector3::z();
    Some((f_imu.dot(&expected) / n).clamp(-1.0, 1.0).acos())
}

/// `Ry(pitch)·Rx(roll)`: levels IMU coordinates (the mount without its yaw).
pub fn leveling(roll: f64, pitch: f64) -> Matrix3<f64> {
    reckon_core::rotation::matrix_from_rpy(roll, pitch, 0.0)
}

/// The mount yaw ψ (rad) that best maps base accelerations `u = (a_fwd, a_lat)` onto the
/// levelled horizontal IMU accelerations `a` (`a ≈ Rz(−ψ)·u`), and the energy `Σ|u|²` it
/// rests on; `None` without any excitation.
pub fn mount_yaw(pairs: &[([f64; 2], [f64; 2])]) -> Option<(f64, f64)> {
    let (mut s, mut c, mut e) = (0.0, 0.0, 0.0);
    for (u, a) in pairs {
        s += u[1] * a[0] - u[0] * a[1];
        c += u[0] * a[0] + u[1] * a[1];
        e += u[0] * u[0] + u[1] * u[1];
    }
    (e > 0.0 && (s != 0.0 || c != 0.0)).then(|| (s.atan2(c), e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use reckon_core::rotation::matrix_from_rpy;
    use std::f64::consts::FRAC_PI_2;

    const G: f64 = 9.80665;

    #[test]
    fn roll_and_pitch_of_a_mount_come_back_from_its_gravity_reading() {
        for (r, p, y) in [
            (0.0, 0.0, -FRAC_PI_2),
            (FRAC_PI_2, 0.0, -FRAC_PI_2),
            (0.1, -0.2, 2.0),
        ] {
            let rbi = matrix_from_rpy(r, p, y);
            let f = rbi.transpose() * Vector3::new(0.0, 0.0, G);
            let (rr, pp) = roll_pitch_from_gravity(&f);
            assert!(
                (rr - r).abs() < 1e-12 && (pp - p).abs() < 1e-12,
                "{r} {p}: {rr} {pp}"
            );
            assert!(tilt_mismatch(&f, &rbi).unwrap() < 1e-7);
        }
        // the Husky's reading at rest (its README): roll ≈ +90°, pitch ≈ 0
        let f = Vector3::new(-0.007, 9.799, -0.049);
        let (r, p) = roll_pitch_from_gravity(&f);
        assert!(
            (r.to_degrees() - 90.2865).abs() < 1e-3,
            "{}",
            r.to_degrees()
        );
        assert!((p.to_degrees() - 0.0409).abs() < 1e-3, "{}", p.to_degrees());
    }

    #[test]
    fn a_mount_tilted_by_3_degrees_is_3_degrees_off() {
        let told = matrix_from_rpy(0.0, 0.0, -FRAC_PI_2);
        let actual = matrix_from_rpy(3f64.to_radians(), 0.0, -FRAC_PI_2);
        let f = actual.transpose() * Vector3::new(0.0, 0.0, G);
        let m = tilt_mismatch(&f, &told).unwrap();
        assert!((m.to_degrees() - 3.0).abs() < 1e-9);
    }

    #[test]
    fn mount_yaw_from_forward_and_lateral_accelerations() {
        // IMU turned by ψ = −90° about z (Kingston's), level: a = Rz(+90°)·u = (−u_y, u_x)
        let psi = -FRAC_PI_2;
        let rot = |u: [f64; 2]| {
            let (s, c) = (-psi).sin_cos();
            [c * u[0] - s * u[1], s * u[0] + c * u[1]]
        };
        let us = [[1.0, 0.0], [-2.0, 0.3], [0.5, -1.0], [0.0, 0.2]];
        let pairs: Vec<_> = us.iter().map(|u| (*u, rot(*u))).collect();
        let (y, e) = mount_yaw(&pairs).unwrap();
        assert!((y - psi).abs() < 1e-12, "{y}");
        assert!((e - (1.0 + 4.09 + 1.25 + 0.04)).abs() < 1e-12);
        assert!(mount_yaw(&[]).is_none());
    }
}
