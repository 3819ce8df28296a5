"""``rh``: receding-horizon greedy interpolation (beyond the paper).

Each frame, every legal move of any camera (not only the planned steps of the
straight-line baselines), and staying put, is scored by eq. 3 (binary semantics) at the
new poses on that frame; the best one is taken among those after which the steps
still needed to reach every goal (``sum |steps_to_goal|``) fit in the frames left,
less a small ``margin`` kept for detours around other cameras. When the budget is
tight, only steps toward the goal qualify, so the goal is reached on the last
frame at the latest. Ties go to the larger soft coverage ``sum_j w_j O_VR[j]``,
then to steps toward the goal, then to staying, then to the lower action index.

When the budget is tight and every step toward the goal is blocked by another
camera, ``sv`` takes over for the rest of the run from the poses reached
(straight lines from there), because it can sidestep the camera in the way; the
``margin`` pays for that detour.
"""

from __future__ import annotations

import numpy as np

from coverage_opt.interpolation.base import Interpolator
from coverage_opt.interpolation.baselines import GreedyVisibility
from coverage_opt.interpolation.core import action_poses, legal_mask
from coverage_opt.interpolation.fastscore import COVER_TOL, FrameScorer
from coverage_opt.interpolation.moves import MOVE_DOFS, MOVE_SIGNS, N_MOVES, steps_to_goal
from coverage_opt.validation import check_int

__all__ = ["RecedingHorizon"]


class RecedingHorizon(Interpolator):
    """Receding-horizon greedy: the best legal one-step move by eq. 3 that keeps the
    goals reachable in the frames left.

    Parameters
    ----------
    margin : int
        Frames kept in reserve beyond the steps still needed (for detours when a
        step toward the goal is blocked by another camera).
    allow_stay : bool
        Whether staying put (action -1) is a candidate.
    point_stride : int
        Score on every ``point_stride``-th point only (1, the default: all points;
        larger values cut the decision time, e.g. under a live deadline, and
        approximate eq. 3).

    Examples
    --------
    >>> RecedingHorizon(margin=4).margin
    4
    """

    name = "rh"
    causal = True  # reads the current frame only
    description = ("receding-horizon greedy: the legal move maximising eq. 3 that leaves "
                   "the goal reachable")
    free_moves = True

    def __init__(self, margin: int = 8, allow_stay: bool = True, point_stride: int = 1):
        self.margin = check_int(margin, "margin", min=0)
        self.allow_stay = bool(allow_stay)
        self.point_stride = check_int(point_stride, "point_stride", min=1)

    def reset(self, ctx, seed=None):
        """Set the scene's :class:`FrameScorer` and the camera, coordinate and sign of
        every action.

        Parameters
        ----------
        ctx : InterpolationContext
            The run's scene, start and goal poses, steps, camera and frames.
        seed : int, optional
            Unused (the run is deterministic).
        """
        super().reset(ctx, seed)
        self.scorer = FrameScorer(ctx.scene, ctx.camera, ctx.eps, stride=self.point_stride)
        n_c = ctx.start.shape[0]
        # free-coordinate index (x, y, Q_X, Q_Y) and sign of every action
        self._dof = np.tile(MOVE_DOFS, n_c)
        self._sign = np.tile(MOVE_SIGNS, n_c).astype(np.int64)
        self._cam = np.repeat(np.arange(n_c), N_MOVES)
        self._endgame = None

    def _finish(self, frame, poses):
        """Hand over to ``sv`` from the current poses (see the module notes)."""
        if self._endgame is None:
            self._endgame = GreedyVisibility()
            self._endgame.reset(self.ctx)
            self._endgame.total = steps_to_goal(poses, self.ctx.goal,
                                                self.ctx.steps).tolist()
        return self._endgame.act(frame, poses)

    def act(self, frame, poses):
        """The legal move (or stay) of best eq. 3 on ``frame`` that keeps the goals
        reachable; ``sv``'s action once it has taken over.

        Parameters
        ----------
        frame : int
            Index of the current frame.
        poses : ndarray (N_C, 5)
            The poses before the action, z on the frame's wall.

        Returns
        -------
        int
            ``camera * 8 + move``, or -1 for no action.
        """
        ctx = self.ctx
        if self._endgame is not None:
            return self._finish(frame, poses)
        sc = ctx.scene
        off = float(sc.wall_offset[frame])
        rem = steps_to_goal(poses, ctx.goal, ctx.steps)
        need = int(np.abs(rem).sum())
        left = ctx.n_frames - frame - 1  # frames after this one
        legal = legal_mask(poses, ctx.steps, sc.wall, off, ctx.camera.d_col)
        r = rem[self._cam, self._dof]
        toward = (r != 0) & (np.sign(r) == self._sign)
        after = need + np.where(toward, -1, 1)
        ok = legal & (after <= left - self.margin)
        stay_ok = self.allow_stay and need <= left - self.margin
        if not ok.any() and not stay_ok:
            # tight: only steps toward the goal; if all are blocked, sv takes over
            ok = legal & toward
            if not ok.any():
                return self._finish(frame, poses)
        acts = np.flatnonzero(ok)
        new, _ = action_poses(poses, ctx.steps, sc.wall, off)
        A = self.scorer.coverage(frame, poses)
        binary, soft = self.scorer.swap_scores(frame, A, self._cam[acts],
                                               self.scorer.coverage(frame, new[acts]))
        prog = toward[acts].astype(float)
        rank = np.arange(len(acts), dtype=float)
        if stay_ok:
            o = A.sum(axis=0)
            w = self.scorer.weights(frame)
            binary = np.append(binary, float(w @ (o >= 2.0 - COVER_TOL)))
            soft = np.append(soft, float(o @ w))
            prog = np.append(prog, 0.5)  # between a step toward and one away
            rank = np.append(rank, -1.0)
            acts = np.append(acts, -1)
        order = np.lexsort((rank, -prog, -soft, -binary))
        return int(acts[order[0]])
