"""Writes ``legacy_study_v0.db`` and ``legacy_study_v0.json``: a study database in the format of
the code before the schema got a version row (commit 3cda5e8), and what that code read from it.

Kept for the record only: it ran once against the old code, and ``tests/test_storage.py``
checks that the current code migrates the database and reads every evaluation back identically.
Re-running it with the current code would write a versioned database, not a legacy one.

    PYTHONPATH=python python3 tests/data/make_legacy_study_db.py
"""

import json
import math
import sqlite3
from pathlib import Path

import numpy as np
import pandas as pd

import nanoauv
from nanoauv.cli import read_evaluations
from nanoauv.montecarlo import paper_configs

HERE = Path(__file__).resolve().parent
DB = HERE / "legacy_study_v0.db"


class Scripted:
    """A cheap evaluator cycling through a normal, a crashed, an infeasible (g > 3 deg) and a
    g = NaN outcome, with a few extra metric columns."""

    def __init__(self):
        self.calls = 0

    def __call__(self, x):
        rows = []
        for xi in np.atleast_2d(x):
            k = self.calls % 4
            self.calls += 1
            J = float(np.sum(xi**2)) + 0.5
            rows.append({
                "J": math.nan if k == 1 else J, "g": [1.0, math.nan, 4.5, math.nan][k],
                "crashed": k == 1, "crash_reason": "filter diverged" if k == 1 else None,
                "spiral_J": J / 3, "note": f"call {self.calls}", "goal": k != 2,
            })
        return pd.DataFrame(rows)


def main():
    for p in (DB, DB.with_name(DB.name + "-wal"), DB.with_name(DB.name + "-shm")):
        p.unlink(missing_ok=True)
    studies = [
        nanoauv.run_study(optimizer="bo", filter="sins", loop="open", budget=3, seed=0, trajectories=["lawnmower"],
                          db=DB, progress=False),
        nanoauv.run_study(optimizer="pso", filter="hmm", loop="closed", budget=3, seed=1, trajectories=["zigzag"],
                          db=DB, progress=False),
        nanoauv.run_study(optimizer="random", filter="hmm", loop="open", budget=5, seed=2, db=DB, progress=False,
                          evaluator=Scripted(), study_name="scripted"),
    ]
    con = sqlite3.connect(DB)
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    con.execute("VACUUM")
    raw = pd.read_sql_query("SELECT * FROM evaluations ORDER BY rowid", con)
    st = pd.read_sql_query("SELECT * FROM studies ORDER BY rowid", con)
    con.close()
    old = read_evaluations(DB)
    record = {
        "studies": st.to_dict(orient="records"),
        "evaluations": raw.astype(object).where(raw.notna(), None).to_dict(orient="records"),
        "history": {s.name: s.history.astype(object).where(s.history.notna(), None).to_dict(orient="list")
                    for s in studies},
        "read_evaluations_feasible": old["feasible"].astype(bool).tolist(),
        "paper_configs": paper_configs(DB, warn=False, allow_missing=True),
    }
    (HERE / "legacy_study_v0.json").write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
