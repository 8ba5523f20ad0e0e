"""Bayesian optimisation with crash constraints and an inequality constraint.

Built from scikit-optimize's space (``skopt.space.Space``) and the initial point generators of
``skopt.sampler``; the GP is :mod:`nanoauv.tuning.gp` (the model of skopt's
``GaussianProcessRegressor``, in numpy). ``skopt.Optimizer`` itself can take neither a crashed
evaluation nor a constraint, and it refits all GP hyperparameters from scratch on every tell
(``benchmarks/bo_overhead.py`` times one ask+tell of both at 225 observations in 5-D;
``docs/performance.md`` has the numbers).

Model (inputs scaled to the unit cube):

* Objective GP on log J (``y_transform="log"``): ``ConstantKernel * RBF(length_scale per
  dimension) + WhiteKernel`` (squared-exponential ARD kernel as in the paper), the targets
  scaled to unit variance and centred on the worst observation (``prior_mean="max"``), a
  Gamma(3, 6) prior on the length scales (``lengthscale_prior="gamma"``). These three, and the
  scrambled Sobol initial design, are the profile's defaults since issue 16 (``tuner.bo_*``;
  before: J itself, centred on the mean, ``normalize_y=True``, maximum marginal likelihood,
  skopt's shifted Sobol lattice); the paper does not give them.
* Crash constraint by *virtual data points* (Stenger et al. 2022): a crashed
  evaluation enters the objective GP with the worst (largest) J observed
  among the non-crashed evaluations told so far, and the constraint GP with
  the worst g. The acquisition thus avoids the crash region without a
  separate classifier. This is the paper's and the default (``crash_model="virtual"``).
  ``crash_model="classifier"`` (ours, not the paper's) fits the GPs on the non-crashed
  evaluations only and models the crash indicator (1 crashed, 0 not) with a third GP ``c``
  (same kernel, centred on its mean): the acquisition is weighted by the probability of no
  crash, ``P(c(x) < 1/2)`` (EI and CEI: ``log EI + log P(g <= g_max) + log P(c < 1/2)``;
  CMES: its value times ``P(c < 1/2)``, and the samples of ``y*`` count only where the sampled
  ``c`` is below 1/2). A virtual point says "J here is as bad as the worst seen", which the
  smooth J model spreads over the neighbourhood of a crash; the classifier says only "a crash
  is likely here", so J next to a crash boundary is modelled from the evaluations there.
* Inequality constraint ``g <= g_max`` by a second, independent GP on g.
* Acquisition ``"cei"``: constrained expected improvement,
  ``EI(x) * P(g(x) <= g_max)`` (Gardner et al. 2014), maximised in log space
  (LogEI) so it never becomes numerically flat; while no feasible point is
  known it maximises ``P(g <= g_max)``. ``"cmes"``: constrained max-value
  entropy search (Perrone et al. 2019), the paper's choice and the default, with samples of
  the feasible minimum ``y*`` drawn from joint posterior samples of f and g on
  a candidate set.
* Batches (``ask(n)`` with ``n > 1`` or asks before tells): constant liar;
  pending points enter the objective GP with the liar value (``"min"``,
  ``"mean"`` or ``"max"`` of the observed J) and the constraint GP with its
  posterior mean (kriging believer).
* Acquisition optimisation: a scrambled Sobol candidate set (default 2048
  points) plus Gaussian perturbations of the best observations, scored in
  one vectorised pass, then L-BFGS-B (scipy) polishing of the best few
  candidates with the analytic gradient of the acquisition
  (:meth:`~nanoauv.tuning.acquisition.Posterior.predict_grad`). All randomness
  is drawn from generators seeded by ``(seed, n_told, n_pending)``.
* Hyperparameters: optimised (marginal likelihood, L-BFGS-B with its analytic
  gradient) only at checkpoints of the told count (every ``hyper_every`` = 5
  tells while the data set is small, then every ~7 % growth: every 15 tells at
  225 observations). Every third checkpoint is an *anchor*: a cold fit from
  the default hyperparameters to convergence (the first checkpoint also from
  ``n_restarts`` random starts); the checkpoints between are warm-started from
  the one before, at most ``hyper_maxiter`` iterations. Between checkpoints
  the GP is refitted with fixed hyperparameters (one Cholesky). The
  hyperparameters at a checkpoint are thus a pure function of the told
  history, so a replayed history yields exactly the same hyperparameters and
  proposals, and a resumed study recomputes at most three fits (the last
  anchor and the checkpoints after it), not the whole chain.

Initial design: ``n_initial`` points (default ``2 * d + 1``, i.e. 11 in 5-D)
from SciPy's Owen-scrambled Sobol sequence (the default), ``skopt.sampler.Sobol``
(``initial_design="sobol"``), ``Lhs`` (maximin) or uniform random; the design
point number ``k = n_told + n_pending`` is proposed while ``k < n_initial``.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any, TypedDict

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

from . import trust_region
from .acquisition import (
    Acquisition,
    Posterior,
    cmes,
    cmes_grad,
    log_expected_improvement,
    log_expected_improvement_grad,
    log_prob_feasible,
    log_prob_feasible_grad,
    negated,
)
from .base import (
    DEFAULT_BUDGET,
    BoolArray,
    FloatArray,
    Optimizer,
    child_rng,
    validate_positive_int,
)
from .gp import GAMMA_LS_PRIOR, GaussianProcess, default_theta, fit_hyperparameters, normalise, theta_bounds

_LIARS = ("min", "mean", "max")
_CRASH_MODELS = ("virtual", "classifier")
#: The crash classifier's threshold on its GP of the crash indicator (1 crashed, 0 not).
_CRASH_THRESHOLD = 0.5
#: Every this many checkpoints the hyperparameter chain restarts from the defaults (see ``_theta``).
_ANCHOR_EVERY = 3
#: Relative tolerance on the acquisition value that ends a polishing run (scipy's default 2.2e-9
#: cost 40-70 % more evaluations for gains below 1e-6 of the value).
_POLISH_FTOL = 1e-6
#: L-BFGS-B iteration cap of a cold hyperparameter fit: in effect to convergence (the fits seen
#: take 10-70 iterations); the cap bounds what a pathological marginal likelihood can cost.
_COLD_MAXITER = 200



class _TrainingBase(TypedDict):
    U: FloatArray
    yJ: FloatArray
    ok: BoolArray
    feasible: BoolArray


class _Training(_TrainingBase, total=False):
    """Training data of the GPs (:meth:`BayesianOptimizer._training`): unit-cube inputs, J with
    virtual data for crashes, the non-crashed and the feasible masks; ``yg`` (g with virtual
    data) only with a constraint. With the crash classifier the first four hold the non-crashed
    evaluations only, and ``Uc``, ``yc`` every evaluation and its crash indicator (1 crashed)."""

    yg: FloatArray
    Uc: FloatArray
    yc: FloatArray


def _log_prob_below(post: Posterior, threshold: float) -> Acquisition:
    """``U -> log P(h(U) <= threshold)`` under the GP posterior of ``h`` (the constraint g, or the
    crash indicator), with its gradient when asked."""

    def f(U: FloatArray, grad: bool) -> tuple[FloatArray, FloatArray | None]:
        if not grad:
            m, s = post.predict(U)
            return log_prob_feasible(m, s, threshold), None
        m, s, dm, ds = post.predict_grad(U)
        v, a, b = log_prob_feasible_grad(m, s, threshold)
        return v, a[:, None] * dm + b[:, None] * ds

    return f


class BayesianOptimizer(Optimizer):
    """Constrained Bayesian optimisation with crash handling; see module docstring.

    Parameters beyond those of :class:`~nanoauv.tuning.base.Optimizer`:

    acquisition
        ``"cmes"`` (constrained max-value entropy search, Perrone et al. 2019: the paper's) or
        ``"cei"`` (constrained EI; ``"ei"`` is an alias). Default None: the paper profile's
        ``tuner.bo_acquisition`` (owned by the core), i.e. ``"cmes"``.
    n_initial
        Initial design size, default ``2 * d + 1`` (capped at the budget).
    initial_design
        ``"scrambled-sobol"`` (SciPy's Owen-scrambled Sobol points), ``"sobol"``
        (scikit-optimize's Sobol sequence with a random shift, whose points lie on a shifted
        lattice: in seed 1 the design holds a3 = -3.0, 0.0 and 1.5; the default before issue 16),
        ``"lhs"`` (maximin) or ``"random"``. Default None: the profile's
        ``tuner.bo_initial_design``, ``"scrambled-sobol"``.
    n_candidates, n_local, n_polish, polish_maxiter
        Acquisition optimiser: Sobol candidates, local perturbations of the
        best observations, number of L-BFGS-B restarts and their iteration cap.
    hyper_every, n_restarts, hyper_maxiter
        Re-optimise GP hyperparameters every ``hyper_every`` tells; random
        restarts of the first (cold) hyperparameter fit; L-BFGS-B iteration
        cap of the warm-started fits.
    prior_mean
        ``"max"`` (the targets centred on the worst observation, for both GPs: unexplored space
        is predicted bad; :func:`nanoauv.tuning.gp.normalise`) or ``"mean"`` (centred on their
        mean, sklearn's ``normalize_y``; the default before issue 16). Default None: the
        profile's ``tuner.bo_prior_mean``, ``"max"``.
    lengthscale_prior
        ``"gamma"`` (the hyperparameters maximise the posterior with a Gamma(3, 6) prior on every
        length scale, :mod:`nanoauv.tuning.gp`) or ``"none"`` (maximum marginal likelihood; the
        default before issue 16). Default None: the profile's ``tuner.bo_lengthscale_prior``,
        ``"gamma"``. These defaults and ``y_transform``'s were chosen with
        ``benchmarks/optimizers.py`` (README, "Tuner benchmark").
    crash_model
        ``"virtual"`` (virtual data points for crashes, the paper's) or ``"classifier"`` (a GP
        of the crash indicator weights the acquisition by the probability of no crash; module
        docstring). Default ``"virtual"``.
    trust_region
        Propose inside a trust region around the best feasible point (TuRBO-1, Eriksson et al.
        2019; :meth:`trust_region_box`) instead of the whole box. Default False.
    liar
        Constant-liar value for pending points: ``"min"`` (default), ``"mean"``, ``"max"``.
    xi
        EI exploration margin on the (transformed, unnormalised) J scale.
    y_transform
        ``"log"`` (the objective GP models log J; J must be positive) or ``"none"`` (J itself,
        the default before the tuner benchmark's second round; stored as ``None``). Default
        None: the profile's ``tuner.bo_y_transform``, ``"log"``.
    cmes_samples, cmes_candidates
        Number of ``y*`` samples and size of the candidate set they are drawn on.
    blas_threads
        BLAS threads used while proposing (default 1: fastest for these small
        matrices and bit-reproducible).
    """

    name = "bo"

    def __init__(
        self,
        *,
        bounds: Any = None,
        budget: int = DEFAULT_BUDGET,
        seed: int = 0,
        g_max: float | None = None,
        acquisition: str | None = None,
        n_initial: int | None = None,
        initial_design: str | None = None,
        n_candidates: int = 2048,
        n_local: int = 512,
        n_polish: int = 3,
        polish_maxiter: int = 25,
        hyper_every: int = 5,
        n_restarts: int = 2,
        liar: str = "min",
        trust_region: bool = False,
        crash_model: str = "virtual",
        lengthscale_prior: str | None = None,
        prior_mean: str | None = None,
        xi: float = 0.0,
        y_transform: str | None = None,
        cmes_samples: int = 16,
        cmes_candidates: int = 512,
        hyper_maxiter: int = 15,
        blas_threads: int = 1,
    ) -> None:
        super().__init__(bounds=bounds, budget=budget, seed=seed, g_max=g_max)
        if None in (acquisition, initial_design, lengthscale_prior, prior_mean, y_transform):
            from ..config import default_config

            tuner = default_config()["tuner"]
            acquisition = str(tuner["bo_acquisition"]) if acquisition is None else acquisition
            initial_design = str(tuner["bo_initial_design"]) if initial_design is None else initial_design
            lengthscale_prior = (str(tuner["bo_lengthscale_prior"]) if lengthscale_prior is None
                                 else lengthscale_prior)
            prior_mean = str(tuner["bo_prior_mean"]) if prior_mean is None else prior_mean
            y_transform = str(tuner["bo_y_transform"]) if y_transform is None else y_transform
        from ..config import choices

        # the names the core allows (its enums; "ei" is an alias of "cei")
        acquisitions = (*choices("tuner.bo_acquisition"), "ei")
        designs = choices("tuner.bo_initial_design")
        ls_priors = choices("tuner.bo_lengthscale_prior")
        prior_means = choices("tuner.bo_prior_mean")
        y_transforms = choices("tuner.bo_y_transform")
        if acquisition not in acquisitions:
            raise ValueError(f"acquisition must be one of {acquisitions}, got {acquisition!r}")
        if initial_design not in designs:
            raise ValueError(f"initial_design must be one of {designs}, got {initial_design!r}")
        if liar not in _LIARS:
            raise ValueError(f"liar must be one of {_LIARS}, got {liar!r}")
        if y_transform not in y_transforms:
            raise ValueError(f"y_transform must be one of {y_transforms}, got {y_transform!r}")
        self.acquisition = "cei" if acquisition == "ei" else acquisition
        n_init = 2 * self.dim + 1 if n_initial is None else validate_positive_int("n_initial", n_initial)
        self.n_initial = min(int(n_init), self.budget)
        self.initial_design = initial_design
        self.n_candidates = validate_positive_int("n_candidates", n_candidates)
        if isinstance(n_local, bool) or not isinstance(n_local, int) or n_local < 0:
            raise ValueError(f"n_local must be a non-negative integer, got {n_local!r}")
        self.n_local = n_local
        if isinstance(n_polish, bool) or not isinstance(n_polish, int) or n_polish < 0:
            raise ValueError(f"n_polish must be a non-negative integer, got {n_polish!r}")
        self.n_polish = n_polish
        self.polish_maxiter = validate_positive_int("polish_maxiter", polish_maxiter)
        self.hyper_every = validate_positive_int("hyper_every", hyper_every)
        if isinstance(n_restarts, bool) or not isinstance(n_restarts, int) or n_restarts < 0:
            raise ValueError(f"n_restarts must be a non-negative integer, got {n_restarts!r}")
        self.n_restarts = n_restarts
        self.liar = liar
        if not isinstance(trust_region, bool):
            raise ValueError(f"trust_region must be True or False, got {trust_region!r}")
        self.trust_region = trust_region
        if crash_model not in _CRASH_MODELS:
            raise ValueError(f"crash_model must be one of {_CRASH_MODELS}, got {crash_model!r}")
        self.crash_model = crash_model
        if lengthscale_prior not in ls_priors:
            raise ValueError(f"lengthscale_prior must be one of {ls_priors}, got {lengthscale_prior!r}")
        self.lengthscale_prior = lengthscale_prior
        self._ls_prior = GAMMA_LS_PRIOR if lengthscale_prior == "gamma" else None
        assert initial_design is not None and prior_mean is not None
        if prior_mean not in prior_means:
            raise ValueError(f"prior_mean must be one of {prior_means}, got {prior_mean!r}")
        self.prior_mean = prior_mean
        self.xi = float(xi)
        if not np.isfinite(self.xi):
            raise ValueError(f"xi must be finite, got {xi!r}")
        # "none" is kept as None: a study stored before the profile owned this setting recorded
        # None for the untransformed J
        self.y_transform = None if y_transform == "none" else y_transform
        self.cmes_samples = validate_positive_int("cmes_samples", cmes_samples)
        self.cmes_candidates = validate_positive_int("cmes_candidates", cmes_candidates)
        self.blas_threads = validate_positive_int("blas_threads", blas_threads)
        self.hyper_maxiter = validate_positive_int("hyper_maxiter", hyper_maxiter)

        from skopt.space import Real, Space

        self.space = Space([Real(float(lo), float(hi)) for lo, hi in self.bounds])
        self._design = self._make_design()
        self._theta_cache: dict[tuple[str, int], FloatArray | None] = {}
        self._scratch: dict[str, FloatArray] = {}

    def config(self) -> dict[str, Any]:
        cfg = super().config()
        cfg.update(
            acquisition=self.acquisition,
            n_initial=self.n_initial,
            initial_design=self.initial_design,
            n_candidates=self.n_candidates,
            n_local=self.n_local,
            n_polish=self.n_polish,
            polish_maxiter=self.polish_maxiter,
            hyper_every=self.hyper_every,
            n_restarts=self.n_restarts,
            hyper_maxiter=self.hyper_maxiter,
            liar=self.liar,
            xi=self.xi,
            y_transform=self.y_transform,
            cmes_samples=self.cmes_samples,
            cmes_candidates=self.cmes_candidates,
        )
        # only when not the behaviour before they existed: a study stored then did not record
        # them, and its settings mean exactly that (ML length scales, mean-centred targets); so it
        # resumes under those settings given explicitly, and not under today's defaults
        if self.trust_region:
            cfg["trust_region"] = True
        if self.crash_model != "virtual":
            cfg["crash_model"] = self.crash_model
        if self.lengthscale_prior != "none":
            cfg["lengthscale_prior"] = self.lengthscale_prior
        if self.prior_mean != "mean":
            cfg["prior_mean"] = self.prior_mean
        return cfg

    def _check_objective(self, J: FloatArray, crashed: BoolArray) -> None:
        if self.y_transform == "log" and np.any(J[~crashed] <= 0.0):
            raise ValueError("J must be positive with y_transform='log' (tuner.bo_y_transform); "
                             "use y_transform='none' for objectives that can be <= 0")

    # ------------------------------------------------------------------ design
    def _make_design(self) -> FloatArray:
        from skopt.sampler import Lhs, Sobol

        n = self.n_initial
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if self.initial_design == "sobol":
                pts = Sobol().generate(self.space.dimensions, n, random_state=self.seed)
            elif self.initial_design == "scrambled-sobol":
                u = qmc.Sobol(self.dim, scramble=True, seed=child_rng(self.seed, 0, 0, 11)).random(n)
                pts = self.bounds[:, 0] + u * (self.bounds[:, 1] - self.bounds[:, 0])
            elif self.initial_design == "lhs":
                pts = Lhs(criterion="maximin", iterations=200).generate(
                    self.space.dimensions, n, random_state=self.seed
                )
            else:
                pts = self.space.rvs(n, random_state=self.seed)
        X = np.asarray(pts, dtype=float).reshape(n, self.dim)
        return np.clip(X, self.bounds[:, 0], self.bounds[:, 1])

    # ------------------------------------------------------------------ GP
    def _fit(self, U: FloatArray, y: FloatArray, theta: FloatArray | None, scratch: str | None = None,
             centre: str | None = None) -> Posterior:
        """The posterior of a GP with hyperparameters ``theta`` on (U, y); without ``theta``
        (fewer than two observations at the last checkpoint) they are fitted from the defaults.
        ``centre``: the targets' centring (:func:`~nanoauv.tuning.gp.normalise`), default
        ``prior_mean``.

        ``scratch`` names a work buffer kept across proposals for the posterior's candidate-set
        matrices (:class:`~nanoauv.tuning.acquisition.Posterior`): allocating them afresh every
        time cost 3-8 ms of page faults per proposal.
        """
        centre = self.prior_mean if centre is None else centre
        if theta is None:
            theta = fit_hyperparameters(U, normalise(y, centre)[0], [default_theta(self.dim)], _COLD_MAXITER,
                                        self._ls_prior)[0]
        buf = None
        if scratch is not None:
            size = (self.n_candidates + self.n_local) * len(U)
            buf = self._scratch.get(scratch)
            if buf is None or buf.size < size:
                buf = self._scratch[scratch] = np.empty(size + size // 4)
        return Posterior(GaussianProcess(U, y, theta, centre), buf)

    def _training(self, m: int) -> _Training | None:
        """Training data from the first m told evaluations (virtual data for crashes)."""
        if m == 0:
            return None
        X = np.asarray(self._X[:m], dtype=float)
        J = np.asarray(self._J[:m], dtype=float)
        g = np.asarray(self._g[:m], dtype=float)
        crashed = np.asarray(self._crashed[:m], dtype=bool)
        ok = ~crashed
        if not ok.any():
            return None
        yJ = np.log(np.maximum(J, 1e-300)) if self.y_transform == "log" else J.copy()
        yJ[crashed] = np.max(yJ[ok])
        data: _Training = {"U": self._to_unit(X), "yJ": yJ, "ok": ok, "feasible": ok}
        if self.g_max is not None:
            yg = g.copy()
            yg[crashed] = np.max(yg[ok])
            data["yg"] = yg
            with np.errstate(invalid="ignore"):
                data["feasible"] = ok & (g <= self.g_max)
        if self.crash_model == "classifier":
            data["Uc"], data["yc"] = data["U"], crashed.astype(float)
            data["U"], data["yJ"], data["feasible"] = data["U"][ok], yJ[ok], data["feasible"][ok]
            data["ok"] = ok[ok]
            if "yg" in data:
                data["yg"] = data["yg"][ok]
        return data

    def _checkpoints(self, m: int) -> list[int]:
        """Told counts at which hyperparameters are re-optimised, up to m.

        ``c_0 = n_initial``, ``c_{j+1} = c_j + max(hyper_every, c_j // 15)``:
        every ``hyper_every`` tells while the data set is small, then whenever
        it has grown by about 7 % (every 15 tells at 225 observations).
        """
        if m < self.n_initial:
            return [m]
        cps = [self.n_initial]
        while True:
            nxt = cps[-1] + max(self.hyper_every, cps[-1] // 15)
            if nxt > m:
                return cps
            cps.append(nxt)

    def _theta(self, which: str, m: int) -> FloatArray | None:
        """Hyperparameters for the model of `which` ("J", "g" or "c", the crash classifier's)
        given m told points.

        The chain of checkpoint fits restarts cold (from the defaults, to convergence) at every
        ``_ANCHOR_EVERY``-th checkpoint; the checkpoints between are warm-started from the one
        before. The value at a checkpoint is thus a function of the data at the segment's anchor
        and the checkpoints after it only, and a resumed history recomputes at most
        ``_ANCHOR_EVERY`` fits.
        """
        key_id = {"J": 0, "g": 1, "c": 2}[which]
        checkpoints = self._checkpoints(m)
        first = (len(checkpoints) - 1) // _ANCHOR_EVERY * _ANCHOR_EVERY
        prev: FloatArray | None = None
        for j in range(first, len(checkpoints)):
            c = checkpoints[j]
            key = (which, c)
            if key not in self._theta_cache:
                data = self._training(c)
                if data is None or c < 2:
                    self._theta_cache[key] = prev
                else:
                    y_raw = {"J": data["yJ"], "g": data.get("yg"), "c": data.get("yc")}[which]
                    U_fit = data["Uc"] if which == "c" else data["U"]
                    assert y_raw is not None
                    y = normalise(y_raw, "mean" if which == "c" else self.prior_mean)[0]
                    if prev is not None:
                        starts, maxiter = [prev], self.hyper_maxiter
                    else:
                        starts, maxiter = [default_theta(self.dim)], _COLD_MAXITER
                        if j == 0 or not np.any(~np.asarray(self._crashed[: checkpoints[j - 1]], dtype=bool)):
                            # the first fit of the run: random restarts in the log bounds
                            b = theta_bounds(self.dim)
                            rng = child_rng(self.seed, c, key_id, 7)
                            starts += list(rng.uniform(b[:, 0], b[:, 1], size=(self.n_restarts, len(b))))
                    self._theta_cache[key] = fit_hyperparameters(U_fit, y, starts, maxiter, self._ls_prior)[0]
            prev = self._theta_cache[key]
        return prev

    # ------------------------------------------------------------------ ask
    def _ask(self, n: int) -> FloatArray:
        from ._blas import blas_limited

        # Small dense algebra (n <= a few hundred): multithreaded BLAS only adds
        # contention (50x slower on a loaded 2-core machine) and makes the
        # results depend on the thread count. One thread is fast and reproducible.
        # The limit is process-wide: blas_limited keeps it while any study asks.
        with blas_limited(self.blas_threads):
            return self._ask_impl(n)

    def _ask_impl(self, n: int) -> FloatArray:
        out: list[FloatArray] = []
        for _ in range(n):
            k = self.n_told + self.n_pending + len(out)
            if k < self.n_initial:
                out.append(self._design[k].copy())
            else:
                out.append(self._propose(self._pending + out))
        return np.array(out)

    def _propose(self, pending: list[FloatArray]) -> FloatArray:
        m = self.n_told
        rng = child_rng(self.seed, m, len(pending), 1)
        data = self._training(m)
        if data is None or m + len(pending) < 2:
            return self._from_unit(rng.uniform(size=self.dim))
        U, yJ = data["U"], data["yJ"]
        P = self._to_unit(np.asarray(pending, dtype=float).reshape(-1, self.dim))

        thJ = self._theta("J", m)
        thg = self._theta("g", m) if self.g_max is not None else None

        post_g = None
        if self.g_max is not None:
            yg = data["yg"]
            if len(P):
                lie_g = self._fit(U, yg, thg).predict(P)[0]
                yg = np.concatenate([yg, lie_g])
            post_g = self._fit(np.vstack([U, P]), yg, thg, "g")

        post_c = None
        if self.crash_model == "classifier":
            # the crash indicator's GP; pending points at its posterior mean (kriging believer)
            Uc, yc = data["Uc"], data["yc"]
            thc = self._theta("c", m)
            if len(P):
                yc = np.concatenate([yc, self._fit(Uc, yc, thc, centre="mean").predict(P)[0]])
            post_c = self._fit(np.vstack([Uc, P]), yc, thc, "c", centre="mean")

        if len(P):
            finite = yJ[data["ok"]]
            liar_value: dict[str, Callable[[FloatArray], Any]] = {"min": np.min, "mean": np.mean, "max": np.max}
            lie = liar_value[self.liar](finite)
            yJ = np.concatenate([yJ, np.full(len(P), lie)])
        post_J = self._fit(np.vstack([U, P]), yJ, thJ, "J")

        feas = data["feasible"]
        best = float(np.min(data["yJ"][feas])) if feas.any() else None

        # the search box: the unit cube, or the trust region
        box = self.trust_region_box(m) if self.trust_region else None
        lo, hi = (np.zeros(self.dim), np.ones(self.dim)) if box is None else box

        # candidate set: scrambled Sobol + perturbations of the best observations
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cand = [lo + (hi - lo) * qmc.Sobol(self.dim, scramble=True, seed=rng).random(self.n_candidates)]
        if self.n_local > 0:
            order = np.argsort(np.where(feas, data["yJ"], np.inf) if feas.any() else np.where(data["ok"], data["yJ"], np.inf))
            top = U[order[: min(5, len(order))]]
            centres = top[rng.integers(0, len(top), self.n_local)]
            scale = np.where(rng.uniform(size=(self.n_local, 1)) < 0.5, 0.02, 0.1)
            cand.append(np.clip(centres + scale * rng.standard_normal((self.n_local, self.dim)), lo, hi))
        C = np.vstack(cand)

        acq = self._make_acquisition(post_J, post_g, best, C, rng, post_c)
        vals = acq(C, False)[0]
        vals = np.where(np.isfinite(vals), vals, -np.inf)
        i_best = int(np.argmax(vals))
        u_best, v_best = C[i_best], vals[i_best]
        if self.n_polish > 0:
            starts = np.argsort(-vals, kind="stable")[: self.n_polish]
            neg_acq = negated(acq)
            for s in starts:
                res = minimize(
                    neg_acq, C[s], method="L-BFGS-B", jac=True, bounds=list(zip(lo, hi)),
                    options={"maxiter": self.polish_maxiter, "ftol": _POLISH_FTOL},
                )
                if np.isfinite(res.fun) and -res.fun > v_best:
                    u_best, v_best = np.clip(res.x, lo, hi), -res.fun
        return self._from_unit(u_best)

    def trust_region_state(self, m: int | None = None) -> tuple[float, bool]:
        """The trust region's edge length after the first ``m`` told evaluations (default all),
        and whether the next proposal is global (:func:`~nanoauv.tuning.trust_region.replay`)."""
        m = self.n_told if m is None else m
        J = np.where(self.feasible_mask()[:m], np.asarray(self._J[:m], dtype=float), np.inf)
        return trust_region.replay(J, self.n_initial, self.dim)

    def trust_region_box(self, m: int | None = None) -> tuple[FloatArray, FloatArray] | None:
        """The trust region ``(lo, hi)`` in the unit cube after ``m`` told evaluations (default
        all), or None where the proposal is global (no feasible point yet, or just restarted;
        :func:`~nanoauv.tuning.trust_region.box`, with the objective GP's length scales)."""
        m = self.n_told if m is None else m
        length, restart = self.trust_region_state(m)
        feas = self.feasible_mask()[:m]
        if restart or not feas.any():
            return None
        J = np.where(feas, np.asarray(self._J[:m], dtype=float), np.inf)
        centre = self._to_unit(np.asarray(self._X[int(np.argmin(J))], dtype=float))
        theta = self._theta("J", m)
        ls = np.ones(self.dim) if theta is None else np.exp(np.asarray(theta[1 : 1 + self.dim], dtype=float))
        return trust_region.box(centre, length, ls)

    def _make_acquisition(
        self,
        post_J: Posterior,
        post_g: Posterior | None,
        best: float | None,
        C: FloatArray,
        rng: np.random.Generator,
        post_c: Posterior | None = None,
    ) -> Acquisition:
        base = self._base_acquisition(post_J, post_g, best, C, rng, post_c)
        if post_c is None:
            return base
        log_p_ok = _log_prob_below(post_c, _CRASH_THRESHOLD)  # the probability of no crash

        if self.acquisition == "cei":
            def acq_log(U: FloatArray, grad: bool) -> tuple[FloatArray, FloatArray | None]:
                v, dv = base(U, grad)
                lp, dlp = log_p_ok(U, grad)
                return v + lp, (None if dv is None or dlp is None else dv + dlp)

            return acq_log

        def acq_weighted(U: FloatArray, grad: bool) -> tuple[FloatArray, FloatArray | None]:
            v, dv = base(U, grad)
            lp, dlp = log_p_ok(U, grad)
            p = np.exp(lp)
            if dv is None or dlp is None:
                return v * p, None
            return v * p, p[:, None] * (dv + v[:, None] * dlp)

        return acq_weighted

    def _base_acquisition(
        self,
        post_J: Posterior,
        post_g: Posterior | None,
        best: float | None,
        C: FloatArray,
        rng: np.random.Generator,
        post_c: Posterior | None,
    ) -> Acquisition:
        g_max = self.g_max  # not None whenever post_g is given (the constraint GP)
        log_pof_g = None if post_g is None or g_max is None else _log_prob_below(post_g, g_max)

        def log_pof(U: FloatArray, grad: bool) -> tuple[FloatArray | float, FloatArray | float]:
            if log_pof_g is None:
                return 0.0, 0.0
            v, d = log_pof_g(U, grad)
            return v, (0.0 if d is None else d)

        if self.acquisition == "cei":
            def acq_cei(U: FloatArray, grad: bool) -> tuple[FloatArray, FloatArray | None]:
                pv, pg = log_pof(U, grad)
                if best is None:
                    vals = np.broadcast_to(pv, (len(U),)).astype(float)
                    return vals, (np.broadcast_to(pg, U.shape).astype(float) if grad else None)
                if not grad:
                    mu, sd = post_J.predict(U)
                    return log_expected_improvement(mu, sd, best, self.xi) + pv, None
                mu, sd, dmu, dsd = post_J.predict_grad(U)
                v, a, b = log_expected_improvement_grad(mu, sd, best, self.xi)
                return v + pv, a[:, None] * dmu + b[:, None] * dsd + pg

            return acq_cei

        # constrained max-value entropy search: samples of the feasible minimum
        n_s = min(self.cmes_candidates, len(C))
        mu_all = post_J.predict(C)[0]  # remembered for the scoring of C
        n_low = n_s // 4
        low = np.argsort(mu_all, kind="stable")[:n_low]
        rest = np.setdiff1d(np.arange(len(C)), low)
        pick = np.concatenate([low, rng.choice(rest, size=n_s - n_low, replace=False)])
        f_s = post_J.sample(C, self.cmes_samples, rng, rows=pick)
        if post_g is not None and g_max is not None:
            g_s = post_g.sample(C, self.cmes_samples, rng, rows=pick)
            f_s = np.where(g_s <= g_max, f_s, np.inf)
        if post_c is not None:
            c_s = post_c.sample(C, self.cmes_samples, rng, rows=pick)
            f_s = np.where(c_s < _CRASH_THRESHOLD, f_s, np.inf)
        y_star = f_s.min(axis=1)
        big = float(np.max(mu_all[pick]) + 3.0 * post_J.y_std)
        y_star = np.where(np.isfinite(y_star), y_star, big)
        if best is not None:
            y_star = np.minimum(y_star, best)
        y_star = y_star - 1e-9 * max(1.0, abs(post_J.y_std))

        def acq_cmes(U: FloatArray, grad: bool) -> tuple[FloatArray, FloatArray | None]:
            if not grad:
                mu, sd = post_J.predict(U)
                if post_g is None:
                    return cmes(mu, sd, y_star), None
                mg, sg = post_g.predict(U)
                return cmes(mu, sd, y_star, mg, sg, g_max), None
            mu, sd, dmu, dsd = post_J.predict_grad(U)
            if post_g is None:
                v, a, b, _, _ = cmes_grad(mu, sd, y_star)
                return v, a[:, None] * dmu + b[:, None] * dsd
            mg, sg, dmg, dsg = post_g.predict_grad(U)
            v, a, b, e, f = cmes_grad(mu, sd, y_star, mg, sg, g_max)
            assert e is not None and f is not None
            return v, a[:, None] * dmu + b[:, None] * dsd + e[:, None] * dmg + f[:, None] * dsg

        return acq_cmes
