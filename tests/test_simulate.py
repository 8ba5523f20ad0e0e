"""The simulate() contract: tables, summary, truth-navigation tracking, bad input."""

import numpy as np
import pandas as pd
import pytest

import nanoauv

TRUTH_COLS = ["t", "n", "e", "d", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r",
              "current_n", "current_e", "current_d", "qw", "qx", "qy", "qz"]


@pytest.fixture(scope="module")
def lawnmower_run():
    return nanoauv.simulate("lawnmower", seed=0)


def test_tables_have_the_documented_columns(lawnmower_run):
    run = lawnmower_run
    assert list(run.truth.columns) == TRUTH_COLS
    assert list(run.reference.columns) == ["t", "n", "e", "d", "psi"]
    assert list(run.imu.columns) == ["t", "fx", "fy", "fz", "wx", "wy", "wz"]
    assert list(run.mag.columns) == ["t", "mx", "my", "mz"]
    assert list(run.depth.columns) == ["t", "pressure"]
    assert list(run.usbl.columns) == ["t", "n", "e", "d"]
    assert list(run.estimate.columns) == TRUTH_COLS[:10]
    assert run.control.columns[0] == "t" and len(run.control.columns) >= 6
    assert list(run.control.columns[-8:]) == ["tau_X", "tau_Y", "tau_Z", "tau_K", "tau_M", "tau_N",
                                              "trim_buoyancy", "trim_mass_x"]
    assert list(run.nis.columns) == ["t", *nanoauv.NIS_SENSORS] and list(run.nees.columns)[:2] == ["t", "nees"]
    # the quaternion is q_b^n of the Euler angles (unit norm)
    np.testing.assert_allclose(np.linalg.norm(run.truth[["qw", "qx", "qy", "qz"]].to_numpy(), axis=1), 1.0,
                               atol=1e-12)
    for df in (run.truth, run.imu, run.mag, run.depth, run.usbl, run.estimate):
        assert isinstance(df, pd.DataFrame) and len(df) > 0


def test_summary_keys_and_truth_estimate(lawnmower_run):
    s = lawnmower_run.summary
    for k in ("goal_reached", "final_distance_m", "max_tracking_error_m", "rms_tracking_error_m",
              "crashed", "crash_reason", "sim_time_s"):
        assert k in s
    est = lawnmower_run.estimate
    np.testing.assert_array_equal(est.to_numpy(), lawnmower_run.truth[TRUTH_COLS[:10]].to_numpy())


def test_sensor_rates_and_outage(lawnmower_run):
    run = lawnmower_run
    dt_imu = np.diff(run.imu["t"].to_numpy())
    assert np.allclose(dt_imu, 0.01)
    assert np.allclose(np.diff(run.depth["t"].to_numpy()), 0.5)
    tu = run.usbl["t"].to_numpy()
    assert not np.any((tu >= 120.0) & (tu < 150.0)), "no USBL fix inside the outage"
    assert np.all(np.isclose(np.diff(tu)[np.diff(tu) < 1.5], 1.0))


def test_same_seed_is_bit_identical():
    a = nanoauv.simulate("zigzag", seed=3)
    b = nanoauv.simulate("zigzag", seed=3)
    c = nanoauv.simulate("zigzag", seed=4)
    pd.testing.assert_frame_equal(a.truth, b.truth)
    assert not a.truth.equals(c.truth)


@pytest.mark.parametrize("trajectory", nanoauv.TRAJECTORIES)
def test_truth_navigation_reaches_every_goal(trajectory):
    for seed in range(10):
        s = nanoauv.simulate(trajectory, seed=seed).summary
        assert not s["crashed"], (trajectory, seed, s)
        assert s["goal_reached"], (trajectory, seed, s)
        assert s["max_tracking_error_m"] < 1.0, (trajectory, seed, s)


def test_custom_waypoints_and_static():
    run = nanoauv.simulate(np.array([[20.0, 0.0, 10.0], [20.0, 20.0, 12.0]]), seed=1)
    assert run.summary["goal_reached"]
    st = nanoauv.simulate("static", duration_s=20.0, seed=1)
    assert np.ptp(st.truth["n"]) == 0.0 and np.ptp(st.truth["d"]) == 0.0
    assert len(st.imu) == 2000


def test_trajectories_and_dubins():
    trajs = nanoauv.trajectories()
    assert set(trajs) == set(nanoauv.TRAJECTORIES)
    for w in trajs.values():
        assert w.ndim == 2 and w.shape[1] == 3
    p = nanoauv.dubins_path((0.0, 0.0, 0.0), (0.0, 20.0, np.pi), 5.0)
    assert p.word in ("LSL", "LSR", "RSL", "RSR", "RLR", "LRL")
    pts = p.sample(0.5)
    assert pts.shape[1] == 3
    np.testing.assert_allclose(pts[0], [0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(pts[-1][:2], [0, 20], atol=1e-6)
    assert p.length >= 20.0


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (dict(trajectory="circle"), "trajectory"),
        (dict(trajectory="lawnmower", navigation="gps"), "navigation"),
        (dict(trajectory="lawnmower", loop="half"), "loop"),
        (dict(trajectory=np.array([[1.0, np.nan, 3.0]])), "finite"),
        (dict(trajectory=np.zeros((3, 2))), "shape"),
        (dict(trajectory="static"), "duration_s"),
        (dict(trajectory="lawnmower", duration_s=-1.0), "duration_s"),
        (dict(trajectory="lawnmower", outages=((10.0, -5.0),)), "outages"),
        (dict(trajectory="lawnmower", config={"vehicle": {"no_such_key": 1}}), "no_such_key"),
        (dict(trajectory="lawnmower", config={"sim": {"dt": -0.01}}), "sim.dt"),
        (dict(trajectory="lawnmower", seed=-1), "seed"),
    ],
)
def test_bad_input_raises_value_error_naming_the_parameter(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        nanoauv.simulate(**kwargs)


def test_dubins_bad_input():
    with pytest.raises(ValueError, match="radius"):
        nanoauv.dubins_path((0, 0, 0), (10, 0, 0), 0.0)
    with pytest.raises(ValueError, match="start"):
        nanoauv.dubins_path((0, np.nan, 0), (10, 0, 0), 5.0)
