"""Shared test helpers."""

from __future__ import annotations

import math

import pytest

from nanoauv.storage import StudyStore


def write_study_db(path, rows):
    """A study database holding ``rows`` (dicts with filter, loop, a1..a5, J, g, crashed and optionally
    study_name, optimizer), written through :class:`nanoauv.storage.StudyStore`: one study per
    study_name (default ``"{optimizer}-{filter}-{loop}"``), evaluations in row order, g_max 3 deg in
    open loop and unconstrained in closed loop."""
    with StudyStore.create(path) as store:
        counts: dict[str, int] = {}
        for r in rows:
            opt = r.get("optimizer", "bo")
            name = r.get("study_name", f"{opt}-{r['filter']}-{r['loop']}")
            if name not in counts:
                store.write_settings(name, {"optimizer": opt, "filter": r["filter"], "loop": r["loop"], "dim": 5,
                                            "seed": 0, "g_max": 3.0 if r["loop"] == "open" else None})
                counts[name] = 0
            J = float(r["J"])
            store.write_evaluation(name, counts[name], [float(r[f"a{k}"]) for k in range(1, 6)], J=J,
                                   g=float(r["g"]), crashed=bool(r["crashed"]) or not math.isfinite(J),
                                   crash_reason=None, metrics={}, started="", finished="", optimizer=opt, seed=0)
            counts[name] += 1
    return path


@pytest.fixture
def study_db():
    """:func:`write_study_db`."""
    return write_study_db
