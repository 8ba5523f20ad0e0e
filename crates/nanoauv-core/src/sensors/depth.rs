//! Absolute pressure (depth) sensor, RBRoem P 500 dbar (paper
//! `eq:depth_sensor_simulation`; docs/models.md §4.4 "Depth: RBRoem P, 500 dbar, 2 Hz"):
//! `p = k_p d + p0 + w_press`, white `w_press` (accuracy 0.05 % FS, std 2500 Pa), then saturation
//! at `[0, full_scale]` and quantisation to `resolution` (0.005 % FS = 250 Pa).

use super::stochastic::saturate_quantise;
use crate::error::{check_nonnegative, check_positive, Result};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Depth sensor parameters (RBRoem P defaults; docs/models.md §4.4 "Depth: RBRoem P, 500 dbar,
/// 2 Hz").
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct DepthParams {
    /// Output rate (Hz), default 2.
    #[schemars(extend("x-unit" = "Hz", "x-constraint" = "1 / `sim.dt` must be a whole multiple of it"), transform = crate::error::schema_positive)]
    pub rate_hz: f64,
    /// Hydrostatic gain k_p (Pa/m), default 9806.38.
    #[schemars(extend("x-unit" = "Pa/m"), transform = crate::error::schema_positive)]
    pub k_p: f64,
    /// Atmospheric pressure p0 (Pa), default 101325.
    #[schemars(extend("x-unit" = "Pa"), transform = crate::error::schema_nonnegative)]
    pub p0: f64,
    /// Full-scale pressure (Pa), default 5e6; the output saturates at `[0, full_scale]`.
    #[schemars(extend("x-unit" = "Pa"), transform = crate::error::schema_positive)]
    pub full_scale: f64,
    /// White-noise standard deviation (Pa), default 2500.
    #[schemars(extend("x-unit" = "Pa"), transform = crate::error::schema_nonnegative)]
    pub noise_std: f64,
    /// Quantisation step (Pa), default 250; 0 disables quantisation.
    #[schemars(extend("x-unit" = "Pa"), transform = crate::error::schema_nonnegative)]
    pub resolution: f64,
}

impl Default for DepthParams {
    fn default() -> Self {
        Self {
            rate_hz: 2.0,
            k_p: 9806.38,
            p0: 101325.0,
            full_scale: 5e6,
            noise_std: 2500.0,
            resolution: 250.0,
        }
    }
}

impl DepthParams {
    /// Check every field; errors name the field as `{prefix}.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_positive(&format!("{prefix}.rate_hz"), self.rate_hz)?;
        check_positive(&format!("{prefix}.k_p"), self.k_p)?;
        check_nonnegative(&format!("{prefix}.p0"), self.p0)?;
        check_positive(&format!("{prefix}.full_scale"), self.full_scale)?;
        check_nonnegative(&format!("{prefix}.noise_std"), self.noise_std)?;
        check_nonnegative(&format!("{prefix}.resolution"), self.resolution)?;
        Ok(())
    }
}

/// Simulated pressure sensor.
#[derive(Debug, Clone)]
pub struct DepthSensor {
    params: DepthParams,
    noise: bool,
    rng: ChaCha8Rng,
}

impl DepthSensor {
    /// Build the sensor. With `noise = false` it is ideal: `k_p d + p0`, saturated at
    /// `[0, full_scale]`, not quantised, and no random numbers are drawn.
    pub fn new(p: &DepthParams, rng: ChaCha8Rng, noise: bool) -> Self {
        Self {
            params: p.clone(),
            noise,
            rng,
        }
    }

    /// The parameters this sensor was built with.
    pub fn params(&self) -> &DepthParams {
        &self.params
    }

    /// Absolute pressure (Pa) at depth `depth_m` (m, positive down).
    pub fn measure(&mut self, depth_m: f64) -> f64 {
        let p = &self.params;
        let mut x = p.k_p * depth_m + p.p0;
        let mut res = 0.0;
        if self.noise {
            let n: f64 = self.rng.sample(StandardNormal);
            x += p.noise_std * n;
            res = p.resolution;
        }
        saturate_quantise(x, 0.0, p.full_scale, true, res)
    }

    /// Inverse of the noise-free model: depth (m) from pressure (Pa), `(p - p0) / k_p`.
    pub fn depth_from_pressure(&self, pressure_pa: f64) -> f64 {
        (pressure_pa - self.params.p0) / self.params.k_p
    }

    /// Standard deviation of the depth implied by the pressure noise and quantisation (m):
    /// `sqrt(noise_std^2 + resolution^2 / 12) / k_p`.
    pub fn depth_std(&self) -> f64 {
        let p = &self.params;
        (p.noise_std * p.noise_std + p.resolution * p.resolution / 12.0).sqrt() / p.k_p
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn output_is_multiple_of_resolution_and_saturates() {
        let p = DepthParams::default();
        let mut s = DepthSensor::new(&p, ChaCha8Rng::seed_from_u64(1), true);
        let mut s1 = 0.0;
        let mut s2 = 0.0;
        let n = 20_000;
        for i in 0..n {
            let d = (i % 500) as f64 * 0.9;
            let y = s.measure(d);
            let k = y / 250.0;
            assert!((k - k.round()).abs() < 1e-9, "{y}");
            let e = y - (p.k_p * d + p.p0);
            s1 += e;
            s2 += e * e;
        }
        let std = (s2 / n as f64 - (s1 / n as f64).powi(2)).sqrt();
        assert!((std / s.depth_std() / p.k_p - 1.0).abs() < 0.05, "{std}");
        assert_eq!(s.measure(1000.0), 5e6);
        assert_eq!(s.measure(-50.0), 0.0);
        let mut ideal = DepthSensor::new(&p, ChaCha8Rng::seed_from_u64(1), false);
        assert_eq!(ideal.measure(1000.0), 5e6);
        assert_eq!(ideal.measure(-50.0), 0.0);
    }

    #[test]
    fn noise_free_inverse_is_exact_to_quantisation() {
        let p = DepthParams::default();
        let mut ideal = DepthSensor::new(&p, ChaCha8Rng::seed_from_u64(1), false);
        // Quantised but noiseless (noise_std = 0).
        let pq = DepthParams {
            noise_std: 0.0,
            ..p.clone()
        };
        let mut quant = DepthSensor::new(&pq, ChaCha8Rng::seed_from_u64(1), true);
        for i in 0..1000 {
            let d = i as f64 * 0.37;
            let y = ideal.measure(d);
            let back = ideal.depth_from_pressure(y);
            assert!((back - d).abs() < 1e-9, "{d} {back}");
            let y = quant.measure(d);
            let back = quant.depth_from_pressure(y);
            assert!((back - d).abs() <= 125.0 / p.k_p + 1e-9, "{d} {back}");
        }
    }

    #[test]
    fn deterministic_and_switchable() {
        let p = DepthParams::default();
        let mut a = DepthSensor::new(&p, ChaCha8Rng::seed_from_u64(3), true);
        let mut b = DepthSensor::new(&p, ChaCha8Rng::seed_from_u64(3), true);
        for _ in 0..50 {
            assert_eq!(a.measure(10.0), b.measure(10.0));
        }
        let rng = ChaCha8Rng::seed_from_u64(3);
        let mut c = DepthSensor::new(&p, rng.clone(), false);
        assert_eq!(c.measure(10.0), p.k_p * 10.0 + p.p0);
        assert_eq!(c.rng, rng);
    }
}
