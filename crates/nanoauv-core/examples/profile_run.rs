//! Profiling helper: `cargo run --release -p nanoauv-core --example profile_run -- sins 5`
use nanoauv_core::scenario::Trajectory;
use nanoauv_core::sim::{run, LoopMode, Mission, Navigation, Prepared, RunOptions, SimConfig};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let nav = Navigation::parse(args.get(1).map(String::as_str).unwrap_or("sins")).unwrap();
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3);
    let prep = Prepared::new(SimConfig::default()).unwrap();
    let mission = Mission::Track(Trajectory::builtin("lawnmower").unwrap());
    let t0 = std::time::Instant::now();
    for seed in 0..n as u64 {
        let o = RunOptions {
            navigation: nav,
            loop_mode: LoopMode::Closed,
            seed,
            ..RunOptions::default()
        };
        let s = run(&prep, &mission, &o, None, None).unwrap();
        println!(
            "seed {seed}: {:?} {:.2} m goal {} sim {:.0} s",
            s.crash_reason, s.max_tracking_error_m, s.goal_reached, s.sim_time_s
        );
    }
    println!("{:.3} s per run", t0.elapsed().as_secs_f64() / n as f64);
}
