"""``nanoauv replay LOG`` and the log options of ``nanoauv tune`` (``--log``, ``--criterion``): the
real-vehicle subcommands of :mod:`nanoauv.cli`. They only parse and call :func:`nanoauv.replay`
and :func:`nanoauv.run_study`::

    nanoauv replay run.bag --filter sins                      # summary (JSON): NIS means, metrics
    nanoauv replay logdir --filter hmm --out replayed --format parquet --figure
    nanoauv tune --filter sins --loop open --log run.bag --criterion nis --budget 60
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

__all__ = ["add_replay_parser", "add_tune_log_options", "cmd_replay"]


def add_replay_parser(add: Any, *, filters: Any, filter_help: str, param: Any) -> None:
    """Add the ``replay`` subcommand (``add(name, help)`` makes a subparser with the common options)."""
    p = add("replay", "run a filter over a logged run (ROS 2 bag, or a directory of CSV/Parquet tables), "
                      "print the summary as JSON")
    p.add_argument("log", help="a ROS 2 bag (directory with metadata.yaml, .db3 or .mcap) or a directory of "
                               "imu/mag/depth/usbl/control tables as `nanoauv simulate --out` writes them")
    p.add_argument("--filter", choices=filters, required=True, help=f"the filter: {filter_help} (required)")
    p.add_argument("--params", nargs=5, type=param, metavar="A",
                   help="tuning vector a1..a5, log10 covariance multipliers (default: nominal)")
    ref = p.add_mutually_exclusive_group()
    ref.add_argument("--reference", metavar="FILE",
                     help="a reference track (CSV/Parquet with the truth table's columns); default: the log's own "
                          "ground truth (truth table, /ground_truth/odometry) if it has one")
    ref.add_argument("--no-reference", action="store_true", help="ignore the log's own ground truth")
    p.add_argument("--out", metavar="DIR", help="write the estimate, covariance, nis, nees (and errors) tables and summary.json "
                                                   "(default: none, print the summary only)")
    p.add_argument("--format", choices=("csv", "parquet"), default="csv", help="table format for --out (default: %(default)s)")
    p.add_argument("--figure", action="store_true", help="with --out: also the consistency figure (consistency.png)")
    p.set_defaults(func=cmd_replay)


def add_tune_log_options(p: argparse.ArgumentParser) -> None:
    """``nanoauv tune``'s ``--criterion`` and ``--log``."""
    p.add_argument("--criterion", choices=("rms", "nis"), default="rms",
                   help="J: rms = the paper's error against the truth; nis = the NIS consistency "
                        "(Chen et al. 2018), no ground truth needed (default: %(default)s)")
    p.add_argument("--log", metavar="BAG",
                   help="tune on a logged run (ROS 2 bag or directory of tables) instead of the simulator "
                        "(default: none, the simulator)")


def cmd_replay(args: argparse.Namespace, settings: Any) -> int:
    from .cli import _print_json
    from .replay import replay
    from .tables import check_format, check_output

    if args.out:
        check_format(args.format)
        check_output(args.out, directory=True, name="--out")
    reference: Any = False if args.no_reference else args.reference
    t0 = time.perf_counter()
    run = replay(args.log, filter=args.filter, params=args.params, config=settings.config, reference=reference)
    wall = time.perf_counter() - t0
    written: list[str] = []
    if args.out:
        from .storage import jsonable

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        from .tables import write_table

        for name in ("estimate", "covariance", "nis", "nees"):
            written.append(str(write_table(getattr(run, name), out / f"{name}.{args.format}", format=args.format)))
        if len(run.truth):
            written.append(str(write_table(run.errors, out / f"errors.{args.format}", format=args.format)))
        import json

        (out / "summary.json").write_text(json.dumps(jsonable({"summary": run.summary, "settings": run.settings}),
                                                     indent=2))
        written.append(str(out / "summary.json"))
        if args.figure:
            from .plots import plot_consistency, save_figure

            written += save_figure(plot_consistency(run), out / "consistency", "png")
    _print_json({"log": args.log, "filter": args.filter, "summary": run.summary, "samples": len(run.estimate),
                 "written": written, "wall_time_s": round(wall, 3)})
    return 0
