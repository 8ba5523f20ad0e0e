"""Sensor identification from a static log (``nanoauv.identify``, ``nanoauv identify``): the Allan
deviation against the core's, the model's Allan variance against the core's error model, recovery of
known parameters from a short simulated log, bad input, the config fragment and the CLI."""

from __future__ import annotations

import doctest
import math
import os
import subprocess
import sys

import allantools
import numpy as np
import pandas as pd
import pytest

import nanoauv
from nanoauv import cli, identification, plots_identify
from nanoauv.identify_model import (
    FLOOR,
    edf_overlapping,
    gm_shape,
    gm_stationary_var,
    log_chi2_moments,
    model_adev,
    oadev_strided,
    synthetic,
    synthetic_blocks,
)
from nanoauv.plot_style import allan_deviation

PNG = b"\x89PNG\r\n\x1a\n"
KEYS = ("n", "b", "k", "t_c")
#: A magnetometer whose four terms all show within the 120 s a 20 min log fits (SI): white noise
#: above the bias-instability floor up to ~10 s, the Gauss-Markov peaks at 1.9 T_c = 6-19 s, the
#: random walk above the floor from ~30 s.
SHORT_MAG = {"n": [20e-9, 30e-9, 25e-9], "b": [10e-9, 12e-9, 8e-9], "k": [2.0e-9, 1.6e-9, 2.4e-9],
             "t_c": [5.0, 10.0, 3.0], "resolution": 0.0}


def _sd_ln_adev(n_samples: int, m: np.ndarray, alpha: float = 0.0) -> np.ndarray:
    """Standard deviation of ln(ADEV estimate): half that of ln(AVAR) for the edf of NIST SP 1065."""
    return 0.5 * log_chi2_moments(edf_overlapping(n_samples, m, np.full(len(m), alpha)))[1]


# --------------------------------------------------------------------------------------------
# the Allan deviation and the model


def test_allantools_oadev_equals_the_cores():
    run = nanoauv.simulate("static", duration_s=300.0, seed=4)
    rng = np.random.default_rng(0)
    walk = np.cumsum(rng.normal(0.0, 1e-3, 30_000)) + 50.0  # a random walk on a large offset
    for y, dt in ((run.imu["fz"].to_numpy(), 0.01), (run.mag["mx"].to_numpy(), 0.01), (walk, 0.1)):
        m = np.unique(np.round(np.logspace(0, np.log10(len(y) // 3), 25))).astype(int)
        tau_a, ad_a, _, _ = allantools.oadev(y, rate=1.0 / dt, data_type="freq", taus=m * dt)
        tau_c, ad_c = allan_deviation(y, dt, taus=m * dt)
        np.testing.assert_allclose(tau_a, tau_c, rtol=1e-12)
        np.testing.assert_allclose(ad_a, ad_c, rtol=1e-9)
        # the bootstrap's estimator with a cluster start at every sample is the same estimator
        np.testing.assert_allclose(oadev_strided(y, m, per_cluster=10**9), ad_c, rtol=1e-9)


def test_gauss_markov_allan_variance_closed_form_and_the_cores_b():
    x = np.array([1e-6, 1e-3, 0.049, 0.051, 0.5, 5.0, 500.0])
    closed = (2 * x - 3 + 4 * np.exp(-x) - np.exp(-2 * x)) / x**2
    np.testing.assert_allclose(gm_shape(x)[2:], closed[2:], rtol=1e-9)
    np.testing.assert_allclose(gm_shape(x)[:2], 2 * x[:2] / 3 - x[:2] ** 2 / 2, rtol=1e-6)  # the series' limit
    assert gm_shape(np.array([2e4]))[0] == pytest.approx(2 / 2e4, rel=1e-4)  # white-noise limit 2 T_c / tau
    # the core's B: stationary variance B² ln2 / (π 0.4365²), and the Allan-deviation peak is the floor 0.664 B
    assert gm_stationary_var(1.0) == pytest.approx(math.log(2) / (math.pi * 0.4365**2), rel=1e-15)
    peak = float(np.max(model_adev(np.logspace(-1, 3, 4001), 0.0, 1.0, 0.0, 10.0)))
    assert peak == pytest.approx(FLOOR * 1.0, rel=1e-3) and FLOOR == pytest.approx(0.6643, abs=1e-4)
    # the continuous-time formula against the sampled AR(1)'s exact Allan variance: O((dt/tau)^2)
    dt, t_c = 0.01, 1.0
    phi = math.exp(-dt / t_c)
    for m in (10, 100, 1000):
        var_s = m + 2 * (m * phi * (1 - phi) - phi * (1 - phi**m)) / (1 - phi) ** 2
        cov = phi * (1 - phi**m) ** 2 / (1 - phi) ** 2
        exact = (var_s - cov) / m**2
        assert exact / gm_shape(np.array([m * dt / t_c]))[0] == pytest.approx(1.0, abs=0.6 * (1 / m) ** 2 + 1e-4)


def test_model_matches_the_cores_error_model():
    """A core log with one term at a time has the model's Allan deviation (B means the config's B)."""
    dt, dur = 0.01, 1800.0
    n_s = int(dur / dt)
    terms = {"white": ({"n": [2e-8] * 3, "b": [0.0] * 3, "k": [0.0] * 3}, np.array([10, 100, 1000])),
             "gauss-markov": ({"n": [0.0] * 3, "b": [5e-9] * 3, "k": [0.0] * 3, "t_c": [2.0] * 3},
                              np.array([50, 200, 380, 1000])),
             "random walk": ({"n": [0.0] * 3, "b": [0.0] * 3, "k": [1e-9] * 3}, np.array([100, 1000]))}
    for name, (err, m) in terms.items():
        cfg = {"magnetometer": {"error": {**err, "resolution": 0.0, "range": 0.0}}}
        mag = nanoauv.simulate("static", duration_s=dur, seed=7, config=cfg).mag
        p = nanoauv.Config(cfg)["magnetometer"]["error"]
        alpha = {"white": 0.0, "gauss-markov": -1.0, "random walk": -2.0}[name]
        tol = 4 * _sd_ln_adev(n_s, m, alpha)
        for c in ("mx", "my", "mz"):
            _, ad = allan_deviation(mag[c].to_numpy(), dt, taus=m * dt)
            ratio = ad / model_adev(m * dt, *(p[k][0] for k in KEYS))
            assert np.all(np.abs(np.log(ratio)) < tol), (name, c, ratio, tol)


def test_block_means_have_the_statistics_of_the_samples():
    dt, n, block = 0.01, 20_000, 5
    par = (1e-3, 5e-4, 2e-5, 3.0)
    m = np.array([10, 100, 1000])
    full, blocks = [], []
    for r in range(150):
        full.append(oadev_strided(synthetic(np.random.default_rng(r), n, dt, *par), m, per_cluster=10**9) ** 2)
        blocks.append(oadev_strided(synthetic_blocks(np.random.default_rng(10**6 + r), n // block, block, dt, *par),
                                    m // block, per_cluster=10**9) ** 2)
    full, blocks = np.array(full), np.array(blocks)
    se = np.sqrt(full.var(0) / len(full) + blocks.var(0) / len(blocks))
    assert np.all(np.abs(full.mean(0) - blocks.mean(0)) < 4 * se)
    model = model_adev(m * dt, *par) ** 2
    assert np.all(np.abs(blocks.mean(0) - model) < 4 * blocks.std(0) / np.sqrt(len(blocks)))


def test_the_weights_and_the_bias_correction_match_the_estimates_statistics():
    """ln(σ̂² / σ²) over simulated logs has the mean ψ(ν/2) − ln(ν/2) and the spread sqrt(ψ'(ν/2)) the
    fit assumes, for the edf of the model's local noise type."""
    from nanoauv.identify_fit import _slope_alpha, grid

    dt, n = 0.01, 60_000
    par = np.array([2e-8, 1e-8, 1e-9, 5.0])
    m, _ = grid(dt, n, 0.1, 60.0, 3)
    alpha = _slope_alpha(m * dt, par)
    bias, sd = log_chi2_moments(edf_overlapping(n, m, alpha))
    reps = 200
    logs = np.array([2 * np.log(oadev_strided(synthetic(np.random.default_rng(r), n, dt, *par), m, per_cluster=10**9))
                     for r in range(reps)]) - np.log(model_adev(m * dt, *par) ** 2)
    assert np.all(np.abs(logs.mean(0) - bias) < 4 * logs.std(0) / math.sqrt(reps)), (logs.mean(0), bias)
    assert np.all(np.abs(logs.std(0) / sd - 1) < 0.25), (logs.std(0), sd)  # 200 replicates: about ±5 % (1 sd)


# --------------------------------------------------------------------------------------------
# recovery from a short log


@pytest.fixture(scope="module")
def short_mag():
    """20 min static log of SHORT_MAG, identified with 20 bootstrap replicates."""
    cfg = {"magnetometer": {"error": SHORT_MAG}}
    run = nanoauv.simulate("static", duration_s=1200.0, seed=11, config=cfg)
    return run, nanoauv.identify(run, sensor="mag", bootstrap=20, seed=3)


def test_short_log_recovers_the_parameters(short_mag):
    run, ident = short_mag
    tab = ident.table
    n_s = len(run.mag)
    assert list(tab["parameter"].unique()) == ["N", "B", "K", "T_c"] and len(tab) == 12
    assert ident.fits["tau_min"].eq(0.1).all() and ident.fits["tau_max"].eq(120.0).all()
    # N: within 5 standard deviations of the Allan deviation at tau_min (0.5 % for 120 000 samples)
    tol_n = 5 * float(_sd_ln_adev(n_s, np.array([10]))[0])
    contains = 0
    for a in ident.axes:
        j = "xyz".index(a.axis)
        true = [SHORT_MAG[k][j] for k in KEYS]
        assert abs(a.params[0] / true[0] - 1) < tol_n, (a.axis, a.params[0], true[0], tol_n)
        # the fitted model within 3 single-point standard deviations of the true model at every tau
        ratio = a.model(a.tau) / model_adev(a.tau, *true)
        assert np.all(np.abs(np.log(ratio)) < 3 * _sd_ln_adev(n_s, a.tau / ident.dt)), (a.axis, ratio)
        rows = tab[tab["axis"] == a.axis]
        for name, t in zip(("N", "B", "K", "T_c"), true):
            r = rows[rows["parameter"] == name].iloc[0]
            assert r["ci_low"] <= r["value"] <= r["ci_high"]
            contains += r["ci_low"] <= t <= r["ci_high"]
    # 12 intervals of 95 %: four or more misses would have a chance of 0.2 %
    assert contains >= 9, ident.table
    assert tab[tab["parameter"] == "N"]["identifiable"].all()
    assert (ident.fits["chi2_dof"] < 3).all()


def test_a_term_the_log_lacks_is_not_identifiable():
    rng = np.random.default_rng(5)
    dt, n = 0.01, 60_000
    y = rng.normal(0.0, 1e-3 / math.sqrt(dt), (3, n))  # white noise only: N = 1e-3 u s^0.5
    df = pd.DataFrame({"t": np.arange(n) * dt, "mx": y[0], "my": y[1], "mz": y[2]})
    ident = nanoauv.identify(df, sensor="mag", bootstrap=5)
    tab = ident.table.set_index(["axis", "parameter"])
    for ax in "xyz":
        assert tab.loc[(ax, "N"), "identifiable"]
        assert tab.loc[(ax, "N"), "value"] == pytest.approx(1e-3, rel=0.03)
        for p in ("B", "K"):
            assert tab.loc[(ax, p), "ci_low"] == 0.0 and not tab.loc[(ax, p), "identifiable"]
            assert "consistent with" in tab.loc[(ax, p), "note"]
        assert not tab.loc[(ax, "T_c"), "identifiable"]


def test_same_seed_same_intervals():
    run = nanoauv.simulate("static", duration_s=200.0, seed=2)
    a = nanoauv.identify(run, sensor="mag", bootstrap=3, seed=9).table
    b = nanoauv.identify(run, sensor="mag", bootstrap=3, seed=9).table
    pd.testing.assert_frame_equal(a, b)


# --------------------------------------------------------------------------------------------
# the config fragment


def test_fragment_round_trips_and_changes_the_simulated_noise(short_mag, tmp_path):
    _, ident = short_mag
    f = tmp_path / "identified.toml"
    f.write_text(ident.to_toml())
    cfg = nanoauv.Config.from_toml(f)
    fitted = ident.params("mag")
    for k in KEYS:
        np.testing.assert_allclose(cfg["magnetometer"]["error"][k], fitted[k], rtol=5e-4)  # four digits
    assert nanoauv.Config(ident.config()) == nanoauv.Config({"magnetometer": {"error": fitted}})
    assert "[magnetometer.error]" in f.read_text() and "# N (T·s^0.5)" in f.read_text()
    # the fragment really sets the magnetometer's noise: N = 20-30 nT instead of the RM3100's 11-16
    mag = nanoauv.simulate("static", duration_s=300.0, seed=1, config=cfg).mag
    default = nanoauv.default_config()["magnetometer"]["error"]["n"]
    for j, c in enumerate(("mx", "my", "mz")):
        _, ad = allan_deviation(mag[c].to_numpy(), 0.01, taus=[0.1])
        n_sim = ad[0] * math.sqrt(0.1)
        assert n_sim == pytest.approx(fitted["n"][j], rel=0.03)
        assert n_sim > 1.25 * default[j]
    imu_frag = nanoauv.identify(nanoauv.simulate("static", duration_s=200.0, seed=1), sensor="imu",
                                bootstrap=0).to_toml()
    g = tmp_path / "imu.toml"
    g.write_text(imu_frag)
    assert set(nanoauv.Config.from_toml(g)["imu"]) >= {"accel", "gyro"} and "[imu.gyro]" in imu_frag


# --------------------------------------------------------------------------------------------
# bad input


def _imu_frame(n: int = 2000) -> pd.DataFrame:
    rng = np.random.default_rng(0)
    return pd.DataFrame({"t": np.arange(n) * 0.01, **{c: rng.normal(size=n) for c in ("fx", "fy", "fz", "wx", "wy", "wz")}})


def _bad_logs():
    df = _imu_frame()
    nan = df.copy()
    nan.loc[17, "wy"] = np.nan
    back = df.copy()
    back.loc[5, "t"] = 0.03
    gap = df.drop(index=100).reset_index(drop=True)
    text = df.astype(object)
    text.loc[3, "fx"] = "abc"
    return [
        ("missing", df.drop(columns=["wz"]), ["'wz' missing", "t, fx, fy, fz, wx, wy, wz"]),
        ("nan", nan, ["column 'wy' row 17", "NaN"]),
        ("text", text, ["column 'fx' row 3", "not a number"]),
        ("backwards", back, ["column 't' does not increase at row 5"]),
        ("gap", gap, ["not evenly spaced", "row 100"]),
        ("short", df.iloc[:50], ["too short"]),
        ("header only", df.iloc[:0], ["no samples"]),
    ]


@pytest.mark.parametrize("name, df, needles", _bad_logs(), ids=lambda v: v if isinstance(v, str) else "")
def test_bad_log_is_one_clear_value_error(name, df, needles):
    with pytest.raises(ValueError) as e:
        nanoauv.identify(df, sensor="imu", bootstrap=0)
    for n in needles:
        assert n in str(e.value), (name, str(e.value))
    assert "\n" not in str(e.value)


def test_bad_options_and_files(tmp_path):
    df = _imu_frame()
    with pytest.raises(ValueError, match="sensor must be one of 'imu', 'mag', got 'gps'"):
        nanoauv.identify(df, sensor="gps")
    for kw, needle in (({"bootstrap": -1}, "bootstrap"), ({"tau_min": 0.0}, "tau_min"),
                       ({"tau_max": 1e6}, "tau_max"), ({"confidence": 1.5}, "confidence")):
        with pytest.raises(ValueError, match=needle):
            nanoauv.identify(df, sensor="imu", **kw)
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(ValueError, match="empty file"):
        nanoauv.identify(empty, sensor="imu")
    units = tmp_path / "nt.csv"
    pd.DataFrame({"t [s]": [0.0, 0.01, 0.02], "mx [nT]": [1.0, 2, 3], "my [nT]": [1.0, 2, 3],
                  "mz [nT]": [1.0, 2, 3]}).to_csv(units, index=False)
    with pytest.raises(ValueError, match="column 'mx' is in 'nT'; identify needs 'T'"):
        nanoauv.identify(units, sensor="mag")
    with pytest.raises(ValueError, match="ROS 2 bag"):
        nanoauv.identify(tmp_path, sensor="imu")
    (tmp_path / "log.txt").write_text("t,fx\n0,1\n")
    with pytest.raises(ValueError, match=r"\.csv or \.parquet"):
        nanoauv.identify(tmp_path / "log.txt", sensor="imu")
    with pytest.raises(FileNotFoundError, match="no such file"):
        nanoauv.identify(tmp_path / "missing.csv", sensor="imu")


def test_cli_errors_are_one_line_exit_2(tmp_path, capsys):
    df = _imu_frame()
    bad = df.copy()
    bad.loc[17, "wy"] = np.nan
    bad.to_csv(tmp_path / "nan.csv", index=False)
    (tmp_path / "empty.csv").write_text("")
    cases = [([str(tmp_path / "nan.csv"), "--sensor", "imu"], "column 'wy' row 17"),
             ([str(tmp_path / "empty.csv"), "--sensor", "imu"], "empty file"),
             ([str(tmp_path / "nan.csv"), "--sensor", "gps"], "argument --sensor: invalid choice: 'gps'"),
             ([str(tmp_path / "missing.csv"), "--sensor", "mag"], "no such file"),
             ([str(tmp_path / "nan.csv"), "--sensor", "imu", "--bootstrap", "-2"], "argument --bootstrap"),
             ([str(tmp_path / "nan.csv"), "--sensor", "imu", "--formats", "pdf"], "--formats does nothing without --out")]
    for argv, needle in cases:
        assert cli.main(["identify", *argv]) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("nanoauv identify: error: ") and needle in err[0], (argv, err)
    r = subprocess.run([sys.executable, "-m", "nanoauv.cli", "identify", str(tmp_path / "nan.csv"), "--sensor", "imu"],
                       capture_output=True, text=True, env=dict(os.environ), timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


# --------------------------------------------------------------------------------------------
# the CLI end to end


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("static")
    run = nanoauv.simulate("static", duration_s=300.0, seed=5)
    run.save(d / "csv")
    run.save(d / "pq", format="parquet")
    return run, d


def test_cli_identifies_a_csv_written_by_run_save(saved_run, tmp_path):
    run, d = saved_run
    out = tmp_path / "ident"
    r = subprocess.run([sys.executable, "-m", "nanoauv.cli", "identify", str(d / "csv" / "imu.csv"), "--sensor", "imu",
                        "--out", str(out), "--bootstrap", "3"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert lines[0].split()[:3] == ["instrument", "axis", "parameter"] and len(lines) == 1 + 24 + 1
    assert (out / "allan.png").read_bytes()[:8] == PNG
    tab = nanoauv.tables.read_table(out / "identification.csv")
    assert len(tab) == 24 and set(tab["instrument"]) == {"accel", "gyro"}
    cfg = nanoauv.Config.from_toml(out / "identified.toml")
    # the CSV (nine digits) gives the same fit as the run itself
    direct = nanoauv.identify(run, sensor="imu", bootstrap=0)
    np.testing.assert_allclose(cfg["imu"]["gyro"]["n"], direct.params("gyro")["n"], rtol=1e-3)
    r = subprocess.run([sys.executable, "-m", "nanoauv.cli", "simulate", "static", "--duration", "5", "--config",
                        str(out / "identified.toml")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr


def test_cli_identifies_a_parquet_file(saved_run, tmp_path, capsys):
    _, d = saved_run
    out = tmp_path / "pq"
    assert cli.main(["identify", str(d / "pq" / "mag.parquet"), "--sensor", "mag", "--out", str(out), "--bootstrap", "0",
                     "--formats", "png", "svg", "--tau-max", "20"]) == 0
    text = capsys.readouterr().out
    assert "mag" in text and "wrote" in text
    assert (out / "allan.svg").exists() and (out / "allan.png").read_bytes()[:8] == PNG
    assert nanoauv.tables.read_table(out / "identification.csv")["ci_high"].notna().all()
    assert "tau 0.1 .. 20 s" in (out / "identified.toml").read_text()


def test_docs_examples_run():
    for module in (identification, plots_identify):
        result = doctest.testmod(module)
        assert result.attempted >= 1 and result.failed == 0, module.__name__


def test_a_ros2_bag_is_identified_like_its_table(saved_run, tmp_path):
    """A static log written as a ROS 2 bag (``export_rosbag``) gives the fit of the run's own table."""
    run, _ = saved_run
    bag = nanoauv.export_rosbag(run, tmp_path / "static-bag")
    from_bag = nanoauv.identify(bag, sensor="mag", bootstrap=0)
    direct = nanoauv.identify(run, sensor="mag", bootstrap=0)
    for p in ("n", "b"):
        np.testing.assert_allclose(from_bag.params("mag")[p], direct.params("mag")[p], rtol=1e-9)
    assert cli.main(["identify", str(bag), "--sensor", "imu", "--bootstrap", "0"]) == 0
    with pytest.raises(ValueError, match="no mag stream"):
        nanoauv.identify(nanoauv.export_rosbag({"imu": run.imu}, tmp_path / "imu-only"), sensor="mag")
