"""The output file of a sweep: JSON lines, one row per task (``coverage-opt/sweep-row@1``).

Rows are appended and flushed as tasks finish (:class:`RowAppender`), so an
interrupted sweep keeps its progress; :func:`read_rows` drops a truncated last line;
:func:`write_sorted` rewrites the file sorted through a temporary file and a rename.
:func:`key_problem` and :func:`result_problem` say why a row found on file cannot be
trusted on resume.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

from coverage_opt.errors import InvalidFileError
from coverage_opt.files import atomic_write, read_bytes, remove_quietly, temp_prefix, write_error
from coverage_opt.io import jsonable, loads_strict
from coverage_opt.sweep.tasks import task_key
from coverage_opt.tolerance import COST_RTOL
from coverage_opt.validation import is_int, is_number

__all__ = ["ROW_SCHEMA", "TIMING_FIELDS", "STATUSES", "read_rows", "key_problem",
           "result_problem", "output_lock", "ends_whole", "row_line", "write_sorted",
           "RowAppender", "FSYNC_INTERVAL_S"]

ROW_SCHEMA = "coverage-opt/sweep-row@1"
#: Row fields that measure time and so differ between runs.
TIMING_FIELDS = ("wall_time_s", "build_time_s")
#: Seconds between two fsync calls of :class:`RowAppender`.
FSYNC_INTERVAL_S = 1.0


def key_problem(row: dict) -> str | None:
    """Why a row's task fields (frame, solver, cameras, budget, seed, sweep) are not
    valid, or None.

    Parameters
    ----------
    row : dict
        A row read from a sweep file, with every task field present.

    Returns
    -------
    str or None
        The first problem found (at most 160 characters), or None for a valid row.

    Examples
    --------
    >>> row = {"frame": 0, "solver": "greedy", "cameras": 1, "budget": None, "seed": 0,
    ...        "sweep": "ab12"}
    >>> key_problem(row)
    "field 'cameras' must be an integer >= 2, got 1"
    """
    for key, lo in (("frame", 0), ("cameras", 2), ("seed", 0)):
        v = row[key]
        if not is_int(v) or v < lo:
            return f"field {key!r} must be an integer >= {lo}, got {v!r}"[:160]
    if not isinstance(row["solver"], str) or not row["solver"]:
        return "field 'solver' must be a name"
    b = row["budget"]
    if b is not None and (not is_number(b) or not math.isfinite(b) or b < 0):
        return f"field 'budget' must be a number >= 0 or null, got {b!r}"[:160]
    if not isinstance(row["sweep"], str):
        return "field 'sweep' must be a string"
    return None


def read_rows(path, *, allow_partial_last: bool = True, invalid: list | None = None
              ) -> list[dict]:
    """Rows of a sweep file; a truncated last line (an interrupted write) is dropped.

    Parameters
    ----------
    path : str or Path
        The sweep file; a missing file has no rows.
    allow_partial_last : bool
        Drop a last line that does not parse (the write was cut) instead of failing.
    invalid : list, optional
        When given, rows whose task fields do not validate (e.g. ``"frame": "x"``)
        are skipped and ``(line number, reason)`` is appended here; otherwise they
        raise.

    Returns
    -------
    list of dict
        The rows, in file order.

    Raises
    ------
    InvalidFileError
        A line other than the last is not a JSON object, a row has another schema
        or lacks a task field, or (without ``invalid``) a task field is invalid.
    """
    path = Path(path)
    if not path.exists() and not path.is_symlink():
        return []
    try:
        data = read_bytes(path)
    except InvalidFileError as exc:
        if exc.problem == "no such file":
            return []
        raise
    lines = data.split(b"\n")
    rows = []
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        last = i == len(lines) - 1  # no newline after it: the write may have been cut
        try:
            row = loads_strict(line, path)
        except InvalidFileError as exc:
            if last and allow_partial_last:
                break
            raise InvalidFileError(path, f"line {i + 1} is not a valid JSON object "
                                         f"({exc.problem}); not a sweep file?") from None
        if row.get("schema") != ROW_SCHEMA:
            shown = row.get("schema") if isinstance(row.get("schema"), str) else None
            raise InvalidFileError(path, f"line {i + 1}: unknown schema "
                                         f"{shown!r}, expected {ROW_SCHEMA!r}")
        missing = [k for k in ("frame", "solver", "cameras", "budget", "seed", "sweep")
                   if k not in row]
        if missing:
            raise InvalidFileError(path, f"line {i + 1} lacks {', '.join(missing)}")
        problem = key_problem(row)
        if problem is not None:
            if invalid is None:
                raise InvalidFileError(path, f"line {i + 1}: {problem}")
            invalid.append((i + 1, problem))
            continue
        rows.append(row)
    return rows


#: Statuses of a row without error.
STATUSES = ("optimal", "feasible", "time_limit", "infeasible")


def result_problem(row: dict, n_candidates: int) -> str | None:
    """Why a finished row (no error) cannot be trusted on resume, or None: the
    result fields are checked against the row schema and the task's instance shape
    (selection length and range, budget kept).

    Parameters
    ----------
    row : dict
        A row without error, its task fields valid (:func:`key_problem`).
    n_candidates : int
        Candidates per camera of the task's instance (the range of the selection).

    Returns
    -------
    str or None
        The first problem found, or None for a row to keep.
    """
    def _num(key, required=False):
        v = row.get(key)
        if v is None:
            return "missing" if required else None
        if not is_number(v) or not math.isfinite(v):
            return f"field {key!r} must be a finite number, got {v!r}"[:160]
        return None

    if row.get("status") not in STATUSES:
        return f"status {row.get('status')!r} of a row without error"[:160]
    for key in ("objective", "bound", "motion_cost"):
        p = _num(key)
        if p:
            return p
    for key in ("wall_time_s", "build_time_s"):
        p = _num(key, True)
        if p:
            return f"field {key!r}: {p}"
        if row[key] < 0:
            return f"field {key!r} is negative"
    sel = row.get("selection")
    if sel is None:
        return None if row["status"] in ("infeasible", "time_limit") else \
            "a solved row without selection"
    if (not isinstance(sel, list) or len(sel) != row["cameras"]
            or any(not is_int(k) or not 0 <= k < n_candidates for k in sel)):
        return (f"selection {sel!r} is not {row['cameras']} candidate indices in "
                f"[0, {n_candidates - 1}]")[:200]
    if row.get("objective") is None or row.get("motion_cost") is None:
        return "a selection without objective or motion cost"
    b = row["budget"]
    if b is not None and row["motion_cost"] > b + COST_RTOL * max(1.0, abs(b)):
        return f"motion cost {row['motion_cost']:g} exceeds the budget {b:g}"
    return None


@contextlib.contextmanager
def output_lock(path) -> Iterator[None]:
    """One writer per sweep output: an exclusive ``flock`` on ``.NAME.lock`` beside it
    (released by the system when the process dies, so a crash never leaves the
    output locked).

    Parameters
    ----------
    path : str or Path
        The sweep's output file.

    Yields
    ------
    None
        While the lock is held.

    Raises
    ------
    InvalidFileError
        When the lock file cannot be created or another sweep holds the lock.
    """
    path = Path(path)
    lock = path.parent / f"{temp_prefix(path, 'lock')}lock"
    while True:
        try:
            fh = open(lock, "a")
        except OSError as exc:
            raise InvalidFileError(path, f"cannot create the lock file {lock} "
                                         f"({exc.strerror or exc})") from None
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            raise InvalidFileError(path, "another sweep is writing this file (it holds "
                                         f"{lock.name}); wait for it to finish or choose "
                                         "another output file") from None
        try:  # the holder before us may have removed the file we locked: lock anew
            same = os.path.samestat(os.fstat(fh.fileno()), os.stat(lock))
        except OSError:
            same = False
        if same:
            break
        fh.close()
    try:
        yield
    finally:
        remove_quietly(lock)  # removed while still held: no sweep leaves it behind
        fh.close()


def ends_whole(path) -> bool:
    """Whether the file is empty, missing, or ends with a newline.

    Parameters
    ----------
    path : str or Path
        A sweep file.

    Returns
    -------
    bool
        False when the last line was cut (rows must not be appended after it).
    """
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            if fh.tell() == 0:
                return True
            fh.seek(-1, os.SEEK_END)
            return fh.read(1) == b"\n"
    except FileNotFoundError:
        return True


def row_line(row: dict) -> str:
    """One row as a compact JSON line.

    Parameters
    ----------
    row : dict
        The row.

    Returns
    -------
    str
        The JSON text, newline included (NaN refused).

    Examples
    --------
    >>> row_line({"frame": 0, "budget": None})
    '{"frame":0,"budget":null}\\n'
    """
    return json.dumps(jsonable(row), allow_nan=False, separators=(",", ":")) + "\n"


def write_sorted(path, rows: Iterable[dict]) -> None:
    """Replace the file at ``path`` by ``rows`` sorted by task, atomically.

    Parameters
    ----------
    path : str or Path
        The sweep file.
    rows : iterable of dict
        The rows to keep, each task once.
    """
    ordered = sorted(rows, key=task_key)

    def _write(fh):
        for r in ordered:
            fh.write(row_line(r))
        fh.flush()
        os.fsync(fh.fileno())

    atomic_write(path, _write)


class RowAppender:
    """Append rows as whole lines; flush each batch, fsync at most once a second.

    A process crash loses nothing flushed; a power cut loses at most the last
    second, and at worst leaves a partial last line, which :func:`read_rows` drops.

    Parameters
    ----------
    path : str or Path
        The sweep file, opened for appending on the first :meth:`write`.
    """

    def __init__(self, path):
        # Opened on the first row, so that a sweep that fails before any task
        # finishes (an unreachable cluster) leaves no file behind.
        self.path = path
        self.fh = None
        self.start = 0  # the file's size after the last whole batch
        self.synced = time.monotonic()

    def write(self, rows: Iterable[dict]) -> None:
        """Append ``rows`` as whole lines and flush them (fsync at most once a second).

        Parameters
        ----------
        rows : iterable of dict
            The rows of a finished chunk.
        """
        try:
            if self.fh is None:
                self.fh = open(self.path, "a", encoding="utf-8")
                self.start = self.fh.tell()
            text = "".join(row_line(r) for r in rows)
            self.fh.write(text)
            self.fh.flush()
            self.start += len(text.encode("utf-8"))
            if time.monotonic() - self.synced > FSYNC_INTERVAL_S:
                os.fsync(self.fh.fileno())
                self.synced = time.monotonic()
        except OSError as exc:  # disk full: cut the partial batch, name the file
            self._cut()
            raise write_error(self.path, exc) from None
        except BaseException:  # interrupted mid-batch: no partial line stays
            self._cut()
            raise

    def _cut(self) -> None:
        """Drop what a failed write left after the last whole batch."""
        if self.fh is None:
            return
        with contextlib.suppress(OSError, ValueError):
            self.fh.close()
        with contextlib.suppress(OSError):
            os.truncate(self.path, self.start)

    def close(self) -> None:
        """Flush, fsync and close the file (if it was opened).

        Raises
        ------
        InvalidFileError
            When the last flush fails (a full disk), naming the file.
        """
        if self.fh is not None and not self.fh.closed:
            try:
                self.fh.flush()
                os.fsync(self.fh.fileno())
                self.fh.close()
            except OSError as exc:
                self._cut()
                raise write_error(self.path, exc) from None
