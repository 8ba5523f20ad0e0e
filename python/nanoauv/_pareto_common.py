"""Names, units and input checks shared by :mod:`nanoauv.pareto_analysis` and
:mod:`nanoauv.pareto_heuristics` (re-exported by the former): the ``"<loop>:<metric>"`` columns of
a table of evaluated tuning vectors, their units and plain words.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from ._api import LOOPS
from .tables import summary_units, with_units

__all__ = ["metric_unit", "metric_label", "metric_columns", "METRIC_WORDS", "TRACKING_COLUMNS"]

#: The closed-loop tracking errors the heuristics relate everything to.
TRACKING_COLUMNS = ("closed:max_tracking_error_m", "closed:rms_tracking_error_m")
#: Plain words for the metrics of a ``"<loop>:<metric>"`` column (figure labels, the heuristics' text).
METRIC_WORDS: dict[str, str] = {
    "rms_position_error_m": "RMS position error",
    "rms_velocity_error_m_s": "RMS velocity error",
    "rms_roll_error_deg": "RMS roll error",
    "rms_pitch_error_deg": "RMS pitch error",
    "rms_yaw_error_deg": "RMS yaw error",
    "rms_euler_error_deg": "RMS Euler-angle error",
    "max_rms_euler_angle_error_deg": "largest per-angle RMS Euler error",
    "rms_accel_bias_error_m_s2": "RMS accelerometer-bias error",
    "rms_gyro_bias_error_deg_h": "RMS gyro-bias error",
    "rms_current_error_m_s": "RMS water-current error",
    "max_tracking_error_m": "max tracking error",
    "rms_tracking_error_m": "RMS tracking error",
}
_PARAM = re.compile(r"^a[0-9]+$")  # a1..a5, the tuning vector
_LOOP_WORDS = {"open": "OL", "closed": "CL"}
# unit suffixes of a metric's name, longest first (``_m_s`` is m/s, not s)
_SUFFIX_UNITS = (("_m_s2", "m/s^2"), ("_m_s", "m/s"), ("_deg_h", "deg/h"), ("_deg", "deg"), ("_m", "m"),
                 ("_s", "s"))


# --------------------------------------------------------------------------------------------
# names and units of the "<loop>:<metric>" columns


def _split(column: str) -> tuple[str | None, str]:
    loop, sep, metric = str(column).partition(":")
    return (loop, metric) if sep and loop in LOOPS else (None, str(column))


def metric_unit(column: str) -> str:
    """The unit of a metric column, from the core's summary units or the name's unit suffix.

    Parameters
    ----------
    column : str
        A metric, bare (``"rms_velocity_error_m_s"``) or with its loop (``"closed:..."``).

    Returns
    -------
    str
        The core's unit of the metric (:func:`nanoauv.tables.summary_units`) when it has one,
        else the unit its suffix names (``_m`` m, ``_m_s`` m/s, ``_m_s2`` m/s^2, ``_deg`` deg,
        ``_deg_h`` deg/h, ``_s`` s), else ``"-"``.

    Examples
    --------
    >>> metric_unit("open:rms_position_error_m"), metric_unit("closed:rms_velocity_error_m_s")
    ('m', 'm/s')
    """
    _, metric = _split(column)
    core = summary_units()
    if metric in core:
        return core[metric]
    for suffix, unit in _SUFFIX_UNITS:
        if metric.endswith(suffix):
            return unit
    return "-"


def metric_label(column: str, unit: bool = True) -> str:
    """Plain words for a metric column, e.g. ``"OL RMS position error (m)"``.

    Parameters
    ----------
    column : str
        ``"<loop>:<metric>"`` or a bare metric; an unknown metric is its name without the unit
        suffix, underscores as spaces.
    unit : bool, default True
        Append the unit in parentheses.

    Returns
    -------
    str
        ``OL`` (open loop) or ``CL`` (closed loop), the metric's words and its unit.

    Examples
    --------
    >>> metric_label("closed:max_tracking_error_m")
    'CL max tracking error (m)'
    >>> metric_label("open:rms_gyro_bias_error_deg_h", unit=False)
    'OL RMS gyro-bias error'
    """
    loop, metric = _split(column)
    words = METRIC_WORDS.get(metric)
    if words is None:
        bare = metric
        for suffix, _ in _SUFFIX_UNITS:
            if bare.endswith(suffix):
                bare = bare[: -len(suffix)]
                break
        words = bare.replace("_", " ")
    text = f"{_LOOP_WORDS[loop]} {words}" if loop else words
    u = metric_unit(column)
    return f"{text} ({u})" if unit and u not in ("-", "1") else text


def metric_columns(df: pd.DataFrame, loop: str | None = None) -> list[str]:
    """The ``"<loop>:<metric>"`` columns of a table whose metric is one of
    :data:`nanoauv._objective.METRICS` (not a loop's ``J``, ``g`` or ``crashed``, which repeat
    metrics or are flags), in its column order.

    Parameters
    ----------
    df : pandas.DataFrame
        One row per evaluated vector.
    loop : {"open", "closed"}, optional
        Only that loop's columns; default both.

    Returns
    -------
    list of str

    Raises
    ------
    ValueError
        ``df`` not a DataFrame, or an unknown ``loop``.

    Examples
    --------
    >>> df = pd.DataFrame(columns=["a1", "open:rms_position_error_m", "closed:max_tracking_error_m"])
    >>> metric_columns(df)
    ['open:rms_position_error_m', 'closed:max_tracking_error_m']
    >>> metric_columns(df, loop="closed")
    ['closed:max_tracking_error_m']
    """
    _frame(df)
    if loop is not None and loop not in LOOPS:
        raise ValueError(f"loop must be one of {', '.join(map(repr, LOOPS))} or None; got {loop!r}")
    from ._objective import METRICS

    out = []
    for c in map(str, df.columns):
        lp, metric = _split(c)
        if lp is not None and metric in METRICS and (loop is None or lp == loop):
            out.append(c)
    return out


def _units(df: pd.DataFrame, extra: Mapping[str, str] | None = None) -> pd.DataFrame:
    units = {c: metric_unit(c) for c in metric_columns(df)}
    units.update({c: "1" for c in ("index", "seed") if c in df.columns})
    units.update(extra or {})
    return with_units(df, units)


# --------------------------------------------------------------------------------------------
# checks shared by the functions here and in pareto_heuristics


def _frame(df: Any, name: str = "df") -> pd.DataFrame:
    if not isinstance(df, pd.DataFrame):
        raise ValueError(f"{name} must be a pandas DataFrame (one row per evaluated tuning vector), "
                         f"got {type(df).__name__}")
    return df


def _columns(df: pd.DataFrame, cols: Any, name: str, *, at_least: int = 1) -> list[str]:
    """``cols`` as a list of distinct column names of ``df`` (a single name allowed)."""
    if isinstance(cols, str):
        cols = [cols]
    if not isinstance(cols, Sequence) or not all(isinstance(c, str) for c in cols):
        raise ValueError(f"{name} must be a sequence of column names, got {cols!r}")
    out = list(dict.fromkeys(cols))
    if len(out) != len(cols):
        raise ValueError(f"{name} names a column twice: {list(cols)}")
    if len(out) < at_least:
        raise ValueError(f"{name} must name at least {at_least} column{'s' if at_least > 1 else ''}, got {list(cols)}")
    allowed = [str(c) for c in df.columns if _split(str(c))[0] is not None or _PARAM.match(str(c))]
    allowed = allowed or [str(c) for c in df.columns]
    for c in out:
        if c not in df.columns:
            raise ValueError(f"{name}: {c!r} is not a column of the table; allowed: {', '.join(allowed) or '(none)'}")
    return out


def _values(df: pd.DataFrame, cols: Sequence[str]) -> np.ndarray:
    try:
        return df[list(cols)].to_numpy(dtype=float, copy=True)
    except (TypeError, ValueError):
        raise ValueError(f"the columns {list(cols)} must be numeric") from None


def _crashed(df: pd.DataFrame) -> np.ndarray:
    """The ``crashed`` flags (False without the column; a missing flag counts as crashed)."""
    if "crashed" not in df.columns:
        return np.zeros(len(df), dtype=bool)
    return pd.array(df["crashed"], dtype="boolean").fillna(True).to_numpy(dtype=bool)


def _usable(df: pd.DataFrame, cols: Sequence[str], *, feasible_only: bool = True) -> np.ndarray:
    """Rows that did not crash and have a finite value in every column of ``cols``; with
    ``feasible_only`` and a ``feasible`` column (a study's: not crashed and g <= g_max), only the
    feasible ones (an infeasible vector is never on the front and adds no hypervolume)."""
    ok = ~_crashed(df) & np.isfinite(_values(df, cols)).all(axis=1)
    if feasible_only and "feasible" in df.columns:
        ok &= pd.array(df["feasible"], dtype="boolean").fillna(False).to_numpy(dtype=bool)
    return ok
