//! What is in a recording: topics, types, counts, rates and time span (like `ros2 bag info`),
//! computed by reading every message once (streaming).
//!
//! Rate of a topic = (count − 1) / (last − first log time), the mean rate over its own span.
//! `stamp_backwards` counts messages whose header stamp is earlier than the previous message's
//! on the same topic (consumers skip those); `non_finite` counts messages holding NaN or ±inf in
//! a numeric field.

use crate::IoError;
use crate::recording::{Format, Recording, SkipCounts};
use reckon_core::msg::Message;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Per-topic statistics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopicStats {
    #[serde(rename = "type")]
    pub type_name: String,
    pub count: u64,
    pub first_ns: i64,
    pub last_ns: i64,
    /// Mean rate in Hz (`None` for fewer than 2 messages or a zero span).
    pub rate_hz: Option<f64>,
    pub stamp_backwards: u64,
    pub non_finite: u64,
}

/// Summary of a whole recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordingInfo {
    pub path: String,
    pub format: Format,
    pub size_bytes: u64,
    pub messages: u64,
    pub start_ns: Option<i64>,
    pub end_ns: Option<i64>,
    pub duration_s: f64,
    pub topics: BTreeMap<String, TopicStats>,
    pub skipped: BTreeMap<String, crate::recording::Skipped>,
}

fn any_non_finite(m: &Message) -> bool {
    let bad = |x: f64| !x.is_finite();
    let v3 = |v: &nalgebra::Vector3<f64>| v.iter().any(|x| bad(*x));
    let q = |q: &nalgebra::Quaternion<f64>| q.coords.iter().any(|x| bad(*x));
    match m {
        Message::Imu(x) => {
            q(&x.orientation)
                || v3(&x.angular_velocity)
                || v3(&x.linear_acceleration)
                || x.orientation_covariance.iter().any(|v| bad(*v))
                || x.angular_velocity_covariance.iter().any(|v| bad(*v))
                || x.linear_acceleration_covariance.iter().any(|v| bad(*v))
        }
        Message::Odometry(x) => {
            v3(&x.pose.pose.position)
                || q(&x.pose.pose.orientation)
                || v3(&x.twist.twist.linear)
                || v3(&x.twist.twist.angular)
                || x.pose.covariance.iter().any(|v| bad(*v))
                || x.twist.covariance.iter().any(|v| bad(*v))
        }
        Message::JointState(x) => x
            .position
            .iter()
            .chain(&x.velocity)
            .chain(&x.effort)
            .any(|v| bad(*v)),
        Message::Twist(t) => v3(&t.linear) || v3(&t.angular),
        Message::TwistStamped(x) => v3(&x.twist.linear) || v3(&x.twist.angular),
        Message::TwistWithCovarianceStamped(x) => {
            v3(&x.twist.twist.linear)
                || v3(&x.twist.twist.angular)
                || x.twist.covariance.iter().any(|v| bad(*v))
        }
        Message::PoseWithCovarianceStamped(x) => {
            v3(&x.pose.pose.position)
                || q(&x.pose.pose.orientation)
                || x.pose.covariance.iter().any(|v| bad(*v))
        }
        Message::PoseStamped(x) => v3(&x.pose.position) || q(&x.pose.orientation),
        Message::NavSatFix(x) => {
            bad(x.latitude)
                || bad(x.longitude)
                || bad(x.altitude)
                || x.position_covariance.iter().any(|v| bad(*v))
        }
        Message::Tf(v) => v.iter().any(|t| v3(&t.translation) || q(&t.rotation)),
    }
}

/// Reads `path` once and summarises it.
pub fn summarize(path: &Path) -> Result<RecordingInfo, IoError> {
    let rec = Recording::open(path)?;
    summarize_recording(rec)
}

/// Summarises an opened recording (consumes it).
pub fn summarize_recording(mut rec: Recording) -> Result<RecordingInfo, IoError> {
    let path = rec.path().to_path_buf();
    let format = rec.format();
    let size_bytes = dir_or_file_size(&path);
    let mut topics: BTreeMap<String, TopicStats> = BTreeMap::new();
    let mut last_stamp: BTreeMap<String, i64> = BTreeMap::new();
    for t in rec.topics() {
        topics.insert(
            t.topic.clone(),
            TopicStats {
                type_name: t.type_name.clone(),
                count: 0,
                first_ns: 0,
                last_ns: 0,
                rate_hz: None,
                stamp_backwards: 0,
                non_finite: 0,
            },
        );
    }
    let (mut start, mut end): (Option<i64>, Option<i64>) = (None, None);
    let mut messages = 0u64;
    for r in rec.by_ref() {
        let r = r?;
        messages += 1;
        start = Some(start.map_or(r.log_time_ns, |s| s.min(r.log_time_ns)));
        end = Some(end.map_or(r.log_time_ns, |e| e.max(r.log_time_ns)));
        let s = topics.entry(r.topic.clone()).or_insert_with(|| TopicStats {
            type_name: r.msg.ros2_type().to_string(),
            count: 0,
            first_ns: r.log_time_ns,
            last_ns: r.log_time_ns,
            rate_hz: None,
            stamp_backwards: 0,
            non_finite: 0,
        });
        if s.count == 0 {
            s.first_ns = r.log_time_ns;
        }
        s.count += 1;
        s.first_ns = s.first_ns.min(r.log_time_ns);
        s.last_ns = s.last_ns.max(r.log_time_ns);
        if any_non_finite(&r.msg) {
            s.non_finite += 1;
        }
        if let Some(st) = r.msg.stamp_ns() {
            if let Some(prev) = last_stamp.get(&r.topic)
                && st < *prev
            {
                s.stamp_backwards += 1;
            }
            last_stamp.insert(r.topic.clone(), st);
        }
    }
    let skipped: SkipCounts = rec.skipped();
    for (t, sk) in &skipped.by_topic {
        if let Some(s) = topics.get_mut(t) {
            s.count = s.count.max(sk.count);
        }
    }
    for s in topics.values_mut() {
        let span = reckon_core::time::ns_to_s(s.last_ns - s.first_ns);
        if s.count >= 2 && span > 0.0 {
            s.rate_hz = Some((s.count - 1) as f64 / span);
        }
    }
    Ok(RecordingInfo {
        path: path.display().to_string(),
        format,
        size_bytes,
        messages,
        start_ns: start,
        end_ns: end,
        duration_s: match (start, end) {
            (Some(a), Some(b)) => reckon_core::time::ns_to_s(b - a),
            _ => 0.0,
        },
        topics,
        skipped: skipped.by_topic,
    })
}

fn dir_or_file_size(p: &Path) -> u64 {
    match std::fs::metadata(p) {
        Ok(m) if m.is_dir() => std::fs::read_dir(p)
            .map(|rd| {
                rd.filter_map(|e| e.ok())
                    .filter_map(|e| e.metadata().ok())
                    .filter(|m| m.is_file())
                    .map(|m| m.len())
                    .sum()
            })
            .unwrap_or(0),
        Ok(m) => m.len(),
        Err(_) => 0,
    }
}

impl RecordingInfo {
    /// Human-readable listing, in the spirit of `ros2 bag info`.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let secs = |ns: Option<i64>| {
            ns.map(crate::csv_io::format_seconds)
                .unwrap_or_else(|| "-".into())
        };
        s.push_str(&format!("Path:        {}\n", self.path));
        s.push_str(&format!("Format:      {}\n", self.format.name()));
        s.push_str(&format!(
            "Size:        {:.1} MiB\n",
            self.size_bytes as f64 / (1024.0 * 1024.0)
        ));
        s.push_str(&format!("Duration:    {:.3} s\n", self.duration_s));
        s.push_str(&format!("Start:       {} s\n", secs(self.start_ns)));
        s.push_str(&format!("End:         {} s\n", secs(self.end_ns)));
        s.push_str(&format!("Messages:    {}\n", self.messages));
        s.push_str("Topics:\n");
        let w = self.topics.keys().map(|k| k.len()).max().unwrap_or(5);
        let tw = self
            .topics
            .values()
            .map(|t| t.type_name.len())
            .max()
            .unwrap_or(4);
        for (name, t) in &self.topics {
            let rate = t
                .rate_hz
                .map(|r| format!("{r:.2} Hz"))
                .unwrap_or_else(|| "-".into());
            let mut extra = String::new();
            if let Some(sk) = self.skipped.get(name) {
                extra.push_str(&format!("  (skipped: {})", sk.reason));
            }
            if t.stamp_backwards > 0 {
                extra.push_str(&format!("  ({} stamps go backwards)", t.stamp_backwards));
            }
            if t.non_finite > 0 {
                extra.push_str(&format!("  ({} with NaN/inf)", t.non_finite));
            }
            s.push_str(&format!(
                "  {name:<w$}  {:<tw$}  {:>9}  {rate:>12}{extra}\n",
                t.type_name, t.count
            ));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::synthetic_drive;
    use crate::mcap_io::McapWriter;

    #[test]
    fn counts_rates_span() {
        let d = std::env::temp_dir().join(format!("reckon-io-info-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("drive.mcap");
        let mut w = McapWriter::create(&p).unwrap();
        for r in synthetic_drive(10.0, 100.0, 50.0) {
            w.write(&r).unwrap();
        }
        w.finish().unwrap();
        let info = summarize(&p).unwrap();
        assert_eq!(info.messages, 1500);
        let imu = &info.topics["/imu"];
        assert_eq!(imu.count, 1000);
        // 1000 messages 10 ms apart: span 9.99 s, rate 999 / 9.99 = 100 Hz
        assert!((imu.rate_hz.unwrap() - 100.0).abs() < 1e-9);
        assert_eq!(info.topics["/odometry/wheel"].count, 500);
        assert!((info.duration_s - 9.99).abs() < 1e-9);
        assert_eq!(imu.stamp_backwards, 0);
        let text = info.to_text();
        assert!(
            text.contains("/imu") && text.contains("100.00 Hz"),
            "{text}"
        );
    }
}
