//! Scenarios: built-in trajectories, user waypoint lists, seeded random streams and USBL outages.
//!
//! The paper's trajectory figure is missing from its source, so `spiral`, `zigzag` and `lawnmower`
//! are our design (README, "Trajectories"; docs/models.md §11 "Departures from the paper"): each
//! starts at eta1 = [0, 0, 10] m heading north and takes 250-400 s at the nominal cruise speed of
//! 0.5 m/s (Dubins turning radius 5 m).

pub mod rng;
pub mod trajectory;

pub use rng::{stream_rng, Stream};
pub use trajectory::{builtin_names, Trajectory, START_HEADING, START_POSITION_N};

use crate::error::{NanoauvError, Result};

/// The default USBL outages of a run: the paper's optimisation setup, one 30 s outage (we place
/// it at t = 120 s).
pub const DEFAULT_OUTAGES: &[Outage] = &[Outage {
    start_s: 120.0,
    duration_s: 30.0,
}];

/// A window `[start_s, start_s + duration_s)` in which no USBL fix arrives.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Outage {
    /// Start of the outage, s since mission start.
    pub start_s: f64,
    /// Duration of the outage, s.
    pub duration_s: f64,
}

impl Outage {
    /// Validate and build an outage window (errors name `outage`).
    pub fn new(start_s: f64, duration_s: f64) -> Result<Self> {
        Self::named("outage", start_s, duration_s)
    }

    /// Validate and build a list of `(start_s, duration_s)` windows; the error names the
    /// window `{name}[i]` (e.g. `outages[0]`, `scenario.mc_outages[1]`). The one check of the
    /// outage rules.
    pub fn list(name: &str, windows: &[(f64, f64)]) -> Result<Vec<Self>> {
        windows
            .iter()
            .enumerate()
            .map(|(i, &(s, d))| Self::named(&format!("{name}[{i}]"), s, d))
            .collect()
    }

    fn named(name: &str, start_s: f64, duration_s: f64) -> Result<Self> {
        if !start_s.is_finite() || start_s < 0.0 {
            return Err(NanoauvError::param(
                name,
                format!("start_s must be finite and >= 0 s, got {start_s}"),
            ));
        }
        if !duration_s.is_finite() || duration_s < 0.0 {
            return Err(NanoauvError::param(
                name,
                format!("duration_s must be finite and >= 0 s, got {duration_s}"),
            ));
        }
        Ok(Outage {
            start_s,
            duration_s,
        })
    }

    /// True if `t` lies inside the window.
    #[inline]
    pub fn contains(&self, t: f64) -> bool {
        t >= self.start_s && t < self.start_s + self.duration_s
    }
}

/// True if `t` lies in any of the outage windows.
#[inline]
pub fn in_outage(outages: &[Outage], t: f64) -> bool {
    outages.iter().any(|o| o.contains(t))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outage_list_names_the_window() {
        let ok = Outage::list("outages", &[(120.0, 30.0), (0.0, 0.0)]).unwrap();
        assert_eq!(ok[0], DEFAULT_OUTAGES[0]);
        let e = Outage::list("outages", &[(1.0, 2.0), (5.0, -1.0)]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid parameter `outages[1]`: duration_s must be finite and >= 0 s, got -1"
        );
        assert!(Outage::list("o", &[(f64::NAN, 1.0)]).is_err());
        assert!(in_outage(DEFAULT_OUTAGES, 120.0) && !in_outage(DEFAULT_OUTAGES, 150.0));
    }
}
