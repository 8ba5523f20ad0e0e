"""NSGA-II (Deb et al. 2002) from pymoo, driven by the ask/tell protocol: the MOBO's baseline.

The algorithm is pymoo's ``pymoo.algorithms.moo.nsga2.NSGA2`` with its own defaults (uniform
random initial population, binary tournament by constraint violation, domination and crowding
distance, SBX crossover ``eta = 15, p = 0.9``, polynomial mutation ``eta = 20``, duplicate
elimination, rank-and-crowding survival), run through pymoo's ask-and-tell interface
(``algorithm.setup(problem, seed=...)``, ``algorithm.ask()``, ``algorithm.tell(infills=pop)``)
on the unit cube, proposals scaled to the box. Nothing of NSGA-II is implemented here.

Generations and ask/tell (as :class:`~nanoauv.tuning.pso.ParticleSwarmOptimizer` does with
iterations): :meth:`ask` hands out the members of the current generation (pymoo's offspring) in
order, :attr:`available` never exceeds the rest of the generation, and when every member has
been told the generation is passed to pymoo, which selects the survivors and breeds the next
one. Told points are matched to the untold members of the current generation by position, so
telling the stored evaluations of a study to a fresh instance reproduces the run exactly (pymoo
draws all its randomness from one ``numpy.random.Generator`` seeded at ``setup``); telling a
point that is not a member of the current generation raises ValueError.

Crashes and the constraint: pymoo sees one inequality constraint ``G <= 0``. A feasible point has
``G = g - g_max`` (``G = 0`` without a constraint); a crashed point has
``G = 1 + V``, with ``V`` the largest ``g - g_max`` told so far (0 if none or unconstrained), so a
crash ranks after every feasible point and after every constraint violation seen (pymoo sorts
infeasible points by their violation only); its objectives are set to the worst finite values
told so far (pymoo does not compare the objectives of infeasible points).

Population size: ``pop_size = 10`` by default, chosen by measurement. The budgets of a tuning
study (50-200 evaluations) are tiny for a genetic algorithm (NSGA-II's customary 100 individuals
would not finish two generations). Median hypervolume over 20 seeds
(``benchmarks/mobo_hypervolume.py --only nsga2 --seeds 20 --pop-size P --budget B``) on ZDT1 and
on a positive "decades" problem: at 100 evaluations pop 8/10/16/20/40/100 gave 9.19/9.21/9.17/
8.90/8.69/8.64 (ZDT1) and 3.29/3.44/3.31/3.22/2.93/2.78 (decades); pop 10 was also best at 200
evaluations (9.79 vs 9.63 for 20; 3.68 vs 3.63) and within 1 % of the best at 50 (ZDT1 8.22 vs
8.26 for 20; decades 2.94, best). Ten individuals give 5-20 generations at these budgets.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .base import DEFAULT_BUDGET, BoolArray, FloatArray, validate_positive_int
from .multi import MultiObjectiveOptimizer

_MAX_EMPTY_ASKS = 20


class NSGA2(MultiObjectiveOptimizer):
    """pymoo's NSGA-II through the ask/tell protocol; see the module docstring.

    Parameters
    ----------
    bounds : sequence of (low, high), optional
        The box; default ``[(-3, 3)] * 5``.
    budget : int, default 225
        Total number of evaluations (the last generation may be cut short).
    seed : int, default 0
        Non-negative; pymoo's random generator is seeded with it.
    g_max : float or None, default None
        Constraint threshold (feasible when ``g <= g_max``).
    n_objectives : int, default 2
        Number of objectives ``m >= 2``.
    objective_names : sequence of str, optional
        History column names of the objectives, default ``f1..fm``.
    pop_size : int, default 10
        Population size (and number of offspring per generation, pymoo's default); >= 2.

    Raises
    ------
    ValueError
        For a bad argument, naming it.

    Examples
    --------
    >>> from nanoauv.tuning import NSGA2
    >>> opt = NSGA2(budget=8, seed=1, pop_size=4)
    >>> opt.available
    4
    >>> X = opt.ask(4)
    >>> opt.tell(X, np.c_[X[:, 0], 1.0 - X[:, 0]])
    >>> opt.generation, opt.available
    (1, 4)
    """

    name = "nsga2"

    def __init__(
        self,
        *,
        bounds: Any = None,
        budget: int = DEFAULT_BUDGET,
        seed: int = 0,
        g_max: float | None = None,
        n_objectives: int = 2,
        objective_names: Sequence[str] | None = None,
        pop_size: int = 10,
    ) -> None:
        super().__init__(
            bounds=bounds, budget=budget, seed=seed, g_max=g_max, n_objectives=n_objectives,
            objective_names=objective_names,
        )
        self.pop_size = validate_positive_int("pop_size", pop_size)
        if self.pop_size < 2:
            raise ValueError(f"pop_size must be an integer >= 2, got {pop_size!r}")

        from pymoo.algorithms.moo.nsga2 import NSGA2 as PymooNSGA2
        from pymoo.algorithms.moo.nsga2 import binary_tournament
        from pymoo.core.problem import Problem
        from pymoo.core.termination import NoTermination
        from pymoo.operators.crossover.sbx import SBX
        from pymoo.operators.mutation.pm import PM
        from pymoo.operators.sampling.rnd import FloatRandomSampling
        from pymoo.operators.selection.tournament import TournamentSelection
        from pymoo.operators.survival.rank_and_crowding import RankAndCrowding

        self._problem = Problem(n_var=self.dim, n_obj=self.n_objectives, n_ieq_constr=1, xl=0.0, xu=1.0)
        # fresh operators (pymoo's constructor defaults are shared instances), pymoo's values
        self._algorithm = PymooNSGA2(
            pop_size=self.pop_size,
            sampling=FloatRandomSampling(),
            selection=TournamentSelection(func_comp=binary_tournament),
            crossover=SBX(eta=15, prob=0.9),
            mutation=PM(eta=20),
            survival=RankAndCrowding(),
        )
        self._algorithm.setup(self._problem, termination=NoTermination(), seed=self.seed, verbose=False)
        self.generation = 0
        self._match_idx: int | None = None
        self._new_generation()

    def config(self) -> dict[str, Any]:
        """JSON-serialisable settings that determine the optimiser's behaviour.

        Returns
        -------
        dict
            The base settings plus ``pop_size``.
        """
        cfg = super().config()
        cfg.update(pop_size=self.pop_size)
        return cfg

    @property
    def available(self) -> int:
        """Points :meth:`ask` can return now: the rest of the current generation (within the budget)."""
        return min(self.remaining, int(np.count_nonzero(~self._asked & ~self._told)))

    # ------------------------------------------------------------------ generations
    def _new_generation(self) -> None:
        for _ in range(_MAX_EMPTY_ASKS):
            pop = self._algorithm.ask()
            if pop is not None and len(pop) > 0:
                break
            self._algorithm.termination.force_termination = False
        else:  # pragma: no cover - only if duplicate elimination rejects every offspring, 20 times
            raise RuntimeError("pymoo's NSGA-II could not produce new (unique) offspring")
        self._pop = pop
        U = np.asarray(pop.get("X"), dtype=float).reshape(len(pop), self.dim)
        self._eval_pos: FloatArray = np.clip(self._from_unit(U), self.bounds[:, 0], self.bounds[:, 1])
        k = len(pop)
        self._asked: BoolArray = np.zeros(k, dtype=bool)
        self._told: BoolArray = np.zeros(k, dtype=bool)
        self._gen_F: FloatArray = np.full((k, self.n_objectives), np.nan)
        self._gen_g: FloatArray = np.full(k, np.nan)
        self._gen_crashed: BoolArray = np.zeros(k, dtype=bool)

    def _finish_generation(self) -> None:
        from pymoo.core.evaluator import Evaluator
        from pymoo.problems.static import StaticProblem

        F_all = self.objectives
        finite = np.isfinite(F_all).all(axis=1)
        worst = F_all[finite].max(axis=0) if finite.any() else np.zeros(self.n_objectives)
        viol = 0.0
        if self.g_max is not None:
            g_all = np.asarray(self._g, dtype=float)
            g_all = g_all[np.isfinite(g_all)]
            if g_all.size:
                viol = max(0.0, float(np.max(g_all - self.g_max)))
        ok = ~self._gen_crashed
        F = np.where(ok[:, None], self._gen_F, worst)
        if self.g_max is not None:
            G = np.where(ok, self._gen_g - self.g_max, 1.0 + viol)
        else:
            G = np.where(ok, 0.0, 1.0 + viol)
        Evaluator().eval(StaticProblem(self._problem, F=F, G=G[:, None]), self._pop)
        self._algorithm.tell(infills=self._pop)
        self.generation += 1
        self._new_generation()

    # ------------------------------------------------------------------ ask
    def _ask(self, n: int) -> FloatArray:
        free = np.flatnonzero(~self._asked & ~self._told)[:n]
        self._asked[free] = True
        return self._eval_pos[free].copy()

    # ------------------------------------------------------------------ tell
    def _match(self, x: FloatArray) -> int:
        tol = 1e-12 * (self.bounds[:, 1] - self.bounds[:, 0])
        close = np.all(np.abs(self._eval_pos - x) <= tol, axis=1) & ~self._told
        idx = np.flatnonzero(close)
        if idx.size == 0:
            raise ValueError(
                f"x does not match any untold member of NSGA-II generation {self.generation}; "
                "an NSGA2 optimiser can only be told its own proposals"
            )
        asked = idx[self._asked[idx]]
        return int(asked[0] if asked.size else idx[0])

    def tell(self, x: Any, F: Any, g: Any = np.nan, crashed: Any = False) -> None:
        """Record evaluated members of the current generation.

        Parameters
        ----------
        x : array of shape (d,) or (n, d)
            Evaluated points, each a member of the current generation not told yet.
        F : array of shape (m,) or (n, m)
            Objective values (minimised); NaN allowed for crashed points.
        g : float or array of length n, default NaN
            Constraint values.
        crashed : bool or array of length n, default False
            Crash flags.

        Returns
        -------
        None

        Raises
        ------
        ValueError
            If a shape is wrong or a point is not an untold member of the current generation.
        """
        X, Fm, gv, cv = self._normalise_mo(x, F, g, crashed)
        for i in range(X.shape[0]):
            self._match_idx = self._match(X[i])
            self._record_mo(X[i : i + 1], Fm[i : i + 1], gv[i : i + 1], cv[i : i + 1])

    def _after_tell(self, X: FloatArray, J: FloatArray, g: FloatArray, crashed: BoolArray) -> None:
        j = self._match_idx
        assert j is not None
        self._match_idx = None
        self._told[j] = True
        self._asked[j] = True
        self._gen_F[j] = self._F[-1]
        self._gen_g[j] = g[0]
        self._gen_crashed[j] = crashed[0]
        if self._told.all():
            self._finish_generation()
