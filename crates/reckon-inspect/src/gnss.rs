//! GNSS fixes against the dead-reckoned odometry: speed × gyro heading integrated between the
//! fixes ([`dead_reckon`]), the heading between the odometry frame and the fixes' frame from
//! long displacements ([`heading_offsets`]), and a three-state filter (position and that
//! heading offset) whose innovation at each fix is gated by χ² on the fix's own covariance
//! ([`gate_fixes`]): a fix beyond the gate is an outlier; after [`REACQUIRE_AFTER`] outliers
//! in a row the filter takes the fix (a true jump), so a multipath burst is counted and a
//! position jump is not. Also the GNSS speed and course rate ([`speed_and_course_rate`]) the
//! offsets are measured with. Plain functions over arrays, no I/O.

use crate::signal::{Series, median};
use nalgebra::{Matrix2, Matrix2x3, Matrix3, Vector2, Vector3};
use reckon_core::rotation::wrap_angle;
use serde::Serialize;

/// χ² with 2 degrees of freedom at 99.9 %.
pub const CHI2_2DOF_999: f64 = 13.815510557964274;
/// Outliers in a row after which the filter takes the fix.
pub const REACQUIRE_AFTER: usize = 5;
/// Displacements at least this long (m, both by GNSS and by dead reckoning) measure the
/// heading offset.
pub const ALIGN_MIN_M: f64 = 15.0;
/// Dead-reckoning noise: a speed error of this fraction of the distance (1σ) …
pub const SPEED_SIGMA_FRAC: f64 = 0.02;
/// … and a heading random walk (rad/√s).
pub const HEADING_RANDOM_WALK: f64 = 1e-3;

/// A horizontal fix: stamp (s), position (m) and its 2×2 covariance (m²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    pub t: f64,
    pub p: [f64; 2],
    pub cov: [[f64; 2]; 2],
}

/// A dead-reckoned track in the odometry frame at the gyro stamps.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Track {
    pub t: Vec<f64>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub yaw: Vec<f64>,
}

impl Track {
    /// Position at `t` (clamped to the track's ends).
    pub fn at(&self, t: f64) -> Option<[f64; 2]> {
        let n = self.t.len();
        if n == 0 {
            return None;
        }
        let k = self.t.partition_point(|&s| s <= t);
        if k == 0 {
            return Some([self.x[0], self.y[0]]);
        }
        if k == n {
            return Some([self.x[n - 1], self.y[n - 1]]);
        }
        let (t0, t1) = (self.t[k - 1], self.t[k]);
        let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        Some([
            self.x[k - 1] + w * (self.x[k] - self.x[k - 1]),
            self.y[k - 1] + w * (self.y[k] - self.y[k - 1]),
        ])
    }
}

/// Speed × heading integrated at the stamps of `yaw_rate` (bias already removed): heading
/// by the trapezoid rule, position with the mid-interval heading and the speed interpolated
/// at mid-interval (0 where the speed has a gap of more than `max_gap` s).
pub fn dead_reckon(speed: &Series, yaw_rate: &Series, max_gap: f64) -> Track {
    let n = yaw_rate.len();
    let mut tr = Track {
        t: Vec::with_capacity(n),
        x: Vec::with_capacity(n),
        y: Vec::with_capacity(n),
        yaw: Vec::with_capacity(n),
    };
    let (mut x, mut y, mut yaw) = (0.0, 0.0, 0.0);
    for k in 0..n {
        if k > 0 {
            let dt = yaw_rate.t[k] - yaw_rate.t[k - 1];
            if dt > 0.0 {
                let dyaw = 0.5 * (yaw_rate.v[k] + yaw_rate.v[k - 1]) * dt;
                let mid = yaw + 0.5 * dyaw;
                let v = speed
                    .at(yaw_rate.t[k - 1] + 0.5 * dt, max_gap)
                    .unwrap_or(0.0);
                x += v * mid.cos() * dt;
                y += v * mid.sin() * dt;
                yaw += dyaw;
            }
        }
        tr.t.push(yaw_rate.t[k]);
        tr.x.push(x);
        tr.y.push(y);
        tr.yaw.push(yaw);
    }
    tr
}

/// One measurement of the heading offset: the angle from a dead-reckoned displacement to the
/// GNSS displacement over the same interval, at the interval's end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingOffset {
    pub t: f64,
    pub offset: f64,
}

/// Heading offsets (rad) from successive displacements of at least `min_m` (GNSS and dead
/// reckoning alike), each starting where the previous ended.
pub fn heading_offsets(fixes: &[Fix], track: &Track, min_m: f64) -> Vec<HeadingOffset> {
    let mut out = Vec::new();
    let mut a = 0;
    for k in 1..fixes.len() {
        let (fa, fk) = (&fixes[a], &fixes[k]);
        let g = [fk.p[0] - fa.p[0], fk.p[1] - fa.p[1]];
        if g[0].hypot(g[1]) < min_m {
            continue;
        }
        let (Some(da), Some(dk)) = (track.at(fa.t), track.at(fk.t)) else {
            continue;
        };
        let d = [dk[0] - da[0], dk[1] - da[1]];
        if d[0].hypot(d[1]) >= min_m {
            out.push(HeadingOffset {
                t: fk.t,
                offset: wrap_angle(g[1].atan2(g[0]) - d[1].atan2(d[0])),
            });
        }
        a = k;
    }
    out
}

/// The circular median of the offsets nearest in time to `t` (at most `n` of them).
pub fn offset_near(offsets: &[HeadingOffset], t: f64, n: usize) -> Option<f64> {
    if offsets.is_empty() {
        return None;
    }
    let k = offsets.partition_point(|o| o.t < t);
    let lo = k.saturating_sub(n / 2);
    let hi = (lo + n).min(offsets.len());
    let lo = hi.saturating_sub(n);
    let w = &offsets[lo..hi];
    let (s, c) = w.iter().fold((0.0, 0.0), |(s, c), o| {
        (s + o.offset.sin(), c + o.offset.cos())
    });
    let m0 = s.atan2(c);
    let dev: Vec<f64> = w.iter().map(|o| wrap_angle(o.offset - m0)).collect();
    Some(wrap_angle(m0 + median(&dev)?))
}

/// What [`gate_fixes`] found.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct GateResult {
    /// Fixes gated (after the heading offset was first measured).
    pub checked: usize,
    pub accepted: usize,
    /// Fixes beyond the χ² gate.
    pub outliers: usize,
    /// Times the filter took a fix after a run of outliers.
    pub reacquired: usize,
    /// Fixes before the heading offset could be measured (the vehicle had not moved enough).
    pub before_alignment: usize,
    pub gate_chi2: f64,
    /// Median normalised innovation squared of the accepted fixes (2 when the covariances fit).
    pub median_nis: Option<f64>,
    /// Stamps (s) of the first outliers.
    pub first_outliers_s: Vec<f64>,
    /// The largest innovation of an outlier (m).
    pub max_outlier_m: Option<f64>,
}

/// Gates every fix against the dead-reckoned track (see the module docs). The filter starts
/// at the first fix after the first heading-offset measurement.
pub fn gate_fixes(fixes: &[Fix], track: &Track, gate: f64) -> GateResult {
    let offsets = heading_offsets(fixes, track, ALIGN_MIN_M);
    let mut res = GateResult {
        gate_chi2: gate,
        ..Default::default()
    };
    let Some(first) = offsets.first() else {
        res.before_alignment = fixes.len();
        return res;
    };
    let start = fixes.partition_point(|f| f.t < first.t);
    res.before_alignment = start;
    if start >= fixes.len() {
        return res;
    }
    let r_of = |f: &Fix| Matrix2::new(f.cov[0][0], f.cov[0][1], f.cov[1][0], f.cov[1][1]);
    let f0 = &fixes[start];
    let theta0 = offset_near(&offsets, f0.t, 15).unwrap_or(first.offset);
    let mut x = Vector3::new(f0.p[0], f0.p[1], theta0);
    let mut p = Matrix3::zeros();
    p.fixed_view_mut::<2, 2>(0, 0).copy_from(&r_of(f0));
    p[(2, 2)] = 0.05f64.powi(2);
    let mut prev_t = f0.t;
    let mut run = 0;
    let mut nis = Vec::new();
    res.checked = 1;
    res.accepted = 1;
    for f in &fixes[start + 1..] {
        let (Some(a), Some(b)) = (track.at(prev_t), track.at(f.t)) else {
            continue;
        };
        let dt = (f.t - prev_t).max(0.0);
        prev_t = f.t;
        let d = Vector2::new(b[0] - a[0], b[1] - a[1]);
        let (s, c) = x[2].sin_cos();
        let rd = Vector2::new(c * d.x - s * d.y, s * d.x + c * d.y);
        x[0] += rd.x;
        x[1] += rd.y;
        let mut fj = Matrix3::identity();
        fj[(0, 2)] = -rd.y;
        fj[(1, 2)] = rd.x;
        let q_pos = (SPEED_SIGMA_FRAC * d.norm()).powi(2) + 1e-4 * dt;
        let q = Matrix3::from_diagonal(&Vector3::new(
            q_pos,
            q_pos,
            HEADING_RANDOM_WALK.powi(2) * dt,
        ));
        p = fj * p * fj.transpose() + q;
        let r = r_of(f);
        let nu = Vector2::new(f.p[0] - x[0], f.p[1] - x[1]);
        let h = Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
        let s_mat = h * p * h.transpose() + r;
        let Some(s_inv) = s_mat.try_inverse() else {
            continue;
        };
        let d2 = (nu.transpose() * s_inv * nu)[(0, 0)];
        res.checked += 1;
        if d2.is_finite() && d2 <= gate {
            let k = p * h.transpose() * s_inv;
            x += k * nu;
            let ikh = Matrix3::identity() - k * h;
            p = ikh * p * ikh.transpose() + k * r * k.transpose();
            res.accepted += 1;
            nis.push(d2);
            run = 0;
            continue;
        }
        run += 1;
        if run >= REACQUIRE_AFTER {
            // a run of fixes that agree with one another but not with the track: a jump
            x[0] = f.p[0];
            x[1] = f.p[1];
            x[2] = offset_near(&offsets, f.t, 15).unwrap_or(x[2]);
            p = Matrix3::zeros();
            p.fixed_view_mut::<2, 2>(0, 0).copy_from(&r);
            p[(2, 2)] = 0.05f64.powi(2);
            res.reacquired += 1;
            res.accepted += 1;
            run = 0;
            continue;
        }
        res.outliers += 1;
        if res.first_outliers_s.len() < 20 {
            res.first_outliers_s.push(f.t);
        }
        let m = nu.norm();
        res.max_outlier_m = Some(res.max_outlier_m.map_or(m, |v: f64| v.max(m)));
    }
    res.median_nis = median(&nis);
    res
}

/// GNSS speed |Δp|/Δt at each interval's middle, and the course rate (the change of the
/// course between two successive intervals over the time between their middles) where both
/// intervals move faster than `min_speed` (m/s).
pub fn speed_and_course_rate(fixes: &[Fix], min_speed: f64) -> (Series, Series) {
    let mut speed = Series::default();
    let mut rate = Series::default();
    let mut prev: Option<(f64, f64, f64)> = None; // (mid t, speed, course)
    for w in fixes.windows(2) {
        let dt = w[1].t - w[0].t;
        if dt.is_nan() || dt <= 0.0 {
            continue;
        }
        let d = [w[1].p[0] - w[0].p[0], w[1].p[1] - w[0].p[1]];
        let v = d[0].hypot(d[1]) / dt;
        let mid = 0.5 * (w[0].t + w[1].t);
        let course = d[1].atan2(d[0]);
        speed.t.push(mid);
        speed.v.push(v);
        if let Some((tp, vp, cp)) = prev
            && v > min_speed
            && vp > min_speed
            && mid > tp
        {
            rate.t.push(0.5 * (mid + tp));
            rate.v.push(wrap_angle(course - cp) / (mid - tp));
        }
        prev = Some((mid, v, course));
    }
    (speed, rate)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle_drive() -> (Series, Series, Vec<Fix>, f64) {
        // 5 m/s on a circle of radius 50 m (ω = 0.1 rad/s), gyro at 10 Hz, fixes at 1 Hz in
        // a frame turned by 0.7 rad against the odometry frame, σ = 1 m.
        let (v, w, rot) = (5.0, 0.1, 0.7f64);
        let t: Vec<f64> = (0..=3000).map(|k| k as f64 / 10.0).collect();
        let speed = Series::new(t.clone(), vec![v; t.len()]);
        let gyro = Series::new(t, vec![w; 3001]);
        let r = v / w;
        let fixes: Vec<Fix> = (0..=300)
            .map(|k| {
                let t = k as f64;
                let (xo, yo) = (r * (w * t).sin(), r * (1.0 - (w * t).cos()));
                let (s, c) = rot.sin_cos();
                Fix {
                    t,
                    p: [100.0 + c * xo - s * yo, -20.0 + s * xo + c * yo],
                    cov: [[1.0, 0.0], [0.0, 1.0]],
                }
            })
            .collect();
        (speed, gyro, fixes, rot)
    }

    #[test]
    fn dead_reckoning_of_a_circle_closes() {
        let (speed, gyro, _, _) = circle_drive();
        let tr = dead_reckon(&speed, &gyro, 1.0);
        // after 2π/ω = 62.83 s the car is back: at t = 62.8 within a few mm of the chord
        let p = tr.at(20.0 * std::f64::consts::PI).unwrap();
        assert!(p[0].hypot(p[1]) < 1e-2, "{p:?}");
        // at a quarter turn: (r, r)
        let p = tr.at(5.0 * std::f64::consts::PI).unwrap();
        assert!(
            (p[0] - 50.0).abs() < 0.02 && (p[1] - 50.0).abs() < 0.02,
            "{p:?}"
        );
    }

    #[test]
    fn consistent_fixes_pass_and_displaced_ones_are_counted() {
        let (speed, gyro, mut fixes, rot) = circle_drive();
        let tr = dead_reckon(&speed, &gyro, 1.0);
        let off = heading_offsets(&fixes, &tr, ALIGN_MIN_M);
        assert!(!off.is_empty());
        assert!(off.iter().all(|o| (o.offset - rot).abs() < 1e-3), "{off:?}");
        let clean = gate_fixes(&fixes, &tr, CHI2_2DOF_999);
        assert_eq!(clean.outliers, 0, "{clean:?}");
        assert_eq!(clean.checked + clean.before_alignment, fixes.len());
        // three single fixes 20 m off and a burst of 3 (below the re-acquire run): 6 outliers
        for k in [100, 150, 200, 250, 251, 252] {
            fixes[k].p[0] += 20.0;
        }
        let g = gate_fixes(&fixes, &tr, CHI2_2DOF_999);
        assert_eq!(g.outliers, 6, "{g:?}");
        assert_eq!(g.reacquired, 0);
        assert!((g.max_outlier_m.unwrap() - 20.0).abs() < 1.0);
    }

    #[test]
    fn a_lasting_jump_is_taken_after_a_run_of_outliers() {
        let (speed, gyro, mut fixes, _) = circle_drive();
        let tr = dead_reckon(&speed, &gyro, 1.0);
        for f in fixes.iter_mut().skip(200) {
            f.p[1] += 30.0;
        }
        let g = gate_fixes(&fixes, &tr, CHI2_2DOF_999);
        assert_eq!(g.reacquired, 1, "{g:?}");
        assert_eq!(g.outliers, REACQUIRE_AFTER - 1);
    }

    #[test]
    fn speed_and_course_rate_of_the_circle() {
        let (_, _, fixes, _) = circle_drive();
        let (speed, rate) = speed_and_course_rate(&fixes, 1.0);
        // chord speed 2·r·sin(ω/2)/1 s
        let chord = 2.0 * 50.0 * 0.05f64.sin();
        assert!(speed.v.iter().all(|v| (v - chord).abs() < 1e-9));
        assert!(
            rate.v.iter().all(|w| (w - 0.1).abs() < 1e-9),
            "{:?}",
            &rate.v[..3]
        );
    }
}
