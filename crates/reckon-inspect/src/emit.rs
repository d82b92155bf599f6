//! The filter files `inspect` writes: a complete, commented ESKF TOML ([`eskf_toml`]) and a
//! robot_localization YAML ([`rl_yaml`]), each fusing only what the recording measures (the
//! rules of [`crate::fields`]) and freezing what nothing observes. Both are checked by the
//! parsers `reckon fuse` uses before they are returned.

use crate::fields::fmt_num;
use crate::report::Report;
use reckon_filter::eskf::filter::{Propagation, WheelScaleMode};
use reckon_filter::eskf::{EskfConfig, ImuProfile, VehicleKind, WheelSource};
use std::collections::BTreeMap;

/// A wheel yaw rate further than this (s, and than one wheel period) from the gyro is not
/// fused by the ESKF file: the ESKF's own timing check's tolerance, so the file and the
/// preset decide alike.
pub const MAX_YAW_LAG_S: f64 = reckon_filter::eskf::yaw_lag::MAX_SIMULTANEOUS_S;

/// Why an emitted file failed its own check (a bug: the file would not load).
#[derive(Debug, thiserror::Error)]
pub enum EmitError {
    #[error("the ESKF file inspect wrote does not load: {0}")]
    Eskf(String),
    #[error("the robot_localization file inspect wrote does not load: {0}")]
    Rl(String),
    #[error("{0}")]
    NothingToFuse(String),
}

/// The gyro bias random walk the rests show (rad/s/√s, [`bias_random_walk`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RandomWalk {
    /// The bias changed from one rest to the next beyond the noise of their means.
    Measured(f64),
    /// It did not: the walk is below the one whose change between rests would equal that
    /// noise (the value), and every profile with a smaller walk fits as well.
    Below(f64),
}

/// The profile nearest what the rests show: the one with the least
/// `|ln(d/d_p)| + rw term + bias term` (ratios, so a factor 2 counts the same at every grade):
/// - `d`: the gyro noise density (rad/s/√Hz);
/// - the bias random walk: `|ln(rw/rw_p)|` where measured; where only bounded (the bias
///   stayed within the noise of the rests' means), `max(0, ln(rw_p/bound))`: only a profile
///   whose walk would have shown is penalised (a few short rests bound nothing a tactical
///   grade needs);
/// - `bias`, the initial rest's yaw-rate bias (rad/s): `max(0, ln(|b|/(3σ_p)))` against the
///   profile's turn-on bias σ — a bias of hundreds of a profile's σ is not that profile.
pub fn nearest_profile(
    density: f64,
    random_walk: Option<RandomWalk>,
    bias: Option<f64>,
) -> ImuProfile {
    let score = |p: &ImuProfile| {
        let n = p.noise();
        let walk = match random_walk {
            Some(RandomWalk::Measured(rw)) => (n.gyro_random_walk / rw.max(1e-12)).ln().abs(),
            Some(RandomWalk::Below(bound)) => (n.gyro_random_walk / bound.max(1e-12)).ln().max(0.0),
            None => 0.0,
        };
        let turn_on = bias.map_or(0.0, |b| {
            (b.abs() / (3.0 * n.gyro_turn_on_bias)).ln().max(0.0)
        });
        (n.gyro_noise_density / density).ln().abs() + walk + turn_on
    };
    [
        ImuProfile::Cheap,
        ImuProfile::Industrial,
        ImuProfile::Tactical,
    ]
    .into_iter()
    .min_by(|a, b| score(a).total_cmp(&score(b)))
    .unwrap_or(ImuProfile::Industrial)
}

/// The gyro noise density (rad/s/√Hz) of the initial (else the longest) rest: its σ per
/// sample times the square root of the mean sample interval.
pub fn rest_density(r: &Report) -> Option<f64> {
    let rests = r.rests.as_ref()?;
    let rest = rests.initial.as_ref().or_else(|| {
        rests
            .intervals
            .iter()
            .max_by(|a, b| a.duration_s.total_cmp(&b.duration_s))
    })?;
    let dt = rest.duration_s / (rest.samples.saturating_sub(1).max(1)) as f64;
    let d = rest.yaw_rate_sigma * dt.sqrt();
    (d > 0.0).then_some(d)
}

/// The gyro bias random walk (rad/s/√s) from the bias at successive rests: for each pair,
/// `(Δb² − σ₁²/n₁ − σ₂²/n₂)/Δt` (the change of the bias less the noise of the two means,
/// per second between the rests' middles); the square root of the median, with at least 3
/// pairs. Where that is 0 (no change beyond the noise), the bound: the square root of the
/// median of `(σ₁²/n₁ + σ₂²/n₂)/Δt`.
pub fn bias_random_walk(rests: &[crate::rest::Rest]) -> Option<RandomWalk> {
    let mid = |r: &crate::rest::Rest| 0.5 * (r.start_s + r.end_s);
    let (q, floor): (Vec<f64>, Vec<f64>) = rests
        .windows(2)
        .filter_map(|w| {
            let dt = mid(&w[1]) - mid(&w[0]);
            let noise = w[0].yaw_rate_sigma.powi(2) / w[0].samples.max(1) as f64
                + w[1].yaw_rate_sigma.powi(2) / w[1].samples.max(1) as f64;
            (dt > 0.0).then(|| {
                (
                    ((w[1].yaw_rate_bias - w[0].yaw_rate_bias).powi(2) - noise).max(0.0) / dt,
                    noise / dt,
                )
            })
        })
        .unzip();
    if q.len() < 3 {
        return None;
    }
    let rw = crate::signal::median(&q)?.sqrt();
    if rw > 0.0 {
        Some(RandomWalk::Measured(rw))
    } else {
        crate::signal::median(&floor).map(|f| RandomWalk::Below(f.sqrt()))
    }
}

/// The standard deviation of the vertical gyro's mean over the rests (rad/s; at least three):
/// a bound on the bias instability (the rests' white noise and any slow wander included).
pub fn bias_spread(rests: &[crate::rest::Rest]) -> Option<f64> {
    if rests.len() < 3 {
        return None;
    }
    let means: Vec<f64> = rests.iter().map(|r| r.yaw_rate_bias).collect();
    crate::signal::mean_std(&means).map(|(_, s)| s)
}

/// A wheel/GNSS speed ratio outside these is not a scale error but a mismatch of units or
/// topics: the prior stays 1.
const MIN_SPEED_RATIO: f64 = 0.8;
const MAX_SPEED_RATIO: f64 = 1.25;
/// σ of the wheel scale started from the GNSS speed ratio.
const SPEED_RATIO_SIGMA: f64 = 0.003;

/// The ESKF configuration for the recording, and a comment per `(table, key)`.
pub fn eskf_config(
    r: &Report,
    with_gnss: bool,
) -> (EskfConfig, BTreeMap<(String, String), String>) {
    let f = &r.facts;
    let mut notes: BTreeMap<(String, String), String> = BTreeMap::new();
    let mut note = |t: &str, k: &str, s: String| {
        notes.insert((t.to_string(), k.to_string()), s);
    };
    let mut c = EskfConfig::default();
    let gnss_ok = r.gnss.as_ref().is_some_and(|g| g.usable >= 10);
    let gnss = gnss_ok && with_gnss;
    c.propagation = Some(Propagation::Planar);
    note(
        "eskf",
        "propagation",
        "speed from the wheels, yaw rate from the gyro: the robust choice for a wheeled vehicle"
            .into(),
    );
    c.output_rate_hz = 0.0;
    note(
        "eskf",
        "output_rate_hz",
        "one estimate per propagation step".into(),
    );
    c.vehicle = r.vehicle.eskf_vehicle;
    note(
        "eskf",
        "vehicle",
        format!("{}: {}", r.vehicle.kind, r.vehicle.why),
    );
    // sensors
    let wheel = f.wheel_vx && f.wheel_is_odometry;
    c.sensors.wheel = if wheel {
        WheelSource::Odometry
    } else {
        WheelSource::Off
    };
    note(
        "eskf.sensors",
        "wheel",
        if wheel {
            format!(
                "{} measures the speed",
                r.streams.wheel.as_deref().unwrap_or("")
            )
        } else if f.wheel_vx {
            "the wheel topic is not nav_msgs/Odometry, which the ESKF reads: off".into()
        } else {
            "no wheel speed in the recording".into()
        },
    );
    let skid = c.vehicle == VehicleKind::SkidSteer;
    // a wheel yaw rate late against the gyro by more than a wheel period (and 50 ms) would be
    // fused as if simultaneous: it pulls the gyro's calibration in every turn
    let late = f
        .wheel_yaw_lag_s
        .filter(|l| l.abs() > MAX_YAW_LAG_S.max(f.wheel_period_s.unwrap_or(0.0)));
    c.sensors.wheel_yaw_rate = wheel && f.wheel_yaw_rate && !skid && late.is_none();
    note(
        "eskf.sensors",
        "wheel_yaw_rate",
        if c.sensors.wheel_yaw_rate {
            "the odometry's twist.angular.z is measured".into()
        } else if let (true, Some(l)) = (f.wheel_yaw_rate, late) {
            format!(
                "twist.angular.z is measured but {:.0} ms {} the gyro: fused as simultaneous it would pull the gyro calibration",
                l.abs() * 1e3,
                if l < 0.0 { "behind" } else { "ahead of" }
            )
        } else if f.wheel_yaw_rate {
            "a skidding base's wheel yaw rate is too poor to calibrate the gyro against".into()
        } else {
            "twist.angular.z is not measured (zero, or a variance ≥ 1e3)".into()
        },
    );
    c.sensors.gyro = f.gyro;
    c.sensors.accel = false;
    note(
        "eskf.sensors",
        "accel",
        "planar propagation does not use the accelerometer".into(),
    );
    c.sensors.orientation = false;
    note(
        "eskf.sensors",
        "orientation",
        if f.orientation {
            "the IMU's roll/pitch output is not needed in planar mode".into()
        } else {
            "the IMU publishes no orientation".into()
        },
    );
    c.sensors.gnss = gnss;
    note(
        "eskf.sensors",
        "gnss",
        match (gnss_ok, with_gnss) {
            (true, true) => format!(
                "{} fixes on {}{}",
                r.gnss.as_ref().map_or(0, |g| g.usable),
                r.streams.gnss.as_deref().unwrap_or(""),
                r.gnss
                    .as_ref()
                    .and_then(|g| g.gate.as_ref())
                    .map_or(String::new(), |x| format!(
                        "; {} of them inconsistent with the odometry (χ² gate)",
                        x.outliers
                    ))
            ),
            (true, false) => "off: written for dead reckoning (inspect --without-gnss)".into(),
            _ => "no usable GNSS in the recording".into(),
        },
    );
    // imu
    let density = rest_density(r);
    let rw = r
        .rests
        .as_ref()
        .and_then(|x| bias_random_walk(&x.intervals));
    let bias = r
        .rests
        .as_ref()
        .and_then(|x| x.initial.as_ref())
        .map(|i| i.yaw_rate_bias);
    c.imu.profile = density.map_or(ImuProfile::Industrial, |d| nearest_profile(d, rw, bias));
    let p = c.imu.profile.noise();
    note(
        "eskf.imu",
        "profile",
        match density {
            Some(d) => format!(
                "nearest the rests' gyro noise density {} rad/s/√Hz (profile: {}){}{}",
                fmt_num(d),
                fmt_num(p.gyro_noise_density),
                match rw {
                    Some(RandomWalk::Measured(w)) => format!(
                        " and the bias random walk from one rest to the next {} rad/s/√s (profile: {})",
                        fmt_num(w),
                        fmt_num(p.gyro_random_walk)
                    ),
                    Some(RandomWalk::Below(b)) => format!(
                        " and a bias that does not change from one rest to the next beyond their noise: a random walk below {} rad/s/√s (profile: {})",
                        fmt_num(b),
                        fmt_num(p.gyro_random_walk)
                    ),
                    None => String::new(),
                },
                bias.map_or(String::new(), |b| format!(
                    ", the initial rest's bias {} rad/s (profile turn-on σ: {})",
                    fmt_num(b),
                    fmt_num(p.gyro_turn_on_bias)
                ))
            ),
            None => "no rest to measure the gyro noise: the default profile".into(),
        },
    );
    if let Some(spread) = r
        .rests
        .as_ref()
        .and_then(|x| bias_spread(&x.intervals))
        .filter(|s| *s < p.gyro_bias_instability)
    {
        c.imu.gyro_bias_instability = Some(spread);
        note(
            "eskf.imu",
            "gyro_bias_instability",
            format!(
                "the spread of the vertical gyro's mean over the {} rests (profile: {}): its \
                 wander from stop to stop is no larger, so no stop's mean is trusted beyond it",
                r.rests.as_ref().map_or(0, |x| x.intervals.len()),
                fmt_num(p.gyro_bias_instability)
            ),
        );
    }
    if !f.mount_from_tf
        && let Some(m) = &r.imu_mount
    {
        c.imu.base_from_imu_rpy = m.rpy;
        note(
            "eskf.imu",
            "base_from_imu_rpy",
            format!(
                "no base_link → IMU transform in the recording: roll/pitch from gravity at rest{}",
                if m.yaw_from_accel_deg.is_some() {
                    ", yaw from the acceleration while driving"
                } else {
                    "; yaw not measurable (0)"
                }
            ),
        );
    }
    // calibration
    let yaw_reference = c.sensors.wheel_yaw_rate || gnss;
    c.calibration.gyro_bias = f.gyro;
    c.calibration.accel_bias = false;
    note(
        "eskf.calibration",
        "accel_bias",
        "no accelerometer in planar mode".into(),
    );
    c.calibration.gyro_z_scale = f.gyro && yaw_reference;
    note(
        "eskf.calibration",
        "gyro_z_scale",
        if c.calibration.gyro_z_scale {
            "observable against the wheel yaw rate or the GNSS course".into()
        } else {
            "unobservable without a yaw reference (wheel yaw rate or GNSS): frozen".into()
        },
    );
    c.calibration.wheel_scale = if gnss && wheel {
        WheelScaleMode::Common
    } else {
        WheelScaleMode::Off
    };
    note(
        "eskf.calibration",
        "wheel_scale",
        if gnss {
            "GNSS measures distance".into()
        } else {
            "nothing but the wheels measures distance without GNSS: frozen".into()
        },
    );
    // the speed's scale this recording's GNSS shows is the vehicle's: it starts there (and,
    // without GNSS in the file, stays there)
    if wheel
        && let Some(k) = r
            .gnss
            .as_ref()
            .and_then(|g| g.wheel_speed_ratio)
            .filter(|k| (MIN_SPEED_RATIO..=MAX_SPEED_RATIO).contains(k))
    {
        c.calibration.wheel_scale_prior = 1.0 / k;
        c.calibration.wheel_scale_sigma = SPEED_RATIO_SIGMA;
        note(
            "eskf.calibration",
            "wheel_scale_prior",
            format!(
                "the wheel speed reads {:.2} % {} against the GNSS speed above 3 m/s (median \
                 ratio {k:.4}): the scale starts at 1/{k:.4}",
                (1.0 - k).abs() * 100.0,
                if k < 1.0 { "low" } else { "high" }
            ),
        );
        note(
            "eskf.calibration",
            "wheel_scale_sigma",
            "the median speed ratio's accuracy against GNSS (a GNSS speed error of a few \
             cm/s, the OBD speed's rounding)"
                .into(),
        );
    }
    c.calibration.track_width = c.sensors.wheel_yaw_rate;
    note(
        "eskf.calibration",
        "track_width",
        if c.calibration.track_width {
            "the wheel yaw rate against the gyro".into()
        } else {
            "needs a measured wheel yaw rate: frozen".into()
        },
    );
    c.calibration.steering = false;
    note(
        "eskf.calibration",
        "steering",
        "the wheels come as an odometry twist (no steering angle)".into(),
    );
    c.calibration.sideslip = gnss && c.vehicle == VehicleKind::Ackermann;
    note(
        "eskf.calibration",
        "sideslip",
        if c.calibration.sideslip {
            "GNSS sees the lateral drift".into()
        } else {
            "unobservable here: frozen".into()
        },
    );
    // topics and frames
    if let Some(t) = &r.streams.wheel {
        c.topics.wheel_odom = t.clone();
    }
    if let Some(t) = &r.streams.imu {
        c.topics.imu = t.clone();
    }
    if let Some(t) = &r.streams.gnss {
        c.topics.gnss = t.clone();
    }
    note(
        "eskf.topics",
        "wheel_odom",
        "the names as inspect read them (after any --remap: give fuse the same)".into(),
    );
    c.frames.base_link = f.base_link.clone();
    c.frames.transforms = f.tf_strings.clone();
    note(
        "eskf.frames",
        "transforms",
        if f.tf_strings.is_empty() {
            "none beyond the recording's /tf_static".into()
        } else {
            "the --tf given to inspect".into()
        },
    );
    // rest
    c.rest.enabled = true;
    note(
        "eskf.rest",
        "enabled",
        match r.rests.as_ref().and_then(|x| x.initial.as_ref()) {
            Some(i) => format!(
                "the recording starts with {:.1} s at rest (gyro bias {} rad/s)",
                i.duration_s,
                fmt_num(i.yaw_rate_bias)
            ),
            None => "the recording does not start at rest; harmless".into(),
        },
    );
    (c, notes)
}

/// `[eskf] … [eskf.rest]` as TOML with a comment line above each key `notes` names.
fn annotate(toml_text: &str, notes: &BTreeMap<(String, String), String>) -> String {
    let mut out = String::new();
    let mut table = String::new();
    for line in toml_text.lines() {
        let l = line.trim();
        if let Some(t) = l.strip_prefix('[').and_then(|x| x.strip_suffix(']')) {
            table = t.trim().to_string();
            out.push('\n');
        } else if let Some((k, _)) = l.split_once('=')
            && let Some(n) = notes.get(&(table.clone(), k.trim().to_string()))
        {
            for w in wrap(n, 94) {
                out.push_str("# ");
                out.push_str(&w);
                out.push('\n');
            }
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}

fn wrap(s: &str, width: usize) -> Vec<String> {
    let mut lines = vec![String::new()];
    for w in s.split_whitespace() {
        let cur = lines.last_mut().expect("one line");
        if !cur.is_empty() && cur.chars().count() + 1 + w.chars().count() > width {
            lines.push(w.to_string());
        } else {
            if !cur.is_empty() {
                cur.push(' ');
            }
            cur.push_str(w);
        }
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nearest_profile_by_noise_and_bias_stability() {
        use RandomWalk::{Below, Measured};
        // 6.3e-5 rad/s/√Hz alone is nearer industrial (1.2e-4: ratio 1.9) than tactical
        // (1.2e-5: 5.3); a bias that wanders 3e-7 rad/s/√s tips it to tactical (1e-7: 3,
        // industrial 3.9e-6: 13)
        assert_eq!(nearest_profile(6.3e-5, None, None), ImuProfile::Industrial);
        assert_eq!(
            nearest_profile(6.3e-5, Some(Measured(3e-7)), None),
            ImuProfile::Tactical
        );
        assert_eq!(nearest_profile(2.5e-4, None, None), ImuProfile::Cheap);
        // 2e-5 alone is tactical (ratio 1.7 against industrial's 6), but an initial bias of
        // 1e-3 rad/s is 33 × three of tactical's turn-on σ (1e-5): ln 33 = 3.5 > ln 6 = 1.8
        assert_eq!(nearest_profile(2e-5, None, None), ImuProfile::Tactical);
        assert_eq!(
            nearest_profile(2e-5, None, Some(1e-3)),
            ImuProfile::Industrial
        );
        // a bound on the walk penalises only the profiles above it: 2.8e-6 costs industrial
        // (3.9e-6) ln 1.39 = 0.33 and tactical nothing
        assert_eq!(
            nearest_profile(6.43e-5, Some(Below(2.8e-6)), Some(4e-5)),
            ImuProfile::Industrial
        );
    }

    #[test]
    fn issue30_an_unresolved_bias_walk_does_not_pick_a_tactical_imu() {
        // the simulated 5 Hz speed bus with an industrial IMU (seed 15): three stops in 3 min,
        // density 1.228e-4 rad/s/√Hz, the rests' biases equal within their noise (bound
        // 8e-6 rad/s/√s), initial bias 1.79e-3 rad/s. Industrial scores |ln(1.2/1.228)| = 0.02;
        // tactical ln(1.228e-4/1.2e-5) = 2.33 plus ln(1.79e-3/3e-5) = 4.09 for its bias.
        // Reading "no change seen" as a zero walk chose tactical (ln(3.9e-6/1e-9) = 8.3
        // against industrial): the ESKF then took the bias for a turn at every rest, 21.7 m
        // against plain integration's 1.95 m.
        let p = nearest_profile(1.228e-4, Some(RandomWalk::Below(8e-6)), Some(1.79e-3));
        assert_eq!(p, ImuProfile::Industrial);
    }

    #[test]
    fn bias_random_walk_from_rests_by_hand() {
        let rest = |start: f64, b: f64| crate::rest::Rest {
            start_s: start,
            end_s: start + 10.0,
            duration_s: 10.0,
            samples: 100,
            gyro_range: (0, 0),
            yaw_rate_bias: b,
            yaw_rate_sigma: 1e-4,
        };
        // biases 0, 1e-5, 0, 1e-5 every 100 s: Δb² = 1e-10, noise 2·1e-8/100 = 2e-10 → 0;
        // with Δb = 1e-4: (1e-8 − 2e-10)/100 = 9.8e-11 → rw = 9.9e-6
        let small: Vec<_> = [0.0, 1e-5, 0.0, 1e-5]
            .iter()
            .enumerate()
            .map(|(k, b)| rest(100.0 * k as f64, *b))
            .collect();
        // no change beyond the noise: below √(2e-10/100) = 1.414e-6
        let Some(RandomWalk::Below(b)) = bias_random_walk(&small) else {
            panic!("{:?}", bias_random_walk(&small))
        };
        assert!((b - 2e-12f64.sqrt()).abs() < 1e-15, "{b}");
        let big: Vec<_> = [0.0, 1e-4, 0.0, 1e-4]
            .iter()
            .enumerate()
            .map(|(k, b)| rest(100.0 * k as f64, *b))
            .collect();
        let Some(RandomWalk::Measured(rw)) = bias_random_walk(&big) else {
            panic!("{:?}", bias_random_walk(&big))
        };
        assert!((rw - (9.8e-11f64).sqrt()).abs() < 1e-12, "{rw}");
        assert_eq!(bias_random_walk(&big[..3]), None);
    }

    #[test]
    fn bias_spread_of_the_rests_by_hand() {
        let rest = |b: f64| crate::rest::Rest {
            start_s: 0.0,
            end_s: 10.0,
            duration_s: 10.0,
            samples: 100,
            gyro_range: (0, 0),
            yaw_rate_bias: b,
            yaw_rate_sigma: 1e-4,
        };
        // means 1, 2, 3, 6 (×1e-5): mean 3, squared deviations 4 + 1 + 0 + 9 = 14 over
        // n − 1 = 3: σ = √(14/3)·1e-5 = 2.160e-5
        let r: Vec<_> = [1e-5, 2e-5, 3e-5, 6e-5].into_iter().map(rest).collect();
        let s = bias_spread(&r).expect("four rests");
        assert!((s - (14.0f64 / 3.0).sqrt() * 1e-5).abs() < 1e-12, "{s}");
        assert_eq!(bias_spread(&r[..2]), None);
    }
}

#[derive(serde::Serialize)]
struct Doc<'a> {
    eskf: &'a EskfConfig,
}

/// The complete, commented ESKF file, checked by the parser `fuse` uses.
pub fn eskf_toml(r: &Report, with_gnss: bool) -> Result<String, EmitError> {
    let (cfg, notes) = eskf_config(r, with_gnss);
    let body = toml::to_string(&Doc { eskf: &cfg }).map_err(|e| EmitError::Eskf(e.to_string()))?;
    let mut text = format!(
        "# ESKF for {rec}, written by `reckon inspect`.\n\
         # Every key is listed (the defaults of reckon_filter::eskf::config where the recording\n\
         # says nothing); the comments say why a key is set as it is. Use it as it is:\n\
         #\n\
         #   reckon fuse {rec} --filter eskf --config THIS_FILE{tf} -o est.tum\n",
        rec = r.recording,
        tf = if r.facts.tf_strings.is_empty() {
            ""
        } else {
            " (the --tf are in [eskf.frames])"
        }
    );
    text.push_str(&annotate(&body, &notes));
    let back = EskfConfig::from_toml_str(&text).map_err(|e| EmitError::Eskf(e.to_string()))?;
    if back != cfg {
        return Err(EmitError::Eskf(
            "the file reads back as a different configuration".into(),
        ));
    }
    Ok(text)
}

fn bools(v: &[bool; 15]) -> String {
    let s: Vec<&str> = v
        .iter()
        .map(|b| if *b { "true" } else { "false" })
        .collect();
    format!(
        "[{}, {}, {},\n{pad}{}, {}, {},\n{pad}{}, {}, {},\n{pad}{}, {}, {},\n{pad}{}, {}, {}]",
        s[0],
        s[1],
        s[2],
        s[3],
        s[4],
        s[5],
        s[6],
        s[7],
        s[8],
        s[9],
        s[10],
        s[11],
        s[12],
        s[13],
        s[14],
        pad = "                   "
    )
}

/// rl's default process noise with the rows of `ax ay az` 0: nothing the file fuses measures
/// acceleration, so the model is constant velocity (fitted accelerations would extrapolate each
/// speed reading with the last interval's change and ring through zero at stops).
fn process_noise_without_acceleration() -> String {
    use reckon_filter::model::DEFAULT_Q_DIAGONAL;
    let mut s = String::from(
        "    # rl's default process noise, without the accelerations: no input measures them,\n    \
         # so the model is constant velocity (fitted accelerations would carry a braking\n    \
         # deceleration past a stop's zero speed reading)\n    process_noise_covariance: [\n",
    );
    for (i, q) in DEFAULT_Q_DIAGONAL.iter().enumerate() {
        let q = if (12..15).contains(&i) { 0.0 } else { *q };
        let row: Vec<String> = (0..DEFAULT_Q_DIAGONAL.len())
            .map(|j| if j == i { format!("{q}") } else { "0.0".into() })
            .collect();
        let end = if i + 1 == DEFAULT_Q_DIAGONAL.len() {
            ""
        } else {
            ","
        };
        s.push_str(&format!("      {}{end}\n", row.join(", ")));
    }
    s.push_str("    ]\n");
    s
}

/// A robot_localization EKF file fusing only the measured fields (wheel odometry twist and
/// IMU rates; GNSS through `fuse --navsat`), checked by the parser `fuse` uses.
pub fn rl_yaml(r: &Report) -> Result<String, EmitError> {
    let f = &r.facts;
    let mut s = String::new();
    s.push_str(&format!(
        "# robot_localization EKF for {rec}, written by `reckon inspect`: it fuses only the\n\
         # fields the recording measures (see `reckon inspect` for each field's verdict).\n\
         #\n\
         #   reckon fuse {rec} --config THIS_FILE{tf} -o est.tum\n\
         #\n\
         # The rl filters have no gyro-bias state: a bias the recording shows at rest integrates\n\
         # into the heading (the ESKF file inspect writes removes it).\n",
        rec = r.recording,
        tf = f
            .tf_strings
            .iter()
            .map(|t| format!(" --tf \"{t}\""))
            .collect::<String>()
    ));
    let freq = f.imu_rate_hz.map_or(30.0, |h| h.clamp(10.0, 50.0));
    s.push_str("ekf_filter_node:\n  ros__parameters:\n");
    s.push_str(&format!(
        "    # publish rate (Hz): the IMU's rate, between 10 and 50\n    frequency: {freq:.1}\n"
    ));
    s.push_str(
        "    # a ground vehicle: z, roll, pitch and their rates held at 0\n    two_d_mode: true\n",
    );
    s.push_str(&format!(
        "    map_frame: map\n    odom_frame: odom\n    base_link_frame: {}\n    world_frame: odom\n",
        f.base_link
    ));
    let mut n = 0;
    if let Some(w) = &r.streams.wheel
        && f.wheel_vx
    {
        let mut m = [false; 15];
        m[6] = true;
        m[7] = f.wheel_vy;
        m[8] = f.wheel_vz;
        m[11] = f.wheel_yaw_rate;
        s.push_str(&format!(
            "    # {w}: vx{}{}{} (the pose and the other rates are not fused)\n",
            if f.wheel_vy {
                ", vy (0: the non-holonomic constraint)"
            } else {
                ""
            },
            if f.wheel_vz { ", vz" } else { "" },
            if f.wheel_yaw_rate {
                ", vyaw"
            } else {
                "; vyaw is not measured"
            }
        ));
        let kind = if f.wheel_is_odometry { "odom" } else { "twist" };
        s.push_str(&format!(
            "    {kind}0: {w}\n    {kind}0_config: {}\n",
            bools(&m)
        ));
        n += 1;
    }
    if let Some(i) = &r.streams.imu
        && f.gyro
    {
        let mut m = [false; 15];
        // the mask is in the IMU frame and rotated with the data: all three rates, so the
        // one that becomes base yaw rate under the mount is on
        m[9] = true;
        m[10] = true;
        m[11] = true;
        m[5] = false;
        s.push_str(&format!(
            "    # {i}: the angular velocity (all three axes: the mask is rotated with the mount);\n    # {}\n",
            if f.orientation {
                "its orientation is not fused (an absolute yaw would need a magnetometer you trust)"
            } else {
                "it publishes no orientation"
            }
        ));
        s.push_str(&format!("    imu0: {i}\n    imu0_config: {}\n", bools(&m)));
        s.push_str("    imu0_remove_gravitational_acceleration: true\n");
        n += 1;
    }
    if n == 0 {
        return Err(EmitError::NothingToFuse(
            "the recording measures nothing an rl filter can fuse (no wheel speed, no gyro)".into(),
        ));
    }
    s.push_str(&process_noise_without_acceleration());
    if r.gnss.is_some() {
        s.push_str(&format!(
            "    # GNSS ({}): rl fuses it as odometry/gps from navsat_transform; add\n    # `--navsat navsat.yaml --gnss-topic {}` to fuse, or `--sensors …+gnss`\n",
            r.streams.gnss.as_deref().unwrap_or(""),
            r.streams.gnss.as_deref().unwrap_or("")
        ));
    }
    reckon_filter::FilterConfig::from_rl_yaml_node(&s, None)
        .map_err(|e| EmitError::Rl(e.to_string()))?;
    Ok(s)
}
