//! Position aiding shared by every navigation filter: the depth-sensor update (the paper's
//! unlabelled depth measurement model, Sec. Navigation Filter) and the USBL update (paper
//! `eq:usbl_simulation`), written once for any filter state with a NED position block
//! ([`NedPositionState`]).
//!
//! * Depth: `h(x) = k_p d + p0` (Pa) with `d` the NED down position, `R = depth_std_pa^2`.
//! * USBL: `h(x) = eta1` (NED position, m; lever arm neglected as in the paper),
//!   `R = (usbl_std_m * accuracy_m)^2 I` with `accuracy_m` the range-dependent fix accuracy
//!   supplied by the caller (`sensors::UsblModel::predicted_fix_std`).
//!
//! Both are linear in the position block, so they use [`Ukf::update_block`] on that block only
//! (`2 B + 1` evaluations of `h` for the `B`-dimensional block: 3 for depth, 7 for USBL).

use nalgebra::{SMatrix, SVector};

use super::estimate::Divergence;
use super::ukf::{sub_residual, ManifoldState, Ukf};
use crate::math::{Mat3, Vec3};

/// A filter state whose tangent space holds the NED position `eta1` (north, east, down; m) as
/// three consecutive coordinates starting at [`NedPositionState::I_POS`], with
/// `retract`/`local` adding/subtracting them (as every filter state here does).
pub trait NedPositionState<const N: usize>: ManifoldState<N> {
    /// First tangent index of the NED position (north; east and down follow).
    const I_POS: usize;

    /// NED position eta1 (m).
    fn pos_n(&self) -> &Vec3;
}

/// Constants of the depth and USBL updates (one per filter, built from its parameters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionAiding {
    /// Pressure per metre of depth `k_p` (Pa/m).
    pub k_p: f64,
    /// Surface pressure `p0` (Pa).
    pub p0: f64,
    /// Pressure measurement variance `depth_std_pa^2` (Pa^2).
    pub r_depth: f64,
    /// USBL base std `usbl_std_m` (m), multiplied by the caller's accuracy figure.
    pub usbl_std_m: f64,
    /// Refuse a USBL accuracy `<= 0` as [`Divergence::NonFinite`]. Kept per filter because the
    /// two filters' updates differed there before they were merged: the HMM filter refuses it
    /// (`true`), the SINS filter applies the update with `R = (usbl_std_m * accuracy_m)^2 I`
    /// (`false`; `R = 0` for a zero accuracy, which `UsblModel::predicted_fix_std` returns for
    /// a noise-free USBL close to the transponder).
    pub usbl_refuses_nonpositive_accuracy: bool,
}

impl PositionAiding {
    /// Aiding constants from the depth-sensor constants `k_p` (Pa/m), `p0` (Pa) and the noise
    /// parameters `depth_std_pa` (Pa), `usbl_std_m` (m).
    pub fn new(
        k_p: f64,
        p0: f64,
        depth_std_pa: f64,
        usbl_std_m: f64,
        usbl_refuses_nonpositive_accuracy: bool,
    ) -> Self {
        PositionAiding {
            k_p,
            p0,
            r_depth: depth_std_pa * depth_std_pa,
            usbl_std_m,
            usbl_refuses_nonpositive_accuracy,
        }
    }

    /// Depth update with the absolute pressure `p_pa` (Pa): `h = k_p d + p0`. Returns the
    /// innovation (Pa). A non-finite pressure is [`Divergence::NonFinite`] (filter untouched).
    pub fn update_depth<S: NedPositionState<N>, const N: usize>(
        &self,
        ukf: &mut Ukf<S, N>,
        p_pa: f64,
    ) -> Result<f64, Divergence> {
        if !p_pa.is_finite() {
            return Err(Divergence::NonFinite);
        }
        let (k_p, p0) = (self.k_p, self.p0);
        let z = SVector::<f64, 1>::new(p_pa);
        let r = SMatrix::<f64, 1, 1>::new(self.r_depth);
        // h depends only on the down position (tangent row I_POS + 2)
        let nu = ukf.update_block::<1, 1>(
            S::I_POS + 2,
            |x| SVector::<f64, 1>::new(k_p * x.pos_n().z + p0),
            &z,
            &r,
            sub_residual,
        )?;
        Ok(nu[0])
    }

    /// USBL update with the NED fix `fix_n` (m) and the range-dependent fix accuracy
    /// `accuracy_m` (e.g. `UsblModel::predicted_fix_std(range)`): `h = eta1`,
    /// `R = (usbl_std_m * accuracy_m)^2 I`. Returns the innovation (m). A non-finite fix or
    /// accuracy (and a non-positive accuracy where
    /// [`PositionAiding::usbl_refuses_nonpositive_accuracy`]) is [`Divergence::NonFinite`]
    /// (filter untouched).
    pub fn update_usbl<S: NedPositionState<N>, const N: usize>(
        &self,
        ukf: &mut Ukf<S, N>,
        fix_n: &Vec3,
        accuracy_m: f64,
    ) -> Result<Vec3, Divergence> {
        let accuracy_ok =
            accuracy_m.is_finite() && (accuracy_m > 0.0 || !self.usbl_refuses_nonpositive_accuracy);
        if !(fix_n.iter().all(|v| v.is_finite()) && accuracy_ok) {
            return Err(Divergence::NonFinite);
        }
        let s = self.usbl_std_m * accuracy_m;
        if !s.is_finite() {
            return Err(Divergence::NonFinite);
        }
        let r = Mat3::identity() * (s * s);
        // h depends only on the position block (tangent rows I_POS..I_POS + 3)
        ukf.update_block::<3, 3>(S::I_POS, |x| *x.pos_n(), fix_n, &r, sub_residual)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nav::ukf::UkfParams;

    /// A 4-state [velocity, n, e, d] vector state with the position at 1..4.
    #[derive(Debug, Clone)]
    struct VelPos(SVector<f64, 4>, Vec3);

    impl VelPos {
        fn new(v: SVector<f64, 4>) -> Self {
            VelPos(v, Vec3::new(v[1], v[2], v[3]))
        }
    }

    impl ManifoldState<4> for VelPos {
        const MEAN_ITERATIONS: usize = 1;
        fn retract(&self, dx: &SVector<f64, 4>) -> Self {
            VelPos::new(self.0 + dx)
        }
        fn local(&self, other: &Self) -> SVector<f64, 4> {
            other.0 - self.0
        }
    }

    impl NedPositionState<4> for VelPos {
        const I_POS: usize = 1;
        fn pos_n(&self) -> &Vec3 {
            &self.1
        }
    }

    fn filter() -> Ukf<VelPos, 4> {
        let x0 = VelPos::new(SVector::<f64, 4>::new(0.5, 1.0, 2.0, 10.0));
        let mut p0 = SMatrix::<f64, 4, 4>::identity() * 0.25;
        p0[(3, 0)] = 0.05; // velocity-depth correlation: the update must move the velocity too
        p0[(0, 3)] = 0.05;
        Ukf::new(x0, p0, &UkfParams::default()).unwrap()
    }

    #[test]
    fn depth_and_usbl_are_the_linear_kalman_updates() {
        let a = PositionAiding::new(1e4, 1e5, 2500.0, 1.0, true);
        // depth 1 m deeper than the estimate: scalar KF on h = k_p e_d
        let mut u = filter();
        let (p, x) = (u.p, u.x.0);
        let nu = a.update_depth(&mut u, 1e4 * 11.0 + 1e5).unwrap();
        assert!((nu - 1e4).abs() < 1e-6);
        let h = SMatrix::<f64, 1, 4>::new(0.0, 0.0, 0.0, 1e4);
        let s = (h * p * h.transpose())[(0, 0)] + a.r_depth;
        let k = p * h.transpose() / s;
        assert!((u.x.0 - (x + k * nu)).norm() < 1e-9);
        assert!((u.p - (p - k * h * p)).norm() < 1e-9);
        assert!((u.x.0[0] - x[0]).abs() > 1e-3);
        // USBL: 3x3 KF on h = eta1
        let mut u = filter();
        let fix = Vec3::new(1.5, 1.0, 9.0);
        let nu = a.update_usbl(&mut u, &fix, 0.5).unwrap();
        let h =
            SMatrix::<f64, 3, 4>::new(0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        let s = h * p * h.transpose() + Mat3::identity() * 0.25;
        let k = p * h.transpose() * s.try_inverse().unwrap();
        assert!((u.x.0 - (x + k * nu)).norm() < 1e-9);
        assert!((u.p - (p - k * h * p)).norm() < 1e-9);
    }

    #[test]
    fn invalid_inputs_leave_the_filter_untouched() {
        for refuses in [true, false] {
            let a = PositionAiding::new(1e4, 1e5, 2500.0, 1.0, refuses);
            let mut u = filter();
            let before = (u.x.0, u.p);
            assert_eq!(a.update_depth(&mut u, f64::NAN), Err(Divergence::NonFinite));
            let z = Vec3::new(1.0, 2.0, 10.0);
            let nan = Vec3::new(f64::NAN, 0.0, 0.0);
            assert_eq!(a.update_usbl(&mut u, &nan, 1.0), Err(Divergence::NonFinite));
            assert_eq!(
                a.update_usbl(&mut u, &z, f64::INFINITY),
                Err(Divergence::NonFinite)
            );
            assert_eq!((u.x.0, u.p), before);
            // the one per-filter difference: a zero accuracy
            assert_eq!(a.update_usbl(&mut u, &z, 0.0).is_err(), refuses);
        }
    }
}
