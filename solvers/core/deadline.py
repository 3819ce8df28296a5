"""The limits of every solve: :class:`Deadline` (a wall-clock guard and a work limit),
the time-limit and work-limit checks.

A result that is reported must not depend on the machine's load, so every search that
can stop early counts its work (nodes, rounds, deterministic seconds of a back-end)
and stops on that count: the same inputs give the same answer on any machine. The
wall-clock limit stays as a guard; ``stopped_by`` says which limit ended a search.
"""

from __future__ import annotations

import time
from typing import Any

from coverage_opt.validation import check_int, check_number

__all__ = ["Deadline", "check_time_limit", "check_work_limit", "MIN_BACKEND_SECONDS"]

#: The least time limit handed to a back-end (some refuse 0 or run without limit).
MIN_BACKEND_SECONDS = 1e-3


def check_time_limit(time_limit: Any) -> float | None:
    """The time limit of a solve as seconds, checked.

    Parameters
    ----------
    time_limit : float or None
        Seconds for the whole solve, or None for no limit.

    Returns
    -------
    float or None
        ``time_limit`` as a float (None stays None).

    Raises
    ------
    InvalidParameterError
        When it is not a finite number > 0 (booleans included).

    Examples
    --------
    >>> check_time_limit(2), check_time_limit(None)
    (2.0, None)
    """
    if time_limit is None:
        return None
    return check_number(time_limit, "time_limit", min=0, min_open=True, unit=" s")


def check_work_limit(work_limit: Any, name: str = "work_limit") -> int | None:
    """A work limit (a count of the solver's own unit of work), checked.

    Parameters
    ----------
    work_limit : int or None
        The count (nodes for ``bnb`` and ``milp-highs``, deterministic seconds for
        ``cpsat``, rounds for the moves of the global goal), or None for no limit.
    name : str
        The parameter's name in the message.

    Returns
    -------
    int or None

    Raises
    ------
    InvalidParameterError
        When it is not an integer >= 1 (booleans included).

    Examples
    --------
    >>> check_work_limit(500), check_work_limit(None)
    (500, None)
    """
    if work_limit is None:
        return None
    check_int(work_limit, name, min=1)
    return int(work_limit)


class Deadline:
    """Wall-clock deadline and work limit; ``expired()`` is cheap enough for inner
    loops.

    The work limit is not counted here: a back-end reads :attr:`work_limit`, counts its
    own work and stops on it; :meth:`expired` is the clock only.

    Parameters
    ----------
    time_limit : float or None
        Seconds from now (None: it never expires).
    work_limit : int or None
        The work the back-end may do, in its own unit (None: no limit).

    Attributes
    ----------
    start : float
        ``time.perf_counter()`` when it was made.
    limit : float or None
        ``time_limit``.
    end : float or None
        The ``time.perf_counter()`` at which it expires.
    work_limit : int or None
        ``work_limit``.
    """

    def __init__(self, time_limit: float | None, work_limit: int | None = None):
        self.start = time.perf_counter()
        self.limit = time_limit
        self.end = None if time_limit is None else self.start + time_limit
        self.work_limit = work_limit

    def expired(self) -> bool:
        """Whether the deadline has passed (never without a limit).

        Returns
        -------
        bool
        """
        return self.end is not None and time.perf_counter() >= self.end

    def remaining(self) -> float | None:
        """Seconds left, never below 0.

        Returns
        -------
        float or None
            None without a limit.
        """
        return None if self.end is None else max(0.0, self.end - time.perf_counter())

    def elapsed(self) -> float:
        """Seconds since the deadline was made.

        Returns
        -------
        float
        """
        return time.perf_counter() - self.start

    def backend_limit(self) -> float | None:
        """Seconds to hand a back-end's own time limit: what is left, at least
        :data:`MIN_BACKEND_SECONDS` (None without a limit).

        Returns
        -------
        float or None
        """
        left = self.remaining()
        return None if left is None else max(MIN_BACKEND_SECONDS, left)
