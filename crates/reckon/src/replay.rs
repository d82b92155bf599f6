//! The replay engine: one recording, read once in log-time order, driving any
//! [`Estimator`] — the loop under `fuse`, `study --recording` and the live node's playback.
//!
//! A replay reads the records the estimator, the GNSS feed and the caller want; the others are
//! passed over undecoded where the format allows, and the estimator's clock still moves
//! through their times ([`Estimator::advance`]). GNSS passes through the [`GnssFeed`]: outage
//! windows withhold it, and for rl filters navsat_transform turns fixes into odometry fed
//! back with the filter's output. A gap in the recording worth too many publish cycles is an
//! error naming the record ([`crate::limits::SpanGuard`]), and so is an estimate that is not
//! finite (naming the last record read and its time): no NaN reaches an output.

use crate::gnss_feed::GnssFeed;
use anyhow::bail;
use reckon_core::msg::Record;
use reckon_filter::{Estimate, Estimator};
use std::path::Path;

/// The recording a replay reads: its path, the topic renames, and where it is decoded.
pub struct ReplayInput<'a> {
    pub path: &'a Path,
    pub map: &'a reckon_io::TopicMap,
    pub mode: reckon_io::read_ahead::ReadMode,
}

/// What a replay read and published.
pub struct Replayed {
    pub estimates: u64,
    pub records: u64,
}

/// Replays `input` through `est` (GNSS passing through `feed`), handing every published
/// estimate to `sink` as it is made and every record read to `on_record`. `also_wanted`: a
/// topic the caller reads besides the estimator's (the truth).
pub fn replay(
    input: &ReplayInput<'_>,
    est: &mut dyn Estimator,
    feed: &mut GnssFeed,
    also_wanted: Option<&str>,
    mut sink: impl FnMut(&Estimate) -> anyhow::Result<()>,
    mut on_record: impl FnMut(&Record),
) -> anyhow::Result<Replayed> {
    let mut estimates = 0u64;
    let mut records = 0u64;
    let mut guard = est
        .publish_hz()
        .map(|hz| crate::limits::SpanGuard::new(input.path, hz));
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
                failed = Some(not_finite(input.path, name, &e, &last_read));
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
                Some(not_finite(input.path, name, &e, &last_read))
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

/// Whether the recording has `topic` (read from its index, not its messages).
pub fn recording_has_topic(input: &Path, topic: &str) -> anyhow::Result<bool> {
    Ok(reckon_io::open_recording(input)?.has_topic(topic))
}

/// Streams the records of `input` (topics renamed by its map) whose delivered topic `wanted`
/// accepts, in log-time order, as `f(log_time, Some(record))`; the others are not decoded
/// where the format allows it, and `f(t, None)` gets the log times a replay's clock must pass
/// through for them (the first and the last of each run between two delivered records,
/// before the next record). Returns how many messages were passed over. The recording is
/// decoded where `input.mode` says ([`reckon_io::read_ahead`]).
pub fn for_each_wanted_record(
    input: &ReplayInput<'_>,
    wanted: impl Fn(&str) -> bool + Send + Sync + 'static,
    f: &mut impl FnMut(i64, Option<&Record>) -> anyhow::Result<()>,
) -> anyhow::Result<u64> {
    let recording = reckon_io::open_recording(input.path)?
        .with_topic_map(input.map.clone())
        .with_wanted(wanted);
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

/// Warns on stderr about each configured topic the recording lacks; an error when it has
/// none of them (`topics`: the configured input topics, after `--remap`).
pub fn check_topics(
    input: &Path,
    map: &reckon_io::TopicMap,
    topics: &[String],
) -> anyhow::Result<()> {
    let recording = reckon_io::open_recording(input)?;
    let delivered: std::collections::BTreeSet<String> = recording
        .topics()
        .iter()
        .filter(|t| map.keeps(&t.topic))
        .map(|t| map.name(&t.topic).to_string())
        .collect();
    if delivered.is_empty() {
        return Ok(()); // the container lists no topics up front (an MCAP without summary)
    }
    let has = |t: &str| delivered.contains(t);
    let missing: Vec<&String> = topics.iter().filter(|t| !has(t.as_str())).collect();
    if !topics.is_empty() && missing.len() == topics.len() {
        bail!(
            "{}: none of the configured input topics is in the recording: {} (see `reckon info \
             {}` for its topics, or use --remap FROM:=TO)",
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
