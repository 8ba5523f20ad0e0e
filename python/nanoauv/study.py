"""Resumable tuning studies persisted in SQLite.

:func:`run_study` drives an ask/tell optimiser (:mod:`nanoauv.tuning`) against
the simulator's objective and writes every evaluation to a SQLite database
the moment it completes (WAL mode, one transaction per evaluation). Running
it again with the same database and study name resumes: the stored
evaluations are told, in order, to a freshly constructed optimiser with the
same settings and seed (never recomputed), so that the resumed study
proposes exactly the points the uninterrupted one would have proposed.

Resume with batches: the stored evaluations are replayed with the same
sequence of batch sizes as the original run. Complete batches are told
directly; a batch that was interrupted part-way is asked again (the
optimisers are deterministic given seed and history, so it yields the same
points), its stored members are told from the database and only the missing
ones are evaluated. A mismatch between a re-asked point and the stored one
raises ``RuntimeError``.

Identity: a study is what was optimised (:func:`study_identity`): filter, loop, profile, the
full configuration (stored, with its SHA-256), the objective's seed reading and ``g_max``, the
optimiser and its settings (bounds, batch size), the seed, trajectories, simulation seeds and
outages. Resuming with any of them different raises ``ValueError`` naming the differing fields
(``study 'x' ... was made with different settings: loop='open', not 'closed'``).

Budget: not part of the identity. A larger budget continues the study; a budget no larger than
the stored evaluations finds it done (the stored study is returned, nothing is evaluated). The
optimiser is always constructed with the study's *planned* budget, the budget of its first run
(settings ``planned_budget``), so the stored evaluations replay exactly, and then continues past
it with :meth:`~nanoauv.tuning.Optimizer.extend_budget`, which re-plans nothing: BO keeps its
initial design of ``min(2 d + 1, planned)`` points, PSO its ``ceil(planned / n_particles)``
iterations and so holds the end value of its inertia schedule. Extending is therefore
deterministic and path-independent: 3 -> 5 -> 6 gives the rows 3 -> 6 gives, and the first 3
rows are untouched. For BO and random search a study whose planned budget was at least the
initial design (11 in 5-D) extends into exactly the study the larger budget would have run
from the start; PSO's schedule stays the planned one. ``settings["budget"]`` records the largest
budget asked for.

The database schema (tables ``studies`` and ``evaluations``, its version row and migration) is
documented and owned by :mod:`nanoauv.storage`; this module only reads and writes through
:class:`~nanoauv.storage.StudyStore`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from .storage import Evaluation, StudyStore, jsonable, utc_now
from .study_identity import NOT_IDENTITY, identity_differences, study_identity  # noqa: F401  (re-exported)
from .tuning import OPTIMIZERS, Best, Optimizer, make_optimizer
from .tuning.base import param_names

REQUIRED_COLUMNS = ("J", "g", "crashed", "crash_reason")
_LOOPS = {
    "open": "open", "ol": "open", "open_loop": "open", "open-loop": "open",
    "closed": "closed", "cl": "closed", "closed_loop": "closed", "closed-loop": "closed",
}

#: ``evaluate(x)`` or, with a true ``wants_indices`` attribute, ``evaluate(x, indices)``.
Evaluator = Callable[..., pd.DataFrame]


def normalise_loop(loop: str) -> str:
    try:
        return _LOOPS[str(loop).lower()]
    except KeyError:
        raise ValueError(f"loop must be 'open' or 'closed', got {loop!r}") from None


# ---------------------------------------------------------------------- Study
@dataclass
class Study:
    """A tuning study stored in a SQLite database (:mod:`nanoauv.storage`).

    Returned by :func:`run_study`, or opened with :meth:`Study.load`.

    Attributes
    ----------
    name : str
        The study's name in the database.
    db : str
        Path of the database file.
    settings : dict
        What the study optimised (filter, loop, optimiser and its settings, budget, seeds,
        outages, the configuration's digest, ...), as stored.
    optimizer : Optimizer or None
        The optimiser after the run (None for a loaded study).
    """

    name: str
    db: str
    settings: dict[str, Any]
    optimizer: Optimizer | None = field(default=None, repr=False)
    #: evaluations the :func:`run_study` call that returned this study computed (0: it was done)
    new_evaluations: int = 0

    @classmethod
    def load(cls, db: str | os.PathLike[str], study_name: str) -> Study:
        """Open a stored study (read-only use: history, best).

        Parameters
        ----------
        db : str or path
            The study database.
        study_name : str
            The study's name (see ``nanoauv studies list``).

        Returns
        -------
        Study

        Raises
        ------
        ValueError
            No study of that name in ``db``.
        """
        with StudyStore.open(db) as store:
            settings = store.read_settings(study_name)
        if settings is None:
            raise ValueError(f"study_name {study_name!r} not found in {os.fspath(db)}")
        return cls(name=study_name, db=os.fspath(db), settings=settings)

    @property
    def dim(self) -> int:
        """Dimension of the tuning vector (5)."""
        return int(self.settings["dim"])

    @property
    def g_max(self) -> float | None:
        """The constraint bound g_max of the study, deg (None: unconstrained)."""
        return self.settings.get("g_max")

    @property
    def history(self) -> pd.DataFrame:
        """Every evaluation in order, one row each.

        Returns
        -------
        pandas.DataFrame
            Units in ``df.attrs["units"]``: ``index`` (evaluation number, from 0), ``a1`` … ``a5``
            (log10 covariance multipliers), ``J`` (m), ``g`` (deg), ``crashed``, ``crash_reason``,
            ``feasible`` (not crashed and g <= g_max), ``best_so_far`` (m, the best feasible J up to
            this evaluation), ``metrics`` (dict of the objective's further columns), ``started``
            and ``finished`` (UTC ISO 8601 times).
        """
        with StudyStore.open(self.db) as store:
            ev = store.read_evaluations(self.name)
        names = param_names(self.dim)
        df = ev[["index", *names, "J", "g", "crashed", "crash_reason", "feasible"]].copy()
        cost = np.where(df["feasible"].to_numpy(), df["J"].to_numpy(dtype=float), np.inf)
        bsf = np.minimum.accumulate(cost) if len(cost) else cost
        df["best_so_far"] = np.where(np.isfinite(bsf), bsf, np.nan)
        for c in ("metrics", "started", "finished"):
            df[c] = ev[c]
        from ._api import with_units

        return with_units(df, {"index": "1", "best_so_far": "m", "feasible": "-", "metrics": "-", "started": "-",
                               "finished": "-"})

    @property
    def best(self) -> Best | None:
        """The best feasible, non-crashed evaluation: ``x`` (a1..a5), ``J`` (m), ``g`` (deg),
        ``index`` (None if there is none)."""
        h = self.history
        h = h[h["feasible"]]
        if h.empty:
            return None
        r = h.loc[h["J"].idxmin()]
        names = param_names(self.dim)
        return Best(x=r[names].to_numpy(dtype=float), J=float(r["J"]), g=float(r["g"]), index=int(r["index"]))

    @property
    def n_evaluations(self) -> int:
        """Number of stored evaluations."""
        with StudyStore.open(self.db) as store:
            return store.count_evaluations(self.name)

    def trials_dataframe(self) -> pd.DataFrame:
        """One flat row per evaluation, with units in the column names (like optuna's
        ``Study.trials_dataframe``): ``index, a1..a5, J_m, g_deg, crashed, crash_reason, feasible,
        best_so_far_m``, every metric of the evaluator as its own column (e.g.
        ``J_uncensored_m``, ``zigzag_rms_position_error_m``), ``started, finished`` (UTC
        timestamps) and ``duration_s``; ``df.attrs["units"]`` maps each column to its unit.
        See :func:`nanoauv.studies.trials_frame`."""
        from .studies import trials_frame

        return trials_frame(self.db, self.name)


# ---------------------------------------------------------------------- evaluator
def default_evaluator(
    *,
    filter: str,
    loop: str,
    trajectories: Sequence[str] | None,
    seeds: Sequence[int] | None,
    outages: Any,
    threads: int | None,
    config: Any = None,
    fresh_seed_base: int | None = None,
    executor: Any = None,
    criterion: str = "rms",
) -> Evaluator:
    """Evaluator calling ``nanoauv.objective`` (imported lazily); None-valued options are omitted.

    With ``fresh_seed_base`` (the ``objective.seeds = "fresh"`` reading) the evaluator takes the
    evaluation indices too (``evaluate(x, indices)``) and simulates evaluation ``k`` with seed
    :func:`fresh_seed` ``(fresh_seed_base, k)``.
    """
    kwargs: dict[str, Any] = {"filter": filter, "loop": loop}
    if criterion != "rms":
        kwargs["criterion"] = criterion
    for key, val in (("trajectories", trajectories), ("seeds", seeds), ("outages", outages), ("threads", threads),
                     ("config", config), ("executor", executor)):
        if val is not None:
            kwargs[key] = list(val) if isinstance(val, tuple) else val

    if fresh_seed_base is not None:
        def evaluate_fresh(x: np.ndarray, indices: Sequence[int]) -> pd.DataFrame:
            import nanoauv

            x = np.asarray(x, dtype=float)
            parts = [nanoauv.objective(x[i], seeds=[fresh_seed(fresh_seed_base, k)], **kwargs)
                     for i, k in enumerate(indices)]
            return pd.concat(parts, ignore_index=True).assign(param_index=range(len(parts)))

        evaluate_fresh.__qualname__ = "nanoauv.objective[fresh seeds]"
        evaluate_fresh.wants_indices = True  # type: ignore[attr-defined]
        return evaluate_fresh

    def evaluate(x: np.ndarray) -> pd.DataFrame:
        import nanoauv

        return nanoauv.objective(np.asarray(x, dtype=float), **kwargs)

    evaluate.__qualname__ = "nanoauv.objective"
    return evaluate


def fresh_seed(base: int, index: int) -> int:
    """The simulation seed of evaluation ``index`` of a study with seed ``base`` under the
    ``objective.seeds = "fresh"`` reading (a counter-based draw in [2**32, 2**33), disjoint from
    the small seeds of the fixed reading and of the Monte Carlo validation)."""
    return 2**32 + int(np.random.SeedSequence([int(base), int(index)]).generate_state(1, dtype=np.uint32)[0])


def _check_result(df: Any, n: int) -> pd.DataFrame:
    if not isinstance(df, pd.DataFrame):
        raise TypeError(f"evaluator must return a pandas DataFrame, got {type(df).__name__}")
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"evaluator result lacks column(s) {missing}; required: {list(REQUIRED_COLUMNS)}")
    if len(df) != n:
        raise ValueError(f"evaluator returned {len(df)} rows for {n} parameter vectors")
    return df.reset_index(drop=True)


def _float_or_nan(v: Any) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return float("nan")
    return f


# ---------------------------------------------------------------------- run_study
def run_study(
    *,
    optimizer: str | Optimizer = "bo",
    filter: str,
    loop: str,
    budget: int = 225,
    seed: int = 0,
    trajectories: Sequence[str] | None = None,
    outages: Any = None,
    db: str | os.PathLike[str],
    batch_size: int = 1,
    progress: bool = True,
    evaluator: Evaluator | None = None,
    study_name: str | None = None,
    g_max: float | None | str = "auto",
    seeds: Sequence[int] | None = None,
    threads: int | None = None,
    optimizer_options: dict[str, Any] | None = None,
    config: Any = None,
    executor: Any = None,
    criterion: str = "rms",
    log: Any = None,
    monitor: Any = None,
) -> Study:
    """Run, resume or extend a tuning study; every evaluation is stored in ``db`` as it completes
    (rerun after a kill, it continues where it stopped, proposing the points of an uninterrupted run).

    Running it again with the same ``db`` and study name resumes the study; any difference in what
    is optimised raises ``ValueError`` naming the fields (module docstring, "Identity"). The budget
    is not part of the identity.

    Parameters
    ----------
    optimizer : {"bo", "pso", "random"} or Optimizer, default "bo"
        Bayesian optimisation, particle swarm, random search, or a fresh
        :class:`~nanoauv.tuning.Optimizer` (no tells yet; its seed must equal ``seed``, its budget
        ``budget`` for a new study and the study's planned budget, ``settings["planned_budget"]``,
        when resuming).
    filter : {"sins", "hmm", "mains"}
        The filter to tune (one of :data:`nanoauv.FILTERS`; checked before the database is opened).
    loop : {"open", "closed"}
        ``"open"``: J = RMS position-estimation error (m), g <= g_max; ``"closed"``: J = tracking
        error (m).
    budget, seed : int, default 225 and 0
        Evaluations the study should hold (>= 1) and optimiser seed (>= 0). More than the study
        holds: it continues (a new study, or an extended one: the module docstring says how
        extending stays deterministic); no more: it is done, and the stored study is returned
        without a new evaluation.
    trajectories : sequence of str, optional
        Missions of each evaluation (default: all three).
    outages : sequence of (start_s, duration_s), optional
        USBL outage windows of every run, s (default: one 30 s outage at 120 s).
    db : str or path
        The SQLite study database (created if missing).
    batch_size, progress : int and bool, default 1 and True
        Points proposed and evaluated together (>= 1); show a progress bar.
    study_name : str, optional
        Name in the database; default :func:`default_study_name`,
        ``{filter}-{loop}-{optimizer}-{seed}`` (e.g. ``sins-open-bo-0``). A file holding the study
        under its old default name (``bo-sins-open-seed0``) resumes that study.
    threads : int, optional
        Threads of the default evaluator (default: all cores).
    criterion : {"rms", "nis"}, default "rms"
        What J measures: the paper's error against the truth, or the NIS consistency of Chen et
        al. (2018), which needs no ground truth (:func:`nanoauv.nis_criterion`; g is then
        reported but not constrained unless ``g_max`` is given). Part of the study's identity.
    log : str or path, optional
        Tune on a logged run instead of the simulator (a ROS 2 bag or a directory of tables,
        :func:`nanoauv.replay`; :mod:`nanoauv.log_tuning`): each evaluation replays the log.
        The log's SHA-256 is part of the study's identity; ``trajectories``, ``seeds`` and
        ``outages`` do not apply.
    g_max : float, None or "auto", default "auto"
        The constraint bound on g, deg. ``"auto"``: the config's ``objective.g_max_deg`` (3 deg,
        the paper's) for the open loop, None (unconstrained) for the closed loop.
    config : Config or dict, optional
        The simulation configuration (a :class:`nanoauv.Config`, a dict of overrides of the
        paper profile, or None = the paper profile). It is part of the study's identity (its
        SHA-256 is stored): resuming under another configuration is refused. Its ``tuner``
        section gives the optimiser defaults (``bo_acquisition``) and its ``objective`` section
        the constraint bound and the seed reading: with ``objective.seeds = "fresh"`` every
        evaluation ``k`` simulates with its own seed ``fresh_seed(seed, k)`` (a noisy objective;
        still reproducible and resumable).
    executor : optional
        Run the default evaluator's simulations on this executor (:mod:`nanoauv.executors`);
        results do not depend on it.
    seeds : sequence of int, optional
        Simulation seeds passed to the objective, applied to every trajectory (each
        (trajectory, seed) pair has independent random streams). Default None: the objective's
        default (seed 0), so every study, whatever its optimiser seed, tunes the same objective
        function, as in the paper (common random numbers across evaluations and runs).
    evaluator : callable, optional
        ``evaluator(x: (n, d) ndarray) -> DataFrame`` with at least the columns
        J, g, crashed, crash_reason (one row per point, same order); every
        further column is stored in the ``metrics`` JSON column. Default:
        ``nanoauv.objective(x, filter=, loop=, trajectories=, seeds=, outages=, threads=)``.
    optimizer_options : dict, optional
        Extra constructor arguments for a string ``optimizer`` (e.g. ``{"n_particles": 10}``).
    monitor : object, optional
        For a study run beside others (:func:`nanoauv.study_pool.run_studies`): instead of its
        own bar the study reports to ``monitor.study_bar(name, initial, total)`` (a tqdm-like
        object: ``update``, ``set_postfix``, ``close``), and calls ``monitor.check(name)`` before
        every ask, which raises to stop the study (the evaluations stored so far stay stored).

    Returns
    -------
    Study
        The study: ``history`` (one row per evaluation, units in ``attrs["units"]``), ``best``,
        ``trials_dataframe()``, with the optimiser told every stored evaluation and
        ``new_evaluations`` = how many this call computed.

    Raises
    ------
    ValueError
        A bad option, or resuming a stored study under other settings (named in the message).

    Examples
    --------
    >>> import tempfile, os
    >>> db = os.path.join(tempfile.mkdtemp(), "s.db")
    >>> s = run_study(optimizer="random", filter="sins", loop="open", budget=2, db=db,
    ...               trajectories=["zigzag"], progress=False)
    >>> len(s.history), s.history.attrs["units"]["J"]
    (2, 'm')
    """
    from ._api import CRITERIA, FILTERS, _choice
    from .config import as_config
    from .tuning.base import validate_seed

    _choice("filter", filter, FILTERS)
    cfg = as_config(config)
    budget = _positive_int("budget", budget)
    seed = validate_seed(seed)
    batch_size = _positive_int("batch_size", batch_size)
    loop_n = normalise_loop(loop)
    if study_name is not None and (not isinstance(study_name, str) or not study_name.strip()):
        raise ValueError(f"study_name must be a non-empty string (or None for the default name), got {study_name!r}")
    _choice("criterion", criterion, CRITERIA)
    if log is not None and (trajectories is not None or seeds is not None or outages is not None):
        raise ValueError("trajectories, seeds and outages do not apply to a study on a log")
    if g_max == "auto":
        constrained = loop_n == "open" and criterion == "rms"
        g_eff = float(cfg["objective"]["g_max_deg"]) if constrained else None
    else:
        g_eff = None if g_max is None else float(g_max)

    def build(planned: int) -> tuple[Optimizer, str]:
        return _make_optimizer(optimizer, cfg, budget=planned, seed=seed, g_max=g_max, g_eff=g_eff,
                               optimizer_options=optimizer_options)

    opt, opt_name = build(budget)
    log_id = None
    if log is not None:
        from .log_tuning import log_digest

        if not isinstance(log, (str, os.PathLike)):
            raise ValueError("log must be the path of a ROS 2 bag or of a directory of tables for a study")
        log_id = {"path": os.fspath(log), "sha256": log_digest(log)}
    name = study_name or (default_study_name(filter=filter, loop=loop_n, optimizer=opt_name, seed=seed)
                          + ("" if criterion == "rms" else f"-{criterion}")
                          + ("" if log_id is None else f"-log{log_id['sha256'][:8]}"))
    fresh = cfg["objective"]["seeds"] == "fresh"
    if fresh and seeds is not None:
        raise ValueError("seeds must be None when the config's objective.seeds is 'fresh' (every evaluation "
                         "draws its own seed)")
    if evaluator is None and log is not None:
        from .log_tuning import replay_evaluator

        evaluator = replay_evaluator(log=log, filter=filter, criterion=criterion, config=cfg)
    elif evaluator is None:
        evaluator = default_evaluator(
            filter=filter, loop=loop_n, trajectories=trajectories, seeds=seeds, outages=outages, threads=threads,
            config=cfg, fresh_seed_base=seed if fresh else None, executor=executor, criterion=criterion,
        )
    elif executor is not None:
        raise ValueError("executor only applies to the default evaluator")

    db_path = os.fspath(db)
    with StudyStore.create(db_path, opt.dim) as store:
        stored = store.read_settings(name)
        if stored is None and study_name is None:  # a study `nanoauv tune` named before the one scheme
            legacy = f"{opt_name}-{filter}-{loop_n}-seed{seed}"
            stored = store.read_settings(legacy)
            name = name if stored is None else legacy
        planned = budget if stored is None else planned_budget(stored, default=budget)
        if planned != opt.budget:
            if isinstance(optimizer, Optimizer) and stored is None:
                raise ValueError(f"budget={budget} differs from the optimizer's budget={opt.budget}")
            if isinstance(optimizer, Optimizer):
                raise ValueError(
                    f"the optimizer's budget={opt.budget} differs from study {name!r}'s planned budget={planned}: "
                    f"construct it with budget={planned} (run_study(budget=...) then extends the study)")
            opt, _ = build(planned)  # the study's optimiser is the one of its first run (see extend_budget)
        settings = _settings(opt, opt_name, cfg, evaluator, filter=filter, loop=loop_n, budget=budget, planned=planned,
                             seed=seed, trajectories=trajectories, outages=outages, seeds=seeds,
                             batch_size=batch_size)
        # a study's criterion and log are identity; an rms study on the simulator stores neither
        # (its settings are those of every earlier study)
        if criterion != "rms":
            settings["criterion"] = criterion
        if log_id is not None:
            settings["log"] = log_id
        done = _open_study(store, name, settings, stored)
        if stored is not None:
            settings = _record_budget(store, name, stored, budget, planned)
        target = max(budget, len(done))  # a budget <= the stored evaluations: the study is done
        if target > opt.budget:
            opt.extend_budget(target)
        _drive(opt, store, name, opt_name, seed, done, batch_size, target, evaluator, progress, monitor=monitor)
    return Study(name=name, db=db_path, settings=settings, optimizer=opt,
                 new_evaluations=max(0, budget - len(done)))


def _settings(opt: Optimizer, opt_name: str, cfg: Any, evaluator: Evaluator, *, filter: str, loop: str,
              budget: int, planned: int, seed: int, trajectories: Any, outages: Any, seeds: Any,
              batch_size: int) -> dict[str, Any]:
    """The settings a new study stores (``studies.settings``, see :mod:`nanoauv.storage`)."""
    return jsonable({
        "optimizer": opt_name,
        "optimizer_config": opt.config(),
        "filter": filter,
        "loop": loop,
        "budget": budget,
        "planned_budget": planned,
        "seed": seed,
        "trajectories": trajectories,
        "outages": outages,
        "seeds": seeds,
        "batch_size": batch_size,
        "g_max": opt.g_max,
        "dim": opt.dim,
        "evaluator": getattr(evaluator, "__qualname__", repr(evaluator)),
        "config_sha256": cfg.digest(),
        "profile": cfg.base_profile,
        "objective_seeds": cfg["objective"]["seeds"],
        "config": cfg.to_dict(),
    })


def _record_budget(store: StudyStore, name: str, stored: dict[str, Any], budget: int, planned: int) -> dict[str, Any]:
    """A resumed study's settings: a larger budget than recorded (or a study from before the planned
    budget) is written back; the planned budget never changes."""
    recorded = int(stored.get("budget") or 0)
    if budget <= recorded and "planned_budget" in stored:
        return stored
    settings = {**stored, "budget": max(budget, recorded), "planned_budget": planned}
    store.update_settings(name, settings)
    return settings


def default_study_name(*, filter: str, loop: str, optimizer: str, seed: int) -> str:
    """The default study name, ``{filter}-{loop}-{optimizer}-{seed}`` (e.g. ``sins-open-bo-0``): the
    scheme of the main job's studies (:mod:`nanoauv.pipeline`) and of ``nanoauv tune``."""
    return f"{filter}-{normalise_loop(loop)}-{optimizer}-{int(seed)}"


def planned_budget(settings: Mapping[str, Any], default: int | None = None) -> int:
    """The budget a stored study's optimiser was constructed with (its first run's budget).

    Studies written before budgets could be extended record only ``budget``, which then is the
    planned one; ``default`` when neither is recorded.
    """
    for key in ("planned_budget", "budget"):
        v = settings.get(key)
        if v is not None:
            return int(v)
    if default is None:
        raise ValueError("the study's settings record no budget")
    return int(default)


def _positive_int(name: str, value: Any) -> int:
    from .tuning.base import validate_positive_int

    v = validate_positive_int(name, value)
    assert v is not None
    return v


def _make_optimizer(optimizer: str | Optimizer, cfg: Any, *, budget: int, seed: int, g_max: Any,
                    g_eff: float | None, optimizer_options: dict[str, Any] | None) -> tuple[Optimizer, str]:
    """The study's optimiser and its name: a checked fresh instance, or one made from the config's defaults."""
    if isinstance(optimizer, Optimizer):
        opt = optimizer
        if opt.n_told or opt.n_pending:
            raise ValueError("optimizer must be freshly constructed (no asks or tells) for run_study")
        if opt.seed != seed:
            raise ValueError(f"seed={seed} differs from the optimizer's seed={opt.seed}")
        if g_max != "auto" and opt.g_max != g_eff:
            raise ValueError(f"g_max={g_eff} differs from the optimizer's g_max={opt.g_max}")
        if optimizer_options:
            raise ValueError("optimizer_options only apply to a string optimizer")
        return opt, opt.name
    if optimizer not in OPTIMIZERS:
        raise ValueError(f"optimizer must be one of {sorted(OPTIMIZERS)} or an Optimizer, got {optimizer!r}")
    opt_name = str(optimizer)
    options = dict(optimizer_options or {})
    if opt_name == "bo":
        for key in ("acquisition", "prior_mean", "lengthscale_prior", "initial_design", "y_transform"):
            options.setdefault(key, cfg["tuner"][f"bo_{key}"])
    elif opt_name == "pso" and "options" not in options:  # options= is the legacy constant-w form
        from .tuning.pso import pso_options

        options = {**pso_options(cfg["tuner"]["pso"]), **options}
    return make_optimizer(opt_name, budget=budget, seed=seed, g_max=g_eff, **options), opt_name


def _open_study(store: StudyStore, name: str, settings: dict[str, Any],
                stored: dict[str, Any] | None) -> list[Evaluation]:
    """Register the study, or check that the stored one optimised the same thing; its stored evaluations."""
    if stored is None:
        store.write_settings(name, settings)
    else:
        diffs = identity_differences(stored, settings)
        if diffs:
            raise ValueError(
                f"study {name!r} in {store.path} was made with different settings: {'; '.join(diffs)} "
                "(resume it with its own settings, or use another study_name or db)")
    done = store.read_study(name, int(settings["dim"]))
    if [r.index for r in done] != list(range(len(done))):
        raise ValueError(f"study {name!r}: stored evaluation indices are not contiguous")
    return done


def _tell_rows(opt: Optimizer, rows: list[Evaluation], objectives: Sequence[str] | None = None) -> None:
    X = np.array([r.x for r in rows])
    if objectives:  # a multi-objective study: the objectives are stored metrics
        F = [[_float_or_nan(r.metrics.get(o)) for o in objectives] for r in rows]
        opt.tell(X, F, [r.g for r in rows], [r.crashed for r in rows])
    else:
        opt.tell(X, [r.J for r in rows], [r.g for r in rows], [r.crashed for r in rows])


def _drive(opt: Optimizer, store: StudyStore, name: str, opt_name: str, seed: int, done: list[Evaluation],
           batch_size: int, budget: int, evaluator: Evaluator, progress: bool,
           objectives: Sequence[str] | None = None, monitor: Any = None) -> None:
    """Ask, evaluate, store and tell until ``budget`` evaluations are stored, replaying ``done``
    first. With ``objectives`` (a multi-objective optimiser) the optimiser is told the evaluator's
    columns of those names (stored in the metrics) instead of J. With ``monitor`` (see
    :func:`run_study`) the progress goes to its bar and ``monitor.check`` may stop the study."""
    from tqdm.auto import tqdm

    pos = 0
    if monitor is None:
        bar = tqdm(total=budget, initial=len(done), desc=name, disable=not progress, unit="eval")
    else:
        bar = monitor.study_bar(name, len(done), budget)
    try:
        while opt.n_told < budget:
            if monitor is not None:
                monitor.check(name)
            n_ask = min(batch_size, opt.available, budget - opt.n_told)
            if n_ask < 1:
                raise RuntimeError(f"{type(opt).__name__} cannot propose points (told={opt.n_told})")
            if pos + n_ask <= len(done):
                _tell_rows(opt, done[pos : pos + n_ask], objectives)  # replay a complete batch
                pos += n_ask
                continue
            X = opt.ask(n_ask)
            k = len(done) - pos  # stored members of an interrupted batch
            if k > 0:
                stored = np.array([r.x for r in done[pos:]])
                if not np.allclose(X[:k], stored, rtol=0.0, atol=1e-9):
                    raise RuntimeError(
                        f"resuming study {name!r}: the optimiser re-proposed different points than stored "
                        "(non-deterministic optimiser or changed code)"
                    )
                _tell_rows(opt, done[pos:], objectives)
                pos = len(done)
            Xn = X[k:]
            started = utc_now()
            if getattr(evaluator, "wants_indices", False):
                res = _check_result(evaluator(Xn, list(range(opt.n_told, opt.n_told + len(Xn)))), len(Xn))
            else:
                res = _check_result(evaluator(Xn), len(Xn))
            finished = utc_now()
            extra = [c for c in res.columns if c not in REQUIRED_COLUMNS]
            for i in range(len(Xn)):
                rec = res.iloc[i]
                J, g = _float_or_nan(rec["J"]), _float_or_nan(rec["g"])
                crashed = bool(rec["crashed"]) or not math.isfinite(J)
                if opt.g_max is not None and not math.isfinite(g):
                    crashed = True
                reason = rec["crash_reason"]
                reason = None if reason is None or (isinstance(reason, float) and math.isnan(reason)) else str(reason)
                store.write_evaluation(name, opt.n_told, Xn[i], J=J, g=g, crashed=crashed, crash_reason=reason,
                                       metrics={c: rec[c] for c in extra}, started=started, finished=finished,
                                       optimizer=opt_name, seed=seed)
                if objectives:
                    opt.tell(Xn[i], [_float_or_nan(rec[o]) for o in objectives], g, crashed)
                else:
                    opt.tell(Xn[i], J, g, crashed)
                    best = opt.best
                    if best is not None:
                        bar.set_postfix(best=f"{best.J:.4g}", refresh=False)
                bar.update(1)
    finally:
        bar.close()
