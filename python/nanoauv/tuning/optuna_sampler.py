"""Optuna's samplers behind the :class:`~nanoauv.tuning.Optimizer` protocol: the optimisers a user
would pick instead of ours (issue 16's tuner benchmark, ``benchmarks/optimizers.py``).

* ``sampler="tpe"``: :class:`optuna.samplers.TPESampler` with its defaults (independent
  Parzen estimators per parameter, 10 random start-up trials).
* ``sampler="tpe-multivariate"``: the same with ``multivariate=True`` (one joint estimator).
* ``sampler="gp"``: :class:`optuna.samplers.GPSampler` (needs PyTorch; :func:`gp_available`).

Crashes and the constraint are told as optuna's constrained optimisation expects them, as the
trial's constraint value (feasible when it is <= 0; optuna >= 5 reads it from the trial, optuna 4
through ``constraints_func``): a feasible evaluation has constraint
``g - g_max`` (``-1`` without ``g_max``), an infeasible one its positive violation ``g - g_max``,
a crashed one :data:`CRASH_VIOLATION` (worse than any violation the open loop's g in degrees
reaches). Every trial is COMPLETE with a finite value: the crash's value is the worst J told so
far (optuna's constrained TPE ranks infeasible trials by violation, not by value; the GP sampler
models the value, so a crash gets the value of the worst evaluation, as the virtual data points
of our BO do). Nothing is FAIL: a failed trial is invisible to optuna's samplers, which would
then propose the crash region again.

Determinism: a proposal is a pure function of the seed, the number of points told and pending,
and the told history: every :meth:`ask` builds an in-memory study from the told trials and a
sampler seeded by ``(seed, k)`` for point ``k``, so a resumed study proposes the points of an
uninterrupted one (optuna's own samplers keep a random state that advances with every ask).
Points of one batch are asked in one such study, the earlier ones RUNNING (TPE's constant liar).

Optuna is imported when one of these optimisers is constructed (``pip install nanoauv[optuna]``).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from .base import DEFAULT_BUDGET, FloatArray, Optimizer

#: optuna sampler names this adapter builds
SAMPLERS = ("tpe", "tpe-multivariate", "gp")

#: the constraint value of a crashed evaluation (feasible is <= 0)
CRASH_VIOLATION = 1.0e6


def gp_available() -> bool:
    """Whether optuna's GP sampler can run here (it needs PyTorch)."""
    import importlib.util

    return importlib.util.find_spec("torch") is not None


def _constraints(trial: Any) -> list[float]:
    """optuna 4's ``constraints_func``: the violation stored with the trial."""
    from optuna.samplers._base import _CONSTRAINTS_KEY

    return list(trial.system_attrs[_CONSTRAINTS_KEY])


class OptunaOptimizer(Optimizer):
    """An optuna sampler as an ask/tell :class:`~nanoauv.tuning.Optimizer` (module docstring).

    Parameters beyond those of :class:`~nanoauv.tuning.base.Optimizer`:

    sampler
        One of :data:`SAMPLERS`; default ``"tpe"`` (optuna's default sampler).
    n_startup_trials
        Random trials before the model is used (optuna's default 10).

    Examples
    --------
    >>> opt = OptunaOptimizer(sampler="tpe", budget=12, seed=1, g_max=3.0)
    >>> x = opt.ask()
    >>> opt.tell(x, J=[1.5], g=[2.0])
    >>> round(opt.best.J, 3)
    1.5
    """

    name = "optuna"

    def __init__(
        self,
        *,
        bounds: Any = None,
        budget: int = DEFAULT_BUDGET,
        seed: int = 0,
        g_max: float | None = None,
        sampler: str = "tpe",
        n_startup_trials: int = 10,
    ) -> None:
        super().__init__(bounds=bounds, budget=budget, seed=seed, g_max=g_max)
        if sampler not in SAMPLERS:
            raise ValueError(f"sampler must be one of {SAMPLERS}, got {sampler!r}")
        if isinstance(n_startup_trials, bool) or not isinstance(n_startup_trials, int) or n_startup_trials < 1:
            raise ValueError(f"n_startup_trials must be a positive integer, got {n_startup_trials!r}")
        try:
            import optuna
        except ImportError:
            raise ValueError("the optuna optimisers need optuna: pip install 'nanoauv[optuna]'") from None
        if sampler == "gp" and not gp_available():
            raise ValueError("optuna's GP sampler needs PyTorch, which is not installed (pip install torch)")
        self.sampler = sampler
        self.name = sampler  # the study's optimizer name
        self.n_startup_trials = n_startup_trials
        self._optuna = optuna
        self._dists: dict[str, Any] = {
            name: optuna.distributions.FloatDistribution(float(lo), float(hi))
            for name, (lo, hi) in zip(self.param_names, self.bounds)
        }
        self._trials: list[Any] = []
        # optuna >= 5 takes the constraint with the trial (and deprecates constraints_func)
        self._legacy = int(str(optuna.__version__).split(".")[0]) < 5

    def config(self) -> dict[str, Any]:
        cfg = super().config()
        cfg.update(sampler=self.sampler, n_startup_trials=self.n_startup_trials,
                   optuna=str(self._optuna.__version__))
        return cfg

    def _make_sampler(self, k: int) -> Any:
        samplers = self._optuna.samplers
        seed = int(np.random.SeedSequence([self.seed, k]).generate_state(1)[0])
        extra: dict[str, Any] = {"constraints_func": _constraints} if self._legacy else {}
        if self.sampler == "gp":
            return samplers.GPSampler(seed=seed, n_startup_trials=self.n_startup_trials,
                                      deterministic_objective=True, **extra)
        return samplers.TPESampler(seed=seed, n_startup_trials=self.n_startup_trials,
                                   multivariate=self.sampler == "tpe-multivariate", **extra)

    def _ask(self, n: int) -> FloatArray:
        optuna = self._optuna
        k0 = self.n_told + self.n_pending
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        study = optuna.create_study(direction="minimize", sampler=self._make_sampler(k0))
        study.add_trials(self._trials)
        out = np.empty((n, self.dim))
        with warnings.catch_warnings():
            # the multivariate TPE and the GP sampler announce themselves as experimental
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            for i in range(n):
                if i:
                    study.sampler = self._make_sampler(k0 + i)
                trial = study.ask(self._dists)
                out[i] = [trial.params[p] for p in self.param_names]
        return out

    def _after_tell(self, X: FloatArray, J: FloatArray, g: FloatArray, crashed: np.ndarray) -> None:
        from optuna.samplers._base import _CONSTRAINTS_KEY

        n0 = len(self._J) - X.shape[0]  # the rows told now are the last ones recorded
        for i in range(X.shape[0]):
            if crashed[i]:
                # the worst J told before this row, as when the rows are told one at a time
                earlier = [v for v in self._J[: n0 + i] if np.isfinite(v)]
                value, violation = (max(earlier) if earlier else 0.0), CRASH_VIOLATION
            else:
                value = float(J[i])
                violation = float(g[i] - self.g_max) if self.g_max is not None else -1.0
            where: dict[str, Any] = (
                {"system_attrs": {_CONSTRAINTS_KEY: [violation]}} if self._legacy
                else {"constraints": {"g": violation}}
            )
            self._trials.append(self._optuna.trial.create_trial(
                params={p: float(X[i, j]) for j, p in enumerate(self.param_names)},
                distributions=self._dists,
                value=value,
                **where,
            ))
