//! Common output of the navigation filters and the divergence result.

use crate::math::{Quat, Vec3, Vec6};

/// Navigation solution: NED position, attitude q_b^n and body velocity nu = [u, v, w, p, q, r].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavEstimate {
    /// NED position (m).
    pub pos_n: Vec3,
    /// Attitude q_b^n (body to NED).
    pub q: Quat,
    /// Generalised body velocity [u, v, w] (m/s) and [p, q, r] (rad/s).
    pub nu: Vec6,
}

impl NavEstimate {
    /// Estimate at rest, level, heading north, at `pos_n`.
    pub fn at_rest(pos_n: Vec3) -> Self {
        NavEstimate {
            pos_n,
            q: Quat::identity(),
            nu: Vec6::zeros(),
        }
    }
}

/// Why a filter step failed. A divergence is a result of a run (a crash), not an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Divergence {
    /// The state, the covariance, a measurement or the innovation is not finite.
    NonFinite,
    /// A covariance (state `P` or innovation `S`) failed its Cholesky factorisation.
    NotPositiveDefinite,
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Divergence::NonFinite => write!(f, "non-finite filter state"),
            Divergence::NotPositiveDefinite => write!(f, "covariance not positive definite"),
        }
    }
}

impl std::error::Error for Divergence {}
