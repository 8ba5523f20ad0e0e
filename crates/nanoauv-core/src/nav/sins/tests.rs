//! Tests of the SINS filter: noise-free circles stay on the truth (with roll, pitch and a heading
//! through 180 deg), the block and passive-tail shortcuts equal the full UKF steps, no allocation
//! per filter cycle.

use nalgebra::{SMatrix, SVector};

use super::state::seg;
use super::*;
use crate::math::{quat_from_euler, quat_integrate, wrap_pi, Quat};
use crate::nav::ukf::{quat_local, sub_residual};

const G: f64 = 9.81;
const K_P: f64 = 9806.38;
const P0: f64 = 101325.0;

fn field() -> Vec3 {
    Vec3::new(17983.6e-9, -4755.4e-9, -32898.3e-9)
}

/// Exact kinematics of a vehicle on a horizontal circle at constant depth: constant body
/// velocity nu1 and body rate w, constant roll/pitch, psi_dot = r.
struct Circle {
    u: f64,
    radius: f64,
    depth: f64,
    psi0: f64,
    phi: f64,
    theta: f64,
}

impl Circle {
    fn r(&self) -> f64 {
        self.u / self.radius
    }
    /// body rate for constant phi, theta and psi_dot = r: w = T^-1 [0, 0, r]
    /// (Fossen 2011 eq. 2.28 inverted)
    fn w_b(&self) -> Vec3 {
        let (sp, cp) = self.phi.sin_cos();
        let (st, ct) = self.theta.sin_cos();
        let psid = self.r();
        Vec3::new(-st * psid, sp * ct * psid, cp * ct * psid)
    }
    fn q(&self, t: f64) -> Quat {
        quat_from_euler(&Vec3::new(self.phi, self.theta, self.psi0 + self.r() * t))
    }
    /// body velocity such that the NED velocity is horizontal with speed u along psi
    /// (constant in the body frame)
    fn nu1(&self, t: f64) -> Vec3 {
        let psi = self.psi0 + self.r() * t;
        self.q(t)
            .inverse_transform_vector(&Vec3::new(self.u * psi.cos(), self.u * psi.sin(), 0.0))
    }
    fn pos(&self, t: f64) -> Vec3 {
        let psi = self.psi0 + self.r() * t;
        Vec3::new(
            self.radius * (psi.sin() - self.psi0.sin()),
            -self.radius * (psi.cos() - self.psi0.cos()),
            self.depth,
        )
    }
    /// f = nu1_dot + w x nu1 - C_n^b g_n with nu1_dot = 0 (transport term included)
    fn f_b(&self, t: f64) -> Vec3 {
        let nu1 = self.nu1(t);
        self.w_b().cross(&nu1) - self.q(t).inverse_transform_vector(&Vec3::new(0.0, 0.0, G))
    }
}

fn make_filter(c: &Circle) -> SinsUkf {
    let init = NavEstimate {
        pos_n: c.pos(0.0),
        q: c.q(0.0),
        nu: Vec6::new(c.nu1(0.0).x, c.nu1(0.0).y, c.nu1(0.0).z, 0.0, 0.0, 0.0),
    };
    SinsUkf::new(&SinsParams::default(), &init, field(), K_P, P0, 0.01).unwrap()
}

/// `secs` seconds on the circle with noise-free IMU (100 Hz), MAG (100 Hz), depth (2 Hz)
/// and USBL (1 Hz). Returns (max position error, max attitude error rad, max heading step).
fn run_circle(c: &Circle, secs: usize) -> (f64, f64, f64) {
    let mut filt = make_filter(c);
    let dt = 0.01;
    let mut max_pos: f64 = 0.0;
    let mut max_att: f64 = 0.0;
    let mut max_psi_step: f64 = 0.0;
    let mut psi_prev = euler_from_quat(&filt.estimate().q).z;
    let steps = secs * 100;
    // the analytic attitude equals the exponential-map integration of the constant w
    let mut q_true = c.q(0.0);
    for k in 0..steps {
        let t = k as f64 * dt;
        filt.predict(&c.f_b(t), &c.w_b()).unwrap();
        q_true = quat_integrate(&q_true, &c.w_b(), dt);
        let t1 = (k + 1) as f64 * dt;
        assert!(quat_local(&q_true, &c.q(t1)).norm() < 1e-9);
        filt.update_mag(&c.q(t1).inverse_transform_vector(&field()))
            .unwrap();
        if (k + 1) % 50 == 0 {
            filt.update_depth(K_P * c.depth + P0).unwrap();
        }
        if (k + 1) % 100 == 0 {
            filt.update_usbl(&c.pos(t1), 0.1).unwrap();
        }
        let e = filt.estimate();
        max_pos = max_pos.max((e.pos_n - c.pos(t1)).norm());
        max_att = max_att.max(quat_local(&c.q(t1), &e.q).norm());
        let psi = euler_from_quat(&e.q).z;
        max_psi_step = max_psi_step.max(wrap_pi(psi - psi_prev).abs());
        psi_prev = psi;
    }
    filt.state_status().unwrap();
    eprintln!(
        "circle {secs} s: max |pos err| {max_pos:.3e} m, max att err {max_att:.3e} rad, \
         max heading step {max_psi_step:.3e} rad"
    );
    (max_pos, max_att, max_psi_step)
}

#[test]
fn circle_noise_free_stays_on_truth() {
    let c = Circle {
        u: 0.5,
        radius: 10.0,
        depth: 10.0,
        psi0: 0.3,
        phi: 0.0,
        theta: 0.0,
    };
    let (pos, att, _) = run_circle(&c, 300);
    assert!(pos < 0.05, "max position error {pos} m");
    assert!(att < 1e-3, "max attitude error {att} rad");
}

#[test]
fn circle_with_roll_and_pitch_stays_on_truth() {
    // the transport term matters here: without -w x nu1 the filter sees a spurious
    // lateral acceleration of r*u and drifts off
    let c = Circle {
        u: 0.5,
        radius: 5.0,
        depth: 20.0,
        psi0: -1.0,
        phi: 0.1,
        theta: -0.15,
    };
    let (pos, att, _) = run_circle(&c, 300);
    assert!(pos < 0.05, "max position error {pos} m");
    assert!(att < 1e-3, "max attitude error {att} rad");
}

#[test]
fn heading_through_180_has_no_jump() {
    // start just before +180 deg and turn through it (psi passes pi at t = 2 s)
    let c = Circle {
        u: 0.5,
        radius: 10.0,
        depth: 10.0,
        psi0: std::f64::consts::PI - 0.1,
        phi: 0.0,
        theta: 0.0,
    };
    let (pos, att, step) = run_circle(&c, 20);
    // psi moves by r dt = 5e-4 rad per step: any wrap artefact would be ~2 pi
    assert!(step < 1e-3, "heading step {step}");
    assert!(att < 1e-3 && pos < 0.05, "{att} {pos}");
}

#[test]
fn specific_force_generator_has_transport_term() {
    // guards the test generator itself: the specific force contains w x nu1 = [0, r u, 0]
    let c = Circle {
        u: 0.5,
        radius: 10.0,
        depth: 10.0,
        psi0: 0.0,
        phi: 0.0,
        theta: 0.0,
    };
    let f = c.f_b(0.0);
    assert!((f - Vec3::new(0.0, c.r() * c.u, -G)).norm() < 1e-12);
}

#[test]
fn estimate_std_devs_and_status() {
    let c = Circle {
        u: 0.5,
        radius: 10.0,
        depth: 10.0,
        psi0: 0.0,
        phi: 0.0,
        theta: 0.0,
    };
    let mut filt = make_filter(&c);
    let s = filt.std_devs();
    let p = SinsParams::default();
    assert!((s[0] - 0.5).abs() < 1e-12 && (s[6] - 0.25).abs() < 1e-12);
    assert!((s[5] - p.p0_att_std).abs() < 1e-12);
    assert!((s[9] - p.p0_bg_std).abs() < 1e-15);
    filt.predict(&c.f_b(0.0), &c.w_b()).unwrap();
    let e = filt.estimate();
    assert!((e.nu[5] - c.r()).abs() < 1e-12);
    assert!(filt.state_status().is_ok());
    let nan = Vec3::new(f64::NAN, 0.0, 0.0);
    assert_eq!(filt.predict(&nan, &c.w_b()), Err(Divergence::NonFinite));
    assert_eq!(
        filt.update_usbl(&Vec3::zeros(), f64::INFINITY),
        Err(Divergence::NonFinite)
    );
    assert_eq!(filt.update_depth(f64::NAN), Err(Divergence::NonFinite));
    assert_eq!(filt.update_mag(&nan), Err(Divergence::NonFinite));
    assert!(filt.state_status().is_ok());
}

#[test]
fn depth_update_pulls_depth() {
    let c = Circle {
        u: 0.5,
        radius: 10.0,
        depth: 10.0,
        psi0: 0.0,
        phi: 0.0,
        theta: 0.0,
    };
    let mut filt = make_filter(&c);
    // measured 1 m deeper: sigma_d = 0.5 m, sigma_p = 2500 Pa = 0.255 m: linear KF gain
    let nu = filt.update_depth(K_P * 11.0 + P0).unwrap();
    assert!((nu - K_P).abs() < 1e-6);
    let rd = (2500.0 / K_P) * (2500.0 / K_P);
    let expect = 10.0 + 0.25 / (0.25 + rd);
    let d = filt.estimate().pos_n.z;
    assert!((d - expect).abs() < 1e-9, "{d}");
}

#[test]
fn invalid_construction_is_error() {
    let init = NavEstimate::at_rest(Vec3::new(0.0, 0.0, 10.0));
    let p = SinsParams::default();
    assert!(SinsUkf::new(&p, &init, Vec3::zeros(), K_P, P0, 0.01).is_err());
    assert!(SinsUkf::new(&p, &init, field(), K_P, P0, 0.0).is_err());
    let mut bad = p.clone();
    bad.ukf.alpha = -1.0;
    assert!(SinsUkf::new(&bad, &init, field(), K_P, P0, 0.01).is_err());
}

#[test]
fn block_updates_match_full_updates() {
    // The block updates draw their sigma points from the block-first Cholesky factor, the
    // full update from the factor in state order: for the linear depth and USBL models the
    // two are the same update (to rounding); for the nonlinear magnetometer they are two
    // square roots of the same covariance and agree in the UT's order (the test in ukf/tests.rs
    // checks update_block against the full update of the block-first state to rounding).
    let c = Circle {
        u: 0.5,
        radius: 10.0,
        depth: 10.0,
        psi0: 0.0,
        phi: 0.1,
        theta: 0.2,
    };
    let mut filt = make_filter(&c);
    for k in 0..200 {
        let t = k as f64 * 0.01;
        filt.predict(&c.f_b(t), &c.w_b()).unwrap();
        filt.update_mag(&c.q(t + 0.01).inverse_transform_vector(&field()))
            .unwrap();
    }
    let rel = |a: f64, b: f64| a / b.max(1e-300);
    // magnetometer: corrections agree to 1 % (measured 0.12 %)
    let m = c.q(2.0).inverse_transform_vector(&field()) * 1.01;
    let field = field();
    let mut full = filt.ukf.clone();
    let x_prior = filt.ukf.x.clone();
    full.update(
        |x| x.q.inverse_transform_vector(&field),
        &m,
        &filt.r_mag,
        sub_residual,
    )
    .unwrap();
    filt.update_mag(&m).unwrap();
    let dx_full = x_prior.local(&full.x);
    let dx = x_prior.local(&filt.ukf.x);
    assert!(dx_full.norm() > 1e-5, "the test needs a real correction");
    assert!(rel((dx - dx_full).norm(), dx_full.norm()) < 1e-2);
    assert!(rel((filt.ukf.p - full.p).norm(), full.p.norm()) < 1e-6);
    // USBL and depth (linear): the same update to rounding
    let fix = c.pos(2.0) + Vec3::new(0.3, -0.2, 0.1);
    let r = Mat3::identity() * (filt.aiding.usbl_std_m * 0.2).powi(2);
    let mut full = filt.ukf.clone();
    let x_prior = filt.ukf.x.clone();
    full.update(|x| x.pos_n, &fix, &r, sub_residual).unwrap();
    filt.update_usbl(&fix, 0.2).unwrap();
    let dx_full = x_prior.local(&full.x);
    assert!(dx_full.norm() > 0.1);
    assert!(
        rel(
            (x_prior.local(&filt.ukf.x) - dx_full).norm(),
            dx_full.norm()
        ) < 1e-12
    );
    assert!(rel((filt.ukf.p - full.p).norm(), full.p.norm()) < 1e-12);
    let pressure = K_P * (c.pos(2.0).z + 0.2) + P0;
    let mut full = filt.ukf.clone();
    let x_prior = filt.ukf.x.clone();
    let (k_p, p0) = (K_P, P0);
    full.update(
        |x| SVector::<f64, 1>::new(k_p * x.pos_n.z + p0),
        &SVector::<f64, 1>::new(pressure),
        &SMatrix::<f64, 1, 1>::new(filt.aiding.r_depth),
        sub_residual,
    )
    .unwrap();
    filt.update_depth(pressure).unwrap();
    let dx_full = x_prior.local(&full.x);
    assert!(dx_full.norm() > 1e-3);
    assert!(
        rel(
            (x_prior.local(&filt.ukf.x) - dx_full).norm(),
            dx_full.norm()
        ) < 1e-10
    );
    assert!(rel((filt.ukf.p - full.p).norm(), full.p.norm()) < 1e-12);
}

#[test]
fn passive_position_predict_equals_full_predict() {
    // the identity f(x (+) [0; d]) = f(x) (+) [0; d] of the position tail ...
    let c = Circle {
        u: 0.5,
        radius: 5.0,
        depth: 20.0,
        psi0: -1.0,
        phi: 0.1,
        theta: -0.15,
    };
    let x = SinsState {
        nu1: c.nu1(0.0),
        pos_n: c.pos(0.0),
        q: c.q(0.0),
        b_a: Vec3::new(0.01, -0.02, 0.03),
        b_g: Vec3::new(-1e-3, 2e-3, 5e-4),
    };
    let (f, w) = (c.f_b(0.0), c.w_b());
    let mut d = Vec15::zeros();
    d.fixed_rows_mut::<3>(I_POS)
        .copy_from(&Vec3::new(0.7, -1.3, 0.4));
    let lhs = sins_propagate(&x.retract(&d), &f, &w, G, 0.01);
    let rhs = sins_propagate(&x, &f, &w, G, 0.01).retract(&d);
    assert!(lhs.local(&rhs).norm() < 1e-14);
    // ... makes the tail-skipping predict equal to the full one, with a fully correlated P
    let mut filt = make_filter(&c);
    for k in 0..300 {
        let t = k as f64 * 0.01;
        filt.predict(&c.f_b(t), &c.w_b()).unwrap();
        filt.update_mag(&(c.q(t + 0.01).inverse_transform_vector(&field()) * 1.002))
            .unwrap();
        if (k + 1) % 100 == 0 {
            filt.update_usbl(&(c.pos(t + 0.01) + Vec3::new(0.5, -0.3, 0.2)), 0.3)
                .unwrap();
        }
    }
    assert!(filt.ukf.p[(I_POS, I_NU1)].abs() > 1e-6 && filt.ukf.p[(I_POS, I_ATT + 2)].abs() > 1e-9);
    let mut full = filt.ukf.clone();
    let q = filt.process_noise();
    let (f, w) = (c.f_b(3.0), c.w_b());
    full.predict(|x| sins_propagate(x, &f, &w, G, 0.01), &q)
        .unwrap();
    filt.predict(&f, &w).unwrap();
    let dx = full.x.local(&filt.ukf.x).abs().max();
    let dp = (full.p - filt.ukf.p).abs().max();
    assert!(dx < 1e-12 && dp < 1e-12, "{dx:e} {dp:e}");
}

#[test]
fn retract_local_round_trip() {
    let x = SinsState {
        nu1: Vec3::new(0.5, 0.1, -0.1),
        pos_n: Vec3::new(1.0, 2.0, 3.0),
        q: quat_from_euler(&Vec3::new(0.1, -0.2, 3.1)),
        b_a: Vec3::new(0.01, 0.02, 0.03),
        b_g: Vec3::new(-1e-3, 1e-3, 2e-3),
    };
    let mut dx = Vec15::zeros();
    for i in 0..SINS_DIM {
        dx[i] = 0.01 * (i as f64 + 1.0) * if i % 2 == 0 { 1.0 } else { -1.0 };
    }
    let y = x.retract(&dx);
    assert!((x.local(&y) - dx).norm() < 1e-12);
    assert!((y.pos_n - x.pos_n - seg(&dx, I_POS)).norm() < 1e-15);
    assert!((quat_local(&x.q, &y.q) - seg(&dx, I_ATT)).norm() < 1e-15);
    assert!((y.b_g - x.b_g - seg(&dx, I_BG)).norm() < 1e-15);
}

#[test]
fn predict_and_mag_update_do_not_allocate() {
    let c = Circle {
        u: 0.5,
        radius: 10.0,
        depth: 10.0,
        psi0: 0.0,
        phi: 0.1,
        theta: 0.2,
    };
    let mut filt = make_filter(&c);
    let (f, w) = (c.f_b(0.0), c.w_b());
    let m = c.q(0.01).inverse_transform_vector(&field());
    let n = crate::nav::test_alloc::count_allocs(|| {
        filt.predict(&f, &w).unwrap();
        filt.update_mag(&m).unwrap();
        filt.update_depth(K_P * 10.0 + P0).unwrap();
        filt.update_usbl(&c.pos(0.01), 0.2).unwrap();
        let _ = filt.std_devs();
        let _ = filt.estimate();
    });
    assert_eq!(n, 0, "allocations in one filter cycle");
    // the counter itself works
    let n = crate::nav::test_alloc::count_allocs(|| {
        let b = std::hint::black_box(Box::new(5u64));
        assert_eq!(*b, 5);
    });
    assert!(n >= 1);
}

#[test]
fn batched_sigma_points_equal_single_points_bitwise() {
    // four sigma points per call of the lane code (AVX2 registers where available, the
    // portable lanes otherwise): every point is bitwise the point evaluated alone, whatever it
    // is grouped with, including a group with an attitude offset outside the series range
    // (evaluated one at a time) and the last partial group
    use super::process::{sins_sigma_deviations, sins_sigma_deviations_generic, StrapdownInput};
    use crate::math::lanes::F64x4;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;
    let x = SinsState {
        nu1: Vec3::new(0.5, 0.02, -0.01),
        pos_n: Vec3::new(3.0, -4.0, 10.0),
        q: quat_from_euler(&Vec3::new(0.1, 0.05, 2.0)),
        b_a: Vec3::new(0.01, -0.02, 0.005),
        b_g: Vec3::new(1e-4, -2e-4, 5e-5),
    };
    let (f, w) = (Vec3::new(0.1, -0.05, -9.7), Vec3::new(0.01, -0.02, 0.05));
    let u = StrapdownInput {
        f_b: f.into(),
        w_b: w.into(),
        g: G,
        dt: 0.01,
    };
    let y0 = sins_propagate(&x, &f, &w, G, 0.01);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut offsets: Vec<Vec15> = (0..11)
        .map(|_| Vec15::from_fn(|_, _| 0.01 * rng.sample::<f64, _>(StandardNormal)))
        .collect();
    offsets[5][I_ATT] = 0.8; // |d_theta| > 0.5 rad: libm path for its group
    let mut batched = vec![Vec15::zeros(); offsets.len()];
    sins_sigma_deviations(&x, &y0, &offsets, &mut batched, &u);
    let mut portable = vec![Vec15::zeros(); offsets.len()];
    sins_sigma_deviations_generic(&x, &y0, &offsets, &mut portable, &u, F64x4, |v| v.0);
    for (i, c) in offsets.iter().enumerate() {
        let mut single = [Vec15::zeros()];
        sins_sigma_deviations(&x, &y0, std::slice::from_ref(c), &mut single, &u);
        assert_eq!(batched[i], single[0], "point {i}");
        assert_eq!(portable[i], single[0], "point {i}");
        // and it is y0 (-) f(x (+) c) of the nalgebra state operations, to rounding
        let want = y0.local(&sins_propagate(&x.retract(c), &f, &w, G, 0.01));
        assert!((want - single[0]).norm() < 1e-13, "point {i}");
    }
}
