//! Sensor mounts of the ESKF: full static transforms (rotation and lever arm) from the
//! configuration (`[eskf.frames] transforms`), the command line (`--tf`) and `/tf_static`,
//! resolved along the frame graph (any chain, either direction) to `base_from_sensor`.
//!
//! A sensor frame the graph does not connect to the base frame (or an empty `frame_id`)
//! falls back to `[eskf.imu] base_from_imu_rpy` (rotation only, no lever arm) for the IMU and
//! to the identity for a GNSS antenna.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use reckon_core::msg::TransformStamped;
use reckon_core::rotation::quat_from_rpy;

use crate::frames::FrameGraph;

/// The text form of `--tf` and `[eskf.frames] transforms` (range-checked).
pub use crate::frames::parse_transform;

/// The frame graph with the base frame and the fallbacks.
#[derive(Debug, Clone)]
pub struct Mounts {
    graph: FrameGraph,
    base_frame: String,
    imu_fallback: UnitQuaternion<f64>,
    cache: BTreeMap<String, Option<Isometry3<f64>>>,
}

impl Mounts {
    /// `base_frame` (e.g. `base_link`), the IMU fallback rotation (roll, pitch, yaw).
    pub fn new(base_frame: &str, imu_fallback_rpy: [f64; 3]) -> Self {
        let [r, p, y] = imu_fallback_rpy;
        Self {
            graph: FrameGraph::new(),
            base_frame: base_frame.to_string(),
            imu_fallback: quat_from_rpy(r, p, y),
            cache: BTreeMap::new(),
        }
    }

    /// Adds (or replaces) a static transform.
    pub fn insert(&mut self, t: &TransformStamped) -> Result<(), String> {
        self.graph.insert(t)?;
        self.cache.clear();
        Ok(())
    }

    /// `base_from_frame` along the graph, `None` when not connected.
    pub fn lookup(&mut self, frame: &str) -> Option<Isometry3<f64>> {
        if frame.is_empty() {
            return None;
        }
        if let Some(v) = self.cache.get(frame) {
            return *v;
        }
        let v = self.graph.lookup(&self.base_frame, frame);
        self.cache.insert(frame.to_string(), v);
        v
    }

    /// `base_from_imu`: the graph's transform, else the configured rotation.
    pub fn imu(&mut self, frame: &str) -> Isometry3<f64> {
        self.lookup(frame)
            .unwrap_or_else(|| Isometry3::from_parts(Translation3::identity(), self.imu_fallback))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::Vector3;

    #[test]
    fn chains_resolve_with_lever_arm_and_parent() {
        // base_link → mast (1 m up) → gps (0.2 m forward of the mast, yawed 90°)
        let mut m = Mounts::new("base_link", [0.0; 3]);
        m.insert(&parse_transform("base_link mast 0 0 1 0 0 0").unwrap())
            .unwrap();
        m.insert(&parse_transform("mast gps 0.2 0 0 0 0 1.5707963267948966").unwrap())
            .unwrap();
        let t = m.lookup("gps").expect("connected");
        assert_relative_eq!(
            t.translation.vector,
            Vector3::new(0.2, 0.0, 1.0),
            epsilon = 1e-12
        );
        assert_relative_eq!(t.rotation * Vector3::x(), Vector3::y(), epsilon = 1e-12);
        // unknown frame: IMU fallback rotation, no lever arm
        let mut m = Mounts::new("base_link", [0.0, 0.0, 0.5]);
        let f = m.imu("imu_link");
        assert_eq!(f.translation.vector, Vector3::zeros());
        assert_relative_eq!(f.rotation.angle(), 0.5, epsilon = 1e-12);
    }

    #[test]
    fn bad_transform_strings_name_the_field() {
        assert!(parse_transform("a b 0 0").unwrap_err().contains("8 fields"));
        assert!(
            parse_transform("a b 0 0 x 0 0 0")
                .unwrap_err()
                .contains("'x'")
        );
        assert!(parse_transform("a b 0 0 NaN 0 0 0").is_err());
    }
}
