"""Seeded uniform random search: the baseline of every comparison."""

from __future__ import annotations

from typing import Any

import numpy as np

from .base import DEFAULT_BUDGET, FloatArray, Optimizer


class RandomSearch(Optimizer):
    """Uniform random points in the box.

    Point number ``k`` (``k = n_told + n_pending`` when asked) is the ``k``-th
    draw of ``numpy.random.default_rng(seed)``, so proposals depend only on
    the seed and on how many points have been told or asked.
    """

    name = "random"

    def __init__(
        self,
        *,
        bounds: Any = None,
        budget: int = DEFAULT_BUDGET,
        seed: int = 0,
        g_max: float | None = None,
    ) -> None:
        super().__init__(bounds=bounds, budget=budget, seed=seed, g_max=g_max)
        self._rng = np.random.default_rng(self.seed)
        self._stream = np.empty((0, self.dim))

    def _point(self, k: int) -> FloatArray:
        while self._stream.shape[0] <= k:
            block = self._rng.uniform(size=(64, self.dim))
            self._stream = np.vstack([self._stream, block])
        return self._from_unit(self._stream[k])

    def _ask(self, n: int) -> FloatArray:
        k0 = self.n_told + self.n_pending
        return np.array([self._point(k0 + i) for i in range(n)])
