//! Filter consistency: the normalised innovation squared (NIS) of every measurement update and
//! the normalised estimation error squared (NEES) against a truth (Bar-Shalom, Li &
//! Kirubarajan 2001, §5.4.2 "Consistency tests"; docs/models.md §6.7).
//!
//! * **NIS** of one update with innovation `nu` (dimension `m`) and innovation covariance `S`:
//!   `eps_nu = nu^T S^-1 nu`, chi-square with `m` degrees of freedom for a consistent filter
//!   (computed by the UKF in [`crate::nav::Ukf::last_nis`]). The sensors and their `m` are
//!   [`NIS_SENSORS`]: the magnetometer (3, SINS and MAINS), the depth sensor (1), the USBL fix
//!   (3), the AHRS Euler-angle pseudo-measurement (3, HMM) and the hydrodynamic-model velocity
//!   (3, MAINS).
//! * **NEES** against the truth `x`: with the error in the filter's own tangent space
//!   `e = x_hat (-) x` (the attitude as the body-frame rotation vector, as the filter carries
//!   it), `eps_x = e^T P^-1 e`, chi-square with `n = dim e` degrees of freedom. Where part of the
//!   state has no truth (e.g. the IMU biases of a logged run), the NEES is the marginal one
//!   over the blocks that have: `e_s^T (P_ss)^-1 e_s` for the selected coordinates `s`. The
//!   per-block NEES (position, body linear velocity, attitude; 3 degrees of freedom each) use
//!   the marginal `3 x 3` blocks.
//! * The time averages ANIS / ANEES are the means over the updates (samples), whose expected
//!   value is `m` (`n`); `N` samples of a consistent filter give `N * ANIS ~ chi^2(N m)`
//!   (for independent samples; the Python layer draws the 95 % bands).

use nalgebra::{Cholesky, SMatrix, SVector};

use crate::math::{Quat, Vec3, Vec6};

use super::ukf::{ManifoldState, Ukf};

/// The measurement updates whose NIS is recorded, with their measurement dimension `m`, in the
/// order of the `nis` table's columns and of the `anis_<sensor>` summary columns.
pub const NIS_SENSORS: [(&str, usize); 5] = [
    ("mag", 3),
    ("depth", 1),
    ("usbl", 3),
    ("ahrs", 3),
    ("model", 3),
];
/// Index of the magnetometer in [`NIS_SENSORS`].
pub const NIS_MAG: usize = 0;
/// Index of the depth sensor in [`NIS_SENSORS`].
pub const NIS_DEPTH: usize = 1;
/// Index of the USBL in [`NIS_SENSORS`].
pub const NIS_USBL: usize = 2;
/// Index of the HMM filter's AHRS pseudo-measurement in [`NIS_SENSORS`].
pub const NIS_AHRS: usize = 3;
/// Index of the MAINS filter's model-velocity aiding in [`NIS_SENSORS`].
pub const NIS_MODEL: usize = 4;

/// The NIS of the updates of one step, per sensor of [`NIS_SENSORS`] (NaN: no update).
pub type StepNis = [f64; NIS_SENSORS.len()];

/// The truth a filter's estimate is judged against: the vehicle state and, where known, the
/// water current and the IMU biases.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavTruth {
    /// NED position (m).
    pub pos_n: Vec3,
    /// Attitude q_b^n.
    pub q: Quat,
    /// Generalised body velocity [u, v, w, p, q, r] (m/s, rad/s).
    pub nu: Vec6,
    /// NED water current (m/s), if known.
    pub current_n: Option<Vec3>,
    /// Accelerometer bias (m/s^2), if known.
    pub accel_bias: Option<Vec3>,
    /// Gyroscope bias (rad/s), if known.
    pub gyro_bias: Option<Vec3>,
}

impl NavTruth {
    /// The body linear velocity [u, v, w] (m/s).
    #[inline]
    pub fn nu1(&self) -> Vec3 {
        Vec3::new(self.nu[0], self.nu[1], self.nu[2])
    }
}

/// NEES of one estimate: over every coordinate with a truth (`full`, `dim` degrees of
/// freedom) and per 3-dimensional block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nees {
    /// NEES over the coordinates with a truth.
    pub full: f64,
    /// Its degrees of freedom (the number of those coordinates).
    pub dim: usize,
    /// NEES of the NED position block.
    pub pos: f64,
    /// NEES of the body linear velocity block.
    pub vel: f64,
    /// NEES of the attitude-error block.
    pub att: f64,
}

/// The first tangent indices of the position, linear-velocity and attitude blocks of a filter.
#[derive(Debug, Clone, Copy)]
pub(crate) struct NeesBlocks {
    pub pos: usize,
    pub vel: usize,
    pub att: usize,
}

/// `e_s^T (P_ss)^-1 e_s` over the coordinates `s` with `mask[i]` (NaN if none, or if the
/// marginal covariance is not positive definite). The selected block is packed into the
/// leading corner of an `N x N` matrix padded with the identity (and `e` with zeros), which
/// gives the same quadratic form without allocating.
pub(crate) fn masked_nees<const N: usize>(
    p: &SMatrix<f64, N, N>,
    e: &SVector<f64, N>,
    mask: &[bool; N],
) -> (f64, usize) {
    let mut idx = [0usize; N];
    let mut n = 0;
    for (i, m) in mask.iter().enumerate() {
        if *m {
            idx[n] = i;
            n += 1;
        }
    }
    if n == 0 {
        return (f64::NAN, 0);
    }
    let mut a = SMatrix::<f64, N, N>::identity();
    let mut b = SVector::<f64, N>::zeros();
    for r in 0..n {
        b[r] = e[idx[r]];
        for c in 0..n {
            a[(r, c)] = p[(idx[r], idx[c])];
        }
    }
    match Cholesky::new(a) {
        Some(ch) => {
            let y = ch.l().solve_lower_triangular(&b).unwrap_or(b * f64::NAN);
            (y.norm_squared(), n)
        }
        None => (f64::NAN, n),
    }
}

/// The NEES of `ukf`'s estimate against the true state `x_true` (in the filter's state type,
/// with the coordinates that have no truth copied from the estimate); `have[i]` marks the
/// tangent coordinates that have a truth.
pub(crate) fn ukf_nees<S: ManifoldState<N>, const N: usize>(
    ukf: &Ukf<S, N>,
    x_true: &S,
    have: &[bool; N],
    blocks: NeesBlocks,
) -> Nees {
    let e = ukf.x.local(x_true);
    let (full, dim) = masked_nees(&ukf.p, &e, have);
    let block = |start: usize| {
        let mut m = [false; N];
        for v in m.iter_mut().skip(start).take(3) {
            *v = true;
        }
        masked_nees(&ukf.p, &e, &m).0
    };
    Nees {
        full,
        dim,
        pos: block(blocks.pos),
        vel: block(blocks.vel),
        att: block(blocks.att),
    }
}

/// Mark `have[start..start + len]` as having a truth.
#[inline]
pub(crate) fn mark(have: &mut [bool], start: usize, len: usize) {
    for v in have.iter_mut().skip(start).take(len) {
        *v = true;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masked_nees_is_the_marginal_quadratic_form() {
        // P = diag(1, 4, 9) with a correlation between 0 and 2
        let mut p = SMatrix::<f64, 3, 3>::from_diagonal(&SVector::<f64, 3>::new(1.0, 4.0, 9.0));
        p[(0, 2)] = 1.5;
        p[(2, 0)] = 1.5;
        let e = SVector::<f64, 3>::new(1.0, 2.0, 3.0);
        let (all, n) = masked_nees(&p, &e, &[true; 3]);
        let direct = (e.transpose() * p.try_inverse().unwrap() * e)[0];
        assert_eq!(n, 3);
        assert!((all - direct).abs() < 1e-12 * direct, "{all} vs {direct}");
        // the marginal over {1}: e_1^2 / P_11
        let (one, n1) = masked_nees(&p, &e, &[false, true, false]);
        assert_eq!((one, n1), (1.0, 1));
        // the marginal over {0, 2} ignores coordinate 1
        let p02 = nalgebra::Matrix2::new(1.0, 1.5, 1.5, 9.0);
        let e02 = nalgebra::Vector2::new(1.0, 3.0);
        let d02 = (e02.transpose() * p02.try_inverse().unwrap() * e02)[0];
        let (two, _) = masked_nees(&p, &e, &[true, false, true]);
        assert!((two - d02).abs() < 1e-12 * d02);
        assert!(masked_nees(&p, &e, &[false; 3]).0.is_nan());
    }

    #[test]
    fn an_indefinite_marginal_gives_nan() {
        let p = SMatrix::<f64, 2, 2>::new(1.0, 2.0, 2.0, 1.0);
        let e = SVector::<f64, 2>::new(1.0, 1.0);
        assert!(masked_nees(&p, &e, &[true, true]).0.is_nan());
    }
}
