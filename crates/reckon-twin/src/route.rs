//! The drive as a route: positions over time (the reference, else GNSS, else dead reckoning)
//! turned into the simulator's waypoints with a speed profile and the stops, and the distance
//! of a driven path from a route. Plain functions over arrays, no I/O.

/// Positions over time (s from the recording's start; m in the source's own frame).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Track {
    pub t: Vec<f64>,
    pub xy: Vec<[f64; 2]>,
    /// The heading at each sample (rad), when the source has orientations (a reference
    /// trajectory); empty otherwise.
    pub yaw: Vec<f64>,
}

/// Below this speed (m/s) the vehicle stands.
pub const STOP_SPEED_MPS: f64 = 0.2;
/// Shortest stop listed (s).
pub const MIN_STOP_S: f64 = 2.0;
/// A route's part after its last stop shorter than this (m) is dropped.
pub const MAX_TAIL_M: f64 = 50.0;
/// Waypoint spacing along the path (m).
pub const WAYPOINT_SPACING_M: f64 = 4.0;

/// One stop of the drive.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StopAt {
    pub start_s: f64,
    pub duration_s: f64,
    pub x: f64,
    pub y: f64,
}

/// The route the simulator drives.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    /// `[x, y, speed, time]` per waypoint: the time (s from the recording's start) at which
    /// the drive passed it (arrived, at a stop).
    pub waypoints: Vec<[f64; 4]>,
    /// (waypoint index, duration s).
    pub stops: Vec<(usize, f64)>,
    pub start_pose: [f64; 3],
    pub length_m: f64,
    pub stop_list: Vec<StopAt>,
    /// Highest speed and the 99th percentiles of acceleration, braking and lateral acceleration.
    pub max_speed_mps: f64,
    pub accel_p99: f64,
    pub decel_p99: f64,
    pub lateral_p99: f64,
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
}

/// The track's speed at each sample (central differences; one-sided at the ends).
pub fn speeds(tr: &Track) -> Vec<f64> {
    let n = tr.t.len();
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            let dt = tr.t[b] - tr.t[a];
            if dt > 0.0 {
                dist(tr.xy[a], tr.xy[b]) / dt
            } else {
                0.0
            }
        })
        .collect()
}

/// The `q`-th percentile (0–100) by the nearest rank, `None` when empty.
pub fn percentile(v: &[f64], q: f64) -> Option<f64> {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return None;
    }
    s.sort_by(f64::total_cmp);
    let k = ((q / 100.0) * (s.len() - 1) as f64).round() as usize;
    Some(s[k.min(s.len() - 1)])
}

/// The stops: runs of samples below [`STOP_SPEED_MPS`] lasting at least [`MIN_STOP_S`].
pub fn stops(tr: &Track, v: &[f64]) -> Vec<StopAt> {
    let n = tr.t.len();
    let mut out = Vec::new();
    let mut k = 0;
    while k < n {
        if v[k] >= STOP_SPEED_MPS {
            k += 1;
            continue;
        }
        let i = k;
        while k < n && v[k] < STOP_SPEED_MPS {
            k += 1;
        }
        let j = k - 1;
        let d = tr.t[j] - tr.t[i];
        if d >= MIN_STOP_S {
            out.push(StopAt {
                start_s: tr.t[i],
                duration_s: d,
                x: tr.xy[i][0],
                y: tr.xy[i][1],
            });
        }
    }
    out
}

/// The route of a track: waypoints every [`WAYPOINT_SPACING_M`] along the moving part (the
/// samples at a stop are one point; between samples on the cubic Hermite curve through them),
/// each with the track's speed there and the time the track passed it, the stops at their
/// waypoints, the start pose (first point, heading towards the first point 2 m away).
pub fn route(tr: &Track) -> Option<Route> {
    route_at_speeds(tr, &speeds(tr))
}

/// The measured speed (`|speed|` of the recording's speed signal at each of the track's
/// samples) in place of the track's own where the track is too noisy to give one: a GNSS
/// track at walking pace differs from the vehicle's speed by its noise over the fix interval
/// (σ√2/Δt, 1.8 m/s at σ 1 m and 2.5 Hz), and a twin driven at those speeds runs far ahead of
/// the drive. `None` keeps the track's speeds: fewer than 10 moving samples, or their RMS
/// difference from the measured speed at most [`NOISY_TRACK_SPEED_FRACTION`] of the median
/// moving speed. `own` are the track's speeds ([`speeds`]). Returns the speeds and that RMS
/// difference (m/s).
pub fn measured_speeds_if_noisy(
    tr: &Track,
    own: &[f64],
    measured: &dyn Fn(f64) -> Option<f64>,
) -> Option<(Vec<f64>, f64)> {
    let m: Vec<Option<f64>> = tr.t.iter().map(|&t| measured(t).map(f64::abs)).collect();
    let mut diff2 = Vec::new();
    let mut moving = Vec::new();
    for (a, b) in own.iter().zip(&m) {
        if let Some(b) = *b
            && b > STOP_SPEED_MPS
        {
            diff2.push((a - b).powi(2));
            moving.push(b);
        }
    }
    if moving.len() < 10 {
        return None;
    }
    let rms = (diff2.iter().sum::<f64>() / diff2.len() as f64).sqrt();
    let median = percentile(&moving, 50.0)?;
    if rms <= NOISY_TRACK_SPEED_FRACTION * median {
        return None;
    }
    let v = m.iter().zip(own).map(|(m, o)| m.unwrap_or(*o)).collect();
    Some((v, rms))
}

/// A track whose speeds differ from the measured speed by more than this share of the median
/// moving speed (RMS) takes the measured speed ([`measured_speeds_if_noisy`]).
pub const NOISY_TRACK_SPEED_FRACTION: f64 = 0.25;

/// [`route`] with the speed `v[i]` at each of the track's samples.
pub fn route_at_speeds(tr: &Track, v: &[f64]) -> Option<Route> {
    if tr.t.len() < 3 || v.len() != tr.t.len() {
        return None;
    }
    let v = v.to_vec();
    let stop_list = stops(tr, &v);
    // the moving samples, with the arc length at each; a stop collapses to its first sample
    // (xy, speed, time, the time it leaves: a stop's end)
    let mut pts: Vec<([f64; 2], f64, f64, f64)> = Vec::new();
    let in_stop = |t: f64| {
        stop_list
            .iter()
            .find(|s| t >= s.start_s && t <= s.start_s + s.duration_s)
    };
    #[allow(clippy::needless_range_loop)] // three parallel arrays
    for i in 0..tr.t.len() {
        match in_stop(tr.t[i]) {
            Some(s) if s.start_s != tr.t[i] => continue,
            Some(s) => pts.push((tr.xy[i], 0.0, tr.t[i], tr.t[i] + s.duration_s)),
            None => {
                if pts.last().is_some_and(|p| dist(p.0, tr.xy[i]) < 1e-3) {
                    continue;
                }
                pts.push((tr.xy[i], v[i], tr.t[i], tr.t[i]));
            }
        }
    }
    if pts.len() < 2 {
        return None;
    }
    let mut s = vec![0.0];
    for w in pts.windows(2) {
        s.push(s.last().copied().unwrap_or(0.0) + dist(w[0].0, w[1].0));
    }
    let length = *s.last()?;
    if length < 1.0 {
        return None;
    }
    // resample: every original point that is a stop is kept; between, one every spacing
    let mut wps: Vec<[f64; 4]> = Vec::new();
    let mut stop_idx = Vec::new();
    let stop_time = |t: f64| {
        stop_list
            .iter()
            .find(|st| st.start_s == t)
            .map(|st| st.duration_s)
    };
    let xy: Vec<[f64; 2]> = pts.iter().map(|p| p.0).collect();
    let tangent: Vec<[f64; 2]> = (0..xy.len()).map(|k| unit_tangent(&xy, k)).collect();
    let mut next_s = 0.0;
    for k in 0..pts.len() {
        if k > 0 {
            let (a, b) = (pts[k - 1], pts[k]);
            let seg = s[k] - s[k - 1];
            while next_s < s[k] && seg > 0.0 {
                // u = 0: a waypoint of the spacing grid falls on the sample itself (only a
                // stop or the first sample set next_s past its own point)
                let u = (next_s - s[k - 1]) / seg;
                if u >= 0.0 {
                    let p = hermite(a.0, b.0, tangent[k - 1], tangent[k], u);
                    wps.push([p[0], p[1], a.1 + u * (b.1 - a.1), a.3 + u * (b.2 - a.3)]);
                }
                next_s += WAYPOINT_SPACING_M;
            }
        }
        let stop = stop_time(pts[k].2);
        if k == 0 || stop.is_some() || k == pts.len() - 1 {
            if wps
                .last()
                .is_some_and(|w| dist([w[0], w[1]], pts[k].0) < 0.5)
            {
                wps.pop();
            }
            wps.push([pts[k].0[0], pts[k].0[1], pts[k].1, pts[k].2]);
            if let Some(d) = stop {
                stop_idx.push((wps.len() - 1, d));
            }
            next_s = s[k] + WAYPOINT_SPACING_M;
        }
    }
    // the last few metres after the last stop (a car parking, often backing in) end the
    // route at that stop: a forward driver cannot follow them
    let tail_from = |i: usize, w: &[[f64; 4]]| -> f64 {
        w[i..]
            .windows(2)
            .map(|p| dist([p[0][0], p[0][1]], [p[1][0], p[1][1]]))
            .sum()
    };
    if let Some(&(i, _)) = stop_idx
        .iter()
        .rev()
        .find(|(i, _)| *i > 0 && *i + 1 < wps.len())
        && tail_from(i, &wps) < MAX_TAIL_M
    {
        wps.truncate(i + 1);
        stop_idx.retain(|(j, _)| *j <= i);
    }
    let [x0, y0, yaw] = start_frame(tr);
    let p0 = [x0, y0];
    // dynamics of the reference
    let mut acc = Vec::new();
    let mut dec = Vec::new();
    let mut lat = Vec::new();
    for i in 1..tr.t.len() - 1 {
        let dt = tr.t[i + 1] - tr.t[i - 1];
        if dt <= 0.0 {
            continue;
        }
        let a = (v[i + 1] - v[i - 1]) / dt;
        if a > 0.0 {
            acc.push(a);
        } else {
            dec.push(-a);
        }
        let h0 = (tr.xy[i][1] - tr.xy[i - 1][1]).atan2(tr.xy[i][0] - tr.xy[i - 1][0]);
        let h1 = (tr.xy[i + 1][1] - tr.xy[i][1]).atan2(tr.xy[i + 1][0] - tr.xy[i][0]);
        if v[i] > 2.0 {
            let dh = (h1 - h0 + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            lat.push((dh / (0.5 * dt)).abs() * v[i]);
        }
    }
    Some(Route {
        waypoints: wps,
        stops: stop_idx,
        start_pose: [p0[0], p0[1], yaw],
        length_m: length,
        stop_list,
        max_speed_mps: v.iter().copied().fold(0.0, f64::max),
        accel_p99: percentile(&acc, 99.0).unwrap_or(1.0),
        decel_p99: percentile(&dec, 99.0).unwrap_or(1.5),
        lateral_p99: percentile(&lat, 99.0).unwrap_or(2.0),
    })
}

/// The unit tangent of the polyline `p` at point `k`: towards `p[k+1]` from `p[k−1]` (one-sided
/// at the ends; `[0, 0]` where the neighbours coincide).
fn unit_tangent(p: &[[f64; 2]], k: usize) -> [f64; 2] {
    let (a, b) = (p[k.saturating_sub(1)], p[(k + 1).min(p.len() - 1)]);
    let d = dist(a, b);
    if d > 0.0 {
        [(b[0] - a[0]) / d, (b[1] - a[1]) / d]
    } else {
        [0.0, 0.0]
    }
}

/// The cubic Hermite curve from `a` to `b` with unit tangents `ta`, `tb` (scaled by the chord
/// `|b − a|`) at `u` ∈ [0, 1]: a track sampled every 14 m at 14 m/s (a 1 Hz reference) turns
/// smoothly between its samples instead of at each, as the vehicle did (a polyline's corners
/// jerk a path follower's steering at speed).
fn hermite(a: [f64; 2], b: [f64; 2], ta: [f64; 2], tb: [f64; 2], u: f64) -> [f64; 2] {
    let l = dist(a, b);
    let (u2, u3) = (u * u, u * u * u);
    let (h00, h10, h01, h11) = (
        2.0 * u3 - 3.0 * u2 + 1.0,
        u3 - 2.0 * u2 + u,
        -2.0 * u3 + 3.0 * u2,
        u3 - u2,
    );
    [
        h00 * a[0] + h10 * l * ta[0] + h01 * b[0] + h11 * l * tb[0],
        h00 * a[1] + h10 * l * ta[1] + h01 * b[1] + h11 * l * tb[1],
    ]
}

/// The drive's start pose in the track's frame, `[x0, y0, yaw0]`: the first position, heading
/// towards the first position more than 2 m from it (0 when there is none).
pub fn start_frame(tr: &Track) -> [f64; 3] {
    let Some(&p0) = tr.xy.first() else {
        return [0.0; 3];
    };
    let yaw = tr
        .xy
        .iter()
        .find(|p| dist(p0, **p) > 2.0)
        .map_or(0.0, |p| (p[1] - p0[1]).atan2(p[0] - p0[0]));
    [p0[0], p0[1], yaw]
}

/// The track in the frame of `frame` (a pose `[x0, y0, yaw0]` in the track's frame): each
/// position `p` becomes `R(−yaw0)·(p − (x0, y0))`, so that pose is the origin facing +x.
pub fn in_frame(tr: &Track, frame: [f64; 3]) -> Track {
    let (s, c) = frame[2].sin_cos();
    Track {
        t: tr.t.clone(),
        yaw: tr.yaw.iter().map(|y| y - frame[2]).collect(),
        xy: tr
            .xy
            .iter()
            .map(|p| {
                let (dx, dy) = (p[0] - frame[0], p[1] - frame[1]);
                [c * dx + s * dy, -s * dx + c * dy]
            })
            .collect(),
    }
}

/// Path length of a track (m).
pub fn path_length(tr: &Track) -> f64 {
    tr.xy.windows(2).map(|w| dist(w[0], w[1])).sum()
}

/// The RMS distance (m) of the points `p` from the polyline `line` (each point's nearest
/// segment; a grid of segment bounding boxes keeps it fast).
pub fn rms_distance_to_polyline(p: &[[f64; 2]], line: &[[f64; 2]]) -> Option<f64> {
    if p.is_empty() || line.len() < 2 {
        return None;
    }
    const CELL: f64 = 20.0;
    let mut grid: std::collections::HashMap<(i64, i64), Vec<usize>> = Default::default();
    for (i, w) in line.windows(2).enumerate() {
        let (x0, x1) = (w[0][0].min(w[1][0]), w[0][0].max(w[1][0]));
        let (y0, y1) = (w[0][1].min(w[1][1]), w[0][1].max(w[1][1]));
        for cx in (x0 / CELL).floor() as i64..=(x1 / CELL).floor() as i64 {
            for cy in (y0 / CELL).floor() as i64..=(y1 / CELL).floor() as i64 {
                grid.entry((cx, cy)).or_default().push(i);
            }
        }
    }
    let seg_d = |q: [f64; 2], i: usize| {
        let (a, b) = (line[i], line[i + 1]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let l2 = dx * dx + dy * dy;
        let u = if l2 > 0.0 {
            (((q[0] - a[0]) * dx + (q[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        dist(q, [a[0] + u * dx, a[1] + u * dy])
    };
    let mut sum = 0.0;
    for &q in p {
        let (cx, cy) = ((q[0] / CELL).floor() as i64, (q[1] / CELL).floor() as i64);
        let mut best = f64::INFINITY;
        for r in 0..50i64 {
            for gx in cx - r..=cx + r {
                for gy in cy - r..=cy + r {
                    if (gx - cx).abs() != r && (gy - cy).abs() != r {
                        continue;
                    }
                    if let Some(v) = grid.get(&(gx, gy)) {
                        for &i in v {
                            best = best.min(seg_d(q, i));
                        }
                    }
                }
            }
            // every segment within r cells has been seen: nothing farther can be nearer
            if best <= r as f64 * CELL {
                break;
            }
        }
        if !best.is_finite() {
            best = (0..line.len() - 1)
                .map(|i| seg_d(q, i))
                .fold(f64::INFINITY, f64::min);
        }
        sum += best * best;
    }
    Some((sum / p.len() as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A robot at 1 m/s along x, fixes at 2.5 Hz whose error along x repeats `+e, +e, −e, −e`
    /// (e = 0.2 m): the central differences read `1 ∓ 2e/0.8` = 0.5 or 1.5 m/s inside the
    /// track (RMS difference 0.5 m/s from the measured 1 m/s, above a quarter of it), so the
    /// measured speed is taken and the route's waypoints carry 1 m/s; exact fixes keep the
    /// track's own speeds. (The Husky bag's /fix: 0.33 m/s RMS at about 1 m/s; its twin drove
    /// 40 % ahead of the robot and stood through the outage windows.)
    #[test]
    fn issue32_a_noisy_track_takes_the_measured_speed() {
        let track = |e: f64| {
            let t: Vec<f64> = (0..200).map(|k| k as f64 * 0.4).collect();
            let xy = (0..200)
                .map(|k| {
                    let n = if k % 4 < 2 { e } else { -e };
                    [0.4 * k as f64 + n, 0.0]
                })
                .collect();
            Track {
                t,
                xy,
                yaw: Vec::new(),
            }
        };
        let measured = |_t: f64| Some(1.0);
        let exact = track(0.0);
        assert_eq!(
            measured_speeds_if_noisy(&exact, &speeds(&exact), &measured),
            None
        );
        let noisy = track(0.2);
        let own = speeds(&noisy);
        let (v, rms) = measured_speeds_if_noisy(&noisy, &own, &measured).expect("noisy");
        assert!(rms > 0.49 && rms <= 0.5, "{rms}");
        assert!(v.iter().all(|&x| x == 1.0));
        assert!(
            (own[5] - 0.5).abs() < 1e-9 && (own[7] - 1.5).abs() < 1e-9,
            "{own:?}"
        );
        let r = route_at_speeds(&noisy, &v).expect("a route");
        assert!(r.waypoints.iter().all(|w| (w[2] - 1.0).abs() < 1e-12));
    }

    #[test]
    fn polyline_distance_is_the_perpendicular_one() {
        let line = [[0.0, 0.0], [100.0, 0.0], [100.0, 100.0]];
        // 3 m off the first leg, 4 m off the second: RMS √((9 + 16)/2)
        let d = rms_distance_to_polyline(&[[50.0, 3.0], [96.0, 50.0]], &line).unwrap();
        assert!((d - (12.5f64).sqrt()).abs() < 1e-12, "{d}");
    }

    #[test]
    fn a_stop_becomes_one_waypoint_with_its_duration() {
        // 10 s at rest, 100 m east at 5 m/s, 8 s stop, 60 m east at 5 m/s (1 Hz samples)
        let mut tr = Track::default();
        let mut t = 0.0;
        let mut x = 0.0;
        for _ in 0..10 {
            tr.t.push(t);
            tr.xy.push([x, 0.0]);
            t += 1.0;
        }
        for _ in 0..20 {
            x += 5.0;
            tr.t.push(t);
            tr.xy.push([x, 0.0]);
            t += 1.0;
        }
        for _ in 0..8 {
            tr.t.push(t);
            tr.xy.push([x, 0.0]);
            t += 1.0;
        }
        for _ in 0..12 {
            x += 5.0;
            tr.t.push(t);
            tr.xy.push([x, 0.0]);
            t += 1.0;
        }
        let r = route(&tr).unwrap();
        assert_eq!(r.stops.len(), 2, "{:?}", r.stop_list);
        // the initial rest: samples 0..9 below the stop speed (sample 9's central difference
        // is 2.5 m/s), so 0–8 s
        assert_eq!(r.stops[0], (0, 8.0));
        let (i, d) = r.stops[1];
        assert!((r.waypoints[i][0] - 100.0).abs() < 1e-9);
        // the 1 Hz central differences blur each edge of the stop by a sample
        assert!((6.0..=8.0).contains(&d), "{d}");
        assert!((r.length_m - 160.0).abs() < 1e-9);
        assert_eq!(r.start_pose[2], 0.0);
        let spacing: Vec<f64> = r.waypoints.windows(2).map(|w| w[1][0] - w[0][0]).collect();
        assert!(
            spacing.iter().all(|d| *d > 0.4 && *d <= 4.0 + 1e-9),
            "{spacing:?}"
        );
        // the timetable: at 5 m/s from x = 0 at 9 s, a waypoint at x is passed at 9 + x/5
        for w in r.waypoints.iter().filter(|w| w[0] >= 5.0 && w[0] < 100.0) {
            assert!((w[3] - (9.0 + w[0] / 5.0)).abs() < 1e-9, "{w:?}");
        }
        // after the second stop the times resume after its end
        let after = r.waypoints[i + 1];
        assert!(
            after[3] >= r.waypoints[i][3] + d,
            "{after:?} after {:?}",
            r.waypoints[i]
        );
    }

    #[test]
    fn issue32_a_coarse_track_turns_between_its_samples() {
        // a circle of radius 100 m sampled every 14 m (1 Hz at 14 m/s): a chord between two
        // samples lies up to R(1 − cos(θ/2)) = 0.245 m inside the circle; the Hermite curve
        // with the neighbours' chords as tangents stays within a centimetre of it
        let (r0, step) = (100.0, 0.14);
        let mut tr = Track::default();
        for k in 0..40 {
            let a = k as f64 * step;
            tr.t.push(k as f64);
            tr.xy.push([r0 * a.sin(), r0 * (1.0 - a.cos())]);
        }
        let r = route(&tr).unwrap();
        let off = |w: &[f64; 4]| ((w[0].powi(2) + (w[1] - r0).powi(2)).sqrt() - r0).abs();
        // the angle along the circle; the first and last segments have a one-sided tangent
        let angle = |w: &[f64; 4]| w[0].atan2(r0 - w[1]).rem_euclid(std::f64::consts::TAU);
        let inner: Vec<&[f64; 4]> = r
            .waypoints
            .iter()
            .filter(|w| angle(w) > step + 1e-9 && angle(w) < 38.0 * step - 1e-9)
            .collect();
        assert!(inner.len() > 100, "{}", inner.len());
        let worst = inner.iter().map(|w| off(w)).fold(0.0, f64::max);
        assert!(worst < 0.01, "{worst}");
        let sagitta = r0 * (1.0 - (0.5 * step).cos());
        assert!((sagitta - 0.245).abs() < 1e-3, "{sagitta}");
    }

    #[test]
    fn issue32_the_route_is_in_the_drive_s_start_frame() {
        // a drive starting at (100, 50) heading north (+y), 10 m north then 10 m west: in its
        // start frame it starts at the origin facing +x, goes 10 m along x, then 10 m along +y
        // (west is the vehicle's left); headings lose the start's π/2
        let tr = Track {
            t: vec![0.0, 1.0, 2.0, 3.0],
            xy: vec![[100.0, 50.0], [100.0, 55.0], [100.0, 60.0], [90.0, 60.0]],
            yaw: vec![std::f64::consts::FRAC_PI_2; 4],
        };
        let f = start_frame(&tr);
        assert_eq!(f[..2], [100.0, 50.0]);
        assert!((f[2] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        let s = in_frame(&tr, f);
        for (p, q) in
            s.xy.iter()
                .zip([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
        {
            assert!(
                (p[0] - q[0]).abs() < 1e-12 && (p[1] - q[1]).abs() < 1e-12,
                "{p:?} vs {q:?}"
            );
        }
        assert!(s.yaw.iter().all(|y| y.abs() < 1e-15));
        assert!(start_frame(&s)[2].abs() < 1e-15);
    }
}
