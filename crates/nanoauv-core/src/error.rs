//! The one error type of `nanoauv-core`.
//!
//! Fallible operations return `Result<T, NanoauvError>`. A diverging filter is **not** an error:
//! it is reported in the run's metrics as a crash with a reason (see [`crate::sim::CrashReason`]).

use thiserror::Error;

/// Every error the core can return. The Python binding maps each variant onto an exception.
#[derive(Debug, Clone, Error, PartialEq)]
pub enum NanoauvError {
    /// A parameter is out of its allowed range, non-finite, or of the wrong shape.
    /// `name` is the dotted path of the parameter (e.g. `sensors.imu.rate_hz`).
    #[error("invalid parameter `{name}`: {message}")]
    InvalidParameter { name: String, message: String },

    /// A name (trajectory, filter, loop mode, ...) that is not known.
    #[error("unknown {kind} `{name}`; allowed: {allowed}")]
    UnknownName {
        kind: String,
        name: String,
        allowed: String,
    },

    /// A configuration document could not be parsed (unknown key, wrong type).
    #[error("invalid config at `{path}`: {message}")]
    Config { path: String, message: String },

    /// A matrix that must be symmetric positive definite is not (e.g. an LQR weight).
    #[error("matrix `{name}` is not positive definite")]
    NotPositiveDefinite { name: String },

    /// An iterative numerical method did not converge.
    #[error("{what} did not converge after {iterations} iterations")]
    NoConvergence { what: String, iterations: usize },

    /// A long batch was cancelled by the caller (e.g. Ctrl-C from Python).
    #[error("cancelled")]
    Cancelled,
}

impl NanoauvError {
    /// Shorthand for [`NanoauvError::InvalidParameter`].
    pub fn param(name: impl Into<String>, message: impl Into<String>) -> Self {
        NanoauvError::InvalidParameter {
            name: name.into(),
            message: message.into(),
        }
    }
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, NanoauvError>;

/// Check that `value` is finite and inside `[lo, hi]`; the error names the parameter and range.
pub fn check_range(name: &str, value: f64, lo: f64, hi: f64) -> Result<()> {
    if !value.is_finite() || value < lo || value > hi {
        return Err(NanoauvError::param(
            name,
            format!("must be finite and in [{lo}, {hi}], got {value}"),
        ));
    }
    Ok(())
}

/// Check that `value` is finite and strictly positive.
pub fn check_positive(name: &str, value: f64) -> Result<()> {
    if !value.is_finite() || value <= 0.0 {
        return Err(NanoauvError::param(
            name,
            format!("must be finite and > 0, got {value}"),
        ));
    }
    Ok(())
}

/// Check that `value` is finite and not negative.
pub fn check_nonnegative(name: &str, value: f64) -> Result<()> {
    if !value.is_finite() || value < 0.0 {
        return Err(NanoauvError::param(
            name,
            format!("must be finite and >= 0, got {value}"),
        ));
    }
    Ok(())
}

/// Schema counterpart of [`check_positive`]: `exclusiveMinimum: 0` on a number, or on every
/// number of a (nested) list (`#[schemars(transform = ...)]` on a config field).
pub fn schema_positive(schema: &mut schemars::Schema) {
    set_number_bound(schema, "exclusiveMinimum");
}

/// Schema counterpart of [`check_nonnegative`]: `minimum: 0` on a number, or on every number of
/// a (nested) list.
pub fn schema_nonnegative(schema: &mut schemars::Schema) {
    set_number_bound(schema, "minimum");
}

fn set_number_bound(schema: &mut schemars::Schema, keyword: &str) {
    if let Some(items) = schema.get_mut("items").and_then(|i| i.try_into().ok()) {
        return set_number_bound(items, keyword);
    }
    schema.insert(keyword.to_string(), 0.0.into());
}
