"""Tests of nanoauv.tuning: real optimisers on cheap 5-D test functions (no mocks)."""

from __future__ import annotations

import numpy as np
import pytest

import nanoauv
from nanoauv.tuning import (
    BayesianOptimizer,
    Optimizer,
    ParticleSwarmOptimizer,
    RandomSearch,
    make_optimizer,
)

CENTRE = np.array([1.0, -1.0, 0.5, 0.0, -0.5])
SEEDS = range(5)


def sphere(X):
    """Shifted sphere in [-3, 3]^5, minimum 0 at CENTRE; never crashes."""
    X = np.atleast_2d(X)
    J = np.sum((X - CENTRE) ** 2, axis=1)
    return J, np.zeros(len(X)), np.zeros(len(X), dtype=bool)


G_MAX = 0.5


def crashy(X):
    """Shifted sphere that crashes for a1 < -1 (a third of the box) with g = a2 + 2 <= 0.5.

    Constrained optimum: a2 = -1.5, J* = 0.25 (CENTRE has a2 = -1: infeasible).
    """
    X = np.atleast_2d(X)
    crashed = X[:, 0] < -1.0
    J = np.where(crashed, np.nan, np.sum((X - CENTRE) ** 2, axis=1))
    g = np.where(crashed, np.nan, X[:, 1] + 2.0)
    return J, g, crashed


def run(opt: Optimizer, fn, batch: int = 1) -> Optimizer:
    while not opt.done:
        X = opt.ask(min(batch, opt.available))
        J, g, crashed = fn(X)
        opt.tell(X, J, g, crashed)
    return opt


def median_best(cls, budget, **kw):
    return float(np.median([run(cls(budget=budget, seed=s, **kw), sphere).best.J for s in SEEDS]))


# ---------------------------------------------------------------------- performance
def test_bo_beats_random_at_60_evaluations():
    bo = median_best(BayesianOptimizer, 60)
    rs = median_best(RandomSearch, 60)
    assert bo < 0.25 * rs, (bo, rs)


def test_pso_beats_random_at_225_evaluations():
    pso = median_best(ParticleSwarmOptimizer, 225)
    rs = median_best(RandomSearch, 225)
    assert pso < 0.5 * rs, (pso, rs)


# ---------------------------------------------------------------------- crashes and constraint
@pytest.mark.parametrize("acquisition", ["cei", "cmes"])
def test_bo_avoids_crashes_and_respects_constraint(acquisition):
    opt = run(BayesianOptimizer(budget=45, seed=1, g_max=G_MAX, acquisition=acquisition), crashy)
    h = opt.history
    best = opt.best
    assert best is not None
    assert not h.loc[best.index, "crashed"] and h.loc[best.index, "feasible"]
    assert best.g <= G_MAX and best.x[0] >= -1.0
    assert best.J < 1.0, best  # random search at 45 evaluations: median ~4
    n0 = opt.n_initial
    frac_design = h["crashed"].iloc[:n0].mean()
    frac_after = h["crashed"].iloc[n0:].mean()
    assert frac_design > 0.0
    assert frac_after < frac_design, (frac_design, frac_after)


def test_pso_penalty_handles_crashes_and_constraint():
    opt = run(ParticleSwarmOptimizer(budget=225, seed=2, g_max=G_MAX), crashy)
    best = opt.best
    assert best is not None and best.g <= G_MAX and best.x[0] >= -1.0
    assert not opt.history.loc[best.index, "crashed"]
    assert np.all(np.isfinite(opt.swarm.pbest_cost))
    assert best.J < 1.0


def test_pso_survives_an_all_crashing_first_swarm():
    def mostly_crash(X):
        crashed = X[:, 0] < 2.7
        return np.where(crashed, np.nan, 1.0 + X[:, 1] ** 2), np.zeros(len(X)), crashed

    opt = run(ParticleSwarmOptimizer(budget=60, n_particles=10, seed=0), mostly_crash)
    assert opt.n_told == 60
    assert np.all(np.isfinite(opt.swarm.pbest_cost))
    assert opt.history["crashed"].iloc[:10].all()


def test_best_is_none_without_feasible_points():
    opt = RandomSearch(budget=4, seed=0, g_max=0.0)
    X = opt.ask(4)
    opt.tell(X, [1.0, 2.0, np.nan, 3.0], [1.0, 1.0, np.nan, 2.0], [False, False, True, False])
    assert opt.best is None
    h = opt.history
    assert list(h.columns) == ["index", "a1", "a2", "a3", "a4", "a5", "J", "g", "crashed", "feasible", "best_so_far"]
    assert h["crashed"].tolist() == [False, False, True, False]
    assert not h["feasible"].any() and h["best_so_far"].isna().all()


def test_history_and_best():
    opt = run(RandomSearch(budget=20, seed=3), sphere)
    h = opt.history
    assert len(h) == 20 and h["index"].tolist() == list(range(20))
    assert np.all(np.diff(h["best_so_far"]) <= 0)
    assert opt.best.J == pytest.approx(h["J"].min())
    np.testing.assert_array_equal(opt.best.x, h.loc[opt.best.index, ["a1", "a2", "a3", "a4", "a5"]].to_numpy(float))
    # non-finite J without crash flag is normalised to a crash
    o2 = RandomSearch(budget=2, seed=0)
    x = o2.ask()
    o2.tell(x, np.inf, 0.0, False)
    assert o2.history["crashed"].iloc[0] and o2.best is None


# ---------------------------------------------------------------------- determinism
def trace(opt: Optimizer, fn, n: int) -> np.ndarray:
    xs = []
    for _ in range(n):
        x = opt.ask()
        xs.append(x[0])
        opt.tell(x, *fn(x))
    return np.array(xs)


@pytest.mark.parametrize(
    "factory",
    [
        lambda s: BayesianOptimizer(budget=30, seed=s, g_max=G_MAX),
        lambda s: ParticleSwarmOptimizer(budget=30, seed=s, n_particles=6, g_max=G_MAX),
        lambda s: RandomSearch(budget=30, seed=s),
    ],
    ids=["bo", "pso", "random"],
)
def test_same_seed_same_proposals(factory):
    a = trace(factory(7), crashy, 16)
    b = trace(factory(7), crashy, 16)
    c = trace(factory(8), crashy, 16)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


@pytest.mark.parametrize("n_done", [13, 16])
@pytest.mark.parametrize(
    "factory",
    [
        lambda: BayesianOptimizer(budget=30, seed=4, g_max=G_MAX),
        lambda: BayesianOptimizer(budget=30, seed=4, acquisition="cmes"),
        lambda: BayesianOptimizer(budget=30, seed=4, acquisition="cmes", trust_region=True,
                                  lengthscale_prior="gamma", prior_mean="max", g_max=G_MAX,
                                  initial_design="scrambled-sobol"),
        lambda: BayesianOptimizer(budget=30, seed=4, acquisition="cmes", crash_model="classifier", g_max=G_MAX),
        lambda: BayesianOptimizer(budget=30, seed=4, acquisition="cei", crash_model="classifier", g_max=G_MAX),
        lambda: ParticleSwarmOptimizer(budget=30, seed=4, n_particles=6, g_max=G_MAX),
    ],
    ids=["bo", "bo-cmes", "bo-tr-prior", "bo-cmes-classifier", "bo-cei-classifier", "pso"],
)
def test_replayed_history_gives_the_same_future(factory, n_done):
    """Telling stored evaluations to a fresh optimiser reproduces its next proposals (resume)."""
    ref = factory()
    xs = trace(ref, crashy, n_done + 3)
    fresh = factory()
    h = ref.history.iloc[:n_done]
    X = h[["a1", "a2", "a3", "a4", "a5"]].to_numpy(float)
    fresh.tell(X, h["J"].to_numpy(), h["g"].to_numpy(), h["crashed"].to_numpy())
    np.testing.assert_allclose(trace(fresh, crashy, 3), xs[n_done:], rtol=0, atol=1e-12)


def test_bo_batch_constant_liar_proposes_distinct_points():
    opt = BayesianOptimizer(budget=20, seed=0)
    trace(opt, sphere, 12)
    X = opt.ask(4)
    assert X.shape == (4, 5) and opt.n_pending == 4
    d = np.linalg.norm(X[:, None, :] - X[None, :, :], axis=-1)
    assert np.min(d[np.triu_indices(4, 1)]) > 1e-3
    again = BayesianOptimizer(budget=20, seed=0)
    trace(again, sphere, 12)
    np.testing.assert_array_equal(again.ask(4), X)


def test_pso_ask_is_limited_to_the_current_iteration():
    opt = ParticleSwarmOptimizer(budget=20, n_particles=6, seed=0)
    assert opt.available == 6
    X = opt.ask(4)
    assert opt.available == 2
    with pytest.raises(ValueError, match="n=3"):
        opt.ask(3)
    opt.tell(X, *sphere(X))
    X2 = opt.ask(2)
    opt.tell(X2, *sphere(X2))
    assert opt.iteration == 1 and opt.available == 6
    with pytest.raises(ValueError, match="x does not match"):
        opt.tell(np.zeros(5), 1.0, 0.0, False)


def test_pso_reflection_keeps_particles_in_bounds():
    from nanoauv.tuning.pso import reflect

    lb, ub = np.array([-3.0]), np.array([3.0])
    np.testing.assert_allclose(reflect(np.array([[3.5], [-4.0], [16.0], [0.2]]), lb, ub)[:, 0], [2.5, -2.0, 2.0, 0.2])
    opt = run(ParticleSwarmOptimizer(budget=90, seed=0, options={"c1": 2.0, "c2": 2.0, "w": 1.2}), sphere)
    X = opt.history[["a1", "a2", "a3", "a4", "a5"]].to_numpy()
    assert X.min() >= -3.0 and X.max() <= 3.0


# ---------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"bounds": [(1.0, 0.0)] * 5}, "bounds"),
        ({"bounds": [(0.0, 1.0, 2.0)]}, "bounds"),
        ({"bounds": [(0.0, np.nan)]}, "bounds"),
        ({"bounds": "abc"}, "bounds"),
        ({"budget": 0}, "budget"),
        ({"budget": 2.5}, "budget"),
        ({"budget": True}, "budget"),
        ({"seed": -1}, "seed"),
        ({"g_max": float("nan")}, "g_max"),
    ],
)
@pytest.mark.parametrize("name", ["bo", "pso", "random"])
def test_bad_constructor_arguments(name, kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_optimizer(name, **kwargs)


def test_bad_specific_arguments():
    with pytest.raises(ValueError, match="acquisition"):
        BayesianOptimizer(acquisition="ucb")
    with pytest.raises(ValueError, match="n_initial"):
        BayesianOptimizer(n_initial=0)
    with pytest.raises(ValueError, match="options"):
        ParticleSwarmOptimizer(options={"c1": 0.5, "c2": 0.3})
    with pytest.raises(ValueError, match="n_particles"):
        ParticleSwarmOptimizer(n_particles=0)
    with pytest.raises(ValueError, match="optimizer"):
        make_optimizer("cma")


@pytest.mark.parametrize("name", ["bo", "pso", "random"])
def test_bad_ask_and_tell(name):
    opt = make_optimizer(name, budget=5, seed=0)
    with pytest.raises(ValueError, match="n"):
        opt.ask(0)
    with pytest.raises(ValueError, match="n=6"):
        opt.ask(6)
    x = opt.ask(2)
    assert x.shape == (2, 5)
    with pytest.raises(ValueError, match="x"):
        opt.tell(x[:, :4], [1.0, 2.0])
    bad = x.copy()
    bad[0, 2] = np.nan
    with pytest.raises(ValueError, match="x must be finite"):
        opt.tell(bad, [1.0, 2.0])
    with pytest.raises(ValueError, match="x lies outside bounds"):
        opt.tell(x + 10.0, [1.0, 2.0])
    with pytest.raises(ValueError, match="J"):
        opt.tell(x, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="crashed"):
        opt.tell(x, [1.0, 2.0], 0.0, [False])
    assert opt.n_told == 0
    opt.tell(x, [1.0, 2.0], [0.0, 0.0], [False, False])
    assert opt.n_told == 2 and opt.n_pending == 0


def test_dimension_follows_bounds():
    opt = BayesianOptimizer(bounds=[(0.0, 1.0), (-1.0, 1.0)], budget=8, seed=0)
    X = opt.ask(3)
    assert X.shape == (3, 2)
    opt.tell(X, np.sum(X**2, axis=1))
    assert list(opt.history.columns[:3]) == ["index", "x1", "x2"]
    X = opt.ask(5)
    assert X.shape == (5, 2) and np.all(X[:, 0] >= 0.0) and np.all(X[:, 0] <= 1.0)


def test_trust_region_follows_turbos_rule():
    """Successes double the region, max(4, d) failures in a row halve it, below 0.5**7 it restarts
    with one global proposal; the box is centred on the best feasible point, inside the cube."""
    from nanoauv.tuning.trust_region import L0 as _TR_L0
    from nanoauv.tuning.trust_region import LMIN as _TR_LMIN

    opt = BayesianOptimizer(budget=200, seed=0, n_initial=3, trust_region=True)
    rng = np.random.default_rng(0)
    opt.tell(rng.uniform(-3, 3, (3, 5)), [5.0, 4.0, 3.0])
    assert opt.trust_region_state() == (_TR_L0, False)
    opt.tell(rng.uniform(-3, 3, (3, 5)), [2.0, 1.0, 0.5])  # three successes
    assert opt.trust_region_state() == (2 * _TR_L0, False)
    halvings = 0
    length = 2 * _TR_L0
    while length >= _TR_LMIN:
        opt.tell(rng.uniform(-3, 3, (5, 5)), np.full(5, 9.0))  # five failures (d = 5)
        length /= 2
        halvings += 1
        state = opt.trust_region_state()
        if length >= _TR_LMIN:
            assert state == (length, False)
    assert state == (_TR_L0, True) and opt.trust_region_box() is None
    opt.tell(rng.uniform(-3, 3, (1, 5)), [9.0])  # after the global proposal: local again
    lo, hi = opt.trust_region_box()
    centre = opt._to_unit(opt.best.x)
    assert np.all(lo <= centre) and np.all(centre <= hi) and np.all(lo >= 0) and np.all(hi <= 1)
    x = opt.ask()
    u = opt._to_unit(x[0])
    assert np.all(u >= lo - 1e-12) and np.all(u <= hi + 1e-12)


def test_new_bo_options_are_checked_and_recorded_only_when_on():
    with pytest.raises(ValueError, match="trust_region must be True or False"):
        BayesianOptimizer(trust_region=1)
    with pytest.raises(ValueError, match="lengthscale_prior must be one of"):
        BayesianOptimizer(lengthscale_prior="normal")
    with pytest.raises(ValueError, match="prior_mean must be one of"):
        BayesianOptimizer(prior_mean="min")
    with pytest.raises(ValueError, match="crash_model must be one of"):
        BayesianOptimizer(crash_model="svm")
    # off: the settings of a study stored before the options existed, so it still resumes
    off = BayesianOptimizer(trust_region=False, lengthscale_prior="none", prior_mean="mean").config()
    assert not {"trust_region", "lengthscale_prior", "prior_mean", "crash_model"} & set(off)
    on = BayesianOptimizer(trust_region=True, lengthscale_prior="gamma", prior_mean="max",
                           crash_model="classifier").config()
    assert on["trust_region"] is True and on["lengthscale_prior"] == "gamma" and on["prior_mean"] == "max"
    assert on["crash_model"] == "classifier"


@pytest.mark.parametrize("acquisition", ["cmes", "cei"])
def test_crash_classifier_models_the_crash_region_and_keeps_crashes_out_of_the_j_model(acquisition):
    """With ``crash_model="classifier"`` the J model holds only the non-crashed evaluations, and
    the crash indicator's GP gives a low probability of no crash inside the crash region of
    ``crashy`` (a1 < -1) and a high one away from it."""
    opt = BayesianOptimizer(budget=60, seed=3, acquisition=acquisition, crash_model="classifier", g_max=G_MAX)
    trace(opt, crashy, 30)
    crashed = opt.history["crashed"].to_numpy(bool)
    assert 0 < crashed.sum() < 30
    data = opt._training(opt.n_told)
    assert data is not None
    assert len(data["U"]) == (~crashed).sum() and len(data["Uc"]) == 30
    np.testing.assert_array_equal(data["yc"], crashed.astype(float))
    post_c = opt._fit(data["Uc"], data["yc"], opt._theta("c", opt.n_told), centre="mean")
    rng = np.random.default_rng(0)
    inside = rng.uniform(-3, 3, (200, 5))
    inside[:, 0] = rng.uniform(-3, -1.5, 200)
    outside = rng.uniform(-3, 3, (200, 5))
    outside[:, 0] = rng.uniform(0.0, 3, 200)
    from scipy.stats import norm

    def p_ok(X):
        m, s = post_c.predict(opt._to_unit(X))
        return norm.cdf((0.5 - m) / s)

    assert np.median(p_ok(inside)) < 0.2 and np.median(p_ok(outside)) > 0.8


def test_bo_model_defaults_come_from_the_profile_and_a_study_stored_before_does_not_resume(tmp_path):
    from nanoauv.study_identity import identity_differences

    tuner = nanoauv.config.default_config()["tuner"]
    assert (tuner["bo_prior_mean"], tuner["bo_lengthscale_prior"], tuner["bo_initial_design"],
            tuner["bo_y_transform"]) == ("max", "gamma", "scrambled-sobol", "log")
    default = BayesianOptimizer(seed=2)
    explicit = BayesianOptimizer(seed=2, prior_mean="max", lengthscale_prior="gamma",
                                 initial_design="scrambled-sobol", y_transform="log")
    assert default.config() == explicit.config()
    np.testing.assert_array_equal(default._design, explicit._design)
    # a study's config overrides them (the study layer passes its tuner section)
    cfg = {"tuner": {"bo_prior_mean": "mean", "bo_lengthscale_prior": "none", "bo_initial_design": "sobol",
                     "bo_y_transform": "none"}}
    nanoauv.run_study(filter="sins", loop="open", optimizer="bo", budget=1, seed=2, config=cfg,
                      db=tmp_path / "s.db", study_name="old", progress=False)
    from nanoauv.studies import study_info

    settings = study_info(tmp_path / "s.db", "old")["settings"]
    oc = settings["optimizer_config"]
    assert oc["initial_design"] == "sobol" and "prior_mean" not in oc and "lengthscale_prior" not in oc
    assert oc["y_transform"] is None  # "none" is recorded as before the profile owned it
    # a BO study recorded before issue 16 (no prior_mean / lengthscale_prior in its optimiser's
    # config) differs from one with today's defaults in its optimiser
    new = {**settings, "optimizer_config": default.config()}
    diffs = identity_differences(settings, new)
    assert any("optimizer_config.prior_mean" in d for d in diffs), diffs
    assert any("optimizer_config.lengthscale_prior" in d for d in diffs), diffs
    # one stored in issue 16's first round (y_transform null) differs from today's in y_transform
    logged = {**settings, "optimizer_config": {**oc, "y_transform": "log"}}
    assert identity_differences(settings, logged) == ["optimizer_config.y_transform=null, not 'log'"]
    with pytest.raises(ValueError, match=r"y_transform must be one of \('log', 'none'\)"):
        BayesianOptimizer(y_transform="sqrt")
    # log J needs J > 0: a zero or negative J is refused (not silently clipped), untransformed not
    with pytest.raises(ValueError, match="J must be positive with y_transform='log'"):
        BayesianOptimizer(seed=2).tell(np.zeros(5), -1.0)
    BayesianOptimizer(seed=2, y_transform="none").tell(np.zeros(5), -1.0)


def test_scrambled_sobol_design_is_seeded_and_off_the_lattice():
    a, b, c = (BayesianOptimizer(seed=s, initial_design="scrambled-sobol")._design for s in (1, 1, 2))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert a.shape == (11, 5) and np.all(np.abs(a) <= 3.0)
    # scikit-optimize's shifted Sobol points differ by whole multiples of 1.5 in every coordinate
    # (a lattice; seed 1 puts a3 at -3.0, the bound); the scrambled points do not
    lattice = BayesianOptimizer(seed=1, initial_design="sobol")._design
    step = np.abs(lattice[1] - lattice[0]) / 1.5
    np.testing.assert_allclose(step, np.round(step), atol=1e-9)
    step = np.abs(a[1] - a[0]) / 1.5
    assert np.abs(step - np.round(step)).max() > 0.05
