"""The main job: tune the filters with Bayesian optimisation and PSO, as in the paper.

    python examples/compare_bo_pso.py                 # default scale, about 5 minutes on 2 cores (6 with the install)
    python examples/compare_bo_pso.py --paper         # the paper's scale (about 45 minutes on 2 cores)
    python examples/compare_bo_pso.py --out out/compare --workers 2
    python examples/compare_bo_pso.py --parallel-studies 1   # one study at a time (the same results)
    python examples/compare_bo_pso.py --profile extended   # our improvements (out/compare-extended)
    python examples/compare_bo_pso.py --filters mains --out out/compare-mains   # one filter only

Default scale: SINS open loop with 3 BO runs and 3 PSO runs of 75 evaluations each (PSO: 15
particles x 5 iterations), one shorter BO run (50 evaluations) for each other filter/loop case
(SINS closed loop, HMM and MAINS open and closed loop), a Monte Carlo validation with 10 seeds per
trajectory. ``--paper``: 5 BO runs of 225 evaluations for each of SINS/HMM/MAINS x open/closed
loop, 5 PSO runs of 225 for SINS open loop, 120 Monte Carlo seeds. The sizes are
:data:`nanoauv.pipeline.SCALES` (``nanoauv compare`` runs the same pipeline). ``--filters``
restricts the run to some filters (the paper has no MAINS: its table-4 columns stay empty);
without ``sins`` the BO-vs-PSO comparison is skipped. The studies run ``--parallel-studies`` at
once (default: one per core), each simulating on its share of ``--workers``; the evaluations are
bit for bit those of one study after another.

``--profile paper`` (the default) runs the paper's system, ``--profile extended`` ours (see
``docs/models.md``); the study database records the configuration, so the two never mix.

Everything goes to the output folder (default ``out/compare``, ``out/compare-extended`` for the
extended profile): ``study.db`` (every evaluation,
the moment it completes; re-running resumes), ``table4.csv``/``table4.md`` (nominal, best and
worst optimised J per case beside the paper's figures), ``tuned_params.csv``,
``convergence_bo_pso.png`` (best-so-far against evaluations, median and min-max band, nominal
dashed), ``mann_whitney.json`` (BO vs PSO final values), ``findings.csv``/``findings.md`` (the
paper's four findings as tests, :func:`nanoauv.report.paper_findings`), plus the report's other
figures and tables (:func:`nanoauv.pipeline.run_compare` lists them).
"""

from __future__ import annotations

import argparse

import numpy as np

import nanoauv
from nanoauv.pipeline import SCALES, run_compare


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=None, help="output folder (default out/compare, out/compare-extended)")
    ap.add_argument("--profile", choices=nanoauv.config.profile_names(), default="paper",
                    help="configuration profile: the paper's system (default) or ours with every improvement")
    ap.add_argument("--paper", action="store_true", help="run the paper's scale (same as --scale paper)")
    ap.add_argument("--scale", choices=sorted(SCALES), default="default", help="study size (smoke: a quick check)")
    ap.add_argument("--workers", type=int, default=None, help="simulation threads (default: all cores)")
    ap.add_argument("--parallel-studies", type=int, default=None, metavar="N",
                    help="studies tuned at once, each simulating on its share of --workers; 1: one after another "
                         "(default: the number of cores; the results are the same)")
    ap.add_argument("--no-montecarlo", action="store_true", help="skip the Monte Carlo validation")
    ap.add_argument("--filters", default=",".join(nanoauv.FILTERS), metavar=",".join(nanoauv.FILTERS),
                    help="the filters to tune and validate, comma-separated (default: all)")
    args = ap.parse_args()
    filters = [f.strip() for f in args.filters.split(",")]
    bad = [f for f in filters if f not in nanoauv.FILTERS]
    if bad:
        ap.error(f"--filters: {', '.join(map(repr, bad))} not among {', '.join(nanoauv.FILTERS)}")
    if args.parallel_studies is not None and args.parallel_studies < 1:
        ap.error(f"--parallel-studies must be >= 1, got {args.parallel_studies}")
    out = args.out or ("out/compare" if args.profile == "paper" else f"out/compare-{args.profile}")

    r = run_compare(out, "paper" if args.paper else args.scale, config=nanoauv.Config.profile(args.profile),
                    threads=args.workers, montecarlo=not args.no_montecarlo, formats=("png",), filters=filters,
                    parallel_studies=args.parallel_studies)

    mw = r.mann_whitney
    print("\nTable 4 (J in m; BO best (worst) of the runs; OL = RMS position error, CL = mean max tracking error)")
    print(r.table4.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    if mw["bo_final_J_m"] or mw["pso_final_J_m"]:
        print(f"\nBO vs PSO, SINS open loop, final best J: BO {np.round(mw['bo_final_J_m'], 3).tolist()}, "
              f"PSO {np.round(mw['pso_final_J_m'], 3).tolist()}; Mann-Whitney U = {mw['U']:.1f}, "
              f"p = {mw['p_value']:.3f} ({mw['conclusion']})")
    else:
        print(f"\nBO vs PSO: {mw['conclusion']}")
    print("\nThe paper's findings as tests (two-sided p-values):")
    print(r.findings[["finding", "comparison", "test", "detail", "p_value"]].to_string(
        index=False, float_format=lambda v: f"{v:.3g}"))
    print(f"\nprofile {r.profile}; wall time {r.wall_s:.0f} s (tuning {r.tuning_s:.0f} s, Monte Carlo "
          f"{r.montecarlo_s:.0f} s); results in {r.out_dir}/")


if __name__ == "__main__":
    main()
