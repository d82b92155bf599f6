//! Scenario validation: every value checked with errors naming the key, and the size limits
//! (duration, records).

use super::{
    ImuConfig, MAX_DURATION_S, MAX_MASS_KG, MAX_PAYLOAD_RATIO, MAX_RATE_HZ, MAX_RECORDS, Scenario,
    ScenarioError, invalid,
};
use std::f64::consts::FRAC_PI_2;

/// Ceiling of `gnss.reported_sigma.log_spread`: a spread of 3 already puts the 99th
/// percentile of the reported σ 1000 times the median.
const MAX_LOG_SPREAD: f64 = 3.0;

/// Ceiling of `gnss.reported_sigma.error_exponent` (an error growing faster than the cube of
/// the reported σ is no receiver's).
const MAX_ERROR_EXPONENT: f64 = 3.0;

fn check_rate(key: &str, v: f64) -> Result<(), ScenarioError> {
    check_pos(key, v)?;
    if v > MAX_RATE_HZ {
        return Err(invalid(key, v, "must be at most 10000 Hz"));
    }
    Ok(())
}

pub(super) fn check_pos(key: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(key, v, "must be a finite number > 0"))
    }
}

fn check_nonneg(key: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(invalid(key, v, "must be a finite number ≥ 0"))
    }
}

pub(super) fn check_finite(key: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(key, v, "must be finite"))
    }
}

/// Ceilings of the IMU error terms (SI units, per axis), each thousands of times a consumer
/// MEMS part's value: an error above one is no sensor any filter could use, and a value such
/// as 1e300 overflows the simulated measurements to infinity.
const IMU_CEILINGS: [(&str, f64, &str); 14] = [
    ("gyro_noise_density", 1.0, "rad/s/√Hz"),
    ("gyro_bias_instability", 1.0, "rad/s"),
    ("gyro_random_walk", 1.0, "rad/s/√s"),
    ("gyro_turn_on_bias", 1.0, "rad/s"),
    ("gyro_scale_factor", 1.0, "(a relative error)"),
    ("gyro_quantization", 1.0, "rad/s"),
    ("accel_noise_density", 10.0, "m/s²/√Hz"),
    ("accel_bias_instability", 10.0, "m/s²"),
    ("accel_random_walk", 10.0, "m/s²/√s"),
    ("accel_turn_on_bias", 10.0, "m/s²"),
    ("accel_scale_factor", 1.0, "(a relative error)"),
    ("accel_quantization", 10.0, "m/s²"),
    ("misalignment_rad", 1.0, "rad"),
    ("orientation_noise_rad", std::f64::consts::PI, "rad"),
];

impl ImuConfig {
    /// Checks the profile name, the error terms (finite, ≥ 0, at most `IMU_CEILINGS`), the
    /// bias correlation times and the mounting (not the rate); errors name `table.key` (a
    /// scenario's `imu`, an advise space's `imu_datasheet.NAME`).
    pub fn check(&self, table: &str) -> Result<(), ScenarioError> {
        let imu = self;
        crate::imu::ImuSpec::profile(&imu.profile).ok_or_else(|| {
            invalid(
                &format!("{table}.profile"),
                format!("\"{}\"", imu.profile),
                "must be ideal, cheap, industrial or tactical",
            )
        })?;
        let values = [
            imu.gyro_noise_density,
            imu.gyro_bias_instability,
            imu.gyro_random_walk,
            imu.gyro_turn_on_bias,
            imu.gyro_scale_factor,
            imu.gyro_quantization,
            imu.accel_noise_density,
            imu.accel_bias_instability,
            imu.accel_random_walk,
            imu.accel_turn_on_bias,
            imu.accel_scale_factor,
            imu.accel_quantization,
            imu.misalignment_rad,
            imu.orientation_noise_rad,
        ];
        for ((k, hi, unit), val) in IMU_CEILINGS.iter().zip(values) {
            let Some(x) = val else { continue };
            if !(x.is_finite() && x >= 0.0 && x <= *hi) {
                return Err(invalid(
                    &format!("{table}.{k}"),
                    reckon_core::limits::show(x),
                    &format!("must be a finite number from 0 to {hi} {unit}"),
                ));
            }
        }
        for (k, val) in [
            ("gyro_bias_correlation_s", imu.gyro_bias_correlation_s),
            ("accel_bias_correlation_s", imu.accel_bias_correlation_s),
        ] {
            if let Some(x) = val {
                reckon_core::limits::positive_span_s(&format!("{table}.{k}"), x).map_err(|e| {
                    ScenarioError::Invalid {
                        key: e.what,
                        value: e.value,
                        reason: e.rule,
                    }
                })?;
            }
        }
        for (i, x) in imu.lever_arm_m.iter().enumerate() {
            check_finite(&format!("{table}.lever_arm_m[{i}]"), *x)?;
        }
        for (i, x) in imu.mount_rpy_rad.iter().enumerate() {
            check_finite(&format!("{table}.mount_rpy_rad[{i}]"), *x)?;
        }
        Ok(())
    }
}

impl Scenario {
    /// Checks every value; errors name the key and the value.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if let Some(d) = self.duration_s {
            check_pos("duration_s", d)?;
        }
        self.check_vehicle()?;
        self.check_cog_between_axles()?;
        self.route_resolved()?;
        self.check_imu()?;
        self.check_encoders_and_steering()?;
        self.check_gnss()?;
        check_rate("truth.rate_hz", self.truth.rate_hz)?;
        self.check_floor()?;
        self.check_twin_keys()?;
        self.check_size()
    }

    /// Checks `[vehicle]`: the dimensions, mass and payload, limits and wheel radius errors.
    fn check_vehicle(&self) -> Result<(), ScenarioError> {
        let v = &self.vehicle;
        check_pos("vehicle.wheel_radius_m", v.wheel_radius_m)?;
        check_pos("vehicle.track_m", v.track_m)?;
        check_pos("vehicle.wheelbase_m", v.wheelbase_m)?;
        check_pos("vehicle.mass_kg", v.mass_kg)?;
        check_nonneg("vehicle.payload_kg", v.payload_kg)?;
        if v.mass_kg > MAX_MASS_KG {
            return Err(invalid(
                "vehicle.mass_kg",
                v.mass_kg,
                "must be at most 100000 kg (a wheeled ground vehicle)",
            ));
        }
        if v.payload_kg > MAX_PAYLOAD_RATIO * v.mass_kg {
            return Err(invalid(
                "vehicle.payload_kg",
                v.payload_kg,
                &format!(
                    "must be at most 5 × vehicle.mass_kg = {} kg",
                    MAX_PAYLOAD_RATIO * v.mass_kg
                ),
            ));
        }
        if !(v.max_steer_rad.is_finite() && v.max_steer_rad > 0.0 && v.max_steer_rad < FRAC_PI_2) {
            return Err(invalid(
                "vehicle.max_steer_rad",
                v.max_steer_rad,
                "must be in (0, π/2)",
            ));
        }
        check_pos("vehicle.max_speed_mps", v.max_speed_mps)?;
        check_pos("vehicle.friction", v.friction)?;
        for (i, e) in v.wheel_radius_error.iter().enumerate() {
            if !(e.is_finite() && *e > -0.5 && *e < 0.5) {
                return Err(invalid(
                    &format!("vehicle.wheel_radius_error[{i}]"),
                    e,
                    "must be a relative error in (−0.5, 0.5)",
                ));
            }
        }
        if let Some(x) = v.cog_x_m {
            check_finite("vehicle.cog_x_m", x)?;
        }
        if let Some(x) = v.payload_x_m {
            check_finite("vehicle.payload_x_m", x)?;
        }
        check_nonneg("vehicle.cog_height_m", v.cog_height_m)?;
        check_nonneg("vehicle.payload_height_m", v.payload_height_m)?;
        check_pos("vehicle.steer_rate_rps", v.steer_rate_rps)?;
        check_nonneg("vehicle.steer_time_constant_s", v.steer_time_constant_s)?;
        check_pos("vehicle.max_accel_mps2", v.max_accel_mps2)?;
        check_pos("vehicle.max_decel_mps2", v.max_decel_mps2)
    }

    /// The centre of gravity (vehicle and payload) lies between the axles.
    fn check_cog_between_axles(&self) -> Result<(), ScenarioError> {
        let p = self.vehicle_params();
        let xcg = p.cg_x();
        let xs = p.geometry.steered_axle_x();
        if !(xcg * xs > 0.0 && xcg.abs() < xs.abs()) {
            return Err(invalid(
                "vehicle.cog_x_m",
                xcg,
                "the centre of gravity must lie between the axles",
            ));
        }
        Ok(())
    }

    /// Checks `[imu]`: the rate, the profile name, the noise terms and the mounting.
    fn check_imu(&self) -> Result<(), ScenarioError> {
        check_rate("imu.rate_hz", self.imu.rate_hz)?;
        self.imu.check("imu")
    }

    /// Checks `[encoders]` and then `[steering]`.
    fn check_encoders_and_steering(&self) -> Result<(), ScenarioError> {
        check_rate("encoders.rate_hz", self.encoders.rate_hz)?;
        if self.encoders.ticks_per_rev == 0 {
            return Err(invalid("encoders.ticks_per_rev", 0, "must be ≥ 1"));
        }
        check_nonneg("encoders.slip_noise_m", self.encoders.slip_noise_m)?;
        let st = &self.steering;
        check_rate("steering.rate_hz", st.rate_hz)?;
        check_nonneg("steering.noise_rad", st.noise_rad)?;
        check_finite("steering.offset_rad", st.offset_rad)?;
        if !(st.gain_error.is_finite() && st.gain_error > -0.5 && st.gain_error < 0.5) {
            return Err(invalid(
                "steering.gain_error",
                st.gain_error,
                "must be in (−0.5, 0.5)",
            ));
        }
        check_nonneg("steering.backlash_rad", st.backlash_rad)
    }

    /// Checks `[gnss]` when there is one: the rate, the noise and the outage intervals.
    fn check_gnss(&self) -> Result<(), ScenarioError> {
        let Some(g) = &self.gnss else {
            return Ok(());
        };
        check_rate("gnss.rate_hz", g.rate_hz)?;
        check_nonneg("gnss.noise_m", g.noise_m)?;
        for (i, o) in g.outages.iter().enumerate() {
            check_nonneg(&format!("gnss.outages[{i}].start_s"), o.start_s)?;
            if !(o.end_s.is_finite() && o.end_s > o.start_s) {
                return Err(invalid(
                    &format!("gnss.outages[{i}].end_s"),
                    o.end_s,
                    "must be after start_s",
                ));
            }
        }
        Ok(())
    }

    /// Checks `[floor]`: each friction patch's friction and extent.
    fn check_floor(&self) -> Result<(), ScenarioError> {
        for (i, p) in self.floor.friction_patches.iter().enumerate() {
            check_pos(&format!("floor.friction_patches[{i}].friction"), p.friction)?;
            if !(p.x_max >= p.x_min && p.y_max >= p.y_min) {
                return Err(invalid(
                    &format!("floor.friction_patches[{i}]"),
                    format!("x {}..{}, y {}..{}", p.x_min, p.x_max, p.y_min, p.y_max),
                    "needs x_min ≤ x_max and y_min ≤ y_max",
                ));
            }
        }
        Ok(())
    }

    /// Checks the keys a twin of a real drive uses: latencies (`reckon_core::limits` spans),
    /// the start pose, the fixed gyro bias, the vehicle bus and the GNSS outlier bursts.
    fn check_twin_keys(&self) -> Result<(), ScenarioError> {
        use reckon_core::limits::{angle_rad, distance_m, in_range, nonnegative, rate_hz, span_s};
        let lim = |r: Result<f64, reckon_core::limits::LimitError>| {
            r.map(|_| ()).map_err(|e| ScenarioError::Invalid {
                key: e.what,
                value: e.value,
                reason: e.rule,
            })
        };
        lim(span_s("imu.latency_s", self.imu.latency_s))?;
        lim(span_s("encoders.latency_s", self.encoders.latency_s))?;
        if let Some(p) = self.route.start_pose {
            lim(distance_m("route.start_pose[0]", p[0]))?;
            lim(distance_m("route.start_pose[1]", p[1]))?;
            lim(angle_rad("route.start_pose[2]", p[2]))?;
        }
        if let Some(b) = self.imu.gyro_bias_rps {
            for (i, x) in b.iter().enumerate() {
                lim(in_range(&format!("imu.gyro_bias_rps[{i}]"), *x, -1.0, 1.0))?;
            }
        }
        if let Some(g) = &self.gnss {
            lim(span_s("gnss.latency_s", g.latency_s))?;
            if let Some(c) = g.correlation_s {
                lim(reckon_core::limits::positive_span_s(
                    "gnss.correlation_s",
                    c,
                ))?;
            }
            if let Some(c) = g.rest_correlation_s {
                lim(reckon_core::limits::positive_span_s(
                    "gnss.rest_correlation_s",
                    c,
                ))?;
            }
            if let Some(r) = &g.reported_sigma {
                if !(r.median_m.is_finite() && r.median_m > 0.0 && r.median_m <= 1e4) {
                    return Err(invalid(
                        "gnss.reported_sigma.median_m",
                        reckon_core::limits::show(r.median_m),
                        "must be a finite number in (0, 10000] m",
                    ));
                }
                lim(nonnegative(
                    "gnss.reported_sigma.log_spread",
                    r.log_spread,
                    MAX_LOG_SPREAD,
                ))?;
                lim(reckon_core::limits::positive_span_s(
                    "gnss.reported_sigma.correlation_s",
                    r.correlation_s,
                ))?;
                lim(in_range(
                    "gnss.reported_sigma.error_exponent",
                    r.error_exponent,
                    0.0,
                    MAX_ERROR_EXPONENT,
                ))?;
                for (key, v) in [
                    (
                        "gnss.reported_sigma.change_probability",
                        r.change_probability,
                    ),
                    (
                        "gnss.reported_sigma.change_repeat_probability",
                        r.change_repeat_probability,
                    ),
                ] {
                    if let Some(v) = v {
                        lim(in_range(key, v, 0.0, 1.0))?;
                    }
                }
                if let Some(v) = r.log_anisotropy_mean {
                    lim(in_range(
                        "gnss.reported_sigma.log_anisotropy_mean",
                        v,
                        -MAX_LOG_SPREAD,
                        MAX_LOG_SPREAD,
                    ))?;
                }
                if let Some(v) = r.log_anisotropy_spread {
                    lim(nonnegative(
                        "gnss.reported_sigma.log_anisotropy_spread",
                        v,
                        MAX_LOG_SPREAD,
                    ))?;
                }
                if let Some(v) = r.axes_yaw_rad {
                    lim(angle_rad("gnss.reported_sigma.axes_yaw_rad", v))?;
                }
            }
            if let Some(o) = &g.outliers {
                lim(in_range(
                    "gnss.outliers.burst_probability",
                    o.burst_probability,
                    0.0,
                    1.0,
                ))?;
                lim(span_s("gnss.outliers.burst_length_s", o.burst_length_s))?;
                lim(nonnegative("gnss.outliers.sigma_m", o.sigma_m, 1e4))?;
                if let Some(k) = o.reported_sigma_scale {
                    lim(in_range("gnss.outliers.reported_sigma_scale", k, 1e-3, 1e3))?;
                }
            }
        }
        if let Some(b) = &self.vehicle_bus {
            lim(rate_hz("vehicle_bus.rate_hz", b.rate_hz))?;
            lim(in_range(
                "vehicle_bus.speed_scale_error",
                b.speed_scale_error,
                -0.5,
                0.5,
            ))?;
            lim(nonnegative(
                "vehicle_bus.speed_noise_mps",
                b.speed_noise_mps,
                100.0,
            ))?;
            lim(nonnegative(
                "vehicle_bus.speed_quantization_mps",
                b.speed_quantization_mps,
                100.0,
            ))?;
            lim(nonnegative(
                "vehicle_bus.speed_deadband_mps",
                b.speed_deadband_mps,
                100.0,
            ))?;
            lim(nonnegative(
                "vehicle_bus.yaw_rate_noise_rps",
                b.yaw_rate_noise_rps,
                10.0,
            ))?;
            lim(nonnegative(
                "vehicle_bus.yaw_rate_quantization_rps",
                b.yaw_rate_quantization_rps,
                10.0,
            ))?;
            lim(span_s("vehicle_bus.latency_s", b.latency_s))?;
            if self.encoders.enabled {
                return Err(invalid(
                    "vehicle_bus",
                    "with encoders.enabled = true",
                    "the vehicle bus publishes /odometry/wheel in place of the encoders: set \
                     encoders.enabled = false",
                ));
            }
        }
        Ok(())
    }

    /// The duration and the number of records stay within [`MAX_DURATION_S`] and
    /// [`MAX_RECORDS`]; errors name the key that sets the duration.
    fn check_size(&self) -> Result<(), ScenarioError> {
        let d = self.duration_s();
        if d > MAX_DURATION_S {
            let (key, why) = match (self.duration_s, &self.route.laps) {
                (Some(_), _) => ("duration_s", String::new()),
                (None, Some(l)) => (
                    "route.laps",
                    format!(" ({l} laps give a duration of {d:.0} s)"),
                ),
                (None, None) => ("route", format!(" (the route lasts {d:.0} s)")),
            };
            let value = match key {
                "duration_s" if d >= 1e6 => format!("{d:e}"),
                "duration_s" => d.to_string(),
                "route.laps" => self.route.laps.unwrap_or(1).to_string(),
                _ => format!("{d:.0} s"),
            };
            return Err(invalid(
                key,
                value,
                &format!("the simulation may last at most 86400 s (one day){why}"),
            ));
        }
        let rates = self.imu.rate_hz
            + self.encoders.rate_hz
            + self.steering.rate_hz
            + self.truth.rate_hz
            + self.gnss.as_ref().map_or(0.0, |g| g.rate_hz)
            + self.vehicle_bus.as_ref().map_or(0.0, |b| b.rate_hz);
        let records = d * rates;
        if records > MAX_RECORDS {
            return Err(invalid(
                "duration_s",
                format!("{d:.0} s"),
                &format!(
                    "at {rates} Hz of sensor rates that is {records:.3e} records, more than the \
                     {MAX_RECORDS:.0e} one simulation writes"
                ),
            ));
        }
        Ok(())
    }
}
