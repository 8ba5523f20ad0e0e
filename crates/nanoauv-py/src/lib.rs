//! Thin pyo3 binding (under construction).
