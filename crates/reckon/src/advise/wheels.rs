//! One drive, many wheel-odometry variants: `/odometry/wheel` re-derived for another
//! odometry mode from the recording's own `/joint_states` (wheel ticks, steering angle) and
//! `/imu`, exactly as the simulator computes it (same tick counts, same steering reading,
//! same integrated gyro heading, same covariances). So the configurations `wheel`,
//! `wheel+steer` and `wheel4+steer` share one simulation per seed and hardware, and a
//! configuration's recording equals what `reckon simulate` writes with
//! `encoders.odometry` set to its mode (tested below).
//!
//! Wheel positions are published as `ticks·2π/N`; the tick count is recovered as
//! `round(position·N/2π)` (exact for any count below 2⁵²).

use reckon_core::Record;
use reckon_core::msg::{Message, topics};
use reckon_sim::Scenario;
use reckon_sim::imu::ImuSpec;
use reckon_sim::sim::{BASE_FRAME, ODOM_FRAME};
use reckon_vehicle::odometry::{OdometryMode, WheelOdometry, WheelOdometryConfig, WheelSample};
use reckon_vehicle::{STEERING_JOINT, WHEEL_JOINTS};
use std::f64::consts::PI;

/// `records` (simulated from `scenario`) with `/odometry/wheel` recomputed in `mode`.
pub fn with_odometry(scenario: &Scenario, records: &[Record], mode: OdometryMode) -> Vec<Record> {
    let odometry = odometry_in(scenario, records, mode);
    recording_with(records, &odometry)
        .into_iter()
        .cloned()
        .collect()
}

/// The recording [`with_odometry`] gives, as references into `records` and `odometry` (what
/// [`odometry_in`] made of `records`): each record of `records` but its `/odometry/wheel`, and
/// after each wheel sample the odometry step it made. No record is copied.
pub fn recording_with<'a>(
    records: &'a [Record],
    odometry: &'a [(usize, Record)],
) -> Vec<&'a Record> {
    let mut out = Vec::with_capacity(records.len());
    let mut next = odometry.iter().peekable();
    for (i, r) in records.iter().enumerate() {
        if r.topic != topics::WHEEL_ODOM {
            out.push(r);
        }
        while let Some((_, o)) = next.next_if(|(at, _)| *at == i) {
            out.push(o);
        }
    }
    out
}

/// The `/odometry/wheel` records of `records` (simulated from `scenario`) recomputed in
/// `mode`, each with the index of the wheel sample (a `/joint_states` record) it follows.
/// The inputs are exactly the simulator's: the tick counts, the latest steering reading and
/// the gyro's heading change since the last sample.
pub fn odometry_in(
    scenario: &Scenario,
    records: &[Record],
    mode: OdometryMode,
) -> Vec<(usize, Record)> {
    let enc = &scenario.encoders;
    let imu_spec = ImuSpec::from_config(&scenario.imu);
    let base_from_imu = imu_spec.base_from_imu();
    let imu_dt = 1.0 / imu_spec.rate_hz;
    let ticks = enc.ticks_per_rev as f64;
    let two_pi = 2.0 * PI;
    let Ok(mut odo) = WheelOdometry::new(WheelOdometryConfig {
        geometry: scenario.geometry(),
        mode,
        ticks_per_rev: Some(enc.ticks_per_rev),
        slip_noise_m: enc.slip_noise_m,
        steer_noise_rad: scenario.steering.noise_rad,
        heading_increment_var: imu_spec.gyro.noise_density.powi(2) / enc.rate_hz,
        odom_frame: ODOM_FRAME.into(),
        base_frame: BASE_FRAME.into(),
    }) else {
        // A validated scenario always has a valid geometry; keep the recording's odometry.
        return records
            .iter()
            .enumerate()
            .filter(|(_, r)| r.topic == topics::WHEEL_ODOM)
            .map(|(i, r)| (i, r.clone()))
            .collect();
    };
    let mut out = Vec::new();
    let mut last_ticks: Option<[i64; 4]> = None;
    let mut last_enc_ns = 0i64;
    let mut latest_steer: Option<f64> = None;
    let mut gyro_heading_acc = 0.0;
    let mut last_gyro_z: Option<f64> = None;
    for (index, r) in records.iter().enumerate() {
        match (&r.msg, r.topic.as_str()) {
            (_, topics::WHEEL_ODOM) => continue,
            (Message::JointState(js), topics::JOINT_STATES) => {
                if js.name.first().map(String::as_str) == Some(STEERING_JOINT) {
                    latest_steer = js.position.first().copied();
                    continue;
                }
                if js.name.len() != 4
                    || js.position.len() != 4
                    || js
                        .name
                        .iter()
                        .zip(WHEEL_JOINTS)
                        .any(|(a, b)| a.as_str() != b)
                {
                    continue;
                }
                let t_ns = r.log_time_ns;
                let tk: [i64; 4] =
                    std::array::from_fn(|i| (js.position[i] * ticks / two_pi).round() as i64);
                let dt_enc = (t_ns - last_enc_ns) as f64 * 1e-9;
                if let Some(prev) = last_ticks
                    && dt_enc > 0.0
                {
                    let sample = WheelSample {
                        dt_s: dt_enc,
                        wheel_delta_rad: std::array::from_fn(|i| {
                            (tk[i] - prev[i]) as f64 * two_pi / ticks
                        }),
                        steer_rad: Some(latest_steer.unwrap_or(0.0)),
                        heading_delta_rad: Some(gyro_heading_acc),
                    };
                    gyro_heading_acc = 0.0;
                    if let Ok(step) = odo.step(&sample) {
                        out.push((
                            index,
                            Record {
                                topic: topics::WHEEL_ODOM.to_string(),
                                log_time_ns: t_ns,
                                msg: Message::Odometry(Box::new(odo.to_message(t_ns, &step))),
                            },
                        ));
                    }
                }
                last_ticks = Some(tk);
                last_enc_ns = t_ns;
            }
            (Message::Imu(imu), topics::IMU) => {
                let wz_base = (base_from_imu * imu.angular_velocity).z;
                if let Some(w0) = last_gyro_z {
                    gyro_heading_acc += 0.5 * (w0 + wz_base) * imu_dt;
                }
                last_gyro_z = Some(wz_base);
            }
            _ => {}
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn short(mode: OdometryMode) -> Scenario {
        let mut s = Scenario::builtin("thesis-route").expect("built-in");
        s.duration_s = Some(25.0);
        s.encoders.ticks_per_rev = 1024;
        s.encoders.odometry = mode;
        s
    }

    #[test]
    fn recomputed_odometry_equals_the_simulators_in_every_mode() {
        let diff = reckon_sim::simulate(&short(OdometryMode::Differential), 7);
        for mode in [
            OdometryMode::Steering,
            OdometryMode::LeastSquares,
            OdometryMode::ExternalHeading,
            OdometryMode::Differential,
        ] {
            let native = reckon_sim::simulate(&short(mode), 7);
            let derived = with_odometry(&short(mode), &diff.records, mode);
            assert_eq!(derived.len(), native.records.len(), "{mode:?}");
            let odo = |rs: &[Record]| -> Vec<Record> {
                rs.iter()
                    .filter(|r| r.topic == topics::WHEEL_ODOM)
                    .cloned()
                    .collect()
            };
            let (a, b) = (odo(&derived), odo(&native.records));
            assert!(a.len() > 1000, "{mode:?}: {} odometry messages", a.len());
            assert!(a == b, "{mode:?}: recomputed odometry differs");
            assert!(derived == native.records, "{mode:?}: other records differ");
        }
    }
}
