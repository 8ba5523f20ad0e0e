//! `nanoauv._core`: the thin pyo3 binding of `nanoauv-core`.
//!
//! The `#[pyfunction]`s below only convert arguments ([`convert`]), call the core (with the GIL
//! released around simulations, [`detach`]) and convert the results back; core errors become
//! Python exceptions by one conversion ([`errors`]). No simulation logic, rule or default lives
//! here: the core owns them and the functions below export what Python needs.

mod convert;
mod detach;
mod errors;
mod replay;

use nanoauv_core::eval::{evaluate_batch, jobs_from_lists, BatchSpec};
use nanoauv_core::gnc::{DubinsPath, Pose2};
use nanoauv_core::math::Vec3;
use nanoauv_core::scenario::{
    builtin_names, Outage, Trajectory, DEFAULT_OUTAGES, START_POSITION_N,
};
use nanoauv_core::sensors::allan_deviation_table;
use nanoauv_core::sim::{
    key_docs,
    profile::{switches, Profile, PROFILE_NAMES},
    run, LoopMode, Mission, Navigation, Prepared, RunLog, RunOptions, RunSummary, SimConfig,
};
use nanoauv_core::tuning::check_tuning_vector;
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::detach::detached;
use crate::errors::{ConfigError, NanoauvValueError, PyRes};

/// The default configuration as a JSON document.
#[pyfunction]
fn default_config_json() -> String {
    SimConfig::default().to_json()
}

/// The complete configuration of a named profile (`paper`, the default, or `extended`) as JSON.
#[pyfunction]
fn profile_config_json(name: &str) -> PyRes<String> {
    Ok(Profile::parse(name)?.config().to_json())
}

/// The profile names, the default first.
#[pyfunction]
fn profile_names() -> Vec<&'static str> {
    PROFILE_NAMES.to_vec()
}

/// Every departure from the paper profile: dicts with `key`, `kind`, `description`,
/// `in_extended` and the JSON-encoded values `paper`, `alternative` and `extended`.
#[pyfunction]
fn profile_switches(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    let paper = Profile::Paper.config();
    let extended = Profile::Extended.config();
    switches()
        .iter()
        .map(|s| {
            let mut alt = paper.clone();
            (s.apply)(&mut alt);
            let d = PyDict::new(py);
            d.set_item("key", s.key)?;
            d.set_item("kind", s.kind.as_str())?;
            d.set_item("description", s.description)?;
            d.set_item("in_extended", s.in_extended)?;
            d.set_item("paper", s.value(&paper).to_string())?;
            d.set_item("alternative", s.value(&alt).to_string())?;
            d.set_item("extended", s.value(&extended).to_string())?;
            Ok(d)
        })
        .collect()
}

/// The version of the core crate (`nanoauv-core`).
#[pyfunction]
fn core_version() -> &'static str {
    nanoauv_core::VERSION
}

/// Each profile's version (raised whenever its configuration changes), by name, in the order of
/// `profile_names()`.
#[pyfunction]
fn profile_versions(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for p in Profile::all() {
        d.set_item(p.name(), p.version())?;
    }
    Ok(d)
}

/// `(dotted key, version, filter)` of every configuration key added since profile version 1
/// (see `Profile::additions`).
#[pyfunction]
fn profile_additions() -> Vec<(&'static str, u32, &'static str)> {
    Profile::additions().to_vec()
}

/// The unit of every column of `simulate`'s tables: `{table: {column: unit}}`, in table and
/// column order (SI; angles in rad).
#[pyfunction]
fn table_units(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let out = PyDict::new(py);
    for (name, t) in RunLog::default().tables() {
        let d = PyDict::new(py);
        for (c, u) in t.columns.iter().zip(t.units) {
            d.set_item(*c, *u)?;
        }
        out.set_item(name, d)?;
    }
    Ok(out)
}

/// Parse, merge over the defaults and validate a JSON configuration; returns the full document.
#[pyfunction]
fn validate_config_json(config_json: &str) -> PyRes<String> {
    Ok(convert::config(Some(config_json))?.to_json())
}

/// The default USBL outages of a run, `(start_s, duration_s)` pairs.
#[pyfunction]
fn default_outages() -> Vec<(f64, f64)> {
    DEFAULT_OUTAGES
        .iter()
        .map(|o| (o.start_s, o.duration_s))
        .collect()
}

/// The start point of every mission (and the position of a static run), NED m.
#[pyfunction]
fn start_position() -> (f64, f64, f64) {
    let [n, e, d] = START_POSITION_N;
    (n, e, d)
}

/// Names of the built-in trajectories.
#[pyfunction]
fn trajectory_names() -> Vec<&'static str> {
    builtin_names().to_vec()
}

/// Names of the navigation solutions (`truth` and the filters).
#[pyfunction]
fn navigation_names() -> Vec<&'static str> {
    Navigation::NAMES.to_vec()
}

/// Names of the navigation filters (every navigation solution but `truth`).
#[pyfunction]
fn filter_names() -> Vec<&'static str> {
    Navigation::FILTER_NAMES.to_vec()
}

/// The columns of `evaluate`'s per-run table, in order.
#[pyfunction]
fn summary_columns() -> Vec<&'static str> {
    RunSummary::column_names()
}

/// `(name, unit)` of every column of `evaluate`'s per-run table, in order.
#[pyfunction]
fn summary_units() -> Vec<(&'static str, &'static str)> {
    RunSummary::column_units()
}

/// The JSON Schema of a configuration document (descriptions, defaults, units, ranges).
#[pyfunction]
fn config_schema_json() -> String {
    SimConfig::schema_json()
}

/// Every table and key of the configuration: dicts with `key` (dotted), `unit`, `meaning`,
/// `allowed` (the valid values in words) and `table`.
#[pyfunction]
fn config_key_docs(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    key_docs()
        .into_iter()
        .map(|k| {
            let d = PyDict::new(py);
            d.set_item("key", k.key)?;
            d.set_item("unit", k.unit)?;
            d.set_item("meaning", k.meaning)?;
            d.set_item("allowed", k.allowed)?;
            d.set_item("table", k.table)?;
            Ok(d)
        })
        .collect()
}

/// Check a tuning vector (each entry finite with |a| <= 10); the error names `{name}[i]`.
#[pyfunction]
fn check_params(params: Vec<f64>, name: &str) -> PyRes<()> {
    Ok(check_tuning_vector(name, &params)?)
}

/// Check `(start_s, duration_s)` outage windows; the error names `{name}[i]`.
#[pyfunction]
fn check_outages(outages: Vec<(f64, f64)>, name: &str) -> PyRes<()> {
    Outage::list(name, &outages)?;
    Ok(())
}

/// Overlapping Allan deviation of `samples` (sample period `dt`, s): `(tau, adev)` arrays at
/// the averaging times `taus`, or on a logarithmic grid with `points_per_decade` points.
#[pyfunction]
#[pyo3(signature = (samples, dt, *, taus, points_per_decade))]
fn allan_deviation<'py>(
    py: Python<'py>,
    samples: PyReadonlyArray1<'py, f64>,
    dt: f64,
    taus: Option<Vec<f64>>,
    points_per_decade: usize,
) -> PyRes<Bound<'py, PyAny>> {
    let y = convert::samples(&samples);
    let table = allan_deviation_table(&y, dt, taus.as_deref(), points_per_decade)?;
    let (tau, adev): (Vec<f64>, Vec<f64>) = table.into_iter().unzip();
    Ok((tau.into_pyarray(py), adev.into_pyarray(py))
        .into_pyobject(py)?
        .into_any())
}

/// Names of the built-in trajectories with their waypoints as (k, 3) arrays.
#[pyfunction]
fn trajectories(py: Python<'_>) -> PyRes<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for name in builtin_names() {
        let t = Trajectory::builtin(name)?;
        d.set_item(*name, convert::rows_to_py(py, &t.waypoint_rows()))?;
    }
    Ok(d)
}

/// One simulation; returns a dict of (array, columns) tables and the summary dict.
#[pyfunction]
#[pyo3(signature = (*, navigation, loop_mode, seed, outages, noise, current, mismatch, trajectory=None, waypoints=None, duration_s=None, config_json=None, params=None, static_position=None))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    navigation: &str,
    loop_mode: &str,
    seed: u64,
    outages: Vec<(f64, f64)>,
    noise: bool,
    current: bool,
    mismatch: bool,
    trajectory: Option<&str>,
    waypoints: Option<PyReadonlyArray2<'py, f64>>,
    duration_s: Option<f64>,
    config_json: Option<&str>,
    params: Option<Vec<f64>>,
    static_position: Option<(f64, f64, f64)>,
) -> PyRes<Bound<'py, PyDict>> {
    let cfg = convert::config(config_json)?;
    let opts = RunOptions {
        navigation: Navigation::parse(navigation)?,
        loop_mode: LoopMode::parse(loop_mode)?,
        seed,
        outages: Outage::list("outages", &outages)?,
        noise,
        current,
        mismatch,
        duration_s,
        params: convert::params(params)?,
    };
    let waypoints = waypoints.map(|w| convert::waypoints(&w)).transpose()?;
    let mission = Mission::select(
        static_position.map(|(n, e, d)| Vec3::new(n, e, d)),
        trajectory,
        waypoints.as_deref(),
        duration_s,
        &cfg,
    )?;
    let (summary, log) = detached(py, None, move |cancel, _done| {
        let prep = Prepared::new(cfg)?;
        let mut log = RunLog::default();
        let s = run(&prep, &mission, &opts, Some(&mut log), Some(cancel))?;
        Ok((s, log))
    })?;
    Ok(convert::run_to_py(py, &summary, &log)?)
}

/// Batch evaluation. `params` is (m, 5); the jobs are given by parallel lists of parameter
/// index, trajectory name and seed. Returns a dict of equally long columns, in job order.
#[pyfunction]
#[pyo3(signature = (params, job_param, job_trajectory, job_seed, *, navigation, loop_mode, outages, noise, current, mismatch, config_json=None, threads=None, progress=None))]
#[allow(clippy::too_many_arguments)]
fn evaluate<'py>(
    py: Python<'py>,
    params: PyReadonlyArray2<'py, f64>,
    job_param: Vec<usize>,
    job_trajectory: Vec<String>,
    job_seed: Vec<u64>,
    navigation: &str,
    loop_mode: &str,
    outages: Vec<(f64, f64)>,
    noise: bool,
    current: bool,
    mismatch: bool,
    config_json: Option<&str>,
    threads: Option<usize>,
    progress: Option<Py<PyAny>>,
) -> PyRes<Bound<'py, PyDict>> {
    let cfg = convert::config(config_json)?;
    let rows = convert::params_rows(&params)?;
    let (trajectories, jobs) = jobs_from_lists(&rows, &job_param, &job_trajectory, &job_seed)?;
    let spec = BatchSpec {
        navigation: Navigation::parse(navigation)?,
        loop_mode: LoopMode::parse(loop_mode)?,
        trajectories,
        outages: Outage::list("outages", &outages)?,
        noise,
        current,
        mismatch,
    };
    let summaries = detached(py, progress, move |cancel, done| {
        let prep = Prepared::new(cfg)?;
        evaluate_batch(&prep, &spec, &jobs, threads, Some(cancel), Some(done))
    })?;
    Ok(convert::summary_columns_to_py(py, &summaries)?)
}

/// A Dubins path in the horizontal plane (NED north/east, heading psi from north).
#[pyclass(name = "DubinsPath", module = "nanoauv._core", frozen)]
struct PyDubinsPath {
    inner: DubinsPath,
}

#[pymethods]
impl PyDubinsPath {
    /// Total length, m.
    #[getter]
    fn length(&self) -> f64 {
        self.inner.length()
    }
    /// The word, e.g. "LSR".
    #[getter]
    fn word(&self) -> String {
        self.inner.word().to_string()
    }
    /// Poses (n, e, psi) every `step` metres, including both ends: a (k, 3) array.
    fn sample<'py>(&self, py: Python<'py>, step: f64) -> PyRes<Bound<'py, numpy::PyArray2<f64>>> {
        let poses: Vec<[f64; 3]> = self
            .inner
            .sample_checked(step)?
            .iter()
            .map(|p| [p.n, p.e, p.psi])
            .collect();
        Ok(convert::rows_to_py(py, &poses))
    }
    fn __repr__(&self) -> String {
        format!(
            "DubinsPath(word='{}', length={:.3})",
            self.inner.word(),
            self.inner.length()
        )
    }
}

/// The shortest Dubins path from `start` to `goal` (each (n, e, psi)) with turning `radius` (m).
#[pyfunction]
fn dubins_path(start: (f64, f64, f64), goal: (f64, f64, f64), radius: f64) -> PyRes<PyDubinsPath> {
    let pose = |(n, e, psi): (f64, f64, f64)| Pose2 { n, e, psi };
    Ok(PyDubinsPath {
        inner: DubinsPath::shortest(pose(start), pose(goal), radius)?,
    })
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("NanoauvValueError", m.py().get_type::<NanoauvValueError>())?;
    m.add("ConfigError", m.py().get_type::<ConfigError>())?;
    m.add_function(wrap_pyfunction!(default_config_json, m)?)?;
    m.add_function(wrap_pyfunction!(validate_config_json, m)?)?;
    m.add_function(wrap_pyfunction!(profile_config_json, m)?)?;
    m.add_function(wrap_pyfunction!(profile_names, m)?)?;
    m.add_function(wrap_pyfunction!(profile_switches, m)?)?;
    m.add_function(wrap_pyfunction!(profile_versions, m)?)?;
    m.add_function(wrap_pyfunction!(core_version, m)?)?;
    m.add_function(wrap_pyfunction!(table_units, m)?)?;
    m.add_function(wrap_pyfunction!(default_outages, m)?)?;
    m.add_function(wrap_pyfunction!(start_position, m)?)?;
    m.add_function(wrap_pyfunction!(trajectory_names, m)?)?;
    m.add_function(wrap_pyfunction!(navigation_names, m)?)?;
    m.add_function(wrap_pyfunction!(filter_names, m)?)?;
    m.add_function(wrap_pyfunction!(profile_additions, m)?)?;
    m.add_function(wrap_pyfunction!(summary_columns, m)?)?;
    m.add_function(wrap_pyfunction!(summary_units, m)?)?;
    m.add_function(wrap_pyfunction!(config_schema_json, m)?)?;
    m.add_function(wrap_pyfunction!(config_key_docs, m)?)?;
    m.add_function(wrap_pyfunction!(check_params, m)?)?;
    m.add_function(wrap_pyfunction!(check_outages, m)?)?;
    m.add_function(wrap_pyfunction!(allan_deviation, m)?)?;
    m.add_function(wrap_pyfunction!(trajectories, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(replay::replay, m)?)?;
    m.add_function(wrap_pyfunction!(replay::replay_control_columns, m)?)?;
    m.add_function(wrap_pyfunction!(replay::nis_sensors, m)?)?;
    m.add_function(wrap_pyfunction!(replay::nees_rate_hz, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(dubins_path, m)?)?;
    m.add_class::<PyDubinsPath>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
