"""Global goal poses: the best reachable placement, solved exactly, then polished.

The local goal iteration (:func:`coverage_opt.goal.find_goal_poses`) settles on the
first local optimum around its start. Here, on frame F:

1. **global stage**: every camera chooses its goal among a dense grid of wall poses
   (:func:`problems.global_instance.build_global_instance`): the motion cost of a
   candidate is the number of unit interpolation steps from the camera's start, the
   budget the horizon minus a reserve (one action per frame for all cameras
   together, so their steps share the frames), and candidates closer than ``d_col``
   conflict. An exact solver that handles conflicts (``bnb`` by default) solves it;
   the result says whether the optimum is proven, or its gap at the time limit;
2. **grid search** (when the optimum is not proven): seeded greedy restarts beside
   the solver's selection, each improved by moves of one or two cameras at once
   (:class:`GridMoves`); the best distinct selections are kept;
3. **refinement**: each kept selection moves by single and pair moves among poses
   half, then a quarter of the grid's spacing away
   (:func:`problems.global_instance.refined_instance`), within the budget and the
   conflicts;
4. **polish**: the local iteration at the default lattice from each refined
   selection and from the start, each followed by the iteration at finer lattices
   (the position step halved, then quartered), with each iteration's candidates
   restricted so that the steps from the start still fit the budget (a candidate
   that would take a camera past its share of the slack is replaced by a copy of
   stay); the best polished poses are the goal.

The objective of each stage is that of its poses on frame F (the all-stay objective
of the instance built there), so the stages compare directly with the local goal.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from coverage_opt.errors import InfeasibleError, InvalidParameterError
from coverage_opt.goal.grid_moves import GridMoves
from coverage_opt.goal.local import GoalIteration, GoalResult, iterate_goal, local_search_block
from coverage_opt.model import Instance, evaluate, relative_gap
from coverage_opt.validation import check_int, check_number

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from problems.global_instance import GlobalConfig
    from problems.instances import InstanceConfig
    from problems.scenes import Scene
    from solvers.base import Solver

__all__ = ["GlobalGoalResult", "find_global_goal", "random_start_poses", "local_search_block",
           "pose_objective", "best_distinct"]


@dataclass
class GlobalGoalResult(GoalResult):
    """:class:`~coverage_opt.goal.GoalResult` of the global method.

    ``poses`` and ``objective_goal`` are those after the polish (or of the global stage
    when there is none); ``history`` is the polish's. ``global_poses`` and
    ``global_objective`` are the global stage's; ``search`` is the goal file's
    ``search`` block (method, densities, reserve, solvers, whether the global stage
    is a proven optimum or its gap, objectives per stage, steps against the budget).
    """

    global_poses: np.ndarray | None = None
    global_objective: float = float("nan")
    search: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """JSON-ready fields for a goal-poses file: :meth:`GoalResult.summary` and the
        ``search`` block.

        Returns
        -------
        dict
        """
        out = super().summary()
        out["search"] = self.search
        return out


def pose_objective(scene, frame: int, poses, config=None) -> float:
    """Objective of ``poses`` on ``frame``: all-stay of the instance built there.

    Parameters
    ----------
    scene : problems.scenes.Scene
        The scene.
    frame : int
        Index of the frame.
    poses : array_like (N_C, 5)
        Camera poses.
    config : problems.instances.InstanceConfig, optional
        How the instance is built (default: ``InstanceConfig()``).

    Returns
    -------
    float
    """
    from problems.instances import InstanceConfig, build_instance

    inst = build_instance(scene, frame, poses, config=InstanceConfig() if config is None
                          else config)
    return float(evaluate(inst, np.zeros(inst.n_cameras, dtype=np.int64)).objective)


def random_start_poses(scene, n_cameras: int = 6, seed=None, *, radius: float = 150.0,
                       tilt: float = 0.3, min_distance: float = 22.5) -> np.ndarray:
    """Seeded random start poses: positions uniform in a disc of ``radius`` mm (at
    least ``min_distance`` apart), each looking at the scene's centre (the origin at
    mid height) with a uniform tilt in ``[-tilt, tilt]`` per axis; z on the wall at
    breathing offset 0.

    Parameters
    ----------
    scene : problems.scenes.Scene
        Its wall places the poses.
    n_cameras : int
        Number of cameras.
    seed : int or numpy.random.Generator, optional
        Seed of :func:`numpy.random.default_rng`.
    radius : float
        Radius of the disc of positions (mm).
    tilt : float
        Largest tilt off the aim, per rotation axis (rad).
    min_distance : float
        Smallest distance between two positions (mm).

    Returns
    -------
    ndarray (n_cameras, 5)

    Examples
    --------
    >>> from problems import make_scene
    >>> p = random_start_poses(make_scene(frames=1, points=100), 4, seed=1)
    >>> p.shape
    (4, 5)
    """
    from problems.global_instance import aim_rotation

    rng = np.random.default_rng(seed)
    wall = scene.wall
    pos: list = []
    while len(pos) < n_cameras:
        r = radius * np.sqrt(rng.random())
        t = 2 * np.pi * rng.random()
        p = np.array([r * np.cos(t), r * np.sin(t)])
        if all(np.linalg.norm(p - q) >= min_distance for q in pos):
            pos.append(p)
    xy = np.array(pos)
    poses = np.column_stack([xy, np.zeros(n_cameras), np.zeros(n_cameras),
                             np.zeros(n_cameras)])
    poses = wall.place(poses, 0.0)
    aim = aim_rotation(poses[:, :3], np.array([0.0, 0.0, 70.0]))
    poses[:, 3:5] = aim + rng.uniform(-tilt, tilt, (n_cameras, 2))
    return poses


def best_distinct(inst: Instance, pool, keep: int) -> list:
    """The ``keep`` best feasible selections of ``pool`` on ``inst``, as (selection
    tuple, objective), best first and fewer steps first among equal objectives. Of
    selections that place the same poses on different cameras (a swap), which cover
    alike, only the first in that order is kept.

    Parameters
    ----------
    inst : Instance
        The instance; with ``metadata["candidates"]`` the swaps are recognised.
    pool : iterable of array_like of int
        Selections (one candidate index per camera).
    keep : int
        How many to return at most.

    Returns
    -------
    list of tuple
        ``(selection tuple, objective)`` pairs.

    Examples
    --------
    >>> p, q = [0, 0, 270, 0, 0], [40, 0, 270, 0, 0]
    >>> inst = Instance(np.ones((2, 2, 1)), np.ones(1), np.zeros((2, 2)),
    ...                 metadata={"candidates": [[p, q], [q, p]]})
    >>> best_distinct(inst, [[0, 0], [1, 1], [0, 0]], 5)   # [1, 1] swaps the poses of [0, 0]
    [((0, 0), 1.0)]
    """
    n_c = inst.n_cameras
    cand = inst.metadata.get("candidates")
    cand = None if cand is None else np.asarray(cand, dtype=float)
    scored = []
    for s in pool:
        ev = evaluate(inst, np.asarray(s, dtype=np.int64))
        if ev.feasible:
            scored.append((-float(ev.objective), float(ev.motion_cost), tuple(int(k) for k in s)))
    ranked: list = []
    seen: set = set()
    for neg, _, key in sorted(scored):
        if cand is None:
            where: tuple = key
        else:
            where = tuple(sorted(map(tuple, np.round(cand[np.arange(n_c), key], 9).tolist())))
        if where not in seen and len(ranked) < keep:
            seen.add(where)
            ranked.append((key, -neg))
    return ranked


def _restricted(inst: Instance, start, current, budget: float, trans: float, wall) -> Instance:
    """``inst`` with candidates that would break the step budget, or that the step
    lattice cannot reach, turned into stay."""
    from problems.global_instance import lattice_reachable, unit_steps

    cand = np.array(inst.metadata["candidates"], dtype=float)
    n_c = cand.shape[0]
    steps = unit_steps(start, cand, trans)                          # (N_C, N_K)
    now = unit_steps(start, current[:, None, :], trans)[:, 0]       # (N_C,)
    slack = budget - float(now.sum())
    share = np.floor(max(slack, 0.0) / n_c)
    bad = ((steps - now[:, None]) > share) | ~lattice_reachable(start, cand, trans, wall)
    bad[:, 0] = False
    if not bad.any():
        return inst
    a = np.array(inst.coverage)
    m = np.array(inst.motion_cost)
    ii, kk = np.nonzero(bad)
    a[ii, kk] = a[ii, 0]
    m[ii, kk] = m[ii, 0]
    cand[ii, kk] = cand[ii, 0]
    meta = dict(inst.metadata, candidates=cand.tolist())
    return Instance(a, inst.weights, m, budget=inst.budget, semantics=inst.semantics,
                    metadata=meta)


def _refine(scene, frame, start, poses, gcfg, levels, move_time, rounds, stops):
    """``poses`` moved by single and pair moves on ever finer instances around them
    (``stops`` gets what ended the moves of each level)."""
    from problems.global_instance import refined_instance

    p = np.array(poses, dtype=float)
    obj = None
    for lev in range(1, levels + 1):
        inst = refined_instance(scene, frame, start, p, gcfg.position_step / 2**lev,
                                gcfg.rot_spacing / 2**lev, gcfg)
        zero = np.zeros(inst.n_cameras, dtype=np.int64)
        if move_time > 0 and rounds != 0:
            moves = GridMoves(inst)
            sel = moves.improve(zero, time_limit=move_time, max_rounds=rounds)
            stops.append(_moves_stop(moves))
        else:
            sel = zero
        cand = np.array(inst.metadata["candidates"], dtype=float)
        p = cand[np.arange(inst.n_cameras), sel]
        obj = float(evaluate(inst, sel).objective)
    if obj is None:  # no refinement level: the grid poses' objective, with the grid's camera
        from problems.instances import InstanceConfig

        obj = pose_objective(scene, frame, p, InstanceConfig(semantics=gcfg.semantics,
                                                             camera=gcfg.camera))
    return p, obj


def _reproducible(proven: bool, sol: Any, stops: list[dict[str, Any]],
                  polish_stop: str) -> bool:
    """Whether no stage of a global goal was ended by the clock (then the same inputs
    and seed give the same goal on any machine)."""
    global_ok = proven or sol.stats.get("stopped_by") == "work"
    return bool(global_ok and all(s["stopped_by"] != "time" for s in stops)
                and polish_stop != "time")


def _moves_stop(moves: GridMoves) -> dict[str, Any]:
    """What ended a run of :meth:`GridMoves.improve`, for the goal file."""
    return {"stopped_by": moves.stopped_by, "rounds": int(moves.rounds)}


#: The work limit of the global stage by the solver's work unit (``global_work_limit=
#: "auto"``): about 3 s of ``bnb`` on the built-in scene's global instance on a
#: 2-core machine; the result is the same on any machine and load.
GLOBAL_WORK_LIMITS = {"nodes": 300, "deterministic seconds": 10}


def _polish(scene: Scene, frame: int, start: np.ndarray, poses: ArrayLike, budget: float,
            slv: Solver, config: InstanceConfig, max_iter: int, time_limit: float | None,
            seed: int | None, log: Callable[[str], None] | None, fine: int = 0
            ) -> tuple[np.ndarray, float, list[GoalIteration], bool, bool, float]:
    """The local iteration from ``poses`` within the step budget (see the module), then
    ``fine`` more from where it settled with the lattice's position step halved each
    time."""
    trans = scene.d_m / 100.0
    p = np.array(poses, dtype=float)
    history: list[GoalIteration] = []
    for lev in range(fine + 1):
        cfg = config if lev == 0 else replace(config, step=config.step / 2**lev)
        run = iterate_goal(scene, frame, p, slv, cfg,
                           max_iter=max_iter, time_limit=time_limit, seed=seed, log=log,
                           restrict=lambda inst, current: _restricted(
                               inst, start, current, budget, trans, scene.wall),
                           strict=False, label="polish" if lev == 0 else f"polish/{2**lev}")
        p = run.poses
        history += run.history
        if lev == 0:
            settled = run.objective  # at the default lattice
    return run.poses, run.objective, history, run.converged, run.best_kept, settled


def find_global_goal(scene: Scene, frame: int, start_poses: ArrayLike | None = None, *,
                     global_config: GlobalConfig | None = None,
                     global_solver: str | Solver = "bnb",
                     global_time_limit: float | None = 60.0, solver: str | Solver = "bnb",
                     polish: bool = True, max_iter: int = 200,
                     config: InstanceConfig | None = None,
                     time_limit: float | None = None, seed: int | None = None,
                     pair_time: float = 60.0, restarts: int = 4, keep: int = 3,
                     polish_start: bool = True, refine: int = 3, fine: int = 2,
                     global_work_limit: int | str | None = "auto",
                     pair_rounds: int | None = 20,
                     log: Callable[[str], None] | None = None) -> GlobalGoalResult:
    """Global goal poses for ``frame``: exact on the global instance, then polished.

    Parameters
    ----------
    scene : problems.scenes.Scene
    frame : int
    start_poses : array_like (N_C, 5), optional
        Default: the Table 1 initial poses.
    global_config : problems.global_instance.GlobalConfig, optional
        Grid densities, reserve, horizon.
    global_solver : str or Solver
        An exact solver that handles conflicts (``bnb``, ``milp-highs``, ``cpsat``).
    global_time_limit : float or None
        Seconds for the global stage: a guard behind ``global_work_limit``; past it
        the best selection found is used and its gap reported (and the result then
        depends on the machine's speed: the goal file's ``stages`` say so).
    solver : str or Solver
        Solver of the polish (any registered one).
    polish : bool
        Run the polish.
    max_iter, config, time_limit, seed
        Of the polish, as in :func:`coverage_opt.goal.find_goal_poses`.
    pair_time : float
        Seconds of single and pair moves (:class:`GridMoves`) for each grid selection
        that is not a proven optimum, and for each level of refinement (0: none): a
        guard behind ``pair_rounds``.
    restarts : int
        Seeded greedy starts on the global instance (:meth:`GridMoves.construct`,
        drawn from ``seed``, 0 when None), each improved by moves, beside the exact
        stage's selection; unused when the exact stage proves its optimum.
    keep : int
        The best distinct grid selections polished (>= 1).
    refine : int
        Levels of refinement of each kept grid selection before its polish (0: none;
        none without the polish):
        level ``l`` moves the cameras by single and pair moves among the poses
        ``position_step / 2**l`` mm and ``rot_spacing / 2**l`` rad away
        (:func:`problems.global_instance.refined_instance`), within the budget and
        the conflicts.
    polish_start : bool
        Also polish from the start poses (the local iteration within the budget), so
        the result is never below the local goal reached from the start.
    fine : int
        After each polish settles, this many more with the lattice's position step
        halved each time (0: none): the goal lies nearer the optimum of its basin
        than the default lattice's spacing.
    global_work_limit : int, "auto" or None
        The work of the global stage in the solver's unit (``bnb`` and ``milp-highs``:
        nodes, ``cpsat``: deterministic seconds; "auto": :data:`GLOBAL_WORK_LIMITS`;
        None: the clock alone). With it and ``pair_rounds`` the same inputs and seed
        give the same poses on any machine and load.
    pair_rounds : int or None
        Rounds of moves (:meth:`GridMoves.improve`) for each grid selection and each
        level of refinement (None: until none gains or ``pair_time``).
    log : callable, optional
        One line per stage and polish iteration.

    Returns
    -------
    GlobalGoalResult
        Its ``search["stages"]`` says which limit ended each stage: ``"done"`` (the
        stage finished: a proof, moves that no longer gain), ``"work"``, ``"rounds"``
        (a count: reproducible) or ``"time"`` (the clock guard: not reproducible).

    Examples
    --------
    >>> from problems import make_scene
    >>> from problems.global_instance import GlobalConfig
    >>> scene = make_scene(frames=300, points=300)
    >>> res = find_global_goal(scene, 299, global_config=GlobalConfig(position_step=100),
    ...                        global_time_limit=2, pair_time=1, restarts=1, keep=1,
    ...                        solver="greedy")
    >>> res.search["method"], res.objective_goal >= res.global_objective - 1e-9
    ('global', True)
    """
    from problems.global_instance import GlobalConfig, build_global_instance, unit_steps
    from problems.instances import InstanceConfig
    from problems.table1 import initial_poses
    from solvers.base import Solver
    from solvers.registry import make_solver

    check_int(max_iter, "max_iter", min=1)
    for name, val, low in (("restarts", restarts, 0), ("keep", keep, 1), ("refine", refine, 0),
                           ("fine", fine, 0)):
        check_int(val, name, min=low)
    check_number(pair_time, "pair_time", min=0, unit=" s")
    if pair_rounds is not None:
        check_int(pair_rounds, "pair_rounds", min=0)
    gcfg = GlobalConfig() if global_config is None else global_config
    gslv = global_solver if isinstance(global_solver, Solver) else make_solver(str(global_solver))
    if isinstance(global_work_limit, str):
        if global_work_limit != "auto":
            raise InvalidParameterError(
                f"global_work_limit must be an integer >= 1, 'auto' or None, got "
                f"{global_work_limit!r}")
        work = GLOBAL_WORK_LIMITS.get(gslv.work_unit) if gslv.work_unit else None
    elif global_work_limit is not None:
        check_int(global_work_limit, "global_work_limit", min=1)
        work = int(global_work_limit)
    else:
        work = None
    pslv = solver if isinstance(solver, Solver) else make_solver(str(solver))
    if not gslv.supports_conflicts:
        raise InvalidParameterError(
            f"global solver {gslv.name!r} does not handle conflicts; use bnb, milp-highs "
            "or cpsat")
    config = replace(InstanceConfig(semantics=gcfg.semantics) if config is None else config,
                     avoid_collisions=True)
    frame = scene.check_frame(frame)
    t0 = time.perf_counter()
    poses = initial_poses(scene.wall) if start_poses is None else start_poses
    inst = build_global_instance(scene, frame, poses, gcfg)
    start = np.array(inst.metadata["poses"], dtype=float)
    t_build = time.perf_counter() - t0
    if log is not None:
        n_conflicts = 0 if inst.conflicts is None else len(inst.conflicts)
        log(f"global instance: {inst.n_cameras} cameras x {inst.n_candidates} candidates x "
            f"{inst.n_points} points, {n_conflicts} conflicts, budget "
            f"{inst.budget:g} steps ({t_build:.1f} s)")
    sol = gslv.solve(inst, time_limit=global_time_limit, seed=seed, work_limit=work)
    if sol.selection is None or sol.objective is None:  # both or neither (solvers.base)
        raise InfeasibleError(
            f"global stage: solver {gslv.name!r} found no selection (status {sol.status.value})")
    cand = np.array(inst.metadata["candidates"], dtype=float)
    n_c = cand.shape[0]
    exact_obj = float(sol.objective)
    proven = sol.status.value == "optimal"
    if log is not None:
        state = "proven optimal" if proven else (
            f"{sol.status.value}, gap {sol.gap:.2%}" if sol.gap is not None else
            sol.status.value)
        log(f"global stage with {gslv.name}: objective {exact_obj:.6g} ({state}, "
            f"{sol.wall_time_s:.1f} s)")
    # the grid selections: the exact stage's, and when it is no proven optimum, seeded
    # greedy restarts, each improved by single and pair moves
    t_moves = time.perf_counter()
    pool = [np.array(sol.selection, dtype=np.int64)]
    move_stops: list[dict[str, Any]] = []
    if not proven:
        moves = GridMoves(inst)
        rng = np.random.default_rng(0 if seed is None else seed)
        pool += [s for s in (moves.construct(rng) for _ in range(restarts)) if s is not None]
        if pair_time > 0 and pair_rounds != 0:
            improved = []
            for s in pool:
                improved.append(moves.improve(s, time_limit=pair_time, max_rounds=pair_rounds))
                move_stops.append(_moves_stop(moves))
            pool = improved
        if log is not None:
            log(f"moves on the global instance: {exact_obj:.6g} -> "
                f"{[round(float(evaluate(inst, s).objective), 4) for s in pool]}")
    t_moves = time.perf_counter() - t_moves
    ranked = best_distinct(inst, pool, keep)
    obj_start = pose_objective(scene, frame, start, config)
    trans = scene.d_m / 100.0
    assert inst.budget is not None  # build_global_instance always sets the step budget
    budget = float(inst.budget)
    # each kept grid selection (and the start) polished; the best polished poses win
    seeds = [("grid", cand[np.arange(n_c), np.array(k)]) for k, _ in ranked]
    if polish and polish_start:
        seeds.append(("start", start))
    tried: list[tuple[Any, ...]] = []
    refine_stops: list[dict[str, Any]] = []
    for kind, p in seeds:
        g_obj = pose_objective(scene, frame, p, config)
        r_obj = g_obj
        if kind == "grid" and refine and polish:
            p, r_obj = _refine(scene, frame, start, p, gcfg, refine, pair_time, pair_rounds,
                               refine_stops)
        if polish:
            out = _polish(scene, frame, start, p, budget, pslv, config, max_iter,
                          time_limit, seed, log, fine)
        else:
            out = (p, g_obj, [], True, False, g_obj)
        tried.append((kind, p, g_obj) + tuple(out) + (r_obj,))
        if log is not None:
            log(f"{kind} seed: {g_obj:.6g} -> refined {r_obj:.6g} -> polished {out[1]:.6g}")
    best = max(range(len(tried)), key=lambda t: (tried[t][4], -t))
    kind, _, _, final, final_obj, history, converged, best_kept, _, _ = tried[best]
    # the global stage's result: the best grid selection
    gposes, g_obj = cand[np.arange(n_c), np.array(ranked[0][0])], tried[0][2]
    steps = unit_steps(start, final[:, None, :], trans)[:, 0]
    # the gap of the best grid selection; a solver stopped before its first bound
    # leaves the total weight, which bounds every selection
    if sol.bound is not None and (proven or float(sol.bound) <= float(inst.weights.sum())):
        bound, bound_source = float(sol.bound), "solver"
    else:
        bound, bound_source = float(inst.weights.sum()), "total weight"
    gap = relative_gap(bound, ranked[0][1]) if ranked else sol.gap
    # a polish solve that hit its time limit makes the polish depend on the clock
    polish_stop = "time" if any(it.status == "time_limit" for t in tried for it in t[5]) \
        else "done"
    search = {
        "method": "global",
        "densities": gcfg.densities(),
        "candidates_per_camera": int(inst.n_candidates),
        "reserve": int(gcfg.reserve),
        "horizon": int(inst.metadata["horizon"]),
        "budget_steps": budget,
        "solver": gslv.name,
        "polish_solver": pslv.name if polish else None,
        "global_status": sol.status.value,
        "proven_optimal": bool(proven),
        "global_bound": bound,
        "global_bound_source": bound_source,
        "global_gap": gap,
        "global_time_s": float(sol.wall_time_s),
        "stages": {
            "global": {"stopped_by": "done" if proven else str(
                           sol.stats.get("stopped_by", "time")),
                       "work_limit": work, "work_unit": gslv.work_unit,
                       "time_limit_s": global_time_limit},
            "moves": move_stops,
            "refine": refine_stops,
            "polish": {"stopped_by": polish_stop, "time_limit_s": time_limit},
            "reproducible": _reproducible(proven, sol, move_stops + refine_stops,
                                          polish_stop),
        },
        "build_time_s": float(t_build),
        "pair_moves_time_s": float(t_moves),
        "restarts": int(restarts) if not proven else 0,
        "fine_levels": int(fine) if polish else 0,
        "refine_levels": int(refine),
        "kept": [{"seed": t[0], "global": float(t[2]), "refined": float(t[9]),
                  "settled": float(t[8]), "polished": float(t[4])} for t in tried],
        "chosen": kind,
        "objectives": {"start": float(obj_start), "global_solver": exact_obj,
                       "global": float(g_obj),
                       "polished": float(final_obj) if polish else None},
        "steps": [int(s) for s in steps],
        "total_steps": int(steps.sum()),
    }
    return GlobalGoalResult(
        poses=np.array(final), start_poses=start, frame=int(frame), solver=pslv.name,
        objective_start=float(obj_start), objective_goal=float(final_obj), history=history,
        converged=converged, best_kept=best_kept, wall_time_s=time.perf_counter() - t0,
        global_poses=gposes, global_objective=float(g_obj), search=search,
        camera=config.camera, source_units=scene.source_units,
        source_to_world=scene.source_to_world)
