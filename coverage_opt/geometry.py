"""Poses, rotations, quaternions, the breathing abdominal wall and the camera models.

Conventions (see the documentation's conventions page): millimetres and radians;
world Z points up out of the patient. A pose is the 5-vector ``(x, y, z, Q_X, Q_Y)``; ``z`` is not free but the
wall's height above ``(x, y)`` at the current frame. Arrays of poses have shape
``(..., 5)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from coverage_opt.errors import InvalidParameterError
from coverage_opt.tolerance import GEOMETRY_ATOL
from coverage_opt.validation import check_number

__all__ = [
    "WALL_RADIUS",
    "WALL_CENTER_Z",
    "XY_BOUND",
    "FRAME_RATE_HZ",
    "Wall",
    "CameraModel",
    "PinholeCamera",
    "image_axes",
    "intrinsic_matrix",
    "rotation_matrix",
    "optical_axis",
    "quaternion",
    "quaternion_dot",
    "camera_to_world",
    "positions",
    "in_bounds",
    "on_footprint",
    "check_poses",
]

WALL_RADIUS = 281.6
WALL_CENTER_Z = 3.05
XY_BOUND = 200.0
FRAME_RATE_HZ = 33.0


@dataclass(frozen=True)
class Wall:
    """The abdominal wall: a sphere that breathes by translating along Z.

    Parameters
    ----------
    radius, center_z : float
        Sphere radius and rest height of its centre, in mm.
    amplitude : float
        Breathing amplitude ``A_b`` in mm.
    period : float
        Breathing period ``T_b`` in frames.
    bound : float
        Cameras stay within ``|x|, |y| <= bound``.

    Examples
    --------
    >>> wall = Wall()
    >>> round(float(wall.height(0.0, 40.0, wall.offset(0))), 2)
    281.79
    """

    radius: float = WALL_RADIUS
    center_z: float = WALL_CENTER_Z
    amplitude: float = 5.0
    period: float = 132.0
    bound: float = XY_BOUND

    def offset(self, frame: ArrayLike) -> np.ndarray | float:
        """Breathing offset ``b(t) = A_b sin(2 pi t / T_b)`` at frame ``t``.

        Parameters
        ----------
        frame : float or array_like
            Frame index (or indices) ``t``; fractional frames are allowed.

        Returns
        -------
        numpy.ndarray or float
            The vertical offset of the wall in mm, the shape of ``frame``.
        """
        return self.amplitude * np.sin(2.0 * np.pi * np.asarray(frame, dtype=float) / self.period)

    def phase(self, frame: ArrayLike) -> np.ndarray | float:
        """Breathing phase ``t_b`` in [0, 1) at frame ``t``.

        Parameters
        ----------
        frame : float or array_like
            Frame index (or indices) ``t``.

        Returns
        -------
        numpy.ndarray or float
            ``(t mod T_b) / T_b``, the shape of ``frame``.
        """
        phase: np.ndarray | float = np.mod(np.asarray(frame, dtype=float), self.period) / self.period
        return phase

    def height(self, x: ArrayLike, y: ArrayLike,
               offset: float | np.ndarray = 0.0) -> np.ndarray:
        """Wall height above ``(x, y)`` for a given breathing offset.

        Parameters
        ----------
        x, y : float or array_like
            Position(s) on the wall's footprint, in mm (broadcast together).
        offset : float or numpy.ndarray
            Breathing offset (:meth:`offset`) added to the rest height, in mm.

        Returns
        -------
        numpy.ndarray
            The height ``z`` of the wall above each ``(x, y)``, in mm.

        Raises
        ------
        InvalidParameterError
            When a position lies outside the sphere's footprint.
        """
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        r2 = self.radius**2 - x * x - y * y
        if np.any(r2 < 0):
            raise InvalidParameterError("position lies outside the wall sphere's footprint")
        z: np.ndarray = self.center_z + offset + np.sqrt(r2)
        return z

    def place(self, poses: ArrayLike, offset: float | np.ndarray = 0.0) -> np.ndarray:
        """Return a copy of ``poses`` (..., 5) with z recomputed on the wall.

        Parameters
        ----------
        poses : array_like
            Poses ``(..., 5)``; their z is ignored.
        offset : float or numpy.ndarray
            Breathing offset of the wall, in mm (:meth:`offset`).

        Returns
        -------
        numpy.ndarray
            A float copy of ``poses`` with z = :meth:`height` at ``(x, y)``.
        """
        out = np.array(poses, dtype=float, copy=True)
        out[..., 2] = self.height(out[..., 0], out[..., 1], offset)
        return out


@dataclass(frozen=True)
class CameraModel:
    """A camera's view cone: half-angle ``fov_half`` and depth range [near, far].

    The paper's camera and the default of every command. ``d_col`` is the distance
    below which two cameras collide. :class:`PinholeCamera` is the variant with an
    image: fx, fy, cx, cy, width and height.

    Parameters
    ----------
    fov_half : float
        Half-angle of the view cone, in radians, in (0, pi/2).
    near, far : float
        Depth range of what the camera sees, in mm, ``0 <= near < far``: the distance
        ``|p - c|`` from the camera.
    d_col : float
        Collision distance between two cameras, in mm, ``>= 0``.

    Attributes
    ----------
    model : str
        ``"cone"`` (``"pinhole"`` for :class:`PinholeCamera`).

    Examples
    --------
    >>> cam = CameraModel()
    >>> round(float(np.rad2deg(cam.fov_half)), 6), cam.near, cam.far, cam.d_col
    (35.0, 10.0, 600.0, 15.0)
    >>> CameraModel(near=700.0)
    Traceback (most recent call last):
    ...
    coverage_opt.errors.InvalidParameterError: need 0 <= near < far, got near=700.0, far=600.0
    """

    model: ClassVar[str] = "cone"

    fov_half: float = np.deg2rad(35.0)
    near: float = 10.0
    far: float = 600.0
    d_col: float = 15.0

    def __post_init__(self) -> None:
        if not (0 < self.fov_half < np.pi / 2):
            raise InvalidParameterError(
                f"fov_half must be in (0, pi/2) radians, got {self.fov_half!r}"
            )
        self._check_range()

    def _check_range(self) -> None:
        if not (0 <= self.near < self.far):
            raise InvalidParameterError(
                f"need 0 <= near < far, got near={self.near!r}, far={self.far!r}"
            )
        check_number(self.d_col, "d_col", min=0)


@dataclass(frozen=True, kw_only=True)
class PinholeCamera(CameraModel):
    """A pinhole camera with an image: visible = inside the image and the depth range.

    The image is ``width x height`` pixels; a point at ``(x, y, z)`` in the camera's
    optical frame (:func:`image_axes`: ``+z`` along the view axis, ``+x`` right, ``+y``
    down) projects to ``u = cx + fx x / z``, ``v = cy + fy y / z`` in pixels, with the
    centre of the top-left pixel at ``(0, 0)`` (OpenCV's and ROS's convention), so the
    image spans ``[-0.5, width - 0.5] x [-0.5, height - 0.5]``. A point is visible
    when it projects inside that rectangle, its depth ``z`` lies in ``[near, far]``
    (the depth along the view axis, as a depth camera measures it, where the cone
    measures the distance), and it faces the camera; the reconstructability R (glare
    and incidence terms) is the cone's. Distortion is not modelled.

    ``fov_half`` is derived: the half-angle of the narrowest cone around the view axis
    that holds the whole image (to its farthest corner); drawings use it, visibility
    does not.

    Parameters
    ----------
    fx, fy : float
        Focal lengths in pixels, > 0.
    cx, cy : float
        Principal point in pixels (finite).
    width, height : int
        Image size in pixels, >= 1.
    near, far : float
        Depth range along the view axis, in mm, ``0 <= near < far`` (default 10, 600).
    d_col : float
        Collision distance between two cameras, in mm (default 15).

    Examples
    --------
    A 1280 x 720 image with a focal length of 512 pixels spans about 51 degrees either
    side horizontally:

    >>> cam = PinholeCamera(fx=512.0, fy=512.0, cx=639.5, cy=359.5, width=1280, height=720)
    >>> round(float(np.rad2deg(np.arctan(640 / 512))), 1), cam.model
    (51.3, 'pinhole')
    >>> PinholeCamera(fx=0.0, fy=1.0, cx=0.0, cy=0.0, width=2, height=2)
    Traceback (most recent call last):
    ...
    coverage_opt.errors.InvalidParameterError: fx must be > 0, got 0.0
    """

    model: ClassVar[str] = "pinhole"

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    fov_half: float = field(init=False, default=0.0)

    def __post_init__(self) -> None:
        for name in ("fx", "fy"):
            v = getattr(self, name)
            check_number(v, name)
            if not v > 0:
                raise InvalidParameterError(f"{name} must be > 0, got {v!r}")
        for name in ("cx", "cy"):
            check_number(getattr(self, name), name)
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise InvalidParameterError(f"{name} must be an integer >= 1, got {v!r}")
            object.__setattr__(self, name, int(v))
        for name in ("fx", "fy", "cx", "cy"):
            object.__setattr__(self, name, float(getattr(self, name)))
        self._check_range()
        lo_u, hi_u, lo_v, hi_v = self.image_bounds()
        tx = max(abs(lo_u - self.cx), abs(hi_u - self.cx)) / self.fx
        ty = max(abs(lo_v - self.cy), abs(hi_v - self.cy)) / self.fy
        object.__setattr__(self, "fov_half", float(np.arctan(np.hypot(tx, ty))))

    def image_bounds(self) -> tuple[float, float, float, float]:
        """The image's extent in pixels: ``(u_min, u_max, v_min, v_max)``.

        Returns
        -------
        tuple of float
            ``(-0.5, width - 0.5, -0.5, height - 0.5)``.
        """
        return -0.5, self.width - 0.5, -0.5, self.height - 0.5

    def matrix(self) -> np.ndarray:
        """The 3 x 3 intrinsic matrix ``K``.

        Returns
        -------
        numpy.ndarray
            ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``.
        """
        return intrinsic_matrix(self.fx, self.fy, self.cx, self.cy)

    def project(self, points_cam: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates of points in the optical frame, and whether they are seen.

        Parameters
        ----------
        points_cam : array_like, shape (..., 3)
            Points ``(x, y, z)`` in the optical frame (``+z`` forward), in mm.

        Returns
        -------
        uv : numpy.ndarray, shape (..., 2)
            Pixel coordinates (NaN behind the camera).
        inside : numpy.ndarray of bool, shape (...)
            Inside the image and the depth range (facing is not tested here).
        """
        q = np.asarray(points_cam, dtype=float)
        x, y, z = q[..., 0], q[..., 1], q[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(z > 0, self.cx + self.fx * x / np.where(z > 0, z, 1.0), np.nan)
            v = np.where(z > 0, self.cy + self.fy * y / np.where(z > 0, z, 1.0), np.nan)
        inside = self.in_image(x, y, z) & (z >= self.near) & (z <= self.far)
        return np.stack([u, v], axis=-1), inside

    def in_image(self, x: ArrayLike, y: ArrayLike, z: ArrayLike) -> np.ndarray:
        """Whether optical-frame points ``(x, y, z)`` project inside the image.

        The test is written without a division, ``(u_min - cx) z <= fx x <= (u_max -
        cx) z`` and the same for ``v``, with ``z > 0``; every visibility test of the
        project uses it (in the arrays' dtype).

        Parameters
        ----------
        x, y, z : array_like
            Coordinates in the optical frame (broadcast together); ``z`` is the depth
            along the view axis.

        Returns
        -------
        numpy.ndarray of bool
            True where the point lies in front of the camera and inside the image.
        """
        x, y, z = np.asarray(x), np.asarray(y), np.asarray(z)
        ft = np.result_type(x, y, z, np.float32).type
        lo_u, hi_u, lo_v, hi_v = self.image_bounds()
        fx, fy = ft(self.fx), ft(self.fy)
        u = fx * x
        v = fy * y
        ok: np.ndarray = ((z > 0) & (u >= ft(lo_u - self.cx) * z) & (u <= ft(hi_u - self.cx) * z)
                          & (v >= ft(lo_v - self.cy) * z) & (v <= ft(hi_v - self.cy) * z))
        return ok


def intrinsic_matrix(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """The pinhole intrinsic matrix ``K`` (no skew).

    Parameters
    ----------
    fx, fy : float
        Focal lengths in pixels.
    cx, cy : float
        Principal point in pixels.

    Returns
    -------
    numpy.ndarray
        ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``.

    Examples
    --------
    >>> intrinsic_matrix(500.0, 500.0, 319.5, 239.5)[0].tolist()
    [500.0, 0.0, 319.5]
    """
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]], dtype=float)


def image_axes(axis: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The image's right and down directions of cameras with unit view axes ``axis``.

    With ``R = R_x(-Q_Y) @ R_y(Q_X)``, a pose's camera frame has the view axis ``d = R
    @ (0, 0, -1)``, image right ``R @ (1, 0, 0)`` and image up ``R @ (0, 1, 0)``; the
    optical frame (``+z`` along ``d``, ``+x`` right, ``+y`` down) is ``R @ diag(1, -1,
    -1)``. The pose has no roll, so both directions follow from ``d`` alone: right is
    world ``+x`` made orthogonal to ``d``.

    Parameters
    ----------
    axis : array_like, shape (..., 3)
        Unit view axes, none along world ``x`` (``|Q_X| < pi/2``).

    Returns
    -------
    right, down : numpy.ndarray, shape (..., 3)
        Unit vectors: the optical frame's ``+x`` and ``+y`` in the world.

    Examples
    --------
    >>> right, down = image_axes([0.0, 0.0, -1.0])
    >>> (right + 0.0).tolist(), (down + 0.0).tolist()
    ([1.0, 0.0, 0.0], [0.0, -1.0, 0.0])
    """
    d = np.asarray(axis, dtype=float)
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    c = np.sqrt(np.maximum(1.0 - dx * dx, 0.0))
    safe = np.where(c > 0, c, 1.0)
    right = np.stack([c, -dx * dy / safe, -dx * dz / safe], axis=-1)
    down = np.stack([np.zeros_like(dx), dz / safe, -dy / safe], axis=-1)
    return right, down


def rotation_matrix(qx: ArrayLike, qy: ArrayLike) -> np.ndarray:
    """Camera rotation ``R = R_x(-Q_Y) @ R_y(Q_X)``; shape ``(..., 3, 3)``.

    Parameters
    ----------
    qx, qy : float or array_like
        The pose angles ``Q_X`` and ``Q_Y`` in radians (broadcast together).

    Returns
    -------
    numpy.ndarray
        The rotation matrices, shape ``(..., 3, 3)``.

    Examples
    --------
    >>> R = rotation_matrix(0.0, 0.0)
    >>> (R @ [0, 0, -1]).tolist()
    [0.0, 0.0, -1.0]
    """
    qx = np.asarray(qx, dtype=float)
    qy = np.asarray(qy, dtype=float)
    cx, sx = np.cos(qx), np.sin(qx)
    cy, sy = np.cos(qy), np.sin(qy)
    # R_x(-qy) = [[1,0,0],[0,cy,sy],[0,-sy,cy]]; R_y(qx) = [[cx,0,sx],[0,1,0],[-sx,0,cx]]
    zero = np.zeros_like(cx)
    rows = [
        [cx, zero, sx],
        [-sy * sx, cy, sy * cx],
        [-cy * sx, -sy, cy * cx],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def optical_axis(qx: ArrayLike, qy: ArrayLike) -> np.ndarray:
    """Unit viewing direction ``d = R @ (0, 0, -1)``; shape ``(..., 3)``.

    Parameters
    ----------
    qx, qy : float or array_like
        The pose angles ``Q_X`` and ``Q_Y`` in radians (broadcast together).

    Returns
    -------
    numpy.ndarray
        Unit vectors, shape ``(..., 3)``.

    Examples
    --------
    >>> optical_axis(0.1, 0.0).round(4).tolist()
    [-0.0998, -0.0, -0.995]
    """
    qx = np.asarray(qx, dtype=float)
    qy = np.asarray(qy, dtype=float)
    cx = np.cos(qx)
    return np.stack([-np.sin(qx), -np.sin(qy) * cx, -np.cos(qy) * cx], axis=-1)


def quaternion(qx: ArrayLike, qy: ArrayLike) -> np.ndarray:
    """Unit quaternion of the pose rotation, scalar first, ``w >= 0``; shape ``(..., 4)``.

    The product of the half-angle quaternions of ``R_x(-Q_Y)`` and ``R_y(Q_X)``.

    Parameters
    ----------
    qx, qy : float or array_like
        The pose angles ``Q_X`` and ``Q_Y`` in radians (broadcast together).

    Returns
    -------
    numpy.ndarray
        Quaternions ``(w, x, y, z)``, shape ``(..., 4)``.

    Examples
    --------
    >>> quaternion(0.0, 0.0).tolist()
    [1.0, 0.0, 0.0, 0.0]
    """
    qx = np.asarray(qx, dtype=float)
    qy = np.asarray(qy, dtype=float)
    # a = R_x(-qy) = (cos(-qy/2), sin(-qy/2), 0, 0); b = R_y(qx) = (cos(qx/2), 0, sin(qx/2), 0)
    aw, ax = np.cos(-qy / 2), np.sin(-qy / 2)
    bw, by = np.cos(qx / 2), np.sin(qx / 2)
    w = aw * bw
    x = ax * bw
    y = aw * by
    z = ax * by
    q = np.stack([w, x, y, z], axis=-1)
    sign = np.where(q[..., :1] < 0, -1.0, 1.0)
    return q * sign + 0.0  # + 0.0 turns -0.0 into 0.0


def quaternion_dot(q1: ArrayLike, q2: ArrayLike) -> np.ndarray:
    """Absolute dot product of quaternions along the last axis, clipped to [0, 1].

    The ``m2`` term of the motion penalty: 1 when the two rotations are equal.

    Parameters
    ----------
    q1, q2 : array_like
        Quaternions ``(..., 4)`` (broadcast together).

    Returns
    -------
    numpy.ndarray
        ``|q1 . q2|`` clipped to [0, 1], shape ``(...)``.

    Examples
    --------
    >>> q0, q1 = quaternion(0.0, 0.0), quaternion(0.0, np.pi / 100)
    >>> float(quaternion_dot(q0, q0)), round(float(quaternion_dot(q0, q1)), 6)
    (1.0, 0.999877)
    """
    dot: np.ndarray = np.clip(np.abs(np.sum(np.asarray(q1) * np.asarray(q2), axis=-1)), 0.0, 1.0)
    return dot


def camera_to_world(pose: ArrayLike) -> np.ndarray:
    """4 x 4 camera-to-world matrix of a pose (x, y, z, Q_X, Q_Y).

    The rotation :func:`rotation_matrix` in the upper-left block, the position in the
    last column; poses of shape ``(..., 5)`` give ``(..., 4, 4)``.

    Parameters
    ----------
    pose : array_like
        A pose ``(5,)`` or poses ``(..., 5)``.

    Returns
    -------
    numpy.ndarray
        Homogeneous matrices, shape ``(..., 4, 4)``.

    Examples
    --------
    >>> m = camera_to_world([0.0, 40.0, 281.8, 0.0, 0.0])
    >>> m[:3, 3].tolist(), m[3].tolist()
    ([0.0, 40.0, 281.8], [0.0, 0.0, 0.0, 1.0])
    """
    pose = np.asarray(pose, dtype=float)
    m = np.zeros(pose.shape[:-1] + (4, 4))
    m[..., :3, :3] = rotation_matrix(pose[..., 3], pose[..., 4])
    m[..., :3, 3] = pose[..., :3]
    m[..., 3, 3] = 1.0
    return m


def positions(poses: ArrayLike) -> np.ndarray:
    """The (x, y, z) part of poses ``(..., 5)``.

    Parameters
    ----------
    poses : array_like
        Poses ``(..., 5)``.

    Returns
    -------
    numpy.ndarray
        A float view (or copy) of the first three columns, shape ``(..., 3)``.

    Examples
    --------
    >>> positions([[0.0, 40.0, 281.8, -0.019, 0.37]]).tolist()
    [[0.0, 40.0, 281.8]]
    """
    return np.asarray(poses, dtype=float)[..., :3]


def in_bounds(poses: ArrayLike, bound: float = XY_BOUND) -> np.ndarray:
    """Whether each pose's x and y lie in ``[-bound, bound]``.

    Parameters
    ----------
    poses : array_like
        Poses ``(..., 5)``.
    bound : float
        Half-width of the allowed square, in mm (up to ``GEOMETRY_ATOL`` beyond it passes).

    Returns
    -------
    numpy.ndarray
        Booleans, shape ``(...)``.

    Examples
    --------
    >>> in_bounds([[0.0, 0, 280, 0, 0], [250.0, 0, 170, 0, 0]]).tolist()
    [True, False]
    """
    p = np.asarray(poses, dtype=float)
    inside: np.ndarray = ((np.abs(p[..., 0]) <= bound + GEOMETRY_ATOL)
                          & (np.abs(p[..., 1]) <= bound + GEOMETRY_ATOL))
    return inside


def on_footprint(poses: ArrayLike, wall: Wall = Wall()) -> np.ndarray:
    """Whether each pose's (x, y) lies on the wall sphere's footprint, where the wall
    has a height (the same test as :meth:`~coverage_opt.geometry.Wall.height`).

    Parameters
    ----------
    poses : array_like
        Poses ``(..., 5)``.
    wall : Wall
        The wall whose radius bounds ``x^2 + y^2``.

    Returns
    -------
    numpy.ndarray
        Booleans, shape ``(...)``.

    Examples
    --------
    >>> on_footprint(np.array([[0.0, 0.0, 0, 0, 0], [200.0, 199.9, 0, 0, 0]])).tolist()
    [True, False]
    """
    p = np.asarray(poses, dtype=float)
    x, y = p[..., 0], p[..., 1]
    on: np.ndarray = wall.radius**2 - x * x - y * y >= 0
    return on


def check_poses(poses: ArrayLike, bound: float = XY_BOUND, what: str = "poses",
                wall: Wall | None = None) -> np.ndarray:
    """Validate an (N_C, 5) pose array: finite, at least 2 cameras, within bounds and
    on the wall sphere's footprint (``x^2 + y^2 <= radius^2``, the default wall's
    radius unless ``wall`` is given); an error names the first camera that is not.

    Parameters
    ----------
    poses : array_like
        The poses to check, shape ``(N_C, 5)``.
    bound : float
        Half-width of the allowed square of x and y, in mm.
    what : str
        How the message names the poses (``"poses"``, ``"initial poses"``, ...).
    wall : Wall, optional
        The wall whose footprint the poses must lie on (default ``Wall()``).

    Returns
    -------
    numpy.ndarray
        The poses as a float array ``(N_C, 5)``.

    Raises
    ------
    InvalidParameterError
        When the shape, the values, the bounds or the footprint are wrong.

    Examples
    --------
    >>> check_poses([[0.0, 40.0, 281.8, 0, 0], [10.0, 0.0, 281.8, 0, 0]]).shape
    (2, 5)
    >>> check_poses([[0.0, 40.0, 281.8, 0, 0], [250.0, 0.0, 281.8, 0, 0]])
    Traceback (most recent call last):
    ...
    coverage_opt.errors.InvalidParameterError: poses: camera 1 at x=250, y=0 is outside x, y in [-200, 200]
    """
    p = np.asarray(poses, dtype=float)
    if p.ndim != 2 or p.shape[1] != 5:
        raise InvalidParameterError(f"{what} must have shape (N_C, 5), got {p.shape}")
    if p.shape[0] < 2:
        raise InvalidParameterError(f"{what}: need at least 2 cameras, got {p.shape[0]}")
    if not np.all(np.isfinite(p)):
        raise InvalidParameterError(f"{what} contain NaN or infinite values")
    bad = np.flatnonzero(~in_bounds(p, bound))
    if bad.size:
        raise InvalidParameterError(
            f"{what}: camera {int(bad[0])} at x={p[bad[0], 0]:g}, y={p[bad[0], 1]:g} is "
            f"outside x, y in [-{bound:g}, {bound:g}]"
        )
    wall = Wall() if wall is None else wall
    radius = wall.radius
    off = np.flatnonzero(~on_footprint(p, wall))
    if off.size:
        raise InvalidParameterError(
            f"{what}: camera {int(off[0])} at x={p[off[0], 0]:g}, y={p[off[0], 1]:g} is off "
            f"the wall sphere's footprint (x^2 + y^2 > {radius:g}^2)"
        )
    return p
