"""Vectorised acquisition functions and a fast GP posterior.

All functions work on the *normalised* input space (unit cube) and on the
(optionally transformed) objective scale. Everything here is minimisation.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.linalg import cho_factor
from scipy.spatial.distance import cdist
from scipy.special import erfcx, log_ndtr, ndtr

from .base import FloatArray

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)
_SQRT_HALF_PI = math.sqrt(0.5 * math.pi)


class Posterior:
    """Posterior mean/std of a fitted ``skopt.learning.GaussianProcessRegressor``.

    Supports the kernel ``ConstantKernel * RBF(ARD) + WhiteKernel`` used by
    :class:`~nanoauv.tuning.BayesianOptimizer`; skopt zeroes the white-noise
    term after fitting, so the std is that of the latent function. Computing
    the kernel directly (``cdist`` + one GEMM with ``K_inv_``) is several
    times faster than ``gp.predict`` on thousands of candidates.
    """

    def __init__(self, gp: Any) -> None:
        k = gp.kernel_.k1  # Product(ConstantKernel, RBF)
        self.c = float(k.k1.constant_value)
        self.ls = np.atleast_1d(np.asarray(k.k2.length_scale, dtype=float))
        self.Xs = np.asarray(gp.X_train_, dtype=float) / self.ls
        self.alpha = np.asarray(gp.alpha_, dtype=float).reshape(-1)
        self.K_inv = np.asarray(gp.K_inv_, dtype=float)
        self.y_mean = float(np.asarray(gp.y_train_mean_).reshape(-1)[0])
        self.y_std = float(np.asarray(gp.y_train_std_).reshape(-1)[0])

    def cross(self, U: FloatArray) -> FloatArray:
        return self.c * np.exp(-0.5 * cdist(np.atleast_2d(U) / self.ls, self.Xs, "sqeuclidean"))

    def predict(self, U: FloatArray) -> tuple[FloatArray, FloatArray]:
        Ks = self.cross(U)
        mean = Ks @ self.alpha
        var = self.c - np.einsum("ij,ij->i", Ks @ self.K_inv, Ks)
        var = np.maximum(var, 1e-12 * self.c)
        return mean * self.y_std + self.y_mean, np.sqrt(var) * self.y_std

    def sample(self, U: FloatArray, n_samples: int, rng: np.random.Generator) -> FloatArray:
        """Joint posterior samples at U, shape (n_samples, len(U))."""
        U = np.atleast_2d(U)
        Ks = self.cross(U)
        mean = Ks @ self.alpha
        Kuu = self.c * np.exp(-0.5 * cdist(U / self.ls, U / self.ls, "sqeuclidean"))
        cov = Kuu - Ks @ self.K_inv @ Ks.T
        cov = 0.5 * (cov + cov.T)
        jitter = 1e-9 * self.c
        for _ in range(6):
            try:
                L, _low = cho_factor(cov + jitter * np.eye(len(U)), lower=True)
                break
            except np.linalg.LinAlgError:
                jitter *= 100.0
        else:  # pragma: no cover - fall back to independent marginals
            std = np.sqrt(np.maximum(np.diag(cov), 0.0))
            z = rng.standard_normal((n_samples, len(U)))
            return (mean + z * std) * self.y_std + self.y_mean
        z = rng.standard_normal((len(U), n_samples))
        f = mean[:, None] + np.tril(L) @ z
        return f.T * self.y_std + self.y_mean


def log_h(z: FloatArray) -> FloatArray:
    """``log(z * Phi(z) + phi(z))``, numerically stable for very negative z (LogEI)."""
    z = np.asarray(z, dtype=float)
    out = np.empty_like(z)
    hi = z > -1.0
    zh = z[hi]
    out[hi] = np.log(zh * ndtr(zh) + np.exp(-0.5 * zh * zh - _LOG_SQRT_2PI))
    lo = ~hi
    zl = z[lo]
    mid = zl > -1e3
    res = np.empty_like(zl)
    zm = zl[mid]
    res[mid] = -0.5 * zm * zm - _LOG_SQRT_2PI + np.log1p(
        np.maximum(zm * _SQRT_HALF_PI * erfcx(-zm / math.sqrt(2.0)), -1.0 + 1e-16)
    )
    zf = zl[~mid]
    res[~mid] = -0.5 * zf * zf - _LOG_SQRT_2PI - 2.0 * np.log(-zf)
    out[lo] = res
    return out


def log_expected_improvement(mu: FloatArray, sd: FloatArray, best: float, xi: float = 0.0) -> FloatArray:
    """log EI for minimisation: ``E[max(best - xi - f, 0)]``."""
    z = (best - xi - mu) / sd
    return np.log(sd) + log_h(z)


def log_prob_feasible(mu_g: FloatArray, sd_g: FloatArray, g_max: float) -> FloatArray:
    return log_ndtr((g_max - mu_g) / sd_g)


def cmes(
    mu: FloatArray,
    sd: FloatArray,
    y_star: FloatArray,
    mu_g: FloatArray | None = None,
    sd_g: FloatArray | None = None,
    g_max: float | None = None,
) -> FloatArray:
    """Constrained max-value entropy search (Perrone et al. 2019), minimisation.

    For independent GPs on f and g and a sample ``y*`` of the feasible
    minimum, conditioning on ``y*`` removes the region {g <= g_max, f < y*}
    from the joint predictive density. With ``gamma = (y* - mu)/sd``,
    ``gamma_c = (g_max - mu_g)/sd_g`` and
    ``Z = 1 - Phi(gamma_c) Phi(gamma)`` the entropy reduction is

        -log Z - [Phi(gamma_c) gamma phi(gamma) + Phi(gamma) gamma_c phi(gamma_c)] / (2 Z),

    averaged over the samples of ``y*``. Without a constraint it reduces to
    the MES of Wang & Jegelka (2017).
    """
    y_star = np.asarray(y_star, dtype=float).reshape(-1, 1)
    gam = (y_star - mu[None, :]) / sd[None, :]
    phi = np.exp(-0.5 * gam * gam - _LOG_SQRT_2PI)
    cdf = ndtr(gam)
    tail = ndtr(-gam)
    if g_max is None or mu_g is None or sd_g is None:
        Z = tail
        num = gam * phi
    else:
        gc = ((g_max - mu_g) / sd_g)[None, :]
        pc = ndtr(gc)
        Z = ndtr(-gc) + pc * tail
        num = pc * gam * phi + cdf * gc * np.exp(-0.5 * gc * gc - _LOG_SQRT_2PI)
    Z = np.maximum(Z, 1e-300)
    val = -np.log(Z) - num / (2.0 * Z)
    return val.mean(axis=0)
