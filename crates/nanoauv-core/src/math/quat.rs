//! Unit quaternions `q_b^n` (body to NED, nalgebra's `UnitQuaternion`, Hamilton convention):
//! conversions to and from ZYX Euler angles, rotation matrices and components, the attitude
//! kinematics, and the exponential / logarithm maps between rotation vectors and quaternions.
//!
//! ## The exponential and logarithm maps
//! There are two exponential maps, both exact (to rounding) but **not bitwise the same**, and
//! both are kept because each one fixes the bits of a different part of the simulation:
//! * [`quat_from_rotvec`] / [`rotvec_from_quat`]: nalgebra's `from_scaled_axis` /
//!   `scaled_axis` (libm `sqrt`, `sin`, `cos`, `atan2`). Used by [`quat_integrate`] and so by
//!   the Mahony AHRS and the test generators.
//! * [`quat_exp`] / [`quat_log`]: the Taylor-series forms below 0.5 rad / 0.3 rad (no `sqrt`,
//!   no trig), libm above. Used by the filters' sigma points and strapdown increments; the
//!   series are generic over the lane type ([`quat_exp_series`], [`quat_log_series`]) so that
//!   four sigma points at a time give bitwise the one-point results ([`QuatMaps`]).
//!
//! The two exponentials differ in the last bits (`series_exp_log_match_libm_to_rounding`
//! bounds the difference by 4e-16), so merging them would change the AHRS (or the filter)
//! output bits.

use nalgebra::{Quaternion, UnitQuaternion};

use super::lanes::{F64x4, Real};
use super::{Mat3, Quat, Vec3};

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

/// Quaternion from a rotation vector (axis times angle), exact exponential map (nalgebra,
/// libm; see the module docs for how it differs from [`quat_exp`]).
#[inline]
pub fn quat_from_rotvec(v: &Vec3) -> Quat {
    UnitQuaternion::from_scaled_axis(*v)
}

/// Rotation vector (axis times angle, angle in [0, pi]) of a unit quaternion: the logarithm map
/// (nalgebra, libm; see the module docs for how it differs from [`quat_log`]).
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

/// Quaternion kinematics q_dot = 1/2 q (x) [0, omega_b] (Fossen 2011 eq. 2.38), returned as the
/// scalar-first derivative of the components.
#[inline]
pub fn quat_derivative(q: &Quat, omega_b: &Vec3) -> [f64; 4] {
    let qq = q.quaternion();
    let w = Quaternion::new(0.0, omega_b.x, omega_b.y, omega_b.z);
    let d = qq * w * 0.5;
    [d.w, d.i, d.j, d.k]
}

/// Integrate the attitude exactly for a constant body rate over `dt`: q (x) exp(omega dt / 2)
/// (with [`quat_from_rotvec`]).
#[inline]
pub fn quat_integrate(q: &Quat, omega_b: &Vec3, dt: f64) -> Quat {
    q * quat_from_rotvec(&(omega_b * dt))
}

/// Exponential map rotation vector -> unit quaternion.
///
/// For `|v| < 0.5` rad (every sigma-point offset and IMU increment in practice) `cos(|v|/2)` and
/// `sin(|v|/2)/|v|` are evaluated as their Taylor polynomials in `|v|^2` (truncation error
/// below 1e-19, i.e. exact to rounding; no `sqrt`, `sin`, `cos`); larger angles use libm.
#[inline]
pub fn quat_exp(v: &Vec3) -> Quat {
    // the series is shared with the lane-generic sigma-point code (bitwise the same values)
    if let Some(e) = quat_exp_series(&[v.x, v.y, v.z]) {
        return Quat::new_unchecked(Quaternion::new(e[0], e[1], e[2], e[3]));
    }
    let a2 = v.x * v.x + v.y * v.y + v.z * v.z;
    let angle = a2.sqrt();
    let half = 0.5 * angle;
    let (c, s) = (half.cos(), half.sin() / angle);
    Quat::new_unchecked(Quaternion::new(c, s * v.x, s * v.y, s * v.z))
}

/// Logarithm map unit quaternion -> rotation vector, accurate for small angles (uses
/// `atan2(|v|, |w|)` rather than `acos(w)`, which loses half the digits near identity) and
/// resolving the double cover to the shortest rotation.
///
/// For `t = |v|/|w| < 0.15` (angle < 0.3 rad) `2 atan(t)/(t |w|)` is evaluated as the series
/// `(2/|w|) sum (-t^2)^k/(2k+1)` through k = 9 (truncation < 2e-18, exact to rounding; no
/// `sqrt`, `atan2`); larger angles use libm.
#[inline]
pub fn quat_log(q: &Quat) -> Vec3 {
    let qq = q.quaternion();
    // the series is shared with the lane-generic sigma-point code (bitwise the same values)
    if let Some(l) = quat_log_series(&[qq.w, qq.i, qq.j, qq.k]) {
        return Vec3::new(l[0], l[1], l[2]);
    }
    let (w, v) = if qq.w < 0.0 {
        (-qq.w, Vec3::new(-qq.i, -qq.j, -qq.k))
    } else {
        (qq.w, Vec3::new(qq.i, qq.j, qq.k))
    };
    let vn = v.norm();
    if vn == 0.0 {
        return Vec3::zeros();
    }
    let angle = 2.0 * vn.atan2(w);
    v * (angle / vn)
}

/// `|v|^2 < QUAT_EXP_SERIES_MAX` selects the series form of [`quat_exp_series`].
pub const QUAT_EXP_SERIES_MAX: f64 = 0.25;

/// Exponential map of a rotation vector `v` with `|v|^2 < 0.25` (`|v| < 0.5` rad):
/// `[cos(|v|/2), sin(|v|/2) v / |v|]` with both functions as their Taylor polynomials in
/// `h2 = |v|^2 / 4` through `h2^6` (truncation below 1e-19, exact to rounding; no `sqrt`,
/// `sin`, `cos`), in Estrin form (a short dependency chain). `None` if some lane is outside
/// the series range.
#[inline(always)]
pub fn quat_exp_series<T: Real>(v: &[T; 3]) -> Option<[T; 4]> {
    let a2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    if !T::all_lt(a2, T::splat(QUAT_EXP_SERIES_MAX)) {
        return None;
    }
    let s = T::splat;
    let h2 = s(0.25) * a2;
    let h4 = h2 * h2;
    let h8 = h4 * h4;
    let c = ((s(1.0) - h2 * s(1.0 / 2.0)) + h4 * (s(1.0 / 24.0) - h2 * s(1.0 / 720.0)))
        + h8 * ((s(1.0 / 40320.0) - h2 * s(1.0 / 3628800.0)) + h4 * s(1.0 / 479001600.0));
    let sinc = ((s(1.0) - h2 * s(1.0 / 6.0)) + h4 * (s(1.0 / 120.0) - h2 * s(1.0 / 5040.0)))
        + h8 * ((s(1.0 / 362880.0) - h2 * s(1.0 / 39916800.0)) + h4 * s(1.0 / 6227020800.0));
    let sh = s(0.5) * sinc;
    Some([c, sh * v[0], sh * v[1], sh * v[2]])
}

/// `|v|^2 < QUAT_LOG_SERIES_MAX w^2` selects the series form of [`quat_log_series`].
pub const QUAT_LOG_SERIES_MAX: f64 = 0.0225;

/// Logarithm map of a unit quaternion `q = [w, v]` to the rotation vector of the shortest
/// rotation (the double cover resolved by `w >= 0`), for `|v| < 0.15 |w|` (angles below
/// 0.3 rad): `(2 / |w|) sum_{k<=9} (-t^2)^k / (2k + 1) v` with `t = |v| / |w|` (truncation
/// below 2e-18, exact to rounding; `atan2(|v|, |w|) / |v|` without `sqrt` and `atan2`). `None`
/// if some lane is outside the series range.
#[inline(always)]
pub fn quat_log_series<T: Real>(q: &[T; 4]) -> Option<[T; 3]> {
    let w = T::neg_where_negative(q[0], q[0]);
    let v = [
        T::neg_where_negative(q[0], q[1]),
        T::neg_where_negative(q[0], q[2]),
        T::neg_where_negative(q[0], q[3]),
    ];
    let s = T::splat;
    let vn2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    if !T::all_lt(vn2, s(QUAT_LOG_SERIES_MAX) * w * w) {
        return None;
    }
    let inv_w = s(1.0) / w;
    let t2 = vn2 * inv_w * inv_w;
    let t4 = t2 * t2;
    let t8 = t4 * t4;
    let series = ((s(1.0) - t2 * s(1.0 / 3.0)) + t4 * (s(1.0 / 5.0) - t2 * s(1.0 / 7.0)))
        + t8 * ((s(1.0 / 9.0) - t2 * s(1.0 / 11.0)) + t4 * (s(1.0 / 13.0) - t2 * s(1.0 / 15.0)))
        + (t8 * t8) * (s(1.0 / 17.0) - t2 * s(1.0 / 19.0));
    let k = s(2.0) * inv_w * series;
    Some([v[0] * k, v[1] * k, v[2] * k])
}

/// [`quat_exp`] and [`quat_log`] in lane form (`[w, x, y, z]` arrays): the shared series for
/// every lane type; one `f64` also handles the angles outside the series ranges (libm, via
/// [`quat_exp`]/[`quat_log`]), four lanes report them with `None` and the caller then
/// evaluates them one at a time.
pub trait QuatMaps: Real {
    /// Exponential map of the rotation vector `v`, `None` if a lane is outside the series range.
    fn exp_map(v: &[Self; 3]) -> Option<[Self; 4]>;
    /// Logarithm map of the unit quaternion `q`, `None` if a lane is outside the series range.
    fn log_map(q: &[Self; 4]) -> Option<[Self; 3]>;
}

impl QuatMaps for f64 {
    #[inline(always)]
    fn exp_map(v: &[f64; 3]) -> Option<[f64; 4]> {
        let e = quat_exp(&Vec3::from(*v));
        let e = e.quaternion();
        Some([e.w, e.i, e.j, e.k])
    }
    #[inline(always)]
    fn log_map(q: &[f64; 4]) -> Option<[f64; 3]> {
        let [w, i, j, k] = *q;
        let l = quat_log(&Quat::new_unchecked(Quaternion::new(w, i, j, k)));
        Some([l.x, l.y, l.z])
    }
}

impl QuatMaps for F64x4 {
    #[inline(always)]
    fn exp_map(v: &[F64x4; 3]) -> Option<[F64x4; 4]> {
        quat_exp_series(v)
    }
    #[inline(always)]
    fn log_map(q: &[F64x4; 4]) -> Option<[F64x4; 3]> {
        quat_log_series(q)
    }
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
    fn quat_log_exp_round_trip_small_angles() {
        for a in [0.0, 1e-14, 1e-9, 1e-5, 0.1, 3.0] {
            let v = Vec3::new(1.0, -2.0, 0.5).normalize() * a;
            let back = quat_log(&quat_exp(&v));
            assert!(
                (back - v).norm() <= 1e-15 + 1e-14 * a,
                "{a}: {:e}",
                (back - v).norm()
            );
            // double cover
            let neg = Quat::new_unchecked(-quat_exp(&v).into_inner());
            assert!((quat_log(&neg) - v).norm() <= 1e-15 + 1e-14 * a);
        }
    }

    #[test]
    fn series_exp_log_match_libm_to_rounding() {
        // reference: the closed forms with libm, across the series/libm switch points
        let exp_ref = |v: &Vec3| {
            let a = v.norm();
            let s = if a == 0.0 { 0.5 } else { (0.5 * a).sin() / a };
            Quaternion::new((0.5 * a).cos(), s * v.x, s * v.y, s * v.z)
        };
        let log_ref = |q: &Quat| {
            let (w, v) = if q.w < 0.0 {
                (-q.w, -q.vector())
            } else {
                (q.w, q.vector().into())
            };
            let vn = v.norm();
            if vn == 0.0 {
                Vec3::zeros()
            } else {
                v * (2.0 * vn.atan2(w) / vn)
            }
        };
        let dir = Vec3::new(0.3, -0.8, 0.52).normalize();
        for i in 0..=400 {
            let a = 0.6 * i as f64 / 400.0;
            let v = dir * a;
            let q = quat_exp(&v);
            let e = (q.into_inner().coords - exp_ref(&v).coords).abs().max();
            assert!(e <= 4e-16, "exp {a}: {e:e}");
            let l = quat_log(&q);
            let lr = log_ref(&q);
            assert!(
                (l - lr).norm() <= 4e-16 * (1.0 + a),
                "log {a}: {:e}",
                (l - lr).norm()
            );
        }
    }

    #[test]
    fn the_two_exponential_maps_agree_to_rounding_but_not_bitwise() {
        // why both are kept (module docs): equal to rounding, different bits
        let mut differ = 0;
        let dir = Vec3::new(0.3, -0.8, 0.52).normalize();
        for i in 1..=200 {
            let v = dir * (0.6 * i as f64 / 200.0);
            let (a, b) = (quat_exp(&v), quat_from_rotvec(&v));
            assert!((a.coords - b.coords).abs().max() <= 4e-16);
            if a.coords != b.coords {
                differ += 1;
            }
            assert!((quat_log(&a) - rotvec_from_quat(&a)).norm() <= 1e-15);
        }
        assert!(differ > 0);
    }

    #[test]
    fn lane_maps_equal_scalar_maps_bitwise() {
        // the f64 lane form is quat_exp / quat_log, also outside the series ranges
        for v in [[0.1, -0.2, 0.05], [0.6, 0.1, 0.0], [2.0, -1.0, 0.5]] {
            let e = <f64 as QuatMaps>::exp_map(&v).unwrap();
            assert_eq!(e, quat_to_wxyz(&quat_exp(&Vec3::from(v))));
            let l = <f64 as QuatMaps>::log_map(&e).unwrap();
            let q = Quat::new_unchecked(Quaternion::new(e[0], e[1], e[2], e[3]));
            assert_eq!(Vec3::from(l), quat_log(&q));
        }
        // four lanes refuse a batch with a lane outside the series range
        let far = [
            F64x4([0.1, 0.1, 0.1, 0.6]),
            F64x4([0.0; 4]),
            F64x4([0.0; 4]),
        ];
        assert!(<F64x4 as QuatMaps>::exp_map(&far).is_none());
    }
}
