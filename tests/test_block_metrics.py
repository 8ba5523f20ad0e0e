"""Per-block error metrics (issue 14): the velocity, per-angle, bias and current RMS errors of
every run and their pooling per tuning vector."""

from __future__ import annotations

import math

import numpy as np
import pytest

import nanoauv
from nanoauv._objective import METRICS, block_metrics

BLOCKS = ("rms_accel_bias_error_m_s2", "rms_gyro_bias_error_deg_h", "rms_current_error_m_s")


@pytest.mark.parametrize("nav", ["sins", "hmm"])
def test_velocity_and_angle_rms_equal_the_logged_errors(nav: str) -> None:
    run = nanoauv.simulate("zigzag", navigation=nav, loop="open", config={"sim": {"log_every": 1}})
    e, s = run.errors, run.summary
    assert len(e) > 1000
    vel = math.sqrt(float(np.mean(e["u"] ** 2 + e["v"] ** 2 + e["w"] ** 2)))
    assert s["rms_velocity_error_m_s"] == pytest.approx(vel, rel=1e-9)
    for col, name in (("phi", "roll"), ("theta", "pitch"), ("psi", "yaw")):
        rms = math.degrees(math.sqrt(float(np.mean(e[col] ** 2))))
        assert s[f"rms_{name}_error_deg"] == pytest.approx(rms, rel=1e-9)
    assert s["max_rms_euler_angle_error_deg"] == max(s[f"rms_{a}_error_deg"] for a in ("roll", "pitch", "yaw"))


def test_each_filter_reports_the_blocks_it_has() -> None:
    has = {"sins": (True, True, False), "hmm": (False, False, True), "mains": (True, True, True),
           "truth": (False, False, False)}
    for nav, expect in has.items():
        s = nanoauv.simulate("zigzag", navigation=nav, loop="open").summary
        assert tuple(math.isfinite(s[b]) for b in BLOCKS) == expect, nav
        assert s["rms_velocity_error_m_s"] >= 0.0
    assert nanoauv.simulate("zigzag", navigation="truth", loop="open").summary["rms_velocity_error_m_s"] == 0.0


def test_bias_errors_shrink_without_sensor_errors() -> None:
    """Without sensor errors the true biases are zero and the filter's estimate stays near them; with
    the STIM300's turn-on bias and instability the error is far larger (the gyro-bias prior of the
    paper profile is too small to absorb the turn-on bias, docs/models.md §6.7)."""
    noisy = nanoauv.simulate("zigzag", navigation="sins", loop="open").summary
    clean = nanoauv.simulate("zigzag", navigation="sins", loop="open", noise=False, current=False,
                             mismatch=False).summary
    for b in BLOCKS[:2]:
        assert clean[b] < 0.2 * noisy[b], b


def test_objective_pools_the_blocks_over_the_runs() -> None:
    x = [0.0, 0.0, 0.0, 0.0, 0.0]
    runs = nanoauv.evaluate(x, filter="mains", loop="closed", trajectories=["zigzag", "spiral"])
    obj = nanoauv.objective(x, filter="mains", loop="closed", trajectories=["zigzag", "spiral"])
    row = obj.iloc[0]
    n = runs["samples"].to_numpy(float)
    for name in ("rms_velocity_error_m_s", "rms_yaw_error_deg", "rms_current_error_m_s", "rms_gyro_bias_error_deg_h"):
        per_run = runs[name].to_numpy(float)
        assert row[name] == pytest.approx(math.sqrt(float(np.sum(per_run**2 * n) / n.sum())), rel=1e-12), name
        assert min(per_run) <= row[name] <= max(per_run)
    assert row["max_tracking_error_m"] == pytest.approx(row["J"], rel=0, abs=0)  # the CL objective (mean of maxima)
    assert set(METRICS) <= set(obj.columns)
    assert obj.attrs["units"]["rms_velocity_error_m_s"] == "m/s"
    assert obj.attrs["units"]["rms_gyro_bias_error_deg_h"] == "deg/h"
    ol = nanoauv.objective(x, filter="hmm", loop="open", trajectories=["zigzag"])
    assert ol["rms_position_error_m"].iloc[0] == ol["J"].iloc[0]
    assert math.isnan(ol["rms_gyro_bias_error_deg_h"].iloc[0])


def test_block_metrics_are_nan_when_one_run_lacks_a_block() -> None:
    runs = nanoauv.evaluate([0, 0, 0, 0, 0], filter="sins", loop="open", trajectories=["zigzag", "spiral"])
    runs.loc[1, "sum_sq_gyro_bias_error"] = math.nan
    m = block_metrics(runs)
    assert math.isnan(m["rms_gyro_bias_error_deg_h"])
    assert math.isfinite(m["rms_accel_bias_error_m_s2"])
