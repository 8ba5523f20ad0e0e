"""The compare pipeline: the paper's study end to end (``examples/compare_bo_pso.py`` and
``nanoauv compare`` both call :func:`run_compare`).

1. **Tuning.** For the main case, SINS open loop, ``main_runs`` BO runs and as many PSO runs of
   ``main_budget`` evaluations (paper fig. 5); for each other (filter, loop) case ``other_runs``
   BO runs of ``other_budget``: SINS closed loop, HMM open and closed loop (the paper's), then
   MAINS open and closed loop (ours, tuned like HMM). Run ``i`` of a case is study
   ``"{filter}-{loop}-{optimizer}-{i}"`` with optimiser seed ``seed + i``, all in
   ``out_dir/study.db`` (:mod:`nanoauv.storage`); re-running resumes. ``parallel_studies``
   studies run at once (default: one per core; :mod:`nanoauv.study_pool`), each evaluating on
   its share of the threads, started in :func:`plan` order; the evaluations are bit for bit those
   of one study after another.
2. **Tables.** The nominal J of every case, the best of every run (``tuned_params.csv``), the
   paper's Table 4 beside ours (``table4.csv``/``.md``; the paper has no MAINS row, its columns
   are empty), BO against PSO (``mann_whitney.json``) and the convergence figure of the main case
   (``convergence_bo_pso.png``), from :mod:`nanoauv.report`.
3. **Monte Carlo.** The configurations of :func:`nanoauv.paper_configs` (nominal, OL- and
   CL-tuned of each filter: nine) in closed loop, ``mc_seeds`` seeds per trajectory, the paper's
   10 s and 30 s outages (``montecarlo.csv``).
4. **Findings and report.** :func:`nanoauv.report.paper_findings` (``findings.csv``/``.md``) and
   :func:`nanoauv.report.build_report` (the report's tables and figures); ``wall_time.json`` and
   ``compare.json`` (the summary :meth:`CompareResult.summary`).

``filters`` (``nanoauv compare --filters sins,hmm,mains``) restricts the tuned cases, the nominal
J, table 4, the Monte Carlo validation and the report to some filters; without the SINS the main
case is not tuned, and the BO-vs-PSO parts are skipped: ``mann_whitney.json`` says why and the
convergence figure is not drawn.

:data:`SCALES` holds the study sizes: ``default`` (SINS open loop with 3 BO and 3 PSO runs of 75
evaluations, one BO run of 50 for each other case: 3 x 50 for SINS closed loop and HMM, 2 x 50 for
MAINS, 700 evaluations in all; 10 Monte Carlo seeds; about 5 minutes on 2 cores as measured
before MAINS was added, which adds 100 evaluations and 30 Monte Carlo runs), ``paper`` (5 BO
runs of 225 for every case, MAINS included, 5 PSO runs of 225 for SINS open loop, 120 seeds; the
paper's study) and ``smoke`` (a quick check).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["MAIN_CASE", "SCALES", "CompareResult", "Scale", "cases", "plan", "run_compare"]

#: The case tuned by both BO and PSO (paper fig. 5).
MAIN_CASE = ("sins", "open")
#: The other cases, in the order they are tuned (BO only): the paper's, then MAINS (not in the
#: paper, tuned like HMM). Every filter of :data:`nanoauv.FILTERS` has its two loops here or in
#: :data:`MAIN_CASE` (a test checks it).
_OTHER_CASES = (("sins", "closed"), ("hmm", "open"), ("hmm", "closed"), ("mains", "open"), ("mains", "closed"))


@dataclass(frozen=True)
class Scale:
    """Study sizes: runs and evaluations per run of the main and the other cases, Monte Carlo seeds
    per trajectory."""

    main_runs: int
    main_budget: int
    other_runs: int
    other_budget: int
    mc_seeds: int


#: The study sizes of :func:`run_compare` (the ``--scale`` choices).
SCALES: dict[str, Scale] = {
    "default": Scale(main_runs=3, main_budget=75, other_runs=1, other_budget=50, mc_seeds=10),
    "paper": Scale(main_runs=5, main_budget=225, other_runs=5, other_budget=225, mc_seeds=120),
    "smoke": Scale(main_runs=2, main_budget=15, other_runs=1, other_budget=4, mc_seeds=1),
}


def cases(filters: Sequence[str] | None = None) -> list[tuple[str, str]]:
    """The (filter, loop) cases of a compare run, in the order they are tuned.

    Parameters
    ----------
    filters : sequence of str, optional
        Only the cases of these filters (names of :data:`nanoauv.FILTERS`; default: every filter).

    Returns
    -------
    list of tuple
        ``(filter, loop)``: :data:`MAIN_CASE` first (when its filter is among ``filters``), then
        the other cases.

    Raises
    ------
    ValueError
        An unknown filter name.

    Examples
    --------
    >>> cases(["hmm"])
    [('hmm', 'open'), ('hmm', 'closed')]
    """
    from ._api import _filter_list

    wanted = _filter_list(filters)
    return [c for c in (MAIN_CASE, *_OTHER_CASES) if c[0] in wanted]


def plan(scale: Scale, filters: Sequence[str] | None = None) -> list[tuple[str, str, str, int, int]]:
    """Every study of a compare run, in the order they run.

    Parameters
    ----------
    scale : Scale
        The study sizes (a :data:`SCALES` entry).
    filters : sequence of str, optional
        Only the studies of these filters (names of :data:`nanoauv.FILTERS`; default: every
        filter).

    Returns
    -------
    list of tuple
        ``(filter, loop, optimizer, run index, budget)`` per study; budget in evaluations.

    Raises
    ------
    ValueError
        An unknown filter name.

    Examples
    --------
    >>> plan(SCALES["smoke"])[:2]
    [('sins', 'open', 'bo', 0, 15), ('sins', 'open', 'pso', 0, 15)]
    >>> plan(SCALES["smoke"], filters=["mains"])
    [('mains', 'open', 'bo', 0, 4), ('mains', 'closed', 'bo', 0, 4)]
    """
    out = []
    for flt, lp in cases(filters):
        if (flt, lp) == MAIN_CASE:
            for i in range(scale.main_runs):
                out.append((flt, lp, "bo", i, scale.main_budget))
                out.append((flt, lp, "pso", i, scale.main_budget))
        else:
            for i in range(scale.other_runs):
                out.append((flt, lp, "bo", i, scale.other_budget))
    return out


@dataclass
class CompareResult:
    """What :func:`run_compare` computed and wrote."""

    out_dir: Path
    scale_name: str
    scale: Scale
    profile: str
    db: Path
    tuned: pd.DataFrame
    table4: pd.DataFrame
    mann_whitney: dict[str, Any]
    findings: pd.DataFrame
    filters: list[str] = field(default_factory=list)
    configs: dict[str, dict[str, Any]] = field(default_factory=dict)
    montecarlo: pd.DataFrame | None = None
    montecarlo_csv: Path | None = None
    written: list[str] = field(default_factory=list)
    timings_s: dict[str, float] = field(default_factory=dict)
    parallel_studies: int = 1
    tuning_s: float = 0.0
    montecarlo_s: float = 0.0
    wall_s: float = 0.0

    def summary(self) -> dict[str, Any]:
        """The JSON-able summary written to ``compare.json``."""
        from .montecarlo import summarize_monte_carlo
        from .storage import jsonable

        mc = None if self.montecarlo is None else summarize_monte_carlo(self.montecarlo).to_dict(orient="records")
        return jsonable({
            "scale": self.scale_name, "filters": self.filters, **dataclasses.asdict(self.scale),
            "profile": self.profile,
            "db": str(self.db), "montecarlo_csv": None if self.montecarlo_csv is None else str(self.montecarlo_csv),
            "written": self.written, "timings_s": {k: round(v, 2) for k, v in self.timings_s.items()},
            "wall_s": round(self.wall_s, 2), "tuning_s": round(self.tuning_s, 2),
            "parallel_studies": self.parallel_studies,
            "montecarlo_s": round(self.montecarlo_s, 2),
            "configs": {k: {"filter": v["filter"], "params": v["params"], "J": v.get("J")}
                        for k, v in self.configs.items()},
            "table4": self.table4.to_dict(orient="records"), "mann_whitney": self.mann_whitney,
            "findings": self.findings.to_dict(orient="records"), "montecarlo": mc,
        })


def resolve_scale(scale: str | Scale, *, runs: int | None = None, budget: int | None = None,
                  n_seeds: int | None = None) -> Scale:
    """A :data:`SCALES` entry (or a :class:`Scale`) with overrides.

    Parameters
    ----------
    scale : str or Scale
        ``"default"``, ``"paper"``, ``"smoke"`` or a :class:`Scale`.
    runs : int, optional
        Optimisation runs of the main and the other cases (>= 1).
    budget : int, optional
        Evaluations per run of the main and the other cases (>= 1).
    n_seeds : int, optional
        Monte Carlo seeds per trajectory (>= 1).

    Returns
    -------
    Scale

    Raises
    ------
    ValueError
        An unknown scale name or an override < 1.
    """
    if isinstance(scale, Scale):
        sc = scale
    elif scale in SCALES:
        sc = SCALES[scale]
    else:
        raise ValueError(f"scale must be one of {', '.join(map(repr, SCALES))}; got {scale!r}")
    for k, v in (("runs", runs), ("budget", budget), ("n_seeds", n_seeds)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
            raise ValueError(f"{k} must be an integer >= 1, got {v!r}")
    if runs is not None:
        sc = dataclasses.replace(sc, main_runs=runs, other_runs=runs)
    if budget is not None:
        sc = dataclasses.replace(sc, main_budget=budget, other_budget=budget)
    if n_seeds is not None:
        sc = dataclasses.replace(sc, mc_seeds=n_seeds)
    return sc


def _given(**kw: Any) -> dict[str, Any]:
    """The keyword arguments that are not None (None = the callee's default)."""
    return {k: v for k, v in kw.items() if v is not None}


def run_compare(out_dir: str | os.PathLike[str], scale: str | Scale = "default", *, runs: int | None = None,
                budget: int | None = None, n_seeds: int | None = None, seed: int = 0, config: Any = None,
                trajectories: Sequence[str] | None = None, outages: Any = None, mc_outages: Any = None,
                seed_base: int = 1000, batch_size: int = 1, montecarlo: bool = True, executor: Any = None,
                threads: int | None = None, progress: bool = True, simulate_figures: bool = True,
                formats: Sequence[str] = ("png", "pdf"), filters: Sequence[str] | None = None,
                parallel_studies: int | None = None) -> CompareResult:
    """The paper's study end to end, written to ``out_dir`` (see the module docstring).

    Parameters
    ----------
    out_dir : str or path
        Output directory (created): the study database, tables, figures, ``compare.json``.
    scale : str or Scale, default "default"
        A :data:`SCALES` name or a :class:`Scale`.
    runs, budget, n_seeds : int, optional
        Override the scale's runs per case, evaluations per run and Monte Carlo seeds per
        trajectory (:func:`resolve_scale`).
    seed : int, default 0
        Optimiser seed of the first run of each case (run ``i`` uses ``seed + i``).
    config : Config or dict, optional
        The simulation configuration (e.g. ``Config.profile("extended")``; None = the paper
        profile).
    trajectories : sequence of str, optional
        Missions of the objective (default: all three).
    outages : sequence of (start_s, duration_s), optional
        USBL outages of the objective, s (default: one 30 s outage at 120 s).
    mc_outages : sequence of (start_s, duration_s), optional
        USBL outages of the Monte Carlo runs, s (default: the paper's 10 s and 30 s).
    seed_base : int, default 1000
        First Monte Carlo seed.
    batch_size : int, default 1
        Points proposed and evaluated together.
    montecarlo : bool, default True
        False skips the validation (and the findings that need it).
    executor, threads, progress
        As for :func:`nanoauv.evaluate` (``threads``: the simulation threads of the whole run,
        shared out among the studies that run at once). With several studies at once the
        progress is one bar over all their evaluations.
    simulate_figures : bool, default True
        As for :func:`nanoauv.report.build_report`.
    formats : sequence of str, default ("png", "pdf")
        Formats of the report's figures.
    filters : sequence of str, optional
        Tune, tabulate and validate only these filters (names of :data:`nanoauv.FILTERS`; default:
        every filter). Without ``"sins"`` the main case is not run and the BO-vs-PSO comparison is
        skipped (``mann_whitney.json`` says why; no convergence figure).
    parallel_studies : int, optional
        Studies tuned at once (>= 1; default: the number of cores, ``os.cpu_count()``; 1 = one
        after another, each evaluating on ``threads``). With more than one, each study
        evaluates its missions on its share of ``threads`` (all cores when None) among the
        studies running at that moment (1 each when as many studies as cores run; the last one
        left takes them all), so that the cores are filled by studies: while one study's
        optimiser asks, another's missions run (:mod:`nanoauv.study_pool`). The results are the
        same bit for bit; if one study fails, the others stop after their evaluation in flight
        and its error is raised.

    Returns
    -------
    CompareResult
        ``tuned`` (:func:`nanoauv.report.best_per_study`), ``table4``, ``mann_whitney``,
        ``findings``, ``filters``, ``configs``, ``montecarlo`` (per-run table) and what was
        written, with timings in s; ``summary()`` is ``compare.json``.

    Raises
    ------
    ValueError
        A bad scale, override, filter name or ``parallel_studies``; a stored study made with
        different settings.

    Examples
    --------
    >>> r = run_compare("out/mains-only", "smoke", filters=["mains"])  # doctest: +SKIP
    >>> r.table4["filter"].tolist()  # doctest: +SKIP
    ['MAINS', 'MAINS']
    """
    from ._api import TRAJECTORIES, _filter_list
    from .config import as_config
    from .montecarlo import MC_OUTAGES, monte_carlo, paper_configs
    from .report import build_report
    from .study_pool import check_parallel_studies, run_studies

    sc = resolve_scale(scale, runs=runs, budget=budget, n_seeds=n_seeds)
    flts = _filter_list(filters)
    studies = plan(sc, flts)
    par = min(check_parallel_studies(parallel_studies), max(1, len(studies)))
    profile = as_config(config).base_profile
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    db = out / "study.db"
    sim = _given(threads=threads, config=config, executor=executor)
    scenario = _given(trajectories=None if trajectories is None else list(trajectories),
                      outages=None if outages is None else list(outages))
    t_start = time.perf_counter()
    jobs = [dict(optimizer=opt, filter=flt, loop=lp, budget=n, seed=seed + i, db=str(db),
                 study_name=f"{flt}-{lp}-{opt}-{i}", batch_size=batch_size, config=config, executor=executor,
                 **scenario) for flt, lp, opt, i, n in studies]
    per_study = run_studies(jobs, parallel=par, progress=progress, threads=threads)
    timings: dict[str, float] = {j["study_name"]: per_study[j["study_name"]] for j in jobs}  # plan order
    t_tuning = time.perf_counter() - t_start

    written, tables = _tables(out, db, sim, scenario, flts)
    t_mc, mc, mc_csv, configs = 0.0, None, None, {}
    if montecarlo:
        t0 = time.perf_counter()
        configs = paper_configs(db, warn=False, filters=flts)
        mc = monte_carlo(configs, trajectories=TRAJECTORIES if trajectories is None else trajectories,
                         n_seeds=sc.mc_seeds, outages=MC_OUTAGES if mc_outages is None else mc_outages,
                         seed_base=seed_base, progress=progress, **sim)
        mc_csv = out / "montecarlo.csv"
        mc.to_csv(mc_csv, index=False)
        written.append(str(mc_csv))
        t_mc = time.perf_counter() - t0
        timings["montecarlo"] = t_mc
    findings = _findings(out, tables["tuned"], mc, profile)
    written += [str(out / "findings.csv"), str(out / "findings.md")]
    written += build_report(out, db=db, montecarlo_csv=mc_csv, simulate_figures=simulate_figures, formats=formats,
                            config=config, outages=outages, trajectories=trajectories, threads=threads,
                            executor=executor, progress=False, filters=flts)
    result = CompareResult(out_dir=out, scale_name=scale if isinstance(scale, str) else "custom", scale=sc,
                           profile=profile, db=db, tuned=tables["tuned"], table4=tables["table4"],
                           mann_whitney=tables["mann_whitney"], findings=findings, filters=flts, configs=configs,
                           montecarlo=mc,
                           montecarlo_csv=mc_csv, written=written, timings_s=timings, parallel_studies=par,
                           tuning_s=t_tuning,
                           montecarlo_s=t_mc, wall_s=time.perf_counter() - t_start)
    (out / "wall_time.json").write_text(json.dumps({"profile": profile, "wall_s": result.wall_s,
                                                    "tuning_s": t_tuning, "montecarlo_s": t_mc,
                                                    "parallel_studies": par}, indent=2))
    (out / "compare.json").write_text(json.dumps(result.summary(), indent=2))
    result.written += [str(out / "wall_time.json"), str(out / "compare.json")]
    return result


def _tables(out: Path, db: Path, sim: dict[str, Any], scenario: dict[str, Any],
            filters: Sequence[str]) -> tuple[list[str], dict[str, Any]]:
    """Nominal J per case of ``filters``; ``tuned_params.csv``, ``table4.csv/.md``,
    ``mann_whitney.json``, ``convergence_bo_pso.png`` (the last two: BO vs PSO of the main case,
    skipped with a reason when its filter is not among ``filters``)."""
    import numpy as np

    from . import plots, report
    from ._api import objective
    from .storage import read_evaluations

    nominal = {}
    for flt, lp in cases(filters):
        o = objective(np.zeros(5), filter=flt, loop=lp, **scenario, **sim)
        nominal[(flt, lp)] = float(o["J_uncensored"].iloc[0])
    ev = read_evaluations(db)
    ev = ev[ev["filter"].isin(filters) & ev["loop"].isin(("open", "closed"))].reset_index(drop=True)
    best = report.best_per_study(ev)
    best.to_csv(out / "tuned_params.csv", index=False)
    t4 = report.table4(best, nominal)
    t4.to_csv(out / "table4.csv", index=False)
    (out / "table4.md").write_text(report.markdown_table(t4))
    main = MAIN_CASE in nominal
    mw = report.bo_pso_mann_whitney(best) if main else {
        "case": f"{MAIN_CASE[0]} {MAIN_CASE[1]} loop", "bo_final_J_m": [], "pso_final_J_m": [], "U": math.nan,
        "p_value": math.nan, "conclusion": f"not run: the BO-vs-PSO comparison is of {MAIN_CASE[0].upper()} {MAIN_CASE[1]} loop, "
                                      f"which the filters ({', '.join(filters)}) exclude"}
    (out / "mann_whitney.json").write_text(json.dumps(mw, indent=2))
    written = [str(out / n) for n in ("tuned_params.csv", "table4.csv", "table4.md", "mann_whitney.json")]
    if main:
        fig = plots.plot_convergence(report.convergence_histories(ev, *MAIN_CASE), nominal=nominal[MAIN_CASE],
                                     filter=MAIN_CASE[0], loop=MAIN_CASE[1],
                                     profile=plots.profile_label(sim.get("config")))
        written += plots.save_figure(fig, out / "convergence_bo_pso.png", ("png",))
    return written, {"tuned": best, "table4": t4, "mann_whitney": mw}


def _findings(out: Path, tuned: pd.DataFrame, mc: pd.DataFrame | None, profile: str) -> pd.DataFrame:
    """``findings.csv`` and ``findings.md`` (the paper's findings as tests)."""
    from .report import findings_markdown, paper_findings

    findings = paper_findings(tuned, mc)
    findings.to_csv(out / "findings.csv", index=False)
    (out / "findings.md").write_text(findings_markdown({profile: findings}))
    return findings
