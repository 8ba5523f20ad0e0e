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
