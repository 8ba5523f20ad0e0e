//! Fixed-size dense kernels of the unscented Kalman filter (`nav/ukf`): the scaled lower
//! Cholesky factorisation, triangular solves, the symmetric rank-k updates ("syrk") of the
//! covariance sums, and the helpers that keep a covariance exactly symmetric.
//!
//! Conventions: matrices are nalgebra column-major `SMatrix`; a symmetric matrix is read from
//! its lower triangle only (LAPACK's `uplo = 'L'`) and the kernels that build one write the lower
//! triangle, which [`mirror_lower`] then copies onto the upper one. Everything is on the stack
//! (no allocation). The kernels marked "`wide_dispatch!`" run their AVX2 build where the CPU has
//! it: the same IEEE operations in the same order, so bitwise the same results as the portable
//! build (`wide_kernels_are_bitwise_portable`).

use nalgebra::{SMatrix, SVector};

use super::lanes::wide_dispatch;

mod syrk;
pub use syrk::{syrk_lower, syrk_lower_pair};
pub(crate) use syrk::{syrk_lower_every_other, syrk_lower_pairs, TILE_MAX};

/// Calls `$generic::<$M, $N>(args)` compiled for AVX2 where the CPU has it (checked at run time)
/// and the portable build otherwise: [`wide_dispatch`] for kernels with two const parameters
/// (the same IEEE operations in the same order, so bitwise the same results).
macro_rules! wide_call {
    ($generic:ident::<$M:ident, $N:ident>($($arg:ident),*) -> $ret:ty; $($a:ident: $ty:ty),*) => {{
        #[cfg(target_arch = "x86_64")]
        {
            #[target_feature(enable = "avx2")]
            fn wide256<const $M: usize, const $N: usize>($($a: $ty),*) -> $ret {
                $generic::<$M, $N>($($a),*)
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, checked just above.
                return unsafe { wide256::<$M, $N>($($arg),*) };
            }
        }
        $generic::<$M, $N>($($arg),*)
    }};
}

/// True if every entry is finite. Branch-free over the contiguous storage, in 64-bit integer
/// operations that vectorise on every x86-64 build (SSE2): an `f64` is infinite or NaN exactly
/// when all its exponent bits are set, i.e. when adding one to the exponent field carries into
/// the sign bit, `((bits & EXP) + 2^52) >= 2^63`.
#[inline]
pub fn all_finite<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> bool {
    const EXP: u64 = 0x7ff0_0000_0000_0000;
    const EXP_ONE: u64 = 1 << 52;
    let carry = |v: &f64| (v.to_bits() & EXP) + EXP_ONE;
    let mut acc = [0u64; 4];
    let s = m.as_slice();
    let mut chunks = s.chunks_exact(4);
    for c in &mut chunks {
        for k in 0..4 {
            acc[k] |= carry(&c[k]);
        }
    }
    let mut any = (acc[0] | acc[1]) | (acc[2] | acc[3]);
    for v in chunks.remainder() {
        any |= carry(v);
    }
    any >> 63 == 0
}

/// Replace both off-diagonal triangles by their mean, `(P + P^T) / 2` entry by entry.
#[inline]
pub fn symmetrise<const N: usize>(p: &mut SMatrix<f64, N, N>) {
    for i in 0..N {
        for j in (i + 1)..N {
            let v = 0.5 * (p[(i, j)] + p[(j, i)]);
            p[(i, j)] = v;
            p[(j, i)] = v;
        }
    }
}

/// Copy the lower triangle onto the upper one.
#[inline]
pub fn mirror_lower<const N: usize>(p: &mut SMatrix<f64, N, N>) {
    for j in 0..N {
        for i in (j + 1)..N {
            p[(j, i)] = p[(i, j)];
        }
    }
}

/// Column `j` as an owned vector (plain slice copy; nalgebra's view-to-owned conversion goes
/// through an element iterator).
#[inline]
pub fn column<const N: usize>(m: &SMatrix<f64, N, N>, j: usize) -> SVector<f64, N> {
    let mut c = SVector::<f64, N>::zeros();
    c.as_mut_slice()
        .copy_from_slice(&m.as_slice()[j * N..(j + 1) * N]);
    c
}

/// Lower Cholesky factor `L` of `s P` (so `L L^T = s P`) for a symmetric `P`, computed from its
/// lower triangle only (LAPACK's `uplo = 'L'`), or `None` if that matrix is not positive
/// definite. See [`chol_lower_scaled_into`].
#[inline]
pub fn chol_lower_scaled<const N: usize>(
    p: &SMatrix<f64, N, N>,
    s: f64,
) -> Option<SMatrix<f64, N, N>> {
    chol_lower_scaled_cols(p, s, N)
}

/// The first `ncols` columns of the lower Cholesky factor of `s P` (the others zero), or
/// `None`: [`chol_lower_scaled_into`] into a new matrix.
#[inline]
pub fn chol_lower_scaled_cols<const N: usize>(
    p: &SMatrix<f64, N, N>,
    s: f64,
    ncols: usize,
) -> Option<SMatrix<f64, N, N>> {
    let mut out = SMatrix::<f64, N, N>::zeros();
    chol_lower_scaled_into(p, s, ncols, &mut out).then_some(out)
}

wide_dispatch! {
    /// Writes into `out` the first `ncols` columns of the lower Cholesky factor `L` of `s P`
    /// for a symmetric `P` (the result depends on its lower triangle only; the entries above
    /// the diagonal and the remaining columns are set to zero) and returns true, or returns
    /// false (`out` then unspecified) if the leading `ncols x ncols` block is not positive
    /// definite (for `ncols = N`: if the matrix is not positive definite). The first `ncols`
    /// columns of `L` depend only on the first `ncols` columns of `P` and are bitwise the same
    /// as those of the full factorisation. (An output parameter: returning the factor by value
    /// through an `Option` costs a copy of the whole matrix.)
    ///
    /// Left-looking column loop (whole fixed-length column updates, which unroll and vectorise)
    /// in the square-root-free `L D L^T` arrangement: with `c_k = L_k sqrt(d_k)` the unscaled
    /// column `k` and `t_k = c_k / d_k`, column `j` is `c_j = a_j - sum_{k<j} c_k t_k[j]`, so the
    /// elimination chain from one column to the next holds one division (`1 / d_j`) and no square
    /// root; the square roots `L_j = c_j / sqrt(d_j)` are taken at the end, off that chain.
    pub fn chol_lower_scaled_into<const N: usize>(p: &SMatrix<f64, N, N>, s: f64, ncols: usize, out: &mut SMatrix<f64, N, N>)
        -> bool = chol_lower_scaled_into_generic;
}

/// Portable kernel of [`chol_lower_scaled_into`]. The unscaled columns `c_k` are kept in
/// `out` itself (no local matrix to zero-fill) and `t_k[j] = c_k[j] / d_k` is formed where it is
/// used, as `c_k[j] * (1 / d_k)`.
#[inline(always)]
fn chol_lower_scaled_into_generic<const N: usize>(
    p: &SMatrix<f64, N, N>,
    s: f64,
    ncols: usize,
    out: &mut SMatrix<f64, N, N>,
) -> bool {
    let ncols = ncols.min(N);
    let c = &mut out.data.0;
    let mut piv = [0.0f64; N];
    let mut inv_d = [0.0f64; N];
    for j in 0..ncols {
        let mut col = [0.0f64; N];
        for (i, v) in col.iter_mut().enumerate() {
            *v = p[(i, j)] * s;
        }
        for (ck, inv_dk) in c.iter().zip(&inv_d).take(j) {
            let tkj = ck[j] * inv_dk;
            for i in 0..N {
                col[i] -= ck[i] * tkj;
            }
        }
        let d = col[j];
        #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN is not positive definite either
        if !(d > 0.0) {
            return false;
        }
        piv[j] = d;
        inv_d[j] = 1.0 / d;
        c[j] = col;
    }
    // L_j = c_j / sqrt(d_j) below the diagonal, in place; zeros above it and past `ncols`
    for (j, o) in c.iter_mut().enumerate() {
        if j < ncols {
            let ljj = piv[j].sqrt();
            let inv = 1.0 / ljj;
            for (i, v) in o.iter_mut().enumerate() {
                *v = if i > j { *v * inv } else { 0.0 };
            }
            o[j] = ljj;
        } else {
            *o = [0.0; N];
        }
    }
    true
}

/// `B S^-1` (`= (S^-1 B^T)^T`) for `S = L L^T` (`L` lower triangular `M x M` with positive
/// diagonal, from [`chol_lower_scaled`]) and `B` given as `N x M`: forward then back
/// substitution on whole columns, the `N` right-hand sides at once (vectorised): column `i` of
/// `Y = B L^-T` is `(b_i - sum_{k<i} l_ik y_k) / l_ii`, column `i` of `X = Y L^-1` is
/// `(y_i - sum_{k>i} l_ki x_k) / l_ii` (`i` descending), the sums in increasing `k` and the
/// divisions as multiplications by `1 / l_ii`. Runs its AVX2 build where the CPU has it.
#[inline]
pub fn chol_solve_right<const M: usize, const N: usize>(
    l: &SMatrix<f64, M, M>,
    b: &SMatrix<f64, N, M>,
) -> SMatrix<f64, N, M> {
    wide_call!(chol_solve_right_generic::<M, N>(l, b) -> SMatrix<f64, N, M>;
        l: &SMatrix<f64, M, M>, b: &SMatrix<f64, N, M>)
}

/// Portable kernel of [`chol_solve_right`].
#[inline(always)]
fn chol_solve_right_generic<const M: usize, const N: usize>(
    l: &SMatrix<f64, M, M>,
    b: &SMatrix<f64, N, M>,
) -> SMatrix<f64, N, M> {
    let mut inv_d = [0.0f64; M];
    for (i, d) in inv_d.iter_mut().enumerate() {
        *d = 1.0 / l[(i, i)];
    }
    let mut x = *b;
    let cols = &mut x.data.0;
    for i in 0..M {
        let (done, rest) = cols.split_at_mut(i);
        let ci = &mut rest[0];
        for (k, ck) in done.iter().enumerate() {
            let lik = l[(i, k)];
            for c in 0..N {
                ci[c] -= lik * ck[c];
            }
        }
        for v in ci.iter_mut() {
            *v *= inv_d[i];
        }
    }
    for i in (0..M).rev() {
        let (head, tail) = cols.split_at_mut(i + 1);
        let ci = &mut head[i];
        for (k, ck) in tail.iter().enumerate() {
            let lki = l[(i + 1 + k, i)];
            for c in 0..N {
                ci[c] -= lki * ck[c];
            }
        }
        for v in ci.iter_mut() {
            *v *= inv_d[i];
        }
    }
    x
}

/// `L^-T D` for a lower-triangular `L` (positive diagonal): back substitution with the
/// upper-triangular `L^T`, column by column of `D`.
#[inline]
pub fn back_substitute_lt<const B: usize, const M: usize>(
    l: &SMatrix<f64, B, B>,
    d: &SMatrix<f64, B, M>,
) -> SMatrix<f64, B, M> {
    let mut t = *d;
    for m in 0..M {
        for i in (0..B).rev() {
            let mut v = t[(i, m)];
            for k in (i + 1)..B {
                v -= l[(k, i)] * t[(k, m)];
            }
            t[(i, m)] = v / l[(i, i)];
        }
    }
    t
}

/// `P -= A K^T` for `A` and `K` (both `N x M`), by whole columns (vectorised): column `j` of
/// `A K^T` is accumulated as `sum_m A[:, m] K[j, m]` (from zero, in increasing `m`) and then
/// subtracted. Runs its AVX2 build where the CPU has it.
#[inline]
pub fn sub_product_nt<const N: usize, const M: usize>(
    p: &mut SMatrix<f64, N, N>,
    a: &SMatrix<f64, N, M>,
    k: &SMatrix<f64, N, M>,
) {
    wide_call!(sub_product_nt_generic::<N, M>(p, a, k) -> ();
        p: &mut SMatrix<f64, N, N>, a: &SMatrix<f64, N, M>, k: &SMatrix<f64, N, M>)
}

/// Portable kernel of [`sub_product_nt`].
#[inline(always)]
fn sub_product_nt_generic<const N: usize, const M: usize>(
    p: &mut SMatrix<f64, N, N>,
    a: &SMatrix<f64, N, M>,
    k: &SMatrix<f64, N, M>,
) {
    let (ps, xs) = (p.as_mut_slice(), a.as_slice());
    for j in 0..N {
        let mut col = [0.0f64; N];
        for m in 0..M {
            let kjm = k[(j, m)];
            let xm = &xs[m * N..(m + 1) * N];
            for i in 0..N {
                col[i] += xm[i] * kjm;
            }
        }
        let pj = &mut ps[j * N..(j + 1) * N];
        for i in 0..N {
            pj[i] -= col[i];
        }
    }
}

wide_dispatch! {
    /// `P = w P + d (c d)^T + Q` entry by entry, `P[i, j] = (P[i, j] w + d[i] (d[j] c)) + Q[i, j]`,
    /// by whole columns (vectorised; the upper triangle is computed from whatever it holds, for
    /// [`mirror_lower`] to overwrite): the widest build of [`scale_add_outer_generic`] the CPU
    /// runs (bitwise the same results).
    pub fn scale_add_outer<const N: usize>(p: &mut SMatrix<f64, N, N>, w: f64, d: &SVector<f64, N>, c: f64, q: &SMatrix<f64, N, N>) -> ()
        = scale_add_outer_generic;
}

/// Portable kernel of [`scale_add_outer`].
#[inline(always)]
fn scale_add_outer_generic<const N: usize>(
    p: &mut SMatrix<f64, N, N>,
    w: f64,
    d: &SVector<f64, N>,
    c: f64,
    q: &SMatrix<f64, N, N>,
) {
    let d: &[f64; N] = &d.data.0[0];
    for ((pj, qj), dj) in p.data.0.iter_mut().zip(&q.data.0).zip(d) {
        let dj = dj * c;
        for i in 0..N {
            pj[i] = pj[i] * w + d[i] * dj + qj[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::syrk::{
        syrk_lower_every_other_generic, syrk_lower_padded, syrk_lower_padded_generic,
        syrk_lower_pairs_generic,
    };
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;

    /// Reference: `S^-1 B^T` for `S = L L^T` (`L` lower triangular with positive diagonal, from
    /// [`chol_lower_scaled`]) and `B` given as `N x M`: forward then back substitution per column of
    /// `B^T`, on stack arrays.
    fn chol_solve_transpose<const M: usize, const N: usize>(
        l: &SMatrix<f64, M, M>,
        b: &SMatrix<f64, N, M>,
    ) -> SMatrix<f64, M, N> {
        let mut inv_d = [0.0f64; M];
        for (i, d) in inv_d.iter_mut().enumerate() {
            *d = 1.0 / l[(i, i)];
        }
        let mut out = SMatrix::<f64, M, N>::zeros();
        for c in 0..N {
            let mut y = [0.0f64; M];
            for i in 0..M {
                let mut v = b[(c, i)];
                for k in 0..i {
                    v -= l[(i, k)] * y[k];
                }
                y[i] = v * inv_d[i];
            }
            for i in (0..M).rev() {
                let mut v = y[i];
                for k in (i + 1)..M {
                    v -= l[(k, i)] * y[k];
                }
                y[i] = v * inv_d[i];
            }
            for i in 0..M {
                out[(i, c)] = y[i];
            }
        }
        out
    }

    /// Reference: `P -= A B` for `A` (`N x M`) and `B` (`M x N`), column `j` of `A B`
    /// accumulated as `sum_m A[:, m] B[m, j]` and then subtracted.
    fn sub_product_reference<const N: usize, const M: usize>(
        p: &mut SMatrix<f64, N, N>,
        a: &SMatrix<f64, N, M>,
        b: &SMatrix<f64, M, N>,
    ) {
        for j in 0..N {
            let mut col = [0.0f64; N];
            for m in 0..M {
                for i in 0..N {
                    col[i] += a[(i, m)] * b[(m, j)];
                }
            }
            for i in 0..N {
                p[(i, j)] -= col[i];
            }
        }
    }

    fn randn(rng: &mut ChaCha8Rng) -> f64 {
        rng.sample(StandardNormal)
    }

    /// A random symmetric positive definite N x N matrix.
    fn random_spd<const N: usize>(rng: &mut ChaCha8Rng) -> SMatrix<f64, N, N> {
        let a = SMatrix::<f64, N, N>::from_fn(|_, _| randn(rng));
        a * a.transpose() * 0.1 + SMatrix::<f64, N, N>::identity() * 0.05
    }

    #[test]
    fn wide_kernels_are_bitwise_portable() {
        // the run-time selected (AVX2 where available) builds equal the portable builds bitwise
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..50 {
            let p = random_spd::<14>(&mut rng);
            for ncols in [3, 9, 14] {
                let a = chol_lower_scaled_cols(&p, 2.5, ncols).unwrap();
                let mut b = SMatrix::<f64, 14, 14>::from_element(f64::NAN);
                assert!(chol_lower_scaled_into_generic(&p, 2.5, ncols, &mut b));
                assert_eq!(a.as_slice(), b.as_slice());
            }
            let l = chol_lower_scaled(&p, 1.0).unwrap();
            assert!((l * l.transpose() - p).norm() < 1e-12 * p.norm());
            let mut cols = [[0.0f64; TILE_MAX]; 22];
            for c in cols.iter_mut() {
                for v in c.iter_mut().take(14) {
                    *v = randn(&mut rng);
                }
            }
            let (mut a, mut b) = (
                SMatrix::<f64, 14, 14>::zeros(),
                SMatrix::<f64, 14, 14>::zeros(),
            );
            syrk_lower_padded(&mut a, &cols);
            syrk_lower_padded_generic(&mut b, &cols);
            assert_eq!(a.as_slice(), b.as_slice());
            let x = SMatrix::<f64, 14, 3>::from_fn(|_, _| randn(&mut rng));
            let k = SMatrix::<f64, 14, 3>::from_fn(|_, _| randn(&mut rng));
            let (mut c, mut d, mut e) = (p, p, p);
            sub_product_nt(&mut c, &x, &k);
            sub_product_nt_generic(&mut d, &x, &k);
            assert_eq!(c.as_slice(), d.as_slice());
            // (and it is P - X K^T)
            sub_product_reference(&mut e, &x, &k.transpose());
            assert_eq!(c.as_slice(), e.as_slice());
            let s = random_spd::<3>(&mut rng);
            let l = chol_lower_scaled(&s, 1.0).unwrap();
            let c = chol_solve_right(&l, &x);
            assert_eq!(c.as_slice(), chol_solve_right_generic(&l, &x).as_slice());
            assert_eq!(
                c.as_slice(),
                chol_solve_transpose(&l, &x).transpose().as_slice()
            );
            let d = SVector::<f64, 14>::from_fn(|_, _| randn(&mut rng));
            let (mut c, mut e) = (a, a);
            scale_add_outer(&mut c, 0.3, &d, -2.0, &p);
            scale_add_outer_generic(&mut e, 0.3, &d, -2.0, &p);
            assert_eq!(c.as_slice(), e.as_slice());
            assert!((c - (a * 0.3 + d * d.transpose() * -2.0 + p)).norm() < 1e-12 * c.norm());
            // and it is the lower triangle of sum c c^T
            let mut want = SMatrix::<f64, 14, 14>::zeros();
            for c in &cols {
                let v = SVector::<f64, 14>::from_column_slice(&c[..14]);
                want += v * v.transpose();
            }
            for j in 0..14 {
                for i in 0..14 {
                    let expect = if i >= j { want[(i, j)] } else { 0.0 };
                    assert!((a[(i, j)] - expect).abs() < 1e-12 * want.norm());
                }
            }
        }
    }

    /// [`syrk_lower_every_other`] (portable and run-time selected) on `K` interleaved column
    /// pairs of `N` rows against [`syrk_lower`] on the same columns, bitwise.
    fn every_other_equals_column_kernel<const N: usize, const K: usize>(rng: &mut ChaCha8Rng) {
        let mut pairs = vec![[SVector::<f64, N>::zeros(); 2]; K];
        for (k, c) in pairs.as_flattened_mut().iter_mut().enumerate() {
            for (i, v) in c.iter_mut().enumerate() {
                // signed zeros among the entries
                *v = match (i * 3 + k) % 5 {
                    0 => 0.0,
                    1 => -0.0,
                    _ => randn(rng),
                };
            }
        }
        let start = SMatrix::<f64, N, N>::from_fn(|_, _| randn(rng));
        for first in 0..2 {
            let d = SMatrix::<f64, N, K>::from_fn(|i, k| pairs[k][first][i]);
            let (mut a, mut b, mut c) = (start, start, start);
            syrk_lower_every_other(&mut a, &pairs, first);
            syrk_lower_every_other_generic(&mut b, &pairs, first);
            syrk_lower(&mut c, &d);
            let bits = |m: &SMatrix<f64, N, N>| m.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a), bits(&b), "N = {N}, K = {K}");
            // (both write the lower triangle only)
            assert_eq!(bits(&a), bits(&c), "N = {N}, K = {K}");
        }
    }

    /// [`syrk_lower_pairs`] (portable and run-time selected) on `K` column pairs of `N` rows
    /// against [`syrk_lower_padded`] on the same columns (interleaved, zero-padded), bitwise.
    fn pairs_equal_padded_kernel<const N: usize, const K: usize>(rng: &mut ChaCha8Rng) {
        let mut pairs = vec![[SVector::<f64, N>::zeros(); 2]; K];
        let mut cols = vec![[0.0f64; TILE_MAX]; 2 * K];
        for (k, c) in pairs.as_flattened_mut().iter_mut().enumerate() {
            for (i, v) in c.iter_mut().enumerate() {
                *v = match (i * 3 + k) % 5 {
                    0 => 0.0,
                    1 => -0.0,
                    _ => randn(rng),
                };
                cols[k][i] = *v;
            }
        }
        let start = SMatrix::<f64, N, N>::from_fn(|_, _| randn(rng));
        let (mut a, mut b, mut c) = (start, start, start);
        syrk_lower_pairs(&mut a, &pairs);
        syrk_lower_pairs_generic(&mut b, &pairs);
        syrk_lower_padded_generic(&mut c, &cols);
        let bits = |m: &SMatrix<f64, N, N>| m.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a), bits(&b), "N = {N}, K = {K}");
        assert_eq!(bits(&a), bits(&c), "N = {N}, K = {K}");
    }

    #[test]
    fn pair_kernel_is_the_padded_kernel_bitwise() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..5 {
            pairs_equal_padded_kernel::<3, 2>(&mut rng);
            pairs_equal_padded_kernel::<7, 5>(&mut rng);
            pairs_equal_padded_kernel::<8, 8>(&mut rng);
            pairs_equal_padded_kernel::<9, 6>(&mut rng);
            pairs_equal_padded_kernel::<11, 1>(&mut rng);
            pairs_equal_padded_kernel::<14, 10>(&mut rng);
            pairs_equal_padded_kernel::<15, 12>(&mut rng);
            pairs_equal_padded_kernel::<16, 16>(&mut rng);
        }
    }

    #[test]
    fn every_other_kernel_is_the_column_kernel_bitwise() {
        // each entry is one column-ordered sum from zero, then added to the accumulator
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for _ in 0..5 {
            every_other_equals_column_kernel::<17, 1>(&mut rng);
            every_other_equals_column_kernel::<17, 12>(&mut rng);
            every_other_equals_column_kernel::<17, 17>(&mut rng);
            every_other_equals_column_kernel::<5, 4>(&mut rng);
            every_other_equals_column_kernel::<16, 10>(&mut rng);
            every_other_equals_column_kernel::<23, 20>(&mut rng);
        }
    }

    #[test]
    fn rank_k_updates_and_solves_match_dense_algebra() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let a = SMatrix::<f64, 5, 5>::from_fn(|_, _| randn(&mut rng));
        let b = SMatrix::<f64, 5, 5>::from_fn(|_, _| randn(&mut rng));
        // syrk_lower_pair (tiled) and syrk_lower (column kernel): the lower triangle of
        // A A^T + B B^T, mirrored by mirror_lower
        let want = a * a.transpose() + b * b.transpose();
        let (mut p, mut q) = (SMatrix::<f64, 5, 5>::zeros(), SMatrix::<f64, 5, 5>::zeros());
        syrk_lower_pair(&mut p, &a, &b);
        syrk_lower(&mut q, &a);
        syrk_lower(&mut q, &b);
        mirror_lower(&mut p);
        mirror_lower(&mut q);
        assert!((p - want).norm() < 1e-12 * want.norm());
        assert!((q - want).norm() < 1e-12 * want.norm());
        // solves with a Cholesky factor
        let s = random_spd::<3>(&mut rng);
        let l = chol_lower_scaled(&s, 1.0).unwrap();
        let x = SMatrix::<f64, 5, 3>::from_fn(|_, _| randn(&mut rng));
        let want = s.try_inverse().unwrap() * x.transpose();
        assert!((chol_solve_transpose(&l, &x) - want).norm() < 1e-10 * want.norm());
        assert!((chol_solve_right(&l, &x) - want.transpose()).norm() < 1e-10 * want.norm());
        let d = SMatrix::<f64, 3, 2>::from_fn(|_, _| randn(&mut rng));
        let want = l.transpose().try_inverse().unwrap() * d;
        assert!((back_substitute_lt(&l, &d) - want).norm() < 1e-12 * want.norm());
        // P -= A B
        let c = SMatrix::<f64, 5, 3>::from_fn(|_, _| randn(&mut rng));
        let e = SMatrix::<f64, 3, 5>::from_fn(|_, _| randn(&mut rng));
        let mut p2 = p;
        sub_product_nt(&mut p2, &c, &e.transpose());
        assert!((p2 - (p - c * e)).norm() < 1e-12 * p.norm());
        // symmetrise, column, finiteness, indefiniteness
        let mut m = a;
        symmetrise(&mut m);
        assert_eq!(m, m.transpose());
        assert!((m - (a + a.transpose()) * 0.5).norm() < 1e-15 * a.norm());
        assert_eq!(column(&a, 2), a.column(2).into_owned());
        assert!(all_finite(&a));
        m[(4, 1)] = f64::NAN;
        assert!(!all_finite(&m));
        m[(4, 1)] = f64::INFINITY;
        assert!(!all_finite(&m));
        let bad = SMatrix::<f64, 2, 2>::new(1.0, 2.0, 2.0, 1.0);
        assert!(chol_lower_scaled(&bad, 1.0).is_none());
        assert!(chol_lower_scaled_cols(&bad, 1.0, 1).is_some());
    }
}
