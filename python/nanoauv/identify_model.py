"""The Allan variance of the core's sensor error model, its synthetic output and the statistics of
an Allan-variance estimate: the mathematics of :func:`nanoauv.identify`.

The error model (``crates/nanoauv-core/src/sensors/stochastic.rs``, ``docs/models.md`` §4.1) is, per
axis, ``z = b_on + z_N + z_B + z_K``: a constant turn-on bias, white noise of PSD ``N²`` (discrete
standard deviation ``N / sqrt(dt)``), a first-order Gauss–Markov bias instability ``z_B`` of
correlation time ``T_c`` and a rate random walk of PSD ``K²``. The core parametrises ``z_B`` by the
bias-instability floor ``B``: its stationary variance is

    s_B² = B² ln 2 / (π 0.4365²)        (driving-noise PSD q_B = 2 s_B² / T_c),

so that the Allan-deviation peak of the process, about ``0.62 s_B = 0.67 B``, matches the flicker
floor ``sqrt(2 ln 2 / π) B = 0.664 B`` (Farrell 2022). The terms are independent, so their Allan
variances add (the constant bias has none):

* white noise: ``σ²(τ) = N² / τ`` (exact for the sampled sequence, τ = m dt);
* rate random walk: ``σ²(τ) = K² τ / 3``;
* Gauss–Markov (IEEE Std 952-1997 annex C; El-Sheimy et al. 2008, eq. 13), ``x = τ / T_c``:
  ``σ²(τ) = s_B² (2x − 3 + 4 e^(−x) − e^(−2x)) / x²``, which tends to ``q_B τ / 3`` for τ ≪ T_c (a
  rate random walk) and to ``2 s_B² T_c / τ`` for τ ≫ T_c (white noise); near x = 0 it is summed as
  a series (the closed form cancels).

The random walk and Gauss–Markov formulas are those of the continuous processes; the core samples
them exactly at dt (``z_K`` and an exactly discretised AR(1)), whose Allan variance differs by a
relative ``O((dt/τ)²)`` (``dt² / (2τ²) = 0.5 %`` of the term at τ = 10 dt) and ``O(dt / T_c)``,
far below the statistical uncertainty of any estimate.

Quantisation (``resolution``) rounds every sample independently: when the noise spans many quanta
q, the rounding error is white with variance ``q² / 12`` per sample, i.e. it adds ``q² dt / 12`` to
``N²`` (for the RM3100's 13 nT at 100 Hz, 0.06 % of its N; less for the STIM300). The fitted N
therefore includes it.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import lfilter
from scipy.special import digamma, polygamma

__all__ = ["BIAS_INSTABILITY_FACTOR", "FLOOR", "gm_stationary_var", "gm_shape", "gm_shape_dlog", "avar_terms", "model_avar",
           "model_avar_jac", "model_adev", "synthetic", "synthetic_blocks", "oadev_strided", "edf_overlapping", "log_chi2_moments"]

#: Farrell's constant of the core (``stochastic::BIAS_INSTABILITY_FACTOR``).
BIAS_INSTABILITY_FACTOR = 0.4365
#: The bias-instability floor of the Allan deviation of a flicker bias B: ``sqrt(2 ln 2 / π) B``.
FLOOR = math.sqrt(2.0 * math.log(2.0) / math.pi)


def gm_stationary_var(b: np.ndarray | float) -> np.ndarray:
    """Stationary variance ``B² ln 2 / (π 0.4365²)`` of the core's bias-instability process of floor B."""
    b = np.asarray(b, dtype=float)
    return b * b * math.log(2.0) / (math.pi * BIAS_INSTABILITY_FACTOR**2)


# Taylor coefficients of gm_shape below x = 0.05: sum_{n>=3} (-1)^n (4 - 2^n) x^(n-2) / n!, highest first.
_SERIES = np.array([(-1) ** n * (4.0 - 2.0**n) / math.factorial(n) for n in range(11, 2, -1)])


def gm_shape(x: np.ndarray | float) -> np.ndarray:
    """``(2x − 3 + 4 e^(−x) − e^(−2x)) / x²``: the Allan variance of a unit-variance Gauss–Markov
    process at ``x = τ / T_c`` (a series below x = 0.05, where the closed form cancels)."""
    x = np.atleast_1d(np.asarray(x, dtype=float))
    out = np.empty_like(x)
    small = x < 0.05
    if small.any():
        xs = x[small]
        acc = np.full_like(xs, _SERIES[0])
        for c in _SERIES[1:]:  # Horner
            acc = acc * xs + c
        out[small] = acc * xs
    if not small.all():
        xb = x[~small]
        out[~small] = (2.0 * xb - 3.0 + 4.0 * np.exp(-xb) - np.exp(-2.0 * xb)) / (xb * xb)
    return out


def gm_shape_dlog(x: np.ndarray | float) -> np.ndarray:
    """``x d(gm_shape)/dx = 2 (1 − e^(−x))² / x − 2 gm_shape(x)`` (no cancellation: the two terms
    are about 2x and 4x/3 for small x)."""
    x = np.atleast_1d(np.asarray(x, dtype=float))
    return 2.0 * np.expm1(-x) ** 2 / x - 2.0 * gm_shape(x)


def avar_terms(tau: np.ndarray, n: float, b: float, k: float, t_c: float) -> dict[str, np.ndarray]:
    """The Allan variance of each term at ``tau`` (s): ``{"N": N²/τ, "B": Gauss–Markov, "K": K²τ/3}``."""
    tau = np.asarray(tau, dtype=float)
    return {"N": n * n / tau, "B": gm_stationary_var(b) * gm_shape(tau / t_c).reshape(tau.shape),
            "K": k * k * tau / 3.0}


def model_avar(tau: np.ndarray, n: float, b: float, k: float, t_c: float) -> np.ndarray:
    """The Allan variance of the whole error model (unit² of the sensor) at ``tau`` (s)."""
    t = avar_terms(tau, n, b, k, t_c)
    return t["N"] + t["B"] + t["K"]


def model_avar_jac(tau: np.ndarray, n: float, b: float, k: float, t_c: float) -> tuple[np.ndarray, np.ndarray]:
    """The model's Allan variance at ``tau`` and its derivatives with respect to ln N, ln B, ln K
    and ln T_c (shape ``(len(tau), 4)``)."""
    tau = np.asarray(tau, dtype=float)
    x = tau / t_c
    s2 = gm_stationary_var(b)
    white, gm, rrw = n * n / tau, s2 * gm_shape(x), k * k * tau / 3.0
    jac = np.stack([2.0 * white, 2.0 * gm, 2.0 * rrw, -s2 * gm_shape_dlog(x)], axis=1)
    return white + gm + rrw, jac


def model_adev(tau: np.ndarray, n: float, b: float, k: float, t_c: float) -> np.ndarray:
    """The Allan deviation of the error model (unit of the sensor) at ``tau`` (s)."""
    return np.sqrt(model_avar(tau, n, b, k, t_c))


def synthetic(rng: np.random.Generator, size: int, dt: float, n: float, b: float, k: float,
              t_c: float) -> np.ndarray:
    """``size`` samples of the error model as the core draws them (``StochasticError::sample_error``):
    white ``N / sqrt(dt)``, the exactly discretised Gauss–Markov process started from its
    stationary distribution, the random walk ``K sqrt(dt)`` per step from zero (no turn-on bias, no
    quantisation)."""
    e = rng.standard_normal((3, size))
    y = (n / math.sqrt(dt)) * e[0]
    s = math.sqrt(float(gm_stationary_var(b)))
    if s > 0.0:
        phi = math.exp(-dt / t_c)
        x0 = s * rng.standard_normal()
        y += lfilter([s * math.sqrt(max(0.0, 1.0 - phi * phi))], [1.0, -phi], e[1], zi=[phi * x0])[0]
    if k > 0.0:
        y += np.cumsum((k * math.sqrt(dt)) * e[2])
    return y


def _chol2(vu: float, vd: float, c: float) -> tuple[float, float, float]:
    """``U = l11 z1``, ``D = l21 z1 + l22 z2`` with Var U = vu, Var D = vd, Cov = c (semi-definite)."""
    l11 = math.sqrt(max(vu, 0.0))
    l21 = c / l11 if l11 > 0 else 0.0
    return l11, l21, math.sqrt(max(vd - l21 * l21, 0.0))


def synthetic_blocks(rng: np.random.Generator, n_blocks: int, block: int, dt: float, n: float, b: float,
                     k: float, t_c: float) -> np.ndarray:
    """The means of ``n_blocks`` consecutive blocks of ``block`` samples of :func:`synthetic`, drawn
    exactly without drawing the samples.

    Per block the white noise's mean is ``N(0, N² / (dt block))``; the random walk and the
    Gauss–Markov state enter through the level at the block's start ``L_j`` and, per block, a
    Gaussian pair ``(U_j, D_j)`` (the weighted sum of the block's increments that its mean sees,
    and their sum that carries to the next block's start) of known covariance: for the random walk
    ``M_j = L_j + U_j``, ``L_(j+1) = L_j + D_j``; for the Gauss–Markov process ``M_j = a L_j + U_j``,
    ``L_(j+1) = φ^block L_j + D_j``, ``L_0`` stationary. The overlapping Allan deviation of these
    means at cluster size j equals that of the samples at m = j block, with the clusters starting
    every ``block`` samples.
    """
    bsz = int(block)
    z = rng.standard_normal((5, n_blocks))
    out = (n / math.sqrt(dt * bsz)) * z[0]
    if k > 0.0:  # increments e_l ~ N(0, K² dt), l = 0..block-1; U = sum (block - l) e_l / block, D = sum e_l
        q = k * k * dt
        l11, l21, l22 = _chol2(q * (bsz + 1) * (2 * bsz + 1) / (6.0 * bsz), q * bsz, q * (bsz + 1) / 2.0)
        d = l21 * z[1] + l22 * z[2]
        level = np.concatenate(([0.0], np.cumsum(d[:-1])))
        out += level + l11 * z[1]
    s = math.sqrt(float(gm_stationary_var(b)))
    if s > 0.0:  # x_i = phi x_(i-1) + w_i, var w = s² (1 - phi²)
        phi = math.exp(-dt / t_c)
        pw = phi ** np.arange(bsz + 1)  # phi^0 .. phi^block
        vw = s * s * -math.expm1(-2.0 * dt / t_c)
        c = np.cumsum(pw[:bsz])[::-1]  # c_l = sum_{i=0}^{block-1-l} phi^i
        g = pw[:bsz][::-1]  # phi^(block-1-l)
        a = float(np.sum(pw[1:])) / bsz
        l11, l21, l22 = _chol2(vw * float(np.dot(c, c)) / bsz**2, vw * float(np.dot(g, g)),
                               vw * float(np.dot(c, g)) / bsz)
        d = l21 * z[3] + l22 * z[4]
        l0 = s * rng.standard_normal()
        level = np.concatenate(([l0], lfilter([1.0], [1.0, -pw[bsz]], d[:-1], zi=[pw[bsz] * l0])[0]))
        out += a * level + l11 * z[3]
    return out


def oadev_strided(y: np.ndarray, ms: np.ndarray, per_cluster: int = 16) -> np.ndarray:
    """Overlapping Allan deviation of ``y`` at cluster sizes ``ms`` (samples), with the clusters
    starting every ``max(1, m // per_cluster)`` samples instead of every sample.

    With ``per_cluster = m`` or more this is exactly the overlapping estimator of ``allantools.oadev``
    (clusters at every sample); with 16 starts per cluster length it keeps almost all of its
    precision (neighbouring clusters overlap by 15/16) at a fraction of the cost. The parametric
    bootstrap of :func:`nanoauv.identify` uses it for its replicates. Unit of ``y``.
    """
    y = np.asarray(y, dtype=float)
    p = np.concatenate(([0.0], np.cumsum(y - y.mean())))
    out = np.empty(len(ms))
    for i, m in enumerate(np.asarray(ms, dtype=int)):
        s = max(1, int(m) // per_cluster)
        hi = p[2 * m::s]
        cnt = len(hi)
        d = hi - 2.0 * p[m::s][:cnt] + p[::s][:cnt]
        out[i] = math.sqrt(float(np.einsum("i,i->", d, d)) / (2.0 * cnt)) / m  # not BLAS: no thread spin-up
    return out


def edf_overlapping(n_samples: int, m: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Equivalent degrees of freedom of the overlapping Allan variance of ``n_samples`` rate samples
    at cluster sizes ``m``, for the frequency-noise exponents ``alpha`` (0 white, −1 flicker, −2
    random walk; fractional values interpolate linearly): ``allantools.edf_simple`` (NIST SP 1065
    table 5), at least 1."""
    import allantools

    n_phase = n_samples + 1
    out = np.empty(len(m))
    for i, (mi, a) in enumerate(zip(np.asarray(m, dtype=float), np.asarray(alpha, dtype=float))):
        a = min(0.0, max(-2.0, float(a)))
        lo, hi = math.floor(a), math.ceil(a)
        e_lo = float(allantools.edf_simple(n_phase, mi, int(lo)))
        e_hi = e_lo if hi == lo else float(allantools.edf_simple(n_phase, mi, int(hi)))
        w = a - lo
        out[i] = max(1.0, (1.0 - w) * e_lo + w * e_hi)
    return out


def log_chi2_moments(edf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation of ``ln(χ²_ν / ν)`` for ν = ``edf``: the bias ``ψ(ν/2) − ln(ν/2)``
    and spread ``sqrt(ψ'(ν/2))`` of the log of an Allan-variance estimate relative to the truth."""
    h = 0.5 * np.asarray(edf, dtype=float)
    return digamma(h) - np.log(h), np.sqrt(polygamma(1, h))
