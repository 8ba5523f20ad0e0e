"""Ctrl-C (SIGINT) interrupts a long batch: the GIL is released and the core is cancelled."""

import signal
import subprocess
import sys
import textwrap
import time

SCRIPT = textwrap.dedent(
    """
    import sys, time, numpy as np, nanoauv
    print("started", flush=True)
    t0 = time.perf_counter()
    try:
        nanoauv.evaluate(np.zeros((64, 5)), filter="hmm", loop="closed", threads=1)
    except KeyboardInterrupt:
        print(f"interrupted after {time.perf_counter() - t0:.2f} s", flush=True)
        sys.exit(42)
    print("finished", flush=True)
    """
)


def test_sigint_stops_a_long_batch_quickly():
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "started"
    time.sleep(1.5)  # well inside the batch (64 x 3 closed-loop HMM missions take minutes)
    t_sig = time.monotonic()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    waited = time.monotonic() - t_sig
    assert proc.returncode == 42, (out, err)
    assert "interrupted" in out
    assert waited < 5.0, waited
