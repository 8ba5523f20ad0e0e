"""Configuration: every vehicle, sensor, GNC, filter, run-loop, objective and tuner parameter.

The defaults live in one place, the Rust parameter structs (``nanoauv-core``); this module reads
them from the native module, merges user overrides (nested dicts or TOML) over them and lets the
core validate the result, so a bad key or value is reported with its dotted path::

    >>> cfg = Config({"planner": {"cruise_speed": 0.6}})
    >>> cfg["planner"]["cruise_speed"]
    0.6

Two named profiles, both complete sets of defaults owned by the core (see ``docs/models.md``):
``"paper"`` (the default everywhere: the paper's system) and ``"extended"`` (the paper's system
with our improvements). :func:`profile_switches` lists every departure, one config key each::

    >>> Config() == Config.profile("paper")
    True
    >>> Config.profile("extended")["alos"]["sideslip"]
    'adaptive'
    >>> Config({"alos": {"sideslip": "adaptive"}}, profile="paper").base_profile
    'paper'
"""

from __future__ import annotations

import copy
import functools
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

__all__ = ["Config", "ConfigLike", "default_config", "profile_names", "profile_switches", "key_docs", "config_schema", "choices",
           "DEFAULT_PROFILE"]

#: The default profile (the paper's system).
DEFAULT_PROFILE = "paper"


def profile_names() -> list[str]:
    """The profile names known to the core, the default first.

    Returns
    -------
    list of str
        ``["paper", "extended"]``.
    """
    return list(_core.profile_names())


def default_config(profile: str = DEFAULT_PROFILE) -> dict[str, Any]:
    """Every parameter of a profile as a nested dict.

    Parameters
    ----------
    profile : {"paper", "extended"}, default "paper"
        Which profile.

    Returns
    -------
    dict
        Section → key → value, SI units, angles in rad (see :func:`key_docs` for each key's unit
        and meaning).

    Raises
    ------
    ValueError
        An unknown profile.
    """
    if not isinstance(profile, str):
        raise ValueError(f"profile must be one of {', '.join(map(repr, profile_names()))}; got {profile!r}")
    if profile == DEFAULT_PROFILE:
        return json.loads(_core.default_config_json())
    return json.loads(_core.profile_config_json(profile))


def profile_switches() -> list[dict[str, Any]]:
    """Every departure from the paper profile, one config key each (owned by the core).

    Returns
    -------
    list of dict
        ``key`` (dotted config key), ``kind`` (``simulation``, ``objective`` or ``tuner``),
        ``description``, ``in_extended`` and the values ``paper``, ``alternative`` and ``extended``.
    """
    out = []
    for s in _core.profile_switches():
        d: dict[str, Any] = dict(s)
        for k in ("paper", "alternative", "extended"):
            d[k] = json.loads(d[k])
        out.append(d)
    return out


def switch_override(key: str, value: Any) -> dict[str, Any]:
    """The nested override dict that sets the dotted ``key`` to ``value``."""
    out: dict[str, Any] = {}
    node = out
    parts = key.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value
    return out


def _merge(base: dict[str, Any], over: Mapping[str, Any], path: str = "") -> dict[str, Any]:
    out = dict(base)
    for key, value in over.items():
        if not isinstance(key, str):
            raise _core.ConfigError(f"invalid config at `{path}`: keys must be strings, got {key!r}")
        where = f"{path}.{key}" if path else key
        # An unknown key is copied as it is: the core rejects it, naming the key path.
        if isinstance(base.get(key), dict):
            if not isinstance(value, Mapping):
                raise _core.ConfigError(f"invalid config at `{where}`: expected a table, got {value!r}")
            out[key] = _merge(base[key], value, where)
        else:
            out[key] = copy.deepcopy(value)
    return out


class Config(Mapping):
    """A complete, validated configuration.

    ``Config(overrides, profile="paper")`` merges a (partial) nested dict over a profile's
    defaults and validates it; ``Config.profile(name)`` is a profile unchanged;
    ``Config.from_toml(path)`` reads a TOML file; ``cfg.to_toml()`` writes every value.
    ``base_profile`` names the profile the overrides were applied to. Two configs are equal when
    every value is, whatever profile they started from.

    Parameters
    ----------
    overrides : dict or Config, optional
        Nested ``{section: {key: value}}`` overrides (the sections of ``nanoauv config --dump``;
        each key's unit, meaning and valid values: :func:`key_docs`).
    profile : {"paper", "extended"}, default "paper"
        The profile whose defaults the overrides are merged over.

    Raises
    ------
    ConfigError
        An unknown key or a bad value; the message names the dotted key and what it expects,
        e.g. ``invalid config at `sim.dt`: expected a number in [1e-4, 0.1], got the text "x"``.

    Examples
    --------
    >>> Config({"sim": {"dt": 0.005}})["sim"]["dt"]
    0.005
    """

    __slots__ = ("_data", "_profile")

    def __init__(self, overrides: Mapping[str, Any] | None = None, *, profile: str = DEFAULT_PROFILE) -> None:
        if isinstance(overrides, Config):
            profile, overrides = overrides.base_profile, overrides.to_dict()
        merged = _merge(default_config(profile), overrides or {})
        # The core is the judge of types and ranges; it returns the normalised document.
        self._data: dict[str, Any] = json.loads(_core.validate_config_json(json.dumps(merged, allow_nan=True)))
        self._profile = profile

    @classmethod
    def profile(cls, name: str) -> Config:
        """The complete configuration of the profile ``name`` (``"paper"`` or ``"extended"``)."""
        return cls(None, profile=name)

    @property
    def base_profile(self) -> str:
        """The profile whose defaults the overrides were merged over."""
        return self._profile

    def digest(self) -> str:
        """SHA-256 of the canonical JSON of every value (the configuration's identity)."""
        import hashlib

        return hashlib.sha256(json.dumps(self._data, sort_keys=True, allow_nan=True).encode()).hexdigest()

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str], *, profile: str = DEFAULT_PROFILE) -> Config:
        """Read overrides from a TOML file (sections as in ``nanoauv config --dump``).

        Parameters
        ----------
        path : str or path
            The TOML file.
        profile : {"paper", "extended"}, default "paper"
            The profile the overrides apply to.

        Returns
        -------
        Config

        Raises
        ------
        FileNotFoundError
            No such file.
        ConfigError
            Malformed TOML (with its line and column), an unknown key or a bad value.
        """
        try:
            with open(path, "rb") as fh:
                data = tomllib.load(fh)
        except FileNotFoundError:
            raise FileNotFoundError(f"config file not found: {path}") from None
        except tomllib.TOMLDecodeError as e:
            raise _core.ConfigError(f"malformed TOML in {path}: {e}") from None
        return cls(data, profile=profile)

    def to_dict(self) -> dict[str, Any]:
        """A deep copy as plain nested dicts."""
        return copy.deepcopy(self._data)

    def to_json(self) -> str:
        return json.dumps(self._data)

    def to_toml(self, *, comments: bool = False) -> str:
        """Every value as TOML.

        Parameters
        ----------
        comments : bool, default False
            Write ``# unit — meaning; valid values`` above every key and a comment above every
            table, taken from the core's parameter structs (:func:`key_docs`). The result reads
            back unchanged: ``Config.from_toml(path_of(cfg.to_toml(comments=True))) == cfg``.

        Returns
        -------
        str
            The TOML document, one ``[section]`` per parameter struct.
        """
        if not comments:
            return _dump_toml(self._data)
        head = (f"# nanoauv configuration: every parameter of the {self._profile!r} profile"
                f"{' with overrides' if self != Config.profile(self._profile) else ''}.\n"
                "# Above each key: unit — meaning; valid values. SI units, angles in rad unless the key\n"
                "# says otherwise; 1 = dimensionless, - = no unit (switches, names).\n\n")
        return head + _dump_toml(self._data, docs=key_docs())

    def replace(self, overrides: Mapping[str, Any]) -> Config:
        """A new config with further overrides (same base profile)."""
        return Config(_merge(self._data, overrides), profile=self._profile)

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self):
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Config) and other._data == self._data

    def __repr__(self) -> str:
        return f"Config(profile={self._profile!r}, sections={list(self._data)})"


ConfigLike = Union[Config, Mapping[str, Any], None]


def as_config(config: ConfigLike) -> Config:
    """A :class:`Config` (None = the paper profile)."""
    if config is None:
        return Config()
    if isinstance(config, Config):
        return config
    if isinstance(config, Mapping):
        return Config(config)
    raise TypeError(f"config must be a dict or nanoauv.Config, got {type(config).__name__}")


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


def key_docs() -> dict[str, dict[str, Any]]:
    """Unit, meaning and valid values of every configuration key, from the core.

    Returns
    -------
    dict
        Dotted key (``"sim.dt"``; a table: ``"vehicle.thrusters"``) → dict with ``unit`` (SI;
        ``1`` = dimensionless, ``-`` = none), ``meaning`` (the parameter's doc comment),
        ``allowed`` (the valid values in words, e.g. ``"a number in [1e-4, 0.1]"``) and
        ``table`` (True for a section).

    Examples
    --------
    >>> key_docs()["sim.dt"]["unit"]
    's'
    """
    return {d["key"]: dict(d) for d in _core.config_key_docs()}


def config_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a configuration document, from the core.

    Every key has its ``description``, ``default``, unit (``x-unit``) and range (``minimum``,
    ``maximum``, ``exclusiveMinimum``, ``x-constraint``); editors that validate TOML against a
    JSON Schema can use it.
    """
    return json.loads(_core.config_schema_json())


@functools.cache
def choices(key: str) -> tuple[str, ...]:
    """The names a string-valued configuration key allows, in the core's order (from
    :func:`config_schema`): ``choices("tuner.bo_prior_mean") == ("max", "mean")``.

    Raises ``KeyError`` for a key that is not in the schema or names no fixed set of strings.
    """
    schema = config_schema()
    defs = schema.get("$defs", {})

    def resolve(node: dict[str, Any]) -> dict[str, Any]:
        while "$ref" in node:
            node = defs[node["$ref"].rsplit("/", 1)[-1]]
        return node

    node = schema
    for part in key.split("."):
        props = resolve(node).get("properties", {})
        if part not in props:
            raise KeyError(f"{key!r} is not a configuration key")
        node = props[part]
    node = resolve(node)
    names = [v["const"] for v in node.get("oneOf", []) if isinstance(v.get("const"), str)] or [
        v for v in node.get("enum", []) if isinstance(v, str)]
    if not names:
        raise KeyError(f"{key!r} takes no fixed set of names")
    return tuple(names)


def comment_lines(text: str, width: int = 100) -> list[str]:
    """``text`` as ``#`` comment lines of at most ``width`` characters."""
    import textwrap

    return textwrap.wrap(text, width=width, initial_indent="# ", subsequent_indent="#   ",
                         break_on_hyphens=False) or ["#"]


def key_comment(unit: str, meaning: str, allowed: str) -> list[str]:
    """The comment of one key: ``# unit — meaning; valid values`` (a range is not split)."""
    import re

    keep = re.sub(r"[\[(][^\])]*[\])]", lambda m: m.group(0).replace(" ", "\0"), allowed)
    return [line.replace("\0", " ") for line in comment_lines(f"{unit} — {meaning.rstrip('.')}; {keep}")]


def _dump_toml(data: Mapping[str, Any], prefix: str = "", docs: Mapping[str, Any] | None = None) -> str:
    lines: list[str] = []
    scalars = {k: v for k, v in data.items() if not isinstance(v, Mapping)}
    tables = {k: v for k, v in data.items() if isinstance(v, Mapping)}
    doc = (docs or {}).get(prefix)
    if doc is not None:
        lines += comment_lines(f"[{prefix}] {doc['meaning']}")
    if prefix and scalars:
        lines.append(f"[{prefix}]")
    for k, v in scalars.items():
        key = f"{prefix}.{k}" if prefix else k
        if docs is not None:
            d = docs[key]
            lines += key_comment(d["unit"], d["meaning"], d["allowed"])
        lines.append(f"{k} = {_toml_value(v)}")
    if scalars or doc is not None:
        lines.append("")
    for k, v in tables.items():
        lines.append(_dump_toml(v, f"{prefix}.{k}" if prefix else k, docs))
    return "\n".join(lines)
