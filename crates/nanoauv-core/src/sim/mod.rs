//! The closed GNC loop: truth, sensors, navigation, planning, guidance, control, metrics.
//!
//! * [`options`]: what a run is asked to do (navigation, loop, mission, switches);
//! * [`prepared`]: what depends only on the configuration (nominal model, LQR design);
//! * `state`, `navigator`, `step`, `crash`: one run in progress, its navigator dispatch, one
//!   simulation step and the crash and goal tests;
//! * [`run()`]: the entry, [`log`] and [`metrics`]: what a run records and returns;
//! * [`replay()`]: a filter over logged measurements, open loop ([`replay`]).

pub mod config;
mod crash;
pub mod log;
pub mod metrics;
mod navigator;
pub mod options;
pub mod prepared;
pub mod profile;
pub mod replay;
pub mod run;
pub mod schema;
mod state;
mod step;

pub use config::{SimConfig, SimParams};
pub use log::{RunLog, Table};
pub use metrics::{CrashReason, RunSummary, SummaryColumn, SummaryField, SummaryValue};
pub use options::{LoopMode, Mission, Navigation, RunOptions};
pub use prepared::Prepared;
pub use profile::{switches, Profile, Switch, SwitchKind, PROFILE_NAMES};
pub use replay::{replay, ReplayStreams, REPLAY_CONTROL_COLUMNS};
pub use run::run;
pub use schema::{key_docs, KeyDoc};
