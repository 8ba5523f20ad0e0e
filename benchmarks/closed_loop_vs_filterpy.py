"""Cost of one 100 Hz closed-loop step (truth, sensors, GNC and the filter) against filterpy's UKF step alone.

    python3 benchmarks/closed_loop_vs_filterpy.py [--repeats 5] [--filterpy-steps 300]

Ours: one closed-loop evaluation of the nominal tuning (the three built-in missions, one thread,
``nanoauv.evaluate``), timed in process CPU time and divided by the number of 100 Hz steps the
missions took (``sim_time_s / dt``); best of ``--repeats``. Each step integrates the truth (RK4
of the Fossen model), samples the sensors, runs the filter (time update, magnetometer or AHRS
update every step, depth at 2 Hz and USBL at 1 Hz), the planner, ALOS guidance and LQR control.

filterpy: ``filterpy.kalman.UnscentedKalmanFilter`` on the same 15-state strapdown problem as the
SINS filter (body velocity, attitude as a rotation vector, accelerometer and gyro biases, NED
position; ``MerweScaledSigmaPoints(15, alpha=1, beta=2, kappa=0)``, 31 sigma points, the paper's
UT), one ``predict()`` with the explicit-Euler strapdown model in numpy and one ``update()`` with
the magnetometer model per step: the filter step alone, without truth, sensors or GNC. Timed in
process CPU time over ``--filterpy-steps`` steps, best of ``--repeats``.

Prints both per-step times and the ratio (issue 15: at least 300x). filterpy is in the ``bench``
extra (``pip install .[bench]``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

DT = 0.01
G = 9.81
FIELD_N = np.array([17983.6e-9, -4755.4e-9, -32898.3e-9])


def _rot(v: np.ndarray) -> np.ndarray:
    """C_b^n of a rotation vector (Rodrigues)."""
    a = float(np.linalg.norm(v))
    k = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    if a < 1e-12:
        return np.eye(3) + k
    k /= a
    return np.eye(3) + np.sin(a) * k + (1.0 - np.cos(a)) * (k @ k)


def _rotvec(c: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix."""
    ang = np.arccos(np.clip((np.trace(c) - 1.0) / 2.0, -1.0, 1.0))
    w = np.array([c[2, 1] - c[1, 2], c[0, 2] - c[2, 0], c[1, 0] - c[0, 1]])
    return w * (0.5 if ang < 1e-9 else ang / (2.0 * np.sin(ang)))


def filterpy_step_s(steps: int, repeats: int) -> float:
    """Best CPU time of one filterpy UKF predict + magnetometer update (s)."""
    from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

    f_b = np.array([0.0, 0.0, -G])
    w_b = np.array([0.0, 0.0, 0.02])

    def fx(x: np.ndarray, dt: float) -> np.ndarray:
        nu1, att, ba, bg, pos = x[0:3], x[3:6], x[6:9], x[9:12], x[12:15]
        c = _rot(att)
        w = w_b - bg
        g_b = c.T @ np.array([0.0, 0.0, G])
        out = x.copy()
        out[0:3] = nu1 + (f_b - ba + g_b - np.cross(w, nu1)) * dt
        out[3:6] = _rotvec(c @ _rot(w * dt))
        out[12:15] = pos + c @ nu1 * dt
        return out

    def hx(x: np.ndarray) -> np.ndarray:
        return _rot(x[3:6]).T @ FIELD_N

    best = float("inf")
    for _ in range(repeats):
        pts = MerweScaledSigmaPoints(15, alpha=1.0, beta=2.0, kappa=0.0)
        ukf = UnscentedKalmanFilter(dim_x=15, dim_z=3, dt=DT, hx=hx, fx=fx, points=pts)
        ukf.x = np.zeros(15)
        ukf.x[0] = 0.5
        ukf.P = np.diag([0.01] * 3 + [1e-3] * 3 + [1e-4] * 3 + [1e-6] * 3 + [1.0] * 3)
        ukf.Q = np.eye(15) * 1e-8
        ukf.R = np.eye(3) * (1e-7) ** 2
        z = hx(ukf.x)
        t0 = time.process_time()
        for _ in range(steps):
            ukf.predict()
            ukf.update(z)
        best = min(best, (time.process_time() - t0) / steps)
    return best


def ours_step_s(flt: str, repeats: int) -> tuple[float, float]:
    """Best CPU time of one closed-loop 100 Hz step (s) and the steps of one evaluation."""
    import nanoauv

    best, steps = float("inf"), 0.0
    for _ in range(repeats):
        t0 = time.process_time()
        df = nanoauv.evaluate(np.zeros(5), filter=flt, loop="closed", threads=1)
        cpu = time.process_time() - t0
        steps = float(df["sim_time_s"].sum()) / DT
        best = min(best, cpu / steps)
    return best, steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5, help="repetitions, best taken (default 5)")
    ap.add_argument("--filterpy-steps", type=int, default=300, help="filterpy steps per repetition (default 300)")
    args = ap.parse_args()
    from threadpoolctl import threadpool_limits

    # one BLAS thread: filterpy's small matrices gain nothing from more, and idle BLAS threads
    # spinning would count in the process CPU time
    threadpool_limits(limits=1)
    fp = filterpy_step_s(args.filterpy_steps, args.repeats)
    print(f"filterpy UKF step (15 states, predict + MAG update, CPU): {fp * 1e6:9.1f} us")
    import nanoauv

    for flt in ("sins", "hmm"):
        if flt not in nanoauv.FILTERS:
            continue
        s, n = ours_step_s(flt, args.repeats)
        print(f"nanoauv {flt} closed-loop step (truth + sensors + GNC + filter, CPU, {n:.0f} steps): "
              f"{s * 1e6:6.2f} us   filterpy / ours = {fp / s:6.0f}x")


if __name__ == "__main__":
    main()
