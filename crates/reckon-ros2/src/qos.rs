//! The QoS profiles ROS 2 nodes use, as RustDDS policies.
//!
//! - **sensor data** (rclcpp `SensorDataQoS`): best effort, volatile, keep last *depth*. A
//!   best-effort reader matches both best-effort and reliable writers, so subscribing with it
//!   accepts every sensor driver; the node uses the input's rl queue size as the depth.
//! - **reliable** (rclcpp's default): reliable, volatile, keep last *depth* (10 for
//!   `odometry/filtered`, as robot_localization publishes it).
//! - **tf**: reliable, volatile, keep last 100 (tf2's `DynamicBroadcasterQoS`/listener QoS).
//! - **tf_static**: reliable, transient local, keep last 1: a late joiner still receives the
//!   latched static transforms (tf2's `StaticBroadcasterQoS`).
//! - **clock** (rclcpp `ClockQoS`): best effort, volatile, keep last 1.
//!
//! A reliable reader does not match a best-effort writer, which is why every input reader is
//! best effort unless the publisher's QoS is known to be reliable.

use ros2_client::QosProfile;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use rustdds::QosPolicies;

/// The reliability/durability/depth triple a reader or writer is created with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    pub reliable: bool,
    pub transient_local: bool,
    pub depth: usize,
}

impl Qos {
    /// Best effort, volatile, keep last `depth` (rclcpp's sensor-data QoS has depth 5).
    pub fn sensor_data(depth: usize) -> Qos {
        Qos {
            reliable: false,
            transient_local: false,
            depth: depth.max(1),
        }
    }

    /// Reliable, volatile, keep last `depth` (rclcpp's default has depth 10).
    pub fn reliable(depth: usize) -> Qos {
        Qos {
            reliable: true,
            transient_local: false,
            depth: depth.max(1),
        }
    }

    /// `/tf`: reliable, volatile, keep last 100.
    pub fn tf() -> Qos {
        Qos::reliable(100)
    }

    /// `/tf_static`: reliable, transient local, keep last 1.
    pub fn tf_static() -> Qos {
        Qos {
            reliable: true,
            transient_local: true,
            depth: 1,
        }
    }

    /// `/clock`: best effort, volatile, keep last 1.
    pub fn clock() -> Qos {
        Qos::sensor_data(1)
    }

    /// As a ros2-client profile.
    pub fn profile(self) -> QosProfile {
        let p = QosProfile::publisher_default()
            .durability(if self.transient_local {
                Durability::TransientLocal
            } else {
                Durability::Volatile
            })
            .history(History::KeepLast { depth: self.depth });
        if self.reliable {
            p.reliability(Reliability::Reliable {
                when_full: WhenFull::DEFAULT,
            })
        } else {
            p.reliability(Reliability::BestEffort)
        }
    }

    /// As RustDDS policies.
    pub fn policies(self) -> QosPolicies {
        QosPolicies::from(&self.profile())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rustdds::policy;

    #[test]
    fn profiles_map_to_the_dds_policies_ros2_uses() {
        let s = Qos::sensor_data(5).policies();
        assert_eq!(s.reliability(), Some(policy::Reliability::BestEffort));
        assert_eq!(s.history(), Some(policy::History::KeepLast { depth: 5 }));
        assert_eq!(s.durability(), Some(policy::Durability::Volatile));
        let t = Qos::tf_static().policies();
        assert_eq!(t.durability(), Some(policy::Durability::TransientLocal));
        assert_eq!(t.history(), Some(policy::History::KeepLast { depth: 1 }));
        assert!(matches!(
            t.reliability(),
            Some(policy::Reliability::Reliable { .. })
        ));
        assert_eq!(
            Qos::tf().policies().history(),
            Some(policy::History::KeepLast { depth: 100 })
        );
        // a zero queue size (rl: "0 = unbounded" is not supported by keep-last) keeps one
        assert_eq!(Qos::sensor_data(0).depth, 1);
    }
}
