//! The standard synthetic measurement stream of reckon's benchmarks and numerics tests
//! (issue 4): 100 Hz wheel twist (vx, vy, vyaw) and 100 Hz
//! IMU (roll, pitch, yaw, three rates, three accelerations), the IMU 5 ms after the odometry,
//! so every measurement is one predict of Δt = 5 ms plus one masked correct; diagonal R.
//!
//! The motion is a smooth drive (speed 1.5 ± 0.5 m/s, yaw rate ±0.2 rad/s, small roll and
//! pitch oscillations) with deterministic pseudo-random noise of the stated variances
//! (xorshift64*, sum of four uniforms). z and vz are never observed. No I/O, no allocation
//! per measurement.

use crate::measurement::Measurement;
use crate::state::*;
use std::f64::consts::PI;

/// Variances of the stream's measurements.
pub const ODOM_VARIANCE: [f64; 3] = [1e-3, 1e-3, 1e-3];
pub const IMU_ORIENTATION_VARIANCE: f64 = 1.2e-3;
pub const IMU_RATE_VARIANCE: f64 = 4e-4;
pub const IMU_ACCEL_VARIANCE: f64 = 9.6e-3;

/// Generator of the standard stream.
#[derive(Debug, Clone)]
pub struct SyntheticStream {
    step_s: f64,
    k: u64,
    rng: u64,
    odom: Measurement,
    imu: Measurement,
    yaw: f64,
}

impl Default for SyntheticStream {
    fn default() -> Self {
        Self::new(0.005)
    }
}

impl SyntheticStream {
    /// `step_s` is the spacing between consecutive measurements (0.005 s = 100 Hz per sensor).
    pub fn new(step_s: f64) -> Self {
        let mut odom = Measurement::new();
        for (k, i) in [VX, VY, VYAW].into_iter().enumerate() {
            odom.mask[i] = true;
            odom.r[(i, i)] = ODOM_VARIANCE[k];
        }
        let mut imu = Measurement::new();
        for i in [ROLL, PITCH, YAW] {
            imu.mask[i] = true;
            imu.r[(i, i)] = IMU_ORIENTATION_VARIANCE;
        }
        for i in VROLL..=VYAW {
            imu.mask[i] = true;
            imu.r[(i, i)] = IMU_RATE_VARIANCE;
        }
        for i in AX..=AZ {
            imu.mask[i] = true;
            imu.r[(i, i)] = IMU_ACCEL_VARIANCE;
        }
        Self {
            step_s,
            k: 0,
            rng: 0x9E37_79B9_7F4A_7C15,
            odom,
            imu,
            yaw: 0.0,
        }
    }

    /// Spacing between measurements (the Δt of every predict), seconds.
    pub fn step_s(&self) -> f64 {
        self.step_s
    }

    fn uniform(&mut self) -> f64 {
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        let v = self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (v >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Approximately standard normal (Irwin–Hall of 4, rescaled).
    fn normal(&mut self) -> f64 {
        let s = self.uniform() + self.uniform() + self.uniform() + self.uniform();
        (s - 2.0) * 3.0f64.sqrt()
    }

    /// The next measurement (odometry and IMU alternate) and its time in seconds.
    pub fn next_measurement(&mut self) -> (f64, &Measurement) {
        let t = self.k as f64 * self.step_s;
        let is_imu = self.k % 2 == 1;
        self.k += 1;
        let w_speed = 2.0 * PI / 60.0;
        let w_turn = 2.0 * PI / 45.0;
        let vx = 1.5 + 0.5 * (w_speed * t).sin();
        let ax = 0.5 * w_speed * (w_speed * t).cos();
        let r = 0.2 * (w_turn * t).sin();
        // yaw integrates r exactly: ∫0.2 sin(ωt) = 0.2/ω (1 − cos ωt)
        self.yaw = reckon_core::rotation::wrap_angle(0.2 / w_turn * (1.0 - (w_turn * t).cos()));
        if is_imu {
            let roll = 0.02 * (t / 7.0).sin();
            let pitch = 0.03 * (t / 11.0).sin();
            let p = 0.02 / 7.0 * (t / 7.0).cos();
            let q = 0.03 / 11.0 * (t / 11.0).cos();
            let sd_o = IMU_ORIENTATION_VARIANCE.sqrt();
            let sd_w = IMU_RATE_VARIANCE.sqrt();
            let sd_a = IMU_ACCEL_VARIANCE.sqrt();
            let vals = [
                (ROLL, roll, sd_o),
                (PITCH, pitch, sd_o),
                (YAW, self.yaw, sd_o),
                (VROLL, p, sd_w),
                (VPITCH, q, sd_w),
                (VYAW, r, sd_w),
                (AX, ax, sd_a),
                (AY, vx * r, sd_a),
                (AZ, 0.0, sd_a),
            ];
            for (i, v, sd) in vals {
                let n = self.normal();
                self.imu.z[i] = v + sd * n;
            }
            self.imu.z[YAW] = reckon_core::rotation::wrap_angle(self.imu.z[YAW]);
            (t, &self.imu)
        } else {
            let vals = [(VX, vx), (VY, 0.0), (VYAW, r)];
            for (k, (i, v)) in vals.into_iter().enumerate() {
                let n = self.normal();
                self.odom.z[i] = v + ODOM_VARIANCE[k].sqrt() * n;
            }
            (t, &self.odom)
        }
    }
}

/// rl initialisation from a first measurement: masked entries of z and R copied into the
/// initial state and covariance.
pub fn initialize_from(
    m: &Measurement,
    x0: &StateVector,
    p0: &StateCovariance,
) -> (StateVector, StateCovariance) {
    let mut x = *x0;
    let mut p = *p0;
    let mut idx = [0usize; STATE_SIZE];
    let n = m.update_indices(&mut idx);
    for &i in &idx[..n] {
        x[i] = m.z[i];
        for &k in &idx[..n] {
            p[(i, k)] = m.r[(i, k)];
        }
    }
    wrap_state_angles(&mut x);
    (x, p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alternates_and_is_deterministic() {
        let mut a = SyntheticStream::default();
        let mut b = SyntheticStream::default();
        let (t0, m0) = a.next_measurement();
        assert_eq!(t0, 0.0);
        assert!(m0.mask[VX] && !m0.mask[ROLL]);
        let (t1, m1) = a.next_measurement();
        assert!((t1 - 0.005).abs() < 1e-15);
        assert_eq!(m1.mask.iter().filter(|&&x| x).count(), 9);
        let z1 = m1.z;
        b.next_measurement();
        assert_eq!(b.next_measurement().1.z, z1);
    }

    #[test]
    fn noise_has_the_stated_variance() {
        let mut s = SyntheticStream::default();
        let n = 20000;
        let mut acc = 0.0;
        for _ in 0..n {
            let x = s.normal();
            acc += x * x;
        }
        let var = acc / n as f64;
        assert!((var - 1.0).abs() < 0.05, "{var}");
    }
}
