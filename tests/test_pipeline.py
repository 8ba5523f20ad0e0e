"""The compare pipeline (nanoauv.pipeline): one SCALES for the example and `nanoauv compare`, the plan,
and a small end-to-end run writing every file."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import nanoauv
from nanoauv import pipeline
from nanoauv.cli import build_parser
from nanoauv.pipeline import MAIN_CASE, SCALES, Scale, cases, plan, resolve_scale, run_compare
from nanoauv.storage import StudyStore

ROOT = Path(__file__).resolve().parents[1]


def _example():
    spec = importlib.util.spec_from_file_location("compare_bo_pso", ROOT / "examples" / "compare_bo_pso.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _choices(parser, command, option):
    sub = next(a for a in parser._subparsers._group_actions if a.choices and command in a.choices)
    return next(a.choices for a in sub.choices[command]._actions if option in a.option_strings)


def test_the_example_and_the_cli_use_the_same_scales():
    assert _example().SCALES is pipeline.SCALES
    assert tuple(_choices(build_parser(), "compare", "--scale")) == tuple(SCALES)
    assert SCALES["default"] == Scale(main_runs=3, main_budget=75, other_runs=1, other_budget=50, mc_seeds=10)
    assert SCALES["paper"] == Scale(main_runs=5, main_budget=225, other_runs=5, other_budget=225, mc_seeds=120)


def test_the_example_and_the_cli_take_parallel_studies():
    import subprocess
    import sys

    r = subprocess.run([sys.executable, str(ROOT / "examples" / "compare_bo_pso.py"), "--help"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0 and "--parallel-studies" in r.stdout, r.stderr
    args = build_parser().parse_args(["compare", "--parallel-studies", "3"])
    assert args.parallel_studies == 3 and build_parser().parse_args(["compare"]).parallel_studies is None


def test_parallel_studies_store_the_evaluations_of_one_after_another(tmp_path):
    """The smoke scale (its BO runs go past their 11-point design) with every study in turn and
    two at a time, each then simulating on one thread: bit for bit the same evaluations, in the
    same studies in the same order, and the same tables."""
    from nanoauv.storage import read_evaluations

    kw = dict(trajectories=["lawnmower"], montecarlo=False, simulate_figures=False, formats=("png",), progress=False)
    seq = run_compare(tmp_path / "seq", "smoke", parallel_studies=1, **kw)
    par = run_compare(tmp_path / "par", "smoke", parallel_studies=2, **kw)
    assert (seq.parallel_studies, par.parallel_studies) == (1, 2)
    assert list(par.timings_s) == list(seq.timings_s) == [f"{f}-{lp}-{o}-{i}" for f, lp, o, i, _ in plan(SCALES["smoke"])]
    with StudyStore.open(seq.db) as a, StudyStore.open(par.db) as b:
        names = a.study_names()
        assert b.study_names() == names == list(seq.timings_s)
    cols = ["index", "a1", "a2", "a3", "a4", "a5", "J", "g", "crashed", "crash_reason", "metrics"]
    for name in names:
        ev_seq, ev_par = read_evaluations(seq.db, name), read_evaluations(par.db, name)
        assert len(ev_seq) == (15 if name.startswith("sins-open") else 4)
        pd.testing.assert_frame_equal(ev_seq[cols], ev_par[cols], check_exact=True)
    pd.testing.assert_frame_equal(seq.tuned, par.tuned, check_exact=True)
    pd.testing.assert_frame_equal(seq.table4, par.table4, check_exact=True)
    assert seq.mann_whitney == par.mann_whitney
    with pytest.raises(ValueError, match="parallel_studies must be an integer >= 1"):
        run_compare(tmp_path / "bad", "smoke", parallel_studies=0)
    assert not (tmp_path / "bad").exists()  # refused before any work


def test_plan_order_names_and_budgets():
    p = plan(SCALES["default"])
    assert p[:6] == [("sins", "open", opt, i, 75) for i in range(3) for opt in ("bo", "pso")]
    assert p[6:] == [("sins", "closed", "bo", 0, 50), ("hmm", "open", "bo", 0, 50), ("hmm", "closed", "bo", 0, 50),
                     ("mains", "open", "bo", 0, 50), ("mains", "closed", "bo", 0, 50)]  # MAINS like HMM
    paper = plan(SCALES["paper"])
    assert len(paper) == 5 * 6 + 5 and {b for *_, b in paper} == {225}
    assert sum(1 for f, lp, o, *_ in paper if o == "pso") == 5
    # Restricted to some filters: the same studies, in the same order, of those filters only.
    assert plan(SCALES["default"], ["hmm", "sins"]) == [s for s in p if s[0] in ("sins", "hmm")]
    assert plan(SCALES["default"], ["mains"]) == [("mains", "open", "bo", 0, 50), ("mains", "closed", "bo", 0, 50)]
    with pytest.raises(ValueError, match="filters must be one of 'sins', 'hmm', 'mains'; got 'ekf'"):
        plan(SCALES["default"], ["mains", "ekf"])


def test_every_filter_is_tuned_in_both_loops():
    assert nanoauv.FILTERS == ("sins", "hmm", "mains")
    assert sorted(cases()) == sorted((f, lp) for f in nanoauv.FILTERS for lp in ("open", "closed"))
    assert cases()[0] == MAIN_CASE and cases("mains") == [("mains", "open"), ("mains", "closed")]


def test_resolve_scale_overrides():
    sc = resolve_scale("smoke", runs=1, budget=2, n_seeds=3)
    assert sc == Scale(main_runs=1, main_budget=2, other_runs=1, other_budget=2, mc_seeds=3)
    assert resolve_scale("paper") is SCALES["paper"]
    with pytest.raises(ValueError, match="scale must be one of"):
        resolve_scale("huge")
    with pytest.raises(ValueError, match="budget must be an integer >= 1"):
        resolve_scale("smoke", budget=0)


def test_small_run_writes_every_file_and_resumes(tmp_path):
    kw = dict(runs=1, budget=2, n_seeds=1, trajectories=["lawnmower"], simulate_figures=False, formats=("png",),
              progress=False)
    r = run_compare(tmp_path, "smoke", **kw)
    for name in ("study.db", "table4.csv", "table4.md", "tuned_params.csv", "mann_whitney.json",
                 "convergence_bo_pso.png", "montecarlo.csv", "findings.csv", "findings.md", "wall_time.json",
                 "compare.json", "tuning_results.csv", "montecarlo_summary.csv", "montecarlo_boxplot.png"):
        assert (tmp_path / name).is_file(), name
        if name != "study.db":
            assert str(tmp_path / name) in r.written, name
    with StudyStore.open(tmp_path / "study.db") as store:
        assert store.study_names() == ["sins-open-bo-0", "sins-open-pso-0", "sins-closed-bo-0", "hmm-open-bo-0",
                                       "hmm-closed-bo-0", "mains-open-bo-0", "mains-closed-bo-0"]
        assert all(store.count_evaluations(n) == 2 for n in store.study_names())
    t4 = pd.read_csv(tmp_path / "table4.csv")
    assert t4[["filter", "loop"]].values.tolist() == [[f.upper(), lp] for f in nanoauv.FILTERS for lp in ("open", "closed")]
    assert (t4["bo_runs"] == 1).all() and t4["nominal_J_m"].notna().all()
    assert t4[t4["filter"] == "MAINS"][["paper_nominal_m", "paper_best_m", "paper_worst_m"]].isna().all().all()
    pd.testing.assert_frame_equal(t4, r.table4)
    mw = json.loads((tmp_path / "mann_whitney.json").read_text())
    assert len(mw["bo_final_J_m"]) == len(mw["pso_final_J_m"]) == 1 and mw == r.mann_whitney
    summary = json.loads((tmp_path / "compare.json").read_text())
    assert summary["main_budget"] == 2 and summary["mc_seeds"] == 1 and len(summary["montecarlo"]) == 9
    assert summary["filters"] == list(nanoauv.FILTERS)
    assert json.loads((tmp_path / "wall_time.json").read_text())["profile"] == "paper"
    assert len(r.montecarlo) == 9 and set(r.montecarlo["trajectory"]) == {"lawnmower"}
    assert {"MAINS nominal", "MAINS OL-tuned", "MAINS CL-tuned"} <= set(r.montecarlo["config"])
    # Running again resumes every study (nothing new) and reproduces the tables.
    again = run_compare(tmp_path, "smoke", **kw)
    pd.testing.assert_frame_equal(again.table4, r.table4)
    pd.testing.assert_frame_equal(again.montecarlo, r.montecarlo)


def test_mains_only_run_skips_bo_vs_pso(tmp_path):
    r = run_compare(tmp_path, "smoke", filters=["mains"], runs=1, budget=2, n_seeds=1, trajectories=["lawnmower"],
                    simulate_figures=False, formats=("png",), progress=False)
    with StudyStore.open(tmp_path / "study.db") as store:
        assert store.study_names() == ["mains-open-bo-0", "mains-closed-bo-0"]
        settings = store.read_settings("mains-open-bo-0")
    assert (settings["filter"], settings["optimizer"], settings["seed"]) == ("mains", "bo", 0)
    t4 = pd.read_csv(tmp_path / "table4.csv")
    assert t4[["filter", "loop"]].values.tolist() == [["MAINS", "open"], ["MAINS", "closed"]]
    assert t4[["paper_nominal_m", "paper_best_m", "paper_worst_m"]].isna().all().all()  # the paper has no MAINS
    nominal = nanoauv.objective(np.zeros(5), filter="mains", loop="open", trajectories=["lawnmower"])
    assert t4["nominal_J_m"].iloc[0] == pytest.approx(float(nominal["J_uncensored"].iloc[0]), rel=1e-12)
    assert (t4["bo_runs"] == 1).all() and (t4["bo_best_J_m"] == t4["bo_worst_J_m"]).all()
    md = (tmp_path / "table4.md").read_text().splitlines()
    assert len(md) == 4 and all(line.endswith("| — | — | — |") for line in md[2:])
    # No BO-vs-PSO comparison: the main case is SINS open loop; the file says why, no figure.
    mw = json.loads((tmp_path / "mann_whitney.json").read_text())
    assert mw["bo_final_J_m"] == mw["pso_final_J_m"] == [] and "not run" in mw["conclusion"]
    assert "mains" in mw["conclusion"] and "SINS open loop" in mw["conclusion"]
    assert not (tmp_path / "convergence_bo_pso.png").exists()
    assert "BO ~ PSO" not in set(r.findings["finding"])
    assert set(r.findings["comparison"].str.split().str[0]) == {"MAINS"}
    assert list(r.configs) == ["MAINS nominal", "MAINS OL-tuned", "MAINS CL-tuned"] and len(r.montecarlo) == 3
    assert json.loads((tmp_path / "compare.json").read_text())["filters"] == ["mains"]
    tuning = pd.read_csv(tmp_path / "tuning_results.csv")
    assert set(tuning["filter"]) == {"mains"}
    with pytest.raises(ValueError, match="filters must be one of 'sins', 'hmm', 'mains'; got 'ekf'"):
        run_compare(tmp_path / "bad", "smoke", filters=["ekf"])
    assert not (tmp_path / "bad").exists()  # refused before any work


def test_without_montecarlo(tmp_path):
    r = run_compare(tmp_path, Scale(1, 2, 1, 2, 1), trajectories=["lawnmower"], montecarlo=False,
                    simulate_figures=False, formats=("png",), progress=False)
    assert r.montecarlo is None and not (tmp_path / "montecarlo.csv").exists()
    assert set(r.findings["finding"]) <= {"BO ~ PSO"}
    assert json.loads((tmp_path / "compare.json").read_text())["scale"] == "custom"
