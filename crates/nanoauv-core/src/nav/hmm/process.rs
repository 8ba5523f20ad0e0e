//! HMM time update (paper `eq:fossen`, explicit Euler; equations and the process-noise scaling
//! in the [`super`] module docs): the prediction step in lane form (`hmm_step_lanes`, one state
//! or four sigma points per call, bitwise the same per lane), the sigma-point deviations fed to
//! [`Ukf::predict_with_deviations`](crate::nav::Ukf::predict_with_deviations), and
//! [`HmmUkf::predict`].

use super::state::{HmmLanes, HmmState, HmmVec, HMM_DIM, I_ATT, I_CUR, I_POS, PASSIVE_TAIL};
use super::HmmUkf;
use crate::math::lanes::{by_fours, quat_conj_mul, quat_mul, quat_to_matrix, F64x4};
use crate::math::quat::QuatMaps;
use crate::math::Vec6;
use crate::nav::estimate::Divergence;
use crate::vehicle::{Hydrodynamics, Trim, TrimTerms};

/// Reference step (s) at which the paper's table-1 process-noise stds are per-step values.
pub const DT_REF: f64 = 0.01;

/// Explicit-Euler HMM prediction (paper `eq:fossen`) in lane form: one rotation matrix `C_b^n(q)`
/// serves the current, the restoring forces and the position increment.
#[inline(always)]
fn hmm_step_lanes<T: QuatMaps>(
    hydro: &Hydrodynamics,
    x: &HmmLanes<T>,
    tau: &Vec6,
    trim: &TrimTerms,
    dt: f64,
) -> Option<HmmLanes<T>> {
    let r = quat_to_matrix(&x.q);
    let [cn, ce] = x.current;
    // current in body axes, C_n^b [u_c, v_c, 0]
    let vc_b = [
        r[0][0] * cn + r[1][0] * ce,
        r[0][1] * cn + r[1][1] * ce,
        r[0][2] * cn + r[1][2] * ce,
    ];
    let zero = T::splat(0.0);
    // the current is a random walk in the filter: v_c_dot = 0
    let nu_dot = hydro.nu_dot_lanes(&x.nu, &r[2], tau, trim, &vc_b, &[zero; 3]);
    let dts = T::splat(dt);
    let nu = x.nu;
    // (plain loops, not array::from_fn: the lane code must inline completely)
    let mut pos = x.pos;
    for (i, p) in pos.iter_mut().enumerate() {
        *p = *p + dts * ((r[i][0] * nu[0] + r[i][1] * nu[1]) + r[i][2] * nu[2]);
    }
    let mut nu_next = nu;
    for (n, a) in nu_next.iter_mut().zip(nu_dot) {
        *n = *n + dts * a;
    }
    // q (x) exp(nu2 dt) (= quat_integrate, with the trig-free small-angle exp)
    let dq = T::exp_map(&[nu[3] * dts, nu[4] * dts, nu[5] * dts])?;
    Some(HmmLanes {
        nu: nu_next,
        q: quat_mul(&x.q, &dq),
        current: x.current,
        pos,
    })
}

/// Explicit-Euler HMM prediction of one state (paper `eq:fossen`), free function so that the UKF
/// closure borrows only the hydrodynamic model.
#[inline]
pub(super) fn hmm_step(
    hydro: &Hydrodynamics,
    x: &HmmState,
    tau: &Vec6,
    trim: &TrimTerms,
    dt: f64,
) -> HmmState {
    hmm_step_lanes(hydro, &HmmLanes::of(x), tau, trim, dt)
        .expect("the f64 quaternion maps cover every angle")
        .state()
}

/// `y0 (-) f(x (+) c)` for the lanes of `c` (the HMM sigma-point deviation), `None` if some
/// lane is outside the series ranges of the quaternion maps.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn sigma_deviation_lanes<T: QuatMaps>(
    hydro: &Hydrodynamics,
    x: &HmmLanes<f64>,
    y0: &HmmLanes<f64>,
    c: &[T; HMM_DIM],
    tau: &Vec6,
    trim: &TrimTerms,
    dt: f64,
) -> Option<[T; HMM_DIM]> {
    let s = T::splat;
    // retract (HmmState::retract in lane form)
    let dq = T::exp_map(&[c[I_ATT], c[I_ATT + 1], c[I_ATT + 2]])?;
    let mut nu = [s(0.0); 6];
    for k in 0..6 {
        nu[k] = s(x.nu[k]) + c[k];
    }
    let xq = [s(x.q[0]), s(x.q[1]), s(x.q[2]), s(x.q[3])];
    let xs = HmmLanes {
        nu,
        q: quat_mul(&xq, &dq),
        current: [s(x.current[0]) + c[I_CUR], s(x.current[1]) + c[I_CUR + 1]],
        pos: [
            s(x.pos[0]) + c[I_POS],
            s(x.pos[1]) + c[I_POS + 1],
            s(x.pos[2]) + c[I_POS + 2],
        ],
    };
    let y = hmm_step_lanes(hydro, &xs, tau, trim, dt)?;
    // local (HmmState::local in lane form)
    let y0q = [s(y0.q[0]), s(y0.q[1]), s(y0.q[2]), s(y0.q[3])];
    let att = T::log_map(&quat_conj_mul(&y0q, &y.q))?;
    let mut d = [s(0.0); HMM_DIM];
    for (dk, (yk, y0k)) in d.iter_mut().zip(y.nu.iter().zip(y0.nu.iter())) {
        *dk = *yk - s(*y0k);
    }
    d[I_ATT..I_ATT + 3].copy_from_slice(&att);
    d[I_CUR] = y.current[0] - s(y0.current[0]);
    d[I_CUR + 1] = y.current[1] - s(y0.current[1]);
    for k in 0..3 {
        d[I_POS + k] = y.pos[k] - s(y0.pos[k]);
    }
    Some(d)
}

/// Sigma-point deviations of the HMM prediction, four sigma points per call of the lane code
/// with the lane type `L` ([`F64x4`], or [`Avx4`](crate::math::avx) in AVX2 code); every lane
/// is bitwise the one-point result, so the filter does not depend on how the points are grouped
/// (a batch with a lane outside the quaternion series ranges, or the last partial batch, is
/// evaluated one point at a time).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn hmm_sigma_deviations_generic<L: QuatMaps>(
    hydro: &Hydrodynamics,
    x: &HmmState,
    y0: &HmmState,
    offsets: &[HmmVec],
    out: &mut [HmmVec],
    inputs: (&Vec6, &TrimTerms, f64),
    pack: impl Fn([f64; 4]) -> L,
    unpack: impl Fn(L) -> [f64; 4],
) {
    let (tau, trim, dt) = inputs;
    let (xl, yl) = (HmmLanes::of(x), HmmLanes::of(y0));
    by_fours(
        offsets,
        out,
        pack,
        unpack,
        // the closures must be inlined into the caller's AVX2 build: compiled on their own
        // they lack its target feature and call every lane intrinsic out of line (3x slower)
        #[inline(always)]
        |c| sigma_deviation_lanes(hydro, &xl, &yl, c, tau, trim, dt),
        #[inline(always)]
        |c| {
            sigma_deviation_lanes(hydro, &xl, &yl, c, tau, trim, dt)
                .expect("the f64 quaternion maps cover every angle")
        },
    );
}

/// [`hmm_sigma_deviations_generic`] in AVX2 registers where the CPU has them (checked at run
/// time), the portable lanes otherwise: the same IEEE operations, bitwise the same results.
#[inline]
pub(super) fn hmm_sigma_deviations(
    hydro: &Hydrodynamics,
    x: &HmmState,
    y0: &HmmState,
    offsets: &[HmmVec],
    out: &mut [HmmVec],
    inputs: (&Vec6, &TrimTerms, f64),
) {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn wide256(
            hydro: &Hydrodynamics,
            x: &HmmState,
            y0: &HmmState,
            offsets: &[HmmVec],
            out: &mut [HmmVec],
            inputs: (&Vec6, &TrimTerms, f64),
        ) {
            use crate::math::avx::Avx4;
            hmm_sigma_deviations_generic(
                hydro,
                x,
                y0,
                offsets,
                out,
                inputs,
                Avx4::new,
                Avx4::lanes,
            );
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            return unsafe { wide256(hydro, x, y0, offsets, out, inputs) };
        }
    }
    hmm_sigma_deviations_generic(hydro, x, y0, offsets, out, inputs, F64x4, |v| v.0);
}

impl HmmUkf {
    /// Time update over one step `dt` with the generalised force `tau` (N, N m; body) and the
    /// trim currently applied by the actuators (paper `eq:fossen`, explicit Euler).
    pub fn predict(&mut self, tau: &Vec6, trim: &Trim) -> std::result::Result<(), Divergence> {
        let hydro = &self.hydro;
        let dt = self.dt;
        let trim = &hydro.trim_terms(trim);
        // the position is passive in hmm_step: pos' = pos + dt C(q) nu1; the sigma points
        // are propagated four at a time
        self.ukf.predict_with_deviations::<PASSIVE_TAIL>(
            |x| hmm_step(hydro, x, tau, trim, dt),
            |x, y0, offsets, out| hmm_sigma_deviations(hydro, x, y0, offsets, out, (tau, trim, dt)),
            &self.q_step,
        )
    }
}
