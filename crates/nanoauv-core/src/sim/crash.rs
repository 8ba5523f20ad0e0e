//! The crash and goal tests of a run (paper section "Results": a run fails when the goal is not
//! reached or the filter diverges; our reading in `docs/models.md` §7.3, "Crash constraint").
//!
//! A crash is a *result* ([`CrashReason`]), not an error. After the measurement and time
//! updates of a step, in this order:
//! 1. a filter divergence (non-finite state, covariance not positive definite) stops the run;
//! 2. a non-finite estimate, or one farther than `sim.max_estimate_error` from the truth;
//! 3. with `sim.depth_crash`, a track mission above `sim.min_depth` or below `sim.max_depth`;
//!
//! then, after the truth is integrated, a non-finite truth, and at the time limit a track
//! mission without a duration cap has timed out. The goal is reached when a track mission ends
//! without a crash, its planner finished, within `planner.goal_radius` of the final waypoint.

use crate::math::Vec3;
use crate::nav::Divergence;
use crate::sim::config::SimParams;
use crate::sim::metrics::CrashReason;
use crate::vehicle::RigidBodyState;

/// The crash test after a step's filter updates. `divergence` is the first divergence the
/// filter reported; `estimate_n` is the estimated position (`None` for truth navigation, which
/// cannot diverge), `true_n` the true one.
#[inline]
pub(crate) fn step_crash(
    divergence: Option<Divergence>,
    estimate_n: Option<&Vec3>,
    true_n: &Vec3,
    sim: &SimParams,
    is_static: bool,
) -> Option<CrashReason> {
    if let Some(d) = divergence {
        return Some(match d {
            Divergence::NonFinite => CrashReason::NonFiniteState,
            Divergence::NotPositiveDefinite => CrashReason::CovarianceNotPositiveDefinite,
        });
    }
    if let Some(est) = estimate_n {
        let finite = est.iter().all(|x| x.is_finite());
        if !finite || (est - true_n).norm() > sim.max_estimate_error {
            return Some(if finite {
                CrashReason::EstimateDiverged
            } else {
                CrashReason::NonFiniteState
            });
        }
    }
    if sim.depth_crash && !is_static && true_n.z < sim.min_depth {
        Some(CrashReason::TooShallow)
    } else if sim.depth_crash && !is_static && true_n.z > sim.max_depth {
        Some(CrashReason::TooDeep)
    } else {
        None
    }
}

/// True if the integrated truth (position and velocities) is finite.
#[inline]
pub(crate) fn truth_is_finite(s: &RigidBodyState) -> bool {
    s.pos_n.iter().chain(s.nu.iter()).all(|x| x.is_finite())
}

/// The crash of a run that reached its time limit: a track mission without a duration cap has
/// timed out (the goal was not reached within `sim.timeout_factor` x the nominal duration).
#[inline]
pub(crate) fn time_limit_crash(is_static: bool, duration_capped: bool) -> Option<CrashReason> {
    if !is_static && !duration_capped {
        Some(CrashReason::Timeout)
    } else {
        None
    }
}

/// The goal test at the end of a run.
#[inline]
pub(crate) fn goal_reached(
    is_static: bool,
    crash: Option<CrashReason>,
    finished: bool,
    final_distance_m: f64,
    goal_radius_m: f64,
) -> bool {
    !is_static && crash.is_none() && finished && final_distance_m <= goal_radius_m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sim() -> SimParams {
        SimParams::default()
    }

    #[test]
    fn divergence_names_its_reason_first() {
        let p = Vec3::new(0.0, 0.0, 10.0);
        let far = Vec3::new(100.0, 0.0, 10.0);
        assert_eq!(
            step_crash(Some(Divergence::NonFinite), Some(&far), &p, &sim(), false),
            Some(CrashReason::NonFiniteState)
        );
        assert_eq!(
            step_crash(
                Some(Divergence::NotPositiveDefinite),
                Some(&p),
                &p,
                &sim(),
                false
            ),
            Some(CrashReason::CovarianceNotPositiveDefinite)
        );
    }

    #[test]
    fn estimate_error_over_the_limit_or_non_finite() {
        let p = Vec3::new(0.0, 0.0, 10.0);
        let s = sim();
        assert_eq!(s.max_estimate_error, 50.0);
        let near = Vec3::new(49.9, 0.0, 10.0);
        let far = Vec3::new(0.0, 50.1, 10.0);
        let nan = Vec3::new(f64::NAN, 0.0, 10.0);
        assert_eq!(step_crash(None, Some(&near), &p, &s, false), None);
        assert_eq!(
            step_crash(None, Some(&far), &p, &s, false),
            Some(CrashReason::EstimateDiverged)
        );
        assert_eq!(
            step_crash(None, Some(&nan), &p, &s, false),
            Some(CrashReason::NonFiniteState)
        );
        // Truth navigation has no estimate to diverge.
        assert_eq!(step_crash(None, None, &p, &s, false), None);
    }

    #[test]
    fn depth_envelope_only_when_switched_on_and_moving() {
        let mut s = sim();
        let shallow = Vec3::new(0.0, 0.0, 0.1);
        let deep = Vec3::new(0.0, 0.0, 250.0);
        assert_eq!(step_crash(None, None, &shallow, &s, false), None);
        s.depth_crash = true;
        assert_eq!(
            step_crash(None, None, &shallow, &s, false),
            Some(CrashReason::TooShallow)
        );
        assert_eq!(
            step_crash(None, None, &deep, &s, false),
            Some(CrashReason::TooDeep)
        );
        assert_eq!(step_crash(None, None, &deep, &s, true), None);
    }

    #[test]
    fn goal_time_limit_and_truth() {
        assert!(goal_reached(false, None, true, 1.0, 2.0));
        assert!(!goal_reached(false, None, true, 2.5, 2.0));
        assert!(!goal_reached(false, None, false, 1.0, 2.0));
        assert!(!goal_reached(
            false,
            Some(CrashReason::TooDeep),
            true,
            1.0,
            2.0
        ));
        assert!(!goal_reached(true, None, true, 0.0, 2.0));
        assert_eq!(time_limit_crash(false, false), Some(CrashReason::Timeout));
        assert_eq!(time_limit_crash(false, true), None);
        assert_eq!(time_limit_crash(true, false), None);
        let mut s = RigidBodyState {
            pos_n: Vec3::zeros(),
            q: crate::math::quat_from_euler(&Vec3::zeros()),
            nu: crate::math::Vec6::zeros(),
        };
        assert!(truth_is_finite(&s));
        s.nu[4] = f64::INFINITY;
        assert!(!truth_is_finite(&s));
    }
}
