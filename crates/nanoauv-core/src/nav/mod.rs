//! Navigation filters: the shared unscented Kalman filter core ([`ukf`]), the SINS-based UKF
//! ([`sins`], paper `eq:strapdown`), the hydrodynamic-model-based UKF ([`hmm`], paper `eq:fossen`)
//! with the Mahony AHRS ([`mahony`]), the model-aided INS ([`mains`], the paper's future work:
//! the SINS filter aided by the hydrodynamic model), the depth and USBL updates both filters share
//! ([`aiding`]), their consistency measures NIS and NEES ([`consistency`]), their parameters and tuning map ([`params`], paper `eq:generalOptProb`) and the
//! common output ([`estimate`]). See docs/models.md §6 "Navigation filters".

pub mod aiding;
pub mod consistency;
pub mod estimate;
pub mod hmm;
pub mod mahony;
pub mod mains;
pub mod params;
pub mod sins;
pub mod ukf;

pub use aiding::{NedPositionState, PositionAiding};
pub use consistency::{NavTruth, Nees, StepNis, NIS_SENSORS};
pub use estimate::{Divergence, NavEstimate};
pub use hmm::HmmUkf;
pub use mahony::MahonyAhrs;
pub use mains::MainsUkf;
pub use params::{
    apply_tuning_hmm, apply_tuning_mains, apply_tuning_sins, CurrentModel, HmmParams, MahonyParams,
    MainsParams, SinsParams,
};
pub use sins::{SinsState, SinsUkf};
pub use ukf::{ManifoldState, Ukf, UkfParams};

/// Test-only counting allocator (per thread) to check that per-step filter code does not
/// allocate. NOTE: this registers the `#[global_allocator]` of the crate's unit-test binary;
/// there must be no second one in the crate's tests (reuse `count_allocs` instead).
#[cfg(test)]
pub(crate) mod test_alloc {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    thread_local! {
        static COUNT: Cell<usize> = const { Cell::new(0) };
    }

    struct Counting;

    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
            unsafe { System.alloc(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            unsafe { System.dealloc(ptr, layout) }
        }
        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
            unsafe { System.realloc(ptr, layout, new_size) }
        }
    }

    #[global_allocator]
    static GLOBAL: Counting = Counting;

    /// Number of heap allocations made by `f` on the current thread.
    pub(crate) fn count_allocs(f: impl FnOnce()) -> usize {
        let before = COUNT.with(|c| c.get());
        f();
        COUNT.with(|c| c.get()) - before
    }
}
