"""Resource limits: nesting depth of parsed files and memory of dense arrays.

Readers refuse files nested deeper than :data:`MAX_DEPTH`; builders of dense
``(N_C, N_K, N_P)`` arrays estimate their memory before allocating and refuse, with
the size and what would fit, when it exceeds what this machine (or this process's
``ulimit -v``, or its cgroup) can give.
"""

from __future__ import annotations

import os
import resource
from collections.abc import Collection, Iterable
from typing import Any

from coverage_opt.environment import MAX_MIB, env_number
from coverage_opt.errors import InvalidFileError, ProblemTooLargeError

__all__ = ["MAX_DEPTH", "check_depth", "available_memory", "check_dense_memory",
           "DENSE_COPIES", "memory_override"]

#: Deepest nesting of lists and objects a reader accepts.
MAX_DEPTH = 64
#: Peak memory of building an instance and writing it, in dense float64
#: (N_C, N_K, N_P) arrays: the tensor and the instance's read-only copy while
#: building, then the instance and its non-zeros (20 bytes each) while writing.
#: Measured on 6 x 9 x 300,000 (density 0.75): 4.8 arrays above the baseline.
DENSE_COPIES = 5
#: Builds that need at most this many bytes skip the look at the memory limits (it
#: reads three system files, a tenth of a millisecond, on every frame of a sweep),
#: unless ``COVERAGE_OPT_MEMORY_MB`` is set.
SMALL_BUILD_BYTES = 64 << 20


def check_depth(obj: Any, path: str | os.PathLike[str], limit: int = MAX_DEPTH,
                skip: Collection[str] = ()) -> None:
    """Raise :class:`InvalidFileError` when ``obj`` nests deeper than ``limit``.

    Iterative, so any depth is safe. Top-level keys in ``skip`` are not walked
    (bulk numeric fields that their reader checks by shape).

    Parameters
    ----------
    obj : object
        A parsed JSON value (dicts and lists are walked, anything else is a leaf).
    path : str or Path
        The file, for the message.
    limit : int
        The deepest nesting allowed; the top-level container is level 1.
    skip : collection of str
        Top-level keys of a dict ``obj`` that are not walked.

    Examples
    --------
    >>> check_depth({"a": [[1]]}, "f.json", limit=3)
    >>> check_depth({"a": [[[1]]]}, "f.json", limit=3)
    Traceback (most recent call last):
    ...
    coverage_opt.errors.InvalidFileError: f.json: nested more than 3 levels deep
    """
    stack: list[tuple[Any, int]]
    if isinstance(obj, dict):
        stack = [(v, 2) for k, v in obj.items() if k not in skip]
    elif isinstance(obj, list):
        stack = [(v, 2) for v in obj]
    else:
        return
    while stack:
        v, d = stack.pop()
        children: Iterable[Any]
        if isinstance(v, dict):
            children = v.values()
        elif isinstance(v, list):
            children = v
        else:
            continue
        if d > limit:
            raise InvalidFileError(path, f"nested more than {limit} levels deep")
        stack.extend((x, d + 1) for x in children if isinstance(x, (dict, list)))


def _meminfo_available() -> int | None:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _cgroup_available() -> int | None:
    try:
        with open("/sys/fs/cgroup/memory.max") as fh:
            text = fh.read().strip()
        if text == "max":
            return None
        with open("/sys/fs/cgroup/memory.current") as fh:
            return max(0, int(text) - int(fh.read().strip()))
    except (OSError, ValueError):
        return None


def _rlimit_available() -> int | None:
    try:
        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (OSError, ValueError):
        return None
    if soft == resource.RLIM_INFINITY or soft <= 0:
        return None
    try:
        with open("/proc/self/statm") as fh:
            used = int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        used = 0
    return max(0, soft - used)


def memory_override() -> int | None:
    """The bytes ``COVERAGE_OPT_MEMORY_MB`` sets, or None when it is not set.

    Returns
    -------
    int or None
        The memory, in bytes, the builders plan with instead of the machine's.

    Raises
    ------
    InvalidEnvironmentError
        When the variable holds something else than a number of MiB > 0 (``inf``,
        ``nan``, a negative value), naming it.
    """
    mb = env_number("COVERAGE_OPT_MEMORY_MB", maximum=MAX_MIB)
    return None if mb is None else max(1, int(mb * (1 << 20)))


def available_memory() -> int | None:
    """Bytes this process can still allocate (the least of free memory, the cgroup's
    limit and ``ulimit -v``), or None when unknown. ``COVERAGE_OPT_MEMORY_MB``
    overrides it.

    Returns
    -------
    int or None
        Bytes, or None when none of the sources can be read.

    Examples
    --------
    >>> m = available_memory()
    >>> m is None or m >= 0
    True
    """
    mb = memory_override()
    if mb is not None:
        return mb
    vals = [v for v in (_meminfo_available(), _cgroup_available(), _rlimit_available())
            if v is not None]
    return min(vals) if vals else None


def _gib(n: float) -> str:
    from coverage_opt.files import size_text

    return size_text(n)


def check_dense_memory(n_c: int, n_k: int, n_p: int, *, what: str = "instance",
                       copies: int = DENSE_COPIES, fraction: float = 0.8) -> int:
    """Refuse, before allocating, a dense (N_C, N_K, N_P) float64 build that cannot fit.

    Returns the estimated peak bytes. The estimate is ``copies`` arrays of
    ``8 N_C N_K N_P`` bytes; it must stay within ``fraction`` of
    :func:`available_memory`. Estimates up to :data:`SMALL_BUILD_BYTES` pass without
    that look unless ``COVERAGE_OPT_MEMORY_MB`` is set.

    Parameters
    ----------
    n_c, n_k, n_p : int
        Cameras, candidates per camera and points of the dense array.
    what : str
        What is built, for the message (``"instance"``, ``"coverage tensor"``, ...).
    copies : int
        How many dense float64 arrays of that shape the build holds at its peak.
    fraction : float
        The share of :func:`available_memory` the build may take.

    Returns
    -------
    int
        The estimated peak bytes.

    Raises
    ------
    ProblemTooLargeError
        When the estimate exceeds ``fraction`` of the available memory.

    Examples
    --------
    >>> check_dense_memory(6, 9, 3200) < 2**30
    True
    """
    cells = int(n_c) * int(n_k) * int(n_p)
    need = 8 * cells * int(copies)
    if need <= SMALL_BUILD_BYTES and memory_override() is None:
        return need  # reading the limits costs more than such a build risks
    avail = available_memory()
    if avail is not None and need > fraction * avail:
        fit = int(fraction * avail // (8 * copies * max(1, n_c * n_k)))
        raise ProblemTooLargeError(
            f"{what} of {n_c} cameras x {n_k} candidates x {n_p:,} points needs about "
            f"{_gib(need)} of memory ({n_c * n_k * n_p:,} coverage values, {copies} dense "
            f"copies), but only {_gib(avail)} is available; at most about {fit:,} points "
            f"fit with {n_c} cameras x {n_k} candidates (subsample the cloud)")
    return need
