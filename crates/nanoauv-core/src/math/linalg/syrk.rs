//! The symmetric rank-k updates ("syrk") of the covariance sums of the unscented Kalman
//! filter: `acc += sum_k c_k c_k^T` on the lower triangle (the upper one is left for
//! [`mirror_lower`](super::mirror_lower)), register-tiled, with run-time AVX2 builds
//! (`wide_dispatch!`, bitwise the portable ones). See the conventions of [`super`].

use nalgebra::{SMatrix, SVector};

use crate::math::lanes::{wide_dispatch, F64x4};

/// `acc += D D^T = sum_k d_k d_k^T` over the columns `d_k` of `d` (lower triangle written; the
/// upper triangle of `acc` is left for [`mirror_lower`](super::mirror_lower)). Two result columns at a time are
/// accumulated in registers, from the even row at or above the diagonal (so ~half the
/// multiply-adds of the full product) with contiguous column loads.
#[inline]
pub fn syrk_lower<const N: usize, const K: usize>(
    acc: &mut SMatrix<f64, N, N>,
    d: &SMatrix<f64, N, K>,
) {
    let ds = d.as_slice();
    let mut j = 0;
    while j < N {
        let two = j + 1 < N;
        let mut c0 = [0.0f64; N];
        let mut c1 = [0.0f64; N];
        for k in 0..K {
            let dk = &ds[k * N..(k + 1) * N];
            let a0 = dk[j];
            let a1 = if two { dk[j + 1] } else { 0.0 };
            for i in j..N {
                c0[i] += dk[i] * a0;
                c1[i] += dk[i] * a1;
            }
        }
        for i in j..N {
            acc[(i, j)] += c0[i];
        }
        if two {
            for i in (j + 1)..N {
                acc[(i, j + 1)] += c1[i];
            }
        }
        j += 2;
    }
}

/// Largest dimension handled by the register-tiled [`syrk_lower_pair`] kernel (and the row
/// count of the zero-padded columns of [`syrk_lower_padded`]).
pub(crate) const TILE_MAX: usize = 16;

/// `acc += A A^T + B B^T = sum_k (a_k a_k^T + b_k b_k^T)` over the columns of `a` and `b` (lower
/// triangle; the upper triangle is left for [`mirror_lower`](super::mirror_lower)).
///
/// For `N <= 16` the columns are copied into zero-padded 16-row arrays and the lower triangle
/// is covered by 8x4 tiles (6 tiles for N = 14): the 32 sums of a tile live in registers
/// across the whole k loop as four independent accumulation chains (no load/store traffic,
/// and enough independent chains to hide the add latency). Where the CPU has AVX2 the same
/// code is compiled for it and selected at run time (`wide_dispatch!`; bitwise the same
/// results).
#[inline]
pub fn syrk_lower_pair<const N: usize>(
    acc: &mut SMatrix<f64, N, N>,
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, N>,
) {
    if N > TILE_MAX {
        // (large states: column axpy kernel)
        syrk_lower(acc, a);
        syrk_lower(acc, b);
        return;
    }
    let mut cols = [[0.0f64; TILE_MAX]; TILE_MAX * 2];
    let (sa, sb) = (a.as_slice(), b.as_slice());
    for k in 0..N {
        cols[2 * k][..N].copy_from_slice(&sa[k * N..(k + 1) * N]);
        cols[2 * k + 1][..N].copy_from_slice(&sb[k * N..(k + 1) * N]);
    }
    syrk_lower_padded(acc, &cols[..2 * N]);
}

wide_dispatch! {
    /// `acc += sum_k c_k c_k^T` (lower triangle) over zero-padded columns: the widest build of
    /// [`syrk_lower_padded_generic`] the CPU runs (bitwise the same results).
    pub(crate) fn syrk_lower_padded<const N: usize>(acc: &mut SMatrix<f64, N, N>, cols: &[[f64; TILE_MAX]]) -> ()
        = syrk_lower_padded_generic;
}

/// Rows of a tile of [`syrk_lower_padded_generic`].
const TILE_ROWS: usize = 8;
/// Columns of a tile of [`syrk_lower_padded_generic`].
const TILE_COLS: usize = 4;

/// Portable kernel of [`syrk_lower_padded`]: 8x4 tiles (rows `ib..ib + 8`, columns
/// `jb..jb + 4`) that reach the lower triangle, each accumulated over all columns in
/// registers (4 independent 8-lane chains).
#[inline(always)]
pub(super) fn syrk_lower_padded_generic<const N: usize>(
    acc: &mut SMatrix<f64, N, N>,
    cols: &[[f64; TILE_MAX]],
) {
    let mut jb = 0;
    while jb < N {
        let mut ib = (jb / TILE_ROWS) * TILE_ROWS;
        while ib < N {
            let mut s = [[0.0f64; TILE_ROWS]; TILE_COLS];
            for c in cols {
                let x: &[f64; TILE_ROWS] = c[ib..ib + TILE_ROWS]
                    .try_into()
                    .unwrap_or(&[0.0; TILE_ROWS]);
                let y: &[f64; TILE_COLS] = c[jb..jb + TILE_COLS]
                    .try_into()
                    .unwrap_or(&[0.0; TILE_COLS]);
                for (sc, yc) in s.iter_mut().zip(y) {
                    for r in 0..TILE_ROWS {
                        sc[r] += x[r] * yc;
                    }
                }
            }
            for (cc, sc) in s.iter().enumerate() {
                let j = jb + cc;
                for (r, v) in sc.iter().enumerate() {
                    let i = ib + r;
                    if i < N && j < N && i >= j {
                        acc[(i, j)] += v;
                    }
                }
            }
            ib += TILE_ROWS;
        }
        jb += TILE_COLS;
    }
}

/// Start of the `b`-th block of `w` consecutive indices covering `0..n` (`n >= w`): blocks
/// `0, w, 2w, ...` while they fit, then (if `w` does not divide `n`) one last block `n - w`
/// that overlaps the one before it. With the index from which the block holds new entries
/// (`(start, first_new)`), or `None` past the last block.
#[inline(always)]
fn overlapped_block(n: usize, w: usize, b: usize) -> Option<(usize, usize)> {
    let full = n / w;
    if b < full {
        Some((b * w, b * w))
    } else if b == full && full * w < n && n >= w {
        Some((n - w, full * w))
    } else {
        None
    }
}

/// The 8x4 tile of `sum_c c c^T` at rows `ib..ib + 8`, columns `jb..jb + 4` (`ib + 8 <= N`,
/// `jb + 4 <= N`) over the columns `pairs[k][s]`, `k = 0, 1, ...`, `s` in `signs` (in that
/// order), each entry one sum started from `+0`: four columns of two 4-lane accumulators, held
/// in registers over the whole column loop (8 independent chains).
#[inline(always)]
fn tile_8x4<const N: usize>(
    pairs: &[[SVector<f64, N>; 2]],
    signs: std::ops::Range<usize>,
    ib: usize,
    jb: usize,
) -> [[F64x4; 2]; TILE_COLS] {
    let zero = F64x4([0.0; 4]);
    let mut s = [[zero; 2]; TILE_COLS];
    let cols = pairs.as_flattened();
    let (first, step) = if signs.len() == 2 {
        (0, 1)
    } else {
        (signs.start, 2)
    };
    for v in cols.iter().skip(first).step_by(step) {
        {
            // (the column's array itself: through `as_slice` the tile does not vectorise)
            let c: &[f64; N] = &v.data.0[0];
            let x: &[f64; TILE_ROWS] = c[ib..ib + TILE_ROWS]
                .try_into()
                .unwrap_or(&[0.0; TILE_ROWS]);
            let y: &[f64; TILE_COLS] = c[jb..jb + TILE_COLS]
                .try_into()
                .unwrap_or(&[0.0; TILE_COLS]);
            let x0 = F64x4([x[0], x[1], x[2], x[3]]);
            let x1 = F64x4([x[4], x[5], x[6], x[7]]);
            for (sc, &yc) in s.iter_mut().zip(y) {
                let yv = F64x4([yc; 4]);
                sc[0] = sc[0] + x0 * yv;
                sc[1] = sc[1] + x1 * yv;
            }
        }
    }
    s
}

/// `acc += s` for the lower-triangle entries of the 8x4 tile `s` at rows `ib..ib + 8`, columns
/// `jb..jb + 4` that are new to it (rows `>= inew`, columns `>= jnew`, see
/// [`overlapped_block`]): in column `j`, the contiguous rows from `max(j, inew)`.
#[inline(always)]
fn add_tile<const N: usize>(
    acc: &mut SMatrix<f64, N, N>,
    s: &[[F64x4; 2]; TILE_COLS],
    (ib, inew): (usize, usize),
    (jb, jnew): (usize, usize),
) {
    for (cc, sc) in s.iter().enumerate() {
        let j = jb + cc;
        if j < jnew {
            continue;
        }
        let v = [sc[0].0, sc[1].0];
        let v = v.as_flattened();
        let lo = j.max(inew).max(ib) - ib;
        let dst = &mut acc.as_mut_slice()[j * N + ib..j * N + ib + TILE_ROWS];
        if lo == 0 {
            for r in 0..TILE_ROWS {
                dst[r] += v[r];
            }
        } else {
            for r in lo..TILE_ROWS {
                dst[r] += v[r];
            }
        }
    }
}

wide_dispatch! {
    /// `acc += sum_k (a_k a_k^T + b_k b_k^T)` (lower triangle) over the sigma-point deviation
    /// pairs `pairs[k] = [a_k, b_k]`, read in place: the widest build of
    /// [`syrk_lower_pairs_generic`] the CPU runs (bitwise the same results). Each entry is one
    /// sum over the columns `a_0, b_0, a_1, b_1, ...` in that order, started from zero and then
    /// added to `acc`: bitwise [`syrk_lower_padded`] on those columns.
    pub(crate) fn syrk_lower_pairs<const N: usize>(acc: &mut SMatrix<f64, N, N>, pairs: &[[SVector<f64, N>; 2]]) -> ()
        = syrk_lower_pairs_generic;
}

/// Portable kernel of [`syrk_lower_pairs`]: for `N >= 8`, 8x4 tiles ([`tile_8x4`]) that reach
/// the lower triangle, on row blocks of 8 and column blocks of 4 of which the last overlaps
/// the one before when the block does not divide `N` (no padding, every load inside the
/// column; an entry of an overlap is written by its first tile only). Smaller `N`: one entry
/// at a time.
#[inline(always)]
pub(super) fn syrk_lower_pairs_generic<const N: usize>(
    acc: &mut SMatrix<f64, N, N>,
    pairs: &[[SVector<f64, N>; 2]],
) {
    if N < TILE_ROWS {
        for j in 0..N {
            for i in j..N {
                let mut v = 0.0;
                for pair in pairs {
                    for c in pair {
                        v += c[i] * c[j];
                    }
                }
                acc[(i, j)] += v;
            }
        }
        return;
    }
    let mut jblk = 0;
    while let Some((jb, jnew)) = overlapped_block(N, TILE_COLS, jblk) {
        let mut iblk = jb / TILE_ROWS;
        while let Some((ib, inew)) = overlapped_block(N, TILE_ROWS, iblk) {
            iblk += 1;
            if ib + TILE_ROWS <= jb {
                continue;
            }
            let s = tile_8x4(pairs, 0..2, ib, jb);
            add_tile(acc, &s, (ib, inew), (jb, jnew));
        }
        jblk += 1;
    }
}

wide_dispatch! {
    /// `acc += sum_k c_k c_k^T` (lower triangle) over every other column of `cols`, starting at
    /// `first` (`cols[first], cols[first + 2], ...`: one sign of the interleaved `+-` sigma-point
    /// deviations, read in place): the widest build of [`syrk_lower_every_other_generic`] the CPU
    /// runs (bitwise the same results). Each entry is one sum over the columns in their order,
    /// started from zero and then added to `acc`, as in [`syrk_lower`]: bitwise the entry
    /// [`syrk_lower`] gives for the same columns.
    pub(crate) fn syrk_lower_every_other<const N: usize>(acc: &mut SMatrix<f64, N, N>, pairs: &[[SVector<f64, N>; 2]], first: usize) -> ()
        = syrk_lower_every_other_generic;
}

/// Portable kernel of [`syrk_lower_every_other`]: the rows in whole blocks of 8 as 8x4 tiles
/// that reach the lower triangle ([`tile_8x4`]; no padding: every load is inside the column),
/// the remaining `N mod 8` rows one row at a time.
#[inline(always)]
pub(super) fn syrk_lower_every_other_generic<const N: usize>(
    acc: &mut SMatrix<f64, N, N>,
    pairs: &[[SVector<f64, N>; 2]],
    first: usize,
) {
    let first = first.min(1);
    let full = N / TILE_ROWS * TILE_ROWS;
    let mut jb = 0;
    while jb < full {
        // (row blocks from the one holding the tile's first column; N >= ib + 8 >= jb + 4)
        let mut ib = (jb / TILE_ROWS) * TILE_ROWS;
        while ib < full {
            let s = tile_8x4(pairs, first..first + 1, ib, jb);
            add_tile(acc, &s, (ib, ib), (jb, jb));
            ib += TILE_ROWS;
        }
        jb += TILE_COLS;
    }
    for i in full..N {
        // row i: entries (i, 0..=i) (the whole row is summed, the lower part is kept)
        let mut row = [0.0f64; N];
        for pair in pairs {
            let c: &[f64; N] = &pair[first].data.0[0];
            let ci = c[i];
            for (v, cj) in row.iter_mut().zip(c) {
                *v += ci * cj;
            }
        }
        for (j, v) in row.iter().enumerate().take(i + 1) {
            acc[(i, j)] += v;
        }
    }
}
