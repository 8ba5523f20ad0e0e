"""Study management (nanoauv.studies, `nanoauv studies ...`), the flat trials table, the optuna export and
two `nanoauv tune` processes sharing one database file. Real studies of the real simulator."""

from __future__ import annotations

import importlib.util
import json
import os
import sqlite3
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from nanoauv import Study, run_study, studies
from nanoauv.storage import StudyStore

HAS_PYARROW = importlib.util.find_spec("pyarrow") is not None


def cli(*args, timeout=300):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.run([sys.executable, "-m", "nanoauv.cli", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=timeout)


def tune_args(db, *extra):
    return ("tune", "--filter", "sins", "--loop", "open", "--optimizer", "random", "--trajectories", "zigzag",
            "--db", db, "--no-progress", *extra)


@pytest.fixture(scope="module")
def db(tmp_path_factory, study_db):
    """Two real studies (SINS open loop with BO, closed loop with random search; zig-zag) and a written one
    with a crash and an infeasible evaluation whose J beats every feasible one."""
    path = tmp_path_factory.mktemp("studies") / "s.db"
    kw = {"filter": "sins", "trajectories": ["zigzag"], "outages": [(60.0, 30.0)], "db": str(path),
          "progress": False, "threads": 1}
    run_study(optimizer="bo", loop="open", budget=5, seed=0, **kw)
    run_study(optimizer="random", loop="closed", budget=3, seed=1, **kw)
    rows = [dict(filter="hmm", loop="open", study_name="written", a1=0.5, a2=0, a3=0, a4=0, a5=0, J=2.0, g=1.0,
                 crashed=False),
            dict(filter="hmm", loop="open", study_name="written", a1=1, a2=0, a3=0, a4=0, a5=0, J=np.nan, g=np.nan,
                 crashed=True),
            dict(filter="hmm", loop="open", study_name="written", a1=2, a2=0, a3=0, a4=0, a5=0, J=1.0, g=4.0,
                 crashed=False),
            dict(filter="hmm", loop="open", study_name="written", a1=3, a2=0, a3=0, a4=0, a5=0, J=1.5, g=2.0,
                 crashed=False)]
    with StudyStore.create(path) as store:  # the written study's evaluations follow the real ones
        assert store.study_names() == ["sins-open-bo-0", "sins-closed-random-1"]
    study_db(path, rows)
    return path


@pytest.fixture(scope="module")
def study_db():
    from conftest import write_study_db

    return write_study_db


def test_trials_dataframe_is_flat_with_units(db):
    study = Study.load(db, "sins-open-bo-0")
    df = study.trials_dataframe()
    h = study.history
    assert len(df) == 5 and df["index"].tolist() == list(range(5))
    assert list(df.columns[:12]) == ["index", "a1", "a2", "a3", "a4", "a5", "J_m", "g_deg", "crashed", "crash_reason",
                                     "feasible", "best_so_far_m"]
    for c in ("J_uncensored_m", "g_uncensored_deg", "goals_reached", "runs", "zigzag_rms_position_error_m",
              "zigzag_max_tracking_error_m", "zigzag_rms_euler_error_deg", "zigzag_goal_reached", "started",
              "finished", "duration_s"):
        assert c in df.columns, c
    assert not any(isinstance(v, (dict, list)) for c in df.columns for v in df[c])  # flat: no dict column
    assert "metrics" not in df.columns and "param_index" not in df.columns
    np.testing.assert_array_equal(df["J_m"].to_numpy(float), h["J"].to_numpy(float))
    np.testing.assert_array_equal(df["best_so_far_m"].to_numpy(float), h["best_so_far"].to_numpy(float))
    ok = ~df["crashed"]
    np.testing.assert_allclose(df.loc[ok, "J_m"], df.loc[ok, "zigzag_rms_position_error_m"], rtol=1e-12)
    assert (df["duration_s"] > 0).all() and str(df["started"].dt.tz) == "UTC"
    units = df.attrs["units"]
    assert units["J_m"] == "m" and units["g_deg"] == "deg" and units["duration_s"] == "s"
    assert units["a1"] == "log10 multiplier" and set(units) == set(df.columns)
    every = studies.trials_frame(db)  # every study, labelled
    assert list(every.columns[:6]) == ["study_name", "optimizer", "filter", "loop", "seed", "index"]
    assert every["study_name"].tolist() == ["sins-open-bo-0"] * 5 + ["sins-closed-random-1"] * 3 + ["written"] * 4


def test_list_show_and_delete(db, tmp_path):
    lst = studies.list_studies(db)
    assert lst["study_name"].tolist() == ["sins-open-bo-0", "sins-closed-random-1", "written"]
    assert lst["n_evaluations"].tolist() == [5, 3, 4] and lst["budget"].tolist()[:2] == [5, 3]
    best = Study.load(db, "sins-open-bo-0").best
    row = lst.iloc[0]
    assert row["best_J_m"] == best.J and row["best_index"] == best.index and row["optimizer"] == "bo"
    w = lst.iloc[2]
    assert w["n_crashed"] == 1 and w["n_feasible"] == 2 and w["best_J_m"] == 1.5  # g = 4 > 3 deg is infeasible

    info = studies.study_info(db, "sins-closed-random-1")
    assert info["settings"]["loop"] == "closed" and "config" not in info["settings"]
    assert info["config_overrides"] == {} and info["n_evaluations"] == 3
    r = cli("studies", "show", "sins-open-bo-0", "--db", db)
    assert r.returncode == 0, r.stderr
    shown = json.loads(r.stdout)
    assert shown["best"]["J_m"] == best.J and shown["best"]["index"] == best.index
    assert shown["best"]["a1"] == best.x[0] and shown["settings"]["planned_budget"] == 5
    r = cli("studies", "list", "--db", db)
    assert r.returncode == 0 and r.stdout.count("\n") == 4 and "sins-closed-random-1" in r.stdout

    copy = tmp_path / "copy.db"
    with sqlite3.connect(db) as src, sqlite3.connect(copy) as dst:
        src.backup(dst)
    r = cli("studies", "delete", "sins-open-bo", "--db", copy)  # not the exact name: refused, nothing removed
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "did you mean 'sins-open-bo-0'" in r.stderr
    r = cli("studies", "delete", "sins-open-bo-0", "--db", copy)
    assert r.returncode == 0 and "5 evaluation(s)" in r.stdout
    assert studies.list_studies(copy)["study_name"].tolist() == ["sins-closed-random-1", "written"]
    with sqlite3.connect(copy) as con:
        assert con.execute("SELECT COUNT(*) FROM evaluations WHERE study_name = 'sins-open-bo-0'").fetchone() == (0,)
        assert con.execute("SELECT COUNT(*) FROM evaluations").fetchone() == (7,)
    with pytest.raises(ValueError, match="no study 'sins-open-bo-0' in .*its studies: sins-closed-random-1, written"):
        studies.delete_study(copy, "sins-open-bo-0")
    # the deleted study can be run again from scratch
    again = run_study(optimizer="bo", filter="sins", loop="open", budget=1, seed=0, trajectories=["zigzag"],
                      outages=[(60.0, 30.0)], db=str(copy), progress=False)
    assert again.new_evaluations == 1


def test_export_csv_and_parquet(db, tmp_path):
    r = cli("studies", "export", "sins-open-bo-0", "--db", db, "--out", tmp_path / "one.csv")
    assert r.returncode == 0, r.stderr
    one = pd.read_csv(tmp_path / "one.csv")
    ref = studies.trials_frame(db, "sins-open-bo-0")
    assert one.columns.tolist() == ref.columns.tolist() and len(one) == 5
    np.testing.assert_allclose(one["J_m"], ref["J_m"], rtol=1e-15)
    r = cli("studies", "export", "--all", "--db", db, "--out", tmp_path / "all.csv")
    assert r.returncode == 0, r.stderr
    every = pd.read_csv(tmp_path / "all.csv")
    assert every.groupby("study_name", sort=False).size().to_dict() == {"sins-open-bo-0": 5,
                                                                        "sins-closed-random-1": 3, "written": 4}
    for bad, msg in ((("x", "--all", "--out", tmp_path / "a.csv"), "give one study NAME or --all"),
                     (("written",), "give --out"),
                     (("written", "--out", tmp_path / "a.xlsx"), "must end in .csv or .parquet"),
                     (("written", "--out", tmp_path / "no" / "a.csv"), "does not exist"),
                     (("nope", "--out", tmp_path / "a.csv"), "no study 'nope'")):
        r = cli("studies", "export", *bad, "--db", db)
        assert r.returncode == 2 and msg in r.stderr and r.stderr.count("\n") == 1, (bad, r.stderr)
    r = cli("studies", "export", "written", "--db", db, "--out", tmp_path / "w.parquet")
    if not HAS_PYARROW:
        assert r.returncode == 1 and "pip install 'nanoauv[parquet]'" in r.stderr and "Traceback" not in r.stderr
        return
    assert r.returncode == 0, r.stderr
    back = pd.read_parquet(tmp_path / "w.parquet")
    ref = studies.trials_frame(db, "written")
    assert back.columns.tolist() == ref.columns.tolist()
    np.testing.assert_array_equal(back["J_m"].to_numpy(float), ref["J_m"].to_numpy(float))
    assert back["crashed"].tolist() == [False, True, False, False]


@pytest.mark.parametrize("kind", ["sqlite", "journal"])
def test_export_to_optuna_loads_with_optuna(db, tmp_path, kind):
    """Each evaluation a trial (params a1..a5, value J, FAIL for crashes, the g constraint), read back
    with optuna.load_study: trial count and best value are the study's."""
    optuna = pytest.importorskip("optuna")
    if kind == "sqlite":  # through the CLI, as a user would
        pytest.importorskip("sqlalchemy")
        storage = f"sqlite:///{tmp_path / 'optuna.db'}"
        r = cli("studies", "export", "--all", "--db", db, "--optuna", storage)
        assert r.returncode == 0, r.stderr
        assert "exported 3 study(ies)" in r.stdout
        r = cli("studies", "export", "written", "--db", db, "--optuna", storage)  # already there: refused
        assert r.returncode == 2 and "already has the study(ies) 'written'" in r.stderr

        def load(name):
            return optuna.load_study(study_name=name, storage=storage)
    else:
        from optuna.storages import JournalStorage
        from optuna.storages.journal import JournalFileBackend

        log = str(tmp_path / "optuna.log")
        assert studies.export_optuna(db, JournalStorage(JournalFileBackend(log))) == [
            "sins-open-bo-0", "sins-closed-random-1", "written"]

        def load(name):
            return optuna.load_study(study_name=name, storage=JournalStorage(JournalFileBackend(log)))

    for name in ("sins-open-bo-0", "sins-closed-random-1"):
        ours, theirs = Study.load(db, name), load(name)
        h = ours.history
        assert len(theirs.trials) == len(h)
        assert theirs.best_value == ours.best.J
        assert theirs.best_trial.user_attrs["index"] == ours.best.index
        assert theirs.best_trial.params == {f"a{k + 1}": float(ours.best.x[k]) for k in range(5)}
        states = [t.state.name for t in theirs.trials]
        assert states == ["FAIL" if c else "COMPLETE" for c in h["crashed"]]
        assert theirs.user_attrs["loop"] == ours.settings["loop"] and theirs.user_attrs["units"]["value"] == "m"
        t0 = theirs.trials[0]
        assert t0.user_attrs["g_deg"] == h["g"].iloc[0] or h["crashed"].iloc[0]
        assert "zigzag_rms_position_error_m" in t0.user_attrs and "metrics" not in t0.user_attrs
    written = load("written")
    assert [t.state.name for t in written.trials] == ["COMPLETE", "FAIL", "COMPLETE", "COMPLETE"]
    assert [t.value for t in written.trials] == [2.0, None, 1.0, 1.5]
    assert written.trials[2].system_attrs["constraints"] == [1.0]  # g - g_max = 4 - 3 deg: infeasible
    assert written.best_value == 1.5  # the best feasible, as our study's best


def test_two_tune_processes_share_one_database(tmp_path):
    """Two real `nanoauv tune` processes started together on one (new) file, different studies: both
    finish with all their rows (WAL mode, busy timeouts, one transaction per evaluation)."""
    db = tmp_path / "shared.db"
    procs = [subprocess.Popen([sys.executable, "-m", "nanoauv.cli", *map(str, tune_args(db, "--budget", "6",
                                                                                          "--seed", str(s)))],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for s in (1, 2)]
    outs = [p.communicate(timeout=600) for p in procs]
    for p, (out, err) in zip(procs, outs):
        assert p.returncode == 0, err
        assert json.loads(out)["new_evaluations"] == 6
    with sqlite3.connect(db) as con:
        counts = dict(con.execute("SELECT study_name, COUNT(*) FROM evaluations GROUP BY study_name").fetchall())
        assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert counts == {"sins-open-random-1": 6, "sins-open-random-2": 6}
    for name in counts:
        assert studies.trials_frame(db, name)["index"].tolist() == list(range(6))


def test_tune_extends_finishes_and_refuses_another_identity(tmp_path):
    db = tmp_path / "t.db"
    r = cli(*tune_args(db, "--budget", "2"))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["study"] == "sins-open-random-0" and out["new_evaluations"] == 2
    r = cli(*tune_args(db, "--budget", "3"))  # a larger budget continues the study
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["evaluations"] == 3 and json.loads(r.stdout)["new_evaluations"] == 1
    r = cli(*tune_args(db, "--budget", "2"))  # a smaller one: done, nothing evaluated
    assert r.returncode == 0 and json.loads(r.stdout)["new_evaluations"] == 0
    r = cli(*tune_args(db, "--budget", "3", "--study-name", "sins-open-random-0", "--trajectories", "spiral"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert "was made with different settings: trajectories=[\"zigzag\"], not [\"spiral\"]" in r.stderr
    assert studies.list_studies(db)["n_evaluations"].tolist() == [3]
