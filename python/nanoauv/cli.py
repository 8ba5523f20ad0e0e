"""The ``nanoauv`` command line: simulate, evaluate, tune, compare, montecarlo, ablation, outage, report, config,
studies, identify.

Every command takes ``--config FILE.toml`` with overrides of the simulation parameters (the
sections of ``nanoauv config --dump``) and two optional CLI-level tables::

    [scenario]                       # runs of evaluate / tune / montecarlo / compare
    trajectories = ["spiral", "zigzag", "lawnmower"]
    outages = [[120.0, 30.0]]        # optimisation: one 30 s USBL outage
    mc_outages = [[60.0, 10.0], [180.0, 30.0]]
    n_seeds = 120                    # Monte Carlo seeds per trajectory
    seed_base = 1000

    [tuning]
    optimizer = "bo"                 # bo | pso | random
    budget = 225
    seed = 0
    batch_size = 1
    runs = 5                         # optimisation runs per case (compare)

The commands only parse and call the library: ``compare`` runs :func:`nanoauv.pipeline.run_compare`
(the same study sizes, :data:`nanoauv.pipeline.SCALES`, as ``examples/compare_bo_pso.py``),
``report`` :func:`nanoauv.report.build_report`.

Command-line flags override the file. A missing file, malformed TOML, an unknown key, a wrong
type or an out-of-range value is reported on one line on stderr (naming the key) with exit code 2.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from . import _core
from ._cli_checks import (
    EXIT_BROKEN_PIPE,
    CliError,
    VersionAction,
    check_args,
    fail,
    message,
    one_line_errors,
    parsers,
    quiet_stdout,
)
from .names import FILTERS, NAVIGATIONS
from .settings import _OPTIMIZERS, _TRAJECTORIES, Settings, cli_tables_toml, load_settings

__all__ = ["main", "build_parser", "load_settings", "Settings", "CliError"]

# --------------------------------------------------------------------------------------------
# helpers


def _print_json(obj: Any) -> None:
    from .storage import jsonable

    print(json.dumps(jsonable(obj), indent=2))


class _Exec:
    """Executor from --executor/--scheduler/--workers (None for the default in-process path)."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.executor = None

    def __enter__(self):
        a = self.args
        if a.executor == "dask":
            from .executors import DaskExecutor

            self.executor = DaskExecutor(scheduler=a.scheduler, n_workers=a.workers or 2)
        elif a.scheduler is not None:
            raise CliError("--scheduler needs --executor dask")
        return self

    @property
    def threads(self) -> int | None:
        return None if self.executor is not None else self.args.workers

    def __exit__(self, *exc) -> None:
        if self.executor is not None:
            self.executor.close()


def _outages_arg(args: argparse.Namespace, settings: Settings, key: str, default: Any) -> list[tuple[float, float]]:
    if getattr(args, "no_outages", False):
        return []
    if getattr(args, "outage", None):
        out = [(float(s), float(d)) for s, d in args.outage]
        _core.check_outages(out, "--outage")  # the core's rules; the error names `--outage[i]`
        return out
    return [tuple(o) for o in settings.scenario.get(key, default)]


def _progress(args: argparse.Namespace) -> bool:
    return not args.no_progress


# --------------------------------------------------------------------------------------------
# commands


def cmd_config(args: argparse.Namespace, settings: Settings) -> int:
    from .config import Config

    cfg = settings.config if settings.config is not None else Config()
    if args.dump:
        text = cfg.to_toml(comments=True).rstrip("\n") + "\n\n" + cli_tables_toml()
        sys.stdout.write(text.rstrip("\n") + "\n")
    else:
        where = settings.path or "defaults"
        print(f"configuration OK ({where}); sections: {', '.join(cfg)}")
    return 0


def cmd_simulate(args: argparse.Namespace, settings: Settings) -> int:
    from ._api import DEFAULT_OUTAGES, simulate
    from .tables import check_format

    if args.out:
        try:
            check_format(args.format)  # before the simulation, not after it
        except ImportError as e:
            raise CliError(f"--format parquet: {e}") from None
    outages = _outages_arg(args, settings, "outages", DEFAULT_OUTAGES)
    if args.rosbag:
        from .rosbag import check_rosbag_output, export_rosbag

        check_rosbag_output(args.rosbag, "--rosbag")  # before the simulation, not after it
    t0 = time.perf_counter()
    run = simulate(args.trajectory, navigation=args.navigation, loop=args.loop, seed=args.seed, outages=outages,
                   noise=not args.no_noise, current=not args.no_current, mismatch=not args.no_mismatch,
                   duration_s=args.duration, config=settings.config, params=args.params)
    wall = time.perf_counter() - t0
    written: list[str] = []
    if args.out:
        written = run.save(args.out, format=args.format, every=args.log_every)
        if args.navigation != "truth":  # the filter's NIS / NEES chi-square tests
            from .consistency import consistency_table
            from .tables import write_table

            written.append(str(write_table(consistency_table(run), Path(args.out) / f"consistency.{args.format}",
                                           format=args.format)))
        if args.plot:
            from .plots import plot_estimation_error, plot_trajectories, profile_label, save_figure

            out = Path(args.out)
            if args.trajectory != "static":
                profile = profile_label(settings.config)
                written += save_figure(plot_trajectories([run], profile=profile), out / "trajectory", "png")
                if args.navigation != "truth":
                    written += save_figure(plot_estimation_error(run, profile=profile), out / "estimation_error",
                                           "png")
    if args.rosbag:
        written.append(export_rosbag(run, args.rosbag))
    _print_json({"summary": run.summary, "settings": run.settings, "wall_time_s": round(wall, 3),
                 "written": written})
    return 0


def cmd_evaluate(args: argparse.Namespace, settings: Settings) -> int:
    import numpy as np

    from ._api import DEFAULT_OUTAGES, aggregate_objective, evaluate

    params = np.array(args.params if args.params else [[0.0] * 5], dtype=float)
    trajectories = settings.pick("scenario", "trajectories", args.trajectories, list(_TRAJECTORIES))
    outages = _outages_arg(args, settings, "outages", DEFAULT_OUTAGES)
    with _Exec(args) as ex:
        t0 = time.perf_counter()
        runs = evaluate(params, filter=args.filter, loop=args.loop, trajectories=trajectories, seeds=args.seeds,
                        outages=outages, threads=ex.threads, config=settings.config, progress=_progress(args),
                        executor=ex.executor)
        wall = time.perf_counter() - t0
    obj = aggregate_objective(runs, loop=args.loop, config=settings.config)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        runs.to_csv(args.out, index=False)
    cols = ["param_index", "a1", "a2", "a3", "a4", "a5", "J", "g", "crashed", "crash_reason", "goals_reached", "runs"]
    _print_json({"filter": args.filter, "loop": args.loop, "objective": obj[cols].to_dict(orient="records"),
                 "runs": runs.drop(columns=["sum_sq_position_error", "sum_sq_euler_error"]).to_dict(orient="records"),
                 "wall_time_s": round(wall, 3)})
    return 0


def _study_kwargs(args: argparse.Namespace, settings: Settings) -> dict[str, Any]:
    from ._api import DEFAULT_OUTAGES

    return dict(
        trajectories=settings.pick("scenario", "trajectories", args.trajectories, list(_TRAJECTORIES)),
        outages=_outages_arg(args, settings, "outages", DEFAULT_OUTAGES),
    )


def _run_study(**kw):
    from .study import run_study

    return run_study(**{k: v for k, v in kw.items() if v is not None or k in ("study_name", "threads")})


def _best_dict(study: Any) -> Any:
    import pandas as pd

    best: Any = getattr(study, "best", None)
    if hasattr(best, "as_dict"):
        return best.as_dict()
    if isinstance(best, pd.Series):
        return best.to_dict()
    if isinstance(best, pd.DataFrame):
        return best.to_dict(orient="records")
    if hasattr(best, "_asdict"):
        return best._asdict()
    if hasattr(best, "__dict__") and not isinstance(best, (dict, list)):
        return {k: v for k, v in vars(best).items() if not k.startswith("_")}
    return best


def cmd_tune(args: argparse.Namespace, settings: Settings) -> int:
    optimizer = settings.pick("tuning", "optimizer", args.optimizer, "bo")
    budget = settings.pick("tuning", "budget", args.budget, 225)
    seed = settings.pick("tuning", "seed", args.seed, 0)
    batch_size = settings.pick("tuning", "batch_size", args.batch_size, 1)
    if args.log and (args.trajectories or args.outage or args.no_outages):
        raise CliError("--log: --trajectories, --outage and --no-outages do not apply to a study on a log")
    kw = _study_kwargs(args, settings) if not args.log else {"trajectories": None, "outages": None}
    with _Exec(args) as ex:
        t0 = time.perf_counter()
        study = _run_study(optimizer=optimizer, filter=args.filter, loop=args.loop, budget=budget, seed=seed,
                           trajectories=kw["trajectories"], outages=kw["outages"], db=args.db,
                           batch_size=batch_size, progress=_progress(args), executor=ex.executor,
                           config=settings.config, study_name=args.study_name, threads=ex.threads,
                           criterion=args.criterion, log=args.log)
        wall = time.perf_counter() - t0
    hist = getattr(study, "history", None)
    _print_json({"study": study.name, "filter": args.filter, "loop": args.loop, "criterion": args.criterion,
                 "log": args.log, "optimizer": optimizer,
                 "budget": budget, "seed": seed, "db": args.db, "evaluations": None if hist is None else len(hist),
                 "new_evaluations": study.new_evaluations, "best": _best_dict(study), "wall_time_s": round(wall, 1)})
    return 0


def _parse_sets(sets: Sequence[Sequence[str]] | None) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for item in sets or ():
        name, flt, *vals = item
        if flt not in FILTERS:
            raise CliError(f"--set {name}: filter must be one of {', '.join(map(repr, FILTERS))}, got {flt!r}")
        try:
            a = [float(v) for v in vals]
        except ValueError:
            raise CliError(f"--set {name}: the five parameters must be numbers, got {vals!r}") from None
        out[name] = {"filter": flt, "params": a}
    return out


def cmd_montecarlo(args: argparse.Namespace, settings: Settings) -> int:
    import pandas as pd

    from .montecarlo import MC_OUTAGES, config_name, monte_carlo, paper_configs, summarize_monte_carlo

    configs: dict[str, dict[str, Any]] = {}
    if args.db:
        configs.update(paper_configs(args.db, allow_missing=args.allow_missing))
    configs.update(_parse_sets(args.set))
    if args.nominal or not configs:
        for flt in FILTERS:
            configs.setdefault(config_name(flt, None), {"filter": flt, "params": [0.0] * 5})
    n_seeds = settings.pick("scenario", "n_seeds", args.n_seeds, 120)
    seed_base = settings.pick("scenario", "seed_base", args.seed_base, 1000)
    trajectories = settings.pick("scenario", "trajectories", args.trajectories, list(_TRAJECTORIES))
    outages = _outages_arg(args, settings, "mc_outages", MC_OUTAGES)
    with _Exec(args) as ex:
        t0 = time.perf_counter()
        df = monte_carlo(configs, trajectories=trajectories, n_seeds=n_seeds, outages=outages, seed_base=seed_base,
                         executor=ex.executor, threads=ex.threads, progress=_progress(args), config=settings.config)
        wall = time.perf_counter() - t0
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(out, index=False)
    summ = summarize_monte_carlo(df)
    summ.to_csv(out.with_name(out.stem + "_summary.csv"), index=False)
    written = [str(out), str(out.with_name(out.stem + "_summary.csv"))]
    if args.figure:
        from .plots import plot_monte_carlo, profile_label, save_figure

        fig = plot_monte_carlo(df, profile=profile_label(settings.config))
        written += save_figure(fig, args.figure, tuple(args.formats))
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(summ.to_string(index=False))
    print(f"{len(df)} runs in {wall:.1f} s; wrote {', '.join(written)}")
    return 0


def cmd_ablation(args: argparse.Namespace, settings: Settings) -> int:
    from .ablation import ablation, ablation_markdown

    if args.config is not None or args.profile is not None:
        raise CliError("ablation compares the built-in profiles; --config and --profile do not apply")
    out = Path(args.out)
    with _Exec(args) as ex:
        t0 = time.perf_counter()
        df = ablation(args.seeds, threads=ex.threads, executor=ex.executor, progress=_progress(args))
        wall = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    df.to_csv(out / "ablation.csv", index=False)
    md = ablation_markdown(df)
    (out / "ablation.md").write_text(md)
    print(md)
    print(f"{int(df['n_runs'].sum())} runs in {wall:.1f} s; wrote {out / 'ablation.csv'}, {out / 'ablation.md'}")
    return 0


def cmd_outage(args: argparse.Namespace, settings: Settings) -> int:
    from .outage import OUTAGE_DURATIONS, OUTAGE_START_S, outage_markdown, outage_study

    if args.executor != "inprocess":
        raise CliError("--executor dask does nothing here: the outage study runs its simulations in threads of "
                       "this process (--workers sets how many)")
    study = outage_study(args.seeds, durations=args.durations or OUTAGE_DURATIONS,
                         start_s=OUTAGE_START_S if args.start is None else args.start,
                         trajectories=settings.pick("scenario", "trajectories", args.trajectories, list(_TRAJECTORIES)),
                         config=settings.config, threads=args.workers, progress=_progress(args))
    written = study.save(args.out, formats=tuple(args.formats))
    print(outage_markdown(study))
    print(f"{len(study.runs)} runs in {study.settings['wall_s']:.1f} s; wrote {', '.join(written)}")
    return 0


# --------------------------------------------------------------------------------------------
# report and compare


def cmd_report(args: argparse.Namespace, settings: Settings) -> int:
    from ._api import DEFAULT_OUTAGES
    from .report import build_report

    if args.db is None and args.montecarlo is None and args.no_simulate:
        raise CliError("report: nothing to do (give --db and/or --montecarlo, or drop --no-simulate)")
    if args.db is not None and not Path(args.db).is_file():
        raise FileNotFoundError(f"study database not found: {args.db}")
    with _Exec(args) as ex:
        written = build_report(args.out, db=args.db, montecarlo_csv=args.montecarlo,
                               simulate_figures=not args.no_simulate, formats=tuple(args.formats),
                               config=settings.config, outages=_outages_arg(args, settings, "outages", DEFAULT_OUTAGES),
                               trajectories=settings.pick("scenario", "trajectories", None, list(_TRAJECTORIES)),
                               threads=ex.threads, executor=ex.executor, progress=_progress(args),
                               allan_duration_s=args.allan_duration)
    for w in written:
        print(w)
    return 0


def cmd_compare(args: argparse.Namespace, settings: Settings) -> int:
    from .pipeline import run_compare

    given = args.no_outages or args.outage or "outages" in settings.scenario
    with _Exec(args) as ex:
        result = run_compare(
            args.out, args.scale, filters=args.filters, runs=settings.pick("tuning", "runs", args.runs, None),
            budget=settings.pick("tuning", "budget", args.budget, None),
            n_seeds=settings.pick("scenario", "n_seeds", args.n_seeds, None),
            seed=settings.pick("tuning", "seed", args.seed, 0), config=settings.config,
            trajectories=settings.scenario.get("trajectories"),
            outages=_outages_arg(args, settings, "outages", ()) if given else None,
            mc_outages=settings.scenario.get("mc_outages"),
            seed_base=settings.scenario.get("seed_base", 1000),
            batch_size=settings.pick("tuning", "batch_size", None, 1), montecarlo=not args.no_montecarlo,
            executor=ex.executor, threads=ex.threads, progress=_progress(args),
            simulate_figures=not args.no_simulate, formats=tuple(args.formats),
            parallel_studies=args.parallel_studies)
    summary = result.summary()
    _print_json({k: summary[k] for k in ("scale", "filters", "main_runs", "main_budget", "other_runs", "other_budget", "mc_seeds",
                                          "profile", "db", "montecarlo_csv", "timings_s", "montecarlo")})
    return 0


# --------------------------------------------------------------------------------------------
# parser


def _int_at_least(lo: int):
    """argparse type: an integer >= ``lo``."""

    def parse(s: str) -> int:
        try:
            v = int(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {s!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"must be >= {lo}, got {v}")
        return v

    return parse


_positive_int = _int_at_least(1)
_nonneg_int = _int_at_least(0)
_FILTER_HELP = ", ".join(FILTERS)


def _filter_list(s: str) -> list[str]:
    """argparse type: comma-separated filter names (``sins,mains``), each one of FILTERS."""
    names = [n.strip() for n in s.split(",")]
    for n in names:
        if n not in FILTERS:
            raise argparse.ArgumentTypeError(f"{n!r} is not a filter; choose from {', '.join(FILTERS)}")
    return list(dict.fromkeys(names))


def _param(s: str) -> float:
    """A number; the core checks the range (|a| <= 10) and names the entry."""
    try:
        return float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {s!r}") from None


class _HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Appends ``(default: X)`` to an option's help unless the default is None/False or the help
    already names it (then the default comes from a file, a scale or the library, as the help says)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        d = action.default
        if "default" in text or d is None or d is False or d is argparse.SUPPRESS or action.required:
            return text
        shown = " ".join(map(str, d)) if isinstance(d, (list, tuple)) else str(d)
        return f"{text} (default: {shown.replace('%', '%%')})"


def _common_parser() -> argparse.ArgumentParser:
    """The options every subcommand takes."""
    common = argparse.ArgumentParser(add_help=False)
    g = common.add_argument_group("common options")
    g.add_argument("--config", metavar="FILE.toml",
                   help="parameter overrides and [scenario]/[tuning] tables, see `nanoauv config --dump` "
                        "(default: none, every value from the profile)")
    g.add_argument("--profile", choices=tuple(_core.profile_names()), default=None,
                   help="defaults the overrides apply to: the paper's system or ours "
                        "(default: the file's top-level `profile` key, else paper)")
    g.add_argument("--workers", type=_positive_int, metavar="N",
                   help="threads (in-process) or local Dask workers (default: all cores; 2 Dask workers)")
    g.add_argument("--executor", choices=("inprocess", "dask"), default="inprocess",
                   help="where the simulations run")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="Dask scheduler address, with --executor dask (default: a local cluster)")
    g.add_argument("--no-progress", action="store_true", help="no progress bars (default: shown)")
    return common


def _scenario_opts(p: argparse.ArgumentParser, outages: str = "120 s + 30 s") -> None:
    p.add_argument("--trajectories", nargs="+", choices=_TRAJECTORIES, metavar="NAME",
                   help="missions: spiral, zigzag and/or lawnmower (default: [scenario] trajectories, else all three)")
    p.add_argument("--outage", nargs=2, type=float, action="append", metavar=("START_S", "DURATION_S"),
                   help=f"USBL outage window, s (repeatable; default: [scenario] outages, else {outages})")
    p.add_argument("--no-outages", action="store_true", help="no USBL outages")


def build_parser() -> argparse.ArgumentParser:
    from .cli_replay import add_tune_log_options

    common = _common_parser()
    formats: dict[str, Any] = dict(nargs="+", choices=("png", "pdf", "svg"), default=["png", "pdf"],
                                   help="figure formats")
    parser = argparse.ArgumentParser(prog="nanoauv", description=__doc__.split("\n")[0],
                                     formatter_class=_HelpFormatter)
    parser.add_argument("--version", action=VersionAction,
                        help="print the package, core and profile versions and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    def add(name: str, text: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, parents=[common], help=text, description=text, formatter_class=_HelpFormatter)

    p = add("simulate", "simulate one mission, print the summary as JSON")
    p.add_argument("trajectory", nargs="?", default="lawnmower", choices=_TRAJECTORIES + ("static",),
                   help="built-in mission, or static (hold position; needs --duration)")
    p.add_argument("--navigation", choices=NAVIGATIONS, default="truth",
                   help=f"navigation: the true state (truth) or a filter's estimate ({_FILTER_HELP})")
    p.add_argument("--loop", choices=("closed", "open"), default="closed",
                   help="closed: GNC steers on the estimate; open: on the truth, the filter only watches")
    p.add_argument("--seed", type=_nonneg_int, default=0, help="run seed (noise, current, mismatch)")
    p.add_argument("--params", nargs=5, type=_param, metavar="A",
                   help="tuning vector a1..a5, log10 covariance multipliers, |a| <= 10 (default: nominal, 0 0 0 0 0)")
    p.add_argument("--duration", type=float, metavar="S",
                   help="simulated time, s (default: until the goal is reached or the timeout; required for static)")
    p.add_argument("--outage", nargs=2, type=float, action="append", metavar=("START_S", "DURATION_S"),
                   help="USBL outage window, s (repeatable; default: [scenario] outages, else 120 s + 30 s)")
    p.add_argument("--no-outages", action="store_true", help="no USBL outages")
    p.add_argument("--no-noise", action="store_true", help="ideal sensors: no noise, bias or quantisation")
    p.add_argument("--no-current", action="store_true", help="no water current")
    p.add_argument("--no-mismatch", action="store_true", help="truth model = the filter's nominal model")
    p.add_argument("--out", metavar="DIR", help="write every table (CSV or parquet), summary.json and, with a filter, consistency.csv (the NIS/NEES chi-square tests) here (default: print the summary only)")
    p.add_argument("--format", choices=("csv", "parquet"), default="csv", help="table file format for --out")
    p.add_argument("--log-every", type=_positive_int, default=1, metavar="N",
                   help="write every N-th row of each table to --out (default 1: every row)")
    p.add_argument("--plot", action="store_true", help="also write trajectory / estimation-error PNGs to --out")
    p.add_argument("--rosbag", metavar="DIR", help="also write the run as a ROS 2 bag (sqlite3) in the new directory "
                   "DIR: IMU, magnetometer, pressure, USBL, wrench and ground-truth odometry (default: no bag)")
    p.set_defaults(func=cmd_simulate)

    p = add("evaluate", "evaluate tuning vectors (objective J, g, per-run metrics)")
    p.add_argument("--filter", choices=FILTERS, required=True, help=f"filter to evaluate: {_FILTER_HELP} (required)")
    p.add_argument("--loop", choices=("open", "closed"), required=True,
                   help="objective: open = estimation error, closed = tracking error (required)")
    p.add_argument("--params", nargs=5, type=_param, action="append", metavar="A",
                   help="tuning vector a1..a5, |a| <= 10 (repeatable; default: nominal, 0 0 0 0 0)")
    p.add_argument("--seeds", nargs="+", type=_nonneg_int, metavar="S", help="run seeds (default: 0)")
    p.add_argument("--out", metavar="CSV", help="write the per-run table (default: print only)")
    _scenario_opts(p)
    p.set_defaults(func=cmd_evaluate)

    p = add("tune", "tune a filter's noise parameters (writes a study database)")
    p.add_argument("--filter", choices=FILTERS, required=True, help=f"filter to tune: {_FILTER_HELP} (required)")
    p.add_argument("--loop", choices=("open", "closed"), required=True,
                   help="objective: open = estimation error, closed = tracking error (required)")
    p.add_argument("--optimizer", choices=_OPTIMIZERS, help="optimiser (default: [tuning] optimizer, else bo)")
    p.add_argument("--budget", type=_positive_int, help="evaluations the study should hold (default: [tuning] budget, else 225); more than a stored "
                        "study holds extends it, no more finds it done")
    p.add_argument("--seed", type=_nonneg_int, help="optimiser seed (default: [tuning] seed, else 0)")
    p.add_argument("--batch-size", type=_positive_int,
                   help="points proposed and evaluated together (default: [tuning] batch_size, else 1)")
    p.add_argument("--db", default="study.db", metavar="FILE", help="SQLite study database")
    p.add_argument("--study-name", help="study name (default: {filter}-{loop}-{optimizer}-{seed}, e.g. sins-open-bo-0)")
    _scenario_opts(p)
    add_tune_log_options(p)
    p.set_defaults(func=cmd_tune)

    from .pipeline import SCALES

    p = add("compare", "the paper's study: BO/PSO tuning, Monte Carlo, report")
    p.add_argument("--out", default="compare", metavar="DIR", help="output directory")
    p.add_argument("--scale", choices=tuple(SCALES), default="default",
                   help="study size (nanoauv.pipeline.SCALES, as examples/compare_bo_pso.py)")
    p.add_argument("--runs", type=_positive_int, help="optimisation runs per case (default: the scale's)")
    p.add_argument("--budget", type=_positive_int, help="evaluations per optimisation run (default: the scale's)")
    p.add_argument("--n-seeds", type=_positive_int, help="Monte Carlo seeds per trajectory (default: the scale's)")
    p.add_argument("--filters", type=_filter_list, metavar=",".join(FILTERS),
                   help=f"the filters to tune, tabulate and validate, comma-separated, of {_FILTER_HELP} (default: "
                        "all; without sins the BO-vs-PSO comparison of SINS open loop is skipped)")
    p.add_argument("--no-montecarlo", action="store_true", help="skip the Monte Carlo validation")
    p.add_argument("--parallel-studies", type=_positive_int, metavar="N",
                   help="studies tuned at once, each simulating on its share of --workers; 1: one after another "
                        f"(default: the number of cores, {os.cpu_count()} here; same results either way)")
    p.add_argument("--seed", type=_nonneg_int, help="seed of the first run (default: [tuning] seed, else 0)")
    p.add_argument("--outage", nargs=2, type=float, action="append", metavar=("START_S", "DURATION_S"),
                   help="optimisation USBL outage, s (repeatable; default: [scenario] outages, else 120 s + 30 s)")
    p.add_argument("--no-outages", action="store_true", help="no USBL outages in the optimisation")
    p.add_argument("--no-simulate", action="store_true", help="skip the figures needing extra simulations")
    p.add_argument("--formats", **formats)
    p.set_defaults(func=cmd_compare)

    p = add("montecarlo", "closed-loop Monte Carlo of filter configurations")
    p.add_argument("--db", metavar="FILE", help="take nominal, OL- and CL-tuned configurations from a study database (default: none)")
    p.add_argument("--set", nargs=7, action="append", metavar=("NAME", "FILTER", "A1", "A2", "A3", "A4", "A5"),
                   help=f"an extra configuration: name, {'|'.join(FILTERS)} and a1..a5 (repeatable; default: none)")
    p.add_argument("--nominal", action="store_true",
                   help=f"include every nominal filter ({', '.join(FILTERS)}; default: only without --db and --set)")
    p.add_argument("--allow-missing", action="store_true",
                   help="run a tuned configuration the database lacks with the nominal vector, labelled "
                        "'... nominal (no study)' (default: exit 2 naming the missing study)")
    p.add_argument("--n-seeds", type=_positive_int, help="seeds per trajectory (default: [scenario] n_seeds, else 120)")
    p.add_argument("--seed-base", type=_nonneg_int, help="first seed (default: [scenario] seed_base, else 1000)")
    p.add_argument("--out", default="montecarlo.csv", metavar="CSV", help="per-run table (and CSV_summary.csv)")
    p.add_argument("--figure", metavar="PATH", help="write the box plot to PATH.<format> (default: no figure)")
    p.add_argument("--formats", **formats)
    _scenario_opts(p, "60 s + 10 s and 180 s + 30 s")
    p.set_defaults(func=cmd_montecarlo)

    p = add("ablation", "the paper profile with each departure switched on alone, nominal filters")
    p.add_argument("--seeds", type=_positive_int, default=10, metavar="N", help="seeds 0..N-1 per trajectory")
    p.add_argument("--out", default="ablation", metavar="DIR", help="writes DIR/ablation.csv and DIR/ablation.md")
    p.set_defaults(func=cmd_ablation)

    p = add("outage", "open-loop USBL-outage study: horizontal position error of each filter around one outage")
    p.add_argument("--seeds", type=_positive_int, default=50, metavar="N",
                   help="seeds 1000..1000+N-1, the trajectories round-robin over them")
    p.add_argument("--durations", nargs="+", type=float, metavar="S", help="outage lengths, s (default: 30 60 120)")
    p.add_argument("--start", type=float, metavar="S", help="when the outage starts, s (default: 100)")
    p.add_argument("--trajectories", nargs="+", choices=_TRAJECTORIES, metavar="NAME",
                   help="missions: spiral, zigzag and/or lawnmower (default: [scenario] trajectories, else all three)")
    p.add_argument("--out", default="outage", metavar="DIR",
                   help="writes errors.csv, end.csv, ratios.csv, runs.csv, outage.md and the figure outage.<format>")
    p.add_argument("--formats", **formats)
    p.set_defaults(func=cmd_outage)

    p = add("report", "tables and figures from a study database / Monte Carlo CSV")
    p.add_argument("--db", metavar="FILE", help="study database (default: none, no tuning tables)")
    p.add_argument("--montecarlo", metavar="CSV", help="Monte Carlo per-run table (default: none, no box plot)")
    p.add_argument("--out", default="report", metavar="DIR", help="output directory")
    p.add_argument("--formats", **formats)
    p.add_argument("--no-simulate", action="store_true", help="no figures or nominal J needing extra simulations")
    p.add_argument("--allan-duration", type=float, default=600.0, metavar="S",
                   help="length of the static run for the Allan deviation, s")
    p.add_argument("--outage", nargs=2, type=float, action="append", metavar=("START_S", "DURATION_S"),
                   help="USBL outage of the nominal-J runs, s (repeatable; default: [scenario] outages, else "
                        "120 s + 30 s)")
    p.add_argument("--no-outages", action="store_true", help="no USBL outages")
    p.set_defaults(func=cmd_report)

    p = add("config", "check a config file or print every default as TOML")
    p.add_argument("--dump", action="store_true",
                   help="print the complete configuration as TOML, every key with unit, meaning and valid values")
    p.set_defaults(func=cmd_config)

    _add_topic_parsers(sub, add)
    return parser


def _add_topic_parsers(sub: Any, add: Any) -> None:
    """The subcommands that live in their own modules (``cli_<topic>.py``)."""
    from .cli_identify import add_identify_parser
    from .cli_pareto import add_pareto_parser
    from .cli_replay import add_replay_parser
    from .cli_studies import add_studies_parser

    add_studies_parser(sub)
    add_replay_parser(add, filters=FILTERS, filter_help=_FILTER_HELP, param=_param)
    add_identify_parser(sub, _HelpFormatter)
    add_pareto_parser(add, filters=FILTERS, filter_help=_FILTER_HELP, scenario_opts=_scenario_opts,
                      positive_int=_positive_int, nonneg_int=_nonneg_int)


def main(argv: Sequence[str] | None = None) -> int:
    """The ``nanoauv`` command: 0 on success, 2 for a user error (one line on stderr, never a
    traceback), 1 for a missing optional dependency, 130 on Ctrl-C, :data:`EXIT_BROKEN_PIPE` (141)
    when the reader of stdout closed the pipe (quietly)."""
    try:
        code = _main(argv)
        sys.stdout.flush()  # a closed pipe fails here, not in the interpreter's exit
        return code
    except BrokenPipeError:
        quiet_stdout()
        return EXIT_BROKEN_PIPE


def _main(argv: Sequence[str] | None) -> int:
    parser = one_line_errors(build_parser())
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse: --help / --version (0) or a usage error (2)
        return int(e.code) if isinstance(e.code, int) else 2
    from .executors import SchedulerError  # numpy: after the parser, so --help does not load it
    try:
        check_args(args, parsers(parser)[args.command])
        settings = load_settings(args.config, args.profile)
        return int(args.func(args, settings) or 0)
    except BrokenPipeError:
        raise
    except SchedulerError as e:
        fail(args.command, f"--scheduler {message(e)}")
        return 2
    except (OSError, ValueError) as e:  # includes nanoauv.ConfigError and nanoauv.StorageError
        fail(args.command, message(e))
        return 2
    except ImportError as e:
        fail(args.command, message(e))
        return 1
    except KeyboardInterrupt:
        print("nanoauv: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
