"""What ``import nanoauv`` loads (issue 15): numpy and the compiled core at most; every heavy dependency
only when a call needs it. Each check runs in a fresh interpreter, since this one has imported everything.
The time it takes is measured by ``benchmarks/import_time.py``, not here."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import nanoauv

HEAVY = ("pandas", "scipy", "matplotlib", "skopt", "pyswarms", "dask", "distributed", "pymoo", "optuna",
         "allantools", "rosbags", "pyarrow", "sklearn", "tqdm")

#: The subprocesses import the nanoauv under test, whatever their working directory.
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(nanoauv.__file__).resolve().parent.parent),
                                                  *filter(None, [os.environ.get("PYTHONPATH")])]))

PRELUDE = f"""
import json, sys
HEAVY = set({list(HEAVY)!r})
def loaded():
    return sorted({{m.partition('.')[0] for m in sys.modules}} & HEAVY)
def package():
    return sorted(m for m in sys.modules if m == 'nanoauv' or m.startswith('nanoauv.'))
"""


def fresh(code: str) -> dict:
    """Run ``code`` (after :data:`PRELUDE`) in a fresh interpreter; it prints one JSON document as its last line."""
    r = subprocess.run([sys.executable, "-c", PRELUDE + code], capture_output=True, text=True, env=ENV, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.splitlines()[-1])


def test_import_loads_no_heavy_module_and_only_the_core():
    out = fresh("import nanoauv\nprint(json.dumps({'heavy': loaded(), 'package': package(), "
                "'file': nanoauv.__file__}))")
    assert out["file"] == nanoauv.__file__
    assert out["heavy"] == []
    assert out["package"] == ["nanoauv", "nanoauv._core"]


def bad_trajectory_message() -> str:
    try:
        nanoauv.simulate("nope")
    except ValueError as e:
        return str(e)
    raise AssertionError("simulate('nope') did not raise")


def test_a_facade_call_loads_pandas_on_first_use_and_works():
    out = fresh("""
import nanoauv
before = loaded()
run = nanoauv.simulate("lawnmower", duration_s=2.0, seed=0)
try:
    nanoauv.simulate("nope")
    bad = None
except ValueError as e:
    bad = str(e)
print(json.dumps({'before': before, 'after': loaded(), 'type': type(run.truth).__module__, 'rows': len(run.truth),
                  'units': run.truth.attrs['units']['n'], 'bad': bad}))
""")
    assert out["before"] == []
    assert out["type"].startswith("pandas") and out["rows"] > 0 and out["units"] == "m"
    assert "pandas" in out["after"]
    assert not {"scipy", "matplotlib", "skopt", "pyswarms", "dask", "optuna", "tqdm"} & set(out["after"])
    # bad input on the first call is still one clear line naming the parameter and what is allowed
    assert out["bad"] == bad_trajectory_message()
    assert "\n" not in out["bad"]


def test_every_public_name_resolves_lazily_and_is_the_eager_object():
    out = fresh("""
import nanoauv
names = list(nanoauv.__all__)
kinds = {n: type(getattr(nanoauv, n)).__name__ for n in names}
ns = {}
exec('from nanoauv import *', ns)
same = all(ns[n] is getattr(nanoauv, n) for n in names)
owners = {n: getattr(getattr(nanoauv, n), '__module__', None) for n in names}
print(json.dumps({'kinds': kinds, 'same': same, 'owners': owners, 'dir': sorted(set(names) - set(dir(nanoauv)))}))
""")
    assert set(out["kinds"]) == set(nanoauv.__all__)
    assert "module" not in out["kinds"].values()
    assert out["same"] and out["dir"] == []
    for name, owner in out["owners"].items():  # each name comes from the module it always came from
        assert owner == getattr(getattr(nanoauv, name), "__module__", None), name


def test_pareto_and_replay_stay_the_functions_whoever_imports_their_modules_first():
    out = fresh("""
import importlib, types
import nanoauv.cli_replay, nanoauv.cli_pareto  # the submodules load before the package attributes are asked for
mods = [importlib.import_module(f"nanoauv.{n}") for n in ("pareto", "replay")]
import nanoauv
from nanoauv import pareto, replay
import nanoauv.pareto as p
print(json.dumps({'functions': [type(f).__name__ for f in (nanoauv.pareto, nanoauv.replay, pareto, replay, p)],
                  'same': nanoauv.pareto is mods[0].pareto and nanoauv.replay is mods[1].replay,
                  'modules': [isinstance(sys.modules[f"nanoauv.{n}"], types.ModuleType) for n in ("pareto", "replay")],
                  'submodules': [type(getattr(nanoauv, n)).__name__ for n in ("config", "storage", "plots")],
                  'missing': not hasattr(nanoauv, 'no_such_name')}))
""")
    assert out["functions"] == ["function"] * 5
    assert out["same"] and out["modules"] == [True, True]
    # a submodule not imported yet is an attribute of the package (`nanoauv.config.profile_names()` after
    # `import nanoauv`, as when the package imported them all)
    assert out["submodules"] == ["module"] * 3
    assert out["missing"]


def test_the_command_line_builds_its_parser_without_numpy_or_pandas():
    """``nanoauv --help`` and a usage error answer without loading numpy, pandas or any optimiser (the
    parser's choices come from :mod:`nanoauv.names`); a command that runs loads what it needs."""
    out = fresh("""
import contextlib, io
from nanoauv import cli
parser = cli.build_parser()
text = parser.format_help()
with contextlib.redirect_stderr(io.StringIO()) as err:
    code = cli.main(["evaluate", "--filter", "nope"])
print(json.dumps({'heavy': loaded(), 'numpy': 'numpy' in sys.modules, 'tuning': sorted(m for m in package()
                  if m.startswith('nanoauv.tuning.')), 'help': 'identify' in text and 'pareto' in text,
                  'code': code, 'err': err.getvalue()}))
""")
    assert out["heavy"] == [] and not out["numpy"]
    assert out["tuning"] == []
    assert out["help"]
    assert out["code"] == 2 and out["err"].count("\n") == 1 and "--filter" in out["err"]
