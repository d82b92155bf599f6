//! Drivers: timed commands (teleoperation-like) and pure-pursuit path following.
//!
//! Timed commands hold speed and steer (or a yaw rate, converted with
//! `δ = atan(x_s·ω/v)`, DESIGN §7.8) from their `t` until the next command.
//! Pure pursuit (Coulter 1992): with the look-ahead point at distance `L_d` ahead along the
//! path and at bearing `α` in `base_link`, the steer angle is `δ = atan(2·x_s·sin α / L_d)`;
//! the speed is limited by `√(a_y,max/|κ|)` for the commanded curvature
//! `κ = 2 sin α / L_d` and by the braking distance to the path's end.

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
            } => Driver::Pursuit(PurePursuit::new(
                waypoints,
                *laps,
                *closed,
                *speed_mps,
                *lookahead_m,
                *max_lateral_accel_mps2,
                decel_mps2,
                geometry,
            )),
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
            Driver::Pursuit(p) => p.control(x, y, yaw),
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
