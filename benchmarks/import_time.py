"""Import cost of ``nanoauv``: wall time over fresh interpreters, beside numpy's, and the heavy modules it loads.

    python benchmarks/import_time.py              # 15 fresh interpreters per row
    python benchmarks/import_time.py --repeats 31

Each row starts ``--repeats`` fresh interpreters (``sys.executable -c``, the same environment) and
prints the best and the median of two wall times: of the ``import`` statement alone, timed inside
the child with ``time.perf_counter``, and of the whole child process (interpreter start-up, the
import and exit), timed by the parent. The rows are the bare interpreter, ``import numpy`` (the
baseline), ``import nanoauv``, and ``import nanoauv`` followed by the first access to
``nanoauv.simulate`` (which loads the facade and pandas, so it shows the cost moved to first use).
Last, it lists the heavy top-level modules present in ``sys.modules`` after ``import nanoauv``
(the target is none; issue 15's target for the import is <= 0.3 s).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

HEAVY = ("pandas", "scipy", "matplotlib", "skopt", "pyswarms", "dask", "distributed", "pymoo", "optuna",
         "allantools", "rosbags", "pyarrow", "sklearn", "tqdm", "threadpoolctl")

ROWS = {
    "python (no import)": "pass",
    "import numpy": "import numpy",
    "import nanoauv": "import nanoauv",
    "import nanoauv; nanoauv.simulate": "import nanoauv; nanoauv.simulate",
}

CHILD = "import time; t = time.perf_counter(); {stmt}; print(time.perf_counter() - t)"


def time_row(stmt: str, repeats: int) -> tuple[list[float], list[float]]:
    """The in-child import times and the child process wall times (s) of ``repeats`` fresh interpreters."""
    inner, outer = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-c", CHILD.format(stmt=stmt)], check=True, capture_output=True,
                             text=True).stdout
        outer.append(time.perf_counter() - t0)
        inner.append(float(out.split()[-1]))
    return inner, outer


def heavy_modules() -> list[str]:
    """The heavy top-level modules in ``sys.modules`` of a fresh interpreter after ``import nanoauv``."""
    code = ("import json, sys, nanoauv; "
            f"print(json.dumps(sorted({{m.partition('.')[0] for m in sys.modules}} & set({list(HEAVY)!r}))))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    return list(json.loads(out))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15, help="fresh interpreters per row (default: 15)")
    args = ap.parse_args()
    if args.repeats < 1:
        ap.error(f"--repeats must be a whole number >= 1, got {args.repeats}")
    print(f"python {sys.version.split()[0]}, {args.repeats} fresh interpreters per row")
    print("| statement | import best (s) | import median (s) | process best (s) | process median (s) |")
    print("|---|---|---|---|---|")
    for label, stmt in ROWS.items():
        inner, outer = time_row(stmt, args.repeats)
        print(f"| `{label}` | {min(inner):.4f} | {statistics.median(inner):.4f} | {min(outer):.3f} | "
              f"{statistics.median(outer):.3f} |")
    heavy = heavy_modules()
    print(f"heavy modules after `import nanoauv`: {', '.join(heavy) if heavy else 'none'}")


if __name__ == "__main__":
    main()
