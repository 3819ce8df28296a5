"""Commands ``interpolate`` (the project's conventions (docs/cli.rst)) and ``plot``."""

from __future__ import annotations

import inspect
import sys
from pathlib import Path

import numpy as np

from coverage_opt.cli.common import (
    add_camera_arg,
    add_scene_arg,
    camera_from_args,
    emit_json,
    nonneg_int,
    poses_from_arg,
    positive_int,
    require_output_folder,
    scene_from_args,
)
from coverage_opt.cli.progress import add_progress_arg, want_progress
from coverage_opt.errors import InvalidFileError, InvalidParameterError
from coverage_opt.validation import check_int

__all__ = ["register", "load_run", "scene_of_run"]


def register(sub) -> None:
    """Add the commands ``interpolate`` and ``plot``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers of ``coverage-opt`` (``add_subparsers()``).
    """
    p = sub.add_parser("interpolate", help="move the cameras from start to goal poses, one "
                                           "step a frame, and write a run file")
    add_scene_arg(p)
    p.add_argument("--start", metavar="POSES.json", help="start poses (default: Table 1 "
                                                         "initial poses)")
    p.add_argument("--goal", metavar="GOAL.json",
                   help="goal poses, or 'table1' for the paper's Table 1 goal poses "
                        "(default: solve goal poses for the last frame from the start "
                        "poses with hybrid, as 'coverage-opt goal' does)")
    p.add_argument("--method", required=True, metavar="NAME", help=_method_help())
    p.add_argument("--frames", type=positive_int, metavar="N",
                   help="frames to run (default: all frames of the scene)")
    p.add_argument("--policy", metavar="FILE", help="policy weights (method rl only)")
    p.add_argument("--seed", type=nonneg_int)
    add_camera_arg(p)
    add_progress_arg(p)
    p.add_argument("-o", "--output", metavar="RUN.json")
    p.set_defaults(func=cmd_interpolate)

    p = sub.add_parser("plot", help="figures comparing run files (paper Fig. 4 to 10, A.1)")
    p.add_argument("runs", nargs="+", metavar="RUN.json")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="folder for the PNG files (created if missing)")
    p.add_argument("--scene", metavar="SCENE.npz",
                   help="scene of the runs (default: the one named in the first run file)")
    p.add_argument("--frame", type=nonneg_int, metavar="F",
                   help="frame of the per-point figures 9 and 10 (default 222)")
    add_progress_arg(p)
    p.set_defaults(func=cmd_plot)


def _method_help() -> str:
    """--method's help from the interpolator registry (names only: imports nothing)."""
    from coverage_opt.interpolation.registry import interpolator_names

    return (f"interpolator: {', '.join(interpolator_names())} "
            "(coverage-opt interpolators describes them)")


def _make(method: str, policy):
    from coverage_opt.interpolation.registry import get_interpolator_class, make_interpolator

    cls = get_interpolator_class(method)
    try:
        takes_policy = "policy" in inspect.signature(cls).parameters
    except (TypeError, ValueError):
        takes_policy = False
    if policy is None:
        return make_interpolator(method)
    if not takes_policy:
        raise InvalidParameterError(f"--policy applies only to learned methods such as rl; "
                                    f"method {method!r} takes no policy")
    if not Path(policy).is_file():
        raise InvalidFileError(policy, "no such file")
    return make_interpolator(method, policy=policy)


def cmd_interpolate(args) -> int:
    """``coverage-opt interpolate``: move the cameras from start to goal, write a run.

    Without ``--goal`` the goal poses of the last frame are solved first (with
    hybrid); cameras closer than d_col at the start or the goal are warned about.
    The run (``coverage-opt/run@1``) goes to ``-o`` with a summary line, or to stdout.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line: the scene arguments, ``start``, ``goal``,
        ``method``, ``frames``, ``policy``, ``seed``, ``progress``, ``camera``,
        ``camera_size``, ``output``.

    Returns
    -------
    int
        The exit status, 0.
    """
    from coverage_opt.interpolation.run import interpolate
    from problems.table1 import goal_poses, initial_poses

    require_output_folder(args.output)
    interp = _make(args.method, args.policy)
    scene = scene_from_args(args)
    bound = scene.wall.bound
    start = poses_from_arg(args.start, lambda: initial_poses(scene.wall), bound)
    if args.frames is not None:
        check_int(args.frames, "n_frames", min=1, max=scene.n_frames)
    show = want_progress(args)
    camera = camera_from_args(args)
    if args.goal == "table1":
        goal = goal_poses(scene.wall)
    elif args.goal is None:
        goal = _solved_goal(scene, start, args.frames, show, camera)
    else:
        goal = poses_from_arg(args.goal, None, bound)
        if camera is None:  # the camera the goal was planned with
            from coverage_opt.io.export_poses import read_goal

            camera = read_goal(args.goal)["camera"]
    if start.shape != goal.shape:
        raise InvalidParameterError(
            f"start poses ({args.start or 'Table 1 initial'}) have {start.shape[0]} cameras "
            f"but goal poses ({args.goal or 'solved'}) have {goal.shape[0]}")
    trained = getattr(getattr(interp, "policy", None), "n_cameras", None)
    if trained is not None and int(trained) != start.shape[0]:  # files that belong together
        raise InvalidParameterError(
            f"the policy ({args.policy or 'the built-in one'}) was trained for {trained} "
            f"cameras, but the start poses ({args.start or 'Table 1 initial'}) have "
            f"{start.shape[0]}; give a policy trained for {start.shape[0]} cameras "
            "(coverage-opt train) or poses for its cameras")
    _warn_collisions(scene, start, f"start poses ({args.start or 'Table 1 initial'})", 0)
    _warn_collisions(scene, goal, f"goal poses ({args.goal or 'solved for the last frame'})",
                     scene.n_frames - 1)
    # the built-in scene's metadata holds its seed; a scene file's path is recorded
    run = interpolate(scene, interp, start=start, goal=goal, n_frames=args.frames,
                      seed=args.seed, progress=show, scene_path=args.scene or None,
                      camera=camera)
    if not args.output:  # stdout holds the run itself, summary included
        emit_json(run.to_dict(), None)
        return 0
    run.save(args.output)
    s = run.summary
    reached = (f"all goals reached at frame {s['goal_frame']}" if s["goal_reached"]
               else f"goals NOT reached (final pose error {s['final_pose_error']:.3g})")
    print(f"{run.method}: mean VR {s['mean_vr']:.4f}, aggregate reconstructed "
          f"{s['aggregate_reconstructed']:,}, {reached}, median step "
          f"{s['median_step_time_s'] * 1e3:.3g} ms -> {args.output}")
    return 0


def _solved_goal(scene, start, frames=None, progress=False, camera=None):
    """Goal poses for the run's last frame, solved from the start poses (said on
    stderr): :func:`coverage_opt.interpolation.run.default_goal`, the default goal of
    :func:`~coverage_opt.interpolation.run.interpolate`."""
    from coverage_opt.interpolation.run import default_goal

    last = min(frames or scene.n_frames, scene.n_frames) - 1
    print(f"coverage-opt: no --goal: solving goal poses for the last frame ({last}) from "
          "the start poses with hybrid (--goal table1 for the paper's poses)",
          file=sys.stderr)
    return np.asarray(default_goal(scene, start, n_frames=frames, progress=progress,
                                   camera=camera).poses, dtype=float)


def _warn_collisions(scene, poses, what, frame, d_col=None):
    """Warn (stderr) about cameras closer than d_col: every step that keeps them that
    close is illegal, so such goal poses cannot be reached."""
    from coverage_opt.geometry import CameraModel

    d_col = CameraModel().d_col if d_col is None else d_col
    p = scene.wall.place(poses, float(scene.wall_offset[frame]))[:, :3]
    dist = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
    i, j = np.triu_indices(len(p), 1)
    close = dist[i, j] < d_col
    for a, b in zip(i[close], j[close], strict=True):
        print(f"coverage-opt: warning: {what}: cameras {a} and {b} are "
              f"{dist[a, b]:.1f} mm apart, closer than d_col = {d_col:g} mm; steps that keep "
              "them that close are illegal", file=sys.stderr)


def load_run(path) -> dict:
    """Read a ``coverage-opt/run@1`` file and check the fields the figures use.

    The run object of :func:`coverage_opt.interpolation.load_run` (which returns a
    :class:`~coverage_opt.interpolation.run.Run`).

    Parameters
    ----------
    path : str or Path
        The run file.

    Returns
    -------
    dict
        The run object.

    Raises
    ------
    InvalidFileError
        When the file is not a run file, or a field lacks or has the wrong shape.
    """
    from coverage_opt.interpolation.run import load_run as _load

    return _load(path).to_dict()


def scene_of_run(run: dict, override=None):
    """The scene a run was made on: ``override`` (a .npz path), else the file or the
    built-in scene the run names.

    Parameters
    ----------
    run : dict
        A run object (:func:`load_run`); its ``scene`` field names the scene.
    override : str or Path, optional
        A scene file to use instead.

    Returns
    -------
    problems.scenes.Scene
        The scene.
    """
    from problems.scenes import load_scene, make_scene

    if override:
        return load_scene(override)
    info = run.get("scene") or {}
    if info.get("path"):
        return load_scene(info["path"])
    meta = info.get("metadata") or {}
    name = info.get("name", "deforming-abdomen-v0")
    return make_scene(name, seed=int(meta.get("seed", 0)), frames=meta.get("frames"),
                      points=meta.get("points"))


def cmd_plot(args) -> int:
    """``coverage-opt plot``: the paper's figures of run files, PNGs in a folder.

    The runs must have the same camera count and fit the scene; each written
    figure's path is printed.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line: ``runs``, ``output`` (the folder, created if
        missing), ``scene``, ``frame``, ``progress``.

    Returns
    -------
    int
        The exit status, 0.
    """
    runs = [load_run(p) for p in args.runs]
    n_c = {np.asarray(r["poses"]).shape[1] for r in runs}
    if len(n_c) > 1:
        each = ", ".join(f"{p}: {np.asarray(r['poses']).shape[1]}"
                         for p, r in zip(args.runs, runs, strict=True))
        raise InvalidParameterError(f"the run files have different numbers of cameras ({each})")
    scene = scene_of_run(runs[0], args.scene)
    n_f, longest = max((int(r["n_frames"]), p) for p, r in zip(args.runs, runs, strict=True))
    if scene.n_frames < n_f:
        raise InvalidParameterError(f"the scene has {scene.n_frames} frames but {longest} has "
                                    f"{n_f}; pass the runs' scene with --scene")
    from coverage_opt.viewer.data import check_run_scene

    for path, r in zip(args.runs, runs, strict=True):  # as view does: the runs' own scene
        check_run_scene(r, scene, str(path))
    if args.frame is not None and args.frame >= min(int(r["n_frames"]) for r in runs):
        raise InvalidParameterError(f"--frame {args.frame} is beyond the runs' frames")
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise InvalidFileError(out, "exists and is not a folder")
    if not out.parent.is_dir():
        raise InvalidFileError(out, f"folder {str(out.parent)!r} does not exist")
    out.mkdir(exist_ok=True)
    from coverage_opt.plotting import plot_runs  # late: matplotlib only for this command

    for path in plot_runs(runs, scene, out, frame=args.frame, progress=want_progress(args)):
        print(path)
    return 0
