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

from . import _core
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
    profile_label,
    save_figure,
    vector_label,
)

__all__ = [
    "plot_trajectories",
    "plot_monte_carlo",
    "plot_tuning_results",
    "plot_allan",
    "plot_estimation_error",
    "plot_convergence",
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
    """Top view (north-east) of each run's planned path, true and estimated track (paper fig. 3).

    ``runs``: a mapping ``trajectory -> Run``, a list of Runs or one Run (none: a "no data"
    panel). ``axes``: one Axes per run to draw on (default: a new figure, one panel per run).
    ``waypoints``: the waypoint arrays to mark (default :func:`nanoauv.trajectories` for built-in
    names). ``profile``, ``label``: the profile and the vector's name for the title (see the
    module docstring); ``title`` replaces the title. With ``path``: written in ``formats``.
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
    """Box plot of the closed-loop maximum tracking error of the goal-reaching runs per
    configuration, every run as a dot, annotated with the goals reached (and the paper's count
    where known; paper fig. 6).

    ``df``: the runs of :func:`nanoauv.monte_carlo` (empty: a "no data" panel). ``order``: the
    configurations to show, in order (default: as in ``df``). ``sources``: a line under a
    configuration's name saying where its vector came from (e.g. ``{"SINS CL-tuned": "study
    sins-closed-bo-0"}``). ``profile``, ``title``, ``ax``, ``path``, ``formats``: see the module
    docstring.
    """
    if path is not None:
        _check_formats(formats)
    fig, ax, own = _one_axes(ax, (7.0, 4.3))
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
    ticks = [str(f).upper() + (f"\n({int(n)} run{'s' if int(n) != 1 else ''})" if "runs" in sub else "")
             for f, n in zip(sub["filter"], sub["runs"] if "runs" in sub else [0] * len(sub))]
    ax.set_xticks(range(len(sub)), ticks, fontsize=_FS["tick"])
    ax.set_xlim(-0.6, len(sub) - 0.4)
    ax.set_ylim(0, 1.1 * max(tops))


def plot_tuning_results(table: pd.DataFrame, path: str | Path | None = None, *, axes: Any = None,
                        formats: Sequence[str] = ("png", "pdf"), profile: str | None = None,
                        title: str | None = None) -> Figure:
    """Tuned vs nominal objective per case (paper fig. 4 / table 4), one panel per loop.

    ``table``: one row per (filter, loop) with columns ``filter``, ``loop``, ``nominal`` (J at a = 0),
    ``best`` and optionally ``worst`` (best and worst tuned J over the optimisation runs), ``runs``,
    ``nominal_uncensored`` (J at a = 0 when a mission missed its goal, drawn dotted),
    ``paper_nominal``, ``paper_best``, ``paper_worst``. Bars: tuned best (error bar to worst);
    dashed lines: nominal; red markers: the paper's values. ``axes``: two Axes (open, closed loop).
    """
    need = {"filter", "loop", "nominal", "best"} - set(table.columns)
    if need:
        raise ValueError(f"plot_tuning_results: missing columns {sorted(need)}")
    if path is not None:
        _check_formats(formats)
    fig, panels, own = _panels(axes, 2, "open loop, closed loop", (7.2, 3.9))
    what = {"open": "open loop: J = RMS position error", "closed": "closed loop: J = mean max tracking error"}
    rank = {f: k for k, f in enumerate(FILTER_COLORS)}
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


def allan_deviation(y: np.ndarray, dt: float, taus: np.ndarray | None = None,
                    points_per_decade: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Overlapping Allan deviation of samples ``y`` (rate/specific-force/field) at sample period ``dt``
    (computed by the core, ``sensors/allan.rs``).

    Returns ``(tau, adev)``; ``taus`` default: ``points_per_decade`` per decade from dt to a third
    of the record.
    """
    y = np.ascontiguousarray(y, dtype=float).ravel()
    tl = None if taus is None else [float(t) for t in np.asarray(taus, dtype=float).ravel()]
    return _core.allan_deviation(y, float(dt), taus=tl, points_per_decade=int(points_per_decade))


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
    static run (``simulate("static", duration_s=...)``) against the model's asymptotes (paper fig. 2):
    white noise N/sqrt(tau), bias instability 0.664 B (flat) and rate random walk K sqrt(tau/3).

    ``config``: the configuration the run used (default :func:`nanoauv.default_config`);
    ``profile``: its name for the title (default :func:`profile_label` of ``config``). ``axes``:
    three Axes (accelerometer, gyroscope, magnetometer).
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
    """Position (north, east, down) and attitude (roll, pitch, yaw) estimation error vs time with the
    filter's ±3σ bounds (from ``run.covariance``) and the USBL outages shaded.

    ``axes``: six Axes in row-major order of a 3 x 2 grid (north, roll, east, pitch, down, yaw).
    ``profile``, ``label``, ``title``: see the module docstring.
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
    """Running minimum of objective values; NaN (crashed / infeasible) counts as no improvement."""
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
    """Best-so-far objective vs evaluation: median and min-max band over the runs of each optimiser,
    the nominal parametrisation dashed (paper fig. 5, BO vs PSO).

    ``history_by_optimizer``: ``{name: [run1, run2, ...]}`` where each run is a sequence of J values
    in evaluation order (NaN = crashed or infeasible) or a DataFrame with column ``J``; a single run
    may be given without the enclosing list. Shorter runs are extended with their last best value.
    No run: a "no data" panel. ``filter``, ``loop``, ``profile``: the case for the title and the
    y label (``title``, ``ylabel`` replace them); ``nominal``: J of a = 0 (m).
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
