"""The aggregation of per-run metrics into the tuning objective (``eq:generalOptProb``;
``docs/models.md``, "The tuning problem"): :func:`aggregate_objective`, and the NIS criterion
(:func:`nis_criterion`, Chen et al. 2018) for tuning without ground truth. Re-exported by
:mod:`nanoauv._api` (the facade's :func:`nanoauv.objective` calls it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import pandas as pd

from . import _core
from .config import ConfigLike, as_config
from .tables import with_units

__all__ = ["CRITERIA", "METRICS", "aggregate_objective", "block_metrics", "nis_criterion"]

#: The measurement dimension of every sensor with a NIS (the core's).
_NIS_DIMS: dict[str, int] = dict(_core.nis_sensors())


def _choice(name: str, value: Any, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, allowed))}; got {value!r}")
    return value


#: The tuning criteria: ``"rms"`` (the paper's: RMS position error or tracking error against the
#: truth) and ``"nis"`` (no ground truth: the NIS consistency of Chen et al. 2018).
CRITERIA = ("rms", "nis")


def nis_criterion(sums: Mapping[str, float], counts: Mapping[str, float]) -> float:
    """The NIS tuning criterion of Chen, Heckman, Julier & Ahmed (2018, "Weak in the NEES?:
    Auto-tuning Kalman filters with Bayesian optimization"): ``J = sum_s |ln(ANIS_s / m_s)|`` over
    the sensors ``s`` with updates, ``ANIS_s = sums[s] / counts[s]`` the time-averaged NIS and
    ``m_s`` the measurement dimension (:data:`nanoauv._api.NIS_SENSORS`); 0 for a filter whose every
    innovation sequence has the consistent mean. NaN without any update.

    Examples
    --------
    >>> nis_criterion({"mag": 30.0, "usbl": 3.0}, {"mag": 10, "usbl": 2})
    0.4054651081081644
    """
    terms = [abs(math.log((sums[s] / counts[s]) / m)) for s, m in _NIS_DIMS.items()
             if counts.get(s, 0) > 0 and sums[s] > 0]
    return float(sum(terms)) if terms else math.nan


def _pooled_nis(g: pd.DataFrame) -> float:
    sums = {s: float(g[f"sum_nis_{s}"].sum()) for s in _NIS_DIMS}
    counts = {s: float(g[f"count_nis_{s}"].sum()) for s in _NIS_DIMS}
    return nis_criterion(sums, counts)


#: The per-vector error metrics of :func:`aggregate_objective` (every loop), pooled over the
#: vector's runs: name -> (sum-of-squares column, sample-count column) of the per-run table.
_POOLED_RMS: dict[str, tuple[str, str]] = {
    "rms_position_error_m": ("sum_sq_position_error", "samples"),
    "rms_velocity_error_m_s": ("sum_sq_velocity_error", "samples"),
    "rms_roll_error_deg": ("sum_sq_roll_error", "samples"),
    "rms_pitch_error_deg": ("sum_sq_pitch_error", "samples"),
    "rms_yaw_error_deg": ("sum_sq_yaw_error", "samples"),
    "rms_euler_error_deg": ("sum_sq_euler_error", "samples"),
    "rms_accel_bias_error_m_s2": ("sum_sq_accel_bias_error", "samples_bias"),
    "rms_gyro_bias_error_deg_h": ("sum_sq_gyro_bias_error", "samples_bias"),
    "rms_current_error_m_s": ("sum_sq_current_error", "samples_current"),
}

#: The per-vector metrics of :func:`aggregate_objective` (the objectives a multi-objective study
#: can name, :func:`nanoauv.pareto`), with their units.
METRICS: dict[str, str] = {
    name: dict(_core.summary_units())[name]
    for name in (*_POOLED_RMS, "max_rms_euler_angle_error_deg", "max_tracking_error_m", "rms_tracking_error_m",
                 "anees")
}


def block_metrics(runs: pd.DataFrame, cl_aggregate: str = "mean") -> dict[str, float]:
    """The per-block error metrics of one parameter vector, pooled over its runs (:data:`METRICS`).

    Every RMS is pooled over all samples of all runs (sqrt of the summed squared errors over the
    summed sample counts), NaN where no run has the block (the biases of the HMM filter, the
    current of the SINS filter); ``max_rms_euler_angle_error_deg`` is the largest of the pooled
    roll, pitch and yaw RMS errors; ``max_tracking_error_m`` aggregates the runs' maxima as
    ``objective.cl_aggregate`` says (``"mean"`` or ``"max"``: the closed-loop J);
    ``rms_tracking_error_m`` pools the runs' RMS tracking errors; ``anees`` is the NEES pooled
    over the runs' samples. The values are uncensored: a crashed run contributes what it
    recorded before it stopped.

    Parameters
    ----------
    runs : pandas.DataFrame
        The per-run rows of one vector (:func:`nanoauv.evaluate`).
    cl_aggregate : {"mean", "max"}, default "mean"
        How the runs' maximum tracking errors combine.

    Returns
    -------
    dict
        Metric name -> value.

    Examples
    --------
    >>> import nanoauv
    >>> runs = nanoauv.evaluate([0, 0, 0, 0, 0], filter="hmm", loop="open", trajectories=["zigzag"])
    >>> m = block_metrics(runs)
    >>> m["rms_position_error_m"] == runs["rms_position_error_m"].iloc[0], math.isnan(m["rms_gyro_bias_error_deg_h"])
    (True, True)
    """
    def total(col: str) -> float:  # NaN if any run (or the table, e.g. a hand-made one) lacks it
        return float(runs[col].sum(min_count=len(runs))) if col in runs.columns else math.nan

    out: dict[str, float] = {}
    for name, (ss, cnt) in _POOLED_RMS.items():
        n, sq = total(cnt), total(ss)
        out[name] = math.sqrt(sq / n) if n > 0 and math.isfinite(sq) else math.nan
    out["max_rms_euler_angle_error_deg"] = max(out["rms_roll_error_deg"], out["rms_pitch_error_deg"],
                                               out["rms_yaw_error_deg"])
    mx = runs["max_tracking_error_m"]
    out["max_tracking_error_m"] = float(mx.max() if cl_aggregate == "max" else mx.mean())
    n = total("samples")
    sq = float((runs["rms_tracking_error_m"] ** 2 * runs["samples"]).sum()) if "rms_tracking_error_m" in runs else math.nan
    out["rms_tracking_error_m"] = math.sqrt(sq / n) if n > 0 and math.isfinite(sq) else math.nan
    k = total("count_nees")
    out["anees"] = total("sum_nees") / k if k > 0 else math.nan
    return out


def aggregate_objective(runs: pd.DataFrame, *, loop: str, config: ConfigLike = None,
                        criterion: str = "rms") -> pd.DataFrame:
    """Aggregate per-run metrics into J, g and crashed per parameter vector (``eq:generalOptProb``;
    ``docs/models.md``, "The tuning problem"), as the config's ``objective`` section says.

    Parameters
    ----------
    runs : pandas.DataFrame
        The per-run table of :func:`evaluate`.
    loop : {"open", "closed"}
        Which J: estimation error (open) or tracking error (closed).
    config : Config or dict, optional
        The configuration whose ``objective`` section defines the aggregation (None = paper).
    criterion : {"rms", "nis"}, default "rms"
        ``"rms"``: J as below; ``"nis"``: J = :func:`nis_criterion` of the NIS pooled over the
        vector's runs (dimensionless, needs no truth; g is still reported).

    Returns
    -------
    pandas.DataFrame
        One row per ``param_index``, units in ``df.attrs["units"]``: ``param_index``, ``a1`` …
        ``a5`` (log10 multipliers), ``J`` (m), ``g`` (deg), ``crashed``, ``crash_reason``
        (``"trajectory:reason"`` of the first failing run, else None), ``goals_reached`` and
        ``runs`` (counts), ``J_uncensored`` (m) and ``g_uncensored`` (deg) (the values even when
        a run failed), the per-block error metrics of :func:`block_metrics` pooled over the
        vector's runs (:data:`METRICS`: ``rms_position_error_m``, ``rms_velocity_error_m_s``, the
        per-angle ``rms_roll|pitch|yaw_error_deg``, the bias and current errors where the
        filter has them, ``max_tracking_error_m``, ...; uncensored), and per mission (``{trajectory}`` or ``{trajectory}_s{seed}``) its
        ``_rms_position_error_m`` (m), ``_max_tracking_error_m`` (m), ``_rms_euler_error_deg``
        (deg) and ``_goal_reached``.

    Notes
    -----
    * open loop: J = RMS of the position error over all samples of all runs of the vector
      (sqrt of the summed squared errors over the summed sample counts);
    * g, in degrees, pooled the same way: with ``objective.euler_metric = "max_angle"`` (the
      paper's "maximum RMS Euler angle error") the largest of the roll, pitch and yaw RMS errors,
      with ``"norm"`` the RMS of the 3-angle error norm;
    * closed loop: J = the mean (``objective.cl_aggregate = "mean"``) or the maximum (``"max"``)
      over runs of each run's maximum tracking error; g as in open loop (reported, the paper
      constrains it only in open loop);
    * a run that crashed or did not reach its goal crashes the whole vector: J and g are NaN and
      ``crash_reason`` names the first failing run's reason (``goal_not_reached`` if it only missed).
    """
    _choice("criterion", criterion, CRITERIA)
    obj = as_config(config)["objective"]
    metric, cl_agg = obj["euler_metric"], obj["cl_aggregate"]
    rows = []
    for pi, g in runs.groupby("param_index", sort=True):
        failed = g["crashed"].to_numpy(bool) | ~g["goal_reached"].to_numpy(bool)
        row: dict[str, Any] = {"param_index": int(pi)}
        for k in range(5):
            row[f"a{k + 1}"] = float(g[f"a{k + 1}"].iloc[0])
        n = g["samples"].sum()
        if n <= 0:
            g_val = math.nan
        elif metric == "max_angle":
            g_val = max(math.sqrt(g[c].sum() / n) for c in ("sum_sq_roll_error", "sum_sq_pitch_error",
                                                             "sum_sq_yaw_error"))
        else:
            g_val = math.sqrt(g["sum_sq_euler_error"].sum() / n)
        if criterion == "nis":
            j_val = _pooled_nis(g)
        elif loop == "open":
            j_val = math.sqrt(g["sum_sq_position_error"].sum() / n) if n > 0 else math.nan
        elif cl_agg == "max":
            j_val = float(g["max_tracking_error_m"].max())
        else:
            j_val = float(g["max_tracking_error_m"].mean())
        crashed = bool(failed.any())
        reason = None
        if crashed:
            first = g[failed].iloc[0]
            reason = first["crash_reason"] if first["crashed"] else "goal_not_reached"
            reason = f"{first['trajectory']}:{reason}"
        row.update(J=math.nan if crashed else j_val, g=math.nan if crashed else g_val, crashed=crashed,
                   crash_reason=reason, goals_reached=int(g["goal_reached"].sum()), runs=len(g),
                   J_uncensored=j_val, g_uncensored=g_val)
        row.update(block_metrics(g, cl_agg))
        for _, r in g.iterrows():
            key = f"{r['trajectory']}" + (f"_s{int(r['seed'])}" if g["seed"].nunique() > 1 else "")
            row[f"{key}_rms_position_error_m"] = r["rms_position_error_m"]
            row[f"{key}_max_tracking_error_m"] = r["max_tracking_error_m"]
            row[f"{key}_rms_euler_error_deg"] = r["rms_euler_error_deg"]
            row[f"{key}_goal_reached"] = bool(r["goal_reached"])
        rows.append(row)
    df = with_units(pd.DataFrame(rows))
    if criterion == "nis":
        df.attrs["units"]["J"] = "1"
    return df
