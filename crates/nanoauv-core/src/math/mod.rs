//! Rotations, quaternions, Euler angles and angle wrapping; the shared numerical kernels.
//!
//! Rooms: [`quat`] (quaternion conversions, kinematics and the exponential / logarithm maps,
//! re-exported here), [`lanes`] (lane-generic `f64` / [`lanes::F64x4`] arithmetic and the AVX2
//! dispatch), [`linalg`] (Cholesky factorisation and covariance kernels of the UKF). This file
//! keeps the type aliases, angle wrapping, the skew matrix and the Euler-rate matrix.
//!
//! Conventions (used crate-wide): NED navigation frame `n`, body frame FRD `b`, quaternion
//! `q_b^n` rotating body vectors into NED (`v_n = q * v_b`, nalgebra's `UnitQuaternion`),
//! ZYX Euler angles `(phi, theta, psi)` (Fossen 2011, ch. 2.2.1).
//!
//! ```
//! use nanoauv_core::math::{quat_from_euler, euler_from_quat, Vec3};
//! let e = Vec3::new(0.1, -0.2, 3.0);
//! let back = euler_from_quat(&quat_from_euler(&e));
//! assert!((back - e).norm() < 1e-12);
//! ```

use nalgebra::{SMatrix, SVector, UnitQuaternion};

/// 3-vector.
pub type Vec3 = SVector<f64, 3>;
/// 6-vector (generalised velocity or force, Fossen's nu / tau).
pub type Vec6 = SVector<f64, 6>;
/// 3x3 matrix.
pub type Mat3 = SMatrix<f64, 3, 3>;
/// 6x6 matrix.
pub type Mat6 = SMatrix<f64, 6, 6>;
/// Unit quaternion q_b^n (body to NED).
pub type Quat = UnitQuaternion<f64>;

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx;
pub mod lanes;
pub mod linalg;
pub mod quat;

pub use quat::{
    c_b_n, euler_from_quat, quat_derivative, quat_exp, quat_from_euler, quat_from_rotvec,
    quat_integrate, quat_log, quat_to_wxyz, quat_wxyz, rotvec_from_quat,
};

/// Wrap an angle to [-pi, pi).
#[inline]
pub fn wrap_pi(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut x = (a + std::f64::consts::PI) % two_pi;
    if x < 0.0 {
        x += two_pi;
    }
    x - std::f64::consts::PI
}

/// Skew-symmetric matrix S(a) with S(a) b = a x b (Fossen 2011 eq. 2.10).
#[inline]
pub fn skew(a: &Vec3) -> Mat3 {
    Mat3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Euler-angle rate transformation T(Theta): Theta_dot = T(Theta) omega_b (Fossen 2011 eq. 2.29).
/// Singular at theta = +-90 deg; returns `None` there (|cos theta| < 1e-9).
#[inline]
pub fn euler_rate_matrix(e: &Vec3) -> Option<Mat3> {
    let (sphi, cphi) = e.x.sin_cos();
    let (sth, cth) = e.y.sin_cos();
    if cth.abs() < 1e-9 {
        return None;
    }
    let tth = sth / cth;
    Some(Mat3::new(
        1.0,
        sphi * tth,
        cphi * tth,
        0.0,
        cphi,
        -sphi,
        0.0,
        sphi / cth,
        cphi / cth,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn wrap_is_in_range(a in -100.0f64..100.0) {
            let w = wrap_pi(a);
            prop_assert!((-std::f64::consts::PI..std::f64::consts::PI).contains(&w));
            prop_assert!(((a - w) / (2.0 * std::f64::consts::PI)).round() * 2.0 * std::f64::consts::PI - (a - w) < 1e-9);
        }
    }

    #[test]
    fn euler_rates_match_quaternion_kinematics() {
        let e = Vec3::new(0.2, 0.3, -2.0);
        let w = Vec3::new(0.05, -0.1, 0.2);
        let q = quat_from_euler(&e);
        let dt = 1e-6;
        let e2 = euler_from_quat(&quat_integrate(&q, &w, dt));
        let num = (e2 - e) / dt;
        let ana = euler_rate_matrix(&e).unwrap() * w;
        assert!((num - ana).norm() < 1e-5);
    }
}
