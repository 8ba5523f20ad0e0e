"""Sensor identification from a static log: the core's error model fitted to the overlapping Allan
deviation (``nanoauv identify``, :func:`identify`).

Per axis the white-noise density N, the bias instability B (the core's floor parameter: the
Gauss–Markov process of stationary variance ``B² ln 2 / (π 0.4365²)``, so a fitted B means what the
config's B means), the rate random walk K and the bias-instability correlation time T_c are fitted
to the overlapping Allan deviation of the log, computed by ``allantools.oadev``:

* the model and its exact Allan variance: :mod:`nanoauv.identify_model`;
* the weighted fit of the log Allan variance (weights from the equivalent degrees of freedom),
  the profile-likelihood intervals and their parametric-bootstrap calibration:
  :mod:`nanoauv.identify_fit`;
* the log (CSV, Parquet, DataFrame, Run, or a ROS 2 bag through one plug-in function) and its
  checks: :mod:`nanoauv.identify_log`.

**Identifiable.** A parameter is marked not identifiable when its interval reaches a search bound
(for B or K the lower one means the log is consistent with no such term), when it spans more than
``max_ci_ratio`` (10: one decade), or, for T_c, when its upper end lies beyond the log's length
(the correlation is not resolved).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from .identify_fit import AxisFit, fit_axis
from .identify_log import INSTRUMENTS, SENSORS, SensorLog, check_log, check_sensor, duration_text, load_log
from .tables import with_units

__all__ = ["identify", "Identification", "SENSORS", "PARAMETERS"]

#: The fitted parameters, in table order, with their config keys.
PARAMETERS = (("N", "n"), ("B", "b"), ("K", "k"), ("T_c", "t_c"))
_CONFIDENCE = 0.95


@dataclass(frozen=True)
class Identification:
    """The result of :func:`identify`.

    Attributes
    ----------
    sensor : str
        ``"imu"`` or ``"mag"``.
    table : pandas.DataFrame
        One row per instrument, axis and parameter: ``instrument`` (accel, gyro, mag), ``axis``
        (x, y, z), ``column`` (fx, ...), ``parameter`` (N, B, K, T_c), ``value`` (the fit),
        ``ci_low``, ``ci_high`` (the confidence interval), ``unit`` (of the three, the config's:
        N in u·s^0.5, B in u, K in u/s^0.5, T_c in s), ``identifiable`` (bool) and ``note`` (why not).
    fits : pandas.DataFrame
        One row per axis: ``n_tau`` (averaging times fitted), ``tau_min``, ``tau_max`` (s),
        ``chi2_dof`` (weighted residual sum of squares per degree of freedom, about 1 for a good
        fit of independent points; smaller because neighbouring τ are correlated), ``quantum``
        (the quantisation step found in the samples, unit of the column, NaN if none) and
        ``quantum_var_share`` (its share ``q² dt / 12 / N²`` of the white noise, which the fitted N
        includes).
    axes : list of AxisFit
        The curves and replicates behind the tables (for :func:`nanoauv.plots_identify.plot_identification`).
    dt, duration_s : float
        Sample period and length of the log (s).
    source : str
        The log's name.
    bootstrap : int
        Bootstrap replicates that calibrated the intervals (0: uncalibrated).
    confidence : float
        Level of the intervals.
    """

    sensor: str
    table: pd.DataFrame
    fits: pd.DataFrame
    axes: list[AxisFit] = field(repr=False)
    dt: float
    duration_s: float
    source: str
    bootstrap: int
    confidence: float

    def __repr__(self) -> str:
        ok = self.table.groupby("parameter", sort=False)["identifiable"].agg(["sum", "size"])
        shown = ", ".join(f"{p} {int(r['sum'])}/{int(r['size'])}" for p, r in ok.iterrows())
        return (f"Identification({self.sensor!r}, {self.source}, {duration_text(self.duration_s)}, "
                f"identifiable: {shown})")

    def params(self, instrument: str) -> dict[str, list[float]]:
        """The fitted ``n``, ``b``, ``k``, ``t_c`` of ``instrument`` (x, y, z; the config's keys and units)."""
        rows = [a for a in self.axes if a.instrument == instrument]
        if not rows:
            raise ValueError(f"instrument must be one of {', '.join(sorted({a.instrument for a in self.axes}))}, "
                             f"got {instrument!r}")
        return {key: [float(a.params[j]) for a in rows] for j, (_, key) in enumerate(PARAMETERS)}

    def config(self) -> dict[str, Any]:
        """The fitted parameters as nested config overrides (``{"imu": {"accel": {"n": [...], ...}}}``)."""
        out: dict[str, Any] = {}
        for inst, _, (section, sub) in INSTRUMENTS[self.sensor]:
            out.setdefault(section, {})[sub] = self.params(inst)
        return out

    def to_toml(self) -> str:
        """The fitted parameters as a config fragment for ``nanoauv simulate --config`` /
        ``nanoauv.simulate(config=...)``: ``[imu.accel]`` and ``[imu.gyro]``, or
        ``[magnetometer.error]``, with ``n``, ``b``, ``k``, ``t_c`` (x, y, z; SI), each key's interval
        and identifiability in a comment above it."""
        pct = f"{100 * self.confidence:g} %"
        how = (f"the profile likelihood calibrated by {self.bootstrap} bootstrap replicates" if self.bootstrap
               else "the profile likelihood, uncalibrated (optimistic)")
        f0 = self.fits.iloc[0]
        from .config import comment_lines

        head = (f"nanoauv identify: the {self.sensor} error model fitted to the overlapping Allan deviation of "
                f"{self.source} ({duration_text(self.duration_s)} at {1 / self.dt:.6g} Hz, tau {f0['tau_min']:.3g} .. "
                f"{f0['tau_max']:.4g} s). {pct} intervals from {how}. Every value is the fit; one marked "
                "'identifiable: no' is consistent with the log but not determined by it (see the identification "
                "table); B or K = 0: the log shows no such term.")
        lines = [ln.replace("#   ", "# ", 1) for ln in comment_lines(head)] + [""]
        for inst, _, (section, sub) in INSTRUMENTS[self.sensor]:
            lines.append(f"[{section}.{sub}]")
            rows = self.table[self.table["instrument"] == inst]
            for name, key in PARAMETERS:
                r = rows[rows["parameter"] == name]
                ci = ", ".join(f"[{lo:.3g}, {hi:.3g}]" for lo, hi in zip(r["ci_low"], r["ci_high"]))
                ok = ", ".join("yes" if v else "no" for v in r["identifiable"])
                lines.append(f"# {name} ({r['unit'].iloc[0]}), x y z: {pct} CI {ci}; identifiable: {ok}")
                lines.append(f"{key} = [{', '.join(repr(float(f'{v:.4g}')) for v in r['value'])}]")
            lines.append("")
        return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# the tables


_ABSENT = {0: "N = 0", 1: "B = 0 (no bias instability)", 2: "K = 0 (no rate random walk)", 3: "T_c as short as tau_min"}


def _verdict(j: int, a: AxisFit, duration: float, max_ratio: float) -> tuple[bool, str]:
    lo, hi = a.lower[j], a.upper[j]
    notes = []
    if a.at_bound[j][0]:
        notes.append(f"the log is consistent with {_ABSENT[j]}")
    if a.at_bound[j][1]:
        notes.append("no upper limit within the search range")
    if not notes and hi / lo > max_ratio:
        notes.append(f"the interval spans {math.log10(hi / lo):.1f} decades")
    if j == 3 and hi > duration and not a.at_bound[j][1]:
        notes.append(f"T_c up to {hi:.3g} s, beyond the log's {duration:.4g} s")
    return not notes, "; ".join(notes)


def _tables(axes: list[AxisFit], log: SensorLog, max_ratio: float) -> tuple[pd.DataFrame, pd.DataFrame]:
    from .config import key_docs

    docs = key_docs()
    rows, fits = [], []
    for a in axes:
        section, sub = next(s for i, _, s in INSTRUMENTS["imu"] + INSTRUMENTS["mag"] if i == a.instrument)
        for j, (name, key) in enumerate(PARAMETERS):
            ok, note = _verdict(j, a, log.duration_s, max_ratio)
            rows.append({"instrument": a.instrument, "axis": a.axis, "column": a.column, "parameter": name,
                         "value": a.params[j], "ci_low": a.lower[j], "ci_high": a.upper[j],
                         "unit": docs[f"{section}.{sub}.{key}"]["unit"], "identifiable": ok, "note": note})
        q = a.quantum
        fits.append({"instrument": a.instrument, "axis": a.axis, "column": a.column, "n_tau": len(a.tau),
                     "tau_min": a.tau[0], "tau_max": a.tau[-1], "chi2_dof": a.chi2_dof,
                     "quantum": np.nan if q is None else q,
                     "quantum_var_share": np.nan if q is None else q * q * log.dt / 12.0 / a.params[0] ** 2})
    table = with_units(pd.DataFrame(rows), {"instrument": "-", "axis": "-", "column": "-", "parameter": "-",
                                            "value": "see unit", "ci_low": "see unit", "ci_high": "see unit",
                                            "unit": "-", "identifiable": "-", "note": "-"})
    fit = with_units(pd.DataFrame(fits), {"instrument": "-", "axis": "-", "column": "-", "n_tau": "1", "tau_min": "s",
                                          "tau_max": "s", "chi2_dof": "1", "quantum": "unit of column",
                                          "quantum_var_share": "1"})
    return table, fit


def _check_number(name: str, value: Any, *, low: float, what: str, integer: bool = False) -> None:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if ok and integer:
        ok = float(value) == int(value)
    if not ok or not math.isfinite(float(value)) or float(value) < low:
        raise ValueError(f"{name} must be {what}, got {value!r}")


def identify(log: Any, *, sensor: str, tau_min: float = 0.1, tau_max: float | None = None, bootstrap: int = 50,
             seed: int = 0, confidence: float = _CONFIDENCE, points_per_decade: int = 6,
             max_ci_ratio: float = 10.0) -> Identification:
    """Fit the core's sensor error model (N, B, K, T_c per axis) to the Allan deviation of a static log.

    See the module documentation for the model, the fit, the intervals and when a parameter is
    not identifiable.

    Parameters
    ----------
    log : str, path, pandas.DataFrame or Run
        The static log: a CSV or Parquet file as :meth:`nanoauv.Run.save` writes it (headers with
        units), a ROS 2 bag directory (through :func:`nanoauv.identify_log.read_bag`), a DataFrame
        or a :class:`nanoauv.Run`. Columns ``t`` (s, increasing, evenly spaced) and those of
        ``Run.imu`` (``fx, fy, fz`` m/s², ``wx, wy, wz`` rad/s) or ``Run.mag`` (``mx, my, mz`` T).
    sensor : {"imu", "mag"}
        Which sensor: the IMU's accelerometer and gyroscope, or the magnetometer.
    tau_min : float, default 0.1
        Shortest averaging time fitted, s (at least one sample period).
    tau_max : float, optional
        Longest averaging time fitted, s (> 10 tau_min, at most half the log); default a tenth of
        the log.
    bootstrap : int, default 50
        Parametric-bootstrap replicates that calibrate the profile-likelihood intervals (0: the
        uncalibrated χ² threshold, fast but optimistic: the τ points are correlated).
    seed : int, default 0
        Seed of the bootstrap replicates (the same seed gives the same intervals).
    confidence : float, default 0.95
        Level of the intervals, in (0, 1).
    points_per_decade : int, default 6
        Averaging times per decade of τ (>= 2).
    max_ci_ratio : float, default 10
        A parameter whose interval's upper/lower ratio exceeds this is not identifiable (> 1).

    Returns
    -------
    Identification
        ``table`` (value, interval and identifiability per instrument, axis and parameter),
        ``fits`` (per axis), :meth:`Identification.to_toml` (the config fragment) and the curves.

    Raises
    ------
    ValueError
        An unknown sensor, a bad option, or a bad log (missing column, a value that is not a
        finite number, time not increasing or not evenly spaced, too short for tau_max > 10
        tau_min; the message names the column and row).
    FileNotFoundError
        No such file.

    Examples
    --------
    >>> import nanoauv
    >>> run = nanoauv.simulate("static", duration_s=300.0, seed=1)
    >>> ident = identify(run, sensor="mag", bootstrap=0)
    >>> sorted(ident.table["parameter"].unique())
    ['B', 'K', 'N', 'T_c']
    >>> "[magnetometer.error]" in ident.to_toml()
    True
    """
    check_sensor(sensor)
    _check_number("tau_min", tau_min, low=0.0, what="a finite number of seconds > 0")
    if tau_min <= 0:
        raise ValueError(f"tau_min must be a finite number of seconds > 0, got {tau_min!r}")
    if tau_max is not None:
        _check_number("tau_max", tau_max, low=0.0, what="a finite number of seconds > 0")
    _check_number("bootstrap", bootstrap, low=0, what="an integer >= 0", integer=True)
    _check_number("seed", seed, low=0, what="an integer >= 0", integer=True)
    _check_number("points_per_decade", points_per_decade, low=2, what="an integer >= 2", integer=True)
    _check_number("max_ci_ratio", max_ci_ratio, low=1.0, what="a number > 1")
    if not (isinstance(confidence, (int, float)) and 0.0 < confidence < 1.0):
        raise ValueError(f"confidence must be a number in (0, 1), got {confidence!r}")
    df, name = load_log(log, sensor)
    data = check_log(df, sensor, name)
    lo = max(float(tau_min), data.dt)
    hi = data.duration_s / 10.0 if tau_max is None else float(tau_max)
    if hi > data.duration_s / 2.0:
        raise ValueError(f"tau_max must be at most half the log ({data.duration_s / 2:.6g} s), got {hi!r}")
    if hi < 10.0 * lo:
        raise ValueError(f"{name}: {data.duration_s:.6g} s of samples are too short: the fit needs tau_max "
                         f"({hi:.6g} s) >= 10 tau_min ({10 * lo:.6g} s)" +
                         (f", i.e. a log of at least {100 * lo:.6g} s" if tau_max is None else ""))
    from threadpoolctl import threadpool_limits

    seq = np.random.SeedSequence(int(seed))
    axes = []
    with threadpool_limits(limits=1, user_api="blas"):  # small matrices: one thread is faster and reproducible
        for (inst, cols, _), child in zip(INSTRUMENTS[sensor], seq.spawn(len(INSTRUMENTS[sensor]))):
            for (ax, col), sub in zip(zip("xyz", cols), child.spawn(3)):
                axes.append(fit_axis(inst, ax, col, data.columns[col], data.dt, tau_min=lo, tau_max=float(hi),
                                     per_decade=int(points_per_decade), bootstrap=int(bootstrap),
                                     rng=np.random.default_rng(sub), level=float(confidence)))
    table, fits = _tables(axes, data, float(max_ci_ratio))
    return Identification(sensor, table, fits, axes, data.dt, data.duration_s, name, int(bootstrap),
                          float(confidence))
