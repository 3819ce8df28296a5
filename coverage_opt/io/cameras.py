"""Camera files: the planner's camera, a cone or a pinhole, as a JSON block and a file.

The same block is the ``camera`` field of goal-poses and run files and the body of a
camera file (``coverage-opt/camera@1``, what ``--camera FILE`` reads):

- cone (the default, the paper's): ``{"model": "cone", "fov_half_rad", "fov_half_deg",
  "near_mm", "far_mm", "d_col_mm"}``;
- pinhole: ``{"model": "pinhole", "fx", "fy", "cx", "cy", "width", "height",
  "near_mm", "far_mm", "d_col_mm"}`` (pixels; ``fov_half_rad`` and ``fov_half_deg``
  are written too, derived, and not read back).

``fov_half_deg`` is informative: a reader uses ``fov_half_rad``. ``d_col_mm`` may be
left out (default 15 mm); so may ``near_mm`` and ``far_mm`` (10 and 600 mm).
Intrinsics files as recordings come with them (Open3D, ROS, COLMAP, OpenCV) are read by
:func:`problems.cameras.load_camera_file`, what ``--camera`` calls.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from coverage_opt.errors import InvalidFileError, InvalidParameterError
from coverage_opt.geometry import CameraModel, PinholeCamera

__all__ = ["CAMERA_SCHEMA", "camera_to_dict", "camera_from_dict", "save_camera", "load_camera"]

CAMERA_SCHEMA = "coverage-opt/camera@1"
_DEFAULT = CameraModel()


def camera_to_dict(camera: CameraModel | None = None) -> dict[str, Any]:
    """The ``camera`` block of a goal-poses, run or camera file (module docstring).

    Parameters
    ----------
    camera : CameraModel, optional
        The camera to describe (default ``CameraModel()``).

    Returns
    -------
    dict
        ``model`` and the model's numbers.

    Examples
    --------
    >>> camera_to_dict()["model"], round(camera_to_dict()["fov_half_deg"], 6)
    ('cone', 35.0)
    >>> sorted(camera_to_dict(PinholeCamera(fx=500.0, fy=500.0, cx=319.5, cy=239.5,
    ...                                     width=640, height=480)))[:4]
    ['cx', 'cy', 'd_col_mm', 'far_mm']
    """
    cam = _DEFAULT if camera is None else camera
    out: dict[str, Any] = {"model": cam.model}
    if isinstance(cam, PinholeCamera):
        out.update({"fx": cam.fx, "fy": cam.fy, "cx": cam.cx, "cy": cam.cy,
                    "width": cam.width, "height": cam.height})
    out.update({"fov_half_rad": float(cam.fov_half),
                "fov_half_deg": float(np.rad2deg(cam.fov_half)), "near_mm": float(cam.near),
                "far_mm": float(cam.far), "d_col_mm": float(cam.d_col)})
    return out


def _num(block: dict[str, Any], key: str, path: str | os.PathLike[str],
         default: float | None = None) -> float:
    v = block.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        what = "is missing" if key not in block else f"must be a finite number, got {v!r}"
        raise InvalidFileError(path, f"field 'camera.{key}' {what}")
    return float(v)


def camera_from_dict(block: Any, path: str | os.PathLike[str] = "<camera>") -> CameraModel:
    """The camera of a ``camera`` block (module docstring), checked.

    Parameters
    ----------
    block : dict
        The block, as :func:`camera_to_dict` writes it.
    path : str or path-like
        How errors name the source.

    Returns
    -------
    CameraModel
        A :class:`~coverage_opt.geometry.CameraModel` or a
        :class:`~coverage_opt.geometry.PinholeCamera`.

    Raises
    ------
    InvalidFileError
        For a block that is not an object, an unknown model, a missing or
        non-finite number, or values the camera refuses.

    Examples
    --------
    >>> camera_from_dict(camera_to_dict()) == CameraModel()
    True
    >>> camera_from_dict({"model": "fisheye"})
    Traceback (most recent call last):
    ...
    coverage_opt.errors.InvalidFileError: <camera>: field 'camera.model' must be 'cone' or 'pinhole', got 'fisheye'
    """
    if not isinstance(block, dict):
        raise InvalidFileError(path, "field 'camera' must be an object")
    model = block.get("model", "cone")
    near = _num(block, "near_mm", path, _DEFAULT.near)
    far = _num(block, "far_mm", path, _DEFAULT.far)
    d_col = _num(block, "d_col_mm", path, _DEFAULT.d_col)
    try:
        if model == "cone":
            return CameraModel(fov_half=_num(block, "fov_half_rad", path), near=near, far=far,
                               d_col=d_col)
        if model == "pinhole":
            size = []
            for key in ("width", "height"):
                v = block.get(key)
                if key not in block:
                    raise InvalidFileError(path, f"field 'camera.{key}' is missing")
                if isinstance(v, bool) or not isinstance(v, int):
                    raise InvalidFileError(path, f"field 'camera.{key}' must be an integer "
                                                 f"number of pixels, got {v!r}")
                size.append(v)
            return PinholeCamera(fx=_num(block, "fx", path), fy=_num(block, "fy", path),
                                 cx=_num(block, "cx", path), cy=_num(block, "cy", path),
                                 width=size[0], height=size[1], near=near, far=far,
                                 d_col=d_col)
    except InvalidParameterError as exc:
        raise InvalidFileError(path, f"field 'camera': {exc}") from None
    raise InvalidFileError(path, f"field 'camera.model' must be 'cone' or 'pinhole', got "
                                 f"{model!r}")


def save_camera(camera: CameraModel, path: str | os.PathLike[str]) -> None:
    """Write a camera file (``coverage-opt/camera@1``), atomically.

    Parameters
    ----------
    camera : CameraModel
        The camera (cone or pinhole).
    path : str or path-like
        The JSON file to write.
    """
    from coverage_opt.io.strict_json import write_json

    write_json(path, {"schema": CAMERA_SCHEMA, **camera_to_dict(camera)})


def load_camera(path: str | os.PathLike[str], *, near: float | None = None,
                far: float | None = None) -> CameraModel:
    """Read a camera: a camera file, or a goal-poses or run file's ``camera`` block.

    Parameters
    ----------
    path : str or path-like
        The JSON file.
    near, far : float, optional
        The depth range in mm, replacing the file's.

    Returns
    -------
    CameraModel
        The camera (:class:`~coverage_opt.geometry.PinholeCamera` for a pinhole).

    Raises
    ------
    InvalidFileError
        For a file that is neither, or a camera its values do not make.

    Examples
    --------
    >>> import os, tempfile
    >>> cam = PinholeCamera(fx=500.0, fy=500.0, cx=319.5, cy=239.5, width=640, height=480)
    >>> f = os.path.join(tempfile.mkdtemp(), "camera.json")
    >>> save_camera(cam, f)
    >>> load_camera(f) == cam, load_camera(f, far=300.0).far
    (True, 300.0)
    """
    from coverage_opt.io.strict_json import read_json

    data = read_json(path)
    schema = data.get("schema")
    if schema == CAMERA_SCHEMA:
        block = {k: v for k, v in data.items() if k != "schema"}
    elif isinstance(schema, str) and schema.startswith("coverage-opt/"):
        if "camera" not in data:
            raise InvalidFileError(path, f"a {schema} file with no 'camera' block")
        block = data["camera"]
    else:
        raise InvalidFileError(path, f"is not a camera file ({CAMERA_SCHEMA!r}, or a goal or "
                                     "run file with a 'camera' block)")
    if not isinstance(block, dict):
        raise InvalidFileError(path, "field 'camera' must be an object")
    block = dict(block)
    if near is not None:
        block["near_mm"] = near
    if far is not None:
        block["far_mm"] = far
    return camera_from_dict(block, path)
