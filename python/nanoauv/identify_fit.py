"""The fit of one axis for :func:`nanoauv.identify`: weighted least squares of the log Allan
variance, profile-likelihood intervals calibrated by a parametric bootstrap.

**Fit.** The Allan deviation of the samples (``allantools.oadev``) at ``points_per_decade`` cluster
sizes per decade from ``tau_min`` to ``tau_max``; the model's (:mod:`nanoauv.identify_model`) log
Allan variance is fitted in the logs of N, B, K, T_c within wide bounds around the data (T_c from
``tau_min`` to 100 log lengths). An estimate with ν equivalent degrees of freedom (NIST SP 1065
table 5 through ``allantools.edf_simple``, for the noise type the fitted model's local slope gives)
is ``σ² χ²_ν / ν``: its log has the mean ``ψ(ν/2) − ln(ν/2)`` (subtracted from the data) and the
standard deviation ``sqrt(ψ'(ν/2))`` (the weight). Weights and fit alternate three times, the first
with white-noise weights; the first fit starts from five values of T_c. Dense algebra runs on one
BLAS thread (small matrices: more threads only contend, and one thread is reproducible).

**Intervals.** Profile likelihood: the interval of a parameter is the set of its values whose best
fit (the other three re-fitted) exceeds the best fit's weighted sum of squares by at most a
threshold. Were the estimates at different τ independent, the increase at the true value would be
χ²_1 distributed; they are strongly correlated (neighbouring τ share most samples: correlation
about 0.8), which makes the sum of squares too sharp, about κ χ²_1 with κ ≈ 1.5–4. κ is calibrated
per parameter by a parametric bootstrap: B logs of the same length are drawn from the fitted model
(:func:`~nanoauv.identify_model.synthetic_blocks`) and fitted the same way, and κ̂ is the mean, over
the replicates, of the increase of their sum of squares when the parameter is held at its true (the
fitted) value (at least 1). The threshold is ``κ̂ F_(1,B)(level)``: with κ estimated from B
replicates, the increase over κ̂ is F(1, B) distributed, as a mean over its estimated spread is t
distributed (``bootstrap=0``: the uncalibrated ``χ²_1(level)``, too narrow). For a parameter whose
fit sits at a search bound (B or K = 0), the replicates' increase is zero half the time; it takes
the largest κ̂ of the four. Unlike bootstrap percentiles, a profile interval reaches zero when the
log is consistent with no such term, whatever the fit's point (coverage: ``benchmarks/
identify_validation.py --coverage``, docs/figures/identification_table.md). The replicates take cluster starts every ``block = max(1, m_min // 4)`` samples and
16 per cluster length (:func:`~nanoauv.identify_model.oadev_strided`) rather than every sample:
nearly the precision of the full estimator (it can only make κ̂ slightly large).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import brentq, least_squares
from scipy.stats import chi2
from scipy.stats import f as f_dist

from .identify_model import (
    FLOOR,
    edf_overlapping,
    log_chi2_moments,
    model_avar,
    model_avar_jac,
    oadev_strided,
    synthetic_blocks,
)

__all__ = ["AxisFit", "fit_axis", "grid"]


@dataclass(frozen=True)
class AxisFit:
    """One axis: the fit grid (``tau`` s, ``adev``, ``edf``), the fitted ``params`` (N, B, K, T_c;
    SI; B or K 0 when the fit sits at its lower bound), the interval ``lower``/``upper`` (where it reaches a
    search bound: 0 for B and K, the bound for N and T_c; inf above), ``at_bound`` (−1 lower, +1 upper, 0 inside, per end: shape
    (4, 2)), the profile thresholds ``kappa``, the bootstrap ``replicates`` (B rows of the four
    parameters), ``chi2_dof``, the wide ``display_tau``/``display_adev`` curve and the ``quantum``."""

    instrument: str
    axis: str
    column: str
    tau: np.ndarray
    adev: np.ndarray
    edf: np.ndarray
    params: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    at_bound: np.ndarray
    kappa: np.ndarray
    replicates: np.ndarray
    chi2_dof: float
    display_tau: np.ndarray
    display_adev: np.ndarray
    quantum: float | None

    def model(self, tau: np.ndarray) -> np.ndarray:
        """The fitted model's Allan deviation at ``tau`` (s)."""
        return np.sqrt(model_avar(np.asarray(tau, dtype=float), *self.params))


def grid(dt: float, n: int, tau_min: float, tau_max: float, per_decade: int) -> tuple[np.ndarray, int]:
    """Cluster sizes m (samples) from tau_min to tau_max, all multiples of the bootstrap's block
    ``max(1, m_min // 4)``, and that block."""
    m0, m1 = max(1, round(tau_min / dt)), min((n - 1) // 2, round(tau_max / dt))
    block = max(1, m0 // 4)
    j0, j1 = math.ceil(m0 / block), m1 // block
    k = max(2, int(math.ceil(per_decade * math.log10(j1 / j0))) + 1)
    return block * np.unique(np.round(np.logspace(math.log10(j0), math.log10(j1), k)).astype(int)), block


class _Problem:
    """The weighted least squares of one axis (log parameters x, bounds lo/hi); costs are the full
    sums of squares."""

    def __init__(self, tau: np.ndarray, sd: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
        self.tau, self.sd, self.lo, self.hi = tau, sd, lo, hi

    def solve(self, target: np.ndarray, starts: list[np.ndarray], tol: float = 1e-10,
              fixed: tuple[int, float] | None = None) -> tuple[np.ndarray, float]:
        """The best of the fits from ``starts`` (with parameter ``fixed[0]`` held at ``fixed[1]``)."""
        free = [i for i in range(4) if fixed is None or i != fixed[0]]
        x = np.empty(4)

        def full(xf: np.ndarray) -> np.ndarray:
            x[free] = xf
            if fixed is not None:
                x[fixed[0]] = fixed[1]
            return np.exp(x)

        def resid(xf: np.ndarray) -> np.ndarray:
            return (target - np.log(model_avar(self.tau, *full(xf)))) / self.sd

        def jac(xf: np.ndarray) -> np.ndarray:
            v, d = model_avar_jac(self.tau, *full(xf))
            return -d[:, free] / (v * self.sd)[:, None]

        lo, hi = self.lo[free], self.hi[free]
        best: Any = None
        for x0 in starts:
            r = least_squares(resid, np.clip(x0[free], lo + 1e-12, hi - 1e-12), jac=jac, bounds=(lo, hi),
                              method="trf", xtol=tol, ftol=tol, gtol=tol, max_nfev=400)
            if best is None or r.cost < best.cost:
                best = r
        out = np.empty(4)
        out[free] = best.x
        if fixed is not None:
            out[fixed[0]] = fixed[1]
        return out, 2.0 * float(best.cost)


def _bounds(tau: np.ndarray, adev: np.ndarray, duration: float) -> tuple[np.ndarray, np.ndarray]:
    n0 = adev[0] * math.sqrt(tau[0])
    k_max = float(np.max(adev * np.sqrt(3.0 / tau)))
    k_min = float(np.min(adev * np.sqrt(3.0 / tau)))
    lo = np.log([n0 * 1e-4, float(adev.min()) / FLOOR * 1e-4, k_min * 1e-4, tau[0]])
    hi = np.log([n0 * 10.0, float(adev.max()) / FLOOR * 10.0, k_max * 10.0, duration * 100.0])
    return lo, hi


def _starts(tau: np.ndarray, adev: np.ndarray) -> list[np.ndarray]:
    n0 = adev[0] * math.sqrt(tau[0]) * 0.95
    b0 = float(adev.min()) / FLOOR * 0.7
    k0 = adev[-1] * math.sqrt(3.0 / tau[-1]) * 0.5
    t_at_min = tau[int(np.argmin(adev))] / 1.89
    return [np.log([n0, b0, k0, tc]) for tc in (t_at_min, tau[-1] / 30.0, tau[-1] / 3.0, 3.0 * tau[-1],
                                                 30.0 * tau[-1])]


def _slope_alpha(tau: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Frequency-noise exponent alpha = −1 − (log-log slope of the model's Allan variance)."""
    h = 1.01
    mu = (np.log(model_avar(tau * h, *theta)) - np.log(model_avar(tau / h, *theta))) / (2.0 * math.log(h))
    return np.clip(-1.0 - mu, -2.0, 0.0)


def _end(prob: _Problem, target: np.ndarray, x: np.ndarray, cost: float, j: int, q: float,
         bound: float) -> float | None:
    """The end of the profile interval of parameter j (log) towards ``bound``; None if the profile
    stays below the threshold up to the bound."""
    warm = [x]

    def f(v: float) -> float:  # warm-started from the previous point of the profile, and from the fit
        xv, cv = prob.solve(target, [warm[0], x] if warm[0] is not x else [x], tol=1e-7, fixed=(j, v))
        warm[0] = xv
        return cv - cost - q

    if f(bound) <= 0.0:
        return None
    warm[0] = x
    return float(brentq(f, x[j], bound, xtol=0.005))  # 0.5 % in the parameter


def fit_axis(instrument: str, axis: str, column: str, y: np.ndarray, dt: float, *, tau_min: float,
             tau_max: float, per_decade: int, bootstrap: int, rng: np.random.Generator,
             level: float) -> AxisFit:
    """Fit one axis's samples ``y`` (period ``dt`` s); see the module documentation."""
    import allantools

    n = len(y)
    m, block = grid(dt, n, tau_min, tau_max, per_decade)
    tau = m * dt
    tau_at, adev, _, _ = allantools.oadev(y, rate=1.0 / dt, data_type="freq", taus=tau)
    if len(tau_at) != len(tau) or not np.all(adev > 0):
        raise ValueError(f"column '{column}': the Allan deviation is zero at some averaging time (a constant signal?)")
    lo, hi = _bounds(tau, adev, n * dt)
    lnv = 2.0 * np.log(adev)
    alpha, starts = np.zeros_like(tau), _starts(tau, adev)
    for _ in range(3):
        edf = edf_overlapping(n, m, alpha)
        bias, sd = log_chi2_moments(edf)
        prob = _Problem(tau, sd, lo, hi)
        x, cost = prob.solve(lnv - bias, starts)
        starts = [x]  # the weights move the optimum a little: the next pass starts from it
        alpha = _slope_alpha(tau, np.exp(x))
    reps, dev = np.empty((bootstrap, 4)), np.empty((bootstrap, 4))
    for b in range(bootstrap):
        means = synthetic_blocks(rng, n // block, block, dt, *np.exp(x))
        target = 2.0 * np.log(oadev_strided(means, m // block)) - bias
        reps[b], cb = prob.solve(target, [x], tol=1e-6)
        for j in range(4):
            dev[b, j] = max(0.0, prob.solve(target, [reps[b], x], tol=1e-6, fixed=(j, x[j]))[1] - cb)
    kappa = np.maximum(1.0, dev.mean(axis=0)) if bootstrap else np.ones(4)
    at_edge = (x <= lo + 0.01) | (x >= hi - 0.01)
    if at_edge.any():  # a fit at its bound: the replicates' increase there is half zeros; take the largest kappa
        kappa[at_edge] = kappa.max()
    # D / kappa_hat ~ F(1, B) when D ~ kappa chi²_1 and kappa_hat ~ kappa chi²_B / B
    q1 = float(f_dist.ppf(level, 1, bootstrap)) if bootstrap else float(chi2.ppf(level, 1))
    lower, upper, at_bound = np.empty(4), np.empty(4), np.zeros((4, 2), dtype=int)
    for j in range(4):
        a, b_ = (_end(prob, lnv - bias, x, cost, j, kappa[j] * q1, bound) for bound in (lo[j], hi[j]))
        at_bound[j] = (-1 if a is None else 0, 1 if b_ is None else 0)
        lower[j] = (0.0 if j in (1, 2) else math.exp(lo[j])) if a is None else math.exp(a)  # B, K: no such term
        upper[j] = math.inf if b_ is None else math.exp(b_)
    params = np.exp(x)
    for j in (1, 2):  # B, K at the lower bound: the log shows no such term
        if x[j] <= lo[j] + 0.01:
            params[j] = 0.0
    top = (n - 1) // 3
    dm = np.unique(np.round(np.logspace(0.0, math.log10(max(top, 2)), max(2, int(8 * math.log10(max(top, 10)))))))
    d_tau, d_adev, _, _ = allantools.oadev(y, rate=1.0 / dt, data_type="freq", taus=dm * dt)
    return AxisFit(instrument, axis, column, tau, np.asarray(adev), edf, params, lower, upper, at_bound, kappa,
                   np.exp(reps), float(cost / max(1, len(tau) - 4)), np.asarray(d_tau), np.asarray(d_adev),
                   _quantum(y))


def _quantum(y: np.ndarray) -> float | None:
    """The quantisation step of ``y`` if every sample is a multiple of one (within 5 % of a step)."""
    u = np.unique(y)
    if len(u) < 3 or len(u) > 0.5 * len(y):
        return None
    q = float(np.min(np.diff(u)))
    if not q > 0:
        return None
    k = (u - u[0]) / q
    return q if float(np.max(np.abs(k - np.round(k)))) < 0.05 else None
