//! The replay engine: one recording, read once in log-time order, driving any
//! [`Estimator`] — the loop under `fuse`, `study --recording` and the live node's playback.
//!
//! A replay reads the records the estimator, the GNSS feed and the caller want; the others are
//! passed over undecoded where the format allows, and the estimator's clock still moves
//! through their times ([`Estimator::advance`]). GNSS passes through the [`GnssFeed`]: outage
//! windows withhold it, and for rl filters navsat_transform turns fixes into odometry fed
//! back with the filter's output. A gap in the recording worth too many publish cycles is an
//! error naming the record, and so is an estimate that is not
//! finite (naming the last record read and its time): no NaN reaches an output.

use crate::gnss_feed::GnssFeed;
use anyhow::bail;
use reckon_core::msg::Record;
use reckon_filter::{Estimate, Estimator};
use std::path::Path;

/// A replay's recording, opened once: the reader (topics renamed by the map), the topics its
/// container lists under their delivered names, and where it is decoded. Every check a command
/// makes before the replay (configured topics, the truth topic, the GNSS topic's type) reads
/// the listing, so the file is opened a second time only to find the type of a topic a
/// container does not list up front (an MCAP without summary).
pub struct Source {
    recording: reckon_io::Recording,
    listed: Vec<reckon_io::TopicInfo>,
    map: reckon_io::TopicMap,
    mode: reckon_io::read_ahead::ReadMode,
}

impl Source {
    /// Opens `path` with the topic renames `map`, to be decoded as `mode` says.
    pub fn open(
        path: &Path,
        map: &reckon_io::TopicMap,
        mode: reckon_io::read_ahead::ReadMode,
    ) -> anyhow::Result<Source> {
        let recording = reckon_io::open_recording(path)?.with_topic_map(map.clone());
        let listed = recording.topics();
        Ok(Source {
            recording,
            listed,
            map: map.clone(),
            mode,
        })
    }

    /// The recording's path.
    pub fn path(&self) -> &Path {
        self.recording.path()
    }

    /// The topics the container lists (delivered names); empty when it lists none up front.
    pub fn listed(&self) -> &[reckon_io::TopicInfo] {
        &self.listed
    }

    /// Whether the container lists `topic` (its delivered name).
    pub fn has_topic(&self, topic: &str) -> bool {
        self.listed.iter().any(|t| t.topic == topic)
    }

    /// The message type `topic` carries: from the listing, else from its first message (which
    /// reads the recording once more, from the start).
    pub fn topic_type(&self, topic: &str) -> anyhow::Result<Option<String>> {
        if let Some(t) = self.listed.iter().find(|t| t.topic == topic) {
            return Ok(Some(t.type_name.clone()));
        }
        if !self.listed.is_empty() {
            return Ok(None);
        }
        let rec = reckon_io::open_recording(self.path())?.with_topic_map(self.map.clone());
        for r in rec {
            let r = r?;
            if r.topic == topic {
                return Ok(Some(r.msg.ros2_type().to_string()));
            }
        }
        Ok(None)
    }

    /// Warns on stderr about each configured topic the recording lacks; an error when it has
    /// none of them (`topics`: the configured input topics, after `--remap`).
    pub fn check_topics(&self, topics: &[String]) -> anyhow::Result<()> {
        let input = self.path();
        if self.listed.is_empty() {
            return Ok(()); // the container lists no topics up front (an MCAP without summary)
        }
        let missing: Vec<&String> = topics.iter().filter(|t| !self.has_topic(t)).collect();
        if !topics.is_empty() && missing.len() == topics.len() {
            bail!(
                "{}: none of the configured input topics is in the recording: {} (see `reckon \
                 info {}` for its topics, or use --remap FROM:=TO)",
                input.display(),
                topics.join(", "),
                input.display()
            );
        }
        for t in missing {
            eprintln!(
                "reckon fuse: warning: {}: configured topic {t} is not in the recording",
                input.display()
            );
        }
        Ok(())
    }
}

/// What a replay read and published.
pub struct Replayed {
    /// Estimates the estimator published.
    pub estimates: u64,
    /// Records of the recording, read or passed over unread.
    pub records: u64,
}

/// Replays `input` through `est` (GNSS passing through `feed`), handing every published
/// estimate to `sink` as it is made and every record read to `on_record`. `also_wanted`: a
/// topic the caller reads besides the estimator's (the truth). `tf`: the `--tf` transforms,
/// which replace the recording's `/tf_static` ones of the same edges.
pub fn replay(
    input: Source,
    est: &mut dyn Estimator,
    feed: &mut GnssFeed,
    tf: &mut crate::setup::TfPrecedence,
    also_wanted: Option<&str>,
    mut sink: impl FnMut(&Estimate) -> anyhow::Result<()>,
    mut on_record: impl FnMut(&Record),
) -> anyhow::Result<Replayed> {
    let mut estimates = 0u64;
    let mut records = 0u64;
    let path = input.path().to_path_buf();
    let mut guard = est
        .publish_hz()
        .map(|hz| crate::limits::SpanGuard::new(&path, hz));
    let mut fed = Vec::new();
    let frames = est.output_frames();
    let (by_est, by_feed) = (est.wants(), feed.wants());
    let also = also_wanted.map(str::to_string);
    // navsat publishes on the record clock, stamped with the record that moved it: it must
    // see every record's time, so with navsat nothing is passed over
    let every = feed.navsat.is_some();
    let wanted = move |t: &str| every || by_est(t) || by_feed(t) || also.as_deref() == Some(t);
    let name = est.name();
    let mut last_read: (i64, String) = (0, String::new());
    // one step of the replay: the estimator reads `rec`, or (None) only moves its clock to `t`
    let mut step = |t: i64, rec: Option<&Record>| -> anyhow::Result<()> {
        let screened = rec.and_then(|r| tf.screen(r));
        let rec = screened.as_ref().or(rec);
        let pass = match rec {
            Some(r) => {
                if let Some(g) = guard.as_mut() {
                    g.check(r)?;
                }
                records += 1;
                on_record(r);
                last_read.0 = r.log_time_ns;
                if last_read.1 != r.topic {
                    last_read.1.clear();
                    last_read.1.push_str(&r.topic);
                }
                feed.route(r, &mut fed)
            }
            None => {
                if let Some(g) = guard.as_mut() {
                    g.check_at(t, "(a topic not read)")?;
                }
                feed.tick(t, &mut fed);
                false
            }
        };
        let mut failed = None;
        let mut publish = |e: Estimate, feed: &mut GnssFeed| {
            estimates += 1;
            if failed.is_some() {
                return;
            }
            if !e.is_finite() {
                failed = Some(not_finite(&path, name, &e, &last_read));
                return;
            }
            feed.estimate(&e, &frames);
            if let Err(err) = sink(&e) {
                failed = Some(err);
            }
        };
        for r in fed.iter().chain(rec.filter(|_| pass)) {
            est.process(r, &mut |e| publish(e, feed));
        }
        if rec.is_none() {
            est.advance(t, &mut |e| publish(e, feed));
        }
        failed.map_or(Ok(()), Err)
    };
    let passed = for_each_wanted_record(input, wanted, &mut step)?;
    records += passed;
    let mut failed = None;
    est.finish(&mut |e| {
        estimates += 1;
        if failed.is_none() {
            failed = if e.is_finite() {
                sink(&e).err()
            } else {
                Some(not_finite(&path, name, &e, &last_read))
            };
        }
    });
    if let Some(e) = failed {
        return Err(e);
    }
    Ok(Replayed { estimates, records })
}

/// The error for an estimate that is not finite.
fn not_finite(path: &Path, name: &str, e: &Estimate, last: &(i64, String)) -> anyhow::Error {
    anyhow::anyhow!(
        "{}: the {name} estimate at t = {} s is not finite (state {:?}), after the record on \
         {} logged at {} s: a configuration value or an input sample is out of range; nothing \
         was written",
        path.display(),
        reckon_core::time::Seconds(e.stamp_ns),
        e.state.as_slice(),
        if last.1.is_empty() { "(none)" } else { &last.1 },
        reckon_core::time::Seconds(last.0),
    )
}

/// Streams every record of `input` (any format), topics renamed by `map`, in log-time order.
pub fn for_each_record(
    input: &Path,
    map: &reckon_io::TopicMap,
    mut f: impl FnMut(&Record) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    for rec in reckon_io::open_recording(input)?.with_topic_map(map.clone()) {
        f(&rec?)?;
    }
    Ok(())
}

/// Streams the records of `input` (topics renamed by its map) whose delivered topic `wanted`
/// accepts, in log-time order, as `f(log_time, Some(record))`; the others are not decoded
/// where the format allows it, and `f(t, None)` gets the log times a replay's clock must pass
/// through for them (the first and the last of each run between two delivered records,
/// before the next record). Returns how many messages were passed over. The recording is
/// decoded where `input.mode` says ([`reckon_io::read_ahead`]).
pub fn for_each_wanted_record(
    input: Source,
    wanted: impl Fn(&str) -> bool + Send + Sync + 'static,
    f: &mut impl FnMut(i64, Option<&Record>) -> anyhow::Result<()>,
) -> anyhow::Result<u64> {
    let recording = input.recording.with_wanted(wanted);
    let mut passed = 0;
    reckon_io::read_ahead::for_each_event(recording, input.mode, &mut |e| match e {
        reckon_io::read_ahead::Event::Passed(u) => {
            passed += u.count;
            f(u.first_ns, None)?;
            if u.last_ns != u.first_ns {
                f(u.last_ns, None)?;
            }
            Ok(())
        }
        reckon_io::read_ahead::Event::Record(r) => f(r.log_time_ns, Some(r)),
    })?;
    Ok(passed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use reckon_filter::{FilterKind, Node};

    /// Issue 16: `replay` passes the topics its node cannot use over undecoded; what it
    /// publishes must be what the node publishes when it reads every record. The recording's
    /// first and last records are on a topic the filter does not read (truth, joint states),
    /// so the publish grid and the final cycle depend on those passed-over times.
    #[test]
    fn issue16_passing_over_unread_topics_changes_no_estimate() {
        let mut scenario = reckon_sim::Scenario::builtin("thesis-route").expect("built-in");
        scenario.duration_s = Some(20.0);
        let sim = reckon_sim::simulate(&scenario, 3);
        let first = sim.records.first().expect("records").log_time_ns;
        // the filter's inputs start 37 ms after the first (unread) truth and joint states …
        let read = |t: &str| {
            t == reckon_core::msg::topics::IMU || t == reckon_core::msg::topics::WHEEL_ODOM
        };
        let mut records: Vec<Record> = sim
            .records
            .iter()
            .filter(|r| !(read(&r.topic) && r.log_time_ns < first + 37_000_000))
            .cloned()
            .collect();
        assert!(!read(&records[0].topic));
        // … and an unread record comes 45 ms after the last
        let mut late = records[records.len() - 1].clone();
        late.topic = "/unread/late".into();
        late.log_time_ns += 45_000_000;
        records.push(late);
        let dir = std::env::temp_dir().join(format!("reckon-fuse-wanted-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("drive.mcap");
        let mut w = reckon_io::McapWriter::create(&path).unwrap();
        w.write_all(&records).unwrap();
        w.finish().unwrap();
        let config = reckon_filter::preset("wheel+imu").unwrap();
        let map = reckon_io::TopicMap::default();
        // every record read
        let mut node = Node::new(config.clone(), FilterKind::Ekf, &[]).unwrap();
        let mut all = Vec::new();
        for r in reckon_io::open_recording(&path).unwrap() {
            node.process_with(&r.unwrap(), &mut |e| all.push(e));
        }
        all.extend(node.finish());
        // the replay, which reads only /imu, /odometry/wheel and /tf_static
        let mut node = Node::new(config, FilterKind::Ekf, &[]).unwrap();
        let mut feed = crate::gnss_feed::GnssFeed {
            outages: crate::gnss_feed::Outages::parse(&[]).unwrap(),
            gnss_topic: None,
            navsat: None,
        };
        let mut got = Vec::new();
        let input = Source::open(&path, &map, reckon_io::read_ahead::ReadMode::Inline).unwrap();
        let res = replay(
            input,
            &mut node,
            &mut feed,
            &mut crate::setup::TfPrecedence::new("reckon fuse", &[]),
            None,
            |e| {
                got.push(e.clone());
                Ok(())
            },
            |_| {},
        )
        .unwrap();
        assert_eq!(res.records as usize, records.len());
        assert!(got.len() > 500, "{}", got.len());
        assert_eq!(got.len(), all.len());
        for (a, b) in got.iter().zip(&all) {
            assert_eq!(a.stamp_ns, b.stamp_ns);
            assert_eq!(a.state, b.state);
            assert_eq!(a.covariance, b.covariance);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
