"""The filter-consistency figure (NEES and NIS vs time with their chi-square bands), re-exported
as :func:`nanoauv.plots.plot_consistency`; the conventions of :mod:`nanoauv.plots` (returns the
Figure, draws on the caller's ``axes`` when given, writes files only with a ``path``). The
numbers are those of :func:`nanoauv.consistency.consistency_table`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from scipy.stats import chi2

from ._api import NIS_SENSORS
from .consistency import LEVEL, NEES_BLOCKS, chi2_band, stream_gaps
from .plot_style import (
    _FS,
    _check_formats,
    _filter_color,
    _finish,
    _heading,
    _legend,
    _panels,
    _run_text,
    _style,
    vector_label,
)

__all__ = ["plot_consistency", "SENSOR_LABELS"]

#: What each sensor of :data:`nanoauv._api.NIS_SENSORS` measures, for the panels' titles.
SENSOR_LABELS: dict[str, str] = {"mag": "magnetometer (field, T)", "depth": "depth sensor (pressure, Pa)",
                                 "usbl": "USBL fix (NED position, m)",
                                 "ahrs": "AHRS pseudo-measurement (Euler angles, rad)",
                                 "model": "model velocity aiding (through the water, m/s)"}
_BLOCK_COLORS = {"pos": "tab:purple", "vel": "tab:brown", "att": "tab:cyan"}
_BLOCK_NAMES = {"pos": "position", "vel": "velocity", "att": "attitude"}
_GAP_S = 3.0  # a USBL stream interval longer than this is a gap (fixes at 1 Hz)
_ONE = f"{LEVEL:.0%} band of one sample"
_AVG = f"{LEVEL:.0%} band of the run's time average (n independent samples)"
_DENSE = 3000  # a stream of more samples is drawn as the spread per bin
_DENSE_BIN_S = 5.0
_DENSE_Q = 0.95


def _empty(ax: Axes, title: str, text: str) -> None:
    """A panel without samples (its x axis stays: the columns share it)."""
    ax.set_title(title, fontsize=_FS["note"] + 0.5)
    ax.tick_params(left=False, labelleft=False)
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=_FS["title"], color="0.35")


def _runs_of(runs: Any) -> list[tuple[str | None, Any]]:
    if isinstance(runs, Mapping):
        return [(str(k), v) for k, v in runs.items()]
    if hasattr(runs, "nis"):
        return [(None, runs)]
    if isinstance(runs, Sequence) and not isinstance(runs, str) and all(hasattr(r, "nis") for r in runs):
        return [(None, r) for r in runs]
    raise ValueError(f"runs must be a Run, a sequence of Runs or a mapping of names to Runs, got {type(runs).__name__}")


def _table(run: Any, name: str) -> pd.DataFrame:
    df = getattr(run, name, None)
    if not isinstance(df, pd.DataFrame):
        raise ValueError(f"runs: a run without a {name!r} table ({type(run).__name__})")
    return df


def _has(run: Any, sensor: str) -> bool:
    nis = _table(run, "nis")
    return sensor in nis.columns and bool(np.isfinite(nis[sensor].to_numpy(float)).any())


def _sensor_rows(runs: Sequence[Any], sensors: Sequence[str] | None) -> list[list[str | None]]:
    """Per run the sensors of its NIS rows: the given ones, else those with updates, the ones
    all runs share first (so that they line up in a row), then the others (None: blank)."""
    if sensors is not None:
        bad = [s for s in sensors if s not in NIS_SENSORS]
        if bad:
            raise ValueError(f"sensors: {bad} not among {list(NIS_SENSORS)}")
        return [list(sensors) for _ in runs]
    have = [[s for s in NIS_SENSORS if _has(r, s)] for r in runs]
    common = [s for s in NIS_SENSORS if all(s in h for h in have)]
    per: list[list[str | None]] = [[*common, *(s for s in h if s not in common)] for h in have]
    n = max((len(p) for p in per), default=0)
    return [p + [None] * (n - len(p)) for p in per]


def _outages_of(run: Any, outages: Any) -> tuple[list[tuple[float, float]], str]:
    st = getattr(run, "settings", None) or {}
    if isinstance(outages, str):
        if outages != "gaps":
            raise ValueError(f"outages must be None, 'gaps' or a sequence of (start_s, duration_s), got {outages!r}")
    elif outages is not None:
        return [(float(a), float(b)) for a, b in outages], "USBL outage"
    elif "outages" in st:
        return [(float(a), float(b)) for a, b in st["outages"] or ()], "USBL outage"
    usbl = getattr(run, "usbl", None)
    t = usbl["t"].to_numpy(float) if isinstance(usbl, pd.DataFrame) and "t" in usbl.columns else []
    return stream_gaps(t, _GAP_S), f"USBL gap > {_GAP_S:g} s"


def _column_head(run: Any, label: str | None) -> str:
    st = getattr(run, "settings", None) or {}
    if st.get("mode") == "replay":  # nanoauv.replay: no loop, no seed, the log's name
        source = Path(str(st.get("source") or "log")).name
        return f"{str(st.get('navigation', '')).upper()} replay of {source}, {vector_label(st.get('params'), label)}"
    return _run_text(run, None, label)


def _moving_mean(t: np.ndarray, v: np.ndarray, window: float) -> np.ndarray:
    """Centred moving average of the samples within ``window`` seconds."""
    c = np.concatenate([[0.0], np.cumsum(v)])
    lo = np.searchsorted(t, t - window / 2, "left")
    hi = np.searchsorted(t, t + window / 2, "right")
    return (c[hi] - c[lo]) / (hi - lo)


def _samples(df: pd.DataFrame, col: str, dof: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if col not in df.columns:
        return np.empty(0), np.empty(0), np.empty(0)
    t, v = df["t"].to_numpy(float), df[col].to_numpy(float)
    d = df[dof].to_numpy(float) if isinstance(dof, str) else np.full(v.shape, float(dof))
    ok = np.isfinite(t) & np.isfinite(v) & np.isfinite(d) & (d > 0)
    return t[ok], v[ok], d[ok]


def _proxies(ax: Axes, blocks: bool, dense: bool, window: float) -> None:
    """Legend entries in neutral colours (the data are drawn in each filter's colour)."""
    ax.plot([], [], ls="none", marker=".", ms=5, color="0.35", label="samples (in the filter's colour)")
    if dense:
        ax.step([], [], color="0.35", lw=0.8,
                label=f"{(1 - _DENSE_Q) / 2:.1%} and {(1 + _DENSE_Q) / 2:.1%} quantiles of the samples per "
                      f"{_DENSE_BIN_S:g} s (streams of > {_DENSE} samples)")
    ax.plot([], [], color="0.35", lw=1.4, label=f"{window:g} s moving average")
    if blocks:
        for b in NEES_BLOCKS:
            ax.plot([], [], color=_BLOCK_COLORS[b], lw=1.4, label=f"NEES per block: {_BLOCK_NAMES[b]}")


def _bands(ax: Axes, dof: float, n: int, mean: float | None) -> tuple[tuple[float, float], tuple[float, float]]:
    """The per-sample band (grey), the expected value (dotted), the band of the time average
    of ``n`` samples (dashed) and the time average (solid)."""
    one, avg = chi2_band(dof), chi2_band(dof, n=n)
    ax.axhspan(one[0], one[1], color="0.5", alpha=0.16, lw=0, label=_ONE, zorder=0)
    ax.axhline(dof, color="k", lw=0.8, ls=":", label="expected value (degrees of freedom)", zorder=4)
    for y in avg:
        ax.axhline(y, color="k", lw=0.8, ls="--", label=_AVG, zorder=4)
    if mean is not None:
        ax.axhline(mean, color="0.15", lw=1.2, label="time average over the run", zorder=4)
    return one, avg


def _stats(mean: float, avg: tuple[float, float], n: int, inside: float, what: str) -> str:
    where = "inside" if avg[0] <= mean <= avg[1] else "outside"
    return (f"{what} {mean:.3g}, {where} [{avg[0]:.3g}, {avg[1]:.3g}] (n = {n}); "
            f"{inside:.0%} of samples in grey")


def _series(ax: Axes, t: np.ndarray, v: np.ndarray, color: str, window: float) -> None:
    if v.size > _DENSE:  # a 100 Hz stream: the spread of the samples per bin, not 40 000 dots
        edges = np.arange(t[0], t[-1] + _DENSE_BIN_S, _DENSE_BIN_S)
        k = np.searchsorted(edges, t, "right") - 1
        q = (1.0 - _DENSE_Q) / 2
        lo, hi = np.full(len(edges), np.nan), np.full(len(edges), np.nan)
        for i in np.unique(k):
            lo[i], hi[i] = np.quantile(v[k == i], [q, 1.0 - q])
        for y in (lo, hi):
            ax.step(edges, y, where="post", color=color, lw=0.8, alpha=0.8, zorder=2)
    else:
        ax.plot(t, v, ls="none", marker=".", ms=2.2, color=color, alpha=0.45, rasterized=True, zorder=2)
    ax.plot(t, _moving_mean(t, v, window), color=color, lw=1.4, zorder=3)


def _limits(v: np.ndarray, one: tuple[float, float]) -> tuple[float, float]:
    pos = v[v > 0]
    if not pos.size:
        return one[0] / 3, one[1] * 3
    return min(one[0] / 3, float(np.quantile(pos, 0.01))), max(one[1] * 3, float(pos.max()) * 1.5)


def _panel(ax: Axes, df: pd.DataFrame, col: str, dof: Any, color: str, window: float, what: str,
           title: str) -> tuple[float, float] | None:
    """One quantity vs time; returns the y range of its data and bands (None: no data)."""
    t, v, d = _samples(df, col, dof)
    if v.size == 0:
        _empty(ax, title, "no samples (no truth)" if what == "ANEES" else "no updates")
        return None
    m = float(d[0]) if np.all(d == d[0]) else float(np.median(d))  # the dof of a replay's NEES may vary
    one, avg = _bands(ax, m, v.size, float(v.mean()))
    if not np.all(d == d[0]):
        avg = chi2_band(d)
    _series(ax, t, v, color, window)
    p = (1.0 - LEVEL) / 2.0
    inside = float(np.mean((v >= chi2.ppf(p, d)) & (v <= chi2.ppf(1.0 - p, d))))
    ax.set_title(f"{title}\n{_stats(float(v.mean()), avg, v.size, inside, what)}", fontsize=_FS["note"] + 0.5)
    return _limits(v, one)


def _blocks_panel(ax: Axes, nees: pd.DataFrame, window: float) -> tuple[float, float] | None:
    title = "NEES per block (3 degrees of freedom each)"
    have = [b for b in NEES_BLOCKS if _samples(nees, b, NEES_BLOCKS[b])[1].size]
    if not have:
        _empty(ax, title, "no samples (no truth)")
        return None
    n = _samples(nees, have[0], 3)[1].size
    one, avg = _bands(ax, 3.0, n, None)
    means, lims = [], [_limits(np.empty(0), one)]
    for b in have:
        t, v, _ = _samples(nees, b, NEES_BLOCKS[b])
        _series(ax, t, v, _BLOCK_COLORS[b], window)
        means.append(f"{_BLOCK_NAMES[b][:3]}. {v.mean():.3g}")
        lims.append(_limits(v, one))
    ax.set_title(f"{title}\nANEES {', '.join(means)}; band [{avg[0]:.3g}, {avg[1]:.3g}] (n = {n})",
                 fontsize=_FS["note"] + 0.5)
    return min(x[0] for x in lims), max(x[1] for x in lims)


def _shade(ax: Axes, outages: Sequence[tuple[float, float]], t_max: float, label: str) -> None:
    for start, dur in outages:
        if start < t_max:
            ax.axvspan(start, min(start + dur, t_max), color="tab:red", alpha=0.10, lw=0, label=label, zorder=1)


def plot_consistency(runs: Any, path: str | Path | None = None, *, outages: Any = None,
                     sensors: Sequence[str] | None = None, blocks: bool = True, window_s: float = 30.0,
                     axes: Any = None, formats: Sequence[str] = ("png", "pdf"), profile: str | None = None,
                     label: str | None = None, title: str | None = None) -> Figure:
    """Filter consistency vs time t (s): the NEES against the truth (1 Hz) and the NIS of every
    measurement update, each with the 95 % chi-square band of one sample (grey), the expected
    value (dotted), the run's time average (solid) and the 95 % band of that average for
    independent samples (dashed; too narrow for the correlated NEES samples, docs/models.md
    §6.7); the samples as dots, a moving average as a line (log y); the USBL outages shaded.

    One column per run; rows: the NEES over every error-state coordinate with a truth, the NEES
    per block (position, velocity, attitude; with ``blocks``), then one row per sensor.

    Parameters
    ----------
    runs : Run, sequence of Run or mapping of str to Run
        Runs of :func:`nanoauv.simulate` with a filter, or replays (their ``nis``, ``nees``,
        ``usbl`` tables and ``settings``); a mapping's keys head the columns. A run without a
        truth (empty ``nees``) gets "no data" NEES panels.
    path : str or Path, optional
        Also write the figure there, once per entry of ``formats`` (see
        :func:`nanoauv.plots.save_figure`).
    outages : None, "gaps" or sequence of (start_s, duration_s), optional
        The shaded USBL outages, s. None: each run's ``settings["outages"]`` where it has them,
        else (a replay) the intervals of more than 3 s between its USBL fixes; ``"gaps"``: those
        intervals for every run; a sequence: these for every run.
    sensors : sequence of str, optional
        The sensors of the NIS rows (keys of :data:`nanoauv._api.NIS_SENSORS`), the same for
        every run; default per run the sensors with updates, those all runs share first.
    blocks : bool, default True
        Draw the row of per-block NEES.
    window_s : float, default 30.0
        Width of the centred moving average, s (> 0).
    axes : sequence of Axes, optional
        ``rows x columns`` Axes, row-major (columns = runs; rows = 1 + ``blocks`` + the number of
        NIS rows); default a new figure.
    formats : sequence of {"png", "pdf", "svg"}, default ("png", "pdf")
    profile, label, title : str, optional
        The profile and the parameter vector's name for the titles (default
        :func:`nanoauv.plots.vector_label` of each run); ``title`` replaces the figure's title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn on (the caller's when ``axes`` is given).

    Raises
    ------
    ValueError
        ``runs`` not runs, an unknown sensor, ``window_s`` not > 0, bad ``outages``, ``axes`` not
        one Axes per panel, or a bad format.

    Examples
    --------
    >>> import nanoauv
    >>> run = nanoauv.simulate("zigzag", navigation="sins", loop="open", seed=1, duration_s=20.0)
    >>> len(plot_consistency(run).axes)  # NEES, NEES per block, NIS of mag, depth, usbl
    5
    """
    if path is not None:
        _check_formats(formats)
    if isinstance(window_s, bool) or not (isinstance(window_s, (int, float)) and np.isfinite(window_s)
                                          and window_s > 0):
        raise ValueError(f"window_s must be finite and > 0 s, got {window_s!r}")
    items = _runs_of(runs)
    rows_of = _sensor_rows([r for _, r in items], sensors)
    top = 1 + int(bool(blocks))  # the NEES rows
    nrows, ncols = top + (len(rows_of[0]) if rows_of else 0), len(items)
    fig, flat, own = _panels(axes, nrows * ncols, f"{nrows} rows x {ncols} columns, row-major",
                             (4.3 * ncols + 0.3, 2.05 * nrows + 1.3), grid=(nrows, ncols))
    grid = [[flat[r * ncols + c] for c in range(ncols)] for r in range(nrows)]
    limits: list[list[tuple[float, float]]] = [[] for _ in range(nrows)]
    dense = False
    for c, ((name, run), sens) in enumerate(zip(items, rows_of)):
        st = getattr(run, "settings", None) or {}
        color = _filter_color(st.get("navigation"), "tab:blue")
        nis, nees = _table(run, "nis"), _table(run, "nees")
        shade, shade_label = _outages_of(run, outages)
        t_end = max([float(df["t"].max()) for df in (nis, nees) if len(df)] or [1.0])
        dim = int(nees["dim"].iloc[0]) if len(nees) and "dim" in nees.columns else 0
        what = f"NEES over the {dim} error-state coordinates with a truth" if dim else "NEES"
        head = name or _column_head(run, label)
        panels = [(grid[0][c], _panel(grid[0][c], nees, "nees", "dim", color, window_s, "ANEES", what))]
        if blocks:
            panels.append((grid[1][c], _blocks_panel(grid[1][c], nees, window_s)))
        for k, sensor in enumerate(sens):
            ax = grid[top + k][c]
            if sensor is None:
                ax.set_axis_off()
                continue
            dense = dense or (sensor in nis.columns and int(np.isfinite(nis[sensor].to_numpy(float)).sum()) > _DENSE)
            m = NIS_SENSORS[sensor]
            panels.append((ax, _panel(ax, nis, sensor, m, color, window_s, "ANIS",
                                      f"NIS, {SENSOR_LABELS.get(sensor, sensor)}, m = {m}")))
        grid[0][c].set_title(head + "\n" + grid[0][c].get_title(), fontsize=_FS["note"] + 0.5)
        for r, (ax, lim) in enumerate(panels):
            if lim is not None:
                limits[r].append(lim)
                ax.set_yscale("log")
                _shade(ax, shade, t_end, shade_label)
            _style(ax)
            ax.set_xlim(0.0, t_end)
            ax.set_ylabel("NEES (1)" if r < top else "NIS (1)", fontsize=_FS["label"])
        last = panels[-1][0]  # the column's bottom panel (the ones below are blank)
        last.tick_params(labelbottom=True)
        last.set_xlabel("time t (s)", fontsize=_FS["label"])
    for r in range(nrows):
        if limits[r]:
            lo, hi = min(v[0] for v in limits[r]), max(v[1] for v in limits[r])
            for ax in grid[r]:
                if ax.get_yscale() == "log":
                    ax.set_ylim(lo, hi)
    if flat:
        _proxies(flat[0], blocks, dense, window_s)
    st0 = getattr(items[0][1], "settings", None) or {} if items else {}
    where = ", ".join(p for p in (st0.get("trajectory"), f"profile {profile}" if profile else "") if p)
    heading = title or (f"Filter consistency{', ' + where if where else ''}: NEES against the truth (1 Hz) and NIS "
                        "of every measurement update, with their chi-square bands")
    _heading(fig, flat, own, heading)
    _legend(fig, flat, own, ncol=3)
    return _finish(fig, path, formats)
