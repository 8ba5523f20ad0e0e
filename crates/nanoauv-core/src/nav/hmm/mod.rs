//! UKF with the hydrodynamic motion model (HMM, Fossen) as prediction model (paper `eq:fossen`;
//! docs/models.md §6.3 "HMM UKF and Mahony AHRS").
//!
//! State `x = [nu1, nu2, eta1, q_b^n, u_c, v_c]`: body linear velocity (m/s, over ground), body
//! angular rate (rad/s), NED position (m), attitude quaternion and the horizontal NED water
//! current (m/s; random walk, heave current neglected as in the paper). The UKF works on the
//! 14-dimensional error state
//!
//! ```text
//! dx = [d_nu1 (0..3), d_nu2 (3..6), d_theta (6..9), d_u_c (9), d_v_c (10), d_eta1 (11..14)]
//! ```
//!
//! The order is chosen for cost (the filter is the same UKF in any order up to the choice of the
//! UT square root: the sigma points are drawn from the lower Cholesky factor of the covariance
//! in THIS order, and every Cholesky factor is a valid UT square root): the position is last
//! because it is *passive* in the process model (it enters neither `nu_dot` nor its own
//! increment `C_b^n nu1 dt`), so its Cholesky columns `[0; d]` propagate to exactly
//! `f(x) (+) [0; d]` and are not evaluated ([`Ukf::predict_with_passive_tail`]). The
//! measurement updates draw their sigma points from the Cholesky factor with the measured block
//! ordered first ([`Ukf::update_block`]: 7 AHRS points on the attitude block instead of 29).
//!
//! where `d_theta` is a body-frame rotation vector, `q = q_ref (x) exp(d_theta)` (Cheon 2007
//! treatment of the quaternion: 3-vector in the sigma points, quaternion mean on the manifold, see
//! [`crate::nav::ukf`]).
//!
//! **Prediction** (paper `eq:fossen`, explicit Euler as the paper) with the generalised force `tau`
//! and the trim applied by the actuators as input and the NOMINAL hydrodynamic model:
//!
//! ```text
//! nu_{k+1}   = nu_k + dt * nu_dot(nu_k, q_k, tau, trim, v_c = [u_c, v_c, 0], v_c_dot = 0)
//! eta1_{k+1} = eta1_k + dt * C_b^n(q_k) nu1_k
//! q_{k+1}    = q_k (x) exp(dt * nu2_k / 2)     (Lie-group Euler step of q_dot = T_q(q) nu2;
//!                                                first-order identical to the paper's Euler step
//!                                                followed by renormalisation, stays unit-norm)
//! u_c, v_c   constant (random walk)
//! ```
//!
//! **Process noise.** The paper's table 1 gives the HMM process-noise "std" in the units of the
//! states themselves (m/s, rad/s, m, deg), i.e. a per-step increment of a discrete random walk
//! at the filter rate of 100 Hz. We implement exactly that at 100 Hz and keep it meaningful at
//! other rates by scaling with the step length: `Q_k = diag(sigma_i^2) * dt / DT_REF`,
//! `DT_REF = 0.01 s` (equivalently a continuous white-noise PSD `sigma_i^2 / DT_REF`). At 100 Hz
//! this gives e.g. a position random walk of 0.1 m/sqrt(s) and a current random walk of
//! 0.01 m/s/sqrt(s), which make the table-1 numbers sensible (per-second stds would make the
//! current estimate far too stiff to follow the Gauss-Markov current of paper
//! `eq:water_current_simulation`).
//!
//! **Updates**
//! - AHRS (external Mahony filter, [`crate::nav::MahonyAhrs`]; the paper's unlabelled AHRS
//!   measurement model): `h(x) = Euler(q)` (ZYX, Fossen 2011 eq. 2.44-2.46). Near +-pi the
//!   measured and predicted heading (and roll) can have different signs (paper remark, Nitsch
//!   2021b): the sigma-point predictions are unwrapped around the prior mean's angles before
//!   averaging and the innovation is wrapped to [-pi, pi).
//! - Depth: `h(x) = k_p d + p0` (Pa), the paper's unlabelled depth measurement model.
//! - USBL: `h(x) = eta1` (lever arms neglected, paper `eq:usbl_simulation`), with the
//!   range-dependent `R = (sigma_USBL * s)^2 I` where `s` is the USBL accuracy figure at the
//!   current range (see `sensors::UsblModel::predicted_fix_std`).
//!
//! Everything per step is stack-allocated (no heap allocation).
//!
//! ## Rooms
//! `state.rs` (the state, its tangent layout, manifold maps and lane form), `process.rs`
//! (prediction model in lane form, sigma-point deviations, time update), `measurement.rs`
//! (AHRS; depth and USBL through [`crate::nav::aiding`]), this file (construction and
//! outputs), `tests.rs`.

use nalgebra::{SMatrix, Vector2};

use super::aiding::PositionAiding;
use super::consistency::{mark, ukf_nees, NavTruth, Nees, NeesBlocks};
use super::estimate::NavEstimate;
use super::params::HmmParams;
use super::ukf::Ukf;
use crate::error::{check_positive, NanoauvError, Result};
use crate::math::{euler_from_quat, euler_rate_matrix, Vec3};
use crate::vehicle::Hydrodynamics;

mod measurement;
mod process;
mod state;

pub use process::DT_REF;
pub use state::{HmmMat, HmmState, HmmVec, HMM_DIM, I_ATT, I_CUR, I_NU1, I_NU2, I_POS};

/// UKF with the Fossen hydrodynamic prediction model (paper `eq:fossen`) and AHRS, depth and USBL
/// updates.
#[derive(Debug, Clone)]
pub struct HmmUkf {
    ukf: Ukf<HmmState, HMM_DIM>,
    hydro: Hydrodynamics,
    q_step: HmmMat,
    r_ahrs: SMatrix<f64, 3, 3>,
    /// Depth and USBL update constants (shared updates, [`PositionAiding`]).
    aiding: PositionAiding,
    dt: f64,
}

impl HmmUkf {
    /// New filter. `hydro` must be the NOMINAL model (`Mismatch::nominal()`), `init` the initial
    /// state (the truth, per the paper), current starts at zero; `k_p` (Pa/m), `p0` (Pa) are the
    /// depth-sensor constants and `dt` (s) the prediction step. Initial covariance and noise from
    /// `params` (paper tables 1-3, tuning already applied by `apply_tuning_hmm`).
    pub fn new(
        params: &HmmParams,
        hydro: Hydrodynamics,
        init: &NavEstimate,
        k_p: f64,
        p0: f64,
        dt: f64,
    ) -> Result<Self> {
        check_positive("hmm.dt", dt)?;
        check_positive("hmm.k_p", k_p)?;
        if !p0.is_finite() {
            return Err(NanoauvError::param("hmm.p0", "must be finite"));
        }
        let all_finite = init
            .pos_n
            .iter()
            .chain(init.nu.iter())
            .all(|v| v.is_finite())
            && init.q.coords.iter().all(|v| v.is_finite());
        if !all_finite {
            return Err(NanoauvError::param(
                "hmm.init",
                "initial state must be finite",
            ));
        }
        params.validate("hmm")?;
        let p = params;
        // diagonal of an error-state vector from per-block values
        let block = |s: [f64; 5]| {
            let mut v = HmmVec::zeros();
            for i in 0..3 {
                v[I_NU1 + i] = s[0];
                v[I_NU2 + i] = s[1];
                v[I_POS + i] = s[2];
                v[I_ATT + i] = s[3];
            }
            v[I_CUR] = s[4];
            v[I_CUR + 1] = s[4];
            v
        };
        let s0 = block([
            p.p0_nu1_std,
            p.p0_nu2_std,
            p.p0_eta1_std,
            p.p0_att_std,
            p.p0_current_std,
        ]);
        let p_init = HmmMat::from_diagonal(&s0.component_mul(&s0));
        // q_var(): [nu1, nu2, eta1, eta2, current] variances with the tuning applied
        let qv = block(p.q_var());
        let q_step = HmmMat::from_diagonal(&(qv * (dt / DT_REF)));
        let x0 = HmmState {
            nu: init.nu,
            pos_n: init.pos_n,
            q: init.q,
            current_ne: Vector2::zeros(),
        };
        let ukf = Ukf::new(x0, p_init, &p.ukf)?;
        let ra = p.r_ahrs_var();
        Ok(Self {
            ukf,
            hydro,
            q_step,
            r_ahrs: SMatrix::<f64, 3, 3>::from_diagonal(&Vec3::from(ra)),
            // (the HMM filter has always refused a USBL accuracy <= 0)
            aiding: PositionAiding::new(k_p, p0, p.depth_std_pa, p.usbl_std_m, true),
            dt,
        })
    }

    /// Current estimate (position, attitude, generalised velocity).
    pub fn estimate(&self) -> NavEstimate {
        let x = &self.ukf.x;
        NavEstimate {
            pos_n: x.pos_n,
            q: x.q,
            nu: x.nu,
        }
    }

    /// NIS of the last successful measurement update ([`Ukf::last_nis`]).
    #[inline]
    pub fn last_nis(&self) -> f64 {
        self.ukf.last_nis()
    }

    /// NEES of the estimate against `truth` ([`crate::nav::consistency`]): body velocity,
    /// attitude and position, and the current when `truth` has it.
    pub fn nees(&self, truth: &NavTruth) -> Nees {
        let x = &self.ukf.x;
        let mut have = [false; HMM_DIM];
        for (b, n) in [(I_NU1, 3), (I_NU2, 3), (I_ATT, 3), (I_POS, 3)] {
            mark(&mut have, b, n);
        }
        let current_ne = match truth.current_n {
            Some(c) => {
                mark(&mut have, I_CUR, 2);
                Vector2::new(c.x, c.y)
            }
            None => x.current_ne,
        };
        let xt = HmmState {
            nu: truth.nu,
            pos_n: truth.pos_n,
            q: truth.q,
            current_ne,
        };
        let blocks = NeesBlocks {
            pos: I_POS,
            vel: I_NU1,
            att: I_ATT,
        };
        ukf_nees(&self.ukf, &xt, &have, blocks)
    }

    /// Standard deviations of n, e, d (m), phi, theta, psi (rad), u, v, w (m/s), p, q, r (rad/s).
    /// The Euler-angle stds map the body-frame attitude-error covariance through the Euler-rate
    /// matrix T(Theta) (Fossen 2011 eq. 2.29), falling back to the raw rotation-vector stds at
    /// theta = +-90 deg.
    pub fn std_devs(&self) -> [f64; 12] {
        let p = &self.ukf.p;
        let sd = |i: usize| p[(i, i)].max(0.0).sqrt();
        let patt = p.fixed_view::<3, 3>(I_ATT, I_ATT).into_owned();
        let e = euler_from_quat(&self.ukf.x.q);
        let pe = match euler_rate_matrix(&e) {
            Some(t) => t * patt * t.transpose(),
            None => patt,
        };
        [
            sd(I_POS),
            sd(I_POS + 1),
            sd(I_POS + 2),
            pe[(0, 0)].max(0.0).sqrt(),
            pe[(1, 1)].max(0.0).sqrt(),
            pe[(2, 2)].max(0.0).sqrt(),
            sd(I_NU1),
            sd(I_NU1 + 1),
            sd(I_NU1 + 2),
            sd(I_NU2),
            sd(I_NU2 + 1),
            sd(I_NU2 + 2),
        ]
    }

    /// Estimated horizontal NED water current [u_c, v_c] (m/s).
    pub fn current_n(&self) -> [f64; 2] {
        [self.ukf.x.current_ne.x, self.ukf.x.current_ne.y]
    }

    /// Full manifold state.
    pub fn state(&self) -> &HmmState {
        &self.ukf.x
    }

    /// Error-state covariance (14x14, ordering in the module docs: position last).
    pub fn covariance(&self) -> &HmmMat {
        &self.ukf.p
    }

    /// Per-step process-noise covariance in use.
    pub fn process_noise(&self) -> &HmmMat {
        &self.q_step
    }

    /// Prediction step (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }
}

#[cfg(test)]
mod tests;
