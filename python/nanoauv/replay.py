"""Replay logged measurements through a filter, open loop: :func:`replay`.

The path from simulation to a real vehicle: the filter runs over a log (a ROS 2 bag, a
directory of CSV/Parquet tables, or DataFrames), with no vehicle and no guidance, and gives its
estimate, covariance and consistency (NIS at every update). With a reference track (ground
truth, or a post-processed track) the run also has the error table, the estimation metrics of
:func:`nanoauv.simulate` and the NEES.

What the core does (``crates/nanoauv-core/src/sim/replay.rs``): the filter steps at the IMU
samples with the configured IMU period (or the log's median interval when that differs by more
than 1 %); every other measurement is applied at the first IMU sample at or after it, in the
simulator's order; a gap in the IMU stream is bridged by virtual epochs with the two samples
around it interpolated. Replaying the sensor tables of an open-loop :func:`nanoauv.simulate`
run from its first truth row reproduces its ``estimate``, ``covariance`` and ``nis`` bit for
bit.

Inputs, SI units and the frames of :class:`nanoauv.Run` (NED; body x forward, y starboard,
z down):

==========  ============================================================  ==========================
stream      columns                                                       needed by
==========  ============================================================  ==========================
imu         t, fx, fy, fz (m/s^2, specific force), wx, wy, wz (rad/s)      every filter
mag         t, mx, my, mz (T)                                             every filter
depth       t, pressure (Pa, absolute)                                    optional
usbl        t, n, e, d (m, NED fix of the vehicle)                        optional
control     t, tau_X, tau_Y, tau_Z (N), tau_K, tau_M, tau_N (N m)         ``hmm``, ``mains``
            [, trim_buoyancy (N), trim_mass_x (m)]
==========  ============================================================  ==========================

The reference has the columns of :attr:`nanoauv.Run.truth` (``n, e, d, phi, theta, psi, u, v,
w, p, q, r``; optionally ``current_n, current_e`` and the quaternion ``qw, qx, qy, qz``, which
is used over the Euler angles when present). A directory may hold ``truth.csv`` / a bag
``/ground_truth/odometry``: that is the reference unless ``reference=False``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import _core
from ._api import FILTERS, RUN_TABLES, Run, _choice, _frame
from .config import ConfigLike, as_config_json
from .tables import TABLE_UNITS, with_units

__all__ = ["replay", "load_log", "STREAMS"]

#: The streams of a log and their columns (without ``t``), in the core's order.
STREAMS: dict[str, tuple[str, ...]] = {
    name: tuple(c for c in TABLE_UNITS[name] if c != "t") for name in ("imu", "mag", "depth", "usbl")
}
_CONTROL = tuple(c for c in _core.replay_control_columns() if c != "t")
_TRUTH = tuple(TABLE_UNITS["truth"])
#: Columns a reference must have (the others may be missing: NaN).
_REFERENCE_REQUIRED = ("t", "n", "e", "d", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
_INITIAL = ("n", "e", "d", "qw", "qx", "qy", "qz", "u", "v", "w", "p", "q", "r")
_FORMATS = (".csv", ".parquet")


def _read_dir(path: Path) -> tuple[dict[str, pd.DataFrame], pd.DataFrame | None]:
    from .tables import read_table

    out: dict[str, pd.DataFrame] = {}
    truth = None
    for name in (*STREAMS, "control", "truth"):
        files = [path / f"{name}{ext}" for ext in _FORMATS if (path / f"{name}{ext}").is_file()]
        if len(files) > 1:
            raise ValueError(f"sensors: directory {str(path)!r} has both {files[0].name} and {files[1].name}")
        if files:
            df = read_table(files[0])
            if name == "truth":
                truth = df
            else:
                out[name] = df
    if not out:
        raise ValueError(f"sensors: directory {str(path)!r} has none of imu.csv, mag.csv, ... (.csv or .parquet)")
    return out, truth


def load_log(sensors: Any, *, topics: Mapping[str, str | None] | None = None
             ) -> tuple[dict[str, pd.DataFrame], pd.DataFrame | None]:
    """The streams of a log and its own reference (ground truth), if it has one.

    Parameters
    ----------
    sensors : dict of DataFrame, str or path
        A dict with the keys of :data:`STREAMS` (and ``control``), a directory of CSV/Parquet
        files with those names (as :meth:`nanoauv.Run.save` writes them; ``truth`` is its
        reference), or a ROS 2 bag (:func:`nanoauv.read_rosbag`; its odometry is the reference).
    topics : dict, optional
        Topic names of a bag (:func:`nanoauv.read_rosbag`).

    Returns
    -------
    (dict, DataFrame or None)
        The streams (DataFrames) and the log's reference.

    Raises
    ------
    ValueError
        A path that is neither a bag nor a directory of tables, or an unreadable file.

    Examples
    --------
    >>> import nanoauv, tempfile
    >>> run = nanoauv.simulate("zigzag", navigation="sins", loop="open", duration_s=5.0)
    >>> d = tempfile.mkdtemp()
    >>> _ = run.save(d, format="parquet")
    >>> streams, ref = load_log(d)
    >>> sorted(streams), len(ref) == len(run.truth)
    (['control', 'depth', 'imu', 'mag', 'usbl'], True)
    """
    if isinstance(sensors, Mapping):
        bad = [k for k in sensors if k not in (*STREAMS, "control")]
        if bad:
            raise ValueError(f"sensors: unknown stream {bad[0]!r}; allowed: {', '.join([*STREAMS, 'control'])}")
        for k, v in sensors.items():
            if not isinstance(v, pd.DataFrame):
                raise ValueError(f"sensors[{k!r}] must be a pandas DataFrame, got {type(v).__name__}")
        return dict(sensors), None
    if isinstance(sensors, (str, os.PathLike)):
        from .rosbag import is_rosbag, read_rosbag

        path = Path(sensors)
        if is_rosbag(path):
            return read_rosbag(path, topics=topics)
        if path.is_dir():
            return _read_dir(path)
        raise ValueError(f"sensors: {str(path)!r} is neither a ROS 2 bag nor a directory of CSV/Parquet tables")
    raise ValueError(f"sensors must be a dict of DataFrames, a directory or a ROS 2 bag, got {type(sensors).__name__}")


def _columns(df: pd.DataFrame, name: str, cols: tuple[str, ...], optional: tuple[str, ...] = ()) -> np.ndarray:
    """``df``'s columns ``t, *cols`` (``optional`` ones NaN if missing) as a float (k, n) array."""
    if len(df) == 0:
        return np.zeros((0, 1 + len(cols)))
    out = np.empty((len(df), 1 + len(cols)))
    for j, c in enumerate(("t", *cols)):
        if c in df.columns:
            try:
                out[:, j] = pd.to_numeric(df[c], errors="raise").to_numpy(dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"{name}: column {c!r} must be numeric") from None
        elif c in optional:
            out[:, j] = math.nan
        else:
            raise ValueError(f"{name} is missing column {c!r} (needs {', '.join(('t', *cols))})")
    return np.ascontiguousarray(out)


def _quaternion(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """q_b^n of ZYX Euler angles (Fossen 2011 eq. 2.38), scalar first."""
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def _initial(initial: Any, reference: np.ndarray | None) -> list[float]:
    """The initial state ``[n, e, d, qw, qx, qy, qz, u, v, w, p, q, r]``."""
    if initial is None:
        if reference is None or len(reference) == 0:
            raise ValueError("initial is required without a reference (a mapping with the Run.truth columns "
                             "n, e, d, phi, theta, psi (or qw, qx, qy, qz), u, v, w, p, q, r)")
        initial = dict(zip(_TRUTH, reference[0]))
    if not isinstance(initial, Mapping):
        raise ValueError(f"initial must be a mapping with the Run.truth column names, got {type(initial).__name__}")
    get = dict(initial)
    quat = [get.get(k) for k in ("qw", "qx", "qy", "qz")]
    if not all(v is not None and math.isfinite(float(v)) for v in quat):
        missing = [k for k in ("phi", "theta", "psi") if k not in get]
        if missing:
            raise ValueError(f"initial is missing {missing[0]!r} (give phi, theta, psi or qw, qx, qy, qz)")
        get.update(zip(("qw", "qx", "qy", "qz"), _quaternion(float(get["phi"]), float(get["theta"]),
                                                              float(get["psi"]))))
    missing = [k for k in _INITIAL if k not in get]
    if missing:
        raise ValueError(f"initial is missing {missing[0]!r} (needs {', '.join(_INITIAL)})")
    try:
        return [float(get[k]) for k in _INITIAL]
    except (TypeError, ValueError):
        raise ValueError("initial values must be numbers") from None


def _empty(name: str) -> pd.DataFrame:
    return with_units(pd.DataFrame(columns=list(TABLE_UNITS[name]), dtype=float), TABLE_UNITS[name])


def replay(
    sensors: Any,
    *,
    filter: str,
    params: Any = None,
    config: ConfigLike = None,
    initial: Mapping[str, float] | None = None,
    reference: Any = None,
    topics: Mapping[str, str | None] | None = None,
) -> Run:
    """Run a filter, open loop, over logged measurements (module docstring: streams, timing).

    Parameters
    ----------
    sensors : dict of DataFrame, str or path
        The log: a dict ``{"imu": df, "mag": df, "depth": df, "usbl": df, "control": df}`` with the
        columns of the run's tables (``depth``, ``usbl`` optional; ``control`` for ``hmm`` and
        ``mains``), a directory of CSV/Parquet files with those names, or a ROS 2 bag
        (:func:`load_log`). Times in s on any clock; streams may be irregular and have gaps.
    filter : {"sins", "hmm", "mains"}
        The filter (:data:`nanoauv.FILTERS`).
    params : array_like of shape (5,), optional
        The tuning vector (log10 multipliers; None: nominal).
    config : Config, dict or str, optional
        The configuration (profile); its sensor models are the filter's noise models, its
        ``imu.rate_hz`` the nominal IMU rate.
    initial : mapping, optional
        The initial state, with the :attr:`nanoauv.Run.truth` column names (``n, e, d``,
        ``qw, qx, qy, qz`` or ``phi, theta, psi``, ``u, v, w, p, q, r``); default: the first row
        of the reference. Biases and current start at zero.
    reference : DataFrame, str, path or False, optional
        A track with the :attr:`nanoauv.Run.truth` columns (or a CSV/Parquet file of it); None:
        the log's own ground truth if it has one; False: none.
    topics : dict, optional
        Topic names of a bag (:func:`nanoauv.read_rosbag`).

    Returns
    -------
    Run
        ``estimate``, ``covariance``, ``nis`` (and with a reference ``nees``, :attr:`Run.errors`
        and the estimation metrics in ``summary``); the input streams as ``imu``, ``mag``,
        ``depth``, ``usbl``, ``control``; the reference as ``truth``; ``settings`` says what
        was replayed. A filter that diverged is a result: ``summary["crashed"]`` with its
        ``crash_reason``.

    Raises
    ------
    ValueError
        A missing stream or column, a non-finite value, times that do not increase, values out
        of the instruments' ranges (wrong units), an unknown filter or a bad parameter, each
        named (stream and row).

    Examples
    --------
    >>> import nanoauv
    >>> run = nanoauv.simulate("zigzag", navigation="sins", loop="open", duration_s=20.0, seed=2)
    >>> streams = {k: getattr(run, k) for k in ("imu", "mag", "depth", "usbl")}
    >>> rep = replay(streams, filter="sins", reference=run.truth)
    >>> bool((rep.estimate.to_numpy() == run.estimate.to_numpy()).all())
    True
    """
    _choice("filter", filter, FILTERS)
    streams, own_ref = load_log(sensors, topics=topics)
    if reference is None:
        ref_df = own_ref
    elif reference is False:
        ref_df = None
    elif isinstance(reference, pd.DataFrame):
        ref_df = reference
    elif isinstance(reference, (str, os.PathLike)):
        from .tables import read_table

        ref_df = read_table(reference)
    else:
        raise ValueError(f"reference must be a DataFrame, a CSV/Parquet path, None or False, "
                         f"got {type(reference).__name__}")
    for need in ("imu", "mag"):
        if need not in streams or len(streams[need]) == 0:
            raise ValueError(f"sensors: missing stream {need!r} (every filter needs the IMU and the magnetometer)")
    arrays = {k: _columns(streams[k], f"sensors[{k!r}]", cols) if k in streams else np.zeros((0, 1 + len(cols)))
              for k, cols in STREAMS.items()}
    control = None
    if "control" in streams and len(streams["control"]) > 0:
        control = _columns(streams["control"], "sensors['control']", _CONTROL,
                           optional=("trim_buoyancy", "trim_mass_x"))
    ref = None
    if ref_df is not None and len(ref_df) > 0:
        optional = tuple(c for c in _TRUTH if c not in _REFERENCE_REQUIRED)
        ref = _columns(ref_df, "reference", _TRUTH[1:], optional=optional)
    init = _initial(initial, ref)
    p = None if params is None else [float(x) for x in np.asarray(params, dtype=float).reshape(-1)]
    out = _core.replay(filter, init, arrays["imu"], arrays["mag"], arrays["depth"], arrays["usbl"],
                       control=control, reference=ref, params=p, config_json=as_config_json(config))
    tables = {k: _frame(out[k], k) for k in ("estimate", "covariance", "nis", "nees")}
    for k in ("imu", "mag", "depth", "usbl"):
        tables[k] = with_units(pd.DataFrame(arrays[k], columns=["t", *STREAMS[k]]), TABLE_UNITS[k])
    tables["control"] = (_empty("control") if control is None else
                         with_units(pd.DataFrame(control, columns=["t", *_CONTROL]), TABLE_UNITS["control"]))
    tables["truth"] = (_empty("truth") if ref is None else
                       with_units(pd.DataFrame(ref, columns=list(_TRUTH)), TABLE_UNITS["truth"]))
    tables["reference"] = _empty("reference")
    assert set(tables) == set(RUN_TABLES)
    source = os.fspath(sensors) if isinstance(sensors, (str, os.PathLike)) else "tables"
    return Run(**tables, summary=dict(out["summary"]),
               settings=dict(mode="replay", navigation=filter, source=source, params=p,
                             reference=ref is not None, initial=dict(zip(_INITIAL, init))))
