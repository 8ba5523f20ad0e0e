"""Stubs of the native module ``nanoauv._core`` (checked by ``mypy.stubtest``)."""

from typing import Any, Callable, Optional, final

import numpy as np
import numpy.typing as npt

__version__: str

class NanoauvValueError(ValueError): ...
class ConfigError(NanoauvValueError): ...

@final
class DubinsPath:
    @property
    def length(self) -> float: ...
    @property
    def word(self) -> str: ...
    def sample(self, step: float) -> npt.NDArray[np.float64]: ...

def default_config_json() -> str: ...
def validate_config_json(config_json: str) -> str: ...
def profile_config_json(name: str) -> str: ...
def profile_names() -> list[str]: ...
def profile_switches() -> list[dict[str, Any]]: ...
def default_outages() -> list[tuple[float, float]]: ...
def start_position() -> tuple[float, float, float]: ...
def trajectory_names() -> list[str]: ...
def summary_columns() -> list[str]: ...
def check_params(params: list[float], name: str) -> None: ...
def check_outages(outages: list[tuple[float, float]], name: str) -> None: ...
def allan_deviation(
    samples: npt.NDArray[np.float64],
    dt: float,
    *,
    taus: Optional[list[float]],
    points_per_decade: int,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def trajectories() -> dict[str, npt.NDArray[np.float64]]: ...
def simulate(
    *,
    navigation: str,
    loop_mode: str,
    seed: int,
    outages: list[tuple[float, float]],
    noise: bool,
    current: bool,
    mismatch: bool,
    trajectory: Optional[str] = None,
    waypoints: Optional[npt.NDArray[np.float64]] = None,
    duration_s: Optional[float] = None,
    config_json: Optional[str] = None,
    params: Optional[list[float]] = None,
    static_position: Optional[tuple[float, float, float]] = None,
) -> dict[str, Any]: ...
def evaluate(
    params: npt.NDArray[np.float64],
    job_param: list[int],
    job_trajectory: list[str],
    job_seed: list[int],
    *,
    navigation: str,
    loop_mode: str,
    outages: list[tuple[float, float]],
    noise: bool,
    current: bool,
    mismatch: bool,
    config_json: Optional[str] = None,
    threads: Optional[int] = None,
    progress: Optional[Callable[[int], Any]] = None,
) -> dict[str, Any]: ...
def dubins_path(start: tuple[float, float, float], goal: tuple[float, float, float], radius: float) -> DubinsPath: ...
