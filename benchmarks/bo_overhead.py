"""Overhead of one BO ask+tell at 225 observations in 5-D: nanoauv vs scikit-optimize.

Both optimisers are given the same 225 observations of a smooth 5-D test
function (shifted, rotated quadratic plus a cosine ripple on [-3, 3]^5), then
one ask() + tell() cycle is timed, ``--reps`` times (each repetition adds the
new observation, so repetitions run at 225, 226, ... observations; for ours
this includes the periodic hyperparameter re-optimisation, amortised).
The one-off cost of building our hyperparameter checkpoint chain when 225
points are told at once (the resume case) is reported separately.

    PYTHONPATH=python python benchmarks/bo_overhead.py [--reps 15] [--skopt-reps 5] [--blas-threads 1]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

N_OBS = 225
DIM = 5


def objective(X: np.ndarray) -> np.ndarray:
    X = np.atleast_2d(X)
    rng = np.random.default_rng(123)
    Q, _ = np.linalg.qr(rng.standard_normal((DIM, DIM)))
    Z = (X - np.linspace(-1.0, 1.0, DIM)) @ Q
    return np.sum(Z**2 * np.arange(1, DIM + 1), axis=1) / DIM + 0.3 * np.sum(np.cos(2.0 * Z), axis=1)


def data(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    X = np.random.default_rng(seed).uniform(-3.0, 3.0, size=(N_OBS, DIM))
    return X, objective(X)


def bench_ours(reps: int) -> tuple[list[float], float]:
    from nanoauv.tuning import BayesianOptimizer

    X, y = data()
    opt = BayesianOptimizer(budget=N_OBS + reps + 1, seed=0)
    opt.tell(X, y)
    t0 = time.perf_counter()
    x = opt.ask()  # builds the hyperparameter checkpoint chain once
    chain = time.perf_counter() - t0
    opt.tell(x, objective(x))
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        x = opt.ask()
        opt.tell(x, objective(x))
        times.append(time.perf_counter() - t0)
    return times, chain


def bench_skopt(reps: int) -> list[float]:
    from skopt import Optimizer

    X, y = data()
    opt = Optimizer([(-3.0, 3.0)] * DIM, base_estimator="GP", acq_func="EI", random_state=0, n_initial_points=10)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        opt.tell(X.tolist(), y.tolist())
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            x = opt.ask()
            opt.tell(x, float(objective(np.asarray(x))[0]))
            times.append(time.perf_counter() - t0)
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reps", type=int, default=15, help="ask+tell cycles for nanoauv's BO")
    ap.add_argument("--skopt-reps", type=int, default=5, help="ask+tell cycles for skopt.Optimizer")
    ap.add_argument(
        "--blas-threads", type=int, default=None,
        help="limit BLAS threads globally (skopt too); ours always proposes with 1 BLAS thread",
    )
    args = ap.parse_args()
    if args.blas_threads is not None:
        from threadpoolctl import threadpool_limits

        threadpool_limits(limits=args.blas_threads, user_api="blas")

    ours, chain = bench_ours(args.reps)
    theirs = bench_skopt(args.skopt_reps)
    print(f"ask+tell at {N_OBS} observations in {DIM}-D (seconds per cycle)")
    print(f"{'optimizer':<36}{'reps':>6}{'mean':>9}{'median':>9}{'min':>9}{'max':>9}")
    for name, t in (("nanoauv.tuning.BayesianOptimizer", ours), ("skopt.Optimizer (GP, EI)", theirs)):
        a = np.asarray(t)
        print(f"{name:<36}{len(a):>6}{a.mean():>9.3f}{np.median(a):>9.3f}{a.min():>9.3f}{a.max():>9.3f}")
    print(f"speed-up (mean): {np.mean(theirs) / np.mean(ours):.1f}x")
    print(f"one-off: first ask after telling {N_OBS} points at once (hyperparameter chain): {chain:.2f} s")


if __name__ == "__main__":
    main()
