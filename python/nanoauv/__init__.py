"""nanoauv: GNC simulation of a miniature AUV with automatically tuned unscented Kalman filters.

>>> import nanoauv
>>> run = nanoauv.simulate("lawnmower", seed=0)
>>> run.summary["goal_reached"]
True
"""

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
from ._core import ConfigError, DubinsPath, NanoauvValueError, __version__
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
