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

#[test]
fn lqr_closed_loop_is_stable_at_cruise_speed() {
    let prep = prep();
    let rho = prep.lqr.closed_loop_spectral_radius();
    assert!(rho < 1.0, "spectral radius {rho}");
}

#[test]
fn both_filters_track_the_truth_without_errors_current_or_mismatch() {
    let prep = prep();
    for nav in [Navigation::Sins, Navigation::Hmm] {
        for name in builtin_names() {
            let mission = Mission::Track(Trajectory::builtin(name).unwrap());
            let opts = RunOptions {
                navigation: nav,
                loop_mode: LoopMode::Open,
                noise: false,
                current: false,
                mismatch: false,
                ..RunOptions::default()
            };
            let s = run(&prep, &mission, &opts, None, None).unwrap();
            println!(
                "{nav:?} {name}: rms position {:.3} m, euler {:.3} deg",
                s.rms_position_error_m, s.rms_euler_error_deg
            );
            assert!(!s.crashed, "{nav:?} {name}: {:?}", s.crash_reason);
            assert!(
                s.rms_position_error_m < 0.2,
                "{nav:?} {name}: {}",
                s.rms_position_error_m
            );
        }
    }
}

#[test]
fn batch_results_do_not_depend_on_thread_count_or_order() {
    use nanoauv_core::eval::{evaluate_batch, BatchSpec, EvalJob};
    let prep = prep();
    let spec = BatchSpec {
        navigation: Navigation::Sins,
        loop_mode: LoopMode::Closed,
        trajectories: builtin_names()
            .iter()
            .map(|n| Trajectory::builtin(n).unwrap())
            .collect(),
        outages: RunOptions::default().outages,
        noise: true,
        current: true,
        mismatch: true,
    };
    let mut jobs = Vec::new();
    for (i, a) in [[0.0; 5], [0.5, -0.5, 1.0, 0.0, -1.0]].iter().enumerate() {
        for t in 0..3 {
            jobs.push(EvalJob {
                param_index: i,
                params: *a,
                trajectory: t,
                seed: 7,
            });
        }
    }
    let one = evaluate_batch(&prep, &spec, &jobs, Some(1), None, None).unwrap();
    let two = evaluate_batch(&prep, &spec, &jobs, Some(2), None, None).unwrap();
    assert_eq!(one, two);
    let mut rev = jobs.clone();
    rev.reverse();
    let mut back = evaluate_batch(&prep, &spec, &rev, Some(2), None, None).unwrap();
    back.reverse();
    assert_eq!(one, back);
}
