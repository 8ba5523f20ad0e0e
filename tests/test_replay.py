"""nanoauv.replay: logged streams (DataFrames, table directories, ROS 2 bags) through a filter,
open loop. The round trips are bitwise: replaying the sensor tables of an open-loop simulate run
reproduces its estimate, covariance and NIS; a bag written by rosbags directly (ENU/FLU frames)
replays to the same estimate. No mocks: the real simulator, real bags, real study databases."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

import nanoauv
from nanoauv.cli import main

pytest.importorskip("rosbags")
from rosbags.rosbag2 import Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

TS = get_typestore(Stores.ROS2_HUMBLE)
T = TS.types
SENSORS = ("imu", "mag", "depth", "usbl", "control")


@pytest.fixture(scope="module", params=nanoauv.FILTERS)
def sim(request):
    flt = request.param
    return flt, nanoauv.simulate("lawnmower", navigation=flt, loop="open", seed=7, duration_s=60.0,
                                 outages=[(20.0, 15.0)])


def _same(a: pd.DataFrame, b: pd.DataFrame) -> bool:
    return list(a.columns) == list(b.columns) and np.array_equal(a.to_numpy(), b.to_numpy(), equal_nan=True)


def test_replaying_a_runs_tables_reproduces_it_bitwise(sim):
    flt, run = sim
    rep = nanoauv.replay({k: getattr(run, k) for k in SENSORS}, filter=flt, reference=run.truth)
    for table in ("estimate", "covariance", "nis"):
        assert _same(getattr(rep, table), getattr(run, table)), table
    for k in ("rms_position_error_m", "rms_euler_error_deg", "max_rms_euler_angle_error_deg",
              *(f"anis_{s}" for s in nanoauv.NIS_SENSORS)):
        a, b = rep.summary[k], run.summary[k]
        assert (math.isnan(a) and math.isnan(b)) or a == b, k
    # the per-block NEES agree too (the full NEES of a replay lacks the IMU-bias truth)
    for c in ("t", "pos", "vel", "att"):
        np.testing.assert_array_equal(rep.nees[c].to_numpy(), run.nees[c].to_numpy())
    # the error table: estimate - truth at every estimate row
    err = rep.errors
    assert len(err) == len(run.estimate)
    np.testing.assert_array_equal(err["n"].to_numpy(), (run.estimate["n"] - run.truth["n"]).to_numpy())
    assert err[["phi", "theta", "psi"]].abs().max().max() < math.pi


def test_replay_without_a_reference_has_no_metrics(sim):
    flt, run = sim
    rep = nanoauv.replay({k: getattr(run, k) for k in SENSORS}, filter=flt, initial=run.truth.iloc[0].to_dict())
    assert _same(rep.estimate, run.estimate)
    assert math.isnan(rep.summary["rms_position_error_m"]) and len(rep.nees) == 0 and len(rep.errors) == 0
    assert rep.summary["anis_usbl"] == run.summary["anis_usbl"]


def test_a_run_written_as_a_bag_replays_to_the_same_estimate(tmp_path, sim):
    flt, run = sim
    bag = nanoauv.export_rosbag(run, tmp_path / "run")
    rep = nanoauv.replay(bag, filter=flt)  # the bag's odometry is the reference
    cols = [c for c in run.estimate.columns if c != "t"]
    np.testing.assert_allclose(rep.estimate["t"].to_numpy(), run.estimate["t"].to_numpy(), rtol=0, atol=1e-9)
    # every input is in the bag exactly (the trim state in /control/trim)
    np.testing.assert_array_equal(rep.estimate[cols].to_numpy(), run.estimate[cols].to_numpy())
    assert rep.summary["rms_position_error_m"] == run.summary["rms_position_error_m"]
    # a table directory (Parquet keeps float64 exactly)
    run.save(tmp_path / "tables", format="parquet")
    rep2 = nanoauv.replay(tmp_path / "tables", filter=flt)
    assert _same(rep2.estimate, run.estimate)


def _header(ns: int, frame: str):
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                                    frame_id=frame)


def _vec(v):
    return T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))


def test_a_bag_written_by_rosbags_in_ros_frames_replays(tmp_path):
    """A bag as a ROS 2 driver would record it (REP-103: ENU map, FLU base_link), written with
    rosbags directly: the replay converts the frames and equals the replay of the NED/FRD tables."""
    run = nanoauv.simulate("zigzag", navigation="sins", loop="open", seed=3, duration_s=30.0)
    flu = np.array([1.0, -1.0, -1.0])  # FRD -> FLU
    ns = lambda t: int(round(t * 1e9))  # noqa: E731
    z9 = np.zeros(9)
    with Writer(tmp_path / "ros", version=9) as w:
        c = w.add_connection("/imu/data", "sensor_msgs/msg/Imu", typestore=TS)
        for r in run.imu.itertuples():
            m = T["sensor_msgs/msg/Imu"](
                header=_header(ns(r.t), "base_link"),
                orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                orientation_covariance=np.array([-1.0] + [0.0] * 8), angular_velocity_covariance=z9,
                linear_acceleration_covariance=z9, angular_velocity=_vec(flu * [r.wx, r.wy, r.wz]),
                linear_acceleration=_vec(flu * [r.fx, r.fy, r.fz]))
            w.write(c, ns(r.t), TS.serialize_cdr(m, "sensor_msgs/msg/Imu"))
        c = w.add_connection("/mag/data", "sensor_msgs/msg/MagneticField", typestore=TS)
        for r in run.mag.itertuples():
            m = T["sensor_msgs/msg/MagneticField"](header=_header(ns(r.t), "base_link"),
                                                   magnetic_field=_vec(flu * [r.mx, r.my, r.mz]),
                                                   magnetic_field_covariance=z9)
            w.write(c, ns(r.t), TS.serialize_cdr(m, "sensor_msgs/msg/MagneticField"))
        c = w.add_connection("/depth/pressure", "sensor_msgs/msg/FluidPressure", typestore=TS)
        for r in run.depth.itertuples():
            m = T["sensor_msgs/msg/FluidPressure"](header=_header(ns(r.t), ""), fluid_pressure=float(r.pressure),
                                                   variance=0.0)
            w.write(c, ns(r.t), TS.serialize_cdr(m, "sensor_msgs/msg/FluidPressure"))
        c = w.add_connection("/usbl/fix", "geometry_msgs/msg/PointStamped", typestore=TS)
        for r in run.usbl.itertuples():  # ENU: (e, n, -d)
            m = T["geometry_msgs/msg/PointStamped"](header=_header(ns(r.t), "map"),
                                                    point=T["geometry_msgs/msg/Point"](x=r.e, y=r.n, z=-r.d))
            w.write(c, ns(r.t), TS.serialize_cdr(m, "geometry_msgs/msg/PointStamped"))
    init = run.truth.iloc[0].to_dict()
    rep = nanoauv.replay(tmp_path / "ros", filter="sins", initial=init)
    ref = nanoauv.replay({k: getattr(run, k) for k in ("imu", "mag", "depth", "usbl")}, filter="sins", initial=init)
    cols = [c for c in ref.estimate.columns if c != "t"]
    np.testing.assert_array_equal(rep.estimate[cols].to_numpy(), ref.estimate[cols].to_numpy())
    assert _same(rep.nis.drop(columns="t"), ref.nis.drop(columns="t"))


def test_irregular_streams_and_gaps_are_replayed(sim):
    flt, run = sim
    imu = run.imu[(run.imu["t"] < 10.0) | (run.imu["t"] >= 10.5)]  # a 0.5 s IMU gap
    depth = run.depth.assign(t=run.depth["t"] + 0.0037)  # a pressure clock 3.7 ms late
    usbl = run.usbl.iloc[::2]  # every other fix lost
    rep = nanoauv.replay({"imu": imu, "mag": run.mag, "depth": depth, "usbl": usbl, "control": run.control},
                         filter=flt, reference=run.truth)
    assert not rep.summary["crashed"]
    assert len(rep.estimate) == len(run.estimate)  # the gap's epochs are bridged and recorded
    assert rep.nis["depth"].notna().sum() == len(depth) and rep.nis["usbl"].notna().sum() == len(usbl)
    assert rep.summary["rms_position_error_m"] < 3 * run.summary["rms_position_error_m"]


@pytest.mark.parametrize("change, needle", [
    (lambda s: s.pop("mag"), "missing stream 'mag'"),
    (lambda s: s.update(imu=s["imu"].drop(columns="wz")), "sensors['imu'] is missing column 'wz'"),
    (lambda s: s["imu"].iloc.__setitem__((5, 2), np.nan), "`sensors.imu row 5`: has a non-finite value"),
    (lambda s: s["depth"].iloc.__setitem__((3, 0), 0.0), "`sensors.depth row 3`: times must not decrease"),
    (lambda s: s.update(mag=s["mag"].assign(mx=s["mag"]["mx"] * 1e4)), "the field must be in tesla"),
    (lambda s: s.update(depth=s["depth"].assign(pressure=s["depth"]["pressure"] / 1e3)), "`sensors.depth row 0`: pressure"),
    (lambda s: s.update(gps=s["imu"]), "unknown stream 'gps'"),
])
def test_bad_logs_get_one_clear_error(change, needle):
    run = nanoauv.simulate("zigzag", navigation="sins", loop="open", seed=1, duration_s=5.0)
    streams = {k: getattr(run, k).copy() for k in ("imu", "mag", "depth", "usbl")}
    change(streams)
    with pytest.raises(ValueError, match=needle.replace("[", r"\[").replace("(", r"\(")):
        nanoauv.replay(streams, filter="sins", reference=run.truth)


def test_model_based_filters_need_the_control_stream_and_an_initial_state():
    run = nanoauv.simulate("zigzag", navigation="hmm", loop="open", seed=1, duration_s=5.0)
    streams = {k: getattr(run, k) for k in ("imu", "mag", "depth", "usbl")}
    with pytest.raises(ValueError, match="sensors.control.*'hmm' needs the control stream"):
        nanoauv.replay(streams, filter="hmm", reference=run.truth)
    with pytest.raises(ValueError, match="initial is required"):
        nanoauv.replay(streams, filter="sins")
    with pytest.raises(ValueError, match="filter must be one of"):
        nanoauv.replay(streams, filter="ekf", reference=run.truth)


def test_the_nis_criterion_and_tuning_on_a_log(tmp_path):
    assert nanoauv.nis_criterion({"mag": 3.0, "usbl": 30.0}, {"mag": 1, "usbl": 10}) == 0.0
    assert math.isclose(nanoauv.nis_criterion({"depth": math.e}, {"depth": 1}), 1.0)
    assert math.isnan(nanoauv.nis_criterion({}, {}))
    run = nanoauv.simulate("zigzag", navigation="sins", loop="open", seed=2, duration_s=60.0)
    run.save(tmp_path / "log", format="parquet")
    s = nanoauv.run_study(optimizer="random", filter="sins", loop="open", budget=3, db=tmp_path / "s.db",
                          log=tmp_path / "log", criterion="nis", progress=False)
    assert s.settings["criterion"] == "nis" and len(s.settings["log"]["sha256"]) == 64 and s.g_max is None
    h = s.history
    assert len(h) == 3 and (h["J"] >= 0).all()
    # J is the criterion of the replay's ANIS
    rep = nanoauv.replay(tmp_path / "log", filter="sins", params=h[[f"a{k}" for k in range(1, 6)]].iloc[0])
    anis = {k: rep.summary[f"anis_{k}"] for k in nanoauv.NIS_SENSORS if not math.isnan(rep.summary[f"anis_{k}"])}
    assert math.isclose(h["J"].iloc[0], nanoauv.nis_criterion(anis, dict.fromkeys(anis, 1)), rel_tol=1e-12)
    # the same study name on another log is refused
    run2 = nanoauv.simulate("zigzag", navigation="sins", loop="open", seed=3, duration_s=60.0)
    run2.save(tmp_path / "log2", format="parquet")
    with pytest.raises(ValueError, match="different settings"):
        nanoauv.run_study(optimizer="random", filter="sins", loop="open", budget=3, db=tmp_path / "s.db",
                          log=tmp_path / "log2", criterion="nis", progress=False, study_name=s.name)


def test_cli_replay_and_tune_on_a_log(tmp_path, capsys):
    assert main(["simulate", "zigzag", "--navigation", "sins", "--loop", "open", "--duration", "30",
                 "--rosbag", str(tmp_path / "bag")]) == 0
    capsys.readouterr()
    assert main(["replay", str(tmp_path / "bag"), "--filter", "sins", "--out", str(tmp_path / "rep")]) == 0
    out = capsys.readouterr().out
    assert '"anis_mag"' in out and (tmp_path / "rep" / "nis.csv").is_file()
    assert (tmp_path / "rep" / "errors.csv").is_file()
    assert main(["replay", str(tmp_path / "nothing"), "--filter", "sins"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("nanoauv replay: error: sensors:")
    assert main(["tune", "--filter", "sins", "--loop", "open", "--log", str(tmp_path / "bag"), "--criterion", "nis",
                 "--optimizer", "random", "--budget", "2", "--db", str(tmp_path / "s.db"), "--no-progress"]) == 0
    assert '"criterion": "nis"' in capsys.readouterr().out
