//! The tunable noise parameters, their bounds and the log-scale parametrisation.
//!
//! Every parameter is searched as `θ = log10(value)` inside `[log10 lo, log10 hi]`: noise
//! values span decades, and a step in θ is a relative change, the same for a tiny random walk
//! and a large process noise. Outside the bounds a point is clamped (the optimiser sees the
//! clamped cost plus a quadratic penalty on the overshoot, so it walks back).
//!
//! - rl filters (EKF, UKF): `q_position`, `q_orientation`, `q_linear_velocity`,
//!   `q_angular_velocity`, `q_linear_acceleration` scale the process-noise covariance block of
//!   that state group: `Q'_ij = √(s_g(i) s_g(j)) Q_ij` (diagonal entries times `s_g`, so the
//!   matrix stays positive semi-definite and its per-group shape is kept). robot_localization
//!   has no key that overrides a sensor's message covariance, so the rl filters tune Q only.
//! - ESKF: the IMU noise densities and bias random walks, the wheel noise, and the wheel-scale
//!   random walk, each an absolute value of its TOML key.

use anyhow::{Result, bail};
use reckon_filter::FilterConfig;
use reckon_filter::eskf::{EskfConfig, WheelScaleMode, WheelSource};

/// One tunable parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// Name on the command line (`--params`) and in the output.
    pub name: &'static str,
    /// Bounds of the value (not of θ), `0 < lo < hi`.
    pub lo: f64,
    /// Upper bound of the value.
    pub hi: f64,
}

impl Param {
    /// θ bounds.
    pub fn theta_bounds(&self) -> (f64, f64) {
        (self.lo.log10(), self.hi.log10())
    }
}

/// The rl process-noise groups: name and the state indices it covers.
const RL_GROUPS: [(&str, [usize; 3]); 5] = [
    ("q_position", [0, 1, 2]),
    ("q_orientation", [3, 4, 5]),
    ("q_linear_velocity", [6, 7, 8]),
    ("q_angular_velocity", [9, 10, 11]),
    ("q_linear_acceleration", [12, 13, 14]),
];

/// What the parameters act on.
#[derive(Debug, Clone)]
pub enum Space {
    /// Scales of the process-noise groups of an rl configuration (value 1 = the base file).
    Rl {
        /// The configuration whose process noise is scaled.
        base: Box<FilterConfig>,
        /// The tuned groups, in θ order.
        params: Vec<Param>,
    },
    /// Absolute values of ESKF keys.
    Eskf {
        /// The configuration whose keys are replaced.
        base: Box<EskfConfig>,
        /// The tuned keys, in θ order.
        params: Vec<Param>,
    },
}

/// Every rl parameter.
pub fn rl_params() -> Vec<Param> {
    RL_GROUPS
        .iter()
        .map(|(name, _)| Param {
            name,
            lo: 1e-6,
            hi: 1e4,
        })
        .collect()
}

/// Which groups each group's prediction reads in rl's motion model (`reckon_filter::model`):
/// `pos⁺ ← pos, ang, vel, acc`; `ang⁺ ← ang, rate`; `vel⁺ ← vel, acc`; `rate⁺ ← rate`;
/// `acc⁺ ← acc` (indices into [`RL_GROUPS`]).
const RL_GROUP_INPUTS: [&[usize]; 5] = [&[0, 1, 2, 4], &[1, 3], &[2, 4], &[3], &[4]];

/// The rl process-noise groups whose noise cannot move the estimate of `cfg`: no sensor
/// measures them (after `differential` turns a pose into a twist and `two_d_mode` adds its
/// planar pseudo-measurements) and no measured group's prediction reads them.
///
/// Why: the gain of every update is `K = P·Hᵀ·S⁻¹`, which reads only the covariance columns
/// of measured states, and those evolve (`P⁺ = J·P·Jᵀ + Q`, `P − K·H·P`) from the blocks of
/// the measured states and their model inputs alone. The covariance block of such a group is
/// never read by a gain, so scaling its `Q` changes its own variance (and what it feeds, the
/// position's) and leaves every mean as it was: exactly for the EKF, and for the UKF up to
/// its sigma points, which are drawn from a square root of the whole covariance (measured on
/// thesis-route: 3·10⁻¹³ m).
pub fn rl_estimate_neutral(cfg: &FilterConfig) -> Vec<&'static str> {
    use reckon_filter::config::SensorKind;
    let mut measured = [false; 5];
    for s in &cfg.sensors {
        for (i, &on) in s.config.iter().enumerate() {
            if !on {
                continue;
            }
            measured[i / 3] = true;
            let pose = i < 6 && matches!(s.kind, SensorKind::Odom | SensorKind::Pose);
            if pose && s.differential {
                measured[i / 3 + 2] = true; // the twist it is differentiated into
            }
        }
    }
    if cfg.two_d_mode {
        // z, roll, pitch, vz, vroll, vpitch, az pinned to 0
        measured = [true; 5];
    }
    let mut read = [false; 5];
    for (g, m) in measured.iter().enumerate() {
        if *m {
            for &i in RL_GROUP_INPUTS[g] {
                read[i] = true;
            }
        }
    }
    RL_GROUPS
        .iter()
        .zip(read)
        .filter(|(_, r)| !r)
        .map(|((name, _), _)| *name)
        .collect()
}

/// The ESKF keys that can be tuned (name = TOML path).
pub const ESKF_KEYS: [&str; 10] = [
    "imu.gyro_noise_density",
    "imu.gyro_random_walk",
    "imu.accel_noise_density",
    "imu.accel_random_walk",
    "wheel.slip_noise_m",
    "wheel.speed_noise_density",
    "wheel.lateral_noise_density",
    "wheel.yaw_rate_noise",
    "calibration.wheel_scale_random_walk",
    "calibration.wheel_scale_sigma",
];

/// Current (pre-inflation) value of an ESKF key.
pub fn eskf_get(cfg: &EskfConfig, key: &str) -> Option<f64> {
    let p = cfg.imu.profile.noise();
    Some(match key {
        "imu.gyro_noise_density" => cfg.imu.gyro_noise_density.unwrap_or(p.gyro_noise_density),
        "imu.gyro_random_walk" => cfg.imu.gyro_random_walk.unwrap_or(p.gyro_random_walk),
        "imu.accel_noise_density" => cfg.imu.accel_noise_density.unwrap_or(p.accel_noise_density),
        "imu.accel_random_walk" => cfg.imu.accel_random_walk.unwrap_or(p.accel_random_walk),
        "wheel.slip_noise_m" => cfg.wheel.slip_noise_m,
        "wheel.speed_noise_density" => cfg.wheel.speed_noise_density,
        "wheel.lateral_noise_density" => cfg.wheel.lateral_noise_density,
        "wheel.yaw_rate_noise" => cfg.wheel.yaw_rate_noise,
        "calibration.wheel_scale_random_walk" => cfg.calibration.wheel_scale_random_walk,
        "calibration.wheel_scale_sigma" => cfg.calibration.wheel_scale_sigma,
        _ => return None,
    })
}

fn eskf_set(cfg: &mut EskfConfig, key: &str, v: f64) {
    match key {
        "imu.gyro_noise_density" => cfg.imu.gyro_noise_density = Some(v),
        "imu.gyro_random_walk" => cfg.imu.gyro_random_walk = Some(v),
        "imu.accel_noise_density" => cfg.imu.accel_noise_density = Some(v),
        "imu.accel_random_walk" => cfg.imu.accel_random_walk = Some(v),
        "wheel.slip_noise_m" => cfg.wheel.slip_noise_m = v,
        "wheel.speed_noise_density" => cfg.wheel.speed_noise_density = v,
        "wheel.lateral_noise_density" => cfg.wheel.lateral_noise_density = v,
        "wheel.yaw_rate_noise" => cfg.wheel.yaw_rate_noise = v,
        "calibration.wheel_scale_random_walk" => cfg.calibration.wheel_scale_random_walk = v,
        "calibration.wheel_scale_sigma" => cfg.calibration.wheel_scale_sigma = v,
        _ => {}
    }
}

/// The ESKF keys that matter for `cfg`'s sensors: accelerometer keys only with the
/// accelerometer, wheel keys only with wheels, the gyro random walk only with a gyro.
pub fn eskf_default_keys(cfg: &EskfConfig) -> Vec<&'static str> {
    let s = &cfg.sensors;
    let wheels = s.wheel != WheelSource::Off;
    ESKF_KEYS
        .iter()
        .copied()
        .filter(|k| match *k {
            "imu.gyro_noise_density" | "imu.gyro_random_walk" => s.gyro,
            "imu.accel_noise_density" | "imu.accel_random_walk" => s.accel,
            "wheel.yaw_rate_noise" => wheels && !s.gyro,
            "calibration.wheel_scale_random_walk" => wheels && s.accel,
            // the prior on the radius scale: all there is of it where nothing observes it
            "calibration.wheel_scale_sigma" => {
                wheels && cfg.calibration.wheel_scale != WheelScaleMode::Off
            }
            _ => wheels,
        })
        .collect()
}

/// Bounds of an ESKF key: three decades either side of its base value.
fn eskf_param(cfg: &EskfConfig, key: &'static str) -> Param {
    let v = eskf_get(cfg, key).unwrap_or(1.0).max(1e-12);
    Param {
        name: key,
        lo: v * 1e-3,
        hi: v * 1e3,
    }
}

impl Space {
    /// The rl space over `base`, restricted to `names` (empty: all groups).
    pub fn rl(base: FilterConfig, names: &[String]) -> Result<Space> {
        let all = rl_params();
        let params = select(&all, names)?;
        Ok(Space::Rl {
            base: Box::new(base),
            params,
        })
    }

    /// The ESKF space over `base`, restricted to `names` (empty: the keys its sensors use).
    pub fn eskf(base: EskfConfig, names: &[String]) -> Result<Space> {
        let all: Vec<Param> = ESKF_KEYS.iter().map(|k| eskf_param(&base, k)).collect();
        let params = if names.is_empty() {
            eskf_default_keys(&base)
                .into_iter()
                .map(|k| eskf_param(&base, k))
                .collect()
        } else {
            select(&all, names)?
        };
        Ok(Space::Eskf {
            base: Box::new(base),
            params,
        })
    }

    /// The tuned parameters, in θ order.
    pub fn params(&self) -> &[Param] {
        match self {
            Space::Rl { params, .. } | Space::Eskf { params, .. } => params,
        }
    }

    /// θ of the base configuration.
    pub fn start(&self) -> Vec<f64> {
        match self {
            Space::Rl { params, .. } => vec![0.0; params.len()],
            Space::Eskf { base, params } => params
                .iter()
                .map(|p| eskf_get(base, p.name).unwrap_or(1.0).log10())
                .collect(),
        }
    }

    /// `θ` clamped into the bounds, and the squared overshoot (for the penalty).
    pub fn clamp(&self, theta: &[f64]) -> (Vec<f64>, f64) {
        let mut over = 0.0;
        let t = theta
            .iter()
            .zip(self.params())
            .map(|(&t, p)| {
                let (lo, hi) = p.theta_bounds();
                let c = if t.is_nan() {
                    0.5 * (lo + hi)
                } else {
                    t.clamp(lo, hi)
                };
                over += (t - c).powi(2);
                c
            })
            .collect();
        (t, if over.is_finite() { over } else { 1e6 })
    }

    /// The values `10^θ`, paired with the names.
    pub fn values(&self, theta: &[f64]) -> Vec<(&'static str, f64)> {
        self.params()
            .iter()
            .zip(theta)
            .map(|(p, t)| (p.name, 10f64.powf(*t)))
            .collect()
    }

    /// The rl configuration at `θ` (clamped), or `None` for the ESKF space.
    pub fn rl_config(&self, theta: &[f64]) -> Option<FilterConfig> {
        let Space::Rl { base, params } = self else {
            return None;
        };
        let (theta, _) = self.clamp(theta);
        let mut scale = [1.0f64; 15];
        for (p, t) in params.iter().zip(&theta) {
            if let Some((_, idx)) = RL_GROUPS.iter().find(|(n, _)| *n == p.name) {
                for &i in idx {
                    scale[i] = 10f64.powf(*t);
                }
            }
        }
        let mut c = (**base).clone();
        let q = &mut c.process_noise_covariance;
        for i in 0..15 {
            for j in 0..15 {
                q[(i, j)] *= (scale[i] * scale[j]).sqrt();
            }
        }
        Some(c)
    }

    /// The ESKF configuration at `θ` (clamped), or `None` for the rl space; at θ = start, the
    /// base configuration itself.
    pub fn eskf_config(&self, theta: &[f64]) -> Option<EskfConfig> {
        let Space::Eskf { base, params } = self else {
            return None;
        };
        let (theta, _) = self.clamp(theta);
        let mut c = (**base).clone();
        // a parameter at its start keeps the base's value as it is (10^log10(v) is not always
        // v, and an unset key stays unset), so θ = start is the base configuration exactly
        for ((p, t), t0) in params.iter().zip(&theta).zip(self.start()) {
            if *t != t0 {
                eskf_set(&mut c, p.name, 10f64.powf(*t));
            }
        }
        Some(c)
    }
}

fn select(all: &[Param], names: &[String]) -> Result<Vec<Param>> {
    if names.is_empty() {
        return Ok(all.to_vec());
    }
    let mut out = Vec::new();
    for n in names {
        let n = n.trim();
        match all.iter().find(|p| p.name == n) {
            Some(p) if !out.contains(p) => out.push(p.clone()),
            Some(_) => {}
            None => bail!(
                "--params: unknown parameter '{n}' (known: {})",
                all.iter().map(|p| p.name).collect::<Vec<_>>().join(", ")
            ),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use reckon_filter::eskf::ImuProfile;

    /// Issue 34 (S5): the starting values `tune` writes when the tuned ones are worse held out
    /// must be the input's: 10^log10(1.2e-4) came back as 1.1999999999999995e-4 and unset keys
    /// were written with their defaults.
    #[test]
    fn issue34_the_eskf_configuration_at_the_start_is_the_base_exactly() {
        let mut base =
            EskfConfig::for_sensor_set("wheel+gyro", ImuProfile::Industrial).expect("set");
        base.imu.gyro_noise_density = Some(1.2e-4);
        base.imu.gyro_random_walk = None;
        let space = Space::eskf(base.clone(), &[]).expect("space");
        assert!(
            space
                .params()
                .iter()
                .any(|p| p.name == "imu.gyro_noise_density")
        );
        assert_eq!(space.eskf_config(&space.start()), Some(base.clone()));
        // a moved parameter is set, the others stay the base's
        let mut theta = space.start();
        theta[0] += 1.0;
        let moved = space.eskf_config(&theta).expect("eskf");
        let name = space.params()[0].name;
        let want = 10f64.powf(theta[0]);
        assert_eq!(eskf_get(&moved, name), Some(want));
        for p in &space.params()[1..] {
            assert_eq!(
                eskf_get(&moved, p.name),
                eskf_get(&base, p.name),
                "{}",
                p.name
            );
        }
    }

    #[test]
    fn rl_group_scale_keeps_shape_and_psd() {
        let mut base = reckon_filter::preset("wheel+gyro").expect("preset");
        base.process_noise_covariance[(0, 6)] = 0.01;
        base.process_noise_covariance[(6, 0)] = 0.01;
        let space = Space::rl(base.clone(), &["q_position".into()]).expect("space");
        assert_eq!(space.start(), vec![0.0]);
        let c = space.rl_config(&[-2.0]).expect("rl");
        let q = &c.process_noise_covariance;
        // position diagonal × 10⁻², cross term × 10⁻¹ (√(s·1)), others unchanged
        assert!((q[(0, 0)] - 0.05e-2).abs() < 1e-15);
        assert!((q[(2, 2)] - 0.06e-2).abs() < 1e-15);
        assert!((q[(0, 6)] - 0.001).abs() < 1e-15);
        assert_eq!(q[(6, 6)], base.process_noise_covariance[(6, 6)]);
        // out of bounds: clamped to 1e-6, penalty = overshoot²
        let (t, over) = space.clamp(&[-8.0]);
        assert_eq!(t, vec![-6.0]);
        assert!((over - 4.0).abs() < 1e-12);
    }

    #[test]
    fn estimate_neutral_groups_follow_the_masks() {
        let n = |set: &str| rl_estimate_neutral(&reckon_filter::preset(set).expect("preset"));
        // IMU alone (3-D): roll, pitch, rates and accelerations measured; the accelerations
        // feed the velocity and the velocity feeds the position, neither of which is measured
        assert_eq!(n("imu"), vec!["q_position", "q_linear_velocity"]);
        // + the wheel twist measures the velocity
        assert_eq!(n("wheel+imu"), vec!["q_position"]);
        // two_d_mode pins z, roll, pitch, vz, vroll, vpitch and az: every group is measured
        assert!(n("wheel").is_empty() && n("wheel+gyro").is_empty());
        // a GNSS position measures the position, whose prediction reads every group
        assert!(n("imu+gnss").is_empty());
        // a differential pose is a twist: it measures the velocity too
        let mut c = reckon_filter::preset("imu").expect("preset");
        let mut mask = [false; 15];
        mask[5] = true; // yaw, already a measured group
        let mut s =
            reckon_filter::SensorConfig::new(reckon_filter::SensorKind::Pose, 0, "/p", mask);
        assert_eq!(
            rl_estimate_neutral(&c),
            vec!["q_position", "q_linear_velocity"]
        );
        mask[0] = true;
        s.config = mask;
        s.differential = true;
        c.sensors.push(s);
        assert!(rl_estimate_neutral(&c).is_empty());
    }

    #[test]
    fn eskf_keys_follow_the_sensors() {
        let cfg = EskfConfig::for_sensor_set("wheel+gyro", ImuProfile::Industrial).expect("set");
        let keys = eskf_default_keys(&cfg);
        assert!(keys.contains(&"imu.gyro_noise_density"));
        assert!(!keys.contains(&"imu.accel_noise_density"));
        let space = Space::eskf(cfg.clone(), &[]).expect("space");
        let theta = space.start();
        assert!((theta[0] - 1.2e-4f64.log10()).abs() < 1e-12);
        let mut t2 = theta.clone();
        t2[0] = (2.4e-4f64).log10();
        let c = space.eskf_config(&t2).expect("eskf");
        assert!((c.imu.resolve().gyro_noise_density - 2.4e-4).abs() < 1e-15);
        assert!(Space::eskf(cfg, &["imu.nope".into()]).is_err());
    }
}
