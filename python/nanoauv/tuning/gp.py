"""Gaussian-process regression for the BO, in numpy: ARD squared-exponential kernel + white noise.

The model is scikit-learn's ``GaussianProcessRegressor(kernel=ConstantKernel * RBF(ARD) +
WhiteKernel, normalize_y=True)`` as scikit-optimize configures it (``noise="gaussian"``,
diagonal jitter ``alpha = 1e-10``; the posterior std is that of the latent function, without the
white noise), with the same hyperparameter vector and bounds,
``theta = log [c, l_1 .. l_d, sigma_n^2]``, ``c in [1e-3, 1e3]``, ``l_k in [0.05, 20]``,
``sigma_n^2 in [1e-8, 1e-1]``. Written out here because sklearn's machinery (a kernel object tree,
the ``(n, n, d + 2)`` gradient tensor, validation on every call) cost ten times the linear algebra.

The log marginal likelihood of the normalised targets ``y`` (mean 0, std 1),

    log p(y | theta) = -1/2 y^T alpha - sum_i log L_ii - n/2 log(2 pi),   K = L L^T,  alpha = K^-1 y,

has the gradient ``1/2 tr((alpha alpha^T - K^-1) dK/dtheta_j)``. With ``M = (alpha alpha^T - K^-1)
o c R`` (``R`` the RBF correlation, ``o`` the elementwise product) and the scaled inputs
``s_ik = u_ik / l_k``, it is ``1/2 sum(M)`` for ``log c``, ``sum_i s_ik^2 (M 1)_i - sum_i s_ik (M s)_ik``
for ``log l_k`` (as ``dK_ij/dlog l_k = c R_ij (s_ik - s_jk)^2``) and
``1/2 sigma_n^2 tr(alpha alpha^T - K^-1)`` for the noise: one Cholesky factor, one inverse from
it and ``O(n^2 d)`` more per evaluation.

Prior mean (``centre``): the targets are centred on their mean (sklearn's ``normalize_y``), or
on their largest value. With the mean, the posterior far from the data reverts to the average
observation with the prior variance, so in a box with few points in 5-D the acquisition finds
its best values at the faces and corners, the points farthest from every observation; centred on
the worst observation, unexplored space is predicted bad and is only sampled where its variance
outweighs that (a pessimistic constant mean).

Length-scale prior (``ls_prior``, optional): a Gamma(a, b) density on every length scale
``l_k`` (shape ``a``, rate ``b``; :data:`GAMMA_LS_PRIOR` = (3, 6), mean 0.5 and mode 1/3 of the
unit cube; BoTorch's former default for its GP models). The fit then maximises the
log posterior ``log p(y | theta) + sum_k (a log l_k - b l_k)`` (the density of ``log l_k``, the
variable optimised, up to a constant), whose gradient in ``log l_k`` gains ``a - b l_k``.
Without it the marginal likelihood of a few points in 5-D often puts a length scale at its
upper bound of 20, i.e. calls that parameter irrelevant (benchmarks/optimizers.py, README).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.linalg import lapack
from scipy.optimize import minimize

from .base import FloatArray

#: Diagonal jitter added to the kernel matrix (sklearn's ``GaussianProcessRegressor(alpha=1e-10)``).
JITTER = 1e-10
_LOG_2PI = math.log(2.0 * math.pi)
_C_BOUNDS = (1e-3, 1e3)
_LS_BOUNDS = (0.05, 20.0)
_NOISE_BOUNDS = (1e-8, 1e-1)
_LOG_KERNEL_FLOOR = -200.0
#: Gamma(shape, rate) prior on the length scales (module docstring)
GAMMA_LS_PRIOR = (3.0, 6.0)


def default_theta(dim: int) -> FloatArray:
    """The starting hyperparameters ``log [1, 0.3 .. 0.3, 1e-4]`` of a ``dim``-dimensional GP."""
    return np.log(np.concatenate([[1.0], np.full(dim, 0.3), [1e-4]]))


def theta_bounds(dim: int) -> FloatArray:
    """Bounds of the log hyperparameters, shape ``(dim + 2, 2)``."""
    rows = [_C_BOUNDS] + [_LS_BOUNDS] * dim + [_NOISE_BOUNDS]
    return np.log(np.asarray(rows, dtype=float))


def normalise(y: FloatArray, centre: str = "mean") -> tuple[FloatArray, float, float]:
    """``(y - m) / std`` with sklearn's convention (a zero std counts as 1), ``m`` and the std.

    ``m`` is the mean of ``y`` (``centre="mean"``, sklearn's ``normalize_y``), or its largest
    value (``"max"``): the GP's prior mean, which it reverts to away from the data, is then the
    worst observed value instead of the average one (module docstring).
    """
    mean = float(np.max(y)) if centre == "max" else float(np.mean(y))
    std = float(np.std(y))
    if std == 0.0 or not np.isfinite(std):
        std = 1.0
    return (y - mean) / std, mean, std


def rbf_factors(S: FloatArray, log_c: float) -> tuple[FloatArray, FloatArray]:
    """Both factors of ``c exp(-|s_i - s'_j|^2 / 2)`` as one matrix product, for :func:`rbf`.

    ``log c - |s - s'|^2 / 2 = s.s' + (log c - |s|^2 / 2) + (-|s'|^2 / 2)``: rows ``[s, log c -
    |s|^2 / 2, 1]`` times rows ``[s', 1, -|s'|^2 / 2]`` give the exponent in one GEMM, which leaves
    two passes over the result (clip, exp) instead of six.
    """
    half = 0.5 * np.einsum("ij,ij->i", S, S)
    ones = np.ones((len(S), 1))
    return np.hstack([S, (log_c - half)[:, None], ones]), np.hstack([S, ones, -half[:, None]])


def rbf(left: FloatArray, right: FloatArray, log_c: float, out: FloatArray | None = None) -> FloatArray:
    """The kernel ``c exp(-D / 2)`` between the rows behind ``left`` and ``right`` (:func:`rbf_factors`),
    into ``out`` (C-contiguous, ``(len(left), len(right))``) if given."""
    E = np.matmul(left, right.T, out=out)
    # D >= 0; below exp(-200) (< 1e-86 c) the kernel is set to c 1e-87: exp of a number below
    # -708 takes numpy's slow underflow path, four times the cost of the whole product
    np.clip(E, _LOG_KERNEL_FLOOR + log_c, log_c, out=E)
    return np.exp(E, out=E)


class MarginalLikelihood:
    """The log marginal likelihood of normalised targets ``y`` at unit-cube inputs ``U``, and its gradient.

    Calling it with ``theta`` returns ``(lml, d lml / d theta)``, or ``(-inf, 0)`` when the kernel
    matrix is not positive definite (as sklearn does). The ``n x n`` work arrays are allocated
    once and reused: fresh ones on every call of an optimiser cost more in page faults than the
    arithmetic. Only the lower triangle of ``K^-1`` is formed (``dpotri``); the sums of the
    gradient use the symmetry of ``K^-1`` and ``c R`` (module docstring).
    """

    def __init__(self, U: FloatArray, y: FloatArray, ls_prior: tuple[float, float] | None = None) -> None:
        self.U = np.ascontiguousarray(U, dtype=float)
        self.y = np.ascontiguousarray(y, dtype=float)
        self.ls_prior = ls_prior
        n = len(self.y)
        self._P = np.empty((n, n))  # c R
        self._A = np.empty((n, n), order="F")  # K, then L, then the lower triangle of K^-1
        self._diag = np.arange(n)

    def __call__(self, theta: FloatArray) -> tuple[float, FloatArray]:
        U, y, P, A, diag = self.U, self.y, self._P, self._A, self._diag
        n, d = U.shape
        c = math.exp(theta[0])
        noise = math.exp(theta[-1])
        S = U / np.exp(theta[1 : 1 + d])
        log_c = float(theta[0])
        left, right = rbf_factors(S, log_c)
        np.matmul(left, right.T, out=P)
        np.clip(P, _LOG_KERNEL_FLOOR + log_c, log_c, out=P)
        np.exp(P, out=P)  # c R, as rbf() (symmetric up to rounding)
        np.copyto(A.T, P)  # P is symmetric
        A[diag, diag] += noise + JITTER
        L, info = lapack.dpotrf(A, lower=1, clean=1, overwrite_a=1)
        if info != 0:
            return -math.inf, np.zeros_like(theta)
        alpha = lapack.dpotrs(L, y, lower=1)[0]
        lml = -0.5 * float(y @ alpha) - float(np.sum(np.log(np.diagonal(L)))) - 0.5 * n * _LOG_2PI
        T, info = lapack.dpotri(L, lower=1, overwrite_c=1)  # lower triangle of K^-1, zeros above
        if info != 0:  # pragma: no cover - L came from a successful factorisation
            return -math.inf, np.zeros_like(theta)
        t_diag = np.diagonal(T).copy()
        T.T[...] *= P  # Q = tril(K^-1) o c R, elementwise (P symmetric)
        q_row, q_col = T.sum(axis=1), T.sum(axis=0)
        QS = T @ S
        # sums over all (i, j) of K^-1 o c R [o D_k]: twice the lower triangle minus the diagonal
        kp = 2.0 * float(q_row.sum()) - c * float(t_diag.sum())
        kpd = 2.0 * ((S * S).T @ q_row + (S * S).T @ q_col - 2.0 * np.einsum("ik,ik->k", S, QS))
        B = P @ np.column_stack([alpha, alpha[:, None] * S])
        Pa = B[:, 0]
        apa = float(alpha @ Pa)
        apd = 2.0 * ((S * S).T @ (alpha * Pa)) - 2.0 * np.einsum("i,ik,ik->k", alpha, S, B[:, 1:])
        grad = np.empty_like(theta)
        grad[0] = 0.5 * (apa - kp)
        grad[1 : 1 + d] = 0.5 * (apd - kpd)
        grad[-1] = 0.5 * noise * (float(alpha @ alpha) - float(t_diag.sum()))
        if self.ls_prior is not None:
            a, b = self.ls_prior
            t = theta[1 : 1 + d]
            ls = np.exp(t)
            lml += float(np.sum(a * t - b * ls))
            grad[1 : 1 + d] += a - b * ls
        return lml, grad


def log_marginal_likelihood(theta: FloatArray, U: FloatArray, y: FloatArray,
                            ls_prior: tuple[float, float] | None = None) -> tuple[float, FloatArray]:
    """Log marginal likelihood of normalised targets ``y`` at inputs ``U`` and its gradient in ``theta``
    (plus the log length-scale prior, if given: the log posterior up to a constant)."""
    return MarginalLikelihood(U, y, ls_prior)(theta)


def fit_hyperparameters(
    U: FloatArray, y: FloatArray, starts: Sequence[FloatArray], maxiter: int,
    ls_prior: tuple[float, float] | None = None,
) -> tuple[FloatArray, float]:
    """Maximise the log marginal likelihood of the normalised targets ``y`` from each start (with
    ``ls_prior``, the log posterior: module docstring).

    L-BFGS-B (scipy) within :func:`theta_bounds`, at most ``maxiter`` iterations per start. Returns
    the best ``theta`` and its log marginal likelihood (posterior); ties go to the earlier start.
    """
    bounds = theta_bounds(U.shape[1])
    lml_fn = MarginalLikelihood(U, y, ls_prior)

    def neg(theta: FloatArray) -> tuple[float, FloatArray]:
        val, grad = lml_fn(theta)
        return -val, -grad

    best: tuple[FloatArray, float] | None = None
    for th0 in starts:
        res = minimize(
            neg, np.clip(th0, bounds[:, 0], bounds[:, 1]), method="L-BFGS-B", jac=True,
            bounds=bounds, options={"maxiter": maxiter},
        )
        lml = -float(res.fun)
        if best is None or lml > best[1]:
            best = (np.asarray(res.x, dtype=float), lml)
    assert best is not None
    return best


class GaussianProcess:
    """A GP fitted with fixed hyperparameters ``theta`` to targets ``y`` at unit-cube inputs ``U``.

    Attributes used by :class:`~nanoauv.tuning.acquisition.Posterior`: ``c``, ``ls``, ``Xs``
    (inputs divided by the length scales), the lower Cholesky factor ``L`` of the kernel matrix
    (Fortran order, for BLAS), ``alpha = K^-1 (y - mean) / std`` and the output normalisation
    ``y_mean``, ``y_std``. Should the kernel matrix not be positive definite, the diagonal jitter
    grows by factors of 100 until it is.
    """

    def __init__(self, U: FloatArray, y: FloatArray, theta: FloatArray, centre: str = "mean") -> None:
        n, d = U.shape
        self.theta = np.asarray(theta, dtype=float)
        self.c = math.exp(self.theta[0])
        self.ls = np.exp(self.theta[1 : 1 + d])
        self.noise = math.exp(self.theta[-1])
        yn, self.y_mean, self.y_std = normalise(np.asarray(y, dtype=float), centre)
        self.Xs = U / self.ls
        K = rbf(*rbf_factors(self.Xs, float(self.theta[0])), float(self.theta[0]))
        jitter = JITTER
        for _ in range(8):
            A = np.asfortranarray(K)
            A[np.arange(n), np.arange(n)] += self.noise + jitter
            L, info = lapack.dpotrf(A, lower=1, clean=1, overwrite_a=1)
            if info == 0:
                break
            jitter *= 100.0
        else:  # pragma: no cover - the noise bound keeps K well conditioned long before this
            raise np.linalg.LinAlgError("the GP kernel matrix is not positive definite")
        self.L = L
        self.alpha = lapack.dpotrs(L, yn, lower=1)[0]
