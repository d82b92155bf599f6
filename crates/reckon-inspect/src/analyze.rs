//! The analysis of a gathered recording: which topics are the wheels, the IMU and the GNSS,
//! and everything the report says about them (see the crate docs). Pure: works on
//! [`Gathered`] arrays, no I/O.

use crate::fields::{FieldInfo, judge};
use crate::gather::{Gathered, ImuData, Samples, TopicData, TwistData};
use crate::gnss::{self, Fix, GateResult};
use crate::mount;
use crate::report::*;
use crate::rest::{self, Rest};
use crate::signal::{self, Series, median};
use nalgebra::{Matrix3, Vector3};
use reckon_core::msg::TransformStamped;
use reckon_filter::eskf::VehicleKind;
use reckon_filter::frames::FrameGraph;
use std::collections::BTreeMap;

/// Before the cross-correlation both signals are averaged over this many periods of the
/// slower one, and at least [`SMOOTH_MIN_S`] (s).
pub const SMOOTH_PERIODS: f64 = 1.5;
pub const SMOOTH_MIN_S: f64 = 1.0;
/// The correlation peak is refined by a parabola over ± this (s) of lags.
pub const FIT_S: f64 = 0.2;
/// A gyro/wheel yaw-rate gain beyond this factor (either way) is a skidding base.
pub const SKID_GAIN: f64 = 1.25;
/// Above this speed (m/s) the vehicle moves (for the field verdicts).
pub const MOVING_MPS: f64 = 0.2;
/// Above this GNSS speed (m/s) the course is meaningful.
pub const COURSE_MIN_SPEED_MPS: f64 = 2.0;
/// An offset whose peak correlation (of the smoothed rates of change) is below this is
/// reported but not trusted.
pub const RELIABLE_CORRELATION: f64 = 0.3;
/// A tilt between the measured gravity and the mount's beyond this (deg) is a mismatch.
pub const MOUNT_TOLERANCE_DEG: f64 = 2.0;

/// How the topics are chosen and which transforms are added.
#[derive(Debug, Clone)]
pub struct Options {
    /// `--tf` transforms (added to the recording's `/tf_static`).
    pub tfs: Vec<TransformStamped>,
    /// Their `--tf` strings (written into the emitted files).
    pub tf_strings: Vec<String>,
    pub gnss_topic: Option<String>,
    pub wheel_topic: Option<String>,
    pub imu_topic: Option<String>,
    pub base_link: String,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            tfs: Vec::new(),
            tf_strings: Vec::new(),
            gnss_topic: None,
            wheel_topic: None,
            imu_topic: None,
            base_link: "base_link".into(),
        }
    }
}

/// Why the analysis cannot run (a topic named on the command line is missing or of the
/// wrong type).
#[derive(Debug, thiserror::Error)]
pub enum AnalyzeError {
    #[error("{flag} {topic}: {why} (the recording has: {have})")]
    Topic {
        flag: &'static str,
        topic: String,
        why: String,
        have: String,
    },
}

fn topic_list(g: &Gathered) -> String {
    g.topics
        .values()
        .map(|t| format!("{} [{}]", t.topic, t.type_name))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Names that are not a vehicle's own wheel odometry.
fn not_wheels(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    [
        "gps",
        "gnss",
        "fix",
        "filtered",
        "p3d",
        "truth",
        "ground",
        "cmd_vel",
        "reference",
    ]
    .iter()
    .any(|p| n.contains(p))
}

fn pick(
    g: &Gathered,
    given: Option<&str>,
    flag: &'static str,
    standard: &str,
    fits: impl Fn(&TopicData) -> bool,
    also: impl Fn(&str) -> bool,
) -> Result<Option<String>, AnalyzeError> {
    if let Some(t) = given {
        return match g.topics.get(t) {
            Some(td) if fits(td) => Ok(Some(t.to_string())),
            Some(td) => Err(AnalyzeError::Topic {
                flag,
                topic: t.into(),
                why: format!("its type {} does not fit", td.type_name),
                have: topic_list(g),
            }),
            None => Err(AnalyzeError::Topic {
                flag,
                topic: t.into(),
                why: "not in the recording".into(),
                have: topic_list(g),
            }),
        };
    }
    if g.topics.get(standard).is_some_and(&fits) {
        return Ok(Some(standard.to_string()));
    }
    Ok(g.topics
        .values()
        .filter(|t| fits(t) && also(&t.topic))
        .max_by_key(|t| t.stamps.len())
        .map(|t| t.topic.clone()))
}

/// The three streams the analysis rests on.
fn choose_streams(g: &Gathered, o: &Options) -> Result<Streams, AnalyzeError> {
    use reckon_core::msg::topics;
    let is_imu = |t: &TopicData| matches!(t.samples, Samples::Imu(_));
    let is_twist = |t: &TopicData| matches!(t.samples, Samples::Twist(_));
    let is_fix = |t: &TopicData| matches!(t.samples, Samples::Fix(_));
    let gnss = match o.gnss_topic.as_deref() {
        Some(t) => pick(
            g,
            Some(t),
            "--gnss-topic",
            "",
            |t| is_fix(t) || is_twist(t),
            |_| true,
        )?,
        None => pick(g, None, "", "/gps/fix", is_fix, |_| true)?.or_else(|| {
            g.topics
                .get(topics::GPS)
                .filter(|t| is_twist(t))
                .map(|t| t.topic.clone())
        }),
    };
    let wheel = pick(
        g,
        o.wheel_topic.as_deref(),
        "--wheel-topic",
        topics::WHEEL_ODOM,
        is_twist,
        |n| !not_wheels(n) && Some(n) != gnss.as_deref(),
    )?;
    let imu = pick(
        g,
        o.imu_topic.as_deref(),
        "--imu-topic",
        topics::IMU,
        is_imu,
        |_| true,
    )?;
    let joint_states = g
        .topics
        .values()
        .filter(|t| matches!(t.samples, Samples::Joints(_)))
        .max_by_key(|t| t.stamps.len())
        .map(|t| t.topic.clone());
    Ok(Streams {
        wheel,
        imu,
        gnss,
        joint_states,
    })
}

fn twist_of<'a>(g: &'a Gathered, topic: &Option<String>) -> Option<(&'a TopicData, &'a TwistData)> {
    let td = g.topics.get(topic.as_deref()?)?;
    match &td.samples {
        Samples::Twist(d) => Some((td, d)),
        _ => None,
    }
}

fn imu_of<'a>(g: &'a Gathered, topic: &Option<String>) -> Option<(&'a TopicData, &'a ImuData)> {
    let td = g.topics.get(topic.as_deref()?)?;
    match &td.samples {
        Samples::Imu(d) => Some((td, d)),
        _ => None,
    }
}

/// `moving[k]` for stamps `t` from the speed (None without one).
fn moving_mask(t: &[f64], speed: Option<&Series>, gap: f64) -> Option<Vec<bool>> {
    let s = speed?;
    Some(
        t.iter()
            .map(|&t| s.at(t, gap).is_some_and(|v| v.abs() > MOVING_MPS))
            .collect(),
    )
}

const TWIST_NAMES: [&str; 6] = [
    "twist.linear.x",
    "twist.linear.y",
    "twist.linear.z",
    "twist.angular.x",
    "twist.angular.y",
    "twist.angular.z",
];
const POSE_NAMES: [&str; 6] = [
    "pose.position.x",
    "pose.position.y",
    "pose.position.z",
    "pose.roll",
    "pose.pitch",
    "pose.yaw",
];

fn field_infos(td: &TopicData, moving: Option<&[bool]>) -> Vec<FieldInfo> {
    let mut out = Vec::new();
    match &td.samples {
        Samples::Twist(d) => {
            for i in 0..6 {
                let var = d.twist_var.as_ref().map(|v| v[i].as_slice());
                // a wheeled base has no lateral or vertical velocity: 0 is a measurement
                out.push(judge(
                    TWIST_NAMES[i],
                    &d.twist[i],
                    moving,
                    var,
                    0,
                    i == 1 || i == 2,
                ));
            }
            if let Some((p, v)) = &d.pose {
                for i in 0..6 {
                    out.push(judge(POSE_NAMES[i], &p[i], moving, Some(&v[i]), 0, false));
                }
            }
        }
        Samples::Imu(d) => {
            let axes = ["x", "y", "z"];
            for (i, axis) in axes.iter().enumerate() {
                out.push(judge(
                    &format!("angular_velocity.{axis}"),
                    &d.gyro[i],
                    moving,
                    Some(&d.gyro_var[i]),
                    d.gyro_absent,
                    false,
                ));
            }
            for (i, axis) in axes.iter().enumerate() {
                out.push(judge(
                    &format!("linear_acceleration.{axis}"),
                    &d.accel[i],
                    moving,
                    Some(&d.accel_var[i]),
                    d.accel_absent,
                    false,
                ));
            }
            for (i, n) in ["roll", "pitch", "yaw"].iter().enumerate() {
                out.push(judge(
                    &format!("orientation.{n}"),
                    &d.rpy[i],
                    moving,
                    Some(&d.rpy_var[i]),
                    d.orientation_absent,
                    false,
                ));
            }
        }
        Samples::Fix(fixes) => {
            let lat: Vec<f64> = fixes.iter().map(|f| f.latitude).collect();
            let lon: Vec<f64> = fixes.iter().map(|f| f.longitude).collect();
            let alt: Vec<f64> = fixes.iter().map(|f| f.altitude).collect();
            let var = |i: usize| -> Vec<f64> {
                fixes
                    .iter()
                    .map(|f| {
                        if f.position_covariance_type == 0 {
                            f64::NAN
                        } else {
                            f.position_covariance[(i, i)]
                        }
                    })
                    .collect()
            };
            let (ve, vn, vu) = (var(0), var(1), var(2));
            out.push(judge("longitude", &lon, moving, Some(&ve), 0, false));
            out.push(judge("latitude", &lat, moving, Some(&vn), 0, false));
            out.push(judge("altitude", &alt, moving, Some(&vu), 0, false));
        }
        Samples::Joints(j) => {
            for (name, d) in j {
                for (what, v) in [("position", &d.position), ("velocity", &d.velocity)] {
                    if v.is_empty() {
                        continue;
                    }
                    let vals: Vec<f64> = v.iter().map(|x| x.1).collect();
                    out.push(judge(
                        &format!("{what}.{name}"),
                        &vals,
                        None,
                        None,
                        0,
                        false,
                    ));
                }
            }
        }
        _ => {}
    }
    out
}

fn field<'a>(fs: &'a [FieldInfo], name: &str) -> Option<&'a FieldInfo> {
    fs.iter().find(|f| f.field == name)
}

/// Weighted mean of the accelerometer over index ranges.
fn mean_accel(d: &ImuData, ranges: &[(usize, usize)]) -> Option<(Vector3<f64>, usize)> {
    let mut s = Vector3::zeros();
    let mut n = 0;
    for &(a, b) in ranges {
        for k in a..b {
            let v = Vector3::new(d.accel[0][k], d.accel[1][k], d.accel[2][k]);
            if v.iter().all(|x| x.is_finite()) {
                s += v;
                n += 1;
            }
        }
    }
    (n > 0).then(|| (s / n as f64, n))
}

/// The whole analysis.
pub fn analyze(g: &Gathered, o: &Options) -> Result<Report, AnalyzeError> {
    let streams = choose_streams(g, o)?;
    let mut warnings = Vec::new();
    // --- the frames
    let mut graph = FrameGraph::new();
    for t in g.transforms.iter().chain(&o.tfs) {
        if let Err(e) = graph.insert(t) {
            warnings.push(format!("transform ignored: {e}"));
        }
    }
    let wheel = twist_of(g, &streams.wheel);
    let imu = imu_of(g, &streams.imu);
    // --- speed
    let speed: Option<Series> =
        wheel.map(|(td, d)| Series::new(td.stamps.clone(), d.twist[0].clone()));
    let speed_period = speed.as_ref().and_then(Series::median_dt);
    let speed_gap = 3.0 * speed_period.unwrap_or(1.0);
    // --- the wheel fields (needed for the yaw-rate decision)
    let mut topics_out = Vec::new();
    let mut fields_by_topic: BTreeMap<String, Vec<FieldInfo>> = BTreeMap::new();
    for td in g.topics.values() {
        let moving = moving_mask(&td.stamps, speed.as_ref(), speed_gap);
        let fields = field_infos(td, moving.as_deref());
        fields_by_topic.insert(td.topic.clone(), fields);
    }
    let wheel_fields = streams
        .wheel
        .as_ref()
        .and_then(|t| fields_by_topic.get(t))
        .cloned()
        .unwrap_or_default();
    let imu_fields = streams
        .imu
        .as_ref()
        .and_then(|t| fields_by_topic.get(t))
        .cloned()
        .unwrap_or_default();
    let informative = |fs: &[FieldInfo], n: &str| field(fs, n).is_some_and(|f| f.informative);
    let wheel_yaw_rate = informative(&wheel_fields, "twist.angular.z");
    let gyro_ok = ["x", "y", "z"]
        .iter()
        .any(|a| informative(&imu_fields, &format!("angular_velocity.{a}")));
    let accel_ok = ["x", "y", "z"]
        .iter()
        .any(|a| informative(&imu_fields, &format!("linear_acceleration.{a}")));
    let orientation_ok = informative(&imu_fields, "orientation.roll");
    // --- the mount and the vertical axis
    let imu_frame = imu.map(|(td, _)| td.frame_id.clone()).unwrap_or_default();
    let base_from_imu: Option<Matrix3<f64>> = imu.and_then(|(td, _)| {
        (!td.frame_id.is_empty() && graph.knows(&td.frame_id))
            .then(|| graph.lookup(&o.base_link, &td.frame_id))
            .flatten()
            .map(|iso| *iso.rotation.to_rotation_matrix().matrix())
    });
    let whole_accel = imu.and_then(|(td, d)| {
        accel_ok
            .then(|| mean_accel(d, &[(0, td.stamps.len())]))
            .flatten()
    });
    let up: Vector3<f64> = match (base_from_imu, whole_accel) {
        (Some(r), Some((m, _))) => {
            let u = r.transpose() * Vector3::z();
            if mount::tilt_mismatch(&m, &r).is_some_and(|a| a.to_degrees() > 10.0) {
                m.normalize()
            } else {
                u
            }
        }
        (Some(r), None) => r.transpose() * Vector3::z(),
        (None, Some((m, _))) if m.norm() > 0.0 => m.normalize(),
        _ => Vector3::z(),
    };
    let yaw_rate: Option<Series> = imu.filter(|_| gyro_ok).map(|(td, d)| {
        let v = (0..td.stamps.len())
            .map(|k| d.gyro[0][k] * up.x + d.gyro[1][k] * up.y + d.gyro[2][k] * up.z)
            .collect();
        Series::new(td.stamps.clone(), v)
    });
    // --- rests
    let rests_report = match (&speed, &yaw_rate) {
        (Some(s), Some(w)) => {
            let period = speed_period.unwrap_or(1.0);
            let runs =
                rest::zero_speed_runs(s, rest::ZERO_SPEED_MPS, rest::HOLDOFF_PERIODS * period);
            let sigma = rest::noise_sigma(w, &runs).unwrap_or(0.0);
            let p = rest::params_for(period, sigma);
            let intervals = rest::rest_intervals(s, w, &p);
            let first_t = s.t.first().copied().unwrap_or(0.0).max(w.t[0]);
            let initial = intervals
                .first()
                .filter(|r| r.start_s <= first_t + p.holdoff_s.max(0.5))
                .cloned();
            Some(RestReport {
                speed_topic: streams.wheel.clone().unwrap_or_default(),
                params: p,
                gyro_sigma_per_sample: sigma,
                total_s: intervals.iter().map(|r| r.duration_s).sum(),
                count: intervals.len(),
                initial,
                intervals,
            })
        }
        _ => None,
    };
    let rests: Vec<Rest> = rests_report
        .as_ref()
        .map(|r| r.intervals.clone())
        .unwrap_or_default();
    let bias = rests_report.as_ref().and_then(|r| {
        r.initial.as_ref().map(|i| i.yaw_rate_bias).or_else(|| {
            let n: usize = r.intervals.iter().map(|i| i.samples).sum();
            (n > 0).then(|| {
                r.intervals
                    .iter()
                    .map(|i| i.yaw_rate_bias * i.samples as f64)
                    .sum::<f64>()
                    / n as f64
            })
        })
    });
    // --- mount from gravity
    let mount_report = imu.filter(|_| accel_ok).and_then(|(td, d)| {
        let ranges: Vec<(usize, usize)> = rests.iter().map(|r| r.gyro_range).collect();
        let (f, n, source) = match mean_accel(d, &ranges) {
            Some((f, n)) => (f, n, "rests"),
            None => {
                let (f, n) = whole_accel?;
                (f, n, "the whole recording (no rest found)")
            }
        };
        let (roll, pitch) = mount::roll_pitch_from_gravity(&f);
        let tf_rpy = base_from_imu.map(|r| {
            let q = nalgebra::UnitQuaternion::from_matrix(&r);
            let (a, b, c) = q.euler_angles();
            [a, b, c]
        });
        let mismatch = base_from_imu.and_then(|r| mount::tilt_mismatch(&f, &r));
        // yaw from the forward acceleration
        let yaw = speed.as_ref().and_then(|s| {
            let lev = mount::leveling(roll, pitch);
            let g_norm = f.norm();
            let w = yaw_rate.as_ref()?;
            let mut pairs = Vec::new();
            for k in 1..s.len() {
                let (t0, t1) = (s.t[k - 1], s.t[k]);
                let dt = t1 - t0;
                if !(dt > 0.0 && dt <= speed_gap) {
                    continue;
                }
                let i = td.stamps.partition_point(|&t| t < t0);
                let j = td.stamps.partition_point(|&t| t <= t1);
                if j <= i + 1 {
                    continue;
                }
                let m = mean_accel(d, &[(i, j)])?.0;
                let a = lev * m - Vector3::new(0.0, 0.0, g_norm);
                let om = w.v[i..j].iter().sum::<f64>() / (j - i) as f64 - bias.unwrap_or(0.0);
                let v = 0.5 * (s.v[k] + s.v[k - 1]);
                if v.abs() < MOVING_MPS {
                    continue;
                }
                pairs.push(([(s.v[k] - s.v[k - 1]) / dt, v * om], [a.x, a.y]));
            }
            let (y, e) = mount::mount_yaw(&pairs)?;
            (e > 10.0).then_some((y, pairs.len()))
        });
        let tilt_ok = mismatch.map(|m| m.to_degrees() <= MOUNT_TOLERANCE_DEG);
        let yaw_mismatch = match (yaw, tf_rpy) {
            (Some((y, _)), Some(t)) => Some(reckon_core::rotation::wrap_angle(y - t[2]).abs()),
            _ => None,
        };
        let verdict = match (mismatch, tf_rpy) {
            (Some(m), Some(_)) if tilt_ok == Some(true) => format!(
                "gravity agrees with the base_link → {imu_frame} transform within {:.2}°",
                m.to_degrees()
            ),
            (Some(m), Some(_)) => format!(
                "MISMATCH: gravity is {:.1}° off the base_link → {imu_frame} transform (roll {:.1}°, pitch {:.1}° measured over {} rests; a slope where the vehicle stood adds to this)",
                m.to_degrees(),
                roll.to_degrees(),
                pitch.to_degrees(),
                rests.len()
            ),
            _ => format!(
                "no base_link → {} transform: gravity says roll {:.1}°, pitch {:.1}°{}; give it with --tf",
                if imu_frame.is_empty() { "imu" } else { &imu_frame },
                roll.to_degrees(),
                pitch.to_degrees(),
                yaw.map_or(String::new(), |(y, _)| format!(", the acceleration says yaw {:.1}°", y.to_degrees()))
            ),
        };
        Some(MountReport {
            imu_frame: imu_frame.clone(),
            source: source.into(),
            samples: n,
            accel_norm_mps2: f.norm(),
            gravity_roll_deg: roll.to_degrees(),
            gravity_pitch_deg: pitch.to_degrees(),
            tf_rpy_deg: tf_rpy.map(|r| r.map(f64::to_degrees)),
            mismatch_deg: mismatch.map(f64::to_degrees),
            agrees: tilt_ok,
            yaw_from_accel_deg: yaw.map(|(y, _)| y.to_degrees()),
            yaw_pairs: yaw.map_or(0, |(_, n)| n),
            yaw_mismatch_deg: yaw_mismatch.map(f64::to_degrees),
            verdict,
            rpy: [roll, pitch, yaw.map_or(0.0, |(y, _)| y)],
        })
    });
    if let Some(m) = &mount_report
        && (m.accel_norm_mps2 - 9.81).abs() > 0.5
    {
        warnings.push(format!(
            "the accelerometer reads {:.3} at rest, not 9.81 m/s² (units of g? a scale error?)",
            m.accel_norm_mps2
        ));
    }
    // --- GNSS
    let (fixes, gnss_report) = gnss_part(g, &streams, &mut warnings);
    let corrected: Option<Series> = yaw_rate.as_ref().map(|w| {
        let b = bias.unwrap_or(0.0);
        Series::new(w.t.clone(), w.v.iter().map(|v| v - b).collect())
    });
    let mut gnss_report = gnss_report;
    let (gnss_speed, gnss_rate) = gnss::speed_and_course_rate(&fixes, COURSE_MIN_SPEED_MPS);
    if let (Some(gr), Some(s), Some(w)) = (gnss_report.as_mut(), &speed, &corrected) {
        let track = gnss::dead_reckon(s, w, speed_gap);
        gr.gate = Some(gnss::gate_fixes(&fixes, &track, gnss::CHI2_2DOF_999));
        // the wheel speed's scale against the GNSS speed
        let ratios: Vec<f64> = gnss_speed
            .t
            .iter()
            .zip(&gnss_speed.v)
            .filter(|(_, v)| **v > 3.0)
            .filter_map(|(t, v)| s.at(*t, speed_gap).map(|w| w / v))
            .filter(|r| r.is_finite() && *r > 0.5 && *r < 2.0)
            .collect();
        gr.wheel_speed_ratio = median(&ratios);
    }
    // --- offsets
    let mut offsets = Vec::new();
    let mut try_offset = |what: &str, a_name: String, a: &Series, b_name: String, b: &Series| {
        let (pa, pb) = (a.median_dt().unwrap_or(1.0), b.median_dt().unwrap_or(1.0));
        let step = (0.5 * pa.min(pb)).clamp(1e-3, 0.05);
        let max_lag = (3.0 * pa.max(pb)).clamp(0.5, 5.0);
        // the rates of change of both, smoothed alike (a centred moving mean and a central
        // difference: no phase shift): the timing lives in the turn entries and exits, and a
        // slowly varying mismatch (a scale, slip in a long turn) would move the broad peak
        // of the signals themselves
        let w = (SMOOTH_PERIODS * pa.max(pb)).max(SMOOTH_MIN_S);
        let sa = signal::derivative(&Series::new(a.t.clone(), rest::moving_mean(&a.t, &a.v, w)));
        let sb = signal::derivative(&Series::new(b.t.clone(), rest::moving_mean(&b.t, &b.v, w)));
        let fit = ((FIT_S / step).round() as usize).max(1);
        let found = signal::time_offset_fit(&sa, &sb, max_lag, step, fit);
        let reliable_lag = found
            .filter(|f| f.correlation >= RELIABLE_CORRELATION)
            .map(|f| f.lag_s);
        offsets.push(OffsetReport {
            what: what.to_string(),
            reference: a_name,
            delayed: b_name,
            lag_ms: found.map(|f| f.lag_s * 1e3),
            correlation: found.map(|f| f.correlation),
            reliable: found.is_some_and(|f| f.correlation >= RELIABLE_CORRELATION),
            step_ms: step * 1e3,
            max_lag_ms: max_lag * 1e3,
        });
        reliable_lag
    };
    let imu_name = streams.imu.clone().unwrap_or_default();
    let wheel_name = streams.wheel.clone().unwrap_or_default();
    let gnss_name = streams.gnss.clone().unwrap_or_default();
    let mut yaw_gain = None;
    let mut wheel_yaw_lag = None;
    if let (Some((td, d)), Some(w)) = (wheel, &corrected)
        && wheel_yaw_rate
    {
        let a = Series::new(td.stamps.clone(), d.twist[5].clone());
        let lag = try_offset(
            "yaw rate: gyro against the wheels",
            format!("{wheel_name} twist.angular.z"),
            &a,
            format!("{imu_name} gyro (vertical axis)"),
            w,
        )
        .unwrap_or(0.0);
        wheel_yaw_lag = Some(lag);
        yaw_gain = signal::gain(&a, w, lag, 0.05, 3.0 * w.median_dt().unwrap_or(0.1));
    }
    if let Some(w) = &yaw_rate
        && gnss_rate.len() > 10
    {
        try_offset(
            "yaw rate: gyro against the GNSS course rate",
            format!("{gnss_name} course rate"),
            &gnss_rate,
            format!("{imu_name} gyro (vertical axis)"),
            w,
        );
    }
    if let Some(s) = &speed
        && gnss_speed.len() > 10
    {
        try_offset(
            "speed: wheels against GNSS",
            format!("{gnss_name} speed"),
            &gnss_speed,
            format!("{wheel_name} twist.linear.x"),
            s,
        );
    }
    // --- the vehicle
    let vehicle = vehicle_kind(
        g,
        &streams,
        speed.as_ref(),
        corrected.as_ref(),
        wheel_yaw_rate,
        yaw_gain,
        speed_gap,
    );
    // --- topics
    for td in g.topics.values() {
        let st = signal::interval_stats(&td.stamps);
        let (dm, ds) = td.delay().unwrap_or((0.0, 0.0));
        topics_out.push(TopicReport {
            topic: td.topic.clone(),
            type_name: td.type_name.clone(),
            frame_id: td.frame_id.clone(),
            count: td.stamps.len(),
            intervals: st,
            delay_mean_s: dm,
            delay_std_s: ds,
            fields: fields_by_topic.remove(&td.topic).unwrap_or_default(),
        });
    }
    for (t, (ty, n)) in &g.skipped {
        warnings.push(format!(
            "{t}: {n} messages of type {ty} not read (a type reckon does not know)"
        ));
    }
    let facts = Facts {
        wheel_is_odometry: streams
            .wheel
            .as_ref()
            .and_then(|t| g.topics.get(t))
            .is_some_and(|t| t.type_name == "nav_msgs/msg/Odometry"),
        wheel_vx: informative(&wheel_fields, "twist.linear.x"),
        wheel_vy: informative(&wheel_fields, "twist.linear.y"),
        wheel_vz: informative(&wheel_fields, "twist.linear.z"),
        wheel_yaw_rate,
        wheel_yaw_lag_s: wheel_yaw_lag,
        wheel_period_s: speed_period,
        gyro: gyro_ok,
        accel: accel_ok,
        orientation: orientation_ok,
        gnss_is_fix: streams
            .gnss
            .as_ref()
            .and_then(|t| g.topics.get(t))
            .is_some_and(|t| matches!(t.samples, Samples::Fix(_))),
        mount_from_tf: base_from_imu.is_some(),
        tf_strings: o.tf_strings.clone(),
        base_link: o.base_link.clone(),
        imu_rate_hz: imu
            .and_then(|(td, _)| signal::median_interval(&td.stamps))
            .map(|d| 1.0 / d),
        steering: streams.joint_states.as_ref().is_some_and(|t| {
            matches!(&g.topics[t].samples, Samples::Joints(j) if j.keys().any(|n| n.contains("steer")))
        }),
    };
    let mut report = Report {
        recording: g.path.display().to_string(),
        format: g.format.to_string(),
        records: g.records,
        span_s: g.span_s,
        streams,
        topics: topics_out,
        rests: rests_report,
        imu_mount: mount_report,
        offsets,
        vehicle,
        gnss: gnss_report,
        capabilities: Vec::new(),
        warnings,
        facts,
    };
    report.capabilities = crate::report::capabilities(&report);
    Ok(report)
}

/// The fixes in a local horizontal frame, and the GNSS report without the gate.
fn gnss_part(
    g: &Gathered,
    streams: &Streams,
    warnings: &mut Vec<String>,
) -> (Vec<Fix>, Option<GnssReport>) {
    let Some(td) = streams.gnss.as_ref().and_then(|t| g.topics.get(t)) else {
        return (Vec::new(), None);
    };
    let mut fixes = Vec::new();
    let mut status = BTreeMap::new();
    let mut cov_types = BTreeMap::new();
    let mut sigmas = Vec::new();
    let mut not_converted = 0;
    match &td.samples {
        Samples::Fix(msgs) => {
            let mut stream = reckon_core::geodesy::FixStream::new(
                reckon_core::geodesy::Datum::FirstGoodFix,
                Default::default(),
            )
            .expect("the first-good-fix datum is always valid");
            for (k, m) in msgs.iter().enumerate() {
                let s = match m.status {
                    -1 => "no fix (-1)".to_string(),
                    0 => "fix (0)".to_string(),
                    1 => "SBAS (1)".to_string(),
                    2 => "GBAS / RTK (2)".to_string(),
                    x => format!("{x}"),
                };
                *status.entry(s).or_insert(0usize) += 1;
                let c = match m.position_covariance_type {
                    0 => "unknown (0)".to_string(),
                    1 => "approximated (1)".to_string(),
                    2 => "diagonal known (2)".to_string(),
                    3 => "known (3)".to_string(),
                    x => format!("{x}"),
                };
                *cov_types.entry(c).or_insert(0usize) += 1;
                let Some(e) = stream.push(m) else {
                    not_converted += 1;
                    continue;
                };
                let cv = e.covariance;
                sigmas.push((0.5 * (cv[(0, 0)] + cv[(1, 1)])).sqrt());
                fixes.push(Fix {
                    t: td.stamps[k],
                    p: [e.position.x, e.position.y],
                    cov: [[cv[(0, 0)], cv[(0, 1)]], [cv[(1, 0)], cv[(1, 1)]]],
                });
            }
        }
        Samples::Twist(d) => {
            if let Some((p, v)) = &d.pose {
                *cov_types
                    .entry("odometry pose covariance".to_string())
                    .or_insert(0) += p[0].len();
                for k in 0..p[0].len() {
                    let (vx, vy) = (v[0][k].abs().max(1e-6), v[1][k].abs().max(1e-6));
                    sigmas.push((0.5 * (vx + vy)).sqrt());
                    fixes.push(Fix {
                        t: td.stamps[k],
                        p: [p[0][k], p[1][k]],
                        cov: [[vx, 0.0], [0.0, vy]],
                    });
                }
            }
        }
        _ => {}
    }
    if not_converted > 0 {
        warnings.push(format!(
            "{}: {not_converted} fixes not usable (no fix, not finite, out of range)",
            td.topic
        ));
    }
    let report = GnssReport {
        topic: td.topic.clone(),
        type_name: td.type_name.clone(),
        fixes: td.stamps.len(),
        usable: fixes.len(),
        status,
        covariance_type: cov_types,
        median_sigma_m: median(&sigmas),
        gate: None::<GateResult>,
        wheel_speed_ratio: None,
    };
    (fixes, Some(report))
}

/// The vehicle kind the data shows.
fn vehicle_kind(
    g: &Gathered,
    streams: &Streams,
    speed: Option<&Series>,
    yaw_rate: Option<&Series>,
    wheel_yaw_rate: bool,
    yaw_gain: Option<f64>,
    gap: f64,
) -> VehicleReport {
    if let Some(Samples::Joints(j)) = streams.joint_states.as_ref().map(|t| &g.topics[t].samples) {
        let steer = j.keys().any(|n| n.contains("steer"));
        let wheels = j.keys().filter(|n| n.contains("wheel")).count();
        if steer {
            return VehicleReport {
                kind: "ackermann".into(),
                eskf_vehicle: VehicleKind::Ackermann,
                speed_only_bus: false,
                why: format!("joint states carry a steering joint and {wheels} wheel joints"),
                min_turn_radius_m: None,
                spot_turn_s: None,
                yaw_rate_gain: None,
            };
        }
        if wheels >= 2 {
            let (k, e) = if wheels >= 4 {
                ("skid-steer", VehicleKind::SkidSteer)
            } else {
                ("differential", VehicleKind::Differential)
            };
            return VehicleReport {
                kind: k.into(),
                eskf_vehicle: e,
                speed_only_bus: false,
                why: format!("joint states carry {wheels} wheel joints and no steering joint"),
                min_turn_radius_m: None,
                spot_turn_s: None,
                yaw_rate_gain: None,
            };
        }
    }
    let (Some(s), Some(w)) = (speed, yaw_rate) else {
        return VehicleReport {
            kind: "unknown".into(),
            eskf_vehicle: VehicleKind::Ackermann,
            speed_only_bus: false,
            why: "no speed and gyro to tell".into(),
            min_turn_radius_m: None,
            spot_turn_s: None,
            yaw_rate_gain: None,
        };
    };
    // turning on the spot: |ω| > 0.3 rad/s while the speed reads below 0.05 m/s
    let mut spot = 0.0;
    let mut curv = Vec::new();
    for k in 1..w.len() {
        let dt = (w.t[k] - w.t[k - 1]).min(0.5);
        let Some(v) = s.at(w.t[k], gap) else { continue };
        if v.abs() < 0.05 && w.v[k].abs() > 0.3 {
            spot += dt;
        }
        if v.abs() > 1.0 {
            curv.push((w.v[k] / v).abs());
        }
    }
    curv.sort_by(f64::total_cmp);
    let p99 = (!curv.is_empty()).then(|| curv[((curv.len() - 1) as f64 * 0.99) as usize]);
    let radius = p99.map(|c| 1.0 / c.max(1e-6));
    let bus = !wheel_yaw_rate;
    let skids = yaw_gain.is_some_and(|k| !(1.0 / SKID_GAIN..=SKID_GAIN).contains(&k));
    let (kind, e, why) = if skids {
        (
            "skid-steer (or a wrong track in the odometry)",
            VehicleKind::SkidSteer,
            format!(
                "the gyro turns {:.2} × the wheel yaw rate: the wheels' yaw rate is not the body's",
                yaw_gain.unwrap_or(1.0)
            ),
        )
    } else if spot > 2.0 || radius.is_some_and(|r| r < 1.5) {
        (
            "differential or skid-steer",
            VehicleKind::SkidSteer,
            format!(
                "turns on the spot for {spot:.1} s (gyro above 0.3 rad/s at zero speed); tightest turn radius {}",
                radius.map_or("?".into(), |r| format!("{r:.1} m"))
            ),
        )
    } else {
        (
            "car-like motion (ackermann assumed)",
            VehicleKind::Ackermann,
            format!(
                "never turns on the spot; 99th-percentile turn radius {} above 1 m/s{}",
                radius.map_or("?".into(), |r| format!("{r:.1} m")),
                yaw_gain.map_or(String::new(), |k| format!(
                    "; the gyro turns {k:.2} × the wheel yaw rate"
                ))
            ),
        )
    };
    let kind = if bus {
        format!("{kind}, speed-only bus")
    } else {
        kind.to_string()
    };
    VehicleReport {
        kind,
        eskf_vehicle: e,
        speed_only_bus: bus,
        why: if bus {
            format!("{why}; the wheel topic carries the speed but no yaw rate")
        } else {
            why
        },
        min_turn_radius_m: radius,
        spot_turn_s: Some(spot),
        yaw_rate_gain: yaw_gain,
    }
}
