"""Checks shared by the cloud readers: the loaded cloud, array shapes, normal columns."""

from __future__ import annotations

import numpy as np

from coverage_opt.errors import InvalidFileError
from coverage_opt.tolerance import ZERO_LENGTH
from problems.normals import MIN_POINTS

__all__ = ["MAX_COORDINATE", "MIN_POINTS"]

#: Largest coordinate magnitude accepted in a file (in its own units): far beyond any
#: scene, and small enough that distances and squares stay finite.
MAX_COORDINATE = 1e9
_NORMAL_NAMES = (("nx", "ny", "nz"), ("normal_x", "normal_y", "normal_z"))
# What numpy and zipfile raise on a damaged .npy / .npz is an open set (zlib, tokenize,
# struct, ... errors): every failure to read such a file is the file's problem.
_NUMPY_READ_ERRORS = (Exception,)


def _one_line(text) -> str:
    return " ".join(str(text).split())


def _check_cloud(path, points, normals, *, strict=True):
    """Shape, finiteness, size and unit normals of a loaded cloud.

    Returns the points, the normals and what was dropped: None, or (the number of
    points dropped, the file's number of points, whether some were dropped for their
    normal). ``strict``: a point with a NaN or
    infinite coordinate or normal is an error; otherwise such points are dropped, and
    a cloud left with fewer than :data:`MIN_POINTS` is an error.
    """
    points = np.asarray(points, dtype=float)
    n = points.shape[0]
    if n < MIN_POINTS:
        raise InvalidFileError(path, f"the cloud has {n} point{'s' if n != 1 else ''}; "
                                     f"at least {MIN_POINTS} are needed")
    if normals is not None:
        normals = np.asarray(normals, dtype=float)
    bad = ~np.all(np.isfinite(points), axis=1)
    bad_normal = (np.zeros(n, dtype=bool) if normals is None
                  else ~np.all(np.isfinite(normals), axis=1))
    dropped = None
    index = None  # the file's index of each point kept, when some were dropped
    if strict and bad.any():
        raise InvalidFileError(path, f"point {int(np.argmax(bad))} has a NaN or infinite "
                                     f"coordinate ({int(bad.sum())} such points)")
    if strict and bad_normal.any():
        raise InvalidFileError(path, f"the normal of point {int(np.argmax(bad_normal))} has a "
                                     f"NaN or infinite component ({int(bad_normal.sum())} "
                                     "such normals)")
    if bad.any() or bad_normal.any():
        drop = bad | bad_normal
        kept = n - int(drop.sum())
        dropped = (n - kept, n, bool(bad_normal.any()))
        what = _non_finite_what(dropped[2])
        if kept == 0:
            raise InvalidFileError(path, f"no finite point: all {n} points have NaN or "
                                         f"infinite {what}")
        if kept < MIN_POINTS:
            raise InvalidFileError(path, f"only {kept} of the {n} points are left after "
                                         f"dropping those with NaN or infinite {what}; at "
                                         f"least {MIN_POINTS} are needed")
        index = np.flatnonzero(~drop)
        points = points[index]
        normals = None if normals is None else normals[index]
    big = np.any(np.abs(points) > MAX_COORDINATE, axis=1)
    if big.any():
        i = int(np.argmax(big))
        j = i if index is None else int(index[i])
        raise InvalidFileError(path, f"point {j} has a coordinate of magnitude "
                                     f"{float(np.max(np.abs(points[i]))):.3g}, above the "
                                     f"limit {MAX_COORDINATE:.0e} ({int(big.sum())} such points)")
    if normals is None:
        return np.ascontiguousarray(points), None, dropped
    length = np.linalg.norm(normals, axis=1)
    zero = length < ZERO_LENGTH
    if zero.any():
        i = int(np.argmax(zero))
        i = i if index is None else int(index[i])
        raise InvalidFileError(path, f"the normal of point {i} has zero "
                                     f"length ({int(zero.sum())} such normals)")
    return np.ascontiguousarray(points), normals / length[:, None], dropped


def _non_finite_what(normals: bool) -> str:
    """What a dropped point had non-finite: ``coordinates`` (``or normals``)."""
    return "coordinates or normals" if normals else "coordinates"


def _check_array_shape(path, arr, what, allowed):
    if arr.dtype.kind not in "iuf":
        raise InvalidFileError(path, f"{what} must hold real numbers, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] not in allowed:
        cols = " or ".join(f"(N, {c})" for c in allowed)
        raise InvalidFileError(path, f"{what} must have shape {cols}, got {arr.shape}")


def _normal_columns(path, names, where):
    """Indices of the normal columns among ``names`` (None when there are none)."""
    for nn in _NORMAL_NAMES:
        have = [n in names for n in nn]
        if all(have):
            return [names.index(n) for n in nn]
        if any(have):
            missing = ", ".join(n for n, h in zip(nn, have, strict=True) if not h)
            raise InvalidFileError(path, f"{where} has only some normal components "
                                         f"(missing {missing})")
    return None
