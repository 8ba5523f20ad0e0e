"""The names the package and its command line offer: the core's trajectories, navigation modes,
filters, NIS sensors and default outage; the sensors :func:`nanoauv.identify` knows; the default
objectives of a Pareto study.

The core's lists are owned by the core (``crates/nanoauv-core``) and read from the compiled module
once, at import. This module imports nothing else, so the command line builds its parser
(``nanoauv --help``) without loading numpy or pandas. :mod:`nanoauv._api`,
:mod:`nanoauv.identify_log` and :mod:`nanoauv.pareto_study` re-export these names; every filter
list of the package and the CLI comes from here.
"""

from __future__ import annotations

from . import _core

__all__ = ["TRAJECTORIES", "NAVIGATIONS", "FILTERS", "LOOPS", "NIS_SENSORS", "DEFAULT_OUTAGES", "INSTRUMENTS",
           "SENSORS", "DEFAULT_OBJECTIVES"]

#: The built-in trajectories (owned by the core).
TRAJECTORIES: tuple[str, ...] = tuple(_core.trajectory_names())
#: The navigation modes of :func:`nanoauv.simulate`: ``"truth"`` and every filter (owned by the core).
NAVIGATIONS: tuple[str, ...] = tuple(_core.navigation_names())
#: The filters that can be tuned, evaluated and compared: ``"sins"``, ``"hmm"``, ``"mains"``
#: (owned by the core).
FILTERS: tuple[str, ...] = tuple(_core.filter_names())
#: The two loops of the paper's study: the filter's estimate fed back to guidance and control
#: (``"closed"``) or the truth fed back (``"open"``).
LOOPS: tuple[str, ...] = ("closed", "open")
#: The measurement updates whose NIS is recorded and their measurement dimensions (owned by the core).
NIS_SENSORS: dict[str, int] = dict(_core.nis_sensors())
#: The paper's optimisation setup: one 30 s USBL outage (we place it at t = 120 s; owned by the core).
DEFAULT_OUTAGES: tuple[tuple[float, float], ...] = tuple((float(s), float(d)) for s, d in _core.default_outages())

#: The instruments of each sensor of :func:`nanoauv.identify`: name, log columns (x, y, z) and the
#: config table of their error model.
INSTRUMENTS: dict[str, tuple[tuple[str, tuple[str, str, str], tuple[str, str]], ...]] = {
    "imu": (("accel", ("fx", "fy", "fz"), ("imu", "accel")), ("gyro", ("wx", "wy", "wz"), ("imu", "gyro"))),
    "mag": (("mag", ("mx", "my", "mz"), ("magnetometer", "error")),),
}
#: The sensors :func:`nanoauv.identify` knows.
SENSORS: tuple[str, ...] = tuple(INSTRUMENTS)
#: The default objectives of a Pareto study (:func:`nanoauv.pareto`): open-loop RMS position
#: error (m) against closed-loop tracking error (m).
DEFAULT_OBJECTIVES: tuple[str, ...] = ("open:rms_position_error_m", "closed:max_tracking_error_m")
