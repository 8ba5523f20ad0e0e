"""Executors for batches of closed/open-loop runs: in-process (rayon threads) or a Dask cluster.

An executor has ``run_jobs(a, job_p, job_t, job_s, *, progress, **kw) -> dict`` with the same
return value as ``nanoauv._core.evaluate`` (one entry per job, in job order: numpy arrays, and
``crash_reason`` as a list). Pass one to :func:`nanoauv.evaluate`, :func:`nanoauv.objective` or
:func:`nanoauv.montecarlo.monte_carlo` as ``executor=``::

    >>> from nanoauv.executors import DaskExecutor
    >>> with DaskExecutor(n_workers=2) as ex:                      # doctest: +SKIP
    ...     df = nanoauv.evaluate([0, 0, 0, 0, 0], filter="sins", loop="open", executor=ex)

Dask workers receive plain data only (the parameter matrix as a numpy array, job lists, the
configuration as a JSON string) and call the native core themselves, since pyo3 objects do not
pickle. Each run depends only on its (parameters, trajectory, seed) job, so the result is the
same, bit for bit, whatever the executor, chunking and worker count.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from distributed import Client, LocalCluster

__all__ = ["Executor", "InProcessExecutor", "DaskExecutor", "SchedulerError", "get_executor", "merge_results",
           "EXECUTORS", "CONNECT_TIMEOUT_S"]

EXECUTORS = ("inprocess", "dask")
#: Seconds :class:`DaskExecutor` waits for a running scheduler to answer (distributed's own
#: default is 30 s). An address where nothing listens fails at once (connection refused).
CONNECT_TIMEOUT_S = 10.0
_DEFAULT_PORT = 8786  # distributed's scheduler port

_E = TypeVar("_E", bound="_Base")


class SchedulerError(ConnectionError):
    """No Dask scheduler at the given address (not an address, unknown host, connection refused,
    or no answer within the connect timeout). The message names the address."""


def _probe(address: str, timeout_s: float) -> None:
    """Ask the server at ``address`` who it is (distributed's ``identity`` message), all within
    ``timeout_s``; :class:`SchedulerError` unless a Dask scheduler answers.

    ``distributed.Client`` would retry a refused connection until its timeout, and wait without
    limit for the handshake of a server that does not speak Dask (an HTTP server, say), so the
    address is checked first, on a private event loop in a helper thread.
    """
    import asyncio
    import threading

    from distributed.comm import connect

    async def identity() -> Any:
        comm = await connect(address, timeout=timeout_s)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    outcome: dict[str, Any] = {}

    def run() -> None:
        try:
            outcome["reply"] = asyncio.run(asyncio.wait_for(identity(), timeout_s))
        except BaseException as e:  # reported below, in the caller's thread
            outcome["error"] = e

    thread = threading.Thread(target=run, name="nanoauv-dask-probe", daemon=True)
    thread.start()
    thread.join(timeout_s + 5.0)
    err = outcome.get("error")
    reply = outcome.get("reply")
    if thread.is_alive() or isinstance(err, (TimeoutError, asyncio.TimeoutError)):
        raise SchedulerError(f"{address!r}: no Dask scheduler answered within {timeout_s:g} s")
    if err is not None:
        raise SchedulerError(f"{address!r}: no Dask scheduler there ({type(err).__name__}: {err})")
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        raise SchedulerError(f"{address!r}: what answers there is not a Dask scheduler")


def _connect_client(address: str, timeout_s: float) -> Client:
    """A client of the scheduler at ``address``; :class:`SchedulerError` if there is none (not an
    address, unknown host, connection refused, no answer or not a Dask scheduler within
    ``timeout_s``)."""
    import socket

    from distributed import Client
    from distributed.comm import parse_address, parse_host_port
    from distributed.comm.registry import get_backend

    try:
        protocol, loc = parse_address(address)
        get_backend(protocol)
        host_port = parse_host_port(loc, _DEFAULT_PORT) if protocol in ("tcp", "tls") else None
    except (ValueError, TypeError) as e:
        raise SchedulerError(f"{address!r} is not a Dask scheduler address such as 'tcp://127.0.0.1:8786' "
                             f"({e})") from None
    if host_port is not None:  # fail at once where nothing listens
        try:
            socket.create_connection(host_port, timeout=timeout_s).close()
        except socket.gaierror as e:
            raise SchedulerError(f"{address!r}: unknown host {host_port[0]!r} ({e.strerror or e})") from None
        except ConnectionRefusedError:
            raise SchedulerError(f"{address!r}: no Dask scheduler there (connection refused)") from None
        except OSError as e:  # includes the socket timeout
            why = f"no answer within {timeout_s:g} s" if isinstance(e, TimeoutError) else (e.strerror or str(e))
            raise SchedulerError(f"{address!r}: cannot reach the Dask scheduler ({why})") from None
    _probe(address, timeout_s)
    try:
        return Client(address, timeout=timeout_s)
    except (OSError, TimeoutError) as e:
        raise SchedulerError(f"{address!r}: no Dask scheduler answered within {timeout_s:g} s ({e})") from None


class Executor(Protocol):
    """What ``executor=`` must provide: ``run_jobs`` with the return value of ``_core.evaluate``."""

    def run_jobs(self, a: npt.ArrayLike, job_p: Sequence[int], job_t: Sequence[str], job_s: Sequence[int], *,
                 progress: bool = False, **kw: Any) -> dict[str, Any]: ...


def merge_results(parts: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Concatenate per-chunk results of ``_core.evaluate`` (given in job order)."""
    if not parts:
        raise ValueError("merge_results needs at least one chunk")
    merged: dict[str, Any] = {}
    for k in parts[0]:
        if k == "crash_reason":
            merged[k] = [x for p in parts for x in p[k]]
        else:
            merged[k] = np.concatenate([np.asarray(p[k]) for p in parts])
    return merged


def _check_threads(name: str, threads: Any) -> int | None:
    if threads is None:
        return None
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise ValueError(f"{name} must be None or an integer >= 1, got {threads!r}")
    return int(threads)


def _evaluate_chunk(a: np.ndarray, job_p: list[int], job_t: list[str], job_s: list[int],
                    kw: dict[str, Any]) -> dict[str, Any]:
    """Worker side: plain data in, plain data (numpy arrays, lists) out."""
    from nanoauv import _core

    out: dict[str, Any] = dict(
        _core.evaluate(np.ascontiguousarray(a, dtype=float), list(job_p), list(job_t), list(job_s), **kw))
    return {k: (list(v) if k == "crash_reason" else np.asarray(v)) for k, v in out.items()}


def _chunks(n: int, size: int) -> list[tuple[int, int]]:
    return [(lo, min(n, lo + size)) for lo in range(0, n, size)]


class _Base:
    def close(self) -> None:  # pragma: no cover - trivial
        pass

    def __enter__(self: _E) -> _E:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class InProcessExecutor(_Base):
    """Runs the jobs in this process on ``threads`` rayon threads (None = the caller's / all cores)."""

    name = "inprocess"

    def __init__(self, threads: int | None = None) -> None:
        self.threads = _check_threads("threads", threads)

    def run_jobs(self, a: npt.ArrayLike, job_p: Sequence[int], job_t: Sequence[str], job_s: Sequence[int], *,
                 progress: bool = False, **kw: Any) -> dict[str, Any]:
        from ._api import _run_jobs

        if self.threads is not None:
            kw["threads"] = self.threads
        return _run_jobs(np.ascontiguousarray(a, dtype=float), list(job_p), list(job_t), list(job_s),
                         progress=progress, executor=None, **kw)

    def __repr__(self) -> str:
        return f"InProcessExecutor(threads={self.threads})"


class DaskExecutor(_Base):
    """Runs the jobs on a Dask ``distributed`` cluster.

    Parameters
    ----------
    scheduler:
        Address of a running scheduler (``"tcp://host:8786"``); None starts a ``LocalCluster``
        on the loopback interface with ``n_workers`` workers (closed by :meth:`close`).
    n_workers:
        Workers of the local cluster (ignored with ``scheduler``).
    chunk_size:
        Jobs per task (None = spread the batch evenly over twice the number of worker threads).
    processes:
        Local cluster only: worker processes (True) or threads in this process (False; the core
        releases the GIL, so threads run in parallel too and start much faster).
    threads_per_task:
        rayon threads inside each task (None = the ``threads`` passed to ``run_jobs``, else 1, since
        the cluster already runs one task per worker thread).
    connect_timeout_s:
        With ``scheduler``: seconds to wait for it to answer (:data:`CONNECT_TIMEOUT_S`); an
        unreachable scheduler raises :class:`SchedulerError`.
    """

    name = "dask"
    client: Client | None
    _cluster: LocalCluster | None

    def __init__(self, scheduler: str | None = None, n_workers: int = 2, chunk_size: int | None = None, *,
                 processes: bool = True, threads_per_task: int | None = None,
                 connect_timeout_s: float = CONNECT_TIMEOUT_S) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError(
                "the Dask executor needs the optional dependency `distributed`: pip install .[dask] "
                "(or pip install 'nanoauv[dask]')"
            ) from e
        n_workers = _check_threads("n_workers", n_workers) or 2
        if chunk_size is not None and (isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer))
                                       or chunk_size < 1):
            raise ValueError(f"chunk_size must be None or an integer >= 1, got {chunk_size!r}")
        self.chunk_size = None if chunk_size is None else int(chunk_size)
        self.threads_per_task = _check_threads("threads_per_task", threads_per_task)
        self.scheduler = scheduler
        self._cluster = None
        if scheduler is None:
            self._cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=processes,
                                         host="127.0.0.1", protocol="tcp://",
                                         dashboard_address="127.0.0.1:0")
            self.client = Client(self._cluster)
        else:
            if not isinstance(scheduler, str) or not scheduler:
                raise ValueError(f"scheduler must be an address such as 'tcp://127.0.0.1:8786', got {scheduler!r}")
            if isinstance(connect_timeout_s, bool) or not isinstance(connect_timeout_s, (int, float)) \
                    or not math.isfinite(connect_timeout_s) or connect_timeout_s <= 0:
                raise ValueError(f"connect_timeout_s must be a finite number > 0 s, got {connect_timeout_s!r}")
            self.client = _connect_client(scheduler, float(connect_timeout_s))

    def _live_client(self) -> Client:
        if self.client is None:
            raise RuntimeError("this DaskExecutor is closed")
        return self.client

    def _n_threads(self) -> int:
        try:
            return max(1, sum(self._live_client().nthreads().values()))
        except Exception:  # pragma: no cover - defensive
            return 2

    def run_jobs(self, a: npt.ArrayLike, job_p: Sequence[int], job_t: Sequence[str], job_s: Sequence[int], *,
                 progress: bool = False, **kw: Any) -> dict[str, Any]:
        from distributed import as_completed

        n = len(job_p)
        if not (len(job_t) == len(job_s) == n) or n == 0:
            raise ValueError("job_p, job_t and job_s must be non-empty and of equal length")
        kw = dict(kw)
        kw["threads"] = self.threads_per_task or kw.get("threads") or 1
        size = self.chunk_size or max(1, math.ceil(n / (2 * self._n_threads())))
        a = np.ascontiguousarray(a, dtype=float)
        job_p = [int(x) for x in job_p]
        job_t = [str(x) for x in job_t]
        job_s = [int(x) for x in job_s]
        bounds = _chunks(n, size)
        client = self._live_client()
        futures = [
            client.submit(_evaluate_chunk, a, job_p[lo:hi], job_t[lo:hi], job_s[lo:hi], kw, pure=False)
            for lo, hi in bounds
        ]
        index = {f.key: i for i, f in enumerate(futures)}
        parts: list[dict[str, Any] | None] = [None] * len(futures)
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=n, desc="evaluate (dask)", unit="run")
        try:
            for fut in as_completed(futures):
                i = index[fut.key]
                parts[i] = fut.result()
                if bar is not None:
                    lo, hi = bounds[i]
                    bar.update(hi - lo)
        finally:
            if bar is not None:
                bar.close()
        return merge_results([p for p in parts if p is not None])

    def close(self) -> None:
        client, cluster = getattr(self, "client", None), self._cluster
        self.client = None
        self._cluster = None
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()

    def __repr__(self) -> str:
        where = self.scheduler or "LocalCluster(127.0.0.1)"
        return f"DaskExecutor({where!r}, chunk_size={self.chunk_size})"


def get_executor(name: str | None, scheduler: str | None = None,
                 workers: int | None = None) -> InProcessExecutor | DaskExecutor:
    """``"inprocess"`` (``workers`` = rayon threads) or ``"dask"`` (``workers`` = local workers, or
    the running cluster at ``scheduler``)."""
    if name is None or name == "inprocess":
        if scheduler is not None:
            raise ValueError("--scheduler needs --executor dask")
        return InProcessExecutor(threads=workers)
    if name == "dask":
        return DaskExecutor(scheduler=scheduler, n_workers=workers or 2)
    raise ValueError(f"executor must be one of {', '.join(map(repr, EXECUTORS))}; got {name!r}")
