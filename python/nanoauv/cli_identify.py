"""``nanoauv identify LOG --sensor imu|mag [--out DIR]``: the sensor-identification subcommand of
:mod:`nanoauv.cli`. It only parses and calls :func:`nanoauv.identify`::

    nanoauv simulate static --duration 7200 --out run          # a 2 h static log (run/imu.csv, run/mag.csv)
    nanoauv identify run/imu.csv --sensor imu --out ident      # table on stdout; ident/identified.toml,
                                                               # ident/identification.csv, ident/allan.png
    nanoauv simulate static --duration 600 --config ident/identified.toml   # simulate with the fit
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["add_identify_parser", "cmd_identify"]


def _seconds(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {s!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds > 0, got {s!r}")
    return v


def _count(s: str) -> int:
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {s!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {s!r}")
    return v


def add_identify_parser(sub: Any, formatter: Any) -> None:
    """Add the ``identify`` subcommand to the ``nanoauv`` subparsers ``sub``."""
    from .names import SENSORS

    text = ("fit the sensor error model (N, B, K, T_c per axis) to the Allan deviation of a static log; "
            "print the table, write a config fragment and the figure")
    p = sub.add_parser("identify", help=text, description=text + ". " + __doc__.split("::")[1].rstrip(),
                       formatter_class=formatter)
    # the options every other command has do not apply here; main() reads them
    p.set_defaults(func=cmd_identify, config=None, profile=None, workers=None, executor="inprocess", scheduler=None,
                   no_progress=True)
    p.add_argument("log", metavar="LOG",
                   help="the static log: a CSV or Parquet file with the columns of Run.imu (t, fx, fy, fz, wx, wy, "
                        "wz) or Run.mag (t, mx, my, mz), SI units, as `nanoauv simulate --out` writes them")
    p.add_argument("--sensor", choices=SENSORS, required=True, help="imu (accelerometer and gyroscope) or mag")
    p.add_argument("--out", metavar="DIR",
                   help="write DIR/identified.toml (config fragment), DIR/identification.csv and DIR/allan.<format> "
                        "(default: print the table only)")
    p.add_argument("--bootstrap", type=_count, default=50, metavar="N",
                   help="parametric-bootstrap replicates calibrating the intervals, 0 = uncalibrated (optimistic); "
                        "about 0.15 s each per axis of a 2 h log at 100 Hz")
    p.add_argument("--seed", type=_count, default=0, help="seed of the bootstrap replicates")
    p.add_argument("--tau-min", type=_seconds, default=0.1, metavar="S", help="shortest averaging time fitted, s")
    p.add_argument("--tau-max", type=_seconds, metavar="S",
                   help="longest averaging time fitted, s (default: a tenth of the log)")
    p.add_argument("--formats", nargs="+", choices=("png", "pdf", "svg"), default=["png"],
                   help="figure formats for --out")


def _shown(df: pd.DataFrame) -> pd.DataFrame:
    out = df[["instrument", "axis", "parameter", "value", "ci_low", "ci_high", "unit", "identifiable", "note"]].copy()
    for c in ("value", "ci_low", "ci_high"):
        out[c] = out[c].map(lambda v: f"{v:.4g}")
    out["identifiable"] = out["identifiable"].map({True: "yes", False: "no"})
    return out


def cmd_identify(args: argparse.Namespace, settings: Any) -> int:
    import pandas as pd

    from .cli import CliError
    from .identification import identify
    from .tables import write_table

    if args.out is None and args.formats != ["png"]:
        raise CliError("--formats does nothing without --out DIR")
    ident = identify(args.log, sensor=args.sensor, tau_min=args.tau_min, tau_max=args.tau_max,
                     bootstrap=args.bootstrap, seed=args.seed)
    with pd.option_context("display.width", 250, "display.max_columns", 20, "display.max_colwidth", 80):
        print(_shown(ident.table).to_string(index=False))
    if args.out is not None:
        from .plots_identify import plot_identification

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "identified.toml").write_text(ident.to_toml())
        write_table(ident.table, out / "identification.csv")
        plot_identification(ident, out / "allan", formats=args.formats)
        print(f"wrote {out / 'identified.toml'}, {out / 'identification.csv'}, "
              + ", ".join(str(out / f"allan.{f}") for f in args.formats))
    return 0
