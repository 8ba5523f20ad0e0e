//! Conversion between Python/numpy/JSON values and core types: configuration documents,
//! tuning vectors and matrices, waypoint arrays, recorded tables and run summaries. Shapes are
//! checked here; every range rule is the core's.

use nanoauv_core::sim::{RunLog, RunOptions, RunSummary, SimConfig, SummaryField, SummaryValue};
use nanoauv_core::NanoauvError;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::PyRes;

/// A configuration from its JSON document (None: the core's default configuration).
pub(crate) fn config(config_json: Option<&str>) -> PyRes<SimConfig> {
    Ok(match config_json {
        None => SimConfig::default(),
        Some(s) => SimConfig::from_json(s)?,
    })
}

/// A tuning vector from a list of 5 numbers (None: the core's nominal vector).
pub(crate) fn params(params: Option<Vec<f64>>) -> PyRes<[f64; 5]> {
    match params {
        None => Ok(RunOptions::default().params),
        Some(v) => Ok(v.try_into().map_err(|v: Vec<f64>| {
            NanoauvError::param("params", format!("must have 5 entries, got {}", v.len()))
        })?),
    }
}

/// The rows of an (m, 5) matrix of tuning vectors.
pub(crate) fn params_rows(params: &PyReadonlyArray2<'_, f64>) -> PyRes<Vec<[f64; 5]>> {
    let p = params.as_array();
    if p.ncols() != 5 {
        return Err(NanoauvError::param(
            "params",
            format!("must have shape (m, 5), got {:?}", p.shape()),
        )
        .into());
    }
    Ok(p.rows()
        .into_iter()
        .map(|r| [r[0], r[1], r[2], r[3], r[4]])
        .collect())
}

/// Waypoints from a (k, 3) array.
pub(crate) fn waypoints(arr: &PyReadonlyArray2<'_, f64>) -> PyRes<Vec<[f64; 3]>> {
    let a = arr.as_array();
    if a.ncols() != 3 {
        return Err(NanoauvError::param(
            "trajectory",
            format!("waypoint array must have shape (k, 3), got {:?}", a.shape()),
        )
        .into());
    }
    Ok(a.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect())
}

/// A 1-D sample array as a contiguous vector.
pub(crate) fn samples(arr: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    arr.as_array().iter().copied().collect()
}

/// A (k, n) numpy array of `rows`.
pub(crate) fn rows_to_py<'py, const N: usize>(
    py: Python<'py>,
    rows: &[[f64; N]],
) -> Bound<'py, numpy::PyArray2<f64>> {
    Array2::from_shape_fn((rows.len(), N), |(i, j)| rows[i][j]).into_pyarray(py)
}

/// A recorded table as `(array, column names)`.
fn table_to_py<'py>(py: Python<'py>, t: &nanoauv_core::sim::Table) -> PyResult<Bound<'py, PyAny>> {
    let arr = Array2::from_shape_vec((t.rows(), t.columns.len()), t.data.clone())
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let cols: Vec<&str> = t.columns.to_vec();
    Ok((arr.into_pyarray(py), cols).into_pyobject(py)?.into_any())
}

/// One run: `{"summary": {...}, table name: (array, columns), ...}`.
pub(crate) fn run_to_py<'py>(
    py: Python<'py>,
    summary: &RunSummary,
    log: &RunLog,
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("summary", summary_to_py(py, summary)?)?;
    for (name, t) in log.tables() {
        out.set_item(name, table_to_py(py, t)?)?;
    }
    Ok(out)
}

/// A single run's summary: the per-run columns of [`RunSummary::COLUMNS`] as a dict.
fn summary_to_py<'py>(py: Python<'py>, s: &RunSummary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for c in RunSummary::COLUMNS.iter().filter(|c| c.per_run) {
        match c.value(s) {
            SummaryValue::Bool(v) => d.set_item(c.name, v)?,
            SummaryValue::Float(v) => d.set_item(c.name, v)?,
            SummaryValue::Count(v) => d.set_item(c.name, v)?,
            SummaryValue::Reason(v) => d.set_item(c.name, v)?,
        }
    }
    Ok(d)
}

/// Many runs' summaries as columns (every column of [`RunSummary::COLUMNS`], in order): numpy
/// arrays of bool, float64 or uint64, and a list of crash-reason names (or None).
pub(crate) fn summary_columns_to_py<'py>(
    py: Python<'py>,
    runs: &[RunSummary],
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    for c in RunSummary::COLUMNS {
        match c.field {
            SummaryField::Bool(f) => out.set_item(
                c.name,
                runs.iter().map(f).collect::<Vec<_>>().into_pyarray(py),
            )?,
            SummaryField::Float(f) => out.set_item(
                c.name,
                runs.iter().map(f).collect::<Vec<_>>().into_pyarray(py),
            )?,
            SummaryField::Count(f) => out.set_item(
                c.name,
                runs.iter().map(f).collect::<Vec<_>>().into_pyarray(py),
            )?,
            SummaryField::Reason => out.set_item(
                c.name,
                runs.iter()
                    .map(|s| s.crash_reason.map(|r| r.as_str()))
                    .collect::<Vec<_>>(),
            )?,
        }
    }
    Ok(out)
}
