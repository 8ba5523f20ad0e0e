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

import importlib
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .base import DEFAULT_BOUNDS, DEFAULT_BUDGET, Best, Optimizer
    from .bayes import BayesianOptimizer
    from .mobo import MultiObjectiveBO
    from .multi import MultiObjectiveOptimizer
    from .nsga2 import NSGA2
    from .optuna_sampler import OptunaOptimizer
    from .pso import ParticleSwarmOptimizer
    from .random_search import RandomSearch

#: The optimiser classes (and the protocol's names) and their modules, imported when first used:
#: the Bayesian optimisers pull in SciPy's optimisers and statistics (about 1 s), the protocol
#: numpy, which ``nanoauv --help`` (it needs only the registries' names), the storage layer and a
#: PSO study do not need.
_LAZY = {
    "DEFAULT_BOUNDS": ".base",
    "DEFAULT_BUDGET": ".base",
    "Best": ".base",
    "Optimizer": ".base",
    "MultiObjectiveOptimizer": ".multi",
    "BayesianOptimizer": ".bayes",
    "MultiObjectiveBO": ".mobo",
    "NSGA2": ".nsga2",
    "OptunaOptimizer": ".optuna_sampler",
    "ParticleSwarmOptimizer": ".pso",
    "RandomSearch": ".random_search",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


class _Registry(Mapping[str, Any]):
    """Short name -> optimiser class, importing a class's module only when it is looked up."""

    def __init__(self, classes: dict[str, str]) -> None:
        self._classes = classes

    def __getitem__(self, key: str) -> Any:
        return __getattr__(self._classes[key])

    def __iter__(self) -> Iterator[str]:
        return iter(self._classes)

    def __len__(self) -> int:
        return len(self._classes)

    def __repr__(self) -> str:
        return f"{{{', '.join(f'{k!r}: {v}' for k, v in self._classes.items())}}}"


OPTIMIZERS: Mapping[str, type[Optimizer]] = _Registry({
    "bo": "BayesianOptimizer",
    "pso": "ParticleSwarmOptimizer",
    "random": "RandomSearch",
})


def make_optimizer(name: str, **kwargs: Any) -> Optimizer:
    """Construct an optimiser by short name ("bo", "pso" or "random")."""
    try:
        cls = OPTIMIZERS[name]
    except (KeyError, TypeError):
        raise ValueError(f"optimizer must be one of {sorted(OPTIMIZERS)}, got {name!r}") from None
    return cls(**kwargs)


MULTI_OPTIMIZERS: Mapping[str, type[MultiObjectiveOptimizer]] = _Registry({
    "mobo": "MultiObjectiveBO",
    "nsga2": "NSGA2",
})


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
    "OptunaOptimizer",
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
