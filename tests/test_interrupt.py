"""Ctrl-C (SIGINT) interrupts a long batch: the GIL is released and the core is cancelled."""

import signal
import subprocess
import sys
import textwrap
import time

SCRIPT = textwrap.dedent(
    """
    import signal, sys, time, numpy as np, nanoauv
    # As in an interactive shell: a process started in the background by a non-interactive shell
    # inherits SIGINT = ignored, and Python then installs no KeyboardInterrupt handler.
    signal.signal(signal.SIGINT, signal.default_int_handler)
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
    proc.send_signal(signal.SIGINT)
    # The whole batch takes minutes; a cancelled one ends after at most one 1024-step chunk of one
    # mission. The generous timeout only guards against a hang on a loaded machine (no timing claim).
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 42, (out, err)
    assert "interrupted" in out and "finished" not in out
