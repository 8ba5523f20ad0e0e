"""Configuration: every vehicle, sensor, GNC, filter and run-loop parameter.

The defaults live in one place, the Rust parameter structs (``nanoauv-core``); this module reads
them from the native module, merges user overrides (nested dicts or TOML) over them and lets the
core validate the result, so a bad key or value is reported with its dotted path::

    >>> cfg = Config({"planner": {"cruise_speed": 0.6}})
    >>> cfg["planner"]["cruise_speed"]
    0.6
"""

from __future__ import annotations

import copy
import json
import math
import os
import sys
from collections.abc import Mapping
from typing import Any, Union

from . import _core

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["Config", "ConfigLike", "default_config"]


def default_config() -> dict[str, Any]:
    """Every default parameter as a nested dict (SI units, radians)."""
    return json.loads(_core.default_config_json())


def _merge(base: dict[str, Any], over: Mapping[str, Any], path: str = "") -> dict[str, Any]:
    out = dict(base)
    for key, value in over.items():
        if not isinstance(key, str):
            raise _core.ConfigError(f"invalid config at `{path}`: keys must be strings, got {key!r}")
        where = f"{path}.{key}" if path else key
        if key not in base:
            allowed = ", ".join(sorted(base)) if isinstance(base, dict) else ""
            raise _core.ConfigError(f"invalid config at `{where}`: unknown key; allowed here: {allowed}")
        if isinstance(base[key], dict):
            if not isinstance(value, Mapping):
                raise _core.ConfigError(f"invalid config at `{where}`: expected a table, got {type(value).__name__}")
            out[key] = _merge(base[key], value, where)
        else:
            out[key] = copy.deepcopy(value)
    return out


class Config(Mapping):
    """A complete, validated configuration.

    ``Config(overrides)`` merges a (partial) nested dict over the defaults and validates it;
    ``Config.from_toml(path)`` reads a TOML file; ``cfg.to_toml()`` writes every value.
    """

    __slots__ = ("_data",)

    def __init__(self, overrides: Mapping[str, Any] | None = None) -> None:
        merged = _merge(default_config(), overrides or {})
        # The core is the judge of types and ranges; it returns the normalised document.
        self._data: dict[str, Any] = json.loads(_core.validate_config_json(json.dumps(merged, allow_nan=True)))

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> Config:
        """Read overrides from a TOML file (sections as in ``nanoauv config --dump``)."""
        try:
            with open(path, "rb") as fh:
                data = tomllib.load(fh)
        except FileNotFoundError:
            raise FileNotFoundError(f"config file not found: {path}") from None
        except tomllib.TOMLDecodeError as e:
            raise _core.ConfigError(f"malformed TOML in {path}: {e}") from None
        return cls(data)

    def to_dict(self) -> dict[str, Any]:
        """A deep copy as plain nested dicts."""
        return copy.deepcopy(self._data)

    def to_json(self) -> str:
        return json.dumps(self._data)

    def to_toml(self) -> str:
        """Every value as TOML."""
        return _dump_toml(self._data)

    def replace(self, overrides: Mapping[str, Any]) -> Config:
        """A new config with further overrides."""
        return Config(_merge(self._data, overrides))

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self):
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Config) and other._data == self._data

    def __repr__(self) -> str:
        return f"Config(sections={list(self._data)})"


ConfigLike = Union[Config, Mapping[str, Any], None]


def as_config_json(config: ConfigLike) -> str | None:
    """JSON for the native module (None = defaults)."""
    if config is None:
        return None
    if isinstance(config, Config):
        return config.to_json()
    if isinstance(config, Mapping):
        return Config(config).to_json()
    raise TypeError(f"config must be a dict or nanoauv.Config, got {type(config).__name__}")


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if v is None:
        raise ValueError("TOML has no null")
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _dump_toml(data: Mapping[str, Any], prefix: str = "") -> str:
    lines: list[str] = []
    scalars = {k: v for k, v in data.items() if not isinstance(v, Mapping)}
    tables = {k: v for k, v in data.items() if isinstance(v, Mapping)}
    if prefix and scalars:
        lines.append(f"[{prefix}]")
    for k, v in scalars.items():
        lines.append(f"{k} = {_toml_value(v)}")
    if scalars:
        lines.append("")
    for k, v in tables.items():
        lines.append(_dump_toml(v, f"{prefix}.{k}" if prefix else k))
    return "\n".join(lines)
