//! Ackermann geometry: where the wheels are and how they point.
//!
//! `base_link` sits at the midpoint of the non-steered ("fixed") axle. The steered axle is at
//! `x_s = +L` (front-steered) or `x_s = −L` (rear-steered). With the virtual (bicycle) steer
//! angle δ of the steered axle the instantaneous centre of rotation lies on the fixed axle at
//! `y = R = x_s / tan δ`, and the yaw rate is `ω = v·tan δ / x_s` for the speed `v` of
//! `base_link`. A steered wheel at lateral offset `y_i` points along
//! `tan δ_i = x_s·tan δ / (x_s − y_i·tan δ)`, which gives `cot δ_o − cot δ_i = W/L`
//! (docs/sensor-models.md §2.5). A wheel at `p_i = (x_i, y_i)` with heading `δ_i` rolls at
//! `u_i = (v_x − ω·y_i)·cos δ_i + (v_y + ω·x_i)·sin δ_i` (the contact-point velocity
//! projected on the wheel's own heading); the perpendicular component is lateral slip.

use nalgebra::Vector2;

/// Joint names on `/joint_states`, in the wheel order used everywhere here: FL, FR, RL, RR.
pub const WHEEL_JOINTS: [&str; 4] = [
    "front_left_wheel_joint",
    "front_right_wheel_joint",
    "rear_left_wheel_joint",
    "rear_right_wheel_joint",
];

/// Joint names of the per-wheel steering angles (FL FR RL RR; only the steered pair is
/// published, with the Ackermann angles of the measured virtual angle).
pub const WHEEL_STEER_JOINTS: [&str; 4] = [
    "front_left_steering_joint",
    "front_right_steering_joint",
    "rear_left_steering_joint",
    "rear_right_steering_joint",
];

/// Joint name of the steering-angle sensor (the virtual bicycle steer angle δ, radians).
pub const STEERING_JOINT: &str = "steering_joint";

/// Which axle steers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SteerAxle {
    #[default]
    Front,
    Rear,
}

impl SteerAxle {
    /// The scenario file's name (`front`, `rear`).
    pub fn name(self) -> &'static str {
        match self {
            SteerAxle::Front => "front",
            SteerAxle::Rear => "rear",
        }
    }
}

impl std::str::FromStr for SteerAxle {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "front" => Ok(SteerAxle::Front),
            "rear" => Ok(SteerAxle::Rear),
            other => Err(format!("\"{other}\": must be \"front\" or \"rear\"")),
        }
    }
}

/// Geometry of a four-wheeled Ackermann vehicle (one track width for both axles).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AckermannGeometry {
    /// Distance between the axles, m.
    pub wheelbase_m: f64,
    /// Distance between the left and right wheel contact points, m.
    pub track_m: f64,
    /// Nominal (calibrated) effective rolling radius, m.
    pub wheel_radius_m: f64,
    pub steer_axle: SteerAxle,
}

impl Default for AckermannGeometry {
    /// The thesis vehicle (wheel radius and separation from the thesis, wheelbase assumed).
    fn default() -> Self {
        Self {
            wheelbase_m: 2.8,
            track_m: 1.9904,
            wheel_radius_m: 0.2615475,
            steer_axle: SteerAxle::Front,
        }
    }
}

impl AckermannGeometry {
    /// x of the steered axle in `base_link`: `+L` front-steered, `−L` rear-steered.
    pub fn steered_axle_x(&self) -> f64 {
        match self.steer_axle {
            SteerAxle::Front => self.wheelbase_m,
            SteerAxle::Rear => -self.wheelbase_m,
        }
    }

    /// Indices (FL FR RL RR order) of the steered wheels.
    pub fn steered_wheels(&self) -> [usize; 2] {
        match self.steer_axle {
            SteerAxle::Front => [0, 1],
            SteerAxle::Rear => [2, 3],
        }
    }

    /// Indices of the non-steered (fixed-axle) wheels, left then right.
    pub fn fixed_wheels(&self) -> [usize; 2] {
        match self.steer_axle {
            SteerAxle::Front => [2, 3],
            SteerAxle::Rear => [0, 1],
        }
    }

    /// Whether wheel `i` (FL FR RL RR) is steered.
    pub fn is_steered(&self, i: usize) -> bool {
        self.steered_wheels().contains(&i)
    }

    /// Wheel contact points in `base_link` (FL FR RL RR), m.
    pub fn wheel_positions(&self) -> [Vector2<f64>; 4] {
        let h = 0.5 * self.track_m;
        let (xf, xr) = match self.steer_axle {
            SteerAxle::Front => (self.wheelbase_m, 0.0),
            SteerAxle::Rear => (0.0, -self.wheelbase_m),
        };
        [
            Vector2::new(xf, h),
            Vector2::new(xf, -h),
            Vector2::new(xr, h),
            Vector2::new(xr, -h),
        ]
    }

    /// Ackermann steer angle of each wheel (FL FR RL RR) for the virtual steer angle δ;
    /// 0 for the fixed wheels. Well defined for |δ| < π/2 (the inner wheel may exceed π/2
    /// only for extreme δ; `atan2` keeps the angle continuous there).
    pub fn wheel_steer_angles(&self, delta: f64) -> [f64; 4] {
        let xs = self.steered_axle_x();
        let t = delta.tan();
        let s = xs.signum();
        let pos = self.wheel_positions();
        let mut out = [0.0; 4];
        for i in self.steered_wheels() {
            let yi = pos[i].y;
            out[i] = (s * xs * t).atan2(s * (xs - yi * t));
        }
        out
    }

    /// `(cos δ_i, sin δ_i)` of each wheel's Ackermann steer angle, without trigonometric
    /// calls (the same angles as [`Self::wheel_steer_angles`]).
    pub fn wheel_steer_cos_sin(&self, delta: f64) -> [(f64, f64); 4] {
        let xs = self.steered_axle_x();
        let t = delta.tan();
        let sg = xs.signum();
        let h = 0.5 * self.track_m;
        let mut out = [(1.0, 0.0); 4];
        let [l, r] = self.steered_wheels();
        for (i, yi) in [(l, h), (r, -h)] {
            let num = sg * xs * t;
            let den = sg * (xs - yi * t);
            let n = (num * num + den * den).sqrt();
            out[i] = (den / n, num / n);
        }
        out
    }

    /// Rolling speeds from precomputed `(cos δ_i, sin δ_i)`.
    pub fn rolling_speeds_cs(
        &self,
        v_in_base: Vector2<f64>,
        omega: f64,
        cs: &[(f64, f64); 4],
    ) -> [f64; 4] {
        let pos = self.wheel_positions();
        std::array::from_fn(|i| {
            let (c, s) = cs[i];
            (v_in_base.x - omega * pos[i].y) * c + (v_in_base.y + omega * pos[i].x) * s
        })
    }

    /// Kinematic yaw rate `ω = v·tan δ / x_s` for `base_link` speed `v`.
    pub fn yaw_rate(&self, v: f64, delta: f64) -> f64 {
        v * delta.tan() / self.steered_axle_x()
    }

    /// Virtual steer angle that gives yaw rate `omega` at speed `v`: `δ = atan(x_s·ω/v)`;
    /// 0 when `v` is (nearly) zero (a yaw rate cannot be commanded at standstill).
    pub fn steer_for_yaw_rate(&self, v: f64, omega: f64) -> f64 {
        if v.abs() < 1e-6 {
            return 0.0;
        }
        (self.steered_axle_x() * omega / v).atan()
    }

    /// Rolling speed of each wheel (m/s along its own heading) for the `base_link` velocity
    /// `v_in_base` (x, y), yaw rate `omega` and per-wheel steer angles.
    pub fn rolling_speeds(
        &self,
        v_in_base: Vector2<f64>,
        omega: f64,
        wheel_steer: &[f64; 4],
    ) -> [f64; 4] {
        let pos = self.wheel_positions();
        let mut out = [0.0; 4];
        for i in 0..4 {
            let (s, c) = wheel_steer[i].sin_cos();
            out[i] = (v_in_base.x - omega * pos[i].y) * c + (v_in_base.y + omega * pos[i].x) * s;
        }
        out
    }

    /// Coefficients `(a_i, b_i)` with `u_i = a_i·v_x + b_i·ω` for a vehicle without lateral
    /// velocity at `base_link` (the non-holonomic constraint of the fixed axle).
    pub fn rolling_coefficients(&self, wheel_steer: &[f64; 4]) -> [(f64, f64); 4] {
        let pos = self.wheel_positions();
        let mut out = [(0.0, 0.0); 4];
        for i in 0..4 {
            let (s, c) = wheel_steer[i].sin_cos();
            out[i] = (c, -pos[i].y * c + pos[i].x * s);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn ackermann_cot_relation_holds(delta in 0.01f64..0.9, rear in proptest::bool::ANY) {
            let g = AckermannGeometry {
                steer_axle: if rear { SteerAxle::Rear } else { SteerAxle::Front },
                ..Default::default()
            };
            let d = g.wheel_steer_angles(if rear { -delta } else { delta });
            let [l, r] = g.steered_wheels();
            // Left turn: left wheel inner. cot δo − cot δi = W/L (magnitudes).
            let (inner, outer) = (d[l].abs(), d[r].abs());
            prop_assert!(inner > outer);
            let lhs = 1.0 / outer.tan() - 1.0 / inner.tan();
            prop_assert!((lhs - g.track_m / g.wheelbase_m).abs() < 1e-9);
        }

        #[test]
        fn kinematic_wheels_roll_without_lateral_slip(delta in -0.7f64..0.7, v in -3.0f64..3.0) {
            let g = AckermannGeometry::default();
            let w = g.yaw_rate(v, delta);
            let st = g.wheel_steer_angles(delta);
            let pos = g.wheel_positions();
            for i in 0..4 {
                // lateral (perpendicular) component of the contact velocity is zero.
                let vx = v - w * pos[i].y;
                let vy = w * pos[i].x;
                let lat = -st[i].sin() * vx + st[i].cos() * vy;
                prop_assert!(lat.abs() < 1e-9);
            }
        }
    }

    #[test]
    fn rear_wheel_speeds_match_closed_form() {
        // v_RL = v − ω W/2, v_RR = v + ω W/2; v_FL = sqrt((v − ωW/2)² + (ωL)²).
        let g = AckermannGeometry::default();
        let (v, delta) = (2.0, 0.3);
        let w = g.yaw_rate(v, delta);
        let u = g.rolling_speeds(Vector2::new(v, 0.0), w, &g.wheel_steer_angles(delta));
        let h = g.track_m / 2.0;
        assert_relative_eq!(u[2], v - w * h, epsilon = 1e-12);
        assert_relative_eq!(u[3], v + w * h, epsilon = 1e-12);
        let fl = ((v - w * h).powi(2) + (w * g.wheelbase_m).powi(2)).sqrt();
        assert_relative_eq!(u[0], fl, epsilon = 1e-12);
    }

    #[test]
    fn trig_free_steer_angles_match() {
        for rear in [false, true] {
            let g = AckermannGeometry {
                steer_axle: if rear {
                    SteerAxle::Rear
                } else {
                    SteerAxle::Front
                },
                ..Default::default()
            };
            for d in [-0.7, -0.2, 0.0, 0.3, 0.78] {
                let a = g.wheel_steer_angles(d);
                let cs = g.wheel_steer_cos_sin(d);
                for i in 0..4 {
                    assert_relative_eq!(cs[i].0, a[i].cos(), epsilon = 1e-12);
                    assert_relative_eq!(cs[i].1, a[i].sin(), epsilon = 1e-12);
                }
            }
        }
    }

    #[test]
    fn yaw_rate_command_round_trips() {
        let g = AckermannGeometry::default();
        let d = g.steer_for_yaw_rate(1.5, 0.2);
        assert_relative_eq!(g.yaw_rate(1.5, d), 0.2, epsilon = 1e-12);
        assert_relative_eq!(d, (2.8f64 * 0.2 / 1.5).atan(), epsilon = 1e-12);
        assert_eq!(g.steer_for_yaw_rate(0.0, 0.2), 0.0);
    }
}
