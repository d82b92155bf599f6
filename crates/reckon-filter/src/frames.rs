//! Static transforms (`/tf_static`, `--tf`) and lookups between frames.
//!
//! Every edge stores `parent_from_child` (a [`TransformStamped`] maps child coordinates into
//! the parent). [`FrameGraph::lookup`] composes edges in either direction along the unique
//! path (breadth-first) and returns `target_from_source`. Frame names are compared without a
//! leading `/` (ROS 1 `tf_prefix` style).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use reckon_core::msg::{Header, TransformStamped};
use std::collections::{HashMap, VecDeque};

/// Normalised frame name.
pub fn frame_key(name: &str) -> &str {
    name.trim_start_matches('/')
}

/// A set of static transforms.
#[derive(Debug, Clone, Default)]
pub struct FrameGraph {
    /// frame → [(neighbour, neighbour_from_frame)]
    adj: HashMap<String, Vec<(String, Isometry3<f64>)>>,
}

impl FrameGraph {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds (or replaces) one transform. Errors on non-finite values or a zero quaternion.
    pub fn insert(&mut self, t: &TransformStamped) -> Result<(), String> {
        let parent = frame_key(&t.header.frame_id).to_string();
        let child = frame_key(&t.child_frame_id).to_string();
        if parent.is_empty() || child.is_empty() || parent == child {
            return Err(format!(
                "transform '{}' → '{}': parent and child must be distinct, non-empty frames",
                t.header.frame_id, t.child_frame_id
            ));
        }
        if !t.translation.iter().all(|v| v.is_finite()) {
            return Err(format!(
                "transform {parent} → {child}: non-finite translation"
            ));
        }
        let q = reckon_core::rotation::normalize_quat(&t.rotation)
            .ok_or_else(|| format!("transform {parent} → {child}: invalid quaternion"))?;
        let parent_from_child = Isometry3::from_parts(Translation3::from(t.translation), q);
        self.remove_edge(&parent, &child);
        self.adj
            .entry(parent.clone())
            .or_default()
            .push((child.clone(), parent_from_child.inverse()));
        self.adj
            .entry(child)
            .or_default()
            .push((parent, parent_from_child));
        Ok(())
    }

    fn remove_edge(&mut self, a: &str, b: &str) {
        if let Some(v) = self.adj.get_mut(a) {
            v.retain(|(n, _)| n != b);
        }
        if let Some(v) = self.adj.get_mut(b) {
            v.retain(|(n, _)| n != a);
        }
    }

    /// True if any transform mentions `frame`.
    pub fn knows(&self, frame: &str) -> bool {
        self.adj
            .get(frame_key(frame))
            .is_some_and(|v| !v.is_empty())
    }

    /// `target_from_source`, identity for the same frame, `None` when not connected.
    pub fn lookup(&self, target: &str, source: &str) -> Option<Isometry3<f64>> {
        let (target, source) = (frame_key(target), frame_key(source));
        if target == source {
            return Some(Isometry3::identity());
        }
        // BFS from source; value = frame_from_source
        let mut seen: HashMap<&str, Isometry3<f64>> = HashMap::new();
        seen.insert(source, Isometry3::identity());
        let mut q = VecDeque::from([source]);
        while let Some(f) = q.pop_front() {
            let f_from_source = seen[f];
            for (n, n_from_f) in self.adj.get(f).map(|v| v.as_slice()).unwrap_or(&[]) {
                if seen.contains_key(n.as_str()) {
                    continue;
                }
                let n_from_source = n_from_f * f_from_source;
                if n == target {
                    return Some(n_from_source);
                }
                seen.insert(n.as_str(), n_from_source);
                q.push_back(n.as_str());
            }
        }
        None
    }
}

/// A static transform from `x y z roll pitch yaw` (metres, radians; `R = Rz·Ry·Rx`).
pub fn transform_from_xyz_rpy(
    parent: &str,
    child: &str,
    xyz: [f64; 3],
    rpy: [f64; 3],
) -> TransformStamped {
    let q = UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]);
    TransformStamped {
        header: Header {
            stamp_ns: 0,
            frame_id: parent.to_string(),
        },
        child_frame_id: child.to_string(),
        translation: Vector3::new(xyz[0], xyz[1], xyz[2]),
        rotation: *q.quaternion(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn husky_imu_mount_maps_axes_as_documented() {
        // base_x = −imu_z, base_y = −imu_x, base_z = +imu_y (data README)
        let mut g = FrameGraph::new();
        g.insert(&transform_from_xyz_rpy(
            "base_link",
            "imu_link",
            [0.0, -0.3, 0.52],
            [FRAC_PI_2, 0.0, -FRAC_PI_2],
        ))
        .unwrap();
        let t = g.lookup("base_link", "/imu_link").unwrap();
        let r = t.rotation;
        assert_relative_eq!(r * Vector3::z(), -Vector3::x(), epsilon = 1e-9);
        assert_relative_eq!(r * Vector3::x(), -Vector3::y(), epsilon = 1e-9);
        assert_relative_eq!(r * Vector3::y(), Vector3::z(), epsilon = 1e-9);
        // the mean accelerometer reading at rest (README) becomes ≈ (0.049, 0.007, 9.799)
        let a = r * Vector3::new(-0.007, 9.799, -0.049);
        assert_relative_eq!(a, Vector3::new(0.049, 0.007, 9.799), epsilon = 1e-9);
        // inverse direction and chains
        let back = g.lookup("imu_link", "base_link").unwrap();
        assert_relative_eq!(
            (back * t).to_homogeneous(),
            Isometry3::identity().to_homogeneous(),
            epsilon = 1e-12
        );
        g.insert(&transform_from_xyz_rpy(
            "odom",
            "base_link",
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
        ))
        .unwrap();
        let p = g.lookup("odom", "imu_link").unwrap() * nalgebra::Point3::origin();
        assert_relative_eq!(p.coords, Vector3::new(1.0, -0.3, 0.52), epsilon = 1e-12);
        assert!(g.lookup("map", "imu_link").is_none());
    }
}
