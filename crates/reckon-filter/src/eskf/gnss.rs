//! GNSS fixes in the ESKF: the antenna lever arm, and the in-motion alignment of the unknown
//! heading between `odom` and a local ENU frame (no magnetometer).
//!
//! **Antenna.** A fix measures the antenna, `l` (base frame) from the base origin:
//! ```text
//! r = p + R l − z,   H = [I on δp, −R[l]× on δθ]     (R Exp(δθ) l ≈ R l − R[l]× δθ)
//! ```
//! (planar mode: the horizontal rows).
//!
//! **Alignment.** Fixes given in ENU (NavSatFix through a local tangent frame) and the
//! dead-reckoned `odom` differ by an unknown planar rigid motion `odom_from_enu`
//! `(ψ, t)`. While the vehicle drives, pairs (antenna in `odom` from the filter, fix in ENU)
//! are collected; once the fixes span `min_distance_m` the 2-D Kabsch/Umeyama solution over
//! the centred pairs,
//! ```text
//! ψ = atan2(Σ(e_x o_y − e_y o_x), Σ(e_x o_x + e_y o_y)),   t = μ_o − R(ψ) μ_e
//! ```
//! (`e`, `o` centred ENU and odom points), is accepted when the RMS residual is below
//! `max_rms_m`; from then on every fix is mapped into `odom` (`z_odom = R(ψ) z_enu + t`) and
//! fused. A filter that starts at a known pose in `odom` cannot see its heading in ENU any
//! other way: the alignment turns the unobservable offset into a solved one.
//!
//! **The alignment's own error.** Solved from a few tens of metres of fixes, ψ is uncertain
//! by `σ_ψ² = s² / Σ|e|²` and `t` by `σ_t² = s²/n` per axis, with `s²` the fixes' variance
//! per axis (the larger of the residuals' `SSE/(2n − 3)` and the fixes' reported mean). The
//! mapped frame is the true one turned by `δψ` about the pairs' odom centroid `c` and moved by
//! `δt`, so in it the state is uncertain by
//! ```text
//! δp = J (p − c) δψ + δt,   δv = J v δψ,   δθ = Rᵀ ẑ δψ        (J: +90° about z)
//! ```
//! and the node adds `G diag(σ_ψ², σ_t², σ_t²) Gᵀ` to P when it accepts the alignment. Without
//! it the filter held its odom heading at the variance it had (a few mrad) against fixes in a
//! frame turned by tens of mrad, and took a minute or more of driving to turn onto them.

use nalgebra::{Matrix2, SMatrix, Vector2, Vector3};
use serde::Serialize;

use super::filter::Constraint;
use super::state::{N, NominalState, idx};

/// Antenna position fix (3-D) with lever arm `l` (base frame).
pub fn antenna_fix(
    x: &NominalState,
    lever: &Vector3<f64>,
    z: &Vector3<f64>,
    var: &Vector3<f64>,
) -> Constraint<3> {
    let r = x.rotation();
    let mut h = SMatrix::<f64, 3, N>::zeros();
    h.fixed_view_mut::<3, 3>(0, idx::P)
        .copy_from(&nalgebra::Matrix3::identity());
    h.fixed_view_mut::<3, 3>(0, idx::TH)
        .copy_from(&(-r * reckon_core::so3::hat(lever)));
    Constraint {
        r: x.p_in_world + r * lever - z,
        h,
        noise_var: *var,
    }
}

/// Horizontal antenna fix (planar mode).
pub fn antenna_fix_2d(
    x: &NominalState,
    lever: &Vector3<f64>,
    z: &Vector2<f64>,
    var: &Vector2<f64>,
) -> Constraint<2> {
    let c3 = antenna_fix(
        x,
        lever,
        &Vector3::new(z.x, z.y, 0.0),
        &Vector3::repeat(1.0),
    );
    Constraint {
        r: Vector2::new(c3.r.x, c3.r.y),
        h: c3.h.fixed_rows::<2>(0).into_owned(),
        noise_var: *var,
    }
}

/// The accepted `odom_from_enu` (planar).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Alignment {
    /// Heading of ENU's x axis in `odom` (rad).
    pub yaw_rad: f64,
    pub translation: [f64; 2],
    /// RMS residual of the pairs it was solved from (m).
    pub rms_m: f64,
    pub pairs: usize,
    /// Standard deviation of `yaw_rad` (rad) and of each translation axis (m) (module docs).
    pub yaw_sigma_rad: f64,
    pub translation_sigma_m: f64,
    /// The pairs' centroid in `odom`, which an error in `yaw_rad` turns the frame about.
    pub centroid: [f64; 2],
    /// Time (s from the first record) it was accepted.
    pub t_s: f64,
}

impl Alignment {
    /// Maps an ENU point into `odom`.
    pub fn odom_from_enu(&self, z: &Vector3<f64>) -> Vector3<f64> {
        let (s, c) = self.yaw_rad.sin_cos();
        Vector3::new(
            c * z.x - s * z.y + self.translation[0],
            s * z.x + c * z.y + self.translation[1],
            z.z,
        )
    }

    /// Maps an ENU covariance into `odom` (horizontal rotation).
    pub fn rotate_cov(&self, cov: &nalgebra::Matrix3<f64>) -> nalgebra::Matrix3<f64> {
        let r = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), self.yaw_rad);
        r.matrix() * cov * r.matrix().transpose()
    }
}

/// The alignment's error in the state (module docs): `δx = G (δψ, δt_x, δt_y)`, so accepting
/// it adds `G diag(σ_ψ², σ_t², σ_t²) Gᵀ` to P.
pub fn alignment_error_jacobian(x: &NominalState, a: &Alignment) -> SMatrix<f64, N, 3> {
    let mut g = SMatrix::<f64, N, 3>::zeros();
    let (dx, dy) = (
        x.p_in_world.x - a.centroid[0],
        x.p_in_world.y - a.centroid[1],
    );
    g[(idx::P, 0)] = -dy;
    g[(idx::P + 1, 0)] = dx;
    g[(idx::V, 0)] = -x.v_in_world.y;
    g[(idx::V + 1, 0)] = x.v_in_world.x;
    let th = x.world_from_base.inverse_transform_vector(&Vector3::z());
    g.fixed_view_mut::<3, 1>(idx::TH, 0).copy_from(&th);
    g[(idx::P, 1)] = 1.0;
    g[(idx::P + 1, 2)] = 1.0;
    g
}

/// The covariance the alignment's error adds, `G diag(σ_ψ², σ_t², σ_t²) Gᵀ`.
pub fn alignment_covariance(x: &NominalState, a: &Alignment) -> SMatrix<f64, N, N> {
    let g = alignment_error_jacobian(x, a);
    let st = a.translation_sigma_m.powi(2);
    let sigma = nalgebra::Matrix3::from_diagonal(&Vector3::new(a.yaw_sigma_rad.powi(2), st, st));
    g * sigma * g.transpose()
}

/// Collects (odom, ENU) pairs while driving and solves the alignment once they suffice.
#[derive(Debug, Clone)]
pub struct HeadingAligner {
    odom: Vec<Vector2<f64>>,
    enu: Vec<Vector2<f64>>,
    /// Sum of the pairs' fixes' reported variance per horizontal axis (m²).
    fix_var_sum: f64,
    min_distance_m: f64,
    max_rms_m: f64,
    done: Option<Alignment>,
}

impl HeadingAligner {
    pub fn new(min_distance_m: f64, max_rms_m: f64) -> Self {
        Self {
            odom: Vec::new(),
            enu: Vec::new(),
            fix_var_sum: 0.0,
            min_distance_m,
            max_rms_m,
            done: None,
        }
    }

    /// The accepted alignment, if any.
    pub fn alignment(&self) -> Option<Alignment> {
        self.done
    }

    /// Adds a pair, the fix reporting variance `fix_var` per horizontal axis (m²); returns the
    /// alignment when it is accepted by this pair.
    pub fn add(
        &mut self,
        t_s: f64,
        odom: Vector2<f64>,
        enu: Vector2<f64>,
        fix_var: f64,
    ) -> Option<Alignment> {
        if self.done.is_some() || !(odom.iter().chain(enu.iter()).all(|v| v.is_finite())) {
            return None;
        }
        self.odom.push(odom);
        self.enu.push(enu);
        if fix_var.is_finite() && fix_var > 0.0 {
            self.fix_var_sum += fix_var;
        }
        let first = self.enu[0];
        let spread = self
            .enu
            .iter()
            .map(|p| (p - first).norm())
            .fold(0.0, f64::max);
        if spread < self.min_distance_m || self.enu.len() < 5 {
            return None;
        }
        let mean_var = self.fix_var_sum / self.enu.len() as f64;
        let a = solve(&self.odom, &self.enu, t_s, mean_var)?;
        if a.rms_m > self.max_rms_m {
            // the dead-reckoned path has bent away from the fixes: start again from here
            self.odom.clear();
            self.enu.clear();
            self.fix_var_sum = 0.0;
            return None;
        }
        self.done = Some(a);
        self.odom = Vec::new();
        self.enu = Vec::new();
        Some(a)
    }
}

/// 2-D Kabsch: `odom ≈ R(ψ)·enu + t`, with the uncertainty of ψ and t (module docs) from the
/// residuals and `fix_var`, the fixes' reported variance per axis (0: the residuals alone).
pub fn solve(
    odom: &[Vector2<f64>],
    enu: &[Vector2<f64>],
    t_s: f64,
    fix_var: f64,
) -> Option<Alignment> {
    let n = odom.len();
    if n < 2 || n != enu.len() {
        return None;
    }
    let mo = odom.iter().sum::<Vector2<f64>>() / n as f64;
    let me = enu.iter().sum::<Vector2<f64>>() / n as f64;
    let (mut sx, mut sy, mut spread) = (0.0, 0.0, 0.0);
    for (o, e) in odom.iter().zip(enu) {
        let (o, e) = (o - mo, e - me);
        sx += e.x * o.x + e.y * o.y;
        sy += e.x * o.y - e.y * o.x;
        spread += e.norm_squared();
    }
    if sx == 0.0 && sy == 0.0 {
        return None;
    }
    let yaw = sy.atan2(sx);
    let (s, c) = yaw.sin_cos();
    let r = Matrix2::new(c, -s, s, c);
    let t = mo - r * me;
    let sse: f64 = odom
        .iter()
        .zip(enu)
        .map(|(o, e)| (o - (r * e + t)).norm_squared())
        .sum();
    let dof = (2 * n).saturating_sub(3).max(1) as f64;
    let var = (sse / dof).max(if fix_var.is_finite() { fix_var } else { 0.0 });
    Some(Alignment {
        yaw_rad: yaw,
        translation: [t.x, t.y],
        rms_m: (sse / n as f64).sqrt(),
        pairs: n,
        t_s,
        yaw_sigma_rad: (var / spread).sqrt(),
        translation_sigma_m: (var / n as f64).sqrt(),
        centroid: [mo.x, mo.y],
    })
}

/// Recent fixes the gate's scale is the median of.
pub const GATE_SCALE_WINDOW: usize = 30;
/// Fixes needed before the scale departs from 1.
pub const GATE_SCALE_MIN: usize = 10;

/// The scale of a receiver's stated covariance as its fixes show it: the median of the recent
/// fixes' NIS over the χ² median of their dimension (2 ln 2 = 1.386 for 2, 2.366 for 3), at
/// least 1. A receiver that states σ too small (a consumer GPS: NIS of tens) has its gate
/// widened by that factor, so the gate rejects what is unusual *for this receiver*; a median
/// is not moved by the multipath epochs it is there to reject (fewer than half of them).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GateScale {
    recent: std::collections::VecDeque<f64>,
}

impl GateScale {
    /// One fix's NIS (`dof` 2 or 3), whether it was used or rejected.
    pub fn push(&mut self, nis: f64, dof: usize) {
        let median = if dof == 3 {
            2.366
        } else {
            2.0 * std::f64::consts::LN_2
        };
        if !nis.is_finite() {
            return;
        }
        if self.recent.len() == GATE_SCALE_WINDOW {
            self.recent.pop_front();
        }
        self.recent.push_back(nis / median);
    }

    /// The factor the gate is widened by (1 until [`GATE_SCALE_MIN`] fixes have come).
    pub fn scale(&self) -> f64 {
        if self.recent.len() < GATE_SCALE_MIN {
            return 1.0;
        }
        let mut v: Vec<f64> = self.recent.iter().copied().collect();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        median.max(1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A receiver stating σ √10 too small: its fixes' NIS is 10× a consistent one's. With
    /// 20 fixes at NIS 10·1.386 and 10 multipath epochs at 1e4 in a window of 30, the median
    /// is the 15th/16th values: 10·1.386 both, the scale 10. A consistent receiver (NIS at
    /// the χ²₂ median) keeps 1; under [`GATE_SCALE_MIN`] fixes the scale is 1.
    #[test]
    fn issue30_the_gate_widens_by_the_median_nis_of_the_receiver() {
        let m2 = 2.0 * std::f64::consts::LN_2;
        let mut g = GateScale::default();
        for _ in 0..9 {
            g.push(10.0 * m2, 2);
        }
        assert_eq!(g.scale(), 1.0);
        for _ in 0..11 {
            g.push(10.0 * m2, 2);
        }
        for _ in 0..10 {
            g.push(1e4, 2);
        }
        assert!((g.scale() - 10.0).abs() < 1e-12, "{}", g.scale());
        let mut ok = GateScale::default();
        for k in 0..30 {
            ok.push(if k % 2 == 0 { 0.5 * m2 } else { m2 }, 2);
        }
        assert_eq!(ok.scale(), 1.0);
    }
    use approx::assert_relative_eq;
    use reckon_core::rotation::quat_from_rpy;

    #[test]
    fn kabsch_recovers_a_known_rotation_and_translation() {
        let yaw = 0.7f64;
        let (s, c) = yaw.sin_cos();
        let enu: Vec<Vector2<f64>> = (0..20)
            .map(|k| Vector2::new(k as f64, (k as f64 * 0.3).sin() * 5.0))
            .collect();
        let odom: Vec<Vector2<f64>> = enu
            .iter()
            .map(|e| Vector2::new(c * e.x - s * e.y + 3.0, s * e.x + c * e.y - 2.0))
            .collect();
        let a = solve(&odom, &enu, 0.0, 0.0).unwrap();
        assert_relative_eq!(a.yaw_rad, yaw, epsilon = 1e-12);
        assert_relative_eq!(a.translation[0], 3.0, epsilon = 1e-10);
        assert_relative_eq!(a.translation[1], -2.0, epsilon = 1e-10);
        assert!(a.rms_m < 1e-10);
        let z = a.odom_from_enu(&Vector3::new(enu[7].x, enu[7].y, 1.0));
        assert_relative_eq!(z.x, odom[7].x, epsilon = 1e-10);
    }

    /// Ten pairs 2 m apart on a line, exact (no residual), fixes reporting 4 m² per axis: the
    /// centred spread is Σ|e|² = 4·(4.5² + 3.5² + … + 0.5²)·2 = 330 m², so σ_ψ = √(4/330) and
    /// σ_t = √(4/10). A state 10 m ahead of the centroid along x, moving at 5 m/s along x,
    /// level: the alignment adds σ_t² to x, 100σ_ψ² + σ_t² to y, 25σ_ψ² to v_y, σ_ψ² to the yaw,
    /// 10σ_ψ² between y and yaw; a state turned by −1 rad carries its yaw share on body z
    /// all the same (δθ = Rᵀẑ δψ = ẑ δψ).
    #[test]
    fn issue30_an_accepted_alignment_adds_its_own_uncertainty() {
        let enu: Vec<Vector2<f64>> = (0..10).map(|k| Vector2::new(2.0 * k as f64, 0.0)).collect();
        let a = solve(&enu, &enu, 0.0, 4.0).expect("solved");
        assert_relative_eq!(a.yaw_rad, 0.0, epsilon = 1e-12);
        assert_relative_eq!(a.yaw_sigma_rad, (4.0f64 / 330.0).sqrt(), epsilon = 1e-12);
        assert_relative_eq!(a.translation_sigma_m, 0.4f64.sqrt(), epsilon = 1e-12);
        assert_eq!(a.centroid, [9.0, 0.0]);
        let mut x = NominalState::new(1.5);
        x.p_in_world = Vector3::new(19.0, 0.0, 0.0);
        x.v_in_world = Vector3::new(5.0, 0.0, 0.0);
        let c = alignment_covariance(&x, &a);
        let (sp, st) = (4.0 / 330.0, 0.4);
        assert_relative_eq!(c[(idx::P, idx::P)], st, epsilon = 1e-12);
        assert_relative_eq!(
            c[(idx::P + 1, idx::P + 1)],
            100.0 * sp + st,
            epsilon = 1e-12
        );
        assert_relative_eq!(c[(idx::V + 1, idx::V + 1)], 25.0 * sp, epsilon = 1e-12);
        assert_relative_eq!(c[(idx::TH + 2, idx::TH + 2)], sp, epsilon = 1e-12);
        assert_relative_eq!(c[(idx::P + 1, idx::TH + 2)], 10.0 * sp, epsilon = 1e-12);
        assert_relative_eq!(c[(idx::P, idx::TH + 2)], 0.0, epsilon = 1e-12);
        assert_eq!(c[(idx::BG + 2, idx::BG + 2)], 0.0);
        x.world_from_base = quat_from_rpy(0.0, 0.0, -1.0);
        let c = alignment_covariance(&x, &a);
        assert_relative_eq!(c[(idx::TH + 2, idx::TH + 2)], sp, epsilon = 1e-12);
        // residuals above the reported variance set it: points off the line by ±1 m
        let odom: Vec<Vector2<f64>> = enu
            .iter()
            .enumerate()
            .map(|(k, e)| e + Vector2::new(0.0, if k % 2 == 0 { 1.0 } else { -1.0 }))
            .collect();
        let b = solve(&odom, &enu, 0.0, 0.0).expect("solved");
        let sse = 10.0 * b.rms_m.powi(2);
        assert_relative_eq!(
            b.translation_sigma_m,
            (sse / 17.0 / 10.0).sqrt(),
            epsilon = 1e-12
        );
    }

    #[test]
    fn aligner_waits_for_the_spread() {
        let mut al = HeadingAligner::new(10.0, 1.0);
        for k in 0..9 {
            let p = Vector2::new(k as f64, 0.0);
            assert!(al.add(k as f64, p, p, 0.0).is_none());
        }
        let p = Vector2::new(10.0, 0.5);
        let a = al.add(9.0, p, p, 0.0).expect("spread reached");
        assert!(a.yaw_rad.abs() < 1e-12);
    }

    #[test]
    fn lever_arm_jacobian_matches_finite_differences() {
        let mut x = NominalState::new(1.5);
        x.world_from_base = quat_from_rpy(0.1, -0.2, 0.9);
        x.p_in_world = Vector3::new(1.0, 2.0, 0.3);
        let l = Vector3::new(0.3, -0.1, 0.8);
        let z = Vector3::new(0.5, 0.5, 0.5);
        let c = antenna_fix(&x, &l, &z, &Vector3::repeat(1.0));
        for k in 0..N {
            let mut d = super::super::state::ErrVec::zeros();
            d[k] = 1e-6;
            let rp = antenna_fix(&x.plus(&d), &l, &z, &Vector3::repeat(1.0)).r;
            d[k] = -1e-6;
            let rm = antenna_fix(&x.plus(&d), &l, &z, &Vector3::repeat(1.0)).r;
            let num = (rp - rm) / 2e-6;
            for i in 0..3 {
                assert!((num[i] - c.h[(i, k)]).abs() < 1e-6, "({i},{k})");
            }
        }
    }
}
