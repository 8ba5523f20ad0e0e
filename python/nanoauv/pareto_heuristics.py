"""Tuning heuristics for filter designers (issue 14): Spearman rank correlations with bootstrap
intervals between the tuning vector, the open-loop estimation errors and the closed-loop tracking
error, and their reading in plain words. Re-exported by :mod:`nanoauv.pareto_analysis`.

* :func:`spearman_table`: the rank correlation of every pair of columns, with its percentile
  bootstrap interval, scipy's p-value and the number of rows;
* :func:`heuristics`: the two tables of one filter: each open-loop error metric against the
  closed-loop tracking errors, and each tuning parameter a_i against every metric;
* :func:`heuristics_markdown`: "what to tune for tracking", generated from those numbers.

The input is the table of :mod:`nanoauv.pareto_analysis` (one row per evaluated vector, the
metrics as ``"<loop>:<metric>"`` columns). A correlation over an optimiser's evaluations describes
the vectors it tried (they cluster near the front); for a design-of-experiments reading pass the
rows of a space-filling study (random or Sobol vectors) only.
"""

from __future__ import annotations

import math
import warnings
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from ._api import FILTERS
from ._pareto_common import (
    TRACKING_COLUMNS,
    _columns,
    _crashed,
    _frame,
    _split,
    _values,
    metric_columns,
    metric_label,
)
from .tables import with_units

__all__ = ["spearman_table", "heuristics", "heuristics_markdown", "Heuristics", "tuning_label", "TUNING_NAMES",
           "SPEARMAN_COLUMNS"]

#: What each a_i of a filter's tuning vector multiplies (log10 multipliers of these nominal
#: covariances). The core exposes no such names, so this is the one list (a test checks that
#: every filter of :data:`nanoauv.FILTERS` has one).
TUNING_NAMES: dict[str, tuple[str, ...]] = {
    "sins": ("Q_a", "Q_g", "Q_b_a", "Q_b_g", "R_MAG"),
    "hmm": ("Q_nu1", "Q_eta1", "Q_nu2", "Q_eta2", "R_AHRS"),
    "mains": ("Q_a", "Q_g", "Q_b_g", "R_model", "Q_current"),
}
#: Columns of :func:`spearman_table`.
SPEARMAN_COLUMNS = ["x", "y", "rho", "lo", "hi", "p", "n"]
_UNITS = {"x": "-", "y": "-", "rho": "1", "lo": "1", "hi": "1", "p": "1", "n": "1"}
_PARAMS = [f"a{i}" for i in range(1, 6)]
_MIN_ROWS = 3  # fewer rows have no rank correlation
_CACHE_BYTES = 256 * 2**20  # resampled ranks kept for reuse


def tuning_label(column: str, filter: str) -> str:
    """A tuning parameter with what it multiplies, e.g. ``"a4 (Q_b_g)"``.

    Parameters
    ----------
    column : str
        ``"a1"`` .. ``"a5"``.
    filter : str
        A filter of :data:`nanoauv.FILTERS`.

    Returns
    -------
    str
        ``column`` and its covariance name (:data:`TUNING_NAMES`); ``column`` alone when the
        filter has no name list.

    Raises
    ------
    ValueError
        ``column`` not ``a1`` .. ``a5``.

    Examples
    --------
    >>> tuning_label("a4", "sins"), tuning_label("a5", "mains")
    ('a4 (Q_b_g)', 'a5 (Q_current)')
    """
    if column not in _PARAMS:
        raise ValueError(f"column must be one of {', '.join(_PARAMS)}; got {column!r}")
    names = TUNING_NAMES.get(filter)
    return f"{column} ({names[_PARAMS.index(column)]})" if names else column


# --------------------------------------------------------------------------------------------
# Spearman with bootstrap intervals


def _resampled_ranks(v: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The average rank, within each resample, of every original value: ``counts[b, j]`` = how
    often row j is drawn in resample b. A value's rank is the number of drawn values below it
    plus (the number of draws equal to it + 1) / 2, so ties, including the copies a resample
    makes, get the average rank as in ``scipy.stats.rankdata``."""
    order = np.argsort(v, kind="stable")
    s = v[order]
    new = np.concatenate([[True], s[1:] != s[:-1]])
    group = np.empty(v.size, dtype=np.intp)
    group[order] = np.cumsum(new) - 1
    per = np.take(counts, order, axis=1)
    if not new.all():
        per = np.add.reduceat(per, np.flatnonzero(new), axis=1)  # draws per distinct value
    rank = np.cumsum(per, axis=1)
    rank -= (per - 1.0) / 2.0  # below + (per + 1) / 2
    return np.take(rank, group, axis=1)


def _counts(draws: np.ndarray) -> np.ndarray:
    """``counts[b, j]``: how often row j is drawn in resample b (draws: (B, n) row indices)."""
    B, n = draws.shape
    return np.bincount((np.arange(B)[:, None] * n + draws).ravel(), minlength=B * n).reshape(B, n).astype(float)


def _centred(v: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The resamples' ranks of ``v`` less their mean, (n + 1) / 2 (the ranks of n draws always
    sum to n (n + 1) / 2), and the weighted sum of their squares per resample."""
    d = _resampled_ranks(v, counts) - (counts.shape[1] + 1.0) / 2.0
    return d, np.einsum("bj,bj,bj->b", counts, d, d)


def _rho(counts: np.ndarray, x: tuple[np.ndarray, np.ndarray], y: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The Pearson correlation of the resamples' centred ranks, each original row weighted by
    how often it is drawn; NaN where a resample is constant in x or y."""
    sxy = np.einsum("bj,bj,bj->b", counts, x[0], y[0])
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = sxy / np.sqrt(x[1] * y[1])
    return np.where((x[1] > 0) & (y[1] > 0), rho, np.nan)


def _bootstrap_spearman(x: np.ndarray, y: np.ndarray, draws: np.ndarray) -> np.ndarray:
    """Spearman's rho of each resample ``(x[draws[b]], y[draws[b]])`` (draws: (B, n) row
    indices), without materialising the resamples."""
    counts = _counts(draws)
    return _rho(counts, _centred(x, counts), _centred(y, counts))


class _Resamples:
    """The bootstrap resamples of one table: the same draws for every pair that uses the same
    rows (seeded by ``seed`` and those rows only), and each column's resampled ranks computed
    once per row set (kept while they fit in ``_CACHE_BYTES``)."""

    def __init__(self, values: Mapping[str, np.ndarray], n_boot: int, seed: int) -> None:
        self.values, self.B, self.seed = values, n_boot, seed
        self.counts: dict[bytes, np.ndarray] = {}
        self.ranks: dict[tuple[str, bytes], tuple[np.ndarray, np.ndarray]] = {}
        self.kept = 0

    def _keep(self, nbytes: int) -> bool:
        if self.kept + nbytes > _CACHE_BYTES:
            return False
        self.kept += nbytes
        return True

    def _counts(self, rows: np.ndarray) -> tuple[bytes, np.ndarray]:
        key = np.packbits(rows).tobytes() + len(rows).to_bytes(8, "little")
        got = self.counts.get(key)
        if got is None:
            n = int(rows.sum())
            got = _counts(np.random.default_rng([self.seed, zlib.crc32(key)]).integers(0, n, size=(self.B, n)))
            if self._keep(got.nbytes):
                self.counts[key] = got
        return key, got

    def _ranks(self, col: str, key: bytes, rows: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        got = self.ranks.get((col, key))
        if got is None:
            got = _centred(self.values[col][rows], counts)
            if self._keep(got[0].nbytes):
                self.ranks[(col, key)] = got
        return got

    def rho(self, x: str, y: str, rows: np.ndarray) -> np.ndarray:
        """rho of every resample of the pair (x, y) over the rows ``rows`` (a boolean mask)."""
        key, counts = self._counts(rows)
        return _rho(counts, self._ranks(x, key, rows, counts), self._ranks(y, key, rows, counts))


def _whole(value: Any, name: str, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name} must be a whole number >= {low}, got {value!r}")
    return int(value)


def spearman_table(df: pd.DataFrame, x_cols: Sequence[str], y_cols: Sequence[str], n_boot: int = 2000,
                   seed: int = 0, *, level: float = 0.95) -> pd.DataFrame:
    """Spearman's rank correlation of every pair (x, y), with a percentile bootstrap interval.

    Each pair uses the rows that did not crash (``crashed`` False, when there is such a column)
    and have both values finite. The interval resamples those rows with replacement ``n_boot``
    times and takes the ``(1 - level) / 2`` and ``(1 + level) / 2`` quantiles of the resamples'
    rho, each computed on the resample's own ranks (ties averaged; a resample constant in x or y
    is left out). The resamples depend only on ``seed`` and the rows used: pairs over the same rows
    share them.

    Parameters
    ----------
    df : pandas.DataFrame
        One row per evaluated vector.
    x_cols, y_cols : sequence of str
        Numeric columns of ``df`` (a single name allowed); a pair of a column with itself is
        skipped.
    n_boot : int, default 2000
        Bootstrap resamples (>= 1).
    seed : int, default 0
        Seed of the resampling (>= 0).
    level : float, default 0.95
        Coverage of the interval, in (0, 1).

    Returns
    -------
    pandas.DataFrame
        Columns :data:`SPEARMAN_COLUMNS`, one row per pair (x outer, y inner): ``rho``
        (``scipy.stats.spearmanr``), the interval ``lo``, ``hi``, the p-value ``p`` of
        ``spearmanr`` (two-sided, rho = 0) and the rows used ``n``; rho, lo, hi, p are NaN with
        fewer than 3 rows or a constant column.

    Raises
    ------
    ValueError
        ``df`` not a DataFrame, a column missing or not numeric, ``n_boot`` or ``seed`` not whole
        numbers in range, ``level`` not in (0, 1).

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> x = rng.normal(size=200)
    >>> df = pd.DataFrame({"a1": x, "open:rms_position_error_m": x + rng.normal(size=200)})
    >>> tab = spearman_table(df, ["a1"], ["open:rms_position_error_m"], n_boot=500)
    >>> row = tab.iloc[0]
    >>> bool(row.lo < row.rho < row.hi), int(row.n)
    (True, 200)
    """
    from scipy.stats import spearmanr

    df = _frame(df)
    xs = _columns(df, x_cols, "x_cols")
    ys = _columns(df, y_cols, "y_cols")
    B = _whole(n_boot, "n_boot", 1)
    seed = _whole(seed, "seed", 0)
    if isinstance(level, bool) or not isinstance(level, (int, float)) or not 0.0 < level < 1.0:
        raise ValueError(f"level must be a number in (0, 1), got {level!r}")
    q = 100.0 * np.array([(1.0 - level) / 2.0, (1.0 + level) / 2.0])
    values = {c: _values(df, [c])[:, 0] for c in dict.fromkeys(xs + ys)}
    alive = ~_crashed(df)
    boot = _Resamples(values, B, seed)
    rows = []
    for x in xs:
        for y in ys:
            if x == y:
                continue
            ok = alive & np.isfinite(values[x]) & np.isfinite(values[y])
            vx, vy = values[x][ok], values[y][ok]
            n = int(ok.sum())
            rho = lo = hi = p = math.nan
            if n >= _MIN_ROWS and np.ptp(vx) > 0 and np.ptp(vy) > 0:
                res = spearmanr(vx, vy)
                rho, p = float(res.statistic), float(res.pvalue)
                reps = boot.rho(x, y, ok)
                if np.isfinite(reps).any():
                    lo, hi = (float(v) for v in np.nanpercentile(reps, q))
            rows.append({"x": x, "y": y, "rho": rho, "lo": lo, "hi": hi, "p": p, "n": n})
    return with_units(pd.DataFrame(rows, columns=SPEARMAN_COLUMNS), _UNITS)


# --------------------------------------------------------------------------------------------
# the heuristics of one filter


@dataclass(frozen=True)
class Heuristics:
    """The correlation tables of one filter (:func:`heuristics`).

    Attributes
    ----------
    filter : str
        The filter of :data:`nanoauv.FILTERS`.
    tracking : pandas.DataFrame
        :func:`spearman_table` of each open-loop error metric (x) against each closed-loop
        tracking error (y, :data:`nanoauv.pareto_analysis.TRACKING_COLUMNS` present).
    tuning : pandas.DataFrame
        :func:`spearman_table` of each tuning parameter ``a1..a5`` (x) against every metric of
        both loops (y).
    evaluations : int
        Rows of the filter.
    crashed : int
        Of them, those that crashed in a loop (left out of every correlation).
    n_boot : int
        Bootstrap resamples of the intervals.
    level : float
        Coverage of the intervals.
    """

    filter: str
    tracking: pd.DataFrame
    tuning: pd.DataFrame
    evaluations: int
    crashed: int
    n_boot: int
    level: float


def _filter_rows(df: pd.DataFrame, filter: Any) -> pd.DataFrame:
    if not isinstance(filter, str) or filter not in FILTERS:
        raise ValueError(f"filter must be one of {', '.join(map(repr, FILTERS))}; got {filter!r}")
    if "filter" not in df.columns:
        return df
    rows = df[df["filter"] == filter]
    if rows.empty:
        have = sorted(map(str, df["filter"].dropna().unique()))
        raise ValueError(f"filter: df has no rows of {filter!r}; its filters: {', '.join(have) or '(none)'}")
    return rows


def _informative(df: pd.DataFrame, cols: Sequence[str]) -> list[str]:
    """The columns with at least one finite value in a row that did not crash (a filter without
    a state has NaN in its error metric, e.g. SINS's water current)."""
    ok = ~_crashed(df)
    return [c for c in cols if np.isfinite(_values(df, [c])[ok, 0]).any()]


def heuristics(df: pd.DataFrame, filter: str, *, n_boot: int = 2000, seed: int = 0,
               level: float = 0.95) -> Heuristics:
    """The two correlation tables of one filter's evaluations that the heuristics rest on.

    (a) every open-loop error metric (the ``open:`` columns except the tracking errors, which in
    open loop are not the filter's) against the closed-loop tracking errors
    ``closed:max_tracking_error_m`` and ``closed:rms_tracking_error_m``; (b) every tuning
    parameter a1..a5 against every metric of both loops. Metrics NaN in every row (a state the
    filter lacks) are left out.

    Parameters
    ----------
    df : pandas.DataFrame
        Evaluated vectors (``a1..a5``, ``crashed``, the ``"<loop>:<metric>"`` columns), of one
        filter or pooled with a ``filter`` column (then only ``filter``'s rows are used).
    filter : str
        A filter of :data:`nanoauv.FILTERS`.
    n_boot, seed, level
        As in :func:`spearman_table`.

    Returns
    -------
    Heuristics
        The tables ``tracking`` (a) and ``tuning`` (b) and the row counts.

    Raises
    ------
    ValueError
        An unknown ``filter`` or none of its rows, ``a1..a5`` or every closed-loop tracking error
        or every open-loop metric missing, or bad ``n_boot``, ``seed``, ``level``.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> a = rng.uniform(-2, 2, size=(60, 5))
    >>> df = pd.DataFrame(a, columns=[f"a{i}" for i in range(1, 6)]).assign(crashed=False)
    >>> df["open:rms_position_error_m"] = np.exp(a[:, 3] + rng.normal(0, 0.3, 60))
    >>> df["closed:max_tracking_error_m"] = 2 * df["open:rms_position_error_m"] + rng.normal(0, 0.2, 60)
    >>> h = heuristics(df, "sins", n_boot=200)
    >>> h.tracking[["x", "y", "n"]].values.tolist()
    [['open:rms_position_error_m', 'closed:max_tracking_error_m', 60]]
    >>> len(h.tuning)  # a1..a5 x (one OL metric + one CL metric)
    10
    """
    df = _filter_rows(_frame(df), filter)
    missing = [c for c in _PARAMS if c not in df.columns]
    if missing:
        raise ValueError(f"df lacks the tuning parameters {missing} (columns a1..a5 are needed)")
    metrics = metric_columns(df)  # the metrics of both loops (not a loop's J, g or crashed)
    track = _informative(df, [c for c in TRACKING_COLUMNS if c in df.columns])
    if not track:
        raise ValueError(f"df has none of the closed-loop tracking errors {', '.join(TRACKING_COLUMNS)} with a value "
                         "in a row that did not crash")
    track_metrics = {_split(c)[1] for c in TRACKING_COLUMNS}
    ol = _informative(df, [c for c in metrics if _split(c)[0] == "open" and _split(c)[1] not in track_metrics])
    cl = _informative(df, [c for c in metrics if _split(c)[0] == "closed"])
    if not ol:
        raise ValueError("df has no open-loop error metric with a value (columns open:<metric>)")
    return Heuristics(filter=filter, tracking=spearman_table(df, ol, track, n_boot, seed, level=level),
                      tuning=spearman_table(df, _PARAMS, ol + cl, n_boot, seed, level=level),
                      evaluations=len(df), crashed=int(_crashed(df).sum()), n_boot=int(n_boot), level=float(level))


# --------------------------------------------------------------------------------------------
# in words


def _pct(level: float) -> str:
    return f"{100 * level:g} %"


def _clear(row: Any) -> bool:
    """The interval excludes 0."""
    return bool(np.isfinite(row.lo) and np.isfinite(row.hi) and (row.lo > 0 or row.hi < 0))


def _numbers(row: Any) -> str:
    return f"ρ = {row.rho:.2f} [{row.lo:.2f}, {row.hi:.2f}], n = {int(row.n)}"


def _cell(row: Any) -> str:
    if not np.isfinite(row.rho):
        return f"— (n = {int(row.n)})"
    text = f"{row.rho:.2f} [{row.lo:.2f}, {row.hi:.2f}]"
    return f"**{text}**" if _clear(row) else text


def _metric_part(h: Heuristics) -> list[str]:
    tab = h.tracking
    track = list(dict.fromkeys(tab["y"]))
    pct = _pct(h.level)
    out = [f"**Open-loop errors and closed-loop tracking error.** Bold: the {pct} interval excludes 0.", ""]
    for y in track:
        sub = tab[tab["y"] == y]
        clear = [r for r in sub.itertuples() if _clear(r)]
        what = metric_label(y, unit=False)
        if not clear:
            out.append(f"- No open-loop metric goes with the {what}: every {pct} interval includes 0.")
        for r in sorted(clear, key=lambda r: -abs(r.rho)):
            way = "lower" if r.rho > 0 else "higher"
            out.append(f"- lower {metric_label(r.x, unit=False)} goes with {way} {what}: {_numbers(r)}")
    out += ["", "| open-loop metric | " + " | ".join(metric_label(y) for y in track) + " |",
            "|---" * (len(track) + 1) + "|"]
    for x in dict.fromkeys(tab["x"]):
        cells = [_cell(next(tab[(tab["x"] == x) & (tab["y"] == y)].itertuples())) for y in track]
        out.append(f"| {metric_label(x)} | " + " | ".join(cells) + " |")
    return out


def _param_part(h: Heuristics) -> list[str]:
    tab = h.tuning
    track = list(dict.fromkeys(h.tracking["y"]))
    out = ["", "**Tuning parameters and closed-loop tracking error** (a_i: log10 multiplier of the "
           "nominal covariance; the strongest open-loop metrics each one moves in brackets).", ""]
    for a in _PARAMS:
        label = tuning_label(a, h.filter)
        sub = tab[tab["x"] == a]
        clear, unclear = [], []
        for y in track:
            r = next(sub[sub["y"] == y].itertuples())
            what = metric_label(y, unit=False)
            if _clear(r):
                way = "lower" if r.rho > 0 else "higher"
                clear.append(f"{way} {a} goes with lower {what}: {_numbers(r)}")
            elif np.isfinite(r.rho):
                unclear.append(f"{what} ({_numbers(r)})")
            else:
                unclear.append(f"{what} (no correlation: n = {int(r.n)})")
        if unclear:
            clear.append("no clear relation to " + " nor to ".join(unclear))
        text = "; ".join(clear)
        moved = [r for r in sub.itertuples() if _split(r.y)[0] == "open" and _clear(r)]
        moved = sorted(moved, key=lambda r: -abs(r.rho))[:2]
        also = "; ".join(f"{'higher' if r.rho > 0 else 'lower'} {metric_label(r.y, unit=False)}, ρ = {r.rho:.2f}"
                         for r in moved)
        out.append(f"- {label}: {text}" + (f" [higher {a}: {also}]" if also else "") + ".")
    return out


def heuristics_markdown(results: Heuristics | Sequence[Heuristics] | Mapping[str, Heuristics], *,
                        heading: str = "What to tune for tracking") -> str:
    """"What to tune for tracking" in Markdown, generated from :func:`heuristics` (no claim in it
    that is not a number of the tables).

    Per filter: which open-loop error metrics go with the closed-loop tracking error (rho with
    its interval; said plainly when no interval excludes 0) with the table of all of them, and
    for each tuning parameter a_i whether raising or lowering it goes with lower tracking error
    (or that no interval excludes 0), plus the open-loop metrics it moves most.

    Parameters
    ----------
    results : Heuristics, sequence of Heuristics or mapping of str to Heuristics
        One per filter.
    heading : str, default "What to tune for tracking"
        The section's title (a level-2 heading; each filter gets a level-3 heading).

    Returns
    -------
    str
        Markdown, ending in a newline.

    Raises
    ------
    ValueError
        ``results`` holding something other than :class:`Heuristics`, or none.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> a = rng.uniform(-2, 2, size=(80, 5))
    >>> df = pd.DataFrame(a, columns=[f"a{i}" for i in range(1, 6)]).assign(crashed=False)
    >>> df["open:rms_position_error_m"] = np.exp(a[:, 3] + rng.normal(0, 0.3, 80))
    >>> df["closed:max_tracking_error_m"] = df["open:rms_position_error_m"] + rng.normal(0, 0.2, 80)
    >>> text = heuristics_markdown(heuristics(df, "sins", n_boot=200))
    >>> print(next(line for line in text.splitlines() if line.startswith("- a4")))  # doctest: +ELLIPSIS
    - a4 (Q_b_g): lower a4 goes with lower CL max tracking error: ρ = 0.9... [higher a4: higher OL RMS position error, ρ = 0.9...].
    """
    items = list(results.values()) if isinstance(results, Mapping) else (
        [results] if isinstance(results, Heuristics) else list(results))
    if not items or not all(isinstance(h, Heuristics) for h in items):
        raise ValueError("results must be one or more Heuristics (of nanoauv.pareto_analysis.heuristics)")
    lines = [f"## {heading}", "",
             f"Spearman rank correlation ρ over the evaluated tuning vectors that crashed in neither loop, with "
             f"percentile-bootstrap {_pct(items[0].level)} intervals ({items[0].n_boot} resamples of the vectors) and "
             "the number of vectors n. A correlation describes the evaluated vectors; it is not a controlled "
             "experiment."]
    for h in items:
        names = TUNING_NAMES.get(h.filter)
        vec = f"a = [{', '.join(names)}]; " if names else ""
        pairs = int(np.isfinite(h.tracking["lo"]).sum() + np.isfinite(h.tuning["lo"]).sum())
        chance = (1.0 - h.level) * pairs
        lines += ["", f"### {h.filter.upper()}", "",
                  f"{vec}{h.evaluations - h.crashed} of {h.evaluations} evaluations without a crash. Of the {pairs} "
                  f"intervals computed for it, about {chance:.1f} would exclude 0 by chance alone if nothing were related.", ""]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            lines += _metric_part(h) + _param_part(h)
    return "\n".join(lines) + "\n"
