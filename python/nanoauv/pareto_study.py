"""Multi-objective tuning studies: the Pareto front between estimation and tracking (the paper's
outlook; ``docs/models.md`` §7.6).

A Pareto study evaluates every tuning vector in *both* loops, open and closed, in one evaluation
(:func:`both_loops_evaluator`), and a multi-objective optimiser (:data:`nanoauv.tuning.MULTI_OPTIMIZERS`:
ParEGO-style BO ``"mobo"``, or pymoo's NSGA-II ``"nsga2"``) minimises the metrics the study
names, ``"<loop>:<metric>"`` with a metric of :data:`nanoauv._objective.METRICS` (default
:data:`DEFAULT_OBJECTIVES`: the open-loop RMS position error against the closed-loop tracking
error). It is stored like a single-objective study (:mod:`nanoauv.study`, :mod:`nanoauv.storage`):
every evaluation is written as it completes, with every metric of both loops, and a rerun resumes
it exactly. Its identity adds the objectives; its ``loop`` is ``"open+closed"``; the stored ``J``
is the first objective and ``g`` the open-loop attitude constraint (feasible when
``g <= g_max``, the paper's open-loop constraint, 3 deg).

A vector is crashed when it crashes (or misses its goal) in either loop; a crashed vector is
never on the front.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import pandas as pd

from .names import DEFAULT_OBJECTIVES
from .study import (
    Evaluator,
    Study,
    _drive,
    _open_study,
    _positive_int,
    _record_budget,
    _settings,
    planned_budget,
)

__all__ = ["DEFAULT_OBJECTIVES", "LOOPS", "both_loops_evaluator", "parse_objectives", "run_pareto_study"]

#: The loops of a Pareto study's evaluation, in column order.
LOOPS = ("open", "closed")


def parse_objectives(objectives: Any) -> tuple[str, ...]:
    """Check a study's objectives: at least two distinct ``"<loop>:<metric>"`` names.

    Parameters
    ----------
    objectives : sequence of str
        Each ``"open:<metric>"`` or ``"closed:<metric>"`` with a metric of
        :data:`nanoauv._objective.METRICS`.

    Returns
    -------
    tuple of str

    Raises
    ------
    ValueError
        Not a sequence of at least two distinct valid names (the message lists what is allowed).

    Examples
    --------
    >>> parse_objectives(["open:rms_velocity_error_m_s", "closed:max_tracking_error_m"])
    ('open:rms_velocity_error_m_s', 'closed:max_tracking_error_m')
    """
    from ._objective import METRICS

    if isinstance(objectives, str) or not isinstance(objectives, Sequence):
        raise ValueError(f"objectives must be a sequence of '<loop>:<metric>' names, got {objectives!r}")
    out = tuple(objectives)
    for o in out:
        loop, _, metric = str(o).partition(":")
        if loop not in LOOPS or metric not in METRICS:
            raise ValueError(
                f"objectives: {o!r} is not '<loop>:<metric>' with loop one of {', '.join(LOOPS)} and metric one "
                f"of {', '.join(METRICS)}")
    if len(out) < 2 or len(set(out)) != len(out):
        raise ValueError(f"objectives must name at least two distinct metrics, got {list(out)}")
    return out


def both_loops_evaluator(*, filter: str, trajectories: Sequence[str] | None = None, seeds: Sequence[int] | None = None,
                         outages: Any = None, threads: int | None = None, config: Any = None) -> Evaluator:
    """An evaluator that runs every vector in both loops: ``evaluate(X) -> DataFrame``.

    The open and the closed loop run at the same time (the simulator releases the GIL), each on
    half the threads, so that the six runs of a vector keep both cores busy; results do not depend
    on it (counter-based seeds).

    Parameters
    ----------
    filter : {"sins", "hmm", "mains"}
        The filter.
    trajectories, seeds, outages, config
        As in :func:`nanoauv.objective` (None: its defaults).
    threads : int, optional
        Threads in all (default: all cores).

    Returns
    -------
    callable
        ``evaluate(X)`` for an ``(n, 5)`` array: one row per vector with ``J`` (the open-loop J,
        censored), ``g`` (the open-loop g), ``crashed`` (either loop), ``crash_reason``
        (``"<loop>:<trajectory>:<reason>"``) and, per loop, ``<loop>:J``, ``<loop>:g``,
        ``<loop>:crashed`` and every metric of :data:`nanoauv._objective.METRICS` as
        ``<loop>:<metric>`` (uncensored).

    Examples
    --------
    >>> ev = both_loops_evaluator(filter="hmm", trajectories=["zigzag"])
    >>> row = ev([[0, 0, 0, 0, 0]]).iloc[0]
    >>> bool(row["open:rms_position_error_m"] > 0 and row["closed:max_tracking_error_m"] > 0)
    True
    """
    from ._objective import METRICS

    kwargs: dict[str, Any] = {"filter": filter, "config": config}
    for key, val in (("trajectories", trajectories), ("seeds", seeds), ("outages", outages)):
        if val is not None:
            kwargs[key] = list(val) if isinstance(val, tuple) else val
    total = threads if threads is not None else (os.cpu_count() or 1)
    per_loop = max(1, int(total) // 2)

    def evaluate(X: np.ndarray) -> pd.DataFrame:
        import nanoauv

        X = np.atleast_2d(np.asarray(X, dtype=float))
        with ThreadPoolExecutor(max_workers=2) as pool:
            futures = [pool.submit(nanoauv.objective, X, loop=lp, threads=per_loop, **kwargs) for lp in LOOPS]
            parts = dict(zip(LOOPS, (f.result() for f in futures), strict=True))
        ol = parts["open"]
        crashed = np.zeros(len(X), dtype=bool)
        reason: list[str | None] = [None] * len(X)
        for lp in LOOPS:
            c = parts[lp]["crashed"].to_numpy(bool)
            for i in np.flatnonzero(c & ~crashed):
                reason[i] = f"{lp}:{parts[lp]['crash_reason'].iloc[i]}"
            crashed |= c
        out = pd.DataFrame({"J": np.where(crashed, np.nan, ol["J"].to_numpy(float)),
                            "g": np.where(crashed, np.nan, ol["g"].to_numpy(float)),
                            "crashed": crashed, "crash_reason": reason})
        for lp in LOOPS:
            p = parts[lp]
            out[f"{lp}:J"] = p["J"].to_numpy(float)
            out[f"{lp}:g"] = p["g"].to_numpy(float)
            out[f"{lp}:crashed"] = p["crashed"].to_numpy(bool)
            for m in METRICS:
                out[f"{lp}:{m}"] = p[m].to_numpy(float)
        return out

    evaluate.__qualname__ = "nanoauv.objective[open+closed]"
    return evaluate


def run_pareto_study(*, filter: str, db: str | os.PathLike[str], optimizer: str = "mobo",
                     objectives: Sequence[str] = DEFAULT_OBJECTIVES, budget: int = 100, seed: int = 0,
                     study_name: str | None = None, trajectories: Sequence[str] | None = None,
                     seeds: Sequence[int] | None = None, outages: Any = None, threads: int | None = None,
                     config: Any = None, batch_size: int = 1, g_max: float | None | str = "auto",
                     optimizer_options: dict[str, Any] | None = None, progress: bool = True,
                     evaluator: Evaluator | None = None) -> Study:
    """Run, resume or extend a multi-objective study (module docstring); every evaluation is stored
    in ``db`` as it completes.

    Parameters
    ----------
    filter : {"sins", "hmm", "mains"}
        The filter to tune.
    db : str or path
        The SQLite study database (created if missing).
    optimizer : {"mobo", "nsga2"}, default "mobo"
        ParEGO-style multi-objective BO or pymoo's NSGA-II (:data:`nanoauv.tuning.MULTI_OPTIMIZERS`).
    objectives : sequence of str, default :data:`DEFAULT_OBJECTIVES`
        What to minimise (:func:`parse_objectives`); part of the study's identity.
    budget, seed : int, default 100 and 0
        Evaluations the study should hold (a larger one extends a stored study) and optimiser seed.
    study_name : str, optional
        Default ``{filter}-pareto-{optimizer}-{seed}``, with ``-obj<sha8>`` of the objectives when
        they are not the default.
    trajectories, seeds, outages, threads, config
        As in :func:`nanoauv.objective`.
    batch_size, progress : int and bool, default 1 and True
        Points proposed and evaluated together; show a progress bar.
    g_max : float, None or "auto", default "auto"
        Bound on the open-loop g, deg (``"auto"``: the config's ``objective.g_max_deg``).
    optimizer_options : dict, optional
        Extra constructor arguments of the optimiser (e.g. ``{"pop_size": 10}`` for NSGA-II).
    evaluator : callable, optional
        Replaces :func:`both_loops_evaluator` (it must return the objectives' columns).

    Returns
    -------
    Study
        The stored study (``trials_dataframe()`` has every metric of both loops).

    Raises
    ------
    ValueError
        A bad option, or resuming a stored study under other settings.

    Examples
    --------
    >>> import tempfile, os
    >>> db = os.path.join(tempfile.mkdtemp(), "p.db")
    >>> s = run_pareto_study(filter="hmm", db=db, optimizer="mobo", budget=2, trajectories=["zigzag"],
    ...                      progress=False)
    >>> s.name, s.n_evaluations
    ('hmm-pareto-mobo-0', 2)
    """
    from ._api import FILTERS, _choice
    from .config import as_config
    from .storage import StudyStore
    from .tuning import MULTI_OPTIMIZERS, make_multi_optimizer
    from .tuning.base import validate_seed

    _choice("filter", filter, FILTERS)
    cfg = as_config(config)
    objs = parse_objectives(objectives)
    if optimizer not in MULTI_OPTIMIZERS:
        raise ValueError(f"optimizer must be one of {', '.join(map(repr, MULTI_OPTIMIZERS))}; got {optimizer!r}")
    budget, batch_size = _positive_int("budget", budget), _positive_int("batch_size", batch_size)
    seed = validate_seed(seed)
    if cfg["objective"]["seeds"] == "fresh":
        raise ValueError("a Pareto study needs the fixed-seed objective (config objective.seeds = 'fixed')")
    g_eff = float(cfg["objective"]["g_max_deg"]) if g_max == "auto" else (None if g_max is None else float(g_max))
    tag = "" if objs == DEFAULT_OBJECTIVES else "-obj" + hashlib.sha256(json.dumps(objs).encode()).hexdigest()[:8]
    name = study_name or f"{filter}-pareto-{optimizer}-{seed}{tag}"

    def build(planned: int) -> Any:
        return make_multi_optimizer(optimizer, budget=planned, seed=seed, g_max=g_eff, n_objectives=len(objs),
                                    **dict(optimizer_options or {}))

    if evaluator is None:
        evaluator = both_loops_evaluator(filter=filter, trajectories=trajectories, seeds=seeds, outages=outages,
                                         threads=threads, config=cfg)
    db_path = os.fspath(db)
    with StudyStore.create(db_path, 5) as store:
        stored = store.read_settings(name)
        planned = budget if stored is None else planned_budget(stored, default=budget)
        opt = build(planned)
        settings = _settings(opt, optimizer, cfg, evaluator, filter=filter, loop="open+closed", budget=budget,
                             planned=planned, seed=seed, trajectories=trajectories, outages=outages, seeds=seeds,
                             batch_size=batch_size)
        settings["objectives"] = list(objs)
        done = _open_study(store, name, settings, stored)
        if stored is not None:
            settings = _record_budget(store, name, stored, budget, planned)
        target = max(budget, len(done))
        if target > opt.budget:
            opt.extend_budget(target)
        _drive(opt, store, name, optimizer, seed, done, batch_size, target, evaluator, progress, objectives=objs)
    return Study(name=name, db=db_path, settings=settings, optimizer=opt, new_evaluations=max(0, budget - len(done)))
