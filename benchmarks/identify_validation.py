"""Validation of ``nanoauv identify`` on simulated static logs with known error models.

    python benchmarks/identify_validation.py [--duration 7200] [--bootstrap 50] [--seed 1] [--seeds 4]
                                             [--coverage 0] [--out docs/figures]

Two parameter sets, each simulated as one static log (``nanoauv.simulate("static", ...)``) and
identified per sensor (IMU: accelerometer and gyroscope; magnetometer):

* ``default``: the paper profile's STIM300 IMU and RM3100 magnetometer;
* ``MEMS``: a MEMS-grade IMU and a noisier magnetometer (:data:`MEMS`, plausible values chosen to
  differ from the defaults by factors and to place each term's signature inside a 2 h log).

Acceptance (the issue): N within 5 % of the truth; the fitted model's Allan deviation within 10 % of
the true model's over τ from 0.1 s to a tenth of the log; B, K, T_c reported with intervals. Writes
``OUT/identification_table.md`` (true vs fitted with 95 % intervals, per sensor, axis and parameter
set, the acceptance per axis; the rows also as ``OUT/identification_table.csv``) and
``OUT/allan_identified.png``. ``--fit-to`` sets tau_max as a fraction of the log (the acceptance is
always judged over 0.1 s to a tenth of the log). With ``--seeds K`` the acceptance
statistics are also taken over K further seeds (intervals uncalibrated there, fast) to show how
often a single log meets them. With ``--coverage K`` the coverage of the 95 % intervals is counted
over K 20 min logs of :data:`COVERAGE_MAG` (a magnetometer whose four terms all show in 20 min).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd

import nanoauv
from nanoauv.identification import PARAMETERS, identify
from nanoauv.identify_model import log_chi2_moments, model_adev
from nanoauv.plots_identify import plot_identified

#: The second parameter set (SI, per axis x, y, z): a MEMS-grade IMU (white noise ~3x the STIM300's
#: accelerometer, bias instability ~3x / ~50x, correlation times 30-300 s) and a magnetometer with
#: ~3x the RM3100's white noise and ~5x its bias instability.
MEMS = {
    "imu": {
        "accel": {"n": [4.0e-3, 3.0e-3, 5.0e-3], "b": [8.0e-4, 6.0e-4, 1.0e-3], "k": [6.0e-5, 4.0e-5, 8.0e-5],
                  "t_c": [30.0, 100.0, 300.0]},
        "gyro": {"n": [3.0e-4, 4.0e-4, 3.5e-4], "b": [5.0e-5, 4.0e-5, 6.0e-5], "k": [4.0e-6, 3.0e-6, 5.0e-6],
                 "t_c": [50.0, 200.0, 100.0]},
    },
    "magnetometer": {"error": {"n": [40e-9, 35e-9, 50e-9], "b": [12e-9, 10e-9, 15e-9],
                               "k": [0.8e-9, 0.6e-9, 1.0e-9], "t_c": [60.0, 150.0, 30.0]}},
}
SETS = {"default": None, "MEMS": MEMS}
#: The magnetometer of the coverage count (and of tests/test_identify.py), SI.
COVERAGE_MAG = {"n": [20e-9, 30e-9, 25e-9], "b": [10e-9, 12e-9, 8e-9], "k": [2.0e-9, 1.6e-9, 2.4e-9],
                "t_c": [5.0, 10.0, 3.0], "resolution": 0.0}
_KEYS = [k for _, k in PARAMETERS]


def truth_of(config: dict | None) -> dict[str, dict[str, list[float]]]:
    cfg = nanoauv.Config(config).to_dict()
    return {"accel": cfg["imu"]["accel"], "gyro": cfg["imu"]["gyro"], "mag": cfg["magnetometer"]["error"]}


def run_set(config: dict | None, duration: float, seed: int, bootstrap: int, fit_to: float = 0.1) -> list:
    """Simulate and identify one set; the MEMS set runs with seed + 100 (an independent noise draw)."""
    seed = seed + (100 if config is not None else 0)
    run = nanoauv.simulate("static", duration_s=duration, seed=seed, config=config)
    return [identify(run, sensor=s, bootstrap=bootstrap, seed=seed, tau_max=fit_to * duration) for s in ("imu", "mag")]


def coverage(k: int, bootstrap: int) -> dict[str, tuple[int, int, int]]:
    """Per parameter: intervals containing the truth, intervals, identifiable, over k 20 min logs."""
    out = {p: [0, 0, 0] for p, _ in PARAMETERS}
    cfg = {"magnetometer": {"error": COVERAGE_MAG}}
    for s in range(k):
        run = nanoauv.simulate("static", duration_s=1200.0, seed=1000 + s, config=cfg)
        for r in identify(run, sensor="mag", bootstrap=bootstrap, seed=s).table.itertuples(index=False):
            true = COVERAGE_MAG[dict(PARAMETERS)[r.parameter]]["xyz".index(r.axis)]
            c = out[r.parameter]
            c[0] += int(r.ci_low <= true <= r.ci_high)
            c[1] += 1
            c[2] += int(r.identifiable)
    return {p: (a, b, c) for p, (a, b, c) in out.items()}


def acceptance(idents: list, truth: dict, duration: float) -> list[dict]:
    """Per axis: N error, the largest ADEV error over [0.1 s, T/10] (and where), and over [0.1 s, T/100]."""
    out = []
    for ident in idents:
        for a in ident.axes:
            j = "xyz".index(a.axis)
            tr = [float(truth[a.instrument][k][j]) for k in _KEYS]
            tau = np.logspace(np.log10(a.tau[0]), np.log10(duration / 10.0), 400)
            err = a.model(tau) / model_adev(tau, *tr) - 1.0
            i = int(np.argmax(np.abs(err)))
            short = tau <= duration / 100.0
            k = int(np.argmin(np.abs(a.tau - duration / 10.0)))  # the log's own estimate at T/10
            out.append({"instrument": a.instrument, "axis": a.axis, "n_err": a.params[0] / tr[0] - 1.0,
                        "adev_err": float(err[i]), "adev_err_tau": float(tau[i]),
                        "adev_err_short": float(np.max(np.abs(err[short]))),
                        "log_err_end": float(a.adev[k] / model_adev(a.tau[k:k + 1], *tr)[0] - 1.0)})
    return out


def _fmt(v: float) -> str:
    return "0" if v == 0 else ("inf" if v == np.inf else f"{v:.4g}")


def table_md(name: str, idents: list, truth: dict) -> list[str]:
    lines = [f"### Parameter set `{name}`", "",
             "| sensor | axis | parameter | unit | true | fitted | 95 % interval | true in interval | identifiable | note |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for ident in idents:
        for r in ident.table.itertuples(index=False):
            tr = float(truth[r.instrument][dict(PARAMETERS)[r.parameter]]["xyz".index(r.axis)])
            inside = r.ci_low <= tr <= r.ci_high
            lines.append(f"| {r.instrument} | {r.axis} | {r.parameter} | {r.unit} | {_fmt(tr)} | {_fmt(r.value)} | "
                         f"[{_fmt(r.ci_low)}, {_fmt(r.ci_high)}] | {'yes' if inside else '**no**'} | "
                         f"{'yes' if r.identifiable else 'no'} | {r.note} |")
    return lines + [""]


def acceptance_md(name: str, rows: list[dict], duration: float) -> list[str]:
    lines = [f"### Acceptance, parameter set `{name}`", "",
             f"| sensor | axis | N error | N within 5 % | max ADEV error, τ 0.1–{duration / 10:.0f} s (at τ) | "
             f"within 10 % | max ADEV error, τ 0.1–{duration / 100:.0f} s | the log's ADEV error at {duration / 10:.0f} s |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['instrument']} | {r['axis']} | {100 * r['n_err']:+.2f} % | "
                     f"{'yes' if abs(r['n_err']) <= 0.05 else '**no**'} | {100 * r['adev_err']:+.1f} % "
                     f"({r['adev_err_tau']:.0f} s) | {'yes' if abs(r['adev_err']) <= 0.10 else '**no**'} | "
                     f"{100 * r['adev_err_short']:.1f} % | {100 * r['log_err_end']:+.1f} % |")
    return lines + [""]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=7200.0, help="log length, s (default 7200)")
    ap.add_argument("--bootstrap", type=int, default=50, help="bootstrap replicates (default 50)")
    ap.add_argument("--seed", type=int, default=1, help="simulation and bootstrap seed (default 1)")
    ap.add_argument("--seeds", type=int, default=4, help="further seeds for the acceptance statistics (default 4)")
    ap.add_argument("--fit-to", type=float, default=0.1, help="tau_max as a fraction of the log (default 0.1)")
    ap.add_argument("--coverage", type=int, default=0, help="20 min logs for the interval coverage (default 0)")
    ap.add_argument("--out", default="docs/figures", help="output directory (default docs/figures)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cases, md = [], []
    n = int(round(args.duration * 100))
    _, sd = log_chi2_moments(np.array([3 * (n - 1) / (2 * n / 10) - 2 * (n - 2) / n]))
    for name, config in SETS.items():
        truth = truth_of(config)
        idents = run_set(config, args.duration, args.seed, args.bootstrap, args.fit_to)
        cases.append((name, idents, truth))
        rows = acceptance(idents, truth, args.duration)
        md += acceptance_md(name, rows, args.duration) + table_md(name, idents, truth)
        for r in rows:
            print(f"{name:8s} {r['instrument']:5s} {r['axis']}: N {100 * r['n_err']:+.2f} %, max ADEV error "
                  f"{100 * r['adev_err']:+.1f} % at {r['adev_err_tau']:.0f} s (τ <= T/100: {100 * r['adev_err_short']:.1f} %)")
    stats = []
    for s in range(args.seed + 1, args.seed + 1 + args.seeds):
        for name, config in SETS.items():
            stats += [(name, r) for r in acceptance(run_set(config, args.duration, s, 0, args.fit_to), truth_of(config),
                                                    args.duration)]
    cover = coverage(args.coverage, args.bootstrap) if args.coverage else {}
    elapsed = time.perf_counter() - t0
    head = ["# Sensor identification: validation on simulated static logs", "",
            f"Produced by `python benchmarks/identify_validation.py --duration {args.duration:g} --bootstrap "
            f"{args.bootstrap} --seed {args.seed} --seeds {args.seeds} --fit-to {args.fit_to:g} --coverage {args.coverage}` "
            f"({elapsed:.0f} s). One static log of "
            f"{args.duration / 3600:g} h at 100 Hz per parameter set (seed {args.seed}; the MEMS set seed + 100), identified per sensor with "
            f"`nanoauv.identify` (fit τ 0.1 s to {args.fit_to * args.duration:g} s, 95 % profile-likelihood intervals "
            f"calibrated by {args.bootstrap} bootstrap replicates). Parameter sets: `default` = STIM300 + RM3100 "
            "(the paper profile), `MEMS` = the MEMS-grade IMU and magnetometer of `MEMS` in the script.", "",
            f"The Allan-deviation estimate at τ = T/10 has about 13 equivalent degrees of freedom for white "
            f"noise (fewer for the other noise types), a relative standard deviation of about {100 * sd[0] / 2:.0f} %: "
            "at the long end the 10 % criterion is finer than one log resolves unless the model's form fixes the "
            "curve there (axes whose long end is white noise).", ""]
    if stats:
        head += [f"Over {args.seeds} further seeds (seeds {args.seed + 1}–{args.seed + args.seeds}, both sets, "
                 "intervals uncalibrated):", "",
                 "| sensor | axes × seeds | N within 5 % | ADEV within 10 % (τ ≤ T/10) | median / max ADEV error "
                 "(τ ≤ T/10) | ADEV within 10 % (τ ≤ T/100) |", "|---|---|---|---|---|---|"]
        for inst in ("accel", "gyro", "mag"):
            rs = [r for _, r in stats if r["instrument"] == inst]
            e = np.abs([r["adev_err"] for r in rs])
            head.append(f"| {inst} | {len(rs)} | {sum(abs(r['n_err']) <= 0.05 for r in rs)}/{len(rs)} | "
                        f"{int(np.sum(e <= 0.10))}/{len(rs)} | {100 * np.median(e):.1f} % / {100 * e.max():.1f} % | "
                        f"{sum(r['adev_err_short'] <= 0.10 for r in rs)}/{len(rs)} |")
        head.append("")
    if cover:
        head += [f"Coverage of the 95 % intervals over {args.coverage} logs of 20 min of the magnetometer "
                 "`COVERAGE_MAG` (seeds 1000 on, every term visible; "
                 f"{args.bootstrap} bootstrap replicates):", "",
                 "| parameter | true value inside the interval | identifiable |", "|---|---|---|"]
        head += [f"| {p} | {a}/{b} ({100 * a / b:.0f} %) | {c}/{b} |" for p, (a, b, c) in cover.items()] + [""]
    (out / "identification_table.md").write_text("\n".join(head + md))
    raw = []
    for name, idents, truth in cases:
        for ident in idents:
            t = ident.table.copy()
            t.insert(0, "set", name)
            t["true"] = [float(truth[i][dict(PARAMETERS)[p]]["xyz".index(a)])
                         for i, a, p in zip(t["instrument"], t["axis"], t["parameter"])]
            raw.append(t)
    pd.concat(raw).to_csv(out / "identification_table.csv", index=False)
    plot_identified(cases, out / "allan_identified", formats=("png",))
    print(f"wrote {out / 'identification_table.md'} and {out / 'allan_identified.png'} in {elapsed:.0f} s")


if __name__ == "__main__":
    main()
