//! Parameters and weights of the scaled unscented transform (Julier 2002; Wan & van der Merwe
//! 2000), and the weighted (Karcher / Gauss-Newton) mean of manifold states.
//!
//! `lambda = alpha^2 (N + kappa) - N`, `W_m0 = lambda / (N + lambda)`,
//! `W_c0 = W_m0 + 1 - alpha^2 + beta`, `W_i = 1 / (2 (N + lambda))`; see the numerical form in
//! the [`super`] module docs for why the filter uses `c0 = beta - alpha^2` instead of `W_c0`.

use nalgebra::SVector;
use serde::{Deserialize, Serialize};

use super::manifold::ManifoldState;
use crate::error::{check_nonnegative, check_range, Result};

/// Parameters of the scaled unscented transform.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct UkfParams {
    /// Spread of the sigma points, (0, 1]. Paper: 1 for the SINS filter, 1e-3 for the HMM filter.
    #[schemars(extend("x-unit" = "1"), range(min = 1e-6, max = 1.0))]
    pub alpha: f64,
    /// Prior-distribution parameter, 2 is optimal for Gaussians.
    #[schemars(extend("x-unit" = "1"), transform = crate::error::schema_nonnegative)]
    pub beta: f64,
    /// Secondary scaling parameter; `N + kappa` must be > 0.
    #[schemars(extend("x-unit" = "1", "x-constraint" = "N + kappa > 0 for the filter's state dimension N"), range(min = -1e3, max = 1e3))]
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
    /// `N + kappa > 0` is checked by [`super::Ukf::new`], where N is known.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_range(&format!("{prefix}.alpha"), self.alpha, 1e-6, 1.0)?;
        check_nonnegative(&format!("{prefix}.beta"), self.beta)?;
        check_range(&format!("{prefix}.kappa"), self.kappa, -1e3, 1e3)?;
        Ok(())
    }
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
