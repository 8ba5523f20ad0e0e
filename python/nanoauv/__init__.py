"""nanoauv: GNC simulation of a miniature AUV with automatically tuned unscented Kalman filters.

>>> import nanoauv
>>> run = nanoauv.simulate("lawnmower", seed=0)
>>> run.summary["goal_reached"]
True

``import nanoauv`` loads only numpy and the compiled core (`nanoauv._core`). Every other public name
(and every submodule, e.g. ``nanoauv.plots``) is imported on first use (PEP 562 ``__getattr__``),
so pandas, scipy, matplotlib and the optimiser back-ends are paid for only by the calls that need them.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

from ._core import ConfigError, DubinsPath, NanoauvValueError, __version__

if TYPE_CHECKING:
    from ._api import (
        DEFAULT_OUTAGES,
        FILTERS,
        LOOPS,
        NAVIGATIONS,
        NIS_SENSORS,
        TRAJECTORIES,
        Run,
        aggregate_objective,
        dubins_path,
        evaluate,
        nis_criterion,
        objective,
        simulate,
        trajectories,
    )
    from .config import Config, default_config, profile_names, profile_switches
    from .identification import Identification, identify
    from .montecarlo import monte_carlo, paper_configs, summarize_monte_carlo
    from .outage import OutageStudy, outage_study
    from .pareto import ParetoResult, pareto
    from .pareto_study import run_pareto_study
    from .replay import load_log, replay
    from .rosbag import export_rosbag, is_rosbag, read_rosbag
    from .storage import StorageError
    from .study import Study, run_study

# public name -> the submodule that defines it (imported on first access)
_LAZY: dict[str, str] = {
    **dict.fromkeys(["DEFAULT_OUTAGES", "FILTERS", "LOOPS", "NAVIGATIONS", "NIS_SENSORS", "TRAJECTORIES", "Run",
                     "aggregate_objective", "dubins_path", "evaluate", "nis_criterion", "objective", "simulate",
                     "trajectories"], "_api"),
    **dict.fromkeys(["Config", "default_config", "profile_names", "profile_switches"], "config"),
    **dict.fromkeys(["Identification", "identify"], "identification"),
    **dict.fromkeys(["monte_carlo", "paper_configs", "summarize_monte_carlo"], "montecarlo"),
    **dict.fromkeys(["OutageStudy", "outage_study"], "outage"),
    **dict.fromkeys(["ParetoResult", "pareto"], "pareto"),
    "run_pareto_study": "pareto_study",
    **dict.fromkeys(["load_log", "replay"], "replay"),
    **dict.fromkeys(["export_rosbag", "is_rosbag", "read_rosbag"], "rosbag"),
    "StorageError": "storage",
    **dict.fromkeys(["Study", "run_study"], "study"),
}

# `nanoauv.pareto` and `nanoauv.replay` are the functions, which shadow the submodules of the same name
_SHADOWED = frozenset({"pareto", "replay"})


class _Package(types.ModuleType):
    """The package's module type: keeps a shadowing function when its submodule gets imported.

    Importing ``nanoauv.pareto`` (by any module, at any time) makes the import system set the package
    attribute ``pareto`` to the submodule; this puts the function of that name there instead.
    """

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _SHADOWED and isinstance(value, types.ModuleType) and hasattr(value, name):
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __getattr__(name: str) -> Any:
    """Import a public name or a submodule on first access (PEP 562)."""
    module = _LAZY.get(name)
    if module is not None:
        value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
        globals()[name] = value
        return value
    if not name.startswith("__"):
        try:
            return importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as e:
            if e.name != f"{__name__}.{name}":
                raise  # the submodule exists but a dependency of it is missing: say so
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


__all__ = [
    "Config",
    "ConfigError",
    "DEFAULT_OUTAGES",
    "DubinsPath",
    "FILTERS",
    "LOOPS",
    "NAVIGATIONS",
    "NanoauvValueError",
    "NIS_SENSORS",
    "nis_criterion",
    "Run",
    "replay",
    "load_log",
    "StorageError",
    "TRAJECTORIES",
    "__version__",
    "aggregate_objective",
    "default_config",
    "dubins_path",
    "evaluate",
    "export_rosbag",
    "is_rosbag",
    "identify",
    "Identification",
    "monte_carlo",
    "objective",
    "outage_study",
    "OutageStudy",
    "paper_configs",
    "pareto",
    "ParetoResult",
    "profile_names",
    "profile_switches",
    "read_rosbag",
    "run_study",
    "run_pareto_study",
    "Study",
    "summarize_monte_carlo",
    "simulate",
    "trajectories",
]
