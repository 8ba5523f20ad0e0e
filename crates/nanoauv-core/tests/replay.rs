//! Replay (`sim::replay`): the sensor tables of an open-loop run, replayed through the same
//! filter from the run's first truth row, reproduce the run's estimate, covariance, NIS and
//! estimation metrics bit for bit; gaps and irregular streams are handled; bad logs are
//! errors that name the stream and row.

use nanoauv_core::nav::NavEstimate;
use nanoauv_core::scenario::{Outage, Trajectory};
use nanoauv_core::sim::log::TRUTH_COLUMNS;
use nanoauv_core::sim::{
    replay, run, LoopMode, Mission, Navigation, Prepared, ReplayStreams, RunLog, RunOptions,
    RunSummary, SimConfig, Table,
};

const CONTROL_COLS: usize = 9;

/// Bitwise equality of two tables (NaN entries included), reporting the first difference.
fn assert_bitwise(a: &Table, b: &Table, what: &str) {
    assert_eq!(a.columns, b.columns, "{what}: columns");
    assert_eq!(a.rows(), b.rows(), "{what}: rows");
    let w = a.columns.len();
    if let Some(i) = (0..a.data.len()).find(|&i| a.data[i].to_bits() != b.data[i].to_bits()) {
        panic!(
            "{what}: row {} column {}: {} vs {}",
            i / w,
            a.columns[i % w],
            a.data[i],
            b.data[i]
        );
    }
}

/// An open-loop run of `secs` seconds with its log.
fn open_loop(prep: &Prepared, nav: Navigation, secs: f64, seed: u64) -> (RunSummary, RunLog) {
    let mission = Mission::Track(Trajectory::builtin("lawnmower").unwrap());
    let opts = RunOptions {
        navigation: nav,
        loop_mode: LoopMode::Open,
        seed,
        duration_s: Some(secs),
        outages: vec![Outage::new(20.0, 15.0).unwrap()],
        ..RunOptions::default()
    };
    let mut log = RunLog::default();
    let s = run(prep, &mission, &opts, Some(&mut log), None).unwrap();
    (s, log)
}

/// The control stream of a run's control table (t, tau, trim).
fn control_stream(t: &Table) -> Vec<f64> {
    let w = t.columns.len();
    let first = t.columns.iter().position(|c| *c == "tau_X").unwrap();
    t.data
        .chunks(w)
        .flat_map(|r| std::iter::once(r[0]).chain(r[first..first + 8].iter().copied()))
        .collect()
}

/// The run's first truth row as the initial state.
fn initial(truth: &Table) -> NavEstimate {
    let r = &truth.data[..TRUTH_COLUMNS.len()];
    let col = |n: &str| r[TRUTH_COLUMNS.iter().position(|c| *c == n).unwrap()];
    let v: Vec<f64> = [
        "n", "e", "d", "qw", "qx", "qy", "qz", "u", "v", "w", "p", "q", "r",
    ]
    .iter()
    .map(|n| col(n))
    .collect();
    NavEstimate::from_components("initial", &v).unwrap()
}

fn replay_log(
    prep: &Prepared,
    nav: Navigation,
    log: &RunLog,
    with_reference: bool,
) -> (RunSummary, RunLog) {
    let control = control_stream(&log.control);
    assert_eq!(control.len() % CONTROL_COLS, 0);
    let streams = ReplayStreams {
        imu: &log.imu.data,
        mag: &log.mag.data,
        depth: &log.depth.data,
        usbl: &log.usbl.data,
        control: Some(&control),
        reference: with_reference.then_some(&log.truth.data[..]),
    };
    let mut out = RunLog::default();
    let s = replay(
        prep,
        nav,
        &[0.0; 5],
        &initial(&log.truth),
        &streams,
        &mut out,
        None,
    )
    .unwrap();
    (s, out)
}

#[test]
fn replaying_an_open_loop_run_reproduces_it_bit_for_bit() {
    let prep = Prepared::new(SimConfig::default()).unwrap();
    for nav in [Navigation::Sins, Navigation::Hmm, Navigation::Mains] {
        let (sim, log) = open_loop(&prep, nav, 60.0, 3);
        assert!(!sim.crashed, "{nav:?}");
        let (rep, out) = replay_log(&prep, nav, &log, true);
        assert_bitwise(&out.estimate, &log.estimate, &format!("{nav:?} estimate"));
        assert_bitwise(
            &out.covariance,
            &log.covariance,
            &format!("{nav:?} covariance"),
        );
        assert_bitwise(&out.nis, &log.nis, &format!("{nav:?} nis"));
        assert!(out.nis.rows() > 100, "{nav:?}: NIS rows {}", out.nis.rows());
        // the metrics against the reference, summed in the same order
        assert_eq!(rep.samples, sim.samples, "{nav:?}");
        assert_eq!(
            rep.rms_position_error_m, sim.rms_position_error_m,
            "{nav:?}"
        );
        assert_eq!(rep.sum_sq_euler_error_axes, sim.sum_sq_euler_error_axes);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(&rep.consistency.nis_sum),
            bits(&sim.consistency.nis_sum),
            "{nav:?} NIS sums"
        );
        assert_eq!(rep.consistency.nis_count, sim.consistency.nis_count);
        // the block NEES agree (the replay's reference has no bias truth: its full NEES is
        // over fewer coordinates)
        assert_eq!(out.nees.rows(), log.nees.rows(), "{nav:?} NEES rows");
        let cols = |t: &Table, c: usize| -> Vec<f64> {
            t.data.chunks(t.columns.len()).map(|r| r[c]).collect()
        };
        for c in [0, 3, 4, 5] {
            assert_eq!(
                cols(&out.nees, c),
                cols(&log.nees, c),
                "{nav:?} NEES col {c}"
            );
        }
        // the HMM state has a truth in a reference (no biases): its full NEES agrees too
        let (dim, sim_dim) = (cols(&out.nees, 2)[0], cols(&log.nees, 2)[0]);
        if nav == Navigation::Hmm {
            assert_eq!(bits(&cols(&out.nees, 1)), bits(&cols(&log.nees, 1)));
        } else {
            assert!(dim < sim_dim, "{nav:?}: {dim} vs {sim_dim}");
        }
        // without a reference: the same estimate, no metrics
        let (bare, out2) = replay_log(&prep, nav, &log, false);
        assert_bitwise(&out2.estimate, &log.estimate, "without reference");
        assert!(bare.rms_position_error_m.is_nan() && out2.nees.rows() == 0);
    }
}

#[test]
fn an_imu_gap_is_bridged_and_measurements_between_samples_are_used() {
    let prep = Prepared::new(SimConfig::default()).unwrap();
    let (_, log) = open_loop(&prep, Navigation::Sins, 40.0, 5);
    // drop 0.5 s of IMU samples (t in [10, 10.5)) and shift the pressure samples by 3 ms
    let w = log.imu.columns.len();
    let imu: Vec<f64> = log
        .imu
        .data
        .chunks(w)
        .filter(|r| !(10.0..10.5).contains(&r[0]))
        .flatten()
        .copied()
        .collect();
    let depth: Vec<f64> = log
        .depth
        .data
        .chunks(2)
        .flat_map(|r| [r[0] + 0.003, r[1]])
        .collect();
    let control = control_stream(&log.control);
    let streams = ReplayStreams {
        imu: &imu,
        mag: &log.mag.data,
        depth: &depth,
        usbl: &log.usbl.data,
        control: Some(&control),
        reference: Some(&log.truth.data),
    };
    let mut out = RunLog::default();
    let s = replay(
        &prep,
        Navigation::Sins,
        &[0.0; 5],
        &initial(&log.truth),
        &streams,
        &mut out,
        None,
    )
    .unwrap();
    assert!(!s.crashed);
    // the gap's 50 periods were bridged by virtual epochs, recorded like samples
    assert_eq!(out.estimate.rows(), log.estimate.rows());
    // every pressure sample was used, each at the IMU sample after it
    let depth_nis = out
        .nis
        .data
        .chunks(out.nis.columns.len())
        .filter(|r| !r[2].is_nan())
        .count();
    assert_eq!(depth_nis, log.depth.rows());
    // the filter is still on track after the gap (bridged by interpolated samples; 0.86 m
    // against 0.66 m without the gap for this seed, 3.6 m with the last sample held instead):
    // within 1.5 times the replay without the gap
    let (full, _) = replay_log(&prep, Navigation::Sins, &log, true);
    let (a, b) = (s.rms_position_error_m, full.rms_position_error_m);
    assert!(a < 1.5 * b, "with the gap {a} m, without {b} m");
}

#[test]
fn bad_logs_are_errors_naming_the_stream_and_row() {
    let prep = Prepared::new(SimConfig::default()).unwrap();
    let (_, log) = open_loop(&prep, Navigation::Sins, 5.0, 1);
    let init = initial(&log.truth);
    let control = control_stream(&log.control);
    let try_replay = |nav: Navigation, imu: &[f64], mag: &[f64], depth: &[f64], ctl: bool| {
        let streams = ReplayStreams {
            imu,
            mag,
            depth,
            usbl: &log.usbl.data,
            control: ctl.then_some(&control[..]),
            reference: None,
        };
        let mut out = RunLog::default();
        replay(&prep, nav, &[0.0; 5], &init, &streams, &mut out, None)
            .unwrap_err()
            .to_string()
    };
    let mut imu = log.imu.data.clone();
    imu[7 * 3] = imu[7 * 2]; // row 3 repeats row 2's time
    let e = try_replay(
        Navigation::Sins,
        &imu,
        &log.mag.data,
        &log.depth.data,
        false,
    );
    assert!(
        e.contains("sensors.imu row 3") && e.contains("increase"),
        "{e}"
    );
    let mut imu = log.imu.data.clone();
    imu[7 * 4 + 2] = f64::NAN;
    let e = try_replay(
        Navigation::Sins,
        &imu,
        &log.mag.data,
        &log.depth.data,
        false,
    );
    assert!(
        e.contains("sensors.imu row 4") && e.contains("non-finite"),
        "{e}"
    );
    // an IMU log in g
    let imu_g: Vec<f64> = log
        .imu
        .data
        .chunks(7)
        .flat_map(|r| {
            let mut r = r.to_vec();
            for v in &mut r[1..4] {
                *v /= 9.81;
            }
            r
        })
        .collect();
    let e = try_replay(
        Navigation::Sins,
        &imu_g,
        &log.mag.data,
        &log.depth.data,
        false,
    );
    assert!(e.contains("sensors.imu") && e.contains("m/s^2"), "{e}");
    // a magnetometer in microtesla
    let mag_ut: Vec<f64> = log
        .mag
        .data
        .chunks(4)
        .flat_map(|r| [r[0], r[1] * 1e6, r[2] * 1e6, r[3] * 1e6])
        .collect();
    let e = try_replay(
        Navigation::Sins,
        &log.imu.data,
        &mag_ut,
        &log.depth.data,
        false,
    );
    assert!(e.contains("sensors.mag") && e.contains("tesla"), "{e}");
    // a pressure in bar
    let depth_bar: Vec<f64> = log
        .depth
        .data
        .chunks(2)
        .flat_map(|r| [r[0], r[1] / 1e5])
        .collect();
    let e = try_replay(
        Navigation::Sins,
        &log.imu.data,
        &log.mag.data,
        &depth_bar,
        false,
    );
    assert!(e.contains("sensors.depth row 0") && e.contains("Pa"), "{e}");
    // the HMM filter without the control stream
    let e = try_replay(
        Navigation::Hmm,
        &log.imu.data,
        &log.mag.data,
        &log.depth.data,
        false,
    );
    assert!(e.contains("sensors.control") && e.contains("hmm"), "{e}");
    let e = try_replay(
        Navigation::Truth,
        &log.imu.data,
        &log.mag.data,
        &log.depth.data,
        true,
    );
    assert!(e.contains("filter"), "{e}");
}
