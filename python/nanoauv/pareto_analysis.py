"""The Pareto front between estimation error and tracking error, its hypervolume, and the
comparison of multi-objective optimisers (issue 14), as pure functions on DataFrames.

The input is one row per evaluated tuning vector: ``a1..a5`` (log10 covariance multipliers),
``crashed`` (either loop crashed), ``crash_reason`` and the metrics of both loops as
``"<loop>:<metric>"`` columns (``open:rms_position_error_m``, ``closed:max_tracking_error_m``, ...;
NaN in a loop that crashed); pooled studies add ``filter``, ``optimizer``, ``seed`` and ``index``
(the evaluation number within its study). All objectives are minimised.

* :func:`non_dominated`, :func:`pareto_front`: the non-dominated vectors;
* :func:`hypervolume_2d`: the exact area dominated by a 2-objective set, bounded by a reference
  point; :func:`reference_point`: the rule for that point; :func:`hypervolume_curves`: the
  hypervolume of the first k evaluations of each study;
* :func:`compare_final_hypervolume`: two optimisers' hypervolumes at equal budget, Mann-Whitney U.

The correlation heuristics (:func:`spearman_table`, :func:`heuristics`,
:func:`heuristics_markdown`) live in :mod:`nanoauv.pareto_heuristics` and the column names, units
and words (:func:`metric_unit`, :func:`metric_label`, :func:`metric_columns`) in
``_pareto_common``; both are re-exported here. The figures are in :mod:`nanoauv.plots_pareto`.
scipy and pymoo are imported inside the functions that need them.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from ._pareto_common import (
    METRIC_WORDS,
    TRACKING_COLUMNS,
    _columns,
    _frame,
    _units,
    _usable,
    _values,
    metric_columns,
    metric_label,
    metric_unit,
)
from .pareto_heuristics import (
    TUNING_NAMES,
    Heuristics,
    heuristics,
    heuristics_markdown,
    spearman_table,
    tuning_label,
)
from .tables import with_units

__all__ = ["non_dominated", "pareto_front", "hypervolume_2d", "reference_point", "hypervolume_curves",
           "compare_final_hypervolume", "spearman_table", "heuristics", "heuristics_markdown", "Heuristics",
           "tuning_label", "metric_unit", "metric_label", "metric_columns", "CURVE_COLUMNS", "METRIC_WORDS",
           "TRACKING_COLUMNS", "TUNING_NAMES"]

#: Columns of :func:`hypervolume_curves` after the ``by`` columns.
CURVE_COLUMNS = ["evaluations", "hypervolume"]


def _matrix(F: Any, name: str = "F", dim: int | None = None) -> np.ndarray:
    try:
        a = np.asarray(F, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an (n, m) array of numbers") from None
    if a.ndim == 1 and a.size == 0:
        a = a.reshape(0, dim or 0)
    if a.ndim != 2 or (dim is not None and a.shape[1] != dim):
        want = f"(n, {dim})" if dim is not None else "(n, m)"
        raise ValueError(f"{name} must be an array of shape {want} (one row per point), got shape {a.shape}")
    return a


# --------------------------------------------------------------------------------------------
# the front


def non_dominated(F: Any) -> np.ndarray:
    """Which rows of an objective matrix no other row dominates (all objectives minimised).

    Row j dominates row i when it is no worse in every objective and better in at least one.
    Rows with a non-finite value (NaN, inf) are never non-dominated and dominate nothing; equal
    rows do not dominate each other, so duplicates on the front are all kept.

    Parameters
    ----------
    F : array_like of shape (n, m)
        Objective values, one row per point.

    Returns
    -------
    numpy.ndarray of bool, shape (n,)
        True for the non-dominated rows.

    Raises
    ------
    ValueError
        ``F`` not a 2-D array of numbers.

    Examples
    --------
    >>> non_dominated([[1, 3], [2, 2], [3, 3], [1, 3], [np.nan, 0]]).tolist()
    [True, True, False, True, False]
    """
    from .tuning.multi import non_dominated as mask  # the optimisers' own front (one implementation)

    return mask(_matrix(F))


def pareto_front(df: pd.DataFrame, objectives: Sequence[str]) -> pd.DataFrame:
    """The non-dominated evaluations of a table: the rows that crashed in neither loop, have
    every objective finite and are not dominated by such a row (all objectives minimised).

    Parameters
    ----------
    df : pandas.DataFrame
        One row per evaluated vector (pooled studies give the pooled front; group first for one
        front per study).
    objectives : sequence of str
        At least two distinct metric columns, e.g. ``("open:rms_position_error_m",
        "closed:max_tracking_error_m")``.

    Returns
    -------
    pandas.DataFrame
        Those rows with all their columns (``df``'s index labels kept), sorted by the first
        objective, then the next ones; ``attrs["units"]`` per column. Equal points are all kept.

    Raises
    ------
    ValueError
        ``df`` not a DataFrame, fewer than two objectives, an objective twice or not a column.

    Examples
    --------
    >>> df = pd.DataFrame({"open:rms_position_error_m": [0.9, 0.5, 0.7, 0.4],
    ...                    "closed:max_tracking_error_m": [1.0, 3.0, 2.0, 1.0],
    ...                    "crashed": [False, False, False, True]})
    >>> pareto_front(df, ["open:rms_position_error_m", "closed:max_tracking_error_m"]).index.tolist()
    [1, 2, 0]
    """
    df = _frame(df)
    objs = _columns(df, objectives, "objectives", at_least=2)
    ok = _usable(df, objs)
    nd = np.zeros(len(df), dtype=bool)
    nd[ok] = non_dominated(_values(df, objs)[ok])
    front = df[nd].sort_values(objs, kind="stable")
    return _units(front.copy())


# --------------------------------------------------------------------------------------------
# hypervolume


def _ref(ref: Any, m: int) -> np.ndarray:
    r = np.asarray(ref, dtype=float).ravel() if not isinstance(ref, str) else np.array([np.nan])
    if r.shape != (m,) or not np.all(np.isfinite(r)):
        raise ValueError(f"ref must be {m} finite numbers (one per objective), got {ref!r}")
    return r


def hypervolume_2d(F: Any, ref: Any) -> float:
    """The exact hypervolume (area) dominated by a set of 2-objective points and bounded by a
    reference point (both objectives minimised).

    Sweep over the points by the first objective: each point adds the rectangle between its
    second objective and the lowest second objective before it, as wide as its distance to the
    reference. Points with a non-finite value or not strictly better than ``ref`` in both
    objectives add nothing.

    Parameters
    ----------
    F : array_like of shape (n, 2)
        The points, in the objectives' units.
    ref : array_like of 2 floats
        The reference point (finite), same units; see :func:`reference_point`.

    Returns
    -------
    float
        The area, in the product of the objectives' units (e.g. m^2); 0.0 without a point
        dominating ``ref``.

    Raises
    ------
    ValueError
        ``F`` not of shape (n, 2) or ``ref`` not two finite numbers.

    Examples
    --------
    >>> hypervolume_2d([[1, 3], [2, 1], [3, 3]], ref=[4, 4])  # 3 * 1 + 2 * 2
    7.0
    >>> hypervolume_2d([[5, 1]], ref=[4, 4])
    0.0
    """
    a = _matrix(F, dim=2)
    r = _ref(ref, 2)
    a = a[np.isfinite(a).all(axis=1) & (a < r).all(axis=1)]
    if a.shape[0] == 0:
        return 0.0
    a = a[np.lexsort((a[:, 1], a[:, 0]))]
    low = np.minimum.accumulate(a[:, 1])
    prev = np.concatenate([[r[1]], low[:-1]])
    return float(np.sum((r[0] - a[:, 0]) * (prev - low)))


def _hypervolume(F: np.ndarray, r: np.ndarray) -> float:
    if F.shape[1] == 2:
        return hypervolume_2d(F, r)
    F = F[np.isfinite(F).all(axis=1) & (F < r).all(axis=1)]
    if F.shape[0] == 0:
        return 0.0
    try:  # more than two objectives: pymoo's exact algorithm
        hv = importlib.import_module("pymoo.indicators.hv")
    except ImportError:
        raise ValueError("objectives: the hypervolume of more than 2 objectives needs pymoo "
                         "(pip install pymoo)") from None
    return float(hv.HV(ref_point=r)(F))


def reference_point(df: pd.DataFrame, objectives: Sequence[str], *, margin: float = 0.1) -> np.ndarray:
    """The hypervolume reference point of one comparison: per objective, the worst value of the
    evaluations that crashed in neither loop, over all studies of ``df``, plus ``margin`` of it.

    Why this rule: a reference point must be the same for every optimiser and seed compared
    (their hypervolumes are otherwise not comparable), so it is computed once from the pooled
    table of all of them, and it depends on no optimiser's result more than on another's. With it,
    every finite evaluation of every study lies strictly inside the reference box and counts (the
    margin gives even the worst point a non-zero contribution), so no study gets a zero
    hypervolume because it never beat an arbitrary point. The alternative, the nominal vector's
    objectives x 1.1, would ignore every vector worse than nominal in one objective (the region
    where an optimiser starts) and needs a nominal row that did not crash.
    Call it once on the pooled table and pass the result to every :func:`hypervolume_curves` of
    the comparison; adding a study changes it.

    Parameters
    ----------
    df : pandas.DataFrame
        The evaluations of every study of the comparison.
    objectives : sequence of str
        At least two distinct metric columns.
    margin : float, default 0.1
        Fraction added to the worst value (>= 0): ``worst + margin * max(|worst|, worst - best)``
        (``worst x 1.1`` for positive errors; 1.0 is used in place of a zero scale).

    Returns
    -------
    numpy.ndarray of shape (len(objectives),)
        The reference point, in the objectives' units.

    Raises
    ------
    ValueError
        Bad ``df`` or ``objectives``, ``margin`` not finite and >= 0, or no evaluation with every
        objective finite and no crash.

    Examples
    --------
    >>> df = pd.DataFrame({"open:rms_position_error_m": [0.5, 2.0, 9.0],
    ...                    "closed:max_tracking_error_m": [3.0, 1.0, np.nan], "crashed": [False, False, True]})
    >>> reference_point(df, ["open:rms_position_error_m", "closed:max_tracking_error_m"]).tolist()
    [2.2, 3.3]
    """
    df = _frame(df)
    objs = _columns(df, objectives, "objectives", at_least=2)
    if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not math.isfinite(margin) or margin < 0:
        raise ValueError(f"margin must be a finite number >= 0, got {margin!r}")
    F = _values(df, objs)[_usable(df, objs)]
    if F.shape[0] == 0:
        raise ValueError(f"df has no evaluation without a crash and with every objective finite ({', '.join(objs)})")
    worst, best = F.max(axis=0), F.min(axis=0)
    scale = np.maximum(np.abs(worst), worst - best)
    return worst + float(margin) * np.where(scale > 0, scale, 1.0)


def _by(df: pd.DataFrame, by: Any, name: str = "by") -> list[str]:
    if by is None:
        return []
    if isinstance(by, str):
        by = [by]
    if not isinstance(by, Sequence) or not all(isinstance(c, str) for c in by):
        raise ValueError(f"{name} must be a sequence of column names (e.g. ('optimizer', 'seed')), got {by!r}")
    missing = [c for c in by if c not in df.columns]
    if missing:
        raise ValueError(f"{name}: {missing} not columns of the table (columns: {', '.join(map(str, df.columns))}); "
                         "pass by=() for one study")
    return list(by)


def _groups(df: pd.DataFrame, by: list[str]) -> list[tuple[tuple[Any, ...], pd.DataFrame]]:
    if not by:
        return [((), df)]
    return [(k if isinstance(k, tuple) else (k,), g) for k, g in df.groupby(by, sort=True, dropna=False)]


def hypervolume_curves(df: pd.DataFrame, objectives: Sequence[str], ref: Any,
                       by: Sequence[str] | None = ("optimizer", "seed")) -> pd.DataFrame:
    """The hypervolume of the first k evaluations of each study, k = 1 .. its number of
    evaluations (crashed evaluations count as evaluations but add no volume).

    Parameters
    ----------
    df : pandas.DataFrame
        Pooled evaluations; each study is one combination of the ``by`` columns, in the order of
        its ``index`` column (the evaluation number) when there is one, else in row order.
    objectives : sequence of str
        At least two distinct metric columns (2: :func:`hypervolume_2d`; more: pymoo's ``HV``).
    ref : array_like of floats
        One reference point for every study (:func:`reference_point` of the pooled table).
    by : sequence of str or None, default ("optimizer", "seed")
        The columns that identify a study; ``()`` or None: ``df`` is one study.

    Returns
    -------
    pandas.DataFrame
        Long format: the ``by`` columns, ``evaluations`` (k, 1-based) and ``hypervolume`` (in
        the product of the objectives' units), one row per study and k; non-decreasing in k.

    Raises
    ------
    ValueError
        Bad ``df``, ``objectives`` or ``by`` (a column missing), or ``ref`` not one finite number
        per objective.

    Examples
    --------
    >>> df = pd.DataFrame({"optimizer": "mobo", "seed": 0, "index": [0, 1, 2],
    ...                    "open:rms_position_error_m": [2.0, 1.0, 3.0],
    ...                    "closed:max_tracking_error_m": [2.0, 3.0, 1.0], "crashed": False})
    >>> objs = ["open:rms_position_error_m", "closed:max_tracking_error_m"]
    >>> hypervolume_curves(df, objs, ref=[4, 4])["hypervolume"].tolist()
    [4.0, 5.0, 6.0]
    """
    df = _frame(df)
    objs = _columns(df, objectives, "objectives", at_least=2)
    r = _ref(ref, len(objs))
    cols = _by(df, by)
    parts = []
    for key, g in _groups(df, cols):
        if "index" in g.columns:
            g = g.sort_values("index", kind="stable")
        F = _values(g, objs)
        F[~_usable(g, objs)] = np.nan
        hv, last = np.empty(len(F)), 0.0
        for k in range(len(F)):
            if np.all(np.isfinite(F[k])) and np.all(F[k] < r):
                last = _hypervolume(F[: k + 1], r)
            hv[k] = last
        part = pd.DataFrame({"evaluations": np.arange(1, len(F) + 1), "hypervolume": hv})
        for c, v in zip(cols, key):
            part.insert(cols.index(c), c, v)
        parts.append(part)
    out = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=[*cols, *CURVE_COLUMNS])
    units = [metric_unit(c) for c in objs]
    hv_unit = f"{units[0]}^{len(units)}" if len(set(units)) == 1 else "*".join(units)
    return with_units(out, {"evaluations": "1", "hypervolume": hv_unit})


def compare_final_hypervolume(curves: pd.DataFrame, a: Any, b: Any, *, by: Sequence[str] = ("optimizer", "seed"),
                              evaluations: int | None = None) -> dict[str, Any]:
    """Two optimisers' hypervolumes at equal budget, one value per study (seed), compared by the
    two-sided Mann-Whitney U test (``scipy.stats.mannwhitneyu``).

    Parameters
    ----------
    curves : pandas.DataFrame
        :func:`hypervolume_curves` of the pooled studies (one reference point).
    a, b : str
        Two values of the first ``by`` column (e.g. ``"mobo"`` and ``"nsga2"``).
    by : sequence of str, default ("optimizer", "seed")
        The columns of ``curves`` that identify a study; the first names the optimiser.
    evaluations : int, optional
        Compare the hypervolume after this many evaluations; default the fewest evaluations any
        study of ``a`` or ``b`` has (their final hypervolume when all have the same budget).

    Returns
    -------
    dict
        ``a``, ``b``, ``evaluations``, ``n_a``, ``n_b`` (studies per group), ``median_a``,
        ``median_b``, ``U`` (the statistic of ``a``'s sample), ``p`` (two-sided), and the
        values ``hypervolume_a``, ``hypervolume_b`` (lists, in the order of the ``by`` groups).

    Raises
    ------
    ValueError
        ``curves`` without its columns, ``a`` or ``b`` not in the first ``by`` column or equal,
        or ``evaluations`` not between 1 and the fewest evaluations of a study.

    Examples
    --------
    >>> curves = pd.DataFrame({"optimizer": ["x"] * 4 + ["y"] * 4, "seed": [0, 0, 1, 1] * 2,
    ...                        "evaluations": [1, 2] * 4,
    ...                        "hypervolume": [1.0, 2.0, 1.0, 3.0, 0.5, 0.6, 0.2, 0.4]})
    >>> res = compare_final_hypervolume(curves, "x", "y")
    >>> res["n_a"], res["median_a"], res["median_b"], res["U"]
    (2, 2.5, 0.5, 4.0)
    """
    from scipy.stats import mannwhitneyu

    curves = _frame(curves, "curves")
    cols = _by(curves, by)
    if not cols:
        raise ValueError("by must name at least the optimiser column, e.g. ('optimizer', 'seed')")
    _columns(curves, CURVE_COLUMNS, "curves (columns of hypervolume_curves)", at_least=2)
    names = list(dict.fromkeys(curves[cols[0]].tolist()))
    for name, v in (("a", a), ("b", b)):
        if v not in names:
            raise ValueError(f"{name}: {v!r} is not a {cols[0]} of curves; allowed: {', '.join(map(repr, names))}")
    if a == b:
        raise ValueError(f"a and b must differ, both are {a!r}")
    studies = [(k, g) for k, g in _groups(curves, cols) if k[0] in (a, b)]
    fewest = min(int(g["evaluations"].max()) for _, g in studies)
    if evaluations is None:
        k = fewest
    elif isinstance(evaluations, bool) or not isinstance(evaluations, (int, np.integer)) or not 1 <= evaluations <= fewest:
        raise ValueError(f"evaluations must be a whole number in [1, {fewest}] (the fewest evaluations of a study "
                         f"of {a!r} or {b!r}), got {evaluations!r}")
    else:
        k = int(evaluations)
    values: dict[Any, list[float]] = {a: [], b: []}
    for key, g in studies:
        at = g[g["evaluations"] <= k]
        values[key[0]].append(float(at.loc[at["evaluations"].idxmax(), "hypervolume"]))
    res = mannwhitneyu(values[a], values[b], alternative="two-sided")
    return {"a": a, "b": b, "evaluations": k, "n_a": len(values[a]), "n_b": len(values[b]),
            "median_a": float(np.median(values[a])), "median_b": float(np.median(values[b])),
            "U": float(res.statistic), "p": float(res.pvalue), "hypervolume_a": values[a], "hypervolume_b": values[b]}
