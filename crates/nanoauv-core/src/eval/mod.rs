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
use crate::tuning::check_tuning_vector;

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

/// The jobs of a batch given as parallel lists (the Python-facing form): job `i` runs tuning
/// vector `params[job_param[i]]` on the built-in trajectory `job_trajectory[i]` with seed
/// `job_seed[i]`. Returns the trajectories (each built once, in order of first use) and the jobs
/// indexing them.
pub fn jobs_from_lists(
    params: &[[f64; 5]],
    job_param: &[usize],
    job_trajectory: &[String],
    job_seed: &[u64],
) -> Result<(Vec<Trajectory>, Vec<EvalJob>)> {
    if job_param.len() != job_trajectory.len() || job_param.len() != job_seed.len() {
        return Err(NanoauvError::param(
            "jobs",
            format!(
                "job lists must have equal length, got {}, {} and {}",
                job_param.len(),
                job_trajectory.len(),
                job_seed.len()
            ),
        ));
    }
    let mut trajectories: Vec<Trajectory> = Vec::new();
    let mut jobs = Vec::with_capacity(job_param.len());
    for ((&pi, name), &seed) in job_param.iter().zip(job_trajectory).zip(job_seed) {
        let Some(row) = params.get(pi) else {
            return Err(NanoauvError::param(
                "job_param",
                format!("index {pi} out of range (m = {})", params.len()),
            ));
        };
        let ti = match trajectories.iter().position(|t| &t.name == name) {
            Some(i) => i,
            None => {
                trajectories.push(Trajectory::builtin(name)?);
                trajectories.len() - 1
            }
        };
        jobs.push(EvalJob {
            param_index: pi,
            params: *row,
            trajectory: ti,
            seed,
        });
    }
    Ok((trajectories, jobs))
}

/// Run every job; `threads` = None uses rayon's global pool. `cancel` aborts the batch with
/// [`NanoauvError::Cancelled`]; `done` counts finished jobs (for progress bars). Every job's
/// tuning vector is checked before any runs; an error names the entry
/// `params[param_index][i]`.
pub fn evaluate_batch(
    prep: &Prepared,
    spec: &BatchSpec,
    jobs: &[EvalJob],
    threads: Option<usize>,
    cancel: Option<&AtomicBool>,
    done: Option<&AtomicUsize>,
) -> Result<Vec<RunSummary>> {
    for j in jobs {
        check_tuning_vector(&format!("params[{}]", j.param_index), &j.params)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn job_lists_share_trajectories_and_check_indices() {
        let params = [[0.0; 5], [1.0, 0.0, 0.0, 0.0, 0.0]];
        let names: Vec<String> = ["zigzag", "spiral", "zigzag"].map(String::from).to_vec();
        let (trajs, jobs) = jobs_from_lists(&params, &[1, 0, 1], &names, &[5, 6, 7]).unwrap();
        assert_eq!(trajs.len(), 2);
        assert_eq!(
            (trajs[0].name.as_str(), trajs[1].name.as_str()),
            ("zigzag", "spiral")
        );
        assert_eq!(jobs[2].trajectory, 0);
        assert_eq!(
            (jobs[2].param_index, jobs[2].params, jobs[2].seed),
            (1, params[1], 7)
        );
        assert!(jobs_from_lists(&params, &[2], &names[..1], &[0]).is_err());
        assert!(jobs_from_lists(&params, &[0, 1], &names[..1], &[0]).is_err());
        let circle = vec!["circle".to_string()];
        assert!(jobs_from_lists(&params, &[0], &circle, &[0]).is_err());
    }

    #[test]
    fn a_bad_tuning_entry_is_named_by_row_and_column() {
        let prep = Prepared::new(crate::sim::SimConfig::default()).unwrap();
        let params = [[0.0; 5], [0.0, 0.0, 0.0, 12.0, 0.0]];
        let names = vec!["zigzag".to_string(); 2];
        let (trajectories, jobs) = jobs_from_lists(&params, &[0, 1], &names, &[0, 0]).unwrap();
        let spec = BatchSpec {
            navigation: Navigation::Sins,
            loop_mode: LoopMode::Open,
            trajectories,
            outages: vec![],
            noise: true,
            current: true,
            mismatch: true,
        };
        let e = evaluate_batch(&prep, &spec, &jobs, Some(1), None, None).unwrap_err();
        assert!(
            e.to_string().contains("`params[1][3]`: 12 is out of range"),
            "{e}"
        );
    }
}
