"""One BLAS thread limit shared by every thread of the process (:func:`blas_limited`).

``threadpoolctl.threadpool_limits`` changes a process-wide setting (OpenBLAS has one thread count)
and restores, on exit, what it found on entry. Two threads entering and leaving it in an
interleaved way (two studies asking at once, :mod:`nanoauv.study_pool`) would undo each other's
limit: thread B's dense algebra would run with the default thread count after thread A left, so
its results would depend on the timing of the other thread, and B's exit would leave the limit
behind for good. :func:`blas_limited` counts its users instead: the first one in sets the limit,
the last one out restores the original, and those in between share it.

``threadpoolctl`` (3.8) also lets only one "controlling" thread change OpenBLAS's process-wide
limit (the first one to try; the others silently change nothing), so a study asking in a worker
thread would run its algebra with every BLAS thread after the main thread had set a limit once.
Since every change here is made under one lock, the controlling thread is released before and
after each change, so the change takes effect from whichever thread makes it.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

_lock = threading.Lock()
_users = 0
_limiter: Any = None
#: ``threadpoolctl.ThreadpoolController``, built once: ``threadpool_limits`` would scan the loaded
#: libraries on every entry (about 10 ms, a quarter of a BO proposal).
_controller: Any = None


def _release_control() -> None:
    """Let the next thread change OpenBLAS's limit (a no-op for a threadpoolctl without the
    controlling-thread rule)."""
    import threadpoolctl

    release = getattr(getattr(threadpoolctl, "OpenBLASController", None), "clear_controlling_thread", None)
    if release is not None:
        release(force=True)


@contextmanager
def blas_limited(threads: int) -> Iterator[None]:
    """Run the block with at most ``threads`` BLAS threads, however many threads of the process
    are inside such a block at the same time.

    Parameters
    ----------
    threads : int
        BLAS threads (>= 1). While another thread is inside a block, a new one shares the limit
        in force (that of the first one in); the optimisers all ask for 1 by default.

    Returns
    -------
    context manager
        Entering sets the limit (for the first user), leaving restores the original limits (for
        the last one).

    Examples
    --------
    >>> with blas_limited(1):
    ...     pass
    """
    global _users, _limiter, _controller
    with _lock:
        if _users == 0:
            if _controller is None:
                from threadpoolctl import ThreadpoolController

                _controller = ThreadpoolController()
            _release_control()
            _limiter = _controller.limit(limits=int(threads), user_api="blas")
            _release_control()
        _users += 1
    try:
        yield
    finally:
        with _lock:
            _users -= 1
            if _users == 0:
                _release_control()
                _limiter.restore_original_limits()
                _release_control()
                _limiter = None
