"""The paper's findings as tests (nanoauv.report) and the main job's --profile switch."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.stats import fisher_exact, mannwhitneyu

from nanoauv.report import (
    PAPER_TABLE4,
    best_per_study,
    bo_pso_mann_whitney,
    convergence_histories,
    findings_markdown,
    markdown_table,
    paper_findings,
    table4,
    tuned_vectors,
    tuning_table,
)

ROOT = Path(__file__).resolve().parents[1]


def _mc(rng):
    rows = []
    spec = {  # config: (goal probability, median tracking error)
        "SINS nominal": (0.80, 6.0), "SINS OL-tuned": (0.95, 3.0), "SINS CL-tuned": (0.97, 2.0),
        "HMM nominal": (0.90, 5.0), "HMM OL-tuned": (0.85, 3.5), "HMM CL-tuned": (1.00, 2.5),
    }
    for name, (p, med) in spec.items():
        for _k in range(60):
            rows.append({"config": name, "goal_reached": bool(rng.random() < p),
                         "max_tracking_error_m": float(med * rng.lognormal(0.0, 0.3))})
    return pd.DataFrame(rows)


def test_findings_match_scipy_on_the_same_data():
    mc = _mc(np.random.default_rng(3))
    best = pd.DataFrame({"filter": "sins", "loop": "open", "optimizer": ["bo"] * 5 + ["pso"] * 5,
                         "J_best": [0.53, 0.52, 0.54, 0.53, 0.55, 0.54, 0.56, 0.55, 0.58, 0.66]})
    f = paper_findings(best, mc)
    assert set(f["finding"]) == {"tuning helps", "OL-optimal != CL-optimal", "BO ~ PSO", "nominal SINS fewer goals"}
    row = f[(f["finding"] == "tuning helps") & (f["comparison"] == "SINS nominal vs CL-tuned")
            & f["test"].str.startswith("Fisher")].iloc[0]
    g = lambda n: mc[mc["config"] == n]["goal_reached"]  # noqa: E731
    a, b = int(g("SINS nominal").sum()), int(g("SINS CL-tuned").sum())
    assert row["p_value"] == pytest.approx(fisher_exact([[a, 60 - a], [b, 60 - b]]).pvalue)
    assert row["detail"] == f"{a}/60 vs {b}/60"
    row = f[(f["finding"] == "OL-optimal != CL-optimal") & (f["comparison"] == "HMM CL-tuned vs OL-tuned")
            & f["test"].str.startswith("Mann")].iloc[0]
    t = lambda n: mc[(mc["config"] == n) & mc["goal_reached"]]["max_tracking_error_m"]  # noqa: E731
    assert row["p_value"] == pytest.approx(mannwhitneyu(t("HMM CL-tuned"), t("HMM OL-tuned")).pvalue)
    assert row["p_value"] < 0.05  # 2.5 m against 3.5 m medians over ~50 runs each
    bo = f[f["finding"] == "BO ~ PSO"].iloc[0]
    assert bo["p_value"] == pytest.approx(mannwhitneyu([0.53, 0.52, 0.54, 0.53, 0.55],
                                                       [0.54, 0.56, 0.55, 0.58, 0.66]).pvalue)
    md = findings_markdown({"paper": f, "extended": f})
    assert md.startswith("| finding | paper | paper profile | extended profile |")
    assert md.count("\n") == 2 + len(f)


def test_findings_skip_what_is_missing():
    f = paper_findings(None, None)
    assert f.empty and list(f.columns)[:3] == ["finding", "test", "comparison"]
    mc = _mc(np.random.default_rng(0))
    f = paper_findings(None, mc[mc["config"].str.startswith("HMM")])
    assert set(f["finding"]) == {"tuning helps", "OL-optimal != CL-optimal"}


def _evaluations():
    """A read_evaluations-like frame: two BO and one PSO run of SINS OL, one BO run of HMM CL."""
    rows = []
    for study, flt, lp, opt, Js in (("sins-open-bo-0", "sins", "open", "bo", [1.0, 0.8, 0.9]),
                                    ("sins-open-bo-1", "sins", "open", "bo", [1.2, float("nan"), 0.7]),
                                    ("sins-open-pso-0", "sins", "open", "pso", [0.95, 0.6, 0.65]),
                                    ("hmm-closed-bo-0", "hmm", "closed", "bo", [2.5, 2.0])):
        for k, J in enumerate(Js):
            rows.append({"study_name": study, "index": k, "filter": flt, "loop": lp, "optimizer": opt,
                         **{f"a{i}": 0.1 * k + i for i in range(1, 6)}, "J": J, "feasible": J == J and J != 0.6})
    return pd.DataFrame(rows)


def test_study_tables():
    ev = _evaluations()
    best = best_per_study(ev)
    assert best["study"].tolist() == sorted(ev["study_name"].unique())
    by = best.set_index("study")
    assert by.loc["sins-open-bo-1", "J_best"] == 0.7 and by.loc["sins-open-bo-1", "a1"] == pytest.approx(1.2)
    assert by.loc["sins-open-pso-0", "J_best"] == 0.65  # 0.6 is infeasible
    assert by.loc["sins-open-bo-0", "evaluations"] == 3
    t4 = table4(best, {case: 9.0 for case in PAPER_TABLE4})
    row = t4[(t4["filter"] == "SINS") & (t4["loop"] == "open")].iloc[0]
    assert (row["bo_best_J_m"], row["bo_worst_J_m"], row["bo_runs"]) == (0.7, 0.8, 2)
    assert row["paper_best_m"] == 0.544 and len(t4) == 4
    assert t4[t4["filter"] == "HMM"]["bo_runs"].tolist() == [0, 1]
    md = markdown_table(t4)
    assert md.splitlines()[0].startswith("| filter | loop | nominal_J_m |") and "| 0.700 |" in md
    assert md.count("\n") == 2 + len(t4)
    mw = bo_pso_mann_whitney(best)
    assert mw["bo_final_J_m"] == [0.8, 0.7] and mw["pso_final_J_m"] == [0.65]
    assert mw["p_value"] == pytest.approx(mannwhitneyu([0.8, 0.7], [0.65]).pvalue)
    tt = tuning_table(ev, {("sins", "open"): 1.4}).set_index(["filter", "loop"])
    assert tt.loc[("sins", "open"), "best"] == 0.65 and tt.loc[("sins", "open"), "worst"] == 0.8  # all runs
    assert tt.loc[("sins", "open"), "nominal"] == 1.4
    # runs are counted per optimiser, not pooled
    assert (tt.loc[("sins", "open"), "runs_bo"], tt.loc[("sins", "open"), "runs_pso"]) == (2, 1)
    assert tt.loc[("sins", "open"), "best_optimizer"] == "pso" and "runs" not in tt.columns
    assert tt.attrs["units"]["best"] == "m" and set(tt.attrs["units"]) == set(tt.columns) | {"filter", "loop"}
    assert tt.loc[("sins", "open"), "paper_best"] == PAPER_TABLE4[("sins", "open")][1]
    hist = convergence_histories(ev.iloc[::-1], "sins", "open")  # evaluation order restored
    assert list(hist) == ["BO", "PSO"] and len(hist["BO"]) == 2
    np.testing.assert_array_equal(hist["BO"][1], [1.2, np.nan, 0.7])
    np.testing.assert_array_equal(hist["PSO"][0], [0.95, np.nan, 0.65])
    # The vectors the report's figures run, with the study each came from (0.6 is infeasible).
    tv = tuned_vectors(ev)
    assert sorted(tv) == ["HMM CL-tuned", "SINS OL-tuned"]
    assert tv["SINS OL-tuned"]["study"] == "sins-open-pso-0" and tv["SINS OL-tuned"]["J"] == 0.65
    assert tv["SINS OL-tuned"]["params"] == pytest.approx([1.2, 2.2, 3.2, 4.2, 5.2])
    assert tv["HMM CL-tuned"]["study"] == "hmm-closed-bo-0" and tv["HMM CL-tuned"]["J"] == 2.0


def test_main_job_smoke_on_the_extended_profile(tmp_path):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "compare_bo_pso.py"), "--scale", "smoke",
                        "--profile", "extended", "--out", str(tmp_path / "c"), "--no-montecarlo"],
                       capture_output=True, text=True, env=env, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "profile extended" in r.stdout
    t4 = pd.read_csv(tmp_path / "c" / "table4.csv")
    assert len(t4) == 4 and (t4["bo_runs"] >= 1).all()
    # The study database records the profile: resuming it under the paper profile is refused.
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "compare_bo_pso.py"), "--scale", "smoke",
                        "--profile", "paper", "--out", str(tmp_path / "c"), "--no-montecarlo"],
                       capture_output=True, text=True, env=env, timeout=900)
    assert r.returncode != 0 and "was made with different settings: profile='extended', not 'paper'" in r.stderr
