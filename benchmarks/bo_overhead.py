"""Overhead of one BO ask+tell at 225 observations in 5-D: nanoauv vs scikit-optimize (issue 15).

Every optimiser is given the same 225 observations of a smooth 5-D test function (shifted,
rotated quadratic plus a cosine ripple on [-3, 3]^5), then one ask() + tell() cycle is timed,
``--reps`` times (each repetition adds the new observation, so repetitions run at 225, 226, ...
observations; for ours this includes the periodic hyperparameter re-optimisation, amortised).
Ours is timed for each acquisition, ``"cei"`` and ``"cmes"`` (the paper's); skopt's
``Optimizer(base_estimator="GP", acq_func="EI")`` in the same run.

The first ask after telling the 225 points at once (the resume case: it builds the
hyperparameter checkpoint chain) is timed separately, on ``--resume-reps`` fresh optimisers.

Times are wall clock (``time.perf_counter``); ``cpu`` is the process CPU time of the same cycles
(``time.process_time``), which a loaded machine inflates less. The load average is printed.

    PYTHONPATH=python python benchmarks/bo_overhead.py [--reps 15] [--skopt-reps 5] [--resume-reps 3]

Run it with ``PYTHONPATH`` pointing at another checkout to time another version of the package.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

N_OBS = 225
DIM = 5
ACQUISITIONS = ("cei", "cmes")


def objective(X: np.ndarray) -> np.ndarray:
    X = np.atleast_2d(X)
    rng = np.random.default_rng(123)
    Q, _ = np.linalg.qr(rng.standard_normal((DIM, DIM)))
    Z = (X - np.linspace(-1.0, 1.0, DIM)) @ Q
    return np.sum(Z**2 * np.arange(1, DIM + 1), axis=1) / DIM + 0.3 * np.sum(np.cos(2.0 * Z), axis=1)


def data(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    X = np.random.default_rng(seed).uniform(-3.0, 3.0, size=(N_OBS, DIM))
    return X, objective(X)


def _cycles(ask_tell: Callable[[], None], reps: int) -> tuple[list[float], list[float]]:
    wall, cpu = [], []
    for _ in range(reps):
        t0, c0 = time.perf_counter(), time.process_time()
        ask_tell()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return wall, cpu


def _ours(acquisition: str) -> Any:
    from nanoauv.tuning import BayesianOptimizer

    X, y = data()
    opt = BayesianOptimizer(budget=N_OBS + 200, seed=0, acquisition=acquisition)
    opt.tell(X, y)
    return opt


def bench_ours(acquisition: str, reps: int) -> tuple[list[float], list[float]]:
    opt = _ours(acquisition)
    x = opt.ask()  # builds the hyperparameter checkpoint chain once
    opt.tell(x, objective(x))

    def cycle() -> None:
        x = opt.ask()
        opt.tell(x, objective(x))

    return _cycles(cycle, reps)


def bench_resume(acquisition: str, reps: int) -> tuple[list[float], list[float]]:
    wall, cpu = [], []
    for _ in range(reps):
        opt = _ours(acquisition)
        t0, c0 = time.perf_counter(), time.process_time()
        opt.ask()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return wall, cpu


def bench_skopt(reps: int) -> tuple[list[float], list[float]]:
    from skopt import Optimizer

    X, y = data()
    opt = Optimizer([(-3.0, 3.0)] * DIM, base_estimator="GP", acq_func="EI", random_state=0, n_initial_points=10)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        opt.tell(X.tolist(), y.tolist())

        def cycle() -> None:
            x = opt.ask()
            opt.tell(x, float(objective(np.asarray(x))[0]))

        return _cycles(cycle, reps)


def _row(name: str, wall: list[float], cpu: list[float]) -> str:
    a = np.asarray(wall)
    return (f"{name:<34}{len(a):>5}{a.mean():>9.3f}{np.median(a):>9.3f}{a.min():>9.3f}{a.max():>9.3f}"
            f"{np.mean(cpu):>9.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reps", type=int, default=15, help="ask+tell cycles for nanoauv's BO, per acquisition")
    ap.add_argument("--skopt-reps", type=int, default=5, help="ask+tell cycles for skopt.Optimizer")
    ap.add_argument("--resume-reps", type=int, default=3, help="fresh optimisers timed on their first ask")
    ap.add_argument(
        "--acquisitions", default=",".join(ACQUISITIONS), help="comma-separated, of: " + ", ".join(ACQUISITIONS)
    )
    ap.add_argument(
        "--blas-threads", type=int, default=None,
        help="limit BLAS threads globally (skopt too); ours always proposes with 1 BLAS thread",
    )
    args = ap.parse_args()
    acqs = [a.strip() for a in args.acquisitions.split(",") if a.strip()]
    bad = sorted(set(acqs) - set(ACQUISITIONS))
    if bad:
        ap.error(f"--acquisitions: unknown {bad}; allowed: {', '.join(ACQUISITIONS)}")
    if args.blas_threads is not None:
        from threadpoolctl import threadpool_limits

        threadpool_limits(limits=args.blas_threads, user_api="blas")

    import nanoauv

    load_before = os.getloadavg()
    ours = {a: bench_ours(a, args.reps) for a in acqs}
    resume = {a: bench_resume(a, args.resume_reps) for a in acqs}
    theirs = bench_skopt(args.skopt_reps)
    load_after = os.getloadavg()

    print(f"nanoauv from {os.path.dirname(nanoauv.__file__)}")
    print("load average (1, 5, 15 min) before: {:.2f} {:.2f} {:.2f}, after: {:.2f} {:.2f} {:.2f}".format(
        *load_before, *load_after))
    print(f"\nask+tell at {N_OBS}+ observations in {DIM}-D (seconds per cycle; wall clock, cpu = process time)")
    print(f"{'optimizer':<34}{'reps':>5}{'mean':>9}{'median':>9}{'min':>9}{'max':>9}{'cpu mean':>9}")
    for a in acqs:
        print(_row(f"nanoauv BayesianOptimizer {a}", *ours[a]))
    print(_row("skopt.Optimizer (GP, EI)", *theirs))
    for a in acqs:
        print(f"speed-up vs skopt, {a} (mean wall): {np.mean(theirs[0]) / np.mean(ours[a][0]):.0f}x")
    print(f"\nfirst ask after telling {N_OBS} points at once (resume: builds the hyperparameter chain)")
    for a in acqs:
        w, c = np.asarray(resume[a][0]), np.asarray(resume[a][1])
        print(f"  {a:<5} wall median {np.median(w):.3f} s (min {w.min():.3f}, max {w.max():.3f}; "
              f"{len(w)} fresh optimisers), cpu median {np.median(c):.3f} s")


if __name__ == "__main__":
    main()
