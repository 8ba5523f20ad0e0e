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
    /// A navigation state from its 13 components `[n, e, d, qw, qx, qy, qz, u, v, w, p, q, r]`
    /// (NED m, the unit quaternion q_b^n scalar first, body m/s and rad/s), e.g. the initial
    /// state of a replay; `name` names the value in errors. The quaternion must have unit norm
    /// to 1e-6; see [`unit_quat`] for when it is renormalised.
    pub fn from_components(name: &str, v: &[f64]) -> crate::error::Result<Self> {
        use crate::error::NanoauvError;
        if v.len() != 13 || v.iter().any(|x| !x.is_finite()) {
            return Err(NanoauvError::param(
                name,
                "must be 13 finite numbers: n, e, d, qw, qx, qy, qz, u, v, w, p, q, r",
            ));
        }
        let q = nalgebra::Quaternion::new(v[3], v[4], v[5], v[6]);
        if (q.norm() - 1.0).abs() > 1e-6 {
            return Err(NanoauvError::param(
                name,
                format!(
                    "the attitude quaternion must have unit norm, got {}",
                    q.norm()
                ),
            ));
        }
        Ok(NavEstimate {
            pos_n: Vec3::new(v[0], v[1], v[2]),
            q: unit_quat(q),
            nu: Vec6::new(v[7], v[8], v[9], v[10], v[11], v[12]),
        })
    }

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

/// The unit quaternion of `q`: taken as given when its norm is 1 to a few ulps (a quaternion
/// written out by the simulator is read back bit for bit), renormalised otherwise.
pub fn unit_quat(q: nalgebra::Quaternion<f64>) -> Quat {
    if (q.norm() - 1.0).abs() <= 4.0 * f64::EPSILON {
        Quat::new_unchecked(q)
    } else {
        Quat::new_normalize(q)
    }
}
