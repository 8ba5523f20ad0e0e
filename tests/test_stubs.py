"""The typed stubs (`_core.pyi`) describe what the native module really returns.

stubtest checks the signatures; these tests check the TypedDicts' keys and value types against
real calls, so a column added in the core cannot go missing from the stubs.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np

import nanoauv
from nanoauv import _core

STUB = Path(nanoauv.__file__).with_name("_core.pyi")


def _typed_dict_fields(name: str) -> dict[str, str]:
    tree = ast.parse(STUB.read_text())
    for node in tree.body:
        if isinstance(node, ast.ClassDef) and node.name == name:
            return {st.target.id: ast.unparse(st.annotation) for st in node.body
                    if isinstance(st, ast.AnnAssign) and isinstance(st.target, ast.Name)}
    raise AssertionError(f"no class {name} in {STUB}")


def _kwargs() -> dict:
    return dict(navigation="sins", loop_mode="open", seed=0, outages=[], noise=True, current=True, mismatch=True)


def test_simulate_result_matches_its_typed_dict():
    out = _core.simulate(trajectory="lawnmower", duration_s=2.0, **_kwargs())
    fields = _typed_dict_fields("SimulateResult")
    assert set(out) == set(fields)
    summary = _typed_dict_fields("RunSummary")
    assert list(out["summary"]) == list(summary)  # same keys, same order
    py = {"float": float, "bool": bool, "int": int}
    for k, v in out["summary"].items():
        if summary[k] == "Optional[str]":
            assert v is None or isinstance(v, str)
        else:
            assert type(v) is py[summary[k]], (k, type(v))
    for k in fields:
        if k != "summary":
            arr, cols = out[k]
            assert arr.dtype == np.float64 and arr.ndim == 2 and arr.shape[1] == len(cols)


def test_evaluate_columns_match_their_typed_dict_and_summary_columns():
    fields = _typed_dict_fields("EvaluateColumns")
    assert list(fields) == list(_core.summary_columns())
    kw = _kwargs()
    del kw["seed"]
    out = _core.evaluate(np.zeros((1, 5)), [0], ["lawnmower"], [0], **kw)
    assert list(out) == list(fields)
    dtypes = {"npt.NDArray[np.float64]": np.float64, "npt.NDArray[np.bool_]": np.bool_,
              "npt.NDArray[np.uint64]": np.uint64}
    for k, v in out.items():
        if fields[k] == "list[Optional[str]]":
            assert isinstance(v, list) and len(v) == 1
        else:
            assert v.dtype == dtypes[fields[k]] and v.shape == (1,), k
    per_run = _typed_dict_fields("RunSummary")
    assert set(per_run) < set(fields)


def test_profile_switch_rows_match_their_typed_dict():
    fields = _typed_dict_fields("ProfileSwitch")
    rows = _core.profile_switches()
    assert rows and all(set(r) == set(fields) for r in rows)
    assert all(isinstance(r["in_extended"], bool) and isinstance(r["paper"], str) for r in rows)
