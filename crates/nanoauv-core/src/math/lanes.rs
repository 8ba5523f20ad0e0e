//! Lane-generic scalar arithmetic: the same code evaluates one value (`f64`) or four
//! independent values side by side ([`F64x4`], one per SIMD lane), used to propagate four
//! sigma points at once.
//!
//! Every operation of [`F64x4`] is the IEEE operation of `f64` applied lane by lane (no
//! reassociation, no fused multiply-add: Rust never contracts `a * b + c`), so a lane's result
//! is bitwise the `f64` result of the same generic code, whichever lanes it shares a batch
//! with; `lanes_equal_scalar_bitwise` checks it. Branches that depend on the data (the series
//! ranges of the quaternion exponential and logarithm) are decided for all lanes together:
//! [`Real::all_lt`] is true only if every lane satisfies the condition, otherwise the caller
//! falls back to one lane at a time.
//!
//! Quaternions are `[w, x, y, z]` arrays (Hamilton convention, as nalgebra); their exponential
//! and logarithm series are in [`crate::math::quat`].

use std::ops::{Add, Div, Mul, Neg, Sub};

use nalgebra::SVector;

/// Defines `$name`, which runs `$generic` compiled for AVX2 where the CPU has it (checked at
/// run time, a cached atomic load) and the portable build otherwise.
///
/// The AVX2 build performs the same IEEE multiplications and additions in the same order, only
/// in wider registers (Rust never contracts `a * b + c` into a fused multiply-add), so the
/// results are bitwise identical whichever build runs (`wide_kernels_are_bitwise_portable` in
/// `math/linalg.rs` and `batched_sigma_points_equal_single_points_bitwise` in
/// `nav/hmm/tests.rs` check it). An AVX-512 build was measured too: faster in isolation, but 8 % slower in the closed
/// loop (`profile_run hmm`), where the scalar code between the kernels lets the 512-bit units
/// power down and every call pays their wake-up.
macro_rules! wide_dispatch {
    ($(#[$m:meta])* $vis:vis fn $name:ident $(<const $g:ident: usize>)?
        ($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty = $generic:ident;) => {
        $(#[$m])*
        #[inline]
        $vis fn $name $(<const $g: usize>)? ($($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                #[allow(clippy::too_many_arguments)]
                fn wide256 $(<const $g: usize>)? ($($arg: $ty),*) -> $ret {
                    $generic $(::<$g>)? ($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU supports AVX2, checked just above.
                    return unsafe { wide256 $(::<$g>)? ($($arg),*) };
                }
            }
            $generic $(::<$g>)? ($($arg),*)
        }
    };
}
pub(crate) use wide_dispatch;

/// A scalar type that is either one `f64` or several independent `f64` lanes.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// Every lane set to `v`.
    fn splat(v: f64) -> Self;
    /// True if `a < b` in every lane.
    fn all_lt(a: Self, b: Self) -> bool;
    /// `x` where `s >= 0` (or NaN), `-x` where `s < 0`, lane by lane.
    fn neg_where_negative(s: Self, x: Self) -> Self;
}

impl Real for f64 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn all_lt(a: Self, b: Self) -> bool {
        a < b
    }
    #[inline(always)]
    fn neg_where_negative(s: Self, x: Self) -> Self {
        if s < 0.0 {
            -x
        } else {
            x
        }
    }
}

/// Four `f64` lanes.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(transparent)]
pub struct F64x4(pub [f64; 4]);

impl F64x4 {
    /// Lane `i`.
    #[inline(always)]
    pub fn lane(self, i: usize) -> f64 {
        self.0[i]
    }
}

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F64x4 {
            type Output = F64x4;
            #[inline(always)]
            fn $f(self, o: F64x4) -> F64x4 {
                let (a, b) = (self.0, o.0);
                F64x4([a[0] $op b[0], a[1] $op b[1], a[2] $op b[2], a[3] $op b[3]])
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);
lanewise!(Div, div, /);

impl Neg for F64x4 {
    type Output = F64x4;
    #[inline(always)]
    fn neg(self) -> F64x4 {
        let a = self.0;
        F64x4([-a[0], -a[1], -a[2], -a[3]])
    }
}

impl Real for F64x4 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        F64x4([v; 4])
    }
    #[inline(always)]
    fn all_lt(a: Self, b: Self) -> bool {
        (a.0[0] < b.0[0]) & (a.0[1] < b.0[1]) & (a.0[2] < b.0[2]) & (a.0[3] < b.0[3])
    }
    #[inline(always)]
    fn neg_where_negative(s: Self, x: Self) -> Self {
        let (a, b) = (s.0, x.0);
        let f = |s: f64, v: f64| if s < 0.0 { -v } else { v };
        F64x4([f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2]), f(a[3], b[3])])
    }
}

/// `a x b`.
#[inline(always)]
pub fn cross<T: Real>(a: &[T; 3], b: &[T; 3]) -> [T; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Hamilton product `a (x) b` of `[w, x, y, z]` quaternions.
#[inline(always)]
pub fn quat_mul<T: Real>(a: &[T; 4], b: &[T; 4]) -> [T; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// `a^* (x) b` (conjugate of `a` times `b`; `a^-1 (x) b` for a unit quaternion `a`).
#[inline(always)]
pub fn quat_conj_mul<T: Real>(a: &[T; 4], b: &[T; 4]) -> [T; 4] {
    quat_mul(&[a[0], -a[1], -a[2], -a[3]], b)
}

/// Rotation matrix `C(q)` (rows) of a unit quaternion: `C v = q (x) [0, v] (x) q^*`.
#[inline(always)]
pub fn quat_to_matrix<T: Real>(q: &[T; 4]) -> [[T; 3]; 3] {
    let [w, x, y, z] = *q;
    let two = T::splat(2.0);
    let (ww, xx, yy, zz) = (w * w, x * x, y * y, z * z);
    [
        [
            ww + xx - yy - zz,
            two * (x * y - w * z),
            two * (x * z + w * y),
        ],
        [
            two * (x * y + w * z),
            ww - xx + yy - zz,
            two * (y * z - w * x),
        ],
        [
            two * (x * z - w * y),
            two * (y * z + w * x),
            ww - xx - yy + zz,
        ],
    ]
}

/// Lane `i` of an array of [`F64x4`].
#[inline(always)]
pub fn lane_of<const K: usize>(a: &[F64x4; K], i: usize) -> [f64; K] {
    std::array::from_fn(|k| a[k].0[i])
}

/// Pack four `f64` arrays into one array of [`F64x4`].
#[inline(always)]
pub fn pack<const K: usize>(l: [&[f64; K]; 4]) -> [F64x4; K] {
    std::array::from_fn(|k| F64x4([l[0][k], l[1][k], l[2][k], l[3][k]]))
}

/// Evaluate a lane function on `points` four at a time and write one result per point to `out`:
/// `lanes` takes four points packed by `pack` (one lane each) and returns their results (`None`
/// when a lane is outside a series range), `unpack` gives a result's four lanes; `one` evaluates
/// a single point. A batch that `lanes` refuses, and the last partial batch, go one point at a
/// time, so with `lanes` and `one` the same generic code every result is bitwise the single-point
/// one, whatever its batch. (The transpose back is written without a loop over the lanes: such a
/// loop lets the compiler sink the whole lane computation into it, one lane at a time.)
#[inline(always)]
pub(crate) fn by_fours<L: Copy, const D: usize>(
    points: &[SVector<f64, D>],
    out: &mut [SVector<f64, D>],
    pack: impl Fn([f64; 4]) -> L,
    unpack: impl Fn(L) -> [f64; 4],
    lanes: impl Fn(&[L; D]) -> Option<[L; D]>,
    one: impl Fn(&[f64; D]) -> [f64; D],
) {
    for (pts, outs) in points.chunks(4).zip(out.chunks_mut(4)) {
        if let ([c0, c1, c2, c3], [o0, o1, o2, o3]) = (pts, &mut *outs) {
            let c: [L; D] = std::array::from_fn(|k| pack([c0[k], c1[k], c2[k], c3[k]]));
            if let Some(d) = lanes(&c) {
                let mut t = [[0.0f64; D]; 4];
                for (k, v) in d.into_iter().enumerate() {
                    let [a, b, c, e] = unpack(v);
                    t[0][k] = a;
                    t[1][k] = b;
                    t[2][k] = c;
                    t[3][k] = e;
                }
                *o0 = SVector::from(t[0]);
                *o1 = SVector::from(t[1]);
                *o2 = SVector::from(t[2]);
                *o3 = SVector::from(t[3]);
                continue;
            }
        }
        for (c, o) in pts.iter().zip(outs.iter_mut()) {
            *o = SVector::from(one(&std::array::from_fn(|k| c[k])));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::quat::{quat_exp_series, quat_log_series};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn lanes_equal_scalar_bitwise() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..1000 {
            let vs: [[f64; 3]; 4] =
                std::array::from_fn(|_| std::array::from_fn(|_| rng.random_range(-0.16..0.16)));
            let packed = pack([&vs[0], &vs[1], &vs[2], &vs[3]]);
            let e4 = quat_exp_series(&packed).unwrap();
            let m4 = quat_to_matrix(&e4);
            let l4 = quat_log_series(&quat_conj_mul(&e4, &quat_mul(&e4, &e4))).unwrap();
            for (i, v) in vs.iter().enumerate() {
                let e1 = quat_exp_series(v).unwrap();
                assert_eq!(lane_of(&e4, i), e1);
                let m1 = quat_to_matrix(&e1);
                for r in 0..3 {
                    assert_eq!(lane_of(&m4[r], i), m1[r]);
                }
                let l1 = quat_log_series(&quat_conj_mul(&e1, &quat_mul(&e1, &e1))).unwrap();
                assert_eq!(lane_of(&l4, i), l1);
                // log(exp(v)) = v to rounding
                for k in 0..3 {
                    assert!((l1[k] - v[k]).abs() < 1e-15);
                }
            }
        }
        // one lane out of the series range refuses the whole batch
        let v = [
            [0.1, 0.0, 0.0],
            [0.1, 0.0, 0.0],
            [0.1, 0.0, 0.0],
            [0.6, 0.0, 0.0],
        ];
        assert!(quat_exp_series(&pack([&v[0], &v[1], &v[2], &v[3]])).is_none());
        // the double cover: q and -q give the same rotation vector
        let q = quat_exp_series(&[0.1, -0.2, 0.05]).unwrap();
        let mq = [-q[0], -q[1], -q[2], -q[3]];
        assert_eq!(quat_log_series(&q), quat_log_series(&mq));
    }

    #[test]
    fn quaternion_helpers_match_nalgebra() {
        use crate::math::Quat;
        use nalgebra::{Quaternion, Vector3};
        let a = Quat::from_scaled_axis(Vector3::new(0.3, -0.1, 0.7));
        let b = Quat::from_scaled_axis(Vector3::new(-0.2, 0.4, 0.1));
        let arr = |q: &Quat| [q.w, q.i, q.j, q.k];
        let p = quat_mul(&arr(&a), &arr(&b));
        let want = a * b;
        for (x, y) in p.iter().zip(arr(&want)) {
            assert!((x - y).abs() < 1e-15);
        }
        let c = quat_conj_mul(&arr(&a), &arr(&b));
        let want = a.inverse() * b;
        for (x, y) in c.iter().zip(arr(&want)) {
            assert!((x - y).abs() < 1e-15);
        }
        let m = quat_to_matrix(&arr(&a));
        let want = a.to_rotation_matrix().into_inner();
        for r in 0..3 {
            for k in 0..3 {
                assert!((m[r][k] - want[(r, k)]).abs() < 1e-15);
            }
        }
        let _ = Quaternion::<f64>::identity();
    }
}
