//! # nanoauv-core
//!
//! Pure-Rust simulator of the guidance, navigation and control (GNC) loop of the TRIPLE nanoAUV
//! (Nitsch, Stenger, Abel, IFAC 2023): Fossen 6-DOF dynamics under a Gauss-Markov current,
//! STIM300 IMU / RM3100 magnetometer / pressure / USBL sensor models, SINS and HMM unscented
//! Kalman filters, Dubins planning, adaptive line-of-sight guidance and LQR control, plus batch
//! evaluation over rayon for filter tuning.
//!
//! Conventions: SI units, NED navigation frame, FRD body frame, q_b^n quaternions, ZYX Euler angles.

pub mod environment;
pub mod error;
pub mod eval;
pub mod gnc;
pub mod math;
pub mod nav;
pub mod scenario;
pub mod sensors;
pub mod sim;
pub mod tuning;
pub mod vehicle;

pub use error::{NanoauvError, Result};

/// The version of this crate (`nanoauv-core`), as in its `Cargo.toml`.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
