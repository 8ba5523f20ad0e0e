//! Waypoint planner (paper section "Path Planning"): a Dubins shortest path in the horizontal
//! plane from the current ESTIMATED pose to the next waypoint, the depth reference linear in the
//! along-path arc length from the depth at planning time to the waypoint's depth, constant
//! planned surge speed. The next leg is planned when the along-path coordinate reaches the end of
//! the current path.
//!
//! Goal heading at an intermediate waypoint i, set by [`PlannerParams::bisector_heading`]: by
//! default (false, the paper profile) the direction of the outgoing leg, from waypoint i to
//! waypoint i+1; with true (the extended profile) the bisector of the incoming leg (from waypoint
//! i-1, or from the planning start position for the first waypoint) and the outgoing leg. At the
//! last waypoint, in both cases, the direction of the incoming leg (from waypoint i-1, or from the
//! planning start position if there is only one waypoint). See docs/models.md §5.1 "Dubins
//! planner".
//!
//! Signs: `cross_track` `+` = vehicle right (starboard side) of the path; `vertical_error` `+` =
//! vehicle deeper than the reference; `path_pitch` (flight-path angle) `+` = climbing,
//! `path_pitch = -atan(d(depth)/ds)`.

use super::dubins::{DubinsPath, Pose2, Projection};
use crate::error::{check_positive, NanoauvError, Result};
use crate::math::Vec3;

/// Planner parameters.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerParams {
    /// Planned (constant) surge speed [m/s] (default 0.5).
    #[schemars(extend("x-unit" = "m/s"), transform = crate::error::schema_positive)]
    pub cruise_speed: f64,
    /// Minimum turning radius of the Dubins paths [m] (default 5).
    #[schemars(extend("x-unit" = "m"), transform = crate::error::schema_positive)]
    pub turning_radius: f64,
    /// Radius around the final waypoint within which the goal counts as reached [m]
    /// (default 10, our choice; docs/models.md §5.1 "Dubins planner"); see
    /// [`WaypointPlanner::goal_reached`].
    #[schemars(extend("x-unit" = "m"), transform = crate::error::schema_positive)]
    pub goal_radius: f64,
    /// Goal heading at an intermediate waypoint: the bisector of the incoming and outgoing legs
    /// (true, the extended profile) or the direction of the outgoing leg (default false, the
    /// paper profile: the paper plans a Dubins path to "the next waypoint" and gives no heading).
    pub bisector_heading: bool,
}

impl Default for PlannerParams {
    fn default() -> Self {
        PlannerParams {
            cruise_speed: 0.5,
            turning_radius: 5.0,
            goal_radius: 10.0,
            bisector_heading: false,
        }
    }
}

impl PlannerParams {
    /// Validate; errors name `{prefix}.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_positive(&format!("{prefix}.cruise_speed"), self.cruise_speed)?;
        check_positive(&format!("{prefix}.turning_radius"), self.turning_radius)?;
        check_positive(&format!("{prefix}.goal_radius"), self.goal_radius)?;
        Ok(())
    }
}

/// Reference handed to guidance and to the metrics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathReference {
    /// Closest path point (NED) [m]; its depth is the depth reference there.
    pub pos_n: Vec3,
    /// Horizontal path angle (NED heading of the tangent) [rad].
    pub path_angle: f64,
    /// Flight-path angle [rad], `+` = climbing.
    pub path_pitch: f64,
    /// Horizontal cross-track error [m], `+` = vehicle right of the path.
    pub cross_track: f64,
    /// Vertical error [m], `+` = vehicle deeper than the reference.
    pub vertical_error: f64,
    /// Planned surge speed [m/s].
    pub speed: f64,
    /// True once the last path has been completed.
    pub finished: bool,
    /// Index of the waypoint currently steered to (== number of waypoints when finished).
    pub leg: usize,
    /// Along-path arc length of the closest point [m].
    pub s: f64,
    /// Length of the current path [m].
    pub path_length: f64,
    /// Signed horizontal curvature of the path at the closest point [1/m], `+` = starboard turn;
    /// times the speed it is the yaw-rate feed-forward of the controller.
    pub curvature: f64,
}

/// Current leg: horizontal Dubins path plus linear depth profile.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Leg {
    path: DubinsPath,
    depth_start: f64,
    depth_goal: f64,
}

impl Leg {
    fn depth_at(&self, s: f64) -> f64 {
        let l = self.path.length();
        if l > 0.0 {
            self.depth_start + (self.depth_goal - self.depth_start) * (s / l).clamp(0.0, 1.0)
        } else {
            self.depth_goal
        }
    }
    fn path_pitch(&self) -> f64 {
        let l = self.path.length();
        if l > 0.0 {
            -((self.depth_goal - self.depth_start) / l).atan()
        } else {
            0.0
        }
    }
}

/// Waypoint planner (see module docs). Allocation-free per step.
#[derive(Debug, Clone, PartialEq)]
pub struct WaypointPlanner {
    params: PlannerParams,
    waypoints: Vec<Vec3>,
    leg_index: usize,
    leg: Option<Leg>,
    s: f64,
    finished: bool,
}

/// Along-path tolerance at which the end of a path counts as reached [m].
const END_TOL: f64 = 1e-9;

impl WaypointPlanner {
    /// New planner over `waypoints` (NED, including the final goal; at least one, finite).
    pub fn new(params: &PlannerParams, waypoints: &[Vec3]) -> Result<Self> {
        params.validate("planner")?;
        if waypoints.is_empty() {
            return Err(NanoauvError::param(
                "planner.waypoints",
                "need at least one waypoint",
            ));
        }
        for (i, w) in waypoints.iter().enumerate() {
            if !w.iter().all(|v| v.is_finite()) {
                return Err(NanoauvError::param(
                    format!("planner.waypoints[{i}]"),
                    "must be finite",
                ));
            }
        }
        Ok(WaypointPlanner {
            params: params.clone(),
            waypoints: waypoints.to_vec(),
            leg_index: 0,
            leg: None,
            s: 0.0,
            finished: false,
        })
    }

    /// Parameters.
    pub fn params(&self) -> &PlannerParams {
        &self.params
    }
    /// Waypoints.
    pub fn waypoints(&self) -> &[Vec3] {
        &self.waypoints
    }
    /// Index of the waypoint currently steered to.
    pub fn leg(&self) -> usize {
        self.leg_index
    }
    /// True once the last path has been completed.
    pub fn finished(&self) -> bool {
        self.finished
    }
    /// The current horizontal path (None before the first `update`).
    pub fn current_path(&self) -> Option<&DubinsPath> {
        self.leg.as_ref().map(|l| &l.path)
    }
    /// Whether `pos_n` is within `goal_radius` (3D) of the final waypoint.
    pub fn goal_reached(&self, pos_n: &Vec3) -> bool {
        self.waypoints
            .last()
            .is_some_and(|g| (pos_n - g).norm() <= self.params.goal_radius)
    }
    /// Restart the mission from the first waypoint.
    pub fn reset(&mut self) {
        self.leg_index = 0;
        self.leg = None;
        self.s = 0.0;
        self.finished = false;
    }

    /// Goal heading at waypoint `i` (see module docs); `from` is the planning start position.
    fn goal_heading(&self, i: usize, from_n: f64, from_e: f64) -> f64 {
        let w = &self.waypoints;
        let dir = |a: (f64, f64), b: (f64, f64)| {
            let (dn, de) = (b.0 - a.0, b.1 - a.1);
            if dn * dn + de * de > 1e-18 {
                Some(de.atan2(dn))
            } else {
                None
            }
        };
        let here = (w[i].x, w[i].y);
        let incoming = if i > 0 {
            dir((w[i - 1].x, w[i - 1].y), here)
        } else {
            dir((from_n, from_e), here)
        };
        let outgoing = if i + 1 < w.len() {
            dir(here, (w[i + 1].x, w[i + 1].y))
        } else {
            None
        };
        match (incoming, outgoing) {
            // Bisector of the incoming and outgoing legs: the tangent of a smooth curve through
            // the waypoints, so a chain of waypoints on a circle is flown as (nearly) that circle
            // instead of S-bends or loops around each waypoint.
            (Some(a), Some(b)) if self.params.bisector_heading => {
                let (sy, cx) = (a.sin() + b.sin(), a.cos() + b.cos());
                if sy * sy + cx * cx > 1e-6 {
                    return sy.atan2(cx);
                }
                return b;
            }
            (_, Some(b)) => return b,
            (Some(a), None) => return a,
            (None, None) => {}
        }
        dir((from_n, from_e), here).unwrap_or(0.0)
    }

    fn plan(&mut self, pos_n: &Vec3, psi: f64) -> Result<()> {
        let i = self.leg_index;
        let wp = self.waypoints[i];
        let goal = Pose2::new(wp.x, wp.y, self.goal_heading(i, pos_n.x, pos_n.y));
        let path = DubinsPath::shortest(
            Pose2::new(pos_n.x, pos_n.y, psi),
            goal,
            self.params.turning_radius,
        )?;
        self.leg = Some(Leg {
            path,
            depth_start: pos_n.z,
            depth_goal: wp.z,
        });
        self.s = 0.0;
        Ok(())
    }

    /// The reference at the projection `pr` onto the current leg whose path pose
    /// (`pose_at(pr.s)`) is `p`.
    fn reference(&self, pr: &Projection, p: &Pose2, pos_n: &Vec3) -> PathReference {
        let leg = self.leg.as_ref().expect("a leg is planned");
        let d_ref = leg.depth_at(pr.s);
        PathReference {
            pos_n: Vec3::new(p.n, p.e, d_ref),
            path_angle: pr.path_angle,
            path_pitch: leg.path_pitch(),
            cross_track: pr.cross_track,
            vertical_error: pos_n.z - d_ref,
            speed: self.params.cruise_speed,
            finished: self.finished,
            leg: self.leg_index,
            s: pr.s,
            path_length: leg.path.length(),
            curvature: leg.path.curvature_at(pr.s),
        }
    }

    /// Advance the planner with the estimated position and heading and return the reference.
    /// Plans the first leg on the first call; moves to the next waypoint (replanning from the
    /// given pose) when the projection reaches the end of the current path.
    ///
    /// Non-finite input leaves the planner state unchanged and returns a neutral reference
    /// (zero errors, path angle of the current path at the last `s`); see [`Self::try_update`].
    pub fn update(&mut self, est_pos_n: &Vec3, est_psi: f64) -> PathReference {
        match self.try_update(est_pos_n, est_psi) {
            Ok(r) => r,
            Err(_) => self.neutral_reference(),
        }
    }

    fn neutral_reference(&self) -> PathReference {
        let (pos_n, path_angle, path_pitch, path_length) = match &self.leg {
            Some(leg) => {
                let p = leg.path.pose_at(self.s);
                let pa = crate::math::wrap_pi(p.psi);
                (
                    Vec3::new(p.n, p.e, leg.depth_at(self.s)),
                    pa,
                    leg.path_pitch(),
                    leg.path.length(),
                )
            }
            None => (self.waypoints[0], 0.0, 0.0, 0.0),
        };
        PathReference {
            pos_n,
            path_angle,
            path_pitch,
            cross_track: 0.0,
            vertical_error: 0.0,
            speed: self.params.cruise_speed,
            finished: self.finished,
            leg: self.leg_index,
            s: self.s,
            path_length,
            curvature: 0.0,
        }
    }

    /// As [`Self::update`], but errors for non-finite input.
    pub fn try_update(&mut self, est_pos_n: &Vec3, est_psi: f64) -> Result<PathReference> {
        if !(est_pos_n.iter().all(|v| v.is_finite()) && est_psi.is_finite()) {
            return Err(NanoauvError::param(
                "planner.update",
                "estimated pose must be finite",
            ));
        }
        if self.leg.is_none() {
            self.plan(est_pos_n, est_psi)?;
        }
        loop {
            let path = &self.leg.as_ref().expect("planned above").path;
            let (pr, p) = path.project_pose(est_pos_n.x, est_pos_n.y, self.s);
            let length = path.length();
            self.s = pr.s;
            if self.finished || pr.s < length - END_TOL {
                return Ok(self.reference(&pr, &p, est_pos_n));
            }
            // End of the current path reached.
            if self.leg_index + 1 >= self.waypoints.len() {
                self.finished = true;
                self.leg_index = self.waypoints.len();
                return Ok(self.reference(&pr, &p, est_pos_n));
            }
            self.leg_index += 1;
            self.plan(est_pos_n, est_psi)?;
        }
    }

    /// Total length [m] of the chain of Dubins paths from `start` through all waypoints (each
    /// arriving with its goal heading), for the nominal mission duration `length / cruise_speed`.
    pub fn nominal_length(&self, start: Pose2) -> Result<f64> {
        let mut pose = start;
        let mut total = 0.0;
        for (i, w) in self.waypoints.iter().enumerate() {
            let goal = Pose2::new(w.x, w.y, self.goal_heading(i, pose.n, pose.e));
            total += DubinsPath::shortest(pose, goal, self.params.turning_radius)?.length();
            pose = goal;
        }
        Ok(total)
    }

    /// Independent projection of a (true) position onto the CURRENT path, for metrics: returns
    /// the 3D distance to the closest path point (horizontal global closest point, depth
    /// reference there), that point, and the path heading there. `s_hint` is read and updated
    /// (ties are broken towards it). Before the first `update` there is no path: returns
    /// `(0, true_pos_n, 0)`.
    pub fn distance_to_path(&self, true_pos_n: &Vec3, s_hint: &mut f64) -> (f64, Vec3, f64) {
        match &self.leg {
            None => (0.0, *true_pos_n, 0.0),
            Some(leg) => {
                let (pr, p) = leg
                    .path
                    .project_global_pose(true_pos_n.x, true_pos_n.y, *s_hint);
                *s_hint = pr.s;
                let c = Vec3::new(p.n, p.e, leg.depth_at(pr.s));
                ((true_pos_n - c).norm(), c, pr.path_angle)
            }
        }
    }

    /// Full [`PathReference`] of an arbitrary position on the current path without changing the
    /// planner state (local projection near `hint`, which is updated). None before the first
    /// `update`.
    pub fn reference_for(&self, pos_n: &Vec3, hint: &mut f64) -> Option<PathReference> {
        let leg = self.leg.as_ref()?;
        let (pr, p) = leg.path.project_pose(pos_n.x, pos_n.y, *hint);
        *hint = pr.s;
        Some(self.reference(&pr, &p, pos_n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gnc::alos::{AlosGuidance, AlosParams};
    use crate::math::wrap_pi;

    fn zigzag() -> Vec<Vec3> {
        vec![
            Vec3::new(30.0, 15.0, 12.0),
            Vec3::new(60.0, -15.0, 14.0),
            Vec3::new(90.0, 15.0, 12.0),
            Vec3::new(120.0, 0.0, 10.0),
        ]
    }

    #[test]
    fn kinematic_vehicle_visits_all_waypoints() {
        let wps = zigzag();
        let mut pl = WaypointPlanner::new(&PlannerParams::default(), &wps).unwrap();
        let mut g = AlosGuidance::new(&AlosParams::default()).unwrap();
        let (dt, tau) = (0.05, 1.0);
        let mut pos = Vec3::new(0.0, 0.0, 10.0);
        let mut psi = 0.0f64;
        let mut theta = 0.0f64;
        let (beta, alpha) = (0.1, 0.02); // constant crab angle and angle of attack
        let mut closest = vec![f64::INFINITY; wps.len()];
        let mut max_xt: f64 = 0.0;
        let mut max_ve: f64 = 0.0;
        let mut legs_seen = vec![false; wps.len() + 1];
        let nominal = pl.nominal_length(Pose2::new(0.0, 0.0, 0.0)).unwrap();
        let mut t = 0.0;
        let mut hint = 0.0;
        while t < 2000.0 {
            let r = pl.update(&pos, psi);
            legs_seen[r.leg] = true;
            if r.finished {
                break;
            }
            if t > 60.0 {
                max_xt = max_xt.max(r.cross_track.abs());
                max_ve = max_ve.max(r.vertical_error.abs());
            }
            let (d, _, _) = pl.distance_to_path(&pos, &mut hint);
            assert!(d <= (r.cross_track.powi(2) + r.vertical_error.powi(2)).sqrt() + 1e-9);
            let psi_d = g.heading(r.path_angle, r.cross_track, r.speed, beta, dt);
            let th_d = g.pitch(r.path_pitch, r.vertical_error, r.speed, alpha, dt);
            psi += dt * wrap_pi(psi_d - psi) / tau;
            theta += dt * (th_d - theta) / tau;
            let u = r.speed;
            let gamma = theta - alpha;
            pos.x += dt * u * gamma.cos() * (psi + beta).cos();
            pos.y += dt * u * gamma.cos() * (psi + beta).sin();
            pos.z += -dt * u * gamma.sin();
            for (i, w) in wps.iter().enumerate() {
                closest[i] = closest[i].min((pos - w).norm());
            }
            t += dt;
        }
        eprintln!("planner: t {t:.1} s nominal {:.1} s, closest {closest:?}, max xt {max_xt:.3} ve {max_ve:.3}", nominal / 0.5);
        assert!(pl.finished(), "not finished after {t} s, leg {}", pl.leg());
        assert!(legs_seen.iter().all(|b| *b), "{legs_seen:?}");
        for (i, c) in closest.iter().enumerate() {
            assert!(*c < 1.0, "waypoint {i} missed by {c} m");
        }
        assert!(pl.goal_reached(&pos));
        assert!(max_xt < 1.0 && max_ve < 0.5, "xt {max_xt} ve {max_ve}");
        // Mission time close to the nominal duration.
        let t_nom = nominal / 0.5;
        assert!((t - t_nom).abs() < 0.1 * t_nom, "t {t} nominal {t_nom}");
        // Once finished it stays finished.
        assert!(pl.update(&pos, psi).finished);
    }

    #[test]
    fn reference_signs_and_depth_profile() {
        let wps = vec![Vec3::new(100.0, 0.0, 0.0), Vec3::new(200.0, 0.0, 0.0)];
        let mut pl = WaypointPlanner::new(&PlannerParams::default(), &wps).unwrap();
        // Straight north from depth 10 to 0: climbing.
        let r = pl.update(&Vec3::new(0.0, 0.0, 10.0), 0.0);
        assert!((r.path_length - 100.0).abs() < 1e-9);
        assert!((r.path_pitch - 0.1f64.atan()).abs() < 1e-12);
        // The guidance projection is local (window around the last s): walk there.
        for k in 0..50 {
            pl.update(&Vec3::new(k as f64, 1.0, 8.0), 0.0);
        }
        let r = pl.update(&Vec3::new(50.0, 2.0, 6.0), 0.0);
        assert!((r.cross_track - 2.0).abs() < 1e-9, "{r:?}"); // east of a north path = right
        assert!((r.pos_n.z - 5.0).abs() < 1e-9);
        assert!((r.vertical_error - 1.0).abs() < 1e-9); // deeper than the reference
        assert_eq!(r.leg, 0);
        for k in 50..100 {
            pl.update(&Vec3::new(k as f64, 0.0, 0.0), 0.0);
        }
        let r = pl.update(&Vec3::new(100.5, 0.0, 0.0), 0.0);
        assert_eq!(r.leg, 1);
        for k in 101..200 {
            pl.update(&Vec3::new(k as f64, 0.0, 0.0), 0.0);
        }
        assert!(!r.finished);
        let r = pl.update(&Vec3::new(200.5, 0.0, 0.0), 0.0);
        assert!(r.finished && pl.finished());
    }

    #[test]
    fn validation() {
        assert!(WaypointPlanner::new(&PlannerParams::default(), &[]).is_err());
        let err = WaypointPlanner::new(&PlannerParams::default(), &[Vec3::new(f64::NAN, 0.0, 0.0)])
            .unwrap_err()
            .to_string();
        assert!(err.contains("planner.waypoints[0]"), "{err}");
        let p = PlannerParams {
            turning_radius: 0.0,
            ..Default::default()
        };
        assert!(p
            .validate("planner")
            .unwrap_err()
            .to_string()
            .contains("planner.turning_radius"));
        let mut pl = WaypointPlanner::new(&PlannerParams::default(), &zigzag()).unwrap();
        assert!(pl.try_update(&Vec3::new(f64::NAN, 0.0, 0.0), 0.0).is_err());
        let r = pl.update(&Vec3::new(f64::NAN, 0.0, 0.0), 0.0);
        assert_eq!(r.cross_track, 0.0);
        assert_eq!(r.pos_n, zigzag()[0]);
        let s = serde_json::to_string(&PlannerParams::default()).unwrap();
        assert_eq!(
            serde_json::from_str::<PlannerParams>(&s).unwrap(),
            PlannerParams::default()
        );
    }
}
