"""Tuning on a logged run (no simulator, and with ``criterion="nis"`` no ground truth):
:func:`replay_objective` and the study evaluator :func:`replay_evaluator` behind
``nanoauv.run_study(log=...)`` / ``nanoauv tune --log BAG --criterion nis``.

Each evaluation replays the log (:func:`nanoauv.replay`) with one tuning vector. J is

* ``criterion="nis"``: the NIS criterion of Chen, Heckman, Julier & Ahmed (2018),
  ``J = sum_s |ln(ANIS_s / m_s)|`` over the sensors with updates (:func:`nanoauv.nis_criterion`):
  a filter whose innovations are as large as it predicts scores 0; no truth needed;
* ``criterion="rms"``: the RMS position error against the log's reference (m), as in
  simulation; needs a reference.

g is the largest per-angle RMS Euler error against the reference (deg), NaN without one; the
study then has no constraint (``g_max`` None). A filter that diverged on the log is a crashed
evaluation, as in simulation.
"""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ._api import CRITERIA, FILTERS, NIS_SENSORS, _choice, nis_criterion
from .config import ConfigLike
from .replay import load_log, replay

__all__ = ["replay_objective", "replay_evaluator", "log_digest"]


def log_digest(log: str | os.PathLike[str]) -> str:
    """SHA-256 of a log (a file, or every file of a directory in name order, with its name): the
    identity of a study tuned on it.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "imu.csv").write_text("t [s]\\n0\\n")
    >>> len(log_digest(d))
    64
    """
    path = Path(log)
    if not path.exists():
        raise ValueError(f"log {str(path)!r} does not exist")
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
    h = hashlib.sha256()
    for f in files:
        h.update(str(f.relative_to(path) if f != path else f.name).encode())
        with open(f, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    return h.hexdigest()


def _row(summary: dict[str, Any], criterion: str) -> dict[str, Any]:
    counts = {s: 1.0 if math.isfinite(summary.get(f"anis_{s}", math.nan)) else 0.0 for s in NIS_SENSORS}
    sums = {s: float(summary[f"anis_{s}"]) if counts[s] else 0.0 for s in NIS_SENSORS}
    crashed = bool(summary["crashed"])
    j = nis_criterion(sums, counts) if criterion == "nis" else float(summary["rms_position_error_m"])
    g = float(summary["max_rms_euler_angle_error_deg"])
    row = {"J": math.nan if crashed else j, "g": math.nan if crashed else g, "crashed": crashed,
           "crash_reason": summary["crash_reason"], "J_uncensored": j, "g_uncensored": g}
    for s in NIS_SENSORS:
        row[f"anis_{s}"] = summary[f"anis_{s}"]
    row.update(rms_position_error_m=summary["rms_position_error_m"], anees=summary["anees"])
    return row


def replay_objective(params: Any, *, log: Any, filter: str, criterion: str = "nis", config: ConfigLike = None,
                     reference: Any = None, topics: Any = None) -> pd.DataFrame:
    """The tuning objective on a log: one row per tuning vector (module docstring).

    Parameters
    ----------
    params : array_like of shape (5,) or (m, 5)
        Tuning vectors (log10 multipliers).
    log : dict of DataFrame, str or path
        The log (:func:`nanoauv.load_log`: a ROS 2 bag, a directory of tables or DataFrames).
    filter : {"sins", "hmm", "mains"}
        The filter.
    criterion : {"nis", "rms"}, default "nis"
        What J measures (module docstring).
    config, reference, topics
        As in :func:`nanoauv.replay`.

    Returns
    -------
    pandas.DataFrame
        ``param_index``, ``a1`` … ``a5``, ``J``, ``g``, ``crashed``, ``crash_reason``,
        ``J_uncensored``, ``g_uncensored``, ``anis_<sensor>``, ``rms_position_error_m``, ``anees``.

    Raises
    ------
    ValueError
        A bad log (:func:`nanoauv.replay`), an unknown filter or criterion, or ``criterion="rms"``
        without a reference.

    Examples
    --------
    >>> import nanoauv
    >>> run = nanoauv.simulate("zigzag", navigation="sins", loop="open", duration_s=20.0, seed=2)
    >>> log = {k: getattr(run, k) for k in ("imu", "mag", "depth", "usbl")}
    >>> obj = replay_objective([[0, 0, 0, 0, 0], [2, 0, 0, 0, 0]], log=log, filter="sins")
    >>> list(obj["param_index"]), bool(obj["J"].notna().all())
    ([0, 1], True)
    """
    _choice("filter", filter, FILTERS)
    _choice("criterion", criterion, CRITERIA)
    x = np.atleast_2d(np.asarray(params, dtype=float))
    if x.ndim != 2 or x.shape[1] != 5:
        raise ValueError(f"params must have shape (5,) or (m, 5), got {np.shape(params)}")
    streams, own = load_log(log, topics=topics) if not isinstance(log, tuple) else log
    ref = own if reference is None else (None if reference is False else reference)
    if criterion == "rms" and ref is None:
        raise ValueError("criterion='rms' needs a reference track (the log has none); use criterion='nis'")
    rows = []
    for i, a in enumerate(x):
        run = replay(streams, filter=filter, params=a, config=config, reference=False if ref is None else ref)
        rows.append({"param_index": i, **{f"a{k + 1}": float(a[k]) for k in range(5)},
                     **_row(run.summary, criterion)})
    return pd.DataFrame(rows)


def replay_evaluator(*, log: Any, filter: str, criterion: str = "nis", config: ConfigLike = None,
                     reference: Any = None, topics: Any = None) -> Any:
    """A study evaluator (``evaluator(x) -> DataFrame``, :func:`nanoauv.run_study`) that scores
    each tuning vector by :func:`replay_objective` on ``log``; the log is read once.

    Examples
    --------
    >>> import nanoauv
    >>> run = nanoauv.simulate("zigzag", navigation="sins", loop="open", duration_s=10.0, seed=2)
    >>> ev = replay_evaluator(log={k: getattr(run, k) for k in ("imu", "mag")}, filter="sins")
    >>> len(ev([[0, 0, 0, 0, 0]]))
    1
    """
    loaded = load_log(log, topics=topics)

    def evaluate(x: np.ndarray) -> pd.DataFrame:
        return replay_objective(x, log=loaded, filter=filter, criterion=criterion, config=config,
                                reference=reference)

    evaluate.__qualname__ = f"nanoauv.replay_objective[{criterion}]"
    return evaluate
