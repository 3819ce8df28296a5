"""Visibility V, reconstructability R, weights W, the coverage kernel and the metrics.

Everything here follows the conventions of the documentation (visibility, metrics;
paper eq. 1 to 3). The angle tests are done on cosines (``gamma <= fov`` iff
``cos gamma >= cos fov``), which is exact and avoids ``arccos`` on the hot path.

Two formulations of the same definitions live here, and only two:

- :func:`visibility_terms` evaluates V and R pair by pair (the definition, written
  out); :func:`frame_metrics` measures runs with it, since the metrics need V and R
  apart.
- :func:`coverage_rows` is *the* coverage kernel ``A = R * V`` as matrix products over
  a point set's :class:`PointFactors`, in float64 or float32. Instance building
  (:func:`coverage_matrix`, :func:`coverage_tensor`), the per-frame scorer of the
  interpolators (:class:`coverage_opt.interpolation.fastscore.FrameScorer`), the RL
  features and the RL environment all call it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from coverage_opt import tolerance
from coverage_opt.errors import InvalidParameterError
from coverage_opt.geometry import CameraModel, PinholeCamera, image_axes, optical_axis
from coverage_opt.scoring.occlusion import occlusion_mask
from coverage_opt.validation import check_number

__all__ = [
    "COVER_TOL",
    "PointFactors",
    "point_factors",
    "coverage_rows",
    "visibility_terms",
    "coverage_matrix",
    "coverage_tensor",
    "tool_weights",
    "frame_metrics",
]

_COS_01 = float(np.cos(0.1))
_COS_1 = float(np.cos(1.0))
#: A point counts as reconstructed when its summed coverage reaches ``2 - COVER_TOL``.
COVER_TOL = tolerance.COVERAGE_TOL
# Rows of the (camera-pose x point) problem handled per block: bounds peak memory at
# about a dozen float64 arrays of _BLOCK_ELEMS elements.
_BLOCK_ELEMS = 4_000_000
_DEFAULT_CAMERA = CameraModel()  # frozen, so sharing it is safe


def _as_points(points, normals):
    p = np.ascontiguousarray(points, dtype=float)
    n = np.ascontiguousarray(normals, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or n.shape != p.shape:
        raise InvalidParameterError(
            f"points and normals must both have shape (N_P, 3), got {p.shape} and {n.shape}"
        )
    return p, n


def visibility_terms(cam_pos, cam_axis, points, normals, camera: CameraModel = _DEFAULT_CAMERA):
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
    if isinstance(camera, PinholeCamera):
        right, down = image_axes(d)
        depth = np.einsum("mpk,mk->mp", diff, d)
        seen = camera.in_image(np.einsum("mpk,mk->mp", diff, right),
                               np.einsum("mpk,mk->mp", diff, down), depth)
        seen &= (depth >= camera.near) & (depth <= camera.far)
    else:
        seen = (cos_g >= np.cos(camera.fov_half)) & (dist >= camera.near) & (dist <= camera.far)
    V = seen & (cos_b > 0.0)
    R = _r_score(cos_g, cos_b)
    return V, R


def _r_score(cos_g, cos_b):
    # R = 0 if beta < 0.1; else min(cos b, cos g) if beta > 1 or gamma > 1; else 1
    out = np.where((cos_b < _COS_1) | (cos_g < _COS_1), np.minimum(cos_b, cos_g), 1.0)
    out[cos_b > _COS_01] = 0.0
    return out


@dataclass(frozen=True)
class PointFactors:
    """A point set's side of the coverage kernel (:func:`point_factors`).

    Attributes
    ----------
    dist : ndarray, shape (5, N_P)
        Rows ``-2 p``, ``|p|^2``, 1: ``[c, 1, |c|^2] . dist = |p - c|^2``.
    axis : ndarray, shape (4, N_P)
        Rows ``p``, 1: ``[d, -c . d] . axis = (p - c) . d``.
    norm : ndarray, shape (4, N_P)
        Rows ``n``, ``p . n``: ``[c, -1] . norm = (c - p) . n``.
    lo, hi : ndarray, shape (3,)
        The points' bounding box (float64).

    Examples
    --------
    >>> pf = point_factors([[0.0, 0, 0], [100, 0, 0]], [[0.0, 0, 1], [0, 0, 1]])
    >>> pf.dist.shape, pf.n_points, pf.dist.dtype
    ((5, 2), 2, dtype('float64'))
    """

    dist: np.ndarray
    axis: np.ndarray
    norm: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    @property
    def n_points(self) -> int:
        """The number of points N_P."""
        return int(self.dist.shape[1])

    @property
    def dtype(self):
        """The dtype of the factors (and so of :func:`coverage_rows`' result)."""
        return self.dist.dtype


def point_factors(points, normals, dtype=np.float64) -> PointFactors:
    """The factors of a point set for :func:`coverage_rows`, in ``dtype``.

    Computed in float64 and then cast, once per point set (the interpolators' scorer
    caches them per frame).

    Parameters
    ----------
    points, normals : array_like, shape (N_P, 3)
        The point set and its unit normals.
    dtype : numpy dtype
        float64 (default) or float32: the precision of the kernel.

    Returns
    -------
    PointFactors
        The factors; the bounding box stays float64.

    Examples
    --------
    >>> pf = point_factors([[0.0, 0, 0]], [[0.0, 0, 1]], dtype=np.float32)
    >>> pf.dtype, pf.norm[:, 0].tolist()
    (dtype('float32'), [0.0, 0.0, 1.0, 0.0])
    """
    p, n = _as_points(points, normals)
    n_p = p.shape[0]
    pt = np.ascontiguousarray(p.T)  # numpy reduces an (N, 3) array along axis 0 slowly
    dist = np.empty((5, n_p))
    np.multiply(pt, -2.0, out=dist[:3])
    dist[3], dist[4] = np.einsum("pk,pk->p", p, p), 1.0
    axis = np.empty((4, n_p))
    axis[:3], axis[3] = pt, 1.0
    norm = np.empty((4, n_p))
    norm[:3], norm[3] = n.T, np.einsum("pk,pk->p", p, n)
    lo = pt.min(axis=1) if n_p else np.zeros(3)
    hi = pt.max(axis=1) if n_p else np.zeros(3)
    if np.dtype(dtype) != np.float64:
        dist, axis, norm = (x.astype(dtype) for x in (dist, axis, norm))
    return PointFactors(dist, axis, norm, lo, hi)


def coverage_rows(cam_pos, cam_axis, factors: PointFactors,
                  camera: CameraModel = _DEFAULT_CAMERA, *, out=None) -> np.ndarray:
    """The coverage kernel: ``A = R * V`` of M cameras on a point set, shape (M, N_P).

    Each of ``|p - c|^2``, ``(p - c) . d`` and ``(c - p) . n`` is one matrix product
    of a camera factor (built here) and a point factor (``factors``, see
    :func:`point_factors`); the result has the factors' dtype. The depth test is
    skipped for the cameras whose whole distance range to the points' bounding box
    lies inside ``[near, far]`` (the usual case); it could not fail for them.

    Parameters
    ----------
    cam_pos, cam_axis : array_like, shape (M, 3)
        Camera positions and unit optical axes.
    factors : PointFactors
    camera : CameraModel
    out : ndarray, shape (M, N_P), optional
        Where to write the result.

    Examples
    --------
    A camera 280 mm above the origin looking straight down: the point right below it
    is in the glare (R = 0), the one 100 mm to the side is seen well:

    >>> pf = point_factors([[0.0, 0, 0], [100, 0, 0]], [[0.0, 0, 1], [0, 0, 1]])
    >>> coverage_rows([[0.0, 0, 280]], [[0.0, 0, -1]], pf).tolist()
    [[0.0, 1.0]]
    """
    c = np.atleast_2d(np.asarray(cam_pos, dtype=float))
    d = np.atleast_2d(np.asarray(cam_axis, dtype=float))
    ft = factors.dtype.type
    m = c.shape[0]
    if out is None:
        out = np.empty((m, factors.n_points), dtype=factors.dtype)
    lo, hi = factors.lo, factors.hi
    gap = np.maximum(np.maximum(lo - c, c - hi), 0.0)
    span = np.maximum(np.abs(c - lo), np.abs(c - hi))
    range_ok = bool(np.all((np.einsum("mk,mk->m", gap, gap) >= camera.near**2)
                           & (np.einsum("mk,mk->m", span, span) <= camera.far**2)))
    # the camera side of the three products, [c, 1, |c|^2], [d, -c.d] and [c, -1],
    # computed in the factors' dtype
    c, d = c.astype(factors.dtype, copy=False), d.astype(factors.dtype, copy=False)
    c_dist = np.empty((m, 5), dtype=factors.dtype)
    c_dist[:, :3], c_dist[:, 3], c_dist[:, 4] = c, 1.0, np.einsum("mk,mk->m", c, c)
    c_axis = np.empty((m, 4), dtype=factors.dtype)
    c_axis[:, :3], c_axis[:, 3] = d, -np.einsum("mk,mk->m", c, d)
    c_norm = np.empty((m, 4), dtype=factors.dtype)
    c_norm[:, :3], c_norm[:, 3] = c, -1.0
    dist2 = c_dist @ factors.dist
    np.maximum(dist2, ft(0.0), out=dist2)
    inv = np.sqrt(dist2)
    np.divide(ft(1.0), inv, out=inv, where=inv > 0)
    cos_g = c_axis @ factors.axis
    pinhole = isinstance(camera, PinholeCamera)
    if isinstance(camera, PinholeCamera):
        # the depth along the axis and the image coordinates, before cos_g is scaled
        right, down = image_axes(d)
        c_img = np.empty((2 * m, 4), dtype=factors.dtype)
        c_img[:m, :3], c_img[m:, :3] = right, down
        c_img[:m, 3] = -np.einsum("mk,mk->m", c, c_img[:m, :3])
        c_img[m:, 3] = -np.einsum("mk,mk->m", c, c_img[m:, :3])
        xy = c_img @ factors.axis
        keep = camera.in_image(xy[:m], xy[m:], cos_g)
        keep &= cos_g >= ft(camera.near)
        keep &= cos_g <= ft(camera.far)
    cos_g *= inv
    cos_b = c_norm @ factors.norm
    cos_b *= inv
    # keep = V and not specular (beta >= 0.1); R's middle case is 1
    if not pinhole:
        keep = cos_g >= ft(np.cos(camera.fov_half))
        if not range_ok:
            keep &= dist2 >= ft(camera.near**2)
            keep &= dist2 <= ft(camera.far**2)
    keep &= cos_b > ft(0.0)
    keep &= cos_b <= ft(_COS_01)
    np.minimum(cos_b, cos_g, out=out)
    # R = 1 where both angles are within 1 rad, i.e. where the smaller cosine reaches
    # cos 1: max(out, 1) there (a kept entry is below 1, as cos_b <= cos 0.1, and
    # every other one is zeroed next), one pass instead of a masked copy
    np.maximum(out, out >= ft(_COS_1), out=out)
    out *= keep
    return out


def coverage_matrix(
    cam_pos,
    cam_axis,
    points,
    normals,
    camera: CameraModel = _DEFAULT_CAMERA,
    *,
    occluded=None,
    threads: int | None = None,
) -> np.ndarray:
    """Coverage values ``a = R * V`` of M camera poses for N_P points, shape (M, N_P).

    :func:`coverage_rows` in blocks of rows, so large problems stay within a bounded
    amount of memory, the blocks in parallel threads.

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
    factors = point_factors(points, normals)
    m, n_p = c.shape[0], factors.n_points
    out = np.empty((m, n_p))
    threads = min(2, os.cpu_count() or 1) if threads is None else int(threads)
    rows = max(1, _BLOCK_ELEMS // max(n_p, 1))

    def _block(s: int) -> None:
        sl = slice(s, s + rows)
        coverage_rows(c[sl], d[sl], factors, camera, out=out[sl])

    starts = range(0, m, rows)
    if len(starts) > 1 and threads > 1:
        # numpy releases the GIL in these kernels: blocks run in parallel threads
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=threads) as pool:
            list(pool.map(_block, starts))
    else:
        for s in starts:
            _block(s)
    if occluded is not None:
        out[np.asarray(occluded, dtype=bool)] = 0.0
    return out


def coverage_tensor(
    candidates,
    points,
    normals,
    camera: CameraModel = _DEFAULT_CAMERA,
    *,
    occlusion: bool = False,
) -> np.ndarray:
    """Coverage tensor ``a[i, k, j]`` of candidate poses ``(N_C, N_K, 5)``; shape (N_C, N_K, N_P).

    ``occlusion=True`` also zeroes pairs hidden behind other scene points
    (:func:`occlusion_mask`).

    Parameters
    ----------
    candidates : array_like, shape (N_C, N_K, 5)
        Candidate poses of every camera (:func:`~coverage_opt.scoring.candidate_poses`).
    points, normals : array_like, shape (N_P, 3)
        The cloud of the frame.
    camera : CameraModel
        View cone and depth range.
    occlusion : bool
        Apply the depth-buffer occlusion test.

    Returns
    -------
    ndarray, shape (N_C, N_K, N_P)
        The coverage values, in ``[0, 1]``.

    Examples
    --------
    >>> from problems import initial_poses, make_scene
    >>> from coverage_opt.scoring import candidate_poses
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


def tool_weights(points, tool_tip, eps: float = 10.0) -> np.ndarray:
    """Point weights ``W(p) = 1 / max(|p - q|, eps)`` (eq. 2).

    Parameters
    ----------
    points : array_like, shape (N_P, 3)
        The cloud.
    tool_tip : array_like, shape (3,)
        The tool tip q.
    eps : float
        Distance (mm, > 0) under which the weight stops growing.

    Returns
    -------
    ndarray, shape (N_P,)
        The weights (1/mm).

    Examples
    --------
    >>> tool_weights([[0, 0, 0], [0, 0, 5], [0, 0, 100]], tool_tip=[0, 0, 0]).tolist()
    [0.1, 0.1, 0.01]
    """
    check_number(eps, "eps", min=0, min_open=True)
    p = np.asarray(points, dtype=float)
    q = np.asarray(tool_tip, dtype=float).reshape(1, 3)
    return 1.0 / np.maximum(np.linalg.norm(p - q, axis=1), eps)


def frame_metrics(poses, points, normals, tool_tip, d_m: float,
                  camera: CameraModel = _DEFAULT_CAMERA, eps: float = 10.0) -> dict:
    """The per-frame metrics of a run at the current poses ``(N_C, 5)``.

    Returns a dict with ``vr``, ``v``, ``r``, ``w`` (normalised scores) and
    ``reconstructed`` (points with ``sum_i A[i, j] >= 2``).

    Parameters
    ----------
    poses : array_like, shape (N_C, 5)
        The cameras' poses on the frame.
    points, normals : array_like, shape (N_P, 3)
        The cloud of the frame.
    tool_tip : array_like, shape (3,)
        The tool tip on the frame.
    d_m : float
        The normaliser D_M of the W score: the diagonal of the scene's bounding box (mm).
    camera : CameraModel
        View cone and depth range.
    eps : float
        The weights' distance floor (mm, :func:`tool_weights`).

    Returns
    -------
    dict
        The metrics named above.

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
        "reconstructed": int(np.count_nonzero(o_vr >= 2.0 - COVER_TOL)),
    }
