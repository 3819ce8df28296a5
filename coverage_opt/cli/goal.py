"""Command ``goal``: goal poses of one frame by iterated solve-and-move."""

from __future__ import annotations

from coverage_opt.cli.common import (
    add_camera_arg,
    add_scene_arg,
    camera_from_args,
    check_frame,
    emit_json,
    nonneg_float,
    nonneg_int,
    poses_from_arg,
    positive_float,
    positive_int,
    require_output_folder,
    scene_from_args,
)
from coverage_opt.cli.progress import add_progress_arg, want_progress
from coverage_opt.cli.progress import log as progress_log
from coverage_opt.errors import InvalidParameterError


def register(sub) -> None:
    """Add the command ``goal`` (with the options of ``--global``).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers of ``coverage-opt`` (``add_subparsers()``).
    """
    p = sub.add_parser(
        "goal", help="goal poses of a frame: solve, move every camera, repeat until all stay",
        description="From start poses (default: Table 1 initial) on frame F, build the "
                    "instance, solve it, move every camera to its chosen candidate and "
                    "repeat (previous-step motion terms carried) until every camera "
                    "chooses stay or --max-iter. Writes coverage-opt/goal-poses@1.")
    add_scene_arg(p)
    p.add_argument("--poses", metavar="POSES.json",
                   help="start poses (goal-poses@1 file; default: Table 1 initial poses)")
    p.add_argument("--frame", type=nonneg_int, required=True, metavar="F")
    p.add_argument("--solver", required=True, metavar="NAME",
                   help="solver name (coverage-opt solvers lists them)")
    p.add_argument("--max-iter", type=positive_int, default=200, metavar="N",
                   help="iteration limit (default 200)")
    p.add_argument("--time-limit", type=positive_float, metavar="S", help="per solve")
    p.add_argument("--seed", type=nonneg_int)
    p.add_argument("--semantics", choices=["binary", "soft"], default="binary")
    p.add_argument("--quiet", action="store_true", help="no per-iteration log on stderr")
    add_camera_arg(p)
    add_progress_arg(p)
    p.add_argument("-o", "--output", metavar="GOAL.json")
    add_global_args(p)
    p.set_defaults(func=cmd_goal)


def add_global_args(p) -> None:
    """Options of ``goal --global``: the exact global stage before the polish.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The parser of the ``goal`` command; the options go in an argument group.
    """
    g = p.add_argument_group(
        "global goal", "--global: every camera chooses among a grid of wall poses "
        "reachable within the horizon (steps share the frames; no two goals closer than "
        "d_col), solved exactly by --global-solver; the result is then polished by the "
        "local iteration with --solver")
    g.add_argument("--global", dest="global_goal", action="store_true",
                   help="global goal poses: exact on the pose grid, then polished")
    g.add_argument("--global-solver", default="bnb", metavar="NAME",
                   help="exact solver of the global stage (default bnb; also milp-highs, cpsat)")
    g.add_argument("--global-time-limit", type=positive_float, default=60.0, metavar="S",
                   help="seconds for the global stage (default 60), a guard behind "
                        "--global-work-limit; past it the best selection is used and its "
                        "gap reported")
    g.add_argument("--global-work-limit", type=positive_int, metavar="N",
                   help="work of the global stage in the solver's unit (bnb, milp-highs: "
                        "nodes, default 300; cpsat: deterministic seconds, default 10): "
                        "the same goal on any machine and load")
    g.add_argument("--pair-rounds", type=nonneg_int, default=20, metavar="N",
                   help="rounds of single and pair moves for each grid selection and "
                        "refinement level (default 20)")
    g.add_argument("--position-step", type=positive_float, default=50.0, metavar="MM",
                   help="spacing of the grid of positions (default 50 mm)")
    g.add_argument("--n-rot", type=positive_int, default=3, metavar="N",
                   help="orientation offsets per axis around the aimed one (default 3)")
    g.add_argument("--rot-spacing", type=nonneg_float, default=0.25, metavar="RAD",
                   help="spacing of the orientation offsets (default 0.25 rad)")
    g.add_argument("--reserve", type=nonneg_int, default=60, metavar="FRAMES",
                   help="frames kept back from the horizon for detours (default 60)")
    g.add_argument("--restarts", type=nonneg_int, default=4, metavar="N",
                   help="seeded greedy restarts of the grid search (default 4)")
    g.add_argument("--keep", type=positive_int, default=3, metavar="N",
                   help="best grid selections polished (default 3)")
    g.add_argument("--refine", type=nonneg_int, default=3, metavar="N",
                   help="refinement levels of each kept grid selection (default 3)")
    g.add_argument("--fine", type=nonneg_int, default=2, metavar="N",
                   help="polish levels at finer lattices, the position step halved each "
                        "time (default 2)")
    g.add_argument("--no-polish", action="store_true",
                   help="keep the global stage's poses as they are")


def cmd_goal(args) -> int:
    """``coverage-opt goal``: goal poses of one frame, written as goal-poses@1.

    The local iteration (solve, move every camera, repeat) from the start poses, or
    with ``--global`` the exact stage on a grid of wall poses followed by the polish.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line: the scene arguments, ``poses``, ``frame``,
        ``solver``, ``max_iter``, ``time_limit``, ``seed``, ``semantics``, ``quiet``,
        ``camera``, ``camera_size``, ``progress``, ``output`` and the options of
        :func:`add_global_args`.

    Returns
    -------
    int
        The exit status, 0.
    """
    from coverage_opt.geometry import CameraModel
    from coverage_opt.goal.dispatch import find_goal_poses
    from problems.instances import InstanceConfig
    from problems.table1 import initial_poses
    from solvers.registry import make_solver

    require_output_folder(args.output)
    solver = make_solver(args.solver)  # an unknown name fails before the scene is built
    scene = scene_from_args(args)
    check_frame(scene, args.frame, args)
    poses = poses_from_arg(args.poses, lambda: initial_poses(scene.wall), scene.wall.bound)
    if poses.shape[0] < 2:  # pragma: no cover - load_poses already refuses
        raise InvalidParameterError("need at least 2 cameras")
    from coverage_opt.cli.interpolate import _warn_collisions

    _warn_collisions(scene, poses, "start", args.frame)
    log = None if args.quiet else progress_log

    camera = camera_from_args(args) or CameraModel()
    if getattr(args, "global_goal", False):
        return _cmd_global(args, scene, poses, solver, log, camera)
    res = find_goal_poses(scene, args.frame, poses, solver=solver, max_iter=args.max_iter,
                          config=InstanceConfig(semantics=args.semantics, camera=camera),
                          time_limit=args.time_limit, seed=args.seed,
                          progress=want_progress(args), log=log)
    _write_goal(res, args.output)
    if args.output:
        state = "converged" if res.converged else f"stopped at --max-iter {args.max_iter}"
        print(f"goal frame {res.frame} with {res.solver}: objective {res.objective_start:.6g} "
              f"-> {res.objective_goal:.6g} in {res.iterations} iterations ({state}), "
              f"{res.wall_time_s:.1f} s -> {args.output}")
    return 0


def _write_goal(res, output) -> None:
    """The goal file: ``res.save(output)`` (GoalResult.save), or its JSON on stdout."""
    if output:
        res.save(output)
    else:
        emit_json(res.to_dict(), None)


def _cmd_global(args, scene, poses, solver, log, camera) -> int:
    from coverage_opt.goal.global_goal import find_global_goal
    from problems.global_instance import GlobalConfig
    from problems.instances import InstanceConfig
    from solvers.registry import make_solver

    gsolver = make_solver(args.global_solver)
    gcfg = GlobalConfig(position_step=args.position_step, n_rot=args.n_rot,
                        rot_spacing=args.rot_spacing, reserve=args.reserve,
                        semantics=args.semantics, camera=camera)
    res = find_global_goal(scene, args.frame, poses, global_config=gcfg,
                           config=InstanceConfig(semantics=args.semantics, camera=camera),
                           global_solver=gsolver, global_time_limit=args.global_time_limit,
                           solver=solver, polish=not args.no_polish, max_iter=args.max_iter,
                           time_limit=args.time_limit, seed=args.seed,
                           restarts=args.restarts, keep=args.keep, refine=args.refine,
                           fine=args.fine, log=log,
                           global_work_limit=("auto" if args.global_work_limit is None
                                              else args.global_work_limit),
                           pair_rounds=args.pair_rounds)
    _write_goal(res, args.output)
    if args.output:
        s = res.search
        state = "proven optimal" if s["proven_optimal"] else (
            f"gap {s['global_gap']:.2%}" if s["global_gap"] is not None else s["global_status"])
        polished = s["objectives"]["polished"]
        print(f"global goal frame {res.frame}: objective {res.objective_start:.6g} -> global "
              f"{s['objectives']['global']:.6g} ({s['solver']}, {state}) -> polished "
              f"{'-' if polished is None else f'{polished:.6g}'}, {s['total_steps']} of "
              f"{s['budget_steps']:g} steps, {res.wall_time_s:.1f} s -> {args.output}")
    return 0
