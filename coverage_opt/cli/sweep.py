"""Command ``sweep``: solve many frames, solvers and settings, locally or on Dask."""

from __future__ import annotations

import sys

from coverage_opt.cli.common import (
    MAX_FLAG_INT,
    add_camera_arg,
    add_scene_arg,
    camera_from_args,
    flags_in_errors,
    nonneg_int,
    poses_from_arg,
    positive_float,
)
from coverage_opt.cli.progress import add_progress_arg, want_progress
from coverage_opt.errors import InvalidParameterError
from coverage_opt.validation import check_int


def register(sub) -> None:
    """Add the command ``sweep``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers of ``coverage-opt`` (``add_subparsers()``).
    """
    p = sub.add_parser(
        "sweep", help="solve every (frame, solver, cameras, budget, seed), one JSON line each",
        description="Build the instance of each frame around the poses and solve it with "
                    "each solver and setting; one JSON line per task in the output file. "
                    "Rerunning with the same output file skips finished tasks. Without "
                    "--workers or --scheduler a local Dask cluster with one worker process "
                    "per core is started (serial for a single task).")
    p.add_argument("--frames", required=True, metavar="A:B[:STEP]",
                   help="frames as a Python slice, B exclusive (B empty: to the end), or F")
    p.add_argument("--solver", required=True, metavar="NAME[,NAME...]")
    p.add_argument("--cameras", metavar="N,...",
                   help="camera counts (default: the pose set's); a count other than the "
                        "pose set's uses a ring of cameras on the wall")
    p.add_argument("--budgets", metavar="B,...",
                   help="motion budgets T_M, 'none' for no budget (default 40)")
    p.add_argument("--seeds", metavar="S,...", help="solver seeds (default 0)")
    add_scene_arg(p)
    p.add_argument("--poses", metavar="POSES.json", help="default: Table 1 initial poses")
    p.add_argument("--time-limit", type=positive_float, metavar="S", help="seconds per solve")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=nonneg_int, metavar="N",
                   help="start a local cluster of N worker processes (0: serial, in process)")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="use a running Dask scheduler, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--chunk-size", type=nonneg_int, metavar="K",
                   help="tasks per worker call (default: about 8 calls per worker, <= 16)")
    add_camera_arg(p)
    add_progress_arg(p)
    p.add_argument("-o", "--output", required=True, metavar="FILE.jsonl")
    p.set_defaults(func=cmd_sweep)


def _list(text, what, conv):
    if text is None:
        return None
    out = []
    for part in text.split(","):
        part = part.strip()
        try:
            out.append(conv(part))
        except ValueError:
            raise InvalidParameterError(f"{what}: cannot read {part!r} in {text!r}") from None
    return out


def _count(text: str) -> int:
    """An integer of a list flag, within what the sweep file can hold (<= 2**62)."""
    v = int(text)
    if abs(v) > MAX_FLAG_INT:
        raise ValueError(text)
    return v


def _budget(text: str):
    if text.lower() == "none":
        return None
    v = float(text)
    if not v >= 0 or v == float("inf"):
        raise ValueError(text)
    return v


def cmd_sweep(args) -> int:
    """``coverage-opt sweep``: solve every (frame, solver, cameras, budget, seed) task.

    One JSON line per task goes to ``-o`` (finished tasks of an earlier run are
    skipped; :func:`coverage_opt.sweep.solve_many`), then a summary line; failed
    tasks are reported on stderr.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line: ``frames``, ``solver``, ``cameras``, ``budgets``,
        ``seeds``, the scene arguments, ``poses``, ``time_limit``, ``workers``,
        ``scheduler``, ``chunk_size``, ``progress``, ``output``.

    Returns
    -------
    int
        The exit status: 0, or 1 when a task failed.
    """
    from coverage_opt.cli.common import require_output_folder
    from coverage_opt.cli.frames import parse_frames
    from coverage_opt.sweep import SceneSpec, build_tasks, resolve_scene, solve_many
    from coverage_opt.sweep.tasks import DEFAULT_BUDGET, DEFAULT_CAMERAS

    require_output_folder(args.output)
    if args.chunk_size is not None:
        check_int(args.chunk_size, "--chunk-size", min=1)
    if args.workers is not None:
        from coverage_opt.sweep.cluster import max_local_workers

        check_int(args.workers, "--workers", min=0, max=max_local_workers())
    ref, n_frames, wall = resolve_scene(args.scene or SceneSpec(seed=args.scene_seed))
    bound = wall.bound
    frames = parse_frames(args.frames, n_frames)
    poses = poses_from_arg(args.poses, lambda: None, bound)
    n_pose = DEFAULT_CAMERAS if poses is None else len(poses)
    tasks = build_tasks(
        frames, args.solver,
        cameras=_list(args.cameras, "--cameras", _count) or [n_pose],
        budgets=_list(args.budgets, "--budgets", _budget) or [DEFAULT_BUDGET],
        seeds=_list(args.seeds, "--seeds", _count) or [0],
    )
    camera = camera_from_args(args)
    config = None
    if camera is not None:
        from problems.instances import InstanceConfig

        config = InstanceConfig(camera=camera)
    stats: dict = {}
    with flags_in_errors("scheduler", "workers", "chunk_size", "time_limit", "poses",
                         "scene", flags={"output": "-o"}):
        rows = solve_many(tasks, scene=ref, poses=poses,
                          time_limit=args.time_limit, config=config, workers=args.workers,
                          scheduler=args.scheduler, output=args.output,
                          progress=want_progress(args), chunk_size=args.chunk_size,
                          stats=stats)
    failed = sum(r["error"] is not None or r.get("status") == "error" for r in rows)
    invalid = stats.get("invalid", 0)
    note = f", {invalid} resumed rows did not validate and were recomputed" if invalid else ""
    print(f"sweep: {len(rows)} tasks, {failed} failed ({stats.get('resumed', 0)} resumed, "
          f"{stats.get('run', len(rows))} run{note}) -> {args.output}")
    if failed:
        first = next(r for r in rows if r["error"] is not None or r.get("status") == "error")
        print(f"coverage-opt: error: sweep: {failed} of {len(rows)} tasks failed (first: frame "
              f"{first['frame']} {first['solver']}: {first['error']}); all rows are in "
              f"{args.output}", file=sys.stderr)
        return 1
    return 0
