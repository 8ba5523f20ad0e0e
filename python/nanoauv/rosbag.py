"""ROS 2 bags in and out: :func:`export_rosbag` writes a :class:`nanoauv.Run` as a bag, :func:`read_rosbag`
reads a bag into the tables of a run (through the pure-Python ``rosbags`` library, imported only
when a bag is written or read).

Topics, message types and units (``topics={"imu": "/my/imu", ...}`` renames them)::

    key      default topic            message type                      values (SI)
    imu      /imu/data                sensor_msgs/msg/Imu               angular_velocity (rad/s),
                                                                         linear_acceleration = specific
                                                                         force (m/s^2), body FRD;
                                                                         orientation_covariance[0] = -1
    mag      /mag/data                sensor_msgs/msg/MagneticField     magnetic_field (T), body FRD
    depth    /depth/pressure          sensor_msgs/msg/FluidPressure     fluid_pressure (Pa, absolute)
    usbl     /usbl/fix                geometry_msgs/msg/PointStamped    vehicle position (m), NED
    control  /control/wrench          geometry_msgs/msg/WrenchStamped   force tau_X, tau_Y, tau_Z (N),
                                                                         torque tau_K, tau_M, tau_N (N m),
                                                                         body FRD
    trim     /control/trim            geometry_msgs/msg/Vector3Stamped  x = buoyancy change trim_buoyancy (N),
                                                                         y = movable-mass position trim_mass_x
                                                                         (m): the actuators' trim state (joined
                                                                         to the control table on reading)
    truth    /ground_truth/odometry   nav_msgs/msg/Odometry             pose: position (m, NED) and
                                                                         attitude q_b^n; twist: body
                                                                         u, v, w (m/s), p, q, r (rad/s)

Written frames: ``frame_id = "map_ned"`` for NED quantities, ``"base_link_frd"`` for the body
(x forward, y starboard, z down; the odometry's ``child_frame_id``). Header stamps (and the bag's
receive times) are ``t0_ns + round(t * 1e9)`` ns, ``t`` the table's time in s; covariances are
all zero ("unknown", REP-145), the IMU's orientation is the identity with
``orientation_covariance[0] = -1`` ("no orientation").

Reading, the frame of each message decides the conversion:

* NED quantities (``PointStamped``, the odometry pose: the header ``frame_id``): ``""`` or a name
  ending in ``_ned`` is NED; ``map``, ``odom``, ``world`` or a name ending in ``_enu`` is the
  REP-103 ENU frame, converted by (x, y, z) -> (y, x, -z);
* body quantities (``Imu``, ``MagneticField``, ``WrenchStamped``: the header ``frame_id``; the
  odometry twist and attitude: its ``child_frame_id``): ``""`` or ``_frd`` is FRD;
  ``base_link`` or ``_flu`` is REP-103 FLU, converted by (x, y, z) -> (x, -y, -z);
* the attitude: q_frd^ned = q_enu->ned ⊗ q_flu^enu ⊗ q_frd->flu (Hamilton product, scalar
  first; q_enu->ned is 180° about (1, 1, 0)/sqrt 2, q_frd->flu 180° about x); a converted
  quaternion is returned with ``qw >= 0``. A level vehicle heading north in NED heads +y (yaw
  90°) in ENU;
* any other frame (``imu_link``, ``camera_optical``, ...) is an error naming the topic, the row
  and the ``frame_id``; a leading ``/`` is ignored. The pressure's frame is not used.

Values in NED/FRD frames come back bit-exact (CDR stores float64); the times are
``sec + nanosec * 1e-9`` s as float64, the **absolute** stamps (``export_rosbag``'s default
``t0_ns = 0`` keeps a run's own time; for a bag recorded on a wall clock subtract e.g. the first
IMU stamp: float64 resolves about 0.24 µs at 1.7e9 s).

Checks on reading (a :class:`ValueError` naming the stream, the topic, the row and the allowed
range): every value finite; ``|linear_acceleration| <= 200`` m/s^2 and ``|angular_velocity| <= 50``
rad/s (an IMU in mg or deg/s), the median ``|linear_acceleration|`` of the stream in [4.9, 14.7]
m/s^2 (the specific force includes gravity: an IMU in g, or a gravity-compensated one, fails),
``|magnetic_field| <= 1e-3`` T (gauss or µT), ``fluid_pressure`` in [5e4, 1e8] Pa (bar, kPa or a
shallow gauge pressure), a unit attitude quaternion (within 1e-3); the header stamps of each
stream strictly increasing; every topic of the right message type.
"""

from __future__ import annotations

import functools
import heapq
import math
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["export_rosbag", "read_rosbag", "is_rosbag", "check_rosbag_output", "DEFAULT_TOPICS", "MESSAGE_TYPES",
           "STREAM_COLUMNS", "REFERENCE_COLUMNS", "NED_FRAME", "BODY_FRAME", "STORAGES", "GRAVITY_RANGE",
           "Q_NED_FROM_ENU", "Q_FLU_FROM_FRD"]

#: The default topic of each stream.
DEFAULT_TOPICS: Mapping[str, str] = {"imu": "/imu/data", "mag": "/mag/data", "depth": "/depth/pressure",
                                     "usbl": "/usbl/fix", "control": "/control/wrench",
                                     "trim": "/control/trim", "truth": "/ground_truth/odometry"}
#: The message type of each stream.
MESSAGE_TYPES: Mapping[str, str] = {"imu": "sensor_msgs/msg/Imu", "mag": "sensor_msgs/msg/MagneticField",
                                    "depth": "sensor_msgs/msg/FluidPressure", "usbl": "geometry_msgs/msg/PointStamped",
                                    "control": "geometry_msgs/msg/WrenchStamped",
                                    "trim": "geometry_msgs/msg/Vector3Stamped", "truth": "nav_msgs/msg/Odometry"}
#: The columns of each sensor table of :func:`read_rosbag` (those of :class:`nanoauv.Run`).
STREAM_COLUMNS: Mapping[str, tuple[str, ...]] = {
    "imu": ("t", "fx", "fy", "fz", "wx", "wy", "wz"), "mag": ("t", "mx", "my", "mz"), "depth": ("t", "pressure"),
    "usbl": ("t", "n", "e", "d"), "control": ("t", "tau_X", "tau_Y", "tau_Z", "tau_K", "tau_M", "tau_N"),
    "trim": ("t", "trim_buoyancy", "trim_mass_x")}
#: The columns of :func:`read_rosbag`'s reference table (those of ``Run.truth``).
REFERENCE_COLUMNS: tuple[str, ...] = ("t", "n", "e", "d", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r",
                                      "current_n", "current_e", "current_d", "qw", "qx", "qy", "qz")
#: The frame written for NED quantities, and for the body (FRD).
NED_FRAME, BODY_FRAME = "map_ned", "base_link_frd"
#: The storage formats of :func:`export_rosbag`.
STORAGES = ("sqlite3", "mcap")

_UNITS = {"t": "s", "fx": "m/s^2", "fy": "m/s^2", "fz": "m/s^2", "wx": "rad/s", "wy": "rad/s", "wz": "rad/s",
          "mx": "T", "my": "T", "mz": "T", "pressure": "Pa", "n": "m", "e": "m", "d": "m", "tau_X": "N",
          "tau_Y": "N", "tau_Z": "N", "tau_K": "N m", "tau_M": "N m", "tau_N": "N m", "phi": "rad", "theta": "rad",
          "psi": "rad", "u": "m/s", "v": "m/s", "w": "m/s", "p": "rad/s", "q": "rad/s", "r": "rad/s",
          "current_n": "m/s", "current_e": "m/s", "current_d": "m/s", "qw": "1", "qx": "1", "qy": "1", "qz": "1",
          "trim_buoyancy": "N", "trim_mass_x": "m"}
_TRUTH_BODY = ("n", "e", "d", "u", "v", "w", "p", "q", "r")
_QUAT = ("qw", "qx", "qy", "qz")
_EULER = ("phi", "theta", "psi")
#: The message fields behind each value of a stream (the order of the values read), for errors.
_FIELDS = {
    "imu": ("linear_acceleration.x", "linear_acceleration.y", "linear_acceleration.z", "angular_velocity.x",
            "angular_velocity.y", "angular_velocity.z"),
    "mag": ("magnetic_field.x", "magnetic_field.y", "magnetic_field.z"),
    "depth": ("fluid_pressure",),
    "usbl": ("point.x", "point.y", "point.z"),
    "control": ("wrench.force.x", "wrench.force.y", "wrench.force.z", "wrench.torque.x", "wrench.torque.y",
                "wrench.torque.z"),
    "trim": ("vector.x", "vector.y"),
    "truth": ("pose.pose.position.x", "pose.pose.position.y", "pose.pose.position.z", "pose.pose.orientation.w",
              "pose.pose.orientation.x", "pose.pose.orientation.y", "pose.pose.orientation.z",
              "twist.twist.linear.x", "twist.twist.linear.y", "twist.twist.linear.z", "twist.twist.angular.x",
              "twist.twist.angular.y", "twist.twist.angular.z"),
}
#: Which value triples are NED ("world") or body vectors, per stream: (first column, role).
_VECTORS = {"imu": ((0, "body"), (3, "body")), "mag": ((0, "body"),), "depth": (), "usbl": ((0, "world"),),
            "control": ((0, "body"), (3, "body")), "trim": (), "truth": ((0, "world"), (7, "body"), (10, "body"))}
#: Range checks that catch wrong units: (first column, last + 1, what, low, high, unit, hint).
_LIMITS = {
    "imu": ((0, 3, "|linear_acceleration| (specific force)", 0.0, 200.0, "m/s^2", "m/s^2, not mg or cm/s^2"),
            (3, 6, "|angular_velocity|", 0.0, 50.0, "rad/s", "rad/s, not deg/s")),
    "mag": ((0, 3, "|magnetic_field|", 0.0, 1e-3, "T", "tesla, not gauss, µT or nT"),),
    "depth": ((0, 1, "fluid_pressure", 5e4, 1e8, "Pa", "absolute pascal, not bar, kPa or a gauge pressure"),),
}
#: The allowed median |specific force| of an IMU stream, m/s^2 (0.5 g to 1.5 g).
GRAVITY_RANGE = (4.9, 14.7)
_MAX_SEC = 2**31  # builtin_interfaces/msg/Time.sec is an int32


@functools.lru_cache(maxsize=1)
def _typestore() -> Any:
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError as e:
        raise ImportError(f"ROS 2 bags need the rosbags package (pip install rosbags; Python >= 3.10): {e}") from e
    return get_typestore(Stores.ROS2_HUMBLE)


def is_rosbag(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` looks like a ROS 2 bag.

    Parameters
    ----------
    path : str or path-like
        A directory or a file.

    Returns
    -------
    bool
        True for a directory holding ``metadata.yaml`` or a ``.db3`` / ``.mcap`` file.

    Examples
    --------
    >>> is_rosbag("no-such-bag")
    False
    """
    p = Path(path)
    if p.is_dir():
        return (p / "metadata.yaml").is_file()
    return p.is_file() and p.suffix in (".db3", ".mcap")


def check_rosbag_output(path: str | os.PathLike[str], name: str = "rosbag") -> Path:
    """Check before any work that a bag can be written at ``path``.

    Parameters
    ----------
    path : str or path-like
        The bag directory to create: it must not exist (a bag is never overwritten), its nearest
        existing ancestor must be a writable directory.
    name : str, default "rosbag"
        What the error messages call the path (e.g. ``"--rosbag"``).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    FileExistsError
        ``path`` exists.
    ValueError
        ``path`` is empty, or an ancestor is a file or not writable.

    Examples
    --------
    >>> check_rosbag_output("new-bag").name
    'new-bag'
    """
    from .tables import check_output

    p = check_output(path, directory=True, name=name)
    if p.exists():
        raise FileExistsError(f"{name} {os.fspath(path)}: exists already; give a new directory (a bag is never "
                              "overwritten)")
    return p


def _topics(topics: Mapping[str, str | None] | None) -> tuple[dict[str, str], set[str]]:
    """The topic of each stream (None drops it) and the keys the caller named."""
    out: dict[str, str | None] = dict(DEFAULT_TOPICS)
    if topics is None:
        return dict(DEFAULT_TOPICS), set()
    if not isinstance(topics, Mapping):
        raise ValueError(f"topics must be a mapping of stream to topic name, got {type(topics).__name__}")
    for k, v in topics.items():
        if k not in DEFAULT_TOPICS:
            raise ValueError(f"topics: unknown stream {k!r}; allowed: {', '.join(DEFAULT_TOPICS)}")
        if v is not None and (not isinstance(v, str) or not v.strip()):
            raise ValueError(f"topics[{k!r}] must be a topic name (or None to skip the stream), got {v!r}")
        out[k] = v
    names = [v for v in out.values() if v is not None]
    if len(set(names)) != len(names):
        raise ValueError(f"topics: each stream needs its own topic, got {out}")
    return {k: v for k, v in out.items() if v is not None}, {k for k, v in topics.items() if v is not None}


def _table(run: Any, key: str) -> pd.DataFrame | None:
    df = run.get(key) if isinstance(run, Mapping) else getattr(run, key, None)
    if df is not None and not isinstance(df, pd.DataFrame):
        raise ValueError(f"run.{key} must be a pandas DataFrame, got {type(df).__name__}")
    return df


def _need(df: pd.DataFrame, key: str, cols: tuple[str, ...]) -> np.ndarray:
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise ValueError(f"run.{key} lacks the columns {', '.join(missing)} (has {', '.join(map(str, df.columns))})")
    return df[list(cols)].to_numpy(np.float64)


def _stamps(t: np.ndarray, t0_ns: int, key: str) -> np.ndarray:
    if not np.all(np.isfinite(t)):
        raise ValueError(f"run.{key}: the time t must be finite (row {int(np.argmin(np.isfinite(t)))})")
    ns = np.rint(t * 1e9).astype(np.int64) + np.int64(t0_ns)
    bad = np.flatnonzero((ns < 0) | (ns >= _MAX_SEC * 10**9))
    if bad.size:
        raise ValueError(f"run.{key} row {bad[0]}: stamp t0_ns + t = {ns[bad[0]]} ns is outside [0, 2**31) s")
    back = np.flatnonzero(np.diff(ns) <= 0)
    if back.size:
        raise ValueError(f"run.{key} row {back[0] + 1}: time {float(t[back[0] + 1])!r} s is not after the previous "
                         f"row's {float(t[back[0]])!r} s (to 1 ns); stamps must increase")
    return ns


def _quaternions(truth: pd.DataFrame) -> np.ndarray:
    """q_b^n (qw, qx, qy, qz) of every row: the table's own columns, else from the ZYX Euler angles."""
    if all(c in truth.columns for c in _QUAT):
        return truth[list(_QUAT)].to_numpy(np.float64)
    phi, theta, psi = _need(truth, "truth", _EULER).T / 2
    cr, sr, cp, sp, cy, sy = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    return np.column_stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def _builders(ts: Any) -> dict[str, Any]:
    """For each stream: (columns read from the run, row values -> message) with the typestore's classes."""
    T = ts.types
    time_, header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    vec, point, quat = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
    zero9, zero36 = np.zeros(9), np.zeros(36)
    no_orientation = np.array([-1.0] + [0.0] * 8)
    identity = quat(x=0.0, y=0.0, z=0.0, w=1.0)

    def hdr(ns: int, frame: str) -> Any:
        return header(stamp=time_(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=frame)

    def imu(ns: int, v: list[float]) -> Any:
        return T[MESSAGE_TYPES["imu"]](
            header=hdr(ns, BODY_FRAME), orientation=identity, orientation_covariance=no_orientation,
            angular_velocity=vec(x=v[3], y=v[4], z=v[5]), angular_velocity_covariance=zero9,
            linear_acceleration=vec(x=v[0], y=v[1], z=v[2]), linear_acceleration_covariance=zero9)

    def mag(ns: int, v: list[float]) -> Any:
        return T[MESSAGE_TYPES["mag"]](header=hdr(ns, BODY_FRAME), magnetic_field=vec(x=v[0], y=v[1], z=v[2]),
                                       magnetic_field_covariance=zero9)

    def depth(ns: int, v: list[float]) -> Any:
        return T[MESSAGE_TYPES["depth"]](header=hdr(ns, BODY_FRAME), fluid_pressure=v[0], variance=0.0)

    def usbl(ns: int, v: list[float]) -> Any:
        return T[MESSAGE_TYPES["usbl"]](header=hdr(ns, NED_FRAME), point=point(x=v[0], y=v[1], z=v[2]))

    def control(ns: int, v: list[float]) -> Any:
        wrench = T["geometry_msgs/msg/Wrench"](force=vec(x=v[0], y=v[1], z=v[2]), torque=vec(x=v[3], y=v[4], z=v[5]))
        return T[MESSAGE_TYPES["control"]](header=hdr(ns, BODY_FRAME), wrench=wrench)

    def trim(ns: int, v: list[float]) -> Any:  # x: buoyancy change (N), y: movable-mass position (m)
        return T[MESSAGE_TYPES["trim"]](header=hdr(ns, BODY_FRAME), vector=vec(x=v[0], y=v[1], z=0.0))

    def truth(ns: int, v: list[float]) -> Any:  # v: n e d u v w p q r qw qx qy qz
        pose = T["geometry_msgs/msg/Pose"](position=point(x=v[0], y=v[1], z=v[2]),
                                           orientation=quat(x=v[10], y=v[11], z=v[12], w=v[9]))
        twist = T["geometry_msgs/msg/Twist"](linear=vec(x=v[3], y=v[4], z=v[5]), angular=vec(x=v[6], y=v[7], z=v[8]))
        return T[MESSAGE_TYPES["truth"]](
            header=hdr(ns, NED_FRAME), child_frame_id=BODY_FRAME,
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=zero36),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=zero36))

    return {"imu": imu, "mag": mag, "depth": depth, "usbl": usbl, "control": control, "trim": trim, "truth": truth}


def _values(df: pd.DataFrame, key: str) -> np.ndarray | None:
    """The values a stream writes, one row per message (None: the table lacks the control columns)."""
    if key == "truth":
        return np.column_stack([_need(df, key, _TRUTH_BODY), _quaternions(df)])
    if key in ("control", "trim") and not all(c in df.columns for c in STREAM_COLUMNS[key][1:]):
        return None  # a Run without the generalised-force (trim) columns: no wrench (trim) topic
    return _need(df, key, STREAM_COLUMNS[key][1:])


def export_rosbag(run: Any, path: str | os.PathLike[str], *, topics: Mapping[str, str | None] | None = None,
                  t0_ns: int = 0, storage: str = "sqlite3") -> str:
    """Write a run's sensor samples, generalised forces and true state as a ROS 2 bag.

    One message per table row (see the module :mod:`nanoauv.rosbag` for the topics, message
    types, units and frames): ``/imu/data``, ``/mag/data``, ``/depth/pressure``, ``/usbl/fix``,
    ``/control/wrench`` (only when ``run.control`` has ``tau_X`` … ``tau_N``) and
    ``/ground_truth/odometry`` (the attitude from ``qw`` … ``qz`` when ``run.truth`` has them, else
    from ``phi``, ``theta``, ``psi``, ZYX). Messages are written in time order.

    Parameters
    ----------
    run : Run or mapping
        A :class:`nanoauv.Run`, or a mapping with some of the DataFrames ``imu``, ``mag``,
        ``depth``, ``usbl``, ``control``, ``truth`` (the columns of ``Run``'s tables; a missing
        table is not written).
    path : str or path-like
        The bag directory to create (it must not exist; its parents are created).
    topics : mapping, optional
        Topic names by stream key (``imu``, ``mag``, ``depth``, ``usbl``, ``control``,
        ``truth``), overriding :data:`DEFAULT_TOPICS`; a value of None skips that stream.
    t0_ns : int, default 0
        The stamp of t = 0, ns since the epoch (>= 0): stamps are ``t0_ns + round(t * 1e9)``.
    storage : {"sqlite3", "mcap"}, default "sqlite3"
        The storage plugin of the bag.

    Returns
    -------
    str
        The bag directory.

    Raises
    ------
    ValueError
        An unknown stream in ``topics``, a table without its columns, a time that is not finite or
        not increasing, a stamp outside [0, 2**31) s, a bad ``t0_ns`` or ``storage``.
    FileExistsError
        ``path`` exists already.
    ImportError
        The ``rosbags`` package is not installed.

    Examples
    --------
    >>> import nanoauv, tempfile, os
    >>> run = nanoauv.simulate("zigzag", navigation="sins", seed=1, duration_s=2.0)
    >>> bag = export_rosbag(run, os.path.join(tempfile.mkdtemp(), "bag"))
    >>> sensors, reference = read_rosbag(bag)
    >>> sorted(sensors), bool((sensors["imu"]["fx"] == run.imu["fx"]).all())
    (['control', 'depth', 'imu', 'mag', 'usbl'], True)
    """
    names, _ = _topics(topics)
    if isinstance(t0_ns, bool) or not isinstance(t0_ns, (int, np.integer)) or t0_ns < 0:
        raise ValueError(f"t0_ns must be an integer number of nanoseconds >= 0, got {t0_ns!r}")
    if storage not in STORAGES:
        raise ValueError(f"storage must be one of {', '.join(map(repr, STORAGES))}; got {storage!r}")
    out = check_rosbag_output(path, "path")
    streams = []
    for key, topic in names.items():
        df = _table(run, "control" if key == "trim" else key)
        if df is None:
            continue
        values = _values(df, key)
        if values is not None and len(df):
            streams.append((key, topic, _stamps(_need(df, key, ("t",))[:, 0], int(t0_ns), key), values))
    ts = _typestore()
    from rosbags.rosbag2 import StoragePlugin, Writer

    build = _builders(ts)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(out, version=8, storage_plugin=plugin) as writer:
        def messages(key: str, conn: Any, ns: np.ndarray, values: np.ndarray) -> Iterator[tuple[int, Any, Any]]:
            make, msgtype = build[key], MESSAGE_TYPES[key]
            for stamp, v in zip(ns.tolist(), values.tolist()):
                yield stamp, conn, ts.serialize_cdr(make(stamp, v), msgtype)

        gens = [messages(key, writer.add_connection(topic, MESSAGE_TYPES[key], typestore=ts), ns, values)
                for key, topic, ns, values in streams]
        for stamp, conn, data in heapq.merge(*gens, key=lambda m: m[0]):
            writer.write(conn, stamp, data)
    return str(out)


# --------------------------------------------------------------------------------------------
# reading

def _frame_kind(frame_id: str, role: str) -> bool | None:
    """True: a REP-103 frame to convert (ENU / FLU); False: NED / FRD; None: unknown."""
    f = frame_id[1:] if frame_id.startswith("/") else frame_id
    if role == "world":
        if f == "" or f.endswith("_ned"):
            return False
        if f in ("map", "odom", "world") or f.endswith("_enu"):
            return True
    else:
        if f == "" or f.endswith("_frd"):
            return False
        if f == "base_link" or f.endswith("_flu"):
            return True
    return None


def _convert_mask(frames: list[str], role: str, where: str, field: str) -> np.ndarray:
    kinds: dict[str, bool] = {}
    out = np.zeros(len(frames), dtype=bool)
    for i, f in enumerate(frames):
        k = kinds.get(f)
        if k is None:
            kind = _frame_kind(f, role)
            if kind is None:
                allowed = ("'' or a name ending in _ned (NED), or map, odom, world or _enu (ENU)" if role == "world"
                           else "'' or a name ending in _frd (FRD), or base_link or _flu (FLU)")
                raise ValueError(f"{where} row {i}: {field} {f!r} is not a known "
                                 f"{'NED/ENU' if role == 'world' else 'body FRD/FLU'} frame; allowed: {allowed}")
            kinds[f] = k = kind
        out[i] = k
    return out


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a ⊗ b of (..., 4) quaternions (w, x, y, z)."""
    a0, a1, a2, a3 = np.moveaxis(np.broadcast_to(a, np.broadcast_shapes(a.shape, b.shape)), -1, 0)
    b0, b1, b2, b3 = np.moveaxis(np.broadcast_to(b, np.broadcast_shapes(a.shape, b.shape)), -1, 0)
    return np.stack([a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
                     a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0], axis=-1)


_S = math.sqrt(0.5)
#: q_enu->ned (180° about (1, 1, 0)/sqrt 2) and q_frd->flu (180° about x), (w, x, y, z).
Q_NED_FROM_ENU = np.array([0.0, _S, _S, 0.0])
Q_FLU_FROM_FRD = np.array([0.0, 1.0, 0.0, 0.0])


def _to_ned_frd(key: str, values: np.ndarray, frames: list[tuple[str, ...]], where: str) -> np.ndarray:
    """Convert the REP-103 ENU / FLU rows of a stream to NED / FRD (the others untouched, bit-exact)."""
    out = values.copy()
    if not _VECTORS[key]:
        return out
    world = _convert_mask([f[0] for f in frames], "world", where, "frame_id") if key in ("usbl", "truth") else None
    body_frames = [f[-1] for f in frames]
    body = None if key == "usbl" else _convert_mask(body_frames, "body", where,
                                                    "child_frame_id" if key == "truth" else "frame_id")
    for c, role in _VECTORS[key]:
        mask = world if role == "world" else body
        if mask is None or not mask.any():
            continue
        x, y, z = values[mask, c], values[mask, c + 1], values[mask, c + 2]
        out[mask, c:c + 3] = np.column_stack([y, x, -z] if role == "world" else [x, -y, -z])
    if key == "truth":
        assert world is not None and body is not None
        conv = world | body
        if conv.any():
            q = values[conv, 3:7]
            q = np.where(world[conv, None], _qmul(Q_NED_FROM_ENU, q), q)
            q = np.where(body[conv, None], _qmul(q, Q_FLU_FROM_FRD), q)
            out[conv, 3:7] = q * np.where(q[:, :1] < 0, -1.0, 1.0)
    return out


def _check(key: str, values: np.ndarray, where: str) -> None:
    bad = ~np.isfinite(values)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise ValueError(f"{where} row {i}: {_FIELDS[key][j]} is {values[i, j]}; values must be finite")
    for a, b, what, lo, hi, unit, hint in _LIMITS.get(key, ()):
        v = np.linalg.norm(values[:, a:b], axis=1) if b - a > 1 else values[:, a]
        out = np.flatnonzero((v < lo) | (v > hi))
        if out.size:
            i = out[0]
            raise ValueError(f"{where} row {i}: {what} = {v[i]:.6g} {unit} is outside the allowed range "
                             f"[{lo:g}, {hi:g}] {unit} (wrong units? the stream must be in {hint})")
    if key == "imu":  # the specific force of a vehicle that is not in free fall is about g
        med = float(np.median(np.linalg.norm(values[:, 0:3], axis=1)))
        if not GRAVITY_RANGE[0] <= med <= GRAVITY_RANGE[1]:
            raise ValueError(f"{where}: the median |linear_acceleration| is {med:.4g} m/s^2, outside "
                             f"[{GRAVITY_RANGE[0]:g}, {GRAVITY_RANGE[1]:g}] m/s^2; it must be the specific force in "
                             "m/s^2 including gravity (about 9.81 m/s^2 at rest), not in g nor gravity-compensated")
    if key == "truth":
        norm = np.linalg.norm(values[:, 3:7], axis=1)
        out = np.flatnonzero(np.abs(norm - 1.0) > 1e-3)
        if out.size:
            raise ValueError(f"{where} row {out[0]}: pose.pose.orientation has norm {norm[out[0]]:.6g}; the "
                             "attitude quaternion must be a unit quaternion (within 1e-3)")


def _extract(key: str, m: Any) -> tuple[Any, tuple[str, ...], tuple[float, ...]]:
    """(stamp, frames, values in the order of _FIELDS) of one message."""
    h = m.header
    if key == "imu":
        a, w = m.linear_acceleration, m.angular_velocity
        return h.stamp, (h.frame_id,), (a.x, a.y, a.z, w.x, w.y, w.z)
    if key == "mag":
        b = m.magnetic_field
        return h.stamp, (h.frame_id,), (b.x, b.y, b.z)
    if key == "depth":
        return h.stamp, (h.frame_id,), (m.fluid_pressure,)
    if key == "usbl":
        p = m.point
        return h.stamp, (h.frame_id,), (p.x, p.y, p.z)
    if key == "control":
        f, t = m.wrench.force, m.wrench.torque
        return h.stamp, (h.frame_id,), (f.x, f.y, f.z, t.x, t.y, t.z)
    if key == "trim":
        return h.stamp, (h.frame_id,), (m.vector.x, m.vector.y)
    p, q = m.pose.pose.position, m.pose.pose.orientation
    lin, ang = m.twist.twist.linear, m.twist.twist.angular
    return h.stamp, (h.frame_id, m.child_frame_id), (p.x, p.y, p.z, q.w, q.x, q.y, q.z, lin.x, lin.y, lin.z,
                                                    ang.x, ang.y, ang.z)


def _stream_frame(key: str, rows: list[Any], where: str) -> pd.DataFrame:
    """The table of one stream from its (stamp, frames, values) rows: checked, converted to NED/FRD."""
    sec = np.array([r[0].sec for r in rows], dtype=np.int64)
    nsec = np.array([r[0].nanosec for r in rows], dtype=np.int64)
    ns = sec * 10**9 + nsec
    back = np.flatnonzero(np.diff(ns) <= 0)
    if back.size:
        i = back[0] + 1
        raise ValueError(f"{where} row {i}: header stamp {sec[i]}.{nsec[i]:09d} s is not after the previous row's "
                         f"{sec[i - 1]}.{nsec[i - 1]:09d} s; the stamps of a stream must increase strictly")
    t = sec.astype(np.float64) + nsec.astype(np.float64) * 1e-9
    values = np.array([r[2] for r in rows], dtype=np.float64)
    _check(key, values, where)
    values = _to_ned_frd(key, values, [r[1] for r in rows], where)
    if key != "truth":
        return _with_units(pd.DataFrame(np.column_stack([t, values]), columns=list(STREAM_COLUMNS[key])))
    q = values[:, 3:7]
    w, x, y, z = (q / np.linalg.norm(q, axis=1, keepdims=True)).T
    euler = np.column_stack([np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
                             np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0)),
                             np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))])
    nan = np.full((len(t), 3), np.nan)
    table = np.column_stack([t, values[:, 0:3], euler, values[:, 7:13], nan, q])
    return _with_units(pd.DataFrame(table, columns=list(REFERENCE_COLUMNS)))


def _with_units(df: pd.DataFrame) -> pd.DataFrame:
    df.attrs["units"] = {c: _UNITS[c] for c in df.columns}
    return df


def read_rosbag(path: str | os.PathLike[str], *, topics: Mapping[str, str | None] | None = None
                ) -> tuple[dict[str, pd.DataFrame], pd.DataFrame | None]:
    """Read a ROS 2 bag into the sensor tables of a run and a reference (true-state) table.

    The topics, message types, units and frames are those of :func:`export_rosbag` (see the
    module :mod:`nanoauv.rosbag`); REP-103 ENU / FLU frames are converted to NED / FRD, any other
    frame is an error. Other topics of the bag are ignored.

    Parameters
    ----------
    path : str or path-like
        A bag directory (with ``metadata.yaml``), or a single ``.db3`` or ``.mcap`` file.
    topics : mapping, optional
        Topic names by stream key (``imu``, ``mag``, ``depth``, ``usbl``, ``control``,
        ``truth``), overriding :data:`DEFAULT_TOPICS`; a value of None skips that stream. A
        topic named here must be in the bag; a default topic may be missing.

    Returns
    -------
    sensors : dict of str to pandas.DataFrame
        The streams the bag has (a missing or empty topic is absent): ``imu`` (``t``, ``fx``,
        ``fy``, ``fz`` in m/s^2, ``wx``, ``wy``, ``wz`` in rad/s, body FRD), ``mag`` (``t``,
        ``mx``, ``my``, ``mz`` in T), ``depth`` (``t``, ``pressure`` in Pa), ``usbl`` (``t``,
        ``n``, ``e``, ``d`` in m, NED), ``control`` (``t``, ``tau_X``, ``tau_Y``, ``tau_Z`` in N,
        ``tau_K``, ``tau_M``, ``tau_N`` in N m); units in ``df.attrs["units"]``. ``t`` is the
        absolute header stamp ``sec + nanosec * 1e-9`` in s (float64); subtract e.g. the first
        IMU stamp for a time from the start.
    reference : pandas.DataFrame or None
        From the odometry: the columns of ``Run.truth`` (``t``, ``n``, ``e``, ``d``, ``phi``,
        ``theta``, ``psi`` (ZYX, rad, from the quaternion), ``u``, ``v``, ``w``, ``p``, ``q``,
        ``r``, ``current_n``, ``current_e``, ``current_d`` (NaN: unknown), ``qw``, ``qx``, ``qy``,
        ``qz`` = q_b^n); None if the bag has no odometry.

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    ValueError
        ``path`` is not a bag; an unknown stream in ``topics`` or a named topic the bag lacks; a
        topic of the wrong message type or serialisation; an unknown frame; a value outside its
        range (wrong units), not finite, or stamps that do not increase (the message names the
        stream, topic and row).
    ImportError
        The ``rosbags`` package is not installed.

    Examples
    --------
    >>> import nanoauv, tempfile, os
    >>> run = nanoauv.simulate("zigzag", navigation="sins", seed=1, duration_s=2.0)
    >>> sensors, reference = read_rosbag(export_rosbag(run, os.path.join(tempfile.mkdtemp(), "bag")))
    >>> list(sensors["imu"].columns), bool((reference["n"] == run.truth["n"]).all())
    (['t', 'fx', 'fy', 'fz', 'wx', 'wy', 'wz'], True)
    """
    names, named = _topics(topics)
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"rosbag {os.fspath(path)}: no such file or directory")
    if not is_rosbag(p):
        raise ValueError(f"rosbag {os.fspath(path)}: not a ROS 2 bag (a directory with metadata.yaml, or a .db3 "
                         "or .mcap file)")
    ts = _typestore()
    from rosbags.rosbag2 import Reader

    by_topic = {v: k for k, v in names.items()}
    rows: dict[str, list[Any]] = {k: [] for k in names}
    with Reader(p) as reader:
        conns = {}
        for c in reader.connections:
            key = by_topic.get(c.topic)
            if key is None:
                continue
            if c.msgtype != MESSAGE_TYPES[key]:
                raise ValueError(f"rosbag topic {c.topic} has message type {c.msgtype}; the {key} stream needs "
                                 f"{MESSAGE_TYPES[key]}")
            fmt = getattr(c.ext, "serialization_format", "cdr")
            if fmt != "cdr":
                raise ValueError(f"rosbag topic {c.topic}: serialization format {fmt!r}; only 'cdr' is read")
            conns[c.id] = key
        present = {by_topic[c.topic] for c in reader.connections if c.topic in by_topic}
        missing = sorted(named - present)
        if missing:
            raise ValueError(f"rosbag {os.fspath(path)}: topic {names[missing[0]]} ({missing[0]}) is not in the bag; "
                             f"its topics: {', '.join(sorted({c.topic for c in reader.connections})) or 'none'}")
        for c, _, raw in reader.messages([c for c in reader.connections if c.id in conns]):
            key = conns[c.id]
            try:
                msg = ts.deserialize_cdr(raw, c.msgtype)
            except Exception as e:  # a truncated or foreign message
                raise ValueError(f"rosbag topic {c.topic} ({key}) row {len(rows[key])}: cannot decode the "
                                 f"{c.msgtype} message: {e}") from None
            rows[key].append(_extract(key, msg))
    tables = {k: _stream_frame(k, r, f"rosbag topic {names[k]} ({k})") for k, r in rows.items() if r}
    reference = tables.pop("truth", None)
    trim = tables.pop("trim", None)
    if trim is not None and "control" in tables:  # the trim joins the control rows (held from its latest)
        ctl = pd.merge_asof(tables["control"], trim, on="t", direction="backward")
        tables["control"] = _with_units(ctl)
    return tables, reference
