//! Partial ("consider", Schmidt–Kalman) update: a measurement corrects only the chosen
//! error-state components; the others keep their value and covariance, their
//! cross-covariances with the corrected ones are updated consistently.
//!
//! With `K = PHᵀS⁻¹`, `S = HPHᵀ + R`, the gain rows of the considered states are set to zero
//! (`K_s`), and the Joseph form — valid for any gain —
//! ```text
//! P ← (I − K_s H) P (I − K_s H)ᵀ + K_s R K_sᵀ,   δx = K_s ν
//! ```
//! keeps `P` positive semi-definite. It leaves `P_cc` (considered block) unchanged, gives
//! `P_ac − K_a H P_{·c}` for the cross terms and the optimal `P_aa − K_a S K_aᵀ` for the rest.
//! In the square-root terms of [`Eskf::correct`] (`W = PHᵀL⁻ᵀ`, `S = LLᵀ`) that is `P − WWᵀ`
//! outside the considered block, and that is how it is computed (`Eskf::correct_some`): the
//! sparse update, with the considered block put back and their `δx` entries zero.
//!
//! Used at standstill: a zero-rate update is evidence about the gyro bias *now*. Through the
//! cross-covariance built while driving (position ∝ bias · t²), an optimal update would move
//! the position by `P_pb/P_bb · Δb` — with a bias that wanders and a noise model that is off,
//! tens of metres in one step on a real car drive. Standstill never moves the position: the
//! zero-rate update corrects the calibration states only, the zero-velocity and the AHRS
//! roll/pitch updates every state but the position.

use super::filter::{Constraint, Eskf, Gate, Outcome};
use super::state::N;

/// Applies `c` to `f`, correcting only the components `i` with `update[i]` (and active).
/// NIS gating as in [`Eskf::correct`] (rejection; no inflation).
pub fn correct_partial<const M: usize>(
    f: &mut Eskf,
    c: &Constraint<M>,
    gate: Gate,
    update: &[bool; N],
) -> Outcome {
    let reject_only = Gate {
        inflate_above: f64::INFINITY,
        ..gate
    };
    f.correct_some(c, reject_only, Some(update))
}

/// `update` mask of the calibration states only (gyro bias onwards).
pub fn calibration_only() -> [bool; N] {
    std::array::from_fn(|i| i >= super::state::idx::BG)
}

/// `update` mask of every state but the position.
pub fn all_but_position() -> [bool; N] {
    std::array::from_fn(|i| !(super::state::idx::P..super::state::idx::P + 3).contains(&i))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eskf::filter::{CalibrationMask, Geometry, ProcessNoise, Propagation};
    use crate::eskf::measure;
    use crate::eskf::state::{ErrCov, NominalState, idx};

    fn filter() -> Eskf {
        let noise = ProcessNoise {
            gyro_noise_density: 1e-3,
            accel_noise_density: 1e-2,
            gyro_random_walk: 1e-5,
            accel_random_walk: 1e-4,
            gyro_scale_random_walk: 0.0,
            wheel_scale_random_walk: 0.0,
            track_random_walk: 0.0,
            steer_offset_random_walk: 0.0,
            steer_gain_random_walk: 0.0,
            sideslip_random_walk: 0.0,
        };
        let mut p = ErrCov::identity() * 1e-2;
        // position strongly correlated with the gyro z bias (as after a long drive)
        p[(idx::P, idx::BG + 2)] = 0.009;
        p[(idx::BG + 2, idx::P)] = 0.009;
        Eskf::new(
            NominalState::new(1.5),
            p,
            noise,
            Geometry::default(),
            Propagation::Planar,
            CalibrationMask::default(),
        )
    }

    #[test]
    fn calibration_only_update_leaves_position_and_its_variance() {
        let mut f = filter();
        let before = f.clone();
        let c = measure::zero_yaw_rate(&f.x, 0.05, 1e-4);
        let o = correct_partial(&mut f, &c, Gate::OPEN, &calibration_only());
        assert!(o.used());
        assert_eq!(f.x.p_in_world, before.x.p_in_world);
        assert_eq!(f.p[(idx::P, idx::P)], before.p[(idx::P, idx::P)]);
        // The measurement row is −1 on the z bias (a calibration state, P = 0.01; the scale
        // multiplies the true rate, zero at rest), so the innovation variance is
        // S = P_bb + R, and the bias moves by the gain P_bb/S times r = 0.05.
        let s = 0.01 + 1e-4;
        let expect = 0.01 / s * 0.05;
        assert!(
            (f.x.gyro_bias.z - expect).abs() < 1e-12,
            "{}",
            f.x.gyro_bias.z
        );
        // bias variance: P_bb − P_bb²/S
        let pbb = 0.01 - 0.01 * 0.01 / s;
        assert!((f.p[(idx::BG + 2, idx::BG + 2)] - pbb).abs() < 1e-15);
        // cross term: P_pb (1 − P_bb/S)
        let ppb = 0.009 * (1.0 - 0.01 / s);
        assert!((f.p[(idx::P, idx::BG + 2)] - ppb).abs() < 1e-15);
        // still positive semi-definite (inactive states — the right wheel scale in common
        // mode, track, steering — keep zero variance, so the smallest eigenvalue is 0)
        assert!(f.min_eigenvalue() >= -1e-15, "{}", f.min_eigenvalue());
        // its innovation likelihood: ν = 0.05 under S, ½(ν²/S + ln S + ln 2π)
        let nll = 0.5 * (0.05 * 0.05 / s + s.ln() + (2.0 * std::f64::consts::PI).ln());
        assert!((o.nll(1).expect("applied") - nll).abs() < 1e-12, "{o:?}");
        // the optimal update would have moved x by P_pb/S · r
        let mut g = before.clone();
        let og = g.correct(&c, Gate::OPEN);
        // same S and ν, so the same likelihood (the sparse update's ln det S)
        assert!((og.nll(1).expect("applied") - nll).abs() < 1e-12, "{og:?}");
        let moved = 0.009 / s * 0.05;
        assert!(
            (g.x.p_in_world.x - moved).abs() < 1e-12,
            "{}",
            g.x.p_in_world.x
        );
    }
}
