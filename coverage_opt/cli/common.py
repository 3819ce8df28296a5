"""Argument helpers shared by the commands."""

from __future__ import annotations

import argparse
import contextlib
import json
import re
import sys
from collections.abc import Iterator, Mapping

import numpy as np

from coverage_opt.errors import CoverageOptError, InvalidParameterError
from coverage_opt.files import require_folder
from coverage_opt.geometry import XY_BOUND

__all__ = ["add_scene_arg", "add_camera_arg", "camera_from_args", "scene_from_args", "poses_from_arg", "emit_json",
           "parse_vector", "positive_float", "nonneg_int", "positive_int",
           "flag_wording", "flags_in_errors"]


#: Largest integer a flag takes (2**62): every count, range and array size stays a C
#: integer (``0:10**21`` overflowed ``len(range)``, ``--steps 10**21`` a progress bar).
MAX_FLAG_INT = 1 << 62


def positive_float(text: str) -> float:
    """Argument type of a number > 0 (argparse ``type=``).

    Parameters
    ----------
    text : str
        The argument as given on the command line.

    Returns
    -------
    float
        The number.

    Raises
    ------
    argparse.ArgumentTypeError
        When ``text`` is not a finite number > 0.

    Examples
    --------
    >>> positive_float("2.5")
    2.5
    """
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return v


def nonneg_float(text: str) -> float:
    """Argument type of a number >= 0 (argparse ``type=``).

    Parameters
    ----------
    text : str
        The argument as given on the command line.

    Returns
    -------
    float
        The number.

    Raises
    ------
    argparse.ArgumentTypeError
        When ``text`` is not a finite number >= 0.
    """
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not np.isfinite(v) or v < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return v


def nonneg_int(text: str) -> int:
    """Argument type of an integer >= 0 (argparse ``type=``).

    Parameters
    ----------
    text : str
        The argument as given on the command line.

    Returns
    -------
    int
        The integer.

    Raises
    ------
    argparse.ArgumentTypeError
        When ``text`` is not an integer >= 0.

    Examples
    --------
    >>> nonneg_int("0")
    0
    """
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    if v > MAX_FLAG_INT:  # beyond a C integer: counts, ranges and arrays would overflow
        raise argparse.ArgumentTypeError(f"expected an integer <= 2**62, got {text!r}")
    return v


def positive_int(text: str) -> int:
    """Argument type of an integer >= 1 (argparse ``type=``).

    Parameters
    ----------
    text : str
        The argument as given on the command line.

    Returns
    -------
    int
        The integer.

    Raises
    ------
    argparse.ArgumentTypeError
        When ``text`` is not an integer >= 1.
    """
    v = nonneg_int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return v


def parse_vector(text: str, n: int, what: str) -> np.ndarray:
    """A vector of ``n`` finite numbers from comma-separated text (``X,Y,Z``).

    Parameters
    ----------
    text : str
        The comma-separated numbers.
    n : int
        How many numbers there must be.
    what : str
        How the error message names the argument (``"--tool-tip"``).

    Returns
    -------
    ndarray, shape (n,)
        The numbers.

    Raises
    ------
    InvalidParameterError
        When ``text`` is not ``n`` finite comma-separated numbers.

    Examples
    --------
    >>> parse_vector("1,2,3", 3, "--tool-tip").tolist()
    [1.0, 2.0, 3.0]
    """
    try:
        v = np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise InvalidParameterError(f"{what} must be {n} comma-separated numbers, "
                                    f"got {text!r}") from None
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise InvalidParameterError(f"{what} must be {n} finite comma-separated numbers, "
                                    f"got {text!r}")
    return v


def add_scene_arg(p: argparse.ArgumentParser) -> None:
    """Add ``--scene`` (a scene file) and ``--scene-seed`` (the built-in scene's seed).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The parser of a command that works on a scene.
    """
    p.add_argument("--scene", metavar="SCENE.npz",
                   help="scene file (default: the built-in deforming-abdomen-v0, seed 0)")
    p.add_argument("--scene-seed", type=nonneg_int, default=0,
                   help="seed of the built-in scene when --scene is not given (default 0)")


def add_camera_arg(p: argparse.ArgumentParser) -> None:
    """Add ``--camera FILE``: the planner's camera (default the 35-degree cone).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The parser of a command that builds instances or scores poses.
    """
    p.add_argument("--camera", metavar="FILE",
                   help="the camera model: a camera file (coverage-opt/camera@1, cone or "
                        "pinhole), a goal or run file's camera, or pinhole intrinsics "
                        "(Open3D intrinsic JSON, ROS CameraInfo YAML, COLMAP cameras.txt, a "
                        "3x3 K matrix in .txt or .npy with --camera-size); default: the "
                        "35-degree cone")
    p.add_argument("--camera-size", metavar="WxH",
                   help="image size in pixels for a --camera file that has none (a K matrix)")


def camera_from_args(args):
    """The camera of ``--camera`` (None when not given: the command's default).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line, with ``camera`` and ``camera_size``.

    Returns
    -------
    CameraModel or None
        The camera read from the file.

    Raises
    ------
    InvalidParameterError
        For ``--camera-size`` without ``--camera`` or malformed.
    InvalidFileError
        For a camera file that cannot be read.
    """
    path = getattr(args, "camera", None)
    size = getattr(args, "camera_size", None)
    if path is None:
        if size is not None:
            raise InvalidParameterError("--camera-size goes with --camera")
        return None
    from problems.cameras import NO_SIZE_HINT, load_camera_file

    wh = None
    if size is not None:
        m = re.fullmatch(r"([1-9][0-9]{0,5})x([1-9][0-9]{0,5})", size.strip())
        if m is None:
            raise InvalidParameterError(f"--camera-size must be WIDTHxHEIGHT in pixels, e.g. "
                                        f"1280x720, got {size!r}")
        wh = (int(m.group(1)), int(m.group(2)))
    with flags_in_errors(flags={"size": "--camera-size"},
                         phrases={NO_SIZE_HINT: "give --camera-size WxH in pixels"}):
        return load_camera_file(path, size=wh)


#: The extensions of cloud files, for the help texts (problems.formats.CLOUD_EXTENSIONS).
CLOUD_EXTENSIONS_TEXT = (".ply, .pcd, .npz, .npy, .csv, .txt, .xyz, .xyzn, .xyzrgb, .pts, .obj, "
                         ".stl, .off")


def add_strict_arg(p: argparse.ArgumentParser) -> None:
    """Add ``--strict`` (refuse cloud points with NaN or infinite values).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The parser of a command that reads point clouds.
    """
    p.add_argument("--strict", action="store_true",
                   help="refuse a cloud file with NaN or infinite points (default: drop "
                        "them and say how many on stderr)")


def report_dropped(dropped: object) -> None:
    """Print what a cloud reader dropped, one line on stderr.

    Parameters
    ----------
    dropped : problems.formats.DroppedPoints
        Its string is the line (``FILE: dropped N of M points with NaN or infinite
        coordinates``).
    """
    print(dropped, file=sys.stderr, flush=True)


def scene_from_args(args):
    """The scene a command works on: ``--scene``'s file, else the built-in scene.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``scene`` and ``scene_seed``, see :func:`add_scene_arg`).

    Returns
    -------
    problems.scenes.Scene
        The loaded scene, or ``deforming-abdomen-v0`` with the seed ``--scene-seed``.
    """
    from problems.scenes import load_scene, make_scene

    if getattr(args, "scene", None):
        return load_scene(args.scene)
    return make_scene(seed=getattr(args, "scene_seed", 0))


def check_frame(scene, frame, args) -> int:
    """``scene.check_frame(frame)``, the error naming the scene (its file, if any).

    Parameters
    ----------
    scene : problems.scenes.Scene
        The scene of the command.
    frame : int
        The frame asked for.
    args : argparse.Namespace
        The parsed command line, to name the scene (``--scene``, ``--points`` or the
        built-in scene's seed).

    Returns
    -------
    int
        The frame, checked.

    Raises
    ------
    InvalidParameterError
        When the scene has no such frame.
    """
    try:
        return scene.check_frame(frame)
    except InvalidParameterError as exc:
        where = getattr(args, "scene", None) or getattr(args, "points", None)
        if not where:
            where = f"the built-in scene (seed {getattr(args, 'scene_seed', 0)})"
        raise InvalidParameterError(f"{where}: {exc}") from None


def poses_from_arg(path, default, bound: float = XY_BOUND):
    """Poses from a pose file, or ``default()`` when no path is given.

    Parameters
    ----------
    path : str or Path or None
        A pose file (``coverage-opt/goal-poses@1``), or None.
    default : callable
        Called without arguments for the poses when ``path`` is None.
    bound : float
        The bound ``|x|, |y| <= bound`` (mm) the file's poses must keep.

    Returns
    -------
    ndarray, shape (N_C, 5), or what ``default`` returns
        The poses.
    """
    from coverage_opt.io import load_poses

    if path is None:
        return default()
    return load_poses(path, bound)


def emit_json(data: dict, out, writer=None) -> None:
    """Write ``data`` to ``out`` (atomically) or print it to stdout.

    Parameters
    ----------
    data : dict
        The JSON object to write.
    out : str or Path or None
        The output file; None or empty prints indented JSON on stdout.
    writer : callable, optional
        ``writer(out, data)`` writes the file (default
        :func:`coverage_opt.io.write_json`).
    """
    from coverage_opt.io import jsonable, write_json

    if out:
        (writer or write_json)(out, data)
    else:
        json.dump(jsonable(data), sys.stdout, indent=1)
        sys.stdout.write("\n")


#: Fail early (before long work) when the output file's folder does not exist.
require_output_folder = require_folder




def flag_wording(text: str, flags: Mapping[str, str],
                 phrases: Mapping[str, str] | None = None) -> str:
    """``text`` with the Python parameters it names put as command-line flags.

    The library's messages name parameters the Python way (``pass units='m'``,
    ``scheduler=...``); a command says the same with its flags (``give --units m``,
    ``--scheduler``).

    Parameters
    ----------
    text : str
        A message of the library.
    flags : mapping of str to str
        Parameter name to flag (``{"units": "--units"}``). ``name='value'`` becomes
        ``flag value``, ``name=...`` or a bare ``name=`` becomes ``flag``, and a
        ``pass`` right before it becomes ``give``.
    phrases : mapping of str to str, optional
        Further literal replacements, made first.

    Returns
    -------
    str
        The message in the command line's words.

    Examples
    --------
    >>> flag_wording("probably in metres; pass units='m' (or units='mm' to insist)",
    ...              {"units": "--units"})
    'probably in metres; give --units m (or --units mm to insist)'
    >>> flag_wording("scheduler=... needs dask.distributed", {"scheduler": "--scheduler"})
    '--scheduler needs dask.distributed'
    """
    for old, new in (phrases or {}).items():
        text = text.replace(old, new)
    for name, flag in flags.items():
        pattern = re.compile(r"(?P<give>\bpass )?(?<![\w.-])" + re.escape(name)
                             + r"=(?:'(?P<q>[^']*)'|\"(?P<qq>[^\"]*)\"|(?P<dots>\.\.\.))?")

        def word(m: re.Match[str], flag: str = flag) -> str:
            """The flag (and its value) for one mention of the parameter.

            Parameters
            ----------
            m : re.Match
                The mention.
            flag : str
                The flag that says it.

            Returns
            -------
            str
            """
            value = m.group("q") if m.group("q") is not None else m.group("qq")
            return (("give " if m.group("give") else "") + flag
                    + (f" {value}" if value else ""))

        text = pattern.sub(word, text)
    return text


@contextlib.contextmanager
def flags_in_errors(*params: str, flags: Mapping[str, str] | None = None,
                    phrases: Mapping[str, str] | None = None) -> Iterator[None]:
    """Re-word the library's errors raised inside the block in the command's flags.

    Parameters
    ----------
    *params : str
        Parameters whose flag is the name with ``-`` for ``_`` (``tool_tip_units`` ->
        ``--tool-tip-units``).
    flags : mapping of str to str, optional
        Parameters with another flag (``{"path": "--points"}``).
    phrases : mapping of str to str, optional
        Literal replacements (see :func:`flag_wording`).

    Yields
    ------
    None
        The block runs; a :class:`~coverage_opt.errors.CoverageOptError` leaving it
        is raised again, the same object, with its message re-worded.

    Examples
    --------
    >>> try:
    ...     with flags_in_errors("units"):
    ...         raise InvalidParameterError("pass units='m'")
    ... except InvalidParameterError as exc:
    ...     print(exc)
    give --units m
    """
    mapping = {p: "--" + p.replace("_", "-") for p in params}
    mapping.update(flags or {})
    try:
        yield
    except CoverageOptError as exc:
        exc.args = tuple(flag_wording(a, mapping, phrases) if isinstance(a, str) else a
                         for a in exc.args)
        problem = getattr(exc, "problem", None)
        if isinstance(problem, str):
            exc.problem = flag_wording(problem, mapping, phrases)  # type: ignore[attr-defined]
        raise
