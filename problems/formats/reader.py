"""Reading a cloud file: the reader of its extension, then the checks and the unit."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from coverage_opt.errors import InvalidFileError
from coverage_opt.files import read_limit, size_text
from coverage_opt.geometry import CameraModel
from coverage_opt.validation import check_choice
from problems.formats.arrays import _load_npy, _load_npz
from problems.formats.checks import MIN_POINTS, _check_cloud, _non_finite_what
from problems.formats.mesh import _load_mesh
from problems.formats.pcd import _load_pcd
from problems.formats.ply import _load_ply
from problems.formats.text import (
    _load_csv,
    _load_obj,
    _load_pts,
    _load_xyz,
    _load_xyzn,
    _load_xyzrgb,
)

__all__ = ["load_cloud", "read_cloud", "resolve_units", "CLOUD_EXTENSIONS", "UNITS", "MIN_POINTS",
           "DroppedPoints"]

CLOUD_EXTENSIONS = (".npz", ".npy", ".ply", ".pcd", ".csv", ".txt", ".xyz", ".xyzn", ".xyzrgb",
                    ".pts", ".obj", ".stl", ".off")
#: Unit names and their factor to millimetres.
UNITS = {"mm": 1.0, "m": 1000.0}

_LOADERS = {".npz": _load_npz, ".npy": _load_npy, ".ply": _load_ply, ".pcd": _load_pcd,
            ".csv": _load_csv, ".txt": _load_csv, ".xyz": _load_xyz, ".xyzn": _load_xyzn,
            ".xyzrgb": _load_xyzrgb, ".pts": _load_pts, ".obj": _load_obj,
            ".stl": _load_mesh, ".off": _load_mesh}


class DroppedPoints(NamedTuple):
    """What a reader dropped from a cloud file: the points with NaN or infinite values.

    Its string is the one-line message the command line prints on stderr, ``FILE:
    dropped N of M points with NaN or infinite coordinates`` (``coordinates or
    normals`` when some point was dropped for its normal), so ``report=print`` prints
    it as it is.

    Parameters
    ----------
    file : str
        The file.
    dropped : int
        The number of points dropped (N).
    total : int
        The number of points in the file (M).
    normals : bool
        Whether some point was dropped for a NaN or infinite normal.
    """

    file: str
    dropped: int
    total: int
    normals: bool = False

    def __str__(self) -> str:
        """The one-line message (class docstring).

        Returns
        -------
        str
        """
        return (f"{self.file}: dropped {self.dropped} of {self.total} points with NaN or "
                f"infinite {_non_finite_what(self.normals)}")


def _check_read_limit(path, size: int, ext: str) -> None:
    """Refuse a cloud file above the read limit (``COVERAGE_OPT_MAX_READ_MB``), before
    reading it; an ``.npz`` by its uncompressed size."""
    limit = read_limit()
    if ext == ".npz":
        import zipfile

        try:
            with zipfile.ZipFile(path) as zf:
                size = max(size, sum(i.file_size for i in zf.infolist()))
        except (OSError, zipfile.BadZipFile, ValueError, EOFError):
            pass  # the reader says what is wrong with it
    if size > limit:
        raise InvalidFileError(path, f"is {size_text(size)}"
                                     f"{' uncompressed' if ext == '.npz' else ''}, larger "
                                     f"than the read limit of {size_text(limit)} (set "
                                     "COVERAGE_OPT_MAX_READ_MB to raise it)")


def read_cloud(path: str | os.PathLike[str], *, strict: bool = False,
               report: Callable[[DroppedPoints], object] | None = None,
               ) -> tuple[np.ndarray, np.ndarray | None]:
    """Read a point-cloud file in its own units (see :func:`load_cloud`).

    Parameters
    ----------
    path : str or path-like
        The file; its extension (case-insensitive) picks the reader.
    strict : bool
        As in :func:`load_cloud`.
    report : callable, optional
        As in :func:`load_cloud`.

    Returns
    -------
    points : ndarray (N, 3)
        Coordinates as stored in the file, float64, checked.
    normals : ndarray (N, 3) or None
        The file's normals scaled to unit length, or None when it has none.

    Raises
    ------
    InvalidFileError
        As :func:`load_cloud`.
    """
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in _LOADERS:
        raise InvalidFileError(path, f"unknown point-cloud extension {p.suffix or '(none)'!r}; "
                                     f"expected one of {', '.join(CLOUD_EXTENSIONS)}")
    if not p.exists():
        if p.is_symlink():
            raise InvalidFileError(path, "is a symbolic link that leads nowhere (a loop of "
                                         "links, or its target is missing)")
        raise InvalidFileError(path, "no such file")
    if not p.is_file():
        raise InvalidFileError(path, "not a regular file")
    size = p.stat().st_size
    if size == 0:
        raise InvalidFileError(path, "empty file")
    _check_read_limit(path, size, ext)
    try:
        points, normals = _LOADERS[ext](p)
    except PermissionError:
        raise InvalidFileError(path, "permission denied") from None
    except OSError as exc:  # a link loop made meanwhile, an I/O error
        raise InvalidFileError(path, f"cannot be read ({exc.strerror or exc})") from None
    except MemoryError:
        raise InvalidFileError(path, "too large to load into memory") from None
    points, normals, dropped = _check_cloud(path, points, normals, strict=strict)
    if dropped is not None and report is not None:
        report(DroppedPoints(str(path), *dropped))
    return points, normals


def load_cloud(path: str | os.PathLike[str], *, units: str | None = "mm",
               camera: CameraModel | None = None, strict: bool = False,
               report: Callable[[DroppedPoints], object] | None = None,
               ) -> tuple[np.ndarray, np.ndarray | None]:
    """Read a point-cloud file (any of :data:`CLOUD_EXTENSIONS`), in millimetres.

    The parameters ``path``, ``units`` and ``camera`` mean the same here, in
    :func:`~problems.clouds.cloud_scene` (one cloud as a scene) and in
    :func:`~problems.sequences.scene_from_clouds` (one cloud per frame, whose first
    parameter ``clouds`` is a folder, a glob pattern or a list of such paths).

    Parameters
    ----------
    path : str or path-like
        The file; its extension (case-insensitive) picks the format (module docstring).
    units : {"mm", "m", "auto", None}
        The file's unit; coordinates are converted to millimetres (see
        :func:`resolve_units`). ``"mm"`` or ``"m"``: as given, without a check;
        ``"auto"``: mm or m, whichever fits the camera model; None: mm, but a cloud
        whose extent does not fit the camera model is refused with a message naming
        the likely unit. This reader's default is ``"mm"`` (the numbers as stored);
        :func:`~problems.clouds.cloud_scene` and
        :func:`~problems.sequences.scene_from_clouds` default to None (checked).
    camera : CameraModel, optional
        The camera model of the ``"auto"`` and None checks (default ``CameraModel()``).
    strict : bool
        False (the default): points with a NaN or infinite coordinate or normal (the
        holes of an organised PCL cloud, the invalid pixels of a depth image projected
        with ``project_valid_depth_only=False``) are dropped; a file left with fewer
        than :data:`MIN_POINTS` points is an error. True: such a point is an error.
    report : callable, optional
        Called once, as ``report(dropped)`` with a :class:`DroppedPoints` (whose string
        is the one-line message), when points were dropped; not called otherwise.
        None: the drop is silent.

    Returns
    -------
    points : ndarray (N, 3)
        Coordinates (mm), float64, N >= :data:`MIN_POINTS`: the file's finite points,
        in file order.
    normals : ndarray (N, 3) or None
        The file's normals scaled to unit length, or None when it has none.

    Raises
    ------
    InvalidFileError
        Missing or empty file, unknown extension, malformed or truncated content, counts
        that disagree with the body, numbers that do not parse, wrong shapes or column
        counts, NaN or infinite values, zero-length normals, fewer than 3 points; with
        ``units`` None or ``"auto"``, an extent that does not fit the unit.
    InvalidParameterError
        ``units`` is none of the above.

    Examples
    --------
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> f = os.path.join(d, "cloud.xyz")
    >>> _ = open(f, "w").write("0 0 0\\n0.1 0 0\\n0 0.1 0\\n")
    >>> points, normals = load_cloud(f, units="m")
    >>> points[1].tolist(), normals is None
    ([100.0, 0.0, 0.0], True)
    >>> load_cloud(f, units="auto")[0][1].tolist()
    [100.0, 0.0, 0.0]

    A point with a NaN coordinate is dropped and reported, or refused with ``strict``:

    >>> _ = open(f, "a").write("nan 0 0\\n")
    >>> len(load_cloud(f, report=print)[0])  # doctest: +ELLIPSIS
    /...cloud.xyz: dropped 1 of 4 points with NaN or infinite coordinates
    3
    >>> load_cloud(f, strict=True)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    coverage_opt.errors.InvalidFileError: /...cloud.xyz: point 3 has a NaN or infinite coordinate (1 such points)
    """
    check_choice(units, "units", (None, "mm", "m", "auto"))
    points, normals = read_cloud(path, strict=strict, report=report)
    _, factor = resolve_units(path, points, units, camera)
    return (points * factor if factor != 1.0 else points), normals


def resolve_units(path: str | os.PathLike[str], points: ArrayLike, units: str | None = None,
                  camera: CameraModel | None = None) -> tuple[str, float]:
    """The unit of a cloud and its factor to mm, checked against the camera model.

    A cloud in mm should be at least as large as the camera's near plane and at most
    ten times its far plane (bounding-box diagonal in [near, 10 far]; 10 mm to 6 m
    for the default camera).

    Parameters
    ----------
    path : path-like
        Named in the error.
    points : ndarray (N, 3)
        The coordinates as stored in the file.
    units : {None, "mm", "m", "auto"}
        None (the default: the file is taken to be in mm, and a cloud whose extent
        does not fit mm is refused with a message naming the likely unit); ``"mm"`` or
        ``"m"`` given on purpose (no check: the user insists); ``"auto"`` (mm or m,
        whichever fits; refused when neither does).
    camera : CameraModel, optional
        Default ``CameraModel()``.

    Returns
    -------
    (unit, factor)

    Examples
    --------
    >>> pts = np.array([[0, 0, 0], [0.3, 0.3, 0.1], [0.1, 0, 0]])
    >>> resolve_units("c.ply", pts, "auto")
    ('m', 1000.0)
    >>> resolve_units("c.ply", pts)
    Traceback (most recent call last):
    ...
    coverage_opt.errors.InvalidFileError: c.ply: the cloud's extent is 0.436 mm, smaller than the camera's near plane (10 mm): the file is probably in metres; pass units='m' (or units='mm' to insist on millimetres)
    """
    cam = CameraModel() if camera is None else camera
    check_choice(units, "units", (None, "mm", "m", "auto"))
    if units is not None and units in UNITS:
        return units, UNITS[units]
    pts = np.asarray(points, dtype=float)
    diag = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    lo, hi = cam.near, 10.0 * cam.far

    def fits(factor: float) -> bool:
        """Whether the cloud's extent times ``factor`` is a scene's size in mm.

        Parameters
        ----------
        factor : float
            A unit's factor to mm.

        Returns
        -------
        bool
        """
        return lo <= diag * factor <= hi

    if units == "auto":
        for name, factor in UNITS.items():
            if fits(factor):
                return name, factor
        raise InvalidFileError(path, f"units='auto': the cloud's extent ({diag:.3g} in the "
                                     f"file's units) fits neither mm nor m for the camera "
                                     f"model (a scene spans {lo:g} mm to {hi:g} mm)")
    if fits(1.0):
        return "mm", 1.0
    if diag * 1.0 < lo:
        likely = "metres; pass units='m'" if fits(1000.0) else \
            "another unit (convert it to mm or m)"
        raise InvalidFileError(path, f"the cloud's extent is {diag:.3g} mm, smaller than the "
                                     f"camera's near plane ({cam.near:g} mm): the file is "
                                     f"probably in {likely} (or units='mm' to insist on "
                                     "millimetres)")
    likely = "micrometres" if lo <= diag / 1000.0 <= hi else "another unit"
    raise InvalidFileError(path, f"the cloud's extent is {diag:.3g} mm, more than ten times "
                                 f"the camera's far plane ({cam.far:g} mm): the file is "
                                 f"probably in {likely}; convert it to mm or m (or pass "
                                 "units='mm' to insist)")
