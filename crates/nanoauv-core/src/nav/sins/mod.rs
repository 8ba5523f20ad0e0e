//! SINS-based unscented Kalman filter (paper `eq:strapdown`, Titterton & Weston 2004 strapdown
//! mechanisation, attitude as in Cheon & Kim 2007; docs/models.md §6.2 "SINS UKF").
//!
//! State `x = [nu1, q_b^n, b_a, b_g, eta1]`, error/tangent dimension 15:
//!
//! | index | block | unit |
//! |---|---|---|
//! | 0..3 | body velocity nu1 = [u, v, w] | m/s |
//! | 3..6 | body-frame attitude error `dtheta` (`q = q_hat (x) exp(dtheta)`) | rad |
//! | 6..9 | accelerometer bias b_a | m/s^2 |
//! | 9..12 | gyroscope bias b_g | rad/s |
//! | 12..15 | NED position eta1 | m |
//!
//! The order is chosen for cost, not by convention (any order gives the same filter up to the
//! choice of the UT square root: the sigma points are drawn from the lower Cholesky factor of
//! the covariance in THIS order, and every Cholesky factor is a valid UT square root):
//! * the position comes last because it is *passive* in the process model (it enters neither
//!   the other states' dynamics nor its own increment `C_b^n nu1 dt`): the Cholesky columns of
//!   the position block are `[0; d]`, their sigma points propagate to exactly
//!   `f(x) (+) [0; d]` and are not evaluated ([`Ukf::predict_with_passive_tail`]);
//! * the measurement updates draw their sigma points from the Cholesky factor with the
//!   measured block (attitude for the magnetometer, position for depth and USBL) ordered first
//!   ([`Ukf::update_block`]): `2 B + 1` evaluations of `h` for a `B`-dimensional block.
//!
//! The IMU sample `(f, w)` is the input of the time update (100 Hz). Process model,
//! explicit Euler as in the paper:
//! * `nu1_dot = (f - b_a) + C_n^b g_n - (w - b_g) x nu1`. Two deviations from the printed
//!   `eq:strapdown`: (i) gravity: with `g_n = [0, 0, +g]` (NED, down) the specific force is
//!   `f = nu1_dot + nu2 x nu1 - C_n^b g_n` (docs/models.md §4.2 "IMU: Sensonor STIM300, 100 Hz"),
//!   hence `+ C_n^b g_n` here (the paper's `- C_n^b g_nb` is the same term with `g_nb` the upward
//!   reaction); (ii) the transport term `- nu2 x nu1`: nu1 is a body-frame velocity, so its
//!   derivative in the rotating body frame needs it; the paper omits it, which would make every
//!   turn look like a lateral acceleration. Earth rate and Coriolis are neglected as in the paper.
//! * `eta1_dot = C_b^n(q) nu1`.
//! * `q_dot = 1/2 q (x) [0, w - b_g]`, integrated with the exponential map
//!   `q (x) exp((w - b_g) dt)` (equal to the renormalised Euler step to first order, exact for a
//!   constant rate).
//! * `b_a_dot = w_b_a`, `b_g_dot = w_b_g` (random walks).
//!
//! Process noise: `Q_d = G Q_c G^T dt` (see [`SinsParams`] for `Q_c`), where `G` maps the
//! accelerometer noise onto nu1, the gyro noise onto the attitude error (and, through the
//! transport term, onto nu1 with `-S(nu1)`), and the bias random walks onto the biases.
//!
//! Measurement updates: magnetometer `h = C_n^b m_n` (paper `eq:magnetometer_meas_model`, tesla),
//! pressure `h = k_p d + p0` (the paper's unlabelled depth measurement model, Sec. Navigation
//! Filter; Pa) and USBL `h = eta1` (paper `eq:usbl_simulation`, lever arm neglected,
//! range-weighted `R`).
//!
//! ## Rooms
//! `state.rs` (the state, its tangent layout and manifold maps), `process.rs` (process model,
//! process noise, time update), `measurement.rs` (magnetometer; depth and USBL through
//! [`crate::nav::aiding`]), this file (construction and outputs), `tests.rs`.

use crate::error::{NanoauvError, Result};
use crate::math::{c_b_n, euler_from_quat, euler_rate_matrix, Mat3, Vec3, Vec6};

use super::aiding::PositionAiding;
use super::consistency::{mark, ukf_nees, NavTruth, Nees, NeesBlocks};
use super::estimate::{Divergence, NavEstimate};
use super::params::SinsParams;
use super::ukf::{ManifoldState, Ukf};

mod measurement;
mod process;
mod state;

pub use process::sins_propagate;
pub(crate) use process::strapdown_process_noise;
pub use state::{Mat15, SinsState, Vec15, I_ATT, I_BA, I_BG, I_NU1, I_POS, SINS_DIM};

/// SINS-based UKF (paper `eq:strapdown`). Divergence of any step is returned as [`Divergence`]; the
/// filter state is left as it was before the failing step.
#[derive(Debug, Clone)]
pub struct SinsUkf {
    ukf: Ukf<SinsState, SINS_DIM>,
    /// Continuous-time PSDs [Q_a, Q_g, Q_b_a, Q_b_g] (tuning applied).
    q_c: [Mat3; 4],
    r_mag: Mat3,
    /// Depth and USBL update constants (shared updates, [`PositionAiding`]).
    aiding: PositionAiding,
    field_n: Vec3,
    gravity: f64,
    dt: f64,
    last_w: Vec3,
}

impl SinsUkf {
    /// New filter initialised at `init` (position, attitude, body velocity; biases zero), with
    /// the paper's initial covariance (table 2), the local magnetic field `field_n` (tesla,
    /// NED), the pressure model constants `k_p` (Pa/m) and `p0` (Pa) and the IMU period `dt`
    /// (s). `init.nu[3..6]` seeds the angular rate reported before the first IMU sample.
    pub fn new(
        params: &SinsParams,
        init: &NavEstimate,
        field_n: Vec3,
        k_p: f64,
        p0: f64,
        dt: f64,
    ) -> Result<Self> {
        params.validate("sins")?;
        crate::error::check_range("sins.dt", dt, 1e-6, 1.0)?;
        crate::error::check_positive("sins.k_p", k_p)?;
        crate::error::check_nonnegative("sins.p0", p0)?;
        if !field_n.iter().all(|v| v.is_finite()) || field_n.norm() <= 0.0 {
            return Err(NanoauvError::param(
                "sins.field_n",
                "must be finite and non-zero",
            ));
        }
        let x0 = SinsState {
            nu1: init.nu.fixed_rows::<3>(0).into_owned(),
            pos_n: init.pos_n,
            q: init.q,
            b_a: Vec3::zeros(),
            b_g: Vec3::zeros(),
        };
        if !x0.is_finite() {
            return Err(NanoauvError::param("sins.init", "must be finite"));
        }
        let mut d = Vec15::zeros();
        let stds = [
            (I_NU1, params.p0_nu1_std),
            (I_POS, params.p0_eta1_std),
            (I_ATT, params.p0_att_std),
            (I_BA, params.p0_ba_std),
            (I_BG, params.p0_bg_std),
        ];
        for (b, s) in stds.iter() {
            for i in 0..3 {
                d[b + i] = s * s;
            }
        }
        let ukf = Ukf::new(x0, Mat15::from_diagonal(&d), &params.ukf)?;
        let qc = params.q_c();
        let q_c = [
            Mat3::from_diagonal(&Vec3::from(qc[0])),
            Mat3::from_diagonal(&Vec3::from(qc[1])),
            Mat3::from_diagonal(&Vec3::from(qc[2])),
            Mat3::from_diagonal(&Vec3::from(qc[3])),
        ];
        Ok(SinsUkf {
            ukf,
            q_c,
            r_mag: Mat3::from_diagonal(&Vec3::from(params.r_mag())),
            // (the SINS filter has always accepted a USBL accuracy <= 0)
            aiding: PositionAiding::new(k_p, p0, params.depth_std_pa, params.usbl_std_m, false),
            field_n,
            gravity: params.gravity,
            dt,
            last_w: init.nu.fixed_rows::<3>(3).into_owned(),
        })
    }

    /// Current estimate; the angular rate is `w - b_g` of the last IMU sample (paper).
    pub fn estimate(&self) -> NavEstimate {
        let x = &self.ukf.x;
        let w = self.last_w - x.b_g;
        NavEstimate {
            pos_n: x.pos_n,
            q: x.q,
            nu: Vec6::new(x.nu1.x, x.nu1.y, x.nu1.z, w.x, w.y, w.z),
        }
    }

    /// 1-sigma of [n, e, d, phi, theta, psi, u, v, w, p, q, r]. Euler-angle stds are the
    /// attitude-error covariance mapped by `T(Theta)` (Euler rates = T(Theta) body rates, so
    /// a small body-frame error `dtheta` maps to `T dtheta`); at the pitch singularity the
    /// rotation-vector stds are reported. `p, q, r` stds come from the gyro-bias covariance.
    pub fn std_devs(&self) -> [f64; 12] {
        let p = &self.ukf.p;
        let sq = |v: f64| v.max(0.0).sqrt();
        let patt: Mat3 = p.fixed_view::<3, 3>(I_ATT, I_ATT).into_owned();
        let pe = match euler_rate_matrix(&euler_from_quat(&self.ukf.x.q)) {
            Some(t) => t * patt * t.transpose(),
            None => patt,
        };
        [
            sq(p[(I_POS, I_POS)]),
            sq(p[(I_POS + 1, I_POS + 1)]),
            sq(p[(I_POS + 2, I_POS + 2)]),
            sq(pe[(0, 0)]),
            sq(pe[(1, 1)]),
            sq(pe[(2, 2)]),
            sq(p[(I_NU1, I_NU1)]),
            sq(p[(I_NU1 + 1, I_NU1 + 1)]),
            sq(p[(I_NU1 + 2, I_NU1 + 2)]),
            sq(p[(I_BG, I_BG)]),
            sq(p[(I_BG + 1, I_BG + 1)]),
            sq(p[(I_BG + 2, I_BG + 2)]),
        ]
    }

    /// NIS of the last successful measurement update ([`Ukf::last_nis`]).
    #[inline]
    pub fn last_nis(&self) -> f64 {
        self.ukf.last_nis()
    }

    /// NEES of the estimate against `truth` ([`crate::nav::consistency`]): every block with a
    /// truth (the biases only when `truth` has them).
    pub fn nees(&self, truth: &NavTruth) -> Nees {
        let x = &self.ukf.x;
        let mut have = [false; SINS_DIM];
        for b in [I_NU1, I_ATT, I_POS] {
            mark(&mut have, b, 3);
        }
        let mut bias = |b: Option<Vec3>, i: usize, est: Vec3| match b {
            Some(v) => {
                mark(&mut have, i, 3);
                v
            }
            None => est,
        };
        let b_a = bias(truth.accel_bias, I_BA, x.b_a);
        let b_g = bias(truth.gyro_bias, I_BG, x.b_g);
        let xt = SinsState {
            nu1: truth.nu1(),
            pos_n: truth.pos_n,
            q: truth.q,
            b_a,
            b_g,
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

    /// Full state (incl. biases).
    pub fn state(&self) -> &SinsState {
        &self.ukf.x
    }

    /// Covariance of the 15-dim tangent error.
    pub fn covariance(&self) -> &Mat15 {
        &self.ukf.p
    }

    /// The underlying sigma-point filter.
    pub fn ukf(&self) -> &Ukf<SinsState, SINS_DIM> {
        &self.ukf
    }

    /// IMU period (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Rotation C_b^n of the current estimate (convenience).
    pub fn c_b_n(&self) -> Mat3 {
        c_b_n(&self.ukf.x.q)
    }
}

#[cfg(test)]
mod tests;
