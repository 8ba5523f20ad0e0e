"""benchmarks/optimizers.py end to end on a tiny budget: the real objective, the real optimisers, a
real study database; an earlier report's curves count as run (--read-curves)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "optimizers.py"


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=600,
                          cwd=ROOT)


def test_tiny_benchmark_writes_curves_table_and_figure_and_reuses_curves(tmp_path):
    common = ["--cases", "sins:open", "--optimizers", "bo-cmes", "random", "--seeds", "2", "--budget", "4",
              "--budgets", "2", "4", "--parallel", "1", "--quiet"]
    r = _run(*common, "--db", str(tmp_path / "a.db"), "--out", str(tmp_path / "a"))
    assert r.returncode == 0, r.stderr
    assert "4 studies to run" in r.stdout
    curves = pd.read_csv(tmp_path / "a" / "optimizers_curves.csv")
    assert len(curves) == 2 * 2 * 4
    assert set(curves["optimizer"]) == {"bo-cmes", "random"} and set(curves["seed"]) == {0, 1}
    # best-so-far never increases within a study
    for _, df in curves.groupby(["optimizer", "seed"]):
        j = df.sort_values("evaluations")["best_J_m"].to_numpy()
        assert (j[1:] <= j[:-1]).all()
    table = (tmp_path / "a" / "optimizers_table.md").read_text()
    assert "| 4 | bo-cmes | " in table and "vs random: U, p" in table
    assert (tmp_path / "a" / "optimizers_best_so_far.png").stat().st_size > 10_000
    # the curves of that report, read into a run on a new database: nothing left to run, same report
    r = _run(*common, "--db", str(tmp_path / "b.db"), "--out", str(tmp_path / "b"),
             "--read-curves", str(tmp_path / "a" / "optimizers_curves.csv"))
    assert r.returncode == 0, r.stderr
    assert "0 studies to run" in r.stdout
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "b" / "optimizers_curves.csv"), curves)
    assert (tmp_path / "b" / "optimizers_table.md").read_text() == table


def test_unknown_optimizer_is_one_line():
    r = _run("--optimizers", "bo-magic", "--report-only", "--db", "/nonexistent/x.db")
    assert r.returncode != 0
    assert "--optimizers: unknown ['bo-magic']" in r.stderr and "Traceback" not in r.stderr


def test_proposal_statistics_match_the_stored_evaluations(tmp_path):
    """benchmarks/optimizer_proposals.py on a real tiny benchmark database: its distances,
    proposal J and improvement counts agree with an independent reading of the trials table."""
    import importlib.util

    import numpy as np

    from nanoauv.studies import trials_frame

    db = tmp_path / "p.db"
    r = _run("--cases", "sins:open", "--optimizers", "random", "pso", "--seeds", "1", "--budget", "8",
             "--budgets", "8", "--parallel", "1", "--quiet", "--db", str(db), "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    spec = importlib.util.spec_from_file_location("optimizer_proposals", ROOT / "benchmarks" / "optimizer_proposals.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    every = trials_frame(db)
    for name, df in every.groupby("study_name"):
        st = mod.study_stats(df, 3, 8)
        df = df.sort_values("index").reset_index(drop=True)
        x = df[["a1", "a2", "a3", "a4", "a5"]].to_numpy()
        bsf = df["best_so_far_m"].to_numpy()
        want_d, want_j = [], []
        for i in range(2, 8):
            prev = df.iloc[:i]
            prev = prev[prev["feasible"]]
            if len(prev):
                inc = prev["J_m"].idxmin()
                want_d.append(float(np.sqrt(((x[i] - x[inc]) ** 2).sum())))
                want_j.append(float(df["J_m"].iat[i]))
        np.testing.assert_allclose(st["dist"], want_d, rtol=1e-12)
        np.testing.assert_allclose(st["J"], want_j, rtol=1e-12)
        b = np.where(np.isfinite(bsf), bsf, np.inf)
        assert st["improvements"] == int(np.sum(b[2:8] < b[1:7])), name
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "optimizer_proposals.py"), "--db", str(db),
                        "--window", "3", "8"], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert "sins:open     pso" in r.stdout and "sins:open     random" in r.stdout
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "optimizer_proposals.py"), "--db", str(db),
                        "--window", "3", "9"], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode != 0 and "no complete study" in r.stderr and "Traceback" not in r.stderr
