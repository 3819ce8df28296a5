"""The paper's baselines (Sec. 2.3.1): ``st``, ``sd``, ``sv``.

Each follows the cameras' straight-line plans in unit steps
(:mod:`coverage_opt.interpolation.plans`); they differ in which camera steps on a
frame: in turn (``st``), the furthest from its goal (``sd``), or the one whose step
scores best by eq. 3 (``sv``). A step that is illegal is never proposed: the
procedure tries the next camera in its own order, and proposes no action (-1) when
every camera is blocked or home.
"""

from __future__ import annotations

import numpy as np

from coverage_opt.interpolation.fastscore import FrameScorer
from coverage_opt.interpolation.moves import N_MOVES, move_index
from coverage_opt.interpolation.plans import PlanFollower, planned_move_list

__all__ = ["StraightTurns", "FurthestDistance", "GreedyVisibility"]


class StraightTurns(PlanFollower):
    """``st``: ordinal turn taking. Cameras execute their next planned step in turn,
    round-robin; a camera that is home or blocked passes its turn to the next.

    Examples
    --------
    >>> StraightTurns().name
    'st'
    """

    name = "st"
    causal = True  # reads the current frame only
    description = ("straight-line plans in (x, y, Q_X, Q_Y) cut into unit steps, "
                   "round-robin over cameras")

    def reset(self, ctx, seed=None):
        """Set the plans (:meth:`PlanFollower.reset`) and give camera 0 the first turn.

        Parameters
        ----------
        ctx : InterpolationContext
            The run's scene, start and goal poses, steps, camera and frames.
        seed : int, optional
            Unused (the run is deterministic).
        """
        super().reset(ctx, seed)
        self._turn = 0

    def act(self, frame, poses):
        """The next planned step of the first camera in turn that can take it.

        The turn then passes to the camera after the one that moved; when every
        planned step is blocked, :meth:`~PlanFollower.unblock` picks the action.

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
        plist = poses.tolist()
        if self.holds:
            self.release_holds(frame, self.remaining(plist))
        n_c = len(plist)
        order = [(self._turn + k) % n_c for k in range(n_c)]
        for cam in order:  # only the cameras asked need their remainders
            m = planned_move_list(self.total[cam], self.remaining_one(plist, cam))
            if m is not None and self.allowed(frame, plist, cam, m):
                self._turn = (cam + 1) % n_c
                return cam * N_MOVES + m
        a = self.unblock(frame, plist, self.remaining(plist), order)
        if a >= 0:
            self._turn = (a // N_MOVES + 1) % n_c
        return a


class FurthestDistance(PlanFollower):
    """``sd``: the step goes to the camera and coordinate furthest from the goal, in
    unit steps (eq. 13, 14); ties go to the lower camera index, then to x, y, Q_X,
    Q_Y in that order. When that step is blocked, the next furthest pair moves.

    Examples
    --------
    >>> FurthestDistance().name
    'sd'
    """

    name = "sd"
    causal = True  # reads the current frame only
    description = "the camera and coordinate furthest from its goal (eq. 13, 14)"

    def act(self, frame, poses):
        """The step of the camera and coordinate furthest from the goal that is allowed.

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
        plist = poses.tolist()
        rem = self.remaining(plist)
        if self.holds:
            self.release_holds(frame, rem)
        pairs = [(-abs(r[d]), cam, d) for cam, r in enumerate(rem) for d in range(4) if r[d]]
        if not pairs:
            return -1
        _, cam, d = min(pairs)  # eq. 14; usually legal, so sort only when it is not
        m = move_index(d, rem[cam][d])
        if self.allowed(frame, plist, cam, m):
            return cam * N_MOVES + m
        pairs.sort()
        for _, cam, d in pairs:
            m = move_index(d, rem[cam][d])
            if self.allowed(frame, plist, cam, m):
                return cam * N_MOVES + m
        return self.unblock(frame, plist, rem, sorted({cam for _, cam, _ in pairs}))


class GreedyVisibility(PlanFollower):
    """``sv``: among every camera's next planned step, the one after which eq. 3
    (binary semantics, ``sum_j w_j v_j`` at the new poses on the current frame) is
    largest.

    Ties, which the binary objective has often, go to the larger ``sum_j w_j
    O_VR[j]`` (the soft coverage), then to the camera with most steps left, then to
    the lower camera index.

    Examples
    --------
    >>> GreedyVisibility().name
    'sv'
    """

    name = "sv"
    causal = True  # reads the current frame only
    description = "among every camera's next planned step, the one maximising eq. 3"

    def reset(self, ctx, seed=None):
        """Set the plans (:meth:`PlanFollower.reset`) and the scene's :class:`FrameScorer`.

        Parameters
        ----------
        ctx : InterpolationContext
            The run's scene, start and goal poses, steps, camera and frames.
        seed : int, optional
            Unused (the run is deterministic).
        """
        super().reset(ctx, seed)
        self.scorer = FrameScorer(ctx.scene, ctx.camera, ctx.eps)

    def act(self, frame, poses):
        """The allowed next planned step with the best eq. 3 on ``frame`` (ties as above).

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
        plist = poses.tolist()
        rem = self.remaining(plist)
        if self.holds:
            self.release_holds(frame, rem)
        acts = []
        for cam in range(len(plist)):
            m = self.next_move(cam, rem)
            if m is not None and self.allowed(frame, plist, cam, m):
                acts.append(cam * N_MOVES + m)
        if not acts:
            return self.unblock(frame, plist, rem, range(len(plist)))
        if len(acts) == 1:
            return acts[0]
        left = np.abs(np.asarray(rem)).sum(axis=1)
        return self.scorer.best_action(frame, poses, self.ctx.steps, acts, left)
