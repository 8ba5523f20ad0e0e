"""Every figure function writes valid, non-empty PNG (and PDF) files; the Allan deviation is right."""

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import nanoauv
from nanoauv import plots

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def check_files(paths, formats=("png", "pdf")):
    assert len(paths) == len(formats)
    for p, f in zip(paths, formats):
        data = Path(p).read_bytes()
        assert p.endswith("." + f)
        assert len(data) > 1024, (p, len(data))
        if f == "png":
            assert data[:8] == PNG_SIGNATURE
        elif f == "pdf":
            assert data[:5] == b"%PDF-"


@pytest.fixture(scope="module")
def sins_open():
    return nanoauv.simulate("lawnmower", navigation="sins", loop="open", seed=2,
                            outages=((60.0, 10.0), (180.0, 30.0)))


def test_trajectories(tmp_path, sins_open):
    runs = {t: nanoauv.simulate(t, seed=1) for t in ("spiral", "zigzag")}
    runs["lawnmower"] = sins_open
    check_files(plots.plot_trajectories(runs, tmp_path / "traj.png"))  # suffix replaced per format
    check_files(plots.plot_trajectories([sins_open], tmp_path / "one", formats=("png",)), ("png",))


def test_estimation_error(tmp_path, sins_open):
    assert sins_open.settings["outages"] == [(60.0, 10.0), (180.0, 30.0)]
    assert len(sins_open.covariance) == len(sins_open.truth)
    check_files(plots.plot_estimation_error(sins_open, tmp_path / "err"))


def test_allan_deviation_of_white_noise():
    rng = np.random.default_rng(0)
    dt, sigma = 0.01, 0.3
    y = rng.normal(0.0, sigma, 200_000)
    tau, ad = plots.allan_deviation(y, dt)
    assert tau[0] == pytest.approx(dt) and np.all(np.diff(tau) > 0)
    expected = sigma * np.sqrt(dt / tau)  # N / sqrt(tau) with N = sigma sqrt(dt)
    good = tau < 20.0  # enough averaging windows for a tight estimate
    np.testing.assert_allclose(ad[good], expected[good], rtol=0.1)
    with pytest.raises(ValueError):
        plots.allan_deviation([1.0, 2.0], dt)


def test_allan_figure_and_simulated_gyro_white_noise(tmp_path):
    run = nanoauv.simulate("static", duration_s=120.0, seed=4)
    check_files(plots.plot_allan(run, tmp_path / "allan"))
    cfg = nanoauv.default_config()
    # At tau = 0.1 s the white noise dominates the simulated gyro: ADEV ~ N / sqrt(tau).
    for j, c in enumerate(("wx", "wy", "wz")):
        tau, ad = plots.allan_deviation(run.imu[c].to_numpy(), 0.01, taus=np.array([0.1]))
        n = cfg["imu"]["gyro"]["n"][j]
        assert ad[0] == pytest.approx(n / math.sqrt(0.1), rel=0.35), (c, ad[0], n)


def test_monte_carlo_figure(tmp_path):
    rng = np.random.default_rng(1)
    rows = []
    for name in ("SINS nominal", "SINS OL-tuned", "SINS CL-tuned", "HMM nominal"):
        for _ in range(30):
            rows.append({"config": name, "filter": name.split()[0].lower(), "goal_reached": bool(rng.random() < 0.9),
                         "max_tracking_error_m": float(rng.gamma(4.0, 0.5)), "crashed": False})
    rows.append({"config": "HMM OL-tuned", "filter": "hmm", "goal_reached": False, "max_tracking_error_m": 99.0,
                 "crashed": True})  # no goal-reaching run: an empty box, still annotated
    check_files(plots.plot_monte_carlo(pd.DataFrame(rows), tmp_path / "mc"))


def test_tuning_results_figure(tmp_path):
    table = pd.DataFrame([
        dict(filter="sins", loop="open", nominal=1.41, best=0.54, worst=0.60, paper_nominal=1.41, paper_best=0.544),
        dict(filter="hmm", loop="open", nominal=0.70, best=0.61, worst=0.63, paper_nominal=0.70, paper_best=0.608),
        dict(filter="sins", loop="closed", nominal=5.07, best=1.37, worst=2.23, paper_nominal=5.07, paper_best=1.37),
        dict(filter="hmm", loop="closed", nominal=2.44, best=float("nan"), worst=float("nan"),
             paper_nominal=2.44, paper_best=1.83),
    ])
    check_files(plots.plot_tuning_results(table, tmp_path / "tuning"))
    with pytest.raises(ValueError, match="best"):
        plots.plot_tuning_results(table.drop(columns=["best"]), tmp_path / "bad")


def test_convergence_figure_and_best_so_far(tmp_path):
    assert np.allclose(plots.best_so_far([3.0, np.nan, 2.0, 2.5, 1.0]), [3.0, 3.0, 2.0, 2.0, 1.0])
    assert np.isnan(plots.best_so_far([np.nan, 1.0])[0])
    rng = np.random.default_rng(2)
    hist = {
        "BO": [rng.gamma(2.0, 0.5, 40) for _ in range(3)],
        "PSO": [rng.gamma(2.0, 0.5, 35) for _ in range(3)] + [pd.DataFrame({"J": [np.nan, 2.0, 1.0]})],
        "random": rng.gamma(2.0, 0.5, 20),  # a single run without the enclosing list
    }
    check_files(plots.plot_convergence(hist, tmp_path / "conv", nominal=1.41))
    check_files(plots.plot_convergence(hist, tmp_path / "conv_svg", formats=("png", "svg")), ("png", "svg"))


def test_bad_format(tmp_path, sins_open):
    with pytest.raises(ValueError, match="formats"):
        plots.plot_estimation_error(sins_open, tmp_path / "x", formats=("jpg",))
