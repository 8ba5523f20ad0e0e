"""Global-best particle swarm optimisation with the defaults of the paper's PSO toolbox.

The paper compares BO with "Constrained Particle Swarm Optimization" /
"Another Particle Swarm Toolbox" by S. Chen (MATLAB File Exchange 25986,
BSD licence; public mirror ``github.com/sdnchen/psomatlab``, files
``pso.m``, ``psoiterate.m``, ``psooptimset.m``,
``private/psocreationuniform.m``, ``private/psogetinitialpopulation.m``,
``private/psocheckpopulationinitrange.m``, ``psobounds{penalize,soft,
reflect,absorb}.m``, ``psocalculatepenalties.m``, ``releasenotes.txt``; read
at versions 20131220, 20140330 (the File Exchange release of 1 Apr 2014) and
1.31.4 (the mirror's head, 2018), which agree on everything below). The paper gives no PSO settings beyond the toolbox and
the budget of 225 evaluations, so this class uses the toolbox's defaults.
Nothing of the toolbox's code is copied; the swarm is implemented here in
numpy.

What the toolbox does (``psooptimset`` defaults, ``psoiterate`` update)
-----------------------------------------------------------------------
* ``PopulationSize = 40``, ``Generations = 200``.
* Initial positions uniform in ``PopInitRange``, which ``pso.m`` replaces by
  ``[LB, UB]`` when bounds are given (``psocheckpopulationinitrange``), i.e.
  uniform in the box.
* Initial velocities **zero** (``InitialVelocities = []``; release notes
  20091230: "default zero").
* Velocity update per particle and axis, ``r1, r2 ~ U[0, 1)``::

      v <- w v + C1 r1 (p_best - x) + C2 r2 (g_best - x);  x <- x + v

  with ``C1 = CognitiveAttraction = 0.5`` (personal best) and
  ``C2 = SocialAttraction = 1.25`` (global best); ``r1`` is set to 0 for
  particles whose personal best is still +inf. (The stability note in
  ``psooptimset``'s help swaps the names C1/C2; only their sum matters there:
  0 < C1 + C2 < 4, Perez & Behdinan 2007.)
* Inertia: not an option; starts at 0.9 (``pso.m``) and after the velocity
  update of generation ``k`` is set to ``0.9 - 0.4 (k - 1) / (G - 1)``,
  ``G = Generations``. The code calls 0.4 ``lowerinertia`` but subtracts it,
  so the nominal end value is **0.5**, not 0.4. Because the new value is
  computed after the update, the update of generation ``k`` uses
  ``0.9 - 0.4 max(k - 2, 0) / (G - 1)`` (generations 1 and 2 both use 0.9),
  and since the loop stops before updating in generation ``G`` the smallest
  weight used is ``0.9 - 0.4 (G - 3) / (G - 1)``. (Versions of 2010 used
  ``0.9 - 0.2 ...``, i.e. 0.9 -> 0.7.)
* ``VelocityLimit = []``: no velocity limit by default; if set (scalar or one
  value per axis) each velocity component is clipped to ``[-vmax, vmax]``
  after the update. (In the toolbox's ``psoiterate`` the clipping helper uses
  a variable ``n`` that is not defined in its scope, so setting the option
  appears to raise an error there; the intended behaviour is implemented.)
* ``ConstrBoundary = 'penalize'`` (default since 20130515); the others:

  - ``'penalize'``: particles may leave the box; every particle is
    evaluated; a particle violating any constraint (bounds, linear,
    nonlinear) loses its whole velocity ("sticky") and its score gets a
    penalty (adaptive, Perez 2007, plus the worst feasible score of the
    generation) so that it ranks after the feasible particles.
  - ``'soft'``: particles may leave the box; infeasible particles are not
    evaluated and get the score +inf.
  - ``'reflect'``: a component outside the box is put on the bound and its
    velocity component is reversed (bounds only).
  - ``'absorb'``: a component outside the box is put on the bound and its
    velocity component is set to 0.
* Stopping rules (``StallGenLimit = 50``, ``TolFun``, ``FitnessLimit``,
  time limits) never act within the paper's 15 generations and are not
  implemented: the run ends when the budget is spent.

Defaults of this class (``PAPER_PSO_DEFAULTS``) and departures
--------------------------------------------------------------
``c1 = 0.5``, ``c2 = 1.25``, ``inertia_start = 0.9``, ``inertia_end = 0.5``,
``inertia_schedule = "toolbox"``, ``velocity_limit = None``,
``velocity_limit_fraction = None``, ``boundary = "penalize"``,
``initial_velocity = "zero"``: the toolbox's behaviour, with ``G`` =
``n_iterations = ceil(budget / n_particles)`` (the toolbox would use
``Generations``; with a fixed budget the number of generations is what the
budget allows). The departures:

* ``n_particles = 15`` instead of the toolbox's 40: 40 particles would leave
  only 5.6 generations of the 225 evaluations (hardly a swarm iteration);
  15 x 15 = 225 uses the budget exactly and is what the study code and its
  tests assume. The toolbox's 40 is one keyword away.
* The box is hard in this package (:meth:`Optimizer.ask` clips, ``tell``
  rejects points outside it), so with ``'penalize'`` a particle outside the
  box is evaluated at its projection onto the box (the toolbox evaluates it
  outside) and then treated by the swarm as infeasible with violation
  ``sum(max(lb - x, 0) + max(x - ub, 0))``. The evaluation is stored as it
  is (in the box; feasible or not by its own ``g``), so :attr:`best` may use
  it while the swarm does not.
* Constraint and crashes are penalised with this module's scheme below (the
  study's crash constraint ``l(a) = 1`` has no counterpart in the toolbox;
  its adaptive penalty needs feasible scores of the same generation), for
  every boundary mode. With ``'penalize'`` crashed and ``g``-infeasible
  particles lose their velocity as in the toolbox (a crash counts as a
  violated constraint).
* ``'soft'`` applies to the box only: particles outside it are not asked
  (no evaluation, no budget) and get cost +inf; the constraint ``g`` is only
  known after an evaluation, so it is penalised as below. An iteration
  without a particle in the box is skipped immediately (as the toolbox
  spends a generation on it); after 100 such iterations in a row (only with
  degenerate settings, e.g. ``c1 = c2 = 0``) the next one is evaluated at
  the projections onto the box and penalised for the box violation, as with
  ``'penalize'`` but without the velocity reset, so the budget is always
  spent.
* Extra options that the toolbox does not have: ``boundary="fold"`` (the
  earlier behaviour of this class: positions folded into the box by repeated
  mirror reflection, :func:`reflect`, velocities unchanged),
  ``inertia_schedule="linear"`` (``w`` from ``inertia_start`` at the first
  update to exactly ``inertia_end`` at the last update the budget allows),
  ``initial_velocity="uniform"`` (independent ``U[-vmax, vmax]`` per axis,
  ``vmax`` = the velocity limit if one is set, else the box width
  ``ub - lb``; symmetric about 0) and ``velocity_limit_fraction`` (limit as
  a fraction of ``ub - lb``). ``c1``, ``c2`` may be 0.
* The legacy ``options={"c1": .., "c2": .., "w": ..}`` argument (pyswarms
  style) still works and means a constant inertia ``w``.

Earlier versions of this class used pyswarms with c1=0.5, c2=0.3, constant
w=0.9 (pyswarms' documentation example) and initial velocities U[0, 1) on
every axis, a drift towards +a; pyswarms is no longer used.

Penalty for crashes and the constraint (not revised later; personal bests
keep their cost). With ``W`` = the worst (largest) finite J told so far
(including the current iteration) and ``V`` = the largest violation seen so
far (``g - g_max`` of every told point, and box + ``g`` violations of every
completed iteration; 0 if none), a particle of a completed iteration costs

* feasible and in the box: ``J``;
* infeasible (``g > g_max``, or outside the box with ``'penalize'``):
  ``W + 1 + violation`` (worse than every feasible J seen);
* crashed: ``W + 2 + V`` (worse than every infeasible point seen);
  ``1e10`` before any finite J has been seen;
* not evaluated (outside the box with ``'soft'``): +inf.

Iterations and ask/tell: iteration ``t = 0, 1, ...`` is generation
``t + 1``; :meth:`ask` hands out the (evaluable) particles of the current
iteration in index order and :attr:`available` never exceeds the rest of the
iteration; when all of them are told the swarm is updated. The weight of
that update is :meth:`inertia_weight` ``(t)``.

Determinism: initial positions/velocities are drawn from
``child_rng(seed, 0)``, the ``r1, r2`` of the update after iteration ``t``
from ``child_rng(seed, t + 1)`` (numpy ``Generator``; no global state). Told
points are matched to the untold particles of the current iteration by
position, so a replayed history reproduces the swarm exactly; telling a
point that is not a particle of the current iteration raises ValueError.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

from .base import DEFAULT_BUDGET, BoolArray, FloatArray, Optimizer, child_rng, validate_positive_int


def pso_options(section: dict[str, Any]) -> dict[str, Any]:
    """A config's ``tuner.pso`` section as constructor keywords: a velocity limit of 0 (the
    config's "none") becomes None."""
    d = dict(section)
    for k in ("velocity_limit", "velocity_limit_fraction"):
        if not d[k]:
            d[k] = None
    return d


def pso_defaults(profile: str = "paper") -> dict[str, Any]:
    """The ``tuner.pso`` section of a profile (owned by the core) as constructor keywords."""
    from ..config import default_config

    return pso_options(default_config(profile)["tuner"]["pso"])


#: Defaults of :class:`ParticleSwarmOptimizer` (keys = its keyword names): the paper profile's
#: ``tuner.pso`` section, i.e. the documented behaviour of S. Chen's toolbox (File Exchange
#: 25986) except ``n_particles`` (toolbox: 40); see the module docstring.
PAPER_PSO_DEFAULTS: dict[str, Any] = pso_defaults()

def _names(key: str) -> tuple[str, ...]:
    from ..config import choices

    return choices(f"tuner.pso.{key}")


#: The names the core allows for the string-valued settings (its enums, via the config schema).
BOUNDARY_MODES = _names("boundary")
INERTIA_SCHEDULES = _names("inertia_schedule")
INITIAL_VELOCITIES = _names("initial_velocity")

_BIG = 1e10
_MAX_EMPTY_ITERATIONS = 100


class _FromDefaults:
    def __repr__(self) -> str:
        return "<PAPER_PSO_DEFAULTS>"


_DEFAULT: Any = _FromDefaults()


def reflect(position: FloatArray, lb: FloatArray, ub: FloatArray) -> FloatArray:
    """Fold positions into [lb, ub] by repeated mirror reflection at the bounds (``boundary="fold"``)."""
    w = ub - lb
    t = np.mod(position - lb, 2.0 * w)
    return lb + (w - np.abs(t - w))


@dataclass
class SwarmState:
    """State of the swarm (attribute names as in pyswarms' ``Swarm``)."""

    position: FloatArray
    velocity: FloatArray
    pbest_pos: FloatArray
    pbest_cost: FloatArray
    best_pos: FloatArray
    best_cost: float
    current_cost: FloatArray


def _finite_number(name: str, value: Any, *, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if nonneg and value < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return float(value)


def _choice(name: str, value: Any, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name} must be one of {list(allowed)}, got {value!r}")
    return value


class ParticleSwarmOptimizer(Optimizer):
    """Global-best PSO with the toolbox's defaults, driven by ask/tell; see the module docstring.

    Keyword arguments besides :class:`Optimizer`'s (unset ones are taken
    from :data:`PAPER_PSO_DEFAULTS`):

    n_particles
        Swarm size (default 15; toolbox 40).
    c1, c2
        Cognitive (personal best) and social (global best) attraction
        (toolbox ``CognitiveAttraction = 0.5``, ``SocialAttraction = 1.25``).
    inertia_start, inertia_end, inertia_schedule
        Inertia weight schedule, see :meth:`inertia_weight` ("toolbox":
        0.9 -> 0.5 with the toolbox's lag; "linear").
    velocity_limit, velocity_limit_fraction
        Per-component speed limit, absolute or as a fraction of ``ub - lb``
        (scalar or one value per axis; at most one of them; default none).
    boundary
        "penalize" (default), "soft", "reflect", "absorb" or "fold".
    initial_velocity
        "zero" (default, toolbox) or "uniform" (``U[-vmax, vmax]``).
    options
        Legacy ``{"c1", "c2", "w"}`` dict: constant inertia ``w``.
    """

    name = "pso"

    def __init__(
        self,
        *,
        bounds: Any = None,
        budget: int = DEFAULT_BUDGET,
        seed: int = 0,
        g_max: float | None = None,
        n_particles: int = _DEFAULT,
        c1: float = _DEFAULT,
        c2: float = _DEFAULT,
        inertia_start: float = _DEFAULT,
        inertia_end: float = _DEFAULT,
        inertia_schedule: str = _DEFAULT,
        velocity_limit: Any = _DEFAULT,
        velocity_limit_fraction: Any = _DEFAULT,
        boundary: str = _DEFAULT,
        initial_velocity: str = _DEFAULT,
        options: dict[str, float] | None = None,
    ) -> None:
        super().__init__(bounds=bounds, budget=budget, seed=seed, g_max=g_max)
        given = {
            "n_particles": n_particles,
            "c1": c1,
            "c2": c2,
            "inertia_start": inertia_start,
            "inertia_end": inertia_end,
            "inertia_schedule": inertia_schedule,
            "velocity_limit": velocity_limit,
            "velocity_limit_fraction": velocity_limit_fraction,
            "boundary": boundary,
            "initial_velocity": initial_velocity,
        }
        if options is not None:
            given.update(self._legacy_options(options, given))
        p = {k: (PAPER_PSO_DEFAULTS[k] if v is _DEFAULT else v) for k, v in given.items()}

        self.n_particles = validate_positive_int("n_particles", p["n_particles"])
        self.c1 = _finite_number("c1", p["c1"], nonneg=True)
        self.c2 = _finite_number("c2", p["c2"], nonneg=True)
        self.inertia_start = _finite_number("inertia_start", p["inertia_start"])
        self.inertia_end = _finite_number("inertia_end", p["inertia_end"])
        self.inertia_schedule = _choice("inertia_schedule", p["inertia_schedule"], INERTIA_SCHEDULES)
        self.boundary = _choice("boundary", p["boundary"], BOUNDARY_MODES)
        self.initial_velocity = _choice("initial_velocity", p["initial_velocity"], INITIAL_VELOCITIES)
        self.velocity_limit = self._limit("velocity_limit", p["velocity_limit"])
        self.velocity_limit_fraction = self._limit("velocity_limit_fraction", p["velocity_limit_fraction"])
        if self.velocity_limit is not None and self.velocity_limit_fraction is not None:
            raise ValueError("give at most one of velocity_limit and velocity_limit_fraction")
        self.n_iterations = math.ceil(self.budget / self.n_particles)

        lb, ub = self.bounds[:, 0], self.bounds[:, 1]
        width = ub - lb
        if self.velocity_limit is not None:
            self._vmax: FloatArray | None = self.velocity_limit.copy()
        elif self.velocity_limit_fraction is not None:
            self._vmax = self.velocity_limit_fraction * width
        else:
            self._vmax = None

        rng = child_rng(self.seed, 0)
        n, d = self.n_particles, self.dim
        position = lb + width * rng.random((n, d))
        if self.initial_velocity == "uniform":
            vmax = width if self._vmax is None else np.where(np.isfinite(self._vmax), self._vmax, width)
            velocity = rng.uniform(-1.0, 1.0, (n, d)) * vmax
        else:
            velocity = np.zeros((n, d))
        self._swarm = SwarmState(
            position=position,
            velocity=velocity,
            pbest_pos=position.copy(),
            pbest_cost=np.full(n, np.inf),
            best_pos=position[0].copy(),
            best_cost=math.inf,
            current_cost=np.full(n, np.nan),
        )
        self.iteration = 0
        self._viol_max = 0.0
        self._asked: BoolArray = np.zeros(n, dtype=bool)
        self._told: BoolArray = np.zeros(n, dtype=bool)
        self._it_J: FloatArray = np.full(n, np.nan)
        self._it_g: FloatArray = np.full(n, np.nan)
        self._it_crashed: BoolArray = np.zeros(n, dtype=bool)
        self._match_idx: int | None = None
        self._start_iteration()

    # ------------------------------------------------------------------ setup helpers
    @staticmethod
    def _legacy_options(options: Any, given: dict[str, Any]) -> dict[str, Any]:
        if not isinstance(options, dict):
            raise ValueError(f"options must be a dict with c1, c2 and w, got {options!r}")
        for key in ("c1", "c2", "w"):
            if key not in options:
                raise ValueError(f"options must contain c1, c2 and w, missing {key!r}")
            val = options[key]
            if isinstance(val, bool) or not isinstance(val, numbers.Real) or not math.isfinite(val):
                raise ValueError(f"options[{key!r}] must be a finite number, got {val!r}")
        clash = [k for k in ("c1", "c2", "inertia_start", "inertia_end") if given[k] is not _DEFAULT]
        if clash:
            raise ValueError(f"options conflicts with {clash}; give either options or the keywords")
        w = float(options["w"])
        return {"c1": float(options["c1"]), "c2": float(options["c2"]), "inertia_start": w, "inertia_end": w}

    def _limit(self, name: str, value: Any) -> FloatArray | None:
        if value is None:
            return None
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be None, a positive number or {self.dim} of them") from None
        if isinstance(value, bool) or arr.ndim > 1 or (arr.ndim == 1 and arr.shape[0] != self.dim):
            raise ValueError(f"{name} must be None, a positive number or {self.dim} of them, got {value!r}")
        if np.any(np.isnan(arr)) or np.any(arr <= 0):
            raise ValueError(f"{name} must be positive (inf = no limit), got {value!r}")
        return np.broadcast_to(arr, (self.dim,)).astype(float).copy()

    # ------------------------------------------------------------------ info
    @property
    def swarm(self) -> SwarmState:
        """Swarm state (positions and velocities of the current iteration, bests)."""
        return self._swarm

    @property
    def options(self) -> dict[str, float]:
        """Legacy view: c1, c2 and the inertia weight of the next update."""
        return {"c1": self.c1, "c2": self.c2, "w": self.inertia_weight(self.iteration)}

    @property
    def vmax(self) -> FloatArray | None:
        """Per-axis velocity limit in parameter units (None: no limit)."""
        return None if self._vmax is None else self._vmax.copy()

    def config(self) -> dict[str, Any]:
        cfg = super().config()
        cfg.update(
            n_particles=self.n_particles,
            c1=self.c1,
            c2=self.c2,
            inertia_start=self.inertia_start,
            inertia_end=self.inertia_end,
            inertia_schedule=self.inertia_schedule,
            velocity_limit=None if self.velocity_limit is None else self.velocity_limit.tolist(),
            velocity_limit_fraction=(
                None if self.velocity_limit_fraction is None else self.velocity_limit_fraction.tolist()
            ),
            boundary=self.boundary,
            initial_velocity=self.initial_velocity,
        )
        return cfg

    def inertia_weight(self, t: int) -> float:
        """Inertia of the velocity update that follows iteration ``t`` (generation ``t + 1``).

        With ``G = n_iterations``, ``a = inertia_start``, ``b = inertia_end``:
        "toolbox": ``a - (a - b) min(max(t - 1, 0), G - 1) / max(G - 1, 1)``
        (the toolbox's lag: ``t = 0`` and ``1`` use ``a``; ``b`` is reached
        only at ``t = G``, after the last update); "linear":
        ``a - (a - b) min(t, G - 2) / max(G - 2, 1)`` (``b`` at the last
        update, ``t = G - 2``). Equal start and end give a constant weight.
        """
        t = int(t)
        if t < 0:
            raise ValueError(f"t must be >= 0, got {t}")
        a, b, G = self.inertia_start, self.inertia_end, self.n_iterations
        if self.inertia_schedule == "toolbox":
            frac = min(max(t - 1, 0), G - 1) / max(G - 1, 1)
        else:
            frac = min(t, max(G - 2, 0)) / max(G - 2, 1)
        return a - (a - b) * frac

    @property
    def available(self) -> int:
        return min(self.remaining, int(np.count_nonzero(self._askable & ~self._asked & ~self._told)))

    # ------------------------------------------------------------------ ask
    def _start_iteration(self) -> None:
        lb, ub = self.bounds[:, 0], self.bounds[:, 1]
        pos = self._swarm.position
        self._eval_pos: FloatArray = np.clip(pos, lb, ub)
        self._askable: BoolArray
        if self.boundary == "soft":
            self._askable = np.all((pos >= lb) & (pos <= ub), axis=1)
        else:
            self._askable = np.ones(self.n_particles, dtype=bool)
        self._box_fallback = False
        self._asked[:] = False
        self._told[:] = ~self._askable
        self._it_J[:] = np.nan
        self._it_g[:] = np.nan
        self._it_crashed[:] = False

    def _ask(self, n: int) -> FloatArray:
        free = np.flatnonzero(self._askable & ~self._asked & ~self._told)[:n]
        self._asked[free] = True
        return self._eval_pos[free].copy()

    # ------------------------------------------------------------------ tell
    def _match(self, x: FloatArray) -> int:
        tol = 1e-12 * (self.bounds[:, 1] - self.bounds[:, 0])
        close = np.all(np.abs(self._eval_pos - x) <= tol, axis=1) & self._askable & ~self._told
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

    def _after_tell(self, X: FloatArray, J: FloatArray, g: FloatArray, crashed: BoolArray) -> None:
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

    # ------------------------------------------------------------------ update
    def _violations(self) -> FloatArray:
        """Box (``'penalize'`` only) plus constraint violation of each particle of the iteration."""
        lb, ub = self.bounds[:, 0], self.bounds[:, 1]
        pos = self._swarm.position
        viol = np.zeros(self.n_particles)
        if self.boundary == "penalize" or self._box_fallback:
            viol += np.sum(np.maximum(lb - pos, 0.0) + np.maximum(pos - ub, 0.0), axis=1)
        if self.g_max is not None:
            with np.errstate(invalid="ignore"):
                gv = np.where(self._askable & ~self._it_crashed, self._it_g - self.g_max, 0.0)
            viol += np.maximum(np.nan_to_num(gv, nan=0.0), 0.0)
        return viol

    def _penalised_costs(self, viol: FloatArray) -> FloatArray:
        all_J = np.asarray(self._J, dtype=float)
        finite = all_J[np.isfinite(all_J)]
        worst = float(finite.max()) if finite.size else None
        if self.g_max is not None:
            all_g = np.asarray(self._g, dtype=float)
            with np.errstate(invalid="ignore"):
                v = all_g[np.isfinite(all_g)] - self.g_max
            if v.size and v.max() > self._viol_max:
                self._viol_max = float(v.max())
        ok = self._askable & ~self._it_crashed
        if np.any(ok):
            self._viol_max = max(self._viol_max, float(viol[ok].max()))
        cost = np.empty(self.n_particles)
        for j in range(self.n_particles):
            if not self._askable[j]:
                cost[j] = np.inf
            elif self._it_crashed[j]:
                cost[j] = _BIG if worst is None else worst + 2.0 + self._viol_max
            elif viol[j] > 0.0:
                # evaluated and not crashed, so its J is finite and among those told: worst is set
                assert worst is not None
                cost[j] = worst + 1.0 + viol[j]
            else:
                cost[j] = self._it_J[j]
        return cost

    def _advance(self) -> None:
        for _ in range(_MAX_EMPTY_ITERATIONS):
            self._update()
            if self._askable.any() or self.done:
                return
        # 'soft' and no particle came back into the box: evaluate this
        # iteration at the projections, penalised like 'penalize' (no hang)
        self._askable[:] = True
        self._told[:] = False
        self._box_fallback = True

    def _update(self) -> None:
        s = self._swarm
        lb, ub = self.bounds[:, 0], self.bounds[:, 1]
        viol = self._violations()
        s.current_cost = self._penalised_costs(viol)
        better = s.current_cost < s.pbest_cost
        s.pbest_cost = np.where(better, s.current_cost, s.pbest_cost)
        s.pbest_pos = np.where(better[:, None], s.position, s.pbest_pos)
        j = int(np.argmin(s.current_cost))
        if self.iteration == 0 or s.current_cost[j] < s.best_cost:
            s.best_cost = float(s.current_cost[j])
            s.best_pos = s.position[j].copy()
        if self.boundary == "penalize":  # sticky: infeasible particles lose their velocity
            sticky = self._askable & ((viol > 0.0) | self._it_crashed)
            s.velocity = np.where(sticky[:, None], 0.0, s.velocity)

        w = self.inertia_weight(self.iteration)
        self.iteration += 1
        rng = child_rng(self.seed, self.iteration)
        n, d = self.n_particles, self.dim
        r1 = rng.random((n, d))
        r2 = rng.random((n, d))
        r1[~np.isfinite(s.pbest_cost)] = 0.0
        v = (
            w * s.velocity
            + self.c1 * r1 * (s.pbest_pos - s.position)
            + self.c2 * r2 * (s.best_pos - s.position)
        )
        if self._vmax is not None:
            v = np.clip(v, -self._vmax, self._vmax)
        x = s.position + v
        if self.boundary in ("reflect", "absorb"):
            out = (x < lb) | (x > ub)
            x = np.clip(x, lb, ub)
            v = np.where(out, -v if self.boundary == "reflect" else 0.0, v)
        elif self.boundary == "fold":
            x = reflect(x, lb, ub)
        s.velocity = v
        s.position = x
        self._start_iteration()
