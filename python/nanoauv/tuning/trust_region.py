"""The trust region of :class:`~nanoauv.tuning.BayesianOptimizer` (``trust_region=True``):
TuRBO-1's rule (Eriksson et al. 2019), replayed over a told history so that it is a function of
the history alone (a resumed study has the region of an uninterrupted one).

Lengths are edges in the unit cube before the length-scale weighting.
"""

from __future__ import annotations

import math

import numpy as np

from .base import FloatArray

#: Initial, smallest and largest edge length, and the number of consecutive successes that
#: doubles it (failures: TuRBO's ``max(4, d)``).
L0, LMIN, LMAX = 0.8, 0.5**7, 1.6
SUCCESSES = 3
#: A success improves the best feasible J by more than this fraction of it (TuRBO's 1e-3).
MARGIN = 1e-3


def replay(J: FloatArray, n_initial: int, dim: int) -> tuple[float, bool]:
    """The edge length after the evaluations ``J`` (inf where crashed or infeasible), and
    whether the next proposal is global (the region has just collapsed and restarted).

    After the ``n_initial`` design points, an evaluation that improves the best feasible J by
    more than ``MARGIN`` of it is a success (before the first feasible point any feasible one
    is), anything else (a crash or an infeasible point too) a failure; ``SUCCESSES`` successes
    in a row double the length (at most ``LMAX``), ``max(4, dim)`` failures in a row halve it,
    and below ``LMIN`` it restarts at ``L0`` with one proposal in the whole box.
    """
    m = len(J)
    length, succ, fail, restart = L0, 0, 0, False
    best = float(np.min(J[:n_initial])) if m else math.inf
    n_fail = max(4, dim)
    for k in range(n_initial, m):
        improved = bool(J[k] < best - MARGIN * abs(best)) if np.isfinite(best) else bool(np.isfinite(J[k]))
        best = min(best, float(J[k]))
        restart = False
        if improved:
            succ, fail = succ + 1, 0
        else:
            succ, fail = 0, fail + 1
        if succ >= SUCCESSES:
            length, succ = min(2.0 * length, LMAX), 0
        elif fail >= n_fail:
            length, fail = length / 2.0, 0
            if length < LMIN:
                length, restart = L0, True
    return length, restart


def box(centre: FloatArray, length: float, length_scales: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(lo, hi)`` of the region around ``centre`` (unit cube): edge ``i`` is ``length w_i``
    with weights ``w`` proportional to the GP's length scales, normalised to a geometric mean of
    1 (TuRBO's), clipped to the unit cube."""
    w = length_scales / np.exp(np.mean(np.log(length_scales)))
    half = 0.5 * length * w
    return np.clip(centre - half, 0.0, 1.0), np.clip(centre + half, 0.0, 1.0)
