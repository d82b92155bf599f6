//! Base velocity from the free-rolling steered axle, used while the drive axle slips.
//!
//! The steered (front) wheels are not driven, so wheel spin and braking lock on the drive axle
//! leave them rolling. Each front rim speed is the velocity of its contact point along the
//! wheel's heading; their mean `ρ = r(k_L ω_FL + k_R ω_FR)/2` is the speed of the axle centre
//! along the (virtual) steer angle `δ = g·δ_m + δ₀` when the steered axle does not slide
//! sideways. The rigid-body relation `v_base = v_front − ω × (L, 0)` then gives both the
//! forward and the lateral base velocity:
//!
//! `u = ρ·cos δ`, `v_lat = ρ·sin δ − ω·L`.
//!
//! With no slip anywhere (`ω = ρ·sin δ / L`) the lateral part vanishes, as for the kinematic
//! bicycle; in a rear-axle skid it is the sideways slide that the rear wheels cannot see.
//! The yaw rate `ω` is the gyro's. Steering-calibration Jacobians are left out (their errors
//! are second order here, and the interval is short).

use super::filter::Geometry;
use super::measure::WheelReading;
use super::state::{ErrVec, NominalState, idx};

/// Forward and lateral base velocity (m/s) with their Jacobians on the error state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrontAxleVelocity {
    pub u: f64,
    pub ju: ErrVec,
    pub v_lat: f64,
    pub j_lat: ErrVec,
}

/// The base velocity implied by the front wheels and the steering angle, if the reading has
/// both; `w`, `jw`: yaw rate and its Jacobian.
pub fn front_axle_velocity(
    x: &NominalState,
    geo: &Geometry,
    reading: &WheelReading,
    w: f64,
    jw: &ErrVec,
) -> Option<FrontAxleVelocity> {
    let WheelReading::Encoders {
        front_left: Some(fl),
        front_right: Some(fr),
        steer: Some(d),
        ..
    } = *reading
    else {
        return None;
    };
    let r = geo.wheel_radius_m;
    let rho = 0.5 * r * (x.wheel_scale_left * fl + x.wheel_scale_right * fr);
    let mut j_rho = ErrVec::zeros();
    j_rho[idx::KL] = 0.5 * r * fl;
    j_rho[idx::KR] = 0.5 * r * fr;
    let (s, c) = (x.steer_gain * d + x.steer_offset_rad).sin_cos();
    Some(FrontAxleVelocity {
        u: rho * c,
        ju: j_rho * c,
        v_lat: rho * s - w * geo.wheelbase_m,
        j_lat: j_rho * s - jw * geo.wheelbase_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rigid_body_front_axle_motion_is_recovered() {
        // A base moving at u = 2 m/s, sliding sideways at v = −0.3 m/s, yawing at ω = 0.2:
        // front axle centre velocity (u, v + ωL); with no front slide the wheel heading is
        // its direction, δ = atan2(v + ωL, u), and ρ its norm.
        let geo = Geometry::default();
        let x = NominalState::new(geo.track_m);
        let (u, v, w): (f64, f64, f64) = (2.0, -0.3, 0.2);
        let (vf_x, vf_y) = (u, v + w * geo.wheelbase_m);
        let rho = vf_x.hypot(vf_y);
        let delta = vf_y.atan2(vf_x);
        let omega = rho / geo.wheel_radius_m;
        let reading = WheelReading::Encoders {
            rear_left: 0.0, // locked: irrelevant here
            rear_right: 0.0,
            front_left: Some(omega),
            front_right: Some(omega),
            steer: Some(delta),
        };
        let f = front_axle_velocity(&x, &geo, &reading, w, &ErrVec::zeros()).expect("front");
        assert!(
            (f.u - u).abs() < 1e-12 && (f.v_lat - v).abs() < 1e-12,
            "{f:?}"
        );
        // scale Jacobian: ∂u/∂k_L = r·ω_FL·cos δ / 2
        let expect = 0.5 * geo.wheel_radius_m * omega * delta.cos();
        assert!((f.ju[idx::KL] - expect).abs() < 1e-12);
        // without front wheels there is nothing to say
        let rear_only = WheelReading::Encoders {
            rear_left: 1.0,
            rear_right: 1.0,
            front_left: None,
            front_right: None,
            steer: Some(0.1),
        };
        assert!(front_axle_velocity(&x, &geo, &rear_only, w, &ErrVec::zeros()).is_none());
    }
}
