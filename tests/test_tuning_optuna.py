"""optuna's samplers behind the Optimizer protocol (nanoauv.tuning.optuna_sampler, issue 16)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("optuna")

from nanoauv.tuning import OptunaOptimizer  # noqa: E402
from nanoauv.tuning.optuna_sampler import gp_available  # noqa: E402


def _objective(x: np.ndarray) -> tuple[float, float, bool]:
    """A constrained test problem: J a shifted sphere, g = x1 (feasible below 2), x2 > 2.5 crashes."""
    return float(np.sum((x - 1.0) ** 2)), float(x[0]), bool(x[1] > 2.5)


def _run(sampler: str, n: int, seed: int = 3) -> OptunaOptimizer:
    opt = OptunaOptimizer(sampler=sampler, budget=n, seed=seed, g_max=2.0)
    while not opt.done:
        x = opt.ask()[0]
        J, g, crashed = _objective(x)
        opt.tell(x, J, g, crashed)
    return opt


@pytest.mark.parametrize("sampler", ["tpe", "tpe-multivariate"])
def test_resumed_history_proposes_the_uninterrupted_point(sampler: str) -> None:
    h = _run(sampler, 30).history
    params = [f"a{i}" for i in range(1, 6)]
    for k in (5, 12, 29):  # during the random start-up and after it
        again = OptunaOptimizer(sampler=sampler, budget=30, seed=3, g_max=2.0)
        again.tell(h[params].to_numpy()[:k], h["J"].to_numpy()[:k], h["g"].to_numpy()[:k],
                   h["crashed"].to_numpy()[:k])
        assert np.array_equal(again.ask()[0], h[params].to_numpy()[k])


def test_a_bulk_tell_records_the_trials_of_one_at_a_time_tells() -> None:
    # what a resumed study tells at once must equal what the uninterrupted one told row by row
    # (a crash's value is the worst J told before it; the GP sampler models the values)
    h = _run("tpe", 20).history
    assert h["crashed"].any()
    params = [f"a{i}" for i in range(1, 6)]
    bulk = OptunaOptimizer(sampler="tpe", budget=20, seed=3, g_max=2.0)
    bulk.tell(h[params].to_numpy(), h["J"].to_numpy(), h["g"].to_numpy(), h["crashed"].to_numpy())
    single = OptunaOptimizer(sampler="tpe", budget=20, seed=3, g_max=2.0)
    for _, r in h.iterrows():
        single.tell(r[params].to_numpy(dtype=float), r["J"], r["g"], bool(r["crashed"]))
    assert [t.value for t in bulk._trials] == [t.value for t in single._trials]
    assert [t.constraints for t in bulk._trials] == [t.constraints for t in single._trials]


def test_seeds_differ_and_repeat() -> None:
    a, b, c = (_run("tpe", 15, seed).history for seed in (1, 1, 2))
    assert a.equals(b)
    assert not np.allclose(a["a1"], c["a1"])


def test_crashed_and_infeasible_points_are_never_the_best() -> None:
    opt = OptunaOptimizer(sampler="tpe", budget=5, seed=0, g_max=2.0)
    opt.tell(np.full(5, 1.0), J=0.0, g=2.5)  # the optimum of J, infeasible
    opt.tell(np.full(5, 1.1), J=np.nan, g=np.nan, crashed=True)
    opt.tell(np.full(5, 0.0), J=5.0, g=0.0)
    assert opt.best is not None and opt.best.J == 5.0
    # the sampler sees them as violations, not as values
    trials = opt._trials
    assert [t.constraints["g"] > 0 for t in trials] == [True, True, False]
    assert all(np.isfinite(t.value) for t in trials)


def test_model_beats_its_random_start_up_on_a_smooth_problem() -> None:
    # after the 10 random start-up trials TPE samples near the good points: the median J of
    # trials 31-60 is below that of the first 10 (random) ones
    h = _run("tpe-multivariate", 60).history
    assert h["J"].iloc[30:].median() < h["J"].iloc[:10].median()


def test_bad_arguments_are_one_clear_error() -> None:
    with pytest.raises(ValueError, match="sampler must be one of"):
        OptunaOptimizer(sampler="cmaes")
    with pytest.raises(ValueError, match="n_startup_trials must be a positive integer"):
        OptunaOptimizer(n_startup_trials=0)
    if not gp_available():
        with pytest.raises(ValueError, match="PyTorch"):
            OptunaOptimizer(sampler="gp")


def test_a_tpe_study_runs_on_the_simulator_and_resumes(tmp_path) -> None:
    import nanoauv

    db = tmp_path / "s.db"
    kw = dict(filter="sins", loop="open", seed=0, db=db, trajectories=["lawnmower"], progress=False,
              study_name="tpe-study")
    first = nanoauv.run_study(optimizer=OptunaOptimizer(sampler="tpe", budget=2, seed=0, g_max=3.0), budget=2, **kw)
    assert first.n_evaluations == 2
    # resumed and extended: the optimiser is built with the planned budget, run_study extends it
    more = nanoauv.run_study(optimizer=OptunaOptimizer(sampler="tpe", budget=2, seed=0, g_max=3.0), budget=3, **kw)
    assert more.n_evaluations == 3
    assert more.settings["optimizer"] == "tpe"
