"""Vectorised acquisition functions and a fast GP posterior.

All functions work on the *normalised* input space (unit cube) and on the
(optionally transformed) objective scale. Everything here is minimisation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.linalg import blas, lapack
from scipy.special import erfcx, log_ndtr, ndtr

from .base import FloatArray
from .gp import GaussianProcess, rbf, rbf_factors

#: An acquisition function: ``acq(U, grad)`` gives one value per row of a matrix of unit-cube
#: points (larger is better) and, with ``grad``, their gradients (same shape as ``U``), else None.
Acquisition = Callable[[FloatArray, bool], tuple[FloatArray, FloatArray | None]]


def negated(acq: Acquisition) -> Callable[[FloatArray], tuple[float, FloatArray]]:
    """``u -> (-acq(u), -grad acq(u))`` for L-BFGS-B; a non-finite value ends the line search
    there (``+inf``, zero slope), a non-finite slope component counts as zero."""

    def fun(u: FloatArray) -> tuple[float, FloatArray]:
        v, g = acq(u[None, :], True)
        f = float(v[0])
        if not math.isfinite(f) or g is None:
            return math.inf, np.zeros_like(u)
        return -f, -np.where(np.isfinite(g[0]), g[0], 0.0)

    return fun

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)
_SQRT_HALF_PI = math.sqrt(0.5 * math.pi)


class Posterior:
    """Posterior mean/std of a fitted :class:`~nanoauv.tuning.gp.GaussianProcess`.

    The kernel is ``ConstantKernel * RBF(ARD) + WhiteKernel``; the std is that of the latent
    function (without the white noise), as skopt's ``GaussianProcessRegressor`` reports it. The
    variance is ``c - |L^-1 k|^2`` by a triangular solve with the Cholesky factor ``L``: the
    explicit inverse of ``K`` (``c - k^T K^-1 k``) made it noisy near the data, by rounding
    amplified by the condition number of ``K``, and the acquisition with it. For the last large
    point set (the candidate set) the mean, the whitened cross-covariance ``Ks L^-T`` and the
    prediction are kept: the set is predicted, subsampled for the CMES samples and scored.
    ``scratch``, a flat float array, if large enough holds that set's ``Ks L^-T``.
    """

    #: Point sets of at least this many rows are remembered (the last one).
    CACHE_ROWS = 64

    def __init__(self, gp: GaussianProcess, scratch: FloatArray | None = None) -> None:
        self.c = gp.c
        self.ls = gp.ls
        self.Xs = gp.Xs
        self.alpha = gp.alpha
        self.L = gp.L
        self.y_mean = gp.y_mean
        self.y_std = gp.y_std
        self._log_c = math.log(self.c)
        self._right = rbf_factors(self.Xs, self._log_c)[1]
        self._scratch = scratch
        self._memo_of: FloatArray | None = None
        self._memo: dict[str, Any] = {}

    def _big(self, U: FloatArray) -> dict[str, Any] | None:
        """The normalised mean and whitened cross-covariance ``Ks L^-T`` of a large point set,
        remembered for the last one; None for a small set.

        ``Ks`` goes into the caller's ``scratch`` buffer when it is large enough, and the
        triangular solve overwrites it in place: fresh pages for 2560 x 225 matrices on every
        proposal cost 3-8 ms of page faults.
        """
        if self._memo_of is U:
            return self._memo
        if len(U) < self.CACHE_ROWS:
            return None
        m, n = len(U), len(self.Xs)
        out = None
        if self._scratch is not None and self._scratch.size >= m * n:
            out = self._scratch[: m * n].reshape(m, n)
        Ks = rbf(rbf_factors(U / self.ls, self._log_c)[0], self._right, self._log_c, out=out)
        mean_n = Ks @ self.alpha
        # L^-1 Ks^T on the Fortran-ordered view Ks^T, in place: 15 % faster than Ks L^-T on Ks
        V = np.asarray(blas.dtrsm(1.0, self.L, Ks.T, side=0, lower=1, overwrite_b=1)).T
        self._memo_of, self._memo = U, {"mean_n": mean_n, "V": V}
        return self._memo

    def cross(self, U: FloatArray) -> FloatArray:
        """The kernel between the points ``U`` (rows, unit cube) and the training inputs."""
        U = np.atleast_2d(U)
        if len(U) == 1:  # a polishing step
            diff = U[0] / self.ls - self.Xs
            e = np.einsum("ij,ij->i", diff, diff)
            e *= -0.5
            return np.exp(e)[None, :] * self.c
        return rbf(rbf_factors(U / self.ls, self._log_c)[0], self._right, self._log_c)

    def _whitened(self, U: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(Ks, Ks L^-T)``: the rows of the second are ``(L^-1 k)^T``."""
        Ks = self.cross(U)
        if len(Ks) == 1:  # dtrsv is five times faster than dtrsm on one row
            return Ks, np.asarray(blas.dtrsv(self.L, Ks[0], lower=1))[None, :]
        return Ks, np.asarray(blas.dtrsm(1.0, self.L, Ks.T, side=0, lower=1)).T

    def mean(self, U: FloatArray) -> FloatArray:
        """The posterior mean at the points ``U``."""
        U = np.atleast_2d(U)
        memo = self._big(U)
        mean_n = self.cross(U) @ self.alpha if memo is None else memo["mean_n"]
        return np.asarray(mean_n * self.y_std + self.y_mean)

    def predict(self, U: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The posterior mean and std at the points ``U``."""
        U = np.atleast_2d(U)
        memo = self._big(U)
        if memo is None:
            mu, sd, _, _, _ = self._predict(U)
            return mu, sd
        if "pred" not in memo:
            memo["pred"] = self._mean_sd(memo["mean_n"], memo["V"])[:2]
        mu, sd = memo["pred"]
        return np.asarray(mu), np.asarray(sd)

    def predict_grad(self, U: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Mean, std and their gradients (shape ``(len(U), d)``) with respect to the points ``U``.

        With ``k_i(u) = c exp(-|(u - x_i) / l|^2 / 2)``: ``dk_i/du = -k_i (u - x_i) / l^2``, so
        ``dmu/du = sum_i alpha_i dk_i/du`` and ``dvar/du = -2 sum_i (K^-1 k)_i dk_i/du``; the
        std's gradient is zero where the variance is clipped at its floor.
        """
        U = np.atleast_2d(U)
        if len(U) == 1:
            return self._predict_grad_one(U[0])
        mu, sd, Ks, V, floored = self._predict(U)
        KK = blas.dtrsm(1.0, self.L, V, side=1, lower=1)  # rows k^T K^-1 = (L^-1 k)^T L^-1
        S = U / self.ls
        A = Ks * self.alpha
        dmu = (A @ self.Xs - A.sum(axis=1)[:, None] * S) / self.ls
        B = KK * Ks
        dvar = 2.0 * (B.sum(axis=1)[:, None] * S - B @ self.Xs) / self.ls
        dsd = np.where(floored[:, None], 0.0, dvar * (0.5 * self.y_std**2 / sd)[:, None])
        return mu, sd, dmu * self.y_std, dsd

    def _predict_grad_one(self, u: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """:meth:`predict_grad` at one point (a polishing step), with a third of the numpy calls."""
        diff = u / self.ls - self.Xs
        e = np.einsum("ij,ij->i", diff, diff)
        e *= -0.5
        k = np.exp(e)
        k *= self.c
        v = blas.dtrsv(self.L, k, lower=1)
        w = blas.dtrsv(self.L, v, lower=1, trans=1)  # K^-1 k
        var = self.c - float(v @ v)
        floor = 1e-12 * self.c
        sd = math.sqrt(max(var, floor)) * self.y_std
        kd = np.stack([self.alpha * k, w * k]) @ diff  # sum_i (alpha_i, (K^-1 k)_i) k_i (s - x_i / l)
        dmu = -kd[0] / self.ls * self.y_std
        dsd = np.zeros_like(dmu) if var < floor else kd[1] / self.ls * (self.y_std**2 / sd)
        mu = float(k @ self.alpha) * self.y_std + self.y_mean
        return np.array([mu]), np.array([sd]), dmu[None, :], dsd[None, :]

    def _predict(self, U: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """Mean, std, ``Ks``, ``Ks L^-T`` and where the variance was clipped at its floor."""
        Ks, V = self._whitened(U)
        mu, sd, floored = self._mean_sd(Ks @ self.alpha, V)
        return mu, sd, Ks, V, floored

    def _mean_sd(self, mean_n: FloatArray, V: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        var = self.c - np.einsum("ij,ij->i", V, V)
        floor = 1e-12 * self.c
        floored = var < floor
        var = np.maximum(var, floor)
        return mean_n * self.y_std + self.y_mean, np.sqrt(var) * self.y_std, floored

    def sample(
        self, U: FloatArray, n_samples: int, rng: np.random.Generator, rows: npt.NDArray[np.intp] | None = None
    ) -> FloatArray:
        """Joint posterior samples at ``U`` (or at ``U[rows]``), shape ``(n_samples, len(points))``.

        Sampling at rows of a large point set reuses its remembered mean and whitened form.
        """
        U = np.atleast_2d(U)
        memo = self._big(U) if rows is not None else None
        if memo is not None and rows is not None:
            U, mean, V = U[rows], memo["mean_n"][rows], memo["V"][rows]
        else:
            if rows is not None:
                U = U[rows]
            Ks, V = self._whitened(U)
            mean = Ks @ self.alpha
        m = len(U)
        left, right = rbf_factors(U / self.ls, self._log_c)
        # posterior covariance prior - V V^T: its lower triangle (all that dpstrf reads) in Fortran order
        cov = rbf(right, left, self._log_c).T  # F-contiguous view of a symmetric matrix
        cov -= blas.dsyrk(1.0, V.T, lower=1, trans=1)  # V V^T from the Fortran-ordered V^T
        # pivoted Cholesky P^T cov P = L L^T, stopped where the remaining variances fall below
        # 1e-9 c (the jitter a plain Cholesky would need): the posterior covariance of 512
        # candidates given a few hundred observations is numerically of low rank, and the
        # factorisation ends early (after 120-500 of 512 pivots in the runs seen)
        L, piv, rank, info = lapack.dpstrf(cov, tol=1e-9 * self.c, lower=1, overwrite_a=1)
        z = rng.standard_normal((m, n_samples))
        if info < 0:  # pragma: no cover - an argument error, not rank deficiency
            raise np.linalg.LinAlgError(f"dpstrf failed (info={info})")
        dev = np.empty((m, n_samples))
        dev[piv - 1] = np.tril(L[:, :rank]) @ z[:rank]
        f = mean[:, None] + dev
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


def log_expected_improvement_grad(
    mu: FloatArray, sd: FloatArray, best: float, xi: float = 0.0
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """log EI and its partial derivatives in ``mu`` and ``sd``.

    ``h'(z) = Phi(z)``, so with ``r = Phi(z) / h(z)`` (formed in log space):
    ``d/dmu = -r / sd`` and ``d/dsd = (1 - r z) / sd``.
    """
    z = (best - xi - mu) / sd
    lh = log_h(z)
    r = np.exp(log_ndtr(z) - lh)
    return np.log(sd) + lh, -r / sd, (1.0 - r * z) / sd


def log_prob_feasible(mu_g: FloatArray, sd_g: FloatArray, g_max: float) -> FloatArray:
    """``log P(g <= g_max)`` under the Gaussian predictive distribution of ``g``."""
    return log_ndtr((g_max - mu_g) / sd_g)


def log_prob_feasible_grad(
    mu_g: FloatArray, sd_g: FloatArray, g_max: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``log P(g <= g_max)`` and its partial derivatives in ``mu_g`` and ``sd_g``."""
    gc = (g_max - mu_g) / sd_g
    lp = log_ndtr(gc)
    q = np.exp(-0.5 * gc * gc - _LOG_SQRT_2PI - lp)  # phi / Phi
    return lp, -q / sd_g, -q * gc / sd_g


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
    return _cmes(mu, sd, y_star, mu_g, sd_g, g_max, False)[0]


def cmes_grad(
    mu: FloatArray,
    sd: FloatArray,
    y_star: FloatArray,
    mu_g: FloatArray | None = None,
    sd_g: FloatArray | None = None,
    g_max: float | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray | None, FloatArray | None]:
    """:func:`cmes` and its partial derivatives in ``mu``, ``sd``, ``mu_g``, ``sd_g`` (None without a constraint).

    With ``v = -log Z - N / (2 Z)`` and ``N`` the numerator:
    ``dv = -dZ / Z - dN / (2 Z) + N dZ / (2 Z^2)``, where (``p_c = Phi(gamma_c)``)
    ``dZ/dgamma = -p_c phi(gamma)``, ``dZ/dgamma_c = -phi(gamma_c) Phi(gamma)``,
    ``dN/dgamma = p_c phi(gamma) (1 - gamma^2) + phi(gamma) gamma_c phi(gamma_c)`` and
    ``dN/dgamma_c = phi(gamma_c) gamma phi(gamma) + Phi(gamma) phi(gamma_c) (1 - gamma_c^2)``;
    ``gamma`` depends on ``(mu, sd)`` by ``-1/sd`` and ``-gamma/sd``, ``gamma_c`` likewise on
    ``(mu_g, sd_g)``. Where ``Z`` underflows (clipped at 1e-300) the derivatives are set to 0.
    """
    val, d_gam, d_gc, gam, gc = _cmes(mu, sd, y_star, mu_g, sd_g, g_max, True)
    assert d_gam is not None and gam is not None
    dmu = -(d_gam / sd[None, :]).mean(axis=0)
    dsd = -(d_gam * gam / sd[None, :]).mean(axis=0)
    if d_gc is None or gc is None or sd_g is None:
        return val, dmu, dsd, None, None
    dmg = -(d_gc / sd_g[None, :]).mean(axis=0)
    dsg = -(d_gc * gc / sd_g[None, :]).mean(axis=0)
    return val, dmu, dsd, dmg, dsg


def _cmes(
    mu: FloatArray,
    sd: FloatArray,
    y_star: FloatArray,
    mu_g: FloatArray | None,
    sd_g: FloatArray | None,
    g_max: float | None,
    grad: bool,
) -> tuple[FloatArray, FloatArray | None, FloatArray | None, FloatArray | None, FloatArray | None]:
    """The CMES value (averaged over ``y*``) and, with ``grad``, the per-sample ``dv/dgamma``,
    ``dv/dgamma_c`` and ``gamma``, ``gamma_c`` (``(n_samples, n_points)`` arrays)."""
    y_star = np.asarray(y_star, dtype=float).reshape(-1, 1)
    gam = (y_star - mu[None, :]) / sd[None, :]
    phi = np.exp(-0.5 * gam * gam - _LOG_SQRT_2PI)
    tail = ndtr(-gam)
    constrained = not (g_max is None or mu_g is None or sd_g is None)
    if not constrained:
        Z = tail
        num = gam * phi
    else:
        assert mu_g is not None and sd_g is not None and g_max is not None
        cdf = ndtr(gam)
        gc = ((g_max - mu_g) / sd_g)[None, :]
        pc = ndtr(gc)
        phic = np.exp(-0.5 * gc * gc - _LOG_SQRT_2PI)
        Z = ndtr(-gc) + pc * tail
        num = pc * gam * phi + cdf * gc * phic
    underflow = Z < 1e-300
    Z = np.maximum(Z, 1e-300)
    val = (-np.log(Z) - num / (2.0 * Z)).mean(axis=0)
    if not grad:
        return val, None, None, None, None
    if not constrained:
        dZ_g = -phi
        dN_g = phi * (1.0 - gam * gam)
    else:
        dZ_g = -pc * phi
        dN_g = pc * phi * (1.0 - gam * gam) + phi * gc * phic
    d_gam = np.where(underflow, 0.0, -dZ_g / Z - dN_g / (2.0 * Z) + num * dZ_g / (2.0 * Z * Z))
    if not constrained:
        return val, d_gam, None, gam, None
    dZ_c = -phic * cdf
    dN_c = phic * gam * phi + cdf * phic * (1.0 - gc * gc)
    d_gc = np.where(underflow, 0.0, -dZ_c / Z - dN_c / (2.0 * Z) + num * dZ_c / (2.0 * Z * Z))
    return val, d_gam, d_gc, gam, np.broadcast_to(gc, d_gc.shape)
