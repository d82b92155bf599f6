//! The ESKF's standard benchmark stream (issue 7), shared by `reckon bench --filter eskf` and
//! the criterion bench `benches/eskf.rs`, so both time the same thing: a vehicle on a 20 m
//! circle (2 m/s, 0.1 rad/s), every calibration state on, messages alternating between a
//! 100 Hz IMU sample (one inertial propagation) and a 100 Hz wheel-encoder message (wheel
//! speed + non-holonomic constraints, 3 rows, then the wheel yaw rate against the gyro, 1 row).

use nalgebra::Vector3;

use super::filter::{CalibrationMask, Eskf, Gate, Geometry, ProcessNoise, Propagation};
use super::measure::{self, WheelReading};
use super::state::{ErrCov, NominalState, idx};

/// The constant inputs of the stream.
#[derive(Debug, Clone)]
pub struct BenchStream {
    pub geometry: Geometry,
    /// Gyro and accelerometer in base (rad/s, m/s²).
    pub gyro: Vector3<f64>,
    pub accel: Vector3<f64>,
    /// The wheel reading and its raw observables (forward speed, differential yaw rate).
    pub reading: WheelReading,
    pub z_u: f64,
    pub z_w: f64,
    /// Body-velocity variances (forward, lateral, vertical) of the 3-row update.
    pub velocity_var: Vector3<f64>,
    /// IMU period (s).
    pub dt: f64,
}

impl Default for BenchStream {
    fn default() -> Self {
        let geometry = Geometry::default();
        let (u, w) = (2.0, 0.1);
        let r = geometry.wheel_radius_m;
        let half = 0.5 * w * geometry.track_m;
        let reading = WheelReading::Encoders {
            rear_left: (u - half) / r,
            rear_right: (u + half) / r,
            front_left: None,
            front_right: None,
            steer: Some((w * geometry.wheelbase_m / u).atan()),
        };
        let (z_u, z_w) = measure::wheel_observables(&geometry, &reading);
        Self {
            geometry,
            gyro: Vector3::new(0.0, 0.0, w),
            accel: Vector3::new(0.0, u * w, reckon_core::GRAVITY),
            reading,
            z_u,
            z_w,
            velocity_var: Vector3::new(1e-4, 1e-4, 4e-4),
            dt: 0.01,
        }
    }
}

impl BenchStream {
    /// A fresh filter at the stream's start: inertial mode, all calibration states on,
    /// industrial-grade noise.
    pub fn filter(&self) -> Eskf {
        let mut p0 = ErrCov::identity() * 1e-4;
        p0[(idx::KL, idx::KL)] = 1e-3;
        let noise = ProcessNoise {
            gyro_noise_density: 1.2e-4,
            accel_noise_density: 6e-4,
            gyro_random_walk: 3.9e-6,
            accel_random_walk: 2e-5,
            gyro_scale_random_walk: 1e-7,
            wheel_scale_random_walk: 1e-6,
            track_random_walk: 1e-6,
            steer_offset_random_walk: 1e-7,
            steer_gain_random_walk: 1e-7,
            sideslip_random_walk: 1e-6,
        };
        let mut x = NominalState::new(self.geometry.track_m);
        x.v_in_world = Vector3::new(2.0, 0.0, 0.0);
        Eskf::new(
            x,
            p0,
            noise,
            self.geometry,
            Propagation::Inertial,
            CalibrationMask::all(),
        )
    }

    /// One IMU message: an inertial propagation.
    #[inline]
    pub fn imu(&self, f: &mut Eskf) {
        f.propagate_inertial(&self.gyro, &self.accel, self.dt);
    }

    /// The wheel message's first update: body velocity with the non-holonomic constraints.
    #[inline]
    pub fn wheel_velocity(&self, f: &mut Eskf) {
        let c = measure::body_velocity(
            &f.x,
            &self.geometry,
            self.z_u,
            self.gyro.z,
            &self.velocity_var,
        );
        f.correct(&c, Gate::OPEN);
    }

    /// One wheel message: [`Self::wheel_velocity`], then the wheel yaw rate against the gyro.
    #[inline]
    pub fn wheel(&self, f: &mut Eskf) {
        self.wheel_velocity(f);
        let (v, jv) = measure::wheel_speed(&f.x, &self.geometry, &self.reading);
        let c = measure::wheel_yaw_constraint(
            &f.x,
            &self.geometry,
            self.z_w,
            v,
            &jv,
            self.gyro.z,
            1e-3,
        );
        f.correct(&c, Gate::OPEN);
    }
}
