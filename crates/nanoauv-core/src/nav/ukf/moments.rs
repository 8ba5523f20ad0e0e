//! The weighted mean and the (unweighted, lower-triangle) sum of outer products of the
//! propagated sigma points, for the states the time update's fast path
//! ([`Ukf::predict_with_deviations`](super::Ukf::predict_with_deviations), at most `TILE_MAX`
//! dimensions with a single-step mean) does not take: see the [`super`] module docs for the
//! relative-to-point-0 form.

use nalgebra::{SMatrix, SVector};

use super::{Divergence, ManifoldState};
use crate::math::linalg::{all_finite, column, syrk_lower_every_other, syrk_lower_pair};

/// The mean `x_bar`, the lower triangle of the unweighted sum of outer products of the
/// deviations and the mean offset `d_bar` (`x_bar = y0 (+) d_bar` for the single-step mean),
/// for the last step of the time update (`Ukf::finish_predict`: weighting, `Q`, mirror).
pub(super) type Moments<S, const N: usize> = (S, SMatrix<f64, N, N>, SVector<f64, N>);

/// The moments of the time update from the deviations `devs` of the active columns, the
/// sigma-offset factor `l`, the propagated centre `y0` and the sigma weight `wi`, for every
/// state: the passive
/// columns `+-c_j` are stacked after the deviations into `D+` and `D-`, the (Gauss-Newton)
/// mean is taken and `P` sums `D+ D+^T + D- D-^T` ([`syrk_lower_pair`]).
pub(super) fn moments_general<S: ManifoldState<N>, const N: usize>(
    devs: &[[SVector<f64, N>; 2]],
    l: &SMatrix<f64, N, N>,
    y0: &S,
    wi: f64,
) -> Result<Moments<S, N>, Divergence> {
    let active = devs.len();
    let exact = S::MEAN_ITERATIONS <= 1;
    let mut dp = SMatrix::<f64, N, N>::zeros();
    let mut dm = SMatrix::<f64, N, N>::zeros();
    for (j, [a, b]) in devs.iter().enumerate() {
        dp.set_column(j, a);
        dm.set_column(j, b);
    }
    // passive tail: the deviations are the offsets themselves
    for j in active..N {
        let c = column(l, j);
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
            let e0 = mean.local(y0);
            let mut acc = SVector::<f64, N>::zeros();
            for j in 0..N {
                acc += mean.local(&y0.retract(&column(&dp, j))) - e0;
                acc += mean.local(&y0.retract(&column(&dm, j))) - e0;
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
        syrk_lower_pair(&mut p, &dp, &dm);
        d_bar
    } else {
        let e0 = mean.local(y0);
        let mut d_bar2 = SVector::<f64, N>::zeros();
        for j in 0..N {
            let a = mean.local(&y0.retract(&column(&dp, j))) - e0;
            let b = mean.local(&y0.retract(&column(&dm, j))) - e0;
            dp.set_column(j, &a);
            dm.set_column(j, &b);
            d_bar2 += a + b;
        }
        syrk_lower_pair(&mut p, &dp, &dm);
        d_bar2 * wi
    };
    Ok((mean, p, d_bar2))
}

/// The moments of the single-step time update of a state of more than `TILE_MAX` dimensions
/// (the MAINS filter's 17) from the deviations `devs` of the active columns, the sigma-offset factor
/// `l` and the propagated centre `y0`: bitwise [`moments_general`] (which
/// stacks the `+` deviations with the passive columns `+c_j` into `D+`, the `-` ones with
/// `-c_j` into `D-`, and sums `P = D+ D+^T + D- D-^T` as two column-ordered sums,
/// [`syrk_lower_pair`]), without the copies and with the register-tiled kernel
/// ([`syrk_lower_every_other`], which reads the deviations in place). The same sums in the
/// same order: each of the two is accumulated from zero over the active columns and then
/// over the passive columns `j` in increasing order, whose products are taken only where
/// they can be non-zero, at rows and columns `>= j` (`c_j` is a column of the
/// lower-triangular `l`, exactly zero above row `j`; adding a zero product leaves a sum that
/// started from `+0` unchanged, and `(-a)(-b) = a b` exactly), and the two are added last.
#[inline]
pub(super) fn moments_wide<S: ManifoldState<N>, const N: usize>(
    devs: &[[SVector<f64, N>; 2]],
    l: &SMatrix<f64, N, N>,
    y0: &S,
    wi: f64,
) -> Moments<S, N> {
    let active = devs.len();
    let mut d_bar = SVector::<f64, N>::zeros();
    for [a, b] in devs {
        d_bar += a + b;
    }
    d_bar *= wi;
    let mean = y0.retract(&d_bar);
    let mut sums = [SMatrix::<f64, N, N>::zeros(); 2];
    for (sign, s) in sums.iter_mut().enumerate() {
        syrk_lower_every_other(s, devs, sign);
        for j in active..N {
            for k in j..N {
                for i in k..N {
                    s[(i, k)] += l[(i, j)] * l[(k, j)];
                }
            }
        }
    }
    // (whole matrices: the upper triangles are zero)
    let [p, minus] = sums;
    (mean, p + minus, d_bar)
}
