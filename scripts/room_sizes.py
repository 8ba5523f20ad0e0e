"""Sizes of the source rooms: lines per file (without its tests module) and lines per function.

    python3 scripts/room_sizes.py            # the largest files and functions
    python3 scripts/room_sizes.py --check    # exit 1 if a file exceeds 700 lines or a function 150

Rust: a file's size excludes its ``#[cfg(test)]`` module; a function runs from its ``fn`` line to
its closing brace (strings and comments are skipped when matching braces). Python: ``ast`` line
spans without the docstring (a Rust function's ``///`` docs are outside its span too). Test files (``tests/``, ``crates/*/tests``, ``benches``, a module's ``tests.rs``) are not counted.
"""

from __future__ import annotations

import argparse
import ast
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_FILE = 700
MAX_FN = 150
_FN = re.compile(r"^\s*(?:pub(?:\([a-z]+\))?\s+)?(?:const\s+)?(?:unsafe\s+)?(?:extern\s+\"C\"\s+)?fn\s+(\w+)")


def _strip(line: str, in_block: bool) -> tuple[str, bool]:
    """The line without comments and string/char literals; whether a block comment stays open."""
    out, i, n = [], 0, len(line)
    while i < n:
        if in_block:
            j = line.find("*/", i)
            if j < 0:
                return "".join(out), True
            i, in_block = j + 2, False
        elif line.startswith("//", i):
            break
        elif line.startswith("/*", i):
            in_block, i = True, i + 2
        elif line[i] == '"':
            j = i + 1
            while j < n and line[j] != '"':
                j += 2 if line[j] == "\\" else 1
            i = j + 1
        elif line[i] == "'" and i + 2 < n and (line[i + 2] == "'" or line[i + 1] == "\\"):
            j = line.find("'", i + 2 if line[i + 1] != "\\" else i + 3)
            i = (j + 1) if j > 0 else i + 1
        else:
            out.append(line[i])
            i += 1
    return "".join(out), in_block


def rust_rooms(path: Path) -> tuple[int, list[tuple[str, int]]]:
    lines = path.read_text().splitlines()
    size = len(lines)
    for k, ln in enumerate(lines):
        if ln.strip() == "#[cfg(test)]" and k + 1 < len(lines) and re.match(r"^\s*mod \w+", lines[k + 1]):
            size = k
            break
    fns: list[tuple[str, int]] = []
    clean, in_block = [], False
    for ln in lines[:size]:
        s, in_block = _strip(ln, in_block)
        clean.append(s)
    k = 0
    while k < size:
        m = _FN.match(clean[k])
        if not m:
            k += 1
            continue
        depth, opened, j = 0, False, k
        while j < size:
            for ch in clean[j]:
                if ch == "{":
                    depth, opened = depth + 1, True
                elif ch == "}":
                    depth -= 1
                elif ch == ";" and not opened and depth == 0:
                    opened = None  # a declaration without body
                    break
            if opened is None or (opened and depth == 0):
                break
            j += 1
        if opened:
            fns.append((m.group(1), j - k + 1))
        k += 1
    return size, fns


def python_rooms(path: Path) -> tuple[int, list[tuple[str, int]]]:
    text = path.read_text()
    tree = ast.parse(text)
    fns = []
    for n in ast.walk(tree):
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
            lines = (n.end_lineno or n.lineno) - n.lineno + 1
            doc = n.body[0] if n.body else None
            if isinstance(doc, ast.Expr) and isinstance(doc.value, ast.Constant) and isinstance(doc.value.value, str):
                lines -= (doc.end_lineno or doc.lineno) - doc.lineno + 1  # like Rust's `///` docs
            fns.append((n.name, lines))
    return len(text.splitlines()), fns


def sources() -> list[Path]:
    rs = [p for p in (ROOT / "crates").glob("*/src/**/*.rs") if p.name != "tests.rs"]
    py = [p for p in (ROOT / "python").rglob("*.py")] + list((ROOT / "examples").glob("*.py"))
    py += list((ROOT / "benchmarks").glob("*.py")) + list((ROOT / "scripts").glob("*.py"))
    return sorted(rs + py)


def rooms() -> tuple[list[tuple[str, int]], list[tuple[str, int]]]:
    files, fns = [], []
    for p in sources():
        size, f = rust_rooms(p) if p.suffix == ".rs" else python_rooms(p)
        rel = str(p.relative_to(ROOT))
        files.append((rel, size))
        fns += [(f"{rel}::{name}", n) for name, n in f]
    return sorted(files, key=lambda t: -t[1]), sorted(fns, key=lambda t: -t[1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help=f"fail on a file over {MAX_FILE} or a function over {MAX_FN} lines")
    ap.add_argument("--top", type=int, default=10)
    args = ap.parse_args()
    files, fns = rooms()
    print("| file | lines (without tests) |\n|---|---|")
    for name, n in files[: args.top]:
        print(f"| `{name}` | {n} |")
    print("\n| function | lines |\n|---|---|")
    for name, n in fns[: args.top]:
        print(f"| `{name}` | {n} |")
    bad = [f"{n} has {k} lines (at most {MAX_FILE})" for n, k in files if k > MAX_FILE]
    bad += [f"{n} has {k} lines (at most {MAX_FN})" for n, k in fns if k > MAX_FN]
    if args.check and bad:
        print("\n" + "\n".join(bad), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
