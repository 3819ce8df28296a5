"""Dask clusters for sweeps: a local one of single-threaded workers, or one by address."""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import os

from coverage_opt.environment import MAX_SECONDS, env_number
from coverage_opt.errors import CoverageOptError
from coverage_opt.interrupts import deferred_signals
from coverage_opt.sweep.worker import THREAD_VARS, error_text
from coverage_opt.validation import check_int

__all__ = ["WORKER_ENV", "local_cluster", "connect", "CONNECT_TIMEOUT_S", "quiet_shutdown"]

#: Environment of the worker processes that :func:`local_cluster` starts.
WORKER_ENV = {
    **{v: "1" for v in THREAD_VARS},
    # dask's nannies set MALLOC_TRIM_THRESHOLD_=65536, so glibc hands every freed
    # numpy temporary of an instance build back to the OS and faults it in again:
    # 1.7x slower tasks, measured here. Keep freed memory up to these sizes instead.
    "MALLOC_TRIM_THRESHOLD_": str(128 << 20),
    "MALLOC_MMAP_THRESHOLD_": str(32 << 20),
}
#: Seconds to reach a scheduler given by address (``COVERAGE_OPT_CONNECT_TIMEOUT``
#: overrides it).
CONNECT_TIMEOUT_S = 10.0


def connect(address):
    """A ``distributed.Client`` of the scheduler at ``address``, or a one-line error.

    Waits :data:`CONNECT_TIMEOUT_S` seconds (or ``COVERAGE_OPT_CONNECT_TIMEOUT``).

    Parameters
    ----------
    address : str or path-like
        The scheduler's address, e.g. ``"tcp://10.0.0.5:8786"``.

    Returns
    -------
    distributed.Client
        A client that is not made the default one.

    Raises
    ------
    CoverageOptError
        When dask.distributed is missing or the scheduler cannot be reached.
    """
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - dask is a declared extra
        raise CoverageOptError(f"scheduler=... needs dask.distributed ({exc})") from None
    timeout = env_number("COVERAGE_OPT_CONNECT_TIMEOUT", maximum=MAX_SECONDS) \
        or CONNECT_TIMEOUT_S
    try:
        return Client(str(address), set_as_default=False, timeout=f"{timeout}s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise CoverageOptError(f"cannot reach the dask scheduler at {str(address)!r}: "
                               f"{error_text(exc)}") from None


def max_local_workers() -> int:
    """The most worker processes :func:`local_cluster` starts: 8 per core (at least 64).

    Each worker process takes about 100 MiB before any task; far more than the cores
    only costs memory (a huge count ran out of it before naming the flag).

    Returns
    -------
    int
        The limit.
    """
    return max(64, 8 * (os.cpu_count() or 1))


def local_cluster(n_workers: int, **kwargs):
    """A ``LocalCluster`` of single-threaded worker processes set up for sweeps.

    ``LocalCluster(n_workers, threads_per_worker=1, processes=True)`` with the
    dashboard on a free port when bokeh is installed, quiet logs, and
    :data:`WORKER_ENV` in the workers' environment from their start (glibc and BLAS
    read it before any Python code runs).

    Parameters
    ----------
    n_workers : int
        Worker processes (>= 1).
    **kwargs
        Further ``LocalCluster`` arguments.

    Returns
    -------
    distributed.LocalCluster
        The started cluster; the caller closes it.
    """
    import dask
    from distributed import LocalCluster

    check_int(n_workers, "workers", min=1, max=max_local_workers())
    n_workers = int(n_workers)
    # The scheduler's HTTP server always starts; a free port spares the warning when
    # 8787 is taken by another cluster. The dashboard needs bokeh (the [dask] extra
    # brings it); without it, none.
    has_bokeh = importlib.util.find_spec("bokeh") is not None
    opts = dict(threads_per_worker=1, processes=True, dashboard_address=":0",
                scheduler_kwargs={"dashboard": has_bokeh}, silence_logs=logging.ERROR)
    opts.update(kwargs)
    # Nannies copy pre-spawn-environ into os.environ before they spawn, and prefer a
    # value already in os.environ (left there by an earlier cluster) to the config's.
    saved = {k: os.environ.get(k) for k in WORKER_ENV}
    os.environ.update(WORKER_ENV)
    try:
        env = {**dask.config.get("distributed.nanny.pre-spawn-environ", {}), **WORKER_ENV}
        # The workers' statistical profiler samples every stack every 10 ms: time the
        # solvers would otherwise get (it feeds a dashboard a sweep does not show).
        with dask.config.set({"distributed.nanny.pre-spawn-environ": env,
                              "distributed.worker.profile.enabled": False}):
            before = _clusters()
            cluster = None
            try:
                # a signal during the start waits until the cluster is up (a second or
                # two): cut short, distributed leaves tracebacks of half-started nannies
                # and of its atexit hook, and processes spawned half-way
                with deferred_signals():
                    cluster = LocalCluster(n_workers=n_workers, **opts)
                return cluster
            except KeyboardInterrupt:  # held back until the start was done
                quiet_shutdown()
                if cluster is not None:
                    with deferred_signals(), contextlib.suppress(Exception):
                        cluster.close()
                _abandon(_clusters() - before)
                raise
            except BaseException:  # a failure half-way through the start
                _abandon(_clusters() - before)
                raise
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _clusters() -> set:
    """The clusters of this process that distributed will close at exit."""
    from distributed.deploy.spec import SpecCluster

    return set(SpecCluster._instances)


def _abandon(clusters) -> None:
    """Close clusters whose start was cut short, quietly, and end their processes.

    distributed closes every cluster it knows at exit and prints a traceback for one
    that never finished starting (a worker still in ``Status.init``); such a cluster is
    closed here, taken off that list, and its worker processes are ended.

    Parameters
    ----------
    clusters : iterable of distributed.SpecCluster
        The clusters created by the start that failed.
    """
    from distributed.deploy.spec import SpecCluster

    quiet_shutdown()
    with deferred_signals():
        # first the processes: one spawned half-way (its parent interrupted while
        # handing it its start data) is no Process object yet, and would print an
        # EOFError traceback once the parent is gone
        _end_children()
        for c in clusters:
            with contextlib.suppress(BaseException):
                c.close(timeout=5)
            with contextlib.suppress(BaseException):
                c.shutdown_on_close = False
            SpecCluster._instances.discard(c)


def quiet_shutdown() -> None:
    """Silence the logs of distributed, tornado and asyncio for the rest of the process.

    Called when a sweep is interrupted: closing a cluster half-way through its start
    (or through a task) logs tracebacks of nannies that could not register and of
    futures nobody waits for any more, and multiprocessing warns of semaphores its
    killed workers held; none of it is news to the user, who gets the command's one
    line. Warnings are silenced too.
    """
    import warnings

    logging.disable(logging.CRITICAL)
    warnings.filterwarnings("ignore")  # the resource tracker's "leaked semaphore" notes


def _end_children(patience: float = 5.0) -> None:
    """Kill this process's child processes (the cluster's), except the resource tracker.

    Parameters
    ----------
    patience : float
        Seconds to wait for them to be gone.
    """
    import signal
    import time

    kids: set[int] = set()
    try:
        for t in os.listdir("/proc/self/task"):
            with contextlib.suppress(OSError, ValueError):
                with open(f"/proc/self/task/{t}/children") as fh:
                    kids.update(int(x) for x in fh.read().split())
    except OSError:  # no /proc: the Process objects multiprocessing knows
        import multiprocessing

        kids = {c.pid for c in multiprocessing.active_children() if c.pid}
    from multiprocessing import resource_tracker

    tracker = getattr(getattr(resource_tracker, "_resource_tracker", None), "_pid", None)
    kids.discard(tracker)  # type: ignore[arg-type]
    for pid in list(kids):
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as fh:
                if b"resource_tracker" in fh.read():
                    kids.discard(pid)  # it cleans up after the others; it ends by itself
                    continue
        except OSError:
            pass
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
    end = time.monotonic() + patience
    while kids and time.monotonic() < end:
        for pid in list(kids):
            try:
                done, _ = os.waitpid(pid, os.WNOHANG)
            except ChildProcessError:
                done = pid  # reaped elsewhere (multiprocessing)
            if done:
                kids.discard(pid)
        if kids:
            time.sleep(0.01)
