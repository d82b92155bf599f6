//! `reckon study --recording`: the sensor-set × filter matrix on one real recording, with GNSS
//! withheld in outage windows (thesis table 4.1 on a real drive).
//!
//! Every (sensor set, filter) run replays the whole recording once with every outage window
//! applied (GNSS comes back between them). The reference is `--truth-topic` when given, else
//! the GNSS topic itself, all of it (the withheld fixes included): NavSatFix fixes in local ENU
//! about the first good fix, or the Odometry positions.
//!
//! **Drift** t seconds into an outage starting at s: the estimate is first aligned onto the
//! reference by the planar rigid least-squares fit (yaw and x/y translation) of the matched
//! pairs *outside* every outage window, where the filter fused GNSS, so a filter whose frame is
//! not the reference's (odom vs ENU) is compared fairly. The drift is then the horizontal
//! distance between the aligned estimate and the first reference sample at or after s + t
//! (within 0.5 s). A time beyond the outage's end (GNSS is back) or the recording's has no value.
//! Rows give the mean and the 95th percentile (numpy's linear rule) over the outages that have a
//! value; `seeds` in the shared study output counts those outages. An outage over which the
//! reference drove less than [`MIN_SCORED_DISTANCE_M`] (the vehicle stood still) is listed
//! with `scored: false` and has no drift and no coverage.

use crate::fusion::{self, FilterName};
use crate::gnss_feed::{GnssFeed, NavsatFeed, Outages, is_navsat_type, preset_navsat_config};
use crate::study::{Row, RunResult, Showcase, Spread, StudyResult, StudySpec};
use anyhow::{Context, Result, anyhow, bail};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use reckon_core::geodesy::{Datum, FixOptions, FixStream};
use reckon_core::msg::{Message, Record, TransformStamped};
use reckon_eval::{Alignment, AssociationOptions, Trajectory, associated};
use reckon_filter::eskf::EskfConfig;
use reckon_filter::estimator::ConfigFile;
use reckon_filter::{Estimate, FilterSpec};
use std::path::Path;

/// What a recording study runs.
pub struct RecordingSpec {
    /// The GNSS topic (NavSatFix or Odometry) withheld in the outages, and the reference
    /// when no truth topic is given.
    pub gnss_topic: String,
    /// The ground-truth topic the drift is measured against, instead of the GNSS topic.
    pub truth_topic: Option<String>,
    /// Outage windows, seconds from the first record.
    pub outages: Vec<(f64, f64)>,
    /// The filters run on every sensor set.
    pub filters: Vec<FilterName>,
    /// The sensor-set presets (`wheel`, `wheel+gyro+gnss`, …).
    pub sensors: Vec<String>,
    /// The drift times, s into each outage.
    pub drift_times_s: Vec<f64>,
    /// Static transforms the filters use (`--tf`).
    pub tfs: Vec<TransformStamped>,
    /// The IMU grade (`ideal`, `cheap`, `industrial`, `tactical`) whose noise the ESKF
    /// presets assume.
    pub imu_profile: String,
    /// The ESKF's configuration (`--config` TOML) instead of the preset of each sensor set:
    /// its sensors, topics, frames and noise; the GNSS topic is the study's.
    pub eskf: Option<EskfConfig>,
}

/// Most outage windows one study may hold (each is a sample of every filter's drift).
pub const MAX_OUTAGE_WINDOWS: usize = 10_000;

/// Parses `every=P,length=L` into windows [kP, kP + L) for k ≥ 1 that start before `duration_s`
/// (P and L times as `reckon_core::limits` bounds them; at most [`MAX_OUTAGE_WINDOWS`]).
pub fn periodic_outages(spec: &str, duration_s: f64) -> Result<Vec<(f64, f64)>> {
    let (mut every, mut length) = (None, None);
    for part in spec.split(',') {
        let (k, v) = part
            .split_once('=')
            .with_context(|| format!("--outages {spec}: expected every=P,length=L"))?;
        let key = k.trim();
        let v: f64 = v.trim().parse().map_err(|_| {
            anyhow!(
                "--outages {spec}: '{}' is not a number of seconds",
                v.trim()
            )
        })?;
        let v = reckon_core::limits::positive_span_s(&format!("--outages {key}"), v)?;
        match key {
            "every" => every = Some(v),
            "length" => length = Some(v),
            other => bail!("--outages {spec}: unknown key '{other}' (every, length)"),
        }
    }
    let (Some(p), Some(l)) = (every, length) else {
        bail!("--outages {spec}: give both every=P and length=L");
    };
    if l >= p {
        bail!("--outages {spec}: length must be shorter than the period (GNSS must come back)");
    }
    if p >= duration_s {
        bail!(
            "--outages {spec}: the first window would start at {p} s, after the recording's end \
             ({duration_s:.3} s): give a period shorter than the recording"
        );
    }
    let n = (duration_s / p).ceil();
    if n > MAX_OUTAGE_WINDOWS as f64 {
        bail!(
            "--outages {spec}: {n:.0} windows over the recording's {duration_s:.3} s; at most \
             {MAX_OUTAGE_WINDOWS} (give a longer period)"
        );
    }
    let mut out = Vec::new();
    let mut k = 1.0;
    while k * p < duration_s {
        out.push((k * p, k * p + l));
        k += 1.0;
    }
    Ok(out)
}

/// Checks `--outage` windows against the recording: each must start before its end, windows
/// must not repeat or overlap (each is one sample of the drift), and at most
/// [`MAX_OUTAGE_WINDOWS`].
pub fn check_outage_windows(windows: &[(f64, f64)], duration_s: f64) -> Result<()> {
    if windows.len() > MAX_OUTAGE_WINDOWS {
        bail!(
            "--outage: {} windows; at most {MAX_OUTAGE_WINDOWS}",
            windows.len()
        );
    }
    for &(s, e) in windows {
        if s >= duration_s {
            bail!(
                "--outage {s}:{e}: starts after the recording's end ({duration_s:.3} s from its \
                 first record)"
            );
        }
    }
    let mut sorted = windows.to_vec();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    for w in sorted.windows(2) {
        if w[1].0 < w[0].1 {
            bail!(
                "--outage {}:{} and {}:{} overlap (or repeat): each window is one sample of the \
                 drift; give disjoint windows",
                w[0].0,
                w[0].1,
                w[1].0,
                w[1].1
            );
        }
    }
    Ok(())
}

/// Seconds between a recording's first and last record (log time).
pub fn recording_duration_s(path: &Path) -> Result<f64> {
    let (mut first, mut last) = (None, None);
    for r in reckon_io::open_recording(path)? {
        let r = r?;
        first.get_or_insert(r.log_time_ns);
        last = Some(r.log_time_ns);
    }
    match (first, last) {
        (Some(a), Some(b)) => Ok((b - a) as f64 * 1e-9),
        _ => bail!("{}: no messages", path.display()),
    }
}

/// The reference trajectory (positions) of `topic` in memory.
fn reference(records: &[Record], topic: &str) -> Result<Trajectory> {
    let mut stream =
        FixStream::new(Datum::FirstGoodFix, FixOptions::default()).map_err(|e| anyhow!("{e}"))?;
    let mut rows = Vec::new();
    for r in records.iter().filter(|r| r.topic == topic) {
        match &r.msg {
            Message::NavSatFix(f) => {
                if let Some(e) = stream.push(f) {
                    rows.push((e.stamp_ns, e.position));
                }
            }
            Message::Odometry(o) => rows.push((o.header.stamp_ns, o.pose.pose.position)),
            Message::PoseWithCovarianceStamped(p) => {
                rows.push((p.header.stamp_ns, p.pose.pose.position))
            }
            Message::PoseStamped(p) => rows.push((p.header.stamp_ns, p.pose.position)),
            other => bail!(
                "reference topic {topic} carries {}, not fixes or poses",
                other.ros2_type()
            ),
        }
    }
    crate::gnss::SkipReport::from_stream(&stream).warn(
        "reckon study",
        topic,
        "those fixes are not used as reference",
    );
    if rows.is_empty() {
        bail!("reference topic {topic}: no usable message");
    }
    rows.sort_by_key(|r| r.0);
    rows.dedup_by_key(|r| r.0);
    Ok(Trajectory::new(
        rows.iter()
            .map(|r| reckon_core::time::ns_to_s(r.0))
            .collect(),
        rows.iter()
            .map(|r| Isometry3::from_parts(Translation3::from(r.1), UnitQuaternion::identity()))
            .collect(),
    )?)
}

/// The filter of one run: the preset of `sensors` (the ESKF's from `--config` when given), the
/// study's transforms and GNSS topic.
fn run_spec(filter: FilterName, sensors: &str, spec: &RecordingSpec) -> Result<FilterSpec> {
    let mut fs = fusion::simulated_spec(filter, sensors, &spec.imu_profile, None)?
        .with_transforms(&spec.tfs);
    if let Some(c) = &spec.eskf
        && let FilterSpec::Eskf { .. } = fs
    {
        if fusion::fuses_gnss(sensors) != c.sensors.gnss {
            bail!(
                "sensor set '{sensors}' and the ESKF --config disagree: its sensors.gnss = {}",
                c.sensors.gnss
            );
        }
        fs = fs.with_file(&ConfigFile::Eskf(Box::new(c.clone())));
    }
    fs.set_gnss_topic(&spec.gnss_topic);
    Ok(fs)
}

/// Runs one filter with one sensor set over the records, GNSS withheld in `outages`.
fn fuse(
    filter: FilterName,
    sensors: &str,
    spec: &RecordingSpec,
    gnss_is_navsat: bool,
    records: &[Record],
) -> Result<Vec<Estimate>> {
    let outages = Outages::from_windows(spec.outages.clone());
    let mut fs = run_spec(filter, sensors, spec)?;
    let gnss_sensor = reckon_core::msg::topics::GPS;
    let mut navsat = None;
    if let Some(config) = fs.rl_config_mut()
        && fusion::fuses_gnss(sensors)
    {
        if gnss_is_navsat {
            let mut frames = reckon_filter::frames::FrameGraph::new();
            for t in &spec.tfs {
                frames.insert(t).map_err(|e| anyhow!("--tf: {e}"))?;
            }
            navsat = Some(NavsatFeed {
                navsat: reckon_filter::navsat::Navsat::new(preset_navsat_config(config), frames),
                fix_topic: spec.gnss_topic.clone(),
                imu_topic: String::new(),
                out_topic: gnss_sensor.to_string(),
            });
        } else {
            for s in config.sensors.iter_mut().filter(|s| s.topic == gnss_sensor) {
                s.topic = spec.gnss_topic.clone();
            }
        }
    }
    let mut feed = GnssFeed {
        outages,
        gnss_topic: Some(spec.gnss_topic.clone()),
        navsat,
    };
    let mut est = fs.build().map_err(|e| anyhow!("{e}"))?;
    let mut estimates = Vec::new();
    let mut fed = Vec::new();
    if feed.navsat.is_some() {
        // navsat takes the filter's output back: record by record
        let frames = est.output_frames();
        for r in records {
            let pass = feed.route(r, &mut fed);
            for x in GnssFeed::inputs(&fed, r, pass) {
                est.process(x, &mut |e| {
                    feed.estimate(&e, &frames);
                    estimates.push(e)
                });
            }
        }
        est.finish(&mut |e| estimates.push(e));
    } else {
        // only the outages act: the records that pass, then the estimator over them
        let mut passed = Vec::with_capacity(records.len());
        for r in records {
            if feed.route(r, &mut fed) {
                passed.push(r.clone());
            }
        }
        fusion::run_in_memory(est.as_mut(), &passed, &mut |e| estimates.push(e))?;
    }
    for w in feed.report() {
        eprintln!("reckon study: warning: {filter} on {sensors}: {w}");
    }
    Ok(estimates)
}

/// Drift of one run at each (outage, drift time), and per outage the epochs whose horizontal
/// error lies inside the aligned estimate's 95 % ellipse (`None` without covariance); `t0` =
/// first record time (s).
pub fn outage_drifts(
    est: &Trajectory,
    reference: &Trajectory,
    outages: &[(f64, f64)],
    drift_times_s: &[f64],
    t0: f64,
) -> Result<OutageDrifts> {
    let opts = AssociationOptions {
        max_diff_s: 0.1,
        offset_s: 0.0,
    };
    let (e, r) = associated(est, reference, &opts);
    let inside = |t: f64| outages.iter().any(|(s, en)| t >= t0 + s && t < t0 + en);
    let keep: Vec<usize> = (0..r.len()).filter(|&i| !inside(r.stamps[i])).collect();
    if keep.len() < 3 {
        bail!("fewer than 3 estimate/reference pairs outside the outages: cannot align");
    }
    let sim =
        reckon_eval::align::alignment_for(&e.select(&keep), &r.select(&keep), Alignment::Se2)?;
    let aligned = sim.apply_to(&e);
    let drifts = outages
        .iter()
        .map(|(s, en)| {
            drift_times_s
                .iter()
                .map(|dt| {
                    if *dt > en - s {
                        return None;
                    }
                    let target = t0 + s + dt;
                    let i = r.stamps.iter().position(|&t| t >= target)?;
                    if r.stamps[i] - target > 0.5 {
                        return None;
                    }
                    let d = aligned.poses[i].translation.vector - r.poses[i].translation.vector;
                    Some(d.xy().norm())
                })
                .collect()
        })
        .collect();
    let bound = reckon_eval::consistency::bound_95(reckon_eval::NeesState::Xy);
    let coverage = outages
        .iter()
        .map(|(s, en)| {
            let cov = aligned.pose_covariance.as_ref()?;
            let mut c = crate::study::Coverage {
                inside: 0,
                epochs: 0,
            };
            for i in (0..r.len()).filter(|&i| (t0 + s..t0 + en).contains(&r.stamps[i])) {
                let nees = reckon_eval::consistency::pair_nees(
                    &aligned.poses[i],
                    &r.poses[i],
                    &cov[i],
                    reckon_eval::NeesState::Xy,
                );
                if let Some(v) = nees {
                    c.epochs += 1;
                    c.inside += usize::from(v <= bound);
                }
            }
            Some(c)
        })
        .collect();
    Ok(OutageDrifts {
        drifts,
        coverage,
        aligned,
    })
}

/// What [`outage_drifts`] measures of one run.
pub struct OutageDrifts {
    /// Per outage, the drift at each drift time (m; `None` past the outage or the reference).
    pub drifts: Vec<Vec<Option<f64>>>,
    /// Per outage, the epochs inside the 95 % ellipse (`None` without covariance).
    pub coverage: Vec<Option<crate::study::Coverage>>,
    /// The estimate aligned onto the reference.
    pub aligned: Trajectory,
}

/// Runs the study on one recording (topics already renamed); the reference is `reference`
/// when given (a `--truth` file, stamps in the recording's clock), else the spec's truth or
/// GNSS topic.
pub fn run(
    path: &Path,
    map: &reckon_io::TopicMap,
    spec: RecordingSpec,
    reference: Option<Trajectory>,
) -> Result<StudyResult> {
    let recording = reckon_io::open_recording(path)?.with_topic_map(map.clone());
    recording.require_topics(&[spec.gnss_topic.as_str()])?;
    let mut records: Vec<Record> = recording.collect::<Result<_, _>>()?;
    crate::setup::TfPrecedence::new("reckon study", &spec.tfs).screen_all(&mut records);
    run_records(&records, &path.display().to_string(), spec, reference)
}

/// A TUM file's positions as a reference trajectory (orientations left out: the drift is
/// horizontal distance); `flag` names it in errors.
pub fn reference_from_tum(path: &Path, flag: &str) -> Result<Trajectory> {
    let text =
        reckon_io::text_in::read_text(path, "trajectory", reckon_io::text_in::MAX_TRAJECTORY_BYTES)
            .with_context(|| format!("{flag} {}", path.display()))?;
    let tr = reckon_eval::parse::parse_tum(&text)
        .map_err(|e| anyhow!("{flag} {}: {e}", path.display()))?;
    Ok(Trajectory::new(
        tr.stamps.clone(),
        tr.poses
            .iter()
            .map(|p| Isometry3::from_parts(p.translation, UnitQuaternion::identity()))
            .collect(),
    )?)
}

/// Horizontal distance along `reference` over [a, b] (s, its clock): the sum of the steps
/// between its samples in the interval; `None` when the reference does not reach `b`.
fn distance_along(reference: &Trajectory, a: f64, b: f64) -> Option<f64> {
    if reference.stamps.last().is_none_or(|&t| t < b) {
        return None;
    }
    let points: Vec<nalgebra::Vector2<f64>> = reference
        .stamps
        .iter()
        .zip(&reference.poses)
        .filter(|(t, _)| (a..=b).contains(*t))
        .map(|(_, p)| p.translation.vector.xy())
        .collect();
    Some(points.windows(2).map(|w| (w[1] - w[0]).norm()).sum())
}

/// An outage window over which the reference moved less than this (m) is listed but not
/// scored: a vehicle standing still has no drift to measure, and what its estimate differs
/// from the reference by there is the evaluation's alignment (a filter that has not yet
/// fused a fix cannot know where the reference puts its start).
pub const MIN_SCORED_DISTANCE_M: f64 = 1.0;

/// Each outage window with the distance the reference drove in it and up to each drift time
/// (times as [`outage_drifts`] takes them).
pub fn outage_windows(
    reference: &Trajectory,
    outages: &[(f64, f64)],
    drift_times_s: &[f64],
    t0: f64,
) -> Vec<crate::study::OutageWindow> {
    outages
        .iter()
        .map(|&(s, e)| {
            let distance_m = distance_along(reference, t0 + s, t0 + e).unwrap_or_else(|| {
                // the reference ends inside the window: the distance up to its end
                distance_along(
                    reference,
                    t0 + s,
                    reference.stamps.last().copied().unwrap_or(t0),
                )
                .unwrap_or(0.0)
            });
            crate::study::OutageWindow {
                start_s: s,
                end_s: e,
                distance_m,
                distance_at_m: drift_times_s
                    .iter()
                    .map(|dt| {
                        if *dt > e - s {
                            return None;
                        }
                        distance_along(reference, t0 + s, t0 + s + dt)
                    })
                    .collect(),
                scored: distance_m >= MIN_SCORED_DISTANCE_M,
            }
        })
        .collect()
}

/// Runs the study on records in memory (`label` names them in messages); the reference is
/// `reference` when given (stamps as the records'), else the spec's truth or GNSS topic.
pub fn run_records(
    records: &[Record],
    label: &str,
    spec: RecordingSpec,
    reference_given: Option<Trajectory>,
) -> Result<StudyResult> {
    let clock = std::time::Instant::now();
    let Some(first) = records.first() else {
        bail!("{label}: no messages");
    };
    let t0 = reckon_core::time::ns_to_s(first.log_time_ns);
    let gnss_is_navsat = records
        .iter()
        .find(|r| r.topic == spec.gnss_topic)
        .is_some_and(|r| is_navsat_type(r.msg.ros2_type()));
    let ref_topic = spec.truth_topic.clone().unwrap_or(spec.gnss_topic.clone());
    let (reference, ref_topic) = match reference_given {
        Some(r) => {
            let t1 = reckon_core::time::ns_to_s(records.last().map_or(0, |r| r.log_time_ns));
            let inside = r.stamps.iter().filter(|t| (t0..=t1).contains(*t)).count();
            if inside < 3 {
                bail!(
                    "--truth: {} poses, {inside} of them within the time of {label} \
                     ({t0:.3}–{t1:.3} s): its stamps must be in the recording's clock",
                    r.len()
                );
            }
            (r, "the --truth file".to_string())
        }
        None => (reference(records, &ref_topic)?, ref_topic),
    };
    for s in &spec.sensors {
        fusion::check_sensor_set(s)?;
    }
    let windows = outage_windows(&reference, &spec.outages, &spec.drift_times_s, t0);
    let mut runs = Vec::new();
    let mut show = Vec::new();
    for sensors in &spec.sensors {
        for &filter in &spec.filters {
            let c = std::time::Instant::now();
            let est = fuse(filter, sensors, &spec, gnss_is_navsat, records)
                .with_context(|| format!("{filter} on {sensors}"))?;
            let filter_wall_s = c.elapsed().as_secs_f64();
            let traj = fusion::trajectory_of(&est)?;
            let OutageDrifts {
                drifts,
                coverage,
                aligned,
            } = outage_drifts(
                &traj.trajectory,
                &reference,
                &spec.outages,
                &spec.drift_times_s,
                t0,
            )
            .with_context(|| format!("{filter} on {sensors}"))?;
            for (k, (d, c)) in drifts.into_iter().zip(coverage).enumerate() {
                let scored = windows.get(k).is_none_or(|w| w.scored);
                runs.push(RunResult {
                    seed_index: k,
                    sensors: sensors.clone(),
                    filter,
                    drift_m: if scored { d } else { vec![None; d.len()] },
                    anees: None,
                    coverage: c.filter(|_| scored),
                    filter_wall_s,
                });
            }
            show.push((sensors.clone(), filter, aligned, traj.forward_speed));
        }
    }
    let rows = summarize(&spec, &runs);
    let mut scenario = reckon_sim::Scenario::builtin("straight")
        .ok_or_else(|| anyhow!("built-in scenario missing"))?;
    scenario.name = format!("recording {label}");
    scenario.description = format!(
        "{} GNSS outage(s) on {} ({}), drift against {}",
        spec.outages.len(),
        spec.gnss_topic,
        spec.outages
            .iter()
            .map(|(s, e)| format!("{s}–{e} s"))
            .collect::<Vec<_>>()
            .join(", "),
        ref_topic
    );
    let truth_speed = vec![0.0; reference.len()];
    let outages = windows;
    Ok(StudyResult {
        spec: StudySpec {
            scenario,
            seeds: spec.outages.len(),
            base_seed: 0,
            filters: spec.filters.clone(),
            sensors: spec.sensors.clone(),
            drift_times_s: spec.drift_times_s.clone(),
            config: None,
        },
        rows,
        runs,
        showcase: Some(Showcase {
            truth: reference,
            truth_speed,
            runs: show,
        }),
        outages,
        wall_s: clock.elapsed().as_secs_f64(),
    })
}

/// Mean and p95 over the outages that have a value at each time.
fn summarize(spec: &RecordingSpec, runs: &[RunResult]) -> Vec<Row> {
    let mut rows = Vec::new();
    for sensors in &spec.sensors {
        for &filter in &spec.filters {
            let mine: Vec<&RunResult> = runs
                .iter()
                .filter(|r| &r.sensors == sensors && r.filter == filter)
                .collect();
            let drift = (0..spec.drift_times_s.len())
                .map(|i| {
                    let v: Vec<f64> = mine.iter().filter_map(|r| r.drift_m[i]).collect();
                    Spread::of(&v)
                })
                .collect();
            rows.push(Row {
                sensors: sensors.clone(),
                filter,
                // the outages that have a value (an unscored one has none)
                seeds: mine
                    .iter()
                    .filter(|r| r.drift_m.iter().any(Option::is_some))
                    .count(),
                drift,
                anees: None,
                coverage_95: crate::study::pooled_coverage(mine.iter().copied()),
            });
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn issue30_outage_windows_measure_the_distance_driven_along_the_reference() {
        // 2 m/s along x, sampled at 10 Hz from t0 = 100 s for 100 s
        let t0 = 100.0;
        let stamps: Vec<f64> = (0..=1000).map(|i| t0 + i as f64 * 0.1).collect();
        let poses = stamps
            .iter()
            .map(|t| {
                Isometry3::from_parts(
                    Translation3::new(2.0 * (t - t0), 0.0, 0.0),
                    UnitQuaternion::identity(),
                )
            })
            .collect();
        let reference = Trajectory::new(stamps, poses).unwrap();
        let w = outage_windows(
            &reference,
            &[(10.0, 40.0), (90.0, 120.0)],
            &[5.0, 30.0, 60.0],
            t0,
        );
        // [10, 40) s: 60 m in all; 10 m after 5 s, 60 m after 30 s; 60 s is past its end
        assert!((w[0].distance_m - 60.0).abs() < 1e-9, "{:?}", w[0]);
        assert!((w[0].distance_at_m[0].unwrap() - 10.0).abs() < 1e-9);
        assert!((w[0].distance_at_m[1].unwrap() - 60.0).abs() < 1e-9);
        assert_eq!(w[0].distance_at_m[2], None);
        // [90, 120) s: the reference ends at 100 s, after 20 m; 5 s in is 10 m, 30 s in is gone
        assert!((w[1].distance_m - 20.0).abs() < 1e-9, "{:?}", w[1]);
        assert!((w[1].distance_at_m[0].unwrap() - 10.0).abs() < 1e-9);
        assert_eq!(w[1].distance_at_m[1], None);
    }

    #[test]
    fn issue34_outage_windows_are_bounded_disjoint_and_inside_the_recording() {
        // C3: a period of 1e-7 s over 395 s would be 4e9 windows
        let e = periodic_outages("every=1e-7,length=5e-8", 395.0).unwrap_err();
        assert!(e.to_string().contains("at most 10000"), "{e}");
        // P3: a period longer than the recording names the recording's length
        let e = periodic_outages("every=10000,length=5", 395.0).unwrap_err();
        assert!(
            e.to_string()
                .contains("after the recording's end (395.000 s)"),
            "{e}"
        );
        let e = periodic_outages("every=nan,length=5", 395.0).unwrap_err();
        assert!(e.to_string().contains("--outages every"), "{e}");
        // S9: repeated or overlapping windows, or one past the end
        let e = check_outage_windows(&[(10.0, 20.0), (10.0, 20.0)], 395.0).unwrap_err();
        assert!(e.to_string().contains("overlap"), "{e}");
        let e = check_outage_windows(&[(10.0, 30.0), (25.0, 40.0)], 395.0).unwrap_err();
        assert!(e.to_string().contains("overlap"), "{e}");
        let e = check_outage_windows(&[(400.0, 410.0)], 395.0).unwrap_err();
        assert!(e.to_string().contains("after the recording's end"), "{e}");
        assert!(check_outage_windows(&[(10.0, 20.0), (20.0, 30.0)], 395.0).is_ok());
        // P4: the flag given is the flag named
        let e = Outages::parse_flag("--outage", &["150:100".into()]).unwrap_err();
        assert!(e.to_string().starts_with("--outage 150:100"), "{e}");
        let e = Outages::parse_flag("--outage", &["1e300:1e301".into()]).unwrap_err();
        assert!(e.to_string().contains("a year"), "{e}");
    }

    #[test]
    fn periodic_outages_start_at_each_period() {
        assert_eq!(
            periodic_outages("every=90,length=45", 395.3).unwrap(),
            vec![
                (90.0, 135.0),
                (180.0, 225.0),
                (270.0, 315.0),
                (360.0, 405.0)
            ]
        );
        assert!(periodic_outages("every=10,length=10", 100.0).is_err());
        assert!(periodic_outages("every=10", 100.0).is_err());
        assert!(periodic_outages("each=10,length=2", 100.0).is_err());
    }

    #[test]
    fn drift_is_measured_after_aligning_on_the_gnss_parts() {
        // Reference: a straight line at 1 m/s along x. Estimate: the same line rotated by 90°
        // and shifted (another frame), plus 0.1 m/s of extra along-track drift inside the
        // outage 10–20 s. After alignment, the drift 5 s into the outage is 0.5 m.
        let n = 301;
        let stamps: Vec<f64> = (0..n).map(|k| 100.0 + k as f64 * 0.1).collect();
        let pose = |x: f64, y: f64| {
            Isometry3::from_parts(Translation3::new(x, y, 0.0), UnitQuaternion::identity())
        };
        let reference = Trajectory::new(
            stamps.clone(),
            stamps.iter().map(|t| pose(t - 100.0, 0.0)).collect(),
        )
        .unwrap();
        let est = Trajectory::new(
            stamps.clone(),
            stamps
                .iter()
                .map(|t| {
                    let s = t - 100.0;
                    let extra = if (10.0..20.0).contains(&s) {
                        0.1 * (s - 10.0)
                    } else if s >= 20.0 {
                        1.0
                    } else {
                        0.0
                    };
                    // after the outage GNSS pulls the estimate back: no extra error there
                    let extra = if s >= 20.0 { 0.0 } else { extra };
                    pose(5.0, 3.0 + s + extra)
                })
                .collect(),
        )
        .unwrap();
        let d = outage_drifts(&est, &reference, &[(10.0, 20.0)], &[5.0, 30.0], 100.0).unwrap();
        assert!(
            (d.drifts[0][0].unwrap() - 0.5).abs() < 1e-6,
            "{:?}",
            d.drifts
        );
        assert!(d.drifts[0][1].is_none(), "30 s is past the outage's end");
        assert_eq!(d.coverage, vec![None], "no covariance, no coverage");

        // issue 30: with σ = 0.3 m on x and y, an error e is inside the 95 % ellipse while
        // e²/0.09 ≤ χ²₂(0.95) = −2 ln 0.05, e ≤ 0.7343 m: the error 0.1 (s − 10) is, for the
        // epochs s = 10.0 … 17.3 s of the outage's 100 (10.0 … 19.9 s)
        let mut with_cov = est.clone();
        with_cov.pose_covariance = Some(vec![
            reckon_eval::PositionYawCovariance::from_pose6(
                &(nalgebra::Matrix6::identity() * 0.09)
            );
            n
        ]);
        let d = outage_drifts(&with_cov, &reference, &[(10.0, 20.0)], &[5.0], 100.0).unwrap();
        assert_eq!(
            d.coverage,
            vec![Some(crate::study::Coverage {
                inside: 74,
                epochs: 100
            })]
        );
    }
}
