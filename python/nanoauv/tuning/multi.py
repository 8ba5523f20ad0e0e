"""The ask/tell protocol for several objectives (issue 14: the Pareto front of the tuning problem).

A :class:`MultiObjectiveOptimizer` proposes parameter vectors with
:meth:`~nanoauv.tuning.base.Optimizer.ask` like every optimiser of
:mod:`nanoauv.tuning` and learns their outcome with :meth:`MultiObjectiveOptimizer.tell`,
whose second argument is the vector of ``m`` objectives ``F`` (all minimised) instead of one
``J``. The inequality constraint ``g <= g_max`` and the crash flag mean what they mean in
:mod:`nanoauv.tuning.base`: a crashed evaluation has no objectives, a non-crashed one with a
non-finite objective (or a non-finite ``g`` while a constraint is active) counts as crashed,
and neither crashed nor infeasible evaluations are ever on the :attr:`~MultiObjectiveOptimizer.front`.

The determinism contract of :mod:`nanoauv.tuning.base` holds unchanged: proposals are a pure
function of ``seed``, of the sequence of told evaluations and of the pending points, so telling
the stored rows of a study (in order) to a fresh optimiser with the same settings reproduces
the future proposals exactly.

Quality of a front: :meth:`~MultiObjectiveOptimizer.hypervolume` (the volume dominated by the
feasible front and bounded by a reference point, Zitzler & Thiele 1998), computed by pymoo's
``pymoo.indicators.hv.HV`` (imported lazily), and
:meth:`~MultiObjectiveOptimizer.hypervolume_curve` against the number of evaluations.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from .base import DEFAULT_BUDGET, BoolArray, FloatArray, Optimizer

#: History columns that objective names may not take.
RESERVED_COLUMNS = ("index", "g", "crashed", "feasible", "on_front")


def validate_n_objectives(n_objectives: Any) -> int:
    """``n_objectives`` as an int >= 2, or ValueError naming it."""
    if isinstance(n_objectives, bool) or not isinstance(n_objectives, numbers.Integral) or n_objectives < 2:
        raise ValueError(f"n_objectives must be an integer >= 2, got {n_objectives!r}")
    return int(n_objectives)


def validate_objective_names(names: Any, n_objectives: int, reserved: Sequence[str]) -> list[str]:
    """Objective names (default ``f1..fm``): ``m`` distinct non-empty strings, none of ``reserved``."""
    if names is None:
        return [f"f{j + 1}" for j in range(n_objectives)]
    if isinstance(names, str) or not isinstance(names, Sequence):
        raise ValueError(f"objective_names must be a sequence of {n_objectives} strings, got {names!r}")
    out = list(names)
    if len(out) != n_objectives or not all(isinstance(s, str) and s for s in out):
        raise ValueError(f"objective_names must be {n_objectives} non-empty strings (n_objectives), got {names!r}")
    if len(set(out)) != len(out):
        raise ValueError(f"objective_names must be distinct, got {names!r}")
    clash = [s for s in out if s in reserved]
    if clash:
        raise ValueError(f"objective_names may not use the history column name(s) {clash}")
    return out


def non_dominated(F: FloatArray) -> BoolArray:
    """Mask of the rows of ``F`` (shape ``(n, m)``, minimisation) that no other row dominates.

    Row ``a`` dominates row ``b`` when ``a <= b`` in every objective and ``a < b`` in at least
    one; equal rows do not dominate each other, so duplicates of a front point are all kept.
    Rows with a non-finite value (NaN, inf) are never non-dominated and dominate nothing.

    Parameters
    ----------
    F : array of shape (n, m)
        Objective values.

    Returns
    -------
    numpy.ndarray of bool, shape (n,)
        True for the non-dominated rows.

    Examples
    --------
    >>> non_dominated(np.array([[1.0, 2.0], [2.0, 1.0], [2.0, 2.0]])).tolist()
    [True, True, False]
    """
    a = np.asarray(F, dtype=float)
    keep = np.zeros(len(a), dtype=bool)
    rows = np.flatnonzero(np.isfinite(a).all(axis=1))
    if rows.size == 0:
        return keep
    # a point is dominated only by points before it in lexicographic order, and then by one on
    # the front (domination is transitive): one pass against the front found so far
    order = rows[np.lexsort(a[rows].T[::-1])]
    front = np.empty((0, a.shape[1]))
    for i in order:
        f = a[i]
        if front.shape[0] and np.any(np.all(front <= f, axis=1) & np.any(front < f, axis=1)):
            continue
        keep[i] = True
        front = np.vstack([front, f])
    return keep


class MultiObjectiveOptimizer(Optimizer):
    """Abstract ask/tell optimiser of ``m >= 2`` objectives over a box (minimisation of each).

    Parameters
    ----------
    bounds : sequence of (low, high), optional
        The box, one pair per dimension; default ``[(-3, 3)] * 5``.
    budget : int, default 225
        Total number of evaluations.
    seed : int, default 0
        Non-negative; all randomness derives from it.
    g_max : float or None, default None
        Constraint threshold (feasible when ``g <= g_max``); None: unconstrained.
    n_objectives : int, default 2
        Number of objectives ``m`` (>= 2).
    objective_names : sequence of str, optional
        Names of the objectives (the history's columns), default ``f1..fm``.

    Raises
    ------
    ValueError
        For a bad argument, naming it.

    Examples
    --------
    >>> from nanoauv.tuning import NSGA2
    >>> opt = NSGA2(budget=4, seed=0, pop_size=4, n_objectives=2)
    >>> X = opt.ask(4)
    >>> opt.tell(X, np.c_[X[:, 0], -X[:, 0]])
    >>> len(opt.front) == 4 and opt.best is None
    True
    """

    name = "multi"

    def __init__(
        self,
        *,
        bounds: Sequence[tuple[float, float]] | FloatArray | None = None,
        budget: int = DEFAULT_BUDGET,
        seed: int = 0,
        g_max: float | None = None,
        n_objectives: int = 2,
        objective_names: Sequence[str] | None = None,
    ) -> None:
        Optimizer.__init__(self, bounds=bounds, budget=budget, seed=seed, g_max=g_max)
        self._init_objectives(n_objectives, objective_names)

    def _init_objectives(self, n_objectives: Any, objective_names: Any) -> None:
        """Set up the objective bookkeeping (called by every subclass's constructor)."""
        self.n_objectives = validate_n_objectives(n_objectives)
        reserved = [*RESERVED_COLUMNS, *self.param_names]
        self.objective_names = validate_objective_names(objective_names, self.n_objectives, reserved)
        self._F: list[FloatArray] = []

    def config(self) -> dict[str, Any]:
        """JSON-serialisable settings that determine the optimiser's behaviour.

        Returns
        -------
        dict
            The base settings plus ``n_objectives`` and ``objective_names``.
        """
        cfg = super().config()
        cfg.update(n_objectives=self.n_objectives, objective_names=list(self.objective_names))
        return cfg

    # ------------------------------------------------------------------ tell
    def tell(self, x: Any, F: Any, g: Any = np.nan, crashed: Any = False) -> None:
        """Record evaluated points.

        Parameters
        ----------
        x : array of shape (d,) or (n, d)
            The evaluated points (need not have been asked, e.g. when replaying a study).
        F : array of shape (m,) or (n, m)
            Objective values, all minimised; NaN allowed for crashed points. A row with a
            non-finite value counts as crashed.
        g : float or array of length n, default NaN
            Constraint values (feasible when ``g <= g_max``).
        crashed : bool or array of length n, default False
            Crash flags.

        Returns
        -------
        None

        Raises
        ------
        ValueError
            If a shape is wrong, ``x`` lies outside the bounds, or (subclasses) the point
            cannot be told, naming the argument.
        """
        X, Fm, gv, cv = self._normalise_mo(x, F, g, crashed)
        self._before_tell(X)
        self._record_mo(X, Fm, gv, cv)

    def _normalise_mo(
        self, x: Any, F: Any, g: Any, crashed: Any
    ) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray]:
        X = self._check_x(x)
        n, m = X.shape[0], self.n_objectives
        try:
            Fm = np.asarray(F, dtype=float)
        except (TypeError, ValueError):
            raise ValueError("F must be numeric (NaN allowed for crashed points)") from None
        if n == 1 and Fm.shape == (m,):
            Fm = Fm[None, :]
        if Fm.shape != (n, m):
            raise ValueError(f"F must have shape ({m},) for one point or (n, {m}) = ({n}, {m}), got {np.shape(F)}")
        # the base's normalisation with a stand-in J that is NaN where a row of F is not finite
        J = np.where(np.all(np.isfinite(Fm), axis=1), 0.0, np.nan)
        X, _, gv, cv = self._normalise(X, J, g, crashed)
        Fm = np.where(cv[:, None], np.nan, Fm)
        self._check_objectives(Fm, cv)
        return X, Fm, gv, cv

    def _check_objectives(self, F: FloatArray, crashed: BoolArray) -> None:  # noqa: B027 (optional hook)
        """Hook: validate the (normalised) objectives before anything is recorded."""

    def _record_mo(self, X: FloatArray, F: FloatArray, gv: FloatArray, cv: BoolArray) -> None:
        """Append the objectives, then record as the base does (``J`` is NaN: unused)."""
        self._F.extend(row.copy() for row in F)
        self._record(X, np.full(X.shape[0], np.nan), gv, cv)

    # ------------------------------------------------------------------ results
    @property
    def objectives(self) -> FloatArray:
        """Told objective values, shape ``(n_told, m)`` (NaN rows for crashed evaluations)."""
        return np.asarray(self._F, dtype=float).reshape(self.n_told, self.n_objectives)

    @property
    def best(self) -> None:
        """Always None: several objectives have no single best point; see :attr:`front`."""
        return None

    def front_indices(self, n: int | None = None) -> Any:
        """Indices of the non-dominated feasible, non-crashed evaluations among the first ``n``.

        Parameters
        ----------
        n : int, optional
            Only the first ``n`` told evaluations (default all).

        Returns
        -------
        numpy.ndarray of int
            Evaluation indices in increasing order.
        """
        k = self.n_told if n is None else max(0, min(int(n), self.n_told))
        feas = np.flatnonzero(self.feasible_mask()[:k])
        if feas.size == 0:
            return feas
        return feas[non_dominated(self.objectives[feas])]

    @property
    def front(self) -> pd.DataFrame:
        """The rows of :attr:`history` on the front, sorted by the first objective."""
        h = self.history
        f = h[h["on_front"]]
        return f.sort_values([self.objective_names[0], "index"], kind="stable").reset_index(drop=True)

    @property
    def history(self) -> pd.DataFrame:
        """One row per told evaluation.

        Columns: ``index``, the parameters (``a1..a5``; ``x1..xd`` unless 5-D), the objectives
        (:attr:`objective_names`, default ``f1..fm``), ``g``, ``crashed``, ``feasible``
        (not crashed and ``g <= g_max`` if a constraint is set) and ``on_front``
        (non-dominated among the feasible evaluations told so far).
        """
        n = self.n_told
        X = np.asarray(self._X, dtype=float).reshape(n, self.dim)
        F = self.objectives
        df = pd.DataFrame({"index": np.arange(n, dtype=int)})
        for j, name in enumerate(self.param_names):
            df[name] = X[:, j]
        for j, name in enumerate(self.objective_names):
            df[name] = F[:, j]
        df["g"] = np.asarray(self._g, dtype=float)
        df["crashed"] = np.asarray(self._crashed, dtype=bool)
        df["feasible"] = self.feasible_mask()
        on = np.zeros(n, dtype=bool)
        on[self.front_indices()] = True
        df["on_front"] = on
        return df

    def _check_ref(self, ref: Any) -> FloatArray:
        try:
            r = np.asarray(ref, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"ref must be {self.n_objectives} finite numbers, got {ref!r}") from None
        if r.shape != (self.n_objectives,) or not np.all(np.isfinite(r)):
            raise ValueError(f"ref must be {self.n_objectives} finite numbers (one per objective), got {ref!r}")
        return r

    def hypervolume(self, ref: Any) -> float:
        """Hypervolume of the feasible front with respect to the reference point ``ref``.

        Points that do not dominate ``ref`` contribute nothing (pymoo's ``HV``).

        Parameters
        ----------
        ref : sequence of m floats
            Reference point (an upper bound of the region of interest in every objective).

        Returns
        -------
        float
            The dominated volume, 0.0 without a feasible point.

        Raises
        ------
        ValueError
            If ``ref`` does not hold ``m`` finite numbers.
        """
        r = self._check_ref(ref)
        idx = self.front_indices()
        return _hv(self.objectives[idx], r)

    def hypervolume_curve(self, ref: Any) -> FloatArray:
        """Hypervolume of the feasible front of the first ``k`` evaluations, ``k = 1..n_told``.

        Parameters
        ----------
        ref : sequence of m floats
            Reference point, as in :meth:`hypervolume`.

        Returns
        -------
        numpy.ndarray of float, shape (n_told,)
            Non-decreasing hypervolumes.

        Raises
        ------
        ValueError
            If ``ref`` does not hold ``m`` finite numbers.
        """
        r = self._check_ref(ref)
        F = self.objectives
        feas = self.feasible_mask()
        out = np.zeros(self.n_told)
        front = np.empty((0, self.n_objectives))
        hv = 0.0
        for k in range(self.n_told):
            if feas[k] and not np.any(np.all(front <= F[k], axis=1)):
                front = np.vstack([front[~np.all(F[k] <= front, axis=1)], F[k]])
                hv = _hv(front, r)
            out[k] = hv
        return out

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(dim={self.dim}, n_objectives={self.n_objectives}, budget={self.budget}, "
            f"seed={self.seed}, g_max={self.g_max}, told={self.n_told}, pending={self.n_pending})"
        )


def _hv(F: FloatArray, ref: FloatArray) -> float:
    if F.shape[0] == 0:
        return 0.0
    from pymoo.indicators.hv import HV

    return float(HV(ref_point=ref)(np.asarray(F, dtype=float)))
