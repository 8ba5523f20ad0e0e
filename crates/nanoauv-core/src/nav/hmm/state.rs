//! The HMM filter state: [`HmmState`] `[nu1, nu2, eta1, q_b^n, u_c, v_c]`, its 14-dimensional
//! tangent layout (the `I_*` block indices; see the [`super`] module docs), the manifold maps,
//! and its lane form `HmmLanes` (one state, or four sigma points side by side).

use nalgebra::{SMatrix, SVector, Vector2};

use crate::math::{Quat, Vec3, Vec6};
use crate::nav::aiding::NedPositionState;
use crate::nav::ukf::{quat_local, quat_retract, ManifoldState};

/// Dimension of the HMM error state.
pub const HMM_DIM: usize = 14;

/// Error-state vector of the HMM filter.
pub type HmmVec = SVector<f64, HMM_DIM>;
/// Error-state covariance of the HMM filter.
pub type HmmMat = SMatrix<f64, HMM_DIM, HMM_DIM>;

/// First tangent index of the body linear velocity nu1.
pub const I_NU1: usize = 0;
/// First tangent index of the body angular rate nu2.
pub const I_NU2: usize = 3;
/// First tangent index of the attitude error.
pub const I_ATT: usize = 6;
/// First tangent index of the horizontal water current (north; east follows).
pub const I_CUR: usize = 9;
/// First tangent index of the NED position (the passive tail, see the module docs).
pub const I_POS: usize = 11;
/// Number of trailing passive error-state components (the position).
pub(super) const PASSIVE_TAIL: usize = HMM_DIM - I_POS;

/// Full (manifold) state of the HMM filter.
#[derive(Debug, Clone, PartialEq)]
pub struct HmmState {
    /// Generalised body velocity [u, v, w, p, q, r] (m/s, rad/s).
    pub nu: Vec6,
    /// NED position (m).
    pub pos_n: Vec3,
    /// Attitude q_b^n.
    pub q: Quat,
    /// Horizontal NED current [u_c, v_c] (m/s).
    pub current_ne: Vector2<f64>,
}

impl ManifoldState<HMM_DIM> for HmmState {
    // alpha = 1e-3 puts the sigma points within 1e-3 sigma of the mean: the single-step
    // tangent-space mean is exact to rounding there (see SinsState for the reasoning).
    const MEAN_ITERATIONS: usize = 1;

    #[inline]
    fn retract(&self, dx: &HmmVec) -> Self {
        // plain element arithmetic on the contiguous storage (no view iterators)
        let d = dx.as_slice();
        let dth = Vec3::new(d[I_ATT], d[I_ATT + 1], d[I_ATT + 2]);
        let n = &self.nu;
        Self {
            nu: Vec6::new(
                n[0] + d[0],
                n[1] + d[1],
                n[2] + d[2],
                n[3] + d[3],
                n[4] + d[4],
                n[5] + d[5],
            ),
            pos_n: Vec3::new(
                self.pos_n.x + d[I_POS],
                self.pos_n.y + d[I_POS + 1],
                self.pos_n.z + d[I_POS + 2],
            ),
            q: quat_retract(&self.q, &dth),
            current_ne: Vector2::new(
                self.current_ne.x + d[I_CUR],
                self.current_ne.y + d[I_CUR + 1],
            ),
        }
    }

    #[inline]
    fn local(&self, other: &Self) -> HmmVec {
        let mut d = HmmVec::zeros();
        let a = quat_local(&self.q, &other.q);
        let s = d.as_mut_slice();
        for (si, (o, m)) in s.iter_mut().zip(other.nu.iter().zip(self.nu.iter())) {
            *si = o - m;
        }
        s[I_ATT] = a.x;
        s[I_ATT + 1] = a.y;
        s[I_ATT + 2] = a.z;
        s[I_CUR] = other.current_ne.x - self.current_ne.x;
        s[I_CUR + 1] = other.current_ne.y - self.current_ne.y;
        s[I_POS] = other.pos_n.x - self.pos_n.x;
        s[I_POS + 1] = other.pos_n.y - self.pos_n.y;
        s[I_POS + 2] = other.pos_n.z - self.pos_n.z;
        d
    }

    #[inline]
    #[allow(clippy::eq_op)] // v - v is the branch-free finiteness test
    fn is_finite(&self) -> bool {
        // branch-free: v - v is 0 for finite v, NaN otherwise (no quaternion log)
        let q = self.q.quaternion();
        let mut t = (q.w - q.w) + (q.i - q.i) + (q.j - q.j) + (q.k - q.k);
        for v in self
            .nu
            .iter()
            .chain(self.pos_n.iter())
            .chain(self.current_ne.iter())
        {
            t += v - v;
        }
        t == 0.0
    }
}

impl NedPositionState<HMM_DIM> for HmmState {
    const I_POS: usize = I_POS;

    #[inline]
    fn pos_n(&self) -> &Vec3 {
        &self.pos_n
    }
}

/// The HMM state in lane form (`T = f64` for one state, [`F64x4`](crate::math::lanes::F64x4) for four sigma points):
/// body velocity, attitude quaternion `[w, x, y, z]`, horizontal current, NED position.
#[derive(Debug, Clone, Copy)]
pub(super) struct HmmLanes<T> {
    pub(super) nu: [T; 6],
    pub(super) q: [T; 4],
    pub(super) current: [T; 2],
    pub(super) pos: [T; 3],
}

impl HmmLanes<f64> {
    pub(super) fn of(x: &HmmState) -> Self {
        let q = x.q.quaternion();
        Self {
            nu: std::array::from_fn(|k| x.nu[k]),
            q: [q.w, q.i, q.j, q.k],
            current: [x.current_ne.x, x.current_ne.y],
            pos: [x.pos_n.x, x.pos_n.y, x.pos_n.z],
        }
    }

    pub(super) fn state(&self) -> HmmState {
        let [w, i, j, k] = self.q;
        HmmState {
            nu: Vec6::from(self.nu),
            pos_n: Vec3::from(self.pos),
            q: Quat::new_unchecked(nalgebra::Quaternion::new(w, i, j, k)),
            current_ne: Vector2::new(self.current[0], self.current[1]),
        }
    }
}
