"""The ask/tell protocol shared by every optimiser of :mod:`nanoauv.tuning`.

An optimiser proposes parameter vectors with :meth:`Optimizer.ask` and learns
their outcome with :meth:`Optimizer.tell`. An outcome is the objective ``J``,
the inequality-constraint value ``g`` (feasible when ``g <= g_max``) and a
crash flag: a crashed evaluation (diverged filter, goal not reached; paper
``eq:generalOptProb``, ``l(a) = 1``) has neither ``J`` nor ``g`` (both may be NaN).

Determinism contract (needed by :func:`nanoauv.study.run_study` to resume an
interrupted study): every optimiser's proposals are a pure function of
``seed``, of the sequence of told evaluations, and of the points asked but
not yet told. Telling the stored evaluations of a study (in order) to a
freshly constructed optimiser with the same settings therefore yields the
same future proposals as the uninterrupted run.

Normalisation of outcomes in :meth:`Optimizer.tell`: a non-crashed
evaluation whose ``J`` is not finite (or whose ``g`` is not finite while a
constraint is active) is treated as crashed, so one bad simulation can never
poison a long study.
"""

from __future__ import annotations

import abc
import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal, overload

import numpy as np
import numpy.typing as npt
import pandas as pd

#: Array of float64 (parameter vectors and matrices, outcomes J and g).
FloatArray = npt.NDArray[np.float64]
#: Array of booleans (crash flags, feasibility masks).
BoolArray = npt.NDArray[np.bool_]

DEFAULT_BOUNDS: tuple[tuple[float, float], ...] = ((-3.0, 3.0),) * 5
DEFAULT_BUDGET = 225


@dataclass(frozen=True)
class Best:
    """The best feasible, non-crashed evaluation told so far."""

    x: FloatArray
    J: float
    g: float
    index: int

    def as_dict(self) -> dict[str, Any]:
        return {"x": self.x.tolist(), "J": self.J, "g": self.g, "index": self.index}


def validate_bounds(bounds: Any) -> FloatArray:
    """Return bounds as a float array of shape (d, 2) or raise ValueError('bounds ...')."""
    if bounds is None:
        bounds = DEFAULT_BOUNDS
    try:
        arr = np.asarray(bounds, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"bounds must be a sequence of (low, high) pairs: {exc}") from None
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 1:
        raise ValueError(f"bounds must have shape (d, 2) with d >= 1, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("bounds must be finite")
    bad = np.flatnonzero(arr[:, 0] >= arr[:, 1])
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"bounds[{i}] must satisfy low < high, got ({arr[i, 0]}, {arr[i, 1]})"
        )
    return arr


@overload
def validate_positive_int(name: str, value: Any, *, allow_none: Literal[False] = ...) -> int: ...
@overload
def validate_positive_int(name: str, value: Any, *, allow_none: bool) -> int | None: ...
def validate_positive_int(name: str, value: Any, *, allow_none: bool = False) -> int | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be a positive integer, got {value!r}")  # noqa: TRY004 (API promises ValueError)
    if value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def validate_seed(seed: Any) -> int:
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def validate_g_max(g_max: Any) -> float | None:
    if g_max is None:
        return None
    try:
        val = float(g_max)
    except (TypeError, ValueError):
        raise ValueError(f"g_max must be a finite number or None, got {g_max!r}") from None
    if not math.isfinite(val):
        raise ValueError(f"g_max must be a finite number or None, got {g_max!r}")
    return val


def param_names(dim: int) -> list[str]:
    """Column names of the parameters: a1..a5 for the 5-D tuning problem, x1..xd otherwise."""
    prefix = "a" if dim == 5 else "x"
    return [f"{prefix}{i + 1}" for i in range(dim)]


def child_rng(seed: int, *keys: int) -> np.random.Generator:
    """A generator that depends only on (seed, keys): the basis of replay determinism."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), *[int(k) for k in keys]]))


class Optimizer(abc.ABC):
    """Abstract ask/tell optimiser over a box (minimisation).

    Keyword-only constructor arguments common to all optimisers:

    bounds
        Sequence of ``(low, high)`` per dimension; default ``[(-3, 3)] * 5``.
    budget
        Total number of evaluations; :meth:`ask` never proposes more than
        ``budget - n_told - n_pending`` points. Default 225 (the paper).
    seed
        Non-negative integer; all randomness derives from it.
    g_max
        Constraint threshold (feasible when ``g <= g_max``); ``None`` means
        unconstrained (``g`` is recorded but ignored). The paper's open loop
        uses 3.0 deg.
    """

    #: short name used in study settings ("bo", "pso", "random")
    name: str = "optimizer"

    def __init__(
        self,
        *,
        bounds: Sequence[tuple[float, float]] | FloatArray | None = None,
        budget: int = DEFAULT_BUDGET,
        seed: int = 0,
        g_max: float | None = None,
    ) -> None:
        self.bounds = validate_bounds(bounds)
        self.dim = int(self.bounds.shape[0])
        self.budget = validate_positive_int("budget", budget)
        self.seed = validate_seed(seed)
        self.g_max = validate_g_max(g_max)
        self.param_names = param_names(self.dim)
        self._X: list[FloatArray] = []
        self._J: list[float] = []
        self._g: list[float] = []
        self._crashed: list[bool] = []
        self._pending: list[FloatArray] = []

    # ------------------------------------------------------------------ info
    @property
    def n_told(self) -> int:
        return len(self._X)

    @property
    def n_pending(self) -> int:
        return len(self._pending)

    @property
    def remaining(self) -> int:
        """Evaluations that may still be asked (budget minus told minus pending)."""
        return max(0, self.budget - self.n_told - self.n_pending)

    @property
    def available(self) -> int:
        """How many points :meth:`ask` can return right now (PSO: rest of the iteration)."""
        return self.remaining

    @property
    def done(self) -> bool:
        return self.n_told >= self.budget

    def extend_budget(self, budget: int) -> None:
        """Raise the budget to ``budget`` (>= the current one) to continue past the planned end.

        Nothing is re-planned: what the constructor derived from the budget keeps its planned
        value. BO keeps its initial design (``n_initial = min(2 d + 1, planned budget)``); PSO keeps
        its number of iterations ``G = ceil(planned budget / n_particles)``, so its inertia
        schedule holds its end value past iteration ``G`` (``inertia_end``; ``inertia_start``
        when the plan had fewer than 2 iterations ("toolbox") or 3 ("linear")); random search
        does not depend on the budget. Proposals therefore stay a pure function of the seed,
        the construction budget and the history: extending 3 -> 5 -> 6 proposes what 3 -> 6
        does (:func:`nanoauv.run_study` extends studies this way).
        """
        b = validate_positive_int("budget", budget)
        if b < self.budget:
            raise ValueError(f"budget can only be raised: {b} < the current budget {self.budget}")
        self.budget = b

    def config(self) -> dict[str, Any]:
        """JSON-serialisable settings that determine the optimiser's behaviour."""
        return {
            "class": type(self).__name__,
            "bounds": self.bounds.tolist(),
            "budget": self.budget,
            "seed": self.seed,
            "g_max": self.g_max,
        }

    # ------------------------------------------------------------------ ask
    def ask(self, n: int = 1) -> FloatArray:
        """Propose ``n`` points, an array of shape ``(n, d)``.

        The points are remembered as pending until told; pending points
        influence further proposals (BO: constant liar).
        """
        n = validate_positive_int("n", n)
        if n > self.available:
            raise ValueError(
                f"n={n} exceeds the {self.available} point(s) {type(self).__name__} can "
                f"propose now (budget={self.budget}, told={self.n_told}, pending={self.n_pending})"
            )
        X = np.asarray(self._ask(n), dtype=float).reshape(n, self.dim)
        X = np.clip(X, self.bounds[:, 0], self.bounds[:, 1])
        self._pending.extend(row.copy() for row in X)
        return X

    @abc.abstractmethod
    def _ask(self, n: int) -> FloatArray:
        """Return n new points; the pending list holds earlier untold proposals."""

    # ------------------------------------------------------------------ tell
    def tell(self, x: Any, J: Any, g: Any = np.nan, crashed: Any = False) -> None:
        """Record evaluated points.

        ``x`` has shape ``(d,)`` or ``(n, d)``; ``J``, ``g``, ``crashed`` are
        scalars or length-``n`` arrays. ``J``/``g`` may be NaN for crashed
        evaluations. Points need not have been asked (e.g. replay of a study).
        """
        X, Jv, gv, cv = self._normalise(x, J, g, crashed)
        self._check_objective(Jv, cv)
        self._before_tell(X)
        self._record(X, Jv, gv, cv)

    def _normalise(
        self, x: Any, J: Any, g: Any, crashed: Any
    ) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray]:
        X = self._check_x(x)
        n = X.shape[0]
        Jv = self._check_vector("J", J, n)
        gv = self._check_vector("g", g, n)
        cv = np.asarray(crashed)
        if cv.ndim == 0:
            cv = np.full(n, bool(cv))
        cv = cv.reshape(-1) if cv.ndim == 2 and 1 in cv.shape else cv
        if cv.shape != (n,):
            raise ValueError(f"crashed must be a scalar or have length {n}, got shape {np.shape(crashed)}")
        cv = np.array([bool(c) for c in cv], dtype=bool)
        # normalisation: a non-finite outcome counts as a crash
        cv = cv | ~np.isfinite(Jv)
        if self.g_max is not None:
            cv = cv | ~np.isfinite(gv)
        Jv = np.where(cv, np.nan, Jv)
        gv = np.where(cv, np.nan, gv)
        return X, Jv, gv, cv

    def _record(self, X: FloatArray, Jv: FloatArray, gv: FloatArray, cv: BoolArray) -> None:
        for i in range(X.shape[0]):
            self._remove_pending(X[i])
            self._X.append(X[i].copy())
            self._J.append(float(Jv[i]))
            self._g.append(float(gv[i]))
            self._crashed.append(bool(cv[i]))
        self._after_tell(X, Jv, gv, cv)

    def _check_objective(self, J: FloatArray, crashed: BoolArray) -> None:  # noqa: B027 (optional hook)
        """Hook: validate the told (normalised) J before anything is recorded."""

    def _before_tell(self, X: FloatArray) -> None:  # noqa: B027 (optional hook)
        """Hook: validate told points before anything is recorded."""

    def _after_tell(self, X: FloatArray, J: FloatArray, g: FloatArray, crashed: BoolArray) -> None:  # noqa: B027
        """Hook called after the evaluations were appended."""

    def _remove_pending(self, x: FloatArray) -> None:
        for i, p in enumerate(self._pending):
            if np.array_equal(p, x) or np.allclose(p, x, rtol=0.0, atol=1e-12):
                del self._pending[i]
                return

    def _check_x(self, x: Any) -> FloatArray:
        try:
            X = np.asarray(x, dtype=float)
        except (TypeError, ValueError):
            raise ValueError("x must be a numeric array of shape (d,) or (n, d)") from None
        if X.ndim == 1:
            X = X[None, :]
        if X.ndim != 2 or X.shape[1] != self.dim or X.shape[0] < 1:
            raise ValueError(f"x must have shape ({self.dim},) or (n, {self.dim}), got {np.shape(x)}")
        if not np.all(np.isfinite(X)):
            raise ValueError("x must be finite (no NaN or inf)")
        span = self.bounds[:, 1] - self.bounds[:, 0]
        tol = 1e-9 * span
        if np.any(X < self.bounds[:, 0] - tol) or np.any(X > self.bounds[:, 1] + tol):
            raise ValueError("x lies outside bounds")
        return np.clip(X, self.bounds[:, 0], self.bounds[:, 1])

    @staticmethod
    def _check_vector(name: str, v: Any, n: int) -> FloatArray:
        try:
            arr = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be numeric (NaN allowed for crashed points)") from None
        if arr.ndim == 0:
            arr = np.full(n, float(arr))
        arr = arr.reshape(-1) if arr.ndim == 2 and 1 in arr.shape else arr
        if arr.shape != (n,):
            raise ValueError(f"{name} must be a scalar or have length {n}, got shape {np.shape(v)}")
        return arr

    # ------------------------------------------------------------------ results
    def feasible_mask(self) -> BoolArray:
        crashed = np.asarray(self._crashed, dtype=bool)
        ok = ~crashed
        if self.g_max is not None:
            g = np.asarray(self._g, dtype=float)
            with np.errstate(invalid="ignore"):
                ok = ok & (g <= self.g_max)
        return ok

    @property
    def best(self) -> Best | None:
        """Feasible, non-crashed minimum of J (None if there is none yet)."""
        if not self._X:
            return None
        feas = self.feasible_mask()
        if not feas.any():
            return None
        J = np.asarray(self._J, dtype=float)
        idx = np.flatnonzero(feas)
        i = int(idx[np.argmin(J[idx])])
        return Best(x=self._X[i].copy(), J=float(J[i]), g=float(self._g[i]), index=i)

    @property
    def history(self) -> pd.DataFrame:
        """One row per told evaluation: index, a1..a5 (x1..xd), J, g, crashed, feasible, best_so_far."""
        n = self.n_told
        X = np.asarray(self._X, dtype=float).reshape(n, self.dim)
        df = pd.DataFrame({"index": np.arange(n, dtype=int)})
        for j, name in enumerate(self.param_names):
            df[name] = X[:, j]
        df["J"] = np.asarray(self._J, dtype=float)
        df["g"] = np.asarray(self._g, dtype=float)
        df["crashed"] = np.asarray(self._crashed, dtype=bool)
        feas = self.feasible_mask()
        df["feasible"] = feas
        best = np.where(feas, df["J"].to_numpy(), np.inf)
        bsf = np.minimum.accumulate(best) if n else best
        df["best_so_far"] = np.where(np.isfinite(bsf), bsf, np.nan)
        return df

    # ------------------------------------------------------------------ helpers
    def _to_unit(self, X: FloatArray) -> FloatArray:
        return (X - self.bounds[:, 0]) / (self.bounds[:, 1] - self.bounds[:, 0])

    def _from_unit(self, U: FloatArray) -> FloatArray:
        return self.bounds[:, 0] + U * (self.bounds[:, 1] - self.bounds[:, 0])

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(dim={self.dim}, budget={self.budget}, seed={self.seed}, "
            f"g_max={self.g_max}, told={self.n_told}, pending={self.n_pending})"
        )
