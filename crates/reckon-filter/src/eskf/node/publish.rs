//! What the node publishes: the estimate in robot_localization's 15-state layout and its
//! covariance `J P Jᵀ`, with `J` the published state's derivative by the error state.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use reckon_core::rotation::rpy_from_quat;

use super::{CalibrationValues, EskfEstimate, EskfNode, Published};
use crate::eskf::filter::Propagation;
use crate::eskf::measure;
use crate::eskf::state::{ErrCov, idx};

impl EskfNode {
    /// The current estimate (robot_localization layout), once initialised.
    pub fn estimate(&self, stamp_ns: i64) -> Option<EskfEstimate> {
        let f = self.filter.as_ref()?;
        let x = &f.x;
        let rpy = rpy_from_quat(&x.world_from_base);
        let v_b = x.v_in_base();
        let w = if self.cfg.sensors.gyro {
            f.corrected_rate(&self.last_rate)
        } else {
            Vector3::zeros()
        };
        let a = if self.mode == Propagation::Inertial {
            self.last_accel - x.accel_bias
                + x.world_from_base.inverse_transform_vector(&Vector3::new(
                    0.0,
                    0.0,
                    -crate::eskf::filter::GRAVITY,
                ))
        } else {
            Vector3::zeros()
        };
        let mut state = SVector::<f64, 15>::zeros();
        for i in 0..3 {
            state[i] = x.p_in_world[i];
            state[3 + i] = rpy[i];
            state[6 + i] = v_b[i];
            state[9 + i] = w[i];
            state[12 + i] = a[i];
        }
        if self.published == Published::None {
            return Some(EskfEstimate {
                stamp_ns,
                state,
                covariance: SMatrix::repeat(f64::NAN),
                calibration: CalibrationValues::of(x),
            });
        }
        // d(rpy) = E⁻¹ δθ for body-frame (local) perturbations of R = Rz Ry Rx.
        let (sr, cr) = rpy.x.sin_cos();
        let (_, cp) = rpy.y.sin_cos();
        let tp = rpy.y.tan();
        let cp = if cp.abs() < 1e-9 { 1e-9 } else { cp };
        let e_inv = Matrix3::new(1.0, sr * tp, cr * tp, 0.0, cr, -sr, 0.0, sr / cp, cr / cp);
        let published = PublishedJacobian {
            e_inv,
            base_from_world: x.rotation().transpose(),
            v_hat: reckon_core::so3::hat(&v_b),
        };
        if self.published == Published::Pose {
            return Some(EskfEstimate {
                stamp_ns,
                state,
                covariance: published.pose_covariance(&f.p),
                calibration: CalibrationValues::of(x),
            });
        }
        let mut cov = published.covariance(&f.p);
        let imu = self.cfg.imu.resolve();
        if self.mode == Propagation::Planar
            && let Some(wh) = self.wheel
        {
            let (u, mut ju) = measure::wheel_speed(x, &self.geometry, &wh.reading);
            f.fold_scale_jac(&mut ju);
            let var_u = (ju.transpose() * f.p * ju)[(0, 0)];
            let dt_w = 0.02;
            cov[(6, 6)] = var_u + self.cfg.wheel.speed_var(u, dt_w);
        }
        let gv = imu.gyro_noise_density.powi(2) / self.imu_dt.max(1e-4);
        let av = imu.accel_noise_density.powi(2) / self.imu_dt.max(1e-4);
        for i in 0..3 {
            cov[(9 + i, 9 + i)] += gv;
            cov[(12 + i, 12 + i)] += av;
        }
        Some(EskfEstimate {
            stamp_ns,
            state,
            covariance: cov,
            calibration: CalibrationValues::of(x),
        })
    }
}

/// `J = ∂(published state)/∂(error state)` of [`EskfNode::estimate`], by its 3×3 blocks: the
/// position is the position error, roll/pitch/yaw `E⁻¹ δθ`, the body velocity
/// `Rᵀ δv + [v]× δθ`, the rates and accelerations minus their bias errors; the calibration
/// states past the accelerometer bias do not enter. `J P Jᵀ` is formed block by block, about
/// a tenth of the dense 15×15 products.
struct PublishedJacobian {
    e_inv: Matrix3<f64>,
    base_from_world: Matrix3<f64>,
    v_hat: Matrix3<f64>,
}

impl PublishedJacobian {
    /// `J P Jᵀ` (15×15, the rl state's first 15 entries).
    fn covariance(&self, p: &ErrCov) -> SMatrix<f64, 15, 15> {
        const PUB: usize = idx::BA + 3;
        let p = p.fixed_view::<PUB, PUB>(0, 0);
        let (e, r, h) = (&self.e_inv, &self.base_from_world, &self.v_hat);
        // J P, one published row block at a time
        let mut jp = SMatrix::<f64, 15, PUB>::zeros();
        jp.fixed_rows_mut::<3>(0)
            .copy_from(&p.fixed_rows::<3>(idx::P));
        jp.fixed_rows_mut::<3>(3)
            .copy_from(&(e * p.fixed_rows::<3>(idx::TH)));
        jp.fixed_rows_mut::<3>(6)
            .copy_from(&(r * p.fixed_rows::<3>(idx::V) + h * p.fixed_rows::<3>(idx::TH)));
        jp.fixed_rows_mut::<3>(9)
            .copy_from(&(-p.fixed_rows::<3>(idx::BG)));
        jp.fixed_rows_mut::<3>(12)
            .copy_from(&(-p.fixed_rows::<3>(idx::BA)));
        // (J P) Jᵀ, one published column block at a time
        let mut c = SMatrix::<f64, 15, 15>::zeros();
        c.fixed_columns_mut::<3>(0)
            .copy_from(&jp.fixed_columns::<3>(idx::P));
        c.fixed_columns_mut::<3>(3)
            .copy_from(&(jp.fixed_columns::<3>(idx::TH) * e.transpose()));
        c.fixed_columns_mut::<3>(6).copy_from(
            &(jp.fixed_columns::<3>(idx::V) * r.transpose()
                + jp.fixed_columns::<3>(idx::TH) * h.transpose()),
        );
        c.fixed_columns_mut::<3>(9)
            .copy_from(&(-jp.fixed_columns::<3>(idx::BG)));
        c.fixed_columns_mut::<3>(12)
            .copy_from(&(-jp.fixed_columns::<3>(idx::BA)));
        c
    }

    /// The 6×6 pose block of [`Self::covariance`], by the same products on the pose rows
    /// (equal entry for entry, bit for bit), the other entries NaN.
    fn pose_covariance(&self, p: &ErrCov) -> SMatrix<f64, 15, 15> {
        const PUB: usize = idx::BA + 3;
        let p = p.fixed_view::<PUB, PUB>(0, 0);
        let e = &self.e_inv;
        let mut jp = SMatrix::<f64, 6, PUB>::zeros();
        jp.fixed_rows_mut::<3>(0)
            .copy_from(&p.fixed_rows::<3>(idx::P));
        jp.fixed_rows_mut::<3>(3)
            .copy_from(&(e * p.fixed_rows::<3>(idx::TH)));
        let mut c = SMatrix::<f64, 15, 15>::repeat(f64::NAN);
        c.fixed_view_mut::<6, 3>(0, 0)
            .copy_from(&jp.fixed_columns::<3>(idx::P));
        c.fixed_view_mut::<6, 3>(0, 3)
            .copy_from(&(jp.fixed_columns::<3>(idx::TH) * e.transpose()));
        c
    }

    /// The dense `J` (for the test against the block product).
    #[cfg(test)]
    fn dense(&self) -> SMatrix<f64, 15, { idx::BA + 3 }> {
        let mut j = SMatrix::<f64, 15, { idx::BA + 3 }>::zeros();
        for i in 0..3 {
            j[(i, idx::P + i)] = 1.0;
            j[(9 + i, idx::BG + i)] = -1.0;
            j[(12 + i, idx::BA + i)] = -1.0;
        }
        j.fixed_view_mut::<3, 3>(3, idx::TH).copy_from(&self.e_inv);
        j.fixed_view_mut::<3, 3>(6, idx::V)
            .copy_from(&self.base_from_world);
        j.fixed_view_mut::<3, 3>(6, idx::TH).copy_from(&self.v_hat);
        j
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The block product equals the dense `J P Jᵀ` over a random positive definite `P`.
    #[test]
    fn block_covariance_equals_the_dense_product() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let a = ErrCov::from_fn(|_, _| rnd());
        let p = a * a.transpose() + ErrCov::identity() * 0.1;
        let rot = reckon_core::rotation::quat_from_rpy(0.3, -0.2, 2.0);
        let pj = PublishedJacobian {
            e_inv: Matrix3::from_fn(|_, _| rnd()),
            base_from_world: rot.to_rotation_matrix().into_inner().transpose(),
            v_hat: reckon_core::so3::hat(&Vector3::new(1.5, -0.1, 0.05)),
        };
        let j = pj.dense();
        let dense = j * p.fixed_view::<{ idx::BA + 3 }, { idx::BA + 3 }>(0, 0) * j.transpose();
        let block = pj.covariance(&p);
        let err = (dense - block).abs().max();
        assert!(err < 1e-13 * dense.abs().max(), "{err:e}");
        // the pose block alone: the same bits, NaN elsewhere
        let pose = pj.pose_covariance(&p);
        for r in 0..15 {
            for c in 0..15 {
                if r < 6 && c < 6 {
                    assert_eq!(
                        pose[(r, c)].to_bits(),
                        block[(r, c)].to_bits(),
                        "({r}, {c})"
                    );
                } else {
                    assert!(pose[(r, c)].is_nan(), "({r}, {c})");
                }
            }
        }
    }
}
