//! Four `f64` lanes in one AVX register ([`Avx4`], x86-64 only): the lane type of the sigma-point
//! code inside functions compiled for AVX2 (see [`crate::math::lanes`]).
//!
//! [`crate::math::lanes::F64x4`] leaves the packing to the compiler's vectoriser, which splits
//! long lane chains (the strapdown step of a SINS sigma point) into scalar and 128-bit pieces.
//! [`Avx4`] performs every operation as one 256-bit instruction. Each is the IEEE operation of
//! `f64` applied lane by lane (add, subtract, multiply, divide, sign flip, an ordered
//! less-than), so a lane's result is bitwise the `f64` (and the [`F64x4`] portable) result of
//! the same generic code; `avx_lanes_equal_scalar_bitwise` checks it.
//!
//! **Only inside AVX2 code.** The operations call AVX intrinsics; they are `#[inline(always)]`
//! so that they are compiled into their caller, which must be a function with
//! `#[target_feature(enable = "avx2")]` entered after `is_x86_feature_detected!("avx2")`
//! (the dispatch of [`crate::math::lanes::wide_dispatch`]). The type is crate-private for
//! that reason.
//!
//! [`F64x4`]: crate::math::lanes::F64x4

use std::arch::x86_64::{
    __m256d, _mm256_add_pd, _mm256_blendv_pd, _mm256_cmp_pd, _mm256_div_pd, _mm256_movemask_pd,
    _mm256_mul_pd, _mm256_set1_pd, _mm256_storeu_pd, _mm256_sub_pd, _mm256_xor_pd, _CMP_LT_OQ,
};
use std::ops::{Add, Div, Mul, Neg, Sub};

use super::lanes::Real;
use super::quat::{quat_exp_series, quat_log_series, QuatMaps};

/// Four `f64` lanes in one 256-bit register (only in AVX2 code, see the module docs).
#[derive(Debug, Clone, Copy)]
#[repr(transparent)]
pub(crate) struct Avx4(__m256d);

impl Avx4 {
    /// Lanes `[a, b, c, d]`.
    #[inline(always)]
    pub(crate) fn new(v: [f64; 4]) -> Self {
        // SAFETY: reached only from AVX2 code (module docs); an unaligned load of 4 f64.
        Avx4(unsafe { std::arch::x86_64::_mm256_loadu_pd(v.as_ptr()) })
    }

    /// The four lanes.
    #[inline(always)]
    pub(crate) fn lanes(self) -> [f64; 4] {
        let mut out = [0.0f64; 4];
        // SAFETY: as in `new`; an unaligned store of 4 f64.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), self.0) };
        out
    }
}

macro_rules! avx_op {
    ($tr:ident, $f:ident, $intr:ident) => {
        impl $tr for Avx4 {
            type Output = Avx4;
            #[inline(always)]
            fn $f(self, o: Avx4) -> Avx4 {
                // SAFETY: reached only from AVX2 code (module docs).
                Avx4(unsafe { $intr(self.0, o.0) })
            }
        }
    };
}
avx_op!(Add, add, _mm256_add_pd);
avx_op!(Sub, sub, _mm256_sub_pd);
avx_op!(Mul, mul, _mm256_mul_pd);
avx_op!(Div, div, _mm256_div_pd);

impl Neg for Avx4 {
    type Output = Avx4;
    #[inline(always)]
    fn neg(self) -> Avx4 {
        // the sign flip of IEEE negation (`-x` of f64)
        // SAFETY: reached only from AVX2 code (module docs).
        Avx4(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
    }
}

impl Real for Avx4 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        // SAFETY: reached only from AVX2 code (module docs).
        Avx4(unsafe { _mm256_set1_pd(v) })
    }
    #[inline(always)]
    fn all_lt(a: Self, b: Self) -> bool {
        // ordered, non-signalling a < b (false for NaN, as f64's `<`) in every lane
        // SAFETY: reached only from AVX2 code (module docs).
        unsafe { _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(a.0, b.0)) == 0b1111 }
    }
    #[inline(always)]
    fn neg_where_negative(s: Self, x: Self) -> Self {
        // -x where s < 0 (ordered: not for NaN), x elsewhere, as the f64 version
        // SAFETY: reached only from AVX2 code (module docs).
        unsafe {
            let neg = _mm256_cmp_pd::<_CMP_LT_OQ>(s.0, _mm256_set1_pd(0.0));
            Avx4(_mm256_blendv_pd(x.0, (-x).0, neg))
        }
    }
}

impl QuatMaps for Avx4 {
    #[inline(always)]
    fn exp_map(v: &[Avx4; 3]) -> Option<[Avx4; 4]> {
        quat_exp_series(v)
    }
    #[inline(always)]
    fn log_map(q: &[Avx4; 4]) -> Option<[Avx4; 3]> {
        quat_log_series(q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::lanes::{quat_conj_mul, quat_mul, quat_to_matrix, F64x4};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// exp, the third row of its rotation matrix and log(e^* e e), lane by lane
    type ExpLog = ([[f64; 4]; 4], [[f64; 4]; 3], [[f64; 4]; 3]);

    #[target_feature(enable = "avx2")]
    fn exp_log_avx(v: [[f64; 4]; 3]) -> Option<ExpLog> {
        let a = v.map(Avx4::new);
        let e = quat_exp_series(&a)?;
        let m = quat_to_matrix(&e);
        let l = quat_log_series(&quat_conj_mul(&e, &quat_mul(&e, &e)))?;
        Some((
            e.map(Avx4::lanes),
            m[2].map(Avx4::lanes),
            l.map(Avx4::lanes),
        ))
    }

    #[test]
    fn avx_lanes_equal_scalar_bitwise() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..1000 {
            let v: [[f64; 4]; 3] =
                std::array::from_fn(|_| std::array::from_fn(|_| rng.random_range(-0.3..0.3)));
            // SAFETY: AVX2 checked above
            let got = unsafe { exp_log_avx(v) };
            let p = v.map(F64x4);
            let want = quat_exp_series(&p).and_then(|e| {
                let m = quat_to_matrix(&e);
                let l = quat_log_series(&quat_conj_mul(&e, &quat_mul(&e, &e)))?;
                Some((e.map(|x| x.0), m[2].map(|x| x.0), l.map(|x| x.0)))
            });
            assert_eq!(
                got.map(|g| g.0.map(|a| a.map(f64::to_bits))),
                want.map(|g| g.0.map(|a| a.map(f64::to_bits)))
            );
            assert_eq!(
                got.map(|g| g.1.map(|a| a.map(f64::to_bits))),
                want.map(|g| g.1.map(|a| a.map(f64::to_bits)))
            );
            assert_eq!(
                got.map(|g| g.2.map(|a| a.map(f64::to_bits))),
                want.map(|g| g.2.map(|a| a.map(f64::to_bits)))
            );
        }
    }
}
