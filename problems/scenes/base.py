"""The scene: point clouds over time, the tool, and the breathing wall.

:class:`Scene` holds a sequence of frames (points and unit normals, the tool's tip,
velocity and rotation, the wall's breathing offset) and checks them; scene files
(``.npz``) are read and written by :func:`save_scene` and :func:`load_scene` over the
project's file layer (:mod:`coverage_opt.io.scenes`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from coverage_opt.errors import InvalidFileError, InvalidParameterError
from coverage_opt.geometry import Wall
from coverage_opt.io.scenes import SCENE_ARRAYS as _KEYS
from coverage_opt.io.scenes import SCENE_SCHEMA, read_scene_npz, write_scene_npz
from coverage_opt.tolerance import UNIT_NORM_TOL
from coverage_opt.validation import check_int

__all__ = ["Scene", "load_scene", "save_scene", "SCENE_SCHEMA", "DEFAULT_FRAMES",
           "DEFAULT_POINTS"]

#: Frames of a built-in scene unless asked otherwise.
DEFAULT_FRAMES = 562
#: Points per frame of a built-in scene unless asked otherwise.
DEFAULT_POINTS = 3200


@dataclass(frozen=True, eq=False)
class Scene:
    """A sequence of frames and the wall.

    Attributes
    ----------
    points, normals : ndarray (F, N_P, 3)
        Point clouds and unit outward normals.
    tool_tip, tool_velocity : ndarray (F, 3)
        Tool tip position (mm) and velocity (mm per frame).
    tool_rotation : ndarray (F, 2)
        Tool rotation about X and Y (rad).
    wall_offset : ndarray (F,)
        Breathing offset ``b(t)`` of the wall at each frame (mm).
    wall : Wall
    name : str
    metadata : dict

    Examples
    --------
    A scene of your own: two frames of three points on a flat floor, the tool above
    the middle one.

    >>> import numpy as np
    >>> pts = np.array([[[-50.0, 0, 0], [0, 0, 0], [50, 0, 0]]] * 2)
    >>> up = np.tile([0.0, 0, 1], (2, 3, 1))
    >>> tip = np.array([[0.0, 0, 20]] * 2)
    >>> scene = Scene(pts, up, tip, np.zeros((2, 3)), np.zeros((2, 2)), np.zeros(2))
    >>> scene.n_frames, scene.n_points, scene.d_m
    (2, 3, 100.0)
    """

    points: np.ndarray
    normals: np.ndarray
    tool_tip: np.ndarray
    tool_velocity: np.ndarray
    tool_rotation: np.ndarray
    wall_offset: np.ndarray
    wall: Wall = Wall()
    name: str = "custom"
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        arrays = {k: np.asarray(getattr(self, k), dtype=float) for k in _KEYS}
        p = arrays["points"]
        if p.ndim != 3 or p.shape[2] != 3 or p.shape[0] < 1 or p.shape[1] < 1:
            raise InvalidParameterError(f"points must have shape (F, N_P, 3), got {p.shape}")
        f = p.shape[0]
        expect = {"normals": p.shape, "tool_tip": (f, 3), "tool_velocity": (f, 3),
                  "tool_rotation": (f, 2), "wall_offset": (f,)}
        for k, shape in expect.items():
            if arrays[k].shape != shape:
                raise InvalidParameterError(f"{k} must have shape {shape}, got {arrays[k].shape}")
        for k, arr in arrays.items():
            if not np.all(np.isfinite(arr)):
                raise InvalidParameterError(f"{k} contains NaN or infinite values")
            arr.setflags(write=False)
            object.__setattr__(self, k, arr)
        norms = np.linalg.norm(arrays["normals"], axis=2)
        if np.any(np.abs(norms - 1.0) > UNIT_NORM_TOL):
            raise InvalidParameterError("normals must be unit vectors")

    @property
    def n_frames(self) -> int:
        """Number of frames F."""
        return int(self.points.shape[0])

    @property
    def n_points(self) -> int:
        """Number of points per frame N_P."""
        return int(self.points.shape[1])

    @property
    def source_units(self) -> str:
        """The unit of the recording the scene was read from: ``"mm"`` or ``"m"``.

        The arrays are in millimetres whatever it is; the goal and run files carry it,
        and pose exports default to it. A built-in or hand-made scene is ``"mm"``; a
        recorded one says so in ``metadata["units"]``.
        """
        unit = (self.metadata or {}).get("units", "mm")
        return unit if unit in ("mm", "m") else "mm"

    @property
    def source_to_world(self) -> np.ndarray | None:
        """The recording's own coordinates (mm) to the scene's world, a 4 x 4 rigid
        transform, or None when they are the same (``metadata["source_to_world"]``).

        A depth recording is placed under the planner's cameras by such a transform
        (:mod:`problems.depth.scene`); goal and run files carry it, so that pose
        exports can give the poses in the recording's own coordinates.
        """
        m = (self.metadata or {}).get("source_to_world")
        if m is None or (isinstance(m, list) and not m):
            return None
        a = np.asarray(m, dtype=float)
        return a if a.shape == (4, 4) and np.all(np.isfinite(a)) else None

    @cached_property
    def d_m(self) -> float:
        """Diagonal of the axis-aligned bounding box over all frames (mm)."""
        lo = self.points.min(axis=(0, 1))
        hi = self.points.max(axis=(0, 1))
        return float(np.linalg.norm(hi - lo))

    def frame(self, t: int) -> dict[str, np.ndarray]:
        """Arrays of frame ``t``: points, normals, tool_tip, tool_velocity, tool_rotation,
        wall_offset.

        Parameters
        ----------
        t : int
            The frame index, in ``[0, n_frames)``.

        Returns
        -------
        dict
            The frame's slice of each array, by name (read-only views).
        """
        t = self.check_frame(t)
        return {k: getattr(self, k)[t] for k in _KEYS}

    def check_frame(self, t: int) -> int:
        """``t`` as an ``int`` if it is a frame of this scene, else a clear error.

        Parameters
        ----------
        t : int
            The frame index given (Python or numpy integer).

        Returns
        -------
        int
            The frame index.

        Raises
        ------
        InvalidParameterError
            When ``t`` is not an integer or not in ``[0, n_frames)``.
        """
        check_int(t, "frame")
        if not 0 <= int(t) < self.n_frames:
            raise InvalidParameterError(
                f"frame {t} is out of range: the scene has frames 0 to {self.n_frames - 1}"
            )
        return int(t)


def save_scene(scene: Scene, path: str | os.PathLike[str]) -> None:
    """Write a scene ``.npz`` (its arrays and a JSON header), atomically.

    Parameters
    ----------
    scene : Scene
        The scene to write: its arrays, name, metadata and wall.
    path : str or path-like
        The file written.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from problems.scenes import make_scene
    >>> scene = make_scene(frames=2, points=50)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     save_scene(scene, Path(tmp) / "scene.npz")
    ...     back = load_scene(Path(tmp) / "scene.npz")
    >>> back.name, bool((back.points == scene.points).all())
    ('deforming-abdomen-v0', True)
    """
    header = {"schema": SCENE_SCHEMA, "name": scene.name, "metadata": scene.metadata,
              "wall": {"radius": scene.wall.radius, "center_z": scene.wall.center_z,
                       "amplitude": scene.wall.amplitude, "period": scene.wall.period,
                       "bound": scene.wall.bound}}
    write_scene_npz(path, {k: getattr(scene, k) for k in _KEYS}, header)


def load_scene(path: str | os.PathLike[str]) -> Scene:
    """Read a scene ``.npz``; a clear :class:`InvalidFileError` on anything wrong.

    Parameters
    ----------
    path : str or path-like
        The scene file (as :func:`save_scene` writes it).

    Returns
    -------
    Scene
        The scene, its arrays checked as the constructor checks them.

    Raises
    ------
    InvalidFileError
        When the file is missing, not a scene archive, or its content is invalid.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from problems.scenes import make_scene
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = Path(tmp) / "scene.npz"
    ...     save_scene(make_scene(frames=3, points=40, seed=2), path)
    ...     scene = load_scene(path)
    ...     _ = path.write_bytes(b"not a zip")
    ...     try:
    ...         load_scene(path)
    ...     except InvalidFileError as exc:
    ...         print("refused:", "not an .npz archive" in str(exc))
    refused: True
    >>> scene.points.shape, scene.metadata["seed"]
    ((3, 40, 3), 2)
    """
    arrays, wall, name, meta = read_scene_npz(path)
    try:
        return Scene(**arrays, wall=wall, name=name, metadata=meta)
    except (TypeError, ValueError) as exc:
        raise InvalidFileError(path, str(exc)) from None
