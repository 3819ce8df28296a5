"""Per-action features of the ``action-features`` policy (numpy only).

The paper's state (eq. 21) holds raw coordinates, so a network trained on it learns
where good views of *one* scene lie and does not carry over to another. This module
describes every action instead by what it does, in terms that mean the same on any
scene: the change of the VR score, of the reconstructed-point fraction and of eq. 3
(tool-weighted) that the action brings on the current frame, scored the way ``rh``
scores its moves (:class:`coverage_opt.interpolation.fastscore.FrameScorer`), and
where it leaves the goal: steps toward or away, the moved camera's steps still to go,
the slack (frames left minus steps still needed) and the time to go. A Q-network
shared across actions maps each action's row to a value; it never sees coordinates.

Columns of :func:`action_features` (``N_FEATURES`` per action; the no-op last):

====  ===============================================================
0     VR after the action minus VR now, times 100
1     reconstructed fraction after minus now, times 100
2     eq. 3 (weights summing to 1) after minus now, times 100
3     1 if the action is a step toward the moved camera's goal
4     1 if it is a step away from it
5     1 for the no-op
6     moved camera's steps still to go after the action / 50
7     slack after the action / 100 (frames left minus steps needed)
8     time to go (frames left) / horizon
9     VR now
10    reconstructed fraction now
11    eq. 3 now
12    steps still needed (all cameras) / horizon
====  ===============================================================

Scores are taken on every ``stride``-th point of the cloud (default 4) and in
single precision (the coverage formulas of ``rh``'s scorer, written once more for
float32), which keeps a decision near a millisecond on the default scene; the run's
metrics are measured on all points in double precision by
:func:`coverage_opt.interpolation.base.run_interpolation` as usual.
"""

from __future__ import annotations

import numpy as np

from coverage_opt.geometry import optical_axis
from coverage_opt.interpolation.base import (
    _MOVE_COL,
    _MOVE_SIGN,
    N_MOVES,
    action_poses,
)
from coverage_opt.interpolation.fastscore import COVER_TOL, coverage_rows
from coverage_opt.scoring import tool_weights

__all__ = ["N_FEATURES", "FEATURE_NAMES", "ActionFeaturizer", "DEFAULT_STRIDE"]

FEATURE_NAMES = ("d_vr", "d_recon", "d_eq3", "toward", "away", "noop", "cam_left",
                 "slack", "time_to_go", "vr", "recon", "eq3", "need")
N_FEATURES = len(FEATURE_NAMES)
DEFAULT_STRIDE = 4
_DOF = np.searchsorted(np.array([0, 1, 3, 4]), _MOVE_COL)


class _Scorer32:
    """Coverage rows ``A = R * V`` of candidate poses on a frame's strided points, in
    float32 (as :class:`coverage_opt.interpolation.fastscore.FrameScorer` does in
    float64); the last few frames' point arrays are cached."""

    def __init__(self, scene, camera, eps, stride):
        self.scene, self.camera, self.eps = scene, camera, float(eps)
        self.stride = max(1, int(stride))
        self._cos_fov = np.float32(np.cos(camera.fov_half))
        self._near2, self._far2 = np.float32(camera.near**2), np.float32(camera.far**2)
        self._cache: dict = {}

    def frame_data(self, frame):
        got = self._cache.get(frame)
        if got is None:
            p = np.asarray(self.scene.points[frame][:: self.stride], dtype=float)
            n = np.asarray(self.scene.normals[frame][:: self.stride], dtype=float)
            w = tool_weights(p, self.scene.tool_tip[frame], self.eps)
            got = (np.ascontiguousarray(p.T, dtype=np.float32),
                   np.ascontiguousarray(n.T, dtype=np.float32),
                   np.einsum("pk,pk->p", p, p).astype(np.float32),
                   np.einsum("pk,pk->p", p, n).astype(np.float32),
                   (w / w.sum()).astype(np.float32))
            if len(self._cache) >= 3:
                self._cache.pop(next(iter(self._cache)))
            self._cache[frame] = got
        return got

    def coverage(self, frame, poses):
        pt, nt, pp, pn, _ = self.frame_data(frame)
        poses = np.asarray(poses, dtype=float)
        c = poses[:, :3].astype(np.float32)
        d = optical_axis(poses[:, 3], poses[:, 4]).astype(np.float32)
        return coverage_rows(c, d, pt, nt, pp, pn, self._near2, self._far2, self._cos_fov)


class ActionFeaturizer:
    """Computes :func:`action_features` rows for one scene (caches per frame).

    Parameters
    ----------
    scene : problems.scene.Scene
    camera : CameraModel, optional
    eps : float
        Weight cap distance of W.
    stride : int
        Score on every ``stride``-th point.

    Examples
    --------
    >>> from problems.scene import make_scene
    >>> from problems.table1 import initial_poses, goal_poses
    >>> from coverage_opt.interpolation.base import Steps
    >>> scene = make_scene(frames=3, points=200)
    >>> fz = ActionFeaturizer(scene)
    >>> x, extra = fz.features(0, initial_poses(), goal_poses(), Steps.for_scene(scene), 3, 3)
    >>> x.shape
    (49, 13)
    """

    def __init__(self, scene, camera=None, eps: float = 10.0, stride: int = DEFAULT_STRIDE):
        from coverage_opt.geometry import CameraModel

        self.scene = scene
        self.camera = CameraModel() if camera is None else camera
        self.scorer = _Scorer32(scene, self.camera, eps, stride)

    def features(self, frame: int, poses, goal, steps, actions_left: int, horizon: int):
        """Feature rows ``(8 N_C + 1, N_FEATURES)`` float32 for every action (no-op last)
        at ``frame`` with ``actions_left`` actions to come (this one included), and a
        dict with the current ``vr``, ``recon`` (fractions on the strided points)."""
        sc = self.scene
        poses = np.asarray(poses, dtype=float)
        n_c = poses.shape[0]
        off = float(sc.wall_offset[frame])
        new, _ = action_poses(poses, steps, sc.wall, off)
        both = self.scorer.coverage(frame, np.concatenate([poses, new]))
        A, rows = both[:n_c], both[n_c:]
        w = self.scorer.frame_data(frame)[4]
        n_p = A.shape[1]
        base = A.sum(axis=0)
        cam = np.repeat(np.arange(n_c), N_MOVES)
        o = rows + (base[None, :] - A[cam])
        cov = o >= 2.0 - COVER_TOL
        vr_a = o.sum(axis=1, dtype=np.float64) / (n_p * n_c)
        rc_a = np.count_nonzero(cov, axis=1) / n_p
        eq_a = cov.astype(np.float32) @ w
        vr0 = float(base.sum(dtype=np.float64) / (n_p * n_c))
        cov0 = base >= 2.0 - COVER_TOL
        rc0 = float(np.count_nonzero(cov0) / n_p)
        eq0 = float(cov0.astype(np.float32) @ w)
        per_dof = steps.per_dof()
        s = np.rint((np.asarray(goal)[:, [0, 1, 3, 4]] - poses[:, [0, 1, 3, 4]]) / per_dof)
        need = float(np.abs(s).sum())
        cam_need = np.abs(s).sum(axis=1)
        r = s[cam, np.tile(_DOF, n_c)]
        sign = np.tile(_MOVE_SIGN, n_c)
        toward = (r != 0) & (np.sign(r) == sign)
        delta = np.where(toward, -1.0, 1.0)
        left_after = actions_left - 1
        n_a = n_c * N_MOVES + 1
        x = np.zeros((n_a, N_FEATURES), dtype=np.float32)
        x[:-1, 0] = 100 * (vr_a - vr0)
        x[:-1, 1] = 100 * (rc_a - rc0)
        x[:-1, 2] = 100 * (eq_a - eq0)
        x[:-1, 3] = toward
        x[:-1, 4] = ~toward
        x[-1, 5] = 1.0
        x[:-1, 6] = (cam_need[cam] + delta) / 50.0
        x[-1, 6] = 0.0
        x[:-1, 7] = (left_after - (need + delta)) / 100.0
        x[-1, 7] = (left_after - need) / 100.0
        x[:, 8] = actions_left / max(horizon, 1)
        x[:, 9] = vr0
        x[:, 10] = rc0
        x[:, 11] = eq0
        x[:, 12] = need / max(horizon, 1)
        extra = {"vr": vr0, "recon": rc0, "eq3": eq0, "vr_after": np.append(vr_a, vr0),
                 "recon_after": np.append(rc_a, rc0)}
        return x, extra
