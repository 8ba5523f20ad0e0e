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
//! tangent-space deviations from the propagated centre point, as `+j` / `-j` column pairs, in a
//! fixed-size work space held by the filter (with the sigma-offset factor and the offsets
//! themselves: written before they are read in every step, so that no step zero-fills or
//! copies them); everything else is in fixed-size stack matrices. Per-step code does not
//! allocate.
//!
//! Failures are reported as [`Divergence`] (a result of the run, not an error): a non-finite
//! state, covariance, measurement or innovation gives [`Divergence::NonFinite`], a failed
//! Cholesky factorisation of `P` or `S` gives [`Divergence::NotPositiveDefinite`]. On failure
//! the filter state is left unchanged.
//!
//! ## Rooms
//! `weights.rs` (UT parameters and weights, weighted mean), `manifold.rs` (the state space and
//! the attitude chart), `moments.rs` (the time update's mean and outer-product sums for the
//! states its fast path does not take), this file (the filter steps: new, status, predict,
//! update), `tests.rs`;
//! the dense kernels (Cholesky factor, solves, rank-k updates) are in [`crate::math::linalg`],
//! the quaternion exponential / logarithm maps in [`crate::math::quat`].

use nalgebra::{Cholesky, SMatrix, SVector};

use crate::error::Result;
use crate::math::linalg::{
    all_finite, back_substitute_lt, chol_lower_scaled, chol_lower_scaled_into, chol_solve_right,
    column, mirror_lower, scale_add_outer, sub_product_nt, symmetrise, syrk_lower_pairs, TILE_MAX,
};

pub use super::estimate::Divergence;
pub use manifold::{quat_local, quat_retract, ManifoldState};
pub use weights::{weighted_mean, UkfParams, UtWeights};

mod manifold;
mod moments;
mod weights;

use moments::{moments_general, moments_wide};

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
    /// Normalised innovation squared `nu^T S^-1 nu` of the last successful measurement update
    /// (NaN before the first); see [`Ukf::last_nis`].
    nis: f64,
    /// Work space of the time update (no meaning between steps).
    work: Work<N>,
}

/// Work space of [`Ukf::predict_with_deviations`]: every entry it reads is written earlier in
/// the same step. Held in the filter so that a step neither zero-fills nor copies these
/// arrays (a few kilobytes: the calls to `memset` / `memcpy` were a visible share of the step).
#[derive(Debug, Clone)]
struct Work<const N: usize> {
    /// Sigma-offset factor `L = chol((N + lambda) P)`.
    l: SMatrix<f64, N, N>,
    /// Sigma offsets `+c_j`, `-c_j` of the active (non-passive) columns of `L`.
    offsets: [[SVector<f64, N>; 2]; N],
    /// Their propagated deviations from the propagated centre.
    devs: [[SVector<f64, N>; 2]; N],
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
        Ok(Ukf {
            x: x0,
            p: p0,
            w,
            nis: f64::NAN,
            work: Work {
                l: SMatrix::zeros(),
                offsets: [[SVector::zeros(); 2]; N],
                devs: [[SVector::zeros(); 2]; N],
            },
        })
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

    /// Normalised innovation squared of the last successful measurement update,
    /// `NIS = nu^T S^-1 nu = |L_S^-1 nu|^2` with `S = L_S L_S^T` the innovation covariance
    /// (Bar-Shalom, Li & Kirubarajan 2001, §5.4.2): chi-square with `M` degrees of freedom for
    /// a consistent filter. NaN before the first update; a failed update leaves it unchanged.
    #[inline]
    pub fn last_nis(&self) -> f64 {
        self.nis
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
        // (the checks and the factor of `sigma_offsets`, into the work space)
        if !all_finite(&self.p) || !self.x.is_finite() {
            return Err(Divergence::NonFinite);
        }
        let Work { l, offsets, devs } = &mut self.work;
        if !chol_lower_scaled_into(&self.p, self.w.gamma * self.w.gamma, N, l) {
            return Err(Divergence::NotPositiveDefinite);
        }
        let y0 = f(&self.x);
        if !y0.is_finite() {
            return Err(Divergence::NonFinite);
        }
        let active = N - K.min(N);
        // sigma offsets +c_j, -c_j and their propagated deviations from the propagated centre
        for (j, pair) in offsets.iter_mut().enumerate().take(active) {
            let c = column(l, j);
            *pair = [c, -c];
        }
        deviations(
            &self.x,
            &y0,
            offsets[..active].as_flattened(),
            devs[..active].as_flattened_mut(),
        );
        let (l, devs) = (&*l, &devs[..active]);
        let exact = S::MEAN_ITERATIONS <= 1;
        let wi = self.w.wi;
        let (mean, mut p, d_bar) = if exact && N <= TILE_MAX {
            // Single-step mean straight from the deviations (a non-finite deviation makes the
            // mean and the matching diagonal entry of the covariance non-finite, which the
            // final check catches); the passive-tail pairs +-c sum to exactly zero.
            let mut d_bar = SVector::<f64, N>::zeros();
            for [a, b] in devs {
                d_bar += a + b;
            }
            d_bar *= wi;
            let mean = y0.retract(&d_bar);
            let mut p = SMatrix::<f64, N, N>::zeros();
            // (the columns +d_0, -d_0, +d_1, ... in place)
            syrk_lower_pairs(&mut p, devs);
            // passive tail: (+c)(+c)^T + (-c)(-c)^T = 2 c c^T, nonzero in the trailing block
            for j in active..N {
                for k in active..N {
                    for i in k..N {
                        p[(i, k)] += 2.0 * (l[(i, j)] * l[(k, j)]);
                    }
                }
            }
            (mean, p, d_bar)
        } else if exact {
            moments_wide(devs, l, &y0, wi)
        } else {
            moments_general(devs, l, &y0, wi)?
        };
        self.finish_predict(mean, &mut p, &d_bar, q)
    }

    /// Last step of the time update: `P = W_i sum (outer products) + c0 d_bar d_bar^T + Q` from
    /// the accumulated lower triangle `p` (outer products, unweighted) and the mean offset
    /// `d_bar`, mirrored; the new state is taken only if everything is finite.
    #[inline]
    fn finish_predict(
        &mut self,
        mean: S,
        p: &mut SMatrix<f64, N, N>,
        d_bar: &SVector<f64, N>,
        q: &SMatrix<f64, N, N>,
    ) -> std::result::Result<(), Divergence> {
        // (whole columns; the upper triangle is then overwritten by the mirrored lower one)
        scale_add_outer(p, self.w.wi, d_bar, self.w.c0, q);
        mirror_lower(p);
        if !mean.is_finite() || !all_finite(p) {
            return Err(Divergence::NonFinite);
        }
        self.x = mean;
        self.p = *p;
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
        let mut lb = SMatrix::<f64, B, B>::zeros();
        if !chol_lower_scaled_into(&pbb, g2, B, &mut lb) {
            return Err(Divergence::NotPositiveDefinite);
        }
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
        let t = back_substitute_lt(&lb, &diff);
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
        // K = Pxz S^-1 = Pxz L^-T L^-1 with S = L L^T
        let mut ls = SMatrix::<f64, M, M>::zeros();
        if !chol_lower_scaled_into(szz, 1.0, M, &mut ls) {
            return Err(Divergence::NotPositiveDefinite);
        }
        let k = chol_solve_right(&ls, pxz);
        let x_new = self.x.retract(&(k * nu));
        // P - Pxz K^T by whole columns (vectorised; the upper triangle is then overwritten
        // by the mirrored lower one)
        let mut p_new = self.p;
        sub_product_nt(&mut p_new, pxz, &k);
        mirror_lower(&mut p_new);
        if !x_new.is_finite() || !all_finite(&p_new) {
            return Err(Divergence::NonFinite);
        }
        // NIS = |L_S^-1 nu|^2 (forward substitution)
        let mut y = [0.0f64; M];
        let mut nis = 0.0;
        for i in 0..M {
            let mut v = nu[i];
            for k in 0..i {
                v -= ls[(i, k)] * y[k];
            }
            y[i] = v / ls[(i, i)];
            nis += y[i] * y[i];
        }
        self.x = x_new;
        self.p = p_new;
        self.nis = nis;
        Ok(())
    }
}

/// Plain subtraction residual (no wrapping).
#[inline]
pub fn sub_residual<const M: usize>(a: &SVector<f64, M>, b: &SVector<f64, M>) -> SVector<f64, M> {
    a - b
}

#[cfg(test)]
mod tests;
