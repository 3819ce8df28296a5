"""Pinhole intrinsics of a depth camera, from the files calibration tools write.

One small frozen dataclass, :class:`Intrinsics` (``fx, fy, cx, cy`` in pixels, the
image ``width`` and ``height``), and one reader, :func:`read_intrinsics`, that picks
the format from the file:

- ``.json``: an Open3D ``PinholeCameraIntrinsic`` (``o3d.io.write_pinhole_camera_intrinsic``:
  ``width``, ``height`` and ``intrinsic_matrix``, the 3 x 3 matrix in column-major
  order).
- ``.yaml`` / ``.yml``: a ROS ``sensor_msgs/CameraInfo``, either as
  ``camera_calibration`` writes it (``image_width``, ``image_height``,
  ``camera_matrix: {rows, cols, data}``) or as a dumped message (``width``,
  ``height``, ``K: [9]`` in ROS 1, ``k: [9]`` in ROS 2); or an OpenCV ``FileStorage``
  YAML (a ``%YAML:1.0`` header, matrices tagged ``!!opencv-matrix``), read without
  OpenCV: the first of ``M1``, ``K1``, ``K``, ``camera_matrix``, ``cameraMatrix``
  (SCARED's ``endoscope_calibration.yaml`` has ``M1`` for the left camera), the size
  from ``image_width``/``image_height`` or ``width``/``height`` when present.
- ``.txt``: a COLMAP ``cameras.txt`` (``CAMERA_ID MODEL WIDTH HEIGHT PARAMS``; models
  ``PINHOLE`` fx fy cx cy, ``SIMPLE_PINHOLE`` f cx cy, ``OPENCV`` fx fy cx cy k1 k2
  p1 p2), or plain numbers: 9 (a 3 x 3 K), 12 (a 3 x 4 projection matrix P, whose
  left 3 x 3 block is taken; Hamlyn's ``intrinsics.txt``) or 4 (``fx fy cx cy``).
- ``.npy``: a 3 x 3 K (or 3 x 4 P).
- ``.ini``: StereoMIS's ``StereoCalibration.ini``: the section of the left camera
  (the first section whose name contains ``left``, else the first with ``fc_x``):
  ``fc_x``, ``fc_y``, ``cc_x``, ``cc_y``, and ``res_x``, ``res_y`` for the size.

Conventions: pixel ``(u, v)`` is column u, row v, the centre of the top-left pixel
is ``(0, 0)`` (OpenCV's, ROS's and Open3D's convention). COLMAP puts the centre of
that pixel at ``(0.5, 0.5)``, so its principal point is shifted by -0.5 pixel.
Distortion coefficients (``OPENCV``'s k1 k2 p1 p2, ROS's ``D``, OpenCV's ``D1``, the
ini's ``kc_*``) are **ignored**: the depth images of the supported datasets are
rectified; undistort raw images before reading them. A skew (``K[0, 1]``) other than
zero is refused. A file without the image size (a plain K, an OpenCV YAML without
``image_width``) gives ``width`` and ``height`` None; the depth frames supply them.
"""

from __future__ import annotations

import configparser
import json
import os
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from coverage_opt.errors import InvalidFileError
from coverage_opt.files import read_bytes
from coverage_opt.geometry import intrinsic_matrix

__all__ = ["Intrinsics", "read_intrinsics", "read_opencv_yaml", "COLMAP_MODELS"]

#: COLMAP camera models read, and their parameter count.
COLMAP_MODELS = {"SIMPLE_PINHOLE": 3, "PINHOLE": 4, "OPENCV": 8}


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera's intrinsics (pixels) and image size.

    Parameters
    ----------
    fx, fy : float
        Focal lengths in pixels (> 0).
    cx, cy : float
        Principal point in pixels, the top-left pixel's centre at (0, 0).
    width, height : int or None
        Image size in pixels; None when the file does not say.

    Examples
    --------
    >>> k = Intrinsics(500.0, 500.0, 319.5, 239.5, 640, 480)
    >>> k.matrix().tolist()[0]
    [500.0, 0.0, 319.5]
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int | None = None
    height: int | None = None

    def matrix(self) -> np.ndarray:
        """The 3 x 3 camera matrix K.

        Returns
        -------
        numpy.ndarray
            ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``.
        """
        return intrinsic_matrix(self.fx, self.fy, self.cx, self.cy)

    def with_size(self, width: int, height: int) -> Intrinsics:
        """These intrinsics with the image size set.

        Parameters
        ----------
        width, height : int
            Image size in pixels.

        Returns
        -------
        Intrinsics
        """
        return replace(self, width=int(width), height=int(height))

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dict.

        Returns
        -------
        dict
            ``fx, fy, cx, cy, width, height``.
        """
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy,
                "width": self.width, "height": self.height}


def _from_k(path, k, width=None, height=None) -> Intrinsics:
    """Intrinsics from a 3 x 3 (or 3 x 4) matrix, checked."""
    try:
        k = np.asarray(k, dtype=float)
    except (TypeError, ValueError):
        raise InvalidFileError(path, "the camera matrix holds something that is not a "
                                     "number") from None
    if k.size == 12:
        k = k.reshape(3, 4)[:, :3]
    if k.size != 9:
        raise InvalidFileError(path, f"expected a 3 x 3 camera matrix (9 numbers) or a "
                                     f"3 x 4 projection matrix (12), got {k.size} numbers")
    k = k.reshape(3, 3)
    if not np.all(np.isfinite(k)):
        raise InvalidFileError(path, "the camera matrix holds NaN or infinite values")
    if k[2, 2] != 1.0 and k[2, 2] > 0:  # a scaled matrix, e.g. a projection matrix
        k = k / k[2, 2]
    if k[0, 1] != 0.0 or k[1, 0] != 0.0 or k[2, 0] != 0.0 or k[2, 1] != 0.0 \
            or k[2, 2] != 1.0:
        raise InvalidFileError(path, "the camera matrix is not of the pinhole form "
                                     "[[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (skew or a "
                                     "wrong last row)")
    return _checked(path, k[0, 0], k[1, 1], k[0, 2], k[1, 2], width, height)


def _checked(path, fx, fy, cx, cy, width, height) -> Intrinsics:
    """The dataclass, after checking that the numbers make a camera."""
    vals = [float(v) for v in (fx, fy, cx, cy)]
    if not all(np.isfinite(vals)):
        raise InvalidFileError(path, "the intrinsics hold NaN or infinite values")
    if vals[0] <= 0 or vals[1] <= 0:
        raise InvalidFileError(path, f"focal lengths must be positive, got fx={vals[0]:g}, "
                                     f"fy={vals[1]:g}")
    size: list[int | None] = []
    for name, v in (("width", width), ("height", height)):
        if v is None:
            size.append(None)
            continue
        try:
            iv = int(v)
        except (TypeError, ValueError):
            raise InvalidFileError(path, f"the image {name} {v!r} is not an integer") from None
        if iv != v or iv < 1:
            raise InvalidFileError(path, f"the image {name} must be a positive integer, got "
                                         f"{v!r}")
        size.append(iv)
    if (size[0] is None) != (size[1] is None):
        raise InvalidFileError(path, "the file gives only one of the image width and height")
    return Intrinsics(vals[0], vals[1], vals[2], vals[3], width=size[0], height=size[1])


def _matrix_node(node) -> Any:
    """A ``{rows, cols, data}`` mapping (ROS, OpenCV) as its data list; else as is."""
    if isinstance(node, dict) and "data" in node:
        return node["data"]
    return node


class _OpenCVLoader:
    """Builds the PyYAML loader that reads OpenCV's ``!!opencv-matrix`` tags."""

    loader: Any = None

    @classmethod
    def get(cls) -> Any:
        """The loader class (built once).

        Returns
        -------
        type
            A ``yaml.SafeLoader`` subclass.
        """
        if cls.loader is None:
            import yaml  # type: ignore[import-untyped, unused-ignore]

            class Loader(yaml.SafeLoader):
                """SafeLoader plus OpenCV's matrix tag."""

            def matrix(loader, node):
                m = loader.construct_mapping(node, deep=True)
                try:
                    data = np.asarray(m["data"], dtype=float)
                    return data.reshape(int(m["rows"]), int(m["cols"]))
                except (KeyError, TypeError, ValueError) as exc:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"malformed opencv-matrix ({exc})", node.start_mark
                    ) from None

            Loader.add_constructor("tag:yaml.org,2002:opencv-matrix", matrix)
            Loader.add_constructor("tag:yaml.org,2002:opencv-nd-matrix", matrix)
            cls.loader = Loader
        return cls.loader


def read_opencv_yaml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a YAML file, OpenCV ``FileStorage`` ones included, without OpenCV.

    The ``%YAML:1.0`` directive OpenCV writes (which PyYAML refuses) is dropped, and
    ``!!opencv-matrix`` mappings become numpy arrays of shape (rows, cols). Of a
    stream of documents (``rostopic echo`` output) the first is read.

    Parameters
    ----------
    path : path-like
        The file.

    Returns
    -------
    dict
        The top-level mapping.

    Raises
    ------
    InvalidFileError
        When the file is missing, not YAML, or not a mapping.

    Examples
    --------
    >>> import tempfile, os
    >>> f = os.path.join(tempfile.mkdtemp(), "calib.yaml")
    >>> _ = open(f, "w").write("%YAML:1.0\\n---\\nM1: !!opencv-matrix\\n   rows: 1\\n"
    ...                        "   cols: 2\\n   dt: d\\n   data: [ 1., 2. ]\\n")
    >>> read_opencv_yaml(f)["M1"].tolist()
    [[1.0, 2.0]]
    """
    import yaml  # type: ignore[import-untyped, unused-ignore]

    try:
        text = read_bytes(path).decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InvalidFileError(path, f"cannot be read as text ({exc})") from None
    text = re.sub(r"\A\s*%YAML[: ]1\.\d+[^\n]*\n", "", text)
    try:
        # the first document: `rostopic echo` ends each message with ``---``
        docs = [d for d in yaml.load_all(text, Loader=_OpenCVLoader.get())  # noqa: S506
                if d is not None]
        doc = docs[0] if docs else None
    except yaml.YAMLError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InvalidFileError(path, f"is not valid YAML ({first})") from None
    if not isinstance(doc, dict):
        raise InvalidFileError(path, "expected a YAML mapping of calibration fields")
    return doc


def _from_yaml(path) -> Intrinsics:
    doc = read_opencv_yaml(path)
    width = doc.get("image_width", doc.get("width"))
    height = doc.get("image_height", doc.get("height"))
    for key in ("camera_matrix", "K", "k", "M1", "K1", "cameraMatrix", "M", "intrinsic_matrix"):
        if key in doc:
            return _from_k(path, _matrix_node(doc[key]), width or None, height or None)
    raise InvalidFileError(path, "no camera matrix: expected camera_matrix (ROS "
                                 "camera_calibration), K or k (a CameraInfo message), or "
                                 "M1, K1, K, cameraMatrix (OpenCV FileStorage)")


def _from_open3d_json(path) -> Intrinsics:
    try:
        doc = json.loads(read_bytes(path).decode("utf-8-sig"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidFileError(path, f"is not valid JSON ({exc})") from None
    if not isinstance(doc, dict) or "intrinsic_matrix" not in doc:
        raise InvalidFileError(path, "expected an Open3D PinholeCameraIntrinsic JSON "
                                     "(width, height, intrinsic_matrix)")
    m = doc["intrinsic_matrix"]
    if not isinstance(m, list) or len(m) != 9:
        raise InvalidFileError(path, "intrinsic_matrix must be a list of 9 numbers "
                                     "(column-major)")
    k = np.asarray(m, dtype=float).reshape(3, 3).T  # Open3D writes column-major
    return _from_k(path, k, doc.get("width"), doc.get("height"))


def _lines(path) -> list[tuple[int, str]]:
    try:
        text = read_bytes(path).decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InvalidFileError(path, f"cannot be read as text ({exc})") from None
    rows = [(i + 1, ln.strip()) for i, ln in enumerate(text.splitlines())]
    return [(i, ln) for i, ln in rows if ln and not ln.startswith("#")]


def _numbers(path, lineno, fields) -> list[float]:
    try:
        return [float(v) for v in fields]
    except ValueError:
        raise InvalidFileError(path, f"line {lineno}: expected numbers, got "
                                     f"{' '.join(fields)!r}") from None


def _from_text(path) -> Intrinsics:
    rows = _lines(path)
    if not rows:
        raise InvalidFileError(path, "empty intrinsics file")
    fields = [(i, [x for x in re.split(r"[\s,;\[\]]+", ln) if x]) for i, ln in rows]
    if any(len(f) > 1 and re.fullmatch(r"[A-Za-z_]+", f[1]) for _, f in fields):
        return _from_colmap(path, fields)  # CAMERA_ID MODEL ...
    nums = [v for i, f in fields for v in _numbers(path, i, f)]
    if len(nums) == 4:  # one line fx fy cx cy
        return _checked(path, nums[0], nums[1], nums[2], nums[3], None, None)
    return _from_k(path, nums)


def _from_colmap(path, fields) -> Intrinsics:
    cams = {}
    for lineno, f in fields:
        if len(f) < 4:
            raise InvalidFileError(path, f"line {lineno}: expected CAMERA_ID MODEL WIDTH "
                                         "HEIGHT PARAMS (a COLMAP cameras.txt)")
        model = f[1].upper()
        if model not in COLMAP_MODELS:
            raise InvalidFileError(path, f"line {lineno}: COLMAP camera model {f[1]} is not "
                                         f"read; expected one of {', '.join(COLMAP_MODELS)}")
        params = _numbers(path, lineno, f[4:])
        if len(params) != COLMAP_MODELS[model]:
            raise InvalidFileError(path, f"line {lineno}: model {model} has "
                                         f"{COLMAP_MODELS[model]} parameters, got "
                                         f"{len(params)}")
        w, h = _numbers(path, lineno, f[2:4])
        if model == "SIMPLE_PINHOLE":
            fx = fy = params[0]
            cx, cy = params[1:3]
        else:
            fx, fy, cx, cy = params[:4]
        # COLMAP's top-left pixel centre is (0.5, 0.5); ours (0, 0)
        cams[f[0]] = _checked(path, fx, fy, cx - 0.5, cy - 0.5, w, h)
    if len(set(cams.values())) > 1:
        raise InvalidFileError(path, f"holds {len(cams)} different cameras; a depth "
                                     "recording has one: keep its line only")
    return next(iter(cams.values()))


def _from_ini(path) -> Intrinsics:
    cp = configparser.ConfigParser()
    try:
        cp.read_string(read_bytes(path).decode("utf-8-sig"))
    except (configparser.Error, UnicodeDecodeError) as exc:
        raise InvalidFileError(path, f"is not a valid ini file ({str(exc).splitlines()[0]})"
                               ) from None
    sections = [s for s in cp.sections() if cp.has_option(s, "fc_x")]
    if not sections:
        raise InvalidFileError(path, "no section with fc_x, fc_y, cc_x, cc_y (StereoMIS "
                                     "StereoCalibration.ini)")
    left = [s for s in sections if "left" in s.lower()]
    sec = cp[(left or sections)[0]]
    try:
        vals = [float(sec[k].split(";")[0]) for k in ("fc_x", "fc_y", "cc_x", "cc_y")]
        size = [float(sec[k]) if k in sec else None for k in ("res_x", "res_y")]
    except (KeyError, ValueError) as exc:
        raise InvalidFileError(path, f"section [{sec.name}]: missing or not a number "
                                     f"({exc})") from None
    return _checked(path, *vals, *size)


def read_intrinsics(path: str | os.PathLike[str]) -> Intrinsics:
    """Read pinhole intrinsics from any of the formats of the module docstring.

    Parameters
    ----------
    path : path-like
        The file; its extension picks the format (``.json``, ``.yaml``/``.yml``,
        ``.txt``, ``.npy``, ``.ini``).

    Returns
    -------
    Intrinsics

    Raises
    ------
    InvalidFileError
        A missing or malformed file, an unknown extension or COLMAP model, a skewed
        or non-pinhole matrix, non-positive focal lengths.

    Examples
    --------
    >>> import tempfile, os
    >>> f = os.path.join(tempfile.mkdtemp(), "cameras.txt")
    >>> _ = open(f, "w").write("# COLMAP\\n1 PINHOLE 640 480 500 501 320 240\\n")
    >>> read_intrinsics(f)
    Intrinsics(fx=500.0, fy=501.0, cx=319.5, cy=239.5, width=640, height=480)
    """
    p = Path(path)
    ext = p.suffix.lower()
    readers = {".json": _from_open3d_json, ".yaml": _from_yaml, ".yml": _from_yaml,
               ".txt": _from_text, ".csv": _from_text, ".ini": _from_ini, ".npy": _from_npy}
    if ext not in readers:
        raise InvalidFileError(path, f"unknown intrinsics extension {p.suffix or '(none)'!r}; "
                                     f"expected one of {', '.join(readers)}")
    if not p.is_file():
        raise InvalidFileError(path, "no such intrinsics file")
    return readers[ext](p)


def _from_npy(path) -> Intrinsics:
    try:
        k = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise InvalidFileError(path, f"is not a readable .npy ({exc})") from None
    return _from_k(path, k)
