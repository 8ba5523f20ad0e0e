"""Stubs of the native module ``nanoauv._core`` (checked by ``mypy.stubtest``)."""

from typing import Any, Callable, Optional, TypedDict, final, type_check_only

import numpy as np
import numpy.typing as npt

_Table = tuple[npt.NDArray[np.float64], list[str]]
"""(Type checking only, like the TypedDicts below.) One recorded table: a (rows, columns) float64 array and its column names (SI units, radians)."""

@type_check_only
class RunSummary(TypedDict):
    """One run's summary (``simulate()["summary"]``): the per-run columns of ``summary_columns()``."""

    rms_position_error_m: float
    rms_euler_error_deg: float
    max_tracking_error_m: float
    rms_tracking_error_m: float
    final_distance_m: float
    goal_reached: bool
    crashed: bool
    crash_reason: Optional[str]
    sim_time_s: float
    nominal_duration_s: float
    max_rms_euler_angle_error_deg: float
    rms_roll_error_deg: float
    rms_pitch_error_deg: float
    rms_yaw_error_deg: float
    rms_velocity_error_m_s: float
    rms_accel_bias_error_m_s2: float
    rms_gyro_bias_error_deg_h: float
    rms_current_error_m_s: float
    anees: float
    anees_pos: float
    anees_vel: float
    anees_att: float
    nees_dim: int
    anis_mag: float
    anis_depth: float
    anis_usbl: float
    anis_ahrs: float
    anis_model: float

@type_check_only
class SimulateResult(TypedDict):
    """What ``simulate`` (and ``replay``) returns: the summary and the eleven recorded tables."""

    summary: RunSummary
    truth: _Table
    reference: _Table
    imu: _Table
    mag: _Table
    depth: _Table
    usbl: _Table
    control: _Table
    estimate: _Table
    covariance: _Table
    nis: _Table
    nees: _Table

@type_check_only
class EvaluateColumns(TypedDict):
    """What ``evaluate`` returns: one entry per job in every column of ``summary_columns()``."""

    rms_position_error_m: npt.NDArray[np.float64]
    rms_euler_error_deg: npt.NDArray[np.float64]
    max_tracking_error_m: npt.NDArray[np.float64]
    rms_tracking_error_m: npt.NDArray[np.float64]
    final_distance_m: npt.NDArray[np.float64]
    goal_reached: npt.NDArray[np.bool_]
    crashed: npt.NDArray[np.bool_]
    crash_reason: list[Optional[str]]
    sim_time_s: npt.NDArray[np.float64]
    nominal_duration_s: npt.NDArray[np.float64]
    samples: npt.NDArray[np.uint64]
    sum_sq_position_error: npt.NDArray[np.float64]
    sum_sq_euler_error: npt.NDArray[np.float64]
    sum_sq_roll_error: npt.NDArray[np.float64]
    sum_sq_pitch_error: npt.NDArray[np.float64]
    sum_sq_yaw_error: npt.NDArray[np.float64]
    max_rms_euler_angle_error_deg: npt.NDArray[np.float64]
    rms_roll_error_deg: npt.NDArray[np.float64]
    rms_pitch_error_deg: npt.NDArray[np.float64]
    rms_yaw_error_deg: npt.NDArray[np.float64]
    rms_velocity_error_m_s: npt.NDArray[np.float64]
    rms_accel_bias_error_m_s2: npt.NDArray[np.float64]
    rms_gyro_bias_error_deg_h: npt.NDArray[np.float64]
    rms_current_error_m_s: npt.NDArray[np.float64]
    sum_sq_velocity_error: npt.NDArray[np.float64]
    sum_sq_accel_bias_error: npt.NDArray[np.float64]
    sum_sq_gyro_bias_error: npt.NDArray[np.float64]
    samples_bias: npt.NDArray[np.uint64]
    sum_sq_current_error: npt.NDArray[np.float64]
    samples_current: npt.NDArray[np.uint64]
    anees: npt.NDArray[np.float64]
    anees_pos: npt.NDArray[np.float64]
    anees_vel: npt.NDArray[np.float64]
    anees_att: npt.NDArray[np.float64]
    nees_dim: npt.NDArray[np.uint64]
    anis_mag: npt.NDArray[np.float64]
    anis_depth: npt.NDArray[np.float64]
    anis_usbl: npt.NDArray[np.float64]
    anis_ahrs: npt.NDArray[np.float64]
    anis_model: npt.NDArray[np.float64]
    sum_nees: npt.NDArray[np.float64]
    count_nees: npt.NDArray[np.uint64]
    sum_nis_mag: npt.NDArray[np.float64]
    count_nis_mag: npt.NDArray[np.uint64]
    sum_nis_depth: npt.NDArray[np.float64]
    count_nis_depth: npt.NDArray[np.uint64]
    sum_nis_usbl: npt.NDArray[np.float64]
    count_nis_usbl: npt.NDArray[np.uint64]
    sum_nis_ahrs: npt.NDArray[np.float64]
    count_nis_ahrs: npt.NDArray[np.uint64]
    sum_nis_model: npt.NDArray[np.float64]
    count_nis_model: npt.NDArray[np.uint64]

@type_check_only
class KeyDoc(TypedDict):
    """One row of ``config_key_docs()``: a config table or key, its unit, meaning and valid values."""

    key: str
    unit: str
    meaning: str
    allowed: str
    table: bool

@type_check_only
class ProfileSwitch(TypedDict):
    """One row of ``profile_switches()``: a departure from the paper and its values (TOML text)."""

    key: str
    kind: str
    description: str
    in_extended: bool
    paper: str
    alternative: str
    extended: str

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
def profile_switches() -> list[ProfileSwitch]: ...
def profile_versions() -> dict[str, int]: ...
def core_version() -> str: ...
def table_units() -> dict[str, dict[str, str]]: ...
def default_outages() -> list[tuple[float, float]]: ...
def start_position() -> tuple[float, float, float]: ...
def trajectory_names() -> list[str]: ...
def navigation_names() -> list[str]: ...
def filter_names() -> list[str]: ...
def profile_additions() -> list[tuple[str, int, str]]: ...
def summary_columns() -> list[str]: ...
def summary_units() -> list[tuple[str, str]]: ...
def config_schema_json() -> str: ...
def config_key_docs() -> list[KeyDoc]: ...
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
) -> SimulateResult: ...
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
) -> EvaluateColumns: ...
def dubins_path(start: tuple[float, float, float], goal: tuple[float, float, float], radius: float) -> DubinsPath: ...
def replay(
    navigation: str,
    initial: list[float],
    imu: npt.NDArray[np.float64],
    mag: npt.NDArray[np.float64],
    depth: npt.NDArray[np.float64],
    usbl: npt.NDArray[np.float64],
    *,
    control: Optional[npt.NDArray[np.float64]] = None,
    reference: Optional[npt.NDArray[np.float64]] = None,
    params: Optional[list[float]] = None,
    config_json: Optional[str] = None,
) -> SimulateResult: ...
def replay_control_columns() -> list[str]: ...
def nis_sensors() -> list[tuple[str, int]]: ...
def nees_rate_hz() -> float: ...
