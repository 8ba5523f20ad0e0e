"""Replay speed: one filter over a logged mission, per filter (nanoauv.replay, open loop).

    python benchmarks/replay_speed.py            # the lawnmower mission (about 456 s, 45,600 IMU samples)

Prints, per filter, the wall time of the replay (best of 5, in-memory DataFrames, with the
reference), the time per IMU sample, and the real-time factor; and the time to read the same
log from a ROS 2 bag. Single-threaded (a replay is one sequential filter).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import nanoauv


def best_of(n: int, f) -> float:
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        out.append(time.perf_counter() - t0)
    return min(out)


def main() -> None:
    print("| filter | samples | replay (s) | per IMU sample (µs) | real-time factor | bag read (s) |")
    print("|---|---|---|---|---|---|")
    for flt in nanoauv.FILTERS:
        run = nanoauv.simulate("lawnmower", navigation=flt, loop="open", seed=1)
        streams = {k: getattr(run, k) for k in ("imu", "mag", "depth", "usbl", "control")}
        wall = best_of(5, lambda s=streams, f=flt, r=run: nanoauv.replay(s, filter=f, reference=r.truth))
        with tempfile.TemporaryDirectory() as d:
            bag = nanoauv.export_rosbag(run, Path(d) / "bag")
            read = best_of(1, lambda b=bag: nanoauv.read_rosbag(b))
        n = len(run.imu)
        print(f"| {flt} | {n} | {wall:.3f} | {wall / n * 1e6:.2f} | {run.summary['sim_time_s'] / wall:.0f} | {read:.2f} |")


if __name__ == "__main__":
    main()
