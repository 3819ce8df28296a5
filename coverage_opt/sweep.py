"""Sweeps: many (frame, solver, cameras, budget, seed) tasks, serially or on Dask.

A sweep is a list of :class:`SweepTask` run against one fixed *context*: a scene,
a pose set, an instance configuration and a time limit. Each task builds the
coverage instance of its frame around the poses (the given pose set when the camera
count matches it, else :func:`ring_poses`) and solves it with a solver built inside
the process that runs it. :func:`solve_many` runs the tasks in this process or on a
``dask.distributed`` cluster (a local one it starts, or an existing one by address)
through one code path, and writes one JSON line per task.

Output file (JSON lines, one object per task, schema ``coverage-opt/sweep-row@1``):
rows are appended and flushed as tasks finish, so an interrupted sweep keeps its
progress and a rerun with the same file skips finished rows (a truncated last line
from a crash is dropped); when the sweep ends the file is rewritten sorted through a
temporary file and a rename. A crash can therefore leave an unsorted file of whole
rows (plus at most one partial last line that readers drop), never a damaged one.

Rows depend only on the task and the context, never on the number of workers or
the order tasks ran in, except the timing fields ``wall_time_s`` (solve) and
``build_time_s`` (instance build).
"""

from __future__ import annotations

import contextlib
import hashlib
import inspect
import json
import logging
import math
import os
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from coverage_opt.errors import CoverageOptError, InvalidFileError, InvalidParameterError
from coverage_opt.geometry import Wall

__all__ = ["SweepTask", "SceneSpec", "build_tasks", "parse_frames", "ring_poses",
           "solve_many", "read_rows", "run_chunk", "resolve_scene", "local_cluster", "WORKER_ENV", "task_key", "ROW_SCHEMA",
           "TIMING_FIELDS"]

ROW_SCHEMA = "coverage-opt/sweep-row@1"
#: Row fields that measure time and so differ between runs.
TIMING_FIELDS = ("wall_time_s", "build_time_s")
_THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
#: Environment of the worker processes that :func:`local_cluster` starts.
WORKER_ENV = {
    **{v: "1" for v in _THREAD_VARS},
    # dask's nannies set MALLOC_TRIM_THRESHOLD_=65536, so glibc hands every freed
    # numpy temporary of an instance build back to the OS and faults it in again:
    # 1.7x slower tasks, measured here. Keep freed memory up to these sizes instead.
    "MALLOC_TRIM_THRESHOLD_": str(128 << 20),
    "MALLOC_MMAP_THRESHOLD_": str(32 << 20),
}
_DEFAULT = object()


# --------------------------------------------------------------------------- tasks

@dataclass(frozen=True)
class SweepTask:
    """One unit of a sweep.

    Parameters
    ----------
    frame : int
    solver : str
        Registered solver name.
    cameras : int
        Number of cameras; when it equals the pose set's, the pose set is used, else
        :func:`ring_poses` of that count.
    budget : float or None
        Motion budget T_M; None means no budget.
    seed : int
        Seed handed to the solver.
    """

    frame: int
    solver: str
    cameras: int
    budget: float | None
    seed: int = 0

    def sort_key(self) -> tuple:
        b = math.inf if self.budget is None else float(self.budget)
        return (self.frame, self.solver, self.cameras, b, self.seed)


def task_key(row_or_task) -> tuple:
    """The identity of a task (or of the row it produced) within a sweep."""
    if isinstance(row_or_task, SweepTask):
        return row_or_task.sort_key()
    r = row_or_task
    b = math.inf if r["budget"] is None else float(r["budget"])
    return (int(r["frame"]), str(r["solver"]), int(r["cameras"]), b, int(r["seed"]))


def parse_frames(text: str, n_frames: int | None = None) -> range:
    """Parse ``A:B[:STEP]`` (B exclusive, as a Python slice; B empty: to the end) or ``F``.

    Examples
    --------
    >>> list(parse_frames("0:10:3"))
    [0, 3, 6, 9]
    >>> parse_frames("5:", 8)
    range(5, 8)
    >>> list(parse_frames("4"))
    [4]
    """
    parts = str(text).split(":")
    if len(parts) > 3 or (len(parts) == 1 and not parts[0].strip()):
        raise InvalidParameterError(f"--frames must be A:B[:STEP] or F, got {text!r}")
    try:
        vals = [int(p) if p.strip() else None for p in parts]
    except ValueError:
        raise InvalidParameterError(f"--frames must be A:B[:STEP] of integers, "
                                    f"got {text!r}") from None
    if len(vals) == 1:
        start, stop, step = vals[0], vals[0] + 1, 1
    else:
        start = 0 if vals[0] is None else vals[0]
        stop = vals[1]
        step = 1 if len(vals) < 3 or vals[2] is None else vals[2]
        if stop is None:
            if n_frames is None:
                raise InvalidParameterError(f"--frames {text!r}: an open end needs the "
                                            "scene's frame count")
            stop = n_frames
    if start < 0 or step < 1:
        raise InvalidParameterError(f"--frames {text!r}: need A >= 0 and STEP >= 1")
    frames = range(start, stop, step)
    if len(frames) == 0:
        raise InvalidParameterError(f"--frames {text!r} selects no frame")
    if n_frames is not None and frames[-1] >= n_frames:
        raise InvalidParameterError(f"--frames {text!r} goes past the last frame "
                                    f"{n_frames - 1} of the scene")
    return frames


def build_tasks(frames: Iterable[int], solvers: str | Sequence[str], *,
                cameras: Sequence[int] = (6,), budgets: Sequence[float | None] = (40.0,),
                seeds: Sequence[int] = (0,)) -> list[SweepTask]:
    """Every combination of frames, solvers, camera counts, budgets and seeds, sorted.

    Parameters
    ----------
    frames : iterable of int
    solvers : str or sequence of str
        A name, a comma-separated list, or a sequence of names.
    cameras : sequence of int
        Camera counts (each >= 2).
    budgets : sequence of float or None
        Motion budgets (>= 0); None means no budget.
    seeds : sequence of int
        Solver seeds (>= 0).

    Examples
    --------
    >>> tasks = build_tasks(range(2), "greedy,exhaustive", cameras=[4])
    >>> [(t.frame, t.solver) for t in tasks]
    [(0, 'exhaustive'), (0, 'greedy'), (1, 'exhaustive'), (1, 'greedy')]
    """
    if isinstance(solvers, str):
        solvers = [s.strip() for s in solvers.split(",")]
    solvers = list(dict.fromkeys(solvers))
    if not solvers or any(not s for s in solvers):
        raise InvalidParameterError(f"need one or more solver names, got {solvers!r}")
    out = set()
    for f in frames:
        f = _int(f, "frame", 0)
        for s in solvers:
            for c in cameras:
                c = _int(c, "camera count", 2)
                for b in budgets:
                    if b is not None:
                        try:
                            b = float(b)
                        except (TypeError, ValueError):
                            raise InvalidParameterError(f"budget must be a number or None, "
                                                        f"got {b!r}") from None
                        if not math.isfinite(b) or b < 0:
                            raise InvalidParameterError(f"budget must be finite and >= 0, "
                                                        f"got {b!r}")
                    for sd in seeds:
                        out.add(SweepTask(f, s, c, b, _int(sd, "seed", 0)))
    if not out:
        raise InvalidParameterError("the sweep has no task")
    return sorted(out, key=SweepTask.sort_key)


def _int(v, what: str, lo: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or int(v) < lo:
        raise InvalidParameterError(f"{what} must be an integer >= {lo}, got {v!r}")
    return int(v)


def ring_poses(n: int, wall: Wall | None = None, *, radius: float = 45.0,
               tilt: float = 0.25) -> np.ndarray:
    """``n`` cameras on a ring on the wall, each tilted toward the scene's centre.

    Camera k sits at angle ``pi/2 + 2 pi k / n`` (camera 0 on +y, like Table 1's
    first camera) at ``radius`` mm from the z axis, with ``Q_X = tilt x / r`` and
    ``Q_Y = tilt y / r`` so that its axis leans toward the axis of the scene. The
    radius grows where needed to keep neighbours at least 1.5 * 15 mm (the default
    collision distance) apart. z is on the wall at breathing offset 0.

    Examples
    --------
    >>> ring_poses(4).round(2)[:, [0, 1, 3, 4]].tolist()
    [[0.0, 45.0, 0.0, 0.25], [-45.0, 0.0, -0.25, 0.0], [0.0, -45.0, 0.0, -0.25], [45.0, 0.0, 0.25, 0.0]]
    """
    n = _int(n, "camera count", 2)
    wall = Wall() if wall is None else wall
    r = max(float(radius), 22.5 / (2 * math.sin(math.pi / n)))
    if r > wall.bound - 10:
        raise InvalidParameterError(f"{n} cameras do not fit on a ring inside x, y in "
                                    f"[-{wall.bound:g}, {wall.bound:g}]")
    ang = math.pi / 2 + 2 * math.pi * np.arange(n) / n
    x, y = r * np.cos(ang), r * np.sin(ang)
    x[np.abs(x) < 1e-9] = 0.0
    y[np.abs(y) < 1e-9] = 0.0
    poses = np.column_stack([x, y, np.zeros(n), tilt * x / r, tilt * y / r])
    return wall.place(poses, 0.0)


# --------------------------------------------------------------------------- scenes

@dataclass(frozen=True)
class SceneSpec:
    """A scene that any worker can rebuild: a built-in by name and seed, or a file.

    A file must be readable at the same path on every worker (a shared folder on a
    remote cluster).
    """

    name: str = "deforming-abdomen-v0"
    seed: int = 0
    frames: int | None = None
    points: int | None = None
    path: str | None = None

    def describe(self) -> dict:
        if self.path is not None:
            return {"path": self.path}
        return {"name": self.name, "seed": self.seed, "frames": self.frames,
                "points": self.points}


# One cache per worker process: building the default scene takes about a second, and
# shipping it with every task would cost more than solving most instances.
_SCENE_CACHE: dict = {}
_SCENE_CACHE_SIZE = 2


def _scene_for(spec):
    from problems.scene import Scene, load_scene, make_scene

    if isinstance(spec, Scene):
        return spec
    if spec.path:
        try:
            key = (spec.path, os.stat(spec.path).st_mtime_ns)
        except OSError:
            return load_scene(spec.path)  # raises the file's one-line error
    else:
        key = spec
    scene = _SCENE_CACHE.get(key)
    if scene is None:
        if spec.path is not None:
            scene = load_scene(spec.path)
        else:
            scene = make_scene(spec.name, seed=spec.seed, frames=spec.frames,
                               points=spec.points)
        while len(_SCENE_CACHE) >= _SCENE_CACHE_SIZE:
            _SCENE_CACHE.pop(next(iter(_SCENE_CACHE)))
        _SCENE_CACHE[key] = scene
    return scene


# --------------------------------------------------------------------------- worker side

@dataclass(frozen=True)
class _Context:
    """What every task of a sweep shares (small; shipped with each chunk)."""

    poses: tuple            # the pose set, as nested tuples (N_C, 5)
    time_limit: float | None
    config: Any             # problems.instances.InstanceConfig with the default budget
    solver_options: tuple = ()   # ((solver name, ((key, value), ...)), ...)
    digest: str = ""


def _one_thread() -> None:
    # BLAS pools read these when first started; a worker started without them (a
    # remote worker with --no-nanny) still gets single-threaded solvers that honour
    # them. A serial sweep leaves the caller's environment alone.
    try:
        from distributed import get_worker

        get_worker()
    except (ImportError, ValueError):
        return
    for var in _THREAD_VARS:
        os.environ.setdefault(var, "1")


def _make_solver(name: str, options: dict):
    from solvers.registry import get_solver_class, make_solver

    opts = dict(options)
    cls = get_solver_class(name)
    try:
        params = inspect.signature(cls.__init__).parameters
    except (TypeError, ValueError):
        params = {}
    # One solver thread per worker process: the cluster provides the parallelism.
    if "threads" in params and "threads" not in opts:
        opts["threads"] = 1
    return make_solver(name, **opts)


def _solve_task(scene, ctx: _Context, task: SweepTask, instances: dict, solvers: dict) -> dict:
    from dataclasses import replace

    from problems.instances import build_instance

    row = _failed_row(ctx, task, None)
    try:
        ikey = (task.frame, task.cameras, task.budget)
        inst = instances.get(ikey)
        if inst is None:
            t0 = time.perf_counter()
            poses = np.asarray(ctx.poses, dtype=float)
            if task.cameras != poses.shape[0]:
                poses = ring_poses(task.cameras, scene.wall)
            cfg = replace(ctx.config, motion=replace(ctx.config.motion, budget=task.budget))
            inst = build_instance(scene, task.frame, poses, config=cfg)
            if any(k[0] != task.frame for k in instances):
                instances.clear()  # tasks come sorted by frame: keep one frame's instances
            instances[ikey] = inst
            row["build_time_s"] = time.perf_counter() - t0
        solver = solvers.get(task.solver)
        if solver is None:
            solver = solvers[task.solver] = _make_solver(
                task.solver, dict(dict(ctx.solver_options).get(task.solver, ())))
        sol = solver.solve(inst, time_limit=ctx.time_limit, seed=task.seed)
        row.update(status=sol.status.value,
                   selection=None if sol.selection is None else [int(k) for k in sol.selection],
                   objective=sol.objective, bound=sol.bound, motion_cost=sol.motion_cost,
                   wall_time_s=float(sol.wall_time_s))
    except Exception as exc:  # noqa: BLE001 - a failing task is reported in its row
        row["error"] = _error_text(exc)
    return row


def _error_text(exc: BaseException) -> str:
    msg = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {msg[0] if msg else ''}".rstrip(": ")


def run_chunk(scene_ref, ctx: _Context, tasks: Sequence[SweepTask]) -> list[dict]:
    """Run a chunk of tasks in this process and return their rows (the unit of work
    sent to each worker; ``scene_ref`` is a :class:`SceneSpec` or a scene)."""
    _one_thread()
    try:
        scene = _scene_for(scene_ref)
    except Exception as exc:  # noqa: BLE001 - every task of the chunk reports it
        err = f"scene: {_error_text(exc)}"
        return [_failed_row(ctx, t, err) for t in tasks]
    instances: dict = {}
    solvers: dict = {}
    return [_solve_task(scene, ctx, t, instances, solvers) for t in tasks]


# What the workers run; a seam for tests that need a task to misbehave on a worker.
_CHUNK_FN = run_chunk


def _failed_row(ctx: _Context, task: SweepTask, error: str | None) -> dict:
    return {"schema": ROW_SCHEMA, "frame": task.frame, "solver": task.solver,
            "cameras": task.cameras, "budget": task.budget, "seed": task.seed,
            "time_limit": ctx.time_limit, "status": "error", "selection": None,
            "objective": None, "bound": None, "motion_cost": None, "wall_time_s": 0.0,
            "build_time_s": 0.0, "sweep": ctx.digest, "error": error}


# --------------------------------------------------------------------------- output file

def _key_problem(row: dict) -> str | None:
    """Why a row's task fields (frame, solver, cameras, budget, seed, sweep) are not
    valid, or None."""
    for key, lo in (("frame", 0), ("cameras", 2), ("seed", 0)):
        v = row[key]
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            return f"field {key!r} must be an integer >= {lo}, got {v!r}"[:160]
    if not isinstance(row["solver"], str) or not row["solver"]:
        return "field 'solver' must be a name"
    b = row["budget"]
    if b is not None and (isinstance(b, bool) or not isinstance(b, (int, float))
                          or not math.isfinite(b) or b < 0):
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
    allow_partial_last : bool
        Drop a last line that does not parse (the write was cut) instead of failing.
    invalid : list, optional
        When given, rows whose task fields do not validate (e.g. ``"frame": "x"``)
        are skipped and ``(line number, reason)`` is appended here; otherwise they
        raise.

    Raises
    ------
    InvalidFileError
        A line other than the last is not a JSON object, a row has another schema
        or lacks a task field, or (without ``invalid``) a task field is invalid.
    """
    from coverage_opt.files import read_bytes
    from coverage_opt.io import loads_strict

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
        problem = _key_problem(row)
        if problem is not None:
            if invalid is None:
                raise InvalidFileError(path, f"line {i + 1}: {problem}")
            invalid.append((i + 1, problem))
            continue
        rows.append(row)
    return rows


_STATUSES = ("optimal", "feasible", "time_limit", "infeasible")


def _result_problem(row: dict, n_candidates: int) -> str | None:
    """Why a finished row (no error) cannot be trusted on resume, or None: the
    result fields are checked against the row schema and the task's instance shape
    (selection length and range, budget kept)."""
    def num(key, required=False):
        v = row.get(key)
        if v is None:
            return "missing" if required else None
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            return f"field {key!r} must be a finite number, got {v!r}"[:160]
        return None

    if row.get("status") not in _STATUSES:
        return f"status {row.get('status')!r} of a row without error"[:160]
    for key in ("objective", "bound", "motion_cost"):
        p = num(key)
        if p:
            return p
    for key in ("wall_time_s", "build_time_s"):
        p = num(key, True)
        if p:
            return f"field {key!r}: {p}"
        if row[key] < 0:
            return f"field {key!r} is negative"
    sel = row.get("selection")
    if sel is None:
        return None if row["status"] in ("infeasible", "time_limit") else \
            "a solved row without selection"
    if (not isinstance(sel, list) or len(sel) != row["cameras"]
            or any(isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < n_candidates
                   for k in sel)):
        return (f"selection {sel!r} is not {row['cameras']} candidate indices in "
                f"[0, {n_candidates - 1}]")[:200]
    if row.get("objective") is None or row.get("motion_cost") is None:
        return "a selection without objective or motion cost"
    b = row["budget"]
    if b is not None and row["motion_cost"] > b + 1e-9 * max(1.0, abs(b)):
        return f"motion cost {row['motion_cost']:g} exceeds the budget {b:g}"
    return None


@contextlib.contextmanager
def _output_lock(path):
    """One writer per sweep output: an exclusive ``flock`` on ``.NAME.lock`` beside it
    (released by the system when the process dies, so a crash never leaves the
    output locked)."""
    import fcntl

    path = Path(path)
    lock = path.parent / f".{path.name}.lock"
    try:
        fh = open(lock, "a")
    except OSError as exc:
        raise InvalidFileError(path, f"cannot create the lock file {lock} "
                                     f"({exc.strerror or exc})") from None
    try:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise InvalidFileError(path, "another sweep is writing this file (it holds "
                                         f"{lock.name}); wait for it to finish or choose "
                                         "another output file") from None
        yield
    finally:
        fh.close()


def _ends_whole(path) -> bool:
    """Whether the file is empty, missing, or ends with a newline."""
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            if fh.tell() == 0:
                return True
            fh.seek(-1, os.SEEK_END)
            return fh.read(1) == b"\n"
    except FileNotFoundError:
        return True


def _row_line(row: dict) -> str:
    from coverage_opt.io import jsonable

    return json.dumps(jsonable(row), allow_nan=False, separators=(",", ":")) + "\n"


def _write_sorted(path, rows: Iterable[dict]) -> None:
    from coverage_opt.io import atomic_write

    ordered = sorted(rows, key=task_key)

    def write(fh):
        for r in ordered:
            fh.write(_row_line(r))
        fh.flush()
        os.fsync(fh.fileno())

    atomic_write(path, write)


class _Appender:
    """Append rows as whole lines; flush each batch, fsync at most once a second.

    A process crash loses nothing flushed; a power cut loses at most the last
    second, and at worst leaves a partial last line, which :func:`read_rows` drops.
    """

    def __init__(self, path):
        # Opened on the first row, so that a sweep that fails before any task
        # finishes (an unreachable cluster) leaves no file behind.
        self.path = path
        self.fh = None
        self.synced = time.monotonic()

    def write(self, rows: Iterable[dict]) -> None:
        if self.fh is None:
            self.fh = open(self.path, "a", encoding="utf-8")
        self.fh.write("".join(_row_line(r) for r in rows))
        self.fh.flush()
        if time.monotonic() - self.synced > 1.0:
            os.fsync(self.fh.fileno())
            self.synced = time.monotonic()

    def close(self) -> None:
        if self.fh is not None and not self.fh.closed:
            self.fh.flush()
            os.fsync(self.fh.fileno())
            self.fh.close()


# --------------------------------------------------------------------------- driver

def _context(scene_ref, poses, time_limit, config, solver_options) -> _Context:
    from problems.instances import InstanceConfig

    config = InstanceConfig() if config is None else config
    p = tuple(tuple(float(v) for v in row) for row in np.asarray(poses, dtype=float))
    opts = tuple(sorted((str(k), tuple(sorted(dict(v).items())))
                        for k, v in dict(solver_options or {}).items()))
    if hasattr(scene_ref, "describe"):
        scene_id = json.dumps(scene_ref.describe(), sort_keys=True)
        if scene_ref.path is not None:  # the same path with other contents is another sweep
            h = hashlib.sha1()
            with open(scene_ref.path, "rb") as fh:
                for block in iter(lambda: fh.read(1 << 20), b""):
                    h.update(block)
            scene_id += h.hexdigest()
    else:
        h = hashlib.sha1()
        for k in ("points", "normals", "tool_tip", "tool_rotation", "wall_offset"):
            h.update(np.ascontiguousarray(getattr(scene_ref, k)).tobytes())
        scene_id = h.hexdigest()
    # Budgets live in the tasks, so the digest leaves the config's budget out.
    from dataclasses import replace

    cfg = replace(config, motion=replace(config.motion, budget=None))
    text = json.dumps([scene_id, p, time_limit, repr(cfg), repr(opts)])
    digest = hashlib.sha1(text.encode()).hexdigest()[:16]
    return _Context(p, time_limit, config, opts, digest)


def _chunks(tasks: list, size: int) -> list[list]:
    return [tasks[i:i + size] for i in range(0, len(tasks), size)]


def _auto_chunk(n_tasks: int, n_workers: int) -> int:
    # About 8 chunks per worker keep the load balanced (the last chunk is the tail
    # that one worker runs alone) while a chunk amortises the scheduler round trip,
    # about 7 ms a call here, over its tasks; capped at 16 so that the progress bar
    # moves and a lost worker costs little work.
    return max(1, min(16, math.ceil(n_tasks / max(1, 8 * n_workers))))


def solve_many(tasks: Sequence[SweepTask], *, scene=None, poses=None,
               time_limit: float | None = None, config=None,
               solver_options: dict | None = None, workers: int | None = None,
               scheduler=None, output=None, progress: bool = True,
               chunk_size: int | None = None, retries: int = 2,
               stats: dict | None = None) -> list[dict]:
    """Solve every task, serially or on a dask.distributed cluster; return sorted rows.

    Parameters
    ----------
    tasks : sequence of SweepTask
        From :func:`build_tasks`.
    scene : None, str or Path, SceneSpec, or Scene
        None: the built-in ``deforming-abdomen-v0`` (seed 0); a path to a scene
        ``.npz`` (readable at that path on every worker); a :class:`SceneSpec`; or a
        :class:`~problems.scene.Scene` object (sent once to each worker).
    poses : array_like (N_C, 5), optional
        The pose set (default: Table 1 initial poses). Tasks with another camera
        count use :func:`ring_poses`.
    time_limit : float, optional
        Seconds per solve.
    config : problems.instances.InstanceConfig, optional
        How instances are built; each task's budget replaces the config's.
    solver_options : dict, optional
        ``{solver name: {option: value}}`` keyword options of the solvers. A solver
        with a ``threads`` option gets ``threads=1`` unless given here.
    workers : int, optional
        Start a ``LocalCluster(n_workers=workers, threads_per_worker=1,
        processes=True)`` for this sweep; 0 runs serially in this process.
    scheduler : str or distributed.Client, optional
        Use an existing cluster (``"tcp://host:8786"``) instead.
        With neither ``workers`` nor ``scheduler``: a local cluster of one worker
        process per core (``os.cpu_count()``), or serially in this process when only
        one task is left to run.
    output : str or Path, optional
        JSON-lines file; rows are appended as tasks finish, finished rows of an
        earlier run of the same sweep are skipped (rows with an error are run
        again), and at the end the file is rewritten sorted (atomically).
    progress : bool
        A tqdm progress bar on stderr.
    chunk_size : int, optional
        Tasks per worker call (default: about 8 chunks per worker, at most 16).
    retries : int
        Times dask reruns a chunk whose call failed; a chunk whose workers died is
        rescheduled by dask, and if it keeps killing workers its tasks are run one
        by one so that only the culprit is reported with an error.
    stats : dict, optional
        Filled with ``tasks``, ``resumed`` (rows taken from ``output``), ``invalid``
        (rows of ``output`` that did not validate and were recomputed or dropped),
        ``run`` and ``failed``.

    Notes
    -----
    One sweep at a time writes an output file: a second one on the same file fails
    at once (a lock file ``.NAME.lock`` beside it). A cluster given by address is
    reached before the output file is created. Resumed rows are checked against the
    row schema and their task (selection length and range, finite numbers, budget);
    a row that does not validate is recomputed.

    Returns
    -------
    list of dict
        One row per task (including rows skipped from ``output``), sorted by
        frame, solver, cameras, budget, seed.

    Examples
    --------
    >>> from problems import make_scene
    >>> tasks = build_tasks(range(2), "exhaustive", cameras=[3])
    >>> rows = solve_many(tasks, scene=SceneSpec(frames=2, points=100), workers=0,
    ...                   progress=False)
    >>> [(r["frame"], r["status"], r["error"]) for r in rows]
    [(0, 'optimal', None), (1, 'optimal', None)]
    """
    from problems.table1 import initial_poses

    tasks = list(tasks)
    if not tasks or not all(isinstance(t, SweepTask) for t in tasks):
        raise InvalidParameterError("solve_many() needs a non-empty list of SweepTask")
    if len({task_key(t) for t in tasks}) != len(tasks):
        raise InvalidParameterError("solve_many(): duplicate tasks")
    if workers is not None and scheduler is not None:
        raise InvalidParameterError("give workers or scheduler, not both")
    if workers is not None:
        workers = _int(workers, "workers", 0)
    if time_limit is not None:
        from solvers.base import check_time_limit

        time_limit = check_time_limit(time_limit)
    if chunk_size is not None:
        chunk_size = _int(chunk_size, "chunk_size", 1)
    retries = _int(retries, "retries", 0)

    # Resolve and check everything here, so bad input fails before any cluster starts.
    scene_ref, n_frames, wall = resolve_scene(scene)
    if poses is None:
        poses = initial_poses(wall)
    from problems.instances import check_poses

    poses = check_poses(poses, wall.bound)
    bad = [t.frame for t in tasks if t.frame >= n_frames]
    if bad:
        raise InvalidParameterError(f"frame {bad[0]} is out of range: the scene has frames "
                                    f"0 to {n_frames - 1}")
    _check_solvers({t.solver for t in tasks}, solver_options)
    for c in {t.cameras for t in tasks}:
        if c != poses.shape[0]:
            ring_poses(c, wall)
    ctx = _context(scene_ref, poses, time_limit, config, solver_options)

    if output is not None:
        from coverage_opt.files import output_target

        lock = _output_lock(output_target(output))  # a folder, device: refused here
    else:
        lock = contextlib.nullcontext()
    client = None
    with lock:
        if isinstance(scheduler, (str, os.PathLike)):
            client = scheduler = _connect(scheduler)  # before any output file exists
        try:
            return _solve_into(tasks, scene_ref, ctx, workers, scheduler, output, progress,
                               chunk_size, retries, stats)
        finally:
            if client is not None:
                client.close()


def _connect(address):
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - dask is a declared extra
        raise CoverageOptError(f"--scheduler needs dask.distributed ({exc})") from None
    try:
        timeout = float(os.environ.get("COVERAGE_OPT_CONNECT_TIMEOUT", "10"))
    except ValueError:
        timeout = 10.0
    try:
        return Client(str(address), set_as_default=False, timeout=f"{timeout}s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise CoverageOptError(f"cannot reach the dask scheduler at {str(address)!r}: "
                               f"{_error_text(exc)}") from None


def _solve_into(tasks, scene_ref, ctx, workers, scheduler, output, progress, chunk_size,
                retries, stats) -> list[dict]:
    on_file: dict = {}  # every row of the output file, by task, the last one winning
    tidy = True  # the file holds each task once, sorted, and ends on a whole line
    bad: list = []  # (line, reason) of rows that do not validate
    if output is not None:
        from coverage_opt.cli.common import require_output_folder

        require_output_folder(output)
        old = read_rows(output, invalid=bad)
        foreign = [r for r in old if r.get("sweep") != ctx.digest]
        if foreign:
            raise InvalidFileError(output, "holds rows of another sweep (different scene, "
                                           "poses, time limit, configuration or solver "
                                           "options); choose another output file")
        for r in old:
            on_file[task_key(r)] = r
        keys = [task_key(r) for r in old]
        tidy = not bad and all(a < b for a, b in zip(keys, keys[1:], strict=False))
        if not _ends_whole(output):
            # Drop the cut line first, so that appended rows never follow it.
            _write_sorted(output, on_file.values())
    n_k = len(ctx.config.moves()) if hasattr(ctx.config, "moves") else None
    done = {}
    for k, r in on_file.items():
        if r.get("error") is not None or r.get("status") == "error":
            continue  # a failed task: retried, as documented
        problem = _result_problem(r, n_k) if n_k is not None else None
        if problem is None:
            done[k] = r
        else:
            bad.append((k, problem))
    todo = [t for t in tasks if task_key(t) not in done]
    wanted = {task_key(t) for t in tasks}
    rows = {k: r for k, r in done.items() if k in wanted}
    appender = _Appender(output) if output is not None and todo else None
    bar = _progress(len(tasks), len(tasks) - len(todo), progress)
    try:
        if todo:
            _execute(todo, scene_ref, ctx, workers, scheduler, chunk_size, retries,
                     rows, appender, bar)
    finally:
        if appender is not None:
            appender.close()
        bar.close()
    if output is not None and (todo or not tidy):
        on_file.update(rows)
        for k, _ in bad:  # untrusted rows that this sweep did not recompute
            if isinstance(k, tuple) and k not in rows:
                on_file.pop(k, None)
        _write_sorted(output, on_file.values())
    out = sorted(rows.values(), key=task_key)
    if stats is not None:
        stats.update(tasks=len(tasks), resumed=len(tasks) - len(todo), invalid=len(bad),
                     run=len(todo), failed=sum(r.get("error") is not None for r in out))
    return out


def resolve_scene(scene=None):
    """What a sweep ships for ``scene``, the scene's frame count and its wall.

    A scene file is loaded here once (so a bad file fails before any work starts,
    and a serial sweep reuses it); the built-in scene is not built.

    Returns
    -------
    ref : SceneSpec or Scene
    n_frames : int
    wall : Wall
    """
    from problems.scene import DEFAULT_SCENE, Scene

    if scene is None:
        ref = SceneSpec()
    elif isinstance(scene, (str, os.PathLike)):
        ref = SceneSpec(path=str(Path(scene).resolve()))
    elif isinstance(scene, SceneSpec):
        ref = SceneSpec(**{**scene.__dict__, "path": str(Path(scene.path).resolve())}) \
            if scene.path else scene
    elif isinstance(scene, Scene):
        ref = scene
    else:
        raise InvalidParameterError(f"scene must be a path, SceneSpec or Scene, got "
                                    f"{type(scene).__name__}")
    if isinstance(ref, Scene) or ref.path:
        loaded = _scene_for(ref)
        return ref, loaded.n_frames, loaded.wall
    if ref.name == DEFAULT_SCENE:
        return ref, 562 if ref.frames is None else int(ref.frames), Wall()
    loaded = _scene_for(ref)
    return ref, loaded.n_frames, loaded.wall


def _check_solvers(names, solver_options) -> None:
    from solvers.registry import get_solver_class

    for name in sorted(names):
        cls = get_solver_class(name)  # unknown name: a clear error
        ok, why = cls.available()
        if not ok:
            from coverage_opt.errors import SolverUnavailableError

            raise SolverUnavailableError(f"solver {name!r} is unavailable: {why}")
    for name in dict(solver_options or {}):
        if name not in names:
            raise InvalidParameterError(f"solver_options names {name!r}, which the sweep "
                                        "does not run")


def _progress(total: int, initial: int, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, unit="task", desc="sweep",
                disable=not enabled, smoothing=0.1, dynamic_ncols=True)


def local_cluster(n_workers: int, **kwargs):
    """A ``LocalCluster`` of single-threaded worker processes set up for sweeps.

    ``LocalCluster(n_workers, threads_per_worker=1, processes=True)`` with the
    dashboard on a free port when bokeh is installed, quiet logs, and :data:`WORKER_ENV` in the workers' environment from
    their start (glibc and BLAS read it before any Python code runs).

    Parameters
    ----------
    n_workers : int
    **kwargs
        Further ``LocalCluster`` arguments.
    """
    import dask
    from distributed import LocalCluster

    n_workers = _int(n_workers, "workers", 1)
    # The scheduler's HTTP server always starts; a free port spares the warning when
    # 8787 is taken by another cluster.
    import importlib.util

    # the dashboard needs bokeh (the [dask] extra brings it); without it, none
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
            return LocalCluster(n_workers=n_workers, **opts)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _execute(todo, scene_ref, ctx, workers, scheduler, chunk_size, retries, rows,
             appender, bar) -> None:
    def record(batch):
        for r in batch:
            rows[task_key(r)] = r
        if appender is not None:
            appender.write(batch)
        bar.update(len(batch))

    default_workers = os.cpu_count() or 1
    if workers is None and scheduler is None:
        workers = 0 if len(todo) <= 1 else default_workers
    if workers == 0:
        for chunk in _chunks(todo, chunk_size or 16):
            record(run_chunk(scene_ref, ctx, chunk))
        return

    from distributed import Client

    cluster = client = None
    own = False
    try:
        if scheduler is None:
            cluster = local_cluster(workers)
            client = Client(cluster, set_as_default=False)
            if cluster.scheduler_info.get("services", {}).get("dashboard"):
                import sys

                # a log line, not progress: shown with or without the bar
                bar.write(f"sweep: dask dashboard at {cluster.dashboard_link}", file=sys.stderr)
            own = True
        elif isinstance(scheduler, Client):
            client = scheduler
        else:
            try:
                client = Client(str(scheduler), set_as_default=False, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise CoverageOptError(f"cannot reach the dask scheduler at "
                                       f"{scheduler!r}: {exc}") from None
            own = True
        n_workers = max(1, len(client.nthreads()) or (workers or 1))
        _run_on(client, todo, scene_ref, ctx, chunk_size or _auto_chunk(len(todo), n_workers),
                retries, record)
    finally:
        if own and client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


#: Submissions of a lone task whose worker died before it is reported as at fault.
_LONE_ATTEMPTS = 3


def _run_on(client, todo, scene_ref, ctx, size, retries, record) -> None:
    _chunk_fn = _CHUNK_FN
    from distributed import as_completed

    from problems.scene import Scene

    ref = client.scatter(scene_ref, broadcast=True) if isinstance(scene_ref, Scene) \
        else scene_ref
    futures = {}
    lone_tries: dict[int, int] = {}
    for chunk in _chunks(todo, size):
        fut = client.submit(_chunk_fn, ref, ctx, chunk, retries=retries, pure=False)
        futures[fut] = chunk
    queue = as_completed(list(futures), loop=client.loop)
    for fut in queue:
        chunk = futures.pop(fut)
        try:
            record(fut.result())
        except Exception as exc:  # noqa: BLE001 - worker deaths, lost connections
            if len(chunk) > 1:
                # Run the tasks one by one, so that only the one at fault fails.
                for t in chunk:
                    f1 = client.submit(_chunk_fn, ref, ctx, [t], retries=retries,
                                       pure=False)
                    futures[f1] = [t]
                    queue.add(f1)
            else:
                # A task on the worker that a culprit killed dies with it: try a lone
                # task again (it lands beside other work) before calling it at fault.
                key = id(chunk[0])
                lone_tries[key] = lone_tries.get(key, 0) + 1
                if lone_tries[key] < _LONE_ATTEMPTS:
                    f1 = client.submit(_chunk_fn, ref, ctx, chunk, retries=retries, pure=False)
                    futures[f1] = chunk
                    queue.add(f1)
                else:
                    record([_failed_row(ctx, chunk[0], f"worker: {_error_text(exc)}")])
        finally:
            fut.release()
