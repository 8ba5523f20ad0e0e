//! Criterion benches (seeded, single thread): whole runs and one filter step.
//!
//! `cargo bench -p nanoauv-core --bench sim`
//!
//! * `run_300s/*`, `evaluation_3_trajectories/*`: wall time;
//! * `closed_loop_step/{truth,sins,hmm,mains}`: one 300 s closed-loop lawnmower run (seed 1, as
//!   `run_300s`) in THREAD CPU time, with `Throughput::Elements(steps)` (30 000 steps of 100 Hz):
//!   criterion prints the time per run and the steps per second; the per-step cost is
//!   time / 30 000 (also printed once per navigation). `truth` navigation has no filter, so it
//!   isolates the rest of the step (truth dynamics, sensors, planner, guidance, control, metrics).
//!   `cargo bench -p nanoauv-core --bench sim -- closed_loop_step --warm-up-time 1 --measurement-time 5`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nanoauv_core::eval::{evaluate_batch, BatchSpec, EvalJob};
use nanoauv_core::scenario::{builtin_names, Trajectory};
use nanoauv_core::sim::{run, LoopMode, Mission, Navigation, Prepared, RunOptions, SimConfig};

#[path = "common/cpu_time.rs"]
mod cpu_time;
use cpu_time::CpuTime;

fn opts(navigation: Navigation, loop_mode: LoopMode) -> RunOptions {
    RunOptions {
        navigation,
        loop_mode,
        seed: 1,
        duration_s: Some(300.0),
        ..RunOptions::default()
    }
}

fn whole_runs(c: &mut Criterion) {
    let prep = Prepared::new(SimConfig::default()).unwrap();
    let mission = Mission::Track(Trajectory::builtin("lawnmower").unwrap());
    let mut g = c.benchmark_group("run_300s");
    g.sample_size(20);
    for (name, nav, lp) in [
        ("truth_closed", Navigation::Truth, LoopMode::Closed),
        ("sins_closed", Navigation::Sins, LoopMode::Closed),
        ("hmm_closed", Navigation::Hmm, LoopMode::Closed),
        ("mains_closed", Navigation::Mains, LoopMode::Closed),
    ] {
        let o = opts(nav, lp);
        g.bench_function(name, |b| {
            b.iter(|| black_box(run(&prep, &mission, &o, None, None).unwrap()))
        });
    }
    g.finish();
}

fn one_evaluation(c: &mut Criterion) {
    let prep = Prepared::new(SimConfig::default()).unwrap();
    let trajectories: Vec<Trajectory> = builtin_names()
        .iter()
        .map(|n| Trajectory::builtin(n).unwrap())
        .collect();
    let mut g = c.benchmark_group("evaluation_3_trajectories");
    g.sample_size(10);
    for (name, nav) in [
        ("sins_closed", Navigation::Sins),
        ("hmm_closed", Navigation::Hmm),
        ("mains_closed", Navigation::Mains),
    ] {
        let spec = BatchSpec {
            navigation: nav,
            loop_mode: LoopMode::Closed,
            trajectories: trajectories.clone(),
            outages: RunOptions::default().outages,
            noise: true,
            current: true,
            mismatch: true,
        };
        let jobs: Vec<EvalJob> = (0..3)
            .map(|t| EvalJob {
                param_index: 0,
                params: [0.0; 5],
                trajectory: t,
                seed: 0,
            })
            .collect();
        g.bench_function(name, |b| {
            b.iter(|| black_box(evaluate_batch(&prep, &spec, &jobs, Some(1), None, None).unwrap()))
        });
    }
    g.finish();
}

fn closed_loop_step(c: &mut Criterion<CpuTime>) {
    let prep = Prepared::new(SimConfig::default()).unwrap();
    let mission = Mission::Track(Trajectory::builtin("lawnmower").unwrap());
    let mut g = c.benchmark_group("closed_loop_step");
    g.sample_size(10);
    for (name, nav) in [
        ("truth", Navigation::Truth),
        ("sins", Navigation::Sins),
        ("hmm", Navigation::Hmm),
        ("mains", Navigation::Mains),
    ] {
        let o = opts(nav, LoopMode::Closed);
        let steps = run(&prep, &mission, &o, None, None).unwrap().samples;
        println!("closed_loop_step/{name}: {steps} steps; per step = time / {steps}");
        g.throughput(Throughput::Elements(steps));
        g.bench_function(name, |b| {
            b.iter(|| black_box(run(&prep, &mission, &o, None, None).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, whole_runs, one_evaluation);
criterion_group! {
    name = cpu_benches;
    config = Criterion::default().with_measurement(CpuTime);
    targets = closed_loop_step
}
criterion_main!(benches, cpu_benches);
