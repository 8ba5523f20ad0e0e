//! Named configuration profiles: `paper` (the default everywhere) and `extended`.
//!
//! * `paper` is the system of Nitsch, Stenger, Abel (IFAC 2023) as far as the paper and its
//!   first author's simulators specify it; where they are silent, our documented choice. It is
//!   `SimConfig::default()`: every `*Params::default()` is the paper profile's value.
//! * `extended` is `paper` with our improvements switched on. Each improvement is one config key
//!   (a [`Switch`]), so each can be flipped alone and measured against the paper profile (the
//!   ablation of `nanoauv ablation`).
//!
//! [`switches`] also lists alternative readings that are *not* improvements (for example the
//! Gaussian turn-on bias, a former misreading): they stay at the paper's value in `extended`
//! but are switchable for the ablation.

use serde_json::Value;

use crate::error::{NanoauvError, Result};
use crate::gnc::SideslipMode;
use crate::nav::CurrentModel;
use crate::sensors::TurnOnBiasDistribution;
use crate::sim::config::SimConfig;
use crate::tuning::{Acquisition, ClAggregate, EulerMetric, SeedMode};

/// A named profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Profile {
    /// The paper's system (the default).
    Paper,
    /// The paper's system with our improvements.
    Extended,
}

/// Every profile name, in order.
pub const PROFILE_NAMES: [&str; 2] = ["paper", "extended"];

impl Profile {
    /// Parse `paper` or `extended`.
    pub fn parse(name: &str) -> Result<Self> {
        match name {
            "paper" => Ok(Profile::Paper),
            "extended" => Ok(Profile::Extended),
            _ => Err(NanoauvError::UnknownName {
                kind: "profile".into(),
                name: name.into(),
                allowed: PROFILE_NAMES.join(", "),
            }),
        }
    }

    /// The profile's name.
    pub fn name(self) -> &'static str {
        match self {
            Profile::Paper => "paper",
            Profile::Extended => "extended",
        }
    }

    /// The profile's version: raised by one whenever the profile's complete configuration
    /// ([`Profile::config`]) changes, so a version names one simulated system. A test pins a
    /// checksum of each version's configuration and fails until the version is raised.
    pub fn version(self) -> u32 {
        match self {
            // v2: the `mains` section (the model-aided INS) was added (extended: with the
            // Gauss-Markov current)
            // v3: the BO's model settings (`tuner.bo_prior_mean`, `bo_lengthscale_prior`,
            // `bo_initial_design`), with issue 16's defaults
            // v4: `tuner.bo_y_transform` (the BO models log J)
            Profile::Paper => 4,
            Profile::Extended => 4,
        }
    }

    /// Configuration keys added to every profile since version 1, each with the version that
    /// added it and the filter that alone reads it: `(dotted key, version, filter)`. A study
    /// stored under an earlier version with another filter ran the same system (the added keys
    /// change nothing it uses), so it may resume; the study layer checks this by removing these
    /// keys from today's profile and comparing the stored digest.
    ///
    /// The BO's model settings (`tuner.bo_*`, versions 3 and 4) are read by no filter: their reader is
    /// `"optimizer"`. A BO study records them in its optimiser's settings, which are compared
    /// on their own (a BO study stored before them does not resume under today's defaults); a
    /// PSO study does not read them.
    pub fn additions() -> &'static [(&'static str, u32, &'static str)] {
        &[
            ("mains", 2, "mains"),
            ("tuner.bo_prior_mean", 3, "optimizer"),
            ("tuner.bo_lengthscale_prior", 3, "optimizer"),
            ("tuner.bo_initial_design", 3, "optimizer"),
            ("tuner.bo_y_transform", 4, "optimizer"),
        ]
    }

    /// Every profile, in the order of [`PROFILE_NAMES`].
    pub fn all() -> [Profile; 2] {
        [Profile::Paper, Profile::Extended]
    }

    /// The complete configuration of the profile.
    pub fn config(self) -> SimConfig {
        let mut c = SimConfig::default();
        if self == Profile::Extended {
            for s in switches().iter().filter(|s| s.in_extended) {
                (s.apply)(&mut c);
            }
        }
        c
    }
}

/// What a switch changes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SwitchKind {
    /// The simulated system (vehicle, sensors, GNC, crash test): changes a nominal run.
    Simulation,
    /// The objective's definition (aggregation, constraint, seeds).
    Objective,
    /// The optimiser's settings.
    Tuner,
}

impl SwitchKind {
    /// Stable name.
    pub fn as_str(self) -> &'static str {
        match self {
            SwitchKind::Simulation => "simulation",
            SwitchKind::Objective => "objective",
            SwitchKind::Tuner => "tuner",
        }
    }
}

/// One departure from the paper profile: a config key and its alternative value.
#[derive(Debug, Clone, Copy)]
pub struct Switch {
    /// Dotted config key.
    pub key: &'static str,
    /// What the alternative value does, and why it is not the paper's.
    pub description: &'static str,
    /// Whether the extended profile uses the alternative value.
    pub in_extended: bool,
    /// What it changes.
    pub kind: SwitchKind,
    /// Set the alternative value.
    pub apply: fn(&mut SimConfig),
}

impl Switch {
    /// The switch's value in a configuration (as JSON).
    pub fn value(&self, cfg: &SimConfig) -> Value {
        let doc = serde_json::to_value(cfg).expect("config serialises");
        lookup(&doc, self.key).cloned().unwrap_or(Value::Null)
    }
}

fn lookup<'a>(doc: &'a Value, key: &str) -> Option<&'a Value> {
    key.split('.').try_fold(doc, |v, part| v.get(part))
}

/// Every switch, in the order of the ablation table.
pub fn switches() -> &'static [Switch] {
    &SWITCHES
}

static SWITCHES: [Switch; 12] = [
    Switch {
        key: "sim.ahrs_motion_compensation",
        description: "velocity-aided Mahony AHRS: omega x nu1_hat removed from the specific force \
                      (the paper's AHRS is a plain Mahony filter on IMU + MAG)",
        in_extended: true,
        kind: SwitchKind::Simulation,
        apply: |c| c.sim.ahrs_motion_compensation = true,
    },
    Switch {
        key: "alos.sideslip",
        description: "adaptive sideslip / angle-of-attack estimates (Fossen, Pettersen, Galeazzi \
                      2015) instead of atan2(v, u) / atan2(w, u) of the navigation solution",
        in_extended: true,
        kind: SwitchKind::Simulation,
        apply: |c| c.alos.sideslip = SideslipMode::Adaptive,
    },
    Switch {
        key: "lqr.yaw_rate_feedforward",
        description: "yaw-rate feed-forward U kappa of the planned Dubins curvature",
        in_extended: true,
        kind: SwitchKind::Simulation,
        apply: |c| c.lqr.yaw_rate_feedforward = true,
    },
    Switch {
        key: "planner.bisector_heading",
        description: "goal heading at intermediate waypoints = bisector of the incoming and \
                      outgoing legs (instead of the outgoing leg)",
        in_extended: true,
        kind: SwitchKind::Simulation,
        apply: |c| c.planner.bisector_heading = true,
    },
    Switch {
        key: "vehicle.froude_krylov",
        description: "Froude-Krylov force of the accelerating current (eq:fossen_model omits it)",
        in_extended: true,
        kind: SwitchKind::Simulation,
        apply: |c| c.vehicle.froude_krylov = true,
    },
    Switch {
        key: "sim.depth_crash",
        description: "leaving [sim.min_depth, sim.max_depth] is a crash (the paper's crash is \
                      goal not reached or filter diverged)",
        in_extended: true,
        kind: SwitchKind::Simulation,
        apply: |c| c.sim.depth_crash = true,
    },
    Switch {
        key: "mains.current_model",
        description: "the MAINS filter's current as a Gauss-Markov process with the simulated \
                      current's mu (bounded variance) instead of a random walk (the paper's HMM \
                      convention, whose unbounded variance lets a USBL outage's INS drift be \
                      explained away as a current change)",
        in_extended: true,
        kind: SwitchKind::Simulation,
        apply: |c| c.mains.current_model = CurrentModel::GaussMarkov,
    },
    Switch {
        key: "imu.turn_on_bias_distribution",
        description: "Gaussian turn-on bias with 1 sigma = the interval value (our former \
                      misreading; sqrt(3) larger than the uniform draw's sigma)",
        in_extended: false,
        kind: SwitchKind::Simulation,
        apply: |c| c.imu.turn_on_bias_distribution = TurnOnBiasDistribution::Gaussian,
    },
    Switch {
        key: "objective.euler_metric",
        description: "g = RMS of the norm of the 3-angle error (our former reading) instead of \
                      the largest per-angle RMS",
        in_extended: false,
        kind: SwitchKind::Objective,
        apply: |c| c.objective.euler_metric = EulerMetric::Norm,
    },
    Switch {
        key: "objective.cl_aggregate",
        description: "closed-loop J = the largest tracking error of the three missions instead \
                      of the mean of their maxima",
        in_extended: false,
        kind: SwitchKind::Objective,
        apply: |c| c.objective.cl_aggregate = ClAggregate::Max,
    },
    Switch {
        key: "objective.seeds",
        description: "fresh simulation seeds at every evaluation (a noisy objective) instead of \
                      fixed seeds per trajectory",
        in_extended: false,
        kind: SwitchKind::Objective,
        apply: |c| c.objective.seeds = SeedMode::Fresh,
    },
    Switch {
        key: "tuner.bo_acquisition",
        description: "constrained expected improvement instead of constrained max-value entropy \
                      search (the paper's)",
        in_extended: false,
        kind: SwitchKind::Tuner,
        apply: |c| c.tuner.bo_acquisition = Acquisition::Cei,
    },
];

#[cfg(test)]
mod tests {
    use super::*;

    /// FNV-1a, 64 bit: a checksum that does not depend on the Rust version.
    fn fnv1a(bytes: &[u8]) -> u64 {
        bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
            (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
        })
    }

    #[test]
    fn a_profile_version_names_one_configuration() {
        // If this fails, a profile's configuration changed: raise its `Profile::version()` and
        // pin the new checksum here (with the new version).
        let pinned = [
            (Profile::Paper, 4, 0xb631_1787_ff16_f675),
            (Profile::Extended, 4, 0x9aec_a7a3_2ee5_ed91),
        ];
        for (p, version, sum) in pinned {
            assert_eq!(p.version(), version, "{}", p.name());
            assert_eq!(
                fnv1a(p.config().to_json().as_bytes()),
                sum,
                "{} v{}: configuration changed; raise Profile::version()",
                p.name(),
                version
            );
        }
        let names: Vec<&str> = Profile::all().iter().map(|p| p.name()).collect();
        assert_eq!(names, PROFILE_NAMES);
    }

    #[test]
    fn paper_is_the_default_and_extended_differs_only_by_its_switches() {
        assert_eq!(Profile::Paper.config(), SimConfig::default());
        let paper = Profile::Paper.config();
        let ext = Profile::Extended.config();
        for s in switches() {
            let (a, b) = (s.value(&paper), s.value(&ext));
            assert!(!a.is_null(), "{} is not a config key", s.key);
            let mut alt = paper.clone();
            (s.apply)(&mut alt);
            assert_ne!(s.value(&alt), a, "{} does not change its key", s.key);
            // Flipping a switch changes exactly its own key.
            let (da, dp) = (
                serde_json::to_value(&alt).unwrap(),
                serde_json::to_value(&paper).unwrap(),
            );
            assert_eq!(leaf_diffs(&da, &dp, ""), vec![s.key.to_string()]);
            assert_eq!(a != b, s.in_extended, "{}", s.key);
        }
        let mut rebuilt = paper.clone();
        for s in switches().iter().filter(|s| s.in_extended) {
            (s.apply)(&mut rebuilt);
        }
        assert_eq!(rebuilt, ext);
        ext.validate().unwrap();
        assert_eq!(Profile::parse("extended").unwrap(), Profile::Extended);
        let e = Profile::parse("papr").unwrap_err().to_string();
        assert!(e.contains("paper, extended"), "{e}");
    }

    #[test]
    fn paper_profile_values() {
        let c = Profile::Paper.config();
        assert!(!c.sim.ahrs_motion_compensation);
        assert_eq!(c.alos.sideslip, SideslipMode::Filter);
        assert!(!c.lqr.yaw_rate_feedforward);
        assert!(!c.planner.bisector_heading);
        assert!(!c.vehicle.froude_krylov);
        assert!(!c.sim.depth_crash);
        assert_eq!(c.sim.max_estimate_error, 50.0);
        assert_eq!(c.mains.current_model, CurrentModel::RandomWalk);
        assert_eq!(
            c.imu.turn_on_bias_distribution,
            TurnOnBiasDistribution::Uniform
        );
        assert_eq!(c.objective.euler_metric, EulerMetric::MaxAngle);
        assert_eq!(c.objective.seeds, SeedMode::Fixed);
        assert_eq!(c.tuner.bo_acquisition, Acquisition::Cmes);
    }

    fn leaf_diffs(a: &Value, b: &Value, path: &str) -> Vec<String> {
        match (a, b) {
            (Value::Object(x), Value::Object(y)) => x
                .iter()
                .flat_map(|(k, v)| {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    leaf_diffs(v, &y[k], &p)
                })
                .collect(),
            _ if a != b => vec![path.to_string()],
            _ => vec![],
        }
    }
}
