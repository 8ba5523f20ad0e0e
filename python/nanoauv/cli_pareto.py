"""``nanoauv pareto --filter F --budget N --db FILE --out DIR``: the multi-objective subcommand of
:mod:`nanoauv.cli`. It only parses and calls :func:`nanoauv.pareto`::

    nanoauv pareto --filter sins --budget 100 --db pareto.db --out pareto-sins      # front.csv, pareto.png
    nanoauv pareto --filter hmm --optimizer nsga2 --db pareto.db --out pareto-hmm-nsga2
    nanoauv pareto --filter sins --objectives open:rms_velocity_error_m_s closed:rms_tracking_error_m --db p.db --out v
"""

from __future__ import annotations

import argparse
import time
from typing import Any

__all__ = ["add_pareto_parser", "cmd_pareto"]


def add_pareto_parser(add: Any, *, filters: Any, filter_help: str, scenario_opts: Any, positive_int: Any,
                      nonneg_int: Any) -> None:
    """Add the ``pareto`` subcommand (``add(name, help)`` makes a subparser with the common options)."""
    from .names import DEFAULT_OBJECTIVES
    from .tuning import MULTI_OPTIMIZERS

    p = add("pareto", "multi-objective tuning: the Pareto front of open-loop estimation error against closed-loop "
                      "tracking error (writes a study database, DIR/front.csv and the Pareto figure)")
    p.add_argument("--filter", choices=filters, required=True, help=f"filter to tune: {filter_help} (required)")
    p.add_argument("--budget", type=positive_int, default=100,
                   help="evaluations (each in both loops) the study should hold; more than a stored study holds "
                        "extends it (default: %(default)s)")
    p.add_argument("--db", required=True, metavar="FILE", help="SQLite study database; a rerun resumes (required)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="write front.csv, evaluations.csv, marks.csv and pareto.<format> here (required)")
    p.add_argument("--optimizer", choices=tuple(MULTI_OPTIMIZERS), default="mobo",
                   help="mobo = ParEGO multi-objective BO, nsga2 = pymoo's NSGA-II (default: %(default)s)")
    p.add_argument("--objectives", nargs="+", metavar="LOOP:METRIC", default=list(DEFAULT_OBJECTIVES),
                   help="what to minimise, e.g. open:rms_yaw_error_deg (default: " + " ".join(DEFAULT_OBJECTIVES) + ")")
    p.add_argument("--seed", type=nonneg_int, default=0, help="optimiser seed (default: %(default)s)")
    p.add_argument("--batch-size", type=positive_int, default=1,
                   help="points proposed and evaluated together (default: %(default)s)")
    p.add_argument("--study-name", help="study name (default: {filter}-pareto-{optimizer}-{seed})")
    p.add_argument("--tuned", metavar="FILE",
                   help="a database with the filter's single-objective BO studies (e.g. the main job's) whose best "
                        "OL and CL vectors the figure marks (default: --db)")
    p.add_argument("--formats", nargs="+", choices=("png", "pdf", "svg"), default=["png", "pdf"],
                   help="figure formats (default: png pdf)")
    scenario_opts(p)
    p.set_defaults(func=cmd_pareto)


def cmd_pareto(args: argparse.Namespace, settings: Any) -> int:
    from .cli import CliError, _print_json, _progress, _study_kwargs
    from .pareto import pareto

    if args.executor != "inprocess":
        raise CliError("--executor dask does not apply to pareto (both loops run in-process, on --workers threads)")
    kw = _study_kwargs(args, settings)
    t0 = time.perf_counter()
    res = pareto(args.filter, db=args.db, budget=args.budget, out=args.out, optimizer=args.optimizer,
                 objectives=args.objectives, seed=args.seed, tuned=args.tuned, trajectories=kw["trajectories"],
                 outages=kw["outages"], threads=args.workers, config=settings.config, batch_size=args.batch_size,
                 progress=_progress(args), formats=args.formats, study_name=args.study_name)
    wall = time.perf_counter() - t0
    objs = list(args.objectives)
    front = [{"index": int(r["index"]), **{o: float(r[o]) for o in objs}} for _, r in res.front.iterrows()]
    _print_json({"study": res.study.name, "filter": args.filter, "optimizer": args.optimizer, "objectives": objs,
                 "evaluations": len(res.evaluations), "new_evaluations": res.study.new_evaluations,
                 "crashed": int(res.evaluations["crashed"].sum()), "front": front,
                 "files": [str(f) for f in res.files], "wall_time_s": round(wall, 1)})
    return 0
