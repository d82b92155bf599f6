//! Drivers: timed commands (teleoperation-like) and pure-pursuit path following.
//!
//! Timed commands hold speed and steer (or a yaw rate, converted with
//! `δ = atan(x_s·ω/v)`, DESIGN §7.8) from their `t` until the next command.
//! Pure pursuit (Coulter 1992): with the look-ahead point at distance `L_d` ahead along the
//! path and at bearing `α` in `base_link`, the steer angle is `δ = atan(2·x_s·sin α / L_d)`;
//! the speed is limited by `√(a_y,max/|κ|)` for the commanded curvature
//! `κ = 2 sin α / L_d` and by the braking distance to the path's end.
//!
//! A route with a speed profile (a speed per waypoint) aims for the speed interpolated along
//! the path, braking (at half the vehicle's deceleration limit, as towards the end) for a lower
//! speed, a bend (the speed `√(a_y,max/κ)` at the path's curvature through each waypoint and
//! its neighbours) or a stop ahead; at a stop it halts and waits the stop's duration. With a
//! look-ahead time the look-ahead distance is `max(L_d, lookahead_s · v)`.
//!
//! A route with a timetable (a time per waypoint: when the recorded vehicle passed it) is
//! driven on time: the scheduled arc length `s*(t)` is interpolated over the waypoints (held
//! at a stop from its arrival to its departure, the arrival time plus the stop's duration),
//! and the speed aimed for is the profile's plus `(s*(t) − s)/τ` with τ = [`SCHEDULE_TAU_S`],
//! the correction bounded by `±max(1.5 m/s, ¼ v)` and the sum by the braking envelope. A
//! stop's wait ends at its scheduled departure, and lasts at least half its duration (a
//! vehicle that arrives late still stands). Without the timetable the profile alone sets the
//! pace and small differences (braking, cornering limits) add up: a twin of an hour's drive
//! ran 100 s ahead of it.

use crate::scenario::{Command, Route};
use reckon_vehicle::AckermannGeometry;
use reckon_vehicle::dynamics::Controls;

/// Time constant (s) with which a timetabled route's driver closes its distance to the
/// schedule.
pub const SCHEDULE_TAU_S: f64 = 4.0;

/// Either driver.
#[derive(Debug, Clone)]
pub enum Driver {
    Timed {
        commands: Vec<Command>,
        geometry: AckermannGeometry,
    },
    Pursuit(Box<PurePursuit>),
}

impl Driver {
    pub fn new(route: &Route, geometry: AckermannGeometry, decel_mps2: f64) -> Self {
        match route {
            Route::Commands { commands, .. } => Driver::Timed {
                commands: commands.clone(),
                geometry,
            },
            Route::Path {
                waypoints,
                speed_mps,
                laps,
                closed,
                lookahead_m,
                max_lateral_accel_mps2,
                speeds,
                stops,
                lookahead_s,
                times,
            } => {
                let mut p = PurePursuit::new(
                    waypoints,
                    *laps,
                    *closed,
                    *speed_mps,
                    *lookahead_m,
                    *max_lateral_accel_mps2,
                    decel_mps2,
                    geometry,
                );
                if speeds.is_some() || !stops.is_empty() || lookahead_s.is_some() {
                    p.set_profile(
                        waypoints,
                        *laps,
                        *closed,
                        speeds.as_deref(),
                        stops,
                        times.as_deref(),
                    );
                    p.lookahead_s = *lookahead_s;
                }
                Driver::Pursuit(Box::new(p))
            }
        }
    }

    /// Controls at time `t` for the true pose (x, y, yaw) of `base_link`.
    pub fn control(&mut self, t: f64, x: f64, y: f64, yaw: f64) -> Controls {
        match self {
            Driver::Timed { commands, geometry } => {
                let idx = commands.partition_point(|c| c.t <= t);
                if idx == 0 {
                    return Controls::default();
                }
                let c = &commands[idx - 1];
                let steer = match (c.steer_rad, c.yaw_rate_rps) {
                    (Some(s), _) => s,
                    (None, Some(w)) => geometry.steer_for_yaw_rate(c.speed_mps, w),
                    (None, None) => 0.0,
                };
                Controls {
                    speed_mps: c.speed_mps,
                    steer_rad: steer,
                }
            }
            Driver::Pursuit(p) => p.control_at(t, x, y, yaw),
        }
    }

    /// True once a path has been completed (never for timed commands).
    pub fn finished(&self) -> bool {
        matches!(self, Driver::Pursuit(p) if p.done)
    }
}

/// The curvature (1/m) of the circle through three points: `4·area / (|ab|·|bc|·|ca|)`; 0
/// where two coincide.
fn menger_curvature(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let d = |p: [f64; 2], q: [f64; 2]| ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
    let cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    let den = d(a, b) * d(b, c) * d(c, a);
    if den > 0.0 {
        2.0 * cross.abs() / den
    } else {
        0.0
    }
}

/// A timetabled route's schedule.
#[derive(Debug, Clone)]
struct Schedule {
    /// `(arc length, time s)`, both non-decreasing.
    pairs: Vec<(f64, f64)>,
    /// The scheduled departure of each stop not yet served.
    departures: Vec<f64>,
}

impl Schedule {
    /// From each point's arc length, time and stop (s): a stop holds its arc length from its
    /// time to its departure (time + stop), kept monotone where a departure passes the next
    /// point's time.
    fn new(s: &[f64], at: &[f64], wait: &[f64]) -> Self {
        let mut pairs: Vec<(f64, f64)> = Vec::with_capacity(2 * s.len());
        let mut departures = Vec::new();
        for k in 0..s.len() {
            pairs.push((s[k], at[k]));
            if wait[k] > 0.0 {
                pairs.push((s[k], at[k] + wait[k]));
                departures.push(at[k] + wait[k]);
            }
        }
        for j in 1..pairs.len() {
            if pairs[j].1 < pairs[j - 1].1 {
                pairs[j].1 = pairs[j - 1].1;
            }
        }
        Schedule { pairs, departures }
    }
}

/// Pure-pursuit path follower over a polyline repeated `laps` times.
#[derive(Debug, Clone)]
pub struct PurePursuit {
    pts: Vec<[f64; 2]>,
    /// cumulative arc length at each point
    s: Vec<f64>,
    progress: f64,
    seg: usize,
    speed: f64,
    lookahead: f64,
    ay_max: f64,
    decel: f64,
    geometry: AckermannGeometry,
    pub done: bool,
    /// The speed profile: a speed per point of `pts` and the braking envelope of it.
    profile: Option<(Vec<f64>, Vec<f64>)>,
    /// Stops `(arc length, duration s)` not yet served, in order.
    stops: Vec<(f64, f64)>,
    /// The timetable `(arc length, time s)`, both non-decreasing (a stop holds its arc length
    /// from arrival to departure), and the scheduled departure of each stop not yet served.
    schedule: Option<Schedule>,
    /// The stop being served: where the vehicle was at the last update, and when its wait
    /// ends (s; counted from when it came to a halt).
    holding: Option<([f64; 2], Option<f64>)>,
    pub lookahead_s: Option<f64>,
}

impl PurePursuit {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        waypoints: &[[f64; 2]],
        laps: u32,
        closed: bool,
        speed: f64,
        lookahead: f64,
        ay_max: f64,
        decel: f64,
        geometry: AckermannGeometry,
    ) -> Self {
        let mut lap: Vec<[f64; 2]> = waypoints.to_vec();
        if closed && lap.first() != lap.last() {
            lap.push(lap[0]);
        }
        let mut pts = lap.clone();
        for _ in 1..laps.max(1) {
            pts.extend_from_slice(&lap[1..]);
        }
        // drop repeated points
        pts.dedup();
        let mut s = vec![0.0];
        for w in pts.windows(2) {
            let d = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
            s.push(s.last().copied().unwrap_or(0.0) + d);
        }
        Self {
            pts,
            s,
            progress: 0.0,
            seg: 0,
            speed,
            lookahead,
            ay_max,
            decel,
            geometry,
            done: false,
            profile: None,
            stops: Vec::new(),
            schedule: None,
            holding: None,
            lookahead_s: None,
        }
    }

    /// Sets the speed profile (a speed per waypoint) and the stops `(waypoint, duration)`,
    /// repeated on every lap, on the path built by [`PurePursuit::new`] from the same
    /// waypoints. The profile becomes its braking envelope: no speed exceeds what braking at
    /// half the deceleration limit leaves from the next slower point, bend or stop. With
    /// `times` (a time per waypoint, one lap) the route is driven on that timetable.
    pub fn set_profile(
        &mut self,
        waypoints: &[[f64; 2]],
        laps: u32,
        closed: bool,
        speeds: Option<&[f64]>,
        stops: &[(usize, f64)],
        times: Option<&[f64]>,
    ) {
        // the points of `new` again, each with its speed, its stop and its time (a repeated
        // waypoint adds its stop to the first and keeps the first's time)
        let n = waypoints.len();
        let mut lap: Vec<usize> = (0..n).collect();
        if closed && waypoints.first() != waypoints.last() {
            lap.push(0);
        }
        let mut idx = lap.clone();
        for _ in 1..laps.max(1) {
            idx.extend_from_slice(&lap[1..]);
        }
        let mut pts: Vec<[f64; 2]> = Vec::with_capacity(idx.len());
        let mut v: Vec<f64> = Vec::with_capacity(idx.len());
        let mut wait: Vec<f64> = Vec::with_capacity(idx.len());
        let mut at: Vec<f64> = Vec::with_capacity(idx.len());
        let stop_at = |i: usize| -> f64 { stops.iter().filter(|s| s.0 == i).map(|s| s.1).sum() };
        for (k, &i) in idx.iter().enumerate() {
            let sp = speeds.map_or(self.speed, |s| s[i]);
            // the closing repeat of the first waypoint does not stop again
            let w = if k > 0 && k == idx.len() - 1 && closed && i == 0 && laps <= 1 {
                0.0
            } else {
                stop_at(i)
            };
            if pts.last() == Some(&waypoints[i]) {
                let last = v.len() - 1;
                wait[last] += w;
                continue;
            }
            pts.push(waypoints[i]);
            v.push(sp);
            wait.push(w);
            at.push(times.map_or(0.0, |t| t[i]));
        }
        debug_assert_eq!(pts.len(), self.pts.len());
        let m = pts.len().min(self.s.len());
        let mut env = v.clone();
        for k in 0..m {
            if wait[k] > 0.0 {
                env[k] = 0.0;
            }
        }
        // a bend ahead is braked for as a slower point is: the lateral limit at the path's
        // own curvature (Menger's, through each point and its neighbours)
        #[allow(clippy::needless_range_loop)] // the points and their envelope in step
        for k in 1..m.saturating_sub(1) {
            let kappa = menger_curvature(self.pts[k - 1], self.pts[k], self.pts[k + 1]);
            if kappa > 1e-6 {
                env[k] = env[k].min((self.ay_max / kappa).sqrt());
            }
        }
        let a = 0.5 * self.decel;
        for k in (0..m.saturating_sub(1)).rev() {
            let d = self.s[k + 1] - self.s[k];
            env[k] = env[k].min((env[k + 1] * env[k + 1] + 2.0 * a * d).sqrt());
        }
        self.stops = (0..m)
            .filter(|&k| wait[k] > 0.0)
            .map(|k| (self.s[k], wait[k]))
            .collect();
        self.profile = Some((v, env));
        if times.is_some() {
            self.schedule = Some(Schedule::new(&self.s[..m], &at[..m], &wait[..m]));
        }
    }

    /// The arc length the timetable has reached at time `t` (s).
    fn scheduled_arc(&self, t: f64) -> Option<f64> {
        let pairs = &self.schedule.as_ref()?.pairs;
        let j = pairs.partition_point(|p| p.1 <= t);
        if j == 0 {
            return pairs.first().map(|p| p.0);
        }
        if j == pairs.len() {
            return pairs.last().map(|p| p.0);
        }
        let (a, b) = (pairs[j - 1], pairs[j]);
        let u = if b.1 > a.1 {
            (t - a.1) / (b.1 - a.1)
        } else {
            1.0
        };
        Some(a.0 + u * (b.0 - a.0))
    }

    /// The profile at arc length `s`, in two parts: the faster of the segment's two ends (the
    /// vehicle's acceleration limit shapes the rise) and the braking envelope of the next point
    /// (`√(v² + 2ad)` at half the deceleration limit). The profile's speed is the smaller.
    fn profile_parts(&self, s: f64) -> Option<(f64, f64)> {
        let (raw, env) = self.profile.as_ref()?;
        let i = self
            .s
            .partition_point(|v| *v <= s)
            .clamp(1, self.pts.len() - 1);
        let brake = (env[i] * env[i] + self.decel * (self.s[i] - s).max(0.0)).sqrt();
        Some((raw[i - 1].max(raw[i]), brake))
    }

    /// [`PurePursuit::control`] at time `t` (s): the speed profile and the stops act.
    pub fn control_at(&mut self, t: f64, x: f64, y: f64, yaw: f64) -> Controls {
        if self.profile.is_none() {
            return self.control(x, y, yaw);
        }
        let halt = Controls {
            speed_mps: 0.0,
            steer_rad: 0.0,
        };
        if let Some((last, until)) = self.holding {
            // the wait starts once the vehicle has come to a halt (under 2 mm per update)
            let until = until.or_else(|| {
                let moved = ((x - last[0]).powi(2) + (y - last[1]).powi(2)).sqrt();
                let wait = self.stops.first().map_or(0.0, |s| s.1);
                let departure = self
                    .schedule
                    .as_ref()
                    .and_then(|sc| sc.departures.first().copied());
                (moved < 0.002).then(|| match departure {
                    Some(d) => d.max(t + 0.5 * wait),
                    None => t + wait,
                })
            });
            if until.is_none_or(|u| t < u) {
                self.holding = Some(([x, y], until));
                return halt;
            }
            self.holding = None;
            self.stops.remove(0);
            if let Some(sc) = self.schedule.as_mut()
                && !sc.departures.is_empty()
            {
                sc.departures.remove(0);
            }
        }
        if self.done || self.pts.len() < 2 {
            self.done = true;
            return Controls::default();
        }
        self.update_progress(x, y);
        if let Some(&(s_stop, _)) = self.stops.first()
            && self.progress >= s_stop - 0.5
        {
            self.holding = Some(([x, y], None));
            return halt;
        }
        let remaining = self.total() - self.progress;
        // the end reached, or passed beside it (the end point then lies behind the vehicle,
        // and pure pursuit would drive straight away from it)
        let end = self.pts[self.pts.len() - 1];
        let to_end = ((end[0] - x).powi(2) + (end[1] - y).powi(2)).sqrt();
        if remaining < 0.2 || (remaining < 2.0 && to_end > remaining + 2.0) {
            self.done = true;
            return Controls::default();
        }
        let (raw, brake) = self
            .profile_parts(self.progress)
            .unwrap_or((self.speed, f64::INFINITY));
        // on a timetable the lead closes the distance to the schedule, never above the braking
        // envelope: catching up does not enter a turn or a stop faster than the profile does
        let lead = self.scheduled_arc(t).map_or(0.0, |s_star| {
            let bound = (0.25 * raw).max(1.5);
            ((s_star - self.progress) / SCHEDULE_TAU_S).clamp(-bound, bound)
        });
        let mut v = (raw + lead).min(brake).max(0.0);
        if let Some(&(s_stop, _)) = self.stops.first() {
            v = v.min((self.decel * (s_stop - self.progress).max(0.0)).sqrt());
        }
        let ld = self
            .lookahead_s
            .map_or(self.lookahead, |ls| self.lookahead.max(ls * v));
        let mut target = self.point_at(self.progress + ld);
        let (sn, c) = yaw.sin_cos();
        // a part of the route driven in reverse (a car backing into a space) cannot be
        // followed forwards: segments pointing more than 135° away from the heading, right
        // where the vehicle is, are skipped
        while self.seg + 1 < self.pts.len() - 1 {
            let (a, b) = (self.pts[self.seg], self.pts[self.seg + 1]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len = (dx * dx + dy * dy).sqrt();
            if len <= 0.0 || (c * dx + sn * dy) / len > -0.7 {
                break;
            }
            self.seg += 1;
            self.progress = self.s[self.seg];
            target = self.point_at(self.progress + ld);
        }
        if self.total() - self.progress < 0.2 {
            self.done = true;
            return Controls::default();
        }
        let (dx, dy) = (target[0] - x, target[1] - y);
        let (bx, by) = (c * dx + sn * dy, -sn * dx + c * dy);
        let d = (bx * bx + by * by).sqrt().max(1e-3);
        let sin_a = by / d;
        let kappa = 2.0 * sin_a / d;
        let xs = self.geometry.steered_axle_x();
        let steer = (2.0 * xs * sin_a / d).atan();
        if kappa.abs() > 1e-6 {
            v = v.min((self.ay_max / kappa.abs()).sqrt());
        }
        v = v.min((2.0 * 0.5 * self.decel * remaining).sqrt());
        Controls {
            speed_mps: v.max(0.3),
            steer_rad: steer,
        }
    }

    fn total(&self) -> f64 {
        self.s.last().copied().unwrap_or(0.0)
    }

    fn point_at(&self, s: f64) -> [f64; 2] {
        let s = s.clamp(0.0, self.total());
        let i = self
            .s
            .partition_point(|v| *v <= s)
            .clamp(1, self.pts.len() - 1);
        let (a, b) = (self.pts[i - 1], self.pts[i]);
        let len = self.s[i] - self.s[i - 1];
        let u = if len > 0.0 {
            (s - self.s[i - 1]) / len
        } else {
            0.0
        };
        [a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])]
    }

    /// Advances the progress to the nearest point on the next few segments.
    fn update_progress(&mut self, x: f64, y: f64) {
        let mut best = (f64::INFINITY, self.progress, self.seg);
        let end = (self.seg + 4).min(self.pts.len() - 1);
        for i in self.seg..end {
            let (a, b) = (self.pts[i], self.pts[i + 1]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let l2 = dx * dx + dy * dy;
            let u = if l2 > 0.0 {
                (((x - a[0]) * dx + (y - a[1]) * dy) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let (px, py) = (a[0] + u * dx, a[1] + u * dy);
            let d = (px - x).powi(2) + (py - y).powi(2);
            let s = self.s[i] + u * l2.sqrt();
            if d < best.0 && s >= self.progress - 1e-9 {
                best = (d, s, i);
            }
        }
        self.progress = best.1;
        self.seg = best.2;
    }

    pub fn control(&mut self, x: f64, y: f64, yaw: f64) -> Controls {
        if self.done || self.pts.len() < 2 {
            self.done = true;
            return Controls::default();
        }
        self.update_progress(x, y);
        let remaining = self.total() - self.progress;
        if remaining < 0.2 {
            self.done = true;
            return Controls::default();
        }
        let target = self.point_at(self.progress + self.lookahead);
        let (dx, dy) = (target[0] - x, target[1] - y);
        let (s, c) = yaw.sin_cos();
        let (bx, by) = (c * dx + s * dy, -s * dx + c * dy);
        let ld = (bx * bx + by * by).sqrt().max(1e-3);
        let sin_a = by / ld;
        let kappa = 2.0 * sin_a / ld;
        let xs = self.geometry.steered_axle_x();
        let steer = (2.0 * xs * sin_a / ld).atan();
        let mut v = self.speed;
        if kappa.abs() > 1e-6 {
            v = v.min((self.ay_max / kappa.abs()).sqrt());
        }
        v = v.min((2.0 * 0.5 * self.decel * remaining).sqrt());
        Controls {
            speed_mps: v.max(0.2),
            steer_rad: steer,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scenario;

    /// Drives `toml`'s route with a vehicle that takes each commanded speed at once, straight
    /// along +x, every 10 ms; returns the position at each of `at` (s).
    fn drive_straight(toml: &str, at: &[f64]) -> Vec<f64> {
        let s = Scenario::from_toml_str(toml).expect("scenario");
        let route = s.route_resolved().expect("route");
        let mut d = Driver::new(&route, s.geometry(), 4.0);
        let (dt, mut x, mut out) = (0.01, 0.0, Vec::new());
        for k in 0..=(at.iter().copied().fold(0.0, f64::max) / dt).round() as usize {
            let t = k as f64 * dt;
            if at.iter().any(|a| (a - t).abs() < 0.5 * dt) {
                out.push(x);
            }
            x += d.control(t, x, 0.0, 0.0).speed_mps * dt;
        }
        out
    }

    #[test]
    fn issue32_a_timetabled_route_is_driven_on_time() {
        // the profile says 5 m/s, the timetable 4 m/s (100 m in 25 s). The lead aimed for is
        // 5 + (s* − s)/τ: the error e = s − s* obeys ė = 1 − e/τ, e(t) = τ(1 − e^{−t/τ}),
        // 3.992 m at 25 s (the bound ±1.5 m/s never acts: e/τ < 1)
        let route = |t: &str| {
            format!(
                "[route]\nlookahead_m = 3.0\nwaypoints = [[0, 0, 5{t}0], [100, 0, 5{t}25], \
                 [200, 0, 5{t}50], [300, 0, 5{t}75]]\n"
            )
        };
        let on_time = drive_straight(&route(", "), &[25.0]);
        let e = SCHEDULE_TAU_S * (1.0 - (-25.0 / SCHEDULE_TAU_S).exp());
        assert!(
            (on_time[0] - (100.0 + e)).abs() < 0.05,
            "{on_time:?} vs {}",
            100.0 + e
        );
        // without the timetable the profile alone: 125 m
        let spaced = route(", ").replace(", 0]", "]").replace(", 25]", "]");
        let free = drive_straight(&spaced.replace(", 50]", "]").replace(", 75]", "]"), &[25.0]);
        assert!((free[0] - 125.0).abs() < 0.05, "{free:?}");
    }

    #[test]
    fn issue32_a_timetabled_stop_ends_at_its_scheduled_departure() {
        // a stop of 10 s at 100 m, reached (the profile: 5 m/s) well before its time 30 s: the
        // vehicle stands until 30 + 10 = 40 s and then leaves
        let toml = "[route]\nwaypoints = [[0, 0, 5, 0], [100, 0, 5, 30], [200, 0, 5, 60]]\n\
                    stops = [{ waypoint = 1, duration_s = 10.0 }]\n";
        let x = drive_straight(toml, &[30.0, 39.9, 41.0]);
        assert!(
            (x[0] - x[1]).abs() < 1e-9 && (x[0] - 100.0).abs() < 0.6,
            "{x:?}"
        );
        assert!(x[2] > x[1] + 0.2, "it leaves at 40 s: {x:?}");
    }

    #[test]
    fn a_bend_ahead_is_braked_for() {
        // three points on a circle of radius 10 m: curvature 0.1 / m
        let k = menger_curvature([10.0, 0.0], [0.0, 10.0], [-10.0, 0.0]);
        assert!((k - 0.1).abs() < 1e-12, "{k}");
        assert_eq!(menger_curvature([0.0, 0.0], [1.0, 0.0], [2.0, 0.0]), 0.0);
        // a right-angle corner at 50 m on a 20 m/s profile: the envelope there is √(a_y/κ)
        // with κ of the corner's three points (0.1414 / m at 10 m spacing), so the driver
        // aims below 20 m/s before it
        let s = Scenario::from_toml_str(
            "[route]\nmax_lateral_accel_mps2 = 2.0\nwaypoints = [[0, 0, 20], [40, 0, 20], \
             [50, 0, 20], [50, 10, 20], [50, 50, 20]]\n",
        )
        .expect("scenario");
        let route = s.route_resolved().expect("route");
        let Driver::Pursuit(p) = Driver::new(&route, s.geometry(), 4.0) else {
            panic!("a path");
        };
        let kappa = menger_curvature([40.0, 0.0], [50.0, 0.0], [50.0, 10.0]);
        let speed = |s: f64| p.profile_parts(s).map(|(raw, brake)| raw.min(brake));
        let at_corner = speed(50.0 - 1e-9).expect("profile");
        assert!(
            (at_corner - (2.0 / kappa).sqrt()).abs() < 1e-6,
            "{at_corner}"
        );
        assert!(speed(30.0).expect("profile") < 20.0);
    }
}
