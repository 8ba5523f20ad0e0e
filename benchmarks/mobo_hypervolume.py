"""Hypervolume after a budget of evaluations: MOBO (ParEGO) vs NSGA-II vs random search.

Synthetic 2-objective problems on [-3, 3]^5 (``u`` = the point scaled to the unit cube):

* ``zdt1``: ZDT1 (Zitzler, Deb & Thiele 2000), ``f1 = u1``, ``f2 = h (1 - sqrt(u1 / h))``,
  ``h = 1 + 9 mean(u2..u5)``, both + 0.01 (positive, for the log transform); hypervolume
  reference point (1.1, 10) (``--ref`` to change; the true front's hypervolume is printed).
* ``decades``: two log-quadratic "errors" ``f_j = 10^(|x - c_j|^2 / 30)``, ``c_1 = (1, -1, 0.5, 0,
  -0.5)``, ``c_2 = (-1, 1, 0, 0.5, 0.5)``: positive, spanning about four decades over the box
  like the tuning errors; the Pareto set is the segment c_1 c_2, the front runs from (1, 2.07)
  to (2.07, 1); reference point (3, 3).

For each optimiser and seed one run of ``--budget`` evaluations (one point per ask); printed:
the hypervolume per seed, the median, and the two-sided Mann-Whitney U p-value
(``scipy.stats.mannwhitneyu``) of each optimiser against random search and of MOBO against
NSGA-II (with 5 seeds the smallest possible two-sided p is 2/252 = 0.0079).

    PYTHONPATH=python python3 benchmarks/mobo_hypervolume.py [--problem zdt1] [--budget 100] [--seeds 5]
        [--mobo-options '{"y_transform": null}'] [--pop-size 10]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

C1 = np.array([1.0, -1.0, 0.5, 0.0, -0.5])
C2 = np.array([-1.0, 1.0, 0.0, 0.5, 0.5])


def zdt1(X: np.ndarray) -> np.ndarray:
    U = (np.atleast_2d(X) + 3.0) / 6.0
    f1 = U[:, 0]
    h = 1.0 + 9.0 * U[:, 1:].mean(axis=1)
    return np.c_[f1, h * (1.0 - np.sqrt(f1 / h))] + 0.01


def decades(X: np.ndarray) -> np.ndarray:
    X = np.atleast_2d(X)
    return np.c_[10.0 ** (np.sum((X - C1) ** 2, axis=1) / 30.0), 10.0 ** (np.sum((X - C2) ** 2, axis=1) / 30.0)]


PROBLEMS = {"zdt1": (zdt1, (1.1, 10.0)), "decades": (decades, (3.0, 3.0))}


def true_front(problem: str) -> np.ndarray:
    t = np.linspace(0.0, 1.0, 2001)
    if problem == "zdt1":
        return np.c_[t, 1.0 - np.sqrt(t)] + 0.01
    X = C1 + t[:, None] * (C2 - C1)
    return decades(X)


def run(opt, fn, budget: int) -> tuple[float, int]:
    """Run to the budget; return (seconds, number of exact duplicate proposals)."""
    t0 = time.perf_counter()
    while opt.n_told < budget:
        x = opt.ask(1)
        opt.tell(x, fn(x))
    X = opt.history[opt.param_names].to_numpy()
    return time.perf_counter() - t0, len(X) - len(np.unique(X, axis=0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--problem", choices=sorted(PROBLEMS), default="zdt1", help="test problem (default zdt1)")
    ap.add_argument("--budget", type=int, default=100, help="evaluations per run (default 100)")
    ap.add_argument("--seeds", type=int, default=5, help="seeds 0..n-1 (default 5)")
    ap.add_argument("--ref", type=float, nargs=2, default=None, help="hypervolume reference point")
    ap.add_argument("--mobo-options", default="{}", help="JSON dict of extra MultiObjectiveBO keywords")
    ap.add_argument("--pop-size", type=int, default=10, help="NSGA-II population size (default 10, the class's)")
    ap.add_argument("--only", default="mobo,nsga2,random", help="comma-separated optimisers to run")
    args = ap.parse_args()

    from scipy.stats import mannwhitneyu

    from nanoauv.tuning import NSGA2, MultiObjectiveBO, RandomSearch
    from nanoauv.tuning.multi import _hv, non_dominated

    fn, ref0 = PROBLEMS[args.problem]
    ref = np.asarray(args.ref if args.ref is not None else ref0, dtype=float)
    mobo_opts = json.loads(args.mobo_options)
    hv: dict[str, list[float]] = {}
    for name in args.only.split(","):
        hv[name] = []
        for s in range(args.seeds):
            if name == "random":
                X = RandomSearch(budget=args.budget, seed=s).ask(args.budget)
                F = fn(X)
                hv[name].append(_hv(F[non_dominated(F)], ref))
                continue
            if name == "mobo":
                opt = MultiObjectiveBO(budget=args.budget, seed=s, **mobo_opts)
            else:
                opt = NSGA2(budget=args.budget, seed=s, pop_size=args.pop_size)
            secs, dup = run(opt, fn, args.budget)
            hv[name].append(opt.hypervolume(ref))
            print(f"  {name} seed {s}: hv {hv[name][-1]:.4f}  {secs:.1f} s  duplicates {dup}", flush=True)
    print(f"problem {args.problem}, budget {args.budget}, seeds 0..{args.seeds - 1}, ref {ref.tolist()}, "
          f"true-front hv {_hv(true_front(args.problem), ref):.4f}; mobo options {mobo_opts}, "
          f"nsga2 pop_size {args.pop_size}")
    for name, v in hv.items():
        print(f"{name:<8} median {np.median(v):.4f}   per seed {np.round(v, 4).tolist()}")
    pairs = [(a, "random") for a in hv if a != "random" and "random" in hv]
    if "mobo" in hv and "nsga2" in hv:
        pairs.append(("mobo", "nsga2"))
    for a, b in pairs:
        p = mannwhitneyu(hv[a], hv[b], alternative="two-sided").pvalue
        print(f"Mann-Whitney {a} vs {b}: p = {p:.4f}")


if __name__ == "__main__":
    main()
