"""Scenes: point clouds over time, the tool, and the breathing wall.

The built-in synthetic scene ``deforming-abdomen-v0`` (the default scene of the
conventions) is a tissue
height field over x, y in [-150, 150] with organ-like bumps that breathe and dent
under the tool, sampled at fixed parameter locations (so point j is the same piece
of tissue in every frame), with analytic normals. It is fully determined by its
seed: the same seed gives the same bytes.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from coverage_opt.errors import InvalidFileError, InvalidParameterError, UnknownNameError
from coverage_opt.files import atomic_write
from coverage_opt.geometry import Wall
from coverage_opt.tolerance import UNIT_NORM_TOL, ZERO_LENGTH

__all__ = ["Scene", "make_scene", "SCENES", "load_scene", "save_scene", "DEFAULT_SCENE",
           "DEFAULT_FRAMES", "DEFAULT_POINTS"]

DEFAULT_SCENE = "deforming-abdomen-v0"
#: Frames of a built-in scene unless asked otherwise.
DEFAULT_FRAMES = 562
#: Points per frame of a built-in scene unless asked otherwise.
DEFAULT_POINTS = 3200
#: Frames of one period of the tool's path in ``deforming-abdomen-v0``.
_TOOL_PERIOD = 562.0
SCENE_SCHEMA = "coverage-opt/scene@1"
_KEYS = ("points", "normals", "tool_tip", "tool_velocity", "tool_rotation", "wall_offset")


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
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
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
        return self.points.shape[0]

    @property
    def n_points(self) -> int:
        return self.points.shape[1]

    @cached_property
    def d_m(self) -> float:
        """Diagonal of the axis-aligned bounding box over all frames (mm)."""
        lo = self.points.min(axis=(0, 1))
        hi = self.points.max(axis=(0, 1))
        return float(np.linalg.norm(hi - lo))

    def frame(self, t: int) -> dict:
        """Arrays of frame ``t``: points, normals, tool_tip, tool_velocity, tool_rotation,
        wall_offset."""
        t = self.check_frame(t)
        return {k: getattr(self, k)[t] for k in _KEYS}

    def check_frame(self, t) -> int:
        if isinstance(t, bool) or not isinstance(t, (int, np.integer)):
            raise InvalidParameterError(f"frame must be an integer, got {t!r}")
        if not 0 <= int(t) < self.n_frames:
            raise InvalidParameterError(
                f"frame {t} is out of range: the scene has frames 0 to {self.n_frames - 1}"
            )
        return int(t)


def _height(xy, bumps, t, tool_xy, dent_depth):
    """Tissue height and its gradient at parameter points ``xy`` (N, 2)."""
    x, y = xy[:, 0], xy[:, 1]
    # A shallow bowl plus Gaussian organs whose amplitude breathes.
    h = 18.0 + 0.0004 * (x * x + y * y)
    gx = 0.0008 * x
    gy = 0.0008 * y
    breath = np.sin(2 * np.pi * t / 132.0)
    for cx, cy, amp, sig, ph in bumps:
        a = amp * (1.0 + 0.06 * np.sin(2 * np.pi * t / 132.0 + ph)) * (1.0 + 0.02 * breath)
        dx, dy = x - cx, y - cy
        g = a * np.exp(-(dx * dx + dy * dy) / (2 * sig * sig))
        h = h + g
        gx = gx - g * dx / (sig * sig)
        gy = gy - g * dy / (sig * sig)
    # The tool presses a dent into the tissue around its tip.
    dx, dy = x - tool_xy[0], y - tool_xy[1]
    s = 14.0
    g = dent_depth * np.exp(-(dx * dx + dy * dy) / (2 * s * s))
    h = h - g
    gx = gx + g * dx / (s * s)
    gy = gy + g * dy / (s * s)
    return h, gx, gy


def make_scene(name: str = DEFAULT_SCENE, *, seed: int = 0, frames: int | None = None,
               points: int | None = None) -> Scene:
    """Build a registered synthetic scene.

    Parameters
    ----------
    name : str
        Scene id; ``"deforming-abdomen-v0"`` (562 frames, 3200 points by default).
    seed : int
        Fully determines the scene.
    frames, points : int, optional
        Override the number of frames or points per frame.

    Examples
    --------
    >>> s = make_scene(frames=3, points=100, seed=0)
    >>> s.points.shape
    (3, 100, 3)
    >>> bool(400 < s.d_m < 460)
    True
    """
    if name not in SCENES:
        raise UnknownNameError(f"unknown scene {name!r}; known scenes: {', '.join(SCENES)}")
    return SCENES[name](seed=seed, frames=frames, points=points)


def _deforming_abdomen_v0(*, seed=0, frames=None, points=None) -> Scene:
    n_f = DEFAULT_FRAMES if frames is None else int(frames)
    n_p = DEFAULT_POINTS if points is None else int(points)
    if n_f < 1 or n_p < 1:
        raise InvalidParameterError(f"frames and points must be >= 1, got {n_f}, {n_p}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidParameterError(f"seed must be a non-negative integer, got {seed!r}")
    rng = np.random.default_rng(int(seed))
    # organs: (cx, cy, amplitude, sigma, phase); the first one reaches near z = 140
    n_b = 7
    bumps = np.column_stack([
        rng.uniform(-110, 110, n_b), rng.uniform(-110, 110, n_b),
        np.concatenate([[95.0], rng.uniform(25, 70, n_b - 1)]),
        rng.uniform(25, 55, n_b), rng.uniform(0, 2 * np.pi, n_b),
    ])
    # Stratified sampling of the parameter square; the corners pin the bounding box.
    xy = rng.uniform(-150, 150, (n_p, 2))
    if n_p >= 4:
        xy[:4] = [[-150, -150], [150, 150], [-150, 150], [150, -150]]
    t = np.arange(n_f, dtype=float)
    ph = rng.uniform(0, 2 * np.pi, 4)
    u = 2 * np.pi * t / _TOOL_PERIOD
    tool_xy = np.column_stack([70 * np.sin(1.3 * u + ph[0]) + 15 * np.sin(3.1 * u + ph[1]),
                               60 * np.sin(2.0 * u + ph[2]) + 12 * np.sin(4.3 * u + ph[3])])
    pts = np.empty((n_f, n_p, 3))
    nrm = np.empty((n_f, n_p, 3))
    tip = np.empty((n_f, 3))
    dent = 6.0 + 3.0 * np.sin(2 * np.pi * t / 47.0)
    for f in range(n_f):
        h, gx, gy = _height(xy, bumps, t[f], tool_xy[f], dent[f])
        h = np.clip(h, 0.0, 140.0)
        pts[f, :, :2] = xy
        pts[f, :, 2] = h
        nv = np.column_stack([-gx, -gy, np.ones(n_p)])
        nrm[f] = nv / np.linalg.norm(nv, axis=1, keepdims=True)
        th, _, _ = _height(tool_xy[f][None, :], bumps, t[f], tool_xy[f], dent[f])
        tip[f] = [tool_xy[f, 0], tool_xy[f, 1], float(np.clip(th[0], 0, 140)) + 4.0]
    if n_p >= 4:  # z extremes of the bounding box (a floor point and a top point)
        pts[:, 0, 2] = 0.0
        pts[:, 1, 2] = np.maximum(pts[:, 1, 2], 140.0)
    vel = np.diff(tip, axis=0, append=tip[-1:] + (tip[-1:] - tip[-2:-1] if n_f > 1 else 0))
    heading = np.arctan2(vel[:, 1], vel[:, 0] + ZERO_LENGTH)
    rot = np.column_stack([0.35 + 0.1 * np.sin(heading), -0.25 + 0.1 * np.cos(heading)])
    wall = Wall()
    return Scene(pts, nrm, tip, vel, rot, np.asarray(wall.offset(t), dtype=float), wall,
                 name=DEFAULT_SCENE, metadata={"seed": int(seed), "frames": n_f, "points": n_p})


SCENES = {DEFAULT_SCENE: _deforming_abdomen_v0}


def save_scene(scene: Scene, path) -> None:
    """Write a scene ``.npz`` (its arrays and a JSON header), atomically.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> scene = make_scene(frames=2, points=50)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     save_scene(scene, Path(tmp) / "scene.npz")
    ...     back = load_scene(Path(tmp) / "scene.npz")
    >>> back.name, bool((back.points == scene.points).all())
    ('deforming-abdomen-v0', True)
    """
    meta = {"schema": SCENE_SCHEMA, "name": scene.name, "metadata": scene.metadata,
            "wall": {"radius": scene.wall.radius, "center_z": scene.wall.center_z,
                     "amplitude": scene.wall.amplitude, "period": scene.wall.period,
                     "bound": scene.wall.bound}}

    def write(fh):
        np.savez_compressed(fh, **{k: getattr(scene, k) for k in _KEYS},
                            header=np.array(json.dumps(meta)))

    atomic_write(path, write, binary=True)


def load_scene(path) -> Scene:
    """Read a scene ``.npz``; a clear :class:`InvalidFileError` on anything wrong.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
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
    from coverage_opt.files import load_npz
    from coverage_opt.io import loads_strict

    path = Path(path)
    z = load_npz(path, _KEYS, optional=("header",), extra_ok=True)
    header = {}
    if "header" in z:
        h = z["header"]
        if h.shape != () or h.dtype.kind != "U":
            raise InvalidFileError(path, "member 'header' must be a JSON text")
        header = loads_strict(str(h), f"{path} (header)")
    for k in _KEYS:
        if z[k].dtype.kind not in "fiu":
            raise InvalidFileError(path, f"member {k!r} must hold numbers, got dtype "
                                         f"{z[k].dtype}")
    if header.get("schema", SCENE_SCHEMA) != SCENE_SCHEMA:
        raise InvalidFileError(path, f"unknown schema {header.get('schema')!r}, "
                                     f"expected {SCENE_SCHEMA!r}")
    w = header.get("wall", {})
    meta = header.get("metadata", {})
    name = header.get("name", "custom")
    if not isinstance(w, dict):
        raise InvalidFileError(path, "header field 'wall' must be an object")
    if not isinstance(meta, dict):
        raise InvalidFileError(path, "header field 'metadata' must be an object")
    if not isinstance(name, str):
        raise InvalidFileError(path, "header field 'name' must be a string")
    bad = [k for k, v in w.items() if isinstance(v, bool) or not isinstance(v, (int, float))]
    if bad:
        raise InvalidFileError(path, f"header field 'wall.{bad[0]}' must be a number")
    unknown = sorted(set(w) - {"radius", "center_z", "amplitude", "period", "bound"})
    if unknown:
        raise InvalidFileError(path, f"header field 'wall' has unknown key {unknown[0]!r}")
    wall = Wall(**{k: float(v) for k, v in w.items()})
    if not (wall.radius > wall.bound > 0 and wall.period > 0 and wall.amplitude >= 0
            and all(np.isfinite([wall.radius, wall.center_z, wall.amplitude, wall.period,
                                 wall.bound]))):
        raise InvalidFileError(path, "header field 'wall' must have radius > bound > 0, "
                                     "period > 0, amplitude >= 0, all finite")
    try:
        return Scene(**{k: z[k] for k in _KEYS}, wall=wall, name=name, metadata=meta)
    except (TypeError, ValueError) as exc:
        raise InvalidFileError(path, str(exc)) from None


def _bowel_loops_v0(**kw) -> Scene:
    from problems.scene_loops import make_bowel_loops

    return make_bowel_loops(**kw)


SCENES["bowel-loops-v0"] = _bowel_loops_v0
