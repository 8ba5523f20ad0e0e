"""The figures of the sensor identification (:func:`nanoauv.identify`): the Allan deviation of a
static log with the fitted error model per axis (:func:`plot_identification`, ``nanoauv identify
--out``), and fitted against true models for several parameter sets (:func:`plot_identified`, the
validation figure). Conventions of :mod:`nanoauv.plots`: returns the Figure, draws on the caller's
``axes`` when given, writes files only with a ``path``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from .identify_log import duration_text
from .identify_model import FLOOR, avar_terms, model_adev
from .plot_style import _AXIS_COLORS, _FS, _check_formats, _finish, _heading, _legend, _panels, _style

__all__ = ["plot_identification", "plot_identified"]

_NAMES = {"accel": ("accelerometer", "m/s²", 1.0), "gyro": ("gyroscope", "rad/s", 1.0),
          "mag": ("magnetometer", "nT", 1e9)}
_UNITS = {"accel": ("m/s²·√s", "m/s²", "m/s²/√s"), "gyro": ("rad/s·√s", "rad/s", "rad/s/√s"),
          "mag": ("nT·√s", "nT", "nT/√s")}


def _label_axes(ax: Axes, inst: str, left: bool, bottom: bool) -> None:
    if bottom:
        ax.set_xlabel("averaging time τ (s)", fontsize=_FS["label"])
    if left:
        ax.set_ylabel(f"Allan deviation σ(τ) ({_NAMES[inst][1]})", fontsize=_FS["label"])
    _style(ax)
    ax.grid(True, which="minor", alpha=0.12)


def _param_text(ident: Any, a: Any, scale: float) -> str:
    rows = ident.table[(ident.table["instrument"] == a.instrument) & (ident.table["axis"] == a.axis)]
    units = (*_UNITS[a.instrument], "s")
    lines = []
    for (name, v, ok), unit in zip(rows[["parameter", "value", "identifiable"]].itertuples(index=False), units):
        shown = v if name == "T_c" else v * scale
        num = f"{shown:.3g}" if shown == 0 or 1e-2 <= abs(shown) < 1e4 else f"{shown:.2e}"
        lines.append(f"{name.replace('T_c', '$T_c$')} = {num} {unit}" + ("" if ok else " (n.i.)"))
    return "\n".join(lines)


def plot_identification(ident: Any, path: str | Path | None = None, *, axes: Any = None,
                        formats: Sequence[str] = ("png",), truth: Mapping[str, Mapping[str, Sequence[float]]] | None = None,
                        title: str | None = None) -> Figure:
    """The Allan deviation of a static log and the fitted error model, one panel per instrument and axis.

    Each panel: the overlapping Allan deviation of the samples (allantools) over the whole log, the
    fit range (shaded outside), the fitted model (black), the bootstrap band of the fitted model
    (grey; replicates drawn from the fit), the fit's asymptotes N/√τ (white noise, dotted) and
    K√(τ/3) (rate random walk, dash-dotted), its bias-instability term (the Gauss–Markov process'
    own Allan deviation, dashed) with the floor 0.664 B it peaks at (thick, from T_c/3 to 10 T_c),
    and the fitted values ("n.i.": not identifiable from this log). σ(τ) in m/s², rad/s or nT
    against τ (s).

    Parameters
    ----------
    ident : Identification
        The result of :func:`nanoauv.identify`.
    path : str or Path, optional
        Also write the figure there, once per entry of ``formats`` (see :func:`nanoauv.plots.save_figure`).
    axes : array of Axes, optional
        One per instrument and axis, row-major (instruments in rows, x y z in columns); default a
        new figure.
    formats : sequence of {"png", "pdf", "svg"}, default ("png",)
        The files written with ``path``.
    truth : mapping, optional
        ``{instrument: {"n": [x, y, z], "b": ..., "k": ..., "t_c": ...}}`` (SI, the config's keys):
        also draw that model (purple, dashed), e.g. the parameters a simulated log was made with.
    title : str, optional
        Replaces the figure's title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn on (the caller's when ``axes`` is given).

    Raises
    ------
    ValueError
        ``axes`` not one Axes per instrument and axis, or a format outside ``png``, ``pdf``, ``svg``.

    Examples
    --------
    >>> import nanoauv
    >>> from nanoauv import identify
    >>> ident = identify(nanoauv.simulate("static", duration_s=300.0, seed=1), sensor="mag", bootstrap=0)
    >>> len(plot_identification(ident).axes)
    3
    """
    if path is not None:
        _check_formats(formats)
    insts = list(dict.fromkeys(a.instrument for a in ident.axes))
    fig, axs, own = _panels(axes, len(ident.axes), "one per instrument and axis", (10.0, 3.1 * len(insts) + 0.9),
                            grid=(len(insts), 3))
    for i, (ax, a) in enumerate(zip(axs, ident.axes)):
        inst = a.instrument
        scale = _NAMES[inst][2]
        color = _AXIS_COLORS["xyz".index(a.axis)]
        t_d, d = a.display_tau, a.display_adev * scale
        ax.loglog(t_d, d, color=color, lw=1.3, label="overlapping Allan deviation of the log (x, y, z)")
        ax.axvspan(t_d[0], a.tau[0], color="0.5", alpha=0.12, lw=0, label="outside the fit range")
        ax.axvspan(a.tau[-1], t_d[-1], color="0.5", alpha=0.12, lw=0)
        t = np.logspace(np.log10(t_d[0]), np.log10(t_d[-1]), 200)
        if len(a.replicates):
            curves = np.array([model_adev(t, *p) for p in a.replicates]) * scale
            lo, hi = np.quantile(curves, [0.025, 0.975], axis=0)
            ax.fill_between(t, lo, hi, color="0.55", alpha=0.35, lw=0, label="bootstrap 95 % band of the fit")
        ax.loglog(t, a.model(t) * scale, color="k", lw=1.3, label="fitted model")
        n, b, k, t_c = a.params
        ax.loglog(t, n * scale / np.sqrt(t), ":", color="0.25", lw=1.0, label="fit: N/√τ (white noise)")
        if b > 0:  # the Gauss-Markov term itself: it peaks at 0.664 B near τ = 1.9 T_c
            peak = (t > t_c / 3.0) & (t < 10.0 * t_c)
            ax.loglog(t, np.sqrt(avar_terms(t, n, b, k, t_c)["B"]) * scale, "--", color="0.25", lw=0.9,
                      label="fit: bias-instability term (Gauss–Markov)")
            if peak.any():
                ax.loglog(t[peak], np.full(int(peak.sum()), FLOOR * b * scale), color="0.25", lw=2.2, alpha=0.6,
                          solid_capstyle="butt", label="fit: 0.664 B (bias-instability floor)")
        if k > 0:
            ax.loglog(t, k * scale * np.sqrt(t / 3.0), "-.", color="0.25", lw=0.9,
                      label="fit: K√(τ/3) (rate random walk)")
        if truth is not None and inst in truth:
            tr = truth[inst]
            j = "xyz".index(a.axis)
            ax.loglog(t, model_adev(t, *(float(tr[key][j]) for key in ("n", "b", "k", "t_c"))) * scale, "--",
                      color="tab:purple", lw=1.1, label="true model")
        ax.set_ylim(0.4 * float(np.min(d)), 2.5 * float(np.max(d)))
        ax.text(0.03, 0.04, _param_text(ident, a, scale), transform=ax.transAxes, fontsize=_FS["note"] - 1,
                va="bottom", ha="left", family="DejaVu Sans",
                bbox={"boxstyle": "round,pad=0.25", "fc": "white", "ec": "0.8", "alpha": 0.85})
        ax.set_title(f"{_NAMES[inst][0]} {a.axis} ({a.column})", fontsize=_FS["title"])
        _label_axes(ax, inst, i % 3 == 0, i // 3 == len(insts) - 1)
    _heading(fig, axs, own, title or f"Allan deviation and fitted error model: {ident.source}, "
             f"{duration_text(ident.duration_s)} at "
             f"{1 / ident.dt:.4g} Hz (fit τ {ident.axes[0].tau[0]:.3g} to {ident.axes[0].tau[-1]:.4g} s)")
    _legend(fig, axs, own, ncol=4)
    return _finish(fig, path, formats)


def plot_identified(cases: Sequence[tuple[str, Sequence[Any], Mapping[str, Mapping[str, Sequence[float]]]]],
                    path: str | Path | None = None, *, formats: Sequence[str] = ("png",),
                    title: str | None = None) -> Figure:
    """Fitted against true error models, per instrument and parameter set (the validation figure).

    Per instrument (rows) and parameter set, two panels over the fit range, axes x, y, z in red,
    green, blue: the Allan deviation σ(τ) (m/s², rad/s or nT) of the simulated log (thin, light),
    the fitted model (solid) and the true model (black, dashed) against τ (s); and the ratios
    fitted/true (solid) and log/true (thin) with the ±10 % band shaded.

    Parameters
    ----------
    cases : sequence of (str, sequence of Identification, mapping)
        Per parameter set: its name (the column's title), the identifications (e.g. of the IMU and
        the magnetometer) and the true parameters ``{instrument: {"n": [x, y, z], ...}}`` (SI).
    path : str or Path, optional
        Also write the figure there, once per entry of ``formats``.
    formats : sequence of {"png", "pdf", "svg"}, default ("png",)
        The files written with ``path``.
    title : str, optional
        Replaces the figure's title.

    Returns
    -------
    matplotlib.figure.Figure
        The new figure.

    Raises
    ------
    ValueError
        No cases, or a format outside ``png``, ``pdf``, ``svg``.
    """
    from matplotlib.ticker import NullFormatter

    if path is not None:
        _check_formats(formats)
    if not cases:
        raise ValueError("cases must name at least one parameter set")
    insts = list(dict.fromkeys(a.instrument for _, idents, _ in cases for ident in idents for a in ident.axes))
    cols = 2 * len(cases)
    fig, axs, own = _panels(None, len(insts) * cols, "", (3.6 * cols + 0.6, 2.7 * len(insts) + 1.0),
                            grid=(len(insts), cols))
    for c, (name, idents, truth) in enumerate(cases):
        fits = {(a.instrument, a.axis): a for ident in idents for a in ident.axes}
        for r, inst in enumerate(insts):
            ax, rx = axs[r * cols + 2 * c], axs[r * cols + 2 * c + 1]
            scale = _NAMES[inst][2]
            for j, axis in enumerate("xyz"):
                a = fits.get((inst, axis))
                if a is None:
                    continue
                t = np.logspace(np.log10(a.tau[0]), np.log10(a.tau[-1]), 200)
                keep = (a.display_tau >= a.tau[0]) & (a.display_tau <= a.tau[-1])
                td, dd = a.display_tau[keep], a.display_adev[keep]
                true_t = model_adev(t, *(float(truth[inst][key][j]) for key in ("n", "b", "k", "t_c")))
                true_d = model_adev(td, *(float(truth[inst][key][j]) for key in ("n", "b", "k", "t_c")))
                color = _AXIS_COLORS[j]
                ax.loglog(td, dd * scale, color=color, lw=0.8, alpha=0.4, label=f"{axis}: Allan deviation of the log")
                ax.loglog(t, a.model(t) * scale, color=color, lw=1.5, label=f"{axis}: fitted model")
                ax.loglog(t, true_t * scale, "--", color="k", lw=0.8, label="true model")
                rx.semilogx(td, dd / true_d, color=color, lw=0.8, alpha=0.4)
                rx.semilogx(t, a.model(t) / true_t, color=color, lw=1.5)
            rx.axhspan(0.9, 1.1, color="0.5", alpha=0.15, lw=0, label="±10 % of the true model")
            rx.axhline(1.0, color="k", lw=0.8, ls="--")
            rx.set_ylim(0.5, 1.6)
            ax.yaxis.set_minor_formatter(NullFormatter())
            ax.set_title(f"{name}: {_NAMES[inst][0]}", fontsize=_FS["title"])
            rx.set_title(f"{name}: {_NAMES[inst][0]}, ratio to the true model", fontsize=_FS["title"])
            _label_axes(ax, inst, True, r == len(insts) - 1)
            _style(rx)
            if r == len(insts) - 1:
                rx.set_xlabel("averaging time τ (s)", fontsize=_FS["label"])
            rx.set_ylabel("σ / σ$_{true}$", fontsize=_FS["label"])
    _heading(fig, axs, own, title or "Sensor identification from simulated static logs of "
             f"{duration_text(cases[0][1][0].duration_s)}: fitted "
             "against true error model (thin: the log's Allan deviation)")
    _legend(fig, axs, own, ncol=4)
    return _finish(fig, path, formats)
