"""Executors: in-process and Dask give the same runs, in job order, as the plain core call."""

import time

import numpy as np
import pandas as pd
import pytest

import nanoauv
from nanoauv.executors import DaskExecutor, InProcessExecutor, get_executor, merge_results

distributed = pytest.importorskip("distributed")

PARAMS = np.array([[0.0, 0.0, 0.0, 0.0, 0.0], [0.5, -0.5, 0.0, 0.3, -0.2]])
KW = dict(filter="sins", loop="open", trajectories=("lawnmower",), seeds=[0, 7])


@pytest.fixture(scope="module")
def dask_ex():
    # Worker processes on the loopback interface (each imports nanoauv and calls the core itself).
    with DaskExecutor(n_workers=2, processes=True, chunk_size=1) as ex:
        yield ex


@pytest.fixture(scope="module")
def reference():
    return nanoauv.evaluate(PARAMS, **KW)


def test_inprocess_matches_plain_call(reference):
    with InProcessExecutor(threads=1) as ex:
        df = nanoauv.evaluate(PARAMS, executor=ex, **KW)
    pd.testing.assert_frame_equal(df, reference)
    assert len(df) == 2 * 1 * 2


def test_dask_evaluate_identical(dask_ex, reference):
    df = nanoauv.evaluate(PARAMS, executor=dask_ex, **KW)
    pd.testing.assert_frame_equal(df, reference)
    # The jobs really differ (so a mix-up of the job order would be seen).
    assert reference["rms_position_error_m"].nunique() == len(reference)


def test_dask_objective_and_chunking(dask_ex):
    ref = nanoauv.objective(PARAMS[1], filter="sins", loop="closed", trajectories=("spiral",))
    with DaskExecutor(n_workers=1, processes=False) as ex:  # threads in this process, default chunking
        got = nanoauv.objective(PARAMS[1], filter="sins", loop="closed", trajectories=("spiral",), executor=ex)
    pd.testing.assert_frame_equal(got, ref)


def test_dask_study_identical(dask_ex, tmp_path):
    study = pytest.importorskip("nanoauv.study")

    traj = ["lawnmower"]
    seeds = None  # the objective default, as every study uses
    kw = dict(optimizer="bo", filter="sins", loop="open", budget=3, seed=0, trajectories=traj, seeds=seeds,
              outages=list(nanoauv.DEFAULT_OUTAGES), batch_size=1, progress=False)
    a = study.run_study(db=str(tmp_path / "a.db"), **kw)  # the study's own in-process evaluator
    b = study.run_study(db=str(tmp_path / "b.db"), executor=dask_ex, **kw)
    ha, hb = a.history, b.history
    assert len(ha) == len(hb) == 3
    for col in ("J", "g", "a1", "a2", "a3", "a4", "a5"):
        np.testing.assert_array_equal(ha[col].to_numpy(float), hb[col].to_numpy(float))
    assert len(ha[["a1", "a2", "a3", "a4", "a5"]].drop_duplicates()) == 3  # distinct proposals


def test_dask_overhead_is_reported(dask_ex, capsys):
    """Wall time of one small batch in-process vs on the cluster (printed; not a pass criterion
    beyond the cluster not being pathologically slow)."""
    kw = dict(filter="sins", loop="open", trajectories=("lawnmower",), seeds=[3])
    t0 = time.perf_counter()
    a = nanoauv.evaluate(PARAMS, **kw)
    t_local = time.perf_counter() - t0
    t0 = time.perf_counter()
    b = nanoauv.evaluate(PARAMS, executor=dask_ex, **kw)
    t_dask = time.perf_counter() - t0
    pd.testing.assert_frame_equal(a, b)
    with capsys.disabled():
        print(f"\n[dask overhead] 2 runs: in-process {t_local:.3f} s, dask {t_dask:.3f} s, "
              f"difference {t_dask - t_local:+.3f} s")
    assert t_dask < 10 * t_local + 5.0


def test_merge_results_order_and_errors():
    p1 = {"x": np.array([1.0, 2.0]), "crash_reason": [None, "a"]}
    p2 = {"x": np.array([3.0]), "crash_reason": ["b"]}
    m = merge_results([p1, p2])
    np.testing.assert_array_equal(m["x"], [1.0, 2.0, 3.0])
    assert m["crash_reason"] == [None, "a", "b"]
    with pytest.raises(ValueError):
        merge_results([])


def test_get_executor_and_bad_arguments():
    ex = get_executor("inprocess", workers=2)
    assert isinstance(ex, InProcessExecutor) and ex.threads == 2
    assert isinstance(get_executor(None), InProcessExecutor)
    with pytest.raises(ValueError, match="executor"):
        get_executor("spark")
    with pytest.raises(ValueError, match="scheduler"):
        get_executor("inprocess", scheduler="tcp://127.0.0.1:1")
    with pytest.raises(ValueError, match="threads"):
        InProcessExecutor(threads=0)
    with pytest.raises(ValueError, match="chunk_size"):
        DaskExecutor(n_workers=1, chunk_size=0)


def test_dask_executor_joins_a_running_scheduler(dask_ex, reference):
    """scheduler= connects to a running cluster (after checking that a Dask scheduler answers)."""
    address = dask_ex.client.scheduler.address
    with DaskExecutor(scheduler=address, chunk_size=1) as ex:
        assert ex._cluster is None
        df = nanoauv.evaluate(PARAMS, executor=ex, **KW)
    pd.testing.assert_frame_equal(df, reference)
