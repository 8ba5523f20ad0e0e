"""Study management: list, show, delete and export the studies of a study database.

The functions behind ``nanoauv studies list|show|delete|export``. They read and write the file
only through :class:`nanoauv.storage.StudyStore` (the one owner of the SQLite schema); the
export targets are CSV or Parquet files (:func:`export_trials`; Parquet needs pyarrow, the
``parquet`` extra) and optuna storages (:func:`export_optuna`; the ``optuna`` extra), so that
``optuna-dashboard`` and ``optuna.visualization`` work on nanoauv studies.

:meth:`nanoauv.Study.trials_dataframe` is :func:`trials_frame` of one study.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .storage import StudyStore, jsonable, missing_study_message
from .tuning.base import DEFAULT_BOUNDS, param_names

__all__ = ["delete_study", "export_optuna", "export_trials", "list_studies", "study_info", "trials_frame"]

# evaluation columns renamed to carry their unit in the flat trials table
_UNIT_NAMES = {"J": "J_m", "g": "g_deg", "best_so_far": "best_so_far_m", "J_uncensored": "J_uncensored_m",
               "g_uncensored": "g_uncensored_deg"}
_SUFFIX_UNITS = (("_m", "m"), ("_deg", "deg"), ("_s", "s"))


def _require(store: StudyStore, study_name: str) -> dict[str, Any]:
    settings = store.read_settings(study_name)
    if settings is None:
        raise ValueError(missing_study_message(store, study_name))
    return settings


def list_studies(db: str | os.PathLike[str]) -> pd.DataFrame:
    """One row per study in ``db``, in the order they were created.

    Columns: ``study_name, optimizer, filter, loop, profile, seed, budget`` (the largest asked
    for), ``n_evaluations, n_crashed, n_feasible, best_J_m`` (NaN: no feasible evaluation),
    ``best_index`` (-1: none), ``created, last_finished`` (ISO 8601 UTC).
    """
    with StudyStore.open(db) as store:
        studies = store.studies()
        ev = store.read_evaluations()
    rows = []
    for name, st, created in studies:
        e = ev[ev["study_name"] == name]
        feas = e[e["feasible"]]
        best = feas.loc[feas["J"].idxmin()] if len(feas) else None
        rows.append({
            "study_name": name, "optimizer": st.get("optimizer"), "filter": st.get("filter"), "loop": st.get("loop"),
            "profile": st.get("profile"), "seed": st.get("seed"), "budget": st.get("budget"),
            "n_evaluations": len(e), "n_crashed": int(e["crashed"].sum()), "n_feasible": len(feas),
            "best_J_m": math.nan if best is None else float(best["J"]),
            "best_index": -1 if best is None else int(best["index"]), "created": created,
            "last_finished": e["finished"].dropna().max() if len(e) else None,
        })
    cols = ["study_name", "optimizer", "filter", "loop", "profile", "seed", "budget", "n_evaluations", "n_crashed",
            "n_feasible", "best_J_m", "best_index", "created", "last_finished"]
    df = pd.DataFrame(rows, columns=cols)
    df.attrs["units"] = {c: _unit(c) for c in cols}
    return df


def study_info(db: str | os.PathLike[str], study_name: str) -> dict[str, Any]:
    """A study's settings and best evaluation, as plain JSON-ready data.

    Keys: ``study_name, db, created``, ``settings`` (as stored, without the full configuration),
    ``config_overrides`` (each dotted config key whose value differs from the study's profile's
    default), ``n_evaluations, n_crashed, n_feasible`` and ``best`` (``index``, the parameters,
    ``J_m``, ``g_deg``; None if no evaluation is feasible).
    """
    with StudyStore.open(db) as store:
        settings = _require(store, study_name)
        created = next(c for n, _, c in store.studies() if n == study_name)
        ev = store.read_evaluations(study_name)
    config = settings.pop("config", None)
    overrides: dict[str, Any] | None = None
    if isinstance(config, Mapping):
        from .config import default_config

        try:
            base = _flat(default_config(str(settings.get("profile") or "paper")))
        except ValueError:  # a profile this nanoauv does not know
            base = {}
        overrides = {k: v for k, v in _flat(config).items() if base.get(k, object()) != v}
    feas = ev[ev["feasible"]]
    best = None
    if len(feas):
        r = feas.loc[feas["J"].idxmin()]
        params = param_names(int(settings.get("dim", 5)))
        best = {"index": int(r["index"]), **{p: float(r[p]) for p in params}, "J_m": float(r["J"]),
                "g_deg": float(r["g"])}
    return jsonable({"study_name": study_name, "db": os.fspath(db), "created": created, "settings": settings,
                     "config_overrides": overrides, "n_evaluations": len(ev), "n_crashed": int(ev["crashed"].sum()),
                     "n_feasible": len(feas), "best": best})


def _flat(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping) and v:
            out.update(_flat(v, key + "."))
        else:
            out[key] = v
    return out


def delete_study(db: str | os.PathLike[str], study_name: str) -> int:
    """Remove the study named exactly ``study_name`` and all its evaluations from ``db`` (no
    confirmation); the number of evaluations removed. ``ValueError`` if there is no such study."""
    with StudyStore.open(db) as store:
        return store.delete_study(study_name)


def _unit(column: str) -> str:
    if column.startswith(("a", "x")) and column[1:].isdigit():
        return "log10 multiplier"
    if column in ("started", "finished", "created", "last_finished"):
        return "UTC"
    for suffix, unit in _SUFFIX_UNITS:
        if column.endswith(suffix):
            return unit
    return ""


def _typed(values: list[Any]) -> Any:
    """A column of metric values: bool, float or text (None where a row lacks the metric)."""
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pd.array(values, dtype="boolean")
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pd.array(values, dtype="Int64")
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return np.array([math.nan if v is None else float(v) for v in values], dtype=float)
    return pd.Series([v if v is None or isinstance(v, str) else json.dumps(v) for v in values], dtype=object)


def trials_frame(db: str | os.PathLike[str], study_name: str | None = None) -> pd.DataFrame:
    """The flat trials table of one study (or of every study, with ``study_name, optimizer,
    filter, loop, seed`` in front): one row per evaluation, units in the column names.

    Columns: ``index``, the parameters (``a1..a5``, log10 multipliers), ``J_m``, ``g_deg``,
    ``crashed, crash_reason, feasible, best_so_far_m`` (the best feasible J up to this row of its
    study), one column per metric of the evaluator (the objective's ``J_uncensored_m``,
    ``g_uncensored_deg``, ``goals_reached``, ``runs`` and per-trajectory
    ``{trajectory}_rms_position_error_m``, ``..._max_tracking_error_m``,
    ``..._rms_euler_error_deg``, ``..._goal_reached``), ``started, finished`` (UTC timestamps)
    and ``duration_s``. No dict column; ``df.attrs["units"]`` maps every column to its unit.
    Rows: study by study in creation order, each in evaluation order.
    """
    with StudyStore.open(db) as store:
        if study_name is not None:
            dims = [int(_require(store, study_name).get("dim", 5))]
        else:
            dims = sorted({int(st.get("dim", 5)) for _, st, _ in store.studies()}) or [5]
        order = {n: i for i, n in enumerate(store.study_names())}
        ev = store.read_evaluations(study_name)
    params = [p for d in dims for p in param_names(d) if p in ev.columns]
    params = list(dict.fromkeys(params))
    ev = ev.assign(_order=ev["study_name"].map(order).fillna(len(order))).sort_values(
        ["_order", "index"], kind="stable").reset_index(drop=True)
    df = pd.DataFrame({c: ev[c] for c in ("study_name", "optimizer", "filter", "loop", "seed")}) \
        if study_name is None else pd.DataFrame(index=ev.index)
    df["index"] = ev["index"].to_numpy()
    for p in params:
        df[p] = ev[p].to_numpy()
    df["J_m"] = ev["J"].to_numpy()
    df["g_deg"] = ev["g"].to_numpy()
    for c in ("crashed", "crash_reason", "feasible"):
        df[c] = ev[c].to_numpy()
    cost = ev["J"].where(ev["feasible"])
    bsf = cost.fillna(np.inf).groupby(ev["study_name"]).cummin()
    df["best_so_far_m"] = np.where(np.isfinite(bsf), bsf, np.nan)
    skip = {*params, "param_index"}
    keys: dict[str, None] = {}
    for m in ev["metrics"]:
        keys.update((k, None) for k in m if k not in skip)
    for k in keys:
        col = _UNIT_NAMES.get(k, k)
        if col in df.columns or col in ("started", "finished", "duration_s"):
            col = f"metric_{col}"
        df[col] = _typed([m.get(k) for m in ev["metrics"]])
    started = pd.to_datetime(ev["started"].replace("", None), utc=True, errors="coerce", format="ISO8601")
    finished = pd.to_datetime(ev["finished"].replace("", None), utc=True, errors="coerce", format="ISO8601")
    df["started"] = started
    df["finished"] = finished
    df["duration_s"] = (finished - started).dt.total_seconds()
    df.attrs["units"] = {c: _unit(c) for c in df.columns}
    return df


def _selected(store: StudyStore, study_names: Sequence[str] | None) -> list[str]:
    """The named studies (each must exist), or every study for None."""
    if study_names is None:
        return store.study_names()
    if isinstance(study_names, str):
        study_names = [study_names]
    for n in study_names:
        _require(store, n)
    return list(dict.fromkeys(study_names))


def export_trials(db: str | os.PathLike[str], path: str | os.PathLike[str], *,
                  study_names: Sequence[str] | None = None) -> Path:
    """Write the flat trials table (:func:`trials_frame`) of the named studies (None: all) to
    ``path``: CSV for ``.csv``, Parquet for ``.parquet`` (needs pyarrow: ``pip install
    'nanoauv[parquet]'``). More than one study, or all: one table with ``study_name, optimizer,
    filter, loop, seed`` in front. Returns the path written."""
    out = Path(path)
    kind = out.suffix.lower()
    if kind not in (".csv", ".parquet"):
        raise ValueError(f"export path must end in .csv or .parquet, got {os.fspath(path)!r}")
    if kind == ".parquet" and importlib.util.find_spec("pyarrow") is None:
        raise ImportError("writing Parquet needs pyarrow (pip install 'nanoauv[parquet]'), or export to .csv")
    if not out.parent.is_dir():
        raise FileNotFoundError(f"export path {os.fspath(path)!r}: directory {os.fspath(out.parent)!r} does not exist")
    with StudyStore.open(db) as store:
        names = _selected(store, study_names)
    if len(names) == 1 and study_names is not None:
        df = trials_frame(db, names[0])
    else:
        df = trials_frame(db)
        df = df[df["study_name"].isin(names)].reset_index(drop=True)
    if kind == ".csv":
        df.to_csv(out, index=False)
    else:
        df.to_parquet(out, index=False, engine="pyarrow")
    return out


def _optuna() -> Any:
    try:
        return importlib.import_module("optuna")
    except ImportError:
        raise ImportError("exporting to optuna needs optuna (pip install 'nanoauv[optuna]')") from None


def export_optuna(db: str | os.PathLike[str], storage: Any, *, study_names: Sequence[str] | None = None) -> list[str]:
    """Copy the named studies (None: all) into an optuna storage, through optuna's public API.

    ``storage`` is an optuna storage URL (``"sqlite:///out.db"``) or storage object. Each study
    becomes an optuna study of the same name (direction minimize; a name the storage already has
    is refused, nothing is written), each evaluation a trial, in evaluation order:

    * params ``a1..a5`` with ``FloatDistribution`` over the study's bounds;
    * an evaluation that did not crash (J finite) is ``COMPLETE`` with value ``J`` (m); one
      that crashed (J undefined) is ``FAIL`` without a value;
    * under a constraint (open loop, ``g_max``) every complete trial carries optuna's
      constraint ``g - g_max`` (deg; feasible when <= 0; system attribute ``constraints``), so
      ``study.best_trial`` (optuna >= 4) is the study's best feasible evaluation, and the
      dashboard marks infeasible trials;
    * user attributes: the trial's row of :func:`trials_frame` besides the params and J
      (``index, g_deg, crashed, crash_reason, feasible``, every metric, ``started``,
      ``finished``, ``duration_s``);
    * study user attributes: the nanoauv study's filter, loop, optimizer, seed, g_max_deg,
      profile, config_sha256, budget, the source database and ``units``.

    Returns the names exported. Open them with ``optuna.load_study(study_name=...,
    storage=...)``, ``optuna-dashboard sqlite:///out.db`` or ``optuna.visualization``.
    """
    optuna = _optuna()
    with StudyStore.open(db) as store:
        names = _selected(store, study_names)
        settings = {n: st for n, st, _ in store.studies()}
    where = storage if isinstance(storage, str) else type(storage).__name__
    if isinstance(storage, str) and "://" not in storage:
        raise ValueError(f"optuna storage must be a URL such as 'sqlite:///out.db', got {storage!r}")
    try:
        existing = set(optuna.get_all_study_names(storage))
    except Exception as e:  # the storage's own errors (bad URL, unreachable server, missing driver)
        raise ValueError(f"optuna storage {where!r}: {type(e).__name__}: {_first_line(e)}") from None
    clash = [n for n in names if n in existing]
    if clash:
        raise ValueError(f"optuna storage {where!r} already has the study(ies) {', '.join(map(repr, clash))}; "
                         "delete them there (optuna.delete_study) or export to another storage")
    for name in names:
        _export_one(optuna, db, storage, name, settings[name])
    return names


def _first_line(e: BaseException) -> str:
    text = str(e).strip()
    return text.splitlines()[0] if text else ""


def _export_one(optuna: Any, db: str | os.PathLike[str], storage: Any, name: str, st: Mapping[str, Any]) -> None:
    df = trials_frame(db, name)
    params = param_names(int(st.get("dim", 5)))
    bounds = (st.get("optimizer_config") or {}).get("bounds") or [list(b) for b in DEFAULT_BOUNDS]
    dist = {}
    for p, (lo, hi) in zip(params, bounds):
        vals = df[p].to_numpy(dtype=float)
        lo_p = float(min(lo, np.nanmin(vals))) if len(vals) else float(lo)
        hi_p = float(max(hi, np.nanmax(vals))) if len(vals) else float(hi)
        dist[p] = optuna.distributions.FloatDistribution(lo_p, hi_p)
    g_max = st.get("g_max")
    study = optuna.create_study(storage=storage, study_name=name, direction="minimize")
    for key, value in (("nanoauv_db", os.fspath(db)), ("filter", st.get("filter")), ("loop", st.get("loop")),
                       ("optimizer", st.get("optimizer")), ("seed", st.get("seed")), ("g_max_deg", g_max),
                       ("profile", st.get("profile")), ("config_sha256", st.get("config_sha256")),
                       ("budget", st.get("budget")), ("units", {"value": "m", **df.attrs["units"]})):
        study.set_user_attr(key, jsonable(value))
    attr_cols = [c for c in df.columns if c not in params and c != "J_m"]
    trials = []
    for _, row in df.iterrows():
        attrs = {c: _attr(row[c]) for c in attr_cols}
        J = float(row["J_m"])
        kw: dict[str, Any] = {"params": {p: float(row[p]) for p in params}, "distributions": dist,
                              "user_attrs": attrs}
        if bool(row["crashed"]) or not math.isfinite(J):
            trials.append(optuna.trial.create_trial(state=optuna.trial.TrialState.FAIL, **kw))
            continue
        if g_max is not None:
            g = float(row["g_deg"])
            kw["system_attrs"] = {"constraints": [g - float(g_max) if math.isfinite(g) else math.inf]}
        trials.append(optuna.trial.create_trial(state=optuna.trial.TrialState.COMPLETE, value=J, **kw))
    study.add_trials(trials)


def _attr(v: Any) -> Any:
    """A JSON value for an optuna user attribute (timestamps as ISO 8601, NaN/NA as None)."""
    if isinstance(v, pd.Timestamp):
        return None if pd.isna(v) else v.isoformat()
    if v is None or v is pd.NA or (isinstance(v, float) and math.isnan(v)):
        return None
    try:
        if pd.isna(v):
            return None
    except (TypeError, ValueError):
        pass
    return jsonable(v)
