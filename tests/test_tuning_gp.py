"""Tests of the BO's numpy GP (nanoauv.tuning.gp), its posterior and the acquisition gradients.

The model is pinned to scikit-learn/scikit-optimize's GaussianProcessRegressor with the same
kernel (the one the BO used before it had its own GP); gradients to central differences.
"""

from __future__ import annotations

import numpy as np
import pytest

from nanoauv.tuning import BayesianOptimizer
from nanoauv.tuning.acquisition import (
    Posterior,
    cmes,
    cmes_grad,
    log_expected_improvement,
    log_expected_improvement_grad,
    log_prob_feasible,
    log_prob_feasible_grad,
)
from nanoauv.tuning.gp import (
    GAMMA_LS_PRIOR,
    JITTER,
    GaussianProcess,
    MarginalLikelihood,
    default_theta,
    fit_hyperparameters,
    normalise,
    theta_bounds,
)

THETAS = [
    np.log([2.0, 0.2, 0.5, 1.0, 3.0, 0.1, 1e-3]),
    np.log([20.0, 0.05, 0.05, 1.0, 3.0, 0.1, 1e-6]),  # short scales: kernel entries below exp(-200)
    np.log([1.0, 0.3, 0.3, 0.3, 0.3, 0.3, 1e-4]),
]


def data(n=40, seed=1):
    rng = np.random.default_rng(seed)
    U = rng.uniform(size=(n, 5))
    return U, np.sin(3.0 * U).sum(axis=1) + 0.1 * rng.standard_normal(n)


def sklearn_kernel(theta=None):
    # skopt's kernel classes (sklearn's subclasses): skopt's regressor recognises its own WhiteKernel only
    from skopt.learning.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    k = ConstantKernel(1.0, (1e-3, 1e3)) * RBF(np.full(5, 0.3), (0.05, 20.0)) + WhiteKernel(1e-4, (1e-8, 1e-1))
    return k if theta is None else k.clone_with_theta(theta)


@pytest.mark.parametrize("theta", THETAS)
def test_marginal_likelihood_and_gradient_equal_sklearn(theta):
    from sklearn.gaussian_process import GaussianProcessRegressor

    U, y = data()
    yn = normalise(y)[0]
    gp = GaussianProcessRegressor(sklearn_kernel(), optimizer=None, alpha=JITTER).fit(U, yn)
    ref, ref_grad = gp.log_marginal_likelihood(theta, eval_gradient=True)
    lml = MarginalLikelihood(U, yn)
    val, grad = lml(theta)
    assert val == pytest.approx(ref, rel=1e-10, abs=1e-9)
    np.testing.assert_allclose(grad, ref_grad, rtol=1e-8, atol=1e-8)
    again = lml(theta)  # the work arrays are reused: a second call gives the same
    assert again[0] == val
    np.testing.assert_array_equal(again[1], grad)


def test_hyperparameter_fit_reaches_sklearns_optimum():
    from sklearn.gaussian_process import GaussianProcessRegressor

    U, y = data(60)
    yn = normalise(y)[0]
    theta, lml = fit_hyperparameters(U, yn, [default_theta(5)], 15000)
    ref = GaussianProcessRegressor(sklearn_kernel(), alpha=JITTER, n_restarts_optimizer=0).fit(U, yn)
    assert lml == pytest.approx(ref.log_marginal_likelihood_value_, abs=1e-4)
    assert lml > MarginalLikelihood(U, yn)(default_theta(5))[0] + 1.0
    b = theta_bounds(5)
    assert np.all(theta >= b[:, 0]) and np.all(theta <= b[:, 1])


def test_posterior_equals_skopts_gp():
    from skopt.learning import GaussianProcessRegressor

    U, y = data(50)
    theta = THETAS[0]
    ref = GaussianProcessRegressor(sklearn_kernel(theta), normalize_y=True, noise="gaussian", optimizer=None)
    ref.fit(U, y)
    post = Posterior(GaussianProcess(U, y, theta))
    V = np.random.default_rng(2).uniform(size=(300, 5))
    mu_ref, sd_ref = ref.predict(V, return_std=True)
    mu, sd = post.predict(V)
    np.testing.assert_allclose(mu, mu_ref, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(sd, sd_ref, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(post.mean(V), mu_ref, rtol=1e-9, atol=1e-9)


def test_predict_grad_matches_central_differences():
    U, y = data(50)
    post = Posterior(GaussianProcess(U, y, THETAS[0]))
    rng = np.random.default_rng(3)
    P = rng.uniform(0.05, 0.95, size=(4, 5))
    mu, sd, dmu, dsd = post.predict_grad(P)  # the batched path
    h = 1e-6
    for i, u in enumerate(P):
        one = post.predict_grad(u[None, :])  # the one-point path
        np.testing.assert_allclose(one[0], mu[i : i + 1], rtol=1e-12)
        np.testing.assert_allclose(one[1], sd[i : i + 1], rtol=1e-10)
        np.testing.assert_allclose(one[2][0], dmu[i], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(one[3][0], dsd[i], rtol=1e-9, atol=1e-12)
        E = np.eye(5) * h
        fm = (post.predict(u + E)[0] - post.predict(u - E)[0]) / (2 * h)
        fs = (post.predict(u + E)[1] - post.predict(u - E)[1]) / (2 * h)
        np.testing.assert_allclose(dmu[i], fm, rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(dsd[i], fs, rtol=1e-5, atol=1e-7)


def test_acquisition_gradients_match_central_differences():
    rng = np.random.default_rng(4)
    mu, sd = rng.normal(size=50), rng.uniform(0.05, 1.0, size=50)
    mg, sg = rng.normal(size=50), rng.uniform(0.05, 1.0, size=50)
    y_star = rng.normal(-1.0, 0.5, size=16)
    h = 1e-6

    def fd(f, x):
        return (f(x + h) - f(x - h)) / (2 * h)

    v, a, b = log_expected_improvement_grad(mu, sd, -0.5, 0.01)
    np.testing.assert_allclose(v, log_expected_improvement(mu, sd, -0.5, 0.01))
    np.testing.assert_allclose(a, fd(lambda m: log_expected_improvement(m, sd, -0.5, 0.01), mu), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(b, fd(lambda s: log_expected_improvement(mu, s, -0.5, 0.01), sd), rtol=1e-5, atol=1e-7)
    v, a, b = log_prob_feasible_grad(mg, sg, 0.3)
    np.testing.assert_allclose(v, log_prob_feasible(mg, sg, 0.3))
    np.testing.assert_allclose(a, fd(lambda m: log_prob_feasible(m, sg, 0.3), mg), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(b, fd(lambda s: log_prob_feasible(mg, s, 0.3), sg), rtol=1e-5, atol=1e-7)
    v, a, b, e, f = cmes_grad(mu, sd, y_star)
    assert e is None and f is None
    np.testing.assert_allclose(v, cmes(mu, sd, y_star))
    np.testing.assert_allclose(a, fd(lambda m: cmes(m, sd, y_star), mu), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(b, fd(lambda s: cmes(mu, s, y_star), sd), rtol=1e-5, atol=1e-7)
    v, a, b, e, f = cmes_grad(mu, sd, y_star, mg, sg, 0.3)
    np.testing.assert_allclose(v, cmes(mu, sd, y_star, mg, sg, 0.3))
    np.testing.assert_allclose(a, fd(lambda m: cmes(m, sd, y_star, mg, sg, 0.3), mu), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(b, fd(lambda s: cmes(mu, s, y_star, mg, sg, 0.3), sd), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(e, fd(lambda m: cmes(mu, sd, y_star, m, sg, 0.3), mg), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(f, fd(lambda s: cmes(mu, sd, y_star, mg, s, 0.3), sg), rtol=1e-5, atol=1e-7)


def test_posterior_samples_have_the_posterior_mean_and_covariance():
    U, y = data(30)
    post = Posterior(GaussianProcess(U, y, THETAS[2]))
    V = np.random.default_rng(5).uniform(size=(12, 5))
    n = 20000
    F = post.sample(V, n, np.random.default_rng(6))
    assert F.shape == (n, 12)
    mu, sd = post.predict(V)
    np.testing.assert_allclose(F.mean(axis=0), mu, atol=4.0 * sd.max() / np.sqrt(n))
    np.testing.assert_allclose(F.std(axis=0), sd, rtol=0.03)
    # rows of a remembered point set: the same distribution as sampling them directly
    C = np.random.default_rng(7).uniform(size=(100, 5))
    post.predict(C)
    rows = np.arange(0, 100, 10)
    a = post.sample(C, 8, np.random.default_rng(8), rows=rows)
    b = Posterior(GaussianProcess(U, y, THETAS[2])).sample(C[rows], 8, np.random.default_rng(8))
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)


def sphere(X):
    X = np.atleast_2d(X)
    J = np.sum((X - 0.5) ** 2, axis=1)
    return J, X[:, 0] - 1.0, np.zeros(len(X), dtype=bool)


@pytest.mark.parametrize("n_done", [40, 41])
def test_resume_recomputes_only_the_last_anchor_and_gives_the_same_future(n_done):
    """Past the third checkpoint a replay fits from the last anchor on, not the whole chain."""
    ref = BayesianOptimizer(budget=46, seed=3, g_max=0.5, acquisition="cei")
    xs = []
    for _ in range(n_done + 3):
        x = ref.ask()
        xs.append(x[0])
        ref.tell(x, *sphere(x))
    h = ref.history.iloc[:n_done]
    fresh = BayesianOptimizer(budget=46, seed=3, g_max=0.5, acquisition="cei")
    fresh.tell(h[["a1", "a2", "a3", "a4", "a5"]].to_numpy(float), h["J"].to_numpy(), h["g"].to_numpy(),
               h["crashed"].to_numpy())
    got = []
    for _ in range(3):
        x = fresh.ask()
        got.append(x[0])
        fresh.tell(x, *sphere(x))
    np.testing.assert_array_equal(np.array(got), np.array(xs[n_done:]))
    checkpoints = fresh._checkpoints(n_done)
    assert len(checkpoints) >= 4
    fitted = {c for (which, c) in fresh._theta_cache if which == "J"}
    assert checkpoints[0] not in fitted  # the chain before the last anchor was not rebuilt
    assert checkpoints[-1] in fitted


@pytest.mark.parametrize("theta", THETAS)
def test_length_scale_prior_adds_the_gamma_log_density_and_its_gradient(theta):
    U, y = data()
    yn = normalise(y)[0]
    plain, g_plain = MarginalLikelihood(U, yn)(theta)
    post, g_post = MarginalLikelihood(U, yn, GAMMA_LS_PRIOR)(theta)
    a, b = GAMMA_LS_PRIOR
    t = theta[1:6]
    assert post - plain == pytest.approx(float(np.sum(a * t - b * np.exp(t))), rel=1e-12)
    h = 1e-6
    fd = [(MarginalLikelihood(U, yn, GAMMA_LS_PRIOR)(theta + h * e)[0]
           - MarginalLikelihood(U, yn, GAMMA_LS_PRIOR)(theta - h * e)[0]) / (2 * h) for e in np.eye(len(theta))]
    np.testing.assert_allclose(g_post, fd, rtol=1e-4, atol=1e-4 * max(1.0, np.abs(fd).max()))


def test_length_scale_prior_keeps_a_few_points_from_calling_a_parameter_irrelevant():
    # 11 points in 5-D where J depends on every input: without the prior some scale goes to its
    # bound of 20; with the Gamma(3, 6) prior every one stays below 2
    U, y = data(n=11, seed=3)
    yn = normalise(y)[0]
    starts = [default_theta(5)]
    free = np.exp(fit_hyperparameters(U, yn, starts, 200)[0][1:6])
    held = np.exp(fit_hyperparameters(U, yn, starts, 200, GAMMA_LS_PRIOR)[0][1:6])
    assert free.max() > 10.0
    assert held.max() < 2.0


def test_the_max_centred_gp_reverts_to_the_worst_observation_far_from_the_data():
    U, y = data(n=15, seed=2)
    U = 0.2 * U  # the data in a corner of the cube
    theta = np.log([1.0, 0.1, 0.1, 0.1, 0.1, 0.1, 1e-6])
    far = np.ones((1, 5))
    mean_gp = Posterior(GaussianProcess(U, y, theta))
    max_gp = Posterior(GaussianProcess(U, y, theta, "max"))
    assert mean_gp.predict(far)[0][0] == pytest.approx(np.mean(y), abs=1e-9)
    assert max_gp.predict(far)[0][0] == pytest.approx(np.max(y), abs=1e-9)
    # at the data both interpolate
    np.testing.assert_allclose(max_gp.predict(U)[0], y, atol=1e-3)
