"""Where the tasks of a sweep run: serially in this process, or on a Dask cluster.

Both back-ends send chunks of tasks to :func:`~coverage_opt.sweep.worker.run_chunk`
and hand each chunk's rows to a ``record`` callback as the chunk finishes. On Dask
each call gets ``retries`` reruns from dask; the tasks of a chunk whose call still
fails (its worker died, the connection was lost) run again at the end, one at a
time and alone on the cluster, each submitted up to :data:`LONE_ATTEMPTS` times
before its row reports the failure.
"""

from __future__ import annotations

import math
import os
import sys

from coverage_opt.sweep.cluster import connect, local_cluster, quiet_shutdown
from coverage_opt.sweep.context import failed_row
from coverage_opt.sweep.worker import error_text, run_chunk
from problems.scenes import Scene

__all__ = ["execute", "run_serial", "run_dask", "auto_chunk_size", "chunks",
           "LONE_ATTEMPTS", "MAX_CHUNK", "CHUNKS_PER_WORKER"]

#: Submissions of a lone task (one running alone on the cluster) whose worker died
#: before it is reported as at fault.
LONE_ATTEMPTS = 3
#: Most tasks in one worker call (the chunk size of a serial sweep).
MAX_CHUNK = 16
#: Chunks per worker that :func:`auto_chunk_size` aims at.
CHUNKS_PER_WORKER = 8

# What the workers run; a seam for tests that need a task to misbehave on a worker.
CHUNK_FN = run_chunk


def chunks(tasks: list, size: int) -> list[list]:
    """``tasks`` cut into consecutive lists of ``size`` (the last one shorter).

    Parameters
    ----------
    tasks : list
        The tasks, in order.
    size : int
        Tasks per chunk (>= 1).

    Returns
    -------
    list of list
        The chunks.

    Examples
    --------
    >>> chunks([1, 2, 3, 4, 5], 2)
    [[1, 2], [3, 4], [5]]
    """
    return [tasks[i:i + size] for i in range(0, len(tasks), size)]


def auto_chunk_size(n_tasks: int, n_workers: int) -> int:
    """Tasks per worker call: about :data:`CHUNKS_PER_WORKER` chunks per worker, at
    most :data:`MAX_CHUNK` tasks.

    About 8 chunks per worker keep the load balanced (the last chunk is the tail that
    one worker runs alone) while a chunk amortises the scheduler round trip, about
    7 ms a call here, over its tasks; the cap keeps the progress bar moving and makes
    a lost worker cost little work.

    Parameters
    ----------
    n_tasks : int
        Tasks to run.
    n_workers : int
        Worker processes of the cluster.

    Returns
    -------
    int
        Tasks per chunk, in ``[1, MAX_CHUNK]``.

    Examples
    --------
    >>> auto_chunk_size(100, 2), auto_chunk_size(10_000, 2), auto_chunk_size(3, 8)
    (7, 16, 1)
    """
    return max(1, min(MAX_CHUNK, math.ceil(n_tasks / max(1, CHUNKS_PER_WORKER * n_workers))))


def run_serial(todo, scene_ref, ctx, chunk_size, record) -> None:
    """Run the tasks in this process, ``chunk_size`` (default :data:`MAX_CHUNK`) at a time.

    Parameters
    ----------
    todo : list of SweepTask
        The tasks to run, sorted by frame.
    scene_ref : SceneSpec or problems.scenes.Scene
        The scene sent to the workers.
    ctx : SweepContext
        What the tasks share.
    chunk_size : int or None
        Tasks per call of :func:`~coverage_opt.sweep.worker.run_chunk`.
    record : callable
        Called with the rows of each finished chunk (a list of dict).
    """
    for chunk in chunks(todo, chunk_size or MAX_CHUNK):
        record(run_chunk(scene_ref, ctx, chunk))


def run_dask(client, todo, scene_ref, ctx, size, retries, record) -> None:
    """Run the tasks on ``client``'s cluster in chunks of ``size``.

    A chunk whose call fails (its worker died, say) is not blamed: every task on a
    dying worker dies with it, whichever task killed it. Once every chunk has
    finished, the tasks of the failed chunks run again one at a time, each alone on
    the cluster, so that a lone task whose worker dies is the one at fault; it gets
    :data:`LONE_ATTEMPTS` submissions before its row reports the failure.

    Parameters
    ----------
    client : distributed.Client
        The client of the cluster.
    todo : list of SweepTask
        The tasks to run, sorted by frame.
    scene_ref : SceneSpec or problems.scenes.Scene
        The scene sent to the workers.
    ctx : SweepContext
        What the tasks share.
    size : int
        Tasks per chunk.
    retries : int
        Reruns dask gives a chunk whose call failed.
    record : callable
        Called with the rows of each finished chunk (a list of dict).
    """
    from distributed import as_completed

    chunk_fn = CHUNK_FN
    ref = client.scatter(scene_ref, broadcast=True) if isinstance(scene_ref, Scene) \
        else scene_ref
    futures = {}
    for chunk in chunks(todo, size):
        fut = client.submit(chunk_fn, ref, ctx, chunk, retries=retries, pure=False)
        futures[fut] = chunk
    again = []
    for fut in as_completed(list(futures), loop=client.loop):
        chunk = futures.pop(fut)
        try:
            record(fut.result())
        except Exception:  # noqa: BLE001 - worker deaths, lost connections
            again.extend(chunk)
        finally:
            fut.release()
    for t in again:
        for attempt in range(1, LONE_ATTEMPTS + 1):
            fut = client.submit(chunk_fn, ref, ctx, [t], retries=retries, pure=False)
            try:
                record(fut.result())
                break
            except Exception as exc:  # noqa: BLE001
                if attempt == LONE_ATTEMPTS:
                    record([failed_row(ctx, t, f"worker: {error_text(exc)}")])
            finally:
                fut.release()


def execute(todo, scene_ref, ctx, workers, scheduler, chunk_size, retries, record,
            log) -> None:
    """Run ``todo`` serially (``workers == 0``), on a local cluster of ``workers``
    processes, or on ``scheduler`` (a ``distributed.Client`` or an address); with
    neither, one worker process per core, or serially for a single task. ``log``
    prints a line (the dashboard's address).

    Parameters
    ----------
    todo : list of SweepTask
        The tasks to run, sorted by frame.
    scene_ref : SceneSpec or problems.scenes.Scene
        The scene sent to the workers.
    ctx : SweepContext
        What the tasks share.
    workers : int or None
        Worker processes of a local cluster to start; 0 runs serially.
    scheduler : distributed.Client or str or None
        An existing cluster, by client or by address.
    chunk_size : int or None
        Tasks per worker call (default :func:`auto_chunk_size`, or :data:`MAX_CHUNK`
        serially).
    retries : int
        Reruns dask gives a chunk whose call failed.
    record : callable
        Called with the rows of each finished chunk (a list of dict).
    log : callable
        ``log(line, file=...)`` prints a line without breaking the progress bar.
    """
    if workers is None and scheduler is None:
        workers = 0 if len(todo) <= 1 else (os.cpu_count() or 1)
    if workers == 0:
        run_serial(todo, scene_ref, ctx, chunk_size, record)
        return

    from distributed import Client

    cluster = client = None
    own = False
    try:
        if scheduler is None:
            cluster = local_cluster(workers)
            client = Client(cluster, set_as_default=False)
            if cluster.scheduler_info.get("services", {}).get("dashboard"):
                # a log line, not progress: shown with or without the bar
                log(f"sweep: dask dashboard at {cluster.dashboard_link}", file=sys.stderr)
            own = True
        elif isinstance(scheduler, Client):
            client = scheduler
        else:
            client = connect(scheduler)
            own = True
        n_workers = max(1, len(client.nthreads()) or (workers or 1))
        run_dask(client, todo, scene_ref, ctx,
                 chunk_size or auto_chunk_size(len(todo), n_workers), retries, record)
    except KeyboardInterrupt:  # SIGINT or SIGTERM: close the cluster without its logs
        quiet_shutdown()
        raise
    finally:
        if own and client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
