"""Visibility V, reconstructability R, weights W, candidates, motion penalty, metrics.

Everything here follows the conventions of the documentation (visibility, motion
penalty, metrics; paper eq. 1 to 7). The angle tests
are done on cosines (``gamma <= fov`` iff ``cos gamma >= cos fov``), which is exact
and avoids ``arccos`` on the hot path.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from coverage_opt.errors import InvalidParameterError
from coverage_opt.geometry import (
    XY_BOUND,
    CameraModel,
    Wall,
    optical_axis,
    quaternion,
    quaternion_dot,
)

__all__ = [
    "MotionParams",
    "visibility_terms",
    "coverage_matrix",
    "coverage_tensor",
    "tool_weights",
    "candidate_lattice",
    "candidate_poses",
    "on_footprint",
    "motion_cost",
    "motion_terms",
    "frame_metrics",
    "occlusion_mask",
]

_COS_01 = float(np.cos(0.1))
_COS_1 = float(np.cos(1.0))
# Rows of the (camera-pose x point) problem handled per block: bounds peak memory at
# about a dozen float64 arrays of _BLOCK_ELEMS elements.
_BLOCK_ELEMS = 4_000_000


@dataclass(frozen=True)
class MotionParams:
    """Motion penalty weights and budget.

    Parameters
    ----------
    a1, a2, a3 : float
        Weights of the rotation change, the translation change against the previous
        step and the rotation change against the previous step.
    budget : float or None
        Budget ``T_M`` on the summed motion cost (None: no budget).

    Examples
    --------
    >>> MotionParams()
    MotionParams(a1=20000.0, a2=0.5, a3=10000.0, budget=40.0)
    >>> MotionParams(budget=None).budget is None
    True
    """

    a1: float = 2e4
    a2: float = 0.5
    a3: float = 1e4
    budget: float | None = 40.0


def _as_points(points, normals):
    p = np.ascontiguousarray(points, dtype=float)
    n = np.ascontiguousarray(normals, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or n.shape != p.shape:
        raise InvalidParameterError(
            f"points and normals must both have shape (N_P, 3), got {p.shape} and {n.shape}"
        )
    return p, n


def visibility_terms(cam_pos, cam_axis, points, normals, camera: CameraModel = CameraModel()):
    """V and R of every (camera pose, point) pair.

    Parameters
    ----------
    cam_pos, cam_axis : array_like, shape (M, 3)
        Camera positions and unit optical axes.
    points, normals : array_like, shape (N_P, 3)
    camera : CameraModel

    Returns
    -------
    V : ndarray of bool, shape (M, N_P)
    R : ndarray of float, shape (M, N_P)
        The reconstructability score, computed regardless of V.

    Examples
    --------
    A camera 280 mm above the origin looking straight down; a point right below it
    (seen, but in the glare: R = 0), one 100 mm to the side (seen well) and one that
    faces away:

    >>> pts = [[0, 0, 0], [100, 0, 0], [0, 0, 0]]
    >>> nrm = [[0, 0, 1], [0, 0, 1], [0, 0, -1]]
    >>> V, R = visibility_terms([[0, 0, 280]], [[0, 0, -1]], pts, nrm)
    >>> V.tolist(), R.tolist()
    ([[True, True, False]], [[0.0, 1.0, -1.0]])
    """
    c = np.atleast_2d(np.asarray(cam_pos, dtype=float))
    d = np.atleast_2d(np.asarray(cam_axis, dtype=float))
    p, n = _as_points(points, normals)
    diff = p[None, :, :] - c[:, None, :]
    dist = np.sqrt(np.einsum("mpk,mpk->mp", diff, diff))
    safe = np.where(dist > 0, dist, 1.0)
    cos_g = np.einsum("mpk,mk->mp", diff, d) / safe
    cos_b = -np.einsum("mpk,pk->mp", diff, n) / safe
    V = (
        (cos_g >= np.cos(camera.fov_half))
        & (cos_b > 0.0)
        & (dist >= camera.near)
        & (dist <= camera.far)
    )
    R = _r_score(cos_g, cos_b)
    return V, R


def _r_score(cos_g, cos_b):
    # R = 0 if beta < 0.1; else min(cos b, cos g) if beta > 1 or gamma > 1; else 1
    out = np.where((cos_b < _COS_1) | (cos_g < _COS_1), np.minimum(cos_b, cos_g), 1.0)
    out[cos_b > _COS_01] = 0.0
    return out


def coverage_matrix(
    cam_pos,
    cam_axis,
    points,
    normals,
    camera: CameraModel = CameraModel(),
    *,
    occluded=None,
    threads: int | None = None,
) -> np.ndarray:
    """Coverage values ``a = R * V`` of M camera poses for N_P points, shape (M, N_P).

    Vectorised as matrix products (``|p - c|^2 = |p|^2 - 2 p.c + |c|^2``) in blocks
    of rows, so large problems stay within a bounded amount of memory.

    Parameters
    ----------
    cam_pos, cam_axis : array_like, shape (M, 3)
    points, normals : array_like, shape (N_P, 3)
    camera : CameraModel
    occluded : ndarray of bool, shape (M, N_P), optional
        Pairs hidden behind other points (see :func:`occlusion_mask`); they get 0.
    threads : int, optional
        Threads for large problems (default: up to 2, the cores of the target machine).

    Examples
    --------
    >>> import numpy as np
    >>> a = coverage_matrix([[0, 0, 280]], [[0, 0, -1]], [[0, 0, 0]], [[0, 0, 1]])
    >>> a.shape
    (1, 1)
    """
    c = np.atleast_2d(np.asarray(cam_pos, dtype=float))
    d = np.atleast_2d(np.asarray(cam_axis, dtype=float))
    p, n = _as_points(points, normals)
    m, n_p = c.shape[0], p.shape[0]
    out = np.empty((m, n_p))
    threads = min(2, os.cpu_count() or 1) if threads is None else int(threads)
    cos_fov = float(np.cos(camera.fov_half))
    near2, far2 = camera.near**2, camera.far**2
    # Augmented factors turn each of |p - c|^2, (p - c).d and (c - p).n into a single
    # matrix product: [c, 1, |c|^2] . [-2p, |p|^2, 1], [d, -c.d] . [p, 1], [c, -1] . [n, p.n]
    ones = np.ones((n_p, 1))
    p_dist = np.hstack([-2.0 * p, np.einsum("pk,pk->p", p, p)[:, None], ones]).T.copy()
    p_axis = np.hstack([p, ones]).T.copy()
    p_norm = np.hstack([n, np.einsum("pk,pk->p", p, n)[:, None]]).T.copy()
    c_dist = np.hstack([c, np.ones((m, 1)), np.einsum("mk,mk->m", c, c)[:, None]])
    c_axis = np.hstack([d, -np.einsum("mk,mk->m", c, d)[:, None]])
    c_norm = np.hstack([c, -np.ones((m, 1))])
    # Depth range: skip the per-pair test for cameras whose whole distance range to the
    # points' bounding box lies inside [near, far] (the usual case).
    lo, hi = p.min(axis=0), p.max(axis=0)
    d_min = np.linalg.norm(np.maximum(np.maximum(lo - c, c - hi), 0.0), axis=1)
    d_max = np.linalg.norm(np.maximum(np.abs(c - lo), np.abs(c - hi)), axis=1)
    range_ok = (d_min >= camera.near) & (d_max <= camera.far)
    rows = max(1, _BLOCK_ELEMS // max(n_p, 1))

    def block(s: int) -> None:
        sl = slice(s, s + rows)
        dist2 = c_dist[sl] @ p_dist
        np.maximum(dist2, 0.0, out=dist2)
        inv = np.sqrt(dist2)
        np.divide(1.0, inv, out=inv, where=inv > 0)
        cos_g = c_axis[sl] @ p_axis
        cos_g *= inv
        cos_b = c_norm[sl] @ p_norm
        cos_b *= inv
        # keep = V and not specular (beta >= 0.1); R's middle case is 1
        keep = cos_g >= cos_fov
        keep &= cos_b > 0.0
        keep &= cos_b <= _COS_01
        if not np.all(range_ok[sl]):
            keep &= dist2 >= near2
            keep &= dist2 <= far2
        blk = out[sl]
        np.minimum(cos_b, cos_g, out=blk)
        np.copyto(blk, 1.0, where=(cos_b >= _COS_1) & (cos_g >= _COS_1))
        blk *= keep

    starts = range(0, m, rows)
    if len(starts) > 1 and threads > 1:
        # numpy releases the GIL in these kernels: blocks run in parallel threads
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=threads) as pool:
            list(pool.map(block, starts))
    else:
        for s in starts:
            block(s)
    if occluded is not None:
        out[np.asarray(occluded, dtype=bool)] = 0.0
    return out


def coverage_tensor(
    candidates,
    points,
    normals,
    camera: CameraModel = CameraModel(),
    *,
    occlusion: bool = False,
) -> np.ndarray:
    """Coverage tensor ``a[i, k, j]`` of candidate poses ``(N_C, N_K, 5)``; shape (N_C, N_K, N_P).

    ``occlusion=True`` also zeroes pairs hidden behind other scene points
    (:func:`occlusion_mask`).

    Examples
    --------
    >>> from problems import initial_poses, make_scene
    >>> frame = make_scene(frames=1, points=300).frame(0)
    >>> a = coverage_tensor(candidate_poses(initial_poses()), frame["points"], frame["normals"])
    >>> a.shape, bool(a.min() >= 0.0 and a.max() <= 1.0)
    ((6, 9, 300), True)
    """
    cand = np.asarray(candidates, dtype=float)
    if cand.ndim != 3 or cand.shape[-1] != 5:
        raise InvalidParameterError(f"candidates must have shape (N_C, N_K, 5), got {cand.shape}")
    n_c, n_k = cand.shape[:2]
    flat = cand.reshape(-1, 5)
    pos = flat[:, :3]
    axis = optical_axis(flat[:, 3], flat[:, 4])
    occ = occlusion_mask(pos, points, camera) if occlusion else None
    a = coverage_matrix(pos, axis, points, normals, camera, occluded=occ)
    return a.reshape(n_c, n_k, -1)


def occlusion_mask(cam_pos, points, camera: CameraModel = CameraModel(), *, pixel_rad=0.01,
                   depth_tol=2.0) -> np.ndarray:
    """Depth-buffer occlusion test: True where a point is hidden from a camera.

    Each camera projects all points onto a spherical grid of angular cells of size
    ``pixel_rad`` (direction from the camera); in each cell, a point farther than the
    nearest one by more than ``depth_tol`` mm is hidden. Returns bool (M, N_P).

    Examples
    --------
    Seen from straight above, a floor point right below a raised one is hidden:

    >>> occlusion_mask([[0, 0, 280]], [[0, 0, 0], [0, 0, 100], [100, 0, 0]]).tolist()
    [[True, False, False]]
    """
    c = np.atleast_2d(np.asarray(cam_pos, dtype=float))
    p = np.asarray(points, dtype=float)
    hidden = np.zeros((c.shape[0], p.shape[0]), dtype=bool)
    for m in range(c.shape[0]):
        diff = p - c[m]
        dist = np.linalg.norm(diff, axis=1)
        safe = np.where(dist > 0, dist, 1.0)
        theta = np.arccos(np.clip(-diff[:, 2] / safe, -1, 1))  # angle from straight down
        phi = np.arctan2(diff[:, 1], diff[:, 0])
        cell = (np.floor(theta / pixel_rad).astype(np.int64) * 100_000
                + np.floor((phi + np.pi) / pixel_rad).astype(np.int64))
        _, inverse = np.unique(cell, return_inverse=True)
        nearest = np.full(inverse.max() + 1, np.inf)
        np.minimum.at(nearest, inverse, dist)
        hidden[m] = dist > nearest[inverse] + depth_tol
    return hidden


def tool_weights(points, tool_tip, eps: float = 10.0) -> np.ndarray:
    """Point weights ``W(p) = 1 / max(|p - q|, eps)`` (eq. 2).

    Examples
    --------
    >>> tool_weights([[0, 0, 0], [0, 0, 5], [0, 0, 100]], tool_tip=[0, 0, 0]).tolist()
    [0.1, 0.1, 0.01]
    """
    if eps <= 0:
        raise InvalidParameterError(f"eps must be > 0, got {eps!r}")
    p = np.asarray(points, dtype=float)
    q = np.asarray(tool_tip, dtype=float).reshape(1, 3)
    return 1.0 / np.maximum(np.linalg.norm(p - q, axis=1), eps)


def candidate_lattice(step: float = 10.0, rot_step: float = np.pi / 100, scales=(1,)):
    """Moves of the candidate lattice, shape (N_K, 4) over (dx, dy, dQ_X, dQ_Y).

    Index 0 is stay; then, for each scale s, +x, -x, +y, -y by ``s * step`` and
    +Q_X, -Q_X, +Q_Y, -Q_Y by ``s * rot_step``. The default gives N_K = 9.

    Examples
    --------
    >>> moves = candidate_lattice()
    >>> moves.shape, moves[0].tolist(), moves[2].tolist()
    ((9, 4), [0.0, 0.0, 0.0, 0.0], [-10.0, 0.0, 0.0, 0.0])
    >>> candidate_lattice(scales=(1, 2)).shape
    (17, 4)
    """
    moves = [np.zeros(4)]
    for s in scales:
        for dof, size in ((0, step), (1, step), (2, rot_step), (3, rot_step)):
            for sign in (1.0, -1.0):
                mv = np.zeros(4)
                mv[dof] = sign * s * size
                moves.append(mv)
    return np.array(moves)


def on_footprint(poses, wall: Wall = Wall()) -> np.ndarray:
    """Whether each pose's (x, y) lies on the wall sphere's footprint, where the wall
    has a height (the same test as :meth:`~coverage_opt.geometry.Wall.height`).

    Examples
    --------
    >>> on_footprint(np.array([[0.0, 0.0, 0, 0, 0], [200.0, 199.9, 0, 0, 0]])).tolist()
    [True, False]
    """
    p = np.asarray(poses, dtype=float)
    x, y = p[..., 0], p[..., 1]
    return wall.radius**2 - x * x - y * y >= 0


def candidate_poses(poses, wall_offset: float = 0.0, *, wall: Wall = Wall(), moves=None,
                    bound: float = XY_BOUND) -> np.ndarray:
    """Candidate next poses ``(N_C, N_K, 5)`` around current poses ``(N_C, 5)``.

    z follows the wall at ``wall_offset``; a candidate outside ``|x|, |y| <= bound``
    or off the wall sphere's footprint (:func:`on_footprint`) is replaced by a copy
    of stay (index 0), so index k always means the same move.

    Examples
    --------
    >>> from problems import initial_poses
    >>> cand = candidate_poses(initial_poses())
    >>> cand.shape, cand[0, 1].round(2).tolist()  # camera 0, move +x: z follows the wall
    ((6, 9, 5), [10.0, 40.0, 281.62, -0.02, 0.37])
    >>> candidate_poses([[195.0, 0, 0, 0, 0], [0.0, 0, 0, 0, 0]])[0, 1, 0]  # +x: past the bound
    np.float64(195.0)
    """
    poses = np.asarray(poses, dtype=float)
    if poses.ndim != 2 or poses.shape[1] != 5:
        raise InvalidParameterError(f"poses must have shape (N_C, 5), got {poses.shape}")
    mv = candidate_lattice() if moves is None else np.asarray(moves, dtype=float)
    cand = np.repeat(poses[:, None, :], mv.shape[0], axis=1)
    cand[:, :, 0] += mv[None, :, 0]
    cand[:, :, 1] += mv[None, :, 1]
    cand[:, :, 3] += mv[None, :, 2]
    cand[:, :, 4] += mv[None, :, 3]
    outside = (np.abs(cand[:, :, 0]) > bound) | (np.abs(cand[:, :, 1]) > bound)
    outside |= ~on_footprint(cand, wall)   # off the wall sphere: no wall height there
    cand[outside] = np.repeat(poses[:, None, :], mv.shape[0], axis=1)[outside]
    return wall.place(cand, wall_offset)


def motion_terms(current, candidates):
    """The motion terms ``m1`` (N_C, N_K, 3) and ``m2`` (N_C, N_K) of every candidate.

    ``m1 = P(c) - P(n)`` is the change of position and ``m2 = |Q(c) . Q(n)|`` the
    absolute dot product of the quaternions of the current pose ``c`` and candidate ``n``.

    Examples
    --------
    >>> from problems import initial_poses
    >>> cur = initial_poses()
    >>> m1, m2 = motion_terms(cur, candidate_poses(cur))
    >>> m1[0, 1].round(3).tolist(), round(float(m2[0, 5]), 6)  # +x, and +Q_X by pi/100
    ([-10.0, 0.0, 0.179], 0.999877)
    """
    cur = np.asarray(current, dtype=float)
    cand = np.asarray(candidates, dtype=float)
    m1 = cur[:, None, :3] - cand[:, :, :3]
    qc = quaternion(cur[:, 3], cur[:, 4])
    qn = quaternion(cand[..., 3], cand[..., 4])
    m2 = quaternion_dot(qc[:, None, :], qn)
    return m1, m2


def motion_cost(current, candidates, prev_m1=None, prev_m2=None,
                params: MotionParams = MotionParams()) -> np.ndarray:
    """Motion penalty ``M(i, k)`` (eq. 4, 5), shape (N_C, N_K).

    ``M = |m1| + a1 |m2 - 1| + a2 |m1 - m1*| + a3 |m2 - m2*|`` with ``m1*``, ``m2*``
    camera i's values from its previous step (default 0 and 1: the start).

    Examples
    --------
    From a standstill a 10 mm move costs 15 (10, plus half of it again for the
    change from standing still) and a turn by ``pi / 100`` about 3.7:

    >>> from problems import initial_poses
    >>> cur = initial_poses()
    >>> motion_cost(cur, candidate_poses(cur))[0].round(2).tolist()
    [0.0, 15.0, 15.0, 15.2, 15.12, 3.7, 3.7, 3.7, 3.7]
    """
    m1, m2 = motion_terms(current, candidates)
    n_c = m1.shape[0]
    pm1 = np.zeros((n_c, 3)) if prev_m1 is None else np.asarray(prev_m1, dtype=float)
    pm2 = np.ones(n_c) if prev_m2 is None else np.asarray(prev_m2, dtype=float)
    return (
        np.linalg.norm(m1, axis=-1)
        + params.a1 * np.abs(m2 - 1.0)
        + params.a2 * np.linalg.norm(m1 - pm1[:, None, :], axis=-1)
        + params.a3 * np.abs(m2 - pm2[:, None])
    )


def frame_metrics(poses, points, normals, tool_tip, d_m: float,
                  camera: CameraModel = CameraModel(), eps: float = 10.0) -> dict:
    """The per-frame metrics of a run at the current poses ``(N_C, 5)``.

    Returns a dict with ``vr``, ``v``, ``r``, ``w`` (normalised scores) and
    ``reconstructed`` (points with ``sum_i A[i, j] >= 2``).

    Examples
    --------
    >>> from problems import initial_poses, make_scene
    >>> scene = make_scene(frames=1, points=300)
    >>> f = scene.frame(0)
    >>> m = frame_metrics(initial_poses(), f["points"], f["normals"], f["tool_tip"], scene.d_m)
    >>> sorted(m), m["reconstructed"], round(m["vr"], 4)
    (['r', 'reconstructed', 'v', 'vr', 'w'], 207, 0.6093)
    """
    poses = np.asarray(poses, dtype=float)
    axis = optical_axis(poses[:, 3], poses[:, 4])
    V, R = visibility_terms(poses[:, :3], axis, points, normals, camera)
    A = R * V
    n_c, n_p = A.shape
    o_vr = A.sum(axis=0)
    w = tool_weights(points, tool_tip, eps)
    return {
        "vr": float(o_vr.sum() / (n_p * n_c)),
        "v": float(V.sum() / (n_p * n_c)),
        "r": float(R.sum() / (n_p * n_c)),
        "w": float(w.sum() / d_m),
        "reconstructed": int(np.count_nonzero(o_vr >= 2.0 - 1e-9)),
    }
