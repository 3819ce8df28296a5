"""Goal poses in one call: the local iteration or the global goal, chosen by ``method``;
and the goal files: :meth:`GoalResult.save` writes them, :func:`load_goal` reads them.

(:func:`coverage_opt.io.export_poses.load_goal` is another function: it reads the
export files of ``coverage-opt export-poses``, not goal files.)
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from coverage_opt.errors import InvalidParameterError
from coverage_opt.goal.global_goal import GlobalGoalResult, find_global_goal
from coverage_opt.goal.local import GoalIteration, GoalResult, iterate_goal, local_search_block
from coverage_opt.progress import show_progress as _want_progress
from coverage_opt.validation import check_choice, check_int

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from problems.instances import InstanceConfig
    from problems.scenes import Scene
    from solvers.base import Solver

__all__ = ["find_goal_poses", "load_goal", "goal_from_dict"]


def find_goal_poses(scene: Scene, frame: int, start_poses: ArrayLike | None = None, *,
                    solver: str | Solver = "hybrid", max_iter: int = 200,
                    config: InstanceConfig | None = None, time_limit: float | None = None,
                    seed: int | None = None, progress: bool | None = None,
                    log: Callable[[str], None] | None = None, method: str = "local",
                    **global_options: Any) -> GoalResult:
    """Goal poses for ``frame`` by iterated solve-and-move.

    ``method="global"`` instead solves the global goal instance exactly and polishes
    the result with this iteration (:func:`coverage_opt.goal.global_goal.find_global_goal`,
    which takes ``global_options``: ``global_config``, ``global_solver``,
    ``global_work_limit``, ``global_time_limit``, ``pair_rounds``, ``polish``, ...);
    ``solver`` is then the polish's.

    Parameters
    ----------
    scene : problems.scenes.Scene
        The scene whose frame the goal is for.
    frame : int
        Index of the frame.
    start_poses : array_like (N_C, 5), optional
        Default: the Table 1 initial poses.
    solver : str or Solver
        Registry name or a solver object.
    max_iter : int
        Iteration limit (>= 1).
    config : problems.instances.InstanceConfig, optional
        How the instances are built (default: ``InstanceConfig()``);
        ``avoid_collisions`` is always set.
    time_limit : float, optional
        Per solve, in seconds.
    seed : int, optional
        Passed to every solve.
    progress : bool, optional
        A tqdm progress bar on stderr (local method); None: only when stderr is a
        terminal.
    log : callable, optional
        Called with one line per iteration (objective, motion cost, moved cameras).
    method : {"local", "global"}
        The local iteration, or the global goal polished by it.
    **global_options
        Keyword arguments of :func:`~coverage_opt.goal.global_goal.find_global_goal`
        (``method="global"`` only).

    Returns
    -------
    GoalResult
        A :class:`~coverage_opt.goal.global_goal.GlobalGoalResult` with
        ``method="global"``. :meth:`GoalResult.save` writes the file
        ``coverage-opt goal -o`` writes; :func:`load_goal` reads it back.

    Examples
    --------
    >>> from problems import make_scene
    >>> scene = make_scene(frames=2, points=300)
    >>> res = find_goal_poses(scene, 1, solver="greedy", max_iter=5)
    >>> res.objective_goal >= res.objective_start
    True
    """
    from problems.instances import InstanceConfig
    from problems.table1 import initial_poses
    from solvers.base import Solver
    from solvers.registry import make_solver

    check_choice(method, "method", ("local", "global"))
    if method == "global":
        return find_global_goal(scene, frame, start_poses, solver=solver, max_iter=max_iter,
                                config=config, time_limit=time_limit, seed=seed, log=log,
                                **global_options)
    if global_options:
        raise InvalidParameterError(
            f"options {sorted(global_options)} apply only to method='global'")
    check_int(max_iter, "max_iter", min=1)
    from dataclasses import replace

    # goal poses must stay reachable: no candidate may collide with another camera
    config = replace(InstanceConfig() if config is None else config, avoid_collisions=True)
    slv = solver if isinstance(solver, Solver) else make_solver(str(solver))
    frame = scene.check_frame(frame)
    poses = initial_poses(scene.wall) if start_poses is None else start_poses
    t0 = time.perf_counter()
    bar = None
    if _want_progress(progress):
        from tqdm import tqdm

        bar = tqdm(total=max_iter, desc=f"goal f{frame} {slv.name}", unit="it",
                   file=sys.stderr, leave=False, dynamic_ncols=True)
    try:
        run = iterate_goal(scene, frame, poses, slv, config, max_iter=max_iter,
                           time_limit=time_limit, seed=seed, log=log, bar=bar)
    finally:
        if bar is not None:
            bar.close()
    goal, goal_obj = run.poses, run.objective
    res = GoalResult(poses=np.array(goal), start_poses=run.start, frame=int(frame),
                     solver=slv.name, objective_start=float(run.objective_start),
                     objective_goal=float(goal_obj), history=run.history,
                     converged=run.converged, best_kept=run.best_kept,
                     wall_time_s=time.perf_counter() - t0, camera=config.camera,
                     source_units=scene.source_units, source_to_world=scene.source_to_world)
    res.search = local_search_block(res, config)
    return res




def goal_from_dict(data: dict[str, Any],
                   path: str | os.PathLike[str] = "<goal>") -> GoalResult:
    """The :class:`GoalResult` of a goal-poses object (:meth:`GoalResult.to_dict`).

    Parameters
    ----------
    data : dict
        A parsed ``coverage-opt/goal-poses@1`` object with the goal fields.
    path : str or Path
        How errors name the source.

    Returns
    -------
    GoalResult
        A :class:`~coverage_opt.goal.global_goal.GlobalGoalResult` when the ``search``
        block's method is ``global`` (its ``global_objective`` from the block; its
        ``global_poses`` None, the file does not hold them).

    Raises
    ------
    InvalidFileError
        For an object that is not a goal file or has a malformed field.
    """
    from coverage_opt.io import camera_from_dict, goal_fields, poses_from_dict
    from coverage_opt.io.poses import check_rigid, source_units_field

    poses = poses_from_dict(data, path)
    f = goal_fields(data, path)
    history = [GoalIteration(**h) for h in f["history"]]
    camera = camera_from_dict(data["camera"], path) if "camera" in data else None
    common: dict[str, Any] = dict(
        poses=poses, start_poses=f["start_poses"], frame=f["frame"], solver=f["solver"],
        objective_start=f["objective_start"], objective_goal=f["objective"],
        history=history, converged=f["converged"], best_kept=f["best_kept"],
        wall_time_s=f["wall_time_s"], camera=camera,
        source_units=source_units_field(data, path),
        source_to_world=(None if data.get("source_to_world") is None
                         else check_rigid(data["source_to_world"], path)))
    search = f["search"]
    if search is not None and search["method"] == "global":
        objectives = search.get("objectives")
        g_obj = objectives.get("global") if isinstance(objectives, dict) else None
        return GlobalGoalResult(**common, search=search, global_objective=float(
            g_obj if isinstance(g_obj, (int, float)) else float("nan")))
    return GoalResult(**common, search=search)


def load_goal(path: str | os.PathLike[str], bound: float | None = None) -> GoalResult:
    """Read a goal file: what :meth:`GoalResult.save` and ``coverage-opt goal -o`` write.

    The goal and start poses, frame, solver, objectives, history, ``converged``,
    ``best_kept``, the wall time and the ``search`` block come back, so that
    ``load_goal(p).to_dict()`` equals the ``to_dict()`` of the result that wrote ``p``
    (with the default camera). :func:`coverage_opt.io.load_poses` reads the poses of
    any pose file; :func:`coverage_opt.io.export_poses.load_goal` reads export files.

    Parameters
    ----------
    path : str or Path
        The goal file (``coverage-opt/goal-poses@1``).
    bound : float, optional
        The goal and start poses must lie within ``|x|, |y| <= bound`` (mm) and on the
        wall's footprint (default :data:`coverage_opt.geometry.XY_BOUND`, as
        :func:`~coverage_opt.io.load_poses`).

    Returns
    -------
    GoalResult
        A :class:`~coverage_opt.goal.global_goal.GlobalGoalResult` for a global goal.

    Raises
    ------
    InvalidFileError
        For a file that is not a goal file, a malformed field, or poses out of bounds.
    """
    from coverage_opt.errors import CoverageOptError, InvalidFileError
    from coverage_opt.geometry import XY_BOUND, check_poses
    from coverage_opt.io import POSES_SCHEMA, read_json

    res = goal_from_dict(read_json(path, POSES_SCHEMA), path)
    limit = XY_BOUND if bound is None else bound
    try:
        check_poses(res.poses, limit)
        check_poses(res.start_poses, limit, "start poses")
    except CoverageOptError as exc:
        raise InvalidFileError(path, str(exc)) from None
    return res
