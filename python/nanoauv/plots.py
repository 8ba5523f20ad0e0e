"""Figures of the study (paper section "Results"), written to files without a display.

Every function draws on a fresh :class:`matplotlib.figure.Figure` (Agg canvas, no pyplot state),
writes one file per entry of ``formats`` next to ``path`` (its suffix is replaced) and returns the
written paths.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from . import _core

__all__ = [
    "plot_trajectories",
    "plot_monte_carlo",
    "plot_tuning_results",
    "plot_allan",
    "plot_estimation_error",
    "plot_convergence",
    "allan_deviation",
    "best_so_far",
    "FORMATS",
]

FORMATS = ("png", "pdf", "svg")
_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def _figure(w: float, h: float) -> Figure:
    fig = Figure(figsize=(w, h), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: str | Path, formats: Sequence[str]) -> list[str]:
    if isinstance(formats, str):
        formats = (formats,)
    formats = tuple(formats)
    if not formats:
        raise ValueError("formats must name at least one of " + ", ".join(FORMATS))
    for f in formats:
        if f not in FORMATS:
            raise ValueError(f"formats: {f!r} is not one of {', '.join(FORMATS)}")
    p = Path(path)
    if p.suffix.lstrip(".") in FORMATS:
        p = p.with_suffix("")
    p.parent.mkdir(parents=True, exist_ok=True)
    out = []
    for f in formats:
        target = p.with_name(p.name + "." + f)
        fig.savefig(target, format=f, dpi=150)
        out.append(str(target))
    return out


def _runs_list(runs: Any) -> list[tuple[str, Any]]:
    if isinstance(runs, Mapping):
        return [(str(k), v) for k, v in runs.items()]
    if hasattr(runs, "truth"):
        runs = [runs]
    out = []
    for r in runs:
        out.append((str(r.settings.get("trajectory", "")), r))
    if not out:
        raise ValueError("runs must not be empty")
    return out


def plot_trajectories(runs: Any, path: str | Path, *, formats: Sequence[str] = ("png", "pdf"),
                      waypoints: Mapping[str, np.ndarray] | None = None) -> list[str]:
    """Top view (north-east) of each run's planned path, true and estimated track (paper fig. 3).

    ``runs``: a mapping ``trajectory -> Run``, a list of Runs or one Run. ``waypoints``: the
    waypoint arrays to mark (default :func:`nanoauv.trajectories` for built-in names).
    """
    items = _runs_list(runs)
    if waypoints is None:
        try:
            from ._api import trajectories as _trajs

            waypoints = _trajs()
        except Exception:  # pragma: no cover - only without the native module
            waypoints = {}
    n = len(items)
    fig = _figure(4.2 * n, 4.4)
    axes = fig.subplots(1, n, squeeze=False)[0]
    for ax, (name, run) in zip(axes, items):
        ref, tr, est = run.reference, run.truth, run.estimate
        ax.plot(ref["e"], ref["n"], "k--", lw=1.0, label="reference path")
        ax.plot(tr["e"], tr["n"], color="tab:blue", lw=1.2, label="true")
        if not est[["n", "e"]].equals(tr[["n", "e"]]):
            ax.plot(est["e"], est["n"], color="tab:orange", lw=0.9, alpha=0.9, label="estimated")
        u = run.usbl
        if len(u):
            ax.plot(u["e"], u["n"], ".", ms=1.5, color="tab:gray", alpha=0.6, label="USBL fixes")
        w = waypoints.get(name) if waypoints else None
        if w is not None:
            w = np.asarray(w)
            ax.plot(w[:, 1], w[:, 0], "s", ms=5, mfc="none", mec="tab:red", label="waypoints")
        ax.plot([0], [0], "^", color="k", ms=7, label="USBL home")
        s = run.summary
        ax.set_title(f"{name}: goal {'reached' if s.get('goal_reached') else 'missed'}, "
                     f"max TE {s.get('max_tracking_error_m', math.nan):.2f} m", fontsize=9)
        ax.set_xlabel("east (m)")
        ax.set_ylabel("north (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, loc="best")
    return _save(fig, path, formats)


def plot_monte_carlo(df: pd.DataFrame, path: str | Path, *, formats: Sequence[str] = ("png", "pdf"),
                     order: Sequence[str] | None = None) -> list[str]:
    """Box plot of the closed-loop maximum tracking error of the goal-reaching runs per
    configuration, annotated with the goals reached (and the paper's count where known; paper fig. 6)."""
    from .montecarlo import summarize_monte_carlo

    summ = summarize_monte_carlo(df).set_index("config")
    names = list(order) if order is not None else list(summ.index)
    data = [df.loc[(df["config"] == c) & df["goal_reached"].astype(bool), "max_tracking_error_m"].to_numpy(float)
            for c in names]
    fig = _figure(max(5.0, 1.3 * len(names) + 1.5), 4.4)
    ax = fig.subplots()
    pos = np.arange(1, len(names) + 1)
    nonempty = [i for i, d in enumerate(data) if len(d)]
    if nonempty:
        bp = ax.boxplot([data[i] for i in nonempty], positions=pos[nonempty], widths=0.55, patch_artist=True,
                        showfliers=True)
        for i, patch in zip(nonempty, bp["boxes"]):
            patch.set_facecolor(_COLORS[0] if "SINS" in names[i].upper() else _COLORS[1])
            patch.set_alpha(0.55)
    ax.set_xticks(pos, names, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("max tracking error of goal-reaching runs (m)")
    top = max([float(d.max()) for d in data if len(d)] + [1.0])
    ax.set_ylim(0, top * 1.25)
    for x, c in zip(pos, names):
        r = summ.loc[c]
        txt = f"{r['goals']}"
        if r["paper_goals"]:
            txt += f"\n(paper {r['paper_goals']})"
        ax.text(float(x), top * 1.04, txt, ha="center", va="bottom", fontsize=7)
    ax.set_title("Monte Carlo, closed loop: tracking error and goals reached", fontsize=10)
    ax.grid(True, axis="y", alpha=0.3)
    return _save(fig, path, formats)


def plot_tuning_results(table: pd.DataFrame, path: str | Path, *,
                        formats: Sequence[str] = ("png", "pdf")) -> list[str]:
    """Tuned vs nominal objective per case (paper fig. 4 / table 4).

    ``table``: one row per (filter, loop) with columns ``filter``, ``loop``, ``nominal`` (J at a = 0),
    ``best`` and optionally ``worst`` (best and worst tuned J over the optimisation runs),
    ``paper_nominal``, ``paper_best``, ``paper_worst``. Bars: tuned best (error bar to worst);
    dashed lines: nominal; diamonds: the paper's values.
    """
    need = {"filter", "loop", "nominal", "best"} - set(table.columns)
    if need:
        raise ValueError(f"plot_tuning_results: missing columns {sorted(need)}")
    fig = _figure(8.0, 3.8)
    axes = fig.subplots(1, 2)
    titles = {"open": "open loop: state estimation error J (m)", "closed": "closed loop: tracking error J (m)"}
    for ax, lp in zip(axes, ("open", "closed")):
        sub = table[table["loop"] == lp].reset_index(drop=True)
        for i, r in sub.iterrows():
            color = _COLORS[i % len(_COLORS)]
            best = float(r["best"])
            worst = float(r["worst"]) if "worst" in sub and pd.notna(r.get("worst")) else best
            ax.bar(i, best if math.isfinite(best) else 0.0, width=0.6, color=color, alpha=0.7,
                   label="tuned (best)" if i == 0 else None)
            if math.isfinite(worst) and worst > best:
                ax.errorbar(i, best, yerr=[[0.0], [worst - best]], color="k", capsize=4,
                            label="worst run" if i == 0 else None)
            nom = float(r["nominal"])
            if math.isfinite(nom):
                ax.hlines(nom, i - 0.4, i + 0.4, colors="k", linestyles="--", label="nominal" if i == 0 else None)
            for col, marker, lab in (("paper_best", "D", "paper tuned"), ("paper_nominal", "x", "paper nominal")):
                if col in sub and pd.notna(r.get(col)):
                    ax.plot(i + 0.2, float(r[col]), marker, color="tab:red", ms=5, label=lab if i == 0 else None)
            if math.isfinite(best):
                ax.text(i, best / 2, f"{best:.2f}", ha="center", va="center", fontsize=8)
        ax.set_xticks(range(len(sub)), [str(f).upper() for f in sub["filter"]])
        ax.set_title(titles[lp], fontsize=9)
        ax.grid(True, axis="y", alpha=0.3)
        if len(sub):
            ax.legend(fontsize=7)
    return _save(fig, path, formats)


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


def plot_allan(run: Any, path: str | Path, *, formats: Sequence[str] = ("png", "pdf"),
               config: Mapping[str, Any] | None = None) -> list[str]:
    """Allan deviation of the simulated IMU (accelerometer, gyroscope) and magnetometer output of a
    static run (``simulate("static", duration_s=...)``) against the model's asymptotes (paper fig. 2):
    white noise N/sqrt(tau), bias instability 0.664 B (flat) and rate random walk K sqrt(tau/3).

    ``config``: the configuration the run used (default :func:`nanoauv.default_config`).
    """
    if config is None:
        from .config import default_config

        config = default_config()
    par = _noise_params(config)
    imu, mag = run.imu, run.mag
    if len(imu) < 100 or len(mag) < 100:
        raise ValueError("plot_allan needs a static run with at least 100 IMU and magnetometer samples")
    dt_imu = float(np.median(np.diff(imu["t"].to_numpy())))
    dt_mag = float(np.median(np.diff(mag["t"].to_numpy())))
    panels = (
        ("accel", imu, ("fx", "fy", "fz"), dt_imu, 1.0, "accelerometer (m/s²)"),
        ("gyro", imu, ("wx", "wy", "wz"), dt_imu, 1.0, "gyroscope (rad/s)"),
        ("mag", mag, ("mx", "my", "mz"), dt_mag, 1e9, "magnetometer (nT)"),
    )
    fig = _figure(12.0, 4.0)
    axes = fig.subplots(1, 3)
    for ax, (key, table, cols, dt, scale, title) in zip(axes, panels):
        p = par[key]
        lows = []
        for j, c in enumerate(cols):
            tau, ad = allan_deviation(table[c].to_numpy() * scale, dt)
            lows.append(float(np.min(ad)))
            color = _COLORS[j]
            ax.loglog(tau, ad, color=color, lw=1.3, label=f"{c} simulated")
            n_, b_, k_ = p["n"][j] * scale, p["b"][j] * scale, p["k"][j] * scale
            if n_ > 0:
                ax.loglog(tau, n_ / np.sqrt(tau), ":", color=color, lw=0.9)
            if b_ > 0:
                ax.loglog(tau, np.full_like(tau, 0.664 * b_), "--", color=color, lw=0.8)
            if k_ > 0:
                ax.loglog(tau, k_ * np.sqrt(tau / 3.0), "-.", color=color, lw=0.8)
        floor = [0.664 * float(b) * scale for b in p["b"] if b > 0]
        ax.set_ylim(bottom=0.2 * min(lows + floor))  # the K asymptote would otherwise squash the data
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("averaging time τ (s)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("Allan deviation")
    axes[0].plot([], [], "k:", label="N/√τ")
    axes[0].plot([], [], "k--", label="0.664 B")
    axes[0].plot([], [], "k-.", label="K√(τ/3)")
    axes[0].legend(fontsize=7)
    return _save(fig, path, formats)


def _shade_outages(ax, outages: Iterable[Any], t_max: float) -> None:
    first = True
    for start, dur in outages or ():
        if start < t_max:
            ax.axvspan(start, min(start + dur, t_max), color="tab:gray", alpha=0.25,
                       label="USBL outage" if first else None)
            first = False


def plot_estimation_error(run: Any, path: str | Path, *, formats: Sequence[str] = ("png", "pdf"),
                          sigma: float = 3.0) -> list[str]:
    """Position (north, east, down) and attitude (roll, pitch, yaw) estimation error vs time with the
    filter's +-3 sigma bounds (from ``run.covariance``) and the USBL outages shaded."""
    tr, est, cov = run.truth, run.estimate, run.covariance
    t = tr["t"].to_numpy()
    fig = _figure(10.0, 7.0)
    axes = fig.subplots(3, 2, sharex=True)
    outages = run.settings.get("outages", []) if getattr(run, "settings", None) else []
    have_cov = len(cov) == len(tr) and len(cov) > 0
    for i, (c, lab) in enumerate((("n", "north"), ("e", "east"), ("d", "down"))):
        ax = axes[i, 0]
        err = est[c].to_numpy() - tr[c].to_numpy()
        _shade_outages(ax, outages, t[-1])
        ax.plot(t, err, color="tab:blue", lw=0.9, label="error")
        if have_cov:
            s = sigma * cov[f"std_{c}"].to_numpy()
            ax.plot(t, s, "r--", lw=0.7, label=f"±{sigma:g}σ")
            ax.plot(t, -s, "r--", lw=0.7)
        ax.set_ylabel(f"{lab} (m)")
        ax.grid(True, alpha=0.3)
    for i, (c, lab) in enumerate((("phi", "roll"), ("theta", "pitch"), ("psi", "yaw"))):
        ax = axes[i, 1]
        d = est[c].to_numpy() - tr[c].to_numpy()
        err = np.degrees(np.arctan2(np.sin(d), np.cos(d)))
        _shade_outages(ax, outages, t[-1])
        ax.plot(t, err, color="tab:blue", lw=0.9, label="error")
        if have_cov:
            s = sigma * np.degrees(cov[f"std_{c}"].to_numpy())
            ax.plot(t, s, "r--", lw=0.7, label=f"±{sigma:g}σ")
            ax.plot(t, -s, "r--", lw=0.7)
        ax.set_ylabel(f"{lab} (deg)")
        ax.grid(True, alpha=0.3)
    axes[2, 0].set_xlabel("t (s)")
    axes[2, 1].set_xlabel("t (s)")
    axes[0, 0].legend(fontsize=7, loc="upper left")
    st = getattr(run, "settings", {}) or {}
    fig.suptitle(f"estimation error: {st.get('trajectory', '')}, {st.get('navigation', '')}, "
                 f"{st.get('loop', '')} loop, seed {st.get('seed', '')}", fontsize=10)
    return _save(fig, path, formats)


def best_so_far(values: Any) -> np.ndarray:
    """Running minimum of objective values; NaN (crashed / infeasible) counts as no improvement."""
    if isinstance(values, pd.DataFrame):
        values = values["J"]
    v = np.asarray(values, dtype=float)
    v = np.where(np.isfinite(v), v, np.inf)
    out = np.minimum.accumulate(v) if len(v) else v
    return np.where(np.isfinite(out), out, np.nan)


def plot_convergence(history_by_optimizer: Mapping[str, Any], path: str | Path, *, nominal: float | None = None,
                     formats: Sequence[str] = ("png", "pdf"), title: str | None = None,
                     ylabel: str = "best J so far (m)") -> list[str]:
    """Best-so-far objective vs evaluation: median and min-max band over the runs of each optimiser,
    the nominal parametrisation dashed (paper fig. 5, BO vs PSO).

    ``history_by_optimizer``: ``{name: [run1, run2, ...]}`` where each run is a sequence of J values
    in evaluation order (NaN = crashed or infeasible) or a DataFrame with column ``J``; a single run
    may be given without the enclosing list. Shorter runs are extended with their last best value.
    """
    if not history_by_optimizer:
        raise ValueError("history_by_optimizer must not be empty")
    fig = _figure(6.5, 4.2)
    ax = fig.subplots()
    for i, (name, runs) in enumerate(history_by_optimizer.items()):
        if isinstance(runs, (pd.DataFrame, pd.Series, np.ndarray)) or (
                isinstance(runs, Sequence) and runs and np.isscalar(runs[0])):
            runs = [runs]
        curves = [best_so_far(r) for r in runs]
        curves = [c for c in curves if len(c)]
        if not curves:
            continue
        n = max(len(c) for c in curves)
        mat = np.full((len(curves), n), np.nan)
        for j, c in enumerate(curves):
            mat[j, : len(c)] = c
            mat[j, len(c):] = c[-1]
        x = np.arange(1, n + 1)
        color = _COLORS[i % len(_COLORS)]
        with np.errstate(all="ignore"):
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                med = np.nanmedian(mat, axis=0)
                lo, hi = np.nanmin(mat, axis=0), np.nanmax(mat, axis=0)
        ax.plot(x, med, color=color, lw=1.6, label=f"{name} median ({len(curves)} runs)")
        if len(curves) > 1:
            ax.fill_between(x, lo, hi, color=color, alpha=0.2, lw=0, label=f"{name} min-max")
    if nominal is not None and math.isfinite(nominal):
        ax.axhline(nominal, color="k", ls="--", lw=1.0, label="nominal")
    ax.set_xlabel("evaluation")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path, formats)
