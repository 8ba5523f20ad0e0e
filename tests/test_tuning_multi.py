"""Tests of the multi-objective optimisers (nanoauv.tuning.mobo, nsga2, multi) on synthetic
2-objective functions in 5-D (no simulator)."""

from __future__ import annotations

import numpy as np
import pytest

from nanoauv.tuning import (
    MULTI_OPTIMIZERS,
    NSGA2,
    OPTIMIZERS,
    MultiObjectiveBO,
    MultiObjectiveOptimizer,
    RandomSearch,
    make_multi_optimizer,
)
from nanoauv.tuning.mobo import augmented_chebyshev, simplex_weights
from nanoauv.tuning.multi import non_dominated

PARAMS = ["a1", "a2", "a3", "a4", "a5"]
REF = (1.1, 10.0)  # hypervolume reference point of ZDT1 (shifted by SHIFT in both objectives)
SHIFT = 0.01  # keeps both objectives positive (the log transform's domain)
FAST = {"n_candidates": 256, "n_local": 64, "n_polish": 1}  # cheaper acquisition for the logic tests


def unit(X):
    return (np.atleast_2d(X) + 3.0) / 6.0


def zdt1(X):
    """ZDT1 (Zitzler, Deb & Thiele 2000) on [-3, 3]^5 scaled to the unit cube, + SHIFT.

    Pareto set u2 = .. = u5 = 0, front f2 = 1 - sqrt(f1) (before the shift)."""
    U = unit(X)
    f1 = U[:, 0]
    h = 1.0 + 9.0 * U[:, 1:].mean(axis=1)
    return np.c_[f1, h * (1.0 - np.sqrt(f1 / h))] + SHIFT


def zdt2(X):
    """ZDT2: the concave front f2 = 1 - f1^2, + SHIFT."""
    U = unit(X)
    f1 = U[:, 0]
    h = 1.0 + 9.0 * U[:, 1:].mean(axis=1)
    return np.c_[f1, h * (1.0 - (f1 / h) ** 2)] + SHIFT


def plain(fn):
    def outcome(X):
        return fn(X), np.zeros(len(np.atleast_2d(X))), np.zeros(len(np.atleast_2d(X)), dtype=bool)

    return outcome


def crashy(X):
    """ZDT1 that crashes for u1 < 1/3 (a1 < -1) and has g = 0.8 - u1 - u2 (g_max = 0: u1 + u2 >= 0.8)."""
    U = unit(X)
    crashed = U[:, 0] < 1.0 / 3.0
    F = np.where(crashed[:, None], np.nan, zdt1(X))
    g = np.where(crashed, np.nan, 0.8 - U[:, 0] - U[:, 1])
    return F, g, crashed


def run(opt, fn, n=None, batch=1):
    n = opt.budget if n is None else n
    while opt.n_told < n:
        X = opt.ask(min(batch, opt.available, n - opt.n_told))
        F, g, c = fn(X)
        opt.tell(X, F, g, c)
    return opt


def trace(opt, fn, n, batch=1):
    xs = []
    while opt.n_told < n:
        X = opt.ask(min(batch, opt.available, n - opt.n_told))
        xs.append(X)
        F, g, c = fn(X)
        opt.tell(X, F, g, c)
    return np.vstack(xs)


def random_hv(seed, n, fn):
    X = RandomSearch(budget=n, seed=seed).ask(n)
    opt = MultiObjectiveBO(budget=n, seed=seed, y_transform=None)
    opt.tell(X, fn(X))
    return opt.hypervolume(REF)


def true_hv():
    """Hypervolume below REF of ZDT1's true front f2 = 1 - sqrt(f1), f1 in [0, 1], shifted by SHIFT."""
    s, (r1, r2) = SHIFT, REF
    return (r2 - 1.0 - s) + 2.0 / 3.0 + (r1 - 1.0 - s) * (r2 - s)


FACTORIES = {
    "mobo": lambda s, **kw: MultiObjectiveBO(budget=30, seed=s, **FAST, **kw),
    "nsga2": lambda s, **kw: NSGA2(budget=30, seed=s, pop_size=6, **kw),
}


# ---------------------------------------------------------------------- performance
def test_mobo_reaches_a_larger_hypervolume_than_random_search_on_zdt1():
    seeds = range(3)
    runs = [run(MultiObjectiveBO(budget=60, seed=s), plain(zdt1)) for s in seeds]
    mobo = [opt.hypervolume(REF) for opt in runs]
    rand = [random_hv(s, 60, zdt1) for s in seeds]
    for opt in runs:  # the min_distance guard: no point is evaluated twice
        X = opt.history[PARAMS].to_numpy()
        assert len(np.unique(X, axis=0)) == len(X)
    assert min(mobo) > max(rand), (mobo, rand)
    assert np.median(mobo) > 0.98 * true_hv(), (mobo, true_hv())  # (random: ~0.78)


# ---------------------------------------------------------------------- protocol
@pytest.mark.parametrize("name", sorted(FACTORIES))
def test_proposals_stay_in_custom_bounds(name):
    bounds = [(0.0, 1.0), (-2.0, 5.0), (10.0, 20.0)]
    opt = FACTORIES[name](1, bounds=bounds)

    def f(X):
        X = np.atleast_2d(X)
        F = np.c_[(X[:, 0] - 0.3) ** 2 + 0.1, (X[:, 1] - 1.0) ** 2 + (X[:, 2] - 15.0) ** 2 + 0.1]
        return F, np.zeros(len(X)), np.zeros(len(X), dtype=bool)

    X = trace(opt, f, 20, batch=3)
    lo, hi = np.array(bounds).T
    assert X.shape == (20, 3) and np.all(X >= lo) and np.all(X <= hi)
    assert len(np.unique(X.round(12), axis=0)) == 20


@pytest.mark.parametrize("name", sorted(FACTORIES))
def test_same_seed_same_proposals(name):
    a = trace(FACTORIES[name](7, g_max=0.0), crashy, 18, batch=2)
    b = trace(FACTORIES[name](7, g_max=0.0), crashy, 18, batch=2)
    c = trace(FACTORIES[name](8, g_max=0.0), crashy, 18, batch=2)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def _replay(fresh, h, batch):
    """Tell stored rows as run_study does: complete batches, then the stored part of the last one."""
    X = h[PARAMS].to_numpy(float)
    F = h[["f1", "f2"]].to_numpy(float)
    for i in range(0, len(h), batch):
        j = min(i + batch, len(h))
        fresh.tell(X[i:j], F[i:j], h["g"].to_numpy()[i:j], h["crashed"].to_numpy()[i:j])


@pytest.mark.parametrize("name", sorted(FACTORIES))
@pytest.mark.parametrize(("n_done", "batch"), [(13, 1), (15, 3), (16, 3)])
def test_replayed_history_gives_the_same_future(name, n_done, batch):
    """Telling the stored evaluations to a fresh optimiser reproduces its next proposals bit for bit."""
    ref = FACTORIES[name](4, g_max=0.0)
    xs = trace(ref, crashy, n_done + 6, batch=batch)
    fresh = FACTORIES[name](4, g_max=0.0)
    h = ref.history.iloc[:n_done]
    k = n_done % batch  # stored members of an interrupted batch
    _replay(fresh, h.iloc[: n_done - k], batch)
    if k:  # the interrupted batch is re-proposed, its stored members told, the rest evaluated
        X = fresh.ask(min(batch, fresh.available))
        np.testing.assert_array_equal(X[:k], h[PARAMS].to_numpy(float)[n_done - k :])
        _replay(fresh, h.iloc[n_done - k :], batch)
        F, g, c = crashy(X[k:])
        fresh.tell(X[k:], F, g, c)
        np.testing.assert_array_equal(np.vstack([X, trace(fresh, crashy, n_done + 6, batch=batch)]), xs[n_done - k :])
    else:
        np.testing.assert_array_equal(trace(fresh, crashy, n_done + 6, batch=batch), xs[n_done:])


def test_tell_grouping_does_not_matter():
    ref = FACTORIES["mobo"](2)
    trace(ref, plain(zdt2), 16)
    a, b = FACTORIES["mobo"](2), FACTORIES["mobo"](2)
    h = ref.history
    X, F = h[PARAMS].to_numpy(float), h[["f1", "f2"]].to_numpy(float)
    a.tell(X, F)
    for i in range(len(X)):
        b.tell(X[i], F[i])
    np.testing.assert_array_equal(a.ask(2), b.ask(2))


def test_mobo_weights_depend_on_the_state_only():
    opt = FACTORIES["mobo"](3)
    w = opt.weights(12, 1)
    np.testing.assert_array_equal(w, FACTORIES["mobo"](3).weights(12, 1))
    assert w.shape == (2,) and abs(w.sum() - 1.0) < 1e-12 and np.all(w >= 0)
    assert not np.allclose(w, opt.weights(12, 0))
    # uniform on the simplex: the first weight of a flat Dirichlet(1, 1) is U(0, 1)
    first = np.array([simplex_weights(np.random.default_rng(s), 2)[0] for s in range(2000)])
    assert abs(first.mean() - 0.5) < 0.02 and abs(np.mean(first < 0.25) - 0.25) < 0.03


def test_augmented_chebyshev():
    Y = np.array([[0.2, 0.8], [0.5, 0.5], [1.0, 0.0]])
    lam = np.array([0.25, 0.75])
    np.testing.assert_allclose(augmented_chebyshev(Y, lam), [0.6 + 0.05 * 0.65, 0.375 + 0.05 * 0.5, 0.25 + 0.05 * 0.25])


# ---------------------------------------------------------------------- crashes and the constraint
@pytest.mark.parametrize("name", sorted(FACTORIES))
def test_crashes_and_infeasible_points_are_never_on_the_front(name):
    opt = run(FACTORIES[name](0, g_max=0.0), crashy, 30, batch=2)
    h = opt.history
    assert h["crashed"].any() and (~h["feasible"] & ~h["crashed"]).any()
    f = opt.front
    assert len(f) > 0 and not f["crashed"].any() and f["feasible"].all() and (f["g"] <= 0.0).all()
    assert h.loc[h["crashed"], ["f1", "f2"]].isna().all().all()
    # the front is exactly the non-dominated feasible set
    feas = h[h["feasible"]]
    nd = feas[non_dominated(feas[["f1", "f2"]].to_numpy())]
    assert sorted(nd["index"]) == sorted(f["index"])


def test_mobo_avoids_the_crash_region_and_the_infeasible_region():
    opt = run(MultiObjectiveBO(budget=45, seed=0, g_max=0.0, **FAST), crashy)
    h = opt.history.iloc[opt.n_initial :]
    # uniform sampling crashes 33 % of the time and is feasible 56 % of the time
    assert h["crashed"].mean() < 0.15, h["crashed"].mean()
    assert h["feasible"].mean() > 0.75, h["feasible"].mean()


def test_nsga2_selects_away_from_crashes():
    opt = run(NSGA2(budget=100, seed=0, pop_size=20, g_max=0.0), crashy)
    h = opt.history
    first, later = h.iloc[:20], h.iloc[20:]  # the random initial population, generations 2-5
    assert later["crashed"].mean() < 0.5 * first["crashed"].mean()
    assert later["feasible"].mean() > first["feasible"].mean() + 0.1


def test_all_crashed_start_still_proposes():
    opt = MultiObjectiveBO(budget=20, seed=0, **FAST)
    X = opt.ask(opt.n_initial)
    opt.tell(X, np.full((len(X), 2), np.nan), crashed=True)
    x = opt.ask()
    assert x.shape == (1, 5) and opt.front.empty and opt.hypervolume(REF) == 0.0
    n = NSGA2(budget=20, seed=0, pop_size=4)
    X = n.ask(4)
    n.tell(X, np.full((4, 2), np.nan))  # non-finite F counts as a crash
    assert n.history["crashed"].all() and n.generation == 1 and n.ask(4).shape == (4, 5)


# ---------------------------------------------------------------------- results
def test_history_front_and_hypervolume():
    opt = MultiObjectiveBO(budget=10, seed=0, y_transform=None, objective_names=("pos_m", "track_m"))
    X = np.zeros((5, 5))
    X[:, 0] = np.linspace(-1, 1, 5)
    F = np.array([[0.2, 0.8], [0.5, 0.5], [0.6, 0.6], [0.5, 0.5], [np.nan, 0.1]])
    opt.tell(X, F)
    h = opt.history
    assert list(h.columns) == ["index", *PARAMS, "pos_m", "track_m", "g", "crashed", "feasible", "on_front"]
    assert h["on_front"].tolist() == [True, True, False, True, False]
    assert h["crashed"].tolist() == [False] * 4 + [True]
    assert opt.front["index"].tolist() == [0, 1, 3]  # sorted by the first objective, duplicates kept
    assert opt.best is None
    # HV of {(0.2, 0.8), (0.5, 0.5)} below (1, 1): 0.16 + 0.25 - 0.1
    assert opt.hypervolume((1.0, 1.0)) == pytest.approx(0.31, abs=1e-12)
    np.testing.assert_allclose(opt.hypervolume_curve((1.0, 1.0)), [0.16, 0.31, 0.31, 0.31, 0.31], atol=1e-12)
    assert opt.config()["objective_names"] == ["pos_m", "track_m"]


@pytest.mark.parametrize("name", sorted(FACTORIES))
def test_hypervolume_curve_is_the_hypervolume_of_each_prefix(name):
    opt = run(FACTORIES[name](6, g_max=0.0), crashy, 24, batch=4)
    curve = opt.hypervolume_curve(REF)
    assert curve.shape == (24,) and np.all(np.diff(curve) >= 0) and curve[-1] > 0
    assert curve[-1] == pytest.approx(opt.hypervolume(REF), rel=1e-12)
    k = 11
    h = opt.history.iloc[:k]
    part = MultiObjectiveBO(budget=24, seed=0, g_max=0.0)
    part.tell(h[PARAMS].to_numpy(float), h[["f1", "f2"]].to_numpy(float), h["g"].to_numpy(), h["crashed"].to_numpy())
    assert curve[k - 1] == pytest.approx(part.hypervolume(REF), rel=1e-12)


def test_non_dominated_matches_brute_force():
    rng = np.random.default_rng(0)
    F = np.round(rng.uniform(size=(60, 3)), 1)  # ties and duplicates
    brute = [not any(np.all(F[j] <= F[i]) and np.any(F[j] < F[i]) for j in range(60)) for i in range(60)]
    assert non_dominated(F).tolist() == brute


# ---------------------------------------------------------------------- registry and bad input
def test_registry():
    assert set(MULTI_OPTIMIZERS) == {"mobo", "nsga2"} and set(OPTIMIZERS) == {"bo", "pso", "random"}
    for name, cls in MULTI_OPTIMIZERS.items():
        opt = make_multi_optimizer(name, budget=12, seed=0)
        assert isinstance(opt, cls) and isinstance(opt, MultiObjectiveOptimizer) and cls.name == name
    with pytest.raises(ValueError, match=r"optimizer must be one of \['mobo', 'nsga2'\], got 'bo'"):
        make_multi_optimizer("bo")


@pytest.mark.parametrize("name", sorted(FACTORIES))
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_objectives": 1}, "n_objectives must be an integer >= 2"),
        ({"n_objectives": 2.0}, "n_objectives must be an integer >= 2"),
        ({"objective_names": ("a",)}, "objective_names must be 2 non-empty strings"),
        ({"objective_names": ("x", "x")}, "objective_names must be distinct"),
        ({"objective_names": ("g", "f")}, "objective_names may not use"),
        ({"objective_names": "ab"}, "objective_names must be a sequence"),
    ],
)
def test_bad_constructor_arguments(name, kwargs, match):
    with pytest.raises(ValueError, match=match):
        FACTORIES[name](0, **kwargs)


def test_bad_specific_arguments():
    with pytest.raises(ValueError, match="pop_size must be an integer >= 2"):
        NSGA2(pop_size=1)
    with pytest.raises(ValueError, match="pop_size must be a positive integer"):
        NSGA2(pop_size=0)
    with pytest.raises(ValueError, match="y_transform must be one of"):
        MultiObjectiveBO(y_transform="sqrt")
    with pytest.raises(ValueError, match="rho must be a finite number >= 0"):
        MultiObjectiveBO(rho=-0.1)
    with pytest.raises(ValueError, match=r"min_distance must be a number in \[0, 1\)"):
        MultiObjectiveBO(min_distance=1.5)
    with pytest.raises(ValueError, match="liar must be one of"):  # the BO's own checks still apply
        MultiObjectiveBO(liar="median")


def test_config_describes_the_optimiser():
    cfg = MultiObjectiveBO(budget=40, seed=3, g_max=1.0).config()
    assert cfg["class"] == "MultiObjectiveBO" and cfg["acquisition"] == "parego" and cfg["y_transform"] == "log"
    assert cfg["n_objectives"] == 2 and cfg["rho"] == 0.05 and cfg["n_initial"] == 11 and cfg["g_max"] == 1.0
    assert "cmes_samples" not in cfg
    cfg = NSGA2(budget=40, seed=3).config()
    assert cfg["class"] == "NSGA2" and cfg["pop_size"] == 10 and cfg["objective_names"] == ["f1", "f2"]


def test_docstring_examples_run():
    import doctest

    from nanoauv import tuning
    from nanoauv.tuning import mobo, multi, nsga2

    for module in (tuning, multi, mobo, nsga2):
        result = doctest.testmod(module)
        assert result.attempted >= 1 and result.failed == 0, module.__name__


@pytest.mark.parametrize("name", sorted(FACTORIES))
def test_bad_tell(name):
    opt = FACTORIES[name](0)
    X = opt.ask(2)
    with pytest.raises(ValueError, match=r"F must have shape \(2,\) for one point or \(n, 2\) = \(2, 2\)"):
        opt.tell(X, [1.0, 2.0])
    with pytest.raises(ValueError, match=r"F must have shape"):
        opt.tell(X, np.ones((2, 3)))
    with pytest.raises(ValueError, match="F must be numeric"):
        opt.tell(X, [["a", "b"], ["c", "d"]])
    with pytest.raises(ValueError, match="x must have shape"):
        opt.tell(X[:, :3], np.ones((2, 2)))
    with pytest.raises(ValueError, match="ref must be 2 finite numbers"):
        opt.hypervolume((1.0,))
    assert opt.n_told == 0


def test_log_transform_needs_positive_objectives():
    opt = MultiObjectiveBO(budget=5, seed=0)
    x = opt.ask()
    with pytest.raises(ValueError, match="F must be positive with y_transform='log'"):
        opt.tell(x, [0.0, 1.0])
    opt.tell(x, [np.nan, 1.0])  # a crash needs no positive objectives
    assert opt.n_told == 1 and opt.history["crashed"].all()


def test_nsga2_rejects_points_it_did_not_propose():
    opt = NSGA2(budget=20, seed=0, pop_size=4)
    with pytest.raises(ValueError, match="does not match any untold member of NSGA-II generation 0"):
        opt.tell(np.zeros(5), [1.0, 1.0])
    X = opt.ask(4)
    assert opt.available == 0
    opt.tell(X[::-1], zdt1(X[::-1]))  # any order within the generation
    assert opt.generation == 1 and opt.available == 4
