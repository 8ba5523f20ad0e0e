//! The state space of the filter: [`ManifoldState`] (a state with an N-dimensional tangent
//! space, `retract` / `local` maps between the two), its plain vector-space instance, and the
//! attitude chart shared by every filter state with a quaternion: [`quat_retract`] /
//! [`quat_local`], a body-frame rotation-vector error `q = q_ref (x) exp(dtheta)` (Cheon & Kim
//! 2007), built on the exponential / logarithm maps of [`crate::math::quat`].

use nalgebra::SVector;

use crate::math::{quat_exp, quat_log, Quat, Vec3};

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
