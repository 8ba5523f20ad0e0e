//! Adaptive line-of-sight (ALOS) guidance with sideslip / angle-of-attack adaptation
//! (Fossen, Pettersen, Galeazzi 2015, "Line-of-sight path following for Dubins paths with
//! adaptive sideslip compensation of drift forces", IEEE TCST 23(2); the paper's heading law
//! `eq:LOS_yaw`; docs/models.md §5.2 "Line-of-sight guidance").
//!
//! Horizontal channel (cross-track `y_e`, `+` = vehicle to the RIGHT of the path):
//!   `psi_d = gamma_p - beta_hat - atan(y_e / Delta_h)`,
//!   `beta_hat_dot = gamma_h U Delta_h y_e / sqrt(Delta_h^2 + (y_e + Delta_h beta_hat)^2)`,
//! where `beta` is the crab (sideslip) angle, course = psi + beta, so that
//! `y_e_dot = U sin(psi - gamma_p + beta)`. The paper's `eq:LOS_yaw` writes
//! `psi_d = gamma_p + atan(-h_e/Delta) - beta_est`, identical to FPG 2015 with this sign of `h_e`
//! (no sign slip in the heading law); with cross-track measured positive to PORT the signs of
//! both the atan term and the adaptation would flip.
//!
//! Vertical channel (vertical error `z_e`, `+` = vehicle DEEPER than the reference; flight-path
//! angle `gamma_v`, `+` = climbing; pitch `theta`, `+` = nose up; angle of attack
//! `alpha = atan(w/u)`, climb angle = theta - alpha): with `e = -z_e` (height above the
//! reference) we have `e_dot = U sin(theta - alpha - gamma_v)`, which is the horizontal problem
//! with `psi -> theta`, `beta -> -alpha`, `y_e -> -z_e`, giving
//!   `theta_d = gamma_v + alpha_hat + atan(z_e / Delta_v)`,
//!   `alpha_hat_dot = gamma_v_gain U Delta_v z_e / sqrt(Delta_v^2 + (z_e + Delta_v alpha_hat)^2)`.
//!
//! Two readings of `beta_est` (switch [`AlosParams::sideslip`]):
//! * [`SideslipMode::Filter`] (the paper profile): `beta_est = atan2(v, u)` and
//!   `alpha_est = atan2(w, u)` from the body velocity of the navigation solution that feeds the
//!   controller (the filter in closed loop, the truth in open loop). The paper's text after
//!   `eq:LOS_yaw` defines `beta = atan(v/u)` and makes "smooth and accurate estimation of the
//!   velocities v and u" a task of the navigation filter, so filter velocity errors reach the
//!   heading reference directly. No adaptation runs in this mode.
//! * [`SideslipMode::Adaptive`] (the extended profile): the adaptive integral laws above (the
//!   paper also names FPG 2015's "adaptive sideslip compensation"); the estimate integrates the
//!   cross-track error and does not see the filter's velocity.
//!
//! The adaptive estimates are integrated by explicit Euler and projected (clamped) to
//! `[-beta_max, beta_max]` / `[-alpha_max, alpha_max]` (parameter projection, Ioannou & Sun),
//! which keeps them bounded under persistent errors; `theta_d` is clamped to `+-max_pitch`.

use crate::error::{check_positive, check_range, Result};

/// Where the sideslip (and angle-of-attack) compensation of the LOS law comes from.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    serde::Serialize,
    serde::Deserialize,
    schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum SideslipMode {
    /// `beta_est = atan2(v, u)`, `alpha_est = atan2(w, u)` from the navigation solution's body
    /// velocity (paper text after `eq:LOS_yaw`; the paper profile).
    #[default]
    Filter,
    /// Adaptive integral estimates of Fossen, Pettersen, Galeazzi 2015 (the extended profile).
    Adaptive,
}

/// ALOS parameters (defaults: our choice, see field docs; the paper gives no values).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct AlosParams {
    /// Horizontal lookahead distance Delta_h [m] (default 2 m = 4 vehicle lengths).
    #[schemars(extend("x-unit" = "m"), transform = crate::error::schema_positive)]
    pub lookahead_h_m: f64,
    /// Vertical lookahead distance Delta_v [m] (default 3 m).
    #[schemars(extend("x-unit" = "m"), transform = crate::error::schema_positive)]
    pub lookahead_v_m: f64,
    /// Source of `beta_est` / `alpha_est` (default `"filter"`, the paper profile; `"adaptive"`
    /// in the extended profile).
    pub sideslip: SideslipMode,
    /// Sideslip adaptation gain gamma_h [1/m^2] of the adaptive mode (default 0.05: the
    /// linearised error dynamics `y'' + (U/Delta) y' + gamma U^2 y = 0` then have damping
    /// `1/(2 Delta sqrt(gamma)) = 1.12`).
    #[schemars(extend("x-unit" = "1/m^2"), range(min = 0.0, max = 1e3))]
    pub gamma_h: f64,
    /// Angle-of-attack adaptation gain gamma_v [1/m^2] of the adaptive mode (default 0.02).
    #[schemars(extend("x-unit" = "1/m^2"), range(min = 0.0, max = 1e3))]
    pub gamma_v: f64,
    /// Switch for both adaptive laws in the adaptive mode (false: plain LOS, estimates stay 0).
    pub enabled_adaptation: bool,
    /// Projection bound of beta_hat [rad] (default 0.6 rad ~ 34 deg; a 0.2 m/s cross current at
    /// 0.5 m/s needs asin(0.4) = 0.41 rad).
    #[schemars(extend("x-unit" = "rad"), range(min = 0.0, max = 1.5))]
    pub beta_max_rad: f64,
    /// Projection bound of alpha_hat [rad] (default 0.3 rad).
    #[schemars(extend("x-unit" = "rad"), range(min = 0.0, max = 1.5))]
    pub alpha_max_rad: f64,
    /// Bound of the commanded pitch |theta_d| [rad] (default 0.5 rad ~ 29 deg).
    #[schemars(extend("x-unit" = "rad"), range(min = 0.0, max = 1.5))]
    pub max_pitch_rad: f64,
}

impl Default for AlosParams {
    fn default() -> Self {
        AlosParams {
            lookahead_h_m: 2.0,
            lookahead_v_m: 3.0,
            sideslip: SideslipMode::Filter,
            gamma_h: 0.05,
            gamma_v: 0.02,
            enabled_adaptation: true,
            beta_max_rad: 0.6,
            alpha_max_rad: 0.3,
            max_pitch_rad: 0.5,
        }
    }
}

impl AlosParams {
    /// Validate; errors name `{prefix}.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_positive(&format!("{prefix}.lookahead_h_m"), self.lookahead_h_m)?;
        check_positive(&format!("{prefix}.lookahead_v_m"), self.lookahead_v_m)?;
        check_range(&format!("{prefix}.gamma_h"), self.gamma_h, 0.0, 1e3)?;
        check_range(&format!("{prefix}.gamma_v"), self.gamma_v, 0.0, 1e3)?;
        check_range(
            &format!("{prefix}.beta_max_rad"),
            self.beta_max_rad,
            0.0,
            1.5,
        )?;
        check_range(
            &format!("{prefix}.alpha_max_rad"),
            self.alpha_max_rad,
            0.0,
            1.5,
        )?;
        check_range(
            &format!("{prefix}.max_pitch_rad"),
            self.max_pitch_rad,
            0.0,
            1.5,
        )?;
        Ok(())
    }
}

/// ALOS guidance state (adaptive estimates).
#[derive(Debug, Clone, PartialEq)]
pub struct AlosGuidance {
    params: AlosParams,
    beta_hat: f64,
    alpha_hat: f64,
}

impl AlosGuidance {
    /// New guidance law with zero estimates.
    pub fn new(params: &AlosParams) -> Result<Self> {
        params.validate("alos")?;
        Ok(AlosGuidance {
            params: params.clone(),
            beta_hat: 0.0,
            alpha_hat: 0.0,
        })
    }

    /// Parameters.
    pub fn params(&self) -> &AlosParams {
        &self.params
    }
    /// Current sideslip estimate beta_hat [rad].
    pub fn beta_hat(&self) -> f64 {
        self.beta_hat
    }
    /// Current angle-of-attack estimate alpha_hat [rad].
    pub fn alpha_hat(&self) -> f64 {
        self.alpha_hat
    }
    /// Reset both estimates to zero.
    pub fn reset(&mut self) {
        self.beta_hat = 0.0;
        self.alpha_hat = 0.0;
    }

    /// Desired heading psi_d [rad, wrapped to [-pi, pi)] (`eq:LOS_yaw`) from the path angle
    /// gamma_p [rad], the cross-track error y_e [m] (`+` = right of path), the speed U [m/s]
    /// used in the adaptation, the navigation solution's sideslip `atan2(v, u)` [rad] (used in
    /// [`SideslipMode::Filter`]) and the step dt [s]; in the adaptive mode it then advances
    /// beta_hat by one Euler step.
    pub fn heading(
        &mut self,
        path_angle: f64,
        cross_track: f64,
        speed: f64,
        beta_nav: f64,
        dt: f64,
    ) -> f64 {
        let d = self.params.lookahead_h_m;
        let y = cross_track;
        if self.params.sideslip == SideslipMode::Filter {
            return crate::math::wrap_pi(path_angle - beta_nav - (y / d).atan());
        }
        let psi_d = crate::math::wrap_pi(path_angle - self.beta_hat - (y / d).atan());
        if self.params.enabled_adaptation && dt > 0.0 && y.is_finite() && speed.is_finite() {
            let den = (d * d + (y + d * self.beta_hat).powi(2)).sqrt();
            let rate = self.params.gamma_h * speed * d * y / den;
            let b = self.params.beta_max_rad;
            self.beta_hat = (self.beta_hat + dt * rate).clamp(-b, b);
        }
        psi_d
    }

    /// Desired pitch theta_d [rad, + = nose up, clamped to +-max_pitch] from the flight-path
    /// angle gamma_v [rad, + = climbing], the vertical error z_e [m, + = vehicle deeper than the
    /// reference], the speed U [m/s], the navigation solution's angle of attack `atan2(w, u)`
    /// [rad] (used in [`SideslipMode::Filter`]) and dt [s]; in the adaptive mode it then
    /// advances alpha_hat by one Euler step.
    pub fn pitch(
        &mut self,
        path_pitch: f64,
        vertical_error: f64,
        speed: f64,
        alpha_nav: f64,
        dt: f64,
    ) -> f64 {
        let d = self.params.lookahead_v_m;
        let z = vertical_error;
        let m = self.params.max_pitch_rad;
        if self.params.sideslip == SideslipMode::Filter {
            return (path_pitch + alpha_nav + (z / d).atan()).clamp(-m, m);
        }
        let theta_d = (path_pitch + self.alpha_hat + (z / d).atan()).clamp(-m, m);
        if self.params.enabled_adaptation && dt > 0.0 && z.is_finite() && speed.is_finite() {
            let den = (d * d + (z + d * self.alpha_hat).powi(2)).sqrt();
            let rate = self.params.gamma_v * speed * d * z / den;
            let a = self.params.alpha_max_rad;
            self.alpha_hat = (self.alpha_hat + dt * rate).clamp(-a, a);
        }
        theta_d
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::wrap_pi;

    fn adaptive() -> AlosParams {
        AlosParams {
            sideslip: SideslipMode::Adaptive,
            ..Default::default()
        }
    }

    #[test]
    fn filter_mode_subtracts_the_navigation_sideslip() {
        // eq:LOS_yaw with beta_est = atan2(v, u): perturbing v by dv changes psi_d by
        // -(atan2(v + dv, u) - atan2(v, u)), and nothing is integrated.
        let mut g = AlosGuidance::new(&AlosParams::default()).unwrap();
        assert_eq!(g.params().sideslip, SideslipMode::Filter);
        let (u, v, dv) = (0.5f64, 0.05f64, 0.02f64);
        let base = g.heading(0.3, 1.0, u, v.atan2(u), 0.01);
        let pert = g.heading(0.3, 1.0, u, (v + dv).atan2(u), 0.01);
        let expected = -((v + dv).atan2(u) - v.atan2(u));
        assert!((wrap_pi(pert - base) - expected).abs() < 1e-15);
        assert!((base - (0.3 - v.atan2(u) - (1.0f64 / 2.0).atan())).abs() < 1e-15);
        // The vertical channel adds the angle of attack atan2(w, u).
        let th = g.pitch(0.0, 0.0, u, 0.1, 0.01);
        assert!((th - 0.1).abs() < 1e-15);
        assert_eq!(g.beta_hat(), 0.0);
        assert_eq!(g.alpha_hat(), 0.0);
    }

    /// Kinematic unicycle in NED with constant crab angle beta (course = psi + beta) and a
    /// first-order heading lag. Tracks the north-going line e = 0; returns (|y_e| max over the
    /// last 100 s, final beta_hat).
    fn run_line(beta: f64, adapt: bool) -> (f64, f64) {
        let p = AlosParams {
            enabled_adaptation: adapt,
            ..adaptive()
        };
        let mut g = AlosGuidance::new(&p).unwrap();
        let (u, dt, tau) = (0.5, 0.01, 1.0);
        let (mut n, mut e, mut psi) = (0.0f64, 4.0f64, 0.3f64);
        let mut tail_max: f64 = 0.0;
        let t_end = 400.0;
        let steps = (t_end / dt) as usize;
        for k in 0..steps {
            let y_e = e; // path north-going through origin: right of path = east
            let psi_d = g.heading(0.0, y_e, u, 0.0, dt);
            psi += dt * wrap_pi(psi_d - psi) / tau;
            n += dt * u * (psi + beta).cos();
            e += dt * u * (psi + beta).sin();
            if k as f64 * dt > t_end - 100.0 {
                tail_max = tail_max.max(e.abs());
            }
        }
        let _ = n;
        (tail_max, g.beta_hat())
    }

    #[test]
    fn straight_line_converges_with_sideslip() {
        let beta = 0.3;
        let (err, bh) = run_line(beta, true);
        eprintln!("alos line: tail |y_e| {err:.3e}, beta_hat {bh:.6}");
        assert!(err < 1e-3, "cross-track {err}");
        assert!((bh - beta).abs() < 1e-3, "beta_hat {bh}");
        // Without adaptation a steady offset remains (y = Delta tan(beta) ~ 0.93 m).
        let (err0, bh0) = run_line(beta, false);
        assert_eq!(bh0, 0.0);
        assert!(err0 > 0.5, "plain LOS offset {err0}");
    }

    #[test]
    fn circle_arc_within_bound() {
        // Circle of radius 10 m around the origin, clockwise seen from above (starboard turn),
        // vehicle with constant crab angle.
        let g_p = adaptive();
        let mut g = AlosGuidance::new(&g_p).unwrap();
        let (u, dt, tau, rad, beta) = (0.5, 0.01, 1.0, 10.0, 0.2);
        let (mut n, mut e, mut psi) = (-13.0f64, 0.0f64, 0.0f64);
        let mut tail_max: f64 = 0.0;
        let t_end = 600.0;
        for k in 0..(t_end / dt) as usize {
            // Closest point on the circle; path tangent for a starboard (clockwise) circle.
            let ang = e.atan2(n);
            let r = (n * n + e * e).sqrt();
            let gamma_p = ang + std::f64::consts::FRAC_PI_2;
            // Right of a clockwise path = inside the circle.
            let y_e = rad - r;
            let psi_d = g.heading(gamma_p, y_e, u, 0.0, dt);
            psi += dt * wrap_pi(psi_d - psi) / tau;
            n += dt * u * (psi + beta).cos();
            e += dt * u * (psi + beta).sin();
            if k as f64 * dt > t_end - 200.0 {
                tail_max = tail_max.max(y_e.abs());
            }
        }
        eprintln!(
            "alos circle: tail |y_e| max {tail_max:.3e} m, beta_hat {:.4}",
            g.beta_hat()
        );
        assert!(tail_max < 0.2, "circle cross-track {tail_max}");
        assert!(g.beta_hat().abs() <= g_p.beta_max_rad);
    }

    #[test]
    fn vertical_channel_converges_with_angle_of_attack() {
        // Vertical kinematics: depth_dot = -U sin(theta - alpha); reference depth 10 m level.
        let mut g = AlosGuidance::new(&adaptive()).unwrap();
        let (u, dt, tau, alpha) = (0.5, 0.01, 1.0, 0.1);
        let (mut d, mut theta) = (14.0f64, 0.0f64);
        for _ in 0..(500.0 / dt) as usize {
            let z_e = d - 10.0;
            let th_d = g.pitch(0.0, z_e, u, 0.0, dt);
            theta += dt * (th_d - theta) / tau;
            d += -dt * u * (theta - alpha).sin();
        }
        assert!((d - 10.0).abs() < 1e-3, "depth {d}");
        assert!(
            (g.alpha_hat() - alpha).abs() < 1e-3,
            "alpha_hat {}",
            g.alpha_hat()
        );
        // Climbing path: theta_d > 0 when on the path with zero alpha estimate.
        let mut g2 = AlosGuidance::new(&adaptive()).unwrap();
        assert!(g2.pitch(0.1, 0.0, 0.5, 0.0, 0.01) > 0.0);
        // Deeper than reference -> nose up.
        assert!(g2.pitch(0.0, 2.0, 0.5, 0.0, 0.01) > 0.0);
    }

    #[test]
    fn projection_bounds_and_validation() {
        let mut g = AlosGuidance::new(&adaptive()).unwrap();
        for _ in 0..100000 {
            g.heading(0.0, 50.0, 0.5, 0.0, 0.1);
            g.pitch(0.0, -50.0, 0.5, 0.0, 0.1);
        }
        assert_eq!(g.beta_hat(), 0.6);
        assert_eq!(g.alpha_hat(), -0.3);
        assert!(g.pitch(0.0, -50.0, 0.5, 0.0, 0.1) >= -0.5);
        let bad = AlosParams {
            lookahead_h_m: 0.0,
            ..Default::default()
        };
        let err = AlosGuidance::new(&bad).unwrap_err().to_string();
        assert!(err.contains("alos.lookahead_h_m"), "{err}");
        let s = serde_json::to_string(&AlosParams::default()).unwrap();
        let back: AlosParams = serde_json::from_str(&s).unwrap();
        assert_eq!(back, AlosParams::default());
        assert!(serde_json::from_str::<AlosParams>("{\"foo\": 1}").is_err());
    }
}
