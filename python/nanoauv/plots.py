"""Figures of the study (paper section "Results") on matplotlib figures without pyplot state.

Every ``plot_*`` function returns the :class:`matplotlib.figure.Figure` it drew on. It draws on
the caller's Axes when given (``ax=`` for one-panel figures, ``axes=`` for several panels), else on
a fresh figure (Agg canvas); with a ``path`` it also writes one file per entry of ``formats``
(``png``, ``pdf``, ``svg``; the suffix of ``path`` is replaced), which :func:`save_figure` does
for a figure drawn without one and returns the written paths.

Each figure says what it shows: the profile (``profile=``, a name or :func:`profile_label` of a
configuration), the filter, the loop and whether the parameter vector is nominal or tuned
(``label=``, e.g. ``"CL-tuned vector (study sins-closed-bo-0)"``; without it a vector a = 0 is
called nominal and any other "tuned" with its values). An empty panel reads "no data". Colours
are fixed per filter (:data:`FILTER_COLORS`) and per optimiser (:data:`OPTIMIZER_COLORS`).
"""

from __future__ import annotations

import math
import textwrap
import warnings
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ._api import FILTERS
from .plot_style import (
    _AXIS_COLORS,
    _FS,
    _SPARE,
    FILTER_COLORS,
    FORMATS,
    OPTIMIZER_COLORS,
    _case,
    _check_formats,
    _filter_color,
    _finish,
    _heading,
    _legend,
    _no_data,
    _one_axes,
    _panels,
    _run_text,
    _style,
    allan_deviation,
    profile_label,
    save_figure,
    vector_label,
)
from .plot_style import runs_label as _runs_label
from .plots_consistency import plot_consistency
from .plots_outage import plot_outage

__all__ = [
    "plot_trajectories",
    "plot_monte_carlo",
    "plot_tuning_results",
    "plot_allan",
    "plot_estimation_error",
    "plot_convergence",
    "plot_outage",
    "plot_consistency",
    "save_figure",
    "profile_label",
    "vector_label",
    "allan_deviation",
    "best_so_far",
    "FORMATS",
    "FILTER_COLORS",
    "OPTIMIZER_COLORS",
]

_MANY = 30  # curves with at most this many points get markers


# --------------------------------------------------------------------------------------------
# the figures


def _runs_list(runs: Any) -> list[tuple[str, Any]]:
    if isinstance(runs, Mapping):
        return [(str(k), v) for k, v in runs.items()]
    if hasattr(runs, "truth"):
        runs = [runs]
    return [(str(r.settings.get("trajectory", "")), r) for r in runs]


def plot_trajectories(runs: Any, path: str | Path | None = None, *, axes: Any = None,
                      formats: Sequence[str] = ("png", "pdf"), waypoints: Mapping[str, np.ndarray] | None = None,
                      profile: str | None = None, label: str | None = None, title: str | None = None) -> Figure:
    """Top view (east, north in m) of each run's planned path, true and estimated track (paper fig. 3).

    A panel per run: reference path (dashed), true track, the filter's estimated track, USBL
    fixes, waypoints and the USBL home at the origin; titled with the outcome (goal reached or
    missed, crashed) and the maximum tracking error (m).

    Parameters
    ----------
    runs : Run, sequence of Run or mapping of str to Run
        Runs of :func:`nanoauv.simulate`; a mapping's keys name the panels (else the runs'
        ``settings["trajectory"]``). None: one "no data" panel.
    path : str or Path, optional
        Also write the figure there, once per entry of ``formats`` (see :func:`save_figure`).
    formats : sequence of {"png", "pdf", "svg"}, default ("png", "pdf")
    axes : Axes or sequence of Axes, optional
        One Axes per run to draw on; default a new figure.
    waypoints : mapping of str to array_like of shape (k, 3), optional
        NED waypoints (m) to mark per panel name; default :func:`nanoauv.trajectories`.
    profile, label, title : str, optional
        The profile and the vector's name for the title (default :func:`vector_label`);
        ``title`` replaces the title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn on (the caller's when ``axes`` is given).

    Raises
    ------
    ValueError
        ``axes`` not one Axes per run, or a format outside ``png``, ``pdf``, ``svg``.

    Examples
    --------
    >>> import nanoauv
    >>> run = nanoauv.simulate("zigzag", navigation="sins", seed=1, duration_s=20.0)
    >>> len(plot_trajectories({"zigzag": run}, profile="paper").axes)
    1
    """
    items = _runs_list(runs)
    if path is not None:
        _check_formats(formats)
    if waypoints is None:
        from ._api import trajectories as _trajs

        waypoints = _trajs()
    n = max(1, len(items))
    fig, panels, own = _panels(axes, n, "one per run", (max(4.4, 3.4 * n), 4.2))
    if not items:
        _no_data(panels[0])
    texts = [_run_text(run, profile, label) for _, run in items]
    shared = len(set(texts)) <= 1
    for ax, (name, run), text in zip(panels, items, texts):
        ref, tr, est = run.reference, run.truth, run.estimate
        nav = (getattr(run, "settings", None) or {}).get("navigation")
        _style(ax)
        if len(tr) == 0:
            _no_data(ax)
        ax.plot(ref["e"], ref["n"], "k--", lw=0.9, label="reference path")
        ax.plot(tr["e"], tr["n"], color="0.3", lw=1.3, label="true track")
        if len(est) and not est[["n", "e"]].equals(tr[["n", "e"]]):
            ax.plot(est["e"], est["n"], color=_filter_color(nav), lw=1.0, label=f"estimated track ({nav.upper()})"
                    if nav else "estimated track")
        u = run.usbl
        if len(u):
            ax.plot(u["e"], u["n"], ".", ms=1.6, color="0.6", alpha=0.7, label="USBL fixes")
        w = waypoints.get(name) if waypoints else None
        if w is not None:
            w = np.asarray(w)
            ax.plot(w[:, 1], w[:, 0], "s", ms=5, mfc="none", mec="tab:red", label="waypoints")
        ax.plot([0], [0], "^", color="k", ms=7, label="USBL home")
        s = run.summary
        outcome = "crashed" if s.get("crashed") else ("goal reached" if s.get("goal_reached") else "goal missed")
        head = name if shared else f"{name}: {text}"
        ax.set_title(f"{head}\n{outcome}, max tracking error {s.get('max_tracking_error_m', math.nan):.2f} m",
                     fontsize=_FS["title"])
        ax.set_xlabel("east (m)", fontsize=_FS["label"])
        ax.set_ylabel("north (m)", fontsize=_FS["label"])
        ax.set_aspect("equal", adjustable="datalim")
    heading = title or ("Trajectories" + (f": {texts[0]}" if shared and texts and texts[0] else ""))
    _heading(fig, panels, own, heading)
    _legend(fig, panels, own)
    return _finish(fig, path, formats)


def plot_monte_carlo(df: pd.DataFrame, path: str | Path | None = None, *, ax: Axes | None = None,
                     formats: Sequence[str] = ("png", "pdf"), order: Sequence[str] | None = None,
                     profile: str | None = None, sources: Mapping[str, str] | None = None,
                     title: str | None = None) -> Figure:
    """Box plot of the closed-loop maximum tracking error (m) of the goal-reaching runs per
    configuration, every run as a dot, annotated with the goals reached (and the paper's count
    where known; paper fig. 6).

    Parameters
    ----------
    df : pandas.DataFrame
        The runs of :func:`nanoauv.monte_carlo` (columns ``config``, ``filter``,
        ``goal_reached``, ``max_tracking_error_m`` in m, ...); empty: a "no data" panel.
    path : str or Path, optional
        Also write the figure there, once per entry of ``formats`` (see :func:`save_figure`).
    formats : sequence of {"png", "pdf", "svg"}, default ("png", "pdf")
    ax : Axes, optional
        The Axes to draw on; default a new figure.
    order : sequence of str, optional
        The configurations to show, in order; default as in ``df``.
    profile : str, optional
        The profile for the title.
    sources : mapping of str to str, optional
        A line under a configuration's name saying where its vector came from, e.g.
        ``{"SINS CL-tuned": "study sins-closed-bo-0"}``.
    title : str, optional
        Replaces the title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn on (the caller's when ``ax`` is given).

    Raises
    ------
    ValueError
        ``ax`` not an Axes, ``order`` naming a configuration not in ``df``, or a bad format.

    Examples
    --------
    >>> import nanoauv
    >>> mc = nanoauv.monte_carlo({"SINS nominal": {"filter": "sins", "params": None}},
    ...                          trajectories=["zigzag"], n_seeds=1, progress=False)
    >>> fig = plot_monte_carlo(mc, profile="paper")
    """
    if path is not None:
        _check_formats(formats)
    n_box = len(order) if order is not None else (df["config"].nunique() if len(df) else 0)
    fig, ax, own = _one_axes(ax, (max(7.0, 1.1 * n_box + 1.3), 4.3))  # room for "study mains-closed-bo-0"
    _style(ax, grid="y")
    heading = title or "Monte Carlo, " + _case(None, "closed", profile)  # monte_carlo runs closed loop
    ax.set_ylabel("max tracking error of the goal-reaching runs (m)", fontsize=_FS["label"])
    if len(df) == 0:
        _no_data(ax)
        ax.set_title(heading, fontsize=_FS["title"])
        return _finish(fig, path, formats)
    from .montecarlo import summarize_monte_carlo

    summ = summarize_monte_carlo(df).set_index("config")
    names = list(order) if order is not None else list(summ.index)
    unknown = [c for c in names if c not in summ.index]
    if unknown:
        raise ValueError(f"order: {unknown} not among the configurations {list(summ.index)}")
    ok = df["goal_reached"].astype(bool)
    data = [df.loc[(df["config"] == c) & ok, "max_tracking_error_m"].to_numpy(float) for c in names]
    pos = np.arange(1, len(names) + 1)
    colors = [_filter_color(summ.loc[c, "filter"] if "filter" in summ else c, _filter_color(c)) for c in names]
    nonempty = [i for i, d in enumerate(data) if len(d)]
    top = max([float(d.max()) for d in data if len(d)] + [1.0])
    if nonempty:
        bp = ax.boxplot([data[i] for i in nonempty], positions=pos[nonempty], widths=0.55, patch_artist=True,
                        showfliers=False, medianprops={"color": "k", "lw": 2.0},
                        whiskerprops={"color": "0.2"}, capprops={"color": "0.2"}, boxprops={"edgecolor": "0.2"})
        for i, patch in zip(nonempty, bp["boxes"]):
            patch.set_facecolor(colors[i])
            patch.set_alpha(0.45)
        rng = np.random.default_rng(0)  # a fixed jitter: the same figure every time
        for i in nonempty:
            x = pos[i] + rng.uniform(-0.14, 0.14, len(data[i]))
            ax.plot(x, data[i], "o", ms=2.6 if len(data[i]) <= 200 else 1.5, color=colors[i], mec="k", mew=0.3,
                    alpha=0.8, zorder=3)
    for i in range(len(names)):
        if not len(data[i]):
            ax.text(float(pos[i]), top * 0.08, "no goal-\nreaching\nrun", ha="center", va="bottom",
                    fontsize=_FS["note"], color="0.35")
    labels = [textwrap.fill(c, 15, break_on_hyphens=False)
              + (f"\n{textwrap.fill(sources[c], 18, break_on_hyphens=False)}" if sources and c in sources else "")
              for c in names]
    ax.set_xticks(pos, labels, fontsize=_FS["tick"])
    ax.set_xlim(0.4, len(names) + 0.6)
    ax.set_ylim(0, top * 1.28)
    for x, c in zip(pos, names):
        r = summ.loc[c]
        txt = f"goals {r['goals']}" + (f"\n(paper {r['paper_goals']})" if r["paper_goals"] else "")
        ax.text(float(x), top * 1.04, txt, ha="center", va="bottom", fontsize=_FS["note"])
    runs = sorted(set(summ.loc[names, "runs"]))
    per = (f"{runs[0]} run{'s' if runs[0] != 1 else ''}" if len(runs) == 1 else f"{runs[0]}–{runs[-1]} runs")
    per += " per configuration"
    ax.set_title(heading if title else f"{heading}: {per}", fontsize=_FS["title"])
    return _finish(fig, path, formats)


def _tuning_panel(ax: Axes, sub: pd.DataFrame) -> None:
    """Bars of one loop's cases (see :func:`plot_tuning_results`)."""
    if sub.empty:
        _no_data(ax)
        return
    tops = [1e-9]
    for i, r in sub.iterrows():
        x = float(i)
        color = _filter_color(str(r["filter"]))
        best = float(r["best"])
        worst = float(r["worst"]) if "worst" in sub and pd.notna(r.get("worst")) else best
        if math.isfinite(best):
            ax.bar(x, best, width=0.6, color=color, alpha=0.75, edgecolor="0.2", lw=0.6, label="tuned (best run)")
            ax.text(x, best / 2, f"{best:.2f}", ha="center", va="center", fontsize=_FS["note"])
            tops.append(best)
        else:
            ax.text(x, 0.0, "no feasible\nrun", ha="center", va="bottom", fontsize=_FS["note"], color="0.35")
        if math.isfinite(worst) and math.isfinite(best) and worst > best:
            ax.errorbar(x, best, yerr=[[0.0], [worst - best]], color="k", capsize=4, lw=1.0, label="worst run")
            tops.append(worst)
        nom = float(r["nominal"])
        unc = float(r["nominal_uncensored"]) if "nominal_uncensored" in sub and pd.notna(
            r.get("nominal_uncensored")) else math.nan
        for v, style, lab in ((nom, "k--", "nominal (a = 0)"), (unc if not math.isfinite(nom) else math.nan, "k:",
                                                                  "nominal (a = 0), a goal missed")):
            if math.isfinite(v):
                ax.plot([x - 0.38, x + 0.38], [v, v], style, lw=1.4, label=lab)
                ax.annotate(f"{v:.2f}", (x + 0.38, v), xytext=(0, 2), textcoords="offset points", ha="right",
                            va="bottom", fontsize=_FS["note"], bbox={"fc": "w", "ec": "none", "alpha": 0.8, "pad": 0.5})
                tops.append(v)
        for col, marker, lab in (("paper_best", "D", "paper tuned"), ("paper_nominal", "x", "paper nominal")):
            if col in sub and pd.notna(r.get(col)):
                ax.plot(x + 0.22, float(r[col]), marker, color="tab:red", ms=5, label=lab)
                tops.append(float(r[col]))
    ticks = [str(f).upper() + _runs_label(row) for f, (_, row) in zip(sub["filter"], sub.iterrows())]
    ax.set_xticks(range(len(sub)), ticks, fontsize=_FS["tick"])
    ax.set_xlim(-0.6, len(sub) - 0.4)
    ax.set_ylim(0, 1.1 * max(tops))


def plot_tuning_results(table: pd.DataFrame, path: str | Path | None = None, *, axes: Any = None,
                        formats: Sequence[str] = ("png", "pdf"), profile: str | None = None,
                        title: str | None = None) -> Figure:
    """Tuned vs nominal objective J (m) per case (paper fig. 4 / table 4), one panel per loop.

    Bars: the best tuned J (error bar up to the worst run); dashed lines: the nominal J (a = 0);
    red markers: the paper's values. Open loop: J = RMS position error; closed loop: J = mean of
    the missions' maximum tracking error.

    Parameters
    ----------
    table : pandas.DataFrame
        One row per (filter, loop), e.g. :func:`nanoauv.report.tuning_table`: columns ``filter``,
        ``loop``, ``nominal``, ``best`` and optionally ``worst``, ``runs`` (count),
        ``nominal_uncensored`` (J at a = 0 with a goal missed, dotted), ``paper_nominal``,
        ``paper_best``, ``paper_worst``; every J in m.
    path : str or Path, optional
        Also write the figure there, once per entry of ``formats`` (see :func:`save_figure`).
    formats : sequence of {"png", "pdf", "svg"}, default ("png", "pdf")
    axes : sequence of 2 Axes, optional
        The open-loop and the closed-loop panel; default a new figure.
    profile : str, optional
        The profile for the title.
    title : str, optional
        Replaces the figure's title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn on (the caller's when ``axes`` is given).

    Raises
    ------
    ValueError
        ``axes`` not two Axes, ``table`` without a column ``filter``, ``loop``, ``nominal`` or
        ``best``, or a format outside ``png``, ``pdf``, ``svg``.

    Examples
    --------
    >>> table = pd.DataFrame({"filter": ["sins", "hmm"], "loop": ["open", "open"],
    ...                       "nominal": [1.2, 1.5], "best": [0.8, 1.1], "worst": [0.9, 1.3]})
    >>> len(plot_tuning_results(table).axes)
    2
    """
    need = {"filter", "loop", "nominal", "best"} - set(table.columns)
    if need:
        raise ValueError(f"plot_tuning_results: missing columns {sorted(need)}")
    if path is not None:
        _check_formats(formats)
    fig, panels, own = _panels(axes, 2, "open loop, closed loop", (7.2, 3.9))
    what = {"open": "open loop: J = RMS position error", "closed": "closed loop: J = mean max tracking error"}
    rank = {f: k for k, f in enumerate(FILTERS)}
    for ax, lp in zip(panels, ("open", "closed")):
        sub = table[table["loop"] == lp]
        sub = sub.iloc[sorted(range(len(sub)), key=lambda k: rank.get(str(sub["filter"].iloc[k]), 99))]
        _style(ax, grid="y")
        _tuning_panel(ax, sub.reset_index(drop=True))
        ax.set_title(what[lp], fontsize=_FS["title"])
        ax.set_ylabel("J (m)", fontsize=_FS["label"])
    _heading(fig, panels, own, title or f"Tuning results{', profile ' + profile if profile else ''}: best tuned J vs nominal")
    _legend(fig, panels, own, ncol=3, order=("tuned (best run)", "worst run", "nominal (a = 0)",
                                             "nominal (a = 0), a goal missed", "paper tuned", "paper nominal"))
    return _finish(fig, path, formats)


def _noise_params(cfg: Mapping[str, Any]) -> dict[str, dict[str, np.ndarray]]:
    return {
        "accel": {k: np.asarray(cfg["imu"]["accel"][k], dtype=float) for k in ("n", "b", "k")},
        "gyro": {k: np.asarray(cfg["imu"]["gyro"][k], dtype=float) for k in ("n", "b", "k")},
        "mag": {k: np.asarray(cfg["magnetometer"]["error"][k], dtype=float) for k in ("n", "b", "k")},
    }


def plot_allan(run: Any, path: str | Path | None = None, *, axes: Any = None,
               formats: Sequence[str] = ("png", "pdf"), config: Mapping[str, Any] | None = None,
               profile: str | None = None, title: str | None = None) -> Figure:
    """Allan deviation of the simulated IMU (accelerometer, gyroscope) and magnetometer output of a
    static run against the model's asymptotes (paper fig. 2).

    One log-log panel per sensor, σ(τ) against τ (s) per axis x, y, z, in m/s², rad/s and nT,
    with the model's white noise N/√τ (dotted), bias instability 0.664 B (dashed) and rate
    random walk K√(τ/3) (dash-dotted) from the configuration's ``n``, ``b``, ``k``.

    Parameters
    ----------
    run : Run
        A static run, ``nanoauv.simulate("static", duration_s=...)`` (duration in s), of at
        least 100 IMU and magnetometer samples; IMU in m/s², rad/s, magnetometer in T.
    path : str or Path, optional
        Also write the figure there, once per entry of ``formats`` (see :func:`save_figure`).
    formats : sequence of {"png", "pdf", "svg"}, default ("png", "pdf")
    axes : sequence of 3 Axes, optional
        Accelerometer, gyroscope, magnetometer; default a new figure.
    config : Config or mapping, optional
        The configuration the run used, whose ``imu.accel``, ``imu.gyro`` and
        ``magnetometer.error`` ``n``, ``b``, ``k`` (SI) give the asymptotes; default
        :func:`nanoauv.default_config`.
    profile : str, optional
        Its name for the title (default :func:`profile_label` of ``config``).
    title : str, optional
        Replaces the figure's title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn on (the caller's when ``axes`` is given).

    Raises
    ------
    ValueError
        ``axes`` not three Axes, ``run`` with fewer than 100 IMU or magnetometer samples, or a
        format outside ``png``, ``pdf``, ``svg``.

    Examples
    --------
    >>> import nanoauv
    >>> fig = plot_allan(nanoauv.simulate("static", seed=1, duration_s=60.0))
    """
    if config is None:
        from .config import default_config

        config = default_config()
    if profile is None:
        profile = profile_label(config)
    if path is not None:
        _check_formats(formats)
    par = _noise_params(config)
    imu, mag = run.imu, run.mag
    if len(imu) < 100 or len(mag) < 100:
        raise ValueError("plot_allan needs a static run with at least 100 IMU and magnetometer samples")
    dt_imu = float(np.median(np.diff(imu["t"].to_numpy())))
    dt_mag = float(np.median(np.diff(mag["t"].to_numpy())))
    panels = (
        ("accel", imu, ("fx", "fy", "fz"), dt_imu, 1.0, "accelerometer", "m/s²"),
        ("gyro", imu, ("wx", "wy", "wz"), dt_imu, 1.0, "gyroscope", "rad/s"),
        ("mag", mag, ("mx", "my", "mz"), dt_mag, 1e9, "magnetometer", "nT"),
    )
    fig, axs, own = _panels(axes, 3, "accelerometer, gyroscope, magnetometer", (10.0, 3.9))
    for ax, (key, table, cols, dt, scale, name, unit) in zip(axs, panels):
        p = par[key]
        lows = []
        for j, c in enumerate(cols):
            tau, ad = allan_deviation(table[c].to_numpy() * scale, dt)
            lows.append(float(np.min(ad)))
            color = _AXIS_COLORS[j]
            ax.loglog(tau, ad, color=color, lw=1.4, label=f"{'xyz'[j]} axis, simulated")
            n_, b_, k_ = p["n"][j] * scale, p["b"][j] * scale, p["k"][j] * scale
            if n_ > 0:
                ax.loglog(tau, n_ / np.sqrt(tau), ":", color=color, lw=1.0)
            if b_ > 0:
                ax.loglog(tau, np.full_like(tau, 0.664 * b_), "--", color=color, lw=0.9)
            if k_ > 0:
                ax.loglog(tau, k_ * np.sqrt(tau / 3.0), "-.", color=color, lw=0.9)
        floor = [0.664 * float(b) * scale for b in p["b"] if b > 0]
        ax.set_ylim(bottom=0.2 * min(lows + floor))  # the K asymptote would otherwise squash the data
        ax.set_title(f"{name} ({', '.join(cols)})", fontsize=_FS["title"])
        ax.set_xlabel("averaging time τ (s)", fontsize=_FS["label"])
        ax.set_ylabel(f"Allan deviation σ(τ) ({unit})", fontsize=_FS["label"])
        _style(ax)
        ax.grid(True, which="minor", alpha=0.12)
    axs[0].plot([], [], "k:", label="model N/√τ (white noise)")
    axs[0].plot([], [], "k--", label="model 0.664 B (bias instability)")
    axs[0].plot([], [], "k-.", label="model K√(τ/3) (random walk)")
    st = getattr(run, "settings", None) or {}
    t_rec = float(imu["t"].iloc[-1] - imu["t"].iloc[0])
    _heading(fig, axs, own, title or f"Allan deviation, static run of {t_rec:.0f} s, seed {st.get('seed', '?')}, "
             f"profile {profile}: sensor models only (no filter, no loop)")
    _legend(fig, axs, own)
    return _finish(fig, path, formats)


def _shade_outages(ax: Axes, outages: Iterable[Any], t_max: float) -> None:
    for start, dur in outages or ():
        if start < t_max:
            ax.axvspan(start, min(start + dur, t_max), color="tab:red", alpha=0.13, lw=0, label="USBL outage")


def plot_estimation_error(run: Any, path: str | Path | None = None, *, axes: Any = None,
                          formats: Sequence[str] = ("png", "pdf"), sigma: float = 3.0, profile: str | None = None,
                          label: str | None = None, title: str | None = None) -> Figure:
    """Position (north, east, down; m) and attitude (roll, pitch, yaw; deg, wrapped to ±180)
    estimation error (estimate − truth) vs time t (s), with the filter's ±``sigma``·σ band (the
    standard deviations of ``run.covariance``, m and rad, drawn in deg) and the USBL outages shaded red.

    Parameters
    ----------
    run : Run
        A run of :func:`nanoauv.simulate` with a filter (``navigation`` one of
        :data:`nanoauv.FILTERS`, e.g. ``"mains"``); without an estimate the panels read "no data".
    path : str or Path, optional
        Also write the figure there, once per entry of ``formats`` (see :func:`save_figure`).
    formats : sequence of {"png", "pdf", "svg"}, default ("png", "pdf")
    axes : sequence of 6 Axes, optional
        Row-major 3 x 2 grid: north, roll, east, pitch, down, yaw; default a new figure.
    sigma : float, default 3.0
        Half-width of the band in the filter's standard deviations.
    profile, label, title : str, optional
        The profile and the vector's name for the title (default :func:`vector_label`);
        ``title`` replaces the title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn on (the caller's when ``axes`` is given).

    Raises
    ------
    ValueError
        ``axes`` not six Axes, or a format outside ``png``, ``pdf``, ``svg``.

    Examples
    --------
    >>> import nanoauv
    >>> run = nanoauv.simulate("zigzag", navigation="sins", seed=1, duration_s=20.0)
    >>> len(plot_estimation_error(run).axes)
    6
    """
    if path is not None:
        _check_formats(formats)
    tr, est, cov = run.truth, run.estimate, run.covariance
    fig, axs, own = _panels(axes, 6, "north, roll, east, pitch, down, yaw", (7.5, 6.6), grid=(3, 2))
    st = getattr(run, "settings", None) or {}
    outages = st.get("outages", [])
    color = _filter_color(st.get("navigation"), "tab:blue")
    have_cov = len(cov) == len(tr) and len(cov) > 0
    t = tr["t"].to_numpy()
    rows = ((("n", "north"), ("phi", "roll")), (("e", "east"), ("theta", "pitch")), (("d", "down"), ("psi", "yaw")))
    for i, row in enumerate(rows):
        for j, (c, name) in enumerate(row):
            ax = axs[2 * i + j]
            _style(ax)
            unit = "m" if j == 0 else "deg"
            ax.set_ylabel(f"{name} error ({unit})", fontsize=_FS["label"])
            if i == 2 or not own:
                ax.set_xlabel("time t (s)", fontsize=_FS["label"])
            if len(tr) == 0 or len(est) != len(tr):
                _no_data(ax)
                continue
            d = est[c].to_numpy() - tr[c].to_numpy()
            scale = 1.0 if j == 0 else math.degrees(1.0)
            err = d if j == 0 else np.degrees(np.arctan2(np.sin(d), np.cos(d)))
            _shade_outages(ax, outages, t[-1])
            ax.plot(t, err, color=color, lw=0.9, label="estimate − truth", zorder=3)
            if have_cov:
                s = sigma * scale * cov[f"std_{c}"].to_numpy()
                ax.fill_between(t, -s, s, color="0.55", alpha=0.4, lw=0, label=f"±{sigma:g}σ band of the filter")
    what = _run_text(run, profile, label)
    _heading(fig, axs, own, title or f"Estimation error, {st.get('trajectory', '')}: {what}")
    _legend(fig, axs, own)
    return _finish(fig, path, formats)


def best_so_far(values: Any) -> np.ndarray:
    """Running minimum of objective values in evaluation order.

    Parameters
    ----------
    values : array_like or pandas.DataFrame
        J per evaluation (m), or a history table with column ``J``; NaN (crashed or infeasible)
        counts as no improvement.

    Returns
    -------
    numpy.ndarray
        The best J so far after each evaluation (m; NaN until the first finite value).

    Examples
    --------
    >>> best_so_far([np.nan, 3.0, 4.0, 2.0, np.nan]).tolist()
    [nan, 3.0, 3.0, 2.0, 2.0]
    """
    if isinstance(values, pd.DataFrame):
        values = values["J"]
    v = np.asarray(values, dtype=float)
    v = np.where(np.isfinite(v), v, np.inf)
    out = np.minimum.accumulate(v) if len(v) else v
    return np.where(np.isfinite(out), out, np.nan)


def _curves(runs: Any) -> tuple[np.ndarray, int, int]:
    """Best-so-far of each run as rows (shorter runs extended with their last value), and the
    number of infeasible (NaN) and of all evaluations."""
    if isinstance(runs, (pd.DataFrame, pd.Series, np.ndarray)) or (
            isinstance(runs, Sequence) and len(runs) and np.isscalar(runs[0])):
        runs = [runs]
    raw = [np.asarray(r["J"] if isinstance(r, pd.DataFrame) else r, dtype=float) for r in runs]
    curves = [c for c in (best_so_far(r) for r in raw) if len(c)]
    n = max((len(c) for c in curves), default=0)
    mat = np.full((len(curves), n), np.nan)
    for j, c in enumerate(curves):
        mat[j, : len(c)] = c
        mat[j, len(c):] = c[-1]
    return mat, sum(int(np.sum(~np.isfinite(r))) for r in raw), sum(len(r) for r in raw)


def plot_convergence(history_by_optimizer: Mapping[str, Any], path: str | Path | None = None, *,
                     ax: Axes | None = None, nominal: float | None = None, formats: Sequence[str] = ("png", "pdf"),
                     filter: str | None = None, loop: str | None = None, profile: str | None = None,
                     title: str | None = None, ylabel: str | None = None) -> Figure:
    """Best-so-far objective J (m) vs evaluation number: median and min-max band over the runs of
    each optimiser, the nominal vector's J dashed (paper fig. 5, BO vs PSO).

    Parameters
    ----------
    history_by_optimizer : mapping of str to runs
        ``{name: [run1, run2, ...]}``, each run J per evaluation in order (m, NaN = crashed or
        infeasible) or a DataFrame with column ``J``; one run may be given without the list.
        Shorter runs are extended with their last best value; no run: a "no data" panel.
    path : str or Path, optional
        Also write the figure there, once per entry of ``formats`` (see :func:`save_figure`).
    ax : Axes, optional
        The Axes to draw on; default a new figure.
    nominal : float, optional
        J of the nominal vector a = 0, m.
    formats : sequence of {"png", "pdf", "svg"}, default ("png", "pdf")
    filter, loop, profile : str, optional
        The case for the title and the y label (e.g. ``"sins"``, ``"closed"``, ``"paper"``).
    title, ylabel : str, optional
        Replace the title and the y label.

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn on (the caller's when ``ax`` is given).

    Raises
    ------
    ValueError
        ``ax`` not an Axes, or a format outside ``png``, ``pdf``, ``svg``.

    Examples
    --------
    >>> fig = plot_convergence({"BO": [[3.0, 2.0, 2.5], [2.8, np.nan, 1.9]], "PSO": [[3.1, 2.9, 2.2]]},
    ...                        nominal=2.6, filter="sins", loop="closed", profile="paper")
    """
    if path is not None:
        _check_formats(formats)
    fig, ax, own = _one_axes(ax, (6.0, 4.0))
    _style(ax)
    n_max = 0
    for i, (name, runs) in enumerate(history_by_optimizer.items()):
        mat, bad, total = _curves(runs)
        if mat.size == 0:
            continue
        k, n = mat.shape
        n_max = max(n_max, n)
        x = np.arange(1, n + 1)
        color = OPTIMIZER_COLORS.get(str(name).upper(), _SPARE[i % len(_SPARE)])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns: no feasible evaluation yet
            med = np.nanmedian(mat, axis=0)
            lo, hi = np.nanmin(mat, axis=0), np.nanmax(mat, axis=0)
        # a staircase (the best so far holds until the next improvement), drawn on to n + 0.5
        xs = np.append(x, n + 0.5)
        med, lo, hi = (np.append(v, v[-1]) for v in (med, lo, hi))
        marker = "o" if n <= _MANY else None
        lab = f"{name}, median of {k} runs" if k > 1 else f"{name} (1 run)"
        if bad:
            lab += f"; {bad} of {total} evaluations infeasible"
        ax.plot(xs, med, color=color, lw=1.6, drawstyle="steps-post", marker=marker, ms=3.5,
                markevery=list(range(n)), label=lab)
        if k > 1:
            ax.fill_between(xs, lo, hi, color=color, alpha=0.18, lw=0, step="post", label=f"{name}, min–max")
    if nominal is not None and math.isfinite(nominal):
        ax.axhline(nominal, color="k", ls="--", lw=1.0, label=f"nominal (a = 0): J = {nominal:.2f} m")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True, steps=[1, 2, 5, 10]))
    if n_max == 0:
        _no_data(ax)
    else:
        ax.set_xlim(0.5, n_max + 0.5)
    ax.set_xlabel("evaluation number (1 = first)", fontsize=_FS["label"])
    what = {"open": ": RMS position error", "closed": ": mean max tracking error"}.get(loop or "", "")
    ax.set_ylabel(ylabel or f"best J so far{what} (m)", fontsize=_FS["label"])
    case = _case(filter, loop, profile)
    names = " vs ".join(str(k) for k in history_by_optimizer) or "tuning"
    ax.set_title(title or f"{names} convergence{', ' + case if case else ''}", fontsize=_FS["title"])
    _legend(fig, [ax], own, ncol=2)
    return _finish(fig, path, formats)
