//! LQR state-feedback controller with integral action on surge speed, pitch and yaw
//! (paper section "Control"; Fossen 2011 ch. 13.1 "LQR design", integral action eq. 13.44ff).
//!
//! Model: `x_dot = f(x, u)` with `x = [u, v, w, p, q, r, phi, theta, psi]` (body velocities and
//! ZYX Euler angles) and `u = [F_port, F_stbd, F_vert]` thruster forces [N] (vertical `+` =
//! downward force). [`LqrController::design`] linearises `f` about `(x0, u0)` by central finite
//! differences, augments three integral states
//! `xi_dot = [u - u_d, theta - theta_d, wrap(psi - psi_d)]`, discretises with [`c2d`] at
//! `params.dt` and solves the DARE with [`dlqr`].
//!
//! Control law: `u = u0 - K [x - x_ref; xi]`, `x_ref = [u_d, 0, 0, 0, 0, 0, 0, theta_d, psi_d]`,
//! heading error wrapped to [-pi, pi), each thrust saturated to `+-max_thrust_n[i]`;
//! anti-windup by conditional integration (the integrators are frozen in any step in which a
//! thruster saturates).

use super::lqr::{c2d, dlqr, spectral_radius};
use crate::error::{check_positive, check_range, NanoauvError, Result};
use crate::math::wrap_pi;
use nalgebra::{SMatrix, SVector};

/// Full state dimension of the design model (9) plus integrators (3).
pub const LQR_NX: usize = 12;

/// LQR design parameters. Weights are diagonal, chosen by Bryson's rule
/// (`q_i = 1 / max_deviation_i^2`, `r_i = 1 / max_input_i^2`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct LqrParams {
    /// Surge speed of the linearisation point [m/s] (default 0.5, the planner's cruise speed).
    #[schemars(extend("x-unit" = "m/s"), range(min = 0.0, max = 10.0))]
    pub cruise_speed: f64,
    /// Controller sample time used for the discretisation [s] (default 0.01 = 100 Hz).
    #[schemars(extend("x-unit" = "s"), transform = crate::error::schema_positive)]
    pub dt: f64,
    /// State weights for `[u, v, w, p, q, r, phi, theta, psi]` (default
    /// `[400, 0, 0, 0, 25, 25, 0, 100, 100]`: 0.05 m/s surge, 0.2 rad/s pitch/yaw rate,
    /// 0.1 rad pitch/yaw; sway, heave and roll are left free: they are not controllable
    /// independently with three thrusters).
    #[schemars(extend("x-unit" = "1/(unit_of_state)^2"), transform = crate::error::schema_nonnegative)]
    pub q_diag: [f64; 9],
    /// Integral-state weights for `[u, theta, psi]` errors (default `[100, 20, 20]`).
    #[schemars(extend("x-unit" = "1/(unit_of_integral)^2"), transform = crate::error::schema_positive)]
    pub q_int: [f64; 3],
    /// Input weights for `[port, starboard, vertical]` (default `[4, 4, 4]`, i.e. 0.5 N).
    #[schemars(extend("x-unit" = "1/N^2"), transform = crate::error::schema_positive)]
    pub r_diag: [f64; 3],
    /// Thrust saturation per thruster [N] (default `[1, 1, 0.6]` N for port, starboard,
    /// vertical; must match the vehicle's thrusters).
    #[schemars(extend("x-unit" = "N"), transform = crate::error::schema_positive)]
    pub max_thrust_n: [f64; 3],
    /// Relative finite-difference step for the linearisation (default 1e-6).
    #[schemars(extend("x-unit" = "1"), range(min = 1e-12, max = 1e-2))]
    pub fd_step: f64,
    /// Feed the planned yaw rate `r_d = U kappa` of the Dubins path forward, so the regulator
    /// does not resist a planned turn (default false: the paper's LQR regulates `r` to zero;
    /// true in the extended profile).
    pub yaw_rate_feedforward: bool,
}

impl Default for LqrParams {
    fn default() -> Self {
        LqrParams {
            cruise_speed: 0.5,
            dt: 0.01,
            q_diag: [400.0, 0.0, 0.0, 0.0, 25.0, 25.0, 0.0, 100.0, 100.0],
            q_int: [100.0, 20.0, 20.0],
            r_diag: [4.0, 4.0, 4.0],
            max_thrust_n: [1.0, 1.0, 0.6],
            fd_step: 1e-6,
            yaw_rate_feedforward: false,
        }
    }
}

impl LqrParams {
    /// Validate; errors name `{prefix}.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_range(
            &format!("{prefix}.cruise_speed"),
            self.cruise_speed,
            0.0,
            10.0,
        )?;
        check_positive(&format!("{prefix}.dt"), self.dt)?;
        for (i, v) in self.q_diag.iter().enumerate() {
            crate::error::check_nonnegative(&format!("{prefix}.q_diag[{i}]"), *v)?;
        }
        for (i, v) in self.q_int.iter().enumerate() {
            check_positive(&format!("{prefix}.q_int[{i}]"), *v)?;
        }
        for (i, v) in self.r_diag.iter().enumerate() {
            check_positive(&format!("{prefix}.r_diag[{i}]"), *v)?;
        }
        for (i, v) in self.max_thrust_n.iter().enumerate() {
            check_positive(&format!("{prefix}.max_thrust_n[{i}]"), *v)?;
        }
        check_range(&format!("{prefix}.fd_step"), self.fd_step, 1e-12, 1e-2)?;
        Ok(())
    }
}

/// LQR controller with integral action (see module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct LqrController {
    params: LqrParams,
    k: SMatrix<f64, 3, LQR_NX>,
    u0: SVector<f64, 3>,
    ad: SMatrix<f64, LQR_NX, LQR_NX>,
    bd: SMatrix<f64, LQR_NX, 3>,
    xi: SVector<f64, 3>,
}

/// Rows of the state that carry integral action: u, theta, psi.
const INT_ROWS: [usize; 3] = [0, 7, 8];

impl LqrController {
    /// Design the controller: linearise `f` about `(x0, u0)` (central differences), augment
    /// the integrators, discretise at `params.dt` and solve the DARE.
    ///
    /// Errors: invalid parameters, non-finite Jacobians, or a DARE that cannot be solved.
    pub fn design(
        params: &LqrParams,
        f: impl Fn(&SVector<f64, 9>, &SVector<f64, 3>) -> SVector<f64, 9>,
        x0: &SVector<f64, 9>,
        u0: &SVector<f64, 3>,
    ) -> Result<Self> {
        params.validate("lqr")?;
        if !x0.iter().chain(u0.iter()).all(|v| v.is_finite()) {
            return Err(NanoauvError::param(
                "lqr.x0",
                "linearisation point must be finite",
            ));
        }
        let mut a = SMatrix::<f64, 9, 9>::zeros();
        let mut b = SMatrix::<f64, 9, 3>::zeros();
        for j in 0..9 {
            let h = params.fd_step * x0[j].abs().max(1.0);
            let mut xp = *x0;
            let mut xm = *x0;
            xp[j] += h;
            xm[j] -= h;
            a.set_column(j, &((f(&xp, u0) - f(&xm, u0)) / (2.0 * h)));
        }
        for j in 0..3 {
            let h = params.fd_step * u0[j].abs().max(1.0);
            let mut up = *u0;
            let mut um = *u0;
            up[j] += h;
            um[j] -= h;
            b.set_column(j, &((f(x0, &up) - f(x0, &um)) / (2.0 * h)));
        }
        if !a.iter().chain(b.iter()).all(|v| v.is_finite()) {
            return Err(NanoauvError::param(
                "lqr.model",
                "Jacobian of f is not finite",
            ));
        }
        Self::design_linear(params, &a, &b, u0)
    }

    /// Design from a given continuous-time linear model `dx = A dx + B du` (9 states, 3 inputs).
    pub fn design_linear(
        params: &LqrParams,
        a: &SMatrix<f64, 9, 9>,
        b: &SMatrix<f64, 9, 3>,
        u0: &SVector<f64, 3>,
    ) -> Result<Self> {
        params.validate("lqr")?;
        let mut aa = SMatrix::<f64, LQR_NX, LQR_NX>::zeros();
        let mut ba = SMatrix::<f64, LQR_NX, 3>::zeros();
        aa.fixed_view_mut::<9, 9>(0, 0).copy_from(a);
        ba.fixed_view_mut::<9, 3>(0, 0).copy_from(b);
        for (i, &row) in INT_ROWS.iter().enumerate() {
            aa[(9 + i, row)] = 1.0;
        }
        let (ad, bd) = c2d(&aa, &ba, params.dt);
        let mut q = SMatrix::<f64, LQR_NX, LQR_NX>::zeros();
        for i in 0..9 {
            q[(i, i)] = params.q_diag[i];
        }
        for i in 0..3 {
            q[(9 + i, 9 + i)] = params.q_int[i];
        }
        let r = SMatrix::<f64, 3, 3>::from_diagonal(&SVector::<f64, 3>::from(params.r_diag));
        let k = dlqr(&ad, &bd, &q, &r)?;
        let ctrl = LqrController {
            params: params.clone(),
            k,
            u0: *u0,
            ad,
            bd,
            xi: SVector::zeros(),
        };
        let rho = ctrl.closed_loop_spectral_radius();
        if rho.is_nan() || rho >= 1.0 {
            return Err(NanoauvError::NoConvergence {
                what: format!("lqr design (closed-loop spectral radius {rho})"),
                iterations: 0,
            });
        }
        Ok(ctrl)
    }

    /// Thrust command `[port, starboard, vertical]` [N] for the state `x` and references
    /// `u_d` [m/s], `theta_d` [rad], `psi_d` [rad]; advances the integrators by `dt` unless a
    /// thruster saturates (anti-windup). Non-finite input returns zero thrust.
    pub fn command(
        &mut self,
        x: &SVector<f64, 9>,
        u_d: f64,
        theta_d: f64,
        psi_d: f64,
        dt: f64,
    ) -> [f64; 3] {
        self.command_with_yaw_rate(x, u_d, theta_d, psi_d, 0.0, dt)
    }

    /// As [`Self::command`], with a yaw-rate reference `r_d` [rad/s] (feed-forward of the path
    /// curvature, r_d = U kappa): the state error uses `r - r_d`, so the regulator does not
    /// resist a planned turn.
    pub fn command_with_yaw_rate(
        &mut self,
        x: &SVector<f64, 9>,
        u_d: f64,
        theta_d: f64,
        psi_d: f64,
        r_d: f64,
        dt: f64,
    ) -> [f64; 3] {
        if !(x.iter().all(|v| v.is_finite())
            && r_d.is_finite()
            && u_d.is_finite()
            && theta_d.is_finite()
            && psi_d.is_finite())
        {
            return [0.0; 3];
        }
        let e = SVector::<f64, 3>::new(x[0] - u_d, x[7] - theta_d, wrap_pi(x[8] - psi_d));
        let mut z = SVector::<f64, LQR_NX>::zeros();
        for i in 0..9 {
            z[i] = x[i];
        }
        z[0] = e[0];
        z[5] = x[5] - r_d;
        z[7] = e[1];
        z[8] = e[2];
        for i in 0..3 {
            z[9 + i] = self.xi[i];
        }
        let u = self.u0 - self.k * z;
        let mut out = [0.0; 3];
        let mut saturated = false;
        for i in 0..3 {
            let m = self.params.max_thrust_n[i];
            out[i] = u[i].clamp(-m, m);
            saturated |= u[i].abs() > m;
        }
        if !saturated && dt.is_finite() && dt > 0.0 {
            self.xi += e * dt;
        }
        out
    }

    /// Reset the integrators.
    pub fn reset(&mut self) {
        self.xi = SVector::zeros();
    }

    /// Gain `K` (3 x 12; columns `[u, v, w, p, q, r, phi, theta, psi, xi_u, xi_theta, xi_psi]`).
    pub fn gain(&self) -> &SMatrix<f64, 3, LQR_NX> {
        &self.k
    }
    /// Feed-forward thrust at the linearisation point.
    pub fn u0(&self) -> &SVector<f64, 3> {
        &self.u0
    }
    /// Integrator states.
    pub fn integrators(&self) -> &SVector<f64, 3> {
        &self.xi
    }
    /// Discretised augmented design model `(A_d, B_d)`.
    pub fn discrete_model(&self) -> (&SMatrix<f64, LQR_NX, LQR_NX>, &SMatrix<f64, LQR_NX, 3>) {
        (&self.ad, &self.bd)
    }
    /// Spectral radius of `A_d - B_d K` (< 1 for a stabilising design).
    pub fn closed_loop_spectral_radius(&self) -> f64 {
        spectral_radius(&(self.ad - self.bd * self.k))
    }
    /// Parameters.
    pub fn params(&self) -> &LqrParams {
        &self.params
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Made-up AUV-like model (0.5 m x 0.1 m torpedo, roughly the numbers of
    /// docs/models.md §2.2 "Mass, inertia and added mass"): diagonal mass incl. added mass,
    /// linear damping, surge-sway/heave and Munk-type couplings,
    /// roll/pitch restoring from z_g, thrusters: horizontal pair at y = +-0.05 m, vertical at
    /// x = -0.2 m. `dist` is an extra constant generalised force (unknown to the design).
    fn model(x: &SVector<f64, 9>, u: &SVector<f64, 3>, dist: &[f64; 6]) -> SVector<f64, 9> {
        let m = [2.85, 5.09, 5.09, 0.0027, 0.059, 0.059];
        let t = [2.0, 1.0, 1.0, 0.5, 1.0, 1.0];
        let wzg = 2.686 * 9.81 * 0.01;
        let (uu, v, w, p, q, r) = (x[0], x[1], x[2], x[3], x[4], x[5]);
        let (phi, th) = (x[6], x[7]);
        let tau = [
            u[0] + u[1],
            0.0,
            u[2],
            0.0,
            0.2 * u[2],
            0.05 * u[0] - 0.05 * u[1],
        ];
        let cor = [
            m[1] * v * r - m[2] * w * q,
            -m[0] * uu * r,
            m[0] * uu * q,
            0.0,
            -(m[2] - m[0]) * uu * w * 0.1,
            -(m[0] - m[1]) * uu * v * 0.1,
        ];
        let g = [
            0.0,
            0.0,
            0.0,
            wzg * phi.sin() * th.cos(),
            wzg * th.sin(),
            0.0,
        ];
        let mut dx = SVector::<f64, 9>::zeros();
        let nu = [uu, v, w, p, q, r];
        for i in 0..6 {
            dx[i] = (tau[i] + dist[i] + cor[i] - m[i] / t[i] * nu[i] - g[i]) / m[i];
        }
        let (sp, cp) = phi.sin_cos();
        let (tt, ct) = (th.tan(), th.cos());
        dx[6] = p + (q * sp + r * cp) * tt;
        dx[7] = q * cp - r * sp;
        dx[8] = (q * sp + r * cp) / ct;
        dx
    }

    fn design() -> (LqrController, SVector<f64, 9>, SVector<f64, 3>) {
        let mut x0 = SVector::<f64, 9>::zeros();
        x0[0] = 0.5;
        let f_each = 2.85 / 2.0 * 0.5 / 2.0;
        let u0 = SVector::<f64, 3>::new(f_each, f_each, 0.0);
        let c = LqrController::design(
            &LqrParams::default(),
            |x, u| model(x, u, &[0.0; 6]),
            &x0,
            &u0,
        )
        .unwrap();
        (c, x0, u0)
    }

    fn rk4(x: &SVector<f64, 9>, u: &SVector<f64, 3>, d: &[f64; 6], dt: f64) -> SVector<f64, 9> {
        let k1 = model(x, u, d);
        let k2 = model(&(x + k1 * (dt / 2.0)), u, d);
        let k3 = model(&(x + k2 * (dt / 2.0)), u, d);
        let k4 = model(&(x + k3 * dt), u, d);
        x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
    }

    #[test]
    fn design_is_stable() {
        let (c, _, _) = design();
        let rho = c.closed_loop_spectral_radius();
        assert!(rho < 1.0 && rho > 0.9, "rho {rho}");
        let (ad, bd) = c.discrete_model();
        let acl = ad - bd * c.gain();
        let rho_eig = acl
            .complex_eigenvalues()
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max);
        assert!(
            (rho - rho_eig).abs() < 1e-6 && rho_eig < 1.0,
            "{rho} vs {rho_eig}"
        );
    }

    /// Steps in surge, pitch and yaw under a constant disturbance: zero steady-state error.
    #[test]
    fn tracks_steps_under_disturbance() {
        let (mut c, x0, _) = design();
        let dt = 0.01;
        let dist = [0.15, 0.05, 0.05, 0.0, 0.01, 0.005];
        let mut x = x0;
        let (ud, thd, psd) = (0.6, 0.15, 3.0);
        let mut max_psi_over: f64 = 0.0;
        let mut max_th_over: f64 = 0.0;
        for k in 0..(150.0 / dt) as usize {
            let cmd = c.command(&x, ud, thd, psd, dt);
            let u = SVector::<f64, 3>::from(cmd);
            x = rk4(&x, &u, &dist, dt);
            if k > 100 {
                max_psi_over = max_psi_over.max(wrap_pi(x[8] - psd));
                max_th_over = max_th_over.max(x[7] - thd);
            }
        }
        eprintln!("lqr steps: errors u {:.2e} theta {:.2e} psi {:.2e}, overshoot yaw {:.3} rad pitch {:.4} rad, rho {:.5}", x[0]-ud, x[7]-thd, wrap_pi(x[8]-psd), max_psi_over, max_th_over, c.closed_loop_spectral_radius());
        assert!((x[0] - ud).abs() < 1e-4, "u {}", x[0]);
        assert!((x[7] - thd).abs() < 1e-4, "theta {}", x[7]);
        assert!(wrap_pi(x[8] - psd).abs() < 1e-4, "psi {}", x[8]);
        // Well damped: overshoot below 15 % of the step.
        assert!(max_psi_over < 0.15 * psd, "yaw overshoot {max_psi_over}");
        assert!(max_th_over < 0.15 * thd, "pitch overshoot {max_th_over}");
        // Heading step across +-pi takes the short way (wrapped error).
        let before = x[8];
        for _ in 0..(60.0 / dt) as usize {
            let cmd = c.command(&x, ud, thd, -3.0, dt);
            x = rk4(&x, &SVector::<f64, 3>::from(cmd), &dist, dt);
        }
        assert!(
            wrap_pi(x[8] + 3.0).abs() < 1e-3,
            "psi {} from {before}",
            x[8]
        );
        assert!(x[8] > 3.0, "took the long way: {}", x[8]);
    }

    #[test]
    fn anti_windup_and_saturation() {
        let (mut c, x0, _) = design();
        // Huge surge demand: thrust saturates, integrators must stay frozen.
        let cmd = c.command(&x0, 5.0, 0.0, 0.0, 0.01);
        let lim = c.params.max_thrust_n;
        assert!(cmd.iter().zip(lim).all(|(v, m)| v.abs() <= m));
        assert!(cmd[0] == lim[0] || cmd[1] == lim[1]);
        assert_eq!(c.integrators(), &SVector::<f64, 3>::zeros());
        let _ = c.command(&x0, 0.51, 0.0, 0.0, 0.01);
        assert!(c.integrators()[0] != 0.0);
        c.reset();
        assert_eq!(c.integrators(), &SVector::<f64, 3>::zeros());
        let mut bad = x0;
        bad[3] = f64::NAN;
        assert_eq!(c.command(&bad, 0.5, 0.0, 0.0, 0.01), [0.0; 3]);
    }

    #[test]
    fn params_validate_and_serde() {
        let p = LqrParams {
            r_diag: [1.0, 0.0, 1.0],
            ..Default::default()
        };
        let err = p.validate("lqr").unwrap_err().to_string();
        assert!(err.contains("lqr.r_diag[1]"), "{err}");
        let s = serde_json::to_string(&LqrParams::default()).unwrap();
        assert_eq!(
            serde_json::from_str::<LqrParams>(&s).unwrap(),
            LqrParams::default()
        );
        assert!(serde_json::from_str::<LqrParams>("{\"dtt\": 1}").is_err());
    }
}
