//! Rotations, quaternions, Euler angles and angle wrapping.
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

use nalgebra::{Quaternion, SMatrix, SVector, UnitQuaternion};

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

pub mod lanes;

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

/// Quaternion q_b^n from ZYX Euler angles (phi, theta, psi) (Fossen 2011 eq. 2.18 as R_zyx).
#[inline]
pub fn quat_from_euler(e: &Vec3) -> Quat {
    UnitQuaternion::from_euler_angles(e.x, e.y, e.z)
}

/// ZYX Euler angles (phi, theta, psi) of q_b^n, psi in [-pi, pi] (Fossen 2011 eq. 2.44-2.46).
#[inline]
pub fn euler_from_quat(q: &Quat) -> Vec3 {
    let (r, p, y) = q.euler_angles();
    Vec3::new(r, p, y)
}

/// Rotation matrix C_b^n (body to NED).
#[inline]
pub fn c_b_n(q: &Quat) -> Mat3 {
    *q.to_rotation_matrix().matrix()
}

/// Quaternion from a rotation vector (axis times angle), exact exponential map.
#[inline]
pub fn quat_from_rotvec(v: &Vec3) -> Quat {
    UnitQuaternion::from_scaled_axis(*v)
}

/// Rotation vector (axis times angle, angle in [0, pi]) of a unit quaternion: the logarithm map.
#[inline]
pub fn rotvec_from_quat(q: &Quat) -> Vec3 {
    q.scaled_axis()
}

/// Build a unit quaternion from scalar-first components (w, x, y, z), renormalising.
#[inline]
pub fn quat_wxyz(w: f64, x: f64, y: f64, z: f64) -> Quat {
    UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
}

/// Scalar-first components (w, x, y, z) of a unit quaternion.
#[inline]
pub fn quat_to_wxyz(q: &Quat) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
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

/// Quaternion kinematics q_dot = 1/2 q (x) [0, omega_b] (Fossen 2011 eq. 2.38), returned as the
/// scalar-first derivative of the components.
#[inline]
pub fn quat_derivative(q: &Quat, omega_b: &Vec3) -> [f64; 4] {
    let qq = q.quaternion();
    let w = Quaternion::new(0.0, omega_b.x, omega_b.y, omega_b.z);
    let d = qq * w * 0.5;
    [d.w, d.i, d.j, d.k]
}

/// Integrate the attitude exactly for a constant body rate over `dt`: q (x) exp(omega dt / 2).
#[inline]
pub fn quat_integrate(q: &Quat, omega_b: &Vec3, dt: f64) -> Quat {
    q * quat_from_rotvec(&(omega_b * dt))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn euler_round_trip(phi in -3.1f64..3.1, theta in -1.5f64..1.5, psi in -3.1f64..3.1) {
            let e = Vec3::new(phi, theta, psi);
            let back = euler_from_quat(&quat_from_euler(&e));
            prop_assert!((back - e).norm() < 1e-9);
        }

        #[test]
        fn rotvec_round_trip(x in -1.0f64..1.0, y in -1.0f64..1.0, z in -1.0f64..1.0) {
            let v = Vec3::new(x, y, z);
            prop_assume!(v.norm() < 3.1);
            let back = rotvec_from_quat(&quat_from_rotvec(&v));
            prop_assert!((back - v).norm() < 1e-9);
        }

        #[test]
        fn rotation_is_orthonormal(phi in -3.1f64..3.1, theta in -1.5f64..1.5, psi in -3.1f64..3.1) {
            let c = c_b_n(&quat_from_euler(&Vec3::new(phi, theta, psi)));
            prop_assert!((c.transpose() * c - Mat3::identity()).norm() < 1e-12);
            prop_assert!((c.determinant() - 1.0).abs() < 1e-12);
        }

        #[test]
        fn wrap_is_in_range(a in -100.0f64..100.0) {
            let w = wrap_pi(a);
            prop_assert!((-std::f64::consts::PI..std::f64::consts::PI).contains(&w));
            prop_assert!(((a - w) / (2.0 * std::f64::consts::PI)).round() * 2.0 * std::f64::consts::PI - (a - w) < 1e-9);
        }
    }

    #[test]
    fn rotation_matches_fossen_zyx() {
        // R_zyx = Rz(psi) Ry(theta) Rx(phi), Fossen 2011 eq. 2.18
        let (phi, theta, psi): (f64, f64, f64) = (0.3, -0.4, 1.2);
        let rx = Mat3::new(
            1.0,
            0.0,
            0.0,
            0.0,
            phi.cos(),
            -phi.sin(),
            0.0,
            phi.sin(),
            phi.cos(),
        );
        let ry = Mat3::new(
            theta.cos(),
            0.0,
            theta.sin(),
            0.0,
            1.0,
            0.0,
            -theta.sin(),
            0.0,
            theta.cos(),
        );
        let rz = Mat3::new(
            psi.cos(),
            -psi.sin(),
            0.0,
            psi.sin(),
            psi.cos(),
            0.0,
            0.0,
            0.0,
            1.0,
        );
        let c = c_b_n(&quat_from_euler(&Vec3::new(phi, theta, psi)));
        assert!((c - rz * ry * rx).norm() < 1e-12);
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
