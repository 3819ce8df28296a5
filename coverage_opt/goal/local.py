"""Goal poses by iterated solve-and-move (the project's conventions (docs/conventions.rst, The coverage problem); the paper's Sec. 3.1).

From start poses on one frame: build the instance at the current poses, solve it,
move every camera to its chosen candidate, rebuild the candidates around the new
poses, and repeat until every camera chooses stay or an iteration limit is reached.
Each camera's motion terms of its last step (``m1*``, ``m2*`` of the chosen
candidate, :func:`coverage_opt.scoring.motion_terms`) enter the next instance's
motion penalty, so a camera that keeps moving the same way pays less than one that
turns round.

The objective of the poses after an iteration equals that iteration's selection
objective (the frame, and so the points and the wall, stay the same), so with a
solver that never returns less than all-stay the objective never falls. A solver
may still return less when all-stay breaks the budget (previous-step terms make
stay cost something); the result then keeps the best poses met, and says so.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from coverage_opt import tolerance
from coverage_opt.errors import InfeasibleError
from coverage_opt.geometry import CameraModel
from coverage_opt.goal.collisions import resolve_collisions
from coverage_opt.model import SolveStatus, evaluate
from coverage_opt.scoring import motion_terms

__all__ = ["GoalIteration", "GoalResult", "GoalRun", "iterate_goal", "local_search_block"]


@dataclass(frozen=True)
class GoalIteration:
    """One solve-and-move step.

    ``objective`` and ``motion_cost`` are those of the chosen selection (the
    objective equals that of the poses after the move); ``moved`` lists the cameras
    whose pose changed.
    """

    iteration: int
    objective: float
    motion_cost: float
    selection: list[int]
    moved: list[int]
    status: str
    solve_time_s: float

    def to_dict(self) -> dict[str, Any]:
        """The step as a JSON-ready dict (one entry of a goal file's ``history``).

        Returns
        -------
        dict
        """
        return {"iteration": self.iteration, "objective": self.objective,
                "motion_cost": self.motion_cost, "selection": self.selection,
                "moved": self.moved, "status": self.status,
                "solve_time_s": self.solve_time_s}


@dataclass
class GoalResult:
    """Outcome of :func:`find_goal_poses`.

    Attributes
    ----------
    poses : ndarray (N_C, 5)
        Goal poses (z on the wall at ``frame``).
    start_poses : ndarray (N_C, 5)
        Start poses, z placed likewise.
    frame : int
    solver : str
    objective_start, objective_goal : float
        Objective of the start and goal poses on ``frame`` (all-stay of the instance
        built at those poses).
    history : list of GoalIteration
    converged : bool
        Every camera chose stay (or a copy of it) at the last iteration.
    best_kept : bool
        The last poses scored lower than poses met earlier, which were kept.
    wall_time_s : float
        Seconds the search took.
    search : dict, optional
        The goal file's ``search`` block (how the goal was found); None: the local
        iteration's at the default lattice (:func:`local_search_block`).
    camera : CameraModel, optional
        The camera the goal was planned with (the file's ``camera`` block); None: the
        default ``CameraModel()``.
    source_units : {"mm", "m"}
        The unit of the recording the scene came from (the file's ``source_units``);
        the poses are in mm whatever it is; pose exports default to it.
    source_to_world : ndarray (4, 4), optional
        The recording's own coordinates to the scene's world (the file's
        ``source_to_world``; :attr:`problems.scenes.Scene.source_to_world`), or None.

    Examples
    --------
    The file ``coverage-opt goal -o`` writes, and back:

    >>> import tempfile
    >>> from pathlib import Path
    >>> from problems import make_scene
    >>> from coverage_opt.goal import find_goal_poses, load_goal
    >>> res = find_goal_poses(make_scene(frames=2, points=200), 1, solver="greedy",
    ...                       max_iter=3)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     res.save(Path(tmp) / "goal.json")
    ...     back = load_goal(Path(tmp) / "goal.json")
    >>> back.to_dict() == res.to_dict()
    True
    """

    poses: np.ndarray
    start_poses: np.ndarray
    frame: int
    solver: str
    objective_start: float
    objective_goal: float
    history: list[GoalIteration] = field(default_factory=list)
    converged: bool = False
    best_kept: bool = False
    wall_time_s: float = 0.0
    search: dict[str, Any] | None = None
    camera: CameraModel | None = None
    source_units: str = "mm"
    source_to_world: np.ndarray | None = None

    @property
    def iterations(self) -> int:
        """Number of solve-and-move steps taken (the length of ``history``)."""
        return len(self.history)

    def summary(self) -> dict[str, Any]:
        """JSON-ready fields for a goal-poses file (besides the cameras).

        Returns
        -------
        dict
            ``objective_start``, ``iterations``, ``converged``, ``best_kept``,
            ``wall_time_s`` and ``history``.
        """
        return {"objective_start": self.objective_start, "iterations": self.iterations,
                "converged": self.converged, "best_kept": self.best_kept,
                "wall_time_s": self.wall_time_s,
                "history": [h.to_dict() for h in self.history]}

    def to_dict(self, *, camera: CameraModel | None = None) -> dict[str, Any]:
        """The ``coverage-opt/goal-poses@1`` object of the goal (what :meth:`save` writes).

        The cameras at the goal poses, ``frame``, ``solver``, ``objective`` (of the
        goal poses), the fields of :meth:`summary`, ``start_poses`` (N_C x 5, z on the
        wall at ``frame``) and the ``search`` block.

        Parameters
        ----------
        camera : CameraModel, optional
            The camera model of the file's ``camera`` block (default: ``self.camera``,
            else ``CameraModel()``).

        Returns
        -------
        dict
            The goal-poses object, ready for JSON.
        """
        from coverage_opt.io import poses_to_dict

        extra = self.summary()
        extra["start_poses"] = np.asarray(self.start_poses, dtype=float).tolist()
        extra["search"] = local_search_block(self) if self.search is None else self.search
        return poses_to_dict(self.poses, frame=self.frame, solver=self.solver,
                             objective=self.objective_goal, extra=extra,
                             camera=self.camera if camera is None else camera,
                             source_units=self.source_units,
                             source_to_world=self.source_to_world)

    def save(self, path: str | os.PathLike[str], *, camera: CameraModel | None = None
             ) -> None:
        """Write the goal file, atomically: exactly what ``coverage-opt goal -o`` writes.

        :func:`coverage_opt.goal.load_goal` reads it back;
        :func:`coverage_opt.io.load_poses` reads its goal poses alone.

        Parameters
        ----------
        path : str or Path
            The file to write (``coverage-opt/goal-poses@1``).
        camera : CameraModel, optional
            The camera model of the file's ``camera`` block (default: ``self.camera``,
            else ``CameraModel()``).
        """
        from coverage_opt.io import write_json

        write_json(path, self.to_dict(camera=camera))


def local_search_block(res: GoalResult, config: Any = None) -> dict[str, Any]:
    """The ``search`` block of a goal file written by the local iteration.

    Parameters
    ----------
    res : GoalResult
        The local iteration's result.
    config : problems.instances.InstanceConfig, optional
        The instances' configuration it ran with (its lattice; default:
        ``InstanceConfig()``).

    Returns
    -------
    dict
        ``method``, ``solver``, ``lattice`` and the start and local ``objectives``.
    """
    from problems.instances import InstanceConfig

    cfg = InstanceConfig() if config is None else config
    return {"method": "local", "solver": res.solver,
            "lattice": {"step_mm": float(cfg.step), "rot_step_rad": float(cfg.rot_step),
                        "scales": [int(s) for s in cfg.scales]},
            "objectives": {"start": float(res.objective_start),
                           "local": float(res.objective_goal)}}


@dataclass
class GoalRun:
    """What :func:`iterate_goal` returns: the start (placed on the wall), its
    objective, the goal poses and their objective, the iterations and how they ended
    (as in :class:`GoalResult`)."""

    start: np.ndarray
    objective_start: float
    poses: np.ndarray
    objective: float
    history: list[GoalIteration]
    converged: bool
    best_kept: bool


def iterate_goal(scene, frame: int, poses, slv, config, *, max_iter: int,
                 time_limit: float | None = None, seed: int | None = None,
                 log: Callable[[str], None] | None = None, bar=None,
                 restrict: Callable | None = None, strict: bool = True,
                 label: str = "iteration") -> GoalRun:
    """The solve-and-move loop shared by the local goal and the global goal's polish.

    Parameters
    ----------
    scene, frame
        The scene and a checked frame index.
    poses : array_like (N_C, 5)
        Start of the iteration.
    slv : Solver
    config : problems.instances.InstanceConfig
        With ``avoid_collisions`` set (goal poses must stay reachable).
    max_iter, time_limit, seed, log
        As in :func:`find_goal_poses`.
    bar : tqdm, optional
        Updated once per iteration.
    restrict : callable, optional
        ``restrict(instance, current_poses) -> instance`` applied to every instance
        built (the global polish uses it to keep the steps from the start within the
        budget).
    strict : bool
        True: an instance no selection fits, a solver without a selection, or a
        collision that cannot be undone within the budget raises
        :class:`~coverage_opt.errors.InfeasibleError`; False: the loop stops there and
        keeps the poses met so far.
    label : str
        First word of each log line.

    Returns
    -------
    GoalRun
    """
    from problems.instances import build_instance

    def _build(current, **prev):
        inst = build_instance(scene, frame, current, config=config, **prev)
        return inst if restrict is None else restrict(inst, current)

    def _stuck(message):
        if strict:
            raise InfeasibleError(message)

    inst = _build(poses)
    current = np.array(inst.metadata["poses"], dtype=float)
    start = current.copy()
    n_c = current.shape[0]
    stay = np.zeros(n_c, dtype=np.int64)
    obj_start = evaluate(inst, stay).objective
    best = (obj_start, current.copy())
    history: list[GoalIteration] = []
    converged = False
    for it in range(1, max_iter + 1):
        if not inst.is_feasible:
            _stuck(f"goal iteration {it}: no selection keeps the budget "
                  f"(cheapest costs {inst.min_motion_cost:.6g} > {inst.budget:.6g})")
            break
        sol = slv.solve(inst, time_limit=time_limit, seed=seed)
        if sol.selection is None:
            _stuck(f"goal iteration {it}: solver {slv.name!r} returned no selection "
                  f"(status {sol.status.value})")
            break
        sel = sol.selection.copy()
        cand = np.array(inst.metadata["candidates"], dtype=float)
        sel = resolve_collisions(current, cand, sel, config.camera.d_col)
        if not np.array_equal(sel, sol.selection):
            # the reverted selection is another answer: re-evaluated, checked
            # against the budget, and no longer the solver's (not "optimal")
            ev = evaluate(inst, sel)
            if not ev.feasible:
                # stay can cost more than a move (previous-step terms): all-stay
                # collides with nobody, else the cheapest selection, if it does not
                for alt in (stay, inst.cheapest_selection()):
                    alt = resolve_collisions(current, cand, alt, config.camera.d_col)
                    if evaluate(inst, alt).feasible:
                        sel, ev = alt, evaluate(inst, alt)
                        break
                else:
                    _stuck(f"goal iteration {it}: undoing colliding moves breaks the "
                          f"budget ({ev.motion_cost:.6g} > {inst.budget:.6g})")
                    break
            stats = dict(sol.stats, collision_revert=True, solver_status=sol.status.value)
            sol = type(sol)(sol.solver, SolveStatus.FEASIBLE, sel, ev.objective,
                            sol.bound, ev.motion_cost, sol.wall_time_s, stats)
        new = cand[np.arange(n_c), sel]
        # a candidate past the bounds is a copy of stay: it is no move (z follows the
        # wall, so only x, y, Q_X, Q_Y are compared)
        dof = [0, 1, 3, 4]
        moved = [int(i) for i in np.flatnonzero(
            (sel != 0) & np.any(new[:, dof] != current[:, dof], axis=1))]
        m1, m2 = motion_terms(current, cand)
        prev_m1, prev_m2 = m1[np.arange(n_c), sel], m2[np.arange(n_c), sel]
        rec = GoalIteration(it, float(sol.objective), float(sol.motion_cost),
                            [int(k) for k in sel], moved, sol.status.value,
                            float(sol.wall_time_s))
        history.append(rec)
        if log is not None:
            log(f"{label} {it:3d}: objective {rec.objective:.6g}, motion cost "
                f"{rec.motion_cost:.4g}, moved {moved if moved else 'none'}")
        if bar is not None:
            bar.update(1)
            bar.set_postfix(objective=f"{rec.objective:.5g}", moved=len(moved))
        if not moved:
            converged = True
            break
        current = new
        if rec.objective > best[0] + tolerance.gain_tol(best[0]):
            best = (rec.objective, current.copy())
        inst = _build(current, prev_m1=prev_m1, prev_m2=prev_m2)

    final_obj = evaluate(inst, stay).objective
    goal, goal_obj, best_kept = current, final_obj, False
    if best[0] > final_obj + tolerance.gain_tol(final_obj):
        goal, goal_obj, best_kept = best[1], best[0], True
        if log is not None:
            log(f"final poses score {final_obj:.6g}; keeping the best met, {goal_obj:.6g}")
    return GoalRun(start, float(obj_start), np.array(goal), float(goal_obj), history,
                   converged, best_kept)
