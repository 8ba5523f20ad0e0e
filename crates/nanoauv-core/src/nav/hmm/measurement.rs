//! HMM measurement updates: the AHRS update (the paper's unlabelled AHRS measurement model,
//! `h(x) = Euler(q)`, ZYX) on the attitude block, with the sigma points' roll and heading
//! unwrapped around the prior mean and the innovation wrapped to [-pi, pi) (paper remark,
//! Nitsch 2021b); the depth and USBL updates shared with every filter ([`crate::nav::aiding`]).

use super::state::{HmmState, I_ATT};
use super::HmmUkf;
use crate::math::{euler_from_quat, wrap_pi, Quat, Vec3};
use crate::nav::estimate::Divergence;

/// Residual of Euler-angle measurements: roll and heading wrapped to [-pi, pi).
#[inline]
fn euler_residual(a: &Vec3, b: &Vec3) -> Vec3 {
    Vec3::new(wrap_pi_near(a.x - b.x), a.y - b.y, wrap_pi_near(a.z - b.z))
}

/// [`wrap_pi`] with a fast path: an angle already in [-pi, pi) is returned unchanged (exactly;
/// `wrap_pi` returns `(a + pi) - pi`, equal to rounding), otherwise `wrap_pi` (`fmod`).
#[inline]
pub(super) fn wrap_pi_near(a: f64) -> f64 {
    if (-std::f64::consts::PI..std::f64::consts::PI).contains(&a) {
        a
    } else {
        wrap_pi(a)
    }
}

/// `atan2(y, x)` with a libm-free path for `x > 0`, `|y| < 0.15 x` (angles below 0.15 rad):
/// `t (sum_{k<=9} (-t^2)^k / (2k+1))`, `t = y/x`, truncation below 2e-18 relative (exact to
/// rounding, as the series of [`crate::math::quat_log`]).
#[inline]
fn atan2_near_zero(y: f64, x: f64) -> f64 {
    if x > 0.0 && y.abs() < 0.15 * x {
        let t = y / x;
        let t2 = t * t;
        let t4 = t2 * t2;
        let t8 = t4 * t4;
        let series = ((1.0 - t2 * (1.0 / 3.0)) + t4 * (1.0 / 5.0 - t2 * (1.0 / 7.0)))
            + t8 * ((1.0 / 9.0 - t2 * (1.0 / 11.0)) + t4 * (1.0 / 13.0 - t2 * (1.0 / 15.0)))
            + (t8 * t8) * (1.0 / 17.0 - t2 * (1.0 / 19.0));
        t * series
    } else {
        y.atan2(x)
    }
}

/// AHRS measurement model of the sigma points: ZYX Euler angles of `q` with roll and heading
/// unwrapped around the reference angles `e_ref` (`(s_r, c_r)`, `(s_y, c_y)` their sines and
/// cosines): `[phi_ref + wrap(phi - phi_ref), theta, psi_ref + wrap(psi - psi_ref)]`.
///
/// Same function as `euler_from_quat` + `wrap_pi` of the differences (to rounding), evaluated
/// as the angle differences directly: with `C = C_b^n(q)`, `phi = atan2(C21, C22)` and
/// `psi = atan2(C10, C00)` (the `1/cos(theta)` scaling of nalgebra's extraction does not change
/// the angles), so `phi - phi_ref = atan2(C21 c_r - C22 s_r, C22 c_r + C21 s_r)` (rotation of
/// the argument vector by `-phi_ref`), likewise for psi; the differences are small for sigma
/// points and evaluated by [`atan2_near_zero`]. At the pitch singularity (`|C20| >= 1`) the
/// library extraction is used.
#[inline]
pub(super) fn ahrs_h(
    q: &Quat,
    e_ref: &Vec3,
    (s_r, c_r): (f64, f64),
    (s_y, c_y): (f64, f64),
) -> Vec3 {
    let qq = q.quaternion();
    let (w, i, j, k) = (qq.w, qq.i, qq.j, qq.k);
    let c20 = 2.0 * (i * k - w * j);
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // also true for NaN
    if !(c20.abs() < 1.0) {
        let e = euler_from_quat(q);
        return Vec3::new(
            e_ref.x + wrap_pi(e.x - e_ref.x),
            e.y,
            e_ref.z + wrap_pi(e.z - e_ref.z),
        );
    }
    let c00 = w * w + i * i - j * j - k * k;
    let c10 = 2.0 * (i * j + w * k);
    let c21 = 2.0 * (j * k + w * i);
    let c22 = w * w - i * i - j * j + k * k;
    let d_roll = atan2_near_zero(c21 * c_r - c22 * s_r, c22 * c_r + c21 * s_r);
    let d_yaw = atan2_near_zero(c10 * c_y - c00 * s_y, c00 * c_y + c10 * s_y);
    Vec3::new(e_ref.x + d_roll, -c20.asin(), e_ref.z + d_yaw)
}

impl HmmUkf {
    /// AHRS update with the Mahony filter's Euler angles (phi, theta, psi) in rad. Returns the
    /// innovation (rad), roll and heading wrapped to [-pi, pi).
    pub fn update_ahrs(&mut self, euler_meas: &Vec3) -> std::result::Result<Vec3, Divergence> {
        if !euler_meas.iter().all(|v| v.is_finite()) {
            return Err(Divergence::NonFinite);
        }
        // Unwrap the sigma points' roll and heading around the prior mean so that their weighted
        // mean is continuous across +-pi (alpha = 1e-3 gives weights of order 1e6).
        let e_ref = euler_from_quat(&self.ukf.x.q);
        let (sc_r, sc_y) = (e_ref.x.sin_cos(), e_ref.z.sin_cos());
        let h = move |x: &HmmState| ahrs_h(&x.q, &e_ref, sc_r, sc_y);
        // h depends only on the attitude block (tangent rows 6..9)
        self.ukf
            .update_block::<3, 3>(I_ATT, h, euler_meas, &self.r_ahrs, euler_residual)
    }

    /// Depth-sensor update with the absolute pressure `p_pa` (Pa): `h = k_p d + p0`. Returns the
    /// innovation (Pa). Shared with every filter: [`PositionAiding::update_depth`](crate::nav::PositionAiding::update_depth).
    pub fn update_depth(&mut self, p_pa: f64) -> std::result::Result<f64, Divergence> {
        self.aiding.update_depth(&mut self.ukf, p_pa)
    }

    /// USBL update with the NED position fix `fix_n` (m) and the range-dependent fix accuracy
    /// `accuracy_m` (`R = (usbl_std_m * accuracy_m)^2 I`). Returns the innovation (m). Shared
    /// with every filter: [`PositionAiding::update_usbl`](crate::nav::PositionAiding::update_usbl) (this filter refuses an accuracy
    /// `<= 0`, see `PositionAiding::usbl_refuses_nonpositive_accuracy`).
    pub fn update_usbl(
        &mut self,
        fix_n: &Vec3,
        accuracy_m: f64,
    ) -> std::result::Result<Vec3, Divergence> {
        self.aiding.update_usbl(&mut self.ukf, fix_n, accuracy_m)
    }
}
