"""``nanoauv studies list|show|delete|export``: the study-management subcommand of :mod:`nanoauv.cli`.

It only parses and calls :mod:`nanoauv.studies`::

    nanoauv studies list --db study.db                      # one line per study
    nanoauv studies show sins-open-bo-0 --db study.db       # settings and best evaluation (JSON)
    nanoauv studies delete sins-open-bo-0 --db study.db     # exact name, no confirmation
    nanoauv studies export sins-open-bo-0 --out trials.csv  # or .parquet (pyarrow)
    nanoauv studies export --all --optuna sqlite:///optuna.db   # then: optuna-dashboard sqlite:///optuna.db
"""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_studies_parser", "cmd_studies"]


def add_studies_parser(sub: Any) -> None:
    """Add the ``studies`` subcommand to the ``nanoauv`` subparsers ``sub``."""
    p = sub.add_parser("studies", help="list, show, delete or export the studies of a study database",
                       description="Manage the studies of a study database (the SQLite file of `nanoauv tune`).")
    # the options every other command has do not apply here; main() reads them
    p.set_defaults(func=cmd_studies, config=None, profile=None, workers=None, executor="inprocess", scheduler=None,
                   no_progress=True)
    db = argparse.ArgumentParser(add_help=False)
    db.add_argument("--db", default="study.db", metavar="FILE", help="the study database (default: %(default)s)")
    acts = p.add_subparsers(dest="action", metavar="ACTION", required=True,
                            help="what to do: list, show, delete or export")
    acts.add_parser("list", parents=[db], help="one line per study: case, optimiser, budget, evaluations, best J")
    a = acts.add_parser("show", parents=[db], help="a study's settings, config overrides and best evaluation (JSON)")
    a.add_argument("name", help="the study's name (see `studies list`)")
    a = acts.add_parser("delete", parents=[db], help="remove a study and all its evaluations (no confirmation)")
    a.add_argument("name", help="the study's exact name")
    a = acts.add_parser("export", parents=[db], help="write studies' evaluations to CSV/Parquet or an optuna storage",
                        description="One row (trial) per evaluation. CSV/Parquet: the flat trials table "
                                    "(Study.trials_dataframe). optuna: each evaluation a trial with params "
                                    "a1..a5, value J (crashes FAIL), user attributes g_deg, crashed, metrics.")
    a.add_argument("name", nargs="?", help="the study to export (or --all)")
    a.add_argument("--all", action="store_true", help="export every study of the file")
    a.add_argument("--out", metavar="FILE", help="write FILE.csv or FILE.parquet (Parquet needs pyarrow)")
    a.add_argument("--optuna", metavar="URL", help="optuna storage URL, e.g. sqlite:///optuna.db (needs optuna)")


def cmd_studies(args: argparse.Namespace, settings: Any) -> int:
    import pandas as pd

    from . import studies
    from .cli import CliError, _print_json

    if args.action == "list":
        df = studies.list_studies(args.db)
        if df.empty:
            print(f"no studies in {args.db}")
            return 0
        with pd.option_context("display.width", 250, "display.max_columns", 30):
            print(df.to_string(index=False))
    elif args.action == "show":
        _print_json(studies.study_info(args.db, args.name))
    elif args.action == "delete":
        n = studies.delete_study(args.db, args.name)
        print(f"deleted study {args.name!r} and its {n} evaluation(s) from {args.db}")
    else:
        if (args.name is None) == (not args.all):
            raise CliError("export: give one study NAME or --all")
        if args.out is None and args.optuna is None:
            raise CliError("export: give --out FILE.csv|FILE.parquet and/or --optuna URL")
        names = None if args.all else [args.name]
        if args.out is not None:
            print(f"wrote {studies.export_trials(args.db, args.out, study_names=names)}")
        if args.optuna is not None:
            done = studies.export_optuna(args.db, args.optuna, study_names=names)
            print(f"exported {len(done)} study(ies) to {args.optuna}: {', '.join(done)}")
    return 0
