//! Sensor simulation models (paper section 2.2, eq. 3-10; MODELS.md section 3).
//!
//! * [`stochastic`]: per-axis Farrell 2022 error model (white noise, bias instability as a
//!   Gauss-Markov process, rate random walk, turn-on bias, saturation, quantisation);
//! * [`imu`]: STIM300 IMU; [`magnetometer`]: RM3100; [`depth`]: RBRoem pressure sensor;
//! * [`usbl`]: inverted USBL (RTT + TDOA least squares + AHRS rotation) with a linearised
//!   fix-covariance prediction;
//! * [`allan`]: overlapping Allan deviation.
//!
//! Every sensor owns its `ChaCha8Rng`. With `noise = false` a sensor is an ideal transducer: no
//! random error and no quantisation (saturation / maximum range still apply), and it draws no
//! random numbers.

pub mod allan;
pub mod depth;
pub mod imu;
pub mod magnetometer;
pub mod stochastic;
pub mod usbl;

pub use allan::{allan_deviation, allan_deviation_curve};
pub use depth::{DepthParams, DepthSensor};
pub use imu::{specific_force_b, Imu, ImuParams};
pub use magnetometer::{Magnetometer, MagnetometerParams};
pub use stochastic::{StochasticError, StochasticErrorParams};
pub use usbl::{UsblModel, UsblParams};
