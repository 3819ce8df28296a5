"""Goal poses in the formats of other tools: nerfstudio, ROS, Open3D.

A goal-poses file holds, per camera, the pose ``(x, y, z, Q_X, Q_Y)`` in mm and its
camera-to-world matrix ``[R | p]`` with ``R = R_x(-Q_Y) @ R_y(Q_X)``. In that camera
frame the view axis is ``-z`` (``d = R @ (0, 0, -1)``) and ``x``, ``y`` span the image
plane (``+x`` right, ``+y`` up). The intrinsics come from the file's camera:

- a **pinhole** camera (:class:`~coverage_opt.geometry.PinholeCamera`, planned with
  ``--camera FILE``) gives its own ``fx, fy, cx, cy, width, height`` (a different
  ``image_size`` is an error);
- the **cone** (the default) is inscribed in a pinhole image of ``W x H`` pixels
  (``image_size``, default 1280 x 720): it touches the edges of the shorter side, ``f
  = min(W, H) / 2 / tan(fov_half)`` pixels, square pixels, principal point at the
  centre.

Pixel coordinates follow OpenCV: the centre of the top-left pixel is ``(0, 0)``.

Units: translations are written in ``units``, by default the unit of the recording the
goal was planned on (the file's ``source_units``: metres for a recording in metres, so
the poses land on the user's own cloud); ROS is always in metres.

Coordinates: a depth recording is placed in the planner's world (its first camera
above the tissue, :mod:`problems.depth.scene`), and its goal file records that
placement (``source_to_world``). Its exports are then written in the recording's own
coordinates (``coordinates="source"``, the default for such a goal: its first camera's
optical frame, or its poses' world), where the user's data lies; ``coordinates="world"``
keeps the planner's world. Every other goal is in its recording's coordinates already.
Each export says which in its ``coordinates`` field.

- **nerfstudio** (``transforms.json``): ``frames[*].transform_matrix`` is the goal
  file's camera-to-world matrix unchanged: nerfstudio's camera frame is OpenGL's
  (``-z`` forward, ``+y`` up, ``+x`` right), the same as ours. Intrinsics ``fl_x``,
  ``fl_y``, ``cx``, ``cy``, ``w``, ``h`` at the top level, with nerfstudio's pixel
  convention (the top-left pixel's corner at ``(0, 0)``: ``cx`` is OpenCV's plus
  0.5), ``camera_model`` OPENCV with zero distortion. ``file_path`` names each
  camera's image: the files of ``images`` (a folder, in natural name order, one per
  camera, written relative to the output file's folder as nerfstudio resolves them),
  or ``image_template`` formatted with the camera's ``id`` and ``index``
  (``"images/cam{id}.png"``). Without either the names are
  ``images/camera_<id>.png``, images that do not exist yet (the goal poses are where
  the cameras are to go): the file then says so in its ``note`` field, and
  nerfstudio loads it only once those images are taken.
- **ROS** (a ``geometry_msgs/PoseArray``-like JSON): ``{"header": {"stamp": {"sec",
  "nanosec"}, "frame_id"}, "poses": [{"id", "position": {x, y, z}, "orientation": {x,
  y, z, w}}]}`` in metres, quaternion scalar last, of the *optical* frame (REP 103:
  ``+z`` along the view axis, ``+x`` right, ``+y`` down), i.e. ``R_optical = R @
  diag(1, -1, -1)``. ``frame_id`` (default ``"world"``) names the frame the poses are
  in; ``stamp`` (seconds) defaults to the goal frame's time in the recording, ``frame
  / 33`` s (0 when the file has no frame).
- **Open3D** (``PinholeCameraTrajectory`` JSON, read by
  ``open3d.io.read_pinhole_camera_trajectory``): one ``PinholeCameraParameters`` per
  camera, ``extrinsic`` = world-to-camera of the optical frame (OpenCV convention,
  ``+z`` forward, ``+y`` down), ``intrinsic.intrinsic_matrix`` with OpenCV's ``cx``,
  ``cy`` (for the cone ``(W - 1) / 2``, ``(H - 1) / 2``); both matrices
  column-major, as Open3D stores them.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from coverage_opt.errors import InvalidFileError, InvalidParameterError
from coverage_opt.geometry import (
    FRAME_RATE_HZ,
    CameraModel,
    PinholeCamera,
    camera_to_world,
    rotation_matrix,
)
from coverage_opt.validation import check_choice, check_int, check_number

__all__ = ["FORMATS", "load_goal", "read_goal", "intrinsics", "principal_point",
           "image_size_of", "image_paths", "ros_stamp", "to_nerfstudio", "to_ros", "to_open3d",
           "export_poses", "OPTICAL_FLIP", "DEFAULT_IMAGE_SIZE", "IMAGE_EXTENSIONS",
           "COORDINATES"]

FORMATS = ("nerfstudio", "ros", "open3d")
#: Our camera frame (-z forward, +y up) to the optical frame (+z forward, +y down).
OPTICAL_FLIP = np.diag([1.0, -1.0, -1.0])
_UNITS = {"mm": 1.0, "m": 1e-3}
#: The image size of the cone camera's intrinsics unless asked otherwise (pixels).
DEFAULT_IMAGE_SIZE = (1280, 720)
#: Where exported poses may be given: the planner's world, or the recording's own.
COORDINATES = ("source", "world")
#: The image files a nerfstudio export's ``images`` folder is searched for.
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".exr", ".bmp")


def load_goal(path: str | os.PathLike[str]) -> tuple[np.ndarray, list[Any], CameraModel]:
    """Poses (N_C, 5), camera ids and the camera model of a goal-poses file.

    The quaternions and matrices are checked against the angles on reading; a file
    without a ``camera`` block gets the default ``CameraModel()``.

    A run file (``coverage-opt/run@1``: ``coverage-opt interpolate`` or ``live``)
    gives the poses after its last frame, with its camera.

    Parameters
    ----------
    path : str or Path
        A ``coverage-opt/goal-poses@1`` file, or a run file.

    Returns
    -------
    poses : numpy.ndarray
        The poses, shape ``(N_C, 5)``.
    ids : list
        Each camera's ``id`` (its index when the file gives none).
    camera : CameraModel
        The camera of the file's ``camera`` block.

    Raises
    ------
    InvalidFileError
        For a file that is not a valid goal-poses file or a malformed ``camera`` block.
    """
    g = read_goal(path)
    return g["poses"], g["ids"], g["camera"]


def read_goal(path: str | os.PathLike[str]) -> dict[str, Any]:
    """What an export needs from a goal-poses or run file.

    Parameters
    ----------
    path : str or Path
        A ``coverage-opt/goal-poses@1`` file, or a run file.

    Returns
    -------
    dict
        ``poses`` (N_C, 5), ``ids``, ``camera`` (:class:`CameraModel` or
        :class:`PinholeCamera`), ``source_units`` (``"mm"`` or ``"m"``), ``frame``
        (the goal's frame; a run's last frame; None when unknown) and
        ``source_to_world`` (a 4 x 4 array, or None).

    Raises
    ------
    InvalidFileError
        As :func:`load_goal`.
    """
    from coverage_opt.io import RUN_SCHEMA
    from coverage_opt.io.cameras import camera_from_dict
    from coverage_opt.io.poses import (
        POSES_SCHEMA,
        check_rigid,
        poses_from_dict,
        source_units_field,
    )
    from coverage_opt.io.strict_json import read_json

    data = read_json(path)
    cam = data.get("camera")
    camera = CameraModel() if cam is None else camera_from_dict(cam, path)
    units = source_units_field(data, path)
    s2w = data.get("source_to_world")
    source = None if s2w is None else check_rigid(s2w, path)
    if data.get("schema") == RUN_SCHEMA:
        last = _run_last_poses(data, path)
        n_f = data.get("n_frames")
        frame = n_f - 1 if isinstance(n_f, int) and not isinstance(n_f, bool) and n_f > 0 \
            else None
        return {"poses": last, "ids": list(range(len(last))), "camera": camera,
                "source_units": units, "frame": frame, "source_to_world": source}
    data = read_json(path, POSES_SCHEMA)
    poses = poses_from_dict(data, path)
    ids = [c.get("id", i) for i, c in enumerate(data["cameras"])]
    frame = data.get("frame")
    if isinstance(frame, bool) or not isinstance(frame, int) or frame < 0:
        frame = None
    return {"poses": poses, "ids": ids, "camera": camera, "source_units": units,
            "frame": frame, "source_to_world": source}


def _run_last_poses(data: dict[str, Any], path: str | os.PathLike[str]) -> np.ndarray:
    """The poses after a run's last frame, checked as a pose set."""
    from coverage_opt.geometry import XY_BOUND, check_poses
    from coverage_opt.io.strict_json import number_array

    poses = data.get("poses")
    if not isinstance(poses, list) or not poses:
        raise InvalidFileError(path, "a run file needs its field 'poses'")
    last = number_array(poses[-1], "poses", path)
    if last.ndim != 2 or last.shape[1] != 5 or last.shape[0] < 2:
        raise InvalidFileError(path, f"the run's last poses must have shape [N_C][5], got "
                                     f"{list(last.shape)}")
    try:
        check_poses(last, XY_BOUND)
    except InvalidParameterError as exc:
        raise InvalidFileError(path, str(exc)) from None
    return last


def intrinsics(camera: CameraModel, width: int, height: int) -> tuple[float, float]:
    """Focal length (pixels) of the cone inscribed in a ``width x height`` image.

    Parameters
    ----------
    camera : CameraModel
        The camera (its ``fov_half``).
    width, height : int
        Image size in pixels, each >= 1.

    Returns
    -------
    fx, fy : float
        The focal lengths in pixels (equal: square pixels).

    Raises
    ------
    InvalidParameterError
        When ``width`` or ``height`` is not an integer >= 1.

    Examples
    --------
    >>> f, _ = intrinsics(CameraModel(fov_half=np.pi / 4), 640, 480)
    >>> round(f, 6)
    240.0
    """
    for v, name in ((width, "width"), (height, "height")):
        check_int(v, f"image {name}", min=1)
    if isinstance(camera, PinholeCamera):
        _check_size(camera, width, height)
        return camera.fx, camera.fy
    f = min(width, height) / 2.0 / np.tan(camera.fov_half)
    return float(f), float(f)


def _check_size(camera: PinholeCamera, width: int, height: int) -> None:
    if (width, height) != (camera.width, camera.height):
        raise InvalidParameterError(
            f"image size {width} x {height} differs from the pinhole camera's "
            f"{camera.width} x {camera.height}; leave the size out to use the camera's")


def principal_point(camera: CameraModel, width: int, height: int) -> tuple[float, float]:
    """The principal point in OpenCV pixels (the top-left pixel's centre at ``(0, 0)``).

    Parameters
    ----------
    camera : CameraModel
        The camera: a pinhole's own ``cx, cy``; the image's centre for the cone.
    width, height : int
        Image size in pixels.

    Returns
    -------
    cx, cy : float
        The principal point.

    Examples
    --------
    >>> principal_point(CameraModel(), 640, 480)
    (319.5, 239.5)
    """
    if isinstance(camera, PinholeCamera):
        _check_size(camera, width, height)
        return camera.cx, camera.cy
    return (width - 1) / 2.0, (height - 1) / 2.0


def image_size_of(camera: CameraModel,
                  image_size: tuple[int, int] | None = None) -> tuple[int, int]:
    """The image size an export uses: a pinhole's own, else ``image_size`` (default
    1280 x 720).

    Parameters
    ----------
    camera : CameraModel
        The goal's camera.
    image_size : (int, int), optional
        Width and height asked for; with a pinhole camera it must be the camera's.

    Returns
    -------
    (int, int)
        Width and height in pixels.

    Raises
    ------
    InvalidParameterError
        For a size that is not two integers >= 1, or one that differs from a pinhole
        camera's.
    """
    if isinstance(camera, PinholeCamera):
        if image_size is not None:
            _check_size(camera, *image_size)
        return camera.width, camera.height
    width, height = DEFAULT_IMAGE_SIZE if image_size is None else image_size
    for v, name in ((width, "width"), (height, "height")):
        check_int(v, f"image {name}", min=1)
    return int(width), int(height)


def _units(units: str) -> float:
    return _UNITS[check_choice(units, "units", tuple(_UNITS))]


def to_nerfstudio(poses: ArrayLike, camera: CameraModel, width: int, height: int,
                  ids: Sequence[Any] | None = None, units: str = "mm", *,
                  file_paths: Sequence[str] | None = None,
                  transform: ArrayLike | None = None) -> dict[str, Any]:
    """A nerfstudio ``transforms.json`` object (module docstring).

    Parameters
    ----------
    poses : array_like, shape (N_C, 5)
        The poses.
    camera : CameraModel
        The camera, for the intrinsics.
    width, height : int
        Image size in pixels.
    ids : sequence, optional
        One id per camera, for the image names (default ``0 .. N_C - 1``).
    units : {"mm", "m"}
        Unit of the translations.
    file_paths : sequence of str, optional
        Each camera's image, as nerfstudio reads it (relative to the file's folder);
        default ``images/camera_<id>.png``, with a ``note`` that they do not exist.
    transform : array_like (4, 4), optional
        Applied to every camera-to-world matrix first (mm): the world of the poses to
        the coordinates written (:func:`export_poses`'s ``coordinates``).

    Returns
    -------
    dict
        The ``transforms.json`` object: intrinsics at the top level and one frame per
        camera with its camera-to-world ``transform_matrix``.

    Raises
    ------
    InvalidParameterError
        For a unit, size or number of file paths that does not fit.
    """
    scale = _units(units)
    fx, fy = intrinsics(camera, width, height)
    cx, cy = principal_point(camera, width, height)
    p = np.asarray(poses, dtype=float)
    ids = list(range(len(p))) if ids is None else ids
    if file_paths is not None and len(file_paths) != len(p):
        raise InvalidParameterError(f"{len(file_paths)} image paths for {len(p)} cameras")
    frames = []
    T = np.eye(4) if transform is None else np.asarray(transform, dtype=float)
    for n, (i, pose) in enumerate(zip(ids, p, strict=True)):
        m = T @ camera_to_world(pose)
        m[:3, 3] *= scale
        path = f"images/camera_{i}.png" if file_paths is None else str(file_paths[n])
        frames.append({"file_path": path, "transform_matrix": m.tolist(), "camera_id": i})
    out: dict[str, Any] = {
        "camera_model": "OPENCV", "fl_x": fx, "fl_y": fy, "cx": cx + 0.5, "cy": cy + 0.5,
        "w": int(width), "h": int(height), "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0,
        "units": units, "frames": frames}
    if file_paths is None:
        out["note"] = ("file_path names the image each camera is to take at its goal pose; "
                       "none exists yet: take them, or export with --images DIR or "
                       "--image-template")
    return out


def image_paths(ids: Sequence[Any], output: str | os.PathLike[str], *,
                images: str | os.PathLike[str] | None = None,
                image_template: str | None = None) -> list[str] | None:
    """The ``file_path`` of each camera of a nerfstudio export (module docstring).

    Parameters
    ----------
    ids : sequence
        The cameras' ids, in file order.
    output : str or path-like
        The ``transforms.json`` to write: paths are relative to its folder.
    images : str or path-like, optional
        A folder holding one image per camera (``.png``, ``.jpg``, ``.jpeg``,
        ``.tif``, ``.tiff``, ``.exr``, ``.bmp``), taken in natural name order.
    image_template : str, optional
        A :meth:`str.format` pattern with the fields ``id`` and ``index``.

    Returns
    -------
    list of str or None
        One path per camera; None when neither ``images`` nor ``image_template`` is
        given.

    Raises
    ------
    InvalidParameterError
        For both given, a folder that is missing or holds another number of images,
        or a template that does not format.
    """
    if images is not None and image_template is not None:
        raise InvalidParameterError("give images or image_template, not both")
    if image_template is not None:
        try:
            return [image_template.format(id=i, index=n) for n, i in enumerate(ids)]
        except (KeyError, IndexError, ValueError, AttributeError) as exc:
            raise InvalidParameterError(
                f"image template {image_template!r} does not format with the fields id and "
                f"index: {exc!r}") from None
    if images is None:
        return None
    from coverage_opt.files import natural_key

    folder = Path(images)
    if not folder.is_dir():
        raise InvalidParameterError(f"{images}: no such folder of images")
    found = sorted((f for f in folder.iterdir()
                    if f.is_file() and f.suffix.lower() in IMAGE_EXTENSIONS),
                   key=lambda f: natural_key(f.name))
    if len(found) != len(ids):
        raise InvalidParameterError(f"{images}: {len(found)} images for {len(ids)} cameras "
                                    "(one image per camera, in natural name order)")
    base = Path(output).resolve().parent
    return [os.path.relpath(f.resolve(), base) for f in found]


def _quat_xyzw(R: np.ndarray) -> list[float]:
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(R).as_quat()  # scalar last
    if q[3] < 0:
        q = -q
    return [float(v) + 0.0 for v in q]


def ros_stamp(seconds: float) -> dict[str, int]:
    """A ROS 2 ``builtin_interfaces/Time``: whole seconds and nanoseconds.

    Parameters
    ----------
    seconds : float
        The time in seconds, ``>= 0``.

    Returns
    -------
    dict
        ``{"sec": int, "nanosec": int}`` with ``0 <= nanosec < 10**9``.

    Examples
    --------
    >>> ros_stamp(1.5)
    {'sec': 1, 'nanosec': 500000000}
    """
    check_number(seconds, "stamp", min=0)
    sec = math.floor(float(seconds))  # whole seconds first: 1.7e9 s * 1e9 overflows a double's
    ns = round((float(seconds) - sec) * 1e9)  # integers, its fraction does not
    if ns >= 1_000_000_000:
        sec, ns = sec + 1, ns - 1_000_000_000
    return {"sec": int(sec), "nanosec": int(ns)}


def to_ros(poses: ArrayLike, ids: Sequence[Any] | None = None,
           frame_id: str = "world", stamp: float = 0.0,
           transform: ArrayLike | None = None) -> dict[str, Any]:
    """ROS poses of the optical frames, in metres (module docstring).

    Parameters
    ----------
    poses : array_like, shape (N_C, 5)
        The poses.
    ids : sequence, optional
        One id per camera (default ``0 .. N_C - 1``).
    frame_id : str
        The ``header.frame_id`` of the pose array: the frame the poses are in.
    stamp : float
        The ``header.stamp``, in seconds.
    transform : array_like (4, 4), optional
        Applied to every camera-to-world matrix first (mm), as in
        :func:`to_nerfstudio`.

    Returns
    -------
    dict
        A ``PoseArray``-like object: position and orientation (quaternion scalar last)
        of each camera's optical frame.

    Raises
    ------
    InvalidParameterError
        For an empty ``frame_id`` or a negative stamp.
    """
    if not isinstance(frame_id, str) or not frame_id.strip():
        raise InvalidParameterError(f"frame_id must be a non-empty string, got {frame_id!r}")
    header = {"stamp": ros_stamp(stamp), "frame_id": frame_id}
    p = np.asarray(poses, dtype=float)
    ids = list(range(len(p))) if ids is None else ids
    out = []
    T = np.eye(4) if transform is None else np.asarray(transform, dtype=float)
    for i, pose in zip(ids, p, strict=True):
        R = T[:3, :3] @ rotation_matrix(pose[3], pose[4]) @ OPTICAL_FLIP
        x, y, z, w = _quat_xyzw(R)
        px, py, pz = ((T[:3, :3] @ pose[:3] + T[:3, 3]) / 1000.0).tolist()
        out.append({"id": i, "position": {"x": px, "y": py, "z": pz},
                    "orientation": {"x": x, "y": y, "z": z, "w": w}})
    return {"header": header, "units": "m",
            "frame": "optical: +z along the view axis, +x right, +y down", "poses": out}


def to_open3d(poses: ArrayLike, camera: CameraModel, width: int, height: int,
              units: str = "mm", transform: ArrayLike | None = None) -> dict[str, Any]:
    """An Open3D ``PinholeCameraTrajectory`` object (module docstring).

    Parameters
    ----------
    poses : array_like, shape (N_C, 5)
        The poses.
    camera : CameraModel
        The camera, for the intrinsics.
    width, height : int
        Image size in pixels.
    units : {"mm", "m"}
        Unit of the translations.
    transform : array_like (4, 4), optional
        Applied to every camera-to-world matrix first (mm), as in
        :func:`to_nerfstudio`.

    Returns
    -------
    dict
        The trajectory: per camera the world-to-camera extrinsic of the optical frame
        and the intrinsic matrix, both column-major.
    """
    scale = _units(units)
    fx, fy = intrinsics(camera, width, height)
    cx, cy = principal_point(camera, width, height)
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    params = []
    T = np.eye(4) if transform is None else np.asarray(transform, dtype=float)
    for pose in np.asarray(poses, dtype=float):
        c2w = np.eye(4)
        c2w[:3, :3] = T[:3, :3] @ rotation_matrix(pose[3], pose[4]) @ OPTICAL_FLIP
        c2w[:3, 3] = (T[:3, :3] @ pose[:3] + T[:3, 3]) * scale
        w2c = np.eye(4)
        w2c[:3, :3] = c2w[:3, :3].T
        w2c[:3, 3] = -c2w[:3, :3].T @ c2w[:3, 3]
        params.append({
            "class_name": "PinholeCameraParameters",
            "extrinsic": w2c.ravel(order="F").tolist(),
            "intrinsic": {"width": int(width), "height": int(height),
                          "intrinsic_matrix": K.ravel(order="F").tolist()},
            "version_major": 1, "version_minor": 0,
        })
    return {"class_name": "PinholeCameraTrajectory", "parameters": params,
            "version_major": 1, "version_minor": 0}


def export_poses(goal: str | os.PathLike[str], fmt: str, output: str | os.PathLike[str], *,
                 image_size: tuple[int, int] | None = None, units: str | None = None,
                 frame_id: str = "world", stamp: float | None = None,
                 images: str | os.PathLike[str] | None = None,
                 image_template: str | None = None,
                 coordinates: str | None = None) -> Path:
    """Write the poses of a goal-poses file in another tool's format (module docstring).

    Parameters
    ----------
    goal : path-like
        A ``coverage-opt/goal-poses@1`` file, or a run file (the poses after its last
        frame).
    fmt : {"nerfstudio", "ros", "open3d"}
        The format to write.
    output : path-like
        The JSON file to write (atomically).
    image_size : (int, int), optional
        Width and height in pixels of the intrinsics (nerfstudio, Open3D) for the
        cone camera (default 1280 x 720); a pinhole camera uses its own.
    units : {"mm", "m"}, optional
        Translation unit of nerfstudio and Open3D (ROS is always in metres); default:
        the goal file's ``source_units``, the unit of the recording it was planned on.
    frame_id : str
        ROS: the ``header.frame_id``.
    stamp : float, optional
        ROS: the ``header.stamp`` in seconds; default the goal frame's time, ``frame /
        33`` (0 without a frame).
    images : path-like, optional
        nerfstudio: a folder of one image per camera (:func:`image_paths`).
    image_template : str, optional
        nerfstudio: an image path pattern with the fields ``id`` and ``index``.
    coordinates : {"source", "world"}, optional
        ``"world"``: the planner's world, as the goal file holds the poses;
        ``"source"``: the recording's own coordinates (the goal's
        ``source_to_world`` undone: a depth recording's first camera, or its poses'
        world). Default: ``"source"`` when the goal has a ``source_to_world``, else
        ``"world"`` (the same for a scene of clouds).

    Returns
    -------
    Path
        ``output``.

    Raises
    ------
    InvalidParameterError
        For an unknown format, image size or unit, or images that do not fit.
    InvalidFileError
        For a goal file that cannot be read.

    Examples
    --------
    >>> import json, os, tempfile
    >>> from coverage_opt.io import save_poses
    >>> from problems.table1 import goal_poses
    >>> d = tempfile.mkdtemp()
    >>> save_poses(goal_poses(), os.path.join(d, "goal.json"))
    >>> out = export_poses(os.path.join(d, "goal.json"), "ros", os.path.join(d, "ros.json"),
    ...                    frame_id="camera_base", stamp=2.5)
    >>> ros = json.load(open(out))
    >>> len(ros["poses"]), ros["header"]
    (6, {'stamp': {'sec': 2, 'nanosec': 500000000}, 'frame_id': 'camera_base'})
    """
    from coverage_opt.io.strict_json import write_json

    check_choice(fmt, "pose format", FORMATS)
    if image_size is not None:
        image_size_of(CameraModel(), image_size)  # check the size before reading
    if units is not None:
        _units(units)
    if stamp is not None:
        check_number(stamp, "stamp", min=0)
    if fmt != "nerfstudio" and (images is not None or image_template is not None):
        raise InvalidParameterError("images and image_template go with the nerfstudio format")
    if fmt != "ros" and (frame_id != "world" or stamp is not None):
        raise InvalidParameterError("frame_id and stamp go with the ros format")
    if coordinates is not None:
        check_choice(coordinates, "coordinates", COORDINATES)
    g = read_goal(goal)
    poses, ids, camera = g["poses"], g["ids"], g["camera"]
    unit = g["source_units"] if units is None else units
    s2w = g["source_to_world"]
    if coordinates == "source" and s2w is None:
        raise InvalidParameterError(f"{goal}: coordinates='source' needs a goal planned on a "
                                    "recording placed in the planner's world (a depth "
                                    "recording); its poses are already in the recording's "
                                    "coordinates")
    transform = None
    if s2w is not None and coordinates != "world":
        transform = np.linalg.inv(s2w)
    if fmt == "ros":
        when = stamp if stamp is not None else (
            0.0 if g["frame"] is None else g["frame"] / FRAME_RATE_HZ)
        data = to_ros(poses, ids, frame_id=frame_id, stamp=when, transform=transform)
    else:
        width, height = image_size_of(camera, image_size)
        if fmt == "nerfstudio":
            paths = image_paths(ids, output, images=images, image_template=image_template)
            data = to_nerfstudio(poses, camera, width, height, ids, unit, file_paths=paths,
                                 transform=transform)
        else:
            data = to_open3d(poses, camera, width, height, unit, transform=transform)
    data["coordinates"] = "world" if transform is None else "source"
    write_json(output, data)
    return Path(output)
