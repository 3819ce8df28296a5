"""Command ``live``: replay a scene, a folder of clouds or a ROS bag through the live
planner at wall-clock rate (the project's conventions (docs/cli.rst); docs/guide/live.rst)."""

from __future__ import annotations

import sys
from typing import Any

from coverage_opt.cli.common import (
    add_camera_arg,
    add_scene_arg,
    add_strict_arg,
    camera_from_args,
    nonneg_int,
    poses_from_arg,
    positive_float,
    positive_int,
)
from coverage_opt.cli.progress import add_progress_arg, want_progress
from coverage_opt.errors import InvalidParameterError

__all__ = ["register", "cmd_live"]


def register(sub) -> None:
    """Add the command ``live``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers of ``coverage-opt`` (``add_subparsers()``).
    """
    p = sub.add_parser("live", help="replay a scene, clouds or a ROS bag through the causal "
                                    "live planner at wall-clock rate and write a run file")
    src = p.add_mutually_exclusive_group()
    add_scene_arg(src)
    src.add_argument("--clouds", metavar="DIR", help="a folder (or glob) of cloud files, one "
                                                     "a frame")
    src.add_argument("--bag", metavar="BAG", help="a ROS 2 bag (folder, .db3 or .mcap) or a "
                                                  "ROS 1 .bag (needs the extra 'ros')")
    p.add_argument("--cloud-topic", metavar="T", help="the bag's sensor_msgs/PointCloud2 topic")
    p.add_argument("--tool-topic", metavar="T",
                   help="the bag's tool topic: geometry_msgs/PoseStamped, PointStamped, "
                        "TransformStamped or tf2_msgs/TFMessage (with --tool-frame)")
    p.add_argument("--tool-frame", metavar="FRAME",
                   help="the tool's child_frame_id on a tf topic")
    p.add_argument("--tool-track", metavar="TOOL.csv", help="tool track of --clouds "
                                                             "(default: each frame's centroid)")
    p.add_argument("--units", choices=("mm", "m", "auto"),
                   help="unit of --clouds (default: mm, checked)")
    add_strict_arg(p)
    p.add_argument("--start", metavar="POSES.json", help="start poses (default: Table 1 "
                                                         "initial poses)")
    p.add_argument("--method", default="rh", metavar="NAME",
                   help="the fast loop's interpolator (default rh; causal ones only: see "
                        "coverage-opt interpolators)")
    p.add_argument("--point-stride", type=positive_int, metavar="N",
                   help="score on every N-th point (rh, graph): faster decisions under the "
                        "deadline, an approximate eq. 3 (default: all points)")
    p.add_argument("--causal", action="store_true",
                   help="run a method that reads future frames (graph) in its causal mode")
    p.add_argument("--rate", type=positive_float, default=33.0, metavar="HZ",
                   help="frame rate of --scene and --clouds, and the planner's (default 33)")
    p.add_argument("--deadline-ms", type=positive_float, default=30.0, metavar="MS",
                   help="hard deadline of each decision (default 30 ms)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--goal-every", type=positive_float, default=1.0, metavar="S",
                   help="seconds between goal solves in the worker process (default 1)")
    g.add_argument("--no-goal-updates", action="store_true",
                   help="keep the start-time goal for the whole run")
    p.add_argument("--goal-method", choices=("local", "global"), default="local",
                   help="goal poses by the local iteration or the global goal")
    p.add_argument("--goal-solver", default="hybrid", metavar="NAME",
                   help="solver of the goal iteration (default hybrid)")
    p.add_argument("--frames", metavar="A:B", help="replay frames A to B - 1 only")
    p.add_argument("--speed", type=positive_float, default=1.0, metavar="X",
                   help="replay X times faster than the stamps (default 1: wall-clock rate)")
    p.add_argument("--no-wait", action="store_true",
                   help="do not wait for the stamps (as fast as the planner goes)")
    p.add_argument("--seed", type=nonneg_int)
    p.add_argument("--bag-out", metavar="BAG",
                   help="write a ROS 2 bag (a new folder) with a geometry_msgs/msg/PoseArray "
                        "of the camera poses per frame, stamped as the input")
    p.add_argument("--scene-out", metavar="SCENE.npz",
                   help="also write the frames of --clouds or --bag as a scene file, named "
                        "in the run (so that plot and view find them)")
    p.add_argument("--rerun", metavar="FILE.rrd",
                   help="log points, cameras, tool and VR to a Rerun recording "
                        "(needs the extra 'rerun')")
    add_camera_arg(p)
    add_progress_arg(p)
    p.add_argument("-o", "--output", required=True, metavar="RUN.json")
    p.set_defaults(func=cmd_live, usage_error=p.error)


def cmd_live(args) -> int:
    """``coverage-opt live``: replay a source through the live planner, write the run.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (see :func:`register`).

    Returns
    -------
    int
        The exit status, 0.
    """
    from pathlib import Path

    import numpy as np

    from coverage_opt.cli.common import report_dropped, scene_from_args
    from coverage_opt.live.planner import GoalPolicy
    from coverage_opt.live.replay import cloud_frames, replay
    from problems.table1 import initial_poses

    usage = getattr(args, "usage_error", None)

    def _refuse(msg: str) -> None:  # a usage error: exit 2, as argparse's own
        if usage is None:
            raise InvalidParameterError(msg)
        usage(msg)

    if args.bag is not None and (args.cloud_topic is None or args.tool_topic is None):
        _refuse("--bag needs --cloud-topic and --tool-topic")
    if args.bag is None and (args.cloud_topic or args.tool_topic or args.tool_frame):
        _refuse("--cloud-topic, --tool-topic and --tool-frame go with --bag")
    if args.clouds is None and (args.tool_track or args.units or args.strict):
        _refuse("--tool-track, --units and --strict go with --clouds")
    if args.scene_out is not None and args.clouds is None and args.bag is None:
        _refuse("--scene-out goes with --clouds or --bag (a scene source is a scene already)")
    opts = {}
    if args.point_stride is not None:
        import inspect

        from coverage_opt.interpolation.registry import get_interpolator_class

        if "point_stride" not in inspect.signature(get_interpolator_class(args.method)).parameters:
            _refuse(f"--point-stride applies to rh and graph, not {args.method}")
        opts["point_stride"] = args.point_stride
    writer = None
    if args.bag_out is not None:
        from coverage_opt.live.bags import PoseBagWriter

        writer = PoseBagWriter(args.bag_out)  # refuses an existing path before any work
    logger = None
    if args.rerun is not None:
        from coverage_opt.live.rerun_log import RerunLogger

        logger = RerunLogger(args.rerun)
    goal = GoalPolicy(method=args.goal_method, solver=args.goal_solver,
                      every_s=None if args.no_goal_updates else args.goal_every)
    scene = None
    if args.clouds is not None:
        source = cloud_frames(args.clouds, rate=args.rate, units=args.units,
                              tool_track=args.tool_track, strict=args.strict,
                              report=report_dropped)
        meta: dict[str, Any] = {"source": "clouds", "path": str(args.clouds)}
        if args.units in ("mm", "m"):  # the recording's unit, carried to the run file
            meta["units"] = args.units
        info: dict[str, Any] = {"name": "live", "metadata": meta}
        wall = None
    elif args.bag is not None:
        from coverage_opt.live.bags import bag_frames

        source = bag_frames(args.bag, args.cloud_topic, args.tool_topic,
                            tool_frame=args.tool_frame)
        info = {"name": "live", "metadata": {"source": "bag", "path": str(args.bag),
                                             "cloud_topic": args.cloud_topic,
                                             "tool_topic": args.tool_topic}}
        wall = None
    else:
        scene = scene_from_args(args)
        source = scene
        info = {"name": scene.name, "metadata": dict(scene.metadata or {})}
        if args.scene:
            info["path"] = str(Path(args.scene).resolve())
        wall = scene.wall
    from coverage_opt.geometry import Wall

    bound = (wall or Wall()).bound
    start = poses_from_arg(args.start, lambda: initial_poses(wall or Wall()), bound)

    camera = camera_from_args(args)
    if camera is not None:
        opts["camera"] = camera

    def _on_command(frame, cmd):
        if writer is not None:
            writer.add(frame, cmd)
        if logger is not None:
            logger.log(frame, cmd)

    try:
        run = replay(source, method=args.method, start=start, goal=goal,
                     deadline_s=args.deadline_ms / 1000.0, rate=args.rate,
                     speed=None if args.no_wait else args.speed, wall=wall,
                     causal_mode=args.causal, seed=args.seed, frames=args.frames,
                     scene_info=info, progress=want_progress(args),
                     on_command=_on_command, scene_out=args.scene_out, **opts)
    except BaseException:
        if writer is not None:
            writer.abort()
        if logger is not None:
            logger.close()
            Path(args.rerun).unlink(missing_ok=True)  # a failed run leaves no recording
        raise
    if writer is not None:
        writer.close()
    if logger is not None:
        logger.close()
    run.save(args.output)
    lat = run.latency_s * 1e3
    p50, p95 = np.percentile(lat, [50, 95])
    s = run.summary
    extra = f", bag -> {args.bag_out}" if args.bag_out else ""
    print(f"live {run.method}: {run.n_frames} frames, mean VR {s['mean_vr']:.4f}, aggregate "
          f"reconstructed {s['aggregate_reconstructed']:,}, latency p50 {p50:.2f} ms p95 "
          f"{p95:.2f} ms max {lat.max():.2f} ms, {run.deadline_misses} deadline misses "
          f"({args.deadline_ms:g} ms), {len(run.goal_updates)} goal updates -> "
          f"{args.output}{extra}")
    sys.stdout.flush()
    return 0
