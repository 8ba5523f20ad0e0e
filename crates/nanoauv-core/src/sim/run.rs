//! The run loop (docs/architecture.md §2 "One simulation step"): validate, build the run's
//! world ([`crate::sim::state`]), take steps ([`crate::sim::step`]) until the mission finishes,
//! crashes ([`crate::sim::crash`]) or runs out of time, and summarise the metrics.

use std::sync::atomic::{AtomicBool, Ordering};

use crate::error::{NanoauvError, Result};
use crate::sim::crash::goal_reached;
use crate::sim::log::RunLog;
use crate::sim::metrics::{MetricAccumulator, RunSummary};
use crate::sim::options::{Mission, RunOptions};
use crate::sim::prepared::Prepared;
use crate::sim::state::RunState;
use crate::sim::step::Flow;

/// Simulate one mission. `log`, when given, receives every table; `cancel` stops the run early
/// with [`NanoauvError::Cancelled`].
pub fn run(
    prep: &Prepared,
    mission: &Mission,
    opts: &RunOptions,
    mut log: Option<&mut RunLog>,
    cancel: Option<&AtomicBool>,
) -> Result<RunSummary> {
    opts.validate()?;
    mission.validate()?;
    let mut s = RunState::new(prep, mission, opts)?;
    loop {
        if let Some(c) = cancel {
            if s.steps().is_multiple_of(1024) && c.load(Ordering::Relaxed) {
                return Err(NanoauvError::Cancelled);
            }
        }
        if s.step(log.as_deref_mut()) == Flow::Stop {
            break;
        }
    }
    Ok(s.summary())
}

impl RunState<'_> {
    /// The metrics of the finished run.
    fn summary(&self) -> RunSummary {
        let acc = &self.acc;
        let final_distance = (self.state.pos_n - self.final_wp).norm();
        RunSummary {
            goal_reached: goal_reached(
                self.is_static,
                self.crash,
                self.finished,
                final_distance,
                self.cfg().planner.goal_radius,
            ),
            final_distance_m: final_distance,
            max_tracking_error_m: acc.max_track,
            rms_tracking_error_m: MetricAccumulator::rms(acc.sum_sq_track, acc.n),
            rms_position_error_m: MetricAccumulator::rms(acc.sum_sq_pos, acc.n),
            rms_euler_error_deg: MetricAccumulator::rms(acc.sum_sq_euler_deg.iter().sum(), acc.n),
            crashed: self.crash.is_some(),
            crash_reason: self.crash,
            sim_time_s: self.t,
            nominal_duration_s: self.nominal_duration,
            samples: acc.n,
            sum_sq_position_error: acc.sum_sq_pos,
            sum_sq_euler_error: acc.sum_sq_euler_deg.iter().sum(),
            sum_sq_euler_error_axes: acc.sum_sq_euler_deg,
            max_rms_euler_angle_error_deg: acc
                .sum_sq_euler_deg
                .iter()
                .map(|s| MetricAccumulator::rms(*s, acc.n))
                .fold(0.0, f64::max),
            blocks: acc.blocks,
            consistency: acc.consistency,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Trajectory;
    use crate::sim::config::SimConfig;
    use crate::sim::metrics::CrashReason;
    use crate::sim::options::Navigation;

    #[test]
    fn a_capped_track_run_stops_at_its_duration_without_a_crash() {
        let prep = Prepared::new(SimConfig::default()).unwrap();
        let mission = Mission::Track(Trajectory::builtin("spiral").unwrap());
        let opts = RunOptions {
            navigation: Navigation::Sins,
            duration_s: Some(2.0),
            ..RunOptions::default()
        };
        let mut log = RunLog::default();
        let s = run(&prep, &mission, &opts, Some(&mut log), None).unwrap();
        assert_eq!(
            (s.samples, s.crash_reason, s.goal_reached),
            (200, None, false)
        );
        assert!((s.sim_time_s - 2.0).abs() < 1e-9);
        assert_eq!(log.truth.rows(), 200);
        // Without the cap the same mission, cut by a tiny timeout factor, times out.
        let mut cfg = SimConfig::default();
        cfg.sim.timeout_factor = 1.0;
        cfg.planner.cruise_speed = 5.0; // nominal duration ~ a tenth of the real one
        let prep = Prepared::new(cfg).unwrap();
        let s = run(&prep, &mission, &RunOptions::default(), None, None).unwrap();
        assert_eq!(s.crash_reason, Some(CrashReason::Timeout));
    }

    #[test]
    fn a_batch_step_does_not_allocate() {
        // architecture.md §3.4: without a log the loop allocates nothing per step, whichever
        // navigation runs. After the first 2 s (the first sensor samples and fixes), 158 s of
        // steps: every sensor, every filter update (MAINS model aiding at 1 Hz, USBL fixes,
        // depth), the USBL outage (120-150 s), planner legs, guidance and control.
        let prep = Prepared::new(SimConfig::default()).unwrap();
        let mission = Mission::Track(Trajectory::builtin("zigzag").unwrap());
        for navigation in Navigation::ALL {
            let opts = RunOptions {
                navigation,
                ..RunOptions::default()
            };
            let mut s = RunState::new(&prep, &mission, &opts).unwrap();
            for _ in 0..200 {
                assert_eq!(s.step(None), Flow::Continue);
            }
            let mut flows = Vec::with_capacity(15_800);
            let mut legs = Vec::with_capacity(15_800);
            let n = crate::nav::test_alloc::count_allocs(|| {
                for _ in 0..15_800 {
                    legs.push(s.last_leg);
                    flows.push(s.step(None));
                }
            });
            assert!(flows.iter().all(|f| *f == Flow::Continue), "{navigation:?}");
            assert!(legs.first() != legs.last(), "{navigation:?}: a leg switch");
            assert_eq!(n, 0, "{navigation:?}: allocations in 15800 steps");
        }
    }

    #[test]
    fn cancel_and_bad_options_are_errors() {
        let prep = Prepared::new(SimConfig::default()).unwrap();
        let mission = Mission::Track(Trajectory::builtin("zigzag").unwrap());
        let cancel = AtomicBool::new(true);
        let r = run(&prep, &mission, &RunOptions::default(), None, Some(&cancel));
        assert_eq!(r, Err(NanoauvError::Cancelled));
        let bad = RunOptions {
            params: [0.0, 0.0, 11.0, 0.0, 0.0],
            ..RunOptions::default()
        };
        assert!(run(&prep, &mission, &bad, None, None).is_err());
    }
}
