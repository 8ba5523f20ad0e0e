"""Pareto studies (issue 14): one evaluation of both loops per vector, stored and resumable like every
study, the front and figure of ``nanoauv.pareto`` and ``nanoauv pareto``. Real simulator, real
optimisers, real database files (short missions to keep it quick)."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

import nanoauv
from nanoauv.cli import main
from nanoauv.pareto import pareto
from nanoauv.pareto_analysis import non_dominated
from nanoauv.pareto_study import DEFAULT_OBJECTIVES, both_loops_evaluator, parse_objectives, run_pareto_study
from nanoauv.tables import read_table

ZIG = ["zigzag"]


def test_one_evaluation_holds_both_loops_as_the_objective_gives_them() -> None:
    X = np.array([[0.0] * 5, [1.0, -1.0, 0.5, 0.0, 2.0]])
    row = both_loops_evaluator(filter="sins", trajectories=ZIG)(X)
    ol = nanoauv.objective(X, filter="sins", loop="open", trajectories=ZIG)
    cl = nanoauv.objective(X, filter="sins", loop="closed", trajectories=ZIG)
    assert row["open:J"].tolist() == ol["J"].tolist()
    assert row["open:rms_position_error_m"].tolist() == ol["rms_position_error_m"].tolist()
    assert row["closed:max_tracking_error_m"].tolist() == cl["J"].tolist()
    assert row["closed:rms_gyro_bias_error_deg_h"].tolist() == cl["rms_gyro_bias_error_deg_h"].tolist()
    assert row["g"].tolist() == ol["g"].tolist()
    assert not row["crashed"].any()
    assert row["closed:rms_current_error_m_s"].isna().all()  # SINS has no current state


def test_a_vector_that_crashes_in_one_loop_crashes() -> None:
    X = np.array([[-10.0, -10.0, -10.0, -10.0, 10.0]])  # Q 10^-10 times nominal, R 10^10: diverges or drifts away
    row = both_loops_evaluator(filter="sins", trajectories=ZIG)(X).iloc[0]
    if row["open:crashed"] or row["closed:crashed"]:
        assert row["crashed"] and math.isnan(row["J"])
        assert str(row["crash_reason"]).split(":")[0] in ("open", "closed")
    else:  # pragma: no cover - the vector happens to survive: then nothing is flagged
        assert not row["crashed"]


def test_objectives_are_checked() -> None:
    assert parse_objectives(list(DEFAULT_OBJECTIVES)) == DEFAULT_OBJECTIVES
    for bad, part in ((["open:rms_position_error_m"], "at least two"),
                      (["open:rms_position_error_m", "open:rms_position_error_m"], "at least two"),
                      (["open:J", "closed:max_tracking_error_m"], "metric one of"),
                      (["both:rms_position_error_m", "closed:max_tracking_error_m"], "loop one of"),
                      ("open:rms_position_error_m", "sequence")):
        with pytest.raises(ValueError, match=part):
            parse_objectives(bad)


def _rows(db: str, name: str) -> pd.DataFrame:
    return nanoauv.Study.load(db, name).trials_dataframe()


@pytest.mark.parametrize(("optimizer", "options"), [("mobo", None), ("nsga2", {"pop_size": 4})])
def test_an_interrupted_study_resumes_to_the_uninterrupted_one(tmp_path, optimizer, options) -> None:
    budget = 14 if optimizer == "mobo" else 10  # past MOBO's initial design of 11, past 2 NSGA-II generations
    full = run_pareto_study(filter="hmm", db=tmp_path / "a.db", optimizer=optimizer, budget=budget, trajectories=ZIG,
                            optimizer_options=options, progress=False)
    inner = both_loops_evaluator(filter="hmm", trajectories=ZIG)
    calls = {"n": 0}

    def flaky(X: np.ndarray) -> pd.DataFrame:
        calls["n"] += 1
        if calls["n"] == budget - 2:
            raise KeyboardInterrupt
        return inner(X)

    with pytest.raises(KeyboardInterrupt):
        run_pareto_study(filter="hmm", db=tmp_path / "b.db", optimizer=optimizer, budget=budget, trajectories=ZIG,
                         optimizer_options=options, progress=False, evaluator=flaky)
    resumed = run_pareto_study(filter="hmm", db=tmp_path / "b.db", optimizer=optimizer, budget=budget,
                               trajectories=ZIG, optimizer_options=options, progress=False)
    assert resumed.new_evaluations == 3
    a, b = _rows(str(tmp_path / "a.db"), full.name), _rows(str(tmp_path / "b.db"), resumed.name)
    cols = ["a1", "a2", "a3", "a4", "a5", *DEFAULT_OBJECTIVES, "closed:rms_current_error_m_s"]
    pd.testing.assert_frame_equal(a[cols], b[cols])
    assert full.settings["objectives"] == list(DEFAULT_OBJECTIVES) and full.settings["loop"] == "open+closed"


def test_a_stored_study_refuses_other_objectives(tmp_path) -> None:
    db = tmp_path / "p.db"
    run_pareto_study(filter="hmm", db=db, budget=1, trajectories=ZIG, progress=False, study_name="p")
    with pytest.raises(ValueError, match="objectives"):
        run_pareto_study(filter="hmm", db=db, budget=2, trajectories=ZIG, progress=False, study_name="p",
                         objectives=["open:rms_yaw_error_deg", "closed:max_tracking_error_m"])
    with pytest.raises(ValueError, match="optimizer must be one of"):
        run_pareto_study(filter="hmm", db=db, optimizer="bo", budget=2, progress=False)
    with pytest.raises(ValueError, match="fixed-seed"):
        run_pareto_study(filter="hmm", db=db, budget=2, progress=False, config={"objective": {"seeds": "fresh"}})


def test_pareto_writes_the_front_and_marks_the_single_objective_optima(tmp_path) -> None:
    tuned = tmp_path / "tuned.db"
    for loop in ("open", "closed"):
        nanoauv.run_study(optimizer="bo", filter="hmm", loop=loop, budget=2, db=tuned, trajectories=ZIG,
                          progress=False)
    res = pareto("hmm", db=tmp_path / "p.db", budget=12, trajectories=ZIG, out=tmp_path / "out", tuned=tuned,
                 progress=False, formats=("png",))
    assert list(res.marks["label"]) == ["nominal", "OL-optimal (single-objective BO)",
                                        "CL-optimal (single-objective BO)"]
    front = read_table(tmp_path / "out" / "front.csv")
    objs = list(DEFAULT_OBJECTIVES)
    ev = res.evaluations
    ok = ev["feasible"].to_numpy(bool)
    expect = ev.index[ok][non_dominated(ev.loc[ok, objs].to_numpy(float))]
    assert sorted(front["index"]) == sorted(ev.loc[expect, "index"])
    assert {"a1", "a5", "open:rms_velocity_error_m_s", "closed:max_tracking_error_m"} <= set(front.columns)
    assert (tmp_path / "out" / "pareto.png").stat().st_size > 10_000
    assert len(read_table(tmp_path / "out" / "evaluations.csv")) == 12


def test_cli_pareto_prints_the_front_and_names_bad_input(tmp_path, capsys) -> None:
    args = ["pareto", "--filter", "hmm", "--budget", "2", "--db", str(tmp_path / "p.db"), "--out",
            str(tmp_path / "o"), "--trajectories", "zigzag", "--no-progress", "--formats", "png"]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["evaluations"] == 2 and out["objectives"] == list(DEFAULT_OBJECTIVES) and out["front"]
    assert main([*args, "--objectives", "open:bogus", "closed:max_tracking_error_m"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "objectives" in err[0] and "Traceback" not in err[0]


def test_cli_pareto_checks_its_paths_before_any_work(tmp_path, capsys) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    base = ["pareto", "--filter", "hmm", "--budget", "2", "--trajectories", "zigzag", "--no-progress"]
    assert main([*base, "--db", str(tmp_path / "p.db"), "--out", str(blocker / "o")]) == 2
    assert main([*base, "--db", str(tmp_path / "p.db"), "--out", str(tmp_path / "o"),
                 "--tuned", str(tmp_path / "missing.db")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "tuned" in err[1]
    assert not (tmp_path / "p.db").exists()  # refused before the study was opened


def test_report_leaves_pareto_studies_to_their_own_front(tmp_path, capsys) -> None:
    db = tmp_path / "p.db"
    run_pareto_study(filter="hmm", db=db, budget=1, trajectories=ZIG, progress=False)
    assert main(["report", "--db", str(db), "--no-simulate", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "single-objective" in err[0]
    nanoauv.run_study(optimizer="random", filter="hmm", loop="open", budget=1, db=db, trajectories=ZIG,
                      progress=False)
    assert main(["report", "--db", str(db), "--no-simulate", "--out", str(tmp_path / "r")]) == 0
