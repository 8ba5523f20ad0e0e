//! SINS time update (paper `eq:strapdown`, explicit Euler; see the [`super`] module docs for the
//! equations and the two departures from the printed model): the strapdown process model
//! [`sins_propagate`] in lane form (one state or four sigma points per call, bitwise the same per
//! lane), the discrete process noise `Q_d = G Q_c G^T dt` and the UKF prediction with the
//! passive position tail, its sigma points propagated four at a time.

use super::state::{
    Mat15, SinsLanes, SinsState, Vec15, I_ATT, I_BA, I_BG, I_NU1, I_POS, PASSIVE_TAIL, SINS_DIM,
};
use super::SinsUkf;
use nalgebra::SMatrix;

use crate::math::lanes::{by_fours, cross, quat_conj_mul, quat_mul, quat_to_matrix, F64x4};
use crate::math::quat::QuatMaps;
use crate::math::{skew, Mat3, Vec3};
use crate::nav::estimate::Divergence;

/// Strapdown process model (paper `eq:strapdown`, explicit Euler, attitude by the exponential
/// map; see the module documentation) in lane form: one state or four sigma points per call,
/// bitwise the same per lane ([`crate::math::lanes`]). The gravity term `C_n^b [0, 0, g]` is
/// the third row of `C_b^n` times `g`, and the same matrix rotates `nu1` into the position
/// increment; the attitude increment uses the trig-free small-angle exponential
/// ([`QuatMaps::exp_map`]). `None` if a lane is outside the series range of the exponential.
#[inline(always)]
fn sins_step_lanes<T: QuatMaps>(
    x: &SinsLanes<T>,
    f_b: &[f64; 3],
    w_b: &[f64; 3],
    g: f64,
    dt: f64,
) -> Option<SinsLanes<T>> {
    let s = T::splat;
    let dts = s(dt);
    let mut w = x.b_g;
    let mut a = x.b_a;
    for k in 0..3 {
        w[k] = s(w_b[k]) - x.b_g[k];
        a[k] = s(f_b[k]) - x.b_a[k];
    }
    // C_b^n (rows); C_n^b e_z is its third row
    let r = quat_to_matrix(&x.q);
    let wxn = cross(&w, &x.nu1);
    let nu = x.nu1;
    let mut nu1 = nu;
    let mut pos = x.pos;
    for k in 0..3 {
        nu1[k] = nu[k] + ((a[k] + r[2][k] * s(g)) - wxn[k]) * dts;
        pos[k] = x.pos[k] + ((r[k][0] * nu[0] + r[k][1] * nu[1]) + r[k][2] * nu[2]) * dts;
    }
    let dq = T::exp_map(&[w[0] * dts, w[1] * dts, w[2] * dts])?;
    Some(SinsLanes {
        nu1,
        q: quat_mul(&x.q, &dq),
        b_a: x.b_a,
        b_g: x.b_g,
        pos,
    })
}

/// Strapdown process model `x_{k+1} = x_k + dt f(x_k, u_k)` (paper `eq:strapdown`, explicit
/// Euler, attitude by the exponential map; see the module documentation) of one state: the lane
/// code with one lane, so the centre point and the sigma points of the time update are
/// evaluated by the same arithmetic.
#[inline]
pub fn sins_propagate(x: &SinsState, f_b: &Vec3, w_b: &Vec3, g: f64, dt: f64) -> SinsState {
    sins_step_lanes(&SinsLanes::of(x), &(*f_b).into(), &(*w_b).into(), g, dt)
        .expect("the f64 quaternion maps cover every angle")
        .state()
}

/// `y0 (-) f(x (+) c)` for the lanes of `c` (the SINS sigma-point deviation; the retract and
/// local maps of [`SinsState`] in lane form), `None` if some lane is outside the series ranges
/// of the quaternion maps.
#[inline(always)]
fn sigma_deviation_lanes<T: QuatMaps>(
    x: &SinsLanes<f64>,
    y0: &SinsLanes<f64>,
    c: &[T; SINS_DIM],
    u: &StrapdownInput,
) -> Option<[T; SINS_DIM]> {
    let s = T::splat;
    let dq = T::exp_map(&[c[I_ATT], c[I_ATT + 1], c[I_ATT + 2]])?;
    let xq = [s(x.q[0]), s(x.q[1]), s(x.q[2]), s(x.q[3])];
    let mut xs = SinsLanes {
        nu1: [s(0.0); 3],
        q: quat_mul(&xq, &dq),
        b_a: [s(0.0); 3],
        b_g: [s(0.0); 3],
        pos: [s(0.0); 3],
    };
    for k in 0..3 {
        xs.nu1[k] = s(x.nu1[k]) + c[I_NU1 + k];
        xs.b_a[k] = s(x.b_a[k]) + c[I_BA + k];
        xs.b_g[k] = s(x.b_g[k]) + c[I_BG + k];
        xs.pos[k] = s(x.pos[k]) + c[I_POS + k];
    }
    let y = sins_step_lanes(&xs, &u.f_b, &u.w_b, u.g, u.dt)?;
    let y0q = [s(y0.q[0]), s(y0.q[1]), s(y0.q[2]), s(y0.q[3])];
    let att = T::log_map(&quat_conj_mul(&y0q, &y.q))?;
    let mut d = [s(0.0); SINS_DIM];
    for k in 0..3 {
        d[I_NU1 + k] = y.nu1[k] - s(y0.nu1[k]);
        d[I_ATT + k] = att[k];
        d[I_BA + k] = y.b_a[k] - s(y0.b_a[k]);
        d[I_BG + k] = y.b_g[k] - s(y0.b_g[k]);
        d[I_POS + k] = y.pos[k] - s(y0.pos[k]);
    }
    Some(d)
}

/// The IMU sample and constants of one strapdown step.
#[derive(Debug, Clone, Copy)]
pub(super) struct StrapdownInput {
    pub(super) f_b: [f64; 3],
    pub(super) w_b: [f64; 3],
    pub(super) g: f64,
    pub(super) dt: f64,
}

/// Sigma-point deviations of the SINS prediction, four sigma points per call of the lane code
/// with the lane type `L` ([`F64x4`], or [`Avx4`](crate::math::avx) in AVX2 code); every lane
/// is bitwise the one-point result, so the filter does not depend on how the points are grouped
/// (a batch with a lane outside the quaternion series ranges, or the last partial batch, is
/// evaluated one point at a time).
#[inline(always)]
pub(super) fn sins_sigma_deviations_generic<L: QuatMaps>(
    x: &SinsState,
    y0: &SinsState,
    offsets: &[Vec15],
    out: &mut [Vec15],
    u: &StrapdownInput,
    pack: impl Fn([f64; 4]) -> L,
    unpack: impl Fn(L) -> [f64; 4],
) {
    let (xl, yl) = (SinsLanes::of(x), SinsLanes::of(y0));
    by_fours(
        offsets,
        out,
        pack,
        unpack,
        // the closures must be inlined into the caller's AVX2 build: compiled on their own
        // they lack its target feature and call every lane intrinsic out of line (3x slower)
        #[inline(always)]
        |c| sigma_deviation_lanes(&xl, &yl, c, u),
        #[inline(always)]
        |c| {
            sigma_deviation_lanes(&xl, &yl, c, u)
                .expect("the f64 quaternion maps cover every angle")
        },
    );
}

/// [`sins_sigma_deviations_generic`] in AVX2 registers where the CPU has them (checked at run
/// time), the portable lanes otherwise: the same IEEE operations, bitwise the same results.
#[inline]
pub(super) fn sins_sigma_deviations(
    x: &SinsState,
    y0: &SinsState,
    offsets: &[Vec15],
    out: &mut [Vec15],
    u: &StrapdownInput,
) {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn wide256(
            x: &SinsState,
            y0: &SinsState,
            offsets: &[Vec15],
            out: &mut [Vec15],
            u: &StrapdownInput,
        ) {
            use crate::math::avx::Avx4;
            sins_sigma_deviations_generic(x, y0, offsets, out, u, Avx4::new, Avx4::lanes);
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            return unsafe { wide256(x, y0, offsets, out, u) };
        }
    }
    sins_sigma_deviations_generic(x, y0, offsets, out, u, F64x4, |v| v.0);
}

/// Discrete process noise of the strapdown blocks `Q_d = G Q_c G^T dt` at the body velocity
/// `nu1` (m/s), with `q_c = [Q_a, Q_g, Q_b_a, Q_b_g]` the continuous-time PSDs and `dt` (s) the
/// step, in the first twelve coordinates of an `N`-dimensional tangent layout that starts with
/// the SINS blocks (nu1, attitude, b_a, b_g), zero elsewhere (no noise on the SINS position,
/// 12..15). Shared with the MAINS filter (`N = 17`), whose first twelve coordinates are the
/// same blocks.
#[inline]
pub(crate) fn strapdown_process_noise<const N: usize>(
    q_c: &[Mat3; 4],
    nu1: &Vec3,
    dt: f64,
) -> SMatrix<f64, N, N> {
    const { assert!(N >= 12) };
    let s = skew(nu1);
    let [qa, qg, qba, qbg] = q_c;
    let mut q = SMatrix::<f64, N, N>::zeros();
    let sqg = s * qg;
    q.fixed_view_mut::<3, 3>(I_NU1, I_NU1)
        .copy_from(&((qa + sqg * s.transpose()) * dt));
    q.fixed_view_mut::<3, 3>(I_NU1, I_ATT)
        .copy_from(&(sqg * dt));
    q.fixed_view_mut::<3, 3>(I_ATT, I_NU1)
        .copy_from(&(sqg.transpose() * dt));
    q.fixed_view_mut::<3, 3>(I_ATT, I_ATT).copy_from(&(qg * dt));
    q.fixed_view_mut::<3, 3>(I_BA, I_BA).copy_from(&(qba * dt));
    q.fixed_view_mut::<3, 3>(I_BG, I_BG).copy_from(&(qbg * dt));
    q
}

impl SinsUkf {
    /// Discrete process noise `Q_d = G Q_c G^T dt` at the current velocity estimate.
    pub fn process_noise(&self) -> Mat15 {
        strapdown_process_noise(&self.q_c, &self.ukf.x.nu1, self.dt)
    }

    /// Time update with one IMU sample: specific force `f_b` (m/s^2) and angular rate `w_b`
    /// (rad/s), both body frame, over the period `dt` given at construction.
    pub fn predict(&mut self, f_b: &Vec3, w_b: &Vec3) -> std::result::Result<(), Divergence> {
        if !f_b.iter().chain(w_b.iter()).all(|v| v.is_finite()) {
            return Err(Divergence::NonFinite);
        }
        let q = self.process_noise();
        let (g, dt) = (self.gravity, self.dt);
        let u = StrapdownInput {
            f_b: (*f_b).into(),
            w_b: (*w_b).into(),
            g,
            dt,
        };
        // the position is passive in sins_propagate: pos' = pos + C(q) nu1 dt; the sigma
        // points are propagated four at a time
        self.ukf.predict_with_deviations::<PASSIVE_TAIL>(
            |x| sins_propagate(x, f_b, w_b, g, dt),
            |x, y0, offsets, out| sins_sigma_deviations(x, y0, offsets, out, &u),
            &q,
        )?;
        self.last_w = *w_b;
        Ok(())
    }
}
