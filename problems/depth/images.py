"""Depth frames, colour frames and masks: reading them, and back-projecting depth.

Depth files (by extension, case-insensitive):

- ``.png``: 8- or 16-bit single-channel (read with imageio), raw integer values;
- ``.tif`` / ``.tiff``: read with tifffile; one channel (depth) or three (a
  *pointmap*: X, Y, Z per pixel, SCARED's form), any numeric type;
- ``.npy``: a 2-D array (depth) or (H, W, 3) (a pointmap).

**Depth scale** (Open3D's convention): ``depth_scale`` is the number of raw units
per metre, so the depth in metres is ``raw / depth_scale``. Default: 1000 for
integer images (16-bit PNG in millimetres, the common form) and 1 for floating-point
ones (TIFF or NPY depth in metres). Give it for anything else (a float TIFF in mm:
1000; a PNG in tenths of mm: 10000). A pointmap's values are divided by it too.

**Invalid pixels**: a depth of zero, negative, NaN or infinite is no measurement
(a pointmap pixel with a non-finite coordinate, all three zero, or Z <= 0); such
pixels are dropped and counted, as are pixels a tool mask covers.

**Back-projection** (pinhole, no distortion): pixel ``(u, v)`` (column, row; the
top-left pixel's centre at (0, 0)) of depth Z gives::

    X = (u - cx) Z / fx,    Y = (v - cy) Z / fy,    Z = Z

in the camera's optical frame (OpenCV's: x right, y down, z forward, out of the
lens), the same points as Open3D's ``PointCloud.create_from_depth_image`` with the
same intrinsics and depth scale.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from coverage_opt.errors import InvalidFileError
from problems.depth.intrinsics import Intrinsics

__all__ = ["DEPTH_EXTENSIONS", "IMAGE_EXTENSIONS", "read_depth", "read_image_size",
           "read_mask", "back_project", "default_depth_scale", "valid_depth"]

DEPTH_EXTENSIONS = (".png", ".tif", ".tiff", ".npy")
#: Colour frames and masks: any of these (read with imageio).
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


def _check_file(path) -> Path:
    p = Path(path)
    if not p.is_file():
        raise InvalidFileError(path, "no such file" if not p.exists() else "not a regular file")
    if p.stat().st_size == 0:
        raise InvalidFileError(path, "empty file")
    return p


def read_depth(path: str | os.PathLike[str]) -> np.ndarray:
    """The raw values of a depth file: (H, W) depth or (H, W, 3) pointmap.

    Parameters
    ----------
    path : path-like
        A ``.png``, ``.tif``/``.tiff`` or ``.npy`` file (module docstring).

    Returns
    -------
    numpy.ndarray
        As stored (integer or float); (H, W) or (H, W, 3).

    Raises
    ------
    InvalidFileError
        Missing, unreadable, of an unknown extension, or of another shape.
    """
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in DEPTH_EXTENSIONS:
        raise InvalidFileError(path, f"unknown depth extension {p.suffix or '(none)'!r}; "
                                     f"expected one of {', '.join(DEPTH_EXTENSIONS)}")
    _check_file(path)
    try:
        if ext == ".npy":
            a = np.load(p, allow_pickle=False)
        elif ext == ".png":
            import imageio.v3 as iio

            a = iio.imread(p)
        else:
            import tifffile

            a = tifffile.imread(p)
    except MemoryError:
        raise InvalidFileError(path, "too large to load into memory") from None
    except Exception as exc:  # every decoder has its own errors
        raise InvalidFileError(path, f"cannot be read as a depth image "
                                     f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})"
                               ) from None
    a = np.asarray(a)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] == 3 and ext != ".png")) \
            or a.size == 0:
        raise InvalidFileError(path, f"expected a single-channel depth image (H, W) or an "
                                     f"(H, W, 3) pointmap, got shape {a.shape}"
                                     + (" (a colour PNG is no depth image)" if ext == ".png"
                                        else ""))
    if not (np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating)):
        raise InvalidFileError(path, f"depth values of type {a.dtype} are not numbers")
    return a


def default_depth_scale(raw: np.ndarray) -> float:
    """The default depth scale of raw values: 1000 for integers (mm), 1 for floats (m).

    Parameters
    ----------
    raw : numpy.ndarray
        The values as read.

    Returns
    -------
    float
        Raw units per metre.

    Examples
    --------
    >>> default_depth_scale(np.zeros((2, 2), np.uint16)), default_depth_scale(np.zeros(1))
    (1000.0, 1.0)
    """
    return 1000.0 if np.issubdtype(raw.dtype, np.integer) else 1.0


def valid_depth(raw: np.ndarray) -> np.ndarray:
    """Mask of the pixels that hold a measurement (module docstring).

    Parameters
    ----------
    raw : numpy.ndarray
        (H, W) depth or (H, W, 3) pointmap.

    Returns
    -------
    numpy.ndarray of bool
        (H, W).
    """
    a = raw.astype(np.float64, copy=False)
    if a.ndim == 2:
        return np.isfinite(a) & (a > 0)
    return np.all(np.isfinite(a), axis=2) & (a[:, :, 2] > 0)


def back_project(depth_m: np.ndarray, intrinsics: Intrinsics,
                 valid: np.ndarray | None = None, step: int = 1) -> np.ndarray:
    """Points (M, 3) of a depth image in the camera's optical frame, in metres.

    Parameters
    ----------
    depth_m : numpy.ndarray (H, W)
        Depth in metres.
    intrinsics : Intrinsics
        The camera; its ``fx, fy, cx, cy`` in pixels of this image.
    valid : numpy.ndarray of bool (H, W), optional
        The pixels to keep (default: those of finite positive depth).
    step : int
        Keep every ``step``-th pixel of every ``step``-th row (from pixel (0, 0)).

    Returns
    -------
    numpy.ndarray (M, 3)
        ``X, Y, Z`` of the kept pixels in row-major order, float64.

    Examples
    --------
    >>> k = Intrinsics(100.0, 100.0, 1.0, 0.5, 3, 2)
    >>> back_project(np.full((2, 3), 2.0), k)[0].tolist()
    [-0.02, -0.01, 2.0]
    """
    h, w = depth_m.shape
    if valid is None:
        valid = valid_depth(depth_m)
    v, u = np.mgrid[0:h:step, 0:w:step]
    keep = valid[::step, ::step]
    z = depth_m[::step, ::step][keep].astype(np.float64)
    u = u[keep].astype(np.float64)
    v = v[keep].astype(np.float64)
    return np.column_stack([(u - intrinsics.cx) * z / intrinsics.fx,
                            (v - intrinsics.cy) * z / intrinsics.fy, z])


def _read_image(path, what: str) -> np.ndarray:
    import imageio.v3 as iio

    p = Path(path)
    if p.suffix.lower() not in IMAGE_EXTENSIONS:
        raise InvalidFileError(path, f"unknown {what} extension {p.suffix or '(none)'!r}; "
                                     f"expected one of {', '.join(IMAGE_EXTENSIONS)}")
    _check_file(path)
    try:
        return np.asarray(iio.imread(p))
    except Exception as exc:  # every decoder has its own errors
        raise InvalidFileError(path, f"cannot be read as an image ({type(exc).__name__})"
                               ) from None


def read_image_size(path: str | os.PathLike[str]) -> tuple[int, int]:
    """The (height, width) of a colour frame (its colours are not used).

    Parameters
    ----------
    path : path-like
        An image file (:data:`IMAGE_EXTENSIONS`).

    Returns
    -------
    tuple of int
        ``(height, width)``.

    Raises
    ------
    InvalidFileError
        Missing or unreadable.
    """
    a = _read_image(path, "colour image")
    return int(a.shape[0]), int(a.shape[1])


def read_mask(path: str | os.PathLike[str]) -> np.ndarray:
    """A tool mask: True where the pixel is masked out (any non-zero value).

    Parameters
    ----------
    path : path-like
        An image file; colour masks count a pixel masked when any channel is non-zero.

    Returns
    -------
    numpy.ndarray of bool
        (H, W).

    Raises
    ------
    InvalidFileError
        Missing or unreadable.
    """
    a = _read_image(path, "mask")
    return np.asarray(a.any(axis=2) if a.ndim == 3 else a != 0)
