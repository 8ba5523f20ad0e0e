"""Overhead of one multi-objective BO (ParEGO) ask+tell at 200 observations in 5-D, 2 objectives.

The optimiser is told 200 observations of a ZDT1-like test function on [-3, 3]^5 (uniform random
points, seeded; ``f1 = u1``, ``f2 = h (1 - sqrt(u1 / h))`` with ``h = 1 + 9 mean(u2..u5)`` and
``u`` the point scaled to the unit cube, shifted by +0.01 so that both are positive for the
default log transform), then one ask() + tell() cycle is timed ``--reps`` times in steady state
(each repetition adds its observation, so they run at 200, 201, ... observations and include the
periodic hyperparameter re-optimisation, amortised). The one-off cost of building the
hyperparameter checkpoint chain when 200 points are told at once (the resume case) is reported
separately. Acceptance criterion of issue 14: median <= 0.2 s.

    PYTHONPATH=python python3 benchmarks/mobo_overhead.py [--reps 20] [--n-obs 200]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

DIM = 5


def zdt1(X: np.ndarray) -> np.ndarray:
    U = (np.atleast_2d(X) + 3.0) / 6.0
    f1 = U[:, 0]
    h = 1.0 + 9.0 * U[:, 1:].mean(axis=1)
    return np.c_[f1, h * (1.0 - np.sqrt(f1 / h))] + 0.01


def bench(n_obs: int, reps: int, **options: object) -> tuple[list[float], float]:
    from nanoauv.tuning import MultiObjectiveBO

    X = np.random.default_rng(0).uniform(-3.0, 3.0, size=(n_obs, DIM))
    opt = MultiObjectiveBO(budget=n_obs + reps + 1, seed=0, **options)  # type: ignore[arg-type]
    opt.tell(X, zdt1(X))
    t0 = time.perf_counter()
    x = opt.ask()  # builds the hyperparameter checkpoint chain once
    chain = time.perf_counter() - t0
    opt.tell(x, zdt1(x))
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        x = opt.ask()
        opt.tell(x, zdt1(x))
        times.append(time.perf_counter() - t0)
    return times, chain


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reps", type=int, default=20, help="timed ask+tell cycles (default 20)")
    ap.add_argument("--n-obs", type=int, default=200, help="observations told before timing (default 200)")
    args = ap.parse_args()
    times, chain = bench(args.n_obs, args.reps)
    a = np.asarray(times)
    print(f"MultiObjectiveBO ask+tell at {args.n_obs} observations in {DIM}-D, 2 objectives (seconds per cycle)")
    print(f"{'reps':>6}{'mean':>9}{'median':>9}{'min':>9}{'max':>9}")
    print(f"{len(a):>6}{a.mean():>9.3f}{np.median(a):>9.3f}{a.min():>9.3f}{a.max():>9.3f}")
    print(f"acceptance (median <= 0.2 s): {'met' if np.median(a) <= 0.2 else 'NOT met'}")
    print(f"one-off: first ask after telling {args.n_obs} points at once (hyperparameter chain): {chain:.2f} s")


if __name__ == "__main__":
    main()
