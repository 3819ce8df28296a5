"""The slow loop's job: goal poses for one frame, solved in the worker process.

:func:`solve_goal` runs in the background process of a
:class:`~coverage_opt.live.LivePlanner` (it is a module-level function, so the
``spawn`` start method can pickle it): the frame becomes a one-frame
:class:`~problems.scenes.Scene`, and :func:`coverage_opt.goal.find_goal_poses`
solves its goal from the warm start (the last goal).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from coverage_opt.geometry import CameraModel, Wall

__all__ = ["solve_goal", "warm_up", "lower_priority"]

#: How much the worker process lowers its priority by default (``os.nice``): the
#: slow loop gives way to the fast one when the cores are busy, without starving
#: behind other processes (:attr:`coverage_opt.live.GoalPolicy.niceness`).
WORKER_NICENESS = 5


def lower_priority(niceness: int = WORKER_NICENESS) -> None:
    """Lower this process's scheduling priority and ignore SIGINT (the worker
    process's initializer; the priority is left where ``os.nice`` is missing or
    refused).

    Parameters
    ----------
    niceness : int
        How much to lower it (``os.nice``; 0: not at all).
    """
    import os
    import signal

    # Ctrl-C in a terminal reaches the whole process group: the planner, not the
    # worker, decides what an interrupt ends (it ends the worker itself)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if niceness <= 0:
        return
    try:
        os.nice(int(niceness))
    except (AttributeError, OSError):
        pass


def warm_up() -> bool:
    """Import what :func:`solve_goal` needs, so the first real job starts at once.

    Returns
    -------
    bool
        True.
    """
    import coverage_opt.goal.dispatch  # noqa: F401
    import problems.instances  # noqa: F401

    return True


def solve_goal(points: np.ndarray, normals: np.ndarray, tool_tip: np.ndarray,
               wall_offset: float, wall: Wall, start: np.ndarray, *, method: str = "local",
               solver: str = "hybrid", max_iter: int = 50, time_limit: float | None = None,
               camera: CameraModel | None = None, eps: float = 10.0,
               seed: int | None = None) -> dict[str, Any]:
    """Goal poses for one frame (what the worker process computes).

    Parameters
    ----------
    points, normals : ndarray (N, 3)
        The frame's cloud (mm) and unit normals.
    tool_tip : ndarray (3,)
        The tool tip (mm).
    wall_offset : float
        The wall's breathing offset at the frame (mm).
    wall : Wall
        The wall.
    start : ndarray (N_C, 5)
        The warm start: the iteration starts from these poses (the last goal).
    method : {"local", "global"}
        :func:`~coverage_opt.goal.find_goal_poses`'s method.
    solver : str
        Solver of the iteration (a registry name).
    max_iter : int
        Iteration limit.
    time_limit : float, optional
        Seconds per solve.
    camera : CameraModel, optional
        The camera model of the instances (default ``CameraModel()``).
    eps : float
        Weight cap distance of W (mm).
    seed : int, optional
        Passed to every solve.

    Returns
    -------
    dict
        ``poses`` (N_C, 5), ``objective`` and ``solve_s`` (seconds in the worker).

    Examples
    --------
    >>> from problems import initial_poses, make_scene
    >>> s = make_scene(frames=1, points=200)
    >>> out = solve_goal(s.points[0], s.normals[0], s.tool_tip[0], 0.0, s.wall,
    ...                  initial_poses(s.wall), solver="greedy", max_iter=3)
    >>> out["poses"].shape
    (6, 5)
    """
    from coverage_opt.goal.dispatch import find_goal_poses
    from problems.instances import InstanceConfig
    from problems.scenes import Scene

    t0 = time.perf_counter()
    pts = np.asarray(points, dtype=float)[None]
    one = Scene(pts, np.asarray(normals, dtype=float)[None],
                np.asarray(tool_tip, dtype=float)[None], np.zeros((1, 3)), np.zeros((1, 2)),
                np.array([float(wall_offset)]), wall=wall, name="live-frame")
    config = InstanceConfig(camera=CameraModel() if camera is None else camera, eps=eps)
    res = find_goal_poses(one, 0, np.asarray(start, dtype=float), solver=solver,
                          max_iter=max_iter, config=config, time_limit=time_limit, seed=seed,
                          progress=False, method=method)
    return {"poses": np.asarray(res.poses, dtype=float), "objective": float(res.objective_goal),
            "solve_s": time.perf_counter() - t0}
