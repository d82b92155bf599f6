//! GNSS fixes at the command-line edge: `--datum` parsing, NavSatFix topics read as a local-ENU
//! trajectory (for `eval --truth-topic /fix` and recording studies), and the skip report every
//! command prints when it drops more than 1 % of a topic's messages.
//!
//! The conversion itself (WGS-84 → local ENU about the first good fix or a datum, covariance by
//! type, typed rejections) is `reckon_core::geodesy`.

use anyhow::{Context, bail};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use reckon_core::geodesy::{Datum, FixOptions, FixStream, Geodetic};
use reckon_core::msg::Message;
use reckon_eval::Trajectory;
use std::collections::BTreeMap;
use std::path::Path;

/// Parses `--datum LAT,LON[,ALT]` (degrees, degrees, metres).
pub fn parse_datum(s: Option<&str>) -> anyhow::Result<Datum> {
    let Some(s) = s else {
        return Ok(Datum::FirstGoodFix);
    };
    let v: Vec<f64> = s
        .split(',')
        .map(|p| {
            p.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .with_context(|| format!("--datum {s}: '{p}' is not a finite number"))
        })
        .collect::<anyhow::Result<_>>()?;
    if !(2..=3).contains(&v.len()) {
        bail!("--datum {s}: expected LAT,LON or LAT,LON,ALT (degrees, degrees, metres)");
    }
    if v[0].abs() > 90.0 || v[1].abs() > 180.0 {
        bail!("--datum {s}: latitude must lie in [-90, 90] and longitude in [-180, 180]");
    }
    Ok(Datum::Fixed(Geodetic {
        lat_deg: v[0],
        lon_deg: v[1],
        alt_m: v.get(2).copied().unwrap_or(0.0),
    }))
}

/// Fixes of one topic as a horizontal trajectory in local ENU (antenna east/north, z = 0:
/// GNSS altitude is several times noisier than the horizontal fix and would dominate a 3-D
/// error; identity orientation), sorted by header stamp, and the stream that converted them
/// (datum, skip counts).
pub struct FixTrack {
    pub trajectory: Trajectory,
    pub stream: FixStream,
}

impl FixTrack {
    /// A one-line description of the frame, for messages.
    pub fn frame_name(&self) -> String {
        match self.stream.frame() {
            Some(f) => {
                let d = f.datum();
                format!(
                    "local ENU about ({:.7}°, {:.7}°, {:.2} m)",
                    d.lat_deg, d.lon_deg, d.alt_m
                )
            }
            None => "local ENU".into(),
        }
    }
}

/// Reads the NavSatFix messages of `topic`; `Ok(None)` when the topic carries another type.
pub fn read_fix_track(path: &Path, topic: &str, datum: Datum) -> anyhow::Result<Option<FixTrack>> {
    let recording = reckon_io::open_recording(path)?;
    recording.require_topics(&[topic])?;
    let mut stream = FixStream::new(datum, FixOptions::default())
        .map_err(|e| anyhow::anyhow!("--datum: {e}"))?;
    let mut rows = Vec::new();
    for rec in recording.with_topic_map(reckon_io::TopicMap::only([topic])) {
        let rec = rec?;
        if rec.topic != topic {
            continue;
        }
        let Message::NavSatFix(f) = &rec.msg else {
            return Ok(None);
        };
        if let Some(e) = stream.push(f) {
            rows.push((e.stamp_ns, e.position));
        }
    }
    let report = SkipReport::from_stream(&stream);
    report.warn("reckon", topic, "check the receiver's status and the datum");
    if rows.is_empty() {
        bail!(
            "{}: topic {topic} has {} NavSatFix messages but none is a usable fix{}",
            path.display(),
            stream.seen,
            report.reasons_suffix()
        );
    }
    rows.sort_by_key(|r| r.0);
    // receivers repeat a stamp now and then: keep the first fix of each
    rows.dedup_by_key(|r| r.0);
    let trajectory = Trajectory::new(
        rows.iter()
            .map(|r| reckon_core::time::ns_to_s(r.0))
            .collect(),
        rows.iter()
            .map(|r| {
                Isometry3::from_parts(
                    Translation3::new(r.1.x, r.1.y, 0.0),
                    UnitQuaternion::identity(),
                )
            })
            .collect(),
    )?;
    Ok(Some(FixTrack { trajectory, stream }))
}

/// Skipped messages of one topic, by reason.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SkipReport {
    pub total: u64,
    pub skipped: u64,
    pub reasons: BTreeMap<String, u64>,
}

impl SkipReport {
    pub fn from_stream(s: &FixStream) -> Self {
        SkipReport {
            total: s.seen,
            skipped: s.skipped_total(),
            reasons: s.skipped.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
        }
    }

    /// More than 1 % of the topic's messages were skipped.
    pub fn is_significant(&self) -> bool {
        self.total > 0 && self.skipped * 100 > self.total
    }

    fn reasons_suffix(&self) -> String {
        if self.reasons.is_empty() {
            return String::new();
        }
        let r: Vec<String> = self
            .reasons
            .iter()
            .map(|(k, v)| format!("{v} × {k}"))
            .collect();
        format!(" ({})", r.join(", "))
    }

    /// The stderr line (without the program prefix), or `None` at or below 1 %.
    pub fn message(&self, topic: &str, what_to_do: &str) -> Option<String> {
        self.is_significant().then(|| {
            format!(
                "{topic}: skipped {} of {} messages ({:.1} %){}: {what_to_do}",
                self.skipped,
                self.total,
                100.0 * self.skipped as f64 / self.total as f64,
                self.reasons_suffix()
            )
        })
    }

    /// Prints [`SkipReport::message`] as a warning when it applies.
    pub fn warn(&self, prog: &str, topic: &str, what_to_do: &str) {
        if let Some(m) = self.message(topic, what_to_do) {
            eprintln!("{prog}: warning: {m}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn datum_parsing() {
        assert_eq!(parse_datum(None).unwrap(), Datum::FirstGoodFix);
        assert_eq!(
            parse_datum(Some("51.5, -0.1")).unwrap(),
            Datum::Fixed(Geodetic {
                lat_deg: 51.5,
                lon_deg: -0.1,
                alt_m: 0.0
            })
        );
        assert!(parse_datum(Some("91,0")).is_err());
        assert!(parse_datum(Some("1,2,3,4")).is_err());
        assert!(parse_datum(Some("1,nan")).is_err());
    }

    #[test]
    fn skip_report_threshold_is_one_percent() {
        let mut r = SkipReport {
            total: 1000,
            skipped: 10,
            reasons: BTreeMap::from([("zero variance".to_string(), 10)]),
        };
        assert!(r.message("/odom", "fix it").is_none()); // exactly 1 %
        r.skipped = 11;
        let m = r.message("/odom", "fix it").unwrap();
        assert_eq!(
            m,
            "/odom: skipped 11 of 1000 messages (1.1 %) (10 × zero variance): fix it"
        );
    }
}
