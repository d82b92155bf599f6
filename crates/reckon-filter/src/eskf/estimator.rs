//! The ESKF node as an [`Estimator`]: it estimates after each input, and publishes each
//! estimate as it is made — or, live ([`Estimator::publish_on_timer`]), its latest estimate
//! once per period of a timer, skipping periods missed while idle and never the same estimate
//! twice.

use super::node::EskfNode;
use crate::Estimate;
use crate::config::FilterConfig;
use crate::eskf::WheelSource;
use crate::eskf::node::Published;
use crate::estimator::{
    Covariance, Estimator, Publish, PublishTimer, Status, Subscription, TopicFilter,
};
use crate::node::InputCounts;
use reckon_core::msg::Record;
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;

/// [`EskfNode`] behind the [`Estimator`] interface.
pub struct EskfEstimator {
    pub node: EskfNode,
    latest: Option<Estimate>,
    timer: Option<PublishTimer>,
}

impl EskfEstimator {
    pub fn new(node: EskfNode) -> Self {
        EskfEstimator {
            node,
            latest: None,
            timer: None,
        }
    }
}

impl Estimator for EskfEstimator {
    fn name(&self) -> &'static str {
        "eskf"
    }

    fn wants(&self) -> TopicFilter {
        Box::new(self.node.topic_filter())
    }

    fn input_topics(&self) -> Vec<String> {
        let cfg = self.node.config();
        let sensors = &cfg.sensors;
        let mut topics = Vec::new();
        match sensors.wheel {
            WheelSource::Odometry => topics.push(cfg.topics.wheel_odom.clone()),
            WheelSource::JointStates => topics.push(cfg.topics.joint_states.clone()),
            WheelSource::Off => {}
        }
        if sensors.gyro || sensors.accel || sensors.orientation {
            topics.push(cfg.topics.imu.clone());
        }
        if sensors.gnss {
            topics.push(cfg.topics.gnss.clone());
        }
        topics
    }

    fn subscriptions(&self) -> Vec<Subscription> {
        let cfg = self.node.config();
        let t = &cfg.topics;
        let sub = |topic: &str, ros2_type, queue| Subscription {
            topic: topic.to_string(),
            ros2_type,
            queue,
        };
        let mut subs = vec![sub(&t.imu, "sensor_msgs/msg/Imu", 100)];
        match cfg.sensors.wheel {
            WheelSource::Odometry => subs.push(sub(&t.wheel_odom, "nav_msgs/msg/Odometry", 50)),
            WheelSource::JointStates => {
                subs.push(sub(&t.joint_states, "sensor_msgs/msg/JointState", 50))
            }
            WheelSource::Off => {}
        }
        if cfg.sensors.gnss {
            subs.push(sub(&t.gnss, "nav_msgs/msg/Odometry", 10));
        }
        subs
    }

    fn status(&self) -> Option<Status> {
        let s = self.node.summary();
        let mut values = Vec::new();
        for (group, v) in [
            ("calibration", serde_json::to_value(s.calibration).ok()?),
            (
                "calibration_sigma",
                serde_json::to_value(s.calibration_sigma).ok()?,
            ),
            ("slip", serde_json::to_value(&s.slip).ok()?),
        ] {
            if let Value::Object(m) = v {
                for (k, x) in m {
                    values.push((format!("{group}.{k}"), x.to_string()));
                }
            }
        }
        let slip = self.node.slip_flagged();
        Some(Status {
            name: "eskf",
            warn: slip,
            message: if slip { "wheel slip" } else { "no slip" }.to_string(),
            values,
        })
    }

    fn process(&mut self, rec: &Record, out: Publish<'_>) {
        if let Some(e) = self.node.process(rec) {
            let e = e.to_rl_estimate();
            if self.timer.is_none() {
                out(e.clone());
            }
            self.latest = Some(e);
        }
    }

    fn advance(&mut self, now_ns: i64, out: Publish<'_>) {
        if let Some(e) = self
            .timer
            .as_mut()
            .and_then(|t| t.tick(now_ns, self.latest.as_ref()))
        {
            out(e);
        }
    }

    fn finish(&mut self, _out: Publish<'_>) {}

    fn latest(&self) -> Option<Estimate> {
        self.latest.clone()
    }

    fn publish_hz(&self) -> Option<f64> {
        None
    }

    fn output_frames(&self) -> (String, String) {
        let rl = FilterConfig::default();
        (rl.world_frame, rl.base_link_frame_output)
    }

    fn inputs(&self) -> BTreeMap<String, InputCounts> {
        self.node
            .summary()
            .inputs
            .into_iter()
            .map(|(t, c)| {
                let counts = InputCounts {
                    used: c.used,
                    rejected: c.rejected,
                    skipped: c.skipped,
                    skip_reasons: BTreeMap::new(),
                };
                (t, counts)
            })
            .collect()
    }

    fn warnings(&self) -> Vec<String> {
        Vec::new()
    }

    fn summary(&self) -> Map<String, Value> {
        let s = self.node.summary();
        let mut m = Map::new();
        m.insert("inputs".into(), json!(s.inputs));
        m.insert("calibration".into(), json!(s.calibration));
        m.insert("calibration_sigma".into(), json!(s.calibration_sigma));
        m.insert("slip".into(), json!(s.slip));
        m.insert("nis".into(), json!(s.nis));
        m.insert("disabled".into(), json!(s.disabled));
        m.insert("rest".into(), json!(s.rest));
        m.insert("gnss".into(), json!(s.gnss));
        m
    }

    fn report(&self) -> Vec<String> {
        let s = self.node.summary();
        let mut lines = vec![
            format!(
                "  calibration: {}",
                serde_json::to_string(&s.calibration).unwrap_or_default()
            ),
            format!("  slip: {} events", s.slip.events),
        ];
        for d in &s.disabled {
            lines.push(format!("  off: {}: {}", d.feature, d.reason));
        }
        lines
    }

    fn publish_covariance(&mut self, needed: Covariance) {
        self.node.set_published(match needed {
            Covariance::Full => Published::Full,
            Covariance::Pose => Published::Pose,
            Covariance::None => Published::None,
        });
    }

    fn reads_in_stamp_order(&self) -> bool {
        true
    }

    fn publish_on_timer(&mut self, frequency_hz: f64) {
        self.timer = Some(PublishTimer::new(frequency_hz));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eskf::EskfConfig;

    #[test]
    fn on_a_timer_each_new_estimate_is_published_once_per_period() {
        let mut est = EskfEstimator::new(EskfNode::new(EskfConfig::default()));
        est.publish_on_timer(10.0);
        let mut got = Vec::new();
        est.advance(0, &mut |e| got.push(e));
        assert!(got.is_empty(), "the first call starts the timer");
        let mut e = Estimate {
            stamp_ns: 50_000_000,
            state: crate::StateVector::zeros(),
            covariance: crate::StateCovariance::identity(),
        };
        est.latest = Some(e.clone());
        est.advance(99_000_000, &mut |e| got.push(e));
        assert!(got.is_empty(), "the tick at 100 ms is not yet due");
        est.advance(100_000_000, &mut |e| got.push(e));
        assert_eq!(got.len(), 1);
        est.advance(250_000_000, &mut |e| got.push(e));
        assert_eq!(got.len(), 1, "the same estimate again: nothing");
        e.stamp_ns = 260_000_000;
        est.latest = Some(e);
        // ticks at 200 ms (passed at 250) and 300 ms
        est.advance(299_000_000, &mut |e| got.push(e));
        assert_eq!(got.len(), 1);
        est.advance(300_000_000, &mut |e| got.push(e));
        assert_eq!(got.len(), 2);
    }
}
