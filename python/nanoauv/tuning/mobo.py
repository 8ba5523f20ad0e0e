"""Multi-objective Bayesian optimisation by ParEGO (Knowles 2006), with crash and constraint handling.

ParEGO (J. Knowles, "ParEGO: a hybrid algorithm with on-line landscape approximation for
expensive multiobjective optimization problems", IEEE Trans. Evol. Comput. 10(1), 50-66, 2006)
turns the ``m`` objectives into one by a random weighted scalarisation at every proposal and
proposes the maximiser of expected improvement on a GP of that scalar. Over many proposals the
random weights spread the points along the whole Pareto front.

Per proposal (``n_told`` told evaluations, ``n_pending`` points asked but not told):

1. Draw a weight vector ``lambda`` uniformly from the simplex (a flat Dirichlet draw from
   ``child_rng(seed, n_told, n_pending, 2)``). Knowles draws from a finite lattice of
   ``s + 1 choose m - 1`` vectors; the continuous draw is the same distribution in the limit.
2. Transform (``y_transform="log"``: ``y_j = log f_j``, the tuning objectives are positive errors
   spanning decades; ``None``: ``y_j = f_j``) and normalise every objective to ``[0, 1]`` over the
   non-crashed observations (Knowles uses the known ranges; we use the observed ones).
3. Scalarise by the augmented Chebyshev function
   ``f_lambda = max_j(lambda_j y_j) + rho * sum_j lambda_j y_j`` (``rho = 0.05``, Knowles).
4. Maximise constrained log expected improvement on a GP of ``f_lambda``, with everything of
   :class:`~nanoauv.tuning.bayes.BayesianOptimizer` reused: its kernel (ARD squared exponential
   + white noise), its fit and :class:`~nanoauv.tuning.acquisition.Posterior`, LogEI, the Sobol
   candidate set + perturbations of the best (here: best scalarised) observations + L-BFGS-B
   polishing, the crash handling by virtual data points (a crashed evaluation enters with the
   worst scalarised value observed), the constraint GP on ``g`` (probability of feasibility
   ``P(g <= g_max)`` multiplies EI; only ``P(g <= g_max)`` while no feasible point is known),
   the Sobol initial design of ``2 d + 1`` points and the constant-liar batches (pending points
   enter the ``f_lambda`` GP with the minimum scalarised value, the ``g`` GP with its mean).

Hyperparameters: the BO re-optimises the GP hyperparameters only at checkpoints of the told
count (every 5 tells at first, then every ~7 % growth), warm-started along a chain whose
training targets must be a function of the told count only; a fresh ``lambda`` per proposal
would break that. The targets at checkpoint ``c`` are therefore scalarised with a weight vector
fixed by ``(seed, c)`` (``child_rng(seed, c, 0, 3)``), the hyperparameters so found serve every
proposal until the next checkpoint, and each proposal refits only the GP's weights (one
Cholesky) on its own ``lambda``; the output normalisation of the GP absorbs the amplitude of
each scalarisation. A replayed history gives the same checkpoint chain, so the same
hyperparameters and proposals. The length scales do depend on ``lambda`` (fitted on 80 ZDT1
points, those of a2..a5 are 0.13-0.39 for ``lambda_1 ~ 0.2`` and at the upper bound 20 for
``lambda_1 >= 0.87``), but refitting them for every proposal (warm start from the checkpoint, both starts of the BO's
fit) did not help and doubles the time: median hypervolume at 100 evaluations over 5 seeds
10.496 (checkpoint) vs 10.494 (refit) on ZDT1, 3.831 vs 3.819 on the "decades" problem of
``benchmarks/mobo_hypervolume.py`` (Mann-Whitney p = 1.0 and 0.03).

Objective transform, chosen by the same benchmark (median hypervolume, 100 evaluations, 5
seeds): ``"log"`` 3.831 vs ``None`` 3.117 on "decades" (positive errors spanning four decades,
like the tuning objectives; p = 0.008), and 10.496 vs 10.523 on
ZDT1 (whose ``f1`` starts at 0.01, where the log stretches the scale; p = 0.06). Default
``"log"``.

Why ParEGO and not expected hypervolume improvement (EHVI, Emmerich et al. 2006, "Single- and
multiobjective evolutionary optimization assisted by Gaussian random field metamodels", IEEE
TEC 10(4); batch and gradient-based qEHVI: Daulton, Balandat & Bakshy 2020, NeurIPS)? EHVI
models every objective by its own GP (``m`` fits and ``m`` posteriors per candidate) and, in two
dimensions, has a closed form that costs ``O(p)`` per candidate for a front of ``p`` points, so it
is affordable here too; but (i) ParEGO reuses the single-objective GP machinery, its crash and
constraint handling and its tests unchanged, and costs one GP per proposal, which keeps one
ask+tell at 200 observations below 0.2 s in pure numpy on two shared cores; (ii) crashes enter
ParEGO's one model as one virtual value, whereas EHVI needs a crash value for each objective's
GP; (iii) constant-liar batches carry over directly (qEHVI's joint batch integral needs Monte
Carlo and autograd, i.e. BoTorch/PyTorch, a heavy dependency this package does not have); and
(iv) EHVI beyond two objectives loses the cheap closed form. On the benchmarks of Daulton et al.
(2020) qEHVI reaches larger hypervolumes than qParEGO at equal budgets; that is the price paid,
and an ``acquisition="ehvi"`` on two independent objective GPs is the natural extension.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.spatial.distance import cdist

from .acquisition import Acquisition, Posterior
from .base import DEFAULT_BUDGET, BoolArray, FloatArray, child_rng
from .bayes import BayesianOptimizer, _Training
from .multi import MultiObjectiveOptimizer

_Y_TRANSFORMS = (None, "log")

#: Augmentation weight of the Chebyshev scalarisation (Knowles 2006).
PAREGO_RHO = 0.05


def simplex_weights(rng: np.random.Generator, m: int) -> FloatArray:
    """A weight vector drawn uniformly from the ``(m - 1)``-simplex (flat Dirichlet).

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of randomness.
    m : int
        Number of objectives.

    Returns
    -------
    numpy.ndarray of shape (m,)
        Non-negative weights summing to 1.

    Examples
    --------
    >>> w = simplex_weights(np.random.default_rng(0), 3)
    >>> bool(abs(w.sum() - 1.0) < 1e-12 and (w >= 0).all())
    True
    """
    e = -np.log(1.0 - rng.uniform(size=m))  # Exp(1) draws; 1 - U in (0, 1] avoids log(0)
    return e / e.sum()


def augmented_chebyshev(Y: FloatArray, lam: FloatArray, rho: float = PAREGO_RHO) -> FloatArray:
    """ParEGO's scalarisation ``max_j(lambda_j y_j) + rho sum_j lambda_j y_j`` of each row of ``Y``.

    Parameters
    ----------
    Y : array of shape (n, m)
        Normalised objectives (minimised).
    lam : array of shape (m,)
        Weights on the simplex.
    rho : float, default 0.05
        Augmentation weight (Knowles 2006).

    Returns
    -------
    numpy.ndarray of shape (n,)
        The scalarised values (smaller is better).

    Examples
    --------
    >>> augmented_chebyshev(np.array([[0.2, 0.8]]), np.array([0.5, 0.5])).round(3).tolist()
    [0.425]
    """
    W = np.asarray(Y, dtype=float) * np.asarray(lam, dtype=float)
    return np.max(W, axis=1) + rho * np.sum(W, axis=1)


class MultiObjectiveBO(MultiObjectiveOptimizer, BayesianOptimizer):
    """ParEGO multi-objective Bayesian optimisation; see the module docstring.

    Parameters
    ----------
    bounds : sequence of (low, high), optional
        The box; default ``[(-3, 3)] * 5``.
    budget : int, default 225
        Total number of evaluations.
    seed : int, default 0
        Non-negative; all randomness derives from it.
    g_max : float or None, default None
        Constraint threshold (feasible when ``g <= g_max``), modelled by a GP on ``g``.
    n_objectives : int, default 2
        Number of objectives ``m >= 2``.
    objective_names : sequence of str, optional
        History column names of the objectives, default ``f1..fm``.
    y_transform : {"log", None}, default "log"
        ``"log"`` models ``log f`` (every non-crashed objective value must then be positive);
        None the raw values.
    rho : float, default 0.05
        Augmentation weight of the Chebyshev scalarisation (>= 0).
    n_initial : int, optional
        Initial design size, default ``2 d + 1``.
    initial_design : {"sobol", "lhs", "random"}, default "sobol"
        Initial design.
    n_candidates, n_local, n_polish, polish_maxiter : int
        Acquisition optimiser (Sobol candidates, perturbations of the best observations,
        L-BFGS-B restarts and their iteration cap), as in
        :class:`~nanoauv.tuning.bayes.BayesianOptimizer`; defaults 1024, 256, 2, 20.
    hyper_every, n_restarts, hyper_maxiter : int
        Hyperparameter checkpoints, as in the BO.
    liar : {"min", "mean", "max"}, default "min"
        Constant-liar value (of the scalarised objective) for pending points.
    xi : float, default 0.0
        EI margin on the scalarised scale.
    min_distance : float, default 1e-3
        Candidates closer than this (Euclidean, in the unit cube) to a told or pending point
        are not proposed: re-evaluating a point of a deterministic simulation is wasted, and
        ParEGO's EI, on a nonsmooth scalarisation fitted with a noise term, otherwise proposes
        the incumbent of an extreme weight again (on ZDT1 a tenth of the budget went to
        repeats of the corner point). 0 disables the guard.
    blas_threads : int, default 1
        BLAS threads while proposing.

    Raises
    ------
    ValueError
        For a bad argument, naming it.

    Examples
    --------
    >>> from nanoauv.tuning import MultiObjectiveBO
    >>> opt = MultiObjectiveBO(budget=3, seed=0, n_initial=3)
    >>> X = opt.ask(3)
    >>> opt.tell(X, np.c_[1.0 + X[:, 0] ** 2, 1.0 + (X[:, 0] - 1.0) ** 2])
    >>> list(opt.history.columns[:8])
    ['index', 'a1', 'a2', 'a3', 'a4', 'a5', 'f1', 'f2']
    """

    name = "mobo"

    def __init__(
        self,
        *,
        bounds: Any = None,
        budget: int = DEFAULT_BUDGET,
        seed: int = 0,
        g_max: float | None = None,
        n_objectives: int = 2,
        objective_names: Sequence[str] | None = None,
        y_transform: str | None = "log",
        rho: float = PAREGO_RHO,
        n_initial: int | None = None,
        initial_design: str = "sobol",
        n_candidates: int = 1024,
        n_local: int = 256,
        n_polish: int = 2,
        polish_maxiter: int = 20,
        hyper_every: int = 5,
        n_restarts: int = 2,
        hyper_maxiter: int = 15,
        liar: str = "min",
        xi: float = 0.0,
        min_distance: float = 1e-3,
        blas_threads: int = 1,
    ) -> None:
        if y_transform not in _Y_TRANSFORMS:
            raise ValueError(f"y_transform must be one of {_Y_TRANSFORMS}, got {y_transform!r}")
        if isinstance(rho, bool) or not isinstance(rho, (int, float)) or not np.isfinite(rho) or rho < 0:
            raise ValueError(f"rho must be a finite number >= 0, got {rho!r}")
        if (isinstance(min_distance, bool) or not isinstance(min_distance, (int, float))
                or not np.isfinite(min_distance) or not 0 <= min_distance < 1):
            raise ValueError(f"min_distance must be a number in [0, 1), got {min_distance!r}")
        BayesianOptimizer.__init__(
            self, bounds=bounds, budget=budget, seed=seed, g_max=g_max, acquisition="cei",
            n_initial=n_initial, initial_design=initial_design, n_candidates=n_candidates,
            n_local=n_local, n_polish=n_polish, polish_maxiter=polish_maxiter,
            hyper_every=hyper_every, n_restarts=n_restarts, liar=liar, xi=xi, y_transform="none",
            hyper_maxiter=hyper_maxiter, blas_threads=blas_threads, trust_region=False,
            lengthscale_prior="none", prior_mean="mean",
        )
        self._init_objectives(n_objectives, objective_names)
        self.y_transform = y_transform
        self.rho = float(rho)
        self.min_distance = float(min_distance)
        self._lam: FloatArray | None = None

    def config(self) -> dict[str, Any]:
        """JSON-serialisable settings that determine the optimiser's behaviour.

        Returns
        -------
        dict
            The BO's settings (``acquisition="parego"``) plus the objectives, ``y_transform``
            and ``rho``.
        """
        cfg = super().config()
        for k in ("cmes_samples", "cmes_candidates"):
            cfg.pop(k, None)
        cfg.update(acquisition="parego", y_transform=self.y_transform, rho=self.rho, min_distance=self.min_distance)
        return cfg

    def weights(self, n_told: int, n_pending: int) -> FloatArray:
        """The weight vector of the proposal made after ``n_told`` tells with ``n_pending`` pending.

        Parameters
        ----------
        n_told, n_pending : int
            The state in which the proposal is made.

        Returns
        -------
        numpy.ndarray of shape (m,)
            Weights on the simplex.
        """
        return simplex_weights(child_rng(self.seed, n_told, n_pending, 2), self.n_objectives)

    def _check_objectives(self, F: FloatArray, crashed: BoolArray) -> None:
        if self.y_transform == "log" and np.any(F[~crashed] <= 0.0):
            raise ValueError(
                "F must be positive with y_transform='log' (use y_transform=None for objectives that can be <= 0)"
            )

    # ------------------------------------------------------------------ the scalarised model
    def _propose(self, pending: list[FloatArray]) -> FloatArray:
        self._lam = self.weights(self.n_told, len(pending))
        try:
            # the polishing's finite differences meet the -inf of the min_distance guard
            with np.errstate(invalid="ignore"):
                return super()._propose(pending)
        finally:
            self._lam = None

    def _make_acquisition(
        self,
        post_J: Posterior,
        post_g: Posterior | None,
        best: float | None,
        C: FloatArray,
        rng: np.random.Generator,
        post_c: Posterior | None = None,
    ) -> Acquisition:
        acq = super()._make_acquisition(post_J, post_g, best, C, rng, post_c)
        if self.min_distance <= 0.0:
            return acq
        T = post_J.Xs * post_J.ls  # the GP's inputs (told and pending points) in the unit cube
        r2 = self.min_distance**2

        def guarded(U: FloatArray, grad: bool) -> tuple[FloatArray, FloatArray | None]:
            near = cdist(np.atleast_2d(U), T, "sqeuclidean").min(axis=1) < r2
            vals, g = acq(U, grad)
            return np.where(near, -np.inf, vals), (None if g is None else np.where(near[:, None], 0.0, g))

        return guarded

    def _theta(self, which: str, m: int) -> FloatArray | None:
        # checkpoint fits use the checkpoint's own weights (see _training), not the proposal's
        lam, self._lam = self._lam, None
        try:
            return super()._theta(which, m)
        finally:
            self._lam = lam

    def _training(self, m: int) -> _Training | None:
        """Training data of the first m evaluations with the scalarised objective as ``yJ``.

        The weights are those of the current proposal, or (hyperparameter checkpoints) fixed by
        ``(seed, m)``.
        """
        if m == 0:
            return None
        crashed = np.asarray(self._crashed[:m], dtype=bool)
        ok = ~crashed
        if not ok.any():
            return None
        F = np.asarray(self._F[:m], dtype=float)
        Y = np.log(F[ok]) if self.y_transform == "log" else F[ok]
        lo, hi = Y.min(axis=0), Y.max(axis=0)
        span = np.where(hi > lo, hi - lo, 1.0)
        lam = self._lam if self._lam is not None else simplex_weights(child_rng(self.seed, m, 0, 3), self.n_objectives)
        yJ = np.empty(m)
        yJ[ok] = augmented_chebyshev((Y - lo) / span, lam, self.rho)
        yJ[crashed] = np.max(yJ[ok])
        X = np.asarray(self._X[:m], dtype=float)
        data: _Training = {"U": self._to_unit(X), "yJ": yJ, "ok": ok, "feasible": ok}
        if self.g_max is not None:
            g = np.asarray(self._g[:m], dtype=float)
            yg = g.copy()
            yg[crashed] = np.max(yg[ok])
            data["yg"] = yg
            with np.errstate(invalid="ignore"):
                data["feasible"] = ok & (g <= self.g_max)
        return data
