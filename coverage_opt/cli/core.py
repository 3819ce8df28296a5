"""Commands ``solvers``, ``solve``, ``scene`` and ``instance``."""

from __future__ import annotations

import numpy as np

from coverage_opt.cli.common import (
    CLOUD_EXTENSIONS_TEXT,
    add_camera_arg,
    add_scene_arg,
    add_strict_arg,
    camera_from_args,
    check_frame,
    emit_json,
    flags_in_errors,
    nonneg_float,
    nonneg_int,
    parse_vector,
    poses_from_arg,
    positive_float,
    positive_int,
    report_dropped,
    require_output_folder,
    scene_from_args,
)
from coverage_opt.errors import InfeasibleError, InvalidParameterError
from coverage_opt.validation import check_int

UNITS_HELP = ("unit of the cloud files: mm or m as given, auto (whichever fits the camera "
              "model); default: mm, refusing a cloud whose extent does not fit the camera "
              "model (give --units mm to insist)")


def add_units_arg(p) -> None:
    """Add ``--units`` (mm, m or auto: the unit of cloud files).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The parser of a command that reads point clouds.
    """
    p.add_argument("--units", choices=["mm", "m", "auto"], help=UNITS_HELP)


def add_tip_units_arg(p, flag: str, what: str) -> None:
    """Add ``flag`` (mm or m: the unit of a tool tip given beside a cloud).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The parser of a command that reads point clouds.
    flag : str
        ``--tool-tip-units`` or ``--tool-track-units``.
    what : str
        What the flag is the unit of, for the help text.
    """
    p.add_argument(flag, choices=["mm", "m"],
                   help=f"unit of {what} (default: the clouds' unit, refusing a tip that "
                        "lands farther from the cloud than the cloud's size)")


#: The names of problems.depth.LAYOUTS (not imported to build the parser; a test
#: checks that they agree).
DEPTH_LAYOUTS = ("hamlyn", "scared", "endonerf", "stereomis")
#: The flags that go with --depth only, and their argparse destinations.
DEPTH_FLAGS = {"--layout": "layout", "--intrinsics": "intrinsics",
               "--depth-scale": "depth_scale", "--rgb": "rgb", "--poses": "poses",
               "--pose-units": "pose_units", "--masks": "masks", "--pixel-step": "pixel_step"}


def add_depth_args(p) -> None:
    """Add the flags of ``scene --depth`` (intrinsics, depth scale, colour, poses, layout).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The ``scene`` command's parser.
    """
    p.add_argument("--layout", choices=list(DEPTH_LAYOUTS),
                   help="with --depth: read the folder as that dataset's layout")
    p.add_argument("--intrinsics", metavar="FILE",
                   help="with --depth: the camera (ROS CameraInfo YAML, Open3D JSON, COLMAP "
                        "cameras.txt, OpenCV YAML, a 3x3 K in .txt/.npy); replaces a "
                        "layout's")
    p.add_argument("--depth-scale", type=positive_float, metavar="S",
                   help="with --depth: raw depth units per metre (default: the layout's, "
                        "else 1000 for integer images, 1 for float)")
    p.add_argument("--rgb", metavar="DIR",
                   help="with --depth: colour frames paired by order (checked, not used)")
    p.add_argument("--poses", metavar="FILE",
                   help="with --depth: camera-to-world pose per frame (4x4 or 3x4 per line, "
                        "or TUM)")
    p.add_argument("--pose-units", choices=["mm", "m"],
                   help="with --depth: unit of the poses' translations (default: the "
                        "recording's)")
    p.add_argument("--masks", metavar="DIR",
                   help="with --depth: tool masks paired by order (non-zero pixels dropped)")
    p.add_argument("--pixel-step", type=positive_int, metavar="S",
                   help="with --depth: keep every S-th pixel of every S-th row (default: at "
                        "most 65536 pixels a frame)")


def register(sub) -> None:
    """Add the commands ``solvers``, ``solve``, ``scene`` and ``instance``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers of ``coverage-opt`` (``add_subparsers()``).
    """
    p = sub.add_parser("solvers", help="list solvers: exact or not, available or why not")
    p.set_defaults(func=cmd_solvers)

    p = sub.add_parser("solve", help="solve an instance file with one solver")
    p.add_argument("instance", metavar="INSTANCE.json")
    p.add_argument("--solver", required=True, metavar="NAME")
    p.add_argument("--time-limit", type=positive_float, metavar="S",
                   help="seconds (a guard when --work-limit is given)")
    p.add_argument("--work-limit", type=positive_int, metavar="N",
                   help="work of the search in the solver's unit (bnb, milp-highs: nodes; "
                        "cpsat: deterministic seconds): the same answer on any machine")
    p.add_argument("--seed", type=nonneg_int)
    p.add_argument("-o", "--output", metavar="OUT.json")
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser("scene", help="write the built-in synthetic scene, or a scene from a "
                                     "recorded sequence of clouds (--clouds), to a .npz file")
    p.add_argument("--name", default="deforming-abdomen-v0", help="scene id")
    p.add_argument("--seed", type=nonneg_int, default=0,
                   help="scene seed; with --clouds the seed of the resampling")
    p.add_argument("--frames", type=nonneg_int)
    p.add_argument("--points", type=nonneg_int,
                   help="points per frame; with --clouds every frame is resampled to this "
                        "count (default: the first frame's)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--clouds", metavar="DIR_OR_GLOB",
                     help="one cloud file per frame, in natural name order (a folder or a "
                          f"quoted glob pattern; {CLOUD_EXTENSIONS_TEXT})")
    src.add_argument("--depth", metavar="DIR",
                     help="one depth file per frame (16-bit PNG, TIFF, NPY; natural name "
                          "order), or with --layout the dataset's folder")
    p.add_argument("--tool-track", metavar="TOOL.csv",
                   help="with --clouds or --depth: tool tip per frame, CSV "
                        "frame,x,y,z[,rot_x,rot_y]")
    add_depth_args(p)
    add_units_arg(p)
    add_tip_units_arg(p, "--tool-track-units", "the --tool-track file's x, y, z")
    add_strict_arg(p)
    p.add_argument("-o", "--output", required=True, metavar="SCENE.npz")
    p.set_defaults(func=cmd_scene)

    p = sub.add_parser("instance", help="build the coverage instance of one frame")
    add_scene_arg(p)
    p.add_argument("--frame", type=nonneg_int, required=True, metavar="F")
    p.add_argument("--poses", metavar="POSES.json", help="default: Table 1 initial poses")
    p.add_argument("--points", metavar="FILE",
                   help=f"a point cloud of your own ({CLOUD_EXTENSIONS_TEXT}) instead of a "
                        "scene")
    p.add_argument("--tool-tip", metavar="X,Y,Z",
                   help="tool tip for --points, in the cloud's unit (see --units) unless "
                        "--tool-tip-units names its own")
    add_units_arg(p)
    add_tip_units_arg(p, "--tool-tip-units", "--tool-tip")
    add_strict_arg(p)
    p.add_argument("--semantics", choices=["binary", "soft"], default="binary")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--budget", type=nonneg_float, help="motion budget T_M (default 40)")
    g.add_argument("--no-budget", action="store_true", help="no motion budget")
    p.add_argument("--fov-deg", type=positive_float,
                   help="half field of view of the cone camera (default 35)")
    add_camera_arg(p)
    p.add_argument("--step", type=positive_float, default=10.0, help="lattice step (mm)")
    p.add_argument("--rot-step", type=positive_float, default=float(np.pi / 100),
                   help="lattice rotation step (rad)")
    p.add_argument("--occlusion", action="store_true", help="depth-buffer occlusion test")
    p.add_argument("-o", "--output", metavar="OUT.json")
    p.set_defaults(func=cmd_instance)


def cmd_solvers(args) -> int:
    """``coverage-opt solvers``: print a table of the solvers, exact or not and available.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (no options).

    Returns
    -------
    int
        The exit status, 0.
    """
    from solvers.registry import solver_info

    rows = solver_info()
    print(f"{'name':<12} {'exact':<6} {'bound':<6} available")
    for r in rows:
        exact = "-" if r["exact"] is None else ("yes" if r["exact"] else "no")
        bound = "-" if r["provides_bound"] is None else ("yes" if r["provides_bound"] else "no")
        avail = "yes" if r["available"] else f"no: {r['why']}"
        print(f"{r['name']:<12} {exact:<6} {bound:<6} {avail}")
    return 0


def cmd_solve(args) -> int:
    """``coverage-opt solve``: solve an instance file with one solver.

    Writes the solution file (``-o``) and a summary line, or prints the solution as
    JSON.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line: ``instance``, ``solver``, ``time_limit``,
        ``work_limit``, ``seed``, ``output``.

    Returns
    -------
    int
        The exit status, 0.

    Raises
    ------
    InfeasibleError
        When the solver finds the instance infeasible.
    """
    from coverage_opt.api import solve
    from coverage_opt.io import load_instance, save_solution, solution_to_dict
    from solvers.registry import make_solver

    require_output_folder(args.output)
    solver = make_solver(args.solver)  # an unknown name fails before the file is read
    inst = load_instance(args.instance)
    inst.check_feasible()  # a clear error, and no output file, for an infeasible budget
    sol = solve(inst, solver, time_limit=args.time_limit, seed=args.seed,
                work_limit=args.work_limit)
    if sol.selection is None and sol.status.value == "infeasible":
        raise InfeasibleError(f"{args.instance}: {sol.stats.get('reason', 'infeasible')}")
    if args.output:
        save_solution(sol, args.output)
        bound = "none" if sol.bound is None else f"{sol.bound:.6g}"
        obj = "none" if sol.objective is None else f"{sol.objective:.6g}"
        print(f"{sol.solver}: {sol.status.value}, objective {obj}, bound {bound}, "
              f"selection {None if sol.selection is None else sol.selection.tolist()}, "
              f"{sol.wall_time_s:.3f} s -> {args.output}")
    else:
        emit_json(solution_to_dict(sol), None)
    return 0


def cmd_scene(args) -> int:
    """``coverage-opt scene``: write the built-in scene, or a scene of recorded clouds.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line: ``name``, ``seed``, ``frames``, ``points``,
        ``clouds``, ``depth`` and its flags (:data:`DEPTH_FLAGS`), ``tool_track``,
        ``units``, ``tool_track_units``, ``strict``, ``output``.

    Returns
    -------
    int
        The exit status, 0.
    """
    from problems.scenes import make_scene, save_scene

    require_output_folder(args.output)
    given = [f for f, dest in DEPTH_FLAGS.items() if getattr(args, dest) is not None]
    if args.depth is not None:
        if args.strict:  # depth without a measurement is always dropped and counted
            raise InvalidParameterError("--strict goes with --clouds: pixels of a depth "
                                        "image without a measurement are dropped and counted")
        return _scene_from_depth(args)
    if given:
        raise InvalidParameterError(f"{', '.join(given)} go{'es' if len(given) == 1 else ''} "
                                    "with --depth")
    if args.clouds is not None:
        return _scene_from_clouds(args)
    if args.tool_track is not None or args.units is not None \
            or args.tool_track_units is not None or args.strict:
        raise InvalidParameterError("--tool-track, --tool-track-units, --units and --strict "
                                    "go with --clouds (--tool-track also with --depth)")
    if args.frames is not None:
        check_int(args.frames, "--frames", min=1)
    if args.points is not None:
        check_int(args.points, "--points", min=1)
    _check_scene_memory(args.frames, args.points)
    scene = make_scene(args.name, seed=args.seed, frames=args.frames, points=args.points)
    save_scene(scene, args.output)
    print(f"scene {scene.name} seed {args.seed}: {scene.n_frames} frames x {scene.n_points} "
          f"points, d_M {scene.d_m:.1f} mm -> {args.output}")
    return 0


#: Float64 (F, N, 3) arrays a built-in scene holds at its peak: points, normals and
#: the work arrays of the deformation and of the compressed writer.
SCENE_COPIES = 6


def _check_scene_memory(frames, points) -> None:
    """Refuse, before allocating, ``--frames`` x ``--points`` that cannot fit in memory."""
    from coverage_opt.files import size_text
    from coverage_opt.limits import available_memory
    from problems.scenes import DEFAULT_FRAMES, DEFAULT_POINTS

    n_f = DEFAULT_FRAMES if frames is None else int(frames)
    n_p = DEFAULT_POINTS if points is None else int(points)
    need = 8 * 3 * SCENE_COPIES * n_f * n_p
    avail = available_memory()
    if avail is not None and need > 0.8 * avail:
        raise InvalidParameterError(
            f"--frames {n_f:,} x --points {n_p:,} needs about {size_text(need)} of memory, "
            f"but only {size_text(avail)} is available; give fewer frames or points")


def _scene_from_clouds(args) -> int:
    import sys

    from tqdm import tqdm

    from problems.sequences import scene_from_clouds

    _check_recording_args(args, "--clouds")
    bar, progress = _frame_bar()
    try:
        with flags_in_errors("units", "tool_track_units", "tool_track", "points", "seed"):
            out = scene_from_clouds(args.clouds, tool_track=args.tool_track, units=args.units,
                                    tool_track_units=args.tool_track_units,
                                    points=args.points, seed=args.seed, output=args.output,
                                    progress=progress, strict=args.strict,
                                    report=lambda d: tqdm.write(str(d), file=sys.stderr))
    finally:
        bar.close()
    meta = _written_metadata(out)
    n_f = len(meta["files"])
    print(f"scene from {n_f} cloud files ({meta['units']}, normals {meta['normals']}): "
          f"{n_f} frames x {meta['points']} points, d_M {meta['d_m']:.1f} mm -> {args.output}")
    return 0


def _written_metadata(out) -> dict:
    """The metadata of the scene file a streamed build wrote (only its header is read)."""
    import json
    from pathlib import Path

    assert isinstance(out, Path)  # with output=, the file written, not a Scene
    with np.load(out, allow_pickle=False) as z:
        return dict(json.loads(str(z["header"]))["metadata"])


def _check_recording_args(args, source: str) -> None:
    """The checks ``scene --clouds`` and ``scene --depth`` share."""
    from problems.scenes import DEFAULT_SCENE

    if args.frames is not None or args.name != DEFAULT_SCENE:
        raise InvalidParameterError("--frames and --name apply to the built-in scene, not to "
                                    f"{source}")
    if args.points is not None and args.points < 3:
        raise InvalidParameterError(f"--points must be >= 3 with {source}")
    if args.tool_track_units is not None and args.tool_track is None:
        raise InvalidParameterError("--tool-track-units goes with --tool-track")


def _frame_bar():
    """A progress bar of frames on stderr (off when stderr is no terminal) and the
    ``progress(done, total)`` callback that moves it."""
    import sys

    from tqdm import tqdm

    bar = tqdm(unit="frame", file=sys.stderr, disable=None, leave=False)

    def progress(done, total):
        bar.total = total
        bar.update(1)

    return bar, progress


def _scene_from_depth(args) -> int:

    from problems.depth import scene_from_depth

    if args.units is not None:
        raise InvalidParameterError("--units goes with --clouds; with --depth the unit "
                                    "follows --depth-scale (raw units per metre)")
    _check_recording_args(args, "--depth")
    bar, progress = _frame_bar()
    try:
        with flags_in_errors("intrinsics", "depth_scale", "rgb", "poses", "pose_units",
                             "masks", "pixel_step", "layout", "tool_track",
                             "tool_track_units", "points", "seed"):
            out = scene_from_depth(args.depth, layout=args.layout, intrinsics=args.intrinsics,
                                   depth_scale=args.depth_scale, rgb=args.rgb,
                                   poses=args.poses, pose_units=args.pose_units,
                                   masks=args.masks, pixel_step=args.pixel_step,
                                   tool_track=args.tool_track,
                                   tool_track_units=args.tool_track_units, points=args.points,
                                   seed=args.seed, output=args.output, progress=progress)
    finally:
        bar.close()
    meta = _written_metadata(out)
    n_f = len(meta["files"])
    size = "x".join(map(str, meta["image_size"]))
    print(f"scene from {n_f} {meta['kind']} frames ({size} px, step {meta['pixel_step']}, "
          f"{meta['units']}, {meta['dropped']} pixels without depth, "
          f"{sum(meta['masked_per_frame'])} masked): {n_f} frames x {meta['points']} points, d_M "
          f"{meta['d_m']:.1f} mm -> {args.output}")
    return 0


def _instance_config(args):
    from dataclasses import replace

    from coverage_opt.geometry import CameraModel
    from problems.instances import InstanceConfig

    camera = camera_from_args(args)
    if camera is not None and args.fov_deg is not None:
        raise InvalidParameterError("give either --camera or --fov-deg, not both")
    if camera is None:
        camera = CameraModel(fov_half=float(np.deg2rad(35.0 if args.fov_deg is None
                                                       else args.fov_deg)))
    cfg = InstanceConfig(step=args.step, rot_step=args.rot_step, semantics=args.semantics,
                         occlusion=args.occlusion, camera=camera)
    if args.no_budget:
        cfg = replace(cfg, motion=replace(cfg.motion, budget=None))
    elif args.budget is not None:
        cfg = replace(cfg, motion=replace(cfg.motion, budget=args.budget))
    return cfg


def cmd_instance(args) -> int:
    """``coverage-opt instance``: build the coverage instance of one frame.

    The points come from a scene (``--scene``, default the built-in one) or from a
    cloud file (``--points`` with ``--tool-tip``); the instance is written to ``-o``
    or streamed to stdout as JSON.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line: the scene arguments, ``frame``, ``poses``,
        ``points``, ``tool_tip``, ``units``, ``tool_tip_units``, ``strict``, ``semantics``,
        ``budget``,
        ``no_budget``, ``fov_deg``, ``step``, ``rot_step``, ``occlusion``, ``output``.

    Returns
    -------
    int
        The exit status, 0.
    """
    from coverage_opt.io import save_instance
    from problems.instances import build_instance
    from problems.table1 import initial_poses

    require_output_folder(args.output)
    if args.points:
        from problems.clouds import cloud_scene

        if args.scene:
            raise InvalidParameterError("give either --scene or --points, not both")
        if args.tool_tip is None:
            raise InvalidParameterError("--points needs --tool-tip X,Y,Z")
        tip = parse_vector(args.tool_tip, 3, "--tool-tip")
        with flags_in_errors("units", "tool_tip_units", "tool_tip",
                             phrases={"as a scene (problems.load_scene), not as a point cloud":
                                      "with --scene instead of --points"}):
            scene = cloud_scene(args.points, tip, units=args.units,
                                tool_tip_units=args.tool_tip_units, strict=args.strict,
                                report=report_dropped)
    else:
        if args.tool_tip is not None or args.units is not None \
                or args.tool_tip_units is not None or args.strict:
            raise InvalidParameterError("--tool-tip, --tool-tip-units, --units and --strict go "
                                        "with --points")
        scene = scene_from_args(args)
    check_frame(scene, args.frame, args)
    poses = poses_from_arg(args.poses, lambda: initial_poses(scene.wall), scene.wall.bound)
    inst = build_instance(scene, args.frame, poses, config=_instance_config(args))
    if args.output:
        save_instance(inst, args.output)
        print(f"instance frame {args.frame}: {inst.n_cameras} cameras x {inst.n_candidates} "
              f"candidates x {inst.n_points} points, budget {inst.budget} -> {args.output}")
    else:
        import sys

        from coverage_opt.io import write_instance_json

        write_instance_json(inst, sys.stdout)  # streamed: no list of rows in memory
    return 0
