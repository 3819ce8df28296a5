"""Command ``goal``: goal poses of one frame by iterated solve-and-move."""

from __future__ import annotations

from coverage_opt.cli.common import (
    add_scene_arg,
    check_frame,
    emit_json,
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
    add_progress_arg(p)
    p.add_argument("-o", "--output", metavar="GOAL.json")
    p.set_defaults(func=cmd_goal)


def cmd_goal(args) -> int:
    from coverage_opt.goal import find_goal_poses
    from coverage_opt.io import poses_to_dict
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

    res = find_goal_poses(scene, args.frame, poses, solver=solver, max_iter=args.max_iter,
                          config=InstanceConfig(semantics=args.semantics),
                          time_limit=args.time_limit, seed=args.seed,
                          progress=want_progress(args), log=log)
    data = poses_to_dict(res.poses, frame=res.frame, solver=res.solver,
                         objective=res.objective_goal, extra=res.summary())
    emit_json(data, args.output)
    if args.output:
        state = "converged" if res.converged else f"stopped at --max-iter {args.max_iter}"
        print(f"goal frame {res.frame} with {res.solver}: objective {res.objective_start:.6g} "
              f"-> {res.objective_goal:.6g} in {res.iterations} iterations ({state}), "
              f"{res.wall_time_s:.1f} s -> {args.output}")
    return 0
