"""Filter consistency of SINS, HMM and MAINS (NIS and NEES chi-square tests, docs/models.md §6.7).

    python examples/consistency.py                          # docs/figures/consistency.png and consistency_table.md
    python examples/consistency.py --seed 3 --out /tmp/cons --seeds 5

1. One open-loop lawnmower mission per filter (paper profile, nominal vectors a = 0, the default
   USBL outage of 30 s at t = 120 s, seed ``--seed``): :func:`nanoauv.consistency.consistency_table`
   of each, and the figure :func:`nanoauv.plots.plot_consistency` of the three side by side.
2. The same measures pooled over ``--seeds`` seeds x the three missions (:func:`nanoauv.evaluate`;
   :func:`nanoauv.consistency.pooled_anis`, :func:`~nanoauv.consistency.pooled_anees`).
3. What drives the SINS's NEES: (a) the NEES at t = 0, where position, velocity and attitude start
   at the truth, against ``sum_i (b_g,i / sigma_0)^2`` of the run's gyro turn-on bias (from the
   IMU table minus the true body rate) over the filter's prior std sigma_0 (``sins.p0_bg_std``);
   (b) the pooled ANEES with the gyro turn-on bias switched off, and with the prior std set to the
   turn-on bias's own std (``imu.gyro.turn_on_bias / sqrt(3)``, a uniform draw); (c) the ratio of
   each filter's RMS error to its RMS reported std per Euler angle (the HMM's attitude).

Everything is printed as Markdown and written to ``--out`` (``consistency_table.md``,
``consistency.png``).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import pandas as pd
from PIL import Image

import nanoauv
from nanoauv.consistency import NEES_BLOCKS, chi2_band, consistency_table, pooled_anees, pooled_anis
from nanoauv.plots import plot_consistency, save_figure
from nanoauv.report import markdown_table

NIS = nanoauv._api.NIS_SENSORS


def pooled_rows(df: pd.DataFrame) -> pd.DataFrame:
    """One row per quantity of the evaluate rows ``df`` of one filter: pooled mean, expected
    value, the band of the pooled mean, and the range of the runs' means."""
    out = []
    for s, v in pooled_anis(df).items():
        n = int(df[f"count_nis_{s}"].sum())
        lo, hi = chi2_band(NIS[s], n=n)
        runs = df[f"anis_{s}"]
        out.append((f"nis_{s}", NIS[s], n, v, lo, hi, runs.min(), runs.max()))
    dim, n = int(df["nees_dim"].iloc[0]), int(df["count_nees"].sum())
    lo, hi = chi2_band(dim, n=n)
    out.append(("nees", dim, n, pooled_anees(df), lo, hi, df["anees"].min(), df["anees"].max()))
    for b, m in NEES_BLOCKS.items():
        v = float((df[f"anees_{b}"] * df["count_nees"]).sum() / df["count_nees"].sum())
        lo, hi = chi2_band(m, n=n)
        out.append((f"nees_{b}", m, n, v, lo, hi, df[f"anees_{b}"].min(), df[f"anees_{b}"].max()))
    cols = ["quantity", "dof", "samples", "pooled_mean", "band_lo", "band_hi", "min_run_mean", "max_run_mean"]
    tab = pd.DataFrame(out, columns=cols)
    tab.attrs["units"] = dict.fromkeys(cols, "1") | {"quantity": "-"}
    return tab


def gyro_bias_check(run: nanoauv.Run, p0_bg_std: float) -> tuple[np.ndarray, float, float]:
    """The run's gyro bias (mean of the IMU rate minus the true body rate, rad/s), the NEES it
    alone would give against the prior std, and the recorded NEES at t = 0."""
    imu, tr = run.imu, run.truth
    rates = [np.interp(imu["t"], tr["t"], tr[c]) for c in ("p", "q", "r")]
    b_g = np.array([float(np.mean(imu[w] - r)) for w, r in zip(("wx", "wy", "wz"), rates)])
    return b_g, float(np.sum((b_g / p0_bg_std) ** 2)), float(run.nees["nees"].iloc[0])


def error_ratios(run: nanoauv.Run) -> dict[str, float]:
    """RMS error / RMS reported std per Euler angle and per position axis."""
    tr, est, cov = run.truth, run.estimate, run.covariance
    out = {}
    for c in ("n", "e", "d", "phi", "theta", "psi"):
        d = (est[c] - tr[c]).to_numpy()
        if c in ("phi", "theta", "psi"):
            d = np.arctan2(np.sin(d), np.cos(d))
        out[c] = float(np.sqrt(np.mean(d**2)) / np.sqrt(np.mean(cov[f"std_{c}"] ** 2)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=0, help="seed of the single missions (default 0)")
    ap.add_argument("--seeds", type=int, default=10, help="seeds per mission for the pooled tables (default 10)")
    ap.add_argument("--out", default="docs/figures", help="output directory (default docs/figures)")
    ap.add_argument("--threads", type=int, default=1, help="parallel runs of evaluate (default 1)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    cfg = nanoauv.default_config()
    out = Path(args.out)
    md = ["# Filter consistency: SINS, HMM and MAINS (NIS and NEES)\n",
          f"Produced by `python3 examples/consistency.py --seed {args.seed} --seeds {args.seeds}`: paper profile, "
          "open loop (the controller steers on the truth), nominal vectors (a = 0), the default USBL outage ("
          + ", ".join(f"{d:g} s at t = {s:g} s" for s, d in nanoauv.DEFAULT_OUTAGES) + "). NIS of every update, NEES against the truth at "
          "1 Hz over every error-state coordinate (the IMU biases and the current included). Band: the 95 % band "
          "of the time average of n independent samples, `chi2.ppf([0.025, 0.975], n dof) / n` (too narrow for "
          "the correlated NEES samples); fraction_inside: the share of the samples inside the 95 % band of one "
          "sample. See docs/models.md §6.7. Figure: [consistency.png](consistency.png).\n"]
    runs = {f: nanoauv.simulate("lawnmower", navigation=f, loop="open", seed=args.seed,
                                outages=nanoauv.DEFAULT_OUTAGES) for f in nanoauv.FILTERS}
    md.append(f"## One mission: lawnmower, seed {args.seed}\n")
    for f, run in runs.items():
        md += [f"### {f.upper()} ({run.summary['sim_time_s']:.0f} s)\n", markdown_table(consistency_table(run))]
    fig = plot_consistency({f"{f.upper()}: lawnmower, open loop, a = 0, seed {args.seed}": r for f, r in runs.items()},
                           profile="paper")
    png = save_figure(fig, out / "consistency", "png")[0]
    # a palette PNG (256 colours, no dithering): a third of the size, no visible difference
    Image.open(png).convert("RGB").quantize(256, dither=Image.Dither.NONE).save(png, optimize=True)
    seeds = list(range(args.seeds))
    md.append(f"## Pooled: spiral, zigzag, lawnmower x seeds 0–{seeds[-1]} ({3 * len(seeds)} runs per filter)\n")
    for f in nanoauv.FILTERS:
        df = nanoauv.evaluate(np.zeros(5), filter=f, loop="open", seeds=seeds, threads=args.threads)
        md += [f"### {f.upper()}\n", markdown_table(pooled_rows(df))]
    # what drives the SINS's NEES
    s0 = cfg["sins"]["p0_bg_std"]
    turn_on = cfg["imu"]["gyro"]["turn_on_bias"]
    b_g, alone, nees0 = gyro_bias_check(runs["sins"], s0)
    md += ["## What drives the SINS's NEES\n",
           f"(a) Seed {args.seed}: the gyro bias of the run (IMU rate minus true body rate, mean over the run) is "
           f"{np.array2string(b_g, precision=6)} rad/s against the filter's prior std {s0:.4g} rad/s; "
           f"sum (b_g / sigma_0)^2 = {alone:.0f}, and the recorded NEES at t = 0 (position, velocity and attitude "
           f"start at the truth, the biases at 0) is {nees0:.0f}.\n"]
    cases = {"nominal": None, "gyro turn-on bias 0": {"imu": {"gyro": {"turn_on_bias": 0.0}}},
             f"p0_bg_std = turn_on_bias / sqrt(3) = {turn_on / math.sqrt(3):.3g} rad/s":
                 {"sins": {"p0_bg_std": turn_on / math.sqrt(3)}}}
    rows = []
    for name, over in cases.items():
        df = nanoauv.evaluate(np.zeros(5), filter="sins", loop="open", seeds=seeds, threads=args.threads,
                              config=over)
        tab = pooled_rows(df).set_index("quantity")["pooled_mean"]
        rows.append({"SINS case": name, **{q: float(tab[q]) for q in tab.index},
                     "rms_position_error_m": float(np.sqrt(df["sum_sq_position_error"].sum() / df["samples"].sum()))})
    diag = pd.DataFrame(rows)
    diag.attrs["units"] = dict.fromkeys(diag.columns, "1") | {"SINS case": "-", "rms_position_error_m": "m"}
    md += [f"(b) Pooled means over the {3 * len(seeds)} runs (expected: nis_mag 3, nis_depth 1, nis_usbl 3, nees 15, "
           "each block 3):\n", markdown_table(diag)]
    ratios = pd.DataFrame([{"filter": f.upper(), **error_ratios(r)} for f, r in runs.items()])
    ratios.attrs["units"] = dict.fromkeys(ratios.columns, "1") | {"filter": "-"}
    md += [f"(c) RMS error / RMS reported std of each filter, seed {args.seed} (1 for a consistent filter):\n",
           markdown_table(ratios),
           f"Wall time {time.perf_counter() - t0:.0f} s ({args.threads} thread(s) of evaluate, shared 2-core machine).\n"]
    text = "\n".join(md)
    print(text)
    out.mkdir(parents=True, exist_ok=True)
    (out / "consistency_table.md").write_text(text)


if __name__ == "__main__":
    main()
