"""Goal poses in the formats of other tools: nerfstudio, ROS, Open3D.

A goal-poses file holds, per camera, the pose ``(x, y, z, Q_X, Q_Y)`` in mm and its
camera-to-world matrix ``[R | p]`` with ``R = R_x(-Q_Y) @ R_y(Q_X)``. In that camera
frame the view axis is ``-z`` (``d = R @ (0, 0, -1)``) and ``x``, ``y`` span the image
plane (which way is "up" is a choice: ``+y``). The camera model is a cone of half-angle
``fov_half``; for a pinhole image of ``W x H`` pixels the cone is inscribed in the
image (it touches the edges of the shorter side): ``f = min(W, H) / 2 / tan(fov_half)``
pixels, square pixels, principal point at the centre.

- **nerfstudio** (``transforms.json``): ``frames[*].transform_matrix`` is the goal
  file's camera-to-world matrix unchanged: nerfstudio's camera frame is OpenGL's
  (``-z`` forward, ``+y`` up, ``+x`` right), the same as ours. Intrinsics ``fl_x``,
  ``fl_y``, ``cx = W / 2``, ``cy = H / 2``, ``w``, ``h``, ``camera_model`` OPENCV (no
  distortion) at the top level; ``file_path`` names an image per camera
  (``images/camera_<id>.png``) for the user to fill. Positions in mm (``units="m"``:
  metres).
- **ROS** (a ``geometry_msgs/PoseArray``-like JSON): ``{"header": {"frame_id":
  "world"}, "poses": [{"id", "position": {x, y, z}, "orientation": {x, y, z, w}}]}``
  in metres, quaternion scalar last, of the *optical* frame (REP 103: ``+z`` along the
  view axis, ``+x`` right, ``+y`` down), i.e. ``R_optical = R @ diag(1, -1, -1)``.
- **Open3D** (``PinholeCameraTrajectory`` JSON, read by
  ``open3d.io.read_pinhole_camera_trajectory``): one ``PinholeCameraParameters`` per
  camera, ``extrinsic`` = world-to-camera of the optical frame (OpenCV convention,
  ``+z`` forward, ``+y`` down), ``intrinsic.intrinsic_matrix`` with ``cx = (W - 1) / 2``,
  ``cy = (H - 1) / 2`` (pixel centres at integers); both matrices column-major, as
  Open3D stores them. Translations in mm (``units="m"``: metres).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from coverage_opt.errors import InvalidFileError, InvalidParameterError
from coverage_opt.geometry import CameraModel, camera_to_world, rotation_matrix
from coverage_opt.validation import check_choice, check_int, check_number

__all__ = ["FORMATS", "load_goal", "intrinsics", "to_nerfstudio", "to_ros", "to_open3d",
           "export_poses", "OPTICAL_FLIP"]

FORMATS = ("nerfstudio", "ros", "open3d")
#: Our camera frame (-z forward, +y up) to the optical frame (+z forward, +y down).
OPTICAL_FLIP = np.diag([1.0, -1.0, -1.0])
_UNITS = {"mm": 1.0, "m": 1e-3}


def load_goal(path: str | os.PathLike[str]) -> tuple[np.ndarray, list[Any], CameraModel]:
    """Poses (N_C, 5), camera ids and the camera model of a goal-poses file.

    The quaternions and matrices are checked against the angles on reading; a file
    without a ``camera`` block gets the default ``CameraModel()``.

    A run file (``coverage-opt/run@1``: ``coverage-opt interpolate`` or ``live``)
    gives the poses after its last frame, with the default camera.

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
    from coverage_opt.io import RUN_SCHEMA
    from coverage_opt.io.poses import POSES_SCHEMA, poses_from_dict
    from coverage_opt.io.strict_json import read_json

    data = read_json(path)
    if data.get("schema") == RUN_SCHEMA:
        last = _run_last_poses(data, path)
        return last, list(range(len(last))), CameraModel()
    data = read_json(path, POSES_SCHEMA)
    poses = poses_from_dict(data, path)
    ids = [c.get("id", i) for i, c in enumerate(data["cameras"])]
    cam = data.get("camera")
    if cam is None:
        return poses, ids, CameraModel()
    if not isinstance(cam, dict):
        raise InvalidFileError(path, "field 'camera' must be an object")
    vals: dict[str, float] = {}
    for key in ("fov_half_rad", "near_mm", "far_mm"):
        v = check_number(cam.get(key), f"field 'camera.{key}'",
                         error=lambda msg: InvalidFileError(path, msg))
        assert v is not None  # allow_none is off
        vals[key] = v
    try:
        model = CameraModel(fov_half=vals["fov_half_rad"], near=vals["near_mm"],
                            far=vals["far_mm"])
    except InvalidParameterError as exc:
        raise InvalidFileError(path, f"field 'camera': {exc}") from None
    return poses, ids, model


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
    f = min(width, height) / 2.0 / np.tan(camera.fov_half)
    return float(f), float(f)


def _units(units: str) -> float:
    return _UNITS[check_choice(units, "units", tuple(_UNITS))]


def to_nerfstudio(poses: ArrayLike, camera: CameraModel, width: int, height: int,
                  ids: Sequence[Any] | None = None, units: str = "mm") -> dict[str, Any]:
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

    Returns
    -------
    dict
        The ``transforms.json`` object: intrinsics at the top level and one frame per
        camera with its camera-to-world ``transform_matrix``.
    """
    scale = _units(units)
    fx, fy = intrinsics(camera, width, height)
    p = np.asarray(poses, dtype=float)
    ids = list(range(len(p))) if ids is None else ids
    frames = []
    for i, pose in zip(ids, p, strict=True):
        m = camera_to_world(pose)
        m[:3, 3] *= scale
        frames.append({"file_path": f"images/camera_{i}.png", "transform_matrix": m.tolist(),
                       "camera_id": i})
    return {"camera_model": "OPENCV", "fl_x": fx, "fl_y": fy, "cx": width / 2.0,
            "cy": height / 2.0, "w": int(width), "h": int(height),
            "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0,
            "units": units, "frames": frames}


def _quat_xyzw(R: np.ndarray) -> list[float]:
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(R).as_quat()  # scalar last
    if q[3] < 0:
        q = -q
    return [float(v) + 0.0 for v in q]


def to_ros(poses: ArrayLike, ids: Sequence[Any] | None = None,
           frame_id: str = "world") -> dict[str, Any]:
    """ROS poses of the optical frames, in metres (module docstring).

    Parameters
    ----------
    poses : array_like, shape (N_C, 5)
        The poses.
    ids : sequence, optional
        One id per camera (default ``0 .. N_C - 1``).
    frame_id : str
        The ``header.frame_id`` of the pose array.

    Returns
    -------
    dict
        A ``PoseArray``-like object: position and orientation (quaternion scalar last)
        of each camera's optical frame.
    """
    p = np.asarray(poses, dtype=float)
    ids = list(range(len(p))) if ids is None else ids
    out = []
    for i, pose in zip(ids, p, strict=True):
        R = rotation_matrix(pose[3], pose[4]) @ OPTICAL_FLIP
        x, y, z, w = _quat_xyzw(R)
        px, py, pz = (pose[:3] / 1000.0).tolist()
        out.append({"id": i, "position": {"x": px, "y": py, "z": pz},
                    "orientation": {"x": x, "y": y, "z": z, "w": w}})
    return {"header": {"frame_id": frame_id}, "units": "m",
            "frame": "optical: +z along the view axis, +x right, +y down", "poses": out}


def to_open3d(poses: ArrayLike, camera: CameraModel, width: int, height: int,
              units: str = "mm") -> dict[str, Any]:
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

    Returns
    -------
    dict
        The trajectory: per camera the world-to-camera extrinsic of the optical frame
        and the intrinsic matrix, both column-major.
    """
    scale = _units(units)
    fx, fy = intrinsics(camera, width, height)
    K = np.array([[fx, 0.0, (width - 1) / 2.0], [0.0, fy, (height - 1) / 2.0],
                  [0.0, 0.0, 1.0]])
    params = []
    for pose in np.asarray(poses, dtype=float):
        c2w = np.eye(4)
        c2w[:3, :3] = rotation_matrix(pose[3], pose[4]) @ OPTICAL_FLIP
        c2w[:3, 3] = pose[:3] * scale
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
                 image_size: tuple[int, int] = (1280, 720), units: str = "mm") -> Path:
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
    image_size : (int, int)
        Width and height in pixels of the intrinsics (nerfstudio, Open3D).
    units : {"mm", "m"}
        Translation unit of nerfstudio and Open3D (ROS is always in metres).

    Returns
    -------
    Path
        ``output``.

    Raises
    ------
    InvalidParameterError
        For an unknown format, image size or unit.
    InvalidFileError
        For a goal file that cannot be read.

    Examples
    --------
    >>> import json, os, tempfile
    >>> from coverage_opt.io import save_poses
    >>> from problems.table1 import goal_poses
    >>> d = tempfile.mkdtemp()
    >>> save_poses(goal_poses(), os.path.join(d, "goal.json"))
    >>> out = export_poses(os.path.join(d, "goal.json"), "ros", os.path.join(d, "ros.json"))
    >>> len(json.load(open(out))["poses"])
    6
    """
    from coverage_opt.io.strict_json import write_json

    check_choice(fmt, "pose format", FORMATS)
    width, height = image_size
    intrinsics(CameraModel(), width, height)  # check the size before reading
    _units(units)
    poses, ids, camera = load_goal(goal)
    if fmt == "nerfstudio":
        data = to_nerfstudio(poses, camera, width, height, ids, units)
    elif fmt == "ros":
        data = to_ros(poses, ids)
    else:
        data = to_open3d(poses, camera, width, height, units)
    write_json(output, data)
    return Path(output)
