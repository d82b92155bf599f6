//! Trajectories: time-stamped poses `world_from_base` with optional pose covariance.
//!
//! A [`Trajectory`] is the common input of every metric in this crate. Stamps are seconds on
//! whatever clock the source used (TUM: Unix time; KITTI: the pose index). Poses are rigid
//! transforms `world_from_base` (REP-105: `odom → base_link` or the truth frame). The optional
//! pose covariance comes from the 6×6 ROS `PoseWithCovariance` matrix in (x, y, z, roll, pitch,
//! yaw) order, as `nav_msgs/Odometry` carries it; what NEES consumes of it, the (x, y, z, yaw)
//! block, is kept ([`PositionYawCovariance`]: 128 bytes a pose instead of 288, which decides
//! the memory of a long replay's metrics).

use crate::EvalError;
use nalgebra::{Isometry3, Matrix2, Matrix3, Matrix4, Matrix6, UnitQuaternion, Vector3};

/// The (x, y, z, yaw) rows and columns of a 6×6 pose covariance, entry for entry (no
/// symmetrisation: the consumers do what they did with the 6×6 matrix).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionYawCovariance(pub Matrix4<f64>);

/// Rows of a 6×6 pose covariance that [`PositionYawCovariance`] keeps.
const KEPT: [usize; 4] = [0, 1, 2, 5];

impl PositionYawCovariance {
    /// The kept block of a (x y z roll pitch yaw) covariance.
    pub fn from_pose6(c: &Matrix6<f64>) -> Self {
        Self(Matrix4::from_fn(|i, j| c[(KEPT[i], KEPT[j])]))
    }

    /// The same from any 6×6 indexable pose covariance (`c(i, j)` in x y z roll pitch yaw).
    pub fn from_fn6(c: impl Fn(usize, usize) -> f64) -> Self {
        Self(Matrix4::from_fn(|i, j| c(KEPT[i], KEPT[j])))
    }

    /// The (x, y) block.
    pub fn xy(&self) -> Matrix2<f64> {
        self.0.fixed_view::<2, 2>(0, 0).into_owned()
    }

    /// The (x, y, z) block.
    pub fn xyz(&self) -> Matrix3<f64> {
        self.0.fixed_view::<3, 3>(0, 0).into_owned()
    }

    /// The (x, y, yaw) block.
    pub fn xy_yaw(&self) -> Matrix3<f64> {
        let idx = [0usize, 1, 3];
        Matrix3::from_fn(|r, s| self.0[(idx[r], idx[s])])
    }

    /// The covariance of `a·p` for positions `p` (yaw unchanged): `B·C·Bᵀ`, `B = diag(a, 1)`.
    pub fn transformed(&self, a: &Matrix3<f64>) -> Self {
        let mut b = Matrix4::<f64>::zeros();
        b.fixed_view_mut::<3, 3>(0, 0).copy_from(a);
        b[(3, 3)] = 1.0;
        Self(b * self.0 * b.transpose())
    }
}

/// Time-stamped poses (`world_from_base`), optionally with pose covariance.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    /// Stamps in seconds, non-decreasing.
    pub stamps: Vec<f64>,
    /// `world_from_base` for each stamp.
    pub poses: Vec<Isometry3<f64>>,
    /// Pose covariance per pose (its x y z yaw block), when the source has one.
    pub pose_covariance: Option<Vec<PositionYawCovariance>>,
}

impl Trajectory {
    /// A trajectory without covariance. Fails when the lengths differ.
    pub fn new(stamps: Vec<f64>, poses: Vec<Isometry3<f64>>) -> Result<Self, EvalError> {
        let t = Trajectory {
            stamps,
            poses,
            pose_covariance: None,
        };
        t.validate()?;
        Ok(t)
    }

    /// Number of poses.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// True when there are no poses.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// Checks lengths, finiteness and that stamps never go backwards.
    pub fn validate(&self) -> Result<(), EvalError> {
        if self.stamps.len() != self.poses.len() {
            return Err(EvalError::Trajectory(format!(
                "{} stamps but {} poses",
                self.stamps.len(),
                self.poses.len()
            )));
        }
        if let Some(c) = &self.pose_covariance
            && c.len() != self.poses.len()
        {
            return Err(EvalError::Trajectory(format!(
                "{} covariances but {} poses",
                c.len(),
                self.poses.len()
            )));
        }
        for (i, (s, p)) in self.stamps.iter().zip(&self.poses).enumerate() {
            if !s.is_finite() {
                return Err(EvalError::Trajectory(format!(
                    "pose {i}: stamp {s} is not finite"
                )));
            }
            let v = p.translation.vector;
            let q = p.rotation.quaternion().coords;
            if !(v.iter().all(|x| x.is_finite()) && q.iter().all(|x| x.is_finite())) {
                return Err(EvalError::Trajectory(format!(
                    "pose {i} at t = {s}: not finite"
                )));
            }
            if i > 0 && *s < self.stamps[i - 1] {
                return Err(EvalError::Trajectory(format!(
                    "pose {i}: stamp {s} is before the previous stamp {}",
                    self.stamps[i - 1]
                )));
            }
        }
        Ok(())
    }

    /// Fails when two poses share a stamp but contradict each other (more than 0.1 m apart or
    /// 0.1 rad turned): a trajectory is one pose per time, and which of the two to score would
    /// be a guess. Repeats within that (real motion-capture files repeat stamps with mm-level
    /// jitter, e.g. TUM fr2/desk: 1 mm, 0.011 rad) pass, and evo keeps them too.
    pub fn check_one_pose_per_stamp(&self) -> Result<(), EvalError> {
        for i in 1..self.len() {
            if self.stamps[i] != self.stamps[i - 1] {
                continue;
            }
            let apart = (self.position(i) - self.position(i - 1)).norm();
            let turned = self.poses[i].rotation.angle_to(&self.poses[i - 1].rotation);
            if apart > 0.1 || turned > 0.1 {
                return Err(EvalError::Trajectory(format!(
                    "poses {} and {i} share the stamp {} s but lie {apart:.3} m apart \
                     ({turned:.6} rad turned): one pose per stamp",
                    i - 1,
                    self.stamps[i]
                )));
            }
        }
        Ok(())
    }

    /// Position of pose `i` (`world_from_base` translation).
    pub fn position(&self, i: usize) -> Vector3<f64> {
        self.poses[i].translation.vector
    }

    /// All positions.
    pub fn positions(&self) -> Vec<Vector3<f64>> {
        self.poses.iter().map(|p| p.translation.vector).collect()
    }

    /// Heading (yaw about the world z axis) of pose `i`, radians in (−π, π].
    pub fn yaw(&self, i: usize) -> f64 {
        yaw_of(&self.poses[i].rotation)
    }

    /// Path length: Σ‖p_k − p_{k−1}‖ over all poses (evo `arc_len`).
    pub fn path_length(&self) -> f64 {
        self.poses
            .windows(2)
            .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
            .sum()
    }

    /// Accumulated path length at each pose, starting at 0.
    pub fn accumulated_distances(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.len());
        let mut acc = 0.0;
        for (i, p) in self.poses.iter().enumerate() {
            if i > 0 {
                acc += (p.translation.vector - self.poses[i - 1].translation.vector).norm();
            }
            out.push(acc);
        }
        out
    }

    /// Duration from the first to the last stamp (0 when fewer than two poses).
    pub fn duration(&self) -> f64 {
        match (self.stamps.first(), self.stamps.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// The sub-trajectory at the given indices (in that order), covariance included.
    pub fn select(&self, indices: &[usize]) -> Trajectory {
        Trajectory {
            stamps: indices.iter().map(|&i| self.stamps[i]).collect(),
            poses: indices.iter().map(|&i| self.poses[i]).collect(),
            pose_covariance: self
                .pose_covariance
                .as_ref()
                .map(|c| indices.iter().map(|&i| c[i]).collect()),
        }
    }
}

/// A plane the poses may be projected onto before APE and RPE (evo `--project_to_plane`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Plane {
    Xy,
    Xz,
    Yz,
}

impl Plane {
    /// The CLI / JSON name.
    pub fn name(self) -> &'static str {
        match self {
            Plane::Xy => "xy",
            Plane::Xz => "xz",
            Plane::Yz => "yz",
        }
    }

    /// The axis normal to the plane (0 = x, 1 = y, 2 = z).
    fn normal_axis(self) -> usize {
        match self {
            Plane::Xy => 2,
            Plane::Xz => 1,
            Plane::Yz => 0,
        }
    }
}

impl Trajectory {
    /// The trajectory projected onto `plane` as evo 1.x projects it (`PosePath3D.project`):
    /// the coordinate along the plane's normal is set to 0, and the rotation is replaced by the
    /// rotation about the normal by the matching static-xyz Euler angle of the pose (z: yaw,
    /// y: pitch, x: roll, from `R = Rz(yaw)·Ry(pitch)·Rx(roll)`; in gimbal lock, where
    /// `√(R₀₀² + R₁₀²) ≤ 4ε`, evo's yaw is 0). Covariances are kept as they are.
    pub fn projected(&self, plane: Plane) -> Trajectory {
        let axis = plane.normal_axis();
        let poses = self
            .poses
            .iter()
            .map(|p| {
                let mut t = p.translation.vector;
                t[axis] = 0.0;
                let angle = static_xyz_euler(&p.rotation.to_rotation_matrix())[axis];
                let mut unit = Vector3::zeros();
                unit[axis] = 1.0;
                Isometry3::from_parts(
                    t.into(),
                    UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_unchecked(unit), angle),
                )
            })
            .collect();
        Trajectory {
            stamps: self.stamps.clone(),
            poses,
            pose_covariance: self.pose_covariance.clone(),
        }
    }
}

/// Static-xyz Euler angles (roll, pitch, yaw) of `r = Rz(yaw)·Ry(pitch)·Rx(roll)`, as
/// `transformations.euler_from_matrix(R, "sxyz")` (Gohlke) computes them, gimbal lock included.
fn static_xyz_euler(r: &nalgebra::Rotation3<f64>) -> [f64; 3] {
    let m = r.matrix();
    let cy = (m[(0, 0)] * m[(0, 0)] + m[(1, 0)] * m[(1, 0)]).sqrt();
    if cy > 4.0 * f64::EPSILON {
        [
            m[(2, 1)].atan2(m[(2, 2)]),
            (-m[(2, 0)]).atan2(cy),
            m[(1, 0)].atan2(m[(0, 0)]),
        ]
    } else {
        [(-m[(1, 2)]).atan2(m[(1, 1)]), (-m[(2, 0)]).atan2(cy), 0.0]
    }
}

/// Yaw of a rotation: `atan2(2(wz + xy), 1 − 2(y² + z²))` (tf2 / REP-103).
pub fn yaw_of(q: &UnitQuaternion<f64>) -> f64 {
    let q = q.quaternion();
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// Rotation angle |θ| ∈ [0, π] of a unit quaternion, computed as `2·atan2(‖v‖, |w|)`,
/// which keeps full relative precision for small angles (unlike `acos`).
pub fn rotation_angle(q: &UnitQuaternion<f64>) -> f64 {
    let q = q.quaternion();
    2.0 * q.vector().norm().atan2(q.w.abs())
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::Translation3;

    fn at(x: f64, y: f64) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::new(x, y, 0.0), UnitQuaternion::identity())
    }

    #[test]
    fn issue30_projection_keeps_the_plane_and_the_turn_about_its_normal() {
        // Pose at (1, 2, 3) turned yaw 0.4, pitch 0.2, roll 0.1 (R = Rz·Ry·Rx).
        let q = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.4);
        let t = Trajectory::new(
            vec![0.0],
            vec![Isometry3::from_parts(Translation3::new(1.0, 2.0, 3.0), q)],
        )
        .unwrap();
        let xy = t.projected(Plane::Xy);
        assert_eq!(xy.position(0), Vector3::new(1.0, 2.0, 0.0));
        let (axis, angle) = xy.poses[0].rotation.axis_angle().unwrap();
        assert_relative_eq!(angle, 0.4, epsilon = 1e-12);
        assert_relative_eq!(axis.into_inner(), Vector3::z(), epsilon = 1e-12);
        let xz = t.projected(Plane::Xz);
        assert_eq!(xz.position(0), Vector3::new(1.0, 0.0, 3.0));
        let (axis, angle) = xz.poses[0].rotation.axis_angle().unwrap();
        assert_relative_eq!(angle, 0.2, epsilon = 1e-12);
        assert_relative_eq!(axis.into_inner(), Vector3::y(), epsilon = 1e-12);
        let yz = t.projected(Plane::Yz);
        assert_eq!(yz.position(0), Vector3::new(0.0, 2.0, 3.0));
        assert_relative_eq!(yz.poses[0].rotation.angle(), 0.1, epsilon = 1e-12);
        // gimbal lock (pitch 90°): evo's yaw is 0
        let lock = UnitQuaternion::from_euler_angles(0.0, std::f64::consts::FRAC_PI_2, 0.7);
        let e = static_xyz_euler(&lock.to_rotation_matrix());
        assert_eq!(e[2], 0.0);
    }

    #[test]
    fn two_different_poses_at_one_stamp_are_refused_identical_repeats_pass() {
        let t = Trajectory::new(
            vec![0.0, 1.0, 1.0],
            vec![at(0.0, 0.0), at(1.0, 0.0), at(6.0, 0.0)],
        )
        .unwrap();
        let e = t.check_one_pose_per_stamp().unwrap_err().to_string();
        assert!(e.contains("5.000 m") && e.contains("poses 1 and 2"), "{e}");
        let t = Trajectory::new(
            vec![0.0, 1.0, 1.0],
            vec![at(0.0, 0.0), at(1.0, 0.0), at(1.0, 0.0)],
        )
        .unwrap();
        assert!(t.check_one_pose_per_stamp().is_ok());
    }

    #[test]
    fn path_length_of_a_3_4_5_walk() {
        let t = Trajectory::new(
            vec![0.0, 1.0, 2.0],
            vec![at(0.0, 0.0), at(3.0, 4.0), at(3.0, 0.0)],
        )
        .unwrap();
        assert_relative_eq!(t.path_length(), 9.0, epsilon = 1e-15);
        assert_eq!(t.accumulated_distances(), vec![0.0, 5.0, 9.0]);
        assert_relative_eq!(t.duration(), 2.0);
    }

    #[test]
    fn rejects_backwards_stamps_and_length_mismatch() {
        assert!(Trajectory::new(vec![0.0, -1.0], vec![at(0.0, 0.0), at(1.0, 0.0)]).is_err());
        assert!(Trajectory::new(vec![0.0], vec![at(0.0, 0.0), at(1.0, 0.0)]).is_err());
    }

    #[test]
    fn yaw_and_angle_of_known_rotations() {
        let q = UnitQuaternion::from_euler_angles(0.0, 0.0, 2.5);
        assert_relative_eq!(yaw_of(&q), 2.5, epsilon = 1e-14);
        let small = UnitQuaternion::from_euler_angles(1e-9, 0.0, 0.0);
        assert_relative_eq!(rotation_angle(&small), 1e-9, max_relative = 1e-12);
        let half = UnitQuaternion::from_euler_angles(0.0, 3.0, 0.0);
        assert_relative_eq!(rotation_angle(&half), 3.0, epsilon = 1e-14);
    }
}
