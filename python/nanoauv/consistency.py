"""Filter consistency: the NIS of every measurement update and the NEES against the truth,
summarised as chi-square tests (Bar-Shalom, Li & Kirubarajan 2001, §5.4; docs/models.md §6.7).

The core records the measures (``crates/nanoauv-core/src/nav/consistency.rs``); this module
judges them:

* :func:`consistency_table`: one row per sensor with updates (``nis_<sensor>``) and per NEES
  quantity (``nees`` over every error-state coordinate with a truth, ``nees_pos``,
  ``nees_vel``, ``nees_att``) of a :class:`nanoauv.Run` (of :func:`nanoauv.simulate` or of a
  replay): the time average (ANIS / ANEES), its expected value (the degrees of freedom), the
  95 % two-sided band of the time average and the fraction of the samples inside the per-sample
  95 % band.
* :func:`chi2_band`: those bands.
* :func:`pooled_anis`, :func:`pooled_anees`: the time averages pooled over the runs of
  :func:`nanoauv.evaluate` (from its ``sum_*`` and ``count_*`` columns).
* :func:`stream_gaps`: the gaps of a sensor stream (e.g. the USBL outages of a logged run).

**What the band of the time average assumes.** ``n`` independent samples of a consistent filter
give ``n * mean ~ chi2(n * dof)``, so the mean lies in ``chi2.ppf([0.025, 0.975], n * dof) / n``
with probability 0.95. The innovations of a consistent filter are white, so the NIS samples of
one sensor satisfy this. The NEES samples (1 Hz) do not: the estimation error is correlated over
many seconds even in a consistent filter, so the NEES band is too narrow. A mean far outside it
still means an inconsistent filter; a mean just outside it does not.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from scipy.stats import chi2

from ._api import NIS_SENSORS, with_units

__all__ = ["consistency_table", "chi2_band", "pooled_anis", "pooled_anees", "stream_gaps", "TABLE_COLUMNS",
           "NEES_BLOCKS", "LEVEL"]

#: Two-sided probability of the bands.
LEVEL = 0.95
#: The NEES blocks of the ``nees`` table (3 degrees of freedom each): position (NED), body linear
#: velocity, attitude (the body-frame rotation-vector error).
NEES_BLOCKS: dict[str, int] = {"pos": 3, "vel": 3, "att": 3}
#: Columns of :func:`consistency_table`.
TABLE_COLUMNS = ["quantity", "dof", "samples", "mean", "expected", "band_lo", "band_hi", "inside_band",
                 "fraction_inside"]
_UNITS = {"quantity": "-", "dof": "1", "samples": "1", "mean": "1", "expected": "1", "band_lo": "1",
          "band_hi": "1", "inside_band": "-", "fraction_inside": "1"}


def chi2_band(dof: Any, n: int = 1, level: float = LEVEL) -> tuple[float, float]:
    """The two-sided ``level`` band of the mean of ``n`` independent chi-square samples.

    Parameters
    ----------
    dof : int or array_like of int
        Degrees of freedom of each sample (one number for all, or one per sample).
    n : int, default 1
        Number of samples (ignored when ``dof`` gives one per sample): ``n = 1`` is the band of
        one sample.
    level : float, default 0.95
        Probability of the band, in (0, 1).

    Returns
    -------
    lo, hi : float
        ``chi2.ppf([(1 - level) / 2, (1 + level) / 2], D) / n`` with ``D`` the total degrees of
        freedom (``n * dof``): the mean of the samples of a consistent filter lies inside with
        probability ``level``.

    Raises
    ------
    ValueError
        ``dof`` not positive, ``n`` < 1 or ``level`` outside (0, 1).

    Examples
    --------
    >>> [round(v, 3) for v in chi2_band(3)]  # one sample of a 3-dimensional NIS
    [0.216, 9.348]
    >>> [round(v, 3) for v in chi2_band(3, n=100)]  # the mean of 100 of them
    [2.539, 3.499]
    """
    d = np.asarray(dof, dtype=float).ravel()
    if d.size == 0 or not np.all(np.isfinite(d)) or np.any(d <= 0):
        raise ValueError(f"dof must be > 0, got {dof!r}")
    if not 0.0 < float(level) < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    if d.size > 1:
        n, total = d.size, float(d.sum())
    else:
        if int(n) != n or n < 1:
            raise ValueError(f"n must be a whole number >= 1, got {n!r}")
        n, total = int(n), float(d[0]) * int(n)
    p = (1.0 - float(level)) / 2.0
    return float(chi2.ppf(p, total)) / n, float(chi2.ppf(1.0 - p, total)) / n


def _row(quantity: str, values: np.ndarray, dof: np.ndarray) -> dict[str, Any] | None:
    ok = np.isfinite(values) & np.isfinite(dof) & (dof > 0)
    v, d = values[ok], dof[ok]
    if v.size == 0:
        return None
    lo, hi = chi2_band(d) if v.size > 1 else chi2_band(d[0])
    mean = float(v.mean())
    p = (1.0 - LEVEL) / 2.0
    inside = (v >= chi2.ppf(p, d)) & (v <= chi2.ppf(1.0 - p, d))
    constant = bool(np.all(d == d[0]))
    return {"quantity": quantity, "dof": int(d[0]) if constant else float(d.mean()), "samples": int(v.size),
            "mean": mean, "expected": float(d.mean()), "band_lo": lo, "band_hi": hi,
            "inside_band": bool(lo <= mean <= hi), "fraction_inside": float(inside.mean())}


def _table(run: Any, name: str, need: Sequence[str]) -> pd.DataFrame:
    df = getattr(run, name, None)
    if not isinstance(df, pd.DataFrame):
        raise ValueError(f"run must be a nanoauv.Run (of simulate or replay) with a {name!r} table, "
                         f"got {type(run).__name__}")
    if len(df) and not set(need) <= set(df.columns):
        raise ValueError(f"run.{name} lacks the columns {sorted(set(need) - set(df.columns))}")
    return df


def consistency_table(run: Any) -> pd.DataFrame:
    """Chi-square consistency tests of one run's NIS and NEES (docs/models.md §6.7).

    Parameters
    ----------
    run : Run
        A run of :func:`nanoauv.simulate` or of a replay: its ``nis`` table (one column per
        sensor of :data:`nanoauv._api.NIS_SENSORS`, NaN where that sensor had no update) and its
        ``nees`` table (``nees`` over ``dim`` coordinates, ``pos``, ``vel``, ``att``; empty
        without a truth or reference).

    Returns
    -------
    pandas.DataFrame
        Columns :data:`TABLE_COLUMNS` (``attrs["units"]``: all dimensionless), one row per sensor
        with at least one update (``nis_mag``, ``nis_depth``, ``nis_usbl``, ``nis_ahrs``,
        ``nis_model``, in that order) and, with a truth, per NEES quantity (``nees``,
        ``nees_pos``, ``nees_vel``, ``nees_att``):

        * ``dof``: degrees of freedom of one sample (the measurement dimension; ``dim`` of the
          ``nees`` table, 3 for a block);
        * ``samples``: the number of finite samples n (a NaN NEES, from a marginal covariance
          that is not positive definite, is left out);
        * ``mean``: their time average, ANIS or ANEES; ``expected``: its value for a consistent
          filter, the dof;
        * ``band_lo``, ``band_hi``: the 95 % band of the mean of n independent samples,
          ``chi2.ppf([0.025, 0.975], n * dof) / n`` (:func:`chi2_band`; too narrow for the
          NEES, whose 1 Hz samples are correlated); ``inside_band``: whether the mean is in it;
        * ``fraction_inside``: the fraction of the samples inside the band of one sample,
          ``chi2.ppf([0.025, 0.975], dof)`` (0.95 for a consistent filter).

    Raises
    ------
    ValueError
        ``run`` without ``nis`` and ``nees`` tables, or tables without their columns.

    Examples
    --------
    >>> import nanoauv
    >>> run = nanoauv.simulate("zigzag", navigation="sins", loop="open", seed=1, duration_s=20.0)
    >>> tab = consistency_table(run)
    >>> tab["quantity"].tolist()
    ['nis_mag', 'nis_depth', 'nis_usbl', 'nees', 'nees_pos', 'nees_vel', 'nees_att']
    >>> int(tab.set_index("quantity").loc["nees", "dof"])  # SINS: 15 error-state coordinates
    15
    """
    nis = _table(run, "nis", ["t", *NIS_SENSORS])
    nees = _table(run, "nees", ["t", "nees", "dim", *NEES_BLOCKS])
    rows = []
    for sensor, m in NIS_SENSORS.items():
        if sensor in nis.columns:
            v = nis[sensor].to_numpy(float)
            rows.append(_row(f"nis_{sensor}", v, np.full(v.shape, float(m))))
    if len(nees):
        rows.append(_row("nees", nees["nees"].to_numpy(float), nees["dim"].to_numpy(float)))
        for block, m in NEES_BLOCKS.items():
            v = nees[block].to_numpy(float)
            rows.append(_row(f"nees_{block}", v, np.full(v.shape, float(m))))
    out = pd.DataFrame([r for r in rows if r is not None], columns=TABLE_COLUMNS)
    return with_units(out, _UNITS)


def _one_vector(runs_df: Any, need: Sequence[str]) -> pd.DataFrame:
    if not isinstance(runs_df, pd.DataFrame):
        raise ValueError(f"runs_df must be a DataFrame of nanoauv.evaluate, got {type(runs_df).__name__}")
    missing = [c for c in need if c not in runs_df.columns]
    if missing:
        raise ValueError(f"runs_df lacks the columns {missing} (rows of nanoauv.evaluate have them)")
    if "param_index" in runs_df.columns and runs_df["param_index"].nunique() > 1:
        idx = sorted(runs_df["param_index"].unique().tolist())
        raise ValueError(f"runs_df holds the runs of {len(idx)} parameter vectors (param_index {idx}); pool "
                         f"one vector's rows, e.g. runs_df[runs_df.param_index == {idx[0]}]")
    return runs_df


def pooled_anis(runs_df: pd.DataFrame) -> dict[str, float]:
    """The ANIS of each sensor pooled over runs: the sum of every update's NIS over the sum of
    the numbers of updates (each update weighs the same, whatever its run's length).

    Parameters
    ----------
    runs_df : pandas.DataFrame
        Rows of :func:`nanoauv.evaluate` for one parameter vector (e.g. several trajectories and
        seeds), with the columns ``sum_nis_<sensor>`` and ``count_nis_<sensor>`` of every sensor
        of :data:`nanoauv._api.NIS_SENSORS`.

    Returns
    -------
    dict of str to float
        Sensor name to pooled ANIS (dimensionless; expected: the sensor's measurement dimension,
        ``NIS_SENSORS[sensor]``), for the sensors with at least one update, in the order of
        ``NIS_SENSORS``.

    Raises
    ------
    ValueError
        ``runs_df`` not a DataFrame, without those columns, or with rows of several parameter
        vectors (``param_index``).

    Examples
    --------
    >>> import numpy as np, nanoauv
    >>> rows = nanoauv.evaluate(np.zeros(5), filter="hmm", loop="open", trajectories=["zigzag"],
    ...                         seeds=[0, 1])
    >>> sorted(pooled_anis(rows))  # the HMM filter has no magnetometer update
    ['ahrs', 'depth', 'usbl']
    """
    need = [f"{k}_nis_{s}" for s in NIS_SENSORS for k in ("sum", "count")]
    df = _one_vector(runs_df, need)
    out: dict[str, float] = {}
    for s in NIS_SENSORS:
        count = float(df[f"count_nis_{s}"].sum())
        if count > 0:
            out[s] = float(df[f"sum_nis_{s}"].sum()) / count
    return out


def pooled_anees(runs_df: pd.DataFrame) -> float:
    """The ANEES over the full error state with a truth, pooled over runs (sum of the NEES
    samples over their number).

    Parameters
    ----------
    runs_df : pandas.DataFrame
        Rows of :func:`nanoauv.evaluate` for one parameter vector, with the columns
        ``sum_nees``, ``count_nees`` and ``nees_dim``.

    Returns
    -------
    float
        The pooled ANEES (dimensionless; expected: ``nees_dim``); NaN without NEES samples.

    Raises
    ------
    ValueError
        ``runs_df`` not a DataFrame, without those columns, with rows of several parameter
        vectors, or with several ``nees_dim`` values (runs of different filters).

    Examples
    --------
    >>> import numpy as np, nanoauv
    >>> rows = nanoauv.evaluate(np.zeros(5), filter="mains", loop="open", trajectories=["zigzag"],
    ...                         seeds=[0])
    >>> bool(pooled_anees(rows) > 0), int(rows["nees_dim"].iloc[0])
    (True, 17)
    """
    df = _one_vector(runs_df, ["sum_nees", "count_nees", "nees_dim"])
    have = df[df["count_nees"] > 0]
    dims = sorted(set(have["nees_dim"].astype(int).tolist()))
    if len(dims) > 1:
        raise ValueError(f"runs_df: the runs' NEES have {dims} degrees of freedom (nees_dim); pool one filter's runs")
    count = float(have["count_nees"].sum())
    return float(have["sum_nees"].sum()) / count if count > 0 else float("nan")


def stream_gaps(t: Any, min_gap_s: float = 3.0) -> list[tuple[float, float]]:
    """The gaps of a sensor stream: the intervals between consecutive samples longer than
    ``min_gap_s`` (e.g. the USBL outages of a logged run, whose fixes arrive at 1 Hz).

    Parameters
    ----------
    t : array_like
        Sample times, s (increasing).
    min_gap_s : float, default 3.0
        Shortest interval counted as a gap, s (> 0).

    Returns
    -------
    list of (float, float)
        ``(start_s, duration_s)`` of each gap: from the last sample before it to the first after
        it, in the form of the ``outages`` of :func:`nanoauv.simulate`.

    Raises
    ------
    ValueError
        ``min_gap_s`` not finite and > 0.

    Examples
    --------
    >>> stream_gaps([0.0, 1.0, 2.0, 10.0, 11.0])
    [(2.0, 8.0)]
    """
    if not np.isfinite(min_gap_s) or min_gap_s <= 0:
        raise ValueError(f"min_gap_s must be finite and > 0 s, got {min_gap_s!r}")
    ts = np.asarray(t, dtype=float).ravel()
    ts = ts[np.isfinite(ts)]
    if ts.size < 2:
        return []
    dt = np.diff(ts)
    return [(float(ts[i]), float(dt[i])) for i in np.flatnonzero(dt > min_gap_s)]
