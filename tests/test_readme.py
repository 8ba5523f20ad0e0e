"""The README's Python examples are executed as they are written (pydantic-core style)."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
# The scaling-out snippet needs a real remote cluster; everything else runs here.
RUNNABLE = [b for b in BLOCKS if "tcp://" not in b]


def test_readme_has_examples():
    assert len(RUNNABLE) >= 3


@pytest.mark.parametrize("index", range(len(RUNNABLE)))
def test_readme_example_runs(index, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = RUNNABLE[index].replace("/tmp/nanoauv-readme.db", str(tmp_path / "readme.db"))
    exec(compile(code, f"README.md[python block {index}]", "exec"), {"__name__": "__readme__"})
