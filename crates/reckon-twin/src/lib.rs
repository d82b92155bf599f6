//! reckon-twin: a simulated twin of a real drive.
//!
//! From one read recording ([`reckon_inspect::gather`]) and its `inspect` report, plus a
//! reference trajectory when there is one, [`build`] estimates what the simulator needs to
//! drive the same route with the same sensors, and writes it as a scenario TOML that
//! `reckon simulate`, `study` and `advise` run:
//! - [`route`]: the route (from the reference, else the GNSS fixes), its stops and speed
//!   profile, and the distance of a driven path from it;
//! - [`sensors`]: gyro noise density, bias and bias instability from the rests (Allan
//!   deviation where a rest is long enough), the speed's scale error, noise and quantisation,
//!   the GNSS noise, outlier bursts and gaps.
//!
//! Every estimated number comes with its uncertainty and its source; what the recording
//! cannot give falls back to a named default and is listed ([`Twin::defaults`]). No I/O here.

pub mod route;
pub mod sensors;

use reckon_inspect::Report;
use reckon_inspect::gather::{Gathered, Samples};
use reckon_inspect::signal::Series;
use route::Track;
use serde::Serialize;
use std::fmt::Write;

/// The period of the GNSS outages a twin is written with, s (`reckon twin --check`'s default
/// `--outages every=300,length=120`).
pub const OUTAGE_EVERY_S: f64 = 300.0;
/// The length of each of those outages, s.
pub const OUTAGE_LENGTH_S: f64 = 120.0;

/// The GNSS outages a twin is written with, for `study` and `advise` to dead-reckon through:
/// the windows `k·P … k·P + L` (k ≥ 1, P = [`OUTAGE_EVERY_S`], L = [`OUTAGE_LENGTH_S`]) that
/// start before the drive's end `duration_s`, as `reckon twin --check` times its windows,
/// without those that start before the initial rest ends at `rest_end_s` (dead reckoning a
/// vehicle that stands says nothing of its sensors) or that overlap one of the recording's
/// own `gaps` (already an outage).
pub fn experiment_outages(
    duration_s: f64,
    rest_end_s: f64,
    gaps: &[(f64, f64)],
) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut k = 1.0;
    while k * OUTAGE_EVERY_S < duration_s && out.len() < reckon_core::limits::MAX_LIST {
        let w = (k * OUTAGE_EVERY_S, k * OUTAGE_EVERY_S + OUTAGE_LENGTH_S);
        k += 1.0;
        if w.0 < rest_end_s || gaps.iter().any(|g| g.0 < w.1 && w.0 < g.1) {
            continue;
        }
        out.push(w);
    }
    out
}

/// Why no twin could be built.
#[derive(Debug, thiserror::Error)]
pub enum TwinError {
    #[error("the recording has no IMU angular velocity: a twin needs the gyro")]
    NoImu,
    #[error("the recording has no speed (wheel odometry or vehicle-bus twist)")]
    NoSpeed,
    #[error(
        "no route: the reference and the GNSS fixes give fewer than three positions while \
         moving (give --truth FILE or --truth-topic)"
    )]
    NoRoute,
    #[error("the twin scenario does not validate (a bug): {0}")]
    Invalid(String),
}

/// One estimated number: the scenario key it sets, the value, its uncertainty (1σ, same
/// unit; `None` when not quantified) and where it came from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimate {
    pub key: String,
    pub value: f64,
    pub uncertainty: Option<f64>,
    pub source: String,
}

/// A key left at a named default, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Default {
    pub key: String,
    pub value: String,
    pub why: String,
}

/// The twin.
#[derive(Debug, Clone, Serialize)]
pub struct Twin {
    /// The scenario TOML (commented).
    #[serde(skip)]
    pub toml: String,
    /// The drive's start pose in the route source's frame: the twin's world is the frame of
    /// this pose (a source point `p` is `R(−yaw0)·(p − (x0, y0))` there).
    pub start_frame: StartFrame,
    pub route_source: String,
    pub waypoints: usize,
    pub stops: usize,
    pub route_length_m: f64,
    pub duration_s: f64,
    pub estimates: Vec<Estimate>,
    pub defaults: Vec<Default>,
    pub gnss: Option<sensors::GnssFit>,
    /// The σ the fixes report against their error, when it varies.
    pub gnss_reported_sigma: Option<sensors::ReportedSigmaFit>,
    /// The reference track (s from the recording's start), for checks.
    #[serde(skip)]
    pub reference: Option<Track>,
}

impl Twin {
    /// The estimate of `key`.
    pub fn get(&self, key: &str) -> Option<&Estimate> {
        self.estimates.iter().find(|e| e.key == key)
    }

    /// The JSON beside the TOML.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }
}

/// A pose `[x0, y0, yaw0]` (m, m, rad) in the route source's frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StartFrame {
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
}

impl StartFrame {
    /// A point of the source's frame in the twin's.
    pub fn to_twin(&self, p: [f64; 2]) -> [f64; 2] {
        route::in_frame(
            &Track {
                t: vec![0.0],
                xy: vec![p],
                yaw: Vec::new(),
            },
            [self.x_m, self.y_m, self.yaw_rad],
        )
        .xy[0]
    }
}

/// What [`build`] is given besides the recording.
#[derive(Debug, Clone, std::default::Default)]
pub struct TwinInput {
    /// The reference (s from the recording's first record, m in its own frame).
    pub reference: Option<Track>,
    /// Where it came from (a file or a topic).
    pub reference_name: String,
    /// The recording's name, for the scenario's description.
    pub recording_name: String,
    /// The `--tf` transforms.
    pub tfs: Vec<reckon_core::msg::TransformStamped>,
}

fn est(key: &str, value: f64, unc: Option<f64>, source: impl Into<String>) -> Estimate {
    Estimate {
        key: key.into(),
        value,
        uncertainty: unc,
        source: source.into(),
    }
}

fn dflt(key: &str, value: impl std::fmt::Display, why: &str) -> Default {
    Default {
        key: key.into(),
        value: value.to_string(),
        why: why.into(),
    }
}

/// The fixes of the GNSS topic as local positions (s, m): NavSatFix in ENU about the first
/// good fix, Odometry / pose positions as given.
fn gnss_track(g: &Gathered, topic: &str) -> Option<Track> {
    gnss_track_sigma(g, topic).map(|x| x.0)
}

/// [`gnss_track`] with the σ each fix reports on its x and y axes, of its covariance (m; NaN
/// where the receiver gave none: a NavSatFix of covariance type UNKNOWN).
fn gnss_track_sigma(g: &Gathered, topic: &str) -> Option<(Track, Vec<[f64; 2]>)> {
    let td = g.topics.get(topic)?;
    let mut tr = Track::default();
    let mut sigma = Vec::new();
    match &td.samples {
        Samples::Fix(fixes) => {
            let mut s = reckon_core::geodesy::FixStream::new(
                reckon_core::geodesy::Datum::FirstGoodFix,
                reckon_core::geodesy::FixOptions::default(),
            )
            .ok()?;
            for (t, f) in td.stamps.iter().zip(fixes) {
                if let Some(e) = s.push(f) {
                    tr.t.push(*t);
                    tr.xy.push([e.position.x, e.position.y]);
                    let known = e.covariance_source
                        != reckon_core::geodesy::FixCovarianceSource::UnknownDefault;
                    let var = [e.covariance[(0, 0)], e.covariance[(1, 1)]];
                    sigma.push(if known {
                        var.map(f64::sqrt)
                    } else {
                        [f64::NAN; 2]
                    });
                }
            }
        }
        Samples::Twist(d) => {
            let (p, var) = d.pose.as_ref()?;
            for (k, t) in td.stamps.iter().enumerate() {
                tr.t.push(*t);
                tr.xy.push([p[0][k], p[1][k]]);
                sigma.push([var[0][k].sqrt(), var[1][k].sqrt()]);
            }
        }
        _ => return None,
    }
    (tr.t.len() >= 3).then_some((tr, sigma))
}

/// A track of a topic that carries poses (Odometry or fixes), for `--truth-topic`.
pub fn topic_track(g: &Gathered, topic: &str) -> Option<Track> {
    gnss_track(g, topic)
}

fn nearest_profile(density: f64) -> &'static str {
    ["cheap", "industrial", "tactical"]
        .into_iter()
        .min_by(|a, b| {
            let d = |n: &str| {
                reckon_sim::imu::ImuSpec::profile(n).map_or(f64::INFINITY, |s| {
                    (s.gyro.noise_density / density).ln().abs()
                })
            };
            d(a).total_cmp(&d(b))
        })
        .unwrap_or("industrial")
}

/// Rounds to 9 significant digits (a median interval of 0.0999999999 s is 10 Hz).
fn round9(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let e = 10f64.powi(8 - x.abs().log10().floor() as i32);
    (x * e).round() / e
}

fn rate_of(r: &Report, topic: &str) -> Option<(f64, f64, f64)> {
    let t = r.topics.iter().find(|t| t.topic == topic)?;
    let i = t.intervals.as_ref()?;
    // a latency below a microsecond is a clock's rounding
    let lat = t.delay_mean_s.max(0.0);
    Some((
        round9(i.rate_hz),
        i.jitter_s,
        if lat < 1e-6 { 0.0 } else { lat },
    ))
}

/// The estimates of the fixes' error correlation (moving and at rest) and of the outlier
/// bursts, and the correlation keys of `[gnss]`.
fn gnss_correlations(e: &mut Vec<Estimate>, toml: &mut String, f: &sensors::GnssFit) {
    gnss_error_correlations(e, toml, f);
    gnss_bursts(e, f);
}

/// The correlation time of a Gauss–Markov step taken once per change of the receiver's
/// solution, one fix period `1 / rate` apart, from the correlation `rho` across a change:
/// `−Δt / ln ρ`; at most 0: independent (a hundredth of a period), at least 0.9999: that.
fn per_change_tc(rho: f64, rate: f64) -> f64 {
    if rho <= 0.0 {
        0.01 / rate
    } else {
        -1.0 / (rate * rho.min(0.9999).ln())
    }
}

/// The error correlation keys of `[gnss]` (moving and at rest).
fn gnss_error_correlations(e: &mut Vec<Estimate>, toml: &mut String, f: &sensors::GnssFit) {
    if let (Some(tc), Some(rho)) = (f.correlation_s, f.lag1_correlation) {
        e.push(est(
            "gnss.correlation_s",
            tc,
            None,
            format!(
                "−Δt / ln ρ of the inlier errors' correlation {rho:.3} from one fix \
                 to the next{}",
                if f.rest_correlation_s.is_some() {
                    " while moving"
                } else {
                    ""
                }
            ),
        ));
        let _ = writeln!(
            toml,
            "correlation_s = {tc:.3}  # the inlier errors' correlation from one fix to the next is {rho:.3}: they vary slowly, as a receiver's do"
        );
    }
    if let (Some(tc), Some(rho), Some(step)) =
        (f.rest_correlation_s, f.rest_lag1_correlation, f.rest_step_m)
    {
        let src = format!(
            "−Δt / ln ρ at rest, ρ = 1 − step² / (2σ²): the error changes by \
             {step:.3} m per axis from one fix to the next over {} pairs of fixes \
             while the reference stands (ρ = {rho:.4})",
            f.rest_pairs
        );
        e.push(est("gnss.rest_correlation_s", tc, None, src.clone()));
        let _ = writeln!(toml, "rest_correlation_s = {tc:.3}  # {src}");
    }
}

/// The estimates of the outlier bursts.
fn gnss_bursts(e: &mut Vec<Estimate>, f: &sensors::GnssFit) {
    if f.bursts > 0 {
        e.push(est(
            "gnss.outliers.burst_probability",
            f.burst_probability,
            None,
            format!("{} bursts of outliers over the clean fixes", f.bursts),
        ));
        e.push(est(
            "gnss.outliers.burst_length_s",
            f.mean_burst_s,
            None,
            "mean length of the bursts",
        ));
        e.push(est(
            "gnss.outliers.sigma_m",
            f.outlier_sigma_m,
            None,
            "per-axis RMS of the outliers' extra error",
        ));
    }
}

fn show_corr(r: Option<f64>) -> String {
    r.map_or_else(|| "unknown".into(), |r| format!("{r:.3}"))
}

/// Builds the twin of a gathered recording with its report.
pub fn build(g: &Gathered, report: &Report, input: &TwinInput) -> Result<Twin, TwinError> {
    let mut e: Vec<Estimate> = Vec::new();
    let mut d: Vec<Default> = Vec::new();
    let imu_topic = report.streams.imu.clone().ok_or(TwinError::NoImu)?;
    let wheel_topic = report.streams.wheel.clone().ok_or(TwinError::NoSpeed)?;
    let imu_td = g.topics.get(&imu_topic).ok_or(TwinError::NoImu)?;
    let Samples::Imu(imu) = &imu_td.samples else {
        return Err(TwinError::NoImu);
    };
    let wheel_td = g.topics.get(&wheel_topic).ok_or(TwinError::NoSpeed)?;
    let Samples::Twist(wheel) = &wheel_td.samples else {
        return Err(TwinError::NoSpeed);
    };
    let speed = Series::new(wheel_td.stamps.clone(), wheel.twist[0].clone());
    // --- the route
    let gnss_topic = report.streams.gnss.clone();
    let (gnss_tr, gnss_sigma) = match gnss_topic.as_deref().and_then(|t| gnss_track_sigma(g, t)) {
        Some((tr, s)) => (Some(tr), s),
        None => (None, Vec::new()),
    };
    let (route_src, tr) = match (&input.reference, &gnss_tr) {
        (Some(r), _) => (format!("the reference {}", input.reference_name), r.clone()),
        (None, Some(gt)) => (
            format!("the GNSS fixes {}", gnss_topic.clone().unwrap_or_default()),
            gt.clone(),
        ),
        (None, None) => return Err(TwinError::NoRoute),
    };
    // the simulator's world is the drive's start frame (REP-105 odom: the vehicle starts at the
    // origin facing +x), the frame every filter starts in and `study` scores against; the
    // route is the source's track moved into it
    let frame = route::start_frame(&tr);
    let framed = route::in_frame(&tr, frame);
    let max_gap = 3.0 * speed.median_dt().unwrap_or(1.0);
    let own = route::speeds(&framed);
    let (v, speed_note) =
        match route::measured_speeds_if_noisy(&framed, &own, &|t| speed.at(t, max_gap)) {
            Some((v, rms)) => (
                v,
                format!(
                    "; the speeds and stops from {wheel_topic}'s measured speed (the track's own \
                     differ from it by {rms:.2} m/s RMS while moving)"
                ),
            ),
            None => (own, String::new()),
        };
    let rt = route::route_at_speeds(&framed, &v).ok_or(TwinError::NoRoute)?;
    // --- IMU: rate, latency, mount, gyro at rest
    let (imu_rate, imu_jitter, imu_lat) = rate_of(report, &imu_topic).unwrap_or((100.0, 0.0, 0.0));
    e.push(est(
        "imu.rate_hz",
        imu_rate,
        Some(0.0),
        format!("{imu_topic}: 1 / median stamp interval (jitter σ {imu_jitter:.2e} s)"),
    ));
    e.push(est(
        "imu.latency_s",
        imu_lat,
        None,
        format!("{imu_topic}: mean log time − header stamp"),
    ));
    let mut graph = reckon_filter::frames::FrameGraph::new();
    for t in g.transforms.iter().chain(&input.tfs) {
        let _ = graph.insert(t);
    }
    let mount = graph.lookup("base_link", &imu_td.frame_id);
    let (mount_rpy, lever) = match mount {
        Some(iso) => {
            let rpy = reckon_core::rotation::rpy_from_quat(&iso.rotation);
            (
                [rpy.x, rpy.y, rpy.z],
                [iso.translation.x, iso.translation.y, iso.translation.z],
            )
        }
        None => {
            d.push(dflt(
                "imu.mount_rpy_rad",
                "[0, 0, 0]",
                "no base_link → IMU transform (/tf_static or --tf)",
            ));
            ([0.0; 3], [0.0; 3])
        }
    };
    let rests = report.rests.as_ref();
    let ranges: Vec<(usize, usize)> = rests
        .map(|r| r.intervals.iter().map(|x| x.gyro_range).collect())
        .unwrap_or_default();
    let bias_range = rests.and_then(|r| {
        r.initial
            .as_ref()
            .or_else(|| {
                r.intervals
                    .iter()
                    .max_by(|a, b| a.duration_s.total_cmp(&b.duration_s))
            })
            .map(|x| x.gyro_range)
    });
    let gyro = bias_range.and_then(|b| sensors::gyro_at_rest(&imu.gyro, imu_rate, &ranges, b));
    let profile;
    match &gyro {
        Some(gr) => {
            let density = gr.allan_density.unwrap_or(gr.noise_density);
            profile = nearest_profile(density);
            e.push(match gr.allan_density {
                Some(a) => est(
                    "imu.gyro_noise_density",
                    a,
                    Some((a - gr.noise_density).abs()),
                    format!(
                        "Allan deviation at τ = 1 s of the {:.0} s rest, three axes (± its \
                         difference from the successive differences' {:.3e} over {} rests)",
                        gr.rest_used_s, gr.noise_density, gr.rests
                    ),
                ),
                None => est(
                    "imu.gyro_noise_density",
                    gr.noise_density,
                    Some(gr.noise_density * gr.noise_density_rel_se),
                    format!(
                        "successive differences of the gyro over {} rests (no rest of 200 s \
                         for the Allan deviation)",
                        gr.rests
                    ),
                ),
            });
            for (k, axis) in ["x", "y", "z"].iter().enumerate() {
                e.push(est(
                    &format!("imu.gyro_bias_rps[{k}]"),
                    gr.bias[k],
                    Some(gr.bias_se[k]),
                    format!(
                        "mean {axis} rate over the {:.1} s rest (earth rate included)",
                        gr.rest_used_s
                    ),
                ));
            }
            match (gr.bias_instability, gr.still_falling_at) {
                (None, Some((tau, sigma))) => {
                    // the rests over the drive bound the wander more tightly than one rest's
                    // Allan deviation can: their means spread by σ_s, which a Gauss–Markov
                    // bias of σ_b would exceed, and a random walk of K spreads samples over a
                    // span T by K·√(T/6) (the variance of a Wiener path about its mean)
                    let over_rests = gr
                        .bias_spread_z
                        .filter(|_| gr.rests_span_s >= 10.0 * tau)
                        .map(|sp| (sp, sp * (6.0 / gr.rests_span_s).sqrt()));
                    let (bi, bi_src) = match over_rests {
                        Some((sp, _)) if sp < sigma / 0.664 => (
                            sp,
                            format!(
                                "an upper bound: the spread (σ) of the vertical gyro's mean over \
                                 the rests of {:.0} s, tighter than the Allan deviation's at its \
                                 longest τ ({tau:.0} s, still falling: {:.2e})",
                                gr.rests_span_s,
                                sigma / 0.664
                            ),
                        ),
                        _ => (
                            sigma / 0.664,
                            format!(
                                "an upper bound: the Allan deviation still falls at its longest \
                                 τ ({tau:.0} s), deviation there / 0.664"
                            ),
                        ),
                    };
                    e.push(est("imu.gyro_bias_instability", bi, None, bi_src));
                    let (rw, rw_src) = match over_rests {
                        Some((sp, k)) if k < sigma * (3.0 / tau).sqrt() => (
                            k,
                            format!(
                                "an upper bound: the rests' spread {sp:.2e} over their {:.0} s \
                                 · √(6/T), tighter than the Allan deviation's {:.2e} (τ = \
                                 {tau:.0} s, no +½ slope seen)",
                                gr.rests_span_s,
                                sigma * (3.0 / tau).sqrt()
                            ),
                        ),
                        _ => (
                            sigma * (3.0 / tau).sqrt(),
                            format!(
                                "an upper bound: the Allan deviation at τ = {tau:.0} s · √(3/τ) \
                                 (no +½ slope seen)"
                            ),
                        ),
                    };
                    e.push(est("imu.gyro_random_walk", rw, None, rw_src));
                }
                (Some(b), _) => e.push(est(
                    "imu.gyro_bias_instability",
                    b,
                    None,
                    format!(
                        "minimum of the Allan deviation / 0.664 (τ = {:.0} s)",
                        gr.tau_min_s.unwrap_or(0.0)
                    ),
                )),
                (None, None) => d.push(dflt(
                    "imu.gyro_bias_instability",
                    format!("the {profile} grade's"),
                    "no rest long enough for the Allan deviation's minimum (200 s)",
                )),
            }
            if let Some(t) = gr.tau_min_s.filter(|_| gr.bias_instability.is_some()) {
                e.push(est(
                    "imu.gyro_bias_correlation_s",
                    (t / 1.89).max(1.0),
                    None,
                    "τ of the Allan minimum / 1.89 (a Gauss–Markov process peaks there)",
                ));
            }
            match gr.bias_spread_z {
                Some(s) => e.push(est(
                    "imu.gyro_turn_on_bias",
                    s,
                    None,
                    "σ of the vertical gyro's mean over the rests (the bias's variation, drawn \
                     per twin seed on top of the fixed bias)",
                )),
                None => d.push(dflt(
                    "imu.gyro_turn_on_bias",
                    "0",
                    "fewer than three rests: the fixed bias only",
                )),
            }
        }
        None => {
            profile = "industrial";
            d.push(dflt(
                "imu.gyro_*",
                "industrial",
                "no rest of the vehicle with a gyro: the datasheet grade",
            ));
        }
    }
    // the vertical gyro's scale error against the route source's turns: the grade's scale
    // factor (1 % for the cheap one) would be drawn instead, whatever the gyro
    let scale = gyro.as_ref().and_then(|gr| {
        let r = mount.map_or(nalgebra::Matrix3::identity(), |m| {
            m.rotation.to_rotation_matrix().into_inner()
        });
        let wz: Vec<f64> = (0..imu.gyro[2].len())
            .map(|k| {
                r[(2, 0)] * imu.gyro[0][k] + r[(2, 1)] * imu.gyro[1][k] + r[(2, 2)] * imu.gyro[2][k]
            })
            .collect();
        let bz = r[(2, 0)] * gr.bias[0] + r[(2, 1)] * gr.bias[1] + r[(2, 2)] * gr.bias[2];
        sensors::gyro_scale(&imu_td.stamps, &wz, bz, &tr)
    });
    match &scale {
        Some(sc) => e.push(est(
            "imu.gyro_scale_factor",
            sc.scale_error.abs().max(sc.scale_error_se),
            Some(sc.scale_error_se),
            format!(
                "|scale error| of the vertical gyro, {:+.3e}, against the heading changes of \
                 {route_src} over {} windows of {} s ({:.0} rad turned in all): the simulator \
                 draws the scale error per seed with this σ",
                sc.scale_error,
                sc.windows,
                sensors::GYRO_SCALE_WINDOW_S,
                sc.turned_rad
            ),
        )),
        None => d.push(dflt(
            "imu.gyro_scale_factor",
            format!("the {profile} grade's"),
            "no reference headings (a reference file with orientations), fewer than 10 windows, or less than a full turn",
        )),
    }
    d.push(dflt(
        if e.iter().any(|x| x.key == "imu.gyro_random_walk") {
            "imu.accel_*"
        } else {
            "imu.accel_*, imu.gyro_random_walk"
        },
        format!("the {profile} grade's"),
        "the grade whose gyro noise density is nearest the measured one",
    ));
    // --- the speed
    let (bus_rate, bus_jitter, bus_lat) = rate_of(report, &wheel_topic).unwrap_or((10.0, 0.0, 0.0));
    e.push(est(
        "vehicle_bus.rate_hz",
        bus_rate,
        Some(0.0),
        format!("{wheel_topic}: 1 / median stamp interval (jitter σ {bus_jitter:.2e} s)"),
    ));
    e.push(est(
        "vehicle_bus.latency_s",
        bus_lat,
        None,
        format!("{wheel_topic}: mean log time − header stamp"),
    ));
    let fit = sensors::speed_fit(&speed, &tr);
    match &fit {
        Some(f) => {
            e.push(match f.distance_scale_error {
                Some(ds) => est(
                    "vehicle_bus.speed_scale_error",
                    ds,
                    Some((ds - f.scale_error).abs().max(f.scale_error_se)),
                    format!(
                        "integrated speed over the path length of {route_src}, − 1 (± its \
                         difference from the least-squares fit above 1 m/s, {:.4}, over {} \
                         samples)",
                        f.scale_error, f.pairs
                    ),
                ),
                None => est(
                    "vehicle_bus.speed_scale_error",
                    f.scale_error,
                    Some(f.scale_error_se),
                    format!(
                        "least squares of the speed on {}'s speed over {} samples above 1 m/s",
                        route_src, f.pairs
                    ),
                ),
            });
            e.push(est(
                "vehicle_bus.speed_noise_mps",
                f.noise_mps,
                None,
                "σ of the residual of that fit",
            ));
            match f.quantization_mps {
                Some(q) => e.push(est(
                    "vehicle_bus.speed_quantization_mps",
                    q,
                    Some(0.0),
                    "every speed value is a whole multiple of this step",
                )),
                None => d.push(dflt(
                    "vehicle_bus.speed_quantization_mps",
                    0,
                    "the speed values are not multiples of one step",
                )),
            }
        }
        None => {
            d.push(dflt(
                "vehicle_bus.speed_scale_error",
                0,
                "fewer than 10 speed samples above 1 m/s with a route speed",
            ));
            d.push(dflt("vehicle_bus.speed_noise_mps", 0.05, "as above"));
        }
    }
    let yaw_rate = report.facts.wheel_yaw_rate;
    if !yaw_rate {
        d.push(dflt(
            "vehicle_bus.yaw_rate",
            false,
            "the wheel topic's yaw rate is not measured",
        ));
    } else {
        d.push(dflt(
            "vehicle_bus.yaw_rate_noise_rps",
            0.01,
            "the wheel yaw rate's noise is not estimated",
        ));
    }
    // --- GNSS
    let mut gnss_fit = None;
    let mut gnss_reported_sigma = None;
    let mut gnss_toml = String::new();
    if let (Some(topic), Some(gt)) = (&gnss_topic, &gnss_tr) {
        let (rate, jitter, lat) = rate_of(report, topic).unwrap_or((1.0, 0.0, 0.0));
        e.push(est(
            "gnss.rate_hz",
            rate,
            Some(0.0),
            format!("{topic}: 1 / median stamp interval (jitter σ {jitter:.2e} s)"),
        ));
        e.push(est(
            "gnss.latency_s",
            lat,
            None,
            format!("{topic}: mean log time − header stamp"),
        ));
        let gaps = sensors::gnss_gaps(&gt.t, rate, 3.0);
        // the experiment's windows first (study and advise dead-reckon through the first
        // outage), then the recording's own gaps
        let rest_end_s: f64 = rt.stops.iter().filter(|s| s.0 == 0).map(|s| s.1).sum();
        let windows = experiment_outages(report.span_s.max(1.0), rest_end_s, &gaps);
        let mut outages = String::new();
        for (a, b) in windows
            .iter()
            .chain(&gaps)
            .take(reckon_core::limits::MAX_LIST)
        {
            let _ = write!(outages, "{{ start_s = {a:.3}, end_s = {b:.3} }}, ");
        }
        let windows_note = match windows.first() {
            Some(w) => format!(
                "{} outages of {OUTAGE_LENGTH_S} s every {OUTAGE_EVERY_S} s from {:.0} s (the \
                 windows of `twin --check`'s default outages after the initial rest of \
                 {rest_end_s:.0} s)",
                windows.len(),
                w.0
            ),
            None => format!(
                "no outage of {OUTAGE_LENGTH_S} s every {OUTAGE_EVERY_S} s fits after the \
                 initial rest of {rest_end_s:.0} s and before the end ({:.0} s)",
                report.span_s
            ),
        };
        d.push(dflt(
            "gnss.outages",
            format!("{} windows", windows.len()),
            &format!(
                "for study and advise to dead-reckon through: {windows_note}; simulated \
                 outages, not the recording's"
            ),
        ));
        e.push(est(
            "gnss.outages",
            gaps.len() as f64,
            None,
            format!(
                "the recording's intervals without a usable fix longer than 3 periods ({:.0} s in all)",
                gaps.iter().map(|g| g.1 - g.0).sum::<f64>()
            ),
        ));
        // fixes measured against themselves say nothing: the reference must be another source
        let fitg = input
            .reference
            .as_ref()
            .filter(|_| input.reference_name != *topic)
            .and_then(|r| sensors::gnss_fit(gt, r, rate));
        let fits = match (&fitg, &input.reference) {
            (Some(f), Some(r)) => sensors::reported_sigma_fit(gt, &gnss_sigma, r, f, rate),
            _ => None,
        };
        let _ = writeln!(gnss_toml, "\n[gnss]");
        let _ = writeln!(gnss_toml, "rate_hz = {rate}");
        let _ = writeln!(gnss_toml, "latency_s = {lat}");
        match &fitg {
            Some(f) if fits.is_some() => {
                let rs = fits.as_ref().expect("matched");
                e.push(est(
                    "gnss.noise_m",
                    rs.noise_at_median_m,
                    Some(rs.noise_at_median_m / (2.0 * f.matched as f64).sqrt()),
                    format!(
                        "per-axis σ of the fixes within {} σ of the reference at the median \
                         reported σ {:.2} m, scaled as (reported σ / median)^{:.2} to keep \
                         their mean square ({} fixes; inlier σ {:.2} m; all: RMS {:.2} m, \
                         median {:.2} m, max {:.1} m)",
                        sensors::OUTLIER_SIGMAS,
                        rs.median_m,
                        rs.error_exponent,
                        f.matched,
                        f.inlier_sigma_m,
                        f.rms_m,
                        f.median_m,
                        f.max_m
                    ),
                ));
                let _ = writeln!(
                    gnss_toml,
                    "noise_m = {:.6}  # the inliers' error σ per axis at the median reported σ ([gnss.reported_sigma]); their σ over all fixes is {:.3} m, the fixes' RMS against the reference {:.3} m",
                    rs.noise_at_median_m, f.inlier_sigma_m, f.rms_m
                );
                match (rs.change_probability, rs.error_change_correlation) {
                    (Some(_), Some(rho)) => {
                        // the error holds between changes of the solution and steps at each
                        let tc = per_change_tc(rho, rate);
                        let src = format!(
                            "−Δt / ln ρ of the inliers' error correlation {rho:.3} (in units of \
                             their σ) across a change of the reported σ, over {} pairs of moving \
                             fixes; between changes the error stays (its median change {} m per \
                             axis from one fix to the next, {} m across a change)",
                            rs.error_change_pairs,
                            rs.steady_step_m
                                .map_or("unknown".into(), |x| format!("{x:.3}")),
                            rs.change_step_m
                                .map_or("unknown".into(), |x| format!("{x:.3}"))
                        );
                        e.push(est("gnss.correlation_s", tc, None, src.clone()));
                        let _ = writeln!(
                            gnss_toml,
                            "correlation_s = {tc:.3}  # per change of the solution ([gnss.reported_sigma]): {src}"
                        );
                        let _ = writeln!(
                            gnss_toml,
                            "# rest_correlation_s is not written: at rest, as moving, the error stays between changes"
                        );
                    }
                    _ => gnss_error_correlations(&mut e, &mut gnss_toml, f),
                }
                gnss_bursts(&mut e, f);
            }
            Some(f) => {
                e.push(est(
                    "gnss.noise_m",
                    f.inlier_sigma_m,
                    Some(f.inlier_sigma_m / (2.0 * f.matched as f64).sqrt()),
                    format!(
                        "per-axis σ of the fixes within {} σ of the reference ({} fixes; all: \
                         RMS {:.2} m, median {:.2} m, max {:.1} m)",
                        sensors::OUTLIER_SIGMAS,
                        f.matched,
                        f.rms_m,
                        f.median_m,
                        f.max_m
                    ),
                ));
                let _ = writeln!(
                    gnss_toml,
                    "noise_m = {:.6}  # inlier σ per axis; the fixes' RMS against the reference is {:.3} m, the twin's model gives {:.3} m",
                    f.inlier_sigma_m, f.rms_m, f.model_rms_m
                );
                gnss_correlations(&mut e, &mut gnss_toml, f);
            }
            None => {
                let sigma = report
                    .gnss
                    .as_ref()
                    .and_then(|x| x.median_sigma_m)
                    .unwrap_or(2.0);
                d.push(dflt(
                    "gnss.noise_m",
                    sigma,
                    "no reference other than the fixes to measure them against: their own \
                     median σ",
                ));
                let _ = writeln!(gnss_toml, "noise_m = {sigma}");
            }
        }
        let _ = writeln!(
            gnss_toml,
            "# GNSS outages for study and advise to dead-reckon through (they measure the \
             first):\n# {windows_note}{}",
            if gaps.is_empty() {
                String::new()
            } else {
                format!(
                    ";\n# then the recording's own {} gaps without a usable fix",
                    gaps.len()
                )
            }
        );
        if outages.is_empty() {
            let _ = writeln!(
                gnss_toml,
                "# outages = [{{ start_s = …, end_s = … }}]  (give windows to dead-reckon through)"
            );
        } else {
            let _ = writeln!(gnss_toml, "outages = [{}]", outages.trim_end_matches(", "));
        }
        if let Some(f) = fitg.as_ref().filter(|f| f.bursts > 0) {
            // the simulator's burst covers the fixes before its end, ⌈L·r⌉ of them; the
            // probability is scaled so the share of fixes in bursts is the recording's
            let per_burst = f.mean_burst_s * rate;
            let covered = per_burst.ceil().max(1.0);
            let _ = writeln!(gnss_toml, "[gnss.outliers]");
            let _ = writeln!(
                gnss_toml,
                "burst_probability = {:.6}  # {} bursts per clean fix × {per_burst:.2} fixes each / the {covered} fixes a burst of this length covers",
                f.burst_probability * per_burst / covered,
                f.burst_probability
            );
            let _ = writeln!(gnss_toml, "burst_length_s = {:.3}", f.mean_burst_s);
            let _ = writeln!(gnss_toml, "sigma_m = {:.4}", f.outlier_sigma_m);
            if let Some((k, n)) = fits
                .as_ref()
                .and_then(|rs| rs.outlier_sigma_ratio.map(|k| (k, rs.outlier_fixes)))
            {
                let src = format!(
                    "the σ the {n} outliers report against the inliers' (geometric means): the \
                     receiver sees part of its multipath"
                );
                e.push(est(
                    "gnss.outliers.reported_sigma_scale",
                    k,
                    None,
                    src.clone(),
                ));
                let _ = writeln!(gnss_toml, "reported_sigma_scale = {k:.4}  # {src}");
            }
        }
        match &fits {
            Some(rs) => {
                let n_bins = rs.bins.len();
                let bins: Vec<String> = rs
                    .bins
                    .iter()
                    .map(|b| format!("{:.2}→{:.2}", b.sigma_m, b.rms_m))
                    .collect();
                let src = |what: &str| {
                    format!(
                        "{topic}: {what} of the {} fixes' reported σ (their covariance)",
                        rs.fixes
                    )
                };
                e.push(est(
                    "gnss.reported_sigma.median_m",
                    rs.median_m,
                    Some(rs.median_m * rs.log_spread_uncertainty),
                    src("e^(mean ln σ)"),
                ));
                e.push(est(
                    "gnss.reported_sigma.log_spread",
                    rs.log_spread,
                    Some(rs.log_spread_uncertainty),
                    src("standard deviation of ln σ"),
                ));
                let chain = rs.change_probability.zip(rs.change_repeat_probability);
                let log_tc = match (chain, rs.log_change_correlation) {
                    (Some(_), Some(rho)) => Some(per_change_tc(rho, rate)),
                    (Some(_), None) => None,
                    (None, _) => rs.correlation_s,
                };
                if let (Some((b, a)), Some(tc), Some(rho)) =
                    (chain, log_tc, rs.log_change_correlation)
                {
                    e.push(est(
                        "gnss.reported_sigma.correlation_s",
                        tc,
                        None,
                        format!(
                            "−Δt / ln ρ of ln σ's correlation {rho:.3} across a change of the \
                             reported σ (one fix period), over {} changes",
                            rs.change_pairs
                        ),
                    ));
                    let pairs = rs.change_pairs + rs.steady_pairs;
                    e.push(est(
                        "gnss.reported_sigma.change_probability",
                        b,
                        Some((b * (1.0 - b) / rs.steady_pairs.max(1) as f64).sqrt()),
                        format!(
                            "share of the moving fixes after one whose σ stayed whose σ changed \
                             ({} of {pairs} pairs changed)",
                            rs.change_pairs
                        ),
                    ));
                    e.push(est(
                        "gnss.reported_sigma.change_repeat_probability",
                        a,
                        Some((a * (1.0 - a) / rs.change_pairs.max(1) as f64).sqrt()),
                        "share of the moving fixes after one whose σ changed whose σ changed",
                    ));
                } else if let Some(tc) = rs.correlation_s {
                    e.push(est(
                        "gnss.reported_sigma.correlation_s",
                        tc,
                        None,
                        format!(
                            "−Δt / ln ρ of ln σ's correlation {:.3} from one fix to the next \
                             (10 fixes apart {}, 60 apart {})",
                            rs.lag1_correlation,
                            show_corr(rs.lag10_correlation),
                            show_corr(rs.lag60_correlation)
                        ),
                    ));
                }
                e.push(est(
                    "gnss.reported_sigma.error_exponent",
                    rs.error_exponent,
                    rs.error_exponent_uncertainty
                        .is_finite()
                        .then_some(rs.error_exponent_uncertainty),
                    format!(
                        "slope of ln(per-axis RMS error) on ln(reported σ) over {n_bins} bins of \
                         equal count of the fixes within {} σ of the reference",
                        sensors::OUTLIER_SIGMAS
                    ),
                ));
                let _ = writeln!(
                    gnss_toml,
                    "# the σ the receiver reports with each fix (from {:.2} m to {:.2} m, 10–90 %) and how the fixes' error follows it;\n# inliers' per-axis RMS error by reported σ (m, {n_bins} bins): {};\n# their error is {:.2} times their reported σ (RMS of error / σ)",
                    rs.p10_m,
                    rs.p90_m,
                    bins.join(", "),
                    rs.normalized_rms
                );
                let _ = writeln!(gnss_toml, "[gnss.reported_sigma]");
                let _ = writeln!(
                    gnss_toml,
                    "median_m = {:.4}  # e^(mean ln σ) of {} fixes",
                    rs.median_m, rs.fixes
                );
                let _ = writeln!(
                    gnss_toml,
                    "log_spread = {:.4}  # standard deviation of ln σ (± {:.4})",
                    rs.log_spread, rs.log_spread_uncertainty
                );
                match (chain, log_tc) {
                    (Some((b, a)), Some(tc)) => {
                        let _ = writeln!(
                            gnss_toml,
                            "correlation_s = {tc:.3}  # per change: ln σ's correlation across a change of the solution is {:.3} ({} changes)",
                            rs.log_change_correlation.unwrap_or(f64::NAN),
                            rs.change_pairs
                        );
                        let _ = writeln!(
                            gnss_toml,
                            "change_probability = {b:.4}  # the solution changes (σ differs from the fix before) at this share of the moving fixes after one that kept it; {} of {} pairs changed",
                            rs.change_pairs,
                            rs.change_pairs + rs.steady_pairs
                        );
                        let _ = writeln!(
                            gnss_toml,
                            "change_repeat_probability = {a:.4}  # ... and after one that changed (changes come in spells)"
                        );
                    }
                    (None, Some(tc)) => {
                        let _ = writeln!(
                            gnss_toml,
                            "correlation_s = {tc:.3}  # ln σ's correlation from one fix to the next is {:.3} (10 fixes apart {}, the model's {:.3}; 60 apart {}, the model's {:.3})",
                            rs.lag1_correlation,
                            show_corr(rs.lag10_correlation),
                            rs.lag1_correlation.powi(10),
                            show_corr(rs.lag60_correlation),
                            rs.lag1_correlation.powi(60),
                        );
                    }
                    _ => {
                        // no correlation from one fix to the next: independent at each fix
                        let _ = writeln!(
                            gnss_toml,
                            "correlation_s = {:.6}  # ln σ's correlation from one fix to the next is {:.3}: independent at each fix",
                            0.01 / rate,
                            rs.lag1_correlation
                        );
                    }
                }
                let _ = writeln!(
                    gnss_toml,
                    "error_exponent = {:.4}  # the error's σ ∝ reported σ^exponent: slope of ln RMS on ln σ over the bins{}",
                    rs.error_exponent,
                    if rs.error_exponent_uncertainty.is_finite() {
                        format!(" (± {:.3})", rs.error_exponent_uncertainty)
                    } else {
                        String::new()
                    }
                );
                if rs.log_anisotropy_spread >= sensors::MIN_LOG_SPREAD
                    || rs.log_anisotropy_mean.abs() >= sensors::MIN_LOG_SPREAD
                {
                    let src = |what: &str| {
                        format!(
                            "{topic}: {what} of ½ ln(σ_along/σ_across) of the moving fixes' covariance (along and across the reference's direction of travel)"
                        )
                    };
                    e.push(est(
                        "gnss.reported_sigma.log_anisotropy_mean",
                        rs.log_anisotropy_mean,
                        None,
                        src("the mean"),
                    ));
                    e.push(est(
                        "gnss.reported_sigma.log_anisotropy_spread",
                        rs.log_anisotropy_spread,
                        None,
                        src("the standard deviation"),
                    ));
                    let _ = writeln!(
                        gnss_toml,
                        "log_anisotropy_mean = {:.4}  # the mean of ½ ln(σ_along/σ_across) of the moving fixes' covariance (negative: worse across the street)",
                        rs.log_anisotropy_mean
                    );
                    let _ = writeln!(
                        gnss_toml,
                        "log_anisotropy_spread = {:.4}  # its standard deviation",
                        rs.log_anisotropy_spread
                    );
                    let _ = writeln!(
                        gnss_toml,
                        "axes_along_track = true  # the receiver's axes: along the vehicle's heading and across"
                    );
                }
            }
            None if fitg.is_some() => d.push(dflt(
                "gnss.reported_sigma",
                "none",
                "the fixes report one σ (or none): every simulated fix reports gnss.noise_m",
            )),
            None => {}
        }
        gnss_fit = fitg;
        gnss_reported_sigma = fits;
    } else {
        d.push(dflt("gnss", "none", "the recording has no GNSS topic"));
    }
    for (k, v) in [
        (
            "vehicle.wheelbase_m, vehicle.track_m, vehicle.mass_kg",
            "the thesis vehicle's",
        ),
        ("vehicle.tyre, vehicle.payload_kg", "pneumatic, 0"),
        (
            "vehicle.steer_rate_rps, vehicle.max_steer_rad",
            "the thesis vehicle's",
        ),
    ] {
        d.push(dflt(k, v, "not observable from a speed, a gyro and fixes"));
    }
    // --- the scenario
    let duration = report.span_s.max(1.0);
    let g_of = |k: &str| e.iter().find(|x| x.key == k);
    let mut t = String::new();
    let _ = writeln!(
        t,
        "# A twin of {}: written by `reckon twin`. Each estimated value says where it came\n\
         # from; keys not written are the simulator's defaults (listed by `reckon twin --json`).",
        input.recording_name
    );
    let _ = writeln!(t, "name = \"twin\"");
    let _ = writeln!(
        t,
        "description = \"twin of {}: {:.0} m, {} stops, route from {}\"",
        input.recording_name.replace('"', "'"),
        rt.length_m,
        rt.stops.len(),
        route_src.replace('"', "'")
    );
    let _ = writeln!(t, "duration_s = {duration:.3}");
    let _ = writeln!(t, "\n[vehicle]");
    let _ = writeln!(
        t,
        "max_speed_mps = {:.3}  # 1.2 × the route's top speed",
        (1.2 * rt.max_speed_mps).max(1.0)
    );
    let _ = writeln!(
        t,
        "max_accel_mps2 = {:.3}  # 99th percentile of the route's acceleration",
        rt.accel_p99.clamp(0.3, 6.0)
    );
    let _ = writeln!(
        t,
        "max_decel_mps2 = {:.3}  # 2 × the 99th percentile of its braking (the driver brakes at half the limit)",
        (2.0 * rt.decel_p99).clamp(0.5, 9.0)
    );
    let _ = writeln!(t, "steer_rate_rps = 1.5");
    let _ = writeln!(t, "\n[route]");
    let _ = writeln!(
        t,
        "# from {route_src}: {:.1} m, {} waypoints every ≤ {} m, [x, y, speed m/s, time s] (the \
         time: when the drive passed the waypoint, a timetable the driver keeps), in the \
         drive's start frame: the source's (x, y) rotated by −{:.6} rad about its start ({:.4}, \
         {:.4}), so the vehicle starts at the origin facing +x{speed_note}",
        rt.length_m,
        rt.waypoints.len(),
        route::WAYPOINT_SPACING_M,
        frame[2],
        frame[0],
        frame[1]
    );
    let _ = writeln!(t, "lookahead_m = 3.0");
    let _ = writeln!(t, "lookahead_s = 0.5");
    let _ = writeln!(
        t,
        "max_lateral_accel_mps2 = {:.3}  # 1.2 × the 99th percentile of the route's",
        (1.2 * rt.lateral_p99).clamp(0.5, 9.0)
    );
    t.push_str("waypoints = [\n");
    for w in &rt.waypoints {
        let _ = writeln!(t, "  [{:.3}, {:.3}, {:.3}, {:.3}],", w[0], w[1], w[2], w[3]);
    }
    t.push_str("]\n");
    t.push_str("stops = [\n");
    for (i, dur) in &rt.stops {
        let _ = writeln!(t, "  {{ waypoint = {i}, duration_s = {dur:.3} }},");
    }
    t.push_str("]\n");
    let _ = writeln!(t, "\n[imu]");
    let _ = writeln!(
        t,
        "profile = \"{profile}\"  # the grade nearest the measured gyro noise density"
    );
    let line = |t: &mut String, key: &str, name: &str| {
        if let Some(x) = g_of(key) {
            let unc = x
                .uncertainty
                .map(|u| format!(" ± {u:.2e}"))
                .unwrap_or_default();
            let _ = writeln!(t, "{name} = {:e}  #{unc} {}", x.value, x.source);
        }
    };
    line(&mut t, "imu.rate_hz", "rate_hz");
    // an IMU reports its rate over each sample interval (delta angles, or filtered before it is
    // decimated): point samples of the simulated yaw rate at a low rate would alias the turns
    let _ = writeln!(
        t,
        "gyro_sampling = \"interval-mean\"  # the recorded rates are interval means, as IMUs report them"
    );
    line(&mut t, "imu.latency_s", "latency_s");
    line(&mut t, "imu.gyro_noise_density", "gyro_noise_density");
    line(&mut t, "imu.gyro_bias_instability", "gyro_bias_instability");
    line(
        &mut t,
        "imu.gyro_bias_correlation_s",
        "gyro_bias_correlation_s",
    );
    line(&mut t, "imu.gyro_random_walk", "gyro_random_walk");
    line(&mut t, "imu.gyro_turn_on_bias", "gyro_turn_on_bias");
    line(&mut t, "imu.gyro_scale_factor", "gyro_scale_factor");
    if g_of("imu.gyro_turn_on_bias").is_none() && gyro.is_some() {
        let _ = writeln!(t, "gyro_turn_on_bias = 0.0  # the fixed bias only");
    }
    if let Some(gr) = &gyro {
        let _ = writeln!(
            t,
            "gyro_bias_rps = [{:e}, {:e}, {:e}]  # mean over the {:.1} s rest, ± [{:.1e}, {:.1e}, {:.1e}]",
            gr.bias[0],
            gr.bias[1],
            gr.bias[2],
            gr.rest_used_s,
            gr.bias_se[0],
            gr.bias_se[1],
            gr.bias_se[2]
        );
    }
    let _ = writeln!(
        t,
        "mount_rpy_rad = [{:.6}, {:.6}, {:.6}]  # base_link → IMU of the recording's transforms",
        mount_rpy[0], mount_rpy[1], mount_rpy[2]
    );
    let _ = writeln!(
        t,
        "lever_arm_m = [{:.4}, {:.4}, {:.4}]",
        lever[0], lever[1], lever[2]
    );
    let _ = writeln!(
        t,
        "\n[encoders]\nenabled = false  # a speed-only bus instead"
    );
    let _ = writeln!(t, "\n[steering]\nenabled = false");
    let _ = writeln!(t, "\n[vehicle_bus]");
    line(&mut t, "vehicle_bus.rate_hz", "rate_hz");
    line(&mut t, "vehicle_bus.latency_s", "latency_s");
    line(&mut t, "vehicle_bus.speed_scale_error", "speed_scale_error");
    line(&mut t, "vehicle_bus.speed_noise_mps", "speed_noise_mps");
    line(
        &mut t,
        "vehicle_bus.speed_quantization_mps",
        "speed_quantization_mps",
    );
    let _ = writeln!(t, "yaw_rate = {yaw_rate}");
    t.push_str(&gnss_toml);
    // the scenario must run as written
    reckon_sim::Scenario::from_toml_str(&t).map_err(|x| TwinError::Invalid(x.to_string()))?;
    Ok(Twin {
        toml: t,
        start_frame: StartFrame {
            x_m: frame[0],
            y_m: frame[1],
            yaw_rad: frame[2],
        },
        route_source: route_src,
        waypoints: rt.waypoints.len(),
        stops: rt.stops.len(),
        route_length_m: rt.length_m,
        duration_s: duration,
        estimates: e,
        defaults: d,
        gnss: gnss_fit,
        gnss_reported_sigma,
        reference: Some(tr),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn issue32_experiment_outages_skip_the_initial_rest_and_the_gaps() {
        // a 3531.49 s drive, resting for its first 528 s: 300 s is inside the rest, then
        // 600, 900, …, 3300 s (11·300 = 3300 < 3531.49 ≤ 12·300)
        let w = experiment_outages(3531.49, 528.0, &[]);
        let starts: Vec<f64> = w.iter().map(|x| x.0).collect();
        assert_eq!(
            starts,
            (2..=11).map(|k| 300.0 * k as f64).collect::<Vec<_>>()
        );
        assert!(w.iter().all(|x| x.1 - x.0 == 120.0));
        // no rest: from 300 s; a window that starts before the end is kept (3000 s of 3001 s)
        assert_eq!(experiment_outages(3001.0, 0.0, &[])[0], (300.0, 420.0));
        assert_eq!(experiment_outages(3001.0, 0.0, &[]).len(), 10);
        // a rest ending at exactly 600 s keeps the window starting there
        assert_eq!(
            experiment_outages(1000.0, 600.0, &[]),
            vec![(600.0, 720.0), (900.0, 1020.0)]
        );
        // a recorded gap 700–705 s removes the window 600–720 s; one ending at 600 s does not
        assert_eq!(
            experiment_outages(1000.0, 0.0, &[(700.0, 705.0), (590.0, 600.0)]),
            vec![(300.0, 420.0), (900.0, 1020.0)]
        );
        // a drive shorter than one period after its rest: none
        assert!(experiment_outages(250.0, 0.0, &[]).is_empty());
        assert!(experiment_outages(700.0, 650.0, &[]).is_empty());
    }
}
