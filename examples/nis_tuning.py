"""Tuning without ground truth: the NIS criterion against the paper's RMS criterion.

    python examples/nis_tuning.py                       # budget 100, 30 held-out seeds, out/nis_tuning/
    python examples/nis_tuning.py --budget 20 --seeds 5 --out /tmp/nis

For SINS and HMM (paper profile, open loop, the paper's training missions and outage), three
tuning vectors:

* ``nominal``: a = 0;
* ``rms``: BO on the paper's criterion, the RMS position error against the truth
  (``criterion="rms"``, the g <= 3 deg constraint);
* ``nis``: BO on the NIS criterion of Chen et al. (2018), ``J = sum_s |ln(ANIS_s / m_s)|``
  (``criterion="nis"``), which needs no truth, on the same simulated missions;
* ``nis-log``: BO on the NIS criterion of ONE logged mission (a lawnmower run written as a ROS 2
  bag and replayed: ``run_study(log=bag, criterion="nis")``), the real-vehicle workflow.

Each vector is then judged on held-out seeds (never seen in tuning) of all three missions by the
truth RMS position error; pairs (same seed and mission) are compared with the Wilcoxon
signed-rank test. Writes ``nis_tuning.md`` (the table), ``vectors.json`` and ``heldout.csv``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

import nanoauv


def tune(filter: str, criterion: str, budget: int, db: Path, log: Path | None = None) -> np.ndarray:
    study = nanoauv.run_study(optimizer="bo", filter=filter, loop="open", budget=budget, db=db, seed=0,
                              criterion=criterion, log=log, progress=True)
    return np.asarray(study.best.x, dtype=float)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--budget", type=int, default=100, help="BO evaluations per study (default 100)")
    ap.add_argument("--seeds", type=int, default=30, help="held-out seeds per mission (default 30)")
    ap.add_argument("--seed-base", type=int, default=5000, help="first held-out seed (default 5000)")
    ap.add_argument("--out", default="out/nis_tuning", help="output directory")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    db = out / "studies.db"
    t0 = time.perf_counter()
    vectors: dict[str, dict[str, list[float]]] = {}
    for flt in ("sins", "hmm"):
        # the logged mission of the real-vehicle case: one open-loop lawnmower, as a ROS 2 bag
        bag = out / f"log_{flt}"
        if not bag.exists():
            run = nanoauv.simulate("lawnmower", navigation=flt, loop="open", seed=4242,
                                   outages=nanoauv.DEFAULT_OUTAGES)
            nanoauv.export_rosbag(run, bag)
        vectors[flt] = {
            "nominal": [0.0] * 5,
            "rms": tune(flt, "rms", args.budget, db).tolist(),
            "nis": tune(flt, "nis", args.budget, db).tolist(),
            "nis-log": tune(flt, "nis", args.budget, db, log=bag).tolist(),
        }
    (out / "vectors.json").write_text(json.dumps(vectors, indent=2))
    seeds = list(range(args.seed_base, args.seed_base + args.seeds))
    parts = []
    for flt, vecs in vectors.items():
        names = list(vecs)
        runs = nanoauv.evaluate(np.array([vecs[n] for n in names]), filter=flt, loop="open", seeds=seeds,
                                progress=True)
        runs["filter"], runs["vector"] = flt, [names[i] for i in runs["param_index"]]
        parts.append(runs)
    held = pd.concat(parts, ignore_index=True)
    held.to_csv(out / "heldout.csv", index=False)
    lines = [f"Held-out: {args.seeds} seeds x 3 missions per filter (seeds {seeds[0]}..{seeds[-1]}), open loop, "
             f"paper profile, 30 s USBL outage; BO budget {args.budget} per tuned vector.", "",
             "| filter | vector | a1..a5 | RMS position error, median [IQR] (m) | mean (m) | ANIS mag/ahrs, depth, usbl "
             "| crashed | vs nominal: Wilcoxon p (median ratio) | vs rms: Wilcoxon p (median ratio) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for flt, vecs in vectors.items():
        h = held[held["filter"] == flt]
        err = {n: h[h["vector"] == n].sort_values(["trajectory", "seed"]) for n in vecs}
        for n, a in vecs.items():
            e = err[n]["rms_position_error_m"].to_numpy()
            q1, med, q3 = np.percentile(e, [25, 50, 75])
            first = "anis_mag" if flt == "sins" else "anis_ahrs"
            anis = "/".join(f"{err[n][c].mean():.2f}" for c in (first, "anis_depth", "anis_usbl"))
            cmp = []
            for ref in ("nominal", "rms"):
                if ref == n:
                    cmp.append("—")
                    continue
                r = err[ref]["rms_position_error_m"].to_numpy()
                p = stats.wilcoxon(e, r).pvalue
                cmp.append(f"{p:.2g} ({np.median(e / r):.2f})")
            lines.append(f"| {flt.upper()} | {n} | {' '.join(f'{v:+.2f}' for v in a)} | {med:.3f} [{q1:.3f}, {q3:.3f}] "
                         f"| {e.mean():.3f} | {anis} | {int(err[n]['crashed'].sum())} | {cmp[0]} | {cmp[1]} |")
    lines += ["", f"Expected ANIS = measurement dimension: 3 (mag, ahrs, usbl), 1 (depth). "
              f"n = {3 * args.seeds} pairs per test. Wall time {time.perf_counter() - t0:.0f} s."]
    text = "\n".join(lines) + "\n"
    (out / "nis_tuning.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
