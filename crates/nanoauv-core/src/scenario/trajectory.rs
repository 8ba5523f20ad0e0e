//! Built-in reference trajectories and user waypoint lists (NED, metres).
//!
//! All built-ins start at eta1 = [0, 0, 10] m heading north (psi = 0) and are flown at the nominal
//! cruise speed (0.5 m/s) with a 5 m Dubins turning radius. Waypoints (n, e, d):
//!
//! * `spiral`: a contracting, descending spiral, 1.5 turns clockwise (seen from above) about
//!   (0, 22) with radius 22 - k m and depth 10 + k m at the k-th waypoint, k = 1..12, 45 deg apart.
//! * `zigzag`: northward zig-zag with +-10 m lateral excursions every 20 m and depth
//!   alternating between 10 and 14 m.
//! * `lawnmower`: three 32 m east-west rows spaced 12 m, at 12 m depth.

use crate::error::{NanoauvError, Result};
use crate::math::Vec3;

/// A mission: start pose and waypoints (the last is the goal).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Name (`spiral`, `zigzag`, `lawnmower` or `custom`).
    pub name: String,
    /// Stable id used to separate random streams between trajectories.
    pub id: u32,
    /// Start position, NED, m.
    pub start_n: Vec3,
    /// Start heading, rad.
    pub start_psi: f64,
    /// Waypoints, NED, m.
    pub waypoints: Vec<Vec3>,
}

const SPIRAL: [[f64; 3]; 12] = [
    [14.85, 7.15, 11.0],
    [20.0, 22.0, 12.0],
    [13.44, 35.44, 13.0],
    [0.0, 40.0, 14.0],
    [-12.02, 34.02, 15.0],
    [-16.0, 22.0, 16.0],
    [-10.61, 11.39, 17.0],
    [0.0, 8.0, 18.0],
    [9.19, 12.81, 19.0],
    [12.0, 22.0, 20.0],
    [7.78, 29.78, 21.0],
    [0.0, 32.0, 22.0],
];

const ZIGZAG: [[f64; 3]; 6] = [
    [15.0, 0.0, 10.0],
    [35.0, 10.0, 14.0],
    [55.0, -10.0, 10.0],
    [75.0, 10.0, 14.0],
    [95.0, -10.0, 10.0],
    [115.0, 0.0, 12.0],
];

const LAWNMOWER: [[f64; 3]; 6] = [
    [10.0, 0.0, 12.0],
    [10.0, 32.0, 12.0],
    [22.0, 32.0, 12.0],
    [22.0, 0.0, 12.0],
    [34.0, 0.0, 12.0],
    [34.0, 32.0, 12.0],
];

/// The start point of every built-in mission and of user waypoint lists, NED, m.
pub const START_POSITION_N: [f64; 3] = [0.0, 0.0, 10.0];
/// The start heading of every built-in mission and of user waypoint lists (north), rad.
pub const START_HEADING: f64 = 0.0;

/// The built-in trajectories: name, random-stream id and waypoints.
const BUILTINS: [(&str, u32, &[[f64; 3]]); 3] = [
    ("spiral", 1, &SPIRAL),
    ("zigzag", 2, &ZIGZAG),
    ("lawnmower", 3, &LAWNMOWER),
];

const BUILTIN_NAMES: [&str; BUILTINS.len()] = {
    let mut names = [""; BUILTINS.len()];
    let mut i = 0;
    while i < BUILTINS.len() {
        names[i] = BUILTINS[i].0;
        i += 1;
    }
    names
};

/// Names of the built-in trajectories.
pub fn builtin_names() -> &'static [&'static str] {
    &BUILTIN_NAMES
}

fn from_table(name: &str, id: u32, table: &[[f64; 3]]) -> Trajectory {
    Trajectory {
        name: name.to_string(),
        id,
        start_n: Vec3::from(START_POSITION_N),
        start_psi: START_HEADING,
        waypoints: table.iter().map(|w| Vec3::new(w[0], w[1], w[2])).collect(),
    }
}

impl Trajectory {
    /// A built-in trajectory by name.
    pub fn builtin(name: &str) -> Result<Self> {
        match BUILTINS.iter().find(|(n, _, _)| *n == name) {
            Some((n, id, table)) => Ok(from_table(n, *id, table)),
            None => Err(NanoauvError::UnknownName {
                kind: "trajectory".into(),
                name: name.into(),
                allowed: builtin_names().join(", "),
            }),
        }
    }

    /// A user trajectory from NED waypoints, flown from the standard start
    /// ([`START_POSITION_N`], heading [`START_HEADING`]); validated as in [`Trajectory::custom`].
    pub fn custom_from_start(
        waypoints: &[[f64; 3]],
        min_depth: f64,
        max_depth: f64,
    ) -> Result<Self> {
        Self::custom(
            waypoints,
            Vec3::from(START_POSITION_N),
            START_HEADING,
            min_depth,
            max_depth,
        )
    }

    /// A user trajectory from NED waypoints; the vehicle starts at `start_n` heading `start_psi`.
    /// Every coordinate must be finite and every depth inside `[min_depth, max_depth]`.
    pub fn custom(
        waypoints: &[[f64; 3]],
        start_n: Vec3,
        start_psi: f64,
        min_depth: f64,
        max_depth: f64,
    ) -> Result<Self> {
        if waypoints.is_empty() {
            return Err(NanoauvError::param(
                "trajectory",
                "needs at least one waypoint (array of shape (k, 3), k >= 1)",
            ));
        }
        for (i, w) in waypoints.iter().enumerate() {
            if w.iter().any(|x| !x.is_finite()) {
                return Err(NanoauvError::param(
                    "trajectory",
                    format!("waypoint {i} is not finite: {w:?}"),
                ));
            }
            if w[2] < min_depth || w[2] > max_depth {
                return Err(NanoauvError::param(
                    "trajectory",
                    format!(
                        "waypoint {i} depth {} m outside the envelope [{min_depth}, {max_depth}] m",
                        w[2]
                    ),
                ));
            }
        }
        Ok(Trajectory {
            name: "custom".into(),
            id: 0,
            start_n,
            start_psi,
            waypoints: waypoints
                .iter()
                .map(|w| Vec3::new(w[0], w[1], w[2]))
                .collect(),
        })
    }

    /// The waypoints as plain rows.
    pub fn waypoint_rows(&self) -> Vec<[f64; 3]> {
        self.waypoints.iter().map(|w| [w.x, w.y, w.z]).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_exist_and_unknown_fails() {
        for n in builtin_names() {
            let t = Trajectory::builtin(n).unwrap();
            assert_eq!(t.start_n, Vec3::new(0.0, 0.0, 10.0));
            assert!(t.waypoints.len() >= 5);
            assert_eq!(&t.name, n);
        }
        assert_eq!(builtin_names(), ["spiral", "zigzag", "lawnmower"]);
        let ids: Vec<u32> = builtin_names()
            .iter()
            .map(|n| Trajectory::builtin(n).unwrap().id)
            .collect();
        assert_eq!(ids, [1, 2, 3]);
        assert!(matches!(
            Trajectory::builtin("circle"),
            Err(NanoauvError::UnknownName { .. })
        ));
    }

    #[test]
    fn custom_validates() {
        let s = Vec3::new(0.0, 0.0, 10.0);
        assert!(Trajectory::custom(&[], s, 0.0, 0.5, 200.0).is_err());
        assert!(Trajectory::custom(&[[1.0, f64::NAN, 3.0]], s, 0.0, 0.5, 200.0).is_err());
        assert!(Trajectory::custom(&[[1.0, 1.0, 300.0]], s, 0.0, 0.5, 200.0).is_err());
        assert!(Trajectory::custom(&[[10.0, 1.0, 12.0]], s, 0.0, 0.5, 200.0).is_ok());
    }
}
