//! Planar vehicle dynamics: kinematic bicycle at low speed, dynamic bicycle above it.
//!
//! State: pose of `base_link` in `odom` (x, y, ψ), velocity of the centre of gravity (CG) in
//! body axes (v_x, v_y), yaw rate r, the actual steer angle δ of the steered axle, the true
//! rotation angle of each wheel.
//!
//! Tyres (docs/sensor-models.md §2.4), per axle j at body x-offset `d_j` from the CG:
//! - vertical load `F_z,j` from the CG position and longitudinal load transfer `m·a_x·h/L`;
//! - cornering stiffness per wheel `C_α = c_α·F_z0·(F_z/F_z0)^0.8` (load-degressive, so a
//!   heavier vehicle needs larger slip angles for the same lateral acceleration);
//! - slip angle `α_j = −atan(u_lat/|u_long|)` of the contact velocity in the wheel frame
//!   (= δ − atan((v_y + d_j·r)/v_x) when driving forward);
//! - lateral force `F_y = F_max·tanh(C_α·α/F_max)`: linear for small α, saturating at the
//!   friction-circle remainder `F_max = √((μF_z)² − F_x²)`;
//! - drive force on the non-steered axle from a speed controller (`a = k_v·(v_cmd − v_x)`,
//!   limited) and the longitudinal slip ratio from the inverted saturating curve
//!   `F_x = μF_z·tanh(C_κ·κ/(μF_z))` (quasi-static wheel dynamics) while the demand stays
//!   below `0.99·μ·F_z`;
//! - wheel spin and lock: when the demand exceeds that limit the drive wheels break loose.
//!   The axle then transmits `±0.99·μ·F_z`, and the drive (speed-controlled, so it keeps
//!   tracking its own ramp `a_rim = k_v·(v_cmd − v_rim)`, limited) runs the rims ahead of, or
//!   behind, the vehicle: the excess rim speed `s` obeys `ṡ = a_rim − v̇_x`. The wheels grip
//!   again when `s` returns to zero; a braked rim cannot turn backwards (locked wheel,
//!   κ = −1). Slip ratio of each drive wheel: `κ = (ω·r_e − u)/max(|u|, 0.05 m/s)`.
//!
//! Equations of motion at the CG: `m(v̇_x − r·v_y) = ΣF_x`, `m(v̇_y + r·v_x) = ΣF_y`,
//! `I_z·ṙ = Σ d_j·F_y,j`. Steady state: `δ = L/R + K_us·a_y`,
//! `K_us = (m/L)(l_r/C_αf − l_f/C_αr)` ([`VehicleParams::understeer_gradient`]).
//! Below `blend_speeds.0` the lateral states `x = (v_y, r)` follow the kinematic bicycle
//! (`r = v·tan δ/x_s`, no lateral slip at the fixed axle); above `blend_speeds.1`, pure
//! dynamics; in between their *derivative* is blended,
//! `ẋ = w·f_dyn(x) + (1 − w)·(x_kin − x)/τ_b` (weight `w` linear in the speed, relaxation
//! onto the kinematic solution with `τ_b` = [`BLEND_RELAXATION_S`]), and
//! [`VehicleModel::accelerations`] gives the accelerometer that same derivative. (Mixing
//! the *states* after each step, `x ← w·(dynamic step) + (1 − w)·x_kin`, is a relaxation
//! with the step as time constant: the motion then depends on the step sizes, and the
//! blended derivative the accelerometer read was not the motion's — 55 % of the centripetal
//! acceleration in a steady 1.2 m/s turn, issue 14.)
//! The effective rolling radius of each wheel shrinks with load:
//! `r_e = r_nom·(1 + ε_i) − (F_z,i − F_z,i,empty)/(3·k_z)` (Pacejka's δ_z/3 rule).

use crate::geometry::AckermannGeometry;
use nalgebra::Vector2;

pub use reckon_core::GRAVITY;

/// Time constant (s) with which the lateral states relax onto the kinematic bicycle between
/// the blend speeds (module docs): the simulator's longest physics step, so at 5 ms steps
/// the relaxation per step, `1 − w`, is the one the former state mixing had, and the
/// motion stays what it was there (Heun is stable for steps up to `2τ_b`). With 20 ms the
/// locked-wheel skids of `slippery-patch` lasted longer into the blend and its slip-detection
/// recall test fell below 90 % on one seed.
pub const BLEND_RELAXATION_S: f64 = 0.005;

/// Tyre construction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TyreKind {
    #[default]
    Pneumatic,
    Solid,
}

impl TyreKind {
    /// The scenario file's name (`pneumatic`, `solid`).
    pub fn name(self) -> &'static str {
        match self {
            TyreKind::Pneumatic => "pneumatic",
            TyreKind::Solid => "solid",
        }
    }
}

impl std::str::FromStr for TyreKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "pneumatic" => Ok(TyreKind::Pneumatic),
            "solid" => Ok(TyreKind::Solid),
            other => Err(format!("\"{other}\": must be \"pneumatic\" or \"solid\"")),
        }
    }
}

/// Normalised tyre coefficients (tuning-level numbers, docs/sensor-models.md §2.3–2.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TyreParams {
    /// Cornering stiffness per unit load at the reference load, 1/rad.
    pub cornering_per_load: f64,
    /// Longitudinal slip stiffness per unit load, 1/(unit slip).
    pub longitudinal_per_load: f64,
    /// Exponent of the load dependence `C ∝ F_z^n`.
    pub load_exponent: f64,
    /// Vertical stiffness per tyre, N/m (sets the loaded radius loss).
    pub vertical_stiffness_n_per_m: f64,
    /// Rolling-resistance coefficient.
    pub rolling_resistance: f64,
}

impl TyreKind {
    /// Pneumatic: C_α/F_z = 8 /rad, C_κ/F_z = 15, k_z = 7.5e5 N/m (≈2.5 % radius loss at a
    /// payload equal to the vehicle mass), c_rr = 0.015. Solid (press-on/superelastic):
    /// stiffer, C_α/F_z = 11 /rad, C_κ/F_z = 20, k_z = 2.5e6 N/m (≈0.75 %), c_rr = 0.010.
    pub fn params(self) -> TyreParams {
        match self {
            TyreKind::Pneumatic => TyreParams {
                cornering_per_load: 8.0,
                longitudinal_per_load: 15.0,
                load_exponent: 0.8,
                vertical_stiffness_n_per_m: 7.5e5,
                rolling_resistance: 0.015,
            },
            TyreKind::Solid => TyreParams {
                cornering_per_load: 11.0,
                longitudinal_per_load: 20.0,
                load_exponent: 0.8,
                vertical_stiffness_n_per_m: 2.5e6,
                rolling_resistance: 0.010,
            },
        }
    }
}

/// Physical parameters of the vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleParams {
    pub geometry: AckermannGeometry,
    /// Empty vehicle mass, kg.
    pub mass_kg: f64,
    pub payload_kg: f64,
    /// CG of the empty vehicle, x in `base_link`, m.
    pub cog_x_m: f64,
    pub cog_height_m: f64,
    /// Payload CG, x in `base_link`, m; and its height.
    pub payload_x_m: f64,
    pub payload_height_m: f64,
    pub tyre: TyreKind,
    /// Default floor friction coefficient μ.
    pub friction: f64,
    pub max_steer_rad: f64,
    /// Steering actuator rate limit, rad/s.
    pub steer_rate_rps: f64,
    /// Steering actuator first-order lag, s.
    pub steer_time_constant_s: f64,
    pub max_speed_mps: f64,
    pub max_accel_mps2: f64,
    pub max_decel_mps2: f64,
    /// Speed-controller gain, 1/s.
    pub speed_gain: f64,
    /// Relative error of each wheel's true rolling radius vs the nominal (FL FR RL RR).
    pub wheel_radius_error: [f64; 4],
    /// False: no slip at all (kinematic bicycle, κ = 0) — the "ideal vehicle".
    pub slip: bool,
    /// Speeds (m/s) between which kinematic and dynamic lateral states are blended.
    pub blend_speeds: (f64, f64),
}

impl Default for VehicleParams {
    fn default() -> Self {
        let geometry = AckermannGeometry::default();
        Self {
            geometry,
            mass_kg: 6000.0,
            payload_kg: 0.0,
            cog_x_m: 0.55 * geometry.wheelbase_m,
            cog_height_m: 0.8,
            payload_x_m: 0.5 * geometry.wheelbase_m,
            payload_height_m: 1.2,
            tyre: TyreKind::Pneumatic,
            friction: 0.7,
            // the thesis' value (≈ π/4, as written in its URDF)
            #[allow(clippy::approx_constant)]
            max_steer_rad: 0.785398,
            steer_rate_rps: 0.7,
            steer_time_constant_s: 0.1,
            max_speed_mps: 5.0,
            max_accel_mps2: 0.8,
            max_decel_mps2: 1.5,
            speed_gain: 2.0,
            wheel_radius_error: [0.0; 4],
            slip: true,
            blend_speeds: (0.5, 1.5),
        }
    }
}

/// Axle loads, N: `(fixed, steered)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxleLoads {
    pub fixed: f64,
    pub steered: f64,
}

impl VehicleParams {
    pub fn total_mass(&self) -> f64 {
        self.mass_kg + self.payload_kg
    }

    /// Combined CG x in `base_link`, m.
    pub fn cg_x(&self) -> f64 {
        (self.mass_kg * self.cog_x_m + self.payload_kg * self.payload_x_m) / self.total_mass()
    }

    /// Combined CG height, m.
    pub fn cg_height(&self) -> f64 {
        (self.mass_kg * self.cog_height_m + self.payload_kg * self.payload_height_m)
            / self.total_mass()
    }

    /// Yaw inertia about the CG: `m_v·l_f·l_r` for the vehicle (a common approximation)
    /// plus the payload as a 1 m × 1 m block at its position.
    pub fn yaw_inertia(&self) -> f64 {
        let xs = self.geometry.steered_axle_x();
        let xcg = self.cg_x();
        let lv = (self.cog_x_m * (xs - self.cog_x_m))
            .abs()
            .max(0.05 * xs * xs);
        self.mass_kg * (lv + (self.cog_x_m - xcg).powi(2))
            + self.payload_kg * ((self.payload_x_m - xcg).powi(2) + 1.0 / 6.0)
    }

    /// Signed distances from the CG to the axles along x: `(d_fixed, d_steered)`.
    pub fn axle_offsets(&self) -> (f64, f64) {
        let xcg = self.cg_x();
        (-xcg, self.geometry.steered_axle_x() - xcg)
    }

    /// Axle loads for a longitudinal acceleration `a_x` of the CG (m/s²).
    pub fn axle_loads(&self, a_x: f64) -> AxleLoads {
        let m = self.total_mass();
        let l = self.geometry.wheelbase_m;
        let (df, ds) = self.axle_offsets();
        let w = m * GRAVITY;
        // static share: load on an axle ∝ distance of the CG to the other axle
        let fixed = w * ds.abs() / l;
        let steered = w * df.abs() / l;
        // transfer towards the rear under acceleration
        let transfer = m * a_x * self.cg_height() / l;
        let front_is_steered = ds > df;
        let (fixed, steered) = if front_is_steered {
            (fixed + transfer, steered - transfer)
        } else {
            (fixed - transfer, steered + transfer)
        };
        AxleLoads {
            fixed: fixed.max(0.0),
            steered: steered.max(0.0),
        }
    }

    /// Reference wheel load `F_z0`: the empty vehicle's weight over four wheels.
    pub fn reference_wheel_load(&self) -> f64 {
        self.mass_kg * GRAVITY / 4.0
    }

    /// Cornering stiffness of one axle (two tyres) carrying `axle_load` N, N/rad.
    pub fn axle_cornering_stiffness(&self, axle_load: f64) -> f64 {
        let tp = self.tyre.params();
        let fz0 = self.reference_wheel_load();
        let fz = 0.5 * axle_load.max(0.0);
        2.0 * tp.cornering_per_load * fz0 * (fz / fz0).powf(tp.load_exponent)
    }

    /// Closed-form understeer gradient `K_us = (m/L)(l_r/C_αf − l_f/C_αr)` (rad per m/s²) at
    /// the static loads, for the steered axle in the role of "front".
    pub fn understeer_gradient(&self) -> f64 {
        let loads = self.axle_loads(0.0);
        let (df, ds) = self.axle_offsets();
        let cs = self.axle_cornering_stiffness(loads.steered);
        let cf = self.axle_cornering_stiffness(loads.fixed);
        let m = self.total_mass();
        let l = self.geometry.wheelbase_m;
        // distance CG→steered axle is |ds|, CG→fixed axle is |df|
        (m / l) * (df.abs() / cs - ds.abs() / cf)
    }

    /// Per-wheel loads (FL FR RL RR) for axle loads (equal split left/right).
    pub fn wheel_loads(&self, loads: AxleLoads) -> [f64; 4] {
        std::array::from_fn(|i| {
            if self.geometry.is_steered(i) {
                0.5 * loads.steered
            } else {
                0.5 * loads.fixed
            }
        })
    }

    /// True effective rolling radius of each wheel under the given axle loads.
    pub fn effective_radii(&self, loads: AxleLoads) -> [f64; 4] {
        let empty = VehicleParams {
            payload_kg: 0.0,
            ..self.clone()
        };
        let fz = self.wheel_loads(loads);
        let fz_empty = empty.wheel_loads(empty.axle_loads(0.0));
        let kz = self.tyre.params().vertical_stiffness_n_per_m;
        let r = self.geometry.wheel_radius_m;
        let mut out = [0.0; 4];
        for i in 0..4 {
            out[i] = r * (1.0 + self.wheel_radius_error[i]) - (fz[i] - fz_empty[i]) / (3.0 * kz);
        }
        out
    }
}

/// Driver inputs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Controls {
    pub speed_mps: f64,
    pub steer_rad: f64,
}

/// Full simulation state.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VehicleState {
    /// `base_link` in `odom`.
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    /// CG velocity in body axes, m/s.
    pub vx: f64,
    pub vy: f64,
    /// Yaw rate, rad/s.
    pub r: f64,
    /// Actual virtual steer angle and its rate.
    pub delta: f64,
    pub delta_rate: f64,
    /// Last longitudinal acceleration of the CG (for load transfer), m/s².
    pub ax: f64,
    /// True wheel rotation angles (FL FR RL RR), rad, and rates, rad/s.
    pub wheel_angle: [f64; 4],
    pub wheel_rate: [f64; 4],
    /// Longitudinal slip ratio per wheel and slip angle per axle (fixed, steered).
    pub slip_ratio: [f64; 4],
    /// Excess rim speed of the drive axle while its wheels spin (> 0) or lock (< 0), m/s;
    /// zero while they grip.
    pub drive_spin_mps: f64,
    pub slip_angle: [f64; 2],
    /// Path length driven by `base_link`, m.
    pub distance_m: f64,
}

/// Accelerations at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Accelerations {
    /// CG acceleration in body axes (includes the centripetal terms), m/s².
    pub a_cg_in_body: Vector2<f64>,
    /// Yaw acceleration, rad/s².
    pub yaw_accel: f64,
}

/// Result of evaluating the forces at one state.
#[derive(Debug, Clone, Copy)]
struct Eval {
    vx_dot: f64,
    vy_dot: f64,
    r_dot: f64,
    kappa_drive: f64,
    alpha: [f64; 2],
    /// Rate of the drive axle's excess rim speed (zero while gripping), m/s².
    spin_dot: f64,
}

/// Friction coefficient under each axle: `(fixed, steered)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxleFriction {
    pub fixed: f64,
    pub steered: f64,
}

/// The vehicle model: parameters plus the integrator.
#[derive(Debug, Clone)]
pub struct VehicleModel {
    pub params: VehicleParams,
    mass: f64,
    inertia: f64,
    d_fixed: f64,
    d_steered: f64,
    cg_x: f64,
    empty_wheel_loads: [f64; 4],
    static_tyres: AxleTyres,
    /// dC/dF_z of each axle at the static load (fixed, steered).
    stiffness_slope: (f64, f64),
}

/// Per-step tyre quantities that depend only on the axle loads.
#[derive(Debug, Clone, Copy)]
struct AxleTyres {
    loads: AxleLoads,
    c_fixed: f64,
    c_steer: f64,
}

/// atan with a series for small arguments (|x| < 0.1: error < x⁹/9 ≈ 1e-10).
fn fast_atan(x: f64) -> f64 {
    if x.abs() < 0.1 {
        let x2 = x * x;
        x * (1.0 - x2 * (1.0 / 3.0 - x2 * (0.2 - x2 / 7.0)))
    } else {
        x.atan()
    }
}

/// tanh with a series for small arguments (|z| < 0.2: relative error < 1e-7).
fn fast_tanh(z: f64) -> f64 {
    if z.abs() < 0.2 {
        let z2 = z * z;
        z * (1.0 - z2 * (1.0 / 3.0 - z2 * (2.0 / 15.0 - z2 * 17.0 / 315.0)))
    } else {
        z.tanh()
    }
}

/// atanh with a series for small arguments (|x| < 0.2: relative error < 1e-7).
fn fast_atanh(x: f64) -> f64 {
    if x.abs() < 0.2 {
        let x2 = x * x;
        x * (1.0 + x2 * (1.0 / 3.0 + x2 * (0.2 + x2 * (1.0 / 7.0 + x2 / 9.0))))
    } else {
        x.atanh()
    }
}

fn slip_angle(u_long: f64, u_lat: f64) -> f64 {
    -fast_atan(u_lat / u_long.abs().max(0.05))
}

impl VehicleModel {
    pub fn new(params: VehicleParams) -> Self {
        let (d_fixed, d_steered) = params.axle_offsets();
        let empty = VehicleParams {
            payload_kg: 0.0,
            ..params.clone()
        };
        let loads = params.axle_loads(0.0);
        let n = params.tyre.params().load_exponent;
        let c_fixed = params.axle_cornering_stiffness(loads.fixed);
        let c_steer = params.axle_cornering_stiffness(loads.steered);
        let slope = |c: f64, f: f64| if f > 0.0 { n * c / f } else { 0.0 };
        Self {
            static_tyres: AxleTyres {
                loads,
                c_fixed,
                c_steer,
            },
            stiffness_slope: (slope(c_fixed, loads.fixed), slope(c_steer, loads.steered)),
            mass: params.total_mass(),
            inertia: params.yaw_inertia(),
            d_fixed,
            d_steered,
            cg_x: params.cg_x(),
            empty_wheel_loads: empty.wheel_loads(empty.axle_loads(0.0)),
            params,
        }
    }

    /// Longitudinal acceleration the speed controller asks for.
    fn accel_demand(&self, vx: f64, cmd: f64) -> f64 {
        let p = &self.params;
        let target = cmd.clamp(-p.max_speed_mps, p.max_speed_mps);
        (p.speed_gain * (target - vx)).clamp(-p.max_decel_mps2, p.max_accel_mps2)
    }

    /// Blend weight of the dynamic model at speed `vx`.
    pub fn dynamic_weight(&self, vx: f64) -> f64 {
        if !self.params.slip {
            return 0.0;
        }
        let (a, b) = self.params.blend_speeds;
        ((vx.abs() - a) / (b - a).max(1e-9)).clamp(0.0, 1.0)
    }

    /// Kinematic lateral states (v_y of the CG, r) for speed `vx` and steer `delta`.
    pub fn kinematic_lateral(&self, vx: f64, delta: f64) -> (f64, f64) {
        let r = self.params.geometry.yaw_rate(vx, delta);
        (r * self.cg_x, r)
    }

    /// Axle loads and cornering stiffnesses at longitudinal acceleration `ax`; the
    /// stiffness is linearised in the load transfer around the static load
    /// (`C ∝ F_z^n`: relative error ≈ n(1−n)/2·(ΔF/F)², < 0.1 % for 10 % transfer).
    fn tyres(&self, ax: f64) -> AxleTyres {
        let loads = self.params.axle_loads(ax);
        let st = &self.static_tyres;
        AxleTyres {
            loads,
            c_fixed: (st.c_fixed + self.stiffness_slope.0 * (loads.fixed - st.loads.fixed))
                .max(0.0),
            c_steer: (st.c_steer + self.stiffness_slope.1 * (loads.steered - st.loads.steered))
                .max(0.0),
        }
    }

    fn eval(
        &self,
        s: &VehicleState,
        delta: f64,
        cmd: f64,
        mu: AxleFriction,
        ty: &AxleTyres,
    ) -> Eval {
        let p = &self.params;
        let m = self.mass;
        let loads = ty.loads;
        let a_dem = self.accel_demand(s.vx, cmd);
        let tp = p.tyre.params();
        let rr = tp.rolling_resistance * m * GRAVITY * (s.vx / 0.05).clamp(-1.0, 1.0);
        if !p.slip {
            return Eval {
                vx_dot: a_dem,
                vy_dot: 0.0,
                r_dot: 0.0,
                kappa_drive: 0.0,
                alpha: [0.0; 2],
                spin_dot: 0.0,
            };
        }
        // drive force on the fixed axle: grip below the traction limit, spin/lock above it
        let fmax_fixed = mu.fixed * loads.fixed;
        let f_cap = 0.99 * fmax_fixed;
        let f_req = m * a_dem + rr;
        let spinning = s.drive_spin_mps != 0.0 || f_req.abs() > f_cap;
        let f_drive = if !spinning {
            f_req
        } else if s.drive_spin_mps != 0.0 {
            s.drive_spin_mps.signum() * f_cap
        } else {
            f_req.signum() * f_cap
        };
        let kappa = if fmax_fixed > 0.0 {
            let c_k = tp.longitudinal_per_load * loads.fixed;
            (fmax_fixed / c_k) * fast_atanh(f_drive / fmax_fixed)
        } else {
            0.0
        };
        // lateral forces
        let (c_fixed, c_steer) = (ty.c_fixed, ty.c_steer);
        let a_fixed = slip_angle(s.vx, s.vy + self.d_fixed * s.r);
        let (sd, cd) = delta.sin_cos();
        let ux = s.vx;
        let uy = s.vy + self.d_steered * s.r;
        let a_steer = slip_angle(cd * ux + sd * uy, -sd * ux + cd * uy);
        let lat = |c: f64, alpha: f64, fmax: f64| {
            if fmax <= 0.0 {
                0.0
            } else {
                fmax * fast_tanh(c * alpha / fmax)
            }
        };
        let fmax_lat_fixed = (fmax_fixed.powi(2) - f_drive.powi(2)).max(0.0).sqrt();
        let fy_fixed = lat(c_fixed, a_fixed, fmax_lat_fixed);
        let fy_steer = lat(c_steer, a_steer, mu.steered * loads.steered);
        let fx = f_drive - sd * fy_steer - rr;
        let fy = fy_fixed + cd * fy_steer;
        let mz = self.d_fixed * fy_fixed + self.d_steered * cd * fy_steer;
        let vx_dot = fx / m + s.r * s.vy;
        let spin_dot = if spinning {
            self.accel_demand(s.vx + s.drive_spin_mps, cmd) - vx_dot
        } else {
            0.0
        };
        Eval {
            vx_dot,
            vy_dot: fy / m - s.r * s.vx,
            r_dot: mz / self.inertia,
            kappa_drive: kappa,
            alpha: [a_fixed, a_steer],
            spin_dot,
        }
    }

    /// Steering actuator: first-order lag with rate and angle limits. Returns (δ, δ̇).
    fn steer_step(&self, delta: f64, cmd: f64, dt: f64) -> (f64, f64) {
        let p = &self.params;
        let target = cmd.clamp(-p.max_steer_rad, p.max_steer_rad);
        let tau = p.steer_time_constant_s.max(1e-6);
        // exact lag step, then the rate limit
        let x = dt / tau;
        // 1 − e^{−x}, by series for the small steps used here
        let one_minus_exp = if x < 0.05 {
            x * (1.0 - x * (0.5 - x / 6.0))
        } else {
            1.0 - (-x).exp()
        };
        let lag = (target - delta) * one_minus_exp;
        let max_d = p.steer_rate_rps * dt;
        let d = lag.clamp(-max_d, max_d);
        let nd = (delta + d).clamp(-p.max_steer_rad, p.max_steer_rad);
        (nd, if dt > 0.0 { (nd - delta) / dt } else { 0.0 })
    }

    /// Accelerations at the current state (for the accelerometer): the derivative
    /// [`VehicleModel::step`] integrates, `w·dynamic + (1 − w)·(x_kin − x)/τ_b` for the
    /// lateral states between the blend speeds, the kinematic derivative below them.
    pub fn accelerations(
        &self,
        s: &VehicleState,
        controls: Controls,
        mu: AxleFriction,
    ) -> Accelerations {
        let e = self.eval(s, s.delta, controls.speed_mps, mu, &self.tyres(s.ax));
        let w = self.dynamic_weight(s.vx);
        let xs = self.params.geometry.steered_axle_x();
        let t = s.delta.tan();
        let r_dot_kin = (e.vx_dot * t + s.vx * s.delta_rate * (1.0 + t * t)) / xs;
        let vy_dot_kin = r_dot_kin * self.cg_x;
        let (r_dot, vy_dot) = if w <= 0.0 {
            (r_dot_kin, vy_dot_kin)
        } else {
            self.blended_lateral_rates(s.vx, s.delta, s.vy, s.r, &e)
        };
        // inertial acceleration of the CG in body axes
        let ax_in = e.vx_dot - s.r * s.vy;
        let ay_in = vy_dot + s.r * s.vx;
        Accelerations {
            a_cg_in_body: Vector2::new(ax_in, ay_in),
            yaw_accel: r_dot,
        }
    }

    /// Rates `(ṙ, v̇_y)` of the lateral states between the blend speeds (module docs):
    /// `w·f_dyn + (1 − w)·(x_kin − x)/τ_b`; the dynamic derivative itself outside them (as
    /// the predictor of [`VehicleModel::step`] always used; below the blend the step then
    /// sets the kinematic states).
    fn blended_lateral_rates(&self, vx: f64, delta: f64, vy: f64, r: f64, e: &Eval) -> (f64, f64) {
        let w = self.dynamic_weight(vx);
        if w <= 0.0 || w >= 1.0 {
            return (e.r_dot, e.vy_dot);
        }
        let (vy_kin, r_kin) = self.kinematic_lateral(vx, delta);
        let k = (1.0 - w) / BLEND_RELAXATION_S;
        (
            w * e.r_dot + k * (r_kin - r),
            w * e.vy_dot + k * (vy_kin - vy),
        )
    }

    /// True effective rolling radii for the axle loads (as
    /// [`VehicleParams::effective_radii`], with the empty loads cached).
    pub fn effective_radii(&self, loads: AxleLoads) -> [f64; 4] {
        let fz = self.params.wheel_loads(loads);
        let kz = self.params.tyre.params().vertical_stiffness_n_per_m;
        let r = self.params.geometry.wheel_radius_m;
        std::array::from_fn(|i| {
            r * (1.0 + self.params.wheel_radius_error[i])
                - (fz[i] - self.empty_wheel_loads[i]) / (3.0 * kz)
        })
    }

    /// Velocity of `base_link` in body axes.
    pub fn base_velocity(&self, s: &VehicleState) -> Vector2<f64> {
        // v_base = v_cg − ω × p_cg, p_cg = (x_cg, 0)
        Vector2::new(s.vx, s.vy - s.r * self.cg_x)
    }

    /// Advances the state by `dt` seconds (Heun for the velocities, exact arc for the pose).
    pub fn step(&self, s: &mut VehicleState, controls: Controls, mu: AxleFriction, dt: f64) {
        if dt <= 0.0 {
            return;
        }
        let old = s.clone();
        let (delta1, delta_rate) = self.steer_step(s.delta, controls.steer_rad, dt);
        let ty = self.tyres(old.ax);
        let e0 = self.eval(&old, old.delta, controls.speed_mps, mu, &ty);
        let (r_dot0, vy_dot0) = self.blended_lateral_rates(old.vx, old.delta, old.vy, old.r, &e0);
        let mut pred = old.clone();
        pred.vx += e0.vx_dot * dt;
        pred.vy += vy_dot0 * dt;
        pred.r += r_dot0 * dt;
        // the predictor's spin must not cross zero (that would flip the force's direction)
        let s_pred = old.drive_spin_mps + e0.spin_dot * dt;
        pred.drive_spin_mps = if s_pred * old.drive_spin_mps < 0.0 {
            0.0
        } else {
            s_pred
        };
        let e1 = self.eval(&pred, delta1, controls.speed_mps, mu, &ty);
        let (r_dot1, vy_dot1) = self.blended_lateral_rates(pred.vx, delta1, pred.vy, pred.r, &e1);
        let vx = old.vx + 0.5 * (e0.vx_dot + e1.vx_dot) * dt;
        let w = self.dynamic_weight(vx);
        s.vx = vx;
        if w <= 0.0 {
            let (vy_kin, r_kin) = self.kinematic_lateral(vx, delta1);
            s.vy = vy_kin;
            s.r = r_kin;
        } else {
            s.vy = old.vy + 0.5 * (vy_dot0 + vy_dot1) * dt;
            s.r = old.r + 0.5 * (r_dot0 + r_dot1) * dt;
        }
        s.delta = delta1;
        s.delta_rate = delta_rate;
        s.ax = (s.vx - old.vx) / dt;
        s.slip_angle = e1.alpha;
        s.drive_spin_mps = self.next_spin(&old, s.vx, 0.5 * (e0.spin_dot + e1.spin_dot), dt, {
            let ty1 = self.tyres(s.ax);
            let f_req = self.mass * self.accel_demand(s.vx, controls.speed_mps);
            f_req.abs() <= 0.99 * mu.fixed * ty1.loads.fixed
        });

        // pose: exact arc with the mean base velocity and yaw rate over the step
        let vb0 = self.base_velocity(&old);
        let vb1 = self.base_velocity(s);
        let vb = 0.5 * (vb0 + vb1);
        let wz = 0.5 * (old.r + s.r);
        let dpsi = wz * dt;
        let (dx, dy) = crate::odometry::arc_increment(vb.x * dt, vb.y * dt, dpsi);
        let (sy, cy) = old.yaw.sin_cos();
        s.x = old.x + cy * dx - sy * dy;
        s.y = old.y + sy * dx + cy * dy;
        s.yaw = reckon_core::rotation::wrap_angle(old.yaw + dpsi);
        s.distance_m = old.distance_m + (vb.norm() * dt);

        // wheels: roll along their own heading, with longitudinal slip on the drive axle
        let g = &self.params.geometry;
        let radii = self.effective_radii(self.params.axle_loads(s.ax));
        let delta_mid = 0.5 * (old.delta + s.delta);
        let u = g.rolling_speeds_cs(vb, wz, &g.wheel_steer_cos_sin(delta_mid));
        let kappa = if self.params.slip {
            e1.kappa_drive
        } else {
            0.0
        };
        let spin = 0.5 * (old.drive_spin_mps + s.drive_spin_mps);
        for i in 0..4 {
            let (k, excess) = if g.is_steered(i) {
                (0.0, 0.0)
            } else {
                (kappa, spin)
            };
            let mut rim = u[i] * (1.0 + k) + excess;
            if rim * u[i] < 0.0 {
                rim = 0.0; // a locked wheel does not turn backwards
            }
            s.slip_ratio[i] = if excess == 0.0 {
                k
            } else {
                (rim - u[i]) / u[i].abs().max(0.05)
            };
            let rate = rim / radii[i];
            s.wheel_rate[i] = rate;
            s.wheel_angle[i] = old.wheel_angle[i] + rate * dt;
        }
    }

    /// The drive axle's excess rim speed after a step: integrated while the wheels spin or
    /// lock, back to zero (grip) when it changes sign, or when the vehicle has (nearly) stopped
    /// and the demand fits the traction limit again (`demand_fits`); a braked rim stops at
    /// zero rim speed (`s ≥ −v_x` driving forwards, `s ≤ −v_x` backwards).
    fn next_spin(
        &self,
        old: &VehicleState,
        vx: f64,
        spin_dot: f64,
        dt: f64,
        demand_fits: bool,
    ) -> f64 {
        let s0 = old.drive_spin_mps;
        let s1 = s0 + spin_dot * dt;
        if s0 == 0.0 && spin_dot == 0.0 {
            return 0.0;
        }
        let dir = if s0 != 0.0 {
            s0.signum()
        } else {
            spin_dot.signum()
        };
        if s1 * dir <= 0.0 || (vx.abs() < 0.05 && demand_fits) {
            return 0.0;
        }
        if vx > 0.0 {
            s1.max(-vx)
        } else if vx < 0.0 {
            s1.min(-vx)
        } else {
            s1
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn run_circle(
        params: VehicleParams,
        v: f64,
        delta: f64,
        t_end: f64,
    ) -> (VehicleModel, VehicleState) {
        let model = VehicleModel::new(params);
        let mut s = VehicleState {
            vx: v,
            ..Default::default()
        };
        let mu = AxleFriction {
            fixed: 0.7,
            steered: 0.7,
        };
        let c = Controls {
            speed_mps: v,
            steer_rad: delta,
        };
        let dt = 0.002;
        let n = (t_end / dt) as usize;
        for _ in 0..n {
            model.step(&mut s, c, mu, dt);
        }
        (model, s)
    }

    /// Issue 14: between the blend speeds the accelerometer's lateral acceleration must be
    /// the one the states follow, whatever the step sizes (the simulator's steps are uneven:
    /// up to 5 ms, cut at every sensor event). Mixing the states after each step had the
    /// accelerometer read ~55 % of `r·v_x` in this steady turn.
    #[test]
    fn issue14_accelerometer_follows_the_blended_turn() {
        let model = VehicleModel::new(VehicleParams::default());
        let w = model.dynamic_weight(1.2);
        assert!(w > 0.0 && w < 1.0, "1.2 m/s is inside the blend ({w})");
        let mut s = VehicleState {
            vx: 1.2,
            ..Default::default()
        };
        let mu = AxleFriction {
            fixed: 0.7,
            steered: 0.7,
        };
        let c = Controls {
            speed_mps: 1.2,
            steer_rad: 0.5,
        };
        let steps = [0.005, 0.0017, 0.005, 0.0033, 0.005, 0.001];
        for k in 0..6000 {
            model.step(&mut s, c, mu, steps[k % steps.len()]);
        }
        // velocity of the CG in the world over a short window, differentiated
        let h = 0.001;
        let v_world = |s: &VehicleState| {
            let (sy, cy) = s.yaw.sin_cos();
            Vector2::new(cy * s.vx - sy * s.vy, sy * s.vx + cy * s.vy)
        };
        let a = model.accelerations(&s, c, mu).a_cg_in_body;
        let mut s1 = s.clone();
        model.step(&mut s1, c, mu, h);
        let dv = (v_world(&s1) - v_world(&s)) / h;
        let (sy, cy) = s.yaw.sin_cos();
        let a_motion = Vector2::new(cy * dv.x + sy * dv.y, -sy * dv.x + cy * dv.y);
        let centripetal = s.r * s.vx;
        assert!(centripetal > 0.25, "a steady turn ({centripetal} m/s²)");
        assert!(
            (a - a_motion).norm() < 0.01 * centripetal,
            "accelerometer {a:?} vs motion {a_motion:?}"
        );
    }

    #[test]
    fn steady_state_understeer_gradient_matches_closed_form() {
        // δ = L/R + K_us·a_y. Two steady circles at the same steer angle and different speeds
        // cancel the geometric (large-angle) terms: K_us = (L/R₁ − L/R₂)/(a₂ − a₁).
        let p = VehicleParams::default();
        let k_expected = p.understeer_gradient();
        let l = p.geometry.wheelbase_m;
        let delta = 0.03; // small angle: the formula is the linearisation
        let mut pts = vec![];
        for v in [1.8, 4.8] {
            let (_m, s) = run_circle(p.clone(), v, delta, 40.0);
            let speed = (s.vx * s.vx + s.vy * s.vy).sqrt();
            let radius = speed / s.r;
            pts.push((l / radius, speed * s.r));
        }
        let k = (pts[0].0 - pts[1].0) / (pts[1].1 - pts[0].1);
        eprintln!("K_us simulated {k:.4e}, closed form {k_expected:.4e} rad/(m/s²)");
        assert!(
            (k - k_expected).abs() < 0.05 * k_expected.abs(),
            "K_us measured {k} expected {k_expected}"
        );
        // and a rear-heavy vehicle (CG behind the middle) oversteers: K_us < 0 both ways
        let rear_heavy = VehicleParams {
            cog_x_m: 0.3 * l,
            ..VehicleParams::default()
        };
        let k_rh = rear_heavy.understeer_gradient();
        let mut pts = vec![];
        for v in [1.8, 3.0] {
            let (_m, s) = run_circle(rear_heavy.clone(), v, 0.03, 40.0);
            let speed = (s.vx * s.vx + s.vy * s.vy).sqrt();
            pts.push((l * s.r / speed, speed * s.r));
        }
        let k = (pts[0].0 - pts[1].0) / (pts[1].1 - pts[0].1);
        assert!(
            k_rh < 0.0 && (k - k_rh).abs() < 0.05 * k_rh.abs(),
            "rear-heavy K_us {k} vs {k_rh}"
        );
    }

    #[test]
    fn payload_increases_slip_angles_at_same_lateral_acceleration() {
        let empty = VehicleParams::default();
        let loaded = VehicleParams {
            payload_kg: 4000.0,
            ..VehicleParams::default()
        };
        let (_, s0) = run_circle(empty, 3.0, 0.08, 30.0);
        let (_, s1) = run_circle(loaded, 3.0, 0.08, 30.0);
        let ay0 = s0.vx * s0.r;
        let ay1 = s1.vx * s1.r;
        // slip angle per unit a_y: α/a_y = 1/(g·c_α(F_z)) grows with load (exponent 0.8)
        let k0 = s0.slip_angle[0].abs() / ay0;
        let k1 = s1.slip_angle[0].abs() / ay1;
        eprintln!("rear slip angle per a_y: empty {k0:.5}, loaded {k1:.5} rad/(m/s²)");
        assert!(k1 > k0 * 1.03, "empty {k0} loaded {k1}");
    }

    #[test]
    fn kinematic_circle_has_exact_radius() {
        let p = VehicleParams {
            slip: false,
            ..Default::default()
        };
        let delta = 0.3;
        let (_m, s) = run_circle(p.clone(), 1.0, delta, 20.0);
        assert_relative_eq!(
            s.r,
            1.0 * delta.tan() / p.geometry.wheelbase_m,
            epsilon = 1e-9
        );
    }

    #[test]
    fn loaded_pneumatic_radius_shrinks_by_about_delta_z_over_three() {
        let p = VehicleParams {
            payload_kg: 6000.0,
            ..Default::default()
        };
        let radii = p.effective_radii(p.axle_loads(0.0));
        let empty = VehicleParams::default();
        let fz = p.wheel_loads(p.axle_loads(0.0));
        let fz0 = empty.wheel_loads(empty.axle_loads(0.0));
        for i in 0..4 {
            let expect = p.geometry.wheel_radius_m - (fz[i] - fz0[i]) / (3.0 * 7.5e5);
            assert_relative_eq!(radii[i], expect, epsilon = 1e-12);
        }
        // total load doubles → mean radius loss ≈ mg/4/(3 k_z)
        let mean: f64 = radii.iter().sum::<f64>() / 4.0;
        let loss = 6000.0 * GRAVITY / 4.0 / (3.0 * 7.5e5);
        assert_relative_eq!(p.geometry.wheel_radius_m - mean, loss, epsilon = 1e-9);
    }

    #[test]
    fn steering_respects_rate_limit() {
        let model = VehicleModel::new(VehicleParams::default());
        let mut s = VehicleState::default();
        let mu = AxleFriction {
            fixed: 0.7,
            steered: 0.7,
        };
        for _ in 0..100 {
            model.step(
                &mut s,
                Controls {
                    speed_mps: 0.0,
                    steer_rad: 0.7,
                },
                mu,
                0.001,
            );
        }
        // 0.1 s at ≤ 0.7 rad/s
        assert!(s.delta <= 0.07 + 1e-12 && s.delta > 0.069, "{}", s.delta);
    }

    /// Straight run at constant friction from speed `v0` with command `cmd`: (state after
    /// `t_end`, min and max drive slip ratio seen, mean acceleration over `[t_a, t_b]`).
    fn straight_run(
        mu: f64,
        v0: f64,
        cmd: f64,
        t_end: f64,
        t_a: f64,
        t_b: f64,
    ) -> (VehicleState, f64, f64, f64) {
        let model = VehicleModel::new(VehicleParams::default());
        let mut s = VehicleState {
            vx: v0,
            ..Default::default()
        };
        let mu = AxleFriction {
            fixed: mu,
            steered: mu,
        };
        let c = Controls {
            speed_mps: cmd,
            steer_rad: 0.0,
        };
        let dt = 0.002;
        let (mut kmin, mut kmax, mut va, mut vb) = (0.0f64, 0.0f64, 0.0, 0.0);
        for k in 0..(t_end / dt).round() as usize {
            model.step(&mut s, c, mu, dt);
            let t = (k + 1) as f64 * dt;
            kmin = kmin.min(s.slip_ratio[2]);
            kmax = kmax.max(s.slip_ratio[2]);
            if (t - t_a).abs() < 0.5 * dt {
                va = s.vx;
            }
            if (t - t_b).abs() < 0.5 * dt {
                vb = s.vx;
            }
        }
        (s, kmin, kmax, (vb - va) / (t_b - t_a))
    }

    #[test]
    fn braking_beyond_traction_locks_the_drive_wheels() {
        // Only the fixed (rear, drive) axle brakes. Braking at 1.5 m/s² needs more than
        // μ = 0.2 can give: the axle slides at 0.99·μ·F_z,fixed, with the load moving to the
        // front (steered) axle: m·a = −0.99·μ·(W_f − m·a_b·h/L) − c_rr·m·g, so
        // a_b = g(0.99·μ·l_s/L + c_rr)/(1 + 0.99·μ·h/L) (a_b > 0 the deceleration).
        let p = VehicleParams::default();
        let l = p.geometry.wheelbase_m;
        let share = (l - p.cg_x()) / l;
        let h = p.cg_height();
        let c_rr = p.tyre.params().rolling_resistance;
        let mu = 0.2;
        let a_b = GRAVITY * (0.99 * mu * share + c_rr) / (1.0 + 0.99 * mu * h / l);
        assert!(
            a_b < p.max_decel_mps2,
            "the case needs a demand above traction"
        );
        let (s, kmin, _, a) = straight_run(mu, 4.0, 0.0, 6.0, 0.5, 1.5);
        eprintln!("deceleration {a:.4} closed form {a_b:.4}, min slip ratio {kmin:.3}");
        assert_relative_eq!(-a, a_b, max_relative = 1e-3);
        // the speed controller brings the rims to (almost) zero long before the vehicle stops
        assert!(kmin < -0.9, "the rims stop before the vehicle: {kmin}");
        assert!(
            s.vx.abs() < 0.01 && s.drive_spin_mps == 0.0,
            "stopped and gripping: {s:?}"
        );
        // on the dry floor the same stop is the controller's 1.5 m/s², no spin at all
        let (_, kmin, _, a) = straight_run(0.7, 4.0, 0.0, 6.0, 0.5, 1.5);
        assert_relative_eq!(-a, p.max_decel_mps2, max_relative = 1e-6);
        assert!(kmin > -0.05, "dry floor slip {kmin}");
    }

    #[test]
    fn accelerating_beyond_traction_spins_the_drive_wheels() {
        // Accelerating at 0.8 m/s² on μ = 0.12 exceeds the traction limit: the vehicle gains
        // a = g(0.99·μ·l_s/L − c_rr)/(1 − 0.99·μ·h/L) while the speed-controlled rims keep
        // to 0.8 m/s², so the slip ratio grows well past 5 %; then they grip again.
        let p = VehicleParams::default();
        let l = p.geometry.wheelbase_m;
        let share = (l - p.cg_x()) / l;
        let h = p.cg_height();
        let c_rr = p.tyre.params().rolling_resistance;
        let mu = 0.12;
        let a_f = GRAVITY * (0.99 * mu * share - c_rr) / (1.0 - 0.99 * mu * h / l);
        let (s, _, kmax, a) = straight_run(mu, 1.0, 4.0, 20.0, 0.5, 2.5);
        eprintln!("acceleration {a:.4} closed form {a_f:.4}, max slip ratio {kmax:.3}");
        assert_relative_eq!(a, a_f, max_relative = 1e-3);
        assert!(kmax > 0.2, "max slip ratio {kmax}");
        assert!(
            s.drive_spin_mps == 0.0 && (s.vx - 4.0).abs() < 0.01,
            "{s:?}"
        );
    }
}
