//! The direction of travel on a speed without a sign.
//!
//! A vehicle bus often reports the speed's magnitude only: OBD-II's vehicle speed (PID 0x0D)
//! is an unsigned km/h, so a car reversing reads as driving forward, and dead reckoning moves
//! it the wrong way at twice the speed. A direction can only change through a stop, so after
//! each stop (a reading of zero) the motion that follows is tested against the GNSS fixes.
//!
//! Let `p₀` be the position at the stop's last zero reading and `p` the position propagated
//! since with the speed taken as forward. Reversing from `p₀` along the same headings gives
//! `2p₀ − p` (the heading comes from the gyro, which a reversal does not change). A fix `z`
//! with covariance `S` (the fix's plus the state's) scores both:
//!
//! ```text
//! NIS_fwd = (z − p)ᵀ S⁻¹ (z − p)        NIS_rev = (z − 2p₀ + p)ᵀ S⁻¹ (z − 2p₀ + p)
//! ```
//!
//! `NIS_rev − NIS_fwd` is twice the log-likelihood ratio. The vehicle moves in the likelier
//! direction: forward at first, mirrored (`p ← 2p₀ − p`) as soon as the other direction is
//! [`PROVISIONAL`] likelier, and the test ends when the current direction is [`DECISIVE`]ly
//! likelier than its mirror (1000:1). A fix that fits neither (both NIS above [`FITS`], a
//! multipath epoch) is no evidence. While the test runs the fixes are withheld from the
//! filter (it dead reckons a few seconds); a test that has not decided after [`MAX_TEST_S`]
//! keeps its current direction. A source that ever reports a negative speed is signed, and the
//! test stops for good.

use nalgebra::{Matrix2, Vector2};
use serde::Serialize;

/// `NIS_mirrored − NIS_current` that decides for the current direction (χ²₂ at 99.9 %: a
/// likelihood ratio of e^6.9 ≈ 1000).
pub const DECISIVE: f64 = 13.8;
/// `NIS_current − NIS_mirrored` that makes the mirrored direction the current one before the
/// test has decided (a likelihood ratio of e^PROVISIONAL/2): the vehicle follows the likelier
/// direction while the evidence builds, so a reversal costs what it takes to be likelier, not
/// what it takes to be certain.
pub const PROVISIONAL: f64 = 6.0;
/// A fix fits a hypothesis when its NIS is below this (χ²₂ at 99.9 %).
pub const FITS: f64 = 13.8;
/// A test still undecided this long after the stop keeps its current direction (s).
pub const MAX_TEST_S: f64 = 30.0;
/// A speed at or below this magnitude is a stop (m/s).
pub const STOP_MPS: f64 = 1e-3;
/// A reading below `−NEGATIVE_MPS` says the source is signed (m/s).
pub const NEGATIVE_MPS: f64 = 1e-3;

/// What the direction test did (`fuse --json` `gnss.direction`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct DirectionReport {
    /// Whether the speed was treated as unsigned (false once a negative reading came).
    pub unsigned: bool,
    /// Tests after a stop that found forward, reverse, or ran out of time (kept forward).
    pub forward: u64,
    pub reverse: u64,
    pub undecided: u64,
    /// Fixes withheld from the filter while a test ran.
    pub withheld: u64,
}

/// What to do with one fix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FixVerdict {
    /// No test is running, or this fix decided it: fuse it.
    Fuse,
    /// A test is running and has not decided: do not fuse it.
    Withhold,
    /// The mirrored direction became the likelier: mirror the motion since `p0`
    /// (`p ← 2p₀ − p`, the velocity reversed), and do not fuse the fix.
    Mirror { p0: Vector2<f64> },
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Moving with a decided (or untested) direction.
    Moving,
    /// At a stop: `p0` is the position at the latest zero reading.
    Stopped { p0: Vector2<f64> },
    /// Moving again since `since`, direction not known yet.
    Testing { p0: Vector2<f64>, since: f64 },
}

/// The direction state of one unsigned speed source.
#[derive(Debug, Clone, PartialEq)]
pub struct DirectionTest {
    enabled: bool,
    sign: f64,
    phase: Phase,
    report: DirectionReport,
}

impl DirectionTest {
    /// A test for a speed that may be unsigned (`enabled`: it is not known to be signed and
    /// fixes will come to test it).
    pub fn new(enabled: bool) -> Self {
        Self {
            enabled,
            sign: 1.0,
            phase: Phase::Moving,
            report: DirectionReport {
                unsigned: enabled,
                ..DirectionReport::default()
            },
        }
    }

    /// The signed speed for a reading `speed` at `t`; `p` is the filter's position now.
    pub fn signed_speed(&mut self, t: f64, speed: f64, p: Vector2<f64>) -> f64 {
        if !self.enabled || !speed.is_finite() {
            return speed;
        }
        if speed < -NEGATIVE_MPS {
            self.enabled = false;
            self.report.unsigned = false;
            self.sign = 1.0;
            self.phase = Phase::Moving;
            return speed;
        }
        if speed.abs() <= STOP_MPS {
            if let Phase::Testing { .. } = self.phase {
                // stopped again before deciding
                self.report.undecided += 1;
            }
            self.sign = 1.0;
            self.phase = Phase::Stopped { p0: p };
            return speed;
        }
        match self.phase {
            Phase::Stopped { p0 } => {
                self.phase = Phase::Testing { p0, since: t };
            }
            Phase::Testing { since, .. } if t - since > MAX_TEST_S => {
                self.report.undecided += 1;
                self.phase = Phase::Moving;
            }
            _ => {}
        }
        self.sign * speed
    }

    /// Whether a test is running (the fixes are withheld).
    pub fn testing(&self) -> bool {
        matches!(self.phase, Phase::Testing { .. })
    }

    /// One fix `z` with covariance `s` (the fix's plus the state's position block) against
    /// the position `p` propagated in the current direction since the stop.
    pub fn on_fix(&mut self, z: Vector2<f64>, s: &Matrix2<f64>, p: Vector2<f64>) -> FixVerdict {
        let Phase::Testing { p0, .. } = self.phase else {
            return FixVerdict::Fuse;
        };
        let Some(s_inv) = s.try_inverse() else {
            self.report.withheld += 1;
            return FixVerdict::Withhold;
        };
        let nis = |r: Vector2<f64>| (r.transpose() * s_inv * r)[(0, 0)];
        let nis_current = nis(z - p);
        let nis_mirrored = nis(z - (2.0 * p0 - p));
        if nis_current.min(nis_mirrored) > FITS {
            // fits neither (a multipath epoch): no evidence
            self.report.withheld += 1;
            return FixVerdict::Withhold;
        }
        let d = nis_mirrored - nis_current;
        if d > DECISIVE {
            if self.sign > 0.0 {
                self.report.forward += 1;
            } else {
                self.report.reverse += 1;
            }
            self.phase = Phase::Moving;
            return FixVerdict::Fuse;
        }
        self.report.withheld += 1;
        if d < -PROVISIONAL {
            self.sign = -self.sign;
            return FixVerdict::Mirror { p0 };
        }
        FixVerdict::Withhold
    }

    /// The speed's sign now (−1 after a reverse decision, until the next stop).
    pub fn sign(&self) -> f64 {
        self.sign
    }

    pub fn report(&self) -> DirectionReport {
        self.report
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(sigma: f64) -> Matrix2<f64> {
        Matrix2::identity() * sigma * sigma
    }

    /// A car stops at the origin, then reverses along −x at 1 m/s while the speed reads
    /// +1 m/s. With σ 1 m per axis the fix at t scores NIS_current = 4t², NIS_mirrored = 0
    /// while the filter moves forward: d = −4 at t = 1 (not yet −6), −16 at t = 2, which
    /// mirrors. At t = 3 the filter is at (−3, 0) with the fix: d = +36 > 13.8 decides.
    #[test]
    fn a_reversal_mirrors_once_likelier_and_ends_when_decisive() {
        let mut d = DirectionTest::new(true);
        let p0 = Vector2::zeros();
        assert_eq!(d.signed_speed(0.0, 0.0, p0), 0.0);
        assert_eq!(d.signed_speed(0.5, 1.0, p0), 1.0);
        assert!(d.testing());
        let fwd = |t: f64| Vector2::new(t, 0.0);
        let truth = |t: f64| Vector2::new(-t, 0.0);
        assert_eq!(
            d.on_fix(truth(1.0), &s(1.0), fwd(1.0)),
            FixVerdict::Withhold
        );
        assert_eq!(
            d.on_fix(truth(2.0), &s(1.0), fwd(2.0)),
            FixVerdict::Mirror { p0 }
        );
        assert_eq!(d.sign(), -1.0);
        assert_eq!(d.signed_speed(2.5, 1.0, truth(2.5)), -1.0);
        assert_eq!(d.on_fix(truth(3.0), &s(1.0), truth(3.0)), FixVerdict::Fuse);
        assert!(!d.testing());
        // the next stop resets to forward
        d.signed_speed(10.0, 0.0, Vector2::zeros());
        assert_eq!(d.sign(), 1.0);
        let r = d.report();
        assert_eq!((r.reverse, r.forward, r.withheld), (1, 0, 2));
    }

    /// Driving forward the fix agrees with the prediction: NIS_mirrored = 4t², 4 at t = 1
    /// (not decisive), 16 > 13.8 at t = 2.
    #[test]
    fn forward_is_decided_once_its_mirror_is_unlikely() {
        let mut d = DirectionTest::new(true);
        d.signed_speed(0.0, 0.0, Vector2::zeros());
        d.signed_speed(0.2, 1.0, Vector2::zeros());
        let p = |t: f64| Vector2::new(t, 0.0);
        assert_eq!(d.on_fix(p(1.0), &s(1.0), p(1.0)), FixVerdict::Withhold);
        assert_eq!(d.on_fix(p(2.0), &s(1.0), p(2.0)), FixVerdict::Fuse);
        assert!(!d.testing());
        assert_eq!(d.on_fix(p(3.0), &s(1.0), p(3.0)), FixVerdict::Fuse);
        assert_eq!(d.report().forward, 1);
    }

    /// A multipath fix 40 m off fits neither direction (NIS 1609 both): no evidence, the
    /// test goes on in the current direction.
    #[test]
    fn an_outlier_is_no_evidence() {
        let mut d = DirectionTest::new(true);
        d.signed_speed(0.0, 0.0, Vector2::zeros());
        d.signed_speed(0.2, 1.0, Vector2::zeros());
        let far = Vector2::new(0.0, 40.0);
        assert_eq!(
            d.on_fix(far, &s(1.0), Vector2::new(3.0, 0.0)),
            FixVerdict::Withhold
        );
        assert!(d.testing());
        assert_eq!(d.sign(), 1.0);
    }

    /// A negative reading: the source is signed and its speeds pass unchanged from then on.
    #[test]
    fn a_negative_reading_ends_the_test() {
        let mut d = DirectionTest::new(true);
        d.signed_speed(0.0, 0.0, Vector2::zeros());
        assert_eq!(d.signed_speed(1.0, -0.5, Vector2::zeros()), -0.5);
        assert!(!d.testing());
        d.signed_speed(2.0, 0.0, Vector2::zeros());
        d.signed_speed(3.0, 1.0, Vector2::zeros());
        assert!(!d.testing());
        assert!(!d.report().unsigned);
    }

    /// Without fixes the test gives up after MAX_TEST_S and keeps its direction.
    #[test]
    fn a_test_without_fixes_keeps_forward() {
        let mut d = DirectionTest::new(true);
        d.signed_speed(0.0, 0.0, Vector2::zeros());
        d.signed_speed(1.0, 1.0, Vector2::zeros());
        assert!(d.testing());
        assert_eq!(
            d.signed_speed(1.0 + MAX_TEST_S + 0.5, 1.0, Vector2::zeros()),
            1.0
        );
        assert!(!d.testing());
        assert_eq!(d.report().undecided, 1);
    }
}
