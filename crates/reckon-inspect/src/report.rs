//! The report `reckon inspect` prints (text) or writes (`--json`), and the list of what each
//! filter can and cannot estimate from the recording.

use crate::fields::{FieldInfo, fmt_num};
use crate::gnss::GateResult;
use crate::rest::{Rest, RestParams};
use crate::signal::IntervalStats;
use reckon_filter::eskf::VehicleKind;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write;

/// The topics the analysis uses.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Streams {
    /// Wheel odometry / vehicle-bus twist (the speed).
    pub wheel: Option<String>,
    pub imu: Option<String>,
    pub gnss: Option<String>,
    pub joint_states: Option<String>,
}

/// One topic.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopicReport {
    pub topic: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub frame_id: String,
    pub count: usize,
    /// Rate, jitter and gaps of the header stamps.
    pub intervals: Option<IntervalStats>,
    /// Mean and σ of log time − header stamp (s): how late the messages were recorded.
    pub delay_mean_s: f64,
    pub delay_std_s: f64,
    pub fields: Vec<FieldInfo>,
}

/// The rests found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RestReport {
    pub speed_topic: String,
    pub params: RestParams,
    /// The gyro's white-noise σ per sample at zero speed (rad/s).
    pub gyro_sigma_per_sample: f64,
    pub count: usize,
    pub total_s: f64,
    /// The rest the recording starts with, if it does.
    pub initial: Option<Rest>,
    pub intervals: Vec<Rest>,
}

/// The IMU mount as the accelerometer sees it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MountReport {
    pub imu_frame: String,
    /// Where gravity was averaged.
    pub source: String,
    pub samples: usize,
    pub accel_norm_mps2: f64,
    pub gravity_roll_deg: f64,
    pub gravity_pitch_deg: f64,
    /// The base_link → IMU rotation of `/tf_static` / `--tf` (roll, pitch, yaw).
    pub tf_rpy_deg: Option<[f64; 3]>,
    /// The angle between the measured gravity and the one that rotation predicts.
    pub mismatch_deg: Option<f64>,
    /// Whether that angle is within 2°.
    pub agrees: Option<bool>,
    /// The yaw of the mount from the forward/lateral acceleration while driving.
    pub yaw_from_accel_deg: Option<f64>,
    pub yaw_pairs: usize,
    pub yaw_mismatch_deg: Option<f64>,
    pub verdict: String,
    /// Measured roll, pitch, yaw (rad; yaw 0 when not measured).
    #[serde(skip)]
    pub rpy: [f64; 3],
}

/// One stream-to-stream time offset.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OffsetReport {
    pub what: String,
    pub reference: String,
    /// The stream whose stamps are late by `lag_ms` against the reference.
    pub delayed: String,
    pub lag_ms: Option<f64>,
    pub correlation: Option<f64>,
    /// Peak correlation ≥ 0.3 (of the smoothed rates of change of the two signals).
    pub reliable: bool,
    pub step_ms: f64,
    pub max_lag_ms: f64,
}

/// The vehicle kind.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VehicleReport {
    pub kind: String,
    pub why: String,
    /// The ESKF's `vehicle` for it.
    pub eskf_vehicle: VehicleKind,
    /// The wheel topic gives a speed but no yaw rate.
    pub speed_only_bus: bool,
    pub min_turn_radius_m: Option<f64>,
    pub spot_turn_s: Option<f64>,
    /// Gyro yaw rate / wheel yaw rate (least squares, at the measured lag).
    pub yaw_rate_gain: Option<f64>,
}

/// GNSS quality.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GnssReport {
    pub topic: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub fixes: usize,
    pub usable: usize,
    pub status: BTreeMap<String, usize>,
    pub covariance_type: BTreeMap<String, usize>,
    /// Median horizontal σ the fixes claim (m).
    pub median_sigma_m: Option<f64>,
    /// Fixes against the dead-reckoned odometry.
    pub gate: Option<GateResult>,
    /// Median wheel speed / GNSS speed above 3 m/s (1 − this = how much the wheels read low).
    pub wheel_speed_ratio: Option<f64>,
}

/// Something a filter can or cannot estimate from this recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Capability {
    pub what: String,
    /// `eskf`, `ekf, ukf` or `all`.
    pub filters: String,
    pub possible: bool,
    pub why: String,
}

/// What the emitted files need beyond the report.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Facts {
    pub wheel_is_odometry: bool,
    pub wheel_vx: bool,
    pub wheel_vy: bool,
    pub wheel_vz: bool,
    pub wheel_yaw_rate: bool,
    /// How late the gyro is against the wheel yaw rate (s; negative: the wheels are late).
    pub wheel_yaw_lag_s: Option<f64>,
    pub wheel_period_s: Option<f64>,
    pub gyro: bool,
    pub accel: bool,
    pub orientation: bool,
    pub gnss_is_fix: bool,
    pub mount_from_tf: bool,
    pub tf_strings: Vec<String>,
    pub base_link: String,
    pub imu_rate_hz: Option<f64>,
    pub steering: bool,
}

/// Everything `inspect` found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    pub recording: String,
    pub format: String,
    pub records: u64,
    pub span_s: f64,
    pub streams: Streams,
    pub topics: Vec<TopicReport>,
    pub rests: Option<RestReport>,
    pub imu_mount: Option<MountReport>,
    pub offsets: Vec<OffsetReport>,
    pub vehicle: VehicleReport,
    pub gnss: Option<GnssReport>,
    pub capabilities: Vec<Capability>,
    pub warnings: Vec<String>,
    #[serde(skip)]
    pub facts: Facts,
}

fn cap(what: &str, filters: &str, possible: bool, why: String) -> Capability {
    Capability {
        what: what.into(),
        filters: filters.into(),
        possible,
        why,
    }
}

/// What each filter can and cannot estimate, from the report's findings.
pub fn capabilities(r: &Report) -> Vec<Capability> {
    let f = &r.facts;
    let gnss = r.gnss.as_ref().is_some_and(|g| g.usable >= 10);
    let initial = r.rests.as_ref().and_then(|x| x.initial.as_ref());
    let later = r
        .rests
        .as_ref()
        .map_or(0, |x| x.count - usize::from(x.initial.is_some()));
    let mut c = Vec::new();
    c.push(cap(
        "heading from the gyro",
        "all",
        f.gyro,
        if f.gyro {
            "the IMU measures the yaw rate".into()
        } else {
            "no IMU angular velocity".into()
        },
    ));
    c.push(cap(
        "speed",
        "all",
        f.wheel_vx,
        if f.wheel_vx {
            format!(
                "{} twist.linear.x",
                r.streams.wheel.as_deref().unwrap_or("")
            )
        } else {
            "no wheel speed".into()
        },
    ));
    let bias_why = match initial {
        Some(i) => format!(
            "{:.1} s of initial rest: bias {} rad/s, σ {} rad/s per sample",
            i.duration_s,
            fmt_num(i.yaw_rate_bias),
            fmt_num(i.yaw_rate_sigma)
        ),
        None => "the recording does not start at rest".into(),
    };
    c.push(cap(
        "gyro bias from the initial rest",
        "eskf",
        initial.is_some() && f.gyro,
        bias_why.clone(),
    ));
    c.push(cap(
        "gyro bias",
        "ekf, ukf",
        false,
        match initial {
            Some(i) => format!(
                "the robot_localization filters have no bias state: {} rad/s integrates to {:.1}° of heading per hour",
                fmt_num(i.yaw_rate_bias),
                (i.yaw_rate_bias * 3600.0).to_degrees()
            ),
            None => "the robot_localization filters have no bias state".into(),
        },
    ));
    c.push(cap(
        "gyro bias at later stops (zero-rate updates)",
        "eskf",
        later > 0 && f.gyro,
        format!("{later} rests after the start (speed 0 and a quiet gyro)"),
    ));
    c.push(cap(
        "gyro z scale",
        "eskf",
        f.gyro && (f.wheel_yaw_rate || gnss),
        if f.wheel_yaw_rate || gnss {
            format!(
                "a yaw reference: {}",
                [
                    f.wheel_yaw_rate.then_some("the wheel yaw rate"),
                    gnss.then_some("the GNSS course")
                ]
                .into_iter()
                .flatten()
                .collect::<Vec<_>>()
                .join(" and ")
            )
        } else {
            "needs a yaw reference (a measured wheel yaw rate or GNSS): frozen".into()
        },
    ));
    c.push(cap(
        "wheel (speed) scale",
        "eskf",
        gnss && f.wheel_vx,
        if gnss {
            match r.gnss.as_ref().and_then(|g| g.wheel_speed_ratio) {
                Some(k) => format!(
                    "GNSS measures distance: the wheels read {:.2} % {} against the GNSS speed",
                    (1.0 - k).abs() * 100.0,
                    if k < 1.0 { "low" } else { "high" }
                ),
                None => "GNSS measures distance".into(),
            }
        } else {
            "needs GNSS (nothing else measures distance): frozen".into()
        },
    ));
    c.push(cap(
        "track width",
        "eskf",
        f.wheel_yaw_rate && f.gyro,
        if f.wheel_yaw_rate {
            "the wheel yaw rate against the gyro".into()
        } else {
            "needs a measured wheel yaw rate: frozen".into()
        },
    ));
    c.push(cap(
        "steering offset and gain",
        "eskf",
        f.steering,
        if f.steering {
            "joint states carry the steering angle".into()
        } else {
            "no steering angle in the recording: frozen".into()
        },
    ));
    c.push(cap(
        "tyre sideslip",
        "eskf",
        gnss && r.vehicle.eskf_vehicle == VehicleKind::Ackermann,
        if gnss {
            "GNSS sees the lateral drift".into()
        } else {
            "needs GNSS: frozen".into()
        },
    ));
    c.push(cap(
        "inertial propagation and accelerometer bias",
        "eskf",
        f.accel && initial.is_some(),
        if f.accel {
            "the accelerometer is measured; planar propagation (speed × gyro) is the robust choice for a wheeled vehicle".into()
        } else {
            "no accelerometer".into()
        },
    ));
    c.push(cap(
        "roll and pitch from the IMU orientation",
        "all",
        f.orientation,
        if f.orientation {
            "the IMU publishes an orientation".into()
        } else {
            "the IMU publishes no orientation".into()
        },
    ));
    c.push(cap(
        "absolute position and heading",
        "all (rl: through navsat_transform)",
        gnss,
        if gnss {
            format!(
                "{} usable GNSS fixes",
                r.gnss.as_ref().map_or(0, |g| g.usable)
            )
        } else {
            "no GNSS: position and heading are relative to the start".into()
        },
    ));
    if let Some(m) = &r.imu_mount {
        c.push(cap(
            "IMU mount roll and pitch",
            "all",
            true,
            m.verdict.clone(),
        ));
        c.push(cap(
            "IMU mount yaw",
            "all",
            m.yaw_from_accel_deg.is_some() || m.tf_rpy_deg.is_some(),
            match (m.yaw_from_accel_deg, m.tf_rpy_deg) {
                (Some(y), Some(t)) => format!(
                    "{y:.1}° from the acceleration while driving, {:.1}° in the transform",
                    t[2]
                ),
                (Some(y), None) => format!("{y:.1}° from the acceleration while driving"),
                (None, Some(t)) => format!("{:.1}° in the transform (not measurable here)", t[2]),
                (None, None) => "not measurable and not given".into(),
            },
        ));
    }
    c
}

impl Report {
    /// The report as text.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} ({}): {} records over {:.1} s",
            self.recording, self.format, self.records, self.span_s
        );
        let _ = writeln!(s, "\nTopics");
        for t in &self.topics {
            let _ = write!(s, "  {} [{}] {} messages", t.topic, t.type_name, t.count);
            if let Some(i) = &t.intervals {
                let jitter_ms = i.jitter_s * 1e3;
                let _ = write!(
                    s,
                    ", {} Hz, jitter {} ms",
                    fmt_num(i.rate_hz),
                    if jitter_ms < 1e-6 {
                        "0".into()
                    } else {
                        fmt_num(jitter_ms)
                    }
                );
                if i.gap_count > 0 {
                    let longest = i.gaps.iter().map(|g| g.length_s).fold(0.0, f64::max);
                    let _ = write!(
                        s,
                        ", {} gaps (longest listed {:.2} s)",
                        i.gap_count, longest
                    );
                }
                if i.non_increasing > 0 {
                    let _ = write!(s, ", {} stamps not increasing", i.non_increasing);
                }
            }
            if t.delay_std_s > 0.0 || t.delay_mean_s.abs() > 1e-3 {
                let _ = write!(
                    s,
                    ", recorded {} ms after its stamp (σ {} ms)",
                    fmt_num(t.delay_mean_s * 1e3),
                    fmt_num(t.delay_std_s * 1e3)
                );
            }
            let _ = writeln!(s);
            for f in &t.fields {
                let _ = writeln!(
                    s,
                    "    {} {}: {}",
                    if f.informative { "+" } else { "-" },
                    f.field,
                    f.detail
                );
            }
        }
        let st = &self.streams;
        let _ = writeln!(
            s,
            "\nStreams used: wheels {}, IMU {}, GNSS {}",
            st.wheel.as_deref().unwrap_or("none"),
            st.imu.as_deref().unwrap_or("none"),
            st.gnss.as_deref().unwrap_or("none")
        );
        let _ = writeln!(s, "\nVehicle: {} ({})", self.vehicle.kind, self.vehicle.why);
        let _ = writeln!(s, "\nRests (speed 0 and a quiet gyro)");
        match &self.rests {
            None => {
                let _ = writeln!(s, "  not determined: needs a speed and a gyro");
            }
            Some(r) => {
                let _ = writeln!(
                    s,
                    "  {} rests, {:.1} s in all (hold-off {:.2} s, quiet band {} rad/s)",
                    r.count,
                    r.total_s,
                    r.params.holdoff_s,
                    fmt_num(r.params.quiet_rate)
                );
                for (k, i) in r.intervals.iter().enumerate() {
                    if k >= 15 {
                        let _ = writeln!(s, "  … {} more", r.intervals.len() - k);
                        break;
                    }
                    let _ = writeln!(
                        s,
                        "  {:>9.2} … {:>9.2} s ({:.1} s){}: gyro bias {} rad/s, σ {} rad/s",
                        i.start_s,
                        i.end_s,
                        i.duration_s,
                        if r.initial.as_ref() == Some(i) {
                            " initial"
                        } else {
                            ""
                        },
                        fmt_num(i.yaw_rate_bias),
                        fmt_num(i.yaw_rate_sigma)
                    );
                }
            }
        }
        let _ = writeln!(s, "\nIMU mount");
        match &self.imu_mount {
            None => {
                let _ = writeln!(s, "  not determined: no accelerometer");
            }
            Some(m) => {
                let _ = writeln!(
                    s,
                    "  gravity over {} ({} samples, |f| = {:.3} m/s²): roll {:.2}°, pitch {:.2}°",
                    m.source, m.samples, m.accel_norm_mps2, m.gravity_roll_deg, m.gravity_pitch_deg
                );
                if let Some(t) = m.tf_rpy_deg {
                    let _ = writeln!(
                        s,
                        "  transform base_link → {}: roll {:.2}°, pitch {:.2}°, yaw {:.2}°",
                        m.imu_frame, t[0], t[1], t[2]
                    );
                }
                if let Some(y) = m.yaw_from_accel_deg {
                    let _ = writeln!(
                        s,
                        "  yaw from {} acceleration intervals: {:.1}°{}",
                        m.yaw_pairs,
                        y,
                        m.yaw_mismatch_deg
                            .map_or(String::new(), |d| format!(" ({d:.1}° from the transform)"))
                    );
                }
                let _ = writeln!(s, "  {}", m.verdict);
            }
        }
        let _ = writeln!(s, "\nTime offsets (cross-correlation)");
        if self.offsets.is_empty() {
            let _ = writeln!(s, "  none measurable");
        }
        for o in &self.offsets {
            match (o.lag_ms, o.correlation) {
                (Some(l), Some(c)) => {
                    let _ = writeln!(
                        s,
                        "  {}: {} lags {} by {:.1} ms (correlation {:.2}{})",
                        o.what,
                        o.delayed,
                        o.reference,
                        l,
                        c,
                        if o.reliable { "" } else { ", not reliable" }
                    );
                }
                _ => {
                    let _ = writeln!(s, "  {}: no peak within ±{:.0} ms", o.what, o.max_lag_ms);
                }
            }
        }
        let _ = writeln!(s, "\nGNSS");
        match &self.gnss {
            None => {
                let _ = writeln!(s, "  none");
            }
            Some(g) => {
                let _ = writeln!(
                    s,
                    "  {} [{}]: {} fixes, {} usable; status {:?}; covariance {:?}; median σ {}",
                    g.topic,
                    g.type_name,
                    g.fixes,
                    g.usable,
                    g.status,
                    g.covariance_type,
                    g.median_sigma_m
                        .map_or("?".into(), |v| format!("{} m", fmt_num(v)))
                );
                if let Some(k) = g.wheel_speed_ratio {
                    let _ = writeln!(
                        s,
                        "  the wheel speed reads {:.2} % {} against the GNSS speed",
                        (1.0 - k).abs() * 100.0,
                        if k < 1.0 { "low" } else { "high" }
                    );
                }
                if let Some(x) = &g.gate {
                    let _ = writeln!(
                        s,
                        "  against the dead-reckoned odometry (χ² gate {:.1}): {} checked, {} outliers{}, {} re-acquisitions, {} before the heading was known; median NIS {}",
                        x.gate_chi2,
                        x.checked,
                        x.outliers,
                        x.max_outlier_m
                            .map_or(String::new(), |m| format!(" (largest {m:.1} m)")),
                        x.reacquired,
                        x.before_alignment,
                        x.median_nis.map_or("?".into(), fmt_num)
                    );
                }
            }
        }
        let _ = writeln!(s, "\nWhat the filters can estimate from this recording");
        for c in &self.capabilities {
            let _ = writeln!(
                s,
                "  {} {} [{}]: {}",
                if c.possible { "yes" } else { "no " },
                c.what,
                c.filters,
                c.why
            );
        }
        if !self.warnings.is_empty() {
            let _ = writeln!(s, "\nWarnings");
            for w in &self.warnings {
                let _ = writeln!(s, "  {w}");
            }
        }
        s
    }
}
