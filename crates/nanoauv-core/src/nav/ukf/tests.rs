//! Tests of the sigma-point filter: the UKF equals the Kalman filter on linear models (both UT
//! spreads), the block update, the small-alpha numerics, the manifold mean, divergence handling.

use super::*;
use crate::math::{Quat, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Attitude-only manifold state for the mean tests.
#[derive(Debug, Clone)]
struct QState(Quat);

impl ManifoldState<3> for QState {
    fn retract(&self, dx: &Vec3) -> Self {
        QState(quat_retract(&self.0, dx))
    }
    fn local(&self, other: &Self) -> Vec3 {
        quat_local(&self.0, &other.0)
    }
}

#[derive(Debug, Clone)]
struct QLong(Quat);

impl ManifoldState<3> for QLong {
    const MEAN_ITERATIONS: usize = 40;
    fn retract(&self, dx: &Vec3) -> Self {
        QLong(quat_retract(&self.0, dx))
    }
    fn local(&self, other: &Self) -> Vec3 {
        quat_local(&self.0, &other.0)
    }
}

fn params(alpha: f64) -> UkfParams {
    UkfParams {
        alpha,
        beta: 2.0,
        kappa: 0.0,
    }
}

fn randn(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(StandardNormal)
}

/// Run UKF and linear KF side by side on x+ = F x + w, z = H x + v.
fn ukf_equals_kf<const N: usize, const M: usize>(
    f: SMatrix<f64, N, N>,
    h: SMatrix<f64, M, N>,
    q: SMatrix<f64, N, N>,
    r: SMatrix<f64, M, M>,
    alpha: f64,
    tol: f64,
) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let x0 = SVector::<f64, N>::from_fn(|_, _| randn(&mut rng));
    let p0 = SMatrix::<f64, N, N>::identity() * 2.0;
    let mut ukf = Ukf::new(x0, p0, &params(alpha)).unwrap();
    let (mut x, mut p) = (x0, p0);
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        ukf.predict(|s| f * s, &q).unwrap();
        x = f * x;
        p = f * p * f.transpose() + q;
        let z = SVector::<f64, M>::from_fn(|_, _| 3.0 * randn(&mut rng));
        let nu_u = ukf.update(|s| h * s, &z, &r, sub_residual).unwrap();
        let s = h * p * h.transpose() + r;
        let k = p * h.transpose() * s.try_inverse().unwrap();
        let nu = z - h * x;
        x += k * nu;
        p = (SMatrix::<f64, N, N>::identity() - k * h) * p;
        p = (p + p.transpose()) * 0.5;
        worst = worst.max((nu_u - nu).abs().max());
        worst = worst.max((ukf.x - x).abs().max());
        worst = worst.max((ukf.p - p).abs().max());
    }
    assert!(
        worst < tol,
        "alpha {alpha}: max deviation UKF vs KF {worst:e}"
    );
}

/// A random symmetric positive definite N x N matrix.
fn random_spd<const N: usize>(rng: &mut ChaCha8Rng) -> SMatrix<f64, N, N> {
    let a = SMatrix::<f64, N, N>::from_fn(|_, _| randn(rng));
    a * a.transpose() * 0.1 + SMatrix::<f64, N, N>::identity() * 0.05
}

#[test]
fn block_update_equals_full_update_of_block_first_state() {
    // update_block on a block b uses the Cholesky factor with b ordered first: it must be
    // the full update of the state permuted so that b comes first, mapped back (to
    // rounding), for a nonlinear h and both UT spreads.
    const B0: usize = 2;
    let perm = [2usize, 3, 4, 0, 1, 5]; // permuted index k holds original index perm[k]
    let h = |x: &SVector<f64, 6>| {
        SVector::<f64, 2>::new(
            x[2].sin() * x[3] + x[4] * x[4],
            (0.5 * x[3]).exp() - x[2] * x[4],
        )
    };
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for alpha in [1.0, 1e-3] {
        for _ in 0..20 {
            let x0 = SVector::<f64, 6>::from_fn(|_, _| randn(&mut rng));
            let p0 = random_spd::<6>(&mut rng);
            let z = h(&x0) + SVector::<f64, 2>::new(0.3 * randn(&mut rng), 0.3 * randn(&mut rng));
            let r = SMatrix::<f64, 2, 2>::new(0.04, 0.01, 0.01, 0.09);
            let mut blk = Ukf::new(x0, p0, &params(alpha)).unwrap();
            let nu_b = blk
                .update_block::<3, 2>(B0, h, &z, &r, sub_residual)
                .unwrap();
            let xp = SVector::<f64, 6>::from_fn(|k, _| x0[perm[k]]);
            let pp = SMatrix::<f64, 6, 6>::from_fn(|i, j| p0[(perm[i], perm[j])]);
            let unperm = |y: &SVector<f64, 6>| {
                let mut x = SVector::<f64, 6>::zeros();
                for k in 0..6 {
                    x[perm[k]] = y[k];
                }
                x
            };
            let mut full = Ukf::new(xp, pp, &params(alpha)).unwrap();
            let nu_f = full
                .update(|y| h(&unperm(y)), &z, &r, sub_residual)
                .unwrap();
            let x_f = unperm(&full.x);
            let p_f = SMatrix::<f64, 6, 6>::from_fn(|i, j| {
                let (a, b) = (
                    perm.iter().position(|&v| v == i).unwrap(),
                    perm.iter().position(|&v| v == j).unwrap(),
                );
                full.p[(a, b)]
            });
            assert!(
                (nu_b - nu_f).norm() <= 1e-12 * nu_f.norm().max(1.0),
                "alpha {alpha}"
            );
            assert!(
                (blk.x - x_f).norm() <= 1e-12 * (x_f - x0).norm().max(1e-3),
                "alpha {alpha}"
            );
            assert!((blk.p - p_f).norm() <= 1e-12 * p0.norm(), "alpha {alpha}");
            // and it is not a trivial update
            assert!((blk.x - x0).norm() > 1e-3);
        }
    }
    // a block outside the state is refused without touching the filter
    let mut u = Ukf::new(
        SVector::<f64, 6>::zeros(),
        SMatrix::identity(),
        &params(1.0),
    )
    .unwrap();
    let before = u.clone();
    assert_eq!(
        u.update_block::<3, 2>(4, h, &SVector::zeros(), &SMatrix::identity(), sub_residual),
        Err(Divergence::NonFinite)
    );
    assert_eq!((u.x, u.p), (before.x, before.p));
}

#[test]
fn linear_2state_equals_kalman() {
    let dt = 0.1;
    let f = SMatrix::<f64, 2, 2>::new(1.0, dt, 0.0, 1.0);
    let h = SMatrix::<f64, 1, 2>::new(1.0, 0.0);
    let q = SMatrix::<f64, 2, 2>::new(dt.powi(3) / 3.0, dt * dt / 2.0, dt * dt / 2.0, dt) * 0.5;
    let r = SMatrix::<f64, 1, 1>::new(0.3);
    ukf_equals_kf(f, h, q, r, 1.0, 1e-9);
    ukf_equals_kf(f, h, q, r, 1e-3, 1e-9);
}

#[test]
fn linear_4state_equals_kalman() {
    let dt = 0.5;
    let mut f = SMatrix::<f64, 4, 4>::identity();
    f[(0, 2)] = dt;
    f[(1, 3)] = dt;
    f[(2, 3)] = 0.1; // some coupling so P is not block diagonal
    let h = SMatrix::<f64, 2, 4>::new(1.0, 0.0, 0.0, 0.0, 0.3, 1.0, 0.0, 0.0);
    let q = SMatrix::<f64, 4, 4>::from_diagonal(&SVector::<f64, 4>::new(0.01, 0.02, 0.1, 0.05));
    let r = SMatrix::<f64, 2, 2>::new(0.5, 0.1, 0.1, 0.4);
    ukf_equals_kf(f, h, q, r, 1.0, 1e-9);
    ukf_equals_kf(f, h, q, r, 0.5, 1e-9);
    ukf_equals_kf(f, h, q, r, 1e-3, 1e-9);
}

#[test]
fn small_alpha_ut_of_linear_map_is_exact() {
    let a = SMatrix::<f64, 4, 4>::new(
        1.0, 0.2, -0.3, 0.0, 0.5, 1.1, 0.0, 2.0, 0.0, -1.0, 0.9, 0.1, 0.3, 0.0, 0.0, 1.0,
    );
    let b = SVector::<f64, 4>::new(1.0, -2.0, 0.5, 3.0);
    let x0 = SVector::<f64, 4>::new(10.0, -5.0, 0.1, 100.0);
    let l = SMatrix::<f64, 4, 4>::new(
        1.0, 0.0, 0.0, 0.0, 0.3, 2.0, 0.0, 0.0, -0.2, 0.1, 0.5, 0.0, 1.0, 0.0, 0.3, 3.0,
    );
    let p0 = l * l.transpose();
    for alpha in [1e-3, 1e-2, 1.0] {
        let mut ukf = Ukf::new(x0, p0, &params(alpha)).unwrap();
        assert!(alpha > 0.5 || ukf.w.wm0 < -1e3);
        ukf.predict(|x| a * x + b, &SMatrix::zeros()).unwrap();
        let m_err = (ukf.x - (a * x0 + b)).abs().max();
        let p_err = (ukf.p - a * p0 * a.transpose()).abs().max();
        assert!(
            m_err < 1e-9 && p_err < 1e-9,
            "alpha {alpha}: {m_err:e} {p_err:e}"
        );
    }
}

#[test]
fn small_alpha_quaternion_state_is_sound() {
    // nonlinear attitude propagation with alpha = 1e-3: mean and covariance of a pure
    // rotation (an isometry of the tangent space) are reproduced exactly
    let q0 = crate::math::quat_from_euler(&Vec3::new(0.2, -0.3, 3.1));
    let p0 = Mat3x3::new(4e-4, 1e-5, 0.0, 1e-5, 3e-4, -2e-5, 0.0, -2e-5, 5e-4);
    let mut ukf = Ukf::new(QState(q0), p0, &params(1e-3)).unwrap();
    let rot = crate::math::quat_from_euler(&Vec3::new(0.0, 0.0, 0.5));
    // right multiplication by a fixed rotation R: error transforms as R^T dtheta
    ukf.predict(|s| QState(s.0 * rot), &Mat3x3::zeros())
        .unwrap();
    let c = crate::math::c_b_n(&rot);
    assert!(quat_local(&ukf.x.0, &(q0 * rot)).norm() < 1e-9);
    let p_err = (ukf.p - c.transpose() * p0 * c).abs().max();
    assert!(p_err < 1e-12, "{p_err:e}");
}

type Mat3x3 = SMatrix<f64, 3, 3>;

#[test]
fn quaternion_mean_of_symmetric_set_is_reference() {
    let q0 = crate::math::quat_from_euler(&Vec3::new(0.4, -1.0, -2.9));
    let vs = [
        Vec3::new(0.3, -0.1, 0.2),
        Vec3::new(0.0, 0.5, -0.4),
        Vec3::new(-0.7, 0.2, 0.1),
    ];
    let mut pts = vec![QState(q0)];
    let mut w = vec![-0.5];
    for (k, v) in vs.iter().enumerate() {
        pts.push(QState(quat_retract(&q0, v)));
        pts.push(QState(quat_retract(&q0, &(-v))));
        w.push(0.25 * (k as f64 + 1.0) / 3.0);
        w.push(0.25 * (k as f64 + 1.0) / 3.0);
    }
    let m = weighted_mean(&pts, &w, &QState(q0));
    let err = quat_local(&q0, &m.0).norm();
    assert!(err < 1e-12, "{err:e}");
    // start away from q0: the Gauss-Newton iterations must come back (more iterations
    // than the filter's 3 because the start is 0.06 rad off and the spread is 0.7 rad)
    let pts_long: Vec<QLong> = pts.iter().map(|p| QLong(p.0)).collect();
    let start = QLong(quat_retract(&q0, &Vec3::new(0.05, -0.02, 0.03)));
    let m = weighted_mean(&pts_long, &w, &start);
    let err = quat_local(&q0, &m.0).norm();
    assert!(err < 1e-12, "{err:e}");
    // and 3 iterations already shrink the 0.06 rad offset to < 1e-4 rad
    let m3 = weighted_mean(&pts, &w, &QState(start.0));
    assert!(quat_local(&q0, &m3.0).norm() < 1e-4);
}

#[test]
fn quaternion_mean_of_asymmetric_set_matches_known_answer() {
    // rotations about one body axis commute: the mean is the weighted mean angle
    let q0 = crate::math::quat_from_euler(&Vec3::new(-0.2, 0.3, 2.0));
    let axis = Vec3::new(1.0, 2.0, -0.5).normalize();
    let angles = [0.0, 0.4, 0.9, -0.3, 1.2];
    let w = [0.1, 0.3, 0.2, 0.25, 0.15];
    let pts: Vec<QState> = angles
        .iter()
        .map(|a| QState(quat_retract(&q0, &(axis * *a))))
        .collect();
    let mbar: f64 = angles.iter().zip(w.iter()).map(|(a, w)| a * w).sum();
    let m = weighted_mean(&pts, &w, &QState(q0));
    let err = quat_local(&quat_retract(&q0, &(axis * mbar)), &m.0).norm();
    assert!(err < 1e-12, "{err:e}");
    // and a genuinely non-commuting set: fixed point of the Gauss-Newton iteration
    let pts2 = [
        QState(quat_retract(&q0, &Vec3::new(0.5, 0.0, 0.0))),
        QState(quat_retract(&q0, &Vec3::new(0.0, 0.5, 0.0))),
        QState(quat_retract(&q0, &Vec3::new(0.0, 0.0, 0.5))),
    ];
    let w2 = [0.2, 0.3, 0.5];
    let m2 = weighted_mean(&pts2, &w2, &QState(q0));
    let resid: Vec3 = pts2
        .iter()
        .zip(w2.iter())
        .map(|(p, w)| quat_local(&m2.0, &p.0) * *w)
        .sum();
    // 3 iterations from q0 reach the barycentre to < 1e-6 rad
    assert!(resid.norm() < 1e-6, "{:e}", resid.norm());
}

#[test]
fn indefinite_covariance_is_divergence_not_panic() {
    let x0 = SVector::<f64, 2>::zeros();
    let bad = SMatrix::<f64, 2, 2>::new(1.0, 2.0, 2.0, 1.0);
    assert!(Ukf::new(x0, bad, &params(1.0)).is_err());
    let mut ukf = Ukf::new(x0, SMatrix::identity(), &params(1.0)).unwrap();
    ukf.p = bad;
    assert_eq!(
        ukf.predict(|x| *x, &SMatrix::zeros()),
        Err(Divergence::NotPositiveDefinite)
    );
    let z = SVector::<f64, 1>::new(1.0);
    let r = SMatrix::<f64, 1, 1>::new(1.0);
    let h = |x: &SVector<f64, 2>| SVector::<f64, 1>::new(x[0]);
    assert_eq!(
        ukf.update(h, &z, &r, sub_residual),
        Err(Divergence::NotPositiveDefinite)
    );
    assert_eq!(ukf.status(), Err(Divergence::NotPositiveDefinite));
    // state untouched on failure
    assert_eq!(ukf.p, bad);
    // an innovation covariance that is not PD (negative R)
    ukf.p = SMatrix::identity();
    let rneg = SMatrix::<f64, 1, 1>::new(-5.0);
    assert_eq!(
        ukf.update(h, &z, &rneg, sub_residual),
        Err(Divergence::NotPositiveDefinite)
    );
    assert_eq!(ukf.p, SMatrix::<f64, 2, 2>::identity());
}

#[test]
fn nan_is_non_finite_divergence() {
    let x0 = SVector::<f64, 2>::new(1.0, 2.0);
    let mut ukf = Ukf::new(x0, SMatrix::identity(), &params(1.0)).unwrap();
    let r = SMatrix::<f64, 1, 1>::new(1.0);
    let h = |x: &SVector<f64, 2>| SVector::<f64, 1>::new(x[0]);
    let z = SVector::<f64, 1>::new(f64::NAN);
    assert_eq!(
        ukf.update(h, &z, &r, sub_residual),
        Err(Divergence::NonFinite)
    );
    assert_eq!(ukf.x, x0);
    let z = SVector::<f64, 1>::new(1.0);
    let hnan = |_: &SVector<f64, 2>| SVector::<f64, 1>::new(f64::NAN);
    assert_eq!(
        ukf.update(hnan, &z, &r, sub_residual),
        Err(Divergence::NonFinite)
    );
    let finf = |x: &SVector<f64, 2>| x * f64::INFINITY;
    assert_eq!(
        ukf.predict(finf, &SMatrix::zeros()),
        Err(Divergence::NonFinite)
    );
    let qnan = SMatrix::<f64, 2, 2>::from_element(f64::NAN);
    assert_eq!(ukf.predict(|x| *x, &qnan), Err(Divergence::NonFinite));
    assert_eq!(ukf.x, x0);
    assert!(ukf.status().is_ok());
    assert_eq!(
        format!("{}", Divergence::NonFinite),
        "non-finite filter state"
    );
}

#[test]
fn invalid_params_rejected() {
    let x0 = SVector::<f64, 2>::zeros();
    assert!(Ukf::new(x0, SMatrix::identity(), &params(0.0)).is_err());
    let p = UkfParams {
        alpha: 1.0,
        beta: 2.0,
        kappa: -2.0,
    };
    assert!(Ukf::new(x0, SMatrix::identity(), &p).is_err());
}

/// `moments_wide` (the tiled time update of states with N > 16, the MAINS filter's
/// 17) against the general path it replaces (`moments_general`), from the same deviations, factor and
/// centre, with `k` passive coordinates: bitwise equal state and covariance.
fn wide_equals_general<const N: usize>(rng: &mut ChaCha8Rng, k: usize) {
    let p0 = random_spd::<N>(rng);
    let x0 = SVector::<f64, N>::from_fn(|_, _| randn(rng));
    let ukf = Ukf::new(x0, p0, &params(1.0)).unwrap();
    let l = ukf.sigma_offsets().unwrap();
    let y0 = x0 + SVector::<f64, N>::from_fn(|_, _| 0.1 * randn(rng));
    let q = random_spd::<N>(rng) * 1e-3;
    let active = N - k;
    let mut devs = vec![[SVector::<f64, N>::zeros(); 2]; active];
    for (j, pair) in devs.iter_mut().enumerate() {
        for (s, d) in pair.iter_mut().enumerate() {
            for i in 0..N {
                // signed zeros and exact cancellations among the entries, as in a sparse model
                d[i] = match (i + j + s) % 7 {
                    0 => 0.0,
                    1 => -0.0,
                    _ => randn(rng) * 10f64.powi((i % 5) as i32 - 2),
                };
            }
        }
    }
    let (mut a, mut b) = (ukf.clone(), ukf.clone());
    let (mean, mut p, d_bar) = moments_wide(&devs, &l, &y0, ukf.w.wi);
    a.finish_predict(mean, &mut p, &d_bar, &q).unwrap();
    let (mean, mut p, d_bar) = moments_general(&devs, &l, &y0, ukf.w.wi).unwrap();
    b.finish_predict(mean, &mut p, &d_bar, &q).unwrap();
    let differ = |u: &[f64], v: &[f64]| {
        u.iter()
            .zip(v)
            .filter(|(x, y)| x.to_bits() != y.to_bits())
            .count()
    };
    let (dx, dp) = (
        differ(a.x.as_slice(), b.x.as_slice()),
        differ(a.p.as_slice(), b.p.as_slice()),
    );
    assert!(
        dx == 0 && dp == 0,
        "N = {N}, K = {k}: {dx} state and {dp} covariance entries differ"
    );
}

#[test]
fn wide_time_update_equals_general_path_bitwise() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    for k in [0, 1, 3, 5, 9] {
        for _ in 0..10 {
            wide_equals_general::<17>(&mut rng, k);
        }
        wide_equals_general::<20>(&mut rng, k);
        wide_equals_general::<24>(&mut rng, k);
    }
}
