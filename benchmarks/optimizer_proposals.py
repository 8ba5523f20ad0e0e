"""Where each optimiser proposes its points (issue 16's reading of the tuner benchmark): the
distance of each proposal from the incumbent, the J of the proposals and how often the
incumbent improves, within a window of evaluations.

    python benchmarks/optimizer_proposals.py --db runs/optimizers.db --cases sins:closed \\
        --window 26 100

Reads the studies that ``benchmarks/optimizers.py`` stored (study names
``opt-{filter}-{loop}-{label}-s{seed}``; several ``--db`` may be given). For every evaluation i
in the window (1-based, inclusive) with an incumbent (a feasible evaluation before it):
- ``dist``: the Euclidean distance of its parameter vector from the incumbent's, in the units
  the optimisers search in (log10 multipliers ``a1..a5``; the box is [-3, 3]^5, so its diagonal
  is 13.4);
- ``J``: its J (m) as stored (``J_m``: a crashed evaluation counts with the objective's censored
  value);
- an improvement: a feasible J below the incumbent's.

Prints, per case and optimiser: the number of studies, the median ``dist`` over every proposal
of the window (pooled over the studies), the fraction with ``dist <= --near``, the median J of
the proposals, and the improvements per study (median and total). Low ``dist`` with few
improvements is what over-exploitation looks like; a broad search with bad J is the opposite.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np
import pandas as pd

from nanoauv.studies import trials_frame

NAME = re.compile(r"^opt-(?P<filter>[a-z]+)-(?P<loop>open|closed)-(?P<label>.+)-s(?P<seed>\d+)$")


def study_stats(df: pd.DataFrame, lo: int, hi: int) -> dict[str, object]:
    """Per-proposal distances and J of one study's evaluations ``lo..hi`` (1-based)."""
    df = df.sort_values("index").reset_index(drop=True)
    params = [c for c in df.columns if re.fullmatch(r"a\d+", str(c))]
    x = df[params].to_numpy(dtype=float)
    j = df["J_m"].to_numpy(dtype=float)
    feas = df["feasible"].to_numpy(dtype=bool)
    dist, js, improved = [], [], 0
    best, arg = np.inf, -1
    for i in range(len(df)):
        if lo - 1 <= i <= hi - 1 and arg >= 0:
            dist.append(float(np.linalg.norm(x[i] - x[arg])))
            js.append(j[i])
            if feas[i] and j[i] < best:
                improved += 1
        if feas[i] and j[i] < best:
            best, arg = j[i], i
    return {"dist": dist, "J": js, "improvements": improved}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--db", nargs="+", required=True, help="study databases of benchmarks/optimizers.py")
    ap.add_argument("--cases", nargs="+", help="filter:loop pairs (default: every case stored)")
    ap.add_argument("--optimizers", nargs="+", help="labels (default: every one stored)")
    ap.add_argument("--window", nargs=2, type=int, default=(26, 100), metavar=("FIRST", "LAST"),
                    help="evaluations (1-based, inclusive; default 26 100)")
    ap.add_argument("--near", type=float, default=1.0, help="the distance counted as near (log10 units)")
    args = ap.parse_args(argv)
    lo, hi = args.window
    if not 1 <= lo <= hi:
        raise SystemExit(f"--window: need 1 <= FIRST <= LAST, got {lo} {hi}")
    frames = []
    for db in args.db:
        if not Path(db).exists():
            raise SystemExit(f"--db: {db} does not exist")
        frames.append(trials_frame(db))
    every = pd.concat(frames, ignore_index=True).drop_duplicates(["study_name", "index"])
    rows: dict[tuple[str, str], list[dict[str, object]]] = {}
    for name, df in every.groupby("study_name"):
        m = NAME.match(str(name))
        if m is None:
            continue
        case, label = f"{m['filter']}:{m['loop']}", m["label"]
        if (args.cases and case not in args.cases) or (args.optimizers and label not in args.optimizers):
            continue
        if len(df) < hi:
            continue  # an unfinished study would bias the window
        rows.setdefault((case, label), []).append(study_stats(df, lo, hi))
    if not rows:
        raise SystemExit("no complete study matches --cases/--optimizers/--window in --db")
    print(f"evaluations {lo}-{hi}; distances in log10 units; near: <= {args.near:g}")
    print(f"{'case':<13} {'optimizer':<12} {'n':>2} {'median dist':>11} {'near':>6} "
          f"{'median J (m)':>12} {'improvements/study':>18} {'total':>5}")
    for (case, label), st in sorted(rows.items()):
        d = np.concatenate([np.asarray(s["dist"], dtype=float) for s in st])
        j = np.concatenate([np.asarray(s["J"], dtype=float) for s in st])
        imp = [int(s["improvements"]) for s in st]  # type: ignore[call-overload]
        print(f"{case:<13} {label:<12} {len(st):>2} {np.median(d):>11.2f} {np.mean(d <= args.near):>6.0%} "
              f"{np.median(j[np.isfinite(j)]):>12.2f} {np.median(imp):>18.1f} {sum(imp):>5}")


if __name__ == "__main__":
    main()
