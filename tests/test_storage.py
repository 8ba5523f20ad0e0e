"""The study database (nanoauv.storage): round trip, version row, refusals, and the migration of a
database written by the code before the version row (tests/data/legacy_study_v0.*)."""

from __future__ import annotations

import json
import math
import os
import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from nanoauv.montecarlo import paper_configs
from nanoauv.storage import SCHEMA_VERSION, SchemaVersionError, StorageError, StudyStore, read_evaluations
from nanoauv.study import Study

DATA = Path(__file__).resolve().parent / "data"


def _raw(db, sql):
    con = sqlite3.connect(db)
    try:
        return con.execute(sql).fetchall()
    finally:
        con.close()


def _write_example(db):
    with StudyStore.create(db) as store:
        store.write_settings("s", {"filter": "sins", "loop": "open", "optimizer": "bo", "g_max": 3.0, "dim": 5,
                                   "outages": ((120.0, 30.0),), "budget": np.int64(4)}, created="2020-01-01")
        store.write_settings("t", {"filter": "hmm", "loop": "closed", "optimizer": "pso", "g_max": None, "dim": 5})
        rows = [  # (study, x, J, g, crashed, reason)
            ("s", [0.1, 0.2, 0.3, 0.4, 0.5], 1.25, 2.0, False, None),
            ("t", [1.0, 0, 0, 0, 0], 2.5, math.nan, False, None),  # unconstrained: g not needed
            ("s", [-1.0, 0, 0, 0, 0], 0.75, 4.0, False, None),  # g > 3 deg: infeasible
            ("s", [2.0, 0, 0, 0, 0], 9.0, 1.0, True, "zigzag:timeout"),  # crashed: J and g stored NULL
        ]
        k = {"s": 0, "t": 0}
        for name, x, J, g, crashed, reason in rows:
            store.write_evaluation(name, k[name], np.array(x), J=J, g=g, crashed=crashed, crash_reason=reason,
                                   metrics={"n": np.int64(3), "ok": np.bool_(True), "v": np.float64(math.inf)},
                                   started="t0", finished="t1", optimizer="bo" if name == "s" else "pso", seed=7)
            k[name] += 1


def test_round_trip(tmp_path):
    db = tmp_path / "s.db"
    _write_example(db)
    assert _raw(db, "SELECT key, value FROM meta") == [("schema_version", str(SCHEMA_VERSION))]
    assert _raw(db, 'SELECT J, g, crashed FROM evaluations WHERE study_name = "s" AND "index" = 2') == [(None, None, 1)]
    with StudyStore.open(db) as store:
        assert store.schema_version == SCHEMA_VERSION
        assert store.study_names() == ["s", "t"]
        assert store.read_settings("s")["outages"] == [[120.0, 30.0]] and store.read_settings("s")["budget"] == 4
        assert store.read_settings("nope") is None
        assert store.count_evaluations("s") == 3 and store.count_evaluations("t") == 1
        rows = store.read_study("s", 5)
        ev = store.read_evaluations()
        one = store.read_evaluations("s")
    assert [r.index for r in rows] == [0, 1, 2]
    np.testing.assert_array_equal(rows[0].x, [0.1, 0.2, 0.3, 0.4, 0.5])
    assert rows[0].J == 1.25 and rows[0].g == 2.0 and not rows[0].crashed
    assert math.isnan(rows[2].J) and math.isnan(rows[2].g) and rows[2].crashed
    assert rows[2].crash_reason == "zigzag:timeout" and rows[0].crash_reason is None
    assert rows[0].metrics == {"n": 3, "ok": True, "v": None} and rows[0].started == "t0"

    # written order across studies; the study's settings joined in
    assert ev["study_name"].tolist() == ["s", "t", "s", "s"] and ev["index"].tolist() == [0, 0, 1, 2]
    assert ev["feasible"].tolist() == [True, True, False, False]
    assert ev["filter"].tolist() == ["sins", "hmm", "sins", "sins"] and ev["loop"].iloc[1] == "closed"
    assert ev["g_max"].iloc[0] == 3.0 and math.isnan(ev["g_max"].iloc[1])
    assert ev["optimizer"].tolist() == ["bo", "pso", "bo", "bo"] and (ev["seed"] == 7).all()
    assert ev["crashed"].dtype == bool and ev["J"].dtype == float and ev["index"].dtype == np.int64
    assert list(ev.columns[:7]) == ["study_name", "index", "a1", "a2", "a3", "a4", "a5"]
    assert one["study_name"].unique().tolist() == ["s"] and one["index"].tolist() == [0, 1, 2]
    pd.testing.assert_frame_equal(read_evaluations(db, "s"), one)


def test_all_crashed_study_reads_as_floats(tmp_path):
    db = tmp_path / "c.db"
    with StudyStore.create(db) as store:
        store.write_settings("c", {"filter": "sins", "loop": "open", "g_max": 3.0, "dim": 5})
        store.write_evaluation("c", 0, [0.0] * 5, J=math.nan, g=math.nan, crashed=True, crash_reason=None,
                               metrics={}, started="", finished="", optimizer="bo", seed=0)
    ev = read_evaluations(db)
    assert ev["J"].dtype == float and ev["g"].dtype == float and not ev["feasible"].any()


def test_duplicate_evaluation_is_refused_and_rolled_back(tmp_path):
    db = tmp_path / "d.db"
    _write_example(db)
    with StudyStore.open(db) as store, pytest.raises(StorageError, match="exists already"):
        store.write_evaluation("s", 0, [0.0] * 5, J=1.0, g=1.0, crashed=False, crash_reason=None, metrics={},
                               started="", finished="", optimizer="bo", seed=0)
    assert read_evaluations(db)["J"].iloc[0] == 1.25


@pytest.mark.parametrize("value", ["2", "soon"])
def test_unknown_version_is_refused(tmp_path, value):
    db = tmp_path / "v.db"
    _write_example(db)
    con = sqlite3.connect(db)
    con.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'", (value,))
    con.commit()
    con.close()
    for opener in (StudyStore.open, StudyStore.create, read_evaluations):
        with pytest.raises(SchemaVersionError, match=f"schema_version '{value}'.*up to schema version 1"):
            opener(db)


def test_not_a_study_database(tmp_path):
    with pytest.raises(FileNotFoundError):
        StudyStore.open(tmp_path / "missing.db")
    db = tmp_path / "foreign.db"
    con = sqlite3.connect(db)  # an `evaluations` table of another program
    pd.DataFrame({"filter": ["sins"], "loop": ["open"], "J": [1.0]}).to_sql("evaluations", con, index=False)
    con.close()
    for opener in (StudyStore.open, StudyStore.create):
        with pytest.raises(ValueError, match="not a nanoauv study database"):
            opener(db)


def _legacy_copy(tmp_path):
    db = tmp_path / "legacy.db"
    shutil.copyfile(DATA / "legacy_study_v0.db", db)
    return db, json.loads((DATA / "legacy_study_v0.json").read_text())


def _same(a, b):
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def test_migrates_a_legacy_database_and_reads_it_identically(tmp_path):
    db, ref = _legacy_copy(tmp_path)
    assert "meta" not in {r[0] for r in _raw(db, "SELECT name FROM sqlite_master")}
    with StudyStore.open(db) as store:
        assert store.schema_version == SCHEMA_VERSION
        assert store.study_names() == [s["study_name"] for s in ref["studies"]]
    assert _raw(db, "SELECT key, value FROM meta") == [("schema_version", "1")]
    # Not a byte of the stored rows changed.
    con = sqlite3.connect(db)
    con.row_factory = sqlite3.Row
    raw = [dict(r) for r in con.execute("SELECT * FROM evaluations ORDER BY rowid")]
    studies = [dict(r) for r in con.execute("SELECT * FROM studies ORDER BY rowid")]
    con.close()
    assert raw == ref["evaluations"] and studies == ref["studies"]
    # Every evaluation reads back as the old code read it.
    ev = read_evaluations(db)
    assert len(ev) == len(ref["evaluations"])
    for i, e in enumerate(ref["evaluations"]):
        row = ev.iloc[i]
        assert (row["study_name"], row["index"], row["optimizer"], row["seed"]) == (
            e["study_name"], e["index"], e["optimizer"], e["seed"])
        for c in ("a1", "a2", "a3", "a4", "a5", "J", "g"):
            want = math.nan if e[c] is None else e[c]
            assert _same(float(row[c]), want), (i, c)
        assert bool(row["crashed"]) == bool(e["crashed"]) and row["crash_reason"] == e["crash_reason"]
        assert row["metrics"] == json.loads(e["metrics"])
    assert ev["feasible"].tolist() == ref["read_evaluations_feasible"]
    for name, hist in ref["history"].items():
        h = Study.load(db, name).history
        assert sorted(h.columns) == sorted(hist)  # (the JSON fixture sorts its keys)
        for c, values in hist.items():
            got = h[c].tolist()
            want = [math.nan if v is None and c in ("J", "g", "best_so_far") else v for v in values]
            assert all(_same(a, b) for a, b in zip(got, want)) and len(got) == len(want), (name, c)
    cfgs = paper_configs(db, warn=False, allow_missing=True)
    assert set(cfgs) == set(ref["paper_configs"])
    for k, v in ref["paper_configs"].items():
        assert cfgs[k]["params"] == v["params"] and cfgs[k]["tuned_for"] == v["tuned_for"]
        assert _same(cfgs[k]["J"], v["J"])
    # A second open finds the version row and changes nothing.
    with StudyStore.open(db) as store:
        assert store.schema_version == 1
    assert _raw(db, "SELECT COUNT(*) FROM meta") == [(1,)]


#: The BO's model settings before issue 16 (a study stored then resumes with them given)
BO_BEFORE_16 = {"prior_mean": "mean", "lengthscale_prior": "none", "initial_design": "sobol", "y_transform": "none"}


def test_a_legacy_study_resumes_after_migration(tmp_path):
    """run_study on a migrated legacy file: nothing recomputed, the stored rows replayed."""
    from nanoauv.study import run_study

    db, ref = _legacy_copy(tmp_path)

    def never(x):
        raise AssertionError("a stored evaluation was recomputed")

    # a BO study stored before issue 16's BO defaults: refused under them, naming the settings
    with pytest.raises(ValueError, match="optimizer_config.initial_design='sobol', not 'scrambled-sobol'"):
        run_study(optimizer="bo", filter="sins", loop="open", budget=3, seed=0, trajectories=["lawnmower"],
                  db=db, progress=False, evaluator=never, study_name="bo-sins-open-seed0")
    study = run_study(optimizer="bo", filter="sins", loop="open", budget=3, seed=0, trajectories=["lawnmower"],
                      db=db, progress=False, evaluator=never, study_name="bo-sins-open-seed0",
                      optimizer_options=BO_BEFORE_16)
    assert study.n_evaluations == 3
    assert study.history["J"].tolist()[:2] == [e["J"] for e in ref["evaluations"][:2]]
    # Its settings predate the planned budget (their budget is the planned one): it extends too.
    before = _raw(db, 'SELECT * FROM evaluations WHERE study_name = "bo-sins-open-seed0" ORDER BY "index"')
    longer = run_study(optimizer="bo", filter="sins", loop="open", budget=4, seed=0, trajectories=["lawnmower"],
                       db=db, progress=False, study_name="bo-sins-open-seed0", optimizer_options=BO_BEFORE_16)
    assert longer.new_evaluations == 1 and longer.settings["planned_budget"] == 3
    after = _raw(db, 'SELECT * FROM evaluations WHERE study_name = "bo-sins-open-seed0" ORDER BY "index"')
    assert len(after) == 4 and after[:3] == before


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes read-only files")
def test_read_only_legacy_database_is_read_as_is(tmp_path):
    db, ref = _legacy_copy(tmp_path)
    db.chmod(0o444)
    try:
        with StudyStore.open(db) as store:
            assert store.schema_version == 0
            assert len(store.read_evaluations()) == len(ref["evaluations"])
    finally:
        db.chmod(0o644)


def test_concurrent_writers_in_threads_lose_nothing(tmp_path):
    """Studies run at once (nanoauv.study_pool): one connection per thread, all created on a new
    file at the same moment, each committing its evaluations one by one while the others write
    and read; every row arrives, in its study's order."""
    import threading

    db = tmp_path / "new" / "study.db"
    n_threads, n_rows = 6, 40
    start = threading.Barrier(n_threads)
    errors = []

    def study(k):
        try:
            start.wait()
            with StudyStore.create(db) as store:
                name = f"s{k}"
                store.write_settings(name, {"filter": "sins", "loop": "open", "g_max": None, "dim": 5})
                for i in range(n_rows):
                    store.write_evaluation(name, i, np.full(5, k + i / 100), J=float(k * 1000 + i), g=0.5,
                                           crashed=False, crash_reason=None, metrics={"i": i}, started="t0",
                                           finished="t1", optimizer="random", seed=k)
                    assert store.count_evaluations(name) == i + 1  # committed the moment it is written
                    store.read_evaluations()  # a reader beside the other writers
        except BaseException as e:  # noqa: BLE001 (reported below)
            errors.append(e)

    threads = [threading.Thread(target=study, args=(k,)) for k in range(n_threads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    ev = read_evaluations(db)
    assert len(ev) == n_threads * n_rows
    for k in range(n_threads):
        s = ev[ev["study_name"] == f"s{k}"]
        assert s["index"].tolist() == list(range(n_rows))
        assert s["J"].tolist() == [float(k * 1000 + i) for i in range(n_rows)]
        assert np.array_equal(s["a1"].to_numpy(), k + np.arange(n_rows) / 100)
    assert _raw(db, "PRAGMA journal_mode")[0][0] == "wal"
