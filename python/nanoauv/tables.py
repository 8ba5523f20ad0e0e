"""Tables with units: ``df.attrs["units"]`` and the unit-labelled files of :meth:`nanoauv.Run.save`.

Every DataFrame nanoauv returns carries the unit of each column as ``df.attrs["units"]``, a dict
``{column: unit}`` (SI; angles in rad; ``"1"`` for a dimensionless number). This module is the
one mechanism for it: :func:`with_units` attaches a unit map to a DataFrame, :func:`units_of`
reads it back. The units of the tables of :func:`nanoauv.simulate` are the core's
(:data:`TABLE_UNITS`, from the column lists of ``crates/nanoauv-core/src/sim/log.rs``); other
tables pass their own map to :func:`with_units`.

Files (``nanoauv simulate --out``, :meth:`nanoauv.Run.save`): one file per table, the unit in
each column header as ``name [unit]`` (e.g. ``t [s]``, ``n [m]``, ``fx [m/s^2]``), floats in CSV
as ``%.9g`` (nine significant digits: a relative rounding error of at most 5e-9, i.e. 0.5 µm at
100 m, 1 mPa at 2e5 Pa, 5 nrad at 1 rad; NaN as an empty field), optionally every ``every``-th
row only (rows 0, every, 2 every, ... of each table). :func:`read_table` reads such a file back
with plain column names and ``attrs["units"]``.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from . import _core

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "TABLE_UNITS",
    "FORMATS",
    "FLOAT_FORMAT",
    "with_units",
    "units_of",
    "unit_header",
    "split_header",
    "check_every",
    "check_format",
    "summary_units",
    "unit_of",
    "check_output",
    "write_table",
    "read_table",
]

#: The unit of every column of :func:`nanoauv.simulate`'s tables, ``{table: {column: unit}}``
#: (the core's, read-only).
TABLE_UNITS: Mapping[str, Mapping[str, str]] = MappingProxyType(
    {t: MappingProxyType(dict(cols)) for t, cols in _core.table_units().items()})
#: The file formats of :func:`write_table`.
FORMATS = ("csv", "parquet")
#: How :func:`write_table` prints floats in CSV: nine significant digits.
FLOAT_FORMAT = "%.9g"

_HEADER = re.compile(r"^(.*\S) \[([^\[\]]+)\]$")


#: Units of the columns of the tables this module returns (beside the core's summary columns).
_UNITS = {"param_index": "1", "trajectory": "-", "seed": "1", **{f"a{k}": "1" for k in range(1, 6)},
          "J": "m", "g": "deg", "J_uncensored": "m", "g_uncensored": "deg", "goals_reached": "1", "runs": "1"}


def summary_units() -> dict[str, str]:
    """Unit of every per-run summary column (``RunSummary::COLUMNS`` of the core), in table order.

    Returns
    -------
    dict
        Column name → unit (SI; ``deg`` for angles in degrees, ``1`` for counts, ``-`` for flags
        and names).
    """
    return dict(_core.summary_units())


def unit_of(column: str) -> str:
    """The unit of a column of the tables of :func:`evaluate`, :func:`aggregate_objective`,
    :func:`nanoauv.monte_carlo` and a study history, from its name."""
    if column in _UNITS:
        return _UNITS[column]
    if column.startswith(("open:", "closed:")):  # a Pareto study's metric of one loop
        return unit_of(column.split(":", 1)[1])
    summary = summary_units()
    for name, unit in summary.items():
        if column == name or column.endswith("_" + name):  # per-mission detail columns
            return unit
    for suffix, unit in (("_m_s2", "m/s^2"), ("_m_s", "m/s"), ("_deg_h", "deg/h"), ("_m", "m"), ("_s", "s"),
                         ("_deg", "deg")):
        if column.endswith(suffix):
            return unit
    return "-"


def with_units(df: pd.DataFrame, units: Mapping[str, str] | None = None) -> pd.DataFrame:
    """``df`` with ``df.attrs["units"]`` = the unit of every column (``units`` first, else
    :func:`unit_of`); returns ``df``."""
    units = units or {}
    df.attrs["units"] = {str(c): str(units[c]) if c in units else unit_of(str(c)) for c in df.columns}
    return df


def units_of(df: pd.DataFrame) -> dict[str, str]:
    """``df.attrs["units"]`` (an empty dict if the DataFrame has none)."""
    return dict(df.attrs.get("units", {}))


def unit_header(column: str, unit: str | None) -> str:
    """The file header of a column: ``"n [m]"`` (just the name without a unit)."""
    return f"{column} [{unit}]" if unit else str(column)


def split_header(header: str) -> tuple[str, str | None]:
    """``"n [m]"`` -> ``("n", "m")``; a header without a unit -> ``(header, None)``."""
    m = _HEADER.match(str(header))
    return (m.group(1), m.group(2)) if m else (str(header), None)


def check_every(every: Any, name: str = "every") -> int:
    """A decimation factor: an integer >= 1 (keep every ``every``-th row)."""
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"{name} must be an integer >= 1 (keep every N-th row), got {every!r}")
    return every


def check_format(format: Any) -> str:
    """``"csv"`` or ``"parquet"``; for parquet, check that pandas can write it (pyarrow or
    fastparquet installed; ``ImportError`` naming them otherwise)."""
    if format not in FORMATS:
        raise ValueError(f"format must be one of {', '.join(map(repr, FORMATS))}, got {format!r}")
    if format == "parquet":
        import importlib.util

        if not any(importlib.util.find_spec(m) is not None for m in ("pyarrow", "fastparquet")):
            raise ImportError("the parquet format needs pyarrow or fastparquet (pip install pyarrow)")
    return str(format)


def check_output(path: str | os.PathLike[str], *, directory: bool = False, name: str = "path") -> Path:
    """Check before any work that ``path`` can be written: the file (``directory=False``) or
    directory, and the missing parent directories that every nanoauv output creates.

    Raises ``ValueError`` naming ``name`` if ``path`` is empty, if a file is expected and
    ``path`` is a directory (or the reverse), if an existing ancestor is not a directory, or if
    the nearest existing ancestor cannot be written.
    """
    s = os.fspath(path)
    if not str(s).strip():
        raise ValueError(f"{name} must be a path, got an empty name")
    p = Path(s)
    if p.exists():
        if directory and not p.is_dir():
            raise ValueError(f"{name} {s}: is a file, not a directory")
        if not directory and p.is_dir():
            raise ValueError(f"{name} {s}: is a directory; give a file name")
    anc = p if directory and p.is_dir() else p.parent
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if anc.exists() and not anc.is_dir():
        raise ValueError(f"{name} {s}: {anc} is not a directory")
    if anc.exists() and not os.access(anc, os.W_OK | os.X_OK):
        raise ValueError(f"{name} {s}: {anc} is not writable")
    return p


def write_table(df: pd.DataFrame, path: str | os.PathLike[str], *, format: str = "csv", every: int = 1) -> Path:
    """Write ``df`` to ``path`` (its parent directories created) with units in the headers.

    ``format`` is ``"csv"`` (floats as :data:`FLOAT_FORMAT`) or ``"parquet"``; ``every`` keeps
    rows 0, every, 2 every, ... Returns the path.
    """
    format = check_format(format)
    every = check_every(every)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    units = units_of(df)
    out = df.iloc[::every] if every > 1 else df
    out = out.set_axis([unit_header(c, units.get(c)) for c in out.columns], axis=1)
    if format == "parquet":
        out.to_parquet(p, index=False)
    else:
        out.to_csv(p, index=False, float_format=FLOAT_FORMAT)
    return p


def read_table(path: str | os.PathLike[str]) -> pd.DataFrame:
    """A file of :func:`write_table` (``.csv`` or ``.parquet``) with plain column names and
    ``attrs["units"]``."""
    import pandas as pd

    p = Path(path)
    df = pd.read_parquet(p) if p.suffix == ".parquet" else pd.read_csv(p)
    pairs = [split_header(c) for c in df.columns]
    df.columns = [n for n, _ in pairs]
    df.attrs["units"] = {n: u for n, u in pairs if u is not None}
    return df
