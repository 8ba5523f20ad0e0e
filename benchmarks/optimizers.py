"""Tuner benchmark (issue 16): our Bayesian optimiser against what a user would pick instead, on
the real objectives of the paper profile.

    python benchmarks/optimizers.py --seeds 5 --budget 225 --db runs/optimizers.db --out docs/figures

Cases: the four filter/loop cases (``sins``/``hmm`` x ``open``/``closed``; ``--cases`` takes
``filter:loop`` pairs, ``mains`` too). Optimisers (``--optimizers``): our BO with each
acquisition (``bo-cmes``, the paper's, and ``bo-cei``) at today's defaults, the same with the
defaults before issue 16 pinned (``bo-cmes-v0``, ``bo-cei-v0``) and with those of its first round
(``-v1``: the GP on J itself instead of log J), the paper's PSO (``pso``), random
search (``random``), optuna's TPE with its defaults (``tpe``) and multivariate (``tpe-mv``), and
optuna's GP sampler (``optuna-gp``, listed only where PyTorch is installed). Every one runs as a
:func:`nanoauv.run_study` on the same objective (``nanoauv.objective``, the paper profile's three
missions and seeds), with the same crash and constraint handling: a crashed or infeasible
evaluation is never a best (``best_so_far_m`` of the stored study).

Each study is stored in ``--db`` as it runs (``--parallel`` at a time, one simulation thread
each): a rerun skips the finished studies and resumes the others. ``--report-only`` writes the
report from the database without running anything.

Writes to ``--out``: ``optimizers_best_so_far.png`` (per case, the median best feasible J against
evaluations, with interquartile bands; log scale), ``optimizers_table.md`` (at each budget of
``--budgets``: per optimiser the median [IQR] of the best feasible J, and for each of our BO
variants the two-sided Mann-Whitney U test against every other optimiser, ``scipy.stats``),
``optimizers_curves.csv`` (every study's best-so-far curve) and ``optimizers_summary.md`` (the
README's compact tables: medians with the number of seeds, and at each budget our BO at its
defaults against the best other optimiser).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

import nanoauv
from nanoauv.studies import trials_frame
from nanoauv.study_pool import run_studies
from nanoauv.tuning import BayesianOptimizer, Optimizer, ParticleSwarmOptimizer, RandomSearch
from nanoauv.tuning.optuna_sampler import OptunaOptimizer, gp_available
from nanoauv.tuning.pso import pso_options

DEFAULT_CASES = ("sins:open", "sins:closed", "hmm:open", "hmm:closed")
DEFAULT_BUDGETS = (25, 50, 100, 225)

#: The BO defaults before issue 16, pinned so that the "before" studies stay reproducible.
BO_V0: dict[str, Any] = {"y_transform": "none", "prior_mean": "mean", "lengthscale_prior": "none",
                         "initial_design": "sobol", "trust_region": False}
#: The defaults of issue 16's first round (the GP on J itself), pinned likewise.
BO_V1: dict[str, Any] = {"y_transform": "none"}
#: Ablations (``--optimizers bo-cmes-m ...``; not run by default): ``m``, ``g``, ``mg`` add one
#: part of issue 16's defaults, or both, to the defaults before it; ``c`` changes one setting of
#: today's defaults.
ABLATIONS: dict[str, dict[str, Any]] = {
    "m": {**BO_V0, "prior_mean": "max"},  # the GPs centred on the worst observation
    "g": {**BO_V0, "lengthscale_prior": "gamma"},  # Gamma(3, 6) length-scale prior
    "mg": {**BO_V0, "prior_mean": "max", "lengthscale_prior": "gamma"},  # both (skopt's design)
    # the first round's defaults with the crash classifier instead of virtual points (not the
    # paper's): compare with bo-*-v1
    "c": {**BO_V1, "crash_model": "classifier"},
}

Factory = Callable[[int, int, "float | None"], Optimizer]


def factories() -> dict[str, Factory]:
    """Optimiser label -> ``f(budget, seed, g_max)`` making a fresh optimiser."""
    pso = pso_options(nanoauv.config.default_config()["tuner"]["pso"])
    out: dict[str, Factory] = {
        "bo-cmes": lambda b, s, g: BayesianOptimizer(budget=b, seed=s, g_max=g, acquisition="cmes"),
        "bo-cei": lambda b, s, g: BayesianOptimizer(budget=b, seed=s, g_max=g, acquisition="cei"),
        "bo-cmes-v0": lambda b, s, g: BayesianOptimizer(budget=b, seed=s, g_max=g, acquisition="cmes", **BO_V0),
        "bo-cei-v0": lambda b, s, g: BayesianOptimizer(budget=b, seed=s, g_max=g, acquisition="cei", **BO_V0),
        "bo-cmes-v1": lambda b, s, g: BayesianOptimizer(budget=b, seed=s, g_max=g, acquisition="cmes", **BO_V1),
        "bo-cei-v1": lambda b, s, g: BayesianOptimizer(budget=b, seed=s, g_max=g, acquisition="cei", **BO_V1),
        "pso": lambda b, s, g: ParticleSwarmOptimizer(budget=b, seed=s, g_max=g, **pso),
        "random": lambda b, s, g: RandomSearch(budget=b, seed=s, g_max=g),
        "tpe": lambda b, s, g: OptunaOptimizer(sampler="tpe", budget=b, seed=s, g_max=g),
        "tpe-mv": lambda b, s, g: OptunaOptimizer(sampler="tpe-multivariate", budget=b, seed=s, g_max=g),
    }
    if gp_available():
        out["optuna-gp"] = lambda b, s, g: OptunaOptimizer(sampler="gp", budget=b, seed=s, g_max=g)
    for acq in ("cmes", "cei"):
        for key, kw in ABLATIONS.items():
            out[f"bo-{acq}-{key}"] = _ablated(acq, kw)
    return out


def _ablated(acq: str, kw: dict[str, Any]) -> Factory:
    return lambda b, s, g: BayesianOptimizer(budget=b, seed=s, g_max=g, acquisition=acq, **kw)


def default_labels() -> list[str]:
    """The optimisers run without ``--optimizers``: all but the ablations."""
    ablated = tuple(f"-{k}" for k in ABLATIONS)
    return [lab for lab in factories() if not (lab.startswith("bo-") and lab.endswith(ablated))]


def study_name(label: str, case: str, seed: int) -> str:
    return f"opt-{case.replace(':', '-')}-{label}-s{seed}"


def parse_case(case: str) -> tuple[str, str]:
    flt, _, loop = case.partition(":")
    if flt not in nanoauv.FILTERS or loop not in ("open", "closed"):
        raise SystemExit(f"--cases: {case!r} is not filter:loop with filter in {list(nanoauv.FILTERS)}, "
                         "loop open or closed")
    return flt, loop


def stored_counts(db: Path, curve_files: list[Path]) -> dict[str, int]:
    """Study name -> evaluations stored, in ``db`` or in the curves of an earlier report."""
    out: dict[str, int] = {}
    for f in curve_files:
        c = pd.read_csv(f)
        for (case, label, seed), df in c.groupby(["case", "optimizer", "seed"]):
            out[study_name(str(label), str(case), int(seed))] = len(df)
    if db.exists():
        every = trials_frame(db)
        if len(every):
            out.update(every.groupby("study_name").size().to_dict())
    return out


def run(args: argparse.Namespace, labels: list[str]) -> None:
    make = factories()
    cfg = nanoauv.config.default_config()
    g_open = float(cfg["objective"]["g_max_deg"])
    done = stored_counts(Path(args.db), [Path(f) for f in args.read_curves])
    jobs = []
    # seed by seed, so that an interrupted run leaves whole seeds of every case
    for seed in args.seed_list:
        for case in args.cases:
            flt, loop = parse_case(case)
            g_max = g_open if loop == "open" else None
            for label in labels:
                name = study_name(label, case, seed)
                if done.get(name, 0) >= args.budget:
                    continue
                jobs.append({"optimizer": make[label](args.budget, seed, g_max), "filter": flt, "loop": loop,
                             "budget": args.budget, "seed": seed, "db": args.db, "study_name": name})
    print(f"{len(jobs)} studies to run ({sum(1 for _ in done)} stored)", flush=True)
    if not jobs:
        return
    walls_file = Path(args.db).with_suffix(".walls.json")
    walls = json.loads(walls_file.read_text()) if walls_file.exists() else {}
    # in chunks, so that the wall times are written as the studies finish
    for i in range(0, len(jobs), args.parallel):
        t0 = time.perf_counter()
        w = run_studies(jobs[i:i + args.parallel], parallel=args.parallel, threads=args.parallel,
                        progress=not args.quiet)
        walls.update(w)
        walls_file.write_text(json.dumps(walls, indent=1))
        print(f"{', '.join(w)}: {time.perf_counter() - t0:.0f} s", flush=True)


def curves(dbs: list[Path], labels: list[str], cases: list[str], budget: int,
           curve_files: Sequence[Path] = ()) -> pd.DataFrame:
    """One row per (case, optimiser, seed, evaluations): the best feasible J so far (inf: none).
    A study in several databases is taken from the first; one in no database from the first of
    ``curve_files`` (earlier reports' ``optimizers_curves.csv``) that holds it."""
    parts, seen = [], set()
    for db in dbs:
        if db.exists():
            f = trials_frame(db)
            parts.append(f[~f["study_name"].isin(seen)])
            seen |= set(f["study_name"])
    rows = []
    every = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=["study_name"])
    for case in cases:
        for label in labels:
            prefix = study_name(label, case, 0)[:-1]
            for name, df in every[every["study_name"].str.startswith(prefix)].groupby("study_name"):
                bsf = df.sort_values("index")["best_so_far_m"].to_numpy(dtype=float)[:budget]
                bsf = np.where(np.isfinite(bsf), bsf, np.inf)
                rows.append(pd.DataFrame({"case": case, "optimizer": label, "seed": int(str(name).rsplit("-s", 1)[1]),
                                          "evaluations": np.arange(1, len(bsf) + 1), "best_J_m": bsf}))
    have = {(r["case"].iat[0], r["optimizer"].iat[0], int(r["seed"].iat[0])) for r in rows}
    for f in curve_files:
        old = pd.read_csv(f)
        old = old[old["case"].isin(cases) & old["optimizer"].isin(labels) & (old["evaluations"] <= budget)]
        for key, df in old.groupby(["case", "optimizer", "seed"]):
            if (key[0], key[1], int(key[2])) not in have:
                have.add((key[0], key[1], int(key[2])))
                rows.append(df.assign(best_J_m=df["best_J_m"].astype(float)))
    return pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(
        columns=["case", "optimizer", "seed", "evaluations", "best_J_m"])


def at_budget(c: pd.DataFrame, case: str, label: str, k: int) -> np.ndarray:
    sel = c[(c["case"] == case) & (c["optimizer"] == label) & (c["evaluations"] == k)]
    return sel["best_J_m"].to_numpy(dtype=float)


def fmt(v: np.ndarray) -> str:
    if not len(v):
        return "-"
    q1, med, q3 = np.percentile(v, [25, 50, 75])
    return f"{med:.3f} [{q1:.3f}, {q3:.3f}]"


def report(args: argparse.Namespace, labels: list[str]) -> None:
    from scipy.stats import mannwhitneyu

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    c = curves([Path(args.db), *map(Path, args.read_db)], labels, args.cases, args.budget,
               [Path(f) for f in args.read_curves])
    c = c.sort_values(["case", "optimizer", "seed", "evaluations"], kind="stable")
    c.to_csv(out / "optimizers_curves.csv", index=False, float_format="%.6g")
    ours = [lab for lab in labels if lab.startswith("bo-")]
    others = [lab for lab in labels if not lab.startswith("bo-")]
    lines = ["Best feasible J (m) after k evaluations: median [IQR] over the seeds (n per cell in the last "
             "column); p: two-sided Mann-Whitney U of each BO against each other optimiser "
             "(`scipy.stats.mannwhitneyu`); a study that has no feasible point yet counts as +inf.", ""]
    for case in args.cases:
        lines += [f"### {case}", "", "| k | " + " | ".join(labels) + " | n |",
                  "|---|" + "---|" * (len(labels) + 1)]
        for k in args.budgets:
            cells = [fmt(at_budget(c, case, lab, k)) for lab in labels]
            ns = sorted({len(at_budget(c, case, lab, k)) for lab in labels})
            lines.append(f"| {k} | " + " | ".join(cells) + f" | {'/'.join(map(str, ns))} |")
        lines += ["", "| k | BO | " + " | ".join(f"vs {o}: U, p" for o in others) + " |",
                  "|---|---|" + "---|" * len(others)]
        for k in args.budgets:
            for b in ours:
                a = at_budget(c, case, b, k)
                cells = []
                for o in others:
                    v = at_budget(c, case, o, k)
                    if len(a) < 2 or len(v) < 2:
                        cells.append("-")
                        continue
                    r = mannwhitneyu(a, v, alternative="two-sided")
                    lead = "<" if np.median(a) < np.median(v) else (">" if np.median(a) > np.median(v) else "=")
                    cells.append(f"{lead} {r.statistic:.0f}, {r.pvalue:.3g}")
                lines.append(f"| {k} | {b} | " + " | ".join(cells) + " |")
        lines.append("")
    lines.append("`<`: the BO's median is lower (better) than the other's; `>`: higher.")
    (out / "optimizers_table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    (out / "optimizers_summary.md").write_text(summary(c, labels, args.cases, args.budgets))
    plot(c, labels, args.cases, args.budgets, out / "optimizers_best_so_far.png")


def summary(c: pd.DataFrame, labels: list[str], cases: list[str], budgets: list[int]) -> str:
    """Compact tables for the README: per case, the median best feasible J (number of seeds) of
    each optimiser at each budget, the best in bold; then, per budget, our BO at the profile's
    defaults (``bo-cmes``; not the better of two acquisitions, which would favour it) against the
    best other optimiser (two-sided Mann-Whitney)."""
    from scipy.stats import mannwhitneyu

    ours = [lab for lab in ("bo-cmes",) if lab in labels]
    others = [lab for lab in labels if not lab.startswith("bo-")]
    lines: list[str] = []
    for case in cases:
        if c[c["case"] == case].empty:
            continue
        shown = [lab for lab in labels if len(at_budget(c, case, lab, budgets[0]))]
        lines += [f"**{case.replace(':', ', ')} loop**", "", "| k | " + " | ".join(shown) + " |",
                  "|---|" + "---|" * len(shown)]
        for k in budgets:
            vals = [at_budget(c, case, lab, k) for lab in shown]
            meds = [float(np.median(v)) if len(v) else np.inf for v in vals]
            best = int(np.argmin(meds))
            cells = [f"{m:.3f} ({len(v)})" if len(v) else "-" for m, v in zip(meds, vals)]
            cells[best] = f"**{cells[best]}**"
            lines.append(f"| {k} | " + " | ".join(cells) + " |")
        lines += [""]
        rows = []
        for k in budgets:
            mo = {lab: np.median(at_budget(c, case, lab, k)) for lab in ours if len(at_budget(c, case, lab, k))}
            mx = {lab: np.median(at_budget(c, case, lab, k)) for lab in others if len(at_budget(c, case, lab, k))}
            if not mo or not mx:
                continue
            b, o = min(mo, key=mo.__getitem__), min(mx, key=mx.__getitem__)
            a, v = at_budget(c, case, b, k), at_budget(c, case, o, k)
            p = mannwhitneyu(a, v, alternative="two-sided").pvalue if min(len(a), len(v)) > 1 else float("nan")
            verdict = "leads" if mo[b] < mx[o] else "behind"
            ptxt = f"{p:.2g}" if np.isfinite(p) else "-"
            rows.append(f"| {k} | {b} {mo[b]:.3f} | {o} {mx[o]:.3f} | {verdict} | {ptxt} (n = {len(a)}, {len(v)}) |")
        if rows:
            lines += ["| k | our BO | best other | | Mann-Whitney p |", "|---|---|---|---|---|", *rows, ""]
    return "\n".join(lines) + "\n"


def plot(c: pd.DataFrame, labels: list[str], cases: list[str], budgets: list[int], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(cases)
    cols = 2 if n > 1 else 1
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(6.4 * cols, 4.2 * rows), squeeze=False)
    colours = plt.get_cmap("tab10")
    for ax, case in zip(axes.flat, cases):
        for i, lab in enumerate(labels):
            sel = c[(c["case"] == case) & (c["optimizer"] == lab)]
            if sel.empty:
                continue
            g = sel.groupby("evaluations")["best_J_m"]
            q = g.quantile([0.25, 0.5, 0.75]).unstack()
            k = q.index.to_numpy()
            style = ("--" if lab.endswith("-v0") else "-." if lab.endswith("-v1") else "-") if lab.startswith("bo-") else ":"
            ax.plot(k, q[0.5], style, color=colours(i), lw=1.6, label=f"{lab} (n={sel['seed'].nunique()})")
            ax.fill_between(k, q[0.25], q[0.75], color=colours(i), alpha=0.12, lw=0)
        for b in budgets:
            ax.axvline(b, color="0.8", lw=0.8, zorder=0)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(case.replace(":", ", ") + " loop")
        ax.set_xlabel("evaluations")
        ax.set_ylabel("best feasible J (m)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.suptitle("Tuner benchmark, paper profile: median best-so-far J with interquartile bands")
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    print(f"wrote {path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", nargs="+", default=list(DEFAULT_CASES))
    ap.add_argument("--optimizers", nargs="+", default=None,
                    help="labels (default: every one but the ablations bo-*-m, -g, -mg; optuna-gp only where "
                         "PyTorch is installed)")
    ap.add_argument("--seeds", type=int, default=5, help="seeds 0 .. N-1")
    ap.add_argument("--seed-list", type=int, nargs="+", default=None,
                    help="run only these seeds (several runners on separate databases; see --read-db)")
    ap.add_argument("--read-db", nargs="+", default=[],
                    help="more databases whose studies the report includes (the other runners')")
    ap.add_argument("--read-curves", nargs="+", default=[],
                    help="earlier reports' optimizers_curves.csv: their studies count as run and enter the report "
                         "(a study in a database is taken from the database)")
    ap.add_argument("--budget", type=int, default=225)
    ap.add_argument("--budgets", type=int, nargs="+", default=list(DEFAULT_BUDGETS))
    ap.add_argument("--parallel", type=int, default=2)
    ap.add_argument("--db", default="runs/optimizers.db")
    ap.add_argument("--out", default="runs/optimizers", help="report directory (the README's figures: docs/figures)")
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args()
    known = list(factories())
    labels = args.optimizers or default_labels()
    bad = [lab for lab in labels if lab not in known]
    if bad:
        raise SystemExit(f"--optimizers: unknown {bad}; known here: {known}")
    for case in args.cases:
        parse_case(case)
    args.budgets = [k for k in args.budgets if k <= args.budget]
    args.seed_list = list(range(args.seeds)) if args.seed_list is None else args.seed_list
    Path(args.db).parent.mkdir(parents=True, exist_ok=True)
    if not args.report_only:
        run(args, labels)
    report(args, labels)


if __name__ == "__main__":
    main()
