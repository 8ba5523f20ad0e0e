//! The one conversion of errors into Python exceptions: core errors ([`NanoauvError`]) become
//! `NanoauvValueError` (a `ValueError`), `ConfigError` (a `NanoauvValueError`) for configuration
//! documents, or `KeyboardInterrupt` for a cancelled run; Python errors pass through.

use nanoauv_core::NanoauvError;
use pyo3::create_exception;
use pyo3::exceptions::{PyKeyboardInterrupt, PyValueError};
use pyo3::PyErr;

create_exception!(
    _core,
    NanoauvValueError,
    PyValueError,
    "Invalid input to nanoauv (names the parameter and the allowed range)."
);
create_exception!(
    _core,
    ConfigError,
    NanoauvValueError,
    "A configuration document has an unknown key, a wrong type or a bad value."
);

/// An error of a binding function: from the core or from Python.
pub(crate) enum Error {
    Core(NanoauvError),
    Py(PyErr),
}

impl From<NanoauvError> for Error {
    fn from(e: NanoauvError) -> Self {
        Error::Core(e)
    }
}

impl From<PyErr> for Error {
    fn from(e: PyErr) -> Self {
        Error::Py(e)
    }
}

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        match e {
            Error::Py(e) => e,
            Error::Core(NanoauvError::Cancelled) => {
                PyKeyboardInterrupt::new_err("nanoauv: cancelled")
            }
            Error::Core(err @ NanoauvError::Config { .. }) => ConfigError::new_err(err.to_string()),
            Error::Core(err) => NanoauvValueError::new_err(err.to_string()),
        }
    }
}

/// The result of a binding function.
pub(crate) type PyRes<T> = Result<T, Error>;
