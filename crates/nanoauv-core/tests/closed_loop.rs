//! Integration tests across modules: the closed GNC loop on ground truth and with the filters;
//! MAINS: noise-free closed-loop accuracy, bitwise batch determinism, divergence as a crash result.

use nanoauv_core::eval::{evaluate_batch, BatchSpec, EvalJob};
use nanoauv_core::scenario::{builtin_names, Trajectory};
use nanoauv_core::sim::{
    run, CrashReason, LoopMode, Mission, Navigation, Prepared, Profile, RunOptions, RunSummary,
    SimConfig,
};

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
    // Planned length / cruise speed. The paper profile heads for each waypoint along its
    // outgoing leg, which lengthens the lawnmower's turns (412 s); the extended profile's
    // bisector heading keeps every mission within 250-400 s.
    for (profile, hi) in [(Profile::Paper, 450.0), (Profile::Extended, 400.0)] {
        let prep = Prepared::new(profile.config()).unwrap();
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
                (250.0..=hi).contains(&s.nominal_duration_s),
                "{profile:?} {name}: {}",
                s.nominal_duration_s
            );
        }
    }
}

#[test]
fn lqr_closed_loop_is_stable_at_cruise_speed() {
    let prep = prep();
    let rho = prep.lqr.closed_loop_spectral_radius();
    assert!(rho < 1.0, "spectral radius {rho}");
}

fn noise_free_open_loop(prep: &Prepared, nav: Navigation, name: &str) -> RunSummary {
    noise_free(prep, nav, LoopMode::Open, name)
}

fn noise_free(prep: &Prepared, nav: Navigation, loop_mode: LoopMode, name: &str) -> RunSummary {
    let mission = Mission::Track(Trajectory::builtin(name).unwrap());
    let opts = RunOptions {
        navigation: nav,
        loop_mode,
        noise: false,
        current: false,
        mismatch: false,
        ..RunOptions::default()
    };
    run(prep, &mission, &opts, None, None).unwrap()
}

#[test]
fn both_filters_track_the_truth_without_errors_current_or_mismatch() {
    // Extended profile (velocity-aided AHRS): both filters within 0.2 m RMS.
    let prep = Prepared::new(Profile::Extended.config()).unwrap();
    for nav in [Navigation::Sins, Navigation::Hmm] {
        for name in builtin_names() {
            let s = noise_free_open_loop(&prep, nav, name);
            println!(
                "extended {nav:?} {name}: rms position {:.3} m, euler {:.3} deg",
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
fn paper_profile_filters_without_errors_current_or_mismatch() {
    // The paper's system: the SINS within 0.2 m RMS. The HMM takes its attitude from the plain
    // Mahony AHRS, whose gravity reference is pulled by the centripetal acceleration U r of a
    // turn (0.05 m/s^2 at 0.5 m/s on a 5 m radius, a tilt of 0.3 deg) and by the along-track
    // accelerations: a systematic attitude error of a few tenths of a degree in turns, which the
    // HMM turns into position drift, mostly inside the USBL outage. So the paper profile's HMM
    // is bounded by 1 m and 1 deg, and removing omega x nu1 (the extended profile's aided AHRS)
    // must reduce both errors on every mission.
    let paper = Prepared::new(Profile::Paper.config()).unwrap();
    let mut aided_cfg = Profile::Paper.config();
    aided_cfg.sim.ahrs_motion_compensation = true;
    let aided = Prepared::new(aided_cfg).unwrap();
    for name in builtin_names() {
        let s = noise_free_open_loop(&paper, Navigation::Sins, name);
        println!(
            "paper Sins {name}: rms position {:.3} m",
            s.rms_position_error_m
        );
        assert!(
            !s.crashed && s.rms_position_error_m < 0.2,
            "Sins {name}: {s:?}"
        );
        let h = noise_free_open_loop(&paper, Navigation::Hmm, name);
        let a = noise_free_open_loop(&aided, Navigation::Hmm, name);
        println!(
            "paper Hmm {name}: rms position {:.3} m, max-angle euler {:.3} deg; aided AHRS {:.3} m, {:.3} deg",
            h.rms_position_error_m,
            h.max_rms_euler_angle_error_deg,
            a.rms_position_error_m,
            a.max_rms_euler_angle_error_deg
        );
        assert!(!h.crashed, "Hmm {name}: {:?}", h.crash_reason);
        assert!(h.rms_position_error_m < 1.0, "Hmm {name}: {h:?}");
        assert!(h.max_rms_euler_angle_error_deg < 1.0, "Hmm {name}: {h:?}");
        assert!(a.rms_position_error_m < h.rms_position_error_m, "{name}");
        assert!(
            a.max_rms_euler_angle_error_deg < h.max_rms_euler_angle_error_deg,
            "{name}"
        );
    }
}

#[test]
fn batch_results_do_not_depend_on_thread_count_or_order() {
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

#[test]
fn mains_tracks_the_truth_in_closed_loop_without_errors_current_or_mismatch() {
    // No sensor noise, no current, no truth-model mismatch: the filter's model is the truth's, so
    // its errors come from the discretisation alone (the filter integrates the strapdown
    // equations and the model velocity by explicit Euler at 100 Hz, the truth is RK4) and from
    // the 30 s USBL outage, over which the position drifts with the velocity error. The bound is
    // the other filters' (0.2 m RMS, `both_filters_track_the_truth_...`); measured 0.04-0.08 m.
    // And the model aiding, exact here, must help: MAINS below the SINS filter on every mission
    // of both profiles (measured 21-33 % below). Closed loop: the controller steers on the
    // estimate, and every goal is reached.
    for profile in [Profile::Paper, Profile::Extended] {
        let prep = Prepared::new(profile.config()).unwrap();
        for name in builtin_names() {
            let m = noise_free(&prep, Navigation::Mains, LoopMode::Closed, name);
            let s = noise_free(&prep, Navigation::Sins, LoopMode::Closed, name);
            println!(
                "{profile:?} Mains closed {name}: rms position {:.3} m (SINS {:.3} m), euler {:.3} deg, max tracking {:.3} m",
                m.rms_position_error_m, s.rms_position_error_m, m.rms_euler_error_deg, m.max_tracking_error_m
            );
            assert!(!m.crashed && m.goal_reached, "{profile:?} {name}: {m:?}");
            assert!(
                m.rms_position_error_m < 0.2,
                "{profile:?} {name}: {}",
                m.rms_position_error_m
            );
            assert!(
                m.rms_position_error_m < s.rms_position_error_m,
                "{profile:?} {name}: MAINS {} m, SINS {} m",
                m.rms_position_error_m,
                s.rms_position_error_m
            );
        }
    }
}

/// A MAINS batch: three tuning vectors (nominal, non-nominal, one that diverges at the first
/// step) on every trajectory, two seeds.
fn mains_batch(loop_mode: LoopMode) -> (BatchSpec, Vec<EvalJob>) {
    let spec = BatchSpec {
        navigation: Navigation::Mains,
        loop_mode,
        trajectories: builtin_names()
            .iter()
            .map(|n| Trajectory::builtin(n).unwrap())
            .collect(),
        outages: RunOptions::default().outages,
        noise: true,
        current: true,
        mismatch: true,
    };
    let vectors = [[0.0; 5], [0.5, -0.5, 1.0, -1.0, 0.25], [10.0; 5]];
    let mut jobs = Vec::new();
    for (i, a) in vectors.iter().enumerate() {
        for t in 0..3 {
            for seed in [3, 8] {
                jobs.push(EvalJob {
                    param_index: i,
                    params: *a,
                    trajectory: t,
                    seed,
                });
            }
        }
    }
    (spec, jobs)
}

/// Every field of every summary, bit for bit (`{:?}` of an f64 is its shortest round-trip
/// form: equal strings are equal bits, -0 and NaN included).
fn bits(summaries: &[RunSummary]) -> Vec<String> {
    summaries.iter().map(|s| format!("{s:?}")).collect()
}

#[test]
fn mains_batch_results_are_bitwise_independent_of_thread_count_and_order() {
    for loop_mode in [LoopMode::Closed, LoopMode::Open] {
        let prep = prep();
        let (spec, jobs) = mains_batch(loop_mode);
        let one = bits(&evaluate_batch(&prep, &spec, &jobs, Some(1), None, None).unwrap());
        let two = bits(&evaluate_batch(&prep, &spec, &jobs, Some(2), None, None).unwrap());
        assert_eq!(one, two, "{loop_mode:?}: 1 vs 2 threads");
        let global = bits(&evaluate_batch(&prep, &spec, &jobs, None, None, None).unwrap());
        assert_eq!(one, global, "{loop_mode:?}: 1 thread vs the global pool");
        // reversed, and interleaved (odd jobs first)
        let mut order: Vec<usize> = (0..jobs.len()).rev().collect();
        order.sort_by_key(|i| i % 2 == 0);
        let shuffled: Vec<EvalJob> = order.iter().map(|&i| jobs[i]).collect();
        let back = bits(&evaluate_batch(&prep, &spec, &shuffled, Some(2), None, None).unwrap());
        for (k, &i) in order.iter().enumerate() {
            assert_eq!(
                back[k], one[i],
                "{loop_mode:?}: job {i} run at position {k}"
            );
        }
        // the diverging vector is among them, as a result
        assert!(
            one.iter().any(|s| s.contains("crashed: true")),
            "{loop_mode:?}"
        );
    }
}

#[test]
fn a_diverging_mains_is_a_crash_result_with_its_reason() {
    // Absurd tuning vectors (corners of the [-10, 10]^5 range the core accepts) make the filter
    // diverge; each is an ordinary result with its reason, in open and closed loop, never an
    // error or a panic. x 1e10 on every covariance: the sigma points of the first step spread
    // the attitude over whole turns and the estimate leaves the truth at once
    // (estimate_diverged, 0.08 s). Q_a, Q_b_g, Q_cur x 1e10 with Q_g, R_model x 1e-10: by the
    // first model-aiding and USBL updates (t = 1 s) the covariance is no longer positive
    // definite. Closed loop with Q_g x 1e-10 and R_model x 1e10: the filter believes its
    // gyro-integrated attitude and velocity and all but ignores the model aiding, its position
    // estimate runs metres off the truth (RMS 11.7 m against 1.6 m nominal on this run) and the
    // controller, steering on it, does not finish in time. (Q_g x 1e-10 alone was this case
    // until the strapdown step's arithmetic changed in the last bits (issue 15): it then
    // finished at 618.4 s of the 620.3 s limit, a case on the edge, not a robust timeout.)
    let prep = prep();
    let cases: [([f64; 5], LoopMode, CrashReason, f64); 5] = [
        (
            [10.0; 5],
            LoopMode::Closed,
            CrashReason::EstimateDiverged,
            1.0,
        ),
        (
            [10.0; 5],
            LoopMode::Open,
            CrashReason::EstimateDiverged,
            1.0,
        ),
        (
            [10.0, -10.0, 10.0, -10.0, 10.0],
            LoopMode::Closed,
            CrashReason::CovarianceNotPositiveDefinite,
            1.5,
        ),
        (
            [10.0, -10.0, 10.0, -10.0, 10.0],
            LoopMode::Open,
            CrashReason::CovarianceNotPositiveDefinite,
            1.5,
        ),
        (
            [0.0, -10.0, 0.0, 10.0, 0.0],
            LoopMode::Closed,
            CrashReason::Timeout,
            f64::INFINITY,
        ),
    ];
    for (a, loop_mode, reason, before_s) in cases {
        let (mut spec, _) = mains_batch(loop_mode);
        spec.trajectories = vec![Trajectory::builtin("zigzag").unwrap()];
        let job = EvalJob {
            param_index: 0,
            params: a,
            trajectory: 0,
            seed: 0,
        };
        let s = &evaluate_batch(&prep, &spec, &[job], Some(1), None, None).unwrap()[0];
        println!(
            "{a:?} {loop_mode:?}: {:?} at {:.2} s",
            s.crash_reason, s.sim_time_s
        );
        assert!(s.crashed && !s.goal_reached, "{a:?} {loop_mode:?}: {s:?}");
        assert_eq!(s.crash_reason, Some(reason), "{a:?} {loop_mode:?}");
        assert!(
            s.sim_time_s < before_s,
            "{a:?} {loop_mode:?}: {}",
            s.sim_time_s
        );
    }
}
