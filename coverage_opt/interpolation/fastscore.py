"""Fast scoring of candidate steps by eq. 3 (binary semantics), frame by frame.

The step-choosing interpolators (``sv``, ``rh``, ``graph``) score a handful of
candidate poses on every frame: for each candidate, the objective
``sum_j w_j v_j`` of the whole camera set after that one camera moved, with
``v_j = 1`` iff ``sum_i A[i, j] >= 2``. Only the moved camera's row of ``A``
changes, so a frame needs the rows of the current poses once and one row per
candidate; everything that depends on the points alone (``|p|^2``, ``p . n``,
the transposed arrays and the weights) is computed once per frame and cached.

The coverage values follow the visibility conventions exactly as
:func:`coverage_opt.scoring.coverage_matrix` does (same cosine tests and
thresholds); they drive decisions only. The metrics written to run files are
computed by :func:`coverage_opt.scoring.frame_metrics`.
"""

from __future__ import annotations

import numpy as np

from coverage_opt.geometry import CameraModel, optical_axis
from coverage_opt.scoring import tool_weights

__all__ = ["FrameScorer", "COVER_TOL", "coverage_rows"]

_COS_01 = float(np.cos(0.1))
_COS_1 = float(np.cos(1.0))
#: A point counts as reconstructed when its summed coverage reaches 2 - COVER_TOL.
COVER_TOL = 1e-9
_DEFAULT_CAMERA = CameraModel()  # frozen, so sharing it is safe


def coverage_rows(c, d, pt, nt, pp, pn, near2, far2, cos_fov) -> np.ndarray:
    """Coverage values ``A = R * V`` of M cameras on a frame's points, shape (M, N_P).

    Cameras at ``c (M, 3)`` with axes ``d (M, 3)``; the points given as ``pt`` (P
    transposed), ``nt`` (N transposed), ``pp`` (squared norms) and ``pn`` (dot products
    of points and normals). Computed in the dtype of the arrays (float64 for the step
    scorer, float32 for the RL features), with the thresholds of
    :func:`coverage_opt.scoring.coverage_matrix`.

    Examples
    --------
    >>> p = np.array([[0.0, 0.0, 0.0]]); n = np.array([[0.0, 0.0, 1.0]])
    >>> c = np.array([[0.0, 0.0, 100.0]]); d = np.array([[0.0, 0.0, -1.0]])
    >>> coverage_rows(c, d, p.T, n.T, (p * p).sum(1), (p * n).sum(1), 100.0, 360000.0,
    ...               np.cos(0.6)).tolist()  # straight down on a point facing up: glare
    [[0.0]]
    """
    f = pt.dtype.type
    cos_01, cos_1 = f(_COS_01), f(_COS_1)
    dist2 = c @ pt
    dist2 *= -2.0
    dist2 += pp
    dist2 += np.einsum("mk,mk->m", c, c)[:, None]
    np.maximum(dist2, 0.0, out=dist2)
    inv = np.sqrt(dist2)
    vis = (dist2 >= near2) & (dist2 <= far2)
    np.divide(1.0, inv, out=inv, where=inv > 0)
    cos_g = d @ pt
    cos_g -= np.einsum("mk,mk->m", c, d)[:, None]
    cos_g *= inv
    cos_b = c @ nt
    cos_b -= pn
    cos_b *= inv
    vis &= cos_g >= cos_fov
    vis &= cos_b > 0.0
    # R = 0 if beta < 0.1; min(cos b, cos g) if beta > 1 or gamma > 1; else 1
    out = np.where((cos_b < cos_1) | (cos_g < cos_1), np.minimum(cos_b, cos_g), f(1.0))
    out[(cos_b > cos_01) | ~vis] = 0.0
    return out


class FrameScorer:
    """Per-frame cache of a scene for scoring candidate camera poses.

    Parameters
    ----------
    scene : problems.scene.Scene
    camera : CameraModel
    eps : float
        Weight cap distance of ``W`` (mm).
    cache_frames : int
        How many frames' precomputed arrays to keep (frames are visited in order,
        so a small number suffices).
    stride : int
        Score on every ``stride``-th point only (1: all points; larger values are
        for coarse planning).

    Examples
    --------
    >>> from problems.scene import make_scene
    >>> from problems.table1 import initial_poses
    >>> scorer = FrameScorer(make_scene(frames=2, points=200))
    >>> A = scorer.coverage(0, initial_poses())
    >>> A.shape
    (6, 200)
    >>> scorer.objective(0, A) >= 0
    True
    """

    def __init__(self, scene, camera: CameraModel = _DEFAULT_CAMERA, eps: float = 10.0,
                 cache_frames: int = 4, stride: int = 1):
        self.scene = scene
        self.camera = camera
        self.eps = float(eps)
        self._cos_fov = float(np.cos(camera.fov_half))
        self._near2 = camera.near**2
        self._far2 = camera.far**2
        self._cache: dict[int, tuple] = {}
        self._cache_frames = max(1, int(cache_frames))
        self.stride = max(1, int(stride))

    def frame_data(self, frame: int):
        """``(P^T, N^T, |p|^2, p . n, w)`` of a frame, cached."""
        got = self._cache.get(frame)
        if got is None:
            p = np.asarray(self.scene.points[frame][:: self.stride], dtype=float)
            n = np.asarray(self.scene.normals[frame][:: self.stride], dtype=float)
            got = (np.ascontiguousarray(p.T), np.ascontiguousarray(n.T),
                   np.einsum("pk,pk->p", p, p), np.einsum("pk,pk->p", p, n),
                   tool_weights(p, self.scene.tool_tip[frame], self.eps))
            if len(self._cache) >= self._cache_frames:
                self._cache.pop(next(iter(self._cache)))
            self._cache[frame] = got
        return got

    def weights(self, frame: int) -> np.ndarray:
        """Point weights ``W`` of a frame."""
        return self.frame_data(frame)[4]

    def coverage(self, frame: int, poses) -> np.ndarray:
        """Coverage values ``A = R * V`` of poses ``(M, 5)`` on a frame, shape (M, N_P)."""
        pt, nt, pp, pn, _ = self.frame_data(frame)
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        c = poses[:, :3]
        d = optical_axis(poses[:, 3], poses[:, 4])
        return coverage_rows(c, d, pt, nt, pp, pn, self._near2, self._far2, self._cos_fov)

    def objective(self, frame: int, A) -> float:
        """Eq. 3 with binary semantics for the coverage rows ``A`` (N_C, N_P)."""
        o = np.asarray(A).sum(axis=0)
        return float(self.weights(frame) @ (o >= 2.0 - COVER_TOL))

    def swap_scores(self, frame: int, A, cameras, rows):
        """Scores after replacing one camera's row, for many candidates at once.

        Parameters
        ----------
        frame : int
        A : ndarray (N_C, N_P)
            Rows of the current poses.
        cameras : array_like of int, shape (M,)
            Which camera each candidate moves.
        rows : ndarray (M, N_P)
            The coverage row of each candidate's new pose.

        Returns
        -------
        binary : ndarray (M,)
            Eq. 3, binary semantics: ``sum_j w_j [O_VR[j] >= 2]``.
        soft : ndarray (M,)
            ``sum_j w_j O_VR[j]`` (the RL reward's numerator), used to break ties.
        """
        w = self.weights(frame)
        A = np.asarray(A)
        cams = np.asarray(cameras, dtype=np.int64)
        base = A.sum(axis=0)
        o = rows + (base[None, :] - A[cams])
        binary = (o >= 2.0 - COVER_TOL) @ w
        soft = o @ w
        return binary, soft
