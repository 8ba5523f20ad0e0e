"""The ``nanoauv`` command line: simulate, evaluate, tune, compare, montecarlo, ablation, report, config.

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
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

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

__all__ = ["main", "build_parser", "load_settings", "Settings", "CliError"]

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

_TRAJECTORIES = tuple(_core.trajectory_names())
_OPTIMIZERS = ("bo", "pso", "random")



# --------------------------------------------------------------------------------------------
# settings file


def _err(path: str, msg: str) -> CliError:
    return CliError(f"invalid config at `{path}`: {msg}")


def _int(path: str, v: Any, lo: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise _err(path, f"expected an integer, got {type(v).__name__} {v!r}")
    if v < lo:
        raise _err(path, f"must be >= {lo}, got {v}")
    return v


def _outage_list(path: str, v: Any) -> list[tuple[float, float]]:
    if not isinstance(v, list):
        raise _err(path, f"expected an array of [start_s, duration_s] pairs, got {type(v).__name__}")
    out = []
    for i, o in enumerate(v):
        where = f"{path}[{i}]"
        if (not isinstance(o, list) or len(o) != 2
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in o)):
            raise _err(where, f"expected a [start_s, duration_s] pair of numbers, got {o!r}")
        out.append((float(o[0]), float(o[1])))
    _core.check_outages(out, path)  # the core's rules; the error names `path[i]`
    return out


def _trajectory_list(path: str, v: Any) -> list[str]:
    if not isinstance(v, list) or not v:
        raise _err(path, "expected a non-empty array of trajectory names")
    for i, t in enumerate(v):
        if t not in _TRAJECTORIES:
            raise _err(f"{path}[{i}]", f"unknown trajectory {t!r}; allowed: {', '.join(_TRAJECTORIES)}")
    return list(v)


def _choice(path: str, v: Any, allowed: Sequence[str]) -> str:
    if v not in allowed:
        raise _err(path, f"expected one of {', '.join(map(repr, allowed))}, got {v!r}")
    return v


_SCENARIO_SCHEMA = {
    "trajectories": _trajectory_list,
    "outages": _outage_list,
    "mc_outages": _outage_list,
    "n_seeds": lambda p, v: _int(p, v, 1),
    "seed_base": lambda p, v: _int(p, v, 0),
}
_TUNING_SCHEMA = {
    "optimizer": lambda p, v: _choice(p, v, _OPTIMIZERS),
    "budget": lambda p, v: _int(p, v, 1),
    "seed": lambda p, v: _int(p, v, 0),
    "batch_size": lambda p, v: _int(p, v, 1),
    "runs": lambda p, v: _int(p, v, 1),
}


def _check_table(name: str, table: Any, schema: Mapping[str, Any]) -> dict[str, Any]:
    if not isinstance(table, Mapping):
        raise _err(name, f"expected a table, got {type(table).__name__}")
    out = {}
    for k, v in table.items():
        if k not in schema:
            raise _err(f"{name}.{k}", f"unknown key; allowed here: {', '.join(sorted(schema))}")
        out[k] = schema[k](f"{name}.{k}", v)
    return out


class Settings:
    """The simulation :class:`nanoauv.Config` plus the CLI-level ``[scenario]`` and ``[tuning]`` tables."""

    def __init__(self, config: Any = None, scenario: dict[str, Any] | None = None,
                 tuning: dict[str, Any] | None = None, path: str | None = None) -> None:
        self.config = config
        self.scenario = scenario or {}
        self.tuning = tuning or {}
        self.path = path

    def pick(self, table: str, key: str, cli_value: Any, default: Any) -> Any:
        """CLI flag, else the file's value, else the default."""
        if cli_value is not None:
            return cli_value
        return getattr(self, table).get(key, default)


def load_settings(path: str | None, profile: str | None = None) -> Settings:
    """Read and validate a settings file (None = every default) over a profile's defaults.

    The profile is ``profile`` (the ``--profile`` flag) if given, else the file's top-level
    ``profile = "..."`` key, else ``"paper"``.
    """
    from .config import Config

    if path is None:
        return Settings(Config.profile(profile)) if profile is not None else Settings()
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"config file not found: {path}")
    if p.is_dir():
        raise CliError(f"config file {path} is a directory")
    try:
        with open(p, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as e:
        raise CliError(f"malformed TOML in {path}: {e}") from None
    except UnicodeDecodeError as e:
        raise CliError(f"malformed TOML in {path}: not UTF-8 ({e})") from None
    scenario = _check_table("scenario", data.pop("scenario", {}), _SCENARIO_SCHEMA)
    tuning = _check_table("tuning", data.pop("tuning", {}), _TUNING_SCHEMA)
    file_profile = data.pop("profile", None)
    if file_profile is not None and not isinstance(file_profile, str):
        raise _err("profile", f"expected a profile name, got {file_profile!r}")
    return Settings(Config(data, profile=profile or file_profile or "paper"), scenario, tuning, str(path))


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
        sys.stdout.write(cfg.to_toml())
        if not cfg.to_toml().endswith("\n"):
            sys.stdout.write("\n")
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
    t0 = time.perf_counter()
    run = simulate(args.trajectory, navigation=args.navigation, loop=args.loop, seed=args.seed, outages=outages,
                   noise=not args.no_noise, current=not args.no_current, mismatch=not args.no_mismatch,
                   duration_s=args.duration, config=settings.config, params=args.params)
    wall = time.perf_counter() - t0
    written: list[str] = []
    if args.out:
        written = run.save(args.out, format=args.format, every=args.log_every)
        if args.plot:
            from .plots import plot_estimation_error, plot_trajectories

            out = Path(args.out)
            if args.trajectory != "static":
                written += plot_trajectories([run], out / "trajectory", formats=("png",))
                if args.navigation != "truth":
                    written += plot_estimation_error(run, out / "estimation_error", formats=("png",))
    _print_json({"summary": run.summary, "settings": run.settings, "wall_time_s": round(wall, 3),
                 "written": written})
    return 0


def cmd_evaluate(args: argparse.Namespace, settings: Settings) -> int:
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
    kw = _study_kwargs(args, settings)
    with _Exec(args) as ex:
        t0 = time.perf_counter()
        study = _run_study(optimizer=optimizer, filter=args.filter, loop=args.loop, budget=budget, seed=seed,
                           trajectories=kw["trajectories"], outages=kw["outages"], db=args.db,
                           batch_size=batch_size, progress=_progress(args), executor=ex.executor,
                           config=settings.config, study_name=args.study_name, threads=ex.threads)
        wall = time.perf_counter() - t0
    hist = getattr(study, "history", None)
    _print_json({"filter": args.filter, "loop": args.loop, "optimizer": optimizer, "budget": budget, "seed": seed,
                 "db": args.db, "evaluations": None if hist is None else len(hist), "best": _best_dict(study),
                 "wall_time_s": round(wall, 1)})
    return 0


def _parse_sets(sets: Sequence[Sequence[str]] | None) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for item in sets or ():
        name, flt, *vals = item
        if flt not in ("sins", "hmm"):
            raise CliError(f"--set {name}: filter must be 'sins' or 'hmm', got {flt!r}")
        try:
            a = [float(v) for v in vals]
        except ValueError:
            raise CliError(f"--set {name}: the five parameters must be numbers, got {vals!r}") from None
        out[name] = {"filter": flt, "params": a}
    return out


def cmd_montecarlo(args: argparse.Namespace, settings: Settings) -> int:
    from .montecarlo import MC_OUTAGES, config_name, monte_carlo, paper_configs, summarize_monte_carlo

    configs: dict[str, dict[str, Any]] = {}
    if args.db:
        configs.update(paper_configs(args.db, allow_missing=args.allow_missing))
    configs.update(_parse_sets(args.set))
    if args.nominal or not configs:
        for flt in ("sins", "hmm"):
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
        from .plots import plot_monte_carlo

        written += plot_monte_carlo(df, args.figure, formats=tuple(args.formats))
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
            args.out, args.scale, runs=settings.pick("tuning", "runs", args.runs, None),
            budget=settings.pick("tuning", "budget", args.budget, None),
            n_seeds=settings.pick("scenario", "n_seeds", args.n_seeds, None),
            seed=settings.pick("tuning", "seed", args.seed, 0), config=settings.config,
            trajectories=settings.scenario.get("trajectories"),
            outages=_outages_arg(args, settings, "outages", ()) if given else None,
            mc_outages=settings.scenario.get("mc_outages"),
            seed_base=settings.scenario.get("seed_base", 1000),
            batch_size=settings.pick("tuning", "batch_size", None, 1), montecarlo=not args.no_montecarlo,
            executor=ex.executor, threads=ex.threads, progress=_progress(args),
            simulate_figures=not args.no_simulate, formats=tuple(args.formats))
    summary = result.summary()
    _print_json({k: summary[k] for k in ("scale", "main_runs", "main_budget", "other_runs", "other_budget", "mc_seeds",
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


def _param(s: str) -> float:
    """A number; the core checks the range (|a| <= 10) and names the entry."""
    try:
        return float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {s!r}") from None


def build_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    g = common.add_argument_group("common options")
    g.add_argument("--config", metavar="FILE.toml", help="parameter overrides (see `nanoauv config --dump`)")
    g.add_argument("--profile", choices=tuple(_core.profile_names()), default=None,
                   help="defaults the overrides apply to: the paper's system (default) or ours")
    g.add_argument("--workers", type=_positive_int, metavar="N",
                   help="threads (in-process) or local Dask workers")
    g.add_argument("--executor", choices=("inprocess", "dask"), default="inprocess")
    g.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address (default: a local cluster)")
    g.add_argument("--no-progress", action="store_true", help="no progress bars")

    def scenario_opts(p, outage_help="USBL outage window (repeatable)"):
        p.add_argument("--trajectories", nargs="+", choices=_TRAJECTORIES, metavar="NAME",
                       help="spiral, zigzag and/or lawnmower")
        p.add_argument("--outage", nargs=2, type=float, action="append", metavar=("START_S", "DURATION_S"),
                       help=outage_help)
        p.add_argument("--no-outages", action="store_true", help="no USBL outages")

    formats: dict[str, Any] = dict(nargs="+", choices=("png", "pdf", "svg"), default=["png", "pdf"],
                                   help="figure formats")

    parser = argparse.ArgumentParser(prog="nanoauv", description=__doc__.split("\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action=VersionAction,
                        help="print the package, core and profile versions and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser("simulate", parents=[common], help="simulate one mission, print the summary as JSON")
    p.add_argument("trajectory", nargs="?", default="lawnmower", choices=_TRAJECTORIES + ("static",))
    p.add_argument("--navigation", choices=("truth", "sins", "hmm"), default="truth")
    p.add_argument("--loop", choices=("closed", "open"), default="closed")
    p.add_argument("--seed", type=_nonneg_int, default=0)
    p.add_argument("--params", nargs=5, type=_param, metavar="A", help="tuning vector a1..a5 (default nominal)")
    p.add_argument("--duration", type=float, metavar="S", help="simulated time (required for static)")
    p.add_argument("--outage", nargs=2, type=float, action="append", metavar=("START_S", "DURATION_S"))
    p.add_argument("--no-outages", action="store_true")
    p.add_argument("--no-noise", action="store_true")
    p.add_argument("--no-current", action="store_true")
    p.add_argument("--no-mismatch", action="store_true")
    p.add_argument("--out", metavar="DIR", help="write every table (CSV or parquet) and summary.json here")
    p.add_argument("--format", choices=("csv", "parquet"), default="csv")
    p.add_argument("--log-every", type=_positive_int, default=1, metavar="N",
                   help="write every N-th row of each table to --out (default 1: every row)")
    p.add_argument("--plot", action="store_true", help="also write trajectory / estimation-error PNGs to --out")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("evaluate", parents=[common], help="evaluate tuning vectors (objective J, g, per-run metrics)")
    p.add_argument("--filter", choices=("sins", "hmm"), required=True)
    p.add_argument("--loop", choices=("open", "closed"), required=True)
    p.add_argument("--params", nargs=5, type=_param, action="append", metavar="A",
                   help="tuning vector a1..a5 (repeatable; default nominal)")
    p.add_argument("--seeds", nargs="+", type=_nonneg_int, metavar="S", help="run seeds (default 0)")
    p.add_argument("--out", metavar="CSV", help="write the per-run table")
    scenario_opts(p)
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("tune", parents=[common], help="tune a filter's noise parameters (writes a study database)")
    p.add_argument("--filter", choices=("sins", "hmm"), required=True)
    p.add_argument("--loop", choices=("open", "closed"), required=True)
    p.add_argument("--optimizer", choices=_OPTIMIZERS)
    p.add_argument("--budget", type=_positive_int, help="evaluations (default 225)")
    p.add_argument("--seed", type=_nonneg_int, help="optimiser seed (default 0)")
    p.add_argument("--batch-size", type=_positive_int)
    p.add_argument("--db", default="study.db", metavar="FILE", help="SQLite study database")
    p.add_argument("--study-name")
    scenario_opts(p)
    p.set_defaults(func=cmd_tune)

    from .pipeline import SCALES

    p = sub.add_parser("compare", parents=[common], help="the paper's study: BO/PSO tuning, Monte Carlo, report")
    p.add_argument("--out", default="compare", metavar="DIR")
    p.add_argument("--scale", choices=tuple(SCALES), default="default",
                   help="study size (nanoauv.pipeline.SCALES, as examples/compare_bo_pso.py)")
    p.add_argument("--runs", type=_positive_int, help="optimisation runs per case (overrides the scale's)")
    p.add_argument("--budget", type=_positive_int, help="evaluations per optimisation run (overrides the scale's)")
    p.add_argument("--n-seeds", type=_positive_int, help="Monte Carlo seeds per trajectory")
    p.add_argument("--no-montecarlo", action="store_true", help="skip the Monte Carlo validation")
    p.add_argument("--seed", type=_nonneg_int)
    p.add_argument("--outage", nargs=2, type=float, action="append", metavar=("START_S", "DURATION_S"),
                   help="optimisation USBL outage (repeatable)")
    p.add_argument("--no-outages", action="store_true")
    p.add_argument("--no-simulate", action="store_true", help="skip the figures needing extra simulations")
    p.add_argument("--formats", **formats)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("montecarlo", parents=[common], help="closed-loop Monte Carlo of filter configurations")
    p.add_argument("--db", metavar="FILE", help="take nominal, OL- and CL-tuned configurations from a study database")
    p.add_argument("--set", nargs=7, action="append", metavar=("NAME", "FILTER", "A1", "A2", "A3", "A4", "A5"),
                   help="an extra configuration (repeatable)")
    p.add_argument("--nominal", action="store_true", help="include both nominal filters")
    p.add_argument("--allow-missing", action="store_true",
                   help="run a tuned configuration the database lacks with the nominal vector, labelled "
                        "'... nominal (no study)' (default: exit 2 naming the missing study)")
    p.add_argument("--n-seeds", type=_positive_int, help="seeds per trajectory (default 120)")
    p.add_argument("--seed-base", type=_nonneg_int, help="first seed (default 1000)")
    p.add_argument("--out", default="montecarlo.csv", metavar="CSV")
    p.add_argument("--figure", metavar="PATH", help="write the box plot")
    p.add_argument("--formats", **formats)
    scenario_opts(p, "USBL outage window (repeatable; default 60 s + 10 s and 180 s + 30 s)")
    p.set_defaults(func=cmd_montecarlo)

    p = sub.add_parser("ablation", parents=[common],
                       help="the paper profile with each departure switched on alone, nominal filters")
    p.add_argument("--seeds", type=_positive_int, default=10, help="seeds 0..N-1 (default 10)")
    p.add_argument("--out", default="ablation", metavar="DIR", help="writes DIR/ablation.csv and DIR/ablation.md")
    p.set_defaults(func=cmd_ablation)

    p = sub.add_parser("report", parents=[common], help="tables and figures from a study database / Monte Carlo CSV")
    p.add_argument("--db", metavar="FILE")
    p.add_argument("--montecarlo", metavar="CSV")
    p.add_argument("--out", default="report", metavar="DIR")
    p.add_argument("--formats", **formats)
    p.add_argument("--no-simulate", action="store_true", help="no figures or nominal J needing extra simulations")
    p.add_argument("--allan-duration", type=float, default=600.0, metavar="S", help="static run length")
    p.add_argument("--outage", nargs=2, type=float, action="append", metavar=("START_S", "DURATION_S"))
    p.add_argument("--no-outages", action="store_true")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("config", parents=[common], help="check a config file or print every default as TOML")
    p.add_argument("--dump", action="store_true", help="print the complete configuration as TOML")
    p.set_defaults(func=cmd_config)
    return parser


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
    from .executors import SchedulerError

    parser = one_line_errors(build_parser())
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse: --help / --version (0) or a usage error (2)
        return int(e.code) if isinstance(e.code, int) else 2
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
