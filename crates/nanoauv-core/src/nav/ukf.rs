//! Shared sigma-point core of both navigation filters: a scaled unscented Kalman filter
//! (Julier 2002 scaled UT; Wan & van der Merwe 2000) on a manifold state.
//!
//! * Scaled unscented transform with parameters `alpha`, `beta`, `kappa`:
//!   `lambda = alpha^2 (N + kappa) - N`, sigma points `x (+) (+-) col_j(chol((N + lambda) P))`,
//!   weights `W_m0 = lambda / (N + lambda)`, `W_c0 = W_m0 + 1 - alpha^2 + beta`,
//!   `W_i = 1 / (2 (N + lambda))`.
//! * Additive process noise `Q` (added in the tangent space at the predicted mean) and additive
//!   measurement noise `R`.
//! * The state lives on a manifold ([`ManifoldState`]): attitude quaternions are carried in the
//!   sigma points as a 3-vector rotation-vector error (Cheon & Kim 2007), `retract` / `local` map
//!   between the state and its tangent space. The weighted mean is computed iteratively
//!   (Gauss-Newton mean of the error vectors about the current reference, renormalised by the
//!   exponential map).
//!
//! ## Numerical form
//! For small `alpha` (the HMM filter uses `alpha = 1e-3`) `W_m0` and `W_c0` are of order
//! `-1/alpha^2`. Every sum is therefore evaluated relative to sigma point 0: with
//! `d_i = X_i (-) X_0` (so `d_0 = 0`) and `d_bar = sum_{i>=1} W_i d_i`,
//! `mean = X_0 (+) d_bar` and
//! `sum_i W_c,i (d_i - d_bar)(d_i - d_bar)^T = sum_{i>=1} W_i d_i d_i^T + (beta - alpha^2) d_bar d_bar^T`,
//! an exact identity (the weights sum to 1) in which only positive weights multiply outer
//! products. No weight of order `1/alpha^2` ever multiplies an O(1) quantity.
//!
//! ## Storage
//! Sigma points are never stored as states: the 2N propagated points are stored as their
//! tangent-space deviations from the propagated centre point in two `N x N` matrices (columns
//! `+j` and `-j`), which keeps everything in fixed-size stack matrices; per-step code does not
//! allocate.
//!
//! Failures are reported as [`Divergence`] (a result of the run, not an error): a non-finite
//! state, covariance, measurement or innovation gives [`Divergence::NonFinite`], a failed
//! Cholesky factorisation of `P` or `S` gives [`Divergence::NotPositiveDefinite`]. On failure
//! the filter state is left unchanged.

use nalgebra::{Cholesky, SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::error::{check_nonnegative, check_range, Result};
use crate::math::lanes::{quat_exp_series, quat_log_series, wide_dispatch};
use crate::math::{Quat, Vec3};

pub use super::estimate::Divergence;

/// Parameters of the scaled unscented transform.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UkfParams {
    /// Spread of the sigma points, (0, 1]. Paper: 1 for the SINS filter, 1e-3 for the HMM filter.
    pub alpha: f64,
    /// Prior-distribution parameter, 2 is optimal for Gaussians.
    pub beta: f64,
    /// Secondary scaling parameter; `N + kappa` must be > 0.
    pub kappa: f64,
}

impl Default for UkfParams {
    fn default() -> Self {
        UkfParams {
            alpha: 1.0,
            beta: 2.0,
            kappa: 0.0,
        }
    }
}

impl UkfParams {
    /// Check the ranges (alpha in [1e-6, 1], beta >= 0, kappa finite in [-1e3, 1e3]).
    /// `N + kappa > 0` is checked by [`Ukf::new`], where N is known.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_range(&format!("{prefix}.alpha"), self.alpha, 1e-6, 1.0)?;
        check_nonnegative(&format!("{prefix}.beta"), self.beta)?;
        check_range(&format!("{prefix}.kappa"), self.kappa, -1e3, 1e3)?;
        Ok(())
    }
}

/// A filter state that lives on a manifold with an N-dimensional tangent space.
///
/// `retract` and `local` must be mutually inverse near `self`:
/// `x.local(&x.retract(dx)) == dx` and `x.retract(&x.local(y)) == y`.
pub trait ManifoldState<const N: usize>: Clone {
    /// Number of Gauss-Newton iterations of the weighted mean (1 suffices for vector spaces).
    const MEAN_ITERATIONS: usize = 3;

    /// `self (+) dx`: move along the tangent vector `dx`.
    fn retract(&self, dx: &SVector<f64, N>) -> Self;

    /// `other (-) self`: the tangent vector that takes `self` to `other`.
    fn local(&self, other: &Self) -> SVector<f64, N>;

    /// True if every component is finite (default: `self (-) self` is finite).
    fn is_finite(&self) -> bool {
        self.local(self).iter().all(|v| v.is_finite())
    }
}

/// Plain vector space: `retract` is `+`, `local` is `-` (used by tests and linear sub-states).
impl<const N: usize> ManifoldState<N> for SVector<f64, N> {
    const MEAN_ITERATIONS: usize = 1;

    #[inline]
    fn retract(&self, dx: &SVector<f64, N>) -> Self {
        self + dx
    }

    #[inline]
    fn local(&self, other: &Self) -> SVector<f64, N> {
        other - self
    }

    #[inline]
    fn is_finite(&self) -> bool {
        self.iter().all(|v| v.is_finite())
    }
}

/// Attitude retraction `q (x) exp(dtheta)`: `dtheta` is a body-frame rotation-vector error
/// (Cheon & Kim 2007 use the same multiplicative error). Exact exponential map.
#[inline]
pub fn quat_retract(q: &Quat, dtheta: &Vec3) -> Quat {
    // exactly q for a zero offset (exp(0) = 1 and q (x) 1 = q in floating point): sigma
    // points along Cholesky columns past the attitude block skip the exp and the product
    if dtheta.x == 0.0 && dtheta.y == 0.0 && dtheta.z == 0.0 {
        return *q;
    }
    q * quat_exp(dtheta)
}

/// Attitude local coordinates `log(q^-1 (x) other)`: body-frame rotation vector from `q` to
/// `other` (shortest rotation, angle in [0, pi]).
#[inline]
pub fn quat_local(q: &Quat, other: &Quat) -> Vec3 {
    quat_log(&(q.inverse() * other))
}

/// Exponential map rotation vector -> unit quaternion.
///
/// For `|v| < 0.5` rad (every sigma-point offset and IMU increment in practice) `cos(|v|/2)` and
/// `sin(|v|/2)/|v|` are evaluated as their Taylor polynomials in `|v|^2` (truncation error
/// below 1e-19, i.e. exact to rounding; no `sqrt`, `sin`, `cos`); larger angles use libm.
#[inline]
pub fn quat_exp(v: &Vec3) -> Quat {
    // the series is shared with the lane-generic sigma-point code (bitwise the same values)
    if let Some(e) = quat_exp_series(&[v.x, v.y, v.z]) {
        return Quat::new_unchecked(nalgebra::Quaternion::new(e[0], e[1], e[2], e[3]));
    }
    let a2 = v.x * v.x + v.y * v.y + v.z * v.z;
    let angle = a2.sqrt();
    let half = 0.5 * angle;
    let (c, s) = (half.cos(), half.sin() / angle);
    Quat::new_unchecked(nalgebra::Quaternion::new(c, s * v.x, s * v.y, s * v.z))
}

/// Logarithm map unit quaternion -> rotation vector, accurate for small angles (uses
/// `atan2(|v|, |w|)` rather than `acos(w)`, which loses half the digits near identity) and
/// resolving the double cover to the shortest rotation.
///
/// For `t = |v|/|w| < 0.15` (angle < 0.3 rad) `2 atan(t)/(t |w|)` is evaluated as the series
/// `(2/|w|) sum (-t^2)^k/(2k+1)` through k = 9 (truncation < 2e-18, exact to rounding; no
/// `sqrt`, `atan2`); larger angles use libm.
#[inline]
pub fn quat_log(q: &Quat) -> Vec3 {
    let qq = q.quaternion();
    // the series is shared with the lane-generic sigma-point code (bitwise the same values)
    if let Some(l) = quat_log_series(&[qq.w, qq.i, qq.j, qq.k]) {
        return Vec3::new(l[0], l[1], l[2]);
    }
    let (w, v) = if qq.w < 0.0 {
        (-qq.w, Vec3::new(-qq.i, -qq.j, -qq.k))
    } else {
        (qq.w, Vec3::new(qq.i, qq.j, qq.k))
    };
    let vn = v.norm();
    if vn == 0.0 {
        return Vec3::zeros();
    }
    let angle = 2.0 * vn.atan2(w);
    v * (angle / vn)
}

/// Weighted (Karcher/Gauss-Newton) mean of states, starting at `reference`, with
/// `S::MEAN_ITERATIONS` iterations. `weights` may contain large negative entries (small alpha):
/// the sum is formed relative to the first point. Weights must have the same length as `points`
/// and are normalised by their sum. Returns `reference` for empty input.
pub fn weighted_mean<S: ManifoldState<N>, const N: usize>(
    points: &[S],
    weights: &[f64],
    reference: &S,
) -> S {
    let n = points.len().min(weights.len());
    if n == 0 {
        return reference.clone();
    }
    let wsum: f64 = weights[..n].iter().sum();
    let mut x = reference.clone();
    for _ in 0..S::MEAN_ITERATIONS.max(1) {
        let e0 = x.local(&points[0]);
        let mut acc = SVector::<f64, N>::zeros();
        for i in 1..n {
            acc += (x.local(&points[i]) - e0) * weights[i];
        }
        let delta = e0 + acc / wsum;
        x = x.retract(&delta);
        if delta.norm() < 1e-15 {
            break;
        }
    }
    x
}

/// Precomputed weights and scale of the scaled unscented transform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UtWeights {
    /// `lambda = alpha^2 (N + kappa) - N`.
    pub lambda: f64,
    /// `sqrt(N + lambda)`, the sigma-point spread factor.
    pub gamma: f64,
    /// Mean weight of sigma point 0.
    pub wm0: f64,
    /// Covariance weight of sigma point 0.
    pub wc0: f64,
    /// Weight of every other sigma point (mean and covariance).
    pub wi: f64,
    /// `beta - alpha^2 = W_c0 - W_m0 - 1`, coefficient of the mean-offset outer product in the
    /// point-0-relative covariance form.
    pub c0: f64,
}

impl UtWeights {
    /// Weights for dimension `n`. Errors if the parameters are invalid or `n + kappa <= 0`.
    pub fn new(params: &UkfParams, n: usize, prefix: &str) -> Result<Self> {
        params.validate(prefix)?;
        let nf = n as f64;
        if nf + params.kappa <= 0.0 {
            return Err(crate::error::NanoauvError::param(
                format!("{prefix}.kappa"),
                format!(
                    "N + kappa must be > 0 (N = {n}), got kappa = {}",
                    params.kappa
                ),
            ));
        }
        let a2 = params.alpha * params.alpha;
        let lambda = a2 * (nf + params.kappa) - nf;
        let s = nf + lambda; // = alpha^2 (N + kappa) > 0
        let wm0 = lambda / s;
        let wc0 = wm0 + 1.0 - a2 + params.beta;
        Ok(UtWeights {
            lambda,
            gamma: s.sqrt(),
            wm0,
            wc0,
            wi: 0.5 / s,
            c0: params.beta - a2,
        })
    }
}

/// Scaled unscented Kalman filter with state `S` on an N-dimensional manifold.
#[derive(Debug, Clone)]
pub struct Ukf<S: ManifoldState<N>, const N: usize> {
    /// State estimate.
    pub x: S,
    /// Covariance of the tangent-space error at `x`. The filter keeps it exactly symmetric
    /// (every step writes the lower triangle and mirrors it) and its kernels read the lower
    /// triangle only (LAPACK's `uplo = 'L'` convention); set it only to a symmetric matrix.
    pub p: SMatrix<f64, N, N>,
    /// Unscented-transform weights.
    pub w: UtWeights,
}

/// True if every entry is finite. Branch-free over the contiguous storage (vectorises):
/// `v - v` is exactly 0 for finite `v` and NaN for +-inf / NaN, so the sum is 0 iff all are finite.
#[inline]
#[allow(clippy::eq_op)] // v - v is the branch-free finiteness test
fn all_finite<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> bool {
    let mut acc = [0.0f64; 4];
    let s = m.as_slice();
    let mut chunks = s.chunks_exact(4);
    for c in &mut chunks {
        for k in 0..4 {
            acc[k] += c[k] - c[k];
        }
    }
    let mut t = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for v in chunks.remainder() {
        t += v - v;
    }
    t == 0.0
}

#[inline]
fn symmetrise<const N: usize>(p: &mut SMatrix<f64, N, N>) {
    for i in 0..N {
        for j in (i + 1)..N {
            let v = 0.5 * (p[(i, j)] + p[(j, i)]);
            p[(i, j)] = v;
            p[(j, i)] = v;
        }
    }
}

/// Lower Cholesky factor `L` of `s P` (so `L L^T = s P`) for a symmetric `P`, computed from its
/// lower triangle only (LAPACK's `uplo = 'L'`), or `None` if that matrix is not positive
/// definite. See [`chol_lower_scaled_cols`].
#[inline]
pub fn chol_lower_scaled<const N: usize>(
    p: &SMatrix<f64, N, N>,
    s: f64,
) -> Option<SMatrix<f64, N, N>> {
    chol_lower_scaled_cols(p, s, N)
}

wide_dispatch! {
    /// The first `ncols` columns of the lower Cholesky factor `L` of `s P` for a symmetric `P`
    /// (the result depends on its lower triangle only; the remaining columns are returned as
    /// zeros), or `None` if the leading `ncols x ncols` block is not positive definite (for
    /// `ncols = N`: if the matrix is not positive definite). The first `ncols` columns of `L`
    /// depend only on the first `ncols` columns of `P` and are bitwise the same as those of the
    /// full factorisation.
    ///
    /// Left-looking column loop (whole fixed-length column updates, which unroll and vectorise)
    /// in the square-root-free `L D L^T` arrangement: with `c_k = L_k sqrt(d_k)` the unscaled
    /// column `k` and `t_k = c_k / d_k`, column `j` is `c_j = a_j - sum_{k<j} c_k t_k[j]`, so the
    /// elimination chain from one column to the next holds one division (`1 / d_j`) and no square
    /// root; the square roots `L_j = c_j / sqrt(d_j)` are taken at the end, off that chain.
    pub fn chol_lower_scaled_cols<const N: usize>(p: &SMatrix<f64, N, N>, s: f64, ncols: usize)
        -> Option<SMatrix<f64, N, N>> = chol_lower_scaled_cols_generic;
}

/// Portable kernel of [`chol_lower_scaled_cols`].
#[inline(always)]
fn chol_lower_scaled_cols_generic<const N: usize>(
    p: &SMatrix<f64, N, N>,
    s: f64,
    ncols: usize,
) -> Option<SMatrix<f64, N, N>> {
    let ncols = ncols.min(N);
    let mut c = [[0.0f64; N]; N];
    let mut t = [[0.0f64; N]; N];
    let mut piv = [0.0f64; N];
    for j in 0..ncols {
        let mut col = [0.0f64; N];
        for (i, v) in col.iter_mut().enumerate() {
            *v = p[(i, j)] * s;
        }
        for (ck, tk) in c.iter().zip(t.iter()).take(j) {
            let tkj = tk[j];
            for i in 0..N {
                col[i] -= ck[i] * tkj;
            }
        }
        let d = col[j];
        #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN is not positive definite either
        if !(d > 0.0) {
            return None;
        }
        piv[j] = d;
        let inv_d = 1.0 / d;
        let tj = &mut t[j];
        for i in 0..N {
            tj[i] = col[i] * inv_d;
        }
        c[j] = col;
    }
    let mut out = SMatrix::<f64, N, N>::zeros();
    for j in 0..ncols {
        let ljj = piv[j].sqrt();
        let inv = 1.0 / ljj;
        let o = &mut out.as_mut_slice()[j * N..(j + 1) * N];
        o[j] = ljj;
        for i in (j + 1)..N {
            o[i] = c[j][i] * inv;
        }
    }
    Some(out)
}

/// `acc += sum_k a_k a_k^T` over the columns `a_k` of `d` (lower triangle written; the upper
/// triangle of `acc` is left for [`mirror_lower`]). Two result columns at a time are
/// accumulated in registers, from the even row at or above the diagonal (so ~half the
/// multiply-adds of the full product) with contiguous column loads.
#[inline]
fn add_outer_lower<const N: usize, const K: usize>(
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

/// Largest dimension handled by the register-tiled [`add_outer_lower2`] kernel.
const TILE_MAX: usize = 16;

/// `acc += sum_k (a_k a_k^T + b_k b_k^T)` over the columns of `a` and `b` (lower triangle; the
/// upper triangle is left for [`mirror_lower`]).
///
/// For `N <= 16` the columns are copied into zero-padded 16-row arrays and the lower triangle
/// is covered by 8x4 tiles (6 tiles for N = 14): the 32 sums of a tile live in registers
/// across the whole k loop as four independent accumulation chains (no load/store traffic,
/// and enough independent chains to hide the add latency). Where the CPU has AVX2 the same
/// code is compiled for it and selected at run time (`wide_dispatch!`; bitwise the same
/// results).
#[inline]
fn add_outer_lower2<const N: usize>(
    acc: &mut SMatrix<f64, N, N>,
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, N>,
) {
    if N > TILE_MAX {
        // (large states: column axpy kernel)
        add_outer_lower(acc, a);
        add_outer_lower(acc, b);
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
    fn syrk_lower_padded<const N: usize>(acc: &mut SMatrix<f64, N, N>, cols: &[[f64; TILE_MAX]]) -> ()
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
fn syrk_lower_padded_generic<const N: usize>(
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

/// Column `j` as an owned vector (plain slice copy; nalgebra's view-to-owned conversion goes
/// through an element iterator).
#[inline]
fn col_of<const N: usize>(m: &SMatrix<f64, N, N>, j: usize) -> SVector<f64, N> {
    let mut c = SVector::<f64, N>::zeros();
    c.as_mut_slice()
        .copy_from_slice(&m.as_slice()[j * N..(j + 1) * N]);
    c
}

/// Copy the lower triangle onto the upper one.
#[inline]
fn mirror_lower<const N: usize>(p: &mut SMatrix<f64, N, N>) {
    for j in 0..N {
        for i in (j + 1)..N {
            p[(j, i)] = p[(i, j)];
        }
    }
}

impl<S: ManifoldState<N>, const N: usize> Ukf<S, N> {
    /// New filter at `x0` with covariance `p0` (must be finite and symmetric positive definite).
    /// `p0` is symmetrised (`(P0 + P0^T) / 2`): the filter keeps `P` exactly symmetric from
    /// then on.
    pub fn new(x0: S, p0: SMatrix<f64, N, N>, params: &UkfParams) -> Result<Self> {
        let w = UtWeights::new(params, N, "ukf")?;
        let p0 = (p0 + p0.transpose()) * 0.5;
        if !all_finite(&p0) || Cholesky::new(p0).is_none() {
            return Err(crate::error::NanoauvError::NotPositiveDefinite {
                name: "ukf.p0".into(),
            });
        }
        if !x0.is_finite() {
            return Err(crate::error::NanoauvError::param(
                "ukf.x0",
                "must be finite",
            ));
        }
        Ok(Ukf { x: x0, p: p0, w })
    }

    /// Columns of `chol((N + lambda) P)`, i.e. the sigma-point offsets (lower-triangular
    /// factor of the symmetrised, scaled `P`; see [`chol_lower_scaled`]).
    #[inline]
    fn sigma_offsets(&self) -> std::result::Result<SMatrix<f64, N, N>, Divergence> {
        if !all_finite(&self.p) || !self.x.is_finite() {
            return Err(Divergence::NonFinite);
        }
        chol_lower_scaled(&self.p, self.w.gamma * self.w.gamma)
            .ok_or(Divergence::NotPositiveDefinite)
    }

    /// Check that the state is finite and `P` is positive definite.
    pub fn status(&self) -> std::result::Result<(), Divergence> {
        self.sigma_offsets().map(|_| ())
    }

    /// Time update: propagate the sigma points through `f`, take their weighted (manifold)
    /// mean and covariance, and add the (discrete) process noise `q`.
    pub fn predict(
        &mut self,
        f: impl Fn(&S) -> S,
        q: &SMatrix<f64, N, N>,
    ) -> std::result::Result<(), Divergence> {
        self.predict_with_passive_tail::<0>(f, q)
    }

    /// [`Ukf::predict`] for a process model whose last `K` tangent coordinates are *passive*:
    ///
    /// `f(x (+) [0; d]) = f(x) (+) [0; d]` for every `d` in R^K (and `x` near the estimate),
    ///
    /// i.e. those coordinates influence neither the dynamics of any other state nor their own
    /// increment (they are translated unchanged; e.g. a NED position whose derivative
    /// `C_b^n nu1` does not depend on the position). Because the sigma-point offsets are the
    /// columns of the LOWER-triangular Cholesky factor `L` of `(N + lambda) P`, columns
    /// `j >= N - K` are of the form `[0; d_j]`; their propagated points are therefore exactly
    /// `f(x) (+) (+-[0; d_j])`, whose deviation from the propagated centre `f(x)` is `+-L[:, j]`
    /// itself (`retract`/`local` mutually inverse). `f` is not called for these `2K` points.
    /// The result equals [`Ukf::predict`] up to rounding (the full predict evaluates the same
    /// identity in floating point). `K = 0` is [`Ukf::predict`]. The caller is responsible for
    /// the identity holding for its `f` (test it against `predict`).
    pub fn predict_with_passive_tail<const K: usize>(
        &mut self,
        f: impl Fn(&S) -> S,
        q: &SMatrix<f64, N, N>,
    ) -> std::result::Result<(), Divergence> {
        self.predict_with_deviations::<K>(
            &f,
            |x, y0, offsets, out| {
                for (o, c) in out.iter_mut().zip(offsets) {
                    *o = y0.local(&f(&x.retract(c)));
                }
            },
            q,
        )
    }

    /// [`Ukf::predict_with_passive_tail`] with the propagation of the sigma points supplied by
    /// the caller, for process models that evaluate several sigma points at once (SIMD
    /// lanes): `f` propagates the centre `x` to `y0 = f(x)`, and
    /// `deviations(x, y0, offsets, out)` must set `out[i] = y0 (-) f(x (+) offsets[i])` for
    /// every `i` (the offsets are `+c_0, -c_0, +c_1, -c_1, ...` for the non-passive Cholesky
    /// columns `c_j`). With that contract it is the same filter step.
    pub fn predict_with_deviations<const K: usize>(
        &mut self,
        f: impl Fn(&S) -> S,
        deviations: impl FnOnce(&S, &S, &[SVector<f64, N>], &mut [SVector<f64, N>]),
        q: &SMatrix<f64, N, N>,
    ) -> std::result::Result<(), Divergence> {
        let l = self.sigma_offsets()?;
        let y0 = f(&self.x);
        if !y0.is_finite() {
            return Err(Divergence::NonFinite);
        }
        let active = N - K.min(N);
        // sigma offsets +c_j, -c_j and their propagated deviations from the propagated centre
        let mut offsets = [[SVector::<f64, N>::zeros(); 2]; N];
        for (j, pair) in offsets.iter_mut().enumerate().take(active) {
            let c = col_of(&l, j);
            *pair = [c, -c];
        }
        let mut devs = [[SVector::<f64, N>::zeros(); 2]; N];
        deviations(
            &self.x,
            &y0,
            offsets[..active].as_flattened(),
            devs[..active].as_flattened_mut(),
        );
        let exact = S::MEAN_ITERATIONS <= 1;
        let wi = self.w.wi;
        if exact && N <= TILE_MAX {
            // Single-step mean straight from the deviations (a non-finite deviation makes the
            // mean and the matching diagonal entry of the covariance non-finite, which the
            // final check catches); the passive-tail pairs +-c sum to exactly zero.
            let mut d_bar = SVector::<f64, N>::zeros();
            let mut cols = [[0.0f64; TILE_MAX]; 2 * TILE_MAX];
            for (j, [a, b]) in devs.iter().enumerate().take(active) {
                d_bar += a + b;
                cols[2 * j][..N].copy_from_slice(a.as_slice());
                cols[2 * j + 1][..N].copy_from_slice(b.as_slice());
            }
            d_bar *= wi;
            let mean = y0.retract(&d_bar);
            let mut p = SMatrix::<f64, N, N>::zeros();
            syrk_lower_padded(&mut p, &cols[..2 * active]);
            // passive tail: (+c)(+c)^T + (-c)(-c)^T = 2 c c^T, nonzero in the trailing block
            for j in active..N {
                for k in active..N {
                    for i in k..N {
                        p[(i, k)] += 2.0 * (l[(i, j)] * l[(k, j)]);
                    }
                }
            }
            return self.finish_predict(mean, p, &d_bar, q);
        }
        let mut dp = SMatrix::<f64, N, N>::zeros();
        let mut dm = SMatrix::<f64, N, N>::zeros();
        for (j, [a, b]) in devs.iter().enumerate().take(active) {
            dp.set_column(j, a);
            dm.set_column(j, b);
        }
        // passive tail: the deviations are the offsets themselves
        for j in active..N {
            let c = col_of(&l, j);
            dp.set_column(j, &c);
            dm.set_column(j, &(-c));
        }
        // Single-step mean: a non-finite deviation makes the matching diagonal entry of the
        // new covariance (a sum of its square with finite or equally non-finite terms) and the
        // mean non-finite, which the final check catches; the Gauss-Newton path retracts the
        // deviations first and checks them here.
        if !exact && (!all_finite(&dp) || !all_finite(&dm)) {
            return Err(Divergence::NonFinite);
        }
        // first mean estimate in the tangent space of y0
        let mut d_bar = SVector::<f64, N>::zeros();
        // (the passive-tail pairs +-c sum to exactly zero)
        for j in 0..active {
            d_bar += dp.column(j) + dm.column(j);
        }
        d_bar *= wi;
        let mut mean = y0.retract(&d_bar);
        if !exact {
            // Gauss-Newton iterations about the current mean (Cheon 2007 renormalised mean)
            for _ in 1..S::MEAN_ITERATIONS {
                let e0 = mean.local(&y0);
                let mut acc = SVector::<f64, N>::zeros();
                for j in 0..N {
                    acc += mean.local(&y0.retract(&col_of(&dp, j))) - e0;
                    acc += mean.local(&y0.retract(&col_of(&dm, j))) - e0;
                }
                let delta = e0 + acc * wi;
                mean = mean.retract(&delta);
                if delta.norm() < 1e-15 {
                    break;
                }
            }
        }
        // covariance in the tangent space of the mean, relative to point 0 (lower triangle)
        let mut p = SMatrix::<f64, N, N>::zeros();
        let d_bar2 = if exact {
            add_outer_lower2(&mut p, &dp, &dm);
            d_bar
        } else {
            let e0 = mean.local(&y0);
            let mut d_bar2 = SVector::<f64, N>::zeros();
            for j in 0..N {
                let a = mean.local(&y0.retract(&col_of(&dp, j))) - e0;
                let b = mean.local(&y0.retract(&col_of(&dm, j))) - e0;
                dp.set_column(j, &a);
                dm.set_column(j, &b);
                d_bar2 += a + b;
            }
            add_outer_lower2(&mut p, &dp, &dm);
            d_bar2 * wi
        };
        self.finish_predict(mean, p, &d_bar2, q)
    }

    /// Last step of the time update: `P = W_i sum (outer products) + c0 d_bar d_bar^T + Q` from
    /// the accumulated lower triangle `p` (outer products, unweighted) and the mean offset
    /// `d_bar`, mirrored; the new state is taken only if everything is finite.
    #[inline]
    fn finish_predict(
        &mut self,
        mean: S,
        mut p: SMatrix<f64, N, N>,
        d_bar: &SVector<f64, N>,
        q: &SMatrix<f64, N, N>,
    ) -> std::result::Result<(), Divergence> {
        let (wi, c0) = (self.w.wi, self.w.c0);
        for j in 0..N {
            let dj = d_bar[j] * c0;
            for i in j..N {
                p[(i, j)] = p[(i, j)] * wi + d_bar[i] * dj + q[(i, j)];
            }
        }
        mirror_lower(&mut p);
        if !mean.is_finite() || !all_finite(&p) {
            return Err(Divergence::NonFinite);
        }
        self.x = mean;
        self.p = p;
        Ok(())
    }

    /// Measurement update with measurement model `h`, measurement `z`, noise `r` and the
    /// measurement residual `residual(a, b) = a (-) b` (e.g. wrapping angle components), with
    /// sigma points from the full Cholesky factor (2N + 1 points): [`Ukf::update_block`] with
    /// the whole state as the block. Returns the innovation `residual(z, z_hat)`.
    pub fn update<const M: usize>(
        &mut self,
        h: impl Fn(&S) -> SVector<f64, M>,
        z: &SVector<f64, M>,
        r: &SMatrix<f64, M, M>,
        residual: impl Fn(&SVector<f64, M>, &SVector<f64, M>) -> SVector<f64, M>,
    ) -> std::result::Result<SVector<f64, M>, Divergence> {
        self.update_block::<N, M>(0, h, z, r, residual)
    }

    /// Measurement update for a measurement model that depends only on the `B` tangent
    /// coordinates `start..start + B` (a *block*, e.g. the attitude for a magnetometer or an
    /// AHRS, the position for a USBL fix, the down position for a depth sensor): `h(x (+) dx)`
    /// must not depend on `dx` outside the block.
    ///
    /// **Square root.** The UT accepts any matrix square root of `(N + lambda) P`; this update
    /// uses the lower Cholesky factor of the covariance with the block ordered *first*. Its
    /// first `B` columns are `S = A[:, b] L_b^-T` (`A = (N + lambda) sym(P)`,
    /// `L_b = chol(A_bb)`, so the block rows of `S` are `L_b`), and every other column is zero in
    /// the block rows: those `2 (N - B)` sigma points predict exactly `h(x)` and drop out of all
    /// sums. The `2 B` remaining points are `x (+) (+-L_b e_j)` (only the block coordinates
    /// matter to `h`), and the cross covariance is
    /// `P_xz = W_i S D = W_i A[:, b] (L_b^-T D)` with `D` the `B x M` matrix of rows
    /// `(z_+j - z_-j)^T`. So `h` is evaluated at `2 B + 1` points instead of `2 N + 1`, and only
    /// a `B x B` factorisation is needed. For a linear `h` this equals the full update
    /// ([`Ukf::update`], the whole state as the block) up to rounding; for a nonlinear `h` it
    /// is the same scaled UT with a different (equally valid) square root: the two agree in the
    /// mean and covariance of `z` to the UT's order (the test
    /// `block_update_equals_full_update_of_block_first_state` checks that it is the full
    /// update of the block-first state, to rounding).
    ///
    /// Only the block `P_bb` is checked for definiteness here ([`Divergence::NotPositiveDefinite`]);
    /// an indefinite remainder is reported by the next full factorisation (the next
    /// [`Ukf::predict`] or [`Ukf::status`]). A block outside the state (`start + B > N`, or
    /// `B = 0`) is a programming error, reported as [`Divergence::NonFinite`] without touching
    /// the state.
    pub fn update_block<const B: usize, const M: usize>(
        &mut self,
        start: usize,
        h: impl Fn(&S) -> SVector<f64, M>,
        z: &SVector<f64, M>,
        r: &SMatrix<f64, M, M>,
        residual: impl Fn(&SVector<f64, M>, &SVector<f64, M>) -> SVector<f64, M>,
    ) -> std::result::Result<SVector<f64, M>, Divergence> {
        if B == 0 || start + B > N {
            return Err(Divergence::NonFinite);
        }
        if !all_finite(z) || !all_finite(r) || !all_finite(&self.p) || !self.x.is_finite() {
            return Err(Divergence::NonFinite);
        }
        let g2 = self.w.gamma * self.w.gamma;
        let pbb = self.p.fixed_view::<B, B>(start, start).into_owned();
        let lb = chol_lower_scaled(&pbb, g2).ok_or(Divergence::NotPositiveDefinite)?;
        let z0 = h(&self.x);
        if !all_finite(&z0) {
            return Err(Divergence::NonFinite);
        }
        let wi = self.w.wi;
        let mut dz_bar = SVector::<f64, M>::zeros();
        let mut szz = SMatrix::<f64, M, M>::zeros();
        // rows (z_+j - z_-j)^T
        let mut diff = SMatrix::<f64, B, M>::zeros();
        let mut c = SVector::<f64, N>::zeros();
        for j in 0..B {
            for i in 0..B {
                c[start + i] = lb[(i, j)];
            }
            let a = residual(&h(&self.x.retract(&c)), &z0);
            let b = residual(&h(&self.x.retract(&(-c))), &z0);
            szz += a * a.transpose() + b * b.transpose();
            dz_bar += a + b;
            diff.set_row(j, &(a - b).transpose());
        }
        dz_bar *= wi;
        szz *= wi;
        szz += dz_bar * dz_bar.transpose() * self.w.c0;
        szz += r;
        // T = L_b^-T D (back substitution, upper-triangular L_b^T)
        let mut t = diff;
        for m in 0..M {
            for i in (0..B).rev() {
                let mut v = t[(i, m)];
                for k in (i + 1)..B {
                    v -= lb[(k, i)] * t[(k, m)];
                }
                t[(i, m)] = v / lb[(i, i)];
            }
        }
        // P_xz = W_i (N + lambda) sym(P)[:, b] T
        let mut pxz = SMatrix::<f64, N, M>::zeros();
        let scale = wi * g2;
        for m in 0..M {
            for i in 0..N {
                let mut v = 0.0;
                for k in 0..B {
                    let col = start + k;
                    v += self.p[(i, col)] * t[(k, m)];
                }
                pxz[(i, m)] = v * scale;
            }
        }
        symmetrise(&mut szz);
        if !all_finite(&szz) || !all_finite(&pxz) {
            return Err(Divergence::NonFinite);
        }
        let z_hat = z0 + dz_bar;
        let nu = residual(z, &z_hat);
        if !all_finite(&nu) {
            return Err(Divergence::NonFinite);
        }
        self.apply_gain(&pxz, &szz, &nu)?;
        Ok(nu)
    }

    /// Kalman correction with cross covariance `pxz`, innovation covariance `szz` and
    /// innovation `nu`: `x (+) K nu`, `P - K S K^T = P - P_xz K^T` with `K = P_xz S^-1`
    /// (lower triangle, mirrored). The state is changed only on success.
    #[inline]
    fn apply_gain<const M: usize>(
        &mut self,
        pxz: &SMatrix<f64, N, M>,
        szz: &SMatrix<f64, M, M>,
        nu: &SVector<f64, M>,
    ) -> std::result::Result<(), Divergence> {
        // K^T = S^-1 Pxz^T = L^-T L^-1 Pxz^T with S = L L^T
        let ls = chol_lower_scaled(szz, 1.0).ok_or(Divergence::NotPositiveDefinite)?;
        let kt = chol_solve_t(&ls, pxz);
        let x_new = self.x.retract(&(kt.transpose() * nu));
        // P - Pxz K^T by whole columns (vectorised; the upper triangle is then overwritten
        // by the mirrored lower one)
        let mut p_new = self.p;
        {
            let (ps, xs) = (p_new.as_mut_slice(), pxz.as_slice());
            for j in 0..N {
                let mut col = [0.0f64; N];
                for m in 0..M {
                    let k = kt[(m, j)];
                    let xm = &xs[m * N..(m + 1) * N];
                    for i in 0..N {
                        col[i] += xm[i] * k;
                    }
                }
                let pj = &mut ps[j * N..(j + 1) * N];
                for i in 0..N {
                    pj[i] -= col[i];
                }
            }
        }
        mirror_lower(&mut p_new);
        if !x_new.is_finite() || !all_finite(&p_new) {
            return Err(Divergence::NonFinite);
        }
        self.x = x_new;
        self.p = p_new;
        Ok(())
    }
}

/// `S^-1 B^T` for `S = L L^T` (`L` lower triangular with positive diagonal, from
/// [`chol_lower_scaled`]) and `B` given as `N x M`: forward then back substitution per column of
/// `B^T`, on stack arrays.
#[inline]
fn chol_solve_t<const M: usize, const N: usize>(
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

/// Plain subtraction residual (no wrapping).
#[inline]
pub fn sub_residual<const M: usize>(a: &SVector<f64, M>, b: &SVector<f64, M>) -> SVector<f64, M> {
    a - b
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;

    /// Attitude-only manifold state for the mean tests.
    #[derive(Debug, Clone)]
    struct QState(Quat);

    impl ManifoldState<3> for QState {
        fn retract(&self, dx: &Vec3) -> Self {
            QState(quat_retract(&self.0, dx))
        }
        fn local(&self, other: &Self) -> Vec3 {
            quat_local(&self.0, &other.0)
        }
    }

    #[derive(Debug, Clone)]
    struct QLong(Quat);

    impl ManifoldState<3> for QLong {
        const MEAN_ITERATIONS: usize = 40;
        fn retract(&self, dx: &Vec3) -> Self {
            QLong(quat_retract(&self.0, dx))
        }
        fn local(&self, other: &Self) -> Vec3 {
            quat_local(&self.0, &other.0)
        }
    }

    fn params(alpha: f64) -> UkfParams {
        UkfParams {
            alpha,
            beta: 2.0,
            kappa: 0.0,
        }
    }

    fn randn(rng: &mut ChaCha8Rng) -> f64 {
        rng.sample(StandardNormal)
    }

    /// Run UKF and linear KF side by side on x+ = F x + w, z = H x + v.
    fn ukf_equals_kf<const N: usize, const M: usize>(
        f: SMatrix<f64, N, N>,
        h: SMatrix<f64, M, N>,
        q: SMatrix<f64, N, N>,
        r: SMatrix<f64, M, M>,
        alpha: f64,
        tol: f64,
    ) {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let x0 = SVector::<f64, N>::from_fn(|_, _| randn(&mut rng));
        let p0 = SMatrix::<f64, N, N>::identity() * 2.0;
        let mut ukf = Ukf::new(x0, p0, &params(alpha)).unwrap();
        let (mut x, mut p) = (x0, p0);
        let mut worst: f64 = 0.0;
        for _ in 0..200 {
            ukf.predict(|s| f * s, &q).unwrap();
            x = f * x;
            p = f * p * f.transpose() + q;
            let z = SVector::<f64, M>::from_fn(|_, _| 3.0 * randn(&mut rng));
            let nu_u = ukf.update(|s| h * s, &z, &r, sub_residual).unwrap();
            let s = h * p * h.transpose() + r;
            let k = p * h.transpose() * s.try_inverse().unwrap();
            let nu = z - h * x;
            x += k * nu;
            p = (SMatrix::<f64, N, N>::identity() - k * h) * p;
            p = (p + p.transpose()) * 0.5;
            worst = worst.max((nu_u - nu).abs().max());
            worst = worst.max((ukf.x - x).abs().max());
            worst = worst.max((ukf.p - p).abs().max());
        }
        assert!(
            worst < tol,
            "alpha {alpha}: max deviation UKF vs KF {worst:e}"
        );
    }

    /// A random symmetric positive definite N x N matrix.
    fn random_spd<const N: usize>(rng: &mut ChaCha8Rng) -> SMatrix<f64, N, N> {
        let a = SMatrix::<f64, N, N>::from_fn(|_, _| randn(rng));
        a * a.transpose() * 0.1 + SMatrix::<f64, N, N>::identity() * 0.05
    }

    #[test]
    fn block_update_equals_full_update_of_block_first_state() {
        // update_block on a block b uses the Cholesky factor with b ordered first: it must be
        // the full update of the state permuted so that b comes first, mapped back (to
        // rounding), for a nonlinear h and both UT spreads.
        const B0: usize = 2;
        let perm = [2usize, 3, 4, 0, 1, 5]; // permuted index k holds original index perm[k]
        let h = |x: &SVector<f64, 6>| {
            SVector::<f64, 2>::new(
                x[2].sin() * x[3] + x[4] * x[4],
                (0.5 * x[3]).exp() - x[2] * x[4],
            )
        };
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for alpha in [1.0, 1e-3] {
            for _ in 0..20 {
                let x0 = SVector::<f64, 6>::from_fn(|_, _| randn(&mut rng));
                let p0 = random_spd::<6>(&mut rng);
                let z =
                    h(&x0) + SVector::<f64, 2>::new(0.3 * randn(&mut rng), 0.3 * randn(&mut rng));
                let r = SMatrix::<f64, 2, 2>::new(0.04, 0.01, 0.01, 0.09);
                let mut blk = Ukf::new(x0, p0, &params(alpha)).unwrap();
                let nu_b = blk
                    .update_block::<3, 2>(B0, h, &z, &r, sub_residual)
                    .unwrap();
                let xp = SVector::<f64, 6>::from_fn(|k, _| x0[perm[k]]);
                let pp = SMatrix::<f64, 6, 6>::from_fn(|i, j| p0[(perm[i], perm[j])]);
                let unperm = |y: &SVector<f64, 6>| {
                    let mut x = SVector::<f64, 6>::zeros();
                    for k in 0..6 {
                        x[perm[k]] = y[k];
                    }
                    x
                };
                let mut full = Ukf::new(xp, pp, &params(alpha)).unwrap();
                let nu_f = full
                    .update(|y| h(&unperm(y)), &z, &r, sub_residual)
                    .unwrap();
                let x_f = unperm(&full.x);
                let p_f = SMatrix::<f64, 6, 6>::from_fn(|i, j| {
                    let (a, b) = (
                        perm.iter().position(|&v| v == i).unwrap(),
                        perm.iter().position(|&v| v == j).unwrap(),
                    );
                    full.p[(a, b)]
                });
                assert!(
                    (nu_b - nu_f).norm() <= 1e-12 * nu_f.norm().max(1.0),
                    "alpha {alpha}"
                );
                assert!(
                    (blk.x - x_f).norm() <= 1e-12 * (x_f - x0).norm().max(1e-3),
                    "alpha {alpha}"
                );
                assert!((blk.p - p_f).norm() <= 1e-12 * p0.norm(), "alpha {alpha}");
                // and it is not a trivial update
                assert!((blk.x - x0).norm() > 1e-3);
            }
        }
        // a block outside the state is refused without touching the filter
        let mut u = Ukf::new(
            SVector::<f64, 6>::zeros(),
            SMatrix::identity(),
            &params(1.0),
        )
        .unwrap();
        let before = u.clone();
        assert_eq!(
            u.update_block::<3, 2>(4, h, &SVector::zeros(), &SMatrix::identity(), sub_residual),
            Err(Divergence::NonFinite)
        );
        assert_eq!((u.x, u.p), (before.x, before.p));
    }

    #[test]
    fn wide_kernels_are_bitwise_portable() {
        // the run-time selected (AVX2 where available) builds equal the portable builds bitwise
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..50 {
            let p = random_spd::<14>(&mut rng);
            for ncols in [3, 9, 14] {
                let a = chol_lower_scaled_cols(&p, 2.5, ncols).unwrap();
                let b = chol_lower_scaled_cols_generic(&p, 2.5, ncols).unwrap();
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

    #[test]
    fn linear_2state_equals_kalman() {
        let dt = 0.1;
        let f = SMatrix::<f64, 2, 2>::new(1.0, dt, 0.0, 1.0);
        let h = SMatrix::<f64, 1, 2>::new(1.0, 0.0);
        let q = SMatrix::<f64, 2, 2>::new(dt.powi(3) / 3.0, dt * dt / 2.0, dt * dt / 2.0, dt) * 0.5;
        let r = SMatrix::<f64, 1, 1>::new(0.3);
        ukf_equals_kf(f, h, q, r, 1.0, 1e-9);
        ukf_equals_kf(f, h, q, r, 1e-3, 1e-9);
    }

    #[test]
    fn linear_4state_equals_kalman() {
        let dt = 0.5;
        let mut f = SMatrix::<f64, 4, 4>::identity();
        f[(0, 2)] = dt;
        f[(1, 3)] = dt;
        f[(2, 3)] = 0.1; // some coupling so P is not block diagonal
        let h = SMatrix::<f64, 2, 4>::new(1.0, 0.0, 0.0, 0.0, 0.3, 1.0, 0.0, 0.0);
        let q = SMatrix::<f64, 4, 4>::from_diagonal(&SVector::<f64, 4>::new(0.01, 0.02, 0.1, 0.05));
        let r = SMatrix::<f64, 2, 2>::new(0.5, 0.1, 0.1, 0.4);
        ukf_equals_kf(f, h, q, r, 1.0, 1e-9);
        ukf_equals_kf(f, h, q, r, 0.5, 1e-9);
        ukf_equals_kf(f, h, q, r, 1e-3, 1e-9);
    }

    #[test]
    fn small_alpha_ut_of_linear_map_is_exact() {
        let a = SMatrix::<f64, 4, 4>::new(
            1.0, 0.2, -0.3, 0.0, 0.5, 1.1, 0.0, 2.0, 0.0, -1.0, 0.9, 0.1, 0.3, 0.0, 0.0, 1.0,
        );
        let b = SVector::<f64, 4>::new(1.0, -2.0, 0.5, 3.0);
        let x0 = SVector::<f64, 4>::new(10.0, -5.0, 0.1, 100.0);
        let l = SMatrix::<f64, 4, 4>::new(
            1.0, 0.0, 0.0, 0.0, 0.3, 2.0, 0.0, 0.0, -0.2, 0.1, 0.5, 0.0, 1.0, 0.0, 0.3, 3.0,
        );
        let p0 = l * l.transpose();
        for alpha in [1e-3, 1e-2, 1.0] {
            let mut ukf = Ukf::new(x0, p0, &params(alpha)).unwrap();
            assert!(alpha > 0.5 || ukf.w.wm0 < -1e3);
            ukf.predict(|x| a * x + b, &SMatrix::zeros()).unwrap();
            let m_err = (ukf.x - (a * x0 + b)).abs().max();
            let p_err = (ukf.p - a * p0 * a.transpose()).abs().max();
            assert!(
                m_err < 1e-9 && p_err < 1e-9,
                "alpha {alpha}: {m_err:e} {p_err:e}"
            );
        }
    }

    #[test]
    fn small_alpha_quaternion_state_is_sound() {
        // nonlinear attitude propagation with alpha = 1e-3: mean and covariance of a pure
        // rotation (an isometry of the tangent space) are reproduced exactly
        let q0 = crate::math::quat_from_euler(&Vec3::new(0.2, -0.3, 3.1));
        let p0 = Mat3x3::new(4e-4, 1e-5, 0.0, 1e-5, 3e-4, -2e-5, 0.0, -2e-5, 5e-4);
        let mut ukf = Ukf::new(QState(q0), p0, &params(1e-3)).unwrap();
        let rot = crate::math::quat_from_euler(&Vec3::new(0.0, 0.0, 0.5));
        // right multiplication by a fixed rotation R: error transforms as R^T dtheta
        ukf.predict(|s| QState(s.0 * rot), &Mat3x3::zeros())
            .unwrap();
        let c = crate::math::c_b_n(&rot);
        assert!(quat_local(&ukf.x.0, &(q0 * rot)).norm() < 1e-9);
        let p_err = (ukf.p - c.transpose() * p0 * c).abs().max();
        assert!(p_err < 1e-12, "{p_err:e}");
    }

    type Mat3x3 = SMatrix<f64, 3, 3>;

    #[test]
    fn quaternion_mean_of_symmetric_set_is_reference() {
        let q0 = crate::math::quat_from_euler(&Vec3::new(0.4, -1.0, -2.9));
        let vs = [
            Vec3::new(0.3, -0.1, 0.2),
            Vec3::new(0.0, 0.5, -0.4),
            Vec3::new(-0.7, 0.2, 0.1),
        ];
        let mut pts = vec![QState(q0)];
        let mut w = vec![-0.5];
        for (k, v) in vs.iter().enumerate() {
            pts.push(QState(quat_retract(&q0, v)));
            pts.push(QState(quat_retract(&q0, &(-v))));
            w.push(0.25 * (k as f64 + 1.0) / 3.0);
            w.push(0.25 * (k as f64 + 1.0) / 3.0);
        }
        let m = weighted_mean(&pts, &w, &QState(q0));
        let err = quat_local(&q0, &m.0).norm();
        assert!(err < 1e-12, "{err:e}");
        // start away from q0: the Gauss-Newton iterations must come back (more iterations
        // than the filter's 3 because the start is 0.06 rad off and the spread is 0.7 rad)
        let pts_long: Vec<QLong> = pts.iter().map(|p| QLong(p.0)).collect();
        let start = QLong(quat_retract(&q0, &Vec3::new(0.05, -0.02, 0.03)));
        let m = weighted_mean(&pts_long, &w, &start);
        let err = quat_local(&q0, &m.0).norm();
        assert!(err < 1e-12, "{err:e}");
        // and 3 iterations already shrink the 0.06 rad offset to < 1e-4 rad
        let m3 = weighted_mean(&pts, &w, &QState(start.0));
        assert!(quat_local(&q0, &m3.0).norm() < 1e-4);
    }

    #[test]
    fn quaternion_mean_of_asymmetric_set_matches_known_answer() {
        // rotations about one body axis commute: the mean is the weighted mean angle
        let q0 = crate::math::quat_from_euler(&Vec3::new(-0.2, 0.3, 2.0));
        let axis = Vec3::new(1.0, 2.0, -0.5).normalize();
        let angles = [0.0, 0.4, 0.9, -0.3, 1.2];
        let w = [0.1, 0.3, 0.2, 0.25, 0.15];
        let pts: Vec<QState> = angles
            .iter()
            .map(|a| QState(quat_retract(&q0, &(axis * *a))))
            .collect();
        let mbar: f64 = angles.iter().zip(w.iter()).map(|(a, w)| a * w).sum();
        let m = weighted_mean(&pts, &w, &QState(q0));
        let err = quat_local(&quat_retract(&q0, &(axis * mbar)), &m.0).norm();
        assert!(err < 1e-12, "{err:e}");
        // and a genuinely non-commuting set: fixed point of the Gauss-Newton iteration
        let pts2 = [
            QState(quat_retract(&q0, &Vec3::new(0.5, 0.0, 0.0))),
            QState(quat_retract(&q0, &Vec3::new(0.0, 0.5, 0.0))),
            QState(quat_retract(&q0, &Vec3::new(0.0, 0.0, 0.5))),
        ];
        let w2 = [0.2, 0.3, 0.5];
        let m2 = weighted_mean(&pts2, &w2, &QState(q0));
        let resid: Vec3 = pts2
            .iter()
            .zip(w2.iter())
            .map(|(p, w)| quat_local(&m2.0, &p.0) * *w)
            .sum();
        // 3 iterations from q0 reach the barycentre to < 1e-6 rad
        assert!(resid.norm() < 1e-6, "{:e}", resid.norm());
    }

    #[test]
    fn quat_log_exp_round_trip_small_angles() {
        for a in [0.0, 1e-14, 1e-9, 1e-5, 0.1, 3.0] {
            let v = Vec3::new(1.0, -2.0, 0.5).normalize() * a;
            let back = quat_log(&quat_exp(&v));
            assert!(
                (back - v).norm() <= 1e-15 + 1e-14 * a,
                "{a}: {:e}",
                (back - v).norm()
            );
            // double cover
            let neg = Quat::new_unchecked(-quat_exp(&v).into_inner());
            assert!((quat_log(&neg) - v).norm() <= 1e-15 + 1e-14 * a);
        }
    }

    #[test]
    fn series_exp_log_match_libm_to_rounding() {
        // reference: the closed forms with libm, across the series/libm switch points
        let exp_ref = |v: &Vec3| {
            let a = v.norm();
            let s = if a == 0.0 { 0.5 } else { (0.5 * a).sin() / a };
            nalgebra::Quaternion::new((0.5 * a).cos(), s * v.x, s * v.y, s * v.z)
        };
        let log_ref = |q: &Quat| {
            let (w, v) = if q.w < 0.0 {
                (-q.w, -q.vector())
            } else {
                (q.w, q.vector().into())
            };
            let vn = v.norm();
            if vn == 0.0 {
                Vec3::zeros()
            } else {
                v * (2.0 * vn.atan2(w) / vn)
            }
        };
        let dir = Vec3::new(0.3, -0.8, 0.52).normalize();
        for i in 0..=400 {
            let a = 0.6 * i as f64 / 400.0;
            let v = dir * a;
            let q = quat_exp(&v);
            let e = (q.into_inner().coords - exp_ref(&v).coords).abs().max();
            assert!(e <= 4e-16, "exp {a}: {e:e}");
            let l = quat_log(&q);
            let lr = log_ref(&q);
            assert!(
                (l - lr).norm() <= 4e-16 * (1.0 + a),
                "log {a}: {:e}",
                (l - lr).norm()
            );
        }
    }

    #[test]
    fn indefinite_covariance_is_divergence_not_panic() {
        let x0 = SVector::<f64, 2>::zeros();
        let bad = SMatrix::<f64, 2, 2>::new(1.0, 2.0, 2.0, 1.0);
        assert!(Ukf::new(x0, bad, &params(1.0)).is_err());
        let mut ukf = Ukf::new(x0, SMatrix::identity(), &params(1.0)).unwrap();
        ukf.p = bad;
        assert_eq!(
            ukf.predict(|x| *x, &SMatrix::zeros()),
            Err(Divergence::NotPositiveDefinite)
        );
        let z = SVector::<f64, 1>::new(1.0);
        let r = SMatrix::<f64, 1, 1>::new(1.0);
        let h = |x: &SVector<f64, 2>| SVector::<f64, 1>::new(x[0]);
        assert_eq!(
            ukf.update(h, &z, &r, sub_residual),
            Err(Divergence::NotPositiveDefinite)
        );
        assert_eq!(ukf.status(), Err(Divergence::NotPositiveDefinite));
        // state untouched on failure
        assert_eq!(ukf.p, bad);
        // an innovation covariance that is not PD (negative R)
        ukf.p = SMatrix::identity();
        let rneg = SMatrix::<f64, 1, 1>::new(-5.0);
        assert_eq!(
            ukf.update(h, &z, &rneg, sub_residual),
            Err(Divergence::NotPositiveDefinite)
        );
        assert_eq!(ukf.p, SMatrix::<f64, 2, 2>::identity());
    }

    #[test]
    fn nan_is_non_finite_divergence() {
        let x0 = SVector::<f64, 2>::new(1.0, 2.0);
        let mut ukf = Ukf::new(x0, SMatrix::identity(), &params(1.0)).unwrap();
        let r = SMatrix::<f64, 1, 1>::new(1.0);
        let h = |x: &SVector<f64, 2>| SVector::<f64, 1>::new(x[0]);
        let z = SVector::<f64, 1>::new(f64::NAN);
        assert_eq!(
            ukf.update(h, &z, &r, sub_residual),
            Err(Divergence::NonFinite)
        );
        assert_eq!(ukf.x, x0);
        let z = SVector::<f64, 1>::new(1.0);
        let hnan = |_: &SVector<f64, 2>| SVector::<f64, 1>::new(f64::NAN);
        assert_eq!(
            ukf.update(hnan, &z, &r, sub_residual),
            Err(Divergence::NonFinite)
        );
        let finf = |x: &SVector<f64, 2>| x * f64::INFINITY;
        assert_eq!(
            ukf.predict(finf, &SMatrix::zeros()),
            Err(Divergence::NonFinite)
        );
        let qnan = SMatrix::<f64, 2, 2>::from_element(f64::NAN);
        assert_eq!(ukf.predict(|x| *x, &qnan), Err(Divergence::NonFinite));
        assert_eq!(ukf.x, x0);
        assert!(ukf.status().is_ok());
        assert_eq!(
            format!("{}", Divergence::NonFinite),
            "non-finite filter state"
        );
    }

    #[test]
    fn invalid_params_rejected() {
        let x0 = SVector::<f64, 2>::zeros();
        assert!(Ukf::new(x0, SMatrix::identity(), &params(0.0)).is_err());
        let p = UkfParams {
            alpha: 1.0,
            beta: 2.0,
            kappa: -2.0,
        };
        assert!(Ukf::new(x0, SMatrix::identity(), &p).is_err());
    }
}
