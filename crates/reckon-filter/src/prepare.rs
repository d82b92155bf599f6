//! Turning message contents into state-space [`Measurement`]s (rl `ros_filter.cpp`,
//! docs/robot_localization.md §4). Pure functions: the node supplies transforms and filter state.
//!
//! - Twist data (§4.2), target `base_link`: `ω_b = R·ω`, `v_b = R·v + r × ω_state`,
//!   covariance `B·Σ·Bᵀ` with `B = blockdiag(R, R)`.
//! - Pose data (§4.1), target the world frame: `pose_w = T·pose`, covariance rotated by
//!   `blockdiag(R_T, R_T)`.
//! - IMU orientation (§4.3): RPY offset subtraction then a rotation of the angle vector by the
//!   mounting yaw alone (rl's formula, not full rotation composition).
//! - IMU angular velocity (§4.4): `ω_b = R_bi·ω`.
//! - IMU acceleration (§4.5, noetic order): `a_b = R_bi·(a − g_s) + r × α − (r × ω) × ω`, with
//!   gravity `g_s` in the **sensor** frame removed before the rotation.
//! - Masks are rotated with their data ([`rotate_mask3`]); `two_d_mode` adds the planar
//!   pseudo-measurements ([`apply_two_d_mode`]).

use crate::measurement::Measurement;
use crate::state::*;
use nalgebra::{Isometry3, Matrix3, Matrix6, UnitQuaternion, Vector3};
use reckon_core::rotation::wrap_angle;

/// rl's mask rotation: row i of `R·diag(mask)` with norm ≥ 1e-6 sets entry i.
pub fn rotate_mask3(r: &Matrix3<f64>, mask: [bool; 3]) -> [bool; 3] {
    let mut out = [false; 3];
    for (i, o) in out.iter_mut().enumerate() {
        let n2: f64 = (0..3)
            .map(|k| if mask[k] { r[(i, k)] * r[(i, k)] } else { 0.0 })
            .sum();
        *o = n2.sqrt() >= 1e-6;
    }
    out
}

fn mask3(m: &Mask, off: usize) -> [bool; 3] {
    [m[off], m[off + 1], m[off + 2]]
}

fn put3(meas: &mut Measurement, off: usize, v: &Vector3<f64>, mask: [bool; 3]) {
    for k in 0..3 {
        meas.z[off + k] = v[k];
        meas.mask[off + k] = mask[k];
    }
}

fn put_cov3(meas: &mut Measurement, off: usize, c: &Matrix3<f64>) {
    meas.r.fixed_view_mut::<3, 3>(off, off).copy_from(c);
}

fn blockdiag_rotate(c: &Matrix6<f64>, r: &Matrix3<f64>) -> Matrix6<f64> {
    let mut b = Matrix6::zeros();
    b.fixed_view_mut::<3, 3>(0, 0).copy_from(r);
    b.fixed_view_mut::<3, 3>(3, 3).copy_from(r);
    b * c * b.transpose()
}

/// Twist (linear, angular, 6×6 covariance) measured in a sensor frame, into `base_link`.
/// `mask` is the sensor's 15-mask (velocity entries 6–11 are used).
pub fn twist_measurement(
    linear: &Vector3<f64>,
    angular: &Vector3<f64>,
    cov: &Matrix6<f64>,
    mask: &Mask,
    base_from_sensor: &Isometry3<f64>,
    state_omega: &Vector3<f64>,
    threshold: f64,
) -> Measurement {
    let r = base_from_sensor.rotation.to_rotation_matrix().into_inner();
    let t = base_from_sensor.translation.vector;
    let w_base = r * angular;
    let v_base = r * linear + t.cross(state_omega);
    let mut m = Measurement::new();
    m.mahalanobis_threshold = threshold;
    put3(&mut m, VX, &v_base, rotate_mask3(&r, mask3(mask, VX)));
    put3(&mut m, VROLL, &w_base, rotate_mask3(&r, mask3(mask, VROLL)));
    m.r.fixed_view_mut::<6, 6>(VX, VX)
        .copy_from(&blockdiag_rotate(cov, &r));
    m
}

/// A pose (position, orientation, 6×6 covariance) in some frame, into the world frame.
pub fn pose_measurement(
    position: &Vector3<f64>,
    orientation: &UnitQuaternion<f64>,
    cov: &Matrix6<f64>,
    mask: &Mask,
    world_from_frame: &Isometry3<f64>,
    threshold: f64,
) -> Measurement {
    let pose = Isometry3::from_parts((*position).into(), *orientation);
    let pw = world_from_frame * pose;
    let r = world_from_frame.rotation.to_rotation_matrix().into_inner();
    let rpy = reckon_core::rotation::rpy_from_quat(&pw.rotation);
    let mut m = Measurement::new();
    m.mahalanobis_threshold = threshold;
    put3(
        &mut m,
        X,
        &pw.translation.vector,
        rotate_mask3(&r, mask3(mask, X)),
    );
    put3(&mut m, ROLL, &rpy, rotate_mask3(&r, mask3(mask, ROLL)));
    m.r.fixed_view_mut::<6, 6>(X, X)
        .copy_from(&blockdiag_rotate(cov, &r));
    m
}

/// The IMU orientation as rl turns it into a base_link attitude (RPY offsets, then the angle
/// vector rotated by the mount yaw). Returns (roll, pitch, yaw) and the mount-yaw rotation.
pub fn imu_orientation_rpy(
    q_imu: &UnitQuaternion<f64>,
    base_from_imu: &Isometry3<f64>,
) -> (Vector3<f64>, Matrix3<f64>) {
    imu_orientation_rpy_with(q_imu, &MountRpy::of(base_from_imu))
}

/// The part of [`imu_orientation_rpy`] that depends on the mount only: its RPY and the
/// rotation by its yaw (computed once per mount, not per message).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MountRpy {
    pub rotation: UnitQuaternion<f64>,
    pub rpy: Vector3<f64>,
    pub yaw_rotation: Matrix3<f64>,
}

impl MountRpy {
    pub fn of(base_from_imu: &Isometry3<f64>) -> Self {
        let rpy = reckon_core::rotation::rpy_from_quat(&base_from_imu.rotation);
        MountRpy {
            rotation: base_from_imu.rotation,
            rpy,
            yaw_rotation: reckon_core::rotation::matrix_from_rpy(0.0, 0.0, rpy[2]),
        }
    }
}

/// [`imu_orientation_rpy`] with the mount's part given.
pub fn imu_orientation_rpy_with(
    q_imu: &UnitQuaternion<f64>,
    mount: &MountRpy,
) -> (Vector3<f64>, Matrix3<f64>) {
    let rpy0 = mount.rpy;
    let rpy_m = reckon_core::rotation::rpy_from_quat(q_imu);
    let d = Vector3::new(
        wrap_angle(rpy_m[0] - rpy0[0]),
        wrap_angle(rpy_m[1] - rpy0[1]),
        wrap_angle(rpy_m[2] - rpy0[2]),
    );
    let rz = mount.yaw_rotation;
    let d = rz * d;
    let q = reckon_core::rotation::quat_from_rpy(d[0], d[1], d[2]);
    (reckon_core::rotation::rpy_from_quat(&q), rz)
}

/// IMU orientation part (§4.3).
pub fn imu_orientation_measurement(
    rpy_base: &Vector3<f64>,
    mount_yaw: &Matrix3<f64>,
    cov: &Matrix3<f64>,
    mask: &Mask,
    threshold: f64,
) -> Measurement {
    let mut m = Measurement::new();
    m.mahalanobis_threshold = threshold;
    put3(
        &mut m,
        ROLL,
        rpy_base,
        rotate_mask3(mount_yaw, mask3(mask, ROLL)),
    );
    put_cov3(&mut m, ROLL, &(mount_yaw * cov * mount_yaw.transpose()));
    m
}

/// IMU angular-velocity part (§4.4).
pub fn imu_angular_measurement(
    omega: &Vector3<f64>,
    cov: &Matrix3<f64>,
    mask: &Mask,
    base_from_imu: &Isometry3<f64>,
    threshold: f64,
) -> Measurement {
    let r = base_from_imu.rotation.to_rotation_matrix().into_inner();
    let mut m = Measurement::new();
    m.mahalanobis_threshold = threshold;
    put3(
        &mut m,
        VROLL,
        &(r * omega),
        rotate_mask3(&r, mask3(mask, VROLL)),
    );
    put_cov3(&mut m, VROLL, &(r * cov * r.transpose()));
    m
}

/// Gravity in the IMU frame (§4.5). `imu_attitude` is the IMU's own orientation when it
/// reports one; otherwise the filter attitude `world_from_base` is used.
pub fn gravity_in_sensor(
    imu_attitude: Option<&UnitQuaternion<f64>>,
    relative: bool,
    base_from_imu: &Isometry3<f64>,
    world_from_base: &Matrix3<f64>,
    g: f64,
) -> Vector3<f64> {
    let gw = Vector3::new(0.0, 0.0, g);
    let r_bi = base_from_imu.rotation.to_rotation_matrix().into_inner();
    match imu_attitude {
        Some(q) => {
            let rq = q.to_rotation_matrix().into_inner();
            if relative {
                r_bi.transpose() * rq.transpose() * gw
            } else {
                rq.transpose() * gw
            }
        }
        None => (world_from_base * r_bi).transpose() * gw,
    }
}

/// IMU linear-acceleration part (§4.5, noetic form).
#[allow(clippy::too_many_arguments)]
pub fn imu_acceleration_measurement(
    accel: &Vector3<f64>,
    cov: &Matrix3<f64>,
    mask: &Mask,
    base_from_imu: &Isometry3<f64>,
    gravity_sensor: &Vector3<f64>,
    state_omega: &Vector3<f64>,
    angular_accel: &Vector3<f64>,
    threshold: f64,
) -> Measurement {
    let r = base_from_imu.rotation.to_rotation_matrix().into_inner();
    let t = base_from_imu.translation.vector;
    let a_base = r * (accel - gravity_sensor) + t.cross(angular_accel)
        - t.cross(state_omega).cross(state_omega);
    let mut m = Measurement::new();
    m.mahalanobis_threshold = threshold;
    put3(&mut m, AX, &a_base, rotate_mask3(&r, mask3(mask, AX)));
    put_cov3(&mut m, AX, &(r * cov * r.transpose()));
    m
}

/// two_d_mode: z, roll, pitch, vz, vroll, vpitch, az pinned to 0 with variance 1e-6.
pub fn apply_two_d_mode(m: &mut Measurement) {
    for i in [Z, ROLL, PITCH, VZ, VROLL, VPITCH, AZ] {
        m.z[i] = 0.0;
        m.r[(i, i)] = 1e-6;
        m.mask[i] = true;
    }
}

/// Differential mode (§4.6): the body twist between two poses `dt` seconds apart, and the
/// covariance `(Σ_cur + Σ_prev)·dt` (rl's dimensionally odd rule, kept for compatibility).
pub fn differential_twist(
    prev: &Isometry3<f64>,
    cur: &Isometry3<f64>,
    prev_cov: &Matrix6<f64>,
    cur_cov: &Matrix6<f64>,
    dt: f64,
) -> (Vector3<f64>, Vector3<f64>, Matrix6<f64>) {
    let delta = prev.inverse() * cur;
    let v = delta.translation.vector / dt;
    let w = reckon_core::rotation::rpy_from_quat(&delta.rotation) / dt;
    (v, w, (cur_cov + prev_cov) * dt)
}

/// Moves a pose mask (entries 0–5) into the velocity slots (6–11).
pub fn pose_mask_to_twist(mask: &Mask) -> Mask {
    let mut out = [false; STATE_SIZE];
    out[VX..VX + 6].copy_from_slice(&mask[..6]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::{FrameGraph, transform_from_xyz_rpy};
    use approx::assert_relative_eq;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn mask_rotates_with_a_quarter_turn() {
        // a sensor rotated 90° about z measuring only its x velocity updates base y
        let r = reckon_core::rotation::matrix_from_rpy(0.0, 0.0, FRAC_PI_2);
        assert_eq!(rotate_mask3(&r, [true, false, false]), [false, true, false]);
        // 45°: one flag spreads over two axes
        let r45 = reckon_core::rotation::matrix_from_rpy(0.0, 0.0, FRAC_PI_2 / 2.0);
        assert_eq!(
            rotate_mask3(&r45, [true, false, false]),
            [true, true, false]
        );
    }

    fn husky_mount() -> Isometry3<f64> {
        let mut g = FrameGraph::new();
        g.insert(&transform_from_xyz_rpy(
            "base_link",
            "imu_link",
            [0.0, -0.3, 0.52],
            [FRAC_PI_2, 0.0, -FRAC_PI_2],
        ))
        .unwrap();
        g.lookup("base_link", "imu_link").unwrap()
    }

    #[test]
    fn husky_gyro_mask_becomes_pitch_and_yaw_rate() {
        // docs/robot_localization.md §8 item 3: imu0_config (Vroll, Vpitch) becomes base (Vpitch, Vyaw)
        let mut mask = [false; STATE_SIZE];
        mask[VROLL] = true;
        mask[VPITCH] = true;
        let m = imu_angular_measurement(
            &Vector3::new(0.1, 0.2, 0.3),
            &(Matrix3::identity() * 4e-4),
            &mask,
            &husky_mount(),
            f64::MAX,
        );
        assert_eq!(&m.mask[VROLL..=VYAW], &[false, true, true]);
        // base_x = −imu_z, base_y = −imu_x, base_z = +imu_y
        assert_relative_eq!(m.z[VROLL], -0.3, epsilon = 1e-9);
        assert_relative_eq!(m.z[VPITCH], -0.1, epsilon = 1e-9);
        assert_relative_eq!(m.z[VYAW], 0.2, epsilon = 1e-9);
    }

    #[test]
    fn gravity_removed_in_sensor_frame_before_rotation() {
        // IMU at rest, level base: its attitude is world_from_imu = base_from_imu.
        let mount = husky_mount();
        let q = mount.rotation;
        let g_s = gravity_in_sensor(Some(&q), false, &mount, &Matrix3::identity(), 9.80665);
        // the accelerometer reads +g along the sensor's up axis (imu_y here)
        assert_relative_eq!(g_s, Vector3::new(0.0, 9.80665, 0.0), epsilon = 1e-9);
        let mut mask = [false; STATE_SIZE];
        mask[AX] = true;
        mask[AY] = true;
        mask[AZ] = true;
        let m = imu_acceleration_measurement(
            &Vector3::new(0.0, 9.80665, 0.0),
            &Matrix3::identity(),
            &mask,
            &mount,
            &g_s,
            &Vector3::zeros(),
            &Vector3::zeros(),
            f64::MAX,
        );
        assert_relative_eq!(m.z.fixed_rows::<3>(AX).norm(), 0.0, epsilon = 1e-9);
        // without orientation the filter attitude gives the same result
        let g2 = gravity_in_sensor(None, false, &mount, &Matrix3::identity(), 9.80665);
        assert_relative_eq!(g2, g_s, epsilon = 1e-9);
    }

    #[test]
    fn lever_arm_twist() {
        // sensor 1 m ahead of base, robot turning at 1 rad/s: the sensor sees 1 m/s sideways
        // more than the base; v_base = v_s + r × ω = (0,1,0) + (1,0,0)×(0,0,1) = (0,0,0)
        let t = Isometry3::translation(1.0, 0.0, 0.0);
        let mut mask = [false; STATE_SIZE];
        mask[VY] = true;
        let m = twist_measurement(
            &Vector3::new(0.0, 1.0, 0.0),
            &Vector3::zeros(),
            &(Matrix6::identity() * 0.01),
            &mask,
            &t,
            &Vector3::new(0.0, 0.0, 1.0),
            f64::MAX,
        );
        assert_relative_eq!(m.z[VY], 0.0, epsilon = 1e-12);
    }

    #[test]
    fn imu_orientation_level_mount_passes_through() {
        let q = reckon_core::rotation::quat_from_rpy(0.1, -0.2, 1.0);
        let (rpy, rz) = imu_orientation_rpy(&q, &Isometry3::identity());
        assert_relative_eq!(rpy, Vector3::new(0.1, -0.2, 1.0), epsilon = 1e-12);
        assert_relative_eq!(rz, Matrix3::identity(), epsilon = 1e-12);
    }

    #[test]
    fn differential_twist_closed_form() {
        let p0 = Isometry3::identity();
        let p1 = Isometry3::from_parts(
            nalgebra::Translation3::new(0.5, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.1),
        );
        let c = Matrix6::identity() * 0.01;
        let (v, w, cov) = differential_twist(&p0, &p1, &c, &c, 0.5);
        assert_relative_eq!(v[0], 1.0, epsilon = 1e-12);
        assert_relative_eq!(w[2], 0.2, epsilon = 1e-12);
        assert_relative_eq!(cov[(0, 0)], 0.01, epsilon = 1e-15);
    }
}
