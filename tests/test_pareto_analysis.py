"""The Pareto front, its hypervolume, the optimiser comparison, the Spearman heuristics and their
figures (nanoauv.pareto_analysis, nanoauv.pareto_heuristics, nanoauv.plots_pareto)."""

from __future__ import annotations

import math
import time

import numpy as np
import pandas as pd
import pytest
from scipy.stats import mannwhitneyu, spearmanr

import nanoauv
from nanoauv import pareto_analysis as pa
from nanoauv import plots_pareto as pp
from nanoauv.pareto_heuristics import _bootstrap_spearman

OBJ = ["open:rms_position_error_m", "closed:max_tracking_error_m"]


def _brute_non_dominated(F):
    F = np.asarray(F, float)
    ok = np.isfinite(F).all(axis=1)
    out = np.zeros(len(F), bool)
    for i in range(len(F)):
        if not ok[i]:
            continue
        out[i] = not any(ok[j] and np.all(F[j] <= F[i]) and np.any(F[j] < F[i]) for j in range(len(F)))
    return out


@pytest.mark.parametrize("m", [2, 3, 4])
def test_non_dominated_matches_brute_force_with_ties_and_nan(m):
    rng = np.random.default_rng(m)
    for trial in range(20):
        F = rng.integers(0, 5, size=(60, m)).astype(float)  # a small grid: many ties and duplicates
        F[rng.random(60) < 0.1, rng.integers(0, m)] = np.nan
        F[rng.random(60) < 0.03, 0] = np.inf
        assert np.array_equal(pa.non_dominated(F), _brute_non_dominated(F)), trial
    dup = np.array([[1.0, 2.0], [1.0, 2.0], [2.0, 1.0], [2.0, 2.0]])
    assert pa.non_dominated(dup).tolist() == [True, True, True, False]  # equal points both kept
    assert pa.non_dominated(np.empty((0, 2))).tolist() == []
    assert pa.non_dominated([[np.nan, np.nan]]).tolist() == [False]


def _table(n=40, seed=0, crash_every=8):
    rng = np.random.default_rng(seed)
    df = pd.DataFrame({OBJ[0]: rng.lognormal(0, 0.5, n), OBJ[1]: rng.lognormal(0.5, 0.5, n)})
    df["crashed"] = np.arange(n) % crash_every == crash_every - 1
    df.loc[df["crashed"], OBJ[1]] = np.nan
    return df


def test_pareto_front_is_the_non_dominated_non_crashed_rows_sorted():
    df = _table()
    df.loc[3, "crashed"] = True  # crashed with both metrics finite: still left out
    front = pa.pareto_front(df, OBJ)
    ok = ~df["crashed"] & df[OBJ].notna().all(axis=1)
    want = df[ok].index[_brute_non_dominated(df.loc[ok, OBJ].to_numpy())]
    assert sorted(front.index) == sorted(want) and 3 not in front.index
    assert front[OBJ[0]].is_monotonic_increasing and front[OBJ[1]].is_monotonic_decreasing
    assert front.attrs["units"][OBJ[0]] == "m" and set(front.attrs["units"]) == set(front.columns)


@pytest.mark.parametrize("objectives, match", [
    (["open:rms_position_error_m"], "objectives must name at least 2"),
    ("open:rms_position_error_m", "objectives must name at least 2"),
    (["open:rms_position_error_m", "open:nope_m"], r"objectives: 'open:nope_m' is not a column.*allowed: "
                                                   r"open:rms_position_error_m, closed:max_tracking_error_m"),
    ([OBJ[0], OBJ[0]], "names a column twice"),
    ([1, 2], "objectives must be a sequence of column names"),
])
def test_bad_objectives_name_the_parameter_and_what_is_allowed(objectives, match):
    with pytest.raises(ValueError, match=match):
        pa.pareto_front(_table(), objectives)
    with pytest.raises(ValueError, match="df must be a pandas DataFrame"):
        pa.pareto_front(_table().to_dict(), OBJ)


def test_hypervolume_2d_hand_computed_cases():
    assert pa.hypervolume_2d([[1.0, 1.0]], [3.0, 2.0]) == 2.0
    assert pa.hypervolume_2d([[1, 3], [2, 1], [3, 3]], [4, 4]) == 7.0  # (4-1)*1 + (4-2)*2
    assert pa.hypervolume_2d([[1, 3], [1, 3], [2, 1]], [4, 4]) == 7.0  # a duplicate adds nothing
    assert pa.hypervolume_2d([[4.0, 1.0], [1.0, 5.0], [np.nan, 0.0]], [4, 4]) == 0.0  # on or beyond ref, NaN
    assert pa.hypervolume_2d(np.empty((0, 2)), [1, 1]) == 0.0
    assert pa.hypervolume_2d([[0.5, 0.5], [0.7, 0.7]], [1, 1]) == pytest.approx(0.25)  # dominated point ignored
    with pytest.raises(ValueError, match=r"F must be an array of shape \(n, 2\)"):
        pa.hypervolume_2d([[1, 2, 3]], [4, 4])
    with pytest.raises(ValueError, match="ref must be 2 finite numbers"):
        pa.hypervolume_2d([[1, 2]], [4, np.nan])


def test_hypervolume_2d_agrees_with_pymoo():
    from pymoo.indicators.hv import HV

    rng = np.random.default_rng(7)
    for trial in range(30):
        n = int(rng.integers(1, 60))
        F = rng.uniform(0, 1, size=(n, 2))
        if trial % 3 == 0:  # points on a front, with duplicates
            x = np.sort(rng.uniform(0, 1, n))
            F = np.column_stack([x, 1 - x ** rng.uniform(0.3, 3)])
            F = np.vstack([F, F[: n // 3]])
        ref = np.array([0.9, 1.1])  # some points beyond it
        inside = F[(F < ref).all(axis=1)]
        want = float(HV(ref_point=ref)(inside)) if len(inside) else 0.0
        assert pa.hypervolume_2d(F, ref) == pytest.approx(want, rel=1e-12, abs=1e-15), trial


def _pooled(optimizers=("mobo", "nsga2"), seeds=3, n=25):
    parts = []
    for k, o in enumerate(optimizers):
        for s in range(seeds):
            p = _table(n, seed=100 * k + s, crash_every=6)
            p[OBJ[0]] *= 1.0 + 0.3 * k  # the second optimiser finds worse vectors
            p["optimizer"], p["seed"], p["index"] = o, s, np.arange(n)[::-1]  # rows in reverse evaluation order
            parts.append(p)
    return pd.concat(parts, ignore_index=True)


def test_hypervolume_curves_are_monotone_prefix_hypervolumes():
    pool = _pooled()
    ref = pa.reference_point(pool, OBJ)
    curves = pa.hypervolume_curves(pool, OBJ, ref)
    assert list(curves.columns) == ["optimizer", "seed", "evaluations", "hypervolume"]
    assert curves.attrs["units"]["hypervolume"] == "m^2"
    assert len(curves) == len(pool)
    for (o, s), g in curves.groupby(["optimizer", "seed"]):
        assert g["evaluations"].tolist() == list(range(1, 26))
        assert np.all(np.diff(g["hypervolume"].to_numpy()) >= 0)
        study = pool[(pool.optimizer == o) & (pool.seed == s)].sort_values("index")
        ok = ~study["crashed"].to_numpy()
        F = study[OBJ].to_numpy()
        for k in (1, 7, 25):  # the hypervolume of the first k evaluations in index order, crashes left out
            assert g["hypervolume"].iloc[k - 1] == pytest.approx(pa.hypervolume_2d(F[:k][ok[:k]], ref))
    assert (curves["hypervolume"] > 0).all()  # with the reference rule, every study's first point counts
    one = pa.hypervolume_curves(pool[(pool.optimizer == "mobo") & (pool.seed == 0)], OBJ, ref, by=())
    assert list(one.columns) == ["evaluations", "hypervolume"]
    with pytest.raises(ValueError, match=r"by: \['run'\] not columns"):
        pa.hypervolume_curves(pool, OBJ, ref, by=("run",))
    with pytest.raises(ValueError, match="ref must be 2 finite numbers"):
        pa.hypervolume_curves(pool, OBJ, [1.0])


def test_hypervolume_curves_of_three_objectives_use_pymoo():
    from pymoo.indicators.hv import HV

    rng = np.random.default_rng(3)
    objs = [*OBJ, "open:rms_yaw_error_deg"]
    df = pd.DataFrame(rng.uniform(0, 1, size=(15, 3)), columns=objs).assign(crashed=False)
    ref = np.array([1.1, 1.1, 1.1])
    curves = pa.hypervolume_curves(df, objs, ref, by=None)
    assert curves["hypervolume"].iloc[-1] == pytest.approx(float(HV(ref_point=ref)(df[objs].to_numpy())))
    assert curves.attrs["units"]["hypervolume"] == "m*m*deg"


def test_reference_point_is_the_worst_non_crashed_value_plus_ten_percent():
    df = pd.DataFrame({OBJ[0]: [1.0, 4.0, 100.0], OBJ[1]: [5.0, 2.0, 1.0], "crashed": [False, False, True]})
    assert pa.reference_point(df, OBJ).tolist() == pytest.approx([4.4, 5.5])
    assert pa.reference_point(df, OBJ, margin=0.0).tolist() == [4.0, 5.0]
    with pytest.raises(ValueError, match="margin must be a finite number >= 0"):
        pa.reference_point(df, OBJ, margin=-1)
    with pytest.raises(ValueError, match="no evaluation without a crash"):
        pa.reference_point(df.assign(crashed=True), OBJ)


def test_compare_final_hypervolume_is_scipys_mann_whitney_at_equal_budget():
    pool = _pooled(seeds=5)
    curves = pa.hypervolume_curves(pool, OBJ, pa.reference_point(pool, OBJ))
    res = pa.compare_final_hypervolume(curves, "mobo", "nsga2")
    final = curves[curves.evaluations == 25].set_index(["optimizer", "seed"])["hypervolume"]
    want = mannwhitneyu(final["mobo"].to_numpy(), final["nsga2"].to_numpy(), alternative="two-sided")
    assert (res["n_a"], res["n_b"], res["evaluations"]) == (5, 5, 25)
    assert res["U"] == want.statistic and res["p"] == pytest.approx(want.pvalue)
    assert res["median_a"] == pytest.approx(np.median(final["mobo"]))
    assert res["median_a"] > res["median_b"]  # the second optimiser's vectors are worse
    at10 = pa.compare_final_hypervolume(curves, "mobo", "nsga2", evaluations=10)
    assert at10["hypervolume_a"] == curves[(curves.evaluations == 10) & (curves.optimizer == "mobo")][
        "hypervolume"].tolist()
    short = curves[~((curves.optimizer == "nsga2") & (curves.seed == 0) & (curves.evaluations > 20))]
    assert pa.compare_final_hypervolume(short, "mobo", "nsga2")["evaluations"] == 20  # the fewest of any study
    with pytest.raises(ValueError, match="a: 'bo' is not a optimizer of curves; allowed: 'mobo', 'nsga2'"):
        pa.compare_final_hypervolume(curves, "bo", "nsga2")
    with pytest.raises(ValueError, match=r"evaluations must be a whole number in \[1, 25\]"):
        pa.compare_final_hypervolume(curves, "mobo", "nsga2", evaluations=26)
    with pytest.raises(ValueError, match="a and b must differ"):
        pa.compare_final_hypervolume(curves, "mobo", "mobo")


def test_the_bootstrap_replicates_are_the_spearman_of_each_resample():
    rng = np.random.default_rng(11)
    x = rng.integers(0, 6, 40).astype(float)  # heavy ties, made heavier by resampling
    y = x + rng.integers(0, 4, 40)
    draws = rng.integers(0, 40, size=(60, 40))
    reps = _bootstrap_spearman(x, y, draws)
    want = [spearmanr(x[d], y[d]).statistic for d in draws]
    assert reps == pytest.approx(want, rel=1e-12, abs=1e-12)
    const = _bootstrap_spearman(np.array([1.0, 2.0, 3.0]), np.array([1.0, 2.0, 3.0]), np.zeros((1, 3), int))
    assert np.isnan(const[0])  # a resample of one row repeated has no rank correlation


def _bivariate(n, r, seed):
    rng = np.random.default_rng(seed)
    z = rng.multivariate_normal([0, 0], [[1, r], [r, 1]], size=n)
    return pd.DataFrame({"a1": z[:, 0], OBJ[0]: z[:, 1]})


def test_spearman_interval_covers_the_true_rho_and_shrinks_with_n():
    r = 0.6
    true = 6 / math.pi * math.asin(r / 2)  # Spearman's rho of a bivariate normal
    # coverage over 200 fixed-seed samples of 80 rows: 0.95 nominal (binomial sd 0.015)
    hits = 0
    for s in range(200):
        row = pa.spearman_table(_bivariate(80, r, seed=s), "a1", OBJ[0], n_boot=1000, seed=s).iloc[0]
        assert row.lo <= row.rho <= row.hi
        hits += row.lo < true < row.hi
    assert 0.90 <= hits / 200 <= 0.99
    widths = []
    for n in (60, 240, 960):
        row = pa.spearman_table(_bivariate(n, r, seed=1000 + n), ["a1"], [OBJ[0]], n_boot=2000, seed=0).iloc[0]
        assert row.n == n
        widths.append(row.hi - row.lo)
    assert widths[0] > 1.5 * widths[1] > 2.25 * widths[2]  # about 1/sqrt(n): halves per 4x the rows
    df = _bivariate(100, r, seed=5)
    assert pa.spearman_table(df, "a1", OBJ[0], n_boot=300).iloc[0].p == pytest.approx(
        spearmanr(df["a1"], df[OBJ[0]]).pvalue)


def test_spearman_table_rows_seed_and_degenerate_pairs():
    df = _bivariate(120, 0.3, seed=2).assign(crashed=False)
    df.loc[:9, "crashed"] = True
    df.loc[10:14, OBJ[0]] = np.nan
    df["open:rms_current_error_m_s"] = np.nan  # a state this filter lacks
    df["open:flat_m"] = 1.0
    tab = pa.spearman_table(df, ["a1"], [OBJ[0], "open:rms_current_error_m_s", "open:flat_m", "a1"], n_boot=200)
    assert list(tab.columns) == ["x", "y", "rho", "lo", "hi", "p", "n"]
    assert tab["y"].tolist() == [OBJ[0], "open:rms_current_error_m_s", "open:flat_m"]  # (a1, a1) skipped
    assert tab["n"].tolist() == [105, 0, 110]
    assert tab.iloc[1:][["rho", "lo", "hi", "p"]].isna().all().all()
    ok = ~df.crashed & df[OBJ[0]].notna()
    assert tab.iloc[0].rho == pytest.approx(spearmanr(df.a1[ok], df[OBJ[0]][ok]).statistic)
    again = pa.spearman_table(df, ["a1"], [OBJ[0]], n_boot=200)
    other = pa.spearman_table(df, ["a1"], [OBJ[0]], n_boot=200, seed=1)
    assert again.iloc[0].lo == tab.iloc[0].lo and other.iloc[0].lo != tab.iloc[0].lo
    for kw, match in [({"n_boot": 0}, "n_boot must be a whole number >= 1"), ({"seed": -1}, "seed must be"),
                      ({"level": 1.0}, r"level must be a number in \(0, 1\)")]:
        with pytest.raises(ValueError, match=match):
            pa.spearman_table(df, ["a1"], [OBJ[0]], **kw)
    with pytest.raises(ValueError, match="y_cols: 'closed:x_m' is not a column"):
        pa.spearman_table(df, ["a1"], ["closed:x_m"])


def test_spearman_table_is_fast():
    rng = np.random.default_rng(0)
    cols = [f"open:m{i}_m" for i in range(12)]
    df = pd.DataFrame(rng.normal(size=(500, 17)), columns=[f"a{i}" for i in range(1, 6)] + cols)
    t = time.perf_counter()
    tab = pa.spearman_table(df, [f"a{i}" for i in range(1, 6)], cols, n_boot=2000)
    assert len(tab) == 60
    assert time.perf_counter() - t < 15.0  # about 1 s on 2 shared cores


def _study(n=150, seed=0, filter="sins"):
    """a4 drives the OL position error, which drives the CL tracking error; a1..a3, a5 do nothing."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(-2, 2, size=(n, 5))
    df = pd.DataFrame(a, columns=[f"a{i}" for i in range(1, 6)]).assign(crashed=False, filter=filter)
    df["open:rms_position_error_m"] = np.exp(0.5 * a[:, 3] + rng.normal(0, 0.3, n))
    df["open:rms_yaw_error_deg"] = np.exp(rng.normal(0, 0.5, n))
    df["open:rms_current_error_m_s"] = np.nan
    df["open:max_tracking_error_m"] = 0.2  # OL tracking: not the filter's, left out of (a)
    df["closed:max_tracking_error_m"] = 3 * df["open:rms_position_error_m"] + rng.normal(0, 0.3, n)
    df["closed:rms_tracking_error_m"] = rng.lognormal(0, 0.3, n)
    df.loc[df.index[::10], "crashed"] = True
    return df


def test_heuristics_tables_and_markdown_follow_the_numbers():
    df = pd.concat([_study(), _study(seed=1, filter="hmm")], ignore_index=True)
    h = pa.heuristics(df, "sins", n_boot=500)
    assert (h.filter, h.evaluations, h.crashed) == ("sins", 150, 15)
    assert set(h.tracking["x"]) == {"open:rms_position_error_m", "open:rms_yaw_error_deg"}
    assert set(h.tracking["y"]) == set(pa.TRACKING_COLUMNS)
    assert set(h.tuning["x"]) == {f"a{i}" for i in range(1, 6)} and (h.tuning["n"] == 135).all()
    assert "open:rms_current_error_m_s" not in set(h.tuning["y"])  # NaN for this filter
    a4 = h.tuning.set_index(["x", "y"]).loc[("a4", "closed:max_tracking_error_m")]
    assert a4.lo > 0
    md = pa.heuristics_markdown([h, pa.heuristics(df, "hmm", n_boot=200)])
    for i, name in enumerate(pa.TUNING_NAMES["sins"], start=1):
        assert f"- a{i} ({name}):" in md
    for i, name in enumerate(pa.TUNING_NAMES["hmm"], start=1):
        assert f"- a{i} ({name}):" in md
    assert (f"- a4 (Q_b_g): lower a4 goes with lower CL max tracking error: ρ = {a4.rho:.2f} "
            f"[{a4.lo:.2f}, {a4.hi:.2f}], n = 135") in md
    assert "lower OL RMS position error goes with lower CL max tracking error" in md
    assert "No open-loop metric goes with the CL RMS tracking error: every 95 % interval includes 0." in md
    assert "### SINS" in md and "### HMM" in md and "135 of 150 evaluations without a crash" in md
    assert "**" in md and "| OL RMS yaw error (deg) |" in md


def test_heuristics_bad_input():
    df = _study()
    with pytest.raises(ValueError, match="filter must be one of 'sins', 'hmm', 'mains'"):
        pa.heuristics(df, "ekf")
    with pytest.raises(ValueError, match="filter: df has no rows of 'mains'; its filters: sins"):
        pa.heuristics(df, "mains")
    with pytest.raises(ValueError, match=r"tuning parameters \['a5'\]"):
        pa.heuristics(df.drop(columns="a5"), "sins")
    with pytest.raises(ValueError, match="none of the closed-loop tracking errors"):
        pa.heuristics(df.drop(columns=list(pa.TRACKING_COLUMNS)), "sins")
    with pytest.raises(ValueError, match="results must be one or more Heuristics"):
        pa.heuristics_markdown([])


def test_every_filter_has_tuning_names():
    assert set(pa.TUNING_NAMES) == set(nanoauv.FILTERS)
    assert all(len(v) == 5 for v in pa.TUNING_NAMES.values())


def test_metric_units_and_labels():
    assert pa.metric_unit("closed:rms_accel_bias_error_m_s2") == "m/s^2"
    assert pa.metric_unit("open:rms_current_error_m_s") == "m/s"
    assert pa.metric_unit("open:rms_gyro_bias_error_deg_h") == "deg/h"
    assert pa.metric_label("open:rms_velocity_error_m_s") == "OL RMS velocity error (m/s)"
    assert pa.metric_label("closed:new_thing_m") == "CL new thing (m)"


def _png(path):
    with open(path, "rb") as f:
        return f.read(8) == b"\x89PNG\r\n\x1a\n"


def test_plot_pareto_draws_front_marks_and_crashes(tmp_path):
    df = _table(60, seed=3)
    df[OBJ[0]] *= np.geomspace(1, 100, 60)  # more than two decades: a log x axis
    df[OBJ[1]] = df[OBJ[1]].where(df[OBJ[1]].isna(), np.random.default_rng(1).uniform(1.0, 5.0, 60))  # linear y
    df.loc[5, [OBJ[0], OBJ[1]]] = [np.nan, 2.0]  # crashed in open loop, a closed-loop value
    df.loc[5, "crashed"] = True
    front = pa.pareto_front(df, OBJ)
    fig = pp.plot_pareto(df, front, tmp_path / "pareto.png", formats=["png"], filter="sins", profile="paper",
                         marks={"nominal": df.iloc[0], "CL-optimal (single-objective BO)": (2.0, 1.0),
                                "OL-optimal (single-objective BO)": df.iloc[7]})
    assert _png(tmp_path / "pareto.png")
    ax = fig.axes[0]
    labels = [t.get_text() for t in fig.legends[0].texts]
    n_ok = int((~df.crashed & df[OBJ].notna().all(axis=1)).sum())
    assert labels[0] == f"evaluations ({n_ok})"
    assert f"Pareto front ({len(front)} vectors)" in labels
    assert any(lab.startswith("nominal (") for lab in labels)
    assert "OL-optimal (single-objective BO) (crashed: not drawn)" in labels  # row 7 crashed
    crashed = int(df.crashed.sum())
    assert f"crashed in a loop: {crashed} of 60 ({crashed - 1} in the top strip at their x, 1 in the right " \
           "strip at their y)" in labels
    assert ax.get_xscale() == "log" and ax.get_yscale() == "linear"
    step = next(ln for ln in ax.lines if ln.get_label().startswith("Pareto front"))
    assert step.get_drawstyle() == "steps-post" and len(step.get_xdata()) == len(front)
    assert len(ax.child_axes) == 2  # the two crash strips
    assert len(ax.collections) == 1 and len(ax.collections[0].get_offsets()) == n_ok
    with pytest.raises(ValueError, match="objectives must name exactly 2 columns"):
        pp.plot_pareto(df.assign(**{"open:rms_yaw_error_deg": 1.0}), objectives=[*OBJ, "open:rms_yaw_error_deg"])
    with pytest.raises(ValueError, match=r"marks\['x'\] must be \(x, y\)"):
        pp.plot_pareto(df, marks={"x": 3.0})


def test_plot_hypervolume_and_correlations(tmp_path):
    pool = _pooled(seeds=4)
    curves = pa.hypervolume_curves(pool, OBJ, pa.reference_point(pool, OBJ))
    fig = pp.plot_hypervolume(curves, tmp_path / "hv", formats=["png"], filter="sins")
    assert _png(tmp_path / "hv.png")
    ax = fig.axes[0]
    res = pa.compare_final_hypervolume(curves, "mobo", "nsga2")
    assert f"Mann-Whitney U = {res['U']:g}, p = {res['p']:.3g}" in ax.get_title()
    assert [ln.get_label() for ln in ax.lines] == ["mobo, median of 4 seeds", "nsga2, median of 4 seeds"]
    final = curves[curves.evaluations == 25].groupby("optimizer")["hypervolume"].median()
    assert ax.lines[0].get_ydata()[-1] == pytest.approx(final["mobo"])
    assert len(ax.collections) == 2  # the interquartile bands
    assert pp.plot_hypervolume(curves, comparison=False).axes[0].get_title() == ""

    h = pa.heuristics(_study(), "sins", n_boot=200)
    fig = pp.plot_correlations(h.tuning, tmp_path / "corr.png", formats=["png"], filter="sins")
    assert _png(tmp_path / "corr.png")
    ax = fig.axes[0]
    assert len(ax.images) == 1 and ax.images[0].get_array().shape == (5, len(set(h.tuning["y"])))
    texts = [t.get_text() for t in ax.texts]
    assert len(texts) == int(h.tuning["rho"].notna().sum())
    assert sum(t.endswith("*") for t in texts) == int(((h.tuning.lo > 0) | (h.tuning.hi < 0)).sum())
    assert [t.get_text() for t in ax.get_yticklabels()][3] == "a4 (Q_b_g)"
    with pytest.raises(ValueError, match=r"table lacks the columns \['lo', 'hi'\]"):
        pp.plot_correlations(h.tuning.drop(columns=["lo", "hi"]))
