"""The command line's argument checks and error reporting (used by :func:`nanoauv.cli.main`).

* argparse's usage errors become one line on stderr (exit 2), pointing at ``--help``;
* :func:`check_args` refuses options that would do nothing, that contradict each other or are
  empty, and checks every output path before any work (the missing parent directories of every
  output, ``--db`` included, are then created);
* :func:`message` is the one line of a user error; :func:`quiet_stdout` silences a closed pipe;
* ``--version`` prints :func:`nanoauv.versions.version_text`.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .tables import check_output

__all__ = ["CliError", "VersionAction", "EXIT_BROKEN_PIPE", "check_args", "message", "one_line_errors",
           "parsers", "quiet_stdout", "fail"]

#: The exit code when the reader of stdout went away (``nanoauv simulate | head``): 128 + SIGPIPE,
#: as a process killed by SIGPIPE reports, without a message. (argparse's ``--help`` ignores
#: write errors itself and exits 0.)
EXIT_BROKEN_PIPE = 141


class CliError(ValueError):
    """A usage error reported as one line with exit code 2."""


class VersionAction(argparse.Action):
    """``--version``: one line naming the package, core and profile versions (:mod:`nanoauv.versions`)."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS,
                 default: Any = argparse.SUPPRESS, help: str | None = None) -> None:
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        from .versions import version_text

        print(version_text())
        parser.exit(0)


class _OneLineParser(argparse.ArgumentParser):
    """argparse's usage errors as one line on stderr (exit 2), pointing at ``--help``."""

    def error(self, message: str) -> Any:
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def parsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """Every subcommand's parser by name."""
    out: dict[str, argparse.ArgumentParser] = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            out.update(action.choices)
    return out


def one_line_errors(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """``parser`` and its subcommands' parsers with one-line usage errors (in place)."""
    for p in (parser, *parsers(parser).values()):
        p.__class__ = _OneLineParser
    return parser


_EXECUTOR_FREE = {"simulate": "simulate runs one mission in this process",
                  "config": "config runs no simulation"}


def check_args(args: argparse.Namespace, sub: argparse.ArgumentParser) -> None:
    """Refuse options that would do nothing, contradict each other or are empty (one line, exit 2).

    ``--no-progress`` is accepted by every command (a command without progress bars has none to hide).
    """
    def given(dest: str) -> bool:
        return getattr(args, dest, None) != sub.get_default(dest)

    cmd = args.command
    if cmd in _EXECUTOR_FREE:
        for opt, dest in (("--executor dask", "executor"), ("--scheduler", "scheduler"), ("--workers", "workers")):
            if given(dest):
                raise CliError(f"{opt} does nothing here: {_EXECUTOR_FREE[cmd]}")
    if args.scheduler is not None:
        if args.executor != "dask":
            raise CliError("--scheduler needs --executor dask")
        if not args.scheduler.strip():
            raise CliError("--scheduler must be an address such as tcp://127.0.0.1:8786, got ''")
        if args.workers is not None:
            raise CliError("--workers sets the size of a local Dask cluster; with --scheduler the running "
                           "cluster's workers are used")
    if getattr(args, "outage", None) and getattr(args, "no_outages", False):
        raise CliError("--outage and --no-outages contradict each other; give one")
    if getattr(args, "study_name", None) is not None and not args.study_name.strip():
        raise CliError("--study-name must not be empty (omit it for the default name)")
    for opt, dest in (("--duration", "duration"), ("--allan-duration", "allan_duration")):
        v = getattr(args, dest, None)
        if v is not None and not (math.isfinite(v) and v > 0):
            raise CliError(f"{opt} must be a finite number of seconds > 0, got {v}")
    if cmd == "simulate" and not args.out:
        for opt, dest in (("--plot", "plot"), ("--format", "format"), ("--log-every", "log_every")):
            if given(dest):
                raise CliError(f"{opt} does nothing without --out DIR")
    if cmd == "report" and args.no_simulate:
        for opt, dest in (("--workers", "workers"), ("--executor dask", "executor"), ("--outage", "outage"),
                          ("--no-outages", "no_outages"), ("--allan-duration", "allan_duration")):
            if given(dest):
                raise CliError(f"{opt} does nothing with --no-simulate (it only affects the simulations)")
    if cmd == "montecarlo":
        if args.allow_missing and not args.db:
            raise CliError("--allow-missing does nothing without --db")
        if given("formats") and not args.figure:
            raise CliError("--formats does nothing without --figure PATH")
    if cmd == "compare" and args.no_montecarlo and args.n_seeds is not None:
        raise CliError("--n-seeds does nothing with --no-montecarlo")
    for opt, is_dir in _OUTPUTS.get(cmd, ()):  # every output: checked before the work, parents created
        value = getattr(args, opt.lstrip("-").replace("-", "_"), None)
        if value is not None:
            if opt == "--figure" and Path(value).suffix[1:] not in args.formats:
                value = f"{value}.{args.formats[0]}"  # a stem: the files are FIGURE.png etc.
            check_output(value, directory=is_dir, name=opt)


#: Each command's output options: (option, is a directory).
_OUTPUTS = {"simulate": (("--out", True),), "evaluate": (("--out", False),), "tune": (("--db", False),),
            "montecarlo": (("--out", False), ("--figure", False)), "report": (("--out", True),),
            "compare": (("--out", True),), "ablation": (("--out", True),),
            "outage": (("--out", True),), "identify": (("--out", True),),
            "pareto": (("--db", False), ("--out", True))}


def message(e: BaseException) -> str:
    """The one-line text of a user error."""
    if isinstance(e, FileExistsError) and e.filename is not None:  # mkdir over a file
        text = f"{e.filename}: exists and is not a directory"
    elif isinstance(e, OSError) and e.strerror and e.filename is not None:
        text = f"{e.filename}: {e.strerror}"
    else:
        text = str(e) or type(e).__name__
    return " ".join(text.split())


def quiet_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's final flush into a closed pipe is silent."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # stdout is not a file descriptor (captured): nothing to flush
        pass


def fail(command: str, text: str) -> None:
    """Report a user error of ``nanoauv COMMAND``: one line on stderr."""
    print(f"nanoauv {command}: error: {text}", file=sys.stderr)
