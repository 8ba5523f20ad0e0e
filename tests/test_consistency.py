"""Filter consistency (NIS / NEES): the core's tables on the real simulator, the chi-square tests
of nanoauv.consistency, the pooling of evaluate rows and the figure (nanoauv.plots.plot_consistency)."""

import dataclasses
import doctest

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure
from scipy.stats import chi2

import nanoauv
from nanoauv import plots_consistency
from nanoauv._api import NIS_SENSORS
from nanoauv.consistency import (
    NEES_BLOCKS,
    TABLE_COLUMNS,
    chi2_band,
    consistency_table,
    pooled_anees,
    pooled_anis,
    stream_gaps,
)
from nanoauv.plots import plot_consistency

OUTAGE = (20.0, 10.0)  # s: no USBL fix in [20, 30)


@pytest.fixture(scope="module")
def sins():
    return nanoauv.simulate("zigzag", navigation="sins", loop="open", seed=1, duration_s=60.0, outages=[OUTAGE])


@pytest.fixture(scope="module")
def hmm():
    return nanoauv.simulate("zigzag", navigation="hmm", loop="open", seed=1, duration_s=60.0, outages=[OUTAGE])


@pytest.fixture(scope="module")
def rows():
    """evaluate rows of every filter: zigzag, seeds 0 and 1, nominal vectors."""
    return {f: nanoauv.evaluate(np.zeros(5), filter=f, loop="open", trajectories=["zigzag"], seeds=[0, 1],
                                threads=1) for f in nanoauv.FILTERS}


def _finite(df, col):
    return df.loc[np.isfinite(df[col].to_numpy(float))]


def test_the_nis_table_has_one_sample_per_update_of_each_sensor(sins):
    nis = sins.nis
    assert list(nis.columns) == ["t", *NIS_SENSORS]
    assert NIS_SENSORS == {"mag": 3, "depth": 1, "usbl": 3, "ahrs": 3, "model": 3}
    # one NIS per measurement: as many as the sensor tables have samples, at their times
    for sensor, table in (("mag", sins.mag), ("depth", sins.depth), ("usbl", sins.usbl)):
        got = _finite(nis, sensor)
        assert len(got) == len(table) > 0, sensor
        np.testing.assert_allclose(got["t"].to_numpy(), table["t"].to_numpy(), atol=1e-9)
        assert (got[sensor] >= 0).all()
    assert len(sins.usbl) < 60 - OUTAGE[1] + 1  # the outage has no fixes, so no USBL NIS
    assert not ((sins.usbl["t"] >= OUTAGE[0]) & (sins.usbl["t"] < sum(OUTAGE))).any()
    assert nis["ahrs"].isna().all() and nis["model"].isna().all()  # the SINS has neither update
    assert nis[list(NIS_SENSORS)].notna().any(axis=1).all()  # a row only for a step with an update
    assert len(nis) == len(sins.mag)  # the 100 Hz magnetometer updates every step
    # the NEES at 1 Hz over the 15 SINS coordinates (the biases have a truth in simulation)
    nees = sins.nees
    assert list(nees.columns) == ["t", "nees", "dim", *NEES_BLOCKS]
    np.testing.assert_allclose(nees["t"].to_numpy(), np.arange(len(nees), dtype=float), atol=1e-9)
    assert len(nees) == 60 and (nees["dim"] == 15).all()
    assert (nees[["nees", *NEES_BLOCKS]] >= 0).all().all() and (nees["nees"] > 0).all()


def test_the_hmm_has_ahrs_and_no_magnetometer_updates(hmm):
    nis = hmm.nis
    assert len(_finite(nis, "ahrs")) == len(hmm.imu) and nis["mag"].isna().all() and nis["model"].isna().all()
    assert len(_finite(nis, "usbl")) == len(hmm.usbl) and len(_finite(nis, "depth")) == len(hmm.depth)
    assert (hmm.nees["dim"] == 14).all()  # velocity, rate, attitude, position, horizontal current
    assert consistency_table(hmm)["quantity"].tolist() == ["nis_depth", "nis_usbl", "nis_ahrs", "nees", "nees_pos",
                                                           "nees_vel", "nees_att"]


def _direct(values, dof):
    v = values[np.isfinite(values)]
    n = v.size
    lo, hi = chi2.ppf([0.025, 0.975], n * dof) / n
    one = chi2.ppf([0.025, 0.975], dof)
    return dict(dof=dof, samples=n, mean=v.sum() / n, expected=dof, band_lo=lo, band_hi=hi,
                inside_band=bool(lo <= v.mean() <= hi), fraction_inside=np.mean((v >= one[0]) & (v <= one[1])))


def test_the_table_equals_a_direct_computation_on_the_run(sins):
    tab = consistency_table(sins)
    assert list(tab.columns) == TABLE_COLUMNS and set(tab.attrs["units"]) == set(TABLE_COLUMNS)
    assert tab["quantity"].tolist() == ["nis_mag", "nis_depth", "nis_usbl", "nees", "nees_pos", "nees_vel",
                                        "nees_att"]
    expect = {f"nis_{s}": _direct(sins.nis[s].to_numpy(), m) for s, m in NIS_SENSORS.items() if s in ("mag", "depth",
                                                                                                       "usbl")}
    expect["nees"] = _direct(sins.nees["nees"].to_numpy(), 15)
    expect.update({f"nees_{b}": _direct(sins.nees[b].to_numpy(), 3) for b in NEES_BLOCKS})
    for _, row in tab.iterrows():
        e = expect[row["quantity"]]
        for k, v in e.items():
            if isinstance(v, (bool, int, np.bool_)) or k in ("dof", "samples"):
                assert row[k] == v, (row["quantity"], k)
            else:
                assert row[k] == pytest.approx(v, rel=1e-12), (row["quantity"], k)
    # and the means are the core's summary columns
    s = sins.summary
    by = tab.set_index("quantity")["mean"]
    for q, col in (("nis_mag", "anis_mag"), ("nis_depth", "anis_depth"), ("nis_usbl", "anis_usbl"),
                   ("nees", "anees"), ("nees_pos", "anees_pos"), ("nees_vel", "anees_vel"), ("nees_att", "anees_att")):
        assert by[q] == pytest.approx(s[col], rel=1e-12), q
    assert s["nees_dim"] == 15 and np.isnan(s["anis_ahrs"]) and np.isnan(s["anis_model"])


def test_a_run_without_filter_has_an_empty_table_and_bad_input_is_named():
    truth = nanoauv.simulate("zigzag", navigation="truth", seed=1, duration_s=5.0)
    tab = consistency_table(truth)
    assert tab.empty and list(tab.columns) == TABLE_COLUMNS
    with pytest.raises(ValueError, match="run must be a nanoauv.Run"):
        consistency_table(42)
    with pytest.raises(ValueError, match=r"run.nis lacks the columns \['mag'\]"):
        consistency_table(dataclasses.replace(truth, nis=pd.DataFrame({c: [1.0] for c in ["t", "depth", "usbl",
                                                                                         "ahrs", "model"]})))


def test_the_band_of_the_mean_covers_a_consistent_filter_95_percent_of_the_time():
    rng = np.random.default_rng(20240613)
    reps, n, dof = 4000, 40, 3
    samples = rng.chisquare(dof, size=(reps, n))
    lo, hi = chi2_band(dof, n=n)
    covered = np.mean((samples.mean(axis=1) >= lo) & (samples.mean(axis=1) <= hi))
    se = np.sqrt(0.95 * 0.05 / reps)  # binomial standard error of the coverage, 0.0034
    assert abs(covered - 0.95) < 4 * se, covered
    one = chi2_band(dof)
    assert abs(np.mean((samples >= one[0]) & (samples <= one[1])) - 0.95) < 4 * np.sqrt(0.95 * 0.05 / samples.size)
    # the band has power: the means of a filter whose covariance is 1.5 x too small fall inside only
    # with P(lo n / 1.5 <= chi2(n dof) <= hi n / 1.5) = 0.11, and < 1e-13 at n = 400
    over = 1.5 * samples
    p_in = chi2.cdf(hi * n / 1.5, n * dof) - chi2.cdf(lo * n / 1.5, n * dof)
    inside = np.mean((over.mean(axis=1) >= lo) & (over.mean(axis=1) <= hi))
    assert p_in < 0.12 and abs(inside - p_in) < 4 * np.sqrt(p_in * (1 - p_in) / reps), (inside, p_in)
    hi400 = chi2_band(dof, n=400)[1]
    assert chi2.cdf(hi400 * 400 / 1.5, 400 * dof) < 1e-10
    # per-sample degrees of freedom add up; the band of one sample; bad arguments
    assert chi2_band([3] * n) == pytest.approx((lo, hi), rel=1e-12)
    assert chi2_band([1, 2]) == pytest.approx(tuple(chi2.ppf([0.025, 0.975], 3) / 2), rel=1e-12)
    assert one == pytest.approx(tuple(chi2.ppf([0.025, 0.975], 3)), rel=1e-12)
    for bad, match in (((0,), "dof"), ((3, 0), "n must"), ((3, 1, 1.5), "level"), ((3, 2.5), "n must")):
        with pytest.raises(ValueError, match=match):
            chi2_band(*bad)


def test_evaluate_rows_have_the_consistency_columns_and_pool(rows):
    for flt, df in rows.items():
        for c in ("anees", "anees_pos", "anees_vel", "anees_att", "nees_dim", "sum_nees", "count_nees",
                  *(f"{k}_{s}" for s in NIS_SENSORS for k in ("anis", "sum_nis", "count_nis"))):
            assert c in df.columns, (flt, c)
        for s in NIS_SENSORS:
            count = df[f"count_nis_{s}"].to_numpy(float)
            anis = df[f"anis_{s}"].to_numpy(float)
            with np.errstate(invalid="ignore"):
                np.testing.assert_allclose(anis, df[f"sum_nis_{s}"].to_numpy(float) / count, rtol=1e-12)
            assert np.isnan(anis[count == 0]).all()
        np.testing.assert_allclose(df["anees"], df["sum_nees"] / df["count_nees"], rtol=1e-12)
        pooled = pooled_anis(df)
        for s, v in pooled.items():
            assert v == pytest.approx(df[f"sum_nis_{s}"].sum() / df[f"count_nis_{s}"].sum(), rel=1e-12)
            assert min(df[f"anis_{s}"]) <= v <= max(df[f"anis_{s}"])  # a weighted mean of the runs' ANIS
        assert pooled_anees(df) == pytest.approx(df["sum_nees"].sum() / df["count_nees"].sum(), rel=1e-12)
    assert list(pooled_anis(rows["sins"])) == ["mag", "depth", "usbl"]
    assert list(pooled_anis(rows["hmm"])) == ["depth", "usbl", "ahrs"]
    assert list(pooled_anis(rows["mains"])) == ["mag", "depth", "usbl", "model"]
    h, m = rows["hmm"], rows["mains"]
    assert np.isfinite(h["anis_ahrs"]).all() and np.isnan(h["anis_mag"]).all() and (h["count_nis_mag"] == 0).all()
    assert np.isfinite(m["anis_model"]).all() and np.isnan(m["anis_ahrs"]).all()
    assert {f: int(df["nees_dim"].iloc[0]) for f, df in rows.items()} == {"sins": 15, "hmm": 14, "mains": 17}


def test_pooling_refuses_mixed_rows(rows):
    both = pd.concat([rows["sins"], rows["sins"].assign(param_index=1)], ignore_index=True)
    with pytest.raises(ValueError, match=r"2 parameter vectors \(param_index \[0, 1\]\)"):
        pooled_anis(both)
    with pytest.raises(ValueError, match=r"\[14, 15\] degrees of freedom"):
        pooled_anees(pd.concat([rows["sins"], rows["hmm"]], ignore_index=True))
    with pytest.raises(ValueError, match="lacks the columns"):
        pooled_anis(rows["sins"].drop(columns=["sum_nis_usbl"]))
    with pytest.raises(ValueError, match="DataFrame"):
        pooled_anis([1, 2])


def test_stream_gaps():
    assert stream_gaps([0.0, 1.0, 2.0, 10.0, 11.0, 20.0]) == [(2.0, 8.0), (11.0, 9.0)]
    assert stream_gaps([0.0, 1.0, 4.0], min_gap_s=3.0) == []  # a gap must be longer than min_gap_s
    assert stream_gaps([]) == [] and stream_gaps([5.0]) == []
    with pytest.raises(ValueError, match="min_gap_s"):
        stream_gaps([0.0, 1.0], min_gap_s=0.0)


def _outage_spans(fig):
    return sorted({(round(p.get_x(), 6), round(p.get_width(), 6)) for ax in fig.axes for p in ax.patches
                   if p.get_label() in ("USBL outage", "USBL gap > 3 s")})


def test_plot_consistency_panels_outages_and_file(sins, hmm, tmp_path):
    fig = plot_consistency(sins, tmp_path / "c", formats=("png", "svg"), profile="paper")
    assert isinstance(fig, Figure) and len(fig.axes) == 5  # NEES, NEES per block, NIS mag, depth, usbl
    assert (tmp_path / "c.png").stat().st_size > 20_000 and (tmp_path / "c.svg").exists()
    titles = [ax.get_title() for ax in fig.axes]
    assert "NEES over the 15 error-state coordinates" in titles[0] and "magnetometer" in titles[2]
    assert all(ax.get_yscale() == "log" for ax in fig.axes)
    assert _outage_spans(fig) == [(20.0, 10.0)]  # from run.settings["outages"]
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "95% band of one sample" in legend and "USBL outage" in legend
    # a run without settings["outages"] (a replay) gets its USBL gaps shaded: last fix before to first after
    bare = dataclasses.replace(sins, settings={k: v for k, v in sins.settings.items() if k != "outages"})
    gaps = _outage_spans(plot_consistency(bare, blocks=False))
    assert len(gaps) == 1 and OUTAGE[0] - 1.5 <= gaps[0][0] <= OUTAGE[0] and gaps[0][1] >= OUTAGE[1]
    # two runs side by side: the shared sensors line up in rows, the rest below
    two = plot_consistency({"SINS": sins, "HMM": hmm})
    assert len(two.axes) == 10
    sins_titles = [two.axes[2 * r].get_title() for r in range(5)]
    hmm_titles = [two.axes[2 * r + 1].get_title() for r in range(5)]
    assert ["depth" in sins_titles[2], "USBL" in sins_titles[3], "magnetometer" in sins_titles[4]] == [True] * 3
    assert ["depth" in hmm_titles[2], "USBL" in hmm_titles[3], "AHRS" in hmm_titles[4]] == [True] * 3
    assert sins_titles[0].startswith("SINS\n") and hmm_titles[0].startswith("HMM\n")
    assert two.axes[4].get_ylim() == two.axes[5].get_ylim()  # a row shares its y range
    # a run without a truth (a replay without reference): "no samples" NEES panels, the time axis kept
    no_truth = dataclasses.replace(sins, nees=sins.nees.iloc[:0])
    fig = plot_consistency([sins, no_truth])
    assert [any("no samples" in t.get_text() for t in fig.axes[k].texts) for k in range(4)] == [False, True, False,
                                                                                                  True]
    fig.canvas.draw()
    assert all(any(t.get_text() for t in ax.get_xticklabels()) for ax in fig.axes[-2:])


def test_plot_consistency_draws_on_the_callers_axes_and_refuses_bad_input(sins):
    fig = Figure()
    axs = fig.subplots(4, 1)
    assert plot_consistency(sins, axes=axs, blocks=False) is fig
    with pytest.raises(ValueError, match="axes must be 5 matplotlib Axes"):
        plot_consistency(sins, axes=axs)
    for kw, match in ((dict(window_s=0.0), "window_s"), (dict(sensors=["gps"]), "sensors"),
                      (dict(outages="all"), "outages"), (dict(formats=("jpg",)), "formats")):
        with pytest.raises(ValueError, match=match):
            plot_consistency(sins, "unused" if "formats" in kw else None, **kw)
    with pytest.raises(ValueError, match="runs must be"):
        plot_consistency(42)


def test_the_figure_example_runs():
    result = doctest.testmod(plots_consistency)
    assert result.attempted >= 2 and result.failed == 0
