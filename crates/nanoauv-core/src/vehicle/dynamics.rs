//! Fossen 6-DOF hydrodynamic motion model (paper `eq:fossen_model`, Fossen 2011 ch. 3, 6, 8;
//! docs/models.md §2.1 "Equation of motion"):
//!
//! `M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D nu_r + g(eta) = tau (+ tau_FK)`
//!
//! * `nu = [u v w p q r]` (body, about the CO = CB), `nu_r = nu - [C_n^b v_c^n; 0]`;
//! * `M_RB = [m I, -m S(r_g); m S(r_g), I_o]` (Fossen 2011 eq. 3.44), CG at `r_g = (0, 0, z_g)`;
//! * `C_RB(nu) = [m S(nu2), -m S(nu2) S(r_g); m S(r_g) S(nu2), -S(I_o nu2)]`, the
//!   linear-velocity-independent, skew-symmetric parametrisation (Fossen 2011 eq. 3.60). With it
//!   `M_RB nu_dot + C_RB(nu) nu = M_RB nu_r_dot + C_RB(nu_r) nu_r` for an irrotational constant
//!   current (Fossen 2011 Property 8.1);
//! * `C_A(nu_r) = [0, -S(A11 nu1_r); -S(A11 nu1_r), -S(A22 nu2_r)]` for diagonal `M_A`
//!   (Fossen 2011 eq. 6.43-6.45 with `A12 = A21 = 0`);
//! * linear diagonal damping `D`;
//! * restoring forces (Fossen 2011 eq. 4.6, computed in vector form
//!   `g = -[f_g + f_b; r_g x f_g + r_b x f_b]`, `f_g = C_n^b [0 0 W]`, `f_b = -C_n^b [0 0 B]`) with
//!   `B = W + delta_B` (buoyancy engine) and the CG shifted along x by the movable mass
//!   `x_g = m_mm x_mm / m`. The mass shift is ignored in `M_RB`/`C_RB` (its inertia change is
//!   below 2 % of Iy) so that `M^-1` is a precomputed constant.
//!
//! Time-varying current (physically correct form; the paper leaves it implicit):
//! `nu_r_dot = nu_dot - [d/dt(C_n^b v_c); 0]` with
//! `d/dt(C_n^b v_c) = -omega x (C_n^b v_c) + C_n^b v_c_dot`. Additionally, when
//! `VehicleParams::froude_krylov` is set, the pressure gradient of the accelerating water acts on
//! the displaced volume: `tau_FK = [(B/g) C_n^b v_c_dot; 0]` (CB at the CO, no moment). The
//! paper's `eq:fossen_model` omits this force; without it a neutrally buoyant body lags an
//! accelerating current.
//! Solving for `nu_dot`:
//! `nu_dot = M^-1 (tau + tau_FK - C_RB(nu) nu - C_A(nu_r) nu_r - D nu_r - g + M_A [a_c; 0])`,
//! `M = M_RB + M_A`, `a_c = d/dt(C_n^b v_c)`.

use super::{Mismatch, VehicleParams};
use crate::error::{NanoauvError, Result};
use crate::math::lanes::{cross, Real};
use crate::math::{skew, Mat3, Mat6, Quat, Vec3, Vec6};
use nalgebra::{Quaternion, UnitQuaternion};
use serde::{Deserialize, Serialize};

/// Feed-forward trim actuators' state entering the restoring forces.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Trim {
    /// Net buoyancy change, N (+ = more buoyant, upward).
    pub delta_buoyancy_n: f64,
    /// Movable-mass position along x_b, m (+ = forward, nose-down moment).
    pub mass_x_m: f64,
}

/// Rigid-body state of the truth model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBodyState {
    /// Position of the CO in NED, m.
    pub pos_n: Vec3,
    /// Attitude q_b^n.
    pub q: Quat,
    /// Body velocity `[u v w p q r]`.
    pub nu: Vec6,
}

impl Default for RigidBodyState {
    fn default() -> Self {
        Self {
            pos_n: Vec3::zeros(),
            q: Quat::identity(),
            nu: Vec6::zeros(),
        }
    }
}

/// Trim-dependent constants of the Fossen model, from [`Hydrodynamics::trim_terms`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrimTerms {
    /// CG relative to the CO including the movable-mass shift (body, m).
    pub r_g: Vec3,
    /// Buoyancy including the buoyancy engine, B + delta_B (N).
    pub buoyancy_n: f64,
    /// Mass of the displaced water, (B + delta_B) / g (kg), of the Froude-Krylov term.
    pub displaced_mass_kg: f64,
}

/// Derived constant matrices of the Fossen model (truth or filter model).
#[derive(Debug, Clone, PartialEq)]
pub struct Hydrodynamics {
    m: f64,
    w: f64,
    b: f64,
    g: f64,
    r_g: Vec3,
    r_b: Vec3,
    inertia: Mat3,
    /// Diagonal of `inertia` (the inertia is diagonal about the CO, Fossen 2011 eq. 3.13 with
    /// principal axes and `r_g` on the z axis).
    inertia_diag: Vec3,
    m_rb: Mat6,
    added: [f64; 6],
    damping: [f64; 6],
    m_total: Mat6,
    m_inv: Mat6,
    movable_mass: f64,
    froude_krylov: bool,
}

impl Hydrodynamics {
    /// Build from validated parameters and a mismatch (use [`Mismatch::nominal`] for the filter).
    pub fn new(p: &VehicleParams, mismatch: &Mismatch) -> Result<Self> {
        p.validate("vehicle")?;
        mismatch.validate("mismatch")?;
        let m = p.mass();
        let i = p.inertia();
        let inertia = Mat3::from_diagonal(&Vec3::new(i[0], i[1], i[2]));
        let r_g = Vec3::new(0.0, 0.0, p.z_g);
        let mut m_rb = Mat6::zeros();
        m_rb.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Mat3::identity() * m));
        m_rb.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(-m * skew(&r_g)));
        m_rb.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(m * skew(&r_g)));
        m_rb.fixed_view_mut::<3, 3>(3, 3).copy_from(&inertia);
        let ma_nom = p.added_mass();
        let d_nom = p.damping();
        let mut added = [0.0; 6];
        let mut damping = [0.0; 6];
        for k in 0..6 {
            added[k] = ma_nom[k] * mismatch.added_mass[k];
            damping[k] = d_nom[k] * mismatch.damping[k];
        }
        let mut m_total = m_rb;
        for (k, a) in added.iter().enumerate() {
            m_total[(k, k)] += a;
        }
        let m_inv = m_total
            .try_inverse()
            .ok_or_else(|| NanoauvError::NotPositiveDefinite {
                name: "vehicle mass matrix".into(),
            })?;
        let w = m * p.g;
        Ok(Self {
            m,
            w,
            b: w,
            g: p.g,
            r_g,
            r_b: Vec3::zeros(),
            inertia,
            inertia_diag: Vec3::new(i[0], i[1], i[2]),
            m_rb,
            added,
            damping,
            m_total,
            m_inv,
            movable_mass: p.movable_mass.mass_kg,
            froude_krylov: p.froude_krylov,
        })
    }

    /// Vehicle mass m, kg.
    pub fn mass(&self) -> f64 {
        self.m
    }
    /// Weight W = m g, N.
    pub fn weight(&self) -> f64 {
        self.w
    }
    /// Nominal buoyancy B (= W, neutral), N.
    pub fn buoyancy(&self) -> f64 {
        self.b
    }
    /// Gravity, m/s^2.
    pub fn gravity(&self) -> f64 {
        self.g
    }
    /// CG (without movable-mass shift) relative to the CO, body, m.
    pub fn r_g(&self) -> Vec3 {
        self.r_g
    }
    /// CB relative to the CO (zero).
    pub fn r_b(&self) -> Vec3 {
        self.r_b
    }
    /// Rigid-body inertia about the CO.
    pub fn inertia(&self) -> &Mat3 {
        &self.inertia
    }
    /// M_RB.
    pub fn m_rb(&self) -> &Mat6 {
        &self.m_rb
    }
    /// Diagonal of M_A (after mismatch).
    pub fn added_mass(&self) -> [f64; 6] {
        self.added
    }
    /// Diagonal of D (after mismatch).
    pub fn damping(&self) -> [f64; 6] {
        self.damping
    }
    /// M = M_RB + M_A.
    pub fn mass_matrix(&self) -> &Mat6 {
        &self.m_total
    }
    /// M^-1 (constant).
    pub fn mass_matrix_inv(&self) -> &Mat6 {
        &self.m_inv
    }

    /// Movable-mass position that trims the vehicle at pitch `theta` (level roll, no thrust):
    /// `z_g sin(theta) + x_g cos(theta) = 0`, `x_g = m_mm x / m` => `x = -m z_g tan(theta) / m_mm`.
    /// Not saturated; returns 0 without a movable mass.
    pub fn mass_x_for_pitch(&self, theta: f64) -> f64 {
        if self.movable_mass <= 0.0 {
            return 0.0;
        }
        -self.m * self.r_g.z * theta.tan() / self.movable_mass
    }

    /// Pitch moment needed to hold pitch `theta` without trim, N m (`W z_g sin theta`).
    pub fn pitch_moment_for_pitch(&self, theta: f64) -> f64 {
        self.w * self.r_g.z * theta.sin()
    }

    /// C_RB(nu) (Fossen 2011 eq. 3.60).
    pub fn c_rb(&self, nu: &Vec6) -> Mat6 {
        let w = Vec3::new(nu[3], nu[4], nu[5]);
        let sw = skew(&w);
        let sg = skew(&self.r_g);
        let mut c = Mat6::zeros();
        c.fixed_view_mut::<3, 3>(0, 0).copy_from(&(self.m * sw));
        c.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(-self.m * sw * sg));
        c.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(self.m * sg * sw));
        c.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(-skew(&(self.inertia * w))));
        c
    }

    /// C_A(nu_r) for diagonal M_A (Fossen 2011 eq. 6.43-6.45).
    pub fn c_a(&self, nu_r: &Vec6) -> Mat6 {
        let a = &self.added;
        let a1 = Vec3::new(a[0] * nu_r[0], a[1] * nu_r[1], a[2] * nu_r[2]);
        let a2 = Vec3::new(a[3] * nu_r[3], a[4] * nu_r[4], a[5] * nu_r[5]);
        let mut c = Mat6::zeros();
        c.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-skew(&a1)));
        c.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-skew(&a1)));
        c.fixed_view_mut::<3, 3>(3, 3).copy_from(&(-skew(&a2)));
        c
    }

    /// CG including the movable-mass shift.
    #[inline]
    pub fn r_g_trimmed(&self, trim: &Trim) -> Vec3 {
        Vec3::new(
            self.r_g.x + self.movable_mass * trim.mass_x_m / self.m,
            self.r_g.y,
            self.r_g.z,
        )
    }

    /// Restoring forces g(eta) (Fossen 2011 eq. 4.6, left-hand side sign convention).
    #[inline]
    pub fn restoring(&self, q: &Quat, trim: &Trim) -> Vec6 {
        self.restoring_down_b(
            &q.inverse_transform_vector(&Vec3::z()),
            &self.trim_terms(trim),
        )
    }

    /// [`Hydrodynamics::restoring`] from the NED down axis in body coordinates
    /// `k_b = C_n^b e_3` (the third row of `C_b^n`).
    #[inline]
    fn restoring_down_b(&self, k_b: &Vec3, tt: &TrimTerms) -> Vec6 {
        let f_g = self.w * k_b;
        let f_b = -tt.buoyancy_n * k_b;
        let f = f_g + f_b;
        let t = tt.r_g.cross(&f_g) + self.r_b.cross(&f_b);
        -Vec6::new(f.x, f.y, f.z, t.x, t.y, t.z)
    }

    /// The trim-dependent constants of [`Hydrodynamics::nu_dot`] (CG, buoyancy, displaced
    /// water mass), to be computed once for a trim that is held over many evaluations (the
    /// filter's sigma points); `nu_dot` computes them per call, with the same operations.
    #[inline]
    pub fn trim_terms(&self, trim: &Trim) -> TrimTerms {
        let buoyancy_n = self.b + trim.delta_buoyancy_n;
        TrimTerms {
            r_g: self.r_g_trimmed(trim),
            buoyancy_n,
            displaced_mass_kg: buoyancy_n / self.g,
        }
    }

    /// Potential energy of gravity and buoyancy relative to the CO at depth 0, J
    /// (`-W z(CG) + B z(CB)`, NED z down): used by energy tests and diagnostics.
    pub fn potential_energy(&self, pos_n: &Vec3, q: &Quat, trim: &Trim) -> f64 {
        let zg = pos_n.z + (q * self.r_g_trimmed(trim)).z;
        let zb = pos_n.z + (q * self.r_b).z;
        -self.w * zg + (self.b + trim.delta_buoyancy_n) * zb
    }

    /// Kinetic energy `1/2 nu^T M nu`, J.
    pub fn kinetic_energy(&self, nu: &Vec6) -> f64 {
        0.5 * nu.dot(&(self.m_total * nu))
    }

    /// Body acceleration nu_dot (see the module docs for the equation).
    /// `current_n`/`current_dot_n`: water velocity and its time derivative in NED.
    #[inline]
    pub fn nu_dot(
        &self,
        nu: &Vec6,
        q: &Quat,
        tau: &Vec6,
        trim: &Trim,
        current_n: &Vec3,
        current_dot_n: &Vec3,
    ) -> Vec6 {
        self.nu_dot_trimmed(nu, q, tau, &self.trim_terms(trim), current_n, current_dot_n)
    }

    /// [`Hydrodynamics::nu_dot`] with the trim's constants given ([`Hydrodynamics::trim_terms`]),
    /// for a trim held over several evaluations (the RK4 stages): the same operations.
    #[inline]
    fn nu_dot_trimmed(
        &self,
        nu: &Vec6,
        q: &Quat,
        tau: &Vec6,
        tt: &TrimTerms,
        current_n: &Vec3,
        current_dot_n: &Vec3,
    ) -> Vec6 {
        let vc_b = q.inverse_transform_vector(current_n);
        let vcd_b = q.inverse_transform_vector(current_dot_n);
        let k_b = q.inverse_transform_vector(&Vec3::z());
        self.nu_dot_body(nu, &k_b, tau, tt, &vc_b, &vcd_b)
    }

    /// [`Hydrodynamics::nu_dot`] with the rotation given as the matrix `r_bn = C_b^n` (body to
    /// NED), for callers that need the same rotation elsewhere (one matrix instead of three
    /// quaternion rotations). Same equation; agrees with `nu_dot` to rounding.
    /// The trim enters through [`Hydrodynamics::trim_terms`].
    #[inline]
    pub fn nu_dot_rot(
        &self,
        nu: &Vec6,
        r_bn: &Mat3,
        tau: &Vec6,
        trim_terms: &TrimTerms,
        current_n: &Vec3,
        current_dot_n: &Vec3,
    ) -> Vec6 {
        let vc_b = r_bn.tr_mul(current_n);
        let vcd_b = r_bn.tr_mul(current_dot_n);
        let k_b = Vec3::new(r_bn[(2, 0)], r_bn[(2, 1)], r_bn[(2, 2)]);
        self.nu_dot_body(nu, &k_b, tau, trim_terms, &vc_b, &vcd_b)
    }

    /// The body-frame core of [`Hydrodynamics::nu_dot`]: `k_b` is the NED down axis, `vc_b` the
    /// current and `vcd_b` its NED time derivative, all in body coordinates.
    #[inline]
    fn nu_dot_body(
        &self,
        nu: &Vec6,
        k_b: &Vec3,
        tau: &Vec6,
        tt: &TrimTerms,
        vc_b: &Vec3,
        vcd_b: &Vec3,
    ) -> Vec6 {
        let a3 = |v: &Vec3| [v.x, v.y, v.z];
        let nu_a: [f64; 6] = std::array::from_fn(|k| nu[k]);
        let out = self.nu_dot_lanes(&nu_a, &a3(k_b), tau, tt, &a3(vc_b), &a3(vcd_b));
        Vec6::from(out)
    }

    /// Lane-generic body-frame acceleration (the one implementation of the equation of motion
    /// in the module docs, Fossen 2011 eq. 6.3 with the current terms): `nu`, the NED down
    /// axis `k_b`, the current `vc_b` and its NED time derivative `vcd_b` in body coordinates,
    /// for one state (`T = f64`) or four sigma points at once
    /// ([`F64x4`](crate::math::lanes::F64x4)). Each lane is
    /// computed with the same operations as the `f64` version (bitwise the same result).
    ///
    /// `M nu_dot = tau - C_RB(nu) nu - C_A(nu_r) nu_r - D nu_r - g(eta) + M_A a_c + rho V a_w`
    /// with `nu_r = nu - [vc_b; 0]`, `a_c = vcd_b - omega x vc_b` and the Froude-Krylov term
    /// `rho V vcd_b` (when enabled).
    #[inline(always)]
    pub fn nu_dot_lanes<T: Real>(
        &self,
        nu: &[T; 6],
        k_b: &[T; 3],
        tau: &Vec6,
        tt: &TrimTerms,
        vc_b: &[T; 3],
        vcd_b: &[T; 3],
    ) -> [T; 6] {
        let s = T::splat;
        let s3 = |v: &Vec3| [s(v.x), s(v.y), s(v.z)];
        let add3 = |a: [T; 3], b: [T; 3]| [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
        let scale3 = |k: T, a: [T; 3]| [k * a[0], k * a[1], k * a[2]];
        let v = [nu[0], nu[1], nu[2]];
        let w = [nu[3], nu[4], nu[5]];
        let vr = [nu[0] - vc_b[0], nu[1] - vc_b[1], nu[2] - vc_b[2]];
        // d/dt (C_n^b v_c) = -omega x (C_n^b v_c) + C_n^b v_c_dot
        let wxc = cross(&w, vc_b);
        let a_c = [vcd_b[0] - wxc[0], vcd_b[1] - wxc[1], vcd_b[2] - wxc[2]];
        // C_RB(nu) nu = [m w x v + m w x (w x r_g); m r_g x (w x v) + w x (I w)]
        let m = s(self.m);
        let r_g = s3(&self.r_g);
        let wxv = cross(&w, &v);
        let f_rb = scale3(m, add3(wxv, cross(&w, &cross(&w, &r_g))));
        let i_d = &self.inertia_diag;
        let iw = [s(i_d.x) * w[0], s(i_d.y) * w[1], s(i_d.z) * w[2]];
        let t_rb = add3(scale3(m, cross(&r_g, &wxv)), cross(&w, &iw));
        // C_A(nu_r) nu_r = [w x (A11 v_r); v_r x (A11 v_r) + w x (A22 w)] (diagonal M_A)
        let a = &self.added;
        let av = [s(a[0]) * vr[0], s(a[1]) * vr[1], s(a[2]) * vr[2]];
        let aw = [s(a[3]) * w[0], s(a[4]) * w[1], s(a[5]) * w[2]];
        let f_a = cross(&w, &av);
        let t_a = add3(cross(&vr, &av), cross(&w, &aw));
        // restoring forces g = -[f_g + f_b; r_g x f_g + r_b x f_b] (Fossen 2011 eq. 4.6)
        let f_g = scale3(s(self.w), *k_b);
        let f_b = scale3(s(-tt.buoyancy_n), *k_b);
        let f_r = add3(f_g, f_b);
        let t_r = add3(cross(&s3(&tt.r_g), &f_g), cross(&s3(&self.r_b), &f_b));
        let crb = [f_rb[0], f_rb[1], f_rb[2], t_rb[0], t_rb[1], t_rb[2]];
        let ca = [f_a[0], f_a[1], f_a[2], t_a[0], t_a[1], t_a[2]];
        let g = [-f_r[0], -f_r[1], -f_r[2], -t_r[0], -t_r[1], -t_r[2]];
        let nu_r = [vr[0], vr[1], vr[2], w[0], w[1], w[2]];
        // (plain loops, not array::from_fn: the lane code must inline completely to be
        // compiled with the caller's target features)
        let mut rhs = [s(0.0); 6];
        for k in 0..6 {
            rhs[k] = (((s(tau[k]) - crb[k]) - ca[k]) - g[k]) - s(self.damping[k]) * nu_r[k];
        }
        for k in 0..3 {
            rhs[k] = rhs[k] + s(self.added[k]) * a_c[k];
        }
        if self.froude_krylov {
            for k in 0..3 {
                rhs[k] = rhs[k] + s(tt.displaced_mass_kg) * vcd_b[k];
            }
        }
        // M^-1 rhs
        let mut out = [s(0.0); 6];
        for (i, o) in out.iter_mut().enumerate() {
            let mut acc = s(self.m_inv[(i, 0)]) * rhs[0];
            for (k, r) in rhs.iter().enumerate().skip(1) {
                acc = acc + s(self.m_inv[(i, k)]) * *r;
            }
            *o = acc;
        }
        out
    }
}

#[inline]
#[allow(clippy::too_many_arguments)]
fn derivative(
    h: &Hydrodynamics,
    q_raw: &Quaternion<f64>,
    nu: &Vec6,
    tau: &Vec6,
    tt: &TrimTerms,
    current_n: &Vec3,
    current_dot_n: &Vec3,
) -> (Vec3, Quaternion<f64>, Vec6) {
    let qu = UnitQuaternion::new_normalize(*q_raw);
    let v = Vec3::new(nu[0], nu[1], nu[2]);
    let pos_dot = qu * v;
    let q_dot = q_raw * Quaternion::new(0.0, nu[3], nu[4], nu[5]) * 0.5;
    let nu_dot = h.nu_dot_trimmed(nu, &qu, tau, tt, current_n, current_dot_n);
    (pos_dot, q_dot, nu_dot)
}

/// One classical RK4 step of `eta1_dot = C_b^n nu1`, `q_dot = 1/2 q (x) [0, nu2]`
/// (Fossen 2011 eq. 2.38) and [`Hydrodynamics::nu_dot`], with `tau` and `trim` held over the step
/// and the current linear in time over the step (`v_c(t + s) = current_n + s current_dot_n`).
/// The quaternion is integrated as a 4-vector (its kinematics are linear in q) and renormalised
/// at the end; intermediate stages use the normalised quaternion for rotations.
pub fn step_rk4(
    h: &Hydrodynamics,
    s: &RigidBodyState,
    tau: &Vec6,
    trim: &Trim,
    current_n: &Vec3,
    current_dot_n: &Vec3,
    dt: f64,
) -> RigidBodyState {
    let q0 = *s.q.quaternion();
    let half = 0.5 * dt;
    let c_mid = current_n + half * current_dot_n;
    let c_end = current_n + dt * current_dot_n;
    // The trim is held over the step: its constants once (the same values `nu_dot` computes).
    let tt = h.trim_terms(trim);
    let trim = &tt;
    let (p1, q1, n1) = derivative(h, &q0, &s.nu, tau, trim, current_n, current_dot_n);
    let (p2, q2, n2) = derivative(
        h,
        &(q0 + q1 * half),
        &(s.nu + n1 * half),
        tau,
        trim,
        &c_mid,
        current_dot_n,
    );
    let (p3, q3, n3) = derivative(
        h,
        &(q0 + q2 * half),
        &(s.nu + n2 * half),
        tau,
        trim,
        &c_mid,
        current_dot_n,
    );
    let (p4, q4, n4) = derivative(
        h,
        &(q0 + q3 * dt),
        &(s.nu + n3 * dt),
        tau,
        trim,
        &c_end,
        current_dot_n,
    );
    let sixth = dt / 6.0;
    let pos_n = s.pos_n + (p1 + 2.0 * p2 + 2.0 * p3 + p4) * sixth;
    let q = UnitQuaternion::new_normalize(q0 + (q1 + q2 * 2.0 + q3 * 2.0 + q4) * sixth);
    let nu = s.nu + (n1 + 2.0 * n2 + 2.0 * n3 + n4) * sixth;
    RigidBodyState { pos_n, q, nu }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{euler_from_quat, quat_from_euler};
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn hydro() -> Hydrodynamics {
        Hydrodynamics::new(&VehicleParams::default(), &Mismatch::nominal()).unwrap()
    }

    fn z3() -> Vec3 {
        Vec3::zeros()
    }

    fn run(
        h: &Hydrodynamics,
        mut s: RigidBodyState,
        tau: &Vec6,
        trim: &Trim,
        cur: &Vec3,
        t_end: f64,
        dt: f64,
    ) -> RigidBodyState {
        let n = (t_end / dt).round() as usize;
        for _ in 0..n {
            s = step_rk4(h, &s, tau, trim, cur, &z3(), dt);
        }
        s
    }

    #[test]
    fn neutral_vehicle_at_rest_stays_at_rest() {
        let h = hydro();
        let s = run(
            &h,
            RigidBodyState::default(),
            &Vec6::zeros(),
            &Trim::default(),
            &z3(),
            60.0,
            0.01,
        );
        assert!(s.pos_n.norm() < 1e-9, "drift {}", s.pos_n.norm());
        assert!(s.nu.norm() < 1e-12);
        assert!(s.q.angle() < 1e-12);
    }

    fn random_nu(rng: &mut ChaCha8Rng) -> Vec6 {
        let mut nu = Vec6::zeros();
        for k in 0..6 {
            nu[k] = 0.5 * (2.0 * rng.random::<f64>() - 1.0);
        }
        nu
    }

    #[test]
    fn kinetic_energy_decays_monotonically_without_restoring() {
        // z_g = 0: no restoring moment, so 1/2 nu^T M nu must decay at every step.
        let p = VehicleParams {
            z_g: 0.0,
            ..VehicleParams::default()
        };
        let h = Hydrodynamics::new(&p, &Mismatch::nominal()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..3 {
            let mut s = RigidBodyState {
                nu: random_nu(&mut rng),
                ..Default::default()
            };
            let mut e = h.kinetic_energy(&s.nu);
            let e0 = e;
            for _ in 0..3000 {
                s = step_rk4(&h, &s, &Vec6::zeros(), &Trim::default(), &z3(), &z3(), 0.01);
                let e2 = h.kinetic_energy(&s.nu);
                assert!(e2 <= e, "energy rose {e} -> {e2}");
                e = e2;
            }
            assert!(e < 1e-3 * e0);
        }
    }

    #[test]
    fn total_energy_decays_monotonically_with_restoring() {
        let h = hydro();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let trim = Trim::default();
        let mut s = RigidBodyState {
            nu: random_nu(&mut rng),
            q: quat_from_euler(&Vec3::new(0.3, -0.2, 1.0)),
            ..Default::default()
        };
        let energy = |s: &RigidBodyState| {
            h.kinetic_energy(&s.nu) + h.potential_energy(&s.pos_n, &s.q, &trim)
        };
        let mut e = energy(&s);
        for _ in 0..3000 {
            s = step_rk4(&h, &s, &Vec6::zeros(), &trim, &z3(), &z3(), 0.01);
            let e2 = energy(&s);
            assert!(e2 <= e + 1e-14, "energy rose {e} -> {e2}");
            e = e2;
        }
    }

    #[test]
    fn roll_and_pitch_return_to_level() {
        let h = hydro();
        let d = 20f64.to_radians();
        for e0 in [
            Vec3::new(d, 0.0, 0.0),
            Vec3::new(0.0, d, 0.0),
            Vec3::new(d, -d, 0.5),
        ] {
            let s0 = RigidBodyState {
                q: quat_from_euler(&e0),
                ..Default::default()
            };
            let s = run(&h, s0, &Vec6::zeros(), &Trim::default(), &z3(), 60.0, 0.01);
            let e = euler_from_quat(&s.q);
            assert!(
                e.x.abs() < 0.5f64.to_radians() && e.y.abs() < 0.5f64.to_radians(),
                "{e:?}"
            );
        }
    }

    #[test]
    fn constant_thrust_reaches_t_over_d() {
        let h = hydro();
        let t = 0.356;
        let tau = Vec6::new(t, 0.0, 0.0, 0.0, 0.0, 0.0);
        let s = run(
            &h,
            RigidBodyState::default(),
            &tau,
            &Trim::default(),
            &z3(),
            60.0,
            0.01,
        );
        let u_ss = t / h.damping()[0];
        assert!(
            (s.nu[0] - u_ss).abs() < 1e-3 * u_ss,
            "u {} vs {}",
            s.nu[0],
            u_ss
        );
        assert!((u_ss - 0.5).abs() < 0.01);
        let e = euler_from_quat(&s.q);
        assert!(e.y.abs() < 1e-6);
    }

    #[test]
    fn vehicle_drifts_with_constant_current() {
        let h = hydro();
        let cur = Vec3::new(0.1, -0.05, 0.02);
        let s0 = RigidBodyState {
            q: quat_from_euler(&Vec3::new(0.0, 0.0, 0.7)),
            ..Default::default()
        };
        let s = run(&h, s0, &Vec6::zeros(), &Trim::default(), &cur, 60.0, 0.01);
        let v_ground = s.q * Vec3::new(s.nu[0], s.nu[1], s.nu[2]);
        assert!((v_ground - cur).norm() < 1e-4, "{v_ground:?}");
        // body-fixed frame: the current seen in body equals nu1
        let vc_b = s.q.inverse_transform_vector(&cur);
        assert!((Vec3::new(s.nu[0], s.nu[1], s.nu[2]) - vc_b).norm() < 1e-4);
    }

    /// Fossen 2011 Property 8.1 (Galilean invariance): in a constant irrotational current the
    /// relative motion of a rotating vehicle equals the motion in still water. Checks the
    /// `-omega x (C_n^b v_c)` term of `d/dt(C_n^b v_c)` and the C_RB parametrisation.
    #[test]
    fn constant_current_is_galilean_invariant() {
        let h = hydro();
        let cur = Vec3::new(0.15, -0.1, 0.03);
        let q0 = quat_from_euler(&Vec3::new(0.3, -0.2, 1.0));
        let nu_r0 = Vec6::new(0.4, 0.1, -0.05, 0.3, -0.2, 0.25);
        let vc_b = q0.inverse_transform_vector(&cur);
        let nu0 = nu_r0 + Vec6::new(vc_b.x, vc_b.y, vc_b.z, 0.0, 0.0, 0.0);
        let tau = Vec6::new(0.3, 0.0, 0.1, 0.0, -0.02, 0.03);
        let trim = Trim {
            delta_buoyancy_n: 0.05,
            mass_x_m: 0.02,
        };
        let mut a = RigidBodyState {
            q: q0,
            nu: nu0,
            ..Default::default()
        };
        let mut b = RigidBodyState {
            q: q0,
            nu: nu_r0,
            ..Default::default()
        };
        let dt = 0.01;
        for _ in 0..2000 {
            a = step_rk4(&h, &a, &tau, &trim, &cur, &z3(), dt);
            b = step_rk4(&h, &b, &tau, &trim, &z3(), &z3(), dt);
        }
        // tolerance: RK4 truncation differs between the two runs (~2e-8 here)
        let vc_b = a.q.inverse_transform_vector(&cur);
        let nu_r = a.nu - Vec6::new(vc_b.x, vc_b.y, vc_b.z, 0.0, 0.0, 0.0);
        assert!((nu_r - b.nu).norm() < 1e-6, "{nu_r:?} vs {:?}", b.nu);
        assert!(a.q.angle_to(&b.q) < 1e-6, "angle {}", a.q.angle_to(&b.q));
        assert!((a.pos_n - b.pos_n - cur * 20.0).norm() < 1e-6);
    }

    #[test]
    fn vehicle_follows_accelerating_current_with_froude_krylov() {
        // Neutral body in uniformly accelerating water: with the Froude-Krylov force and the
        // added-mass term, nu_r stays exactly zero (the body moves with the water). z_g = 0:
        // with a CG below the CB the body also swings like a pendulum in the accelerating water.
        let p0 = VehicleParams {
            z_g: 0.0,
            froude_krylov: true,
            ..VehicleParams::default()
        };
        let h = Hydrodynamics::new(&p0, &Mismatch::nominal()).unwrap();
        let acc = Vec3::new(0.01, 0.005, 0.0);
        let mut s = RigidBodyState::default();
        let dt = 0.01;
        for k in 0..1000 {
            let cur = acc * (k as f64 * dt);
            s = step_rk4(&h, &s, &Vec6::zeros(), &Trim::default(), &cur, &acc, dt);
        }
        let cur = acc * 10.0;
        let v_ground = s.q * Vec3::new(s.nu[0], s.nu[1], s.nu[2]);
        assert!((v_ground - cur).norm() < 1e-9, "{v_ground:?} vs {cur:?}");
        // Without Froude-Krylov the body lags (`eq:fossen_model` as printed in the paper).
        let p = VehicleParams {
            froude_krylov: false,
            ..p0
        };
        let h2 = Hydrodynamics::new(&p, &Mismatch::nominal()).unwrap();
        let mut s = RigidBodyState::default();
        for k in 0..1000 {
            let cur = acc * (k as f64 * dt);
            s = step_rk4(&h2, &s, &Vec6::zeros(), &Trim::default(), &cur, &acc, dt);
        }
        let v_ground = s.q * Vec3::new(s.nu[0], s.nu[1], s.nu[2]);
        assert!((v_ground - cur).norm() > 1e-3);
    }

    #[test]
    fn rk4_is_fourth_order() {
        let h = hydro();
        let s0 = RigidBodyState {
            q: quat_from_euler(&Vec3::new(0.2, 0.1, -0.4)),
            nu: Vec6::new(0.4, 0.1, -0.05, 0.3, -0.2, 0.25),
            ..Default::default()
        };
        let tau = Vec6::new(0.3, 0.0, 0.1, 0.0, -0.02, 0.03);
        let trim = Trim {
            delta_buoyancy_n: 0.05,
            mass_x_m: 0.02,
        };
        let cur = Vec3::new(0.1, 0.05, 0.0);
        let t = 2.0;
        let reference = run(&h, s0, &tau, &trim, &cur, t, 0.05 / 64.0);
        let err = |dt: f64| {
            let s = run(&h, s0, &tau, &trim, &cur, t, dt);
            (s.pos_n - reference.pos_n).norm()
                + (s.nu - reference.nu).norm()
                + s.q.angle_to(&reference.q)
        };
        let e1 = err(0.05);
        let e2 = err(0.025);
        let e3 = err(0.0125);
        let r1 = e1 / e2;
        let r2 = e2 / e3;
        assert!(
            (12.0..22.0).contains(&r1) && (12.0..22.0).contains(&r2),
            "{e1} {e2} {e3} {r1} {r2}"
        );
    }

    #[test]
    fn matrix_and_vector_forms_agree() {
        forms_agree(&hydro());
        let fk = VehicleParams {
            froude_krylov: true,
            ..VehicleParams::default()
        };
        forms_agree(&Hydrodynamics::new(&fk, &Mismatch::nominal()).unwrap());
    }

    fn forms_agree(h: &Hydrodynamics) {
        // nu_dot (the lane-generic vector form) against the equation of motion assembled from
        // the matrices C_RB, C_A, D and g (Fossen 2011 eq. 6.3 with the current terms)
        let nu = Vec6::new(0.4, 0.1, -0.05, 0.3, -0.2, 0.25);
        let q = quat_from_euler(&Vec3::new(0.2, -0.3, 1.1));
        let tau = Vec6::new(1.5, -0.2, 0.4, 0.05, -0.1, 0.2);
        let trim = Trim {
            delta_buoyancy_n: 0.3,
            mass_x_m: 0.01,
        };
        let cur = Vec3::new(0.1, -0.05, 0.02);
        let cur_dot = Vec3::new(0.01, 0.02, -0.005);
        let vc_b = q.inverse_transform_vector(&cur);
        let vcd_b = q.inverse_transform_vector(&cur_dot);
        let nu_r = nu - Vec6::new(vc_b.x, vc_b.y, vc_b.z, 0.0, 0.0, 0.0);
        let w = Vec3::new(nu[3], nu[4], nu[5]);
        let a_c = vcd_b - w.cross(&vc_b);
        let d = Vec6::from(h.damping());
        let ma = h.added_mass();
        let mut rhs = tau
            - h.c_rb(&nu) * nu
            - h.c_a(&nu_r) * nu_r
            - d.component_mul(&nu_r)
            - h.restoring(&q, &trim);
        let rho_v = (h.buoyancy() + trim.delta_buoyancy_n) / h.gravity();
        let fk = if h.froude_krylov { rho_v } else { 0.0 };
        for k in 0..3 {
            rhs[k] += ma[k] * a_c[k] + fk * vcd_b[k];
        }
        let want = h.mass_matrix_inv() * rhs;
        let got = h.nu_dot(&nu, &q, &tau, &trim, &cur, &cur_dot);
        assert!((got - want).norm() < 1e-12 * want.norm(), "{got} vs {want}");
        // the rotation-matrix form is the same function
        let r_bn = q.to_rotation_matrix().into_inner();
        let got_rot = h.nu_dot_rot(&nu, &r_bn, &tau, &h.trim_terms(&trim), &cur, &cur_dot);
        assert!((got_rot - want).norm() < 1e-12 * want.norm());
        // M symmetric positive definite, M * M^-1 = I
        let m = h.mass_matrix();
        assert!((m - m.transpose()).norm() < 1e-15);
        assert!(m.cholesky().is_some());
        assert!((m * h.mass_matrix_inv() - Mat6::identity()).norm() < 1e-12);
    }

    #[test]
    fn restoring_signs() {
        let h = hydro();
        // positive roll -> negative (restoring) roll acceleration
        let q = quat_from_euler(&Vec3::new(0.2, 0.0, 0.0));
        let a = h.nu_dot(
            &Vec6::zeros(),
            &q,
            &Vec6::zeros(),
            &Trim::default(),
            &z3(),
            &z3(),
        );
        assert!(a[3] < 0.0);
        // more buoyant -> upward (negative w) acceleration
        let trim = Trim {
            delta_buoyancy_n: 0.1,
            mass_x_m: 0.0,
        };
        let a = h.nu_dot(
            &Vec6::zeros(),
            &Quat::identity(),
            &Vec6::zeros(),
            &trim,
            &z3(),
            &z3(),
        );
        assert!(a[2] < 0.0);
        // mass forward -> nose-down (negative q_dot)
        let trim = Trim {
            delta_buoyancy_n: 0.0,
            mass_x_m: 0.03,
        };
        let a = h.nu_dot(
            &Vec6::zeros(),
            &Quat::identity(),
            &Vec6::zeros(),
            &trim,
            &z3(),
            &z3(),
        );
        assert!(a[4] < 0.0);
    }

    #[test]
    fn movable_mass_trims_pitch() {
        let h = hydro();
        for deg in [-12.0f64, 12.0] {
            let th = deg.to_radians();
            let x = h.mass_x_for_pitch(th);
            let p = VehicleParams::default();
            assert!(x.abs() <= p.movable_mass.max_x_m, "trim {x} beyond travel");
            let trim = Trim {
                delta_buoyancy_n: 0.0,
                mass_x_m: x,
            };
            let q = quat_from_euler(&Vec3::new(0.0, th, 0.0));
            let a = h.nu_dot(&Vec6::zeros(), &q, &Vec6::zeros(), &trim, &z3(), &z3());
            assert!(a.norm() < 1e-12, "{a:?}");
            // and it settles there from level
            let s = run(
                &h,
                RigidBodyState::default(),
                &Vec6::zeros(),
                &trim,
                &z3(),
                60.0,
                0.01,
            );
            assert!((euler_from_quat(&s.q).y - th).abs() < 1e-3);
        }
    }

    #[test]
    fn mismatch_scales_added_mass_and_damping() {
        let p = VehicleParams::default();
        let mut mm = Mismatch::nominal();
        mm.added_mass[1] = 1.2;
        mm.damping[5] = 0.8;
        let h0 = hydro();
        let h = Hydrodynamics::new(&p, &mm).unwrap();
        assert!((h.added_mass()[1] - 1.2 * h0.added_mass()[1]).abs() < 1e-12);
        assert!((h.damping()[5] - 0.8 * h0.damping()[5]).abs() < 1e-12);
        assert_eq!(h.added_mass()[0], h0.added_mass()[0]);
        assert_eq!(h.damping()[1], h0.damping()[1]);
        assert!(
            (h.mass_matrix()[(1, 1)] - h0.mass_matrix()[(1, 1)] - 0.2 * h0.added_mass()[1]).abs()
                < 1e-12
        );
        mm.damping[0] = -1.0;
        assert!(Hydrodynamics::new(&p, &mm).is_err());
    }

    proptest! {
        #[test]
        fn coriolis_skew_and_energy_neutral(
            u in -2.0f64..2.0, v in -1.0f64..1.0, w in -1.0f64..1.0,
            p in -2.0f64..2.0, q in -2.0f64..2.0, r in -2.0f64..2.0,
        ) {
            let h = hydro();
            let nu = Vec6::new(u, v, w, p, q, r);
            let c = h.c_rb(&nu);
            prop_assert!((c + c.transpose()).norm() < 1e-12);
            let ca = h.c_a(&nu);
            prop_assert!((ca + ca.transpose()).norm() < 1e-12);
            let scale = 1.0 + nu.norm_squared();
            prop_assert!((nu.dot(&(c * nu))).abs() < 1e-12 * scale);
            prop_assert!((nu.dot(&((c + ca) * nu))).abs() < 1e-12 * scale);
        }
    }
}
