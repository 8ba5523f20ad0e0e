"""Multi-objective tuning benchmark (issue 14): ParEGO BO (``mobo``) against pymoo's NSGA-II on the
Pareto front of open-loop RMS position error against closed-loop tracking error, per filter, over
several seeds; then the tuning heuristics over all evaluations.

    python benchmarks/pareto_hypervolume.py --filters sins hmm --budget 100 --seeds 5 \
        --db runs/pareto.db --tuned runs/main_job_study.db --out docs/figures

Writes, per filter F: ``pareto_hypervolume_F.png`` (median hypervolume against evaluations with
interquartile bands, Mann-Whitney U on the final hypervolume), ``pareto_front_F.png`` (the front
of all studies of F pooled, with nominal and the single-objective optima of ``--tuned``); and
``pareto_hypervolume_table.md`` (hypervolume at 25/50/100 % of the budget, medians, U, p, and the
wall time of each study), ``pareto_heuristics.md`` ("what to tune for tracking") and
``pareto_correlations.csv``. Every study is stored in ``--db`` as it runs: a rerun resumes.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd

import nanoauv
from nanoauv.pareto import pareto_marks
from nanoauv.pareto_analysis import (
    compare_final_hypervolume,
    hypervolume_curves,
    pareto_front,
    reference_point,
)
from nanoauv.pareto_heuristics import heuristics, heuristics_markdown
from nanoauv.pareto_study import DEFAULT_OBJECTIVES, run_pareto_study
from nanoauv.plots_pareto import plot_hypervolume, plot_pareto
from nanoauv.studies import trials_frame

OPTIMIZERS = ("mobo", "nsga2")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--filters", nargs="+", default=["sins", "hmm"], choices=nanoauv.FILTERS)
    ap.add_argument("--budget", type=int, default=100)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--db", default="runs/pareto.db")
    ap.add_argument("--tuned", default=None, help="the main job's study database (single-objective optima)")
    ap.add_argument("--out", default="docs/figures")
    ap.add_argument("--boot", type=int, default=2000)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    objs = DEFAULT_OBJECTIVES
    walls: dict[str, float] = {}
    wall_file = Path(args.db).with_suffix(".walls.json")
    if wall_file.exists():
        walls = json.loads(wall_file.read_text())
    for flt in args.filters:
        for opt in OPTIMIZERS:
            for seed in range(args.seeds):
                t0 = time.perf_counter()
                s = run_pareto_study(filter=flt, db=args.db, optimizer=opt, budget=args.budget, seed=seed,
                                     progress=False)
                if s.new_evaluations:
                    walls[s.name] = time.perf_counter() - t0
                    wall_file.write_text(json.dumps(walls, indent=1))
                print(f"{s.name}: {s.n_evaluations} evaluations, {walls.get(s.name, float('nan')):.0f} s", flush=True)

    every = trials_frame(args.db)
    every = every[every["study_name"].str.contains("-pareto-")]
    lines = ["| filter | k | MOBO median HV | NSGA-II median HV | U | p (Mann-Whitney, two-sided) | n |",
             "|---|---|---|---|---|---|---|"]
    results = {}
    for flt in args.filters:
        df = every[every["filter"] == flt]
        ref = reference_point(df, objs)
        curves = hypervolume_curves(df, objs, ref, by=("optimizer", "seed"))
        final = compare_final_hypervolume(curves, "mobo", "nsga2")
        for k in sorted({max(1, args.budget // 4), args.budget // 2, args.budget}):
            c = compare_final_hypervolume(curves, "mobo", "nsga2", evaluations=k)
            lines.append(f"| {flt} | {k} | {c['median_a']:.4g} | {c['median_b']:.4g} | {c['U']:.0f} | {c['p']:.3g} | "
                         f"{c['n_a']} + {c['n_b']} |")
        plot_hypervolume(curves, out / f"pareto_hypervolume_{flt}", comparison=final, filter=flt, formats=("png",))
        front = pareto_front(df, objs)
        marks = pareto_marks(flt, tuned=args.tuned)
        plot_pareto(df, front, out / f"pareto_front_{flt}", objectives=objs, filter=flt, formats=("png",),
                    marks={str(r["label"]): r for _, r in marks.iterrows()})
        front_cols = ["study_name", "index", *[f"a{i}" for i in range(1, 6)], *objs]
        front[front_cols].to_csv(out / f"pareto_front_{flt}.csv", index=False, float_format="%.6g")
        results[flt] = heuristics(df, flt, n_boot=args.boot)
        print(f"{flt}: reference point {np.round(ref, 4).tolist()}, final HV MOBO {final['median_a']:.4g} vs "
              f"NSGA-II {final['median_b']:.4g}, p = {final['p']:.3g}", flush=True)
    per_study = pd.Series(walls)
    lines += ["", "Wall time per study (s), median [min, max]: " + "; ".join(
        f"{flt} {opt} {np.median(v):.0f} [{np.min(v):.0f}, {np.max(v):.0f}]"
        for flt in args.filters for opt in OPTIMIZERS
        if len(v := per_study[[n for n in per_study.index if n.startswith(f"{flt}-pareto-{opt}-")]].to_numpy()))]
    (out / "pareto_hypervolume_table.md").write_text("\n".join(lines) + "\n")
    (out / "pareto_heuristics.md").write_text(heuristics_markdown(results))
    pd.concat([t.assign(filter=f, table=name) for f, h in results.items()
               for name, t in (("tracking", h.tracking), ("tuning", h.tuning))]).to_csv(
        out / "pareto_correlations.csv", index=False, float_format="%.4g")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
