//! The tuning problem's settings (paper `eq:generalOptProb`): how the objective is aggregated
//! over the three missions and which optimiser settings a study uses by default.
//!
//! These are data only (no optimiser runs in the core): the Python tuners read their defaults
//! from here, so that a profile (see [`crate::sim::profile`]) fixes the whole study, and the
//! study database stores them as part of the configuration it was run with.
//!
//! * `J` (open loop): the RMS of the position-estimation error over every sample of the three
//!   missions; (closed loop): the tracking error, aggregated per [`ClAggregate`].
//! * `g` (open loop, constrained to `g <= g_max_deg`): per [`EulerMetric`]; the paper's
//!   "maximum RMS Euler angle error" is the largest of the three per-angle RMS errors.
//! * Seeds: the paper's "for each trajectory, a new seed is chosen" read as [`SeedMode::Fixed`]
//!   (one seed per trajectory for the whole study: a deterministic objective) or
//!   [`SeedMode::Fresh`] (new seeds at every evaluation: a noisy objective).
//! * The tuning vector a: five log10 covariance multipliers, each finite with `|a_i| <=`
//!   [`TUNING_LIMIT`] ([`check_tuning_vector`], the one check of that range).

use serde::{Deserialize, Serialize};

use crate::error::{check_range, NanoauvError, Result};

/// The largest allowed `|a_i|` of a tuning vector (log10 covariance multiplier).
pub const TUNING_LIMIT: f64 = 10.0;

/// Check that every entry of a tuning vector is finite with `|a_i| <=` [`TUNING_LIMIT`]; the
/// error names the entry `{name}[i]` (e.g. `params[1][3]` for row 1 of a parameter matrix).
pub fn check_tuning_vector(name: &str, a: &[f64]) -> Result<()> {
    for (i, v) in a.iter().enumerate() {
        if !v.is_finite() || v.abs() > TUNING_LIMIT {
            return Err(NanoauvError::param(
                format!("{name}[{i}]"),
                format!("{v} is out of range: must be finite with |a| <= {TUNING_LIMIT}"),
            ));
        }
    }
    Ok(())
}

/// The Euler-angle error statistic `g`.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum EulerMetric {
    /// The largest of the per-angle (roll, pitch, yaw) RMS errors over the missions (paper).
    #[default]
    MaxAngle,
    /// The RMS of the norm of the 3-angle error vector (our former reading; up to sqrt(3)
    /// stricter).
    Norm,
}

/// How the closed-loop J combines the three missions' maximum tracking errors.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum ClAggregate {
    /// Mean over the missions of each mission's maximum tracking error (our reading).
    #[default]
    Mean,
    /// The largest tracking error of all missions (the literal "maximum deviation").
    Max,
}

/// Which simulation seeds an evaluation uses.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum SeedMode {
    /// The same seeds at every evaluation (common random numbers; deterministic objective).
    #[default]
    Fixed,
    /// New seeds at every evaluation, derived from the study seed and the evaluation index
    /// (a noisy objective; still reproducible).
    Fresh,
}

/// The objective's definition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ObjectiveParams {
    /// Statistic of the Euler-angle error (default `"max_angle"`, the paper's).
    pub euler_metric: EulerMetric,
    /// Open-loop constraint bound g_max, deg (default 3, the paper's).
    #[schemars(extend("x-unit" = "deg"), range(min = 0.0, max = 180.0))]
    pub g_max_deg: f64,
    /// Closed-loop aggregation over the missions (default `"mean"`).
    pub cl_aggregate: ClAggregate,
    /// Seed reading (default `"fixed"`).
    pub seeds: SeedMode,
}

impl Default for ObjectiveParams {
    fn default() -> Self {
        ObjectiveParams {
            euler_metric: EulerMetric::MaxAngle,
            g_max_deg: 3.0,
            cl_aggregate: ClAggregate::Mean,
            seeds: SeedMode::Fixed,
        }
    }
}

impl ObjectiveParams {
    /// Validate; errors name `{prefix}.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_range(&format!("{prefix}.g_max_deg"), self.g_max_deg, 0.0, 180.0)
    }
}

/// The BO acquisition function.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Acquisition {
    /// Constrained max-value entropy search (Perrone et al. 2019), the paper's.
    #[default]
    Cmes,
    /// Constrained expected improvement.
    Cei,
}

/// The prior mean of the BO's Gaussian processes (the constant the targets are centred on).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum BoPriorMean {
    /// The worst observation: unexplored space is predicted bad (issue 16's default).
    #[default]
    Max,
    /// The mean observation (scikit-learn's `normalize_y`; the default before issue 16).
    Mean,
}

/// The prior on the length scales of the BO's ARD squared-exponential kernel.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum BoLengthscalePrior {
    /// Gamma(3, 6) on every length scale of the unit cube, hyperparameters at the posterior
    /// mode (issue 16's default).
    #[default]
    Gamma,
    /// None: maximum marginal likelihood (the default before issue 16).
    None,
}

/// The output transform of the BO's objective GP.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum BoYTransform {
    /// The GP models log J (J > 0: an RMS error), so that differences between good vectors are
    /// not drowned by the range of the bad ones (issue 16's default since the tuner benchmark's
    /// second round).
    #[default]
    Log,
    /// The GP models J itself (the default before).
    None,
}

/// The BO's initial design of `2 d + 1` points.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
pub enum BoInitialDesign {
    /// SciPy's Owen-scrambled Sobol points (issue 16's default).
    #[default]
    #[serde(rename = "scrambled-sobol")]
    ScrambledSobol,
    /// scikit-optimize's Sobol sequence with a random shift: points on a shifted lattice (the
    /// default before issue 16).
    #[serde(rename = "sobol")]
    Sobol,
    /// Maximin Latin hypercube.
    #[serde(rename = "lhs")]
    Lhs,
    /// Uniform random points.
    #[serde(rename = "random")]
    Random,
}

/// The PSO inertia-weight schedule over the generations.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum InertiaSchedule {
    /// The toolbox's: `w = start - (start - end) (k - 1) / (G - 1)` set after generation k's
    /// update (so generations 1 and 2 both use `start`).
    #[default]
    Toolbox,
    /// Linear from `start` at the first update to `end` at the last.
    Linear,
}

/// What the PSO does with a particle that leaves the box.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum PsoBoundary {
    /// Evaluate it at its projection, penalise the distance outside and stop it (the toolbox's
    /// default `'penalize'`).
    #[default]
    Penalize,
    /// Do not evaluate it (the toolbox's `'soft'`).
    Soft,
    /// Put it on the bound and reverse its velocity component.
    Reflect,
    /// Put it on the bound and zero its velocity component.
    Absorb,
    /// Mirror-fold it into the box (our former behaviour).
    Fold,
}

/// Initial particle velocities.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum InitialVelocity {
    /// All zero (the toolbox's default).
    #[default]
    Zero,
    /// Uniform in `[-vmax, vmax]` per axis (vmax = the velocity limit, else the box width).
    Uniform,
}

/// PSO settings: the documented behaviour of the constrained PSO toolbox the paper used
/// (MATLAB File Exchange 25986, "Another Particle Swarm Toolbox", S. S. Chen: `psooptimset`,
/// `psoiterate`), except the swarm size (15 x 15 generations = the paper's budget of 225, where
/// the toolbox's 40 particles would leave 5.6 generations).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PsoParams {
    /// Swarm size (default 15; toolbox 40).
    #[schemars(extend("x-unit" = "1"), range(min = 1))]
    pub n_particles: u32,
    /// Cognitive (personal-best) attraction (toolbox default 0.5).
    #[schemars(extend("x-unit" = "1"), range(min = 0.0, max = 10.0))]
    pub c1: f64,
    /// Social (global-best) attraction (toolbox default 1.25).
    #[schemars(extend("x-unit" = "1"), range(min = 0.0, max = 10.0))]
    pub c2: f64,
    /// Inertia weight at the start (toolbox 0.9).
    #[schemars(extend("x-unit" = "1"), range(min = 0.0, max = 2.0))]
    pub inertia_start: f64,
    /// Inertia weight at the end (toolbox: 0.9 - 0.4 = 0.5).
    #[schemars(extend("x-unit" = "1"), range(min = 0.0, max = 2.0))]
    pub inertia_end: f64,
    /// Inertia schedule (default `"toolbox"`).
    pub inertia_schedule: InertiaSchedule,
    /// Absolute velocity limit per component (0 = none, the toolbox's default).
    #[schemars(extend("x-unit" = "1"), range(min = 0.0, max = 1e6))]
    pub velocity_limit: f64,
    /// Velocity limit as a fraction of the box width (0 = none).
    #[schemars(extend("x-unit" = "1"), range(min = 0.0, max = 100.0))]
    pub velocity_limit_fraction: f64,
    /// Boundary handling (default `"penalize"`, the toolbox's).
    pub boundary: PsoBoundary,
    /// Initial velocities (default `"zero"`, the toolbox's).
    pub initial_velocity: InitialVelocity,
}

impl Default for PsoParams {
    fn default() -> Self {
        PsoParams {
            n_particles: 15,
            c1: 0.5,
            c2: 1.25,
            inertia_start: 0.9,
            inertia_end: 0.5,
            inertia_schedule: InertiaSchedule::Toolbox,
            velocity_limit: 0.0,
            velocity_limit_fraction: 0.0,
            boundary: PsoBoundary::Penalize,
            initial_velocity: InitialVelocity::Zero,
        }
    }
}

impl PsoParams {
    /// Validate; errors name `{prefix}.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        if self.n_particles < 1 {
            return Err(crate::error::NanoauvError::param(
                format!("{prefix}.n_particles"),
                "must be >= 1",
            ));
        }
        for (name, v, hi) in [
            ("c1", self.c1, 10.0),
            ("c2", self.c2, 10.0),
            ("inertia_start", self.inertia_start, 2.0),
            ("inertia_end", self.inertia_end, 2.0),
            ("velocity_limit", self.velocity_limit, 1e6),
            (
                "velocity_limit_fraction",
                self.velocity_limit_fraction,
                100.0,
            ),
        ] {
            check_range(&format!("{prefix}.{name}"), v, 0.0, hi)?;
        }
        Ok(())
    }
}

/// Default optimiser settings of a study.
///
/// The BO's model settings (`bo_prior_mean`, `bo_lengthscale_prior`, `bo_initial_design`,
/// `bo_y_transform`) were
/// chosen with the tuner benchmark (`benchmarks/optimizers.py`, issue 16); the paper specifies
/// only the GP with an ARD squared-exponential kernel, CMES and virtual points for crashes,
/// which they leave as they are.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct TunerParams {
    /// BO acquisition (default `"cmes"`, the paper's).
    pub bo_acquisition: Acquisition,
    /// Prior mean of the BO's GPs (default `"max"`; the paper does not say).
    pub bo_prior_mean: BoPriorMean,
    /// Length-scale prior of the BO's GPs (default `"gamma"`; the paper does not say).
    pub bo_lengthscale_prior: BoLengthscalePrior,
    /// Initial design of the BO (default `"scrambled-sobol"`; the paper does not say).
    pub bo_initial_design: BoInitialDesign,
    /// Output transform of the BO's objective GP (default `"log"`; the paper does not say).
    pub bo_y_transform: BoYTransform,
    /// PSO settings (default: the paper's toolbox).
    pub pso: PsoParams,
}

impl TunerParams {
    /// Validate; errors name `{prefix}.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        self.pso.validate(&format!("{prefix}.pso"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tuning_vector_range_names_the_entry() {
        assert!(check_tuning_vector("params", &[10.0, -10.0, 0.0, 3.5, -2.0]).is_ok());
        let e = check_tuning_vector("params[1]", &[0.0, 0.0, 0.0, 12.0, 0.0]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid parameter `params[1][3]`: 12 is out of range: must be finite with |a| <= 10"
        );
        for bad in [f64::NAN, f64::INFINITY, -10.5] {
            assert!(check_tuning_vector("a", &[bad]).is_err());
        }
    }
}
