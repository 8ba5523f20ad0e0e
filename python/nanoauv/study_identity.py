"""A tuning study's identity: what it optimised (:func:`study_identity`), and how a stored study's
settings differ from a new call's (:func:`identity_differences`). A study resumes only under the
same identity (:mod:`nanoauv.study`, "Identity"); the configuration is compared by its SHA-256
digest, read over today's defaults (keys added to the configuration since the study was stored
take their defaults, see :func:`nanoauv._core.profile_additions`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from .storage import jsonable

__all__ = ["NOT_IDENTITY", "identity_differences", "study_identity"]

#: Settings that are not part of a study's identity: the budget (a larger one extends the study,
#: a smaller one finds it done), the optimiser's construction budget, the evaluator's label, and
#: the full configuration (compared through ``config_sha256``; used to name differing keys).
NOT_IDENTITY = ("budget", "planned_budget", "evaluator", "created", "config")
# the order in which differing fields are named
_FIELD_ORDER = ("filter", "loop", "profile", "config_sha256", "objective_seeds", "optimizer", "optimizer_config",
                "seed", "g_max", "dim", "trajectories", "seeds", "outages", "batch_size")


def study_identity(settings: Mapping[str, Any]) -> dict[str, Any]:
    """What a study optimised: its settings without :data:`NOT_IDENTITY` (and without the budget,
    seed and g_max inside ``optimizer_config``), with the objective's defaults written out (``trajectories``
    None = all three, ``outages`` None = :data:`nanoauv.DEFAULT_OUTAGES`, ``seeds`` None = [0]
    under fixed seeds), so that a default given explicitly is the same study."""
    from ._api import DEFAULT_OUTAGES, TRAJECTORIES

    ident = {k: v for k, v in settings.items() if k not in NOT_IDENTITY}
    if isinstance(settings.get("config"), Mapping) and "config_sha256" in ident:
        ident["config_sha256"] = _normalised_digest(settings["config"], ident["config_sha256"])
    elif "config_sha256" in ident and isinstance(ident.get("profile"), str):
        ident["config_sha256"] = _earlier_profile_digest(ident["profile"], ident["config_sha256"], ident.get("filter"))
    if isinstance(ident.get("optimizer_config"), Mapping):
        # its budget is not identity; its seed and g_max are compared as the top-level fields
        ident["optimizer_config"] = {k: v for k, v in ident["optimizer_config"].items()
                                     if k not in ("budget", "seed", "g_max")}
    if "trajectories" in ident and ident["trajectories"] is None:
        ident["trajectories"] = list(TRAJECTORIES)
    if "outages" in ident and ident["outages"] is None:
        ident["outages"] = jsonable(DEFAULT_OUTAGES)
    if "seeds" in ident and ident["seeds"] is None and ident.get("objective_seeds") != "fresh":
        ident["seeds"] = [0]
    return jsonable(ident)


def _normalised_digest(config: Mapping[str, Any], stored_digest: Any) -> Any:
    """The digest of a stored full configuration read by today's core: keys added to the
    configuration since the study was stored take their defaults (by the project's rule a new key
    defaults to the earlier behaviour: a new switch to the old model, a new section to a filter
    the study does not use), so a study survives the addition of, e.g., the ``mains`` section.
    A configuration today's core refuses (a key since removed) keeps its stored digest, and the
    difference is then named key by key."""
    from .config import Config

    try:
        return Config(dict(config)).digest()
    except ValueError:
        return stored_digest


def _earlier_profile_digest(profile: str, stored_digest: Any, filter: Any) -> Any:
    """For a study that stored only a digest (an older nanoauv): if the digest is that of ``profile``
    as it was at an earlier version, i.e. today's profile without the keys of
    :func:`nanoauv._core.profile_additions` added after that version, and the study's filter reads
    none of those keys, the study ran today's system: return today's digest. Otherwise the stored
    digest, unchanged."""
    import copy
    import hashlib

    from . import _core
    from .config import Config

    try:
        today = Config.profile(profile)
    except ValueError:
        return stored_digest
    additions = _core.profile_additions()
    for version in sorted({v for _, v, _ in additions}):
        # the profile before `version`: without the keys added at it or later
        added = [(key, reader) for key, v, reader in additions if v >= version]
        if any(reader == filter for _, reader in added):
            continue
        data = copy.deepcopy(today.to_dict())
        for key, _ in added:
            *path, last = key.split(".")
            node = data
            for part in path:
                node = node.get(part, {})
            node.pop(last, None)
        earlier = hashlib.sha256(json.dumps(data, sort_keys=True, allow_nan=True).encode()).hexdigest()
        if earlier == stored_digest:
            return today.digest()
    return stored_digest


def identity_differences(stored: Mapping[str, Any], new: Mapping[str, Any], *, limit: int = 4) -> list[str]:
    """The fields in which ``new`` settings differ from a ``stored`` study's identity, each as
    ``"loop='open', not 'closed'"`` (stored value first). A field the stored study does not record
    (written by an older nanoauv) is not compared. A configuration difference names the differing
    keys (``config.alos.sideslip='filter', not 'adaptive'``) when both record the full config."""
    a, b = study_identity(stored), study_identity(new)
    keys = [k for k in _FIELD_ORDER if k in a] + sorted(k for k in a if k not in _FIELD_ORDER)
    out: list[str] = []
    for k in keys:
        if a[k] == b.get(k):
            continue
        if k == "config_sha256" and isinstance(stored.get("config"), Mapping) and isinstance(new.get("config"), Mapping):
            out += _nested_differences("config", stored["config"], new["config"], limit)
        elif k == "optimizer_config" and isinstance(a[k], Mapping) and isinstance(b.get(k), Mapping):
            out += _nested_differences(k, a[k], b[k], limit)
        else:
            out.append(f"{k}={_short(a[k])}, not {_short(b.get(k))}")
    return out


def _flatten(d: Mapping[str, Any], prefix: str) -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}.{k}"
        if isinstance(v, Mapping) and v:
            flat.update(_flatten(v, key))
        else:
            flat[key] = v
    return flat


def _nested_differences(prefix: str, a: Mapping[str, Any], b: Mapping[str, Any], limit: int) -> list[str]:
    fa, fb = _flatten(jsonable(a), prefix), _flatten(jsonable(b), prefix)
    missing = object()
    keys = [k for k in sorted(set(fa) | set(fb)) if fa.get(k, missing) != fb.get(k, missing)]
    out = [f"{k}={_short(fa.get(k))}, not {_short(fb.get(k))}" for k in keys[:limit]]
    if len(keys) > limit:
        out.append(f"and {len(keys) - limit} more {prefix} key(s)")
    if not keys:  # equal values, another digest (e.g. a float's last bit): name the digest
        out.append(f"{prefix} (same values, another SHA-256)")
    return out


def _short(v: Any, width: int = 60) -> str:
    text = repr(v) if isinstance(v, str) else json.dumps(v)
    return text if len(text) <= width else text[: width - 3] + "..."


