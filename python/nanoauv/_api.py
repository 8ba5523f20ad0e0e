"""The Python facade over the native core: simulate, evaluate, objective, planning helpers."""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
import pandas as pd

from . import _core
from ._objective import CRITERIA, aggregate_objective, nis_criterion
from .config import ConfigLike, as_config_json
from .names import DEFAULT_OUTAGES, FILTERS, LOOPS, NAVIGATIONS, NIS_SENSORS, TRAJECTORIES
from .tables import summary_units, with_units

__all__ = [
    "Run",
    "summary_units",
    "with_units",
    "simulate",
    "evaluate",
    "objective",
    "dubins_path",
    "trajectories",
    "TRAJECTORIES",
    "NAVIGATIONS",
    "FILTERS",
    "LOOPS",
    "DEFAULT_OUTAGES",
    "NIS_SENSORS",
    "CRITERIA",
    "nis_criterion",
]


def _choice(name: str, value: Any, allowed: Sequence[str]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, allowed))}; got {value!r}")
    return value


def _outages(outages: Iterable[Any] | None, name: str = "outages") -> list[tuple[float, float]]:
    """Outage windows as (start_s, duration_s) float pairs; the core checks their range."""
    if outages is None:
        return []
    out = []
    try:
        items = list(outages)
    except TypeError:
        raise ValueError(f"{name} must be a sequence of (start_s, duration_s) pairs") from None
    for i, o in enumerate(items):
        try:
            s, d = (float(x) for x in o)
        except (TypeError, ValueError):
            raise ValueError(f"{name}[{i}] must be a (start_s, duration_s) pair, got {o!r}") from None
        out.append((s, d))
    return out


def _params_matrix(params: Any, name: str = "params") -> np.ndarray:
    """Tuning vectors as a contiguous (m, 5) float array; the core checks their range."""
    try:
        a = np.asarray(params, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric, of shape (5,) or (m, 5)") from None
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 5 or a.shape[0] == 0:
        raise ValueError(f"{name} must have shape (5,) or (m, 5) with m >= 1, got {np.shape(params)}")
    return np.ascontiguousarray(a)


def _frame(table: tuple[np.ndarray, list[str]], name: str) -> pd.DataFrame:
    """One of simulate's tables as a DataFrame with ``attrs["units"]`` (the core's units)."""
    from .tables import TABLE_UNITS

    arr, cols = table
    return with_units(pd.DataFrame(np.asarray(arr), columns=list(cols)), TABLE_UNITS[name])


#: The tables of a :class:`Run`, in the core's order.
RUN_TABLES: Final = ("truth", "reference", "imu", "mag", "depth", "usbl", "control", "estimate", "covariance",
                      "nis", "nees")


@dataclass(frozen=True)
class Run:
    """The result of :func:`simulate`: the recorded time series as DataFrames and a summary.

    Every table has the time ``t`` (s) first and one row per recorded sample (every
    ``sim.log_every``-th step, or per measurement for the sensor tables). NED frame (north, east,
    down), body frame x forward, y starboard, z down; SI units, angles in rad.

    Attributes
    ----------
    truth : pandas.DataFrame
        The true state: ``n``, ``e``, ``d`` position (m); ``phi``, ``theta``, ``psi`` roll,
        pitch, yaw (rad); ``u``, ``v``, ``w`` body velocity (m/s); ``p``, ``q``, ``r`` body rate
        (rad/s); ``current_n``, ``current_e``, ``current_d`` water current (m/s).
    estimate : pandas.DataFrame
        The navigation solution, the first ten columns of ``truth`` (the truth itself for
        ``navigation="truth"``).
    covariance : pandas.DataFrame
        The filter's standard deviation of each estimated state: ``std_n``, ``std_e``, ``std_d``
        (m), ``std_phi``, ``std_theta``, ``std_psi`` (rad), ``std_u``, ``std_v``, ``std_w`` (m/s),
        ``std_p``, ``std_q``, ``std_r`` (rad/s; NaN where the filter does not estimate a state).
    reference : pandas.DataFrame
        The closest point of the planned path to the true position: ``n``, ``e``, ``d`` (m) and the
        path heading ``psi`` (rad).
    imu : pandas.DataFrame
        IMU samples: specific force ``fx``, ``fy``, ``fz`` (m/s^2), angular rate ``wx``, ``wy``,
        ``wz`` (rad/s), body frame.
    mag : pandas.DataFrame
        Magnetometer samples ``mx``, ``my``, ``mz`` (T), body frame.
    depth : pandas.DataFrame
        Pressure-sensor samples ``pressure`` (Pa, absolute).
    usbl : pandas.DataFrame
        The USBL position fixes that arrived: ``n``, ``e``, ``d`` (m).
    control : pandas.DataFrame
        Actuator commands ``thrust_port``, ``thrust_starboard``, ``thrust_vertical`` (N),
        ``buoyancy`` (N), ``mass_x`` (m), and the guidance references ``u_d`` (m/s), ``theta_d``,
        ``psi_d`` (rad), ``cross_track``, ``vertical_error`` (m); what the actuators apply: the
        generalised force ``tau_X``, ``tau_Y``, ``tau_Z`` (N), ``tau_K``, ``tau_M``, ``tau_N``
        (N m), body frame, and the trim ``trim_buoyancy`` (N), ``trim_mass_x`` (m).
    nis : pandas.DataFrame
        The normalised innovation squared of every measurement update, one row per step with an
        update, a column per sensor of :data:`NIS_SENSORS` (``mag``, ``depth``, ``usbl``,
        ``ahrs``, ``model``; NaN where that sensor had none). Chi-square with the sensor's
        measurement dimension for a consistent filter.
    nees : pandas.DataFrame
        The normalised estimation error squared against the truth at 1 Hz: ``nees`` over the
        error-state coordinates with a truth (``dim`` of them) and per block ``pos``, ``vel``,
        ``att`` (3 each).
    summary : dict
        The run's metrics (:func:`summary_units` gives each unit): ``rms_position_error_m``,
        ``rms_euler_error_deg``, ``max_rms_euler_angle_error_deg``, ``max_tracking_error_m``,
        ``rms_tracking_error_m``, ``final_distance_m``, ``goal_reached``, ``crashed``,
        ``crash_reason`` (None or e.g. ``"estimate_diverged"``), ``sim_time_s``,
        ``nominal_duration_s``; the consistency means ``anees`` (over ``nees_dim`` coordinates),
        ``anees_pos``, ``anees_vel``, ``anees_att`` and ``anis_<sensor>`` (NaN where undefined).
    settings : dict
        What was run: ``trajectory``, ``navigation``, ``loop``, ``seed``, ``params``, ``outages``.
    """

    truth: pd.DataFrame
    reference: pd.DataFrame
    imu: pd.DataFrame
    mag: pd.DataFrame
    depth: pd.DataFrame
    usbl: pd.DataFrame
    control: pd.DataFrame
    estimate: pd.DataFrame
    covariance: pd.DataFrame
    nis: pd.DataFrame
    nees: pd.DataFrame
    summary: dict[str, Any]
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def errors(self) -> pd.DataFrame:
        """The estimation error ``estimate - truth`` at the estimate's times: ``n``, ``e``, ``d``
        (m), ``phi``, ``theta``, ``psi`` (rad, wrapped to [-pi, pi)), ``u``, ``v``, ``w`` (m/s).
        Each estimate row is matched to the truth row nearest in time (within half the median
        estimate interval; rows without one are dropped); empty without a truth (a replay
        without a reference)."""
        cols = list(self.estimate.columns)
        if len(self.truth) == 0 or len(self.estimate) == 0:
            return with_units(pd.DataFrame(columns=cols, dtype=float), dict(self.estimate.attrs.get("units", {})))
        est = self.estimate.sort_values("t")
        dt = np.diff(est["t"].to_numpy())
        tol = 0.5 * float(np.median(dt)) if len(dt) else 0.0
        truth = self.truth[cols].sort_values("t").rename(columns={c: c + "_true" for c in cols if c != "t"})
        m = pd.merge_asof(est, truth, on="t", direction="nearest", tolerance=tol).dropna(subset=["n_true"])
        out = pd.DataFrame({"t": m["t"].to_numpy()})
        for c in cols[1:]:
            d = m[c].to_numpy() - m[c + "_true"].to_numpy()
            out[c] = (d + math.pi) % (2 * math.pi) - math.pi if c in ("phi", "theta", "psi") else d
        return with_units(out.reset_index(drop=True), dict(self.estimate.attrs.get("units", {})))

    def save(self, directory: str | os.PathLike[str], *, format: str = "csv", every: int = 1) -> list[str]:
        """Write every table and ``summary.json`` (summary and settings) into ``directory``
        (created if missing); returns the paths written.

        Each table is one file, ``truth.csv`` etc. (or ``.parquet``), with the unit in each column
        header (``n [m]``) and floats to nine significant digits; ``every`` keeps every N-th row of
        each table (rows 0, N, 2N, ...). See :mod:`nanoauv.tables`, whose
        :func:`~nanoauv.tables.read_table` reads a file back.
        """
        import json

        from .storage import jsonable
        from .tables import check_every, check_format, write_table

        format = check_format(format)
        every = check_every(every)
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        written = [str(write_table(getattr(self, name), out / f"{name}.{format}", format=format, every=every))
                   for name in RUN_TABLES]
        summary = out / "summary.json"
        summary.write_text(json.dumps(jsonable({"summary": self.summary, "settings": self.settings,
                                                "log_every": every}), indent=2))
        return [*written, str(summary)]

    def __repr__(self) -> str:
        s = self.summary
        return (
            f"Run({self.settings.get('trajectory')!r}, navigation={self.settings.get('navigation')!r}, "
            f"goal_reached={s['goal_reached']}, max_tracking_error_m={s['max_tracking_error_m']:.3f}, "
            f"crashed={s['crashed']}, sim_time_s={s['sim_time_s']:.1f})"
        )


def simulate(
    trajectory: Any = "lawnmower",
    *,
    navigation: str = "truth",
    loop: str = "closed",
    seed: int = 0,
    outages: Iterable[Any] | None = DEFAULT_OUTAGES,
    noise: bool = True,
    current: bool = True,
    mismatch: bool = True,
    duration_s: float | None = None,
    config: ConfigLike = None,
    params: Any = None,
) -> Run:
    """Simulate one mission of the nanoAUV.

    Parameters
    ----------
    trajectory : str or array_like, default "lawnmower"
        A built-in mission (``"spiral"``, ``"zigzag"``, ``"lawnmower"``, see :data:`TRAJECTORIES`),
        a ``(k, 3)`` array of NED waypoints (m) flown from the start point [0, 0, 10] m, or
        ``"static"`` (the vehicle held still at the start point; needs ``duration_s``).
    navigation : {"truth", "sins", "hmm", "mains"}, default "truth"
        What the guidance and the metrics use (:data:`NAVIGATIONS`, the core's names): the true
        state, the SINS-based UKF, the HMM-based UKF (with its Mahony AHRS) or the model-aided
        INS (the SINS UKF aided by the nominal hydrodynamic model's water-relative velocity).
    loop : {"closed", "open"}, default "closed"
        ``"closed"``: the controller steers on the estimate; ``"open"``: on the truth, while the
        filter runs alongside (the paper's open-loop tuning).
    seed : int, default 0
        Run seed in [0, 2**64): sensor noise, water current and model mismatch. The same seed
        gives bit-identical results.
    outages : sequence of (start_s, duration_s), default DEFAULT_OUTAGES
        Windows without USBL fixes, s (each number finite and >= 0); ``None`` or ``[]`` = none.
        The default is one 30 s outage at t = 120 s.
    noise : bool, default True
        False: ideal sensors (no noise, bias or quantisation; no random draws).
    current : bool, default True
        False: no water current.
    mismatch : bool, default True
        False: the truth model equals the filter's nominal model (no added-mass and damping
        mismatch, ``vehicle.mismatch_range``).
    duration_s : float, optional
        Simulated time, s (> 0). Default: until the goal is reached or the run times out
        (``sim.timeout_factor`` times the nominal duration). Required for ``"static"``.
    config : Config or dict, optional
        Parameter overrides (a :class:`nanoauv.Config` or a nested dict of the sections of
        ``nanoauv config --dump``); None = the paper profile.
    params : array_like of shape (5,), optional
        Tuning vector a1..a5 of the filter: log10 multipliers of its nominal noise covariances
        (``cov * 10**a_i``, each finite with ``|a_i| <= 10``). None = nominal (all 0).

    Returns
    -------
    Run
        The tables ``truth``, ``estimate``, ``covariance``, ``reference``, ``imu``, ``mag``,
        ``depth``, ``usbl``, ``control`` (DataFrames, time ``t`` in s first; see :class:`Run`
        for every column and unit), the ``summary`` dict and the ``settings``.

    Raises
    ------
    ValueError
        A name, seed, outage, duration or parameter outside its allowed values (the message
        names it); :class:`nanoauv.ConfigError` for a bad ``config`` key or value.

    Examples
    --------
    >>> run = simulate("zigzag", navigation="sins", seed=1, duration_s=20.0)
    >>> list(run.truth.columns[:4])
    ['t', 'n', 'e', 'd']
    >>> run.summary["crashed"]
    False
    """
    nav = _choice("navigation", navigation, NAVIGATIONS)
    lp = _choice("loop", loop, LOOPS)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0 or seed >= 2**64:
        raise ValueError(f"seed must be an integer in [0, 2**64), got {seed!r}")
    if duration_s is not None:
        duration_s = float(duration_s)
        if not math.isfinite(duration_s) or duration_s <= 0:
            raise ValueError(f"duration_s must be finite and > 0 s, got {duration_s}")
    p = None if params is None else [float(x) for x in _params_matrix(params)[0]]
    if params is not None and np.asarray(params, dtype=float).ndim != 1:
        raise ValueError("params must have shape (5,) for simulate()")
    kwargs: dict[str, Any] = dict(
        navigation=nav,
        loop_mode=lp,
        seed=int(seed),
        outages=_outages(outages),
        noise=bool(noise),
        current=bool(current),
        mismatch=bool(mismatch),
        duration_s=duration_s,
        config_json=as_config_json(config),
        params=p,
    )
    if isinstance(trajectory, str):
        if trajectory == "static":
            if duration_s is None:
                raise ValueError("duration_s is required for trajectory='static'")
            out = _core.simulate(static_position=_core.start_position(), **kwargs)
        else:
            _choice("trajectory", trajectory, TRAJECTORIES + ("static",))
            out = _core.simulate(trajectory=trajectory, **kwargs)
        tname = trajectory
    else:
        try:
            w = np.asarray(trajectory, dtype=float)
        except (TypeError, ValueError):
            raise ValueError("trajectory must be a name or a (k, 3) array of NED waypoints") from None
        if w.ndim != 2 or w.shape[1] != 3 or w.shape[0] < 1:
            raise ValueError(f"trajectory waypoints must have shape (k, 3) with k >= 1, got {w.shape}")
        if not np.all(np.isfinite(w)):
            raise ValueError("trajectory waypoints must be finite (no NaN or infinity)")
        out = _core.simulate(waypoints=np.ascontiguousarray(w), **kwargs)
        tname = "custom"
    tables = {k: _frame(out[k], k) for k in RUN_TABLES}
    return Run(
        **tables,
        summary=dict(out["summary"]),
        settings=dict(trajectory=tname, navigation=nav, loop=lp, seed=int(seed), params=p, outages=kwargs["outages"]),
    )


def _seed_list(seeds: Any) -> list[int]:
    if seeds is None:
        return [0]
    if isinstance(seeds, (int, np.integer)) and not isinstance(seeds, bool):
        seeds = [seeds]
    try:
        out = [int(s) for s in seeds]
    except (TypeError, ValueError):
        raise ValueError("seeds must be an integer or a sequence of integers >= 0") from None
    if not out or any(s < 0 for s in out):
        raise ValueError("seeds must be a non-empty sequence of integers >= 0")
    return out


def _trajectory_list(trajectories: Any) -> list[str]:
    if isinstance(trajectories, str):
        trajectories = [trajectories]
    out = list(trajectories)
    if not out:
        raise ValueError("trajectories must not be empty")
    for t in out:
        _choice("trajectories", t, TRAJECTORIES)
    return out


def _filter_list(filters: Any, name: str = "filters") -> list[str]:
    """Filter names (a name or a sequence of them; None = every filter), duplicates dropped, in the
    caller's order; each must be one of :data:`FILTERS`."""
    if filters is None:
        return list(FILTERS)
    if isinstance(filters, str):
        filters = [filters]
    try:
        items = list(filters)
    except TypeError:
        raise ValueError(f"{name} must be a sequence of filter names ({', '.join(FILTERS)})") from None
    out: list[str] = []
    for f in items:
        if _choice(name, f, FILTERS) not in out:
            out.append(f)
    if not out:
        raise ValueError(f"{name} must name at least one of {', '.join(map(repr, FILTERS))}")
    return out


def evaluate(
    params: Any,
    *,
    filter: str,
    loop: str,
    trajectories: Iterable[str] = TRAJECTORIES,
    seeds: Any = None,
    outages: Iterable[Any] | None = DEFAULT_OUTAGES,
    threads: int | None = None,
    config: ConfigLike = None,
    noise: bool = True,
    current: bool = True,
    mismatch: bool = True,
    progress: bool = False,
    executor: Any = None,
) -> pd.DataFrame:
    """Run every tuning vector on every trajectory and seed; one row per run.

    Every (trajectory, seed) pair has its own independent random streams (noise, current,
    model mismatch), so the default ``seeds=None`` (seed 0) already gives each trajectory its own
    realisation: the paper's optimisation setup. Runs go in parallel over ``threads``; the result
    does not depend on the thread count, the order or the executor.

    Parameters
    ----------
    params : array_like of shape (5,) or (m, 5)
        Tuning vectors a1..a5 (log10 covariance multipliers, each finite with ``|a_i| <= 10``).
    filter : {"sins", "hmm", "mains"}
        The filter the vectors tune (:data:`FILTERS`, the core's names).
    loop : {"open", "closed"}
        ``"open"``: the controller steers on the truth (J = estimation error); ``"closed"``: on
        the estimate (J = tracking error).
    trajectories : sequence of str, default all of TRAJECTORIES
        The missions of each vector.
    seeds : int or sequence of int, optional
        Run seeds (>= 0); default: seed 0.
    outages : sequence of (start_s, duration_s), default DEFAULT_OUTAGES
        USBL outage windows of every run, s; ``None`` or ``[]`` = none.
    threads : int, optional
        Threads of the in-process pool (>= 1); default: all cores.
    config : Config or dict, optional
        Parameter overrides; None = the paper profile.
    noise, current, mismatch : bool, default True
        As in :func:`simulate`.
    progress : bool, default False
        Show a progress bar of the finished runs.
    executor : optional
        An object with ``run_jobs`` (:mod:`nanoauv.executors`, e.g. a Dask cluster); default:
        this process.

    Returns
    -------
    pandas.DataFrame
        One row per (vector, trajectory, seed), units in ``df.attrs["units"]``: ``param_index``
        (row of ``params``), ``trajectory``, ``seed``, ``a1`` … ``a5`` (log10 multipliers), then
        the core's per-run summary columns (:func:`summary_units`): ``rms_position_error_m`` (m),
        ``rms_euler_error_deg`` (deg), ``max_tracking_error_m``, ``rms_tracking_error_m``,
        ``final_distance_m`` (m), ``goal_reached``, ``crashed``, ``crash_reason``,
        ``sim_time_s``, ``nominal_duration_s`` (s), and for pooling RMS errors over runs
        ``samples`` (count), ``sum_sq_position_error`` (m^2), ``sum_sq_euler_error``,
        ``sum_sq_roll_error``, ``sum_sq_pitch_error``, ``sum_sq_yaw_error`` (deg^2), and
        ``max_rms_euler_angle_error_deg`` (deg).

    Raises
    ------
    ValueError
        A name, shape, seed, outage or parameter outside its allowed values (named in the
        message); :class:`nanoauv.ConfigError` for a bad ``config``.

    Examples
    --------
    >>> runs = evaluate([0, 0, 0, 0, 0], filter="sins", loop="open", trajectories=["zigzag"])
    >>> runs[["trajectory", "goal_reached"]].values.tolist()
    [['zigzag', True]]
    >>> runs.attrs["units"]["rms_position_error_m"]
    'm'
    """
    a = _params_matrix(params)
    flt = _choice("filter", filter, FILTERS)
    lp = _choice("loop", loop, LOOPS)
    trajs = _trajectory_list(trajectories)
    seed_list = _seed_list(seeds)
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1):
        raise ValueError(f"threads must be None or an integer >= 1, got {threads!r}")
    job_p, job_t, job_s = [], [], []
    for i in range(a.shape[0]):
        for t in trajs:
            for s in seed_list:
                job_p.append(i)
                job_t.append(t)
                job_s.append(s)
    out = _run_jobs(a, job_p, job_t, job_s, navigation=flt, loop_mode=lp, outages=_outages(outages),
                    config_json=as_config_json(config), threads=threads, noise=bool(noise),
                    current=bool(current), mismatch=bool(mismatch), progress=progress, executor=executor)
    df = pd.DataFrame({"param_index": job_p, "trajectory": job_t, "seed": job_s})
    for k in range(5):
        df[f"a{k + 1}"] = a[job_p, k]
    for col in _core.summary_columns():
        df[col] = out[col]
    return with_units(df)


def _run_jobs(a, job_p, job_t, job_s, *, progress: bool, executor: Any = None, **kw) -> dict[str, Any]:
    """Run the jobs in the core (one call; a tqdm bar follows the finished runs when ``progress``).

    ``executor``, when given, is an object with ``run_jobs(a, job_p, job_t, job_s, progress=..., **kw)``
    returning the same merged column dict (see :mod:`nanoauv.executors`); workers receive only
    plain data (arrays, lists, the config as JSON) and call the native core themselves.
    """
    n = len(job_p)
    if executor is not None:
        return executor.run_jobs(a, job_p, job_t, job_s, progress=progress, **kw)
    if not progress:
        return dict(_core.evaluate(a, job_p, job_t, job_s, **kw))
    from tqdm.auto import tqdm

    # One call: the core reports finished runs through the callback while the GIL is released.
    with tqdm(total=n, desc="evaluate", unit="run") as bar:
        out = _core.evaluate(a, job_p, job_t, job_s, progress=lambda done: bar.update(done - bar.n), **kw)
    return dict(out)


def objective(
    params: Any,
    *,
    filter: str,
    loop: str,
    trajectories: Iterable[str] = TRAJECTORIES,
    seeds: Any = None,
    outages: Iterable[Any] | None = DEFAULT_OUTAGES,
    threads: int | None = None,
    config: ConfigLike = None,
    progress: bool = False,
    executor: Any = None,
    criterion: str = "rms",
) -> pd.DataFrame:
    """The tuning objective (``eq:generalOptProb``): one row per parameter vector with J, g and crashed.

    :func:`evaluate` followed by :func:`aggregate_objective`, which says how the runs over the
    trajectories are combined (per the config's ``objective`` section).

    Parameters
    ----------
    params : array_like of shape (5,) or (m, 5)
        Tuning vectors a1..a5 (log10 covariance multipliers, ``|a_i| <= 10``).
    filter : {"sins", "hmm", "mains"}
        The filter the vectors tune (:data:`FILTERS`, the core's names).
    loop : {"open", "closed"}
        ``"open"``: J = RMS position-estimation error (m), constrained by g <= ``objective.g_max_deg``;
        ``"closed"``: J = tracking error (m).
    trajectories, seeds, outages, threads, config, progress, executor
        As in :func:`evaluate`.
    criterion : {"rms", "nis"}, default "rms"
        What J measures (:func:`aggregate_objective`): the paper's error against the truth, or
        the NIS consistency (no ground truth needed; :func:`nis_criterion`).

    Returns
    -------
    pandas.DataFrame
        The table of :func:`aggregate_objective`: ``J`` (m), ``g`` (deg), ``crashed``,
        ``crash_reason`` … per vector, units in ``df.attrs["units"]``.

    Raises
    ------
    ValueError
        As :func:`evaluate`.

    Examples
    --------
    >>> obj = objective([0, 0, 0, 0, 0], filter="sins", loop="open", trajectories=["zigzag"])
    >>> bool(obj["J"].iloc[0] > 0), obj.attrs["units"]["J"]
    (True, 'm')
    """
    _choice("criterion", criterion, CRITERIA)
    runs = evaluate(params, filter=filter, loop=loop, trajectories=trajectories, seeds=seeds, outages=outages,
                    threads=threads, config=config, progress=progress, executor=executor)
    return aggregate_objective(runs, loop=loop, config=config, criterion=criterion)


def dubins_path(start: Sequence[float], goal: Sequence[float], radius: float) -> _core.DubinsPath:
    """Shortest Dubins path between two horizontal poses.

    Parameters
    ----------
    start, goal : sequence of 3 float
        Poses ``(n, e, psi)``: north and east (m) and heading (rad), finite.
    radius : float
        Turning radius, m (> 0).

    Returns
    -------
    DubinsPath
        ``length`` (m), ``word`` (e.g. ``"LSR"``) and ``sample(step)``: a ``(k, 3)`` array of
        ``(n, e, psi)`` every ``step`` m.

    Raises
    ------
    ValueError
        A pose that is not three finite numbers, or a radius that is not > 0.

    Examples
    --------
    >>> p = dubins_path((0, 0, 0), (20, 0, 0), 5.0)
    >>> p.word, round(p.length, 6)
    ('LSL', 20.0)
    """
    def pose(name: str, p: Any) -> tuple[float, float, float]:
        try:
            v = tuple(float(x) for x in p)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a sequence (n, e, psi)") from None
        if len(v) != 3 or not all(math.isfinite(x) for x in v):
            raise ValueError(f"{name} must be three finite numbers (n, e, psi), got {p!r}")
        return v

    r = float(radius)
    if not math.isfinite(r) or r <= 0:
        raise ValueError(f"radius must be finite and > 0 m, got {radius!r}")
    return _core.dubins_path(pose("start", start), pose("goal", goal), r)


def trajectories() -> dict[str, np.ndarray]:
    """The built-in trajectories' waypoints.

    Returns
    -------
    dict
        Name (``"spiral"``, ``"zigzag"``, ``"lawnmower"``) → ``(k, 3)`` array of NED waypoints
        ``(n, e, d)``, m. Every mission starts at [0, 0, 10] m.

    Examples
    --------
    >>> sorted(trajectories())
    ['lawnmower', 'spiral', 'zigzag']
    """
    return dict(_core.trajectories())
