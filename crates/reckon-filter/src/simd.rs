//! The crate's one SIMD layer: eight-lane `f64` vectors written once against the [`Lanes`]
//! trait and compiled for three backends, [`Scalar`] (plain loops, separate multiply and add,
//! any CPU), [`Avx2`] (two 256-bit registers, fused multiply-add) and [`Avx512`] (one 512-bit
//! register), and the one run-time dispatcher, [`dispatch`], that picks one of them: the
//! widest the CPU runs at full clock ([`widest_allowed`]; `RECKON_SIMD` overrides it).
//!
//! Every vectorised computation of the crate is a [`Kernel`]: the EKF kernels of
//! [`crate::ekf_kernels`] on explicit vectors, the padded-column loops of [`crate::fast`]
//! (scalar code over [`Lanes::A`], so the FMA builds contract `a·b + c` into one rounding) and
//! the ESKF's covariance passes (plain IEEE arithmetic: every backend gives the same bits, the
//! wider builds only vectorise it better).
//!
//! Why explicit vectors: left to the auto-vectoriser, the EKF kernels were vectorised across
//! the wrong dimension (scatter stores of three columns at once) and copied columns through the
//! stack in overlapping pieces that the loads reading them back could not take from the store
//! buffer. Here every column of the padded 15×15 covariance is two vectors (rows 0–7 and
//! rows 8–15, the 16th row always 0) that stay in registers.
//!
//! A backend value is a token: [`Avx2::new`] and [`Avx512::new`] return one only when the CPU
//! has the instructions, which is what makes the `unsafe` intrinsic calls sound. A kernel's
//! `apply` is `#[inline(always)]`; [`Lanes::run`] calls it from a function compiled with the
//! backend's instructions enabled, so the kernel and the intrinsics inline into one
//! straight-line function.

/// `a·b + c`, rounded twice ([`Plain`]) or once ([`Fused`]).
pub(crate) trait Arith {
    fn fma(a: f64, b: f64, c: f64) -> f64;
}

/// Separate multiply and add (the baseline target has no FMA instruction).
pub(crate) struct Plain;
impl Arith for Plain {
    #[inline(always)]
    fn fma(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
}

/// Fused multiply-add (only used inside functions compiled with the `fma` feature).
pub(crate) struct Fused;
impl Arith for Fused {
    #[inline(always)]
    fn fma(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
}

/// An 8-lane `f64` vector backend (see the module docs).
pub(crate) trait Lanes: Copy {
    /// The vector type.
    type V: Copy;
    /// Scalar `a·b + c` with the same rounding as [`Lanes::mul_add`].
    type A: Arith;
    /// Runs `k` in a function compiled for this backend's instructions.
    fn run<K: Kernel>(self, k: K) -> K::Output;
    fn splat(self, a: f64) -> Self::V;
    /// `s[0..8]`.
    fn load(self, s: &[f64]) -> Self::V;
    /// Writes `s[0..8]`.
    fn store(self, v: Self::V, s: &mut [f64]);
    /// `a·b + c`.
    fn mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V;
    /// `c − a·b`.
    fn neg_mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V;
    fn mul(self, a: Self::V, b: Self::V) -> Self::V;
    /// `a / b`, each lane correctly rounded (as the scalar division).
    fn div(self, a: Self::V, b: Self::V) -> Self::V;
    /// `√a`, each lane correctly rounded (as [`f64::sqrt`]).
    fn sqrt(self, a: Self::V) -> Self::V;
    /// Lane i from `a` where bit i of `mask` is set, else from `b`.
    fn select(self, mask: u8, a: Self::V, b: Self::V) -> Self::V;
    /// The 8×8 transpose: lane r of output c is lane c of input r.
    fn transpose8(self, r: [Self::V; 8]) -> [Self::V; 8];
}

/// Plain loops over `[f64; 8]` (any CPU; multiply and add rounded separately).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Scalar;

impl Lanes for Scalar {
    type V = [f64; 8];
    type A = Plain;
    #[inline(always)]
    fn run<K: Kernel>(self, k: K) -> K::Output {
        k.apply(self)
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
    fn store(self, v: Self::V, s: &mut [f64]) {
        s[..8].copy_from_slice(&v);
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
    fn div(self, a: Self::V, b: Self::V) -> Self::V {
        core::array::from_fn(|i| a[i] / b[i])
    }
    #[inline(always)]
    fn sqrt(self, a: Self::V) -> Self::V {
        a.map(f64::sqrt)
    }
    #[inline(always)]
    fn select(self, mask: u8, a: Self::V, b: Self::V) -> Self::V {
        let mut out = b;
        for i in 0..8 {
            if mask & (1 << i) != 0 {
                out[i] = a[i];
            }
        }
        out
    }
    #[inline(always)]
    fn transpose8(self, r: [Self::V; 8]) -> [Self::V; 8] {
        let mut out = [[0.0; 8]; 8];
        for c in 0..8 {
            for k in 0..8 {
                out[c][k] = r[k][c];
            }
        }
        out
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

    impl Lanes for Avx2 {
        type V = (__m256d, __m256d);
        type A = Fused;
        #[inline(always)]
        fn run<K: Kernel>(self, k: K) -> K::Output {
            #[target_feature(enable = "avx2,fma")]
            fn inner<K: Kernel, B: Lanes>(b: B, k: K) -> K::Output {
                k.apply(b)
            }
            // SAFETY: `inner` needs AVX2 and FMA; the token exists only when the CPU has both.
            unsafe { inner(self, k) }
        }
        #[inline(always)]
        fn splat(self, a: f64) -> Self::V {
            // SAFETY: the token proves AVX; the intrinsic touches no memory.
            unsafe {
                let v = _mm256_set1_pd(a);
                (v, v)
            }
        }
        #[inline(always)]
        fn load(self, s: &[f64]) -> Self::V {
            let s = &s[..8];
            // SAFETY: the token proves AVX; `s` has 8 elements (bounds-checked above), so both
            // unaligned 4-lane loads stay inside it.
            unsafe {
                (
                    _mm256_loadu_pd(s.as_ptr()),
                    _mm256_loadu_pd(s.as_ptr().add(4)),
                )
            }
        }
        #[inline(always)]
        fn store(self, v: Self::V, s: &mut [f64]) {
            let s = &mut s[..8];
            // SAFETY: the token proves AVX; `s` has 8 elements (bounds-checked above), so both
            // unaligned 4-lane stores stay inside it.
            unsafe {
                _mm256_storeu_pd(s.as_mut_ptr(), v.0);
                _mm256_storeu_pd(s.as_mut_ptr().add(4), v.1);
            }
        }
        #[inline(always)]
        fn mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
            // SAFETY: the token proves FMA; register-only intrinsics.
            unsafe {
                (
                    _mm256_fmadd_pd(a.0, b.0, c.0),
                    _mm256_fmadd_pd(a.1, b.1, c.1),
                )
            }
        }
        #[inline(always)]
        fn neg_mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
            // SAFETY: the token proves FMA; register-only intrinsics.
            unsafe {
                (
                    _mm256_fnmadd_pd(a.0, b.0, c.0),
                    _mm256_fnmadd_pd(a.1, b.1, c.1),
                )
            }
        }
        #[inline(always)]
        fn mul(self, a: Self::V, b: Self::V) -> Self::V {
            // SAFETY: the token proves AVX; register-only intrinsics.
            unsafe { (_mm256_mul_pd(a.0, b.0), _mm256_mul_pd(a.1, b.1)) }
        }
        #[inline(always)]
        fn div(self, a: Self::V, b: Self::V) -> Self::V {
            // SAFETY: the token proves AVX; register-only intrinsics.
            unsafe { (_mm256_div_pd(a.0, b.0), _mm256_div_pd(a.1, b.1)) }
        }
        #[inline(always)]
        fn sqrt(self, a: Self::V) -> Self::V {
            // SAFETY: the token proves AVX; register-only intrinsics.
            unsafe { (_mm256_sqrt_pd(a.0), _mm256_sqrt_pd(a.1)) }
        }
        #[inline(always)]
        fn select(self, mask: u8, a: Self::V, b: Self::V) -> Self::V {
            let bit = |i: u8| -(((mask >> i) & 1) as i64);
            // SAFETY: the token proves AVX; register-only intrinsics.
            unsafe {
                let m0 = _mm256_castsi256_pd(_mm256_setr_epi64x(bit(0), bit(1), bit(2), bit(3)));
                let m1 = _mm256_castsi256_pd(_mm256_setr_epi64x(bit(4), bit(5), bit(6), bit(7)));
                (
                    _mm256_blendv_pd(b.0, a.0, m0),
                    _mm256_blendv_pd(b.1, a.1, m1),
                )
            }
        }
        #[inline(always)]
        fn transpose8(self, r: [Self::V; 8]) -> [Self::V; 8] {
            // four 4×4 transposes: the quadrant (rows 4q.., lanes 4h..) goes to (h, q)
            #[inline(always)]
            fn t4(a: __m256d, b: __m256d, c: __m256d, d: __m256d) -> [__m256d; 4] {
                // SAFETY: AVX, implied by the Avx2 token of the only caller; register-only
                // intrinsics.
                unsafe {
                    let t0 = _mm256_unpacklo_pd(a, b);
                    let t1 = _mm256_unpackhi_pd(a, b);
                    let t2 = _mm256_unpacklo_pd(c, d);
                    let t3 = _mm256_unpackhi_pd(c, d);
                    [
                        _mm256_permute2f128_pd(t0, t2, 0x20),
                        _mm256_permute2f128_pd(t1, t3, 0x20),
                        _mm256_permute2f128_pd(t0, t2, 0x31),
                        _mm256_permute2f128_pd(t1, t3, 0x31),
                    ]
                }
            }
            let a = t4(r[0].0, r[1].0, r[2].0, r[3].0);
            let b = t4(r[4].0, r[5].0, r[6].0, r[7].0);
            let c = t4(r[0].1, r[1].1, r[2].1, r[3].1);
            let d = t4(r[4].1, r[5].1, r[6].1, r[7].1);
            [
                (a[0], b[0]),
                (a[1], b[1]),
                (a[2], b[2]),
                (a[3], b[3]),
                (c[0], d[0]),
                (c[1], d[1]),
                (c[2], d[2]),
                (c[3], d[3]),
            ]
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
        fn run<K: Kernel>(self, k: K) -> K::Output {
            #[target_feature(enable = "avx512f,avx2,fma")]
            fn inner<K: Kernel, B: Lanes>(b: B, k: K) -> K::Output {
                k.apply(b)
            }
            // SAFETY: `inner` needs AVX-512F, AVX2 and FMA; the token exists only when the CPU
            // has all three.
            unsafe { inner(self, k) }
        }
        #[inline(always)]
        fn splat(self, a: f64) -> Self::V {
            // SAFETY: the token proves AVX-512F; the intrinsic touches no memory.
            unsafe { _mm512_set1_pd(a) }
        }
        #[inline(always)]
        fn load(self, s: &[f64]) -> Self::V {
            let s = &s[..8];
            // SAFETY: the token proves AVX-512F; `s` has 8 elements (bounds-checked above).
            unsafe { _mm512_loadu_pd(s.as_ptr()) }
        }
        #[inline(always)]
        fn store(self, v: Self::V, s: &mut [f64]) {
            let s = &mut s[..8];
            // SAFETY: the token proves AVX-512F; `s` has 8 elements (bounds-checked above).
            unsafe { _mm512_storeu_pd(s.as_mut_ptr(), v) }
        }
        #[inline(always)]
        fn mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
            // SAFETY: the token proves AVX-512F; register-only intrinsic.
            unsafe { _mm512_fmadd_pd(a, b, c) }
        }
        #[inline(always)]
        fn neg_mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
            // SAFETY: the token proves AVX-512F; register-only intrinsic.
            unsafe { _mm512_fnmadd_pd(a, b, c) }
        }
        #[inline(always)]
        fn mul(self, a: Self::V, b: Self::V) -> Self::V {
            // SAFETY: the token proves AVX-512F; register-only intrinsic.
            unsafe { _mm512_mul_pd(a, b) }
        }
        #[inline(always)]
        fn div(self, a: Self::V, b: Self::V) -> Self::V {
            // SAFETY: the token proves AVX-512F; register-only intrinsic.
            unsafe { _mm512_div_pd(a, b) }
        }
        #[inline(always)]
        fn sqrt(self, a: Self::V) -> Self::V {
            // SAFETY: the token proves AVX-512F; register-only intrinsic.
            unsafe { _mm512_sqrt_pd(a) }
        }
        #[inline(always)]
        fn select(self, mask: u8, a: Self::V, b: Self::V) -> Self::V {
            // SAFETY: the token proves AVX-512F; register-only intrinsic.
            unsafe { _mm512_mask_blend_pd(mask, b, a) }
        }
        #[inline(always)]
        fn transpose8(self, r: [Self::V; 8]) -> [Self::V; 8] {
            // SAFETY: the token proves AVX-512F; register-only intrinsics.
            unsafe {
                // pairs: t[2i] = (r[2i][0], r[2i+1][0], r[2i][2], r[2i+1][2], …), t[2i+1] the odd lanes
                let mut t = [_mm512_setzero_pd(); 8];
                for i in 0..4 {
                    t[2 * i] = _mm512_unpacklo_pd(r[2 * i], r[2 * i + 1]);
                    t[2 * i + 1] = _mm512_unpackhi_pd(r[2 * i], r[2 * i + 1]);
                }
                // quadruples of rows, then the two halves
                let lo2 = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13);
                let hi2 = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
                let mut u = [_mm512_setzero_pd(); 8];
                for (q, base) in [(0, 0), (1, 4)] {
                    for odd in 0..2 {
                        let (a, c) = (t[base + odd], t[base + 2 + odd]);
                        u[4 * q + odd] = _mm512_permutex2var_pd(a, lo2, c);
                        u[4 * q + 2 + odd] = _mm512_permutex2var_pd(a, hi2, c);
                    }
                }
                let lo4 = _mm512_setr_epi64(0, 1, 2, 3, 8, 9, 10, 11);
                let hi4 = _mm512_setr_epi64(4, 5, 6, 7, 12, 13, 14, 15);
                let mut out = [_mm512_setzero_pd(); 8];
                for c in 0..4 {
                    out[c] = _mm512_permutex2var_pd(u[c], lo4, u[4 + c]);
                    out[4 + c] = _mm512_permutex2var_pd(u[c], hi4, u[4 + c]);
                }
                out
            }
        }
    }
}

/// A computation over vectors, generic in the backend. `apply` must be `#[inline(always)]`
/// so that it compiles inside the backend's [`Lanes::run`].
pub(crate) trait Kernel {
    type Output;
    fn apply<B: Lanes>(self, b: B) -> Self::Output;
}

/// The widest backend [`dispatch`] may pick: 2 = AVX-512, 1 = AVX2, 0 = scalar.
///
/// By default AVX-512 only where its 512-bit arithmetic leaves the clock alone
/// ([`avx512_keeps_the_clock`]), else AVX2. The environment variable `RECKON_SIMD`
/// (`avx512`, `avx2` or `scalar`), read once, sets it, so that each build can be measured or
/// compared on a wider CPU; it never enables instructions the CPU lacks. Any other value is
/// reported once on stderr and ignored.
fn widest_allowed() -> u8 {
    static WIDEST: std::sync::OnceLock<u8> = std::sync::OnceLock::new();
    *WIDEST.get_or_init(|| {
        let default = if avx512_keeps_the_clock() { 2 } else { 1 };
        match std::env::var("RECKON_SIMD") {
            Err(_) => default,
            Ok(v) => match v.to_ascii_lowercase().as_str() {
                "" => default,
                "avx512" => 2,
                "avx2" => 1,
                "scalar" => 0,
                _ => {
                    eprintln!(
                        "reckon: RECKON_SIMD={v:?} is not avx512, avx2 or scalar; using the \
                         default backend"
                    );
                    default
                }
            },
        }
    })
}

/// Whether this CPU's AVX-512 is one that runs 512-bit floating point without lowering the
/// core's clock for the code around it, told by AVX512-VBMI: the Skylake-SP, Cascade Lake and
/// Cooper Lake Xeons, the AVX-512 CPUs without it, drop their clock for a while after each
/// burst of 512-bit arithmetic, and the scalar decoding and bookkeeping between the filter's
/// kernels then run slower too. On such a Xeon (2.0 GHz, 2 cores) `fuse` of the 1 h recording
/// took 2.07 s (ESKF) and 2.27 s (EKF) of CPU with AVX-512 against 1.57 s and 1.95 s with
/// AVX2, though the EKF's kernels alone are faster with AVX-512 (`reckon bench`). Ice Lake
/// and later Intel cores and AMD's Zen 4 and later have VBMI.
fn avx512_keeps_the_clock() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx512vbmi")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Runs `k` with the widest backend this CPU supports and [`widest_allowed`] allows.
#[inline]
pub(crate) fn dispatch<K: Kernel>(k: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    {
        let widest = widest_allowed();
        if widest >= 2
            && let Some(b) = Avx512::new()
        {
            return b.run(k);
        }
        if widest >= 1
            && let Some(b) = Avx2::new()
        {
            return b.run(k);
        }
    }
    Scalar.run(k)
}

/// The backend `dispatch` uses on this CPU: `"avx512"`, `"avx2"` or `"scalar"`.
pub fn backend_name() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        let widest = widest_allowed();
        if widest >= 2 && Avx512::new().is_some() {
            return "avx512";
        }
        if widest >= 1 && Avx2::new().is_some() {
            return "avx2";
        }
    }
    "scalar"
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Exercise;
    impl Kernel for Exercise {
        type Output = ();
        #[inline(always)]
        fn apply<B: Lanes>(self, b: B) {
            exercise(b)
        }
    }

    fn arr<B: Lanes>(b: B, v: B::V) -> [f64; 8] {
        let mut out = [0.0; 8];
        b.store(v, &mut out);
        out
    }

    fn exercise<B: Lanes>(b: B) {
        let s: Vec<f64> = (0..16).map(|i| i as f64 + 0.5).collect();
        let v = b.load(&s);
        assert_eq!(arr(b, v), [0.5, 1.5, 2.5, 3.5, 4.5, 5.5, 6.5, 7.5]);
        let w = b.load(&s[8..16]);
        let two = b.splat(2.0);
        assert_eq!(arr(b, b.mul_add(two, v, w))[0], 9.5);
        assert_eq!(arr(b, b.neg_mul_add(two, v, w))[7], 0.5);
        assert_eq!(arr(b, b.mul(two, v))[3], 7.0);
        assert_eq!(arr(b, b.div(v, two))[5], 2.75);
        let squares = b.load(&[0.0, 1.0, 4.0, 9.0, 2.25, 0.25, 1e-300, 2.0]);
        let roots = arr(b, b.sqrt(squares));
        assert_eq!(&roots[..6], &[0.0, 1.0, 2.0, 3.0, 1.5, 0.5]);
        assert_eq!(roots[6].to_bits(), 1e-300f64.sqrt().to_bits());
        assert_eq!(roots[7].to_bits(), 2.0f64.sqrt().to_bits());
        assert_eq!(
            arr(b, b.select(0b1000_0101, v, w)),
            [0.5, 9.5, 2.5, 11.5, 12.5, 13.5, 14.5, 7.5]
        );
        let mut out = [9.0; 8];
        b.store(v, &mut out);
        assert_eq!(out, [0.5, 1.5, 2.5, 3.5, 4.5, 5.5, 6.5, 7.5]);
        // transpose: entry (r, c) = 10·r + c
        let rows: Vec<[f64; 8]> = (0..8)
            .map(|r| core::array::from_fn(|c| (10 * r + c) as f64))
            .collect();
        let mut vs = [b.splat(0.0); 8];
        for r in 0..8 {
            vs[r] = b.load(&rows[r]);
        }
        let t = b.transpose8(vs);
        for c in 0..8 {
            let expect: [f64; 8] = core::array::from_fn(|r| (10 * r + c) as f64);
            assert_eq!(arr(b, t[c]), expect);
        }
    }

    #[test]
    fn every_backend_loads_stores_and_multiplies() {
        Scalar.run(Exercise);
        #[cfg(target_arch = "x86_64")]
        {
            if let Some(b) = Avx2::new() {
                b.run(Exercise);
            }
            if let Some(b) = Avx512::new() {
                b.run(Exercise);
            }
        }
    }
}
