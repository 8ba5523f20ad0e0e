//! Water current as a first-order Gauss-Markov process in NED (paper
//! `eq:water_current_simulation`, Fossen 2011 ch. 8.1; docs/models.md §3.1 "Water current"):
//! `v_c_dot = -mu v_c + w`, per axis, saturated at `+-limit`.
//!
//! # Interpretation of "std of w"
//! The paper gives "standard deviations of w" `[0.05, 0.05, 0.01] m/s` without a sampling time.
//! We read `sigma` as the square root of the **continuous-time white-noise PSD**,
//! `E[w(t) w(s)] = sigma^2 delta(t - s)` (units m/s^1.5), so the result is independent of the
//! simulation step. The exact discretisation over `dt` is
//! `v_{k+1} = e^{-mu dt} v_k + sqrt(sigma^2 / (2 mu) (1 - e^{-2 mu dt})) n_k`, `n_k ~ N(0, 1)`,
//! with the stationary standard deviation `sigma / sqrt(2 mu)` = [0.079, 0.079, 0.016] m/s for the
//! defaults (limits [0.2, 0.2, 0.05] m/s are then about 2.5 and 3.2 sigma). After each step the
//! velocity is clamped to `+-limit` per axis.
//!
//! # Derivative
//! A white-noise driven process has no derivative. [`WaterCurrent::derivative_n`] returns the
//! deterministic drift `-mu v_c` (the conditional mean rate), which the vehicle dynamics use for the
//! added-mass and Froude-Krylov terms within a step; the noise increments enter as velocity steps
//! of the water between steps. [`WaterCurrent::increment_rate_n`] gives the realised slope of the
//! last step, `(v_k - v_{k-1}) / dt`, for callers preferring the piecewise-linear interpretation.

use crate::error::{check_nonnegative, check_positive, Result};
use crate::math::Vec3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// Gauss-Markov current parameters (paper `eq:water_current_simulation`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct CurrentParams {
    /// Inverse correlation time mu, 1/s.
    #[schemars(extend("x-unit" = "1/s"), transform = crate::error::schema_positive)]
    pub mu: f64,
    /// sqrt of the white-noise PSD per NED axis, m/s^1.5 (see module docs).
    #[schemars(extend("x-unit" = "m/s^1.5"), transform = crate::error::schema_nonnegative)]
    pub sigma: [f64; 3],
    /// Saturation per NED axis, m/s.
    #[schemars(extend("x-unit" = "m/s"), transform = crate::error::schema_nonnegative)]
    pub limit: [f64; 3],
    /// false: zero current, no random draws.
    pub enabled: bool,
    /// Draw the initial current from the stationary distribution (then clamp); false = start at
    /// `initial_n`.
    pub start_stationary: bool,
    /// Initial current when `start_stationary` is false, m/s (clamped to the limits).
    #[schemars(extend("x-unit" = "m/s"), inner(range(min = -1e3, max = 1e3)))]
    pub initial_n: [f64; 3],
}

impl Default for CurrentParams {
    fn default() -> Self {
        Self {
            mu: 0.2,
            sigma: [0.05, 0.05, 0.01],
            limit: [0.2, 0.2, 0.05],
            enabled: true,
            start_stationary: true,
            initial_n: [0.0; 3],
        }
    }
}

impl CurrentParams {
    /// Validate; errors name `{prefix}.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_positive(&format!("{prefix}.mu"), self.mu)?;
        for i in 0..3 {
            check_nonnegative(&format!("{prefix}.sigma[{i}]"), self.sigma[i])?;
            check_nonnegative(&format!("{prefix}.limit[{i}]"), self.limit[i])?;
            crate::error::check_range(
                &format!("{prefix}.initial_n[{i}]"),
                self.initial_n[i],
                -1e3,
                1e3,
            )?;
        }
        Ok(())
    }

    /// Stationary standard deviation `sigma / sqrt(2 mu)` per axis (without saturation), m/s.
    pub fn stationary_std(&self) -> [f64; 3] {
        let f = 1.0 / (2.0 * self.mu).sqrt();
        [self.sigma[0] * f, self.sigma[1] * f, self.sigma[2] * f]
    }
}

/// Gauss-Markov water current in NED; owns its RNG.
#[derive(Debug, Clone)]
pub struct WaterCurrent {
    mu: f64,
    sigma: Vec3,
    limit: Vec3,
    enabled: bool,
    v: Vec3,
    last_rate: Vec3,
    /// Discretisation cache: the last dt, `phi = exp(-mu dt)` and the driving-noise scale
    /// `sqrt((1 - phi^2) / (2 mu))` for it.
    cached_dt: f64,
    phi: f64,
    q: f64,
    rng: ChaCha8Rng,
}

impl WaterCurrent {
    /// New current. Parameters are used as given; call [`CurrentParams::validate`] first (invalid
    /// `mu` is treated as disabling the process rather than panicking).
    pub fn new(p: &CurrentParams, mut rng: ChaCha8Rng) -> Self {
        let enabled = p.enabled && p.mu.is_finite() && p.mu > 0.0;
        let sigma = Vec3::new(p.sigma[0], p.sigma[1], p.sigma[2]).map(|s| {
            if s.is_finite() {
                s.abs()
            } else {
                0.0
            }
        });
        let limit = Vec3::new(p.limit[0], p.limit[1], p.limit[2]).map(|l| {
            if l.is_nan() {
                0.0
            } else {
                l.abs()
            }
        });
        let mut v = Vec3::zeros();
        if enabled {
            if p.start_stationary {
                let f = 1.0 / (2.0 * p.mu).sqrt();
                for i in 0..3 {
                    let n: f64 = rng.sample(StandardNormal);
                    v[i] = sigma[i] * f * n;
                }
            } else {
                v = Vec3::new(p.initial_n[0], p.initial_n[1], p.initial_n[2]);
            }
            for i in 0..3 {
                v[i] = v[i].clamp(-limit[i], limit[i]);
            }
        }
        Self {
            mu: p.mu,
            sigma,
            limit,
            enabled,
            v,
            last_rate: Vec3::zeros(),
            cached_dt: f64::NAN,
            phi: 0.0,
            q: 0.0,
            rng,
        }
    }

    /// Advance by `dt` (exact discretisation, then saturation). Disabled or `dt <= 0`: no-op.
    pub fn step(&mut self, dt: f64) {
        if !self.enabled || !dt.is_finite() || dt <= 0.0 {
            return;
        }
        if dt != self.cached_dt {
            let phi = (-self.mu * dt).exp();
            self.phi = phi;
            self.q = ((1.0 - phi * phi) / (2.0 * self.mu)).sqrt();
            self.cached_dt = dt;
        }
        let (phi, q) = (self.phi, self.q);
        let old = self.v;
        for i in 0..3 {
            let n: f64 = self.rng.sample(StandardNormal);
            self.v[i] =
                (phi * self.v[i] + self.sigma[i] * q * n).clamp(-self.limit[i], self.limit[i]);
        }
        self.last_rate = (self.v - old) / dt;
    }

    /// Current velocity in NED, m/s.
    pub fn velocity_n(&self) -> Vec3 {
        self.v
    }

    /// Drift `-mu v_c` (conditional mean of `v_c_dot`), m/s^2; zero when disabled.
    pub fn derivative_n(&self) -> Vec3 {
        if self.enabled {
            -self.mu * self.v
        } else {
            Vec3::zeros()
        }
    }

    /// Realised slope of the last step `(v_k - v_{k-1}) / dt`, m/s^2 (zero before the first step).
    pub fn increment_rate_n(&self) -> Vec3 {
        self.last_rate
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn stationary_std_matches_psd_interpretation() {
        let p = CurrentParams {
            limit: [1e3; 3],
            ..CurrentParams::default()
        };
        let want = p.stationary_std();
        assert!((want[0] - 0.05 / 0.4f64.sqrt()).abs() < 1e-15);
        for dt in [0.1, 0.5] {
            let mut c = WaterCurrent::new(&p, ChaCha8Rng::seed_from_u64(11));
            let n = (40000.0 / dt) as usize;
            let mut s2 = Vec3::zeros();
            for _ in 0..n {
                c.step(dt);
                let v = c.velocity_n();
                s2 += v.component_mul(&v);
            }
            for i in 0..3 {
                let std = (s2[i] / n as f64).sqrt();
                assert!(
                    (std / want[i] - 1.0).abs() < 0.1,
                    "dt {dt} axis {i}: {std} vs {}",
                    want[i]
                );
            }
        }
    }

    #[test]
    fn saturation_holds() {
        let p = CurrentParams::default();
        let mut c = WaterCurrent::new(&p, ChaCha8Rng::seed_from_u64(5));
        let mut hit = false;
        for _ in 0..200_000 {
            c.step(0.1);
            let v = c.velocity_n();
            for i in 0..3 {
                assert!(v[i].abs() <= p.limit[i]);
                hit |= v[i].abs() == p.limit[i];
            }
        }
        assert!(hit, "limits never reached; test not meaningful");
    }

    #[test]
    fn disabled_is_zero_and_draws_nothing() {
        let p = CurrentParams {
            enabled: false,
            ..CurrentParams::default()
        };
        let mut c = WaterCurrent::new(&p, ChaCha8Rng::seed_from_u64(5));
        for _ in 0..100 {
            c.step(0.1);
            assert_eq!(c.velocity_n(), Vec3::zeros());
            assert_eq!(c.derivative_n(), Vec3::zeros());
        }
        assert_eq!(c.rng.get_word_pos(), 0);
    }

    #[test]
    fn reproducible_and_correlated() {
        let p = CurrentParams {
            start_stationary: false,
            ..CurrentParams::default()
        };
        let mut a = WaterCurrent::new(&p, ChaCha8Rng::seed_from_u64(9));
        let mut b = WaterCurrent::new(&p, ChaCha8Rng::seed_from_u64(9));
        assert_eq!(a.velocity_n(), Vec3::zeros());
        for _ in 0..100 {
            a.step(0.01);
            b.step(0.01);
        }
        assert_eq!(a.velocity_n(), b.velocity_n());
        assert!(a.velocity_n().norm() > 0.0);
        assert!((a.derivative_n() + 0.2 * a.velocity_n()).norm() < 1e-15);
        assert!(CurrentParams { mu: 0.0, ..p }
            .validate("c")
            .unwrap_err()
            .to_string()
            .contains("c.mu"));
    }
}
