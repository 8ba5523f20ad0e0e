//! The replay binding: logged streams (numpy arrays with the columns of the run's tables) in,
//! the replayed tables and summary out, with the GIL released around the replay. Shapes are
//! checked here; every rule on the logs is the core's ([`nanoauv_core::sim::replay`]).

use nanoauv_core::nav::{NavEstimate, NIS_SENSORS};
use nanoauv_core::sim::log::{
    DEPTH_COLUMNS, IMU_COLUMNS, MAG_COLUMNS, TRUTH_COLUMNS, USBL_COLUMNS,
};
use nanoauv_core::sim::metrics::NEES_RATE_HZ;
use nanoauv_core::sim::{
    replay as core_replay, Navigation, Prepared, ReplayStreams, RunLog, REPLAY_CONTROL_COLUMNS,
};
use nanoauv_core::NanoauvError;
use numpy::PyReadonlyArray2;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert;
use crate::detach::detached;
use crate::errors::PyRes;

/// A (k, `cols`) array as a row-major vector (an empty array of any width is no rows).
fn stream(
    name: &str,
    arr: &PyReadonlyArray2<'_, f64>,
    cols: &[&str],
) -> Result<Vec<f64>, NanoauvError> {
    let a = arr.as_array();
    if a.nrows() == 0 {
        return Ok(Vec::new());
    }
    if a.ncols() != cols.len() {
        return Err(NanoauvError::param(
            format!("sensors.{name}"),
            format!(
                "must have the {} columns {}, got shape {:?}",
                cols.len(),
                cols.join(", "),
                a.shape()
            ),
        ));
    }
    Ok(a.iter().copied().collect())
}

/// Replay logged streams through a filter (open loop). `initial` is
/// `[n, e, d, qw, qx, qy, qz, u, v, w, p, q, r]`; `control` has the columns of
/// `replay_control_columns()`, `reference` those of the truth table. Returns the run dict of
/// `simulate` (tables `estimate`, `covariance`, `nis`, `nees`; the others empty).
#[pyfunction]
#[pyo3(signature = (navigation, initial, imu, mag, depth, usbl, *, control=None, reference=None, params=None, config_json=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn replay<'py>(
    py: Python<'py>,
    navigation: &str,
    initial: Vec<f64>,
    imu: PyReadonlyArray2<'py, f64>,
    mag: PyReadonlyArray2<'py, f64>,
    depth: PyReadonlyArray2<'py, f64>,
    usbl: PyReadonlyArray2<'py, f64>,
    control: Option<PyReadonlyArray2<'py, f64>>,
    reference: Option<PyReadonlyArray2<'py, f64>>,
    params: Option<Vec<f64>>,
    config_json: Option<&str>,
) -> PyRes<Bound<'py, PyDict>> {
    let cfg = convert::config(config_json)?;
    let navigation = Navigation::parse(navigation)?;
    let params = convert::params(params)?;
    let init = NavEstimate::from_components("initial", &initial)?;
    let imu = stream("imu", &imu, IMU_COLUMNS)?;
    let mag = stream("mag", &mag, MAG_COLUMNS)?;
    let depth = stream("depth", &depth, DEPTH_COLUMNS)?;
    let usbl = stream("usbl", &usbl, USBL_COLUMNS)?;
    let control = control
        .map(|c| stream("control", &c, REPLAY_CONTROL_COLUMNS))
        .transpose()?;
    let reference = reference
        .map(|r| stream("reference", &r, TRUTH_COLUMNS))
        .transpose()?;
    let (summary, log) = detached(py, None, move |cancel, _done| {
        let prep = Prepared::new(cfg)?;
        let mut log = RunLog::default();
        let streams = ReplayStreams {
            imu: &imu,
            mag: &mag,
            depth: &depth,
            usbl: &usbl,
            control: control.as_deref(),
            reference: reference.as_deref(),
        };
        let s = core_replay(
            &prep,
            navigation,
            &params,
            &init,
            &streams,
            &mut log,
            Some(cancel),
        )?;
        Ok((s, log))
    })?;
    Ok(convert::run_to_py(py, &summary, &log)?)
}

/// The columns of the control stream of a replay.
#[pyfunction]
pub(crate) fn replay_control_columns() -> Vec<&'static str> {
    REPLAY_CONTROL_COLUMNS.to_vec()
}

/// The measurement updates whose NIS is recorded, `(name, measurement dimension)`, in the order
/// of the `nis` table's columns.
#[pyfunction]
pub(crate) fn nis_sensors() -> Vec<(&'static str, usize)> {
    NIS_SENSORS.to_vec()
}

/// The rate of the NEES samples, Hz.
#[pyfunction]
pub(crate) fn nees_rate_hz() -> f64 {
    NEES_RATE_HZ
}
