"""Particle swarm optimisation on pyswarms' ``GlobalBestPSO``, driven by ask/tell.

pyswarms only offers ``optimize(f, iters)``, which calls ``f`` on a whole
swarm. Here the ``GlobalBestPSO`` instance is created (n_particles, options,
bounds) and its iterations are driven by hand through its ``swarm`` and the
``pyswarms.backend`` star topology (``compute_pbest`` / ``compute_gbest`` /
``compute_velocity`` / ``compute_position``): ``ask`` hands out particles of
the current iteration in index order, and when every particle of the
iteration has been told the swarm is updated exactly as in
``GlobalBestPSO.optimize``.

Defaults: 15 particles x 15 iterations = 225 evaluations (the paper's
budget; the number of iterations is ``ceil(budget / n_particles)``, the last
one partial if the budget is not a multiple), options ``c1=0.5, c2=0.3,
w=0.9`` (the values of pyswarms' documentation examples). Initial positions
are uniform in the box and initial velocities uniform in [0, 1) (pyswarms'
``create_swarm``).

Bounds: positions are folded back into the box by reflection at the bounds
(closed form, ``x -> lb + w - |((x - lb) mod 2w) - w|``), equivalent to
pyswarms' ``"reflective"`` strategy but without its unbounded while loop.

Crashes and the constraint by penalty (pyswarms fails when a whole swarm is
non-finite, so it never sees NaN). With ``W`` = the worst (largest) finite J
told so far (including the current iteration) and ``V`` = the largest
constraint violation ``g - g_max`` told so far (0 if none):

* feasible: cost ``J``;
* infeasible: cost ``W + 1 + (g - g_max)`` (worse than every feasible J seen);
* crashed: cost ``W + 2 + V`` (worse than every infeasible point seen);
* before any finite J has been seen: cost ``1e10`` for a crash.

Penalties are computed when an iteration completes and are not revised
later (personal bests keep their cost).

Determinism: pyswarms draws from numpy's *global* RNG; every call into
pyswarms that draws random numbers (swarm creation, velocity update) runs
inside a context that seeds the global RNG from ``(seed, iteration)`` and
restores its previous state afterwards (not thread-safe). Told points are
matched to the untold particles of the current iteration by position, so a
replayed history reproduces the swarm exactly; telling a point that is not
a particle of the current iteration raises ValueError.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from typing import Any

import numpy as np

from .base import DEFAULT_BUDGET, Optimizer, validate_positive_int

DEFAULT_OPTIONS = {"c1": 0.5, "c2": 0.3, "w": 0.9}
_BIG = 1e10


@contextlib.contextmanager
def _seeded_global_rng(seed: int, *keys: int) -> Iterator[None]:
    state = np.random.get_state()
    np.random.seed(int(np.random.SeedSequence([int(seed), *keys]).generate_state(1)[0]))
    try:
        yield
    finally:
        np.random.set_state(state)


def reflect(position: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """Fold positions into [lb, ub] by repeated mirror reflection at the bounds."""
    w = ub - lb
    t = np.mod(position - lb, 2.0 * w)
    return lb + (w - np.abs(t - w))


def _reflective_handler():
    from pyswarms.backend.handlers import BoundaryHandler

    class ReflectiveHandler(BoundaryHandler):
        """pyswarms boundary handler with a closed-form reflection."""

        def __init__(self) -> None:
            super().__init__(strategy="reflective")

        def __call__(self, position, bounds, **kwargs):
            lb, ub = (np.asarray(b, dtype=float) for b in bounds)
            return reflect(np.asarray(position, dtype=float), lb, ub)

    return ReflectiveHandler()


class ParticleSwarmOptimizer(Optimizer):
    """Global-best PSO (pyswarms) with ask/tell, reflection and a penalty; see module docstring."""

    name = "pso"

    def __init__(
        self,
        *,
        bounds: Any = None,
        budget: int = DEFAULT_BUDGET,
        seed: int = 0,
        g_max: float | None = None,
        n_particles: int = 15,
        options: dict[str, float] | None = None,
    ) -> None:
        super().__init__(bounds=bounds, budget=budget, seed=seed, g_max=g_max)
        self.n_particles = validate_positive_int("n_particles", n_particles)
        opts = dict(DEFAULT_OPTIONS if options is None else options)
        for key in ("c1", "c2", "w"):
            if key not in opts:
                raise ValueError(f"options must contain c1, c2 and w, missing {key!r}")
            val = opts[key]
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
                raise ValueError(f"options[{key!r}] must be a finite number, got {val!r}")
            opts[key] = float(val)
        self.options = {k: opts[k] for k in ("c1", "c2", "w")}
        self.n_iterations = math.ceil(self.budget / self.n_particles)

        from pyswarms.single import GlobalBestPSO

        lb, ub = self.bounds[:, 0].copy(), self.bounds[:, 1].copy()
        with _seeded_global_rng(self.seed, 0):
            self._pso = GlobalBestPSO(
                n_particles=self.n_particles,
                dimensions=self.dim,
                options=dict(self.options),
                bounds=(lb, ub),
                bh_strategy="reflective",
            )
        self._pso.bh = _reflective_handler()
        swarm = self._pso.swarm
        swarm.pbest_cost = np.full(self.n_particles, np.inf)
        swarm.pbest_pos = swarm.position.copy()
        self._pso.bh.memory = swarm.position
        self._pso.vh.memory = swarm.position
        self.iteration = 0
        self._asked = np.zeros(self.n_particles, dtype=bool)
        self._told = np.zeros(self.n_particles, dtype=bool)
        self._it_J = np.full(self.n_particles, np.nan)
        self._it_g = np.full(self.n_particles, np.nan)
        self._it_crashed = np.zeros(self.n_particles, dtype=bool)
        self._match_idx: int | None = None

    @property
    def swarm(self):
        """The pyswarms ``Swarm`` (positions of the current iteration)."""
        return self._pso.swarm

    def config(self) -> dict[str, Any]:
        cfg = super().config()
        cfg.update(n_particles=self.n_particles, options=dict(self.options))
        return cfg

    @property
    def available(self) -> int:
        return min(self.remaining, int(np.count_nonzero(~self._asked & ~self._told)))

    # ------------------------------------------------------------------ ask
    def _ask(self, n: int) -> np.ndarray:
        free = np.flatnonzero(~self._asked & ~self._told)[:n]
        self._asked[free] = True
        return self.swarm.position[free].copy()

    # ------------------------------------------------------------------ tell
    def _match(self, x: np.ndarray) -> int:
        pos = self.swarm.position
        tol = 1e-12 * (self.bounds[:, 1] - self.bounds[:, 0])
        close = np.all(np.abs(pos - x) <= tol, axis=1) & ~self._told
        idx = np.flatnonzero(close)
        if idx.size == 0:
            raise ValueError(
                "x does not match any untold particle of PSO iteration "
                f"{self.iteration}; a ParticleSwarmOptimizer can only be told its own proposals"
            )
        asked = idx[self._asked[idx]]
        return int(asked[0] if asked.size else idx[0])

    def tell(self, x: Any, J: Any, g: Any = np.nan, crashed: Any = False) -> None:
        X, Jv, gv, cv = self._normalise(x, J, g, crashed)
        for i in range(X.shape[0]):
            self._match_idx = self._match(X[i])
            self._record(X[i : i + 1], Jv[i : i + 1], gv[i : i + 1], cv[i : i + 1])

    def _after_tell(self, X, J, g, crashed) -> None:
        j = self._match_idx
        assert j is not None
        self._match_idx = None
        self._told[j] = True
        self._asked[j] = True
        self._it_J[j] = J[0]
        self._it_g[j] = g[0]
        self._it_crashed[j] = crashed[0]
        if self._told.all():
            self._advance()

    def _penalised_costs(self) -> np.ndarray:
        all_J = np.asarray(self._J, dtype=float)
        finite = all_J[np.isfinite(all_J)]
        worst = float(finite.max()) if finite.size else None
        viol_max = 0.0
        if self.g_max is not None:
            all_g = np.asarray(self._g, dtype=float)
            with np.errstate(invalid="ignore"):
                v = all_g[np.isfinite(all_g)] - self.g_max
            if v.size and v.max() > 0:
                viol_max = float(v.max())
        cost = np.empty(self.n_particles)
        for j in range(self.n_particles):
            if self._it_crashed[j]:
                cost[j] = _BIG if worst is None else worst + 2.0 + viol_max
            elif self.g_max is not None and self._it_g[j] > self.g_max:
                cost[j] = worst + 1.0 + (self._it_g[j] - self.g_max)  # type: ignore[operator]
            else:
                cost[j] = self._it_J[j]
        return cost

    def _advance(self) -> None:
        from pyswarms.backend.operators import compute_pbest

        pso, swarm = self._pso, self._pso.swarm
        swarm.current_cost = self._penalised_costs()
        swarm.pbest_pos, swarm.pbest_cost = compute_pbest(swarm)
        swarm.best_pos, swarm.best_cost = pso.top.compute_gbest(swarm)
        self.iteration += 1
        with _seeded_global_rng(self.seed, self.iteration):
            swarm.velocity = pso.top.compute_velocity(swarm, pso.velocity_clamp, pso.vh, pso.bounds)
            swarm.position = pso.top.compute_position(swarm, pso.bounds, pso.bh)
        self._asked[:] = False
        self._told[:] = False
        self._it_J[:] = np.nan
        self._it_g[:] = np.nan
        self._it_crashed[:] = False
