//! Environment: Gauss-Markov water current (paper eq. 2) and the geomagnetic field
//! (MODELS.md section 2).

pub mod current;
pub mod magnetic;

pub use current::{CurrentParams, WaterCurrent};
pub use magnetic::MagneticFieldParams;
