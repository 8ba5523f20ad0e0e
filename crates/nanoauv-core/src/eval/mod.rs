//! Batch evaluation: many tuning vectors x trajectories x seeds in one call, over rayon.
//!
//! Each job builds its own world from `(seed, trajectory)` (counter-based streams), so results
//! are bit-identical whatever the thread count or the order in which jobs run; results come
//! back in job order.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use rayon::prelude::*;

use crate::error::{NanoauvError, Result};
use crate::scenario::{Outage, Trajectory};
use crate::sim::{run, LoopMode, Mission, Navigation, Prepared, RunOptions, RunSummary};

/// One run of a batch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalJob {
    /// Index of the tuning vector (for the caller's bookkeeping).
    pub param_index: usize,
    /// Tuning vector a.
    pub params: [f64; 5],
    /// Index into [`BatchSpec::trajectories`].
    pub trajectory: usize,
    /// Run seed.
    pub seed: u64,
}

/// What every job of a batch shares.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchSpec {
    /// Filter.
    pub navigation: Navigation,
    /// Open or closed loop.
    pub loop_mode: LoopMode,
    /// Trajectories referenced by the jobs.
    pub trajectories: Vec<Trajectory>,
    /// USBL outages of every run.
    pub outages: Vec<Outage>,
    /// Sensor errors on.
    pub noise: bool,
    /// Water current on.
    pub current: bool,
    /// Model mismatch on.
    pub mismatch: bool,
}

/// Run every job; `threads` = None uses rayon's global pool. `cancel` aborts the batch with
/// [`NanoauvError::Cancelled`]; `done` counts finished jobs (for progress bars).
pub fn evaluate_batch(
    prep: &Prepared,
    spec: &BatchSpec,
    jobs: &[EvalJob],
    threads: Option<usize>,
    cancel: Option<&AtomicBool>,
    done: Option<&AtomicUsize>,
) -> Result<Vec<RunSummary>> {
    for j in jobs {
        if j.trajectory >= spec.trajectories.len() {
            return Err(NanoauvError::param(
                "trajectory",
                format!("index {} out of range", j.trajectory),
            ));
        }
    }
    let one = |j: &EvalJob| -> Result<RunSummary> {
        if cancel.map(|c| c.load(Ordering::Relaxed)).unwrap_or(false) {
            return Err(NanoauvError::Cancelled);
        }
        let opts = RunOptions {
            navigation: spec.navigation,
            loop_mode: spec.loop_mode,
            seed: j.seed,
            outages: spec.outages.clone(),
            noise: spec.noise,
            current: spec.current,
            mismatch: spec.mismatch,
            duration_s: None,
            params: j.params,
        };
        let mission = Mission::Track(spec.trajectories[j.trajectory].clone());
        let r = run(prep, &mission, &opts, None, cancel);
        if let Some(d) = done {
            d.fetch_add(1, Ordering::Relaxed);
        }
        r
    };
    match threads {
        None => jobs.par_iter().map(one).collect(),
        Some(0) => Err(NanoauvError::param("threads", "must be >= 1")),
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| NanoauvError::param("threads", e.to_string()))?;
            pool.install(|| jobs.par_iter().map(one).collect())
        }
    }
}
