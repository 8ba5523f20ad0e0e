//! Model-aided INS (MAINS): the SINS-based UKF aided by the hydrodynamic model (the paper's
//! future work, "combining SINS and HMM, i.e., like in Hegrenæs 2008"; the structure of
//! Hegrenæs & Hallingstad 2011, "Model-aided INS with sea current estimation for robust
//! underwater navigation", IEEE J. Oceanic Eng. 36(2): a kinetic vehicle model run alongside
//! the INS supplies water-relative velocity aiding, and the sea current is estimated in the
//! filter; docs/models.md §6.6 "MAINS UKF").
//!
//! State `x = [nu1, q_b^n, b_a, b_g, u_c, v_c, eta1]`, error/tangent dimension 17:
//!
//! | index | block | unit |
//! |---|---|---|
//! | 0..3 | body velocity over ground nu1 = [u, v, w] | m/s |
//! | 3..6 | body-frame attitude error `dtheta` (`q = q_hat (x) exp(dtheta)`) | rad |
//! | 6..9 | accelerometer bias b_a | m/s^2 |
//! | 9..12 | gyroscope bias b_g | rad/s |
//! | 12..14 | horizontal NED water current [u_c, v_c] | m/s |
//! | 14..17 | NED position eta1 | m |
//!
//! **Prediction** (100 Hz, the IMU sample as input): the SINS strapdown model exactly
//! ([`crate::nav::sins`], paper `eq:strapdown` with gravity in NED and the transport term
//! `-nu2 x nu1`), and the horizontal current by the model `mains.current_model` selects (the
//! vertical current is neglected, as in the HMM filter). Process noise: the SINS
//! `G Q_c G^T dt` blocks and the current's discrete noise below.
//!
//! **How the current is modelled** ([`crate::nav::CurrentModel`], per horizontal component,
//! `Q_cur = current_rw^2` times the fifth tuning multiplier):
//!
//! | `current_model` | prediction | discrete noise per step | variance |
//! |---|---|---|---|
//! | `random_walk` (paper profile) | `v_c+ = v_c` | `Q_cur dt` | grows as `Q_cur t` without bound |
//! | `gauss_markov` (extended) | `v_c+ = exp(-mu dt) v_c` | `Q_cur (1 - exp(-2 mu dt)) / (2 mu)` | tends to `Q_cur / (2 mu)` |
//!
//! with `mu = mains.current_mu` (0.2 1/s). The random walk is the paper's HMM-filter
//! convention. The Gauss-Markov process is the environment's own model of the current (paper
//! `eq:water_current_simulation`, `v_c_dot = -mu v_c + w`, discretised exactly): its variance is
//! bounded by the stationary std (0.079 m/s nominal), so without a position fix an INS
//! velocity error cannot be explained away as an unbounded current change (the random walk's
//! std is 0.55 m/s after 120 s). The price: the prior returns the current to zero within a few
//! `1 / mu`, so in a steady (non-zero-mean) current an outage loses the current estimate and the
//! position drifts with it (the random walk keeps it). The random-walk current is passive in the process model (the
//! time update translates its sigma points, [`crate::nav::Ukf::predict_with_passive_tail`] with
//! the current and position tail); the decaying one is not (`exp(-mu dt) (v_c + d) != exp(-mu
//! dt) v_c + d`), so the Gauss-Markov time update translates only the position's.
//!
//! **The model velocity** (how the hydrodynamic model is propagated between updates). The
//! nominal (mismatched) Fossen model of the HMM filter (paper `eq:fossen`) is integrated
//! alongside the filter, as its own deterministic state `nu_r,m` (3 components, m/s):
//!
//! ```text
//! nu_r,m(k+1) = nu_r,m(k) + dt [M^-1 (tau - C(nu_r) nu_r - D nu_r - g(q))]_{1..3},
//!     nu_r = [nu_r,m(k); w_k - b_g],  q = q_hat(k)
//! ```
//!
//! i.e. the relative-velocity form of the equations of motion for an irrotational current
//! (Fossen 2011 §10.3, Property 8.1: `M_RB nu_dot + C_RB(nu) nu = M_RB nu_r_dot + C_RB(nu_r)
//! nu_r` for a constant NED current), driven by the `tau` the actuators apply, the INS's
//! bias-corrected angular rate and the INS attitude (for the restoring forces). The model runs
//! free: it is not reset to the filter's estimate, so its error is that of the model alone
//! (bounded, since the damping makes the model forget its initial value within a few of its
//! time constants), not correlated with the filter's own errors through a feedback.
//!
//! **The aiding** (at what rate, with what error): every `1 / model_rate_hz` (1 Hz nominal), a
//! pseudo-measurement `z = nu_r,m` of `h(x) = nu1 - C_n^b [u_c, v_c, 0]` (the velocity over
//! ground minus the current is the velocity through the water), with
//! `R = diag(model_std^2)`, the model's error std derived from the truth-model mismatch
//! ([`crate::nav::MainsParams`]). The model error is slow (a mismatched damping gives a nearly
//! constant speed error), not white: the aiding period is chosen of the order of its
//! correlation time, and the rest is the tuner's: `R_model` is one of the five multipliers.
//!
//! **The other updates** as in the SINS filter: magnetometer `h = C_n^b m_n` (paper
//! `eq:magnetometer_meas_model`), pressure `h = k_p d + p0` and USBL `h = eta1` (paper
//! `eq:usbl_simulation`), the last two through [`crate::nav::aiding`].
//!
//! What the model buys: without the USBL the SINS position error grows with the integral of
//! the velocity error, which grows with the integrated accelerometer-bias and attitude errors
//! (quadratically and faster); with the model the velocity error stays bounded by the model
//! and current errors, so the position error grows only linearly.
//!
//! ## Rooms
//! `state.rs` (the state, its tangent layout and manifold maps), `process.rs` (process model,
//! process noise, model propagation, time update), `measurement.rs` (model aiding, magnetometer;
//! depth and USBL through [`crate::nav::aiding`]), this file (construction and outputs),
//! `tests.rs`.

use crate::error::{NanoauvError, Result};
use crate::math::{euler_from_quat, euler_rate_matrix, Mat3, Vec3, Vec6};
use crate::vehicle::Hydrodynamics;

use super::aiding::PositionAiding;
use super::consistency::{mark, ukf_nees, NavTruth, Nees, NeesBlocks};
use super::estimate::{Divergence, NavEstimate};
use super::params::{CurrentModel, MainsParams, SinsParams};
use super::sins::SinsState;
use super::ukf::{ManifoldState, Ukf};

mod measurement;
mod process;
mod state;

pub use process::{mains_propagate, mains_propagate_gm};
pub use state::{MainsState, Mat17, Vec17, I_ATT, I_BA, I_BG, I_CUR, I_NU1, I_POS, MAINS_DIM};

/// Model-aided INS UKF (SINS aided by the hydrodynamic model; module docs). Divergence of any
/// step is returned as [`Divergence`]; the filter state is left as it was before the failing
/// step.
#[derive(Debug, Clone)]
pub struct MainsUkf {
    ukf: Ukf<MainsState, MAINS_DIM>,
    /// Continuous-time PSDs [Q_a, Q_g, Q_b_a, Q_b_g] (tuning applied).
    q_c: [Mat3; 4],
    /// How the current is modelled (random walk or Gauss-Markov).
    current_model: CurrentModel,
    /// Per-step current decay `exp(-mu dt)` (Gauss-Markov; 1 for the random walk).
    current_decay: f64,
    /// Per-step variance of the current's driving noise ((m/s)^2, tuning applied).
    q_current_step: f64,
    r_mag: Mat3,
    r_model: Mat3,
    aiding: PositionAiding,
    field_n: Vec3,
    gravity: f64,
    dt: f64,
    last_w: Vec3,
    /// The NOMINAL hydrodynamic model.
    hydro: Hydrodynamics,
    /// The model's water-relative linear velocity nu_r,m (m/s, body).
    model_nu_r: Vec3,
    /// Time updates between two model-aiding updates.
    model_every: u32,
    steps_since_model: u32,
}

impl MainsUkf {
    /// New filter initialised at `init` (position, attitude, body velocity; biases and current
    /// zero, as the other filters), with the SINS section `sins` (IMU, magnetometer, depth and
    /// USBL noise, initial covariance of the SINS blocks; its `cov_scale` is not used) and the
    /// MAINS section `mains` (model aiding, current; tuning already applied by
    /// [`crate::nav::apply_tuning_mains`]), the NOMINAL model `hydro`, the local magnetic field
    /// `field_n` (T, NED), the pressure constants `k_p` (Pa/m), `p0` (Pa) and the IMU period
    /// `dt` (s). The model velocity starts at `init`'s body velocity (zero current).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        sins: &SinsParams,
        mains: &MainsParams,
        hydro: Hydrodynamics,
        init: &NavEstimate,
        field_n: Vec3,
        k_p: f64,
        p0: f64,
        dt: f64,
    ) -> Result<Self> {
        sins.validate("sins")?;
        mains.validate("mains")?;
        crate::error::check_range("mains.dt", dt, 1e-6, 1.0)?;
        crate::error::check_positive("mains.k_p", k_p)?;
        crate::error::check_nonnegative("mains.p0", p0)?;
        if mains.model_rate_hz * dt > 1.0 {
            return Err(NanoauvError::param(
                "mains.model_rate_hz",
                format!("must be at most the IMU rate {} Hz", 1.0 / dt),
            ));
        }
        if !field_n.iter().all(|v| v.is_finite()) || field_n.norm() <= 0.0 {
            return Err(NanoauvError::param(
                "mains.field_n",
                "must be finite and non-zero",
            ));
        }
        let nu1 = init.nu.fixed_rows::<3>(0).into_owned();
        let x0 = MainsState {
            ins: SinsState {
                nu1,
                pos_n: init.pos_n,
                q: init.q,
                b_a: Vec3::zeros(),
                b_g: Vec3::zeros(),
            },
            current_ne: nalgebra::Vector2::zeros(),
        };
        if !x0.is_finite() {
            return Err(NanoauvError::param("mains.init", "must be finite"));
        }
        let p = mains.strapdown(sins);
        let mut d = Vec17::zeros();
        let stds = [
            (I_NU1, p.p0_nu1_std),
            (I_POS, p.p0_eta1_std),
            (I_ATT, p.p0_att_std),
            (I_BA, p.p0_ba_std),
            (I_BG, p.p0_bg_std),
        ];
        for (b, s) in stds.iter() {
            for i in 0..3 {
                d[b + i] = s * s;
            }
        }
        let c2 = mains.p0_current_std * mains.p0_current_std;
        d[I_CUR] = c2;
        d[I_CUR + 1] = c2;
        let ukf = Ukf::new(x0, Mat17::from_diagonal(&d), &mains.ukf)?;
        let qc = p.q_c();
        let (current_decay, q_current_step) = mains.current_step(dt);
        let diag3 = |v: [f64; 3]| Mat3::from_diagonal(&Vec3::from(v));
        Ok(MainsUkf {
            ukf,
            q_c: [diag3(qc[0]), diag3(qc[1]), diag3(qc[2]), diag3(qc[3])],
            current_model: mains.current_model,
            current_decay,
            q_current_step,
            r_mag: diag3(p.r_mag()),
            r_model: diag3(mains.r_model()),
            aiding: PositionAiding::new(k_p, p0, p.depth_std_pa, p.usbl_std_m, false),
            field_n,
            gravity: p.gravity,
            dt,
            last_w: init.nu.fixed_rows::<3>(3).into_owned(),
            hydro,
            model_nu_r: nu1,
            model_every: ((1.0 / (mains.model_rate_hz * dt)).round() as u32).max(1),
            steps_since_model: 0,
        })
    }

    /// Current estimate; the angular rate is `w - b_g` of the last IMU sample (as SINS).
    pub fn estimate(&self) -> NavEstimate {
        let x = &self.ukf.x.ins;
        let w = self.last_w - x.b_g;
        NavEstimate {
            pos_n: x.pos_n,
            q: x.q,
            nu: Vec6::new(x.nu1.x, x.nu1.y, x.nu1.z, w.x, w.y, w.z),
        }
    }

    /// 1-sigma of [n, e, d, phi, theta, psi, u, v, w, p, q, r], as [`crate::nav::SinsUkf::std_devs`].
    pub fn std_devs(&self) -> [f64; 12] {
        let p = &self.ukf.p;
        let sq = |v: f64| v.max(0.0).sqrt();
        let patt: Mat3 = p.fixed_view::<3, 3>(I_ATT, I_ATT).into_owned();
        let pe = match euler_rate_matrix(&euler_from_quat(&self.ukf.x.ins.q)) {
            Some(t) => t * patt * t.transpose(),
            None => patt,
        };
        let d = |i: usize| sq(p[(i, i)]);
        [
            d(I_POS),
            d(I_POS + 1),
            d(I_POS + 2),
            sq(pe[(0, 0)]),
            sq(pe[(1, 1)]),
            sq(pe[(2, 2)]),
            d(I_NU1),
            d(I_NU1 + 1),
            d(I_NU1 + 2),
            d(I_BG),
            d(I_BG + 1),
            d(I_BG + 2),
        ]
    }

    /// NIS of the last successful measurement update ([`Ukf::last_nis`]).
    #[inline]
    pub fn last_nis(&self) -> f64 {
        self.ukf.last_nis()
    }

    /// NEES of the estimate against `truth` ([`crate::nav::consistency`]): every block with a
    /// truth (the biases and the current only when `truth` has them).
    pub fn nees(&self, truth: &NavTruth) -> Nees {
        let x = &self.ukf.x;
        let mut have = [false; MAINS_DIM];
        for b in [I_NU1, I_ATT, I_POS] {
            mark(&mut have, b, 3);
        }
        let mut known = |v: Option<Vec3>, i: usize, n: usize, est: Vec3| match v {
            Some(v) => {
                mark(&mut have, i, n);
                v
            }
            None => est,
        };
        let b_a = known(truth.accel_bias, I_BA, 3, x.ins.b_a);
        let b_g = known(truth.gyro_bias, I_BG, 3, x.ins.b_g);
        let est_cur = Vec3::new(x.current_ne.x, x.current_ne.y, 0.0);
        let cur = known(truth.current_n, I_CUR, 2, est_cur);
        let xt = MainsState {
            ins: SinsState {
                nu1: truth.nu1(),
                pos_n: truth.pos_n,
                q: truth.q,
                b_a,
                b_g,
            },
            current_ne: nalgebra::Vector2::new(cur.x, cur.y),
        };
        let blocks = NeesBlocks {
            pos: I_POS,
            vel: I_NU1,
            att: I_ATT,
        };
        ukf_nees(&self.ukf, &xt, &have, blocks)
    }

    /// `Ok` if the state is finite and the covariance positive definite.
    pub fn state_status(&self) -> std::result::Result<(), Divergence> {
        self.ukf.status()
    }

    /// Full state (incl. biases and current).
    pub fn state(&self) -> &MainsState {
        &self.ukf.x
    }

    /// Covariance of the 17-dim tangent error.
    pub fn covariance(&self) -> &Mat17 {
        &self.ukf.p
    }

    /// Estimated horizontal NED water current [u_c, v_c] (m/s).
    pub fn current_n(&self) -> [f64; 2] {
        [self.ukf.x.current_ne.x, self.ukf.x.current_ne.y]
    }

    /// The hydrodynamic model's water-relative linear velocity nu_r,m (m/s, body frame).
    pub fn model_velocity(&self) -> &Vec3 {
        &self.model_nu_r
    }

    /// The underlying sigma-point filter.
    pub fn ukf(&self) -> &Ukf<MainsState, MAINS_DIM> {
        &self.ukf
    }

    /// IMU period (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }
}

#[cfg(test)]
mod tests;
