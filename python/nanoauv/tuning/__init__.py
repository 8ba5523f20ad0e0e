"""Ask/tell optimisers for the Kalman-filter tuning problem (paper ``eq:generalOptProb``;
``docs/models.md``, "The tuning problem").

* :class:`BayesianOptimizer` - constrained BO (crash constraint by virtual data
  points, constrained EI or constrained MES, constant-liar batches).
* :class:`ParticleSwarmOptimizer` - the constrained PSO of the paper's MATLAB toolbox (File Exchange 25986), in numpy.
* :class:`RandomSearch` - seeded uniform baseline.

Several objectives (issue 14, :class:`MultiObjectiveOptimizer`: ``tell(x, F, g, crashed)`` with
``F`` of shape ``(n, m)``, ``front``, ``hypervolume``):

* :class:`MultiObjectiveBO` - ParEGO multi-objective BO on the BO's GP machinery.
* :class:`NSGA2` - pymoo's NSGA-II through the same protocol (the baseline).

All share :class:`Optimizer`'s protocol: ``ask(n) -> (n, d)``,
``tell(x, J, g, crashed)``, ``best``, ``history``. Importing this package
does not import the native simulator.
"""

from __future__ import annotations

from typing import Any

from .base import DEFAULT_BOUNDS, DEFAULT_BUDGET, Best, Optimizer
from .bayes import BayesianOptimizer
from .mobo import MultiObjectiveBO
from .multi import MultiObjectiveOptimizer
from .nsga2 import NSGA2
from .pso import ParticleSwarmOptimizer
from .random_search import RandomSearch

OPTIMIZERS: dict[str, type[Optimizer]] = {
    "bo": BayesianOptimizer,
    "pso": ParticleSwarmOptimizer,
    "random": RandomSearch,
}


def make_optimizer(name: str, **kwargs: Any) -> Optimizer:
    """Construct an optimiser by short name ("bo", "pso" or "random")."""
    try:
        cls = OPTIMIZERS[name]
    except (KeyError, TypeError):
        raise ValueError(f"optimizer must be one of {sorted(OPTIMIZERS)}, got {name!r}") from None
    return cls(**kwargs)


MULTI_OPTIMIZERS: dict[str, type[MultiObjectiveOptimizer]] = {
    "mobo": MultiObjectiveBO,
    "nsga2": NSGA2,
}


def make_multi_optimizer(name: str, **kwargs: Any) -> MultiObjectiveOptimizer:
    """Construct a multi-objective optimiser by short name.

    Parameters
    ----------
    name : {"mobo", "nsga2"}
        Key of :data:`MULTI_OPTIMIZERS`.
    **kwargs
        Constructor keywords (``bounds``, ``budget``, ``seed``, ``g_max``, ``n_objectives``,
        ``objective_names`` and the optimiser's own).

    Returns
    -------
    MultiObjectiveOptimizer
        The new optimiser.

    Raises
    ------
    ValueError
        If ``name`` is unknown (or a keyword is bad, naming it).

    Examples
    --------
    >>> make_multi_optimizer("nsga2", budget=40, seed=0, pop_size=10).available
    10
    """
    try:
        cls = MULTI_OPTIMIZERS[name]
    except (KeyError, TypeError):
        raise ValueError(f"optimizer must be one of {sorted(MULTI_OPTIMIZERS)}, got {name!r}") from None
    return cls(**kwargs)


__all__ = [
    "DEFAULT_BOUNDS",
    "DEFAULT_BUDGET",
    "MULTI_OPTIMIZERS",
    "NSGA2",
    "OPTIMIZERS",
    "BayesianOptimizer",
    "Best",
    "MultiObjectiveBO",
    "MultiObjectiveOptimizer",
    "Optimizer",
    "ParticleSwarmOptimizer",
    "RandomSearch",
    "make_multi_optimizer",
    "make_optimizer",
]
