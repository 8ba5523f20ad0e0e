//! Tests of the HMM filter: noise-free and noisy turns, current estimation, heading through
//! +-pi, the AHRS model against the library Euler angles, the batched (lane) sigma points
//! bitwise equal to single points, the passive-tail predict equal to the full predict.

use super::measurement::{ahrs_h, wrap_pi_near};
use super::process::{hmm_sigma_deviations, hmm_sigma_deviations_generic, hmm_step};
use super::*;
use crate::math::lanes::F64x4;
use crate::math::{quat_from_euler, wrap_pi, Quat, Vec6};
use crate::nav::estimate::Divergence;
use crate::nav::ukf::{quat_local, quat_retract, ManifoldState};
use crate::vehicle::{step_rk4, Mismatch, RigidBodyState, Trim, VehicleParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const DT: f64 = 0.01;
const K_P: f64 = 9806.38;
const P0: f64 = 101325.0;

fn hydro() -> Hydrodynamics {
    Hydrodynamics::new(&VehicleParams::default(), &Mismatch::nominal()).unwrap()
}

/// Constant force/moment that holds about `u` m/s surge and `r` rad/s yaw rate (solved from
/// the linearity of nu_dot in tau at nu = [u, 0, 0, 0, 0, r], level).
fn turn_tau(h: &Hydrodynamics, u: f64, r: f64) -> Vec6 {
    let nu = Vec6::new(u, 0.0, 0.0, 0.0, 0.0, r);
    let q = Quat::identity();
    let z = Vec3::zeros();
    let trim = Trim::default();
    let a0 = h.nu_dot(&nu, &q, &Vec6::zeros(), &trim, &z, &z);
    let mut e1 = Vec6::zeros();
    e1[0] = 1.0;
    let mut e6 = Vec6::zeros();
    e6[5] = 1.0;
    let a1 = h.nu_dot(&nu, &q, &e1, &trim, &z, &z) - a0;
    let a6 = h.nu_dot(&nu, &q, &e6, &trim, &z, &z) - a0;
    // solve the 2x2 system for (X, N) zeroing u_dot and r_dot
    let m = nalgebra::Matrix2::new(a1[0], a6[0], a1[5], a6[5]);
    let sol = m.try_inverse().unwrap() * nalgebra::Vector2::new(-a0[0], -a0[5]);
    let mut tau = Vec6::zeros();
    tau[0] = sol.x;
    tau[5] = sol.y;
    tau
}

#[derive(Debug, Default)]
struct RunStats {
    max_pos_err: f64,
    t_max_pos_err: f64,
    max_pos_err_after_30s: f64,
    rms_pos_err: f64,
    max_att_err_deg: f64,
    max_ahrs_innov_deg: f64,
    max_est_step_deg: f64,
    heading_crossings: usize,
    current_err: f64,
    depth_range: (f64, f64),
    speed_range: (f64, f64),
    divergence: Option<(usize, Divergence)>,
}

/// Truth from the nominal model (RK4), filter (explicit Euler) alongside; AHRS at 100 Hz from
/// the true Euler angles, depth at 2 Hz, USBL at 1 Hz; optional white measurement noise.
fn run(
    seconds: f64,
    current_n: Vec3,
    psi0: f64,
    params: &HmmParams,
    noise: Option<u64>,
) -> RunStats {
    let h = hydro();
    let tau = turn_tau(&h, 0.5, 0.05);
    let trim = Trim::default();
    let mut truth = RigidBodyState {
        pos_n: Vec3::new(0.0, 0.0, 10.0),
        q: quat_from_euler(&Vec3::new(0.0, 0.0, psi0)),
        nu: Vec6::new(0.5, 0.0, 0.0, 0.0, 0.0, 0.05),
    };
    let init = NavEstimate {
        pos_n: truth.pos_n,
        q: truth.q,
        nu: truth.nu,
    };
    let mut f = HmmUkf::new(params, hydro(), &init, K_P, P0, DT).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(noise.unwrap_or(0));
    let sigma = if noise.is_some() { 1.0 } else { 0.0 };
    let mut gauss = move || -> f64 { sigma * rng.sample::<f64, _>(StandardNormal) };
    let zero = Vec3::zeros();
    let steps = (seconds / DT).round() as usize;
    let mut st = RunStats {
        depth_range: (f64::INFINITY, f64::NEG_INFINITY),
        speed_range: (f64::INFINITY, f64::NEG_INFINITY),
        ..Default::default()
    };
    let mut sq = 0.0;
    let mut prev_q = f.estimate().q;
    let mut prev_psi_true = psi0;
    for k in 1..=steps {
        truth = step_rk4(&h, &truth, &tau, &trim, &current_n, &zero, DT);
        let res = (|| -> std::result::Result<(), Divergence> {
            f.predict(&tau, &trim)?;
            let e = euler_from_quat(&truth.q);
            let ra = params.r_ahrs_std;
            let meas = Vec3::new(
                wrap_pi(e.x + ra[0] * gauss()),
                e.y + ra[1] * gauss(),
                wrap_pi(e.z + ra[2] * gauss()),
            );
            let inn = f.update_ahrs(&meas)?;
            st.max_ahrs_innov_deg = st.max_ahrs_innov_deg.max(inn.norm().to_degrees());
            if k % 50 == 0 {
                f.update_depth(K_P * truth.pos_n.z + P0 + params.depth_std_pa * gauss())?;
            }
            if k % 100 == 0 {
                let fix = truth.pos_n + Vec3::new(gauss(), gauss(), gauss()) * params.usbl_std_m;
                f.update_usbl(&fix, 1.0)?;
            }
            Ok(())
        })();
        if let Err(d) = res {
            st.divergence = Some((k, d));
            return st;
        }
        let est = f.estimate();
        let pe = (est.pos_n - truth.pos_n).norm();
        if pe > st.max_pos_err {
            st.max_pos_err = pe;
            st.t_max_pos_err = k as f64 * DT;
        }
        sq += pe * pe;
        if k as f64 * DT > 30.0 {
            st.max_pos_err_after_30s = st.max_pos_err_after_30s.max(pe);
        }
        st.max_att_err_deg = st
            .max_att_err_deg
            .max(quat_local(&truth.q, &est.q).norm().to_degrees());
        st.max_est_step_deg = st
            .max_est_step_deg
            .max(quat_local(&prev_q, &est.q).norm().to_degrees());
        prev_q = est.q;
        let psi_true = euler_from_quat(&truth.q).z;
        if (psi_true - prev_psi_true).abs() > std::f64::consts::PI {
            st.heading_crossings += 1;
        }
        prev_psi_true = psi_true;
        st.depth_range = (
            st.depth_range.0.min(truth.pos_n.z),
            st.depth_range.1.max(truth.pos_n.z),
        );
        let u = truth.nu[0];
        st.speed_range = (st.speed_range.0.min(u), st.speed_range.1.max(u));
    }
    st.rms_pos_err = (sq / steps as f64).sqrt();
    let c = f.current_n();
    st.current_err = ((c[0] - current_n.x).powi(2) + (c[1] - current_n.y).powi(2)).sqrt();
    st
}

#[test]
fn retract_local_round_trip() {
    let x = HmmState {
        nu: Vec6::new(0.5, 0.1, -0.1, 0.01, 0.02, 0.03),
        pos_n: Vec3::new(1.0, 2.0, 3.0),
        q: quat_from_euler(&Vec3::new(0.1, -0.2, 3.1)),
        current_ne: Vector2::new(0.1, -0.2),
    };
    let mut dx = HmmVec::zeros();
    for i in 0..HMM_DIM {
        dx[i] = 0.01 * (i as f64 + 1.0) * if i % 2 == 0 { 1.0 } else { -1.0 };
    }
    let y = x.retract(&dx);
    assert!((x.local(&y) - dx).norm() < 1e-12);
    assert!(x.local(&x).norm() < 1e-15);
}

#[test]
fn ahrs_model_matches_library_euler_angles() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut worst: f64 = 0.0;
    for n in 0..20000 {
        // references everywhere, incl. heading and roll near +-pi, pitch near +-90 deg
        let e_ref = Vec3::new(
            std::f64::consts::PI * (2.0 * rng.random::<f64>() - 1.0),
            1.5 * (2.0 * rng.random::<f64>() - 1.0),
            std::f64::consts::PI * (2.0 * rng.random::<f64>() - 1.0),
        );
        let q_ref = quat_from_euler(&e_ref);
        let e_ref = euler_from_quat(&q_ref);
        // sigma-point-like offsets (tiny to 0.5 rad) about the reference
        let scale = [1e-6, 1e-3, 0.05, 0.5][n % 4];
        let dth = Vec3::new(
            rng.sample::<f64, _>(StandardNormal),
            rng.sample::<f64, _>(StandardNormal),
            rng.sample::<f64, _>(StandardNormal),
        ) * scale;
        let q = quat_retract(&q_ref, &dth);
        let e = euler_from_quat(&q);
        let expect = Vec3::new(
            e_ref.x + wrap_pi(e.x - e_ref.x),
            e.y,
            e_ref.z + wrap_pi(e.z - e_ref.z),
        );
        let got = ahrs_h(&q, &e_ref, e_ref.x.sin_cos(), e_ref.z.sin_cos());
        // pitch near +-90 deg makes roll/heading ill-conditioned (both extractions lose
        // digits there): compare relative to 1/cos(theta)
        let cond = 1.0 / e.y.cos().abs().max(1e-3);
        let err = (got - expect).abs();
        let dw = |a: f64| wrap_pi(a).abs();
        let err = Vec3::new(dw(err.x), err.y, dw(err.z));
        worst = worst.max(err.x.max(err.z) / cond).max(err.y);
    }
    assert!(worst < 1e-13, "{worst:e}");
    for a in [-4.0, -3.2, -1.0, 0.0, 1.0, 3.1, 3.2, 7.0] {
        assert!((wrap_pi_near(a) - wrap_pi(a)).abs() < 1e-15, "{a}");
    }
    assert_eq!(
        wrap_pi_near(std::f64::consts::PI),
        wrap_pi(std::f64::consts::PI)
    );
}

#[test]
fn batched_sigma_points_equal_single_points_bitwise() {
    // four sigma points per call of the lane code (AVX2 where available): every point is
    // bitwise the point evaluated alone, whatever it is grouped with, including a group
    // with an attitude offset outside the series range (evaluated one at a time) and the
    // last partial group
    let h = hydro();
    let tau = turn_tau(&h, 0.5, 0.05);
    let tt = h.trim_terms(&Trim {
        delta_buoyancy_n: 0.01,
        mass_x_m: 0.002,
    });
    let x = HmmState {
        nu: Vec6::new(0.5, 0.02, 0.01, 0.01, -0.02, 0.05),
        pos_n: Vec3::new(3.0, -4.0, 10.0),
        q: quat_from_euler(&Vec3::new(0.1, 0.05, 2.0)),
        current_ne: Vector2::new(0.05, -0.03),
    };
    let y0 = hmm_step(&h, &x, &tau, &tt, DT);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut offsets: Vec<HmmVec> = (0..11)
        .map(|_| HmmVec::from_fn(|_, _| 0.01 * rng.sample::<f64, _>(StandardNormal)))
        .collect();
    offsets[5][I_ATT] = 0.8; // |d_theta| > 0.5 rad: libm path for its group
    let mut batched = vec![HmmVec::zeros(); offsets.len()];
    hmm_sigma_deviations(&h, &x, &y0, &offsets, &mut batched, (&tau, &tt, DT));
    let mut portable = vec![HmmVec::zeros(); offsets.len()];
    hmm_sigma_deviations_generic(
        &h,
        &x,
        &y0,
        &offsets,
        &mut portable,
        (&tau, &tt, DT),
        F64x4,
        |v| v.0,
    );
    for (i, c) in offsets.iter().enumerate() {
        let mut single = [HmmVec::zeros()];
        hmm_sigma_deviations(
            &h,
            &x,
            &y0,
            std::slice::from_ref(c),
            &mut single,
            (&tau, &tt, DT),
        );
        assert_eq!(batched[i], single[0], "point {i}");
        assert_eq!(portable[i], single[0], "point {i}");
        // and it is y0 (-) f(x (+) c) of the nalgebra state operations, to rounding
        let want = y0.local(&hmm_step(&h, &x.retract(c), &tau, &tt, DT));
        assert!((want - single[0]).norm() < 1e-13, "point {i}");
    }
}

#[test]
fn passive_position_predict_equals_full_predict() {
    let h = hydro();
    let tau = turn_tau(&h, 0.5, 0.05);
    let trim = Trim {
        delta_buoyancy_n: 0.01,
        mass_x_m: 0.002,
    };
    // the identity f(x (+) [0; d]) = f(x) (+) [0; d] of the position tail ...
    let x = HmmState {
        nu: Vec6::new(0.5, 0.02, 0.01, 0.01, -0.02, 0.05),
        pos_n: Vec3::new(3.0, -4.0, 10.0),
        q: quat_from_euler(&Vec3::new(0.1, 0.05, 2.0)),
        current_ne: Vector2::new(0.05, -0.03),
    };
    let mut d = HmmVec::zeros();
    d.fixed_rows_mut::<3>(I_POS)
        .copy_from(&Vec3::new(0.7, -1.3, 0.4));
    let lhs = hmm_step(&h, &x.retract(&d), &tau, &h.trim_terms(&trim), DT);
    let rhs = hmm_step(&h, &x, &tau, &h.trim_terms(&trim), DT).retract(&d);
    assert!(lhs.local(&rhs).norm() < 1e-14);
    // ... makes the tail-skipping predict equal to the full one, with a correlated P
    let init = NavEstimate {
        pos_n: x.pos_n,
        q: x.q,
        nu: x.nu,
    };
    let p = HmmParams {
        p0_current_std: 0.1,
        ..Default::default()
    };
    let mut f = HmmUkf::new(&p, hydro(), &init, K_P, P0, DT).unwrap();
    for k in 1..=300 {
        f.predict(&tau, &trim).unwrap();
        let e = euler_from_quat(&f.state().q);
        f.update_ahrs(&(e + Vec3::new(0.01, -0.005, 0.02))).unwrap();
        if k % 100 == 0 {
            f.update_usbl(&(f.state().pos_n + Vec3::new(0.5, -0.3, 0.2)), 1.0)
                .unwrap();
        }
    }
    assert!(f.ukf.p[(I_POS, 0)].abs() > 1e-6 && f.ukf.p[(I_POS + 1, I_ATT + 2)].abs() > 1e-9);
    let mut full = f.ukf.clone();
    full.predict(
        |x| hmm_step(&h, x, &tau, &h.trim_terms(&trim), DT),
        &f.q_step,
    )
    .unwrap();
    f.predict(&tau, &trim).unwrap();
    let dx = full.x.local(&f.ukf.x).abs().max();
    let dp = (full.p - f.ukf.p).abs().max();
    assert!(dx < 1e-12 && dp < 1e-12, "{dx:e} {dp:e}");
}

#[test]
fn process_noise_is_per_step_at_100hz_and_scales_with_dt() {
    let p = HmmParams::default();
    let init = NavEstimate::at_rest(Vec3::new(0.0, 0.0, 10.0));
    let f = HmmUkf::new(&p, hydro(), &init, K_P, P0, DT).unwrap();
    let q = f.process_noise();
    assert!((q[(0, 0)].sqrt() - 1e-3).abs() < 1e-15);
    assert!((q[(I_POS, I_POS)].sqrt() - 0.01).abs() < 1e-15);
    assert!((q[(I_ATT, I_ATT)].sqrt() - 0.01f64.to_radians()).abs() < 1e-15);
    assert!((q[(I_CUR + 1, I_CUR + 1)].sqrt() - 1e-3).abs() < 1e-15);
    let f2 = HmmUkf::new(&p, hydro(), &init, K_P, P0, 0.02).unwrap();
    assert!((f2.process_noise()[(I_POS, I_POS)] / q[(I_POS, I_POS)] - 2.0).abs() < 1e-12);
    // tuning a = [Q_nu1, Q_eta1, Q_nu2, Q_eta2, R_AHRS]
    let t = crate::nav::params::apply_tuning_hmm(&p, &[1.0, 2.0, 0.0, -1.0, 0.0]).unwrap();
    let ft = HmmUkf::new(&t, hydro(), &init, K_P, P0, DT).unwrap();
    let qt = ft.process_noise();
    assert!((qt[(0, 0)] / q[(0, 0)] - 10.0).abs() < 1e-9);
    assert!((qt[(I_POS, I_POS)] / q[(I_POS, I_POS)] - 100.0).abs() < 1e-9);
    assert!((qt[(3, 3)] / q[(3, 3)] - 1.0).abs() < 1e-9);
    assert!((qt[(I_ATT, I_ATT)] / q[(I_ATT, I_ATT)] - 0.1).abs() < 1e-9);
    let sd = f.std_devs();
    assert!(
        (sd[0] - 0.5).abs() < 1e-12 && (sd[6] - 0.25).abs() < 1e-12 && (sd[9] - 0.5).abs() < 1e-12
    );
    assert!((sd[5] - 2.5f64.to_radians()).abs() < 1e-12);
    assert_eq!(f.current_n(), [0.0, 0.0]);
}

#[test]
fn bad_construction_is_an_error() {
    let init = NavEstimate::at_rest(Vec3::zeros());
    let p = HmmParams::default();
    assert!(HmmUkf::new(&p, hydro(), &init, K_P, P0, 0.0).is_err());
    assert!(HmmUkf::new(&p, hydro(), &init, -1.0, P0, DT).is_err());
    let mut bad = p.clone();
    bad.p0_current_std = -1.0;
    assert!(HmmUkf::new(&bad, hydro(), &init, K_P, P0, DT).is_err());
    let mut f = HmmUkf::new(&p, hydro(), &init, K_P, P0, DT).unwrap();
    assert_eq!(f.update_depth(f64::NAN), Err(Divergence::NonFinite));
    assert_eq!(
        f.update_usbl(&Vec3::zeros(), 0.0),
        Err(Divergence::NonFinite)
    );
}

#[test]
fn prediction_without_uncertainty_is_the_euler_step() {
    // With (almost) zero covariance the UKF mean is the explicit Euler step of `eq:fossen`.
    let mut p = HmmParams::default();
    for v in [
        &mut p.p0_nu1_std,
        &mut p.p0_nu2_std,
        &mut p.p0_eta1_std,
        &mut p.p0_att_std,
        &mut p.p0_current_std,
    ] {
        *v = 1e-9;
    }
    let h = hydro();
    let init = NavEstimate {
        pos_n: Vec3::new(1.0, 2.0, 10.0),
        q: quat_from_euler(&Vec3::new(0.1, 0.05, 1.0)),
        nu: Vec6::new(0.5, 0.02, 0.01, 0.01, -0.02, 0.05),
    };
    let mut f = HmmUkf::new(&p, hydro(), &init, K_P, P0, DT).unwrap();
    let tau = turn_tau(&h, 0.5, 0.05);
    let x0 = f.state().clone();
    f.predict(&tau, &Trim::default()).unwrap();
    let expect = hmm_step(&h, &x0, &tau, &h.trim_terms(&Trim::default()), DT);
    assert!(
        expect.local(f.state()).norm() < 1e-9,
        "{:?}",
        expect.local(f.state())
    );
}

#[test]
fn turn_noise_free_keeps_position_error_small() {
    // Paper P0 (current std 5 m/s): the second-order unscented-transform terms of the
    // current uncertainty in nu_dot give a transient of a few decimetres in the first
    // seconds (measured 0.47 m at t = 4 s), then the error collapses.
    let st = run(300.0, Vec3::zeros(), 0.3, &HmmParams::default(), None);
    println!("noise-free turn, paper P0: {st:?}");
    assert!(st.divergence.is_none(), "{st:?}");
    assert!(
        st.speed_range.0 > 0.4 && st.speed_range.1 < 0.6,
        "not a 0.5 m/s run: {st:?}"
    );
    assert!(st.heading_crossings >= 2, "not a turn: {st:?}");
    assert!(st.max_pos_err < 0.6, "{st:?}");
    assert!(st.max_pos_err_after_30s < 0.2, "{st:?}");
    assert!(st.max_att_err_deg < 0.5, "{st:?}");
    // With a current prior matched to the problem (0.1 m/s) the error stays below 0.2 m
    // over the whole run.
    let p = HmmParams {
        p0_current_std: 0.1,
        ..Default::default()
    };
    let st = run(300.0, Vec3::zeros(), 0.3, &p, None);
    println!("noise-free turn, current P0 0.1 m/s: {st:?}");
    assert!(st.divergence.is_none(), "{st:?}");
    assert!(st.max_pos_err < 0.2, "{st:?}");
    assert!(st.max_att_err_deg < 0.1, "{st:?}");
}

#[test]
fn current_estimate_converges() {
    let c = Vec3::new(0.1, 0.0, 0.0);
    let st = run(300.0, c, 0.0, &HmmParams::default(), None);
    println!("current 0.1 m/s north: {st:?}");
    assert!(st.divergence.is_none(), "{st:?}");
    assert!(st.current_err < 0.03, "{st:?}");
    assert!(st.max_pos_err < 1.0, "{st:?}");
}

#[test]
fn heading_crossing_pi_has_no_jump() {
    let st = run(
        150.0,
        Vec3::zeros(),
        170f64.to_radians(),
        &HmmParams::default(),
        None,
    );
    println!("heading crossing: {st:?}");
    assert!(st.divergence.is_none(), "{st:?}");
    assert!(st.heading_crossings >= 1, "{st:?}");
    assert!(st.max_ahrs_innov_deg < 5.0, "{st:?}");
    // consecutive estimates differ by the motion only (0.05 rad/s * 0.01 s = 0.03 deg)
    assert!(st.max_est_step_deg < 0.1, "{st:?}");
    assert!(st.max_att_err_deg < 0.5, "{st:?}");
}

#[test]
fn alpha_1e3_noisy_run_does_not_diverge() {
    let p = HmmParams::default();
    assert_eq!(p.ukf.alpha, 1e-3);
    let st = run(300.0, Vec3::new(0.05, -0.05, 0.0), 2.0, &p, Some(11));
    println!("noisy run alpha 1e-3: {st:?}");
    assert!(st.divergence.is_none(), "{st:?}");
    assert!(st.rms_pos_err < 1.0, "{st:?}");
    assert!(st.max_att_err_deg < 5.0, "{st:?}");
    // the AHRS innovation never shows a 2 pi wrap
    assert!(st.max_ahrs_innov_deg < 10.0, "{st:?}");
}

#[test]
fn filter_cycle_does_not_allocate() {
    let h = hydro();
    let tau = turn_tau(&h, 0.5, 0.05);
    let trim = Trim::default();
    let init = NavEstimate {
        pos_n: Vec3::new(1.0, 2.0, 10.0),
        q: quat_from_euler(&Vec3::new(0.1, 0.05, 1.0)),
        nu: Vec6::new(0.5, 0.02, 0.01, 0.01, -0.02, 0.05),
    };
    let mut f = HmmUkf::new(&HmmParams::default(), h, &init, K_P, P0, DT).unwrap();
    let e = euler_from_quat(&init.q) + Vec3::new(0.01, -0.005, 0.02);
    let n = crate::nav::test_alloc::count_allocs(|| {
        f.predict(&tau, &trim).unwrap();
        f.update_ahrs(&e).unwrap();
        f.update_depth(K_P * 10.2 + P0).unwrap();
        f.update_usbl(&Vec3::new(1.3, 2.1, 10.1), 1.0).unwrap();
        let _ = f.std_devs();
        let _ = f.estimate();
    });
    assert_eq!(n, 0, "allocations in one filter cycle");
}
