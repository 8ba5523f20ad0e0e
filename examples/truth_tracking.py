"""Closed-loop GNC on ground-truth navigation: every built-in trajectory, seeds 0-9.

    python examples/truth_tracking.py

Current, sensor noise and model mismatch are on (each seed draws its own); the table shows
whether each mission reached its goal (10 m) and the maximum / RMS distance of the true position
from the reference path.
"""

from __future__ import annotations

import numpy as np

import nanoauv


def main() -> None:
    print(f"{'trajectory':10} {'goals':>6} {'max err (m)':>12} {'worst seed':>10} {'RMS err (m)':>12} {'duration (s)':>13}")
    for name in nanoauv.TRAJECTORIES:
        rows = [nanoauv.simulate(name, seed=s).summary for s in range(10)]
        mx = np.array([r["max_tracking_error_m"] for r in rows])
        rms = np.array([r["rms_tracking_error_m"] for r in rows])
        goals = sum(r["goal_reached"] for r in rows)
        dur = np.mean([r["sim_time_s"] for r in rows])
        print(f"{name:10} {goals:3d}/10 {mx.max():12.3f} {int(mx.argmax()):10d} {rms.mean():12.3f} {dur:13.0f}")


if __name__ == "__main__":
    main()
