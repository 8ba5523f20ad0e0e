"""The report of a tuning study: the paper's table 4, the tuning and Monte Carlo tables, the
figures, and the paper's four findings as statistical tests.

Tables of a study database (:mod:`nanoauv.storage`, read with
:func:`nanoauv.storage.read_evaluations`):

- :func:`best_per_study`: the best feasible J and vector of every optimisation run
  (``tuned_params.csv`` of the compare pipeline);
- :func:`table4`: per case, the nominal J and the best and worst of the BO runs' best J beside the
  paper's Table 4 (``tab:opt_results``, :data:`PAPER_TABLE4`; a filter the paper lacks, MAINS,
  has empty paper columns);
- :func:`tuning_table`: per case, best and worst over all runs, the runs of each optimiser,
  evaluations, the best vector
  (``tuning_results.csv`` of :func:`build_report`);
- :func:`convergence_histories`: J in evaluation order of every run, for the convergence figures;
- :func:`tuned_vectors`: the best vector of each (filter, loop) and the study it came from (the
  figures name it);
- :func:`bo_pso_mann_whitney`: final best J of the BO against the PSO runs, SINS open loop
  (``mann_whitney.json``).

:func:`build_report` writes the tables (CSV and :func:`markdown_table`) and the paper's figures.

:func:`paper_findings` takes the best J of every optimisation run (:func:`best_per_study`) and
the Monte Carlo runs (:func:`nanoauv.monte_carlo`) and tests, each with its test, sample sizes and
two-sided p-value:

1. *tuning helps every filter*: goals reached, nominal vs CL-tuned (Fisher's exact test on the
   2x2 table), and the maximum tracking error of the goal-reaching runs, nominal vs CL-tuned
   (Mann-Whitney U), per filter of :data:`nanoauv.FILTERS` (the paper's SINS and HMM, and MAINS);
2. *OL-optimal is not CL-optimal*: the tracking error of the goal-reaching runs of the CL-tuned vs
   the OL-tuned configuration (Mann-Whitney U), per filter; and their goals reached (Fisher);
3. *BO and PSO are comparable*: final best J of the BO runs vs the PSO runs, SINS open loop
   (Mann-Whitney U);
4. *nominal SINS reaches fewer goals than tuned SINS*: nominal vs OL-tuned and vs CL-tuned
   (Fisher's exact test).

The paper's own statement of each finding is in the ``paper`` column (for a filter the paper does
not have, MAINS, a dash: the test is ours).

J is in metres throughout: the RMS position error in open loop, the mean over the missions of the
maximum tracking error in closed loop (``eq:generalOptProb``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

__all__ = [
    "PAPER_TABLE4",
    "best_per_study",
    "bo_pso_mann_whitney",
    "build_report",
    "convergence_histories",
    "findings_markdown",
    "markdown_table",
    "paper_findings",
    "table4",
    "tuned_vectors",
    "tuning_table",
]

#: The paper's Table 4 (``tab:opt_results``): (nominal, best, worst of five BO runs) J per
#: (filter, loop), m. The paper has no MAINS: :func:`table4` and :func:`tuning_table` give its
#: paper columns as NaN.
PAPER_TABLE4: dict[tuple[str, str], tuple[float, float, float]] = {
    ("sins", "open"): (1.410, 0.544, 0.597),
    ("sins", "closed"): (5.072, 1.366, 2.231),
    ("hmm", "open"): (0.700, 0.608, 0.626),
    ("hmm", "closed"): (2.439, 1.826, 2.162),
}

PAPER_STATEMENTS = {
    "tuning helps": "tuned filters track significantly better and reach more goals (SINS 295 -> 344 of 360)",
    "OL-optimal != CL-optimal": "CL-tuned tracks best; HMM OL-tuned reaches significantly fewer goals than nominal",
    "BO ~ PSO": "PSO slightly better on average, difference not significant (5 runs x 225 evaluations)",
    "nominal SINS fewer goals": "295/360 nominal vs 339 (OL-tuned) and 344 (CL-tuned)",
}
#: The filters of the paper (upper case, as in the configuration names): its findings are about them.
_PAPER_FILTERS = tuple(dict.fromkeys(f.upper() for f, _ in PAPER_TABLE4))
#: The ``paper`` cell of a finding tested on a filter the paper does not have.
_NOT_IN_PAPER = "— (not in the paper)"
#: The filter of the report's trajectory and estimation-error figures when it is among the filters
#: (the paper's figures show the SINS); else the first filter reported.
_FIGURE_FILTER = "sins"


def _fisher(a_ok: int, a_n: int, b_ok: int, b_n: int) -> tuple[float, float]:
    from scipy.stats import fisher_exact

    res = fisher_exact([[a_ok, a_n - a_ok], [b_ok, b_n - b_ok]], alternative="two-sided")
    return float(res.statistic), float(res.pvalue)


def _mw(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    from scipy.stats import mannwhitneyu

    if len(x) == 0 or len(y) == 0:
        return math.nan, math.nan
    res = mannwhitneyu(x, y, alternative="two-sided")
    return float(res.statistic), float(res.pvalue)


def _medians(x: np.ndarray, y: np.ndarray) -> str:
    def med(v: np.ndarray) -> float:
        return float(np.median(v)) if len(v) else math.nan

    return f"median {med(x):.3f} m (n={len(x)}) vs {med(y):.3f} m (n={len(y)})"


def _goals(mc: pd.DataFrame, name: str) -> tuple[int, int]:
    g = mc[mc["config"] == name]
    return int(g["goal_reached"].astype(bool).sum()), len(g)


def _tracking(mc: pd.DataFrame, name: str) -> np.ndarray:
    g = mc[(mc["config"] == name) & mc["goal_reached"].astype(bool)]
    return g["max_tracking_error_m"].to_numpy(float)


def paper_findings(best: pd.DataFrame | None, mc: pd.DataFrame | None) -> pd.DataFrame:
    """The paper's four findings as statistical tests, one row per test.

    Parameters
    ----------
    best : pandas.DataFrame or None
        One row per optimisation run with ``filter``, ``loop``, ``optimizer``, ``J_best`` (m)
        (:func:`best_per_study`); None skips its tests.
    mc : pandas.DataFrame or None
        The Monte Carlo runs (:func:`nanoauv.monte_carlo`) with ``config``, ``goal_reached``,
        ``max_tracking_error_m`` (m) and the configuration names of
        :func:`nanoauv.montecarlo.paper_configs`; None skips its tests.

    Returns
    -------
    pandas.DataFrame
        Columns (units in ``df.attrs["units"]``): ``finding``, ``test``, ``comparison``,
        ``statistic`` (the odds ratio of Fisher's test or Mann-Whitney's U), ``p_value``
        (two-sided), ``detail`` (counts and medians in words, m), ``paper`` (what the paper states).
    """
    rows: list[dict[str, Any]] = []

    def add(finding: str, test: str, comparison: str, stat: float, p: float, detail: str) -> None:
        in_paper = comparison.split(" ", 1)[0] in _PAPER_FILTERS
        rows.append({"finding": finding, "test": test, "comparison": comparison, "statistic": stat,
                     "p_value": p, "detail": detail, "paper": PAPER_STATEMENTS[finding] if in_paper else _NOT_IN_PAPER})

    if mc is not None and len(mc):
        from ._api import FILTERS

        names = set(mc["config"])
        for flt in (f.upper() for f in FILTERS):
            nom, ol, cl = f"{flt} nominal", f"{flt} OL-tuned", f"{flt} CL-tuned"
            if nom in names and cl in names:
                (a, n), (b, m) = _goals(mc, nom), _goals(mc, cl)
                odds, p = _fisher(a, n, b, m)
                add("tuning helps", "Fisher exact (goals reached)", f"{flt} nominal vs CL-tuned", odds, p,
                    f"{a}/{n} vs {b}/{m}")
                x, y = _tracking(mc, nom), _tracking(mc, cl)
                u, p = _mw(x, y)
                add("tuning helps", "Mann-Whitney U (tracking error, goal-reaching runs)",
                    f"{flt} nominal vs CL-tuned", u, p, _medians(x, y))
            if ol in names and cl in names:
                x, y = _tracking(mc, cl), _tracking(mc, ol)
                u, p = _mw(x, y)
                add("OL-optimal != CL-optimal", "Mann-Whitney U (tracking error, goal-reaching runs)",
                    f"{flt} CL-tuned vs OL-tuned", u, p, _medians(x, y))
                (a, n), (b, m) = _goals(mc, cl), _goals(mc, ol)
                odds, p = _fisher(a, n, b, m)
                add("OL-optimal != CL-optimal", "Fisher exact (goals reached)", f"{flt} CL-tuned vs OL-tuned",
                    odds, p, f"{a}/{n} vs {b}/{m}")
            if flt == "SINS" and nom in names:
                for other in (ol, cl):
                    if other in names:
                        (a, n), (b, m) = _goals(mc, nom), _goals(mc, other)
                        odds, p = _fisher(a, n, b, m)
                        add("nominal SINS fewer goals", "Fisher exact (goals reached)",
                            f"SINS nominal vs {other.split(' ', 1)[1]}", odds, p, f"{a}/{n} vs {b}/{m}")
    if best is not None and len(best):
        case = best[(best["filter"] == "sins") & (best["loop"] == "open")]
        bo = case[case["optimizer"] == "bo"]["J_best"].to_numpy(float)
        pso = case[case["optimizer"] == "pso"]["J_best"].to_numpy(float)
        if len(bo) and len(pso):
            u, p = _mw(bo, pso)
            add("BO ~ PSO", "Mann-Whitney U (final best J)", "SINS OL: BO vs PSO", u, p,
                f"BO median {np.median(bo):.3f} m (n={len(bo)}), PSO median {np.median(pso):.3f} m (n={len(pso)})")
    out = pd.DataFrame(rows, columns=["finding", "test", "comparison", "statistic", "p_value", "detail", "paper"])
    out.attrs["units"] = {c: ("1" if c in ("statistic", "p_value") else "-") for c in out.columns}
    return out


def findings_markdown(tables: dict[str, pd.DataFrame]) -> str:
    """A ``finding | paper | <profile> ...`` markdown table from :func:`paper_findings` tables keyed
    by profile name (rows matched by finding, comparison and test)."""
    profiles = list(tables)
    keys: dict[tuple[str, str, str], str] = {}  # -> the paper's statement
    for t in tables.values():
        papers = t["paper"] if "paper" in t else [PAPER_STATEMENTS[f] for f in t["finding"]]
        for f, c, test, paper in zip(t["finding"], t["comparison"], t["test"], papers):
            keys.setdefault((f, c, test), str(paper))
    lines = ["| finding | paper | " + " | ".join(f"{p} profile" for p in profiles) + " |",
             "|---|---|" + "---|" * len(profiles)]
    for (f, c, test), paper in keys.items():
        cells = []
        for p in profiles:
            t = tables[p]
            r = t[(t["finding"] == f) & (t["comparison"] == c) & (t["test"] == test)]
            if r.empty:
                cells.append("—")
            else:
                r = r.iloc[0]
                cells.append(f"{r['detail']}; {test.split(' (')[0]} p = {r['p_value']:.2g}")
        what = test.split("(", 1)[1].rstrip(")") if "(" in test else test
        lines.append(f"| {f}: {c}, {what} | {paper} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# tables of a study database


def markdown_table(df: pd.DataFrame) -> str:
    """A markdown table of ``df`` (floats with three decimals, NaN as "—").

    Parameters
    ----------
    df : pandas.DataFrame
        The table; a column with a unit in ``df.attrs["units"]`` (other than ``-`` and ``1``)
        gets it in its header, e.g. ``best (m)``.

    Returns
    -------
    str
        The markdown text, one line per row after the header.
    """
    cols = list(df.columns)
    units = df.attrs.get("units", {})

    def head(c: str) -> str:
        u = units.get(c, "-")
        return c if u in ("-", "1") or c.endswith("_" + u) else f"{c} ({u})"

    lines = ["| " + " | ".join(map(head, cols)) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        cells = []
        for c in cols:
            v = r[c]
            cells.append(("—" if math.isnan(v) else f"{v:.3f}") if isinstance(v, float) else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def best_per_study(ev: pd.DataFrame) -> pd.DataFrame:
    """The best feasible evaluation of every optimisation run.

    Parameters
    ----------
    ev : pandas.DataFrame
        Every evaluation of a study database (:func:`nanoauv.storage.read_evaluations`).

    Returns
    -------
    pandas.DataFrame
        One row per study (by name), units in ``df.attrs["units"]``: ``study``, ``filter``,
        ``loop``, ``optimizer``, ``evaluations`` (count), ``J_best`` (m) and ``a1`` … ``a5`` (log10
        multipliers) of its best feasible evaluation (NaN if it has none).
    """
    feas = ev[ev["feasible"]]
    rows = []
    for name, g in ev.groupby("study_name", sort=True):
        f = feas[feas["study_name"] == name]
        first = g.iloc[0]
        best = f.loc[f["J"].idxmin()] if len(f) else None
        rows.append({"study": name, "filter": first["filter"], "loop": first["loop"], "optimizer": first["optimizer"],
                     "evaluations": len(g), "J_best": math.nan if best is None else float(best["J"]),
                     **{f"a{k}": (math.nan if best is None else float(best[f"a{k}"])) for k in range(1, 6)}})
    out = pd.DataFrame(rows)
    out.attrs["units"] = {"study": "-", "filter": "-", "loop": "-", "optimizer": "-", "evaluations": "1", "J_best": "m",
                          **{f"a{k}": "1" for k in range(1, 6)}}
    return out


def table4(best: pd.DataFrame, nominal: Mapping[tuple[str, str], float]) -> pd.DataFrame:
    """The paper's Table 4 beside ours.

    Parameters
    ----------
    best : pandas.DataFrame
        :func:`best_per_study`.
    nominal : mapping
        ``{(filter, loop): J of the nominal vector}``, m: the cases of the table, in this order
        (e.g. every case of :data:`PAPER_TABLE4`); a case of ``best`` it lacks follows with a NaN
        nominal J.

    Returns
    -------
    pandas.DataFrame
        One row per case, units in ``df.attrs["units"]``: ``filter``, ``loop``, ``nominal_J_m``,
        ``bo_best_J_m``, ``bo_worst_J_m`` (m; the best and worst of the BO runs' ``J_best``),
        ``bo_runs`` (count), ``paper_nominal_m``, ``paper_best_m``, ``paper_worst_m`` (m; NaN for a
        case the paper lacks, such as MAINS: "—" in :func:`markdown_table`).
    """
    from ._api import FILTERS

    cases = list(nominal)
    if len(best) and "filter" in best:
        rank = {f: k for k, f in enumerate(FILTERS)}
        loops = {"open": 0, "closed": 1}
        extra = {c for c in zip(best["filter"], best["loop"]) if c not in nominal}
        cases += sorted(extra, key=lambda c: (rank.get(c[0], len(rank)), c[0], loops.get(c[1], 2), c[1]))
    rows = []
    for flt, lp in cases:
        pn, pb, pw = PAPER_TABLE4.get((flt, lp), (math.nan,) * 3)
        bo = (best[(best["filter"] == flt) & (best["loop"] == lp) & (best["optimizer"] == "bo")]["J_best"]
              if len(best) else pd.Series([], dtype=float))
        rows.append({"filter": flt.upper(), "loop": lp, "nominal_J_m": float(nominal.get((flt, lp), math.nan)),
                     "bo_best_J_m": bo.min() if len(bo) else math.nan, "bo_worst_J_m": bo.max() if len(bo) else math.nan,
                     "bo_runs": len(bo), "paper_nominal_m": pn, "paper_best_m": pb, "paper_worst_m": pw})
    out = pd.DataFrame(rows, columns=["filter", "loop", "nominal_J_m", "bo_best_J_m", "bo_worst_J_m", "bo_runs",
                                      "paper_nominal_m", "paper_best_m", "paper_worst_m"])
    out.attrs["units"] = {c: ("m" if c.endswith("_m") else "1" if c == "bo_runs" else "-") for c in out.columns}
    return out


def bo_pso_mann_whitney(best: pd.DataFrame) -> dict[str, Any]:
    """Final best J of the BO runs against the PSO runs, SINS open loop (paper fig. 5).

    Parameters
    ----------
    best : pandas.DataFrame
        :func:`best_per_study`.

    Returns
    -------
    dict
        ``case``, ``bo_final_J_m`` and ``pso_final_J_m`` (both samples, m), ``U`` (Mann-Whitney
        statistic), ``p_value`` (two-sided; NaN if a sample is empty) and ``conclusion``.
    """
    case = best[(best["filter"] == "sins") & (best["loop"] == "open")]
    bo = case[case["optimizer"] == "bo"]["J_best"].to_numpy(float)
    pso = case[case["optimizer"] == "pso"]["J_best"].to_numpy(float)
    u, p = _mw(bo, pso)
    conclusion = ("not tested" if math.isnan(p) else
                  "difference not significant at 5 %" if p >= 0.05 else "significant at 5 %")
    return {"case": "sins open loop", "bo_final_J_m": bo.tolist(), "pso_final_J_m": pso.tolist(),
            "U": u, "p_value": p, "conclusion": conclusion}


def tuning_table(ev: pd.DataFrame, nominal: Mapping[tuple[str, str], float] | None = None) -> pd.DataFrame:
    """One row per (filter, loop) case: the tuned J beside the nominal J, runs counted per optimiser.

    Parameters
    ----------
    ev : pandas.DataFrame
        Every evaluation of a study database (:func:`nanoauv.storage.read_evaluations`): columns
        ``study_name``, ``filter``, ``loop``, ``optimizer``, ``J`` (m), ``feasible``, ``a1`` … ``a5``.
    nominal : mapping, optional
        ``{(filter, loop): J of the nominal vector a = 0}``, m (missing: NaN).

    Returns
    -------
    pandas.DataFrame
        Columns (units in ``df.attrs["units"]``): ``filter``, ``loop``; ``nominal`` (m), the
        nominal J; ``best`` and ``worst`` (m), the best and the worst over the optimisation runs
        (of every optimiser) of each run's best feasible J; ``best_optimizer``, the optimiser of
        the run that found ``best``; ``runs_<optimizer>`` (e.g. ``runs_bo``, ``runs_pso``), the
        number of optimisation runs of each optimiser in the database; ``evaluations`` and
        ``feasible``, the evaluations of all runs and the feasible ones; ``best_params``, the best
        vector a1..a5 (log10 multipliers); ``paper_nominal``, ``paper_best``, ``paper_worst`` (m),
        the paper's table 4 (NaN for a case it lacks).
    """
    nominal = dict(nominal or {})
    order = ["bo", "pso", "random"]
    optimizers = sorted(ev["optimizer"].unique(), key=lambda o: (order.index(o) if o in order else len(order), o))
    rows = []
    for (flt, lp), g in ev.groupby(["filter", "loop"], sort=True):
        feas = g[g["feasible"]]
        per_run = feas.groupby("study_name")["J"].min()
        best_row = feas.loc[feas["J"].idxmin()] if len(feas) else None
        pn, pb, pw = PAPER_TABLE4.get((flt, lp), (math.nan,) * 3)
        runs = g.groupby("optimizer")["study_name"].nunique()
        rows.append({
            "filter": flt, "loop": lp,
            "nominal": float(nominal.get((flt, lp), math.nan)),
            "best": float(per_run.min()) if len(per_run) else math.nan,
            "worst": float(per_run.max()) if len(per_run) else math.nan,
            "best_optimizer": "" if best_row is None else str(best_row["optimizer"]),
            **{f"runs_{o}": int(runs.get(o, 0)) for o in optimizers},
            "evaluations": len(g),
            "feasible": int(g["feasible"].sum()),
            "best_params": [] if best_row is None else [round(float(best_row[f"a{k}"]), 4) for k in range(1, 6)],
            "paper_nominal": pn, "paper_best": pb, "paper_worst": pw,
        })
    out = pd.DataFrame(rows)
    out.attrs["units"] = {"filter": "-", "loop": "-", "nominal": "m", "best": "m", "worst": "m", "best_optimizer": "-",
                          **{f"runs_{o}": "1" for o in optimizers}, "evaluations": "1", "feasible": "1",
                          "best_params": "1", "paper_nominal": "m", "paper_best": "m", "paper_worst": "m"}
    return out


def convergence_histories(ev: pd.DataFrame, filter: str, loop: str) -> dict[str, list[np.ndarray]]:
    """J of every run of one case in evaluation order, for the convergence figures.

    Parameters
    ----------
    ev : pandas.DataFrame
        Every evaluation of a study database (:func:`nanoauv.storage.read_evaluations`).
    filter : {"sins", "hmm", "mains"}
        The filter (one of :data:`nanoauv.FILTERS`).
    loop : {"open", "closed"}
        The loop it was tuned in.

    Returns
    -------
    dict
        ``{"BO": [array of J per evaluation, m (NaN if infeasible)] per run, "PSO": ...}``,
        runs in study-name order.
    """
    g = ev[(ev["filter"] == filter) & (ev["loop"] == loop)]
    out: dict[str, list[np.ndarray]] = {}
    for (opt, _name), h in g.groupby(["optimizer", "study_name"], sort=True):
        h = h.sort_values("index", kind="stable")
        out.setdefault(str(opt).upper(), []).append(np.where(h["feasible"], h["J"], np.nan).astype(float))
    return out


# --------------------------------------------------------------------------------------------
# the report


def build_report(out_dir: str | os.PathLike[str], *, db: str | os.PathLike[str] | None = None,
                 montecarlo_csv: str | os.PathLike[str] | None = None, simulate_figures: bool = True,
                 formats: Sequence[str] = ("png", "pdf"), config: Any = None, outages: Any = None,
                 trajectories: Sequence[str] | None = None, threads: int | None = None, executor: Any = None,
                 progress: bool = False, allan_duration_s: float = 600.0,
                 filters: Sequence[str] | None = None) -> list[str]:
    """Tables and figures from a study database and/or a Monte Carlo CSV; returns the written files.

    With ``simulate_figures`` it also runs the nominal objective of every case (for the tuning table
    and the convergence figures' dashed lines), one closed-loop mission per trajectory (trajectory
    figure, SINS CL-tuned or nominal), a SINS open-loop lawnmower (estimation-error figure, SINS
    OL-tuned or nominal) and a static run (Allan-deviation figure); every figure names the profile,
    filter, loop and vector (nominal, or tuned and by which study). ``outages`` None:
    ``DEFAULT_OUTAGES``; ``trajectories`` None: all three. With ``filters`` the study tables and
    the box plot show only those filters, and the two figures show the SINS only when it is among
    them (else the first of ``filters``).

    Parameters
    ----------
    out_dir : str or path
        Output directory (created).
    db : str or path, optional
        Study database: ``tuning_results.csv/.md`` (:func:`tuning_table`), the tuning figure and
        one convergence figure per case.
    montecarlo_csv : str or path, optional
        Per-run table of :func:`nanoauv.monte_carlo`: ``montecarlo_summary.csv/.md`` and the box plot.
    simulate_figures : bool, default True
        Also run the simulations above (nominal J, trajectory, estimation-error and Allan figures).
    formats : sequence of str, default ("png", "pdf")
        Figure formats.
    config : Config or dict, optional
        Simulation configuration of those runs (None = paper profile).
    outages : sequence of (start_s, duration_s), optional
        USBL outages of the nominal-J runs, s.
    trajectories : sequence of str, optional
        Missions of the nominal-J runs and the trajectory figure.
    threads, executor, progress
        As for :func:`nanoauv.evaluate`.
    allan_duration_s : float, default 600.0
        Length of the static run of the Allan-deviation figure, s.
    filters : sequence of str, optional
        Report only these filters (names of :data:`nanoauv.FILTERS`; default: every filter).

    Returns
    -------
    list of str
        The files written.

    Raises
    ------
    ValueError
        An unknown filter name, or a database without an evaluation of (those) filters.
    FileNotFoundError
        ``montecarlo_csv`` does not exist.
    """
    from ._api import DEFAULT_OUTAGES, TRAJECTORIES, _filter_list
    from .plots import profile_label
    from .storage import read_evaluations

    flts = _filter_list(filters)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    outages = DEFAULT_OUTAGES if outages is None else outages
    trajectories = TRAJECTORIES if trajectories is None else trajectories
    sim = {"config": config, "outages": outages, "trajectories": trajectories, "threads": threads,
           "executor": executor, "progress": progress}
    profile = profile_label(config)
    written: list[str] = []
    tuned: dict[str, dict[str, Any]] | None = None
    if db is not None:
        ev = read_evaluations(db)
        # the single-objective studies (a Pareto study, loop "open+closed", has its own front: nanoauv pareto)
        ev = ev[ev["filter"].isin(flts) & ev["loop"].isin(("open", "closed"))].reset_index(drop=True)
        if ev.empty:
            raise ValueError(f"{os.fspath(db)} holds no evaluation of a single-objective {' or '.join(flts)} study; "
                             "nothing to report")
        tuned = tuned_vectors(ev)
        written += _report_study(out, ev, formats, sim if simulate_figures else None, profile)
    if montecarlo_csv is not None:
        written += _report_montecarlo(out, montecarlo_csv, formats, profile, tuned, flts)
    if simulate_figures:
        written += _report_simulations(out, tuned, formats, config=config, outages=outages, trajectories=trajectories,
                                       allan_duration_s=allan_duration_s, profile=profile,
                                       filter=_FIGURE_FILTER if _FIGURE_FILTER in flts else flts[0])
    return written


def tuned_vectors(ev: pd.DataFrame) -> dict[str, dict[str, Any]]:
    """The tuned vectors of a study database's evaluations, keyed by configuration name
    (:func:`nanoauv.montecarlo.config_name`, e.g. ``"SINS CL-tuned"``): ``params``, ``study``
    (the study it came from) and ``J`` of the best feasible evaluation of each (filter, loop), the
    one :func:`nanoauv.montecarlo.paper_configs` picks. Cases without one are absent."""
    from .montecarlo import config_name

    out: dict[str, dict[str, Any]] = {}
    for (flt, lp), g in ev[ev["feasible"]].groupby(["filter", "loop"], sort=True):
        best = g.loc[g["J"].idxmin()]
        out[config_name(str(flt), str(lp))] = {"params": [float(best[f"a{k}"]) for k in range(1, 6)],
                                                "study": str(best["study_name"]), "J": float(best["J"])}
    return out


def _vector(tuned: Mapping[str, Mapping[str, Any]] | None, filter: str, loop: str) -> tuple[list[float], str]:
    """The tuned vector of (filter, loop) and its label for a figure; the nominal vector, saying
    so, when the database has no such study."""
    from .montecarlo import config_name

    name = config_name(filter, loop)
    t = None if tuned is None else tuned.get(name)
    if t is None:
        why = "no study database" if tuned is None else f"no feasible {filter.upper()} {loop}-loop study"
        return [0.0] * 5, f"nominal vector (a = 0; {why})"
    return list(t["params"]), f"{name.split()[1]} vector (study {t['study']}, J = {t['J']:.2f} m)"


def _mc_sources(mc: pd.DataFrame, tuned: Mapping[str, Mapping[str, Any]] | None) -> dict[str, str]:
    """Per Monte Carlo configuration, where its vector came from: a = 0, the database's study
    (when the vector is that study's best), or neither."""
    out: dict[str, str] = {}
    cols = [f"a{k}" for k in range(1, 6)]
    if not set(cols) <= set(mc.columns):
        return out
    for name, g in mc.groupby("config", sort=False):
        a = g[cols].iloc[0].to_numpy(float)
        t = None if tuned is None else tuned.get(str(name))
        if not np.any(a):
            out[str(name)] = "a = 0"
        elif t is not None and np.allclose(a, t["params"], rtol=0, atol=1e-9):
            out[str(name)] = f"study {t['study']}"
        elif tuned is not None:
            out[str(name)] = "not a study of this database"
    return out


def _report_study(out: Path, ev: pd.DataFrame, formats: Sequence[str], sim: dict[str, Any] | None,
                  profile: str) -> list[str]:
    """``tuning_results.csv/.md/figure`` and one convergence figure per case (nominal J when ``sim``)."""
    from . import plots
    from ._api import objective

    cases = sorted(set(zip(ev["filter"], ev["loop"])))
    nominal: dict[tuple[str, str], float] = {}
    uncensored: dict[tuple[str, str], float] = {}
    if sim is not None:
        for flt, lp in cases:
            o = objective(np.zeros(5), filter=flt, loop=lp, trajectories=sim["trajectories"], outages=sim["outages"],
                          config=sim["config"], threads=sim["threads"], executor=sim["executor"],
                          progress=sim["progress"])
            nominal[(flt, lp)] = float(o["J"].iloc[0])
            uncensored[(flt, lp)] = float(o["J_uncensored"].iloc[0])
    table = tuning_table(ev, nominal)
    # J of the nominal vector even when one of its runs missed the goal (then `nominal` is NaN).
    table.insert(3, "nominal_uncensored", [uncensored.get((f, lp), math.nan)
                                           for f, lp in zip(table["filter"], table["loop"])])
    table.attrs["units"]["nominal_uncensored"] = "m"
    table.to_csv(out / "tuning_results.csv", index=False)
    (out / "tuning_results.md").write_text(markdown_table(table))
    written = [str(out / "tuning_results.csv"), str(out / "tuning_results.md")]
    fig = plots.plot_tuning_results(table, profile=profile)
    written += plots.save_figure(fig, out / "tuning_results", formats)
    for flt, lp in cases:
        hist = convergence_histories(ev, flt, lp)
        fig = plots.plot_convergence(hist, nominal=nominal.get((flt, lp)), filter=flt, loop=lp, profile=profile)
        written += plots.save_figure(fig, out / f"convergence_{flt}_{lp}", formats)
    return written


def _report_montecarlo(out: Path, montecarlo_csv: str | os.PathLike[str], formats: Sequence[str], profile: str,
                       tuned: Mapping[str, Mapping[str, Any]] | None, filters: Sequence[str]) -> list[str]:
    """``montecarlo_summary.csv/.md`` and the box plot (the configurations of ``filters``)."""
    from . import plots
    from .montecarlo import summarize_monte_carlo

    p = Path(montecarlo_csv)
    if not p.is_file():
        raise FileNotFoundError(f"Monte Carlo CSV not found: {montecarlo_csv}")
    mc = pd.read_csv(p)
    if "filter" in mc:
        mc = mc[mc["filter"].isin(filters)].reset_index(drop=True)
    summ = summarize_monte_carlo(mc)
    summ.to_csv(out / "montecarlo_summary.csv", index=False)
    (out / "montecarlo_summary.md").write_text(markdown_table(summ))
    written = [str(out / "montecarlo_summary.csv"), str(out / "montecarlo_summary.md")]
    fig = plots.plot_monte_carlo(mc, profile=profile, sources=_mc_sources(mc, tuned))
    return written + plots.save_figure(fig, out / "montecarlo_boxplot", formats)


def _report_simulations(out: Path, tuned: Mapping[str, Mapping[str, Any]] | None, formats: Sequence[str], *,
                        config: Any, outages: Any, trajectories: Sequence[str], allan_duration_s: float,
                        profile: str, filter: str) -> list[str]:
    """The figures needing simulations: trajectories (``filter`` CL-tuned), estimation error
    (``filter`` OL-tuned, lawnmower), Allan deviation (a static run); each names the vector it ran."""
    from . import plots
    from ._api import simulate
    from .config import as_config

    cl, cl_label = _vector(tuned, filter, "closed")
    ol, ol_label = _vector(tuned, filter, "open")
    runs = {t: simulate(t, navigation=filter, loop="closed", seed=0, outages=outages, config=config, params=cl)
            for t in trajectories}
    fig = plots.plot_trajectories(runs, profile=profile, label=cl_label)
    written = plots.save_figure(fig, out / "trajectories", formats)
    run = simulate("lawnmower", navigation=filter, loop="open", seed=0, outages=outages, config=config, params=ol)
    fig = plots.plot_estimation_error(run, profile=profile, label=ol_label)
    written += plots.save_figure(fig, out / f"estimation_error_{filter}_open", formats)
    static = simulate("static", duration_s=allan_duration_s, seed=0, outages=(), config=config)
    fig = plots.plot_allan(static, config=as_config(config).to_dict(), profile=profile)
    return written + plots.save_figure(fig, out / "allan", formats)
