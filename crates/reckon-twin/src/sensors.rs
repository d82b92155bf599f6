//! The sensors as recorded: the gyro's noise density, bias and bias instability from the
//! rests (Allan deviation where a rest is long enough), the speed's scale error, noise and
//! quantisation against the reference, the GNSS noise, outlier bursts, reported σ and
//! availability against the reference. Plain functions over arrays, no I/O.

use crate::route::Track;
use reckon_inspect::signal::Series;

/// A rest long enough for the Allan deviation's minimum (s).
pub const ALLAN_MIN_REST_S: f64 = 200.0;

/// The gyro at rest, in the IMU's own axes.
#[derive(Debug, Clone, PartialEq)]
pub struct GyroAtRest {
    /// Mean per axis over the rest used (rad/s), and its standard error.
    pub bias: [f64; 3],
    pub bias_se: [f64; 3],
    /// White-noise density (rad/s/√Hz) from the successive differences, and its relative
    /// standard error.
    pub noise_density: f64,
    pub noise_density_rel_se: f64,
    /// From the Allan deviation of the longest rest when ≥ [`ALLAN_MIN_REST_S`]: ADEV(1 s)
    /// (another estimate of the density), the minimum / 0.664 (bias instability) and the τ
    /// of the minimum.
    pub allan_density: Option<f64>,
    pub bias_instability: Option<f64>,
    pub tau_min_s: Option<f64>,
    /// When the Allan deviation still falls at its longest τ: that τ and the deviation there
    /// (bounds: bias instability ≤ σ/0.664, rate random walk ≤ σ·√(3/τ)).
    pub still_falling_at: Option<(f64, f64)>,
    /// Spread (σ) of the vertical-axis means over all rests (the bias's variation).
    pub bias_spread_z: Option<f64>,
    /// Seconds from the first rest's start to the last rest's end.
    pub rests_span_s: f64,
    pub rest_used_s: f64,
    pub rests: usize,
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, var.sqrt())
}

/// The gyro over the rests `ranges` (index ranges into `gyro`, sampled at `rate_hz`); the bias
/// is the mean over `bias_range` (the initial rest, else the longest).
pub fn gyro_at_rest(
    gyro: &[Vec<f64>; 3],
    rate_hz: f64,
    ranges: &[(usize, usize)],
    bias_range: (usize, usize),
) -> Option<GyroAtRest> {
    let (a, b) = bias_range;
    if b <= a + 5 || b > gyro[0].len() {
        return None;
    }
    let mut bias = [0.0; 3];
    let mut bias_se = [0.0; 3];
    for k in 0..3 {
        let (m, s) = mean_std(&gyro[k][a..b]);
        bias[k] = m;
        bias_se[k] = s / ((b - a) as f64).sqrt();
    }
    // white noise from successive differences (a slow bias drift cancels), all axes, all rests
    let mut d2 = 0.0;
    let mut n = 0usize;
    for &(i, j) in ranges {
        for axis in gyro {
            for w in axis[i..j].windows(2) {
                d2 += (w[1] - w[0]).powi(2);
                n += 1;
            }
        }
    }
    if n < 10 {
        return None;
    }
    let sigma = (d2 / n as f64 / 2.0).sqrt();
    let noise_density = sigma / rate_hz.sqrt();
    // Allan deviation of the longest rest, averaged over the three axes
    let longest = ranges.iter().copied().max_by_key(|r| r.1 - r.0)?;
    let len_s = (longest.1 - longest.0) as f64 / rate_hz;
    let (mut allan_density, mut bias_instability, mut tau_min_s) = (None, None, None);
    let mut still_falling_at = None;
    if len_s >= ALLAN_MIN_REST_S {
        let m_max = (longest.1 - longest.0) / 10;
        let ms = reckon_sim::allan::log_cluster_sizes(m_max, 10);
        let curves: Vec<Vec<(f64, f64)>> = (0..3)
            .map(|k| {
                reckon_sim::allan::allan_deviation(&gyro[k][longest.0..longest.1], rate_hz, &ms)
            })
            .collect();
        let avg: Vec<(f64, f64)> = (0..curves[0].len())
            .map(|i| {
                let tau = curves[0][i].0;
                let v = (0..3).map(|k| curves[k][i].1.powi(2)).sum::<f64>() / 3.0;
                (tau, v.sqrt())
            })
            .collect();
        // ADEV(1 s) by log interpolation
        let at1 = avg
            .windows(2)
            .find(|w| w[0].0 <= 1.0 && w[1].0 >= 1.0)
            .map(|w| {
                let u = (1.0f64.ln() - w[0].0.ln()) / (w[1].0.ln() - w[0].0.ln());
                (w[0].1.ln() + u * (w[1].1.ln() - w[0].1.ln())).exp()
            });
        allan_density = at1;
        if let Some((i, min)) = avg
            .iter()
            .enumerate()
            .min_by(|x, y| x.1.1.total_cmp(&y.1.1))
            .map(|(i, p)| (i, p.1))
            // a minimum at the longest τ is not a floor: the curve still falls there
            && i + 1 < avg.len()
        {
            bias_instability = Some(min / 0.664);
            tau_min_s = Some(avg[i].0);
        } else {
            still_falling_at = avg.last().copied();
        }
    }
    let means: Vec<f64> = ranges
        .iter()
        .filter(|r| r.1 > r.0 + 5)
        .map(|&(i, j)| gyro[2][i..j].iter().sum::<f64>() / (j - i) as f64)
        .collect();
    let bias_spread_z = (means.len() >= 3).then(|| mean_std(&means).1);
    Some(GyroAtRest {
        bias,
        bias_se,
        noise_density,
        noise_density_rel_se: 1.0 / (2.0 * (n as f64 - 1.0)).sqrt(),
        allan_density,
        bias_instability,
        tau_min_s,
        still_falling_at,
        bias_spread_z,
        rests_span_s: match (
            ranges.iter().map(|r| r.0).min(),
            ranges.iter().map(|r| r.1).max(),
        ) {
            (Some(first), Some(last)) if last > first => (last - first) as f64 / rate_hz,
            _ => 0.0,
        },
        rest_used_s: (b - a) as f64 / rate_hz,
        rests: ranges.len(),
    })
}

/// The vertical gyro's scale error against the heading changes of the reference (its own
/// orientations: a course from positions is not the heading in a turn, where the reference
/// point slips sideways and a 1 Hz chord cuts the arc).
#[derive(Debug, Clone, PartialEq)]
pub struct GyroScale {
    /// `∫(ω − b) dt = (1 + scale_error)·Δψ_ref` over the windows (least squares through the
    /// origin), its standard error, the windows used and their total |Δψ_ref| (rad).
    pub scale_error: f64,
    pub scale_error_se: f64,
    pub windows: usize,
    pub turned_rad: f64,
}

/// Length of the windows the gyro scale is measured over (s): long, so that what happens at a
/// window's ends (the sample timing of a 10 Hz gyro against a 1 Hz reference in a turn) is
/// small against the heading change inside (on Kingston the estimate moves from +0.78 % at
/// 2 s windows to −0.15 % at 60 s, and stays there at 120 s).
pub const GYRO_SCALE_WINDOW_S: f64 = 60.0;

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// The vertical gyro `wz` (rad/s, in base_link, at the times `t`) less `bias`, integrated over
/// consecutive windows of [`GYRO_SCALE_WINDOW_S`] whose ends both have a reference heading,
/// against the heading's change; `None` without headings, with fewer than 10 windows or less
/// than a full turn in all.
pub fn gyro_scale(t: &[f64], wz: &[f64], bias: f64, reference: &Track) -> Option<GyroScale> {
    if t.len() < 2 || t.len() != wz.len() || reference.t.len() < 2 {
        return None;
    }
    // the running integral of ω − b at each sample (trapezoid)
    let mut cum = vec![0.0; t.len()];
    for k in 1..t.len() {
        cum[k] = cum[k - 1] + 0.5 * (wz[k] + wz[k - 1] - 2.0 * bias) * (t[k] - t[k - 1]);
    }
    let at = |x: f64| -> Option<f64> {
        if x < t[0] || x > t[t.len() - 1] {
            return None;
        }
        let k = t.partition_point(|&s| s <= x).clamp(1, t.len() - 1);
        let u = (x - t[k - 1]) / (t[k] - t[k - 1]);
        Some(cum[k - 1] + u * (cum[k] - cum[k - 1]))
    };
    // the reference's heading, continuous (unwrapped), between samples at most 3 s apart
    let n = reference.t.len();
    if reference.yaw.len() != n {
        return None;
    }
    let mut uy = reference.yaw.clone();
    for k in 1..n {
        uy[k] = uy[k - 1] + wrap(reference.yaw[k] - reference.yaw[k - 1]);
    }
    let heading = |x: f64| -> Option<f64> {
        if x < reference.t[0] || x > reference.t[n - 1] {
            return None;
        }
        let k = reference.t.partition_point(|&s| s <= x).clamp(1, n - 1);
        let (t0, t1) = (reference.t[k - 1], reference.t[k]);
        if t1 - t0 > 3.0 {
            return None;
        }
        let u = if t1 > t0 { (x - t0) / (t1 - t0) } else { 0.0 };
        Some(uy[k - 1] + u * (uy[k] - uy[k - 1]))
    };
    let (mut sxy, mut sxx, mut pairs) = (0.0, 0.0, Vec::new());
    let mut a = reference.t[0].max(t[0]);
    let end = reference.t[reference.t.len() - 1].min(t[t.len() - 1]);
    while a + GYRO_SCALE_WINDOW_S <= end {
        let b = a + GYRO_SCALE_WINDOW_S;
        if let (Some(ca), Some(cb), Some(ga), Some(gb)) = (heading(a), heading(b), at(a), at(b)) {
            let x = cb - ca;
            let y = gb - ga;
            sxy += x * y;
            sxx += x * x;
            pairs.push((x, y));
        }
        a = b;
    }
    let turned: f64 = pairs.iter().map(|p| p.0.abs()).sum();
    if pairs.len() < 10 || turned < std::f64::consts::TAU || sxx <= 0.0 {
        return None;
    }
    let k = sxy / sxx;
    let res2: f64 = pairs.iter().map(|(x, y)| (y - k * x).powi(2)).sum();
    Some(GyroScale {
        scale_error: k - 1.0,
        scale_error_se: (res2 / (pairs.len() as f64 - 1.0) / sxx).sqrt(),
        windows: pairs.len(),
        turned_rad: turned,
    })
}

/// The speed signal against the reference.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedFit {
    /// `speed = (1 + scale_error)·v_ref + noise` while moving (v_ref > 1 m/s).
    pub scale_error: f64,
    pub scale_error_se: f64,
    pub noise_mps: f64,
    pub pairs: usize,
    /// The integrated speed over the reference's path length in the same time, − 1: the
    /// distance scale error (it also counts what a slow speed signal misses, e.g. a car
    /// creeping while a 1 Hz speed reads 0).
    pub distance_scale_error: Option<f64>,
    /// The step the values are multiples of (m/s), if any.
    pub quantization_mps: Option<f64>,
}

/// The reference's speed at `t`: distance over the samples 0.5 s either side (interpolated).
pub fn reference_speed(reference: &Track, t: f64) -> Option<f64> {
    let (a, b) = (
        reference_at(reference, t - 0.5)?,
        reference_at(reference, t + 0.5)?,
    );
    Some(((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt())
}

/// The speed's scale error (least squares through the origin), noise and quantisation.
pub fn speed_fit(speed: &Series, reference: &Track) -> Option<SpeedFit> {
    let mut pairs = Vec::new();
    for (t, v) in speed.t.iter().zip(&speed.v) {
        if let Some(r) = reference_speed(reference, *t)
            && r > 1.0
            && v.is_finite()
        {
            pairs.push((*v, r));
        }
    }
    if pairs.len() < 10 {
        return None;
    }
    let sxy: f64 = pairs.iter().map(|(v, r)| v * r).sum();
    let sxx: f64 = pairs.iter().map(|(_, r)| r * r).sum();
    let k = sxy / sxx;
    let res: Vec<f64> = pairs.iter().map(|(v, r)| v - k * r).collect();
    let noise = (res.iter().map(|e| e * e).sum::<f64>() / (res.len() as f64 - 1.0)).sqrt();
    // distance: trapezoid of the speed, and the reference's path, over the common time span
    let (ta, tb) = (
        speed.t.first()?.max(*reference.t.first()?),
        speed.t.last()?.min(*reference.t.last()?),
    );
    let mut dist = 0.0;
    for (w, v) in speed.t.windows(2).zip(speed.v.windows(2)) {
        if w[0] >= ta && w[1] <= tb && v[0].is_finite() && v[1].is_finite() {
            dist += 0.5 * (v[0] + v[1]) * (w[1] - w[0]);
        }
    }
    let mut path = 0.0;
    for (w, p) in reference.t.windows(2).zip(reference.xy.windows(2)) {
        if w[0] >= ta && w[1] <= tb {
            path += ((p[1][0] - p[0][0]).powi(2) + (p[1][1] - p[0][1]).powi(2)).sqrt();
        }
    }
    Some(SpeedFit {
        distance_scale_error: (path > 100.0).then(|| dist / path - 1.0),
        scale_error: k - 1.0,
        scale_error_se: noise / sxx.sqrt(),
        noise_mps: noise,
        pairs: pairs.len(),
        quantization_mps: quantization(&speed.v),
    })
}

/// The step the nonzero values are whole multiples of (within 1e-6 relative), if they all are
/// and it is the smallest difference between two distinct values.
pub fn quantization(v: &[f64]) -> Option<f64> {
    let mut u: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    u.sort_by(f64::total_cmp);
    u.dedup();
    if u.len() < 5 {
        return None;
    }
    let q = u
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    if !(q.is_finite() && q > 1e-6) {
        return None;
    }
    let all = u.iter().all(|x| {
        let r = x / q;
        (r - r.round()).abs() < 1e-6 * r.abs().max(1.0)
    });
    all.then_some(q)
}

/// GNSS fixes against the reference.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GnssFit {
    /// The inlier errors' correlation between consecutive fixes (per axis, pooled).
    pub lag1_correlation: Option<f64>,
    /// The Gauss–Markov correlation time that correlation gives, `−Δt / ln ρ` (s); `None`
    /// unless 0 < ρ < 1.
    pub correlation_s: Option<f64>,
    /// The fixes' frame's offset onto the reference (median of reference − fix), m.
    pub offset_m: [f64; 2],
    pub matched: usize,
    /// Horizontal RMS, median and maximum error of all matched fixes (m).
    pub rms_m: f64,
    pub median_m: f64,
    pub max_m: f64,
    /// Per-axis σ of the inliers (m).
    pub inlier_sigma_m: f64,
    /// Outliers: error beyond [`OUTLIER_SIGMAS`] inlier σ (horizontal).
    pub outlier_fraction: f64,
    pub bursts: usize,
    pub mean_burst_s: f64,
    pub burst_probability: f64,
    /// Per-axis σ of the outliers' extra error (m).
    pub outlier_sigma_m: f64,
    /// The RMS the twin's model gives: √((1 − f)·2σ² + f·2(σ² + σ_o²)).
    pub model_rms_m: f64,
    /// Consecutive inlier fixes while the reference stands (both below
    /// [`crate::route::STOP_SPEED_MPS`]), and the per-axis RMS of the error's change between
    /// them (m).
    pub rest_pairs: usize,
    pub rest_step_m: Option<f64>,
    /// The error's correlation from one fix to the next at rest, `1 − step² / (2σ²)` (σ the
    /// inliers' stationary σ: a Gauss–Markov error changes by `2σ²(1 − ρ)` in variance per
    /// fix), and the correlation time it gives, `−Δt / ln ρ` (s); `None` with fewer than
    /// [`MIN_REST_PAIRS`] pairs or unless 0 < ρ < 1. While it is known, `lag1_correlation`
    /// and `correlation_s` are those of the moving fixes only.
    pub rest_lag1_correlation: Option<f64>,
    pub rest_correlation_s: Option<f64>,
}

/// Fewest consecutive fix pairs at rest for the error's correlation at rest.
pub const MIN_REST_PAIRS: usize = 10;

/// A fix further than this many inlier σ (per axis, as a horizontal distance √2·σ·k) is an
/// outlier.
pub const OUTLIER_SIGMAS: f64 = 5.0;

/// The reference's position at `t` (linear between samples at most 3 s apart).
pub fn reference_at(reference: &Track, t: f64) -> Option<[f64; 2]> {
    let n = reference.t.len();
    if n < 2 || t < reference.t[0] || t > reference.t[n - 1] {
        return None;
    }
    let k = reference.t.partition_point(|&s| s <= t).clamp(1, n - 1);
    let (t0, t1) = (reference.t[k - 1], reference.t[k]);
    if t1 - t0 > 3.0 {
        return None;
    }
    let u = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
    let (a, b) = (reference.xy[k - 1], reference.xy[k]);
    Some([a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])])
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// The fixes `fixes` (t, local x, y) against the reference, at rate `rate_hz`.
pub fn gnss_fit(fixes: &Track, reference: &Track, rate_hz: f64) -> Option<GnssFit> {
    let mut d = Vec::new();
    for (t, p) in fixes.t.iter().zip(&fixes.xy) {
        if let Some(r) = reference_at(reference, *t) {
            d.push((*t, [r[0] - p[0], r[1] - p[1]]));
        }
    }
    if d.len() < 10 {
        return None;
    }
    let off = [
        median(d.iter().map(|x| x.1[0]).collect())?,
        median(d.iter().map(|x| x.1[1]).collect())?,
    ];
    let e: Vec<(f64, f64)> = d
        .iter()
        .map(|(t, x)| {
            (
                *t,
                ((x[0] - off[0]).powi(2) + (x[1] - off[1]).powi(2)).sqrt(),
            )
        })
        .collect();
    let n = e.len() as f64;
    let rms = (e.iter().map(|x| x.1 * x.1).sum::<f64>() / n).sqrt();
    let med = median(e.iter().map(|x| x.1).collect())?;
    let max = e.iter().map(|x| x.1).fold(0.0, f64::max);
    // robust σ per axis from the median horizontal error (Rayleigh: median = σ√(2 ln 2))
    let mut sigma = med / (2.0 * std::f64::consts::LN_2).sqrt();
    let mut outlier = vec![false; e.len()];
    for _ in 0..3 {
        let gate = OUTLIER_SIGMAS * sigma * std::f64::consts::SQRT_2;
        for (k, x) in e.iter().enumerate() {
            outlier[k] = x.1 > gate;
        }
        let inl: Vec<f64> = e
            .iter()
            .zip(&outlier)
            .filter(|(_, o)| !**o)
            .map(|(x, _)| x.1 * x.1)
            .collect();
        if inl.is_empty() {
            break;
        }
        sigma = (inl.iter().sum::<f64>() / inl.len() as f64 / 2.0).sqrt();
    }
    let n_out = outlier.iter().filter(|o| **o).count();
    let f = n_out as f64 / n;
    // bursts: runs of outliers, consecutive fixes at most 1.5 periods apart
    let period = 1.0 / rate_hz;
    let mut bursts = 0usize;
    let mut burst_fixes = 0usize;
    for k in 0..e.len() {
        if outlier[k] {
            burst_fixes += 1;
            let joined = k > 0 && outlier[k - 1] && e[k].0 - e[k - 1].0 <= 1.5 * period;
            if !joined {
                bursts += 1;
            }
        }
    }
    let mean_burst_s = if bursts > 0 {
        burst_fixes as f64 / bursts as f64 * period
    } else {
        0.0
    };
    let clean = e.len() - n_out;
    let burst_probability = if clean > 0 {
        bursts as f64 / clean as f64
    } else {
        0.0
    };
    let out_ms: f64 = if n_out > 0 {
        e.iter()
            .zip(&outlier)
            .filter(|(_, o)| **o)
            .map(|(x, _)| x.1 * x.1)
            .sum::<f64>()
            / n_out as f64
    } else {
        0.0
    };
    let outlier_sigma = ((out_ms / 2.0) - sigma * sigma).max(0.0).sqrt();
    let model_rms = ((1.0 - f) * 2.0 * sigma * sigma
        + f * 2.0 * (sigma * sigma + outlier_sigma * outlier_sigma))
        .sqrt();
    // at rest a receiver's error all but freezes: its change from one fix to the next while
    // the reference stands, against the stationary σ, gives the correlation there
    let standing =
        |t: f64| reference_speed(reference, t).is_some_and(|v| v < crate::route::STOP_SPEED_MPS);
    let pair_ok = |k: usize| !(outlier[k] || outlier[k - 1] || d[k].0 - d[k - 1].0 > 1.5 * period);
    let rest: Vec<bool> = d.iter().map(|x| standing(x.0)).collect();
    let (mut step2, mut rest_pairs) = (0.0, 0usize);
    for k in 1..d.len() {
        if pair_ok(k) && rest[k] && rest[k - 1] {
            for a in 0..2 {
                step2 += (d[k].1[a] - d[k - 1].1[a]).powi(2);
            }
            rest_pairs += 1;
        }
    }
    let rest_step = (rest_pairs > 0).then(|| (step2 / (2 * rest_pairs) as f64).sqrt());
    let rest_rho = rest_step
        .filter(|_| rest_pairs >= MIN_REST_PAIRS && sigma > 0.0)
        .map(|s| 1.0 - s * s / (2.0 * sigma * sigma));
    let rest_correlation_s = rest_rho
        .filter(|r| *r > 0.0 && *r < 1.0)
        .map(|r| -period / r.ln());
    // the inlier errors' correlation from one fix to the next (per axis, pooled): a receiver's
    // error varies slowly; T = −Δt / ln ρ (of the moving fixes when the rest has its own)
    let (mut num, mut den) = (0.0, 0.0);
    for k in 1..d.len() {
        if !pair_ok(k) || (rest_correlation_s.is_some() && (rest[k] || rest[k - 1])) {
            continue;
        }
        for (a, o) in off.iter().enumerate() {
            let (x0, x1) = (d[k - 1].1[a] - o, d[k].1[a] - o);
            num += x0 * x1;
            den += 0.5 * (x0 * x0 + x1 * x1);
        }
    }
    let lag1 = (den > 0.0).then(|| num / den);
    let correlation_s = lag1
        .filter(|r| *r > 0.0 && *r < 1.0)
        .map(|r| -period / r.ln());
    Some(GnssFit {
        lag1_correlation: lag1,
        correlation_s,
        offset_m: off,
        matched: e.len(),
        rms_m: rms,
        median_m: med,
        max_m: max,
        inlier_sigma_m: sigma,
        outlier_fraction: f,
        bursts,
        mean_burst_s,
        burst_probability,
        outlier_sigma_m: outlier_sigma,
        model_rms_m: model_rms,
        rest_pairs,
        rest_step_m: rest_step,
        rest_lag1_correlation: rest_rho,
        rest_correlation_s,
    })
}

/// The σ a receiver reports per fix against the fixes' actual error (for the simulator's
/// `[gnss.reported_sigma]`): the reported σ's distribution and correlation time, and how the
/// inliers' error scales with it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ReportedSigmaFit {
    /// Fixes with a reported σ (all, for the distribution and the correlation).
    pub fixes: usize,
    /// e to the mean of ln σ (m), and the standard deviation of ln σ.
    pub median_m: f64,
    pub log_spread: f64,
    /// Its uncertainty, `s / √(2 n_eff)`, `n_eff = n (1 − ρ) / (1 + ρ)`.
    pub log_spread_uncertainty: f64,
    /// The 10th and 90th percentiles of the reported σ (m).
    pub p10_m: f64,
    pub p90_m: f64,
    /// ln σ's correlation from one fix to the next (consecutive fixes at most 1.5 periods
    /// apart) and the correlation time it gives, `−Δt / ln ρ` (s); `None` unless 0 < ρ < 1.
    pub lag1_correlation: f64,
    pub correlation_s: Option<f64>,
    /// ln σ's correlation 10 and 60 fixes apart (against `ρ^10`, `ρ^60` of the model).
    pub lag10_correlation: Option<f64>,
    pub lag60_correlation: Option<f64>,
    /// The inliers' axes (x and y of each fix, each with its own reported σ) in
    /// [`SIGMA_BINS`] bins of equal count by reported σ: each bin's geometric mean reported σ,
    /// RMS error on those axes against the reference and count of axis values.
    pub bins: Vec<SigmaBin>,
    /// The slope of ln(bin RMS) on ln(bin σ): the error's σ ∝ σ_reported^exponent, with the
    /// slope's standard error.
    pub error_exponent: f64,
    pub error_exponent_uncertainty: f64,
    /// The inliers' error σ per axis at the median reported σ (m): `√(Σ e² / Σ (σ /
    /// median)^(2·exponent))` over the inliers' axes, so the model keeps their mean square
    /// error.
    pub noise_at_median_m: f64,
    /// The inliers' error in units of their reported σ: per-axis RMS of `e / σ`.
    pub normalized_rms: f64,
    /// The mean and the standard deviation of `½ ln(σ_along/σ_across)` of the moving fixes
    /// (the reported σ along the reference's direction of travel and across it; 0 and 0 with
    /// fewer than [`MIN_SIGMA_FIXES`] such fixes).
    pub log_anisotropy_mean: f64,
    pub log_anisotropy_spread: f64,
    /// The receiver's solution changes at some fixes only (its σ changes; between changes σ
    /// and the error stay): pairs of consecutive moving fixes whose σ changed and stayed.
    pub change_pairs: usize,
    pub steady_pairs: usize,
    /// The change chain over the moving fixes, when at least [`MIN_STEADY_FRACTION`] of their
    /// pairs keep σ: P(change | no change at the fix before), P(change | a change before).
    pub change_probability: Option<f64>,
    pub change_repeat_probability: Option<f64>,
    /// ln σ's correlation across a change (the chain's Gauss–Markov step).
    pub log_change_correlation: Option<f64>,
    /// The inliers' error (in units of the model's error σ) correlation across a change, over
    /// this many pairs of moving inliers.
    pub error_change_correlation: Option<f64>,
    pub error_change_pairs: usize,
    /// Median per-axis change of the inliers' error between consecutive moving fixes whose σ
    /// stayed, and whose σ changed (m).
    pub steady_step_m: Option<f64>,
    pub change_step_m: Option<f64>,
    /// The σ the outliers report against the inliers' (geometric means), over this many
    /// outliers; `None` with fewer than [`MIN_OUTLIER_FIXES`].
    pub outlier_sigma_ratio: Option<f64>,
    pub outlier_fixes: usize,
}

/// Fewest outliers with a reported σ for [`ReportedSigmaFit::outlier_sigma_ratio`].
pub const MIN_OUTLIER_FIXES: usize = 10;

/// Least share of moving fix pairs that keep their σ for the change chain: below it the
/// solution changes at (nearly) every fix.
pub const MIN_STEADY_FRACTION: f64 = 0.1;

/// A change of ln σ from one fix to the next up to this is none: within one solution a
/// receiver's σ drifts (the Kingston car's by 0.001–0.1 % per fix), at a change it jumps (by
/// 10–100 %); between the two modes its changes are fewest around 1–3 %.
pub const SIGMA_SAME: f64 = 0.01;

/// One bin of [`ReportedSigmaFit::bins`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SigmaBin {
    pub sigma_m: f64,
    pub rms_m: f64,
    pub fixes: usize,
}

/// Bins of the inliers by reported σ for [`ReportedSigmaFit::error_exponent`].
pub const SIGMA_BINS: usize = 10;

/// Below this spread of ln σ a receiver reports one σ: no model of a varying one.
pub const MIN_LOG_SPREAD: f64 = 0.02;

/// Fewest fixes with a reported σ for [`reported_sigma_fit`].
pub const MIN_SIGMA_FIXES: usize = 10 * SIGMA_BINS;

fn lag_correlation(a: &[f64], ok: &[bool], lag: usize) -> Option<f64> {
    let (mut num, mut den) = (0.0, 0.0);
    for k in lag..a.len() {
        if (k - lag + 1..=k).all(|j| ok[j]) {
            num += a[k] * a[k - lag];
            den += 0.5 * (a[k] * a[k] + a[k - lag] * a[k - lag]);
        }
    }
    (den > 0.0).then(|| num / den)
}

/// The reported σ on the x and y axes `sigma_xy` of each fix of `fixes` (m; a non-finite or
/// non-positive value: none reported; the fix's σ is their geometric mean) against the
/// reference, with `fit` (the same fixes' [`gnss_fit`]) for the frame offset and the
/// outliers: the distribution and correlation of ln σ, the error's exponent per axis, the
/// change chain and the anisotropy along and across the direction of travel. `None` with
/// fewer than [`MIN_SIGMA_FIXES`] reported σ or inliers matched, or a spread of ln σ below
/// [`MIN_LOG_SPREAD`] (a constant σ).
pub fn reported_sigma_fit(
    fixes: &Track,
    sigma_xy: &[[f64; 2]],
    reference: &Track,
    fit: &GnssFit,
    rate_hz: f64,
) -> Option<ReportedSigmaFit> {
    let period = 1.0 / rate_hz;
    let n_fix = fixes.t.len().min(sigma_xy.len());
    let known = |k: usize| sigma_xy[k].iter().all(|s| s.is_finite() && *s > 0.0);
    // the fix's σ: the geometric mean of its axes'
    let sigma: Vec<f64> = (0..n_fix)
        .map(|k| {
            if known(k) {
                (sigma_xy[k][0] * sigma_xy[k][1]).sqrt()
            } else {
                f64::NAN
            }
        })
        .collect();
    let mut t = Vec::new();
    let mut ls = Vec::new();
    let mut an = Vec::new();
    for (k, sk) in sigma.iter().enumerate() {
        if known(k) {
            t.push(fixes.t[k]);
            ls.push(sk.ln());
        }
    }
    let n = ls.len();
    if n < MIN_SIGMA_FIXES {
        return None;
    }
    let mean = ls.iter().sum::<f64>() / n as f64;
    let spread = (ls.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
    if spread < MIN_LOG_SPREAD {
        return None;
    }
    let a: Vec<f64> = ls.iter().map(|x| x - mean).collect();
    let ok: Vec<bool> = (0..n)
        .map(|k| k > 0 && t[k] - t[k - 1] <= 1.5 * period)
        .collect();
    let rho = lag_correlation(&a, &ok, 1)?;
    let correlation_s = (rho > 0.0 && rho < 1.0).then(|| -period / rho.ln());
    let r = rho.clamp(0.0, 0.999);
    let n_eff = (n as f64 * (1.0 - r) / (1.0 + r)).max(1.0);
    let mut sorted: Vec<f64> = ls.iter().map(|x| x.exp()).collect();
    sorted.sort_by(f64::total_cmp);
    let pct = |q: f64| sorted[((q * (n - 1) as f64).round() as usize).min(n - 1)];
    let median_m = mean.exp();
    // the reported σ along the direction of travel and across it (the reference's heading
    // where it moves at least 1 m/s; the covariance taken as diagonal on the source's axes)
    for (k, sxy) in sigma_xy.iter().enumerate().take(n_fix) {
        if !known(k) {
            continue;
        }
        let t0 = fixes.t[k];
        let (Some(a), Some(b)) = (
            reference_at(reference, t0 - 0.5),
            reference_at(reference, t0 + 0.5),
        ) else {
            continue;
        };
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        if dx.hypot(dy) < 1.0 {
            continue;
        }
        let h = dy.atan2(dx);
        let (s, c) = h.sin_cos();
        let v = sxy.map(|x| x * x);
        let along = c * c * v[0] + s * s * v[1];
        let across = s * s * v[0] + c * c * v[1];
        an.push(0.25 * (along / across).ln());
    }
    let (log_anisotropy_mean, log_anisotropy_spread) = if an.len() >= MIN_SIGMA_FIXES {
        let m = an.iter().sum::<f64>() / an.len() as f64;
        let sd = (an.iter().map(|x| (x - m).powi(2)).sum::<f64>() / an.len() as f64).sqrt();
        (m, sd)
    } else {
        (0.0, 0.0)
    };
    // the inliers' error against the reference on each axis, by that axis's reported σ
    let gate = OUTLIER_SIGMAS * fit.inlier_sigma_m * std::f64::consts::SQRT_2;
    let mut pts: Vec<(f64, f64)> = Vec::new(); // (σ of an axis, e² on it)
    let (mut ln_in, mut ln_out) = (Vec::new(), Vec::new()); // ln σ of inliers and outliers
    for (k, sxy) in sigma_xy.iter().enumerate().take(n_fix) {
        if !known(k) {
            continue;
        }
        let Some(r) = reference_at(reference, fixes.t[k]) else {
            continue;
        };
        let p = fixes.xy[k];
        let e = [r[0] - p[0] - fit.offset_m[0], r[1] - p[1] - fit.offset_m[1]];
        if e[0].hypot(e[1]) <= gate {
            for (sa, ea) in sxy.iter().zip(e) {
                pts.push((*sa, ea * ea));
            }
            ln_in.push(sigma[k].ln());
        } else {
            ln_out.push(sigma[k].ln());
        }
    }
    let geo = |v: &[f64]| (v.iter().sum::<f64>() / v.len() as f64).exp();
    let outlier_sigma_ratio = (ln_out.len() >= MIN_OUTLIER_FIXES && !ln_in.is_empty())
        .then(|| geo(&ln_out) / geo(&ln_in));
    if pts.len() < MIN_SIGMA_FIXES {
        return None;
    }
    pts.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut bins = Vec::new();
    let m = pts.len();
    for b in 0..SIGMA_BINS {
        let part = &pts[b * m / SIGMA_BINS..(b + 1) * m / SIGMA_BINS];
        let c = part.len() as f64;
        bins.push(SigmaBin {
            sigma_m: (part.iter().map(|x| x.0.ln()).sum::<f64>() / c).exp(),
            rms_m: (part.iter().map(|x| x.1).sum::<f64>() / c).sqrt(),
            fixes: part.len(),
        });
    }
    // least squares of ln RMS on ln σ over the bins (a bin without error carries no slope)
    let xy: Vec<(f64, f64)> = bins
        .iter()
        .filter(|b| b.rms_m > 0.0)
        .map(|b| (b.sigma_m.ln(), b.rms_m.ln()))
        .collect();
    let nb = xy.len() as f64;
    let mx = xy.iter().map(|p| p.0).sum::<f64>() / nb;
    let my = xy.iter().map(|p| p.1).sum::<f64>() / nb;
    let sxx: f64 = xy.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = xy.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let (exponent, exponent_unc) = if xy.len() >= 3 && sxx > 0.0 {
        let b = sxy / sxx;
        let res: f64 = xy.iter().map(|p| (p.1 - my - b * (p.0 - mx)).powi(2)).sum();
        (b, (res / (nb - 2.0) / sxx).sqrt())
    } else {
        // every inlier reports the same σ: no slope to see
        (0.0, f64::NAN)
    };
    let exponent = exponent.clamp(0.0, 3.0);
    let num: f64 = pts.iter().map(|x| x.1).sum();
    let den: f64 = pts
        .iter()
        .map(|x| (x.0 / median_m).powf(2.0 * exponent))
        .sum();
    let normalized_rms = (pts.iter().map(|x| x.1 / (x.0 * x.0)).sum::<f64>() / m as f64).sqrt();
    let noise_at_median_m = (num / den).sqrt();
    // the change chain over the moving fixes: whether σ changed from one fix to the next, and
    // how ln σ and the error (in units of the model's σ) carry over a change
    let moving =
        |t: f64| reference_speed(reference, t).is_some_and(|v| v >= crate::route::STOP_SPEED_MPS);
    struct Fx {
        t: f64,
        ls: f64,
        z: Option<[f64; 2]>,
        e: Option<[f64; 2]>,
        moving: bool,
    }
    let fx: Vec<Fx> = (0..n_fix)
        .filter(|&k| sigma[k].is_finite() && sigma[k] > 0.0)
        .map(|k| {
            let e = reference_at(reference, fixes.t[k])
                .map(|r| {
                    [
                        r[0] - fixes.xy[k][0] - fit.offset_m[0],
                        r[1] - fixes.xy[k][1] - fit.offset_m[1],
                    ]
                })
                .filter(|e| e[0].hypot(e[1]) <= gate);
            let s_err = sigma_xy[k].map(|s| noise_at_median_m * (s / median_m).powf(exponent));
            Fx {
                t: fixes.t[k],
                ls: sigma[k].ln() - mean,
                z: e.filter(|_| s_err.iter().all(|s| *s > 0.0))
                    .map(|e| [e[0] / s_err[0], e[1] / s_err[1]]),
                e,
                moving: moving(fixes.t[k]),
            }
        })
        .collect();
    // c[k]: Some(changed) for a moving pair (k − 1, k) of consecutive fixes
    let c: Vec<Option<bool>> = (0..fx.len())
        .map(|k| {
            (k > 0 && fx[k].moving && fx[k - 1].moving && fx[k].t - fx[k - 1].t <= 1.5 * period)
                .then(|| (fx[k].ls - fx[k - 1].ls).abs() > SIGMA_SAME)
        })
        .collect();
    let change_pairs = c.iter().filter(|x| **x == Some(true)).count();
    let steady_pairs = c.iter().filter(|x| **x == Some(false)).count();
    let chain = (change_pairs + steady_pairs >= MIN_SIGMA_FIXES
        && steady_pairs as f64 >= MIN_STEADY_FRACTION * (change_pairs + steady_pairs) as f64
        && change_pairs > 0)
        .then(|| {
            let (mut after_steady, mut steady_then_change) = (0usize, 0usize);
            let (mut after_change, mut change_then_change) = (0usize, 0usize);
            for k in 1..c.len() {
                if let (Some(prev), Some(now)) = (c[k - 1], c[k]) {
                    if prev {
                        after_change += 1;
                        change_then_change += usize::from(now);
                    } else {
                        after_steady += 1;
                        steady_then_change += usize::from(now);
                    }
                }
            }
            let frac = |a: usize, b: usize| (b > 0).then(|| a as f64 / b as f64);
            (
                frac(steady_then_change, after_steady),
                frac(change_then_change, after_change),
            )
        });
    let (change_probability, change_repeat_probability) = match chain {
        Some((Some(b), Some(a))) => (Some(b), Some(a)),
        _ => (None, None),
    };
    let across = |f: &dyn Fn(&Fx) -> Option<[f64; 2]>| {
        let (mut num, mut den, mut pairs) = (0.0, 0.0, 0usize);
        for k in 0..fx.len() {
            if c[k] != Some(true) {
                continue;
            }
            if let (Some(a), Some(b)) = (f(&fx[k]), f(&fx[k - 1])) {
                num += a[0] * b[0] + a[1] * b[1];
                den += 0.5 * (a[0] * a[0] + a[1] * a[1] + b[0] * b[0] + b[1] * b[1]);
                pairs += 1;
            }
        }
        ((den > 0.0).then(|| num / den), pairs)
    };
    let (log_change_correlation, _) = across(&|x: &Fx| Some([x.ls, 0.0]));
    let (error_change_correlation, error_change_pairs) = across(&|x: &Fx| x.z);
    let median_step = |changed: bool| {
        let mut v: Vec<f64> = (1..fx.len())
            .filter(|&k| c[k] == Some(changed))
            .filter_map(|k| {
                let (a, b) = (fx[k].e?, fx[k - 1].e?);
                Some((a[0] - b[0]).hypot(a[1] - b[1]) / std::f64::consts::SQRT_2)
            })
            .collect();
        v.sort_by(f64::total_cmp);
        (!v.is_empty()).then(|| v[v.len() / 2])
    };
    let steady_step_m = median_step(false);
    let change_step_m = median_step(true);
    Some(ReportedSigmaFit {
        fixes: n,
        median_m,
        log_spread: spread,
        log_spread_uncertainty: spread / (2.0 * n_eff).sqrt(),
        p10_m: pct(0.1),
        p90_m: pct(0.9),
        lag1_correlation: rho,
        correlation_s,
        lag10_correlation: lag_correlation(&a, &ok, 10),
        lag60_correlation: lag_correlation(&a, &ok, 60),
        bins,
        error_exponent: exponent,
        error_exponent_uncertainty: exponent_unc,
        noise_at_median_m,
        normalized_rms,
        log_anisotropy_mean,
        log_anisotropy_spread,
        change_pairs,
        steady_pairs,
        change_probability,
        change_repeat_probability,
        log_change_correlation: change_probability.and(log_change_correlation),
        error_change_correlation: change_probability.and(error_change_correlation),
        error_change_pairs,
        steady_step_m,
        change_step_m,
        outlier_fixes: ln_out.len(),
        outlier_sigma_ratio,
    })
}

/// Intervals without fixes longer than `factor` periods, as (start, end) s.
pub fn gnss_gaps(t: &[f64], rate_hz: f64, factor: f64) -> Vec<(f64, f64)> {
    let p = 1.0 / rate_hz;
    t.windows(2)
        .filter(|w| w[1] - w[0] > factor * p)
        .map(|w| (w[0] + 0.5 * p, w[1] - 0.5 * p))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantised_values_give_their_step() {
        let q = 1.0 / 3.6; // 1 km/h
        let v: Vec<f64> = (0..50).map(|k| (k % 13) as f64 * q).collect();
        assert!((quantization(&v).unwrap() - q).abs() < 1e-12);
        let w: Vec<f64> = (0..50).map(|k| (k as f64 * 0.731).sin()).collect();
        assert!(quantization(&w).is_none());
    }

    #[test]
    fn gnss_outliers_are_counted_in_bursts() {
        // reference: along x at 1 m/s, 1 Hz for 1000 s; fixes offset by (−3, +2) with a
        // cross-track error cycling −0.5, 0, +0.5 m, and two bursts of +20 m error (5 and 10
        // fixes). Without the bursts' 15 fixes the classes hold 330, 328 and 327 fixes, so the
        // median reference − fix is exactly (3, −2) (the 500th and 501st of the sorted
        // cross-track differences are both −2 m).
        let mut r = Track::default();
        let mut f = Track::default();
        let mut inlier_sq = Vec::new();
        for k in 0..1000 {
            let t = k as f64;
            r.t.push(t);
            r.xy.push([t, 0.0]);
            let mut e = [-0.5, 0.0, 0.5][k % 3];
            if (100..105).contains(&k) || (500..510).contains(&k) {
                e = 20.0;
            } else {
                inlier_sq.push(e * e);
            }
            f.t.push(t);
            f.xy.push([t - 3.0, 2.0 + e]);
        }
        let g = gnss_fit(&f, &r, 1.0).unwrap();
        assert!((g.offset_m[0] - 3.0).abs() < 1e-9 && (g.offset_m[1] + 2.0).abs() < 1e-9);
        assert_eq!(g.bursts, 2);
        assert!((g.outlier_fraction - 0.015).abs() < 1e-12);
        assert!((g.mean_burst_s - 7.5).abs() < 1e-12);
        // inliers: 657 of 985 fixes 0.5 m off, horizontally; σ per axis is half their mean square
        assert_eq!(inlier_sq.len(), 985);
        let sigma = (657.0 * 0.25 / 985.0 / 2.0f64).sqrt();
        assert!(
            (g.inlier_sigma_m - sigma).abs() < 1e-9,
            "{}",
            g.inlier_sigma_m
        );
        let rms = ((657.0 * 0.25 + 15.0 * 400.0) / 1000.0f64).sqrt();
        assert!((g.rms_m - rms).abs() < 1e-9);
        // the two-population model's mean square is the data's: (1 − f)·2σ² + f·(outliers')
        assert!(
            (g.model_rms_m - rms).abs() < 1e-9,
            "{} {rms}",
            g.model_rms_m
        );
    }

    #[test]
    fn issue32_rest_correlation_from_the_fixes_change_at_rest() {
        // reference: stands at the origin for 0–200 s, then along x at 5 m/s (1 Hz). Fix
        // errors in y only: ±0.1 m alternating at rest (k < 200), cycling −0.5, 0, +0.5 m
        // while moving. All 1000 are inliers (the median horizontal error is 0.5 m, so the
        // gate is 5·0.5/√(2 ln 2)·√2 = 3.0 m) and the median offset is 0; the stationary σ² per
        // axis is Σe²/n/2 = (200·0.01 + 534·0.25)/1000/2 = 0.06775. The fixes at 1–199 s stand
        // (the reference's speed is over ±0.5 s: none at 0 s, 0 at 199 s, 2.5 m/s at 200 s), so
        // 198 pairs at rest, each changing by 0.2 m in y: step² = 198·0.04/(2·198) = 0.02,
        // ρ = 1 − 0.02/(2·0.06775), T = −1/ln ρ.
        let mut r = Track::default();
        let mut f = Track::default();
        for k in 0..1000 {
            let t = k as f64;
            let x = if k <= 200 { 0.0 } else { 5.0 * (t - 200.0) };
            r.t.push(t);
            r.xy.push([x, 0.0]);
            let e = if k < 200 {
                if k % 2 == 0 { 0.1 } else { -0.1 }
            } else {
                [-0.5, 0.0, 0.5][k % 3]
            };
            f.t.push(t);
            f.xy.push([x, e]);
        }
        let g = gnss_fit(&f, &r, 1.0).unwrap();
        assert_eq!(g.bursts, 0);
        assert!(
            (g.inlier_sigma_m - 0.06775f64.sqrt()).abs() < 1e-12,
            "{g:?}"
        );
        assert_eq!(g.rest_pairs, 198);
        assert!(
            (g.rest_step_m.unwrap() - 0.02f64.sqrt()).abs() < 1e-12,
            "{g:?}"
        );
        let rho = 1.0 - 0.02 / (2.0 * 0.06775);
        assert!(
            (g.rest_lag1_correlation.unwrap() - rho).abs() < 1e-12,
            "{g:?}"
        );
        assert!(
            (g.rest_correlation_s.unwrap() + 1.0 / rho.ln()).abs() < 1e-9,
            "{g:?}"
        );
        // the moving pairs alone (k ≥ 201): 267 of (+0.5 → −0.5), 266 each of (−0.5 → 0) and
        // (0 → +0.5): ρ = −0.25·267 / (0.25·267 + 0.125·532), negative: no correlation time
        let moving = -0.25 * 267.0 / (0.25 * 267.0 + 0.125 * 532.0);
        assert!(
            (g.lag1_correlation.unwrap() - moving).abs() < 1e-12,
            "{g:?}"
        );
        assert_eq!(g.correlation_s, None);
    }

    #[test]
    fn issue32_gyro_scale_from_the_reference_heading() {
        // a steady turn at 0.05 rad/s for 1000 s, headings at 1 Hz wrapped into (−π, π]; a
        // 10 Hz gyro reading (1 + 0.003)·0.05 + 1e-4 rad/s. Windows of 60 s from 0 s: 16 of
        // them up to 960 s, each turning 3 rad (the unwrapped heading, not its wrap), and the
        // bias-free integral is exactly 1.003 times that: a scale error of 0.003, no residual
        let w = 0.05;
        let mut r = Track::default();
        for k in 0..=1000 {
            let t = k as f64;
            r.t.push(t);
            r.xy.push([(w * t).sin() / w, (1.0 - (w * t).cos()) / w]);
            let y = w * t;
            r.yaw.push(
                (y + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI,
            );
        }
        let t: Vec<f64> = (0..10000).map(|k| k as f64 * 0.1).collect();
        let wz = vec![1.003 * w + 1e-4; t.len()];
        let g = gyro_scale(&t, &wz, 1e-4, &r).unwrap();
        assert_eq!(g.windows, 16);
        assert!((g.scale_error - 0.003).abs() < 1e-9, "{g:?}");
        assert!(g.scale_error_se < 1e-9, "{g:?}");
        assert!((g.turned_rad - 16.0 * 3.0).abs() < 1e-9, "{g:?}");
        // without headings (a track of positions only) there is no estimate
        r.yaw.clear();
        assert_eq!(gyro_scale(&t, &wz, 1e-4, &r), None);
    }
}
