"""The settings file of the ``nanoauv`` commands: a :class:`nanoauv.Config` plus two CLI-level tables.

``nanoauv --config FILE.toml`` reads the sections of ``nanoauv config --dump`` (the simulation
parameters, judged by the core) and two optional tables that say which runs make up an
evaluation (``[scenario]``) and how a study is optimised (``[tuning]``). Each of their keys is
defined once, in :data:`_SCENARIO_SCHEMA` / :data:`_TUNING_SCHEMA`: its check, unit, meaning,
valid values and default, from which both the checks of :func:`load_settings` and the
documentation of ``config --dump`` (:func:`cli_tables_toml`) come.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Callable, NamedTuple

from . import _core
from ._cli_checks import CliError

__all__ = ["CliError", "Settings", "load_settings", "cli_tables_toml"]

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

_TRAJECTORIES = tuple(_core.trajectory_names())
_OPTIMIZERS = ("bo", "pso", "random")

def _err(path: str, msg: str) -> CliError:
    return CliError(f"invalid config at `{path}`: {msg}")


def _int(path: str, v: Any, lo: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise _err(path, f"expected a whole number >= {lo}, got {v!r}")
    if v < lo:
        raise _err(path, f"must be >= {lo}, got {v}")
    return v


def _outage_list(path: str, v: Any) -> list[tuple[float, float]]:
    if not isinstance(v, list):
        raise _err(path, f"expected a list of [start_s, duration_s] pairs, got {v!r}")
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
        raise _err(path, f"expected a non-empty list of trajectory names, got {v!r}")
    for i, t in enumerate(v):
        if t not in _TRAJECTORIES:
            raise _err(f"{path}[{i}]", f"unknown trajectory {t!r}; allowed: {', '.join(_TRAJECTORIES)}")
    return list(v)


def _choice(path: str, v: Any, allowed: Sequence[str]) -> str:
    if v not in allowed:
        raise _err(path, f"expected one of {', '.join(map(repr, allowed))}, got {v!r}")
    return v


class _Key(NamedTuple):
    """A key of the CLI-level ``[scenario]`` / ``[tuning]`` tables: its check and its documentation."""

    check: Callable[[str, Any], Any]
    unit: str
    meaning: str
    allowed: str
    default: Callable[[], Any]  # the value written (commented out) by `config --dump`
    default_note: str = ""


def _default_outages() -> list:
    from ._api import DEFAULT_OUTAGES

    return [list(o) for o in DEFAULT_OUTAGES]


def _mc_outages() -> list:
    from .montecarlo import MC_OUTAGES

    return [list(o) for o in MC_OUTAGES]


def _default_budget() -> int:
    from .tuning.base import DEFAULT_BUDGET

    return DEFAULT_BUDGET


_OUTAGE_WORDS = "a list of [start_s, duration_s] pairs, each number >= 0 (an empty list: no outages)"
_SCENARIO_SCHEMA = {
    "trajectories": _Key(_trajectory_list, "-", "missions of each evaluation (evaluate, tune, montecarlo, compare, "
                         "report)", "a non-empty list of " + ", ".join(map(repr, _TRAJECTORIES)),
                         lambda: list(_TRAJECTORIES)),
    "outages": _Key(_outage_list, "s", "USBL outage windows of each run of an evaluation (simulate, evaluate, tune, "
                    "report; compare's optimisation)", _OUTAGE_WORDS, _default_outages),
    "mc_outages": _Key(_outage_list, "s", "USBL outage windows of the Monte Carlo runs (montecarlo, compare)",
                       _OUTAGE_WORDS, _mc_outages),
    "n_seeds": _Key(lambda p, v: _int(p, v, 1), "1", "Monte Carlo seeds per trajectory", "a whole number >= 1",
                    lambda: 120, "montecarlo 120; compare: the scale's mc_seeds"),
    "seed_base": _Key(lambda p, v: _int(p, v, 0), "1", "first Monte Carlo seed (seeds seed_base ... seed_base + "
                      "n_seeds - 1)", "a whole number >= 0", lambda: 1000),
}
_TUNING_SCHEMA = {
    "optimizer": _Key(lambda p, v: _choice(p, v, _OPTIMIZERS), "-", "optimiser of `tune`",
                      "one of " + ", ".join(map(repr, _OPTIMIZERS)), lambda: "bo"),
    "budget": _Key(lambda p, v: _int(p, v, 1), "1", "objective evaluations per optimisation run", "a whole number >= 1",
                   _default_budget, "tune 225; compare: the scale's budgets"),
    "seed": _Key(lambda p, v: _int(p, v, 0), "1", "optimiser seed (compare: of the first run)", "a whole number >= 0",
                 lambda: 0),
    "batch_size": _Key(lambda p, v: _int(p, v, 1), "1", "points proposed and evaluated together",
                       "a whole number >= 1", lambda: 1),
    "runs": _Key(lambda p, v: _int(p, v, 1), "1", "optimisation runs per case (compare)", "a whole number >= 1",
                 lambda: 5, "the scale's main_runs / other_runs"),
}


def _check_table(name: str, table: Any, schema: Mapping[str, _Key]) -> dict[str, Any]:
    if not isinstance(table, Mapping):
        raise _err(name, f"expected a table, got {table!r}")
    out = {}
    for k, v in table.items():
        if k not in schema:
            raise _err(f"{name}.{k}", f"unknown key; allowed here: {', '.join(sorted(schema))}")
        out[k] = schema[k].check(f"{name}.{k}", v)
    return out


def cli_tables_toml() -> str:
    """The ``[scenario]`` and ``[tuning]`` tables, every key documented and commented out.

    They are optional: a key left out takes the command's default (some depend on the command
    or on ``compare --scale``), so ``nanoauv config --dump`` writes them as comments to uncomment.
    """
    from .config import _toml_value, comment_lines, key_comment

    lines = ["# ---- CLI-level tables (nanoauv commands only; nanoauv.Config does not read them) ----", ""]
    for name, schema, meaning in (
            ("scenario", _SCENARIO_SCHEMA, "which runs make up an evaluation and a Monte Carlo study"),
            ("tuning", _TUNING_SCHEMA, "optimiser settings of tune and compare")):
        lines += comment_lines(f"[{name}] {meaning}; every key is optional (uncomment to set)")
        lines.append(f"# [{name}]")
        for k, key in schema.items():
            note = f" (default: {key.default_note})" if key.default_note else ""
            lines += key_comment(key.unit, key.meaning + note, key.allowed)
            lines.append(f"# {k} = {_toml_value(key.default())}")
        lines.append("")
    return "\n".join(lines)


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
