//! Running core work with the GIL released ([`detached`]): on a worker thread, while this
//! thread polls for Ctrl-C and reports progress.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use nanoauv_core::NanoauvError;
use pyo3::prelude::*;

use crate::errors::Error;

/// How often the waiting thread polls for signals and progress.
const POLL: Duration = Duration::from_millis(20);

/// Release the GIL, run `work` on a worker thread, and poll for Ctrl-C meanwhile: a pending
/// signal sets the cancel flag, the core stops at its next check, and the signal's exception
/// is raised. `progress`, when given, is called with the number of finished jobs whenever it
/// changed. Core errors are converted by the one conversion ([`crate::errors`]).
pub(crate) fn detached<T: Send>(
    py: Python<'_>,
    progress: Option<Py<PyAny>>,
    work: impl FnOnce(&AtomicBool, &AtomicUsize) -> Result<T, NanoauvError> + Send,
) -> PyResult<T> {
    let cancel = AtomicBool::new(false);
    let done = AtomicUsize::new(0);
    let mut signal: Option<PyErr> = None;
    let mut reported = 0usize;
    // With the GIL held: pending signals first, then the progress callback with the number of
    // finished jobs (only when it changed).
    let poll = |reported: &mut usize| -> PyResult<()> {
        Python::attach(|py| {
            py.check_signals()?;
            if let Some(cb) = &progress {
                let d = done.load(Ordering::Relaxed);
                if d != *reported {
                    *reported = d;
                    cb.call1(py, (d,))?;
                }
            }
            Ok(())
        })
    };
    let out = py.detach(|| {
        std::thread::scope(|s| {
            let handle = s.spawn(|| work(&cancel, &done));
            while !handle.is_finished() {
                std::thread::sleep(POLL);
                if signal.is_none() {
                    if let Err(e) = poll(&mut reported) {
                        signal = Some(e);
                        cancel.store(true, Ordering::Relaxed);
                    }
                }
            }
            handle
                .join()
                .unwrap_or_else(|_| Err(NanoauvError::param("internal", "worker thread panicked")))
        })
    });
    if let Some(e) = signal {
        return Err(e);
    }
    let out = out.map_err(|e| PyErr::from(Error::Core(e)))?;
    poll(&mut reported)?;
    Ok(out)
}
