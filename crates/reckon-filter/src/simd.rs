//! Eight-lane `f64` vectors for the EKF kernels of [`crate::fast`], written once against the
//! [`Lanes`] trait and compiled for three backends: [`Scalar`] (plain loops, separate multiply
//! and add, any CPU), [`Avx2`] (two 256-bit registers, fused multiply-add) and [`Avx512`] (one
//! 512-bit register).
//!
//! Why explicit vectors: left to the auto-vectoriser, the kernels were vectorised across the
//! wrong dimension (scatter stores of three columns at once) and copied columns through the
//! stack in overlapping pieces that the loads reading them back could not take from the store
//! buffer. Here every column of a 15×15 column-major matrix is two vectors (rows 0–7 and
//! rows 8–15, the last lane of the second reading the next column's first entry, see
//! [`crate::fast`]) that stay in registers.
//!
//! A backend value is a token: [`Avx2::new`] and [`Avx512::new`] return one only when the CPU
//! has the instructions, which is what makes the `unsafe` intrinsic calls sound. The kernels
//! are `#[inline(always)]` and called from functions compiled with those instructions enabled
//! ([`Lanes::run`]), so the intrinsics inline into straight-line code.

use crate::fast::{Arith, Fused, Plain};

/// An 8-lane `f64` vector backend (see the module docs).
pub(crate) trait Lanes: Copy {
    /// The vector type.
    type V: Copy;
    /// Scalar `a·b + c` with the same rounding as [`Lanes::mul_add`].
    type A: Arith;
    /// Runs `f` in a function compiled for this backend's instructions.
    fn run<R>(self, f: impl FnOnce() -> R) -> R;
    fn splat(self, a: f64) -> Self::V;
    /// `s[0..8]`.
    fn load(self, s: &[f64]) -> Self::V;
    /// `s[0..7]`, lane 7 zero.
    fn load7(self, s: &[f64]) -> Self::V;
    /// Writes `s[0..8]`.
    fn store(self, v: Self::V, s: &mut [f64]);
    /// Writes `s[0..7]` (lane 7 is dropped).
    fn store7(self, v: Self::V, s: &mut [f64]);
    /// `a·b + c`.
    fn mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V;
    /// `c − a·b`.
    fn neg_mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V;
    fn mul(self, a: Self::V, b: Self::V) -> Self::V;
    fn add(self, a: Self::V, b: Self::V) -> Self::V;
    fn to_array(self, v: Self::V) -> [f64; 8];
}

/// Plain loops over `[f64; 8]` (any CPU; multiply and add rounded separately).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Scalar;

impl Lanes for Scalar {
    type V = [f64; 8];
    type A = Plain;
    #[inline(always)]
    fn run<R>(self, f: impl FnOnce() -> R) -> R {
        f()
    }
    #[inline(always)]
    fn splat(self, a: f64) -> Self::V {
        [a; 8]
    }
    #[inline(always)]
    fn load(self, s: &[f64]) -> Self::V {
        s[..8].try_into().unwrap()
    }
    #[inline(always)]
    fn load7(self, s: &[f64]) -> Self::V {
        let mut v = [0.0; 8];
        v[..7].copy_from_slice(&s[..7]);
        v
    }
    #[inline(always)]
    fn store(self, v: Self::V, s: &mut [f64]) {
        s[..8].copy_from_slice(&v);
    }
    #[inline(always)]
    fn store7(self, v: Self::V, s: &mut [f64]) {
        s[..7].copy_from_slice(&v[..7]);
    }
    #[inline(always)]
    fn mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
        core::array::from_fn(|i| a[i] * b[i] + c[i])
    }
    #[inline(always)]
    fn neg_mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
        core::array::from_fn(|i| c[i] - a[i] * b[i])
    }
    #[inline(always)]
    fn mul(self, a: Self::V, b: Self::V) -> Self::V {
        core::array::from_fn(|i| a[i] * b[i])
    }
    #[inline(always)]
    fn add(self, a: Self::V, b: Self::V) -> Self::V {
        core::array::from_fn(|i| a[i] + b[i])
    }
    #[inline(always)]
    fn to_array(self, v: Self::V) -> [f64; 8] {
        v
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use x86::{Avx2, Avx512};

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;
    use core::arch::x86_64::*;

    /// AVX2 + FMA: a vector is two `__m256d` (lanes 0–3, 4–7).
    #[derive(Debug, Clone, Copy)]
    pub(crate) struct Avx2(());

    impl Avx2 {
        /// The token, when the CPU has AVX2 and FMA.
        pub(crate) fn new() -> Option<Self> {
            (std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma"))
                .then_some(Self(()))
        }
    }

    /// `[−1, −1, −1, 0]` as a lane mask: the first three lanes of a 256-bit register.
    #[inline(always)]
    fn mask3() -> __m256i {
        // SAFETY: AVX, implied by the token of the only caller's backend.
        unsafe { _mm256_setr_epi64x(-1, -1, -1, 0) }
    }

    impl Lanes for Avx2 {
        type V = (__m256d, __m256d);
        type A = Fused;
        #[inline(always)]
        fn run<R>(self, f: impl FnOnce() -> R) -> R {
            #[target_feature(enable = "avx2,fma")]
            fn inner<R>(f: impl FnOnce() -> R) -> R {
                f()
            }
            // SAFETY: the token exists only when the CPU has AVX2 and FMA.
            unsafe { inner(f) }
        }
        #[inline(always)]
        fn splat(self, a: f64) -> Self::V {
            // SAFETY (all methods): the token proves AVX2 + FMA; slices are bounds-checked
            // before the raw loads and stores.
            unsafe {
                let v = _mm256_set1_pd(a);
                (v, v)
            }
        }
        #[inline(always)]
        fn load(self, s: &[f64]) -> Self::V {
            let s = &s[..8];
            unsafe { (_mm256_loadu_pd(s.as_ptr()), _mm256_loadu_pd(s.as_ptr().add(4))) }
        }
        #[inline(always)]
        fn load7(self, s: &[f64]) -> Self::V {
            let s = &s[..7];
            unsafe {
                (
                    _mm256_loadu_pd(s.as_ptr()),
                    _mm256_maskload_pd(s.as_ptr().add(4), mask3()),
                )
            }
        }
        #[inline(always)]
        fn store(self, v: Self::V, s: &mut [f64]) {
            let s = &mut s[..8];
            unsafe {
                _mm256_storeu_pd(s.as_mut_ptr(), v.0);
                _mm256_storeu_pd(s.as_mut_ptr().add(4), v.1);
            }
        }
        #[inline(always)]
        fn store7(self, v: Self::V, s: &mut [f64]) {
            let s = &mut s[..7];
            unsafe {
                _mm256_storeu_pd(s.as_mut_ptr(), v.0);
                _mm256_maskstore_pd(s.as_mut_ptr().add(4), mask3(), v.1);
            }
        }
        #[inline(always)]
        fn mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
            unsafe { (_mm256_fmadd_pd(a.0, b.0, c.0), _mm256_fmadd_pd(a.1, b.1, c.1)) }
        }
        #[inline(always)]
        fn neg_mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
            unsafe { (_mm256_fnmadd_pd(a.0, b.0, c.0), _mm256_fnmadd_pd(a.1, b.1, c.1)) }
        }
        #[inline(always)]
        fn mul(self, a: Self::V, b: Self::V) -> Self::V {
            unsafe { (_mm256_mul_pd(a.0, b.0), _mm256_mul_pd(a.1, b.1)) }
        }
        #[inline(always)]
        fn add(self, a: Self::V, b: Self::V) -> Self::V {
            unsafe { (_mm256_add_pd(a.0, b.0), _mm256_add_pd(a.1, b.1)) }
        }
        #[inline(always)]
        fn to_array(self, v: Self::V) -> [f64; 8] {
            let mut out = [0.0; 8];
            self.store(v, &mut out);
            out
        }
    }

    /// AVX-512F + FMA: a vector is one `__m512d`.
    #[derive(Debug, Clone, Copy)]
    pub(crate) struct Avx512(());

    impl Avx512 {
        /// The token, when the CPU has AVX-512F, AVX2 and FMA.
        pub(crate) fn new() -> Option<Self> {
            (std::is_x86_feature_detected!("avx512f")
                && std::is_x86_feature_detected!("avx2")
                && std::is_x86_feature_detected!("fma"))
            .then_some(Self(()))
        }
    }

    impl Lanes for Avx512 {
        type V = __m512d;
        type A = Fused;
        #[inline(always)]
        fn run<R>(self, f: impl FnOnce() -> R) -> R {
            #[target_feature(enable = "avx512f,avx2,fma")]
            fn inner<R>(f: impl FnOnce() -> R) -> R {
                f()
            }
            // SAFETY: the token exists only when the CPU has these features.
            unsafe { inner(f) }
        }
        #[inline(always)]
        fn splat(self, a: f64) -> Self::V {
            // SAFETY (all methods): the token proves AVX-512F; slices are bounds-checked
            // before the raw loads and stores.
            unsafe { _mm512_set1_pd(a) }
        }
        #[inline(always)]
        fn load(self, s: &[f64]) -> Self::V {
            let s = &s[..8];
            unsafe { _mm512_loadu_pd(s.as_ptr()) }
        }
        #[inline(always)]
        fn load7(self, s: &[f64]) -> Self::V {
            let s = &s[..7];
            unsafe { _mm512_maskz_loadu_pd(0x7f, s.as_ptr()) }
        }
        #[inline(always)]
        fn store(self, v: Self::V, s: &mut [f64]) {
            let s = &mut s[..8];
            unsafe { _mm512_storeu_pd(s.as_mut_ptr(), v) }
        }
        #[inline(always)]
        fn store7(self, v: Self::V, s: &mut [f64]) {
            let s = &mut s[..7];
            unsafe { _mm512_mask_storeu_pd(s.as_mut_ptr(), 0x7f, v) }
        }
        #[inline(always)]
        fn mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
            unsafe { _mm512_fmadd_pd(a, b, c) }
        }
        #[inline(always)]
        fn neg_mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
            unsafe { _mm512_fnmadd_pd(a, b, c) }
        }
        #[inline(always)]
        fn mul(self, a: Self::V, b: Self::V) -> Self::V {
            unsafe { _mm512_mul_pd(a, b) }
        }
        #[inline(always)]
        fn add(self, a: Self::V, b: Self::V) -> Self::V {
            unsafe { _mm512_add_pd(a, b) }
        }
        #[inline(always)]
        fn to_array(self, v: Self::V) -> [f64; 8] {
            let mut out = [0.0; 8];
            self.store(v, &mut out);
            out
        }
    }
}

/// Runs `$body` (an expression using the backend value bound to `$b`) with the best backend
/// this CPU supports.
macro_rules! with_best_lanes {
    ($b:ident => $body:expr) => {{
        #[cfg(target_arch = "x86_64")]
        {
            if let Some($b) = $crate::simd::Avx512::new() {
                return $crate::simd::Lanes::run($b, || $body);
            }
            if let Some($b) = $crate::simd::Avx2::new() {
                return $crate::simd::Lanes::run($b, || $body);
            }
        }
        let $b = $crate::simd::Scalar;
        $crate::simd::Lanes::run($b, || $body)
    }};
}
pub(crate) use with_best_lanes;

#[cfg(test)]
mod tests {
    use super::*;

    fn exercise<B: Lanes>(b: B) {
        let s: Vec<f64> = (0..16).map(|i| i as f64 + 0.5).collect();
        let v = b.load(&s);
        assert_eq!(b.to_array(v), [0.5, 1.5, 2.5, 3.5, 4.5, 5.5, 6.5, 7.5]);
        let w = b.load7(&s[8..15]);
        assert_eq!(b.to_array(w), [8.5, 9.5, 10.5, 11.5, 12.5, 13.5, 14.5, 0.0]);
        let two = b.splat(2.0);
        assert_eq!(b.to_array(b.mul_add(two, v, w))[0], 9.5);
        assert_eq!(b.to_array(b.neg_mul_add(two, v, w))[7], -15.0);
        assert_eq!(b.to_array(b.mul(two, v))[3], 7.0);
        assert_eq!(b.to_array(b.add(two, v))[6], 8.5);
        let mut out = [9.0; 8];
        b.store7(w, &mut out);
        assert_eq!(out, [8.5, 9.5, 10.5, 11.5, 12.5, 13.5, 14.5, 9.0]);
        b.store(v, &mut out);
        assert_eq!(out, [0.5, 1.5, 2.5, 3.5, 4.5, 5.5, 6.5, 7.5]);
    }

    #[test]
    fn every_backend_loads_stores_and_multiplies() {
        exercise(Scalar);
        #[cfg(target_arch = "x86_64")]
        {
            if let Some(b) = Avx2::new() {
                b.run(|| exercise(b));
            }
            if let Some(b) = Avx512::new() {
                b.run(|| exercise(b));
            }
        }
    }
}
