"""``nanoauv.pareto``: run (or resume) a Pareto study of one filter and write its front, its
evaluations and the Pareto figure (the paper's outlook; ``docs/models.md`` §7.6).

The study itself is :func:`nanoauv.pareto_study.run_pareto_study`; the front and the figure are
:func:`nanoauv.pareto_analysis.pareto_front` and :func:`nanoauv.plots_pareto.plot_pareto`. The
figure marks the nominal vector (a = 0) and, when a study database with the single-objective
BO studies of the filter is given (``tuned``, e.g. the main job's ``studies.db``), their best
open-loop and closed-loop vectors, each evaluated in both loops like every point of the study.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .pareto_study import DEFAULT_OBJECTIVES, both_loops_evaluator, parse_objectives, run_pareto_study
from .study import Study

__all__ = ["ParetoResult", "pareto", "pareto_marks", "single_objective_optima"]

#: The labels of the marked vectors of the Pareto figure.
NOMINAL = "nominal"
OL_OPTIMAL = "OL-optimal (single-objective BO)"
CL_OPTIMAL = "CL-optimal (single-objective BO)"


@dataclass
class ParetoResult:
    """What :func:`pareto` returns.

    Attributes
    ----------
    study : Study
        The stored Pareto study.
    evaluations : pandas.DataFrame
        Every evaluation (:meth:`Study.trials_dataframe`: ``a1..a5``, ``crashed``, every metric of
        both loops as ``open:<metric>`` / ``closed:<metric>``).
    front : pandas.DataFrame
        Its non-dominated evaluations, sorted by the first objective.
    marks : pandas.DataFrame
        The marked vectors (``label``, ``a1..a5`` and the same metric columns).
    files : list of Path
        What was written (empty without ``out``).
    """

    study: Study
    evaluations: pd.DataFrame
    front: pd.DataFrame
    marks: pd.DataFrame
    files: list[Path] = field(default_factory=list)


def single_objective_optima(db: str | os.PathLike[str], filter: str) -> dict[str, np.ndarray]:
    """The best open-loop and closed-loop vectors of a filter's single-objective BO studies in ``db``.

    Parameters
    ----------
    db : str or path
        A study database (e.g. the main job's).
    filter : str
        The filter.

    Returns
    -------
    dict
        :data:`OL_OPTIMAL` and/or :data:`CL_OPTIMAL` -> the best feasible vector over the BO studies of
        that loop (absent when the database has none).

    Raises
    ------
    ValueError
        ``db`` is not a study database.
    """
    from .storage import StudyStore

    out: dict[str, np.ndarray] = {}
    with StudyStore.open(db) as store:
        studies = [(n, st) for n, st, _ in store.studies()]
        ev = store.read_evaluations()
    for label, loop in ((OL_OPTIMAL, "open"), (CL_OPTIMAL, "closed")):
        names = [n for n, st in studies if st.get("filter") == filter and st.get("loop") == loop
                 and st.get("optimizer") == "bo" and not st.get("objectives") and st.get("criterion", "rms") == "rms"
                 and "log" not in st]
        rows = ev[ev["study_name"].isin(names) & ev["feasible"].astype(bool)]
        if len(rows):
            best = rows.loc[rows["J"].astype(float).idxmin()]
            out[label] = best[[f"a{k}" for k in range(1, 6)]].to_numpy(dtype=float)
    return out


def pareto_marks(filter: str, *, tuned: str | os.PathLike[str] | None = None,
                 trajectories: Sequence[str] | None = None, seeds: Sequence[int] | None = None, outages: Any = None,
                 threads: int | None = None, config: Any = None) -> pd.DataFrame:
    """The vectors a Pareto figure marks, each evaluated in both loops: the nominal one (a = 0)
    and, if ``tuned`` holds them, the single-objective optima (:func:`single_objective_optima`).

    Parameters
    ----------
    filter : str
        The filter.
    tuned : str or path, optional
        A study database with the filter's single-objective BO studies (a missing file is an
        error; None: nominal only).
    trajectories, seeds, outages, threads, config
        As in :func:`nanoauv.objective`; use those of the Pareto study.

    Returns
    -------
    pandas.DataFrame
        ``label``, ``a1..a5`` and the columns of :func:`nanoauv.pareto_study.both_loops_evaluator`.

    Raises
    ------
    ValueError
        ``tuned`` is not a study database.
    """
    from .tables import with_units

    vectors = {NOMINAL: np.zeros(5)}
    if tuned is not None:
        if not Path(tuned).exists():
            raise ValueError(f"tuned: no study database at {os.fspath(tuned)}")
        vectors.update(single_objective_optima(tuned, filter))
    evaluate = both_loops_evaluator(filter=filter, trajectories=trajectories, seeds=seeds, outages=outages,
                                    threads=threads, config=config)
    labels = list(vectors)
    X = np.array([vectors[k] for k in labels])
    marks = evaluate(X)
    marks.insert(0, "label", labels)
    for k in range(5):
        marks.insert(1 + k, f"a{k + 1}", X[:, k])
    return with_units(marks)


def pareto(filter: str, *, db: str | os.PathLike[str], budget: int = 100, out: str | os.PathLike[str] | None = None,
           optimizer: str = "mobo", objectives: Sequence[str] = DEFAULT_OBJECTIVES, seed: int = 0,
           tuned: str | os.PathLike[str] | None = None, trajectories: Sequence[str] | None = None,
           seeds: Sequence[int] | None = None, outages: Any = None, threads: int | None = None, config: Any = None,
           batch_size: int = 1, progress: bool = True, formats: Sequence[str] = ("png", "pdf"),
           study_name: str | None = None, optimizer_options: dict[str, Any] | None = None) -> ParetoResult:
    """Run or resume the Pareto study of one filter; with ``out``, write its front and figure.

    Parameters
    ----------
    filter : {"sins", "hmm", "mains"}
        The filter to tune.
    db : str or path
        The study database (created if missing); a rerun resumes the study.
    budget : int, default 100
        Evaluations (each runs the vector in both loops on every mission).
    out : str or path, optional
        Write ``front.csv`` (the non-dominated evaluations: a1..a5 and every metric, unit in the
        header), ``evaluations.csv`` (all of them), ``marks.csv`` and the figure ``pareto.<format>``.
    optimizer : {"mobo", "nsga2"}, default "mobo"
        The multi-objective optimiser.
    objectives : sequence of str, default ``("open:rms_position_error_m", "closed:max_tracking_error_m")``
        What is minimised (:func:`nanoauv.pareto_study.parse_objectives`); the figure shows the
        first two.
    seed : int, default 0
        Optimiser seed.
    tuned : str or path, optional
        A database with the filter's single-objective BO studies (the main job's); default ``db``
        itself. Their best OL and CL vectors are marked.
    trajectories, seeds, outages, threads, config
        As in :func:`nanoauv.objective`.
    batch_size, progress, formats, study_name, optimizer_options
        As in :func:`nanoauv.pareto_study.run_pareto_study`; figure formats.

    Returns
    -------
    ParetoResult

    Raises
    ------
    ValueError
        A bad option (named), or resuming a stored study under other settings.

    Examples
    --------
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> r = pareto("hmm", db=os.path.join(d, "p.db"), budget=3, trajectories=["zigzag"], progress=False)
    >>> len(r.evaluations), list(r.marks["label"])
    (3, ['nominal'])
    """
    from .pareto_analysis import pareto_front
    from .tables import write_table

    objs = parse_objectives(objectives)
    if tuned is not None and not Path(tuned).exists():  # before any work
        raise ValueError(f"tuned: no study database at {os.fspath(tuned)}")
    study = run_pareto_study(filter=filter, db=db, optimizer=optimizer, objectives=objs, budget=budget, seed=seed,
                             study_name=study_name, trajectories=trajectories, seeds=seeds, outages=outages,
                             threads=threads, config=config, batch_size=batch_size, progress=progress,
                             optimizer_options=optimizer_options)
    evaluations = study.trials_dataframe()
    front = pareto_front(evaluations, objs)
    marks = pareto_marks(filter, tuned=db if tuned is None else tuned, trajectories=trajectories, seeds=seeds,
                         outages=outages, threads=threads, config=config)
    files: list[Path] = []
    if out is not None:
        from .plots_pareto import plot_pareto

        d = Path(out)
        d.mkdir(parents=True, exist_ok=True)
        for name, table in (("front", front), ("evaluations", evaluations), ("marks", marks)):
            files.append(write_table(table, d / f"{name}.csv"))
        fig = plot_pareto(evaluations, front, d / "pareto", objectives=objs[:2], formats=formats, filter=filter,
                          marks={str(r["label"]): r for _, r in marks.iterrows()})
        import matplotlib.pyplot as plt

        plt.close(fig)
        files.extend(d / f"pareto.{f}" for f in formats)
    return ParetoResult(study=study, evaluations=evaluations, front=front, marks=marks, files=files)
