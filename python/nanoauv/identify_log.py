"""Reading and checking the static sensor log of :func:`nanoauv.identify`.

A log is a table with the time ``t`` (s) and the columns of :attr:`nanoauv.Run.imu` (``fx, fy,
fz`` in m/s², ``wx, wy, wz`` in rad/s) or :attr:`nanoauv.Run.mag` (``mx, my, mz`` in T): a
DataFrame, a :class:`nanoauv.Run`, or a CSV / Parquet file as :meth:`nanoauv.Run.save` writes it
(units in the headers, ``fx [m/s^2]``, read by :func:`nanoauv.tables.read_table`). A directory is
taken for a ROS 2 bag and handed to :func:`read_bag`, the one place a bag reader plugs in.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .names import INSTRUMENTS, SENSORS
from .tables import TABLE_UNITS, read_table

__all__ = ["SENSORS", "INSTRUMENTS", "SensorLog", "load_log", "check_log", "read_bag", "check_sensor",
           "duration_text"]



@dataclass(frozen=True)
class SensorLog:
    """A checked, evenly sampled static log: ``t`` (s), ``columns`` (name → samples, SI), the
    sample period ``dt`` (s) and where it came from."""

    t: np.ndarray
    columns: dict[str, np.ndarray]
    dt: float
    source: str

    @property
    def n_samples(self) -> int:
        return len(self.t)

    @property
    def duration_s(self) -> float:
        """Length of the log, ``n dt`` (s)."""
        return self.n_samples * self.dt


def duration_text(seconds: float) -> str:
    """A log's length for a title: ``"2 h"``, ``"20 min"``, ``"45 s"``."""
    if seconds >= 3600.0:
        return f"{seconds / 3600.0:.3g} h"
    return f"{seconds / 60.0:.3g} min" if seconds >= 60.0 else f"{seconds:.3g} s"


def check_sensor(sensor: Any) -> str:
    """``sensor`` if it is one of :data:`SENSORS`, else a ValueError naming them."""
    if not isinstance(sensor, str) or sensor not in INSTRUMENTS:
        raise ValueError(f"sensor must be one of {', '.join(map(repr, SENSORS))}, got {sensor!r}")
    return sensor


def read_bag(path: Path, sensor: str) -> pd.DataFrame:
    """The sensor's table from a ROS 2 bag (a directory with ``metadata.yaml``, or a ``.db3`` /
    ``.mcap`` file): ``t`` (s) and the columns of :data:`INSTRUMENTS` in SI units, as
    :attr:`nanoauv.Run.imu` / :attr:`nanoauv.Run.mag`, read by :func:`nanoauv.read_rosbag`
    (topics ``/imu/data``, ``/mag/data``; frames converted, units checked)."""
    from .rosbag import read_rosbag

    sensors, _ = read_rosbag(path)
    if sensor not in sensors:
        raise ValueError(f"LOG {path}: the bag has no {sensor} stream (topic {'/imu/data' if sensor == 'imu' else '/mag/data'})")
    return sensors[sensor]


def load_log(log: Any, sensor: str) -> tuple[pd.DataFrame, str]:
    """The log as a DataFrame and a name for it: ``log`` a DataFrame, a :class:`nanoauv.Run`
    (its ``imu`` or ``mag`` table) or a path (CSV, Parquet, or a ROS 2 bag directory)."""
    sensor = check_sensor(sensor)
    if isinstance(log, pd.DataFrame):
        return log, "LOG"
    if hasattr(log, "imu") and hasattr(log, "mag") and not isinstance(log, (str, os.PathLike)):
        return getattr(log, sensor), f"Run.{sensor}"
    if not isinstance(log, (str, os.PathLike)):
        raise ValueError(f"log must be a file path, a DataFrame or a nanoauv.Run, got {type(log).__name__}")
    p = Path(log)
    from .rosbag import is_rosbag

    if is_rosbag(p):
        return read_bag(p, sensor), str(p)
    if p.is_dir():
        raise ValueError(f"LOG {p}: a directory that is not a ROS 2 bag (no metadata.yaml); give the CSV or "
                         "Parquet file, or a bag")
    if not p.exists():
        raise FileNotFoundError(f"LOG {p}: no such file")
    if p.suffix not in (".csv", ".parquet"):
        raise ValueError(f"LOG {p}: must be a .csv or .parquet file or a ROS 2 bag directory")
    if p.stat().st_size == 0:
        raise ValueError(f"LOG {p}: is an empty file")
    try:
        df = read_table(p)
    except pd.errors.EmptyDataError:
        raise ValueError(f"LOG {p}: has no header or data") from None
    except (pd.errors.ParserError, UnicodeDecodeError, OSError) as e:
        if isinstance(e, FileNotFoundError):
            raise
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ValueError(f"LOG {p}: cannot be read as {p.suffix[1:]}: {first}") from None
    return df, str(p)


def _numeric(df: pd.DataFrame, col: str, name: str) -> np.ndarray:
    values = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
    bad = ~np.isfinite(values)
    if bad.any():
        i = int(np.argmax(bad))
        raw = df[col].iloc[i]
        what = "missing or NaN" if pd.isna(raw) else (f"not finite ({raw})" if isinstance(raw, (int, float, np.number))
                                                      else f"not a number ({raw!r})")
        raise ValueError(f"{name}: column '{col}' row {i} (0-based) is {what}")
    return values


def check_log(df: pd.DataFrame, sensor: str, name: str = "LOG") -> SensorLog:
    """Check a static log of ``sensor`` and return it as a :class:`SensorLog`.

    Raises ValueError, naming the column and row: no samples, a missing column, a unit other than
    the core's (when the headers give units), a value that is not a finite number, a time that does
    not increase, or samples not evenly spaced (more than 1 % off the median step).
    """
    sensor = check_sensor(sensor)
    cols = [c for _, axes, _ in INSTRUMENTS[sensor] for c in axes]
    need = ["t", *cols]
    missing = [c for c in need if c not in df.columns]
    if missing:
        have = ", ".join(map(str, df.columns)) or "none"
        raise ValueError(f"{name}: column{'s' if len(missing) > 1 else ''} {', '.join(map(repr, missing))} missing "
                         f"(a {sensor} log needs {', '.join(need)}; it has {have})")
    if len(df) == 0:
        raise ValueError(f"{name}: has no samples (only a header)")
    units = dict(df.attrs.get("units", {}))
    core_units = TABLE_UNITS["mag" if sensor == "mag" else "imu"]
    for c in need:
        if c in units and units[c] != core_units[c]:
            raise ValueError(f"{name}: column '{c}' is in {units[c]!r}; identify needs {core_units[c]!r} (SI, as "
                             "Run.save writes)")
    t = _numeric(df, "t", name)
    values = {c: _numeric(df, c, name) for c in cols}
    if len(t) < 3:
        raise ValueError(f"{name}: has {len(t)} sample(s); the Allan deviation needs many more")
    step = np.diff(t)
    if (step <= 0).any():
        i = int(np.argmax(step <= 0)) + 1
        raise ValueError(f"{name}: column 't' does not increase at row {i} (0-based): t = {t[i]:.9g} s after "
                         f"{t[i - 1]:.9g} s")
    dt = float(np.median(step))
    off = np.abs(step - dt) > 0.01 * dt
    if off.any():
        i = int(np.argmax(off)) + 1
        raise ValueError(f"{name}: samples are not evenly spaced: row {i} (0-based) is {step[i - 1]:.6g} s after the "
                         f"previous one, the median step is {dt:.6g} s (the Allan deviation needs an evenly sampled log)")
    dt = float(t[-1] - t[0]) / (len(t) - 1)  # the mean step: free of the rounding of single steps
    if not math.isfinite(dt) or dt <= 0:
        raise ValueError(f"{name}: column 't' gives no sample period")
    return SensorLog(t=t, columns=values, dt=dt, source=name)
