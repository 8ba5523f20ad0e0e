//! Inverted USBL (EvoLogics OEM, transceiver array on the vehicle, home transponder fixed at the
//! NED origin), the paper's USBL model (RTT, `eq:tdoa_model`, least squares,
//! `eq:usbl_simulation_model`) following Morgado et al. 2006; docs/models.md §4.5 "USBL:
//! EvoLogics OEM, inverted, 1 Hz".
//!
//! Measurement model, per fix (array frame = body frame; lever arms neglected as in the paper):
//!
//! 1. Round-trip time (unlabelled in the paper): `RTT = 2/c |p| + w_RTT`,
//!    `w_RTT ~ N(0, rtt_std^2)`, quantised to `rtt_resolution` (1 us). `p = pos_n - home_n` with
//!    `home_n = 0`.
//! 2. TDOA for all 10 hydrophone pairs (i < j, ordered 12, 13, 14, 15, 23, ..., 45),
//!    `eq:tdoa_model` and the unlabelled TDOA vector after it, plane-wave model
//!    `delta_ij = t_i - t_j = -(1/c) d^T (p_i - p_j) + w_ij`, where `d` is the **unit direction
//!    from the vehicle towards the home transponder, in body axes**,
//!    `d = C_n^b (home_n - pos_n) / |home_n - pos_n|`, and `w_ij ~ N(0, tdoa_std^2)` independent
//!    (as in the paper; a real array's pair TDOAs would be correlated through the 5 arrival times).
//!    In matrix form `Delta = -(1/c) S d`, `S = D P` (D: 10x5 pair-difference matrix, P: 5x3
//!    hydrophone positions).
//! 3. Least squares (unlabelled in the paper): `d_hat = -c S^+ Delta`, `S^+ = (S^T S)^-1 S^T`,
//!    precomputed; the constructor rejects a hydrophone geometry with rank(S) < 3.
//! 4. Fix in body axes (`eq:usbl_simulation_model`): `fix_b = c/2 RTT d_hat / |d_hat|`. **Sign
//!    convention**: `fix_b` is the vector from the vehicle to the transponder (the paper calls it
//!    the "AUV position", loosely; it is the transponder's position relative to the AUV, in body
//!    axes).
//! 5. Rotation to NED with the USBL's internal AHRS attitude, the true ZYX Euler angles plus white
//!    noise of std `ahrs_std` (roll, pitch, yaw): the AUV position fix is
//!    `pos_fix_n = home_n - C_b^n(ahrs) fix_b` (the paper's "rotational motions need not be
//!    compensated" refers to the transponder side; the array on the AUV needs its attitude).
//!
//! No fix (`None`) beyond `max_range` (300 m) or when co-located with the transponder.
//!
//! [`UsblModel::predicted_fix_cov`] propagates RTT (incl. quantisation variance `res^2 / 12`),
//! TDOA and AHRS noise through exactly this model, linearised at the true geometry.

use crate::error::{check_nonnegative, check_positive, NanoauvError, Result};
use crate::math::{c_b_n, euler_from_quat, quat_from_euler, skew, Mat3, Quat, Vec3};
use nalgebra::{SMatrix, SVector};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Number of hydrophones of the array.
pub const N_HYDROPHONES: usize = 5;
/// Number of hydrophone pairs (TDOA measurements).
pub const N_PAIRS: usize = N_HYDROPHONES * (N_HYDROPHONES - 1) / 2;

/// Distances below this (m) count as co-located with the transponder (no direction, no fix).
const MIN_RANGE: f64 = 1e-9;

type SMat = SMatrix<f64, N_PAIRS, 3>;
type SPinv = SMatrix<f64, 3, N_PAIRS>;
type TdoaVec = SVector<f64, N_PAIRS>;

/// USBL parameters (docs/models.md §4.5 "USBL: EvoLogics OEM, inverted, 1 Hz"; SI units,
/// radians).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct UsblParams {
    /// Fix rate (Hz), default 1.
    #[schemars(extend("x-unit" = "Hz", "x-constraint" = "1 / `sim.dt` must be a whole multiple of it"), transform = crate::error::schema_positive)]
    pub rate_hz: f64,
    /// Speed of sound (m/s), default 1500.
    #[schemars(extend("x-unit" = "m/s"), transform = crate::error::schema_positive)]
    pub c: f64,
    /// Round-trip-time noise std (s), default 6.67e-6.
    #[schemars(extend("x-unit" = "s"), transform = crate::error::schema_nonnegative)]
    pub rtt_std: f64,
    /// Round-trip-time quantisation (s), default 1e-6; 0 disables.
    #[schemars(extend("x-unit" = "s"), transform = crate::error::schema_nonnegative)]
    pub rtt_resolution: f64,
    /// TDOA noise std per hydrophone pair (s) (0.3e-6, paper; 0.26e-6 vendor-derived).
    #[schemars(extend("x-unit" = "s"), transform = crate::error::schema_nonnegative)]
    pub tdoa_std: f64,
    /// Hydrophone positions in the array (= body) frame (m).
    #[schemars(extend("x-unit" = "m", "x-constraint" = "not all in one plane (the array must resolve a 3-D direction)"))]
    pub hydrophones: [[f64; 3]; N_HYDROPHONES],
    /// Std of the USBL's internal AHRS roll, pitch, yaw error (rad) (0.2, 0.2, 1.0 deg).
    #[schemars(extend("x-unit" = "rad"), transform = crate::error::schema_nonnegative)]
    pub ahrs_std: [f64; 3],
    /// Maximum range (m), default 300; no fix beyond.
    #[schemars(extend("x-unit" = "m"), transform = crate::error::schema_positive)]
    pub max_range: f64,
}

impl Default for UsblParams {
    fn default() -> Self {
        let a = 0.022275;
        let h = -0.014696;
        Self {
            rate_hz: 1.0,
            c: 1500.0,
            rtt_std: 6.67e-6,
            rtt_resolution: 1e-6,
            tdoa_std: 0.3e-6,
            hydrophones: [
                [-a, -a, h],
                [-a, a, h],
                [a, -a, h],
                [a, a, h],
                [0.0, 0.0, 0.058784],
            ],
            ahrs_std: [
                0.2f64.to_radians(),
                0.2f64.to_radians(),
                1.0f64.to_radians(),
            ],
            max_range: 300.0,
        }
    }
}

impl UsblParams {
    /// Check every field; errors name the field as `{prefix}.field`. The hydrophone geometry's
    /// rank is checked by [`UsblModel::new`].
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_positive(&format!("{prefix}.rate_hz"), self.rate_hz)?;
        check_positive(&format!("{prefix}.c"), self.c)?;
        check_nonnegative(&format!("{prefix}.rtt_std"), self.rtt_std)?;
        check_nonnegative(&format!("{prefix}.rtt_resolution"), self.rtt_resolution)?;
        check_nonnegative(&format!("{prefix}.tdoa_std"), self.tdoa_std)?;
        for (i, h) in self.hydrophones.iter().enumerate() {
            for (k, v) in h.iter().enumerate() {
                if !v.is_finite() {
                    return Err(NanoauvError::param(
                        format!("{prefix}.hydrophones[{i}][{k}]"),
                        format!("must be finite, got {v}"),
                    ));
                }
            }
        }
        for i in 0..3 {
            check_nonnegative(&format!("{prefix}.ahrs_std[{i}]"), self.ahrs_std[i])?;
        }
        check_positive(&format!("{prefix}.max_range"), self.max_range)?;
        Ok(())
    }
}

/// Simulated inverted USBL with precomputed least-squares direction solver.
#[derive(Debug, Clone)]
pub struct UsblModel {
    params: UsblParams,
    noise: bool,
    rng: ChaCha8Rng,
    /// S = D P (10x3).
    s: SMat,
    /// S^+ = (S^T S)^-1 S^T (3x10).
    s_pinv: SPinv,
    /// (S^T S)^-1: covariance of d_hat per unit (c tdoa_std)^2.
    sts_inv: Mat3,
}

impl UsblModel {
    /// Validate the parameters (prefix `usbl`) and precompute S and S^+. Errors if the hydrophone
    /// geometry cannot resolve a 3-D direction (rank(S) < 3, e.g. all hydrophones coplanar).
    /// With `noise = false` the fix is exact (no RTT/TDOA/AHRS noise, no quantisation) and no
    /// random numbers are drawn; [`Self::predicted_fix_cov`] still describes the noisy sensor.
    pub fn new(p: &UsblParams, rng: ChaCha8Rng, noise: bool) -> Result<Self> {
        p.validate("usbl")?;
        let mut s = SMat::zeros();
        let mut row = 0;
        for i in 0..N_HYDROPHONES {
            for j in (i + 1)..N_HYDROPHONES {
                for k in 0..3 {
                    s[(row, k)] = p.hydrophones[i][k] - p.hydrophones[j][k];
                }
                row += 1;
            }
        }
        let sts = s.transpose() * s;
        let eig = sts.symmetric_eigenvalues();
        let (lo, hi) = (eig.min(), eig.max());
        let degenerate = || {
            NanoauvError::param(
                "usbl.hydrophones",
                format!(
                    "degenerate array geometry: S = D P has rank < 3 (eigenvalues of S^T S \
                     {lo:.3e} .. {hi:.3e}); hydrophones must not be coplanar"
                ),
            )
        };
        if hi.is_nan() || lo.is_nan() || hi <= 0.0 || lo <= 1e-10 * hi {
            return Err(degenerate());
        }
        let sts_inv = sts.try_inverse().ok_or_else(degenerate)?;
        let s_pinv = sts_inv * s.transpose();
        Ok(Self {
            params: p.clone(),
            noise,
            rng,
            s,
            s_pinv,
            sts_inv,
        })
    }

    /// The parameters this model was built with.
    pub fn params(&self) -> &UsblParams {
        &self.params
    }

    /// The TDOA geometry matrix S = D P (rows: pairs 12, 13, 14, 15, 23, 24, 25, 34, 35, 45).
    pub fn s_matrix(&self) -> &SMatrix<f64, N_PAIRS, 3> {
        &self.s
    }

    /// One fix for the AUV at `pos_n` (NED, m) with attitude `q` (q_b^n): the NED position fix of
    /// the AUV, `home - C_b^n(ahrs) fix_b` (see the module documentation), or `None` beyond
    /// `max_range` or when co-located with the transponder.
    pub fn measure(&mut self, pos_n: &Vec3, q: &Quat) -> Option<Vec3> {
        let p = &self.params;
        let to_home_n = -pos_n;
        let r = to_home_n.norm();
        if !r.is_finite() || r > p.max_range || r < MIN_RANGE {
            return None;
        }
        let c_bn = c_b_n(q);
        let d_b = c_bn.transpose() * (to_home_n / r);

        // Round-trip time (the paper's unlabelled RTT model).
        let mut rtt = 2.0 * r / p.c;
        // TDOA vector (`eq:tdoa_model` and the unlabelled TDOA vector).
        let mut delta: TdoaVec = self.s * d_b * (-1.0 / p.c);
        let c_ahrs = if self.noise {
            let n: f64 = self.rng.sample(StandardNormal);
            rtt = (rtt + p.rtt_std * n).max(0.0);
            if p.rtt_resolution > 0.0 {
                rtt = (rtt / p.rtt_resolution).round() * p.rtt_resolution;
            }
            for k in 0..N_PAIRS {
                let n: f64 = self.rng.sample(StandardNormal);
                delta[k] += p.tdoa_std * n;
            }
            let mut e = euler_from_quat(q);
            for k in 0..3 {
                let n: f64 = self.rng.sample(StandardNormal);
                e[k] += p.ahrs_std[k] * n;
            }
            c_b_n(&quat_from_euler(&e))
        } else {
            c_bn
        };
        // Least-squares direction (unlabelled) and body-frame fix (`eq:usbl_simulation_model`,
        // vehicle -> transponder).
        let d_hat = self.s_pinv * delta * (-p.c);
        let dn = d_hat.norm();
        if !dn.is_finite() || dn <= 0.0 {
            return None;
        }
        let fix_b = d_hat * (0.5 * p.c * rtt / dn);
        // AUV position: home (origin) minus the transponder offset rotated to NED.
        Some(-(c_ahrs * fix_b))
    }

    /// Covariance of the fix error of [`Self::measure`] at the true geometry (`pos_n`, `q`),
    /// linearised (first-order Jacobians) through the exact fix model:
    ///
    /// `cov = C [ (c/2)^2 var_RTT d d^T + r^2 P_d c^2 tdoa_std^2 (S^T S)^-1 P_d ] C^T + J_e Sigma_e J_e^T`
    ///
    /// with `var_RTT = rtt_std^2 + rtt_resolution^2 / 12`, `P_d = I - d d^T` (normalisation),
    /// `C = C_b^n(q)`, `Sigma_e = diag(ahrs_std^2)` and `J_e = d(C(phi, theta, psi) fix_b)/d(phi,
    /// theta, psi)` for `C = R_z(psi) R_y(theta) R_x(phi)`. Independent of the `noise` switch.
    /// Co-located: the isotropic RTT term only.
    pub fn predicted_fix_cov(&self, pos_n: &Vec3, q: &Quat) -> Mat3 {
        let p = &self.params;
        let var_rtt = p.rtt_std * p.rtt_std + p.rtt_resolution * p.rtt_resolution / 12.0;
        let k_r = 0.25 * p.c * p.c * var_rtt;
        let to_home_n = -pos_n;
        let r = to_home_n.norm();
        if !r.is_finite() || r < MIN_RANGE {
            return Mat3::identity() * k_r;
        }
        let c_bn = c_b_n(q);
        let d_b = c_bn.transpose() * (to_home_n / r);
        let proj = Mat3::identity() - d_b * d_b.transpose();
        let cov_dir = self.sts_inv * (p.c * p.c * p.tdoa_std * p.tdoa_std);
        let cov_fix_b = d_b * d_b.transpose() * k_r + proj * cov_dir * proj * (r * r);
        // AHRS Jacobian: C fix_b = to_home_n at the truth.
        let e = euler_from_quat(q);
        let rx = rot(0, e.x);
        let ry = rot(1, e.y);
        let rz = rot(2, e.z);
        let fix_b = d_b * r;
        let ex = Vec3::x();
        let ey = Vec3::y();
        let ez = Vec3::z();
        let j_phi = rz * ry * (skew(&ex) * (rx * fix_b));
        let j_theta = rz * (skew(&ey) * (ry * (rx * fix_b)));
        let j_psi = skew(&ez) * (rz * (ry * (rx * fix_b)));
        let j_e = Mat3::from_columns(&[j_phi, j_theta, j_psi]);
        let s_e = Mat3::from_diagonal(&Vec3::new(
            p.ahrs_std[0] * p.ahrs_std[0],
            p.ahrs_std[1] * p.ahrs_std[1],
            p.ahrs_std[2] * p.ahrs_std[2],
        ));
        let cov = c_bn * cov_fix_b * c_bn.transpose() + j_e * s_e * j_e.transpose();
        0.5 * (cov + cov.transpose())
    }

    /// Scalar fix accuracy at range `range_m`: `sqrt(trace(cov) / 3)` of
    /// [`Self::predicted_fix_cov`] for the representative geometry used here: vehicle level and
    /// heading north (q = identity), at the transponder's depth, on the north-east diagonal,
    /// `pos_n = range (1/sqrt 2, 1/sqrt 2, 0)` (the transponder is seen horizontally at body
    /// azimuth 225 deg). The variance is `a + b range^2` (RTT term constant; TDOA and AHRS terms
    /// grow with range). Negative or non-finite ranges are treated as 0.
    pub fn predicted_fix_std(&self, range_m: f64) -> f64 {
        let r = if range_m.is_finite() {
            range_m.max(0.0)
        } else {
            0.0
        };
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let cov = self.predicted_fix_cov(&Vec3::new(r * s, r * s, 0.0), &Quat::identity());
        (cov.trace() / 3.0).max(0.0).sqrt()
    }
}

/// Elementary rotation about body axis `axis` (0 = x, 1 = y, 2 = z) by `a` (active, right-hand).
fn rot(axis: usize, a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    match axis {
        0 => Mat3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c),
        1 => Mat3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
        _ => Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn model(noise: bool, seed: u64) -> UsblModel {
        UsblModel::new(
            &UsblParams::default(),
            ChaCha8Rng::seed_from_u64(seed),
            noise,
        )
        .unwrap()
    }

    #[test]
    fn elementary_rotations_match_math_module() {
        let e = Vec3::new(0.3, -0.4, 2.0);
        let c = rot(2, e.z) * rot(1, e.y) * rot(0, e.x);
        assert!((c - c_b_n(&quat_from_euler(&e))).norm() < 1e-12);
    }

    #[test]
    fn noise_free_fix_equals_truth() {
        let mut m = model(false, 1);
        let positions = [
            Vec3::new(0.0, 0.0, 10.0),
            Vec3::new(100.0, -50.0, 20.0),
            Vec3::new(-250.0, 120.0, 5.0),
            Vec3::new(3.0, 4.0, -2.0),
            Vec3::new(0.0, 299.0, 0.0),
        ];
        let attitudes = [
            Vec3::zeros(),
            Vec3::new(0.0, 0.0, 2.0),
            Vec3::new(0.3, -0.5, -1.0),
            Vec3::new(-1.2, 0.8, 3.0),
        ];
        for pos in &positions {
            for e in &attitudes {
                let q = quat_from_euler(e);
                let fix = m.measure(pos, &q).unwrap();
                assert!((fix - pos).norm() < 1e-6, "{pos} {e}: {fix}");
            }
        }
    }

    proptest::proptest! {
        #[test]
        fn noise_free_fix_equals_truth_everywhere(
            n in -200.0f64..200.0, e in -200.0f64..200.0, d in -50.0f64..150.0,
            phi in -3.1f64..3.1, theta in -1.5f64..1.5, psi in -3.0f64..3.0,
        ) {
            let pos = Vec3::new(n, e, d);
            proptest::prop_assume!(pos.norm() > 0.1 && pos.norm() <= 300.0);
            let mut m = model(false, 0);
            let fix = m.measure(&pos, &quat_from_euler(&Vec3::new(phi, theta, psi))).unwrap();
            proptest::prop_assert!((fix - pos).norm() < 1e-6);
        }
    }

    #[test]
    fn no_fix_beyond_max_range() {
        let mut m = model(true, 1);
        let q = Quat::identity();
        assert!(m.measure(&Vec3::new(300.1, 0.0, 0.0), &q).is_none());
        assert!(m.measure(&Vec3::new(220.0, 220.0, 50.0), &q).is_none());
        assert!(m.measure(&Vec3::new(299.0, 0.0, 0.0), &q).is_some());
        assert!(m.measure(&Vec3::zeros(), &q).is_none());
    }

    #[test]
    fn degenerate_geometry_is_an_error() {
        let mut p = UsblParams::default();
        for h in p.hydrophones.iter_mut() {
            h[2] = 0.0; // all coplanar: no resolution along z
        }
        let err = UsblModel::new(&p, ChaCha8Rng::seed_from_u64(0), true).unwrap_err();
        assert!(format!("{err}").contains("usbl.hydrophones"), "{err}");
        let p = UsblParams {
            c: -1.0,
            ..UsblParams::default()
        };
        let err = UsblModel::new(&p, ChaCha8Rng::seed_from_u64(0), true).unwrap_err();
        assert!(format!("{err}").contains("usbl.c"));
    }

    /// Empirical fix-error covariance over many fixes at 100 m against the linearised prediction,
    /// for a level and a yawed (and slightly pitched) vehicle.
    #[test]
    fn empirical_covariance_matches_prediction_at_100m() {
        let dir = Vec3::new(0.7, -0.5, 0.25).normalize();
        let pos = dir * 100.0;
        let cases = [
            ("level", Vec3::zeros()),
            ("yawed", Vec3::new(0.05, -0.1, 2.2)),
        ];
        for (name, e) in cases {
            let q = quat_from_euler(&e);
            let mut m = model(true, 42);
            let n = 20_000;
            let mut s1 = Vec3::zeros();
            let mut s2 = Mat3::zeros();
            for _ in 0..n {
                let err = m.measure(&pos, &q).unwrap() - pos;
                s1 += err;
                s2 += err * err.transpose();
            }
            let mean = s1 / n as f64;
            let emp = s2 / n as f64 - mean * mean.transpose();
            let pred = m.predicted_fix_cov(&pos, &q);
            let tr_ratio = emp.trace() / pred.trace();
            println!(
                "{name}: trace emp {:.4} pred {:.4} ratio {tr_ratio:.4}; mean {mean:?}",
                emp.trace(),
                pred.trace()
            );
            assert!(
                (tr_ratio - 1.0).abs() < 0.2,
                "{name}: trace ratio {tr_ratio}"
            );
            let max_var = pred.diagonal().max();
            for i in 0..3 {
                let se = emp[(i, i)].sqrt();
                let sp = pred[(i, i)].sqrt();
                println!("{name} axis {i}: std emp {se:.4} m, pred {sp:.4} m");
                if pred[(i, i)] > 0.04 * max_var {
                    assert!((se / sp - 1.0).abs() < 0.2, "{name} axis {i}: {se} vs {sp}");
                }
            }
            // Bias is negligible relative to the spread.
            assert!(mean.norm() < 0.1 * emp.trace().sqrt(), "{mean}");
        }
    }

    /// Each noise source alone (RTT incl. quantisation, TDOA, AHRS) against its own linearised
    /// term, tighter (10 %), so that a wrong Jacobian of one term cannot hide behind another.
    #[test]
    fn each_noise_term_matches_its_linearisation() {
        let base = UsblParams::default();
        let only_rtt = UsblParams {
            tdoa_std: 0.0,
            ahrs_std: [0.0; 3],
            ..base.clone()
        };
        let only_tdoa = UsblParams {
            rtt_std: 0.0,
            rtt_resolution: 0.0,
            ahrs_std: [0.0; 3],
            ..base.clone()
        };
        let only_ahrs = UsblParams {
            rtt_std: 0.0,
            rtt_resolution: 0.0,
            tdoa_std: 0.0,
            ..base.clone()
        };
        let pos = Vec3::new(-60.0, 70.0, 35.0);
        let q = quat_from_euler(&Vec3::new(0.2, -0.3, -2.0));
        for (name, p) in [("rtt", only_rtt), ("tdoa", only_tdoa), ("ahrs", only_ahrs)] {
            let mut m = UsblModel::new(&p, ChaCha8Rng::seed_from_u64(8), true).unwrap();
            let n = 20_000;
            let mut s1 = Vec3::zeros();
            let mut s2 = Mat3::zeros();
            for _ in 0..n {
                let err = m.measure(&pos, &q).unwrap() - pos;
                s1 += err;
                s2 += err * err.transpose();
            }
            let mean = s1 / n as f64;
            let emp = s2 / n as f64 - mean * mean.transpose();
            let pred = m.predicted_fix_cov(&pos, &q);
            let ratio = emp.trace() / pred.trace();
            println!(
                "{name} only: trace emp {:.4e} pred {:.4e} ratio {ratio:.4}",
                emp.trace(),
                pred.trace()
            );
            assert!((ratio - 1.0).abs() < 0.1, "{name}: {ratio}");
            // Direction of the error: the predicted covariance explains the empirical one.
            let max_var = pred.diagonal().max();
            for i in 0..3 {
                if pred[(i, i)] > 0.1 * max_var {
                    let r = (emp[(i, i)] / pred[(i, i)]).sqrt();
                    assert!((r - 1.0).abs() < 0.1, "{name} axis {i}: {r}");
                }
            }
        }
    }

    #[test]
    fn predicted_std_grows_with_range() {
        let m = model(true, 0);
        let s10 = m.predicted_fix_std(10.0);
        let s100 = m.predicted_fix_std(100.0);
        let s300 = m.predicted_fix_std(300.0);
        println!("predicted_fix_std: 10 m {s10:.4}, 100 m {s100:.4}, 300 m {s300:.4}");
        assert!(s10 < s100 && s100 < s300);
        // RTT floor at zero range: (c/2) sqrt(rtt_std^2 + res^2/12) / sqrt(3) per axis.
        let p = UsblParams::default();
        let floor = 750.0 * (p.rtt_std.powi(2) + p.rtt_resolution.powi(2) / 12.0).sqrt();
        assert!((m.predicted_fix_std(0.0) - floor).abs() < 1e-12);
        // Equals the representative-geometry covariance.
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let cov = m.predicted_fix_cov(&Vec3::new(100.0 * s, 100.0 * s, 0.0), &Quat::identity());
        assert!((s100 - (cov.trace() / 3.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn deterministic_and_noise_switch() {
        let pos = Vec3::new(40.0, 30.0, 12.0);
        let q = quat_from_euler(&Vec3::new(0.1, 0.0, 1.0));
        let mut a = model(true, 5);
        let mut b = model(true, 5);
        let mut c = model(true, 6);
        let mut differs = false;
        for _ in 0..20 {
            let fa = a.measure(&pos, &q);
            assert_eq!(fa, b.measure(&pos, &q));
            differs |= fa != c.measure(&pos, &q);
        }
        assert!(differs);
        let rng = ChaCha8Rng::seed_from_u64(5);
        let mut ideal = UsblModel::new(&UsblParams::default(), rng.clone(), false).unwrap();
        for _ in 0..5 {
            assert!((ideal.measure(&pos, &q).unwrap() - pos).norm() < 1e-9);
        }
        assert_eq!(ideal.rng, rng);
    }
}
