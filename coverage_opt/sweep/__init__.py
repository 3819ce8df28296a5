"""Sweeps: many (frame, solver, cameras, budget, seed) tasks, serially or on Dask.

A sweep is a list of :class:`SweepTask` run against one fixed *context*: a scene,
a pose set, an instance configuration and a time limit. Each task builds the
coverage instance of its frame around the poses (the given pose set when the camera
count matches it, else :func:`~problems.poses.ring_poses`) and solves it with a
solver built inside the process that runs it. :func:`solve_many` runs the tasks in
this process or on a ``dask.distributed`` cluster (a local one it starts, or an
existing one by address) through one code path, and writes one JSON line per task.

Output file (JSON lines, one object per task, schema ``coverage-opt/sweep-row@1``):
rows are appended and flushed as tasks finish, so an interrupted sweep keeps its
progress and a rerun with the same file skips finished rows (a truncated last line
from a crash is dropped); when the sweep ends the file is rewritten sorted through a
temporary file and a rename. A crash can therefore leave an unsorted file of whole
rows (plus at most one partial last line that readers drop), never a damaged one.

Rows depend only on the task and the context, never on the number of workers or
the order tasks ran in, except the timing fields ``wall_time_s`` (solve) and
``build_time_s`` (instance build).

The modules: :mod:`~coverage_opt.sweep.tasks` (the task grid),
:mod:`~coverage_opt.sweep.scenes` (the scene shipped to the workers),
:mod:`~coverage_opt.sweep.context` (what the tasks share, the sweep digest),
:mod:`~coverage_opt.sweep.worker` (one chunk of tasks in one process),
:mod:`~coverage_opt.sweep.store` (the output file),
:mod:`~coverage_opt.sweep.cluster` and :mod:`~coverage_opt.sweep.backends` (where the
tasks run), :mod:`~coverage_opt.sweep.run` (:func:`solve_many`).
"""

from coverage_opt.sweep.backends import auto_chunk_size
from coverage_opt.sweep.cluster import WORKER_ENV, local_cluster
from coverage_opt.sweep.run import solve_many
from coverage_opt.sweep.scenes import SceneSpec, cached_scene, resolve_scene
from coverage_opt.sweep.store import ROW_SCHEMA, TIMING_FIELDS, read_rows
from coverage_opt.sweep.tasks import SweepTask, build_tasks, task_key
from coverage_opt.sweep.worker import run_chunk
from problems.poses import ring_poses

__all__ = ["SweepTask", "SceneSpec", "build_tasks", "ring_poses", "solve_many", "read_rows",
           "run_chunk", "resolve_scene", "local_cluster", "WORKER_ENV", "task_key",
           "ROW_SCHEMA", "TIMING_FIELDS", "cached_scene", "auto_chunk_size"]
