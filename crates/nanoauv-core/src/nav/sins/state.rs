//! The SINS filter state: [`SinsState`] `[nu1, q_b^n, b_a, b_g, eta1]`, its 15-dimensional
//! tangent layout (the `I_*` block indices; table in the [`super`] module docs) and the
//! manifold maps (vector blocks add, attitude by [`quat_retract`] / [`quat_local`]), and its
//! lane form `SinsLanes` (one state, or four sigma points side by side).

use nalgebra::{SMatrix, SVector};

use crate::math::{Quat, Vec3};
use crate::nav::aiding::NedPositionState;
use crate::nav::ukf::{quat_local, quat_retract, ManifoldState};

/// Tangent dimension of the SINS state.
pub const SINS_DIM: usize = 15;

/// 15x15 matrix.
pub type Mat15 = SMatrix<f64, SINS_DIM, SINS_DIM>;
/// 15-vector.
pub type Vec15 = SVector<f64, SINS_DIM>;

/// First tangent index of the body velocity nu1.
pub const I_NU1: usize = 0;
/// First tangent index of the attitude error.
pub const I_ATT: usize = 3;
/// First tangent index of the accelerometer bias.
pub const I_BA: usize = 6;
/// First tangent index of the gyroscope bias.
pub const I_BG: usize = 9;
/// First tangent index of the NED position (the passive tail, see the module docs).
pub const I_POS: usize = 12;
/// Number of trailing passive tangent coordinates (the position).
pub(super) const PASSIVE_TAIL: usize = SINS_DIM - I_POS;

/// Full SINS state (see the module documentation for the tangent layout).
#[derive(Debug, Clone, PartialEq)]
pub struct SinsState {
    /// Body velocity nu1 (m/s).
    pub nu1: Vec3,
    /// NED position eta1 (m).
    pub pos_n: Vec3,
    /// Attitude q_b^n.
    pub q: Quat,
    /// Accelerometer bias (m/s^2).
    pub b_a: Vec3,
    /// Gyroscope bias (rad/s).
    pub b_g: Vec3,
}

/// The 3-vector block of `dx` starting at index `i`.
#[inline]
pub(super) fn seg(dx: &Vec15, i: usize) -> Vec3 {
    Vec3::new(dx[i], dx[i + 1], dx[i + 2])
}

impl ManifoldState<SINS_DIM> for SinsState {
    // One Gauss-Newton step: the attitude spread of the sigma points is a few degrees at most,
    // where the tangent-space mean about the centre point differs from the iterated
    // (Cheon 2007) mean by a second-order term far below the attitude noise; three iterations
    // cost 3x the quaternion exp/log work of the whole predict step.
    const MEAN_ITERATIONS: usize = 1;

    #[inline]
    fn retract(&self, dx: &Vec15) -> Self {
        SinsState {
            nu1: self.nu1 + seg(dx, I_NU1),
            pos_n: self.pos_n + seg(dx, I_POS),
            q: quat_retract(&self.q, &seg(dx, I_ATT)),
            b_a: self.b_a + seg(dx, I_BA),
            b_g: self.b_g + seg(dx, I_BG),
        }
    }

    #[inline]
    fn local(&self, other: &Self) -> Vec15 {
        let mut d = Vec15::zeros();
        let a = quat_local(&self.q, &other.q);
        let s = d.as_mut_slice();
        for i in 0..3 {
            s[I_NU1 + i] = other.nu1[i] - self.nu1[i];
            s[I_ATT + i] = a[i];
            s[I_BA + i] = other.b_a[i] - self.b_a[i];
            s[I_BG + i] = other.b_g[i] - self.b_g[i];
            s[I_POS + i] = other.pos_n[i] - self.pos_n[i];
        }
        d
    }

    #[inline]
    #[allow(clippy::eq_op)] // v - v is the branch-free finiteness test
    fn is_finite(&self) -> bool {
        // branch-free: v - v is 0 for finite v, NaN otherwise
        let q = self.q.quaternion();
        let z = |v: &Vec3| (v.x - v.x) + (v.y - v.y) + (v.z - v.z);
        let t = z(&self.nu1)
            + z(&self.pos_n)
            + z(&self.b_a)
            + z(&self.b_g)
            + ((q.w - q.w) + (q.i - q.i) + (q.j - q.j) + (q.k - q.k));
        t == 0.0
    }
}

impl NedPositionState<SINS_DIM> for SinsState {
    const I_POS: usize = I_POS;

    #[inline]
    fn pos_n(&self) -> &Vec3 {
        &self.pos_n
    }
}

/// [`SinsState`] in lane form: one state (`T = f64`) or four sigma points side by side
/// (`T = F64x4`); quaternion `[w, x, y, z]`.
#[derive(Debug, Clone, Copy)]
pub(super) struct SinsLanes<T> {
    pub(super) nu1: [T; 3],
    pub(super) q: [T; 4],
    pub(super) b_a: [T; 3],
    pub(super) b_g: [T; 3],
    pub(super) pos: [T; 3],
}

impl SinsLanes<f64> {
    #[inline(always)]
    pub(super) fn of(x: &SinsState) -> Self {
        let q = x.q.quaternion();
        Self {
            nu1: [x.nu1.x, x.nu1.y, x.nu1.z],
            q: [q.w, q.i, q.j, q.k],
            b_a: [x.b_a.x, x.b_a.y, x.b_a.z],
            b_g: [x.b_g.x, x.b_g.y, x.b_g.z],
            pos: [x.pos_n.x, x.pos_n.y, x.pos_n.z],
        }
    }

    #[inline(always)]
    pub(super) fn state(&self) -> SinsState {
        let [w, i, j, k] = self.q;
        SinsState {
            nu1: Vec3::from(self.nu1),
            pos_n: Vec3::from(self.pos),
            q: Quat::new_unchecked(nalgebra::Quaternion::new(w, i, j, k)),
            b_a: Vec3::from(self.b_a),
            b_g: Vec3::from(self.b_g),
        }
    }
}
