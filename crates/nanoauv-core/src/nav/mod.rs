//! Navigation filters: the shared unscented Kalman filter core ([`ukf`]), the SINS-based UKF
//! ([`sins`], paper eq. 12), the hydrodynamic-model-based UKF ([`hmm`], paper eq. 13) with the
//! Mahony AHRS ([`mahony`]), their parameters and tuning map ([`params`], paper eq. 11) and the
//! common output ([`estimate`]).

pub mod estimate;
pub mod hmm;
pub mod mahony;
pub mod params;
pub mod sins;
pub mod ukf;

pub use estimate::{Divergence, NavEstimate};
pub use params::{apply_tuning_hmm, apply_tuning_sins, HmmParams, MahonyParams, SinsParams};
pub use ukf::{ManifoldState, Ukf, UkfParams};
