//! The rl node as an [`Estimator`]: its own timer publishes (`frequency`), and its
//! `fuse --json` keys are the step counts, late measurements, repairs, resets and reverts.

use super::Node;
use crate::Estimate;
use crate::estimator::{Estimator, Publish, Subscription, TopicFilter};
use crate::node::InputCounts;
use reckon_core::msg::Record;
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;

impl Estimator for Node {
    fn name(&self) -> &'static str {
        self.name
    }

    fn wants(&self) -> TopicFilter {
        Box::new(self.topic_filter())
    }

    fn input_topics(&self) -> Vec<String> {
        let mut topics: Vec<String> = self
            .config
            .sensors
            .iter()
            .map(|s| s.topic.clone())
            .collect();
        topics.dedup();
        topics
    }

    fn subscriptions(&self) -> Vec<Subscription> {
        use crate::config::SensorKind;
        let mut subs: Vec<Subscription> = Vec::new();
        for s in &self.config.sensors {
            let ros2_type = match s.kind {
                SensorKind::Odom => "nav_msgs/msg/Odometry",
                SensorKind::Twist => "geometry_msgs/msg/TwistWithCovarianceStamped",
                SensorKind::Pose => "geometry_msgs/msg/PoseWithCovarianceStamped",
                SensorKind::Imu => "sensor_msgs/msg/Imu",
            };
            if !subs.iter().any(|x| x.topic == s.topic) {
                subs.push(Subscription {
                    topic: s.topic.clone(),
                    ros2_type,
                    queue: s.queue_size,
                });
            }
        }
        subs.push(Subscription {
            topic: super::SET_POSE_TOPIC.to_string(),
            ros2_type: "geometry_msgs/msg/PoseWithCovarianceStamped",
            queue: 1,
        });
        if self.config.use_control {
            subs.push(Subscription {
                topic: self.config.control_topic.clone(),
                ros2_type: if self.config.stamped_control {
                    "geometry_msgs/msg/TwistStamped"
                } else {
                    "geometry_msgs/msg/Twist"
                },
                queue: 1,
            });
        }
        subs
    }

    fn process(&mut self, rec: &Record, out: Publish<'_>) {
        self.process_with(rec, out);
    }

    fn advance(&mut self, now_ns: i64, out: Publish<'_>) {
        self.advance_with(now_ns, out);
    }

    fn finish(&mut self, out: Publish<'_>) {
        for e in Node::finish(self) {
            out(e);
        }
    }

    fn latest(&self) -> Option<Estimate> {
        Node::latest(self).cloned()
    }

    fn publish_hz(&self) -> Option<f64> {
        Some(self.config.frequency)
    }

    fn output_frames(&self) -> (String, String) {
        (
            self.config.world_frame.clone(),
            self.config.base_link_frame_output.clone(),
        )
    }

    fn inputs(&self) -> BTreeMap<String, InputCounts> {
        Node::inputs(self).clone()
    }

    fn warnings(&self) -> Vec<String> {
        Node::warnings(self).to_vec()
    }

    fn summary(&self) -> Map<String, Value> {
        let mut inputs = Map::new();
        for sensor in &self.config.sensors {
            let c = self.counts.get(&sensor.topic).cloned().unwrap_or_default();
            inputs.insert(sensor.topic.clone(), c.to_json());
        }
        let (predictions, corrections) = self.step_counts();
        let mut m = Map::new();
        m.insert("inputs".into(), Value::Object(inputs));
        m.insert("predictions".into(), json!(predictions));
        m.insert("corrections".into(), json!(corrections));
        m.insert("late_measurements".into(), json!(self.late_measurements()));
        m.insert("covariance_repairs".into(), json!(self.filter().repairs()));
        m.insert("warnings".into(), json!(self.warnings));
        if self.config.reset_on_time_jump {
            m.insert("resets".into(), json!(self.resets()));
        }
        if let Some(rules) = &self.config.preset_rules {
            let disabled: Vec<Value> = self
                .disabled()
                .iter()
                .map(|(f, why)| json!({"feature": f, "reason": why}))
                .collect();
            m.insert("disabled".into(), Value::Array(disabled));
            if let Some(((start, end, n), b)) = self.rest_bias() {
                m.insert(
                    "rest".into(),
                    json!({
                        "start_s": start,
                        "end_s": end,
                        "samples": n,
                        "turn_taken_back_rad": self.rest_turn_undone(),
                    }),
                );
                m.insert("gyro_bias".into(), json!([b.x, b.y, b.z]));
            }
            let gated: Vec<&crate::SensorConfig> = self
                .config
                .sensors
                .iter()
                .filter(|s| s.pose_rejection_threshold < f64::MAX)
                .collect();
            if !gated.is_empty() {
                let rejected: u64 = gated
                    .iter()
                    .map(|s| self.counts.get(&s.topic).map_or(0, |c| c.rejected))
                    .sum();
                m.insert(
                    "gnss_gate".into(),
                    json!({
                        "chi2": gated[0].pose_rejection_threshold.powi(2),
                        "rejected": rejected,
                        "reacquired": self.reacquired(),
                        "reacquire_after": rules.reacquire_after,
                    }),
                );
            }
        }
        if self.config.smooth_lagged_data {
            // how often a lagged measurement sent the filter back to a saved state
            m.insert("reverts".into(), json!(self.reverts()));
        }
        m
    }

    fn report(&self) -> Vec<String> {
        let mut lines: Vec<String> = self.counts.iter().map(|(t, c)| c.report_line(t)).collect();
        if self.config.preset_rules.is_some() {
            if let Some(((start, end, n), b)) = self.rest_bias() {
                lines.push(format!(
                    "  rest: {:.1} s at the start ({n} gyro samples): bias [{:.3e}, {:.3e}, {:.3e}] rad/s removed",
                    end - start,
                    b.x,
                    b.y,
                    b.z
                ));
            }
            for (feature, why) in self.disabled() {
                lines.push(format!("  off: {feature}: {why}"));
            }
        }
        lines
    }
}
