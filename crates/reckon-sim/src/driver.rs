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
//! speed or a stop ahead; at a stop it halts and waits the stop's duration. With a look-ahead
//! time the look-ahead distance is `max(L_d, lookahead_s · v)`.

use crate::scenario::{Command, Route};
use reckon_vehicle::AckermannGeometry;
use reckon_vehicle::dynamics::Controls;

/// Either driver.
#[derive(Debug, Clone)]
pub enum Driver {
    Timed {
        commands: Vec<Command>,
        geometry: AckermannGeometry,
    },
    Pursuit(PurePursuit),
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
                    p.set_profile(waypoints, *laps, *closed, speeds.as_deref(), stops);
                    p.lookahead_s = *lookahead_s;
                }
                Driver::Pursuit(p)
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
            holding: None,
            lookahead_s: None,
        }
    }

    /// Sets the speed profile (a speed per waypoint) and the stops `(waypoint, duration)`,
    /// repeated on every lap, on the path built by [`PurePursuit::new`] from the same
    /// waypoints. The profile becomes its braking envelope: no speed exceeds what braking at
    /// half the deceleration limit leaves from the next slower point or stop.
    pub fn set_profile(
        &mut self,
        waypoints: &[[f64; 2]],
        laps: u32,
        closed: bool,
        speeds: Option<&[f64]>,
        stops: &[(usize, f64)],
    ) {
        // the points of `new` again, each with its speed and its stop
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
        }
        debug_assert_eq!(pts.len(), self.pts.len());
        let m = pts.len().min(self.s.len());
        let mut env = v.clone();
        for k in 0..m {
            if wait[k] > 0.0 {
                env[k] = 0.0;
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
    }

    /// The profile's speed at arc length `s`: the faster of the segment's two ends (the
    /// vehicle's acceleration limit shapes the rise), braking for the envelope of the next
    /// point (`√(v² + 2ad)` at half the deceleration limit).
    fn profile_speed(&self, s: f64) -> Option<f64> {
        let (raw, env) = self.profile.as_ref()?;
        let i = self
            .s
            .partition_point(|v| *v <= s)
            .clamp(1, self.pts.len() - 1);
        let brake = (env[i] * env[i] + self.decel * (self.s[i] - s).max(0.0)).sqrt();
        Some(raw[i - 1].max(raw[i]).min(brake))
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
                (moved < 0.002).then(|| t + self.stops.first().map_or(0.0, |s| s.1))
            });
            if until.is_none_or(|u| t < u) {
                self.holding = Some(([x, y], until));
                return halt;
            }
            self.holding = None;
            self.stops.remove(0);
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
        let mut v = self.profile_speed(self.progress).unwrap_or(self.speed);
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
