"""Tests of nanoauv.study: SQLite persistence and kill/resume determinism.

The evaluator is a parameter of every helper here (``evaluator=`` for
in-process runs, ``evaluator_spec="module:function"`` for the subprocess), so
the same tests can be pointed at the real simulator (``nanoauv.objective``).
"""

from __future__ import annotations

import json
import os
import re
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import nanoauv
from nanoauv.study import Study, run_study
from nanoauv.tuning import BayesianOptimizer

HERE = Path(__file__).resolve().parent
PARAMS = ["a1", "a2", "a3", "a4", "a5"]
CENTRE = np.array([0.5, -1.0, 1.0, 0.0, -0.5])


def cheap_evaluator(x: np.ndarray) -> pd.DataFrame:
    """A cheap stand-in for nanoauv.objective: sphere, crash for a1 < -2, g = RMS-like of a4, a5."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    crashed = x[:, 0] < -2.0
    spiral = np.sum((x - CENTRE) ** 2, axis=1)
    zigzag = spiral + 0.1 * np.abs(x[:, 1])
    J = np.where(crashed, np.nan, 0.5 * (spiral + zigzag))
    g = np.where(crashed, np.nan, 1.0 + 0.5 * np.abs(x[:, 3]))
    return pd.DataFrame(
        {
            "J": J,
            "g": g,
            "crashed": crashed,
            "crash_reason": np.where(crashed, "filter diverged", None),
            "spiral_J": np.where(crashed, np.nan, spiral),
            "zigzag_J": np.where(crashed, np.nan, zigzag),
        }
    )


def slow_evaluator(x: np.ndarray) -> pd.DataFrame:
    """cheap_evaluator that takes a while (so a subprocess can be killed half-way)."""
    time.sleep(0.15 * len(np.atleast_2d(x)))
    return cheap_evaluator(x)


def simulator_evaluator(x: np.ndarray) -> pd.DataFrame:
    """The real objective: SINS open loop on the zig-zag (one mission per point, ~0.2 s)."""
    import nanoauv

    return nanoauv.objective(x, filter="sins", loop="open", trajectories=("zigzag",), outages=[(60.0, 30.0)],
                             threads=1)


class Counting:
    def __init__(self, evaluator):
        self.evaluator = evaluator
        self.points = 0
        self.calls = 0

    def __call__(self, x):
        self.calls += 1
        self.points += len(x)
        return self.evaluator(x)


def study_kwargs(optimizer: str, db: Path, budget: int, **extra) -> dict:
    kw = {
        "optimizer": optimizer,
        "filter": "sins",
        "loop": "open",
        "budget": budget,
        "seed": 3,
        "trajectories": ["spiral", "zigzag", "lawnmower"],
        "outages": [[60.0, 30.0]],
        "db": str(db),
        "progress": False,
    }
    kw.update(extra)
    return kw


def db_rows(db: Path, table: str = "evaluations") -> pd.DataFrame:
    con = sqlite3.connect(db)
    try:
        return pd.read_sql_query(f'SELECT * FROM {table} ORDER BY rowid', con)
    finally:
        con.close()


def count_rows(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        con = sqlite3.connect(db, timeout=1.0)
        try:
            return int(con.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0])
        finally:
            con.close()
    except sqlite3.OperationalError:
        return 0  # table not created yet / locked


# ---------------------------------------------------------------------- persistence
def test_every_evaluation_is_written_immediately(tmp_path):
    db = tmp_path / "s.sqlite"
    seen: list[int] = []

    def checking(x):
        # every earlier evaluation is already committed when the next one starts
        seen.append(count_rows(db))
        return cheap_evaluator(x)

    study = run_study(**study_kwargs("bo", db, 14, evaluator=checking))
    assert seen == list(range(14))
    rows = db_rows(db)
    assert len(rows) == 14 and rows["index"].tolist() == list(range(14))
    for col in ["study_name", *PARAMS, "J", "g", "crashed", "crash_reason", "metrics", "started", "finished",
                "optimizer", "seed"]:
        assert col in rows.columns
    assert (rows["optimizer"] == "bo").all() and (rows["seed"] == 3).all()
    assert (rows["study_name"] == study.name).all()
    hist = study.optimizer.history
    np.testing.assert_array_equal(rows[PARAMS].to_numpy(), hist[PARAMS].to_numpy())
    ref = cheap_evaluator(rows[PARAMS].to_numpy())
    np.testing.assert_allclose(rows["J"].to_numpy(float), ref["J"].to_numpy(float), equal_nan=True)
    crashed = rows["crashed"].astype(bool)
    assert rows.loc[crashed, "J"].isna().all()
    assert (rows.loc[crashed, "crash_reason"] == "filter diverged").all()
    metrics = [json.loads(m) for m in rows["metrics"]]
    assert set(metrics[0]) == {"spiral_J", "zigzag_J"}
    ok = int(np.flatnonzero(~crashed.to_numpy())[0])  # the first evaluation that did not crash
    assert metrics[ok]["spiral_J"] == pytest.approx(ref["spiral_J"].iloc[ok])
    assert (rows["started"] <= rows["finished"]).all()

    settings = json.loads(db_rows(db, "studies")["settings"].iloc[0])
    assert settings["budget"] == 14 and settings["filter"] == "sins" and settings["g_max"] == 3.0
    assert settings["optimizer_config"]["class"] == "BayesianOptimizer"
    con = sqlite3.connect(db)
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    con.close()

    h = study.history
    assert len(h) == 14 and h["metrics"].iloc[0] == metrics[0]
    assert study.best is not None and study.best.J == pytest.approx(study.optimizer.best.J)
    np.testing.assert_array_equal(study.best.x, study.optimizer.best.x)
    loaded = Study.load(db, study.name)
    assert loaded.best.index == study.best.index and loaded.best.J == study.best.J


def test_complete_study_is_not_recomputed_and_settings_are_checked(tmp_path):
    db = tmp_path / "s.sqlite"
    first = run_study(**study_kwargs("random", db, 10, evaluator=cheap_evaluator, study_name="s"))
    counter = Counting(cheap_evaluator)
    again = run_study(**study_kwargs("random", db, 10, evaluator=counter, study_name="s"))
    assert counter.points == 0 and again.new_evaluations == 0
    pd.testing.assert_frame_equal(first.history, again.history)
    for change, named in (({"seed": 4}, "seed=3, not 4"), ({"filter": "hmm"}, "filter='sins', not 'hmm'"),
                          ({"outages": [[60.0, 10.0]]}, "outages=[[60.0, 30.0]], not [[60.0, 10.0]]"),
                          ({"batch_size": 2}, "batch_size=1, not 2"),
                          ({"optimizer_options": {}, "g_max": None}, "g_max=3.0, not null")):
        with pytest.raises(ValueError, match=f"study 's' in .* was made with different settings: {re.escape(named)}"):
            run_study(**study_kwargs("random", db, 10, evaluator=cheap_evaluator, study_name="s", **change))
    # another study name in the same file is independent
    other = run_study(**study_kwargs("random", db, 5, evaluator=cheap_evaluator, study_name="other"))
    assert other.n_evaluations == 5 and first.n_evaluations == 10


def never_called(x):
    raise AssertionError("a refused or finished study evaluated a point")


@pytest.mark.parametrize(("change", "named"), [
    ({"loop": "closed"}, "loop='open', not 'closed'"),
    ({"config": {"alos": {"sideslip": "adaptive"}}}, "config.alos.sideslip='filter', not 'adaptive'"),
    ({"config": nanoauv.Config.profile("extended")}, "profile='paper', not 'extended'"),
    ({"config": {"objective": {"g_max_deg": 2.0}}}, "g_max=3.0, not 2.0"),
    ({"optimizer_options": {"acquisition": "cei"}}, "optimizer_config.acquisition='cmes', not 'cei'"),
    ({"optimizer_options": {"bounds": [(-2.0, 2.0)] * 5}}, "optimizer_config.bounds=[[-3.0, 3.0]"),
    ({"trajectories": ["zigzag"]}, "trajectories=[\"spiral\", \"zigzag\", \"lawnmower\"], not [\"zigzag\"]"),
    ({"seeds": [1, 2]}, "seeds=[0], not [1, 2]"),
    ({"optimizer": "pso"}, "optimizer='bo', not 'pso'"),
])
def test_resuming_with_another_identity_names_the_field(tmp_path, change, named):
    """Every part of what was optimised is identity: the message names the differing field."""
    db = tmp_path / "s.sqlite"
    run_study(**study_kwargs("bo", db, 2, evaluator=cheap_evaluator, study_name="x"))
    kw = study_kwargs(change.pop("optimizer", "bo"), db, 2, evaluator=never_called, study_name="x", **change)
    with pytest.raises(ValueError, match=re.escape(named)) as err:
        run_study(**kw)
    assert str(err.value).startswith("study 'x' in ") and "\n" not in str(err.value)


def test_objective_defaults_given_explicitly_are_the_same_study(tmp_path):
    db = tmp_path / "s.sqlite"
    run_study(**study_kwargs("random", db, 2, evaluator=cheap_evaluator, study_name="x", trajectories=None,
                             outages=None))
    again = run_study(**study_kwargs("random", db, 2, evaluator=never_called, study_name="x",
                                     trajectories=list(nanoauv.TRAJECTORIES), outages=nanoauv.DEFAULT_OUTAGES,
                                     seeds=[0]))
    assert again.n_evaluations == 2 and again.new_evaluations == 0


@pytest.mark.parametrize("optimizer", ["bo", "pso"])
def test_a_larger_budget_extends_the_study_deterministically(tmp_path, optimizer):
    """Budget 3 -> 6 keeps the first 3 rows untouched and adds 3; 3 -> 5 -> 6 gives the same rows; a
    smaller budget finds the study done. Real simulator (default evaluator), real optimisers."""
    kw = {"trajectories": ["zigzag"], "outages": [[60.0, 30.0]], "threads": 1}
    direct, steps = tmp_path / "direct.sqlite", tmp_path / "steps.sqlite"
    first = run_study(**study_kwargs(optimizer, direct, 3, **kw))
    assert first.new_evaluations == 3 and first.name == f"sins-open-{optimizer}-3"
    rows3 = db_rows(direct)
    six = run_study(**study_kwargs(optimizer, direct, 6, **kw))
    rows6 = db_rows(direct)
    assert six.new_evaluations == 3 and len(rows6) == 6 and rows6["index"].tolist() == list(range(6))
    pd.testing.assert_frame_equal(rows6.iloc[:3], rows3)  # untouched, timestamps included
    assert six.settings["budget"] == 6 and six.settings["planned_budget"] == 3
    assert six.settings["optimizer_config"]["budget"] == 3  # the optimiser of the first run
    for b in (3, 5, 6):
        run_study(**study_kwargs(optimizer, steps, b, **kw))
    cols = ["index", *PARAMS, "J", "g", "crashed", "crash_reason"]
    pd.testing.assert_frame_equal(db_rows(steps)[cols], rows6[cols])
    done = run_study(**study_kwargs(optimizer, direct, 4, **kw, evaluator=never_called))
    assert done.new_evaluations == 0 and done.n_evaluations == 6 and done.optimizer.n_told == 6
    assert done.settings["budget"] == 6  # the largest budget asked for
    pd.testing.assert_frame_equal(db_rows(direct), rows6)


def test_bo_extension_equals_the_longer_study_once_its_design_is_complete(tmp_path):
    """Planned budget >= BO's initial design (11 in 5-D): extending 12 -> 14 is the 14-study."""
    run_study(**study_kwargs("bo", tmp_path / "a.sqlite", 12, evaluator=cheap_evaluator))
    ext = run_study(**study_kwargs("bo", tmp_path / "a.sqlite", 14, evaluator=cheap_evaluator))
    ref = run_study(**study_kwargs("bo", tmp_path / "b.sqlite", 14, evaluator=cheap_evaluator))
    np.testing.assert_array_equal(ext.history[PARAMS].to_numpy(), ref.history[PARAMS].to_numpy())


def test_extension_with_batches_resumes_a_truncated_batch(tmp_path):
    """batch_size 4, budget 6 (batches 4 + 2) extended to 10 equals budget 10 from the start (with an
    initial design that both budgets contain: the 6-study's last batch is re-asked as a batch of 4)."""
    kw = {"batch_size": 4, "optimizer_options": {"n_initial": 3}, "evaluator": cheap_evaluator}
    run_study(**study_kwargs("bo", tmp_path / "a.sqlite", 6, **kw))
    ext = run_study(**study_kwargs("bo", tmp_path / "a.sqlite", 10, **kw))
    ref = run_study(**study_kwargs("bo", tmp_path / "b.sqlite", 10, **kw))
    assert ext.new_evaluations == 4
    np.testing.assert_array_equal(ext.history[PARAMS].to_numpy(), ref.history[PARAMS].to_numpy())


def test_optimizer_instance_must_have_the_planned_budget_and_names(tmp_path):
    db = tmp_path / "s.sqlite"
    run_study(**study_kwargs(BayesianOptimizer(budget=3, seed=3), db, 3, evaluator=cheap_evaluator))
    with pytest.raises(ValueError, match="optimizer's budget=5 differs from study 'sins-open-bo-3''s planned budget=3"):
        run_study(**study_kwargs(BayesianOptimizer(budget=5, seed=3), db, 5, evaluator=never_called))
    ext = run_study(**study_kwargs(BayesianOptimizer(budget=3, seed=3), db, 5, evaluator=cheap_evaluator))
    assert ext.n_evaluations == 5 and ext.optimizer.budget == 5
    with pytest.raises(ValueError, match="study_name must be a non-empty string"):
        run_study(**study_kwargs("bo", db, 3, evaluator=never_called, study_name=""))
    # A study `nanoauv tune` named before the one scheme is resumed under its old name.
    run_study(**study_kwargs("random", db, 2, evaluator=cheap_evaluator, study_name="random-sins-open-seed3"))
    old = run_study(**study_kwargs("random", db, 2, evaluator=never_called))
    assert old.name == "random-sins-open-seed3" and old.n_evaluations == 2


def test_bad_evaluator_and_arguments(tmp_path):
    db = tmp_path / "s.sqlite"
    with pytest.raises(ValueError, match="crash_reason"):
        run_study(**study_kwargs("random", db, 3, evaluator=lambda x: cheap_evaluator(x).drop(columns="crash_reason")))
    with pytest.raises(ValueError, match="rows"):
        run_study(**study_kwargs("random", db, 3, study_name="b", evaluator=lambda x: cheap_evaluator(x).iloc[:0]))
    with pytest.raises(ValueError, match="optimizer"):
        run_study(**study_kwargs("nelder-mead", db, 3, evaluator=cheap_evaluator))
    with pytest.raises(ValueError, match="loop"):
        run_study(**study_kwargs("bo", db, 3, loop="sideways", evaluator=cheap_evaluator))
    used = BayesianOptimizer(budget=3, seed=3)
    used.ask()
    with pytest.raises(ValueError, match="fresh"):
        run_study(**study_kwargs(used, db, 3, evaluator=cheap_evaluator))
    with pytest.raises(ValueError, match="budget"):
        run_study(**study_kwargs(BayesianOptimizer(budget=4, seed=3), db, 3, evaluator=cheap_evaluator))
    # An unknown filter is refused before the database is touched, naming every filter.
    fresh_db = tmp_path / "never.sqlite"
    with pytest.raises(ValueError, match="^filter must be one of 'sins', 'hmm', 'mains'; got 'ekf'$"):
        run_study(**study_kwargs("random", fresh_db, 3, filter="ekf", evaluator=cheap_evaluator))
    assert not fresh_db.exists()


def test_optimizer_instance_and_closed_loop(tmp_path):
    db = tmp_path / "s.sqlite"
    opt = BayesianOptimizer(budget=12, seed=3, acquisition="cmes", n_initial=5)
    study = run_study(**study_kwargs(opt, db, 12, loop="closed", evaluator=cheap_evaluator))
    assert study.optimizer is opt and opt.n_told == 12 and study.g_max is None
    assert study.settings["optimizer_config"]["acquisition"] == "cmes"


# ---------------------------------------------------------------------- kill and resume
def run_uninterrupted(tmp_path: Path, optimizer: str, budget: int, evaluator=cheap_evaluator, **extra) -> Study:
    return run_study(**study_kwargs(optimizer, tmp_path / f"ref-{optimizer}.sqlite", budget, evaluator=evaluator,
                                    **extra))


def run_killed_then_resumed(
    tmp_path: Path,
    optimizer: str,
    budget: int,
    kill_after: int,
    evaluator_spec: str = "test_study:slow_evaluator",
    resume_evaluator=cheap_evaluator,
    timeout: float = 60.0,
    **extra,
) -> tuple[Study, int, Counting]:
    """Run a study in a subprocess, SIGKILL it once `kill_after` rows exist, resume it here."""
    db = tmp_path / f"killed-{optimizer}.sqlite"
    kwargs = study_kwargs(optimizer, db, budget, **extra)
    script = textwrap.dedent(
        f"""
        import importlib, json, sys
        sys.path[:0] = [{str(HERE)!r}]  # the installed nanoauv, this test module
        from nanoauv.study import run_study
        module, name = {evaluator_spec!r}.split(":")
        evaluator = getattr(importlib.import_module(module), name)
        run_study(evaluator=evaluator, **json.loads({json.dumps(kwargs)!r}))
        """
    )
    err_path = tmp_path / f"stderr-{optimizer}.txt"
    err_file = err_path.open("wb")
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.DEVNULL, stderr=err_file)
    t0 = time.monotonic()
    try:
        while count_rows(db) < kill_after:
            if proc.poll() is not None:
                err_file.close()
                err = err_path.read_text(errors="replace")[-3000:]
                pytest.fail(f"study subprocess ended early (rc={proc.returncode}):\n{err}")
            if time.monotonic() - t0 > timeout:
                pytest.fail("study subprocess too slow")
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        err_file.close()
    assert proc.returncode == -signal.SIGKILL
    n_at_kill = count_rows(db)
    assert kill_after <= n_at_kill < budget
    counter = Counting(resume_evaluator)
    study = run_study(evaluator=counter, **kwargs)
    return study, n_at_kill, counter


@pytest.mark.parametrize(
    ("optimizer", "budget", "kill_after"),
    [("bo", 24, 14), ("pso", 30, 20)],  # pso: 15 particles, killed inside the 2nd iteration
)
def test_killed_study_resumes_like_an_uninterrupted_one(tmp_path, optimizer, budget, kill_after):
    ref = run_uninterrupted(tmp_path, optimizer, budget)
    study, n_at_kill, counter = run_killed_then_resumed(tmp_path, optimizer, budget, kill_after)
    rows = db_rows(Path(study.db))
    assert len(rows) == budget
    assert rows["index"].tolist() == list(range(budget))  # none duplicated, none missing
    assert counter.points == budget - n_at_kill  # stored evaluations were not recomputed
    h, hr = study.history, ref.history
    np.testing.assert_allclose(h[PARAMS].to_numpy(), hr[PARAMS].to_numpy(), rtol=0, atol=1e-9)
    np.testing.assert_allclose(h["J"].to_numpy(float), hr["J"].to_numpy(float), equal_nan=True)
    assert study.best.index == ref.best.index and study.best.J == pytest.approx(ref.best.J)
    np.testing.assert_allclose(study.best.x, ref.best.x, atol=1e-9)


@pytest.mark.parametrize("optimizer", ["bo", "pso"])
def test_resume_inside_an_interrupted_batch(tmp_path, optimizer):
    """A kill between the transactions of a batch: the batch is re-asked, only missing points evaluated."""
    extra = {"batch_size": 4}
    if optimizer == "pso":
        extra["optimizer_options"] = {"n_particles": 6}  # batches of 4, 2, 4, 2, ...
    ref = run_uninterrupted(tmp_path, optimizer, 18, **extra)
    db = tmp_path / "partial.sqlite"
    con = sqlite3.connect(db)
    src = sqlite3.connect(ref.db)
    src.backup(con)
    src.close()
    con.execute('DELETE FROM evaluations WHERE "index" >= 13')  # batches 0-3, 4-7, 8-11, [12] of 12-15
    con.commit()
    con.close()
    counter = Counting(cheap_evaluator)
    study = run_study(evaluator=counter, study_name=ref.name, **study_kwargs(optimizer, db, 18, **extra))
    assert counter.points == 5
    np.testing.assert_allclose(study.history[PARAMS].to_numpy(), ref.history[PARAMS].to_numpy(), atol=1e-9)
    assert db_rows(db)["index"].tolist() == list(range(18))


def test_killed_real_simulator_study_resumes_like_an_uninterrupted_one(tmp_path):
    """The resume guarantee with the real simulator as the objective (BO, same seed)."""
    budget, kill_after = 14, 8
    extra = {"trajectories": ["zigzag"]}
    ref = run_uninterrupted(tmp_path, "bo", budget, evaluator=simulator_evaluator, **extra)
    study, n_at_kill, counter = run_killed_then_resumed(
        tmp_path, "bo", budget, kill_after, evaluator_spec="test_study:simulator_evaluator",
        resume_evaluator=simulator_evaluator, timeout=120.0, **extra)
    rows = db_rows(Path(study.db))
    assert len(rows) == budget
    assert rows["index"].tolist() == list(range(budget))
    assert counter.points == budget - n_at_kill
    np.testing.assert_array_equal(study.history[PARAMS].to_numpy(), ref.history[PARAMS].to_numpy())
    np.testing.assert_array_equal(study.history["J"].to_numpy(float), ref.history["J"].to_numpy(float))
    assert study.best.index == ref.best.index and study.best.J == ref.best.J


def test_fresh_seed_reading_draws_a_seed_per_evaluation_and_resumes(tmp_path):
    """objective.seeds = "fresh": evaluation k simulates with fresh_seed(study seed, k); the same
    point gives another J than under the fixed reading, and a rerun reproduces the study."""
    import nanoauv
    from nanoauv.study import fresh_seed
    from nanoauv.tuning import RandomSearch

    seeds = [fresh_seed(0, k) for k in range(50)]
    assert len(set(seeds)) == 50 and all(2**32 <= s < 2**33 for s in seeds)
    assert seeds == [fresh_seed(0, k) for k in range(50)] and fresh_seed(1, 0) != seeds[0]

    fresh = nanoauv.Config({"objective": {"seeds": "fresh"}})
    box = [(-0.5, 0.5)] * 5  # near-nominal vectors: no crashes

    def study(db, config=fresh, **extra):
        opt = RandomSearch(bounds=box, budget=2, seed=0, g_max=3.0)
        return run_study(optimizer=opt, filter="sins", loop="open", budget=2, seed=0, trajectories=["lawnmower"],
                         progress=False, config=config, db=str(db), study_name="s", **extra)

    a = study(tmp_path / "a.db").history
    assert not a["crashed"].any()
    x = a[["a1", "a2", "a3", "a4", "a5"]].to_numpy(float)
    for k in range(2):
        want = nanoauv.objective(x[k], filter="sins", loop="open", trajectories=["lawnmower"],
                                 seeds=[fresh_seed(0, k)])
        assert a["J"].iloc[k] == float(want["J"].iloc[0])
    fixed = nanoauv.objective(x[0], filter="sins", loop="open", trajectories=["lawnmower"])
    assert float(fixed["J"].iloc[0]) != a["J"].iloc[0]
    # The same study again (nothing recomputed) and from scratch in another file: identical.
    pd.testing.assert_frame_equal(study(tmp_path / "a.db").history[["J", "g"]], a[["J", "g"]])
    pd.testing.assert_frame_equal(study(tmp_path / "b.db").history[["J", "g"]], a[["J", "g"]])
    # The configuration is part of the study's identity.
    with pytest.raises(ValueError, match="different settings: config.objective.seeds='fresh', not 'fixed'"):
        study(tmp_path / "a.db", config=None)
    with pytest.raises(ValueError, match="seeds must be None"):
        study(tmp_path / "c.db", seeds=[1])


def test_identity_survives_a_configuration_key_added_since():
    """A study stored before the ``mains`` section existed (profile v1) is the same study today,
    for the filters that do not read the new keys; not for a MAINS study. One stored before the
    BO's model settings (v2) is the same configuration for every filter (the optimiser's settings
    are compared on their own)."""
    import hashlib
    import json

    from nanoauv.study import study_identity

    now = nanoauv.Config()
    bo_keys = ("bo_prior_mean", "bo_lengthscale_prior", "bo_initial_design", "bo_y_transform")

    def digest(d):
        return hashlib.sha256(json.dumps(d, sort_keys=True, allow_nan=True).encode()).hexdigest()

    old = now.to_dict()  # profile v1: no mains section, no BO model settings
    old.pop("mains")
    for k in bo_keys:
        old["tuner"].pop(k)
    old_digest = digest(old)
    assert old_digest != now.digest()
    v2 = now.to_dict()  # profile v2: the mains section, no BO model settings (read by the optimiser)
    for k in bo_keys:
        v2["tuner"].pop(k)
    v3 = now.to_dict()  # profile v3: the BO model settings but bo_y_transform
    v3["tuner"].pop("bo_y_transform")
    for flt in ("sins", "mains"):
        ident = {"filter": flt, "loop": "open", "profile": "paper"}
        for earlier in (v2, v3):
            assert study_identity({**ident, "config_sha256": digest(earlier)}) == study_identity(
                {**ident, "config_sha256": now.digest(), "config": now.to_dict()})
    base = {"filter": "sins", "loop": "open", "profile": "paper"}
    new = study_identity({**base, "config_sha256": now.digest(), "config": now.to_dict()})
    # stored with its full configuration: the missing keys take their defaults
    assert study_identity({**base, "config_sha256": old_digest, "config": old}) == new
    # stored with the digest only (an older nanoauv): recognised as the earlier paper profile
    assert study_identity({**base, "config_sha256": old_digest}) == new
    # a MAINS study cannot have been made without the mains section: no match
    mains = {**base, "filter": "mains"}
    assert study_identity({**mains, "config_sha256": old_digest}) != study_identity(
        {**mains, "config_sha256": now.digest(), "config": now.to_dict()})
    # a changed value is still a difference
    changed = now.to_dict()
    changed["alos"]["sideslip"] = "adaptive"
    other = nanoauv.Config(changed)
    assert study_identity({**base, "config_sha256": other.digest(), "config": changed}) != new
