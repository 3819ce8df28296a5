"""Command ``export-poses``: goal poses in the formats of other tools."""

from __future__ import annotations

import re
from pathlib import Path

from coverage_opt.cli.common import flags_in_errors, require_output_folder
from coverage_opt.errors import InvalidParameterError


def register(sub) -> None:
    """Add the command ``export-poses``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers of ``coverage-opt`` (``add_subparsers()``).
    """
    p = sub.add_parser(
        "export-poses", help="write goal poses for nerfstudio, ROS or Open3D",
        description="nerfstudio: transforms.json (camera-to-world matrices, OpenGL camera "
                    "frame, intrinsics of the goal's camera); ros: optical-frame poses "
                    "(+z along the view axis) in metres, quaternions xyzw, with a header "
                    "stamp and frame_id; open3d: a PinholeCameraTrajectory (world-to-camera "
                    "extrinsics, pinhole intrinsics). Translations default to the unit of "
                    "the recording the goal was planned on.")
    p.add_argument("goal", metavar="GOAL.json", help="a goal-poses file (or a run file)")
    p.add_argument("--format", required=True, choices=["nerfstudio", "ros", "open3d"])
    p.add_argument("--image-size", metavar="WxH",
                   help="image size in pixels of the cone camera's intrinsics (default "
                        "1280x720); a pinhole camera (goal planned with --camera) has its own")
    p.add_argument("--units", choices=["mm", "m"],
                   help="translation unit of nerfstudio and open3d (default: the goal's "
                        "source_units, the recording's unit; ROS is always in m)")
    p.add_argument("--frame-id", default="world",
                   help="ros: header.frame_id, the frame the poses are in (default world)")
    p.add_argument("--stamp", type=float, metavar="SECONDS",
                   help="ros: header.stamp in seconds (default: the goal frame's time, "
                        "frame / 33 Hz)")
    p.add_argument("--coordinates", choices=["source", "world"],
                   help="source: the recording's own coordinates (the default for a goal "
                        "on a depth recording, which the planner places under its "
                        "cameras); world: the planner's world, as the goal file holds them")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--images", metavar="DIR",
                   help="nerfstudio: a folder of one image per camera (natural name order); "
                        "file_path points at them")
    g.add_argument("--image-template", metavar="PATTERN",
                   help="nerfstudio: file_path pattern with {id} and {index}, e.g. "
                        "'images/cam{id}.png'")
    p.add_argument("-o", "--output", required=True, metavar="OUT.json")
    p.set_defaults(func=cmd_export_poses)


def cmd_export_poses(args) -> int:
    """``coverage-opt export-poses``: write goal poses for nerfstudio, ROS or Open3D.

    A thin layer over :func:`coverage_opt.io.export_poses.export_poses`.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line: ``goal``, ``format``, ``image_size`` (``WxH``),
        ``units``, ``frame_id``, ``stamp``, ``images``, ``image_template``,
        ``coordinates``, ``output``.

    Returns
    -------
    int
        The exit status, 0.
    """
    from coverage_opt.io.export_poses import export_poses, read_goal

    size = None
    if args.image_size is not None:
        m = re.fullmatch(r"([1-9][0-9]{0,5})x([1-9][0-9]{0,5})", args.image_size.strip())
        if m is None:
            raise InvalidParameterError(f"--image-size must be WIDTHxHEIGHT in pixels, e.g. "
                                        f"1280x720, got {args.image_size!r}")
        size = (int(m.group(1)), int(m.group(2)))
    require_output_folder(args.output)
    with flags_in_errors("frame_id", "stamp", "images", "image_template", "image_size",
                         "units", "coordinates"):
        out = export_poses(args.goal, args.format, args.output, image_size=size,
                           units=args.units, frame_id=args.frame_id, stamp=args.stamp,
                           images=args.images, image_template=args.image_template,
                           coordinates=args.coordinates)
    import json

    where = json.loads(Path(out).read_text())["coordinates"]
    if args.format == "ros":
        what = f" (m, {where} coordinates, frame_id {args.frame_id})"
    else:
        from coverage_opt.io.export_poses import image_size_of

        g = read_goal(args.goal)
        w, h = image_size_of(g["camera"], size)
        unit = args.units or g["source_units"]
        what = f" ({w}x{h} px, {g['camera'].model} camera, {unit}, {where} coordinates)"
    print(f"{args.format}: poses of {args.goal}{what} -> {out}")
    return 0
