"""A user's own point cloud as a one-frame scene.

The readers live in :mod:`problems.formats` and the normal estimate in
:mod:`problems.normals`. Scenes from recorded sequences (one cloud per frame) are
built by :mod:`problems.sequences`.
"""

from __future__ import annotations

import os
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from coverage_opt.errors import InvalidParameterError
from coverage_opt.geometry import CameraModel, Wall
from coverage_opt.validation import check_choice
from problems.formats import UNITS, DroppedPoints, read_cloud, resolve_units
from problems.normals import estimate_normals
from problems.scenes import Scene

__all__ = ["cloud_scene", "check_tip_near_cloud", "EXPLICIT_TIP_RANGE"]


def cloud_scene(path: str | os.PathLike[str], tool_tip: ArrayLike, *, wall: Wall | None = None,
                k: int = 16, units: str | None = None, tool_tip_units: str | None = None,
                camera: CameraModel | None = None, strict: bool = False,
                report: Callable[[DroppedPoints], object] | None = None) -> Scene:
    """A one-frame :class:`~problems.scenes.Scene` from a point-cloud file.

    Parameters
    ----------
    path : str or path-like
        A cloud file (see :func:`problems.formats.load_cloud`).
    tool_tip : array_like (3,)
        Tool tip position, in ``tool_tip_units``.
    wall : Wall, optional
        The wall (default ``Wall()``); the single frame has breathing offset 0.
    k : int
        Neighbourhood size of :func:`estimate_normals` when the file has no normals.
    units : {"mm", "m", "auto", None}
        The cloud's unit (as in :func:`problems.formats.load_cloud`, see
        :func:`problems.formats.resolve_units`): ``"mm"`` or ``"m"`` as given,
        ``"auto"`` whichever fits the camera model, None (the default): mm, but a
        cloud whose extent does not fit the camera model is refused.
    tool_tip_units : {None, "mm", "m"}
        The unit of ``tool_tip``. None (the default): the cloud's unit, as resolved
        from ``units`` (a cloud read in metres takes a tip in metres); then a tip that
        lands farther from the cloud's bounding box than the box's diagonal (at least
        the camera's near plane) is refused with an
        :class:`~coverage_opt.errors.InvalidParameterError` asking for
        ``tool_tip_units`` (a tip of 85 mm given with a cloud in metres would
        otherwise become 85 m). ``"mm"`` or ``"m"``: the tip's own unit, as given,
        without the check.
    camera : CameraModel, optional
        The camera model of the unit check.
    strict : bool
        Refuse a point with a NaN or infinite value instead of dropping it (see
        :func:`problems.formats.load_cloud`).
    report : callable, optional
        Called with a :class:`~problems.formats.DroppedPoints` when points were
        dropped.

    Returns
    -------
    Scene
        F = 1, the cloud (mm) and its unit normals (given or estimated), the tool tip,
        zero tool velocity and rotation, wall offset 0, name ``"custom"``, metadata
        ``{"source": str(path), "units": unit, "dropped": n}`` (``n`` the points
        dropped for NaN or infinite values).

    Examples
    --------
    >>> import tempfile, os
    >>> f = os.path.join(tempfile.mkdtemp(), "cloud.npy")
    >>> g = np.mgrid[-50:51:10, -50:51:10].reshape(2, -1).T
    >>> np.save(f, np.column_stack([g, np.full(len(g), 20.0)]))
    >>> s = cloud_scene(f, [0, 0, 30])
    >>> s.n_frames, s.n_points, s.name
    (1, 121, 'custom')

    A cloud in metres with the tool tip in millimetres:

    >>> np.save(f, np.column_stack([g, np.full(len(g), 20.0)]) / 1000)
    >>> s = cloud_scene(f, [0, 0, 30], units="m", tool_tip_units="mm")
    >>> s.tool_tip[0].tolist(), s.metadata["units"]
    ([0.0, 0.0, 30.0], 'm')
    """
    try:
        tip = np.asarray(tool_tip, dtype=float)
    except (TypeError, ValueError):
        tip = np.empty(0)
    if tip.shape != (3,) or not np.all(np.isfinite(tip)):
        raise InvalidParameterError(f"tool_tip must be 3 finite numbers, got {tool_tip!r}")
    check_choice(tool_tip_units, "tool_tip_units", (None, *UNITS))
    drops: list[DroppedPoints] = []
    points, normals = read_cloud(path, strict=strict, report=drops.append)
    if drops and report is not None:
        report(drops[0])
    unit, factor = resolve_units(path, points, units, camera)
    points = points * factor
    if tool_tip_units is None:
        tip = tip * factor
        check_tip_near_cloud(tip, points, unit, what="the tool tip", param="tool_tip_units",
                             camera=camera)
    else:
        tip = tip * UNITS[tool_tip_units]
        check_tip_near_cloud(tip, points, unit, what="the tool tip", param="tool_tip_units",
                             camera=camera, tip_unit=tool_tip_units)
    if normals is None:
        normals = estimate_normals(points, k=k)
    return Scene(points[None], normals[None], tip[None], np.zeros((1, 3)), np.zeros((1, 2)),
                 np.zeros(1), Wall() if wall is None else wall, name="custom",
                 metadata={"source": str(path), "units": unit,
                           "dropped": drops[0].dropped if drops else 0})


#: How many bounding-box diagonals away from its cloud a tool tip given in its own,
#: explicit unit may lie.
EXPLICIT_TIP_RANGE = 10.0


def check_tip_near_cloud(tip: ArrayLike, points: ArrayLike, unit: str, *, what: str,
                         param: str, camera: CameraModel | None = None,
                         tip_unit: str | None = None) -> None:
    """Refuse a tool tip that a unit mismatch has put far away from its cloud.

    A tip read in the cloud's unit (``tip_unit`` None) may lie at most the diagonal
    of the cloud's bounding box (and at least the camera's near plane) away from that
    box; farther, the tip and the cloud are most likely in different units. A tip
    given in its own unit (``tip_unit``) may lie up to :data:`EXPLICIT_TIP_RANGE`
    times that far: beyond, one of the two units is wrong, and the message names both.

    Parameters
    ----------
    tip : array_like (3,)
        The tool tip (mm), converted with the cloud's unit.
    points : array_like (N, 3)
        The cloud (mm).
    unit : str
        The cloud's unit, named in the message.
    what : str
        How the message names the tip (``"the tool tip"``, ``"frame 3 of the tool
        track"``).
    param : str
        The parameter that gives the tip's own unit (``"tool_tip_units"``).
    camera : CameraModel, optional
        Its near plane is the smallest distance refused (default ``CameraModel()``).
    tip_unit : {None, "mm", "m"}
        The unit the tip was given in, when the user named it.

    Raises
    ------
    InvalidParameterError
        When the tip is too far from the cloud.

    Examples
    --------
    >>> pts = np.array([[0, 0, 0], [100, 0, 0], [0, 100, 50.0]])
    >>> check_tip_near_cloud([50, 50, 80], pts, "mm", what="the tool tip",
    ...                      param="tool_tip_units")
    >>> check_tip_near_cloud([0, 0, 85000], pts, "m", what="the tool tip",
    ...                      param="tool_tip_units")
    Traceback (most recent call last):
    ...
    coverage_opt.errors.InvalidParameterError: the tool tip lands at (0, 0, 85000) mm with the cloud's unit (m), 8.5e+04 mm from the cloud's bounding box, more than its diagonal (150 mm): the tip seems to be in another unit than the cloud; pass tool_tip_units='mm' or tool_tip_units='m'
    """
    cam = CameraModel() if camera is None else camera
    p = np.asarray(points, dtype=float)
    t = np.asarray(tip, dtype=float)
    lo, hi = p.min(axis=0), p.max(axis=0)
    diag = float(np.linalg.norm(hi - lo))
    dist = float(np.linalg.norm(np.maximum(np.maximum(lo - t, t - hi), 0.0)))
    at = ", ".join(f"{v:.6g}" for v in t)
    if tip_unit is not None:
        reach = EXPLICIT_TIP_RANGE * max(diag, cam.near)
        if dist > reach:
            raise InvalidParameterError(
                f"{what} ({tip_unit}) lands at ({at}) mm, {dist:.3g} mm from the cloud "
                f"({unit}), more than {EXPLICIT_TIP_RANGE:g} times the cloud's extent "
                f"({diag:.3g} mm): the tip's unit ({tip_unit}) or the cloud's ({unit}) is "
                "wrong")
        return
    if dist > max(diag, cam.near):
        raise InvalidParameterError(
            f"{what} lands at ({at}) mm with the cloud's unit ({unit}), {dist:.3g} mm from "
            f"the cloud's bounding box, more than its diagonal ({diag:.3g} mm): the tip "
            f"seems to be in another unit than the cloud; pass {param}='mm' or "
            f"{param}='m'")
