//! Per-axis stochastic error model of inertial and magnetic sensors (Farrell 2022; paper
//! `eq:imu_model` and `eq:magnetometer_simulation`; docs/models.md §4.1 "Farrell stochastic error
//! model").
//!
//! Per axis the sensor error is
//!
//! `z = b_on + z_N + z_B + z_K`
//!
//! * `b_on`: constant turn-on bias, drawn once per run at construction, per axis either uniformly
//!   from `[-turn_on_bias, +turn_on_bias]` ([`TurnOnBiasDistribution::Uniform`], 1 sigma =
//!   `turn_on_bias / sqrt(3)`; the first author's STIM300 simulator, `interval_turn_on_bias` of
//!   maximilian-nitsch/IMU-Simulator `config/stim300.yaml`) or from `N(0, turn_on_bias^2)`
//!   ([`TurnOnBiasDistribution::Gaussian`], our former reading of the same number as 1 sigma);
//! * `z_N`: white noise of PSD `N^2` (angle/velocity random walk), discrete standard deviation
//!   `N / sqrt(dt)`;
//! * `z_B`: bias instability, a first-order Gauss-Markov process `z_B' = -z_B / T_c + w_B` with
//!   driving-noise PSD `q_B = 2 B^2 ln 2 / (pi 0.4365^2 T_c)` (Farrell 2022: with this PSD the
//!   Allan-deviation peak of the process, about `0.62 sigma_stationary = 0.67 B`, matches the
//!   flicker floor `sqrt(2 ln 2 / pi) B = 0.664 B` of a bias instability `B`), discretised **exactly**:
//!   `z_B[k+1] = exp(-dt/T_c) z_B(k) + w`, `var(w) = q_B T_c / 2 (1 - exp(-2 dt / T_c))`.
//!   Its stationary variance is `q_B T_c / 2 = B^2 ln 2 / (pi 0.4365^2)`; the state is initialised
//!   from this stationary distribution so the process is stationary from the first sample;
//! * `z_K`: rate random walk, `z_K' = w_K` with PSD `K^2`, discretised exactly
//!   `z_K[k+1] = z_K(k) + K sqrt(dt) n`, starting at zero (the turn-on bias covers the initial offset).
//!
//! The measurement `truth + z` is then saturated at `+-range` and quantised to multiples of
//! `resolution`.
//!
//! Switches: each source is switched off by a zero parameter (`n`, `b`, `k`, `turn_on_bias`;
//! `range = 0` disables saturation, `resolution = 0` disables quantisation). The constructor flag
//! `noise = false` makes the component an *ideal* transducer: no stochastic error, no
//! quantisation, only the (physical) saturation remains, and the random number generator is never
//! touched.

use crate::error::{check_nonnegative, check_positive, Result};
use crate::math::Vec3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// How the constant turn-on bias is drawn (once per run and axis).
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
pub enum TurnOnBiasDistribution {
    /// Uniform in `[-turn_on_bias, +turn_on_bias]` (1 sigma = value / sqrt(3)): the first
    /// author's IMU simulator (`interval_turn_on_bias`), the paper profile.
    #[default]
    Uniform,
    /// Gaussian with standard deviation `turn_on_bias` (our former reading of the value).
    Gaussian,
}

impl TurnOnBiasDistribution {
    /// Standard deviation of the drawn bias for a given `turn_on_bias` value.
    pub fn std(self, value: f64) -> f64 {
        match self {
            TurnOnBiasDistribution::Uniform => value / 3f64.sqrt(),
            TurnOnBiasDistribution::Gaussian => value,
        }
    }
}

/// Farrell's constant relating the flicker (bias-instability) floor to the Allan deviation.
pub const BIAS_INSTABILITY_FACTOR: f64 = 0.4365;

/// Parameters of a 3-axis stochastic error model (Farrell 2022; paper `eq:imu_model` and
/// `eq:magnetometer_simulation`). SI units of the measured quantity `u` (m/s^2, rad/s, T).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct StochasticErrorParams {
    /// White-noise density N per axis (u * s^0.5) (discrete std N / sqrt(dt)).
    #[schemars(extend("x-unit" = "{u}·s^0.5"), transform = crate::error::schema_nonnegative)]
    pub n: [f64; 3],
    /// Bias-instability floor B per axis (u).
    #[schemars(extend("x-unit" = "{u}"), transform = crate::error::schema_nonnegative)]
    pub b: [f64; 3],
    /// Rate-random-walk density K per axis (u / s^0.5) (PSD K^2 of the bias derivative).
    #[schemars(extend("x-unit" = "{u}/s^0.5"), transform = crate::error::schema_nonnegative)]
    pub k: [f64; 3],
    /// Correlation time T_c of the bias-instability Gauss-Markov process per axis (s).
    #[schemars(extend("x-unit" = "s"), transform = crate::error::schema_positive)]
    pub t_c: [f64; 3],
    /// Size of the constant turn-on bias, same for all axes (u): the half-width of the interval
    /// for a uniform draw, the standard deviation for a Gaussian one (see
    /// [`TurnOnBiasDistribution`], chosen per instrument, e.g. `imu.turn_on_bias_distribution`).
    #[schemars(extend("x-unit" = "{u}"), transform = crate::error::schema_nonnegative)]
    pub turn_on_bias: f64,
    /// Saturation limit: the output is clamped to `[-range, range]` (u); 0 disables saturation.
    #[schemars(extend("x-unit" = "{u}"), transform = crate::error::schema_nonnegative)]
    pub range: f64,
    /// Quantisation step (u); 0 disables quantisation.
    #[schemars(extend("x-unit" = "{resolution}"), transform = crate::error::schema_nonnegative)]
    pub resolution: f64,
}

impl Default for StochasticErrorParams {
    /// STIM300 accelerometer ([`StochasticErrorParams::stim300_accel`]).
    fn default() -> Self {
        Self::stim300_accel()
    }
}

impl StochasticErrorParams {
    /// STIM300 accelerometer, per axis x/y/z, m/s^2: values identified by the paper's first
    /// author from a six-hour static log (docs/models.md §4.2 "IMU: Sensonor STIM300, 100 Hz").
    pub fn stim300_accel() -> Self {
        Self {
            n: [1.448e-3, 1.442e-3, 1.452e-3],
            b: [2.595e-4, 2.844e-4, 2.666e-4],
            k: [9.730e-6, 1.504e-5, 5.616e-6],
            t_c: [44.24, 29.93, 175.9],
            turn_on_bias: 0.04903,
            range: 49.03,
            resolution: 5.845e-6,
        }
    }

    /// STIM300 gyroscope, per axis x/y/z, rad/s: values identified by the paper's first author
    /// from a six-hour static log (docs/models.md §4.2 "IMU: Sensonor STIM300, 100 Hz").
    ///
    /// Note: `resolution` here is the datasheet's *angle increment per sample* (8.32e-7 rad);
    /// [`crate::sensors::Imu`] converts it into the rate quantum `resolution * rate_hz`.
    pub fn stim300_gyro() -> Self {
        Self {
            n: [2.075e-4, 2.434e-4, 1.879e-4],
            b: [8.601e-7, 9.493e-7, 9.206e-7],
            k: [1.855e-7, 1.174e-7, 2.261e-7],
            t_c: [1316.0, 5264.0, 124.1],
            turn_on_bias: 4.848e-4,
            range: 6.981,
            resolution: 8.32e-7,
        }
    }

    /// PNI RM3100 magnetometer (docs/models.md §4.3 "Magnetometer: PNI RM3100, 100 Hz"),
    /// converted to tesla. Soft/hard iron are assumed calibrated, so the turn-on bias is zero.
    pub fn rm3100() -> Self {
        const NT: f64 = 1e-9;
        Self {
            n: [10.74 * NT, 15.59 * NT, 14.93 * NT],
            b: [2.73 * NT, 1.85 * NT, 1.88 * NT],
            k: [0.0830 * NT, 0.0588 * NT, 0.0771 * NT],
            t_c: [79.6, 497.6, 85.2],
            turn_on_bias: 0.0,
            range: 800e-6,
            resolution: 13.0 * NT,
        }
    }

    /// An error-free model (all sources zero, no saturation, no quantisation).
    pub fn zero() -> Self {
        Self {
            n: [0.0; 3],
            b: [0.0; 3],
            k: [0.0; 3],
            t_c: [1.0; 3],
            turn_on_bias: 0.0,
            range: 0.0,
            resolution: 0.0,
        }
    }

    /// Check every field; errors name the field as `{prefix}.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        for i in 0..3 {
            check_nonnegative(&format!("{prefix}.n[{i}]"), self.n[i])?;
            check_nonnegative(&format!("{prefix}.b[{i}]"), self.b[i])?;
            check_nonnegative(&format!("{prefix}.k[{i}]"), self.k[i])?;
            check_positive(&format!("{prefix}.t_c[{i}]"), self.t_c[i])?;
        }
        check_nonnegative(&format!("{prefix}.turn_on_bias"), self.turn_on_bias)?;
        check_nonnegative(&format!("{prefix}.range"), self.range)?;
        check_nonnegative(&format!("{prefix}.resolution"), self.resolution)?;
        Ok(())
    }

    /// Driving-noise PSD of the bias-instability Gauss-Markov process of axis `i`:
    /// `q_B = 2 B^2 ln 2 / (pi 0.4365^2 T_c)`.
    pub fn bias_instability_psd(&self, i: usize) -> f64 {
        2.0 * self.b[i] * self.b[i] * std::f64::consts::LN_2
            / (std::f64::consts::PI
                * BIAS_INSTABILITY_FACTOR
                * BIAS_INSTABILITY_FACTOR
                * self.t_c[i])
    }

    /// Stationary variance `q_B T_c / 2` of the bias-instability process of axis `i`.
    pub fn bias_instability_stationary_var(&self, i: usize) -> f64 {
        0.5 * self.bias_instability_psd(i) * self.t_c[i]
    }
}

/// All-optional mirror of [`StochasticErrorParams`] used to deserialise a *partial* nested error
/// model on top of an instrument-specific base (serde's container default would otherwise fill
/// the missing fields from `StochasticErrorParams::default()`, the accelerometer).
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct PartialStochasticErrorParams {
    n: Option<[f64; 3]>,
    b: Option<[f64; 3]>,
    k: Option<[f64; 3]>,
    t_c: Option<[f64; 3]>,
    turn_on_bias: Option<f64>,
    range: Option<f64>,
    resolution: Option<f64>,
}

impl PartialStochasticErrorParams {
    fn over(self, base: StochasticErrorParams) -> StochasticErrorParams {
        StochasticErrorParams {
            n: self.n.unwrap_or(base.n),
            b: self.b.unwrap_or(base.b),
            k: self.k.unwrap_or(base.k),
            t_c: self.t_c.unwrap_or(base.t_c),
            turn_on_bias: self.turn_on_bias.unwrap_or(base.turn_on_bias),
            range: self.range.unwrap_or(base.range),
            resolution: self.resolution.unwrap_or(base.resolution),
        }
    }
}

/// Deserialise a partial error model over the STIM300 accelerometer defaults.
pub(crate) fn de_stim300_accel<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<StochasticErrorParams, D::Error> {
    let p: PartialStochasticErrorParams = serde::Deserialize::deserialize(d)?;
    Ok(p.over(StochasticErrorParams::stim300_accel()))
}

/// Deserialise a partial error model over the STIM300 gyroscope defaults.
pub(crate) fn de_stim300_gyro<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<StochasticErrorParams, D::Error> {
    let p: PartialStochasticErrorParams = serde::Deserialize::deserialize(d)?;
    Ok(p.over(StochasticErrorParams::stim300_gyro()))
}

/// Deserialise a partial error model over the RM3100 defaults.
pub(crate) fn de_rm3100<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<StochasticErrorParams, D::Error> {
    let p: PartialStochasticErrorParams = serde::Deserialize::deserialize(d)?;
    Ok(p.over(StochasticErrorParams::rm3100()))
}

/// `x.round()` (to the nearest integer, ties away from zero, the sign of `x` kept on a zero
/// result), bitwise, without the library call: for `|x| < 2^52` the integer part fits an `i64`
/// and the fraction `x - trunc(x)` is exact; larger magnitudes (already integers), infinities
/// and NaN go to `f64::round`.
#[inline]
fn round_ties_away(x: f64) -> f64 {
    const TWO_52: f64 = 4_503_599_627_370_496.0;
    if x.abs() < TWO_52 {
        // Branch-free (the rounding direction of noisy samples is unpredictable): the
        // truncation moved one step away from zero when the fraction is at least 1/2, then the
        // sign of x (only a zero result can have lost it).
        let t = x as i64 as f64;
        let d = x - t;
        let step = (d >= 0.5) as i64 - (d <= -0.5) as i64;
        (t + step as f64).copysign(x)
    } else {
        x.round()
    }
}

/// Saturate `x` to `[lo, hi]` (if `lo < hi`), then quantise to multiples of `res` (if `res > 0`),
/// keeping the result inside the limits (steps one quantum inwards if rounding left them).
#[inline]
pub(crate) fn saturate_quantise(x: f64, lo: f64, hi: f64, saturate: bool, res: f64) -> f64 {
    let mut y = if saturate { x.clamp(lo, hi) } else { x };
    if res > 0.0 {
        y = round_ties_away(y / res) * res;
        if saturate {
            if y > hi {
                y -= res;
            } else if y < lo {
                y += res;
            }
        }
    }
    y
}

/// 3-axis stochastic sensor error (Farrell 2022; paper `eq:imu_model` and
/// `eq:magnetometer_simulation`), owning its random number generator. See the module
/// documentation for the model and its discretisation.
#[derive(Debug, Clone)]
pub struct StochasticError {
    n: [f64; 3],
    k: [f64; 3],
    t_c: [f64; 3],
    /// Stationary std of the bias-instability process per axis.
    gm_std: [f64; 3],
    range: f64,
    resolution: f64,
    noise: bool,
    turn_on: Vec3,
    gm: Vec3,
    rrw: Vec3,
    /// Discretisation cache: last dt, exp(-dt/T_c), the std of the GM driving sample, the
    /// white-noise std `N / sqrt(dt)` and the random-walk step std `K sqrt(dt)`.
    cached_dt: f64,
    phi: [f64; 3],
    gm_step_std: [f64; 3],
    white_std: [f64; 3],
    rrw_step_std: [f64; 3],
    rng: ChaCha8Rng,
}

impl StochasticError {
    /// Build the model. With `noise = true` the turn-on bias and the initial (stationary)
    /// bias-instability state are drawn here; with `noise = false` nothing is drawn.
    /// Parameters are expected to be validated ([`StochasticErrorParams::validate`]).
    pub fn new(
        p: &StochasticErrorParams,
        turn_on_distribution: TurnOnBiasDistribution,
        mut rng: ChaCha8Rng,
        noise: bool,
    ) -> Self {
        let mut gm_std = [0.0; 3];
        for (i, s) in gm_std.iter_mut().enumerate() {
            *s = p.bias_instability_stationary_var(i).max(0.0).sqrt();
        }
        let mut turn_on = Vec3::zeros();
        let mut gm = Vec3::zeros();
        if noise {
            for i in 0..3 {
                turn_on[i] = p.turn_on_bias
                    * match turn_on_distribution {
                        TurnOnBiasDistribution::Uniform => 2.0 * rng.random::<f64>() - 1.0,
                        TurnOnBiasDistribution::Gaussian => rng.sample::<f64, _>(StandardNormal),
                    };
            }
            for i in 0..3 {
                let a: f64 = rng.sample(StandardNormal);
                gm[i] = gm_std[i] * a;
            }
        }
        Self {
            n: p.n,
            k: p.k,
            t_c: p.t_c,
            gm_std,
            range: p.range,
            resolution: p.resolution,
            noise,
            turn_on,
            gm,
            rrw: Vec3::zeros(),
            cached_dt: f64::NAN,
            phi: [0.0; 3],
            gm_step_std: [0.0; 3],
            white_std: [0.0; 3],
            rrw_step_std: [0.0; 3],
            rng,
        }
    }

    /// Whether the stochastic errors (and quantisation) are active.
    pub fn noise_enabled(&self) -> bool {
        self.noise
    }

    /// Constant turn-on bias `b_on` drawn at construction.
    pub fn turn_on_bias(&self) -> Vec3 {
        self.turn_on
    }

    /// Current bias-instability state `z_B`.
    pub fn bias_instability(&self) -> Vec3 {
        self.gm
    }

    /// Current rate-random-walk state `z_K`.
    pub fn rate_random_walk(&self) -> Vec3 {
        self.rrw
    }

    /// Current total slowly varying bias `b_on + z_B + z_K` (what a filter's bias state estimates).
    pub fn bias(&self) -> Vec3 {
        self.turn_on + self.gm + self.rrw
    }

    /// Advance the bias states by `dt` and return the total error sample
    /// `b_on + z_N + z_B + z_K` (zero when noise is off; nothing is drawn then).
    pub fn sample_error(&mut self, dt: f64) -> Vec3 {
        if !self.noise || !dt.is_finite() || dt <= 0.0 {
            return if self.noise {
                self.bias()
            } else {
                Vec3::zeros()
            };
        }
        if dt != self.cached_dt {
            let sqrt_dt = dt.sqrt();
            for i in 0..3 {
                let phi = (-dt / self.t_c[i]).exp();
                self.phi[i] = phi;
                self.gm_step_std[i] = self.gm_std[i] * (1.0 - phi * phi).max(0.0).sqrt();
                self.white_std[i] = self.n[i] / sqrt_dt;
                self.rrw_step_std[i] = self.k[i] * sqrt_dt;
            }
            self.cached_dt = dt;
        }
        let mut white = Vec3::zeros();
        for i in 0..3 {
            let a: f64 = self.rng.sample(StandardNormal);
            let b: f64 = self.rng.sample(StandardNormal);
            let c: f64 = self.rng.sample(StandardNormal);
            white[i] = self.white_std[i] * a;
            self.gm[i] = self.phi[i] * self.gm[i] + self.gm_step_std[i] * b;
            self.rrw[i] += self.rrw_step_std[i] * c;
        }
        white + self.bias()
    }

    /// Measurement of `truth` over a sample interval `dt`: truth plus error, saturated at
    /// `+-range`, quantised to `resolution` (quantisation only when noise is on).
    pub fn apply(&mut self, truth: &Vec3, dt: f64) -> Vec3 {
        let y = truth + self.sample_error(dt);
        let res = if self.noise { self.resolution } else { 0.0 };
        let sat = self.range > 0.0;
        y.map(|v| saturate_quantise(v, -self.range, self.range, sat, res))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::SeedableRng;

    proptest! {
        /// The inline rounding is `f64::round` bitwise: any bit pattern, and values near
        /// half-integers and integers of every magnitude up to past 2^53.
        #[test]
        fn round_ties_away_is_f64_round_bitwise(bits in any::<u64>(), m in -60i32..60, k in any::<i32>()) {
            let x = f64::from_bits(bits);
            prop_assert_eq!(round_ties_away(x).to_bits(), x.round().to_bits(), "{}", x);
            let base = (k as f64) * 2f64.powi(m.min(30));
            for y in [base, base + 0.5, base - 0.5, base + 0.25, -base - 0.5] {
                for z in [y, f64::from_bits(y.to_bits().wrapping_add(1)), f64::from_bits(y.to_bits().wrapping_sub(1))] {
                    prop_assert_eq!(round_ties_away(z).to_bits(), z.round().to_bits(), "{}", z);
                }
            }
        }
    }

    #[test]
    fn round_ties_away_edge_cases() {
        let two52 = 4_503_599_627_370_496.0f64;
        for x in [
            0.0,
            -0.0,
            0.5,
            -0.5,
            0.49999999999999994,
            -0.49999999999999994,
            1.5,
            -1.5,
            2.5,
            -2.5,
            -0.3,
            0.3,
            two52 - 0.5,
            -(two52 - 0.5),
            two52,
            -two52,
            two52 + 1.0,
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
        ] {
            assert_eq!(round_ties_away(x).to_bits(), x.round().to_bits(), "{x}");
        }
    }

    fn only_gm(t_c: f64, b: f64) -> StochasticErrorParams {
        StochasticErrorParams {
            b: [b, 2.0 * b, 0.5 * b],
            t_c: [t_c, t_c, t_c],
            ..StochasticErrorParams::zero()
        }
    }

    /// The exactly discretised Gauss-Markov process keeps the stationary variance q_B T_c / 2
    /// and the lag-1 correlation exp(-dt/T_c), even for dt comparable to T_c (Euler would not).
    #[test]
    fn bias_instability_stationary_variance() {
        for &(t_c, dt) in &[(0.5, 0.01), (0.05, 0.1)] {
            let p = only_gm(t_c, 1e-3);
            let mut e = StochasticError::new(
                &p,
                TurnOnBiasDistribution::Gaussian,
                ChaCha8Rng::seed_from_u64(7),
                true,
            );
            let steps = 400_000;
            let mut s2 = Vec3::zeros();
            let mut lag = Vec3::zeros();
            let mut prev = e.bias_instability();
            for _ in 0..steps {
                e.sample_error(dt);
                let x = e.bias_instability();
                s2 += x.component_mul(&x);
                lag += x.component_mul(&prev);
                prev = x;
            }
            for i in 0..3 {
                let var = s2[i] / steps as f64;
                let expected = p.bias_instability_stationary_var(i);
                // Closed form: B^2 ln2 / (pi 0.4365^2).
                let closed = p.b[i] * p.b[i] * std::f64::consts::LN_2
                    / (std::f64::consts::PI * 0.4365 * 0.4365);
                assert!((expected - closed).abs() < 1e-12 * closed);
                assert!(
                    (var / expected - 1.0).abs() < 0.05,
                    "t_c {t_c} dt {dt} axis {i}: var {var} vs {expected}"
                );
                let rho = lag[i] / s2[i];
                let rho_exp = (-dt / t_c).exp();
                assert!((rho - rho_exp).abs() < 0.02, "rho {rho} vs {rho_exp}");
            }
        }
    }

    /// Rate random walk: variance grows as K^2 t.
    #[test]
    fn rate_random_walk_growth() {
        let p = StochasticErrorParams {
            k: [1e-3, 2e-3, 3e-3],
            ..StochasticErrorParams::zero()
        };
        let runs = 2000;
        let steps = 100;
        let dt = 0.1;
        let mut s2 = Vec3::zeros();
        for r in 0..runs {
            let mut e = StochasticError::new(
                &p,
                TurnOnBiasDistribution::Gaussian,
                ChaCha8Rng::seed_from_u64(r),
                true,
            );
            for _ in 0..steps {
                e.sample_error(dt);
            }
            let x = e.rate_random_walk();
            s2 += x.component_mul(&x);
        }
        for i in 0..3 {
            let var = s2[i] / runs as f64;
            let expected = p.k[i] * p.k[i] * dt * steps as f64;
            assert!(
                (var / expected - 1.0).abs() < 0.1,
                "axis {i}: {var} vs {expected}"
            );
        }
    }

    #[test]
    fn turn_on_bias_is_constant_and_has_its_std() {
        let p = StochasticErrorParams {
            turn_on_bias: 0.5,
            ..StochasticErrorParams::zero()
        };
        let mut s2 = 0.0;
        let runs = 4000;
        for r in 0..runs {
            let mut e = StochasticError::new(
                &p,
                TurnOnBiasDistribution::Gaussian,
                ChaCha8Rng::seed_from_u64(r),
                true,
            );
            let b0 = e.turn_on_bias();
            let y = e.apply(&Vec3::zeros(), 0.01);
            assert_eq!(y, b0);
            e.apply(&Vec3::zeros(), 0.01);
            assert_eq!(e.turn_on_bias(), b0);
            s2 += b0.norm_squared();
        }
        let std = (s2 / (3.0 * runs as f64)).sqrt();
        assert!((std / 0.5 - 1.0).abs() < 0.05, "{std}");
    }

    #[test]
    fn uniform_turn_on_bias_stays_in_its_interval_with_std_value_over_sqrt3() {
        let p = StochasticErrorParams {
            turn_on_bias: 0.5,
            ..StochasticErrorParams::zero()
        };
        let (mut s1, mut s2, mut max_abs) = (0.0, 0.0, 0.0f64);
        let runs = 4000;
        for r in 0..runs {
            let e = StochasticError::new(
                &p,
                TurnOnBiasDistribution::Uniform,
                ChaCha8Rng::seed_from_u64(r),
                true,
            );
            let b0 = e.turn_on_bias();
            s1 += b0.sum();
            s2 += b0.norm_squared();
            max_abs = max_abs.max(b0.amax());
        }
        let n = 3.0 * runs as f64;
        let std = (s2 / n).sqrt();
        let expected = TurnOnBiasDistribution::Uniform.std(0.5);
        assert!((expected - 0.5 / 3f64.sqrt()).abs() < 1e-15);
        assert!((std / expected - 1.0).abs() < 0.03, "{std} vs {expected}");
        assert!((s1 / n).abs() < 0.01, "mean {}", s1 / n);
        assert!(max_abs <= 0.5 && max_abs > 0.49, "{max_abs}");
    }

    #[test]
    fn saturation_and_quantisation() {
        let p = StochasticErrorParams {
            range: 1.0,
            resolution: 0.3,
            ..StochasticErrorParams::zero()
        };
        let mut e = StochasticError::new(
            &p,
            TurnOnBiasDistribution::Gaussian,
            ChaCha8Rng::seed_from_u64(1),
            true,
        );
        let y = e.apply(&Vec3::new(5.0, -5.0, 0.44), 0.01);
        // 1.0 is not a multiple of 0.3: the saturated output is the largest quantum inside.
        assert!(
            (y.x - 0.9).abs() < 1e-12 && (y.y + 0.9).abs() < 1e-12,
            "{y}"
        );
        assert!((y.z - 0.3).abs() < 1e-12);
        // Ideal transducer: only saturation.
        let mut e = StochasticError::new(
            &p,
            TurnOnBiasDistribution::Gaussian,
            ChaCha8Rng::seed_from_u64(1),
            false,
        );
        let y = e.apply(&Vec3::new(5.0, -5.0, 0.44), 0.01);
        assert_eq!(y, Vec3::new(1.0, -1.0, 0.44));
    }

    #[test]
    fn noise_off_is_exact_and_draws_nothing() {
        let p = StochasticErrorParams::stim300_accel();
        let rng = ChaCha8Rng::seed_from_u64(3);
        let mut e = StochasticError::new(&p, TurnOnBiasDistribution::Gaussian, rng.clone(), false);
        let t = Vec3::new(0.1, -0.2, -9.81);
        for _ in 0..100 {
            assert_eq!(e.apply(&t, 0.01), t);
        }
        assert_eq!(e.rng, rng);
    }

    #[test]
    fn validate_names_field() {
        let mut p = StochasticErrorParams::stim300_gyro();
        p.t_c[1] = 0.0;
        let err = p.validate("imu.gyro").unwrap_err();
        assert!(format!("{err}").contains("imu.gyro.t_c[1]"));
        assert!(StochasticErrorParams::rm3100().validate("mag").is_ok());
    }
}
