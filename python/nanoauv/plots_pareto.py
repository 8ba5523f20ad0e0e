"""Figures of the multi-objective tuning study (issue 14): the Pareto front between open-loop
estimation error and closed-loop tracking error, the hypervolume of the optimisers against the
evaluations, and a heat map of the Spearman correlations. The conventions of
:mod:`nanoauv.plots`: each function returns the Figure it drew on, draws on the caller's ``ax``
when given, and writes files only with a ``path`` (one per entry of ``formats``). The numbers
are those of :mod:`nanoauv.pareto_analysis`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter

from ._pareto_common import _columns, _crashed, _frame, _usable, _values, metric_label, metric_unit
from .pareto_analysis import CURVE_COLUMNS, compare_final_hypervolume, pareto_front
from .pareto_heuristics import SPEARMAN_COLUMNS, tuning_label
from .plot_style import (
    _FS,
    _SPARE,
    OPTIMIZER_COLORS,
    _case,
    _check_formats,
    _filter_color,
    _finish,
    _heading,
    _legend,
    _no_data,
    _one_axes,
    _style,
)

__all__ = ["plot_pareto", "plot_hypervolume", "plot_correlations", "PARETO_OBJECTIVES"]

#: The objectives of the Pareto figure: x the open-loop RMS position error, y the closed-loop
#: maximum tracking error (both m).
PARETO_OBJECTIVES = ("open:rms_position_error_m", "closed:max_tracking_error_m")
# marker, face colour, size of the marked vectors, in the order of ``marks``
_MARKS = (("*", "gold", 15.0), ("D", "tab:red", 7.5), ("s", "tab:cyan", 7.5), ("P", "tab:pink", 8.5),
          ("X", "tab:olive", 8.5), ("v", "tab:brown", 8.0))
_CRASH = "tab:red"
_DECADE = 10.0  # a data span above this ratio gets a log axis


def _log_if_wide(ax: Axes, axis: str, values: np.ndarray) -> None:
    """A log axis with ticks at 1, 2, 5 x 10^k in plain numbers when the values span more than a decade."""
    v = values[np.isfinite(values)]
    if v.size and v.min() > 0 and v.max() / v.min() > _DECADE:
        (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
        a = ax.xaxis if axis == "x" else ax.yaxis
        a.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        a.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
        a.set_minor_formatter(NullFormatter())


def _mark_xy(value: Any, objs: Sequence[str], label: str) -> tuple[float, float]:
    if isinstance(value, (pd.Series, Mapping)):
        missing = [c for c in objs if c not in value]
        if missing:
            raise ValueError(f"marks[{label!r}] lacks {missing}; give (x, y) or a row with the objectives")
        x, y = value[objs[0]], value[objs[1]]
        if "crashed" in value and bool(value["crashed"]):
            return float("nan"), float("nan")
    else:
        try:
            x, y = value
        except (TypeError, ValueError):
            raise ValueError(f"marks[{label!r}] must be (x, y) or a row with the objectives, got {value!r}") from None
    try:
        return float(x), float(y)
    except (TypeError, ValueError):
        raise ValueError(f"marks[{label!r}]: x and y must be numbers, got {value!r}") from None


def _strip(ax: Axes, axis: str, where: np.ndarray) -> None:
    """Crashed evaluations that have this objective: x markers in a strip beside the panel."""
    rng = np.random.default_rng(0)  # vertical jitter in the strip, the same on every call
    jitter = rng.uniform(0.2, 0.8, where.size)
    if axis == "x":
        s = ax.inset_axes((0.0, 1.015, 1.0, 0.075), sharex=ax)
        s.plot(where, jitter, ls="none", marker="x", ms=4, color=_CRASH, alpha=0.7)
        s.set_ylim(0, 1)
        s.set_yticks([])
        s.tick_params(which="both", labelbottom=False)
        s.text(0.005, 0.5, "crashed", transform=s.transAxes, ha="left", va="center", fontsize=_FS["note"],
               color="0.3")
    else:
        s = ax.inset_axes((1.015, 0.0, 0.06, 1.0), sharey=ax)
        s.plot(jitter, where, ls="none", marker="x", ms=4, color=_CRASH, alpha=0.7)
        s.set_xlim(0, 1)
        s.set_xticks([])
        s.tick_params(which="both", labelleft=False)
        s.text(0.5, 0.995, "crashed", transform=s.transAxes, ha="center", va="top", rotation=90,
               fontsize=_FS["note"], color="0.3")


def plot_pareto(evaluations: pd.DataFrame, front: pd.DataFrame | None = None, path: str | Path | None = None, *,
                objectives: Sequence[str] = PARETO_OBJECTIVES, marks: Mapping[str, Any] | None = None,
                ax: Axes | None = None, formats: Sequence[str] = ("png", "pdf"), filter: str | None = None,
                profile: str | None = None, title: str | None = None) -> Figure:
    """The Pareto front between open-loop estimation error (x) and closed-loop tracking error
    (y): every evaluation faint, the non-dominated ones as a staircase with points, the marked
    vectors (e.g. nominal, the single-objective optima) and the crashed evaluations apart.

    A crashed evaluation has no metric in the loop that crashed, so it is not in the plane: it
    is an x marker in a strip above the panel at its x value when it has one (a strip to the
    right at its y value when it has only that), and counted in the legend. An axis whose data
    span more than a decade is logarithmic.

    Parameters
    ----------
    evaluations : pandas.DataFrame
        One row per evaluated vector (``crashed`` and the objective columns).
    front : pandas.DataFrame, optional
        The front to draw; default :func:`nanoauv.pareto_analysis.pareto_front` of
        ``evaluations``.
    path : str or Path, optional
        Also write the figure there, once per entry of ``formats`` (see
        :func:`nanoauv.plots.save_figure`).
    objectives : sequence of 2 str, default :data:`PARETO_OBJECTIVES`
        The x and y columns (minimised).
    marks : mapping of str to (x, y) or a row, optional
        Vectors to mark, label to point (objective units) or to a row with the objective columns
        (a crashed row is listed, not drawn); e.g. ``{"nominal": row, "OL-optimal (single-objective
        BO)": (0.4, 3.1), "CL-optimal (single-objective BO)": (0.9, 1.2)}``.
    ax : Axes, optional
        The Axes to draw on; default a new figure.
    formats : sequence of {"png", "pdf", "svg"}, default ("png", "pdf")
    filter, profile, title : str, optional
        The filter (colour and title) and the profile for the title; ``title`` replaces it.

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn on (the caller's when ``ax`` is given).

    Raises
    ------
    ValueError
        ``evaluations`` or ``front`` not a DataFrame with the objectives, ``objectives`` not two
        columns, a bad mark, ``ax`` not an Axes, or a bad format.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> ev = pd.DataFrame({"open:rms_position_error_m": rng.lognormal(0, 0.6, 40),
    ...                    "closed:max_tracking_error_m": rng.lognormal(0.5, 0.4, 40),
    ...                    "crashed": np.arange(40) % 10 == 0})
    >>> fig = plot_pareto(ev, marks={"nominal": (1.0, 1.6)}, filter="sins", profile="paper")
    >>> [t.get_text() for t in fig.legends[0].texts][::3]
    ['evaluations (36)', 'crashed in a loop: 4 of 40 (4 in the top strip at their x)']
    """
    if path is not None:
        _check_formats(formats)
    ev = _frame(evaluations, "evaluations")
    objs = _columns(ev, objectives, "objectives", at_least=2)
    if len(objs) != 2:
        raise ValueError(f"objectives must name exactly 2 columns (x, y), got {list(objectives)}")
    fr = pareto_front(ev, objs) if front is None else _frame(front, "front")
    _columns(fr, objs, "objectives (columns of front)", at_least=2)
    fig, ax, own = _one_axes(ax, (6.0, 4.8))
    _style(ax)
    color = _filter_color(filter, "tab:blue")
    ok, crashed = _usable(ev, objs, feasible_only=False), _crashed(ev)
    F = _values(ev, objs)
    ax.scatter(F[ok, 0], F[ok, 1], s=12, color=color, alpha=0.28, lw=0, label=f"evaluations ({int(ok.sum())})",
               zorder=2)
    P = _values(fr, objs)
    P = P[np.isfinite(P).all(axis=1)]
    P = P[np.lexsort((P[:, 1], P[:, 0]))]
    if len(P):
        ax.step(P[:, 0], P[:, 1], where="post", color=color, lw=1.5, marker="o", ms=4.5, mec="k", mew=0.5,
                label=f"Pareto front ({len(P)} vector{'s' if len(P) != 1 else ''})", zorder=4)
    pts = [F[ok], P]
    drawn_marks: list[tuple[int, np.ndarray]] = []
    for k, (label, value) in enumerate((marks or {}).items()):
        x, y = _mark_xy(value, objs, label)
        m, face, size = _MARKS[k % len(_MARKS)]
        if np.isfinite(x) and np.isfinite(y):
            ax.plot([x], [y], ls="none", marker=m, ms=size, mfc=face, mec="k", mew=0.8, zorder=6,
                    label=f"{label} ({x:.3g} {metric_unit(objs[0])}, {y:.3g} {metric_unit(objs[1])})")
            pts.append(np.array([[x, y]]))
            drawn_marks.append((k, pts[-1]))
        else:
            ax.plot([], [], ls="none", marker=m, ms=size, mfc="none", mec="0.5", label=f"{label} (crashed: not drawn)")
    allp = np.vstack(pts) if pts else np.empty((0, 2))
    _log_if_wide(ax, "x", allp[:, 0])
    _log_if_wide(ax, "y", allp[:, 1])
    has_x, has_y = crashed & np.isfinite(F[:, 0]), crashed & ~np.isfinite(F[:, 0]) & np.isfinite(F[:, 1])
    if crashed.any():
        drawn = [f"{int(m.sum())} in the {side} strip at their {axis}" for m, side, axis in
                 ((has_x, "top", "x"), (has_y, "right", "y")) if m.any()]
        ax.plot([], [], ls="none", marker="x", color=_CRASH,
                label=f"crashed in a loop: {int(crashed.sum())} of {len(ev)}" + (f" ({', '.join(drawn)})" if drawn
                                                                                   else ""))
    if not ok.any() and not len(P):
        _no_data(ax)
    else:
        if has_x.any():
            _strip(ax, "x", F[has_x, 0])
        if has_y.any():
            _strip(ax, "y", F[has_y, 1])
    ax.set_xlabel(metric_label(objs[0]), fontsize=_FS["label"])
    ax.set_ylabel(metric_label(objs[1]), fontsize=_FS["label"])
    _zoom(ax, F[ok], P, drawn_marks, color)
    case = _case(filter, None, profile)
    text = (f"Pareto front: {metric_label(objs[1], unit=False)} vs {metric_label(objs[0], unit=False)}"
            f"{', ' + case if case else ''}, {len(ev)} evaluations")
    _heading(fig, [ax], own, title or text)
    _legend(fig, [ax], own, ncol=2)
    return _finish(fig, path, formats)


def _zoom(ax: Axes, F: np.ndarray, P: np.ndarray, marks: list[tuple[int, np.ndarray]], color: Any) -> None:
    """An inset around the front (and the marks near it) when the front fills less than a fifth
    of the panel's x range: the evaluations, the front and the marks again, linear axes."""
    if len(P) < 2:
        return
    lo, hi = ax.get_xlim()
    if ax.get_xscale() == "log" or (P[:, 0].max() - P[:, 0].min()) > 0.2 * (hi - lo):
        return
    box = np.vstack([P, *(xy for _, xy in marks)])
    x0, x1 = P[:, 0].min(), P[:, 0].max()
    near = box[(box[:, 0] <= x1 + 2.0 * (x1 - x0) + 1e-9) & (box[:, 1] <= 2.0 * P[:, 1].max())]
    (xa, ya), (xb, yb) = near.min(axis=0), near.max(axis=0)
    dx, dy = 0.15 * max(xb - xa, 1e-6), 0.15 * max(yb - ya, 1e-6)
    inset = ax.inset_axes((0.52, 0.38, 0.45, 0.5))
    inside = (F[:, 0] >= xa - dx) & (F[:, 0] <= xb + dx) & (F[:, 1] >= ya - dy) & (F[:, 1] <= yb + dy)
    inset.scatter(F[inside, 0], F[inside, 1], s=10, color=color, alpha=0.28, lw=0)
    inset.step(P[:, 0], P[:, 1], where="post", color=color, lw=1.5, marker="o", ms=4.0, mec="k", mew=0.5)
    for k, xy in marks:
        m, face, size = _MARKS[k % len(_MARKS)]
        inset.plot(xy[:, 0], xy[:, 1], ls="none", marker=m, ms=0.8 * size, mfc=face, mec="k", mew=0.6)
    inset.set_xlim(xa - dx, xb + dx)
    inset.set_ylim(ya - dy, yb + dy)
    inset.tick_params(labelsize=_FS["note"])
    inset.grid(True, alpha=0.3)
    inset.set_title("near the front", fontsize=_FS["note"])
    ax.indicate_inset_zoom(inset, edgecolor="0.4")


def _comparison_text(res: Mapping[str, Any], unit: str) -> str:
    return (f"{res['a']} vs {res['b']} after {res['evaluations']} evaluations: median hypervolume "
            f"{res['median_a']:.3g} vs {res['median_b']:.3g} {unit}\nMann-Whitney U = {res['U']:g}, "
            f"p = {res['p']:.3g} (two-sided, {res['n_a']} + {res['n_b']} seeds)")


def plot_hypervolume(curves: pd.DataFrame, path: str | Path | None = None, *, comparison: Any = None,
                     by: Sequence[str] = ("optimizer", "seed"), ax: Axes | None = None,
                     formats: Sequence[str] = ("png", "pdf"), filter: str | None = None, profile: str | None = None,
                     title: str | None = None, ylabel: str | None = None) -> Figure:
    """Hypervolume against the number of evaluations: per optimiser the median over its seeds
    and the interquartile band, with the Mann-Whitney comparison in the panel's title.

    Parameters
    ----------
    curves : pandas.DataFrame
        :func:`nanoauv.pareto_analysis.hypervolume_curves` of the pooled studies (one reference
        point). At a k that only some studies reached, the median is over those.
    path : str or Path, optional
        Also write the figure there, once per entry of ``formats``.
    comparison : dict or False, optional
        A result of :func:`nanoauv.pareto_analysis.compare_final_hypervolume` to state; default
        computed when there are exactly two optimisers; False: none.
    by : sequence of str, default ("optimizer", "seed")
        The columns of ``curves`` that identify a study; the first names the optimiser.
    ax : Axes, optional
        The Axes to draw on; default a new figure.
    formats : sequence of {"png", "pdf", "svg"}, default ("png", "pdf")
    filter, profile, title, ylabel : str, optional
        The case for the title; ``title`` and ``ylabel`` replace the title and the y label.

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn on (the caller's when ``ax`` is given).

    Raises
    ------
    ValueError
        ``curves`` without its columns, a bad ``by`` or ``comparison``, ``ax`` not an Axes, or a
        bad format.

    Examples
    --------
    >>> k = np.arange(1, 21)
    >>> curves = pd.concat([pd.DataFrame({"optimizer": o, "seed": s, "evaluations": k,
    ...                                   "hypervolume": np.log1p(k) * (1.2 if o == "mobo" else 1.0) + s / 10})
    ...                     for o in ("mobo", "nsga2") for s in range(3)])
    >>> fig = plot_hypervolume(curves, filter="sins")
    >>> "Mann-Whitney U" in fig.axes[0].get_title()
    True
    """
    if path is not None:
        _check_formats(formats)
    curves = _frame(curves, "curves")
    _columns(curves, CURVE_COLUMNS, "curves (columns of hypervolume_curves)", at_least=2)
    cols = _columns(curves, by, "by")
    fig, ax, own = _one_axes(ax, (6.0, 4.2))
    _style(ax)
    names = list(dict.fromkeys(curves[cols[0]].tolist()))
    unit = (curves.attrs.get("units") or {}).get("hypervolume", "")
    for i, name in enumerate(names):
        sub = curves[curves[cols[0]] == name]
        mat = sub.pivot_table(index=cols[1:] or None, columns="evaluations", values="hypervolume",
                              aggfunc="last") if cols[1:] else sub.set_index("evaluations")[["hypervolume"]].T
        k = mat.columns.to_numpy(dtype=float)
        v = mat.to_numpy(dtype=float)
        c = OPTIMIZER_COLORS.get(str(name).upper(), _SPARE[i % len(_SPARE)])
        med = np.nanmedian(v, axis=0)
        lo, hi = np.nanpercentile(v, [25, 75], axis=0)
        n = v.shape[0]
        # a staircase: the hypervolume of the first k evaluations holds until evaluation k + 1
        ax.plot(k, med, color=c, lw=1.6, drawstyle="steps-post",
                label=f"{name}, median of {n} seed{'s' if n != 1 else ''}")
        if n > 1:
            ax.fill_between(k, lo, hi, color=c, alpha=0.2, lw=0, step="post", label=f"{name}, interquartile range")
    if not names:
        _no_data(ax)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("evaluations (1 = first)", fontsize=_FS["label"])
    ax.set_ylabel(ylabel or (f"hypervolume ({unit})" if unit else "hypervolume"), fontsize=_FS["label"])
    if comparison is None and len(names) == 2:
        comparison = compare_final_hypervolume(curves, names[0], names[1], by=cols)
    if comparison is not None and comparison is not False:
        if not isinstance(comparison, Mapping) or not {"a", "b", "U", "p"} <= set(comparison):
            raise ValueError("comparison must be a result of compare_final_hypervolume, None or False")
        ax.set_title(_comparison_text(comparison, unit), fontsize=_FS["note"] + 0.5)
    case = _case(filter, None, profile)
    _heading(fig, [ax], own, title or f"Hypervolume vs evaluations{', ' + case if case else ''}: "
             f"{' vs '.join(map(str, names)) or 'no studies'}")
    _legend(fig, [ax], own, ncol=2)
    return _finish(fig, path, formats)


def _axis_label(col: str, filter: str | None) -> str:
    if filter and col in {f"a{i}" for i in range(1, 6)}:
        return tuning_label(col, filter)
    return metric_label(col)


def plot_correlations(table: pd.DataFrame, path: str | Path | None = None, *, ax: Axes | None = None,
                      formats: Sequence[str] = ("png", "pdf"), filter: str | None = None,
                      profile: str | None = None, title: str | None = None) -> Figure:
    """Heat map of Spearman's rho, x columns as rows and y columns as columns; each cell gives
    rho, in bold with an asterisk where its bootstrap interval excludes 0 (empty: no value).

    Parameters
    ----------
    table : pandas.DataFrame
        :func:`nanoauv.pareto_analysis.spearman_table` (columns ``x``, ``y``, ``rho``, ``lo``,
        ``hi``, ``p``, ``n``), e.g. ``heuristics(df, "sins").tuning``.
    path : str or Path, optional
        Also write the figure there, once per entry of ``formats``.
    ax : Axes, optional
        The Axes to draw on; default a new figure sized to the table.
    formats : sequence of {"png", "pdf", "svg"}, default ("png", "pdf")
    filter, profile, title : str, optional
        The filter names the tuning parameters (``a4 (Q_b_g)``); the title; ``title`` replaces it.

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn on (the caller's when ``ax`` is given).

    Raises
    ------
    ValueError
        ``table`` without the columns of a Spearman table, ``ax`` not an Axes, or a bad format.

    Examples
    --------
    >>> tab = pd.DataFrame({"x": ["a1", "a1", "a2", "a2"], "y": ["open:rms_position_error_m",
    ...                     "closed:max_tracking_error_m"] * 2, "rho": [0.5, 0.1, -0.3, np.nan],
    ...                     "lo": [0.3, -0.1, -0.5, np.nan], "hi": [0.7, 0.3, -0.1, np.nan], "p": 0.01, "n": 50})
    >>> fig = plot_correlations(tab, filter="sins")
    >>> sorted(t.get_text() for t in fig.axes[0].texts)
    ['-0.30*', '0.10', '0.50*']
    """
    if path is not None:
        _check_formats(formats)
    table = _frame(table, "table")
    missing = [c for c in SPEARMAN_COLUMNS[:5] if c not in table.columns]
    if missing:
        raise ValueError(f"table lacks the columns {missing} (a table of spearman_table has {SPEARMAN_COLUMNS})")
    xs, ys = list(dict.fromkeys(table["x"])), list(dict.fromkeys(table["y"]))
    size = (min(16.0, 2.6 + 0.62 * len(ys)), min(12.0, 2.2 + 0.42 * len(xs)))
    fig, ax, own = _one_axes(ax, size)
    case = _case(filter, None, profile)
    heading = title or f"Spearman rank correlations{', ' + case if case else ''}"
    if not len(table):
        _no_data(ax)
        _heading(fig, [ax], own, heading)
        return _finish(fig, path, formats)
    rho = np.full((len(xs), len(ys)), np.nan)
    for r in table.itertuples():
        i, j = xs.index(r.x), ys.index(r.y)
        rho[i, j] = r.rho
        if np.isfinite(r.rho):
            clear = np.isfinite(r.lo) and np.isfinite(r.hi) and (r.lo > 0 or r.hi < 0)
            ax.text(j, i, f"{r.rho:.2f}" + ("*" if clear else ""), ha="center", va="center",
                    fontsize=_FS["note"], fontweight="bold" if clear else "normal",
                    color="white" if abs(r.rho) > 0.6 else "black")
    im = ax.imshow(np.ma.masked_invalid(rho), cmap="RdBu_r", vmin=-1.0, vmax=1.0, aspect="auto")
    cb = fig.colorbar(im, ax=ax, shrink=0.9)
    cb.set_label("Spearman ρ", fontsize=_FS["label"])
    cb.ax.tick_params(labelsize=_FS["tick"])
    ax.set_xticks(range(len(ys)), [_axis_label(y, filter) for y in ys], rotation=40, ha="right",
                  rotation_mode="anchor", fontsize=_FS["tick"])
    ax.set_yticks(range(len(xs)), [_axis_label(x, filter) for x in xs], fontsize=_FS["tick"])
    n = table["n"] if "n" in table.columns else pd.Series(dtype=float)
    rows = ""
    if len(n) and n.notna().any():
        lo_n, hi_n = int(n.min()), int(n.max())
        rows = f", n = {lo_n} vectors" if lo_n == hi_n else f", n = {lo_n}–{hi_n} vectors"
    ax.set_title(f"* bold: the bootstrap interval excludes 0{rows}", fontsize=_FS["note"] + 0.5)
    _heading(fig, [ax], own, heading)
    return _finish(fig, path, formats)
