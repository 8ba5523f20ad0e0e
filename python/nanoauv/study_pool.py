"""Several tuning studies at once: :func:`run_studies`, the tuning step of
:func:`nanoauv.pipeline.run_compare`.

Why: a study alternates ask (the optimiser, Python, holding the GIL) and evaluate (the core, with
the GIL released: 3 missions on the core's threads) and tell. One study at a time leaves the
cores idle while the optimiser asks, and 3 missions on 2 threads keep 2 cores 75 % busy. With
``parallel`` studies on as many threads, each evaluating its missions on its share of the
core threads among the studies running at that moment (:func:`study_threads`: 1 each when
there are as many studies as cores, all of them for the last one left), one study's missions
run while another asks, and the cores are filled by studies rather than by missions.

Determinism: a study's evaluations depend only on its own settings, seed and history (its own
optimiser with its own random generators; every core job seeded by its (trajectory, seed)), not
on the other studies, the thread counts or the timing: the database holds the same evaluations,
bit for bit, as when the studies run one after another (``tests/test_pipeline.py``). The
process-wide state the studies share is guarded:

* BLAS threads: the optimisers limit them through :func:`nanoauv.tuning._blas.blas_limited`,
  which keeps the limit while any thread asks (``threadpoolctl`` alone would let one study
  undo another's limit).
* Registration order: study ``k`` registers in the database only after study ``k - 1`` has, so
  the file lists its studies in the order of ``jobs`` (as one after another does).
* Warning filters: ``warnings.catch_warnings``, with which the Bayesian optimiser silences the
  Gaussian-process fits, is not thread-safe (one thread's exit reinstates the filters while
  another fits), so while the studies run the warnings of those fits' modules (scikit-learn,
  scikit-optimize, SciPy's quasi-Monte Carlo) are ignored for every thread, and the filters are
  restored when the studies end.

Storage: every study opens its own connection (:class:`nanoauv.storage.StudyStore`) in its own
thread; the file is in WAL mode with a busy timeout, and every evaluation is committed in its own
transaction the moment it completes, so an interrupted run loses at most the evaluations in
flight and a rerun resumes every study.

Progress: one bar over the evaluations of all studies, naming the running ones and their best J.

Errors: when a study fails, the others stop before their next ask (an evaluation in flight
completes and is stored), the studies not started are not started, and the error of the
failed study (the first in ``jobs`` order if several failed) is raised as it is. Ctrl-C stops
them in the same way and raises ``KeyboardInterrupt``.
"""

from __future__ import annotations

import os
import threading
import time
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["StudyCancelled", "check_parallel_studies", "run_studies", "study_threads"]


#: The modules whose warnings the optimisers silence where they call them (the GP fits of
#: :class:`nanoauv.tuning.BayesianOptimizer`), ignored for every thread while studies run at once.
_QUIET_MODULES = r"(sklearn|skopt|scipy\.stats\._qmc)(\.|$)"


class StudyCancelled(RuntimeError):
    """A study stopped because another one failed or the run was interrupted (raised inside the
    study's thread; :func:`run_studies` raises the cause instead)."""


def _cores() -> int:
    return max(1, os.cpu_count() or 1)


def check_parallel_studies(value: Any) -> int:
    """The number of studies to run at once.

    Parameters
    ----------
    value : int or None
        Studies at once (>= 1; 1 = one after another), or None for the number of cores
        (``os.cpu_count()``).

    Returns
    -------
    int

    Raises
    ------
    ValueError
        Not None and not an integer >= 1.

    Examples
    --------
    >>> check_parallel_studies(1)
    1
    """
    if value is None:
        return _cores()
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"parallel_studies must be an integer >= 1 (or None for the number of cores), got {value!r}")
    return int(value)


def study_threads(threads: int | None, parallel: int) -> int | None:
    """The core threads of each study's evaluations while ``parallel`` studies run.

    Parameters
    ----------
    threads : int or None
        The simulation threads of the whole run (None: all cores).
    parallel : int
        Studies running.

    Returns
    -------
    int or None
        ``threads`` itself for one study at a time; else ``threads`` (or the number of cores)
        shared out, at least 1 each.

    Examples
    --------
    >>> study_threads(None, 1) is None, study_threads(4, 2), study_threads(1, 2)
    (True, 2, 1)
    """
    if parallel <= 1:
        return threads
    return max(1, (_cores() if threads is None else int(threads)) // parallel)


class _SharedThreads:
    """The executor (:mod:`nanoauv.executors`) of the studies run at once: each batch runs in
    this process on the share of ``total`` threads among the studies running when it starts
    (the result does not depend on it)."""

    def __init__(self, total: int | None) -> None:
        self._total, self._running, self._lock = total, 0, threading.Lock()

    def started(self, delta: int) -> None:
        with self._lock:
            self._running += delta

    def run_jobs(self, a: Any, job_p: Sequence[int], job_t: Sequence[str], job_s: Sequence[int], *,
                 progress: bool = False, **kw: Any) -> dict[str, Any]:
        from ._api import _run_jobs

        kw["threads"] = max(1, (self._total or _cores()) // max(1, self._running))
        return _run_jobs(np.ascontiguousarray(a, dtype=float), list(job_p), list(job_t), list(job_s),
                         progress=progress, executor=None, **kw)


class _Progress:
    """The one bar of all studies (thread-safe); ``stop`` tells every study to stop."""

    def __init__(self, jobs: Sequence[Mapping[str, Any]], parallel: int, enabled: bool) -> None:
        from tqdm.auto import tqdm

        self._lock = threading.Lock()
        self._n_studies = len(jobs)
        self._finished = 0
        self._running: dict[str, str] = {}
        # new evaluations to run: the budgets, less what each study holds once it opens
        self._bar = tqdm(total=sum(int(j.get("budget", 225)) for j in jobs), unit="eval", disable=not enabled,
                         desc=f"tuning ({len(jobs)} studies, {parallel} at a time)")
        self.stop = threading.Event()

    def _postfix(self) -> None:
        running = ", ".join(f"{n} {b}".rstrip() for n, b in self._running.items())
        self._bar.set_postfix_str(f"{self._finished}/{self._n_studies} done; {running}", refresh=False)

    def opened(self, name: str, initial: int, total: int, planned: int) -> None:
        with self._lock:
            self._running[name] = ""
            self._bar.total = max(0, self._bar.total + (total - initial) - planned)
            self._postfix()
            self._bar.refresh()

    def advanced(self, name: str, n: int) -> None:
        with self._lock:
            self._bar.update(n)

    def best(self, name: str, best: str) -> None:
        with self._lock:
            if name in self._running:
                self._running[name] = f"(best {best})"
                self._postfix()

    def closed(self, name: str) -> None:
        with self._lock:
            self._running.pop(name, None)
            self._postfix()
            self._bar.refresh()

    def completed(self) -> None:
        with self._lock:
            self._finished += 1
            self._postfix()
            self._bar.refresh()

    def close(self) -> None:
        self._bar.close()


class _StudyBar:
    """What one study's loop sees as its bar (``update``, ``set_postfix``, ``close``)."""

    def __init__(self, progress: _Progress, name: str) -> None:
        self._progress, self._name = progress, name

    def update(self, n: int = 1) -> None:
        self._progress.advanced(self._name, n)

    def set_postfix(self, best: str | None = None, refresh: bool = False, **_: Any) -> None:
        if best is not None:
            self._progress.best(self._name, best)

    def close(self) -> None:
        self._progress.closed(self._name)


class _Monitor:
    """The ``monitor`` of study ``k`` (:func:`nanoauv.run_study`)."""

    def __init__(self, progress: _Progress, k: int, registered: list[threading.Event], planned: int) -> None:
        self._progress, self._k, self._registered, self._planned = progress, k, registered, planned

    def study_bar(self, name: str, initial: int, total: int) -> _StudyBar:
        self._registered[self._k].set()  # the study is in the database: the next one may register
        self._progress.opened(name, initial, total, self._planned)
        return _StudyBar(self._progress, name)

    def check(self, name: str) -> None:
        if self._progress.stop.is_set():
            raise StudyCancelled(f"study {name!r} stopped")


def run_studies(jobs: Sequence[Mapping[str, Any]], *, parallel: int = 1, progress: bool = True,
                threads: int | None = None) -> dict[str, float]:
    """Run :func:`nanoauv.run_study` for every job, ``parallel`` at a time (module docstring).

    Parameters
    ----------
    jobs : sequence of dict
        Keyword arguments of :func:`nanoauv.run_study`, each with its ``study_name`` (``progress``,
        ``monitor`` and ``threads`` are set here). Started in this order (and registered in the
        database in it).
    parallel : int, default 1
        Studies at once (>= 1); 1 runs them one after another in this thread, each with its own
        progress bar.
    progress : bool, default True
        Show progress bars.
    threads : int, optional
        Simulation threads of the whole run (default: all cores): each study's in turn, or shared
        out among the studies running at once (a study of the default evaluator without an
        ``executor`` takes its share anew for every evaluation: the last one running takes all).

    Returns
    -------
    dict
        Wall time of each study, s, by study name (the studies overlap when ``parallel`` > 1).

    Raises
    ------
    ValueError
        A job without ``study_name``, or ``parallel`` < 1.
    Exception
        The error of the first study (in ``jobs`` order) that failed, as it is; the others
        stopped before their next ask.
    KeyboardInterrupt
        Interrupted (Ctrl-C); every study stopped before its next ask.

    Examples
    --------
    >>> import tempfile, os
    >>> db = os.path.join(tempfile.mkdtemp(), "s.db")
    >>> jobs = [dict(optimizer="random", filter="sins", loop="open", budget=1, seed=s, db=db,
    ...              trajectories=["zigzag"], study_name=f"r{s}") for s in (0, 1)]
    >>> sorted(run_studies(jobs, parallel=2, progress=False))
    ['r0', 'r1']
    """
    from .study import run_study

    todo: list[dict[str, Any]] = [dict(j) for j in jobs]
    parallel = check_parallel_studies(parallel)
    for j in todo:
        if not isinstance(j.get("study_name"), str):
            raise ValueError("every job of run_studies needs its study_name")
    timings: dict[str, float] = {}
    if parallel == 1 or len(todo) <= 1:
        for j in todo:
            t0 = time.perf_counter()
            run_study(**{**j, "progress": progress, "threads": threads})
            timings[j["study_name"]] = time.perf_counter() - t0
        return timings

    shared = _SharedThreads(threads)
    for j in todo:
        j["threads"] = study_threads(threads, parallel)  # for a job's own executor
        if all(j.get(k) is None for k in ("executor", "evaluator", "log")):
            j["executor"] = shared
    prog = _Progress(todo, parallel, progress)
    registered = [threading.Event() for _ in todo]
    errors: dict[int, BaseException] = {}
    lock = threading.Lock()
    queue = iter(range(len(todo)))

    def worker() -> None:
        while True:
            with lock:
                k = None if prog.stop.is_set() else next(queue, None)
            if k is None:
                return
            job = todo[k]
            monitor = _Monitor(prog, k, registered, int(job.get("budget", 225)))
            try:
                if k > 0:
                    registered[k - 1].wait()  # study k - 1 has started before this one, so it sets it
                t0 = time.perf_counter()
                shared.started(1)
                try:
                    run_study(**{**job, "progress": False, "monitor": monitor})
                finally:
                    shared.started(-1)
                timings[job["study_name"]] = time.perf_counter() - t0
                prog.completed()
            except BaseException as e:  # noqa: BLE001 (handed to the caller's thread)
                errors[k] = e
                prog.stop.set()
            finally:
                registered[k].set()

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", module=_QUIET_MODULES)
        pool = [threading.Thread(target=worker, name=f"nanoauv-study-{i}") for i in range(min(parallel, len(todo)))]
        try:
            for t in pool:
                t.start()
            for t in pool:
                while t.is_alive():
                    t.join(0.1)
        except BaseException:  # Ctrl-C: every study stops before its next ask
            prog.stop.set()
            for t in pool:
                if t.is_alive():
                    t.join()
            raise
        finally:
            prog.close()
    failed = [k for k in sorted(errors) if not isinstance(errors[k], StudyCancelled)]
    if failed:
        raise errors[failed[0]]
    return timings
