//! Integration tests across modules: the closed GNC loop on ground truth and with the filters.

use nanoauv_core::scenario::{builtin_names, Trajectory};
use nanoauv_core::sim::{run, LoopMode, Mission, Navigation, Prepared, RunOptions, SimConfig};

fn prep() -> Prepared {
    Prepared::new(SimConfig::default()).unwrap()
}

#[test]
fn truth_navigation_reaches_every_goal_with_small_tracking_error() {
    let prep = prep();
    for name in builtin_names() {
        let mission = Mission::Track(Trajectory::builtin(name).unwrap());
        for seed in 0..10 {
            let opts = RunOptions {
                seed,
                ..RunOptions::default()
            };
            let s = run(&prep, &mission, &opts, None, None).unwrap();
            println!(
                "{name:10} seed {seed}: goal {} max {:.3} rms {:.3} t {:.0}/{:.0} final {:.2} crash {:?}",
                s.goal_reached, s.max_tracking_error_m, s.rms_tracking_error_m, s.sim_time_s, s.nominal_duration_s, s.final_distance_m, s.crash_reason
            );
            assert!(!s.crashed, "{name} seed {seed}: {:?}", s.crash_reason);
            assert!(s.goal_reached, "{name} seed {seed}");
            assert!(
                s.max_tracking_error_m < 1.0,
                "{name} seed {seed}: {}",
                s.max_tracking_error_m
            );
        }
    }
}

#[test]
fn nominal_durations_are_within_the_design_window() {
    let prep = prep();
    for name in builtin_names() {
        let mission = Mission::Track(Trajectory::builtin(name).unwrap());
        let opts = RunOptions {
            noise: false,
            current: false,
            mismatch: false,
            ..RunOptions::default()
        };
        let s = run(&prep, &mission, &opts, None, None).unwrap();
        assert!(
            (250.0..=400.0).contains(&s.nominal_duration_s),
            "{name}: {}",
            s.nominal_duration_s
        );
    }
}
