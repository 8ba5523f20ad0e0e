"""Studies run at once (nanoauv.study_pool): the same evaluations as one after another, the
registration order, the first error raised and the others stopped, resuming after it, and the
shared BLAS limit that keeps a Bayesian optimiser's proposals independent of its thread."""

from __future__ import annotations

import signal
import sqlite3
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pandas as pd
import pytest

from nanoauv.storage import StorageError, StudyStore, read_evaluations
from nanoauv.study import run_study
from nanoauv.study_pool import check_parallel_studies, run_studies, study_threads
from nanoauv.tuning import make_optimizer

COLS = ["index", "a1", "a2", "a3", "a4", "a5", "J", "g", "crashed", "crash_reason"]


def _objective(X):
    X = np.atleast_2d(X)
    J = np.sum((X - 0.3) ** 2, axis=1) + 0.1 * np.sin(3 * X).sum(axis=1)
    return J, np.abs(X[:, 0])


def _evaluator(delay_s=0.0, fail_after=None):
    calls = []

    def evaluate(X):
        calls.append(len(X))
        if fail_after is not None and len(calls) > fail_after:
            raise RuntimeError("the evaluator failed")
        time.sleep(delay_s)
        J, g = _objective(X)
        return pd.DataFrame({"J": J, "g": g, "crashed": False, "crash_reason": None})

    evaluate.calls = calls
    return evaluate


def _jobs(db, delay_s=0.0, budget=14):
    """Two BO studies (past their 11-point design) and two PSO studies of the synthetic objective."""
    return [dict(optimizer=opt, filter="sins", loop="open", budget=budget, seed=s, db=str(db), g_max=2.0,
                 study_name=f"{opt}-{s}", evaluator=_evaluator(delay_s)) for s in (0, 1) for opt in ("bo", "pso")]


def _tables(db):
    with StudyStore.open(db) as store:
        names = store.study_names()
    return names, {n: read_evaluations(db, n)[COLS] for n in names}


def _assert_same(db_a, db_b):
    names_a, a = _tables(db_a)
    names_b, b = _tables(db_b)
    assert names_a == names_b
    for n in names_a:
        pd.testing.assert_frame_equal(a[n], b[n], check_exact=True)


def test_parallel_studies_store_what_one_after_another_stores(tmp_path):
    timings = run_studies(_jobs(tmp_path / "seq.db"), parallel=1, progress=False)
    assert list(timings) == ["bo-0", "pso-0", "bo-1", "pso-1"]
    timings = run_studies(_jobs(tmp_path / "par.db", delay_s=0.01), parallel=3, progress=False)
    assert sorted(timings) == ["bo-0", "bo-1", "pso-0", "pso-1"]
    _assert_same(tmp_path / "seq.db", tmp_path / "par.db")  # registered in job order, bit for bit the same rows
    assert all(len(t) == 14 for t in _tables(tmp_path / "par.db")[1].values())


def test_the_first_error_is_raised_the_others_stop_and_a_rerun_resumes(tmp_path):
    run_studies(_jobs(tmp_path / "ref.db"), parallel=1, progress=False)
    db = tmp_path / "s.db"
    jobs = _jobs(db, delay_s=0.05)
    jobs[1]["evaluator"] = _evaluator(0.05, fail_after=3)  # pso-0 fails at its 4th evaluation
    with pytest.raises(RuntimeError, match="the evaluator failed"):
        run_studies(jobs, parallel=2, progress=False)
    names, tables = _tables(db)
    assert names == ["bo-0", "pso-0"]  # bo-1 and pso-1 were never started
    assert len(tables["pso-0"]) == 3 and len(tables["bo-0"]) < 14  # bo-0 stopped before its next ask
    # what was stored is the start of the uninterrupted studies; a rerun (bo-1 removed) completes them
    _, ref = _tables(tmp_path / "ref.db")
    for n in ("bo-0", "pso-0"):
        pd.testing.assert_frame_equal(tables[n], ref[n].iloc[: len(tables[n])], check_exact=True)
    run_studies(_jobs(db, delay_s=0.01), parallel=2, progress=False)
    _, tables = _tables(db)
    for n in ("bo-0", "pso-0", "bo-1", "pso-1"):
        pd.testing.assert_frame_equal(tables[n], ref[n], check_exact=True)


def test_errors_of_several_studies_raise_the_first_in_job_order(tmp_path):
    db = tmp_path / "s.db"
    for name in ("bo-0", "pso-0"):  # both stored with another seed: both refuse to resume
        run_study(optimizer=name[:-2], filter="sins", loop="open", budget=1, seed=7, db=str(db), study_name=name,
                  evaluator=_evaluator(), progress=False, g_max=2.0)
    with pytest.raises(ValueError, match=r"study 'bo-0' .* different settings: seed=7, not 0"):
        run_studies(_jobs(db, delay_s=0.05), parallel=2, progress=False)


SCRIPT = textwrap.dedent(
    """
    import signal, sys, time
    import pandas as pd
    from nanoauv.study_pool import run_studies
    signal.signal(signal.SIGINT, signal.default_int_handler)

    def evaluate(X):
        time.sleep(0.2)
        return pd.DataFrame({"J": (X ** 2).sum(axis=1), "g": 0.0, "crashed": False, "crash_reason": None})

    jobs = [dict(optimizer="random", filter="sins", loop="open", budget=200, seed=s, db=sys.argv[1],
                 study_name=f"r{s}", evaluator=evaluate) for s in range(4)]
    print("started", flush=True)
    t0 = time.perf_counter()
    try:
        run_studies(jobs, parallel=2, progress=False)
    except KeyboardInterrupt:
        print(f"interrupted after {time.perf_counter() - t0:.2f} s", flush=True)
        sys.exit(42)
    print("finished", flush=True)
    """
)


def test_ctrl_c_stops_every_study_and_a_rerun_resumes(tmp_path):
    db = tmp_path / "s.db"
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, str(db)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "started"
    # interrupt once both running studies have stored an evaluation (a fixed wait raced the
    # child's start-up on a loaded machine: no database yet, or one whose tables are not yet
    # written, which the store names "not a nanoauv study database")
    deadline = time.monotonic() + 60.0
    while True:
        try:
            names, tables = _tables(db)
            if len(names) == 2 and all(len(t) > 0 for t in tables.values()):
                break
        except (StorageError, sqlite3.OperationalError):  # (StorageNotFoundError is one)
            pass
        assert time.monotonic() < deadline and proc.poll() is None, "the studies never started"
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)  # the studies would take 80 s; the timeout only guards a hang
    assert proc.returncode == 42, (out, err)
    assert "interrupted" in out and "finished" not in out and "Traceback" not in err
    names, tables = _tables(db)
    assert names == ["r0", "r1"] and all(0 < len(t) < 200 for t in tables.values())
    assert all(t["index"].tolist() == list(range(len(t))) for t in tables.values())


def test_bo_proposes_the_same_points_in_a_worker_thread():
    """threadpoolctl lets one thread change OpenBLAS's process-wide limit; once the main thread
    has asked, a study asking in another thread used to run its GP algebra on every BLAS thread
    and propose other points."""

    def study(seed, out):
        opt = make_optimizer("bo", budget=13, seed=seed, g_max=2.0)
        while opt.n_told < 13:
            x = opt.ask(1)[0]
            J, g = _objective(x)
            opt.tell(x, float(J[0]), float(g[0]), False)
        out[seed] = opt.history[["a1", "a2", "a3", "a4", "a5"]].to_numpy()

    main, threaded = {}, {}
    study(0, main)
    t = threading.Thread(target=study, args=(0, threaded))
    t.start()
    t.join()
    assert np.array_equal(main[0], threaded[0])


def test_parallel_studies_and_threads_per_study():
    assert check_parallel_studies(3) == 3 and check_parallel_studies(None) >= 1
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(ValueError, match="parallel_studies must be an integer >= 1"):
            check_parallel_studies(bad)
    assert study_threads(None, 1) is None and study_threads(3, 1) == 3  # one at a time: as given
    assert study_threads(4, 2) == 2 and study_threads(3, 2) == 1 and study_threads(1, 4) == 1
    with pytest.raises(ValueError, match="needs its study_name"):
        run_studies([dict(optimizer="random", filter="sins", loop="open", db="x.db")], parallel=2)


def test_each_batch_takes_its_share_of_the_threads_among_the_running_studies(monkeypatch):
    import nanoauv._api as api
    from nanoauv.study_pool import _SharedThreads

    seen = []
    monkeypatch.setattr(api, "_run_jobs", lambda *a, **kw: seen.append(kw["threads"]) or {})
    shared = _SharedThreads(4)
    for delta in (2, -1, 2):  # two studies running, then the last one left, then three
        shared.started(delta)
        shared.run_jobs(np.zeros((1, 5)), [0], ["zigzag"], [0], threads=None)
    assert seen == [2, 4, 1]
