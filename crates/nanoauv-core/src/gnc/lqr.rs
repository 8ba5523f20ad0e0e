//! Discretisation and discrete-time LQR synthesis, generic over the state dimension `N` and the
//! input dimension `M` (stack-allocated nalgebra matrices, no allocation).
//!
//! * [`c2d`]: zero-order-hold discretisation `A_d = e^{A dt}`, `B_d = int_0^dt e^{A s} ds B`, from
//!   the exponential of the augmented matrix `[[A, B], [0, 0]] dt` (Van Loan 1978), evaluated by
//!   scaling and squaring with a Taylor series. The block-triangular structure is exploited, so
//!   the `(N+M)x(N+M)` matrix is never formed: `exp([[F, G], [0, 0]]) = [[Phi, Gamma], [0, I]]`
//!   and squaring `[[Phi, Gamma], [0, I]]^2 = [[Phi^2, Phi Gamma + Gamma], [0, I]]`.
//! * [`dlqr`]: the discrete algebraic Riccati equation
//!   `P = A'PA - A'PB (R + B'PB)^{-1} B'PA + Q` solved by the structured doubling algorithm
//!   (Chu, Fan, Lin, Wang 2004; quadratic convergence), `K = (R + B'PB)^{-1} B'PA`, so that
//!   `u = -K x` minimises `sum x'Qx + u'Ru`.

use crate::error::{NanoauvError, Result};
use nalgebra::SMatrix;

/// Zero-order-hold discretisation of `x_dot = A x + B u` with sample time `dt` [s].
/// Returns `(A_d, B_d)`. Non-finite input yields non-finite output.
pub fn c2d<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    dt: f64,
) -> (SMatrix<f64, N, N>, SMatrix<f64, N, M>) {
    let norm = (a * dt).abs().row_sum().max(); // induced inf-norm is sufficient for scaling
    let norm = if norm.is_finite() { norm } else { 0.0 };
    let mut squarings = 0u32;
    let mut scale = 1.0;
    while norm * scale > 0.5 && squarings < 64 {
        scale *= 0.5;
        squarings += 1;
    }
    let h = dt * scale;
    let ah = a * h;
    let bh = b * h;
    // Taylor: Phi = sum (Ah)^k / k!, Gamma = sum_{k>=1} (Ah)^{k-1} Bh / k!.
    let mut phi = SMatrix::<f64, N, N>::identity();
    let mut gamma = bh;
    let mut term_a = SMatrix::<f64, N, N>::identity(); // (Ah)^k / k!
    let mut term_b = bh; // (Ah)^{k-1} Bh / k!
    for k in 1..=20u32 {
        term_a = term_a * ah / k as f64;
        phi += term_a;
        if k >= 2 {
            term_b = ah * term_b / k as f64;
            gamma += term_b;
        }
    }
    for _ in 0..squarings {
        gamma = phi * gamma + gamma;
        phi = phi * phi;
    }
    (phi, gamma)
}

/// Maximum number of doubling steps of [`dlqr`] (each doubles the horizon; 60 is far beyond
/// what any stabilisable, detectable problem needs).
pub const DLQR_MAX_ITER: usize = 60;

/// Discrete-time LQR gain `K` (`u = -K x`) for `x+ = A x + B u` with weights `Q` (symmetric
/// positive semi-definite, `N x N`) and `R` (symmetric positive definite, `M x M`).
///
/// Errors: [`NanoauvError::NotPositiveDefinite`] if `R` is not SPD or `Q` is not PSD;
/// [`NanoauvError::NoConvergence`] if the doubling iteration does not converge (e.g. the pair
/// is not stabilisable/detectable), breaks down, or the DARE residual is not small.
pub fn dlqr<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
) -> Result<SMatrix<f64, M, N>> {
    let p = dare(a, b, q, r)?;
    let btp = b.transpose() * p;
    let s = r + btp * b;
    let chol = s
        .cholesky()
        .ok_or_else(|| NanoauvError::NotPositiveDefinite {
            name: "lqr.r_plus_btpb".into(),
        })?;
    Ok(chol.solve(&(btp * a)))
}

/// Stabilising solution `P` of the DARE (see [`dlqr`]).
pub fn dare<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
) -> Result<SMatrix<f64, N, N>> {
    let not_pd = |name: &str| NanoauvError::NotPositiveDefinite { name: name.into() };
    let no_conv = |what: &str, it: usize| NanoauvError::NoConvergence {
        what: what.into(),
        iterations: it,
    };
    let finite = a
        .iter()
        .chain(b.iter())
        .chain(q.iter())
        .chain(r.iter())
        .all(|v| v.is_finite());
    if !finite {
        return Err(NanoauvError::param("lqr", "matrices must be finite"));
    }
    let sym_tol = |m: f64| 1e-9 * m.max(1.0);
    if (r - r.transpose()).amax() > sym_tol(r.amax()) {
        return Err(not_pd("lqr.r"));
    }
    if (q - q.transpose()).amax() > sym_tol(q.amax()) {
        return Err(not_pd("lqr.q"));
    }
    let r_chol = r.cholesky().ok_or_else(|| not_pd("lqr.r"))?;
    // PSD check of Q: Cholesky of Q + eps I (generic over N without eigen-decomposition).
    let eps = 1e-10 * q.amax().max(1e-300);
    if (q + SMatrix::<f64, N, N>::identity() * eps)
        .cholesky()
        .is_none()
    {
        return Err(not_pd("lqr.q"));
    }
    let id = SMatrix::<f64, N, N>::identity();
    let mut ak = *a;
    let mut gk = b * r_chol.solve(&b.transpose());
    gk = 0.5 * (gk + gk.transpose());
    let mut hk = *q;
    let mut converged = false;
    let mut iters = 0;
    for it in 1..=DLQR_MAX_ITER {
        iters = it;
        let w = id + gk * hk;
        let wa = solve(&w, &ak).ok_or_else(|| no_conv("dlqr doubling (singular I + GH)", it))?;
        let wg = solve(&w, &gk).ok_or_else(|| no_conv("dlqr doubling (singular I + GH)", it))?;
        let a_next = ak * wa;
        let mut g_next = gk + ak * wg * ak.transpose();
        let mut h_next = hk + ak.transpose() * hk * wa;
        g_next = 0.5 * (g_next + g_next.transpose());
        h_next = 0.5 * (h_next + h_next.transpose());
        if !h_next.iter().all(|v| v.is_finite()) {
            return Err(no_conv("dlqr doubling (non-finite)", it));
        }
        let dh = (h_next - hk).amax();
        ak = a_next;
        gk = g_next;
        hk = h_next;
        if dh <= 1e-14 * hk.amax().max(1e-300) {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(no_conv("dlqr structured doubling", iters));
    }
    let p = hk;
    let res =
        dare_residual(a, b, q, r, &p).ok_or_else(|| no_conv("dlqr (singular R + B'PB)", iters))?;
    if res > 1e-8 * p.amax().max(1.0) {
        return Err(no_conv("dlqr (DARE residual)", iters));
    }
    Ok(p)
}

/// Solve `A X = B` by Gaussian elimination with partial pivoting (generic, stack only).
/// `None` if `A` is numerically singular.
pub fn solve<const N: usize, const K: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, K>,
) -> Option<SMatrix<f64, N, K>> {
    let mut m = *a;
    let mut x = *b;
    let scale = m.amax();
    if !(scale.is_finite() && scale > 0.0) {
        return None;
    }
    for c in 0..N {
        let mut piv = c;
        for r in c + 1..N {
            if m[(r, c)].abs() > m[(piv, c)].abs() {
                piv = r;
            }
        }
        if m[(piv, c)].abs() <= 1e-14 * scale {
            return None;
        }
        if piv != c {
            m.swap_rows(c, piv);
            x.swap_rows(c, piv);
        }
        let d = m[(c, c)];
        for r in c + 1..N {
            let f = m[(r, c)] / d;
            if f != 0.0 {
                for j in c..N {
                    m[(r, j)] -= f * m[(c, j)];
                }
                for j in 0..K {
                    x[(r, j)] -= f * x[(c, j)];
                }
            }
        }
    }
    for c in (0..N).rev() {
        let d = m[(c, c)];
        for j in 0..K {
            let mut v = x[(c, j)];
            for k in c + 1..N {
                v -= m[(c, k)] * x[(k, j)];
            }
            x[(c, j)] = v / d;
        }
    }
    Some(x)
}

/// Max-abs residual of the DARE for a candidate `P` (None if `R + B'PB` is singular).
pub fn dare_residual<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
    p: &SMatrix<f64, N, N>,
) -> Option<f64> {
    let btp = b.transpose() * p;
    let s = r + btp * b;
    let k = solve(&s, &(btp * a))?;
    let rhs = a.transpose() * p * a - (btp * a).transpose() * k + q;
    Some((p - rhs).amax())
}

/// Spectral radius estimate by Gelfand's formula `rho = lim ||M^k||^{1/k}`, with `k = 2^40`
/// reached by repeated normalised squaring (generic over `N`, no eigen-decomposition needed).
/// The error decays like `C^{1/k}` (about 1e-11 relative); used for stability checks.
pub fn spectral_radius<const N: usize>(m: &SMatrix<f64, N, N>) -> f64 {
    let mut x = *m;
    let mut log_scale = 0.0f64; // log of the accumulated normalisation (times 2^-j)
    let mut weight = 1.0f64;
    for _ in 0..40 {
        let nrm = x.abs().row_sum().max();
        if nrm == 0.0 || !nrm.is_finite() {
            return if nrm == 0.0 { 0.0 } else { f64::INFINITY };
        }
        x /= nrm;
        log_scale += weight * nrm.ln();
        x = x * x;
        weight *= 0.5;
    }
    let nrm = x.abs().row_sum().max();
    if nrm == 0.0 {
        return (log_scale).exp();
    }
    (log_scale + weight * nrm.ln()).exp()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix1, Matrix2, Matrix2x1, Matrix3, SMatrix};

    #[test]
    fn c2d_scalar_and_double_integrator() {
        let a = Matrix1::new(-2.0);
        let b = Matrix1::new(3.0);
        let (ad, bd) = c2d(&a, &b, 0.7);
        assert!((ad[0] - (-1.4f64).exp()).abs() < 1e-14);
        assert!((bd[0] - 3.0 * (1.0 - (-1.4f64).exp()) / 2.0).abs() < 1e-14);
        let a = Matrix2::new(0.0, 1.0, 0.0, 0.0);
        let b = Matrix2x1::new(0.0, 1.0);
        let dt = 0.1;
        let (ad, bd) = c2d(&a, &b, dt);
        assert!((ad - Matrix2::new(1.0, dt, 0.0, 1.0)).amax() < 1e-15);
        assert!((bd - Matrix2x1::new(dt * dt / 2.0, dt)).amax() < 1e-15);
    }

    #[test]
    fn c2d_oscillator_large_norm() {
        // Harmonic oscillator with omega*dt = 50 (forces many squarings).
        let w = 10.0;
        let dt = 5.0;
        let a = Matrix2::new(0.0, 1.0, -w * w, 0.0);
        let b = Matrix2x1::new(0.0, 1.0);
        let (ad, bd) = c2d(&a, &b, dt);
        let (s, c) = (w * dt).sin_cos();
        let ad_ex = Matrix2::new(c, s / w, -w * s, c);
        let bd_ex = Matrix2x1::new((1.0 - c) / (w * w), s / w);
        assert!((ad - ad_ex).amax() < 1e-9, "{ad} vs {ad_ex}");
        assert!((bd - bd_ex).amax() < 1e-9);
    }

    #[test]
    fn dlqr_scalar_closed_form() {
        // x+ = a x + b u: P solves b^2 P^2 + (r - a^2 r - q b^2) P - q r = 0.
        for &(a, b, q, r) in &[
            (2.0f64, 1.0f64, 1.0f64, 1.0f64),
            (1.2, 0.5, 2.0, 0.3),
            (0.5, 1.0, 1.0, 1.0),
            (-3.0, 2.0, 0.1, 5.0),
        ] {
            let bq: f64 = r - a * a * r - q * b * b;
            let p = (-bq + (bq * bq + 4.0 * b * b * q * r).sqrt()) / (2.0 * b * b);
            let k_ex = a * b * p / (r + b * b * p);
            let k = dlqr(
                &Matrix1::new(a),
                &Matrix1::new(b),
                &Matrix1::new(q),
                &Matrix1::new(r),
            )
            .unwrap();
            assert!(
                (k[0] - k_ex).abs() < 1e-10 * k_ex.abs().max(1.0),
                "{} vs {}",
                k[0],
                k_ex
            );
            assert!((a - b * k[0]).abs() < 1.0);
        }
    }

    #[test]
    fn dlqr_double_integrator() {
        let a = Matrix2::new(0.0, 1.0, 0.0, 0.0);
        let b = Matrix2x1::new(0.0, 1.0);
        let (ad, bd) = c2d(&a, &b, 0.1);
        let q = Matrix2::new(1.0, 0.0, 0.0, 0.5);
        let r = Matrix1::new(0.1);
        let p = dare(&ad, &bd, &q, &r).unwrap();
        assert!(dare_residual(&ad, &bd, &q, &r, &p).unwrap() < 1e-9);
        assert!(p.symmetric_eigenvalues().min() > 0.0);
        let k = dlqr(&ad, &bd, &q, &r).unwrap();
        let acl = ad - bd * k;
        let rho = acl
            .complex_eigenvalues()
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max);
        assert!(rho < 1.0, "rho {rho}");
        assert!(
            (spectral_radius(&acl) - rho).abs() < 1e-6,
            "{} vs {rho}",
            spectral_radius(&acl)
        );
        // Open loop has rho = 1 (double eigenvalue): Gelfand estimate still close.
        assert!((spectral_radius(&ad) - 1.0).abs() < 1e-3);
    }

    #[test]
    fn dlqr_rejects_bad_weights_and_unstabilisable() {
        let a = Matrix2::new(1.1, 0.0, 0.0, 0.5);
        let b = Matrix2x1::new(0.0, 1.0); // unstable mode 1.1 uncontrollable
        let q = Matrix2::identity();
        assert!(matches!(
            dlqr(&a, &b, &q, &Matrix1::new(1.0)),
            Err(NanoauvError::NoConvergence { .. })
        ));
        let b2 = Matrix2x1::new(1.0, 1.0);
        assert!(matches!(
            dlqr(&a, &b2, &q, &Matrix1::new(0.0)),
            Err(NanoauvError::NotPositiveDefinite { .. })
        ));
        assert!(matches!(
            dlqr(&a, &b2, &(-q), &Matrix1::new(1.0)),
            Err(NanoauvError::NotPositiveDefinite { .. })
        ));
        assert!(dlqr(&a, &b2, &q, &Matrix1::new(1.0)).is_ok());
    }

    #[test]
    fn dlqr_three_state_against_riccati_iteration() {
        let a = Matrix3::new(1.0, 0.1, 0.0, 0.0, 1.0, 0.1, 0.05, 0.0, 0.98);
        let b = SMatrix::<f64, 3, 2>::new(0.0, 0.0, 0.1, 0.0, 0.0, 0.1);
        let q = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 2.0, 3.0));
        let r = Matrix2::new(1.0, 0.2, 0.2, 2.0);
        let k = dlqr(&a, &b, &q, &r).unwrap();
        // Plain Riccati difference iteration as an independent reference.
        let mut p = q;
        for _ in 0..3000 {
            let btp = b.transpose() * p;
            let kk = (r + btp * b).try_inverse().unwrap() * btp * a;
            p = a.transpose() * p * a - (btp * a).transpose() * kk + q;
            p = 0.5 * (p + p.transpose()); // the plain iteration is unstable without this
        }
        let btp = b.transpose() * p;
        let k_ref = (r + btp * b).try_inverse().unwrap() * btp * a;
        assert!((k - k_ref).amax() < 1e-8, "{k} vs {k_ref}");
        // scipy.linalg.solve_discrete_are reference value of K[0, 0].
        assert!((k[(0, 0)] - 1.1190485026).abs() < 1e-9);
    }
}
