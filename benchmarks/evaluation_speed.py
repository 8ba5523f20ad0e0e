"""Throughput of the batch evaluator, measured from Python.

    python benchmarks/evaluation_speed.py [--repeats 3]

Prints (1) the wall time of one closed-loop evaluation of one parameter vector (three
trajectories) on one thread, per filter; (2) the throughput of a batch of 16 vectors on 1 and on
2 threads and the speed-up; (3) the wall time of a full paper-scale Monte Carlo (2160 closed-loop
runs: 6 configurations x 3 trajectories x 120 seeds) when ``--montecarlo`` is given.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import nanoauv


def timed(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--montecarlo", action="store_true", help="also time the 2160-run Monte Carlo")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    batch = rng.uniform(-1.0, 1.0, size=(16, 5))
    for flt in nanoauv.FILTERS:
        t1 = timed(lambda flt=flt: nanoauv.evaluate(np.zeros(5), filter=flt, loop="closed", threads=1), args.repeats)
        print(f"{flt}: one closed-loop evaluation (3 trajectories, 1 thread): {t1:.3f} s")
        tb1 = timed(lambda flt=flt: nanoauv.evaluate(batch, filter=flt, loop="closed", threads=1), 1)
        tb2 = timed(lambda flt=flt: nanoauv.evaluate(batch, filter=flt, loop="closed", threads=2), 1)
        print(f"{flt}: batch of 16 vectors (48 runs): 1 thread {tb1:.2f} s ({48 / tb1:.1f} runs/s), "
              f"2 threads {tb2:.2f} s ({48 / tb2:.1f} runs/s), speed-up {tb1 / tb2:.2f}x")
    if args.montecarlo:
        configs = {f"{f}-{k}": {"filter": f, "params": p} for f in nanoauv.FILTERS
                   for k, p in (("nominal", [0.0] * 5), ("a", [0.5, -0.5, 0.5, -0.5, 0.5]), ("b", [-1.0, 1.0, 0.0, 1.0, -1.0]))}
        t0 = time.perf_counter()
        mc = nanoauv.monte_carlo(configs, n_seeds=120, progress=True)
        t = time.perf_counter() - t0
        print(f"Monte Carlo: {len(mc)} closed-loop runs in {t:.1f} s ({len(mc) / t:.1f} runs/s)")


if __name__ == "__main__":
    main()
