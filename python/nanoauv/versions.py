"""What this nanoauv is: the package, core and profile versions (``nanoauv --version``).

The core owns the core version (``nanoauv_core::VERSION``) and each profile's version
(``Profile::version()``, raised whenever the profile's configuration changes); this module only
collects them, with each profile's configuration digest (:meth:`nanoauv.Config.digest`, the
``config_sha256`` a study stores).
"""

from __future__ import annotations

from typing import Any

from . import _core

__all__ = ["versions", "version_text"]


def versions() -> dict[str, Any]:
    """``{"nanoauv": ..., "core": ..., "profiles": {name: {"version": n, "config_sha256": ...}}}``."""
    from .config import Config

    return {
        "nanoauv": _core.__version__,
        "core": _core.core_version(),
        "profiles": {name: {"version": int(v), "config_sha256": Config.profile(name).digest()}
                     for name, v in _core.profile_versions().items()},
    }


def version_text() -> str:
    """One line: ``nanoauv X (core nanoauv-core Y; profiles: paper v1 [config sha256 0123456789ab], ...)``."""
    v = versions()
    profiles = ", ".join(f"{name} v{p['version']} [config sha256 {p['config_sha256'][:12]}]"
                         for name, p in v["profiles"].items())
    return f"nanoauv {v['nanoauv']} (core nanoauv-core {v['core']}; profiles: {profiles})"
