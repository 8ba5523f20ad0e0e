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

import nanoauv
from nanoauv.report import (
    PAPER_STATEMENTS,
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


def _mains_evaluations():
    """:func:`_evaluations` plus one BO run of each MAINS case."""
    rows = []
    for study, lp, Js in (("mains-open-bo-0", "open", [1.1, 0.5]), ("mains-closed-bo-0", "closed", [3.0, 2.2, 2.4])):
        for k, J in enumerate(Js):
            rows.append({"study_name": study, "index": k, "filter": "mains", "loop": lp, "optimizer": "bo",
                         **{f"a{i}": -0.1 * k for i in range(1, 6)}, "J": J, "feasible": True})
    return pd.concat([_evaluations(), pd.DataFrame(rows)], ignore_index=True)


def test_study_tables_with_mains():
    ev = _mains_evaluations()
    best = best_per_study(ev)
    assert best[best["filter"] == "mains"]["J_best"].tolist() == [2.2, 0.5]  # by study name
    nominal = {**{case: 9.0 for case in PAPER_TABLE4}, ("mains", "open"): 1.3, ("mains", "closed"): 3.2}
    t4 = table4(best, nominal)
    assert t4[["filter", "loop"]].values.tolist()[-2:] == [["MAINS", "open"], ["MAINS", "closed"]] and len(t4) == 6
    m = t4[t4["filter"] == "MAINS"].set_index("loop")
    assert m.loc["open", "nominal_J_m"] == 1.3 and m.loc["open", "bo_best_J_m"] == 0.5 and m.loc["open", "bo_runs"] == 1
    assert m[["paper_nominal_m", "paper_best_m", "paper_worst_m"]].isna().all().all()  # the paper has no MAINS
    # the paper's rows are those of a database without MAINS
    sins_hmm = best[best["filter"] != "mains"]
    pd.testing.assert_frame_equal(t4.iloc[:4], table4(sins_hmm, {case: 9.0 for case in PAPER_TABLE4}))
    md = markdown_table(t4).splitlines()
    assert md[-1] == "| MAINS | closed | 3.200 | 2.200 | 2.200 | 1 | — | — | — |"
    assert "| 1.410 | 0.544 | 0.597 |" in md[2] and "nan" not in "".join(md)
    # A case of `best` that `nominal` lacks follows the given ones, in filter order, its nominal J NaN.
    t = table4(best, {("hmm", "open"): 0.7})
    assert t[["filter", "loop"]].values.tolist() == [["HMM", "open"], ["SINS", "open"], ["HMM", "closed"],
                                                     ["MAINS", "open"], ["MAINS", "closed"]]
    assert t["nominal_J_m"].isna().tolist() == [False, True, True, True, True]
    tt = tuning_table(ev, {("mains", "open"): 1.3}).set_index(["filter", "loop"])
    assert tt.loc[("mains", "open"), "best"] == 0.5 and tt.loc[("mains", "open"), "nominal"] == 1.3
    assert tt.loc[("mains", "closed"), "runs_bo"] == 1 and tt.loc[("mains", "closed"), "runs_pso"] == 0
    assert np.isnan(tt.loc[("mains", "open"), ["paper_nominal", "paper_best", "paper_worst"]].to_numpy(float)).all()
    assert tt.loc[("sins", "open"), "paper_best"] == PAPER_TABLE4[("sins", "open")][1]
    tv = tuned_vectors(ev)
    assert tv["MAINS OL-tuned"] == {"params": pytest.approx([-0.1] * 5), "study": "mains-open-bo-0", "J": 0.5}
    np.testing.assert_array_equal(convergence_histories(ev, "mains", "closed")["BO"][0], [3.0, 2.2, 2.4])
    assert bo_pso_mann_whitney(best) == bo_pso_mann_whitney(sins_hmm)  # SINS open loop only


def test_findings_with_mains_leave_sins_and_hmm_unchanged():
    rng = np.random.default_rng(5)
    mc = _mc(rng)
    mains = pd.DataFrame([{"config": name, "goal_reached": bool(rng.random() < p),
                           "max_tracking_error_m": float(med * rng.lognormal(0.0, 0.3))}
                          for name, (p, med) in {"MAINS nominal": (0.9, 4.0), "MAINS OL-tuned": (0.95, 2.0),
                                                 "MAINS CL-tuned": (0.97, 1.5)}.items() for _ in range(60)])
    best = pd.DataFrame({"filter": "sins", "loop": "open", "optimizer": ["bo"] * 3 + ["pso"] * 3,
                         "J_best": [0.53, 0.52, 0.54, 0.55, 0.58, 0.66]})
    without = paper_findings(best, mc)
    both = paper_findings(best, pd.concat([mc, mains], ignore_index=True))
    is_mains = both["comparison"].str.startswith("MAINS ")
    pd.testing.assert_frame_equal(both[~is_mains].reset_index(drop=True), without)
    m = both[is_mains]
    assert m["comparison"].tolist() == ["MAINS nominal vs CL-tuned"] * 2 + ["MAINS CL-tuned vs OL-tuned"] * 2
    assert (m["paper"] == "— (not in the paper)").all()  # the paper has no MAINS: the test is ours
    row = m[m["test"].str.startswith("Fisher")].iloc[0]
    g = lambda n: int(mains[mains["config"] == n]["goal_reached"].sum())  # noqa: E731
    assert row["p_value"] == pytest.approx(
        fisher_exact([[g("MAINS nominal"), 60 - g("MAINS nominal")], [g("MAINS CL-tuned"), 60 - g("MAINS CL-tuned")]]).pvalue)
    md = findings_markdown({"paper": both}).splitlines()
    assert any(line.startswith("| tuning helps: MAINS nominal vs CL-tuned, goals reached | — (not in the paper) |")
               for line in md)
    assert any(line.startswith(f"| tuning helps: SINS nominal vs CL-tuned, goals reached | "
                               f"{PAPER_STATEMENTS['tuning helps']} |") for line in md)


def test_build_report_of_some_filters(tmp_path, study_db):
    from nanoauv.report import build_report

    db = tmp_path / "s.db"
    study_db(db, [dict(filter=f, loop=lp, a1=0.1 * k, a2=0, a3=0, a4=0, a5=0, J=2.0 - 0.1 * k, g=1.0, crashed=False)
                  for f in ("sins", "mains") for lp in ("open", "closed") for k in range(3)])
    written = build_report(tmp_path / "all", db=db, simulate_figures=False, formats=("png",))
    assert {str(tmp_path / "all" / f"convergence_{f}_{lp}.png") for f in ("sins", "mains") for lp in ("open", "closed")} \
        <= set(written)
    assert set(pd.read_csv(tmp_path / "all" / "tuning_results.csv")["filter"]) == {"sins", "mains"}
    written = build_report(tmp_path / "m", db=db, simulate_figures=False, formats=("png",), filters=["mains"])
    assert set(pd.read_csv(tmp_path / "m" / "tuning_results.csv")["filter"]) == {"mains"}
    assert not any("convergence_sins" in w for w in written)
    with pytest.raises(ValueError, match="holds no evaluation of a single-objective hmm study"):
        build_report(tmp_path / "h", db=db, simulate_figures=False, filters=["hmm"])
    with pytest.raises(ValueError, match="filters must be one of 'sins', 'hmm', 'mains'; got 'ekf'"):
        build_report(tmp_path / "e", db=db, simulate_figures=False, filters=["ekf"])


def test_main_job_smoke_on_the_extended_profile(tmp_path):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "compare_bo_pso.py"), "--scale", "smoke",
                        "--profile", "extended", "--out", str(tmp_path / "c"), "--no-montecarlo"],
                       capture_output=True, text=True, env=env, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "profile extended" in r.stdout
    t4 = pd.read_csv(tmp_path / "c" / "table4.csv")
    assert len(t4) == 2 * len(nanoauv.FILTERS) and (t4["bo_runs"] >= 1).all()
    # The study database records the profile: resuming it under the paper profile is refused.
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "compare_bo_pso.py"), "--scale", "smoke",
                        "--profile", "paper", "--out", str(tmp_path / "c"), "--no-montecarlo"],
                       capture_output=True, text=True, env=env, timeout=900)
    assert r.returncode != 0 and "was made with different settings: profile='extended', not 'paper'" in r.stderr
