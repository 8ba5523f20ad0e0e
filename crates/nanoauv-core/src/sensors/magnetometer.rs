//! Three-axis magnetometer (PNI RM3100) simulation (paper `eq:magnetometer_simulation`;
//! docs/models.md §4.3 "Magnetometer: PNI RM3100, 100 Hz"):
//! `m_meas = C_n^b m_n + z_N + z_B + z_K` (Farrell 2022 error model, tesla), then saturation and
//! quantisation. Soft/hard iron are assumed calibrated (paper), so there is no turn-on bias by
//! default.

use super::stochastic::{StochasticError, StochasticErrorParams, TurnOnBiasDistribution};
use crate::error::{check_positive, Result};
use crate::math::{c_b_n, Quat, Vec3};
use rand_chacha::ChaCha8Rng;

/// Magnetometer parameters (RM3100 defaults of docs/models.md §4.3 "Magnetometer: PNI RM3100,
/// 100 Hz", converted to tesla).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct MagnetometerParams {
    /// Output rate (Hz), default 100.
    #[schemars(extend("x-unit" = "Hz", "x-constraint" = "1 / `sim.dt` must be a whole multiple of it"), transform = crate::error::schema_positive)]
    pub rate_hz: f64,
    /// Error model (T). A partial object overrides the RM3100 values.
    #[serde(deserialize_with = "super::stochastic::de_rm3100")]
    #[schemars(extend("x-units" = {"u": "T", "resolution": "T"}))]
    pub error: StochasticErrorParams,
    /// How the turn-on bias (zero by default: iron calibrated) is drawn.
    pub turn_on_bias_distribution: TurnOnBiasDistribution,
}

impl Default for MagnetometerParams {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            error: StochasticErrorParams::rm3100(),
            turn_on_bias_distribution: TurnOnBiasDistribution::Uniform,
        }
    }
}

impl MagnetometerParams {
    /// Check every field; errors name the field as `{prefix}.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_positive(&format!("{prefix}.rate_hz"), self.rate_hz)?;
        self.error.validate(&format!("{prefix}.error"))
    }
}

/// Simulated magnetometer with a fixed NED field vector.
#[derive(Debug, Clone)]
pub struct Magnetometer {
    params: MagnetometerParams,
    field_n: Vec3,
    error: StochasticError,
}

impl Magnetometer {
    /// Build the magnetometer for the local field `field_n` [T, NED]. With `noise = false` it is
    /// ideal (output `C_n^b m_n` exactly, up to saturation) and draws no random numbers.
    pub fn new(p: &MagnetometerParams, field_n: Vec3, rng: ChaCha8Rng, noise: bool) -> Self {
        Self {
            params: p.clone(),
            field_n,
            error: StochasticError::new(&p.error, p.turn_on_bias_distribution, rng, noise),
        }
    }

    /// The parameters this sensor was built with.
    pub fn params(&self) -> &MagnetometerParams {
        &self.params
    }

    /// The NED field vector (T).
    pub fn field_n(&self) -> Vec3 {
        self.field_n
    }

    /// Current bias `b_on + z_B + z_K` (T).
    pub fn bias(&self) -> Vec3 {
        self.error.bias()
    }

    /// One sample over `dt` (s) at attitude `q` (q_b^n): `C_n^b m_n + errors` (T), with
    /// `C_n^b = c_b_n(q)^T`.
    pub fn measure(&mut self, q: &Quat, dt: f64) -> Vec3 {
        let m_b = c_b_n(q).transpose() * self.field_n;
        self.error.apply(&m_b, dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::quat_from_euler;
    use rand::SeedableRng;

    fn field() -> Vec3 {
        Vec3::new(17983.6e-9, -4755.4e-9, -32898.3e-9)
    }

    #[test]
    fn noise_free_equals_rotated_field_exactly() {
        let mut m = Magnetometer::new(
            &MagnetometerParams::default(),
            field(),
            ChaCha8Rng::seed_from_u64(1),
            false,
        );
        for e in [
            Vec3::zeros(),
            Vec3::new(0.3, -0.2, 2.5),
            Vec3::new(-1.0, 1.2, -3.0),
            Vec3::new(3.0, 0.0, 1.0),
        ] {
            let q = quat_from_euler(&e);
            let expected = c_b_n(&q).transpose() * field();
            assert_eq!(m.measure(&q, 0.01), expected);
            // And physically: rotating back gives the NED field.
            assert!((q * m.measure(&q, 0.01) - field()).norm() < 1e-18);
        }
    }

    #[test]
    fn noisy_output_has_white_noise_level_and_is_quantised() {
        let p = MagnetometerParams::default();
        let mut m = Magnetometer::new(&p, field(), ChaCha8Rng::seed_from_u64(4), true);
        let q = quat_from_euler(&Vec3::new(0.1, 0.2, 0.3));
        let truth = c_b_n(&q).transpose() * field();
        let dt = 0.01;
        let n = 20_000;
        let mut s1 = Vec3::zeros();
        let mut s2 = Vec3::zeros();
        for _ in 0..n {
            let y = m.measure(&q, dt);
            for i in 0..3 {
                let k = y[i] / p.error.resolution;
                assert!((k - k.round()).abs() < 1e-6);
            }
            let e = y - truth;
            s1 += e;
            s2 += e.component_mul(&e);
        }
        for i in 0..3 {
            let mean = s1[i] / n as f64;
            let std = (s2[i] / n as f64 - mean * mean).sqrt();
            let expected = p.error.n[i] / dt.sqrt();
            assert!(
                (std / expected - 1.0).abs() < 0.05,
                "axis {i}: {std} vs {expected}"
            );
        }
    }
}
