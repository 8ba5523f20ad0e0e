"""ROS 2 bags (nanoauv.rosbag): a run's round trip, bags written by rosbags itself with REP-103 ENU/FLU
frames, the checks that catch wrong frames, types, units and stamps, and ``simulate --rosbag``."""

import doctest
import json
import math
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

import nanoauv
from nanoauv import rosbag

pytest.importorskip("rosbags")
from rosbags.rosbag2 import Reader, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

TS = get_typestore(Stores.ROS2_HUMBLE)
T = TS.types


@pytest.fixture(scope="module")
def run():
    return nanoauv.simulate("lawnmower", navigation="sins", loop="open", seed=1, duration_s=20.0)


def _with_wrench_and_quaternion(run):
    """The run's tables plus the columns the lead adds to Run (tau_X..tau_N, qw..qz), made up here."""
    rng = np.random.default_rng(7)
    control = run.control.copy()
    for c in rosbag.STREAM_COLUMNS["control"][1:]:
        control[c] = rng.normal(0.0, 0.3, len(control))
    phi, theta, psi = run.truth[["phi", "theta", "psi"]].to_numpy().T
    q = Rotation.from_euler("ZYX", np.column_stack([psi, theta, phi])).as_quat()  # (x, y, z, w), q_b^n
    truth = run.truth.copy()
    truth["qw"], truth["qx"], truth["qy"], truth["qz"] = q[:, 3], q[:, 0], q[:, 1], q[:, 2]
    return {"imu": run.imu, "mag": run.mag, "depth": run.depth, "usbl": run.usbl, "control": control, "truth": truth}


def _same_times(a, b):
    assert np.max(np.abs(a.to_numpy() - b.to_numpy())) <= 1e-9


def test_round_trip_of_a_run_is_bit_exact(run, tmp_path):
    bag = rosbag.export_rosbag(run, tmp_path / "bag")
    assert rosbag.is_rosbag(bag) and not rosbag.is_rosbag(tmp_path)
    sensors, ref = rosbag.read_rosbag(bag)
    assert sorted(sensors) == ["control", "depth", "imu", "mag", "usbl"]
    cols = ["t", "tau_X", "tau_Y", "tau_Z", "tau_K", "tau_M", "tau_N", "trim_buoyancy", "trim_mass_x"]
    for key, df in sensors.items():
        table = run.control[cols] if key == "control" else getattr(run, key)
        assert list(df.columns) == list(table.columns) and len(df) == len(table) > 0, key
        assert df.dtypes.eq(np.float64).all()
        np.testing.assert_array_equal(df.iloc[:, 1:].to_numpy(), table.iloc[:, 1:].to_numpy(), err_msg=key)
        _same_times(df["t"], table["t"])
        assert df.attrs["units"]["t"] == "s"
    assert sensors["imu"].attrs["units"]["fx"] == "m/s^2" and sensors["mag"].attrs["units"]["mx"] == "T"
    assert list(ref.columns) == list(rosbag.REFERENCE_COLUMNS)
    for c in ("n", "e", "d", "u", "v", "w", "p", "q", "r", "qw", "qx", "qy", "qz"):  # the quaternion exactly
        np.testing.assert_array_equal(ref[c].to_numpy(), run.truth[c].to_numpy(), err_msg=c)
    for c in ("phi", "theta", "psi"):  # through the quaternion: to rounding, modulo 2 pi
        err = np.angle(np.exp(1j * (ref[c].to_numpy() - run.truth[c].to_numpy())))
        assert np.max(np.abs(err)) < 1e-12, c
    assert ref[["current_n", "current_e", "current_d"]].isna().all().all()
    np.testing.assert_allclose(np.linalg.norm(ref[["qw", "qx", "qy", "qz"]].to_numpy(), axis=1), 1.0, atol=1e-15)


def test_what_is_written_frames_types_stamps_and_no_orientation(run, tmp_path):
    t0 = 1_700_000_000_123_456_789
    tables = _with_wrench_and_quaternion(run)
    bag = rosbag.export_rosbag(tables, tmp_path / "bag", t0_ns=t0, storage="mcap")
    with Reader(bag) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types == {rosbag.DEFAULT_TOPICS[k]: rosbag.MESSAGE_TYPES[k] for k in rosbag.DEFAULT_TOPICS}
        seen = {}
        last = -1
        for conn, stamp, raw in reader.messages():
            assert stamp >= last  # written in time order
            last = stamp
            m = TS.deserialize_cdr(raw, conn.msgtype)
            assert stamp == m.header.stamp.sec * 10**9 + m.header.stamp.nanosec  # bag time = header stamp
            seen.setdefault(conn.topic, m)
    imu = seen["/imu/data"]
    assert imu.header.frame_id == "base_link_frd" and imu.orientation_covariance[0] == -1.0
    assert imu.header.stamp.sec * 10**9 + imu.header.stamp.nanosec == t0 + round(run.imu["t"].iloc[0] * 1e9)
    assert imu.linear_acceleration.z == run.imu["fz"].iloc[0] and imu.angular_velocity.x == run.imu["wx"].iloc[0]
    assert seen["/usbl/fix"].header.frame_id == "map_ned" and seen["/usbl/fix"].point.z == run.usbl["d"].iloc[0]
    odo = seen["/ground_truth/odometry"]
    assert (odo.header.frame_id, odo.child_frame_id) == ("map_ned", "base_link_frd")
    assert odo.pose.pose.orientation.w == tables["truth"]["qw"].iloc[0]
    assert seen["/control/wrench"].wrench.torque.z == tables["control"]["tau_N"].iloc[0]
    assert seen["/depth/pressure"].fluid_pressure == run.depth["pressure"].iloc[0]
    # read back: the quaternion and the wrench bit-exact, the absolute stamps kept
    sensors, ref = rosbag.read_rosbag(bag)
    assert sorted(sensors) == ["control", "depth", "imu", "mag", "usbl"]
    np.testing.assert_array_equal(sensors["control"].iloc[:, 1:7].to_numpy(),
                                  tables["control"][list(rosbag.STREAM_COLUMNS["control"][1:])].to_numpy())
    # the trim state (/control/trim) joins the control rows
    np.testing.assert_array_equal(sensors["control"][["trim_buoyancy", "trim_mass_x"]].to_numpy(),
                                  tables["control"][["trim_buoyancy", "trim_mass_x"]].to_numpy())
    np.testing.assert_array_equal(ref[["qw", "qx", "qy", "qz"]].to_numpy(),
                                  tables["truth"][["qw", "qx", "qy", "qz"]].to_numpy())
    rel = sensors["imu"]["t"] - sensors["imu"]["t"].iloc[0]
    assert sensors["imu"]["t"].iloc[0] == pytest.approx(t0 * 1e-9, abs=1e-6)
    assert np.max(np.abs(rel.to_numpy() - run.imu["t"].to_numpy())) < 1e-6  # float64 at 1.7e9 s: 0.24 µs


def test_renamed_topics_skipped_streams_and_a_single_db3_file(run, tmp_path):
    topics = {"imu": "/auv/imu", "truth": None}
    bag = rosbag.export_rosbag(run, tmp_path / "bag", topics=topics)
    with Reader(bag) as reader:
        assert sorted(c.topic for c in reader.connections) == ["/auv/imu", "/control/trim", "/control/wrench",
                                                               "/depth/pressure", "/mag/data", "/usbl/fix"]
    sensors, ref = rosbag.read_rosbag(bag)  # the default IMU topic is missing: no imu, no error
    assert ref is None and "imu" not in sensors and "mag" in sensors
    db3 = next(p for p in os.listdir(bag) if p.endswith(".db3"))
    assert rosbag.is_rosbag(os.path.join(bag, db3))
    sensors, ref = rosbag.read_rosbag(os.path.join(bag, db3), topics={"imu": "/auv/imu"})
    np.testing.assert_array_equal(sensors["imu"]["wz"].to_numpy(), run.imu["wz"].to_numpy())
    with pytest.raises(ValueError, match=r"topic /nope/imu \(imu\) is not in the bag; its topics: /auv/imu"):
        rosbag.read_rosbag(bag, topics={"imu": "/nope/imu"})
    with pytest.raises(ValueError, match="topics: unknown stream 'gps'; allowed: imu, mag, depth"):
        rosbag.read_rosbag(bag, topics={"gps": "/gps"})
    with pytest.raises(ValueError, match="topics: unknown stream 'dvl'"):
        rosbag.export_rosbag(run, tmp_path / "other", topics={"dvl": "/dvl"})
    with pytest.raises(FileExistsError, match="exists already"):
        rosbag.export_rosbag(run, bag)
    with pytest.raises(ValueError, match="not a ROS 2 bag"):
        rosbag.read_rosbag(tmp_path)
    with pytest.raises(FileNotFoundError):
        rosbag.read_rosbag(tmp_path / "missing")


# --- bags written with rosbags directly ---------------------------------------------------------

def _header(ns, frame):
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                                    frame_id=frame)


def _vec(v):
    return T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _imu(ns, frame, f, w):
    z9 = np.zeros(9)
    return T["sensor_msgs/msg/Imu"](
        header=_header(ns, frame), orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=np.array([-1.0] + [0.0] * 8), angular_velocity=_vec(w), angular_velocity_covariance=z9,
        linear_acceleration=_vec(f), linear_acceleration_covariance=z9)


def _mag(ns, frame, b):
    return T["sensor_msgs/msg/MagneticField"](header=_header(ns, frame), magnetic_field=_vec(b),
                                              magnetic_field_covariance=np.zeros(9))


def _odometry(ns, frame, child, pos, q_xyzw, lin, ang):
    pose = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=float(pos[0]), y=float(pos[1]), z=float(pos[2])),
        orientation=T["geometry_msgs/msg/Quaternion"](x=float(q_xyzw[0]), y=float(q_xyzw[1]), z=float(q_xyzw[2]),
                                                      w=float(q_xyzw[3])))
    twist = T["geometry_msgs/msg/Twist"](linear=_vec(lin), angular=_vec(ang))
    return T["nav_msgs/msg/Odometry"](
        header=_header(ns, frame), child_frame_id=child,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))


def _write(path, topics):
    """A bag from {topic: (msgtype, [(bag time ns, message), ...])}, through rosbags only."""
    with Writer(path, version=9) as w:
        for topic, (msgtype, msgs) in topics.items():
            conn = w.add_connection(topic, msgtype, typestore=TS)
            for ns, m in msgs:
                w.write(conn, ns, TS.serialize_cdr(m, msgtype))
    return path


#: The fixed rotations, as matrices: v_ned = C_NED_ENU v_enu, v_flu = C_FLU_FRD v_frd.
C_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
C_FLU_FRD = np.diag([1.0, -1.0, -1.0])


def test_enu_flu_bag_is_converted_to_ned_frd(tmp_path):
    # attitudes in NED/FRD (ZYX roll, pitch, yaw): level heading north, level heading east, a general one
    euler_ned = [(0.0, 0.0, 0.0), (0.0, 0.0, math.pi / 2), (0.1, -0.2, 2.0)]
    r_ned = [Rotation.from_euler("ZYX", [y, p, r]) for r, p, y in euler_ned]
    # the same attitudes in REP-103: R_enu_flu = C_ENU_NED R_ned_frd C_FRD_FLU (C's are their own inverses)
    r_enu = [Rotation.from_matrix(C_NED_ENU @ r.as_matrix() @ C_FLU_FRD) for r in r_ned]
    # the first two, by hand: heading north = ENU yaw +90 deg, heading east = ENU yaw 0
    np.testing.assert_allclose(r_enu[0].as_euler("ZYX"), [math.pi / 2, 0, 0], atol=1e-15)
    np.testing.assert_allclose(r_enu[1].as_euler("ZYX"), [0, 0, 0], atol=1e-15)
    pos_enu, lin_flu, ang_flu = np.array([3.0, 5.0, -10.0]), np.array([0.5, 0.1, 0.05]), np.array([0.01, 0.02, 0.03])
    odo = [(k * 10**8, _odometry(k * 10**8, frame, "base_link", pos_enu + k, r.as_quat(), lin_flu, ang_flu))
           for k, (frame, r) in enumerate(zip(("map", "odom", "world_enu"), r_enu))]
    # a fourth row already in NED/FRD, mixed in: untouched
    q4 = Rotation.from_euler("ZYX", [-1.0, 0.3, 0.2]).as_quat()
    odo.append((3 * 10**8, _odometry(3 * 10**8, "map_ned", "base_link_frd", [1.5, -2.5, 7.0], q4, lin_flu, ang_flu)))
    f_flu, w_flu, b_flu = np.array([0.1, 0.2, 9.81]), np.array([0.01, -0.02, 0.03]), np.array([2e-5, 1e-5, -4e-5])
    bag = _write(tmp_path / "enu", {
        "/imu/data": ("sensor_msgs/msg/Imu", [(k * 10**7, _imu(k * 10**7, "base_link", f_flu + [0, 0, k], w_flu))
                                              for k in range(3)]),
        "/mag/data": ("sensor_msgs/msg/MagneticField", [(0, _mag(0, "/imu_flu", b_flu))]),
        "/usbl/fix": ("geometry_msgs/msg/PointStamped", [(5 * 10**8, T["geometry_msgs/msg/PointStamped"](
            header=_header(5 * 10**8, "map"), point=T["geometry_msgs/msg/Point"](x=3.0, y=5.0, z=-10.0)))]),
        "/control/wrench": ("geometry_msgs/msg/WrenchStamped", [(0, T["geometry_msgs/msg/WrenchStamped"](
            header=_header(0, "base_link"), wrench=T["geometry_msgs/msg/Wrench"](force=_vec([1.0, 2.0, 3.0]),
                                                                                 torque=_vec([0.4, 0.5, 0.6]))))]),
        "/ground_truth/odometry": ("nav_msgs/msg/Odometry", odo),
        "/unrelated": ("sensor_msgs/msg/Imu", [(0, _imu(0, "camera_optical", f_flu, w_flu))]),  # ignored
    })
    sensors, ref = rosbag.read_rosbag(bag)
    imu = sensors["imu"]
    np.testing.assert_array_equal(imu[["fx", "fy", "fz"]].iloc[1].to_numpy(), [0.1, -0.2, -(9.81 + 1.0)])
    np.testing.assert_array_equal(imu[["wx", "wy", "wz"]].iloc[0].to_numpy(), [0.01, 0.02, -0.03])
    np.testing.assert_array_equal(imu["t"].to_numpy(), [0.0, 0.01, 0.02])
    np.testing.assert_array_equal(sensors["mag"][["mx", "my", "mz"]].iloc[0].to_numpy(), [2e-5, -1e-5, 4e-5])
    np.testing.assert_array_equal(sensors["usbl"][["t", "n", "e", "d"]].iloc[0].to_numpy(), [0.5, 5.0, 3.0, 10.0])
    np.testing.assert_array_equal(sensors["control"].iloc[0, 1:].to_numpy(), [1.0, -2.0, -3.0, 0.4, -0.5, -0.6])
    # odometry: position ENU -> NED, twist FLU -> FRD, attitude back to the NED/FRD one
    for k in range(3):
        row = ref.iloc[k]
        np.testing.assert_array_equal(row[["n", "e", "d"]].to_numpy(float), [5.0 + k, 3.0 + k, 10.0 - k])
        np.testing.assert_array_equal(row[["u", "v", "w"]].to_numpy(float), [0.5, -0.1, -0.05])
        np.testing.assert_array_equal(row[["p", "q", "r"]].to_numpy(float), [0.01, -0.02, -0.03])
        np.testing.assert_allclose(row[["phi", "theta", "psi"]].to_numpy(float), euler_ned[k], atol=1e-14)
        q = row[["qw", "qx", "qy", "qz"]].to_numpy(float)
        assert q[0] >= 0
        np.testing.assert_allclose(Rotation.from_quat(np.roll(q, -1)).as_matrix(), r_ned[k].as_matrix(), atol=1e-15)
    np.testing.assert_allclose(ref.iloc[0][["qw", "qx", "qy", "qz"]].to_numpy(float), [1, 0, 0, 0], atol=1e-16)
    row = ref.iloc[3]  # NED/FRD frames: bit-exact, the quaternion as written
    np.testing.assert_array_equal(row[["n", "e", "d", "u", "v", "w"]].to_numpy(float), [1.5, -2.5, 7.0, 0.5, 0.1, 0.05])
    np.testing.assert_array_equal(row[["qw", "qx", "qy", "qz"]].to_numpy(float), np.roll(q4, 1))
    np.testing.assert_allclose(row[["phi", "theta", "psi"]].to_numpy(float), [0.2, 0.3, -1.0], atol=1e-14)


def test_quaternion_constants_are_the_frame_changes():
    def mat(q):
        return Rotation.from_quat(np.roll(q, -1)).as_matrix()

    np.testing.assert_allclose(mat(rosbag.Q_NED_FROM_ENU), C_NED_ENU, atol=1e-15)
    np.testing.assert_allclose(mat(rosbag.Q_FLU_FROM_FRD), C_FLU_FRD, atol=1e-15)


# --- errors ---------------------------------------------------------------------------------------

def _imu_stream(frames, stamps=None, scale=1.0):
    stamps = stamps if stamps is not None else [k * 10**7 for k in range(len(frames))]
    return ("sensor_msgs/msg/Imu", [(k * 10**7, _imu(ns, f, [0.0, 0.0, -9.81 * scale], [0.0, 0.01, 0.0]))
                                    for k, (ns, f) in enumerate(zip(stamps, frames))])


@pytest.mark.parametrize("streams, needle", [
    ({"/imu/data": _imu_stream(["base_link_frd", "camera_optical"])},
     r"rosbag topic /imu/data \(imu\) row 1: frame_id 'camera_optical' is not a known body FRD/FLU frame"),
    ({"/usbl/fix": ("geometry_msgs/msg/PointStamped", [(0, T["geometry_msgs/msg/PointStamped"](
        header=_header(0, "base_link_frd"), point=T["geometry_msgs/msg/Point"](x=1.0, y=2.0, z=3.0)))])},
     r"/usbl/fix \(usbl\) row 0: frame_id 'base_link_frd' is not a known NED/ENU frame"),
    ({"/imu/data": ("sensor_msgs/msg/MagneticField", [(0, _mag(0, "base_link_frd", [2e-5, 0.0, 4e-5]))])},
     "rosbag topic /imu/data has message type sensor_msgs/msg/MagneticField; the imu stream needs "
     "sensor_msgs/msg/Imu"),
    ({"/imu/data": _imu_stream(["", "", "", ""], stamps=[0, 2 * 10**7, 10**7, 3 * 10**7])},
     r"/imu/data \(imu\) row 2: header stamp 0.010000000 s is not after the previous row's 0.020000000 s"),
    ({"/imu/data": _imu_stream(["", ""], stamps=[0, 0])}, r"row 1: header stamp 0.000000000 s is not after"),
    ({"/imu/data": _imu_stream(["", "", ""], scale=1 / 9.81)},  # in g
     r"/imu/data \(imu\): the median \|linear_acceleration\| is 1 m/s\^2, outside \[4.9, 14.7\]"),
    ({"/imu/data": _imu_stream(["", "", ""], scale=1000 / 9.81)},  # in mg
     r"row 0: \|linear_acceleration\| \(specific force\) = 1000 m/s\^2 is outside the allowed range \[0, 200\]"),
    ({"/mag/data": ("sensor_msgs/msg/MagneticField", [(0, _mag(0, "", [0.2, 0.0, 0.4]))])},  # in gauss
     r"/mag/data \(mag\) row 0: \|magnetic_field\| = 0.447214 T is outside the allowed range \[0, 0.001\] T"),
    ({"/mag/data": ("sensor_msgs/msg/MagneticField", [(0, _mag(0, "", [20.0, 0.0, math.nan]))])},
     r"/mag/data \(mag\) row 0: magnetic_field.z is nan; values must be finite"),
    ({"/ground_truth/odometry": ("nav_msgs/msg/Odometry", [(0, _odometry(0, "map_ned", "base_link_frd", [0, 0, 0],
                                                                         [0, 0, 0, 0.9], [0, 0, 0], [0, 0, 0]))])},
     r"row 0: pose.pose.orientation has norm 0.9; the attitude quaternion must be a unit quaternion"),
    ({"/ground_truth/odometry": ("nav_msgs/msg/Odometry", [(0, _odometry(0, "map", "imu_link", [0, 0, 0],
                                                                         [0, 0, 0, 1], [0, 0, 0], [0, 0, 0]))])},
     r"/ground_truth/odometry \(truth\) row 0: child_frame_id 'imu_link' is not a known body FRD/FLU frame"),
])
def test_bad_bags_are_clear_errors(tmp_path, streams, needle):
    bag = _write(tmp_path / "bad", streams)
    with pytest.raises(ValueError, match=needle):
        rosbag.read_rosbag(bag)


@pytest.mark.parametrize("table, scale, needle", [
    ("mag", 1e4, r"\|magnetic_field\| = .* T is outside the allowed range \[0, 0.001\] T \(wrong units\? the "
                 r"stream must be in tesla, not gauss"),
    ("mag", 1e6, r"/mag/data \(mag\) row 0: \|magnetic_field\|"),
    ("depth", 1e-5, r"/depth/pressure \(depth\) row 0: fluid_pressure = 2.015 Pa is outside the allowed range "
                    r"\[50000, 1e\+08\] Pa"),  # in bar
    ("depth", 1e-3, r"fluid_pressure = 201.5 Pa"),  # in kPa
])
def test_a_run_in_wrong_units_fails_on_reading(run, tmp_path, table, scale, needle):
    tables = {"imu": run.imu, "mag": run.mag, "depth": run.depth}
    df = tables[table].copy()
    df.iloc[:, 1:] *= scale
    tables[table] = df
    bag = rosbag.export_rosbag(tables, tmp_path / "bag")
    with pytest.raises(ValueError, match=needle):
        rosbag.read_rosbag(bag)


def test_bad_export_arguments(run, tmp_path):
    with pytest.raises(ValueError, match="t0_ns must be an integer number of nanoseconds >= 0, got -1"):
        rosbag.export_rosbag(run, tmp_path / "a", t0_ns=-1)
    with pytest.raises(ValueError, match="storage must be one of 'sqlite3', 'mcap'; got 'bag'"):
        rosbag.export_rosbag(run, tmp_path / "a", storage="bag")
    with pytest.raises(ValueError, match=r"run.imu lacks the columns wz"):
        rosbag.export_rosbag({"imu": run.imu.drop(columns="wz")}, tmp_path / "a")
    imu = run.imu.copy()
    imu.loc[5, "t"] = imu.loc[4, "t"]
    with pytest.raises(ValueError, match=r"run.imu row 5: time 0.04\d* s is not after the previous row's 0.04\d* s"):
        rosbag.export_rosbag({"imu": imu}, tmp_path / "a")
    assert not (tmp_path / "a").exists()  # nothing written on a bad argument


def test_docstring_examples_run():
    result = doctest.testmod(rosbag)
    assert result.attempted >= 5 and result.failed == 0


# --- CLI --------------------------------------------------------------------------------------------

def _cli(*args):
    return subprocess.run([sys.executable, "-m", "nanoauv.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=120)


def test_cli_simulate_writes_a_readable_bag(tmp_path):
    bag = tmp_path / "sub" / "bag"
    r = _cli("simulate", "zigzag", "--navigation", "sins", "--seed", "4", "--duration", "5", "--rosbag", bag)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["written"] == [str(bag)]
    sensors, ref = nanoauv.read_rosbag(bag)
    run = nanoauv.simulate("zigzag", navigation="sins", seed=4, duration_s=5.0)
    for key in ("imu", "mag", "depth", "usbl"):
        np.testing.assert_array_equal(sensors[key].iloc[:, 1:].to_numpy(), getattr(run, key).iloc[:, 1:].to_numpy())
    np.testing.assert_array_equal(ref["n"].to_numpy(), run.truth["n"].to_numpy())
    assert isinstance(ref, pd.DataFrame) and len(ref) == len(run.truth)
    # an existing directory: refused before the simulation, one line
    r = _cli("simulate", "zigzag", "--duration", "5", "--rosbag", bag)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.strip() == f"nanoauv simulate: error: --rosbag {bag}: exists already; give a new directory " \
                               "(a bag is never overwritten)"
