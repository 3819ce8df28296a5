"""The planner's camera from a file: a camera file, or the intrinsics a recording comes with.

:func:`load_camera_file` is what ``--camera FILE`` reads:

- a JSON file with a ``schema``: a camera file (``coverage-opt/camera@1``) or the
  ``camera`` block of a goal or run file (:func:`coverage_opt.io.load_camera`);
- any other intrinsics file (ROS ``CameraInfo`` YAML, COLMAP ``cameras.txt``, a plain
  3 x 3 ``K`` matrix, an Open3D ``PinholeCameraIntrinsic`` JSON, OpenCV YAML): a
  :class:`~coverage_opt.geometry.PinholeCamera` with those intrinsics
  (:func:`problems.depth.read_intrinsics`; distortion is not modelled).

The depth range of a pinhole read from intrinsics is the default one (10 to 600 mm)
unless ``near`` and ``far`` are given.
"""

from __future__ import annotations

import os
from pathlib import Path

from coverage_opt.errors import InvalidFileError, InvalidParameterError
from coverage_opt.geometry import CameraModel, PinholeCamera
from coverage_opt.io import load_camera

__all__ = ["load_camera_file", "NO_SIZE_HINT"]

#: What a file without an image size asks for (the command line words it as its flag).
NO_SIZE_HINT = "pass size=(width, height) in pixels"


def load_camera_file(path: str | os.PathLike[str], *, size: tuple[int, int] | None = None,
                     near: float | None = None, far: float | None = None) -> CameraModel:
    """The camera of a camera file or an intrinsics file (module docstring).

    Parameters
    ----------
    path : str or path-like
        The file.
    size : (int, int), optional
        Image width and height in pixels, for intrinsics that do not hold them (a K
        matrix); must agree with a file that does.
    near, far : float, optional
        Depth range in mm (default: the file's, else 10 and 600 mm).

    Returns
    -------
    CameraModel
        A cone or a :class:`~coverage_opt.geometry.PinholeCamera`.

    Raises
    ------
    InvalidFileError
        For a file that holds no camera.
    InvalidParameterError
        For a size that disagrees with the file's.

    Examples
    --------
    >>> import os, tempfile
    >>> from coverage_opt.io import save_camera
    >>> f = os.path.join(tempfile.mkdtemp(), "cam.json")
    >>> save_camera(PinholeCamera(fx=400.0, fy=400.0, cx=319.5, cy=239.5, width=640,
    ...                           height=480), f)
    >>> load_camera_file(f).model
    'pinhole'
    """
    from coverage_opt.io import read_json

    p = Path(path)
    if p.suffix.lower() == ".json" and "schema" in read_json(p):
        cam = load_camera(p, near=near, far=far)
        if size is not None and isinstance(cam, PinholeCamera) \
                and size != (cam.width, cam.height):
            raise InvalidParameterError(f"size {size[0]}x{size[1]} differs from {path}'s "
                                        f"{cam.width}x{cam.height}")
        if size is not None and not isinstance(cam, PinholeCamera):
            raise InvalidParameterError(f"size goes with pinhole intrinsics; {path} holds a "
                                        "cone camera")
        return cam
    from problems.depth import read_intrinsics

    k = read_intrinsics(p)
    if k.width is not None and k.height is not None:
        if size is not None and size != (k.width, k.height):
            raise InvalidParameterError(f"size {size[0]}x{size[1]} differs from {path}'s "
                                        f"{k.width}x{k.height}")
        width, height = k.width, k.height
    elif size is not None:
        width, height = size
    else:
        raise InvalidFileError(path, f"gives no image size; {NO_SIZE_HINT}")
    base = CameraModel()
    try:
        return PinholeCamera(fx=k.fx, fy=k.fy, cx=k.cx, cy=k.cy, width=width, height=height,
                             near=base.near if near is None else near,
                             far=base.far if far is None else far)
    except InvalidParameterError as exc:
        raise InvalidFileError(path, str(exc)) from None
